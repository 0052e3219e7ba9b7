//! The blurred density against brute-force convolutions, the 1/2-level on faces,
//! and the analytic gradient against finite differences and face normals.
//!
//! The brute-force reference works in world coordinates and knows nothing of the
//! shapes' blur formulas: along each line of a world direction d (chosen far
//! from parallel to any flat face) it finds where the line is inside the solid
//! by sphere tracing the exact signed distance, integrates the 1-D Gaussian over
//! those intervals exactly, and integrates over the lines' 2-D offsets with an
//! adaptive composite Gauss–Legendre rule that refines where lines graze edges.

use crease::synth::{Shape, SynthSpec, SynthVolume};

const SIGMA: f64 = 0.8;

fn phi_cdf(x: f64) -> f64 {
    0.5 * crease::synth::erfc(-x / std::f64::consts::SQRT_2)
}

/// Where the world line p + t·d, t ∈ [−L, L], is inside the solid: crossings
/// by sphere tracing the exact signed distance, refined by bisection.
fn inside_intervals(spec: &SynthSpec, p: [f64; 3], d: [f64; 3], l: f64) -> Vec<(f64, f64)> {
    let sd = |t: f64| spec.signed_distance([p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]);
    let mut out = Vec::new();
    let mut t = -l;
    let mut inside = sd(t) < 0.0;
    let mut start = t;
    while t < l {
        let d1 = sd(t);
        if d1.abs() > 1e-6 {
            t += d1.abs();
            continue;
        }
        let t2 = t + 2e-6;
        let d2 = sd(t2);
        if (d2 < 0.0) != inside {
            // Near the surface the signed distance is linear along the line.
            let x = t + (t2 - t) * d1 / (d1 - d2);
            if inside {
                out.push((start, x));
            } else {
                start = x;
            }
            inside = !inside;
        }
        t = t2;
    }
    if inside {
        out.push((start, l));
    }
    out
}

/// Gauss–Legendre nodes on [−1, 1] (4 points).
const GL4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// The brute-force reference: (F, ∇F) at p for σ (world units), integrating
/// exactly along the lines p + u·e1 + v·e2 + t·d.
struct Brute<'a> {
    spec: &'a SynthSpec,
    p: [f64; 3],
    sigma: f64,
    /// Line direction and the two offset directions (orthonormal, world).
    d: [f64; 3],
    e1: [f64; 3],
    e2: [f64; 3],
}

