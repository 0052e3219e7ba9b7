//! A reconstruction measured against its ground truth: the sharp-edge graph
//! ([`compare_graph`]: the paper's degree error, corner matching, recall and
//! spurious length) and the mesh itself ([`SurfaceScorer`]: surface distance
//! and folded triangles), against a [`Truth`] read from a `crease synth`
//! ground truth or a triangle mesh.
//!
//! The layer above both `mesh` (whose sharp-edge graph it scores) and `synth`
//! (whose [`GroundTruth`](crate::synth::GroundTruth) it reads), so neither
//! imports the other: `crease extract --truth`, `crease edges --truth`,
//! `crease compare`, the sweep's tables and the fidelity tests all score here.

mod surface;
mod truth;

pub use surface::{SurfaceScore, SurfaceScorer};
pub use truth::{
    compare_graph, compare_with_truth, CornerMatch, TrueCorner, TrueSurface, Truth,
    TruthComparison, COVER_RADIUS_VOXELS, MATCH_RADIUS_VOXELS, SPURIOUS_RADIUS_VOXELS,
    TRUTH_MESH_SHARP_ANGLE_DEG,
};
