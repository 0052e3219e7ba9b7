//! The formats industrial CT leaves the scanner in (issue 7): TIFF stacks
//! (directory or glob, natural order), multi-page TIFF, VGStudio `.vgi` + raw,
//! and MetaImage with one file per slice (`LIST`, `%03d` patterns).
//!
//! * Round trip: one synthetic volume, written as NRRD by `crease synth` and
//!   rewritten by this test in every other format, extracts to exactly the
//!   same mesh bytes from each.
//! * Value by value: every TIFF sample type, tiles, big-endian files,
//!   compression, spacing from the resolution tags and ImageJ's calibration.
//! * Errors: missing files, empty directory, glob without match, unknown
//!   datatype, truncated data, mixed slice sizes and bit depths — each a clean
//!   exit 2 naming the file, with no output file left behind.
//! * `crease info` on a TIFF stack and a `.vgi` says dims, dtype, spacing and
//!   where the spacing came from.

mod common;

use common::{assert_clean_failure, run, run_ok};
use crease::volume::{open, RawLayout, SliceSource};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use tiff::encoder::{colortype, Compression, DeflateLevel, Rational, TiffEncoder};
use tiff::tags::{ResolutionUnit, Tag};

/// Grid of the round-trip volume.
const N: usize = 40;
/// Its spacing (mm), carried by every format that can carry it.
const SPACING: &str = "0.05,0.05,0.05";
/// The isovalue of every extraction (between the synth's 1000 and 30000).
const ISO: &str = "15500";

/// Every slice of `src`, read into memory (test volumes are tiny).
fn read_all(src: &mut dyn SliceSource) -> Vec<Vec<f32>> {
    let n = src.info().grid.slice_len();
    (0..src.info().grid.dims[2])
        .map(|_| {
            let mut s = vec![0f32; n];
            src.next_slice(&mut s).expect("slice reads");
            s
        })
        .collect()
}

