//! A sharp candidate: what MERGESHARP's streaming pass records for a cube
//! whose vertex is a sharp edge or corner, and the cube's linear key. Both the
//! selection (`select.rs`) and corner completion (`corners.rs`) work on these,
//! so they sit in a file of their own that imports neither.

/// A cube's sharp vertex, as the selection needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SharpCandidate {
    /// Global id of the cube's (single) vertex.
    pub vertex: u64,
    /// Cube index (its lowest corner).
    pub cube: [u32; 3],
    /// True for a corner (3 large singular values), false for an edge (2).
    pub corner: bool,
    /// τ-space L∞ distance of the point from the cube centre.
    pub linf: f32,
    /// The point in unit-grid (τ-space) coordinates.
    pub unit_pos: [f32; 3],
    /// For an edge: the edge's unit direction in τ-space; 0 for a corner.
    pub edge_dir: [f32; 3],
    /// The centroid of the cube's bipolar-edge crossings (τ-space): where the
    /// vertex goes if it is neither selected nor merged (see
    /// [`Selection::unselected`](super::select::Selection::unselected)).
    pub centroid: [f32; 3],
}

/// Linear key of a cube in a grid of `dims` vertices.
pub fn cube_key(cube: [u32; 3], dims: [usize; 3]) -> u64 {
    let (nx, ny) = (dims[0] as u64, dims[1] as u64);
    cube[0] as u64 + nx * (cube[1] as u64 + ny * cube[2] as u64)
}