/// Outward normals (local) of the planar faces of each shape.
fn plane_normals(shape: Shape) -> Vec<[f64; 3]> {
    let k = 1.0 / 3f64.sqrt();
    match shape {
        Shape::Box | Shape::Block => vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        Shape::Cylinder | Shape::Flange => vec![[0.0, 0.0, 1.0]],
        Shape::Octahedron => vec![[k, k, k], [k, k, -k], [k, -k, k], [k, -k, -k]],
        Shape::Prism => (0..3)
            .map(|i| {
                let t = std::f64::consts::PI * (2.0 * i as f64 + 1.0) / 6.0;
                [t.cos(), t.sin(), 0.0]
            })
            .chain([[0.0, 0.0, 1.0]])
            .collect(),
        Shape::Rhombus => {
            let (s, c) = 30f64.to_radians().sin_cos();
            vec![[s, c, 0.0], [s, -c, 0.0], [0.0, 0.0, 1.0]]
        }
        Shape::Tetrahedron => vec![[k, k, k], [k, -k, -k], [-k, k, -k], [-k, -k, k]],
        _ => vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// The line direction (of 400 spread over the sphere) farthest from parallel to
/// every planar face: lines grazing a face make the line mass jump steeply.
fn line_frame(spec: &SynthSpec) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let f = spec.geometry().frame;
    let normals: Vec<[f64; 3]> = plane_normals(spec.shape)
        .into_iter()
        .map(|n| f.vec_to_world(n))
        .collect();
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut best = ([1.0, 0.0, 0.0], -1.0);
    for i in 0..400 {
        let z = 1.0 - (i as f64 + 0.5) / 400.0;
        let r = (1.0 - z * z).sqrt();
        let a = i as f64 * 2.399_963_229_728_653;
        let d = [r * a.cos(), r * a.sin(), z];
        let m = normals
            .iter()
            .map(|n| dot(*n, d).abs())
            .fold(f64::INFINITY, f64::min);
        if m > best.1 {
            best = (d, m);
        }
    }
    let d = best.0;
    let t = if d[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let e1 = cross(d, t);
    let n1 = dot(e1, e1).sqrt();
    let e1 = e1.map(|v| v / n1);
    (d, e1, cross(d, e1))
}

impl Brute<'_> {
    fn g1(&self, t: f64) -> f64 {
        let s = self.sigma;
        (-0.5 * t * t / (s * s)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())
    }

    /// Mass of the 1-D Gaussian inside the solid along the line at offset (u, v),
    /// and its derivative in p along d.
    fn line(&self, u: f64, v: f64) -> (f64, f64) {
        let l = 8.0 * self.sigma;
        let q = [0, 1, 2].map(|i| self.p[i] + u * self.e1[i] + v * self.e2[i]);
        let (mut m, mut dm) = (0.0, 0.0);
        for (a, b) in inside_intervals(self.spec, q, self.d, l) {
            m += phi_cdf(b / self.sigma) - phi_cdf(a / self.sigma);
            dm += self.g1(a) - self.g1(b);
        }
        (m, dm)
    }

    /// 4×4 Gauss–Legendre over one (u, v) cell: (F, ∂F along d, e1, e2) contributions.
    fn cell(&self, y0: f64, z0: f64, h: f64) -> [f64; 4] {
        let s2 = self.sigma * self.sigma;
        let mut acc = [0.0; 4];
        for (ny, wy) in GL4 {
            let y = y0 + 0.5 * h * (1.0 + ny);
            for (nz, wz) in GL4 {
                let z = z0 + 0.5 * h * (1.0 + nz);
                let wt = 0.25 * h * h * wy * wz * self.g1(y) * self.g1(z);
                let (m, dm) = self.line(y, z);
                acc[0] += wt * m;
                acc[1] += wt * dm;
                acc[2] += wt * m * y / s2;
                acc[3] += wt * m * z / s2;
            }
        }
        acc
    }

    /// Adaptive: split a cell in four until the children agree with it, which
    /// concentrates the work on the kinks (where lines graze edges).
    fn adapt(&self, y0: f64, z0: f64, h: f64, whole: [f64; 4], depth: u32) -> [f64; 4] {
        let hh = 0.5 * h;
        let kids = [(y0, z0), (y0 + hh, z0), (y0, z0 + hh), (y0 + hh, z0 + hh)]
            .map(|(y, z)| self.cell(y, z, hh));
        let sum = [0, 1, 2, 3].map(|i| kids.iter().map(|k| k[i]).sum::<f64>());
        if (sum[0] - whole[0]).abs() < TOL || depth >= MAX_DEPTH {
            return sum;
        }
        let mut out = [0.0; 4];
        for (k, (y, z)) in
            kids.iter()
                .zip([(y0, z0), (y0 + hh, z0), (y0, z0 + hh), (y0 + hh, z0 + hh)])
        {
            let r = self.adapt(y, z, hh, *k, depth + 1);
            (0..4).for_each(|i| out[i] += r[i]);
        }
        out
    }

    fn run(&self) -> (f64, [f64; 3]) {
        let l = 8.0 * self.sigma;
        let n = 32;
        let h = 2.0 * l / n as f64;
        let mut out = [0.0; 4];
        for iy in 0..n {
            for iz in 0..n {
                let (y0, z0) = (-l + iy as f64 * h, -l + iz as f64 * h);
                let r = self.adapt(y0, z0, h, self.cell(y0, z0, h), 0);
                (0..4).for_each(|i| out[i] += r[i]);
            }
        }
        let g = [0, 1, 2].map(|i| out[1] * self.d[i] + out[2] * self.e1[i] + out[3] * self.e2[i]);
        (out[0], g)
    }
}

const TOL: f64 = 1e-9;
const MAX_DEPTH: u32 = 7;

/// The line reference for polyhedra: (F, ∇F) at the world point p.
fn brute_lines(spec: &SynthSpec, p: [f64; 3], sigma: f64) -> (f64, [f64; 3]) {
    let (d, e1, e2) = line_frame(spec);
    Brute {
        spec,
        p,
        sigma,
        d,
        e1,
        e2,
    }
    .run()
}

/// The polar reference for solids of revolution (lines would graze the curved
/// side): the solid as a stack of (ρ, z) rectangles about the local z axis, the
/// Gaussian integrated over each rectangle's rings — trapezoid in φ (periodic,
/// spectrally accurate), Gauss–Legendre in ρ on panels of σ/4, exact in z.
/// Returns (F, ∇F) at the world point p, the gradient back in world axes.
fn brute_polar(spec: &SynthSpec, p: [f64; 3], sigma: f64) -> (f64, [f64; 3]) {
    let [a, b, c] = spec.size().map(|v| 0.5 * v);
    let r1 = a.min(b);
    // Documented shapes: cylinder radius min(A,B)/2 over the full height; flange
    // plate radius min(A,B)/2 and height 0.4·C, boss half that radius above.
    let rects: Vec<(f64, f64, f64)> = match spec.shape {
        Shape::Cylinder => vec![(r1, -c, c)],
        Shape::Flange => vec![(r1, -c, -c + 0.8 * c), (0.5 * r1, -c + 0.8 * c, c)],
        // Documented: radii R, 2R/3, R/3, each a third of the height.
        Shape::Stack => vec![
            (r1, -c, -c / 3.0),
            (2.0 * r1 / 3.0, -c / 3.0, c / 3.0),
            (r1 / 3.0, c / 3.0, c),
        ],
        _ => unreachable!("polar reference is for solids of revolution"),
    };
    let f = spec.geometry().frame;
    let q = f.to_local(p);
    let s2 = sigma * sigma;
    let nphi = 1024;
    let (mut val, mut g) = (0.0, [0.0; 3]);
    for (radius, z0, z1) in rects {
        let (za, zb) = ((z0 - q[2]) / sigma, (z1 - q[2]) / sigma);
        let fz = phi_cdf(zb) - phi_cdf(za);
        let dz = ((-0.5 * za * za).exp() - (-0.5 * zb * zb).exp())
            / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        let panels = (radius / (0.25 * sigma)).ceil() as usize;
        let h = radius / panels as f64;
        for k in 0..panels {
            for (x, w) in GL4 {
                let r = (k as f64 + 0.5 + 0.5 * x) * h;
                let (mut ring, mut rx, mut ry) = (0.0, 0.0, 0.0);
                for j in 0..nphi {
                    let (sn, cs) = (2.0 * std::f64::consts::PI * j as f64 / nphi as f64).sin_cos();
                    let (dx, dy) = (r * cs - q[0], r * sn - q[1]);
                    let e = (-0.5 * (dx * dx + dy * dy) / s2).exp();
                    ring += e;
                    rx += e * dx / s2;
                    ry += e * dy / s2;
                }
                let wt = 0.5 * h * w * r * (2.0 * std::f64::consts::PI / nphi as f64)
                    / (2.0 * std::f64::consts::PI * s2);
                val += wt * ring * fz;
                g[0] += wt * rx * fz;
                g[1] += wt * ry * fz;
                g[2] += wt * ring * dz;
            }
        }
    }
    (val, f.vec_to_world(g))
}

fn brute(spec: &SynthSpec, p: [f64; 3], sigma: f64) -> (f64, [f64; 3]) {
    match spec.shape {
        Shape::Cylinder | Shape::Flange | Shape::Stack => brute_polar(spec, p, sigma),
        _ => brute_lines(spec, p, sigma),
    }
}

fn rotated(shape: Shape, rot: [f64; 3]) -> SynthSpec {
    SynthSpec {
        shape,
        dims: [24, 24, 24],
        size: Some([12.0, 12.0, 12.0]),
        rotate_deg: rot,
        blur: SIGMA,
        dtype: crease::volume::Dtype::F64,
        hole_radius: 1.5,
        ..Default::default()
    }
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
        * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    (d / n).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Points near the features of each shape (world, around the centre 11.5).
fn probe_points(shape: Shape, spec: &SynthSpec) -> Vec<[f64; 3]> {
    let g = spec.geometry();
    let local: Vec<[f64; 3]> = match shape {
        // Near corners, edges and faces; the block's concave edges and inner interface.
        Shape::Box => vec![[6.0, 6.0, 6.0], [5.6, 6.3, 1.0], [6.2, 0.5, -1.0]],
        Shape::Block => vec![[2.2, 0.0, -1.8], [-2.0, 0.3, -2.0], [2.3, 6.1, -2.1]],
        Shape::Cylinder => vec![
            [6.0, 0.0, 6.0],
            [4.0, 4.3, 5.7],
            [0.3, -5.8, 0.0],
            [0.0, 0.0, 0.0],
        ],
        Shape::Flange => vec![
            [3.2, 0.0, -1.0],
            [0.0, 2.7, -1.3],
            [6.1, 0.0, -1.4],
            [2.0, 2.1, 6.0],
        ],
        Shape::Octahedron => vec![
            [6.0, 0.0, 0.0],
            [0.3, 5.5, -0.2],
            [3.0, 3.0, 0.2],
            [0.0, 0.5, -6.4],
        ],
        // Near a corner, a side edge and a cap edge.
        Shape::Prism => vec![[6.0, 0.2, 5.8], [5.9, 0.3, 0.0], [4.5, 2.4, -6.1]],
        Shape::Rhombus => vec![[6.0, 0.0, 5.7], [5.8, 0.2, 0.0], [0.0, 3.3, 6.2]],
        Shape::Tetrahedron => vec![[5.7, 5.8, 6.0], [6.0, 0.2, 0.1], [0.0, 0.0, -3.5]],
        // The concave edges and inner corners.
        Shape::Lblock => vec![[0.3, 0.0, 0.2], [0.2, 6.0, -0.3], [-6.0, 5.8, 6.1]],
        Shape::Pocket => vec![[3.0, 3.0, 0.2], [3.1, 2.9, 6.0], [0.0, 3.2, 3.0]],
        Shape::Stack => vec![[4.0, 0.0, -2.0], [2.0, 0.1, 2.1], [6.1, 0.0, -6.0]],
        _ => Vec::new(),
    };
    local.into_iter().map(|q| g.frame.to_world(q)).collect()
}

#[test]
fn blurred_density_and_gradient_equal_a_brute_force_convolution() {
    // |F − brute| ≤ 1e-5 of the contrast and ≤ 0.05° between gradients, at points
    // near corners, edges (convex and concave) and faces of every rotated shape.
    let rot = [17.0, -31.0, 44.0];
    for shape in crease::synth::Shape::ALL {
        let (mut worst, mut worst_angle) = (0.0f64, 0.0f64);
        let spec = rotated(shape, rot);
        let vol = SynthVolume::new(&spec).unwrap();
        let probes = probe_points(shape, &spec);
        if probes.is_empty() {
            continue; // drilled/counterbore (box − cylinders, both tested) and the smooth controls (below)
        }
        for p in probes {
            let (b, gb) = brute(&spec, p, SIGMA);
            let f = vol.field(p);
            let (fg, g) = vol.density_and_gradient(p);
            worst = worst.max((f - b).abs());
            // The box is exact, so there the difference is the reference's own error.
            let tol = if shape == Shape::Box { 1e-6 } else { 1e-5 };
            assert!((f - b).abs() < tol, "{shape} at {p:?}: {f} vs brute {b}");
            assert!(
                (fg - f).abs() < 1e-8,
                "{shape}: the two evaluation paths disagree"
            );
            let mag = (gb[0] * gb[0] + gb[1] * gb[1] + gb[2] * gb[2]).sqrt();
            if mag > 1e-3 {
                let a = angle_deg(g, gb);
                worst_angle = worst_angle.max(a);
                assert!(
                    a < 0.05,
                    "{shape} at {p:?}: {a}° between analytic and brute gradients"
                );
            }
        }
        eprintln!("{shape}: worst |F − brute| {worst:.1e} of the contrast, gradients {worst_angle:.1e}° apart");
    }
}

#[test]
fn field_is_0_far_outside_and_1_deep_inside_every_rotated_shape() {
    // Field and signed distance must agree on where the solid is, in any frame.
    for shape in Shape::ALL {
        let spec = rotated(shape, [63.0, -12.0, 151.0]);
        let vol = SynthVolume::new(&spec).unwrap();
        let mut state = 17u64;
        for _ in 0..3000 {
            let p = [0, 1, 2].map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 * 23.0
            });
            let (d, f) = (spec.signed_distance(p), vol.field(p));
            if d < -8.5 * SIGMA {
                assert!(f > 1.0 - 1e-12, "{shape} {p:?}: depth {d}, F {f}");
            } else if d > 8.5 * SIGMA {
                assert!(f < 1e-12, "{shape} {p:?}: distance {d}, F {f}");
            } else if d.abs() < 0.05 * SIGMA {
                assert!(f > 0.05 && f < 0.95, "{shape} {p:?}: on the surface, F {f}");
            }
        }
    }
}

