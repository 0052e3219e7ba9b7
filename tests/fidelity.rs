//! The fidelity sweep's regression guard (tools/sweep.py draws the full
//! distribution): a few fixed cases from it in general poses, each checking a
//! figure that breaks when the change it guards is undone.

mod common;

use common::{run, run_for_report};
use serde_json::Value;
use std::path::Path;

/// The box window of the defaults before session 10 ([`common::BOX_WINDOW`]).
const BOX: [&str; 8] = common::BOX_WINDOW;
const CENTRAL: [&str; 2] = common::CENTRAL_DIRECTIONS;

/// Synthesises `synth` args into `dir`, extracts with `extra`, returns the
/// report's `sharp_graph.truth` and `parameters`.
fn case(dir: &Path, name: &str, synth: &[&str], extra: &[&str]) -> (Value, Value) {
    let r = case_report(dir, name, synth, extra);
    (r["sharp_graph"]["truth"].clone(), r["parameters"].clone())
}

/// [`case`], returning the whole report.
fn case_report(dir: &Path, name: &str, synth: &[&str], extra: &[&str]) -> Value {
    let vol = dir.join(format!("{name}.nhdr"));
    let truth = dir.join(format!("{name}.json"));
    if !vol.exists() {
        let mut args = vec!["synth"];
        args.extend_from_slice(synth);
        let (t, v) = (truth.to_str().unwrap(), vol.to_str().unwrap());
        args.extend_from_slice(&["--truth", t, "-o", v]);
        let out = run(&args);
        assert!(
            out.status.success(),
            "synth: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let iso = t["isovalue"].as_f64().unwrap().to_string();
    let mesh = dir.join(format!("{name}-{}.ply", extra.join("")));
    let report = dir.join(format!("{name}-{}.json", extra.join("")));
    let mut args = vec![
        "extract",
        vol.to_str().unwrap(),
        "--iso",
        &iso,
        "-o",
        mesh.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_for_report(&args, &report)
}

/// A cylinder in a general pose (drawn by the sweep, seed 1 case 16) at spacing
/// 1,1,2 with σ 1.05 and noise: the paper's index-unit ScalarTest window is
/// 4×4×8 in the object there and rejects most of the curved side, so the rims
/// were 66 % covered; the world window covers them, and the weighted smooth
/// points lie closer to the surface than unweighted ones.
const ANISO_CYLINDER: &[&str] = &[
    "cylinder",
    "--dims",
    "64,64,32",
    "--spacing",
    "1,1,2",
    "--rotate",
    "66.6323,-18.9962,86.0255",
    "--blur",
    "1.053",
    "--noise",
    "185.06",
    "--seed",
    "564283404",
];

#[test]
fn world_scalar_window_keeps_the_rims_of_an_anisotropic_cylinder() {
    let dir = tempfile::tempdir().unwrap();
    let (world, _) = case(dir.path(), "cyl", ANISO_CYLINDER, &[]);
    let (index, _) = case(
        dir.path(),
        "cyl",
        ANISO_CYLINDER,
        &["--scalar-window", "index"],
    );
    let share = |t: &Value| t["edge_length_share"].as_f64().unwrap();
    assert!(share(&world) >= 0.95, "world window: {}", share(&world));
    assert!(share(&index) < 0.8, "index window: {}", share(&index));
    assert!(world["degree_error"].as_u64().unwrap() <= 4, "{world}");
}

#[test]
fn proximity_weights_bring_smooth_vertices_to_a_curved_surface() {
    let dir = tempfile::tempdir().unwrap();
    let mean = |t: &Value| t["surface"]["distance_mean_voxels"].as_f64().unwrap();
    let (weighted, _) = case(dir.path(), "cyl", ANISO_CYLINDER, &[]);
    let (plain, _) = case(dir.path(), "cyl", ANISO_CYLINDER, &["--smooth-radius", "0"]);
    let (tight, _) = case(dir.path(), "cyl", ANISO_CYLINDER, &["--smooth-radius", "1"]);
    assert!(
        mean(&weighted) < 0.8 * mean(&plain),
        "{} vs {}",
        mean(&weighted),
        mean(&plain)
    );
    assert!(mean(&tight) < 0.05, "ρ = 1: {}", mean(&tight));
}

/// `--paper` and the repair switches reach the run (the report's parameters)
/// and change the mesh: the demo block without fold removal has non-manifold
/// folds that the default removes.
#[test]
fn paper_mode_and_repair_switches_are_applied() {
    let dir = tempfile::tempdir().unwrap();
    let block = &[
        "block",
        "--dims",
        "96,96,64",
        "--spacing",
        "1,1,1.5",
        "--rotate",
        "45,45,0",
        "--noise",
        "150",
        "--seed",
        "7",
    ];
    let (paper_t, paper) = case(dir.path(), "block", block, &["--paper"]);
    assert_eq!(paper["repairs"]["folds"], false);
    assert_eq!(paper["repairs"]["cap_flips"], false);
    assert_eq!(paper["position"]["smooth_radius"], 0.0);
    assert_eq!(paper["position"]["plane_offset"], "vertex");
    let (default_t, default) = case(dir.path(), "block", block, &[]);
    assert_eq!(default["repairs"]["pockets"], true);
    let (_, no_caps) = case(dir.path(), "block", block, &["--no-cap-flips"]);
    assert_eq!(no_caps["repairs"]["cap_flips"], false);
    assert_eq!(no_caps["repairs"]["folds"], true);
    let err = |t: &Value| t["degree_error"].as_u64().unwrap();
    assert!(
        err(&default_t) < err(&paper_t),
        "{} vs {}",
        err(&default_t),
        err(&paper_t)
    );
}

/// A pocketed block (the sweep's seed 31415, case 34) at spacing 1,1,2 where
/// merging gives two quads the same diagonal: an edge of four triangles. The
/// final pass splits one of them the other way, and the mesh is manifold.
#[test]
fn a_non_manifold_diagonal_is_split_the_other_way() {
    let dir = tempfile::tempdir().unwrap();
    let pocket = &[
        "pocket",
        "--dims",
        "64,64,32",
        "--spacing",
        "1,1,2",
        "--rotate",
        "-17.1702,-39.7104,-101.0676",
        "--blur",
        "0.608",
        "--noise",
        "0.85",
        "--seed",
        "30887919",
        "--dtype",
        "u8",
    ];
    let non_manifold = |r: &Value| r["sharp_graph"]["mesh_edges"]["non_manifold_edges"].as_u64();
    // The case was found before the edge checks and the plane reach; they
    // stay off so it keeps the diagonal this test is about (and unpinching,
    // which would mend the edge another way, is off in the run without), and
    // so does the point cover (the cubes it merges take that diagonal away).
    let off = [&BOX[..], &["--plane-reach", "0", "--no-point-cover"]].concat();
    let kept = case_report(
        dir.path(),
        "pocket",
        pocket,
        &[&off[..], &["--no-resplits", "--no-unpinch"]].concat(),
    );
    assert_eq!(kept["parameters"]["repairs"]["resplits"], false);
    assert_eq!(kept["mesh"]["resplits"], 0);
    assert!(non_manifold(&kept).unwrap() > 0, "{}", kept["sharp_graph"]);
    let split = case_report(dir.path(), "pocket", pocket, &off);
    assert!(split["mesh"]["resplits"].as_u64().unwrap() > 0);
    assert_eq!(non_manifold(&split), Some(0));
}

/// A torus (no sharp feature) and a box in the same scan: the edge checks
/// remove false edges that the singular values find on the torus's tightly
/// curved tube — `--max-curvature-share 0.5` more than half of them, with
/// `--min-sharp-planes 6` nearly all — and leave every edge and corner of the
/// box (all with the box window, `--scalar-ball 0`, where the case was found).
#[test]
fn curved_faces_are_not_taken_for_edges() {
    let dir = tempfile::tempdir().unwrap();
    let scan = |shape: &'static str| {
        [
            shape,
            "--dims",
            "64,64,43",
            "--spacing",
            "1,1,1.5",
            "--rotate",
            "10,20,30",
            "--blur",
            "1.08",
            "--noise",
            "0.0165",
            "--seed",
            "5",
            "--dtype",
            "f32",
        ]
    };
    let edges = |r: &Value| r["sharp_graph"]["edges"].as_u64().unwrap();
    let torus_off = case_report(dir.path(), "torus", &scan("torus"), &BOX);
    assert_eq!(
        torus_off["parameters"]["position"]["max_curvature_share"],
        0.0
    );
    let share = ["--scalar-ball", "0"];
    let torus = case_report(dir.path(), "torus", &scan("torus"), &share);
    let (on, off) = (edges(&torus), edges(&torus_off));
    assert!(on * 2 < off, "{on} vs {off}");
    let strict = ["--scalar-ball", "0", "--min-sharp-planes", "6"];
    let torus_strict = case_report(dir.path(), "torus", &scan("torus"), &strict);
    assert!(edges(&torus_strict) <= 3, "{}", torus_strict["sharp_graph"]);
    for extra in [&share[..], &strict[..]] {
        let cube = case_report(dir.path(), "box", &scan("box"), extra);
        let truth = &cube["sharp_graph"]["truth"];
        assert_eq!(truth["degree_error"], 0, "{extra:?}: {truth}");
        assert_eq!(truth["corners_matched"], 8, "{extra:?}: {truth}");
    }
}

/// A tetrahedron in a general pose (the sweep's seed 1 case 17), f32, σ 1.16:
/// along its edges a few triangles have three edge vertices, their three sides
/// all reading sharp, and the graph had 3-cycles (degree error 4 at
/// b2d5eaf). Flipping such a chain triangle's longest side (`caps.rs`) leaves
/// plain chains between the four corners.
#[test]
fn chain_triangles_along_an_edge_leave_no_three_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "tetrahedron",
        "--dims",
        "64,64,64",
        "--rotate",
        "-126.2521,-50.1967,9.2917",
        "--blur",
        "1.157",
        "--noise",
        "0.0026",
        "--seed",
        "977477311",
        "--dtype",
        "f32",
    ];
    // Found before `--plane-reach` and the ball window; pinned off so the case
    // keeps its chain triangles (with the reach this pose loses its acute
    // corners instead), and the point cover with them.
    let pinned = [&BOX[..], &["--plane-reach", "0", "--no-point-cover"]].concat();
    let r = case_report(dir.path(), "tet", &synth, &pinned);
    let g = &r["sharp_graph"];
    assert_eq!(g["truth"]["degree_error"], 0, "{g}");
    assert_eq!(g["degree"]["3"], 4, "{g}");
    assert_eq!(g["degree"]["gt3"], 0, "{g}");
    assert!(r["mesh"]["cap_flips"].as_u64().unwrap() > 0);
    // Without the flips (the paper has none), the cycles are there.
    let off = case_report(
        dir.path(),
        "tet",
        &synth,
        &[&pinned[..], &["--no-cap-flips"]].concat(),
    );
    assert!(
        off["sharp_graph"]["truth"]["degree_error"]
            .as_u64()
            .unwrap()
            > 0
    );
}

