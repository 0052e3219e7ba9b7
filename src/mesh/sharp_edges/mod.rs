//! FINDSHARP and SELECTIVEFINDSHARP (paper Section 7) and the degree counts of
//! the sharp-edge graph (paper Section 9, architecture §5), streaming over meshes
//! far larger than memory.
//!
//! In: a triangle mesh as a stream — every vertex (position, MERGESHARP class),
//! then every triangle — either as a [`MeshSink`] (so `crease extract` tees its
//! output into it without reading the file back, see [`TeeSink`]) or from a
//! [`PlyReader`] ([`find_sharp_edges_in_ply`], for `crease edges`).
//! Out: a [`SharpGraph`] — the sharp mesh edges over the vertices they use,
//! re-indexed — with its [`DegreeCounts`] and mesh-wide [`MeshEdgeStats`]
//! (boundary and non-manifold edges); [`write_edges`] writes it as `.ply`,
//! `.obj`, `.vtk`, `.vtp` or the geomview `.line` of the authors' tools.
//! Measuring it against a ground truth (a `crease synth` truth or a triangle
//! mesh, [`TruthMesh`]) is the layer above: `crate::score`.
//!
//! The graph is the paper's: degrees are counted on every sharp edge found.
//! [`SharpEdgeParams::cut_triangles`] / [`SharpGraph::with_triangles_cut`]
//! give a second, non-paper figure with the longest edge of every sharp
//! 3-cycle removed.
//!
//! **Dihedral angle on the mesh** (paper Section 2: the angle ∠(η₁, −η₂) between
//! one patch's normal and the other's reversed): for a mesh edge shared by two
//! triangles with oriented unit normals n₁, n₂ it is 180° − ∠(n₁, n₂), so two
//! coplanar triangles give 180° and the faces of a cube meet at 90°. An edge is
//! sharp if that angle is below the threshold (140° by default, the paper's).
//! Edges of one face (boundary) or of more than two (non-manifold) are never
//! sharp; nor are edges next to a zero-area triangle, whose normal is undefined.
//! Where the two faces are oriented inconsistently (both run the edge the same
//! way, as in a mesh written by a careless program) the second normal is
//! reversed first, as the authors' `findsharp` does implicitly; such edges are
//! counted. SELECTIVEFINDSHARP additionally requires both endpoints to have
//! MERGESHARP class ≥ 1 (the PLY `sharp` property: on a sharp edge or corner).
//!
//! **Memory.** Vertex positions and classes are held in RAM (13 bytes per
//! vertex) when that fits half the budget, else in a memory-mapped temporary
//! file (see `vertices.rs`). The edge table — three half-edges per triangle,
//! keyed by vertex pair — is hash-partitioned into zstd-compressed spill blocks
//! so that one partition fits the budget, and each partition is then sorted
//! and grouped in RAM (see `table.rs`). In SELECTIVEFINDSHARP only half-edges
//! between two sharp vertices carry their normal (8 instead of 20 bytes on disk
//! for the rest). The sharp edges themselves are kept in RAM (8 bytes each,
//! plus 17 bytes per graph vertex): a small fraction of the mesh normally, but
//! FINDSHARP on a noisy mesh may keep most of its edges.

mod frame;
pub(crate) mod table;
mod truth_mesh;
pub(crate) mod vertices;
mod write;

pub use frame::VoxelFrame;
pub use truth_mesh::{MeshData, TruthMesh};
pub use write::{check_edges_path, write_edges, EdgeFormat, EDGE_EXTENSIONS};

use super::{MeshSink, PlyReader, MAX_VERTICES};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::BufRead;
use std::path::PathBuf;
use table::{HalfEdge, HalfEdgeTable, FLAG_FORWARD, FLAG_NORMAL, NORMAL_BYTES, PLAIN_BYTES};
use vertices::{VertexStore, RAM_BYTES_PER_VERTEX};

/// The paper's threshold: mesh edges with a dihedral angle below 140° are sharp.
pub const DEFAULT_SHARP_ANGLE_DEG: f64 = 140.0;
/// Default memory budget of the vertex store and edge table together (256 MiB).
pub const DEFAULT_MEMORY_BUDGET: u64 = 256 << 20;
/// A triangle whose sine of the angle at its first vertex is below this has no
/// usable normal (zero area up to `f32` rounding).
const DEGENERATE_SINE: f64 = 1e-7;

/// How sharp edges are found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SharpEdgeParams {
    /// Mesh edges with a dihedral angle below this (degrees) are sharp.
    pub sharp_angle_deg: f64,
    /// SELECTIVEFINDSHARP: both endpoints must be MERGESHARP-sharp (class ≥ 1).
    pub selective: bool,
    /// Not the paper's: drop the longest edge of every 3-cycle of sharp edges
    /// before the degrees are counted (see [`SharpGraph::with_triangles_cut`]).
    /// Off by default; `crease edges --cut-triangles` turns it on.
    pub cut_triangles: bool,
    /// Bytes of memory for vertices and the edge table (the spill files are
    /// sized from it).
    pub memory_budget: u64,
    /// Where the spill files go (the system temporary directory when `None`).
    #[serde(skip)]
    pub temp_dir: Option<PathBuf>,
    /// Threads for the normals of triangle batches and the edge-table
    /// partitions (the graph is the same for any count).
    #[serde(skip)]
    pub threads: usize,
}

impl Default for SharpEdgeParams {
    fn default() -> Self {
        SharpEdgeParams {
            sharp_angle_deg: DEFAULT_SHARP_ANGLE_DEG,
            selective: true,
            cut_triangles: false,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            temp_dir: None,
            threads: 1,
        }
    }
}

