//! zstd slice decoding through the volume reader: a `.raw.zst` file holding the
//! fuzz bytes after the first 4 (dtype and dims from those, each axis 2–16),
//! opened with the raw-layout flags and read slice by slice.
#![no_main]

use crease::volume::{Dtype, Endian, RawLayout};
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    base.join(format!("crease-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let dims = [1, 2, 3].map(|i| 2 + (data[i] % 15) as usize);
    let layout = RawLayout {
        dims: Some(dims),
        dtype: Some(Dtype::ALL[(data[0] & 7) as usize]),
        endian: Some(if data[0] & 8 == 0 {
            Endian::Little
        } else {
            Endian::Big
        }),
        spacing: None,
        header_bytes: Some(((data[0] >> 4) & 3) as u64),
        series: None,
    };
    let path = scratch("v.raw.zst");
    std::fs::write(&path, &data[4..]).unwrap();
    let Ok(mut src) = crease::volume::open(path.to_str().unwrap(), &layout) else {
        return;
    };
    let mut out = vec![0f32; dims[0] * dims[1]];
    for _ in 0..dims[2] {
        if src.next_slice(&mut out).is_err() {
            return;
        }
    }
    assert!(src.next_slice(&mut out).is_err(), "no slice past the end");
});
