//! The library's way in: [`Extractor`], a builder that runs the whole job —
//! volume in ([`Input`]), mesh out (a file, an in-memory [`Mesh`], or any
//! [`MeshSink`]) — as `crease extract` does, and returns an [`Extraction`].
//!
//! ```no_run
//! use crease::{Extractor, Input};
//! // ISO50 isovalue, every default of `crease extract`, all cores.
//! let run = Extractor::new().to_file(Input::path("scan.nhdr"), "part.ply")?;
//! println!("isovalue {}: {} triangles", run.isovalue, run.report.mesh.triangles);
//! # Ok::<(), crease::Error>(())
//! ```

#![warn(missing_docs)]

mod input;
mod mesh;
mod step_runs;

/// The pipeline as restartable steps (plan, pass 1 per slab part, the
/// global selection, the stitch), for running one volume on many machines.
pub use crate::pipeline::steps;
pub use input::{Input, Sample, VolumeView};
pub use mesh::{graph_edges_as_mesh_ids, Mesh};

use crate::error::{Error, Result};
use crate::grad::{GradParams, GradientMode};
use crate::grid::{SliceSource, VolumeInfo};
use crate::mesh::sharp_edges::{BackgroundFinder, SharpEdgeFinder, SharpEdgeParams, SharpGraph};
use crate::mesh::{create_writer_with, MeshSink, RepairParams, WriterOptions};
use crate::pipeline::{ExtractParams, ExtractReport, Method};
use crate::progress::ProgressMode;
use crate::sharp::select::SelectParams;
use crate::sharp::{PlaneOffset, PositionParams};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Which part of the job a [`ProgressEvent`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The extra pass over the volume for the ISO50 histogram (slices).
    Histogram,
    /// Pass 1: slices read into RELIABLEGRAD and the cube stage.
    Slices,
    /// The final pass: vertices and triangles written (counted together).
    Write,
}

impl Stage {
    /// `histogram`, `slices` or `write`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Histogram => "histogram",
            Stage::Slices => "slices",
            Stage::Write => "write",
        }
    }
}

/// One progress report to [`Extractor::on_progress`]'s callback: `done` of
/// `total` units of `stage`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProgressEvent {
    /// The part of the job.
    pub stage: Stage,
    /// Units done so far.
    pub done: u64,
    /// Units in all.
    pub total: u64,
}

type ProgressFn = dyn FnMut(ProgressEvent) -> bool + Send;

/// The whole job of `crease extract`, as a builder: every option of the
/// command line, the same defaults (but quiet and with no progress display),
/// the same bytes out.
///
/// ```
/// use crease::{Extractor, Input, VolumeView};
/// // A ball of radius 6 in a 16³ f32 volume, meshed in memory at level 0.5.
/// let n = 16;
/// let data: Vec<f32> = (0..n * n * n)
///     .map(|i| {
///         let (x, y, z) = ((i % n) as f32 - 7.5, ((i / n) % n) as f32 - 7.5, (i / (n * n)) as f32 - 7.5);
///         (6.0 - (x * x + y * y + z * z).sqrt()).clamp(-1.0, 1.0) * 0.5 + 0.5
///     })
///     .collect();
/// let view = VolumeView::new(&data, [n, n, n])?;
/// let (mesh, run) = Extractor::new().iso(0.5).threads(1).to_mesh(Input::array(view))?;
/// assert_eq!(mesh.vertices.len() as u64, run.report.mesh.vertices);
/// assert!(mesh.triangles.len() > 100);
/// # Ok::<(), crease::Error>(())
/// ```
pub struct Extractor {
    iso: Option<f32>,
    spacing: Option<[f64; 3]>,
    params: ExtractParams,
    threads: usize,
    gradient_file: Option<String>,
    pad_gradient_file: bool,
    sharp_edges: Option<SharpEdgeParams>,
    progress: Option<Mutex<Box<ProgressFn>>>,
}

impl Default for Extractor {
    fn default() -> Self {
        Extractor::new()
    }
}

