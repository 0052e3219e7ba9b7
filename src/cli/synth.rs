//! `crease synth SHAPE --dims X,Y,Z -o OUT`: writes a CT-like test volume with
//! known sharp geometry and, with `--truth`, its ground truth as JSON.
//!
//! The volume is generated slice by slice on worker threads while the main
//! thread encodes and writes the previous slices, so memory stays at a few slices
//! whatever the volume's size.

use super::{parse_dims, parse_dtype, parse_endian, parse_spacing, parse_vec3, usage};
use crate::output::AtomicFile;
use crate::synth::{ground_truth, Shape, SynthSpec, SynthVolume};
use crate::volume::{Compression, Dtype, Endian, VolumeWriter, WriteSpec};
use crate::{Error, Result};
use clap::Args;
use std::io::Write;
use std::time::Instant;

/// Options of `crease synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// The solid. Sharp: box, block (stepped calibration block), cylinder, flange,
    /// octahedron, prism (regular n-gon, --sides), rhombus (rhombic prism, --angle),
    /// tetrahedron, lblock (L-shaped, one concave edge), pocket (box with a milled
    /// pocket), drilled (plate with 4 through-holes, --hole-radius), counterbore
    /// (plate with a counterbored hole, --hole-radius), stack (3 stacked cylinders).
    /// Smooth controls (no corners, no edges): sphere, ellipsoid, torus, blob.
    #[arg(value_parser = parse_shape)]
    pub shape: Shape,
    /// Grid size X,Y,Z (each at least 2).
    #[arg(long, value_parser = parse_dims)]
    pub dims: [usize; 3],
    /// Voxel spacing SX,SY,SZ (world units).
    #[arg(long, value_parser = parse_spacing, default_value = "1,1,1")]
    pub spacing: [f64; 3],
    /// Rotation RX,RY,RZ in degrees about the fixed x, then y, then z axis.
    #[arg(long, value_parser = parse_vec3, default_value = "0,0,0", allow_hyphen_values = true)]
    pub rotate: [f64; 3],
    /// The shape's local bounding box A,B,C (world units) [default: 52% of the smallest extent].
    #[arg(long, value_parser = parse_vec3)]
    pub size: Option<[f64; 3]>,
    /// The shape's centre X,Y,Z (world units) [default: the volume's centre].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub center: Option<[f64; 3]>,
    /// Gaussian point spread σ in voxels (of the smallest spacing); 0 = none.
    #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
    pub blur: f64,
    /// Uniform noise amplitude A in data units (noise in [−A, A]).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub noise: f64,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sample type: u8 i8 u16 i16 u32 i32 f32 f64.
    #[arg(long, value_parser = parse_dtype, default_value = "u16")]
    pub dtype: Dtype,
    /// Byte order of the samples.
    #[arg(long, value_parser = parse_endian, default_value = "little")]
    pub endian: Endian,
    /// Background and material density BG,MAT [default: by dtype, u16 1000,30000].
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<[f64; 2]>,
    /// Compress the data: zstd (.nhdr + .raw.zst, or .raw.zst) or gzip (.nrrd/.nhdr).
    #[arg(long, value_parser = parse_compression)]
    pub compress: Option<Compression>,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// prism: number of sides, 3 to 64 (8 gives 135° side edges).
    #[arg(long, default_value_t = 6)]
    pub sides: usize,
    /// rhombus: the acute angle in degrees, 10 to 90.
    #[arg(long, default_value_t = 60.0)]
    pub angle: f64,
    /// drilled, counterbore: through-hole radius in voxels (of the smallest spacing);
    /// the counterbore's bore has twice this radius.
    #[arg(long, default_value_t = 3.0)]
    pub hole_radius: f64,
    /// Also write the ground truth (corners, sharp edges, expected degrees) as JSON.
    #[arg(long)]
    pub truth: Option<String>,
    /// Output volume: .nhdr, .nrrd, .mhd, .mha, .raw, .raw.zst, or - for raw samples on stdout.
    #[arg(short = 'o', long = "output")]
    pub output: String,
}

fn parse_shape(s: &str) -> std::result::Result<Shape, String> {
    Shape::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = Shape::ALL.iter().map(|x| x.name()).collect();
        format!("unknown shape {s:?}: expected one of {}", names.join(", "))
    })
}

fn parse_range(s: &str) -> std::result::Result<[f64; 2], String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    let nums: Vec<f64> = v.iter().filter_map(|p| p.parse::<f64>().ok()).collect();
    if v.len() != 2 || nums.len() != 2 || nums.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected BG,MAT (two finite numbers), got {s:?}"));
    }
    Ok([nums[0], nums[1]])
}

fn parse_compression(s: &str) -> std::result::Result<Compression, String> {
    match s {
        "zstd" => Ok(Compression::Zstd),
        "gzip" => Ok(Compression::Gzip),
        "none" => Ok(Compression::None),
        _ => Err(format!(
            "unknown compression {s:?}: expected zstd, gzip or none"
        )),
    }
}

