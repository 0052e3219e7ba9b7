//! `crease gradients` through the binary (issue 3): flat memory on a
//! 512×512×1024 stdin stream, the NRRD it writes (3 components, zeros exactly
//! where the report says RELIABLEGRAD rejected, the same values as the
//! library), `--compress` (a `.raw.zst` data file with the same values) and
//! `--gradient central` (the baseline keeps more gradients).

mod common;

use crease::grad::{GradParams, GradStats, GradientStage};
use crease::volume::{open, RawLayout, SliceWindow};
use std::path::Path;
use std::process::Stdio;

/// Peak RSS the gradients process may reach on the 512×512×1024 stream (512 MB
/// in, 3 GB of gradients out): measured 34.3 MB with 2 threads (max of 3 runs),
/// 36.3 MB with 16 threads.
const RSS_LIMIT_BYTES: u64 = 70_000_000;

#[test]
fn gradients_of_a_512x512x1024_stdin_stream_stay_below_70_mb() {
    let dims = "512,512,1024";
    let mut synth = common::crease()
        .args(["synth", "box", "--dims", dims, "--blur", "0.8", "-o", "-"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("crease synth starts");
    let pipe = synth.stdout.take().expect("synth stdout");
    let mut grad = common::crease()
        .args(["gradients", "-", "--dims", dims, "--dtype", "u16"])
        .args(["-o", "-", "--quiet"])
        .stdin(pipe)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("crease gradients starts");
    let started = std::time::Instant::now();
    let measured = common::wait_measured(&mut grad);
    let synth_status = synth.wait().expect("synth exits");
    eprintln!(
        "gradients 512×512×1024 from stdin: {:.1} s, peak RSS {:.1} MB",
        started.elapsed().as_secs_f64(),
        measured.max_rss_bytes as f64 / 1e6
    );
    assert!(synth_status.success(), "synth failed: {synth_status}");
    assert_eq!(measured.code, 0, "gradients failed");
    assert!(
        measured.max_rss_bytes < RSS_LIMIT_BYTES,
        "peak RSS {} bytes ≥ 70 MB",
        measured.max_rss_bytes
    );
}

/// Every gradient of a volume file, 3 floats per vertex, and its layout.
struct GradFile {
    dims: [usize; 3],
    spacing: [f64; 3],
    components: usize,
    values: Vec<f32>,
}

fn read_volume(path: &Path) -> GradFile {
    let mut src = open(path.to_str().unwrap(), &RawLayout::default()).expect("readable volume");
    let info = src.info().clone();
    let per_slice = info.grid.slice_len() * info.components;
    let mut values = vec![0f32; per_slice * info.grid.dims[2]];
    for slice in values.chunks_exact_mut(per_slice) {
        src.next_slice(slice).expect("slice");
    }
    GradFile {
        dims: info.grid.dims,
        spacing: info.grid.spacing,
        components: info.components,
        values,
    }
}

/// Vertices whose gradient is exactly (0, 0, 0).
fn zero_vectors(values: &[f32]) -> u64 {
    values
        .chunks_exact(3)
        .filter(|v| v.iter().all(|&x| x == 0.0))
        .count() as u64
}

/// `crease gradients INPUT -o OUT --report R` with `extra` flags; returns the
/// report's `gradients` counts.
fn gradients(input: &Path, out: &Path, report: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "gradients",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let o = common::run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(report).expect("report written");
    let value: serde_json::Value = serde_json::from_str(&text).expect("report is JSON");
    value["gradients"].clone()
}

fn count(v: &serde_json::Value, field: &str) -> u64 {
    v[field]
        .as_u64()
        .unwrap_or_else(|| panic!("report lacks {field}: {v}"))
}

/// The library's RELIABLEGRAD over the same input, all slices, flattened.
fn library_gradients(input: &Path) -> (Vec<f32>, GradStats) {
    let mut src = open(input.to_str().unwrap(), &RawLayout::default()).expect("input");
    let grid = src.info().grid;
    let params = GradParams::default();
    let (n, nz) = (grid.slice_len(), grid.dims[2]);
    let mut stage = GradientStage::new(grid, params, 1).expect("stage");
    let mut window = SliceWindow::<f32>::new(n, params.window_capacity(), nz);
    let mut out = vec![[0f32; 3]; n];
    let (mut all, mut stats) = (Vec::with_capacity(3 * n * nz), GradStats::default());
    for z in 0..nz {
        window
            .fill_to(*stage.needed_slices(z).end(), src.as_mut())
            .expect("slices");
        stage
            .compute_slice(&window, z, None, &mut out, &mut stats)
            .expect("gradient slice");
        all.extend(out.iter().flatten());
    }
    (all, stats)
}

#[test]
fn gradients_file_holds_zeros_exactly_where_rejected_and_compresses_losslessly() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    let (nx, ny, nz) = (40usize, 36usize, 30usize);
    let o = common::run(&[
        "synth",
        "box",
        "--dims",
        &format!("{nx},{ny},{nz}"),
        "--spacing",
        "1,1,1.5",
        "--rotate",
        "30,20,10",
        "--noise",
        "100",
        "-o",
        p("in.nhdr").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // Plain NRRD: 3 components, the input's grid, zeros = computed − reliable.
    let counts = gradients(&p("in.nhdr"), &p("g.nhdr"), &p("g.json"), &[]);
    let plain = read_volume(&p("g.nhdr"));
    assert_eq!(plain.components, 3);
    assert_eq!(plain.dims, [nx, ny, nz]);
    assert_eq!(plain.spacing, [1.0, 1.0, 1.5]);
    let (computed, reliable) = (count(&counts, "computed"), count(&counts, "reliable"));
    assert_eq!(computed, (nx * ny * nz) as u64);
    let rejected = count(&counts, "zero_magnitude")
        + count(&counts, "failed_angle_test")
        + count(&counts, "failed_scalar_test");
    assert_eq!(reliable + rejected, computed);
    assert!(reliable > 0 && rejected > 0, "{counts}");
    assert_eq!(zero_vectors(&plain.values), computed - reliable);
    // The same values, bit for bit, as the library computes from the file.
    let (lib, lib_stats) = library_gradients(&p("in.nhdr"));
    assert_eq!(lib_stats.reliable, reliable);
    assert!(plain
        .values
        .iter()
        .map(|v| v.to_bits())
        .eq(lib.iter().map(|v| v.to_bits())));

    // --compress: a .raw.zst data file that reads back to the same values.
    gradients(&p("in.nhdr"), &p("z.nhdr"), &p("z.json"), &["--compress"]);
    let header = std::fs::read_to_string(p("z.nhdr")).unwrap();
    assert!(header.contains("data file: z.raw.zst"), "{header}");
    assert!(p("z.raw.zst").exists() && !p("z.raw").exists());
    let zstd_magic = [0x28, 0xb5, 0x2f, 0xfd];
    assert_eq!(std::fs::read(p("z.raw.zst")).unwrap()[..4], zstd_magic);
    let packed = read_volume(&p("z.nhdr"));
    assert_eq!(packed.components, 3);
    assert!(packed
        .values
        .iter()
        .map(|v| v.to_bits())
        .eq(plain.values.iter().map(|v| v.to_bits())));

    // --gradient central: the baseline keeps more gradients than RELIABLEGRAD.
    let c = gradients(
        &p("in.nhdr"),
        &p("c.nhdr"),
        &p("c.json"),
        &["--gradient", "central"],
    );
    let central = read_volume(&p("c.nhdr"));
    let nonzero_central = computed - zero_vectors(&central.values);
    assert_eq!(nonzero_central, count(&c, "reliable"));
    assert!(
        nonzero_central > reliable,
        "central {nonzero_central} vs reliable {reliable}"
    );
    // With noise every vertex has a nonzero central difference.
    assert_eq!(nonzero_central, computed);
}
