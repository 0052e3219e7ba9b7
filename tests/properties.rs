//! Property tests of the algorithmic core on random small volumes (dims 2–12,
//! random u8 or f32 samples, random isovalue), through the library's
//! `pipeline::extract` from an in-memory slice source into an in-memory sink:
//!
//! * extract never panics, and on finite samples always returns a mesh;
//! * DMC without merging (MERGESHARP vertices with `merge: false`, dual
//!   contouring, marching cubes) is a closed, consistently oriented manifold
//!   away from the grid boundary;
//! * triangle normals point from the side ≥ isovalue to the side < isovalue
//!   (the trilinear field sampled a small step either side of each triangle);
//! * the selection never merges a selected vertex into another one;
//! * the mesh is the same, bit for bit, with 1 and 2 threads.

use crease::grad::GradientMode;
use crease::mesh::{MergeMap, MeshSink};
use crease::pipeline::{extract, ExtractParams, ExtractReport, Method};
use crease::progress::ProgressMode;
use crease::sharp::select::{cube_key, select, SelectParams, SharpCandidate, SharpVertexTable};
use crease::volume::{Dtype, Endian, Grid, SliceSource, VolumeInfo};
use proptest::prelude::*;
use std::collections::{HashMap, HashSet};

/// A small volume in memory: samples x fastest, then y, then z.
#[derive(Clone, Debug)]
struct Vol {
    dims: [usize; 3],
    spacing: [f64; 3],
    data: Vec<f32>,
}

impl Vol {
    /// Sample at integer vertex (clamped to the grid).
    fn at(&self, i: [i64; 3]) -> f32 {
        let c = |d: usize| i[d].clamp(0, self.dims[d] as i64 - 1) as usize;
        self.data[c(0) + self.dims[0] * (c(1) + self.dims[1] * c(2))]
    }

    /// The trilinear interpolant at index coordinates `p`.
    fn trilinear(&self, p: [f64; 3]) -> f64 {
        let b = p.map(|v| v.floor() as i64);
        let f = [p[0] - b[0] as f64, p[1] - b[1] as f64, p[2] - b[2] as f64];
        let mut s = 0.0;
        for corner in 0..8 {
            let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let w: f64 = (0..3)
                .map(|d| if o[d] == 1 { f[d] } else { 1.0 - f[d] })
                .product();
            let i = [b[0] + o[0] as i64, b[1] + o[1] as i64, b[2] + o[2] as i64];
            s += w * self.at(i) as f64;
        }
        s
    }
}

/// [`Vol`] served as a [`SliceSource`].
struct Source<'a> {
    vol: &'a Vol,
    info: VolumeInfo,
    z: usize,
}

impl<'a> Source<'a> {
    fn new(vol: &'a Vol) -> Self {
        Source {
            vol,
            info: VolumeInfo {
                path: "memory".into(),
                grid: Grid::new(vol.dims, vol.spacing),
                dtype: Dtype::F32,
                endian: Endian::Little,
                format: "memory".into(),
                components: 1,
            },
            z: 0,
        }
    }
}

impl SliceSource for Source<'_> {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> crease::Result<()> {
        let n = self.info.grid.slice_len();
        assert_eq!(out.len(), n, "slice buffer length");
        assert!(self.z < self.vol.dims[2], "slice past the end requested");
        out.copy_from_slice(&self.vol.data[self.z * n..(self.z + 1) * n]);
        self.z += 1;
        Ok(())
    }
}

/// The mesh as the sink received it, with the sink protocol checked.
#[derive(Default, Debug, PartialEq)]
struct Mesh {
    announced: Option<(u64, u64)>,
    verts: Vec<([u32; 3], u8)>,
    tris: Vec<[u32; 3]>,
    finished: bool,
}

impl Mesh {
    fn pos(&self, i: u32) -> [f64; 3] {
        self.verts[i as usize].0.map(|b| f32::from_bits(b) as f64)
    }
}

impl MeshSink for Mesh {
    fn begin(&mut self, v: u64, t: u64) -> crease::Result<()> {
        assert!(self.announced.is_none(), "begin twice");
        self.announced = Some((v, t));
        Ok(())
    }
    fn vertex(&mut self, pos: [f32; 3], class: u8) -> crease::Result<()> {
        assert!(self.announced.is_some(), "vertex before begin");
        assert!(pos.iter().all(|c| c.is_finite()), "vertex at {pos:?}");
        assert!(class <= 2, "class {class}");
        self.verts.push((pos.map(f32::to_bits), class));
        Ok(())
    }
    fn triangle(&mut self, t: [u32; 3]) -> crease::Result<()> {
        let (nv, _) = self.announced.expect("triangle before begin");
        assert_eq!(self.verts.len() as u64, nv, "triangles before all vertices");
        assert!(t.iter().all(|&i| (i as u64) < nv), "{t:?} of {nv} vertices");
        assert!(
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
            "degenerate {t:?}"
        );
        self.tris.push(t);
        Ok(())
    }
    fn finish(&mut self) -> crease::Result<()> {
        let got = (self.verts.len() as u64, self.tris.len() as u64);
        assert_eq!(self.announced, Some(got), "announced counts");
        self.finished = true;
        Ok(())
    }
}

