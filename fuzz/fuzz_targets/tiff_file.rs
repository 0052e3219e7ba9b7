//! A TIFF file of arbitrary bytes through crease's TIFF input (the IFD
//! directory walk, tags, strips/tiles, decompression): `open` returns a volume
//! or an error, reading its slices returns data or an error, never a panic.
#![no_main]

use crease::volume::{open, RawLayout};
use libfuzzer_sys::fuzz_target;
use std::io::Write;

fuzz_target!(|data: &[u8]| {
    let Ok(dir) = tempfile::tempdir() else { return };
    let path = dir.path().join("in.tif");
    let Ok(mut f) = std::fs::File::create(&path) else { return };
    if f.write_all(data).is_err() {
        return;
    }
    drop(f);
    let Ok(mut src) = open(path.to_str().unwrap_or_default(), &RawLayout::default()) else {
        return;
    };
    let g = src.info().grid;
    let n = g.slice_len().saturating_mul(src.info().components);
    // Reading a huge claimed slice is the allocator's business, not the parser's.
    if n == 0 || n > 1 << 22 || g.dims[2] > 64 {
        return;
    }
    let mut buf = vec![0f32; n];
    for _ in 0..g.dims[2] {
        if src.next_slice(&mut buf).is_err() {
            break;
        }
    }
});
