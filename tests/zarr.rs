//! Zarr input (issue 18, item 4): v2 and v3 arrays on the local filesystem,
//! written here with `zarrs` itself (metadata as zarr-python writes it).
//!
//! * Round trip: one synthetic volume, written as NRRD by `crease synth` and
//!   rewritten as Zarr with chunks of one slice and of several (a partial last
//!   chunk along z, and along y and x), several codecs, byte orders and
//!   dtypes, a 4-D `(1, Z, Y, X)` array, a single-array group and an OME-Zarr
//!   image: `crease extract` on each gives exactly the NRRD's mesh bytes. The
//!   OME-Zarr one carries the spacing only in its scale, so its bytes prove
//!   the (z, y, x) scale became the (x, y, z) spacing.
//! * `crease info` says version, chunk shape, codecs, dtype and the spacing's
//!   source; reading slice by slice (a layer over the budget) gives the same
//!   samples and says so.
//! * Missing chunks read as the fill value; bad metadata, truncated chunks,
//!   wrong dimensionality, unsupported data types and codecs, a group of
//!   several arrays: a clean exit 2 naming the problem, no output left.
//! * Peak RSS does not grow with depth.

mod common;

use common::{assert_clean_failure, crease, run, run_ok, wait_measured};
use crease::volume::bytes::OpenOptions;
use crease::volume::open::open_with;
use crease::volume::{open, RawLayout};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use zarrs::array::{Array, Element};
use zarrs::filesystem::FilesystemStore;

/// Grid of the round-trip volume (x, y, z): no two axes alike.
const DIMS: [usize; 3] = [40, 36, 30];
/// Its spacing (x, y, z), mm.
const SPACING: [f64; 3] = [0.05, 0.06, 0.07];
/// The isovalue of every extraction (between the synth's 1000 and 30000).
const ISO: &str = "15500";

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

fn spacing_flag() -> String {
    format!("{},{},{}", SPACING[0], SPACING[1], SPACING[2])
}

/// Every slice of the volume at `path`, read through the library.
fn read_all(path: &Path, opts: &OpenOptions) -> (Vec<Vec<f32>>, String) {
    let mut src = open_with(s(path), &RawLayout::default(), opts)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let n = src.info().grid.slice_len();
    let slices = (0..src.info().grid.dims[2])
        .map(|_| {
            let mut slice = vec![0f32; n];
            src.next_slice(&mut slice).expect("slice reads");
            slice
        })
        .collect();
    (slices, src.info().format.clone())
}

/// The NRRD reference volume in `dir` and its slices.
fn reference(dir: &Path) -> (PathBuf, Vec<Vec<f32>>) {
    let nrrd = dir.join("ref.nrrd");
    let dims = format!("{},{},{}", DIMS[0], DIMS[1], DIMS[2]);
    run_ok(&[
        "synth",
        "block",
        "--dims",
        &dims,
        "--spacing",
        &spacing_flag(),
        "--rotate",
        "12,-20,7",
        "--noise",
        "400",
        "--dtype",
        "u16",
        "-o",
        s(&nrrd),
    ]);
    let (slices, _) = read_all(&nrrd, &OpenOptions::default());
    (nrrd, slices)
}

/// How one test array is laid out on disk.
#[derive(Clone, Debug)]
struct Layout {
    /// 2 or 3.
    version: u8,
    /// Chunk shape (z, y, x).
    chunks: [u64; 3],
    /// Zarr data type: v2 `dtype` (`<u2`, `>f4`, ...) or v3 `data_type`.
    dtype: &'static str,
    /// v3 only: the bytes codec's byte order.
    endian: &'static str,
    /// v2 `compressor` or the v3 bytes-to-bytes codec (`null`: none).
    compressor: serde_json::Value,
    /// A leading axis of size 1 (`(1, Z, Y, X)`).
    leading_one: bool,
    /// v3 only: the whole `codecs` list, instead of bytes + `compressor`.
    codecs: Option<serde_json::Value>,
}

impl Layout {
    fn v2(chunks: [u64; 3], dtype: &'static str, compressor: serde_json::Value) -> Self {
        Layout {
            version: 2,
            chunks,
            dtype,
            endian: "little",
            compressor,
            leading_one: false,
            codecs: None,
        }
    }

