//! General convex polyhedra `n_i · q ≤ h_i` (outward unit normals n_i): their
//! vertices, sharp features and exact distance, and the blurred indicator.
//!
//! Blur, by the number of face planes within reach (6.5σ) of the point, as for
//! the octahedron: none: 0 or 1; one: Φ(d/σ) exactly; two (|n₁·n₂| < 0.9): the
//! bivariate normal with correlation n₁·n₂; otherwise exact erf along local z
//! and 2-D Gauss–Legendre over (x, y), the outer integral over x split at every
//! x where the projected edge arrangement has a vertex (projected polyhedron
//! vertices and crossings of projected edges), the inner over y split where the
//! line x = const crosses a projected edge. Between the splits the integrand is
//! analytic (jumps on the projections of faces parallel to z and kinks on the
//! projections of the other edges sit exactly on split points), so panels of 4σ
//! with 10 nodes over q ± 6.5σ give |error| < 1e-9 (tested against 16 nodes on
//! panels of σ over ±9σ).

use super::blur::{bivariate_normal, composite, Rules, WINDOW};
use super::erf::{phi, Phi, Phi_interval, FRAC_1_SQRT_2PI};
use super::geometry::{add, cross, dot, norm, scale, sub};

/// A face plane: outward unit normal and offset, n · q ≤ h inside.
pub(crate) type Plane = ([f64; 3], f64);

/// A vertex of a convex polyhedron and the planes through it.
#[derive(Clone, Debug)]
pub struct Vertex {
    /// Local position.
    pub p: [f64; 3],
    /// Indices of the planes through it.
    pub planes: Vec<usize>,
}

/// Tolerance (relative to the polyhedron's size) for "on a plane".
const ON_PLANE: f64 = 1e-9;

/// The vertices of ∩ {n_i · q ≤ h_i} (bounded), deduplicated.
pub fn vertices(planes: &[Plane]) -> Vec<Vertex> {
    let size = planes.iter().map(|p| p.1.abs()).fold(1e-300, f64::max);
    let tol = ON_PLANE * size;
    let mut out: Vec<Vertex> = Vec::new();
    let n = planes.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let (a, b, c) = (planes[i].0, planes[j].0, planes[k].0);
                let bc = cross(b, c);
                let det = dot(a, bc);
                if det.abs() < 1e-12 {
                    continue;
                }
                // Cramer: p = (h_a (b×c) + h_b (c×a) + h_c (a×b)) / det.
                let p = scale(
                    add(
                        add(scale(bc, planes[i].1), scale(cross(c, a), planes[j].1)),
                        scale(cross(a, b), planes[k].1),
                    ),
                    1.0 / det,
                );
                if planes.iter().any(|&(nm, h)| dot(nm, p) > h + tol) {
                    continue;
                }
                if out.iter().any(|v| norm(sub(v.p, p)) < tol) {
                    continue;
                }
                let on: Vec<usize> = (0..n)
                    .filter(|&m| (dot(planes[m].0, p) - planes[m].1).abs() < tol)
                    .collect();
                out.push(Vertex { p, planes: on });
            }
        }
    }
    out
}

/// The edges as (vertex index, vertex index, plane, plane).
pub fn edges(planes: &[Plane], verts: &[Vertex]) -> Vec<(usize, usize, usize, usize)> {
    let mut out = Vec::new();
    for i in 0..planes.len() {
        for j in i + 1..planes.len() {
            let dir = cross(planes[i].0, planes[j].0);
            if norm(dir) < 1e-12 {
                continue;
            }
            let on: Vec<usize> = (0..verts.len())
                .filter(|&v| verts[v].planes.contains(&i) && verts[v].planes.contains(&j))
                .collect();
            if on.len() < 2 {
                continue;
            }
            let key = |v: &usize| dot(verts[*v].p, dir);
            let lo = *on
                .iter()
                .min_by(|a, b| key(a).total_cmp(&key(b)))
                .unwrap_or(&on[0]);
            let hi = *on
                .iter()
                .max_by(|a, b| key(a).total_cmp(&key(b)))
                .unwrap_or(&on[0]);
            if lo != hi {
                out.push((lo, hi, i, j));
            }
        }
    }
    out
}

