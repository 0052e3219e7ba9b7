//! The blurred indicator F = 1_solid ⊛ G_σ of each convex part, and its gradient.
//!
//! G_σ is the isotropic Gaussian point spread in world units. Because it is
//! isotropic it commutes with the rotation, so every part is evaluated in its own
//! local frame, and because G_σ is separable the box is a product of 1-D terms.
//!
//! * Box: exact, Π_d [Φ((hi_d − q_d)/σ) − Φ((lo_d − q_d)/σ)].
//! * Cylinder: the axial factor exactly (erf); the radial factor D(ρ) = (disc ⊛ 2-D
//!   Gaussian)(ρ) by 1-D Gauss–Legendre quadrature over the disc's chords (x = R cos θ,
//!   the chord's own Gaussian integral exact), tabulated once per volume at σ/64
//!   and interpolated by cubic Hermite (D and D′ at the nodes): |error| < 1e-9.
//! * Octahedron: the face planes decide. Farther than 6.5σ inside every plane: 1.
//!   Only one plane nearer: exactly Φ(s/σ) (the other seven halfspaces change F
//!   by < 7·Φ(−6.5) = 3e-10). Two planes (near an edge): the bivariate normal
//!   probability by 1-D quadrature (< 1e-15). Near the corners: exact erf along
//!   local z, 2-D Gauss–Legendre over (x, y) split at the kinks x = 0, y = 0 (the
//!   four quadrants, on each of which the z-extent r − |x| − |y| is linear),
//!   panels of 4σ × 10 nodes over q ± 6.5σ: |error| < 1e-9 (measured against
//!   16 nodes on panels of σ over ±9σ).
//!
//! * Convex polyhedra: the octahedron's method generalised, see [`super::convex`].
//! * Ball in closed form; ellipsoid, torus, blob by lines, see [`super::smooth`].
//!
//! Contributions farther than `WINDOW`·σ from a part are exactly 0 or 1 to within
//! Φ(−8) ≈ 6e-16; that is what lets the volume generator skip most voxels.

use super::convex::ConvexBlur;
use super::erf::{erf, phi, GaussLegendre, Phi, Phi_interval, FRAC_1_SQRT_2PI};
use super::geometry::Part;
use super::smooth::{ball, GaussHermite, Smooth};

/// The Gaussian's reach, in σ: beyond it a part's contribution is 0 or 1 to 6e-16.
pub(crate) const WINDOW: f64 = 8.0;

/// Panel width (in σ), nodes per panel and Gaussian window (in σ) of the
/// octahedron's 2-D quadrature.
const OCTA_PANEL: f64 = 4.0;
const OCTA_NODES: usize = 10;
const OCTA_WINDOW: f64 = 6.5;
/// A face plane farther than this (in σ) changes the octahedron's F by less than
/// Φ(−6.5) = 4e-11; only the planes nearer count in choosing the method.
const OCTA_REACH: f64 = 6.5;
/// Panel length (in σ, along the rim) of the disc's chord quadrature; 12 nodes per panel.
const DISC_PANEL: f64 = 2.0;
const DISC_NODES: usize = 12;
/// Disc table spacing, in σ.
const DISC_TABLE_STEP: f64 = 1.0 / 64.0;
/// Bivariate normal quadrature: standardised range ±BVN_RANGE, panels of BVN_PANEL.
const BVN_RANGE: f64 = 9.0;
const BVN_PANEL: f64 = 1.5;
const BVN_NODES: usize = 10;
/// Gauss–Hermite nodes per axis across the lines of the smooth solids.
const HERMITE_NODES: usize = 8;

/// The quadrature rules shared by every part of a volume.
#[derive(Clone, Debug)]
pub struct Rules {
    pub(crate) octa: GaussLegendre,
    pub(crate) octa_panel: f64,
    pub(crate) octa_window: f64,
    pub(crate) disc: GaussLegendre,
    pub(crate) bvn: GaussLegendre,
    /// Gauss–Hermite rule across the lines of the smooth solids.
    pub(crate) hermite: GaussHermite,
}

impl Default for Rules {
    fn default() -> Self {
        Rules {
            octa: GaussLegendre::new(OCTA_NODES),
            octa_panel: OCTA_PANEL,
            octa_window: OCTA_WINDOW,
            disc: GaussLegendre::new(DISC_NODES),
            bvn: GaussLegendre::new(BVN_NODES),
            hermite: GaussHermite::new(HERMITE_NODES),
        }
    }
}