fn open_path(p: &Path, layout: &RawLayout) -> Box<dyn SliceSource> {
    let s = p.to_str().unwrap();
    open(s, layout).unwrap_or_else(|e| panic!("{s}: {e}"))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes one single-page TIFF of `C` samples.
fn write_tiff<C>(path: &Path, w: usize, h: usize, data: &[C::Inner], opts: &TiffOpts)
where
    C: colortype::ColorType,
    [C::Inner]: tiff::encoder::TiffValue,
{
    let mut enc = TiffEncoder::new(File::create(path).unwrap())
        .unwrap()
        .with_compression(opts.compression);
    write_page::<C, _>(&mut enc, w, h, data, opts);
}

/// Appends one page to an open TIFF.
fn write_page<C, W>(enc: &mut TiffEncoder<W>, w: usize, h: usize, data: &[C::Inner], o: &TiffOpts)
where
    C: colortype::ColorType,
    [C::Inner]: tiff::encoder::TiffValue,
    W: std::io::Write + std::io::Seek,
{
    let mut img = enc.new_image::<C>(w as u32, h as u32).unwrap();
    if let Some(px_per_cm) = o.px_per_cm {
        img.resolution(ResolutionUnit::Centimeter, Rational { n: px_per_cm, d: 1 });
    }
    if let Some(d) = &o.description {
        img.encoder()
            .write_tag(Tag::ImageDescription, d.as_str())
            .unwrap();
    }
    img.write_data(data).unwrap();
}

/// Per-file options of the TIFF writers.
#[derive(Clone)]
struct TiffOpts {
    compression: Compression,
    px_per_cm: Option<u32>,
    description: Option<String>,
}

impl Default for TiffOpts {
    fn default() -> Self {
        TiffOpts {
            compression: Compression::Uncompressed,
            px_per_cm: None,
            description: None,
        }
    }
}

/// Slice `z`'s compression in the stacks: all four codecs in turn.
fn codec(z: usize) -> Compression {
    match z % 4 {
        0 => Compression::Uncompressed,
        1 => Compression::Lzw,
        2 => Compression::Deflate(DeflateLevel::Balanced),
        _ => Compression::Packbits,
    }
}

fn to_u16(slice: &[f32]) -> Vec<u16> {
    slice.iter().map(|&v| v as u16).collect()
}

fn u16_bytes(slice: &[f32]) -> Vec<u8> {
    to_u16(slice).iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The round trip's inputs: the reference NRRD and the same samples in every
/// other format, each with the extra flags it needs.
struct Inputs {
    _dir: tempfile::TempDir,
    root: PathBuf,
    cases: Vec<(&'static str, String, Vec<&'static str>)>,
}

fn write_inputs() -> Inputs {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let nrrd = root.join("ref.nrrd");
    let dims = format!("{N},{N},{N}");
    run_ok(&[
        "synth",
        "block",
        "--dims",
        &dims,
        "--spacing",
        SPACING,
        "--rotate",
        "12,-20,7",
        "--noise",
        "400",
        "--dtype",
        "u16",
        "-o",
        s(&nrrd),
    ]);
    let slices = read_all(open_path(&nrrd, &RawLayout::default()).as_mut());
    let mut cases = vec![("nrrd", s(&nrrd).to_string(), vec![])];

    // (b) A stack slice_1.tif .. slice_40.tif: unpadded, so that only natural
    // order puts slice_2 before slice_10; all four codecs; spacing from the
    // resolution tags (200 px/cm = 0.05 mm).
    let stack = root.join("stack");
    std::fs::create_dir(&stack).unwrap();
    for (z, sl) in slices.iter().enumerate() {
        let o = TiffOpts {
            compression: codec(z),
            px_per_cm: Some(200),
            description: None,
        };
        let p = stack.join(format!("slice_{}.tif", z + 1));
        write_tiff::<colortype::Gray16>(&p, N, N, &to_u16(sl), &o);
    }
    std::fs::write(stack.join("notes.txt"), "not a slice").unwrap();
    cases.push(("tiff dir", s(&stack).to_string(), vec![]));
    let glob = stack.join("slice_*.tif");
    cases.push(("tiff glob", s(&glob).to_string(), vec![]));

    // (c) One multi-page float TIFF without resolution tags: --spacing.
    let pages = root.join("pages.tif");
    let mut enc = TiffEncoder::new(File::create(&pages).unwrap())
        .unwrap()
        .with_compression(Compression::Lzw);
    for sl in &slices {
        write_page::<colortype::Gray32Float, _>(&mut enc, N, N, sl, &TiffOpts::default());
    }
    drop(enc);
    cases.push((
        "multi-page",
        s(&pages).to_string(),
        vec!["--spacing", SPACING],
    ));

    // (d) .vgi + raw as VGStudio writes it (BOM, CRLF, blocks, comments, µm),
    // with 512 header bytes in the data file.
    let mut raw = vec![0xAB; 512];
    for sl in &slices {
        raw.extend(u16_bytes(sl));
    }
    std::fs::write(root.join("part.vol"), &raw).unwrap();
    let vgi = format!(
        "\u{FEFF}{{volume1}}\r\n[representation]\r\nsize = {N} {N} {N}\r\ndatatype = unsigned integer\r\n\
         datarange = 0 65535\r\nbitsperelement = 16\r\n; exported for crease\r\n[file1]\r\n\
         SkipHeader = 512\r\nFileFormat = raw\r\nSize = {N} {N} {N}\r\nName = part.vol\r\n\
         Datatype = unsigned integer\r\nBitsPerElement = 16\r\n\r\n{{volume1}}\r\n[description]\r\n\
         text = CT scan\r\n[geometry]\r\nstatus = visible\r\nposition = 0 0 0\r\n\
         resolution = 50 50 50\r\nrotate = 1 0 0 0 1 0 0 0 1\r\nunit = um\r\n{{volumeprimitive12}}\r\n\
         [geometry]\r\nresolution = 1 1 1\r\n"
    );
    let vgi_path = root.join("part.vgi");
    std::fs::write(&vgi_path, vgi).unwrap();
    cases.push(("vgi", s(&vgi_path).to_string(), vec![]));

    // (e) MetaImage with one raw file per slice, listed; and (f) numbered.
    let mhd_dir = root.join("mhd");
    std::fs::create_dir(&mhd_dir).unwrap();
    let mut list = String::new();
    for (z, sl) in slices.iter().enumerate() {
        let name = format!("s{:03}.raw", z * 2 + 4);
        std::fs::write(mhd_dir.join(&name), u16_bytes(sl)).unwrap();
        list.push_str(&format!("{name}\r\n"));
    }
    let head = format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {N} {N} {N}\nElementType = MET_USHORT\n\
         ElementSpacing = 0.05 0.05 0.05\nBinaryDataByteOrderMSB = False\n"
    );
    let listed = mhd_dir.join("listed.mhd");
    std::fs::write(&listed, format!("{head}ElementDataFile = LIST\r\n{list}")).unwrap();
    cases.push(("mhd LIST", s(&listed).to_string(), vec![]));
    let numbered = mhd_dir.join("numbered.mhd");
    let last = (N - 1) * 2 + 4;
    std::fs::write(
        &numbered,
        format!("{head}ElementDataFile = s%03d.raw 4 {last} 2\n"),
    )
    .unwrap();
    cases.push(("mhd %03d", s(&numbered).to_string(), vec![]));
    Inputs {
        _dir: dir,
        root,
        cases,
    }
}

#[test]
fn every_ct_format_extracts_the_same_mesh_bytes_as_nrrd() {
    let inputs = write_inputs();
    let mut reference: Option<Vec<u8>> = None;
    for (i, (what, input, extra)) in inputs.cases.iter().enumerate() {
        let mesh = inputs.root.join(format!("mesh{i}.ply"));
        let mut args = vec!["extract", input.as_str(), "--iso", ISO, "-o", s(&mesh)];
        args.extend(extra.iter().copied());
        let out = run(&args);
        assert!(
            out.status.success(),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let bytes = std::fs::read(&mesh).unwrap();
        match &reference {
            None => {
                assert!(bytes.len() > 10_000, "the reference mesh is not empty");
                reference = Some(bytes);
            }
            Some(r) => assert!(r == &bytes, "{what}: mesh bytes differ from the NRRD's"),
        }
    }
}

#[test]
fn lexicographic_order_would_give_another_mesh() {
    // The guard behind the round trip: reading slice_10 before slice_2 must
    // change the samples, or the natural-order check above proves nothing.
    let inputs = write_inputs();
    let stack = inputs.root.join("stack");
    let mut src = open_path(&stack, &RawLayout::default());
    let natural = read_all(src.as_mut());
    let reference =
        read_all(open_path(&inputs.root.join("ref.nrrd"), &RawLayout::default()).as_mut());
    assert!(natural == reference, "natural order gives the volume back");
    let mut names: Vec<String> = (1..=N).map(|z| format!("slice_{z}.tif")).collect();
    names.sort();
    assert_eq!(names[1], "slice_10.tif");
    assert!(reference[1] != reference[9], "slices 2 and 10 differ");
}

/// A stack of `nz` single-page files `z.tif` in `dir`, written by `write`.
fn stack_of(dir: &Path, nz: usize, mut write: impl FnMut(&Path, usize)) {
    std::fs::create_dir_all(dir).unwrap();
    for z in 0..nz {
        write(&dir.join(format!("{z}.tif")), z);
    }
}

/// Values 0..w*h*nz spread over a type's range, different per voxel.
fn values(w: usize, h: usize, z: usize, scale: f64, offset: f64) -> Vec<f64> {
    (0..w * h)
        .map(|i| ((i * 7 + z * 13) % 97) as f64 * scale + offset)
        .collect()
}

#[test]
fn every_tiff_sample_type_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h, nz) = (5usize, 4usize, 3usize);
    let o = TiffOpts::default();
    macro_rules! case {
        ($name:expr, $color:ty, $t:ty, $scale:expr, $off:expr, $dtype:expr) => {{
            let d = dir.path().join($name);
            stack_of(&d, nz, |p, z| {
                let v: Vec<$t> = values(w, h, z, $scale, $off)
                    .iter()
                    .map(|&x| x as $t)
                    .collect();
                write_tiff::<$color>(p, w, h, &v, &o);
            });
            let mut src = open_path(&d, &RawLayout::default());
            assert_eq!(src.info().dtype.name(), $dtype, "{}", $name);
            assert_eq!(src.info().grid.dims, [w, h, nz]);
            let got = read_all(src.as_mut());
            for (z, sl) in got.iter().enumerate() {
                let want: Vec<f32> = values(w, h, z, $scale, $off)
                    .iter()
                    .map(|&x| x as $t as f32)
                    .collect();
                assert_eq!(sl, &want, "{} slice {z}", $name);
            }
        }};
    }
    case!("u8", colortype::Gray8, u8, 2.0, 0.0, "u8");
    case!("u16", colortype::Gray16, u16, 600.0, 3.0, "u16");
    case!("i16", colortype::GrayI16, i16, 600.0, -30000.0, "i16");
    case!("i8", colortype::GrayI8, i8, 2.0, -100.0, "i8");
    case!("u32", colortype::Gray32, u32, 4e7, 1.0, "u32");
    case!("f32", colortype::Gray32Float, f32, 0.37, -12.5, "f32");
    case!("f64", colortype::Gray64Float, f64, 0.37, -12.5, "f64");
}

