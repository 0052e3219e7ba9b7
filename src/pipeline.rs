//! The streaming pipeline (architecture §2): reader thread → gradient stage →
//! cube stage → chunk store; then the global selection and the final
//! merge-and-write pass.
//!
//! ```text
//!  reader thread ──scalar slices (bounded channel)──▶ worker:
//!     scalar window (ring, ~12 slices)
//!       ├─ active-cube reach maps per slab ─▶ lazy mask: which vertices any active
//!       │                                     cube's extended neighbourhood reaches
//!       ├─ gradient slice g  (RELIABLEGRAD on the mask; ring of 8 slices)
//!       └─ cube slab c: DMC patches, vertex positions, quads ─▶ ChunkStore (zstd, disk)
//!                                          └─ sharp candidates ─▶ SharpVertexTable (RAM)
//!  select (greedy, global) ─▶ merge map ─▶ finalize: triangulate, write mesh
//! ```
//!
//! Slab c (cubes between slices c and c+1) needs gradient slices c−3 … c+4 (the
//! 8×8×8 subgrid); gradient slice g needs scalar slices g−2 … g+2, and to know
//! which of its vertices are needed, the active cubes of slabs g−4 … g+3. So the
//! worker runs about 8 slices behind the reader, and memory is a fixed number of
//! slices whatever the depth.

use crate::dmc::{SlabDmc, SlabExtractor};
use crate::error::{Error, Result};
use crate::grad::{GradParams, GradStats, GradientStage};
use crate::grid::{BitPlane, Grid, SliceSource, SliceWindow};
use crate::mesh::{
    finalize_on, ChunkStore, FinalStats, MergeMap, MeshSink, QuadRecord, RepairParams, VertexRecord,
};
use crate::progress::{Progress, ProgressMode};
use crate::sharp::select::{
    cube_key, select, SelectParams, SelectStats, SharpCandidate, SharpVertexTable,
};
use crate::sharp::{
    row_bits_from_values, CubeVertex, GradientSet, GridSamples, PositionParams, Positioner,
    RowBits, SlicePlanes, VertexFacts,
};
use crate::volume::stats::{finite_range, FiniteRange};
use crate::volume::VolumeWriter;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How the isosurface vertices are made (architecture §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// MERGESHARP: DMC, extended-neighbourhood positions, selection, merging.
    #[default]
    Mergesharp,
    /// Dual contouring after Ju et al.: one vertex per active cube from the
    /// gradient planes of its own 8 corners; no selection, no merging.
    Dc,
    /// Marching cubes: vertices on the grid edges (linear interpolation),
    /// triangles fanned from the same DMC patch loops; no gradients at all.
    Mc,
}

/// Everything `extract` needs to know besides the input.
#[derive(Clone, Debug)]
pub struct ExtractParams {
    /// The isovalue σ.
    pub iso: f32,
    /// Reconstruction method.
    pub method: Method,
    /// RELIABLEGRAD parameters (mode `Central` for the plain baseline).
    pub grad: GradParams,
    /// Vertex positioning parameters.
    pub position: PositionParams,
    /// Selection parameters.
    pub select: SelectParams,
    /// Select and merge sharp vertices (MERGESHARP); false = plain DMC vertices.
    pub merge: bool,
    /// The final pass's repairs of the merged mesh.
    pub repairs: RepairParams,
    /// Worker threads for the per-slice stages (≥ 1).
    pub threads: usize,
    /// Where the chunk store goes (system temp dir if None).
    pub temp_dir: Option<PathBuf>,
    /// Progress display.
    pub progress: ProgressMode,
    /// Bytes the run may use (`--memory-limit`); `None` = [`default_memory_limit`].
    pub memory_limit: Option<u64>,
}

impl Default for ExtractParams {
    fn default() -> Self {
        ExtractParams {
            iso: 0.0,
            method: Method::Mergesharp,
            grad: GradParams::default(),
            position: PositionParams::default(),
            select: SelectParams::default(),
            merge: true,
            repairs: RepairParams::default(),
            threads: default_threads(),
            temp_dir: None,
            progress: ProgressMode::Auto,
            memory_limit: None,
        }
    }
}

/// Slices the reader thread keeps in flight: the full channel, the buffers
/// handed back for reuse and the one being filled.
const READER_FULL: usize = 2;
const READER_SPARE: usize = 2;
const READER_SLICES: usize = READER_FULL + READER_SPARE + 1;

/// Memory of a run that does not depend on the volume: code, thread stacks and
/// pools, allocator slack, the input's mapping window
/// ([`MAP_WINDOW_BYTES`](crate::volume::bytes::MAP_WINDOW_BYTES)).
pub const BASE_MEMORY_BYTES: u64 = (32 << 20) + crate::volume::bytes::MAP_WINDOW_BYTES as u64;

/// The smallest default memory limit.
pub const MIN_DEFAULT_MEMORY_LIMIT: u64 = 512 << 20;

/// What one `extract` run needs in memory before it has seen any surface
/// (architecture §2): the sliding windows, set by the slice size alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct MemoryPlan {
    /// Vertices of one slice (nx·ny).
    pub slice_vertices: u64,
    /// Bytes per slice vertex of the windows: 4 per scalar slice (reader and
    /// scalar window), 12 per gradient slice, 2 for the masks.
    pub bytes_per_slice_vertex: u64,
    /// The windows: `slice_vertices × bytes_per_slice_vertex`.
    pub windows_bytes: u64,
    /// Windows plus [`BASE_MEMORY_BYTES`].
    pub total_bytes: u64,
}

/// The window memory of a run with `params` on `grid`.
pub fn memory_plan(grid: &Grid, params: &ExtractParams) -> MemoryPlan {
    let reach = Reach::new(params);
    let scalar_slices = (reach.scalar_capacity() + READER_SLICES) as u64;
    let grad_slices = if params.method == Method::Mc {
        0
    } else {
        reach.grad_capacity() as u64
    };
    let per = 4 * scalar_slices + 12 * grad_slices + 2;
    let n = grid.dims[0] as u64 * grid.dims[1] as u64;
    let windows = n.saturating_mul(per);
    MemoryPlan {
        slice_vertices: n,
        bytes_per_slice_vertex: per,
        windows_bytes: windows,
        total_bytes: windows.saturating_add(BASE_MEMORY_BYTES),
    }
}

/// The memory limit when none is given: twice the plan's total, at least
/// [`MIN_DEFAULT_MEMORY_LIMIT`]. What the windows leave over holds the
/// sharp-vertex table, the merge map and the sharp-edge table (which spills).
pub fn default_memory_limit(plan: &MemoryPlan) -> u64 {
    plan.total_bytes
        .saturating_mul(2)
        .max(MIN_DEFAULT_MEMORY_LIMIT)
}

/// The limit in force, what the surface-sized tables may take of it, and the
/// window plan; a usage error, naming the size needed, when the windows alone
/// do not fit.
fn check_memory(grid: &Grid, params: &ExtractParams) -> Result<(u64, u64, MemoryPlan)> {
    let plan = memory_plan(grid, params);
    let limit = params
        .memory_limit
        .unwrap_or_else(|| default_memory_limit(&plan));
    if plan.total_bytes > limit {
        return Err(Error::Usage(format!(
            "--memory-limit {} is too small for {}x{} slices: the sliding windows need {} \
             ({} bytes per slice voxel x {} + {} fixed); give at least {}",
            format_bytes(limit),
            grid.dims[0],
            grid.dims[1],
            format_bytes(plan.total_bytes),
            plan.bytes_per_slice_vertex,
            plan.slice_vertices,
            format_bytes(BASE_MEMORY_BYTES),
            format_bytes(plan.total_bytes.div_ceil(1 << 20) << 20),
        )));
    }
    Ok((limit, limit - plan.total_bytes, plan))
}