/// A stepped block in a general pose at spacing 1,1,1.5 (the sweep's seed 1
/// case 114), u16, σ 0.91 with noise: beside one corner a sliver of the corner
/// vertex and two edge vertices of the chain leaving it read sharp on all three
/// sides (one vertex of degree 4). Flipped as a cap (`caps.rs`, corner
/// slivers), the graph is exact: 16 corners of degree 3, no loose end.
#[test]
fn a_corner_sliver_leaves_no_three_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "block",
        "--dims",
        "64,64,43",
        "--spacing",
        "1,1,1.5",
        "--rotate",
        "118.5807,-7.5361,-23.0439",
        "--blur",
        "0.914",
        "--noise",
        "44.12",
        "--seed",
        "799976869",
    ];
    // Found before `--plane-reach` and the ball window; pinned off so the case
    // keeps its sliver.
    let pinned = [&BOX[..], &["--plane-reach", "0"]].concat();
    let r = case_report(dir.path(), "block", &synth, &pinned);
    let g = &r["sharp_graph"];
    assert_eq!(g["truth"]["degree_error"], 0, "{g}");
    assert_eq!(g["degree"]["3"], 16, "{g}");
    assert_eq!(g["degree"]["gt3"], 0, "{g}");
}

/// A stepped cylinder (the sweep's seed 1 case 9, f32, σ 0.83): its two
/// annuli are 5.5 voxels wide, narrower than ScalarTest's 5×5×5 box reaches
/// in the tangent plane, so the box keeps no gradient on them and their rims
/// are lost (about half the edge length covered); the ball window
/// (`--scalar-ball 2.5`, the default) keeps them. Leaving out the planes that pass far
/// from the cube (`--plane-reach`, on by default) folds fewer triangles.
#[test]
fn narrow_faces_keep_their_gradients_in_a_ball_window() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "stack",
        "--dims",
        "64,64,64",
        "--rotate",
        "107.2775,5.8967,-169.083",
        "--blur",
        "0.826",
        "--noise",
        "0.0052",
        "--seed",
        "2790966",
        "--dtype",
        "f32",
    ];
    let covered = |t: &Value| t["edge_length_share"].as_f64().unwrap();
    let folded = |t: &Value| t["surface"]["folded_triangles"].as_u64().unwrap();
    // The box window as it was (no minimum plane count), with and without the
    // plane reach.
    let boxed_args = ["--scalar-ball", "0", "--min-sharp-planes", "0"];
    let (boxed, params) = case(dir.path(), "stack", &synth, &boxed_args);
    assert_eq!(params["gradient"]["scalar_ball"], 0.0);
    assert_eq!(params["position"]["plane_reach"], 2.0);
    assert!(covered(&boxed) < 0.65, "{boxed}");
    let (ball, params) = case(dir.path(), "stack", &synth, &[]);
    assert_eq!(params["gradient"]["scalar_ball"], 2.5);
    assert!(covered(&ball) > 0.85, "{ball}");
    let all = [&boxed_args[..], &["--plane-reach", "0"]].concat();
    let (all_planes, _) = case(dir.path(), "stack", &synth, &all);
    assert!(
        folded(&boxed) < folded(&all_planes),
        "{boxed} vs {all_planes}"
    );
}