/// A big-endian, tiled (16 x 16), uncompressed TIFF of i16 samples, written
/// byte by byte (the `tiff` crate's encoder writes neither tiles nor `MM`).
fn tiled_big_endian(w: usize, h: usize, v: &[i16]) -> Vec<u8> {
    const T: usize = 16;
    let (across, down) = (w.div_ceil(T), h.div_ceil(T));
    let tiles = across * down;
    let mut tile_data = Vec::new();
    for ty in 0..down {
        for tx in 0..across {
            for y in 0..T {
                for x in 0..T {
                    let (gx, gy) = (tx * T + x, ty * T + y);
                    let s = if gx < w && gy < h { v[gy * w + gx] } else { 0 };
                    tile_data.extend(s.to_be_bytes());
                }
            }
        }
    }
    let entries: [(u16, u16, u32, u32); 11] = [
        (256, 3, 1, w as u32),
        (257, 3, 1, h as u32),
        (258, 3, 1, 16),
        (259, 3, 1, 1),
        (262, 3, 1, 1),
        (277, 3, 1, 1),
        (322, 3, 1, T as u32),
        (323, 3, 1, T as u32),
        (324, 4, tiles as u32, 0), // offsets: patched below
        (325, 4, tiles as u32, 0),
        (339, 3, 1, 2), // SampleFormat: signed integer
    ];
    let ifd_at = 8u32;
    let ifd_len = 2 + entries.len() as u32 * 12 + 4;
    let offsets_at = ifd_at + ifd_len;
    let counts_at = offsets_at + 4 * tiles as u32;
    let data_at = counts_at + 4 * tiles as u32;
    let mut out = b"MM\x00\x2a".to_vec();
    out.extend(ifd_at.to_be_bytes());
    out.extend((entries.len() as u16).to_be_bytes());
    for (tag, ty, count, value) in entries {
        out.extend(tag.to_be_bytes());
        out.extend(ty.to_be_bytes());
        out.extend(count.to_be_bytes());
        match (tag, ty) {
            (324, _) => out.extend(offsets_at.to_be_bytes()),
            (325, _) => out.extend(counts_at.to_be_bytes()),
            (_, 3) => out.extend([(value as u16).to_be_bytes(), [0, 0]].concat()),
            _ => out.extend(value.to_be_bytes()),
        }
    }
    out.extend(0u32.to_be_bytes());
    let tile_bytes = (T * T * 2) as u32;
    for t in 0..tiles as u32 {
        out.extend((data_at + t * tile_bytes).to_be_bytes());
    }
    for _ in 0..tiles {
        out.extend(tile_bytes.to_be_bytes());
    }
    out.extend(tile_data);
    out
}

