//! The direction of a reliable gradient from a blurred-step model of the
//! samples around it (a departure from the paper, [`super::GradParams::erf_fit`]).
//!
//! A CT scan of a flat face is a step blurred by the point spread: near the
//! face s(x) = a + (b − a)·Φ((n·x − d)/σ), Φ the normal distribution function.
//! Central differences see that profile through the grid's sampling: where a
//! spacing is not small against σ (coarse slices, a sharp point spread) the
//! difference saturates across the step and its direction leans toward the
//! grid's axes, by how much depending on where the face passes between the
//! samples. On a blurred sphere (σ 0.7, spacing 1,1,2) the reliable gradients
//! are off the true normal by 2.5° at the median and 12.7° at latitude 60–75°,
//! and the phase pattern puts clumps of wrong normals on curved faces that
//! the sharp/smooth test takes for edges.
//!
//! Mapping each sample through the probit, y = Φ⁻¹((s − a)/(b − a)), makes the
//! model linear, y = (n·x − d)/σ, whatever the sampling: a weighted least
//! squares plane through (x, y) gives n. The samples are the 19 within √2
//! spacings of the vertex (the 3×3×3 block's corners reach across an edge
//! beside it). a and b are the minimum and maximum over ScalarTest's window
//! around the vertex: the local contrast, so no global levels are needed and
//! the iso-value plays no part; a window wider than the fit's finds the
//! plateaus of a wide blur, and where it does not, the central samples stay
//! near the middle of the range where the probit is nearly linear. Samples
//! within 2 % of either end carry no shape and are left out, the others are
//! weighted by about φ(y)² (as (u(1 − u))²), as the probit amplifies noise by 1/φ(y). On the same
//! sphere (with the checks below) the median error drops from 2.5° to 0.8°
//! (3.1° → 1.5° with 2.6 % noise in u8), latitude 60–75° from 12.7° to 0.5°
//! (4.3°); on a flange at 1,1,1.5 none of the reliable gradients is more than
//! 5° off instead of 11 % (tests/grad_accuracy.rs).
//!
//! The fit is a model, so it is checked: where the probit plane misses its
//! samples by more than 0.2 voxel RMS (an edge or a corner inside the
//! stencil), puts a plateau sample in the step's middle or on its other side
//! (a face meeting a sharper step, such as a cap closed by `--close`), or a
//! plain linear fit of the scalars is closer (a ramp, not a step: central
//! differences are exact there), the central difference stands.
//! Only the direction is replaced: the magnitude stays the central
//! difference's (AngleTest and ScalarTest have already judged the gradient by
//! it). Where the fit has too few samples, is singular or points against the
//! central difference, the central difference stands as well.
//!
//! Sweep (tools/sweep.py, 200 cases, seed 20261229) against central
//! directions: see docs/fidelity.md, item 16.

use super::block::Scalars;

/// Samples within this share of the local range from its ends are plateau.
const PLATEAU: f64 = 0.02;

/// The fitted step must pass within this RMS distance (smallest spacings)
/// of its samples; farther, they are not one blurred face (an edge or a
/// corner inside the stencil), and the central difference stands.
const MAX_RESIDUAL: f64 = 0.2;

/// A plateau sample contradicts the fitted step where the plane predicts it
/// inside this (in probit units) of the step's middle, or beyond it.
const PLATEAU_MARGIN: f64 = 0.5;

