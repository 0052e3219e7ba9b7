//! Throughput of RELIABLEGRAD over a whole volume (an ignored test, so that it
//! runs only on request, in release mode):
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-grad cargo test --release --lib grad::bench -- --ignored --nocapture
//! ```
//!
//! `CREASE_BENCH_N` sets the edge of the volume (default 256), `CREASE_BENCH_NZ`
//! its depth if not cubic,
//! `CREASE_BENCH_FIELD=smooth` or `=pure` runs one field only,
//! `CREASE_BENCH_REPS` the repetitions (default 3; the best is reported). Two fields:
//! a smooth radial ramp with noise (most vertices pass AngleTest, so ScalarTest
//! runs nearly everywhere: the expensive case) and pure noise (most fail early).
//! Every vertex of both has a nonzero gradient.

use super::{GradParams, GradStats, GradientStage};
use crate::grid::{Grid, SliceWindow};
use std::time::Instant;

/// One z-slice of the benchmark field: 100·distance to a point outside the
/// centre, plus uniform noise in [−amp, amp] (xorshift, seeded by z).
fn bench_slice(n: usize, z: usize, smooth: bool, amp: f32, out: &mut [f32]) {
    let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ (z as u64 + 1).wrapping_mul(0x1234_5678_9abc_def1);
    let c = n as f32 * 0.37;
    for (t, o) in out.iter_mut().enumerate() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let noise = ((state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * amp;
        let (x, y, zf) = ((t % n) as f32 - c, (t / n) as f32 - c, z as f32 - c);
        let base = if smooth {
            100.0 * (x * x + y * y + zf * zf).sqrt()
        } else {
            0.0
        };
        *o = base + noise;
    }
}

/// CPU seconds used by this process so far (all threads): on a shared machine
/// a steadier measure than wall time.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call's duration.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Runs every gradient slice of an n×n×`slices.len()` volume; returns wall
/// seconds, CPU seconds and counts.
fn run(n: usize, slices: &[Vec<f32>], threads: usize) -> (f64, f64, GradStats) {
    let nz = slices.len();
    let grid = Grid::new([n, n, nz], [1.0; 3]);
    let p = GradParams::default();
    let mut stage = GradientStage::new(grid, p, threads).expect("valid parameters");
    let mut w = SliceWindow::new(n * n, p.window_capacity(), nz);
    let mut out = vec![[0.0f32; 3]; n * n];
    let mut stats = GradStats::default();
    let (t0, c0) = (Instant::now(), cpu_seconds());
    for z in 0..nz {
        while w.next_z() <= *stage.needed_slices(z).end() {
            let zz = w.next_z();
            w.push(&slices[zz]);
        }
        stage
            .compute_slice(&w, z, None, &mut out, &mut stats)
            .expect("window holds the slices");
    }
    (t0.elapsed().as_secs_f64(), cpu_seconds() - c0, stats)
}

#[test]
#[ignore]
fn throughput_of_all_gradient_slices() {
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (n, reps) = (env("CREASE_BENCH_N", 256), env("CREASE_BENCH_REPS", 3));
    let nz = env("CREASE_BENCH_NZ", n);
    let only = std::env::var("CREASE_BENCH_FIELD").unwrap_or_default();
    for (name, smooth, amp) in [("smooth+noise", true, 2.0), ("pure noise", false, 100.0)] {
        if !only.is_empty() && !name.starts_with(only.as_str()) {
            continue;
        }
        let slices: Vec<Vec<f32>> = (0..nz)
            .map(|z| {
                let mut s = vec![0.0f32; n * n];
                bench_slice(n, z, smooth, amp, &mut s);
                s
            })
            .collect();
        // Best of `reps` runs per thread count, interleaved, against the
        // noise of a shared machine.
        let mut best = [(f64::INFINITY, f64::INFINITY); 2];
        let mut stats = GradStats::default();
        for _ in 0..reps {
            for (t, threads) in [1, 2].into_iter().enumerate() {
                let (secs, cpu, st) = run(n, &slices, threads);
                best[t] = (best[t].0.min(secs), best[t].1.min(cpu));
                stats = st;
            }
        }
        let vox = (n * n * nz) as f64;
        let st = stats;
        for (t, (secs, cpu)) in best.into_iter().enumerate() {
            println!(
                "{name:>13} {n}x{n}x{nz} threads {}: best of {reps}: {:.3} s wall, {:.1} M voxels/s \
                 ({:.1} M voxels per CPU-second; reliable {:.1}%, angle {:.1}%, scalar {:.1}%)",
                t + 1,
                secs,
                vox / secs / 1e6,
                vox / cpu / 1e6,
                100.0 * st.reliable as f64 / vox,
                100.0 * st.failed_angle_test as f64 / vox,
                100.0 * st.failed_scalar_test as f64 / vox,
            );
        }
    }
}

/// ScalarTest alone, on the smooth field of a 32³ volume (the cost per call).
#[test]
#[ignore]
fn scalar_test_cost_per_call() {
    use super::angle_test::widen;
    use super::block::Scalars;
    use super::central::central_at;
    use super::scalar_test::{scalar_test, ScalarRule, ScalarScratch};
    let n = 32;
    let grid = Grid::new([n, n, n], [1.0; 3]);
    let mut w = SliceWindow::new(n * n, n, n);
    for z in 0..n {
        let mut s = vec![0.0f32; n * n];
        bench_slice(n, z, true, 2.0, &mut s);
        w.push(&s);
    }
    for simd in [false, super::simd_available()] {
        let rule = ScalarRule {
            plane: 0.5,
            predict: 0.4,
            r: 2,
            radii: [2; 3],
            metric: None,
            ball: None,
            simd,
        };
        let mut scratch = ScalarScratch::new(2);
        let (mut calls, mut passed, mut best) = (0u64, 0u64, f64::INFINITY);
        for _rep in 0..10 {
            let t0 = Instant::now();
            let before = calls;
            for k in 2..n - 2 {
                let sc = Scalars::new(&w, grid.dims, k, 2);
                for j in 2..n - 2 {
                    for i in 2..n - 2 {
                        let (g, n2) = widen(central_at(&sc, i, j, 0).unwrap_or_default());
                        let site = sc.site(i, j, [2; 3]);
                        calls += 1;
                        passed += scalar_test(sc.block(), site, g, n2, &rule, &mut scratch) as u64;
                    }
                }
            }
            best = best.min(t0.elapsed().as_secs_f64() / (calls - before) as f64);
        }
        println!(
            "simd {simd}: {calls} calls, {passed} passed, best {:.1} ns/call",
            best * 1e9
        );
    }
}
