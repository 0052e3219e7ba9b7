//! DICOM series input (issue 17, part 2). Every series here is written by the
//! test itself with dicom-object's writing API (and, for RLE Lossless, a
//! hand-made PackBits encoder).
//!
//! * Round trip: a 64-slice synth volume written as NRRD and as a DICOM series
//!   (shuffled file names that do not sort like the positions, scrambled
//!   Instance Numbers, rescale intercept −1024, anisotropic Pixel Spacing, a
//!   text file beside the slices) extracts to the same mesh bytes.
//! * Values: u8, 12-bit unsigned with intercept, signed i16, a fractional
//!   slope — each read back exactly (as f32) with the dtype that holds it.
//! * Order along the normal of an oblique (coronal) orientation; spacing from
//!   Slice Thickness when positions are missing.
//! * Errors: a missing slice, a sideways drift, two series without
//!   `--series` (and `info` listing them), colour images — each a clean
//!   exit 2 naming what is wrong, with no output file left.
//! * Streaming: the header scan opens a series whose pixel data is cut short;
//!   the cut file fails only when its slice is read.

mod common;

use common::dicom_write::{write_img, Img};
use common::{assert_clean_failure, run, run_ok};
use crease::volume::{open, Dtype, RawLayout, SliceSource};
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every slice of `src` (test volumes are tiny).
fn read_all(src: &mut dyn SliceSource) -> Vec<Vec<f32>> {
    let n = src.info().grid.slice_len();
    (0..src.info().grid.dims[2])
        .map(|_| {
            let mut v = vec![0f32; n];
            src.next_slice(&mut v).expect("slice reads");
            v
        })
        .collect()
}