/// The unit world direction of the blurred-step model fitted to the 19
/// samples within √2 spacings of vertex (i, j) of the centre slice of `sc`
/// (the 3×3×3 block without its corners, which reach across an edge beside
/// the vertex; samples off the grid left out), the local range taken over
/// the box of half-widths `radii` (ScalarTest's window); `None` where it
/// cannot be fitted or does not fit.
pub(crate) fn erf_fit_direction(
    sc: &Scalars,
    (i, j): (usize, usize),
    radii: [usize; 3],
    spacing: [f64; 3],
) -> Option<[f64; 3]> {
    let nx = sc.dims()[0] as i64;
    // The on-grid offsets of ScalarTest's window and of the 3×3×3 block, as
    // ScalarTest itself visits them (Scalars::site).
    let window = sc.site(i, j, radii);
    let [(x0, x1), (y0, y1), (z0, z1)] = window.ranges;
    // f32 comparisons (a NaN sample never becomes an end), which vectorise.
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for dz in z0..=z1 {
        let Some(slice) = sc.slice(dz as isize) else {
            continue;
        };
        for dy in y0..=y1 {
            let row = (window.base + dy * nx) as usize;
            for &s in &slice[(row as i64 + x0) as usize..=(row as i64 + x1) as usize] {
                lo = if s < lo { s } else { lo };
                hi = if s > hi { s } else { hi };
            }
        }
    }
    let (lo, hi) = (lo as f64, hi as f64);
    // Offsets in smallest spacings: the direction is the world one, the
    // residuals come out in voxels.
    let hmin = spacing.iter().copied().fold(f64::INFINITY, f64::min);
    let unit = spacing.map(|h| h / hmin);
    let near = sc.site(i, j, [1; 3]);
    let [(x0, x1), (y0, y1), (z0, z1)] = near.ranges;
    let mut samples = [([0.0f64; 3], 0.0f64); 19];
    let mut n = 0;
    for dz in z0..=z1 {
        let Some(slice) = sc.slice(dz as isize) else {
            continue;
        };
        for dy in y0..=y1 {
            for dx in x0..=x1 {
                if dx != 0 && dy != 0 && dz != 0 {
                    continue;
                }
                let at = [
                    dx as f64 * unit[0],
                    dy as f64 * unit[1],
                    dz as f64 * unit[2],
                ];
                samples[n] = (at, slice[(near.base + dy * nx + dx) as usize] as f64);
                n += 1;
            }
        }
    }
    fit(&samples[..n], (lo, hi))
}

/// The fit of the module docs over (offset, scalar) pairs, the step's ends
/// `lo`, `hi`: the unit normal of the probit plane y = β·x + c, or `None`
/// where fewer than 4 samples carry shape, the plane misses them by more
/// than [`MAX_RESIDUAL`], a plateau sample contradicts it, or a plain linear
/// fit of the scalars is closer (a ramp, not a step: the central difference
/// is exact there).
///
/// Both fits have the same design and weights, so they share one normal
/// matrix and one factorisation; residuals come from the normal equations
/// (Σw e² = Σw t² − βᵀAᵀWt), not from a second pass.
fn fit(samples: &[([f64; 3], f64)], (lo, hi): (f64, f64)) -> Option<[f64; 3]> {
    let range = hi - lo;
    if !(range > 0.0 && range.is_finite()) {
        return None;
    }
    // The normal matrix's upper triangle: xx xy xz x, yy yz y, zz z, 1.
    let mut upper = [0.0f64; 10];
    let (mut probit_sums, mut ramp_sums) = (Sums::default(), Sums::default());
    let mut used = 0;
    for &(x, s) in samples {
        let u = (s - lo) / range;
        if !(PLATEAU..=1.0 - PLATEAU).contains(&u) {
            continue;
        }
        let y = probit(u);
        // ≈ φ(y)² (the probit amplifies noise by 1/φ(y)): φ(Φ⁻¹(u)) is close
        // to 1.6·u(1 − u) over the samples kept, without an exp per sample.
        let w = {
            let q = u * (1.0 - u);
            q * q
        };
        let [wx, wy, wz] = x.map(|c| w * c);
        let terms = [
            wx * x[0],
            wx * x[1],
            wx * x[2],
            wx,
            wy * x[1],
            wy * x[2],
            wy,
            wz * x[2],
            wz,
            w,
        ];
        for (acc, t) in upper.iter_mut().zip(terms) {
            *acc += t;
        }
        probit_sums.add([wx, wy, wz, w], y);
        ramp_sums.add([wx, wy, wz, w], u);
        used += 1;
    }
    if used < 4 {
        return None;
    }
    let [xx, xy, xz, x1, yy, yz, y1, zz, z1, n1] = upper;
    #[rustfmt::skip]
    let m = nalgebra::Matrix4::new(
        xx, xy, xz, x1,
        xy, yy, yz, y1,
        xz, yz, zz, z1,
        x1, y1, z1, n1,
    );
    let chol = m.cholesky()?;
    let (plane, residual) = probit_sums.solve(&chol)?;
    if residual > MAX_RESIDUAL || contradicted_by_plateaus(samples, (lo, range), &plane) {
        return None;
    }
    let (_, ramp_residual) = ramp_sums.solve(&chol)?;
    let len = (plane[0] * plane[0] + plane[1] * plane[1] + plane[2] * plane[2]).sqrt();
    (ramp_residual >= residual).then(|| [plane[0] / len, plane[1] / len, plane[2] / len])
}

