//! RELIABLEGRAD: gradients from scalar data that can be trusted near sharp
//! features (paper Section 4, Algorithms 1 and 2, parameters of Section 8).
//!
//! In: scalar z-slices in a [`SliceWindow<f32>`] and the [`Grid`] they live on.
//! Out: one gradient per grid vertex, in **world units** (data units per world
//! unit, e.g. per mm), or `(0,0,0)` where RELIABLEGRAD rejected it, plus the
//! counts of [`GradStats`]. The next stage (MERGESHARP) ignores zero gradients.
//!
//! ```text
//!  scalars z-2..z+2 ─▶ central differences (eq. 1), slices z-1, z, z+1   (central.rs)
//!                        │ cached in GradientStage: each slice computed once
//!                        ▼
//!                      |g_v| ≤ mag_threshold ?  ── yes ─▶ (0,0,0)  zero_magnitude
//!                        ▼
//!                      AngleTest, Algorithm 1   ── fail ─▶ (0,0,0)  failed_angle_test
//!                        ▼                                              (angle_test.rs)
//!                      ScalarTest, Algorithm 2  ── fail ─▶ (0,0,0)  failed_scalar_test
//!                        ▼                                              (scalar_test.rs)
//!                      g_v kept                             reliable
//!                        ▼
//!                      direction from the erf fit, if it holds  (erf_fit.rs;
//!                        magnitude kept; GradParams::erf_fit, off under --paper)
//! ```
//!
//! **Units.** Every threshold of the paper is measured after the affine map τ to
//! the unit grid, so all tests work on the τ-space gradient g′ = g ⊙ spacing
//! (data units per voxel edge), which central differences give directly as
//! (s(i+1) − s(i−1)) / 2 in index units. In particular the magnitude threshold
//! compares |g′| (not the world |g|) with `mag_threshold`, the angle of AngleTest
//! is the angle between τ-space gradients (the normals of the τ-transformed
//! surface; the same as world angles for isotropic grids), and ScalarTest's
//! offsets Δ are in index units. Only the output is converted back to world
//! units: g = g′ / spacing, per axis.
//!
//! **Grid boundary.** Central differences at the first/last vertex along an axis
//! use the one-sided difference (s1 − s0)/|u_d| (and 0 along an axis with a
//! single vertex). AngleTest does not count neighbours off the grid (so a grid
//! corner, with 3 neighbours, never passes with `min_agree` 4), and ScalarTest
//! only visits the on-grid part of its subgrid.
//!
//! **Streaming.** Gradient slice z needs scalar slices z−reach ..= z+reach with
//! reach = max(2, subgrid/2) ([`GradParams::reach`]): AngleTest compares with
//! central differences at z±1, which read scalars at z±2, and ScalarTest reads
//! its subgrid. [`GradientStage`] keeps the ring of central-difference slices so
//! that sliding along z computes each one once; it can compute only a mask of
//! vertices (the extract pipeline's lazy mode) and runs rows in parallel with
//! bit-identical output for every thread count.
//!
//! **Speed.** The two hot loops are written so that they vectorise: AngleTest
//! counts agreeing neighbours for a whole row at once (angle_test.rs), and
//! ScalarTest visits at most 2 candidate offsets per column of its subgrid,
//! in lane arithmetic over per-column arrays (scalar_test.rs). Both are also
//! built for AVX2 and chosen at run time, with bit-identical results. Measure
//! with `cargo test --release --lib grad::bench -- --ignored --nocapture`.
//!
//! ```
//! use crease::grad::{GradParams, GradStats, GradientStage};
//! use crease::volume::{Grid, SliceWindow};
//!
//! // s = 2x + 3z (world units) on an 8×8×8 grid with 1.5 mm slices.
//! let grid = Grid::new([8, 8, 8], [1.0, 1.0, 1.5]);
//! let params = GradParams::default();
//! let mut stage = GradientStage::new(grid, params, 1)?;
//! let mut window = SliceWindow::new(64, params.window_capacity(), 8);
//! let (mut out, mut stats) = (vec![[0.0f32; 3]; 64], GradStats::default());
//! for z in 0..8 {
//!     while window.next_z() <= *stage.needed_slices(z).end() {
//!         let k = window.next_z() as f32;
//!         let slice: Vec<f32> = (0..64).map(|t| 2.0 * (t % 8) as f32 + 3.0 * 1.5 * k).collect();
//!         window.push(&slice);
//!     }
//!     stage.compute_slice(&window, z, None, &mut out, &mut stats)?;
//!     assert_eq!(out[3 * 8 + 3], [2.0, 0.0, 3.0]); // vertex (3, 3, z), world units
//! }
//! // Every gradient is reliable but at the 8 grid corners, which have only 3
//! // neighbours for AngleTest.
//! assert_eq!(stats.reliable, stats.computed - 8);
//! # Ok::<(), crease::Error>(())
//! ```

