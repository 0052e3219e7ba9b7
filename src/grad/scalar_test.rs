//! ScalarTest, paper Algorithm 2: does the plane a gradient defines predict the
//! scalar values of the subgrid around its vertex?
//!
//! In τ-space (g′ = τ-space gradient, offsets Δ in index units), for every
//! on-grid vertex v′ = v + Δ of the subgrid×subgrid×subgrid block centred at v:
//!
//! ```text
//!   tested   iff  |Δ·g′| / |g′|                ≤ plane_dist    (v′ near π_v)
//!   failing  iff  |s_v + Δ·g′ − s_v′| / |g′|   > predict_dist  (v′ far from π̃_{v,v′})
//! ```
//!
//! and the test passes iff no tested vertex fails. Δ·g′ is computed as
//! (Δx·g′x + Δy·g′y) + Δz·g′z in f64 and both comparisons are [`within`]: the
//! quotient is rounded once and compared with the parameter, so a ratio that
//! equals the parameter exactly (3/5 against 0.6, 2/5 against 0.4) counts as
//! within on every machine.
//!
//! **Fast path.** Instead of visiting all subgrid³ offsets, take the axis m on
//! which |g′| is largest. In each of the subgrid² columns along m the offsets
//! within plane_dist of π_v form an interval of length 2·plane_dist·|g′|/|g′_m|
//! ≤ 2·0.5·√3 < 2, so at most 2 offsets per column are candidates:
//!
//! ```text
//!    column (u,w), offsets t along m:   |c + t·g′_m| ≤ plane_dist·|g′|,  c = u·g′_a + w·g′_b
//!    t ∈ [t_c − half, t_c + half],  t_c = −c/g′_m,  half = plane_dist·|g′|/|g′_m| + 1e−6
//! ```
//!
//! (the 1e−6 is far more than the rounding of the ends, so no offset the exact
//! test keeps is dropped). The candidates are gathered branch-free, then judged
//! by the same exact predicate as the brute force ([`scalar_test_brute`], the
//! definition, in the tests): both give identical results, because the
//! candidates are a superset of the tested vertices and the predicate passes
//! every untested one.
//!
//! **Ball window** ([`super::GradParams::scalar_ball`]): a candidate counts
//! only if it lies in the ball, judged from a per-axis table of squared
//! weighted offsets summed z, y, x, the numbers and order of the definition,
//! so the fast path stays exact with it.

use super::block::{Block, Site};

/// The fixed parts of ScalarTest, precomputed once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScalarRule {
    /// plane_dist: subgrid vertices this close to π_v are tested.
    pub plane: f64,
    /// predict_dist: a tested vertex farther than this from π̃_{v,v′} fails.
    pub predict: f64,
    /// Subgrid radius: offsets −r ..= r at most (buffer sizes).
    pub r: usize,
    /// The half-widths visited per axis (each ≤ r; see
    /// [`super::GradParams::scalar_radii`]).
    pub radii: [usize; 3],
    /// Distance weights per axis (see [`super::GradParams::scalar_metric`]);
    /// `None`: τ-space distances, |g′|.
    pub metric: Option<[f64; 3]>,
    /// The window cut to a ball of this radius, in the window's distance
    /// units ([`super::GradParams::scalar_ball`]); `None`: the whole box.
    pub ball: Option<f64>,
    /// Run the AVX2 build of the fast path; set only from `simd_available()`.
    pub simd: bool,
}

/// A limit of [`within`]: the parameter, and limit·norm widened down and up
/// by 1e−12 (far more than the rounding of the product).
#[derive(Clone, Copy)]
struct Limit {
    limit: f64,
    lo: f64,
    hi: f64,
}

impl Limit {
    fn new(limit: f64, norm: f64) -> Self {
        let scaled = limit * norm;
        Limit {
            limit,
            lo: scaled * (1.0 - 1e-12),
            hi: scaled * (1.0 + 1e-12),
        }
    }
}

