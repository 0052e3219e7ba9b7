//! Unpinching (a repair of the final pass, not in the paper): where merging
//! brought two sheets of the surface onto one edge — the lips of a slot a
//! voxel or two wide, two walls of a thin gap, both sides of a small hole's
//! rim — that edge has four triangles, two of each sheet, and the mesh is not
//! a manifold there. The merged vertex at one end of it then has two fans:
//! walking around it from triangle to triangle across shared edges, the
//! triangles fall into two cycles that meet only on the pinched edge. The
//! second fan gets its own copy of the vertex (a new id after every other
//! vertex, at the same position and with the same class), so each sheet keeps
//! its own edge and the mesh is manifold along it; the other end of the edge
//! stays one vertex, shared by the two sheets. The same holds for more fans
//! (three sheets, or two pinched edges at one vertex) and for fans that share
//! no edge at all (two sheets touching at the vertex): every fan after the
//! first gets a copy.
//!
//! Streaming: the written triangles of each slab pass through a window of
//! slabs before they reach the spool. A merge target's triangles lie within
//! [`WINDOW_REACH`] slabs of it, so once the window holds the
//! [`FAN_REACH`] slabs after the slab about to leave it, every fan around a
//! target first seen in that slab is whole; each target is examined once,
//! when its first triangle is about to leave. The triangles leave in the
//! order they came, so a mesh without a pinch is written byte for byte as
//! without this step.

use super::finalize::WINDOW_REACH;
use crate::error::{Error, Result};
use std::collections::{HashMap, HashSet, VecDeque};

/// Slabs after a slab that a fan around a target seen in it can reach: its
/// triangles lie within [`WINDOW_REACH`] of the target's slab, on either side.
pub(super) const FAN_REACH: usize = 2 * WINDOW_REACH;

/// A triangle's place in the window: (slab, index in slab).
type Place = (usize, usize);

/// The window of written triangles and the fans of the merge targets in it.
pub(super) struct Unpincher {
    /// Slabs in the window, consecutive z.
    window: VecDeque<(usize, Vec<[u32; 3]>)>,
    /// Merge targets seen so far (output ids).
    targets: HashSet<u32>,
    /// Each target's triangles in the window.
    fans: HashMap<u32, Vec<Place>>,
    /// Targets already examined.
    examined: HashSet<u32>,
    /// Id of the next copy.
    next_id: u64,
    /// Largest vertex count allowed.
    max_vertices: u64,
    /// Copy k (output id `first_copy + k`) is a copy of vertex `copies[k]`.
    pub(super) copies: Vec<u32>,
}

impl Unpincher {
    /// A window for a mesh of `n_vertices` vertices (the copies are numbered
    /// after them), at most `max_vertices` in all.
    pub(super) fn new(n_vertices: u64, max_vertices: u64) -> Self {
        Unpincher {
            window: VecDeque::new(),
            targets: HashSet::new(),
            fans: HashMap::new(),
            examined: HashSet::new(),
            next_id: n_vertices,
            max_vertices,
            copies: Vec::new(),
        }
    }

    /// Adds slab `z`'s written triangles (slabs come in order, each once) and
    /// the merge targets among their corners; writes through `out` every slab
    /// whose fans are now whole.
    pub(super) fn push(
        &mut self,
        z: usize,
        triangles: Vec<[u32; 3]>,
        targets: impl IntoIterator<Item = u32>,
        out: &mut dyn FnMut([u32; 3]) -> Result<()>,
    ) -> Result<()> {
        self.targets.extend(targets);
        for (i, t) in triangles.iter().enumerate() {
            for v in corners(t) {
                if self.targets.contains(&v) {
                    self.fans.entry(v).or_default().push((z, i));
                }
            }
        }
        self.window.push_back((z, triangles));
        while self.window.front().is_some_and(|f| f.0 + FAN_REACH < z) {
            self.flush_front(out)?;
        }
        Ok(())
    }

    /// Writes every slab left in the window (after the last slab).
    pub(super) fn finish(&mut self, out: &mut dyn FnMut([u32; 3]) -> Result<()>) -> Result<()> {
        while !self.window.is_empty() {
            self.flush_front(out)?;
        }
        Ok(())
    }

    /// Examines the targets first seen in the front slab, then writes it.
    fn flush_front(&mut self, out: &mut dyn FnMut([u32; 3]) -> Result<()>) -> Result<()> {
        let Some((z, tris)) = self.window.front() else {
            return Ok(());
        };
        let z = *z;
        let mut todo = Vec::new();
        for t in tris {
            for v in corners(t) {
                if self.targets.contains(&v) && self.examined.insert(v) {
                    todo.push(v);
                }
            }
        }
        for v in todo {
            self.examine(v)?;
        }
        let Some((_, tris)) = self.window.pop_front() else {
            return Ok(());
        };
        for t in &tris {
            out(*t)?;
            for v in corners(t) {
                if let Some(f) = self.fans.get_mut(&v) {
                    f.retain(|p| p.0 != z);
                    if f.is_empty() {
                        // Its last triangle left: it cannot come back (its
                        // triangles span at most FAN_REACH + 1 slabs), so the
                        // window's state stays bounded by the window.
                        self.fans.remove(&v);
                        self.targets.remove(&v);
                        self.examined.remove(&v);
                    }
                }
            }
        }
        Ok(())
    }

