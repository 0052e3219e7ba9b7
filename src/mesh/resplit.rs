//! Re-splits in the final pass: a quad whose diagonal became a non-manifold
//! edge after merging is split along its other diagonal.
//!
//! Merging moves many vertices onto one, so an edge a–c can end up in more
//! than two triangles: as the diagonal of two quads that now both have a and c
//! as opposite corners, or as a side of two quads and the diagonal of a third.
//! (The paper does not discuss it; the authors' `-trimesh` splits quads that
//! share two edges with another quad the other way first, reference-notes §5.)
//! Splitting one such quad (a, b, c, d) along b–d instead takes the edge a–c
//! out of two of its triangles: (a, b, c), (a, c, d) become (a, b, d), (b, c, d).
//!
//! ```text
//!   d ───── c          d ───── c
//!   │     ╱ │          │ ╲     │
//!   │   ╱   │   ──▶    │   ╲   │
//!   │ ╱     │          │     ╲ │
//!   a ───── b          a ───── b
//! ```
//!
//! A re-split is made only when a–c would otherwise keep more than two
//! triangles (counting a vertex set that the fold removal will cancel as none,
//! and same-oriented duplicates once), b–d is in no triangle of the window (a
//! re-split must not make another non-manifold edge), and neither triangle was
//! changed by another repair. The other split may fold the quad (the first
//! choice of `finalize::choose_diagonal` avoided that): a folded triangle
//! leaves a 2-manifold, a non-manifold edge does not, and a mesher or a slicer
//! refuses the second. Refusing folding re-splits left all 5 non-manifold
//! edges of a 200-case sweep (seed 31415); allowing them, 4. Decisions are
//! taken in write order, so they do not depend on the thread count.

use super::caps::{edge_key, CapSlab};
use std::collections::{HashMap, HashSet};

/// A quad split into two triangles that touch a merge target: triangles
/// `first` and `first + 1` of its slab.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct SplitQuad {
    /// Index of its first triangle in the slab; the second follows it.
    pub first: usize,
    /// Output ids of its corners, in cyclic order.
    pub ids: [u32; 4],
    /// True if it was split along 0–2, false along 1–3.
    pub along02: bool,
}

impl SplitQuad {
    /// The quad's two triangles as its split made them.
    pub fn triangles(&self) -> [[u32; 3]; 2] {
        let v = self.ids;
        if self.along02 {
            [[v[0], v[1], v[2]], [v[0], v[2], v[3]]]
        } else {
            [[v[0], v[1], v[3]], [v[1], v[2], v[3]]]
        }
    }

    /// Its two triangles split along the other diagonal.
    pub fn other_triangles(&self) -> [[u32; 3]; 2] {
        SplitQuad {
            along02: !self.along02,
            ..*self
        }
        .triangles()
    }

    /// Key of the diagonal it was split along.
    pub fn diagonal(&self) -> u64 {
        let v = self.ids;
        if self.along02 {
            edge_key(v[0], v[2])
        } else {
            edge_key(v[1], v[3])
        }
    }

    /// Key of the other diagonal.
    pub fn other_diagonal(&self) -> u64 {
        SplitQuad {
            along02: !self.along02,
            ..*self
        }
        .diagonal()
    }
}

/// The slab data a re-split decision reads.
pub(super) trait ResplitSlab: CapSlab {
    /// Its split quads that touch a merge target, in triangle order.
    fn split_quads(&self) -> &[SplitQuad];
}

/// One re-split to apply: triangles `first` and `first + 1` of slab `z`
/// become `new`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Resplit {
    pub z: usize,
    pub first: usize,
    pub new: [[u32; 3]; 2],
}