fn open_ok(p: &Path, series: Option<&str>) -> Box<dyn SliceSource> {
    let layout = RawLayout {
        series: series.map(String::from),
        ..RawLayout::default()
    };
    open(s(p), &layout).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A small series of `n` slices at z = 5 + 2k, values from `value(x, y, z)`.
fn small_series(dir: &Path, series: &str, n: usize, size: [usize; 2], tweak: impl Fn(&mut Img)) {
    std::fs::create_dir_all(dir).unwrap();
    for k in 0..n {
        let stored = (0..size[0] * size[1])
            .map(|i| (i % size[0] + 3 * (i / size[0]) + 10 * k) as i64)
            .collect();
        let mut img = Img::axial(series, size[0], size[1], 5.0 + 2.0 * k as f64, stored);
        img.instance = k as i64 + 1;
        tweak(&mut img);
        write_img(&dir.join(format!("{series}-{k}.dcm")), &img);
    }
}

#[test]
fn a_64_slice_series_meshes_to_the_same_bytes_as_the_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let nrrd = root.join("ref.nrrd");
    run_ok(&[
        "synth",
        "block",
        "--dims",
        "36,30,64",
        "--spacing",
        "0.5,0.6,0.8",
        "--rotate",
        "12,-20,7",
        "--noise",
        "400",
        "--dtype",
        "u16",
        "-o",
        s(&nrrd),
    ]);
    let slices = read_all(open_ok(&nrrd, None).as_mut());
    // Stored = value + 1024 with intercept −1024: the values come back only if
    // the rescale is applied. Files named by a permutation of the slice index
    // (no extension), Instance Numbers scrambled another way: only the
    // position along the normal gives the right order. Positions start at
    // z = 0 so that the grid is the NRRD's (origin 0).
    let series = root.join("series");
    std::fs::create_dir(&series).unwrap();
    let n = slices.len();
    for (k, sl) in slices.iter().enumerate() {
        let stored = sl.iter().map(|&v| v as i64 + 1024).collect();
        let mut img = Img::axial("1.2.826.0.1.99.1", 36, 30, 0.8 * k as f64, stored);
        img.position = Some([0.0, 0.0, 0.8 * k as f64]);
        img.pixel_spacing = [0.6, 0.5];
        img.intercept = -1024.0;
        img.instance = ((k * 29) % n) as i64 + 1;
        write_img(&series.join(format!("IM{}", (k * 37 + 11) % n)), &img);
    }
    std::fs::write(series.join("README.txt"), "exported by the console").unwrap();

    let info = run_ok(&["info", s(&series), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(j["dims"], serde_json::json!([36, 30, 64]));
    let sp: Vec<f64> = serde_json::from_value(j["spacing"].clone()).unwrap();
    for (a, b) in sp.iter().zip([0.5, 0.6, 0.8]) {
        assert!((a - b).abs() < 1e-9, "spacing {sp:?}");
    }
    assert_eq!(j["origin"], serde_json::json!([0.0, 0.0, 0.0]));
    // u16 stored with intercept −1024 may reach 64511: i32 holds every value.
    assert_eq!(j["dtype"], "i32");
    let format = j["format"].as_str().unwrap();
    for needle in [
        "DICOM series 1.2.826.0.1.99.1",
        "64 files",
        "intercept -1024",
        "1 non-DICOM",
    ] {
        assert!(format.contains(needle), "format lacks {needle:?}: {format}");
    }
    // The values themselves, slice by slice, in position order.
    assert_eq!(read_all(open_ok(&series, None).as_mut()), slices);

    let mut meshes = Vec::new();
    for (what, input) in [("nrrd", s(&nrrd)), ("dicom", s(&series))] {
        let mesh = root.join(format!("{what}.ply"));
        let out = run(&["extract", input, "--iso", "15500", "-o", s(&mesh)]);
        assert!(
            out.status.success(),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        meshes.push(std::fs::read(&mesh).unwrap());
    }
    assert!(meshes[0].len() > 10_000, "the reference mesh is not empty");
    assert!(
        meshes[0] == meshes[1],
        "the DICOM series' mesh differs from the NRRD's"
    );
}

#[test]
fn every_sample_type_reads_back_rescaled_with_the_dtype_that_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    // (name, bits allocated, stored, signed, slope, intercept, stored value of
    // pixel i in slice k, expected dtype)
    type Case = (
        &'static str,
        u16,
        u16,
        bool,
        f64,
        f64,
        fn(usize, usize) -> i64,
        Dtype,
    );
    let cases: [Case; 5] = [
        (
            "u8",
            8,
            8,
            false,
            1.0,
            0.0,
            |i, k| ((i * 7 + k * 31) % 256) as i64,
            Dtype::U8,
        ),
        (
            "u12",
            16,
            12,
            false,
            1.0,
            -1024.0,
            |i, k| ((i * 97 + k * 1000) % 4096) as i64,
            Dtype::I16,
        ),
        (
            "i16",
            16,
            16,
            true,
            1.0,
            0.0,
            |i, k| (i as i64 * 911 + k as i64 * 5000) % 65536 - 32768,
            Dtype::I16,
        ),
        (
            "u16",
            16,
            16,
            false,
            1.0,
            0.0,
            |i, k| ((i * 613 + k * 7001) % 65536) as i64,
            Dtype::U16,
        ),
        (
            "frac",
            16,
            16,
            false,
            0.5,
            -100.25,
            |i, k| ((i * 613 + k * 7001) % 65536) as i64,
            Dtype::F32,
        ),
    ];
    for (name, alloc, stored_bits, signed, slope, intercept, value, dtype) in cases {
        let d = dir.path().join(name);
        std::fs::create_dir(&d).unwrap();
        let (w, h, n) = (7, 5, 4);
        let mut expected = Vec::new();
        for k in 0..n {
            let stored: Vec<i64> = (0..w * h).map(|i| value(i, k)).collect();
            expected.push(
                stored
                    .iter()
                    .map(|&v| (v as f64 * slope + intercept) as f32)
                    .collect::<Vec<f32>>(),
            );
            let mut img = Img::axial("1.2.3.4", w, h, 5.0 + 2.5 * k as f64, stored);
            img.bits_allocated = alloc;
            img.bits_stored = stored_bits;
            img.signed = signed;
            img.slope = slope;
            img.intercept = intercept;
            img.pixel_spacing = [0.25, 0.75];
            write_img(&d.join(format!("s{k}.dcm")), &img);
        }
        let mut src = open_ok(&d, None);
        let info = src.info().clone();
        assert_eq!(info.dtype, dtype, "{name}");
        assert_eq!(info.grid.dims, [w, h, n], "{name}");
        assert_eq!(
            info.grid.spacing,
            [0.75, 0.25, 2.5],
            "{name}: x = column spacing"
        );
        assert_eq!(info.grid.origin, [-10.0, 20.0, 5.0], "{name}");
        assert_eq!(read_all(src.as_mut()), expected, "{name}");
    }
}

#[test]
fn rle_lossless_slices_read_like_uncompressed_ones() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, rle) = (dir.path().join("plain"), dir.path().join("rle"));
    for (d, compress) in [(&plain, false), (&rle, true)] {
        small_series(d, "1.2.5", 5, [9, 6], |img| {
            img.rle = compress;
            img.bits_stored = 12;
            img.intercept = -1024.0;
            for v in img.stored.iter_mut() {
                *v = (*v * 37) % 4096;
            }
        });
    }
    let mut a = open_ok(&plain, None);
    let mut b = open_ok(&rle, None);
    assert!(
        b.info().format.contains("RLE Lossless"),
        "{}",
        b.info().format
    );
    let (va, vb) = (read_all(a.as_mut()), read_all(b.as_mut()));
    assert_eq!(va, vb);
    assert!(va[4].iter().any(|&v| v > 1000.0), "values span the range");
}

