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

use super::convex::{self, Plane};
use super::smooth::Smooth;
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
    /// A regular n-gon prism along local z (`--sides`, default 6), circumradius
    /// min(A,B)/2, height C: 2n corners of degree 3, 3n convex edges (the n side
    /// edges of dihedral 180° − 360°/n, 135° for 8 sides).
    Prism,
    /// A rhombic prism along local z, acute angle `--angle` (default 60°) at
    /// x = ±min(A,B)/2: 8 corners of degree 3, 12 convex edges.
    Rhombus,
    /// The regular tetrahedron with vertices (±s, ±s, ±s), an even number of
    /// minus signs, s = min(A,B,C)/2: 4 corners of degree 3, 6 edges of 70.53°.
    Tetrahedron,
    /// An L-shaped block: the (x, z) section [−A/2, A/2] × [−C/2, 0] plus
    /// [−A/2, 0] × [0, C/2], extruded over B: 12 corners, 18 edges, 1 concave.
    Lblock,
    /// A box with a pocket of half its width, depth and height milled from the
    /// top: 16 corners of degree 3, 24 edges (12 outer and 4 rim convex; 4 wall
    /// and 4 floor concave).
    Pocket,
    /// A plate (A × B, height C/2) with four through-holes along z of radius
    /// `--hole-radius` voxels at (±A/4, ±B/4): 8 corners, 12 box edges and two
    /// convex circular rims per hole.
    Drilled,
    /// A plate (A × B, height C/2) with one counterbored hole on its axis: a
    /// through-hole of radius `--hole-radius` voxels and a bore of twice that
    /// radius down to mid-height: 8 corners, 12 box edges, 3 convex circles and
    /// 1 concave (the bore's floor/wall edge).
    Counterbore,
    /// Three coaxial cylinders of radii R, 2R/3, R/3 (R = min(A,B)/2), each C/3
    /// high, stacked along z: 6 circular 90° edges, 2 of them concave.
    Stack,
    /// The ball of radius min(A,B,C)/2: no sharp feature.
    Sphere,
    /// The ellipsoid of semi-axes A/2, 0.7·B/2, 0.5·C/2: no sharp feature.
    Ellipsoid,
    /// The torus about z, tube centre radius 0.65·min(A,B)/2, tube radius
    /// min(0.35·min(A,B), C)/2: no sharp feature.
    Torus,
    /// A smooth star-shaped blob, a sphere of radius 0.4·min(A,B,C) with two
    /// low-order harmonic bumps (see `smooth`): no sharp feature.
    Blob,
}

impl Shape {
    /// Every shape, in the order of the command line's list.
    pub const ALL: [Shape; 17] = [
        Shape::Box,
        Shape::Block,
        Shape::Cylinder,
        Shape::Flange,
        Shape::Octahedron,
        Shape::Prism,
        Shape::Rhombus,
        Shape::Tetrahedron,
        Shape::Lblock,
        Shape::Pocket,
        Shape::Drilled,
        Shape::Counterbore,
        Shape::Stack,
        Shape::Sphere,
        Shape::Ellipsoid,
        Shape::Torus,
        Shape::Blob,
    ];

    /// The command line's name of the shape.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Box => "box",
            Shape::Block => "block",
            Shape::Cylinder => "cylinder",
            Shape::Flange => "flange",
            Shape::Octahedron => "octahedron",
            Shape::Prism => "prism",
            Shape::Rhombus => "rhombus",
            Shape::Tetrahedron => "tetrahedron",
            Shape::Lblock => "lblock",
            Shape::Pocket => "pocket",
            Shape::Drilled => "drilled",
            Shape::Counterbore => "counterbore",
            Shape::Stack => "stack",
            Shape::Sphere => "sphere",
            Shape::Ellipsoid => "ellipsoid",
            Shape::Torus => "torus",
            Shape::Blob => "blob",
        }
    }

    /// True for the smooth controls (no corners, no sharp edges).
    pub fn is_smooth(self) -> bool {
        matches!(
            self,
            Shape::Sphere | Shape::Ellipsoid | Shape::Torus | Shape::Blob
        )
    }

    /// Parses a command-line name (see [`Shape::ALL`] and [`Shape::name`]).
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
    /// Number of sides of a `prism` (absent for other shapes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sides: Option<usize>,
    /// Acute angle of a `rhombus`, degrees (absent for other shapes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// Through-hole radius of `drilled` and `counterbore`, world units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hole_radius: Option<f64>,
}

