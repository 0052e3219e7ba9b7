//! Tests of RELIABLEGRAD on small hand-built fields.

use super::angle_test::{angle_test, widen, AngleRule};
use super::block::{Cube, Scalars};
use super::central::central_at;
use super::scalar_test::{scalar_test, scalar_test_brute, ScalarRule, ScalarScratch};
use super::*;
use crate::grid::BitPlane;
use proptest::prelude::*;

/// A window holding every slice of the field `f(i, j, k)` on `grid`.
fn window_of(grid: &Grid, f: impl Fn(usize, usize, usize) -> f32) -> SliceWindow<f32> {
    let [nx, ny, nz] = grid.dims;
    let mut w = SliceWindow::new(nx * ny, nz.max(1), nz);
    for k in 0..nz {
        let slice: Vec<f32> = (0..nx * ny).map(|t| f(t % nx, t / nx, k)).collect();
        w.push(&slice);
    }
    w
}

/// Every gradient slice through one sliding `GradientStage`.
fn all_slices(
    grid: &Grid,
    params: &GradParams,
    threads: usize,
    w: &SliceWindow<f32>,
    mask: Option<&[bool]>,
) -> (Vec<[f32; 3]>, GradStats) {
    let n = grid.slice_len();
    let mut stage = GradientStage::new(*grid, *params, threads).unwrap();
    let mut out = vec![[0.0f32; 3]; n * grid.dims[2]];
    let mut stats = GradStats::default();
    let [nx, ny, _] = grid.dims;
    for (z, chunk) in out.chunks_mut(n).enumerate() {
        let m = mask.map(|m| BitPlane::from_bools(nx, ny, &m[z * n..(z + 1) * n]));
        stage
            .compute_slice(w, z, m.as_ref(), chunk, &mut stats)
            .unwrap();
    }
    (out, stats)
}

/// A small deterministic random generator (xorshift64*), values in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// Number of axis neighbours of (i, j, k) on the grid.
fn on_grid_neighbours(dims: [usize; 3], idx: [usize; 3]) -> usize {
    (0..3)
        .map(|d| (idx[d] > 0) as usize + (idx[d] + 1 < dims[d]) as usize)
        .sum()
}

fn bits(v: &[[f32; 3]]) -> Vec<[u32; 3]> {
    v.iter().map(|g| g.map(f32::to_bits)).collect()
}

fn stats_sum(s: &GradStats) -> u64 {
    s.reliable + s.zero_magnitude + s.failed_angle_test + s.failed_scalar_test
}

#[test]
fn defaults_are_the_papers_and_validate() {
    let p = GradParams::default();
    assert_eq!(
        (p.mag_threshold, p.agree_angle_deg, p.min_agree),
        (0.001, 20.0, 4)
    );
    assert_eq!((p.plane_dist, p.predict_dist, p.subgrid), (0.5, 0.4, 5));
    assert_eq!(p.mode, GradientMode::Reliable);
    assert!(p.validate().is_ok());
    assert_eq!((p.reach(), p.window_capacity()), (2, 5));
    let seven = GradParams { subgrid: 7, ..p };
    assert_eq!(seven.reach(), 3);
    let central = GradParams {
        mode: GradientMode::Central,
        ..p
    };
    assert_eq!(central.reach(), 1);
    for bad in [
        GradParams { subgrid: 4, ..p },
        GradParams { subgrid: 1, ..p },
        GradParams { min_agree: 7, ..p },
        GradParams {
            plane_dist: f64::NAN,
            ..p
        },
        GradParams {
            predict_dist: -1.0,
            ..p
        },
        GradParams {
            agree_angle_deg: 200.0,
            ..p
        },
        GradParams {
            mag_threshold: f64::INFINITY,
            ..p
        },
    ] {
        assert!(matches!(bad.validate(), Err(Error::Usage(_))), "{bad:?}");
    }
}

/// The paper's directions (central differences, not the erf fit).
fn central_directions() -> GradParams {
    GradParams {
        erf_fit: false,
        ..GradParams::default()
    }
}

