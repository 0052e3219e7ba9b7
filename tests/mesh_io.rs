//! The mesh stage end to end: hand-made chunk stores → finalize (merge map,
//! triangulation, degenerate and duplicate removal) → PLY / OFF / OBJ files →
//! read back. Plus reader errors, temporary-file hygiene and a 2000-slab memory
//! measurement in a child process.

mod common;

use crease::mesh::{
    create_writer, finalize, ChunkStore, FinalStats, MergeMap, PlyReader, PlyVertex, QuadRecord,
    VertexRecord,
};
use crease::Error;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------- helpers

/// The DMC surface of a 3×3×3 grid whose only inside vertex is (1,1,1): one
/// vertex per active cube, at the cube centres (a unit cube [0.5,1.5]³), and one
/// quad per bipolar edge, oriented outwards (from the ≥ iso centre to < iso).
///
/// ```text
///   slab 1 (z=1.5):  6 ── 7        slab 0 (z=0.5):  2 ── 3
///                    │    │                         │    │
///                    4 ── 5                         0 ── 1     (x →, y ↑)
/// ```
fn cube_store(dir: &Path, class: u8) -> ChunkStore {
    let slab = |z: f32| -> Vec<VertexRecord> {
        (0..4)
            .map(|i| VertexRecord {
                pos: [0.5 + (i % 2) as f32, 0.5 + (i / 2) as f32, z],
                class,
            })
            .collect()
    };
    let q = |v: [u64; 4]| QuadRecord { v };
    // Bottom, −x, +x, −y, +y belong to slab 0 (their dual edges lie in slice
    // z=0 or z=1 and reach slab 1); the top to slab 1.
    let slab0 = [
        q([0, 2, 3, 1]),
        q([0, 4, 6, 2]),
        q([1, 3, 7, 5]),
        q([0, 1, 5, 4]),
        q([2, 6, 7, 3]),
    ];
    let mut s = ChunkStore::create(Some(dir)).unwrap();
    s.write_slab(0, &slab(0.5), &slab0).unwrap();
    s.write_slab(1, &slab(1.5), &[q([4, 5, 7, 6])]).unwrap();
    s
}

fn read_ply(path: &Path) -> crease::Result<(Vec<PlyVertex>, Vec<[u32; 3]>)> {
    let mut r = PlyReader::open(path)?;
    let mut vs = Vec::new();
    while let Some(v) = r.next_vertex()? {
        vs.push(v);
    }
    let mut ts = Vec::new();
    while let Some(t) = r.next_triangle()? {
        ts.push(t);
    }
    assert_eq!(vs.len() as u64, r.n_vertices());
    Ok((vs, ts))
}

fn write_mesh(store: &ChunkStore, map: &MergeMap, path: &Path) -> FinalStats {
    let mut sink = create_writer(path).unwrap();
    finalize(store, map, sink.as_mut()).unwrap()
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Every triangle's right-hand normal points away from `centre`.
fn assert_outward(pos: &[[f32; 3]], tris: &[[u32; 3]], centre: [f32; 3]) {
    for t in tris {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let m = [
            (a[0] + b[0] + c[0]) / 3.0,
            (a[1] + b[1] + c[1]) / 3.0,
            (a[2] + b[2] + c[2]) / 3.0,
        ];
        assert!(
            dot(n, sub(m, centre)) > 0.0,
            "triangle {t:?} points inwards"
        );
    }
}

/// Closed and consistently oriented: each directed edge once, with its reverse.
fn assert_closed(tris: &[[u32; 3]]) {
    let mut edges = HashSet::new();
    for t in tris {
        for k in 0..3 {
            assert!(
                edges.insert((t[k], t[(k + 1) % 3])),
                "edge used twice the same way"
            );
        }
    }
    for &(a, b) in &edges {
        assert!(edges.contains(&(b, a)), "boundary edge {a}-{b}");
    }
}

fn positions(vs: &[PlyVertex]) -> Vec<[f32; 3]> {
    vs.iter().map(|v| v.pos).collect()
}

/// Minimal OFF parser for the read-back test.
fn parse_off(path: &Path) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("OFF"));
    let counts: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    let nums = |l: &str| -> Vec<f64> { l.split_whitespace().map(|w| w.parse().unwrap()).collect() };
    let vs = (0..counts[0])
        .map(|_| {
            let n = nums(lines.next().unwrap());
            [n[0] as f32, n[1] as f32, n[2] as f32]
        })
        .collect();
    let ts = (0..counts[1])
        .map(|_| {
            let n = nums(lines.next().unwrap());
            assert_eq!(n[0], 3.0);
            [n[1] as u32, n[2] as u32, n[3] as u32]
        })
        .collect();
    assert_eq!(lines.next(), None);
    (vs, ts)
}

