//! The sharp-edge graph against a `crease synth` ground truth (architecture §5):
//! the degree error, each true corner's distance to the nearest graph vertex of
//! degree ≥ 3, and the share of the true sharp-edge length that lies within half
//! a voxel of a sharp mesh edge.
//!
//! Distances in voxels are measured after τ, the map of the grid to the unit
//! grid (x/sx, y/sy, z/sz), as every distance of the paper is; on anisotropic
//! grids "half a voxel" is thus half a voxel along each axis. The truth's
//! polylines are sampled at most 0.05 voxel apart (midpoints of equal pieces,
//! each weighted by its world length); each sample looks up the sharp segments
//! near it in a spatial hash of unit cells, into which every segment was
//! inserted along its length with the search radius as margin.

use super::{DegreeCounts, SharpGraph};
use crate::error::{Error, Result};
use crate::synth::{ExpectedDegree, GroundTruth};
use serde::Serialize;
use std::collections::HashMap;

/// A true sharp edge counts as covered within this distance (voxels, after τ).
pub const COVER_RADIUS_VOXELS: f64 = 0.5;
/// Largest distance between two samples of a true edge (voxels).
const SAMPLE_STEP_VOXELS: f64 = 0.05;

/// One true corner and the graph vertex of degree ≥ 3 nearest to it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CornerMatch {
    /// The corner (world).
    pub position: [f64; 3],
    /// Sharp edges meeting at the true corner.
    pub edges: usize,
    /// The nearest graph vertex of degree ≥ 3 (world), if the graph has one.
    pub nearest: Option<[f32; 3]>,
    /// Its degree.
    pub nearest_degree: Option<u32>,
    /// Distance to it in world units.
    pub distance: Option<f64>,
    /// Distance to it in voxels (after τ); the nearest is chosen by this.
    pub distance_voxels: Option<f64>,
}

/// How a sharp-edge graph compares with the ground truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthComparison {
    /// Degree counts a perfect graph has.
    pub expected_degree: ExpectedDegree,
    /// The graph's degree counts.
    pub degree: DegreeCounts,
    /// deg1 + |deg3 − true3| + |deg>3 − true>3| (architecture §5).
    pub degree_error: u64,
    /// Every true corner with its nearest graph vertex of degree ≥ 3.
    pub corners: Vec<CornerMatch>,
    /// Largest corner distance (voxels); `None` without corners or such vertices.
    pub corner_distance_max_voxels: Option<f64>,
    /// Mean corner distance (voxels).
    pub corner_distance_mean_voxels: Option<f64>,
    /// Total length of the true sharp edges (world, as sampled).
    pub edge_length: f64,
    /// The part of it within [`COVER_RADIUS_VOXELS`] of a sharp mesh edge.
    pub edge_length_covered: f64,
    /// `edge_length_covered / edge_length`; `None` if the truth has no edges.
    pub edge_length_share: Option<f64>,
    /// The coverage radius used (voxels).
    pub cover_radius_voxels: f64,
}

/// Compares `graph` with `truth` (see the module comment). An error only if the
/// truth's spacing is not positive and finite.
pub fn compare_with_truth(graph: &SharpGraph, truth: &GroundTruth) -> Result<TruthComparison> {
    let tau = Tau::new(truth)?;
    let degrees = graph.vertex_degrees();
    let degree = DegreeCounts::from_degrees(&degrees);
    let corners = match_corners(graph, &degrees, truth, &tau);
    let dists: Vec<f64> = corners.iter().filter_map(|c| c.distance_voxels).collect();
    let (max, mean) = if dists.is_empty() {
        (None, None)
    } else {
        (
            Some(dists.iter().copied().fold(0.0, f64::max)),
            Some(dists.iter().sum::<f64>() / dists.len() as f64),
        )
    };
    let (length, covered) = edge_coverage(graph, truth, &tau);
    Ok(TruthComparison {
        expected_degree: truth.expected_degree,
        degree,
        degree_error: degree.degree_error(&truth.expected_degree),
        corners,
        corner_distance_max_voxels: max,
        corner_distance_mean_voxels: mean,
        edge_length: length,
        edge_length_covered: covered,
        edge_length_share: (length > 0.0).then(|| (covered / length).min(1.0)),
        cover_radius_voxels: COVER_RADIUS_VOXELS,
    })
}

/// τ: world → unit grid.
struct Tau {
    origin: [f64; 3],
    spacing: [f64; 3],
}

impl Tau {
    fn new(truth: &GroundTruth) -> Result<Self> {
        if !truth.spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(Error::input(
                "ground truth",
                format!("spacing {:?} must be three positive numbers", truth.spacing),
            ));
        }
        Ok(Tau {
            origin: truth.origin,
            spacing: truth.spacing,
        })
    }

    fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|d| (p[d] - self.origin[d]) / self.spacing[d])
    }

    fn apply32(&self, p: [f32; 3]) -> [f64; 3] {
        self.apply(p.map(f64::from))
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn len(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|d| a[d] + t * (b[d] - a[d]))
}

/// For each true corner, the nearest (after τ) graph vertex of degree ≥ 3.
fn match_corners(
    graph: &SharpGraph,
    degrees: &[u32],
    truth: &GroundTruth,
    tau: &Tau,
) -> Vec<CornerMatch> {
    let hubs: Vec<usize> = (0..degrees.len()).filter(|&i| degrees[i] >= 3).collect();
    truth
        .corners
        .iter()
        .map(|c| {
            let u = tau.apply(c.position);
            let best = hubs
                .iter()
                .map(|&i| (i, len(sub(tau.apply32(graph.positions[i]), u))))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            CornerMatch {
                position: c.position,
                edges: c.edges,
                nearest: best.map(|(i, _)| graph.positions[i]),
                nearest_degree: best.map(|(i, _)| degrees[i]),
                distance: best
                    .map(|(i, _)| len(sub(graph.positions[i].map(f64::from), c.position))),
                distance_voxels: best.map(|(_, d)| d),
            }
        })
        .collect()
}

/// (true edge length, the part within the cover radius of a sharp segment).
fn edge_coverage(graph: &SharpGraph, truth: &GroundTruth, tau: &Tau) -> (f64, f64) {
    let segments: Vec<([f64; 3], [f64; 3])> = graph
        .edges
        .iter()
        .map(|e| {
            (
                tau.apply32(graph.positions[e[0] as usize]),
                tau.apply32(graph.positions[e[1] as usize]),
            )
        })
        .collect();
    let index = SegmentIndex::new(segments, COVER_RADIUS_VOXELS);
    let (mut total, mut covered) = (0.0, 0.0);
    for edge in &truth.sharp_edges {
        for w in edge.polyline.windows(2) {
            let world = len(sub(w[1], w[0]));
            let (a, b) = (tau.apply(w[0]), tau.apply(w[1]));
            let pieces = (len(sub(b, a)) / SAMPLE_STEP_VOXELS).ceil().max(1.0);
            let n = pieces as u64;
            let hits = (0..n)
                .filter(|&k| {
                    index.within(lerp(a, b, (k as f64 + 0.5) / pieces), COVER_RADIUS_VOXELS)
                })
                .count();
            covered += world * hits as f64 / pieces;
            total += world;
        }
    }
    (total, covered)
}

/// Distance from `p` to the segment `a`–`b`.
fn point_segment_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    len(sub(p, lerp(a, b, t)))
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
            let pieces = len(sub(b, a)).ceil().clamp(1.0, 1e6) as u64;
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
                point_segment_distance(p, a, b) <= radius
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{ground_truth, Shape, SynthSpec};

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
