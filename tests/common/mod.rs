//! Helpers shared by the integration tests: the binary, peak-RSS measurement of
//! child processes, and the reference data folder.
#![allow(dead_code)]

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

/// Exit status and peak resident memory of a finished child.
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// Exit code (or 128 + signal).
    pub code: i32,
    /// Peak resident set size in bytes (`ru_maxrss`).
    pub max_rss_bytes: u64,
}

/// Waits for `child` and returns its exit code and its own peak RSS, measured by
/// the kernel (`wait4`'s rusage covers exactly this process).
pub fn wait_measured(child: &mut Child) -> Measured {
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: a zeroed rusage is a valid value for wait4 to fill in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `pid` is our own unreaped child; both pointers are valid for writes.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4 failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Measured {
        code,
        max_rss_bytes: usage.ru_maxrss as u64 * 1024,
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