#[test]
fn half_level_lies_on_flat_faces() {
    // Density at the centre of a face ≥ 7.5σ from its edges = the midpoint
    // isovalue within 1e-9 of the contrast, for any rotation.
    for rot in [[0.0; 3], [17.0, -31.0, 44.0]] {
        let spec = SynthSpec {
            dtype: crease::volume::Dtype::U16,
            ..rotated(Shape::Box, rot)
        };
        let vol = SynthVolume::new(&spec).unwrap();
        let g = spec.geometry();
        for q in [[6.0, 0.0, 0.0], [0.0, -6.0, 0.0], [0.0, 0.0, 6.0]] {
            let d = vol.density(g.frame.to_world(q));
            assert!(
                (d - spec.isovalue()).abs() < 1e-9 * 29000.0,
                "{d} vs {}",
                spec.isovalue()
            );
        }
        let spec = SynthSpec {
            size: Some([40.0; 3]),
            ..rotated(Shape::Octahedron, rot)
        };
        let vol = SynthVolume::new(&spec).unwrap();
        let c = 20.0 / 3.0;
        let d = vol.density(spec.geometry().frame.to_world([c, -c, c]));
        assert!((d - 0.5).abs() < 1e-9, "octahedron face centre {d}");
        let spec = SynthSpec {
            size: Some([40.0; 3]),
            ..rotated(Shape::Block, rot)
        };
        let vol = SynthVolume::new(&spec).unwrap();
        let d = vol.density(spec.geometry().frame.to_world([0.0, 0.0, -20.0]));
        assert!((d - 0.5).abs() < 1e-9, "block bottom {d}");
    }
}

