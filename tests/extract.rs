//! `crease extract` end to end (MERGESHARP): corners where the ground truth has
//! them, a closed surface close to the true one, empty results for absent
//! surfaces, identical bytes for any thread count, the authors' gradient files,
//! and memory flat in depth on stdin.

mod common;

use common::{crease, run, run_ok, shared_data, wait_measured};
use crease::mesh::PlyReader;
use crease::synth::GroundTruth;
use std::collections::HashMap;
use std::path::Path;
use std::process::Stdio;

struct Mesh {
    verts: Vec<([f32; 3], u8)>,
    tris: Vec<[u32; 3]>,
}

fn read_mesh(path: &Path) -> Mesh {
    let mut r = PlyReader::open(path).unwrap();
    let mut verts = Vec::new();
    while let Some(v) = r.next_vertex().unwrap() {
        verts.push((v.pos, v.sharp));
    }
    let mut tris = Vec::new();
    while let Some(t) = r.next_triangle().unwrap() {
        tris.push(t);
    }
    Mesh { verts, tris }
}

/// Every undirected edge in exactly two triangles, once in each direction.
fn is_closed_and_oriented(m: &Mesh) -> bool {
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    for t in &m.tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            *e += if a < b { 1 } else { 100 };
        }
    }
    edges.values().all(|&c| c == 101)
}