/// A pocketed block (the sweep's seed 1 case 91, f32, σ 1.14): merging brings
/// two sheets onto one edge chain, which then has four triangles. Unpinching
/// (on by default) gives the second sheet its own copy of the merged vertex:
/// the mesh is closed and manifold, one vertex more than without it.
#[test]
fn two_sheets_merged_onto_one_edge_are_unpinched() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "pocket",
        "--dims",
        "64,64,64",
        "--rotate",
        "-140.0136,-46.1716,-152.2583",
        "--blur",
        "1.137",
        "--noise",
        "0.0054",
        "--seed",
        "651473804",
        "--dtype",
        "f32",
    ];
    let edges = |r: &Value| r["sharp_graph"]["mesh_edges"].clone();
    // Found with the box window, pinned so the case keeps its pinch.
    let no_unpinch = [&BOX[..], &["--no-unpinch"]].concat();
    let pinched = case_report(dir.path(), "pocket", &synth, &no_unpinch);
    assert_eq!(pinched["parameters"]["repairs"]["unpinch"], false);
    assert_eq!(pinched["mesh"]["unpinched"], 0);
    assert!(edges(&pinched)["non_manifold_edges"].as_u64().unwrap() > 0);
    let fixed = case_report(dir.path(), "pocket", &synth, &BOX);
    let copies = fixed["mesh"]["unpinched"].as_u64().unwrap();
    assert!(copies > 0);
    assert_eq!(edges(&fixed)["non_manifold_edges"], 0, "{}", edges(&fixed));
    assert_eq!(edges(&fixed)["boundary_edges"], 0, "{}", edges(&fixed));
    let vertices = |r: &Value| r["mesh"]["vertices"].as_u64().unwrap();
    assert_eq!(vertices(&fixed), vertices(&pinched) + copies);
    assert_eq!(fixed["mesh"]["triangles"], pinched["mesh"]["triangles"]);
}

