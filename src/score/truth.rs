//! The sharp-edge graph against a ground truth (architecture §5): a `crease
//! synth` truth (`.json`) or a triangle mesh (`.obj`, `.ply`, `.stl`: a CAD
//! part, see `truth_mesh.rs`).
//!
//! * the paper's degree error |deg1 − true1| + |deg3 − true3| + |deg>3 − true>3|
//!   (true1 = 0 for a closed synth solid, which makes it deg1 + …);
//! * each true corner's distance to the nearest graph vertex of its kind (degree
//!   ≥ 3, or degree 1 for a true end), and a one-to-one matching within
//!   [`MATCH_RADIUS_VOXELS`]: all (corner, vertex) pairs that close, closest
//!   first, each corner and vertex used once — so a false degree-3 vertex far
//!   from a missing corner does not cancel it as it does in the degree error;
//!   graph vertices of degree ≠ 2 left unmatched are counted;
//! * recall: the share of the true sharp-edge length within
//!   [`COVER_RADIUS_VOXELS`] of a sharp mesh edge; and precision: the graph's
//!   edge length farther than [`SPURIOUS_RADIUS_VOXELS`] from every true sharp
//!   edge (spurious), absolute and as a share of the graph's length.
//!
//! Distances in voxels are measured after τ, the map of the grid to the unit
//! grid (x/sx, y/sy, z/sz), as every distance of the paper is; on anisotropic
//! grids "half a voxel" is thus half a voxel along each axis. Lengths are
//! world lengths. Polylines are sampled at most 0.05 voxel apart (midpoints of
//! equal pieces, each weighted by its world length); each sample looks up the
//! segments near it in a spatial hash of unit cells, into which every segment
//! was inserted along its length with the search radius as margin.

use crate::error::{Error, Result};
use crate::geom::{cross, dot, norm, segment_distance, sub};
use crate::mesh::sharp_edges::{
    DegreeCounts, MeshData, SharpEdgeFinder, SharpEdgeParams, SharpGraph, TruthMesh, VoxelFrame,
};
use crate::synth::{ExpectedDegree, Geometry, GroundTruth};
use serde::Serialize;
use std::collections::HashMap;
use std::path::Path;

/// A true sharp edge counts as covered within this distance (voxels, after τ).
pub const COVER_RADIUS_VOXELS: f64 = 0.5;
/// A graph vertex matches a true corner within this distance (voxels, after τ).
pub const MATCH_RADIUS_VOXELS: f64 = 0.5;
/// A graph edge is spurious farther than this from every true sharp edge.
pub const SPURIOUS_RADIUS_VOXELS: f64 = 0.5;
/// Largest distance between two samples of a polyline (voxels).
const SAMPLE_STEP_VOXELS: f64 = 0.05;
/// Dihedral angle below which an edge of a truth mesh is sharp (the paper's).
pub const TRUTH_MESH_SHARP_ANGLE_DEG: f64 = 140.0;

/// A true corner, or the free end of a true sharp edge (`edges` = 1).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrueCorner {
    /// World position.
    pub position: [f64; 3],
    /// Sharp edges meeting there.
    pub edges: usize,
}

/// The true surface a mesh is measured against.
#[derive(Clone, Debug)]
pub enum TrueSurface {
    /// A `crease synth` solid with its exact signed distance (world units).
    Solid(Geometry),
    /// A triangle mesh in τ space.
    Mesh(TruthMesh),
}

/// Everything a reconstruction is scored against, from either kind of truth.
#[derive(Clone, Debug)]
pub struct Truth {
    /// `synth` or `mesh`.
    pub kind: &'static str,
    /// τ of the volume.
    pub frame: VoxelFrame,
    /// Corners (and, for a mesh truth, free ends of sharp edges).
    pub corners: Vec<TrueCorner>,
    /// Sharp edges as world polylines.
    pub sharp_edges: Vec<Vec<[f64; 3]>>,
    /// Degree counts a perfect graph has.
    pub expected_degree: ExpectedDegree,
    /// The true surface.
    pub surface: TrueSurface,
}

impl Truth {
    /// The truth of a `crease synth` volume (τ from the truth's own grid).
    pub fn from_ground_truth(t: &GroundTruth) -> Result<Self> {
        Ok(Truth {
            kind: "synth",
            frame: VoxelFrame::new(t.origin, t.spacing)?,
            corners: t
                .corners
                .iter()
                .map(|c| TrueCorner {
                    position: c.position,
                    edges: c.edges,
                })
                .collect(),
            sharp_edges: t.sharp_edges.iter().map(|e| e.polyline.clone()).collect(),
            expected_degree: t.expected_degree,
            surface: TrueSurface::Solid(t.geometry.clone()),
        })
    }

