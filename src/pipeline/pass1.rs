//! Pass 1, the slab loop: the scalar and gradient windows, the active cubes
//! and their reach, DMC and vertex positions per slab, the quads and vertices
//! to the chunk store and the sharp candidates to the table.

use super::*;

/// Where the gradients of the cube stage come from.
pub(super) enum GradientSource<'a> {
    /// Computed lazily by RELIABLEGRAD (or central differences).
    Computed(Box<GradientStage>),
    /// Read from a `crease gradients` (or the authors') file, slice by slice.
    File(&'a mut dyn SliceSource, Vec<f32>),
}

/// The window geometry of one run: how far each stage reaches.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reach {
    /// Cube c reads vertices c+lo ..= c+hi (per axis) for its planes.
    pub(super) lo: i64,
    pub(super) hi: i64,
    /// RELIABLEGRAD reads scalar slices g−grad ..= g+grad.
    pub(super) grad: usize,
}

impl Reach {
    pub(super) fn new(params: &ExtractParams) -> Self {
        let (behind, ahead) = params.position.window_reach();
        Reach {
            lo: -(behind as i64),
            hi: ahead as i64,
            grad: params.grad.reach(),
        }
    }
    /// The last scalar slice needed before gradient slice g can be computed.
    pub(super) fn scalars_for_grad(&self, g: usize) -> usize {
        g + self.grad.max((1 - self.lo) as usize)
    }
    /// Scalar window capacity.
    pub(super) fn scalar_capacity(&self) -> usize {
        let behind = (-self.lo).max(2) as usize;
        let ahead = self.hi as usize + self.grad.max((1 - self.lo) as usize);
        behind + ahead + 2
    }
    pub(super) fn grad_capacity(&self) -> usize {
        (self.hi - self.lo + 1) as usize
    }
}

/// Slices a [`WindowSamples`] resolves once per slab: the subgrid's z-range
/// (8 for the default 8×8×8 neighbourhood), with room for larger subgrids.
pub(super) const RESOLVED_SLICES: usize = crate::sharp::MAX_MERGE_SUBGRID;

/// One z-slice of both windows: its scalars and its gradients.
pub(super) type SlicePair<'a> = (&'a [f32], &'a [[f32; 3]]);

/// GridSamples over the pipeline's windows.
///
/// A slab's cubes read only the slices of their subgrid, z = c+lo ..= c+hi:
/// their scalar and gradient slices are looked up in the rings once per slab
/// ([`WindowSamples::resolve`]), so a sample costs an index, not a ring-slot
/// division and a range assertion. Slices outside that range (or not held)
/// take the ring path, with its checks.
pub(super) struct WindowSamples<'a> {
    pub(super) dims: [usize; 3],
    pub(super) scalars: &'a SliceWindow<f32>,
    pub(super) gradients: &'a SliceWindow<[f32; 3]>,
    /// Ring of (slice z, sample ≥ iso) planes covering the scalar window.
    pub(super) above: &'a [(usize, BitPlane)],
    /// Ring of (slice z, usable gradient) planes covering the gradient window.
    pub(super) usable: &'a [(usize, BitPlane)],
    /// The isovalue `above` was classified with.
    pub(super) iso: f32,
    /// z of `resolved[0]`.
    pub(super) z0: i64,
    /// Slices z0 + k (on the grid and held by both windows), else `None`.
    pub(super) resolved: [Option<SlicePair<'a>>; RESOLVED_SLICES],
}

impl<'a> WindowSamples<'a> {
    /// Samples over the windows, with no slice resolved yet.
    pub(super) fn new(
        dims: [usize; 3],
        scalars: &'a SliceWindow<f32>,
        gradients: &'a SliceWindow<[f32; 3]>,
        above: &'a [(usize, BitPlane)],
        usable: &'a [(usize, BitPlane)],
        iso: f32,
    ) -> Self {
        WindowSamples {
            dims,
            scalars,
            gradients,
            above,
            usable,
            iso,
            z0: 0,
            resolved: [None; RESOLVED_SLICES],
        }
    }

    /// Resolves slices `z0 .. z0 + RESOLVED_SLICES` that both windows hold.
    pub(super) fn resolve(mut self, z0: i64) -> Self {
        self.z0 = z0;
        let (s, g) = (self.scalars.range(), self.gradients.range());
        for (k, r) in self.resolved.iter_mut().enumerate() {
            let z = z0 + k as i64;
            *r = (z >= 0 && s.contains(&(z as usize)) && g.contains(&(z as usize)))
                .then(|| {
                    self.scalars
                        .get(z as isize)
                        .zip(self.gradients.get(z as isize))
                })
                .flatten();
        }
        self
    }

    /// The resolved slices holding z, if z was resolved.
    #[inline]
    pub(super) fn slices(&self, z: isize) -> Option<SlicePair<'a>> {
        let k = (z as i64).wrapping_sub(self.z0);
        if (0..RESOLVED_SLICES as i64).contains(&k) {
            self.resolved[k as usize]
        } else {
            None
        }
    }

    #[inline]
    pub(super) fn index(&self, v: [i64; 3]) -> Option<(isize, usize)> {
        let [nx, ny, nz] = self.dims;
        if v[0] < 0 || v[1] < 0 || v[2] < 0 {
            return None;
        }
        let (x, y, z) = (v[0] as usize, v[1] as usize, v[2] as usize);
        if x >= nx || y >= ny || z >= nz {
            return None;
        }
        Some((z as isize, x + nx * y))
    }
}

