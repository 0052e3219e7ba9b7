//! Dual Marching Cubes, slab by slab (Nielson's DMC, paper Sections 3 and 5).
//!
//! In: the scalar z-slices around slab z in a [`SliceWindow`], the grid dims and
//! the isovalue. Out ([`SlabDmc`]): the *active cubes* of slab z (the cubes between
//! slices z and z+1 with at least one bipolar edge, i.e. min < iso ≤ max), each with
//! its [`CubeCase`] and number of patches, and one dual *quad* of four
//! [`PatchRef`]s for every bipolar grid edge that slab z owns.
//!
//! Each patch of an active cube (one loop of the table in [`table`]) is one DMC
//! vertex; MERGESHARP places it (src/sharp) and later merges it with selected sharp
//! vertices. The quads are the mesh's connectivity.
//!
//! **Edge ownership.** Slab z owns the three grid edges leaving the lowest corner of
//! each of its cubes: the x- and y-edges lying in slice z and the z-edges between
//! slices z and z+1. Every grid edge that has four cubes around it is the lowest-corner
//! edge of exactly one cube, so calling [`SlabExtractor::extract`] for z = 0 … nz−2
//! emits each quad exactly once. Edges with fewer than four cubes (on the grid
//! boundary) give no quad: the surface is left open there.
//!
//! **Window.** The quads of slice z reach the cubes of slab z−1, and a cube's patch
//! numbering can depend on its face neighbours (the rare split faces, see
//! [`table`]), so one call reads slices z−2 … z+2 (those inside the grid): a window of
//! [`SlabExtractor::WINDOW_BEHIND`] + 1 + [`SlabExtractor::WINDOW_AHEAD`] = 5 slices,
//! the same window RELIABLEGRAD keeps.
//!
//! **Quad order and orientation.** Quads come in cube order (x fastest, then y),
//! then edge axis x, y, z. The four cubes around an edge along axis d are listed
//! counter-clockwise about +d in the (d+1, d+2) plane when the edge's lower end is
//! ≥ iso, clockwise otherwise, so the right-hand-rule normal of the quad (over cube
//! centres) points from the ≥ iso end of the edge towards the < iso end:
//!
//! ```text
//!     v = axis d+2
//!     │   p−e_u ───── p            edge along d at p, seen from +d (d towards you);
//!     │     │    ·    │            lower end ≥ iso: p, p−e_u, p−e_u−e_v, p−e_v
//!     │  p−e_u−e_v ── p−e_v        lower end < iso: p, p−e_v, p−e_u−e_v, p−e_u
//!     └──────────── u = axis d+1
//! ```
//!
//! **Row skipping.** Most of a CT volume holds no bipolar edge. Each row of samples
//! is classified once as all below, all ≥ or mixed (cached from the previous call),
//! and a row of cubes whose four sample rows are all below or all ≥ is skipped
//! without computing a single config.

pub mod table;

pub use table::{
    config, doubly_crossed_faces, is_ambiguous, is_bipolar, needs_split, patch_of_edge, patches,
    CubeCase, Patches, CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS, FACE_CORNERS, FACE_EDGES,
    MAX_PATCHES, NO_PATCH, OPPOSITE_FACE,
};

use crate::error::{Error, Result};
use crate::grid::{active_cubes_row, BitPlane, SliceWindow};

/// One DMC vertex: patch `patch` of the cube whose lowest corner is `cube`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PatchRef {
    /// Grid index (x, y, z) of the cube's lowest corner.
    pub cube: [u32; 3],
    /// Patch number within the cube (see [`Patches::patch_loop`]).
    pub patch: u8,
}

/// A dual quad: the patches of the four cubes around one bipolar grid edge, in
/// cyclic order, oriented from the edge's ≥ iso end towards its < iso end.
pub type DualQuad = [PatchRef; 4];