    fn v3(chunks: [u64; 3], dtype: &'static str, compressor: serde_json::Value) -> Self {
        Layout {
            version: 3,
            chunks,
            dtype,
            endian: "little",
            compressor,
            leading_one: false,
            codecs: None,
        }
    }

    fn shape(&self, dims: [usize; 3]) -> Vec<u64> {
        let mut shape = if self.leading_one { vec![1] } else { vec![] };
        shape.extend([dims[2] as u64, dims[1] as u64, dims[0] as u64]);
        shape
    }

    fn chunk_shape(&self) -> Vec<u64> {
        let mut shape = if self.leading_one { vec![1] } else { vec![] };
        shape.extend(self.chunks);
        shape
    }

    /// The `.zarray` or `zarr.json` text, as zarr-python writes it.
    fn metadata(&self, dims: [usize; 3], attributes: serde_json::Value) -> (String, String) {
        if self.version == 2 {
            let m = json!({
                "zarr_format": 2, "shape": self.shape(dims), "chunks": self.chunk_shape(),
                "dtype": self.dtype, "compressor": self.compressor, "fill_value": 0,
                "order": "C", "filters": null,
            });
            (".zarray".into(), m.to_string())
        } else {
            let mut codecs =
                vec![json!({"name": "bytes", "configuration": {"endian": self.endian}})];
            if !self.compressor.is_null() {
                codecs.push(self.compressor.clone());
            }
            let codecs = self.codecs.clone().unwrap_or(json!(codecs));
            let m = json!({
                "zarr_format": 3, "node_type": "array", "shape": self.shape(dims),
                "data_type": self.dtype,
                "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": self.chunk_shape()}},
                "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
                "fill_value": 0, "codecs": codecs, "attributes": attributes,
            });
            ("zarr.json".into(), m.to_string())
        }
    }
}

/// Writes `slices` (of `dims`) as a Zarr array at `dir` with `layout`.
fn write_zarr(dir: &Path, dims: [usize; 3], slices: &[Vec<f32>], layout: &Layout) {
    std::fs::create_dir_all(dir).unwrap();
    let (name, text) = layout.metadata(dims, json!({}));
    std::fs::write(dir.join(name), text).unwrap();
    let store = Arc::new(FilesystemStore::new(dir).unwrap());
    let array = Array::open(store, "/").unwrap_or_else(|e| panic!("{layout:?}: {e}"));
    let flat: Vec<f32> = slices.iter().flatten().copied().collect();
    let kind = layout.dtype.trim_start_matches(['<', '>', '|']);
    match kind {
        "u2" | "uint16" => store_as(&array, layout, dims, &flat, |v| v as u16),
        "f4" | "float32" => store_as(&array, layout, dims, &flat, |v| v),
        "f8" | "float64" => store_as(&array, layout, dims, &flat, f64::from),
        "i4" | "int32" => store_as(&array, layout, dims, &flat, |v| v as i32),
        "u1" | "uint8" => store_as(&array, layout, dims, &flat, |v| v as u8),
        other => panic!("test writer has no {other}"),
    }
}

fn store_as<T: Element>(
    array: &Array<FilesystemStore>,
    layout: &Layout,
    dims: [usize; 3],
    values: &[f32],
    conv: impl Fn(f32) -> T,
) {
    let data: Vec<T> = values.iter().map(|&v| conv(v)).collect();
    let subset: Vec<std::ops::Range<u64>> = layout.shape(dims).iter().map(|&n| 0..n).collect();
    array
        .store_array_subset(&subset, data.as_slice())
        .unwrap_or_else(|e| panic!("{layout:?}: {e}"));
}

/// Writes a v3 group at `dir` with `attributes`.
fn write_group_v3(dir: &Path, attributes: serde_json::Value) {
    std::fs::create_dir_all(dir).unwrap();
    let m = json!({"zarr_format": 3, "node_type": "group", "attributes": attributes});
    std::fs::write(dir.join("zarr.json"), m.to_string()).unwrap();
}

/// Writes a v2 group at `dir` with `attributes` in `.zattrs`.
fn write_group_v2(dir: &Path, attributes: serde_json::Value) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    std::fs::write(dir.join(".zattrs"), attributes.to_string()).unwrap();
}

