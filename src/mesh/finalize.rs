//! The final pass (architecture §2): stream the chunk store, apply the merge map
//! (paper Section 5, last step of MERGESHARP), triangulate, drop degenerate and
//! duplicate triangles, and write the mesh through a [`MeshSink`].
//!
//! Two streaming sweeps, because PLY and OFF need exact counts before any data:
//!
//! 1. **Triangulate.** For each slab z: map its quads' ids through the
//!    [`MergeMap`], split them ([`triangulate_quad`]), drop duplicates, and append
//!    the compact triangles to a temporary zstd stream while counting. Positions
//!    and classes for the diagonal rule come from a sliding window of the decoded
//!    vertex blocks of slabs z−2..z+2 (a quad of slab z uses slabs z−1..z+1, and
//!    merge targets lie within ±1 slab of the merged cube).
//! 2. **Write.** `begin(counts)`, then the vertices that were not merged away
//!    (decoded slab by slab from the store), then the triangles from the stream.
//!    Between the two, when fold removal dropped triangles or merging collapsed
//!    some, one more read of the stream finds the vertices those took the last
//!    triangles of; they are not written ([`FinalStats::orphans_removed`]).
//!
//! Output vertex ids are compact: a vertex merged away is dropped, and a kept
//! vertex's output id is its id minus the number of merged ids below it.

use super::caps::{cap_apex, chain_apex, corner_sliver_apex, edge_key, Cap, CapFlips, CapSlab};
use super::pockets::{PocketSlab, Pockets, REMOVED};
use super::resplit::{self, ResplitSlab, SplitQuad};
use super::scratch::ScratchFile;
use super::unpinch::Unpincher;
use super::{
    too_many_vertices, ChunkStore, MergeMap, MeshSink, QuadRecord, VertexRecord, MAX_VERTICES,
};
use crate::error::{Error, Result};
use crate::geom::{cross, dot};
use crate::sharp::select::MAX_MERGE_SLABS;
use std::collections::{HashMap, VecDeque};
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

/// Bytes buffered between the triangle records and their zstd stream.
const SPOOL_BUFFER: usize = 1 << 16;
/// zstd level of the temporary triangle stream.
const TRIANGLE_ZSTD_LEVEL: i32 = 1;
/// Slabs on either side of z whose vertices a quad of slab z may reach after
/// merging: quads reach slabs z±1, and a merged vertex's target may lie two
/// slabs from it (the selection lets a cube join a cover up to two slabs away).
pub const WINDOW_REACH: usize = 1 + MAX_MERGE_SLABS;

/// Pass-1 records as the final pass reads them, slab by slab: the
/// [`ChunkStore`] of a run in one process, or the slab parts of a run cut into
/// steps (`crate::pipeline::steps`), read as one store. Slab z's vertices have
/// the consecutive global ids `base(z) ..`; quads hold global ids.
pub trait SlabRecords: Sync {
    /// Number of slabs.
    fn n_slabs(&self) -> usize;
    /// Global id of slab `z`'s first vertex (`None` beyond the last slab).
    fn base(&self, z: usize) -> Option<u64>;
    /// Vertices of all slabs.
    fn total_vertices(&self) -> u64;
    /// Decodes slab `z`'s vertices into `out` (cleared first).
    fn read_vertices_into(&self, z: usize, out: &mut Vec<VertexRecord>) -> Result<()>;
    /// Decodes slab `z`'s quads into `out` (cleared first).
    fn read_quads_into(&self, z: usize, out: &mut Vec<QuadRecord>) -> Result<()>;
    /// Where the final pass's scratch files go (`None`: the system temp dir).
    fn temp_dir(&self) -> Option<&Path>;
}

impl SlabRecords for ChunkStore {
    fn n_slabs(&self) -> usize {
        ChunkStore::n_slabs(self)
    }
    fn base(&self, z: usize) -> Option<u64> {
        ChunkStore::base(self, z)
    }
    fn total_vertices(&self) -> u64 {
        ChunkStore::total_vertices(self)
    }
    fn read_vertices_into(&self, z: usize, out: &mut Vec<VertexRecord>) -> Result<()> {
        ChunkStore::read_vertices_into(self, z, out)
    }
    fn read_quads_into(&self, z: usize, out: &mut Vec<QuadRecord>) -> Result<()> {
        ChunkStore::read_quads_into(self, z, out)
    }
    fn temp_dir(&self) -> Option<&Path> {
        ChunkStore::temp_dir(self)
    }
}

/// What the final pass wrote and removed (the report's `mesh` fields).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FinalStats {
    /// Vertices written (merged-away vertices excluded).
    pub vertices: u64,
    /// Triangles written.
    pub triangles: u64,
    /// Triangles not written because merging made two of their corners one
    /// vertex (each quad stands for two triangles).
    pub degenerate_removed: u64,
    /// Triangles not written because an earlier triangle had the same vertex set.
    pub duplicate_removed: u64,
    /// Triangles not written because merging gave two triangles the same
    /// vertices facing opposite ways (a zero-area fold): both are dropped.
    pub fold_removed: u64,
    /// Caps (slivers along a sharp edge) flipped with the triangle across their
    /// long edge (see `caps.rs`).
    pub cap_flips: u64,
    /// Pockets (three triangles fanned around a merge target beside its own
    /// fan) replaced by their base triangle (see `pockets.rs`); each removes two
    /// triangles.
    pub pockets_closed: u64,
    /// Quads split along their other diagonal because merging made the first
    /// a non-manifold edge (see `resplit.rs`).
    pub resplits: u64,
    /// Merged vertices given a copy for a second fan of triangles (two sheets
    /// merged onto one edge; see `unpinch.rs`); each adds a vertex.
    pub unpinched: u64,
    /// Vertices not written because no triangle is left on them: the last
    /// triangles of a vertex were a zero-area fold that fold removal dropped,
    /// or every quad of an unmerged vertex collapsed onto merged neighbours.
    pub orphans_removed: u64,
}

/// How one quad splits into triangles, as corner indices 0..4 of the quad.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QuadSplit {
    /// Collapsed to an edge, a point, or two edges (no area): no triangle.
    None,
    /// One corner collapsed onto its cyclic neighbour: one triangle.
    One([usize; 3]),
    /// Four distinct vertices: two triangles sharing a diagonal.
    Two([[usize; 3]; 2]),
}

impl QuadSplit {
    /// Number of triangles produced.
    pub fn count(&self) -> u64 {
        match self {
            QuadSplit::None => 0,
            QuadSplit::One(_) => 1,
            QuadSplit::Two(_) => 2,
        }
    }
}