/// An active cube of a slab.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActiveCube {
    /// Grid index (x, y, z) of the cube's lowest corner.
    pub cube: [u32; 3],
    /// Its table entry: config (bit c set iff corner c ≥ iso) and split face.
    pub case: CubeCase,
    /// Number of patches = number of DMC vertices in the cube (1 ..= 4).
    pub patches: u8,
}

/// What one slab call produces; reuse it across calls so the hot loop does not
/// allocate once the vectors have grown.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlabDmc {
    /// The slab: cubes between slices `z` and `z + 1`.
    pub z: usize,
    /// Active cubes, x fastest then y.
    pub cubes: Vec<ActiveCube>,
    /// Quads of the edges this slab owns, in the order of their owning cube, then
    /// axis x, y, z.
    pub quads: Vec<DualQuad>,
}

/// How a row of samples compares with the isovalue.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowClass {
    /// Every sample < iso (or NaN).
    Below,
    /// Every sample ≥ iso.
    Above,
    /// Both kinds.
    Mixed,
}

/// Row classes of one slice, remembered for the next call.
#[derive(Clone, Debug, Default)]
struct RowCache {
    z: Option<usize>,
    rows: Vec<RowClass>,
}

/// Runs DMC on one slab at a time over a grid of fixed dims and isovalue.
#[derive(Clone, Debug)]
pub struct SlabExtractor {
    dims: [usize; 3],
    iso: f32,
    cache: [RowCache; 2],
}

/// The on-grid slices z−2 … z+2 of one call, with index helpers.
struct Slices<'a> {
    nx: usize,
    z0: isize,
    s: [Option<&'a [f32]>; 5],
    /// The same slices classified against the isovalue, where the caller has
    /// them ([`SlabExtractor::extract_classified`]).
    planes: [Option<&'a BitPlane>; 5],
}

impl Slices<'_> {
    /// Sample (x, y, z); the caller guarantees it lies in the grid and window.
    fn at(&self, x: usize, y: usize, z: usize) -> f32 {
        match self.s[(z as isize - self.z0) as usize] {
            Some(s) => s[y * self.nx + x],
            None => f32::NAN,
        }
    }

    /// Sample (x, y, z) ≥ iso (NaN and off-grid slices are below), from the
    /// slice's bit plane when there is one.
    fn is_above(&self, x: usize, y: usize, z: usize, iso: f32) -> bool {
        match self.planes[(z as isize - self.z0) as usize] {
            Some(p) => p.get(x, y),
            None => self.at(x, y, z) >= iso,
        }
    }

    /// The bit plane of slice z, if the caller gave one.
    fn plane(&self, z: usize) -> Option<&BitPlane> {
        self.planes[(z as isize - self.z0) as usize]
    }

    /// Slice z (in the window by construction).
    fn slice(&self, z: usize) -> &[f32] {
        self.s[(z as isize - self.z0) as usize].unwrap_or(&[])
    }
}

impl SlabExtractor {
    /// Slices behind slab z that a call reads (z−2, z−1).
    pub const WINDOW_BEHIND: usize = 2;
    /// Slices ahead of slice z that a call reads (z+1, z+2).
    pub const WINDOW_AHEAD: usize = 2;

    /// An extractor for a grid of `dims` samples and isovalue `iso`. Errors if the
    /// isovalue is NaN or a dimension does not fit the `u32` cube indices.
    pub fn new(dims: [usize; 3], iso: f32) -> Result<Self> {
        if iso.is_nan() {
            return Err(Error::Usage("the isovalue is NaN".into()));
        }
        if dims.iter().any(|&n| n > u32::MAX as usize) {
            return Err(Error::Other(format!(
                "grid dims {dims:?} exceed the 2^32 samples per axis DMC supports"
            )));
        }
        Ok(SlabExtractor {
            dims,
            iso,
            cache: Default::default(),
        })
    }

    /// Forgets the row classes cached from earlier calls. Needed only before
    /// reusing the extractor on a *different* volume of the same dims: the cache
    /// is keyed by slice index, so within one volume calls may come in any order.
    pub fn reset(&mut self) {
        self.cache = Default::default();
    }

