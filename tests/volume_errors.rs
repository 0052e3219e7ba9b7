//! Every way an input can be wrong gives `Error::Input` (or `Error::Usage` for
//! missing flags) naming the file and the problem — never a panic.

use crease::volume::sample::encode;
use crease::volume::{open, Dtype, Endian, RawLayout, SliceSource};
use crease::Error;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Opens `path` and reads every slice; returns the first error.
fn first_error(path: &Path, layout: &RawLayout) -> Error {
    let p = path.to_str().unwrap();
    let mut src: Box<dyn SliceSource> = match open(p, layout) {
        Ok(s) => s,
        Err(e) => return e,
    };
    let info = src.info().clone();
    let mut slice = vec![0f32; info.grid.slice_len() * info.components];
    for _ in 0..info.grid.dims[2] {
        if let Err(e) = src.next_slice(&mut slice) {
            return e;
        }
    }
    panic!("{p}: read without error")
}

/// Asserts an `Error::Input` about a file named `file` whose message has every `part`.
fn assert_input(e: Error, file: &str, parts: &[&str]) {
    match &e {
        Error::Input { path, msg } => {
            assert!(
                path.ends_with(file),
                "error names {path}, not {file}: {msg}"
            );
            for part in parts {
                assert!(msg.contains(part), "'{part}' missing from: {msg}");
            }
        }
        other => panic!("expected Error::Input about {file}, got {other:?}"),
    }
    assert_eq!(e.exit_code(), 2);
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A NRRD header (attached, blank line included) with `fields` after the magic.
fn nrrd(fields: &str) -> String {
    format!("NRRD0004\n{fields}\n")
}

const GOOD: &str = "type: uint16\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n";

/// 24 u16 samples of 0..24.
fn data_u16() -> Vec<u8> {
    let v: Vec<f32> = (0..24).map(|i| i as f32).collect();
    let mut b = Vec::new();
    encode(&v, Dtype::U16, Endian::Little, &mut b);
    b
}

fn attached(dir: &Path, name: &str, fields: &str, data: &[u8]) -> PathBuf {
    write(dir, name, &[nrrd(fields).as_bytes(), data].concat())
}

fn none() -> RawLayout {
    RawLayout::default()
}

#[test]
fn good_header_reads_so_the_failures_below_are_the_fields() {
    let dir = tempfile::tempdir().unwrap();
    let p = attached(dir.path(), "good.nrrd", GOOD, &data_u16());
    assert!(open(p.to_str().unwrap(), &none()).is_ok());
}

#[test]
fn truncated_uncompressed_data_is_detected_up_front_with_both_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let data = data_u16();
    let p = attached(dir.path(), "short.nrrd", GOOD, &data[..40]);
    let header = nrrd(GOOD).len();
    let e = open(p.to_str().unwrap(), &none()).err().unwrap();
    assert_input(
        e,
        "short.nrrd",
        &["truncated", "48 bytes", &format!("{} bytes", header + 40)],
    );
    // Detached data file, and MetaImage.
    write(dir.path(), "short.raw", &data[..47]);
    let p = write(
        dir.path(),
        "short.nhdr",
        format!("NRRD0004\n{GOOD}data file: short.raw\n").as_bytes(),
    );
    assert_input(
        first_error(&p, &none()),
        "short.raw",
        &["truncated", "48", "47"],
    );
    let h = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nElementDataFile = short.raw\n";
    let p = write(dir.path(), "short.mhd", h.as_bytes());
    assert_input(
        first_error(&p, &none()),
        "short.raw",
        &["truncated", "48", "47"],
    );
}

