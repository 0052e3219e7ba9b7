//! Which gradients position a cube's vertex: the extended neighbourhood of paper
//! Section 6, or the dual contouring baseline's 8 cube corners.
//!
//! **Extended set** for cube c (index = its lowest corner). Subgrid S = the
//! `n`³ vertices at offsets `lo ..= hi` from c's lowest corner on each axis
//! ([`subgrid_offsets`](super::subgrid_offsets): −3 ..= 4 for n = 8). A vertex
//! v ∈ S is chosen iff
//!
//! * (c) v ∈ Q_c (the 8 corners of c) or v lies on the boundary of G′, where G′
//!   is the connected component containing Q_c of the graph on Q ∪ Q_c with the
//!   grid edges inside S (Q = vertices of S whose gradient is (0,0,0)), and the
//!   boundary = vertices not in G′ with a grid-edge neighbour in G′;
//! * its gradient is nonzero (a zero gradient gives no plane);
//! * (a) v is an endpoint of a bipolar grid edge inside S (one end < iso, the
//!   other ≥ iso; NaN counts as below);
//! * (b) its plane π_v = {x : s_v + g_v·(x − v) = iso} meets the 3×3×3 block of
//!   cubes centred on c, the box [c−1, c+2]³ in index coordinates. The plane is
//!   carried to τ-space exactly (g′ = g ⊙ spacing), and the affine function
//!   s_v − iso + g′·(u − v) is bounded over the box corners: it meets the box iff
//!   its minimum is ≤ 0 ≤ its maximum.
//!
//! ```text
//!   one z-layer of an 8×8 subgrid, c = the cube at ■ (offsets 0,1)
//!       . . . . . . . .      0 = zero gradient (in Q)
//!       . . b b . . . .      ■ = corners of c (Q_c, always in G′)
//!       . b 0 0 b . . .      G′ = ■ plus every 0 connected to them
//!       . b ■ ■ 0 b . .      b = boundary of G′: the only non-corner candidates
//!       . b ■ ■ b . . .
//!       . . b b . . . .      where c's corners are reliable, G′ = Q_c and the
//!       . . . . . . . .      candidates are Q_c and its 24 direct neighbours
//! ```
//!
//! Test (a) only looks at edges inside S, and S is all the data the set ever
//! reads, so a streaming caller needs exactly the slices of S (z−3 ..= z+4).
//!
//! **How it is computed.** The subgrid is read once, a row along x at a time
//! ([`GridSamples::row`]), into bit masks: one word per row (y, z) with bit x
//! set (on grid, below iso, usable gradient, in Q ∪ Q_c). G′ is grown
//! bit-parallel: each row takes its four neighbour rows and its own bits shifted
//! by one, restricted to Q ∪ Q_c, in forward and backward sweeps until nothing
//! changes. The boundary, the bipolar-endpoint masks and the candidates are a
//! few shifts, ANDs and ORs per row; only the few vertices that pass (a) and
//! (c) get the plane test (b). The rows are padded by one always-empty row on
//! every side, so no neighbour lookup needs a bounds test. Everything lives in
//! fixed-size buffers inside the selector: nothing is allocated per cube.

use super::{subgrid_offsets, GradientSet, GridSamples, RowBits};
use crate::dmc::CORNER_OFFSETS;
use crate::error::{Error, Result};
use crate::grid::Grid;

/// Largest accepted `merge_subgrid` (the buffers use a stride of 16 per axis).
pub const MAX_MERGE_SUBGRID: usize = 16;

/// Row stride along z of the padded row layout: rows (y, z) for y, z in
/// −1 ..= n sit at `(y + 1) + PAD_W·(z + 1)`.
const PAD_W: usize = MAX_MERGE_SUBGRID + 2;
/// Rows of the padded mask arrays.
const MAX_ROWS: usize = PAD_W * PAD_W;

/// One chosen gradient: a grid vertex, its scalar and its world-space gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectedGradient {
    /// Grid index of the vertex.
    pub vertex: [i64; 3],
    /// Scalar value at the vertex.
    pub scalar: f32,
    /// World-space gradient at the vertex (finite and nonzero).
    pub gradient: [f32; 3],
    /// Mean world position of the isovalue crossings (linear interpolation) on
    /// the vertex's bipolar grid edges inside the subgrid whose other end does
    /// not have a known gradient more than 20° from this one; `None` if there is
    /// no such edge (or for the `CubeCorners` set).
    pub crossing: Option<[f64; 3]>,
}