/// Split along diagonal 0–2: triangles (0,1,2) and (0,2,3), orientation kept.
const SPLIT_02: [[usize; 3]; 2] = [[0, 1, 2], [0, 2, 3]];
/// Split along diagonal 1–3: triangles (0,1,3) and (1,2,3), orientation kept.
const SPLIT_13: [[usize; 3]; 2] = [[0, 1, 3], [1, 2, 3]];

/// Splits one merged quad (ids after the merge map, in cyclic order) into
/// triangles that keep its orientation.
///
/// ```text
///   3 ───── 2      4 distinct ids: split along a diagonal, 0–2 or 1–3;
///   │     ╱ │      3 distinct, one corner equal to its cyclic neighbour:
///   │   ╱   │        drop the repeat, keep the cyclic order (one triangle);
///   │ ╱     │      3 distinct with *opposite* corners equal (0=2 or 1=3), or
///   0 ───── 1        ≤ 2 distinct: the quad has no area, no triangle.
/// ```
///
/// Diagonal rule for 4 distinct ids: if exactly one diagonal gives a triangle
/// that faces against the quad's vector area ½ (p₂ − p₀) × (p₃ − p₁) — a
/// twisted quad, folded along that diagonal — split along the other; else if
/// exactly one diagonal joins two sharp vertices (class ≥ 1), split along it,
/// so the sharp feature becomes a mesh edge; otherwise split along the
/// diagonal that maximises the smaller of the two triangles' minimum angles
/// (world coordinates), 0–2 on a tie. (The vector area is the same for both
/// splits, so it is the quad's own orientation. Sweep, 80 cases, seed 1:
/// folded triangles 1035 → 894, spurious sharp length 5.9 → 5.2 %, degree
/// error unchanged; giving the sharp diagonal precedence instead gave the
/// same.)
pub fn triangulate_quad(ids: [u64; 4], pos: &[[f32; 3]; 4], class: [u8; 4]) -> QuadSplit {
    let repeats = (0..4).filter(|&i| ids[i] == ids[(i + 1) % 4]).count();
    let opposite = ids[0] == ids[2] || ids[1] == ids[3];
    match (repeats, opposite) {
        (0, false) => QuadSplit::Two(choose_diagonal(pos, class)),
        (1, false) => {
            let mut t = [0usize; 3];
            let kept = (0..4).filter(|&i| ids[i] != ids[(i + 1) % 4]);
            for (slot, i) in t.iter_mut().zip(kept) {
                *slot = i;
            }
            QuadSplit::One(t)
        }
        _ => QuadSplit::None,
    }
}

/// The diagonal rule of [`triangulate_quad`] for a quad of 4 distinct vertices.
fn choose_diagonal(pos: &[[f32; 3]; 4], class: [u8; 4]) -> [[usize; 3]; 2] {
    let (folds02, folds13) = (folds_quad(&SPLIT_02, pos), folds_quad(&SPLIT_13, pos));
    if folds02 != folds13 {
        return if folds02 { SPLIT_13 } else { SPLIT_02 };
    }
    let sharp02 = class[0] >= 1 && class[2] >= 1;
    let sharp13 = class[1] >= 1 && class[3] >= 1;
    if sharp02 != sharp13 {
        return if sharp02 { SPLIT_02 } else { SPLIT_13 };
    }
    let quality = |split: &[[usize; 3]; 2]| {
        split
            .iter()
            .map(|t| min_angle(pos[t[0]], pos[t[1]], pos[t[2]]))
            .fold(f64::INFINITY, f64::min)
    };
    if quality(&SPLIT_13) > quality(&SPLIT_02) {
        SPLIT_13
    } else {
        SPLIT_02
    }
}

/// True if a triangle of `split` faces against the quad's vector area.
fn folds_quad(split: &[[usize; 3]; 2], pos: &[[f32; 3]; 4]) -> bool {
    let area = cross(sub(pos[2], pos[0]), sub(pos[3], pos[1]));
    split.iter().any(|t| {
        let normal = cross(sub(pos[t[1]], pos[t[0]]), sub(pos[t[2]], pos[t[0]]));
        dot(normal, area) < 0.0
    })
}

/// Smallest interior angle of triangle abc in radians (0 if degenerate).
fn min_angle(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> f64 {
    let angle_at = |p: [f32; 3], q: [f32; 3], r: [f32; 3]| {
        let u = sub(q, p);
        let v = sub(r, p);
        let cr = cross(u, v);
        let s = dot(cr, cr).sqrt();
        if s == 0.0 {
            0.0
        } else {
            s.atan2(dot(u, v))
        }
    };
    angle_at(a, b, c)
        .min(angle_at(b, c, a))
        .min(angle_at(c, a, b))
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [
        f64::from(a[0]) - f64::from(b[0]),
        f64::from(a[1]) - f64::from(b[1]),
        f64::from(a[2]) - f64::from(b[2]),
    ]
}

/// Which repairs of the merged mesh the final pass makes; each can be turned
/// off so that its effect can be measured, and all are off in `--paper` runs
/// (the paper has none of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct RepairParams {
    /// Drop both triangles of a zero-area fold (same vertices, opposite
    /// orientations); duplicates (same orientation) are always dropped.
    pub folds: bool,
    /// Close pockets beside merged vertices (`pockets.rs`).
    pub pockets: bool,
    /// Flip caps across their long edge (`caps.rs`).
    pub cap_flips: bool,
    /// Split a quad along its other diagonal where merging made the first a
    /// non-manifold edge (`resplit.rs`).
    pub resplits: bool,
    /// Give a merged vertex with two fans of triangles (two sheets merged
    /// onto one edge) a copy for the second (`unpinch.rs`).
    pub unpinch: bool,
}

impl Default for RepairParams {
    fn default() -> Self {
        RepairParams {
            folds: true,
            pockets: true,
            cap_flips: true,
            resplits: true,
            unpinch: true,
        }
    }
}

impl RepairParams {
    /// Every repair off: the mesh as merging leaves it (less duplicates).
    pub const NONE: RepairParams = RepairParams {
        folds: false,
        pockets: false,
        cap_flips: false,
        resplits: false,
        unpinch: false,
    };
}

/// Runs the final pass: triangulates `store` under `map` and writes the mesh to
/// `sink`, from `begin` through `finish`. Memory: 2·WINDOW_REACH + 1 decoded
/// slabs, the duplicate sets of as many slabs and the map.
pub fn finalize(store: &ChunkStore, map: &MergeMap, sink: &mut dyn MeshSink) -> Result<FinalStats> {
    finalize_on(store, map, sink, None, RepairParams::default())
}

