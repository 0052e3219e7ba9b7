//! Cap flips in the final pass: a sliver triangle lying along a sharp edge is
//! turned so the edge runs through its apex.
//!
//! Merging collapses quads, and the diagonal rule joins two sharp vertices; both
//! can leave a *cap*: a triangle (a, b, s) whose angle at s is nearly 180°, its
//! long edge a–b joining two sharp vertices, its apex s lying on the feature line
//! between them. The cap's normal is that of neither face, so the dihedral angle
//! across a–b reads about 165° and FINDSHARP breaks the feature there, leaving
//! two vertices of degree 1 a voxel or two apart. Flipping the edge a–b of the
//! cap and the triangle (b, a, x) across it gives (a, x, s) and (x, b, s): the
//! feature now runs a–s–b with one face on each side. s keeps MERGESHARP's
//! class: vertex classes tell the geometry, never what a count needs (so a
//! smooth apex leaves SELECTIVEFINDSHARP's chain broken there). The paper does
//! not discuss caps.
//!
//! ```text
//!        x                        x
//!       ╱ ╲                      ╱│╲
//!      ╱   ╲                    ╱ │ ╲
//!     a─────b      ──▶         a  │  b
//!      ╲ s ╱  (s on a–b)        ╲ │ ╱
//!       ‾‾‾                      ‾s‾
//! ```
//!
//! **Chain triangles** are flipped the same way: a triangle whose three corners
//! are all edge vertices (class 1, none a corner) lies along one feature line,
//! and a polyline cannot run along all three of its sides, so one of them is a
//! shortcut. Left alone, its three edges all read sharp where the faces turn
//! and SELECTIVEFINDSHARP's graph gets a 3-cycle: two spurious vertices of
//! degree 3 (or one of degree 4) on an edge that should be a plain chain. Its
//! longest edge is taken as the shortcut and flipped as a cap's, the apex being
//! the corner opposite it. (A triangle with a corner vertex is left alone:
//! flipping those too lost corners, total degree error 1053 → 1211 on the
//! sweep's 200 cases, seed 1; the chain triangles alone took it 1113 → 1053.)
//!
//! **Corner slivers** likewise: a triangle of a corner vertex and two edge
//! vertices whose largest angle, at least 120°, is at an edge vertex lies along
//! the one chain leaving the corner through that vertex, and its long side (from
//! the corner) is a shortcut of it: a 3-cycle at the corner, the commonest
//! remaining cause of a degree error of 1–2 on blocks and pockets. Flipped as a
//! cap with that vertex as apex. (Sweep, 200 cases: degree error 0 in 38 → 41
//! of 104 anisotropic sharp cases on seed 1, 43 → 47 of 98 on seed 20261223,
//! total 1050 → 1056 and 1200 → 1190, folds 719 → 710 and 707 → 699, corners
//! −1 of 1078; at 140° the same in smaller steps. A triangle with a corner
//! whose longest side is flipped whatever its angles lost corners: 1211.)
//!
//! A flip is made only when the edge a–b has exactly one other triangle (not
//! counting copies of the cap on its own three vertices, which merging can
//! leave and the final pass drops or cancels as a group), that
//! triangle runs it the opposite way (consistent orientation), x is not s, no
//! triangle of the window already has the edge x–s (a flip would make it
//! non-manifold), and neither triangle has been flipped before. Decisions are
//! taken in write order, so they do not depend on the thread count.

use super::finalize::vertex_set;
use std::collections::{HashMap, HashSet};

/// A triangle with an angle at least this large (degrees) is a cap.
pub(crate) const CAP_ANGLE_DEG: f64 = 160.0;

/// A cap found while triangulating: triangle `tri` of its slab, whose corner
/// `apex` (0..3) has the large angle; the other two corners are sharp.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Cap {
    pub tri: usize,
    pub apex: usize,
}

/// The corner of triangle `p` whose angle is at least [`CAP_ANGLE_DEG`], if
/// any (at most one corner can be obtuse).
pub(super) fn cap_apex(p: [[f32; 3]; 3]) -> Option<usize> {
    apex_beyond(p, CAP_ANGLE_DEG)
}

/// A corner sliver's largest angle is at least this (degrees): see the
/// module docs.
pub(crate) const CORNER_SLIVER_ANGLE_DEG: f64 = 120.0;

