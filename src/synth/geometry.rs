//! The unblurred solids: their local frames, placement, exact distance to the
//! surface, and their sharp features (corners and edges) in the local frame.
//!
//! Every shape is defined centred on the origin of its local frame, inside the
//! local bounding box `[−A/2, A/2] × [−B/2, B/2] × [−C/2, C/2]` (`size = [A, B, C]`),
//! then placed by a [`Frame`]: `world = center + R·local`, `R = Rz·Ry·Rx`.
//!
//! ```text
//!  block (section y = const)      flange (meridian section)     octahedron
//!   z                              z                             |x|+|y|+|z| ≤ r
//!   ^  ┌──┐                        ^ ┌──┐ boss, radius R1/2
//!   |  │  └──┐    3 steps, each    | │  │
//!   |  │     └──┐ 1/3 of A shorter | ├──┴────┐ plate, radius R1
//!   |  │        │ flush at x=−A/2  | │       │
//!   |  └────────┘                  | └───────┘
//!   └──────────> x                 └──────────> ρ
//! ```

use serde::{Deserialize, Serialize};

/// The solids `crease synth` can make.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// A rectangular box: 8 corners of degree 3, 12 convex 90° edges.
    Box,
    /// A stepped calibration block: 3 boxes stacked along local z, each step a
    /// third of A shorter in x, flush at x = −A/2 and along y. 16 corners of
    /// degree 3, 24 edges of 90° (2 of them concave).
    Block,
    /// A right circular cylinder along local z: two convex circular edges.
    Cylinder,
    /// A disc plate (radius min(A,B)/2, height 0.4·C) with a coaxial boss
    /// (half the radius, height 0.6·C) on top: four circular 90° edges, one of
    /// them (the boss foot) concave.
    Flange,
    /// The octahedron |x|+|y|+|z| ≤ min(A,B,C)/2: 6 corners of degree 4, 12
    /// convex edges of dihedral angle 109.47°.
    Octahedron,
}

impl Shape {
    /// Every shape, in the order of the command line's list.
    pub const ALL: [Shape; 5] = [
        Shape::Box,
        Shape::Block,
        Shape::Cylinder,
        Shape::Flange,
        Shape::Octahedron,
    ];

    /// The command line's name of the shape.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Box => "box",
            Shape::Block => "block",
            Shape::Cylinder => "cylinder",
            Shape::Flange => "flange",
            Shape::Octahedron => "octahedron",
        }
    }

    /// Parses a command-line name (`box`, `block`, `cylinder`, `flange`, `octahedron`).
    pub fn from_name(s: &str) -> Option<Shape> {
        Shape::ALL.into_iter().find(|x| x.name() == s)
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a solid sits: `world = center + rotation · local`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// World position of the local origin (the shape's centre).
    pub center: [f64; 3],
    /// The rotation as given: degrees about the fixed x, then y, then z axis.
    pub rotate_deg: [f64; 3],
    /// R = Rz·Ry·Rx, row-major; its columns are the local axes in world space.
    pub rotation: [[f64; 3]; 3],
}

impl Frame {
    /// The frame centred at `center`, rotated by `deg` (x, then y, then z, fixed axes).
    pub fn new(center: [f64; 3], deg: [f64; 3]) -> Self {
        let [a, b, c] = deg.map(f64::to_radians);
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, a.cos(), -a.sin()],
            [0.0, a.sin(), a.cos()],
        ];
        let ry = [
            [b.cos(), 0.0, b.sin()],
            [0.0, 1.0, 0.0],
            [-b.sin(), 0.0, b.cos()],
        ];
        let rz = [
            [c.cos(), -c.sin(), 0.0],
            [c.sin(), c.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        Frame {
            center,
            rotate_deg: deg,
            rotation: mat_mul(&rz, &mat_mul(&ry, &rx)),
        }
    }

    /// World point to local coordinates: Rᵀ(p − center).
    pub fn to_local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.center);
        let r = &self.rotation;
        [0, 1, 2].map(|c| r[0][c] * d[0] + r[1][c] * d[1] + r[2][c] * d[2])
    }

    /// Local direction to world: R·v.
    pub fn vec_to_world(&self, v: [f64; 3]) -> [f64; 3] {
        self.rotation.map(|row| dot(row, v))
    }

    /// World direction to local: Rᵀ·v.
    pub fn vec_to_local(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|c| r[0][c] * v[0] + r[1][c] * v[1] + r[2][c] * v[2])
    }

    /// Local point to world: center + R·q.
    pub fn to_world(&self, q: [f64; 3]) -> [f64; 3] {
        add(self.center, self.vec_to_world(q))
    }
}