/// [`finalize`], with the triangulation of batches of slabs spread over `pool`
/// (the output is the same with or without one: slabs are triangulated
/// independently, then filtered and written in order).
pub(crate) fn finalize_on(
    store: &dyn SlabRecords,
    map: &MergeMap,
    sink: &mut dyn MeshSink,
    pool: Option<&rayon::ThreadPool>,
    repairs: RepairParams,
) -> Result<FinalStats> {
    let n_out = check_counts(store, map)?;
    let mut tri = TriangleSpool::create(store)?;
    let mut stats = FinalStats {
        vertices: n_out,
        ..FinalStats::default()
    };
    let (copies, dropped) = triangulate_all(store, map, &mut tri, &mut stats, pool, repairs)?;
    tri.finish()?;
    let orphans = orphans(&tri, stats.triangles, dropped)?;
    stats.orphans_removed = orphans.len() as u64;
    stats.vertices -= stats.orphans_removed;
    sink.begin(stats.vertices, stats.triangles)?;
    write_vertices(store, map, &copies, &orphans, sink)?;
    let below = |v: u32| v - orphans.partition_point(|&o| o < v) as u32;
    tri.for_each(stats.triangles, &mut |t| sink.triangle(t.map(below)))?;
    sink.finish()?;
    Ok(stats)
}

/// The vertices of `dropped` (corners of the triangles fold removal dropped
/// and of the quads that lost a triangle as degenerate, the two ways a vertex
/// can lose its last triangle) that no written triangle uses, sorted: they
/// are left out of the output. One more read of the triangle stream, only
/// when something was dropped.
fn orphans(tri: &TriangleSpool, n: u64, mut dropped: Vec<u32>) -> Result<Vec<u32>> {
    if dropped.is_empty() {
        return Ok(dropped);
    }
    dropped.sort_unstable();
    dropped.dedup();
    let mut used = vec![false; dropped.len()];
    tri.for_each(n, &mut |t| {
        for v in t {
            if let Ok(k) = dropped.binary_search(&v) {
                used[k] = true;
            }
        }
        Ok(())
    })?;
    Ok(dropped
        .into_iter()
        .zip(used)
        .filter(|&(_, u)| !u)
        .map(|(v, _)| v)
        .collect())
}

/// Output vertex count, after checking the map against the store and the
/// 2^31−1 limit of PLY int indices.
fn check_counts(store: &dyn SlabRecords, map: &MergeMap) -> Result<u64> {
    let total = store.total_vertices();
    if let Some(max) = map.max_id().filter(|&m| m >= total) {
        return Err(Error::Other(format!(
            "merge map names vertex {max}, but the chunk store holds only {total} vertices"
        )));
    }
    let n_out = total - map.len() as u64;
    if n_out > MAX_VERTICES {
        return Err(too_many_vertices(n_out));
    }
    Ok(n_out)
}

/// Slabs triangulated together (in parallel when there is a pool).
const BATCH_SLABS: usize = 8;

/// One slab's triangles before the final filters: output ids, and whether the
/// triangle touches a merge target (only those can be duplicates or pairs).
#[derive(Default)]
struct SlabTriangles {
    z: usize,
    triangles: Vec<([u32; 3], bool)>,
    degenerate: u64,
    /// The corners of its quads that lost a triangle as degenerate (a vertex
    /// whose quads all collapsed onto merged neighbours keeps no triangle).
    lost_corners: Vec<u32>,
    /// Its caps (see `caps.rs`).
    caps: Vec<Cap>,
    /// (edge key, triangle) for every edge joining two sharp vertices.
    sharp_edges: Vec<(u64, usize)>,
    /// (merge target, triangle) for every target corner of every triangle.
    target_corners: Vec<(u32, usize)>,
    /// Its quads split in two whose triangles touch a merge target.
    split_quads: Vec<SplitQuad>,
}

impl ResplitSlab for SlabTriangles {
    fn split_quads(&self) -> &[SplitQuad] {
        &self.split_quads
    }
}

impl PocketSlab for SlabTriangles {
    fn target_corners(&self) -> &[(u32, usize)] {
        &self.target_corners
    }
}

impl CapSlab for SlabTriangles {
    fn z(&self) -> usize {
        self.z
    }
    fn caps(&self) -> &[Cap] {
        &self.caps
    }
    fn triangle(&self, i: usize) -> [u32; 3] {
        self.triangles[i].0
    }
    fn len(&self) -> usize {
        self.triangles.len()
    }
    fn sharp_edges(&self) -> &[(u64, usize)] {
        &self.sharp_edges
    }
}

/// Slabs on either side whose triangles can share all three vertices with one
/// of slab z's after merging (targets lie within WINDOW_REACH of the merged
/// vertices, on either side).
const PAIR_REACH: usize = 2 * WINDOW_REACH;

/// The triangles touching a merge target in a window of slabs, by vertex set.
///
/// Merging can give two triangles the same three vertices. With the same
/// orientation one is a duplicate and is dropped; with opposite orientations
/// they are a fold of zero area — the surface runs there and straight back —
/// and both are dropped, which leaves their edges with two triangles each
/// instead of three or four (paper Section 5 does not discuss either case).
#[derive(Default)]
struct SameVertexTriangles {
    /// Sorted vertex set → (slab, index in slab, orientation, still alive).
    sets: HashMap<[u32; 3], Vec<Instance>>,
}

/// One triangle of [`SameVertexTriangles`]: (slab, index in slab,
/// orientation, still alive).
type Instance = (usize, usize, bool, bool);

/// What [`SameVertexTriangles::decide`] says of a triangle.
#[derive(Debug, PartialEq, Eq)]
enum Fate {
    Write,
    Duplicate,
    Cancelled,
}

impl SameVertexTriangles {
    /// The sorted vertex set and the orientation (true if `t` is an even
    /// permutation of it).
    fn key(t: [u32; 3]) -> ([u32; 3], bool) {
        vertex_set(t)
    }

    fn add(&mut self, part: &SlabTriangles) {
        for (i, &(t, touches)) in part.triangles.iter().enumerate() {
            if touches {
                let (s, o) = Self::key(t);
                self.sets.entry(s).or_default().push((part.z, i, o, true));
            }
        }
    }

    /// Re-files triangle `i` of slab `z` after a repair changed it from `old`
    /// to `new` ([`REMOVED`]: not filed again).
    fn replace(&mut self, (z, i): (usize, usize), old: [u32; 3], new: [u32; 3]) {
        let (s_old, _) = Self::key(old);
        if let Some(v) = self.sets.get_mut(&s_old) {
            v.retain(|e| !(e.0 == z && e.1 == i));
            if v.is_empty() {
                self.sets.remove(&s_old);
            }
        }
        if new != REMOVED {
            let (s, o) = Self::key(new);
            self.sets.entry(s).or_default().push((z, i, o, true));
        }
    }

