//! Slice generation: every voxel equals the analytic density (so the row culling
//! skips nothing it should not), noise is deterministic and independent of the
//! thread count, the slice stream ends cleanly, and volumes round-trip through files.

use crease::synth::{Shape, SynthSpec, SynthVolume};
use crease::volume::{Dtype, Endian, RawLayout, SliceSource, VolumeWriter, WriteSpec};

fn spec(shape: Shape) -> SynthSpec {
    SynthSpec {
        shape,
        dims: [30, 27, 25],
        spacing: [1.0, 1.1, 1.3],
        rotate_deg: [23.0, 41.0, -67.0],
        blur: 0.9,
        dtype: Dtype::F32,
        threads: 2,
        ..Default::default()
    }
}

fn all_slices(vol: &mut SynthVolume) -> Vec<Vec<f32>> {
    let [nx, ny, nz] = vol.grid().dims;
    (0..nz)
        .map(|_| {
            let mut s = vec![0.0; nx * ny];
            vol.next_slice(&mut s).unwrap();
            s
        })
        .collect()
}

#[test]
fn every_voxel_equals_the_density_at_its_grid_point() {
    for shape in Shape::ALL {
        let s = spec(shape);
        let mut vol = SynthVolume::new(&s).unwrap();
        let g = *vol.grid();
        let slices = all_slices(&mut vol);
        let (mut inside, mut shell) = (0, 0);
        for (k, sl) in slices.iter().enumerate() {
            for j in 0..g.dims[1] {
                for i in 0..g.dims[0] {
                    let p = g.world([i as f64, j as f64, k as f64]);
                    let expect = vol.density(p);
                    let got = sl[j * g.dims[0] + i] as f64;
                    assert!(
                        (got - expect).abs() < 1e-6,
                        "{shape} ({i},{j},{k}): {got} vs {expect}"
                    );
                    // 0.9: the drilled plate at this size is 3.3 voxels thick,
                    // so nothing in it is 2.3 σ from both faces (F > 0.99).
                    if expect > 0.9 {
                        inside += 1;
                    } else if expect > 1e-6 {
                        shell += 1;
                    }
                }
            }
        }
        // The shape is really there, with a blurred shell around it.
        assert!(
            inside > 10 && shell > 100,
            "{shape}: {inside} inside, {shell} in the shell"
        );
    }
}

#[test]
fn slices_are_identical_with_1_and_3_threads_and_noise_is_deterministic() {
    let base = SynthSpec {
        noise: 500.0,
        seed: 42,
        dtype: Dtype::U16,
        ..spec(Shape::Block)
    };
    let one = all_slices(
        &mut SynthVolume::new(&SynthSpec {
            threads: 1,
            ..base.clone()
        })
        .unwrap(),
    );
    let three = all_slices(
        &mut SynthVolume::new(&SynthSpec {
            threads: 3,
            ..base.clone()
        })
        .unwrap(),
    );
    assert_eq!(one, three);
    // Random access gives the same slice as streaming.
    let vol = SynthVolume::new(&base).unwrap();
    let mut s = vec![0.0; 30 * 27];
    vol.fill_slice(7, &mut s).unwrap();
    assert_eq!(s, one[7]);
    // Another seed changes the noise, not the noiseless density; noise stays in ±A.
    let other = all_slices(
        &mut SynthVolume::new(&SynthSpec {
            seed: 43,
            ..base.clone()
        })
        .unwrap(),
    );
    assert_ne!(one, other);
    let clean = SynthVolume::new(&SynthSpec {
        noise: 0.0,
        ..base.clone()
    })
    .unwrap();
    let g = *clean.grid();
    let mut sum = 0.0;
    let mut n = 0.0;
    for (k, sl) in one.iter().enumerate() {
        for (idx, &v) in sl.iter().enumerate() {
            let (i, j) = (idx % g.dims[0], idx / g.dims[0]);
            let d = clean.density(g.world([i as f64, j as f64, k as f64]));
            let e = v as f64 - d;
            assert!(e.abs() <= 500.5 + 1e-9, "noise {e} out of range");
            assert_eq!(v, v.round(), "integer dtype must be rounded");
            sum += e;
            n += 1.0;
        }
    }
    assert!((sum / n).abs() < 10.0, "noise mean {}", sum / n);
}