/// A placed solid: what `distance_to_surface` and the ground truth are computed from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Which solid.
    pub shape: Shape,
    /// The local bounding box [A, B, C] (world units).
    pub size: [f64; 3],
    /// Placement.
    pub frame: Frame,
}

/// A convex piece of a solid in its local frame. Each shape is a union of
/// pieces with disjoint interiors, so blurred indicators add up exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// The box `lo ≤ q ≤ hi`.
    Box { lo: [f64; 3], hi: [f64; 3] },
    /// The cylinder `x² + y² ≤ radius², z0 ≤ z ≤ z1`.
    Cylinder { radius: f64, z0: f64, z1: f64 },
    /// The octahedron `|x| + |y| + |z| ≤ r`.
    Octahedron { r: f64 },
}

impl Part {
    /// The part's local bounding box (lo, hi).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Part::Box { lo, hi } => (lo, hi),
            Part::Cylinder { radius, z0, z1 } => ([-radius, -radius, z0], [radius, radius, z1]),
            Part::Octahedron { r } => ([-r; 3], [r; 3]),
        }
    }

    /// A box contained in the part whose points are at least `margin` inside it,
    /// or `None` if there is none (used to skip deep-inside voxels).
    pub fn inner_box(&self, margin: f64) -> Option<([f64; 3], [f64; 3])> {
        let (lo, hi) = match *self {
            Part::Box { lo, hi } => (lo.map(|v| v + margin), hi.map(|v| v - margin)),
            Part::Cylinder { radius, z0, z1 } => {
                let h = (radius - margin) / std::f64::consts::SQRT_2;
                ([-h, -h, z0 + margin], [h, h, z1 - margin])
            }
            Part::Octahedron { r } => {
                // The face planes moved in by `margin` bound |x|+|y|+|z| ≤ r − √3·margin,
                // which contains the cube of half-side (r − √3·margin)/3.
                let h = (r - 3f64.sqrt() * margin) / 3.0;
                ([-h; 3], [h; 3])
            }
        };
        (0..3).all(|d| lo[d] < hi[d]).then_some((lo, hi))
    }
}

/// A sharp edge of a solid in its local frame.
#[derive(Clone, Debug, PartialEq)]
pub enum EdgeCurve {
    /// A straight segment from `a` to `b`.
    Segment { a: [f64; 3], b: [f64; 3] },
    /// The circle of `radius` about the local z axis at height `z`.
    Circle { radius: f64, z: f64 },
}

/// A sharp edge with the outward normals of its two faces at one point of it.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeFeature {
    /// Where the edge runs.
    pub curve: EdgeCurve,
    /// Outward unit normals of the two faces meeting there (local frame).
    pub normals: ([f64; 3], [f64; 3]),
    /// True if the solid is convex across the edge (interior angle < 180°).
    pub convex: bool,
}

impl EdgeFeature {
    /// The dihedral angle of paper Section 2, ∠(η₁, −η₂) with η the unit normal
    /// towards increasing density: 180° minus the angle between the outward face
    /// normals. 90° for right-angle edges, convex or concave; 180° would be flat.
    pub fn dihedral_deg(&self) -> f64 {
        let c = dot(self.normals.0, self.normals.1).clamp(-1.0, 1.0);
        180.0 - c.acos().to_degrees()
    }
}

