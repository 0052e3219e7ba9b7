//! Command-line definitions (clap derive) and dispatch. Each subcommand lives in
//! its own file and only parses, wires library calls and prints.

mod close;
mod compare;
mod demo;
mod deviation;
mod edges;
mod extract;
mod follow;
mod gradients;
mod info;
mod mesh_info;
mod render;
mod shell;
mod steps;
mod synth;

use crate::mesh::sharp_edges::{SharpEdgeParams, VoxelFrame, DEFAULT_SHARP_ANGLE_DEG};
use crate::score::Truth;
use crate::volume::{Dtype, Endian, RawLayout};
use crate::{Error, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Isosurfaces with sharp edges and corners from CT scans.
#[derive(Parser, Debug)]
#[command(name = "crease", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Write a CT-like test volume with known sharp geometry (and its ground truth).
    Synth(synth::SynthArgs),
    /// Print a volume's header, value range, histogram and ISO50 isovalue (or a mesh's
    /// counts, bounding box, sharp classes and whether it is closed and manifold).
    Info(info::InfoArgs),
    /// Compute RELIABLEGRAD gradients at every vertex once, for reuse by extract.
    Gradients(gradients::GradientsArgs),
    /// Extract an isosurface mesh whose sharp edges and corners are mesh edges and vertices.
    Extract(Box<extract::ExtractArgs>),
    /// Find the sharp mesh edges of a PLY mesh (SELECTIVEFINDSHARP) and count their degrees.
    Edges(edges::EdgesArgs),
    /// Fix a run's parameters and cut the volume into slab parts, for `slab`,
    /// `select` and `stitch` on many machines (takes every option of extract).
    Plan(Box<steps::PlanArgs>),
    /// Pass 1 of one slab part of a plan (one task of a job array).
    Slab(steps::SlabArgs),
    /// The global selection of sharp vertices over every slab part of a plan.
    Select(steps::StepArgs),
    /// Write the mesh of a plan's parts and selection: the bytes `extract` writes.
    Stitch(steps::StitchArgs),
    /// Run the whole job on a built-in sample (a rotated stepped block).
    Demo(demo::DemoArgs),
    /// The paper's Table 5 on one input: central/reliable gradients × dc/mergesharp, plus mc.
    Compare(compare::CompareArgs),
    /// Draw a PLY mesh and its sharp edges (red) to a PNG, headless (no GPU, no display).
    Render(render::RenderArgs),
    /// Nominal/actual comparison: signed distance from each scan vertex to a CAD
    /// mesh (optionally after a best-fit alignment), statistics, a coloured mesh.
    Deviation(Box<deviation::DeviationArgs>),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(shell::CompletionsArgs),
    /// Print the roff man page, or write one page per subcommand with --out DIR.
    Man(shell::ManArgs),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth(a) => synth::run(a),
        Command::Info(a) => info::run(a),
        Command::Gradients(a) => gradients::run(a),
        Command::Extract(a) => extract::run(*a),
        Command::Edges(a) => edges::run(a),
        Command::Plan(a) => steps::plan(*a),
        Command::Slab(a) => steps::slab(a),
        Command::Select(a) => steps::select(a),
        Command::Stitch(a) => steps::stitch(a),
        Command::Demo(a) => demo::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Render(a) => render::run(a),
        Command::Deviation(a) => deviation::run(*a),
        Command::Completions(a) => shell::completions(a),
        Command::Man(a) => shell::man(a),
    }
}

