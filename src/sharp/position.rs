//! The MERGESHARP vertex of one cube (paper Section 5): least squares on the
//! isovalue planes of the chosen gradients, classified by the singular values of
//! their normals.
//!
//! Each chosen vertex v (scalar s_v, world gradient g_v, world position p_v) gives
//! the plane n·x = d with n = g_v/|g_v| and d = n·p_v − (s_v − iso)/|g_v|. With A
//! the N×3 matrix of the normals, the singular values of A are the square roots
//! of the eigenvalues of the 3×3 AᵀA = Σ n nᵀ, computed with nalgebra's
//! symmetric eigen decomposition. `sv_threshold` (0.1) is applied to the
//! singular values of that 3×3 normal matrix — its eigenvalues λ, normalised by
//! the largest — as the authors' code does; in terms of the singular values σ of
//! the N×3 matrix that is σ/σmax ≥ √0.1 ≈ 0.32. (Applied to σ/σmax directly,
//! 0.1 turned cubes whose third direction was barely supported into corners,
//! placed a voxel or more from the true corner on rotated boxes.) k = the number
//! kept:
//!
//! ```text
//!   k = 1  smooth (one plane direction)   x moves only along n
//!   k = 2  sharp edge                     x moves in the plane of n₁, n₂; the
//!                                          free (null) direction is the edge
//!   k = 3  sharp corner                   x = the planes' common point
//! ```
//!
//! The point is x = x0 + A⁺(b − A x0) with the rank-k pseudo-inverse (Lindstrom):
//! along the zeroed directions it stays at x0, the centroid of c's bipolar-edge
//! crossings, so a k = 2 point is the point of the edge line nearest x0. All of
//! this is in world units; the sums are taken relative to x0 so a far origin
//! costs no precision.
//!
//! **Far points.** A point outside c grown by `far_dist` voxels per side (τ-space
//! L∞) is recomputed with the smallest kept singular value dropped, down to
//! k = 1; a k = 1 point may lie only `smooth_far_dist` outside c (0 by default:
//! inside it). If it is still far, the vertex is x0 and smooth ([`Fallback`]). A cube
//! without any chosen gradient is x0 with k = 0, smooth, and never a selection
//! candidate (the authors' code leaves k undefined there, reference-notes §7.2).

use super::clusters::{curvature_share, ProfileSample};
use super::neighbourhood::{
    is_below, GradientSelector, SelectedGradient, SelectionStats, VertexFacts,
};
use super::{GradientSet, GridSamples, PlaneOffset, PositionParams};
use crate::dmc::{CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS};
use crate::error::{Error, Result};
use crate::grid::Grid;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The class of a cube's vertex; the discriminant is the mesh's `sharp` flag.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum VertexClass {
    /// On a smooth part of the surface (k ≤ 1, or a fallback to the centroid).
    Smooth = 0,
    /// On a sharp edge (k = 2).
    Edge = 1,
    /// On a sharp corner (k = 3).
    Corner = 2,
}

impl VertexClass {
    /// The class of a least-squares point with `k` significant singular values.
    pub fn from_rank(k: u8) -> Self {
        match k {
            0 | 1 => VertexClass::Smooth,
            2 => VertexClass::Edge,
            _ => VertexClass::Corner,
        }
    }

    /// The PLY `sharp` property: 0 smooth, 1 edge, 2 corner (architecture §3).
    pub fn sharp_flag(self) -> u8 {
        self as u8
    }
}

/// How the final point of a cube was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// The least-squares point with all significant singular values.
    None,
    /// The full-rank point was far; recomputed with fewer singular values.
    /// `from` is the rank the singular values gave.
    Reduced {
        /// The rank before the retries.
        from: u8,
    },
    /// Far even at k = 1: the centroid x0 was used, class smooth.
    FarCentroid {
        /// The rank before the retries.
        from: u8,
    },
    /// No gradient was chosen: x0, k = 0, smooth.
    NoGradient,
    /// The planes could not be solved (non-finite sums, or the eigen solver did
    /// not converge): x0, k = 0, smooth.
    Unsolvable,
}