#[test]
fn gradient_matches_central_differences_of_density() {
    let rot = [17.0, -31.0, 44.0];
    for shape in crease::synth::Shape::ALL {
        let spec = rotated(shape, rot);
        let vol = SynthVolume::new(&spec).unwrap();
        let h = 1e-5;
        let mut state = 99u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        while checked < 60 {
            let p = [0, 1, 2].map(|_| 11.5 + (rnd() - 0.5) * 16.0);
            if spec.distance_to_surface(p) > 2.0 {
                continue;
            }
            checked += 1;
            let (_, g) = vol.density_and_gradient(p);
            let fd = [0, 1, 2].map(|d| {
                let (mut a, mut b) = (p, p);
                a[d] += h;
                b[d] -= h;
                (vol.density(a) - vol.density(b)) / (2.0 * h)
            });
            let mag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            for d in 0..3 {
                assert!(
                    // The smooth controls' line rule follows q (its direction is
                    // the normal there), so their gradient is the value's own
                    // central difference (src/synth/blur.rs): it and fd of the
                    // density differ by the two steps' errors only.
                    (fd[d] - g[d]).abs() < if shape.is_smooth() { 1e-3 } else { 1e-4 } * mag + 1e-6,
                    "{shape} at {p:?}: fd {fd:?} vs {g:?}"
                );
            }
        }
    }
}