/// Whether a plateau sample (left out of the fit) lies where the probit
/// plane `plane` (β, c) puts the step's other half or its middle: a low
/// sample predicted above Φ⁻¹ = −0.5, a high one below 0.5. A face meeting
/// a sharper step inside the stencil (a cap closed by `--close`, a face
/// beside an edge whose other face is all plateau) fits well on its own
/// samples, and only the plateau samples say that it does not go on there.
fn contradicted_by_plateaus(
    samples: &[([f64; 3], f64)],
    (lo, range): (f64, f64),
    plane: &[f64; 4],
) -> bool {
    samples.iter().any(|&(x, s)| {
        let u = (s - lo) / range;
        let y = plane[0] * x[0] + plane[1] * x[1] + plane[2] * x[2] + plane[3];
        (u < PLATEAU && y > -PLATEAU_MARGIN) || (u > 1.0 - PLATEAU && y < PLATEAU_MARGIN)
    })
}

/// The right-hand side of one weighted fit t ≈ β·x + c: Aᵀ W t, Σ w t², Σ w.
#[derive(Default)]
struct Sums {
    atb: [f64; 4],
    tt: f64,
    w: f64,
}

impl Sums {
    /// One sample of value `t`, given w·(x, y, z, 1).
    fn add(&mut self, wa: [f64; 4], t: f64) {
        for (acc, c) in self.atb.iter_mut().zip(wa) {
            *acc += c * t;
        }
        self.tt += wa[3] * t * t;
        self.w += wa[3];
    }

    /// (β, c) and the RMS residual as a distance along β (|t − fit| / |β|);
    /// `None` for a flat or non-finite fit.
    fn solve(&self, chol: &nalgebra::Cholesky<f64, nalgebra::U4>) -> Option<([f64; 4], f64)> {
        let atb = nalgebra::Vector4::from(self.atb);
        let b = chol.solve(&atb);
        let len = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let sse = (self.tt - b.dot(&atb)).max(0.0);
        Some(([b[0], b[1], b[2], b[3]], (sse / self.w).sqrt() / len))
    }
}

