//! Regression tests for crashes, hangs and leaks found while hardening (fuzzing
//! and fault injection), each with the input that triggered it.

use crease::output::AtomicFile;
use std::io::Write;

/// Found by fault injection: when the final rename failed (the destination had
/// become a directory during the run), `commit` returned the error but left its
/// hidden temporary file behind.
#[test]
fn failed_commit_removes_its_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("m.ply");
    let mut f = AtomicFile::create(&dest).unwrap();
    f.write_all(b"mesh bytes").unwrap();
    std::fs::create_dir(&dest).unwrap();
    std::fs::write(dest.join("keep"), b"x").unwrap(); // a non-empty directory
    assert!(f.commit().is_err());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["m.ply"], "only the directory remains");
}