impl GridSamples for WindowSamples<'_> {
    fn bit_planes(&self, z: i64, iso: f32) -> Option<SlicePlanes<'_>> {
        if z < 0 || z as usize >= self.dims[2] || iso.to_bits() != self.iso.to_bits() {
            return None;
        }
        let z = z as usize;
        let above = &self.above[z % self.above.len()];
        let usable = &self.usable[z % self.usable.len()];
        (above.0 == z && usable.0 == z).then_some(SlicePlanes {
            above: &above.1,
            usable: &usable.1,
        })
    }

    fn row_bits(&self, start: [i64; 3], n: usize, iso: f32) -> RowBits {
        let (y, ny) = (start[1], self.dims[1] as i64);
        match self.bit_planes(start[2], iso) {
            Some(p) if (0..ny).contains(&y) => p.row_bits(start[0], y as usize, n),
            Some(_) => RowBits::default(),
            None => row_bits_from_values(self, start, n, iso),
        }
    }

    #[inline]
    fn scalar(&self, v: [i64; 3]) -> Option<f32> {
        let (z, i) = self.index(v)?;
        match self.slices(z) {
            Some((s, _)) => Some(s[i]),
            None => self.scalars.get(z).map(|s| s[i]),
        }
    }

    #[inline]
    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]> {
        let (z, i) = self.index(v)?;
        match self.slices(z) {
            Some((_, g)) => Some(g[i]),
            None => self.gradients.get(z).map(|g| g[i]),
        }
    }

    fn row(&self, start: [i64; 3], scalars: &mut [f32], gradients: &mut [[f32; 3]]) -> u32 {
        let len = scalars.len().min(gradients.len()).min(32);
        let [nx, ny, nz] = self.dims;
        let (y, z) = (start[1], start[2]);
        if y < 0 || z < 0 || y as usize >= ny || z as usize >= nz || len == 0 {
            return 0;
        }
        let x0 = start[0].max(0);
        let x1 = (start[0] + len as i64).min(nx as i64);
        if x1 <= x0 {
            return 0;
        }
        let (Some(s), Some(g)) = (self.scalars.get(z as isize), self.gradients.get(z as isize))
        else {
            return 0;
        };
        let base = nx * y as usize;
        let off = (x0 - start[0]) as usize;
        let cnt = (x1 - x0) as usize;
        scalars[off..off + cnt].copy_from_slice(&s[base + x0 as usize..base + x1 as usize]);
        gradients[off..off + cnt].copy_from_slice(&g[base + x0 as usize..base + x1 as usize]);
        let ones = if cnt >= 32 {
            u32::MAX
        } else {
            (1u32 << cnt) - 1
        };
        ones << off
    }
}

/// Per-slab bookkeeping kept for the next slab and for the merge map.
#[derive(Default)]
pub(super) struct SlabCubes {
    pub(super) z: usize,
    /// (cell = x + nx·y, first vertex id, number of vertices), sorted by cell.
    pub(super) cubes: Vec<(u32, u64, u8)>,
}

impl SlabCubes {
    pub(super) fn first_id(&self, cell: u32) -> Option<(u64, u8)> {
        self.cubes
            .binary_search_by_key(&cell, |c| c.0)
            .ok()
            .map(|i| (self.cubes[i].1, self.cubes[i].2))
    }
}

/// A cube near a sharp candidate: the only cubes the merge map can touch.
#[derive(Clone, Copy)]
pub(super) struct NearCube {
    pub(super) key: u64,
    pub(super) first: u64,
    pub(super) n: u8,
}

/// State of pass 1 (the slab loop).
pub(super) struct Pass1<'a> {
    pub(super) grid: Grid,
    pub(super) params: ExtractParams,
    pub(super) reach: Reach,
    pub(super) scalars: SliceWindow<f32>,
    pub(super) grads: SliceWindow<[f32; 3]>,
    pub(super) source: GradientSource<'a>,
    /// Per slab (ring): which vertices of a slice the slab's active cubes reach.
    pub(super) reach_maps: Vec<(usize, BitPlane)>,
    /// Per scalar slice in the window (ring): sample ≥ iso.
    pub(super) above: Vec<(usize, BitPlane)>,
    /// Per gradient slice in the window (ring): the gradient is usable.
    pub(super) usable: Vec<(usize, BitPlane)>,
    /// Scratch: the active cubes of the slab being scanned.
    pub(super) active: BitPlane,
    /// The lazy RELIABLEGRAD mask of the gradient slice being computed.
    pub(super) mask_bits: BitPlane,
    pub(super) next_grad: usize,
    pub(super) next_slab: usize,
    pub(super) loaded: usize,
    pub(super) extractor: SlabExtractor,
    pub(super) dmc: SlabDmc,
    /// DMC of the next slab, computed while this slab's cubes were positioned.
    pub(super) next_dmc: SlabDmc,
    /// `next_dmc` holds slab `dmc.z + 1`.
    pub(super) next_ready: bool,
    pub(super) positioners: Vec<Positioner>,
    /// One crossing cache per worker thread (see [`VertexFacts`]).
    pub(super) facts: Vec<std::sync::Mutex<VertexFacts>>,
    /// Marching cubes edge-id maps (x, y edges of two slices, z edges), lazily.
    pub(super) mc: Vec<Vec<u64>>,
    /// The worker pool of gradients, positions and the final pass (None with
    /// one thread).
    pub(super) pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    /// Records of the positioned slabs (chunk store, sharp-vertex table).
    pub(super) records: Records,
    /// The positioned slab whose records are not written yet, with its DMC
    /// and positions.
    pub(super) pending: Option<usize>,
    pub(super) done_dmc: SlabDmc,
    pub(super) done_results: Vec<Vec<CubeVertex>>,
    pub(super) report: ExtractReport,
    pub(super) results: Vec<Vec<CubeVertex>>,
    /// What this run computes and owns (all of the volume for `extract`).
    pub(super) span: Span,
}

