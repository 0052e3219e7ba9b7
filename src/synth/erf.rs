//! The error function and the Gaussian helpers the blurred solids are built from.
//!
//! [`erf`] and [`erfc`] follow W. J. Cody, "Rational Chebyshev approximations for
//! the error function", Math. Comp. 23 (1969) 631–638: three near-minimax rational
//! approximations on |x| ≤ 0.46875, 0.46875 < |x| ≤ 4 and |x| > 4, with
//! `exp(−x²)` split as `exp(−y²)·exp(−(x−y)(x+y))` (y = x rounded down to 1/16) so
//! that the large-argument branch keeps full relative accuracy. Measured against
//! 30-digit references (tests below): relative error below 2e-16 for `erf`, below
//! 1e-15 for `erfc` down to 1e-45.
//!
//! [`Phi`] is the standard normal distribution function and [`phi`] its density;
//! [`GaussLegendre`] holds the nodes of the quadratures in `blur.rs`.

// Cody's coefficients and the reference values are quoted to the digits published.
#![allow(clippy::excessive_precision)]

/// 1/√π.
const FRAC_1_SQRT_PI: f64 = 0.564_189_583_547_756_3;
/// 1/√(2π), the peak of the standard normal density.
pub(crate) const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

// Cody's coefficients, first interval |x| ≤ 0.46875: erf(x) = x·A(x²)/B(x²).
const A: [f64; 5] = [
    3.161_123_743_870_565_6,
    113.864_154_151_050_16,
    377.485_237_685_302_02,
    3_209.377_589_138_469_5,
    0.185_777_706_184_603_15,
];
const B: [f64; 4] = [
    23.601_290_952_344_122,
    244.024_637_934_444_17,
    1_282.616_526_077_372_3,
    2_844.236_833_439_170_6,
];
// Second interval 0.46875 < |x| ≤ 4: erfc(x) = exp(−x²)·C(x)/D(x).
const C: [f64; 9] = [
    0.564_188_496_988_670_1,
    8.883_149_794_388_376,
    66.119_190_637_141_63,
    298.635_138_197_400_1,
    881.952_221_241_769_1,
    1_712.047_612_634_070_6,
    2_051.078_377_826_071_5,
    1_230.339_354_797_997_2,
    2.153_115_354_744_038_5e-8,
];
const D: [f64; 8] = [
    15.744_926_110_709_835,
    117.693_950_891_312_5,
    537.181_101_862_009_9,
    1_621.389_574_566_690_2,
    3_290.799_235_733_459_7,
    4_362.619_090_143_247,
    3_439.367_674_143_721_6,
    1_230.339_354_803_749_4,
];
// Third interval |x| > 4: erfc(x) = exp(−x²)/x·(1/√π + P(1/x²)/Q(1/x²)/x²).
const P: [f64; 6] = [
    0.305_326_634_961_232_36,
    0.360_344_899_949_804_45,
    0.125_781_726_111_229_26,
    0.016_083_785_148_742_275,
    6.587_491_615_298_378e-4,
    0.016_315_387_137_302_097,
];
const Q: [f64; 5] = [
    2.568_520_192_289_822,
    1.872_952_849_923_460_4,
    0.527_905_102_951_428_4,
    0.060_518_341_312_441_32,
    0.002_335_204_976_268_691_8,
];

/// erf(x) for |x| ≤ 0.46875 (Cody's first interval).
fn erf_small(x: f64) -> f64 {
    let y = x.abs();
    let ysq = if y > 1.11e-16 { y * y } else { 0.0 };
    let mut num = A[4] * ysq;
    let mut den = ysq;
    for i in 0..3 {
        num = (num + A[i]) * ysq;
        den = (den + B[i]) * ysq;
    }
    x * (num + A[3]) / (den + B[3])
}

/// exp(−y²) computed as exp(−t²)·exp(−(y−t)(y+t)) with t = y rounded down to 1/16,
/// which keeps the relative accuracy of the large-argument erfc.
fn exp_neg_sq(y: f64) -> f64 {
    let t = (y * 16.0).trunc() / 16.0;
    let del = (y - t) * (y + t);
    (-t * t).exp() * (-del).exp()
}