/// Each face as its vertices in order around its normal (a convex polygon).
pub fn faces(planes: &[Plane], verts: &[Vertex]) -> Vec<Vec<[f64; 3]>> {
    (0..planes.len())
        .filter_map(|i| {
            let n = planes[i].0;
            let mut pts: Vec<[f64; 3]> = verts
                .iter()
                .filter(|v| v.planes.contains(&i))
                .map(|v| v.p)
                .collect();
            if pts.len() < 3 {
                return None;
            }
            let c = scale(
                pts.iter().fold([0.0; 3], |s, p| add(s, *p)),
                1.0 / pts.len() as f64,
            );
            let t = if n[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            let e1 = cross(n, t);
            let e1 = scale(e1, 1.0 / norm(e1));
            let e2 = cross(n, e1);
            let ang = |p: &[f64; 3]| {
                let d = sub(*p, c);
                dot(d, e2).atan2(dot(d, e1))
            };
            pts.sort_by(|a, b| ang(a).total_cmp(&ang(b)));
            Some(pts)
        })
        .collect()
}

/// Exact signed distance to the convex polyhedron with these planes and faces:
/// inside, minus the distance to the nearest face plane; outside, the distance
/// to the nearest face polygon.
pub fn signed_distance(q: [f64; 3], planes: &[Plane], faces: &[Vec<[f64; 3]>]) -> f64 {
    let inner = planes
        .iter()
        .map(|&(n, h)| h - dot(n, q))
        .fold(f64::INFINITY, f64::min);
    if inner >= 0.0 {
        return -inner;
    }
    let mut best = f64::INFINITY;
    for f in faces {
        for k in 1..f.len() - 1 {
            best = best.min(super::geometry::dist_point_triangle(
                q,
                [f[0], f[k], f[k + 1]],
            ));
        }
    }
    best
}

/// A convex polyhedron prepared for blurring: its planes, the projections of its
/// edges onto (x, y) and the x of every vertex of that arrangement.
#[derive(Clone, Debug)]
pub(crate) struct ConvexBlur {
    planes: Vec<Plane>,
    /// Projected edges with x0 < x1 (edges parallel to z project to points and
    /// are left out; their x is among the events).
    edges2d: Vec<[[f64; 2]; 2]>,
    /// Edges with x0 == x1 (in a plane x = const): only their x matters.
    events: Vec<f64>,
}

impl ConvexBlur {
    /// Precomputes the projected arrangement.
    pub fn new(planes: &[Plane]) -> Self {
        let verts = vertices(planes);
        let mut events: Vec<f64> = verts.iter().map(|v| v.p[0]).collect();
        let mut edges2d = Vec::new();
        for (a, b, _, _) in edges(planes, &verts) {
            let (p, q) = (verts[a].p, verts[b].p);
            let (p, q) = if p[0] <= q[0] { (p, q) } else { (q, p) };
            if q[0] - p[0] > 1e-12 {
                edges2d.push([[p[0], p[1]], [q[0], q[1]]]);
            }
        }
        for i in 0..edges2d.len() {
            for j in i + 1..edges2d.len() {
                if let Some(x) = crossing_x(edges2d[i], edges2d[j]) {
                    events.push(x);
                }
            }
        }
        events.sort_by(f64::total_cmp);
        events.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        ConvexBlur {
            planes: planes.to_vec(),
            edges2d,
            events,
        }
    }

    /// F and (with `grad`) its local gradient at q for σ = s.
    pub fn eval(&self, q: [f64; 3], s: f64, rules: &Rules, grad: bool) -> (f64, [f64; 3]) {
        if s <= 0.0 {
            let inside = self.planes.iter().all(|&(n, h)| dot(n, q) <= h);
            return (if inside { 1.0 } else { 0.0 }, [0.0; 3]);
        }
        let w = rules.octa_window * s;
        let mut near: [Option<Plane>; 2] = [None; 2];
        let mut count = 0;
        for &(n, h) in &self.planes {
            let d = h - dot(n, q);
            if d < -w {
                return (0.0, [0.0; 3]);
            }
            if d < w {
                if count < 2 {
                    near[count] = Some((n, d));
                }
                count += 1;
            }
        }
        match (count, near) {
            (0, _) => (1.0, [0.0; 3]),
            (1, [Some((n, d)), _]) => {
                let g = phi(d / s) / s;
                (Phi(d / s), [-g * n[0], -g * n[1], -g * n[2]])
            }
            (2, [Some((n1, d1)), Some((n2, d2))]) if dot(n1, n2).abs() < 0.9 => {
                let rho = dot(n1, n2);
                let (p, da, db) = bivariate_normal(d1 / s, d2 / s, rho, rules, grad);
                (p, [0, 1, 2].map(|i| -(da * n1[i] + db * n2[i]) / s))
            }
            _ => self.quadrature(q, s, rules, grad),
        }
    }

    /// The 2-D quadrature path (module notes), public to the tests.
    pub fn quadrature(&self, q: [f64; 3], s: f64, rules: &Rules, grad: bool) -> (f64, [f64; 3]) {
        let w = rules.octa_window * s;
        let panel = rules.octa_panel * s;
        let inv_s2 = 1.0 / (s * s);
        let pdf = |t: f64| FRAC_1_SQRT_2PI / s * (-0.5 * t * t * inv_s2).exp();
        let (xlo, xhi) = (q[0] - w, q[0] + w);
        let mut xb = vec![xlo];
        xb.extend(self.events.iter().copied().filter(|&x| x > xlo && x < xhi));
        xb.push(xhi);
        let mut yb: Vec<f64> = Vec::with_capacity(self.edges2d.len() + 2);
        let (mut f, mut g) = (0.0, [0.0; 3]);
        for seg in xb.windows(2) {
            composite(&rules.octa, seg[0], seg[1], panel, |x, wx| {
                let tx = x - q[0];
                let gx = wx * pdf(tx);
                let (ylo, yhi) = (q[1] - w, q[1] + w);
                yb.clear();
                yb.push(ylo);
                for e in &self.edges2d {
                    if x > e[0][0] && x < e[1][0] {
                        let u = (x - e[0][0]) / (e[1][0] - e[0][0]);
                        let y = e[0][1] + u * (e[1][1] - e[0][1]);
                        if y > ylo && y < yhi {
                            yb.push(y);
                        }
                    }
                }
                yb.push(yhi);
                yb.sort_by(f64::total_cmp);
                for k in 0..yb.len() - 1 {
                    composite(&rules.octa, yb[k], yb[k + 1], panel, |y, wy| {
                        let Some((t0, t1)) = self.chord(x, y) else {
                            return;
                        };
                        let (a, b) = ((t0 - q[2]) / s, (t1 - q[2]) / s);
                        if a > WINDOW || b < -WINDOW {
                            return;
                        }
                        let ty = y - q[1];
                        let wt = gx * wy * pdf(ty);
                        let zt = if a < -WINDOW && b > WINDOW {
                            1.0
                        } else {
                            Phi_interval(a.max(-40.0), b.min(40.0))
                        };
                        f += wt * zt;
                        if grad {
                            g[0] += wt * zt * tx * inv_s2;
                            g[1] += wt * zt * ty * inv_s2;
                            g[2] += wt * (phi(a.max(-40.0)) - phi(b.min(40.0))) / s;
                        }
                    });
                }
            });
        }
        (f, g)
    }

    /// The z-interval of the polyhedron on the line (x, y, ·), if any.
    fn chord(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for &(n, h) in &self.planes {
            let c = h - n[0] * x - n[1] * y;
            if n[2] > 1e-12 {
                t1 = t1.min(c / n[2]);
            } else if n[2] < -1e-12 {
                t0 = t0.max(c / n[2]);
            } else if c < 0.0 {
                return None;
            }
        }
        (t0 < t1).then_some((t0, t1))
    }
}

/// The x where two projected segments (each with x0 < x1) cross, if they do
/// properly (not at a shared end, not parallel).
fn crossing_x(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> Option<f64> {
    let (p, r) = (a[0], [a[1][0] - a[0][0], a[1][1] - a[0][1]]);
    let (q, s) = (b[0], [b[1][0] - b[0][0], b[1][1] - b[0][1]]);
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-12 * (r[0].hypot(r[1]) * s[0].hypot(s[1])) {
        return None;
    }
    let qp = [q[0] - p[0], q[1] - p[1]];
    let t = (qp[0] * s[1] - qp[1] * s[0]) / den;
    let u = (qp[0] * r[1] - qp[1] * r[0]) / den;
    let eps = 1e-12;
    (t > eps && t < 1.0 - eps && u > eps && u < 1.0 - eps).then(|| p[0] + t * r[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(h: f64) -> Vec<Plane> {
        let mut v = Vec::new();
        for d in 0..3 {
            for sgn in [-1.0, 1.0] {
                let mut n = [0.0; 3];
                n[d] = sgn;
                v.push((n, h));
            }
        }
        v
    }

    fn tetra(s: f64) -> Vec<Plane> {
        let k = 1.0 / 3f64.sqrt();
        [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ]
        .map(|v: [f64; 3]| (v.map(|c| -c * k), s * k))
        .to_vec()
    }

    #[test]
    fn cube_and_tetrahedron_features() {
        let p = cube(2.0);
        let v = vertices(&p);
        assert_eq!(v.len(), 8);
        assert_eq!(edges(&p, &v).len(), 12);
        let t = tetra(1.0);
        let v = vertices(&t);
        assert_eq!(v.len(), 4);
        let e = edges(&t, &v);
        assert_eq!(e.len(), 6);
        for (a, b, _, _) in e {
            assert!((norm(sub(v[a].p, v[b].p)) - 8f64.sqrt()).abs() < 1e-12);
        }
        let f = faces(&t, &v);
        assert!((signed_distance([0.0; 3], &t, &f) + 1.0 / 3f64.sqrt()).abs() < 1e-12);
        // Beyond a vertex: the distance to it.
        let d = signed_distance([2.0, 2.0, 2.0], &t, &f);
        assert!((d - 3f64.sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn cube_quadrature_is_the_erf_product() {
        let rules = Rules::default();
        let b = ConvexBlur::new(&cube(3.0));
        let s = 0.8;
        for q in [
            [2.5, 2.9, 3.2],
            [3.0, 3.0, 3.0],
            [-2.0, 3.5, -2.7],
            [1.0, 2.2, 0.4],
        ] {
            let exact: f64 = q
                .iter()
                .map(|&x| Phi_interval((-3.0 - x) / s, (3.0 - x) / s))
                .product();
            let (f, _) = b.quadrature(q, s, &rules, false);
            assert!((f - exact).abs() < 1e-9, "{q:?}: {f} vs {exact}");
            let (f2, _) = b.eval(q, s, &rules, false);
            assert!((f2 - exact).abs() < 1e-9, "{q:?}: {f2} vs {exact}");
        }
    }

    #[test]
    fn tetrahedron_quadrature_converges_and_paths_agree() {
        let rules = Rules::default();
        let fine = Rules::fine_reference();
        let b = ConvexBlur::new(&tetra(10.0));
        let mut worst: f64 = 0.0;
        for i in 0..60 {
            let t = i as f64 / 60.0;
            let q = [
                8.0 + 3.0 * t,
                8.5 + 2.0 * (t * 7.0).sin(),
                9.0 + 1.5 * (t * 13.0).cos(),
            ];
            let (f1, g1) = b.eval(q, 0.8, &rules, true);
            let (f2, g2) = b.quadrature(q, 0.8, &fine, true);
            worst = worst.max((f1 - f2).abs());
            for k in 0..3 {
                assert!((g1[k] - g2[k]).abs() < 1e-7, "{q:?}: {g1:?} vs {g2:?}");
            }
        }
        assert!(worst < 1e-8, "worst {worst:e}");
        // Near an edge (two planes): bivariate normal against the quadrature.
        for q in [[10.0, 0.3, -0.2], [9.6, -0.5, 0.4]] {
            let (f1, _) = b.eval(q, 0.8, &rules, false);
            let (f2, _) = b.quadrature(q, 0.8, &fine, false);
            assert!((f1 - f2).abs() < 2e-9, "{q:?}: {f1} vs {f2}");
        }
    }
}
