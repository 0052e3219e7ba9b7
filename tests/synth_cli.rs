//! `crease synth` through the binary: files, stdout, the truth file, usage errors.

mod common;

use crease::synth::{GroundTruth, Shape, SynthSpec, SynthVolume};
use crease::volume::{Dtype, RawLayout};

#[test]
fn writes_a_volume_and_its_truth_that_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.nhdr");
    let truth = dir.path().join("v.json");
    let o = common::run(&[
        "synth",
        "block",
        "--dims",
        "20,18,16",
        "--spacing",
        "1,1,1.5",
        "--rotate",
        "10,-20,30",
        "--noise",
        "50",
        "--seed",
        "9",
        "--compress",
        "zstd",
        "--truth",
        truth.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("crease synth: block 20×18×16") && err.contains("16 corners"),
        "{err}"
    );
    assert!(o.stdout.is_empty());
    assert!(dir.path().join("v.raw.zst").exists());
    let spec = SynthSpec {
        shape: Shape::Block,
        dims: [20, 18, 16],
        spacing: [1.0, 1.0, 1.5],
        rotate_deg: [10.0, -20.0, 30.0],
        noise: 50.0,
        seed: 9,
        ..Default::default()
    };
    let vol = SynthVolume::new(&spec).unwrap();
    let mut r = crease::volume::open(out.to_str().unwrap(), &RawLayout::default()).unwrap();
    assert_eq!(r.info().grid.spacing, [1.0, 1.0, 1.5]);
    let (mut a, mut b) = (vec![0.0; 360], vec![0.0; 360]);
    for k in 0..16 {
        r.next_slice(&mut a).unwrap();
        vol.fill_slice(k, &mut b).unwrap();
        assert_eq!(a, b, "slice {k}");
    }
    let t = GroundTruth::read(&truth).unwrap();
    assert_eq!(t.corners.len(), 16);
    assert_eq!(t.dims, [20, 18, 16]);
    assert_eq!(t.isovalue, 15500.0);
    let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(leftovers, 3, "only v.nhdr, v.raw.zst and v.json");
}

#[test]
fn stdout_receives_raw_samples_only() {
    let o = common::run(&[
        "synth",
        "octahedron",
        "--dims",
        "8,7,6",
        "--dtype",
        "f32",
        "--endian",
        "big",
        "-o",
        "-",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.stdout.len(), 8 * 7 * 6 * 4);
    let vol = SynthVolume::new(&SynthSpec {
        shape: Shape::Octahedron,
        dims: [8, 7, 6],
        dtype: Dtype::F32,
        ..Default::default()
    })
    .unwrap();
    let mut s = vec![0.0; 56];
    vol.fill_slice(3, &mut s).unwrap();
    let off = 3 * 56 * 4;
    for (i, v) in s.iter().enumerate() {
        let b: [u8; 4] = o.stdout[off + 4 * i..off + 4 * i + 4].try_into().unwrap();
        assert_eq!(f32::from_be_bytes(b), *v);
    }
}

#[test]
fn bad_options_are_usage_errors_that_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.nrrd");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["synth", "box", "--dims", "1,4,4", "-o", out], "--dims"),
        (
            &["synth", "box", "--dims", "4,4,4", "--blur", "-1", "-o", out],
            "--blur",
        ),
        (
            &[
                "synth", "box", "--dims", "4,4,4", "--dtype", "u8", "--range", "0,300", "-o", out,
            ],
            "--range",
        ),
        (
            &[
                "synth", "box", "--dims", "4,4,4", "--noise", "-2", "-o", out,
            ],
            "--noise",
        ),
        (
            &["synth", "dodecahedron", "--dims", "4,4,4", "-o", out],
            "shape",
        ),
        (
            &[
                "synth",
                "box",
                "--dims",
                "4,4,4",
                "--compress",
                "zstd",
                "-o",
                out,
            ],
            "zstd",
        ),
        (
            &["synth", "box", "--dims", "4,4,4", "--truth", out, "-o", out],
            "--truth",
        ),
    ];
    for (args, word) in cases {
        let o = common::run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(word), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing left behind"
    );
}

