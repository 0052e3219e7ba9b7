//! Central differences, paper equation (1), in unit-grid (τ-space) units.
//!
//! g′_d(x) = (s(x + e_d) − s(x − e_d)) / 2, the derivative per voxel edge; the
//! world gradient of eq. (1), (s(x+u_d) − s(x−u_d)) / (2|u_d|), is g′_d / |u_d|
//! ([`to_world`]). At the first/last vertex along an axis the one-sided
//! difference (s1 − s0) is used (world: (s1 − s0)/|u_d|), and along an axis with
//! a single vertex the derivative is 0. Differences are taken in f64 and rounded
//! once to f32, so both code paths below give the same bits.

use super::block::Scalars;
use std::ops::Range;

/// One τ-space derivative from the samples before, at and after a vertex
/// (`None` off the grid): central, one-sided at the grid boundary, or 0.
#[inline]
pub(crate) fn diff(minus: Option<f32>, centre: f32, plus: Option<f32>) -> f32 {
    match (minus, plus) {
        (Some(m), Some(p)) => ((p as f64 - m as f64) * 0.5) as f32,
        (None, Some(p)) => (p as f64 - centre as f64) as f32,
        (Some(m), None) => (centre as f64 - m as f64) as f32,
        (None, None) => 0.0,
    }
}

/// τ-space gradient → world gradient: each component divided by its spacing.
#[inline]
pub(crate) fn to_world(g: [f32; 3], spacing: [f64; 3]) -> [f32; 3] {
    [
        (g[0] as f64 / spacing[0]) as f32,
        (g[1] as f64 / spacing[1]) as f32,
        (g[2] as f64 / spacing[2]) as f32,
    ]
}

/// Central differences of rows `rows` of one z-slice into `out`, which holds
/// exactly those rows in the ring's layout: per row, the nx x-components, then
/// the nx y-components, then the nx z-components. `below`/`above` are the
/// scalar slices z−1 and z+1 (`None` off the grid); `here` is slice z; all are
/// nx·ny samples.
pub(crate) fn central_rows(
    below: Option<&[f32]>,
    here: &[f32],
    above: Option<&[f32]>,
    nx: usize,
    ny: usize,
    rows: Range<usize>,
    out: &mut [f32],
) {
    for (j, out_row) in rows.zip(out.chunks_mut(3 * nx)) {
        let base = j * nx;
        let row = &here[base..base + nx];
        let (ox, rest) = out_row.split_at_mut(nx);
        let (oy, oz) = rest.split_at_mut(nx);
        for (i, o) in ox.iter_mut().enumerate() {
            *o = diff((i > 0).then(|| row[i - 1]), row[i], row.get(i + 1).copied());
        }
        let prev = (j > 0).then(|| &here[base - nx..base]);
        let next = (j + 1 < ny).then(|| &here[base + nx..base + 2 * nx]);
        vertical(prev, row, next, oy);
        let lo = below.map(|s| &s[base..base + nx]);
        let hi = above.map(|s| &s[base..base + nx]);
        vertical(lo, row, hi, oz);
    }
}

/// One row of derivatives across rows (y) or slices (z): central if both the
/// previous and the next row exist, one-sided if one does, else 0.
fn vertical(prev: Option<&[f32]>, row: &[f32], next: Option<&[f32]>, out: &mut [f32]) {
    match (prev, next) {
        (Some(p), Some(n)) => {
            for ((o, a), b) in out.iter_mut().zip(p).zip(n) {
                *o = diff(Some(*a), 0.0, Some(*b));
            }
        }
        (None, Some(n)) => {
            for ((o, c), b) in out.iter_mut().zip(row).zip(n) {
                *o = diff(None, *c, Some(*b));
            }
        }
        (Some(p), None) => {
            for ((o, c), a) in out.iter_mut().zip(row).zip(p) {
                *o = diff(Some(*a), *c, None);
            }
        }
        (None, None) => out.fill(0.0),
    }
}

/// The τ-space gradient at vertex (i, j, k+dz) straight from the scalars (the
/// single-vertex path); the same bits as [`central_rows`]. `None` if slice
/// k+dz is off the grid.
pub(crate) fn central_at(sc: &Scalars, i: usize, j: usize, dz: isize) -> Option<[f32; 3]> {
    let [nx, ny, _] = sc.dims();
    let s = sc.slice(dz)?;
    let idx = j * nx + i;
    let c = s[idx];
    let gx = diff(
        (i > 0).then(|| s[idx - 1]),
        c,
        (i + 1 < nx).then(|| s[idx + 1]),
    );
    let gy = diff(
        (j > 0).then(|| s[idx - nx]),
        c,
        (j + 1 < ny).then(|| s[idx + nx]),
    );
    let gz = diff(
        sc.slice(dz - 1).map(|t| t[idx]),
        c,
        sc.slice(dz + 1).map(|t| t[idx]),
    );
    Some([gx, gy, gz])
}