#[test]
fn gradient_is_the_inward_face_normal_at_face_centres() {
    let spec = rotated(Shape::Box, [17.0, -31.0, 44.0]);
    let vol = SynthVolume::new(&spec).unwrap();
    let f = spec.geometry().frame;
    for (q, n) in [
        ([6.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ([0.0, 0.0, -6.0], [0.0, 0.0, 1.0]),
    ] {
        let (_, g) = vol.density_and_gradient(f.to_world(q));
        let a = angle_deg(g, f.vec_to_world(n));
        assert!(a < 1e-6, "{a}°");
        // Magnitude of an erf step: contrast·φ(0)/σ.
        let mag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        let expect = 1.0 * 0.398_942_280_401_432_7 / SIGMA;
        assert!((mag - expect).abs() < 1e-9, "{mag} vs {expect}");
    }
    let spec = SynthSpec {
        size: Some([40.0; 3]),
        ..rotated(Shape::Octahedron, [17.0, -31.0, 44.0])
    };
    let vol = SynthVolume::new(&spec).unwrap();
    let f = spec.geometry().frame;
    let c = 20.0 / 3.0;
    let (_, g) = vol.density_and_gradient(f.to_world([c, c, c]));
    assert!(angle_deg(g, f.vec_to_world([-1.0, -1.0, -1.0])) < 1e-6);
}

#[test]
fn blur_zero_is_the_plain_indicator() {
    let spec = SynthSpec {
        blur: 0.0,
        ..rotated(Shape::Flange, [10.0, 20.0, 30.0])
    };
    let vol = SynthVolume::new(&spec).unwrap();
    let mut state = 5u64;
    for _ in 0..2000 {
        let p = [0, 1, 2].map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 23.0
        });
        let inside = spec.signed_distance(p) < 0.0;
        assert_eq!(vol.field(p), if inside { 1.0 } else { 0.0 }, "{p:?}");
    }
}