    fn remove(&mut self, part: &SlabTriangles) {
        for &(t, touches) in &part.triangles {
            if touches {
                let (s, _) = Self::key(t);
                if let Some(v) = self.sets.get_mut(&s) {
                    v.retain(|e| e.0 != part.z);
                    if v.is_empty() {
                        self.sets.remove(&s);
                    }
                }
            }
        }
    }

    /// Decides triangle `i` of slab `z`, in write order: an earlier opposite
    /// partner already cancelled it; else a live opposite one (later in the
    /// window) cancels with it; else a live same-oriented one written before
    /// makes it a duplicate. Without `folds` opposite partners do not cancel.
    fn decide(&mut self, z: usize, i: usize, t: [u32; 3], folds: bool) -> Fate {
        let (s, o) = Self::key(t);
        let Some(v) = self.sets.get_mut(&s) else {
            return Fate::Write;
        };
        let Some(me) = v.iter().position(|e| e.0 == z && e.1 == i) else {
            return Fate::Write;
        };
        if !v[me].3 {
            return Fate::Cancelled;
        }
        let opposite = (0..v.len()).find(|&k| k != me && v[k].3 && v[k].2 != o);
        if let Some(p) = opposite.filter(|_| folds) {
            v[p].3 = false;
            v[me].3 = false;
            return Fate::Cancelled;
        }
        let earlier = |e: &Instance| (e.0, e.1) < (z, i);
        if v.iter().any(|e| e.3 && e.2 == o && earlier(e)) {
            v[me].3 = false;
            return Fate::Duplicate;
        }
        Fate::Write
    }
}

/// The sorted vertex set of `t` and whether `t` is an even permutation of it
/// (its orientation relative to the set); shared with `resplit.rs`.
pub(super) fn vertex_set(t: [u32; 3]) -> ([u32; 3], bool) {
    let k = (0..3).min_by_key(|&i| t[i]).unwrap_or(0);
    let (a, b) = (t[(k + 1) % 3], t[(k + 2) % 3]);
    let mut s = t;
    s.sort_unstable();
    (s, a < b)
}

/// Sweep 1: every slab's quads → compact triangles on the spool. Returns
/// the vertices that unpinching copied (copy k has id `stats.vertices` before
/// the call + k), counted in `stats.vertices`, and the corners of the
/// triangles fold removal dropped (see [`orphans`]).
fn triangulate_all(
    store: &dyn SlabRecords,
    map: &MergeMap,
    spool: &mut TriangleSpool,
    stats: &mut FinalStats,
    pool: Option<&rayon::ThreadPool>,
    repairs: RepairParams,
) -> Result<(Vec<u32>, Vec<u32>)> {
    let n_out = stats.vertices;
    let mut window = VertexWindow::default();
    let n = store.n_slabs();
    let mut writer = BatchWriter {
        n,
        repairs,
        spool,
        stats,
        pending: VecDeque::new(),
        written: VecDeque::new(),
        same: SameVertexTriangles::default(),
        caps: CapFlips::default(),
        pockets: Pockets::default(),
        unpinch: repairs.unpinch.then(|| Unpincher::new(n_out, MAX_VERTICES)),
        dropped: Vec::new(),
    };
    // Batch k + 1 is triangulated (in parallel) while batch k is filtered
    // and written: the same steps in the same order, overlapped.
    let batches: Vec<usize> = (0..n).step_by(BATCH_SLABS).collect();
    let mut parts: Vec<Result<SlabTriangles>> = Vec::new();
    let mut next: Vec<Result<SlabTriangles>> = Vec::new();
    if let Some(&z0) = batches.first() {
        triangulate_batch(store, map, &mut window, z0, pool, &mut parts)?;
    }
    for (k, &z0) in batches.iter().enumerate() {
        let z1 = (z0 + BATCH_SLABS).min(n);
        let ahead = batches.get(k + 1).copied();
        let mut triangulate_next = || -> Result<()> {
            match ahead {
                Some(a) => triangulate_batch(store, map, &mut window, a, pool, &mut next),
                None => Ok(()),
            }
        };
        let (written, ahead_done) = match pool {
            Some(p) if ahead.is_some() => {
                p.install(|| rayon::join(|| writer.write_batch(&mut parts, z1), triangulate_next))
            }
            _ => (writer.write_batch(&mut parts, z1), triangulate_next()),
        };
        written?;
        ahead_done?;
        std::mem::swap(&mut parts, &mut next);
    }
    writer.stats.cap_flips = writer.caps.count;
    writer.stats.pockets_closed = writer.pockets.count;
    let dropped = std::mem::take(&mut writer.dropped);
    let Some(mut unpinch) = writer.unpinch.take() else {
        return Ok((Vec::new(), dropped));
    };
    let spool = &mut *writer.spool;
    unpinch.finish(&mut |t| spool.push(t))?;
    writer.stats.unpinched = unpinch.count();
    writer.stats.vertices += unpinch.count();
    Ok((unpinch.copies, dropped))
}

/// Triangulates the batch of slabs from `z0` into `parts` (in parallel when
/// there is a pool), after sliding `window` to what its quads reach.
fn triangulate_batch(
    store: &dyn SlabRecords,
    map: &MergeMap,
    window: &mut VertexWindow,
    z0: usize,
    pool: Option<&rayon::ThreadPool>,
    parts: &mut Vec<Result<SlabTriangles>>,
) -> Result<()> {
    use rayon::prelude::*;
    let z1 = (z0 + BATCH_SLABS).min(store.n_slabs());
    window.advance(store, z0, z1 - 1)?;
    let window = &*window;
    let one = |z: usize| triangulate_slab(store, z, map, window);
    match pool {
        Some(p) => p.install(|| (z0..z1).into_par_iter().map(one).collect_into_vec(parts)),
        None => {
            parts.clear();
            parts.extend((z0..z1).map(one));
        }
    }
    Ok(())
}

/// The serial half of the final sweep: triangulated slabs in, repaired,
/// filtered and spooled in slab order.
struct BatchWriter<'a> {
    n: usize,
    repairs: RepairParams,
    spool: &'a mut TriangleSpool,
    stats: &'a mut FinalStats,
    /// Triangulated slabs not yet written: slab z is written once slabs up to
    /// z + PAIR_REACH are known (and those before z − PAIR_REACH forgotten).
    pending: VecDeque<SlabTriangles>,
    written: VecDeque<SlabTriangles>,
    same: SameVertexTriangles,
    caps: CapFlips,
    pockets: Pockets,
    /// The window written triangles pass through (`RepairParams::unpinch`).
    unpinch: Option<Unpincher>,
    /// Corners of the triangles fold removal dropped.
    dropped: Vec<u32>,
}

