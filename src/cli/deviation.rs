//! `crease deviation`: nominal/actual comparison of a scanned mesh with its CAD
//! model (see `crate::mesh::deviation`). The scan is streamed vertex by vertex
//! (twice with `--align`: a sample for the fit, then every vertex); the
//! nominal is read whole.

use crate::mesh::deviation::{align, AlignParams, Alignment, DeviationStats, Nominal, Rigid};
use crate::mesh::sharp_edges::MeshData;
use crate::mesh::PlyReader;
use crate::output::{check_destination, AtomicFile};
use crate::render::{check_png_path, legend, render_tinted, RenderOptions, View};
use crate::{Error, Result};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Most scan vertices the alignment fits (an even stride sample of the scan).
const ALIGN_SAMPLE: u64 = 50_000;
/// Bars in the report's histogram.
const HISTOGRAM_BARS: usize = 20;

/// Options of `crease deviation`.
#[derive(Args, Debug)]
pub struct DeviationArgs {
    /// The scanned ("actual") mesh: a .ply as `crease extract` writes it.
    pub scan: PathBuf,
    /// The nominal (CAD) mesh: .stl, .obj or .ply; a closed part, outward- or
    /// inward-facing.
    #[arg(long)]
    pub nominal: PathBuf,
    /// Best-fit the scan onto the nominal first (rigid, point-to-plane ICP);
    /// the deviations, the output mesh and the picture are then of the
    /// aligned scan.
    #[arg(long)]
    pub align: bool,
    /// Write the scan with its signed deviation per vertex (binary PLY, float
    /// vertex property `deviation`, world units; positive = outside the nominal).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Write the statistics (mean, RMS, extremes, 5th/50th/95th percentiles,
    /// histogram, the alignment) as JSON.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Draw the (aligned) scan coloured by deviation, with a legend, to this
    /// PNG (blue = inside the nominal, green = on it, red = outside).
    #[arg(long, value_name = "PNG")]
    pub render: Option<PathBuf>,
    /// Colour scale of --render: ±RANGE [default: the larger of |5th| and
    /// |95th| percentile].
    #[arg(long)]
    pub range: Option<f64>,
    /// Viewing direction of --render (as for `crease render`).
    #[arg(long, default_value = "iso", value_parser = View::parse, allow_hyphen_values = true)]
    pub view: View,
    /// No summary on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Runs `crease deviation`.
pub fn run(args: DeviationArgs) -> Result<()> {
    for p in [&args.output, &args.report].into_iter().flatten() {
        check_destination(p)?;
    }
    if let Some(p) = &args.render {
        check_png_path(p)?;
    }
    if let Some(r) = args.range {
        if !(r.is_finite() && r > 0.0) {
            return Err(crate::cli::usage(format!(
                "--range must be positive, got {r}"
            )));
        }
    }
    let mesh = MeshData::read(&args.nominal)?;
    let nominal = Nominal::new(&mesh)
        .map_err(|_| Error::input(&args.nominal, "the nominal mesh is degenerate (zero size)"))?;
    let alignment = if args.align {
        let sample = sample_scan(&args.scan)?;
        Some(align(&nominal, &sample, &AlignParams::default())?)
    } else {
        None
    };
    let motion = alignment.map(|a| a.transform).unwrap_or(Rigid::IDENTITY);
    let mut stats = DeviationStats::new(nominal.diagonal() * 1e-6);
    let mut out = match &args.output {
        Some(p) => Some(DeviationPly::create(p, &args.scan)?),
        None => None,
    };
    let mut ply = PlyReader::open(&args.scan)?;
    while let Some(v) = ply.next_vertex()? {
        let p = motion.apply(v.pos.map(f64::from));
        let (d, _) = nominal.signed_distance(p);
        stats.add(d);
        if let Some(o) = out.as_mut() {
            o.vertex(p, d)?;
        }
    }
    let Some(summary) = stats.summary(HISTOGRAM_BARS) else {
        return Err(Error::input(&args.scan, "the scan mesh has no vertices"));
    };
    if let Some(mut o) = out {
        while let Some(t) = ply.next_triangle()? {
            o.triangle(t)?;
        }
        o.file.commit()?;
    }
    if let Some(png) = &args.render {
        let range = args.range.unwrap_or_else(|| {
            let r = summary.p5.abs().max(summary.p95.abs());
            if r > 0.0 {
                r
            } else {
                summary.max_abs.max(f64::MIN_POSITIVE)
            }
        });
        let opts = RenderOptions {
            view: args.view,
            ..RenderOptions::default()
        };
        let mut tint = |pos: [f32; 3]| -> Result<([f32; 3], u8)> {
            let p = motion.apply(pos.map(f64::from));
            let (d, _) = nominal.signed_distance(p);
            Ok((p.map(|c| c as f32), legend::index_of(d, range)))
        };
        let (image, _) = render_tinted(&args.scan, &opts, &mut tint, range)?;
        image.write_png(png)?;
    }
    if let Some(p) = &args.report {
        let value = serde_json::json!({
            "scan": args.scan.display().to_string(),
            "nominal": args.nominal.display().to_string(),
            "nominal_triangles": mesh.triangles.len(),
            "nominal_reversed": nominal.reversed(),
            "units": "world units of the meshes",
            "sign": "positive = scan outside the nominal (material added), negative = inside",
            "alignment": alignment.map(alignment_json),
            "deviation": summary,
        });
        let mut f = AtomicFile::create(p)?;
        let text = serde_json::to_string_pretty(&value).map_err(|e| Error::Other(e.to_string()))?;
        f.write_all(text.as_bytes()).map_err(|e| Error::io(p, e))?;
        f.write_all(b"\n").map_err(|e| Error::io(p, e))?;
        f.commit()?;
    }
    if !args.quiet {
        if let Some(a) = &alignment {
            eprintln!(
                "crease: aligned in {} iterations: rotation {:.4}°, translation {:?}, sample RMS {:.6} -> {:.6}",
                a.iterations,
                a.transform.angle_deg(),
                a.transform.translation,
                a.rms_before,
                a.rms_after
            );
        }
        let s = &summary;
        eprintln!(
            "crease: {} vertices: mean {:.6}, RMS {:.6}, min {:.6}, max {:.6}, 5%..95% {:.6}..{:.6}",
            s.count, s.mean, s.rms, s.min, s.max, s.p5, s.p95
        );
    }
    Ok(())
}

fn alignment_json(a: Alignment) -> serde_json::Value {
    serde_json::json!({
        "matrix": a.transform.matrix(),
        "rotation_deg": a.transform.angle_deg(),
        "translation": a.transform.translation,
        "iterations": a.iterations,
        "sample_rms_before": a.rms_before,
        "sample_rms_after": a.rms_after,
    })
}

/// An even stride sample of at most [`ALIGN_SAMPLE`] scan vertices.
fn sample_scan(path: &Path) -> Result<Vec<[f64; 3]>> {
    let mut ply = PlyReader::open(path)?;
    let stride = ply.n_vertices().div_ceil(ALIGN_SAMPLE).max(1);
    let mut out = Vec::new();
    let mut i = 0u64;
    while let Some(v) = ply.next_vertex()? {
        if i.is_multiple_of(stride) {
            out.push(v.pos.map(f64::from));
        }
        i += 1;
    }
    Ok(out)
}

/// The output mesh: binary PLY, vertices with their deviation as they come,
/// then the scan's triangles (counted in a first pass over the faces, since
/// the header needs the count and faces with more than 3 corners are split).
struct DeviationPly {
    file: AtomicFile,
    path: PathBuf,
    n_vertices: u64,
}

impl DeviationPly {
    fn create(path: &Path, scan: &Path) -> Result<Self> {
        let mut count = PlyReader::open(scan)?;
        let n_vertices = count.n_vertices();
        while count.next_vertex()?.is_some() {}
        let mut n_tris = 0u64;
        while count.next_triangle()?.is_some() {
            n_tris += 1;
        }
        let mut file = AtomicFile::create(path)?;
        let header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment crease deviation: signed distance to the nominal, positive = outside\n\
             element vertex {n_vertices}\nproperty float x\nproperty float y\nproperty float z\n\
             property float deviation\nelement face {n_tris}\nproperty list uchar int vertex_indices\nend_header\n"
        );
        file.write_all(header.as_bytes())
            .map_err(|e| Error::io(path, e))?;
        Ok(DeviationPly {
            file,
            path: path.to_path_buf(),
            n_vertices,
        })
    }

    fn vertex(&mut self, p: [f64; 3], d: f64) -> Result<()> {
        let mut b = [0u8; 16];
        for (k, v) in [p[0], p[1], p[2], d].iter().enumerate() {
            b[4 * k..4 * k + 4].copy_from_slice(&(*v as f32).to_le_bytes());
        }
        self.file
            .write_all(&b)
            .map_err(|e| Error::io(&self.path, e))
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        if t.iter().any(|&i| u64::from(i) >= self.n_vertices) {
            return Err(Error::input(
                &self.path,
                format!(
                    "a triangle of the scan names vertex {t:?} beyond its {} vertices",
                    self.n_vertices
                ),
            ));
        }
        let mut b = [0u8; 13];
        b[0] = 3;
        for (k, i) in t.iter().enumerate() {
            b[1 + 4 * k..5 + 4 * k].copy_from_slice(&(*i as i32).to_le_bytes());
        }
        self.file
            .write_all(&b)
            .map_err(|e| Error::io(&self.path, e))
    }
}