/// Decides the re-splits of the quads in slabs `zs` (at the front of
/// `pending`), counting edges over `pending` and `written`. `busy`: triangles
/// another repair changed (never re-split); `folds`: whether the fold removal
/// will cancel opposite triangles over one vertex set.
pub(super) fn decide<'a>(
    zs: &std::ops::RangeInclusive<usize>,
    pending: &[&'a dyn ResplitSlab],
    written: &[&'a dyn ResplitSlab],
    busy: &HashSet<(usize, usize)>,
    folds: bool,
) -> Vec<Resplit> {
    let quads: Vec<(usize, SplitQuad)> = pending
        .iter()
        .filter(|p| zs.contains(&p.z()))
        .flat_map(|p| p.split_quads().iter().map(move |q| (p.z(), *q)))
        .filter(|(z, q)| {
            let intact = q.triangles() == [0, 1].map(|k| triangle_of(pending, *z, q.first + k));
            intact && !busy.contains(&(*z, q.first)) && !busy.contains(&(*z, q.first + 1))
        })
        .collect();
    if quads.is_empty() {
        return Vec::new();
    }
    let wanted: HashSet<u64> = quads
        .iter()
        .flat_map(|(_, q)| [q.diagonal(), q.other_diagonal()])
        .collect();
    let mut count = edge_counts(&wanted, pending.iter().chain(written).copied(), folds);
    let mut out = Vec::new();
    for (z, q) in quads {
        let d = q.diagonal();
        let o = q.other_diagonal();
        if count.get(&d).copied().unwrap_or(0) <= 2 || count.get(&o).copied().unwrap_or(0) > 0 {
            continue;
        }
        *count.entry(d).or_default() -= 2;
        *count.entry(o).or_default() += 2;
        out.push(Resplit {
            z,
            first: q.first,
            new: q.other_triangles(),
        });
    }
    out
}

/// Triangle `i` of slab `z` among `slabs`.
fn triangle_of(slabs: &[&dyn ResplitSlab], z: usize, i: usize) -> [u32; 3] {
    slabs
        .iter()
        .find(|p| p.z() == z)
        .filter(|p| i < p.len())
        .map(|p| p.triangle(i))
        .unwrap_or([u32::MAX; 3])
}

/// For each edge of `wanted`, the number of triangles of `slabs` on it that
/// will be written: one per vertex set, none for a set with both orientations
/// when `folds` (the fold removal cancels them).
fn edge_counts<'a>(
    wanted: &HashSet<u64>,
    slabs: impl Iterator<Item = &'a dyn ResplitSlab>,
    folds: bool,
) -> HashMap<u64, usize> {
    // edge → (sorted vertex set → orientations seen: bit 0 even, bit 1 odd).
    let mut sets: HashMap<u64, HashMap<[u32; 3], u8>> = HashMap::new();
    let filter = KeyFilter::new(wanted);
    for part in slabs {
        for i in 0..part.len() {
            let t = part.triangle(i);
            if t[0] == u32::MAX {
                continue;
            }
            for k in 0..3 {
                let key = edge_key(t[k], t[(k + 1) % 3]);
                if filter.may_contain(key) && wanted.contains(&key) {
                    let (s, even) = super::finalize::vertex_set(t);
                    *sets.entry(key).or_default().entry(s).or_default() |= if even { 1 } else { 2 };
                }
            }
        }
    }
    sets.into_iter()
        .map(|(key, by_set)| {
            let n = by_set.values().filter(|&&o| !(folds && o == 3)).count();
            (key, n)
        })
        .collect()
}

/// A bitmap over hashed edge keys: most edges of the window are not wanted,
/// and one multiply and one bit test rule them out before the hash set.
struct KeyFilter {
    bits: Vec<u64>,
}

impl KeyFilter {
    /// log2 of the bitmap's size in bits.
    const LOG_BITS: u32 = 16;

    fn new(keys: &HashSet<u64>) -> Self {
        let mut bits = vec![0u64; 1 << (Self::LOG_BITS - 6)];
        for &k in keys {
            let b = Self::bit(k);
            bits[b >> 6] |= 1 << (b & 63);
        }
        KeyFilter { bits }
    }