    /// The truth of a triangle mesh measured on the grid `frame`: its sharp
    /// edges are its edges with a dihedral angle below 140° (FINDSHARP), its
    /// corners the vertices where that graph has degree ≠ 2 (degree 1: a sharp
    /// edge ending in a smooth blend), its surface the mesh.
    pub fn from_mesh(mesh: &MeshData, frame: VoxelFrame) -> Result<Self> {
        let mut f = SharpEdgeFinder::new(SharpEdgeParams {
            sharp_angle_deg: TRUTH_MESH_SHARP_ANGLE_DEG,
            selective: false,
            ..SharpEdgeParams::default()
        })?;
        f.start(mesh.vertices.len() as u64, mesh.triangles.len() as u64)?;
        for v in &mesh.vertices {
            f.add_vertex(v.map(|c| c as f32), 0)?;
        }
        f.add_triangles(&mesh.triangles)?;
        let g = f.finish_graph()?;
        let world = |i: u32| mesh.vertices[g.source_ids[i as usize] as usize];
        let degrees = g.vertex_degrees();
        let corners: Vec<TrueCorner> = (0..degrees.len())
            .filter(|&i| degrees[i] != 2 && degrees[i] > 0)
            .map(|i| TrueCorner {
                position: world(i as u32),
                edges: degrees[i] as usize,
            })
            .collect();
        let d = DegreeCounts::from_degrees(&degrees);
        Ok(Truth {
            kind: "mesh",
            frame,
            corners,
            sharp_edges: g
                .edges
                .iter()
                .map(|e| vec![world(e[0]), world(e[1])])
                .collect(),
            expected_degree: ExpectedDegree {
                deg1: d.deg1 as usize,
                deg3: d.deg3 as usize,
                gt3: d.gt3 as usize,
            },
            surface: TrueSurface::Mesh(TruthMesh::new(mesh, &frame)),
        })
    }

    /// Reads `--truth PATH`: a `crease synth` `.json`, or a mesh (`.obj`,
    /// `.ply`, `.stl`), which needs the volume's `frame` (a usage error
    /// naming `how` — how to give the voxel size — otherwise).
    pub fn read(path: &Path, frame: Option<VoxelFrame>, how: &str) -> Result<Self> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "json" => Self::from_ground_truth(&GroundTruth::read(path)?),
            "obj" | "ply" | "stl" => {
                let frame = frame.ok_or_else(|| {
                    Error::Usage(format!(
                        "--truth {}: a mesh truth is measured in voxels, so it needs the                          voxel size: {how}",
                        path.display()
                    ))
                })?;
                Self::from_mesh(&MeshData::read(path)?, frame)
            }
            _ => Err(Error::Usage(format!(
                "--truth {}: give a `crease synth --truth` .json or a mesh (.obj, .ply, .stl)",
                path.display()
            ))),
        }
    }

    /// How surface distances are measured, for the report.
    pub fn distance_units(&self) -> &'static str {
        match self.surface {
            TrueSurface::Solid(_) => "world distance / smallest spacing",
            TrueSurface::Mesh(_) => "voxels after tau (per-axis)",
        }
    }

    /// Distance (voxels, see [`Truth::distance_units`]) from a world point to
    /// the true surface.
    pub fn surface_distance_voxels(&self, p: [f64; 3]) -> f64 {
        match &self.surface {
            TrueSurface::Solid(g) => g.signed_distance(p).abs() / self.frame.min_spacing(),
            TrueSurface::Mesh(m) => m
                .nearest(self.frame.apply(p))
                .map_or(f64::INFINITY, |(d, _)| d),
        }
    }

    /// True if the triangle `t` (world, right-hand normal) faces against the
    /// true outward normal at its centroid: the signed distance's gradient by
    /// central differences (synth; world space), or the nearest truth
    /// triangle's normal (mesh; τ space). `None` for a zero-area triangle.
    pub fn folded(&self, t: [[f64; 3]; 3]) -> Option<bool> {
        let c = [0, 1, 2].map(|d| (t[0][d] + t[1][d] + t[2][d]) / 3.0);
        match &self.surface {
            TrueSurface::Solid(g) => {
                let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
                if norm(n) == 0.0 {
                    return None;
                }
                let h = 0.05 * self.frame.min_spacing();
                let grad = [0, 1, 2].map(|d| {
                    let (mut a, mut b) = (c, c);
                    a[d] += h;
                    b[d] -= h;
                    g.signed_distance(a) - g.signed_distance(b)
                });
                Some(dot(n, grad) < 0.0)
            }
            TrueSurface::Mesh(m) => {
                let u = t.map(|p| self.frame.apply(p));
                let n = cross(sub(u[1], u[0]), sub(u[2], u[0]));
                if norm(n) == 0.0 {
                    return None;
                }
                let (_, k) = m.nearest(self.frame.apply(c))?;
                Some(dot(n, m.normal(k)) < 0.0)
            }
        }
    }
}

