//! [`GradientStage`]: RELIABLEGRAD slice by slice along z, with the ring of
//! central-difference slices, the vertex mask of lazy mode and row-parallelism.
//!
//! Computing gradient slice z:
//! 1. make sure the central differences of slices z−1 and z are in the ring
//!    (3 slots, tagged by z; when sliding along z they already are);
//! 2. cut the rows into chunks that the stage's thread pool works through.
//!    A chunk first computes slice z+1's central differences for its own rows
//!    (the only part of them its rows read) into the ring's free slot, then,
//!    per row, AngleTest's agreement counts for the whole row at once (a loop
//!    that vectorises), then classifies every vertex with [`decide`]
//!    (magnitude, AngleTest, ScalarTest). Chunks write disjoint rows and
//!    return counts, which are summed, so the output does not depend on the
//!    thread count. One parallel pass per slice: on a machine where waking
//!    the pool costs tens of microseconds, that matters.

use super::angle_test::{agree_counts_row, angle_test, widen, AngleRule, GradRow};
use super::block::{Cube, Scalars};
use super::central::{central_at, central_rows, to_world};
use super::erf_fit::erf_fit_direction;
use super::scalar_test::{scalar_test, ScalarRule, ScalarScratch};
use super::{GradOutcome, GradParams, GradStats, GradientMode};
use crate::error::{Error, Result};
use crate::grid::{BitPlane, Grid, SliceWindow};
use rayon::prelude::*;
use rayon::ThreadPool;
use std::sync::Arc;

/// Everything a vertex classification needs, precomputed from the parameters.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Consts {
    pub angle: AngleRule,
    pub scalar: ScalarRule,
    pub mode: GradientMode,
    /// Scalar slices read either side of z ([`GradParams::reach`]).
    pub reach: usize,
    pub spacing: [f64; 3],
    /// Directions of reliable gradients from the blurred-step fit
    /// ([`GradParams::erf_fit`]; never for plain central differences).
    pub erf_fit: bool,
}

impl Consts {
    /// Validates `params` and the grid spacing, and precomputes the rules.
    pub fn new(grid: &Grid, params: &GradParams) -> Result<Self> {
        params.validate()?;
        if !grid.spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(Error::Usage(format!(
                "grid spacing must be positive and finite on every axis, got {:?}",
                grid.spacing
            )));
        }
        Ok(Consts {
            angle: AngleRule::new(
                params.mag_threshold,
                params.agree_angle_deg,
                params.min_agree,
            ),
            scalar: ScalarRule {
                plane: params.plane_dist,
                predict: params.predict_dist,
                r: params.subgrid_radius(),
                radii: params.scalar_radii(grid.spacing),
                metric: params.scalar_metric(grid.spacing),
                ball: (params.scalar_ball > 0.0).then_some(params.scalar_ball),
                simd: super::simd_available(),
            },
            mode: params.mode,
            reach: params.reach(),
            spacing: grid.spacing,
            erf_fit: params.erf_fit && params.mode == GradientMode::Reliable,
        })
    }
}

/// Checks that `window` belongs to `grid` and holds every on-grid scalar slice
/// z−reach ..= z+reach.
pub(crate) fn check_window(
    window: &SliceWindow<f32>,
    grid: &Grid,
    z: usize,
    reach: usize,
) -> Result<()> {
    let nz = grid.dims[2];
    if window.slice_len() != grid.slice_len() || window.depth() != nz {
        return Err(Error::Other(format!(
            "scalar window of {} samples × {} slices does not match grid {:?}",
            window.slice_len(),
            window.depth(),
            grid.dims
        )));
    }
    if z >= nz {
        return Err(Error::Other(format!(
            "gradient slice {z} is outside the grid's {nz} slices"
        )));
    }
    let (lo, hi) = (z.saturating_sub(reach), (z + reach).min(nz - 1));
    let held = window.range();
    if !(held.contains(&lo) && held.contains(&hi)) {
        return Err(Error::Other(format!(
            "gradient slice {z} needs scalar slices {lo}..={hi}, the window holds {held:?}"
        )));
    }
    Ok(())
}