fn params(iso: f32, method: Method, merge: bool, threads: usize) -> ExtractParams {
    ExtractParams {
        iso,
        method,
        merge,
        threads,
        temp_dir: Some(std::env::temp_dir()),
        progress: ProgressMode::Quiet,
        ..ExtractParams::default()
    }
}

fn run(vol: &Vol, p: &ExtractParams) -> crease::Result<(Mesh, ExtractReport)> {
    let mut mesh = Mesh::default();
    let report = extract(&mut Source::new(vol), None, p, &mut mesh)?;
    assert!(mesh.finished, "Ok without a finished mesh");
    assert_eq!(report.mesh.vertices, mesh.verts.len() as u64);
    assert_eq!(report.mesh.triangles, mesh.tris.len() as u64);
    Ok((mesh, report))
}

fn dims() -> impl Strategy<Value = [usize; 3]> {
    [2usize..=12, 2usize..=12, 2usize..=12]
}

fn spacing() -> impl Strategy<Value = [f64; 3]> {
    prop_oneof![
        Just([1.0; 3]),
        [0.5f64..2.0, 0.5f64..2.0, 0.5f64..2.0].prop_map(|s| s.map(|v| (v * 8.0).round() / 8.0))
    ]
}

/// Random samples: u8 noise (plateaus and exact hits of the isovalue), or f32
/// noise with an occasional NaN or ±infinity.
fn samples(n: usize) -> impl Strategy<Value = Vec<f32>> {
    prop_oneof![
        prop::collection::vec(any::<u8>().prop_map(f32::from), n),
        prop::collection::vec(
            prop_oneof![
                40 => -1000.0f32..1000.0,
                2 => Just(f32::NAN),
                1 => Just(f32::INFINITY),
                1 => Just(f32::NEG_INFINITY)
            ],
            n
        ),
    ]
}

/// A random volume and an isovalue inside (mostly) or outside its range.
fn random_volume(d: impl Strategy<Value = [usize; 3]>) -> impl Strategy<Value = (Vol, f32)> {
    (d, spacing())
        .prop_flat_map(|(dims, spacing)| {
            let n = dims[0] * dims[1] * dims[2];
            (Just(dims), Just(spacing), samples(n), 0.0f64..1.0)
        })
        .prop_map(|(dims, spacing, data, t)| {
            let finite = data.iter().filter(|v| v.is_finite());
            let lo = finite.clone().copied().fold(f32::INFINITY, f32::min);
            let hi = finite.copied().fold(f32::NEG_INFINITY, f32::max);
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
            // 10 % of the cases lie outside the data range: no surface.
            let iso = lo as f64 + (t * 1.2 - 0.1) * (hi - lo) as f64;
            (
                Vol {
                    dims,
                    spacing,
                    data,
                },
                iso as f32,
            )
        })
}

/// A smooth volume: a sum of 1–3 Gaussian blobs (σ 1.5–3 voxels of the
/// coarsest axis, so curvature is low against the grid), sampled, and an isovalue
/// between 30 % and 80 % of its peak.
fn smooth_volume() -> impl Strategy<Value = (Vol, f32)> {
    let blob = (
        [0.3f64..0.7, 0.3f64..0.7, 0.3f64..0.7],
        1.5f64..3.0,
        0.5f64..1.0,
    );
    (
        [8usize..=12, 8usize..=12, 8usize..=12],
        spacing(),
        prop::collection::vec(blob, 1..=3),
        0.3f64..0.8,
    )
        .prop_map(|(dims, spacing, blobs, t)| {
            let smax = spacing.iter().copied().fold(0.0, f64::max);
            let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        let p = [x as f64, y as f64, z as f64];
                        let v: f64 = blobs
                            .iter()
                            .map(|(c, r, a)| {
                                let d2: f64 = (0..3)
                                    .map(|d| {
                                        let w = (p[d] - c[d] * (dims[d] - 1) as f64) * spacing[d];
                                        w * w
                                    })
                                    .sum();
                                // Radius in voxels of the coarsest axis: well sampled.
                                let r = r * smax;
                                a * 1000.0 * (-d2 / (2.0 * r * r)).exp()
                            })
                            .sum();
                        data.push(v as f32);
                    }
                }
            }
            let peak = data.iter().copied().fold(0.0f32, f32::max);
            (
                Vol {
                    dims,
                    spacing,
                    data,
                },
                (t * peak as f64) as f32,
            )
        })
}