/// s = a·x + b·y + c·z in world units, spacing (1, 1, 1.5): every vertex with at
/// least 4 on-grid neighbours passes both tests with the exact gradient.
#[test]
fn linear_field_is_reliable_and_exact() {
    let grid = Grid::new([9, 8, 7], [1.0, 1.0, 1.5]);
    let (a, b, c) = (0.25f32, -0.5f32, 0.75f32);
    let w = window_of(&grid, |i, j, k| {
        a * i as f32 + b * j as f32 + c * 1.5 * k as f32
    });
    let (out, stats) = all_slices(&grid, &central_directions(), 1, &w, None);
    let [nx, ny, nz] = grid.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let g = out[(k * ny + j) * nx + i];
                if on_grid_neighbours(grid.dims, [i, j, k]) >= 4 {
                    assert_eq!(g, [a, b, c], "vertex {i},{j},{k}");
                } else {
                    assert_eq!(g, [0.0; 3], "corner {i},{j},{k}");
                }
            }
        }
    }
    assert_eq!(stats.computed, (nx * ny * nz) as u64);
    assert_eq!(stats.failed_angle_test, 8, "the 8 grid corners");
    assert_eq!(stats.reliable, stats.computed - 8);
    assert_eq!(stats_sum(&stats), stats.computed);
}

/// s = min(x + z, y + z): a sharp crease on the plane x = y. d = i − j.
#[test]
fn crease_vertices_fail_and_far_vertices_pass() {
    let grid = Grid::new([16, 16, 8], [1.0; 3]);
    let w = window_of(&grid, |i, j, k| (i.min(j) + k) as f32);
    let p = central_directions();
    let [nx, ny, nz] = grid.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let (g, outcome) = reliable_gradient_at(&w, &grid, [i, j, k], &p).unwrap();
                let d = i as i64 - j as i64;
                let interior_xy = (1..nx - 1).contains(&i) && (1..ny - 1).contains(&j);
                if d == 0 && interior_xy {
                    assert_eq!(outcome, GradOutcome::FailedAngleTest, "{i},{j},{k}");
                } else if d.abs() == 1 && on_grid_neighbours(grid.dims, [i, j, k]) == 6 {
                    // The gradient is right and 4 of 6 neighbours agree, but it
                    // mispredicts the far side. (On a boundary face only 3 of 5 agree.)
                    assert_eq!(outcome, GradOutcome::FailedScalarTest, "{i},{j},{k}");
                } else if d.abs() >= 4 && on_grid_neighbours(grid.dims, [i, j, k]) >= 4 {
                    assert_eq!(outcome, GradOutcome::Reliable, "{i},{j},{k}");
                    let want = if d > 0 {
                        [0.0, 1.0, 1.0]
                    } else {
                        [1.0, 0.0, 1.0]
                    };
                    assert_eq!(g, want);
                }
                if outcome != GradOutcome::Reliable {
                    assert_eq!(g, [0.0; 3]);
                }
            }
        }
    }
}

/// Central differences with anisotropic spacing and one-sided differences at
/// the first/last vertex of every axis: s = i² + 2j² + 3k² (index units).
#[test]
fn central_differences_are_one_sided_at_the_boundary() {
    let sp = [2.0, 0.5, 1.5];
    let grid = Grid::new([5, 4, 3], sp);
    let w = window_of(&grid, |i, j, k| (i * i + 2 * j * j + 3 * k * k) as f32);
    let p = GradParams {
        mode: GradientMode::Central,
        ..Default::default()
    };
    let (out, stats) = all_slices(&grid, &p, 1, &w, None);
    // τ-space derivative of q·t² along an axis of n vertices at t.
    let tau = |q: f64, t: usize, n: usize| -> f64 {
        let s = |t: usize| q * (t * t) as f64;
        match t {
            0 => s(1) - s(0),
            t if t == n - 1 => s(t) - s(t - 1),
            t => (s(t + 1) - s(t - 1)) / 2.0,
        }
    };
    let [nx, ny, nz] = grid.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let want = [
                    (tau(1.0, i, nx) / sp[0]) as f32,
                    (tau(2.0, j, ny) / sp[1]) as f32,
                    (tau(3.0, k, nz) / sp[2]) as f32,
                ];
                assert_eq!(out[(k * ny + j) * nx + i], want, "{i},{j},{k}");
            }
        }
    }
    // Spot-check the boundary rule by hand: at i = 0, (s1 − s0)/|u_x| = 1/2.
    assert_eq!(out[ny * nx + nx][0], 0.5);
    // At the last x vertex, (16 − 9)/2; at the last z slice, 3·(4 − 1)/1.5.
    assert_eq!(out[4][0], 3.5);
    assert_eq!(out[2 * ny * nx][2], 6.0);
    // Central mode runs no tests: every nonzero gradient is kept.
    assert_eq!(stats.reliable, stats.computed);
}