#[test]
fn tiled_big_endian_signed_slices_read_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37usize, 21usize); // not multiples of the tile size
    let vals = |z: usize| -> Vec<i16> {
        (0..w * h)
            .map(|i| (i as i32 * 131 - 20000 + z as i32 * 7) as i16)
            .collect()
    };
    stack_of(dir.path(), 3, |p, z| {
        std::fs::write(p, tiled_big_endian(w, h, &vals(z))).unwrap()
    });
    let mut src = open_path(dir.path(), &RawLayout::default());
    assert_eq!(src.info().dtype.name(), "i16");
    for (z, sl) in read_all(src.as_mut()).iter().enumerate() {
        let want: Vec<f32> = vals(z).iter().map(|&v| v as f32).collect();
        assert_eq!(sl, &want, "slice {z}");
    }
}

#[test]
fn spacing_comes_from_flag_then_resolution_tags_then_imagej() {
    let dir = tempfile::tempdir().unwrap();
    let data = vec![7u16; 12];
    let with = |name: &str, o: TiffOpts| {
        let d = dir.path().join(name);
        stack_of(&d, 2, |p, _| {
            write_tiff::<colortype::Gray16>(p, 4, 3, &data, &o)
        });
        d
    };
    let cm = with(
        "cm",
        TiffOpts {
            px_per_cm: Some(400),
            ..TiffOpts::default()
        },
    );
    let src = open_path(&cm, &RawLayout::default());
    assert_eq!(src.info().grid.spacing, [0.025; 3]);
    assert!(src
        .info()
        .format
        .contains("spacing from TIFF resolution tags (cm)"));
    let flag = RawLayout {
        spacing: Some([1.0, 2.0, 3.0]),
        ..RawLayout::default()
    };
    let src = open_path(&cm, &flag);
    assert_eq!(src.info().grid.spacing, [1.0, 2.0, 3.0]);
    assert!(src.info().format.contains("spacing from --spacing"));
    // ImageJ: unit-less resolution tags hold pixels per `unit`, `spacing=` is z.
    let ij = with(
        "imagej",
        TiffOpts {
            description: Some("ImageJ=1.54f\nimages=2\nslices=2\nunit=mm\nspacing=0.25\n".into()),
            ..TiffOpts::default()
        },
    );
    let src = open_path(&ij, &RawLayout::default());
    assert_eq!(src.info().grid.spacing, [1.0, 1.0, 0.25]);
    assert!(src.info().format.contains("ImageJ"));
    let none = with("none", TiffOpts::default());
    let src = open_path(&none, &RawLayout::default());
    assert_eq!(src.info().grid.spacing, [1.0; 3]);
    assert!(src.info().format.contains("no resolution tags"));
}

