//! The merge map of MERGESHARP (paper Section 5): which vertices collapse onto
//! which selected vertex, and the class a selected vertex ends up with.
//!
//! Built once by the global selection pass from a list of (vertex, target) pairs
//! and consumed by the final pass. Stored as sorted vectors (16 bytes per merged
//! vertex, 9 per class override): lookups are binary searches, iteration is in id
//! order, and the same pairs give the same map whatever order they came in.

use crate::error::{Error, Result};

/// A sparse map vertex id → target vertex id, plus class overrides.
///
/// Invariants (checked by [`MergeMap::from_pairs`]): every source has exactly one
/// target, no target is itself merged away (no chains), no vertex maps to itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MergeMap {
    /// (source, target), sorted by source, sources distinct.
    pairs: Vec<(u64, u64)>,
    /// Distinct targets, sorted.
    targets: Vec<u64>,
    /// (vertex, class), sorted by vertex, vertices distinct.
    classes: Vec<(u64, u8)>,
    /// (vertex, new world position), sorted by vertex, vertices distinct: the
    /// corners that corner completion placed.
    moved: Vec<(u64, [f32; 3])>,
}

impl MergeMap {
    /// The empty map: nothing is merged (dual contouring without MERGESHARP).
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds the map from (source, target) pairs and (vertex, class) overrides,
    /// in any order. Self-pairs and exact repeats are ignored; a source with two
    /// different targets, a target that is itself merged, two different classes
    /// for one vertex or a class above 2 is an error.
    pub fn from_pairs(mut pairs: Vec<(u64, u64)>, mut classes: Vec<(u64, u8)>) -> Result<Self> {
        pairs.retain(|&(s, t)| s != t);
        pairs.sort_unstable();
        pairs.dedup();
        if let Some(w) = pairs.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(Error::Other(format!(
                "merge map: vertex {} merged into both {} and {}",
                w[0].0, w[0].1, w[1].1
            )));
        }
        let mut targets: Vec<u64> = pairs.iter().map(|p| p.1).collect();
        targets.sort_unstable();
        targets.dedup();
        let map = MergeMap {
            pairs,
            targets,
            ..MergeMap::default()
        };
        if let Some(&t) = map.targets.iter().find(|&&t| map.is_merged(t)) {
            return Err(Error::Other(format!(
                "merge map: target vertex {t} is itself merged into {}",
                map.target(t)
            )));
        }
        classes.sort_unstable();
        classes.dedup();
        if let Some(w) = classes.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(Error::Other(format!(
                "merge map: vertex {} given classes {} and {}",
                w[0].0, w[0].1, w[1].1
            )));
        }
        if let Some(c) = classes.iter().find(|c| c.1 > super::CLASS_CORNER) {
            return Err(Error::Other(format!(
                "merge map: vertex {} given class {} (must be 0..=2)",
                c.0, c.1
            )));
        }
        Ok(MergeMap { classes, ..map })
    }

    /// The map with vertices moved to new positions (their class is set by the
    /// class overrides); an error if a vertex is moved twice or is merged away.
    pub fn with_moves(mut self, mut moved: Vec<(u64, [f32; 3])>) -> Result<Self> {
        moved.sort_by_key(|m| m.0);
        if let Some(w) = moved.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(Error::Other(format!(
                "merge map: vertex {} moved twice",
                w[0].0
            )));
        }
        if let Some(m) = moved.iter().find(|m| self.is_merged(m.0)) {
            return Err(Error::Other(format!(
                "merge map: vertex {} is moved but merged away",
                m.0
            )));
        }
        self.moved = moved;
        Ok(self)
    }

    /// The new position of `id`, if it was moved.
    pub fn moved_to(&self, id: u64) -> Option<[f32; 3]> {
        self.moved
            .binary_search_by_key(&id, |m| m.0)
            .ok()
            .map(|i| self.moved[i].1)
    }

    /// Number of merged (dropped) vertices.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when nothing is merged.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The vertex `id` ends up as: its target if merged, else itself.
    pub fn target(&self, id: u64) -> u64 {
        match self.pairs.binary_search_by_key(&id, |p| p.0) {
            Ok(i) => self.pairs[i].1,
            Err(_) => id,
        }
    }

    /// True if `id` is merged into another vertex (and so dropped from the output).
    pub fn is_merged(&self, id: u64) -> bool {
        self.pairs.binary_search_by_key(&id, |p| p.0).is_ok()
    }

    /// True if some vertex is merged into `id`.
    pub fn is_target(&self, id: u64) -> bool {
        self.targets.binary_search(&id).is_ok()
    }

    /// The class override of `id`, if the selection pass gave one.
    pub fn class_override(&self, id: u64) -> Option<u8> {
        self.classes
            .binary_search_by_key(&id, |c| c.0)
            .ok()
            .map(|i| self.classes[i].1)
    }

    /// Number of merged vertices with id below `id`: the shift from a vertex id to
    /// its compact output id.
    pub fn merged_below(&self, id: u64) -> u64 {
        self.pairs.partition_point(|p| p.0 < id) as u64
    }

    /// The highest vertex id the map mentions (source, target or override).
    pub fn max_id(&self) -> Option<u64> {
        let a = self.pairs.last().map(|p| p.0);
        let b = self.targets.last().copied();
        let c = self.classes.last().map(|c| c.0);
        let d = self.moved.last().map(|m| m.0);
        [a, b, c, d].into_iter().flatten().max()
    }

    /// Merged sources in increasing id order (for streaming the vertex list).
    pub fn sources(&self) -> impl Iterator<Item = u64> + '_ {
        self.pairs.iter().map(|p| p.0)
    }

    /// Class overrides in increasing id order.
    pub fn overrides(&self) -> impl Iterator<Item = (u64, u8)> + '_ {
        self.classes.iter().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookups_and_compaction_shift() {
        let m = MergeMap::from_pairs(vec![(7, 3), (2, 3), (9, 8), (2, 3), (5, 5)], vec![(3, 2)])
            .unwrap();
        assert_eq!(m.len(), 3);
        assert_eq!(m.target(2), 3);
        assert_eq!(m.target(5), 5);
        assert_eq!(m.target(4), 4);
        assert!(m.is_merged(9) && !m.is_merged(8));
        assert!(m.is_target(3) && m.is_target(8) && !m.is_target(2));
        assert_eq!(m.class_override(3), Some(2));
        assert_eq!(m.class_override(2), None);
        assert_eq!(m.merged_below(0), 0);
        assert_eq!(m.merged_below(3), 1);
        assert_eq!(m.merged_below(8), 2);
        assert_eq!(m.merged_below(100), 3);
        assert_eq!(m.max_id(), Some(9));
        assert_eq!(m.sources().collect::<Vec<_>>(), vec![2, 7, 9]);
    }

    #[test]
    fn order_of_pairs_does_not_matter() {
        let a = MergeMap::from_pairs(vec![(1, 0), (4, 5), (6, 5)], vec![(5, 1)]).unwrap();
        let b = MergeMap::from_pairs(vec![(6, 5), (1, 0), (4, 5)], vec![(5, 1)]).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn inconsistent_maps_are_refused() {
        assert!(MergeMap::from_pairs(vec![(1, 2), (1, 3)], vec![]).is_err());
        assert!(MergeMap::from_pairs(vec![(1, 2), (2, 3)], vec![]).is_err());
        assert!(MergeMap::from_pairs(vec![], vec![(1, 1), (1, 2)]).is_err());
        assert!(MergeMap::from_pairs(vec![], vec![(1, 3)]).is_err());
    }
}