impl Geometry {
    /// The convex pieces (disjoint interiors) whose union is the solid.
    pub fn parts(&self) -> Vec<Part> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        match self.shape {
            Shape::Box => vec![Part::Box {
                lo: [-a, -b, -c],
                hi: [a, b, c],
            }],
            Shape::Block => {
                let w = 2.0 * a / 3.0;
                let h = 2.0 * c / 3.0;
                (0..3)
                    .map(|k| Part::Box {
                        lo: [-a, -b, -c + k as f64 * h],
                        hi: [-a + (3 - k) as f64 * w, b, -c + (k + 1) as f64 * h],
                    })
                    .collect()
            }
            Shape::Cylinder => vec![Part::Cylinder {
                radius: a.min(b),
                z0: -c,
                z1: c,
            }],
            Shape::Flange => {
                let (r1, zm) = self.flange_dims();
                vec![
                    Part::Cylinder {
                        radius: r1,
                        z0: -c,
                        z1: zm,
                    },
                    Part::Cylinder {
                        radius: 0.5 * r1,
                        z0: zm,
                        z1: c,
                    },
                ]
            }
            Shape::Octahedron => vec![Part::Octahedron { r: a.min(b).min(c) }],
        }
    }

    /// Flange plate radius and the height of the plate's top face.
    fn flange_dims(&self) -> (f64, f64) {
        let r1 = 0.5 * self.size[0].min(self.size[1]);
        (r1, -0.5 * self.size[2] + 0.4 * self.size[2])
    }

    /// The block's cross-section (x, z), counter-clockwise; extruded along y.
    fn block_polygon(&self) -> Vec<[f64; 2]> {
        let [a, _, c] = self.size.map(|s| 0.5 * s);
        let w = 2.0 * a / 3.0;
        let h = 2.0 * c / 3.0;
        let x = |k: f64| -a + k * w;
        let z = |k: f64| -c + k * h;
        vec![
            [x(0.0), z(0.0)],
            [x(3.0), z(0.0)],
            [x(3.0), z(1.0)],
            [x(2.0), z(1.0)],
            [x(2.0), z(2.0)],
            [x(1.0), z(2.0)],
            [x(1.0), z(3.0)],
            [x(0.0), z(3.0)],
        ]
    }

    /// The flange's meridian profile (ρ, z), counter-clockwise, starting on the axis.
    fn flange_profile(&self) -> Vec<[f64; 2]> {
        let c = 0.5 * self.size[2];
        let (r1, zm) = self.flange_dims();
        vec![
            [0.0, -c],
            [r1, -c],
            [r1, zm],
            [0.5 * r1, zm],
            [0.5 * r1, c],
            [0.0, c],
        ]
    }

    /// Signed distance from a world point to the surface of the unblurred solid:
    /// negative inside, positive outside, exact (not a bound) for every shape.
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        let q = self.frame.to_local(p);
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        match self.shape {
            Shape::Box => sd_box(q, [a, b, c]),
            Shape::Block => {
                let d2 = sd_polygon([q[0], q[2]], &self.block_polygon(), true);
                extrude(d2, q[1].abs() - b)
            }
            Shape::Cylinder => {
                let rho = q[0].hypot(q[1]);
                extrude(rho - a.min(b), q[2].abs() - c)
            }
            Shape::Flange => {
                let rho = q[0].hypot(q[1]);
                sd_polygon([rho, q[2]], &self.flange_profile(), false)
            }
            Shape::Octahedron => sd_octahedron(q, a.min(b).min(c)),
        }
    }

    /// Distance from a world point to the surface of the unblurred solid.
    pub fn distance_to_surface(&self, p: [f64; 3]) -> f64 {
        self.signed_distance(p).abs()
    }

    /// The corners (local position, number of incident sharp edges).
    pub fn corners(&self) -> Vec<([f64; 3], usize)> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        match self.shape {
            Shape::Box => (0..8)
                .map(|i| {
                    let s = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
                    ([s(0) * a, s(1) * b, s(2) * c], 3)
                })
                .collect(),
            Shape::Block => {
                let poly = self.block_polygon();
                let mut out = Vec::new();
                for y in [-b, b] {
                    out.extend(poly.iter().map(|v| ([v[0], y, v[1]], 3)));
                }
                out
            }
            Shape::Cylinder | Shape::Flange => Vec::new(),
            Shape::Octahedron => {
                let r = a.min(b).min(c);
                (0..6)
                    .map(|i| {
                        let mut v = [0.0; 3];
                        v[i % 3] = if i < 3 { r } else { -r };
                        (v, 4)
                    })
                    .collect()
            }
        }
    }

    /// The sharp edges, in the local frame.
    pub fn edges(&self) -> Vec<EdgeFeature> {
        match self.shape {
            Shape::Box => self.prism_edges(&box_section(self.size)),
            Shape::Block => self.prism_edges(&self.block_polygon()),
            Shape::Cylinder => {
                let r = 0.5 * self.size[0].min(self.size[1]);
                let c = 0.5 * self.size[2];
                vec![circle(r, -c, -1.0, true), circle(r, c, 1.0, true)]
            }
            Shape::Flange => {
                let c = 0.5 * self.size[2];
                let (r1, zm) = self.flange_dims();
                vec![
                    circle(r1, -c, -1.0, true),
                    circle(r1, zm, 1.0, true),
                    circle(0.5 * r1, zm, 1.0, false),
                    circle(0.5 * r1, c, 1.0, true),
                ]
            }
            Shape::Octahedron => {
                octahedron_edges(0.5 * self.size[0].min(self.size[1]).min(self.size[2]))
            }
        }
    }

    /// Edges of the prism whose (x, z) cross-section is the counter-clockwise
    /// `poly`, extruded along local y over the box's B: the lateral edges at the
    /// polygon's vertices and the polygon's edges on both end caps.
    fn prism_edges(&self, poly: &[[f64; 2]]) -> Vec<EdgeFeature> {
        let b = 0.5 * self.size[1];
        let n = poly.len();
        let normal = |i: usize| {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let (dx, dz) = (q[0] - p[0], q[1] - p[1]);
            let l = dx.hypot(dz);
            [dz / l, 0.0, -dx / l]
        };
        let mut out = Vec::new();
        for i in 0..n {
            let prev = (i + n - 1) % n;
            let (n_in, n_out) = (normal(prev), normal(i));
            // Convex vertex of a counter-clockwise polygon: a left turn.
            let e1 = [poly[i][0] - poly[prev][0], poly[i][1] - poly[prev][1]];
            let e2 = [
                poly[(i + 1) % n][0] - poly[i][0],
                poly[(i + 1) % n][1] - poly[i][1],
            ];
            let convex = e1[0] * e2[1] - e1[1] * e2[0] > 0.0;
            let v = poly[i];
            out.push(EdgeFeature {
                curve: EdgeCurve::Segment {
                    a: [v[0], -b, v[1]],
                    b: [v[0], b, v[1]],
                },
                normals: (n_in, n_out),
                convex,
            });
        }
        for (y, ny) in [(-b, -1.0), (b, 1.0)] {
            for i in 0..n {
                let (p, q) = (poly[i], poly[(i + 1) % n]);
                out.push(EdgeFeature {
                    curve: EdgeCurve::Segment {
                        a: [p[0], y, p[1]],
                        b: [q[0], y, q[1]],
                    },
                    normals: (normal(i), [0.0, ny, 0.0]),
                    convex: true,
                });
            }
        }
        out
    }
}