impl Rules {
    /// A much finer 2-D rule than the production one (16 nodes on panels of σ
    /// over ±9σ): the reference the quadrature tests converge against.
    #[cfg(test)]
    pub(crate) fn fine_reference() -> Self {
        Rules {
            octa: GaussLegendre::new(16),
            octa_panel: 1.0,
            octa_window: 9.0,
            ..Rules::default()
        }
    }
}

/// ∫ₐᵇ f over panels no wider than `panel`, each by the rule `gl`.
pub(crate) fn composite(
    gl: &GaussLegendre,
    a: f64,
    b: f64,
    panel: f64,
    mut f: impl FnMut(f64, f64),
) {
    if b <= a {
        return;
    }
    let n = ((b - a) / panel).ceil().max(1.0) as usize;
    let w = (b - a) / n as f64;
    for p in 0..n {
        let mid = a + (p as f64 + 0.5) * w;
        for (x, wt) in gl.nodes.iter().zip(&gl.weights) {
            f(mid + 0.5 * w * x, 0.5 * w * wt);
        }
    }
}

/// The radial factor of a blurred cylinder: D(ρ), the mass of a 2-D Gaussian of
/// width σ centred at distance ρ from the centre of a disc of radius R.
#[derive(Clone, Debug)]
pub(crate) struct DiscProfile {
    radius: f64,
    sigma: f64,
    /// First table node (ρ) and spacing.
    rho0: f64,
    step: f64,
    /// (D, dD/dρ) at rho0 + i·step.
    table: Vec<[f64; 2]>,
}

impl DiscProfile {
    /// Tabulates D and D′ over ρ ∈ [R − 8σ, R + 8σ] (clipped at 0); σ = 0 needs no table.
    pub fn new(radius: f64, sigma: f64, rules: &Rules) -> Self {
        let mut p = DiscProfile {
            radius,
            sigma,
            rho0: 0.0,
            step: 1.0,
            table: Vec::new(),
        };
        if sigma > 0.0 {
            p.rho0 = (radius - WINDOW * sigma).max(0.0);
            let end = radius + WINDOW * sigma;
            p.step = DISC_TABLE_STEP * sigma;
            let n = ((end - p.rho0) / p.step).ceil() as usize + 1;
            p.table = (0..=n)
                .map(|i| {
                    let (d, dd) = p.direct(p.rho0 + i as f64 * p.step, rules);
                    [d, dd]
                })
                .collect();
        }
        p
    }

    /// (D(ρ), dD/dρ) by quadrature over the chords x = R cos θ of the disc:
    /// D = ∫ g_σ(x − ρ)·erf(√(R² − x²)/(σ√2)) dx, the chord's Gaussian exact.
    /// Accurate to ~1e-13.
    pub fn direct(&self, rho: f64, rules: &Rules) -> (f64, f64) {
        let (r, s) = (self.radius, self.sigma);
        if s <= 0.0 {
            let v = step(r - rho);
            return (v, 0.0);
        }
        let xlo = (rho - WINDOW * s).max(-r);
        let xhi = (rho + WINDOW * s).min(r);
        if xlo >= xhi {
            return (0.0, 0.0);
        }
        // Panels of at most 2σ of arc: the Gaussian in x and the chord's erf in
        // y = R sin θ both vary on the scale σ.
        let ta = (xhi / r).clamp(-1.0, 1.0).acos();
        let tb = (xlo / r).clamp(-1.0, 1.0).acos();
        let panel = (DISC_PANEL * s / r).min(std::f64::consts::PI / 8.0);
        let (mut d, mut dd) = (0.0, 0.0);
        let inv = 1.0 / (s * std::f64::consts::SQRT_2);
        composite(&rules.disc, ta, tb, panel, |th, wt| {
            let (sn, cs) = th.sin_cos();
            let t = r * cs - rho;
            let g = FRAC_1_SQRT_2PI / s * (-0.5 * t * t / (s * s)).exp();
            let v = wt * g * r * sn * erf(r * sn * inv);
            d += v;
            dd += v * t / (s * s);
        });
        (d, dd)
    }