/// The drilled plate of [`cubes_around_a_far_point_join_its_cover`].
const DRILLED_PLATE: [&str; 15] = [
    "drilled",
    "--dims",
    "64,64,43",
    "--spacing",
    "1,1,1.5",
    "--rotate",
    "97.8563,-38.7512,58.3819",
    "--blur",
    "0.818",
    "--noise",
    "2.92",
    "--seed",
    "578811685",
    "--dtype",
    "u8",
];

/// A drilled plate at spacing 1,1,1.5 (the sweep's seed 20261227, case 2, u8,
/// σ 0.82): selected points on the hole rims lie a cube or two from their
/// cubes, and the cubes around the points kept their own vertices, whose
/// quads folded over the merged point. Covering them as well (the default)
/// folds far fewer triangles and keeps the mesh manifold.
#[test]
fn cubes_around_a_far_point_join_its_cover() {
    let dir = tempfile::tempdir().unwrap();
    let synth = DRILLED_PLATE;
    let folded = |r: &Value| r["sharp_graph"]["truth"]["surface"]["folded_triangles"].as_u64();
    let edges = |r: &Value| r["sharp_graph"]["mesh_edges"].clone();
    // Found before the erf fit (which leaves fewer folds to cover), pinned.
    let cube_only_args = [&CENTRAL[..], &["--no-point-cover"]].concat();
    let cube_only = case_report(dir.path(), "plate", &synth, &cube_only_args);
    let around = case_report(dir.path(), "plate", &synth, &CENTRAL);
    assert_eq!(
        cube_only["parameters"]["select"]["cover_around_point"],
        false
    );
    assert_eq!(around["parameters"]["select"]["cover_around_point"], true);
    let (on, off) = (folded(&around).unwrap(), folded(&cube_only).unwrap());
    assert!(on * 3 < off * 2, "{on} vs {off} folded triangles");
    assert_eq!(
        edges(&around)["non_manifold_edges"],
        0,
        "{}",
        edges(&around)
    );
    assert_eq!(edges(&around)["boundary_edges"], 0, "{}", edges(&around));
}