/// One true corner, the graph vertex of its kind nearest to it, and whether
/// the one-to-one matching paired them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CornerMatch {
    /// The corner (world).
    pub position: [f64; 3],
    /// Sharp edges meeting at the true corner (1: a free end).
    pub edges: usize,
    /// The nearest graph vertex of degree ≥ 3 (degree 1 for a free end), world.
    pub nearest: Option<[f32; 3]>,
    /// Its degree.
    pub nearest_degree: Option<u32>,
    /// Distance to it in world units.
    pub distance: Option<f64>,
    /// Distance to it in voxels (after τ); the nearest is chosen by this.
    pub distance_voxels: Option<f64>,
    /// Distance (voxels) to the vertex the matching gave it, if any.
    pub matched_distance_voxels: Option<f64>,
}

/// How a sharp-edge graph (and, when scored, the mesh) compares with the truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthComparison {
    /// `synth` or `mesh`.
    pub truth_kind: String,
    /// Degree counts a perfect graph has.
    pub expected_degree: ExpectedDegree,
    /// The graph's degree counts.
    pub degree: DegreeCounts,
    /// |deg1 − true1| + |deg3 − true3| + |deg>3 − true>3| (architecture §5).
    pub degree_error: u64,
    /// Every true corner with its nearest graph vertex of its kind.
    pub corners: Vec<CornerMatch>,
    /// Largest nearest-corner distance (voxels); `None` without corners or such vertices.
    pub corner_distance_max_voxels: Option<f64>,
    /// Mean nearest-corner distance (voxels).
    pub corner_distance_mean_voxels: Option<f64>,
    /// True corners matched one-to-one within [`MATCH_RADIUS_VOXELS`].
    pub corners_matched: usize,
    /// True corners left without a match.
    pub corners_missed: usize,
    /// Graph vertices of degree ≠ 2 not matched to a true corner.
    pub unmatched_graph_vertices: usize,
    /// The matching radius (voxels).
    pub match_radius_voxels: f64,
    /// Total length of the true sharp edges (world, as sampled).
    pub edge_length: f64,
    /// The part of it within [`COVER_RADIUS_VOXELS`] of a sharp mesh edge.
    pub edge_length_covered: f64,
    /// `edge_length_covered / edge_length`; `None` if the truth has no edges.
    pub edge_length_share: Option<f64>,
    /// The coverage radius used (voxels).
    pub cover_radius_voxels: f64,
    /// Total length of the graph's edges (world).
    pub graph_edge_length: f64,
    /// The part of it farther than [`SPURIOUS_RADIUS_VOXELS`] from every true sharp edge.
    pub spurious_edge_length: f64,
    /// `spurious_edge_length / graph_edge_length`; `None` for an empty graph.
    pub spurious_edge_share: Option<f64>,
    /// The spurious radius used (voxels).
    pub spurious_radius_voxels: f64,
    /// Distance of the mesh to the true surface and folded triangles, when the
    /// mesh's triangles were scored (`crease extract`, `crease edges`, `compare`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<super::surface::SurfaceScore>,
}

/// Compares `graph` with a `crease synth` truth (see the module comment). An
/// error only if the truth's spacing is not positive and finite.
pub fn compare_with_truth(graph: &SharpGraph, truth: &GroundTruth) -> Result<TruthComparison> {
    Ok(compare_graph(graph, &Truth::from_ground_truth(truth)?))
}