/// A piece of a solid in its local frame. Each shape is a signed sum of pieces,
/// +1 for material and −1 for holes that lie inside the material, with
/// disjoint interiors among the pieces of each sign, so blurred indicators add
/// up exactly.
#[derive(Clone, Debug, PartialEq)]
pub enum Part {
    /// The box `lo ≤ q ≤ hi`.
    Box { lo: [f64; 3], hi: [f64; 3] },
    /// The cylinder `(x − cx)² + (y − cy)² ≤ radius², z0 ≤ z ≤ z1`, `center` = (cx, cy).
    Cylinder {
        radius: f64,
        z0: f64,
        z1: f64,
        center: [f64; 2],
    },
    /// The octahedron `|x| + |y| + |z| ≤ r`.
    Octahedron { r: f64 },
    /// The convex polyhedron `n · q ≤ h` for every (n, h) of `planes` (outward
    /// unit normals), with its bounding box `lo`, `hi`.
    Convex {
        planes: Vec<Plane>,
        lo: [f64; 3],
        hi: [f64; 3],
    },
    /// The ball `|q| ≤ r`.
    Sphere { r: f64 },
    /// An ellipsoid, torus or blob (see [`Smooth`]).
    Smooth(Smooth),
}

impl Part {
    /// The convex polyhedron of these planes (bounded, non-empty).
    pub fn convex(planes: Vec<Plane>) -> Part {
        let v = convex::vertices(&planes);
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &v {
            for d in 0..3 {
                lo[d] = lo[d].min(p.p[d]);
                hi[d] = hi[d].max(p.p[d]);
            }
        }
        Part::Convex { planes, lo, hi }
    }

    /// The part's local bounding box (lo, hi).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Part::Box { lo, hi } => (lo, hi),
            Part::Cylinder {
                radius,
                z0,
                z1,
                center: [cx, cy],
            } => (
                [cx - radius, cy - radius, z0],
                [cx + radius, cy + radius, z1],
            ),
            Part::Octahedron { r } | Part::Sphere { r } => ([-r; 3], [r; 3]),
            Part::Convex { lo, hi, .. } => (lo, hi),
            Part::Smooth(s) => s.bounds(),
        }
    }

    /// A box contained in the part whose points are at least `margin` inside it,
    /// or `None` if there is none (used to skip deep-inside voxels).
    pub fn inner_box(&self, margin: f64) -> Option<([f64; 3], [f64; 3])> {
        let (lo, hi) = match self {
            Part::Box { lo, hi } => (lo.map(|v| v + margin), hi.map(|v| v - margin)),
            &Part::Cylinder {
                radius,
                z0,
                z1,
                center: [cx, cy],
            } => {
                let h = (radius - margin) / std::f64::consts::SQRT_2;
                ([cx - h, cy - h, z0 + margin], [cx + h, cy + h, z1 - margin])
            }
            &Part::Octahedron { r } => {
                // The face planes moved in by `margin` bound |x|+|y|+|z| ≤ r − √3·margin,
                // which contains the cube of half-side (r − √3·margin)/3.
                let h = (r - 3f64.sqrt() * margin) / 3.0;
                ([-h; 3], [h; 3])
            }
            Part::Convex { planes, lo, hi } => {
                // The cube about the bounding box's centre c with half-side h keeps
                // every plane at least `margin` away: h·|n|₁ ≤ h_i − n·c − margin.
                let c = [0, 1, 2].map(|d| 0.5 * (lo[d] + hi[d]));
                let h = planes
                    .iter()
                    .map(|&(n, off)| {
                        (off - dot(n, c) - margin) / (n[0].abs() + n[1].abs() + n[2].abs())
                    })
                    .fold(f64::INFINITY, f64::min);
                (c.map(|v| v - h), c.map(|v| v + h))
            }
            &Part::Sphere { r } => {
                let h = (r - margin) / 3f64.sqrt();
                ([-h; 3], [h; 3])
            }
            Part::Smooth(_) => return None,
        };
        (0..3).all(|d| lo[d] < hi[d]).then_some((lo, hi))
    }

    /// True if the local point is inside the part (boundary either way).
    pub fn contains(&self, q: [f64; 3]) -> bool {
        match self {
            Part::Box { lo, hi } => (0..3).all(|d| q[d] > lo[d] && q[d] < hi[d]),
            &Part::Cylinder {
                radius,
                z0,
                z1,
                center: [cx, cy],
            } => (q[0] - cx).hypot(q[1] - cy) < radius && q[2] > z0 && q[2] < z1,
            &Part::Octahedron { r } => q[0].abs() + q[1].abs() + q[2].abs() < r,
            Part::Convex { planes, .. } => planes.iter().all(|&(n, h)| dot(n, q) < h),
            &Part::Sphere { r } => norm(q) < r,
            Part::Smooth(s) => s.implicit(q).0 < 0.0,
        }
    }
}