#[test]
fn truncated_compressed_streams_name_the_slice() {
    let dir = tempfile::tempdir().unwrap();
    let data = data_u16();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&data[..30]).unwrap(); // a complete gzip stream of too few bytes
    let fields = GOOD.replace("encoding: raw", "encoding: gzip");
    let p = attached(dir.path(), "short_gz.nrrd", &fields, &gz.finish().unwrap());
    assert_input(
        first_error(&p, &none()),
        "short_gz.nrrd",
        &["truncated", "gzip", "z-slice 1 of 2"],
    );
    // A zstd stream cut in the middle.
    let big: Vec<u8> = (0..20000u32)
        .flat_map(|i| (i.wrapping_mul(2654435761) >> 7).to_le_bytes())
        .collect();
    let z = zstd::encode_all(&big[..], 3).unwrap();
    let p = write(dir.path(), "cut.raw.zst", &z[..z.len() / 2]);
    let layout = RawLayout {
        dims: Some([100, 100, 8]),
        dtype: Some(Dtype::U8),
        ..none()
    };
    assert_input(
        first_error(&p, &layout),
        "cut.raw.zst",
        &["zstd", "z-slice"],
    );
}

#[test]
fn missing_and_invalid_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let no_sizes = GOOD.replace("sizes: 4 3 2\n", "");
    let p = attached(dir.path(), "nosizes.nrrd", &no_sizes, &data_u16());
    assert_input(
        first_error(&p, &none()),
        "nosizes.nrrd",
        &["missing 'sizes'"],
    );
    let p = attached(
        dir.path(),
        "badsizes.nrrd",
        &GOOD.replace("4 3 2", "4 three 2"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "badsizes.nrrd",
        &["sizes", "'three'"],
    );
    let p = attached(
        dir.path(),
        "count.nrrd",
        &GOOD.replace("4 3 2", "4 3"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "count.nrrd",
        &["2 values", "dimension"],
    );
    let p = attached(
        dir.path(),
        "vec.nrrd",
        &GOOD.replace("dimension: 3\nsizes: 4 3 2", "dimension: 4\nsizes: 2 4 3 1"),
        b"",
    );
    assert_input(first_error(&p, &none()), "vec.nrrd", &["size 3"]);
    let h = "NDims = 3\nDimSize = 4 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "dims.mha", h.as_bytes());
    assert_input(first_error(&p, &none()), "dims.mha", &["DimSize"]);
}

#[test]
fn unknown_and_unsupported_types() {
    let dir = tempfile::tempdir().unwrap();
    let p = attached(
        dir.path(),
        "t.nrrd",
        &GOOD.replace("uint16", "complex"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "t.nrrd",
        &["unknown type 'complex'"],
    );
    let p = attached(
        dir.path(),
        "t64.nrrd",
        &GOOD.replace("uint16", "long long"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "t64.nrrd",
        &["64-bit", "not supported"],
    );
    let h = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_QUAD\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "t.mha", h.as_bytes());
    assert_input(first_error(&p, &none()), "t.mha", &["unknown ElementType"]);
}

#[test]
fn dims_that_do_not_match_a_raw_file_name_both_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "v.raw", &data_u16());
    for (dims, header) in [([4, 3, 3], 0), ([4, 3, 1 + 1], 4), ([2, 3, 2], 0)] {
        let layout = RawLayout {
            dims: Some(dims),
            dtype: Some(Dtype::U16),
            header_bytes: Some(header),
            ..none()
        };
        let need = header + dims.iter().product::<usize>() as u64 * 2;
        assert_input(
            first_error(&p, &layout),
            "v.raw",
            &["48 bytes", &format!("{need} bytes")],
        );
    }
    // A compressed raw file holding more than the dims say.
    let p = write(
        dir.path(),
        "v.raw.zst",
        &zstd::encode_all(&data_u16()[..], 3).unwrap(),
    );
    let layout = RawLayout {
        dims: Some([2, 3, 2]),
        dtype: Some(Dtype::U16),
        ..none()
    };
    assert_input(first_error(&p, &layout), "v.raw.zst", &["more data"]);
}

#[test]
fn non_axis_aligned_directions_and_transforms_say_why() {
    let dir = tempfile::tempdir().unwrap();
    let f = format!("{GOOD}space directions: (0.7,0.7,0) (-0.7,0.7,0) (0,0,1)\n");
    let p = attached(dir.path(), "rot.nrrd", &f, &data_u16());
    assert_input(
        first_error(&p, &none()),
        "rot.nrrd",
        &["not axis-aligned", "unsupported"],
    );
    let h = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "rot.mha", &[h.as_bytes(), &data_u16()].concat());
    assert_input(
        first_error(&p, &none()),
        "rot.mha",
        &["not the identity", "not supported"],
    );
}

