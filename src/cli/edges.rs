//! `crease edges`: FINDSHARP / SELECTIVEFINDSHARP (paper Section 7) on any PLY
//! mesh, streamed from the file in bounded memory; prints the degree counts of
//! the sharp-edge graph, optionally writes the graph and compares it with a
//! `crease synth` ground truth.

use super::SharpEdgeArgs;
use clap::Args;
use crease::mesh::sharp_edges::{
    check_edges_path, compare_with_truth, find_sharp_edges_in_ply, write_edges, SharpEdgeParams,
    SharpGraph, TruthComparison, COVER_RADIUS_VOXELS,
};
use crease::mesh::PlyReader;
use crease::{Error, Result};
use std::path::PathBuf;

/// Options of `crease edges`.
#[derive(Args, Debug)]
pub struct EdgesArgs {
    /// Input mesh (.ply, ASCII or binary). With the `sharp` vertex property that
    /// `crease extract` writes, SELECTIVEFINDSHARP is used; without it, FINDSHARP.
    pub mesh: PathBuf,
    /// Write the sharp edges: .ply, .obj, .vtk, .vtp or .line (geomview, as the
    /// authors' findsharp/countdegree tools use).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub sharp: SharpEdgeArgs,
    /// Print the report's `sharp_graph` object as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Memory for vertex positions and the edge table, in MiB; larger meshes
    /// spill to temporary files.
    #[arg(long, default_value_t = 256)]
    pub memory_mib: u64,
    /// Directory for the temporary files [default: the system temp dir].
    #[arg(long)]
    pub temp_dir: Option<PathBuf>,
    /// No messages on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Runs `crease edges`.
pub fn run(args: EdgesArgs) -> Result<()> {
    if let Some(out) = &args.output {
        check_edges_path(out)?;
    }
    let truth = args.sharp.read_truth()?;
    let mut reader = PlyReader::open(&args.mesh)?;
    if !args.sharp.no_selective && !reader.has_sharp() && !args.quiet {
        eprintln!(
            "crease edges: {} has no 'sharp' vertex property (not written by crease extract): \
             falling back to FINDSHARP, every mesh edge with a dihedral angle below {}°",
            args.mesh.display(),
            args.sharp.sharp_angle
        );
    }
    let params = SharpEdgeParams {
        memory_budget: args.memory_mib.saturating_mul(1 << 20),
        threads: crease::pipeline::default_threads(),
        ..args.sharp.params(reader.has_sharp(), args.temp_dir.clone())
    };
    let graph = find_sharp_edges_in_ply(&mut reader, &params)?;
    if let Some(out) = &args.output {
        write_edges(out, &graph)?;
    }
    let comparison = truth
        .as_ref()
        .map(|t| compare_with_truth(&graph, t))
        .transpose()?;
    if args.json {
        let v = graph.report_json(comparison.as_ref());
        let text = serde_json::to_string_pretty(&v).map_err(|e| Error::Other(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{}", summary_text(&graph, comparison.as_ref()));
    }
    if let (Some(out), false) = (&args.output, args.quiet) {
        eprintln!(
            "crease edges: wrote {} sharp edges over {} vertices to {}",
            graph.edges.len(),
            graph.positions.len(),
            out.display()
        );
    }
    Ok(())
}

/// The degree counts (and truth comparison) as a few lines of text.
pub fn summary_text(g: &SharpGraph, truth: Option<&TruthComparison>) -> String {
    let d = g.degrees();
    let m = &g.mesh;
    let mut s = format!(
        "{}: {} sharp edges (dihedral angle < {}°) on a mesh of {} vertices, {} triangles\n\
         degree 1: {}\ndegree 2: {}\ndegree 3: {}\ndegree >3: {}\n",
        if g.selective {
            "SELECTIVEFINDSHARP"
        } else {
            "FINDSHARP"
        },
        g.edges.len(),
        g.sharp_angle_deg,
        m.vertices,
        m.triangles,
        d.deg1,
        d.deg2,
        d.deg3,
        d.gt3
    );
    if m.boundary_edges + m.non_manifold_edges + m.inconsistent_edges + m.degenerate_triangles > 0 {
        s += &format!(
            "mesh: {} boundary edges, {} non-manifold edges, {} orientation flips, {} degenerate triangles\n",
            m.boundary_edges, m.non_manifold_edges, m.inconsistent_edges, m.degenerate_triangles
        );
    }
    if let Some(t) = truth {
        s += &truth_text(t);
    }
    s
}

fn truth_text(t: &TruthComparison) -> String {
    let e = &t.expected_degree;
    let mut s = format!(
        "degree error: {} (truth: {} of degree 3, {} above 3, none of degree 1)\n",
        t.degree_error, e.deg3, e.gt3
    );
    match (t.corner_distance_max_voxels, t.corner_distance_mean_voxels) {
        (Some(max), Some(mean)) => {
            s += &format!(
                "corners: nearest vertex of degree >= 3 at most {max:.3} voxel away (mean {mean:.3}) for {} true corners\n",
                t.corners.len()
            )
        }
        _ if !t.corners.is_empty() => {
            s += &format!(
                "corners: {} true corners, but no graph vertex of degree >= 3\n",
                t.corners.len()
            )
        }
        _ => {}
    }
    if let Some(share) = t.edge_length_share {
        s += &format!(
            "sharp-edge length within {COVER_RADIUS_VOXELS} voxel of a sharp mesh edge: {:.1}% of {:.2}\n",
            100.0 * share,
            t.edge_length
        );
    }
    s
}