/// Bytes as the command line writes them (`300M`, `2.5G`).
pub fn format_bytes(b: u64) -> String {
    const G: f64 = (1u64 << 30) as f64;
    const M: f64 = (1u64 << 20) as f64;
    if b as f64 >= G {
        format!("{:.1}G", b as f64 / G)
    } else {
        format!("{}M", (b as f64 / M).ceil() as u64)
    }
}

/// All cores of the machine (at least 1).
pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Wall-clock seconds per stage (architecture §3 `timings_s`).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Timings {
    /// Reading and decoding the input (reader thread).
    pub read: f64,
    /// RELIABLEGRAD (or reading the gradient file).
    pub gradients: f64,
    /// DMC and vertex positions.
    pub positions: f64,
    /// Global selection of sharp vertices.
    pub select: f64,
    /// Merge map, triangulation and writing the mesh.
    pub merge_write: f64,
    /// The whole run.
    pub total: f64,
}

/// Counts of the mesh stage (architecture §3 `mesh`).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct MeshCounts {
    /// Vertices written.
    pub vertices: u64,
    /// Triangles written.
    pub triangles: u64,
    /// Written vertices classed sharp edge.
    pub sharp_edge_vertices: u64,
    /// Written vertices classed sharp corner.
    pub sharp_corner_vertices: u64,
    /// Sharp vertices selected.
    pub selected: u64,
    /// DMC vertices merged into a selected one.
    pub merged: u64,
    /// Triangles dropped because merging made them degenerate.
    pub degenerate_removed: u64,
    /// Triangles dropped as duplicates.
    pub duplicate_removed: u64,
    /// Triangles dropped because merging folded them over another quad or
    /// doubled a quad into a zero-volume pocket.
    pub fold_removed: u64,
    /// Caps (sliver triangles along a sharp edge) flipped with their neighbour.
    pub cap_flips: u64,
    /// Pockets (three triangles fanned around a merged vertex beside its own
    /// fan) replaced by their base triangle.
    pub pockets_closed: u64,
    /// Quads split along their other diagonal where merging made the first a
    /// non-manifold edge.
    pub resplits: u64,
    /// Active cubes (cubes with a bipolar edge).
    pub active_cubes: u64,
    /// DMC vertices before merging.
    pub dmc_vertices: u64,
    /// Quads before triangulation.
    pub quads: u64,
    /// Cubes whose least-squares point fell back (fewer singular values or centroid).
    pub fallbacks: u64,
}

/// What `extract` measured.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ExtractReport {
    /// RELIABLEGRAD counts (over the lazily computed vertices).
    pub gradients: GradStats,
    /// Mesh counts.
    pub mesh: MeshCounts,
    /// Selection details.
    pub selection: SelectStats,
    /// NaN or infinite samples seen (treated as below the isovalue).
    pub nan_voxels: u64,
    /// Smallest finite sample.
    pub data_min: Option<f64>,
    /// Largest finite sample.
    pub data_max: Option<f64>,
    /// Timings.
    pub timings_s: Timings,
    /// Bytes the chunk store took on disk.
    pub chunk_store_bytes: u64,
    /// Entries of the sharp-vertex table.
    pub sharp_table_entries: u64,
    /// The memory limit in force (`--memory-limit` or its default).
    pub memory_limit_bytes: u64,
    /// The process's peak RSS at the end of each stage (peaks only grow, so a
    /// stage's own need shows as the step from the stage before).
    pub peak_rss_after: StageRss,
    /// What the sliding windows take of it ([`MemoryPlan::windows_bytes`]).
    pub window_bytes: u64,
}

/// Peak resident memory (bytes) at the end of pass 1, the selection and the
/// final pass (`peak_rss_by_stage_bytes` in the report).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StageRss {
    /// Reading, RELIABLEGRAD, DMC and positions.
    pub pass1: u64,
    /// Global selection and the merge map.
    pub select: u64,
    /// Merging, triangulation and writing (and sharp edges, if asked for).
    pub merge_write: u64,
}

/// Slices read by the reader thread, with the time spent reading.
struct ReadSlice {
    data: Vec<f32>,
    /// Its finite range and count of non-finite samples.
    range: FiniteRange,
    /// `data ≥ iso` as a bit plane, when the reader was asked to classify.
    above: Option<BitPlane>,
}

/// Runs `f` with a reader thread streaming `src`'s slices through a bounded
/// channel; `f` receives them in order. With `classify` = `Some(iso)` the
/// reader also classifies each slice against the isovalue
/// ([`BitPlane::set_above`]) off the consumer's thread. Returns `f`'s result
/// and the read time.
fn with_reader<T>(
    src: &mut dyn SliceSource,
    classify: Option<f32>,
    f: impl FnOnce(&mut dyn FnMut() -> Result<ReadSlice>, &dyn Fn(Vec<f32>)) -> Result<T>,
) -> Result<(T, f64)> {
    let info = src.info().clone();
    let n = info.grid.slice_len() * info.components;
    let [nx, ny, nz] = info.grid.dims;
    let (full_tx, full_rx) = crossbeam_channel::bounded::<Result<ReadSlice>>(READER_FULL);
    let (empty_tx, empty_rx) = crossbeam_channel::bounded::<Vec<f32>>(READER_SPARE);
    std::thread::scope(|scope| {
        let reader = scope.spawn(move || {
            let mut busy = Duration::ZERO;
            for _ in 0..nz {
                let mut buf = empty_rx.try_recv().unwrap_or_else(|_| vec![0f32; n]);
                let t0 = Instant::now();
                let r = src.next_slice(&mut buf);
                busy += t0.elapsed();
                let msg = r.map(|()| {
                    let range = finite_range(&buf);
                    let above = classify.map(|iso| {
                        let mut plane = BitPlane::new(nx, ny);
                        plane.set_above(&buf, iso);
                        plane
                    });
                    ReadSlice {
                        data: buf,
                        range,
                        above,
                    }
                });
                let failed = msg.is_err();
                if full_tx.send(msg).is_err() || failed {
                    break;
                }
            }
            busy.as_secs_f64()
        });
        let mut next = || -> Result<ReadSlice> {
            full_rx
                .recv()
                .map_err(|_| Error::Other("the reader stopped early".into()))?
        };
        let give_back = |v: Vec<f32>| {
            let _ = empty_tx.try_send(v);
        };
        let out = f(&mut next, &give_back);
        drop(full_rx);
        let read = reader.join().unwrap_or(0.0);
        out.map(|o| (o, read))
    })
}

