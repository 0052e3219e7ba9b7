//! `crease info`: header, value range, histogram and the ISO50 isovalue; mesh
//! files (by extension) go to `mesh_info`.

use super::InputArgs;
use crate::volume::dicom;
use crate::volume::stats::StatsSummary;
use crate::volume::VolumeInfo;
use crate::Result;
use clap::Args;
use serde_json::json;

/// Options of `crease info`.
#[derive(Args, Debug)]
#[command(mut_arg("input", |a| a.help(
    "Input volume (.nrrd, .nhdr, .mhd, .mha, .vgi, .tif/.tiff, a directory or quoted \
     glob of TIFF slices or DICOM files (several series: listed), .dcm, a Zarr array or group, raw, *.raw.zst, - for stdin) or mesh (.ply; .stl, .vtp, .off, \
     .obj are recognised but not read)"
)))]
pub struct InfoArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Streams the volume once and prints what it found.
pub fn run(args: InfoArgs) -> Result<()> {
    let path = std::path::Path::new(&args.input.input);
    if crate::mesh::info::is_mesh_path(path) {
        return super::mesh_info::run(path, args.json);
    }
    if list_dicom_series(&args)? {
        return Ok(());
    }
    let mut src = args.input.open()?;
    let info = src.info().clone();
    let stats = crate::volume::stats::scan(src.as_mut())?;
    let summary = stats.summary();
    if args.json {
        println!("{}", to_json(&info, &summary));
    } else {
        print_text(&info, &summary);
    }
    Ok(())
}

/// A DICOM folder or glob of several series and no `--series`: lists them
/// (what a DICOM browser shows first) and returns true.
fn list_dicom_series(args: &InfoArgs) -> Result<bool> {
    let path = &args.input.input;
    if args.input.series.is_some()
        || std::path::Path::new(path).is_file()
        || !dicom::is_dicom_input(path)
    {
        return Ok(false);
    }
    let series = dicom::list_series(path)?;
    if series.len() < 2 {
        return Ok(false);
    }
    if args.json {
        let list: Vec<_> = series
            .iter()
            .map(|s| {
                json!({"uid": s.uid, "number": s.number, "modality": s.modality,
                       "description": s.description, "files": s.files,
                       "columns": s.size[0], "rows": s.size[1]})
            })
            .collect();
        println!(
            "{}",
            json!({"path": path, "format": "DICOM", "series": list})
        );
    } else {
        println!("input     {path} (DICOM, {} series)", series.len());
        for s in &series {
            println!("series    {}", s.describe());
        }
        println!("choose one with --series UID for its dims, spacing, range and ISO50");
    }
    Ok(true)
}

fn to_json(info: &VolumeInfo, s: &StatsSummary) -> serde_json::Value {
    let g = &info.grid;
    json!({
        "path": info.path,
        "format": info.format,
        "dims": g.dims,
        "spacing": g.spacing,
        "origin": g.origin,
        "dtype": info.dtype.name(),
        "endian": info.endian.name(),
        "components": info.components,
        "voxels": g.len(),
        "bytes": g.len().saturating_mul((info.dtype.size() * info.components) as u64),
        "min": s.min,
        "max": s.max,
        "nan_count": s.nan_count,
        "iso50": s.iso50,
        "histogram": {
            "bins": s.histogram.len(),
            "min": s.min,
            "max": s.max,
            "counts": s.histogram,
            "background_peak": s.background,
            "material_peak": s.material,
        },
    })
}

fn print_text(info: &VolumeInfo, s: &StatsSummary) {
    let g = &info.grid;
    let bytes = g.len() as f64 * (info.dtype.size() * info.components) as f64;
    println!("input     {} ({})", info.path, info.format);
    println!(
        "dims      {} x {} x {}  ({} voxels)",
        g.dims[0],
        g.dims[1],
        g.dims[2],
        g.len()
    );
    println!(
        "spacing   {} x {} x {}   origin ({}, {}, {})",
        g.spacing[0], g.spacing[1], g.spacing[2], g.origin[0], g.origin[1], g.origin[2]
    );
    let comps = if info.components > 1 {
        format!(", {} components", info.components)
    } else {
        String::new()
    };
    println!(
        "dtype     {} ({} endian{comps})",
        info.dtype,
        info.endian.name()
    );
    println!("size      {:.1} MB", bytes / 1e6);
    match (s.min, s.max) {
        (Some(lo), Some(hi)) => println!("range     {lo} .. {hi}"),
        _ => println!("range     no finite samples"),
    }
    if s.nan_count > 0 {
        println!(
            "non-finite {} samples (treated as below any isovalue)",
            s.nan_count
        );
    }
    match (s.background, s.material, s.iso50) {
        (Some(b), Some(m), Some(iso)) => {
            println!(
                "peaks     background {:.4} ({:.1}% of voxels), material {:.4} ({:.1}%)",
                b.value,
                100.0 * b.fraction,
                m.value,
                100.0 * m.fraction
            );
            println!("iso50     {iso:.4}   (what extract and compare use without --iso)");
        }
        _ => println!("iso50     none: the histogram does not have two peaks; give --iso"),
    }
    if !s.histogram.is_empty() {
        println!("histogram {}", sparkline(&s.histogram));
    }
}

/// A one-line picture of the histogram (log counts, 64 columns).
fn sparkline(h: &[u64]) -> String {
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    let cols = 64;
    let per = h.len().div_ceil(cols);
    let sums: Vec<f64> = h
        .chunks(per)
        .map(|c| (c.iter().sum::<u64>() as f64 + 1.0).ln())
        .collect();
    let max = sums.iter().cloned().fold(0.0, f64::max).max(1e-9);
    sums.iter()
        .map(|&v| BARS[((v / max) * 7.0).round() as usize])
        .collect()
}