mod angle_test;
mod block;
mod central;
mod erf_fit;
mod scalar_test;
mod stage;

#[cfg(test)]
mod bench;
#[cfg(test)]
mod tests;

pub use stage::GradientStage;

use crate::error::{Error, Result};
use crate::grid::{Grid, SliceWindow};
use serde::Serialize;

/// How gradients are computed: RELIABLEGRAD, or the paper's baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GradientMode {
    /// Central differences filtered by AngleTest and ScalarTest (RELIABLEGRAD).
    #[default]
    Reliable,
    /// Plain central differences, no tests: the baseline of the paper's Table 5.
    /// Gradients with |g′| ≤ `mag_threshold` are still zeroed.
    Central,
}

/// The tunables of RELIABLEGRAD; [`Default`] gives the paper's Section 8
/// values, but for ScalarTest's window: of the same world extent on every
/// axis ([`GradParams::world_window`]) and cut to a ball
/// ([`GradParams::scalar_ball`]); `Extractor::paper` restores both.
///
/// All distances are in unit-grid (τ-space) units, i.e. voxel edges; the
/// magnitude threshold is in data units per voxel edge (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GradParams {
    /// Gradients with |g′| ≤ this are zero gradients (paper: 0.001).
    pub mag_threshold: f64,
    /// Two gradients agree if the angle between them is ≤ this, in degrees (20).
    pub agree_angle_deg: f64,
    /// AngleTest passes if at least this many of the 6 axis neighbours agree (4).
    pub min_agree: usize,
    /// ScalarTest only tests subgrid vertices within this distance of the plane
    /// π_v through v orthogonal to g′ (0.5).
    pub plane_dist: f64,
    /// ScalarTest fails if a tested vertex is farther than this from the plane
    /// its scalar value is predicted on, π̃_{v,v′} (0.4).
    pub predict_dist: f64,
    /// Edge of ScalarTest's cubic subgrid in vertices, odd and ≥ 3 (5: 5×5×5).
    pub subgrid: usize,
    /// RELIABLEGRAD or plain central differences.
    pub mode: GradientMode,
    /// ScalarTest's window and distances in world units (true, the default) or
    /// in index units as the paper states them (false, `--paper`). See
    /// [`GradParams::scalar_radii`]. The same on isotropic grids.
    pub world_window: bool,
    /// ScalarTest's window cut to a ball of this radius (smallest spacings,
    /// measured as the window's distances are); 0 = the whole box (the paper,
    /// `--paper`); 2.5 by default. The box's far corners lie 2.8 voxels out in the
    /// tangent plane, so a face narrower than about 6 voxels between two
    /// edges (the annulus of a stepped cylinder, a chamfer, a flange's rim)
    /// keeps no reliable gradient and its edges are lost. 2.5 keeps the axis
    /// and face-diagonal offsets and drops the (2,2,1) and (2,2,2) corners.
    /// Sweep (200 cases, seed 1 / 20261223 / 20261225), 2.5 with the
    /// curvature share 0.5 against the box without it: degree error 0 in
    /// 26 → 36 of 49 / 27 → 35 of 46 / 21 → 26 of 49 isotropic sharp cases,
    /// total degree error 1040 → 877 / 1150 → 702 / 1015 → 807, smooth
    /// controls clean 12 → 25 of 47 / 10 → 37 of 56 / 13 → 24 of 37, no
    /// non-manifold edge either way (with unpinching), fandisk's degree error
    /// 10 → 2. Costs: small drilled holes at spacing 1,1,1.5 (their walls'
    /// gradients pass and the neighbourhood mixes both walls), and the
    /// tooth's grooves come out as longer chains (160 → 248 sharp edges).
    /// Radius 2.83 (drops only the (2,2,·) corners): 972 on seed 1, 7
    /// non-manifold edges before unpinching; 2.0 / 2.3 lose corners.
    pub scalar_ball: f64,
    /// A reliable gradient's direction from the blurred-step model of the 19
    /// samples within √2 spacings (true, the default; false = the central difference's,
    /// the paper and `--paper`). Central differences lean toward the grid's
    /// axes where a spacing is not small against the point spread (coarse
    /// slices); see the `erf_fit` module. The magnitude and the tests are
    /// unchanged.
    pub erf_fit: bool,
}

