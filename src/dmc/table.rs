//! The cube's geometry and the Dual Marching Cubes table (Nielson's DMC, paper
//! Sections 3 and 5), computed once from the face-segment method.
//!
//! ```text
//!  corner c = bit0·x + bit1·y + bit2·z          edges (axis, corners)
//!                                                x:  e0 0-1   e1 2-3   e2 4-5   e3 6-7
//!          6 ───────e3─────── 7                  y:  e4 0-2   e5 1-3   e6 4-6   e7 5-7
//!         /│                 /│                  z:  e8 0-4   e9 1-5  e10 2-6  e11 3-7
//!       e6 │               e7 │
//!       /  e10             /  e11               faces f = 2·axis + side
//!      4 ───────e2─────── 5   │                  f0 x=0: 0 2 6 4    f1 x=1: 1 3 7 5
//!      │   │              │   │                  f2 y=0: 0 1 5 4    f3 y=1: 2 3 7 6
//!      │   2 ───────e1────│── 3                  f4 z=0: 0 1 3 2    f5 z=1: 4 5 7 6
//!      e8 /               e9 /
//!      │ e4               │ e5                  z
//!      │/                 │/                    │  y
//!      0 ───────e0─────── 1                     │ /
//!                                               └──── x
//! ```
//!
//! **Configuration.** Bit `c` of a cube's config is set iff the sample at corner `c`
//! is ≥ the isovalue. A NaN sample compares false, so it counts as *below*: a NaN
//! region behaves like empty space (air), which is what a CT mask with missing
//! values means, and it never panics or produces an inconsistent table lookup.
//! An edge is *bipolar* iff exactly one of its ends has its bit set.
//!
//! **Face rule (face-segment method).** On each face the crossings of its bipolar
//! edges are joined by segments. A face with 2 bipolar edges gets the one segment
//! between them. An *ambiguous* face (4 bipolar edges: diagonal corners of equal
//! sign) uses one fixed rule that depends only on its own four signs: **separate
//! the below-iso corners** — each below corner is cut off by the segment joining
//! its two face edges, so the ≥ iso diagonal is connected across the face. Both
//! cubes that share the face see the same four signs and draw the same segments.
//!
//! **Patches.** Every crossing lies on exactly two faces, so the segments chain into
//! closed loops; one loop = one isosurface patch = one DMC vertex. Patches are
//! numbered by the smallest edge index on their loop, and each loop starts at that
//! edge, so the table is deterministic.
//!
//! **Orientation.** Each segment is directed so that, seen from outside the cube
//! (looking at the face against its outward normal), the ≥ iso side lies on the
//! right of the segment and the < iso side on its left. Chained loops then run
//! counter-clockwise seen from the < iso side, so a fan triangulation of a loop
//! (marching cubes) has right-hand-rule normals pointing from ≥ iso to < iso.
//!
//! **No complementary symmetry.** Config `c` and `!c` are not mirror images of each
//! other on ambiguous faces: the rule always joins the ≥ iso diagonal, so in `!c`
//! the other diagonal is joined. E.g. config `0b1001` (corners 0, 3 ≥ iso) has one
//! patch (a band over face z=0), its complement has two (corners 0 and 3 cut off
//! from the ≥ region). Any symmetric rule would disagree with the neighbour cube.
//!
//! **Split faces (manifold fix).** No fixed per-face rule makes the dual mesh a
//! 2-manifold on every input: when both cubes sharing an ambiguous face have one
//! patch whose loop crosses *both* of that face's segments, the two DMC vertices
//! are joined by two different dual edges, and four quads meet along one mesh
//! edge. [`needs_split`] detects exactly that case from the two cubes' configs (the
//! reference code's `-split_non_manifold`); both cubes then draw the face with the
//! opposite rule ([`CubeCase`] with a split face), which splits each of the two
//! patches into two. Every config has at most one face where this can happen
//! (checked by a test), so a cube has at most one split face and splitting never
//! merges patches.

use std::sync::OnceLock;

