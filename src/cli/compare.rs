//! `crease compare`: the paper's Table 5 matrix on one input — central
//! differences or RELIABLEGRAD × dual contouring or MERGESHARP, plus marching
//! cubes — each reconstruction judged by the degree counts of its
//! SELECTIVEFINDSHARP graph (FINDSHARP for marching cubes, which has no sharp
//! flags).

use super::{InputArgs, ProgressArgs};
use clap::Args;
use crease::grad::{GradParams, GradientMode};
use crease::mesh::sharp_edges::{
    compare_with_truth, DegreeCounts, SharpEdgeFinder, SharpEdgeParams,
};
use crease::pipeline::{extract, ExtractParams, Method};
use crease::progress::ProgressMode;
use crease::sharp::select::SelectParams;
use crease::sharp::PositionParams;
use crease::synth::GroundTruth;
use crease::{Error, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `crease compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Isovalue, or `auto` for ISO50.
    #[arg(long)]
    pub iso: String,
    /// Ground truth from `crease synth --truth`, for the degree error.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Dihedral angle (degrees) below which a mesh edge is sharp.
    #[arg(long, default_value_t = 140.0)]
    pub sharp_angle: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// One row of the table.
#[derive(Debug, Serialize)]
struct Row {
    gradient: &'static str,
    method: &'static str,
    selective: bool,
    degree: DegreeCounts,
    total: u64,
    degree_error: Option<u64>,
    triangles: u64,
    seconds: f64,
}

/// Runs the five reconstructions and prints the table.
pub fn run(args: CompareArgs) -> Result<()> {
    if args.input.input == "-" {
        return Err(Error::Usage(
            "crease compare reads the input five times and stdin only once: give a file".into(),
        ));
    }
    let iso = super::extract::resolve_iso(&args.iso, &args.input)?;
    let truth = args.truth.as_ref().map(GroundTruth::read).transpose()?;
    let configs = [
        (GradientMode::Central, Method::Dc, "central", "dc"),
        (GradientMode::Reliable, Method::Dc, "reliable", "dc"),
        (
            GradientMode::Central,
            Method::Mergesharp,
            "central",
            "mergesharp",
        ),
        (
            GradientMode::Reliable,
            Method::Mergesharp,
            "reliable",
            "mergesharp",
        ),
        (GradientMode::Central, Method::Mc, "-", "mc"),
    ];
    let mut rows = Vec::new();
    for (mode, method, gname, mname) in configs {
        let t0 = Instant::now();
        let params = ExtractParams {
            iso,
            method,
            grad: GradParams {
                mode,
                ..GradParams::default()
            },
            position: PositionParams::default(),
            select: SelectParams::default(),
            merge: true,
            repairs: Default::default(),
            threads: args.progress.threads(),
            temp_dir: None,
            memory_limit: None,
            progress: if args.progress.quiet {
                ProgressMode::Quiet
            } else {
                args.progress.mode()
            },
        };
        let selective = method != Method::Mc;
        let mut finder = SharpEdgeFinder::new(SharpEdgeParams {
            sharp_angle_deg: args.sharp_angle,
            selective,
            threads: params.threads,
            ..SharpEdgeParams::default()
        })?;
        let mut src = args.input.open()?;
        let report = extract(src.as_mut(), None, &params, &mut finder)?;
        let graph = finder
            .take_graph()
            .ok_or_else(|| Error::Other("internal: no sharp-edge graph after extract".into()))?;
        let degree = graph.degrees();
        let degree_error = match &truth {
            Some(t) => Some(compare_with_truth(&graph, t)?.degree_error),
            None => None,
        };
        rows.push(Row {
            gradient: gname,
            method: mname,
            selective,
            degree,
            total: degree.deg1 + degree.deg3 + degree.gt3,
            degree_error,
            triangles: report.mesh.triangles,
            seconds: t0.elapsed().as_secs_f64(),
        });
    }
    if args.json {
        let v = serde_json::json!({
            "input": args.input.input, "isovalue": iso, "sharp_angle_deg": args.sharp_angle,
            "truth": args.truth, "rows": rows,
        });
        println!("{v}");
    } else {
        print_table(&rows, iso);
    }
    Ok(())
}

fn print_table(rows: &[Row], iso: f32) {
    println!("isovalue {iso}; degree counts of the SELECTIVEFINDSHARP graph (mc: FINDSHARP)");
    println!(
        "| gradient | method | degree 1 | degree 3 | degree >3 | total | degree error | triangles | seconds |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in rows {
        let err = r.degree_error.map_or("-".to_string(), |e| e.to_string());
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |",
            r.gradient,
            r.method,
            r.degree.deg1,
            r.degree.deg3,
            r.degree.gt3,
            r.total,
            err,
            r.triangles,
            r.seconds
        );
    }
}