#[test]
fn corrupt_gzip_and_zstd_streams() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<u8> = (0..40000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    let layout = RawLayout {
        dims: Some([200, 100, 2]),
        dtype: Some(Dtype::U8),
        ..none()
    };
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&data).unwrap();
    let mut gz = gz.finish().unwrap();
    let mid = gz.len() / 2;
    gz[mid..mid + 64].fill(0xff);
    let p = write(dir.path(), "bad.raw.gz", &gz);
    assert_input(
        first_error(&p, &layout),
        "bad.raw.gz",
        &["corrupt gzip stream"],
    );
    // A flipped byte that still inflates: the CRC check in the trailer catches it.
    let mut gz2 = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::none());
    gz2.write_all(&data).unwrap();
    let mut gz2 = gz2.finish().unwrap();
    let mid = gz2.len() / 2;
    gz2[mid] ^= 0x55;
    let p = write(dir.path(), "crc.raw.gz", &gz2);
    assert_input(
        first_error(&p, &layout),
        "crc.raw.gz",
        &["corrupt gzip stream"],
    );
    // zstd: garbage in compressed blocks (compressible data).
    let smooth: Vec<u8> = (0..40000u32).map(|i| ((i / 97) % 7) as u8 * 30).collect();
    let mut z = zstd::encode_all(&smooth[..], 3).unwrap();
    let mid = z.len() / 2;
    z[mid..mid + 16].fill(0xa5);
    let p = write(dir.path(), "bad.raw.zst", &z);
    assert_input(
        first_error(&p, &layout),
        "bad.raw.zst",
        &["corrupt zstd stream"],
    );
    // zstd with a frame checksum (as VolumeWriter writes): a flipped byte in a
    // stored block is caught by the checksum.
    let mut enc = zstd::stream::write::Encoder::new(Vec::new(), 3).unwrap();
    enc.include_checksum(true).unwrap();
    enc.write_all(&data).unwrap();
    let mut z = enc.finish().unwrap();
    let mid = z.len() / 2;
    z[mid] ^= 0x55;
    let p = write(dir.path(), "sum.raw.zst", &z);
    assert_input(
        first_error(&p, &layout),
        "sum.raw.zst",
        &["corrupt zstd stream"],
    );
    // Not a gzip stream at all, behind a NRRD header.
    let p = attached(
        dir.path(),
        "notgz.nrrd",
        &GOOD.replace("encoding: raw", "encoding: gzip"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "notgz.nrrd",
        &["corrupt gzip stream"],
    );
}

#[test]
fn thin_volumes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = attached(
        dir.path(),
        "thin.nrrd",
        &GOOD.replace("4 3 2", "4 3 1"),
        &data_u16(),
    );
    assert_input(
        first_error(&p, &none()),
        "thin.nrrd",
        &["at least 2 samples along each axis"],
    );
    let p = write(dir.path(), "thin.raw", &[0u8; 4]);
    let layout = RawLayout {
        dims: Some([4, 1, 1]),
        dtype: Some(Dtype::U8),
        ..none()
    };
    assert_input(
        first_error(&p, &layout),
        "thin.raw",
        &["at least 2 samples"],
    );
}

