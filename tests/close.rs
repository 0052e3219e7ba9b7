//! `extract --close` (issue 17, part 3): a surface cut by the volume boundary
//! is closed there as if the volume were padded with background.
//!
//! * A box that pokes out of the top of its volume: without `--close` the mesh
//!   has boundary edges and `extract` says so and names `--close`; with it the
//!   mesh is closed and manifold, the cut face lies half a voxel outside the
//!   last slice, every mesh edge along the cut's rim is a sharp edge and the
//!   sharp graph has the closed box's 8 degree-3 corners and no loose end.
//! * Coordinates: every vertex that does not lie on the cap is where it was
//!   without `--close` (the padding shifts the origin, not the part).
//! * stdin needs `--close=VALUE`; a background on the wrong side of the
//!   isovalue is refused.
//! * The engine crop (shared data) closes: 0 boundary and 0 non-manifold
//!   edges, and sharp vertices along the cut faces.

mod common;

use common::{assert_clean_failure, crease, run, run_for_report, run_ok, shared_data};
use crease::mesh::reader::PlyReader;
use crease::render::edge_file::EdgeFile;
use std::io::Write;
use std::path::Path;
use std::process::Stdio;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A mesh's vertices: position and sharp class.
type Vertices = Vec<([f32; 3], u8)>;

/// Vertices and triangles of a PLY.
fn read_mesh(p: &Path) -> (Vertices, Vec<[u32; 3]>) {
    let mut r = PlyReader::open(p).unwrap();
    let mut v = Vec::new();
    while let Some(x) = r.next_vertex().unwrap() {
        v.push((x.pos, x.sharp));
    }
    let mut t = Vec::new();
    while let Some(x) = r.next_triangle().unwrap() {
        t.push(x);
    }
    (v, t)
}

