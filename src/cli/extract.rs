//! `crease extract`: the main job, volume in, mesh with sharp features out.

use super::{GradArgs, InputArgs, ProgressArgs, SharpEdgeArgs};
use crate::mesh::sharp_edges::{
    check_edges_path, write_edges, SharpEdgeParams, SharpGraph, TeeSink, VoxelFrame,
    DEFAULT_MEMORY_BUDGET,
};
use crate::mesh::{MeshSink, RepairParams};
use crate::output::AtomicFile;
use crate::score::{compare_graph, SurfaceScorer, TruthComparison};
use crate::sharp::{PlaneOffset, PositionParams};
use crate::{Error, ExtractReport, Extractor, Input, Method, Result};
use clap::{Args, ValueEnum};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;

/// Reconstruction method on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum MethodArg {
    /// MERGESHARP (paper Sections 5–6): the default.
    Mergesharp,
    /// Dual contouring from each cube's own corner gradients (baseline).
    Dc,
    /// Marching cubes: vertices on grid edges, no sharp features (baseline).
    Mc,
}

/// `--plane-offset` values.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlaneOffsetArg {
    /// Through the interpolated isovalue crossings of the vertex's bipolar edges.
    Crossing,
    /// The paper's plane s_v + g·(x − v) = iso.
    Vertex,
}