    /// The grid dims.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The isovalue.
    pub fn iso(&self) -> f32 {
        self.iso
    }

    /// DMC for slab `z` (0 ≤ z ≤ nz−2): fills `out` with the slab's active cubes
    /// and the quads of the edges it owns. `window` must hold every slice of
    /// z−2 … z+2 that lies in the grid; an error (not a panic) otherwise.
    pub fn extract(
        &mut self,
        window: &SliceWindow<f32>,
        z: usize,
        out: &mut SlabDmc,
    ) -> Result<()> {
        self.extract_classified(window, &[None; 5], z, out)
    }

    /// [`SlabExtractor::extract`], with `planes[k]` (if given) the
    /// classification of slice z − 2 + k against the isovalue
    /// ([`BitPlane::set_above`]): the active cubes are then found 64 at a
    /// time from the bits, and corners are read from the bits instead of the
    /// samples. The result is the same.
    pub fn extract_classified(
        &mut self,
        window: &SliceWindow<f32>,
        planes: &[Option<&BitPlane>; 5],
        z: usize,
        out: &mut SlabDmc,
    ) -> Result<()> {
        let mut slices = self.slices(window, z)?;
        let [nx, ny, _] = self.dims;
        for (slot, plane) in slices.planes.iter_mut().zip(planes) {
            *slot = plane.filter(|p| p.dims() == [nx, ny]);
        }
        out.z = z;
        out.cubes.clear();
        out.quads.clear();
        if let (Some(a), Some(b)) = (slices.plane(z), slices.plane(z + 1)) {
            let mut active = vec![0u64; a.row(0).len()];
            for y in 0..ny - 1 {
                if active_cubes_row(a, b, y, &mut active) {
                    self.scan_active(&slices, &active, [a, b], y, z, out)?;
                }
            }
            return Ok(());
        }
        self.classify(&slices, z, 0);
        self.classify(&slices, z + 1, 1);
        for y in 0..ny - 1 {
            if self.row_is_uniform(y) {
                continue;
            }
            self.scan_row(&slices, y, z, out)?;
        }
        Ok(())
    }

