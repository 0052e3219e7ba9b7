//! The pipeline as restartable steps (architecture §2, "the pipeline as
//! steps"), for running one volume on many machines:
//!
//! ```text
//!  plan ─▶ plan.json          the parameters, the isovalue, the slab split
//!  pass1_slab k ─▶ part-k.bin  pass 1 over slab part k (its slices + halo):
//!                              vertex and quad records, sharp candidates,
//!                              near cubes, counts
//!  select ─▶ merge.bin         the one global selection over every part's
//!                              candidates, and the merge map it gives
//!  stitch ─▶ the mesh file     the final pass over the parts in slab order
//! ```
//!
//! Each step reads the plan and refuses a work directory planned with other
//! parameters; each writes its file under a temporary name and renames it
//! when complete, so a file that exists is whole and a retried step writes
//! the same bytes. `extract` runs the same pass 1, selection and final pass
//! in one process with the whole volume as one part, so a run split into any
//! number of parts writes the same mesh file byte for byte.
//!
//! Where the steps cut the pipeline:
//! * **Pass 1** of part k positions its own cube slabs and one halo slab on
//!   either side (the halo's vertex counts number the quads of the part's
//!   first slab; the halo's candidates complete the near cubes of its end
//!   slabs), computing the gradient slices they reach. Its vertex ids start
//!   at 0; the halo slab before it numbers back from 0 (wrapping), and the
//!   later steps add the part's base, the vertices of the parts before it.
//!   It reads the volume from the first slice its windows need (a seek
//!   where the source can, [`SliceSource::skip_slices`]), and computes only
//!   its span.
//! * **The selection** gathers the parts' candidates and near cubes (small:
//!   sharp features are curves), offsets their ids, and selects as one run.
//! * **The final pass** runs in the stitch: its repairs look across slabs
//!   through a sliding window, serially; the parts are read as one store.

mod files;

use super::*;
use crate::grid::VolumeInfo;
use crate::sharp::select::SelectStats;
pub(crate) use files::PartWriter;
use files::{put_f32s, Fields, Frame, FrameReader, FrameWriter, PartRecords, PartsStore};
use serde::Deserialize;
use std::io::Write;
use std::path::Path;

/// Version of the work directory's files; a step refuses others.
const VERSION: u32 = 1;
/// The plan's file name in the work directory.
pub const PLAN_FILE: &str = "plan.json";
/// The selection's file name in the work directory.
pub const MERGE_FILE: &str = "merge.bin";

/// The name of slab part k's file.
pub fn part_file(k: usize) -> String {
    format!("part-{k:05}.bin")
}

/// What every step of one run agrees on, fixed once by [`Plan::new`] and
/// written to the work directory: the volume's grid, the isovalue, the
/// parameters (as text) and the split of the cube slabs into parts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// `"crease-plan"`.
    pub format: String,
    /// Version of the work directory's files.
    pub version: u32,
    /// The input as named when planned.
    pub input: String,
    /// Grid dims.
    pub dims: [usize; 3],
    /// Spacing as f64 bits (exact in JSON).
    pub spacing_bits: [u64; 3],
    /// Origin as f64 bits.
    pub origin_bits: [u64; 3],
    /// The isovalue as f32 bits (exact); `iso` is the same, readable.
    pub iso_bits: u32,
    /// The isovalue (for reading; `iso_bits` rules).
    pub iso: f32,
    /// The parameters that shape the output, as text ([`params_text`]).
    pub params: String,
    /// The gradient file read instead of RELIABLEGRAD, if any (as named).
    #[serde(default)]
    pub gradients: Option<String>,
    /// Owned cube slabs of each part, `[first, end)`, in order, covering
    /// `0 .. nz − 1`.
    pub slabs: Vec<[usize; 2]>,
    /// A digest of everything above: every file of the run carries it.
    pub id: String,
    /// What a front end stores beside the plan (the command line's options).
    #[serde(default)]
    pub extra: serde_json::Value,
}

/// The parameters that shape the output, as text: everything but the thread
/// count, the progress display, the temporary directory and the memory limit
/// (the same bytes whatever those), and the isovalue (the plan holds it).
pub fn params_text(params: &ExtractParams) -> String {
    let p = ExtractParams {
        iso: 0.0,
        threads: 1,
        temp_dir: None,
        progress: ProgressMode::Quiet,
        memory_limit: None,
        ..params.clone()
    };
    format!("{p:?}")
}