/// `crease info MESH --json`.
fn mesh_info(p: &Path) -> serde_json::Value {
    let out = run_ok(&["info", s(p), "--json"]);
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A 40³ volume holding a 20 × 20 × 30 box centred at (20, 20, 30): its top
/// (z = 45) lies beyond the last slice (z = 39).
fn box_volume(dir: &Path) -> std::path::PathBuf {
    let vol = dir.join("box.nhdr");
    run_ok(&[
        "synth",
        "box",
        "--dims",
        "40,40,40",
        "--size",
        "20,20,30",
        "--center",
        "20,20,30",
        "-o",
        s(&vol),
    ]);
    vol
}

#[test]
fn a_box_cut_by_the_volume_boundary_is_closed_with_sharp_rims() {
    let dir = tempfile::tempdir().unwrap();
    let vol = box_volume(dir.path());
    let (open, closed) = (dir.path().join("open.ply"), dir.path().join("closed.ply"));

    // Without --close: open, and said so (the probe's count, no report).
    let out = run(&["extract", s(&vol), "--iso", "15500", "-o", s(&open)]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("leaves the volume") && err.contains("--close"),
        "{err}"
    );
    let info = mesh_info(&open);
    assert!(info["boundary_edges"].as_u64().unwrap() > 0, "{info}");
    // With a report the hint gives the exact boundary-edge count.
    let report = dir.path().join("open.json");
    let out = run(&[
        "extract",
        s(&vol),
        "--iso",
        "15500",
        "-o",
        s(&open),
        "--report",
        s(&report),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    let n = info["boundary_edges"].as_u64().unwrap();
    assert!(
        err.contains(&format!("the mesh has {n} boundary edges")),
        "{err}"
    );

    // With --close: closed, manifold, the cap half a voxel above z = 39.
    let report = dir.path().join("closed.json");
    let edges_path = dir.path().join("closed-edges.ply");
    let r = run_for_report(
        &[
            "extract",
            s(&vol),
            "--iso",
            "15500",
            "--close",
            "-o",
            s(&closed),
            "--report",
            s(&report),
            "--edges",
            s(&edges_path),
        ],
        &report,
    );
    let info = mesh_info(&closed);
    assert_eq!(info["boundary_edges"], 0, "{info}");
    assert_eq!(info["non_manifold_edges"], 0, "{info}");
    assert_eq!(info["closed"], true);
    let top = info["bounding_box"]["max"][2].as_f64().unwrap();
    assert!((top - 39.5).abs() < 0.05, "cap at z = {top}");
    assert_eq!(r["input"]["dims"], serde_json::json!([42, 42, 42]));
    assert_eq!(r["input"]["origin"], serde_json::json!([-1.0, -1.0, -1.0]));
    let deg = &r["sharp_graph"]["degree"];
    assert_eq!(deg["1"], 0, "no loose ends: {deg}");
    assert_eq!(deg["3"], 8, "the closed box's corners: {deg}");
    assert_eq!(deg["gt3"], 0, "{deg}");

    // The cap's rim (the square at z ≈ 39.5 over x, y ∈ [10, 30], 80 long) is
    // sharp: every mesh vertex on it is flagged, its four corners are
    // corners, and the sharp-edge graph runs all the way round it.
    let (v, _) = read_mesh(&closed);
    let near = |a: f32, b: f32| (a - b).abs() < 0.3;
    let on_rim = |p: &[f32; 3]| {
        near(p[2], 39.5)
            && (near(p[0], 10.0) || near(p[0], 30.0) || near(p[1], 10.0) || near(p[1], 30.0))
    };
    let rim: Vec<_> = v.iter().filter(|(p, _)| on_rim(p)).collect();
    assert!(rim.len() >= 20, "{} rim vertices", rim.len());
    assert!(rim.iter().all(|(_, c)| *c > 0), "a rim vertex is not sharp");
    assert_eq!(rim.iter().filter(|(_, c)| *c == 2).count(), 4);
    let mut edges = EdgeFile::open(&edges_path, None).unwrap();
    let mut rim_length = 0.0f32;
    while let Some([a, b]) = edges.next_edge().unwrap() {
        if on_rim(&a) && on_rim(&b) {
            rim_length += (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt();
        }
    }
    assert!(
        (rim_length - 80.0).abs() < 2.0,
        "sharp edges along the rim: {rim_length} of 80"
    );

    // Away from the cap (beyond the reach of its gradients' neighbourhoods)
    // the mesh is the open one: as many vertices, at the same places.
    let (o, _) = read_mesh(&open);
    let low = |m: &[([f32; 3], u8)]| -> Vec<[f32; 3]> {
        m.iter()
            .filter(|(p, _)| p[2] < 30.0)
            .map(|(p, _)| *p)
            .collect()
    };
    let (lo, lc) = (low(&o), low(&v));
    assert_eq!(lo.len(), lc.len(), "vertices below z = 30");
    for p in &lo {
        let d = lc
            .iter()
            .map(|q| (0..3).map(|a| (p[a] - q[a]).abs()).fold(0.0, f32::max))
            .fold(f32::INFINITY, f32::min);
        assert!(d < 1e-4, "the padding moved the vertex {p:?} by {d}");
    }
}

#[test]
fn close_on_stdin_needs_a_background_below_the_isovalue() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("box.raw");
    let out = run(&[
        "synth",
        "box",
        "--dims",
        "24,24,24",
        "--size",
        "12,12,20",
        "--center",
        "12,12,18",
        "-o",
        s(&raw),
    ]);
    assert!(out.status.success());
    let bytes = std::fs::read(&raw).unwrap();
    let mesh = dir.path().join("m.ply");
    let with_stdin = |extra: &[&str]| {
        let mut args = vec![
            "extract",
            "-",
            "--dims",
            "24,24,24",
            "--dtype",
            "u16",
            "--iso",
            "15500",
            "-o",
            s(&mesh),
        ];
        args.extend_from_slice(extra);
        let mut child = crease()
            .args(&args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // A refused run may exit before reading stdin: ignore a broken pipe.
        let _ = child.stdin.take().unwrap().write_all(&bytes);
        child.wait_with_output().unwrap()
    };
    assert_clean_failure(&with_stdin(&["--close"]), 2, &["--close=VALUE", "stdin"]);
    assert!(!mesh.exists());
    assert_clean_failure(&with_stdin(&["--close=20000"]), 2, &["below the isovalue"]);
    let out = with_stdin(&["--close=1000"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info = mesh_info(&mesh);
    assert_eq!(info["boundary_edges"], 0, "{info}");
    assert_eq!(info["non_manifold_edges"], 0, "{info}");
}

#[test]
fn a_surface_inside_the_volume_gets_no_hint() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("inside.nhdr");
    let out = run(&["synth", "box", "--dims", "24,24,24", "-o", s(&vol)]);
    assert!(out.status.success());
    let mesh = dir.path().join("m.ply");
    let out = run(&["extract", s(&vol), "--iso", "15500", "-o", s(&mesh)]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("--close"), "{err}");
    assert_eq!(mesh_info(&mesh)["boundary_edges"], 0);
}

#[test]
fn the_engine_crop_closes_with_sharp_rims_along_the_cut() {
    let Some(data) = shared_data("the_engine_crop_closes_with_sharp_rims_along_the_cut") else {
        return;
    };
    let engine = data.join("engine_crop/engine_crop_149x208x110_uint8.nhdr");
    let dir = tempfile::tempdir().unwrap();
    let (open, closed) = (dir.path().join("open.ply"), dir.path().join("closed.ply"));
    let report = dir.path().join("open.json");
    let out = run_ok(&[
        "extract",
        s(&engine),
        "-o",
        s(&open),
        "--report",
        s(&report),
    ]);
    let n = mesh_info(&open)["boundary_edges"].as_u64().unwrap();
    assert!(n > 1000, "the crop cuts the part: {n} boundary edges");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("the mesh has {n} boundary edges")),
        "{err}"
    );

    run_ok(&["extract", s(&engine), "--close", "-o", s(&closed)]);
    let info = mesh_info(&closed);
    assert_eq!(info["boundary_edges"], 0, "{info}");
    assert_eq!(info["non_manifold_edges"], 0, "{info}");
    assert_eq!(info["closed"], true, "{info}");
    // The cut faces lie in the padding, more than 0.1 voxel outside [0, n − 1]
    // on some axis; their rims carry sharp vertices (347 at commit 5aafa17,
    // against 3 of the open mesh's vertices that DMC placed out there).
    let (v, _) = read_mesh(&closed);
    let dims = [149.0f32, 208.0, 110.0];
    let in_pad = |p: &[f32; 3]| (0..3).any(|a| p[a] < -0.1 || p[a] > dims[a] - 0.9);
    let sharp_on_cut = |m: &[([f32; 3], u8)]| m.iter().filter(|(p, c)| *c > 0 && in_pad(p)).count();
    let (o, _) = read_mesh(&open);
    let (closed_n, open_n) = (sharp_on_cut(&v), sharp_on_cut(&o));
    assert!(closed_n > 250, "{closed_n} sharp vertices on the cut faces");
    assert!(
        open_n < 20,
        "{open_n} sharp vertices of the open mesh in the padding"
    );
}