/// `crease gradients`: RELIABLEGRAD at every vertex, written slice by slice.
pub fn compute_gradients(
    src: &mut dyn SliceSource,
    params: &GradParams,
    threads: usize,
    writer: &mut VolumeWriter,
    progress: ProgressMode,
) -> Result<(GradStats, Timings)> {
    params.validate()?;
    let t_all = Instant::now();
    let info = src.info().clone();
    check_scalar(&info.path, info.components)?;
    let grid = info.grid;
    let nz = grid.dims[2];
    let mut stage = GradientStage::new(grid, *params, threads)?;
    let mut window = SliceWindow::<f32>::new(grid.slice_len(), params.window_capacity(), nz);
    let mut out = vec![[0f32; 3]; grid.slice_len()];
    let mut flat = vec![0f32; 3 * grid.slice_len()];
    let mut stats = GradStats::default();
    let mut t_grad = Duration::ZERO;
    let bar = Progress::new(progress, "gradients", nz as u64, "slices");
    let reach = params.reach();
    let ((), read) = with_reader(src, None, |next, give_back| {
        let mut g = 0usize;
        for t in 0..nz {
            let s = next()?;
            window.push(&s.data);
            give_back(s.data);
            while g < nz && (t >= (g + reach).min(nz - 1)) {
                let t0 = Instant::now();
                stage.compute_slice(&window, g, None, &mut out, &mut stats)?;
                t_grad += t0.elapsed();
                for (f, v) in flat.chunks_exact_mut(3).zip(&out) {
                    f.copy_from_slice(v);
                }
                writer.write_slice(&flat)?;
                bar.inc(1);
                g += 1;
            }
        }
        Ok(())
    })?;
    bar.finish();
    let timings = Timings {
        read,
        gradients: t_grad.as_secs_f64(),
        total: t_all.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    Ok((stats, timings))
}

fn check_scalar(path: &str, components: usize) -> Result<()> {
    if components != 1 {
        return Err(Error::input(
            path,
            format!(
                "expected a scalar volume, found {components} values per voxel (a gradient file?)"
            ),
        ));
    }
    Ok(())
}

/// Where the gradients of the cube stage come from.
enum GradientSource<'a> {
    /// Computed lazily by RELIABLEGRAD (or central differences).
    Computed(Box<GradientStage>),
    /// Read from a `crease gradients` (or the authors') file, slice by slice.
    File(&'a mut dyn SliceSource, Vec<f32>),
}

/// The window geometry of one run: how far each stage reaches.
#[derive(Clone, Copy, Debug)]
struct Reach {
    /// Cube c reads vertices c+lo ..= c+hi (per axis) for its planes.
    lo: i64,
    hi: i64,
    /// RELIABLEGRAD reads scalar slices g−grad ..= g+grad.
    grad: usize,
}

impl Reach {
    fn new(params: &ExtractParams) -> Self {
        let (behind, ahead) = params.position.window_reach();
        Reach {
            lo: -(behind as i64),
            hi: ahead as i64,
            grad: params.grad.reach(),
        }
    }
    /// The last scalar slice needed before gradient slice g can be computed.
    fn scalars_for_grad(&self, g: usize) -> usize {
        g + self.grad.max((1 - self.lo) as usize)
    }
    /// Scalar window capacity.
    fn scalar_capacity(&self) -> usize {
        let behind = (-self.lo).max(2) as usize;
        let ahead = self.hi as usize + self.grad.max((1 - self.lo) as usize);
        behind + ahead + 2
    }
    fn grad_capacity(&self) -> usize {
        (self.hi - self.lo + 1) as usize
    }
}

/// Slices a [`WindowSamples`] resolves once per slab: the subgrid's z-range
/// (8 for the default 8×8×8 neighbourhood), with room for larger subgrids.
const RESOLVED_SLICES: usize = crate::sharp::MAX_MERGE_SUBGRID;

/// One z-slice of both windows: its scalars and its gradients.
type SlicePair<'a> = (&'a [f32], &'a [[f32; 3]]);

/// GridSamples over the pipeline's windows.
///
/// A slab's cubes read only the slices of their subgrid, z = c+lo ..= c+hi:
/// their scalar and gradient slices are looked up in the rings once per slab
/// ([`WindowSamples::resolve`]), so a sample costs an index, not a ring-slot
/// division and a range assertion. Slices outside that range (or not held)
/// take the ring path, with its checks.
struct WindowSamples<'a> {
    dims: [usize; 3],
    scalars: &'a SliceWindow<f32>,
    gradients: &'a SliceWindow<[f32; 3]>,
    /// Ring of (slice z, sample ≥ iso) planes covering the scalar window.
    above: &'a [(usize, BitPlane)],
    /// Ring of (slice z, usable gradient) planes covering the gradient window.
    usable: &'a [(usize, BitPlane)],
    /// The isovalue `above` was classified with.
    iso: f32,
    /// z of `resolved[0]`.
    z0: i64,
    /// Slices z0 + k (on the grid and held by both windows), else `None`.
    resolved: [Option<SlicePair<'a>>; RESOLVED_SLICES],
}

impl<'a> WindowSamples<'a> {
    /// Samples over the windows, with no slice resolved yet.
    fn new(
        dims: [usize; 3],
        scalars: &'a SliceWindow<f32>,
        gradients: &'a SliceWindow<[f32; 3]>,
        above: &'a [(usize, BitPlane)],
        usable: &'a [(usize, BitPlane)],
        iso: f32,
    ) -> Self {
        WindowSamples {
            dims,
            scalars,
            gradients,
            above,
            usable,
            iso,
            z0: 0,
            resolved: [None; RESOLVED_SLICES],
        }
    }

    /// Resolves slices `z0 .. z0 + RESOLVED_SLICES` that both windows hold.
    fn resolve(mut self, z0: i64) -> Self {
        self.z0 = z0;
        let (s, g) = (self.scalars.range(), self.gradients.range());
        for (k, r) in self.resolved.iter_mut().enumerate() {
            let z = z0 + k as i64;
            *r = (z >= 0 && s.contains(&(z as usize)) && g.contains(&(z as usize)))
                .then(|| {
                    self.scalars
                        .get(z as isize)
                        .zip(self.gradients.get(z as isize))
                })
                .flatten();
        }
        self
    }

    /// The resolved slices holding z, if z was resolved.
    #[inline]
    fn slices(&self, z: isize) -> Option<SlicePair<'a>> {
        let k = (z as i64).wrapping_sub(self.z0);
        if (0..RESOLVED_SLICES as i64).contains(&k) {
            self.resolved[k as usize]
        } else {
            None
        }
    }

    #[inline]
    fn index(&self, v: [i64; 3]) -> Option<(isize, usize)> {
        let [nx, ny, nz] = self.dims;
        if v[0] < 0 || v[1] < 0 || v[2] < 0 {
            return None;
        }
        let (x, y, z) = (v[0] as usize, v[1] as usize, v[2] as usize);
        if x >= nx || y >= ny || z >= nz {
            return None;
        }
        Some((z as isize, x + nx * y))
    }
}

