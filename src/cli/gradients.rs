//! `crease gradients`: RELIABLEGRAD at every vertex, written as a NRRD of float
//! 3-vectors (architecture §3), zeros where a gradient was rejected.

use super::{GradArgs, InputArgs, ProgressArgs};
use crate::output::AtomicFile;
use crate::pipeline::compute_gradients;
use crate::volume::{Compression, Dtype, Endian, VolumeWriter, WriteSpec};
use crate::{Error, Result};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

/// Options of `crease gradients`.
#[derive(Args, Debug)]
pub struct GradientsArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Output gradient volume (.nhdr + data file, or .nrrd).
    #[arg(short, long)]
    pub output: String,
    /// Write the data file zstd-compressed (`.raw.zst`, detached header only).
    #[arg(long)]
    pub compress: bool,
    /// Write the counts (computed, reliable, failed tests) and timings as JSON.
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    pub grad: GradArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// Runs `crease gradients`.
pub fn run(args: GradientsArgs) -> Result<()> {
    let params = args.grad.params()?;
    let mut src = args.input.open()?;
    let info = src.info().clone();
    let spec = WriteSpec {
        grid: info.grid,
        dtype: Dtype::F32,
        endian: Endian::Little,
        components: 3,
        compression: if args.compress {
            Compression::Zstd
        } else {
            Compression::None
        },
    };
    let mut writer = VolumeWriter::create(&args.output, spec)?;
    let (stats, timings) = compute_gradients(
        src.as_mut(),
        &params,
        args.progress.threads(),
        &mut writer,
        args.progress.mode(),
    )?;
    writer.finish()?;
    let value = serde_json::json!({
        "input": {"path": info.path, "dims": info.grid.dims, "spacing": info.grid.spacing, "dtype": info.dtype.name()},
        "output": args.output,
        "parameters": params,
        "gradients": stats,
        "timings_s": timings,
        "peak_rss_bytes": crate::sysinfo::peak_rss_bytes(),
    });
    if !args.progress.quiet {
        let voxels = info.grid.len() as f64;
        eprintln!(
            "crease: {} gradients computed, {} reliable, {} zero, {} failed AngleTest, {} failed ScalarTest [{:.2} s, {:.1} M voxels/s] -> {}",
            stats.computed,
            stats.reliable,
            stats.zero_magnitude,
            stats.failed_angle_test,
            stats.failed_scalar_test,
            timings.total,
            voxels / timings.total.max(1e-9) / 1e6,
            args.output
        );
    }
    if let Some(path) = &args.report {
        let mut f = AtomicFile::create(path)?;
        let text = serde_json::to_string_pretty(&value).map_err(|e| Error::Other(e.to_string()))?;
        f.write_all(text.as_bytes())
            .map_err(|e| Error::io(path, e))?;
        f.commit()?;
    }
    Ok(())
}