/// Compares `graph` with `truth` (see the module comment); no surface score.
pub fn compare_graph(graph: &SharpGraph, truth: &Truth) -> TruthComparison {
    let tau = &truth.frame;
    let degrees = graph.vertex_degrees();
    let degree = DegreeCounts::from_degrees(&degrees);
    let corners = match_corners(graph, &degrees, truth);
    let dists: Vec<f64> = corners.iter().filter_map(|c| c.distance_voxels).collect();
    let (max, mean) = if dists.is_empty() {
        (None, None)
    } else {
        (
            Some(dists.iter().copied().fold(0.0, f64::max)),
            Some(dists.iter().sum::<f64>() / dists.len() as f64),
        )
    };
    let matched = corners
        .iter()
        .filter(|c| c.matched_distance_voxels.is_some())
        .count();
    let odd = degrees.iter().filter(|&&d| d != 0 && d != 2).count();
    let graph_segments: Vec<([f64; 3], [f64; 3])> = graph
        .edges
        .iter()
        .map(|e| {
            (
                graph.positions[e[0] as usize].map(f64::from),
                graph.positions[e[1] as usize].map(f64::from),
            )
        })
        .collect();
    let truth_segments: Vec<([f64; 3], [f64; 3])> = truth
        .sharp_edges
        .iter()
        .flat_map(|p| p.windows(2).map(|w| (w[0], w[1])))
        .collect();
    let (length, covered) = near_length(&truth_segments, &graph_segments, tau, COVER_RADIUS_VOXELS);
    let (graph_length, near) = near_length(
        &graph_segments,
        &truth_segments,
        tau,
        SPURIOUS_RADIUS_VOXELS,
    );
    let spurious = (graph_length - near).max(0.0);
    TruthComparison {
        truth_kind: truth.kind.to_string(),
        expected_degree: truth.expected_degree,
        degree,
        degree_error: degree.degree_error(&truth.expected_degree),
        corners,
        corner_distance_max_voxels: max,
        corner_distance_mean_voxels: mean,
        corners_matched: matched,
        corners_missed: truth.corners.len() - matched,
        unmatched_graph_vertices: odd - matched,
        match_radius_voxels: MATCH_RADIUS_VOXELS,
        edge_length: length,
        edge_length_covered: covered,
        edge_length_share: (length > 0.0).then(|| (covered / length).min(1.0)),
        cover_radius_voxels: COVER_RADIUS_VOXELS,
        graph_edge_length: graph_length,
        spurious_edge_length: spurious,
        spurious_edge_share: (graph_length > 0.0).then(|| (spurious / graph_length).min(1.0)),
        spurious_radius_voxels: SPURIOUS_RADIUS_VOXELS,
        surface: None,
    }
}

// Scoring against a truth is this layer's, not the mesh layer's: the degree
// error and the report's truth fields are methods on the mesh layer's types
// defined here, so `mesh` needs no truth type.
impl DegreeCounts {
    /// The degree error of architecture §5, |deg1 − true1| + |deg3 − true3| +
    /// |deg>3 − true>3|: true1 is 0 for a closed solid (`crease synth`), so
    /// this is the paper's deg1 + |deg3 − true3| + |deg>3 − true>3|; a mesh
    /// truth whose sharp edges end in a smooth blend has true1 > 0.
    pub fn degree_error(&self, expected: &ExpectedDegree) -> u64 {
        self.deg1.abs_diff(expected.deg1 as u64)
            + self.deg3.abs_diff(expected.deg3 as u64)
            + self.gt3.abs_diff(expected.gt3 as u64)
    }
}

impl SharpGraph {
    /// The report's `sharp_graph` object (architecture §3), with the truth
    /// comparison when there is one.
    pub fn report_json(&self, truth: Option<&TruthComparison>) -> serde_json::Value {
        let mut v = serde_json::json!({
            "sharp_angle_deg": self.sharp_angle_deg,
            "selective": self.selective,
            "triangles_cut": self.cut_triangles,
            "edges": self.edges.len(),
            "vertices": self.positions.len(),
            "degree": self.degrees(),
            "mesh_edges": self.mesh,
        });
        if let Some(t) = truth {
            v["degree_error"] = t.degree_error.into();
            v["truth"] = serde_json::to_value(t).unwrap_or_default();
        }
        v
    }
}

fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|d| a[d] + t * (b[d] - a[d]))
}

/// A true corner's kind of graph vertex: degree 1 for a free end, else ≥ 3.
fn same_kind(corner_edges: usize, degree: u32) -> bool {
    if corner_edges == 1 {
        degree == 1
    } else {
        degree >= 3
    }
}

