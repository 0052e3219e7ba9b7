//! [`ArraySamples`]: an in-memory [`GridSamples`] over whole arrays, for tests,
//! benchmarks and small volumes.

use super::GridSamples;
use crate::error::{Error, Result};
use crate::grid::Grid;

/// Scalars and world-space gradients of a whole (small) grid in memory, x
/// fastest, then y, then z.
#[derive(Clone, Debug, PartialEq)]
pub struct ArraySamples {
    dims: [usize; 3],
    scalars: Vec<f32>,
    gradients: Vec<[f32; 3]>,
}

impl ArraySamples {
    /// Wraps `scalars` and `gradients` of a grid of `dims`; an error if either
    /// length differs from the number of grid vertices.
    pub fn new(dims: [usize; 3], scalars: Vec<f32>, gradients: Vec<[f32; 3]>) -> Result<Self> {
        let n = dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
            .ok_or_else(|| Error::Other(format!("grid {dims:?} is too large for memory")))?;
        if scalars.len() != n || gradients.len() != n {
            return Err(Error::Other(format!(
                "ArraySamples: grid {dims:?} has {n} vertices, got {} scalars and {} gradients",
                scalars.len(),
                gradients.len()
            )));
        }
        Ok(ArraySamples {
            dims,
            scalars,
            gradients,
        })
    }

    /// Samples an analytic field: `field(p)` gives the scalar and world-space
    /// gradient at world position `p` of every vertex of `grid`.
    pub fn from_fn(grid: &Grid, field: impl Fn([f64; 3]) -> (f32, [f32; 3])) -> Result<Self> {
        let [nx, ny, nz] = grid.dims;
        let n = nx
            .checked_mul(ny)
            .and_then(|a| a.checked_mul(nz))
            .ok_or_else(|| Error::Other(format!("grid {:?} is too large", grid.dims)))?;
        let mut scalars = Vec::with_capacity(n);
        let mut gradients = Vec::with_capacity(n);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let (s, g) = field(grid.world([i as f64, j as f64, k as f64]));
                    scalars.push(s);
                    gradients.push(g);
                }
            }
        }
        ArraySamples::new(grid.dims, scalars, gradients)
    }

    /// Number of vertices along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The linear index of vertex `v`, or `None` if it is off the grid.
    pub fn index(&self, v: [i64; 3]) -> Option<usize> {
        let mut idx = 0usize;
        for d in (0..3).rev() {
            let c = usize::try_from(v[d]).ok().filter(|&c| c < self.dims[d])?;
            idx = idx * self.dims[d] + c;
        }
        Some(idx)
    }

    /// Sets the gradient at `v` (no effect off the grid): e.g. `(0,0,0)` to mimic
    /// a gradient RELIABLEGRAD rejected.
    pub fn set_gradient(&mut self, v: [i64; 3], g: [f32; 3]) {
        if let Some(i) = self.index(v) {
            self.gradients[i] = g;
        }
    }

    /// Sets the scalar at `v` (no effect off the grid).
    pub fn set_scalar(&mut self, v: [i64; 3], s: f32) {
        if let Some(i) = self.index(v) {
            self.scalars[i] = s;
        }
    }

    /// Zeroes the gradient of every vertex for which `pred(vertex)` is true
    /// (mimics RELIABLEGRAD rejecting gradients near sharp features).
    pub fn zero_gradients_where(&mut self, pred: impl Fn([i64; 3]) -> bool) {
        let [nx, ny, nz] = self.dims;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let v = [i as i64, j as i64, k as i64];
                    if pred(v) {
                        self.gradients[i + nx * (j + ny * k)] = [0.0; 3];
                    }
                }
            }
        }
    }
}

impl GridSamples for ArraySamples {
    fn scalar(&self, v: [i64; 3]) -> Option<f32> {
        self.index(v).map(|i| self.scalars[i])
    }

    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]> {
        self.index(v).map(|i| self.gradients[i])
    }

    fn row(&self, start: [i64; 3], scalars: &mut [f32], gradients: &mut [[f32; 3]]) -> u32 {
        // Clip the run to the grid in i128, so no start can overflow.
        let len = scalars.len().min(gradients.len()).min(32) as i128;
        let s0 = start[0] as i128;
        let (x0, x1) = (s0.max(0), (s0 + len).min(self.dims[0] as i128));
        if x0 >= x1 {
            return 0;
        }
        let Some(first) = self.index([x0 as i64, start[1], start[2]]) else {
            return 0;
        };
        let (skip, count) = ((x0 - s0) as usize, (x1 - x0) as usize);
        // Element loops: these rows are a few values long, where a memcpy call
        // costs more than the copy.
        let src = self.scalars[first..first + count].iter();
        for (d, s) in scalars[skip..skip + count].iter_mut().zip(src) {
            *d = *s;
        }
        let src = self.gradients[first..first + count].iter();
        for (d, g) in gradients[skip..skip + count].iter_mut().zip(src) {
            *d = *g;
        }
        (((1u64 << count) - 1) << skip) as u32
    }
}
