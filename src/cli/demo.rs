//! `crease demo`: the whole job on a built-in sample. It synthesises the stepped
//! calibration block in the paper's hardest orientation ("45×45": no face
//! parallel to a grid plane) with anisotropic spacing 1,1,1.5, a CT-like blur
//! and a little noise, then extracts it — by running exactly the `crease synth`
//! and `crease extract` command lines it prints, so a user can re-run and vary them.
//! The extract line also draws `preview.png` (`--preview`).

use super::{Cli, ProgressArgs};
use crate::{Error, Result};
use clap::{Args, Parser};
use std::path::PathBuf;

/// Options of `crease demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory for the volume, its ground truth, the mesh and the report.
    #[arg(long, default_value = "crease-demo")]
    pub out: PathBuf,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// The demo's `crease synth` arguments (after `crease synth`).
pub const DEMO_SYNTH: &[&str] = &[
    "block",
    "--dims",
    "96,96,64",
    "--spacing",
    "1,1,1.5",
    "--rotate",
    "45,45,0",
    "--blur",
    "0.8",
    "--noise",
    "150",
    "--seed",
    "7",
];

/// Runs the demo.
pub fn run(args: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let p = |name: &str| args.out.join(name).display().to_string();
    let (vol, truth, mesh, report) = (
        p("block.nhdr"),
        p("block-truth.json"),
        p("block.ply"),
        p("block-report.json"),
    );
    let edges = p("block-edges.ply");
    let preview = p("preview.png");
    let mut synth: Vec<String> = vec!["synth".into()];
    synth.extend(DEMO_SYNTH.iter().map(|s| s.to_string()));
    synth.extend(["--truth".into(), truth.clone(), "-o".into(), vol.clone()]);
    let truth_iso = {
        // The block's surface is the midpoint level of its density range.
        let [bg, mat] = crate::synth::SynthSpec::default_range(crate::volume::Dtype::U16);
        0.5 * (bg + mat)
    };
    let mut extract: Vec<String> = vec![
        "extract".into(),
        vol.clone(),
        "--iso".into(),
        format!("{truth_iso}"),
    ];
    extract.extend(["-o".into(), mesh.clone(), "--report".into(), report.clone()]);
    extract.extend([
        "--edges".into(),
        edges.clone(),
        "--truth".into(),
        truth.clone(),
        "--preview".into(),
        preview.clone(),
    ]);
    if let Some(t) = args.progress.threads {
        extract.extend(["--threads".into(), t.to_string()]);
    }
    if args.progress.quiet {
        extract.push("--quiet".into());
    }
    for cmd in [synth, extract] {
        if !args.progress.quiet {
            eprintln!("$ crease {}", cmd.join(" "));
        }
        let argv = std::iter::once("crease".to_string()).chain(cmd);
        let cli = Cli::try_parse_from(argv)
            .map_err(|e| Error::Other(format!("demo command line: {e}")))?;
        super::run(cli)?;
    }
    if !args.progress.quiet {
        eprintln!("crease demo: wrote {vol}, {truth}, {mesh}, {edges}, {report} and {preview}");
    }
    Ok(())
}