/// The corner of a triangle of one corner vertex and two edge vertices (`p`,
/// `class`: the sharp flags) that makes it a corner sliver: an edge vertex
/// with an angle of at least [`CORNER_SLIVER_ANGLE_DEG`] (module docs).
pub(super) fn corner_sliver_apex(p: [[f32; 3]; 3], class: [u8; 3]) -> Option<usize> {
    let mut sorted = class;
    sorted.sort_unstable();
    if sorted != [1, 1, 2] {
        return None;
    }
    apex_beyond(p, CORNER_SLIVER_ANGLE_DEG).filter(|&k| class[k] == 1)
}

/// The corner of triangle `p` whose angle is at least `angle` degrees (> 90),
/// if any.
fn apex_beyond(p: [[f32; 3]; 3], angle: f64) -> Option<usize> {
    let cos_cap = angle.to_radians().cos();
    (0..3).find(|&k| {
        let (q, r, s) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
        let u = [0, 1, 2].map(|d| r[d] as f64 - q[d] as f64);
        let v = [0, 1, 2].map(|d| s[d] as f64 - q[d] as f64);
        let uu: f64 = u.iter().map(|c| c * c).sum();
        let vv: f64 = v.iter().map(|c| c * c).sum();
        let uv: f64 = (0..3).map(|d| u[d] * v[d]).sum();
        uu > 0.0 && vv > 0.0 && uv <= cos_cap * (uu * vv).sqrt()
    })
}

/// For a chain triangle (all three corners edge vertices), the corner opposite
/// its longest side, the side taken for a shortcut of the feature line (module
/// docs); the first such corner on a tie.
pub(super) fn chain_apex(p: [[f32; 3]; 3]) -> usize {
    let side = |k: usize| {
        let (a, b) = (p[(k + 1) % 3], p[(k + 2) % 3]);
        (0..3)
            .map(|d| (f64::from(a[d]) - f64::from(b[d])).powi(2))
            .sum::<f64>()
    };
    let mut apex = 0;
    for k in 1..3 {
        if side(k) > side(apex) {
            apex = k;
        }
    }
    apex
}

/// Key of the undirected edge {a, b}.
pub(super) fn edge_key(a: u32, b: u32) -> u64 {
    (u64::from(a.min(b)) << 32) | u64::from(a.max(b))
}

/// The slab triangles a cap decision reads and changes.
pub(super) trait CapSlab {
    /// The slab's z.
    fn z(&self) -> usize;
    /// Its caps, in triangle order.
    fn caps(&self) -> &[Cap];
    /// Triangle `i` (output ids).
    fn triangle(&self, i: usize) -> [u32; 3];
    /// Number of triangles.
    fn len(&self) -> usize;
    /// Edges joining two sharp vertices: (edge key, triangle index).
    fn sharp_edges(&self) -> &[(u64, usize)];
}

/// One flip to apply: triangle `cap` = (a, b, s) and `partner` = (b, a, x),
/// each as (slab, index), become (a, x, s) and (x, b, s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Flip {
    pub cap: (usize, usize),
    pub partner: (usize, usize),
    pub new_cap: [u32; 3],
    pub new_partner: [u32; 3],
}

/// The sharp-edge index of the slabs in the window and the triangles already
/// flipped.
#[derive(Default)]
pub(super) struct CapFlips {
    edges: HashMap<u64, Vec<(usize, usize)>>,
    flipped: HashSet<(usize, usize)>,
    /// Flips made.
    pub count: u64,
}

impl CapFlips {
    /// Indexes a slab's sharp edges (call when it enters the window).
    pub fn add(&mut self, part: &dyn CapSlab) {
        for &(key, i) in part.sharp_edges() {
            self.edges.entry(key).or_default().push((part.z(), i));
        }
    }

    /// Keeps triangle `t` out of every flip (another repair changed it).
    pub fn freeze(&mut self, t: (usize, usize)) {
        self.flipped.insert(t);
    }

    /// The triangles already flipped or frozen.
    pub fn busy(&self) -> &HashSet<(usize, usize)> {
        &self.flipped
    }

    /// Forgets a slab that has left the window: written, and no triangle
    /// sharing an edge with a pending one. (A written slab stays indexed until
    /// then, so an edge's triangles are all counted: a cap beside a
    /// non-manifold edge is never flipped.)
    pub fn remove(&mut self, part: &dyn CapSlab) {
        let z = part.z();
        for &(key, _) in part.sharp_edges() {
            if let Some(v) = self.edges.get_mut(&key) {
                v.retain(|e| e.0 != z);
                if v.is_empty() {
                    self.edges.remove(&key);
                }
            }
        }
        self.flipped.retain(|e| e.0 != z);
    }

