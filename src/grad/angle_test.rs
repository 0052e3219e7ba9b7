//! AngleTest, paper Algorithm 1: does a gradient agree with enough of the
//! gradients at its 6 axis neighbours?
//!
//! ```text
//! AngleTest(v): |g_v| ≤ thr → fail
//!               numAgree = #{ v′ axis neighbour on the grid :
//!                             |g_v′| > thr  and  angle(g_v, g_v′) ≤ 20° }
//!               pass iff numAgree ≥ 4
//! ```
//!
//! Algorithm 1's line 5 prints |g_v| where it means the neighbour's |g_v′|
//! (reference-notes §6); we test the neighbour. All gradients are τ-space
//! gradients (see the module docs of `grad`). Angles are compared through
//! cosines, without acos or square roots: angle ≤ θ ⇔ a·b ≥ cos θ·|a||b|,
//! squared on the side of the sign that makes it exact.

/// The fixed parts of AngleTest, precomputed once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AngleRule {
    /// mag_threshold², compared with |g|².
    pub thr2: f64,
    /// cos(agree_angle).
    pub cos: f64,
    /// cos²(agree_angle).
    pub cos2: f64,
    /// Neighbours that must agree.
    pub min_agree: usize,
    /// Run the AVX2 build of the row loop; set only from `simd_available()`.
    pub simd: bool,
}

impl AngleRule {
    /// The rule for a magnitude threshold, an angle in degrees and an agreement count.
    pub fn new(mag_threshold: f64, agree_angle_deg: f64, min_agree: usize) -> Self {
        let cos = agree_angle_deg.to_radians().cos();
        AngleRule {
            thr2: mag_threshold * mag_threshold,
            cos,
            cos2: cos * cos,
            min_agree,
            simd: super::simd_available(),
        }
    }

    /// True if a gradient with squared norm `n2` is nonzero: |g| > threshold
    /// (and finite; NaN and infinities count as zero gradients).
    #[inline]
    pub fn is_nonzero(&self, n2: f64) -> bool {
        n2 > self.thr2 && n2 < f64::INFINITY
    }
}

/// The gradient as f64 and its squared norm.
#[inline]
pub(crate) fn widen(g: [f32; 3]) -> ([f64; 3], f64) {
    let v = [g[0] as f64, g[1] as f64, g[2] as f64];
    (v, v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
}

/// angle(a, b) ≤ θ for nonzero a, b given |a|², |b|² and cos θ. Symmetric
/// in a and b, bit for bit.
#[inline]
pub(crate) fn agrees(a: [f64; 3], na2: f64, b: [f64; 3], nb2: f64, rule: &AngleRule) -> bool {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let bound = rule.cos2 * (na2 * nb2);
    if rule.cos >= 0.0 {
        dot >= 0.0 && dot * dot >= bound
    } else {
        dot >= 0.0 || dot * dot <= bound
    }
}

/// AngleTest, paper Algorithm 1, for a nonzero gradient `g` (|g|² = `n2`) and
/// its axis neighbours' gradients (`None` off the grid, not counted).
/// The single-vertex path; [`agree_counts_row`] is the same test for a row.
#[inline]
pub(crate) fn angle_test(
    g: [f64; 3],
    n2: f64,
    neighbours: &[Option<[f32; 3]>; 6],
    rule: &AngleRule,
) -> bool {
    if rule.min_agree == 0 {
        return true;
    }
    let mut agree = 0;
    for nb in neighbours.iter().flatten() {
        let (b, nb2) = widen(*nb);
        if rule.is_nonzero(nb2) && agrees(g, n2, b, nb2, rule) {
            agree += 1;
            if agree >= rule.min_agree {
                return true;
            }
        }
    }
    false
}

/// One row of τ-space gradients, one plane per component (x fastest).
#[derive(Clone, Copy)]
pub(crate) struct GradRow<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub z: &'a [f32],
}

impl<'a> GradRow<'a> {
    /// The vertices `r` of the row.
    fn slice(&self, r: std::ops::Range<usize>) -> GradRow<'a> {
        GradRow {
            x: &self.x[r.clone()],
            y: &self.y[r.clone()],
            z: &self.z[r],
        }
    }
}

