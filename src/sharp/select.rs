//! Selection of sharp vertices and the merge map (MERGESHARP's second and fourth
//! steps, paper Section 5).
//!
//! In: the [`SharpVertexTable`], a compact list of every cube whose vertex
//! MERGESHARP classed as a sharp edge or corner (gathered during the streaming
//! pass; small, because sharp features are curves). Out: a [`Selection`]: the
//! selected vertices, and for every cube covered by a selected cube the vertex
//! its own vertices merge into.
//!
//! Greedy, global, deterministic: corners before edges; within a class, vertices
//! closer to their cube centre (τ-space L∞) first; ties by cube index. A selected
//! cube covers its 26 neighbours; a covered cube is never selected, and is merged
//! into the first cube that covered it. A candidate is skipped when
//! * its cube touches the grid boundary (the surface may be open there),
//! * its point lies farther than `max_linf` from its cube centre,
//! * its point lies inside a cube already covered by another selected cube —
//!   then the candidate's cube joins that vertex's cover (if it is within three
//!   cubes and two slabs of it), so no smooth vertex is left on the feature
//!   between two selected ones,
//! * selecting it would create a degenerate triangle with two already selected
//!   vertices: when the three cubes' 3×3×3 blocks overlap pairwise their merged
//!   vertices become a triangle of the mesh, and if that triangle has an angle
//!   above `max_triangle_angle_deg` it is (nearly) zero-area.

// The candidate and its cube key live in `candidate.rs`, below both this
// file and `corners.rs` (which used to import them from here, while this file
// imports corner completion from there); re-exported at their old path.
pub use super::candidate::{cube_key, SharpCandidate};
use super::corners::{complete_corners, CornerParams};
use std::collections::{HashMap, HashSet};

/// Most slabs (z) a covered cube may lie from the selected cube it merges
/// into; the final pass's window (`mesh::finalize::WINDOW_REACH`) is sized
/// from it, so the rule lives here, below the mesh layer that depends on it.
pub const MAX_MERGE_SLABS: usize = 2;

/// Every sharp candidate of the volume, gathered slab by slab.
#[derive(Clone, Debug, Default)]
pub struct SharpVertexTable {
    entries: Vec<SharpCandidate>,
}

impl SharpVertexTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one candidate.
    pub fn push(&mut self, c: SharpCandidate) {
        self.entries.push(c);
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The candidates in the order they were added.
    pub fn iter(&self) -> impl Iterator<Item = &SharpCandidate> {
        self.entries.iter()
    }

    /// Bytes of memory the table holds.
    pub fn memory_bytes(&self) -> usize {
        self.entries.capacity() * std::mem::size_of::<SharpCandidate>()
    }
}

/// Tunables of the selection.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SelectParams {
    /// Largest τ-space L∞ distance of a selected point from its cube centre:
    /// 2.5 = half a cube plus the positioning's `far_dist` of 2, so every point
    /// the positioning keeps can be selected (a rounded CT corner's true point
    /// lies outside the 3×3×3 block of the cubes that see it).
    pub max_linf: f32,
    /// A would-be triangle with an angle above this is degenerate.
    pub max_triangle_angle_deg: f32,
    /// A candidate whose point lies closer than this (τ-space, voxels) to a
    /// selected vertex's point is the same feature point: it joins that
    /// vertex instead of becoming a second one beside it. Points of a rounded
    /// corner or a far edge can lie up to `max_linf` from their cubes, so two
    /// cubes that do not cover each other may find the same corner; two
    /// selected vertices a few hundredths of a voxel apart make a sliver edge
    /// that the sharp-edge graph counts as two corners of degree 3 or more.
    /// 1.0: selected cubes are at least two cubes apart, so the points of one
    /// feature curve are about two voxels apart and never this close.
    pub min_separation: f32,
    /// Corner completion before the selection (see `corners.rs`).
    pub corners: CornerParams,
    /// Candidates left neither selected nor covered go back to their cube's
    /// crossing centroid, as smooth vertices ([`Selection::unselected`]). The
    /// paper is silent; the authors' code does the same for every unselected,
    /// uncovered sharp cube (reference-notes §4, final positions). Left at its
    /// sharp point, such a vertex sits on the feature beside a selected one
    /// (skipped as degenerate, far, or on the boundary) and its quads fold.
    /// Sweep (80 cases, seed 1): degree error 548 → 531, spurious sharp length
    /// 5.2 → 4.8 %, folded triangles 368 → 354; moved but kept sharp: 544,
    /// 5.5 %, 355. `--keep-unselected-sharp` turns it off.
    pub unselected_to_centroid: bool,
    /// A selected vertex whose point lies in another cube (up to 2.5 cubes
    /// out) covers the cubes around its point as well as those around its
    /// cube, as far as the final pass reaches (as corner completion does for
    /// the corners it moves). Left uncovered, those cubes keep their own
    /// vertices beside the merged point and their quads fold over it. Not in
    /// the paper; `--no-point-cover` and `--paper` turn it off. Three
    /// 200-case sweeps (seeds 20261227, 1, 20261225): folded triangles
    /// 411 → 323, 477 → 368, 388 → 282; total degree error 796 → 747,
    /// 876 → 803, 804 → 731; no non-manifold edge (with every fan unpinched);
    /// the engine's degree-1 ends 675 → 610.
    pub cover_around_point: bool,
}