/// Minimal OBJ parser (`v` and 1-based `f` lines).
fn parse_obj(path: &Path) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(path).unwrap();
    let (mut vs, mut ts) = (Vec::new(), Vec::new());
    for l in text.lines() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.first() {
            Some(&"v") => vs.push([1, 2, 3].map(|i| w[i].parse::<f32>().unwrap())),
            Some(&"f") => ts.push([1, 2, 3].map(|i| w[i].parse::<u32>().unwrap() - 1)),
            Some(&"#") | None => {}
            Some(other) => panic!("unexpected OBJ line '{other}'"),
        }
    }
    (vs, ts)
}

fn dir_is_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).unwrap().next().is_none()
}

// ---------------------------------------------------------------- tests

#[test]
fn cube_roundtrips_through_ply() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let store = cube_store(tmp.path(), 2);
    let path = out.path().join("cube.ply");
    let stats = write_mesh(&store, &MergeMap::new(), &path);
    assert_eq!(
        stats,
        FinalStats {
            vertices: 8,
            triangles: 12,
            degenerate_removed: 0,
            duplicate_removed: 0,
            fold_removed: 0,
            cap_flips: 0,
            pockets_closed: 0,
            resplits: 0,
            unpinched: 0,
            orphans_removed: 0,
        }
    );
    let (vs, ts) = read_ply(&path).unwrap();
    assert_eq!(vs.len(), 8);
    assert_eq!(ts.len(), 12);
    assert_eq!(vs[5].pos, [1.5, 0.5, 1.5]);
    assert!(vs.iter().all(|v| v.sharp == 2));
    assert_outward(&positions(&vs), &ts, [1.0; 3]);
    assert_closed(&ts);
    let header = std::fs::read(&path).unwrap();
    let text = String::from_utf8_lossy(&header[..300]);
    assert!(text.starts_with("ply\nformat binary_little_endian 1.0\ncomment written by crease"));
    assert!(text.contains(
        "element vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar sharp\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n"
    ));
    drop(store);
    assert!(
        dir_is_empty(tmp.path()),
        "chunk store and triangle spool removed"
    );
}

#[test]
fn merging_removes_degenerate_triangles_and_reindexes() {
    let tmp = tempfile::tempdir().unwrap();
    let store = cube_store(tmp.path(), 0);
    // Vertex 1 collapses onto vertex 0, which becomes an edge vertex.
    let map = MergeMap::from_pairs(vec![(1, 0)], vec![(0, 1)]).unwrap();
    let path = tmp.path().join("merged.ply");
    let stats = write_mesh(&store, &map, &path);
    // The bottom (0,2,3,1) and −y (0,1,5,4) quads lose one triangle each.
    assert_eq!(stats.vertices, 7);
    assert_eq!(stats.triangles, 10);
    assert_eq!(stats.degenerate_removed, 2);
    assert_eq!(stats.duplicate_removed, 0);
    let (vs, ts) = read_ply(&path).unwrap();
    // Old ids 0,2,3,4,5,6,7 → 0..7: old id k > 1 is now k − 1.
    assert_eq!(vs[0].pos, [0.5, 0.5, 0.5]);
    assert_eq!(vs[0].sharp, 1, "class override applied");
    assert_eq!(vs[1].pos, [0.5, 1.5, 0.5]);
    assert_eq!(vs[6].pos, [1.5, 1.5, 1.5]);
    assert!(vs[1..].iter().all(|v| v.sharp == 0));
    assert!(ts.iter().all(|t| t.iter().all(|&i| i < 7)));
    assert!(ts
        .iter()
        .all(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]));
    assert_closed(&ts);
    assert_outward(&positions(&vs), &ts, [1.1, 1.0, 1.0]);
    // The collapsed bottom face survives as triangle (0,2,3) → output (0,1,2).
    let sets: HashSet<[u32; 3]> = ts
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort();
            s
        })
        .collect();
    assert!(sets.contains(&[0, 1, 2]));
}

