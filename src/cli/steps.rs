//! `crease plan`, `slab`, `select` and `stitch`: `extract` as restartable
//! steps for batch engines (a Slurm job array, a Kubernetes indexed Job).
//! Parsing and wiring only; the steps are the library's
//! ([`crate::api::steps`]).
//!
//! `plan` takes every option of `extract` and keeps its command line in the
//! plan file (with the directory it ran in, for relative paths); the other
//! steps rebuild the same [`Extractor`] from it, so they cannot disagree.

use super::extract::{build_extractor, ExtractArgs};
use super::ProgressArgs;
use crate::api::steps::{remove_parts, Plan};
use crate::{Error, Extractor, Input, Result};
use clap::{Args, Parser};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Options of `crease plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The work directory every step reads and writes (shared storage on a
    /// cluster); created if missing.
    #[arg(long)]
    pub workdir: PathBuf,
    /// Number of slab parts (tasks of pass 1), 1 to the volume's depth − 1.
    #[arg(long)]
    pub slabs: usize,
    /// Everything `crease extract` takes; `-o` is where `stitch` writes.
    #[command(flatten)]
    pub extract: ExtractArgs,
}

/// Options every later step takes.
#[derive(Args, Debug)]
pub struct StepArgs {
    /// The work directory `crease plan` wrote.
    #[arg(long)]
    pub workdir: PathBuf,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// Options of `crease slab`.
#[derive(Args, Debug)]
pub struct SlabArgs {
    /// The slab part to run, 0 to --slabs − 1 (in a Slurm array: $SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    pub slab: usize,
    #[command(flatten)]
    pub step: StepArgs,
}

/// Options of `crease stitch`.
#[derive(Args, Debug)]
pub struct StitchArgs {
    #[command(flatten)]
    pub step: StepArgs,
    /// Output mesh [default: the plan's -o].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Keep the parts and the selection in the work directory.
    #[arg(long)]
    pub keep: bool,
    /// Write the run's counts as JSON.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The plan's command line parsed again.
#[derive(Parser, Debug)]
#[command(name = "crease plan")]
struct Replay {
    #[command(flatten)]
    plan: PlanArgs,
}

/// Runs `crease plan`.
pub fn plan(mut args: PlanArgs) -> Result<()> {
    refuse_unsupported(&args.extract)?;
    let cwd = std::env::current_dir().map_err(|e| Error::io(".", e))?;
    // The plan names its files as every step will, wherever it runs.
    absolutize(&mut args.extract, &cwd);
    let (extractor, _) = build_extractor(&args.extract)?;
    let input = Input::source(args.extract.input.open()?);
    let mut plan = extractor.plan(input, args.slabs)?;
    let argv: Vec<String> = std::env::args().skip(2).collect();
    plan.extra = json!({ "argv": argv, "cwd": cwd });
    plan.write(&args.workdir)?;
    if !args.extract.progress.quiet {
        eprintln!(
            "crease: plan {} in {}: {} slab parts at isovalue {}; run `crease slab --slab K` for K = 0..{}, then select, then stitch",
            plan.id,
            args.workdir.display(),
            plan.parts(),
            plan.isovalue(),
            plan.parts() - 1
        );
    }
    Ok(())
}

/// What the steps do not do (yet), refused before anything runs.
fn refuse_unsupported(a: &ExtractArgs) -> Result<()> {
    let refused = [
        (
            a.input.input == "-",
            "reading stdin (every part reads the input)",
        ),
        (a.follow.follow, "--follow"),
        (a.close.is_some(), "--close"),
        (
            a.edges.is_some(),
            "--edges (run `crease edges` on the stitched mesh)",
        ),
        (a.sharp.truth.is_some(), "--truth"),
        (
            a.preview.is_some(),
            "--preview (run `crease render` on the stitched mesh)",
        ),
        (
            a.report.is_some(),
            "--report here (give it to `crease stitch`)",
        ),
    ];
    match refused.iter().find(|r| r.0) {
        Some((_, what)) => Err(Error::Usage(format!(
            "crease plan: {what} is not supported by the steps"
        ))),
        None => Ok(()),
    }
}

/// The plan of `workdir`, its `extract` options (relative paths resolved
/// where `plan` ran, the isovalue fixed to the plan's, this step's threads
/// and progress), and the extractor they make.
fn replay(step: &StepArgs) -> Result<(Plan, ExtractArgs, Extractor)> {
    let plan = Plan::read(&step.workdir)?;
    let bad = || {
        Error::input(
            step.workdir.join(crate::api::steps::PLAN_FILE),
            "the plan holds no `crease plan` command line (made through the library?)",
        )
    };
    let argv: Vec<String> =
        serde_json::from_value(plan.extra["argv"].clone()).map_err(|_| bad())?;
    let cwd: PathBuf = serde_json::from_value(plan.extra["cwd"].clone()).map_err(|_| bad())?;
    let parsed = Replay::try_parse_from(std::iter::once("crease-plan".to_string()).chain(argv))
        .map_err(|e| Error::Usage(format!("the plan's command line no longer parses: {e}")))?;
    let mut a = parsed.plan.extract;
    absolutize(&mut a, &cwd);
    a.iso = Some(plan.isovalue().to_string());
    a.progress = ProgressArgs {
        threads: step.progress.threads,
        progress: step.progress.progress,
        quiet: step.progress.quiet,
    };
    let (extractor, _) = build_extractor(&a)?;
    Ok((plan, a, extractor))
}

/// The paths of `a` (input, output, gradient file, temporary directory)
/// resolved against `cwd`, the directory `crease plan` ran in.
fn absolutize(a: &mut ExtractArgs, cwd: &Path) {
    let abs = |p: &str| cwd.join(p).display().to_string();
    a.input.input = cwd.join(&a.input.input).display().to_string();
    a.output = cwd.join(&a.output);
    a.gradients = a.gradients.as_deref().map(abs);
    a.temp_dir = a.temp_dir.as_ref().map(|d| cwd.join(d));
}

/// Runs `crease slab`.
pub fn slab(args: SlabArgs) -> Result<()> {
    let (_, a, extractor) = replay(&args.step)?;
    let input = Input::source(a.input.open()?);
    let counts = extractor.slab(input, &args.step.workdir, args.slab)?;
    if !args.step.progress.quiet {
        eprintln!(
            "crease: slab part {} done: {} active cubes, {} sharp candidates",
            args.slab, counts.mesh[0], counts.candidates
        );
    }
    Ok(())
}

/// Runs `crease select`.
pub fn select(args: StepArgs) -> Result<()> {
    let (_, _, extractor) = replay(&args)?;
    let s = extractor.select(&args.workdir)?;
    if !args.progress.quiet {
        eprintln!(
            "crease: selection done: {} candidates, {} selected",
            s.candidates, s.selected
        );
    }
    Ok(())
}

/// Runs `crease stitch`.
pub fn stitch(args: StitchArgs) -> Result<()> {
    let (plan, a, extractor) = replay(&args.step)?;
    let out = args.output.clone().unwrap_or(a.output);
    for path in [Some(&out), args.report.as_ref()].into_iter().flatten() {
        crate::output::check_destination(path)?;
    }
    let report = extractor.stitch(&args.step.workdir, &out)?;
    if let Some(path) = &args.report {
        let value = json!({
            "plan": plan.id,
            "input": plan.input,
            "output": out.display().to_string(),
            "isovalue": plan.isovalue(),
            "slab_parts": plan.parts(),
            "gradients": report.gradients,
            "mesh": report.mesh,
            "selection": report.selection,
            "nan_voxels": report.nan_voxels,
            "data_range": [report.data_min, report.data_max],
            "chunk_store_bytes": report.chunk_store_bytes,
            "sharp_table_entries": report.sharp_table_entries,
        });
        super::extract::write_json(path, &value)?;
    }
    if !args.keep {
        remove_parts(&args.step.workdir)?;
    }
    if !args.step.progress.quiet {
        eprintln!(
            "crease: wrote {}: {} vertices, {} triangles",
            out.display(),
            report.mesh.vertices,
            report.mesh.triangles
        );
    }
    Ok(())
}
