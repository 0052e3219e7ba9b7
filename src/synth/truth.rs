//! [`GroundTruth`]: what a reconstruction of a synthetic volume should find, in
//! world coordinates, written as JSON by `crease synth --truth FILE.json`.
//!
//! * `corners`: position and number of incident sharp edges;
//! * `sharp_edges`: polylines (straight edges as their two end points, circles
//!   closed, segments ≤ 0.25 voxel of the smallest spacing), the dihedral angle of
//!   paper Section 2 (90° convex or concave, 109.47° on the octahedron), convexity
//!   and the true length;
//! * `expected_degree`: the degree counts a perfect SELECTIVEFINDSHARP graph has
//!   (architecture §5): no degree-1 vertices, one degree-3 vertex per corner with
//!   three edges, one degree->3 vertex per corner with more;
//! * `geometry`: the placed solid, so that [`GroundTruth::distance_to_surface`]
//!   can measure mesh accuracy after a round trip through the file.

use super::geometry::{norm, sub, EdgeCurve, Geometry};
use super::SynthSpec;
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// A corner of the solid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Corner {
    /// World position.
    pub position: [f64; 3],
    /// Number of sharp edges meeting there.
    pub edges: usize,
}

/// A sharp edge of the solid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SharpEdge {
    /// World points along the edge; a closed curve repeats its first point last.
    pub polyline: Vec<[f64; 3]>,
    /// True for closed curves (circles).
    pub closed: bool,
    /// Dihedral angle ∠(η₁, −η₂) of paper Section 2, degrees.
    pub dihedral_deg: f64,
    /// True if the solid is convex across the edge.
    pub convex: bool,
    /// Length of the true curve (world units).
    pub length: f64,
}

/// Degree counts of a perfect sharp-edge graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExpectedDegree {
    /// Vertices of degree 1: always 0 on a closed solid.
    #[serde(rename = "1")]
    pub deg1: usize,
    /// Vertices of degree 3: the corners with three incident edges.
    #[serde(rename = "3")]
    pub deg3: usize,
    /// Vertices of degree > 3: the corners with more.
    #[serde(rename = "gt3")]
    pub gt3: usize,
}

/// Everything known about a synthetic volume's true geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The solid's name (`box`, `block`, ...).
    pub shape: String,
    /// (BG + MAT)/2: its level set of the blurred density is the true surface on
    /// flat faces; on a curved side of radius R it lies ≈ σ²/(2R) inside.
    pub isovalue: f64,
    /// (background, material) densities.
    pub range: [f64; 2],
    /// Grid size.
    pub dims: [usize; 3],
    /// Voxel spacing.
    pub spacing: [f64; 3],
    /// World position of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Sample type.
    pub dtype: String,
    /// σ of the point spread in voxels of the smallest spacing, and in world units.
    pub blur_voxels: f64,
    /// σ in world units.
    pub sigma_world: f64,
    /// Noise amplitude (uniform in [−noise, noise]) and its seed.
    pub noise: f64,
    /// Noise seed.
    pub seed: u64,
    /// The placed solid (shape, size, centre, rotation).
    pub geometry: Geometry,
    /// Corners.
    pub corners: Vec<Corner>,
    /// Sharp edges.
    pub sharp_edges: Vec<SharpEdge>,
    /// Degree counts a perfect reconstruction's sharp-edge graph has.
    pub expected_degree: ExpectedDegree,
}

/// The ground truth of the volume `spec` describes.
pub fn ground_truth(spec: &SynthSpec) -> GroundTruth {
    let geometry = spec.geometry();
    let frame = &geometry.frame;
    let corners: Vec<Corner> = geometry
        .corners()
        .into_iter()
        .map(|(q, edges)| Corner {
            position: frame.to_world(q),
            edges,
        })
        .collect();
    let max_seg = 0.25 * spec.spacing[0].min(spec.spacing[1]).min(spec.spacing[2]);
    let sharp_edges = geometry
        .edges()
        .iter()
        .map(|e| {
            let (polyline, closed, length) = match e.curve {
                EdgeCurve::Segment { a, b } => (
                    vec![frame.to_world(a), frame.to_world(b)],
                    false,
                    norm(sub(b, a)),
                ),
                EdgeCurve::Circle {
                    radius,
                    z,
                    center: [cx, cy],
                } => {
                    let len = 2.0 * std::f64::consts::PI * radius;
                    let n = ((len / max_seg).ceil() as usize).max(16);
                    let pts = (0..=n)
                        .map(|i| {
                            let a = 2.0 * std::f64::consts::PI * (i % n) as f64 / n as f64;
                            frame.to_world([cx + radius * a.cos(), cy + radius * a.sin(), z])
                        })
                        .collect();
                    (pts, true, len)
                }
            };
            SharpEdge {
                polyline,
                closed,
                dihedral_deg: e.dihedral_deg(),
                convex: e.convex,
                length,
            }
        })
        .collect();
    let expected_degree = ExpectedDegree {
        deg1: 0,
        deg3: corners.iter().filter(|c| c.edges == 3).count(),
        gt3: corners.iter().filter(|c| c.edges > 3).count(),
    };
    GroundTruth {
        shape: spec.shape.name().to_string(),
        isovalue: spec.isovalue(),
        range: spec.range(),
        dims: spec.dims,
        spacing: spec.spacing,
        origin: spec.origin,
        dtype: spec.dtype.name().to_string(),
        blur_voxels: spec.blur,
        sigma_world: spec.sigma_world(),
        noise: spec.noise,
        seed: spec.seed,
        geometry,
        corners,
        sharp_edges,
        expected_degree,
    }
}

impl GroundTruth {
    /// Distance from a world point to the surface of the unblurred solid.
    pub fn distance_to_surface(&self, p: [f64; 3]) -> f64 {
        self.geometry.distance_to_surface(p)
    }

    /// Signed distance to the unblurred solid's surface (negative inside).
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        self.geometry.signed_distance(p)
    }

    /// Total length of the sharp edges.
    pub fn total_edge_length(&self) -> f64 {
        self.sharp_edges.iter().map(|e| e.length).sum()
    }

    /// The truth as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses a truth file's text; `path` names it in the error.
    pub fn from_json(text: &str, path: &str) -> Result<Self> {
        serde_json::from_str(text)
            .map_err(|e| Error::input(path, format!("not a crease ground-truth file: {e}")))
    }

    /// Reads a truth file written by [`GroundTruth::write`].
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let p = path.as_ref();
        let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
        Self::from_json(&text, &p.display().to_string())
    }

    /// Writes the truth as JSON, atomically (a temporary file renamed into place).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let p = path.as_ref();
        let mut f = AtomicFile::create(p)?;
        f.write_all(self.to_json().as_bytes())
            .map_err(|e| Error::io(p, e))?;
        f.write_all(b"\n").map_err(|e| Error::io(p, e))?;
        f.commit()
    }
}