impl std::fmt::Debug for Extractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Extractor")
            .field("iso", &self.iso)
            .field("spacing", &self.spacing)
            .field("params", &self.params)
            .field("threads", &self.threads)
            .field("gradient_file", &self.gradient_file)
            .field("pad_gradient_file", &self.pad_gradient_file)
            .field("sharp_edges", &self.sharp_edges)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

impl Extractor {
    /// The defaults of `crease extract`: ISO50, RELIABLEGRAD + MERGESHARP,
    /// all cores, no progress display.
    pub fn new() -> Self {
        Extractor {
            iso: None,
            spacing: None,
            params: ExtractParams {
                progress: ProgressMode::Quiet,
                ..ExtractParams::default()
            },
            threads: 0,
            gradient_file: None,
            pad_gradient_file: false,
            sharp_edges: None,
            progress: None,
        }
    }

    /// The isovalue σ (`--iso V`). Without it, ISO50 (see [`Extractor::iso50`]).
    pub fn iso(mut self, iso: f32) -> Self {
        self.iso = Some(iso);
        self
    }

    /// ISO50, the default (`--iso auto`): midway between the background and
    /// material peaks of the histogram, from one extra pass over the input.
    /// Needs an input that can be read twice (a file or an array).
    pub fn iso50(mut self) -> Self {
        self.iso = None;
        self
    }

    /// Sample spacing along x, y, z, overriding the file's header or the
    /// array's (`--spacing`).
    pub fn spacing(mut self, spacing: [f64; 3]) -> Self {
        self.spacing = Some(spacing);
        self
    }

    /// The reconstruction method (`--method`; default MERGESHARP).
    pub fn method(mut self, method: Method) -> Self {
        self.params.method = method;
        self
    }

    /// RELIABLEGRAD or plain central differences (`--gradient`).
    pub fn gradient(mut self, mode: GradientMode) -> Self {
        self.params.grad.mode = mode;
        self
    }

    /// Gradients read from a file of `crease gradients` (`--gradients`)
    /// instead of computed.
    pub fn gradient_file(mut self, path: impl AsRef<Path>) -> Self {
        self.gradient_file = Some(path.as_ref().to_string_lossy().into_owned());
        self
    }

    /// Pad the gradient file with one sample of zero (rejected) gradients on
    /// every side, to match an input padded by
    /// [`PadSource`](crate::volume::pad::PadSource) (`crease extract --close`).
    pub fn pad_gradient_file(mut self, pad: bool) -> Self {
        self.pad_gradient_file = pad;
        self
    }

    /// Every RELIABLEGRAD parameter (`--mag-threshold`, `--agree-angle`, ...).
    pub fn grad_params(mut self, p: GradParams) -> Self {
        self.params.grad = p;
        self
    }

    /// Every vertex-positioning parameter (`--sv-threshold`, `--plane-offset`, ...).
    /// Also sets the selection's largest vertex offset from `far_dist` as
    /// `--far-dist` does.
    pub fn position_params(mut self, p: PositionParams) -> Self {
        self.params.select.max_linf = (0.5 + p.far_dist) as f32;
        self.params.position = p;
        self
    }

    /// Every selection parameter, corner completion among them.
    pub fn select_params(mut self, p: SelectParams) -> Self {
        self.params.select = p;
        self
    }

    /// Sharp vertices neither selected nor merged go back to their cube's
    /// crossing centroid as smooth vertices (default, as the authors' code
    /// does); `false` is `--keep-unselected-sharp`.
    pub fn unselected_to_centroid(mut self, on: bool) -> Self {
        self.params.select.unselected_to_centroid = on;
        self
    }

    /// Select and merge sharp vertices (default); `false` is `--no-merge`.
    pub fn merge(mut self, merge: bool) -> Self {
        self.params.merge = merge;
        self
    }

    /// Corner completion (default on; `--no-corner-completion`).
    pub fn corner_completion(mut self, on: bool) -> Self {
        self.params.select.corners.enabled = on;
        self
    }

    /// A selected vertex covers the cubes around its point as well as around
    /// its cube (default on; `--no-point-cover`; off under `--paper`).
    pub fn point_cover(mut self, on: bool) -> Self {
        self.params.select.cover_around_point = on;
        self
    }