/// Distance in voxels: after τ, the map of the grid to the unit grid.
fn unit_dist(a: [f64; 3], b: [f32; 3], spacing: [f64; 3]) -> f64 {
    (0..3)
        .map(|d| ((a[d] - b[d] as f64) / spacing[d]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A closed, consistently oriented surface of a sphere-like solid: V − E + F = 2.
fn assert_closed_sphere(m: &Mesh) {
    assert!(is_closed_and_oriented(m), "closed, consistently oriented");
    let e = 3 * m.tris.len() / 2;
    assert_eq!(m.verts.len() as i64 - e as i64 + m.tris.len() as i64, 2);
}

/// The rotated, anisotropic, noisy stepped block several tests reconstruct.
const NOISY_ROTATED_BLOCK: &[&str] = &[
    "block",
    "--dims",
    "40,40,32",
    "--spacing",
    "1,1,1.5",
    "--rotate",
    "45,45,0",
    "--noise",
    "300",
];

fn dist(a: [f64; 3], b: [f32; 3]) -> f64 {
    (0..3)
        .map(|d| (a[d] - b[d] as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn synth(dir: &Path, name: &str, args: &[&str]) -> (String, GroundTruth) {
    let vol = dir.join(format!("{name}.nhdr"));
    let truth = dir.join(format!("{name}.json"));
    let mut all = vec!["synth"];
    all.extend_from_slice(args);
    all.extend_from_slice(&[
        "--truth",
        truth.to_str().unwrap(),
        "-o",
        vol.to_str().unwrap(),
    ]);
    let out = run(&all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (
        vol.to_str().unwrap().to_string(),
        GroundTruth::read(&truth).unwrap(),
    )
}

fn extract(vol: &str, iso: f64, out: &Path, extra: &[&str]) -> std::process::Output {
    let iso = iso.to_string();
    let mut all = vec![
        "extract",
        vol,
        "--iso",
        &iso,
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    all.extend_from_slice(extra);
    run(&all)
}

#[test]
fn an_axis_aligned_box_gives_its_8_corners_and_a_closed_accurate_surface() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, truth) = synth(
        dir.path(),
        "box",
        &["box", "--dims", "48,48,48", "--blur", "0.8"],
    );
    let mesh = dir.path().join("box.ply");
    let out = extract(&vol, truth.isovalue, &mesh, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = read_mesh(&mesh);
    let corners: Vec<[f32; 3]> = m.verts.iter().filter(|v| v.1 == 2).map(|v| v.0).collect();
    assert_eq!(corners.len(), 8, "corner-class vertices");
    for c in &truth.corners {
        let best = corners
            .iter()
            .map(|&v| dist(c.position, v))
            .fold(f64::MAX, f64::min);
        assert!(
            best <= 0.25,
            "corner {:?}: nearest corner vertex {best}",
            c.position
        );
    }
    assert!(
        m.verts.iter().filter(|v| v.1 == 1).count() >= 12,
        "edge chains"
    );
    assert!(
        is_closed_and_oriented(&m),
        "closed, consistently oriented surface"
    );
    let mean = m
        .verts
        .iter()
        .map(|v| truth.distance_to_surface([v.0[0] as f64, v.0[1] as f64, v.0[2] as f64]))
        .sum::<f64>()
        / m.verts.len() as f64;
    eprintln!(
        "box: {} vertices, mean distance to the true surface {mean:.4} voxel",
        m.verts.len()
    );
    assert!(mean < 0.1, "mean distance {mean}");
}

#[test]
fn dmc_without_merging_is_a_closed_manifold() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, truth) = synth(dir.path(), "blk", NOISY_ROTATED_BLOCK);
    let mesh = dir.path().join("blk.ply");
    assert!(extract(&vol, truth.isovalue, &mesh, &["--no-merge"])
        .status
        .success());
    let m = read_mesh(&mesh);
    assert!(!m.tris.is_empty());
    assert_closed_sphere(&m);
}

#[test]
fn no_surface_gives_an_empty_mesh_a_message_and_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, _) = synth(dir.path(), "b", &["box", "--dims", "12,12,12"]);
    let mesh = dir.path().join("empty.ply");
    let out = run(&[
        "extract",
        &vol,
        "--iso",
        "90000",
        "-o",
        mesh.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no surface") && stderr.contains("1000"),
        "{stderr}"
    );
    let m = read_mesh(&mesh);
    assert!(m.verts.is_empty() && m.tris.is_empty());
}

#[test]
fn nan_voxels_count_as_below_the_isovalue() {
    let dir = tempfile::tempdir().unwrap();
    // A 6³ f32 volume: a 2³ block of 1.0 in the middle, NaN in one corner.
    let mut v = vec![0f32; 216];
    for z in 2..4 {
        for y in 2..4 {
            for x in 2..4 {
                v[x + 6 * (y + 6 * z)] = 1.0;
            }
        }
    }
    v[0] = f32::NAN;
    let raw = dir.path().join("v.raw");
    std::fs::write(
        &raw,
        v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>(),
    )
    .unwrap();
    let mesh = dir.path().join("v.ply");
    let report = dir.path().join("r.json");
    run_ok(&[
        "extract",
        raw.to_str().unwrap(),
        "--dims",
        "6,6,6",
        "--dtype",
        "f32",
        "--iso",
        "0.5",
        "-o",
        mesh.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["nan_voxels"], 1);
    let m = read_mesh(&mesh);
    assert!(is_closed_and_oriented(&m) && !m.tris.is_empty());
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, truth) = synth(
        dir.path(),
        "f",
        &[
            "flange", "--dims", "48,48,40", "--rotate", "20,30,10", "--noise", "200",
        ],
    );
    let a = dir.path().join("a.ply");
    let b = dir.path().join("b.ply");
    assert!(extract(&vol, truth.isovalue, &a, &["--threads", "1"])
        .status
        .success());
    assert!(extract(&vol, truth.isovalue, &b, &["--threads", "2"])
        .status
        .success());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

/// The report minus exactly the fields that may differ between runs of the
/// same input: wall-clock timings, peak RSS (whole run and by stage), the
/// thread count asked for, and the output path (each run writes its own file).
/// Measured on the volumes below with 1, 2 and 3 threads: no other key differs.
fn report_without_run_fields(path: &Path) -> serde_json::Value {
    let mut r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let o = r.as_object_mut().unwrap();
    for k in [
        "timings_s",
        "peak_rss_bytes",
        "peak_rss_by_stage_bytes",
        "output",
    ] {
        assert!(o.remove(k).is_some(), "the report has no {k}");
    }
    let p = o["parameters"].as_object_mut().unwrap();
    assert!(p.remove("threads").is_some(), "no parameters.threads");
    r
}

/// Volumes whose 160- and 120-wide slices split into 32 × threads work units per
/// slab: a rotated noisy block (16 corners) and a noisy tilted cylinder. The
/// mesh, the edge file and the report (bar timings, memory and the thread
/// count) are the same bytes with 1, 2 and 3 threads.
#[test]
fn mesh_edges_and_report_do_not_depend_on_the_thread_count_on_large_volumes() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 2] = [
        (
            "block",
            &[
                "block",
                "--dims",
                "160,160,120",
                "--rotate",
                "30,40,50",
                "--noise",
                "300",
            ],
        ),
        (
            "cyl",
            &[
                "cylinder",
                "--dims",
                "120,120,100",
                "--rotate",
                "15,25,0",
                "--noise",
                "400",
                "--seed",
                "3",
            ],
        ),
    ];
    for (name, args) in cases {
        let (vol, truth) = synth(dir.path(), name, args);
        let truth_path = dir.path().join(format!("{name}.json"));
        let mut first: Option<(Vec<u8>, Vec<u8>, serde_json::Value)> = None;
        for threads in ["1", "2", "3"] {
            let out_dir = dir.path().join(format!("{name}-t{threads}"));
            std::fs::create_dir(&out_dir).unwrap();
            let (mesh, edges, report) = (
                out_dir.join("m.ply"),
                out_dir.join("e.ply"),
                out_dir.join("r.json"),
            );
            let out = extract(
                &vol,
                truth.isovalue,
                &mesh,
                &[
                    "--threads",
                    threads,
                    "--edges",
                    edges.to_str().unwrap(),
                    "--report",
                    report.to_str().unwrap(),
                    "--truth",
                    truth_path.to_str().unwrap(),
                ],
            );
            assert!(
                out.status.success(),
                "{name} --threads {threads}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let got = (
                std::fs::read(&mesh).unwrap(),
                std::fs::read(&edges).unwrap(),
                report_without_run_fields(&report),
            );
            assert_eq!(got.2["parameters"]["gradient"]["mode"], "reliable");
            assert!(got.2["mesh"]["triangles"].as_u64().unwrap() > 10_000);
            match &first {
                None => first = Some(got),
                Some(one) => {
                    assert!(got.0 == one.0, "{name}: mesh bytes, 1 vs {threads} threads");
                    assert!(got.1 == one.1, "{name}: edge file, 1 vs {threads} threads");
                    assert_eq!(got.2, one.2, "{name}: report, 1 vs {threads} threads");
                }
            }
        }
    }
}

#[test]
fn the_authors_cube_gradients_give_its_8_corners() {
    let Some(data) = shared_data("the_authors_cube_gradients_give_its_8_corners") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = data.join("ijk-sharpiso");
    let mesh = dir.path().join("cube.ply");
    run_ok(&[
        "extract",
        d.join("cube3D.A10x.nrrd").to_str().unwrap(),
        "--iso",
        "3",
        "--gradients",
        d.join("cube3D.A10x.grad.nrrd").to_str().unwrap(),
        "-o",
        mesh.to_str().unwrap(),
        "--quiet",
    ]);
    let m = read_mesh(&mesh);
    assert_eq!(m.verts.iter().filter(|v| v.1 == 2).count(), 8);
}

#[test]
fn rotated_anisotropic_boxes_keep_their_corners() {
    // 20 seeded random orientations, spacing 1,1,1.5: every true corner should have
    // a corner- or edge-class vertex within 0.5 voxel.
    let dir = tempfile::tempdir().unwrap();
    let mut rng = 0x9e3779b97f4a7c15u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut found, mut total) = (0, 0);
    for i in 0..20 {
        let rot = format!(
            "{:.2},{:.2},{:.2}",
            360.0 * next(),
            360.0 * next(),
            360.0 * next()
        );
        let (vol, truth) = synth(
            dir.path(),
            &format!("r{i}"),
            &[
                "box",
                "--dims",
                "40,40,28",
                "--spacing",
                "1,1,1.5",
                "--rotate",
                &rot,
            ],
        );
        let mesh = dir.path().join(format!("r{i}.ply"));
        assert!(extract(&vol, truth.isovalue, &mesh, &[]).status.success());
        let m = read_mesh(&mesh);
        for c in &truth.corners {
            total += 1;
            let near = |class: u8| {
                m.verts
                    .iter()
                    .filter(|v| v.1 >= class)
                    .map(|v| unit_dist(c.position, v.0, [1.0, 1.0, 1.5]))
                    .fold(f64::MAX, f64::min)
            };
            let (sharp, corner) = (near(1), near(2));
            if sharp > 0.5 {
                eprintln!("  {rot}: corner {:?} nearest sharp {sharp:.2}, nearest corner-class {corner:.2} voxel", c.position);
            }
            found += (sharp <= 0.5) as usize;
        }
    }
    let share = found as f64 / total as f64;
    eprintln!(
        "rotated boxes: {found} of {total} corners ({:.1} %) have a sharp vertex within 0.5 voxel",
        100.0 * share
    );
    assert!(share >= 0.95, "only {found} of {total}");
}

fn stdin_extract_rss(depth: usize) -> u64 {
    let dims = format!("512,512,{depth}");
    let mut synth = crease()
        .args([
            "synth", "box", "--dims", &dims, "--rotate", "10,20,30", "-o", "-",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pipe = synth.stdout.take().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("m.ply");
    let mut ex = crease()
        .args([
            "extract",
            "-",
            "--dims",
            &dims,
            "--dtype",
            "u16",
            "--iso",
            "15500",
            "-o",
            mesh.to_str().unwrap(),
            "--quiet",
            // Pinned: each worker adds about 1 MB (measured 64.8 MB with 1
            // thread, 69.9 MB with 8, 78.1 MB with 16 at depth 1024).
            "--threads",
            "2",
        ])
        .stdin(pipe)
        .spawn()
        .unwrap();
    let me = wait_measured(&mut ex);
    let ms = wait_measured(&mut synth);
    assert_eq!((ms.code, me.code), (0, 0));
    me.max_rss_bytes
}

#[test]
fn extract_memory_is_flat_in_depth_on_stdin() {
    let a = stdin_extract_rss(1024);
    let b = stdin_extract_rss(2048);
    eprintln!(
        "extract peak RSS: depth 1024 {} MB, depth 2048 {} MB",
        a / 1_000_000,
        b / 1_000_000
    );
    // Measured with 2 threads, max of 3 runs: 65.7 MB at depth 1024, 66.0 MB
    // at depth 2048 (one 512×512 u16 slice is 0.5 MB; the volume 512 MB / 1 GB).
    assert!(a < 135_000_000, "depth 1024: {a}");
    assert!((b as f64) < 1.1 * a as f64, "depth 2048 {b} vs 1024 {a}");
}

#[test]
fn reused_gradients_give_the_same_mesh_bytes() {
    // RELIABLEGRAD computed lazily inside extract equals the full field that
    // `crease gradients` writes, so reusing the file changes nothing.
    let dir = tempfile::tempdir().unwrap();
    let (vol, truth) = synth(
        dir.path(),
        "g",
        &[
            "block",
            "--dims",
            "40,36,30",
            "--rotate",
            "10,50,20",
            "--spacing",
            "1,1,1.5",
            "--noise",
            "250",
        ],
    );
    let grad = dir.path().join("g-grad.nhdr");
    run_ok(&[
        "gradients",
        &vol,
        "-o",
        grad.to_str().unwrap(),
        "--compress",
        "--quiet",
    ]);
    let a = dir.path().join("a.ply");
    let b = dir.path().join("b.ply");
    assert!(extract(&vol, truth.isovalue, &a, &[]).status.success());
    assert!(extract(
        &vol,
        truth.isovalue,
        &b,
        &["--gradients", grad.to_str().unwrap()]
    )
    .status
    .success());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn iso_auto_uses_iso50_on_files_and_is_refused_on_stdin() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, _) = synth(dir.path(), "a", &["box", "--dims", "24,24,24"]);
    let mesh = dir.path().join("a.ply");
    let report = dir.path().join("a.json");
    run_ok(&[
        "extract",
        &vol,
        "--iso",
        "auto",
        "-o",
        mesh.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let iso = r["isovalue"].as_f64().unwrap();
    assert!((iso - 15500.0).abs() < 200.0, "auto isovalue {iso}");
    let out = run(&[
        "extract",
        "-",
        "--dims",
        "24,24,24",
        "--dtype",
        "u16",
        "--iso",
        "auto",
        "-o",
        mesh.to_str().unwrap(),
    ]);
    common::assert_clean_failure(&out, 2, &["--iso auto", "stdin"]);
}

#[test]
fn marching_cubes_baseline_puts_vertices_on_grid_edges_and_closes() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, truth) = synth(dir.path(), "mc", NOISY_ROTATED_BLOCK);
    let mesh = dir.path().join("mc.ply");
    assert!(extract(&vol, truth.isovalue, &mesh, &["--method", "mc"])
        .status
        .success());
    let m = read_mesh(&mesh);
    assert_closed_sphere(&m);
    let spacing = [1.0f32, 1.0, 1.5];
    for (p, class) in &m.verts {
        assert_eq!(*class, 0);
        let integral = (0..3)
            .filter(|&d| {
                let u = p[d] / spacing[d];
                (u - u.round()).abs() < 1e-4
            })
            .count();
        assert!(integral >= 2, "vertex {p:?} is not on a grid edge");
    }
}

#[test]
fn no_iso_on_a_file_is_iso50_and_gives_the_same_mesh_as_iso_auto() {
    let dir = tempfile::tempdir().unwrap();
    let (vol, _) = synth(dir.path(), "a", &["box", "--dims", "24,24,24"]);
    let auto = dir.path().join("auto.ply");
    let default = dir.path().join("default.ply");
    let report = dir.path().join("default.json");
    run_ok(&[
        "extract",
        &vol,
        "--iso",
        "auto",
        "-o",
        auto.to_str().unwrap(),
    ]);
    let out = run(&[
        "extract",
        &vol,
        "-o",
        default.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(
        std::fs::read(&auto).unwrap(),
        std::fs::read(&default).unwrap()
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let iso = r["isovalue"].as_f64().unwrap();
    let printed: f32 = stderr
        .split("isovalue ")
        .nth(1)
        .and_then(|t| t.split(" (ISO50").next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("the value used is printed: {stderr}"));
    assert_eq!(printed, iso as f32);
    // The same number crease info suggests.
    let info = run(&["info", &vol, "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let suggested = info["iso50"].as_f64().unwrap();
    assert!(
        (suggested - iso).abs() <= 1e-3 * suggested.abs().max(1.0),
        "{suggested} vs {iso}"
    );
}

#[test]
fn no_iso_on_stdin_fails_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("m.ply");
    let out = run(&[
        "extract",
        "-",
        "--dims",
        "24,24,24",
        "--dtype",
        "u16",
        "-o",
        mesh.to_str().unwrap(),
    ]);
    common::assert_clean_failure(&out, 2, &["stdin", "--iso VALUE"]);
    assert!(!mesh.exists(), "no partial output");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