    /// The flips whose earlier triangle lies in slabs `zs`, about to be
    /// written. `pending` holds slabs from `zs.start()` to at least
    /// `zs.end()` + reach, `written` the slabs before them that triangles
    /// sharing a vertex with theirs may lie in. Decided in (slab, cap) order.
    pub fn decide<'a, P, W>(
        &mut self,
        zs: std::ops::RangeInclusive<usize>,
        pending: P,
        written: W,
    ) -> Vec<Flip>
    where
        P: Iterator<Item = &'a dyn CapSlab> + Clone,
        W: Iterator<Item = &'a dyn CapSlab> + Clone,
    {
        let slabs: Vec<&dyn CapSlab> = pending.clone().collect();
        let mut proposals = Vec::new();
        for part in &slabs {
            for cap in part.caps() {
                if let Some(f) = self.propose(*part, cap, &zs, &slabs) {
                    proposals.push(f);
                }
            }
        }
        if proposals.is_empty() {
            return proposals;
        }
        let wanted: HashSet<u64> = proposals
            .iter()
            .map(|f: &Flip| edge_key(f.new_cap[1], f.new_cap[2]))
            .collect();
        let mut existing = existing_edges(&wanted, pending.chain(written));
        let mut flips = Vec::new();
        for f in proposals {
            let busy = self.flipped.contains(&f.cap) || self.flipped.contains(&f.partner);
            // A flip made just before may have created this x–s edge too.
            if busy || !existing.insert(edge_key(f.new_cap[1], f.new_cap[2])) {
                continue;
            }
            self.flipped.insert(f.cap);
            self.flipped.insert(f.partner);
            self.count += 1;
            flips.push(f);
        }
        flips
    }

    /// The flip of `cap` (in `part`) if its partner is known, unflipped, runs
    /// the long edge the other way, and the pair's earlier slab is in `zs`.
    fn propose(
        &self,
        part: &dyn CapSlab,
        cap: &Cap,
        zs: &std::ops::RangeInclusive<usize>,
        slabs: &[&dyn CapSlab],
    ) -> Option<Flip> {
        let me = (part.z(), cap.tri);
        if self.flipped.contains(&me) {
            return None;
        }
        let t = part.triangle(cap.tri);
        let (a, b, s) = (t[(cap.apex + 1) % 3], t[(cap.apex + 2) % 3], t[cap.apex]);
        // Triangles on the cap's own three vertices are its copies (a
        // duplicate, or the reversed one of a zero-area fold): written or
        // cancelled as a group, they are not a partner across a–b.
        let copy = |e: &(usize, usize)| {
            slabs
                .iter()
                .find(|s| s.z() == e.0)
                .filter(|s| e.1 < s.len())
                .is_some_and(|s| vertex_set(s.triangle(e.1)).0 == vertex_set(t).0)
        };
        let others: Vec<(usize, usize)> = self
            .edges
            .get(&edge_key(a, b))?
            .iter()
            .copied()
            .filter(|e| *e != me && !copy(e))
            .collect();
        let [partner] = others[..] else {
            return None;
        };
        if !zs.contains(&me.0.min(partner.0)) || self.flipped.contains(&partner) {
            return None;
        }
        let p = slabs.iter().find(|s| s.z() == partner.0)?;
        let pt = (partner.1 < p.len()).then(|| p.triangle(partner.1))?;
        // The partner must run b → a; x is its third vertex.
        let k = (0..3).find(|&k| pt[k] == b && pt[(k + 1) % 3] == a)?;
        let x = pt[(k + 2) % 3];
        if x == s {
            return None;
        }
        Some(Flip {
            cap: me,
            partner,
            new_cap: [a, x, s],
            new_partner: [x, b, s],
        })
    }
}

