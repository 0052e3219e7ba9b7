//! The mesh outputs `.vtp` and `.stl` against the reference `.ply`, read back
//! independently (the `.vtp` parsed as XML with its appended arrays decoded,
//! the `.stl` record by record), and `crease info` on meshes: closed,
//! with a hole, with a flipped face and with a non-manifold edge.

mod common;

use common::vtp::Vtp;
use common::{assert_clean_failure, run};
use crease::mesh::{create_writer_with, PlyReader, WriterOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// (positions, sharp flags, triangles) of a PLY, through the library reader.
fn read_ply(path: &Path) -> (Vec<[f32; 3]>, Vec<u8>, Vec<[u32; 3]>) {
    let mut r = PlyReader::open(path).unwrap();
    assert!(r.has_sharp());
    let (mut pos, mut sharp, mut tris) = (Vec::new(), Vec::new(), Vec::new());
    while let Some(v) = r.next_vertex().unwrap() {
        pos.push(v.pos);
        sharp.push(v.sharp);
    }
    while let Some(t) = r.next_triangle().unwrap() {
        tris.push(t);
    }
    (pos, sharp, tris)
}

/// A rotated stepped block (16 corners, edges off the grid planes), extracted
/// to `part.ply`, `part.vtp` and `part.stl` in `dir`; returns the three paths.
fn extract_block(dir: &Path) -> [PathBuf; 3] {
    let vol = dir.join("part.nhdr");
    let out = run(&[
        "synth",
        "block",
        "--dims",
        "32,32,32",
        "--rotate",
        "20,30,0",
        "-o",
        vol.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let spool_dir = dir.join("spool");
    std::fs::create_dir(&spool_dir).unwrap();
    let paths = ["ply", "vtp", "stl"].map(|e| dir.join(format!("part.{e}")));
    for p in &paths {
        let out = run(&[
            "extract",
            vol.to_str().unwrap(),
            "--iso",
            "15500",
            "--quiet",
            "--temp-dir",
            spool_dir.to_str().unwrap(),
            "-o",
            p.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{out:?}");
    }
    let left: Vec<_> = std::fs::read_dir(&spool_dir).unwrap().collect();
    assert!(left.is_empty(), "spool files left behind: {left:?}");
    paths
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| f64::from(a[k]) - f64::from(b[k]))
}

fn cross(u: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn vtp_and_stl_hold_exactly_the_ply_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let [ply, vtp, stl] = extract_block(dir.path());
    let (pos, sharp, tris) = read_ply(&ply);
    assert!(tris.len() > 1000, "{} triangles", tris.len());
    assert!(
        sharp.contains(&1) && sharp.contains(&2),
        "sharp edges and corners"
    );

    // .vtp: XML, counts, bitwise coordinates, sharp flags, triangles.
    let file = Vtp::parse(&std::fs::read(&vtp).unwrap());
    let d = file.polydata("Polys");
    assert_eq!(d.points.len(), pos.len());
    assert_eq!(d.announced_cells, tris.len());
    assert_eq!(d.cells.len(), tris.len());
    for (a, b) in d.points.iter().zip(&pos) {
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
    }
    let flags: Vec<u8> = d.point_data["sharp"].iter().map(|&v| v as u8).collect();
    assert_eq!(flags, sharp);
    assert_eq!(file.piece().child("PointData").attr("Scalars"), "sharp");
    for (c, t) in d.cells.iter().zip(&tris) {
        assert_eq!(c, &t.map(i64::from).to_vec());
    }

    // .stl: header with the input's name, count, and per triangle the PLY's
    // vertices in order with the right-hand unit normal.
    let bytes = std::fs::read(&stl).unwrap();
    assert!(bytes.starts_with(b"crease: part"), "solid name");
    assert!(!bytes.starts_with(b"solid"));
    let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
    assert_eq!(n, tris.len());
    assert_eq!(bytes.len(), 84 + 50 * n);
    let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    for (k, t) in tris.iter().enumerate() {
        let rec = 84 + 50 * k;
        let v = |j: usize| [0, 1, 2].map(|c| f(rec + 12 + 12 * j + 4 * c));
        let normal = [0, 1, 2].map(|c| f64::from(f(rec + 4 * c)));
        for j in 0..3 {
            assert_eq!(v(j), pos[t[j] as usize], "triangle {k} vertex {j}");
        }
        assert_eq!(&bytes[rec + 48..rec + 50], &[0, 0]);
        let c = cross(sub(v(1), v(0)), sub(v(2), v(0)));
        if norm(c) < 1e-12 {
            continue;
        }
        assert!((norm(normal) - 1.0).abs() < 1e-5, "unit normal {normal:?}");
        let dot: f64 = (0..3).map(|i| normal[i] * c[i] / norm(c)).sum();
        assert!(dot > 1.0 - 1e-5, "triangle {k}: normal {normal:?} vs {c:?}");
    }
}

/// `crease info --json` on `path`, parsed.
fn info_json(path: &Path) -> serde_json::Value {
    let out = run(&["info", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{out:?}");
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `crease extract VOL --iso 15500 --quiet -o MESH --report REPORT EXTRA...`,
/// which must succeed; the report.
fn extract_with_report(
    vol: &std::path::Path,
    mesh: &std::path::Path,
    report: &std::path::Path,
    extra: &[&str],
) -> serde_json::Value {
    let mut args = vec![
        "extract",
        vol.to_str().unwrap(),
        "--iso",
        "15500",
        "--quiet",
        "-o",
        mesh.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(out.status.success(), "{out:?}");
    serde_json::from_slice(&std::fs::read(report).unwrap()).unwrap()
}

#[test]
fn info_on_extracted_blocks_matches_the_mesh_and_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let [merged, _, stl] = extract_block(dir.path());
    // Without merging, DMC gives a closed 2-manifold (README, "DMC ambiguity").
    let vol = dir.path().join("part.nhdr");
    let ply = dir.path().join("dmc.ply");
    let r = extract_with_report(&vol, &ply, &dir.path().join("dmc.json"), &["--no-merge"]);
    let (pos, sharp, tris) = read_ply(&ply);
    let j = info_json(&ply);
    assert_eq!(j["vertices"], pos.len());
    assert_eq!(j["triangles"], tris.len());
    assert_eq!(j["closed"], true);
    assert_eq!(j["manifold"], true);
    assert_eq!(j["boundary_edges"], 0);
    assert_eq!(j["edges"], 3 * tris.len() / 2, "closed: E = 3F/2");
    let count = |c: u8| sharp.iter().filter(|&&s| s == c).count();
    assert_eq!(j["sharp"]["smooth"], count(0));
    assert_eq!(j["sharp"]["edge"], count(1));
    assert_eq!(j["sharp"]["corner"], count(2));
    for k in 0..3 {
        let lo = pos.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min);
        let hi = pos.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(j["bounding_box"]["min"][k].as_f64().unwrap() as f32, lo);
        assert_eq!(j["bounding_box"]["max"][k].as_f64().unwrap() as f32, hi);
    }
    assert_eq!(j["non_manifold_edges"], r["mesh"]["non_manifold_edges"]);

    // The merged MERGESHARP mesh: info's count of non-manifold edges is the
    // extract report's, and closed/manifold follow from the counts.
    let r = extract_with_report(&vol, &merged, &dir.path().join("merged.json"), &[]);
    let m = info_json(&merged);
    assert_eq!(m["non_manifold_edges"], r["mesh"]["non_manifold_edges"]);
    assert_eq!(m["triangles"], r["mesh"]["triangles"]);
    let clean = |k: &str| m[k].as_u64() == Some(0);
    assert_eq!(
        m["closed"].as_bool(),
        Some(clean("boundary_edges") && clean("non_manifold_edges"))
    );
    assert_eq!(
        m["manifold"].as_bool(),
        Some(clean("inconsistent_edges") && clean("non_manifold_edges"))
    );

    let text = run(&["info", ply.to_str().unwrap()]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("closed    yes") && text.contains("manifold  yes"),
        "{text}"
    );

    // Formats crease writes but does not read: a clear usage error.
    let out = run(&["info", stl.to_str().unwrap()]);
    assert_clean_failure(&out, 2, &["part.stl", "cannot read .stl", ".ply"]);
}

/// An ASCII PLY written by hand (no `sharp` property, as other programs write).
fn write_ascii_ply(path: &Path, verts: &[[f32; 3]], tris: &[[u32; 3]]) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        verts.len(),
        tris.len()
    );
    for v in verts {
        s += &format!("{} {} {}\n", v[0], v[1], v[2]);
    }
    for t in tris {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    std::fs::write(path, s).unwrap();
}

/// The unit cube, 12 triangles oriented outwards; the last two are the top face.
fn cube() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let v = (0..8)
        .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3], // z = 0
        [0, 1, 5],
        [0, 5, 4], // y = 0
        [2, 6, 7],
        [2, 7, 3], // y = 1
        [0, 4, 6],
        [0, 6, 2], // x = 0
        [1, 3, 7],
        [1, 7, 5], // x = 1
        [4, 5, 7],
        [4, 7, 6], // z = 1
    ];
    (v, t)
}

#[test]
fn info_reports_holes_flips_and_non_manifold_edges() {
    let dir = tempfile::tempdir().unwrap();
    let (v, t) = cube();
    let closed = dir.path().join("cube.ply");
    write_ascii_ply(&closed, &v, &t);
    let j = info_json(&closed);
    assert_eq!(
        (j["closed"].as_bool(), j["manifold"].as_bool()),
        (Some(true), Some(true))
    );
    assert_eq!(j["edges"], 18);
    assert!(j["sharp"].is_null(), "no sharp property");

    // The top face missing: a square hole of 4 boundary edges.
    let open = dir.path().join("open.ply");
    write_ascii_ply(&open, &v, &t[..10]);
    let j = info_json(&open);
    assert_eq!(j["closed"], false);
    assert_eq!(j["manifold"], true);
    assert_eq!(j["boundary_edges"], 4);
    let text = String::from_utf8(run(&["info", open.to_str().unwrap()]).stdout).unwrap();
    assert!(text.contains("closed    no: 4 boundary edges"), "{text}");

    // One triangle reversed: still closed, three edges run the same way twice.
    let mut flipped = t.clone();
    flipped[0] = [0, 1, 2];
    let path = dir.path().join("flipped.ply");
    write_ascii_ply(&path, &v, &flipped);
    let j = info_json(&path);
    assert_eq!(
        (j["closed"].as_bool(), j["manifold"].as_bool()),
        (Some(true), Some(false))
    );
    assert_eq!(j["inconsistent_edges"], 3);

    // Three triangles on one edge (a book of three pages).
    let verts = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.5],
        [-0.5, 0.8, 0.5],
        [-0.5, -0.8, 0.5],
    ];
    let pages = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
    let path = dir.path().join("book.ply");
    write_ascii_ply(&path, &verts, &pages);
    let j = info_json(&path);
    assert_eq!(j["non_manifold_edges"], 1);
    assert_eq!(j["boundary_edges"], 6);
    assert_eq!(
        (j["closed"].as_bool(), j["manifold"].as_bool()),
        (Some(false), Some(false))
    );
    let text = String::from_utf8(run(&["info", path.to_str().unwrap()]).stdout).unwrap();
    assert!(text.contains("manifold  no: 1 non-manifold edge"), "{text}");

    // A repeated vertex and a zero-area sliver are degenerate.
    let mut degenerate = t.clone();
    degenerate.push([0, 0, 1]);
    let mut sliver_v = v.clone();
    sliver_v.push([2.0, 0.0, 0.0]);
    degenerate.push([0, 1, 8]);
    let path = dir.path().join("degenerate.ply");
    write_ascii_ply(&path, &sliver_v, &degenerate);
    let j = info_json(&path);
    assert_eq!(j["degenerate_triangles"], 2);
    assert_eq!(j["repeated_vertex_triangles"], 1);
}