#[test]
fn slices_are_ordered_along_the_normal_of_an_oblique_orientation() {
    // Coronal: rows along +x, columns along −z, so the normal is +y. Files and
    // Instance Numbers run opposite to the positions.
    let dir = tempfile::tempdir().unwrap();
    let n = 6;
    for k in 0..n {
        let stored = vec![k as i64 * 100; 4 * 3];
        let mut img = Img::axial("1.9", 4, 3, 0.0, stored);
        img.orientation = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
        img.position = Some([2.0, -30.0 + 1.5 * k as f64, 7.0]);
        img.instance = (n - k) as i64;
        write_img(&dir.path().join(format!("a{}.dcm", n - k)), &img);
    }
    let mut src = open_ok(dir.path(), None);
    let g = src.info().grid;
    assert_eq!(g.spacing, [1.0, 1.0, 1.5]);
    // Origin: the first slice's position projected on row, column, normal.
    assert_eq!(g.origin, [2.0, -7.0, -30.0]);
    let firsts: Vec<f32> = read_all(src.as_mut()).iter().map(|s| s[0]).collect();
    assert_eq!(firsts, [0.0, 100.0, 200.0, 300.0, 400.0, 500.0]);

    // Without positions: Instance Number order, z spacing from Slice Thickness.
    let bare = tempfile::tempdir().unwrap();
    for k in 0..4 {
        let mut img = Img::axial("1.10", 4, 3, 0.0, vec![k * 10; 12]);
        img.position = None;
        img.thickness = Some(3.0);
        img.instance = 4 - k;
        write_img(&bare.path().join(format!("b{k}.dcm")), &img);
    }
    let mut src = open_ok(bare.path(), None);
    assert_eq!(src.info().grid.spacing[2], 3.0);
    assert!(
        src.info().format.contains("Slice Thickness"),
        "{}",
        src.info().format
    );
    let firsts: Vec<f32> = read_all(src.as_mut()).iter().map(|s| s[0]).collect();
    assert_eq!(firsts, [30.0, 20.0, 10.0, 0.0]);
}

/// Runs `extract INPUT -o mesh.ply` expecting a clean exit 2 with `needles`
/// and no mesh left behind.
fn assert_extract_fails(input: &Path, extra: &[&str], needles: &[&str]) {
    let out_dir = tempfile::tempdir().unwrap();
    let mesh = out_dir.path().join("m.ply");
    let mut args = vec!["extract", s(input), "--iso", "50", "-o", s(&mesh)];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert_clean_failure(&out, 2, needles);
    assert!(!mesh.exists(), "no mesh is left behind");
    let left: Vec<PathBuf> = std::fs::read_dir(out_dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
}

#[test]
fn a_missing_slice_and_a_sideways_drift_are_errors_naming_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("gap");
    small_series(&d, "1.7", 8, [6, 5], |_| {});
    std::fs::remove_file(d.join("1.7-4.dcm")).unwrap();
    assert_extract_fails(
        &d,
        &[],
        &[
            "uneven slice gaps",
            "4.0000 between",
            "1.7-3.dcm",
            "1.7-5.dcm",
            "1 slice(s) missing",
        ],
    );
    // Three files left of four: the smaller of the two gaps is the spacing.
    let short = dir.path().join("short");
    small_series(&short, "1.14", 4, [6, 5], |_| {});
    std::fs::remove_file(short.join("1.14-2.dcm")).unwrap();
    assert_extract_fails(
        &short,
        &[],
        &["1.14-1.dcm", "1.14-3.dcm", "1 slice(s) missing"],
    );
    let tilt = dir.path().join("tilt");
    small_series(&tilt, "1.8", 6, [6, 5], |img| {
        let p = img.position.unwrap();
        img.position = Some([p[0], p[1] + 0.3 * (p[2] - 5.0), p[2]]);
    });
    assert_extract_fails(&tilt, &[], &["drift sideways", "gantry tilt"]);
    let twice = dir.path().join("twice");
    small_series(&twice, "1.11", 4, [6, 5], |img| {
        img.position = Some([0.0, 0.0, 1.0])
    });
    assert_extract_fails(&twice, &[], &["same slice position"]);
}