    fn bit(key: u64) -> usize {
        (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - Self::LOG_BITS)) as usize
    }

    fn may_contain(&self, key: u64) -> bool {
        let b = Self::bit(key);
        self.bits[b >> 6] & (1 << (b & 63)) != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::caps::Cap;

    struct Slab {
        z: usize,
        tris: Vec<[u32; 3]>,
        quads: Vec<SplitQuad>,
    }

    impl CapSlab for Slab {
        fn z(&self) -> usize {
            self.z
        }
        fn caps(&self) -> &[Cap] {
            &[]
        }
        fn triangle(&self, i: usize) -> [u32; 3] {
            self.tris[i]
        }
        fn len(&self) -> usize {
            self.tris.len()
        }
        fn sharp_edges(&self) -> &[(u64, usize)] {
            &[]
        }
    }

    impl ResplitSlab for Slab {
        fn split_quads(&self) -> &[SplitQuad] {
            &self.quads
        }
    }

    /// Two quads (0, 1, 2, 3) and (2, 5, 0, 4), both split along 0–2: the edge
    /// 0–2 is in four triangles.
    fn two_quads_on_one_diagonal() -> (Slab, Slab) {
        let q1 = SplitQuad {
            first: 0,
            ids: [0, 1, 2, 3],
            along02: true,
        };
        let q2 = SplitQuad {
            first: 0,
            ids: [2, 5, 0, 4],
            along02: true,
        };
        let a = Slab {
            z: 0,
            tris: q1.triangles().to_vec(),
            quads: vec![q1],
        };
        let b = Slab {
            z: 1,
            tris: q2.triangles().to_vec(),
            quads: vec![q2],
        };
        (a, b)
    }

    #[test]
    fn the_first_quad_on_a_non_manifold_diagonal_is_split_the_other_way() {
        let (a, b) = two_quads_on_one_diagonal();
        let slabs: Vec<&dyn ResplitSlab> = vec![&a, &b];
        let r = decide(&(0..=1), &slabs, &[], &HashSet::new(), true);
        assert_eq!(
            r,
            [Resplit {
                z: 0,
                first: 0,
                new: [[0, 1, 3], [1, 2, 3]],
            }]
        );
        // The same from the second slab once the first is written: still one.
        let pending: Vec<&dyn ResplitSlab> = vec![&b];
        let written: Vec<&dyn ResplitSlab> = vec![&a];
        assert_eq!(
            decide(&(1..=1), &pending, &written, &HashSet::new(), true).len(),
            1
        );
    }

    #[test]
    fn no_resplit_when_the_edge_is_manifold_or_the_other_diagonal_exists() {
        let (a, mut b) = two_quads_on_one_diagonal();
        // One quad alone: 0–2 has two triangles.
        let alone: Vec<&dyn ResplitSlab> = vec![&a];
        assert!(decide(&(0..=0), &alone, &[], &HashSet::new(), true).is_empty());
        // 1–3 already used by another triangle of the window: no re-split of
        // the first quad, the second is tried instead.
        b.tris.push([1, 3, 7]);
        let slabs: Vec<&dyn ResplitSlab> = vec![&a, &b];
        let r = decide(&(0..=1), &slabs, &[], &HashSet::new(), true);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].z, 1);
        // A quad another repair changed (busy) is never re-split.
        let busy: HashSet<(usize, usize)> = [(1, 0)].into_iter().collect();
        assert!(decide(&(0..=1), &slabs, &[], &busy, true).is_empty());
    }

    #[test]
    fn a_pair_the_fold_removal_cancels_does_not_count() {
        // Quad (0,1,2,3) along 0–2, plus (0,2,9) and its opposite (2,0,9):
        // cancelled by the fold removal, so 0–2 keeps two triangles.
        let q = SplitQuad {
            first: 0,
            ids: [0, 1, 2, 3],
            along02: true,
        };
        let mut tris = q.triangles().to_vec();
        tris.extend([[0, 2, 9], [2, 0, 9]]);
        let s = Slab {
            z: 0,
            tris,
            quads: vec![q],
        };
        let slabs: Vec<&dyn ResplitSlab> = vec![&s];
        assert!(decide(&(0..=0), &slabs, &[], &HashSet::new(), true).is_empty());
        assert_eq!(
            decide(&(0..=0), &slabs, &[], &HashSet::new(), false).len(),
            1
        );
    }
}