#[test]
fn dims_overflowing_64_bits_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sizes = "sizes: 4294967296 4294967296 2";
    let p = attached(
        dir.path(),
        "huge.nrrd",
        &GOOD.replace("sizes: 4 3 2", sizes),
        &data_u16(),
    );
    assert_input(first_error(&p, &none()), "huge.nrrd", &["overflow 64 bits"]);
    let h = "NDims = 3\nDimSize = 18446744073709551615 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "huge.mha", h.as_bytes());
    assert_input(first_error(&p, &none()), "huge.mha", &["overflow"]);
    // Big but not overflowing: refused up front as truncated, never allocated.
    let p = attached(
        dir.path(),
        "big.nrrd",
        &GOOD.replace("sizes: 4 3 2", "sizes: 100000 100000 100000"),
        &data_u16(),
    );
    assert_input(first_error(&p, &none()), "big.nrrd", &["truncated"]);
    // Huge slices promised by a short gzip stream: the slice buffer is reserved,
    // not filled, so this fails fast on the truncation instead of using 400 MB.
    let fields = GOOD
        .replace("sizes: 4 3 2", "sizes: 20000 20000 2")
        .replace("raw", "gzip");
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&data_u16()).unwrap();
    let p = attached(dir.path(), "bigslice.nrrd", &fields, &gz.finish().unwrap());
    assert_input(
        first_error(&p, &none()),
        "bigslice.nrrd",
        &["truncated", "z-slice 0 of 2"],
    );
}

#[test]
fn zero_negative_and_nan_spacing_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (i, sp) in [
        "spacings: 1 0 1",
        "spacings: 1 1 -2",
        "spacings: nan 1 1",
        "space directions: (1,0,0) (0,0,0) (0,0,1)",
    ]
    .iter()
    .enumerate()
    {
        let name = format!("sp{i}.nrrd");
        let p = attached(dir.path(), &name, &format!("{GOOD}{sp}\n"), &data_u16());
        assert_input(first_error(&p, &none()), &name, &["spacing"]);
    }
    let h = "NDims = 3\nDimSize = 4 3 2\nElementSpacing = 1 1 0\nElementType = MET_USHORT\nElementDataFile = LOCAL\n";
    let p = write(dir.path(), "sp.mha", &[h.as_bytes(), &data_u16()].concat());
    assert_input(first_error(&p, &none()), "sp.mha", &["spacing along z"]);
    // A bad --spacing override is a usage error.
    let p = attached(dir.path(), "ok.nrrd", GOOD, &data_u16());
    let layout = RawLayout {
        spacing: Some([1.0, f64::NAN, 1.0]),
        ..none()
    };
    assert!(matches!(
        first_error(&p, &layout),
        Error::Input { .. } | Error::Usage(_)
    ));
}

#[test]
fn missing_data_file_and_missing_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "lost.nhdr",
        format!("NRRD0004\n{GOOD}data file: lost.raw\n").as_bytes(),
    );
    assert_input(
        first_error(&p, &none()),
        "lost.raw",
        &["not found", "lost.nhdr"],
    );
    let h = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nElementDataFile = gone.raw\n";
    let p = write(dir.path(), "gone.mhd", h.as_bytes());
    assert_input(first_error(&p, &none()), "gone.raw", &["not found"]);
    let p = dir.path().join("nothing.nrrd");
    assert_input(first_error(&p, &none()), "nothing.nrrd", &["not found"]);
    let e = open(dir.path().to_str().unwrap(), &none()).err().unwrap();
    assert_input(
        e,
        dir.path().file_name().unwrap().to_str().unwrap(),
        &["directory"],
    );
    let p = dir.path().join("nothing.raw");
    let layout = RawLayout {
        dims: Some([2, 2, 2]),
        dtype: Some(Dtype::U8),
        ..none()
    };
    assert_input(first_error(&p, &layout), "nothing.raw", &["not found"]);
}