impl SharpEdgeParams {
    /// Checks the angle lies in (0°, 180°] (a usage error otherwise).
    pub fn validate(&self) -> Result<()> {
        let a = self.sharp_angle_deg;
        if !(a.is_finite() && a > 0.0 && a <= 180.0) {
            return Err(Error::Usage(format!(
                "--sharp-angle must be a dihedral angle in degrees above 0 and at most 180 \
                 (180 = flat, 90 = a right-angle edge), got {a}"
            )));
        }
        Ok(())
    }
}

/// Mesh-wide edge counts FINDSHARP measures on the way (architecture §3, §5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MeshEdgeStats {
    /// Vertices of the mesh.
    pub vertices: u64,
    /// Triangles of the mesh (including degenerate ones).
    pub triangles: u64,
    /// Distinct mesh edges.
    pub edges: u64,
    /// Edges of exactly one triangle.
    pub boundary_edges: u64,
    /// Edges of more than two triangles.
    pub non_manifold_edges: u64,
    /// Two-triangle edges whose triangles run it the same way (orientation flips).
    pub inconsistent_edges: u64,
    /// Triangles with a repeated vertex or zero area (no normal).
    pub degenerate_triangles: u64,
    /// Partitions of the edge table (1 = it fitted the budget at once).
    pub partitions: u64,
    /// Oversized partitions split again.
    pub partition_splits: u64,
    /// Bytes the edge table spilled to disk (scratch files, removed at the end).
    pub spilled_bytes: u64,
    /// True if the vertex positions were held in RAM (else memory-mapped).
    pub vertices_in_ram: bool,
}

impl MeshEdgeStats {
    /// Adds the edge counts [`classify_edge`] makes (one partition's).
    fn add_edge_counts(&mut self, o: &MeshEdgeStats) {
        self.edges += o.edges;
        self.boundary_edges += o.boundary_edges;
        self.non_manifold_edges += o.non_manifold_edges;
        self.inconsistent_edges += o.inconsistent_edges;
    }
}

/// Degree counts of a sharp-edge graph (paper Section 9, Tables 4 and 5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DegreeCounts {
    /// Vertices with one sharp edge (a perfect reconstruction of a closed solid has none).
    #[serde(rename = "1")]
    pub deg1: u64,
    /// Vertices with two (the inside of sharp curves).
    #[serde(rename = "2")]
    pub deg2: u64,
    /// Vertices with three (corners where three sharp edges meet).
    #[serde(rename = "3")]
    pub deg3: u64,
    /// Vertices with more than three.
    #[serde(rename = "gt3")]
    pub gt3: u64,
}

impl DegreeCounts {
    /// Counts the degrees of a list of vertex degrees (0 is not counted).
    pub fn from_degrees(degrees: &[u32]) -> Self {
        let mut c = DegreeCounts::default();
        for &d in degrees {
            match d {
                0 => {}
                1 => c.deg1 += 1,
                2 => c.deg2 += 1,
                3 => c.deg3 += 1,
                _ => c.gt3 += 1,
            }
        }
        c
    }
}

/// The sharp-edge graph: the sharp mesh edges over the vertices they use.
#[derive(Clone, Debug, PartialEq)]
pub struct SharpGraph {
    /// The dihedral-angle threshold used (degrees).
    pub sharp_angle_deg: f64,
    /// True for SELECTIVEFINDSHARP.
    pub selective: bool,
    /// True if the longest edge of every sharp 3-cycle was cut (not the paper's).
    pub cut_triangles: bool,
    /// Positions of the graph's vertices (world units).
    pub positions: Vec<[f32; 3]>,
    /// Their MERGESHARP classes (the PLY `sharp` values; 0 without flags).
    pub classes: Vec<u8>,
    /// Their ids in the mesh, increasing.
    pub source_ids: Vec<u32>,
    /// Sharp edges as pairs of graph vertex indices, lower first, sorted.
    pub edges: Vec<[u32; 2]>,
    /// Mesh-wide counts.
    pub mesh: MeshEdgeStats,
}

impl SharpGraph {
    /// Number of sharp edges at each graph vertex.
    pub fn vertex_degrees(&self) -> Vec<u32> {
        let mut d = vec![0u32; self.positions.len()];
        for e in &self.edges {
            for &v in e {
                if let Some(x) = d.get_mut(v as usize) {
                    *x += 1;
                }
            }
        }
        d
    }

    /// The degree counts (vertices of degree 1, 2, 3, > 3).
    pub fn degrees(&self) -> DegreeCounts {
        DegreeCounts::from_degrees(&self.vertex_degrees())
    }

    /// The same graph with the longest edge of every 3-cycle of sharp edges
    /// removed (not the paper's SELECTIVEFINDSHARP, which counts degrees on the
    /// plain graph; kept as a second figure, `--cut-triangles`).
    pub fn with_triangles_cut(&self) -> SharpGraph {
        let mut g = self.clone();
        cut_triangle_shortcuts(&mut g.edges, &g.positions);
        g.cut_triangles = true;
        g
    }
}

/// FINDSHARP / SELECTIVEFINDSHARP over a vertex-then-triangle stream.
///
/// Use it as a [`MeshSink`] (exact counts in `begin`, the graph is built by
/// `finish` and taken with [`take_graph`](Self::take_graph)), or drive it
/// directly with [`start`](Self::start), [`add_vertex`](Self::add_vertex),
/// [`add_triangle`](Self::add_triangle) and [`finish_graph`](Self::finish_graph)
/// when the triangle count is only estimated.
pub struct SharpEdgeFinder {
    params: SharpEdgeParams,
    vertices: Option<VertexStore>,
    table: Option<HalfEdgeTable>,
    n_vertices: u64,
    announced_triangles: Option<u64>,
    stats: MeshEdgeStats,
    graph: Option<SharpGraph>,
    finished: bool,
}