#[test]
fn constant_field_has_only_zero_gradients() {
    let grid = Grid::new([6, 5, 4], [1.0; 3]);
    let w = window_of(&grid, |_, _, _| 7.0);
    for mode in [GradientMode::Reliable, GradientMode::Central] {
        let p = GradParams {
            mode,
            ..Default::default()
        };
        let (out, stats) = all_slices(&grid, &p, 2, &w, None);
        assert!(out.iter().all(|g| *g == [0.0; 3]));
        assert_eq!(stats.zero_magnitude, 120);
        assert_eq!(stats.computed, 120);
    }
}

/// The magnitude threshold is compared in τ-space: g′ = g ⊙ spacing.
#[test]
fn magnitude_threshold_is_in_unit_grid_units() {
    // World gradient 0.0008 along z, spacing 2.5: |g′| = 0.002 > 0.001.
    let grid = Grid::new([3, 3, 5], [1.0, 1.0, 2.5]);
    let w = window_of(&grid, |_, _, k| 0.002 * k as f32);
    let p = GradParams {
        mode: GradientMode::Central,
        ..Default::default()
    };
    let (g, outcome) = reliable_gradient_at(&w, &grid, [1, 1, 2], &p).unwrap();
    assert_eq!(outcome, GradOutcome::Reliable);
    assert!((g[2] - 0.0008).abs() < 1e-9);
    // The same field on spacing 0.25 along z has |g′| = 0.002 too, but a field
    // with |g′| = 0.0005 is zero whatever its world gradient (0.002 here).
    let w = window_of(&grid, |_, _, k| 0.0005 * k as f32);
    let grid = Grid::new([3, 3, 5], [1.0, 1.0, 0.25]);
    let (g, outcome) = reliable_gradient_at(&w, &grid, [1, 1, 2], &p).unwrap();
    assert_eq!((g, outcome), ([0.0; 3], GradOutcome::ZeroMagnitude));
}

fn rule() -> AngleRule {
    AngleRule::new(0.001, 20.0, 4)
}

fn at_angle(deg: f64) -> [f32; 3] {
    let r = deg.to_radians();
    [r.cos() as f32, r.sin() as f32, 0.0]
}

#[test]
fn angle_test_needs_four_agreeing_neighbours() {
    let (g, n2) = widen([1.0, 0.0, 0.0]);
    let yes = Some(at_angle(10.0));
    let no = Some(at_angle(45.0));
    let tiny = Some([1e-4, 0.0, 0.0]); // agrees in direction, but is a zero gradient
    let r = rule();
    assert!(angle_test(g, n2, &[yes, yes, yes, yes, no, no], &r));
    assert!(!angle_test(g, n2, &[yes, yes, yes, no, no, no], &r));
    assert!(!angle_test(g, n2, &[yes, tiny, yes, tiny, yes, tiny], &r));
    assert!(angle_test(g, n2, &[yes, tiny, yes, tiny, yes, yes], &r));
    // Off-grid neighbours are not counted.
    assert!(angle_test(g, n2, &[yes, None, yes, None, yes, yes], &r));
    assert!(!angle_test(g, n2, &[yes, None, yes, None, yes, None], &r));
    // Opposite gradients do not agree; the magnitude of a neighbour does not matter.
    let back = Some([-1.0, 0.0, 0.0]);
    let big = Some([500.0, 1.0, 0.0]);
    assert!(!angle_test(g, n2, &[back, back, back, back, yes, yes], &r));
    assert!(angle_test(g, n2, &[big, big, big, big, None, None], &r));
}

#[test]
fn angle_test_threshold_is_twenty_degrees() {
    let (g, n2) = widen([1.0, 0.0, 0.0]);
    let r = rule();
    let four = |deg: f64| {
        let v = Some(at_angle(deg));
        angle_test(g, n2, &[v, v, v, v, None, None], &r)
    };
    assert!(four(19.99));
    assert!(!four(20.01));
    assert!(four(-19.99));
    // A wider threshold beyond 90 degrees.
    let wide = AngleRule::new(0.001, 120.0, 4);
    let v = Some(at_angle(110.0));
    let w = Some(at_angle(130.0));
    assert!(angle_test(g, n2, &[v, v, v, v, None, None], &wide));
    assert!(!angle_test(g, n2, &[w, w, w, w, None, None], &wide));
}