/// RELIABLEGRAD at one vertex, paper Figure 4: `g` its τ-space central
/// difference; `agreeing` (AngleTest) and then `predicting` (ScalarTest) judge
/// it, each asked only if still needed.
#[inline]
pub(crate) fn decide(
    g: [f32; 3],
    agreeing: impl FnOnce([f64; 3], f64) -> bool,
    predicting: impl FnOnce([f64; 3], f64) -> bool,
    c: &Consts,
) -> GradOutcome {
    let (gv, n2) = widen(g);
    if !c.angle.is_nonzero(n2) {
        return GradOutcome::ZeroMagnitude;
    }
    if c.mode == GradientMode::Central {
        return GradOutcome::Reliable;
    }
    if !agreeing(gv, n2) {
        return GradOutcome::FailedAngleTest;
    }
    if !predicting(gv, n2) {
        return GradOutcome::FailedScalarTest;
    }
    GradOutcome::Reliable
}

/// The output value for an outcome: the world gradient if kept, else zero.
/// With [`Consts::erf_fit`] a kept gradient takes the direction `fitted`
/// gives (if any, and not against it) at its own magnitude.
#[inline]
fn output(
    g: [f32; 3],
    outcome: GradOutcome,
    c: &Consts,
    fitted: impl FnOnce() -> Option<[f64; 3]>,
) -> [f32; 3] {
    match outcome {
        GradOutcome::Reliable => {
            let w = to_world(g, c.spacing);
            match c.erf_fit.then(fitted).flatten() {
                Some(d) => oriented(w, d),
                None => w,
            }
        }
        _ => [0.0; 3],
    }
}

/// `w`'s magnitude along unit direction `d`; `w` itself where `d` points
/// against it (the fit is then not of this gradient's face).
fn oriented(w: [f32; 3], d: [f64; 3]) -> [f32; 3] {
    let w64 = w.map(f64::from);
    let dot = w64[0] * d[0] + w64[1] * d[1] + w64[2] * d[2];
    if dot <= 0.0 {
        return w;
    }
    let mag = (w64[0] * w64[0] + w64[1] * w64[1] + w64[2] * w64[2]).sqrt();
    d.map(|c| (c * mag) as f32)
}

/// The single-vertex path: central differences computed from the scalars.
pub(crate) fn vertex_from_scalars(
    sc: &Scalars,
    i: usize,
    j: usize,
    c: &Consts,
) -> ([f32; 3], GradOutcome) {
    let [nx, ny, _] = sc.dims();
    let Some(g) = central_at(sc, i, j, 0) else {
        return ([0.0; 3], GradOutcome::ZeroMagnitude);
    };
    let agreeing = |gv: [f64; 3], n2: f64| {
        let neighbours = [
            (i > 0).then(|| central_at(sc, i - 1, j, 0)).flatten(),
            (i + 1 < nx).then(|| central_at(sc, i + 1, j, 0)).flatten(),
            (j > 0).then(|| central_at(sc, i, j - 1, 0)).flatten(),
            (j + 1 < ny).then(|| central_at(sc, i, j + 1, 0)).flatten(),
            central_at(sc, i, j, -1),
            central_at(sc, i, j, 1),
        ];
        angle_test(gv, n2, &neighbours, &c.angle)
    };
    let predicting = |gv: [f64; 3], n2: f64| {
        let cube = Cube::new(sc, i, j, c.scalar.r, c.scalar.radii);
        let planes = cube.planes();
        let mut scratch = ScalarScratch::new(c.scalar.r);
        scalar_test(
            cube.block(&planes),
            cube.site(),
            gv,
            n2,
            &c.scalar,
            &mut scratch,
        )
    };
    let outcome = decide(g, agreeing, predicting, c);
    let fitted = || erf_fit_direction(sc, (i, j), c.scalar.radii, c.spacing);
    (output(g, outcome, c, fitted), outcome)
}

/// One slot of the central-difference ring: slice `z`'s τ-space gradients,
/// row by row, each row as its nx x-, then y-, then z-components (planes per
/// row, so that the AngleTest row loop reads contiguous arrays).
#[derive(Default)]
struct CdSlice {
    z: Option<usize>,
    data: Vec<f32>,
}

