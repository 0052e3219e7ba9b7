//! Resource-limit and degenerate inputs through the binary, each with its
//! defined answer (the README's bad-input table lists them with these test
//! names). Refusals exit 2 with one paragraph naming the problem; inputs that
//! are valid but hold no surface exit 0 with an empty mesh and say why.
//! Header-level cases already covered through the library live in
//! tests/volume_errors.rs; these add the command-line paths.

mod common;

use common::{assert_clean_failure, crease, run, run_ok};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Stdio;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Little-endian f32 samples as bytes.
fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The vertex and face counts of a PLY file.
fn ply_counts(path: &Path) -> (u64, u64) {
    let r = crease::mesh::PlyReader::open(path).unwrap();
    (r.n_vertices(), r.n_faces())
}

/// Asserts that `dir` holds exactly the files `names`.
fn assert_only(dir: &Path, names: &[&str]) {
    let mut left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    let mut want: Vec<String> = names.iter().map(|n| n.to_string()).collect();
    want.sort();
    assert_eq!(left, want, "files in {}", dir.display());
}

#[test]
fn dims_overflowing_64_bits_on_the_command_line_and_in_a_header() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0u8; 64]);
    let mesh = dir.path().join("m.ply");
    for cmd in [
        vec!["info", s(&raw)],
        vec!["extract", s(&raw), "--iso", "1", "-o", s(&mesh)],
    ] {
        let mut args = cmd.clone();
        args.extend(["--dims", "4294967296,4294967296,2", "--dtype", "u8"]);
        assert_clean_failure(&run(&args), 2, &["v.raw", "overflow 64 bits"]);
    }
    let hdr = write(
        dir.path(),
        "h.nrrd",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4294967296 4294967296 2\nencoding: raw\n\n\0\0",
    );
    let out = run(&["extract", s(&hdr), "--iso", "1", "-o", s(&mesh)]);
    assert_clean_failure(&out, 2, &["h.nrrd", "overflow 64 bits"]);
    assert_only(dir.path(), &["v.raw", "h.nrrd"]);
}

#[test]
fn slices_too_large_for_memory_end_with_a_clear_out_of_memory_error() {
    // 10^10 samples per slice: 40 GB as f32, more than the machine has. The
    // refused allocation ends the run cleanly (exit 1), not with an abort.
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("m.ply");
    for cmd in [
        vec!["info", "-"],
        vec![
            "extract",
            "-",
            "--iso",
            "1",
            "-o",
            s(&mesh),
            "--temp-dir",
            s(dir.path()),
        ],
    ] {
        let mut args = cmd.clone();
        args.extend(["--dims", "100000,100000,4", "--dtype", "u8"]);
        let out = run(&args);
        assert_clean_failure(&out, 1, &["out of memory", "bytes was refused"]);
    }
    assert_only(dir.path(), &[]);
}

#[test]
fn isovalue_nan_and_infinite_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0u8; 64]);
    let mesh = dir.path().join("m.ply");
    for iso in [
        "--iso=nan",
        "--iso=NaN",
        "--iso=inf",
        "--iso=-inf",
        "--iso=1e40",
    ] {
        let out = run(&[
            "extract",
            s(&raw),
            "--dims",
            "4,4,4",
            "--dtype",
            "u8",
            iso,
            "-o",
            s(&mesh),
        ]);
        assert_clean_failure(&out, 2, &["--iso must be a finite number"]);
    }
    assert_only(dir.path(), &["v.raw"]);
}

#[test]
fn zero_negative_and_nan_spacing_flags_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0u8; 64]);
    for sp in ["1,0,1", "1,-1,1", "nan,1,1", "1,1,inf"] {
        let out = run(&[
            "info",
            s(&raw),
            "--dims",
            "4,4,4",
            "--dtype",
            "u8",
            "--spacing",
            sp,
        ]);
        assert_clean_failure(&out, 2, &["spacings must be finite and positive", sp]);
    }
    let hdr = write(
        dir.path(),
        "z.nrrd",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 1 0 1\nencoding: raw\n\n\0\0\0\0\0\0\0\0",
    );
    assert_clean_failure(&run(&["info", s(&hdr)]), 2, &["z.nrrd", "spacing"]);
}

#[test]
fn one_voxel_thick_volumes_are_refused_along_each_axis() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0u8; 100]);
    let mesh = dir.path().join("m.ply");
    for (dims, axis) in [("1,10,10", "x"), ("10,1,10", "y"), ("10,10,1", "z")] {
        let out = run(&[
            "extract",
            s(&raw),
            "--dims",
            dims,
            "--dtype",
            "u8",
            "--iso",
            "1",
            "-o",
            s(&mesh),
        ]);
        let along = format!("1 sample(s) along {axis}");
        assert_clean_failure(&out, 2, &["v.raw", &along, "at least 2 samples"]);
    }
    assert_only(dir.path(), &["v.raw"]);
}