/// OME-NGFF multiscales with level 0 at `0`, scaled (z, y, x) = `SPACING` reversed.
fn ome_multiscales() -> serde_json::Value {
    let scale = [SPACING[2], SPACING[1], SPACING[0]];
    json!([{
        "version": "0.4",
        "axes": [
            {"name": "z", "type": "space", "unit": "millimeter"},
            {"name": "y", "type": "space", "unit": "millimeter"},
            {"name": "x", "type": "space", "unit": "millimeter"},
        ],
        "datasets": [
            {"path": "0", "coordinateTransformations": [{"type": "scale", "scale": scale}]},
            {"path": "1", "coordinateTransformations": [{"type": "scale", "scale": [0.14, 0.12, 0.1]}]},
        ],
    }])
}

/// `(what, input, extra flags)` of every Zarr case of the round trip.
fn round_trip_cases(root: &Path, slices: &[Vec<f32>]) -> Vec<(String, PathBuf, Vec<String>)> {
    let zstd = json!({"name": "zstd", "configuration": {"level": 3, "checksum": false}});
    let gzip = json!({"name": "gzip", "configuration": {"level": 5}});
    let blosc = json!({"name": "blosc", "configuration": {"cname": "lz4", "clevel": 5,
        "shuffle": "shuffle", "typesize": 2, "blocksize": 0}});
    let mut big_endian = Layout::v3([4, 36, 40], "uint16", zstd.clone());
    big_endian.endian = "big";
    let mut four_d = Layout::v3([8, 36, 40], "uint16", zstd.clone());
    four_d.leading_one = true;
    // Shards of 8 slices, each of 2 x 2 x 2 inner chunks, as OME-Zarr 0.5 writers make them.
    let mut sharded = Layout::v3([8, 36, 40], "uint16", json!(null));
    sharded.codecs = Some(json!([{"name": "sharding_indexed", "configuration": {
        "chunk_shape": [4, 18, 20],
        "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, zstd],
        "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "crc32c"}],
        "index_location": "end"}}]));
    let layouts = [
        (
            "v2 one slice per chunk, raw",
            Layout::v2([1, 36, 40], "<u2", json!(null)),
        ),
        (
            "v2 7-slice chunks (partial z, y, x), zlib, big endian",
            Layout::v2([7, 16, 24], ">u2", json!({"id": "zlib", "level": 1})),
        ),
        (
            "v2 f8 blosc",
            Layout::v2(
                [8, 36, 40],
                "<f8",
                json!({"id": "blosc", "cname": "lz4", "clevel": 5, "shuffle": 1, "blocksize": 0}),
            ),
        ),
        (
            "v3 one slice per chunk, zstd",
            Layout::v3([1, 36, 40], "uint16", zstd.clone()),
        ),
        (
            "v3 12-slice chunks (partial z), gzip",
            Layout::v3([12, 20, 40], "uint16", gzip),
        ),
        ("v3 4-slice chunks, big endian", big_endian),
        ("v3 f32 blosc", Layout::v3([8, 36, 40], "float32", blosc)),
        ("v3 i32 raw", Layout::v3([16, 36, 40], "int32", json!(null))),
        ("v3 (1, Z, Y, X)", four_d),
        ("v3 sharded", sharded),
    ];
    let spacing = vec!["--spacing".to_string(), spacing_flag()];
    let mut cases = Vec::new();
    for (i, (what, layout)) in layouts.into_iter().enumerate() {
        let dir = root.join(format!("a{i}.zarr"));
        write_zarr(&dir, DIMS, slices, &layout);
        cases.push((what.to_string(), dir, spacing.clone()));
    }
    // A group holding one array, and an OME-Zarr image whose scale is the
    // only source of the spacing (no flag).
    let group = root.join("group.zarr");
    write_group_v3(&group, json!({}));
    write_zarr(
        &group.join("volume"),
        DIMS,
        slices,
        &Layout::v3([5, 36, 40], "uint16", zstd),
    );
    cases.push(("v3 group with one array".into(), group, spacing));
    let ome = root.join("ome.zarr");
    write_group_v2(&ome, json!({"multiscales": ome_multiscales()}));
    let level0 = Layout::v2([6, 36, 40], "<u2", json!({"id": "zstd", "level": 1}));
    write_zarr(&ome.join("0"), DIMS, slices, &level0);
    cases.push(("OME-Zarr v0.4 multiscales".into(), ome, vec![]));
    cases
}