/// FNV-1a, 64 bits: the plan's digest (stable across builds and machines).
fn digest(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Plan {
    /// The plan of a run on the volume `info` with `params` (its isovalue
    /// resolved) cut into `parts` slab parts of nearly equal depth;
    /// `gradients` names the gradient file read instead of RELIABLEGRAD.
    pub fn new(
        info: &VolumeInfo,
        params: &ExtractParams,
        gradients: Option<&str>,
        parts: usize,
    ) -> Result<Plan> {
        check_run(info, None, params)?;
        let n_slabs = info.grid.dims[2].saturating_sub(1);
        if parts == 0 || parts > n_slabs.max(1) {
            return Err(Error::Usage(format!(
                "--slabs must be between 1 and the volume's {} cube slabs, got {parts}",
                n_slabs.max(1)
            )));
        }
        if parts > 1 && params.method == Method::Mc {
            return Err(Error::Usage(
                "--method mc runs in one part only (--slabs 1): its edge vertices are shared \
                 across slabs by a map the parts do not hand on"
                    .into(),
            ));
        }
        let slabs = (0..parts)
            .map(|k| [k * n_slabs / parts, (k + 1) * n_slabs / parts])
            .collect();
        let g = info.grid;
        let mut plan = Plan {
            format: "crease-plan".into(),
            version: VERSION,
            input: info.path.clone(),
            dims: g.dims,
            spacing_bits: g.spacing.map(f64::to_bits),
            origin_bits: g.origin.map(f64::to_bits),
            iso_bits: params.iso.to_bits(),
            iso: params.iso,
            params: params_text(params),
            gradients: gradients.map(str::to_string),
            slabs,
            id: String::new(),
            extra: serde_json::Value::Null,
        };
        plan.id = plan.digest();
        Ok(plan)
    }

    fn digest(&self) -> String {
        let body = Plan {
            id: String::new(),
            extra: serde_json::Value::Null,
            ..self.clone()
        };
        digest(&serde_json::to_string(&body).unwrap_or_default())
    }

    /// The grid planned.
    pub fn grid(&self) -> Grid {
        Grid {
            dims: self.dims,
            spacing: self.spacing_bits.map(f64::from_bits),
            origin: self.origin_bits.map(f64::from_bits),
        }
    }

    /// The isovalue planned.
    pub fn isovalue(&self) -> f32 {
        f32::from_bits(self.iso_bits)
    }

    /// Number of slab parts.
    pub fn parts(&self) -> usize {
        self.slabs.len()
    }

    /// Writes the plan to `workdir` (created if need be) as `plan.json`,
    /// atomically; a work directory holding files of another plan is refused.
    pub fn write(&self, workdir: &Path) -> Result<()> {
        std::fs::create_dir_all(workdir).map_err(|e| Error::io(workdir, e))?;
        let path = workdir.join(PLAN_FILE);
        if let Ok(old) = Plan::read(workdir) {
            if old.id != self.id {
                return Err(Error::Usage(format!(
                    "{} holds the steps of another plan ({}); use an empty work directory or remove it",
                    workdir.display(),
                    old.input
                )));
            }
        }
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Other(format!("cannot encode the plan: {e}")))?;
        let mut f = crate::output::AtomicFile::create(&path)?;
        f.write_all(text.as_bytes())
            .map_err(|e| Error::io(&path, e))?;
        f.commit()
    }

    /// Reads `workdir`'s plan.
    pub fn read(workdir: &Path) -> Result<Plan> {
        let path = workdir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::Usage(format!(
                    "{} has no plan ({PLAN_FILE}): run `crease plan` (or Plan::write) first",
                    workdir.display()
                ))
            } else {
                Error::io(&path, e)
            }
        })?;
        let plan: Plan = serde_json::from_str(&text)
            .map_err(|e| Error::input(&path, format!("not a crease plan: {e}")))?;
        if plan.format != "crease-plan" || plan.version != VERSION || plan.id != plan.digest() {
            return Err(Error::input(
                &path,
                format!(
                    "not a plan of this crease (format {:?}, version {}, digest {}): plan again",
                    plan.format, plan.version, plan.id
                ),
            ));
        }
        Ok(plan)
    }

    /// `params` with the planned isovalue, after checking that they are the
    /// planned ones (a step run with other parameters would not fit the others).
    pub fn params(&self, params: &ExtractParams) -> Result<ExtractParams> {
        let p = ExtractParams {
            iso: self.isovalue(),
            ..params.clone()
        };
        if params_text(&p) != self.params {
            return Err(Error::Usage(format!(
                "these parameters are not the plan's (plan {}): every step of a run takes the \
                 parameters it was planned with",
                self.id
            )));
        }
        Ok(p)
    }

    fn check_volume(&self, info: &VolumeInfo) -> Result<()> {
        if info.grid != self.grid() {
            return Err(Error::input(
                &info.path,
                format!(
                    "this volume's grid {:?} is not the planned one {:?} (plan {})",
                    info.grid,
                    self.grid(),
                    self.id
                ),
            ));
        }
        Ok(())
    }

    fn range(&self, k: usize) -> Result<std::ops::Range<usize>> {
        let s = self.slabs.get(k).ok_or_else(|| {
            Error::Usage(format!(
                "slab part {k} does not exist: the plan has parts 0 to {}",
                self.parts().saturating_sub(1)
            ))
        })?;
        Ok(s[0]..s[1])
    }
}