impl BatchWriter<'_> {
    /// Takes the batch ending before slab `z1` and writes the slabs whose
    /// window is now complete.
    fn write_batch(&mut self, parts: &mut Vec<Result<SlabTriangles>>, z1: usize) -> Result<()> {
        for part in parts.drain(..) {
            let part = part?;
            self.same.add(&part);
            self.caps.add(&part);
            self.pockets.add(&part);
            self.pending.push_back(part);
        }
        let n = self.n;
        let ready = self
            .pending
            .iter()
            .take_while(|p| p.z + PAIR_REACH < z1 || z1 == n)
            .count();
        if ready == 0 {
            return Ok(());
        }
        let zs = self.pending[0].z..=self.pending[ready - 1].z;
        let mut repairs = Repairs {
            same: &mut self.same,
            caps: &mut self.caps,
            pockets: &mut self.pockets,
        };
        repairs.forget_before(*zs.start(), &mut self.written);
        if self.repairs.pockets {
            repairs.close_pockets(&zs, &mut self.pending);
        }
        if self.repairs.cap_flips {
            repairs.flip_caps(zs.clone(), &mut self.pending, &self.written);
        }
        let folds = self.repairs.folds;
        if self.repairs.resplits {
            self.stats.resplits += repairs.resplit(&zs, &mut self.pending, &self.written, folds);
        }
        for _ in 0..ready {
            let Some(part) = self.pending.pop_front() else {
                break;
            };
            repairs.forget_before(part.z, &mut self.written);
            let kept = slab_survivors(&part, repairs.same, self.stats, folds, &mut self.dropped);
            self.stats.triangles += kept.len() as u64;
            let spool = &mut *self.spool;
            match self.unpinch.as_mut() {
                Some(u) => {
                    let targets = part.target_corners.iter().map(|c| c.0);
                    u.push(part.z, kept, targets, &mut |t| spool.push(t))?;
                }
                None => kept.into_iter().try_for_each(|t| spool.push(t))?,
            }
            self.written.push_back(part);
        }
        Ok(())
    }
}

/// The window's bookkeeping of the repairs made before slabs are written.
struct Repairs<'a> {
    same: &'a mut SameVertexTriangles,
    caps: &'a mut CapFlips,
    pockets: &'a mut Pockets,
}

impl Repairs<'_> {
    /// Drops the written slabs that no triangle of slab `z` or later can share
    /// a vertex with.
    fn forget_before(&mut self, z: usize, written: &mut VecDeque<SlabTriangles>) {
        while written.front().is_some_and(|w| w.z + PAIR_REACH < z) {
            if let Some(w) = written.pop_front() {
                self.same.remove(&w);
                self.caps.remove(&w);
                self.pockets.remove(&w);
            }
        }
    }

    /// Closes the pockets of the merge targets first seen in slabs `zs`.
    fn close_pockets(
        &mut self,
        zs: &std::ops::RangeInclusive<usize>,
        pending: &mut VecDeque<SlabTriangles>,
    ) {
        fn as_dyn(p: &SlabTriangles) -> &dyn PocketSlab {
            p
        }
        let slabs: Vec<&dyn PocketSlab> = pending.iter().map(as_dyn).collect();
        let fixes = self.pockets.decide(zs, &slabs, self.caps.busy());
        for f in fixes {
            let changes = [
                (f.keep, f.base),
                (f.dropped[0], REMOVED),
                (f.dropped[1], REMOVED),
            ];
            for ((z, i), new) in changes {
                let Some(part) = pending.iter_mut().find(|p| p.z == z) else {
                    continue;
                };
                let (old, touches) = part.triangles[i];
                part.triangles[i] = (new, touches && new != REMOVED);
                if touches {
                    self.same.replace((z, i), old, new);
                }
                self.caps.freeze((z, i));
            }
        }
    }

    /// Decides and applies the cap flips whose earlier triangle lies in slabs
    /// `zs` (the front of `pending`), before they are written.
    fn flip_caps(
        &mut self,
        zs: std::ops::RangeInclusive<usize>,
        pending: &mut VecDeque<SlabTriangles>,
        written: &VecDeque<SlabTriangles>,
    ) {
        fn as_dyn(p: &SlabTriangles) -> &dyn CapSlab {
            p
        }
        let flips = self
            .caps
            .decide(zs, pending.iter().map(as_dyn), written.iter().map(as_dyn));
        let same = &mut *self.same;
        for f in flips {
            let (Some(ci), Some(pi)) = (
                pending.iter().position(|p| p.z == f.cap.0),
                pending.iter().position(|p| p.z == f.partner.0),
            ) else {
                continue;
            };
            let (old_cap, t1) = pending[ci].triangles[f.cap.1];
            let (old_partner, t2) = pending[pi].triangles[f.partner.1];
            let touches = t1 || t2;
            pending[ci].triangles[f.cap.1] = (f.new_cap, touches);
            pending[pi].triangles[f.partner.1] = (f.new_partner, touches);
            if touches {
                same.replace(f.cap, old_cap, f.new_cap);
                same.replace(f.partner, old_partner, f.new_partner);
            }
        }
    }
}

impl Repairs<'_> {
    /// Decides and applies the re-splits of the quads in slabs `zs` (the front
    /// of `pending`); returns how many were made.
    fn resplit(
        &mut self,
        zs: &std::ops::RangeInclusive<usize>,
        pending: &mut VecDeque<SlabTriangles>,
        written: &VecDeque<SlabTriangles>,
        folds: bool,
    ) -> u64 {
        fn as_dyn(p: &SlabTriangles) -> &dyn ResplitSlab {
            p
        }
        let decided = {
            let p: Vec<&dyn ResplitSlab> = pending.iter().map(as_dyn).collect();
            let w: Vec<&dyn ResplitSlab> = written.iter().map(as_dyn).collect();
            resplit::decide(zs, &p, &w, self.caps.busy(), folds)
        };
        for r in &decided {
            let Some(part) = pending.iter_mut().find(|p| p.z == r.z) else {
                continue;
            };
            for (k, new) in r.new.iter().enumerate() {
                let i = r.first + k;
                let (old, touches) = part.triangles[i];
                part.triangles[i] = (*new, touches);
                if touches {
                    self.same.replace((r.z, i), old, *new);
                }
                self.caps.freeze((r.z, i));
            }
        }
        decided.len() as u64
    }
}

