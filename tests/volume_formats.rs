//! Every input format read back value by value: volumes written by
//! `VolumeWriter` and by hand-written headers, every dtype × byte order, the
//! reference data in `../shared/data` (absent, a failure unless
//! CREASE_SKIP_SHARED_DATA=1), and
//! a property test of `SliceWindow::fill_to` over the readers.

mod common;

use crease::volume::bytes::OpenOptions;
use crease::volume::open::open_with;
use crease::volume::sample::encode;
use crease::volume::{
    open, Compression, Dtype, Endian, Grid, RawLayout, SliceSource, SliceWindow, VolumeWriter,
    WriteSpec,
};
use proptest::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

const DIMS: [usize; 3] = [5, 4, 3];

/// Values exactly representable in every dtype (0..=127), different per voxel.
fn pattern(dims: [usize; 3], components: usize) -> Vec<f32> {
    let n = dims[0] * dims[1] * dims[2] * components;
    (0..n).map(|i| ((i * 37 + 11) % 128) as f32).collect()
}

/// Reads every slice of `src` into one vector.
fn read_all(src: &mut dyn SliceSource) -> Vec<f32> {
    let info = src.info().clone();
    let len = info.grid.slice_len() * info.components;
    let mut all = Vec::new();
    let mut slice = vec![0f32; len];
    for _ in 0..info.grid.dims[2] {
        src.next_slice(&mut slice)
            .unwrap_or_else(|e| panic!("{}: {e}", info.path));
        all.extend_from_slice(&slice);
    }
    all
}

