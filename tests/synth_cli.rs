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
        (&["synth", "sphere", "--dims", "4,4,4", "-o", out], "shape"),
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
