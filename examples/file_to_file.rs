//! A volume file to a mesh file, with progress, as `crease extract` does it.
//!
//! ```sh
//! cargo run --release --example file_to_file -- SCAN.nhdr OUT.ply [ISOVALUE]
//! ```
//!
//! Any input format `crease extract` reads; the mesh format follows the
//! output's extension. Without an isovalue, ISO50 (one extra pass over the
//! file for its histogram). Memory stays flat in the number of slices.
//! Without arguments it writes a small synthetic scan first and meshes that.

use crease::{Extractor, Input, ProgressEvent};

fn main() -> crease::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let demo = args.len() < 2;
    let dir = std::env::temp_dir().join(format!("crease-example-{}", std::process::id()));
    let (input, output) = if demo {
        std::fs::create_dir_all(&dir).map_err(|e| crease::Error::io(&dir, e))?;
        demo_volume(&dir)?
    } else {
        (args[0].clone(), args[1].clone())
    };
    let mut extractor = Extractor::new().on_progress(|e: ProgressEvent| {
        if e.done == e.total {
            eprintln!("{}: {} of {} done", e.stage.name(), e.done, e.total);
        }
        true // false would stop the run
    });
    if let Some(iso) = args.get(2) {
        let iso = iso
            .parse()
            .map_err(|_| crease::Error::Usage(format!("not a number: {iso}")))?;
        extractor = extractor.iso(iso);
    }
    let run = extractor.to_file(Input::path(&input), &output)?;
    let m = &run.report.mesh;
    println!(
        "{input} -> {output}: isovalue {}{}, {} vertices ({} on edges, {} corners), {} triangles, {:.2} s",
        run.isovalue,
        if run.iso50 { " (ISO50)" } else { "" },
        m.vertices,
        m.sharp_edge_vertices,
        m.sharp_corner_vertices,
        m.triangles,
        run.report.timings_s.total
    );
    if demo {
        std::fs::remove_dir_all(&dir).map_err(|e| crease::Error::io(&dir, e))?;
    }
    Ok(())
}

/// Writes a rotated, blurred box (as `crease synth box` does) as NRRD;
/// returns (input, output).
fn demo_volume(dir: &std::path::Path) -> crease::Result<(String, String)> {
    use crease::volume::{Compression, Endian, VolumeWriter, WriteSpec};
    let spec = crease::synth::SynthSpec {
        dims: [48, 48, 48],
        rotate_deg: [20.0, 30.0, 0.0],
        ..crease::synth::SynthSpec::default()
    };
    let volume = crease::synth::SynthVolume::new(&spec)?;
    let path = dir.join("box.nrrd").display().to_string();
    let grid = *volume.grid();
    let mut writer = VolumeWriter::create(
        &path,
        WriteSpec {
            grid,
            dtype: spec.dtype,
            endian: Endian::Little,
            components: 1,
            compression: Compression::None,
        },
    )?;
    let mut slice = vec![0f32; grid.slice_len()];
    for k in 0..grid.dims[2] {
        volume.fill_slice(k, &mut slice)?;
        writer.write_slice(&slice)?;
    }
    writer.finish()?;
    let out = dir.join("box.ply").display().to_string();
    Ok((path, out))
}
