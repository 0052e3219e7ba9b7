//! FINDSHARP / SELECTIVEFINDSHARP and the degree counts (paper Sections 7 and 9):
//! hand-built meshes with known sharp edges, the partitioned edge table under a
//! tiny memory budget, every output format read back, `crease edges` with and
//! without sharp flags, and `crease extract --edges --truth` on a synth box.

mod common;

use common::{assert_clean_failure, run, run_ok};
use crease::mesh::sharp_edges::{
    find_sharp_edges_in_ply, write_edges, DegreeCounts, SharpEdgeFinder, SharpEdgeParams,
    SharpGraph,
};
use crease::mesh::{MeshSink, PlyReader};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// A mesh with polygon faces (triangles or quads), vertex classes optional.
struct Mesh {
    pos: Vec<[f32; 3]>,
    class: Vec<u8>,
    faces: Vec<Vec<u32>>,
}

impl Mesh {
    /// The faces fan-split into triangles (as the PLY reader does).
    fn triangles(&self) -> Vec<[u32; 3]> {
        self.faces
            .iter()
            .flat_map(|f| (1..f.len() - 1).map(move |k| [f[0], f[k], f[k + 1]]))
            .collect()
    }
}

/// The surface of the unit cube with each face cut into n×n squares, outward
/// oriented; classes 2 at the corners, 1 on the cube's edges, 0 inside faces.
fn box_mesh(n: u32, quads: bool) -> Mesh {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut mesh = Mesh {
        pos: Vec::new(),
        class: Vec::new(),
        faces: Vec::new(),
    };
    // (base, u, v) with u × v the outward normal.
    let x = [1, 0, 0];
    let y = [0, 1, 0];
    let z = [0, 0, 1];
    let faces = [
        ([0, 0, 0], z, y),
        ([n, 0, 0], y, z),
        ([0, 0, 0], x, z),
        ([0, n, 0], z, x),
        ([0, 0, 0], y, x),
        ([0, 0, n], x, y),
    ];
    for (base, u, v) in faces {
        let mut id = |a: u32, b: u32| {
            let p = [0, 1, 2].map(|d| base[d] + a * u[d] + b * v[d]);
            *ids.entry(p).or_insert_with(|| {
                let on_side = p.iter().filter(|&&c| c == 0 || c == n).count() as u8;
                mesh.pos.push(p.map(|c| c as f32 / n as f32));
                mesh.class.push(on_side.saturating_sub(1));
                mesh.pos.len() as u32 - 1
            })
        };
        let mut quads_here = Vec::new();
        for a in 0..n {
            for b in 0..n {
                quads_here.push([id(a, b), id(a + 1, b), id(a + 1, b + 1), id(a, b + 1)]);
            }
        }
        for q in quads_here {
            if quads {
                mesh.faces.push(q.to_vec());
            } else {
                mesh.faces.push(vec![q[0], q[1], q[2]]);
                mesh.faces.push(vec![q[0], q[2], q[3]]);
            }
        }
    }
    mesh
}