/// Which of the `wanted` edges some triangle of `slabs` already has.
fn existing_edges<'a>(
    wanted: &HashSet<u64>,
    slabs: impl Iterator<Item = &'a dyn CapSlab>,
) -> HashSet<u64> {
    let mut found = HashSet::new();
    for part in slabs {
        for i in 0..part.len() {
            let t = part.triangle(i);
            for k in 0..3 {
                let key = edge_key(t[k], t[(k + 1) % 3]);
                if wanted.contains(&key) {
                    found.insert(key);
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_triangle_flips_its_longest_side() {
        let p = [[0.0, 0.0, 0.0], [3.0, 0.2, 0.0], [1.0, 1.0, 0.0]];
        // Sides: opposite 0 is (3,.2)-(1,1) ≈ 2.15, opposite 1 is √2, opposite
        // 2 is ≈ 3.01, the longest.
        assert_eq!(chain_apex(p), 2);
        let rotated = [p[1], p[2], p[0]];
        assert_eq!(chain_apex(rotated), 1);
    }

    /// One slab of triangles, every edge filed (all vertices sharp).
    struct Slab {
        tris: Vec<[u32; 3]>,
        caps: Vec<Cap>,
        edges: Vec<(u64, usize)>,
    }

    impl Slab {
        fn new(tris: Vec<[u32; 3]>, caps: Vec<Cap>) -> Self {
            let edges = tris
                .iter()
                .enumerate()
                .flat_map(|(i, t)| (0..3).map(move |k| (edge_key(t[k], t[(k + 1) % 3]), i)))
                .collect();
            Slab { tris, caps, edges }
        }
    }

    impl CapSlab for Slab {
        fn z(&self) -> usize {
            0
        }
        fn caps(&self) -> &[Cap] {
            &self.caps
        }
        fn triangle(&self, i: usize) -> [u32; 3] {
            self.tris[i]
        }
        fn len(&self) -> usize {
            self.tris.len()
        }
        fn sharp_edges(&self) -> &[(u64, usize)] {
            &self.edges
        }
    }

    fn flips_of(slab: &Slab) -> Vec<Flip> {
        let mut flips = CapFlips::default();
        flips.add(slab);
        let pending = [slab as &dyn CapSlab];
        flips.decide(0..=0, pending.iter().copied(), std::iter::empty())
    }

    #[test]
    fn a_cap_with_copies_of_itself_still_flips_with_its_partner() {
        // Cap (a, b, s) = (0, 1, 2), apex s; the partner (1, 0, 3) across a–b.
        let cap = Cap { tri: 0, apex: 2 };
        let alone = Slab::new(vec![[0, 1, 2], [1, 0, 3]], vec![cap]);
        let want = (vec![0, 3, 2], vec![3, 1, 2]);
        let got = flips_of(&alone);
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].new_cap.to_vec(), got[0].new_partner.to_vec()), want);
        // Merging left a duplicate of the cap and a reversed copy (a fold of
        // zero area) on the same vertices: they do not count as partners.
        let copies = Slab::new(vec![[0, 1, 2], [1, 2, 0], [1, 0, 2], [1, 0, 3]], vec![cap]);
        let got = flips_of(&copies);
        assert_eq!(got.len(), 1, "the copies hid the partner");
        assert_eq!(got[0].partner, (0, 3));
        // A second triangle across a–b on other vertices still blocks it (the
        // edge is non-manifold).
        let two = Slab::new(vec![[0, 1, 2], [1, 0, 3], [1, 0, 4]], vec![cap]);
        assert!(flips_of(&two).is_empty());
    }

    #[test]
    fn a_corner_sliver_has_its_wide_angle_at_an_edge_vertex() {
        // Corner at 0, edge vertices at 1 (the wide angle, ~153°) and 2.
        let p = [[0.0, 0.0, 0.0], [2.0, 0.5, 0.0], [5.0, 0.0, 0.0]];
        assert_eq!(corner_sliver_apex(p, [2, 1, 1]), Some(1));
        // The wide angle at the corner itself: not a sliver along one chain.
        assert_eq!(corner_sliver_apex(p, [1, 2, 1]), None);
        // Three edge vertices, or two and a smooth one, are not corner slivers.
        assert_eq!(corner_sliver_apex(p, [1, 1, 1]), None);
        assert_eq!(corner_sliver_apex(p, [2, 1, 0]), None);
        // A fair triangle (largest angle 90°) is none.
        let fair = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]];
        assert_eq!(corner_sliver_apex(fair, [2, 1, 1]), None);
    }

    #[test]
    fn a_cap_is_a_triangle_with_an_angle_of_160_degrees_or_more() {
        let flat = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.1, 0.0]];
        assert_eq!(cap_apex(flat), Some(2));
        let fair = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
        assert_eq!(cap_apex(fair), None);
        let point = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        assert_eq!(cap_apex(point), None);
    }
}