#[test]
fn half_level_of_a_curved_side_lies_sigma_squared_over_2r_inside() {
    // The documented offset of the isovalue on a cylinder's side.
    let spec = SynthSpec {
        shape: Shape::Cylinder,
        dims: [64, 64, 64],
        size: Some([40.0, 40.0, 60.0]),
        blur: SIGMA,
        dtype: crease::volume::Dtype::F64,
        ..Default::default()
    };
    let vol = SynthVolume::new(&spec).unwrap();
    let c = spec.center();
    let (mut lo, mut hi) = (15.0, 25.0);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if vol.field([c[0] + m, c[1], c[2]]) > 0.5 {
            lo = m;
        } else {
            hi = m;
        }
    }
    let inset = 20.0 - lo;
    let predicted = SIGMA * SIGMA / (2.0 * 20.0);
    assert!(
        (inset - predicted).abs() < 0.1 * predicted,
        "inset {inset} vs σ²/2R {predicted}"
    );
}

/// The smooth controls against brute-force references: the ball's closed form
/// itself against a radial reference, the others against 3-D Gauss–Legendre over
/// the Gaussian's support in the shape's own coordinates (exact along the
/// radius of a star-shaped solid, over the tube's disc for the torus).
#[test]
fn smooth_controls_equal_brute_force_references() {
    let rot = [17.0, -31.0, 44.0];
    let s = SIGMA;
    for shape in [Shape::Sphere, Shape::Ellipsoid, Shape::Torus, Shape::Blob] {
        // Radii of curvature ≥ 6σ (the tube of the torus): the line method's
        // documented range.
        let spec = SynthSpec {
            size: Some([30.0; 3]),
            ..rotated(shape, rot)
        };
        let vol = SynthVolume::new(&spec).unwrap();
        let g = spec.geometry();
        let m = 15.0; // min half-size
                      // Radial function of the star-shaped ones (documented dims).
        let radial = |u: [f64; 3]| -> f64 {
            match shape {
                Shape::Sphere => m,
                Shape::Ellipsoid => {
                    let a = [m, 0.7 * m, 0.5 * m];
                    1.0 / (0..3).map(|i| (u[i] / a[i]).powi(2)).sum::<f64>().sqrt()
                }
                _ => {
                    let r0 = 0.8 * m;
                    r0 * (1.0
                        + 0.15 * 0.5 * (3.0 * u[2] * u[2] - 1.0)
                        + 0.1 * (u[0].powi(3) - 3.0 * u[0] * u[1] * u[1]))
                }
            }
        };
        let probes: Vec<[f64; 3]> = match shape {
            Shape::Torus => vec![
                [m, 0.0, 0.0],
                [0.25 * m, 0.1 * m, 0.3],
                [0.65 * m, 0.0, 0.33 * m],
            ],
            _ => vec![
                [radial([1.0, 0.0, 0.0]), 0.3, 0.0],
                [0.2, 0.0, 0.98 * radial([0.0, 0.0, 1.0])],
                [0.5 * m, 0.45 * m, 0.4 * m],
            ],
        };
        let mut worst: f64 = 0.0;
        for q in probes {
            let f = vol.field(g.frame.to_world(q));
            let b = if shape == Shape::Torus {
                brute_torus(q, 0.65 * m, 0.35 * m, s)
            } else {
                brute_star(q, &radial, s)
            };
            worst = worst.max((f - b).abs());
            assert!((f - b).abs() < 1e-4, "{shape} at {q:?}: {f} vs brute {b}");
        }
        eprintln!("{shape}: worst |F − brute| {worst:.1e} of the contrast");
    }
}