/// Offset (x, y, z) of each cube corner from the cube's lowest corner:
/// corner `i` has offset `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`.
pub const CORNER_OFFSETS: [[u8; 3]; 8] = [
    [0, 0, 0],
    [1, 0, 0],
    [0, 1, 0],
    [1, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// The two corners of each cube edge, lower corner first.
pub const EDGE_CORNERS: [[u8; 2]; 12] = [
    [0, 1],
    [2, 3],
    [4, 5],
    [6, 7],
    [0, 2],
    [1, 3],
    [4, 6],
    [5, 7],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// The axis (0 = x, 1 = y, 2 = z) each cube edge runs along.
pub const EDGE_AXIS: [u8; 12] = [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2];

/// The corners of each face in cyclic order. Face `f` is the face `axis = f / 2`,
/// at coordinate `side = f % 2` of that axis.
pub const FACE_CORNERS: [[u8; 4]; 6] = [
    [0, 2, 6, 4],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 3, 7, 6],
    [0, 1, 3, 2],
    [4, 5, 7, 6],
];

/// The edges of each face: `FACE_EDGES[f][k]` joins `FACE_CORNERS[f][k]` and
/// `FACE_CORNERS[f][(k + 1) % 4]`.
pub const FACE_EDGES: [[u8; 4]; 6] = [
    [4, 10, 6, 8],
    [5, 11, 7, 9],
    [0, 9, 2, 8],
    [1, 11, 3, 10],
    [0, 5, 1, 4],
    [2, 7, 3, 6],
];

/// The face across which a face is shared with the neighbouring cube (x=0 ↔ x=1 ...).
pub const OPPOSITE_FACE: [u8; 6] = [1, 0, 3, 2, 5, 4];

/// Marker for "no patch" in `Patches::edge_patch`.
pub const NO_PATCH: u8 = u8::MAX;

/// The largest number of patches any cube case has (checked by a test).
pub const MAX_PATCHES: usize = 4;

/// The config of a cube from its 8 corner samples (corner order of
/// [`CORNER_OFFSETS`]): bit `c` set iff `values[c] >= iso`; NaN counts as below.
pub fn config(values: &[f32; 8], iso: f32) -> u8 {
    let mut c = 0u8;
    for (i, v) in values.iter().enumerate() {
        c |= u8::from(*v >= iso) << i;
    }
    c
}

/// True iff cube edge `edge` is bipolar in `config` (one end ≥ iso, the other not).
pub fn is_bipolar(config: u8, edge: usize) -> bool {
    let [a, b] = EDGE_CORNERS[edge % 12];
    ((config >> a) ^ (config >> b)) & 1 == 1
}

/// True iff face `face` is ambiguous in `config`: all four of its edges are bipolar,
/// i.e. diagonal corners have equal signs and adjacent corners differ.
pub fn is_ambiguous(config: u8, face: usize) -> bool {
    FACE_EDGES[face % 6]
        .iter()
        .all(|&e| is_bipolar(config, e as usize))
}

/// The isosurface patches of one cube case: the loops of cube edges they cross.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Patches {
    count: u8,
    /// Patch number of each edge's crossing, or [`NO_PATCH`] for a non-bipolar edge.
    edge_patch: [u8; 12],
    /// The loops one after another (each edge at most once).
    loop_edges: [u8; 12],
    /// Loop `p` is `loop_edges[loop_start[p]..loop_start[p + 1]]`.
    loop_start: [u8; MAX_PATCHES + 1],
}

impl Patches {
    /// Number of patches (DMC vertices) of the cube: 0 for an inactive cube.
    pub fn count(&self) -> usize {
        self.count as usize
    }

    /// The patch whose loop crosses cube edge `edge`, or `None` if the edge is not
    /// bipolar (or `edge >= 12`).
    pub fn patch_of_edge(&self, edge: usize) -> Option<u8> {
        match self.edge_patch.get(edge) {
            Some(&p) if p != NO_PATCH => Some(p),
            _ => None,
        }
    }

    /// Patch number of each of the 12 edges ([`NO_PATCH`] where not bipolar).
    pub fn edge_patches(&self) -> &[u8; 12] {
        &self.edge_patch
    }

    /// The ordered loop of cube edges crossed by patch `patch` (empty if there is
    /// no such patch). Oriented as the module doc says.
    pub fn patch_loop(&self, patch: usize) -> &[u8] {
        if patch >= self.count() {
            return &[];
        }
        let (a, b) = (self.loop_start[patch], self.loop_start[patch + 1]);
        &self.loop_edges[a as usize..b as usize]
    }

    /// The loops of all patches, in patch order.
    pub fn loops(&self) -> impl Iterator<Item = &[u8]> + '_ {
        (0..self.count()).map(move |p| self.patch_loop(p))
    }
}