/// 1 if neighbour b (components as f32) is a nonzero gradient agreeing with
/// the centre a (|a|² = na2), else 0: `is_nonzero && agrees`, branch-free and
/// as an f64 (the lane width of the arithmetic) so that the row loop
/// vectorises. `POS` is `cos θ ≥ 0`.
#[inline(always)]
fn agree_bit<const POS: bool>(a: [f64; 3], na2: f64, b: [f32; 3], rule: &AngleRule) -> f64 {
    let (b, nb2) = widen(b);
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let bound = rule.cos2 * (na2 * nb2);
    let nonzero = (nb2 > rule.thr2) & (nb2 < f64::INFINITY);
    let agree = if POS {
        (dot >= 0.0) & (dot * dot >= bound)
    } else {
        (dot >= 0.0) | (dot * dot <= bound)
    };
    if nonzero & agree {
        1.0
    } else {
        0.0
    }
}

/// The number of agreeing axis neighbours (AngleTest's numAgree) of every
/// vertex of a row, into `counts` (nx entries; small integers as f64).
///
/// `here` is the row itself; `rows` the rows at y−1, y+1, z−1, z+1 (a row of
/// zeros where off the grid: a zero gradient never agrees, so it is not
/// counted, exactly as [`angle_test`] skips off-grid neighbours). The centre's
/// own magnitude is not checked here. Same arithmetic as [`angle_test`], so the
/// counts decide identically.
pub(crate) fn agree_counts_row(
    here: GradRow,
    rows: [GradRow; 4],
    rule: &AngleRule,
    counts: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if rule.simd {
        // SAFETY: `rule.simd` is only set from `simd_available()`, i.e. when
        // the CPU supports AVX2, the one requirement of `counts_avx2`.
        return unsafe { counts_avx2(here, rows, rule, counts) };
    }
    counts_any(here, rows, rule, counts)
}

/// [`counts_any`] compiled with AVX2 enabled (4 lanes; the same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn counts_avx2(here: GradRow, rows: [GradRow; 4], rule: &AngleRule, counts: &mut [f64]) {
    counts_any(here, rows, rule, counts)
}

/// [`counts_row`] for the sign of cos θ.
#[inline(always)]
fn counts_any(here: GradRow, rows: [GradRow; 4], rule: &AngleRule, counts: &mut [f64]) {
    if rule.cos >= 0.0 {
        counts_row::<true>(here, rows, rule, counts)
    } else {
        counts_row::<false>(here, rows, rule, counts)
    }
}

/// The row's counts: the x−1 and x+1 neighbours within the row (none at its
/// ends), then the four other rows.
#[inline(always)]
fn counts_row<const POS: bool>(
    h: GradRow,
    rows: [GradRow; 4],
    rule: &AngleRule,
    counts: &mut [f64],
) {
    let nx = counts.len();
    counts.fill(0.0);
    if nx == 0 {
        return;
    }
    let (lo, hi) = (h.slice(0..nx - 1), h.slice(1..nx));
    // The neighbour at x−1 of vertices 1.., and at x+1 of vertices ..nx−1.
    add_agreements::<POS>(hi, lo, rule, &mut counts[1..]);
    add_agreements::<POS>(lo, hi, rule, &mut counts[..nx - 1]);
    for r in rows {
        add_agreements::<POS>(h, r, rule, counts);
    }
}

/// Adds to `counts[i]` 1 if the neighbour `b[i]` agrees with the centre
/// `a[i]`: one simple loop over equally long arrays, which vectorises.
#[inline(always)]
fn add_agreements<const POS: bool>(a: GradRow, b: GradRow, rule: &AngleRule, counts: &mut [f64]) {
    let n = counts.len();
    let (ax, ay, az) = (&a.x[..n], &a.y[..n], &a.z[..n]);
    let (bx, by, bz) = (&b.x[..n], &b.y[..n], &b.z[..n]);
    for i in 0..n {
        let (c, na2) = widen([ax[i], ay[i], az[i]]);
        counts[i] += agree_bit::<POS>(c, na2, [bx[i], by[i], bz[i]], rule);
    }
}