/// `x / norm ≤ limit`, the quotient rounded once. The division is only done
/// when x is within 1e−12 of limit·norm; elsewhere the comparison with
/// limit·norm decides the same way. NaN is never within.
#[inline(always)]
fn within(x: f64, norm: f64, l: Limit) -> bool {
    if (x >= l.lo) & (x <= l.hi) {
        x / norm <= l.limit
    } else {
        x < l.lo
    }
}

/// The state of one ScalarTest call.
struct Probe<'b> {
    block: Block<'b>,
    site: Site,
    sv: f64,
    g: [f64; 3],
    norm: f64,
    plane: Limit,
    predict: Limit,
}

impl<'b> Probe<'b> {
    fn new(block: Block<'b>, site: Site, g: [f64; 3], n2: f64, rule: &ScalarRule) -> Self {
        let norm = match rule.metric {
            None => n2.sqrt(),
            Some(w) => (0..3).map(|d| (g[d] * w[d]).powi(2)).sum::<f64>().sqrt(),
        };
        Probe {
            block,
            site,
            sv: block.at(0, site.base),
            g,
            norm,
            plane: Limit::new(rule.plane, norm),
            predict: Limit::new(rule.predict, norm),
        }
    }

    /// The exact predicate for a sample s at p = Δ·g′: false iff it is tested
    /// and mispredicted.
    #[inline(always)]
    fn ok(&self, p: f64, s: f64) -> bool {
        let err = (self.sv + p - s).abs();
        !within(p.abs(), self.norm, self.plane) | within(err, self.norm, self.predict)
    }
}

/// Reusable buffers of the fast ScalarTest, one entry per column: the column
/// list (offsets u on axis a, w on axis b) for the last subgrid ranges seen,
/// and per column its two candidates t, their flat indices and samples and
/// how many of them are real.
#[derive(Default)]
pub(crate) struct ScalarScratch {
    key: Option<[(i64, i64); 2]>,
    u: Vec<f64>,
    w: Vec<f64>,
    t: [Vec<f64>; 2],
    idx: [Vec<i64>; 2],
    dz: [Vec<i64>; 2],
    s: [Vec<f64>; 2],
    count: Vec<f64>,
    /// The ball window's table for the last (weights, radius) seen.
    ball: BallTable,
}

/// Squared weighted distance of every offset −r ..= r along each axis, for the
/// ball window: `sq[axis][d + r]` = (d / weight)², the same numbers
/// [`scalar_test_brute`] computes.
#[derive(Default)]
struct BallTable {
    key: Option<([u64; 3], usize)>,
    r: usize,
    sq: [Vec<f64>; 3],
}

impl BallTable {
    fn set(&mut self, w: [f64; 3], r: usize) {
        let key = (w.map(f64::to_bits), r);
        if self.key != Some(key) {
            for (axis, sq) in self.sq.iter_mut().enumerate() {
                sq.clear();
                sq.extend((-(r as i64)..=r as i64).map(|d| (d as f64 / w[axis]).powi(2)));
            }
            self.key = Some(key);
            self.r = r;
        }
    }
}

/// The ball window of one call: its table, radius and limit.
#[derive(Clone, Copy)]
struct Ball<'a> {
    sq: &'a [Vec<f64>; 3],
    r: f64,
    limit: f64,
}

impl Ball<'_> {
    /// True if the offset `d` (integer-valued, per axis x, y, z) lies in the
    /// ball: z, y, x summed in that order, as [`scalar_test_brute`] does.
    #[inline(always)]
    fn inside(&self, d: [f64; 3]) -> bool {
        let at = |axis: usize| self.sq[axis][round_i(d[axis] + self.r) as usize];
        (at(2) + at(1)) + at(0) <= self.limit
    }
}

impl ScalarScratch {
    /// Buffers for subgrid radius r.
    pub fn new(r: usize) -> Self {
        let mut s = ScalarScratch::default();
        s.reserve((2 * r + 1) * (2 * r + 1));
        s
    }

    fn reserve(&mut self, n: usize) {
        for v in [&mut self.u, &mut self.w, &mut self.count]
            .into_iter()
            .chain(&mut self.t)
            .chain(&mut self.s)
        {
            v.resize(n, 0.0);
        }
        for v in self.idx.iter_mut().chain(&mut self.dz) {
            v.resize(n, 0);
        }
    }