    /// D(ρ) from the table (cubic Hermite), 1 inside, 0 outside its range.
    pub fn value(&self, rho: f64) -> f64 {
        if self.sigma <= 0.0 {
            return step(self.radius - rho);
        }
        let t = (rho - self.rho0) / self.step;
        if t < 0.0 {
            return 1.0;
        }
        let i = t.floor() as usize;
        if i + 1 >= self.table.len() {
            return 0.0;
        }
        let u = t - i as f64;
        let [d0, m0] = self.table[i];
        let [d1, m1] = self.table[i + 1];
        let h = self.step;
        let (u2, u3) = (u * u, u * u * u);
        (2.0 * u3 - 3.0 * u2 + 1.0) * d0
            + (u3 - 2.0 * u2 + u) * h * m0
            + (-2.0 * u3 + 3.0 * u2) * d1
            + (u3 - u2) * h * m1
    }
}

/// The unit step with the value 1/2 at 0: the σ → 0 limit of the blurred indicator.
fn step(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        0.0
    } else {
        0.5
    }
}

/// P(lo ≤ X ≤ hi) for X ~ N(q, σ²), and its derivative in q; the σ = 0 limit
/// (with 1/2 on the boundary) when σ is 0.
fn interval(q: f64, lo: f64, hi: f64, s: f64) -> (f64, f64) {
    if s <= 0.0 {
        return (step(q - lo) * step(hi - q), 0.0);
    }
    let (a, b) = ((lo - q) / s, (hi - q) / s);
    if a > WINDOW || b < -WINDOW {
        return (0.0, 0.0);
    }
    let v = if a < -WINDOW && b > WINDOW {
        1.0
    } else {
        Phi_interval(a, b)
    };
    (v, (phi(a) - phi(b)) / s)
}

/// A part with whatever it precomputes for blurring.
#[derive(Clone, Debug)]
pub(crate) enum Blurred {
    /// The box `lo ≤ q ≤ hi`.
    Box { lo: [f64; 3], hi: [f64; 3] },
    /// The cylinder z0 ≤ z ≤ z1 about (x, y) = `center`, of the radial profile `disc`.
    Cylinder {
        z0: f64,
        z1: f64,
        center: [f64; 2],
        disc: DiscProfile,
    },
    /// |x| + |y| + |z| ≤ r.
    Octahedron { r: f64 },
    /// A convex polyhedron.
    Convex(Box<ConvexBlur>),
    /// The ball |q| ≤ r.
    Sphere { r: f64 },
    /// An ellipsoid, torus or blob.
    Smooth(Smooth),
}

impl Blurred {
    /// Prepares a part for blurring with σ (world units).
    pub fn new(part: &Part, sigma: f64, rules: &Rules) -> Self {
        match *part {
            Part::Box { lo, hi } => Blurred::Box { lo, hi },
            Part::Cylinder {
                radius,
                z0,
                z1,
                center,
            } => Blurred::Cylinder {
                z0,
                z1,
                center,
                disc: DiscProfile::new(radius, sigma, rules),
            },
            Part::Octahedron { r } => Blurred::Octahedron { r },
            Part::Convex { ref planes, .. } => Blurred::Convex(Box::new(ConvexBlur::new(planes))),
            Part::Sphere { r } => Blurred::Sphere { r },
            Part::Smooth(s) => Blurred::Smooth(s),
        }
    }

    /// F at the local point q (the fast path the volume generator uses).
    pub fn value(&self, q: [f64; 3], s: f64, rules: &Rules) -> f64 {
        match self {
            Blurred::Box { lo, hi } => {
                let mut f = 1.0;
                for d in 0..3 {
                    f *= interval(q[d], lo[d], hi[d], s).0;
                    if f == 0.0 {
                        break;
                    }
                }
                f
            }
            Blurred::Cylinder {
                z0,
                z1,
                center,
                disc,
            } => {
                let fz = interval(q[2], *z0, *z1, s).0;
                if fz == 0.0 {
                    0.0
                } else {
                    fz * disc.value((q[0] - center[0]).hypot(q[1] - center[1]))
                }
            }
            Blurred::Octahedron { r } => octahedron(q, *r, s, rules, false).0,
            Blurred::Convex(c) => c.eval(q, s, rules, false).0,
            Blurred::Sphere { r } => ball(norm3(q), *r, s).0,
            Blurred::Smooth(m) => m.eval(q, s, rules, false).0,
        }
    }