/// Options of `crease extract`. The shared sharp-edge options keep the help texts
/// written for this command.
#[derive(Args, Debug)]
#[command(
    mut_arg("sharp_angle", |a| a.help(
        "Mesh edges with a dihedral angle below this (degrees; 180 = flat) are sharp"
    )),
    mut_arg("no_selective", |a| a.help(
        "FINDSHARP: sharp edges need not join two vertices MERGESHARP classed sharp"
    )),
    mut_arg("truth", |a| a.help(
        "Ground truth: a `crease synth --truth` .json, or a mesh (.obj, .ply, .stl; its \
         edges with a dihedral angle below 140° are the sharp edges, τ from this volume's \
         grid). Degree error, matched corners, covered and spurious sharp-edge length, \
         surface distance and folded triangles go into the report's sharp_graph.truth"
    ))
)]
pub struct ExtractArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Isovalue, or `auto` for the ISO50 of `crease info` [default: auto for a file;
    /// stdin needs a value]. The value used is printed and goes into the report.
    #[arg(long)]
    pub iso: Option<String>,
    /// Output mesh: .ply (with the `sharp` vertex property), .vtp (VTK XML, `sharp` as
    /// point data), .stl (binary), .off or .obj.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write the run's report (architecture §3) as JSON.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the sharp-edge graph (SELECTIVEFINDSHARP): .ply, .obj, .vtk, .vtp or .line.
    #[arg(long)]
    pub edges: Option<PathBuf>,
    /// Close the surface where it leaves the volume, as if the volume were padded with
    /// background (one sample on every side; coordinates unchanged): the mesh is closed
    /// and the cut's rim is a sharp edge. The background is the histogram's background
    /// peak (below the isovalue; one extra pass over the input), or the value given as
    /// --close=VALUE (needed for stdin).
    #[arg(long, num_args = 0..=1, require_equals = true, value_name = "BACKGROUND")]
    pub close: Option<Option<f32>>,
    /// At the end, draw the written .ply mesh (and the --edges, in red) to this
    /// PNG: iso view, 1024×768 (`crease render` offers other views and sizes).
    #[arg(long)]
    pub preview: Option<PathBuf>,
    #[command(flatten)]
    pub follow: super::follow::FollowArgs,
    #[command(flatten)]
    pub sharp: SharpEdgeArgs,
    /// Reuse gradients from `crease gradients` (or the authors' *.grad.nrrd files).
    #[arg(long)]
    pub gradients: Option<String>,
    /// Reconstruction method.
    #[arg(long, value_enum, default_value = "mergesharp")]
    pub method: MethodArg,
    /// Plain DMC vertices: no selection and merging of sharp vertices.
    #[arg(long)]
    pub no_merge: bool,
    /// Do not place corners where three straight sharp edges run into one point
    /// that no cube classed as a corner (MERGESHARP's selection as in the paper).
    #[arg(long)]
    pub no_corner_completion: bool,
    /// Leave sharp vertices that are neither selected nor merged at their sharp
    /// point and class (default: back to their cube's crossing centroid, as
    /// smooth vertices, as the authors' code does).
    #[arg(long)]
    pub keep_unselected_sharp: bool,
    /// A selected vertex covers (merges) only the 26 cubes around its own cube,
    /// as in the paper, not also those around its point when that lies in
    /// another cube.
    #[arg(long)]
    pub no_point_cover: bool,
    /// Keep both triangles of a zero-area fold left by merging (opposite
    /// orientations over the same three vertices).
    #[arg(long)]
    pub no_fold_removal: bool,
    /// Do not close the pockets merging leaves beside a merged vertex.
    #[arg(long)]
    pub no_pockets: bool,
    /// Do not flip caps (160°+ triangles along a sharp edge) across their long edge.
    #[arg(long)]
    pub no_cap_flips: bool,
    /// Keep a quad's diagonal even where merging made it a non-manifold edge
    /// (default: split that quad along its other diagonal).
    #[arg(long)]
    pub no_resplits: bool,
    /// Leave an edge where merging brought two sheets together (four triangles)
    /// as it is (default: the second sheet gets its own copy of the merged vertex).
    #[arg(long)]
    pub no_unpinch: bool,
    /// The paper's method as published: central-difference gradient directions
    /// (--gradient-direction central), planes extrapolated from their vertices
    /// (--plane-offset vertex), ScalarTest in index units (--scalar-window index),
    /// unweighted smooth points and ranks (--smooth-radius 0 --rank-radius 0), the
    /// singular-value threshold 0.1, smooth vertices as far out as any
    /// (--smooth-far-dist = --far-dist), no corner completion, no fold removal,
    /// pockets, cap flips or re-splits. Overrides those options.
    #[arg(long)]
    pub paper: bool,
    /// Singular values below this fraction of the largest count as zero.
    #[arg(long, default_value_t = 0.12)]
    pub sv_threshold: f64,
    /// Edge of MERGESHARP's extended neighbourhood subgrid, in vertices.
    #[arg(long, default_value_t = 8)]
    pub merge_subgrid: usize,
    /// A vertex farther than this (voxels, L∞) outside its cube is recomputed with
    /// fewer singular values, then falls back to the cube's edge-crossing centroid.
    #[arg(long, default_value_t = 2.0)]
    pub far_dist: f64,
    /// A smooth vertex farther than this (voxels, L∞) outside its cube falls back
    /// to the cube's edge-crossing centroid (--paper: --far-dist).
    #[arg(long, default_value_t = 0.0)]
    pub smooth_far_dist: f64,
    /// Where a gradient's plane passes: through its vertex's edge crossings
    /// (crossing), or the paper's extrapolation from the vertex (vertex).
    #[arg(long, value_enum, default_value = "crossing")]
    pub plane_offset: PlaneOffsetArg,
    /// Smooth vertices from planes weighted by exp(−r²/2ρ²), r the plane's
    /// distance from the cube in smallest spacings, ρ this; 0 = unweighted (the paper).
    #[arg(long, default_value_t = 1.5)]
    pub smooth_radius: f64,
    /// Smooth / edge / corner decided on normals weighted by exp(−r²/2ρ²), ρ this
    /// (smallest spacings); 0 = every normal alike (the paper).
    #[arg(long, default_value_t = 2.0)]
    pub rank_radius: f64,
    /// An edge stands only if the normals across it jump rather than turn:
    /// the share of their turn that the faces' curvature explains must stay
    /// below this (≈ 0 across an edge, ≈ 1 across a curved face); 0 = off (the paper).
    #[arg(long, default_value_t = PositionParams::default().max_curvature_share)]
    pub max_curvature_share: f64,
    /// An edge or corner needs at least this many gradient planes (0 = no
    /// minimum, the paper).
    #[arg(long, default_value_t = PositionParams::default().min_sharp_planes)]
    pub min_sharp_planes: usize,
    /// A gradient's plane counts only if it passes within this distance of the
    /// cube's crossing centroid (smallest spacings): the far wall of a small hole,
    /// the next parallel face beyond a narrow one, and far tangent planes of a
    /// tightly curved face are left out; 0 = every plane (the paper).
    #[arg(long, default_value_t = PositionParams::default().plane_reach)]
    pub plane_reach: f64,
    #[command(flatten)]
    pub grad: GradArgs,
    /// Directory for temporary files (chunk store, edge table, .vtp/.stl spools)
    /// [default: the system temp dir].
    #[arg(long)]
    pub temp_dir: Option<PathBuf>,
    /// Memory the run may use, e.g. 300M or 2G. Refused up front, with the size
    /// needed, when the sliding windows cannot fit: they take 170 bytes per voxel
    /// of one slice (nx*ny; 74 with --method mc) plus 48 MiB. Default: twice
    /// that, at least 512M. The rest holds the sharp-vertex table (the run stops
    /// with a clear error if it outgrows it) and the sharp-edge table of the
    /// final pass (which spills to --temp-dir beyond half the windows' size, at
    /// most 256 MiB or half of what the limit leaves).
    #[arg(long, value_parser = super::parse_size)]
    pub memory_limit: Option<u64>,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// Runs `crease extract`.
pub fn run(args: ExtractArgs) -> Result<()> {
    super::follow::check(&args.follow, args.iso.as_deref(), args.close)?;
    for path in [&args.report, &args.edges].into_iter().flatten() {
        crate::output::check_destination(path)?;
    }
    let (extractor, iso) = build_extractor(&args)?;
    let edge_params = edge_params(&args)?;
    if let Some(p) = &args.preview {
        super::render::check_preview(&args.output, p)?;
    }
    // Opened once (stdin can be read only once), padded under --close.
    let (src, probe) = super::close::wrap(
        super::follow::open(&args.input, &args.follow)?,
        args.close,
        iso,
        &args.input,
    )?;
    let info = src.info().clone();
    let input = Input::source(src);
    let frame = VoxelFrame::new(info.grid.origin, info.grid.spacing).ok();
    let truth = args
        .sharp
        .read_truth(frame, "the volume's spacing is not positive")?;
    let extractor = match edge_params {
        Some(p) => extractor.sharp_edges(p),
        None => extractor,
    };
    let mut sink = crate::api::file_sink(&args.output, &input.name(), args.temp_dir.clone())?;
    // The surface score sees every vertex and triangle as they are written.
    let mut scorer = truth
        .as_ref()
        .map(|t| SurfaceScorer::new(t, DEFAULT_MEMORY_BUDGET / 2, args.temp_dir.clone()));
    let mut tee;
    let out: &mut dyn MeshSink = match scorer.as_mut() {
        Some(s) => {
            tee = TeeSink::new(sink.as_mut(), s);
            &mut tee
        }
        None => sink.as_mut(),
    };
    let mut run = extractor.to_sink(input, out)?;
    run.output = Some(args.output.clone());
    let graph = run.sharp_graph.as_ref();
    if let (Some(path), Some(g)) = (&args.edges, graph) {
        write_edges(path, g)?;
    }
    let comparison = match (&truth, graph) {
        (Some(t), Some(g)) => {
            let mut c = compare_graph(g, t);
            c.surface = scorer.as_ref().map(SurfaceScorer::score);
            Some(c)
        }
        _ => None,
    };
    // The non-paper figure beside the paper's: 3-cycles of sharp edges cut.
    let cut = graph.filter(|g| g.selective).map(|g| {
        let c = g.with_triangles_cut();
        let error = truth.as_ref().map(|t| compare_graph(&c, t).degree_error);
        (c, error)
    });
    let quiet = args.progress.quiet;
    let report = &run.report;
    if report.mesh.triangles == 0 && !quiet {
        let why = if report.mesh.active_cubes > 0 {
            "the isosurface only touches the grid boundary (no grid edge inside the volume crosses it)"
        } else {
            "no surface"
        };
        eprintln!(
            "crease: {why} at isovalue {} in {} (data range {}): wrote an empty mesh",
            run.isovalue,
            run.input.path,
            range_text(report)
        );
    }
    if let Some(path) = &args.report {
        let mut value = run.report_json();
        if let Some(g) = graph {
            let mut v = g.report_json(comparison.as_ref());
            if let Some((c, error)) = &cut {
                v["cut_triangles"] = json!({
                    "note": "longest edge of every 3-cycle of sharp edges removed: not the paper's SELECTIVEFINDSHARP",
                    "edges": c.edges.len(),
                    "degree": c.degrees(),
                    "degree_error": error,
                });
            }
            value["sharp_graph"] = v;
        }
        write_json(path, &value)?;
    }
    if !quiet {
        print_summary(&args, report);
        if let Some(g) = graph {
            print_graph_summary(&args, g, comparison.as_ref(), cut.as_ref());
        }
        super::close::hint(graph.map(|g| g.mesh.boundary_edges), probe);
    }
    if let Some(p) = &args.preview {
        let edges = graph.filter(|_| args.edges.is_some());
        super::render::preview(&args.output, edges, p, args.temp_dir.clone(), quiet)?;
    }
    Ok(())
}

/// FINDSHARP's parameters, checked before the long run; `None` when nothing
/// asks for the sharp graph (no `--edges`, `--truth` or `--report`).
fn edge_params(args: &ExtractArgs) -> Result<Option<SharpEdgeParams>> {
    if let Some(path) = &args.edges {
        check_edges_path(path)?;
    }
    let p = args.sharp.params(true, args.temp_dir.clone());
    p.validate()?;
    let wanted = args.edges.is_some() || args.sharp.truth.is_some() || args.report.is_some();
    Ok(wanted.then_some(p))
}

fn range_text(r: &ExtractReport) -> String {
    match (r.data_min, r.data_max) {
        (Some(a), Some(b)) => format!("{a} .. {b}"),
        _ => "no finite samples".into(),
    }
}

/// The library's [`Extractor`] with every option of the command line, and
/// the isovalue it was given.
pub(super) fn build_extractor(args: &ExtractArgs) -> Result<(Extractor, f32)> {
    let mut x = Extractor::new()
        .method(match args.method {
            MethodArg::Mergesharp => Method::Mergesharp,
            MethodArg::Dc => Method::Dc,
            MethodArg::Mc => Method::Mc,
        })
        .grad_params(args.grad.params()?)
        .position_params(PositionParams {
            sv_threshold: args.sv_threshold,
            merge_subgrid: args.merge_subgrid,
            far_dist: args.far_dist,
            smooth_far_dist: args.smooth_far_dist,
            plane_offset: match args.plane_offset {
                PlaneOffsetArg::Crossing => PlaneOffset::Crossing,
                PlaneOffsetArg::Vertex => PlaneOffset::Vertex,
            },
            smooth_radius: args.smooth_radius,
            rank_radius: args.rank_radius,
            max_curvature_share: args.max_curvature_share,
            min_sharp_planes: args.min_sharp_planes,
            plane_reach: args.plane_reach,
            ..PositionParams::default()
        })
        .corner_completion(!args.no_corner_completion)
        .unselected_to_centroid(!args.keep_unselected_sharp)
        .point_cover(!args.no_point_cover)
        .merge(!args.no_merge)
        .repairs(RepairParams {
            folds: !args.no_fold_removal,
            pockets: !args.no_pockets,
            cap_flips: !args.no_cap_flips,
            resplits: !args.no_resplits,
            unpinch: !args.no_unpinch,
        })
        .threads(args.progress.threads())
        .progress_display(args.progress.mode());
    if args.paper {
        x = x.paper();
    }
    if let Some(d) = &args.temp_dir {
        x = x.temp_dir(d);
    }
    if let Some(m) = args.memory_limit {
        x = x.memory_limit(m);
    }
    if let Some(g) = &args.gradients {
        // Under --close the gradients are padded like the volume.
        x = x.gradient_file(g).pad_gradient_file(args.close.is_some());
    }
    let iso = resolve_iso(args.iso.as_deref(), &args.input, args.progress.quiet)?;
    Ok((x.iso(iso), iso))
}

/// The isovalue: a number, or `auto` (the default when `text` is `None`) = ISO50
/// from one extra pass over the file. stdin can be read only once, so there it
/// needs a number. An ISO50 is printed on stderr unless `quiet`.
pub fn resolve_iso(text: Option<&str>, input: &InputArgs, quiet: bool) -> Result<f32> {
    let stdin = input.input == "-";
    match text {
        None if stdin => Err(Error::Usage(
            "reading stdin needs --iso VALUE: the default (ISO50) takes an extra pass over the input for its histogram and stdin can be read only once (crease info on the file tells ISO50)".into(),
        )),
        Some(t) if t.eq_ignore_ascii_case("auto") && stdin => Err(Error::Usage(
            "--iso auto needs two passes over the input (one for the histogram) and stdin can be read only once: give --iso VALUE (crease info on the file tells ISO50)".into(),
        )),
        None => iso50(input, "the default isovalue (ISO50)", quiet),
        Some(t) if t.eq_ignore_ascii_case("auto") => iso50(input, "--iso auto", quiet),
        Some(t) => {
            let v: f32 = t
                .parse()
                .map_err(|_| Error::Usage(format!("--iso must be a number or auto, got {t:?}")))?;
            if !v.is_finite() {
                return Err(Error::Usage(format!(
                    "--iso must be a finite number, got {t:?}"
                )));
            }
            Ok(v)
        }
    }
}

/// ISO50 of the input's histogram (as `crease info` prints it), printed on stderr
/// unless `quiet`; `what` names the option in the error when there is none.
fn iso50(input: &InputArgs, what: &str, quiet: bool) -> Result<f32> {
    let iso = Input::with_layout(&input.input, input.layout()).iso50()?;
    let iso = iso.ok_or_else(|| {
        Error::input(
            &input.input,
            format!("{what}: the histogram has no two peaks (background and material) to put ISO50 between; give --iso VALUE"),
        )
    })?;
    if !quiet {
        eprintln!("crease: isovalue {iso} (ISO50 of the histogram, as crease info prints it)");
    }
    Ok(iso)
}

/// Writes `value` as pretty JSON, atomically.
pub(super) fn write_json(path: &PathBuf, value: &serde_json::Value) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Other(e.to_string()))?;
    f.write_all(text.as_bytes())
        .map_err(|e| Error::io(path, e))?;
    f.write_all(b"\n").map_err(|e| Error::io(path, e))?;
    f.commit()
}