/// Quad A = (0,1,2,3) in slab 1 and quad B in slab 2 that lands exactly on A
/// once 4 → 0 and 5 → 3 merge (targets one slab below the merged vertices).
fn two_quads_on_the_same_vertices(b: QuadRecord, path: &std::path::Path) -> FinalStats {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = ChunkStore::create(Some(tmp.path())).unwrap();
    let v = |x: f32, y: f32, z: f32| VertexRecord {
        pos: [x, y, z],
        class: 0,
    };
    s.write_slab(0, &[], &[]).unwrap();
    let a = QuadRecord { v: [0, 1, 2, 3] };
    s.write_slab(
        1,
        &[v(0., 0., 1.), v(1., 0., 1.), v(1., 1., 1.), v(0., 1., 1.)],
        &[a],
    )
    .unwrap();
    s.write_slab(2, &[v(0., 0., 2.), v(0., 1., 2.)], &[b])
        .unwrap();
    let map = MergeMap::from_pairs(vec![(4, 0), (5, 3)], vec![]).unwrap();
    write_mesh(&s, &map, path)
}

#[test]
fn a_same_oriented_twin_quad_is_a_duplicate() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("dup.obj");
    // B = (4,1,2,5) → (0,1,2,3): A again, the same way round.
    let stats = two_quads_on_the_same_vertices(QuadRecord { v: [4, 1, 2, 5] }, &path);
    assert_eq!(stats.vertices, 4);
    assert_eq!(stats.triangles, 2);
    assert_eq!(stats.duplicate_removed, 2);
    assert_eq!(stats.fold_removed, 0);
    let (vs, ts) = parse_obj(&path);
    assert_eq!(vs.len(), 4);
    assert_eq!(
        ts,
        vec![[0, 1, 2], [0, 2, 3]],
        "A kept with its orientation"
    );
}

#[test]
fn an_opposite_twin_quad_is_a_fold_and_both_go() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("fold.obj");
    // B = (2,1,4,5) → (2,1,0,3): A reversed, a zero-area fold.
    let stats = two_quads_on_the_same_vertices(QuadRecord { v: [2, 1, 4, 5] }, &path);
    assert_eq!(stats.triangles, 0);
    assert_eq!(stats.fold_removed, 4);
    assert_eq!(stats.duplicate_removed, 0);
    let (_, ts) = parse_obj(&path);
    assert!(ts.is_empty());
}

#[test]
fn diagonal_rule_follows_the_sharp_vertices() {
    // One long quad; by angles alone diagonal 0–2 wins, but 1 and 3 are sharp.
    let tmp = tempfile::tempdir().unwrap();
    let pos = [[0., 0., 0.], [4., 0., 0.], [3.8, 1., 0.], [0., 1., 0.]];
    let split = |class: [u8; 4]| -> Vec<[u32; 3]> {
        let mut s = ChunkStore::create(Some(tmp.path())).unwrap();
        let vs: Vec<VertexRecord> = (0..4)
            .map(|i| VertexRecord {
                pos: pos[i],
                class: class[i],
            })
            .collect();
        s.write_slab(0, &vs, &[QuadRecord { v: [0, 1, 2, 3] }])
            .unwrap();
        let path = tmp.path().join("diag.ply");
        write_mesh(&s, &MergeMap::new(), &path);
        let (back, ts) = read_ply(&path).unwrap();
        assert_eq!(
            back.iter().map(|v| v.sharp).collect::<Vec<_>>(),
            class.to_vec()
        );
        ts
    };
    assert_eq!(split([0, 0, 0, 0]), vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(split([0, 1, 0, 2]), vec![[0, 1, 3], [1, 2, 3]]);
    assert_eq!(
        split([1, 1, 0, 0]),
        vec![[0, 1, 2], [0, 2, 3]],
        "no sharp diagonal"
    );
}

/// A cap — a sliver (a, b, s) along the sharp edge a–b, its apex s on the
/// feature line — is flipped with the triangle (b, a, x) across a–b, so the
/// feature runs a–s–b, and the smooth apex is written as a sharp-edge vertex.
#[test]
fn a_cap_along_a_sharp_edge_is_flipped_and_its_apex_keeps_its_class() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = ChunkStore::create(Some(tmp.path())).unwrap();
    let v = |pos: [f32; 3], class: u8| VertexRecord { pos, class };
    let (a, b, apex, x) = (0u64, 1, 2, 3);
    let verts = [
        v([0., 0., 0.], 1),
        v([2., 0., 0.], 1),
        v([1., 0.05, 0.], 0),
        v([1., -1., 1.], 0),
    ];
    // Each quad has one collapsed corner: one triangle each, (a,b,s) and (b,a,x).
    let quads = [
        QuadRecord {
            v: [a, b, apex, apex],
        },
        QuadRecord { v: [b, a, x, x] },
    ];
    s.write_slab(0, &verts, &quads).unwrap();
    let path = tmp.path().join("cap.ply");
    let stats = write_mesh(&s, &MergeMap::new(), &path);
    assert_eq!(stats.cap_flips, 1);
    let (back, ts) = read_ply(&path).unwrap();
    assert_eq!(ts, vec![[0, 3, 2], [3, 1, 2]], "(a,x,s) and (x,b,s)");
    // The smooth apex stays smooth: classes are MERGESHARP's, not the repair's.
    assert_eq!(
        back.iter().map(|v| v.sharp).collect::<Vec<_>>(),
        [1, 1, 0, 0]
    );
    // Not a cap when the apex is well off the line: nothing changes.
    let mut s = ChunkStore::create(Some(tmp.path())).unwrap();
    let mut fair = verts;
    fair[2].pos = [1., 0.8, 0.];
    s.write_slab(0, &fair, &quads).unwrap();
    let stats = write_mesh(&s, &MergeMap::new(), &path);
    assert_eq!(stats.cap_flips, 0);
    let (back, ts) = read_ply(&path).unwrap();
    assert_eq!(ts, vec![[0, 1, 2], [1, 0, 3]]);
    assert_eq!(back[2].sharp, 0);
}