/// A sharp edge of a solid in its local frame.
#[derive(Clone, Debug, PartialEq)]
pub enum EdgeCurve {
    /// A straight segment from `a` to `b`.
    Segment { a: [f64; 3], b: [f64; 3] },
    /// The circle of `radius` about the axis through `center` = (x, y) parallel
    /// to local z, at height `z`.
    Circle {
        radius: f64,
        z: f64,
        center: [f64; 2],
    },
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
    /// The signed pieces (sign +1 material, −1 hole inside the material) whose
    /// signed sum of indicators is the solid's indicator.
    pub fn parts(&self) -> Vec<(Part, f64)> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        let pos = |p: Part| (p, 1.0);
        let cyl = |radius: f64, z0: f64, z1: f64, center: [f64; 2]| Part::Cylinder {
            radius,
            z0,
            z1,
            center,
        };
        match self.shape {
            Shape::Box => vec![pos(Part::Box {
                lo: [-a, -b, -c],
                hi: [a, b, c],
            })],
            Shape::Block => {
                let w = 2.0 * a / 3.0;
                let h = 2.0 * c / 3.0;
                (0..3)
                    .map(|k| {
                        pos(Part::Box {
                            lo: [-a, -b, -c + k as f64 * h],
                            hi: [-a + (3 - k) as f64 * w, b, -c + (k + 1) as f64 * h],
                        })
                    })
                    .collect()
            }
            Shape::Cylinder => vec![pos(cyl(a.min(b), -c, c, [0.0; 2]))],
            Shape::Flange => {
                let (r1, zm) = self.flange_dims();
                vec![
                    pos(cyl(r1, -c, zm, [0.0; 2])),
                    pos(cyl(0.5 * r1, zm, c, [0.0; 2])),
                ]
            }
            Shape::Octahedron => vec![pos(Part::Octahedron { r: a.min(b).min(c) })],
            Shape::Prism | Shape::Rhombus | Shape::Tetrahedron => {
                vec![pos(Part::convex(self.convex_planes()))]
            }
            Shape::Lblock => vec![
                pos(Part::Box {
                    lo: [-a, -b, -c],
                    hi: [a, b, 0.0],
                }),
                pos(Part::Box {
                    lo: [-a, -b, 0.0],
                    hi: [0.0, b, c],
                }),
            ],
            Shape::Pocket => vec![
                pos(Part::Box {
                    lo: [-a, -b, -c],
                    hi: [a, b, c],
                }),
                (
                    Part::Box {
                        lo: [-0.5 * a, -0.5 * b, 0.0],
                        hi: [0.5 * a, 0.5 * b, c],
                    },
                    -1.0,
                ),
            ],
            Shape::Drilled | Shape::Counterbore => {
                let t = 0.5 * c;
                let mut v = vec![pos(Part::Box {
                    lo: [-a, -b, -t],
                    hi: [a, b, t],
                })];
                for (centre, profile) in self.holes() {
                    for w in profile.windows(2) {
                        if w[0][0] == w[1][0] {
                            v.push((cyl(w[0][0], w[0][1], w[1][1], centre), -1.0));
                        }
                    }
                }
                v
            }
            Shape::Stack => {
                let p = self.stack_profile();
                (0..3)
                    .map(|k| {
                        pos(cyl(
                            p[2 * k + 1][0],
                            p[2 * k + 1][1],
                            p[2 * k + 2][1],
                            [0.0; 2],
                        ))
                    })
                    .collect()
            }
            Shape::Sphere => vec![pos(Part::Sphere { r: a.min(b).min(c) })],
            Shape::Ellipsoid | Shape::Torus | Shape::Blob => {
                vec![pos(Part::Smooth(self.smooth()))]
            }
        }
    }

    /// The smooth solid of an ellipsoid, torus or blob.
    fn smooth(&self) -> Smooth {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        match self.shape {
            Shape::Ellipsoid => Smooth::Ellipsoid {
                radii: [a, 0.7 * b, 0.5 * c],
            },
            Shape::Torus => {
                let r = a.min(b);
                Smooth::Torus {
                    major: 0.65 * r,
                    minor: (0.35 * r).min(c),
                }
            }
            _ => Smooth::Blob {
                radius: 0.8 * a.min(b).min(c),
            },
        }
    }

    /// The face planes of a prism, rhombus or tetrahedron.
    pub fn convex_planes(&self) -> Vec<Plane> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        if self.shape == Shape::Tetrahedron {
            let s = a.min(b).min(c);
            let k = 1.0 / 3f64.sqrt();
            return [
                [1.0, 1.0, 1.0],
                [1.0, -1.0, -1.0],
                [-1.0, 1.0, -1.0],
                [-1.0, -1.0, 1.0],
            ]
            .map(|v: [f64; 3]| (v.map(|x| -x * k), s * k))
            .to_vec();
        }
        let polygon = self.section_polygon();
        let n = polygon.len();
        let mut planes: Vec<Plane> = (0..n)
            .map(|i| {
                let (p, q) = (polygon[i], polygon[(i + 1) % n]);
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                let l = dx.hypot(dy);
                let nrm = [dy / l, -dx / l, 0.0];
                (nrm, nrm[0] * p[0] + nrm[1] * p[1])
            })
            .collect();
        planes.push(([0.0, 0.0, 1.0], c));
        planes.push(([0.0, 0.0, -1.0], c));
        planes
    }

    /// The (x, y) section of a prism or rhombus, counter-clockwise.
    fn section_polygon(&self) -> Vec<[f64; 2]> {
        let r = 0.5 * self.size[0].min(self.size[1]);
        match self.shape {
            Shape::Prism => {
                let n = self.sides.unwrap_or(6);
                (0..n)
                    .map(|k| {
                        let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                        [r * t.cos(), r * t.sin()]
                    })
                    .collect()
            }
            Shape::Rhombus => {
                let half = 0.5 * self.angle_deg.unwrap_or(60.0).to_radians();
                let (p, q) = (1.0f64, half.tan());
                let k = r / p.max(q);
                vec![[k * p, 0.0], [0.0, k * q], [-k * p, 0.0], [0.0, -k * q]]
            }
            _ => Vec::new(),
        }
    }

    /// The holes of `drilled` and `counterbore`: centre (x, y) and the hole's
    /// meridian profile (ρ, z) from the bottom face up to the top face.
    fn holes(&self) -> Vec<([f64; 2], Vec<[f64; 2]>)> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        let t = 0.5 * c;
        let r = self.hole_radius.unwrap_or(0.1 * a.min(b));
        match self.shape {
            Shape::Drilled => [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]]
                .map(|[x, y]| ([x * a, y * b], vec![[r, -t], [r, t]]))
                .to_vec(),
            Shape::Counterbore => vec![(
                [0.0, 0.0],
                vec![[r, -t], [r, 0.0], [2.0 * r, 0.0], [2.0 * r, t]],
            )],
            _ => Vec::new(),
        }
    }

    /// The (x, z) section of the L-block, counter-clockwise; extruded along y.
    fn lblock_polygon(&self) -> Vec<[f64; 2]> {
        let [a, _, c] = self.size.map(|s| 0.5 * s);
        vec![[-a, -c], [a, -c], [a, 0.0], [0.0, 0.0], [0.0, c], [-a, c]]
    }

    /// The stack's meridian profile (ρ, z), counter-clockwise, starting on the axis.
    fn stack_profile(&self) -> Vec<[f64; 2]> {
        let [a, b, c] = self.size.map(|s| 0.5 * s);
        let r = a.min(b);
        let (z1, z2) = (-c + 2.0 * c / 3.0, -c + 4.0 * c / 3.0);
        vec![
            [0.0, -c],
            [r, -c],
            [r, z1],
            [2.0 * r / 3.0, z1],
            [2.0 * r / 3.0, z2],
            [r / 3.0, z2],
            [r / 3.0, c],
            [0.0, c],
        ]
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
            Shape::Prism | Shape::Rhombus => {
                let d2 = sd_polygon([q[0], q[1]], &self.section_polygon(), true);
                extrude(d2, q[2].abs() - c)
            }
            Shape::Tetrahedron => {
                let planes = self.convex_planes();
                let faces = convex::faces(&planes, &convex::vertices(&planes));
                convex::signed_distance(q, &planes, &faces)
            }
            Shape::Lblock => {
                let d2 = sd_polygon([q[0], q[2]], &self.lblock_polygon(), true);
                extrude(d2, q[1].abs() - b)
            }
            Shape::Pocket => {
                let (px, py) = (0.5 * a, 0.5 * b);
                let rects = [
                    // Outer bottom and sides.
                    ([-a, -b, -c], [a, b, -c]),
                    ([-a, -b, -c], [-a, b, c]),
                    ([a, -b, -c], [a, b, c]),
                    ([-a, -b, -c], [a, -b, c]),
                    ([-a, b, -c], [a, b, c]),
                    // The top's frame around the pocket.
                    ([-a, py, c], [a, b, c]),
                    ([-a, -b, c], [a, -py, c]),
                    ([-a, -py, c], [-px, py, c]),
                    ([px, -py, c], [a, py, c]),
                    // The pocket's floor and walls.
                    ([-px, -py, 0.0], [px, py, 0.0]),
                    ([-px, -py, 0.0], [-px, py, c]),
                    ([px, -py, 0.0], [px, py, c]),
                    ([-px, -py, 0.0], [px, -py, c]),
                    ([-px, py, 0.0], [px, py, c]),
                ];
                let d = rects
                    .iter()
                    .map(|&(lo, hi)| dist_box(q, lo, hi))
                    .fold(f64::INFINITY, f64::min);
                self.signed(q, d)
            }
            Shape::Drilled | Shape::Counterbore => {
                let t = 0.5 * c;
                let holes = self.holes();
                // Side faces: the plate's box distance where the nearest point is
                // on a side; the caps are the rectangle minus the hole discs.
                let sides = [
                    ([-a, -b, -t], [-a, b, t]),
                    ([a, -b, -t], [a, b, t]),
                    ([-a, -b, -t], [a, -b, t]),
                    ([-a, b, -t], [a, b, t]),
                ];
                let mut d = sides
                    .iter()
                    .map(|&(lo, hi)| dist_box(q, lo, hi))
                    .fold(f64::INFINITY, f64::min);
                for (z, end) in [(t, 1usize), (-t, 0usize)] {
                    let outside = (q[0].abs() - a).max(0.0).hypot((q[1].abs() - b).max(0.0));
                    let d2 = if outside > 0.0 {
                        outside
                    } else {
                        holes
                            .iter()
                            .map(|(cn, prof)| {
                                let r = if end == 1 {
                                    prof[prof.len() - 1][0]
                                } else {
                                    prof[0][0]
                                };
                                (r - (q[0] - cn[0]).hypot(q[1] - cn[1])).max(0.0)
                            })
                            .fold(0.0, f64::max)
                    };
                    d = d.min(d2.hypot(q[2] - z));
                }
                for (cn, prof) in &holes {
                    let rho = (q[0] - cn[0]).hypot(q[1] - cn[1]);
                    for w in prof.windows(2) {
                        d = d.min(seg_dist_2d([rho, q[2]], w[0], w[1]));
                    }
                }
                self.signed(q, d)
            }
            Shape::Stack => {
                let rho = q[0].hypot(q[1]);
                sd_polygon([rho, q[2]], &self.stack_profile(), false)
            }
            Shape::Sphere => norm(q) - a.min(b).min(c),
            Shape::Ellipsoid | Shape::Torus | Shape::Blob => self.smooth().signed_distance(q),
        }
    }

    /// `d` with the sign of the local point's side (negative inside), by the parts.
    fn signed(&self, q: [f64; 3], d: f64) -> f64 {
        let inside: f64 = self
            .parts()
            .iter()
            .map(|(p, sgn)| if p.contains(q) { *sgn } else { 0.0 })
            .sum();
        if inside > 0.5 {
            -d
        } else {
            d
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
            Shape::Cylinder
            | Shape::Flange
            | Shape::Stack
            | Shape::Sphere
            | Shape::Ellipsoid
            | Shape::Torus
            | Shape::Blob => Vec::new(),
            Shape::Prism | Shape::Rhombus | Shape::Tetrahedron => {
                let planes = self.convex_planes();
                let verts = convex::vertices(&planes);
                let edges = convex::edges(&planes, &verts);
                verts
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (v.p, edges.iter().filter(|e| e.0 == i || e.1 == i).count()))
                    .collect()
            }
            Shape::Lblock => {
                let poly = self.lblock_polygon();
                let mut out = Vec::new();
                for y in [-b, b] {
                    out.extend(poly.iter().map(|v| ([v[0], y, v[1]], 3)));
                }
                out
            }
            Shape::Pocket | Shape::Drilled | Shape::Counterbore => {
                let t = if self.shape == Shape::Pocket {
                    c
                } else {
                    0.5 * c
                };
                let mut out: Vec<([f64; 3], usize)> = (0..8)
                    .map(|i| {
                        let s = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
                        ([s(0) * a, s(1) * b, s(2) * t], 3)
                    })
                    .collect();
                if self.shape == Shape::Pocket {
                    for z in [c, 0.0] {
                        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                            out.push(([sx * 0.5 * a, sy * 0.5 * b, z], 3));
                        }
                    }
                }
                out
            }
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
            Shape::Prism | Shape::Rhombus | Shape::Tetrahedron => {
                let planes = self.convex_planes();
                let verts = convex::vertices(&planes);
                convex::edges(&planes, &verts)
                    .into_iter()
                    .map(|(va, vb, i, j)| EdgeFeature {
                        curve: EdgeCurve::Segment {
                            a: verts[va].p,
                            b: verts[vb].p,
                        },
                        normals: (planes[i].0, planes[j].0),
                        convex: true,
                    })
                    .collect()
            }
            Shape::Lblock => self.prism_edges(&self.lblock_polygon()),
            Shape::Pocket => {
                let [a, b, c] = self.size.map(|s| 0.5 * s);
                let (px, py) = (0.5 * a, 0.5 * b);
                let mut out = self.prism_edges(&box_section(self.size));
                let seg = |p: [f64; 3], q: [f64; 3], n1: [f64; 3], n2: [f64; 3], convex: bool| {
                    EdgeFeature {
                        curve: EdgeCurve::Segment { a: p, b: q },
                        normals: (n1, n2),
                        convex,
                    }
                };
                let up = [0.0, 0.0, 1.0];
                for (z, convex) in [(c, true), (0.0, false)] {
                    for sy in [-1.0, 1.0] {
                        out.push(seg(
                            [-px, sy * py, z],
                            [px, sy * py, z],
                            up,
                            [0.0, -sy, 0.0],
                            convex,
                        ));
                    }
                    for sx in [-1.0, 1.0] {
                        out.push(seg(
                            [sx * px, -py, z],
                            [sx * px, py, z],
                            up,
                            [-sx, 0.0, 0.0],
                            convex,
                        ));
                    }
                }
                for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                    out.push(seg(
                        [sx * px, sy * py, 0.0],
                        [sx * px, sy * py, c],
                        [-sx, 0.0, 0.0],
                        [0.0, -sy, 0.0],
                        false,
                    ));
                }
                out
            }
            Shape::Drilled | Shape::Counterbore => {
                // The plate's half-thickness: half of C/2, as in `parts`.
                let t = 0.25 * self.size[2];
                let a = 0.5 * self.size[0];
                let mut out = self.prism_edges(&[[-a, -t], [a, -t], [a, t], [-a, t]]);
                for (cn, prof) in self.holes() {
                    let n = prof.len();
                    for (i, v) in prof.iter().enumerate() {
                        // Bottom rim: the cap faces down; every other vertex has a
                        // face looking up (top cap or bore floor). The hole walls'
                        // outward normal points at the axis. Only the bore's
                        // floor/wall edge (a vertex whose profile turns outward
                        // then up) is concave.
                        let cap = if i == 0 { -1.0 } else { 1.0 };
                        let convex = !(i > 0 && i + 1 < n && prof[i - 1][0] < v[0]);
                        out.push(circle_at(cn, v[0], v[1], cap, -1.0, convex));
                    }
                }
                out
            }
            Shape::Stack => {
                let p = self.stack_profile();
                (1..p.len() - 1)
                    .map(|i| {
                        // Convex where the profile turns left (counter-clockwise).
                        let (u, v, w) = (p[i - 1], p[i], p[i + 1]);
                        let turn = (v[0] - u[0]) * (w[1] - v[1]) - (v[1] - u[1]) * (w[0] - v[0]);
                        let cap = if v[1] == p[0][1] { -1.0 } else { 1.0 };
                        circle_at([0.0; 2], v[0], v[1], cap, 1.0, turn > 0.0)
                    })
                    .collect()
            }
            Shape::Sphere | Shape::Ellipsoid | Shape::Torus | Shape::Blob => Vec::new(),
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
    circle_at([0.0; 2], radius, z, cap_normal_z, 1.0, convex)
}