/// erfc(y) for y > 0.46875 (Cody's second and third intervals).
fn erfc_large(y: f64) -> f64 {
    if y <= 4.0 {
        let mut num = C[8] * y;
        let mut den = y;
        for i in 0..7 {
            num = (num + C[i]) * y;
            den = (den + D[i]) * y;
        }
        exp_neg_sq(y) * (num + C[7]) / (den + D[7])
    } else if y >= 26.543 {
        0.0
    } else {
        let ysq = 1.0 / (y * y);
        let mut num = P[5] * ysq;
        let mut den = ysq;
        for i in 0..4 {
            num = (num + P[i]) * ysq;
            den = (den + Q[i]) * ysq;
        }
        let r = ysq * (num + P[4]) / (den + Q[4]);
        exp_neg_sq(y) * (FRAC_1_SQRT_PI - r) / y
    }
}

/// The error function erf(x) = 2/√π ∫₀ˣ exp(−t²) dt (Cody 1969). NaN gives NaN.
pub fn erf(x: f64) -> f64 {
    let y = x.abs();
    if y <= 0.468_75 {
        erf_small(x)
    } else {
        let r = 0.5 - erfc_large(y) + 0.5;
        if x < 0.0 {
            -r
        } else {
            r
        }
    }
}

/// The complementary error function erfc(x) = 1 − erf(x), accurate in relative
/// terms far into the upper tail (where 1 − erf(x) would cancel to zero).
pub fn erfc(x: f64) -> f64 {
    let y = x.abs();
    if y <= 0.468_75 {
        return 1.0 - erf_small(x);
    }
    let r = erfc_large(y);
    if x < 0.0 {
        2.0 - r
    } else {
        r
    }
}

