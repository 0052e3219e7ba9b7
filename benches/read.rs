//! Read throughput of the volume input paths (issue: foundation benchmark):
//! decodes every slice of the volumes named on the command line (or in
//! CREASE_BENCH_READ, space-separated) through `crease::volume::open` and prints
//! GB/s of samples on disk, median of 3 runs. `tools/bench_read.sh` makes the
//! 1 GiB test volumes and runs this.

use crease::volume::{open, RawLayout, SliceSource};
use std::time::Instant;

fn read_all(src: &mut dyn SliceSource) -> f64 {
    let info = src.info().clone();
    let mut buf = vec![0f32; info.grid.slice_len() * info.components];
    let mut acc = 0f32;
    for _ in 0..info.grid.dims[2] {
        src.next_slice(&mut buf).expect("readable volume");
        acc += buf[buf.len() / 2];
    }
    std::hint::black_box(acc);
    (info.grid.len() * (info.dtype.size() * info.components) as u64) as f64
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let specs: Vec<String> = if args.is_empty() {
        std::env::var("CREASE_BENCH_READ")
            .unwrap_or_default()
            .split_whitespace()
            .map(String::from)
            .collect()
    } else {
        args
    };
    if specs.is_empty() {
        eprintln!(
            "usage: cargo bench --bench read -- VOLUME[@DIMS@DTYPE] ...  (see tools/bench_read.sh)"
        );
        return;
    }
    for spec in specs {
        let mut parts = spec.split('@');
        let path = parts.next().unwrap_or_default().to_string();
        let mut layout = RawLayout::default();
        if let (Some(d), Some(t)) = (parts.next(), parts.next()) {
            let v: Vec<usize> = d.split(',').map(|x| x.parse().expect("dims")).collect();
            layout.dims = Some([v[0], v[1], v[2]]);
            layout.dtype = crease::volume::Dtype::from_name(t);
        }
        let mut times = Vec::new();
        let mut bytes = 0.0;
        for _ in 0..3 {
            let mut src = open(&path, &layout).expect("open volume");
            let t0 = Instant::now();
            bytes = read_all(src.as_mut());
            times.push(t0.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        let m = times[1];
        println!("{path:<40} {m:6.2} s {:6.2} GB/s", bytes / m / 1e9);
    }
}