fn scalar_rule(plane: f64, predict: f64) -> ScalarRule {
    ScalarRule {
        plane,
        predict,
        r: 2,
        radii: [2; 3],
        metric: None,
        ball: None,
        simd: false,
    }
}

/// ScalarTest at vertex (i, j) of `sc`'s centre slice: brute force and fast
/// on the window's slices (portable and, where the CPU has it, AVX2 build),
/// and fast on the single-vertex cube; asserts they all agree.
fn scalar_all(
    sc: &Scalars,
    (i, j): (usize, usize),
    g: [f64; 3],
    r: &ScalarRule,
    scratch: &mut ScalarScratch,
) -> bool {
    let n2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    let site = sc.site(i, j, r.radii);
    let brute = scalar_test_brute(sc.block(), site, g, n2, r);
    let cube = Cube::new(sc, i, j, r.r, r.radii);
    let planes = cube.planes();
    let in_cube = scalar_test(cube.block(&planes), cube.site(), g, n2, r, scratch);
    let where_ = [i, j, sc.k()];
    assert_eq!(in_cube, brute, "cube vs brute at {where_:?}, g {g:?}");
    for simd in [false, simd_available()] {
        let rs = ScalarRule { simd, ..*r };
        let f = scalar_test(sc.block(), site, g, n2, &rs, scratch);
        assert_eq!(f, brute, "simd {simd} vs brute at {where_:?}, g {g:?}");
    }
    brute
}

/// [`scalar_all`] at vertex `idx` of a whole-volume window.
fn scalar_both(
    w: &SliceWindow<f32>,
    grid: &Grid,
    idx: [usize; 3],
    g: [f64; 3],
    r: &ScalarRule,
) -> bool {
    let sc = Scalars::new(w, grid.dims, idx[2], r.r.max(2));
    scalar_all(&sc, (idx[0], idx[1]), g, r, &mut ScalarScratch::new(r.r))
}

/// s = 3i + 4j plus `bump` at (4, 2): |g′| = 5 and the offset (1, −1, 0) is
/// 1/5 from π_v, so its prediction error is bump/5.
fn bumped(bump: f32) -> (Grid, SliceWindow<f32>) {
    let grid = Grid::new([7, 7, 1], [1.0; 3]);
    let w = window_of(&grid, |i, j, _| {
        (3 * i + 4 * j) as f32 + if (i, j) == (4, 2) { bump } else { 0.0 }
    });
    (grid, w)
}

#[test]
fn predict_distance_of_exactly_0_4_passes_and_just_over_fails() {
    let r = scalar_rule(0.5, 0.4);
    let g = [3.0, 4.0, 0.0];
    for (bump, pass) in [
        (2.0, true),
        (-2.0, true),
        (2.0 + 1.0 / 1024.0, false),
        (-2.0 - 1.0 / 1024.0, false),
    ] {
        let (grid, w) = bumped(bump);
        assert_eq!(
            scalar_both(&w, &grid, [3, 3, 0], g, &r),
            pass,
            "bump {bump}"
        );
        // The whole of RELIABLEGRAD at v: its own gradient is untouched by the
        // diagonal bump and AngleTest still passes, so ScalarTest decides.
        let (_, outcome) =
            reliable_gradient_at(&w, &grid, [3, 3, 0], &GradParams::default()).unwrap();
        let want = if pass {
            GradOutcome::Reliable
        } else {
            GradOutcome::FailedScalarTest
        };
        assert_eq!(outcome, want, "bump {bump}");
    }
}

#[test]
fn plane_distance_boundary_is_inclusive() {
    // Offset (1, 0, 0) lies exactly 3/5 = 0.6 from π_v: tested at plane_dist
    // 0.6, not tested just below; a large error there decides.
    let (grid, _) = bumped(0.0);
    let w = window_of(&grid, |i, j, _| {
        (3 * i + 4 * j) as f32 + if (i, j) == (4, 3) { 10.0 } else { 0.0 }
    });
    let g = [3.0, 4.0, 0.0];
    assert!(!scalar_both(
        &w,
        &grid,
        [3, 3, 0],
        g,
        &scalar_rule(0.6, 0.4)
    ));
    assert!(scalar_both(
        &w,
        &grid,
        [3, 3, 0],
        g,
        &scalar_rule(0.6 - 1e-9, 0.4)
    ));
}