/// An input volume and the raw-layout flags for inputs without a header.
#[derive(Args, Debug, Clone)]
pub struct InputArgs {
    /// Input volume: .nrrd, .nhdr, .mhd, .mha, .vgi, .tif/.tiff (multi-page), a directory or
    /// glob (scan/slice_*.tif) of TIFF slices or of DICOM files (one series; .dcm), a Zarr
    /// v2/v3 array directory (or a one-array group, or an OME-Zarr image), a raw file,
    /// *.raw.zst, or - for stdin.
    pub input: String,
    /// Grid size X,Y,Z (raw input and stdin).
    #[arg(long, value_parser = parse_dims)]
    pub dims: Option<[usize; 3]>,
    /// Sample type (raw input and stdin).
    #[arg(long, value_parser = parse_dtype)]
    pub dtype: Option<Dtype>,
    /// Byte order of raw input [default: little].
    #[arg(long, value_parser = parse_endian)]
    pub endian: Option<Endian>,
    /// Voxel spacing SX,SY,SZ; overrides the header's.
    #[arg(long, value_parser = parse_spacing)]
    pub spacing: Option<[f64; 3]>,
    /// Bytes to skip before the first sample (raw input).
    #[arg(long)]
    pub header_bytes: Option<u64>,
    /// Series Instance UID of the DICOM series to read, when a folder holds several
    /// (`crease info FOLDER` lists them).
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
}

impl InputArgs {
    /// The raw-layout flags as the volume readers take them.
    pub fn layout(&self) -> RawLayout {
        RawLayout {
            dims: self.dims,
            dtype: self.dtype,
            endian: self.endian,
            spacing: self.spacing,
            header_bytes: self.header_bytes,
            series: self.series.clone(),
        }
    }

    /// Opens the input as a stream of z-slices.
    pub fn open(&self) -> Result<Box<dyn crate::volume::SliceSource>> {
        crate::volume::open(&self.input, &self.layout())
    }
}

fn parse_list<T: std::str::FromStr, const N: usize>(
    s: &str,
    what: &str,
) -> std::result::Result<[T; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated {what}, got {s:?}"));
    }
    let mut out = Vec::with_capacity(N);
    for p in parts {
        out.push(
            p.parse::<T>()
                .map_err(|_| format!("{p:?} is not a valid {what}"))?,
        );
    }
    out.try_into()
        .map_err(|_| "internal: wrong length".to_string())
}

/// Parses `X,Y,Z` grid dims (each at least 1; the readers enforce ≥ 2).
pub fn parse_dims(s: &str) -> std::result::Result<[usize; 3], String> {
    parse_list::<usize, 3>(s, "sizes")
}

/// Parses `SX,SY,SZ` spacings, each finite and positive.
pub fn parse_spacing(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = parse_list::<f64, 3>(s, "spacings")?;
    if v.iter().any(|x| !x.is_finite() || *x <= 0.0) {
        return Err(format!("spacings must be finite and positive, got {s:?}"));
    }
    Ok(v)
}

/// Parses three comma-separated numbers (rotations, centres, sizes).
pub fn parse_vec3(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = parse_list::<f64, 3>(s, "numbers")?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("numbers must be finite, got {s:?}"));
    }
    Ok(v)
}

/// Parses a dtype name (`u8`, `i8`, `u16`, `i16`, `u32`, `i32`, `f32`, `f64`).
pub fn parse_dtype(s: &str) -> std::result::Result<Dtype, String> {
    Dtype::from_name(s).ok_or_else(|| {
        format!("unknown dtype {s:?}: expected one of u8 i8 u16 i16 u32 i32 f32 f64")
    })
}

/// Parses `little` or `big`.
pub fn parse_endian(s: &str) -> std::result::Result<Endian, String> {
    match s {
        "little" | "le" => Ok(Endian::Little),
        "big" | "be" => Ok(Endian::Big),
        _ => Err(format!("unknown byte order {s:?}: expected little or big")),
    }
}

