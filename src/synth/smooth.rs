//! The smooth controls (no sharp feature): ball, ellipsoid, torus and blob —
//! their distances and their blurred indicators.
//!
//! * Ball: F in closed form, F(d) = Φ(α) + Φ(β) − 1 − (σ/d)(φ(α) − φ(β)),
//!   α = (R − d)/σ, β = (R + d)/σ, d the distance to the centre.
//! * Ellipsoid, torus, blob: lines along the solid's normal direction at q
//!   (the gradient of its implicit function), the mass of the 1-D Gaussian on
//!   each line exact (erf over the line's inside intervals: a quadratic for the
//!   ellipsoid, bracketing by sphere tracing then Illinois regula falsi to 1e-13
//!   for torus and blob), and a product Gauss–Hermite rule across the lines
//!   (8 × 8 nodes). The lines cross the surface almost at right angles inside
//!   the Gaussian's reach, so the line mass is smooth across them and the rule
//!   converges fast: < 2e-6 against the ball's closed form at R = 10σ and against
//!   brute-force references (tests).
//!
//! The blob is the star-shaped solid |q| ≤ r(q/|q|) with
//! r(u) = R₀·(1 + 0.15·(3u_z² − 1)/2 + 0.1·(u_x³ − 3u_x u_y²)), a zonal degree-2
//! and a sectoral degree-3 harmonic bump on a sphere: smooth everywhere,
//! 0.825 R₀ ≤ r ≤ 1.25 R₀.

use super::blur::{Rules, WINDOW};

// WINDOW bounds the ball's closed form; the line method uses REACH.
use super::erf::{phi, Phi, Phi_interval};
use super::geometry::{cross, dot, norm, scale, sub};

/// Reach of the smooth solids' blur, in σ: farther than this from the surface,
/// F is 0 or 1 to P(|Z₃| > 7) ≈ 1.3e-10 (Z₃ a 3-D standard normal), and the
/// lines are cut at ±7σ (Φ(−7) ≈ 1.3e-12).
const REACH: f64 = 7.0;

/// Amplitudes of the blob's two bumps (degree 2 zonal, degree 3 sectoral).
pub(crate) const BLOB_BUMPS: [f64; 2] = [0.15, 0.1];

/// Nodes and weights of an n-point Gauss–Hermite rule for E[f(Z)], Z ~ N(0, 1)
/// (Golub–Welsch: the eigenvalues of the Jacobi matrix of the Hermite polynomials).
#[derive(Clone, Debug)]
pub(crate) struct GaussHermite {
    /// Nodes, ascending.
    pub nodes: Vec<f64>,
    /// Weights, summing to 1.
    pub weights: Vec<f64>,
}

impl GaussHermite {
    /// The n-point rule (n ≥ 1).
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        let m = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| {
            if i + 1 == j || j + 1 == i {
                (i.max(j) as f64).sqrt()
            } else {
                0.0
            }
        });
        let e = m.symmetric_eigen();
        let mut pairs: Vec<(f64, f64)> = (0..n)
            .map(|i| (e.eigenvalues[i], e.eigenvectors[(0, i)].powi(2)))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = pairs.iter().map(|p| p.1).sum();
        GaussHermite {
            nodes: pairs.iter().map(|p| p.0).collect(),
            weights: pairs.iter().map(|p| p.1 / total).collect(),
        }
    }
}