#[test]
fn smallest_volume_two_samples_per_axis_works() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0, 0, 0, 0, 0, 0, 0, 200]);
    let mesh = dir.path().join("m.ply");
    let out = run_ok(&[
        "extract",
        s(&raw),
        "--dims",
        "2,2,2",
        "--dtype",
        "u8",
        "--iso",
        "100",
        "-o",
        s(&mesh),
    ]);
    // One corner above: the surface only touches the grid boundary, so no
    // triangle is written (the corner cube's DMC vertex is, unreferenced).
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("only touches the grid boundary"),
        "{stderr}"
    );
    assert_eq!(ply_counts(&mesh).1, 0);
}

/// Runs extract on an 8³ f32 raw volume and returns (exit code, stderr, counts).
fn extract_f32(dir: &Path, name: &str, v: &[f32], iso: &str) -> (i32, String, (u64, u64)) {
    let raw = write(dir, &format!("{name}.raw"), &f32_bytes(v));
    let mesh = dir.join(format!("{name}.ply"));
    let out = run(&[
        "extract",
        s(&raw),
        "--dims",
        "8,8,8",
        "--dtype",
        "f32",
        &format!("--iso={iso}"),
        "-o",
        s(&mesh),
    ]);
    let counts = if mesh.exists() {
        ply_counts(&mesh)
    } else {
        (u64::MAX, u64::MAX)
    };
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    (out.status.code().unwrap_or(-1), err, counts)
}

#[test]
fn no_surface_constant_volume_and_isovalue_outside_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (code, err, counts) = extract_f32(d, "const", &[7.0; 512], "7");
    assert_eq!((code, counts), (0, (0, 0)), "{err}");
    assert!(
        err.contains("no surface") && err.contains("data range 7 .. 7"),
        "{err}"
    );
    let ramp: Vec<f32> = (0..512).map(|i| (i / 64) as f32).collect();
    for iso in ["-5", "100"] {
        let (code, err, counts) = extract_f32(d, "ramp", &ramp, iso);
        assert_eq!((code, counts), (0, (0, 0)), "{err}");
        assert!(
            err.contains("no surface") && err.contains("data range 0 .. 7"),
            "{err}"
        );
    }
}

#[test]
fn nan_and_infinite_samples() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // All NaN: no finite sample, no surface, exit 0.
    let (code, err, counts) = extract_f32(d, "nan", &[f32::NAN; 512], "0.5");
    assert_eq!((code, counts), (0, (0, 0)), "{err}");
    assert!(err.contains("no finite samples"), "{err}");
    // A block with +inf inside and -inf scattered outside: a mesh with finite
    // positions (±inf are just above / below every isovalue).
    let v: Vec<f32> = (0..512)
        .map(|i| {
            let (x, y, z) = (i % 8, (i / 8) % 8, i / 64);
            let inside = [x, y, z].iter().all(|&c| (2..6).contains(&c));
            match (inside, x == 3 && y == 3, i % 7 == 0) {
                (true, true, _) => f32::INFINITY,
                (true, false, _) => 1.0,
                (false, _, true) => f32::NEG_INFINITY,
                _ => 0.0,
            }
        })
        .collect();
    for method in ["mergesharp", "dc", "mc"] {
        let raw = write(d, "inf.raw", &f32_bytes(&v));
        let mesh = d.join("inf.ply");
        run_ok(&[
            "extract",
            s(&raw),
            "--dims",
            "8,8,8",
            "--dtype",
            "f32",
            "--iso",
            "0.5",
            "-o",
            s(&mesh),
            "--method",
            method,
            "--quiet",
        ]);
        let mut r = crease::mesh::PlyReader::open(&mesh).unwrap();
        let mut n = 0;
        while let Some(p) = r.next_vertex().unwrap() {
            assert!(p.pos.iter().all(|c| c.is_finite()), "{method}: {:?}", p.pos);
            n += 1;
        }
        assert!(n > 0, "{method}: empty mesh");
    }
}

#[test]
fn unknown_dtype_threads_zero_and_short_stdin() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "v.raw", &[0u8; 64]);
    for dt in ["u64", "float", "int16"] {
        let out = run(&["info", s(&raw), "--dims", "4,4,4", "--dtype", dt]);
        assert_clean_failure(&out, 2, &["unknown dtype", "expected one of u8"]);
    }
    // --threads 0 means "all cores", as when it is not given.
    let mesh = dir.path().join("m.ply");
    run_ok(&[
        "extract",
        s(&raw),
        "--dims",
        "4,4,4",
        "--dtype",
        "u8",
        "--iso",
        "1",
        "-o",
        s(&mesh),
        "--threads",
        "0",
        "--quiet",
    ]);
    std::fs::remove_file(&mesh).unwrap();
    // Nothing on stdin where a volume was promised.
    let mut child = crease()
        .args([
            "extract", "-", "--dims", "4,4,4", "--dtype", "u8", "--iso", "1", "-o",
        ])
        .arg(&mesh)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&[1, 2, 3]).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_clean_failure(
        &out,
        2,
        &["truncated", "stdin ends early", "z-slice 0 of 4"],
    );
    assert_only(dir.path(), &["v.raw"]);
}