/// Streams `verts`/`tris` through the writer for `path`.
fn write_with(path: &Path, spool: &Path, verts: &[[f32; 3]], tris: &[[u32; 3]]) {
    let opts = WriterOptions {
        name: Some("unit cube".into()),
        temp_dir: Some(spool.to_path_buf()),
    };
    let mut w = create_writer_with(path, &opts).unwrap();
    w.begin(verts.len() as u64, tris.len() as u64).unwrap();
    for (k, v) in verts.iter().enumerate() {
        w.vertex(*v, (k % 3) as u8).unwrap();
    }
    for t in tris {
        w.triangle(*t).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn writers_stream_empty_meshes_and_leave_nothing_when_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let spool = dir.path().join("spool");
    std::fs::create_dir(&spool).unwrap();
    let empty_spool = || std::fs::read_dir(&spool).unwrap().next().is_none();

    let (v, t) = cube();
    let vtp = dir.path().join("cube.vtp");
    let stl = dir.path().join("cube.stl");
    write_with(&vtp, &spool, &v, &t);
    write_with(&stl, &spool, &v, &t);
    assert!(empty_spool());
    let d = Vtp::parse(&std::fs::read(&vtp).unwrap()).polydata("Polys");
    assert_eq!(d.points, v);
    assert_eq!(
        d.point_data["sharp"],
        (0..8).map(|k| (k % 3) as f64).collect::<Vec<_>>()
    );
    let bytes = std::fs::read(&stl).unwrap();
    assert!(bytes.starts_with(b"crease: unit cube "));
    assert_eq!(bytes.len(), 84 + 50 * 12);
    // The first triangle (0,2,1) of the bottom face points down.
    let n: Vec<f32> = (0..3)
        .map(|c| f32::from_le_bytes(bytes[84 + 4 * c..88 + 4 * c].try_into().unwrap()))
        .collect();
    assert_eq!(n, [0.0, 0.0, -1.0]);

    // Empty meshes are valid files.
    let e_vtp = dir.path().join("empty.vtp");
    let e_stl = dir.path().join("empty.stl");
    write_with(&e_vtp, &spool, &[], &[]);
    write_with(&e_stl, &spool, &[], &[]);
    let d = Vtp::parse(&std::fs::read(&e_vtp).unwrap()).polydata("Polys");
    assert!(d.points.is_empty() && d.cells.is_empty());
    assert_eq!(std::fs::read(&e_stl).unwrap().len(), 84);

    // Incomplete: finish refuses, and neither the output nor a spool remains.
    for ext in ["vtp", "stl"] {
        let path = dir.path().join(format!("short.{ext}"));
        let opts = WriterOptions {
            name: None,
            temp_dir: Some(spool.clone()),
        };
        let mut w = create_writer_with(&path, &opts).unwrap();
        w.begin(3, 1).unwrap();
        w.vertex([0.0; 3], 0).unwrap();
        assert!(w.triangle([0, 0, 0]).is_err(), "{ext}: before all vertices");
        let err = w.finish().unwrap_err().to_string();
        assert!(err.contains("incomplete"), "{ext}: {err}");
        drop(w);
        assert!(!path.exists(), "{ext}");
        assert!(empty_spool(), "{ext}");
        let hidden: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains("crease-tmp"))
            .collect();
        assert!(hidden.is_empty(), "{hidden:?}");
    }
}

/// `tools/check_vtk.py` reads the files with VTK's own readers, when the `vtk`
/// Python package is installed (`pip install vtk`); skipped otherwise.
#[test]
fn vtk_reads_the_files_when_available() {
    let probe = Command::new("python3").args(["-c", "import vtk"]).output();
    if !probe.map(|o| o.status.success()).unwrap_or(false) {
        eprintln!("SKIP vtk_reads_the_files_when_available: python3 -c 'import vtk' fails");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/check_vtk.py");
    let out = Command::new("python3")
        .arg(script)
        .arg("--crease")
        .arg(env!("CARGO_BIN_EXE_crease"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("OK"), "{stdout}");
}