impl GridSamples for WindowSamples<'_> {
    fn bit_planes(&self, z: i64, iso: f32) -> Option<SlicePlanes<'_>> {
        if z < 0 || z as usize >= self.dims[2] || iso.to_bits() != self.iso.to_bits() {
            return None;
        }
        let z = z as usize;
        let above = &self.above[z % self.above.len()];
        let usable = &self.usable[z % self.usable.len()];
        (above.0 == z && usable.0 == z).then_some(SlicePlanes {
            above: &above.1,
            usable: &usable.1,
        })
    }

    fn row_bits(&self, start: [i64; 3], n: usize, iso: f32) -> RowBits {
        let (y, ny) = (start[1], self.dims[1] as i64);
        match self.bit_planes(start[2], iso) {
            Some(p) if (0..ny).contains(&y) => p.row_bits(start[0], y as usize, n),
            Some(_) => RowBits::default(),
            None => row_bits_from_values(self, start, n, iso),
        }
    }

    #[inline]
    fn scalar(&self, v: [i64; 3]) -> Option<f32> {
        let (z, i) = self.index(v)?;
        match self.slices(z) {
            Some((s, _)) => Some(s[i]),
            None => self.scalars.get(z).map(|s| s[i]),
        }
    }

    #[inline]
    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]> {
        let (z, i) = self.index(v)?;
        match self.slices(z) {
            Some((_, g)) => Some(g[i]),
            None => self.gradients.get(z).map(|g| g[i]),
        }
    }

    fn row(&self, start: [i64; 3], scalars: &mut [f32], gradients: &mut [[f32; 3]]) -> u32 {
        let len = scalars.len().min(gradients.len()).min(32);
        let [nx, ny, nz] = self.dims;
        let (y, z) = (start[1], start[2]);
        if y < 0 || z < 0 || y as usize >= ny || z as usize >= nz || len == 0 {
            return 0;
        }
        let x0 = start[0].max(0);
        let x1 = (start[0] + len as i64).min(nx as i64);
        if x1 <= x0 {
            return 0;
        }
        let (Some(s), Some(g)) = (self.scalars.get(z as isize), self.gradients.get(z as isize))
        else {
            return 0;
        };
        let base = nx * y as usize;
        let off = (x0 - start[0]) as usize;
        let cnt = (x1 - x0) as usize;
        scalars[off..off + cnt].copy_from_slice(&s[base + x0 as usize..base + x1 as usize]);
        gradients[off..off + cnt].copy_from_slice(&g[base + x0 as usize..base + x1 as usize]);
        let ones = if cnt >= 32 {
            u32::MAX
        } else {
            (1u32 << cnt) - 1
        };
        ones << off
    }
}

/// Per-slab bookkeeping kept for the next slab and for the merge map.
#[derive(Default)]
struct SlabCubes {
    z: usize,
    /// (cell = x + nx·y, first vertex id, number of vertices), sorted by cell.
    cubes: Vec<(u32, u64, u8)>,
}

impl SlabCubes {
    fn first_id(&self, cell: u32) -> Option<(u64, u8)> {
        self.cubes
            .binary_search_by_key(&cell, |c| c.0)
            .ok()
            .map(|i| (self.cubes[i].1, self.cubes[i].2))
    }
}

/// A cube near a sharp candidate: the only cubes the merge map can touch.
#[derive(Clone, Copy)]
struct NearCube {
    key: u64,
    first: u64,
    n: u8,
}

/// The whole extraction: pass 1 over the volume, selection, final pass.
///
/// `gradients`, if given, is a gradient file (3 components, same dims) used
/// instead of computing RELIABLEGRAD.
pub fn extract(
    src: &mut dyn SliceSource,
    mut gradients: Option<&mut dyn SliceSource>,
    params: &ExtractParams,
    sink: &mut dyn MeshSink,
) -> Result<ExtractReport> {
    let t_all = Instant::now();
    let info = src.info().clone();
    check_scalar(&info.path, info.components)?;
    if !params.iso.is_finite() {
        return Err(Error::Usage(format!(
            "the isovalue must be a finite number, got {}",
            params.iso
        )));
    }
    params.grad.validate()?;
    let grid = info.grid;
    if let Some(g) = gradients.as_deref() {
        let gi = g.info();
        if gi.components != 3 || gi.grid.dims != grid.dims {
            return Err(Error::input(
                &gi.path,
                format!(
                    "a gradient file must hold 3 values per voxel on the input's grid {:?}; it has {} on {:?}",
                    grid.dims, gi.components, gi.grid.dims
                ),
            ));
        }
    }
    let mut position = params.position;
    if params.method == Method::Dc {
        position.gradient_set = GradientSet::CubeCorners;
    }
    let run_params = ExtractParams {
        position,
        ..params.clone()
    };
    #[allow(clippy::explicit_auto_deref)]
    let file: Option<&mut dyn SliceSource> = match gradients.as_mut() {
        Some(g) => Some(&mut **g),
        None => None,
    };
    let (limit, table_budget, plan) = check_memory(&grid, &run_params)?;
    let mut pass = Pass1::new(grid, &run_params, file)?;
    pass.records.table_budget = table_budget;
    pass.report.memory_limit_bytes = limit;
    pass.report.window_bytes = plan.windows_bytes;
    let nz = grid.dims[2];
    let bar = Progress::new(params.progress, "pass 1", nz as u64, "slices");
    let ((), read) = with_reader(src, Some(params.iso), |next, give_back| {
        for t in 0..nz {
            let s = next()?;
            pass.report.nan_voxels += s.range.non_finite;
            if s.range.min <= s.range.max {
                let (lo, hi) = (s.range.min as f64, s.range.max as f64);
                pass.report.data_min = Some(pass.report.data_min.map_or(lo, |m| m.min(lo)));
                pass.report.data_max = Some(pass.report.data_max.map_or(hi, |m| m.max(hi)));
            }
            give_back(pass.push_scalars(s.data, s.above));
            pass.advance(t + 1 == nz)?;
            bar.inc(1);
        }
        Ok(())
    })?;
    bar.finish();
    pass.flush_records()?;
    pass.records.finish_near(nz.saturating_sub(2));
    // Only the store, the table and the near cubes outlive pass 1: the windows
    // are freed before the final pass allocates its own.
    // (A `let Pass1 { .., .. } = pass` would keep the other fields alive to the
    // end of the function: the block drops them here.)
    let (store, table, near, mut report, pool) = {
        let p = pass;
        let mut report = p.report;
        report.mesh = p.records.mesh;
        (
            p.records.store,
            p.records.table,
            p.records.near,
            report,
            p.pool,
        )
    };
    report.timings_s.read = read;
    report.peak_rss_after.pass1 = crate::sysinfo::peak_rss_bytes();

    // Global selection (paper Section 5).
    let t_sel = Instant::now();
    let merge_map = if params.merge && params.method == Method::Mergesharp {
        let mut sp = params.select;
        sp.corners.threads = params.threads.max(1);
        let selection = select(&table, grid.dims, &sp);
        report.selection = selection.stats;
        report.mesh.selected = selection.selected.len() as u64;
        build_merge_map(&selection, &near, &grid)?
    } else {
        MergeMap::new()
    };
    report.mesh.merged = merge_map.sources().count() as u64;
    report.timings_s.select = t_sel.elapsed().as_secs_f64();
    report.peak_rss_after.select = crate::sysinfo::peak_rss_bytes();
    report.sharp_table_entries = table.len() as u64;
    report.chunk_store_bytes = store.stored_bytes();
    drop((table, near));

    let t_fin = Instant::now();
    let mut counting = ClassCounter {
        inner: sink,
        edge: 0,
        corner: 0,
    };
    let fin: FinalStats = finalize_on(
        &store,
        &merge_map,
        &mut counting,
        pool.as_deref(),
        params.repairs,
    )?;
    report.mesh.vertices = fin.vertices;
    report.mesh.triangles = fin.triangles;
    report.mesh.degenerate_removed = fin.degenerate_removed;
    report.mesh.duplicate_removed = fin.duplicate_removed;
    report.mesh.fold_removed = fin.fold_removed;
    report.mesh.cap_flips = fin.cap_flips;
    report.mesh.pockets_closed = fin.pockets_closed;
    report.mesh.resplits = fin.resplits;
    report.mesh.sharp_edge_vertices = counting.edge;
    report.mesh.sharp_corner_vertices = counting.corner;
    report.timings_s.merge_write = t_fin.elapsed().as_secs_f64();
    report.peak_rss_after.merge_write = crate::sysinfo::peak_rss_bytes();
    report.timings_s.total = t_all.elapsed().as_secs_f64();
    Ok(report)
}

