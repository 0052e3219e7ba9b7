//! Pockets in the final pass: three triangles fanned around a merge target
//! beside its own surface are replaced by the triangle they stand on.
//!
//! Merging pulls the vertices of a selected cube's 26 neighbours onto it. Where
//! the surface folds there, it can leave, beside the vertex v's proper fan, a
//! *pocket*: three triangles (v, a, b), (v, b, c), (v, c, a) closing a tent over
//! the triangle (a, b, c), usually of no volume (two of its faces point opposite
//! ways). Each edge v–a, v–b, v–c then has three or four triangles: the mesh is
//! not a manifold there, FINDSHARP skips those edges, and a sharp-edge chain
//! that should end at v stops one edge short of it. The tent is replaced by its
//! base (a, b, c), which runs a → b → c as the tent's rim does, so the
//! triangles across the rim still meet it consistently; v keeps its own fan.
//!
//! Found from v's *link*: the directed edges a → b of its triangles (v, a, b).
//! In a manifold the link is one cycle; a 3-cycle a → b → c → a in a link of
//! more than three vertices is a pocket. Every triangle containing a merge
//! target lies within 2·WINDOW_REACH slabs of the first one, so a target is
//! decided when the earliest slab holding one of its triangles is written,
//! with all of them known; decisions run in write order (independent of the
//! thread count).

use super::caps::CapSlab;
use std::collections::{HashMap, HashSet};

/// The slab triangles a pocket decision reads: those of a cap decision
/// (a removed triangle reads [`REMOVED`]), plus the merge targets' corners.
pub(super) trait PocketSlab: CapSlab {
    /// (merge-target output id, triangle index) for each target corner of each
    /// triangle.
    fn target_corners(&self) -> &[(u32, usize)];
}

/// The ids a removed triangle is set to (never written).
pub(super) const REMOVED: [u32; 3] = [u32::MAX; 3];

/// One pocket to close: `base` replaces triangle `keep`, `dropped` go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct PocketFix {
    pub keep: (usize, usize),
    pub base: [u32; 3],
    pub dropped: [(usize, usize); 2],
}

/// Merge targets → their triangles, over the slabs of the window.
#[derive(Default)]
pub(super) struct Pockets {
    index: HashMap<u32, Vec<(usize, usize)>>,
    /// Pockets closed.
    pub count: u64,
}

impl Pockets {
    /// Indexes a slab entering the window.
    pub fn add(&mut self, part: &dyn PocketSlab) {
        for &(v, i) in part.target_corners() {
            self.index.entry(v).or_default().push((part.z(), i));
        }
    }

    /// Forgets a slab leaving the window.
    pub fn remove(&mut self, part: &dyn PocketSlab) {
        let z = part.z();
        for &(v, _) in part.target_corners() {
            if let Some(list) = self.index.get_mut(&v) {
                list.retain(|e| e.0 != z);
                if list.is_empty() {
                    self.index.remove(&v);
                }
            }
        }
    }

    /// The pockets of the targets whose earliest triangle lies in slabs `zs`
    /// (all their triangles are in `slabs`), skipping triangles in `busy`.
    pub fn decide(
        &mut self,
        zs: &std::ops::RangeInclusive<usize>,
        slabs: &[&dyn PocketSlab],
        busy: &HashSet<(usize, usize)>,
    ) -> Vec<PocketFix> {
        let mut targets: Vec<u32> = self
            .index
            .iter()
            .filter(|(_, tris)| {
                tris.iter()
                    .map(|t| t.0)
                    .min()
                    .is_some_and(|z| zs.contains(&z))
            })
            .map(|(&v, _)| v)
            .collect();
        targets.sort_unstable();
        let mut used: HashSet<(usize, usize)> = HashSet::new();
        let mut fixes = Vec::new();
        for v in targets {
            let Some(tris) = self.index.get(&v) else {
                continue;
            };
            let fan = current_fan(v, tris, slabs);
            for fix in pockets_of(&fan) {
                let all = [fix.keep, fix.dropped[0], fix.dropped[1]];
                if all.iter().any(|t| busy.contains(t) || used.contains(t)) {
                    continue;
                }
                used.extend(all);
                fixes.push(fix);
                self.count += 1;
            }
        }
        fixes
    }
}

/// One triangle (v, a, b) of a vertex v's fan: ((slab, index), (a, b)).
type FanTriangle = ((usize, usize), (u32, u32));

/// v's triangles with the triangle = (v, a, b) up to rotation, sorted by
/// (slab, index).
fn current_fan(v: u32, tris: &[(usize, usize)], slabs: &[&dyn PocketSlab]) -> Vec<FanTriangle> {
    let mut fan = Vec::new();
    for &(z, i) in tris {
        let Some(part) = slabs.iter().find(|s| s.z() == z) else {
            continue;
        };
        let t = part.triangle(i);
        if let Some(k) = (0..3).find(|&k| t[k] == v) {
            fan.push(((z, i), (t[(k + 1) % 3], t[(k + 2) % 3])));
        }
    }
    fan.sort_unstable();
    fan.dedup();
    fan
}

/// The pockets in one vertex's fan: 3-cycles of its link when the link has
/// more than three vertices. Each triangle is in at most one pocket.
fn pockets_of(fan: &[FanTriangle]) -> Vec<PocketFix> {
    let mut link: Vec<u32> = fan.iter().flat_map(|f| [f.1 .0, f.1 .1]).collect();
    link.sort_unstable();
    link.dedup();
    if link.len() <= 3 {
        return Vec::new();
    }
    let from = |a: u32| fan.iter().filter(move |f| f.1 .0 == a);
    let mut taken: HashSet<(usize, usize)> = HashSet::new();
    let mut out = Vec::new();
    for first in fan {
        let (a, b) = first.1;
        if taken.contains(&first.0) {
            continue;
        }
        let found = from(b).find_map(|second| {
            let c = second.1 .1;
            let third = from(c).find(|t| t.1 .1 == a && !taken.contains(&t.0))?;
            let distinct = c != a && second.0 != first.0 && third.0 != first.0;
            (distinct && !taken.contains(&second.0) && third.0 != second.0)
                .then_some((second.0, third.0, c))
        });
        if let Some((second, third, c)) = found {
            taken.extend([first.0, second, third]);
            out.push(PocketFix {
                keep: first.0,
                base: [a, b, c],
                dropped: [second, third],
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_three_triangle_tent_beside_a_fan_is_a_pocket() {
        // v = 0 with a proper fan over 1,2,3,4 and a tent over 5,6,7.
        let t = |z, i, a, b| ((z, i), (a, b));
        let fan = vec![
            t(0, 0, 1, 2),
            t(0, 1, 2, 3),
            t(0, 2, 3, 4),
            t(0, 3, 4, 1),
            t(1, 0, 5, 6),
            t(1, 1, 6, 7),
            t(1, 2, 7, 5),
        ];
        let p = pockets_of(&fan);
        assert_eq!(
            p,
            vec![PocketFix {
                keep: (1, 0),
                base: [5, 6, 7],
                dropped: [(1, 1), (1, 2)]
            }]
        );
        // A manifold fan of valence 3 is not a pocket.
        assert!(pockets_of(&fan[4..]).is_empty());
        // Nor a manifold fan of valence 4.
        assert!(pockets_of(&fan[..4]).is_empty());
    }
}