/// The blurred ball of radius `r` at distance `d` from its centre: (F, dF/dd).
pub fn ball(d: f64, r: f64, s: f64) -> (f64, f64) {
    if s <= 0.0 {
        return (
            if d < r {
                1.0
            } else if d > r {
                0.0
            } else {
                0.5
            },
            0.0,
        );
    }
    let (a, b) = ((r - d) / s, (r + d) / s);
    if a < -WINDOW {
        return (0.0, 0.0);
    }
    if a > WINDOW {
        return (1.0, 0.0);
    }
    let delta = d / s;
    if delta < 1e-5 {
        // The even limit d → 0 (error O(δ²) < 1e-10).
        let a0 = r / s;
        return (2.0 * Phi(a0) - 1.0 - 2.0 * a0 * phi(a0), 0.0);
    }
    let (pa, pb) = (phi(a), phi(b));
    // Φ(α) + Φ(β) − 1 = Φ(α) − Φ(−β).
    let f = Phi_interval(-b, a) - (pa - pb) / delta;
    let df = (pb - pa) / s + (pa - pb) / (delta * d) - (a * pa + b * pb) / d;
    (f, df)
}

/// A smooth solid evaluated by lines (module notes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Smooth {
    /// Σ (q_i / radii_i)² ≤ 1.
    Ellipsoid { radii: [f64; 3] },
    /// (√(x² + y²) − major)² + z² ≤ minor².
    Torus { major: f64, minor: f64 },
    /// |q| ≤ r(q/|q|), see the module notes.
    Blob { radius: f64 },
}

/// The blob's radius function r(u) and its Euclidean gradient in u.
fn blob_radius(u: [f64; 3], r0: f64) -> (f64, [f64; 3]) {
    let [b2, b3] = BLOB_BUMPS;
    let [x, y, z] = u;
    let v = r0 * (1.0 + b2 * 0.5 * (3.0 * z * z - 1.0) + b3 * (x * x * x - 3.0 * x * y * y));
    let g = [
        r0 * b3 * (3.0 * x * x - 3.0 * y * y),
        r0 * b3 * (-6.0 * x * y),
        r0 * b2 * 3.0 * z,
    ];
    (v, g)
}

impl Smooth {
    /// The implicit function (negative inside) and its gradient. For the torus
    /// it is the exact signed distance; for the ellipsoid Σ(q_i/a_i)² − 1; for
    /// the blob |q| − r(q/|q|).
    pub fn implicit(&self, q: [f64; 3]) -> (f64, [f64; 3]) {
        match *self {
            Smooth::Ellipsoid { radii } => {
                let v = (0..3).map(|i| (q[i] / radii[i]).powi(2)).sum::<f64>() - 1.0;
                (v, [0, 1, 2].map(|i| 2.0 * q[i] / (radii[i] * radii[i])))
            }
            Smooth::Torus { major, minor } => {
                let rho = q[0].hypot(q[1]);
                let (wx, wz) = (rho - major, q[2]);
                let l = wx.hypot(wz);
                let (cx, cy) = if rho > 0.0 {
                    (q[0] / rho, q[1] / rho)
                } else {
                    (1.0, 0.0)
                };
                let g = if l > 0.0 {
                    [wx / l * cx, wx / l * cy, wz / l]
                } else {
                    [0.0, 0.0, 1.0]
                };
                (l - minor, g)
            }
            Smooth::Blob { radius } => {
                let rho = norm(q);
                if rho == 0.0 {
                    return (-blob_radius([0.0, 0.0, 1.0], radius).0, [0.0, 0.0, 1.0]);
                }
                let u = scale(q, 1.0 / rho);
                let (r, g) = blob_radius(u, radius);
                let gt = sub(g, scale(u, dot(g, u)));
                (rho - r, sub(u, scale(gt, 1.0 / rho)))
            }
        }
    }

    /// The implicit function's value only (the root finder's fast path).
    fn value(&self, q: [f64; 3]) -> f64 {
        match *self {
            Smooth::Torus { major, minor } => {
                let rho = (q[0] * q[0] + q[1] * q[1]).sqrt();
                ((rho - major) * (rho - major) + q[2] * q[2]).sqrt() - minor
            }
            Smooth::Blob { radius } => {
                let rho = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
                if rho == 0.0 {
                    return -radius;
                }
                let u = scale(q, 1.0 / rho);
                rho - blob_radius(u, radius).0
            }
            Smooth::Ellipsoid { .. } => self.implicit(q).0,
        }
    }