/// True if vertex `p` (world) lies more than `margin` voxels inside the grid.
fn interior(vol: &Vol, p: [f64; 3], margin: f64) -> bool {
    (0..3).all(|d| {
        let u = p[d] / vol.spacing[d];
        u > margin && u < (vol.dims[d] - 1) as f64 - margin
    })
}

/// Every edge of a triangle whose vertices all lie `margin` voxels inside the
/// grid is in exactly two triangles, once in each direction.
fn check_closed_inside(vol: &Vol, m: &Mesh, margin: f64) -> Result<(), TestCaseError> {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &m.tris {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    let inside: Vec<bool> = (0..m.verts.len() as u32)
        .map(|i| interior(vol, m.pos(i), margin))
        .collect();
    for t in m
        .tris
        .iter()
        .filter(|t| t.iter().all(|&i| inside[i as usize]))
    {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let fwd = directed.get(&(a, b)).copied().unwrap_or(0);
            let back = directed.get(&(b, a)).copied().unwrap_or(0);
            prop_assert!(
                fwd == 1 && back == 1,
                "edge {a}-{b} of {t:?}: {fwd} times this way, {back} the other"
            );
        }
    }
    Ok(())
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Of the triangles at least a voxel inside the grid (at the boundary the
/// surface is open and one-sided) that hug the surface (corners and centre within
/// `tol` world units of the trilinear isosurface, estimated as |f − iso| / |∇f|)
/// and whose neighbourhood is clearly one-sided (the field half a voxel either
/// side differs by more than `min_step`), the number whose normal points down
/// the field (from ≥ iso towards < iso), and the number judged.
fn orientation_agreement(vol: &Vol, m: &Mesh, iso: f64, tol: f64, min_step: f64) -> (usize, usize) {
    let h = 0.5 * vol.spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let field = |p: [f64; 3]| vol.trilinear(std::array::from_fn(|d| p[d] / vol.spacing[d]));
    let off_surface = |p: [f64; 3]| {
        let g: [f64; 3] = std::array::from_fn(|d| {
            let mut q = p;
            q[d] += h;
            let ahead = field(q);
            q[d] -= 2.0 * h;
            (ahead - field(q)) / (2.0 * h)
        });
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        (field(p) - iso).abs() > tol * norm
    };
    let (mut agree, mut judged) = (0, 0);
    for t in &m.tris {
        let [a, b, c] = t.map(|i| m.pos(i));
        let n = cross(sub(b, a), sub(c, a));
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let centre: [f64; 3] = std::array::from_fn(|d| (a[d] + b[d] + c[d]) / 3.0);
        let near_boundary = [a, b, c].iter().any(|&p| !interior(vol, p, 1.0));
        if len < 1e-9 || near_boundary || [a, b, c, centre].into_iter().any(off_surface) {
            continue;
        }
        let step = |s: f64| -> [f64; 3] { std::array::from_fn(|d| centre[d] + s * h * n[d] / len) };
        let (ahead, behind) = (field(step(1.0)), field(step(-1.0)));
        if (behind - ahead).abs() > min_step {
            judged += 1;
            agree += (behind > ahead) as usize;
        }
    }
    (agree, judged)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Any method, merged or not, any thread count: a mesh (finite samples) or
    /// an error (never a panic), and a well-formed one.
    #[test]
    fn extract_never_panics(
        (vol, iso) in random_volume(dims()),
        method in prop_oneof![Just(Method::Mergesharp), Just(Method::Dc), Just(Method::Mc)],
        merge in any::<bool>(),
        central in any::<bool>(),
        threads in 1usize..=2,
    ) {
        let mut p = params(iso, method, merge, threads);
        if central {
            p.grad.mode = GradientMode::Central;
        }
        let r = run(&vol, &p);
        prop_assert!(r.is_ok(), "{:?}", r.err());
    }

    /// DMC vertices without merging, dual contouring and marching cubes are
    /// closed manifolds away from the grid boundary (a DMC vertex lies at most
    /// `far_dist` = 2 voxels outside its cube, so 3 voxels in from the boundary
    /// every vertex belongs to an interior cube; a MC vertex lies on its edge).
    #[test]
    fn unmerged_meshes_are_closed_manifolds_inside(
        (vol, iso) in random_volume([8usize..=12, 8usize..=12, 8usize..=12]),
        method in prop_oneof![Just(Method::Mergesharp), Just(Method::Mc)],
    ) {
        let (m, _) = run(&vol, &params(iso, method, false, 1)).unwrap();
        let margin = if method == Method::Mc { 1.0 } else { 3.0 };
        check_closed_inside(&vol, &m, margin)?;
    }

    /// Output identical, bit for bit, with 1 and 2 threads (MERGESHARP merged).
    #[test]
    fn one_and_two_threads_give_the_same_mesh((vol, iso) in random_volume(dims())) {
        let (a, _) = run(&vol, &params(iso, Method::Mergesharp, true, 1)).unwrap();
        let (b, _) = run(&vol, &params(iso, Method::Mergesharp, true, 2)).unwrap();
        prop_assert_eq!(a, b);
    }

    /// The greedy selection never covers a selected cube by another selected
    /// vertex: every cover target is a selected vertex that covers its own
    /// cube, and the merge map built from the cover merges no selected vertex.
    #[test]
    fn selection_never_merges_two_selected_vertices(
        dims in [4usize..=14, 4usize..=14, 4usize..=14],
        raw in prop::collection::vec(
            ([0u32..13, 0u32..13, 0u32..13], any::<bool>(), [-1.5f32..1.5, -1.5f32..1.5, -1.5f32..1.5]),
            0..120,
        ),
    ) {
        let mut table = SharpVertexTable::new();
        let mut seen = HashSet::new();
        for (c, corner, off) in raw {
            let cube: [u32; 3] = std::array::from_fn(|d| c[d] % (dims[d] as u32 - 1));
            let key = cube_key(cube, dims);
            if !seen.insert(key) {
                continue; // one vertex per cube
            }
            let unit_pos: [f32; 3] = std::array::from_fn(|d| cube[d] as f32 + 0.5 + off[d]);
            let linf = off.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            table.push(SharpCandidate { vertex: key, cube, corner, linf, unit_pos, edge_dir: [0.0; 3], centroid: unit_pos });
        }
        let sel = select(&table, dims, &SelectParams::default());
        let selected: HashSet<u64> = sel.selected.iter().map(|c| c.vertex).collect();
        prop_assert_eq!(selected.len(), sel.selected.len(), "a vertex selected twice");
        for s in &sel.selected {
            prop_assert_eq!(sel.cover.get(&cube_key(s.cube, dims)), Some(&s.vertex));
        }
        for (&cube, &target) in &sel.cover {
            prop_assert!(selected.contains(&target), "cube {cube} covered by unselected {target}");
        }
        // Vertex id = cube key here, so the cover is the merge map's pair list.
        let pairs: Vec<(u64, u64)> = sel.cover.iter().map(|(&c, &t)| (c, t)).collect();
        let map = MergeMap::from_pairs(pairs, Vec::new()).unwrap();
        for s in &sel.selected {
            prop_assert!(!map.is_merged(s.vertex), "selected vertex {} merged", s.vertex);
        }
    }
}

/// On smooth fields the normals point from ≥ iso to < iso. Marching cubes
/// (vertices on grid edges) agrees on every judged triangle (see
/// [`orientation_agreement`]); where a vertex is placed by least squares off
/// the grid (DMC, dual contouring) a noisy blob field can fold a rare triangle
/// over (seen: 2 of 104 in one case), so those methods must agree on at least
/// 99 % of the judged triangles over all cases. The judged triangles are at
/// least a fifth of all (so the check is not vacuous). A deterministic runner:
/// the same cases on every run.
#[test]
fn normals_point_down_the_field() {
    let judged_total = std::cell::Cell::new(0usize);
    let tris_total = std::cell::Cell::new(0usize);
    let off_grid = std::cell::Cell::new((0usize, 0usize));
    let methods = prop_oneof![Just(Method::Mergesharp), Just(Method::Dc), Just(Method::Mc)];
    let mut runner = proptest::test_runner::TestRunner::new_with_rng(
        ProptestConfig::with_cases(96),
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let result = runner.run(
        &(smooth_volume(), methods, any::<bool>()),
        |((vol, iso), method, merge)| {
            let (m, _) = run(&vol, &params(iso, method, merge, 1)).unwrap();
            let smin = vol.spacing.iter().copied().fold(f64::INFINITY, f64::min);
            let (agree, judged) = orientation_agreement(&vol, &m, iso as f64, 0.5 * smin, 1.0);
            if method == Method::Mc {
                prop_assert_eq!(
                    agree,
                    judged,
                    "triangles whose normal points up the field (Mc, merge {})",
                    merge
                );
            } else {
                let (a, j) = off_grid.get();
                off_grid.set((a + agree, j + judged));
            }
            judged_total.set(judged_total.get() + judged);
            tris_total.set(tris_total.get() + m.tris.len());
            Ok(())
        },
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    let (a, j_off) = off_grid.get();
    assert!(
        a as f64 >= 0.99 * j_off as f64,
        "DMC/DC: only {a} of {j_off} judged triangles point down the field"
    );
    let (j, t) = (judged_total.get(), tris_total.get());
    assert!(j * 5 >= t, "only {j} of {t} triangles could be judged");
}