impl SharpEdgeFinder {
    /// A finder with validated `params`.
    pub fn new(params: SharpEdgeParams) -> Result<Self> {
        params.validate()?;
        Ok(SharpEdgeFinder {
            params,
            vertices: None,
            table: None,
            n_vertices: 0,
            announced_triangles: None,
            stats: MeshEdgeStats::default(),
            graph: None,
            finished: false,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &SharpEdgeParams {
        &self.params
    }

    /// Starts a mesh of exactly `n_vertices` vertices and about
    /// `expected_triangles` triangles (sizes the vertex store and the partitions).
    pub fn start(&mut self, n_vertices: u64, expected_triangles: u64) -> Result<()> {
        if self.vertices.is_some() || self.finished {
            return Err(Error::Other("FINDSHARP: mesh started twice".into()));
        }
        if n_vertices > MAX_VERTICES {
            return Err(super::too_many_vertices(n_vertices));
        }
        let budget = self.params.memory_budget;
        let store = VertexStore::new(n_vertices, budget / 2, self.params.temp_dir.as_deref())?;
        let table_budget = if store.in_ram() {
            budget - n_vertices * RAM_BYTES_PER_VERTEX
        } else {
            budget
        };
        self.stats.vertices_in_ram = store.in_ram();
        // SELECTIVEFINDSHARP gives a normal only to edges between two sharp
        // vertices, a small minority.
        let per_half_edge = if self.params.selective {
            PLAIN_BYTES
        } else {
            NORMAL_BYTES
        };
        self.table = Some(HalfEdgeTable::new(
            expected_triangles.saturating_mul(3 * per_half_edge),
            table_budget,
            self.params.temp_dir.as_deref(),
            self.params.threads,
        ));
        self.vertices = Some(store);
        self.n_vertices = n_vertices;
        Ok(())
    }

    /// Adds the next vertex (ids 0, 1, 2, ... in call order).
    pub fn add_vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        let n = self.n_vertices;
        let store = self.vertices.as_mut().ok_or_else(not_started)?;
        if store.len() >= n {
            return Err(Error::Other(format!(
                "FINDSHARP: more than the announced {n} vertices"
            )));
        }
        store.push(pos, class)
    }

    /// Adds the next triangle (vertex ids of the mesh).
    pub fn add_triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let store = self.vertices.as_mut().ok_or_else(not_started)?;
        store.seal()?;
        let prepared = prepare_triangle(store, t, self.params.selective);
        self.apply(prepared)
    }

    /// Adds the next triangles, in order: the same as [`Self::add_triangle`]
    /// on each, with their normals and half-edges computed on the finder's
    /// threads (only the table pushes stay serial).
    pub fn add_triangles(&mut self, ts: &[[u32; 3]]) -> Result<()> {
        let threads = self.params.threads.max(1);
        if threads == 1 || ts.len() < 2 * PARALLEL_TRIANGLES {
            return ts.iter().try_for_each(|&t| self.add_triangle(t));
        }
        let store = self.vertices.as_mut().ok_or_else(not_started)?;
        store.seal()?;
        let store = &*store;
        let selective = self.params.selective;
        let chunk = ts.len().div_ceil(threads).max(PARALLEL_TRIANGLES);
        let prepared = crate::workers::run_parts(ts.chunks(chunk).collect(), |part| {
            part.iter()
                .map(|&t| prepare_triangle(store, t, selective))
                .collect::<Vec<_>>()
        });
        prepared
            .into_iter()
            .flatten()
            .try_for_each(|p| self.apply(p))
    }

    /// Counts a prepared triangle and files its half-edges.
    fn apply(&mut self, p: PreparedTriangle) -> Result<()> {
        let table = self.table.as_mut().ok_or_else(not_started)?;
        let index = self.stats.triangles;
        self.stats.triangles += 1;
        match p {
            PreparedTriangle::Missing(i) => {
                let n = self.vertices.as_ref().map_or(0, VertexStore::len);
                Err(Error::Other(format!(
                    "FINDSHARP: triangle {index} refers to vertex {i}, but the mesh has {n} vertices"
                )))
            }
            PreparedTriangle::Repeated => {
                self.stats.degenerate_triangles += 1;
                Ok(())
            }
            PreparedTriangle::Edges { half, normal } => {
                if !normal {
                    self.stats.degenerate_triangles += 1;
                }
                half.into_iter().try_for_each(|h| table.push(h))
            }
        }
    }

    /// Ends the mesh: groups the edge table, keeps the sharp edges and builds
    /// the graph. Can be called once.
    pub fn finish_graph(&mut self) -> Result<SharpGraph> {
        if self.finished {
            return Err(Error::Other("FINDSHARP: mesh finished twice".into()));
        }
        let mut store = self.vertices.take().ok_or_else(not_started)?;
        let table = self.table.take().ok_or_else(not_started)?;
        self.finished = true;
        store.seal()?;
        if store.len() != self.n_vertices {
            return Err(Error::Other(format!(
                "FINDSHARP: {} of the announced {} vertices arrived",
                store.len(),
                self.n_vertices
            )));
        }
        self.stats.vertices = store.len();
        let limit = self.params.sharp_angle_deg;
        let (parts, t) = table.process_parallel(
            || (MeshEdgeStats::default(), Vec::new()),
            |(stats, sharp), g| classify_edge(g, limit, stats, sharp),
        )?;
        let mut sharp = Vec::new();
        for (s, edges) in parts {
            self.stats.add_edge_counts(&s);
            sharp.extend(edges);
        }
        self.stats.partitions = t.partitions;
        self.stats.partition_splits = t.splits;
        self.stats.spilled_bytes = t.spilled_bytes;
        sharp.sort_unstable();
        build_graph(&store, sharp, &self.params, self.stats)
    }

    /// The graph built by [`MeshSink::finish`], once.
    pub fn take_graph(&mut self) -> Option<SharpGraph> {
        self.graph.take()
    }
}

/// Triangles below which a batch is not worth the finder's threads.
const PARALLEL_TRIANGLES: usize = 1024;

/// One triangle, ready for the edge table.
enum PreparedTriangle {
    /// A corner names a vertex the mesh does not have.
    Missing(u32),
    /// A repeated vertex: degenerate, no edges.
    Repeated,
    /// Its three half-edges; `normal`: the face has one (non-zero area).
    Edges { half: [HalfEdge; 3], normal: bool },
}

/// The half-edges of triangle `t` (a pure function of the sealed vertex
/// store, so any thread may compute it). In SELECTIVEFINDSHARP only edges
/// between two sharp vertices carry the face normal.
fn prepare_triangle(store: &VertexStore, t: [u32; 3], selective: bool) -> PreparedTriangle {
    let mut corner = [([0f32; 3], 0u8); 3];
    for (c, &i) in corner.iter_mut().zip(&t) {
        match store.get(i) {
            Some(v) => *c = v,
            None => return PreparedTriangle::Missing(i),
        }
    }
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return PreparedTriangle::Repeated;
    }
    let normal = face_normal([corner[0].0, corner[1].0, corner[2].0]);
    let half = std::array::from_fn(|k| {
        let (a, b) = (t[k], t[(k + 1) % 3]);
        let sharp_ends = corner[k].1 >= 1 && corner[(k + 1) % 3].1 >= 1;
        let candidate = normal.is_some() && (!selective || sharp_ends);
        let (lo, hi) = (a.min(b), a.max(b));
        let mut flags = if a < b { FLAG_FORWARD } else { 0 };
        if candidate {
            flags |= FLAG_NORMAL;
        }
        HalfEdge {
            key: (u64::from(lo) << 32) | u64::from(hi),
            normal: normal.unwrap_or([0.0; 3]),
            flags,
        }
    });
    PreparedTriangle::Edges {
        half,
        normal: normal.is_some(),
    }
}