/// A pocket — three triangles fanned around a merge target beside its own fan
/// — is replaced by the triangle it stands on; the vertex keeps its fan.
#[test]
fn a_pocket_beside_a_merged_vertex_is_closed_by_its_base() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = ChunkStore::create(Some(tmp.path())).unwrap();
    let v = |x: f32, y: f32, z: f32| VertexRecord {
        pos: [x, y, z],
        class: 0,
    };
    // 0 = the merged vertex; 1..=4 its fan (a square around it); 5, 6, 7 a
    // tent's rim above it; 8 merges into 0.
    let verts = [
        v(0., 0., 0.),
        v(1., 0., 0.),
        v(0., 1., 0.),
        v(-1., 0., 0.),
        v(0., -1., 0.),
        v(2., 2., 1.),
        v(3., 2., 1.),
        v(2., 3., 1.),
        v(0.1, 0.1, 0.),
    ];
    // One collapsed corner per quad: one triangle each.
    let tri = |a: u64, b: u64, c: u64| QuadRecord { v: [a, b, c, c] };
    let quads = [
        tri(0, 1, 2),
        tri(0, 2, 3),
        tri(0, 3, 4),
        tri(0, 4, 1),
        tri(8, 5, 6),
        tri(0, 6, 7),
        tri(0, 7, 5),
    ];
    s.write_slab(0, &verts, &quads).unwrap();
    let map = MergeMap::from_pairs(vec![(8, 0)], vec![]).unwrap();
    let path = tmp.path().join("pocket.obj");
    let stats = write_mesh(&s, &map, &path);
    assert_eq!(stats.pockets_closed, 1);
    let (_, ts) = parse_obj(&path);
    assert_eq!(
        ts,
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [5, 6, 7]]
    );
}

#[test]
fn off_and_obj_match_ply() {
    let tmp = tempfile::tempdir().unwrap();
    let store = cube_store(tmp.path(), 1);
    let map = MergeMap::from_pairs(vec![(7, 6)], vec![]).unwrap();
    let mut results = HashMap::new();
    for ext in ["ply", "off", "OBJ"] {
        let path = tmp.path().join(format!("m.{ext}"));
        let stats = write_mesh(&store, &map, &path);
        let mesh = match ext {
            "ply" => {
                let (vs, ts) = read_ply(&path).unwrap();
                (positions(&vs), ts)
            }
            "off" => parse_off(&path),
            _ => parse_obj(&path),
        };
        assert_eq!(mesh.0.len() as u64, stats.vertices);
        assert_eq!(mesh.1.len() as u64, stats.triangles);
        results.insert(ext, mesh);
    }
    assert_eq!(results["ply"], results["off"]);
    assert_eq!(results["ply"], results["OBJ"]);
}

