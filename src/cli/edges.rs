//! `crease edges`: FINDSHARP / SELECTIVEFINDSHARP (paper Section 7) on any PLY
//! mesh, streamed from the file in bounded memory; prints the degree counts of
//! the sharp-edge graph, optionally writes the graph and compares it with a
//! ground truth (`crease synth` .json, or a mesh with `--voxel`).

use super::SharpEdgeArgs;
use crate::mesh::sharp_edges::{
    check_edges_path, find_sharp_edges_in_ply_with, write_edges, SharpEdgeParams, SharpGraph,
    VoxelFrame,
};
use crate::mesh::PlyReader;
use crate::score::{compare_graph, SurfaceScorer, TruthComparison};
use crate::{Error, Result};
use clap::Args;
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
    /// Not the paper's count: drop the longest edge of every 3-cycle of sharp
    /// edges before counting degrees (and writing -o).
    #[arg(long)]
    pub cut_triangles: bool,
    /// Voxel size of the scan the mesh came from (S, or SX,SY,SZ): needed by
    /// `--truth MESH` to measure in voxels (a synth .json carries its own).
    #[arg(long, value_parser = parse_voxel)]
    pub voxel: Option<[f64; 3]>,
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
    let frame = args.voxel.and_then(|v| VoxelFrame::new([0.0; 3], v).ok());
    let truth = args
        .sharp
        .read_truth(frame, "give --voxel S (the scan's voxel size, world units)")?;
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
        threads: crate::pipeline::default_threads(),
        cut_triangles: args.cut_triangles,
        ..args.sharp.params(reader.has_sharp(), args.temp_dir.clone())
    };
    let mut scorer = truth
        .as_ref()
        .map(|t| SurfaceScorer::new(t, params.memory_budget / 2, args.temp_dir.clone()));
    let graph = find_sharp_edges_in_ply_with(
        &mut reader,
        &params,
        scorer.as_mut().map(|s| s as &mut dyn crate::mesh::MeshSink),
    )?;
    if let Some(out) = &args.output {
        write_edges(out, &graph)?;
    }
    let comparison = truth.as_ref().map(|t| {
        let mut c = compare_graph(&graph, t);
        c.surface = scorer.as_ref().map(SurfaceScorer::score);
        c
    });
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
        "{}{}: {} sharp edges (dihedral angle < {}°) on a mesh of {} vertices, {} triangles\n\
         degree 1: {}\ndegree 2: {}\ndegree 3: {}\ndegree >3: {}\n",
        if g.selective {
            "SELECTIVEFINDSHARP"
        } else {
            "FINDSHARP"
        },
        if g.cut_triangles {
            " with the longest edge of each sharp 3-cycle cut (not the paper's count)"
        } else {
            ""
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

/// The truth comparison as a few lines of text (also printed by `extract`).
pub fn truth_text(t: &TruthComparison) -> String {
    let e = &t.expected_degree;
    let mut s = format!(
        "degree error: {} = |deg1 - {}| + |deg3 - {}| + |deg>3 - {}| (the paper's, {} truth)\n",
        t.degree_error, e.deg1, e.deg3, e.gt3, t.truth_kind
    );
    let n = t.corners.len();
    if n > 0 {
        s += &format!(
            "corners: {} of {n} matched one-to-one within {} voxel, {} missed",
            t.corners_matched, t.match_radius_voxels, t.corners_missed
        );
        if let (Some(max), Some(mean)) =
            (t.corner_distance_max_voxels, t.corner_distance_mean_voxels)
        {
            s += &format!("; nearest vertex of the corner's degree at most {max:.3} voxel away (mean {mean:.3})");
        }
        s += "\n";
    }
    s += &format!(
        "unmatched graph vertices of degree != 2: {}\n",
        t.unmatched_graph_vertices
    );
    if let Some(share) = t.edge_length_share {
        s += &format!(
            "covered: {:.1}% of the true sharp-edge length {:.4} lies within {} voxel of a sharp mesh edge\n",
            100.0 * share,
            t.edge_length,
            t.cover_radius_voxels
        );
    }
    if let Some(share) = t.spurious_edge_share {
        s += &format!(
            "spurious: {:.4} of the graph's {:.4} ({:.1}%) lies farther than {} voxel from every true sharp edge\n",
            t.spurious_edge_length,
            t.graph_edge_length,
            100.0 * share,
            t.spurious_radius_voxels
        );
    }
    if let Some(m) = &t.surface {
        s += &format!(
            "surface: distance mean {:.3}, max {:.3} voxel ({}; {} samples on {} triangles); {} folded triangles ({:.2}%)\n",
            m.distance_mean_voxels,
            m.distance_max_voxels,
            m.distance_units,
            m.samples,
            m.triangles,
            m.folded_triangles,
            100.0 * m.folded_share
        );
    }
    s
}

/// `--voxel S` or `SX,SY,SZ`: positive finite numbers.
fn parse_voxel(text: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("--voxel takes S or SX,SY,SZ (numbers), got {text:?}"))?;
    let v = match v.as_slice() {
        [s] => [*s; 3],
        [x, y, z] => [*x, *y, *z],
        _ => return Err(format!("--voxel takes S or SX,SY,SZ, got {text:?}")),
    };
    if v.iter().all(|s| s.is_finite() && *s > 0.0) {
        Ok(v)
    } else {
        Err(format!("--voxel sizes must be positive, got {text:?}"))
    }
}