#[test]
fn plane_distance_0_5_tests_just_inside_and_skips_just_outside() {
    // |Δ·g′|/|g′| = 1/2 exactly is impossible for integer Δ and binary g′
    // (4(Δ·g′)² = |g′|² has no nonzero solution), so the default 0.5 is tested
    // from both sides: g′ = (1, q, 0), offset (1, 0, 0) at distance 1/√(1+q²).
    let grid = Grid::new([7, 7, 1], [1.0; 3]);
    let r = scalar_rule(0.5, 0.4);
    for (q, tested) in [(111.0 / 64.0, true), (221.0 / 128.0, false)] {
        let dist = 1.0 / (1.0f64 + q * q).sqrt();
        assert_eq!(dist <= 0.5, tested, "distance {dist}");
        let w = window_of(&grid, |i, j, _| {
            (i as f64 + q * j as f64) as f32 + if (i, j) == (4, 3) { 10.0 } else { 0.0 }
        });
        assert_eq!(
            scalar_both(&w, &grid, [3, 3, 0], [1.0, q, 0.0], &r),
            !tested,
            "q {q}"
        );
    }
}

/// Fast and brute-force ScalarTest on one random field for every vertex.
fn compare_fast_and_brute(
    dims: [usize; 3],
    values: &[f32],
    g_override: Option<[f64; 3]>,
    r: ScalarRule,
) {
    let grid = Grid::new(dims, [1.0; 3]);
    let [nx, ny, _] = dims;
    let w = window_of(&grid, |i, j, k| values[(k * ny + j) * nx + i]);
    let mut scratch = ScalarScratch::new(r.r);
    for k in 0..dims[2] {
        let sc = Scalars::new(&w, dims, k, r.r.max(2));
        for j in 0..ny {
            for i in 0..nx {
                let g = match g_override {
                    Some(g) => g,
                    None => widen(central_at(&sc, i, j, 0).unwrap()).0,
                };
                if g != [0.0; 3] {
                    scalar_all(&sc, (i, j), g, &r, &mut scratch);
                }
            }
        }
    }
}