/// Row j of a ring slice (or of the zero row when `data` is one row long).
fn grad_row(data: &[f32], j: usize, nx: usize) -> GradRow<'_> {
    let r = &data[3 * j * nx..3 * (j + 1) * nx];
    GradRow {
        x: &r[..nx],
        y: &r[nx..2 * nx],
        z: &r[2 * nx..],
    }
}

/// RELIABLEGRAD along z: computes gradient slices from a window of scalar
/// slices, keeping the central differences of the last three slices so that
/// each is computed once when z advances by one.
///
/// Memory: three slices of `[f32; 3]` ([`GradientStage::memory_bytes`]).
pub struct GradientStage {
    grid: Grid,
    consts: Consts,
    /// The worker threads (none when running serially): a pool made once,
    /// because starting threads for every slice costs as much as the slice.
    pool: Option<Arc<ThreadPool>>,
    ring: [CdSlice; 3],
    /// One row of zero gradients: the neighbours off the grid.
    zeros: Vec<f32>,
}

impl GradientStage {
    /// A stage for `grid` with `params`, computing each slice on `threads`
    /// threads of its own pool (1 or 0 = serially on the caller's thread).
    /// Fails on invalid parameters or spacing, or if the threads cannot start.
    pub fn new(grid: Grid, params: GradParams, threads: usize) -> Result<Self> {
        let pool = match threads {
            0 | 1 => None,
            t => Some(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .thread_name(|i| format!("crease-grad-{i}"))
                    .build()
                    .map_err(|e| Error::Other(format!("cannot start {t} gradient threads: {e}")))?,
            )),
        };
        Self::with_pool(grid, params, pool)
    }

    /// A stage that computes on `pool` (serially without one), shared with
    /// other stages: one set of worker threads for the whole pipeline, so idle
    /// workers of one stage do not spin on the cores another stage needs.
    pub fn with_pool(
        grid: Grid,
        params: GradParams,
        pool: Option<Arc<ThreadPool>>,
    ) -> Result<Self> {
        Ok(GradientStage {
            consts: Consts::new(&grid, &params)?,
            grid,
            pool,
            ring: Default::default(),
            zeros: vec![0.0; 3 * grid.dims[0]],
        })
    }

    /// Bytes of buffers a stage over `grid` holds at most (for memory budgets;
    /// the scalar window is the caller's): 3 central-difference slices of
    /// 12 bytes per vertex (RELIABLEGRAD) or 1 (central mode), plus a few rows.
    pub fn memory_bytes(grid: &Grid, params: &GradParams) -> u64 {
        let n = grid.slice_len() as u64;
        let rows = 4 * 12 * grid.dims[0] as u64;
        match params.mode {
            GradientMode::Reliable => 36 * n + rows,
            GradientMode::Central => 12 * n + rows,
        }
    }

    /// Chooses the portable (false) or, where available, the AVX2 build of
    /// the hot loops, so that tests can compare them.
    #[cfg(test)]
    pub(crate) fn set_simd(&mut self, on: bool) {
        let on = on && super::simd_available();
        (self.consts.angle.simd, self.consts.scalar.simd) = (on, on);
    }

    /// Scalar slices (on the grid) that must be in the window to compute
    /// gradient slice `z`.
    pub fn needed_slices(&self, z: usize) -> std::ops::RangeInclusive<usize> {
        let nz = self.grid.dims[2];
        z.saturating_sub(self.consts.reach)..=(z + self.consts.reach).min(nz.saturating_sub(1))
    }

    /// Computes gradient slice `z` into `out` (nx·ny entries, x fastest, world
    /// units, zero where rejected) and adds its counts to `stats`.
    ///
    /// `window` must hold [`GradientStage::needed_slices`]. With `mask`
    /// (nx × ny bits) only vertices whose bit is set are computed (and
    /// counted); the others are set to zero. The result is bit-identical for
    /// every thread count and to [`super::reliable_gradient_at`].
    pub fn compute_slice(
        &mut self,
        window: &SliceWindow<f32>,
        z: usize,
        mask: Option<&BitPlane>,
        out: &mut [[f32; 3]],
        stats: &mut GradStats,
    ) -> Result<()> {
        let n = self.grid.slice_len();
        check_window(window, &self.grid, z, self.consts.reach)?;
        let [nx, ny, _] = self.grid.dims;
        if out.len() != n || mask.is_some_and(|m| m.dims() != [nx, ny]) {
            return Err(Error::Other(format!(
                "gradient slice buffers must hold {n} entries (out {}, mask {:?})",
                out.len(),
                mask.map(|m| m.dims())
            )));
        }
        if n == 0 {
            return Ok(());
        }
        let (slots, fresh) = self.prepare_ring(window, z)?;
        // Slice z+1's central differences, if new, are computed by the row
        // chunks themselves (row j needs only row j of them): one parallel
        // pass per slice instead of two.
        let mut fresh_data = fresh.map(|s| std::mem::take(&mut self.ring[s].data));
        let fresh_src = match &mut fresh_data {
            Some(d) => {
                d.resize(3 * n, 0.0);
                Some(central_sources(window, z + 1)?)
            }
            None => None,
        };
        let ring = &self.ring;
        let cd = |s: Option<usize>| s.map(|s| ring[s].data.as_slice());
        let ctx = SliceCtx {
            below: cd(slots[0]),
            here: cd(slots[1]).unwrap_or(&[]),
            zeros: &self.zeros,
            above: cd(slots[2]),
            scalars: Scalars::new(window, self.grid.dims, z, self.consts.reach),
            consts: &self.consts,
            mask,
            nx,
            ny,
        };
        let fresh_rows = fresh_data.as_deref_mut();
        let chunk_stats = run_bands(
            out,
            nx,
            fresh_rows,
            3 * nx,
            ny,
            self.pool.as_deref(),
            |j0, rows, above| {
                let above = above.map(|cd_rows| {
                    if let Some((lo, here, hi)) = fresh_src {
                        let j1 = j0 + rows.len() / nx;
                        central_rows(lo, here, hi, nx, ny, j0..j1, cd_rows);
                    }
                    (&*cd_rows, j0)
                });
                ctx.rows(j0, rows, above)
            },
        );
        for s in &chunk_stats {
            stats.merge(s);
        }
        if let (Some(slot), Some(data)) = (fresh, fresh_data) {
            (self.ring[slot].data, self.ring[slot].z) = (data, Some(z + 1));
        }
        Ok(())
    }

    /// Makes sure the ring holds the central differences of slices z−1 and z
    /// and returns the slots of z−1, z and z+1 (`None` off the grid or
    /// unused), plus, if slice z+1's are not there yet, the free slot they
    /// are to be computed into.
    #[allow(clippy::type_complexity)]
    fn prepare_ring(
        &mut self,
        window: &SliceWindow<f32>,
        z: usize,
    ) -> Result<([Option<usize>; 3], Option<usize>)> {
        let nz = self.grid.dims[2];
        let wanted: [Option<usize>; 3] = match self.consts.mode {
            GradientMode::Central => [None, Some(z), None],
            GradientMode::Reliable => [z.checked_sub(1), Some(z), Some(z + 1).filter(|&a| a < nz)],
        };
        let mut slots = [None; 3];
        for t in 0..2 {
            if let Some(zz) = wanted[t] {
                slots[t] = Some(self.ensure(window, zz, &wanted)?);
            }
        }
        let mut fresh = None;
        if let Some(zz) = wanted[2] {
            match self.ring.iter().position(|c| c.z == Some(zz)) {
                Some(s) => slots[2] = Some(s),
                None => {
                    let s = self.free_slot(&wanted)?;
                    self.ring[s].z = None;
                    fresh = Some(s);
                }
            }
        }
        Ok((slots, fresh))
    }

    /// A ring slot that holds none of the `wanted` slices.
    fn free_slot(&self, wanted: &[Option<usize>; 3]) -> Result<usize> {
        self.ring
            .iter()
            .position(|c| c.z.is_none_or(|t| !wanted.contains(&Some(t))))
            .ok_or_else(|| Error::Other("gradient ring has no free slot".into()))
    }

    /// The ring slot holding central differences of slice `zz`, computing them
    /// into a slot no other `wanted` slice occupies if needed.
    fn ensure(
        &mut self,
        window: &SliceWindow<f32>,
        zz: usize,
        wanted: &[Option<usize>; 3],
    ) -> Result<usize> {
        if let Some(s) = self.ring.iter().position(|c| c.z == Some(zz)) {
            return Ok(s);
        }
        let free = self.free_slot(wanted)?;
        let [nx, ny, _] = self.grid.dims;
        let (lo, here, hi) = central_sources(window, zz)?;
        let slot = &mut self.ring[free];
        slot.z = None;
        slot.data.resize(3 * nx * ny, 0.0);
        let none: Option<&mut [f32]> = None;
        run_bands(
            &mut slot.data,
            3 * nx,
            none,
            0,
            ny,
            self.pool.as_deref(),
            |j0, rows, _| {
                let j1 = j0 + rows.len() / (3 * nx);
                central_rows(lo, here, hi, nx, ny, j0..j1, rows);
            },
        );
        slot.z = Some(zz);
        Ok(free)
    }
}