    /// The final pass's repairs (fold removal, pockets, cap flips, re-splits).
    pub fn repairs(mut self, r: RepairParams) -> Self {
        self.params.repairs = r;
        self
    }

    /// The paper's method as published (`--paper`): gradient directions of
    /// central differences, planes extrapolated from
    /// their vertices, ScalarTest in index units, unweighted smooth points and
    /// ranks, every plane of the neighbourhood, singular-value threshold 0.1, smooth vertices as far out as any
    /// (`smooth_far_dist` = `far_dist`), no corner completion, covers around
    /// cubes only, and no repairs.
    /// Sets those options; later calls may change them again.
    pub fn paper(mut self) -> Self {
        let p = &mut self.params;
        p.grad.world_window = false;
        p.grad.scalar_ball = 0.0;
        p.grad.erf_fit = false;
        p.position.sv_threshold = 0.1;
        p.position.smooth_far_dist = p.position.far_dist;
        p.position.plane_offset = PlaneOffset::Vertex;
        p.position.smooth_radius = 0.0;
        p.position.rank_radius = 0.0;
        p.position.max_curvature_share = 0.0;
        p.position.min_sharp_planes = 0;
        p.position.plane_reach = 0.0;
        p.select.corners.enabled = false;
        p.select.cover_around_point = false;
        p.repairs = RepairParams::NONE;
        self
    }

    /// Worker threads (`--threads`); 0, the default, is every core. The
    /// output is the same bytes for any count.
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Memory the run may use, in bytes (`--memory-limit`); refused up front
    /// when the sliding windows cannot fit.
    pub fn memory_limit(mut self, bytes: u64) -> Self {
        self.params.memory_limit = Some(bytes);
        self
    }

