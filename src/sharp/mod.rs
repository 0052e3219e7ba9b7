//! MERGESHARP vertex positions (paper Sections 5 and 6): one point per active
//! cube, placed by least squares on the isovalue planes of nearby gradients and
//! classified smooth / sharp edge / sharp corner by the singular values of their
//! normals.
//!
//! In: scalars and (RELIABLEGRAD) gradients around a cube, read through the
//! [`GridSamples`] trait, the [`Grid`](crate::grid::Grid) geometry, the
//! isovalue and [`PositionParams`]. Out: a [`CubeVertex`] per cube (world
//! position, class, rank k, τ-space distance from the cube centre, edge
//! direction, what fallback was used). Pure algorithms: no I/O, no threads; the
//! streaming pipeline implements [`GridSamples`] over its sliding windows, tests
//! use [`ArraySamples`].
//!
//! ```text
//!  cube c ─▶ gradient set (neighbourhood.rs)            ─▶ least squares (position.rs)
//!            Extended, Section 6 (default):                 planes n·x = d, n = g/|g|
//!              8×8×8 subgrid around c                       σ of [n] via eig(Σ n nᵀ)
//!              (a) endpoint of a bipolar edge               k = #{σ/σmax ≥ 0.1}
//!              (b) π_v meets the 3×3×3 cubes around c       x = x0 + A⁺_k (b − A x0)
//!              (c) v ∈ Q_c or on the boundary of G′         far? retry k−1 … 1, then x0
//!            CubeCorners (dual contouring baseline)
//! ```
//!
//! Only the routines of the paper's first MERGESHARP step live here; selection
//! and merging of sharp vertices are separate stages.

mod candidate;
pub mod clusters;
pub mod corners;
mod neighbourhood;
mod position;
mod samples;
pub mod select;

#[cfg(test)]
mod bench;
#[cfg(test)]
mod tests;

pub use neighbourhood::{
    GradientSelector, SelectedGradient, SelectionStats, VertexFacts, MAX_MERGE_SUBGRID,
};
pub use position::{CubeVertex, Fallback, Positioner, VertexClass};
pub use samples::ArraySamples;

use crate::error::{Error, Result};
use serde::Serialize;

/// Read access to the data around a cube: what the positioning needs from the
/// volume, so the streaming pipeline (sliding windows) and tests (small arrays)
/// can both feed it.
///
/// `v` is a grid vertex index (x, y, z), possibly off the grid.
pub trait GridSamples {
    /// The scalar value at grid vertex `v`, or `None` if `v` is off the grid.
    fn scalar(&self, v: [i64; 3]) -> Option<f32>;

    /// The world-space gradient at `v`, `None` if `v` is off the grid. `(0,0,0)`
    /// means RELIABLEGRAD rejected it (or it is unknown); a gradient with a
    /// non-finite component is treated the same way.
    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]>;

    /// Reads the run of `scalars.len()` (≤ 32, = `gradients.len()`) vertices
    /// starting at `start` along +x: `scalars[i]`, `gradients[i]` for vertex
    /// `start + (i, 0, 0)`. Returns a mask with bit i set iff that vertex is on
    /// the grid (entries off the grid are left unspecified). The extended
    /// neighbourhood reads its whole subgrid this way, so sources that hold
    /// rows contiguously should override this per-vertex default with a copy.
    fn row(&self, start: [i64; 3], scalars: &mut [f32], gradients: &mut [[f32; 3]]) -> u32 {
        let mut on = 0u32;
        let len = scalars.len().min(gradients.len()).min(32);
        for i in 0..len {
            let v = [start[0].saturating_add(i as i64), start[1], start[2]];
            if let Some(s) = self.scalar(v) {
                on |= 1 << i;
                scalars[i] = s;
                gradients[i] = self.gradient(v).unwrap_or([0.0; 3]);
            }
        }
        on
    }

    /// The classification of the run of `n` (≤ 32) vertices from `start` along
    /// +x, one bit per vertex: on the grid, below `iso` (NaN is below), with a
    /// usable gradient (finite, not (0,0,0)). The extended neighbourhood needs
    /// only these bits for its whole subgrid, and values for a few vertices;
    /// sources that keep such bit planes should override this default, which
    /// reads the values through [`GridSamples::row`].
    fn row_bits(&self, start: [i64; 3], n: usize, iso: f32) -> RowBits {
        row_bits_from_values(self, start, n, iso)
    }

    /// Bit planes classifying slice `z` for `iso`, if the source keeps them
    /// (then [`GridSamples::row_bits`] must agree with them); `None` by default.
    fn bit_planes(&self, _z: i64, _iso: f32) -> Option<SlicePlanes<'_>> {
        None
    }
}

