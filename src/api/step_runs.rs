//! [`Extractor`] as restartable steps (architecture §2): the plan, pass 1 of
//! one slab part, the global selection and the stitch, each with the
//! builder's parameters, so that a run cut into parts on many machines
//! writes the bytes [`Extractor::to_file`] writes. See [`steps`] for what
//! each step reads and writes.

use super::{file_sink, Extractor, Input, Stage, Tracked, WatchedSink};
use crate::error::{Error, Result};
use crate::pipeline::steps::{self, PartCounts, Plan, SelectSummary};
use crate::pipeline::ExtractReport;
use std::path::Path;

impl Extractor {
    /// The plan of a run on `input` cut into `parts` slab parts: resolves the
    /// isovalue (ISO50 takes a pass over the input) and fixes the
    /// parameters. Not written yet: see [`Plan::write`].
    pub fn plan(&self, input: Input<'_>, parts: usize) -> Result<Plan> {
        if self.sharp_edges.is_some() {
            return Err(Error::Usage(
                "the sharp-edge graph is not made by the steps: run `crease edges` (or \
                 Mesh::sharp_graph) on the stitched mesh"
                    .into(),
            ));
        }
        let iso = self.isovalue(&input)?;
        let params = self.run_params(iso);
        let (src, _) = self.open_sources(input)?;
        Plan::new(src.info(), &params, self.gradient_file.as_deref(), parts)
    }

    /// Pass 1 of slab part `k` of `workdir`'s plan on `input` (the planned
    /// volume): writes the part's file. Idempotent: run again, it writes the
    /// same bytes. [`Extractor::on_progress`] hears of each slice read (its
    /// part file is being written by then).
    pub fn slab(
        &self,
        input: Input<'_>,
        workdir: impl AsRef<Path>,
        k: usize,
    ) -> Result<PartCounts> {
        let workdir = workdir.as_ref();
        let plan = Plan::read(workdir)?;
        let params = self.step_params(&plan)?;
        let (src, mut grads) = self.open_sources(input)?;
        let mut tracked = Tracked {
            inner: src,
            stage: Stage::Slices,
            done: 0,
            progress: self.progress.as_ref(),
        };
        steps::pass1_slab(
            &mut tracked,
            grads
                .as_deref_mut()
                .map(|g| g as &mut dyn crate::grid::SliceSource),
            &params,
            workdir,
            k,
        )
    }

    /// The global selection over every part of `workdir` (all must be done).
    pub fn select(&self, workdir: impl AsRef<Path>) -> Result<SelectSummary> {
        let workdir = workdir.as_ref();
        let plan = Plan::read(workdir)?;
        steps::select(workdir, &self.step_params(&plan)?)
    }

    /// The stitch: the mesh of `workdir`'s parts and selection written to
    /// `path` (format by extension, atomically), as [`Extractor::to_file`]
    /// writes it. The parts stay; [`steps::remove_parts`] removes them.
    /// [`Extractor::on_progress`] hears of the vertices and triangles written
    /// (the mesh file is being written by then, under its temporary name).
    pub fn stitch(
        &self,
        workdir: impl AsRef<Path>,
        path: impl AsRef<Path>,
    ) -> Result<ExtractReport> {
        let workdir = workdir.as_ref();
        let plan = Plan::read(workdir)?;
        let params = self.step_params(&plan)?;
        let mut sink = file_sink(path.as_ref(), &plan.input, params.temp_dir.clone())?;
        let mut watched = WatchedSink {
            inner: sink.as_mut(),
            progress: self.progress.as_ref(),
            done: 0,
            total: 0,
        };
        steps::stitch(workdir, &params, &mut watched)
    }

    /// This builder's parameters at the plan's isovalue, refused when they
    /// are not the plan's (an explicit other isovalue included).
    fn step_params(&self, plan: &Plan) -> Result<crate::pipeline::ExtractParams> {
        if let Some(v) = self.iso.filter(|v| v.to_bits() != plan.iso_bits) {
            return Err(Error::Usage(format!(
                "isovalue {v} is not the plan's {} (plan {})",
                plan.isovalue(),
                plan.id
            )));
        }
        if self.gradient_file != plan.gradients {
            return Err(Error::Usage(format!(
                "gradient file {:?} is not the plan's {:?} (plan {})",
                self.gradient_file, plan.gradients, plan.id
            )));
        }
        plan.params(&self.run_params(plan.isovalue()))
    }
}