fn open_ok(path: &Path, layout: &RawLayout) -> Box<dyn SliceSource> {
    let p = path.to_str().unwrap();
    open(p, layout).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn raw_layout(dims: [usize; 3], dtype: Dtype, endian: Endian) -> RawLayout {
    RawLayout {
        dims: Some(dims),
        dtype: Some(dtype),
        endian: Some(endian),
        ..RawLayout::default()
    }
}

/// The nine containers of the round trip: (file name suffix, compression).
const CONTAINERS: [(&str, Compression); 9] = [
    (".nrrd", Compression::None),
    ("_gz.nrrd", Compression::Gzip),
    (".nhdr", Compression::None),
    ("_zst.nhdr", Compression::Zstd),
    ("_gz.nhdr", Compression::Gzip),
    (".mhd", Compression::None),
    (".mha", Compression::None),
    (".raw", Compression::None),
    (".raw.zst", Compression::Zstd),
];

fn write_with_writer(path: &Path, spec: WriteSpec, values: &[f32]) {
    let mut w = VolumeWriter::create(path.to_str().unwrap(), spec.clone()).unwrap();
    let n = spec.grid.slice_len() * spec.components;
    for s in values.chunks(n) {
        w.write_slice(s).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn writer_round_trip_every_dtype_byte_order_and_container() {
    let dir = tempfile::tempdir().unwrap();
    let values = pattern(DIMS, 1);
    let mut grid = Grid::new(DIMS, [0.5, 1.25, 2.0]);
    grid.origin = [1.0, -2.0, 3.5];
    for dtype in Dtype::ALL {
        for endian in [Endian::Little, Endian::Big] {
            for (suffix, compression) in CONTAINERS {
                let path = dir
                    .path()
                    .join(format!("v_{dtype}_{}{suffix}", endian.name()));
                let spec = WriteSpec {
                    grid,
                    dtype,
                    endian,
                    components: 1,
                    compression,
                };
                write_with_writer(&path, spec, &values);
                let is_raw = suffix.contains(".raw");
                let layout = if is_raw {
                    let mut l = raw_layout(DIMS, dtype, endian);
                    l.spacing = Some(grid.spacing);
                    l
                } else {
                    RawLayout::default()
                };
                let mut src = open_ok(&path, &layout);
                let info = src.info().clone();
                let what = format!("{} ({})", path.display(), info.format);
                assert_eq!(info.grid.dims, DIMS, "{what}");
                assert_eq!(info.grid.spacing, grid.spacing, "{what}");
                if !is_raw {
                    assert_eq!(info.grid.origin, grid.origin, "{what}");
                }
                assert_eq!(info.dtype, dtype, "{what}");
                if dtype.size() > 1 {
                    assert_eq!(info.endian, endian, "{what}");
                }
                assert_eq!(read_all(src.as_mut()), values, "{what}");
            }
        }
    }
}

#[test]
fn writer_round_trip_of_vector_fields() {
    let dir = tempfile::tempdir().unwrap();
    let values = pattern(DIMS, 3);
    for (suffix, compression) in [
        (".nrrd", Compression::None),
        (".nhdr", Compression::Zstd),
        (".mha", Compression::None),
    ] {
        let path = dir.path().join(format!("g{suffix}"));
        let spec = WriteSpec {
            grid: Grid::new(DIMS, [1.0, 2.0, 3.0]),
            dtype: Dtype::F32,
            endian: Endian::Big,
            components: 3,
            compression,
        };
        write_with_writer(&path, spec, &values);
        let mut src = open_ok(&path, &RawLayout::default());
        assert_eq!(src.info().components, 3);
        assert_eq!(src.info().grid.spacing, [1.0, 2.0, 3.0]);
        assert_eq!(read_all(src.as_mut()), values, "{suffix}");
    }
}

/// Sample bytes of `values` in `dtype`/`endian`.
fn sample_bytes(values: &[f32], dtype: Dtype, endian: Endian) -> Vec<u8> {
    let mut b = Vec::new();
    encode(values, dtype, endian, &mut b);
    b
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn zstd_bytes(bytes: &[u8]) -> Vec<u8> {
    zstd::encode_all(bytes, 3).unwrap()
}

/// Every NRRD spelling of each dtype, to rotate through in the hand-written headers.
fn nrrd_spellings(d: Dtype) -> &'static [&'static str] {
    match d {
        Dtype::U8 => &["uchar", "unsigned char", "uint8", "uint8_t"],
        Dtype::I8 => &["signed char", "int8", "int8_t"],
        Dtype::U16 => &[
            "ushort",
            "unsigned short",
            "uint16",
            "unsigned short int",
            "uint16_t",
        ],
        Dtype::I16 => &["short", "int16", "signed short", "short int", "int16_t"],
        Dtype::U32 => &["uint", "unsigned int", "uint32", "uint32_t"],
        Dtype::I32 => &["int", "int32", "signed int", "int32_t"],
        Dtype::F32 => &["float"],
        Dtype::F64 => &["double"],
    }
}

fn meta_type(d: Dtype) -> &'static str {
    match d {
        Dtype::U8 => "MET_UCHAR",
        Dtype::I8 => "MET_CHAR",
        Dtype::U16 => "MET_USHORT",
        Dtype::I16 => "MET_SHORT",
        Dtype::U32 => "MET_UINT",
        Dtype::I32 => "MET_INT",
        Dtype::F32 => "MET_FLOAT",
        Dtype::F64 => "MET_DOUBLE",
    }
}

/// A hand-written NRRD header for DIMS with spacing 0.5, 1, 2.
fn nrrd_text(type_name: &str, endian: Endian, encoding: &str, extra: &str) -> String {
    format!(
        "NRRD0005\n# hand written\r\ntype: {type_name}\ndimension: 3\nsizes: 5 4 3\n\
         space dimension: 3\nspace directions: (0.5,0,0) (0,1,0) (0,0,2)\n\
         space origin: (1,2,3)\nkinds: domain domain domain\nendian: {}\n\
         encoding: {encoding}\nmy key:=my: value\n{extra}",
        endian.name()
    )
}

/// A hand-written MetaImage header (CRLF, odd spacing around `=`, mixed case).
fn meta_text(dtype: Dtype, endian: Endian, extra: &str, data_file: &str) -> String {
    let msb = if endian == Endian::Big {
        "True"
    } else {
        "False"
    };
    format!(
        "ObjectType = Image\r\nNDims=3\r\nDimSize =  5 4 3\r\nelementspacing= 0.5 1 2\r\n\
         Offset = 1 2 3\r\nTransformMatrix = 1 0 0 0 1 0 0 0 1\r\nBinaryDataByteOrderMSB = {msb}\r\n\
         ElementType = {}\r\n{extra}ElementDataFile = {data_file}\r\n",
        meta_type(dtype)
    )
}

/// Writes the nine containers by hand for one dtype/endian; returns each path
/// with the raw layout to open it with.
fn hand_written(
    dir: &Path,
    dtype: Dtype,
    endian: Endian,
    data: &[u8],
) -> Vec<(PathBuf, RawLayout)> {
    let tag = format!("{dtype}_{}", endian.name());
    let names = nrrd_spellings(dtype);
    let ty = |i: usize| names[i % names.len()];
    let put = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let cat = |a: String, b: &[u8]| [a.as_bytes(), b].concat();
    let none = RawLayout::default();
    let mut out = Vec::new();
    // .nrrd raw: attached, 2 skipped lines then 3 skipped bytes.
    let h = nrrd_text(ty(0), endian, "raw", "line skip: 2\nbyte skip: 3\n\n");
    let body = [b"line one\nline two\nabc".as_slice(), data].concat();
    out.push((put(&format!("a_{tag}.nrrd"), &cat(h, &body)), none.clone()));
    // .nrrd gzip: attached.
    let h = nrrd_text(ty(1), endian, "gz", "\n");
    out.push((
        put(&format!("b_{tag}.nrrd"), &cat(h, &gzip(data))),
        none.clone(),
    ));
    // .nhdr raw: data at the end of a data file with a junk prefix.
    put(
        &format!("c_{tag}.dat"),
        &[b"JUNK".as_slice(), data].concat(),
    );
    let h = nrrd_text(
        ty(2),
        endian,
        "raw",
        &format!("byte skip: -1\ndatafile: c_{tag}.dat\n"),
    );
    out.push((put(&format!("c_{tag}.nhdr"), h.as_bytes()), none.clone()));
    // .nhdr + .raw.zst.
    put(&format!("d_{tag}.raw.zst"), &zstd_bytes(data));
    let h = nrrd_text(
        ty(3),
        endian,
        "raw",
        &format!("data file: d_{tag}.raw.zst\n"),
    );
    out.push((put(&format!("d_{tag}.nhdr"), h.as_bytes()), none.clone()));
    // .nhdr gzip, with a decoded byte skip.
    let pre = [b"0123456".as_slice(), data].concat();
    put(&format!("e_{tag}.raw.gz"), &gzip(&pre));
    let h = nrrd_text(
        ty(4),
        endian,
        "gzip",
        &format!("byte skip: 7\ndata file: e_{tag}.raw.gz\n"),
    );
    out.push((put(&format!("e_{tag}.nhdr"), h.as_bytes()), none.clone()));
    // .mhd with HeaderSize in its data file.
    put(&format!("f_{tag}.img"), &[b"HDR".as_slice(), data].concat());
    let h = meta_text(dtype, endian, "HeaderSize = 3\r\n", &format!("f_{tag}.img"));
    out.push((put(&format!("f_{tag}.mhd"), h.as_bytes()), none.clone()));
    // .mha: LOCAL zlib-compressed data.
    let h = meta_text(dtype, endian, "CompressedData = True\r\n", "LOCAL");
    out.push((
        put(&format!("g_{tag}.mha"), &cat(h, &zlib(data))),
        none.clone(),
    ));
    // raw with a header of 10 bytes.
    let mut layout = raw_layout(DIMS, dtype, endian);
    layout.header_bytes = Some(10);
    layout.spacing = Some([0.5, 1.0, 2.0]);
    let raw = [[7u8; 10].as_slice(), data].concat();
    out.push((put(&format!("h_{tag}.vol"), &raw), layout.clone()));
    // .raw.zst with flags.
    layout.header_bytes = None;
    out.push((put(&format!("i_{tag}.raw.zst"), &zstd_bytes(data)), layout));
    out
}

#[test]
fn hand_written_headers_round_trip_every_dtype_and_byte_order() {
    let dir = tempfile::tempdir().unwrap();
    let values = pattern(DIMS, 1);
    for dtype in Dtype::ALL {
        for endian in [Endian::Little, Endian::Big] {
            let data = sample_bytes(&values, dtype, endian);
            for (path, layout) in hand_written(dir.path(), dtype, endian, &data) {
                let mut src = open_ok(&path, &layout);
                let info = src.info().clone();
                let what = format!("{} ({})", path.display(), info.format);
                assert_eq!(info.grid.dims, DIMS, "{what}");
                assert_eq!(info.grid.spacing, [0.5, 1.0, 2.0], "{what}");
                if layout.dims.is_none() {
                    assert_eq!(info.grid.origin, [1.0, 2.0, 3.0], "{what}");
                }
                assert_eq!((info.dtype, info.endian), (dtype, endian), "{what}");
                assert_eq!(read_all(src.as_mut()), values, "{what}");
            }
        }
    }
}

#[test]
fn more_header_forms_read_correctly() {
    let dir = tempfile::tempdir().unwrap();
    let values = pattern(DIMS, 1);
    let data = sample_bytes(&values, Dtype::U8, Endian::Little);
    let check = |path: &Path, layout: &RawLayout, spacing: [f64; 3]| {
        let mut src = open_ok(path, layout);
        assert_eq!(src.info().grid.spacing, spacing, "{}", path.display());
        assert_eq!(read_all(src.as_mut()), values, "{}", path.display());
    };
    // A NRRD under another name is recognised by its magic; 1-byte types need no endian.
    let h = "NRRD0001\ntype: uchar\ndimension: 3\nsizes: 5 4 3\nspacings: 2 3 4\nencoding: raw\n\n";
    let p = dir.path().join("sniffed.vol");
    std::fs::write(&p, [h.as_bytes(), &data].concat()).unwrap();
    check(&p, &RawLayout::default(), [2.0, 3.0, 4.0]);
    // --spacing overrides the header.
    let layout = RawLayout {
        spacing: Some([0.1, 0.2, 0.3]),
        ..RawLayout::default()
    };
    check(&p, &layout, [0.1, 0.2, 0.3]);
    // A detached header with an absolute data file path.
    let raw = dir.path().join("abs.raw");
    std::fs::write(&raw, &data).unwrap();
    let h = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 4 3\nencoding: raw\ndata file: {}\n",
        raw.display()
    );
    let p = dir.path().join("abs.nhdr");
    std::fs::write(&p, h).unwrap();
    check(&p, &RawLayout::default(), [1.0; 3]);
    // MetaImage: ElementSize instead of ElementSpacing, Position, HeaderSize -1 on LOCAL data.
    let h = "NDims = 3\nDimSize = 5 4 3\nElementSize = 3 3 3\nPosition = 0 0 0\nElementType = MET_UCHAR\n\
             HeaderSize = -1\nElementDataFile = LOCAL\n";
    let p = dir.path().join("end.mha");
    std::fs::write(&p, [h.as_bytes(), b"padding", &data].concat()).unwrap();
    check(&p, &RawLayout::default(), [3.0; 3]);
    // A gzip-compressed raw file with flags.
    let p = dir.path().join("v.raw.gz");
    std::fs::write(&p, gzip(&data)).unwrap();
    check(&p, &raw_layout(DIMS, Dtype::U8, Endian::Little), [1.0; 3]);
}

#[test]
fn signed_and_fractional_values_survive_their_dtypes() {
    let dir = tempfile::tempdir().unwrap();
    for (dtype, values) in [
        (Dtype::I8, vec![-128.0f32, -1.0, 0.0, 127.0]),
        (Dtype::I16, vec![-32768.0, -300.0, 0.0, 32767.0]),
        (Dtype::U16, vec![0.0, 1.0, 40000.0, 65535.0]),
        (Dtype::I32, vec![-16777216.0, -5.0, 0.0, 16777216.0]),
        (Dtype::U32, vec![0.0, 7.0, 65536.0, 16777216.0]),
        (Dtype::F32, vec![-1.5, 0.25, 1e-3, 3.0e38]),
        (Dtype::F64, vec![-1.5, 0.25, 1e-3, -3.0e38]),
    ] {
        for endian in [Endian::Little, Endian::Big] {
            let all: Vec<f32> = values.iter().cycle().take(8).copied().collect();
            let p = dir.path().join(format!("s_{dtype}_{}.raw", endian.name()));
            std::fs::write(&p, sample_bytes(&all, dtype, endian)).unwrap();
            let mut src = open_ok(&p, &raw_layout([2, 2, 2], dtype, endian));
            assert_eq!(read_all(src.as_mut()), all, "{dtype} {endian:?}");
        }
    }
}

/// `../shared/data/<sub>`: a missing data folder fails the test unless
/// CREASE_SKIP_SHARED_DATA=1 (then `None`, said so), as everywhere else; a
/// missing subfolder of a present data folder always fails.
fn shared_data(sub: &str) -> Option<PathBuf> {
    let p = common::shared_data(&format!("volume_formats ({sub})"))?.join(sub);
    assert!(p.is_dir(), "{} is absent from the shared data", p.display());
    Some(p)
}

/// Decodes the last `n` samples of a file directly, as an independent reference.
fn tail_samples(path: &Path, n: usize, dtype: Dtype, endian: Endian) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap();
    let tail = &bytes[bytes.len() - n * dtype.size()..];
    let mut out = vec![0f32; n];
    crease::volume::sample::decode(tail, dtype, endian, &mut out);
    out
}