    /// Gives each extra fan around target `a` its own copy of `a`.
    fn examine(&mut self, a: u32) -> Result<()> {
        // Each copy takes one fan off; a vertex has few.
        for _ in 0..4 {
            let fan = self.fans.get(&a).cloned().unwrap_or_default();
            let wedges: Vec<Wedge> = fan
                .iter()
                .filter_map(|&p| self.triangle(p).and_then(|t| wedge(t, a, p)))
                .collect();
            let Some(second) = second_fan(&wedges) else {
                return Ok(());
            };
            if self.next_id >= self.max_vertices {
                return Err(Error::Other(format!(
                    "unpinching needs more than {} vertices",
                    self.max_vertices
                )));
            }
            let copy = self.next_id as u32;
            self.next_id += 1;
            self.copies.push(a);
            let moved: Vec<Place> = second.iter().map(|&w| wedges[w].place).collect();
            for &p in &moved {
                if let Some(t) = self.triangle_mut(p) {
                    for v in t.iter_mut().filter(|v| **v == a) {
                        *v = copy;
                    }
                }
            }
            if let Some(f) = self.fans.get_mut(&a) {
                f.retain(|p| !moved.contains(p));
            }
            self.targets.insert(copy);
            self.examined.insert(copy);
            self.fans.insert(copy, moved);
        }
        Ok(())
    }

    fn triangle(&self, (z, i): Place) -> Option<&[u32; 3]> {
        let first = self.window.front()?.0;
        self.window.get(z.checked_sub(first)?)?.1.get(i)
    }

    fn triangle_mut(&mut self, (z, i): Place) -> Option<&mut [u32; 3]> {
        let first = self.window.front()?.0;
        self.window.get_mut(z.checked_sub(first)?)?.1.get_mut(i)
    }

    /// Copies made so far.
    pub(super) fn count(&self) -> u64 {
        self.copies.len() as u64
    }
}

/// A triangle's distinct corners (a corner repeated is listed once).
fn corners(t: &[u32; 3]) -> impl Iterator<Item = u32> + '_ {
    let [a, b, c] = *t;
    [
        Some(a),
        (b != a).then_some(b),
        (c != a && c != b).then_some(c),
    ]
    .into_iter()
    .flatten()
}

/// One triangle around a vertex v, seen from v: the triangle (v, from, to)
/// in its own orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Wedge {
    from: u32,
    to: u32,
    place: Place,
}

/// Triangle `t` at `place` as a wedge around `v` (`None` if `v` is not a corner).
fn wedge(t: &[u32; 3], v: u32, place: Place) -> Option<Wedge> {
    let k = t.iter().position(|&c| c == v)?;
    Some(Wedge {
        from: t[(k + 1) % 3],
        to: t[(k + 2) % 3],
        place,
    })
}

/// The wedges of a pinched vertex's last fan, if it has more than one: the
/// wedges split into fans (see [`fans`]), and the fan whose first triangle
/// comes latest moves to a copy (so the fan met first keeps the vertex; with
/// more fans, each call takes one more off). `None` for a manifold vertex (one
/// fan) and for a vertex whose wedges do not close into fans (a boundary).
fn second_fan(wedges: &[Wedge]) -> Option<Vec<usize>> {
    let fans = fans(wedges)?;
    if fans.len() < 2 {
        return None;
    }
    let start = |c: &Vec<usize>| c.iter().map(|&k| wedges[k].place).min();
    fans.into_iter().max_by_key(start)
}

