//! The position-aware truth scores through the CLI (`crease edges --truth`,
//! `crease extract --truth`): spurious sharp-edge length, one-to-one corner
//! matching within half a voxel, the degree error no longer cancelling a
//! missing corner with a false one in the report's matched counts,
//! `--cut-triangles` against the paper's plain graph, and the fandisk CAD part
//! (a mesh truth) from the shared data folder.

mod common;

use common::{assert_clean_failure, run};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// An axis-aligned cube from `lo` with edge `a`, 8 vertices and 12 triangles
/// (outward), vertex ids from `base`; `moved` shifts vertex 0 (the `lo` corner).
fn cube(lo: [f64; 3], a: f64, base: u32, moved: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v: Vec<[f64; 3]> = (0..8)
        .map(|k| {
            [
                lo[0] + a * f64::from(k & 1),
                lo[1] + a * f64::from((k >> 1) & 1),
                lo[2] + a * f64::from((k >> 2) & 1),
            ]
        })
        .collect();
    for d in 0..3 {
        v[0][d] += moved[d];
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut t = Vec::new();
    for q in quads {
        t.push([base + q[0], base + q[1], base + q[2]]);
        t.push([base + q[0], base + q[2], base + q[3]]);
    }
    (v, t)
}

fn write_ply(path: &Path, v: &[[f64; 3]], t: &[[u32; 3]], sharp: Option<u8>) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
        v.len()
    );
    if sharp.is_some() {
        s += "property uchar sharp\n";
    }
    let _ = write!(
        s,
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        t.len()
    );
    for p in v {
        let _ = write!(s, "{} {} {}", p[0], p[1], p[2]);
        if let Some(c) = sharp {
            let _ = write!(s, " {c}");
        }
        s += "\n";
    }
    for f in t {
        let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
    }
    std::fs::write(path, s).unwrap();
}

