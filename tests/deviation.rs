//! `crease deviation`: signed scan-to-nominal distances — a known offset gives
//! the known deviation, a synth mesh against a moved copy of itself (aligned
//! back to ~0 with `--align`), fandisk against its CAD mesh, bad inputs.

mod common;

use common::{assert_clean_failure, run, run_for_report, run_ok, shared_data};
use crease::mesh::PlyReader;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The box [0,10]³ as an OBJ (outward faces).
fn box_obj(path: &Path) {
    let text =
        "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 0 0 10\nv 10 0 10\nv 10 10 10\nv 0 10 10\n\
                f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    std::fs::write(path, text).unwrap();
}

/// Two grid patches over the box's top face, at z = 10 + δ and z = 10 − δ.
fn patches_ply(path: &Path, delta: f64) {
    let n = 11;
    let mut v = String::new();
    let mut f = String::new();
    for (k, z) in [10.0 + delta, 10.0 - delta].iter().enumerate() {
        let base = k * n * n;
        for j in 0..n {
            for i in 0..n {
                writeln!(v, "{} {} {z}", 2.0 + 0.6 * i as f64, 2.0 + 0.6 * j as f64).unwrap();
            }
        }
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = base + j * n + i;
                writeln!(f, "3 {} {} {}", a, a + 1, a + n + 1).unwrap();
                writeln!(f, "3 {} {} {}", a, a + n + 1, a + n).unwrap();
            }
        }
    }
    let header = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        2 * n * n,
        2 * (n - 1) * (n - 1)
    );
    std::fs::write(path, header + &v + &f).unwrap();
}

/// Positions and deviations of a `crease deviation -o` mesh.
fn read_deviations(path: &Path) -> Vec<([f32; 3], f32)> {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("property float deviation"), "{header}");
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    (0..n)
        .map(|i| {
            let o = end + 16 * i;
            ([f(o), f(o + 4), f(o + 8)], f(o + 12))
        })
        .collect()
}

#[test]
fn a_known_offset_gives_the_known_deviation() {
    let dir = tempfile::tempdir().unwrap();
    let (nom, scan) = (dir.path().join("box.obj"), dir.path().join("scan.ply"));
    let (out, report) = (dir.path().join("dev.ply"), dir.path().join("r.json"));
    box_obj(&nom);
    let delta = 0.25;
    patches_ply(&scan, delta);
    let r = run_for_report(
        &[
            "deviation",
            s(&scan),
            "--nominal",
            s(&nom),
            "-o",
            s(&out),
            "--report",
            s(&report),
        ],
        &report,
    );
    let d = &r["deviation"];
    let f = |k: &str| d[k].as_f64().unwrap();
    assert_eq!(d["count"], 242);
    assert!(f("mean").abs() < 1e-9, "{d}");
    assert!((f("rms") - delta).abs() < 1e-6, "{d}");
    assert!((f("max") - delta).abs() < 1e-6 && (f("min") + delta).abs() < 1e-6);
    assert!(
        (f("p95") - delta).abs() < 1e-4 && (f("p5") + delta).abs() < 1e-4,
        "{d}"
    );
    let bars = d["histogram"].as_array().unwrap();
    assert_eq!(bars.first().unwrap()["count"], 121);
    assert_eq!(bars.last().unwrap()["count"], 121);
    // Per vertex: +δ above the top face (outside), −δ below it (inside).
    let devs = read_deviations(&out);
    assert_eq!(devs.len(), 242);
    for (p, d) in devs {
        let want = if p[2] > 10.0 { delta } else { -delta };
        assert!((f64::from(d) - want).abs() < 1e-6, "{p:?} {d}");
    }
}

/// A rotated synth block, meshed; its vertices and triangles.
fn block_mesh(dir: &Path) -> (PathBuf, Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (vol, mesh) = (dir.join("block.nhdr"), dir.join("block.ply"));
    run_ok(&[
        "synth",
        "block",
        "--dims",
        "40,40,40",
        "--rotate",
        "30,20,10",
        "-o",
        s(&vol),
    ]);
    run_ok(&[
        "extract",
        s(&vol),
        "--iso",
        "15500",
        "-o",
        s(&mesh),
        "--quiet",
    ]);
    let mut ply = PlyReader::open(&mesh).unwrap();
    let mut v = Vec::new();
    while let Some(p) = ply.next_vertex().unwrap() {
        v.push(p.pos.map(f64::from));
    }
    let mut t = Vec::new();
    while let Some(tri) = ply.next_triangle().unwrap() {
        t.push(tri);
    }
    (mesh, v, t)
}