/// Star-shaped solid |x| ≤ r(x/|x|): in spherical coordinates about the
/// centre, the radial integral of the Gaussian exact (∫ρ² e^{−(ρ−μ)²/2σ²}),
/// the angles by Gauss–Legendre in cos θ and φ on fine panels.
fn brute_star(q: [f64; 3], radial: &dyn Fn([f64; 3]) -> f64, s: f64) -> f64 {
    let pdf = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let qq = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    let (nt, np) = (400, 800);
    let mut sum = 0.0;
    for it in 0..nt {
        for (x, w) in GL4 {
            let ct = -1.0 + 2.0 * (it as f64 + 0.5 + 0.5 * x) / nt as f64;
            let wt = w / nt as f64;
            let st = (1.0 - ct * ct).max(0.0).sqrt();
            for ip in 0..np {
                for (y, v) in GL4 {
                    let ph = 2.0 * std::f64::consts::PI * (ip as f64 + 0.5 + 0.5 * y) / np as f64;
                    let wp = v * std::f64::consts::PI / np as f64;
                    let u = [st * ph.cos(), st * ph.sin(), ct];
                    let mu = u[0] * q[0] + u[1] * q[1] + u[2] * q[2];
                    let perp2 = (qq * qq - mu * mu).max(0.0);
                    let r = radial(u);
                    // ∫₀^r ρ² g(ρ − μ) dρ with g the 1-D N(0, σ²) density, exactly.
                    let (a, b) = (-mu / s, (r - mu) / s);
                    let phi_cdf = |t: f64| 0.5 * crease::synth::erfc(-t / std::f64::consts::SQRT_2);
                    let m0 = phi_cdf(b) - phi_cdf(a);
                    let m1 = s * (pdf(a) - pdf(b));
                    let m2 = s * s * (m0 + a * pdf(a) - b * pdf(b));
                    let radial_int = mu * mu * m0 + 2.0 * mu * m1 + m2;
                    // The 3-D density's other two factors: e^{−perp²/2σ²}/(2πσ²).
                    let f = radial_int * (-0.5 * perp2 / (s * s)).exp()
                        / (2.0 * std::f64::consts::PI * s * s);
                    sum += wt * wp * f;
                }
            }
        }
    }
    sum
}

