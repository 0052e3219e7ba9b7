//! gzip slice decoding through the volume reader: a NRRD header with
//! `encoding: gzip` (dtype and dims from the first 4 fuzz bytes, each axis 2–16)
//! in front of the remaining fuzz bytes, written to a file and read slice by
//! slice with `crease::volume::open`. Every slice decodes or the reader says why.
#![no_main]

use crease::volume::Dtype;
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use std::path::PathBuf;

const TYPES: [&str; 8] = [
    "uint8", "int8", "uint16", "int16", "uint32", "int32", "float", "double",
];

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
    let t = TYPES[(data[0] & 7) as usize];
    let endian = if data[0] & 8 == 0 { "little" } else { "big" };
    let dims = [1, 2, 3].map(|i| 2 + (data[i] % 15) as usize);
    let path = scratch("v.nrrd");
    let mut f = std::fs::File::create(&path).unwrap();
    write!(
        f,
        "NRRD0004\ntype: {t}\ndimension: 3\nsizes: {} {} {}\nendian: {endian}\nencoding: gzip\n\n",
        dims[0], dims[1], dims[2]
    )
    .unwrap();
    f.write_all(&data[4..]).unwrap();
    drop(f);
    let Ok(mut src) = crease::volume::open(path.to_str().unwrap(), &Default::default()) else {
        return;
    };
    assert_eq!(src.info().grid.dims, dims);
    assert!(Dtype::ALL.contains(&src.info().dtype));
    let mut out = vec![0f32; dims[0] * dims[1]];
    for _ in 0..dims[2] {
        if src.next_slice(&mut out).is_err() {
            return;
        }
    }
    assert!(src.next_slice(&mut out).is_err(), "no slice past the end");
});