/// Filters slab `part`'s triangles in order; returns the survivors (and
/// counts the others in `stats`).
fn slab_survivors(
    part: &SlabTriangles,
    same: &mut SameVertexTriangles,
    stats: &mut FinalStats,
    folds: bool,
    dropped: &mut Vec<u32>,
) -> Vec<[u32; 3]> {
    let mut kept = Vec::with_capacity(part.triangles.len());
    stats.degenerate_removed += part.degenerate;
    dropped.extend(&part.lost_corners);
    for (i, &(out, touches_target)) in part.triangles.iter().enumerate() {
        if out == REMOVED {
            continue;
        }
        let fate = if touches_target {
            same.decide(part.z, i, out, folds)
        } else {
            Fate::Write
        };
        match fate {
            Fate::Write => kept.push(out),
            Fate::Duplicate => stats.duplicate_removed += 1,
            Fate::Cancelled => {
                stats.fold_removed += 1;
                dropped.extend(out);
            }
        }
    }
    kept
}

/// Maps and splits slab z's quads (the window must hold slabs z ± WINDOW_REACH).
fn triangulate_slab(
    store: &dyn SlabRecords,
    z: usize,
    map: &MergeMap,
    window: &VertexWindow,
) -> Result<SlabTriangles> {
    let mut quads = Vec::new();
    store.read_quads_into(z, &mut quads)?;
    let mut out = SlabTriangles {
        z,
        ..SlabTriangles::default()
    };
    for q in &quads {
        triangulate_one(q, z, map, window, &mut out)?;
    }
    out.lost_corners.sort_unstable();
    out.lost_corners.dedup();
    Ok(out)
}

/// Maps and splits one quad, appending its surviving triangles.
fn triangulate_one(
    q: &QuadRecord,
    z: usize,
    map: &MergeMap,
    window: &VertexWindow,
    out: &mut SlabTriangles,
) -> Result<()> {
    let ids = q.v.map(|id| map.target(id));
    let mut pos = [[0f32; 3]; 4];
    let mut class = [0u8; 4];
    for i in 0..4 {
        let v = window
            .get_near(ids[i], z)
            .ok_or_else(|| out_of_window(q, ids[i], z))?;
        pos[i] = map.moved_to(ids[i]).unwrap_or(v.pos);
        class[i] = map.class_override(ids[i]).unwrap_or(v.class);
    }
    let split = triangulate_quad(ids, &pos, class);
    out.degenerate += 2 - split.count();
    let tris: &[[usize; 3]] = match &split {
        QuadSplit::None => &[],
        QuadSplit::One(t) => std::slice::from_ref(t),
        QuadSplit::Two(ts) => ts,
    };
    let compact = ids.map(|id| (id - map.merged_below(id)) as u32);
    let target = ids.map(|id| map.is_target(id));
    if split.count() < 2 {
        // A merge target keeps its fan; the others may have lost their last.
        let lost = (0..4).filter(|&k| !target[k]).map(|k| compact[k]);
        out.lost_corners.extend(lost);
    }
    let touches = target.iter().any(|&t| t);
    if let (QuadSplit::Two(ts), true) = (&split, touches) {
        out.split_quads.push(SplitQuad {
            first: out.triangles.len(),
            ids: compact,
            along02: *ts == SPLIT_02,
        });
    }
    for t in tris {
        let index = out.triangles.len();
        out.triangles.push((t.map(|i| compact[i]), touches));
        note_sharp_edges(t, &pos, &class, &compact, index, out);
        for &k in t.iter().filter(|&&k| target[k]) {
            out.target_corners.push((compact[k], index));
        }
    }
    Ok(())
}

/// Files triangle `t` (corners of a quad) of slab `out` under its edges that
/// join two sharp vertices, and as a cap if it is one (a cap proper, a corner
/// sliver, or a chain triangle of three edge vertices; `caps.rs`).
fn note_sharp_edges(
    t: &[usize; 3],
    pos: &[[f32; 3]; 4],
    class: &[u8; 4],
    compact: &[u32; 4],
    index: usize,
    out: &mut SlabTriangles,
) {
    let sharp = |k: usize| class[t[k]] >= 1;
    let n_sharp = (0..3).filter(|&k| sharp(k)).count();
    if n_sharp < 2 {
        // No sharp edge, and no cap: a cap's long edge joins two sharp vertices.
        return;
    }
    for k in 0..3 {
        if sharp(k) && sharp((k + 1) % 3) {
            let key = edge_key(compact[t[k]], compact[t[(k + 1) % 3]]);
            out.sharp_edges.push((key, index));
        }
    }
    let p = t.map(|i| pos[i]);
    if let Some(apex) = cap_apex(p) {
        if sharp((apex + 1) % 3) && sharp((apex + 2) % 3) {
            out.caps.push(Cap { tri: index, apex });
        }
    } else if let Some(apex) = corner_sliver_apex(p, t.map(|k| class[k])) {
        out.caps.push(Cap { tri: index, apex });
    } else if t.iter().all(|&k| class[k] == 1) {
        // Three edge vertices (class 1; a corner is 2): a chain triangle.
        out.caps.push(Cap {
            tri: index,
            apex: chain_apex(p),
        });
    }
}

fn out_of_window(q: &QuadRecord, id: u64, z: usize) -> Error {
    Error::Other(format!(
        "quad {:?} of slab {z} reaches vertex {id} after merging, outside slabs {}..={} \
         (merge targets must lie within one slab of the merged vertex)",
        q.v,
        z.saturating_sub(WINDOW_REACH),
        z + WINDOW_REACH
    ))
}

/// Sweep 2a: the vertices not merged away and not `orphans` (output ids,
/// sorted), in id order, with the merge map's class overrides, then a copy of each output vertex in `copies` (in that
/// order; see `unpinch.rs`). A flipped cap's apex keeps its MERGESHARP
/// class: the class tells the geometry, never what a count needs (marking it
/// sharp changed the sweep's degree error by 0.7 %).
fn write_vertices(
    store: &dyn SlabRecords,
    map: &MergeMap,
    copies: &[u32],
    orphans: &[u32],
    sink: &mut dyn MeshSink,
) -> Result<()> {
    let mut merged = map.sources().peekable();
    let mut overrides = map.overrides().peekable();
    let mut wanted: Vec<(u32, usize)> = copies.iter().enumerate().map(|(k, &v)| (v, k)).collect();
    wanted.sort_unstable();
    let mut wanted = wanted.into_iter().peekable();
    let mut copied = vec![None; copies.len()];
    let mut out_id = 0u64;
    let mut buf = Vec::new();
    for z in 0..store.n_slabs() {
        store.read_vertices_into(z, &mut buf)?;
        let base = store.base(z).unwrap_or(0);
        for (i, v) in buf.iter().enumerate() {
            let id = base + i as u64;
            let class = match overrides.next_if(|o| o.0 == id) {
                Some((_, c)) => c,
                None => v.class,
            };
            if merged.next_if_eq(&id).is_none() {
                let pos = map.moved_to(id).unwrap_or(v.pos);
                if orphans.binary_search(&(out_id as u32)).is_err() {
                    sink.vertex(pos, class)?;
                }
                while let Some((_, k)) = wanted.next_if(|w| u64::from(w.0) == out_id) {
                    copied[k] = Some((pos, class));
                }
                out_id += 1;
            }
        }
    }
    for c in copied {
        let (pos, class) =
            c.ok_or_else(|| Error::Other("internal: a vertex to copy was not written".into()))?;
        sink.vertex(pos, class)?;
    }
    Ok(())
}