/// The vertex MERGESHARP computes for one cube.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeVertex {
    /// Position in world units.
    pub position: [f64; 3],
    /// Smooth, edge or corner (from `rank`; smooth after any centroid fallback).
    pub class: VertexClass,
    /// k of the point used: significant singular values after the far retries
    /// (0 when no plane was solved).
    pub rank: u8,
    /// τ-space L∞ distance of `position` from the cube centre (selection
    /// prefers small; ≤ 0.5 means inside the cube).
    pub linf_dist: f64,
    /// For `rank` 2: the unit edge direction (world space, the null direction of
    /// the normals; sign fixed so its largest component is positive). Else 0.
    pub edge_dir: [f64; 3],
    /// Number of gradients (planes) used.
    pub num_gradients: u16,
    /// Singular values of the normal matrix divided by the largest, descending
    /// (all 0 when there was no plane).
    pub singular_values: [f64; 3],
    /// Whether and how the point fell back.
    pub fallback: Fallback,
    /// The centroid x0 of the cube's bipolar-edge crossings (world units),
    /// where the vertex goes if the selection leaves it alone.
    pub centroid: [f64; 3],
}

impl CubeVertex {
    /// True iff the vertex may be selected as sharp: an edge or corner point that
    /// came from the least squares, not from a centroid.
    pub fn is_candidate(&self) -> bool {
        self.rank >= 2
            && self.class != VertexClass::Smooth
            && matches!(self.fallback, Fallback::None | Fallback::Reduced { .. })
    }

    /// True iff the point is not the full-rank least-squares point.
    pub fn fell_back(&self) -> bool {
        self.fallback != Fallback::None
    }
}

/// Positions the vertices of cubes one at a time for one grid and isovalue,
/// reusing its buffers (no allocation per cube).
#[derive(Clone, Debug)]
pub struct Positioner {
    grid: Grid,
    iso: f32,
    params: PositionParams,
    selector: GradientSelector,
    /// The last cube's planes: unit normal and the plane's point nearest its
    /// anchor, relative to x0 (for [`Positioner::checked_rank`]); filled only
    /// when [`PositionParams::max_curvature_share`] needs them.
    normals: Vec<PlaneSample>,
    /// Scratch of the cluster tests.
    profile: Vec<ProfileSample>,
    sorted: Vec<(f64, f64, f64)>,
    /// [`PositionParams::plane_reach`] in world units (infinite when off),
    /// fixed with the grid.
    reach: f64,
}

