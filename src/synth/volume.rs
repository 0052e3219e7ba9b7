//! [`SynthVolume`]: the synthetic density as a stream of z-slices.
//!
//! Each slice is generated row by row, rows shared among threads
//! (`std::thread::scope`). Along a row (a world-x line) every part's reach
//! (its bounding box grown by 8σ) and its deep interior (shrunk by 8σ) are found
//! by clipping the line in the part's frame, so voxels far outside cost nothing
//! and voxels deep inside just add 1; only the shell around the surface is
//! evaluated. Every voxel's value is a pure function of its indices, so the
//! output does not depend on the number of threads.

use super::blur::{Blurred, Rules, WINDOW};
use super::geometry::{Geometry, Part};
use super::SynthSpec;
use crate::error::{Error, Result};
use crate::grid::{Endian, Grid, SliceSource, VolumeInfo};
use std::sync::Mutex;

/// Rows per unit of work handed to a thread.
const ROWS_PER_TASK: usize = 4;

/// A synthetic volume: analytic density, gradient, and slice generation.
#[derive(Clone, Debug)]
pub struct SynthVolume {
    spec: SynthSpec,
    info: VolumeInfo,
    geometry: Geometry,
    sigma: f64,
    range: [f64; 2],
    /// (part, its sign, its blur).
    parts: Vec<(Part, f64, Blurred)>,
    rules: Rules,
    threads: usize,
    next_z: usize,
}

impl SynthVolume {
    /// Validates `spec` and prepares the volume (tabulates what the shape needs).
    pub fn new(spec: &SynthSpec) -> Result<Self> {
        spec.validate()?;
        let geometry = spec.geometry();
        let sigma = spec.sigma_world();
        let rules = Rules::default();
        let parts = geometry
            .parts()
            .into_iter()
            .map(|(p, sign)| {
                let b = Blurred::new(&p, sigma, &rules);
                (p, sign, b)
            })
            .collect();
        let threads = match spec.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        let info = VolumeInfo {
            path: format!("synth:{}", spec.shape),
            grid: spec.grid(),
            dtype: spec.dtype,
            endian: Endian::Little,
            format: format!("synthetic {} (σ {} voxel)", spec.shape, spec.blur),
            components: 1,
        };
        Ok(SynthVolume {
            spec: spec.clone(),
            info,
            geometry,
            sigma,
            range: spec.range(),
            parts,
            rules,
            threads,
            next_z: 0,
        })
    }

    /// The spec this volume was made from.
    pub fn spec(&self) -> &SynthSpec {
        &self.spec
    }

    /// The placed solid (for distances to the true surface).
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.info.grid
    }

    /// (background, material) densities.
    pub fn range(&self) -> [f64; 2] {
        self.range
    }

    /// σ of the point spread, world units.
    pub fn sigma_world(&self) -> f64 {
        self.sigma
    }

    /// The blurred indicator (1_solid ⊛ G_σ)(p) ∈ [0, 1] at a world point.
    pub fn field(&self, p: [f64; 3]) -> f64 {
        let q = self.geometry.frame.to_local(p);
        let f: f64 = self
            .parts
            .iter()
            .map(|(_, sign, b)| sign * b.value(q, self.sigma, &self.rules))
            .sum();
        f.clamp(0.0, 1.0)
    }

    /// The noiseless, unquantised density at a world point, BG + (MAT − BG)·F(p).
    pub fn density(&self, p: [f64; 3]) -> f64 {
        let [bg, mat] = self.range;
        bg + (mat - bg) * self.field(p)
    }

    /// The noiseless density and its analytic gradient (data units per world
    /// unit) at a world point: exact for boxes and blocks; for the other shapes
    /// accurate to ~1e-9 of the contrast per σ, far below 0.05° in direction.
    /// With blur 0 the gradient is 0 (the indicator is flat almost everywhere).
    pub fn density_and_gradient(&self, p: [f64; 3]) -> (f64, [f64; 3]) {
        let [bg, mat] = self.range;
        let q = self.geometry.frame.to_local(p);
        let (mut f, mut g) = (0.0, [0.0; 3]);
        for (_, sign, b) in &self.parts {
            let (v, d) = b.value_grad(q, self.sigma, &self.rules);
            f += sign * v;
            (0..3).for_each(|i| g[i] += sign * d[i]);
        }
        let g = self.geometry.frame.vec_to_world(g);
        let c = mat - bg;
        (bg + c * f, g.map(|v| c * v))
    }

    /// Fills `out` (nx·ny values) with z-slice `k`: density plus noise, rounded
    /// and clamped when the dtype is an integer. Any slice, in any order.
    pub fn fill_slice(&self, k: usize, out: &mut [f32]) -> Result<()> {
        let [nx, ny, nz] = self.info.grid.dims;
        if k >= nz || out.len() != nx * ny {
            return Err(Error::Other(format!(
                "internal: slice {k} of a {nx}×{ny}×{nz} volume into a buffer of {}",
                out.len()
            )));
        }
        let threads = self.threads.min(ny.div_ceil(ROWS_PER_TASK)).max(1);
        if threads == 1 {
            let mut scratch = Vec::new();
            for (j, row) in out.chunks_mut(nx).enumerate() {
                self.fill_row(j, k, row, &mut scratch);
            }
            return Ok(());
        }
        let tasks = Mutex::new(out.chunks_mut(nx * ROWS_PER_TASK).enumerate());
        std::thread::scope(|s| {
            for _ in 0..threads {
                s.spawn(|| {
                    let mut scratch = Vec::new();
                    loop {
                        let next = tasks.lock().map(|mut t| t.next());
                        let Ok(Some((t, chunk))) = next else { break };
                        for (r, row) in chunk.chunks_mut(nx).enumerate() {
                            self.fill_row(t * ROWS_PER_TASK + r, k, row, &mut scratch);
                        }
                    }
                });
            }
        });
        Ok(())
    }

    /// One x-row (j, k): sums the parts' blurred indicators over their reach,
    /// then applies range, noise and quantisation.
    fn fill_row(&self, j: usize, k: usize, row: &mut [f32], f: &mut Vec<f64>) {
        let nx = row.len();
        f.clear();
        f.resize(nx, 0.0);
        let g = &self.info.grid;
        let frame = &self.geometry.frame;
        let q0 = frame.to_local(g.world([0.0, j as f64, k as f64]));
        let u = frame.vec_to_local([g.spacing[0], 0.0, 0.0]);
        let reach = WINDOW * self.sigma;
        for (part, sign, blurred) in &self.parts {
            let (lo, hi) = part.bounds();
            let grow = |v: [f64; 3], s: f64| v.map(|x| x + s * reach);
            let Some((i0, i1)) = clip_row(q0, u, grow(lo, -1.0), grow(hi, 1.0), nx, true) else {
                continue;
            };
            let inner = part
                .inner_box(reach)
                .and_then(|(lo, hi)| clip_row(q0, u, lo, hi, nx, false))
                .unwrap_or((1, 0));
            for (i, v) in f.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                if i >= inner.0 && i <= inner.1 {
                    *v += sign;
                } else {
                    let t = i as f64;
                    let q = [q0[0] + t * u[0], q0[1] + t * u[1], q0[2] + t * u[2]];
                    *v += sign * blurred.value(q, self.sigma, &self.rules);
                }
            }
        }
        self.finish_row(j, k, f, row);
    }

    /// Density, noise and quantisation of one row of F values.
    fn finish_row(&self, j: usize, k: usize, f: &[f64], row: &mut [f32]) {
        let [bg, mat] = self.range;
        let (a, seed) = (self.spec.noise, self.spec.seed);
        let int = self.spec.dtype.is_integer();
        let (lo, hi) = self.spec.dtype.value_range();
        for (i, (o, &fv)) in row.iter_mut().zip(f).enumerate() {
            let mut v = bg + (mat - bg) * fv.clamp(0.0, 1.0);
            if a > 0.0 {
                v += a * noise_unit(seed, i, j, k);
            }
            *o = if int {
                v.round().clamp(lo, hi) as f32
            } else {
                v as f32
            };
        }
    }
}