/// The icosahedron subdivided `level` times, projected to the unit sphere.
fn sphere(level: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::new();
        for [a, b, c] in tris {
            let mut m = |i: u32, j: u32| {
                *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    let (p, q) = (pos[i as usize], pos[j as usize]);
                    pos.push([0, 1, 2].map(|d| 0.5 * (p[d] + q[d])));
                    pos.len() as u32 - 1
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    let n = pos.len();
    Mesh {
        pos: pos
            .iter()
            .map(|p| {
                let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                p.map(|c| (c / l) as f32)
            })
            .collect(),
        class: vec![2; n],
        faces: tris.iter().map(|t| t.to_vec()).collect(),
    }
}

/// Writes `m` as binary little-endian PLY (with `sharp` if `flags`).
fn write_ply(path: &Path, m: &Mesh, flags: bool) {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n\
         property float y\nproperty float z\n{}element face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        m.pos.len(),
        if flags { "property uchar sharp\n" } else { "" },
        m.faces.len()
    )
    .into_bytes();
    for (p, c) in m.pos.iter().zip(&m.class) {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if flags {
            out.push(*c);
        }
    }
    for f in &m.faces {
        out.push(f.len() as u8);
        for i in f {
            out.extend_from_slice(&(*i as i32).to_le_bytes());
        }
    }
    std::fs::write(path, out).unwrap();
}

fn params(selective: bool) -> SharpEdgeParams {
    SharpEdgeParams {
        selective,
        ..SharpEdgeParams::default()
    }
}

fn graph_of_ply(path: &Path, p: &SharpEdgeParams) -> SharpGraph {
    let mut r = PlyReader::open(path).unwrap();
    find_sharp_edges_in_ply(&mut r, p).unwrap()
}

/// FINDSHARP through the MeshSink interface (as `extract` tees into it).
fn graph_of_sink(m: &Mesh, p: &SharpEdgeParams) -> SharpGraph {
    let tris = m.triangles();
    let mut f = SharpEdgeFinder::new(p.clone()).unwrap();
    f.begin(m.pos.len() as u64, tris.len() as u64).unwrap();
    for (x, c) in m.pos.iter().zip(&m.class) {
        f.vertex(*x, *c).unwrap();
    }
    for t in tris {
        f.triangle(t).unwrap();
    }
    f.finish().unwrap();
    f.take_graph().unwrap()
}

fn degrees(g: &SharpGraph) -> (u64, u64, u64, u64) {
    let DegreeCounts {
        deg1,
        deg2,
        deg3,
        gt3,
    } = g.degrees();
    (deg1, deg2, deg3, gt3)
}

type Segment = ([u32; 3], [u32; 3]);

/// The graph's edges as unordered pairs of exact positions.
fn segments(pos: &[[f32; 3]], edges: &[[u32; 2]]) -> BTreeSet<Segment> {
    edges
        .iter()
        .map(|e| {
            let a = pos[e[0] as usize].map(f32::to_bits);
            let b = pos[e[1] as usize].map(f32::to_bits);
            (a.min(b), a.max(b))
        })
        .collect()
}

#[test]
fn unit_cube_of_12_triangles_has_12_sharp_edges_and_8_corners() {
    let dir = tempfile::tempdir().unwrap();
    let cube = box_mesh(1, false);
    assert_eq!((cube.pos.len(), cube.faces.len()), (8, 12));
    let mut all_sharp = cube;
    all_sharp.class = vec![2; 8];
    let path = dir.path().join("cube.ply");
    write_ply(&path, &all_sharp, true);
    let g = graph_of_ply(&path, &params(true));
    assert_eq!(g.edges.len(), 12);
    assert_eq!(degrees(&g), (0, 0, 8, 0));
    assert_eq!(g.mesh.edges, 18, "12 cube edges and 6 face diagonals");
    assert_eq!(g.mesh.boundary_edges + g.mesh.non_manifold_edges, 0);
    // The binary agrees and prints the graph as JSON.
    let out = run_ok(&["edges", path.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["edges"], 12);
    assert_eq!(v["selective"], true);
    assert_eq!(v["sharp_angle_deg"], 140.0);
    assert_eq!(v["degree"]["3"], 8);
    assert_eq!(v["degree"]["1"], 0);
}

#[test]
fn finely_tessellated_sphere_has_no_sharp_edges() {
    // The icosahedron itself has dihedral angles of 138.19°: all 30 edges sharp,
    // 12 vertices of degree 5. Subdivided, the sphere is smooth.
    let ico = graph_of_sink(&sphere(0), &params(false));
    assert_eq!(ico.edges.len(), 30);
    assert_eq!(degrees(&ico), (0, 0, 0, 12));
    let fine = sphere(4);
    assert_eq!(fine.faces.len(), 5120);
    for selective in [false, true] {
        let g = graph_of_sink(&fine, &params(selective));
        assert!(g.edges.is_empty(), "{} sharp edges", g.edges.len());
        assert_eq!(g.mesh.edges, 7680);
        assert_eq!(g.mesh.boundary_edges, 0);
    }
}

#[test]
fn selective_findsharp_needs_both_endpoints_flagged() {
    let mut cube = box_mesh(1, false);
    cube.class = vec![0; 8];
    assert!(graph_of_sink(&cube, &params(true)).edges.is_empty());
    assert_eq!(graph_of_sink(&cube, &params(false)).edges.len(), 12);
    // Only the top face's corners flagged: its four edges remain (its diagonal
    // is flat), each top corner now of degree 2.
    cube.class = cube.pos.iter().map(|p| u8::from(p[2] == 1.0)).collect();
    let g = graph_of_sink(&cube, &params(true));
    assert_eq!(g.edges.len(), 4);
    assert_eq!(degrees(&g), (0, 4, 0, 0));
    assert!(g.positions.iter().all(|p| p[2] == 1.0));
    // On the finely cut box the classes of box_mesh (edges 1, corners 2) give
    // exactly the box's 12 edges; without the rule too, as the faces are flat.
    let fine = box_mesh(6, false);
    for selective in [true, false] {
        let g = graph_of_sink(&fine, &params(selective));
        assert_eq!(g.edges.len(), 72);
        assert_eq!(degrees(&g), (0, 60, 8, 0));
    }
}

#[test]
fn a_tiny_memory_budget_partitions_and_spills_but_finds_the_same_graph() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(24, true);
    let path = dir.path().join("quads.ply");
    write_ply(&path, &mesh, true);
    let roomy = graph_of_ply(&path, &params(false));
    assert_eq!(roomy.mesh.partitions, 1);
    assert_eq!(roomy.mesh.spilled_bytes, 0);
    assert!(roomy.mesh.vertices_in_ram);
    let tiny = SharpEdgeParams {
        memory_budget: 4096,
        temp_dir: Some(dir.path().to_path_buf()),
        ..params(false)
    };
    // The PLY holds quads: the header's face count underestimates the
    // triangles by half, so partitions overflow and are split again.
    let small = graph_of_ply(&path, &tiny);
    assert!(small.mesh.partitions > 10, "{:?}", small.mesh);
    assert!(small.mesh.partition_splits > 0, "{:?}", small.mesh);
    assert!(small.mesh.spilled_bytes > 0);
    assert!(!small.mesh.vertices_in_ram);
    let sink = graph_of_sink(&mesh, &tiny);
    for g in [&small, &sink] {
        assert_eq!(g.edges, roomy.edges);
        assert_eq!(g.positions, roomy.positions);
        assert_eq!(g.source_ids, roomy.source_ids);
        assert_eq!(g.mesh.edges, roomy.mesh.edges);
    }
    assert_eq!(roomy.edges.len(), 12 * 24);
    assert_eq!(degrees(&roomy), (0, 12 * 23, 8, 0));
    // The spill files are gone.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// (positions, edges) read back from an edge file of any format.
fn read_edges(path: &Path) -> (Vec<[f32; 3]>, Vec<[u32; 2]>) {
    let ext = path.extension().unwrap().to_str().unwrap();
    let bytes = std::fs::read(path).unwrap();
    if ext == "ply" {
        return read_ply_edges(&bytes);
    }
    if ext == "vtp" {
        // Appended raw binary: parsed as XML, blocks decoded (tests/common/vtp.rs).
        let d = common::vtp::Vtp::parse(&bytes).polydata("Lines");
        assert_eq!(d.cells.len(), d.announced_cells);
        assert!(d.point_data.contains_key("degree") && d.point_data.contains_key("sharp"));
        let edges = d
            .cells
            .iter()
            .map(|c| {
                assert_eq!(c.len(), 2, "two points per line");
                [c[0] as u32, c[1] as u32]
            })
            .collect();
        return (d.points, edges);
    }
    let text = String::from_utf8(bytes).unwrap();
    let nums = |s: &str| -> Vec<f64> {
        s.split_whitespace()
            .map(|w| w.parse::<f64>().unwrap())
            .collect()
    };
    let triples = |v: &[f64]| -> Vec<[f32; 3]> {
        v.chunks_exact(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect()
    };
    let pairs = |v: &[f64], minus: u32| -> Vec<[u32; 2]> {
        v.chunks_exact(2)
            .map(|c| [c[0] as u32 - minus, c[1] as u32 - minus])
            .collect()
    };
    match ext {
        "obj" => {
            let pick = |tag: &str| -> Vec<f64> {
                text.lines()
                    .filter_map(|l| l.strip_prefix(tag))
                    .flat_map(&nums)
                    .collect()
            };
            (triples(&pick("v ")), pairs(&pick("l "), 1))
        }
        "line" => {
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some("LINEC"));
            assert_eq!(lines.next(), Some("1 0 0 1"));
            let counts = nums(lines.next().unwrap());
            let (nv, ne) = (counts[0] as usize, counts[1] as usize);
            let rest: Vec<f64> = lines.flat_map(nums).collect();
            assert_eq!(rest.len(), 3 * nv + 2 * ne);
            (triples(&rest[..3 * nv]), pairs(&rest[3 * nv..], 0))
        }
        "vtk" => {
            let after = |tag: &str| text.split(tag).nth(1).unwrap();
            let pts = after("\nPOINTS ");
            let nv: usize = pts.split_whitespace().next().unwrap().parse().unwrap();
            let coords = nums(
                pts.split_once('\n')
                    .unwrap()
                    .1
                    .split("LINES")
                    .next()
                    .unwrap(),
            );
            assert_eq!(coords.len(), 3 * nv);
            let lines = after("\nLINES ");
            let body = lines.split_once('\n').unwrap().1;
            let body = body.split("POINT_DATA").next().unwrap();
            let cells = nums(body);
            let edges = cells
                .chunks_exact(3)
                .map(|c| {
                    assert_eq!(c[0], 2.0);
                    [c[1] as u32, c[2] as u32]
                })
                .collect();
            (triples(&coords), edges)
        }
        _ => panic!("unexpected extension {ext}"),
    }
}

fn read_ply_edges(bytes: &[u8]) -> (Vec<[f32; 3]>, Vec<[u32; 2]>) {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    let count = |elem: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {elem} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(header.contains("property int vertex1\nproperty int vertex2\n"));
    let (nv, ne) = (count("vertex"), count("edge"));
    let body = &bytes[end..];
    assert_eq!(body.len(), 14 * nv + 8 * ne);
    let f = |o: usize| f32::from_le_bytes(body[o..o + 4].try_into().unwrap());
    let i = |o: usize| u32::from_le_bytes(body[o..o + 4].try_into().unwrap());
    let pos = (0..nv)
        .map(|k| [f(14 * k), f(14 * k + 4), f(14 * k + 8)])
        .collect();
    let e0 = 14 * nv;
    let edges = (0..ne)
        .map(|k| [i(e0 + 8 * k), i(e0 + 8 * k + 4)])
        .collect();
    (pos, edges)
}

#[test]
fn every_edge_format_reads_back_as_the_same_graph() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = box_mesh(3, false);
    // Off-grid coordinates, to check the float round trip of the text formats.
    for p in &mut mesh.pos {
        *p = p.map(|c| c * 0.37 + 1.0e-3);
    }
    let g = graph_of_sink(&mesh, &params(true));
    assert_eq!(g.edges.len(), 36);
    let expected = segments(&g.positions, &g.edges);
    for ext in ["ply", "obj", "vtk", "vtp", "line"] {
        let path = dir.path().join(format!("edges.{ext}"));
        write_edges(&path, &g).unwrap();
        let (pos, edges) = read_edges(&path);
        assert_eq!(pos.len(), g.positions.len(), "{ext}");
        assert_eq!(pos, g.positions, "{ext}");
        assert_eq!(segments(&pos, &edges), expected, "{ext}");
    }
    // The PLY's degree property: corners 3, the rest 2.
    let bytes = std::fs::read(dir.path().join("edges.ply")).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let deg: Vec<u8> = (0..g.positions.len())
        .map(|k| bytes[end + 14 * k + 13])
        .collect();
    assert_eq!(deg.iter().filter(|&&d| d == 3).count(), 8);
    assert_eq!(deg.iter().filter(|&&d| d == 2).count(), 24);
    // An empty graph is written too.
    let empty = graph_of_sink(&sphere(3), &params(true));
    for ext in ["ply", "obj", "vtk", "vtp", "line"] {
        let path = dir.path().join(format!("empty.{ext}"));
        write_edges(&path, &empty).unwrap();
        assert_eq!(read_edges(&path), (Vec::new(), Vec::new()), "{ext}");
    }
}

const ASCII_CUBE: &str = "ply
format ascii 1.0
comment a unit cube from another program: no sharp flags, quads
element vertex 8
property float x
property float y
property float z
element face 6
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
1 1 0
0 1 0
0 0 1
1 0 1
1 1 1
0 1 1
4 0 3 2 1
4 4 5 6 7
4 0 1 5 4
4 2 3 7 6
4 1 2 6 5
4 0 4 7 3
";

#[test]
fn edges_command_falls_back_to_findsharp_without_sharp_flags() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("cube.ply");
    std::fs::write(&ply, ASCII_CUBE).unwrap();
    let line = dir.path().join("cube.line");
    let out = run(&["edges", ply.to_str().unwrap(), "-o", line.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("no 'sharp' vertex property"), "{stderr}");
    assert!(stderr.contains("falling back to FINDSHARP"), "{stderr}");
    assert!(stdout.starts_with("FINDSHARP: 12 sharp edges"), "{stdout}");
    assert!(stdout.contains("degree 3: 8\n"), "{stdout}");
    assert!(stdout.contains("degree 1: 0\n"), "{stdout}");
    let (pos, edges) = read_edges(&line);
    assert_eq!((pos.len(), edges.len()), (8, 12));
    // A steeper threshold than 90° finds nothing; --no-selective says nothing.
    let out = run(&[
        "edges",
        ply.to_str().unwrap(),
        "--sharp-angle",
        "80",
        "--no-selective",
    ]);
    assert!(out.status.success());
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 sharp edges"));
}

#[test]
fn edges_command_refuses_bad_input_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("cube.ply");
    std::fs::write(&ply, ASCII_CUBE).unwrap();
    let not_ply = dir.path().join("x.ply");
    std::fs::write(&not_ply, "OFF\n3 1 0\n").unwrap();
    let out = run(&["edges", not_ply.to_str().unwrap()]);
    assert_clean_failure(&out, 2, &["x.ply", "not a PLY file"]);
    let out = run(&["edges", ply.to_str().unwrap(), "--sharp-angle", "200"]);
    assert_clean_failure(&out, 2, &["--sharp-angle"]);
    let out = run(&["edges", ply.to_str().unwrap(), "-o", "edges.stl"]);
    assert_clean_failure(&out, 2, &["edges.stl", ".line"]);
    let bad_index = ASCII_CUBE.replace("4 0 4 7 3", "4 0 4 7 9");
    std::fs::write(&ply, bad_index).unwrap();
    let out = run(&["edges", ply.to_str().unwrap()]);
    assert_clean_failure(&out, 2, &["cube.ply", "vertex index 9"]);
}