#[test]
fn every_zarr_layout_extracts_the_same_mesh_bytes_as_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let (nrrd, slices) = reference(root);
    let mesh_of = |input: &Path, extra: &[String], i: usize| {
        let mesh = root.join(format!("mesh{i}.ply"));
        let mut args = vec!["extract", s(input), "--iso", ISO, "--quiet", "-o", s(&mesh)];
        args.extend(extra.iter().map(String::as_str));
        run_ok(&args);
        std::fs::read(&mesh).unwrap()
    };
    let want = mesh_of(&nrrd, &[], 0);
    assert!(want.len() > 10_000, "the reference mesh is not empty");
    for (i, (what, input, extra)) in round_trip_cases(root, &slices).iter().enumerate() {
        let (read, _) = read_all(input, &OpenOptions::default());
        assert!(read == slices, "{what}: samples differ from the NRRD's");
        let got = mesh_of(input, extra, i + 1);
        assert!(got == want, "{what}: mesh bytes differ from the NRRD's");
    }
}

#[test]
fn info_says_version_chunks_codecs_dtype_and_the_ome_spacing() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = reference(dir.path());
    let ome = dir.path().join("ome.zarr");
    write_group_v3(
        &ome,
        json!({"ome": {"version": "0.5", "multiscales": ome_multiscales()}}),
    );
    let zstd = json!({"name": "zstd", "configuration": {"level": 3, "checksum": false}});
    write_zarr(
        &ome.join("0"),
        DIMS,
        &slices,
        &Layout::v3([7, 36, 40], "uint16", zstd),
    );
    let out = run_ok(&["info", s(&ome)]);
    let text = String::from_utf8_lossy(&out.stdout);
    for want in [
        "Zarr v3 OME-Zarr multiscales, level 0 = 0",
        "chunks 7x36x40 (z,y,x)",
        "codecs bytes, zstd",
        "spacing from the OME-Zarr scale (millimeter)",
        "each chunk layer decoded once",
        "40 x 36 x 30",
        "0.05 x 0.06 x 0.07",
        "u16 (little endian)",
    ] {
        assert!(text.contains(want), "info lacks {want:?}:\n{text}");
    }
    // Level 0 named directly still takes its scale from the group.
    let out = run_ok(&["info", s(&ome.join("0")), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["spacing"], json!(SPACING));
    let format = j["format"].as_str().unwrap();
    assert!(
        format.contains("array, level 0 of an OME-Zarr multiscales group"),
        "{format}"
    );
    // --spacing still overrides the scale.
    let out = run(&["info", s(&ome), "--json", "--spacing", "1,2,3"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["spacing"], json!([1.0, 2.0, 3.0]));
    assert!(j["format"]
        .as_str()
        .unwrap()
        .contains("spacing from --spacing"));

    let v2 = dir.path().join("v2.zarr");
    let layout = Layout::v2([7, 16, 24], ">u2", json!({"id": "zlib", "level": 1}));
    write_zarr(&v2, DIMS, &slices, &layout);
    let out = run_ok(&["info", s(&v2), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["dims"], json!(DIMS));
    assert_eq!(j["dtype"], "u16");
    assert_eq!(j["endian"], "big");
    assert_eq!(j["spacing"], json!([1.0, 1.0, 1.0]));
    let format = j["format"].as_str().unwrap();
    for want in [
        "Zarr v2 array",
        "chunks 7x16x24 (z,y,x)",
        "codecs zlib",
        "spacing 1",
    ] {
        assert!(format.contains(want), "format lacks {want:?}: {format}");
    }
}

#[test]
fn a_layer_over_the_budget_is_read_slice_by_slice_with_the_same_samples() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = reference(dir.path());
    let zarr = dir.path().join("deep.zarr");
    let zstd = json!({"name": "zstd", "configuration": {"level": 3, "checksum": false}});
    write_zarr(
        &zarr,
        DIMS,
        &slices,
        &Layout::v3([16, 36, 40], "uint16", zstd),
    );
    let slice_bytes = DIMS[0] * DIMS[1] * 2;
    for (layers, expect) in [
        (15, "read slice by slice"),
        (16, "each chunk layer decoded once"),
    ] {
        let opts = OpenOptions {
            zarr_layer_bytes: layers * slice_bytes,
            ..OpenOptions::default()
        };
        let (read, format) = read_all(&zarr, &opts);
        assert!(read == slices, "budget of {layers} slices: samples differ");
        assert!(format.contains(expect), "{format}");
    }
}

#[test]
fn a_missing_chunk_reads_as_the_fill_value() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = reference(dir.path());
    let zarr = dir.path().join("sparse.zarr");
    let layout = Layout::v3([10, 36, 40], "uint16", json!(null));
    write_zarr(&zarr, DIMS, &slices, &layout);
    // Fill value 0 in the metadata; remove the middle layer's chunk.
    std::fs::remove_file(zarr.join("c/1/0/0")).unwrap();
    let (read, _) = read_all(&zarr, &OpenOptions::default());
    for (z, (got, want)) in read.iter().zip(&slices).enumerate() {
        if (10..20).contains(&z) {
            assert!(
                got.iter().all(|&v| v == 0.0),
                "slice {z} is not the fill value"
            );
        } else {
            assert!(got == want, "slice {z} differs");
        }
    }
}