fn field_strategy() -> impl Strategy<Value = ([usize; 3], Vec<f32>)> {
    ([3usize..8, 3usize..8, 1usize..7], any::<bool>()).prop_flat_map(|(d, ints)| {
        let n = d[0] * d[1] * d[2];
        let vals = if ints {
            prop::collection::vec((0i32..4).prop_map(|v| v as f32), n).boxed()
        } else {
            prop::collection::vec(-3.0f32..3.0, n).boxed()
        };
        (Just([d[0], d[1], d[2]]), vals)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn fast_scalar_test_finds_a_single_bump_like_brute_force(
        dims in [5usize..9, 5usize..9, 5usize..9],
        g in [-4.0f64..4.0, -4.0f64..4.0, -4.0f64..4.0],
        at in [0usize..9, 0usize..9, 0usize..9],
        bump in prop::sample::select(vec![-50.0f32, 50.0]),
        plane in prop::sample::select(vec![0.5, 0.3, 0.6]),
        r in 1usize..4,
    ) {
        // Gradients of f32-representable components, not too small.
        let g = g.map(|c| ((c * 64.0).round() / 64.0) as f32 as f64);
        prop_assume!(g.iter().map(|c| c * c).sum::<f64>() > 0.1);
        let at = [at[0] % dims[0], at[1] % dims[1], at[2] % dims[2]];
        single_bump(dims, g, at, bump, ScalarRule { plane, predict: 0.4, r, radii: [r; 3], metric: None, ball: None, simd: false });
    }

    #[test]
    fn fast_scalar_test_equals_brute_force(
        (dims, values) in field_strategy(),
        plane in prop::sample::select(vec![0.5, 0.6, 1.0, 0.25, 1.5, 0.0]),
        predict in prop::sample::select(vec![0.4, 0.5, 0.2, 1.0, 0.0]),
        r in 1usize..4,
        g_int in prop::option::of([-3i32..4, -3i32..4, -3i32..4]),
        spacing in prop::sample::select(vec![[1.0, 1.0, 1.0], [1.0, 1.0, 2.0], [1.0, 1.5, 1.0], [2.0, 1.0, 1.25]]),
        ball in prop::option::of(prop::sample::select(vec![1.0, 1.5, 2.0, 2.5, 3.0, 2.0f64.sqrt()])),
    ) {
        // Integer gradients on integer fields hit the exact boundaries often.
        let g = g_int.map(|g| g.map(|c| c as f64 * 0.5));
        // The world window of an anisotropic grid: other radii per axis and
        // weighted distances, through the same fast path.
        let p = GradParams { subgrid: 2 * r + 1, ..GradParams::default() };
        let rule = ScalarRule {
            plane,
            predict,
            r,
            radii: p.scalar_radii(spacing),
            metric: p.scalar_metric(spacing),
            ball,
            simd: false,
        };
        compare_fast_and_brute(dims, &values, g, rule);
    }
}

/// A linear field g·x with one bump: ScalarTest's answer at every vertex then
/// hangs on whether that single sample is tested, so a fast path that drops
/// (or invents) a candidate shows up. The gradient is given exactly.
fn single_bump(dims: [usize; 3], g: [f64; 3], at: [usize; 3], bump: f32, r: ScalarRule) {
    let grid = Grid::new(dims, [1.0; 3]);
    let w = window_of(&grid, |i, j, k| {
        let s = g[0] * i as f64 + g[1] * j as f64 + g[2] * k as f64;
        s as f32 + if [i, j, k] == at { bump } else { 0.0 }
    });
    let [nx, ny, nz] = dims;
    let mut scratch = ScalarScratch::new(r.r);
    let mut outcomes = [0usize; 2];
    for k in 0..nz {
        let sc = Scalars::new(&w, dims, k, r.r.max(2));
        for j in 0..ny {
            for i in 0..nx {
                outcomes[scalar_all(&sc, (i, j), g, &r, &mut scratch) as usize] += 1;
            }
        }
    }
    assert!(outcomes[1] > 0);
}

/// A noisy ramp: most gradients nonzero, some reliable, some not.
fn noisy(grid: &Grid, seed: u64, noise: f32) -> SliceWindow<f32> {
    let mut rng = Rng(seed);
    let [nx, ny, nz] = grid.dims;
    let vals: Vec<f32> = (0..nx * ny * nz).map(|_| rng.next() * noise).collect();
    window_of(grid, |i, j, k| {
        let (x, y, z) = (i as f32, j as f32, k as f32);
        (x * x + 3.0 * y + 0.5 * z * z).sqrt() * 4.0 + vals[(k * ny + j) * nx + i]
    })
}

#[test]
fn output_is_identical_for_every_thread_count_and_the_vertex_path() {
    let grid = Grid::new([23, 17, 9], [1.0, 1.2, 1.5]);
    let w = noisy(&grid, 7, 2.0);
    let p = GradParams::default();
    let (base, base_stats) = all_slices(&grid, &p, 1, &w, None);
    assert!(base_stats.reliable > 0 && base_stats.failed_angle_test > 0);
    assert!(base_stats.failed_scalar_test > 0);
    assert_eq!(stats_sum(&base_stats), base_stats.computed);
    for threads in [2, 3, 7, 40] {
        let (out, stats) = all_slices(&grid, &p, threads, &w, None);
        assert_eq!(bits(&out), bits(&base), "threads {threads}");
        assert_eq!(stats, base_stats);
    }
    let [nx, ny, nz] = grid.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let (g, _) = reliable_gradient_at(&w, &grid, [i, j, k], &p).unwrap();
                assert_eq!(
                    g.map(f32::to_bits),
                    base[(k * ny + j) * nx + i].map(f32::to_bits)
                );
            }
        }
    }
}