/// Runs `extract` on `input` (with `extra` flags) into a fresh directory,
/// asserts a clean exit 2 whose message holds `needles`, and that no output
/// file (nor a temporary one) was left.
fn assert_extract_fails(input: &str, extra: &[&str], needles: &[&str]) {
    let out_dir = tempfile::tempdir().unwrap();
    let mesh = out_dir.path().join("out.ply");
    let mut args = vec!["extract", input, "--iso", "100", "-o", s(&mesh)];
    args.extend(extra);
    let out = run(&args);
    assert_clean_failure(&out, 2, needles);
    let left: Vec<_> = std::fs::read_dir(out_dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{input}: files left behind: {left:?}");
}

/// A directory of `n` good 8 x 6 u16 slices, `z.tif`.
fn good_stack(dir: &Path, n: usize) {
    stack_of(dir, n, |p, _| {
        write_tiff::<colortype::Gray16>(p, 8, 6, &[500u16; 48], &TiffOpts::default())
    });
}

#[test]
fn missing_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let tif = dir.path().join("nothere.tif");
    assert_extract_fails(s(&tif), &[], &["nothere.tif", "not found"]);
    // A .vgi whose data file is missing (also under its Windows path's name).
    let vgi = dir.path().join("scan.vgi");
    std::fs::write(
        &vgi,
        "[file1]\nSize = 4 4 4\nBitsPerElement = 8\nName = D:\\CT\\scan_data.raw\n",
    )
    .unwrap();
    assert_extract_fails(s(&vgi), &[], &["scan.vgi", "scan_data.raw", "not found"]);
    // A MetaImage LIST with one slice file missing.
    std::fs::write(dir.path().join("a.raw"), [0u8; 16]).unwrap();
    let mhd = dir.path().join("list.mhd");
    std::fs::write(
        &mhd,
        "NDims = 3\nDimSize = 4 4 2\nElementType = MET_UCHAR\nElementDataFile = LIST\na.raw\nb.raw\n",
    )
    .unwrap();
    assert_extract_fails(s(&mhd), &[], &["b.raw", "not found", "list.mhd"]);
}