/// The merge map: every vertex of a covered cube → the covering selected
/// vertex; completed corners moved to their point, as corners; unselected,
/// uncovered candidates (if the selection lists them) moved back to their
/// crossing centroid, as smooth vertices.
fn build_merge_map(
    selection: &crate::sharp::select::Selection,
    near: &[NearCube],
    grid: &Grid,
) -> Result<MergeMap> {
    let mut pairs = Vec::new();
    for c in near {
        if let Some(&target) = selection.cover.get(&c.key) {
            for id in c.first..c.first + c.n as u64 {
                if id != target {
                    pairs.push((id, target));
                }
            }
        }
    }
    let world = |&(id, u): &(u64, [f32; 3])| {
        let w = grid.world(u.map(f64::from));
        (id, [w[0] as f32, w[1] as f32, w[2] as f32])
    };
    let mut moved: Vec<(u64, [f32; 3])> = selection.moved.iter().map(world).collect();
    let mut classes: Vec<(u64, u8)> = moved
        .iter()
        .map(|m| (m.0, crate::mesh::CLASS_CORNER))
        .collect();
    for m in selection.unselected.iter().map(world) {
        classes.push((m.0, crate::mesh::CLASS_SMOOTH));
        moved.push(m);
    }
    MergeMap::from_pairs(pairs, classes)?.with_moves(moved)
}

/// A world-space direction as a unit direction in τ-space (0 stays 0).
fn unit_direction(grid: &Grid, d: [f64; 3]) -> [f32; 3] {
    let u = [0, 1, 2].map(|k| d[k] / grid.spacing[k]);
    let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    if n > 0.0 && n.is_finite() {
        u.map(|c| (c / n) as f32)
    } else {
        [0.0; 3]
    }
}

/// Counts sharp classes on their way to the real sink.
struct ClassCounter<'a> {
    inner: &'a mut dyn MeshSink,
    edge: u64,
    corner: u64,
}

impl MeshSink for ClassCounter<'_> {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.inner.begin(n_vertices, n_triangles)
    }
    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        match class {
            1 => self.edge += 1,
            2 => self.corner += 1,
            _ => {}
        }
        self.inner.vertex(pos, class)
    }
    fn triangle(&mut self, v: [u32; 3]) -> Result<()> {
        self.inner.triangle(v)
    }
    fn finish(&mut self) -> Result<()> {
        self.inner.finish()
    }
}

/// State of pass 1 (the slab loop).
struct Pass1<'a> {
    grid: Grid,
    params: ExtractParams,
    reach: Reach,
    scalars: SliceWindow<f32>,
    grads: SliceWindow<[f32; 3]>,
    source: GradientSource<'a>,
    /// Per slab (ring): which vertices of a slice the slab's active cubes reach.
    reach_maps: Vec<(usize, BitPlane)>,
    /// Per scalar slice in the window (ring): sample ≥ iso.
    above: Vec<(usize, BitPlane)>,
    /// Per gradient slice in the window (ring): the gradient is usable.
    usable: Vec<(usize, BitPlane)>,
    /// Scratch: the active cubes of the slab being scanned.
    active: BitPlane,
    /// The lazy RELIABLEGRAD mask of the gradient slice being computed.
    mask_bits: BitPlane,
    next_grad: usize,
    next_slab: usize,
    loaded: usize,
    extractor: SlabExtractor,
    dmc: SlabDmc,
    /// DMC of the next slab, computed while this slab's cubes were positioned.
    next_dmc: SlabDmc,
    /// `next_dmc` holds slab `dmc.z + 1`.
    next_ready: bool,
    positioners: Vec<Positioner>,
    /// One crossing cache per worker thread (see [`VertexFacts`]).
    facts: Vec<std::sync::Mutex<VertexFacts>>,
    /// Marching cubes edge-id maps (x, y edges of two slices, z edges), lazily.
    mc: Vec<Vec<u64>>,
    /// The worker pool of gradients, positions and the final pass (None with
    /// one thread).
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    /// Records of the positioned slabs (chunk store, sharp-vertex table).
    records: Records,
    /// The positioned slab whose records are not written yet, with its DMC
    /// and positions.
    pending: Option<usize>,
    done_dmc: SlabDmc,
    done_results: Vec<Vec<CubeVertex>>,
    report: ExtractReport,
    results: Vec<Vec<CubeVertex>>,
}