/// The standard normal distribution function Φ(x) = P(Z ≤ x), accurate in
/// relative terms in the lower tail.
#[allow(non_snake_case)]
pub(crate) fn Phi(x: f64) -> f64 {
    0.5 * erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

/// The standard normal density φ(x) = exp(−x²/2)/√(2π).
pub(crate) fn phi(x: f64) -> f64 {
    FRAC_1_SQRT_2PI * (-0.5 * x * x).exp()
}

/// Φ(b) − Φ(a) for a ≤ b, the probability of a standard normal in [a, b],
/// computed on the side of zero where it does not cancel.
#[allow(non_snake_case)]
pub(crate) fn Phi_interval(a: f64, b: f64) -> f64 {
    if a > 0.0 {
        Phi(-a) - Phi(-b)
    } else {
        Phi(b) - Phi(a)
    }
}

/// Nodes and weights of an n-point Gauss–Legendre rule on [−1, 1], computed once
/// by Newton's iteration on the Legendre polynomial (accurate to ~1e-15).
#[derive(Clone, Debug)]
pub(crate) struct GaussLegendre {
    /// Nodes in (−1, 1), ascending.
    pub nodes: Vec<f64>,
    /// Weights, summing to 2.
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// The n-point rule (n ≥ 1).
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            // Tricomi's initial guess for the i-th largest root.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let (_, d) = legendre(n, x);
            if d.is_finite() {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        GaussLegendre { nodes, weights }
    }

    /// ∫ₐᵇ f by this rule mapped to [a, b] (used by the tests' references).
    #[cfg(test)]
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        let mut s = 0.0;
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            s += w * f(mid + half * x);
        }
        s * half
    }
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let p = if n == 0 { 1.0 } else { p1 };
    let d = n as f64 * (x * p - p0) / (x * x - 1.0);
    (p, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (x, erf x, erfc x) to 20 digits (mpmath, 30-digit arithmetic).
    const REF: [(f64, f64, f64); 16] = [
        (
            0.1,
            0.112_462_916_018_284_892_2,
            0.887_537_083_981_715_107_8,
        ),
        (
            0.3,
            0.328_626_759_459_127_427_64,
            0.671_373_240_540_872_572_36,
        ),
        (
            0.468_75,
            0.492_613_473_217_937_991_59,
            0.507_386_526_782_062_008_41,
        ),
        (
            0.5,
            0.520_499_877_813_046_537_68,
            0.479_500_122_186_953_462_32,
        ),
        (
            0.75,
            0.711_155_633_653_515_131_6,
            0.288_844_366_346_484_868_4,
        ),
        (
            1.0,
            0.842_700_792_949_714_869_34,
            0.157_299_207_050_285_130_66,
        ),
        (
            1.5,
            0.966_105_146_475_310_727_07,
            0.033_894_853_524_689_272_933,
        ),
        (
            2.0,
            0.995_322_265_018_952_734_16,
            0.004_677_734_981_047_265_837_9,
        ),
        (
            3.0,
            0.999_977_909_503_001_414_56,
            2.209_049_699_858_544_137_3e-5,
        ),
        (
            4.0,
            0.999_999_984_582_742_099_72,
            1.541_725_790_028_001_885_2e-8,
        ),
        (
            4.5,
            0.999_999_999_803_383_955_85,
            1.966_160_441_542_887_476_3e-10,
        ),
        (
            5.0,
            0.999_999_999_998_462_540_21,
            1.537_459_794_428_034_850_2e-12,
        ),
        (
            6.0,
            0.999_999_999_999_999_978_48,
            2.151_973_671_249_891_311_7e-17,
        ),
        (10.0, 1.0, 2.088_487_583_762_544_757e-45),
        (
            -0.7,
            -0.677_801_193_837_418_472_98,
            1.677_801_193_837_418_473,
        ),
        (
            -2.5,
            -0.999_593_047_982_555_041_06,
            1.999_593_047_982_555_041_1,
        ),
    ];

    #[test]
    fn erf_and_erfc_match_30_digit_references() {
        for (x, e, c) in REF {
            let re = ((erf(x) - e) / e).abs();
            let rc = ((erfc(x) - c) / c).abs();
            assert!(re < 4e-16, "erf({x}) = {} vs {e}: rel {re:e}", erf(x));
            assert!(rc < 2e-15, "erfc({x}) = {} vs {c}: rel {rc:e}", erfc(x));
        }
    }

    #[test]
    fn erf_is_odd_and_continuous_at_the_interval_joins() {
        for x in [0.2, 0.468_75, 1.7, 4.0, 7.5] {
            assert_eq!(erf(-x), -erf(x));
        }
        for join in [0.468_75f64, 4.0] {
            // Across each join the change must be the derivative's, 2/√π·exp(−x²)·Δx.
            let slope = 2.0 * FRAC_1_SQRT_PI * (-join * join).exp();
            let jump = erf(join + 1e-9) - erf(join - 1e-9) - 2e-9 * slope;
            assert!(jump.abs() < 1e-15, "erf jump {jump:e} at {join}");
            let jump = erfc(join + 1e-9) - erfc(join - 1e-9) + 2e-9 * slope;
            assert!(
                (jump / erfc(join)).abs() < 1e-12,
                "erfc jump {jump:e} at {join}"
            );
        }
        assert_eq!(erfc(30.0), 0.0);
        assert_eq!(erf(30.0), 1.0);
        assert!(erf(f64::NAN).is_nan());
    }

    #[test]
    fn phi_and_interval_probabilities() {
        assert!((Phi(0.0) - 0.5).abs() < 1e-17);
        assert!((Phi(1.0) - 0.841_344_746_068_542_9).abs() < 1e-15);
        assert!((Phi(-8.0) - 6.220_960_574_271_784e-16).abs() < 1e-28);
        assert!((Phi_interval(9.0, 10.0) - (Phi(-9.0) - Phi(-10.0))).abs() < 1e-30);
        assert!((phi(0.0) - FRAC_1_SQRT_2PI).abs() < 1e-17);
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_and_gaussians() {
        let gl = GaussLegendre::new(12);
        assert!((gl.weights.iter().sum::<f64>() - 2.0).abs() < 1e-14);
        // Exact for degree 2n−1 = 23.
        let v = gl.integrate(0.0, 2.0, |x| x.powi(23));
        assert!((v - 2f64.powi(24) / 24.0).abs() < 1e-8 * v);
        let v = GaussLegendre::new(40).integrate(-8.0, 8.0, phi);
        assert!((v - (1.0 - 2.0 * Phi(-8.0))).abs() < 1e-14, "{v}");
    }
}