/// The wedges around a vertex split into fans: cycles of wedges, each joined
/// to the next across a shared edge, that pass each neighbour once. Two
/// sheets merged onto one edge give two fans meeting on that edge's far end;
/// two sheets touching at the vertex only, two fans with no neighbour in
/// common. Walks from the first unused wedge along unused wedges (the first
/// leaving a neighbour) until a neighbour repeats, and cuts the cycle off
/// there, so the split is the same for the same triangles. `None` unless
/// every neighbour has as many wedges arriving as leaving (else the vertex
/// lies on a boundary).
fn fans(wedges: &[Wedge]) -> Option<Vec<Vec<usize>>> {
    let mut leaving: HashMap<u32, Vec<usize>> = HashMap::new();
    let mut balance: HashMap<u32, i64> = HashMap::new();
    for (k, w) in wedges.iter().enumerate() {
        leaving.entry(w.from).or_default().push(k);
        *balance.entry(w.from).or_default() += 1;
        *balance.entry(w.to).or_default() -= 1;
    }
    if balance.values().any(|&b| b != 0) {
        return None;
    }
    let mut used = vec![false; wedges.len()];
    let mut fans = Vec::new();
    while let Some(first) = (0..wedges.len()).find(|&k| !used[k]) {
        let mut path = vec![first];
        let mut neighbours = vec![wedges[first].from];
        loop {
            let at = wedges[path[path.len() - 1]].to;
            if let Some(i) = neighbours.iter().position(|&v| v == at) {
                let fan = path.split_off(i);
                for &k in &fan {
                    used[k] = true;
                }
                fans.push(fan);
                break;
            }
            // `at` is not on the path, so none of its leaving wedges is; with
            // arrivals and departures balanced one of them is still unused.
            let next = leaving.get(&at)?.iter().copied().find(|&k| !used[k])?;
            path.push(next);
            neighbours.push(at);
        }
    }
    Some(fans)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed fan (cycle) of triangles around vertex `v` over the ring
    /// `ring`, in slab 0 from index `first`.
    fn fan(v: u32, ring: &[u32]) -> Vec<[u32; 3]> {
        (0..ring.len())
            .map(|k| [v, ring[k], ring[(k + 1) % ring.len()]])
            .collect()
    }

    fn run(slabs: Vec<Vec<[u32; 3]>>, targets: &[u32], n: u64) -> (Vec<[u32; 3]>, Vec<u32>) {
        let mut u = Unpincher::new(n, 1 << 31);
        let mut out = Vec::new();
        let mut sink = |t: [u32; 3]| {
            out.push(t);
            Ok(())
        };
        for (z, s) in slabs.into_iter().enumerate() {
            u.push(z, s, targets.iter().copied(), &mut sink).unwrap();
        }
        u.finish(&mut sink).unwrap();
        (out, u.copies)
    }

    fn edge_count(tris: &[[u32; 3]], a: u32, b: u32) -> usize {
        tris.iter()
            .filter(|t| t.contains(&a) && t.contains(&b))
            .count()
    }

    #[test]
    fn a_manifold_mesh_passes_unchanged_and_in_order() {
        // Two fans around targets 0 and 10 over separate rings, in three slabs.
        let a = fan(0, &[1, 2, 3, 4]);
        let b = fan(10, &[11, 12, 13]);
        let slabs = vec![
            a[..2].to_vec(),
            [&a[2..], &b[..1]].concat(),
            b[1..].to_vec(),
        ];
        let all: Vec<[u32; 3]> = slabs.concat();
        let (out, copies) = run(slabs, &[0, 10], 14);
        assert_eq!(out, all);
        assert!(copies.is_empty());
    }

    #[test]
    fn two_fans_on_one_edge_get_a_vertex_each() {
        // Vertex 0 with two fans that share the edge 0–1: over rings
        // 1,2,3,4 and 1,5,6 — edge 0–1 has four triangles.
        let first = fan(0, &[1, 2, 3, 4]);
        let second = fan(0, &[1, 5, 6]);
        let slabs = vec![first.clone(), second.clone()];
        assert_eq!(edge_count(&slabs.concat(), 0, 1), 4);
        let (out, copies) = run(slabs, &[0], 7);
        assert_eq!(copies, vec![0]);
        // The fan met first keeps vertex 0; the other now uses copy 7.
        assert_eq!(&out[..4], &first[..]);
        let moved: Vec<[u32; 3]> = second
            .iter()
            .map(|t| t.map(|v| if v == 0 { 7 } else { v }))
            .collect();
        assert_eq!(&out[4..], &moved[..]);
        assert_eq!(edge_count(&out, 0, 1), 2);
        assert_eq!(edge_count(&out, 7, 1), 2);
    }

    #[test]
    fn three_fans_on_two_edges_and_a_touching_fan_get_a_vertex_each() {
        // Vertex 0: a fan over 1,2,3,4,5; a second sharing edge 0–1 (over
        // 1,6,7); a third sharing edge 0–3 (over 3,8,9); a fourth sharing
        // no neighbour (over 10,11,12: two sheets touching at the vertex).
        let fans = [
            fan(0, &[1, 2, 3, 4, 5]),
            fan(0, &[1, 6, 7]),
            fan(0, &[3, 8, 9]),
            fan(0, &[10, 11, 12]),
        ];
        let (out, copies) = run(fans.to_vec(), &[0], 13);
        assert_eq!(copies, vec![0, 0, 0]);
        assert_eq!(&out[..5], &fans[0][..]);
        for (f, copy) in fans[1..].iter().zip([15, 14, 13]) {
            let at = out.iter().position(|t| t[1..] == f[0][1..]).unwrap();
            assert!(out[at..at + 3].iter().all(|t| t[0] == copy), "{out:?}");
        }
        for (a, b) in [(0, 1), (0, 3)] {
            assert_eq!(edge_count(&out, a, b), 2);
        }
    }

    #[test]
    fn other_shapes_are_left_alone() {
        // An open fan (a boundary) and a vertex that is not a target.
        let open: Vec<[u32; 3]> = fan(0, &[1, 2, 3, 4])[..3].to_vec();
        let (out, copies) = run(vec![open.clone()], &[0], 5);
        assert_eq!((out, copies.len()), (open, 0));
        let pinched = [fan(0, &[1, 2, 3, 4]), fan(0, &[1, 5, 6])].concat();
        let (out, copies) = run(vec![pinched.clone()], &[], 7);
        assert_eq!((out, copies.len()), (pinched, 0));
    }
}