impl Default for GradParams {
    fn default() -> Self {
        GradParams {
            mag_threshold: 0.001,
            agree_angle_deg: 20.0,
            min_agree: 4,
            plane_dist: 0.5,
            predict_dist: 0.4,
            subgrid: 5,
            mode: GradientMode::Reliable,
            world_window: true,
            scalar_ball: 2.5,
            erf_fit: true,
        }
    }
}

/// Largest accepted `subgrid` edge: larger windows are not a sensible CT choice
/// and would need hundreds of slices in memory.
pub const MAX_SUBGRID: usize = 63;

impl GradParams {
    /// Checks every field; a [`Error::Usage`] naming the field if one is out of range.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, want: &str, got: String| {
            Err(Error::Usage(format!(
                "gradient parameter {name} must be {want}, got {got}"
            )))
        };
        let finite_nonneg = |x: f64| x.is_finite() && x >= 0.0;
        if !finite_nonneg(self.scalar_ball) {
            let got = self.scalar_ball.to_string();
            return bad("scalar_ball", "a finite number ≥ 0", got);
        }
        if !finite_nonneg(self.mag_threshold) {
            return bad(
                "mag_threshold",
                "a finite number ≥ 0",
                self.mag_threshold.to_string(),
            );
        }
        if !(0.0..=180.0).contains(&self.agree_angle_deg) {
            let got = self.agree_angle_deg.to_string();
            return bad("agree_angle_deg", "between 0 and 180 degrees", got);
        }
        if self.min_agree > 6 {
            return bad(
                "min_agree",
                "at most 6 (a vertex has 6 axis neighbours)",
                self.min_agree.to_string(),
            );
        }
        if !finite_nonneg(self.plane_dist) {
            return bad(
                "plane_dist",
                "a finite number ≥ 0",
                self.plane_dist.to_string(),
            );
        }
        if !finite_nonneg(self.predict_dist) {
            return bad(
                "predict_dist",
                "a finite number ≥ 0",
                self.predict_dist.to_string(),
            );
        }
        if self.subgrid < 3 || self.subgrid.is_multiple_of(2) || self.subgrid > MAX_SUBGRID {
            let want = format!("an odd number between 3 and {MAX_SUBGRID}");
            return bad("subgrid", &want, self.subgrid.to_string());
        }
        Ok(())
    }

    /// Half the subgrid edge: ScalarTest visits offsets −r ..= r on each axis.
    pub fn subgrid_radius(&self) -> usize {
        self.subgrid / 2
    }

    /// ScalarTest's half-widths per axis on a grid of `spacing`. The paper's
    /// window is `subgrid` vertices on every axis, in index units; on an
    /// anisotropic grid (spacing 1,1,2) that is a box twice as long along z in
    /// the object, where the plane of a gradient on a curved or slanted face
    /// no longer predicts the far samples, and RELIABLEGRAD rejects most of a
    /// cylinder's side. With `world_window` the half-width along axis d is
    /// round(r·h_min/h_d), at least 1, so the window spans about the same world
    /// distance on every axis (and its distances are measured in units of
    /// h_min, see [`GradParams::scalar_metric`]).
    pub fn scalar_radii(&self, spacing: [f64; 3]) -> [usize; 3] {
        let r = self.subgrid_radius();
        if !self.world_window {
            return [r; 3];
        }
        let hmin = spacing.iter().copied().fold(f64::INFINITY, f64::min);
        spacing.map(|h| ((r as f64 * hmin / h).round() as usize).clamp(1, r))
    }

    /// ScalarTest's distance weights per axis: distances along a τ-space
    /// gradient g′ are divided by |g′ ⊙ w| instead of |g′|. `None` (plain
    /// |g′|, τ-space distances as in the paper) without `world_window` or on an
    /// isotropic grid; else w_d = h_min/h_d, so a distance is world units over
    /// h_min.
    pub fn scalar_metric(&self, spacing: [f64; 3]) -> Option<[f64; 3]> {
        let hmin = spacing.iter().copied().fold(f64::INFINITY, f64::min);
        let w = spacing.map(|h| hmin / h);
        (self.world_window && w.iter().any(|&x| x != 1.0)).then_some(w)
    }

    /// How many scalar slices either side of z gradient slice z reads:
    /// max(2, subgrid/2) for RELIABLEGRAD, 1 for plain central differences.
    pub fn reach(&self) -> usize {
        match self.mode {
            GradientMode::Reliable => self.subgrid_radius().max(2),
            GradientMode::Central => 1,
        }
    }

    /// The [`SliceWindow`] capacity a gradient stage needs: 2·reach + 1 slices.
    pub fn window_capacity(&self) -> usize {
        2 * self.reach() + 1
    }
}