/// A byte size: a number with an optional unit K, M, G or T (powers of 1024;
/// `B`, `iB` suffixes and lower case accepted), e.g. `300M`, `1.5G`, `1000000`.
pub fn parse_size(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let lower = t.to_ascii_lowercase();
    let body = lower
        .strip_suffix("ib")
        .or_else(|| lower.strip_suffix('b'))
        .unwrap_or(&lower);
    let (num, mult) = match body.chars().last() {
        Some('k') => (&body[..body.len() - 1], 1u64 << 10),
        Some('m') => (&body[..body.len() - 1], 1 << 20),
        Some('g') => (&body[..body.len() - 1], 1 << 30),
        Some('t') => (&body[..body.len() - 1], 1 << 40),
        _ => (body, 1),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("expected a size such as 300M or 2G, got {t:?}"))?;
    let bytes = v * mult as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!(
            "expected a positive size such as 300M or 2G, got {t:?}"
        ));
    }
    Ok(bytes as u64)
}

/// A usage error (exit code 2).
pub fn usage(msg: impl Into<String>) -> Error {
    Error::Usage(msg.into())
}

/// How gradients are computed: `--gradient` and the RELIABLEGRAD parameters of
/// the paper's Section 8 (all defaults are the paper's).
#[derive(Args, Debug, Clone)]
pub struct GradArgs {
    /// reliable = RELIABLEGRAD (AngleTest + ScalarTest); central = plain central differences.
    #[arg(long, value_enum, default_value = "reliable")]
    pub gradient: GradientArg,
    /// Gradients with magnitude (data units per voxel edge) at or below this are zero.
    #[arg(long, default_value_t = 0.001)]
    pub mag_threshold: f64,
    /// AngleTest: two gradients agree within this angle (degrees).
    #[arg(long, default_value_t = 20.0)]
    pub agree_angle: f64,
    /// AngleTest: at least this many of the 6 neighbours must agree.
    #[arg(long, default_value_t = 4)]
    pub min_agree: usize,
    /// ScalarTest: test subgrid vertices within this distance (voxels) of the plane π_v.
    #[arg(long, default_value_t = 0.5)]
    pub plane_dist: f64,
    /// ScalarTest: fail if a vertex is farther than this (voxels) from its predicted plane.
    #[arg(long, default_value_t = 0.4)]
    pub predict_dist: f64,
    /// ScalarTest subgrid edge in vertices (odd): 5 = 5×5×5.
    #[arg(long, default_value_t = 5)]
    pub grad_subgrid: usize,
    /// ScalarTest window on anisotropic grids: world = about the same world
    /// extent on every axis, distances in units of the smallest spacing; index =
    /// the paper's grad-subgrid³ vertices, τ-space distances. Same on isotropic grids.
    #[arg(long, value_enum, default_value = "world")]
    pub scalar_window: ScalarWindowArg,
    /// ScalarTest's window cut to a ball of this radius (smallest spacings): 2.5
    /// keeps gradients on faces narrower than the box (steps, chamfers, rims); 0 =
    /// the whole box (the paper): less spurious length on the walls of drilled holes
    /// of a few voxels' radius, but less of their rims found (with
    /// --max-curvature-share 0; docs/fidelity.md item 13).
    #[arg(long, default_value_t = crate::grad::GradParams::default().scalar_ball)]
    pub scalar_ball: f64,
    /// Directions of reliable gradients: erf = fitted to a blurred step through
    /// the 19 samples within √2 spacings (exact where coarse slices make central
    /// differences lean toward the axes; the central difference stands where the
    /// fit does not hold); central = the central difference's (the paper).
    #[arg(long, value_enum, default_value = "erf")]
    pub gradient_direction: GradientDirectionArg,
}

/// `--gradient-direction` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum GradientDirectionArg {
    /// Fitted to the blurred-step model (default).
    Erf,
    /// The central difference's, as in the paper.
    Central,
}

/// `--scalar-window` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScalarWindowArg {
    /// About the same world extent on every axis (default).
    World,
    /// The paper's window in index units.
    Index,
}

/// `--gradient` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum GradientArg {
    /// RELIABLEGRAD.
    Reliable,
    /// Plain central differences (the paper's baseline).
    Central,
}