// A gradient that gives a plane; it lives in `crate::grid`, below every stage.
pub use crate::grid::usable_gradient;

/// [`GridSamples::row_bits`] from the values [`GridSamples::row`] reads: the
/// trait's default, and the fallback of sources whose planes do not apply.
pub fn row_bits_from_values<S: GridSamples + ?Sized>(
    samples: &S,
    start: [i64; 3],
    n: usize,
    iso: f32,
) -> RowBits {
    let n = n.min(32);
    let mut scalars = [0f32; 32];
    let mut grads = [[0f32; 3]; 32];
    let on = samples.row(start, &mut scalars[..n], &mut grads[..n]);
    let mut bits = RowBits {
        on,
        ..RowBits::default()
    };
    for x in (0..n).filter(|&x| on >> x & 1 == 1) {
        bits.below |= u32::from(neighbourhood::is_below(scalars[x], iso)) << x;
        bits.usable |= u32::from(neighbourhood::usable(grads[x])) << x;
    }
    bits
}

/// A whole slice's classification as bit planes (see [`GridSamples::bit_planes`]).
#[derive(Clone, Copy, Debug)]
pub struct SlicePlanes<'a> {
    /// Sample ≥ the isovalue (NaN is not).
    pub above: &'a crate::grid::BitPlane,
    /// The gradient is usable.
    pub usable: &'a crate::grid::BitPlane,
}

impl SlicePlanes<'_> {
    /// [`RowBits`] of the run of `n` (≤ 32) vertices from (x0, y) of this slice;
    /// `y` must be on the slice.
    #[inline]
    pub fn row_bits(&self, x0: i64, y: usize, n: usize) -> RowBits {
        let nx = self.above.dims()[0] as i64;
        let n = n.min(32);
        let first = (-x0).clamp(0, n as i64) as u32;
        let last = (nx - x0).clamp(0, n as i64) as u32;
        let on = low_bits(last) & !low_bits(first);
        RowBits {
            on,
            below: on & !self.above.bits(y, x0, n),
            usable: on & self.usable.bits(y, x0, n),
        }
    }
}

/// The lowest `k` (≤ 32) bits set.
pub(crate) fn low_bits(k: u32) -> u32 {
    if k >= 32 {
        u32::MAX
    } else {
        (1u32 << k) - 1
    }
}

/// One subgrid row's classification ([`GridSamples::row_bits`]): bit i is the
/// vertex `start + (i, 0, 0)`; `below` and `usable` are only set where `on` is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowBits {
    /// On the grid.
    pub on: u32,
    /// Below the isovalue (NaN counts as below).
    pub below: u32,
    /// With a usable gradient.
    pub usable: u32,
}

impl<T: GridSamples + ?Sized> GridSamples for &T {
    fn scalar(&self, v: [i64; 3]) -> Option<f32> {
        (**self).scalar(v)
    }

    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]> {
        (**self).gradient(v)
    }

    fn row(&self, start: [i64; 3], scalars: &mut [f32], gradients: &mut [[f32; 3]]) -> u32 {
        (**self).row(start, scalars, gradients)
    }

    fn row_bits(&self, start: [i64; 3], n: usize, iso: f32) -> RowBits {
        (**self).row_bits(start, n, iso)
    }

    fn bit_planes(&self, z: i64, iso: f32) -> Option<SlicePlanes<'_>> {
        (**self).bit_planes(z, iso)
    }
}

/// Which grid-vertex gradients give the planes of a cube's least squares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientSet {
    /// The extended neighbourhood of paper Section 6 (MERGESHARP's default):
    /// bipolar-edge vertices of the `merge_subgrid`³ subgrid whose planes meet
    /// the 3×3×3 cubes around c, taken from c's corners or, where those are
    /// zero, from the boundary of the zero region grown from them.
    #[default]
    Extended,
    /// Only the 8 corners of c with a nonzero gradient: the dual contouring
    /// baseline (architecture §4, after Ju et al.).
    CubeCorners,
}