/// The scalar slices zz−1, zz, zz+1 that slice zz's central differences read
/// (`None` off the grid).
#[allow(clippy::type_complexity)]
fn central_sources(
    window: &SliceWindow<f32>,
    zz: usize,
) -> Result<(Option<&[f32]>, &[f32], Option<&[f32]>)> {
    let zi = zz as isize;
    let here = window
        .get(zi)
        .ok_or_else(|| Error::Other(format!("scalar slice {zz} is off the grid")))?;
    Ok((window.get(zi - 1), here, window.get(zi + 1)))
}

/// A masked row with fewer than 1 selected vertex in this many is tested
/// vertex by vertex rather than with the whole-row AngleTest loop.
const SPARSE_ROW: usize = 8;

/// The 6 axis neighbours of vertex i of row `here` for [`angle_test`]: x−1,
/// x+1 (`None` off the grid), then the `vertical` rows (zero rows off the
/// grid, which never agree, as `None` would not).
fn neighbours(here: GradRow, vertical: &[GradRow; 4], i: usize) -> [Option<[f32; 3]>; 6] {
    let at = |r: &GradRow, i: usize| [r.x[i], r.y[i], r.z[i]];
    let nx = here.x.len();
    [
        (i > 0).then(|| at(&here, i - 1)),
        (i + 1 < nx).then(|| at(&here, i + 1)),
        Some(at(&vertical[0], i)),
        Some(at(&vertical[1], i)),
        Some(at(&vertical[2], i)),
        Some(at(&vertical[3], i)),
    ]
}