fn not_started() -> Error {
    Error::Other("FINDSHARP: vertices or triangles before the mesh was started".into())
}

impl MeshSink for SharpEdgeFinder {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.start(n_vertices, n_triangles)?;
        self.announced_triangles = Some(n_triangles);
        Ok(())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.add_vertex(pos, class)
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        if Some(self.stats.triangles) >= self.announced_triangles {
            return Err(Error::Other(
                "FINDSHARP: more triangles than announced".into(),
            ));
        }
        self.add_triangle(t)
    }

    fn finish(&mut self) -> Result<()> {
        if let Some(n) = self.announced_triangles {
            if self.stats.triangles != n {
                return Err(Error::Other(format!(
                    "FINDSHARP: {} of the announced {n} triangles arrived",
                    self.stats.triangles
                )));
            }
        }
        self.graph = Some(self.finish_graph()?);
        Ok(())
    }
}

impl SharpEdgeFinder {
    /// [`MeshSink::triangle`] for a batch: the announced count is checked
    /// first, then the batch goes through [`Self::add_triangles`].
    fn triangles(&mut self, ts: &[[u32; 3]]) -> Result<()> {
        let after = self.stats.triangles + ts.len() as u64;
        if self.announced_triangles.is_some_and(|n| after > n) {
            // The error comes at the first triangle too many, as one by one.
            return ts.iter().try_for_each(|&t| self.triangle(t));
        }
        self.add_triangles(ts)
    }
}

/// FINDSHARP / SELECTIVEFINDSHARP on a PLY file read as a stream (`crease
/// edges`). `params.selective` is used as given: without a `sharp` property all
/// classes read as 0, so the caller should choose FINDSHARP then.
pub fn find_sharp_edges_in_ply<R: BufRead>(
    reader: &mut PlyReader<R>,
    params: &SharpEdgeParams,
) -> Result<SharpGraph> {
    find_sharp_edges_in_ply_with(reader, params, None)
}

/// [`find_sharp_edges_in_ply`], also passing every vertex and triangle to
/// `also` (a `score::SurfaceScorer`, say) in the same single read. The triangle
/// count `also` is told in `begin` is the PLY's face count (a polygon face is
/// several triangles).
pub fn find_sharp_edges_in_ply_with<R: BufRead>(
    reader: &mut PlyReader<R>,
    params: &SharpEdgeParams,
    mut also: Option<&mut dyn MeshSink>,
) -> Result<SharpGraph> {
    let mut f = SharpEdgeFinder::new(params.clone())?;
    f.start(reader.n_vertices(), reader.n_faces())?;
    if let Some(a) = also.as_mut() {
        a.begin(reader.n_vertices(), reader.n_faces())?;
    }
    while let Some(v) = reader.next_vertex()? {
        f.add_vertex(v.pos, v.sharp)?;
        if let Some(a) = also.as_mut() {
            a.vertex(v.pos, v.sharp)?;
        }
    }
    let mut batch = Vec::with_capacity(BATCH_ITEMS);
    while let Some(t) = reader.next_triangle()? {
        if let Some(a) = also.as_mut() {
            a.triangle(t)?;
        }
        batch.push(t);
        if batch.len() == BATCH_ITEMS {
            f.add_triangles(&batch)?;
            batch.clear();
        }
    }
    f.add_triangles(&batch)?;
    if let Some(a) = also.as_mut() {
        a.finish()?;
    }
    f.finish_graph()
}

/// Passes a mesh to two sinks: the real writer, and FINDSHARP (directly, or a
/// [`BackgroundFinder`]).
pub struct TeeSink<'a> {
    mesh: &'a mut dyn MeshSink,
    edges: &'a mut dyn MeshSink,
}

impl<'a> TeeSink<'a> {
    /// Tees into `mesh` (committed first on finish) and `edges`.
    pub fn new(mesh: &'a mut dyn MeshSink, edges: &'a mut dyn MeshSink) -> Self {
        TeeSink { mesh, edges }
    }
}