/// A cube's table entry: its config plus, rarely, one face drawn with the opposite
/// (split) rule because [`needs_split`] said so for that face and its neighbour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CubeCase(u16);

impl CubeCase {
    /// The plain case of `config`: every face drawn with the fixed face rule.
    pub fn plain(config: u8) -> Self {
        CubeCase(config as u16)
    }

    /// The case of `config` with face `split_face` drawn with the opposite rule.
    /// Only a face for which [`face_doubly_crossed`] holds can be split; any other
    /// face (or an index ≥ 6) is ignored and the plain case returned.
    pub fn with_split(config: u8, split_face: Option<usize>) -> Self {
        match split_face {
            Some(f) if f < 6 && face_doubly_crossed(config, f) => {
                CubeCase(config as u16 | ((f as u16 + 1) << 8))
            }
            _ => CubeCase::plain(config),
        }
    }

    /// The corner config (bit c set iff corner c ≥ iso).
    pub fn config(self) -> u8 {
        (self.0 & 0xff) as u8
    }

    /// The face drawn with the opposite rule, if any.
    pub fn split_face(self) -> Option<usize> {
        match self.0 >> 8 {
            0 => None,
            f => Some(f as usize - 1),
        }
    }

    /// The patches of this case (a static table lookup).
    pub fn patches(self) -> &'static Patches {
        &table()[self.0 as usize]
    }

    /// The patch whose loop crosses cube edge `edge`, or `None` if not bipolar.
    pub fn patch_of_edge(self, edge: usize) -> Option<u8> {
        self.patches().patch_of_edge(edge)
    }
}

/// The patches of `config` under the fixed face rule (no split face).
pub fn patches(config: u8) -> &'static Patches {
    CubeCase::plain(config).patches()
}

/// The patch of `config` (fixed face rule) whose loop crosses cube edge `edge`, or
/// `None` if that edge is not bipolar.
pub fn patch_of_edge(config: u8, edge: usize) -> Option<u8> {
    patches(config).patch_of_edge(edge)
}

/// True iff, under the fixed face rule, one patch of `config` crosses both
/// segments of ambiguous face `face` (all four face edges on one loop). Only
/// such a face can make the dual mesh non-manifold.
pub fn face_doubly_crossed(config: u8, face: usize) -> bool {
    (doubly_crossed_faces(config) >> (face % 6)) & 1 == 1
}

/// Bit mask of the faces for which [`face_doubly_crossed`] holds (a table lookup).
pub fn doubly_crossed_faces(config: u8) -> u8 {
    doubly_table()[config as usize]
}

/// True iff the face shared by cube A (config `a`, face `face_of_a`) and its
/// neighbour B (config `b`, which sees the same face as `OPPOSITE_FACE[face_of_a]`)
/// must be drawn with the opposite rule: both cubes cross both of its segments
/// with one patch, so the two DMC vertices would be joined twice. Symmetric:
/// `needs_split(a, f, b) == needs_split(b, OPPOSITE_FACE[f], a)`.
pub fn needs_split(a: u8, face_of_a: usize, b: u8) -> bool {
    let f = face_of_a % 6;
    face_doubly_crossed(a, f) && face_doubly_crossed(b, OPPOSITE_FACE[f] as usize)
}

/// All 256 × 7 cases: entry `config + 256·(f + 1)` is `config` with face `f`
/// split. Only doubly crossed faces are ever split (see [`needs_split`]); the
/// other entries repeat the plain case.
fn table() -> &'static [Patches] {
    static TABLE: OnceLock<Vec<Patches>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let plain: Vec<Patches> = (0..=255u8).map(|c| build_patches(c, 0)).collect();
        let mut all = plain.clone();
        for face in 0..6 {
            for (c, p) in plain.iter().enumerate() {
                let split = (doubly_mask_of(c as u8, p) >> face) & 1 == 1;
                all.push(if split {
                    build_patches(c as u8, 1 << face)
                } else {
                    *p
                });
            }
        }
        all
    })
}

/// [`doubly_crossed_faces`] for every config, built once.
fn doubly_table() -> &'static [u8; 256] {
    static TABLE: OnceLock<[u8; 256]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0u8; 256];
        for (c, mask) in t.iter_mut().enumerate() {
            *mask = doubly_mask_of(c as u8, patches(c as u8));
        }
        t
    })
}