impl Default for SelectParams {
    fn default() -> Self {
        SelectParams {
            max_linf: 2.5,
            max_triangle_angle_deg: 140.0,
            min_separation: 1.0,
            corners: CornerParams::default(),
            unselected_to_centroid: true,
            cover_around_point: true,
        }
    }
}

/// Why candidates were not selected (for the report).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SelectStats {
    /// Candidates examined.
    pub candidates: u64,
    /// Selected vertices.
    pub selected: u64,
    /// Skipped: their cube was covered already.
    pub covered: u64,
    /// Skipped: cube on the grid boundary.
    pub boundary: u64,
    /// Skipped: point outside the 3×3×3 block.
    pub far: u64,
    /// Skipped: point inside another selected cube's cover.
    pub covered_point: u64,
    /// Of those, cubes that joined that cover (merged into its vertex).
    pub joined: u64,
    /// Candidates neither selected nor covered, moved back to their
    /// crossing centroid as smooth vertices ([`SelectParams::unselected_to_centroid`]).
    pub to_centroid: u64,
    /// Skipped: would make a degenerate triangle.
    pub degenerate: u64,
    /// Corners placed by corner completion where three edge chains meet.
    pub completed_corners: u64,
}

/// The outcome: what is selected and what merges where.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    /// Selected candidates, in selection order.
    pub selected: Vec<SharpCandidate>,
    /// Cube key → vertex id of the selected cube that covers it (including the
    /// selected cube itself).
    pub cover: HashMap<u64, u64>,
    /// Counts.
    pub stats: SelectStats,
    /// Selected vertices whose point corner completion moved: (vertex, τ-space
    /// point), to be written there as corners.
    pub moved: Vec<(u64, [f32; 3])>,
    /// Candidates neither selected nor covered, with their crossing centroid
    /// (τ-space), in cube order: to be written there as smooth vertices when
    /// [`SelectParams::unselected_to_centroid`] (else empty).
    pub unselected: Vec<(u64, [f32; 3])>,
}

fn linf_cubes(a: [u32; 3], b: [u32; 3]) -> u32 {
    (0..3).map(|d| a[d].abs_diff(b[d])).max().unwrap_or(0)
}