    /// Makes the column list the one for offsets `ua` on axis a and `wb` on
    /// axis b; returns the number of columns.
    fn set_columns(&mut self, ua: (i64, i64), wb: (i64, i64)) -> usize {
        let n = ((ua.1 - ua.0 + 1) * (wb.1 - wb.0 + 1)) as usize;
        if self.key != Some([ua, wb]) {
            self.reserve(n);
            let pairs = (ua.0..=ua.1).flat_map(|u| (wb.0..=wb.1).map(move |w| (u, w)));
            for (c, (u, w)) in pairs.enumerate() {
                (self.u[c], self.w[c]) = (u as f64, w as f64);
            }
            self.key = Some([ua, wb]);
        }
        n
    }
}

/// 1.5·2^52: adding it to |x| < 2^51 rounds x to an integer held in the low
/// bits of the mantissa.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// x rounded to an integer-valued f64, for |x| < 2^51.
#[inline(always)]
fn round_f(x: f64) -> f64 {
    (x + MAGIC) - MAGIC
}

/// x rounded to an i64, for |x| < 2^51; unlike `as`, no saturation checks, so
/// it vectorises. Any other x (never passed) gives some integer.
#[inline(always)]
fn round_i(x: f64) -> i64 {
    ((x + MAGIC).to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64)
}