/// A part file's footer: which part of which plan, its slabs' frames, its
/// candidates and near cubes, and its counts.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct PartFooter {
    plan: String,
    part: usize,
    first: usize,
    slabs: Vec<files::SlabFrames>,
    vertices: u64,
    table: Frame,
    near: Frame,
    counts: PartCounts,
}

/// Pass 1's counts of a part (they add up over the parts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PartCounts {
    /// RELIABLEGRAD: computed, reliable, zero magnitude, failed AngleTest,
    /// failed ScalarTest.
    pub gradients: [u64; 5],
    /// Active cubes, DMC vertices, quads, fallbacks.
    pub mesh: [u64; 4],
    /// Non-finite samples.
    pub nan_voxels: u64,
    /// Smallest and largest finite sample (f64 bits).
    pub data_range_bits: Option<[u64; 2]>,
    /// Sharp candidates.
    pub candidates: u64,
    /// Near cubes.
    pub near_cubes: u64,
    /// Bytes of the records.
    pub record_bytes: u64,
}

/// The RELIABLEGRAD counts a part file keeps, in [`PartCounts::gradients`] order.
fn gradient_fields(g: &mut GradStats) -> [&mut u64; 5] {
    [
        &mut g.computed,
        &mut g.reliable,
        &mut g.zero_magnitude,
        &mut g.failed_angle_test,
        &mut g.failed_scalar_test,
    ]
}

/// Pass 1's mesh counts a part file keeps, in [`PartCounts::mesh`] order.
fn mesh_fields(m: &mut MeshCounts) -> [&mut u64; 4] {
    [
        &mut m.active_cubes,
        &mut m.dmc_vertices,
        &mut m.quads,
        &mut m.fallbacks,
    ]
}

/// The selection's counts the selection file keeps, in [`MergeFooter::stats`] order.
fn select_fields(s: &mut SelectStats) -> [&mut u64; 10] {
    [
        &mut s.candidates,
        &mut s.selected,
        &mut s.covered,
        &mut s.boundary,
        &mut s.far,
        &mut s.covered_point,
        &mut s.joined,
        &mut s.to_centroid,
        &mut s.degenerate,
        &mut s.completed_corners,
    ]
}

impl PartCounts {
    fn of(r: &ExtractReport, candidates: usize, near: usize, bytes: u64) -> Self {
        PartCounts {
            gradients: gradient_fields(&mut r.gradients.clone()).map(|v| *v),
            mesh: mesh_fields(&mut r.mesh.clone()).map(|v| *v),
            nan_voxels: r.nan_voxels,
            data_range_bits: r
                .data_min
                .zip(r.data_max)
                .map(|(a, b)| [a.to_bits(), b.to_bits()]),
            candidates: candidates as u64,
            near_cubes: near as u64,
            record_bytes: bytes,
        }
    }