/// The faces of `config` whose four edges all lie on one patch of `p` (its plain
/// patches): ambiguous faces crossed twice by the same loop.
fn doubly_mask_of(config: u8, p: &Patches) -> u8 {
    let mut mask = 0u8;
    for (f, edges) in FACE_EDGES.iter().enumerate() {
        let first = p.edge_patch[edges[0] as usize];
        let doubly =
            is_ambiguous(config, f) && edges.iter().all(|&e| p.edge_patch[e as usize] == first);
        mask |= u8::from(doubly) << f;
    }
    mask
}

/// The segments of face `face` in `config`, as unordered edge pairs. `flipped`
/// draws an ambiguous face with the opposite rule (cut off the ≥ iso corners).
fn face_segments(config: u8, face: usize, flipped: bool) -> Vec<[u8; 2]> {
    let edges = FACE_EDGES[face];
    let corners = FACE_CORNERS[face];
    let bipolar: Vec<u8> = edges
        .iter()
        .copied()
        .filter(|&e| is_bipolar(config, e as usize))
        .collect();
    match bipolar.len() {
        2 => vec![[bipolar[0], bipolar[1]]],
        4 => {
            // Cut off each corner of the separated sign: its two face edges are
            // FACE_EDGES[k] (towards the next corner) and FACE_EDGES[k-1].
            let cut_above = flipped;
            (0..4)
                .filter(|&k| ((config >> corners[k]) & 1 == 1) == cut_above)
                .map(|k| [edges[(k + 3) % 4], edges[k]])
                .collect()
        }
        _ => Vec::new(),
    }
}

/// Twice the position of a corner (so edge midpoints are integers).
fn corner2(c: u8) -> [i32; 3] {
    let o = CORNER_OFFSETS[c as usize];
    [2 * o[0] as i32, 2 * o[1] as i32, 2 * o[2] as i32]
}

/// Twice the position of an edge's midpoint.
fn mid2(e: u8) -> [i32; 3] {
    let [a, b] = EDGE_CORNERS[e as usize];
    let (pa, pb) = (corner2(a), corner2(b));
    [
        (pa[0] + pb[0]) / 2,
        (pa[1] + pb[1]) / 2,
        (pa[2] + pb[2]) / 2,
    ]
}

fn sub(a: [i32; 3], b: [i32; 3]) -> [i32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [i32; 3], b: [i32; 3]) -> [i32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [i32; 3], b: [i32; 3]) -> i32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Directs the segment {a, b} of face `face`: the ≥ iso side on the right seen from
/// outside. With N the in-face direction towards the < iso side (from a's crossing
/// to a's below end) and n the outward face normal, the segment runs along N × n.
fn orient(config: u8, face: usize, [a, b]: [u8; 2]) -> [u8; 2] {
    let [c0, c1] = EDGE_CORNERS[a as usize];
    let below = if (config >> c0) & 1 == 0 { c0 } else { c1 };
    let towards_below = sub(corner2(below), mid2(a));
    let mut normal = [0i32; 3];
    normal[face / 2] = if face % 2 == 1 { 1 } else { -1 };
    if dot(cross(towards_below, normal), sub(mid2(b), mid2(a))) > 0 {
        [a, b]
    } else {
        [b, a]
    }
}