/// A drilled plate (the sweep's seed 1, case 190, f32, σ 0.71) where the
/// point cover merges one vertex into three fans: a small fan pinched twice
/// beside its main one. Every fan after the first gets its own copy, and the
/// mesh is manifold.
#[test]
fn every_extra_fan_around_a_merged_vertex_is_unpinched() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "drilled",
        "--dims",
        "64,64,64",
        "--rotate",
        "-127.4422,-79.2426,137.5848",
        "--blur",
        "0.705",
        "--noise",
        "0.0131",
        "--seed",
        "185142187",
        "--dtype",
        "f32",
    ];
    let edges = |r: &Value| r["sharp_graph"]["mesh_edges"].clone();
    // Found before the erf fit, pinned so the case keeps its pinch.
    let no_unpinch = [&CENTRAL[..], &["--no-unpinch"]].concat();
    let pinched = case_report(dir.path(), "plate", &synth, &no_unpinch);
    assert!(edges(&pinched)["non_manifold_edges"].as_u64().unwrap() > 0);
    let fixed = case_report(dir.path(), "plate", &synth, &CENTRAL);
    assert!(fixed["mesh"]["unpinched"].as_u64().unwrap() >= 2);
    assert_eq!(edges(&fixed)["non_manifold_edges"], 0, "{}", edges(&fixed));
    assert_eq!(edges(&fixed)["boundary_edges"], 0, "{}", edges(&fixed));
}

/// The developers' fold dump (`CREASE_DUMP_FOLDS`, read by
/// tools/fold_edges.py): one line per folded triangle the truth scoring
/// counts, naming vertices of the mesh written.
#[test]
fn the_fold_dump_lists_every_folded_triangle() {
    let dir = tempfile::tempdir().unwrap();
    let report = case_report(dir.path(), "plate", &DRILLED_PLATE, &[]);
    let folded = report["sharp_graph"]["truth"]["surface"]["folded_triangles"]
        .as_u64()
        .unwrap();
    assert!(folded > 0, "the case has folds to list");
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let dump = dir.path().join("folds.txt");
    let iso = std::fs::read_to_string(p("plate.json")).unwrap();
    let iso: Value = serde_json::from_str(&iso).unwrap();
    let iso = iso["isovalue"].to_string();
    let extract = [
        "extract",
        &p("plate.nhdr"),
        "--iso",
        &iso,
        "-o",
        &p("d.ply"),
    ];
    let truth = p("plate.json");
    let args = [&extract[..], &["--truth", &truth, "--quiet"]].concat();
    common::run_ok_env(&args, &[("CREASE_DUMP_FOLDS", dump.as_os_str())]);
    let text = std::fs::read_to_string(&dump).unwrap();
    let vertices = report["mesh"]["vertices"].as_u64().unwrap();
    let lines: Vec<Vec<u64>> = text
        .lines()
        .map(|l| l.split(' ').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len() as u64, folded);
    for l in &lines {
        assert_eq!(l.len(), 6, "{l:?}");
        assert!(l[..3].iter().all(|&v| v < vertices), "{l:?}");
        assert!(l[3..].iter().all(|&c| c <= 2), "{l:?}");
    }
}

