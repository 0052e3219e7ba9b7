//! The per-slice scan that every voxel goes through in `crease extract`, away
//! from the surface as much as on it (issue 6, "work follows the surface"):
//! the reader's range/NaN count and `≥ iso` bit plane, then the active cubes
//! and the vertices their neighbourhoods reach (64 cubes per word operation).
//! Measured against a plain copy of the same slices in the same run — the
//! memory speed the scan should be close to. Slices of 512² f32 samples (a
//! block's cross-section, so some rows cross the surface), 256 of them, median
//! of 5. Run with `cargo bench --bench scan` (not part of the tests).

use crease::reach::BitPlane;
use crease::volume::stats::finite_range;
use std::hint::black_box;
use std::time::Instant;

const N: usize = 512;
const SLICES: usize = 256;
const ISO: f32 = 15500.0;

/// A rotated square of material (30000) in background (1000), with noise.
fn slices() -> Vec<Vec<f32>> {
    let mut x = 0x1234_5678_u64;
    (0..SLICES)
        .map(|z| {
            let r = 120.0 + z as f32 * 0.2;
            (0..N * N)
                .map(|k| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    let (i, j) = ((k % N) as f32 - 256.0, (k / N) as f32 - 256.0);
                    let (u, v) = (0.8 * i + 0.6 * j, -0.6 * i + 0.8 * j);
                    let inside = u.abs() < r && v.abs() < r;
                    (if inside { 30000.0 } else { 1000.0 }) + (x % 600) as f32 - 300.0
                })
                .collect()
        })
        .collect()
}

/// Median seconds of 5 runs of `f` over all slices.
fn median(data: &[Vec<f32>], mut f: impl FnMut(&[f32])) -> f64 {
    let mut t: Vec<f64> = (0..5)
        .map(|_| {
            let t0 = Instant::now();
            for s in data {
                f(s);
            }
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[2]
}

fn main() {
    let data = slices();
    let samples = (N * N * SLICES) as f64;
    let mut copy = vec![0f32; N * N];
    let base = median(&data, |s| {
        copy.copy_from_slice(s);
        black_box(&copy);
    });
    let range = median(&data, |s| {
        black_box(finite_range(s));
    });
    let mut plane = BitPlane::new(N, N);
    let above = median(&data, |s| {
        plane.set_above(s, ISO);
        black_box(&plane);
    });
    let (mut prev, mut cubes, mut reach) = (
        BitPlane::new(N, N),
        BitPlane::new(N, N),
        BitPlane::new(N, N),
    );
    let scan = median(&data, |s| {
        let _ = finite_range(black_box(s));
        plane.set_above(s, ISO);
        cubes.set_active_cubes(&prev, &plane);
        reach.set_reach(&cubes, -3, 4);
        std::mem::swap(&mut prev, &mut plane);
        black_box(&reach);
    });
    let row = |name: &str, t: f64| {
        println!(
            "{name:<44} {:>7.1} ms  {:>6.2} G samples/s  {:>5.2}x the copy",
            t * 1e3,
            samples / t / 1e9,
            t / base
        );
    };
    println!("{SLICES} slices of {N}x{N} f32 (median of 5):");
    row("copy (memory speed baseline)", base);
    row("finite_range (min, max, NaN count)", range);
    row("BitPlane::set_above (>= iso)", above);
    row("whole scan (+ active cubes, reach -3..4)", scan);
}