/// The part of the volume a pass-1 run computes (architecture §2, the steps):
/// its own cube slabs, one slab of halo on either side (their vertex counts
/// and sharp candidates shape the own slabs' quads and near cubes), the
/// gradient slices those reach, and the scalar slices whose counts it reports.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Span {
    /// Cube slabs whose records, candidates and near cubes the run keeps.
    pub(super) owned: std::ops::Range<usize>,
    /// Cube slabs positioned: `owned` and its halo.
    pub(super) positioned: std::ops::Range<usize>,
    /// Gradient slices computed (the others are pushed as zeros, or read
    /// and kept from a gradient file, so the windows stay in step).
    pub(super) grads: std::ops::Range<usize>,
    /// Slices whose samples and gradients the run counts in its report: the
    /// owned slabs' lower slices (and the last slice, with the last slab), so
    /// the parts of a volume count every slice once.
    pub(super) counted: std::ops::Range<usize>,
    /// Scalar slices read: the windows' needs of the positioned slabs.
    pub(super) slices: usize,
    /// The first slice whose samples the run reads: every window the first
    /// computed gradient slice and positioned slab look into is filled from
    /// here on (the scalar, gradient and reach-map windows together, one
    /// behind the other, with room to spare). The slices before it are
    /// skipped ([`SliceSource::skip_slices`]) and stand as zeros.
    pub(super) first_read: usize,
}

impl Span {
    /// The span of cube slabs `owned` of a volume of `nz` slices under `reach`.
    pub(super) fn new(owned: std::ops::Range<usize>, nz: usize, reach: &Reach) -> Span {
        let n_slabs = nz.saturating_sub(1);
        let positioned = owned.start.saturating_sub(1)..(owned.end + 1).min(n_slabs);
        let g0 = (positioned.start as i64 + reach.lo).max(0) as usize;
        let g1 = match positioned.end.checked_sub(1) {
            Some(last) => (last as i64 + reach.hi).min(nz as i64 - 1) as usize + 1,
            None => g0,
        };
        let counted_end = if owned.end >= n_slabs { nz } else { owned.end };
        let slices = match positioned.end.checked_sub(1) {
            Some(last) => (reach.scalars_for_grad(g1 - 1).max(last + 2) + 1).min(nz),
            None => nz,
        };
        let windows = reach.scalar_capacity()
            + reach.grad_capacity()
            + (reach.hi - reach.lo + 2) as usize
            + 2;
        Span {
            owned: owned.clone(),
            positioned,
            grads: g0..g1,
            counted: owned.start..counted_end,
            slices,
            first_read: g0.saturating_sub(windows),
        }
    }
}

impl<'a> Pass1<'a> {
    pub(super) fn new(
        grid: Grid,
        params: &ExtractParams,
        file: Option<&'a mut dyn SliceSource>,
        store: RecordStore,
        owned: std::ops::Range<usize>,
    ) -> Result<Self> {
        let reach = Reach::new(params);
        let nz = grid.dims[2];
        let span = Span::new(owned, nz, &reach);
        let n = grid.slice_len();
        let threads = params.threads.max(1);
        // One pool for the gradient rows and the cube positions (and the final
        // pass): the stages alternate, and a second pool's idle workers would
        // spin on the cores the busy one needs.
        let pool = worker_pool(threads)?;
        let source = match file {
            Some(f) => GradientSource::File(f, vec![0f32; 3 * n]),
            None => GradientSource::Computed(Box::new(GradientStage::with_pool(
                grid,
                params.grad,
                pool.clone(),
            )?)),
        };
        let positioner = Positioner::new(grid, params.iso, params.position)?;
        // Work units per slab: a few per thread so uneven rows balance.
        let chunks = if threads > 1 { 32 * threads } else { 1 };
        let maps = (reach.hi - reach.lo + 2) as usize;
        let plane = || BitPlane::new(grid.dims[0], grid.dims[1]);
        Ok(Pass1 {
            grid,
            params: params.clone(),
            reach,
            scalars: SliceWindow::new(n, reach.scalar_capacity(), nz),
            grads: SliceWindow::new(n, reach.grad_capacity(), nz),
            source,
            reach_maps: (0..maps).map(|_| (usize::MAX, plane())).collect(),
            above: (0..reach.scalar_capacity())
                .map(|_| (usize::MAX, plane()))
                .collect(),
            usable: (0..reach.grad_capacity())
                .map(|_| (usize::MAX, plane()))
                .collect(),
            active: plane(),
            mask_bits: plane(),
            next_grad: 0,
            next_slab: 0,
            loaded: 0,
            extractor: SlabExtractor::new(grid.dims, params.iso)?,
            dmc: SlabDmc::default(),
            next_dmc: SlabDmc::default(),
            next_ready: false,
            positioners: vec![positioner; chunks],
            facts: (0..threads).map(|_| Default::default()).collect(),
            mc: Vec::new(),
            pool,
            records: Records {
                grid,
                dc: params.method == Method::Dc,
                candidates: params.merge && params.method == Method::Mergesharp,
                store,
                owned: span.owned.clone(),
                table: SharpVertexTable::new(),
                next_id: 0,
                prev: SlabCubes::default(),
                cur: SlabCubes::default(),
                near_sets: Default::default(),
                near: Vec::new(),
                mesh: MeshCounts::default(),
                vertices: Vec::new(),
                quads: Vec::new(),
                table_budget: u64::MAX,
            },
            pending: None,
            done_dmc: SlabDmc::default(),
            done_results: vec![Vec::new(); chunks],
            report: ExtractReport::default(),
            results: vec![Vec::new(); chunks],
            span,
        })
    }