/// Decoded vertex blocks of the slabs a batch's quads reach, sliding with the
/// batch; buffers are reused.
#[derive(Default)]
struct VertexWindow {
    /// (slab z, base id, vertices), increasing z.
    slabs: VecDeque<(usize, u64, Vec<VertexRecord>)>,
}

impl VertexWindow {
    /// Makes the window hold slabs max(0, first − R) ..= min(last + R, end)
    /// with R = [`WINDOW_REACH`]: what the quads of slabs first ..= last reach.
    fn advance(&mut self, store: &dyn SlabRecords, first: usize, last: usize) -> Result<()> {
        let lo = first.saturating_sub(WINDOW_REACH);
        let mut spare = Vec::new();
        while self.slabs.front().is_some_and(|s| s.0 < lo) {
            if let Some((_, _, v)) = self.slabs.pop_front() {
                spare = v;
            }
        }
        let mut next = self.slabs.back().map_or(lo, |s| s.0 + 1);
        while next <= last + WINDOW_REACH && next < store.n_slabs() {
            let mut buf = std::mem::take(&mut spare);
            store.read_vertices_into(next, &mut buf)?;
            self.slabs
                .push_back((next, store.base(next).unwrap_or(0), buf));
            next += 1;
        }
        Ok(())
    }

    /// The vertex with global id `id`, if it lies in the window in a slab at
    /// most [`WINDOW_REACH`] from slab `z` (the same rule whatever the batch).
    fn get_near(&self, id: u64, z: usize) -> Option<&VertexRecord> {
        // The slabs' id ranges are consecutive and increasing.
        let k = self.slabs.partition_point(|s| s.1 <= id).checked_sub(1)?;
        let (slab, base, v) = &self.slabs[k];
        if slab.abs_diff(z) > WINDOW_REACH {
            return None;
        }
        v.get(usize::try_from(id - base).ok()?)
    }
}

/// The temporary zstd stream of compact triangles (12 bytes each, little endian).
struct TriangleSpool {
    file: ScratchFile,
    /// Buffered in front of zstd as well as behind it: a 12-byte write or
    /// read straight on the stream costs a zstd call per triangle.
    encoder: Option<BufWriter<zstd::Encoder<'static, BufWriter<std::fs::File>>>>,
}

impl TriangleSpool {
    fn create(store: &dyn SlabRecords) -> Result<Self> {
        let file = ScratchFile::create(store.temp_dir(), "triangles")?;
        let handle = file
            .file()
            .try_clone()
            .map_err(|e| Error::io(file.path(), e))?;
        let encoder = zstd::Encoder::new(
            BufWriter::with_capacity(1 << 16, handle),
            TRIANGLE_ZSTD_LEVEL,
        )
        .map_err(|e| Error::io(file.path(), e))?;
        Ok(TriangleSpool {
            file,
            encoder: Some(BufWriter::with_capacity(SPOOL_BUFFER, encoder)),
        })
    }

    fn push(&mut self, t: [u32; 3]) -> Result<()> {
        let mut rec = [0u8; 12];
        for (chunk, i) in rec.chunks_exact_mut(4).zip(t) {
            chunk.copy_from_slice(&i.to_le_bytes());
        }
        match self.encoder.as_mut() {
            Some(enc) => enc
                .write_all(&rec)
                .map_err(|e| Error::io(self.file.path(), e)),
            None => Err(self.closed()),
        }
    }

    /// Finishes the stream: no triangle can be pushed after it.
    fn finish(&mut self) -> Result<()> {
        let path = self.file.path().to_path_buf();
        let io = |e| Error::io(&path, e);
        let enc = self.encoder.take().ok_or_else(|| self.closed())?;
        let enc = enc.into_inner().map_err(|e| io(e.into_error()))?;
        enc.finish()
            .map_err(io)?
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        Ok(())
    }

    /// Feeds the first `n` triangles of the finished stream to `f`, from the
    /// start (it can be read more than once).
    fn for_each(&self, n: u64, f: &mut dyn FnMut([u32; 3]) -> Result<()>) -> Result<()> {
        let path = self.file.path().to_path_buf();
        let io = |e| Error::io(&path, e);
        if self.encoder.is_some() {
            return Err(Error::Other(format!(
                "{}: triangle stream read before it was finished",
                path.display()
            )));
        }
        let mut handle = self.file.file().try_clone().map_err(io)?;
        handle.seek(SeekFrom::Start(0)).map_err(io)?;
        let dec = zstd::Decoder::new(BufReader::new(handle)).map_err(io)?;
        let mut dec = BufReader::with_capacity(SPOOL_BUFFER, dec);
        let mut rec = [0u8; 12];
        for _ in 0..n {
            dec.read_exact(&mut rec).map_err(io)?;
            let w = |k: usize| u32::from_le_bytes([rec[k], rec[k + 1], rec[k + 2], rec[k + 3]]);
            f([w(0), w(4), w(8)])?;
        }
        Ok(())
    }