/// Cuts the file at `path` to half its length.
fn truncate_half(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    std::fs::write(path, &bytes[..bytes.len() / 2]).unwrap();
}

/// Runs `extract` on `input`, which must fail with exit 2 and every needle,
/// leaving no mesh behind.
fn assert_extract_fails(input: &Path, needles: &[&str]) {
    let mesh = input.with_extension("ply");
    let out = run(&["extract", s(input), "--iso", ISO, "-o", s(&mesh)]);
    assert_clean_failure(&out, 2, needles);
    assert!(!mesh.exists(), "{}: output left behind", input.display());
}

#[test]
fn bad_zarr_inputs_fail_cleanly_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let (_, slices) = reference(root);
    let raw = Layout::v3([10, 36, 40], "uint16", json!(null));

    // No metadata at all.
    let empty = root.join("empty.zarr");
    std::fs::create_dir(&empty).unwrap();
    assert_extract_fails(
        &empty,
        &["empty.zarr", "not a Zarr array or group", "zarr.json"],
    );

    // Corrupt metadata: not JSON, and JSON missing the shape.
    let corrupt = root.join("corrupt.zarr");
    std::fs::create_dir(&corrupt).unwrap();
    std::fs::write(corrupt.join("zarr.json"), "{\"zarr_format\": 3,").unwrap();
    assert_extract_fails(&corrupt, &["zarr.json", "not valid JSON"]);
    let shapeless = root.join("shapeless.zarr");
    std::fs::create_dir(&shapeless).unwrap();
    std::fs::write(
        shapeless.join(".zarray"),
        r#"{"zarr_format": 2, "chunks": [1, 2, 2], "dtype": "<u2"}"#,
    )
    .unwrap();
    assert_extract_fails(
        &shapeless,
        &["shapeless.zarr", "cannot open the Zarr array"],
    );

    // A truncated chunk, raw and zstd-compressed.
    let truncated = root.join("truncated.zarr");
    write_zarr(&truncated, DIMS, &slices, &raw);
    truncate_half(&truncated.join("c/2/0/0"));
    assert_extract_fails(&truncated, &["truncated.zarr", "slices 20..30"]);
    let zstd = json!({"name": "zstd", "configuration": {"level": 3, "checksum": false}});
    let squeezed = root.join("squeezed.zarr");
    write_zarr(
        &squeezed,
        DIMS,
        &slices,
        &Layout::v3([10, 36, 40], "uint16", zstd),
    );
    truncate_half(&squeezed.join("c/1/0/0"));
    assert_extract_fails(&squeezed, &["squeezed.zarr", "slices 10..20"]);

    // Wrong dimensionality: 2-D, and 4-D with a leading axis of 2.
    let flat = root.join("flat.zarr");
    std::fs::create_dir(&flat).unwrap();
    std::fs::write(
        flat.join(".zarray"),
        json!({"zarr_format": 2, "shape": [36, 40], "chunks": [36, 40], "dtype": "<u2",
               "compressor": null, "fill_value": 0, "order": "C", "filters": null})
        .to_string(),
    )
    .unwrap();
    assert_extract_fails(&flat, &["flat.zarr", "shape [36, 40]", "3-D arrays"]);
    let two = root.join("two.zarr");
    std::fs::create_dir(&two).unwrap();
    std::fs::write(
        two.join(".zarray"),
        json!({"zarr_format": 2, "shape": [2, 30, 36, 40], "chunks": [1, 30, 36, 40],
               "dtype": "<u2", "compressor": null, "fill_value": 0, "order": "C", "filters": null})
        .to_string(),
    )
    .unwrap();
    assert_extract_fails(&two, &["shape [2, 30, 36, 40]", "first axis has size 1"]);

    // Data types crease does not read, and a codec this build lacks.
    let wide = root.join("wide.zarr");
    std::fs::create_dir(&wide).unwrap();
    let (name, text) = Layout::v3([10, 36, 40], "int64", json!(null)).metadata(DIMS, json!({}));
    std::fs::write(wide.join(name), text).unwrap();
    assert_extract_fails(&wide, &["wide.zarr", "\"int64\" is not supported", "u16"]);
    let bz2 = root.join("bz2.zarr");
    std::fs::create_dir(&bz2).unwrap();
    let layout = Layout::v2([10, 36, 40], "<u2", json!({"id": "bz2", "level": 1}));
    let (name, text) = layout.metadata(DIMS, json!({}));
    std::fs::write(bz2.join(name), text).unwrap();
    assert_extract_fails(
        &bz2,
        &[
            "bz2.zarr",
            "codec bz2 is not supported",
            "reads the Zarr codecs",
        ],
    );

    // A group of several arrays names them; an empty group says so.
    let several = root.join("several.zarr");
    write_group_v3(&several, json!({}));
    write_zarr(&several.join("raw"), DIMS, &slices, &raw);
    write_zarr(&several.join("labels"), DIMS, &slices, &raw);
    assert_extract_fails(
        &several,
        &["holds 2 arrays", "labels", "raw", "several.zarr/"],
    );
    let lonely = root.join("lonely.zarr");
    write_group_v2(&lonely, json!({}));
    assert_extract_fails(&lonely, &["holds no array"]);
}

