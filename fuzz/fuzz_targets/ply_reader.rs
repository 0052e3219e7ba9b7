//! The whole PLY reader over arbitrary bytes: header, then every vertex, then
//! every triangle, until the end or the first error — never a panic or a hang.
#![no_main]

use crease::mesh::PlyReader;
use libfuzzer_sys::fuzz_target;
use std::io::Cursor;

fuzz_target!(|data: &[u8]| {
    let Ok(mut r) = PlyReader::new(Cursor::new(data), "fuzz.ply") else {
        return;
    };
    let _ = (r.n_vertices(), r.n_faces(), r.has_sharp());
    loop {
        match r.next_vertex() {
            Ok(Some(_)) => {}
            Ok(None) => break,
            Err(_) => return,
        }
    }
    while let Ok(Some(t)) = r.next_triangle() {
        assert!(t.iter().all(|&i| (i as u64) < r.n_vertices()));
    }
});