#[test]
fn an_empty_directory_and_a_glob_without_match_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("readme.txt"), "no slices here").unwrap();
    assert_extract_fails(s(&empty), &[], &["empty", "no .tif/.tiff files"]);
    good_stack(&dir.path().join("scan"), 3);
    let glob = dir.path().join("scan").join("slice_*.tif");
    assert_extract_fails(s(&glob), &[], &["slice_*.tif", "no file", "matches"]);
    let glob = dir.path().join("nodir").join("*.tif");
    assert_extract_fails(s(&glob), &[], &["nodir", "does not exist"]);
}

#[test]
fn an_unknown_vgi_datatype_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("v.raw"), [0u8; 64]).unwrap();
    let vgi = dir.path().join("v.vgi");
    std::fs::write(
        &vgi,
        "{volume1}\n[file1]\nSize = 4 4 4\nName = v.raw\nDatatype = complex float\nBitsPerElement = 64\n",
    )
    .unwrap();
    assert_extract_fails(
        s(&vgi),
        &[],
        &["v.vgi", "unknown 'Datatype = complex float'"],
    );
}

#[test]
fn truncated_data_files_fail_cleanly_with_both_sizes() {
    let dir = tempfile::tempdir().unwrap();
    // .vgi: 4 x 4 x 4 u16 after 10 header bytes = 138 bytes; the file has 100.
    std::fs::write(dir.path().join("short.raw"), [0u8; 100]).unwrap();
    let vgi = dir.path().join("short.vgi");
    std::fs::write(
        &vgi,
        "[file1]\nSize = 4 4 4\nBitsPerElement = 16\nSkipHeader = 10\nName = short.raw\n",
    )
    .unwrap();
    assert_extract_fails(s(&vgi), &[], &["short.raw", "truncated", "138", "100"]);
    // MetaImage LIST: the second slice file holds 10 of its 16 bytes.
    std::fs::write(dir.path().join("a.raw"), [0u8; 16]).unwrap();
    std::fs::write(dir.path().join("b.raw"), [0u8; 10]).unwrap();
    let mhd = dir.path().join("list.mhd");
    std::fs::write(
        &mhd,
        "NDims = 3\nDimSize = 4 4 2\nElementType = MET_UCHAR\nElementDataFile = LIST\na.raw\nb.raw\n",
    )
    .unwrap();
    assert_extract_fails(s(&mhd), &[], &["b.raw", "truncated", "16", "10"]);
    // A TIFF slice cut short inside its image data.
    let stack = dir.path().join("stack");
    good_stack(&stack, 3);
    let p = stack.join("1.tif");
    let full = std::fs::read(&p).unwrap();
    std::fs::write(&p, &full[..full.len() - 40]).unwrap();
    assert_extract_fails(s(&stack), &[], &["1.tif"]);
}