/// The box's (x, z) cross-section, counter-clockwise.
fn box_section(size: [f64; 3]) -> Vec<[f64; 2]> {
    let (a, c) = (0.5 * size[0], 0.5 * size[2]);
    vec![[-a, -c], [a, -c], [a, c], [-a, c]]
}

/// A circular edge about the z axis between a cap (normal ±z) and a side (radial).
fn circle(radius: f64, z: f64, cap_normal_z: f64, convex: bool) -> EdgeFeature {
    EdgeFeature {
        curve: EdgeCurve::Circle { radius, z },
        normals: ([0.0, 0.0, cap_normal_z], [1.0, 0.0, 0.0]),
        convex,
    }
}

/// The 12 edges of |x|+|y|+|z| ≤ r: between vertices on different axes, each
/// shared by the two faces whose sign vectors differ only in the third axis.
fn octahedron_edges(r: f64) -> Vec<EdgeFeature> {
    let mut out = Vec::new();
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let k = 3 - i - j;
        for (si, sj) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let mut a = [0.0; 3];
            let mut b = [0.0; 3];
            a[i] = si * r;
            b[j] = sj * r;
            let mut n1 = [0.0; 3];
            n1[i] = si;
            n1[j] = sj;
            let mut n2 = n1;
            n1[k] = 1.0;
            n2[k] = -1.0;
            out.push(EdgeFeature {
                curve: EdgeCurve::Segment { a, b },
                normals: (scale(n1, 1.0 / 3f64.sqrt()), scale(n2, 1.0 / 3f64.sqrt())),
                convex: true,
            });
        }
    }
    out
}

