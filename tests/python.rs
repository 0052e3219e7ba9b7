//! The Python package's pytest suite (`python/tests`), run by `cargo test`.
//!
//! Builds a throwaway virtual environment at `target/pytest-venv` (reused
//! while complete: a marker file names what was installed), installs maturin,
//! dask.distributed, numpy, pytest, scikit-image and trimesh from PyPI, builds the package's wheel with
//! maturin into `target/python-wheels` (cargo's cache in `target/python`),
//! installs it, and runs pytest outside the source tree against the crease
//! binary this build made. Needs `python3` (or `$CREASE_PYTHON`) with the
//! `venv` module, and PyPI the first time; fails with the reason otherwise.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// What the virtual environment must hold; a change reinstalls it.
const REQUIREMENTS: &[&str] = &[
    "maturin>=1.7,<2",
    "distributed",
    "numpy",
    "pytest",
    "scikit-image",
    "trimesh",
];

fn target_dir() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target>/tmp.
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("target dir")
        .to_path_buf()
}

fn run(what: &str, cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The venv's interpreter, creating and filling the venv unless it is complete.
fn venv(target: &Path) -> PathBuf {
    let dir = target.join("pytest-venv");
    let python = dir.join("bin").join("python");
    let marker = dir.join(".crease-requirements");
    let wanted = REQUIREMENTS.join("\n");
    if python.exists() && std::fs::read_to_string(&marker).ok().as_deref() == Some(&wanted) {
        return python;
    }
    let base = std::env::var("CREASE_PYTHON").unwrap_or_else(|_| "python3".into());
    let found = Command::new(&base).arg("--version").output();
    assert!(
        found.is_ok_and(|o| o.status.success()),
        "the Python tests need {base} (set CREASE_PYTHON to another interpreter): not found"
    );
    let _ = std::fs::remove_dir_all(&dir);
    run(
        "creating the test venv",
        Command::new(&base).args(["-m", "venv"]).arg(&dir),
    );
    run(
        "pip install of the test requirements",
        Command::new(&python)
            .args(["-m", "pip", "install", "-q", "--disable-pip-version-check"])
            .args(REQUIREMENTS),
    );
    std::fs::write(&marker, wanted).expect("write the venv marker");
    python
}

#[test]
fn python_package_pytest_suite() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = target_dir();
    let python = venv(&target);
    let bin = python.parent().expect("venv bin");
    let wheels = target.join("python-wheels");
    let _ = std::fs::remove_dir_all(&wheels);
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    run(
        "maturin build of python/",
        Command::new(bin.join("maturin"))
            .args(["build", "--release", "--quiet", "-m"])
            .arg(root.join("python").join("Cargo.toml"))
            .arg("-o")
            .arg(&wheels)
            .arg("--interpreter")
            .arg(&python)
            .env("CARGO_TARGET_DIR", target.join("python"))
            .env("PATH", &path),
    );
    let wheel = std::fs::read_dir(&wheels)
        .expect("wheel folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "whl"))
        .expect("maturin wrote no wheel");
    run(
        "pip install of the wheel",
        Command::new(&python)
            .args(["-m", "pip", "install", "-q", "--disable-pip-version-check"])
            .args(["--force-reinstall", "--no-deps"])
            .arg(&wheel),
    );
    // From outside the source tree, so `import crease` is the installed wheel.
    let work = target.join("tmp");
    std::fs::create_dir_all(&work).expect("target/tmp");
    let out = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root.join("python").join("tests"))
        .current_dir(&work)
        .env("CREASE_BIN", env!("CARGO_BIN_EXE_crease"))
        .env("PATH", &path)
        .output()
        .expect("run pytest");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "pytest failed:\n{text}");
    eprintln!("{}", text.lines().last().unwrap_or_default());
}