/// For each true corner, the nearest (after τ) graph vertex of its kind, and
/// the greedy one-to-one matching within [`MATCH_RADIUS_VOXELS`].
fn match_corners(graph: &SharpGraph, degrees: &[u32], truth: &Truth) -> Vec<CornerMatch> {
    let tau = &truth.frame;
    let odd: Vec<usize> = (0..degrees.len())
        .filter(|&i| degrees[i] != 0 && degrees[i] != 2)
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    let mut out: Vec<CornerMatch> = truth
        .corners
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let u = tau.apply(c.position);
            let mut best: Option<(usize, f64)> = None;
            for &i in odd.iter().filter(|&&i| same_kind(c.edges, degrees[i])) {
                let d = norm(sub(tau.apply32(graph.positions[i]), u));
                if d <= MATCH_RADIUS_VOXELS {
                    pairs.push((d, ci, i));
                }
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((i, d));
                }
            }
            CornerMatch {
                position: c.position,
                edges: c.edges,
                nearest: best.map(|(i, _)| graph.positions[i]),
                nearest_degree: best.map(|(i, _)| degrees[i]),
                distance: best
                    .map(|(i, _)| norm(sub(graph.positions[i].map(f64::from), c.position))),
                distance_voxels: best.map(|(_, d)| d),
                matched_distance_voxels: None,
            }
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; degrees.len()];
    for (d, ci, vi) in pairs {
        if out[ci].matched_distance_voxels.is_none() && !used[vi] {
            out[ci].matched_distance_voxels = Some(d);
            used[vi] = true;
        }
    }
    out
}

/// (world length of `segments`, the part of it within `radius` voxels of one
/// of `targets`), all after τ.
fn near_length(
    segments: &[([f64; 3], [f64; 3])],
    targets: &[([f64; 3], [f64; 3])],
    tau: &VoxelFrame,
    radius: f64,
) -> (f64, f64) {
    let index = SegmentIndex::new(
        targets
            .iter()
            .map(|&(a, b)| (tau.apply(a), tau.apply(b)))
            .collect(),
        radius,
    );
    let (mut total, mut near) = (0.0, 0.0);
    for &(wa, wb) in segments {
        let world = norm(sub(wb, wa));
        let (a, b) = (tau.apply(wa), tau.apply(wb));
        let pieces = (norm(sub(b, a)) / SAMPLE_STEP_VOXELS).ceil().max(1.0);
        let n = pieces as u64;
        let hits = (0..n)
            .filter(|&k| index.within(lerp(a, b, (k as f64 + 0.5) / pieces), radius))
            .count();
        near += world * hits as f64 / pieces;
        total += world;
    }
    (total, near)
}