fn write_obj(path: &Path, v: &[[f64; 3]], t: &[[u32; 3]]) {
    let mut s = String::new();
    for p in v {
        let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
    }
    for f in t {
        let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

/// `crease edges MESH --truth TRUTH --json [extra]`, which must succeed.
fn edges_json(mesh: &Path, truth: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "edges",
        mesh.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn a_separate_cube_is_exactly_its_spurious_length() {
    let dir = tempfile::tempdir().unwrap();
    let (truth, mesh) = (dir.path().join("t.obj"), dir.path().join("m.ply"));
    let (v, t) = cube([0.0; 3], 8.0, 0, [0.0; 3]);
    write_obj(&truth, &v, &t);
    // The same cube plus one of edge 2 far from it: its 12 edges (24) are
    // spurious, of 12 × 8 + 24 = 120 in all.
    let (mut v2, mut t2) = (v.clone(), t.clone());
    let (w, u) = cube([20.0; 3], 2.0, 8, [0.0; 3]);
    v2.extend(w);
    t2.extend(u);
    write_ply(&mesh, &v2, &t2, None);
    let j = edges_json(&mesh, &truth, &["--voxel", "1"]);
    let tr = &j["truth"];
    assert_eq!(tr["truth_kind"], "mesh");
    assert!((f(&tr["graph_edge_length"]) - 120.0).abs() < 1e-6, "{tr}");
    assert!((f(&tr["spurious_edge_length"]) - 24.0).abs() < 1e-6, "{tr}");
    assert!((f(&tr["spurious_edge_share"]) - 0.2).abs() < 1e-9, "{tr}");
    assert!((f(&tr["edge_length_share"]) - 1.0).abs() < 1e-9, "{tr}");
    // The truth's 8 corners are matched; the small cube's 8 are not.
    assert_eq!(tr["corners_matched"], 8);
    assert_eq!(tr["unmatched_graph_vertices"], 8);
    assert_eq!(tr["degree_error"], 8);
    // Surface: the big cube lies on the truth; the small one 12 voxels from it
    // at its nearest corner (20,20,20) - (8,8,8) = 12·√3 at the farthest (22,..).
    let s = &tr["surface"];
    assert!(f(&s["distance_max_voxels"]) > 12.0 * 3f64.sqrt(), "{s}");
    // The same mesh with --voxel 2: half the voxels, same world lengths.
    let j2 = edges_json(&mesh, &truth, &["--voxel", "2"]);
    assert!((f(&j2["truth"]["spurious_edge_length"]) - 24.0).abs() < 1e-6);
    // Without the voxel size a mesh truth is refused, clearly.
    let out = run(&[
        "edges",
        mesh.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, 2, &["voxel size", "--voxel"]);
}

#[test]
fn a_corner_0_7_voxel_off_is_missed_and_0_3_matched() {
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("t.obj");
    let (v, t) = cube([0.0; 3], 8.0, 0, [0.0; 3]);
    write_obj(&truth, &v, &t);
    for (off, matched) in [(0.7, 7), (0.3, 8)] {
        // Voxel 2 world: the corner moves `off` voxels along x.
        let mesh = dir.path().join(format!("m{off}.ply"));
        let (w, u) = cube([0.0; 3], 8.0, 0, [-2.0 * off, 0.0, 0.0]);
        write_ply(&mesh, &w, &u, None);
        let j = edges_json(&mesh, &truth, &["--voxel", "2"]);
        let tr = &j["truth"];
        assert_eq!(j["degree"]["3"], 8, "{j}");
        assert_eq!(tr["degree_error"], 0, "{tr}");
        assert_eq!(tr["corners_matched"], matched, "{off}: {tr}");
        assert_eq!(tr["corners_missed"], 8 - matched, "{off}: {tr}");
        assert_eq!(tr["unmatched_graph_vertices"], 8 - matched, "{off}: {tr}");
        let nearest = tr["corners"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| f(&c["distance_voxels"]))
            .fold(0.0, f64::max);
        assert!((nearest - off).abs() < 1e-6, "{nearest}");
        assert_eq!(tr["surface"]["folded_triangles"], 0, "{tr}");
    }
    // Every triangle turned inside out: all 12 folded, the graph unchanged.
    let mesh = dir.path().join("inside-out.ply");
    let flipped: Vec<[u32; 3]> = t.iter().map(|f| [f[0], f[2], f[1]]).collect();
    write_ply(&mesh, &v, &flipped, None);
    let j = edges_json(&mesh, &truth, &["--voxel", "2"]);
    assert_eq!(j["truth"]["surface"]["folded_triangles"], 12, "{j}");
    assert_eq!(j["truth"]["corners_matched"], 8);
    assert!(f(&j["truth"]["surface"]["distance_max_voxels"]) < 1e-9);
}

/// `crease synth box` 32³ and its extraction; returns (truth, mesh).
fn extracted_box(dir: &Path) -> (PathBuf, PathBuf) {
    let (vol, truth, mesh) = (dir.join("b.nhdr"), dir.join("b.json"), dir.join("b.ply"));
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let out = run(&[
        "synth",
        "box",
        "--dims",
        "40,40,40",
        "--truth",
        &p(&truth),
        "-o",
        &p(&vol),
    ]);
    assert!(out.status.success());
    let out = run(&[
        "extract",
        &p(&vol),
        "--iso",
        "15500",
        "-o",
        &p(&mesh),
        "--quiet",
    ]);
    assert!(out.status.success());
    (truth, mesh)
}

#[test]
fn a_false_corner_far_from_a_missing_one_no_longer_cancels_it() {
    let dir = tempfile::tempdir().unwrap();
    let (truth, mesh) = extracted_box(dir.path());
    let j = edges_json(&mesh, &truth, &[]);
    assert_eq!(j["truth"]["degree_error"], 0, "{j}");
    assert_eq!(j["truth"]["corners_matched"], 8, "{j}");
    // Move one true corner 5 voxels away: the graph's corner there is now a
    // false degree-3 vertex and the moved one is missing. The paper's degree
    // error (8 against 8) does not see it; the matching does.
    let mut t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let x = f(&t["corners"][0]["position"][0]);
    t["corners"][0]["position"][0] = (x + 5.0).into();
    let moved = dir.path().join("moved.json");
    std::fs::write(&moved, t.to_string()).unwrap();
    let j = edges_json(&mesh, &moved, &[]);
    let tr = &j["truth"];
    assert_eq!(tr["degree_error"], 0, "{tr}");
    assert_eq!(tr["corners_matched"], 7, "{tr}");
    assert_eq!(tr["corners_missed"], 1, "{tr}");
    assert_eq!(tr["unmatched_graph_vertices"], 1, "{tr}");
    // The text says so too.
    let out = run(&[
        "edges",
        mesh.to_str().unwrap(),
        "--truth",
        moved.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("7 of 8 matched"), "{text}");
    assert!(
        text.contains("unmatched graph vertices of degree != 2: 1"),
        "{text}"
    );
}

#[test]
fn cut_triangles_differs_from_the_paper_graph_on_a_sharp_3_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("tet.ply");
    // An irregular tetrahedron, every vertex MERGESHARP-sharp: its faces are
    // 3-cycles of sharp edges.
    let v = [
        [0.0, 0.0, 0.0],
        [4.0, 0.0, 0.0],
        [0.0, 3.0, 0.0],
        [0.0, 0.0, 2.0],
    ];
    let t = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    write_ply(&mesh, &v, &t, Some(1));
    let m = mesh.to_str().unwrap();
    let plain = run(&["edges", m, "--json"]);
    let plain: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
    assert_eq!(plain["edges"], 6);
    assert_eq!(plain["degree"]["3"], 4);
    assert_eq!(plain["triangles_cut"], false);
    let cut = run(&["edges", m, "--json", "--cut-triangles"]);
    let cut: serde_json::Value = serde_json::from_slice(&cut.stdout).unwrap();
    assert_eq!(cut["edges"], 3);
    assert_eq!(cut["degree"]["3"], 1);
    assert_eq!(cut["degree"]["1"], 3);
    assert_eq!(cut["triangles_cut"], true);
    let text = run(&["edges", m, "--cut-triangles"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("not the paper's count"));
}

#[test]
fn extract_report_has_the_new_scores_beside_the_paper_figure() {
    let dir = tempfile::tempdir().unwrap();
    let (truth, _) = extracted_box(dir.path());
    let (vol, mesh, report) = (
        dir.path().join("b.nhdr"),
        dir.path().join("r.ply"),
        dir.path().join("r.json"),
    );
    let out = run(&[
        "extract",
        vol.to_str().unwrap(),
        "--iso",
        "15500",
        "-o",
        mesh.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("8 of 8 matched"), "{stderr}");
    assert!(stderr.contains("surface: distance mean"), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let s = &r["sharp_graph"];
    assert_eq!(s["degree_error"], 0, "{s}");
    // The axis-aligned box's graph has no sharp 3-cycle: cutting them changes
    // nothing (measured: 112 edges, degree 2: 100, 3: 8 either way).
    let cut = &s["cut_triangles"];
    assert_eq!(cut["degree"], s["degree"], "{s}");
    assert_eq!(cut["degree"]["3"], 8, "{s}");
    assert_eq!(cut["degree_error"], 0, "{s}");
    assert_eq!(cut["edges"], s["edges"], "{s}");
    let t = &s["truth"];
    assert_eq!(t["corners_matched"], 8);
    assert!(f(&t["spurious_edge_share"]) < 0.01, "{t}");
    let m = &t["surface"];
    assert_eq!(m["triangles"], r["mesh"]["triangles"]);
    assert_eq!(
        f(&m["samples"]) as u64,
        r["mesh"]["vertices"].as_u64().unwrap() + 4 * r["mesh"]["triangles"].as_u64().unwrap()
    );
    // An axis-aligned box: the faces lie on the truth.
    assert!(f(&m["distance_mean_voxels"]) < 0.1, "{m}");
    assert!(f(&m["distance_max_voxels"]) < 1.0, "{m}");
    assert_eq!(m["distance_units"], "world distance / smallest spacing");
}

/// The shared data folder, or a failure unless CREASE_SKIP_SHARED_DATA=1.
fn shared_data_or_fail(test: &str) -> Option<PathBuf> {
    match common::shared_data(test) {
        Some(d) => Some(d),
        None if std::env::var("CREASE_SKIP_SHARED_DATA").as_deref() == Ok("1") => None,
        None => panic!(
            "{test}: the shared data folder ../shared/data is missing; \
             set CREASE_SKIP_SHARED_DATA=1 to skip this test"
        ),
    }
}

#[test]
fn fandisk_scan_against_its_cad_mesh() {
    let Some(data) = shared_data_or_fail("fandisk_scan_against_its_cad_mesh") else {
        return;
    };
    let d = data.join("fandisk_ct");
    let vol = d.join("fandisk_ctsim_170x91x157_uint16.nhdr");
    let truth = d.join("fandisk.obj");
    assert!(
        vol.is_file() && truth.is_file(),
        "fandisk_ct is incomplete in {}",
        d.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let (mesh, report) = (dir.path().join("f.ply"), dir.path().join("f.json"));
    let args = [
        "extract",
        vol.to_str().unwrap(),
        "--iso",
        "600.5",
        "-o",
        mesh.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ];
    let r = common::run_for_report(&args, &report);
    let t = &r["sharp_graph"]["truth"];
    assert_eq!(t["truth_kind"], "mesh");
    // SOURCE.md: 22 corners of degree 3 and 4 degree-1 ends.
    assert_eq!(t["expected_degree"]["3"], 22, "{t}");
    assert_eq!(t["expected_degree"]["1"], 4, "{t}");
    assert_eq!(t["expected_degree"]["gt3"], 0, "{t}");
    let e = &r["sharp_graph"]["degree"];
    let de = e["1"].as_u64().unwrap().abs_diff(4)
        + e["3"].as_u64().unwrap().abs_diff(22)
        + e["gt3"].as_u64().unwrap();
    assert_eq!(t["degree_error"].as_u64().unwrap(), de);
    // Measured at this commit: 21 of 26 matched, 97.7 % covered, 2.3 %
    // spurious, surface max 1.26 voxel, 16 folded of 140716 triangles.
    assert!(t["corners_matched"].as_u64().unwrap() >= 18, "{t}");
    assert!(f(&t["edge_length_share"]) > 0.9, "{t}");
    assert!(f(&t["spurious_edge_share"]) < 0.1, "{t}");
    let s = &t["surface"];
    assert!(f(&s["distance_mean_voxels"]) < 0.2, "{s}");
    assert!(f(&s["distance_max_voxels"]) < 2.5, "{s}");
    assert!(f(&s["folded_share"]) < 0.01, "{s}");
    // crease edges on the written mesh gives the same graph figures.
    let j = edges_json(&mesh, &truth, &["--voxel", "0.0105677625"]);
    assert_eq!(j["degree"], r["sharp_graph"]["degree"]);
    assert_eq!(j["truth"]["corners_matched"], t["corners_matched"]);
}