#[test]
fn mixed_slice_sizes_and_bit_depths_name_the_first_offending_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = TiffOpts::default();
    let sizes = dir.path().join("sizes");
    good_stack(&sizes, 12);
    write_tiff::<colortype::Gray16>(&sizes.join("7.tif"), 8, 5, &[1u16; 40], &o);
    write_tiff::<colortype::Gray16>(&sizes.join("10.tif"), 9, 6, &[1u16; 54], &o);
    assert_extract_fails(
        s(&sizes),
        &[],
        &["7.tif", "8 x 5 u16", "8 x 6 u16", "same size"],
    );
    let depths = dir.path().join("depths");
    good_stack(&depths, 4);
    write_tiff::<colortype::Gray8>(&depths.join("2.tif"), 8, 6, &[1u8; 48], &o);
    assert_extract_fails(s(&depths), &[], &["2.tif", "8 x 6 u8", "8 x 6 u16"]);
    // In a multi-page file the page is named.
    let pages = dir.path().join("pages.tif");
    let mut enc = TiffEncoder::new(File::create(&pages).unwrap()).unwrap();
    for _ in 0..3 {
        write_page::<colortype::Gray16, _>(&mut enc, 8, 6, &[1u16; 48], &o);
    }
    write_page::<colortype::Gray16, _>(&mut enc, 6, 8, &[1u16; 48], &o);
    drop(enc);
    assert_extract_fails(s(&pages), &[], &["pages.tif (page 4)", "6 x 8 u16"]);
    // Colour slices are refused, naming the file.
    let rgb = dir.path().join("rgb");
    good_stack(&rgb, 2);
    write_tiff::<colortype::RGB8>(&rgb.join("1.tif"), 8, 6, &[1u8; 144], &o);
    assert_extract_fails(s(&rgb), &[], &["1.tif", "grayscale"]);
}