/// A circular edge about the axis through `center` between a face of normal
/// ±z and a cylindrical wall whose outward normal at the circle's point of
/// angle 0 is `wall_x`·x (+1 for a solid cylinder, −1 for a hole).
fn circle_at(
    center: [f64; 2],
    radius: f64,
    z: f64,
    cap_normal_z: f64,
    wall_x: f64,
    convex: bool,
) -> EdgeFeature {
    EdgeFeature {
        curve: EdgeCurve::Circle { radius, z, center },
        normals: ([0.0, 0.0, cap_normal_z], [wall_x, 0.0, 0.0]),
        convex,
    }
}

/// Distance from q to the axis-aligned box [lo, hi] (which may be flat).
fn dist_box(q: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> f64 {
    norm([0, 1, 2].map(|d| (lo[d] - q[d]).max(q[d] - hi[d]).max(0.0)))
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

/// Distance from `p` to a triangle (one implementation: [`crate::geom`]).
pub(crate) use crate::geom::point_triangle_distance as dist_point_triangle;
pub(crate) use crate::geom::{add, cross, dot, norm, scale, sub};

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
            sides: Some(6),
            angle_deg: Some(60.0),
            hole_radius: Some(0.2),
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
                let count: f64 = parts
                    .iter()
                    .map(|(part, sign)| if part.contains(p) { *sign } else { 0.0 })
                    .sum();
                let inside = g.signed_distance(p) < 0.0;
                assert_eq!(count, inside as usize as f64, "{shape} at {p:?}");
            }
        }
    }

    #[test]
    fn distances_are_exact_on_known_points_of_the_new_shapes() {
        // Pocket: A = B = C = 4 (half 2), pocket |x|,|y| ≤ 1, z ≥ 0.
        let g = geom(Shape::Pocket, [4.0, 4.0, 4.0]);
        assert!((g.signed_distance([0.0, 0.0, 0.5]) - 0.5).abs() < 1e-12);
        assert!((g.signed_distance([1.5, 0.0, 1.0]) + 0.5).abs() < 1e-12);
        assert!((g.signed_distance([0.0, 0.0, -0.5]) + 0.5).abs() < 1e-12);
        // Drilled: plate |z| ≤ 1, holes r 0.2 at (±1, ±1).
        let d = geom(Shape::Drilled, [4.0, 4.0, 4.0]);
        assert!((d.signed_distance([1.0, 1.0, 0.0]) - 0.2).abs() < 1e-12);
        assert!((d.signed_distance([1.3, 1.0, 0.0]) + 0.1).abs() < 1e-12);
        assert!((d.signed_distance([1.0, 1.0, 1.5]) - (0.5f64).hypot(0.2)).abs() < 1e-12);
        assert!((d.signed_distance([0.0, 0.0, 0.9]) + 0.1).abs() < 1e-12);
        // Counterbore: through-hole r 0.2 below z = 0, bore 0.4 above.
        let c = geom(Shape::Counterbore, [4.0, 4.0, 4.0]);
        assert!((c.signed_distance([0.3, 0.0, -0.5]) + 0.1).abs() < 1e-12);
        assert!((c.signed_distance([0.3, 0.0, 0.5]) - 0.1).abs() < 1e-12);
        assert!((c.signed_distance([0.3, 0.0, -0.05]) + 0.05).abs() < 1e-12);
        // Prism (hexagon of circumradius 2): apothem √3.
        let p = geom(Shape::Prism, [4.0, 4.0, 4.0]);
        assert!((p.signed_distance([0.0; 3]) + 3f64.sqrt()).abs() < 1e-12);
        let t = geom(Shape::Tetrahedron, [2.0, 2.0, 2.0]);
        assert!((t.signed_distance([0.0; 3]) + 1.0 / 3f64.sqrt()).abs() < 1e-12);
        let s = geom(Shape::Torus, [10.0, 10.0, 10.0]);
        assert!((s.signed_distance([3.25, 0.0, 0.0]) + 1.75).abs() < 1e-12);
    }

    #[test]
    fn convex_shapes_have_the_documented_features() {
        let count = |g: &Geometry| (g.corners().len(), g.edges().len());
        assert_eq!(count(&geom(Shape::Prism, [4.0; 3])), (12, 18));
        assert_eq!(count(&geom(Shape::Rhombus, [4.0; 3])), (8, 12));
        assert_eq!(count(&geom(Shape::Tetrahedron, [4.0; 3])), (4, 6));
        let mut g = geom(Shape::Prism, [4.0; 3]);
        g.sides = Some(8);
        let side = g
            .edges()
            .into_iter()
            .filter(|e| e.normals.0[2] == 0.0 && e.normals.1[2] == 0.0)
            .map(|e| e.dihedral_deg())
            .collect::<Vec<_>>();
        assert_eq!(side.len(), 8);
        assert!(side.iter().all(|d| (d - 135.0).abs() < 1e-9), "{side:?}");
        let t = geom(Shape::Tetrahedron, [4.0; 3]);
        for e in t.edges() {
            assert!((e.dihedral_deg() - (1.0f64 / 3.0).acos().to_degrees()).abs() < 1e-9);
        }
    }
}