#[test]
fn slice_stream_ends_with_an_error_not_a_panic() {
    let mut vol = SynthVolume::new(&SynthSpec {
        dims: [4, 4, 2],
        ..Default::default()
    })
    .unwrap();
    let mut s = vec![0.0; 16];
    vol.next_slice(&mut s).unwrap();
    vol.next_slice(&mut s).unwrap();
    assert!(vol.next_slice(&mut s).is_err());
    let mut short = vec![0.0; 3];
    assert!(vol.fill_slice(0, &mut short).is_err());
    assert!(SynthVolume::new(&SynthSpec {
        dims: [1, 4, 4],
        ..Default::default()
    })
    .is_err());
    let info = vol.info();
    assert_eq!(info.grid.dims, [4, 4, 2]);
    assert_eq!(info.dtype, Dtype::U16);
    assert_eq!(info.components, 1);
}

#[test]
fn default_shapes_sit_inside_the_grid_in_any_rotation() {
    for shape in Shape::ALL {
        let s = SynthSpec {
            shape,
            dims: [64, 64, 64],
            rotate_deg: [45.0, 35.26, 30.0],
            ..Default::default()
        };
        let t = crease::synth::ground_truth(&s);
        for p in t
            .corners
            .iter()
            .map(|c| c.position)
            .chain(t.sharp_edges.iter().flat_map(|e| e.polyline.clone()))
        {
            assert!(p.iter().all(|&v| v > 2.5 && v < 60.5), "{shape}: {p:?}");
        }
    }
}

#[test]
fn written_volume_reads_back_identically() {
    let dir = tempfile::tempdir().unwrap();
    let s = SynthSpec {
        dtype: Dtype::I16,
        noise: 100.0,
        ..spec(Shape::Cylinder)
    };
    let mut vol = SynthVolume::new(&s).unwrap();
    let slices = all_slices(&mut SynthVolume::new(&s).unwrap());
    let path = dir.path().join("c.nhdr");
    let path = path.to_str().unwrap();
    let ws = WriteSpec {
        grid: s.grid(),
        dtype: s.dtype,
        endian: Endian::Big,
        components: 1,
        compression: crease::volume::Compression::Zstd,
    };
    let mut w = VolumeWriter::create(path, ws).unwrap();
    let mut buf = vec![0.0; 30 * 27];
    for _ in 0..25 {
        vol.next_slice(&mut buf).unwrap();
        w.write_slice(&buf).unwrap();
    }
    w.finish().unwrap();
    let mut r = crease::volume::open(path, &RawLayout::default()).unwrap();
    assert_eq!(r.info().grid.dims, [30, 27, 25]);
    assert_eq!(r.info().grid.spacing, [1.0, 1.1, 1.3]);
    for sl in &slices {
        r.next_slice(&mut buf).unwrap();
        assert_eq!(&buf, sl);
    }
}

/// Synthesis time of rotated blocks (run with `--ignored --nocapture`, release).
#[test]
#[ignore]
fn timing_rotated_block() {
    for n in [256usize, 512] {
        let s = SynthSpec {
            shape: Shape::Block,
            dims: [n; 3],
            rotate_deg: [20.0, 30.0, 40.0],
            noise: 200.0,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let vol = SynthVolume::new(&s).unwrap();
        let mut buf = vec![0.0; n * n];
        let mut sum = 0.0f64;
        for k in 0..n {
            vol.fill_slice(k, &mut buf).unwrap();
            sum += buf[n * n / 2] as f64;
        }
        eprintln!(
            "{n}³ rotated block: {:.2} s (checksum {sum})",
            t.elapsed().as_secs_f64()
        );
    }
}