impl Positioner {
    /// A positioner for `grid` at isovalue `iso`; an error if a parameter is out
    /// of range, the isovalue is not finite, or the grid's spacing is not
    /// positive and finite.
    pub fn new(grid: Grid, iso: f32, params: PositionParams) -> Result<Self> {
        params.validate()?;
        if !iso.is_finite() {
            return Err(Error::Usage(format!("isovalue must be finite, got {iso}")));
        }
        let spacing_ok = grid.spacing.iter().all(|&h| h.is_finite() && h > 0.0);
        if !spacing_ok || !grid.origin.iter().all(|o| o.is_finite()) {
            return Err(Error::Other(format!(
                "grid spacing {:?} / origin {:?}: spacing must be positive and finite",
                grid.spacing, grid.origin
            )));
        }
        let hmin = grid.spacing.iter().copied().fold(f64::INFINITY, f64::min);
        let reach = match params.plane_reach {
            r if r > 0.0 => r * hmin,
            _ => f64::INFINITY,
        };
        Ok(Positioner {
            grid,
            iso,
            params,
            reach,
            selector: GradientSelector::new(params.merge_subgrid)?,
            normals: Vec::new(),
            profile: Vec::new(),
            sorted: Vec::new(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &PositionParams {
        &self.params
    }

    /// The gradients the last [`Positioner::position`] used.
    pub fn last_selection(&self) -> &[SelectedGradient] {
        self.selector.selected()
    }

    /// What the last gradient selection saw.
    pub fn last_stats(&self) -> SelectionStats {
        self.selector.stats()
    }

    /// The MERGESHARP vertex of cube `cube` (index of its lowest corner), which
    /// must be an active cube (a bipolar edge) with all corners on the grid;
    /// an error otherwise.
    pub fn position<S: GridSamples + ?Sized>(
        &mut self,
        samples: &S,
        cube: [i64; 3],
    ) -> Result<CubeVertex> {
        self.position_with(samples, cube, None)
    }

    /// [`Positioner::position`] with a [`VertexFacts`] cache that only ever
    /// serves this volume (the same result, less work for neighbouring cubes).
    pub fn position_with<S: GridSamples + ?Sized>(
        &mut self,
        samples: &S,
        cube: [i64; 3],
        facts: Option<&mut VertexFacts>,
    ) -> Result<CubeVertex> {
        let corners = self.corner_values(samples, cube)?;
        let x0 = self.crossing_centroid_of(cube, &corners, &ALL_EDGES)?;
        let set = self.params.gradient_set;
        let chosen = self
            .selector
            .select_with(samples, &self.grid, cube, self.iso, set, facts);
        // The dual contouring baseline keeps the paper's vertex planes: it is the
        // reference the comparison of paper Table 5 is made against.
        let (offset, reach) = match set {
            GradientSet::CubeCorners => (PlaneOffset::Vertex, f64::INFINITY),
            GradientSet::Extended => (self.params.plane_offset, self.reach),
        };
        let weight = Proximity::new(&self.grid, self.params.smooth_radius);
        let rank_weight = Proximity::new(&self.grid, self.params.rank_radius);
        let planes = Planes::accumulate(
            &self.grid,
            chosen,
            self.iso,
            (x0, reach),
            offset,
            (weight, rank_weight),
            (self.params.max_curvature_share > 0.0).then_some(&mut self.normals),
        );
        Ok(self.solve(cube, x0, &planes))
    }

    /// x0 of cube `cube`: the centroid of the crossings of all its bipolar edges
    /// (world units). An error if the cube is not active or not on the grid.
    pub fn crossing_centroid<S: GridSamples + ?Sized>(
        &self,
        samples: &S,
        cube: [i64; 3],
    ) -> Result<[f64; 3]> {
        let corners = self.corner_values(samples, cube)?;
        self.crossing_centroid_of(cube, &corners, &ALL_EDGES)
    }

    /// The vertex of one DMC patch of a cube with several patches: the centroid
    /// of the crossings on the patch's cube edges `edges` (numbering of
    /// [`crate::dmc::EDGE_CORNERS`]), world units. Such vertices are smooth.
    /// Edges that are not bipolar are ignored; an error if an edge number is
    /// ≥ 12 or none of the edges is bipolar.
    pub fn patch_centroid<S: GridSamples + ?Sized>(
        &self,
        samples: &S,
        cube: [i64; 3],
        edges: &[u8],
    ) -> Result<[f64; 3]> {
        if let Some(&e) = edges.iter().find(|&&e| e >= 12) {
            return Err(Error::Other(format!(
                "cube edge {e} does not exist (edges are 0..12)"
            )));
        }
        let corners = self.corner_values(samples, cube)?;
        self.crossing_centroid_of(cube, &corners, edges)
    }

    /// The scalars at the 8 corners of `cube`, in [`CORNER_OFFSETS`] order.
    fn corner_values<S: GridSamples + ?Sized>(
        &self,
        samples: &S,
        cube: [i64; 3],
    ) -> Result<[f32; 8]> {
        let on_grid = (0..3).all(|d| cube[d] >= 0 && cube[d] < self.grid.dims[d] as i64 - 1);
        if !on_grid {
            return Err(Error::Other(format!(
                "cube {cube:?} is not inside the grid {:?}",
                self.grid.dims
            )));
        }
        let mut values = [0.0f32; 8];
        for (value, off) in values.iter_mut().zip(CORNER_OFFSETS) {
            let v = [0, 1, 2].map(|d| cube[d] + off[d] as i64);
            *value = samples.scalar(v).ok_or_else(|| {
                Error::Other(format!("no scalar for vertex {v:?} of cube {cube:?}"))
            })?;
        }
        Ok(values)
    }

    /// Centroid (world) of the crossings of the bipolar edges among `edges`.
    fn crossing_centroid_of(
        &self,
        cube: [i64; 3],
        corners: &[f32; 8],
        edges: &[u8],
    ) -> Result<[f64; 3]> {
        let mut sum = [0.0f64; 3];
        let mut count = 0usize;
        for &e in edges {
            let [a, b] = EDGE_CORNERS[e as usize % 12].map(|c| c as usize);
            let (sa, sb) = (corners[a], corners[b]);
            if is_below(sa, self.iso) == is_below(sb, self.iso) {
                continue;
            }
            let t = crossing_fraction(sa, sb, self.iso);
            let mut idx = CORNER_OFFSETS[a].map(|o| o as f64);
            idx[EDGE_AXIS[e as usize % 12] as usize] += t;
            let idx = [0, 1, 2].map(|d| cube[d] as f64 + idx[d]);
            let p = self.grid.world(idx);
            (0..3).for_each(|d| sum[d] += p[d]);
            count += 1;
        }
        if count == 0 {
            return Err(Error::Other(format!(
                "cube {cube:?} has no bipolar edge among {edges:?} at isovalue {}",
                self.iso
            )));
        }
        Ok(sum.map(|s| s / count as f64))
    }

    /// Least squares with far retries; see the module docs.
    fn solve(&mut self, cube: [i64; 3], x0: [f64; 3], planes: &Planes) -> CubeVertex {
        if planes.count == 0 {
            return self.centroid_vertex(cube, x0, 0, Fallback::NoGradient);
        }
        let Some(eig) = planes.eigen() else {
            return self.centroid_vertex(cube, x0, planes.count, Fallback::Unsolvable);
        };
        let sv = eig.relative_singular_values();
        // The rank from the proximity-weighted normals where asked for
        // (PositionParams::rank_radius); the point always from all planes.
        let rank_eig = planes.rank_eigen();
        let rank_sv = rank_eig
            .as_ref()
            .map(|e| e.relative_singular_values())
            .unwrap_or(sv);
        let k_svd = rank_sv
            .iter()
            .take_while(|&&s| s * s >= self.params.sv_threshold)
            .count()
            .max(1);
        let k_svd = self.checked_rank(
            k_svd,
            planes.count,
            &rank_eig.as_ref().unwrap_or(&eig).vectors,
        );
        let coef = eig.coefficients(&planes.atb, k_svd);
        let limit = 0.5 + self.params.far_dist;
        let smooth_limit = 0.5 + self.params.smooth_far_dist.min(self.params.far_dist);
        for k in (1..=k_svd).rev() {
            let x = match (k, planes.weighted) {
                (1, Some((wata, watb))) => eig
                    .smooth_point(x0, &wata, &watb)
                    .unwrap_or_else(|| eig.point(x0, &coef, 1)),
                _ => eig.point(x0, &coef, k),
            };
            let dist = self.linf_from_centre(cube, x);
            if dist <= if k == 1 { smooth_limit } else { limit } {
                let fallback = if k == k_svd {
                    Fallback::None
                } else {
                    Fallback::Reduced { from: k_svd as u8 }
                };
                return CubeVertex {
                    position: x,
                    class: VertexClass::from_rank(k as u8),
                    rank: k as u8,
                    linf_dist: dist,
                    edge_dir: if k == 2 {
                        eig.null_direction()
                    } else {
                        [0.0; 3]
                    },
                    num_gradients: planes.count,
                    singular_values: sv,
                    fallback,
                    centroid: x0,
                };
            }
        }
        let fallback = Fallback::FarCentroid { from: k_svd as u8 };
        let mut v = self.centroid_vertex(cube, x0, planes.count, fallback);
        v.singular_values = sv;
        v
    }

    /// `k`, or 1 where an edge (k = 2) does not hold up: fewer planes than
    /// [`PositionParams::min_sharp_planes`], or normals that turn with the
    /// position across it rather than jump
    /// ([`PositionParams::max_curvature_share`], [`super::clusters`]).
    fn checked_rank(&mut self, k: usize, planes: u16, axes: &[Vector3<f64>; 3]) -> usize {
        if k != 2 {
            return k;
        }
        if usize::from(planes) < self.params.min_sharp_planes {
            return 1;
        }
        let limit = self.params.max_curvature_share;
        if limit > 0.0 {
            self.fill_edge_profile(axes);
            if curvature_share(&self.profile, &mut self.sorted).is_some_and(|q| q >= limit) {
                return 1;
            }
        }
        k
    }

    /// The last cube's normals as seen across a candidate edge along `axes[2]`:
    /// angle in the plane of `axes[0]` (turned toward the normals, so angles
    /// lie around 0 and not across ±π) and `axes[1]`, position along
    /// `axes[1]`. A normal leaning along the edge (a face that ends it, at a
    /// corner) is not across it and gets weight 0.
    fn fill_edge_profile(&mut self, axes: &[Vector3<f64>; 3]) {
        let lead: f64 = self
            .normals
            .iter()
            .map(|p| Vector3::from(p.normal).dot(&axes[0]))
            .sum();
        let e0 = if lead < 0.0 { -axes[0] } else { axes[0] };
        self.profile.clear();
        self.profile.extend(self.normals.iter().map(|p| {
            let n = Vector3::from(p.normal);
            let (x, y) = (n.dot(&e0), n.dot(&axes[1]));
            let along_edge = n.dot(&axes[2]).abs() > ALONG_EDGE;
            ProfileSample {
                angle: y.atan2(x),
                across: Vector3::from(p.foot).dot(&axes[1]),
                weight: if along_edge { 0.0 } else { x.hypot(y) },
            }
        }));
    }

    /// The smooth vertex at the centroid x0.
    fn centroid_vertex(&self, cube: [i64; 3], x0: [f64; 3], n: u16, fb: Fallback) -> CubeVertex {
        CubeVertex {
            position: x0,
            class: VertexClass::Smooth,
            rank: 0,
            linf_dist: self.linf_from_centre(cube, x0),
            edge_dir: [0.0; 3],
            num_gradients: n,
            singular_values: [0.0; 3],
            fallback: fb,
            centroid: x0,
        }
    }

    /// τ-space L∞ distance of world point `x` from the centre of `cube`.
    fn linf_from_centre(&self, cube: [i64; 3], x: [f64; 3]) -> f64 {
        let u = self.grid.to_unit(x);
        (0..3)
            .map(|d| (u[d] - (cube[d] as f64 + 0.5)).abs())
            .fold(0.0, f64::max)
    }
}

/// All 12 cube edges.
const ALL_EDGES: [u8; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];

/// Where the isovalue crosses the edge from value `sa` (t = 0) to `sb` (t = 1),
/// by linear interpolation; the midpoint when |Δs| ≤ 1e-6·max(|sa|, |sb|) or
/// the interpolation is not a finite number (a NaN end).
fn crossing_fraction(sa: f32, sb: f32, iso: f32) -> f64 {
    let (sa, sb, iso) = (sa as f64, sb as f64, iso as f64);
    let ds = sb - sa;
    // `<=` is false for NaN, so the NaN case needs its own test.
    if ds.is_nan() || ds.abs() <= 1e-6 * sa.abs().max(sb.abs()) {
        return 0.5;
    }
    let t = (iso - sa) / ds;
    if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// |n·e₂| above which a normal leans along a candidate edge (sin 20°) and is
/// left out of the profile across it ([`Positioner::fill_edge_profile`]).
const ALONG_EDGE: f64 = 0.342;

/// One plane as [`Positioner::checked_rank`] sees it (relative to x0).
#[derive(Clone, Copy, Debug)]
struct PlaneSample {
    normal: [f64; 3],
    /// The plane's point nearest its anchor (vertex or crossings).
    foot: [f64; 3],
}

/// The normal equations of the planes, relative to x0: AᵀA = Σ n nᵀ and
/// Aᵀ(b − A x0) = Σ n (d − n·x0); with a [`Proximity`], the same sums weighted
/// by it, for the smooth point.
struct Planes {
    ata: [[f64; 3]; 3],
    atb: [f64; 3],
    count: u16,
    weighted: Option<([[f64; 3]; 3], [f64; 3])>,
    /// Σ w n nᵀ with the rank weights ([`PositionParams::rank_radius`]).
    rank_ata: Option<[[f64; 3]; 3]>,
}

/// m += w n nᵀ on and above the diagonal (the sums are symmetric; see
/// [`mirror_upper`]).
///
/// Written out entry by entry (the same operations in the same order as a
/// loop over j ≥ i): the iterator form copied `n` through the stack and
/// stalled on the store forwarding, 13 % of a noisy volume's run.
#[inline]
fn add_outer(m: &mut [[f64; 3]; 3], n: [f64; 3], w: f64) {
    let [wn0, wn1, wn2] = [w * n[0], w * n[1], w * n[2]];
    m[0][0] += wn0 * n[0];
    m[0][1] += wn0 * n[1];
    m[0][2] += wn0 * n[2];
    m[1][1] += wn1 * n[1];
    m[1][2] += wn1 * n[2];
    m[2][2] += wn2 * n[2];
}

/// Copies the upper triangle of `m` below the diagonal.
fn mirror_upper(m: &mut [[f64; 3]; 3]) {
    for (i, j) in [(1, 0), (2, 0), (2, 1)] {
        m[i][j] = m[j][i];
    }
}

/// The weight exp(−r²/2ρ²) of a plane anchored r (world) from x0, ρ =
/// `smooth_radius` smallest spacings ([`PositionParams::smooth_radius`]);
/// `None` for ρ = 0.
#[derive(Clone, Copy)]
struct Proximity {
    inv_two_rho2: f64,
}

impl Proximity {
    fn new(grid: &Grid, radius: f64) -> Option<Self> {
        let hmin = grid.spacing.iter().copied().fold(f64::INFINITY, f64::min);
        let rho = radius * hmin;
        (rho > 0.0).then(|| Proximity {
            inv_two_rho2: 0.5 / (rho * rho),
        })
    }

    fn weight(&self, rel: [f64; 3]) -> f64 {
        let r2 = rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2];
        (-r2 * self.inv_two_rho2).exp()
    }
}

impl Planes {
    /// Sums the plane of every chosen gradient (paper Section 5) that passes
    /// within `reach` (world) of x0 ([`PositionParams::plane_reach`]).
    ///
    /// With [`PlaneOffset::Crossing`] the plane with normal g_v passes through
    /// the mean of the isovalue crossings on v's bipolar grid edges instead of
    /// the paper's linear extrapolation from v (see [`PlaneOffset`]).
    fn accumulate(
        grid: &Grid,
        chosen: &[SelectedGradient],
        iso: f32,
        (x0, reach): ([f64; 3], f64),
        plane_offset: PlaneOffset,
        (proximity, rank_weight): (Option<Proximity>, Option<Proximity>),
        mut normals: Option<&mut Vec<PlaneSample>>,
    ) -> Self {
        if let Some(n) = normals.as_mut() {
            n.clear();
        }
        let mut p = Planes {
            ata: [[0.0; 3]; 3],
            atb: [0.0; 3],
            count: 0,
            weighted: proximity.map(|_| ([[0.0; 3]; 3], [0.0; 3])),
            rank_ata: rank_weight.map(|_| [[0.0; 3]; 3]),
        };
        for sg in chosen {
            let g = sg.gradient.map(|c| c as f64);
            let mag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if !(mag > 0.0 && mag.is_finite()) {
                continue;
            }
            let n = g.map(|c| c / mag);
            let pv = grid.world(sg.vertex.map(|c| c as f64));
            let rel = [0, 1, 2].map(|d| pv[d] - x0[d]);
            let mut d = n[0] * rel[0] + n[1] * rel[1] + n[2] * rel[2]
                - (sg.scalar as f64 - iso as f64) / mag;
            let mut anchor = rel;
            if plane_offset == PlaneOffset::Crossing {
                if let Some(c) = sg.crossing {
                    d = (0..3).map(|k| n[k] * (c[k] - x0[k])).sum();
                    anchor = [0, 1, 2].map(|k| c[k] - x0[k]);
                }
            }
            // PositionParams::plane_reach: a plane that passes far from x0
            // belongs to another face or sheet.
            if d.abs() > reach {
                continue;
            }
            add_outer(&mut p.ata, n, 1.0);
            for (b, ni) in p.atb.iter_mut().zip(n) {
                *b += ni * d;
            }
            if let (Some(w), Some(ra)) = (rank_weight, p.rank_ata.as_mut()) {
                add_outer(ra, n, w.weight(anchor));
            }
            if let Some(samples) = normals.as_mut() {
                let off = n[0] * anchor[0] + n[1] * anchor[1] + n[2] * anchor[2] - d;
                samples.push(PlaneSample {
                    normal: n,
                    foot: [0, 1, 2].map(|k| anchor[k] - off * n[k]),
                });
            }
            if let (Some(w), Some((wata, watb))) = (proximity, p.weighted.as_mut()) {
                let w = w.weight(anchor);
                add_outer(wata, n, w);
                for (b, ni) in watb.iter_mut().zip(n) {
                    *b += w * ni * d;
                }
            }
            p.count += 1;
        }
        for m in [
            Some(&mut p.ata),
            p.rank_ata.as_mut(),
            p.weighted.as_mut().map(|w| &mut w.0),
        ]
        .into_iter()
        .flatten()
        {
            mirror_upper(m);
        }
        p
    }

    /// The eigen decomposition of the rank-weighted normal matrix, if kept.
    fn rank_eigen(&self) -> Option<Eigen> {
        let ata = self.rank_ata?;
        Planes {
            ata,
            atb: [0.0; 3],
            count: self.count,
            weighted: None,
            rank_ata: None,
        }
        .eigen()
    }

    /// Eigen decomposition of AᵀA, eigenvalues descending; `None` if the sums are
    /// not finite or the solver does not converge.
    fn eigen(&self) -> Option<Eigen> {
        let finite = self
            .ata
            .iter()
            .flatten()
            .chain(&self.atb)
            .all(|x| x.is_finite());
        if !finite {
            return None;
        }
        let m = Matrix3::from_fn(|i, j| self.ata[i][j]);
        let e = SymmetricEigen::try_new(m, f64::EPSILON, 1000)?;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
        let values = order.map(|i| e.eigenvalues[i].max(0.0));
        let vectors = order.map(|i| {
            let c = e.eigenvectors.column(i);
            Vector3::new(c[0], c[1], c[2])
        });
        (values[0] > 0.0).then_some(Eigen { values, vectors })
    }
}

/// AᵀA = Σ λᵢ eᵢ eᵢᵀ with λ₀ ≥ λ₁ ≥ λ₂ ≥ 0 (λᵢ = σᵢ², σ the singular values of A).
struct Eigen {
    values: [f64; 3],
    vectors: [Vector3<f64>; 3],
}

impl Eigen {
    /// σᵢ/σ₀, descending.
    fn relative_singular_values(&self) -> [f64; 3] {
        let s0 = self.values[0].sqrt();
        self.values.map(|l| l.sqrt() / s0)
    }

    /// The coordinates (eᵢ·r)/λᵢ of the pseudo-inverse solution for the first
    /// `k` directions (0 for the others).
    fn coefficients(&self, atb: &[f64; 3], k: usize) -> [f64; 3] {
        let r = Vector3::new(atb[0], atb[1], atb[2]);
        let mut c = [0.0; 3];
        for (i, ci) in c.iter_mut().enumerate().take(k) {
            *ci = self.vectors[i].dot(&r) / self.values[i];
        }
        c
    }

    /// x = x0 + Σ_{i<k} cᵢ eᵢ: Lindstrom's truncated pseudo-inverse point.
    fn point(&self, x0: [f64; 3], coef: &[f64; 3], k: usize) -> [f64; 3] {
        let mut x = Vector3::new(x0[0], x0[1], x0[2]);
        for (v, c) in self.vectors.iter().zip(coef).take(k) {
            x += v * *c;
        }
        [x[0], x[1], x[2]]
    }

    /// The smooth (k = 1) point from the proximity-weighted sums: x0 moved along
    /// the dominant normal e₀ to the weighted least-squares plane,
    /// x0 + e₀ (e₀·Σwnd)/(e₀ᵀ Σwnnᵀ e₀); `None` if the weights are too small
    /// to carry it (every plane many radii away).
    fn smooth_point(
        &self,
        x0: [f64; 3],
        wata: &[[f64; 3]; 3],
        watb: &[f64; 3],
    ) -> Option<[f64; 3]> {
        let e = self.vectors[0];
        let num = e[0] * watb[0] + e[1] * watb[1] + e[2] * watb[2];
        let den: f64 = (0..3)
            .map(|i| (0..3).map(|j| e[i] * wata[i][j] * e[j]).sum::<f64>())
            .sum();
        if !(den > 1e-9 && num.is_finite()) {
            return None;
        }
        let t = num / den;
        Some([x0[0] + e[0] * t, x0[1] + e[1] * t, x0[2] + e[2] * t])
    }

    /// The unit eigenvector of the smallest eigenvalue (the edge direction for
    /// k = 2), signed so that its largest component is positive.
    fn null_direction(&self) -> [f64; 3] {
        let v = self.vectors[2];
        let big = (0..3)
            .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
            .unwrap_or(0);
        let s = if v[big] < 0.0 { -1.0 } else { 1.0 };
        let n = v.norm();
        if n > 0.0 {
            [v[0] * s / n, v[1] * s / n, v[2] * s / n]
        } else {
            [0.0; 3]
        }
    }
}