    /// The local bounding box (lo, hi).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let h = match *self {
            Smooth::Ellipsoid { radii } => radii,
            Smooth::Torus { major, minor } => [major + minor, major + minor, minor],
            Smooth::Blob { radius } => [1.25 * radius; 3],
        };
        (h.map(|v| -v), h)
    }

    /// 1 or 0 when q is certainly farther than `reach` inside or outside.
    fn early(&self, q: [f64; 3], reach: f64) -> Option<f64> {
        let bound = match *self {
            Smooth::Ellipsoid { radii } => {
                // (s − 1)·min radius bounds the distance for q on s·(surface).
                let s = (0..3)
                    .map(|i| (q[i] / radii[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                (s - 1.0) * radii[0].min(radii[1]).min(radii[2])
            }
            Smooth::Torus { .. } => self.implicit(q).0,
            Smooth::Blob { radius } => {
                // The ball of radius 0.825 R₀ is inside; beyond 0.45 R₀,
                // |∇f| ≤ √(1 + (0.47/0.45)²) < 1.6.
                let rho = norm(q);
                if rho < 0.6 * radius {
                    rho - 0.825 * radius
                } else {
                    self.implicit(q).0 / 1.6
                }
            }
        };
        if bound > reach {
            Some(0.0)
        } else if bound < -reach {
            Some(1.0)
        } else {
            None
        }
    }

    /// The inside intervals of the line p + t·d, t ∈ [−l, l] (d a unit vector).
    fn intervals(&self, p: [f64; 3], d: [f64; 3], l: f64, out: &mut Vec<(f64, f64)>) {
        out.clear();
        match *self {
            Smooth::Ellipsoid { radii } => {
                let w = radii.map(|a| 1.0 / (a * a));
                let a: f64 = (0..3).map(|i| d[i] * d[i] * w[i]).sum();
                let b: f64 = (0..3).map(|i| 2.0 * p[i] * d[i] * w[i]).sum();
                let c: f64 = (0..3).map(|i| p[i] * p[i] * w[i]).sum::<f64>() - 1.0;
                let disc = b * b - 4.0 * a * c;
                if disc <= 0.0 {
                    return;
                }
                let qq = -0.5 * (b + b.signum() * disc.sqrt());
                let (t1, t2) = if qq == 0.0 {
                    let r = (-c / a).sqrt();
                    (-r, r)
                } else {
                    let (x, y) = (qq / a, c / qq);
                    (x.min(y), x.max(y))
                };
                let (t1, t2) = (t1.max(-l), t2.min(l));
                if t1 < t2 {
                    out.push((t1, t2));
                }
            }
            Smooth::Torus { .. } | Smooth::Blob { .. } => {
                let lip = if matches!(self, Smooth::Torus { .. }) {
                    1.0
                } else {
                    1.6
                };
                let f = |t: f64| self.value([p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]);
                trace(f, lip, -l, l, 0.2 * l / REACH, out);
            }
        }
    }

    /// The local unit direction of the lines at q (the implicit function's gradient).
    fn direction(&self, q: [f64; 3]) -> [f64; 3] {
        let g = self.implicit(q).1;
        let n = norm(g);
        if n > 1e-300 {
            scale(g, 1.0 / n)
        } else {
            [0.0, 0.0, 1.0]
        }
    }

    /// The blurred indicator (F, local gradient) at q for σ = s (module notes).
    pub fn eval(&self, q: [f64; 3], s: f64, rules: &Rules, grad: bool) -> (f64, [f64; 3]) {
        if s <= 0.0 {
            let v = self.implicit(q).0;
            return (if v < 0.0 { 1.0 } else { 0.0 }, [0.0; 3]);
        }
        let l = REACH * s;
        if let Some(v) = self.early(q, l) {
            return (v, [0.0; 3]);
        }
        let d = self.direction(q);
        let t = if d[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = cross(d, t);
        let e1 = scale(e1, 1.0 / norm(e1));
        let e2 = cross(d, e1);
        let gh = &rules.hermite;
        let mut iv = Vec::with_capacity(4);
        let (mut f, mut g1, mut g2, mut gd) = (0.0, 0.0, 0.0, 0.0);
        for (&x, &wx) in gh.nodes.iter().zip(&gh.weights) {
            for (&y, &wy) in gh.nodes.iter().zip(&gh.weights) {
                let p = [0, 1, 2].map(|i| q[i] + s * (x * e1[i] + y * e2[i]));
                self.intervals(p, d, l, &mut iv);
                let (mut m, mut dm) = (0.0, 0.0);
                for &(a, b) in &iv {
                    let (a, b) = (a / s, b / s);
                    m += Phi_interval(a, b);
                    if grad {
                        dm += phi(a) - phi(b);
                    }
                }
                let w = wx * wy;
                f += w * m;
                if grad {
                    g1 += w * m * x / s;
                    g2 += w * m * y / s;
                    gd += w * dm / s;
                }
            }
        }
        let g = [0, 1, 2].map(|i| g1 * e1[i] + g2 * e2[i] + gd * d[i]);
        (f, g)
    }

    /// Signed distance to the surface: exact for the torus; for the ellipsoid by
    /// bisection on the Lagrange multiplier of the nearest point (to ~1e-12 of
    /// the size); for the blob by fixed-point projection (tangent-plane foot
    /// point, then radially back onto the surface) to 1e-12 where the nearest
    /// point is unique and near the radial one (|d| < R₀/4, tested), elsewhere
    /// the distance to the best surface point found (an upper bound).
    pub fn signed_distance(&self, q: [f64; 3]) -> f64 {
        match *self {
            Smooth::Torus { .. } => self.implicit(q).0,
            Smooth::Ellipsoid { radii } => ellipsoid_distance(q, radii),
            Smooth::Blob { radius } => {
                let f = self.implicit(q).0;
                let d = blob_distance(q, radius);
                if f < 0.0 {
                    -d
                } else {
                    d
                }
            }
        }
    }
}

/// Inside intervals of f < 0 on [lo, hi]: steps of |f|/lip (at least hmin),
/// each sign change refined by Illinois regula falsi.
fn trace(f: impl Fn(f64) -> f64, lip: f64, lo: f64, hi: f64, hmin: f64, out: &mut Vec<(f64, f64)>) {
    let mut t = lo;
    let mut ft = f(t);
    let mut start = if ft < 0.0 { Some(lo) } else { None };
    while t < hi {
        let t2 = (t + (ft.abs() / lip).max(hmin)).min(hi);
        let f2 = f(t2);
        if (f2 < 0.0) != (ft < 0.0) {
            let x = illinois(&f, t, t2, ft, f2);
            match start.take() {
                Some(a) => out.push((a, x)),
                None => start = Some(x),
            }
        }
        t = t2;
        ft = f2;
    }
    if let Some(a) = start {
        out.push((a, hi));
    }
}

/// The root of f in [a, b] (f(a), f(b) of opposite signs) by the Illinois method.
fn illinois(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, mut fa: f64, mut fb: f64) -> f64 {
    let mut side = 0;
    let mut last = f64::NAN;
    for _ in 0..60 {
        let c = (a * fb - b * fa) / (fb - fa);
        if !(c > a.min(b) && c < a.max(b)) || (b - a).abs() < 1e-13 {
            return 0.5 * (a + b);
        }
        let fc = f(c);
        if fc.abs() < 1e-14 || (c - last).abs() < 1e-13 {
            return c;
        }
        last = c;
        if (fc < 0.0) == (fb < 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (a + b)
}

/// Signed distance to the ellipsoid Σ(q_i/a_i)² ≤ 1: the nearest point is
/// x_i = a_i² y_i/(t + a_i²) (y = |q|) with t the largest root of
/// Σ(a_i y_i/(t + a_i²))² = 1, found by bisection in s = t + a_min².
pub(crate) fn ellipsoid_distance(q: [f64; 3], a: [f64; 3]) -> f64 {
    let y = q.map(f64::abs);
    let inside = (0..3).map(|i| (y[i] / a[i]).powi(2)).sum::<f64>() < 1.0;
    let k = (0..3).min_by(|&i, &j| a[i].total_cmp(&a[j])).unwrap_or(0);
    let ak2 = a[k] * a[k];
    let fs = |s: f64| {
        (0..3)
            .map(|i| (a[i] * y[i] / (s + a[i] * a[i] - ak2)).powi(2))
            .sum::<f64>()
            - 1.0
    };
    let off_plane = (0..3)
        .filter(|&i| i != k)
        .map(|i| (a[i] * y[i] / (a[i] * a[i] - ak2)).powi(2))
        .sum::<f64>()
        < 1.0;
    let x = if y[k] == 0.0 && off_plane {
        // The nearest point is off the plane y_k = 0 (inside, near it).
        let mut x = [0.0; 3];
        let mut sum = 0.0;
        for i in 0..3 {
            if i != k {
                x[i] = a[i] * a[i] * y[i] / (a[i] * a[i] - ak2);
                sum += (x[i] / a[i]).powi(2);
            }
        }
        x[k] = a[k] * (1.0 - sum).max(0.0).sqrt();
        x
    } else {
        let mut lo = 0.0;
        let mut hi = (0..3).map(|i| a[i] * y[i]).fold(0.0, f64::max) * 3f64.sqrt() + 1.0;
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if m <= lo || m >= hi {
                break;
            }
            if fs(m) > 0.0 {
                lo = m;
            } else {
                hi = m;
            }
        }
        let s = 0.5 * (lo + hi);
        [0, 1, 2].map(|i| a[i] * a[i] * y[i] / (s + a[i] * a[i] - ak2))
    };
    let d = norm(sub(x, y));
    if inside {
        -d
    } else {
        d
    }
}

/// Distance from q to the blob's surface by fixed-point projection (see
/// [`Smooth::signed_distance`]).
fn blob_distance(q: [f64; 3], r0: f64) -> f64 {
    let radial = |v: [f64; 3]| {
        let n = norm(v);
        let u = if n > 0.0 {
            scale(v, 1.0 / n)
        } else {
            [0.0, 0.0, 1.0]
        };
        scale(u, blob_radius(u, r0).0)
    };
    let blob = Smooth::Blob { radius: r0 };
    let mut x = radial(q);
    let mut best = norm(sub(q, x));
    for _ in 0..200 {
        let n = blob.direction(x);
        let foot = sub(q, scale(n, dot(sub(q, x), n)));
        let nx = radial(foot);
        let step = norm(sub(nx, x));
        x = nx;
        best = best.min(norm(sub(q, x)));
        if step < 1e-13 * r0 {
            break;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_rule_integrates_moments() {
        let gh = GaussHermite::new(12);
        let m = |k: i32| -> f64 {
            gh.nodes
                .iter()
                .zip(&gh.weights)
                .map(|(x, w)| w * x.powi(k))
                .sum()
        };
        assert!((m(0) - 1.0).abs() < 1e-14);
        assert!((m(2) - 1.0).abs() < 1e-13);
        assert!((m(4) - 3.0).abs() < 1e-12);
        assert!((m(6) - 15.0).abs() < 1e-10);
    }

    #[test]
    fn ball_formula_limits_and_derivative() {
        let (r, s) = (8.0, 0.8);
        let (f0, _) = ball(0.0, r, s);
        assert!((f0 - 1.0).abs() < 1e-12);
        let (fr, _) = ball(r, r, s);
        // On the surface of a ball the half level lies σ²/(2R) inside: F < 1/2.
        assert!(fr < 0.5 && fr > 0.45, "{fr}");
        for d in [1e-6, 0.3, 7.0, 8.0, 9.1] {
            let h = 1e-6;
            let fd =
                (ball(d + h, r, s).0 - ball((d - h).max(0.0), r, s).0) / (d + h - (d - h).max(0.0));
            let (_, df) = ball(d, r, s);
            assert!((fd - df).abs() < 1e-6, "d {d}: {fd} vs {df}");
        }
        // Continuity across the small-δ switch.
        let (a, _) = ball(0.99e-5 * s, 2.0, s);
        let (b, _) = ball(1.01e-5 * s, 2.0, s);
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }

    #[test]
    fn lines_reproduce_the_ball_closed_form() {
        // A torus-free check of the line method: an ellipsoid with equal radii is
        // the ball, whose blurred indicator is known in closed form.
        let rules = Rules::default();
        let s = 0.8;
        for r in [8.0, 20.0] {
            let e = Smooth::Ellipsoid { radii: [r; 3] };
            let mut worst: f64 = 0.0;
            for i in 0..40 {
                let d = r - 6.0 * s + 12.0 * s * i as f64 / 39.0;
                let dir = [0.48, -0.6, 0.64];
                let q = scale(dir, d);
                let (f, g) = e.eval(q, s, &rules, true);
                let (fe, dfe) = ball(d, r, s);
                worst = worst.max((f - fe).abs());
                let gr = dot(g, dir);
                assert!((gr - dfe).abs() < 1e-5, "r {r} d {d}: {gr} vs {dfe}");
            }
            assert!(worst < 2e-6, "r {r}: worst {worst:e}");
        }
    }

    #[test]
    fn ellipsoid_and_blob_distances() {
        let a = [5.0, 3.0, 2.0];
        assert!((ellipsoid_distance([7.0, 0.0, 0.0], a) - 2.0).abs() < 1e-12);
        assert!((ellipsoid_distance([0.0, 0.0, 0.0], a) + 2.0).abs() < 1e-12);
        assert!((ellipsoid_distance([0.0, 0.0, 2.5], a) - 0.5).abs() < 1e-12);
        // The nearest point's normal is along q − x: check by perturbing.
        for q in [[4.0, 2.0, 1.0], [1.0, 0.5, 0.2], [6.0, -3.0, 2.5]] {
            let d = ellipsoid_distance(q, a).abs();
            // Brute force over a dense parametrisation.
            let mut best = f64::INFINITY;
            for i in 0..=400 {
                for j in 0..800 {
                    let th = std::f64::consts::PI * i as f64 / 400.0;
                    let ph = 2.0 * std::f64::consts::PI * j as f64 / 800.0;
                    let x = [
                        a[0] * th.sin() * ph.cos(),
                        a[1] * th.sin() * ph.sin(),
                        a[2] * th.cos(),
                    ];
                    best = best.min(norm(sub(x, q)));
                }
            }
            assert!(d <= best + 1e-12 && best - d < 2e-3, "{q:?}: {d} vs {best}");
        }
        let b = Smooth::Blob { radius: 10.0 };
        for q in [
            [11.0, 1.0, 2.0],
            [8.0, -3.0, 1.0],
            [0.0, 0.0, 12.0],
            [-9.0, 2.0, -3.0],
        ] {
            let d = b.signed_distance(q).abs();
            let mut best = f64::INFINITY;
            for i in 0..=600 {
                for j in 0..1200 {
                    let th = std::f64::consts::PI * i as f64 / 600.0;
                    let ph = 2.0 * std::f64::consts::PI * j as f64 / 1200.0;
                    let u = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
                    best = best.min(norm(sub(scale(u, blob_radius(u, 10.0).0), q)));
                }
            }
            assert!(d <= best + 1e-9 && best - d < 2e-3, "{q:?}: {d} vs {best}");
        }
    }
}