/// The torus by 3-D Gauss–Legendre over (φ, tube radius, tube angle).
fn brute_torus(q: [f64; 3], big: f64, small: f64, s: f64) -> f64 {
    let norm = 1.0 / ((2.0 * std::f64::consts::PI).powf(1.5) * s * s * s);
    let (nphi, ns, npsi) = (600, 40, 200);
    let mut sum = 0.0;
    for ip in 0..nphi {
        for (x, w) in GL4 {
            let ph = 2.0 * std::f64::consts::PI * (ip as f64 + 0.5 + 0.5 * x) / nphi as f64;
            let wph = w * std::f64::consts::PI / nphi as f64;
            let (sp, cp) = ph.sin_cos();
            for is in 0..ns {
                for (y, v) in GL4 {
                    let r = small * (is as f64 + 0.5 + 0.5 * y) / ns as f64;
                    let wr = v * 0.5 * small / ns as f64;
                    for ia in 0..npsi {
                        let a = 2.0 * std::f64::consts::PI * ia as f64 / npsi as f64;
                        let wa = 2.0 * std::f64::consts::PI / npsi as f64;
                        let rho = big + r * a.cos();
                        let p = [rho * cp, rho * sp, r * a.sin()];
                        let d2 = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>();
                        if d2 > 81.0 * s * s {
                            continue;
                        }
                        sum += wph * wr * wa * rho * r * norm * (-0.5 * d2 / (s * s)).exp();
                    }
                }
            }
        }
    }
    sum
}

#[test]
fn half_level_lies_on_the_flat_faces_of_the_new_shapes() {
    // At a face centre ≥ 7σ from every edge, F = 1/2 to 1e-9, so the isovalue
    // crossing along the normal (slope φ(0)/σ) is within 1e-8 voxel of the face.
    let rot = [17.0, -31.0, 44.0];
    let big = |shape| SynthSpec {
        size: Some([40.0; 3]),
        dims: [24, 24, 24],
        ..rotated(shape, rot)
    };
    let cases: [(Shape, [f64; 3]); 6] = [
        (Shape::Prism, [20.0 * 0.75, 20.0 * 3f64.sqrt() / 4.0, 0.0]),
        (Shape::Prism, [0.0, 0.0, 20.0]),
        (Shape::Tetrahedron, [-20.0 / 3.0, -20.0 / 3.0, -20.0 / 3.0]),
        (Shape::Pocket, [0.0, 0.0, 0.0]),
        (Shape::Lblock, [10.0, 0.0, 0.0]),
        (Shape::Drilled, [0.0, 0.0, 10.0]),
    ];
    for (shape, q) in cases {
        let spec = big(shape);
        let vol = SynthVolume::new(&spec).unwrap();
        let f = vol.field(spec.geometry().frame.to_world(q));
        let offset = (f - 0.5) / (0.398_942_280_401_432_7 / SIGMA);
        assert!(
            offset.abs() < 0.01 && (f - 0.5).abs() < 1e-9,
            "{shape} {q:?}: F {f}"
        );
    }
}
