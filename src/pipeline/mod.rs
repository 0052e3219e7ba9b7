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

// One file per pass: the memory plan, the reader thread, pass 1 (the slab
// loop), and the merge map between the selection and the final pass. The
// public items are re-exported here, at their old paths.
mod memory;
mod merge;
mod pass1;
mod reader;
pub mod steps;

use memory::*;
pub use memory::{
    default_memory_limit, memory_plan, MemoryPlan, BASE_MEMORY_BYTES, MIN_DEFAULT_MEMORY_LIMIT,
};
use merge::*;
use pass1::*;
use reader::*;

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
    /// Merged vertices copied for a second fan of triangles (two sheets merged
    /// onto one edge, which had four triangles).
    pub unpinched: u64,
    /// Vertices left out because fold removal took their last triangles.
    pub orphans_removed: u64,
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
    let ((), read) = with_reader(src, 0, None, |next, give_back| {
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

/// The whole extraction: pass 1 over the volume, selection, final pass.
///
/// `gradients`, if given, is a gradient file (3 components, same dims) used
/// instead of computing RELIABLEGRAD. These are the steps of
/// [`crate::pipeline::steps`] in one process, the volume one slab part:
/// the same pass 1, selection and final pass, with the records in a
/// temporary chunk store instead of a part file.
pub fn extract(
    src: &mut dyn SliceSource,
    gradients: Option<&mut dyn SliceSource>,
    params: &ExtractParams,
    sink: &mut dyn MeshSink,
) -> Result<ExtractReport> {
    let t_all = Instant::now();
    let info = src.info().clone();
    let run_params = check_run(&info, gradients.as_deref(), params)?;
    let grid = info.grid;
    let store = RecordStore::Chunks(ChunkStore::create(params.temp_dir.as_deref())?);
    let owned = 0..grid.dims[2].saturating_sub(1);
    let out = run_pass1(src, gradients, &run_params, owned, store)?;
    let RecordStore::Chunks(store) = out.store else {
        return Err(Error::Other("internal: pass 1 lost its chunk store".into()));
    };
    let mut report = out.report;
    let entries = select_entries(&out.table, &out.near, &grid, params, &mut report)?;
    drop(out.table);
    drop(out.near);
    let merge_map = entries.build()?;
    report.mesh.merged = merge_map.sources().count() as u64;
    report.peak_rss_after.select = crate::sysinfo::peak_rss_bytes();
    report.chunk_store_bytes = store.stored_bytes();
    final_pass(
        &store,
        &merge_map,
        sink,
        out.pool.as_deref(),
        params,
        &mut report,
    )?;
    report.timings_s.total = t_all.elapsed().as_secs_f64();
    Ok(report)
}

/// The checks of every run before pass 1 (a scalar input, a finite isovalue,
/// valid gradient parameters, a gradient file on the same grid); returns the
/// parameters pass 1 runs with (dual contouring positions from the cube's
/// own corners).
fn check_run(
    info: &crate::grid::VolumeInfo,
    gradients: Option<&dyn SliceSource>,
    params: &ExtractParams,
) -> Result<ExtractParams> {
    check_scalar(&info.path, info.components)?;
    if !params.iso.is_finite() {
        return Err(Error::Usage(format!(
            "the isovalue must be a finite number, got {}",
            params.iso
        )));
    }
    params.grad.validate()?;
    let grid = info.grid;
    if let Some(gi) = gradients.map(|g| g.info()) {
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
    Ok(ExtractParams {
        position,
        ..params.clone()
    })
}

/// What pass 1 leaves for the selection and the final pass.
struct Pass1Output {
    /// The vertex and quad records of the owned slabs.
    store: RecordStore,
    /// The owned slabs' sharp candidates, in slab order.
    table: SharpVertexTable,
    /// The owned slabs' cubes near a candidate.
    near: Vec<NearCube>,
    /// Pass 1's counts (of the counted slices and owned slabs).
    report: ExtractReport,
    /// The worker pool, for the final pass.
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

/// Pass 1 over the cube slabs `owned` (all of them for `extract`, a slab
/// part's for the steps): reads the slices they and their halo need, runs
/// RELIABLEGRAD, DMC and the vertex positions, and writes the owned slabs'
/// records to `store`. `params` are [`check_run`]'s.
fn run_pass1(
    src: &mut dyn SliceSource,
    mut gradients: Option<&mut dyn SliceSource>,
    params: &ExtractParams,
    owned: std::ops::Range<usize>,
    store: RecordStore,
) -> Result<Pass1Output> {
    let grid = src.info().grid;
    #[allow(clippy::explicit_auto_deref)]
    let file: Option<&mut dyn SliceSource> = match gradients.as_mut() {
        Some(g) => Some(&mut **g),
        None => None,
    };
    let (limit, table_budget, plan) = check_memory(&grid, params)?;
    let mut pass = Pass1::new(grid, params, file, store, owned)?;
    pass.records.table_budget = table_budget;
    pass.report.memory_limit_bytes = limit;
    pass.report.window_bytes = plan.windows_bytes;
    let nz = grid.dims[2];
    let slices = pass.span.slices;
    let counted = pass.span.counted.clone();
    let skip = pass.span.first_read;
    let bar = Progress::new(params.progress, "pass 1", slices as u64, "slices");
    let ((), read) = with_reader(src, skip, Some(params.iso), |next, give_back| {
        // Slices before the span's first read feed nothing the part keeps
        // (see `Span::first_read`): zeros stand in for them, unread.
        let mut zeros = Vec::new();
        for t in 0..skip.min(slices) {
            let data = if zeros.len() == grid.slice_len() {
                std::mem::take(&mut zeros)
            } else {
                vec![0f32; grid.slice_len()]
            };
            let below = BitPlane::new(grid.dims[0], grid.dims[1]);
            zeros = pass.push_scalars(data, Some(below));
            pass.advance(t + 1 == nz)?;
            bar.inc(1);
        }
        for t in skip.min(slices)..slices {
            let s = next()?;
            if counted.contains(&t) {
                count_samples(&mut pass.report, &s.range);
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
    if pass.next_slab < pass.span.positioned.end {
        return Err(Error::Other(format!(
            "internal: pass 1 stopped at slab {} of {:?}",
            pass.next_slab, pass.span.positioned
        )));
    }
    // Only the store, the table and the near cubes outlive pass 1: the windows
    // are freed before the final pass allocates its own.
    let p = pass;
    let mut report = p.report;
    report.mesh = p.records.mesh;
    report.timings_s.read = read;
    report.peak_rss_after.pass1 = crate::sysinfo::peak_rss_bytes();
    Ok(Pass1Output {
        store: p.records.store,
        table: p.records.table,
        near: p.records.near,
        report,
        pool: p.pool,
    })
}

/// The rayon pool of `threads` workers (`None` for one).
fn worker_pool(threads: usize) -> Result<Option<std::sync::Arc<rayon::ThreadPool>>> {
    if threads <= 1 {
        return Ok(None);
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("crease-worker-{i}"))
        .build()
        .map(|p| Some(std::sync::Arc::new(p)))
        .map_err(|e| Error::Other(format!("cannot start {threads} worker threads: {e}")))
}

/// Adds one slice's non-finite count and finite range to the report.
fn count_samples(report: &mut ExtractReport, range: &FiniteRange) {
    report.nan_voxels += range.non_finite;
    if range.min <= range.max {
        let (lo, hi) = (range.min as f64, range.max as f64);
        report.data_min = Some(report.data_min.map_or(lo, |m| m.min(lo)));
        report.data_max = Some(report.data_max.map_or(hi, |m| m.max(hi)));
    }
}

/// The global selection (paper Section 5) over the whole volume's sharp
/// candidates, and the merge map's entries it gives; its counts go into
/// `report`. Without merging (or for DC and MC) the map is empty.
fn select_entries(
    table: &SharpVertexTable,
    near: &[NearCube],
    grid: &Grid,
    params: &ExtractParams,
    report: &mut ExtractReport,
) -> Result<MergeEntries> {
    let t_sel = Instant::now();
    let entries = if params.merge && params.method == Method::Mergesharp {
        let mut sp = params.select;
        sp.corners.threads = params.threads.max(1);
        let selection = select(table, grid.dims, &sp);
        report.selection = selection.stats;
        report.mesh.selected = selection.selected.len() as u64;
        merge_entries(&selection, near, grid)
    } else {
        MergeEntries::default()
    };
    report.sharp_table_entries = table.len() as u64;
    report.timings_s.select = t_sel.elapsed().as_secs_f64();
    Ok(entries)
}

/// The final pass over `store` under `map` into `sink`; its counts go into
/// `report`.
fn final_pass(
    store: &dyn crate::mesh::finalize::SlabRecords,
    map: &MergeMap,
    sink: &mut dyn MeshSink,
    pool: Option<&rayon::ThreadPool>,
    params: &ExtractParams,
    report: &mut ExtractReport,
) -> Result<()> {
    let t_fin = Instant::now();
    let mut counting = ClassCounter {
        inner: sink,
        edge: 0,
        corner: 0,
    };
    let fin: FinalStats = finalize_on(store, map, &mut counting, pool, params.repairs)?;
    report.mesh.vertices = fin.vertices;
    report.mesh.triangles = fin.triangles;
    report.mesh.degenerate_removed = fin.degenerate_removed;
    report.mesh.duplicate_removed = fin.duplicate_removed;
    report.mesh.fold_removed = fin.fold_removed;
    report.mesh.cap_flips = fin.cap_flips;
    report.mesh.pockets_closed = fin.pockets_closed;
    report.mesh.resplits = fin.resplits;
    report.mesh.unpinched = fin.unpinched;
    report.mesh.orphans_removed = fin.orphans_removed;
    report.mesh.sharp_edge_vertices = counting.edge;
    report.mesh.sharp_corner_vertices = counting.corner;
    report.timings_s.merge_write = t_fin.elapsed().as_secs_f64();
    report.peak_rss_after.merge_write = crate::sysinfo::peak_rss_bytes();
    Ok(())
}
