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

/// Runs `f` on a thread and fails the test if it takes longer than `secs`.
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .expect("hang: no answer in time")
}

/// Reads a PLY to its end: the vertex count, then the triangle count, or the error.
fn read_all(bytes: &'static [u8]) -> crease::Result<(u64, u64)> {
    let mut r = crease::mesh::PlyReader::new(std::io::Cursor::new(bytes), "fuzz.ply")?;
    let (mut v, mut t) = (0, 0);
    while r.next_vertex()?.is_some() {
        v += 1;
    }
    while r.next_triangle()?.is_some() {
        t += 1;
    }
    Ok((v, t))
}

/// Found by the `ply_reader` fuzz target (a timeout): an element of 4·10⁹
/// records with no properties before the vertex element. Its records take no
/// bytes, so skipping them one by one looped 4·10⁹ times on a 326-byte file.
#[test]
fn ply_element_without_properties_is_skipped_at_once() {
    let bytes = include_bytes!("data/fuzz-ply-empty-element-hang.ply");
    let r = within(10, move || read_all(bytes));
    // The file is garbage after the header: an input error, quickly.
    assert!(matches!(r, Err(crease::Error::Input { .. })), "{r:?}");
    // The same shape with a valid body reads fine.
    let good: &'static [u8] = b"ply\nformat ascii 1.0\nelement marker 4000000000\n\
        element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n\
        0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    assert_eq!(within(10, move || read_all(good)).unwrap(), (3, 1));
}