    /// Adds this part's counts to `r`.
    fn add_to(&self, r: &mut ExtractReport) {
        for (dst, src) in gradient_fields(&mut r.gradients)
            .into_iter()
            .zip(self.gradients)
        {
            *dst += src;
        }
        for (dst, src) in mesh_fields(&mut r.mesh).into_iter().zip(self.mesh) {
            *dst += src;
        }
        r.nan_voxels += self.nan_voxels;
        if let Some([a, b]) = self.data_range_bits.map(|v| v.map(f64::from_bits)) {
            r.data_min = Some(r.data_min.map_or(a, |m| m.min(a)));
            r.data_max = Some(r.data_max.map_or(b, |m| m.max(b)));
        }
        r.sharp_table_entries += self.candidates;
        r.chunk_store_bytes += self.record_bytes;
    }
}

/// Pass 1 over slab part `k` of `plan` (`crease slab`): reads `src` (and
/// the gradient file, if any) up to the slices the part and its halo need,
/// and writes `part-k.bin` to `workdir`. `params` must be the planned ones
/// (the thread count may differ). Returns the part's counts.
pub fn pass1_slab(
    src: &mut dyn SliceSource,
    gradients: Option<&mut dyn SliceSource>,
    params: &ExtractParams,
    workdir: &Path,
    k: usize,
) -> Result<PartCounts> {
    let plan = Plan::read(workdir)?;
    let params = plan.params(params)?;
    let info = src.info().clone();
    plan.check_volume(&info)?;
    if gradients.is_some() != plan.gradients.is_some() {
        return Err(Error::Usage(format!(
            "plan {} was made {} a gradient file; every part must be run the same way",
            plan.id,
            if plan.gradients.is_some() {
                "with"
            } else {
                "without"
            }
        )));
    }
    let run_params = check_run(&info, gradients.as_deref(), &params)?;
    let owned = plan.range(k)?;
    let writer = PartWriter::create(&workdir.join(part_file(k)), owned.start)?;
    let out = run_pass1(
        src,
        gradients,
        &run_params,
        owned.clone(),
        RecordStore::Part(writer),
    )?;
    let RecordStore::Part(mut writer) = out.store else {
        return Err(Error::Other("internal: pass 1 lost its part file".into()));
    };
    let table = writer.file.frame(&encode_table(&out.table))?;
    let near = writer.file.frame(&encode_near(&out.near))?;
    let counts = PartCounts::of(
        &out.report,
        out.table.len(),
        out.near.len(),
        writer.stored_bytes(),
    );
    let footer = PartFooter {
        plan: plan.id.clone(),
        part: k,
        first: owned.start,
        slabs: std::mem::take(&mut writer.slabs),
        vertices: writer.vertices,
        table,
        near,
        counts,
    };
    writer.file.finish(&footer)?;
    Ok(counts)
}

/// Bytes of one candidate in a part file.
const CANDIDATE_BYTES: usize = 61;
/// Bytes of one near cube in a part file.
const NEAR_BYTES: usize = 17;

fn encode_table(table: &SharpVertexTable) -> Vec<u8> {
    let mut out = Vec::with_capacity(table.len() * CANDIDATE_BYTES);
    for c in table.iter() {
        out.extend_from_slice(&c.vertex.to_le_bytes());
        for x in c.cube {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.push(u8::from(c.corner));
        put_f32s(&mut out, &[c.linf]);
        put_f32s(&mut out, &c.unit_pos);
        put_f32s(&mut out, &c.edge_dir);
        put_f32s(&mut out, &c.centroid);
    }
    out
}

/// The candidates of a part file, their vertex ids offset by `base`.
fn decode_table(raw: &[u8], base: u64, table: &mut SharpVertexTable) {
    for chunk in raw.chunks_exact(CANDIDATE_BYTES) {
        let mut f = Fields(chunk);
        table.push(SharpCandidate {
            vertex: f.u64().wrapping_add(base),
            cube: [f.u32(), f.u32(), f.u32()],
            corner: f.u8() != 0,
            linf: f.f32(),
            unit_pos: f.f32x3(),
            edge_dir: f.f32x3(),
            centroid: f.f32x3(),
        });
    }
}

fn encode_near(near: &[NearCube]) -> Vec<u8> {
    let mut out = Vec::with_capacity(near.len() * NEAR_BYTES);
    for c in near {
        out.extend_from_slice(&c.key.to_le_bytes());
        out.extend_from_slice(&c.first.to_le_bytes());
        out.push(c.n);
    }
    out
}

/// The near cubes of a part file, their vertex ids offset by `base`.
fn decode_near(raw: &[u8], base: u64, near: &mut Vec<NearCube>) {
    near.extend(raw.chunks_exact(NEAR_BYTES).map(|chunk| {
        let mut f = Fields(chunk);
        NearCube {
            key: f.u64(),
            first: f.u64().wrapping_add(base),
            n: f.u8(),
        }
    }));
}

/// Opens every part of `plan` in `workdir`, checking that each is complete
/// and of this plan.
fn open_parts(plan: &Plan, workdir: &Path) -> Result<Vec<(FrameReader, PartFooter)>> {
    (0..plan.parts())
        .map(|k| {
            let path = workdir.join(part_file(k));
            let (r, f): (FrameReader, PartFooter) =
                FrameReader::open(&path, &format!("`crease slab --slab {k}`"))?;
            if f.plan != plan.id || f.part != k {
                return Err(Error::input(
                    &path,
                    format!(
                        "part {} of plan {}, not part {k} of this work directory's plan {}: \
                         run `crease slab --slab {k}` again",
                        f.part, f.plan, plan.id
                    ),
                ));
            }
            Ok((r, f))
        })
        .collect()
}

/// The selection's file: the merge map's entries, and its counts.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct MergeFooter {
    plan: String,
    pairs: Frame,
    classes: Frame,
    moved: Frame,
    /// The selection's counts, in [`SelectStats`] order.
    stats: [u64; 10],
    selected: u64,
}

