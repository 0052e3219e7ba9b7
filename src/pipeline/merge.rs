//! Between the selection and the final pass: the merge map built from the
//! selection, and the sink that counts sharp classes on their way out.

use super::*;

/// The merge map's entries, as the selection step hands them to the final
/// pass (and a slab run writes them to its work directory): what
/// [`MergeMap::from_pairs`] and [`MergeMap::with_moves`] build the map from.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct MergeEntries {
    /// (merged vertex, its target).
    pub(super) pairs: Vec<(u64, u64)>,
    /// (vertex, class it is written with).
    pub(super) classes: Vec<(u64, u8)>,
    /// (vertex, world position it is written at).
    pub(super) moved: Vec<(u64, [f32; 3])>,
}

impl MergeEntries {
    /// The merge map.
    pub(super) fn build(self) -> Result<MergeMap> {
        MergeMap::from_pairs(self.pairs, self.classes)?.with_moves(self.moved)
    }
}

/// The merge map's entries: every vertex of a covered cube → the covering
/// selected vertex; completed corners moved to their point, as corners;
/// unselected, uncovered candidates (if the selection lists them) moved back
/// to their crossing centroid, as smooth vertices.
pub(super) fn merge_entries(
    selection: &crate::sharp::select::Selection,
    near: &[NearCube],
    grid: &Grid,
) -> MergeEntries {
    let mut pairs = Vec::new();
    for c in near {
        if let Some(&target) = selection.cover.get(&c.key) {
            for id in c.first..c.first + c.n as u64 {
                if id != target {
                    pairs.push((id, target));
                }
            }
        }
    }
    let world = |&(id, u): &(u64, [f32; 3])| {
        let w = grid.world(u.map(f64::from));
        (id, [w[0] as f32, w[1] as f32, w[2] as f32])
    };
    let mut moved: Vec<(u64, [f32; 3])> = selection.moved.iter().map(world).collect();
    let mut classes: Vec<(u64, u8)> = moved
        .iter()
        .map(|m| (m.0, crate::mesh::CLASS_CORNER))
        .collect();
    for m in selection.unselected.iter().map(world) {
        classes.push((m.0, crate::mesh::CLASS_SMOOTH));
        moved.push(m);
    }
    MergeEntries {
        pairs,
        classes,
        moved,
    }
}

/// A world-space direction as a unit direction in τ-space (0 stays 0).
pub(super) fn unit_direction(grid: &Grid, d: [f64; 3]) -> [f32; 3] {
    let u = [0, 1, 2].map(|k| d[k] / grid.spacing[k]);
    let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    if n > 0.0 && n.is_finite() {
        u.map(|c| (c / n) as f32)
    } else {
        [0.0; 3]
    }
}

/// Counts sharp classes on their way to the real sink.
pub(super) struct ClassCounter<'a> {
    pub(super) inner: &'a mut dyn MeshSink,
    pub(super) edge: u64,
    pub(super) corner: u64,
}

impl MeshSink for ClassCounter<'_> {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.inner.begin(n_vertices, n_triangles)
    }
    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        match class {
            1 => self.edge += 1,
            2 => self.corner += 1,
            _ => {}
        }
        self.inner.vertex(pos, class)
    }
    fn triangle(&mut self, v: [u32; 3]) -> Result<()> {
        self.inner.triangle(v)
    }
    fn finish(&mut self) -> Result<()> {
        self.inner.finish()
    }
}