/// `v` rotated by `deg` about z through `c`, then shifted by `shift`, as an OBJ.
fn moved_obj(path: &Path, v: &[[f64; 3]], t: &[[u32; 3]], c: [f64; 3], deg: f64, shift: [f64; 3]) {
    let (sn, cs) = deg.to_radians().sin_cos();
    let mut text = String::new();
    for p in v {
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        let q = [
            c[0] + cs * x - sn * y + shift[0],
            c[1] + sn * x + cs * y + shift[1],
            p[2] + shift[2],
        ];
        writeln!(text, "v {:.9} {:.9} {:.9}", q[0], q[1], q[2]).unwrap();
    }
    for f in t {
        writeln!(text, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_synth_mesh_against_a_moved_copy_of_itself_aligns_back_to_zero() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, v, t) = block_mesh(dir.path());
    let n = v.len() as f64;
    let c = [0, 1, 2].map(|d| v.iter().map(|p| p[d]).sum::<f64>() / n);
    let report = dir.path().join("r.json");
    let dev = |nominal: &Path, align: bool| {
        let mut a = vec![
            "deviation",
            s(&mesh),
            "--nominal",
            s(nominal),
            "--report",
            s(&report),
        ];
        if align {
            a.push("--align");
        }
        run_for_report(&a, &report)
    };
    // Itself: zero everywhere.
    let same = dir.path().join("same.obj");
    moved_obj(&same, &v, &t, c, 0.0, [0.0; 3]);
    let r = dev(&same, false);
    assert!(r["deviation"]["max_abs"].as_f64().unwrap() < 1e-5, "{r}");
    // Moved by 3° and (0.5, −0.3, 0.4) voxel: large deviations unaligned...
    let moved = dir.path().join("moved.obj");
    moved_obj(&moved, &v, &t, c, 3.0, [0.5, -0.3, 0.4]);
    let r = dev(&moved, false);
    let d = &r["deviation"];
    assert!(d["rms"].as_f64().unwrap() > 0.2, "{d}");
    // ...and ~0 once aligned, with the motion found.
    let r = dev(&moved, true);
    let d = &r["deviation"];
    assert!(d["max_abs"].as_f64().unwrap() < 1e-3, "{d}");
    assert!(d["rms"].as_f64().unwrap() < 1e-4, "{d}");
    let a = &r["alignment"];
    assert!(
        (a["rotation_deg"].as_f64().unwrap() - 3.0).abs() < 1e-3,
        "{a}"
    );
}

#[test]
fn render_colours_the_scan_by_deviation_with_a_legend() {
    let dir = tempfile::tempdir().unwrap();
    let (nom, scan, png) = (
        dir.path().join("box.obj"),
        dir.path().join("scan.ply"),
        dir.path().join("dev.png"),
    );
    box_obj(&nom);
    patches_ply(&scan, 0.25);
    let o = run(&[
        "deviation",
        s(&scan),
        "--nominal",
        s(&nom),
        "--render",
        s(&png),
        "--view",
        "z",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h) = (info.width as usize, info.height as usize);
    let px = |x: usize, y: usize| {
        let k = 3 * (y * w + x);
        [buf[k], buf[k + 1], buf[k + 2]]
    };
    // Seen from +z the upper patch (+δ, outside) is in front: red in the
    // picture's middle; the legend at the right runs from red to blue.
    let red = |c: [u8; 3]| c[0] > 150 && c[1] < 80 && c[2] < 80;
    let blue = |c: [u8; 3]| c[2] > 180 && c[0] < 80;
    assert!(
        red(px(w / 2 - w / 10, h / 2)),
        "{:?}",
        px(w / 2 - w / 10, h / 2)
    );
    let legend: Vec<_> = (0..h)
        .flat_map(|y| (w - w / 6..w).map(move |x| (x, y)))
        .collect();
    assert!(legend.iter().any(|&(x, y)| blue(px(x, y))));
    assert!(legend.iter().any(|&(x, y)| red(px(x, y))));
    assert!(
        legend.iter().any(|&(x, y)| px(x, y) == [0, 0, 0]),
        "no label text"
    );
}

#[test]
fn bad_inputs_fail_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let (nom, scan, out) = (
        dir.path().join("box.obj"),
        dir.path().join("scan.ply"),
        dir.path().join("dev.ply"),
    );
    box_obj(&nom);
    patches_ply(&scan, 0.1);
    let o = run(&[
        "deviation",
        s(&scan),
        "--nominal",
        "missing.stl",
        "-o",
        s(&out),
    ]);
    assert_clean_failure(&o, 1, &["missing.stl"]);
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\n").unwrap();
    let o = run(&["deviation", s(&scan), "--nominal", s(&bad), "-o", s(&out)]);
    assert_clean_failure(&o, 2, &["bad.obj", "no triangles"]);
    let trunc = dir.path().join("trunc.ply");
    let text = std::fs::read_to_string(&scan).unwrap();
    std::fs::write(&trunc, &text[..text.len() / 2]).unwrap();
    let o = run(&["deviation", s(&trunc), "--nominal", s(&nom), "-o", s(&out)]);
    assert_ne!(o.status.code(), Some(0));
    assert_clean_failure(&o, o.status.code().unwrap(), &["trunc.ply"]);
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("crease-tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn fandisk_scan_against_its_cad_mesh() {
    let Some(data) = shared_data("fandisk_scan_against_its_cad_mesh") else {
        return;
    };
    let d = data.join("fandisk_ct");
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("fandisk.ply");
    run_ok(&[
        "extract",
        s(&d.join("fandisk_ctsim_170x91x157_uint16.nhdr")),
        "-o",
        s(&mesh),
        "--quiet",
    ]);
    let report = dir.path().join("r.json");
    let voxel = 0.0105677625;
    for align in [false, true] {
        let nominal = d.join("fandisk.obj");
        let mut a = vec![
            "deviation",
            s(&mesh),
            "--nominal",
            s(&nominal),
            "--report",
            s(&report),
        ];
        if align {
            a.push("--align");
        }
        let r = run_for_report(&a, &report);
        let dv = &r["deviation"];
        let f = |k: &str| dv[k].as_f64().unwrap() / voxel;
        eprintln!(
            "fandisk align={align}: mean {:.4} RMS {:.4} max|d| {:.4} p5 {:.4} p95 {:.4} voxel",
            f("mean"),
            f("rms"),
            f("max_abs"),
            f("p5"),
            f("p95")
        );
        assert!(f("rms") < 0.2, "{dv}");
        assert!(f("max_abs") < 1.5, "{dv}");
        assert!(f("mean").abs() < 0.1, "{dv}");
    }
}