#[test]
fn unknown_extension_is_a_usage_error() {
    let tmp = tempfile::tempdir().unwrap();
    match create_writer(&tmp.path().join("mesh.xyz")) {
        Err(Error::Usage(msg)) => {
            assert!(
                msg.contains(".ply") && msg.contains(".off") && msg.contains(".obj"),
                "{msg}"
            )
        }
        Err(other) => panic!("expected a usage error, got {other:?}"),
        Ok(_) => panic!("expected a usage error, got a writer"),
    }
    assert!(dir_is_empty(tmp.path()));
}

#[test]
fn truncated_and_garbled_ply_are_input_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let store = cube_store(tmp.path(), 0);
    let good = tmp.path().join("good.ply");
    write_mesh(&store, &MergeMap::new(), &good);
    let bytes = std::fs::read(&good).unwrap();
    let bad = tmp.path().join("bad.ply");
    // Cut inside the header, inside the vertices, inside the last face.
    for cut in [10, 200, bytes.len() - 40, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..cut]).unwrap();
        match read_ply(&bad) {
            Err(Error::Input { path, msg }) => {
                assert_eq!(PathBuf::from(path), bad);
                assert!(!msg.is_empty());
            }
            other => panic!("cut at {cut}: expected an input error, got {other:?}"),
        }
    }
    let mut garbled = bytes.clone();
    garbled[..3].copy_from_slice(b"PLY");
    std::fs::write(&bad, &garbled).unwrap();
    assert!(matches!(read_ply(&bad), Err(Error::Input { .. })));
    let text = String::from_utf8_lossy(&bytes).replacen("element face 12", "element face x", 1);
    std::fs::write(&bad, text.as_bytes()).unwrap();
    match read_ply(&bad) {
        Err(Error::Input { msg, .. }) => assert!(msg.contains("element count"), "{msg}"),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn temp_files_are_removed_and_failed_runs_leave_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let store = cube_store(tmp.path(), 0);
    let chunk_path = store.path().to_path_buf();
    assert!(chunk_path.exists());
    // A merge map naming a vertex the store does not have: finalize fails, and
    // neither the mesh nor its temporary name may remain.
    let map = MergeMap::from_pairs(vec![(99, 0)], vec![]).unwrap();
    let path = out.path().join("never.ply");
    {
        let mut sink = create_writer(&path).unwrap();
        assert!(finalize(&store, &map, sink.as_mut()).is_err());
    }
    assert!(dir_is_empty(out.path()), "no partial mesh");
    // A merge target beyond the final pass's window is refused, not guessed.
    let mut far_store = ChunkStore::create(Some(tmp.path())).unwrap();
    let row = |z: f32| -> Vec<VertexRecord> {
        (0..4)
            .map(|i| VertexRecord {
                pos: [i as f32, 0.0, z],
                class: 0,
            })
            .collect()
    };
    let reach = crease::mesh::finalize::WINDOW_REACH;
    for z in 0..reach + 2 {
        let quads: &[QuadRecord] = if z == 0 {
            &[QuadRecord { v: [0, 1, 5, 4] }]
        } else {
            &[]
        };
        far_store.write_slab(z, &row(z as f32), quads).unwrap();
    }
    let far = MergeMap::from_pairs(vec![(0, 4 * (reach as u64 + 1))], vec![]).unwrap();
    {
        let mut sink = create_writer(&path).unwrap();
        match finalize(&far_store, &far, sink.as_mut()) {
            Err(Error::Other(msg)) => {
                assert!(msg.contains(&format!("outside slabs 0..={reach}")), "{msg}")
            }
            other => panic!("expected a window error, got {other:?}"),
        }
    }
    assert!(dir_is_empty(out.path()), "no partial mesh");
    drop(far_store);
    drop(store);
    assert!(!chunk_path.exists(), "chunk store removed on drop");
    assert!(dir_is_empty(tmp.path()));
}

// ------------------------------------------------- memory, in a child process

const STRIP_SLABS: usize = 2000;
const STRIP_WIDTH: usize = 2001;