/// What happened to the gradient at one vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradOutcome {
    /// The gradient is kept. In [`GradientMode::Central`] this means only that
    /// it is not a zero gradient (no tests were run).
    Reliable,
    /// |g′| ≤ `mag_threshold` (or not a finite number): the output is zero.
    ZeroMagnitude,
    /// A nonzero gradient that fewer than `min_agree` neighbours agree with.
    FailedAngleTest,
    /// Passed AngleTest but mispredicts a scalar value of its subgrid.
    FailedScalarTest,
}

/// Counts of RELIABLEGRAD outcomes, for the report.
///
/// `computed = reliable + zero_magnitude + failed_angle_test + failed_scalar_test`.
/// Zero-magnitude vertices are counted only in `zero_magnitude` (AngleTest's
/// first line rejects them, but they are not counted as failing it), and
/// ScalarTest only runs on gradients that passed AngleTest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct GradStats {
    /// Vertices whose gradient was computed (all, or the masked ones).
    pub computed: u64,
    /// Gradients kept.
    pub reliable: u64,
    /// Gradients with |g′| ≤ `mag_threshold`.
    pub zero_magnitude: u64,
    /// Nonzero gradients rejected by AngleTest.
    pub failed_angle_test: u64,
    /// Gradients that passed AngleTest and were rejected by ScalarTest.
    pub failed_scalar_test: u64,
}

impl GradStats {
    /// Counts one vertex's outcome.
    pub fn record(&mut self, outcome: GradOutcome) {
        self.computed += 1;
        match outcome {
            GradOutcome::Reliable => self.reliable += 1,
            GradOutcome::ZeroMagnitude => self.zero_magnitude += 1,
            GradOutcome::FailedAngleTest => self.failed_angle_test += 1,
            GradOutcome::FailedScalarTest => self.failed_scalar_test += 1,
        }
    }

    /// Adds the counts of `other` (e.g. of another slice or thread).
    pub fn merge(&mut self, other: &GradStats) {
        self.computed += other.computed;
        self.reliable += other.reliable;
        self.zero_magnitude += other.zero_magnitude;
        self.failed_angle_test += other.failed_angle_test;
        self.failed_scalar_test += other.failed_scalar_test;
    }
}

// Lives in `crate::grid` (the bit planes use it too); the old path stays.
pub(crate) use crate::grid::simd_available;

/// Computes gradient slice `z` into `out` (nx·ny entries, world units) from a
/// window of scalar slices, and returns its counts.
///
/// A one-shot convenience around [`GradientStage`]: it computes the three
/// central-difference slices it needs from scratch (and starts its threads).
/// Sliding along z, keep one `GradientStage` instead so that each of them is
/// computed once. `mask` (nx × ny bits) restricts the work to the vertices
/// whose bit is set; the others are set to zero and not counted.
pub fn gradient_slice(
    window: &SliceWindow<f32>,
    grid: &Grid,
    params: &GradParams,
    z: usize,
    mask: Option<&crate::grid::BitPlane>,
    threads: usize,
    out: &mut [[f32; 3]],
) -> Result<GradStats> {
    let mut stage = GradientStage::new(*grid, *params, threads)?;
    let mut stats = GradStats::default();
    stage.compute_slice(window, z, mask, out, &mut stats)?;
    Ok(stats)
}

/// RELIABLEGRAD at the single vertex `idx` = [i, j, k]: its gradient (world
/// units, zero if rejected) and what happened to it.
///
/// Bit-identical to the vertex's entry in [`GradientStage::compute_slice`]; it
/// computes the 7 central differences it needs on the spot, so it suits sparse
/// queries. The window must hold scalar slices k−reach ..= k+reach (those on
/// the grid).
pub fn reliable_gradient_at(
    window: &SliceWindow<f32>,
    grid: &Grid,
    idx: [usize; 3],
    params: &GradParams,
) -> Result<([f32; 3], GradOutcome)> {
    let consts = stage::Consts::new(grid, params)?;
    stage::check_window(window, grid, idx[2], params.reach())?;
    if idx[0] >= grid.dims[0] || idx[1] >= grid.dims[1] {
        return Err(Error::Other(format!(
            "vertex {idx:?} is outside the grid {:?}",
            grid.dims
        )));
    }
    let scalars = block::Scalars::new(window, grid.dims, idx[2], consts.reach);
    let (g, outcome) = stage::vertex_from_scalars(&scalars, idx[0], idx[1], &consts);
    Ok((g, outcome))
}
