//! `crease render`: a PNG of a PLY mesh and its sharp edges (headless software
//! renderer, see `crate::render`), and the `--preview` of `crease extract`.

use crate::mesh::sharp_edges::SharpGraph;
use crate::render::{
    check_png_path, render_to_png, EdgeSource, RenderOptions, RenderStats, View, DEFAULT_EDGE_WIDTH,
};
use crate::{Error, Result};
use clap::Args;
use std::path::{Path, PathBuf};

/// Options of `crease render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Mesh to draw (.ply, ASCII or binary, as `crease extract` writes it).
    pub mesh: PathBuf,
    /// Sharp edges to draw in red over the mesh: an edge .ply as `crease edges -o`
    /// or `crease extract --edges` write.
    #[arg(long)]
    pub edges: Option<PathBuf>,
    /// Output picture (.png).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Viewing direction: iso, x, y, z, -x, -y, -z (looking from that axis), or
    /// AZ,EL in degrees (azimuth from +x toward +y, elevation above the xy-plane;
    /// iso = 45,35.26).
    #[arg(long, default_value = "iso", value_parser = View::parse, allow_hyphen_values = true)]
    pub view: View,
    /// Picture size W,H in pixels.
    #[arg(long, default_value = "1024,768", value_parser = parse_size)]
    pub size: [u32; 2],
    /// Anti-aliasing: N×N samples per pixel (1 = none).
    #[arg(long, default_value_t = 2)]
    pub supersample: u32,
    /// Width of the sharp-edge lines in pixels.
    #[arg(long, default_value_t = DEFAULT_EDGE_WIDTH)]
    pub edge_width: f64,
    /// Directory for the temporary vertex files [default: the system temp dir].
    #[arg(long)]
    pub temp_dir: Option<PathBuf>,
    /// No summary on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Parses `W,H` (two non-negative integers; the range is checked by
/// [`RenderOptions::validate`] so the message can say what is allowed).
fn parse_size(s: &str) -> std::result::Result<[u32; 2], String> {
    let bad = || format!("expected W,H in pixels (e.g. 1024,768), got {s:?}");
    let (w, h) = s.split_once(',').ok_or_else(bad)?;
    let n = |t: &str| t.trim().parse::<u32>().map_err(|_| bad());
    Ok([n(w)?, n(h)?])
}

/// Runs `crease render`.
pub fn run(args: RenderArgs) -> Result<()> {
    let opts = RenderOptions {
        width: args.size[0],
        height: args.size[1],
        view: args.view,
        supersample: args.supersample,
        edge_width: args.edge_width,
        temp_dir: args.temp_dir.clone(),
    };
    opts.validate()?;
    check_png_path(&args.output)?;
    if let Some(e) = &args.edges {
        check_edge_ply(e)?;
    }
    let edges = args
        .edges
        .as_deref()
        .map_or(EdgeSource::None, EdgeSource::Ply);
    let stats = render_to_png(&args.mesh, edges, &opts, &args.output)?;
    if !args.quiet {
        summary(&args.output, &stats);
    }
    Ok(())
}

/// `crease render` reads edges from `.ply` only.
fn check_edge_ply(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("ply") {
        return Err(Error::Usage(format!(
            "{}: --edges must be an edge .ply (as crease edges -o E.ply writes)",
            path.display()
        )));
    }
    Ok(())
}

/// Checks `extract --preview` before the run: a `.png` picture of a `.ply` mesh.
pub fn check_preview(mesh: &Path, preview: &Path) -> Result<()> {
    check_png_path(preview)?;
    let ext = mesh
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("ply") {
        return Err(Error::Usage(format!(
            "--preview draws the written mesh and reads it back as PLY: give -o {}.ply \
             (or run crease render on a .ply later)",
            mesh.with_extension("").display()
        )));
    }
    Ok(())
}

/// `extract --preview`: draws the written `mesh` (and `edges`, the graph just
/// written with `--edges`) with the default view and size.
pub fn preview(
    mesh: &Path,
    edges: Option<&SharpGraph>,
    out: &Path,
    temp_dir: Option<PathBuf>,
    quiet: bool,
) -> Result<()> {
    let opts = RenderOptions {
        temp_dir,
        ..RenderOptions::default()
    };
    let source = edges.map_or(EdgeSource::None, EdgeSource::Graph);
    let stats = render_to_png(mesh, source, &opts, out)?;
    if !quiet {
        summary(out, &stats);
    }
    Ok(())
}

fn summary(out: &Path, s: &RenderStats) {
    let edges = if s.edges > 0 {
        format!(", {} sharp edges ({} visible)", s.edges, s.visible_edges)
    } else {
        String::new()
    };
    let back = if s.back_face_share > 0.0 {
        format!(
            "; {:.1} % of the visible surface are back faces (blue: holes or inverted parts)",
            100.0 * s.back_face_share
        )
    } else {
        String::new()
    };
    if s.triangles == 0 {
        eprintln!(
            "crease render: the mesh has no triangles: wrote an empty picture to {}",
            out.display()
        );
        return;
    }
    eprintln!(
        "crease render: {} triangles{edges}, covering {:.0} % of the picture{back} -> {}",
        s.triangles,
        100.0 * s.coverage,
        out.display()
    );
}
