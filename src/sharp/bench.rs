//! A realistic field for positioning: a rotated, blurred box whose gradients
//! are zeroed near its edges and where they vanish (as RELIABLEGRAD leaves
//! them), with a quality test and a timing run.
//!
//! Timing (release): `cargo test --release --lib sharp::bench -- --ignored --nocapture`

use super::*;
use crate::grid::Grid;
use std::time::Instant;

/// Logistic function.
fn logistic(t: f64) -> f64 {
    1.0 / (1.0 + (-t).exp())
}

/// A box of half-sizes `half` centred at `centre`, rotated by `rot` (rows =
/// the box axes in world coordinates), blurred with width `w`: the product of
/// logistic steps across each pair of faces. Isovalue 0.5 is its surface.
struct BlurredBox {
    centre: [f64; 3],
    half: [f64; 3],
    rot: [[f64; 3]; 3],
    w: f64,
}

impl BlurredBox {
    fn standard(n: usize) -> Self {
        let c = n as f64 / 2.0 - 0.3;
        let (a, b) = (0.41f64, 0.63f64);
        let rz = [
            [a.cos(), -a.sin(), 0.0],
            [a.sin(), a.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, b.cos(), -b.sin()],
            [0.0, b.sin(), b.cos()],
        ];
        BlurredBox {
            centre: [c, c + 0.17, c - 0.11],
            half: [n as f64 * 0.26, n as f64 * 0.22, n as f64 * 0.18],
            rot: mat_mul(rx, rz),
            w: 0.5,
        }
    }

    /// Box coordinates of world point `p`.
    fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let r = [0, 1, 2].map(|d| p[d] - self.centre[d]);
        self.rot
            .map(|row| row[0] * r[0] + row[1] * r[1] + row[2] * r[2])
    }

    /// Value and world gradient at `p`.
    fn eval(&self, p: [f64; 3]) -> (f64, [f64; 3]) {
        let q = self.local(p);
        let mut f = 1.0;
        let mut dlog = [0.0; 3];
        for d in 0..3 {
            let s1 = logistic((q[d] + self.half[d]) / self.w);
            let s2 = logistic((self.half[d] - q[d]) / self.w);
            f *= s1 * s2;
            dlog[d] = ((1.0 - s1) - (1.0 - s2)) / self.w;
        }
        let gq = dlog.map(|x| x * f);
        // world gradient = Rᵀ g_q
        let g = [0, 1, 2].map(|j| (0..3).map(|i| self.rot[i][j] * gq[i]).sum());
        (f, g)
    }

    /// Distance of `p` to the nearest true edge line of the box's planes, as the
    /// count of faces within `r` of `p` (≥ 2 means near an edge).
    fn faces_within(&self, p: [f64; 3], r: f64) -> usize {
        let q = self.local(p);
        (0..3)
            .filter(|&d| (q[d].abs() - self.half[d]).abs() < r)
            .count()
    }

    /// The 8 true corners in world coordinates.
    fn corners(&self) -> Vec<[f64; 3]> {
        (0..8)
            .map(|i| {
                let q = [0, 1, 2].map(|d| {
                    let s = if i >> d & 1 == 1 { 1.0 } else { -1.0 };
                    s * self.half[d]
                });
                [0, 1, 2]
                    .map(|j| self.centre[j] + (0..3).map(|i| self.rot[i][j] * q[i]).sum::<f64>())
            })
            .collect()
    }
}

fn mat_mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// The sampled box with RELIABLEGRAD-like zeros: within 2 voxels of two faces
/// (near an edge), or |g′| ≤ 0.001.
fn blurred_box_samples(n: usize) -> (Grid, ArraySamples, BlurredBox) {
    let grid = Grid::new([n; 3], [1.0; 3]);
    let bx = BlurredBox::standard(n);
    let s = ArraySamples::from_fn(&grid, |p| {
        let (f, g) = bx.eval(p);
        let mag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        if bx.faces_within(p, 2.0) >= 2 || mag <= 0.001 {
            (f as f32, [0.0; 3])
        } else {
            (f as f32, g.map(|c| c as f32))
        }
    })
    .unwrap();
    (grid, s, bx)
}