/// The AVX2 and portable builds of the hot loops give the same bits.
#[test]
fn simd_and_portable_builds_agree() {
    let grid = Grid::new([37, 13, 8], [1.0, 0.7, 1.5]);
    let w = noisy(&grid, 9, 1.0);
    let p = GradParams::default();
    let n = grid.slice_len();
    let mut results = Vec::new();
    for simd in [false, true] {
        let mut stage = GradientStage::new(grid, p, 2).unwrap();
        stage.set_simd(simd);
        let mut out = vec![[0.0f32; 3]; n * grid.dims[2]];
        let mut stats = GradStats::default();
        for (z, chunk) in out.chunks_mut(n).enumerate() {
            stage.compute_slice(&w, z, None, chunk, &mut stats).unwrap();
        }
        assert!(stats.reliable > 0 && stats.failed_angle_test > 0);
        results.push((bits(&out), stats));
    }
    assert_eq!(results[0], results[1]);
}

#[test]
fn masked_vertices_match_the_full_computation() {
    // Dense masks use the whole-row AngleTest loop, sparse ones (rows with
    // fewer than 1 vertex in 8) test vertex by vertex: both must match.
    let grid = Grid::new([40, 11, 6], [1.0; 3]);
    let w = noisy(&grid, 3, 1.0);
    let p = GradParams::default();
    let (full, full_stats) = all_slices(&grid, &p, 1, &w, None);
    assert!(full_stats.reliable > 0 && full_stats.failed_angle_test > 0);
    let mut rng = Rng(11);
    for density in [0.3, 0.04] {
        let mask: Vec<bool> = (0..full.len()).map(|_| rng.next() < density).collect();
        let (lazy, stats) = all_slices(&grid, &p, 2, &w, Some(&mask));
        assert_eq!(stats.computed, mask.iter().filter(|m| **m).count() as u64);
        assert!(stats.reliable > 0);
        for ((m, l), f) in mask.iter().zip(&lazy).zip(&full) {
            assert_eq!(*l, if *m { *f } else { [0.0; 3] });
        }
    }
}

/// Streaming with the smallest window (2·reach+1 slices) gives what the whole
/// volume in memory gives, for subgrid 5 and 7.
#[test]
fn minimal_sliding_window_gives_the_same_result() {
    let grid = Grid::new([10, 9, 12], [1.0; 3]);
    let whole = noisy(&grid, 5, 1.5);
    for subgrid in [5, 7] {
        let p = GradParams {
            subgrid,
            ..Default::default()
        };
        let (want, want_stats) = all_slices(&grid, &p, 1, &whole, None);
        let n = grid.slice_len();
        let mut w = SliceWindow::new(n, p.window_capacity(), grid.dims[2]);
        let mut stage = GradientStage::new(grid, p, 2).unwrap();
        let mut out = vec![[0.0f32; 3]; n];
        let mut stats = GradStats::default();
        for z in 0..grid.dims[2] {
            while w.next_z() <= *stage.needed_slices(z).end() {
                let zz = w.next_z() as isize;
                w.push(whole.get(zz).unwrap());
            }
            stage
                .compute_slice(&w, z, None, &mut out, &mut stats)
                .unwrap();
            assert_eq!(
                bits(&out),
                bits(&want[z * n..(z + 1) * n]),
                "subgrid {subgrid} z {z}"
            );
        }
        assert_eq!(stats, want_stats);
    }
}

#[test]
fn bad_calls_are_errors_not_panics() {
    let grid = Grid::new([6, 6, 8], [1.0; 3]);
    let p = GradParams::default();
    let mut w = SliceWindow::new(36, 5, 8);
    for z in 0..4 {
        w.push(&[z as f32; 36]);
    }
    let mut out = vec![[0.0f32; 3]; 36];
    let mut stage = GradientStage::new(grid, p, 1).unwrap();
    let mut stats = GradStats::default();
    // Slice 2 needs 0..=4, slice 4 (not yet read) is missing.
    assert!(stage
        .compute_slice(&w, 2, None, &mut out, &mut stats)
        .is_err());
    assert!(stage
        .compute_slice(&w, 1, None, &mut out, &mut stats)
        .is_ok());
    assert!(stage
        .compute_slice(&w, 9, None, &mut out, &mut stats)
        .is_err());
    assert!(stage
        .compute_slice(&w, 1, None, &mut out[..5], &mut stats)
        .is_err());
    assert!(stage
        .compute_slice(&w, 1, Some(&BitPlane::new(3, 1)), &mut out, &mut stats)
        .is_err());
    assert!(reliable_gradient_at(&w, &grid, [6, 0, 0], &p).is_err());
    assert!(reliable_gradient_at(&w, &grid, [0, 0, 3], &p).is_err());
    let flat = Grid::new([6, 6, 8], [1.0, 0.0, 1.0]);
    assert!(GradientStage::new(flat, p, 1).is_err());
    let other = Grid::new([6, 5, 8], [1.0; 3]);
    assert!(gradient_slice(&w, &other, &p, 1, None, 1, &mut out).is_err());
    // Values that are not numbers give zero or rejected gradients, no panic.
    let nan = window_of(&grid, |i, _, _| if i == 2 { f32::NAN } else { i as f32 });
    let (g, _) = reliable_gradient_at(&nan, &grid, [2, 2, 2], &p).unwrap();
    assert_eq!(g, [0.0; 3]);
    let inf = window_of(
        &grid,
        |i, _, _| if i == 2 { f32::INFINITY } else { i as f32 },
    );
    let (g, _) = reliable_gradient_at(&inf, &grid, [3, 2, 2], &p).unwrap();
    assert_eq!(g, [0.0; 3]);
}