fn report_of(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn extract_edges_with_truth_on_a_synth_box_has_degree_error_0() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (vol, truth, mesh, edges, report) = (
        p("box.nhdr"),
        p("box.json"),
        p("box.ply"),
        p("box-edges.vtk"),
        p("report.json"),
    );
    run_ok(&[
        "synth", "box", "--dims", "48,48,48", "--blur", "0.8", "--truth", &truth, "-o", &vol,
    ]);
    let out = run(&[
        "extract", &vol, "--iso", "15500", "-o", &mesh, "--edges", &edges, "--truth", &truth,
        "--report", &report,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("degree error 0 against the truth"),
        "{stderr}"
    );
    let r = report_of(Path::new(&report));
    let s = &r["sharp_graph"];
    assert_eq!(s["selective"], true);
    assert_eq!(s["sharp_angle_deg"], 140.0);
    assert_eq!(s["degree"]["3"], 8, "{s}");
    assert_eq!(s["degree"]["1"], 0, "{s}");
    assert_eq!(s["degree"]["gt3"], 0, "{s}");
    assert_eq!(s["degree_error"], 0, "{s}");
    assert_eq!(r["mesh"]["non_manifold_edges"], 0);
    let t = &s["truth"];
    assert!(
        t["corner_distance_max_voxels"].as_f64().unwrap() < 0.5,
        "{t}"
    );
    assert!(t["edge_length_share"].as_f64().unwrap() > 0.99, "{t}");
    let (pos, e) = read_edges(Path::new(&edges));
    assert_eq!(Some(e.len() as u64), s["edges"].as_u64());
    assert_eq!(Some(pos.len() as u64), s["vertices"].as_u64());

    // `crease edges` on the written mesh finds the same graph as the tee did.
    let out = run_ok(&["edges", &mesh, "--truth", &truth, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["degree"], s["degree"]);
    assert_eq!(v["edges"], s["edges"]);
    assert_eq!(v["degree_error"], 0);

    // The same mesh without its sharp flags, as another program would write it:
    // FINDSHARP still finds the box (its faces are flat), saying it fell back.
    let mut r = PlyReader::open(&mesh).unwrap();
    let mut m = Mesh {
        pos: Vec::new(),
        class: Vec::new(),
        faces: Vec::new(),
    };
    while let Some(v) = r.next_vertex().unwrap() {
        m.pos.push(v.pos);
        m.class.push(0);
    }
    while let Some(t) = r.next_triangle().unwrap() {
        m.faces.push(t.to_vec());
    }
    let plain = dir.path().join("plain.ply");
    write_ply(&plain, &m, false);
    let out = run(&["edges", plain.to_str().unwrap(), "--truth", &truth]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("falling back to FINDSHARP"), "{stderr}");
    assert!(stdout.contains("FINDSHARP: "), "{stdout}");
    assert!(stdout.contains("degree 3: 8\n"), "{stdout}");
    assert!(stdout.contains("degree error: 0"), "{stdout}");
}

#[test]
fn extract_refuses_a_bad_edges_path_before_working() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    let out = run(&[
        "synth",
        "box",
        "--dims",
        "8,8,8",
        "-o",
        vol.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let mesh = dir.path().join("m.ply");
    let out = run(&[
        "extract",
        vol.to_str().unwrap(),
        "--iso",
        "15500",
        "-o",
        mesh.to_str().unwrap(),
        "--edges",
        "e.stl",
    ]);
    assert_clean_failure(&out, 2, &["e.stl", "sharp-edge format"]);
    assert!(!mesh.exists());
}

/// A box at 45°,45° points four corners along ±y: there RELIABLEGRAD over the
/// whole 5×5×5 box (`--scalar-ball 0`) leaves no gradient in the corner cubes'
/// 8×8×8 subgrids, no cube is classed corner and the three edge chains stop
/// short. Corner completion puts a corner where their lines meet; without it
/// those four corners are missing. The default ball window keeps gradients
/// there, and all eight corners are cubes classed corner.
#[test]
fn corner_completion_finds_the_corners_no_cube_classed() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (vol, truth, mesh, report) = (p("b.nhdr"), p("b.json"), p("b.ply"), p("r.json"));
    let out = run(&[
        "synth", "box", "--dims", "48,48,48", "--rotate", "45,45,0", "--truth", &truth, "-o", &vol,
    ]);
    assert!(out.status.success());
    let extract = |extra: &[&str]| {
        let mut args = vec![
            "extract", &vol, "--iso", "15500", "-o", &mesh, "--truth", &truth, "--report", &report,
        ];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        report_of(Path::new(&report))
    };
    let r = extract(&[]);
    assert_eq!(r["selection"]["completed_corners"], 0, "{}", r["selection"]);
    assert_eq!(r["sharp_graph"]["degree"]["3"], 8, "{}", r["sharp_graph"]);
    assert_eq!(r["sharp_graph"]["degree_error"], 0);
    // The box window as it was, without the plane minimum either.
    let boxed = common::BOX_WINDOW;
    let r = extract(&boxed);
    let s = &r["sharp_graph"];
    assert_eq!(r["selection"]["completed_corners"], 4, "{}", r["selection"]);
    assert_eq!(s["degree"]["3"], 8, "{s}");
    assert_eq!(s["degree_error"], 0, "{s}");
    let t = &s["truth"];
    assert!(
        t["corner_distance_max_voxels"].as_f64().unwrap() < 0.5,
        "{t}"
    );
    let r = extract(&[&boxed[..], &["--no-corner-completion"]].concat());
    assert_eq!(r["selection"]["completed_corners"], 0);
    assert!(r["sharp_graph"]["degree"]["3"].as_u64().unwrap() < 8);
}