    /// [`SlabExtractor::scan_row`] for the cubes of row (y, z) set in
    /// `active`, their corners read from the slices' bit planes `[a, b]`.
    fn scan_active(
        &self,
        s: &Slices,
        active: &[u64],
        [a, b]: [&BitPlane; 2],
        y: usize,
        z: usize,
        out: &mut SlabDmc,
    ) -> Result<()> {
        let col = |x: usize| {
            u8::from(a.get(x, y))
                | u8::from(a.get(x, y + 1)) << 1
                | u8::from(b.get(x, y)) << 2
                | u8::from(b.get(x, y + 1)) << 3
        };
        for (i, &word) in active.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let x = 64 * i + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let config = spread(col(x)) | (spread(col(x + 1)) << 1);
                self.push_cube(s, [x, y, z], config, out)?;
            }
        }
        Ok(())
    }

    /// Checks the window and z, and collects the slices a call reads.
    fn slices<'a>(&self, window: &'a SliceWindow<f32>, z: usize) -> Result<Slices<'a>> {
        let [nx, ny, nz] = self.dims;
        if nx < 2 || ny < 2 || nz < 2 || z > nz - 2 {
            return Err(Error::Other(format!(
                "DMC slab {z} does not exist in a grid of dims {:?}",
                self.dims
            )));
        }
        if window.slice_len() != nx * ny || window.depth() != nz {
            return Err(Error::Other(format!(
                "DMC window holds slices of {} samples over depth {}, the grid is {:?}",
                window.slice_len(),
                window.depth(),
                self.dims
            )));
        }
        let z0 = z as isize - Self::WINDOW_BEHIND as isize;
        let mut s = [None; 5];
        for (k, slot) in s.iter_mut().enumerate() {
            let zk = z0 + k as isize;
            if zk < 0 || zk >= nz as isize {
                continue;
            }
            if !window.range().contains(&(zk as usize)) {
                return Err(Error::Other(format!(
                    "DMC slab {z} needs slice {zk}, the window holds {:?}",
                    window.range()
                )));
            }
            *slot = window.get(zk);
        }
        Ok(Slices {
            nx,
            z0,
            s,
            planes: [None; 5],
        })
    }

    /// Row classes of slice `z` into cache slot `slot`, reusing the other slot if
    /// it already holds slice `z` (the previous call's upper slice).
    fn classify(&mut self, slices: &Slices, z: usize, slot: usize) {
        if self.cache[slot].z == Some(z) {
            return;
        }
        if self.cache[1 - slot].z == Some(z) {
            self.cache.swap(0, 1);
            return;
        }
        let (nx, iso) = (self.dims[0], self.iso);
        let cache = &mut self.cache[slot];
        cache.rows.clear();
        cache.rows.extend(
            slices
                .slice(z)
                .chunks_exact(nx)
                .map(|r| classify_row(r, iso)),
        );
        cache.z = Some(z);
    }

    /// True if the four sample rows of cube row `y` are all below or all ≥ iso.
    fn row_is_uniform(&self, y: usize) -> bool {
        let (a, b) = (&self.cache[0].rows, &self.cache[1].rows);
        let rows = [a[y], a[y + 1], b[y], b[y + 1]];
        rows.iter().all(|&r| r == RowClass::Below) || rows.iter().all(|&r| r == RowClass::Above)
    }

    /// Finds the active cubes of cube row (y, z) and emits their quads.
    fn scan_row(&self, s: &Slices, y: usize, z: usize, out: &mut SlabDmc) -> Result<()> {
        let nx = self.dims[0];
        let mut left = self.column_bits(s, 0, y, z);
        for x in 0..nx - 1 {
            let right = self.column_bits(s, x + 1, y, z);
            let config = spread(left) | (spread(right) << 1);
            left = right;
            if config == 0 || config == 0xff {
                continue;
            }
            self.push_cube(s, [x, y, z], config, out)?;
        }
        Ok(())
    }

    /// Adds active cube `c` with corner config `config` and its quads.
    fn push_cube(&self, s: &Slices, c: [usize; 3], config: u8, out: &mut SlabDmc) -> Result<()> {
        let case = self.case_with_config(s, c, config);
        out.cubes.push(ActiveCube {
            cube: c.map(|v| v as u32),
            case,
            patches: case.patches().count() as u8,
        });
        self.emit_quads(s, c, config, out)
    }

    /// The ≥ iso bits of the four samples (y,z), (y+1,z), (y,z+1), (y+1,z+1) at x.
    fn column_bits(&self, s: &Slices, x: usize, y: usize, z: usize) -> u8 {
        let iso = self.iso;
        u8::from(s.at(x, y, z) >= iso)
            | u8::from(s.at(x, y + 1, z) >= iso) << 1
            | u8::from(s.at(x, y, z + 1) >= iso) << 2
            | u8::from(s.at(x, y + 1, z + 1) >= iso) << 3
    }

    /// The config of cube `c` (must lie in the grid and the window).
    fn config_at(&self, s: &Slices, c: [usize; 3]) -> u8 {
        let mut config = 0u8;
        for (k, o) in CORNER_OFFSETS.iter().enumerate() {
            let above = s.is_above(
                c[0] + o[0] as usize,
                c[1] + o[1] as usize,
                c[2] + o[2] as usize,
                self.iso,
            );
            config |= u8::from(above) << k;
        }
        config
    }

    /// The case of cube `c` given its config: looks across its (at most one)
    /// doubly crossed face and splits it if the neighbour agrees ([`needs_split`]).
    fn case_with_config(&self, s: &Slices, c: [usize; 3], config: u8) -> CubeCase {
        let mask = doubly_crossed_faces(config);
        for face in (0..6).filter(|f| (mask >> f) & 1 == 1) {
            if let Some(nb) = self.face_neighbour(c, face) {
                if needs_split(config, face, self.config_at(s, nb)) {
                    return CubeCase::with_split(config, Some(face));
                }
            }
        }
        CubeCase::plain(config)
    }

    /// The cube across face `face` of cube `c`, if it lies in the grid.
    fn face_neighbour(&self, c: [usize; 3], face: usize) -> Option<[usize; 3]> {
        let axis = face / 2;
        let mut n = c;
        if face % 2 == 1 {
            n[axis] += 1;
            (n[axis] + 1 < self.dims[axis]).then_some(n)
        } else {
            n[axis] = c[axis].checked_sub(1)?;
            Some(n)
        }
    }

    /// Emits the quads of the bipolar interior edges leaving cube `p`'s corner 0.
    fn emit_quads(&self, s: &Slices, p: [usize; 3], config: u8, out: &mut SlabDmc) -> Result<()> {
        for d in 0..3 {
            let (u, v) = ((d + 1) % 3, (d + 2) % 3);
            let edge = lowest_edge(d);
            if !is_bipolar(config, edge) || p[u] == 0 || p[v] == 0 {
                continue;
            }
            let mut cubes = [p; 4];
            cubes[1][u] -= 1;
            cubes[2][u] -= 1;
            cubes[2][v] -= 1;
            cubes[3][v] -= 1;
            if config & 1 == 0 {
                cubes.swap(1, 3);
            }
            let mut quad = [PatchRef {
                cube: [0; 3],
                patch: 0,
            }; 4];
            for (q, c) in quad.iter_mut().zip(cubes) {
                *q = self.patch_ref(s, c, p, d)?;
            }
            out.quads.push(quad);
        }
        Ok(())
    }

    /// The patch of cube `c` crossing the grid edge along `d` from grid vertex `p`.
    fn patch_ref(&self, s: &Slices, c: [usize; 3], p: [usize; 3], d: usize) -> Result<PatchRef> {
        let local = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let corner = (local[0] | local[1] << 1 | local[2] << 2) as u8;
        let edge = edge_from(corner, d);
        let config = self.config_at(s, c);
        let case = self.case_with_config(s, c, config);
        let patch = case.patch_of_edge(edge).ok_or_else(|| {
            Error::Other(format!(
                "DMC table: cube {c:?} (config {config}) has no patch on edge {edge}"
            ))
        })?;
        Ok(PatchRef {
            cube: [c[0] as u32, c[1] as u32, c[2] as u32],
            patch,
        })
    }
}