/// All active cubes (a bipolar edge: min corner < iso ≤ max corner).
fn active_cubes(s: &ArraySamples, iso: f32) -> Vec<[i64; 3]> {
    let [nx, ny, nz] = s.dims().map(|d| d as i64);
    let mut out = Vec::new();
    for z in 0..nz - 1 {
        for y in 0..ny - 1 {
            for x in 0..nx - 1 {
                let vals = crate::dmc::CORNER_OFFSETS.map(|o| {
                    s.scalar([x + o[0] as i64, y + o[1] as i64, z + o[2] as i64])
                        .unwrap()
                });
                let lo = vals.iter().any(|&v| v < iso);
                let hi = vals.iter().any(|&v| v >= iso);
                if lo && hi {
                    out.push([x, y, z]);
                }
            }
        }
    }
    out
}

/// CPU time of the calling thread in nanoseconds (wall time would count the
/// time other processes on this shared machine take).
fn thread_cpu_ns() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 * 1e9 + ts.tv_nsec as f64
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn blurred_box_corners_are_found() {
    let (grid, s, bx) = blurred_box_samples(32);
    let cubes = active_cubes(&s, 0.5);
    let mut pos = Positioner::new(grid, 0.5, PositionParams::default()).unwrap();
    let verts: Vec<CubeVertex> = cubes
        .iter()
        .map(|&c| pos.position(&s, c).unwrap())
        .collect();
    for corner in bx.corners() {
        let best = verts
            .iter()
            .filter(|v| v.class == VertexClass::Corner)
            .map(|v| dist(v.position, corner))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best < 0.25,
            "corner {corner:?}: nearest corner vertex at {best}"
        );
    }
    // Far from the edges the surface is smooth.
    for (v, c) in verts.iter().zip(&cubes) {
        let centre = grid.world(c.map(|x| x as f64 + 0.5));
        if bx.faces_within(centre, 4.0) == 1 {
            assert_eq!(v.class, VertexClass::Smooth, "cube {c:?}: {v:?}");
        }
    }
}

#[test]
#[ignore = "timing run; use --release -- --ignored --nocapture"]
fn bench_extended_positioning() {
    let (grid, s, bx) = blurred_box_samples(64);
    let cubes = active_cubes(&s, 0.5);
    for set in [GradientSet::Extended, GradientSet::CubeCorners] {
        let params = PositionParams {
            gradient_set: set,
            ..Default::default()
        };
        let mut pos = Positioner::new(grid, 0.5, params).unwrap();
        let mut class = [0usize; 3];
        let mut fallbacks = 0usize;
        let mut grads = 0usize;
        let reps = 5;
        let (t, cpu) = (Instant::now(), thread_cpu_ns());
        for _ in 0..reps {
            class = [0; 3];
            (fallbacks, grads) = (0, 0);
            for &c in &cubes {
                let v = pos.position(&s, c).unwrap();
                class[v.class as usize] += 1;
                fallbacks += usize::from(v.fell_back());
                grads += v.num_gradients as usize;
            }
        }
        let per = (reps * cubes.len()) as f64;
        let ns = t.elapsed().as_nanos() as f64 / per;
        let cpu_ns = (thread_cpu_ns() - cpu) / per;
        let corner_err: Vec<String> = bx
            .corners()
            .iter()
            .map(|&k| {
                let d = cubes
                    .iter()
                    .map(|&c| pos.position(&s, c).unwrap())
                    .filter(|v| v.class == VertexClass::Corner)
                    .map(|v| dist(v.position, k))
                    .fold(f64::INFINITY, f64::min);
                format!("{d:.3}")
            })
            .collect();
        println!(
            "{set:?}: {} active cubes, {cpu_ns:.0} ns/cube CPU ({ns:.0} wall), smooth/edge/corner {class:?}, \
             fallbacks {fallbacks}, mean gradients {:.1}, corner errors {corner_err:?}",
            cubes.len(),
            grads as f64 / cubes.len() as f64
        );
    }
}