/// What the rows of one gradient slice are computed from.
struct SliceCtx<'a> {
    below: Option<&'a [f32]>,
    here: &'a [f32],
    above: Option<&'a [f32]>,
    zeros: &'a [f32],
    scalars: Scalars<'a>,
    consts: &'a Consts,
    mask: Option<&'a BitPlane>,
    nx: usize,
    ny: usize,
}

impl SliceCtx<'_> {
    /// Classifies the rows starting at row `j0` that `out` covers.
    ///
    /// AngleTest's counts come from the whole-row loop, except in rows where
    /// a mask selects fewer than 1 vertex in [`SPARSE_ROW`]: there each masked
    /// vertex is tested alone (the same arithmetic, so the same result).
    ///
    /// `above`, if given, holds slice z+1's central differences for exactly
    /// these rows (from row `.1` on), in place of `self.above`.
    fn rows(&self, j0: usize, out: &mut [[f32; 3]], above: Option<(&[f32], usize)>) -> GradStats {
        let mut stats = GradStats::default();
        let nx = self.nx;
        let mut counts = vec![0.0f64; nx];
        let mut scratch = ScalarScratch::new(self.consts.scalar.r);
        let (c, block) = (self.consts, self.scalars.block());
        for (dj, out_row) in out.chunks_mut(nx).enumerate() {
            let j = j0 + dj;
            let mask = self.mask.map(|m| m.row(j));
            let selected = mask.map_or(nx, |m| {
                m.iter().map(|w| w.count_ones() as usize).sum::<usize>()
            });
            if selected == 0 {
                out_row.fill([0.0; 3]);
                continue;
            }
            let here = grad_row(self.here, j, nx);
            let whole_row = selected * SPARSE_ROW >= nx;
            let vertical = self.vertical_rows(j, above);
            if c.mode == GradientMode::Reliable && whole_row {
                agree_counts_row(here, vertical, &c.angle, &mut counts);
            }
            let mut vertex = |i: usize| {
                let g = [here.x[i], here.y[i], here.z[i]];
                let agreeing = |gv: [f64; 3], n2: f64| {
                    if whole_row {
                        counts[i] >= c.angle.min_agree as f64
                    } else {
                        angle_test(gv, n2, &neighbours(here, &vertical, i), &c.angle)
                    }
                };
                let predicting = |gv: [f64; 3], n2: f64| {
                    let site = self.scalars.site(i, j, c.scalar.radii);
                    scalar_test(block, site, gv, n2, &c.scalar, &mut scratch)
                };
                let outcome = decide(g, agreeing, predicting, c);
                stats.record(outcome);
                let fitted = || erf_fit_direction(&self.scalars, (i, j), c.scalar.radii, c.spacing);
                output(g, outcome, c, fitted)
            };
            match mask {
                // Only the masked vertices; the others are zero.
                Some(words) => {
                    out_row.fill([0.0; 3]);
                    for (w, &word) in words.iter().enumerate() {
                        let mut bits = word;
                        while bits != 0 {
                            let i = 64 * w + bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            out_row[i] = vertex(i);
                        }
                    }
                }
                None => {
                    for (i, o) in out_row.iter_mut().enumerate() {
                        *o = vertex(i);
                    }
                }
            }
        }
        stats
    }

    /// The gradient rows at y−1, y+1, z−1, z+1 of row j (zeros off the grid),
    /// z+1 from `above` (rows from `.1` on) if given.
    fn vertical_rows<'s>(
        &'s self,
        j: usize,
        above: Option<(&'s [f32], usize)>,
    ) -> [GradRow<'s>; 4] {
        let nx = self.nx;
        let up = match above {
            Some((d, first)) => (Some(d), Some(j - first)),
            None => (self.above, Some(j)),
        };
        let rows: [(Option<&[f32]>, Option<usize>); 4] = [
            (Some(self.here), j.checked_sub(1)),
            (Some(self.here), Some(j + 1).filter(|&t| t < self.ny)),
            (self.below, Some(j)),
            up,
        ];
        rows.map(|r| match r {
            (Some(d), Some(j)) => grad_row(d, j, nx),
            _ => grad_row(self.zeros, 0, nx),
        })
    }
}

