//! Helpers shared by the integration tests: the binary, peak-RSS measurement of
//! child processes, and the reference data folder.
#![allow(dead_code)]

pub mod dicom_write;
pub mod vtp;

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};

/// A `Command` for the crease binary built by cargo for these tests.
pub fn crease() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crease"))
}

/// Runs crease with `args`, capturing stdout and stderr.
pub fn run(args: &[&str]) -> Output {
    crease()
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the crease binary runs")
}

/// ScalarTest over the whole 5×5×5 box, without the curvature share and the
/// minimum plane count, directions from central differences (the defaults
/// before session 10): tests of cases found then pin it, so each keeps the
/// phenomenon it guards.
pub const BOX_WINDOW: [&str; 8] = [
    "--scalar-ball",
    "0",
    "--max-curvature-share",
    "0",
    "--min-sharp-planes",
    "0",
    "--gradient-direction",
    "central",
];

/// Gradient directions from central differences (the defaults before
/// session 12, when the erf fit came): tests of cases found before pin it.
pub const CENTRAL_DIRECTIONS: [&str; 2] = ["--gradient-direction", "central"];

/// Runs crease with `args`, which must succeed (else the test fails with its
/// stderr), and returns its output.
pub fn run_ok(args: &[&str]) -> Output {
    run_ok_env(args, &[])
}

/// [`run_ok`] with extra environment variables.
pub fn run_ok_env(args: &[&str], env: &[(&str, &std::ffi::OsStr)]) -> Output {
    let out = crease()
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .output()
        .expect("the crease binary runs");
    assert!(
        out.status.success(),
        "crease {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs crease with `args`, which must succeed (else the test fails with its
/// stderr), and returns the JSON it wrote to `report` (the run's `--report`).
pub fn run_for_report(args: &[&str], report: &std::path::Path) -> serde_json::Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "crease {}: {}",
        args.first().copied().unwrap_or(""),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(report).expect("the run wrote its report");
    serde_json::from_str(&text).expect("the report is JSON")
}

/// Exit status and peak resident memory of a finished child.
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// Exit code (or 128 + signal).
    pub code: i32,
    /// Peak resident set size in bytes: the child's own `VmHWM`, polled while
    /// it runs (see [`wait_measured`]).
    pub max_rss_bytes: u64,
}

/// The `VmHWM` (peak resident set of the current image) of process `pid`, in
/// bytes; `None` once it has exited.
fn vm_hwm(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Waits for `child` and returns its exit code and its own peak RSS.
///
/// `wait4`'s `ru_maxrss` is not the child's own: the test binary spawns it by
/// vfork, and at exec the kernel folds the shared (parent's) memory's high-water
/// mark into it, so a child spawned while another test of the same binary held
/// 30 MB reported 30 MB. The child's `VmHWM` belongs to its own image only; it
/// is polled every 2 ms until the child exits (it only grows, so the last
/// reading is the peak up to then), falling back to `ru_maxrss` if none was
/// read.
pub fn wait_measured(child: &mut Child) -> Measured {
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: a zeroed rusage is a valid value for wait4 to fill in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let mut hwm: Option<u64> = None;
    loop {
        if let Some(h) = vm_hwm(child.id()) {
            hwm = Some(hwm.map_or(h, |m| m.max(h)));
        }
        // SAFETY: `pid` is our own unreaped child; both pointers are valid for writes.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert_eq!(r, 0, "wait4 failed");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Measured {
        code,
        max_rss_bytes: hwm.unwrap_or(usage.ru_maxrss as u64 * 1024),
    }
}

/// `../shared/data` beside the repository. Absent, a test fails with a clear
/// message, or is skipped (`None`, said so) under `CREASE_SKIP_SHARED_DATA=1`.
pub fn shared_data(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if dir.is_dir() {
        return Some(dir);
    }
    // CI always has the folder: a missing one is a broken checkout, not a pass.
    if std::env::var_os("CREASE_SKIP_SHARED_DATA").is_some_and(|v| v == "1") {
        eprintln!(
            "SKIP {test}: reference data folder {} is absent (CREASE_SKIP_SHARED_DATA=1)",
            dir.display()
        );
        return None;
    }
    panic!(
        "{test} needs the reference data folder {}; it is absent. Run from a checkout \
         beside shared/, or set CREASE_SKIP_SHARED_DATA=1 to skip such tests locally",
        dir.display()
    );
}

/// Asserts a failed run exited with `code` and a clean, one-paragraph message
/// containing every string of `needles` — and no panic or backtrace.
pub fn assert_clean_failure(out: &Output, code: i32, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "exit code; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panic on stderr: {stderr}");
    assert!(
        !stderr.contains("RUST_BACKTRACE"),
        "backtrace hint: {stderr}"
    );
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}: {stderr}");
    }
}
