//! The programs in `examples/` run and print what they promise (cargo builds
//! them before the tests, next to the test binaries).

use std::path::PathBuf;
use std::process::Command;

/// `target/<profile>/examples/NAME`, beside this test's `deps/` folder.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let profile = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    profile.join("examples").join(name)
}

fn run(name: &str, args: &[&str]) -> String {
    let path = example(name);
    assert!(path.exists(), "{} was not built", path.display());
    let out = Command::new(&path)
        .args(args)
        .output()
        .expect("run example");
    assert!(
        out.status.success(),
        "{name} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn array_to_mesh_finds_the_boxs_eight_corners_and_writes_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("box.ply");
    let text = run("array_to_mesh", &[ply.to_str().unwrap()]);
    assert!(text.contains(" 8 corners"), "{text}");
    let bytes = std::fs::read(&ply).unwrap();
    assert!(bytes.starts_with(b"ply\n"), "not a PLY");
}

#[test]
fn file_to_file_meshes_its_synthetic_scan_at_iso50() {
    let text = run("file_to_file", &[]);
    assert!(text.contains("(ISO50)"), "{text}");
    assert!(text.contains(" 8 corners"), "{text}");
}