impl MeshSink for TeeSink<'_> {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.mesh.begin(n_vertices, n_triangles)?;
        self.edges.begin(n_vertices, n_triangles)
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.mesh.vertex(pos, class)?;
        self.edges.vertex(pos, class)
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.mesh.triangle(t)?;
        self.edges.triangle(t)
    }

    fn finish(&mut self) -> Result<()> {
        self.mesh.finish()?;
        self.edges.finish()
    }
}

/// What the feeding thread sends to a [`BackgroundFinder`]'s thread.
enum FinderBatch {
    Begin(u64, u64),
    Vertices(Vec<([f32; 3], u8)>),
    Triangles(Vec<[u32; 3]>),
    Finish,
}

/// Items per batch sent to the background thread (about 200 kB).
const BATCH_ITEMS: usize = 16 << 10;
/// Batches in flight: the channel is bounded, so memory is too.
const BATCHES_IN_FLIGHT: usize = 4;

/// A [`SharpEdgeFinder`] on a thread of its own, fed in batches through a
/// bounded channel: FINDSHARP's normals and edge table then fill while the
/// caller writes the mesh (in `crease extract` the final pass is otherwise one
/// thread doing both). The same calls in the same order as the finder itself,
/// so the graph is the same.
pub struct BackgroundFinder {
    tx: Option<crossbeam_channel::Sender<FinderBatch>>,
    worker: Option<std::thread::JoinHandle<Result<SharpEdgeFinder>>>,
    vertices: Vec<([f32; 3], u8)>,
    triangles: Vec<[u32; 3]>,
    done: Option<SharpEdgeFinder>,
}

impl BackgroundFinder {
    /// Moves `finder` to a new thread.
    pub fn spawn(mut finder: SharpEdgeFinder) -> Result<Self> {
        let (tx, rx) = crossbeam_channel::bounded::<FinderBatch>(BATCHES_IN_FLIGHT);
        let worker = std::thread::Builder::new()
            .name("crease-findsharp".into())
            .spawn(move || -> Result<SharpEdgeFinder> {
                for batch in rx {
                    match batch {
                        FinderBatch::Begin(v, t) => finder.begin(v, t)?,
                        FinderBatch::Vertices(vs) => {
                            for (p, c) in vs {
                                finder.vertex(p, c)?;
                            }
                        }
                        FinderBatch::Triangles(ts) => finder.triangles(&ts)?,
                        FinderBatch::Finish => finder.finish()?,
                    }
                }
                Ok(finder)
            })
            .map_err(|e| Error::Other(format!("cannot start the FINDSHARP thread: {e}")))?;
        Ok(BackgroundFinder {
            tx: Some(tx),
            worker: Some(worker),
            vertices: Vec::new(),
            triangles: Vec::new(),
            done: None,
        })
    }

    /// The graph, once [`MeshSink::finish`] has succeeded.
    pub fn take_graph(&mut self) -> Option<SharpGraph> {
        self.done.as_mut().and_then(SharpEdgeFinder::take_graph)
    }

    /// Sends one batch; if the thread has stopped, its error.
    fn send(&mut self, batch: FinderBatch) -> Result<()> {
        let sent = self.tx.as_ref().map(|tx| tx.send(batch).is_ok());
        if sent == Some(true) {
            return Ok(());
        }
        // The thread ended early: it failed; report why.
        self.join().map(|_| ())?;
        Err(Error::Other("FINDSHARP thread stopped".into()))
    }

    fn flush(&mut self) -> Result<()> {
        if !self.vertices.is_empty() {
            let vs = std::mem::take(&mut self.vertices);
            self.send(FinderBatch::Vertices(vs))?;
        }
        if !self.triangles.is_empty() {
            let ts = std::mem::take(&mut self.triangles);
            self.send(FinderBatch::Triangles(ts))?;
        }
        Ok(())
    }

    /// Closes the channel and waits for the thread.
    fn join(&mut self) -> Result<SharpEdgeFinder> {
        self.tx = None;
        let worker = self.worker.take().ok_or_else(not_started)?;
        worker
            .join()
            .map_err(|_| Error::Other("the FINDSHARP thread panicked".into()))?
    }
}

impl MeshSink for BackgroundFinder {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.send(FinderBatch::Begin(n_vertices, n_triangles))
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.vertices.push((pos, class));
        if self.vertices.len() >= BATCH_ITEMS {
            self.flush()?;
        }
        Ok(())
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        if !self.vertices.is_empty() {
            self.flush()?;
        }
        self.triangles.push(t);
        if self.triangles.len() >= BATCH_ITEMS {
            self.flush()?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.flush()?;
        self.send(FinderBatch::Finish)?;
        self.done = Some(self.join()?);
        Ok(())
    }
}