    fn closed(&self) -> Error {
        Error::Other(format!(
            "{}: triangle stream used after it was finished",
            self.file.path().display()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];

    #[test]
    fn four_distinct_split_in_two_keeping_orientation() {
        match triangulate_quad([10, 11, 12, 13], &SQUARE, [0; 4]) {
            QuadSplit::Two(ts) => {
                for t in ts {
                    let n = normal_z(&SQUARE, t);
                    assert!(n > 0.0, "triangle {t:?} flipped");
                }
            }
            other => panic!("expected two triangles, got {other:?}"),
        }
    }

    fn normal_z(p: &[[f32; 3]; 4], t: [usize; 3]) -> f32 {
        let (a, b, c) = (p[t[0]], p[t[1]], p[t[2]]);
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    }

    #[test]
    fn sharp_diagonal_wins_over_angles() {
        // A long thin quad: the angle rule alone would pick diagonal 0-2 here.
        let p = [[0., 0., 0.], [4., 0., 0.], [3.8, 1., 0.], [0., 1., 0.]];
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &p, [0; 4]),
            QuadSplit::Two(SPLIT_02)
        );
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &p, [0, 1, 0, 2]),
            QuadSplit::Two(SPLIT_13)
        );
        // Both diagonals sharp: back to the angle rule.
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &p, [1, 1, 1, 1]),
            QuadSplit::Two(SPLIT_02)
        );
    }

    #[test]
    fn a_folding_diagonal_is_never_chosen() {
        // A dart: corner 2 pushed in past diagonal 1-3, so triangle (1, 2, 3)
        // faces against the quad. Even with 1 and 3 sharp, the split is 0-2.
        let p = [[0., 0., 0.], [2., 0., 0.], [0.5, 0.5, 0.], [0., 2., 0.]];
        for class in [[0; 4], [0, 1, 0, 1], [1, 1, 1, 1]] {
            assert_eq!(
                triangulate_quad([0, 1, 2, 3], &p, class),
                QuadSplit::Two(SPLIT_02),
                "{class:?}"
            );
        }
        // The same dart numbered from corner 1 (the pushed corner is now 1): 1-3.
        let q = [p[1], p[2], p[3], p[0]];
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &q, [1, 0, 1, 0]),
            QuadSplit::Two(SPLIT_13)
        );
    }

    #[test]
    fn angle_rule_picks_the_fatter_split() {
        // Flat rhombus with 0-2 its long diagonal: splitting along it gives two
        // slivers (8.5°), along the short one 1-3 two fatter triangles (17°).
        let p = [[0., 0., 0.], [2., -0.3, 0.], [4., 0., 0.], [2., 0.3, 0.]];
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &p, [0; 4]),
            QuadSplit::Two(SPLIT_13)
        );
        // The same rhombus with 1-3 the long diagonal.
        let q = [[0., -0.3, 0.], [2., 0., 0.], [0., 0.3, 0.], [-2., 0., 0.]];
        assert_eq!(
            triangulate_quad([0, 1, 2, 3], &q, [0; 4]),
            QuadSplit::Two(SPLIT_02)
        );
    }

    #[test]
    fn collapsed_quads() {
        assert_eq!(
            triangulate_quad([5, 5, 6, 7], &SQUARE, [0; 4]),
            QuadSplit::One([1, 2, 3])
        );
        assert_eq!(
            triangulate_quad([5, 6, 7, 5], &SQUARE, [0; 4]),
            QuadSplit::One([0, 1, 2])
        );
        assert_eq!(
            triangulate_quad([5, 6, 6, 7], &SQUARE, [0; 4]),
            QuadSplit::One([0, 2, 3])
        );
        assert_eq!(
            triangulate_quad([5, 6, 5, 7], &SQUARE, [0; 4]),
            QuadSplit::None
        );
        assert_eq!(
            triangulate_quad([5, 5, 6, 6], &SQUARE, [0; 4]),
            QuadSplit::None
        );
        assert_eq!(
            triangulate_quad([5, 5, 5, 5], &SQUARE, [0; 4]),
            QuadSplit::None
        );
    }

    #[test]
    fn min_angle_of_right_isoceles_and_degenerate() {
        let a = min_angle([0., 0., 0.], [1., 0., 0.], [0., 1., 0.]);
        assert!((a - std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        assert_eq!(min_angle([0., 0., 0.], [0., 0., 0.], [0., 1., 0.]), 0.0);
    }

    fn slab(z: usize, tris: &[[u32; 3]]) -> SlabTriangles {
        SlabTriangles {
            z,
            triangles: tris.iter().map(|&t| (t, true)).collect(),
            ..SlabTriangles::default()
        }
    }

    #[test]
    fn same_vertex_triangles_duplicates_keep_one_and_opposite_pairs_cancel() {
        let mut s = SameVertexTriangles::default();
        // Slab 0: a triangle, its rotation (same orientation), and a lone one.
        let a = slab(0, &[[1, 2, 3], [3, 1, 2], [7, 8, 9]]);
        // Slab 2: the first triangle reversed, and the lone one reversed twice.
        let b = slab(2, &[[2, 1, 3], [9, 8, 7], [8, 7, 9]]);
        s.add(&a);
        s.add(&b);
        let fates: Vec<Fate> = [(0, 0, [1, 2, 3]), (0, 1, [3, 1, 2]), (0, 2, [7, 8, 9])]
            .into_iter()
            .chain([(2, 0, [2, 1, 3]), (2, 1, [9, 8, 7]), (2, 2, [8, 7, 9])])
            .map(|(z, i, t)| s.decide(z, i, t, true))
            .collect();
        // [1,2,3] cancels with the reversed [2,1,3]; its rotation [3,1,2] then
        // has no live partner left and no earlier live twin: it is written.
        // [7,8,9] cancels with [9,8,7]; [8,7,9] is left alone.
        assert_eq!(
            fates,
            [
                Fate::Cancelled,
                Fate::Write,
                Fate::Cancelled,
                Fate::Cancelled,
                Fate::Cancelled,
                Fate::Write
            ]
        );
        s.remove(&a);
        s.remove(&b);
        assert!(
            s.sets.is_empty(),
            "forgotten when the slabs leave the window"
        );
    }

    #[test]
    fn a_same_oriented_twin_is_a_duplicate() {
        let mut s = SameVertexTriangles::default();
        let a = slab(0, &[[4, 5, 6]]);
        let b = slab(1, &[[5, 6, 4]]);
        s.add(&a);
        s.add(&b);
        assert_eq!(s.decide(0, 0, [4, 5, 6], true), Fate::Write);
        assert_eq!(s.decide(1, 0, [5, 6, 4], true), Fate::Duplicate);
    }

    #[test]
    fn without_fold_removal_a_fold_is_written_and_a_twin_still_dropped() {
        let mut s = SameVertexTriangles::default();
        let a = slab(0, &[[4, 5, 6], [4, 6, 5]]);
        let b = slab(1, &[[5, 6, 4]]);
        s.add(&a);
        s.add(&b);
        assert_eq!(s.decide(0, 0, [4, 5, 6], false), Fate::Write);
        assert_eq!(s.decide(0, 1, [4, 6, 5], false), Fate::Write);
        assert_eq!(s.decide(1, 0, [5, 6, 4], false), Fate::Duplicate);
    }
}