#[test]
fn two_series_in_one_folder_need_series_and_info_lists_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    small_series(d, "1.2.40.1", 4, [6, 5], |_| {});
    small_series(d, "1.2.40.2", 3, [8, 7], |img| {
        img.pixel_spacing = [0.5, 0.5]
    });
    assert_extract_fails(
        d,
        &[],
        &[
            "holds 2 DICOM series",
            "--series",
            "1.2.40.1",
            "1.2.40.2",
            "4 files of 6 x 5",
            "3 files of 8 x 7",
        ],
    );
    assert_extract_fails(d, &["--series", "9.9"], &["no series 9.9", "1.2.40.1"]);

    let info = run_ok(&["info", s(d)]);
    let text = String::from_utf8_lossy(&info.stdout);
    for needle in ["2 series", "1.2.40.1", "1.2.40.2", "--series"] {
        assert!(text.contains(needle), "info lacks {needle:?}: {text}");
    }
    let info = run(&["info", s(d), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(j["series"].as_array().unwrap().len(), 2);
    assert_eq!(j["series"][1]["uid"], "1.2.40.2");
    assert_eq!(j["series"][1]["files"], 3);

    let info = run_ok(&["info", s(d), "--series", "1.2.40.2", "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(j["dims"], serde_json::json!([8, 7, 3]));
    assert_eq!(j["spacing"], serde_json::json!([0.5, 0.5, 2.0]));

    // One file named alone stands for its series.
    let src = open_ok(&d.join("1.2.40.1-2.dcm"), None);
    assert_eq!(src.info().grid.dims, [6, 5, 4]);
    // A glob picks the files of one series.
    let src = open_ok(&d.join("1.2.40.2-*.dcm"), None);
    assert_eq!(src.info().grid.dims, [8, 7, 3]);
}

#[test]
fn colour_images_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    small_series(dir.path(), "1.12", 3, [4, 4], |img| {
        img.samples_per_pixel = 3;
        img.bits_allocated = 8;
        img.bits_stored = 8;
        img.stored = vec![9; 4 * 4 * 3];
    });
    assert_extract_fails(dir.path(), &[], &["RGB", "monochrome", "1.12-0.dcm"]);
}

#[test]
fn opening_reads_headers_only_and_a_cut_file_fails_when_its_slice_is_read() {
    let dir = tempfile::tempdir().unwrap();
    small_series(dir.path(), "1.13", 5, [64, 64], |_| {});
    // Cut slice 3's file in the middle of its pixel data.
    let cut = dir.path().join("1.13-3.dcm");
    let len = std::fs::metadata(&cut).unwrap().len();
    let bytes = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &bytes[..(len - 4000) as usize]).unwrap();
    let mut src = open_ok(dir.path(), None);
    assert_eq!(src.info().grid.dims, [64, 64, 5]);
    let mut slice = vec![0f32; 64 * 64];
    for z in 0..3 {
        src.next_slice(&mut slice)
            .unwrap_or_else(|e| panic!("slice {z}: {e}"));
    }
    let err = src
        .next_slice(&mut slice)
        .expect_err("the cut file fails")
        .to_string();
    assert!(err.contains("1.13-3.dcm"), "{err}");
    // Through the CLI: a clean exit 2 naming the file.
    assert_extract_fails(dir.path(), &[], &["1.13-3.dcm"]);
}