#[test]
fn bad_magic_and_headers_that_are_not_text() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "magic.nrrd", b"NRRX0004\ntype: float\n");
    assert_input(
        first_error(&p, &none()),
        "magic.nrrd",
        &["bad magic", "NRRX0004"],
    );
    let p = write(dir.path(), "v9.nrrd", b"NRRD0009\n");
    assert_input(
        first_error(&p, &none()),
        "v9.nrrd",
        &["unsupported NRRD version"],
    );
    let p = write(dir.path(), "empty.nhdr", b"");
    assert_input(first_error(&p, &none()), "empty.nhdr", &["bad magic"]);
    // Binary bytes where header lines should be (no blank line before the data).
    let p = write(
        dir.path(),
        "bin.nrrd",
        &[
            b"NRRD0004\ntype: uint16\n".as_slice(),
            &[0, 159, 146, 150, 10],
        ]
        .concat(),
    );
    assert_input(first_error(&p, &none()), "bin.nrrd", &["not text"]);
    let p = write(dir.path(), "bin.mha", &[0x89, b'P', b'N', b'G', 0, 1, 2]);
    assert_input(first_error(&p, &none()), "bin.mha", &["not text"]);
    let p = write(dir.path(), "words.mhd", b"this is not a header\n");
    assert_input(
        first_error(&p, &none()),
        "words.mhd",
        &["not 'Key = Value'"],
    );
    // An attached header that never ends.
    let p = write(dir.path(), "noend.nrrd", nrrd(GOOD).trim_end().as_bytes());
    assert_input(first_error(&p, &none()), "noend.nrrd", &["no sample data"]);
}

#[test]
fn unsupported_encodings_and_file_lists() {
    let dir = tempfile::tempdir().unwrap();
    for (i, enc) in ["bzip2", "ascii", "hex"].iter().enumerate() {
        let name = format!("enc{i}.nrrd");
        let p = attached(
            dir.path(),
            &name,
            &GOOD.replace("encoding: raw", &format!("encoding: {enc}")),
            b"",
        );
        assert_input(first_error(&p, &none()), &name, &[enc, "not supported"]);
    }
    for (i, df) in ["LIST", "slice%03d.raw 1 2 1"].iter().enumerate() {
        let name = format!("list{i}.nhdr");
        let p = write(
            dir.path(),
            &name,
            format!("NRRD0004\n{GOOD}data file: {df}\n").as_bytes(),
        );
        assert_input(first_error(&p, &none()), &name, &["not supported yet"]);
    }
    // MetaImage LIST is read (tests/formats_ct.rs); one without its file names is not.
    let h = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nElementDataFile = LIST\n";
    let p = write(dir.path(), "list.mhd", h.as_bytes());
    assert_input(
        first_error(&p, &none()),
        "list.mhd",
        &["LIST", "names 0 slice files"],
    );
    let p = attached(
        dir.path(),
        "skipgz.nrrd",
        &GOOD.replace("encoding: raw", "encoding: gzip\nbyte skip: -1"),
        b"",
    );
    assert_input(first_error(&p, &none()), "skipgz.nrrd", &["byte skip"]);
    let p = write(
        dir.path(),
        "noend.mha",
        b"NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\n",
    );
    assert_input(
        first_error(&p, &none()),
        "noend.mha",
        &["missing 'ElementDataFile'"],
    );
}

#[test]
fn raw_inputs_name_the_missing_flag() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "v.raw", &data_u16());
    let e = first_error(&p, &none());
    assert!(
        matches!(&e, Error::Usage(m) if m.contains("--dims") && m.contains("v.raw")),
        "{e}"
    );
    let layout = RawLayout {
        dims: Some([4, 3, 2]),
        ..none()
    };
    let e = first_error(&p, &layout);
    assert!(
        matches!(&e, Error::Usage(m) if m.contains("--dtype")),
        "{e}"
    );
    let e = open("-", &none()).err().unwrap();
    assert!(matches!(&e, Error::Usage(m) if m.contains("--dims")), "{e}");
}

#[test]
fn extra_slices_requested_are_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = attached(dir.path(), "ok.nrrd", GOOD, &data_u16());
    let mut src = open(p.to_str().unwrap(), &none()).unwrap();
    let mut slice = vec![0f32; 12];
    src.next_slice(&mut slice).unwrap();
    assert!(src.next_slice(&mut [0f32; 5]).is_err(), "wrong buffer size");
    src.next_slice(&mut slice).unwrap();
    assert_eq!(slice, (12..24).map(|v| v as f32).collect::<Vec<_>>());
    assert!(src.next_slice(&mut slice).is_err(), "past the last slice");
}