/// Signed distance to the centred box of half-extents `h` (exact).
fn sd_box(q: [f64; 3], h: [f64; 3]) -> f64 {
    let d = [0, 1, 2].map(|i| q[i].abs() - h[i]);
    let outside = d.map(|v| v.max(0.0));
    norm(outside) + d[0].max(d[1]).max(d[2]).min(0.0)
}

/// Signed distance to a solid extruded from a 2-D section (signed distance `d2`)
/// over an axial interval (signed distance `da`): exact for such prisms.
fn extrude(d2: f64, da: f64) -> f64 {
    d2.max(da).min(0.0) + d2.max(0.0).hypot(da.max(0.0))
}

/// Signed distance in 2-D to a polygon's boundary. With `closed` false the last
/// edge (back to the first vertex) is not surface: the axis of a revolved profile.
fn sd_polygon(p: [f64; 2], poly: &[[f64; 2]], closed: bool) -> f64 {
    let n = poly.len();
    let edges = if closed { n } else { n - 1 };
    let mut best = f64::INFINITY;
    for i in 0..edges {
        best = best.min(seg_dist_2d(p, poly[i], poly[(i + 1) % n]));
    }
    if point_in_polygon(p, poly) {
        -best
    } else {
        best
    }
}

/// Distance from `p` to the segment a–b in 2-D.
fn seg_dist_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let (px, py) = (p[0] - a[0], p[1] - a[1]);
    let len2 = ex * ex + ey * ey;
    let t = if len2 > 0.0 {
        ((px * ex + py * ey) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (px - t * ex).hypot(py - t * ey)
}

/// Even-odd point-in-polygon test (points on the boundary count either way;
/// their distance is 0 then, so the sign does not matter).
fn point_in_polygon(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Signed distance to |x|+|y|+|z| ≤ r. By the octant symmetry the nearest surface
/// point of |q| lies on the face triangle (r,0,0), (0,r,0), (0,0,r).
fn sd_octahedron(q: [f64; 3], r: f64) -> f64 {
    let p = q.map(f64::abs);
    let d = dist_point_triangle(p, [[r, 0.0, 0.0], [0.0, r, 0.0], [0.0, 0.0, r]]);
    if p[0] + p[1] + p[2] <= r {
        -d
    } else {
        d
    }
}

/// Distance from `p` to a triangle (Ericson, Real-Time Collision Detection §5.1.5).
fn dist_point_triangle(p: [f64; 3], t: [[f64; 3]; 3]) -> f64 {
    let [a, b, c] = t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return norm(ap);
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return norm(bp);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return norm(sub(p, add(a, scale(ab, v))));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return norm(cp);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return norm(sub(p, add(a, scale(ac, w))));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return norm(sub(p, add(b, scale(sub(c, b), w))));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    norm(sub(p, add(a, add(scale(ab, v), scale(ac, w)))))
}

/// a + b.
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s·a.
pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a · b.
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// |a|.
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom(shape: Shape, size: [f64; 3]) -> Geometry {
        Geometry {
            shape,
            size,
            frame: Frame::new([0.0; 3], [0.0; 3]),
        }
    }

    #[test]
    fn rotation_is_rz_ry_rx_about_fixed_axes() {
        // 90° about x takes y to z; then 90° about z takes x to y.
        let f = Frame::new([1.0, 2.0, 3.0], [90.0, 0.0, 90.0]);
        let w = f.vec_to_world([0.0, 1.0, 0.0]);
        assert!(norm(sub(w, [0.0, 0.0, 1.0])) < 1e-15, "{w:?}");
        let w = f.vec_to_world([1.0, 0.0, 0.0]);
        assert!(norm(sub(w, [0.0, 1.0, 0.0])) < 1e-15, "{w:?}");
        let q = [0.3, -1.2, 4.0];
        let back = f.to_local(f.to_world(q));
        assert!(norm(sub(back, q)) < 1e-14);
    }

    #[test]
    fn box_distances_on_known_points() {
        let g = geom(Shape::Box, [4.0, 6.0, 8.0]);
        assert!((g.signed_distance([0.0; 3]) + 2.0).abs() < 1e-15);
        assert!((g.signed_distance([3.0, 0.0, 0.0]) - 1.0).abs() < 1e-15);
        assert!((g.signed_distance([3.0, 4.0, 0.0]) - 2f64.sqrt()).abs() < 1e-15);
        assert!((g.signed_distance([3.0, 4.0, 6.0]) - 6f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn block_distance_sees_the_steps_and_not_the_inner_faces() {
        // A = 3, C = 3: steps 1 high; widths 3, 2, 1 from x = −1.5.
        let g = geom(Shape::Block, [3.0, 10.0, 3.0]);
        // On the inner interface z = −0.5 at x = −1.4: nearest surface is x = −1.5.
        assert!((g.signed_distance([-1.4, 0.0, -0.5]) + 0.1).abs() < 1e-12);
        // Above the first step's tread (x = 1.0, z = −0.25): 0.25 above it.
        assert!((g.signed_distance([1.0, 0.0, -0.25]) - 0.25).abs() < 1e-12);
        // Near the concave edge (x = 0.5, z = −0.5), outside diagonally.
        let d = g.signed_distance([0.6, 0.0, -0.4]);
        assert!((d - 0.1).abs() < 1e-12, "{d}");
        // Beyond the end cap.
        assert!((g.signed_distance([-1.0, 5.5, 0.0]) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn cylinder_flange_octahedron_distances() {
        let c = geom(Shape::Cylinder, [2.0, 2.0, 4.0]);
        assert!((c.signed_distance([0.0, 0.0, 0.0]) + 1.0).abs() < 1e-15);
        assert!((c.signed_distance([2.0, 0.0, 3.0]) - 2f64.sqrt()).abs() < 1e-15);
        let f = geom(Shape::Flange, [10.0, 10.0, 10.0]);
        // Plate radius 5, top at z = −1; boss radius 2.5 up to z = 5.
        assert!((f.signed_distance([4.0, 0.0, -0.5]) - 0.5).abs() < 1e-12);
        assert!((f.signed_distance([0.0, 0.0, -1.0]) + 2.5).abs() < 1e-12);
        assert!((f.signed_distance([0.0, 3.0, 0.0]) - 0.5).abs() < 1e-12);
        let o = geom(Shape::Octahedron, [2.0, 2.0, 2.0]);
        assert!((o.signed_distance([0.0; 3]) + 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert!((o.signed_distance([2.0, 0.0, 0.0]) - 1.0).abs() < 1e-15);
        let d = o.signed_distance([1.0, 1.0, 1.0]);
        assert!((d - 2.0 / 3f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn parts_cover_the_solid_exactly_once() {
        for shape in Shape::ALL {
            let g = geom(shape, [3.0, 2.5, 3.3]);
            let parts = g.parts();
            let mut state = 12345u64;
            for _ in 0..2000 {
                let mut p = [0.0; 3];
                for v in p.iter_mut() {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    *v = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4.0;
                }
                let count = parts.iter().filter(|part| inside_part(part, p)).count();
                let inside = g.signed_distance(p) < 0.0;
                assert_eq!(count, inside as usize, "{shape} at {p:?}");
            }
        }
    }

    fn inside_part(part: &Part, q: [f64; 3]) -> bool {
        match *part {
            Part::Box { lo, hi } => (0..3).all(|d| q[d] > lo[d] && q[d] < hi[d]),
            Part::Cylinder { radius, z0, z1 } => {
                q[0].hypot(q[1]) < radius && q[2] > z0 && q[2] < z1
            }
            Part::Octahedron { r } => q[0].abs() + q[1].abs() + q[2].abs() < r,
        }
    }
}