/// Peak RSS of `extract` on a 256×256×`depth` Zarr box with 16-slice chunks.
fn zarr_extract_rss(root: &Path, depth: usize) -> u64 {
    let dims = format!("256,256,{depth}");
    let nrrd = root.join(format!("box{depth}.nrrd"));
    run_ok(&[
        "synth",
        "box",
        "--dims",
        &dims,
        "--rotate",
        "10,20,30",
        "-o",
        s(&nrrd),
    ]);
    let zarr = root.join(format!("box{depth}.zarr"));
    let zstd = json!({"name": "zstd", "configuration": {"level": 1, "checksum": false}});
    let layout = Layout::v3([16, 256, 256], "uint16", zstd);
    let grid = [256, 256, depth];
    let (name, text) = layout.metadata(grid, json!({}));
    std::fs::create_dir_all(&zarr).unwrap();
    std::fs::write(zarr.join(name), text).unwrap();
    let store = Arc::new(FilesystemStore::new(&zarr).unwrap());
    let array = Array::open(store, "/").unwrap();
    let mut src = open(s(&nrrd), &RawLayout::default()).unwrap();
    let mut slice = vec![0f32; 256 * 256];
    for z0 in (0..depth as u64).step_by(16) {
        let z1 = (z0 + 16).min(depth as u64);
        let mut layer: Vec<u16> = Vec::new();
        for _ in z0..z1 {
            src.next_slice(&mut slice).unwrap();
            layer.extend(slice.iter().map(|&v| v as u16));
        }
        array
            .store_array_subset(&[z0..z1, 0..256, 0..256], layer.as_slice())
            .unwrap();
    }
    std::fs::remove_file(&nrrd).unwrap();
    let mesh = root.join("m.ply");
    let mut child = crease()
        .args([
            "extract",
            s(&zarr),
            "--iso",
            "15500",
            "-o",
            s(&mesh),
            "--quiet",
        ])
        .args(["--threads", "2"])
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let measured = wait_measured(&mut child);
    assert_eq!(measured.code, 0);
    measured.max_rss_bytes
}

#[test]
fn extract_memory_is_flat_in_depth_on_zarr() {
    let dir = tempfile::tempdir().unwrap();
    let a = zarr_extract_rss(dir.path(), 256);
    let b = zarr_extract_rss(dir.path(), 512);
    eprintln!(
        "zarr extract peak RSS: depth 256 {} MB, depth 512 {} MB",
        a / 1_000_000,
        b / 1_000_000
    );
    assert!((b as f64) < 1.1 * a as f64, "depth 512 {b} vs 256 {a}");
}
