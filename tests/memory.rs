//! `--memory-limit` (issue 6): refused up front when the sliding windows cannot
//! fit, honoured on a stdin run, and a clean stop when the surface-sized
//! sharp-vertex table outgrows what the limit leaves.

mod common;

use common::{assert_clean_failure, crease, wait_measured};
use crease::pipeline::{memory_plan, ExtractParams};
use crease::volume::Grid;
use std::process::Stdio;

/// Writes a synth volume to `path` (NRRD).
fn synth(path: &str, args: &[&str]) {
    let out = crease()
        .args(["synth"])
        .args(args)
        .args(["-o", path])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_limit_below_the_windows_is_refused_up_front_with_the_size_needed() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    synth(vol.to_str().unwrap(), &["box", "--dims", "512,512,8"]);
    let mesh = dir.path().join("m.ply");
    let plan = memory_plan(
        &Grid::new([512, 512, 8], [1.0; 3]),
        &ExtractParams::default(),
    );
    let out = crease()
        .args(["extract", vol.to_str().unwrap(), "--iso", "15500", "-o"])
        .arg(&mesh)
        .args(["--memory-limit", "60M"])
        .output()
        .unwrap();
    let needed = format!("give at least {}M", plan.total_bytes.div_ceil(1 << 20));
    assert_clean_failure(
        &out,
        2,
        &["--memory-limit 60M is too small", "512x512", &needed],
    );
    assert!(!mesh.exists(), "no output after a refusal");
    // Exactly the size named is accepted.
    let ok = crease()
        .args(["extract", vol.to_str().unwrap(), "--iso", "15500", "-o"])
        .arg(&mesh)
        .args([
            "--quiet",
            "--memory-limit",
            &needed["give at least ".len()..],
        ])
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    // Malformed sizes are usage errors.
    for bad in ["-5M", "lots", "0"] {
        let out = crease()
            .args(["extract", vol.to_str().unwrap(), "--iso", "15500", "-o"])
            .arg(&mesh)
            .args(["--memory-limit", bad])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--memory-limit {bad}");
    }
}

#[test]
fn a_stdin_run_stays_below_its_memory_limit() {
    let dims = "512,512,256";
    let limit = 120u64 << 20;
    let mut synth = crease()
        .args([
            "synth", "block", "--dims", dims, "--rotate", "45,45,0", "-o", "-",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("m.ply");
    let edges = dir.path().join("e.ply");
    let mut ex = crease()
        .args([
            "extract", "-", "--dims", dims, "--dtype", "u16", "--iso", "15500",
        ])
        .arg("-o")
        .arg(&mesh)
        .arg("--edges")
        .arg(&edges)
        .args(["--quiet", "--memory-limit", "120M"])
        .stdin(synth.stdout.take().unwrap())
        .spawn()
        .unwrap();
    let me = wait_measured(&mut ex);
    assert_eq!(wait_measured(&mut synth).code, 0);
    assert_eq!(me.code, 0);
    eprintln!(
        "peak RSS {} MB under a 120 MiB limit",
        me.max_rss_bytes >> 20
    );
    // Measured, max of 3 runs: 64.4 MB (61.4 MiB), about half the limit; the
    // limit itself is the bound this test holds the run to.
    assert!(
        me.max_rss_bytes < limit,
        "peak {} > limit {limit}",
        me.max_rss_bytes
    );
    assert!(mesh.exists() && edges.exists());
}

#[test]
fn an_outgrown_sharp_vertex_table_stops_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    synth(
        vol.to_str().unwrap(),
        &["block", "--dims", "64,64,64", "--rotate", "45,45,0"],
    );
    let plan = memory_plan(
        &Grid::new([64, 64, 64], [1.0; 3]),
        &ExtractParams::default(),
    );
    // Room for about 50 sharp candidates beside the windows.
    let limit = (plan.total_bytes + 2000).to_string();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let mesh = dir.path().join("m.ply");
    let out = crease()
        .args(["extract", vol.to_str().unwrap(), "--iso", "15500", "-o"])
        .arg(&mesh)
        .args(["--memory-limit", &limit, "--temp-dir"])
        .arg(&tmp)
        .output()
        .unwrap();
    assert_clean_failure(
        &out,
        1,
        &["outgrew the memory limit", "raise --memory-limit"],
    );
    assert!(!mesh.exists(), "no partial mesh");
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "temporary files left"
    );
}