impl SliceSource for SynthVolume {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        if self.next_z >= self.info.grid.dims[2] {
            return Err(Error::Other(format!(
                "{}: all {} slices have been read",
                self.info.path, self.info.grid.dims[2]
            )));
        }
        self.fill_slice(self.next_z, out)?;
        self.next_z += 1;
        Ok(())
    }
}

/// The indices i ∈ [0, n) for which q0 + i·u lies in the box [lo, hi]: grown by
/// one index each side when `outer` (never misses a voxel), shrunk by one when
/// not (never claims a voxel that is not inside). `None` if empty.
fn clip_row(
    q0: [f64; 3],
    u: [f64; 3],
    lo: [f64; 3],
    hi: [f64; 3],
    n: usize,
    outer: bool,
) -> Option<(usize, usize)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for d in 0..3 {
        if u[d] == 0.0 {
            if q0[d] < lo[d] || q0[d] > hi[d] {
                return None;
            }
        } else {
            let (a, b) = ((lo[d] - q0[d]) / u[d], (hi[d] - q0[d]) / u[d]);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    if t0.is_nan() || t1.is_nan() || t0 > t1 {
        return None;
    }
    let (a, b) = if outer {
        (t0.floor() - 1.0, t1.ceil() + 1.0)
    } else {
        (t0.ceil() + 1.0, t1.floor() - 1.0)
    };
    let (a, b) = (a.max(0.0), b.min(n as f64 - 1.0));
    (a <= b).then_some((a as usize, b as usize))
}

/// splitmix64's finaliser (Steele, Lea & Flood 2014).
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in [−1, 1): a pure function of (seed, i, j, k).
fn noise_unit(seed: u64, i: usize, j: usize, k: usize) -> f64 {
    let mut h = splitmix64(seed);
    h = splitmix64(h ^ i as u64);
    h = splitmix64(h ^ j as u64);
    h = splitmix64(h ^ k as u64);
    (h >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_row_brackets_the_inside() {
        let (lo, hi) = ([2.5, -1.0, -1.0], [7.5, 1.0, 1.0]);
        let u = [1.0, 0.0, 0.0];
        assert_eq!(clip_row([0.0; 3], u, lo, hi, 20, true), Some((1, 9)));
        assert_eq!(clip_row([0.0; 3], u, lo, hi, 20, false), Some((4, 6)));
        assert_eq!(clip_row([0.0, 2.0, 0.0], u, lo, hi, 20, true), None);
        assert_eq!(clip_row([0.0; 3], [-1.0, 0.0, 0.0], lo, hi, 20, true), None);
    }

    #[test]
    fn noise_is_uniform_and_centred() {
        let n = 200_000;
        let v: Vec<f64> = (0..n).map(|i| noise_unit(7, i % 97, i / 97, 3)).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| x * x).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0 / 3.0).abs() < 0.01, "{var}");
        assert!(v.iter().all(|x| (-1.0..1.0).contains(x)));
        assert_ne!(noise_unit(1, 0, 0, 0), noise_unit(2, 0, 0, 0));
    }
}