    pub(super) fn nz(&self) -> usize {
        self.grid.dims[2]
    }

    /// Adds the next scalar slice (`above`: its classification, if the reader
    /// made it) and the reach map of the slab it completes; returns the
    /// window's evicted buffer for the reader to fill next.
    pub(super) fn push_scalars(&mut self, data: Vec<f32>, above: Option<BitPlane>) -> Vec<f32> {
        let z = self.loaded;
        let slot = z % self.above.len();
        self.above[slot].0 = z;
        match above.filter(|p| p.dims() == self.above[slot].1.dims()) {
            Some(plane) => self.above[slot].1 = plane,
            None => self.above[slot].1.set_above(&data, self.params.iso),
        }
        let old = self.scalars.push_owned(data);
        self.loaded += 1;
        if z >= 1 {
            self.compute_reach_map(z - 1);
        }
        old
    }

    /// Marks the vertices of a slice that the extended neighbourhoods of slab
    /// s's active cubes reach in x and y (offsets lo ..= hi from each cube).
    pub(super) fn compute_reach_map(&mut self, s: usize) {
        let ring = self.above.len();
        let (a, b) = (&self.above[s % ring].1, &self.above[(s + 1) % ring].1);
        self.active.set_active_cubes(a, b);
        let slot = s % self.reach_maps.len();
        let map = &mut self.reach_maps[slot];
        map.0 = s;
        map.1.set_reach(&self.active, self.reach.lo, self.reach.hi);
    }

    /// Runs every cube slab and gradient slice whose inputs are now available,
    /// never computing a gradient slice the gradient window could not keep until
    /// the slabs that need it are done.
    pub(super) fn advance(&mut self, at_end: bool) -> Result<()> {
        let nz = self.nz();
        let last_loaded = self.loaded - 1;
        loop {
            let c = self.next_slab;
            if c < self.span.positioned.start {
                self.next_slab += 1;
                continue;
            }
            if c + 1 < nz && c < self.span.positioned.end {
                let need_grad = (c as i64 + self.reach.hi).min(nz as i64 - 1) as usize;
                let need_scalar = (c + 2).min(nz - 1);
                if self.next_grad > need_grad && (at_end || last_loaded >= need_scalar) {
                    self.slab(c)?;
                    self.next_slab += 1;
                    continue;
                }
            }
            let g = self.next_grad;
            let room = (g as i64) <= c as i64 + self.reach.hi;
            let ready = at_end || last_loaded >= self.reach.scalars_for_grad(g).min(nz - 1);
            if g < nz && g < self.span.grads.start && room {
                self.skip_gradient_slice()?;
                self.next_grad += 1;
                continue;
            }
            if g < self.span.grads.end && room && ready {
                self.gradient_slice(g)?;
                self.next_grad += 1;
                continue;
            }
            return Ok(());
        }
    }

    /// Gradient slice `next_grad`, before this run's span: zeros (the
    /// gradient file skips it: a seek where it can).
    pub(super) fn skip_gradient_slice(&mut self) -> Result<()> {
        match &mut self.source {
            GradientSource::Computed(_) => self.grads.push_with(|out| {
                out.fill([0.0; 3]);
                Ok(())
            }),
            GradientSource::File(f, buf) => {
                f.skip_slices(1, buf)?;
                self.grads.push_with(|out| {
                    out.fill([0.0; 3]);
                    Ok(())
                })
            }
        }
    }

