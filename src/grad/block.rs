//! The scalar neighbourhoods RELIABLEGRAD reads.
//!
//! * [`Scalars`]: the window's slices k−reach ..= k+reach, for central
//!   differences and as the [`Block`] of the stage's ScalarTests (no copy).
//! * [`Block`]: scalars as a stack of planes, each x fastest with a row
//!   stride, so that ScalarTest finds the sample at offset Δ from its vertex
//!   in plane `centre + Δz` at `base + Δx + Δy·row` whatever the axis. The
//!   single-vertex path builds one from the (2r+1)³ [`Cube`] around its
//!   vertex.
//!
//! ```text
//!   stage:  planes = window slices k−reach ..= k+reach   row = nx,     base = j·nx + i
//!   cube:   planes = (2r+1) planes of (2r+1)²           row = 2r+1,   base = r·(2r+1) + r
//! ```

use crate::grid::SliceWindow;

/// The scalar slices around one slice k, k−reach ..= k+reach, and the grid dims.
pub(crate) struct Scalars<'a> {
    /// Slice k−reach+t at index t; empty if off the grid.
    slices: Vec<&'a [f32]>,
    reach: usize,
    dims: [usize; 3],
    k: usize,
}

impl<'a> Scalars<'a> {
    /// Collects slices k−reach ..= k+reach from `window`, which must hold every
    /// one of them that is on the grid (checked by the caller).
    pub fn new(window: &'a SliceWindow<f32>, dims: [usize; 3], k: usize, reach: usize) -> Self {
        let slices = (0..=2 * reach)
            .map(|t| {
                window
                    .get(k as isize + t as isize - reach as isize)
                    .unwrap_or(&[])
            })
            .collect();
        Scalars {
            slices,
            reach,
            dims,
            k,
        }
    }

    /// The grid dims.
    #[inline]
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The z of the centre slice.
    #[inline]
    pub fn k(&self) -> usize {
        self.k
    }

    /// Scalar slice k+dz, `None` off the grid or beyond the reach.
    #[inline]
    pub fn slice(&self, dz: isize) -> Option<&'a [f32]> {
        let t = usize::try_from(dz + self.reach as isize).ok()?;
        let s = *self.slices.get(t)?;
        (!s.is_empty()).then_some(s)
    }

    /// The slices as a [`Block`] (planes off the grid are empty and never read).
    pub fn block(&self) -> Block<'_> {
        Block {
            planes: &self.slices,
            centre: self.reach as i64,
            row: self.dims[0] as i64,
        }
    }

    /// The ScalarTest site of vertex (i, j) of slice k, half-widths `r` per axis.
    #[inline]
    pub fn site(&self, i: usize, j: usize, r: [usize; 3]) -> Site {
        Site {
            base: (j * self.dims[0] + i) as i64,
            ranges: offset_ranges(self.dims, [i, j, self.k], r),
        }
    }
}

/// Scalars as a stack of planes (x fastest, rows `row` apart).
#[derive(Clone, Copy)]
pub(crate) struct Block<'a> {
    pub planes: &'a [&'a [f32]],
    /// Index of the plane at Δz = 0.
    pub centre: i64,
    /// Distance between rows within a plane.
    pub row: i64,
}

impl Block<'_> {
    /// The sample at plane offset `dz` and in-plane index `idx` as f64; NaN
    /// outside the planes (never reached: ScalarTest only visits on-grid
    /// offsets, which are inside).
    #[inline(always)]
    pub fn at(&self, dz: i64, idx: i64) -> f64 {
        let plane = self.planes.get((self.centre + dz) as usize);
        match plane.and_then(|p| p.get(idx as usize)) {
            Some(&s) => s as f64,
            None => f64::NAN,
        }
    }
}

/// Where ScalarTest runs: the vertex's in-plane index in its [`Block`] and
/// the on-grid offsets of its subgrid along each axis, (lo, hi).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Site {
    pub base: i64,
    pub ranges: [(i64, i64); 3],
}

/// The on-grid offsets −r_d ..= r_d around vertex `idx` along each axis d, (lo, hi).
pub(crate) fn offset_ranges(dims: [usize; 3], idx: [usize; 3], r: [usize; 3]) -> [(i64, i64); 3] {
    let axis = |c: usize, n: usize, r: usize| (-(r.min(c) as i64), r.min(n - 1 - c) as i64);
    [
        axis(idx[0], dims[0], r[0]),
        axis(idx[1], dims[1], r[1]),
        axis(idx[2], dims[2], r[2]),
    ]
}

/// The (2r+1)³ cube of scalars centred on one vertex, NaN where off the grid:
/// the single-vertex path's neighbourhood, so that it reads only what it needs.
pub(crate) struct Cube {
    data: Vec<f32>,
    r: usize,
    site: Site,
}

impl Cube {
    /// The cube around vertex (i, j, k) of `sc` (whose reach must be ≥ r), whose
    /// site visits the half-widths `radii` (each ≤ r).
    pub fn new(sc: &Scalars, i: usize, j: usize, r: usize, radii: [usize; 3]) -> Self {
        let l = 2 * r + 1;
        let [nx, ny, _] = sc.dims();
        let mut data = vec![f32::NAN; l * l * l];
        for (t, plane) in data.chunks_mut(l * l).enumerate() {
            let Some(s) = sc.slice(t as isize - r as isize) else {
                continue;
            };
            for (u, row) in plane.chunks_mut(l).enumerate() {
                let y = j as isize + u as isize - r as isize;
                if !(0..ny as isize).contains(&y) {
                    continue;
                }
                for (w, out) in row.iter_mut().enumerate() {
                    let x = i as isize + w as isize - r as isize;
                    if (0..nx as isize).contains(&x) {
                        *out = s[y as usize * nx + x as usize];
                    }
                }
            }
        }
        let site = Site {
            base: (r * l + r) as i64,
            ranges: offset_ranges(sc.dims(), [i, j, sc.k()], radii),
        };
        Cube { data, r, site }
    }

    /// The cube's planes, for [`Cube::block`].
    pub fn planes(&self) -> Vec<&[f32]> {
        let l = 2 * self.r + 1;
        self.data.chunks(l * l).collect()
    }

    /// The cube as a [`Block`] over `planes` (from [`Cube::planes`]).
    pub fn block<'a>(&self, planes: &'a [&'a [f32]]) -> Block<'a> {
        Block {
            planes,
            centre: self.r as i64,
            row: (2 * self.r + 1) as i64,
        }
    }

    /// The site of the centre vertex.
    pub fn site(&self) -> Site {
        self.site
    }
}