#[test]
fn info_prints_dims_dtype_spacing_and_its_source() {
    let inputs = write_inputs();
    let stack = inputs.root.join("stack");
    let out = run(&["info", s(&stack)]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for want in [
        "TIFF stack, 40 files",
        "40 x 40 x 40",
        "u16",
        "0.05 x 0.05 x 0.05",
        "spacing from TIFF resolution tags (cm), z = x",
    ] {
        assert!(text.contains(want), "info lacks {want:?}:\n{text}");
    }
    let vgi = inputs.root.join("part.vgi");
    let out = run_ok(&["info", s(&vgi), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["dims"], serde_json::json!([40, 40, 40]));
    assert_eq!(j["dtype"], "u16");
    assert_eq!(j["spacing"], serde_json::json!([0.05, 0.05, 0.05]));
    let format = j["format"].as_str().unwrap();
    assert!(format.contains("VGStudio .vgi"), "{format}");
    assert!(
        format.contains("spacing from [geometry] resolution (um)"),
        "{format}"
    );
}

#[test]
fn a_single_page_tiff_is_too_thin_for_a_volume() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("one.tif");
    write_tiff::<colortype::Gray16>(&p, 8, 6, &[1u16; 48], &TiffOpts::default());
    assert_extract_fails(s(&p), &[], &["one.tif", "1 sample(s) along z"]);
    let mut f = File::create(dir.path().join("bad.tif")).unwrap();
    f.write_all(b"this is not a tiff").unwrap();
    let bad = dir.path().join("bad.tif");
    assert_extract_fails(s(&bad), &[], &["bad.tif", "cannot read this TIFF"]);
}

/// `nz` slices of `w*h` u16 values, different per voxel and slice.
fn u16_slices(w: usize, h: usize, nz: usize) -> Vec<Vec<u16>> {
    (0..nz)
        .map(|z| (0..w * h).map(|i| (i * 131 + z * 977) as u16).collect())
        .collect()
}

fn assert_reads(path: &Path, want: &[Vec<u16>]) {
    let got = read_all(open_path(path, &RawLayout::default()).as_mut());
    let want: Vec<Vec<f32>> = want
        .iter()
        .map(|s| s.iter().map(|&v| v as f32).collect())
        .collect();
    assert!(got == want, "{}: samples differ", path.display());
}

#[test]
fn per_slice_files_honour_header_size_and_zlib() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h, nz) = (6, 5, 3);
    let slices = u16_slices(w, h, nz);
    let le = |s: &[u16]| -> Vec<u8> { s.iter().flat_map(|v| v.to_le_bytes()).collect() };
    let head = format!("NDims = 3\nDimSize = {w} {h} {nz}\nElementType = MET_USHORT\n");
    let names = |tag: &str| -> String { (0..nz).map(|z| format!("{tag}{z}.raw\n")).collect() };
    // HeaderSize applies to every slice file.
    for (z, sl) in slices.iter().enumerate() {
        let mut b = vec![9u8; 3];
        b.extend(le(sl));
        std::fs::write(dir.path().join(format!("h{z}.raw")), b).unwrap();
    }
    let p = dir.path().join("h.mhd");
    let text = format!(
        "{head}HeaderSize = 3\nElementDataFile = LIST\n{}",
        names("h")
    );
    std::fs::write(&p, text).unwrap();
    assert_reads(&p, &slices);
    // HeaderSize = -1: each file's samples are its last bytes.
    let p = dir.path().join("end.mhd");
    let text = format!("{head}HeaderSize = -1\nElementDataFile = h%d.raw 0 2 1\n");
    std::fs::write(&p, text).unwrap();
    assert_reads(&p, &slices);
    // CompressedData: each slice file is its own zlib stream.
    for (z, sl) in slices.iter().enumerate() {
        let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(&le(sl)).unwrap();
        std::fs::write(dir.path().join(format!("z{z}.raw")), enc.finish().unwrap()).unwrap();
    }
    let p = dir.path().join("z.mhd");
    let text = format!(
        "{head}CompressedData = True\nElementDataFile = LIST 2D\n{}",
        names("z")
    );
    std::fs::write(&p, text).unwrap();
    assert_reads(&p, &slices);
}

#[test]
fn vgi_data_files_are_found_like_vgstudio_users_expect() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h, nz) = (6, 5, 3);
    let slices = u16_slices(w, h, nz);
    let be: Vec<u8> = slices
        .iter()
        .flatten()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    std::fs::write(dir.path().join("scan.raw"), &be).unwrap();
    let file1 = format!("[file1]\nSize = {w} {h} {nz}\nBitsPerElement = 16\nEndian = big\n");
    // No Name: the .vgi's stem + .raw.
    let p = dir.path().join("scan.vgi");
    std::fs::write(&p, &file1).unwrap();
    assert_reads(&p, &slices);
    // A Windows path from the scanner's PC: its last part beside the .vgi.
    let p = dir.path().join("moved.vgi");
    std::fs::write(&p, format!("{file1}Name = \"E:\\CT\\2024\\scan.raw\"\n")).unwrap();
    assert_reads(&p, &slices);
    // One resolution number is the spacing along every axis.
    std::fs::write(
        &p,
        format!("{file1}Name = scan.raw\n[geometry]\nresolution = 0.2\n"),
    )
    .unwrap();
    assert_eq!(
        open_path(&p, &RawLayout::default()).info().grid.spacing,
        [0.2; 3]
    );
}