/// What the selection step found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelectSummary {
    /// Sharp candidates over all parts.
    pub candidates: u64,
    /// Vertices selected.
    pub selected: u64,
    /// Vertices merged into a selected one.
    pub merged: u64,
}

/// The global selection (`crease select`): gathers every part's candidates
/// and near cubes from `workdir`, selects, and writes the merge map's
/// entries to `merge.bin`. Every part must be complete.
pub fn select(workdir: &Path, params: &ExtractParams) -> Result<SelectSummary> {
    let plan = Plan::read(workdir)?;
    let params = plan.params(params)?;
    let mut table = SharpVertexTable::new();
    let mut near = Vec::new();
    let mut base = 0u64;
    for (r, f) in open_parts(&plan, workdir)? {
        decode_table(&r.frame(&f.table)?, base, &mut table);
        decode_near(&r.frame(&f.near)?, base, &mut near);
        base += f.vertices;
    }
    let mut report = ExtractReport::default();
    let entries = select_entries(&table, &near, &plan.grid(), &params, &mut report)?;
    let merged = entries.pairs.len() as u64;
    let mut file = FrameWriter::create(&workdir.join(MERGE_FILE))?;
    let mut raw = Vec::new();
    for (a, b) in &entries.pairs {
        raw.extend_from_slice(&a.to_le_bytes());
        raw.extend_from_slice(&b.to_le_bytes());
    }
    let pairs = file.frame(&raw)?;
    raw.clear();
    for (a, c) in &entries.classes {
        raw.extend_from_slice(&a.to_le_bytes());
        raw.push(*c);
    }
    let classes = file.frame(&raw)?;
    raw.clear();
    for (a, p) in &entries.moved {
        raw.extend_from_slice(&a.to_le_bytes());
        put_f32s(&mut raw, p);
    }
    let moved = file.frame(&raw)?;
    file.finish(&MergeFooter {
        plan: plan.id.clone(),
        pairs,
        classes,
        moved,
        stats: select_fields(&mut report.selection.clone()).map(|v| *v),
        selected: report.mesh.selected,
    })?;
    Ok(SelectSummary {
        candidates: table.len() as u64,
        selected: report.mesh.selected,
        merged,
    })
}

/// Reads `merge.bin`: the merge map's entries and the selection's counts
/// into `report`.
fn read_merge(plan: &Plan, workdir: &Path, report: &mut ExtractReport) -> Result<MergeEntries> {
    let path = workdir.join(MERGE_FILE);
    let (r, f): (FrameReader, MergeFooter) = FrameReader::open(&path, "`crease select`")?;
    if f.plan != plan.id {
        return Err(Error::input(
            &path,
            format!(
                "the selection of plan {}, not of this work directory's plan {}: run `crease select` again",
                f.plan, plan.id
            ),
        ));
    }
    let pairs = r.frame(&f.pairs)?;
    let classes = r.frame(&f.classes)?;
    let moved = r.frame(&f.moved)?;
    let entries = MergeEntries {
        pairs: pairs
            .chunks_exact(16)
            .map(|c| {
                let mut f = Fields(c);
                (f.u64(), f.u64())
            })
            .collect(),
        classes: classes
            .chunks_exact(9)
            .map(|c| {
                let mut f = Fields(c);
                (f.u64(), f.u8())
            })
            .collect(),
        moved: moved
            .chunks_exact(20)
            .map(|c| {
                let mut f = Fields(c);
                (f.u64(), f.f32x3())
            })
            .collect(),
    };
    for (dst, src) in select_fields(&mut report.selection)
        .into_iter()
        .zip(f.stats)
    {
        *dst = src;
    }
    report.mesh.selected = f.selected;
    Ok(entries)
}