/// cos 20°: the paper's agreement angle.
const COS_20: f64 = 0.939_692_620_785_908_4;

/// cos² 20°, for the comparison of squares in [`same_smooth_piece`].
const COS2_20: f64 = COS_20 * COS_20;

/// Relative margin within which [`same_smooth_piece`]'s squared comparison is
/// not trusted and the exact one decides (the squares' rounding errors are a
/// few 1e-16).
const SQUARED_MARGIN: f64 = 1e-12;

/// False if `gu` is a known (nonzero) gradient more than 20° from `g`: the grid
/// edge between their vertices crosses into another smooth piece of the field,
/// so its interpolated crossing is not on g's plane. An unknown (zero) gradient,
/// as RELIABLEGRAD leaves near features, does not refuse the edge.
///
/// The test is `g·gu ≥ cos 20° · √(|g|²|gu|²)`. `g` is usable and `gu`'s
/// square is finite and positive, so the right side is positive and finite:
/// a negative dot product is false, and otherwise the squares
/// (g·gu)² and cos² 20° |g|²|gu|² decide unless they are within
/// [`SQUARED_MARGIN`] of each other, where the square root is taken as before.
/// Both paths give the same answer for every input: outside the margin the
/// squares' order is the order of the exact values.
fn same_smooth_piece(g: [f32; 3], gu: [f32; 3]) -> bool {
    let dot = |a: [f32; 3], b: [f32; 3]| (0..3).map(|k| a[k] as f64 * b[k] as f64).sum::<f64>();
    let (gg, uu) = (dot(g, g), dot(gu, gu));
    if !(uu > 0.0 && uu.is_finite()) {
        return true;
    }
    let d = dot(g, gu);
    let p = gg * uu;
    if d < 0.0 && p > 0.0 && p.is_finite() {
        return false;
    }
    let (lhs, rhs) = (d * d, COS2_20 * p);
    if d >= 0.0 && rhs.is_finite() && rhs > 0.0 {
        if lhs > rhs * (1.0 + SQUARED_MARGIN) {
            return true;
        }
        if lhs < rhs * (1.0 - SQUARED_MARGIN) {
            return false;
        }
    }
    d >= COS_20 * p.sqrt()
}

/// (axis, grid step) of the six neighbours of a subgrid vertex, in the order
/// [`GradientSelector`] sums their crossings (bit d of its bipolar-edge
/// masks is neighbour d).
const STEPS: [(usize, i64); 6] = [(0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1)];

/// The crossing parameter t along the bipolar grid edge from v (scalar s,
/// gradient g) to its neighbour u: `Some(None)` if u's known gradient puts
/// it in another smooth piece, `None` if u cannot be read.
fn edge_crossing<S: GridSamples + ?Sized>(
    samples: &S,
    (v, s, g): ([i64; 3], f32, [f32; 3]),
    u: [i64; 3],
    iso: f32,
) -> Option<Option<f64>> {
    debug_assert!(v.iter().zip(&u).map(|(a, b)| a.abs_diff(*b)).sum::<u64>() == 1);
    let (su, gu) = (samples.scalar(u)?, samples.gradient(u)?);
    if !same_smooth_piece(g, gu) {
        return Some(None);
    }
    Some(Some(((iso - s) as f64 / (su - s) as f64).clamp(0.0, 1.0)))
}

/// Entries of a [`VertexFacts`] cache (a power of two).
const FACT_ENTRIES: usize = 2048;

/// A cache of what [`GradientSelector`] learns about a vertex that does not
/// depend on the cube: which of its six grid edges give a crossing and the
/// crossing parameter of each. Neighbouring cubes' subgrids share 7/8 of
/// their vertices, so the pipeline keeps one per worker thread. Direct-mapped
/// by vertex; an entry is only ever filled from the data, so the selections
/// are the same with or without it — provided every selection that uses a
/// cache reads the same volume (a new volume needs a new cache; a new
/// isovalue clears it).
#[derive(Clone, Debug)]
pub struct VertexFacts {
    iso: f32,
    entries: Vec<FactEntry>,
}