#[test]
fn reference_ijk_sharpiso_files_read() {
    let Some(dir) = shared_data("ijk-sharpiso") else {
        return;
    };
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "nrrd") {
            continue;
        }
        let mut src = open_ok(&path, &RawLayout::default());
        let info = src.info().clone();
        let grad = path.to_string_lossy().ends_with(".grad.nrrd");
        assert_eq!(
            info.components,
            if grad { 3 } else { 1 },
            "{}",
            path.display()
        );
        assert_eq!(info.dtype, Dtype::F32);
        assert_eq!(info.grid.spacing, [1.0; 3]);
        let n = info.grid.checked_len().unwrap() as usize * info.components;
        let values = read_all(src.as_mut());
        assert_eq!(
            values,
            tail_samples(&path, n, Dtype::F32, Endian::Little),
            "{}",
            path.display()
        );
        count += 1;
    }
    assert!(count >= 38, "only {count} NRRD files in {}", dir.display());
}

#[test]
fn reference_engine_and_tooth_read() {
    for (sub, name, dims, dtype, endian) in [
        (
            "engine_crop",
            "engine_crop_149x208x110_uint8",
            [149, 208, 110],
            Dtype::U8,
            Endian::Little,
        ),
        (
            "tooth",
            "tooth_103x94x161_uint16_be",
            [103, 94, 161],
            Dtype::U16,
            Endian::Big,
        ),
    ] {
        let Some(dir) = shared_data(sub) else {
            continue;
        };
        let mut src = open_ok(&dir.join(format!("{name}.nhdr")), &RawLayout::default());
        assert_eq!(src.info().grid.dims, dims);
        assert_eq!((src.info().dtype, src.info().endian), (dtype, endian));
        let n = dims.iter().product();
        let want = tail_samples(&dir.join(format!("{name}.raw")), n, dtype, endian);
        let got = read_all(src.as_mut());
        assert!(
            got.iter().any(|&v| v > 255.0) == (dtype == Dtype::U16),
            "{name}: byte order"
        );
        assert!(got == want, "{name}: samples differ from a direct decode");
    }
}

