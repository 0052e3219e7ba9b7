//! `crease compare`: the paper's Table 5 matrix on one input — central
//! differences or RELIABLEGRAD × dual contouring or MERGESHARP, plus marching
//! cubes — each reconstruction judged by the degree counts of its
//! SELECTIVEFINDSHARP graph (FINDSHARP for marching cubes, which has no sharp
//! flags).

use super::{InputArgs, ProgressArgs};
use crate::grad::{GradParams, GradientMode};
use crate::mesh::sharp_edges::{
    DegreeCounts, SharpEdgeFinder, SharpEdgeParams, TeeSink, VoxelFrame, DEFAULT_MEMORY_BUDGET,
};
use crate::pipeline::{extract, ExtractParams, Method};
use crate::progress::ProgressMode;
use crate::score::{compare_graph, SurfaceScorer, Truth, TruthComparison};
use crate::sharp::select::SelectParams;
use crate::sharp::PositionParams;
use crate::{Error, Result};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `crease compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Isovalue, or `auto` for ISO50 [default: auto]. The value used is printed.
    #[arg(long)]
    pub iso: Option<String>,
    /// Ground truth: a `crease synth --truth` .json or a mesh (.obj, .ply, .stl),
    /// for the degree error, matched corners, spurious edges and surface distance.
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
    /// Position-aware scores (see `crease extract --truth`), with a truth.
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<TruthComparison>,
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
    let iso = super::extract::resolve_iso(args.iso.as_deref(), &args.input, args.progress.quiet)?;
    let grid = args.input.open()?.info().grid;
    let frame = VoxelFrame::new(grid.origin, grid.spacing).ok();
    let truth = args
        .truth
        .as_ref()
        .map(|p| Truth::read(p, frame, "the volume's spacing is not positive"))
        .transpose()?;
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
        let mut scorer = truth
            .as_ref()
            .map(|t| SurfaceScorer::new(t, DEFAULT_MEMORY_BUDGET / 2, None));
        let report = match scorer.as_mut() {
            Some(s) => {
                let mut tee = TeeSink::new(&mut finder, s);
                extract(src.as_mut(), None, &params, &mut tee)?
            }
            None => extract(src.as_mut(), None, &params, &mut finder)?,
        };
        let graph = finder
            .take_graph()
            .ok_or_else(|| Error::Other("internal: no sharp-edge graph after extract".into()))?;
        let degree = graph.degrees();
        let comparison = truth.as_ref().map(|t| {
            let mut c = compare_graph(&graph, t);
            c.surface = scorer.as_ref().map(SurfaceScorer::score);
            c.corners.clear();
            c
        });
        let degree_error = comparison.as_ref().map(|c| c.degree_error);
        rows.push(Row {
            gradient: gname,
            method: mname,
            selective,
            degree,
            total: degree.deg1 + degree.deg3 + degree.gt3,
            degree_error,
            truth: comparison,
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
        "| gradient | method | degree 1 | degree 3 | degree >3 | total | degree error | corners matched | unmatched | spurious | surface max | folded | triangles | seconds |"
    );
    println!(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for r in rows {
        let err = r.degree_error.map_or("-".to_string(), |e| e.to_string());
        let (matched, unmatched, spurious, surface, folded) = match &r.truth {
            Some(t) => (
                format!(
                    "{}/{}",
                    t.corners_matched,
                    t.corners_matched + t.corners_missed
                ),
                t.unmatched_graph_vertices.to_string(),
                t.spurious_edge_share
                    .map_or("-".into(), |s| format!("{:.1}%", 100.0 * s)),
                t.surface
                    .as_ref()
                    .map_or("-".into(), |s| format!("{:.2}", s.distance_max_voxels)),
                t.surface
                    .as_ref()
                    .map_or("-".into(), |s| s.folded_triangles.to_string()),
            ),
            None => Default::default(),
        };
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {matched} | {unmatched} | {spurious} | {surface} | {folded} | {} | {:.2} |",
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