    /// F and its gradient (local frame, per world unit) at the local point q, by the
    /// most accurate path (the disc by direct quadrature instead of its table).
    pub fn value_grad(&self, q: [f64; 3], s: f64, rules: &Rules) -> (f64, [f64; 3]) {
        match self {
            Blurred::Box { lo, hi } => {
                let t = [0, 1, 2].map(|d| interval(q[d], lo[d], hi[d], s));
                let f = t[0].0 * t[1].0 * t[2].0;
                let g = [
                    t[0].1 * t[1].0 * t[2].0,
                    t[0].0 * t[1].1 * t[2].0,
                    t[0].0 * t[1].0 * t[2].1,
                ];
                (f, g)
            }
            Blurred::Cylinder {
                z0,
                z1,
                center,
                disc,
            } => {
                let (fz, dz) = interval(q[2], *z0, *z1, s);
                let (x, y) = (q[0] - center[0], q[1] - center[1]);
                let rho = x.hypot(y);
                let (d, dd) = disc.direct(rho, rules);
                let (cx, cy) = if rho > 0.0 {
                    (x / rho, y / rho)
                } else {
                    (0.0, 0.0)
                };
                (fz * d, [fz * dd * cx, fz * dd * cy, d * dz])
            }
            Blurred::Octahedron { r } => octahedron(q, *r, s, rules, true),
            Blurred::Convex(c) => c.eval(q, s, rules, true),
            Blurred::Sphere { r } => {
                let d = norm3(q);
                let (f, df) = ball(d, *r, s);
                if d > 0.0 {
                    (f, q.map(|v| df * v / d))
                } else {
                    (f, [0.0; 3])
                }
            }
            Blurred::Smooth(m) => {
                // The line rule follows the normal at q, so differentiating it
                // term by term is not the derivative of the value (30 % off near
                // a torus's hole): the gradient is the central difference of the
                // value itself, step σ/1000 (error ~1e-6 of |∇F|).
                let f = m.eval(q, s, rules, false).0;
                let h = 1e-3 * s;
                let g = [0, 1, 2].map(|d| {
                    let (mut a, mut b) = (q, q);
                    a[d] += h;
                    b[d] -= h;
                    (m.eval(a, s, rules, false).0 - m.eval(b, s, rules, false).0) / (2.0 * h)
                });
                (f, g)
            }
        }
    }
}

/// The eight face planes of |x|+|y|+|z| ≤ r: unit outward normals ε/√3 and the
/// signed distance r/√3 − n·q of q inside each (negative outside).
fn octa_planes(q: [f64; 3], r: f64) -> [([f64; 3], f64); 8] {
    let k = 1.0 / 3f64.sqrt();
    std::array::from_fn(|i| {
        let e = [0, 1, 2].map(|b| if i >> b & 1 == 1 { -k } else { k });
        (e, r * k - (e[0] * q[0] + e[1] * q[1] + e[2] * q[2]))
    })
}

/// Blurred octahedron (value, local gradient), see the module notes for the cases.
fn octahedron(q: [f64; 3], r: f64, s: f64, rules: &Rules, grad: bool) -> (f64, [f64; 3]) {
    if s <= 0.0 {
        let m = q[0].abs() + q[1].abs() + q[2].abs();
        return (step(r - m), [0.0; 3]);
    }
    let planes = octa_planes(q, r);
    let w = OCTA_REACH * s;
    if planes.iter().any(|p| p.1 < -w) {
        return (0.0, [0.0; 3]);
    }
    let mut near = planes.iter().filter(|p| p.1 < w);
    match (near.next(), near.next(), near.next()) {
        (None, _, _) => (1.0, [0.0; 3]),
        (Some(&(n, d)), None, _) => {
            // One face: F = Φ(d/σ), ∇F = −φ(d/σ)/σ · n.
            let g = phi(d / s) / s;
            (Phi(d / s), [-g * n[0], -g * n[1], -g * n[2]])
        }
        (Some(&(n1, d1)), Some(&(n2, d2)), None) if dot3(n1, n2).abs() < 0.9 => {
            let rho = dot3(n1, n2);
            let (p, da, db) = bivariate_normal(d1 / s, d2 / s, rho, rules, grad);
            let g = [0, 1, 2].map(|i| -(da * n1[i] + db * n2[i]) / s);
            (p, g)
        }
        _ => octa_quadrature(q, r, s, rules, grad),
    }
}