fn print_summary(args: &ExtractArgs, r: &ExtractReport) {
    let m = &r.mesh;
    eprintln!(
        "crease: {} vertices ({} edge, {} corner), {} triangles -> {} [{:.2} s, peak {} MB]",
        m.vertices,
        m.sharp_edge_vertices,
        m.sharp_corner_vertices,
        m.triangles,
        args.output.display(),
        r.timings_s.total,
        crate::sysinfo::peak_rss_bytes() / 1_000_000
    );
}

fn print_graph_summary(
    args: &ExtractArgs,
    g: &SharpGraph,
    truth: Option<&TruthComparison>,
    cut: Option<&(SharpGraph, Option<u64>)>,
) {
    let d = g.degrees();
    let error = truth.map_or(String::new(), |t| {
        format!("; degree error {} against the truth", t.degree_error)
    });
    let to = args
        .edges
        .as_ref()
        .map_or(String::new(), |p| format!(" -> {}", p.display()));
    eprintln!(
        "crease: {} sharp edges ({}, dihedral < {}°): degree 1: {}, 2: {}, 3: {}, >3: {}{error}{to}",
        g.edges.len(),
        if g.selective { "selective" } else { "all" },
        g.sharp_angle_deg,
        d.deg1,
        d.deg2,
        d.deg3,
        d.gt3
    );
    if let Some((c, error)) = cut {
        let d = c.degrees();
        let error = error.map_or(String::new(), |e| format!(", degree error {e}"));
        eprintln!(
            "crease: with the longest edge of each sharp 3-cycle cut (not the paper's): \
             degree 1: {}, 3: {}, >3: {}{error}",
            d.deg1, d.deg3, d.gt3
        );
    }
    if let Some(t) = truth {
        for line in super::edges::truth_text(t).lines() {
            eprintln!("crease: {line}");
        }
    }
}