/// The face-segment method for one case: segments on all faces, directed, then
/// chained into loops starting from the smallest unvisited edge.
fn build_patches(config: u8, flipped: u8) -> Patches {
    let mut next = [NO_PATCH; 12];
    for face in 0..6 {
        for seg in face_segments(config, face, (flipped >> face) & 1 == 1) {
            let [from, to] = orient(config, face, seg);
            next[from as usize] = to;
        }
    }
    let mut p = Patches {
        count: 0,
        edge_patch: [NO_PATCH; 12],
        loop_edges: [0; 12],
        loop_start: [0; MAX_PATCHES + 1],
    };
    let mut len = 0usize;
    for start in 0..12u8 {
        if next[start as usize] == NO_PATCH || p.edge_patch[start as usize] != NO_PATCH {
            continue;
        }
        let mut e = start;
        // Each crossing has exactly one outgoing segment, so this closes; the
        // bound guards against a malformed table (a test checks it never hits).
        while p.edge_patch[e as usize] == NO_PATCH && len < 12 {
            p.edge_patch[e as usize] = p.count;
            p.loop_edges[len] = e;
            len += 1;
            e = next[e as usize];
            if e == NO_PATCH {
                break;
            }
        }
        p.count += 1;
        p.loop_start[p.count as usize] = len as u8;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written geometry agrees with the corner-bit convention.
    #[test]
    fn geometry_arrays_are_consistent() {
        for (i, o) in CORNER_OFFSETS.iter().enumerate() {
            assert_eq!(
                *o,
                [(i & 1) as u8, ((i >> 1) & 1) as u8, ((i >> 2) & 1) as u8]
            );
        }
        for e in 0..12 {
            let [a, b] = EDGE_CORNERS[e];
            assert_eq!(a ^ b, 1 << EDGE_AXIS[e], "edge {e}");
            assert!(a < b);
        }
        for f in 0..6 {
            let (axis, side) = (f / 2, (f % 2) as u8);
            for k in 0..4 {
                let (c, d) = (FACE_CORNERS[f][k], FACE_CORNERS[f][(k + 1) % 4]);
                assert_eq!((c >> axis) & 1, side);
                let e = FACE_EDGES[f][k] as usize;
                let mut ends = EDGE_CORNERS[e];
                ends.sort();
                let mut want = [c, d];
                want.sort();
                assert_eq!(ends, want, "face {f} edge {k}");
            }
        }
    }

    /// All 1792 cases: bipolar edges lie on exactly one loop, others on none, and
    /// every crossing has one segment in and one out.
    #[test]
    fn bipolar_edges_lie_on_exactly_one_patch() {
        for case in 0..7 * 256u16 {
            let p = &table()[case as usize];
            let config = (case & 0xff) as u8;
            let mut seen = [0u8; 12];
            for l in p.loops() {
                assert!(l.len() >= 3, "case {case}: loop {l:?}");
                for &e in l {
                    seen[e as usize] += 1;
                }
            }
            for (e, &n) in seen.iter().enumerate() {
                assert_eq!(n, u8::from(is_bipolar(config, e)), "case {case} edge {e}");
                assert_eq!(p.patch_of_edge(e).is_some(), is_bipolar(config, e));
            }
            assert!(p.count() <= MAX_PATCHES);
            assert_eq!(p.count() == 0, config == 0 || config == 255);
        }
    }

    /// Consecutive loop edges share a face of the cube, and the face rule joins them.
    #[test]
    fn loops_follow_face_segments() {
        for config in 0..=255u8 {
            for l in patches(config).loops() {
                for k in 0..l.len() {
                    let (a, b) = (l[k], l[(k + 1) % l.len()]);
                    let shared =
                        (0..6).find(|&f| FACE_EDGES[f].contains(&a) && FACE_EDGES[f].contains(&b));
                    let f = shared.expect("consecutive loop edges share a face");
                    let segs = face_segments(config, f, false);
                    assert!(segs.iter().any(|s| s.contains(&a) && s.contains(&b)));
                }
            }
        }
    }

    /// The segments of a face depend only on its four signs and agree between the
    /// two cubes sharing it (with and without a split of that face).
    #[test]
    fn face_rule_is_the_same_from_both_cubes() {
        for a in 0..=255u8 {
            for f in 0..6usize {
                // Neighbour across face f: its opposite face has the same corner signs.
                let g = OPPOSITE_FACE[f] as usize;
                let mut b = 0u8;
                for (&ca, &cb) in FACE_CORNERS[f].iter().zip(&FACE_CORNERS[g]) {
                    b |= ((a >> ca) & 1) << cb;
                }
                for rest in [0u8, 0xff, 0x5a, 0x99] {
                    let mut bb = b;
                    for c in 0..8 {
                        if !FACE_CORNERS[g].contains(&c) {
                            bb |= ((rest >> c) & 1) << c;
                        }
                    }
                    for split in [false, true] {
                        let pa = pairing(a, f, split);
                        let pb = pairing(bb, g, split);
                        assert_eq!(pa, pb, "config {a} face {f} split {split}");
                    }
                }
            }
        }
    }

    /// A face's segments, as sorted pairs of face-local edge positions 0..3.
    fn pairing(config: u8, face: usize, split: bool) -> Vec<[usize; 2]> {
        let pos = |e: u8| FACE_EDGES[face].iter().position(|&x| x == e).unwrap();
        let mut v: Vec<[usize; 2]> = face_segments(config, face, split)
            .iter()
            .map(|s| {
                let mut p = [pos(s[0]), pos(s[1])];
                p.sort();
                p
            })
            .collect();
        v.sort();
        v
    }

    /// The opposite face (x=0 ↔ x=1) lists its corners in the same cyclic order.
    #[test]
    fn opposite_faces_correspond_corner_by_corner() {
        for f in 0..6 {
            let g = OPPOSITE_FACE[f] as usize;
            for (&c, &d) in FACE_CORNERS[f].iter().zip(&FACE_CORNERS[g]) {
                assert_eq!(c ^ d, 1 << (f / 2));
            }
        }
    }

    /// Loop normals (Newell, on edge midpoints) point from ≥ iso to < iso: they
    /// agree with the sum of the crossed edges' directions from their ≥ to < end.
    #[test]
    fn loops_are_oriented_from_above_to_below() {
        for case in 0..7 * 256u16 {
            let p = &table()[case as usize];
            let config = (case & 0xff) as u8;
            for l in p.loops() {
                let mut newell = [0i32; 3];
                let mut flow = [0i32; 3];
                for k in 0..l.len() {
                    let (a, b) = (mid2(l[k]), mid2(l[(k + 1) % l.len()]));
                    let c = cross(a, b);
                    newell = [newell[0] + c[0], newell[1] + c[1], newell[2] + c[2]];
                    let [c0, c1] = EDGE_CORNERS[l[k] as usize];
                    let d = sub(corner2(c1), corner2(c0));
                    let s = if (config >> c0) & 1 == 1 { 1 } else { -1 };
                    flow = [flow[0] + s * d[0], flow[1] + s * d[1], flow[2] + s * d[2]];
                }
                assert!(dot(newell, flow) > 0, "case {case} loop {l:?}");
            }
        }
    }

    /// Worked examples: one corner, a band over an ambiguous face, its complement.
    #[test]
    fn known_cases() {
        assert_eq!(patches(0b0000_0001).patch_loop(0), &[0, 4, 8]);
        assert_eq!(patches(0b1001).count(), 1);
        assert_eq!(patches(!0b1001u8).count(), 2);
        assert!(face_doubly_crossed(0b1001, 4));
        let split = CubeCase::with_split(0b1001, Some(4));
        assert_eq!(split.split_face(), Some(4));
        assert_eq!(split.config(), 0b1001);
        assert_eq!(split.patches().count(), 2);
        assert_eq!(patch_of_edge(0b1001, 12), None);
        assert_eq!(patch_of_edge(0b1001, 3), None);
        assert_eq!(patch_of_edge(0b1001, 1), Some(0));
        // A split of a face that is not doubly crossed is no split at all.
        assert_eq!(CubeCase::with_split(1, Some(4)), CubeCase::plain(1));
        assert_eq!(
            CubeCase::with_split(0b1001, Some(2)),
            CubeCase::plain(0b1001)
        );
    }

    /// Complementary symmetry does not hold (the rule favours the ≥ iso diagonal),
    /// but it does hold for every config without an ambiguous face.
    #[test]
    fn complement_symmetry_only_without_ambiguous_faces() {
        let mut differ = 0;
        for c in 0..=255u8 {
            let same = patches(c).count() == patches(!c).count();
            let ambiguous = (0..6).any(|f| is_ambiguous(c, f));
            if !ambiguous {
                assert!(same, "config {c}");
            }
            differ += usize::from(!same);
        }
        assert!(differ > 0);
    }

    /// At most one face per config can be doubly crossed, so a cube has at most one
    /// split face; a split always splits that patch in two, never merges.
    #[test]
    fn splits_are_rare_and_split_one_patch() {
        for c in 0..=255u8 {
            let mask = doubly_crossed_faces(c);
            assert!(mask.count_ones() <= 1, "config {c} mask {mask:06b}");
            for (f, e) in FACE_EDGES.iter().enumerate() {
                if (mask >> f) & 1 == 1 {
                    let split = CubeCase::with_split(c, Some(f)).patches();
                    assert_eq!(split.count(), patches(c).count() + 1, "config {c}");
                    assert_ne!(
                        split.patch_of_edge(e[0] as usize),
                        split.patch_of_edge(e[2] as usize)
                    );
                }
            }
        }
    }

    #[test]
    fn nan_counts_as_below() {
        let mut v = [0.0f32; 8];
        v[3] = f32::NAN;
        v[5] = 2.0;
        assert_eq!(config(&v, 1.0), 1 << 5);
        assert_eq!(config(&v, 0.0), !(1u8 << 3));
    }
}