fn norm3(a: [f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// P(Z₁ ≤ a, Z₂ ≤ b) for standard normals of correlation ρ (|ρ| < 1), and its
/// partial derivatives in a and b: ∫_{−∞}^{a} φ(z)·Φ((b − ρz)/√(1 − ρ²)) dz by
/// composite Gauss–Legendre over [−9, min(a, 9)] (error < 1e-15).
pub(crate) fn bivariate_normal(
    a: f64,
    b: f64,
    rho: f64,
    rules: &Rules,
    grad: bool,
) -> (f64, f64, f64) {
    let c = (1.0 - rho * rho).sqrt();
    let mut p = 0.0;
    composite(
        &rules.bvn,
        -BVN_RANGE,
        a.min(BVN_RANGE),
        BVN_PANEL,
        |z, wt| {
            p += wt * phi(z) * Phi((b - rho * z) / c);
        },
    );
    if !grad {
        return (p, 0.0, 0.0);
    }
    let da = phi(a) * Phi((b - rho * a) / c);
    let db = phi(b) * Phi((a - rho * b) / c);
    (p, da, db)
}

/// Blurred octahedron by 2-D quadrature: for X ~ N(q, σ²I),
/// F = ∫∫ g(x − q_x) g(y − q_y) [Φ((h − q_z)/σ) − Φ((−h − q_z)/σ)] dx dy with
/// h = r − |x| − |y|, over the four quadrants (split at the kinks x = 0, y = 0)
/// clipped to q ± 6.5σ, composite 10-point Gauss–Legendre on panels of 4σ.
fn octa_quadrature(q: [f64; 3], r: f64, s: f64, rules: &Rules, grad: bool) -> (f64, [f64; 3]) {
    let w = rules.octa_window * s;
    let panel = rules.octa_panel * s;
    let inv_s2 = 1.0 / (s * s);
    let pdf = |t: f64| FRAC_1_SQRT_2PI / s * (-0.5 * t * t * inv_s2).exp();
    let (mut f, mut g) = (0.0, [0.0; 3]);
    for sx in [-1.0, 1.0] {
        let (ulo, uhi) = ((sx * q[0] - w).max(0.0), (sx * q[0] + w).min(r));
        for sy in [-1.0, 1.0] {
            let (vlo, vwin) = ((sy * q[1] - w).max(0.0), sy * q[1] + w);
            composite(&rules.octa, ulo, uhi, panel, |u, wu| {
                let tx = sx * u - q[0];
                let gx = wu * pdf(tx);
                composite(&rules.octa, vlo, (r - u).min(vwin), panel, |v, wv| {
                    let ty = sy * v - q[1];
                    let wt = gx * wv * pdf(ty);
                    let h = r - u - v;
                    let (a, b) = ((-h - q[2]) / s, (h - q[2]) / s);
                    if a > WINDOW || b < -WINDOW {
                        return; // no mass along z
                    }
                    let deep = a < -WINDOW && b > WINDOW;
                    let zt = if deep { 1.0 } else { Phi_interval(a, b) };
                    f += wt * zt;
                    if grad {
                        g[0] += wt * zt * tx * inv_s2;
                        g[1] += wt * zt * ty * inv_s2;
                        g[2] += wt * (phi(a) - phi(b)) / s;
                    }
                });
            });
        }
    }
    (f, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_table_matches_direct_quadrature_and_a_polar_brute_force() {
        let rules = Rules::default();
        for (radius, sigma) in [(20.0, 0.8), (3.0, 1.0), (1.0, 2.0)] {
            let disc = DiscProfile::new(radius, sigma, &rules);
            let mut worst: f64 = 0.0;
            for i in 0..997 {
                let rho = (radius + 10.0 * sigma) * i as f64 / 997.0;
                worst = worst.max((disc.value(rho) - disc.direct(rho, &rules).0).abs());
            }
            assert!(worst < 1e-9, "R {radius} σ {sigma}: table error {worst:e}");
            for rho in [0.0, radius - sigma, radius, radius + 0.5 * sigma] {
                let brute = disc_polar_brute(radius, sigma, rho.max(0.0));
                let (d, _) = disc.direct(rho.max(0.0), &rules);
                assert!(
                    (d - brute).abs() < 1e-11,
                    "R {radius} ρ {rho}: {d} vs {brute}"
                );
            }
        }
    }

    /// D(ρ) by a polar grid over the disc: trapezoid in φ (periodic), Gauss–Legendre in r.
    fn disc_polar_brute(radius: f64, sigma: f64, rho: f64) -> f64 {
        let gl = GaussLegendre::new(16);
        let nphi = 2000;
        let mut sum = 0.0;
        composite(&gl, 0.0, radius, radius / 200.0, |r, wr| {
            let mut ring = 0.0;
            for k in 0..nphi {
                let a = 2.0 * std::f64::consts::PI * k as f64 / nphi as f64;
                let d2 = r * r + rho * rho - 2.0 * r * rho * a.cos();
                ring += (-0.5 * d2 / (sigma * sigma)).exp();
            }
            sum += wr * r * ring * 2.0 * std::f64::consts::PI / nphi as f64;
        });
        sum / (2.0 * std::f64::consts::PI * sigma * sigma)
    }

    #[test]
    fn disc_derivative_matches_finite_differences() {
        let rules = Rules::default();
        let disc = DiscProfile::new(10.0, 0.8, &rules);
        for rho in [8.0, 9.5, 10.0, 10.7] {
            let h = 1e-5;
            let fd = (disc.direct(rho + h, &rules).0 - disc.direct(rho - h, &rules).0) / (2.0 * h);
            let (_, dd) = disc.direct(rho, &rules);
            assert!((fd - dd).abs() < 1e-7, "ρ {rho}: {fd} vs {dd}");
        }
    }

    #[test]
    fn bivariate_normal_known_values() {
        let rules = Rules::default();
        // ρ = 0: the product; (0, 0, ρ): 1/4 + asin(ρ)/(2π).
        let (p, _, _) = bivariate_normal(0.3, -0.7, 0.0, &rules, false);
        assert!((p - Phi(0.3) * Phi(-0.7)).abs() < 1e-15);
        for rho in [1.0 / 3.0, -1.0 / 3.0, 0.8] {
            let (p, _, _) = bivariate_normal(0.0, 0.0, rho, &rules, false);
            let exact = 0.25 + rho.asin() / (2.0 * std::f64::consts::PI);
            assert!((p - exact).abs() < 1e-14, "ρ {rho}: {p} vs {exact}");
        }
        let (p, _, _) = bivariate_normal(20.0, 1.1, 0.5, &rules, false);
        assert!((p - Phi(1.1)).abs() < 1e-15);
    }

    #[test]
    fn octahedron_paths_agree_where_they_meet() {
        // Near an edge (two planes in range) the bivariate path and the 2-D
        // quadrature must give the same value and gradient.
        let rules = Rules::default();
        let (r, s) = (10.0, 0.8);
        for q in [
            [5.0, 5.0, 0.3],
            [4.6, 5.2, -0.5],
            [5.5, 5.1, 0.0],
            [5.0, 4.0, 1.5],
        ] {
            let (f1, g1) = octahedron(q, r, s, &rules, true);
            let (f2, g2) = octa_quadrature(q, r, s, &rules, true);
            assert!((f1 - f2).abs() < 2e-9, "{q:?}: {f1} vs {f2}");
            for i in 0..3 {
                assert!((g1[i] - g2[i]).abs() < 1e-8, "{q:?}: {g1:?} vs {g2:?}");
            }
        }
    }

    #[test]
    fn octahedron_quadrature_converges() {
        // The production rule against a much finer one (16 nodes on panels of σ
        // over ±9σ) near a corner, where the 2-D quadrature is used.
        let rules = Rules::default();
        let fine = Rules::fine_reference();
        let mut worst: f64 = 0.0;
        for i in 0..100 {
            let t = i as f64 / 100.0;
            let q = [8.0 + 4.0 * t, 2.0 * (t * 7.0).sin(), 1.5 * (t * 13.0).cos()];
            let (f1, g1) = octahedron(q, 10.0, 0.8, &rules, true);
            let (f2, g2) = octa_quadrature(q, 10.0, 0.8, &fine, true);
            worst = worst.max((f1 - f2).abs());
            for k in 0..3 {
                assert!((g1[k] - g2[k]).abs() < 1e-8, "{q:?}: {g1:?} vs {g2:?}");
            }
        }
        assert!(worst < 2e-9, "worst {worst:e}");
    }
}