/// Φ⁻¹(p) for 0 < p < 1: Acklam's rational approximation (relative error
/// below 1.2·10⁻⁹), ample for a direction.
pub(crate) fn probit(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.024_25;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let t = q * q;
        (((((A[0] * t + A[1]) * t + A[2]) * t + A[3]) * t + A[4]) * t + A[5]) * q
            / (((((B[0] * t + B[1]) * t + B[2]) * t + B[3]) * t + B[4]) * t + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ by the complementary error function's series-free approximation
    /// (Abramowitz–Stegun 7.1.26, |error| < 1.5·10⁻⁷).
    fn phi(x: f64) -> f64 {
        let z = x.abs() / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * z);
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        let erfc = poly * (-z * z).exp();
        if x >= 0.0 {
            1.0 - 0.5 * erfc
        } else {
            0.5 * erfc
        }
    }

    #[test]
    fn probit_inverts_the_normal_distribution_function() {
        for &x in &[-3.0, -2.1, -1.0, -0.3, 0.0, 0.4, 1.7, 2.9] {
            assert!((probit(phi(x)) - x).abs() < 1e-4, "x {x}");
        }
    }

    /// A blurred face sampled at spacing 1,1,2 with σ 0.7: central differences
    /// lean toward the axes, the fit recovers the normal.
    #[test]
    fn the_fit_recovers_a_blurred_faces_normal_where_central_differences_lean() {
        let spacing = [1.0, 1.0, 2.0];
        let n = {
            let v: [f64; 3] = [0.3, 0.2, 0.93];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|c| c / l)
        };
        let field =
            |x: [f64; 3]| 10.0 + 90.0 * phi((n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - 0.37) / 0.7);
        let mut samples = Vec::new();
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let x = [
                        dx as f64 * spacing[0],
                        dy as f64 * spacing[1],
                        dz as f64 * spacing[2],
                    ];
                    samples.push((x, field(x)));
                }
            }
        }
        let at = |d: usize, s: f64| {
            let mut x = [0.0; 3];
            x[d] = s * spacing[d];
            field(x)
        };
        let cd = [0, 1, 2].map(|d| (at(d, 1.0) - at(d, -1.0)) / (2.0 * spacing[d]));
        let cd_len = (cd[0] * cd[0] + cd[1] * cd[1] + cd[2] * cd[2]).sqrt();
        let angle = |v: [f64; 3]| {
            (v[0] * n[0] + v[1] * n[1] + v[2] * n[2])
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        };
        let central = angle(cd.map(|c| c / cd_len));
        let fitted = angle(fit(&samples, (10.0, 100.0)).unwrap());
        assert!(central > 5.0, "central differences off by {central}°");
        assert!(fitted < 0.5, "fit off by {fitted}°");
    }

    /// The 27 offsets of a 3×3×3 block at `spacing`, with `field`'s values.
    fn block(spacing: [f64; 3], field: impl Fn([f64; 3]) -> f64) -> Vec<([f64; 3], f64)> {
        let mut samples = Vec::new();
        for k in 0..27 {
            let at = [
                (k % 3) as f64 - 1.0,
                (k / 3 % 3) as f64 - 1.0,
                (k / 9) as f64 - 1.0,
            ];
            let x = [0, 1, 2].map(|d| at[d] * spacing[d]);
            samples.push((x, field(x)));
        }
        samples
    }

    #[test]
    fn a_ramp_or_two_faces_keep_the_central_difference() {
        // A ramp: the linear fit is exact, the probit's is not.
        let ramp = block([1.0; 3], |x| 50.0 + 10.0 * x[0] - 5.0 * x[1] + 3.0 * x[2]);
        assert_eq!(fit(&ramp, (0.0, 100.0)), None);
        // Two blurred faces meeting at a right-angled edge through the centre:
        // the probit plane misses its samples by more than the residual allows.
        let edge = block([1.0; 3], |x| 100.0 * phi(x[0].min(x[1]) / 0.7));
        assert_eq!(fit(&edge, (0.0, 100.0)), None);
        // One blurred face: fitted.
        let face = block([1.0; 3], |x| 100.0 * phi((0.6 * x[0] + 0.8 * x[2]) / 0.7));
        let n = fit(&face, (0.0, 100.0)).expect("a blurred face fits");
        assert!((n[0] - 0.6).abs() < 1e-3 && n[1].abs() < 1e-3 && (n[2] - 0.8).abs() < 1e-3);
    }

    /// A blurred face (normal in the xy plane) that ends at an unblurred cap z = 0.5 (all
    /// background above): the face's own samples fit, the plateau samples
    /// above the face's material side contradict it.
    #[test]
    fn a_face_cut_by_a_sharper_step_keeps_the_central_difference() {
        let face = |x: [f64; 3]| 100.0 * phi((0.6 * x[0] + 0.8 * x[1]) / 0.7);
        let cut = block([1.0; 3], |x| if x[2] > 0.5 { 0.0 } else { face(x) });
        assert_eq!(fit(&cut, (0.0, 100.0)), None);
        let uncut = block([1.0; 3], face);
        assert!(fit(&uncut, (0.0, 100.0)).is_some());
    }

    #[test]
    fn a_flat_or_nearly_flat_window_has_no_fit() {
        let flat: Vec<_> = (0..27).map(|k| ([k as f64, 0.0, 0.0], 5.0)).collect();
        assert_eq!(fit(&flat, (5.0, 5.0)), None);
        // Only the two ends: every sample is plateau.
        let two: Vec<_> = (0..27)
            .map(|k| {
                (
                    [(k % 3) as f64, (k / 3 % 3) as f64, (k / 9) as f64],
                    if k % 2 == 0 { 0.0 } else { 1.0 },
                )
            })
            .collect();
        assert_eq!(fit(&two, (0.0, 1.0)), None);
    }
}