    /// Folder for temporary files (chunk store, edge table, spools;
    /// `--temp-dir`); default the system's.
    pub fn temp_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.params.temp_dir = Some(dir.into());
        self
    }

    /// The built-in progress display on stderr (`--progress`; default none).
    pub fn progress_display(mut self, mode: ProgressMode) -> Self {
        self.params.progress = mode;
        self
    }

    /// Calls `f` as the work goes on: after each slice read (ISO50's pass and
    /// pass 1) and every 65,536 vertices and triangles written. Returning
    /// `false` stops the run with [`Error::Interrupted`] at the next call;
    /// nothing is written. Called from the reader's thread during the passes
    /// over the volume.
    pub fn on_progress(mut self, f: impl FnMut(ProgressEvent) -> bool + Send + 'static) -> Self {
        self.progress = Some(Mutex::new(Box::new(f)));
        self
    }

    /// Also find the sharp-edge graph (SELECTIVEFINDSHARP unless `params`
    /// says otherwise) while the mesh is written, as `crease extract --edges`
    /// does; it comes back in [`Extraction::sharp_graph`].
    pub fn sharp_edges(mut self, params: SharpEdgeParams) -> Self {
        self.sharp_edges = Some(params);
        self
    }

    /// The pipeline's parameters as they stand (the isovalue field is 0 until
    /// a run resolves it).
    pub fn params(&self) -> &ExtractParams {
        &self.params
    }

    /// Every pipeline parameter, for what the typed setters do not cover.
    pub fn params_mut(&mut self) -> &mut ExtractParams {
        &mut self.params
    }

    /// The isovalue a run on `input` would use: the one given, or ISO50
    /// (`Ok(None)` when the histogram has no two peaks to put it between).
    pub fn resolve_iso(&self, input: &Input<'_>) -> Result<Option<f32>> {
        match self.iso {
            Some(v) => Ok(Some(v)),
            None => {
                let mut tracked = Tracked {
                    inner: input.reopen_for_iso50()?,
                    stage: Stage::Histogram,
                    done: 0,
                    progress: self.progress.as_ref(),
                };
                let stats = crate::volume::stats::scan(&mut tracked)?.summary();
                Ok(stats.iso50.map(|v| v as f32))
            }
        }
    }

    /// Extracts `input` into the mesh file `path`, its format chosen by the
    /// extension (`.ply`, `.vtp`, `.stl`, `.off`, `.obj`), written atomically.
    pub fn to_file(&self, input: Input<'_>, path: impl AsRef<Path>) -> Result<Extraction> {
        let path = path.as_ref();
        let mut sink = file_sink(path, &input.name(), self.params.temp_dir.clone())?;
        let mut run = self.to_sink(input, sink.as_mut())?;
        run.output = Some(path.to_path_buf());
        Ok(run)
    }

    /// Extracts `input` into a [`Mesh`] in memory.
    pub fn to_mesh(&self, input: Input<'_>) -> Result<(Mesh, Extraction)> {
        let mut b = mesh::MeshBuilder::default();
        let run = self.to_sink(input, &mut b)?;
        Ok((b.mesh, run))
    }

    /// Extracts `input` into any [`MeshSink`] (counts, vertices, triangles,
    /// finish), e.g. a [`TeeSink`](crate::mesh::sharp_edges::TeeSink) of a
    /// file and a scorer.
    pub fn to_sink(&self, input: Input<'_>, sink: &mut dyn MeshSink) -> Result<Extraction> {
        let iso_given = self.iso.is_some();
        let isovalue = self.isovalue(&input)?;
        let params = self.run_params(isovalue);
        let (src, mut grad_src) = self.open_sources(input)?;
        let info = src.info().clone();
        let windows = crate::pipeline::memory_plan(&info.grid, &params).windows_bytes;
        let mut finder = match &self.sharp_edges {
            Some(p) => Some(BackgroundFinder::spawn(SharpEdgeFinder::new(
                SharpEdgeParams {
                    memory_budget: edge_budget(p.memory_budget, params.memory_limit, windows),
                    threads: params.threads,
                    ..p.clone()
                },
            )?)?),
            None => None,
        };
        let report = {
            let mut tracked = Tracked {
                inner: src,
                stage: Stage::Slices,
                done: 0,
                progress: self.progress.as_ref(),
            };
            let mut tee;
            let out: &mut dyn MeshSink = match finder.as_mut() {
                Some(f) => {
                    tee = crate::mesh::sharp_edges::TeeSink::new(sink, f);
                    &mut tee
                }
                None => sink,
            };
            let mut watched = WatchedSink {
                inner: out,
                progress: self.progress.as_ref(),
                done: 0,
                total: 0,
            };
            crate::pipeline::extract(
                &mut tracked,
                grad_src
                    .as_deref_mut()
                    .map(|g| g as &mut dyn crate::grid::SliceSource),
                &params,
                &mut watched,
            )?
        };
        let sharp_graph = finder.as_mut().and_then(BackgroundFinder::take_graph);
        Ok(Extraction {
            report,
            input: info,
            isovalue,
            iso50: !iso_given,
            params,
            gradient_file: self.gradient_file.clone(),
            sharp_graph,
            output: None,
        })
    }
}

impl Extractor {
    /// The isovalue of a run on `input`: the one given, or ISO50 (an error
    /// when the histogram has no two peaks).
    fn isovalue(&self, input: &Input<'_>) -> Result<f32> {
        self.resolve_iso(input)?.ok_or_else(|| {
            Error::input(
                input.name(),
                "the default isovalue (ISO50): the histogram has no two peaks \
                 (background and material) to put ISO50 between; give an isovalue",
            )
        })
    }

    /// The pipeline's parameters for a run at `iso` (the thread count resolved).
    fn run_params(&self, iso: f32) -> ExtractParams {
        ExtractParams {
            iso,
            threads: if self.threads == 0 {
                crate::pipeline::default_threads()
            } else {
                self.threads
            },
            ..self.params.clone()
        }
    }