/// One vertex's edges in a [`VertexFacts`].
#[derive(Clone, Copy, Debug)]
struct FactEntry {
    vertex: [i64; 3],
    /// Bit d: edge d (order of [`STEPS`]) is known.
    known: u8,
    /// Bit d: edge d gives a crossing, at `t[d]`.
    crosses: u8,
    t: [f64; 6],
}

const NO_ENTRY: FactEntry = FactEntry {
    vertex: [i64::MIN; 3],
    known: 0,
    crosses: 0,
    t: [0.0; 6],
};

impl FactEntry {
    /// Edge d if known: `Some(t)` or `Some(None)` (no crossing).
    fn get(&self, d: usize) -> Option<Option<f64>> {
        (self.known >> d & 1 == 1).then(|| (self.crosses >> d & 1 == 1).then_some(self.t[d]))
    }

    fn set(&mut self, d: usize, t: Option<f64>) {
        self.known |= 1 << d;
        if let Some(t) = t {
            self.crosses |= 1 << d;
            self.t[d] = t;
        }
    }
}

impl Default for VertexFacts {
    fn default() -> Self {
        VertexFacts {
            iso: f32::NAN,
            entries: vec![NO_ENTRY; FACT_ENTRIES],
        }
    }
}

impl VertexFacts {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Clears the cache if it was filled for another isovalue.
    fn use_iso(&mut self, iso: f32) {
        if self.iso.to_bits() != iso.to_bits() {
            self.entries.fill(NO_ENTRY);
            self.iso = iso;
        }
    }