/// Source kinds the property test drives: mapped (with a window size in slices) or zstd.
#[derive(Clone, Debug)]
enum Kind {
    Mapped(usize),
    Zstd,
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![(1usize..5).prop_map(Kind::Mapped), Just(Kind::Zstd)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn window_over_reader_yields_the_reference_slices(
        nx in 2usize..12, ny in 2usize..12, nz in 2usize..12,
        capacity in 1usize..7, ahead_seed in 0usize..100, kind in kind(),
    ) {
        let dims = [nx, ny, nz];
        let reference: Vec<f32> = (0..nx * ny * nz).map(|i| (i % 65521) as f32).collect();
        let data = sample_bytes(&reference, Dtype::U16, Endian::Big);
        let dir = tempfile::tempdir().unwrap();
        let layout = raw_layout(dims, Dtype::U16, Endian::Big);
        let slice_len = nx * ny;
        let (path, opts) = match kind {
            Kind::Mapped(k) => {
                let p = dir.path().join("v.raw");
                std::fs::write(&p, &data).unwrap();
                (p, OpenOptions { map_window_bytes: k * slice_len * 2, ..OpenOptions::default() })
            }
            Kind::Zstd => {
                let p = dir.path().join("v.raw.zst");
                std::fs::write(&p, zstd_bytes(&data)).unwrap();
                (p, OpenOptions::default())
            }
        };
        let mut src = open_with(path.to_str().unwrap(), &layout, &opts).unwrap();
        let mut window = SliceWindow::<f32>::new(slice_len, capacity, nz);
        let ahead = ahead_seed % capacity; // how far past z the stage reads
        for z in 0..nz {
            window.fill_to(z + ahead, src.as_mut()).unwrap();
            let range = window.range();
            prop_assert!(range.contains(&z));
            prop_assert_eq!(range.end, (z + ahead + 1).min(nz));
            for held in range {
                let want = &reference[held * slice_len..(held + 1) * slice_len];
                prop_assert_eq!(window.get(held as isize).unwrap(), want);
            }
        }
        prop_assert!(window.is_complete());
    }
}

/// Peak resident memory of this process (VmHWM), in bytes.
fn peak_rss() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// Resident memory does not grow with the file: a 512 MiB volume read through
/// the mapped source raises the peak by about one 64 MiB window, not 512 MiB.
/// Ignored by default (it writes 512 MiB); run with `--ignored --nocapture`.
#[test]
#[ignore]
fn mapped_reading_keeps_resident_memory_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.raw");
    let dims = [1024, 1024, 512];
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let slice: Vec<u8> = (0..1024 * 1024).map(|i| (i % 251) as u8).collect();
        for _ in 0..dims[2] {
            f.write_all(&slice).unwrap();
        }
    }
    let before = peak_rss();
    let t = std::time::Instant::now();
    let mut src = open_ok(&p, &raw_layout(dims, Dtype::U8, Endian::Little));
    let mut slice = vec![0f32; 1024 * 1024];
    let mut sum = 0f64;
    for _ in 0..dims[2] {
        src.next_slice(&mut slice).unwrap();
        sum += slice[12345] as f64;
    }
    let secs = t.elapsed().as_secs_f64();
    let grown = peak_rss().saturating_sub(before);
    println!(
        "512 MiB u8 in {secs:.2} s ({:.0} MiB/s), peak RSS grew {} MiB (sum {sum})",
        512.0 / secs,
        grown >> 20
    );
    assert!(grown < 160 << 20, "peak RSS grew by {} MiB", grown >> 20);
}