/// A synthetic strip surface: slab z holds a row of `STRIP_WIDTH` vertices at
/// height z, and quads to the next row; vertex 0 of every odd slab merges into
/// vertex 1. Returns (stats, ply bytes, merged count, quads).
fn strip_run(dir: &Path) -> (FinalStats, u64, u64, u64) {
    let mut store = ChunkStore::create(Some(dir)).unwrap();
    let w = STRIP_WIDTH as u64;
    let mut verts = Vec::with_capacity(STRIP_WIDTH);
    let mut quads = Vec::with_capacity(STRIP_WIDTH);
    let mut pairs = Vec::new();
    for z in 0..STRIP_SLABS {
        let base = store.total_vertices();
        verts.clear();
        verts.extend((0..STRIP_WIDTH).map(|i| VertexRecord {
            pos: [i as f32, (i as f32 * 0.1).sin(), z as f32],
            class: u8::from(i % 7 == 0),
        }));
        quads.clear();
        if z + 1 < STRIP_SLABS {
            quads.extend((0..w - 1).map(|i| QuadRecord {
                v: [base + i, base + w + i, base + w + i + 1, base + i + 1],
            }));
        }
        if z % 2 == 1 {
            pairs.push((base, base + 1));
        }
        store.write_slab(z, &verts, &quads).unwrap();
    }
    let merged = pairs.len() as u64;
    let map = MergeMap::from_pairs(pairs, vec![]).unwrap();
    let path = dir.join("strip.ply");
    let stats = write_mesh(&store, &map, &path);
    let size = std::fs::metadata(&path).unwrap().len();
    (stats, size, merged, store.total_quads())
}

/// The heavy part, run only inside the child process started by
/// `finalize_memory_is_bounded`.
#[test]
#[ignore = "run by finalize_memory_is_bounded in a child process"]
fn strip_child() {
    let own = tempfile::tempdir().unwrap();
    let dir =
        std::env::var_os("CREASE_MESH_CHILD_DIR").map_or(own.path().to_path_buf(), PathBuf::from);
    let (stats, size, merged, quads) = strip_run(&dir);
    let n_vertices = (STRIP_SLABS * STRIP_WIDTH) as u64 - merged;
    // Each odd-slab merge collapses one quad below and one above (the last
    // slab has no quads above): 2 × 999 + 1 degenerate triangles.
    let degenerate = 2 * merged - 1;
    assert_eq!(stats.vertices, n_vertices);
    assert_eq!(stats.degenerate_removed, degenerate);
    assert_eq!(stats.duplicate_removed, 0);
    assert_eq!(stats.triangles, 2 * quads - degenerate);
    let header = crease::mesh::ply::ply_header(stats.vertices, stats.triangles).len() as u64;
    assert_eq!(size, header + 13 * stats.vertices + 13 * stats.triangles);
    println!(
        "STRIP quads={quads} triangles={} ply_bytes={size}",
        stats.triangles
    );
}

#[test]
fn finalize_memory_is_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "strip_child",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("CREASE_MESH_CHILD_DIR", tmp.path())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = String::new();
    std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut out).unwrap();
    let m = common::wait_measured(&mut child);
    assert_eq!(m.code, 0, "child failed:\n{out}");
    let line = out
        .lines()
        .find_map(|l| l.split_once("STRIP"))
        .map_or("", |p| p.1);
    eprintln!("{line} peak_rss_bytes={}", m.max_rss_bytes);
    // The records alone are 4M quads × 32 B + 4M vertices × 16 B = 192 MB in
    // memory; the pass holds five slabs (~130 kB) plus fixed buffers.
    // Measured: 9.50, 9.56, 9.63 MB peak (the test harness included).
    assert!(
        m.max_rss_bytes < 19 << 20,
        "peak RSS {} bytes: the mesh is being held in memory",
        m.max_rss_bytes
    );
    assert!(dir_is_empty(tmp.path()) || only_strip(tmp.path()));
}

fn only_strip(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .unwrap()
        .all(|e| e.unwrap().file_name() == "strip.ply")
}

#[test]
fn writers_refuse_too_many_vertices_and_wrong_counts() {
    let tmp = tempfile::tempdir().unwrap();
    for ext in ["ply", "off", "obj"] {
        let path = tmp.path().join(format!("big.{ext}"));
        let mut w = create_writer(&path).unwrap();
        match w.begin(1 << 31, 0) {
            Err(Error::Other(msg)) => assert!(msg.contains("2^31-1"), "{msg}"),
            other => panic!("expected the PLY index limit, got {other:?}"),
        }
        drop(w);
        let mut w = create_writer(&path).unwrap();
        w.begin(1, 1).unwrap();
        w.vertex([0.0; 3], 0).unwrap();
        assert!(
            w.triangle([0, 0, 1]).is_err(),
            "index beyond the vertex count"
        );
        assert!(w.finish().is_err(), "a triangle is missing");
        drop(w);
        assert!(dir_is_empty(tmp.path()), "nothing left behind for .{ext}");
    }
}