    /// Opens `input` (with the spacing override) and the gradient file, as
    /// every run reads them; checks the spacing.
    #[allow(clippy::type_complexity)]
    fn open_sources<'a>(
        &self,
        input: Input<'a>,
    ) -> Result<(Box<dyn SliceSource + 'a>, Option<Box<dyn SliceSource>>)> {
        if let Some(s) = self.spacing {
            crate::volume::bytes::check_spacing(s)
                .map_err(|m| Error::Usage(format!("spacing: {m}")))?;
        }
        let spacing = self.spacing;
        let mut src = input.open(spacing)?;
        if let Some(s) = spacing {
            if src.info().grid.spacing != s {
                src = Box::new(Respaced::new(src, s));
            }
        }
        let info = src.info().clone();
        crate::volume::bytes::check_spacing(info.grid.spacing)
            .map_err(|m| Error::input(&info.path, m))?;
        let grad_src = match &self.gradient_file {
            Some(g) => {
                let src = crate::volume::open(g, &Default::default())?;
                Some(if self.pad_gradient_file {
                    Box::new(crate::volume::pad::PadSource::new(src, 0.0)?)
                } else {
                    src
                })
            }
            None => None,
        };
        Ok((src, grad_src))
    }
}

/// What a run did: the pipeline's report, the volume as read, the isovalue
/// and parameters used, and the sharp-edge graph when asked for.
#[derive(Clone, Debug)]
pub struct Extraction {
    /// Counts, timings and memory of every stage (architecture §3).
    pub report: ExtractReport,
    /// The input volume (its spacing after any override).
    pub input: VolumeInfo,
    /// The isovalue used.
    pub isovalue: f32,
    /// True if the isovalue is the input's ISO50.
    pub iso50: bool,
    /// The parameters the pipeline ran with.
    pub params: ExtractParams,
    /// The gradient file used instead of RELIABLEGRAD, if any.
    pub gradient_file: Option<String>,
    /// SELECTIVEFINDSHARP's graph, when [`Extractor::sharp_edges`] asked for it.
    pub sharp_graph: Option<SharpGraph>,
    /// The mesh file written, for [`Extractor::to_file`].
    pub output: Option<PathBuf>,
}

impl Extraction {
    /// The run's report as JSON: what `crease extract --report` writes
    /// (architecture §3), the sharp graph without a truth comparison.
    pub fn report_json(&self) -> serde_json::Value {
        let g = &self.input.grid;
        let r = &self.report;
        let p = &self.params;
        let mut mesh = serde_json::to_value(r.mesh).unwrap_or_default();
        if let Some(graph) = &self.sharp_graph {
            mesh["non_manifold_edges"] = graph.mesh.non_manifold_edges.into();
        }
        json!({
            "input": {"path": self.input.path, "dims": g.dims, "spacing": g.spacing,
                      "origin": g.origin, "dtype": self.input.dtype.name(),
                      "format": self.input.format},
            "output": self.output.as_ref().map(|o| o.display().to_string()),
            "isovalue": p.iso,
            "method": p.method,
            "gradient": match (&self.gradient_file, p.grad.mode) {
                (Some(_), _) => "file",
                (None, GradientMode::Reliable) => "reliable",
                (None, GradientMode::Central) => "central",
            },
            "gradient_file": self.gradient_file,
            "parameters": {
                "gradient": p.grad,
                "position": p.position,
                "select": p.select,
                "merge": p.merge,
                "repairs": p.repairs,
                "threads": p.threads,
            },
            "gradients": r.gradients,
            "mesh": mesh,
            "sharp_graph": self.sharp_graph.as_ref().map(|s| s.report_json(None)),
            "selection": r.selection,
            "nan_voxels": r.nan_voxels,
            "data_range": [r.data_min, r.data_max],
            "timings_s": r.timings_s,
            "chunk_store_bytes": r.chunk_store_bytes,
            "sharp_table_entries": r.sharp_table_entries,
            "memory": {
                "limit_bytes": r.memory_limit_bytes,
                "windows_bytes": r.window_bytes,
            },
            "peak_rss_bytes": crate::sysinfo::peak_rss_bytes(),
            "peak_rss_by_stage_bytes": r.peak_rss_after,
        })
    }
}

/// The mesh writer for `path` (format by extension) as `crease extract`
/// opens it: the STL solid named after the input file's stem, spools in
/// `temp_dir`.
pub fn file_sink(
    path: &Path,
    input_name: &str,
    temp_dir: Option<PathBuf>,
) -> Result<Box<dyn MeshSink>> {
    let options = WriterOptions {
        name: solid_name(input_name),
        temp_dir,
    };
    create_writer_with(path, &options)
}