impl<'a> Pass1<'a> {
    fn new(
        grid: Grid,
        params: &ExtractParams,
        file: Option<&'a mut dyn SliceSource>,
    ) -> Result<Self> {
        let reach = Reach::new(params);
        let nz = grid.dims[2];
        let n = grid.slice_len();
        let threads = params.threads.max(1);
        // One pool for the gradient rows and the cube positions (and the final
        // pass): the stages alternate, and a second pool's idle workers would
        // spin on the cores the busy one needs.
        let pool = if threads > 1 {
            Some(std::sync::Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("crease-worker-{i}"))
                    .build()
                    .map_err(|e| {
                        Error::Other(format!("cannot start {threads} worker threads: {e}"))
                    })?,
            ))
        } else {
            None
        };
        let source = match file {
            Some(f) => GradientSource::File(f, vec![0f32; 3 * n]),
            None => GradientSource::Computed(Box::new(GradientStage::with_pool(
                grid,
                params.grad,
                pool.clone(),
            )?)),
        };
        let positioner = Positioner::new(grid, params.iso, params.position)?;
        // Work units per slab: a few per thread so uneven rows balance.
        let chunks = if threads > 1 { 32 * threads } else { 1 };
        let maps = (reach.hi - reach.lo + 2) as usize;
        let plane = || BitPlane::new(grid.dims[0], grid.dims[1]);
        Ok(Pass1 {
            grid,
            params: params.clone(),
            reach,
            scalars: SliceWindow::new(n, reach.scalar_capacity(), nz),
            grads: SliceWindow::new(n, reach.grad_capacity(), nz),
            source,
            reach_maps: (0..maps).map(|_| (usize::MAX, plane())).collect(),
            above: (0..reach.scalar_capacity())
                .map(|_| (usize::MAX, plane()))
                .collect(),
            usable: (0..reach.grad_capacity())
                .map(|_| (usize::MAX, plane()))
                .collect(),
            active: plane(),
            mask_bits: plane(),
            next_grad: 0,
            next_slab: 0,
            loaded: 0,
            extractor: SlabExtractor::new(grid.dims, params.iso)?,
            dmc: SlabDmc::default(),
            next_dmc: SlabDmc::default(),
            next_ready: false,
            positioners: vec![positioner; chunks],
            facts: (0..threads).map(|_| Default::default()).collect(),
            mc: Vec::new(),
            pool,
            records: Records {
                grid,
                dc: params.method == Method::Dc,
                candidates: params.merge && params.method == Method::Mergesharp,
                store: ChunkStore::create(params.temp_dir.as_deref())?,
                table: SharpVertexTable::new(),
                next_id: 0,
                prev: SlabCubes::default(),
                cur: SlabCubes::default(),
                near_sets: Default::default(),
                near: Vec::new(),
                mesh: MeshCounts::default(),
                vertices: Vec::new(),
                quads: Vec::new(),
                table_budget: u64::MAX,
            },
            pending: None,
            done_dmc: SlabDmc::default(),
            done_results: vec![Vec::new(); chunks],
            report: ExtractReport::default(),
            results: vec![Vec::new(); chunks],
        })
    }

    fn nz(&self) -> usize {
        self.grid.dims[2]
    }

    /// Adds the next scalar slice (`above`: its classification, if the reader
    /// made it) and the reach map of the slab it completes; returns the
    /// window's evicted buffer for the reader to fill next.
    fn push_scalars(&mut self, data: Vec<f32>, above: Option<BitPlane>) -> Vec<f32> {
        let z = self.loaded;
        let slot = z % self.above.len();
        self.above[slot].0 = z;
        match above.filter(|p| p.dims() == self.above[slot].1.dims()) {
            Some(plane) => self.above[slot].1 = plane,
            None => self.above[slot].1.set_above(&data, self.params.iso),
        }
        let old = self.scalars.push_owned(data);
        self.loaded += 1;
        if z >= 1 {
            self.compute_reach_map(z - 1);
        }
        old
    }

    /// Marks the vertices of a slice that the extended neighbourhoods of slab
    /// s's active cubes reach in x and y (offsets lo ..= hi from each cube).
    fn compute_reach_map(&mut self, s: usize) {
        let ring = self.above.len();
        let (a, b) = (&self.above[s % ring].1, &self.above[(s + 1) % ring].1);
        self.active.set_active_cubes(a, b);
        let slot = s % self.reach_maps.len();
        let map = &mut self.reach_maps[slot];
        map.0 = s;
        map.1.set_reach(&self.active, self.reach.lo, self.reach.hi);
    }

    /// Runs every cube slab and gradient slice whose inputs are now available,
    /// never computing a gradient slice the gradient window could not keep until
    /// the slabs that need it are done.
    fn advance(&mut self, at_end: bool) -> Result<()> {
        let nz = self.nz();
        let last_loaded = self.loaded - 1;
        loop {
            let c = self.next_slab;
            if c + 1 < nz {
                let need_grad = (c as i64 + self.reach.hi).min(nz as i64 - 1) as usize;
                let need_scalar = (c + 2).min(nz - 1);
                if self.next_grad > need_grad && (at_end || last_loaded >= need_scalar) {
                    self.slab(c)?;
                    self.next_slab += 1;
                    continue;
                }
            }
            let g = self.next_grad;
            let room = (g as i64) <= c as i64 + self.reach.hi;
            let ready = at_end || last_loaded >= self.reach.scalars_for_grad(g).min(nz - 1);
            if g < nz && room && ready {
                self.gradient_slice(g)?;
                self.next_grad += 1;
                continue;
            }
            return Ok(());
        }
    }

    /// Computes (or reads) gradient slice g, only where an active cube can reach.
    fn gradient_slice(&mut self, g: usize) -> Result<()> {
        let t0 = Instant::now();
        let nz = self.nz();
        // Lazy mask: OR of the reach maps of slabs g−hi ..= g−lo.
        let first = (g as i64 - self.reach.hi).max(0) as usize;
        let last = ((g as i64 - self.reach.lo) as usize).min(nz - 2);
        self.mask_bits.clear();
        for s in first..=last {
            let (sz, map) = &self.reach_maps[s % self.reach_maps.len()];
            debug_assert_eq!(*sz, s, "reach map of slab {s} missing");
            if *sz == s {
                self.mask_bits.or_with(map);
            }
        }
        // Marching cubes needs no gradients.
        let any = self.mask_bits.any() && self.params.method != Method::Mc;
        let mask = &self.mask_bits;
        let stats = &mut self.report.gradients;
        let scalars = &self.scalars;
        let result: Result<()> = match &mut self.source {
            GradientSource::Computed(stage) => self.grads.push_with(|out| {
                if any {
                    stage.compute_slice(scalars, g, Some(mask), out, stats)
                } else {
                    out.fill([0.0; 3]);
                    Ok(())
                }
            }),
            GradientSource::File(f, buf) => {
                f.next_slice(buf)?;
                self.grads.push_with(|out| {
                    for (o, v) in out.iter_mut().zip(buf.chunks_exact(3)) {
                        *o = [v[0], v[1], v[2]];
                    }
                    Ok(())
                })
            }
        };
        result?;
        if let Some(slice) = self.grads.get(g as isize) {
            let slot = g % self.usable.len();
            self.usable[slot].0 = g;
            match &self.source {
                // Computed lazily: only masked vertices can have a gradient.
                GradientSource::Computed(_) if !any => self.usable[slot].1.clear(),
                GradientSource::Computed(_) => self.usable[slot]
                    .1
                    .set_usable_masked(slice, &self.mask_bits),
                GradientSource::File(..) => self.usable[slot].1.set_usable(slice),
            }
        }
        self.report.timings_s.gradients += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Cube slab c: DMC and positions; its vertex ids, quads and sharp
    /// candidates are written while slab c + 1 is positioned
    /// ([`Pass1::position_cubes`]), or by [`Pass1::flush_records`] after the
    /// last slab.
    fn slab(&mut self, c: usize) -> Result<()> {
        let t0 = Instant::now();
        if self.next_ready && self.next_dmc.z == c {
            std::mem::swap(&mut self.dmc, &mut self.next_dmc);
        } else {
            let planes = planes_around(&self.above, c);
            self.extractor
                .extract_classified(&self.scalars, &planes, c, &mut self.dmc)?;
        }
        self.next_ready = false;
        if self.params.method == Method::Mc {
            self.mc_slab(c)?;
            self.report.timings_s.positions += t0.elapsed().as_secs_f64();
            return Ok(());
        }
        self.position_cubes(c)?;
        std::mem::swap(&mut self.dmc, &mut self.done_dmc);
        std::mem::swap(&mut self.results, &mut self.done_results);
        self.pending = Some(c);
        self.report.timings_s.positions += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Writes the records of the last positioned slab, if not written yet.
    fn flush_records(&mut self) -> Result<()> {
        let t0 = Instant::now();
        if let Some(c) = self.pending.take() {
            self.records.write(c, &self.done_dmc, &self.done_results)?;
        }
        self.report.timings_s.positions += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Marching cubes on slab c: one vertex per bipolar grid edge at its linear
    /// crossing, each DMC patch loop fanned into triangles. Edge ids live in
    /// per-slice maps, so an edge shared with the slab below keeps its vertex.
    fn mc_slab(&mut self, c: usize) -> Result<()> {
        use crate::dmc::{CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS};
        let [nx, ny, _] = self.grid.dims;
        let n = nx * ny;
        if self.mc.is_empty() {
            self.mc = vec![vec![u64::MAX; n]; 5];
        }
        // Maps: [x-edges, y-edges] of slice c, the same of slice c+1, z-edges c→c+1.
        let (lo, hi) = if c.is_multiple_of(2) { (0, 2) } else { (2, 0) };
        for m in [hi, hi + 1, 4] {
            self.mc[m].fill(u64::MAX);
        }
        if c == 0 {
            self.mc[lo].fill(u64::MAX);
            self.mc[lo + 1].fill(u64::MAX);
        }
        self.records.vertices.clear();
        self.records.quads.clear();
        let iso = self.params.iso;
        for cube in &self.dmc.cubes {
            let patches = cube.case.patches();
            for p in 0..cube.patches as usize {
                let mut ids = [0u64; 12];
                let lp = patches.patch_loop(p);
                for (k, &e) in lp.iter().enumerate() {
                    let [a, b] = EDGE_CORNERS[e as usize];
                    let axis = EDGE_AXIS[e as usize] as usize;
                    let o = CORNER_OFFSETS[a as usize].map(|v| v as usize);
                    let v = [
                        cube.cube[0] as usize + o[0],
                        cube.cube[1] as usize + o[1],
                        cube.cube[2] as usize + o[2],
                    ];
                    let map = match axis {
                        2 => 4,
                        _ => axis + if v[2] == c { lo } else { hi },
                    };
                    let cell = v[0] + nx * v[1];
                    if self.mc[map][cell] == u64::MAX {
                        let ob = CORNER_OFFSETS[b as usize].map(|v| v as usize);
                        let w = [
                            cube.cube[0] as usize + ob[0],
                            cube.cube[1] as usize + ob[1],
                            cube.cube[2] as usize + ob[2],
                        ];
                        let sv = self
                            .scalars
                            .get(v[2] as isize)
                            .map_or(f32::NAN, |s| s[cell]);
                        let sw = self
                            .scalars
                            .get(w[2] as isize)
                            .map_or(f32::NAN, |s| s[w[0] + nx * w[1]]);
                        let t = ((iso - sv) as f64 / (sw - sv) as f64).clamp(0.0, 1.0);
                        let t = if t.is_finite() { t } else { 0.5 };
                        let mut idx = [v[0] as f64, v[1] as f64, v[2] as f64];
                        idx[axis] += t;
                        let pw = self.grid.world(idx);
                        self.mc[map][cell] = self.records.next_id;
                        self.records.next_id += 1;
                        self.records.vertices.push(VertexRecord {
                            pos: [pw[0] as f32, pw[1] as f32, pw[2] as f32],
                            class: 0,
                        });
                    }
                    ids[k] = self.mc[map][cell];
                }
                for k in 1..lp.len() - 1 {
                    self.records.quads.push(QuadRecord {
                        v: [ids[0], ids[k], ids[k + 1], ids[k + 1]],
                    });
                }
            }
        }
        self.records.mesh.active_cubes += self.dmc.cubes.len() as u64;
        self.records.mesh.dmc_vertices += self.records.vertices.len() as u64;
        self.records.mesh.quads += self.records.quads.len() as u64;
        self.records
            .store
            .write_slab(c, &self.records.vertices, &self.records.quads)
    }

    /// Positions every active cube of the slab, split across threads by
    /// contiguous runs of cubes (deterministic: each cube's result depends only
    /// on the data). Meanwhile, on the same pool, DMC runs on slab c + 1 if its
    /// slices are loaded (DMC only reads scalars), and the records of the slab
    /// positioned before (c − 1) are written, so neither is a serial step
    /// between two parallel ones. Errors come in the order the serial steps
    /// would meet them: slab c − 1's records first.
    fn position_cubes(&mut self, c: usize) -> Result<()> {
        let nz = self.nz();
        let ahead = c + 2 < nz && self.loaded > (c + 3).min(nz - 1);
        let samples = WindowSamples::new(
            self.grid.dims,
            &self.scalars,
            &self.grads,
            &self.above,
            &self.usable,
            self.params.iso,
        )
        .resolve(c as i64 + self.reach.lo);
        let dc = self.params.method == Method::Dc;
        let cubes = &self.dmc.cubes;
        let (results, positioners) = (&mut self.results, &mut self.positioners);
        let facts = &self.facts;
        let (extractor, scalars, next) = (&mut self.extractor, &self.scalars, &mut self.next_dmc);
        let planes = planes_around(&self.above, c + 1);
        let mut extract_next = || -> Result<()> {
            if ahead {
                extractor.extract_classified(scalars, &planes, c + 1, next)?;
            }
            Ok(())
        };
        let (records, pending) = (&mut self.records, self.pending.take());
        let (done_dmc, done_results) = (&self.done_dmc, &self.done_results);
        let mut write_pending = || -> Result<()> {
            match pending {
                Some(p) => records.write(p, done_dmc, done_results),
                None => Ok(()),
            }
        };
        let (placed, (extracted, written)) = match self.pool.as_ref() {
            Some(pool) if cubes.len() >= 64 => pool.install(|| {
                rayon::join(
                    || position_chunks(cubes, &samples, results, positioners, facts, dc, true),
                    || rayon::join(extract_next, write_pending),
                )
            }),
            _ => {
                let written = write_pending();
                (
                    position_chunks(cubes, &samples, results, positioners, facts, dc, false),
                    (extract_next(), written),
                )
            }
        };
        written?;
        placed?;
        extracted?;
        self.next_ready = ahead;
        Ok(())
    }
}

/// The bit planes of slices z − 2 ..= z + 2 that the ring `above` holds: what
/// DMC on slab z reads ([`SlabExtractor::extract_classified`]).
fn planes_around(above: &[(usize, BitPlane)], z: usize) -> [Option<&BitPlane>; 5] {
    std::array::from_fn(|k| {
        let zk = (z + k).checked_sub(SlabExtractor::WINDOW_BEHIND)?;
        let (at, plane) = &above[zk % above.len()];
        (*at == zk).then_some(plane)
    })
}

/// Pass-1 output of the positioned slabs, written slab by slab in z order:
/// vertex ids, vertex and quad records (to the chunk store), the sharp-vertex
/// table and the cubes near its candidates. Its own struct so that slab c − 1's
/// records are written on the pool while slab c's cubes are positioned.
struct Records {
    grid: Grid,
    /// Dual contouring: one vertex per cube whatever its patches.
    dc: bool,
    /// Sharp candidates go to the table (MERGESHARP with merging).
    candidates: bool,
    store: ChunkStore,
    table: SharpVertexTable,
    next_id: u64,
    prev: SlabCubes,
    cur: SlabCubes,
    /// Candidate cells dilated by one cube, per slab (ring of 3).
    near_sets: [(usize, HashSet<u32>); 3],
    near: Vec<NearCube>,
    /// The report's mesh counts of pass 1.
    mesh: MeshCounts,
    vertices: Vec<VertexRecord>,
    quads: Vec<QuadRecord>,
    /// Bytes the sharp-vertex table and the near-cube list may take.
    table_budget: u64,
}

impl Records {
    /// Slab c's records from its DMC cubes and quads and its cubes' positions
    /// (`results`, in cube order across the entries).
    fn write(&mut self, c: usize, dmc: &SlabDmc, results: &[Vec<CubeVertex>]) -> Result<()> {
        let nx = self.grid.dims[0];
        // Vertex ids and records.
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.cur.z = c;
        self.cur.cubes.clear();
        self.vertices.clear();
        let dc = self.dc;
        let candidates = self.candidates;
        let mut near_cells = Vec::new();
        let mut results = results.iter().flat_map(|r| r.iter());
        for cube in &dmc.cubes {
            let cell = cube.cube[0] + (nx as u32) * cube.cube[1];
            let first = self.next_id;
            let nverts = if dc { 1 } else { cube.patches };
            self.cur.cubes.push((cell, first, nverts));
            let mut head = None;
            for _ in 0..nverts {
                let v = results.next().ok_or_else(|| {
                    Error::Other("internal: fewer positions than vertices".into())
                })?;
                head.get_or_insert(*v);
                let class = if nverts == 1 { v.class.sharp_flag() } else { 0 };
                self.vertices.push(VertexRecord {
                    pos: [
                        v.position[0] as f32,
                        v.position[1] as f32,
                        v.position[2] as f32,
                    ],
                    class,
                });
                if v.fell_back() {
                    self.mesh.fallbacks += 1;
                }
            }
            if let Some(v) = head.filter(|v| candidates && nverts == 1 && v.is_candidate()) {
                let u = self.grid.to_unit(v.position);
                let x0 = self.grid.to_unit(v.centroid);
                self.table.push(SharpCandidate {
                    vertex: first,
                    cube: cube.cube,
                    corner: v.rank >= 3,
                    linf: v.linf_dist as f32,
                    unit_pos: [u[0] as f32, u[1] as f32, u[2] as f32],
                    edge_dir: unit_direction(&self.grid, v.edge_dir),
                    centroid: x0.map(|c| c as f32),
                });
                near_cells.push(cell);
            }
            self.next_id += nverts as u64;
        }
        self.mesh.active_cubes += dmc.cubes.len() as u64;
        // Quads: patch refs → vertex ids (slabs c−1 and c).
        self.quads.clear();
        for q in &dmc.quads {
            let mut v = [0u64; 4];
            for (k, p) in q.iter().enumerate() {
                let cell = p.cube[0] + (nx as u32) * p.cube[1];
                let slab = if p.cube[2] as usize == c {
                    &self.cur
                } else {
                    &self.prev
                };
                let (first, n) = slab
                    .first_id(cell)
                    .filter(|_| slab.z == p.cube[2] as usize)
                    .ok_or_else(|| {
                        Error::Other(format!(
                            "internal: quad refers to inactive cube {:?}",
                            p.cube
                        ))
                    })?;
                v[k] = first + if n == 1 { 0 } else { p.patch as u64 };
            }
            self.quads.push(QuadRecord { v });
        }
        self.mesh.dmc_vertices += self.vertices.len() as u64;
        self.mesh.quads += self.quads.len() as u64;
        self.store.write_slab(c, &self.vertices, &self.quads)?;
        self.update_near(c, &near_cells);
        self.check_table_budget(c)?;
        Ok(())
    }

    /// An error, not an unbounded allocation, when the surface-sized tables
    /// outgrow what the memory limit leaves beside the windows.
    fn check_table_budget(&self, c: usize) -> Result<()> {
        let used = (self.table.len() * std::mem::size_of::<SharpCandidate>()
            + self.near.len() * std::mem::size_of::<NearCube>()) as u64;
        if used <= self.table_budget {
            return Ok(());
        }
        Err(Error::Other(format!(
            "the sharp-vertex table outgrew the memory limit at slice {c}: {} candidates and \
             {} near cubes take {}, the limit leaves {} beside the windows; raise --memory-limit",
            self.table.len(),
            self.near.len(),
            format_bytes(used),
            format_bytes(self.table_budget)
        )))
    }

    /// Remembers which cubes lie next to a sharp candidate, so the merge map
    /// can be built without keeping every cube.
    fn update_near(&mut self, c: usize, cells: &[u32]) {
        let nx = self.grid.dims[0] as i64;
        let ny = self.grid.dims[1] as i64;
        for dz in [-1i64, 0, 1] {
            let s = c as i64 + dz;
            if s < 0 {
                continue;
            }
            let slot = (s as usize) % 3;
            if self.near_sets[slot].0 != s as usize {
                self.near_sets[slot] = (s as usize, HashSet::new());
            }
            let set = &mut self.near_sets[slot].1;
            for &cell in cells {
                let (x, y) = (cell as i64 % nx, cell as i64 / nx);
                for yy in (y - 1).max(0)..=(y + 1).min(ny - 2) {
                    for xx in (x - 1).max(0)..=(x + 1).min(nx - 2) {
                        set.insert((xx + nx * yy) as u32);
                    }
                }
            }
        }
        if c >= 1 {
            self.finish_near(c - 1);
        }
    }

    /// Slab s's near set is complete (slabs s−1, s, s+1 are done): keep its
    /// cubes that lie in it.
    fn finish_near(&mut self, s: usize) {
        let slab = if self.prev.z == s {
            &self.prev
        } else if self.cur.z == s {
            &self.cur
        } else {
            return;
        };
        let slot = s % 3;
        if self.near_sets[slot].0 != s || self.near_sets[slot].1.is_empty() {
            return;
        }
        let set = &self.near_sets[slot].1;
        let plane = (self.grid.dims[0] * self.grid.dims[1]) as u64;
        for &(cell, first, n) in &slab.cubes {
            if set.contains(&cell) {
                let nx = self.grid.dims[0] as u32;
                let key = cube_key([cell % nx, cell / nx, s as u32], self.grid.dims);
                debug_assert_eq!(key, cell as u64 + plane * s as u64);
                self.near.push(NearCube { key, first, n });
            }
        }
        self.near_sets[slot].1.clear();
    }
}

/// Positions `cubes` into `results` (one run of cubes per entry, the same
/// split for any thread count's order of completion); in parallel on the
/// current rayon pool when `parallel`.
fn position_chunks(
    cubes: &[crate::dmc::ActiveCube],
    samples: &WindowSamples<'_>,
    results: &mut [Vec<CubeVertex>],
    positioners: &mut [Positioner],
    facts: &[std::sync::Mutex<VertexFacts>],
    dc: bool,
    parallel: bool,
) -> Result<()> {
    let work = |pos: &mut Positioner,
                chunk: &[crate::dmc::ActiveCube],
                out: &mut Vec<CubeVertex>|
     -> Result<()> {
        // This worker's cache (only this thread locks it).
        let slot = rayon::current_thread_index().unwrap_or(0) % facts.len().max(1);
        let mut guard = facts
            .get(slot)
            .map(|f| f.lock().unwrap_or_else(|e| e.into_inner()));
        for cube in chunk {
            let idx = [
                cube.cube[0] as i64,
                cube.cube[1] as i64,
                cube.cube[2] as i64,
            ];
            if cube.patches == 1 || dc {
                out.push(pos.position_with(samples, idx, guard.as_deref_mut())?);
            } else {
                let patches = cube.case.patches();
                for p in 0..cube.patches as usize {
                    let x = pos.patch_centroid(samples, idx, patches.patch_loop(p))?;
                    out.push(smooth_vertex(x));
                }
            }
        }
        Ok(())
    };
    // Entries beyond the last one used must not hold a previous slab's results.
    for r in results.iter_mut() {
        r.clear();
    }
    if !parallel || results.len() <= 1 {
        return work(&mut positioners[0], cubes, &mut results[0]);
    }
    let per = chunk_len(cubes.len(), results.len());
    cubes
        .par_chunks(per)
        .zip(results.par_iter_mut())
        .zip(positioners.par_iter_mut())
        .try_for_each(|((chunk, out), pos)| work(pos, chunk, out))
}

fn chunk_len(n: usize, threads: usize) -> usize {
    if threads <= 1 || n < 64 {
        n.max(1)
    } else {
        n.div_ceil(threads).max(1)
    }
}

fn smooth_vertex(x: [f64; 3]) -> CubeVertex {
    CubeVertex {
        position: x,
        class: crate::sharp::VertexClass::Smooth,
        rank: 0,
        linf_dist: 0.0,
        edge_dir: [0.0; 3],
        num_gradients: 0,
        singular_values: [0.0; 3],
        fallback: crate::sharp::Fallback::None,
        centroid: x,
    }
}