    /// The entry of vertex v, emptied first if it held another vertex.
    fn entry(&mut self, v: [i64; 3]) -> &mut FactEntry {
        let h = (v[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (v[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (v[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        let e = &mut self.entries[(h >> 32) as usize & (FACT_ENTRIES - 1)];
        if e.vertex != v {
            *e = FactEntry {
                vertex: v,
                ..NO_ENTRY
            };
        }
        e
    }
}

/// What one selection saw, so tests and reports can tell which rule removed what.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelectionStats {
    /// Vertices of G′ (Q_c plus the zero-gradient vertices reached from it).
    pub component: u16,
    /// Vertices passing (c) with a usable gradient: corners of c plus ∂G′.
    pub candidates: u16,
    /// Candidates dropped by (a): not an endpoint of a bipolar edge.
    pub not_bipolar: u16,
    /// Candidates dropped by (b): the plane misses the 3×3×3 block of cubes.
    pub plane_misses: u16,
    /// Gradients chosen.
    pub selected: u16,
}

/// One bit mask per subgrid row (y, z): bit x describes local vertex (x, y, z).
/// Padding rows (y or z = −1 or n) are never written and stay 0.
#[derive(Clone, Debug)]
struct RowMasks {
    /// The vertex is on the grid (has a scalar).
    on_grid: [u32; MAX_ROWS],
    /// On the grid and below the isovalue (NaN counts as below).
    below: [u32; MAX_ROWS],
    /// On the grid with a usable (finite, nonzero) gradient.
    usable: [u32; MAX_ROWS],
    /// Q ∪ Q_c: on the grid with a zero gradient, or a corner of c.
    passable: [u32; MAX_ROWS],
    /// G′.
    component: [u32; MAX_ROWS],
}

impl RowMasks {
    fn new() -> Box<Self> {
        Box::new(RowMasks {
            on_grid: [0; MAX_ROWS],
            below: [0; MAX_ROWS],
            usable: [0; MAX_ROWS],
            passable: [0; MAX_ROWS],
            component: [0; MAX_ROWS],
        })
    }
}

/// The padded row index of subgrid row (y, z).
fn row_index(y: usize, z: usize) -> usize {
    (y + 1) + PAD_W * (z + 1)
}

/// OR of `rows` over the four rows adjacent to row `r` (±y, ±z).
fn neighbours_or(rows: &[u32; MAX_ROWS], r: usize) -> u32 {
    rows[r - 1] | rows[r + 1] | rows[r - PAD_W] | rows[r + PAD_W]
}

/// Chooses the gradients for one cube at a time, reusing its buffers.
#[derive(Clone, Debug)]
pub struct GradientSelector {
    /// Subgrid edge n.
    n: usize,
    /// Offset of the subgrid's first vertex from the cube's lowest corner.
    lo: i64,
    masks: Box<RowMasks>,
    selected: Vec<SelectedGradient>,
    stats: SelectionStats,
}

impl GradientSelector {
    /// A selector for the `merge_subgrid`³ subgrid; an error unless
    /// 2 ≤ `merge_subgrid` ≤ [`MAX_MERGE_SUBGRID`].
    pub fn new(merge_subgrid: usize) -> Result<Self> {
        if !(2..=MAX_MERGE_SUBGRID).contains(&merge_subgrid) {
            return Err(Error::Usage(format!(
                "position parameter merge_subgrid must be between 2 and \
                 {MAX_MERGE_SUBGRID}, got {merge_subgrid}"
            )));
        }
        Ok(GradientSelector {
            n: merge_subgrid,
            lo: subgrid_offsets(merge_subgrid).0,
            masks: RowMasks::new(),
            selected: Vec::with_capacity(merge_subgrid.pow(3)),
            stats: SelectionStats::default(),
        })
    }

    /// The gradients of the last selection, in a deterministic order (z, then
    /// y, then x of the subgrid).
    pub fn selected(&self) -> &[SelectedGradient] {
        &self.selected
    }

    /// What the last selection saw.
    pub fn stats(&self) -> SelectionStats {
        self.stats
    }

    /// Chooses the gradients for cube `cube` (its lowest corner) with isovalue
    /// `iso` from `set`; the result is also kept in [`GradientSelector::selected`].
    /// Vertices off the grid (where `samples` answers `None`) are never chosen;
    /// a cube more than 2⁴⁰ from the origin is off every grid and gets nothing.
    pub fn select<S: GridSamples + ?Sized>(
        &mut self,
        samples: &S,
        grid: &Grid,
        cube: [i64; 3],
        iso: f32,
        set: GradientSet,
    ) -> &[SelectedGradient] {
        self.select_with(samples, grid, cube, iso, set, None)
    }

    /// [`GradientSelector::select`], reusing the crossing terms of vertices
    /// that earlier cubes looked at from `facts` (which must only ever see
    /// this volume; see [`VertexFacts`]). The result is the same.
    pub fn select_with<S: GridSamples + ?Sized>(
        &mut self,
        samples: &S,
        grid: &Grid,
        cube: [i64; 3],
        iso: f32,
        set: GradientSet,
        mut facts: Option<&mut VertexFacts>,
    ) -> &[SelectedGradient] {
        self.selected.clear();
        self.stats = SelectionStats::default();
        if cube.iter().any(|c| c.unsigned_abs() > 1 << 40) {
            return &self.selected;
        }
        if let Some(f) = facts.as_deref_mut() {
            f.use_iso(iso);
        }
        match set {
            GradientSet::Extended => self.select_extended(samples, grid, cube, iso, facts),
            GradientSet::CubeCorners => self.select_corners(samples, cube),
        }
        self.stats.selected = self.selected.len() as u16;
        &self.selected
    }

    /// `CubeCorners`: the corners of c with a usable gradient and a finite scalar.
    fn select_corners<S: GridSamples + ?Sized>(&mut self, samples: &S, cube: [i64; 3]) {
        for off in CORNER_OFFSETS {
            let v = [0, 1, 2].map(|d| cube[d] + off[d] as i64);
            let (Some(s), Some(g)) = (samples.scalar(v), samples.gradient(v)) else {
                continue;
            };
            if usable(g) && s.is_finite() {
                self.stats.candidates += 1;
                self.selected.push(SelectedGradient {
                    crossing: None,
                    vertex: v,
                    scalar: s,
                    gradient: g,
                });
            }
        }
    }

    /// `Extended`, paper Section 6: read the masks, grow G′, then keep the
    /// candidates of (c) that pass (a) and (b).
    fn select_extended<S: GridSamples + ?Sized>(
        &mut self,
        samples: &S,
        grid: &Grid,
        cube: [i64; 3],
        iso: f32,
        mut facts: Option<&mut VertexFacts>,
    ) {
        let base = cube.map(|c| c + self.lo);
        self.load(samples, base, iso);
        self.grow_component();
        let boxed = PlaneBox::new(grid, cube);
        let n = self.n;
        let mut stats = SelectionStats::default();
        for z in 0..n {
            for y in 0..n {
                let r = row_index(y, z);
                let cand = self.candidates_row(r);
                let bip = self.bipolar_row(r);
                stats.component += self.masks.component[r].count_ones() as u16;
                stats.candidates += cand.count_ones() as u16;
                stats.not_bipolar += (cand & !bip).count_ones() as u16;
                let mut bits = cand & bip;
                while bits != 0 {
                    let x = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let v = [base[0] + x as i64, base[1] + y as i64, base[2] + z as i64];
                    // On the grid with a usable gradient, by the masks.
                    let (Some(s), Some(g)) = (samples.scalar(v), samples.gradient(v)) else {
                        continue;
                    };
                    if boxed.meets_plane(v, s, g, iso) {
                        let entry = facts.as_deref_mut().map(|f| f.entry(v));
                        let crossing = self.crossing(samples, grid, (r, x, v), (s, g), iso, entry);
                        self.selected.push(SelectedGradient {
                            vertex: v,
                            scalar: s,
                            gradient: g,
                            crossing,
                        });
                    } else {
                        stats.plane_misses += 1;
                    }
                }
            }
        }
        self.stats = stats;
    }

    /// The mean isovalue crossing of the bipolar edges from subgrid vertex
    /// (x, row r) = grid vertex `v` to its on-grid subgrid neighbours, skipping
    /// edges into a different smooth piece (a known gradient > 20° away).
    /// Which of v's edges qualify and where they cross depend only on the
    /// data, so `facts` (v's entry in a [`VertexFacts`]) keeps them for the
    /// next cube; only "inside this subgrid" is decided per cube.
    fn crossing<S: GridSamples + ?Sized>(
        &self,
        samples: &S,
        grid: &Grid,
        (r, x, v): (usize, usize, [i64; 3]),
        (s, g): (f32, [f32; 3]),
        iso: f32,
        mut facts: Option<&mut FactEntry>,
    ) -> Option<[f64; 3]> {
        let pv = grid.world(v.map(|c| c as f64));
        let mut sum = [0.0f64; 3];
        let mut count = 0u32;
        let mut edges = self.bipolar_edges(r, x, is_below(s, iso));
        while edges != 0 {
            let d = edges.trailing_zeros() as usize;
            edges &= edges - 1;
            let (axis, step) = STEPS[d];
            let mut u = v;
            u[axis] += step;
            let known = facts.as_deref().and_then(|f| f.get(d));
            let t = match known {
                Some(t) => t,
                None => {
                    let Some(t) = edge_crossing(samples, (v, s, g), u, iso) else {
                        continue;
                    };
                    if let Some(f) = facts.as_deref_mut() {
                        f.set(d, t);
                    }
                    t
                }
            };
            let Some(t) = t else {
                continue;
            };
            let pu = grid.world(u.map(|c| c as f64));
            for k in 0..3 {
                sum[k] += pv[k] + t * (pu[k] - pv[k]);
            }
            count += 1;
        }
        (count > 0).then(|| sum.map(|c| c / count as f64))
    }

    /// Bit d (order of [`STEPS`]) set iff the neighbour of subgrid vertex
    /// (x, row r) in direction d lies in the subgrid, on the grid and on the
    /// other side of the isovalue from it (`below`: the vertex is below).
    /// Rows outside the subgrid are padding (all clear) and bits from x = n
    /// on are clear, so only x − 1 < 0 needs a test.
    fn bipolar_edges(&self, r: usize, x: usize, below: bool) -> u32 {
        let m = &*self.masks;
        let other = |row: usize, at: usize| {
            (m.on_grid[row] >> at) & ((m.below[row] >> at) ^ u32::from(below)) & 1
        };
        let left = if x > 0 { other(r, x - 1) } else { 0 };
        left | other(r, x + 1) << 1
            | other(r - 1, x) << 2
            | other(r + 1, x) << 3
            | other(r - PAD_W, x) << 4
            | other(r + PAD_W, x) << 5
    }

    /// Reads the row masks of the subgrid whose first vertex is `base` (one
    /// [`GridSamples::row_bits`] per row).
    fn load<S: GridSamples + ?Sized>(&mut self, samples: &S, base: [i64; 3], iso: f32) {
        let n = self.n;
        let m = &mut *self.masks;
        for z in 0..n {
            let planes = samples.bit_planes(base[2] + z as i64, iso);
            for y in 0..n {
                let r = row_index(y, z);
                let (gy, ny) = (base[1] + y as i64, planes.map_or(0, |p| p.above.dims()[1]));
                let bits = match planes {
                    Some(p) if gy >= 0 && (gy as usize) < ny => p.row_bits(base[0], gy as usize, n),
                    Some(_) => RowBits::default(),
                    None => samples.row_bits([base[0], gy, base[2] + z as i64], n, iso),
                };
                let on = bits.on & super::low_bits(n as u32);
                m.on_grid[r] = on;
                m.below[r] = bits.below & on;
                m.usable[r] = bits.usable & on;
                m.passable[r] = !bits.usable & on;
                m.component[r] = 0;
            }
        }
    }

    /// Test (c), first half: G′ = the component of Q ∪ Q_c containing Q_c
    /// (6-connectivity inside the subgrid), grown bit-parallel from Q_c.
    fn grow_component(&mut self) {
        let n = self.n;
        let b = (-self.lo) as usize;
        let m = &mut *self.masks;
        for (dy, dz) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let r = row_index(b + dy, b + dz);
            let corners = (0b11u32 << b) & m.on_grid[r];
            m.component[r] = corners;
            m.passable[r] |= corners;
        }
        if !seed_can_grow(m, b) {
            return;
        }
        if n <= 8 {
            grow_layers(m, n);
        } else {
            grow_rows(m, n);
        }
    }

    /// Test (c), second half: the usable corners of c plus the usable vertices
    /// of row `r` on the boundary of G′.
    fn candidates_row(&self, r: usize) -> u32 {
        let m = &*self.masks;
        let g = m.component[r];
        let adj = (g << 1) | (g >> 1) | neighbours_or(&m.component, r);
        (g | adj) & m.usable[r]
    }

    /// Test (a): the vertices of row `r` that end a bipolar grid edge inside
    /// the subgrid.
    fn bipolar_row(&self, r: usize) -> u32 {
        let m = &*self.masks;
        let (on, bl) = (m.on_grid[r], m.below[r]);
        let ex = on & (on >> 1) & (bl ^ (bl >> 1));
        let mut ends = ex | (ex << 1);
        for r2 in [r - 1, r + 1, r - PAD_W, r + PAD_W] {
            ends |= m.on_grid[r2] & (bl ^ m.below[r2]);
        }
        ends & on
    }
}

/// False when no vertex of Q touches the corners of c (the usual case where the
/// corners' gradients are reliable): then G′ = Q_c and no sweep is needed.
/// `b` is the corners' offset in the subgrid.
fn seed_can_grow(m: &RowMasks, b: usize) -> bool {
    [(0, 0), (1, 0), (0, 1), (1, 1)].iter().any(|&(dy, dz)| {
        let r = row_index(b + dy, b + dz);
        let g = m.component[r];
        let adj = (g << 1) | (g >> 1);
        let spread = |row: usize| m.passable[row] & g & !m.component[row] != 0;
        m.passable[r] & adj & !g != 0
            || spread(r - 1)
            || spread(r + 1)
            || spread(r - PAD_W)
            || spread(r + PAD_W)
    })
}

/// Bits of a packed layer that may receive a neighbour from x − 1 (not bit 0
/// of a row byte) and from x + 1 (not bit 7).
const FROM_LOWER_X: u64 = 0xFEFE_FEFE_FEFE_FEFE;
const FROM_UPPER_X: u64 = 0x7F7F_7F7F_7F7F_7F7F;

/// Rows (y, z) of `rows` for a subgrid of n ≤ 8 as one word per z-layer,
/// row y in byte y.
fn pack_layers(rows: &[u32; MAX_ROWS], n: usize) -> [u64; 8] {
    let mut out = [0u64; 8];
    for (z, w) in out.iter_mut().enumerate().take(n) {
        for y in 0..n {
            *w |= u64::from(rows[row_index(y, z)] as u8) << (8 * y);
        }
    }
    out
}

/// G′ for subgrids of n ≤ 8, a z-layer (8 rows of 8 bits) per word: each
/// layer is filled within itself (x and y neighbours) from its own bits and
/// its neighbour layers, in forward and backward sweeps until nothing changes.
/// The same fixed point as the row sweeps (the component of Q ∪ Q_c holding
/// the seeds), with fewer, wider steps.
fn grow_layers(m: &mut RowMasks, n: usize) {
    let pass = pack_layers(&m.passable, n);
    let mut g = pack_layers(&m.component, n);
    let grow = |g: &mut [u64; 8], z: usize| -> bool {
        let below = if z > 0 { g[z - 1] } else { 0 };
        let above = if z + 1 < n { g[z + 1] } else { 0 };
        let old = g[z];
        let mut cur = (old | below | above) & pass[z];
        loop {
            let next = (cur
                | ((cur << 1) & FROM_LOWER_X)
                | ((cur >> 1) & FROM_UPPER_X)
                | (cur << 8)
                | (cur >> 8))
                & pass[z];
            if next == cur {
                break;
            }
            cur = next;
        }
        g[z] = cur;
        cur != old
    };
    loop {
        let mut changed = false;
        for z in 0..n {
            changed |= grow(&mut g, z);
        }
        for z in (0..n).rev() {
            changed |= grow(&mut g, z);
        }
        if !changed {
            break;
        }
    }
    for (z, w) in g.iter().enumerate().take(n) {
        for y in 0..n {
            m.component[row_index(y, z)] = u32::from((w >> (8 * y)) as u8);
        }
    }
}

/// G′ for any subgrid: forward and backward sweeps over the rows, each grown
/// by [`grow_row`], until nothing changes.
fn grow_rows(m: &mut RowMasks, n: usize) {
    loop {
        let mut changed = false;
        for z in 0..n {
            for y in 0..n {
                changed |= grow_row(m, row_index(y, z));
            }
        }
        for z in (0..n).rev() {
            for y in (0..n).rev() {
                changed |= grow_row(m, row_index(y, z));
            }
        }
        if !changed {
            break;
        }
    }
}

/// Grows G′ in row `r` from its neighbour rows and along the row itself,
/// within Q ∪ Q_c; true if the row changed.
fn grow_row(m: &mut RowMasks, r: usize) -> bool {
    let pass = m.passable[r];
    let old = m.component[r];
    let mut g = (old | neighbours_or(&m.component, r)) & pass;
    loop {
        let next = (g | (g << 1) | (g >> 1)) & pass;
        if next == g {
            break;
        }
        g = next;
    }
    m.component[r] = g;
    g != old
}

/// The 3×3×3 block of cubes around c in index coordinates, with the spacing
/// that carries world gradients to τ-space: test (b).
struct PlaneBox {
    lo: [f64; 3],
    hi: [f64; 3],
    spacing: [f64; 3],
}

impl PlaneBox {
    fn new(grid: &Grid, cube: [i64; 3]) -> Self {
        PlaneBox {
            lo: cube.map(|c| c as f64 - 1.0),
            hi: cube.map(|c| c as f64 + 2.0),
            spacing: grid.spacing,
        }
    }

    /// True iff the plane s + g·(x − v) = iso meets the box. In τ-space the field
    /// is s − iso + g′·(u − v) with g′ = g ⊙ spacing; an affine function takes
    /// its extremes at box corners, one axis at a time. NaN never meets.
    fn meets_plane(&self, v: [i64; 3], s: f32, g: [f32; 3], iso: f32) -> bool {
        let mut min = s as f64 - iso as f64;
        let mut max = min;
        for d in 0..3 {
            let gd = g[d] as f64 * self.spacing[d];
            let a = gd * (self.lo[d] - v[d] as f64);
            let b = gd * (self.hi[d] - v[d] as f64);
            min += a.min(b);
            max += a.max(b);
        }
        min <= 0.0 && max >= 0.0
    }
}

/// "Below the isovalue" as the DMC table counts it: NaN is below.
pub(super) fn is_below(s: f32, iso: f32) -> bool {
    s < iso || s.is_nan()
}

/// A gradient that gives a plane: finite and not (0,0,0) (it lives in
/// `crate::grid`, with the bit planes that test it a row at a time).
pub(crate) use crate::grid::usable_gradient as usable;

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic xorshift stream for the property tests below.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
    }

    /// Masks of an n-subgrid with random passable vertices (about `density`
    /// of 64) and seeds at the corners of the centre cube, as `grow_component`
    /// leaves them before growing.
    fn random_masks(rng: &mut Rng, n: usize, density: u32) -> Box<RowMasks> {
        let mut m = RowMasks::new();
        let b = (n - 1) / 2;
        for z in 0..n {
            for y in 0..n {
                let mut bits = 0u32;
                for x in 0..n {
                    bits |= u32::from(rng.next() % 64 < density as u64) << x;
                }
                let r = row_index(y, z);
                m.on_grid[r] = super::super::low_bits(n as u32);
                m.passable[r] = bits;
            }
        }
        for (dy, dz) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let r = row_index(b + dy, b + dz);
            m.component[r] = 0b11 << b;
            m.passable[r] |= 0b11 << b;
        }
        m
    }

    #[test]
    fn layer_fill_finds_the_same_component_as_the_row_sweeps() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for trial in 0..4000 {
            let n = 2 + trial % 7;
            let density = (trial % 64) as u32;
            let mut a = random_masks(&mut rng, n, density);
            let mut b = a.clone();
            grow_layers(&mut a, n);
            grow_rows(&mut b, n);
            assert_eq!(a.component[..], b.component[..], "n {n}, trial {trial}");
        }
    }