/// Unit normal of a triangle (right-hand rule), `None` if it has no area.
pub(crate) fn face_normal(p: [[f32; 3]; 3]) -> Option<[f32; 3]> {
    let d = |a: [f32; 3], b: [f32; 3]| {
        [
            f64::from(b[0]) - f64::from(a[0]),
            f64::from(b[1]) - f64::from(a[1]),
            f64::from(b[2]) - f64::from(a[2]),
        ]
    };
    let (u, v) = (d(p[0], p[1]), d(p[0], p[2]));
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let len = norm(n);
    // NaN compares as unordered: such a triangle has no usable normal either.
    let least = DEGENERATE_SINE * norm(u) * norm(v);
    if len.partial_cmp(&least) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    Some(n.map(|c| (c / len) as f32))
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The dihedral angle (degrees) of an edge between two faces with unit normals
/// `n1`, `n2`: 180° − ∠(n₁, ±n₂), the sign making the faces consistently
/// oriented (paper Section 2's ∠(η₁, −η₂)).
pub fn dihedral_angle_deg(n1: [f32; 3], n2: [f32; 3], consistent: bool) -> f64 {
    let dot: f64 = (0..3).map(|k| f64::from(n1[k]) * f64::from(n2[k])).sum();
    let dot = if consistent { dot } else { -dot };
    180.0 - dot.clamp(-1.0, 1.0).acos().to_degrees()
}

/// FINDSHARP, paper Section 7, on one mesh edge: all its half-edges in `g`.
/// Counts the edge and pushes it to `sharp` if its dihedral angle is below
/// `limit_deg` (with SELECTIVEFINDSHARP's endpoint rule already folded into the
/// half-edges' normal flags).
fn classify_edge(
    g: &[HalfEdge],
    limit_deg: f64,
    stats: &mut MeshEdgeStats,
    sharp: &mut Vec<[u32; 2]>,
) {
    stats.edges += 1;
    let (a, b) = match g {
        [_] => {
            stats.boundary_edges += 1;
            return;
        }
        [a, b] => (a, b),
        _ => {
            stats.non_manifold_edges += 1;
            return;
        }
    };
    let consistent = (a.flags & FLAG_FORWARD) != (b.flags & FLAG_FORWARD);
    if !consistent {
        stats.inconsistent_edges += 1;
    }
    if a.flags & b.flags & FLAG_NORMAL == 0 {
        return;
    }
    if dihedral_angle_deg(a.normal, b.normal, consistent) < limit_deg {
        sharp.push(a.ends());
    }
}

/// Removes, from every triangle of sharp edges (three graph vertices pairwise
/// joined), its longest edge; `edges` stay sorted.
///
/// A feature curve visits its vertices in order and never closes a triangle:
/// MERGESHARP puts a selected vertex about every two voxels along an edge,
/// so a triangular face bounded by three single mesh edges would be a feature
/// below the scan's resolution. Where three sharp vertices do form a mesh
/// triangle, as where a corner's merged triangles fan across it or two
/// selected vertices of one edge sit side by side, two of its edges follow the
/// feature and the longest one cuts across it: kept, it turns two degree-2
/// vertices into false corners. All triangles are found first and their
/// longest edges removed together, so the result does not depend on order.
fn cut_triangle_shortcuts(edges: &mut Vec<[u32; 2]>, positions: &[[f32; 3]]) {
    let n = positions.len();
    // Adjacency in compressed rows, neighbours ascending (edges are sorted).
    let mut start = vec![0usize; n + 1];
    for e in edges.iter() {
        start[e[0] as usize + 1] += 1;
        start[e[1] as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; start[n]];
    for e in edges.iter() {
        for (a, b) in [(e[0], e[1]), (e[1], e[0])] {
            adj[fill[a as usize]] = b;
            fill[a as usize] += 1;
        }
    }
    for i in 0..n {
        adj[start[i]..start[i + 1]].sort_unstable();
    }
    let nbrs = |v: u32| &adj[start[v as usize]..start[v as usize + 1]];
    let len2 = |a: u32, b: u32| {
        let (p, q) = (positions[a as usize], positions[b as usize]);
        (0..3)
            .map(|k| (p[k] as f64 - q[k] as f64).powi(2))
            .sum::<f64>()
    };
    let mut cut: Vec<[u32; 2]> = Vec::new();
    for &[a, b] in edges.iter() {
        // Each triangle once: a < b < c.
        for &c in nbrs(b).iter().filter(|&&c| c > b) {
            if nbrs(a).binary_search(&c).is_err() {
                continue;
            }
            let longest = [[a, b], [b, c], [a, c]]
                .into_iter()
                .max_by(|x, y| len2(x[0], x[1]).total_cmp(&len2(y[0], y[1])).then(y.cmp(x)))
                .unwrap_or([a, b]);
            cut.push(longest);
        }
    }
    if cut.is_empty() {
        return;
    }
    cut.sort_unstable();
    cut.dedup();
    edges.retain(|e| cut.binary_search(e).is_err());
}

/// The graph over the endpoints of `sharp` (sorted mesh-id pairs).
fn build_graph(
    store: &VertexStore,
    sharp: Vec<[u32; 2]>,
    params: &SharpEdgeParams,
    mesh: MeshEdgeStats,
) -> Result<SharpGraph> {
    let mut ids: Vec<u32> = sharp.iter().flatten().copied().collect();
    ids.sort_unstable();
    ids.dedup();
    let mut positions = Vec::with_capacity(ids.len());
    let mut classes = Vec::with_capacity(ids.len());
    for &i in &ids {
        let (p, c) = store
            .get(i)
            .ok_or_else(|| Error::Other(format!("FINDSHARP: lost vertex {i}")))?;
        positions.push(p);
        classes.push(c);
    }
    // Re-index in place: the sharp edges may be many on a noisy mesh.
    let mut edges = sharp;
    for e in &mut edges {
        for v in e.iter_mut() {
            *v = ids.binary_search(v).map(|k| k as u32).unwrap_or(0);
        }
    }
    let mut g = SharpGraph {
        sharp_angle_deg: params.sharp_angle_deg,
        selective: params.selective,
        cut_triangles: params.cut_triangles,
        positions,
        classes,
        source_ids: ids,
        edges,
        mesh,
    };
    merge_coincident(&mut g);
    if params.cut_triangles {
        cut_triangle_shortcuts(&mut g.edges, &g.positions);
    }
    Ok(g)
}

/// Makes graph vertices at one position (bit for bit) one vertex: the copies
/// that unpinching gives a second sheet (`mesh::unpinch`) stand where their
/// source stands, and the feature through them is one line, not two. The
/// first vertex (lowest mesh id) stays; edges are renamed, and those that
/// became loops or repeats dropped.
fn merge_coincident(g: &mut SharpGraph) {
    let mut first: HashMap<[u32; 3], u32> = HashMap::new();
    let mut to: Vec<u32> = Vec::with_capacity(g.positions.len());
    for (k, p) in g.positions.iter().enumerate() {
        let key = p.map(f32::to_bits);
        to.push(*first.entry(key).or_insert(k as u32));
    }
    if first.len() == g.positions.len() {
        return;
    }
    let kept: Vec<usize> = (0..to.len()).filter(|&k| to[k] == k as u32).collect();
    let mut rank = vec![0u32; to.len()];
    for (r, &k) in kept.iter().enumerate() {
        rank[k] = r as u32;
    }
    let new_of = |k: u32| rank[to[k as usize] as usize];
    g.edges = g
        .edges
        .iter()
        .filter_map(|e| {
            let (a, b) = (new_of(e[0]), new_of(e[1]));
            (a != b).then(|| [a.min(b), a.max(b)])
        })
        .collect();
    g.edges.sort_unstable();
    g.edges.dedup();
    g.positions = kept.iter().map(|&k| g.positions[k]).collect();
    g.classes = kept.iter().map(|&k| g.classes[k]).collect();
    g.source_ids = kept.iter().map(|&k| g.source_ids[k]).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles over the edge (0,1) along x, the second rotated about it.
    fn hinge(open_deg: f64) -> (Vec<[f32; 3]>, [[u32; 3]; 2]) {
        let a = open_deg.to_radians();
        let verts = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, (a.cos()) as f32, (a.sin()) as f32],
        ];
        // (0,1,2) and (1,0,3): consistently oriented across edge (0,1).
        (verts, [[0, 1, 2], [1, 0, 3]])
    }

    fn graph_of(verts: &[[f32; 3]], tris: &[[u32; 3]], params: SharpEdgeParams) -> SharpGraph {
        let mut f = SharpEdgeFinder::new(params).unwrap();
        f.begin(verts.len() as u64, tris.len() as u64).unwrap();
        for v in verts {
            f.vertex(*v, 1).unwrap();
        }
        for t in tris {
            f.triangle(*t).unwrap();
        }
        f.finish().unwrap();
        f.take_graph().unwrap()
    }

    #[test]
    fn dihedral_angle_follows_the_paper() {
        // The hinge's faces meet at `open` degrees (flat at 180).
        for open in [30.0, 90.0, 139.0, 141.0, 180.0] {
            let (v, t) = hinge(open);
            let n1 = face_normal([v[0], v[1], v[2]]).unwrap();
            let n2 = face_normal([v[1], v[0], v[3]]).unwrap();
            let d = dihedral_angle_deg(n1, n2, true);
            assert!((d - open).abs() < 1e-3, "{open}: {d}");
            let g = graph_of(&v, &t, SharpEdgeParams::default());
            assert_eq!(g.edges.len(), usize::from(open < 140.0), "{open}");
        }
    }

    #[test]
    fn flipped_face_is_counted_and_measured_as_if_consistent() {
        let (v, t) = hinge(90.0);
        let flipped = [t[0], [0, 1, 3]];
        let g = graph_of(&v, &flipped, SharpEdgeParams::default());
        assert_eq!(g.mesh.inconsistent_edges, 1);
        assert_eq!(g.edges, vec![[0, 1]]);
    }

    #[test]
    fn degenerate_and_non_manifold_edges_are_not_sharp() {
        let (mut v, t) = hinge(90.0);
        v.push([0.5, 0.0, -1.0]);
        // A third face on edge (0,1), and a zero-area triangle.
        let tris = [t[0], t[1], [0, 1, 4], [0, 0, 2]];
        let g = graph_of(&v, &tris, SharpEdgeParams::default());
        assert!(g.edges.is_empty());
        assert_eq!(g.mesh.non_manifold_edges, 1);
        assert_eq!(g.mesh.degenerate_triangles, 1);
        assert_eq!(g.mesh.boundary_edges, 6);
    }

    #[test]
    fn counts_are_checked_and_bad_indices_refused() {
        let (v, _) = hinge(90.0);
        let mut f = SharpEdgeFinder::new(SharpEdgeParams::default()).unwrap();
        f.begin(4, 1).unwrap();
        for p in &v {
            f.vertex(*p, 0).unwrap();
        }
        assert!(f.vertex([0.0; 3], 0).is_err());
        assert!(f.triangle([0, 1, 9]).is_err());
        let mut f = SharpEdgeFinder::new(SharpEdgeParams::default()).unwrap();
        f.begin(4, 2).unwrap();
        for p in &v {
            f.vertex(*p, 0).unwrap();
        }
        f.triangle([0, 1, 2]).unwrap();
        assert!(f.finish().is_err(), "one triangle missing");
        let bad = SharpEdgeParams {
            sharp_angle_deg: 0.0,
            ..SharpEdgeParams::default()
        };
        assert!(matches!(SharpEdgeFinder::new(bad), Err(Error::Usage(_))));
    }

    #[test]
    fn coincident_vertices_are_one_graph_vertex() {
        // A chain 0–1–2 and a copy 3 of vertex 1 (unpinching) with edge 0–3:
        // the copy folds into 1, the repeated edge 0–1 goes, degrees 1, 2, 1.
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        let mut g = SharpGraph {
            sharp_angle_deg: 140.0,
            selective: true,
            cut_triangles: false,
            positions: p.to_vec(),
            classes: vec![1; 4],
            source_ids: vec![10, 11, 12, 13],
            edges: vec![[0, 1], [0, 3], [1, 2]],
            mesh: MeshEdgeStats::default(),
        };
        merge_coincident(&mut g);
        assert_eq!(g.positions.len(), 3);
        assert_eq!(g.source_ids, vec![10, 11, 12]);
        assert_eq!(g.edges, vec![[0, 1], [1, 2]]);
        assert_eq!(g.vertex_degrees(), vec![1, 2, 1]);
    }

    #[test]
    fn degrees_are_counted_by_value() {
        assert_eq!(
            DegreeCounts::from_degrees(&[0, 1, 2, 2, 3, 4, 7]),
            DegreeCounts {
                deg1: 1,
                deg2: 2,
                deg3: 1,
                gt3: 2
            }
        );
    }
    #[test]
    fn selective_graph_cuts_the_longest_edge_of_a_sharp_triangle() {
        // An irregular tetrahedron, every vertex flagged sharp: all six edges
        // are sharp and every face is a triangle of sharp edges.
        let verts = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [0.0, 0.0, 2.0],
        ];
        let tris = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let build = |selective: bool, cut_triangles: bool| {
            let mut f = SharpEdgeFinder::new(SharpEdgeParams {
                selective,
                cut_triangles,
                ..SharpEdgeParams::default()
            })
            .unwrap();
            f.start(4, 4).unwrap();
            for v in verts {
                f.add_vertex(v, 1).unwrap();
            }
            for t in tris {
                f.add_triangle(t).unwrap();
            }
            f.finish_graph().unwrap()
        };
        assert_eq!(
            build(false, false).edges.len(),
            6,
            "FINDSHARP keeps every edge"
        );
        // The paper's SELECTIVEFINDSHARP does not cut: four vertices of degree 3.
        let plain = build(true, false);
        assert_eq!(plain.edges.len(), 6);
        assert_eq!(plain.degrees().deg3, 4);
        assert_eq!(
            plain.with_triangles_cut().edges,
            vec![[0, 1], [0, 2], [0, 3]]
        );
        let g = build(true, true);
        // Longest edge of each face: (1,2) = 5 of two faces, (1,3) = 4.47,
        // (2,3) = 3.61; (0,1), (0,2), (0,3) stay, a star without a triangle.
        assert_eq!(g.edges, vec![[0, 1], [0, 2], [0, 3]]);
        assert_eq!(g.degrees().deg3, 1);
        assert_eq!(g.degrees().deg1, 3);
    }
    #[test]
    fn threads_and_batches_give_the_graph_of_one_by_one() {
        // A folded 64 x 64 height field (a ridge along x = 32, its vertices
        // sharp), with a few repeated-vertex and zero-area triangles.
        let n = 64u32;
        let verts: Vec<[f32; 3]> = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                [x, y, -(x - 32.0).abs()]
            })
            .collect();
        let mut tris = Vec::new();
        for y in 0..n - 1 {
            for x in 0..n - 1 {
                let v = y * n + x;
                tris.push([v, v + 1, v + n + 1]);
                tris.push([v, v + n + 1, v + n]);
            }
        }
        tris.extend([[0, 0, 1], [0, 1, 2]]);
        let build = |threads: usize, batched: bool| {
            let mut f = SharpEdgeFinder::new(SharpEdgeParams {
                threads,
                memory_budget: 64 << 10,
                ..SharpEdgeParams::default()
            })
            .unwrap();
            f.start(verts.len() as u64, tris.len() as u64).unwrap();
            for (k, &v) in verts.iter().enumerate() {
                f.add_vertex(v, u8::from(k as u32 % n == 32)).unwrap();
            }
            if batched {
                f.add_triangles(&tris).unwrap();
            } else {
                for &t in &tris {
                    f.add_triangle(t).unwrap();
                }
            }
            f.finish_graph().unwrap()
        };
        let one = build(1, false);
        assert_eq!(one.edges.len(), n as usize - 1, "the ridge");
        assert_eq!(one.mesh.degenerate_triangles, 2);
        for threads in [1, 2, 3] {
            let g = build(threads, true);
            assert_eq!(g.edges, one.edges, "{threads} threads");
            assert_eq!(
                (
                    g.mesh.edges,
                    g.mesh.boundary_edges,
                    g.mesh.degenerate_triangles
                ),
                (
                    one.mesh.edges,
                    one.mesh.boundary_edges,
                    one.mesh.degenerate_triangles
                )
            );
        }
        // A bad index is reported for the triangle that has it.
        let mut f = SharpEdgeFinder::new(SharpEdgeParams {
            threads: 2,
            ..SharpEdgeParams::default()
        })
        .unwrap();
        f.start(verts.len() as u64, tris.len() as u64).unwrap();
        for &v in &verts {
            f.add_vertex(v, 0).unwrap();
        }
        let mut bad = tris.clone();
        bad[3000][1] = 99_999;
        let err = f.add_triangles(&bad).unwrap_err().to_string();
        assert!(
            err.contains("triangle 3000 refers to vertex 99999"),
            "{err}"
        );
    }

    #[test]
    fn the_background_finder_gives_the_same_graph_and_its_errors() {
        let (verts, tris) = hinge(60.0);
        let params = SharpEdgeParams {
            selective: false,
            ..SharpEdgeParams::default()
        };
        let direct = graph_of(&verts, &tris, params.clone());
        let mut bg =
            BackgroundFinder::spawn(SharpEdgeFinder::new(params.clone()).unwrap()).unwrap();
        bg.begin(verts.len() as u64, tris.len() as u64).unwrap();
        for &v in &verts {
            bg.vertex(v, 1).unwrap();
        }
        for &t in &tris {
            bg.triangle(t).unwrap();
        }
        bg.finish().unwrap();
        assert_eq!(bg.take_graph(), Some(direct));
        // A wrong count fails on the thread; the error comes back from finish.
        let mut bg = BackgroundFinder::spawn(SharpEdgeFinder::new(params).unwrap()).unwrap();
        bg.begin(5, 2).unwrap();
        for &v in &verts {
            bg.vertex(v, 1).unwrap();
        }
        let err = tris
            .iter()
            .try_for_each(|&t| bg.triangle(t))
            .and_then(|_| bg.finish());
        assert!(err.is_err());
        assert_eq!(bg.take_graph(), None);
    }
}