/// Classifies one row of samples; stops as soon as it has seen both kinds.
fn classify_row(row: &[f32], iso: f32) -> RowClass {
    // `v >= iso` is false for NaN, which thereby counts as below.
    let first_above = row.first().is_some_and(|&v| v >= iso);
    let differs = row.iter().any(|&v| (v >= iso) != first_above);
    match (differs, first_above) {
        (true, _) => RowClass::Mixed,
        (false, true) => RowClass::Above,
        (false, false) => RowClass::Below,
    }
}

/// Moves column bits 0..3 (corners at offsets y,z = 00, 10, 01, 11) to the cube
/// config bits of the x = 0 corners 0, 2, 4, 6.
fn spread(col: u8) -> u8 {
    (col & 1) | (col & 2) << 1 | (col & 4) << 2 | (col & 8) << 3
}

/// The cube edge along axis `d` leaving corner 0 (edges 0, 4, 8).
fn lowest_edge(d: usize) -> usize {
    edge_from(0, d)
}

/// The cube edge along axis `d` whose lower corner is `corner`.
fn edge_from(corner: u8, d: usize) -> usize {
    (0..12)
        .find(|&e| EDGE_AXIS[e] as usize == d && EDGE_CORNERS[e][0] == corner)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    /// A tiny deterministic generator (xorshift) for test fields.
    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut x = seed | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x % 1000) as f32 / 1000.0
            })
            .collect()
    }

    /// Runs every slab of a volume held in memory.
    fn run(dims: [usize; 3], data: &[f32], iso: f32) -> Vec<SlabDmc> {
        let len = dims[0] * dims[1];
        let mut w = SliceWindow::new(len, 5, dims[2]);
        let mut ex = SlabExtractor::new(dims, iso).unwrap();
        let mut outs = Vec::new();
        for z in 0..dims[2] - 1 {
            while w.next_z() <= (z + 2).min(dims[2] - 1) {
                let k = w.next_z();
                w.push(&data[k * len..(k + 1) * len]);
            }
            let mut out = SlabDmc::default();
            ex.extract(&w, z, &mut out).unwrap();
            outs.push(out);
        }
        outs
    }

    /// Brute force over every grid edge: the interior bipolar edges, as the sorted
    /// set of their four cubes.
    fn brute_force_edges(dims: [usize; 3], data: &[f32], iso: f32) -> BTreeSet<Vec<[u32; 3]>> {
        let at = |p: [usize; 3]| data[(p[2] * dims[1] + p[1]) * dims[0] + p[0]];
        let mut set = BTreeSet::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let p = [x, y, z];
                    for d in 0..3 {
                        let (u, v) = ((d + 1) % 3, (d + 2) % 3);
                        let mut q = p;
                        q[d] += 1;
                        let interior = p[u] >= 1
                            && p[v] >= 1
                            && p[u] + 1 < dims[u]
                            && p[v] + 1 < dims[v]
                            && q[d] < dims[d];
                        if !interior || ((at(p) >= iso) == (at(q) >= iso)) {
                            continue;
                        }
                        let mut cubes = Vec::new();
                        for (a, b) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let mut c = p;
                            c[u] -= a;
                            c[v] -= b;
                            cubes.push([c[0] as u32, c[1] as u32, c[2] as u32]);
                        }
                        cubes.sort();
                        set.insert(cubes);
                    }
                }
            }
        }
        set
    }

    #[test]
    fn every_interior_bipolar_edge_gives_exactly_one_quad() {
        let dims = [9, 7, 8];
        let data = noise(dims.iter().product(), 7);
        for iso in [0.3f32, 0.5, 0.9] {
            let want = brute_force_edges(dims, &data, iso);
            let outs = run(dims, &data, iso);
            let mut got = BTreeSet::new();
            let mut count = 0;
            for o in &outs {
                for q in &o.quads {
                    let mut cubes: Vec<[u32; 3]> = q.iter().map(|r| r.cube).collect();
                    cubes.sort();
                    got.insert(cubes);
                    count += 1;
                }
            }
            assert_eq!(count, want.len(), "iso {iso}: an edge emitted twice");
            assert_eq!(got, want, "iso {iso}");
        }
    }

    #[test]
    fn active_cubes_match_brute_force_and_skip_uniform_rows() {
        let dims = [6, 5, 4];
        let mut data = noise(dims.iter().product(), 3);
        // Make slice 0..2 uniform rows in places: all above, all below.
        for v in &mut data[0..6] {
            *v = 2.0;
        }
        for v in &mut data[30..60] {
            *v = -1.0;
        }
        let iso = 0.5;
        let outs = run(dims, &data, iso);
        let at = |x: usize, y: usize, z: usize| data[(z * dims[1] + y) * dims[0] + x];
        for (z, o) in outs.iter().enumerate() {
            let mut want = Vec::new();
            for y in 0..dims[1] - 1 {
                for x in 0..dims[0] - 1 {
                    let mut v = [0f32; 8];
                    for (k, off) in CORNER_OFFSETS.iter().enumerate() {
                        v[k] = at(
                            x + off[0] as usize,
                            y + off[1] as usize,
                            z + off[2] as usize,
                        );
                    }
                    let c = config(&v, iso);
                    if c != 0 && c != 255 {
                        want.push(([x as u32, y as u32, z as u32], c));
                    }
                }
            }
            let got: Vec<_> = o.cubes.iter().map(|c| (c.cube, c.case.config())).collect();
            assert_eq!(got, want, "slab {z}");
            for c in &o.cubes {
                assert_eq!(c.patches as usize, c.case.patches().count());
            }
        }
    }

    #[test]
    fn classified_slices_give_the_same_cubes_and_quads() {
        // Widths across a word boundary, NaNs (below), a constant slice; some
        // planes missing (read from the samples instead).
        for (dims, seed) in [([70, 5, 6], 3), ([64, 4, 5], 7), ([3, 3, 3], 11)] {
            let len = dims[0] * dims[1];
            let mut data = noise(len * dims[2], seed);
            for k in (0..data.len()).step_by(17) {
                data[k] = f32::NAN;
            }
            data[..len].fill(0.7);
            let want = run(dims, &data, 0.5);
            let mut w = SliceWindow::new(len, 5, dims[2]);
            let mut ex = SlabExtractor::new(dims, 0.5).unwrap();
            let planes: Vec<BitPlane> = data
                .chunks_exact(len)
                .map(|s| {
                    let mut p = BitPlane::new(dims[0], dims[1]);
                    p.set_above(s, 0.5);
                    p
                })
                .collect();
            for (z, expected) in want.iter().enumerate() {
                while w.next_z() <= (z + 2).min(dims[2] - 1) {
                    let k = w.next_z();
                    w.push(&data[k * len..(k + 1) * len]);
                }
                let given: [Option<&BitPlane>; 5] = std::array::from_fn(|k| {
                    let zk = (z + k).checked_sub(2)?;
                    planes.get(zk).filter(|_| zk != 4)
                });
                let mut out = SlabDmc::default();
                ex.extract_classified(&w, &given, z, &mut out).unwrap();
                assert_eq!(&out, expected, "dims {dims:?} slab {z}");
            }
            assert!(want.iter().any(|o| !o.cubes.is_empty()));
        }
    }

    #[test]
    fn row_classes() {
        assert_eq!(classify_row(&[0.0, 0.1, f32::NAN], 0.5), RowClass::Below);
        assert_eq!(classify_row(&[0.5, 0.6], 0.5), RowClass::Above);
        assert_eq!(classify_row(&[0.6, f32::NAN], 0.5), RowClass::Mixed);
        assert_eq!(classify_row(&[0.1, 0.6], 0.5), RowClass::Mixed);
    }

    #[test]
    fn spread_puts_column_bits_on_even_corners() {
        assert_eq!(spread(0b1111), 0b0101_0101);
        assert_eq!(spread(0b0010), 1 << 2);
        assert_eq!(lowest_edge(0), 0);
        assert_eq!(lowest_edge(1), 4);
        assert_eq!(lowest_edge(2), 8);
        assert_eq!(edge_from(3, 2), 11);
    }

    #[test]
    fn bad_calls_are_errors_not_panics() {
        let dims = [4, 4, 6];
        let w = SliceWindow::<f32>::new(16, 5, 6);
        let mut ex = SlabExtractor::new(dims, 0.5).unwrap();
        let mut out = SlabDmc::default();
        // Window empty.
        assert!(ex.extract(&w, 0, &mut out).is_err());
        // Slab out of range.
        assert!(ex.extract(&w, 5, &mut out).is_err());
        // Window of the wrong shape.
        let w2 = SliceWindow::<f32>::new(15, 5, 6);
        assert!(ex.extract(&w2, 0, &mut out).is_err());
        assert!(SlabExtractor::new(dims, f32::NAN).is_err());
        // A grid with one slice has no slab.
        let mut one = SlabExtractor::new([4, 4, 1], 0.5).unwrap();
        let w1 = SliceWindow::<f32>::new(16, 5, 1);
        assert!(one.extract(&w1, 0, &mut out).is_err());
    }
}