    /// The test as it was first written, with the square root always taken.
    fn same_smooth_piece_sqrt(g: [f32; 3], gu: [f32; 3]) -> bool {
        let dot = |a: [f32; 3], b: [f32; 3]| (0..3).map(|k| a[k] as f64 * b[k] as f64).sum::<f64>();
        let (gg, uu) = (dot(g, g), dot(gu, gu));
        if !(uu > 0.0 && uu.is_finite()) {
            return true;
        }
        dot(g, gu) >= COS_20 * (gg * uu).sqrt()
    }

    #[test]
    fn squared_angle_test_agrees_with_the_square_root_form() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let unit = |rng: &mut Rng| (rng.next() % 2_000_001) as f32 / 1e6 - 1.0;
        let mut near_boundary = 0;
        for i in 0..200_000 {
            let scale = [1e-30f32, 1e-3, 1.0, 3e4, 1e30][i % 5];
            let g = [unit(&mut rng), unit(&mut rng), unit(&mut rng)].map(|c| c * scale);
            if !usable(g) {
                continue;
            }
            // Half the pairs lie within a hair of 20° apart.
            let gu = if i % 2 == 0 {
                [unit(&mut rng), unit(&mut rng), unit(&mut rng)].map(|c| c * 7.0)
            } else {
                let (c, s) = (COS_20 as f32, (1.0 - COS_20 * COS_20).sqrt() as f32);
                let e = (i as f32 * 1e-9) * if i % 4 == 1 { 1.0 } else { -1.0 };
                let ortho = [-g[1], g[0], 0.0];
                let on = (ortho[0] * ortho[0] + ortho[1] * ortho[1]).sqrt();
                let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                if on == 0.0 {
                    continue;
                }
                near_boundary += 1;
                [0, 1, 2].map(|k| (c + e) * g[k] / gn + s * ortho[k] / on)
            };
            for u in [
                gu,
                [0.0; 3],
                [f32::NAN, 1.0, 0.0],
                [f32::INFINITY, 0.0, 0.0],
            ] {
                assert_eq!(
                    same_smooth_piece(g, u),
                    same_smooth_piece_sqrt(g, u),
                    "{g:?} {u:?}"
                );
            }
        }
        assert!(near_boundary > 10_000);
    }
}