/// Where the plane of a chosen gradient passes (its offset along the normal).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaneOffset {
    /// Through the isovalue crossings (linear interpolation) of the vertex's
    /// bipolar grid edges, with the vertex's gradient as normal. A CT edge
    /// profile is an erf, not a ramp: extrapolating linearly from a vertex a voxel
    /// away misplaces the plane by up to ~0.7 σ, and near corners the vertices on
    /// one side dominate, which moved corners by a voxel on rotated boxes. The
    /// crossing sits in the near-linear middle of the profile. The default.
    #[default]
    Crossing,
    /// The paper's π_v = {x : s_v + g_v·(x − v) = σ}: linear extrapolation from v.
    Vertex,
}

/// The tunables of vertex positioning; [`Default`] gives the paper's values.
///
/// Distances are in unit-grid (τ-space) units, i.e. voxel edges.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PositionParams {
    /// Singular values of the 3×3 normal matrix Σ n nᵀ below this fraction of
    /// the largest are set to zero (paper Section 6: 0.1, `--paper`; 0.12 by
    /// default, with the rank weights, see `rank_radius`; see position.rs).
    pub sv_threshold: f64,
    /// Edge of the extended neighbourhood's cubic subgrid, in vertices (8: the
    /// 8×8×8 subgrid of Section 6). See [`subgrid_offsets`] for how it is centred.
    pub merge_subgrid: usize,
    /// A point farther than this outside its cube (τ-space, L∞) is "far" and is
    /// recomputed with fewer singular values. 2.0 (the authors' code uses 1.0):
    /// a CT point spread of σ rounds a 90° corner's level set back by ≈ 0.8 σ per
    /// axis, so the true corner can lie more than a voxel outside every active
    /// cube; with 1.0 a quarter of the corners of rotated boxes (spacing 1,1,1.5,
    /// σ = 0.8) were lost to the fallback.
    pub far_dist: f64,
    /// How far (τ-space L∞, voxels) outside its cube a smooth (k = 1) point may
    /// lie before it falls back to the cube's crossing centroid; never more than
    /// `far_dist`. A smooth vertex has no feature to reach for: pushed out of
    /// its cube along the dominant normal — beside an edge, on the rim of a
    /// small hole — it lands in a neighbour's place and the quads between them
    /// fold. 0 (inside the cube, as DMC's vertices are) by default; `--paper`
    /// uses `far_dist`, as the paper treats every point alike. Sweep (80 cases,
    /// seed 1): folded triangles 894 → 368, total degree error 584 → 548,
    /// corners matched 446 → 451 of 492, mean surface distance 0.066 → 0.053
    /// voxel (limits −0.1 / 0 / 0.1 / 0.5 / 1: folds 385 / 368 / 364 / 441 /
    /// 545, degree error 535 / 548 / 549 / 557 / 571; clamping to the cube
    /// instead of falling back: 374 folds, 557).
    pub smooth_far_dist: f64,
    /// Where each gradient's plane passes.
    pub plane_offset: PlaneOffset,
    /// Smooth (k = 1) points from proximity-weighted planes: each plane counts
    /// with weight exp(−r²/2ρ²), r its anchor's distance from x0 in units of
    /// the smallest spacing, ρ this radius; 0 = every plane alike (the paper).
    /// Where RELIABLEGRAD rejected the cube's own gradients the extended
    /// neighbourhood reaches 3–4 voxels out, and on a curved face the tangent
    /// planes there lie off the surface by ≈ L²/2R: unweighted, the smooth
    /// vertices of a radius-16 cylinder at spacing 1,1,2 sat 0.23 voxel
    /// outside it on average (central differences: 0.01). Sweep (80 cases of
    /// 17 shapes, seed 1, with the rank weights): ρ = 1 / 1.5 / 2 / 3 give a
    /// surface distance of 0.057 / 0.067 / 0.084 / 0.109 voxel, total degree
    /// error 731 / 713 / 694 / 664, folded triangles 1112 / 1035 / 1054 / 1169:
    /// 1.5 keeps most of the surface accuracy for 7 % more degree error than 3.
    pub smooth_radius: f64,
    /// Smooth, edge or corner decided on proximity-weighted normals (weight
    /// exp(−r²/2ρ²), r the plane anchor's distance from x0 in smallest
    /// spacings, ρ this); the point itself still uses all planes. 0 = every
    /// normal alike (the paper). Where RELIABLEGRAD rejects the gradients of a
    /// curved face the neighbourhood reaches 3–5 voxels out, and the far
    /// normals spread by 30° or more: a second singular value above the
    /// threshold, false edges and merges on cylinders, tori and grooves. The
    /// two faces of a true edge are seen from alike distances and keep their
    /// balance under the weights. Sweep (80 cases, seed 1): total degree error
    /// 803 / 625 / 664 / 710 for ρ 0 / 2 / 2.5 / 3 at the paper's threshold
    /// 0.1; with the weights the threshold can rise (normals of curved faces no
    /// longer spread like an edge's): ρ 2, threshold 0.12 gives 584, 446 of 492
    /// corners matched (437 with ρ 2.5 at 0.1) and no non-manifold edge.
    pub rank_radius: f64,
    /// An edge stands only if the faces' own curvature explains less than
    /// this share of the normals' turn across it ([`clusters::curvature_share`]):
    /// across a curved face the normal turns steadily with the position (share
    /// ≈ 1), across an edge it jumps between flat faces (≈ 0). 0 = off (the
    /// paper); 0.5 by default, with ScalarTest's ball window
    /// ([`crate::grad::GradParams::scalar_ball`]), which leaves enough
    /// gradients on curved faces for the profile to tell (with the box
    /// window alone it changed nothing: 1058 → 1059 on seed 1). With the box
    /// window (session 7): fresh sweep (200 cases, seed
    /// 20261221), 0.5 against 0: total degree error 1090 → 924, degree error
    /// 0 in 70 → 68 of 160 cases with sharp features, spurious edge length
    /// 1.9 → 1.4 %, smooth controls clean 10 → 14 of 40, corners matched
    /// 1141 → 1136 of 1256, folded triangles 565 → 595; the tooth 174 → 143
    /// edges. But the engine loses a fifth of its sharp edges (3437 → 2780,
    /// degree-1 ends 640 → 699) and gains a non-manifold edge: the rims of
    /// its small bores, whose walls curve within the neighbourhood, are
    /// demoted with the curved faces (with the ball window: 2888 edges, 675
    /// degree-1 ends, manifold).
    /// (Development, seed 1, 120 cases: 0.4 / 0.5 / 0.6 with
    /// `min_sharp_planes` 6 gave total degree error 609 / 534 / 580, 723 off.)
    pub max_curvature_share: f64,
    /// An edge needs at least this many planes: from fewer, the normals'
    /// spread says nothing about the surface's shape (on tightly curved faces
    /// and the walls of small holes RELIABLEGRAD leaves a few gradients in
    /// reach, which the singular values call an edge, and the curvature share
    /// needs 6 to measure anything); corners keep their rank (a box corner in
    /// noise may have 3). 0 = no minimum (the paper). 10 by default since
    /// session 11, with the ball window, the plane reach and the point cover;
    /// 200-case sweeps, 0 → 10 (seed 20261227, then 1, 20261225, 20261223):
    /// total degree error 747 → 494, 803 → 564, 731 → 585, 637 → 508; folded
    /// triangles 323 → 280, 368 → 274, 282 → 263, 253 → 223; corners matched
    /// 1050 → 1050, 1141 → 1139, 1049 → 1047, 974 → 967; degree error 0 in
    /// 102 → 102, 98 → 98, 94 → 96, 96 → 95 sharp cases; smooth controls clean
    /// +6, +1, +3, +2. On plates with small holes the spurious length halves
    /// at the same covered length. 13 and more lose corners (1048 at 13, 978
    /// at 20 on seed 20261227). Before the ball window (session 7) 6 cost
    /// corners (1136 → 1101) and was left to the user.
    pub min_sharp_planes: usize,
    /// A gradient's plane counts only if it passes within this distance of
    /// the cube's crossing centroid x0 (smallest spacings); 0 = every plane in
    /// the neighbourhood (the paper). The 8×8×8 neighbourhood reaches 3–4
    /// voxels out: past the far wall of a small hole or a thin wall, across a
    /// face narrower than the neighbourhood to the next parallel face (the
    /// annulus of a stepped cylinder, a chamfer), and to tangent planes of a
    /// tightly curved face that lie well off the surface at the cube. Those
    /// planes pull the least-squares point off the feature and fold the
    /// quads around it. The two faces of an edge pass through the feature,
    /// within the blur's rounding of x0. Sweep (200 cases; seed 1 / seed
    /// 20261223), 2 against off: total degree error 1058 → 1044 / 1190 →
    /// 1151, degree error 0 in 25 → 26 of 49 / 25 → 27 of 46 isotropic and
    /// 41 → 44 of 104 / 47 → 51 of 98 anisotropic sharp cases, folded
    /// triangles 710 → 484 / 700 → 539, non-manifold edges 4 → 4 / 9 → 6,
    /// corners matched 1134 → 1125 / 984 → 979, median covered length
    /// 0.962 → 0.975 / 0.984 → 0.988; 1.5 gave fewer folds (320 on seed 1)
    /// but lost 29 corners.
    pub plane_reach: f64,
    /// Which gradients are used.
    pub gradient_set: GradientSet,
}