/// The final pass (`crease stitch`): the parts of `workdir` read in slab
/// order as one store, under the selection's merge map, into `sink` (the
/// mesh file's writer). Returns the run's report: the parts' counts added
/// up, the selection's and the final pass's. The parts are kept; see
/// [`remove_parts`].
pub fn stitch(
    workdir: &Path,
    params: &ExtractParams,
    sink: &mut dyn MeshSink,
) -> Result<ExtractReport> {
    let t_all = Instant::now();
    let plan = Plan::read(workdir)?;
    let params = plan.params(params)?;
    let mut report = ExtractReport::default();
    let mut parts = Vec::with_capacity(plan.parts());
    for (reader, f) in open_parts(&plan, workdir)? {
        f.counts.add_to(&mut report);
        parts.push(PartRecords {
            reader,
            first: f.first,
            slabs: f.slabs,
            base: 0,
        });
    }
    let entries = read_merge(&plan, workdir, &mut report)?;
    let map = entries.build()?;
    report.mesh.merged = map.sources().count() as u64;
    let n_slabs = plan.dims[2].saturating_sub(1);
    let temp = params
        .temp_dir
        .clone()
        .or_else(|| Some(workdir.to_path_buf()));
    let store = PartsStore::new(parts, n_slabs, temp);
    let pool = worker_pool(params.threads)?;
    final_pass(&store, &map, sink, pool.as_deref(), &params, &mut report)?;
    report.timings_s.total = t_all.elapsed().as_secs_f64();
    Ok(report)
}

/// A temporary file a killed step leaves in the work directory: a part's or
/// the selection's (`part-00003.bin.tmp.PID`), the stitch's scratch files
/// (`crease-PID-N-KIND.tmp`, the work directory being its default temporary
/// directory) and a mesh written there (`.NAME.crease-tmp-PID`).
fn is_step_temporary(name: &str) -> bool {
    ((name.starts_with("part-") || name.starts_with(MERGE_FILE)) && name.contains(".bin.tmp."))
        || crate::mesh::scratch::is_scratch_name(name)
        || crate::output::is_atomic_temporary(name)
}

/// Removes the parts and the selection of `workdir`'s plan (after the
/// stitch), and the temporary files of steps that were killed (see
/// `is_step_temporary`); the plan
/// itself stays, so the run can be stitched again only after the steps are
/// run again.
pub fn remove_parts(workdir: &Path) -> Result<()> {
    let plan = Plan::read(workdir)?;
    let mut names: Vec<String> = (0..plan.parts())
        .map(part_file)
        .chain([MERGE_FILE.to_string()])
        .collect();
    let entries = std::fs::read_dir(workdir).map_err(|e| Error::io(workdir, e))?;
    names.extend(
        entries
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|n| is_step_temporary(n)),
    );
    for name in names {
        let path = workdir.join(name);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io(&path, e)),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::is_step_temporary;

    #[test]
    fn the_temporary_files_of_killed_steps_are_known_by_name() {
        for name in [
            "part-00003.bin.tmp.4242",
            "merge.bin.tmp.17",
            "crease-3363-0-triangles.tmp",
            "crease-12-7-vertices.tmp",
            ".scan.ply.crease-tmp-991",
        ] {
            assert!(is_step_temporary(name), "{name}");
        }
        for name in [
            "plan.json",
            "part-00003.bin",
            "merge.bin",
            "scan.ply",
            "crease-notes.tmp",
            "crease--0-x.tmp",
            ".scan.ply.crease-tmp-",
            "scan.ply.crease-tmp-12x",
        ] {
            assert!(!is_step_temporary(name), "{name}");
        }
    }
}