/// The solid's name for mesh headers (`.stl`): the input's file stem without
/// a `.raw` left by `.raw.zst`/`.raw.gz`; `None` for stdin.
fn solid_name(input: &str) -> Option<String> {
    if input == "-" {
        return None;
    }
    let stem = std::path::Path::new(input).file_stem()?.to_string_lossy();
    Some(stem.strip_suffix(".raw").unwrap_or(&stem).to_string())
}

/// The sharp-edge table's budget. It fills during the final pass, after pass
/// 1's sliding windows (`windows` bytes) are freed, so it gets half their size
/// (the table's own overheads and the final pass take the other half): the
/// run's peak stays at pass 1's. Never more than its own default nor less than
/// 16 MiB; with an explicit memory limit, also at most half of what the fixed
/// part leaves.
fn edge_budget(default: u64, limit: Option<u64>, windows: u64) -> u64 {
    let floor = 16u64 << 20;
    let mut b = default.min(windows / 2).max(floor);
    if let Some(l) = limit {
        b = b.min((l.saturating_sub(crate::pipeline::BASE_MEMORY_BYTES) / 2).max(floor));
    }
    b
}

/// The error a `false` from the progress callback ends the run with.
fn interrupted() -> Error {
    Error::Interrupted("stopped by the progress callback: no output written".into())
}

/// Calls the progress callback; `Err` when it asks to stop.
fn report(progress: Option<&Mutex<Box<ProgressFn>>>, event: ProgressEvent) -> Result<()> {
    let Some(p) = progress else {
        return Ok(());
    };
    let go_on = match p.lock() {
        Ok(mut f) => f(event),
        Err(_) => false,
    };
    if go_on {
        Ok(())
    } else {
        Err(interrupted())
    }
}

/// A source that reports each slice to the progress callback.
struct Tracked<'p, 'a> {
    inner: Box<dyn SliceSource + 'a>,
    stage: Stage,
    done: u64,
    progress: Option<&'p Mutex<Box<ProgressFn>>>,
}

impl SliceSource for Tracked<'_, '_> {
    fn info(&self) -> &VolumeInfo {
        self.inner.info()
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        self.inner.next_slice(out)?;
        self.done += 1;
        let total = self.inner.info().grid.dims[2] as u64;
        report(
            self.progress,
            ProgressEvent {
                stage: self.stage,
                done: self.done,
                total,
            },
        )
    }

    /// Forwarded; `done` stays the index of the next slice.
    fn skip_slices(&mut self, n: usize, scratch: &mut [f32]) -> Result<()> {
        self.inner.skip_slices(n, scratch)?;
        self.done += n as u64;
        Ok(())
    }
}

/// A source with its spacing replaced (for sources that cannot take an
/// override when opened).
struct Respaced<'a> {
    inner: Box<dyn SliceSource + 'a>,
    info: VolumeInfo,
}

impl<'a> Respaced<'a> {
    fn new(inner: Box<dyn SliceSource + 'a>, spacing: [f64; 3]) -> Self {
        let mut info = inner.info().clone();
        info.grid.spacing = spacing;
        Respaced { inner, info }
    }
}

impl SliceSource for Respaced<'_> {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        self.inner.next_slice(out)
    }

    fn skip_slices(&mut self, n: usize, scratch: &mut [f32]) -> Result<()> {
        self.inner.skip_slices(n, scratch)
    }
}

/// Items written between two progress reports of the final pass.
const WRITE_REPORT_EVERY: u64 = 1 << 16;

/// A sink that reports the final pass to the progress callback.
struct WatchedSink<'s, 'p> {
    inner: &'s mut dyn MeshSink,
    progress: Option<&'p Mutex<Box<ProgressFn>>>,
    done: u64,
    total: u64,
}

impl WatchedSink<'_, '_> {
    fn tick(&mut self) -> Result<()> {
        self.done += 1;
        if self.done.is_multiple_of(WRITE_REPORT_EVERY) || self.done == self.total {
            report(
                self.progress,
                ProgressEvent {
                    stage: Stage::Write,
                    done: self.done,
                    total: self.total,
                },
            )?;
        }
        Ok(())
    }
}