impl Default for PositionParams {
    fn default() -> Self {
        PositionParams {
            sv_threshold: 0.12,
            merge_subgrid: 8,
            far_dist: 2.0,
            smooth_far_dist: 0.0,
            plane_offset: PlaneOffset::Crossing,
            smooth_radius: 1.5,
            rank_radius: 2.0,
            max_curvature_share: 0.5,
            min_sharp_planes: 10,
            plane_reach: 2.0,
            gradient_set: GradientSet::Extended,
        }
    }
}

impl PositionParams {
    /// Checks every field; an [`Error::Usage`] naming the field if one is out of range.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, want: &str, got: String| {
            Err(Error::Usage(format!(
                "position parameter {name} must be {want}, got {got}"
            )))
        };
        if !(self.sv_threshold > 0.0 && self.sv_threshold <= 1.0) {
            let got = self.sv_threshold.to_string();
            return bad("sv_threshold", "in (0, 1]", got);
        }
        if !(2..=MAX_MERGE_SUBGRID).contains(&self.merge_subgrid) {
            let want = format!("between 2 and {MAX_MERGE_SUBGRID}");
            return bad("merge_subgrid", &want, self.merge_subgrid.to_string());
        }
        if !(self.rank_radius.is_finite() && self.rank_radius >= 0.0) {
            let got = self.rank_radius.to_string();
            return bad("rank_radius", "a finite number ≥ 0", got);
        }
        if !(self.plane_reach.is_finite() && self.plane_reach >= 0.0) {
            let got = self.plane_reach.to_string();
            return bad("plane_reach", "a finite number ≥ 0", got);
        }
        if !(self.max_curvature_share.is_finite() && self.max_curvature_share >= 0.0) {
            let got = self.max_curvature_share.to_string();
            return bad("max_curvature_share", "a finite number ≥ 0", got);
        }
        if !(self.smooth_radius.is_finite() && self.smooth_radius >= 0.0) {
            let got = self.smooth_radius.to_string();
            return bad("smooth_radius", "a finite number ≥ 0", got);
        }
        if !(self.far_dist.is_finite() && self.far_dist >= 0.0) {
            let got = self.far_dist.to_string();
            return bad("far_dist", "a finite number ≥ 0", got);
        }
        if !(self.smooth_far_dist.is_finite() && self.smooth_far_dist >= 0.0) {
            let got = self.smooth_far_dist.to_string();
            return bad("smooth_far_dist", "a finite number ≥ 0", got);
        }
        Ok(())
    }

    /// How many gradient slices either side of a slab the positioning reads:
    /// `(behind, ahead)` relative to the slab's lower slice z, i.e. slices
    /// z − behind ..= z + ahead (3 and 4 for the default 8×8×8 subgrid, 0 and 1
    /// for [`GradientSet::CubeCorners`]). Scalars are read over the same range.
    pub fn window_reach(&self) -> (usize, usize) {
        match self.gradient_set {
            GradientSet::Extended => {
                let (lo, hi) = subgrid_offsets(self.merge_subgrid);
                (lo.unsigned_abs() as usize, hi as usize)
            }
            GradientSet::CubeCorners => (0, 1),
        }
    }
}

/// The offsets, from a cube's lowest corner, of the first and last subgrid
/// vertex on each axis for a subgrid of edge `n`: `lo = −⌊(n−1)/2⌋`,
/// `hi = lo + n − 1`.
///
/// An even `n` is centred exactly on the cube centre (8: −3 ..= 4). An odd `n`
/// cannot be, and has its extra layer on the low side (7: −3 ..= 3).
pub fn subgrid_offsets(n: usize) -> (i64, i64) {
    let n = n.clamp(2, MAX_MERGE_SUBGRID) as i64;
    let lo = -((n - 1) / 2);
    (lo, lo + n - 1)
}