/// A spatial hash of segments in unit cells: a query looks at one cell only.
struct SegmentIndex {
    segments: Vec<([f64; 3], [f64; 3])>,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl SegmentIndex {
    /// Indexes `segments` for queries of radius up to `radius`: each segment is
    /// cut into pieces of at most one cell, and every piece goes into the cells
    /// its bounding box, grown by `radius`, touches.
    fn new(segments: Vec<([f64; 3], [f64; 3])>, radius: f64) -> Self {
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (i, &(a, b)) in segments.iter().enumerate() {
            let pieces = norm(sub(b, a)).ceil().clamp(1.0, 1e6) as u64;
            for k in 0..pieces {
                let p = lerp(a, b, k as f64 / pieces as f64);
                let q = lerp(a, b, (k + 1) as f64 / pieces as f64);
                let lo = [0, 1, 2].map(|d| (p[d].min(q[d]) - radius).floor() as i64);
                let hi = [0, 1, 2].map(|d| (p[d].max(q[d]) + radius).floor() as i64);
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            let list = cells.entry([x, y, z]).or_default();
                            if list.last() != Some(&(i as u32)) {
                                list.push(i as u32);
                            }
                        }
                    }
                }
            }
        }
        SegmentIndex { segments, cells }
    }

    /// True if some segment passes within `radius` of `p` (`radius` no larger
    /// than the one indexed for).
    fn within(&self, p: [f64; 3], radius: f64) -> bool {
        let cell = p.map(|c| c.floor() as i64);
        self.cells.get(&cell).is_some_and(|list| {
            list.iter().any(|&i| {
                let (a, b) = self.segments[i as usize];
                segment_distance(p, a, b) <= radius
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{ground_truth, Shape, SynthSpec};

    #[test]
    fn degree_error_is_the_architecture_formula() {
        let c = DegreeCounts {
            deg1: 2,
            deg2: 100,
            deg3: 5,
            gt3: 1,
        };
        let e = ExpectedDegree {
            deg1: 0,
            deg3: 8,
            gt3: 0,
        };
        assert_eq!(c.degree_error(&e), 2 + 3 + 1);
    }

    /// A graph whose edges follow the truth's polylines, shifted by `offset`.
    fn graph_along(truth: &GroundTruth, offset: [f32; 3], skip_every: usize) -> SharpGraph {
        let mut positions = Vec::new();
        let mut edges = Vec::new();
        for (e_i, e) in truth.sharp_edges.iter().enumerate() {
            if skip_every > 0 && e_i % skip_every == 0 {
                continue;
            }
            let base = positions.len() as u32;
            for p in &e.polyline {
                positions.push([0, 1, 2].map(|d| p[d] as f32 + offset[d]));
            }
            for k in 1..e.polyline.len() as u32 {
                edges.push([base + k - 1, base + k]);
            }
        }
        let n = positions.len();
        SharpGraph {
            sharp_angle_deg: 140.0,
            selective: true,
            cut_triangles: false,
            positions,
            classes: vec![1; n],
            source_ids: (0..n as u32).collect(),
            edges,
            mesh: Default::default(),
        }
    }

    fn box_truth() -> GroundTruth {
        ground_truth(&SynthSpec {
            shape: Shape::Box,
            dims: [32, 32, 24],
            spacing: [1.0, 1.0, 1.5],
            rotate_deg: [30.0, 20.0, 10.0],
            ..SynthSpec::default()
        })
    }

    #[test]
    fn coverage_is_full_on_the_truth_and_none_two_voxels_away() {
        let truth = box_truth();
        let on = compare_with_truth(&graph_along(&truth, [0.0; 3], 0), &truth).unwrap();
        let share = on.edge_length_share.unwrap();
        assert!((share - 1.0).abs() < 1e-9, "{share}");
        assert!((on.edge_length - truth.total_edge_length()).abs() < 1e-6);
        // Two voxels along each axis: only where an edge runs almost along the
        // shift (none does on this rotated box) would it stay covered.
        let off = compare_with_truth(&graph_along(&truth, [2.0, 2.0, 3.0], 0), &truth).unwrap();
        assert!(
            off.edge_length_share.unwrap() < 0.02,
            "{:?}",
            off.edge_length_share
        );
        // A third of the edges missing: about a third of the length uncovered.
        let part = compare_with_truth(&graph_along(&truth, [0.0; 3], 3), &truth).unwrap();
        let s = part.edge_length_share.unwrap();
        assert!(s > 0.55 && s < 0.8, "{s}");
    }

    #[test]
    fn corners_are_matched_to_hubs_only() {
        let truth = box_truth();
        // Separate polylines: every vertex has degree ≤ 2, so no corner matches.
        let g = graph_along(&truth, [0.0; 3], 0);
        let c = compare_with_truth(&g, &truth).unwrap();
        assert_eq!(c.degree.deg3, 0);
        assert!(c.corners.iter().all(|m| m.nearest.is_none()));
        assert_eq!(c.corner_distance_max_voxels, None);
        // The graph's ends are deg-1 vertices at the 8 corners (3 each).
        assert_eq!(c.degree.deg1, 24);
        assert_eq!(c.degree_error, 24 + 8);
        // One hub at a corner: it is every corner's nearest.
        let mut g = g;
        let p = truth.corners[0].position.map(|x| x as f32);
        g.positions.extend([
            p,
            [p[0] + 1.0, p[1], p[2]],
            [p[0], p[1] + 1.0, p[2]],
            [p[0], p[1], p[2] + 1.0],
        ]);
        let h = g.positions.len() as u32 - 4;
        g.edges.extend([[h, h + 1], [h, h + 2], [h, h + 3]]);
        let c = compare_with_truth(&g, &truth).unwrap();
        assert_eq!(c.degree.deg3, 1);
        assert!(c.corners[0].distance_voxels.unwrap() < 1e-5);
        assert_eq!(c.corners[0].nearest_degree, Some(3));
        assert!(c.corner_distance_max_voxels.unwrap() > 10.0);
    }

    #[test]
    fn segment_index_finds_only_near_segments() {
        let idx = SegmentIndex::new(vec![([0.0, 0.0, 0.0], [10.0, 3.0, 0.0])], 0.5);
        assert!(idx.within([5.0, 1.5, 0.4], 0.5));
        assert!(!idx.within([5.0, 1.5, 0.6], 0.5));
        assert!(idx.within([10.3, 3.0, 0.0], 0.5));
        assert!(!idx.within([10.6, 3.0, 0.0], 0.5));
        let empty = SegmentIndex::new(Vec::new(), 0.5);
        assert!(!empty.within([0.0; 3], 0.5));
    }
}