impl MeshSink for WatchedSink<'_, '_> {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.total = n_vertices + n_triangles;
        self.inner.begin(n_vertices, n_triangles)
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.inner.vertex(pos, class)?;
        self.tick()
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.inner.triangle(t)?;
        self.tick()
    }

    fn finish(&mut self) -> Result<()> {
        if self.total == 0 {
            report(
                self.progress,
                ProgressEvent {
                    stage: Stage::Write,
                    done: 0,
                    total: 0,
                },
            )?;
        }
        self.inner.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Dtype, Endian};

    /// A box of 1000s with one-voxel ramps, `n`³ u16, x fastest.
    fn box_volume(n: usize) -> Vec<u16> {
        let c = (n as f32 - 1.0) / 2.0;
        (0..n * n * n)
            .map(|i| {
                let p = [i % n, (i / n) % n, i / (n * n)].map(|v| (v as f32 - c).abs());
                let d = (p[0] - c / 2.0).max(p[1] - c / 3.0).max(p[2] - c / 3.0);
                (1000.0 * (0.5 - d).clamp(0.0, 1.0)) as u16
            })
            .collect()
    }

    #[test]
    fn a_false_from_the_callback_stops_the_run_and_writes_nothing() {
        let data = box_volume(16);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("m.ply");
        let x = Extractor::new().iso(500.0).on_progress(|e| e.done < 3);
        let view = VolumeView::new(&data, [16; 3]).unwrap();
        let err = x.to_file(Input::array(view), &out).unwrap_err();
        assert!(matches!(err, Error::Interrupted(_)), "{err}");
        assert_eq!(err.exit_code(), 130);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn reader_array_and_mesh_agree_and_a_short_reader_is_an_error() {
        let data = box_volume(16);
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let x = Extractor::new()
            .iso(500.0)
            .threads(2)
            .spacing([1.0, 1.0, 1.5]);
        let view = VolumeView::new(&data, [16; 3]).unwrap();
        let (a, ra) = x.to_mesh(Input::array(view)).unwrap();
        let r = Input::reader(&bytes[..], [16; 3], Dtype::U16, Endian::Little);
        let (b, _) = x.to_mesh(r).unwrap();
        assert_eq!(a, b);
        assert_eq!(ra.input.grid.spacing, [1.0, 1.0, 1.5]);
        assert_eq!(ra.report.mesh.triangles as usize, a.triangles.len());
        assert!(a.vertices.iter().any(|p| p[2] > 13.0)); // z spacing 1.5 applied
        let short = Input::reader(
            &bytes[..bytes.len() - 2],
            [16; 3],
            Dtype::U16,
            Endian::Little,
        );
        let err = x.to_mesh(short).unwrap_err().to_string();
        assert!(err.contains("truncated"), "{err}");
        // A reader can be read only once: no ISO50.
        let once = Input::reader(&bytes[..], [16; 3], Dtype::U16, Endian::Little);
        let err = Extractor::new().to_mesh(once).unwrap_err().to_string();
        assert!(err.contains("can be read only once"), "{err}");
    }

    #[test]
    fn the_in_memory_mesh_is_the_file_and_iso50_is_found() {
        let data = box_volume(14);
        let dir = tempfile::tempdir().unwrap();
        let view = VolumeView::new(&data, [14; 3]).unwrap();
        let x = Extractor::new().sharp_edges(SharpEdgeParams::default());
        let (mesh, run) = x.to_mesh(Input::array(view)).unwrap();
        assert!(run.iso50);
        assert!((run.isovalue - 500.0).abs() < 30.0, "{}", run.isovalue);
        let graph = run.sharp_graph.as_ref().unwrap();
        assert_eq!(graph_edges_as_mesh_ids(graph), mesh.sharp_edges().unwrap());
        let a = dir.path().join("a.ply");
        let b = dir.path().join("b.ply");
        mesh.save(&a).unwrap();
        let view = VolumeView::new(&data, [14; 3]).unwrap();
        x.to_file(Input::array(view), &b).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(run.report_json()["sharp_graph"]["edges"], graph.edges.len());
    }
}