/// ScalarTest at vertex (i, j, k) of a whole-volume window with `rule`.
fn scalar_at(
    w: &SliceWindow<f32>,
    dims: [usize; 3],
    at: [usize; 3],
    g: [f64; 3],
    rule: &ScalarRule,
) -> bool {
    let sc = Scalars::new(w, dims, at[2], rule.r.max(2));
    let n2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    let mut scratch = ScalarScratch::new(rule.r);
    scalar_test(
        sc.block(),
        sc.site(at[0], at[1], rule.radii),
        g,
        n2,
        rule,
        &mut scratch,
    )
}

#[test]
fn a_ball_window_skips_the_box_corners_and_nothing_else() {
    // GradParams::scalar_ball: a ramp along x with one bad sample in the
    // tangent plane of the centre vertex. At offset (0, 2, 2) (√8 ≈ 2.83 out)
    // the box fails and the ball of radius 2.5 passes; at (0, 1, 2) (√5) both fail.
    let dims = [9, 9, 9];
    let grid = Grid::new(dims, [1.0; 3]);
    let g = [1.0, 0.0, 0.0];
    let box_rule = scalar_rule(0.5, 0.4);
    let ball = ScalarRule {
        ball: Some(2.5),
        ..box_rule
    };
    for (bad, ball_passes) in [([4, 6, 6], true), ([4, 5, 6], false)] {
        let w = window_of(&grid, |i, j, k| {
            i as f32 + if [i, j, k] == bad { 3.0 } else { 0.0 }
        });
        assert!(
            !scalar_at(&w, dims, [4, 4, 4], g, &box_rule),
            "box with {bad:?}"
        );
        assert_eq!(
            scalar_at(&w, dims, [4, 4, 4], g, &ball),
            ball_passes,
            "ball with {bad:?}"
        );
    }
    // A ball that holds the whole box decides as the box does, everywhere.
    let w = noisy(&grid, 11, 1.5);
    let whole = ScalarRule {
        ball: Some(10.0),
        ..box_rule
    };
    for k in 0..9 {
        for j in 0..9 {
            for i in 0..9 {
                let g = [1.0, 0.3 + 0.1 * j as f64, 0.2 * k as f64 - 0.7];
                let at = [i, j, k];
                assert_eq!(
                    scalar_at(&w, dims, at, g, &whole),
                    scalar_at(&w, dims, at, g, &box_rule),
                    "{at:?}"
                );
            }
        }
    }
}

/// GradParams::erf_fit on a field that is no blurred step (a linear ramp):
/// a plain linear fit is closer than the probit plane, so the fit declines
/// and every gradient is the exact central difference, as without it.
#[test]
fn the_erf_fit_leaves_a_linear_fields_gradients_exact() {
    let grid = Grid::new([9, 8, 7], [1.0, 1.0, 1.5]);
    let w = window_of(&grid, |i, j, k| {
        0.25 * i as f32 - 0.5 * j as f32 + 0.75 * 1.5 * k as f32
    });
    let (fitted, stats) = all_slices(&grid, &GradParams::default(), 1, &w, None);
    let (exact, exact_stats) = all_slices(&grid, &central_directions(), 1, &w, None);
    assert_eq!(stats, exact_stats);
    assert_eq!(fitted, exact);
    assert!(stats.reliable > 300);
}