    /// Computes (or reads) gradient slice g, only where an active cube can reach.
    pub(super) fn gradient_slice(&mut self, g: usize) -> Result<()> {
        let t0 = Instant::now();
        let nz = self.nz();
        // Lazy mask: OR of the reach maps of slabs g−hi ..= g−lo.
        let first = (g as i64 - self.reach.hi).max(0) as usize;
        let last = ((g as i64 - self.reach.lo) as usize).min(nz - 2);
        self.mask_bits.clear();
        for s in first..=last {
            let (sz, map) = &self.reach_maps[s % self.reach_maps.len()];
            debug_assert_eq!(*sz, s, "reach map of slab {s} missing");
            if *sz == s {
                self.mask_bits.or_with(map);
            }
        }
        // Marching cubes needs no gradients.
        let any = self.mask_bits.any() && self.params.method != Method::Mc;
        let mask = &self.mask_bits;
        let mut uncounted = GradStats::default();
        let stats = if self.span.counted.contains(&g) {
            &mut self.report.gradients
        } else {
            &mut uncounted
        };
        let scalars = &self.scalars;
        let result: Result<()> = match &mut self.source {
            GradientSource::Computed(stage) => self.grads.push_with(|out| {
                if any {
                    stage.compute_slice(scalars, g, Some(mask), out, stats)
                } else {
                    out.fill([0.0; 3]);
                    Ok(())
                }
            }),
            GradientSource::File(f, buf) => {
                f.next_slice(buf)?;
                self.grads.push_with(|out| {
                    for (o, v) in out.iter_mut().zip(buf.chunks_exact(3)) {
                        *o = [v[0], v[1], v[2]];
                    }
                    Ok(())
                })
            }
        };
        result?;
        if let Some(slice) = self.grads.get(g as isize) {
            let slot = g % self.usable.len();
            self.usable[slot].0 = g;
            match &self.source {
                // Computed lazily: only masked vertices can have a gradient.
                GradientSource::Computed(_) if !any => self.usable[slot].1.clear(),
                GradientSource::Computed(_) => self.usable[slot]
                    .1
                    .set_usable_masked(slice, &self.mask_bits),
                GradientSource::File(..) => self.usable[slot].1.set_usable(slice),
            }
        }
        self.report.timings_s.gradients += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Cube slab c: DMC and positions; its vertex ids, quads and sharp
    /// candidates are written while slab c + 1 is positioned
    /// ([`Pass1::position_cubes`]), or by [`Pass1::flush_records`] after the
    /// last slab.
    pub(super) fn slab(&mut self, c: usize) -> Result<()> {
        let t0 = Instant::now();
        if self.next_ready && self.next_dmc.z == c {
            std::mem::swap(&mut self.dmc, &mut self.next_dmc);
        } else {
            let planes = planes_around(&self.above, c);
            self.extractor
                .extract_classified(&self.scalars, &planes, c, &mut self.dmc)?;
        }
        self.next_ready = false;
        if self.params.method == Method::Mc {
            self.mc_slab(c)?;
            self.report.timings_s.positions += t0.elapsed().as_secs_f64();
            return Ok(());
        }
        self.position_cubes(c)?;
        std::mem::swap(&mut self.dmc, &mut self.done_dmc);
        std::mem::swap(&mut self.results, &mut self.done_results);
        self.pending = Some(c);
        self.report.timings_s.positions += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Writes the records of the last positioned slab, if not written yet.
    pub(super) fn flush_records(&mut self) -> Result<()> {
        let t0 = Instant::now();
        if let Some(c) = self.pending.take() {
            self.records.write(c, &self.done_dmc, &self.done_results)?;
        }
        self.report.timings_s.positions += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Marching cubes on slab c: one vertex per bipolar grid edge at its linear
    /// crossing, each DMC patch loop fanned into triangles. Edge ids live in
    /// per-slice maps, so an edge shared with the slab below keeps its vertex.
    pub(super) fn mc_slab(&mut self, c: usize) -> Result<()> {
        use crate::dmc::{CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS};
        let [nx, ny, _] = self.grid.dims;
        let n = nx * ny;
        if self.mc.is_empty() {
            self.mc = vec![vec![u64::MAX; n]; 5];
        }
        // Maps: [x-edges, y-edges] of slice c, the same of slice c+1, z-edges c→c+1.
        let (lo, hi) = if c.is_multiple_of(2) { (0, 2) } else { (2, 0) };
        for m in [hi, hi + 1, 4] {
            self.mc[m].fill(u64::MAX);
        }
        if c == 0 {
            self.mc[lo].fill(u64::MAX);
            self.mc[lo + 1].fill(u64::MAX);
        }
        self.records.vertices.clear();
        self.records.quads.clear();
        let iso = self.params.iso;
        for cube in &self.dmc.cubes {
            let patches = cube.case.patches();
            for p in 0..cube.patches as usize {
                let mut ids = [0u64; 12];
                let lp = patches.patch_loop(p);
                for (k, &e) in lp.iter().enumerate() {
                    let [a, b] = EDGE_CORNERS[e as usize];
                    let axis = EDGE_AXIS[e as usize] as usize;
                    let o = CORNER_OFFSETS[a as usize].map(|v| v as usize);
                    let v = [
                        cube.cube[0] as usize + o[0],
                        cube.cube[1] as usize + o[1],
                        cube.cube[2] as usize + o[2],
                    ];
                    let map = match axis {
                        2 => 4,
                        _ => axis + if v[2] == c { lo } else { hi },
                    };
                    let cell = v[0] + nx * v[1];
                    if self.mc[map][cell] == u64::MAX {
                        let ob = CORNER_OFFSETS[b as usize].map(|v| v as usize);
                        let w = [
                            cube.cube[0] as usize + ob[0],
                            cube.cube[1] as usize + ob[1],
                            cube.cube[2] as usize + ob[2],
                        ];
                        let sv = self
                            .scalars
                            .get(v[2] as isize)
                            .map_or(f32::NAN, |s| s[cell]);
                        let sw = self
                            .scalars
                            .get(w[2] as isize)
                            .map_or(f32::NAN, |s| s[w[0] + nx * w[1]]);
                        let t = ((iso - sv) as f64 / (sw - sv) as f64).clamp(0.0, 1.0);
                        let t = if t.is_finite() { t } else { 0.5 };
                        let mut idx = [v[0] as f64, v[1] as f64, v[2] as f64];
                        idx[axis] += t;
                        let pw = self.grid.world(idx);
                        self.mc[map][cell] = self.records.next_id;
                        self.records.next_id += 1;
                        self.records.vertices.push(VertexRecord {
                            pos: [pw[0] as f32, pw[1] as f32, pw[2] as f32],
                            class: 0,
                        });
                    }
                    ids[k] = self.mc[map][cell];
                }
                for k in 1..lp.len() - 1 {
                    self.records.quads.push(QuadRecord {
                        v: [ids[0], ids[k], ids[k + 1], ids[k + 1]],
                    });
                }
            }
        }
        self.records.mesh.active_cubes += self.dmc.cubes.len() as u64;
        self.records.mesh.dmc_vertices += self.records.vertices.len() as u64;
        self.records.mesh.quads += self.records.quads.len() as u64;
        self.records
            .store
            .write_slab(c, &self.records.vertices, &self.records.quads)
    }

    /// Positions every active cube of the slab, split across threads by
    /// contiguous runs of cubes (deterministic: each cube's result depends only
    /// on the data). Meanwhile, on the same pool, DMC runs on slab c + 1 if its
    /// slices are loaded (DMC only reads scalars), and the records of the slab
    /// positioned before (c − 1) are written, so neither is a serial step
    /// between two parallel ones. Errors come in the order the serial steps
    /// would meet them: slab c − 1's records first.
    pub(super) fn position_cubes(&mut self, c: usize) -> Result<()> {
        let nz = self.nz();
        let ahead = c + 2 < nz && self.loaded > (c + 3).min(nz - 1);
        let samples = WindowSamples::new(
            self.grid.dims,
            &self.scalars,
            &self.grads,
            &self.above,
            &self.usable,
            self.params.iso,
        )
        .resolve(c as i64 + self.reach.lo);
        let dc = self.params.method == Method::Dc;
        let cubes = &self.dmc.cubes;
        let (results, positioners) = (&mut self.results, &mut self.positioners);
        let facts = &self.facts;
        let (extractor, scalars, next) = (&mut self.extractor, &self.scalars, &mut self.next_dmc);
        let planes = planes_around(&self.above, c + 1);
        let mut extract_next = || -> Result<()> {
            if ahead {
                extractor.extract_classified(scalars, &planes, c + 1, next)?;
            }
            Ok(())
        };
        let (records, pending) = (&mut self.records, self.pending.take());
        let (done_dmc, done_results) = (&self.done_dmc, &self.done_results);
        let mut write_pending = || -> Result<()> {
            match pending {
                Some(p) => records.write(p, done_dmc, done_results),
                None => Ok(()),
            }
        };
        let (placed, (extracted, written)) = match self.pool.as_ref() {
            Some(pool) if cubes.len() >= 64 => pool.install(|| {
                rayon::join(
                    || position_chunks(cubes, &samples, results, positioners, facts, dc, true),
                    || rayon::join(extract_next, write_pending),
                )
            }),
            _ => {
                let written = write_pending();
                (
                    position_chunks(cubes, &samples, results, positioners, facts, dc, false),
                    (extract_next(), written),
                )
            }
        };
        written?;
        placed?;
        extracted?;
        self.next_ready = ahead;
        Ok(())
    }
}

/// The bit planes of slices z − 2 ..= z + 2 that the ring `above` holds: what
/// DMC on slab z reads ([`SlabExtractor::extract_classified`]).
pub(super) fn planes_around(above: &[(usize, BitPlane)], z: usize) -> [Option<&BitPlane>; 5] {
    std::array::from_fn(|k| {
        let zk = (z + k).checked_sub(SlabExtractor::WINDOW_BEHIND)?;
        let (at, plane) = &above[zk % above.len()];
        (*at == zk).then_some(plane)
    })
}

/// Pass-1 output of the positioned slabs, written slab by slab in z order:
/// vertex ids, vertex and quad records (to the chunk store), the sharp-vertex
/// table and the cubes near its candidates. Its own struct so that slab c − 1's
/// records are written on the pool while slab c's cubes are positioned.
pub(super) struct Records {
    pub(super) grid: Grid,
    /// Dual contouring: one vertex per cube whatever its patches.
    pub(super) dc: bool,
    /// Sharp candidates go to the table (MERGESHARP with merging).
    pub(super) candidates: bool,
    pub(super) store: RecordStore,
    /// The cube slabs whose records, candidates and near cubes are kept (the
    /// others are the halo of a slab part, see [`Span`]).
    pub(super) owned: std::ops::Range<usize>,
    pub(super) table: SharpVertexTable,
    pub(super) next_id: u64,
    pub(super) prev: SlabCubes,
    pub(super) cur: SlabCubes,
    /// Candidate cells dilated by one cube, per slab (ring of 3).
    pub(super) near_sets: [(usize, HashSet<u32>); 3],
    pub(super) near: Vec<NearCube>,
    /// The report's mesh counts of pass 1.
    pub(super) mesh: MeshCounts,
    pub(super) vertices: Vec<VertexRecord>,
    pub(super) quads: Vec<QuadRecord>,
    /// Bytes the sharp-vertex table and the near-cube list may take.
    pub(super) table_budget: u64,
}

impl Records {
    /// Slab c's records from its DMC cubes and quads and its cubes' positions
    /// (`results`, in cube order across the entries).
    pub(super) fn write(
        &mut self,
        c: usize,
        dmc: &SlabDmc,
        results: &[Vec<CubeVertex>],
    ) -> Result<()> {
        let nx = self.grid.dims[0];
        // Vertex ids and records.
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.cur.z = c;
        self.cur.cubes.clear();
        self.vertices.clear();
        let dc = self.dc;
        let owned = self.owned.contains(&c);
        let candidates = self.candidates;
        let mut near_cells = Vec::new();
        let mut results = results.iter().flat_map(|r| r.iter());
        for cube in &dmc.cubes {
            let cell = cube.cube[0] + (nx as u32) * cube.cube[1];
            let first = self.next_id;
            let nverts = if dc { 1 } else { cube.patches };
            self.cur.cubes.push((cell, first, nverts));
            let mut head = None;
            for _ in 0..nverts {
                let v = results.next().ok_or_else(|| {
                    Error::Other("internal: fewer positions than vertices".into())
                })?;
                head.get_or_insert(*v);
                let class = if nverts == 1 { v.class.sharp_flag() } else { 0 };
                self.vertices.push(VertexRecord {
                    pos: [
                        v.position[0] as f32,
                        v.position[1] as f32,
                        v.position[2] as f32,
                    ],
                    class,
                });
                if v.fell_back() && owned {
                    self.mesh.fallbacks += 1;
                }
            }
            let candidate = head.filter(|v| candidates && nverts == 1 && v.is_candidate());
            if candidate.is_some() {
                // A halo slab's candidates shape the owned slabs' near cubes.
                near_cells.push(cell);
            }
            if let Some(v) = candidate.filter(|_| owned) {
                let u = self.grid.to_unit(v.position);
                let x0 = self.grid.to_unit(v.centroid);
                self.table.push(SharpCandidate {
                    vertex: first,
                    cube: cube.cube,
                    corner: v.rank >= 3,
                    linf: v.linf_dist as f32,
                    unit_pos: [u[0] as f32, u[1] as f32, u[2] as f32],
                    edge_dir: unit_direction(&self.grid, v.edge_dir),
                    centroid: x0.map(|c| c as f32),
                });
            }
            self.next_id += nverts as u64;
        }
        if !owned {
            return self.write_halo(c, &near_cells);
        }
        self.mesh.active_cubes += dmc.cubes.len() as u64;
        // Quads: patch refs → vertex ids (slabs c−1 and c).
        self.quads.clear();
        for q in &dmc.quads {
            let mut v = [0u64; 4];
            for (k, p) in q.iter().enumerate() {
                let cell = p.cube[0] + (nx as u32) * p.cube[1];
                let slab = if p.cube[2] as usize == c {
                    &self.cur
                } else {
                    &self.prev
                };
                let (first, n) = slab
                    .first_id(cell)
                    .filter(|_| slab.z == p.cube[2] as usize)
                    .ok_or_else(|| {
                        Error::Other(format!(
                            "internal: quad refers to inactive cube {:?}",
                            p.cube
                        ))
                    })?;
                v[k] = first + if n == 1 { 0 } else { p.patch as u64 };
            }
            self.quads.push(QuadRecord { v });
        }
        self.mesh.dmc_vertices += self.vertices.len() as u64;
        self.mesh.quads += self.quads.len() as u64;
        self.store.write_slab(c, &self.vertices, &self.quads)?;
        self.update_near(c, &near_cells);
        self.check_table_budget(c)?;
        Ok(())
    }

    /// A halo slab of a slab part: only its candidates' near sets are kept.
    /// The slab before the part numbers its vertices back from the part's
    /// first id (wrapping below 0), so the part's ids start at 0 and a quad
    /// of its first slab names the halo's vertices relative to it; the stitch
    /// adds the part's base to every id.
    pub(super) fn write_halo(&mut self, c: usize, near_cells: &[u32]) -> Result<()> {
        if c < self.owned.start {
            let n = self.next_id;
            for cube in &mut self.cur.cubes {
                cube.1 = cube.1.wrapping_sub(n);
            }
            self.next_id = 0;
        }
        self.update_near(c, near_cells);
        Ok(())
    }

    /// An error, not an unbounded allocation, when the surface-sized tables
    /// outgrow what the memory limit leaves beside the windows.
    pub(super) fn check_table_budget(&self, c: usize) -> Result<()> {
        let used = (self.table.len() * std::mem::size_of::<SharpCandidate>()
            + self.near.len() * std::mem::size_of::<NearCube>()) as u64;
        if used <= self.table_budget {
            return Ok(());
        }
        Err(Error::Other(format!(
            "the sharp-vertex table outgrew the memory limit at slice {c}: {} candidates and \
             {} near cubes take {}, the limit leaves {} beside the windows; raise --memory-limit",
            self.table.len(),
            self.near.len(),
            format_bytes(used),
            format_bytes(self.table_budget)
        )))
    }

    /// Remembers which cubes lie next to a sharp candidate, so the merge map
    /// can be built without keeping every cube.
    pub(super) fn update_near(&mut self, c: usize, cells: &[u32]) {
        let nx = self.grid.dims[0] as i64;
        let ny = self.grid.dims[1] as i64;
        for dz in [-1i64, 0, 1] {
            let s = c as i64 + dz;
            if s < 0 {
                continue;
            }
            let slot = (s as usize) % 3;
            if self.near_sets[slot].0 != s as usize {
                self.near_sets[slot] = (s as usize, HashSet::new());
            }
            let set = &mut self.near_sets[slot].1;
            for &cell in cells {
                let (x, y) = (cell as i64 % nx, cell as i64 / nx);
                for yy in (y - 1).max(0)..=(y + 1).min(ny - 2) {
                    for xx in (x - 1).max(0)..=(x + 1).min(nx - 2) {
                        set.insert((xx + nx * yy) as u32);
                    }
                }
            }
        }
        if c >= 1 {
            self.finish_near(c - 1);
        }
    }

    /// Slab s's near set is complete (slabs s−1, s, s+1 are done): keep its
    /// cubes that lie in it.
    pub(super) fn finish_near(&mut self, s: usize) {
        let slab = if self.prev.z == s {
            &self.prev
        } else if self.cur.z == s {
            &self.cur
        } else {
            return;
        };
        let slot = s % 3;
        if self.near_sets[slot].0 != s || self.near_sets[slot].1.is_empty() {
            return;
        }
        if !self.owned.contains(&s) {
            self.near_sets[slot].1.clear();
            return;
        }
        let set = &self.near_sets[slot].1;
        let plane = (self.grid.dims[0] * self.grid.dims[1]) as u64;
        for &(cell, first, n) in &slab.cubes {
            if set.contains(&cell) {
                let nx = self.grid.dims[0] as u32;
                let key = cube_key([cell % nx, cell / nx, s as u32], self.grid.dims);
                debug_assert_eq!(key, cell as u64 + plane * s as u64);
                self.near.push(NearCube { key, first, n });
            }
        }
        self.near_sets[slot].1.clear();
    }
}

/// Positions `cubes` into `results` (one run of cubes per entry, the same
/// split for any thread count's order of completion); in parallel on the
/// current rayon pool when `parallel`.
pub(super) fn position_chunks(
    cubes: &[crate::dmc::ActiveCube],
    samples: &WindowSamples<'_>,
    results: &mut [Vec<CubeVertex>],
    positioners: &mut [Positioner],
    facts: &[std::sync::Mutex<VertexFacts>],
    dc: bool,
    parallel: bool,
) -> Result<()> {
    let work = |pos: &mut Positioner,
                chunk: &[crate::dmc::ActiveCube],
                out: &mut Vec<CubeVertex>|
     -> Result<()> {
        // This worker's cache (only this thread locks it).
        let slot = rayon::current_thread_index().unwrap_or(0) % facts.len().max(1);
        let mut guard = facts
            .get(slot)
            .map(|f| f.lock().unwrap_or_else(|e| e.into_inner()));
        for cube in chunk {
            let idx = [
                cube.cube[0] as i64,
                cube.cube[1] as i64,
                cube.cube[2] as i64,
            ];
            if cube.patches == 1 || dc {
                out.push(pos.position_with(samples, idx, guard.as_deref_mut())?);
            } else {
                let patches = cube.case.patches();
                for p in 0..cube.patches as usize {
                    let x = pos.patch_centroid(samples, idx, patches.patch_loop(p))?;
                    out.push(smooth_vertex(x));
                }
            }
        }
        Ok(())
    };
    // Entries beyond the last one used must not hold a previous slab's results.
    for r in results.iter_mut() {
        r.clear();
    }
    if !parallel || results.len() <= 1 {
        return work(&mut positioners[0], cubes, &mut results[0]);
    }
    let per = chunk_len(cubes.len(), results.len());
    cubes
        .par_chunks(per)
        .zip(results.par_iter_mut())
        .zip(positioners.par_iter_mut())
        .try_for_each(|((chunk, out), pos)| work(pos, chunk, out))
}

pub(super) fn chunk_len(n: usize, threads: usize) -> usize {
    if threads <= 1 || n < 64 {
        n.max(1)
    } else {
        n.div_ceil(threads).max(1)
    }
}

pub(super) fn smooth_vertex(x: [f64; 3]) -> CubeVertex {
    CubeVertex {
        position: x,
        class: crate::sharp::VertexClass::Smooth,
        rank: 0,
        linf_dist: 0.0,
        edge_dir: [0.0; 3],
        num_gradients: 0,
        singular_values: [0.0; 3],
        fallback: crate::sharp::Fallback::None,
        centroid: x,
    }
}

/// Where pass 1's vertex and quad records go: the chunk store of a run in one
/// process, or the file of a slab part (the steps).
pub(super) enum RecordStore {
    /// `extract` in one process: the temporary chunk store.
    Chunks(ChunkStore),
    /// A slab part: its records file in the work directory.
    Part(super::steps::PartWriter),
}

impl RecordStore {
    /// Appends slab `z`'s records (slabs in increasing z).
    pub(super) fn write_slab(
        &mut self,
        z: usize,
        vertices: &[VertexRecord],
        quads: &[QuadRecord],
    ) -> Result<()> {
        match self {
            RecordStore::Chunks(s) => s.write_slab(z, vertices, quads),
            RecordStore::Part(p) => p.write_slab(z, vertices, quads),
        }
    }
}