/// The larger of a and b, as `maxsd` computes it (no NaN fix-ups).
#[inline(always)]
fn max_f(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

/// The smaller of a and b, as `minsd` computes it (no NaN fix-ups).
#[inline(always)]
fn min_f(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Widening of the candidate interval, in offsets along m: far more than the
/// rounding of its ends, so no offset the exact predicate tests is missed.
const SLACK: f64 = 1e-6;

/// ScalarTest, paper Algorithm 2, at `site` of `block` for the nonzero τ-space
/// gradient `g` (|g|² = `n2`); the column-interval fast path (module docs),
/// in its AVX2 build if `rule.simd`.
pub(crate) fn scalar_test(
    block: Block,
    site: Site,
    g: [f64; 3],
    n2: f64,
    rule: &ScalarRule,
    scratch: &mut ScalarScratch,
) -> bool {
    let probe = Probe::new(block, site, g, n2, rule);
    if rule.ball.is_some() {
        scratch.ball.set(rule.metric.unwrap_or([1.0; 3]), rule.r);
    }
    #[cfg(target_arch = "x86_64")]
    if rule.simd {
        // SAFETY: `rule.simd` is only set from `simd_available()`, i.e. when
        // the CPU supports AVX2, the one requirement of `by_axis_avx2`.
        return unsafe {
            match rule.ball {
                Some(radius) => by_axis_avx2::<true>(&probe, scratch, radius),
                None => by_axis_avx2::<false>(&probe, scratch, 0.0),
            }
        };
    }
    match rule.ball {
        Some(radius) => by_axis::<true>(&probe, scratch, radius),
        None => by_axis::<false>(&probe, scratch, 0.0),
    }
}

/// The squared-radius limit of a ball window of `radius`, widened by 1e−12
/// (far more than the rounding of the sums it is compared with).
fn ball_limit(radius: f64) -> f64 {
    radius * radius * (1.0 + 1e-12)
}

/// [`by_axis`] compiled with AVX2 enabled.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn by_axis_avx2<const BALL: bool>(pr: &Probe, scratch: &mut ScalarScratch, radius: f64) -> bool {
    by_axis::<BALL>(pr, scratch, radius)
}

/// Picks m, the axis of the largest |g′_m| ≥ |g′|/√3 > 0, and a, b, the other
/// two (b = x when possible, so that neighbouring columns are close in
/// memory). Each arm is the same code specialised for its axes.
#[inline(always)]
fn by_axis<const BALL: bool>(pr: &Probe, scratch: &mut ScalarScratch, radius: f64) -> bool {
    let g = pr.g;
    if g[0].abs() >= g[1].abs() && g[0].abs() >= g[2].abs() {
        columns::<BALL>(pr, [0, 2, 1], scratch, radius)
    } else if g[1].abs() >= g[2].abs() {
        columns::<BALL>(pr, [1, 2, 0], scratch, radius)
    } else {
        columns::<BALL>(pr, [2, 1, 0], scratch, radius)
    }
}

/// The columns along axis m, over the offsets u on axis a and w on axis b,
/// `axes` = [m, a, b], in three passes over per-column arrays (the first and
/// the last vectorise), all in f64 with integer-valued floats:
///
/// 1. a column's candidates are first = round(t_c − half + 1/2) and first+1,
///    clamped into the grid (`first` is ⌈t_c − half⌉ except when that end is
///    within rounding of an integer, which then lies outside the slack and is
///    no candidate); `count` = last − first + 1 with last = round(t_c + half −
///    1/2) says how many are real (2·half < 2, so at most 2);
/// 2. their samples are gathered;
/// 3. a real candidate is clearly bad (tested and mispredicted), clearly good,
///    or unsure (within 1e−12 of a limit, or NaN); the exact predicate settles
///    unsure cases, through [`columns_wide`].
#[inline(always)]
fn columns<const BALL: bool>(
    pr: &Probe,
    axes: [usize; 3],
    scratch: &mut ScalarScratch,
    radius: f64,
) -> bool {
    let [m, a, b] = axes;
    let (g, ranges) = (pr.g, pr.site.ranges);
    let inv = 1.0 / g[m];
    let half = pr.plane.hi * (1.0 + 1e-9) * inv.abs() + SLACK;
    let n = scratch.set_columns(ranges[a], ranges[b]);
    // In-plane index and plane offset of a unit step along each axis.
    let st = [1.0, pr.block.row as f64, 0.0];
    let sz = [0.0, 0.0, 1.0];
    let (mlo, mhi) = (ranges[m].0 as f64, ranges[m].1 as f64);
    let base = pr.site.base as f64;
    let ScalarScratch {
        u,
        w,
        t: [t0, t1],
        idx: [i0, i1],
        dz: [z0, z1],
        s: [s0, s1],
        count,
        ball,
        ..
    } = scratch;
    let ball = BALL.then_some(Ball {
        sq: &ball.sq,
        r: ball.r as f64,
        limit: ball_limit(radius),
    });
    if 2.0 * half >= 2.0 {
        return columns_wide(pr, axes, inv, half, ball);
    }
    let (u, w, count) = (&u[..n], &w[..n], &mut count[..n]);
    let (t0, t1, i0, i1) = (&mut t0[..n], &mut t1[..n], &mut i0[..n], &mut i1[..n]);
    let (s0, s1) = (&mut s0[..n], &mut s1[..n]);
    let (z0, z1) = (&mut z0[..n], &mut z1[..n]);
    // Pass 1: candidates and their flat indices.
    for c in 0..n {
        let col = base + u[c] * st[a] + w[c] * st[b];
        let col_z = u[c] * sz[a] + w[c] * sz[b];
        let tc = -(u[c] * g[a] + w[c] * g[b]) * inv;
        let first = min_f(max_f(round_f(tc - half + 0.5), mlo), mhi + 1.0);
        let last = min_f(round_f(tc + half - 0.5), mhi);
        count[c] = last - first + 1.0;
        t0[c] = min_f(first, mhi);
        t1[c] = min_f(first + 1.0, mhi);
        i0[c] = round_i(col + t0[c] * st[m]);
        i1[c] = round_i(col + t1[c] * st[m]);
        z0[c] = round_i(col_z + t0[c] * sz[m]);
        z1[c] = round_i(col_z + t1[c] * sz[m]);
    }
    // Pass 2: the samples.
    for c in 0..n {
        s0[c] = pr.block.at(z0[c], i0[c]);
        s1[c] = pr.block.at(z1[c], i1[c]);
    }
    // Pass 3: the judgement.
    let (sv, pl, pd) = (pr.sv, pr.plane, pr.predict);
    let (mut fail, mut unsure) = (false, false);
    for c in 0..n {
        // Products of integer-valued floats and f32 values are exact, so
        // these terms are the same numbers the definition multiplies.
        let (pu, pw) = (u[c] * g[a], w[c] * g[b]);
        for (k, t, s) in [(0.0, t0[c], s0[c]), (1.0, t1[c], s1[c])] {
            let mut terms = [0.0f64; 3];
            (terms[m], terms[a], terms[b]) = (t * g[m], pu, pw);
            let p = terms[0] + terms[1] + terms[2];
            let (ap, err) = (p.abs(), (sv + p - s).abs());
            let mut real = count[c] > k;
            if let Some(ball) = &ball {
                let mut d = [0.0f64; 3];
                (d[m], d[a], d[b]) = (t, u[c], w[c]);
                real &= ball.inside(d);
            }
            let bad = real & (ap < pl.lo) & (err > pd.hi);
            let good = !real | (ap > pl.hi) | (err < pd.lo);
            fail |= bad;
            unsure |= !(bad | good);
        }
    }
    if fail {
        return false;
    }
    !unsure || columns_wide(pr, axes, inv, half, ball)
}

/// The columns along axis m (`axes` = [m, a, b]) one candidate at a time,
/// every integer of each column's interval through the exact predicate: for
/// wide slabs (plane_dist large enough for 2 or more candidates per column)
/// and to settle [`columns`]' unsure cases.
fn columns_wide(pr: &Probe, axes: [usize; 3], inv: f64, half: f64, ball: Option<Ball>) -> bool {
    let [m, a, b] = axes;
    let (g, ranges) = (pr.g, pr.site.ranges);
    let st = [1, pr.block.row, 0];
    let sz = [0, 0, 1];
    let (mlo, mhi) = ranges[m];
    for u in ranges[a].0..=ranges[a].1 {
        let pu = u as f64 * g[a];
        for w in ranges[b].0..=ranges[b].1 {
            let pw = w as f64 * g[b];
            let col = pr.site.base + u * st[a] + w * st[b];
            let col_z = u * sz[a] + w * sz[b];
            let tc = -(pu + pw) * inv;
            let first = (round_f(tc - half + 0.5) as i64).max(mlo);
            let last = (round_f(tc + half - 0.5) as i64).min(mhi);
            for t in first..=last {
                if let Some(ball) = &ball {
                    let mut d = [0.0f64; 3];
                    (d[m], d[a], d[b]) = (t as f64, u as f64, w as f64);
                    if !ball.inside(d) {
                        continue;
                    }
                }
                let mut terms = [0.0f64; 3];
                (terms[m], terms[a], terms[b]) = (t as f64 * g[m], pu, pw);
                let p = terms[0] + terms[1] + terms[2];
                if !pr.ok(p, pr.block.at(col_z + t * sz[m], col + t * st[m])) {
                    return false;
                }
            }
        }
    }
    true
}

/// ScalarTest by its definition: every on-grid offset of the subgrid (within
/// the ball, if the rule has one) goes through the predicate. The reference
/// the fast path is tested against.
#[cfg(test)]
pub(crate) fn scalar_test_brute(
    block: Block,
    site: Site,
    g: [f64; 3],
    n2: f64,
    rule: &ScalarRule,
) -> bool {
    let pr = Probe::new(block, site, g, n2, rule);
    let [rx, ry, rz] = site.ranges;
    let w = rule.metric.unwrap_or([1.0; 3]);
    let limit = rule.ball.map_or(f64::INFINITY, ball_limit);
    for dz in rz.0..=rz.1 {
        let z2 = (dz as f64 / w[2]).powi(2);
        for dy in ry.0..=ry.1 {
            let yz2 = z2 + (dy as f64 / w[1]).powi(2);
            for dx in rx.0..=rx.1 {
                if yz2 + (dx as f64 / w[0]).powi(2) > limit {
                    continue;
                }
                let p = dx as f64 * g[0] + dy as f64 * g[1] + dz as f64 * g[2];
                let idx = site.base + dx + dy * block.row;
                if !pr.ok(p, block.at(dz, idx)) {
                    return false;
                }
            }
        }
    }
    true
}