/// Largest angle (degrees) of the triangle (a, b, c); 180 for coincident points.
fn max_angle_deg(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> f32 {
    let sub = |p: [f32; 3], q: [f32; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
    let angle = |u: [f32; 3], v: [f32; 3]| {
        let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let nu = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        let nv = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if nu < 1e-6 || nv < 1e-6 {
            180.0
        } else {
            (dot / (nu * nv)).clamp(-1.0, 1.0).acos().to_degrees()
        }
    };
    let aa = angle(sub(b, a), sub(c, a));
    let bb = angle(sub(a, b), sub(c, b));
    let cc = angle(sub(a, c), sub(b, c));
    aa.max(bb).max(cc)
}

/// The greedy selection over the whole table (paper Section 5).
pub fn select(table: &SharpVertexTable, dims: [usize; 3], params: &SelectParams) -> Selection {
    let completed = complete_corners(&table.entries, dims, &params.corners);
    let as_corners: Vec<SharpCandidate> = completed
        .moved
        .iter()
        .map(|&(i, q)| as_corner(&table.entries[i], q))
        .collect();
    let moved_ids: HashSet<u64> = as_corners.iter().map(|c| c.vertex).collect();
    let mut order: Vec<&SharpCandidate> = table
        .entries
        .iter()
        .filter(|c| !moved_ids.contains(&c.vertex))
        .chain(&as_corners)
        .collect();
    // Corners first, then closer to the cube centre, then by cube index: a total,
    // deterministic order.
    order.sort_by(|a, b| {
        b.corner
            .cmp(&a.corner)
            .then(a.linf.total_cmp(&b.linf))
            .then(cube_key(a.cube, dims).cmp(&cube_key(b.cube, dims)))
    });
    let mut sel = Selection {
        stats: SelectStats {
            completed_corners: as_corners.len() as u64,
            ..SelectStats::default()
        },
        ..Selection::default()
    };
    // Selected cubes by coarse bucket (cube / 4) for the neighbourhood search.
    let mut buckets: HashMap<[u32; 3], Vec<usize>> = HashMap::new();
    // Selected vertex id → its index in `selected`.
    let mut index_of: HashMap<u64, usize> = HashMap::new();
    for c in order {
        sel.stats.candidates += 1;
        let key = cube_key(c.cube, dims);
        if sel.cover.contains_key(&key) {
            sel.stats.covered += 1;
            continue;
        }
        let on_boundary = (0..3).any(|d| c.cube[d] == 0 || c.cube[d] as usize + 2 >= dims[d]);
        if on_boundary {
            sel.stats.boundary += 1;
            continue;
        }
        if c.linf >= params.max_linf {
            sel.stats.far += 1;
            continue;
        }
        let home = point_cube(c.unit_pos, dims);
        let same_point = || {
            c.corner.then_some(())?;
            same_point_as(&sel.selected, &buckets, c, params.min_separation)
                .map(|i| sel.selected[i].vertex)
        };
        let covered_home = home
            .filter(|&h| h != c.cube)
            .and_then(|h| sel.cover.get(&cube_key(h, dims)).copied());
        if let Some(target) = covered_home.or_else(same_point) {
            // Its point already belongs to a selected vertex: the cube joins that
            // vertex's cover, so its own vertex does not sit on the feature as a
            // smooth vertex between two selected ones.
            // Only cubes the final pass can merge: within three cubes and two
            // slabs of the target (mesh::finalize::WINDOW_REACH).
            let s = &sel.selected[index_of[&target]];
            if mergeable_into(c.cube, s.cube) {
                sel.cover.insert(key, target);
                sel.stats.joined += 1;
            }
            sel.stats.covered_point += 1;
            continue;
        }
        let near = selected_near(&sel.selected, &buckets, c.cube, 2);
        if makes_degenerate_triangle(&sel.selected, &near, c, params.max_triangle_angle_deg) {
            sel.stats.degenerate += 1;
            continue;
        }
        let idx = sel.selected.len();
        index_of.insert(c.vertex, idx);
        sel.selected.push(*c);
        buckets.entry(bucket_of(c.cube)).or_default().push(idx);
        cover_neighbours(&mut sel.cover, c, dims);
        sel.stats.selected += 1;
        let moved = moved_ids.contains(&c.vertex);
        if moved {
            sel.moved.push((c.vertex, c.unit_pos));
        }
        if moved || params.cover_around_point {
            cover_around_point(&mut sel.cover, c, home, dims);
        }
    }
    if params.unselected_to_centroid {
        sel.unselected = unselected(table, &sel, dims);
        sel.stats.to_centroid = sel.unselected.len() as u64;
    }
    sel
}

/// The candidates of `table` that `sel` neither selected nor covered, with
/// their centroids, ordered by cube.
fn unselected(table: &SharpVertexTable, sel: &Selection, dims: [usize; 3]) -> Vec<(u64, [f32; 3])> {
    let selected: HashSet<u64> = sel.selected.iter().map(|c| c.vertex).collect();
    let mut out: Vec<(u64, u64, [f32; 3])> = table
        .iter()
        .filter(|c| !selected.contains(&c.vertex))
        .map(|c| (cube_key(c.cube, dims), c.vertex, c.centroid))
        .filter(|(key, _, _)| !sel.cover.contains_key(key))
        .collect();
    out.sort_by_key(|e| (e.0, e.1));
    out.into_iter().map(|(_, v, p)| (v, p)).collect()
}

/// Candidate `c` carrying the completed corner at `q`.
fn as_corner(c: &SharpCandidate, q: [f32; 3]) -> SharpCandidate {
    let linf = (0..3)
        .map(|k| (q[k] - (c.cube[k] as f32 + 0.5)).abs())
        .fold(0.0f32, f32::max);
    SharpCandidate {
        corner: true,
        unit_pos: q,
        linf,
        edge_dir: [0.0; 3],
        ..*c
    }
}

fn bucket_of(cube: [u32; 3]) -> [u32; 3] {
    [cube[0] / 4, cube[1] / 4, cube[2] / 4]
}

/// Indices of selected cubes within L∞ distance `r` of `cube`, ascending.
fn selected_near(
    selected: &[SharpCandidate],
    buckets: &HashMap<[u32; 3], Vec<usize>>,
    cube: [u32; 3],
    r: u32,
) -> Vec<usize> {
    let b = bucket_of(cube);
    // Buckets are 4 cubes wide: ±⌈r/4⌉ buckets hold every cube within r.
    let rb = r.div_ceil(4).max(1) as i64;
    let mut out = Vec::new();
    for dz in -rb..=rb {
        for dy in -rb..=rb {
            for dx in -rb..=rb {
                let nb = [b[0] as i64 + dx, b[1] as i64 + dy, b[2] as i64 + dz];
                if nb.iter().any(|&v| v < 0) {
                    continue;
                }
                let nb = [nb[0] as u32, nb[1] as u32, nb[2] as u32];
                if let Some(list) = buckets.get(&nb) {
                    out.extend(
                        list.iter()
                            .copied()
                            .filter(|&i| linf_cubes(selected[i].cube, cube) <= r),
                    );
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// The first selected vertex (in selection order) whose point lies closer than
/// `min_dist` to `c`'s; only cubes within 2·max_linf ≤ 5 (cubes) can qualify.
fn same_point_as(
    selected: &[SharpCandidate],
    buckets: &HashMap<[u32; 3], Vec<usize>>,
    c: &SharpCandidate,
    min_dist: f32,
) -> Option<usize> {
    let d2 = |a: [f32; 3], b: [f32; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>();
    selected_near(selected, buckets, c.cube, 5)
        .into_iter()
        .find(|&i| selected[i].corner && d2(selected[i].unit_pos, c.unit_pos) < min_dist * min_dist)
}

/// True if `c` with two already selected, pairwise-overlapping neighbours would
/// form a triangle with an angle above the limit.
fn makes_degenerate_triangle(
    selected: &[SharpCandidate],
    near: &[usize],
    c: &SharpCandidate,
    max_angle: f32,
) -> bool {
    for (n, &i) in near.iter().enumerate() {
        for &j in &near[n + 1..] {
            let (a, b) = (&selected[i], &selected[j]);
            if linf_cubes(a.cube, b.cube) <= 2
                && max_angle_deg(a.unit_pos, b.unit_pos, c.unit_pos) > max_angle
            {
                return true;
            }
        }
    }
    false
}

/// The cube containing a unit-grid point, if it is inside the grid.
fn point_cube(p: [f32; 3], dims: [usize; 3]) -> Option<[u32; 3]> {
    let mut out = [0u32; 3];
    for d in 0..3 {
        let f = p[d].floor();
        if !(f >= 0.0 && (f as usize) + 1 < dims[d]) {
            return None;
        }
        out[d] = f as u32;
    }
    Some(out)
}

/// True if the final pass can merge cube `cube` into the vertex of cube
/// `target`: within three cubes, and two slabs ([`MAX_MERGE_SLABS`]).
fn mergeable_into(cube: [u32; 3], target: [u32; 3]) -> bool {
    let dz = MAX_MERGE_SLABS as u32;
    linf_cubes(target, cube) <= 3 && target[2].abs_diff(cube[2]) <= dz
}

/// A completed corner's point can lie a cube or two from the cube that carries
/// it: the cubes around the point (its cube and 26 neighbours, as far as the
/// final pass reaches from the carrier) join its cover too, so the three edge
/// chains end at the corner and not a cube short of it.
fn cover_around_point(
    cover: &mut HashMap<u64, u64>,
    c: &SharpCandidate,
    home: Option<[u32; 3]>,
    dims: [usize; 3],
) {
    if let Some(h) = home {
        cover_block(cover, h, c.vertex, dims, |n| mergeable_into(n, c.cube));
    }
}

/// Marks `c`'s cube and its 26 neighbours covered by `c` (first cover wins).
fn cover_neighbours(cover: &mut HashMap<u64, u64>, c: &SharpCandidate, dims: [usize; 3]) {
    cover_block(cover, c.cube, c.vertex, dims, |_| true);
}

/// Marks the cubes of the 3×3×3 block around `centre` that lie inside the grid
/// (not on its boundary) and pass `keep` covered by `vertex` (first cover wins).
fn cover_block(
    cover: &mut HashMap<u64, u64>,
    centre: [u32; 3],
    vertex: u64,
    dims: [usize; 3],
    keep: impl Fn([u32; 3]) -> bool,
) {
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let n = [
                    centre[0] as i64 + dx,
                    centre[1] as i64 + dy,
                    centre[2] as i64 + dz,
                ];
                if (0..3).any(|d| n[d] < 0 || n[d] as usize + 1 >= dims[d]) {
                    continue;
                }
                // A cube on the grid boundary is never merged, as it is never
                // selected: the surface may be open there, and merging its
                // vertices can fold the open rim onto itself (an edge of three
                // triangles on the engine crop's cut).
                if (0..3).any(|d| n[d] == 0 || n[d] as usize + 2 >= dims[d]) {
                    continue;
                }
                let n = [n[0] as u32, n[1] as u32, n[2] as u32];
                if keep(n) {
                    cover.entry(cube_key(n, dims)).or_insert(vertex);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults, covering only around selected cubes (the paper's cover).
    fn cube_cover_only() -> SelectParams {
        SelectParams {
            cover_around_point: false,
            ..SelectParams::default()
        }
    }

    fn cand(vertex: u64, cube: [u32; 3], corner: bool, linf: f32) -> SharpCandidate {
        let unit_pos = [
            cube[0] as f32 + 0.5,
            cube[1] as f32 + 0.5,
            cube[2] as f32 + 0.5,
        ];
        SharpCandidate {
            vertex,
            cube,
            corner,
            linf,
            unit_pos,
            edge_dir: [0.0; 3],
            centroid: unit_pos,
        }
    }

    const DIMS: [usize; 3] = [40, 40, 40];

    #[test]
    fn unselected_uncovered_candidates_go_back_to_their_centroid() {
        // 1 is selected and covers 2; 3 is too far from its cube to be selected
        // and lies outside every cover; 4 touches the grid boundary.
        let mut t = SharpVertexTable::new();
        t.push(cand(1, [10, 10, 10], false, 0.1));
        t.push(cand(2, [11, 10, 10], false, 0.2));
        let mut far = cand(3, [20, 20, 20], false, 3.0);
        far.centroid = [20.4, 20.6, 20.5];
        t.push(far);
        t.push(cand(4, [0, 5, 5], true, 0.1));
        let s = select(&t, DIMS, &SelectParams::default());
        assert_eq!(s.selected.iter().map(|c| c.vertex).collect::<Vec<_>>(), [1]);
        assert_eq!(
            s.unselected,
            [(4, [0.5, 5.5, 5.5]), (3, [20.4, 20.6, 20.5])]
        );
        let keep = SelectParams {
            unselected_to_centroid: false,
            ..SelectParams::default()
        };
        assert_eq!(s.stats.to_centroid, 2);
        assert!(select(&t, DIMS, &keep).unselected.is_empty());
    }

    #[test]
    fn corners_win_over_edges_and_cover_their_neighbours() {
        let mut t = SharpVertexTable::new();
        t.push(cand(1, [10, 10, 10], false, 0.0));
        t.push(cand(2, [11, 10, 10], true, 0.4));
        let s = select(&t, DIMS, &SelectParams::default());
        assert_eq!(s.selected.len(), 1);
        assert_eq!(s.selected[0].vertex, 2);
        assert_eq!(s.cover[&cube_key([10, 10, 10], DIMS)], 2);
        assert_eq!(s.stats.covered, 1);
    }

    #[test]
    fn closer_to_the_centre_is_preferred() {
        let mut t = SharpVertexTable::new();
        t.push(cand(1, [10, 10, 10], false, 0.3));
        t.push(cand(2, [11, 10, 10], false, 0.1));
        let s = select(&t, DIMS, &SelectParams::default());
        assert_eq!(s.selected[0].vertex, 2);
    }

    #[test]
    fn an_edge_chain_selects_every_other_cube() {
        let mut t = SharpVertexTable::new();
        for x in 2..20u32 {
            t.push(cand(x as u64, [x, 10, 10], false, 0.0));
        }
        let s = select(&t, DIMS, &SelectParams::default());
        let xs: Vec<u32> = s.selected.iter().map(|c| c.cube[0]).collect();
        assert_eq!(xs, (2..20).step_by(2).collect::<Vec<_>>());
        // No two selected vertices cover each other.
        for a in &s.selected {
            for b in &s.selected {
                if a.vertex != b.vertex {
                    assert!(linf_cubes(a.cube, b.cube) >= 2);
                }
            }
        }
    }

    #[test]
    fn boundary_and_far_cubes_are_never_selected() {
        let mut t = SharpVertexTable::new();
        t.push(cand(1, [0, 10, 10], true, 0.0));
        t.push(cand(2, [38, 10, 10], true, 0.0));
        t.push(cand(3, [20, 20, 20], true, 2.6));
        let s = select(&t, DIMS, &SelectParams::default());
        assert!(s.selected.is_empty());
        assert_eq!((s.stats.boundary, s.stats.far), (2, 1));
    }

    #[test]
    fn a_vertex_between_two_selected_ones_on_a_line_is_degenerate() {
        let mut t = SharpVertexTable::new();
        t.push(cand(1, [10, 10, 10], true, 0.0));
        t.push(cand(2, [12, 10, 10], true, 0.0));
        // Cube (11,11,10) is covered; put a candidate two cubes away from both
        // whose point lies on the line between them.
        let mut c = cand(3, [11, 12, 10], false, 0.4);
        c.unit_pos = [11.5, 10.5, 10.5];
        t.push(c);
        let s = select(&t, DIMS, &SelectParams::default());
        assert_eq!(s.selected.len(), 2);
        assert_eq!(s.stats.degenerate + s.stats.covered_point, 1);
    }
    #[test]
    fn two_corners_at_one_point_make_one_vertex() {
        // Cubes three apart (neither covers the other) whose points both lie at
        // the same corner, between them: the better one is selected, the other
        // joins its cover instead of becoming a second corner beside it.
        // Covers around cubes only: around a's point the cover would take b's
        // cube before b is looked at.
        let cube_cover = cube_cover_only();
        let mut t = SharpVertexTable::new();
        let mut a = cand(1, [10, 10, 10], true, 1.4);
        a.unit_pos = [12.0, 10.5, 10.5];
        let mut b = cand(2, [13, 10, 10], true, 1.45);
        b.unit_pos = [12.05, 10.5, 10.5];
        t.push(b);
        t.push(a);
        let s = select(&t, DIMS, &cube_cover);
        assert_eq!(s.selected.iter().map(|c| c.vertex).collect::<Vec<_>>(), [1]);
        assert_eq!(s.cover.get(&cube_key([13, 10, 10], DIMS)), Some(&1));
        assert_eq!(s.stats.joined, 1);
        // Apart by more than min_separation, both are corners of their own.
        let mut t = SharpVertexTable::new();
        b.unit_pos = [13.2, 10.5, 10.5];
        t.push(a);
        t.push(b);
        let s = select(&t, DIMS, &cube_cover);
        assert_eq!(s.selected.len(), 2);
    }

    #[test]
    fn cubes_on_the_grid_boundary_are_never_covered() {
        // A vertex of cube (1,10,10), next to the boundary layer x = 0, whose
        // point lies in cube (0,10,10): neither its block nor its point's
        // reaches into x = 0, where the surface may be open.
        let mut c = cand(1, [1, 10, 10], false, 0.9);
        c.unit_pos = [0.6, 10.5, 10.5];
        let mut t = SharpVertexTable::new();
        t.push(c);
        let s = select(&t, DIMS, &SelectParams::default());
        assert_eq!(s.selected.len(), 1);
        assert_eq!(s.cover.len(), 18);
        assert!(s.cover.contains_key(&cube_key([2, 11, 11], DIMS)));
        assert!(!s.cover.contains_key(&cube_key([0, 10, 10], DIMS)));
    }

    #[test]
    fn a_point_in_another_cube_covers_the_cubes_around_it() {
        // A vertex of cube (10,10,10) whose point lies two cubes out, in cube
        // (12,10,10): the cubes around the point (x = 12 and 13) join its
        // cover, as far as the final pass reaches (three cubes); without the
        // point cover only the 26 around its own cube do.
        let mut c = cand(1, [10, 10, 10], false, 1.9);
        c.unit_pos = [12.4, 10.5, 10.5];
        let mut t = SharpVertexTable::new();
        t.push(c);
        let on = select(&t, DIMS, &SelectParams::default());
        let off = select(&t, DIMS, &cube_cover_only());
        let key = |x| cube_key([x, 11, 9], DIMS);
        for x in [12, 13] {
            assert_eq!(on.cover.get(&key(x)), Some(&1));
            assert_eq!(off.cover.get(&key(x)), None);
        }
        assert_eq!(off.cover.get(&key(11)), Some(&1));
        assert_eq!(off.cover.len(), 27);
        assert_eq!(on.cover.len(), 27 + 18);
    }
}