impl GradArgs {
    /// The parameters as the library takes them, validated.
    pub fn params(&self) -> Result<crate::grad::GradParams> {
        let p = crate::grad::GradParams {
            mag_threshold: self.mag_threshold,
            agree_angle_deg: self.agree_angle,
            min_agree: self.min_agree,
            plane_dist: self.plane_dist,
            predict_dist: self.predict_dist,
            subgrid: self.grad_subgrid,
            mode: match self.gradient {
                GradientArg::Reliable => crate::grad::GradientMode::Reliable,
                GradientArg::Central => crate::grad::GradientMode::Central,
            },
            world_window: self.scalar_window == ScalarWindowArg::World,
            scalar_ball: self.scalar_ball,
            erf_fit: self.gradient_direction == GradientDirectionArg::Erf,
        };
        p.validate()?;
        Ok(p)
    }
}

/// The FINDSHARP / SELECTIVEFINDSHARP options (paper Section 7) that `crease edges`
/// and `crease extract` share. The help texts are those of `crease edges`;
/// `crease extract` words them for its own context with `mut_arg`.
#[derive(Args, Debug, Clone)]
pub struct SharpEdgeArgs {
    /// Mesh edges with a dihedral angle below this (degrees; 180 = flat, 90 = a
    /// right-angle edge) are sharp.
    #[arg(long, default_value_t = DEFAULT_SHARP_ANGLE_DEG)]
    pub sharp_angle: f64,
    /// FINDSHARP: do not require both endpoints to be flagged sharp.
    #[arg(long)]
    pub no_selective: bool,
    /// Ground truth: a `crease synth --truth` .json, or a mesh (.obj, .ply, .stl;
    /// sharp edges = its edges with a dihedral angle below 140°). Degree error,
    /// matched corners, covered and spurious sharp-edge length, surface distance
    /// and folded triangles.
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

impl SharpEdgeArgs {
    /// The parameters as the library takes them (not yet validated), with the
    /// default memory budget. SELECTIVEFINDSHARP unless `--no-selective` or the
    /// mesh has no sharp flags (`has_sharp` false).
    pub fn params(&self, has_sharp: bool, temp_dir: Option<PathBuf>) -> SharpEdgeParams {
        SharpEdgeParams {
            sharp_angle_deg: self.sharp_angle,
            selective: !self.no_selective && has_sharp,
            temp_dir,
            ..SharpEdgeParams::default()
        }
    }

    /// The `--truth` ground truth, read now (`None` without the flag). A mesh
    /// truth is measured on `frame` (the volume's grid); without one the error
    /// says `how` to give the voxel size.
    pub fn read_truth(&self, frame: Option<VoxelFrame>, how: &str) -> Result<Option<Truth>> {
        self.truth
            .as_ref()
            .map(|p| Truth::read(p, frame, how))
            .transpose()
    }
}

/// Threads, progress display and quiet mode.
#[derive(Args, Debug, Clone)]
pub struct ProgressArgs {
    /// Worker threads [default: all cores]. The output is identical for any value.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Progress on stderr: auto (a bar when stderr is a terminal), json (one line per update), none.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: ProgressArg,
    /// No progress and no summary on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `--progress` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ProgressArg {
    /// A bar when stderr is a terminal.
    Auto,
    /// One JSON object per line.
    Json,
    /// Nothing.
    None,
}

impl ProgressArgs {
    /// The thread count to use.
    pub fn threads(&self) -> usize {
        self.threads
            .filter(|&t| t > 0)
            .unwrap_or_else(crate::pipeline::default_threads)
    }

    /// The progress mode to use.
    pub fn mode(&self) -> crate::progress::ProgressMode {
        use crate::progress::ProgressMode;
        if self.quiet {
            return ProgressMode::Quiet;
        }
        match self.progress {
            ProgressArg::Auto => ProgressMode::Auto,
            ProgressArg::Json => ProgressMode::Json,
            ProgressArg::None => ProgressMode::Quiet,
        }
    }
}