impl SynthArgs {
    /// The library's spec for these options.
    fn spec(&self) -> SynthSpec {
        SynthSpec {
            shape: self.shape,
            dims: self.dims,
            spacing: self.spacing,
            origin: [0.0; 3],
            rotate_deg: self.rotate,
            size: self.size,
            center: self.center,
            blur: self.blur,
            noise: self.noise,
            seed: self.seed,
            dtype: self.dtype,
            range: self.range,
            threads: self.threads,
            sides: self.sides,
            angle_deg: self.angle,
            hole_radius: self.hole_radius,
        }
    }
}

/// Runs `crease synth`.
pub fn run(args: SynthArgs) -> Result<()> {
    let start = Instant::now();
    let spec = args.spec();
    let volume = SynthVolume::new(&spec)?;
    if args.truth.as_deref() == Some(args.output.as_str()) {
        return Err(usage("--truth and -o name the same file"));
    }
    let truth = ground_truth(&spec);
    // Open the truth file first, so a bad path fails before the long part.
    let mut truth_file = args.truth.as_ref().map(AtomicFile::create).transpose()?;
    let mut writer = VolumeWriter::create(
        &args.output,
        WriteSpec {
            grid: spec.grid(),
            dtype: spec.dtype,
            endian: args.endian,
            components: 1,
            compression: args.compress.unwrap_or_default(),
        },
    )?;
    stream(&volume, &mut writer)?;
    writer.finish()?;
    if let (Some(f), Some(path)) = (truth_file.as_mut(), args.truth.as_ref()) {
        f.write_all(truth.to_json().as_bytes())
            .and_then(|_| f.write_all(b"\n"))
            .map_err(|e| Error::io(path, e))?;
    }
    if let Some(f) = truth_file {
        f.commit()?;
    }
    eprintln!(
        "{}",
        summary(&args, &spec, &truth, start.elapsed().as_secs_f64())
    );
    Ok(())
}

/// Generates the slices on a producer thread and writes them here, in order,
/// through a bounded channel (two slices in flight, buffers recycled).
fn stream(volume: &SynthVolume, writer: &mut VolumeWriter) -> Result<()> {
    let [nx, ny, nz] = volume.grid().dims;
    let (tx, rx) = crossbeam_channel::bounded::<Vec<f32>>(2);
    let (back_tx, back_rx) = crossbeam_channel::bounded::<Vec<f32>>(4);
    std::thread::scope(|s| {
        let producer = s.spawn(move || -> Result<()> {
            for k in 0..nz {
                let mut buf = match back_rx.try_recv() {
                    Ok(b) => b,
                    Err(_) => slice_buffer(nx * ny)?,
                };
                volume.fill_slice(k, &mut buf)?;
                if tx.send(buf).is_err() {
                    break; // the writer stopped on an error; it reports it
                }
            }
            Ok(())
        });
        let mut written = Ok(());
        for buf in rx.iter() {
            written = writer.write_slice(&buf);
            if written.is_err() {
                break;
            }
            let _ = back_tx.try_send(buf);
        }
        drop(rx);
        let produced = producer
            .join()
            .unwrap_or_else(|_| Err(Error::Other("the slice generator thread panicked".into())));
        written.and(produced)
    })
}

/// A zeroed slice buffer, or an error (not an abort) if memory runs out.
fn slice_buffer(len: usize) -> Result<Vec<f32>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        Error::Other(format!(
            "cannot allocate a slice of {len} samples ({} MiB)",
            len.saturating_mul(4) >> 20
        ))
    })?;
    v.resize(len, 0.0);
    Ok(v)
}

/// The one-line report on stderr.
fn summary(
    args: &SynthArgs,
    spec: &SynthSpec,
    truth: &crate::synth::GroundTruth,
    secs: f64,
) -> String {
    let [nx, ny, nz] = spec.dims;
    let [bg, mat] = spec.range();
    let mut line = format!(
        "crease synth: {} {}×{}×{} {} (spacing {},{},{}; σ {} voxel = {} world; range {bg}..{mat}; noise ±{}) → {}: isovalue {}, {} corners, {} sharp edges, {:.2} s",
        spec.shape,
        nx,
        ny,
        nz,
        spec.dtype,
        spec.spacing[0],
        spec.spacing[1],
        spec.spacing[2],
        spec.blur,
        spec.sigma_world(),
        spec.noise,
        args.output,
        truth.isovalue,
        truth.corners.len(),
        truth.sharp_edges.len(),
        secs
    );
    let lower = args.output.to_ascii_lowercase();
    if args.output == "-" || lower.ends_with(".raw") || lower.ends_with(".raw.zst") {
        line += &format!(
            " (read back with --dims {nx},{ny},{nz} --dtype {} --endian {} --spacing {},{},{})",
            spec.dtype,
            args.endian.name(),
            spec.spacing[0],
            spec.spacing[1],
            spec.spacing[2]
        );
    }
    line
}