/// Runs `f(first_row, rows, rows_b)` over `data` (ny rows of `row_len`),
/// and in step over `data_b` (ny rows of `row_len_b`) if given, cut into
/// chunks of whole rows, on `pool` if there is one (work-stealing, so a slow
/// chunk does not hold the others up); returns the chunks' results in row
/// order. Each chunk's output depends only on its rows, never on which thread
/// ran it.
fn run_bands<T, U, R, F>(
    data: &mut [T],
    row_len: usize,
    data_b: Option<&mut [U]>,
    row_len_b: usize,
    ny: usize,
    pool: Option<&ThreadPool>,
    f: F,
) -> Vec<R>
where
    T: Send,
    U: Send,
    R: Send,
    F: Fn(usize, &mut [T], Option<&mut [U]>) -> R + Sync,
{
    let Some(pool) = pool.filter(|_| row_len > 0 && ny > 1) else {
        return vec![f(0, data, data_b)];
    };
    let rows_per = ny.div_ceil(32 * pool.current_num_threads()).max(1);
    let chunks = data.par_chunks_mut(rows_per * row_len).enumerate();
    pool.install(|| match data_b {
        Some(b) if row_len_b > 0 => chunks
            .zip(b.par_chunks_mut(rows_per * row_len_b))
            .map(|((k, rows), rows_b)| f(k * rows_per, rows, Some(rows_b)))
            .collect(),
        _ => chunks
            .map(|(k, rows)| f(k * rows_per, rows, None))
            .collect(),
    })
}