/// Runs `crease synth SHAPE --dims 40,40,40 ARGS --truth` and reads the truth back.
fn truth_of(shape: &str, extra: &[&str]) -> GroundTruth {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.nhdr");
    let truth = dir.path().join("v.json");
    let mut args = vec![
        "synth",
        shape,
        "--dims",
        "40,40,40",
        "--rotate",
        "20,-35,50",
    ];
    args.extend_from_slice(extra);
    args.extend([
        "--truth",
        truth.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let o = common::run(&args);
    assert!(
        o.status.success(),
        "{shape}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    GroundTruth::read(&truth).unwrap()
}

/// (corners, edges, concave edges, corners of degree 3).
fn counts(t: &GroundTruth) -> (usize, usize, usize, usize) {
    (
        t.corners.len(),
        t.sharp_edges.len(),
        t.sharp_edges.iter().filter(|e| !e.convex).count(),
        t.corners.iter().filter(|c| c.edges == 3).count(),
    )
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() < 1e-9 * b.abs().max(1.0),
        "{what}: {a} vs {b}"
    );
}

/// A shape, its extra synth flags and its expected feature counts.
type ShapeCase<'a> = (&'a str, &'a [&'a str], (usize, usize, usize, usize));

#[test]
fn every_new_shape_has_its_documented_features_through_the_cli() {
    let side = crease::synth::DEFAULT_SIZE_FRACTION * 39.0;
    let h = 0.5 * side;
    let cases: [ShapeCase; 14] = [
        ("prism", &[], (12, 18, 0, 12)),
        ("prism", &["--sides", "8"], (16, 24, 0, 16)),
        ("rhombus", &[], (8, 12, 0, 8)),
        ("tetrahedron", &[], (4, 6, 0, 4)),
        ("lblock", &[], (12, 18, 1, 12)),
        ("pocket", &[], (16, 24, 8, 16)),
        ("drilled", &[], (8, 20, 0, 8)),
        ("counterbore", &[], (8, 16, 1, 8)),
        ("stack", &[], (0, 6, 2, 0)),
        ("sphere", &[], (0, 0, 0, 0)),
        ("ellipsoid", &[], (0, 0, 0, 0)),
        ("torus", &[], (0, 0, 0, 0)),
        ("blob", &[], (0, 0, 0, 0)),
        ("rhombus", &["--angle", "40"], (8, 12, 0, 8)),
    ];
    for (shape, extra, expect) in cases {
        let t = truth_of(shape, extra);
        assert_eq!(counts(&t), expect, "{shape} {extra:?}");
        assert_eq!(t.expected_degree.deg3, expect.3, "{shape}");
        assert_eq!(t.expected_degree.gt3, 0, "{shape}");
        // Every polyline's length is the stated length (straight edges exactly,
        // circles within the chord error of ≤ 0.25-voxel segments).
        for e in &t.sharp_edges {
            let l: f64 = e
                .polyline
                .windows(2)
                .map(|w| {
                    (0..3)
                        .map(|i| (w[1][i] - w[0][i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .sum();
            assert!(
                (l - e.length).abs() < 1e-3 * e.length,
                "{shape}: {l} vs {}",
                e.length
            );
            assert!(
                (e.dihedral_deg - 90.0).abs() < 1e-9
                    || !matches!(
                        shape,
                        "lblock" | "pocket" | "drilled" | "counterbore" | "stack"
                    )
            );
        }
        let lengths: Vec<f64> = t.sharp_edges.iter().map(|e| e.length).collect();
        match (shape, extra) {
            ("prism", []) => {
                // Hexagon: side = circumradius; lateral edges the full height.
                assert_eq!(
                    lengths.iter().filter(|&&l| (l - side).abs() < 1e-9).count(),
                    6
                );
                assert_eq!(
                    lengths.iter().filter(|&&l| (l - h).abs() < 1e-9).count(),
                    12
                );
                let lateral: Vec<f64> = t
                    .sharp_edges
                    .iter()
                    .filter(|e| (e.length - side).abs() < 1e-9)
                    .map(|e| e.dihedral_deg)
                    .collect();
                assert!(
                    lateral.iter().all(|d| (d - 120.0).abs() < 1e-9),
                    "{lateral:?}"
                );
            }
            ("prism", _) => {
                let n135 = t
                    .sharp_edges
                    .iter()
                    .filter(|e| (e.dihedral_deg - 135.0).abs() < 1e-9)
                    .count();
                assert_eq!(n135, 8);
            }
            ("rhombus", []) => {
                let s = h.hypot(h * 30f64.to_radians().tan());
                assert_eq!(lengths.iter().filter(|&&l| (l - s).abs() < 1e-9).count(), 8);
                let acute = t
                    .sharp_edges
                    .iter()
                    .filter(|e| (e.dihedral_deg - 60.0).abs() < 1e-9)
                    .count();
                assert_eq!(acute, 2, "two 60° side edges");
            }
            ("tetrahedron", _) => {
                for e in &t.sharp_edges {
                    close(e.length, 8f64.sqrt() * h, "tetrahedron edge");
                    close(
                        e.dihedral_deg,
                        (1.0f64 / 3.0).acos().to_degrees(),
                        "tetrahedron dihedral",
                    );
                }
            }
            ("drilled", _) => {
                let circles: Vec<&crease::synth::SharpEdge> =
                    t.sharp_edges.iter().filter(|e| e.closed).collect();
                assert_eq!(circles.len(), 8);
                for c in circles {
                    close(c.length, 2.0 * std::f64::consts::PI * 3.0, "hole rim");
                    assert!(c.convex);
                }
            }
            ("counterbore", _) => {
                let mut circles: Vec<(f64, bool)> = t
                    .sharp_edges
                    .iter()
                    .filter(|e| e.closed)
                    .map(|e| (e.length, e.convex))
                    .collect();
                circles.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (small, big) = (
                    2.0 * std::f64::consts::PI * 3.0,
                    2.0 * std::f64::consts::PI * 6.0,
                );
                close(circles[0].0, small, "through-hole rim");
                close(circles[1].0, small, "through-hole top");
                close(circles[2].0, big, "bore");
                close(circles[3].0, big, "bore");
                assert!(circles[0].1 && circles[1].1);
                assert_eq!(circles[2..].iter().filter(|c| !c.1).count(), 1);
            }
            ("stack", _) => {
                let r = h;
                let mut l = lengths.clone();
                l.sort_by(f64::total_cmp);
                let tau = 2.0 * std::f64::consts::PI;
                for (got, want) in
                    l.iter()
                        .zip([r / 3.0, r / 3.0, 2.0 * r / 3.0, 2.0 * r / 3.0, r, r])
                {
                    close(*got, tau * want, "stack circle");
                }
            }
            _ => {}
        }
        // Every corner and polyline point inside the grid (any rotation fits).
        for p in t
            .corners
            .iter()
            .map(|c| c.position)
            .chain(t.sharp_edges.iter().flat_map(|e| e.polyline.clone()))
        {
            assert!(p.iter().all(|&v| v > 1.0 && v < 38.0), "{shape}: {p:?}");
        }
    }
}

#[test]
fn shape_options_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.nrrd");
    let out = out.to_str().unwrap();
    for (args, word) in [
        (
            vec![
                "synth", "prism", "--dims", "20,20,20", "--sides", "2", "-o", out,
            ],
            "--sides",
        ),
        (
            vec![
                "synth", "rhombus", "--dims", "20,20,20", "--angle", "120", "-o", out,
            ],
            "--angle",
        ),
        (
            vec![
                "synth",
                "drilled",
                "--dims",
                "20,20,20",
                "--hole-radius",
                "4",
                "-o",
                out,
            ],
            "--hole-radius",
        ),
    ] {
        let o = common::run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(word), "{err}");
    }
}