/// The same plate: on the walls of its holes RELIABLEGRAD leaves a few
/// gradients in reach, which the singular values call an edge. An edge now
/// needs 10 planes (the default; 0 is the paper's no minimum): the false
/// chains on the walls go, and the rims stay.
#[test]
fn edges_seen_by_few_planes_are_smooth() {
    let dir = tempfile::tempdir().unwrap();
    let truth = |r: &Value| r["sharp_graph"]["truth"].clone();
    let any = case_report(
        dir.path(),
        "plate",
        &DRILLED_PLATE,
        &["--min-sharp-planes", "0"],
    );
    let ten = case_report(dir.path(), "plate", &DRILLED_PLATE, &[]);
    assert_eq!(ten["parameters"]["position"]["min_sharp_planes"], 10);
    let (a, t) = (truth(&any), truth(&ten));
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    assert!(
        f(&t, "degree_error") * 1.5 < f(&a, "degree_error"),
        "{t} vs {a}"
    );
    assert!(f(&t, "spurious_edge_share") * 2.0 < f(&a, "spurious_edge_share"));
    assert!(f(&t, "edge_length_share") >= f(&a, "edge_length_share"));
}

/// A rotated block (the deviation tests' mesh) where a vertex loses its last
/// triangles (with central directions: a zero-area fold that fold removal
/// drops; with the erf fit: every quad of an unmerged vertex collapses onto
/// merged neighbours): the vertex is left out of the output, so every vertex
/// written lies on a triangle — with either directions.
#[test]
fn a_vertex_without_triangles_is_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, mesh, report) = (
        dir.path().join("b.nhdr"),
        dir.path().join("b.ply"),
        dir.path().join("b.json"),
    );
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let synth = [
        "synth", "block", "--dims", "40,40,40", "--rotate", "30,20,10",
    ];
    common::run_ok(&[&synth[..], &["-o", &p(&vol)]].concat());
    let extract = [
        "extract",
        &p(&vol),
        "--iso",
        "15500",
        "-o",
        &p(&mesh),
        "--quiet",
    ];
    let report_arg = p(&report);
    for directions in [&[][..], &CENTRAL[..]] {
        let args = [&extract[..], directions, &["--report", &report_arg]].concat();
        let r = run_for_report(&args, &report);
        assert!(
            r["mesh"]["orphans_removed"].as_u64().unwrap() >= 1,
            "{directions:?}: {}",
            r["mesh"]
        );
        let mut ply = crease::mesh::PlyReader::open(&mesh).unwrap();
        let mut n = 0usize;
        while ply.next_vertex().unwrap().is_some() {
            n += 1;
        }
        let mut used = vec![false; n];
        while let Some(t) = ply.next_triangle().unwrap() {
            for v in t {
                used[v as usize] = true;
            }
        }
        assert_eq!(n as u64, r["mesh"]["vertices"].as_u64().unwrap());
        assert!(
            used.iter().all(|&u| u),
            "{directions:?}: a vertex without a triangle"
        );
    }
}

/// `--gradient-direction erf` (the default): on coarse slices central
/// differences lean toward the grid's axes by an amount that depends on where
/// the surface passes between the samples, and a smooth ellipsoid at spacing
/// 1,1,1.5 (the sweep's seed 20261229, case 42) gets clumps of wrong normals
/// that read as edges. With the fitted directions it has none, and the
/// report says which directions were used.
#[test]
fn fitted_directions_keep_false_edges_off_a_smooth_solid_on_coarse_slices() {
    let dir = tempfile::tempdir().unwrap();
    let synth = [
        "ellipsoid",
        "--dims",
        "64,64,43",
        "--spacing",
        "1,1,1.5",
        "--rotate",
        "20.432,25.5292,46.7966",
        "--blur",
        "0.715",
        "--noise",
        "2.15",
        "--seed",
        "881836087",
        "--dtype",
        "u8",
    ];
    let edges = |r: &Value| r["sharp_graph"]["edges"].as_u64().unwrap();
    let central = case_report(dir.path(), "ellipsoid", &synth, &CENTRAL);
    let fitted = case_report(dir.path(), "ellipsoid", &synth, &[]);
    assert_eq!(central["parameters"]["gradient"]["erf_fit"], false);
    assert_eq!(fitted["parameters"]["gradient"]["erf_fit"], true);
    assert!(edges(&central) >= 4, "{}", central["sharp_graph"]);
    assert_eq!(edges(&fitted), 0, "{}", fitted["sharp_graph"]);
    // The same reliable gradients: only their directions differ.
    assert_eq!(central["gradients"], fitted["gradients"]);
    let mesh = |r: &Value| r["sharp_graph"]["mesh_edges"].clone();
    assert_eq!(mesh(&fitted)["non_manifold_edges"], 0);
    assert_eq!(mesh(&fitted)["boundary_edges"], 0);
}
