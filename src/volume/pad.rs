//! `extract --close`: the volume padded with background, so that a surface
//! that leaves the volume is closed at its boundary.
//!
//! In: any [`SliceSource`] and a background value. Out: a source one sample
//! larger on every side — one background slice before the first and after
//! the last, one background column and row around each slice — whose origin
//! is one voxel lower on each axis, so every input sample keeps its world
//! position. The isosurface of the padded volume is the input's, plus caps
//! where it met the boundary; with a background below the isovalue the caps
//! close every part that touches the boundary (the cut face of a crop), and
//! the caps' rims are the sharp edges a machined cut would leave.
//!
//! The background ([`close_background`]) is the histogram's background peak
//! (the air value ISO50 starts from) when it lies below the isovalue: the
//! padded volume then steps from material to air as a real part boundary
//! would, and at ISO50 the cap lies about half a voxel outside the last
//! sample. Otherwise it is the data minimum, and when that is not below the
//! isovalue either, the isovalue minus the data range (minus 1). Streaming is
//! unchanged: one slice of the input at a time, copied into the larger slice.

use super::{Grid, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use crate::volume::stats::StatsSummary;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A source padded with one background sample on every side.
pub struct PadSource {
    inner: Box<dyn SliceSource>,
    info: VolumeInfo,
    background: f32,
    /// One input slice.
    buf: Vec<f32>,
    z: usize,
}

impl PadSource {
    /// Pads `inner` with `background` (every component of a padded sample).
    pub fn new(inner: Box<dyn SliceSource>, background: f32) -> Result<PadSource> {
        let mut info = inner.info().clone();
        let g = info.grid;
        let dims = g.dims.map(|n| n.saturating_add(2));
        let mut grid = Grid::new(dims, g.spacing);
        grid.origin = [0, 1, 2].map(|a| g.origin[a] - g.spacing[a]);
        grid.checked_len()
            .ok_or_else(|| Error::input(&info.path, "the padded volume overflows 64 bits"))?;
        info.grid = grid;
        info.format = format!("{}; padded with {background} for --close", info.format);
        let n = g.slice_len() * info.components;
        Ok(PadSource {
            inner,
            info,
            background,
            buf: vec![0.0; n],
            z: 0,
        })
    }
}

impl SliceSource for PadSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let [nx, ny, nz] = self.info.grid.dims;
        let c = self.info.components;
        if self.z >= nz || out.len() != nx * ny * c {
            return Err(Error::Other(format!(
                "{}: internal: padded slice {} of {nz} requested with a buffer of {} values",
                self.info.path,
                self.z,
                out.len()
            )));
        }
        out.fill(self.background);
        if self.z > 0 && self.z + 1 < nz {
            self.inner.next_slice(&mut self.buf)?;
            let row = (nx - 2) * c;
            for (y, src) in self.buf.chunks_exact(row).enumerate() {
                let start = ((y + 1) * nx + 1) * c;
                out[start..start + row].copy_from_slice(src);
            }
        }
        self.z += 1;
        Ok(())
    }
}

/// The background `--close` pads with, for isovalue `iso` and the input's
/// histogram summary (see the module docs): always below `iso`.
pub fn close_background(iso: f32, stats: &StatsSummary) -> f32 {
    let iso = iso as f64;
    if let Some(b) = stats.background.map(|p| p.value).filter(|&b| b < iso) {
        return b as f32;
    }
    match (stats.min, stats.max) {
        (Some(lo), _) if lo < iso => lo as f32,
        (Some(lo), Some(hi)) => (iso - (hi - lo) - 1.0) as f32,
        _ => (iso - 1.0) as f32,
    }
}

/// A pass-through source that counts the grid edges on the volume's six
/// faces whose ends lie on opposite sides of the isovalue: where the
/// surface leaves the volume (0 = the mesh is closed at the boundary).
/// NaN counts as below the isovalue, as everywhere.
pub(crate) struct BoundaryProbe {
    inner: Box<dyn SliceSource>,
    iso: f32,
    /// The previous slice (for the z edges on the side faces).
    prev: Vec<f32>,
    z: usize,
    count: Arc<AtomicU64>,
}

impl BoundaryProbe {
    /// Wraps `inner`; the returned counter holds the count once every slice
    /// has been read.
    pub fn new(inner: Box<dyn SliceSource>, iso: f32) -> (BoundaryProbe, Arc<AtomicU64>) {
        let count = Arc::new(AtomicU64::new(0));
        let probe = BoundaryProbe {
            inner,
            iso,
            prev: Vec::new(),
            z: 0,
            count: Arc::clone(&count),
        };
        (probe, count)
    }
}

impl SliceSource for BoundaryProbe {
    fn info(&self) -> &VolumeInfo {
        self.inner.info()
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        self.inner.next_slice(out)?;
        let info = self.inner.info();
        let [nx, ny, nz] = info.grid.dims;
        if info.components != 1 || out.len() != nx * ny {
            return Ok(());
        }
        let iso = self.iso;
        let inside = |v: f32| v >= iso;
        let cross = |a: f32, b: f32| inside(a) != inside(b);
        let at = |x: usize, y: usize| out[y * nx + x];
        let mut n = 0u64;
        let whole = self.z == 0 || self.z + 1 == nz;
        for y in 0..ny {
            let border_row = y == 0 || y + 1 == ny;
            for x in 0..nx {
                let border_col = x == 0 || x + 1 == nx;
                if x + 1 < nx && (whole || border_row) {
                    n += cross(at(x, y), at(x + 1, y)) as u64;
                }
                if y + 1 < ny && (whole || border_col) {
                    n += cross(at(x, y), at(x, y + 1)) as u64;
                }
                if self.z > 0 && (border_row || border_col) {
                    n += cross(self.prev[y * nx + x], at(x, y)) as u64;
                }
            }
        }
        self.count.fetch_add(n, Ordering::Relaxed);
        self.prev.clear();
        self.prev.extend_from_slice(out);
        self.z += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Dtype, Endian};

    /// A 3 × 2 × 2 source whose samples are their index + 1.
    struct Counting {
        info: VolumeInfo,
        z: usize,
    }

    impl SliceSource for Counting {
        fn info(&self) -> &VolumeInfo {
            &self.info
        }
        fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
            for (i, o) in out.iter_mut().enumerate() {
                *o = (self.z * 6 + i + 1) as f32;
            }
            self.z += 1;
            Ok(())
        }
    }

    #[test]
    fn every_side_gets_one_background_sample_and_the_origin_moves_out() {
        let mut grid = Grid::new([3, 2, 2], [0.5, 1.0, 2.0]);
        grid.origin = [10.0, 20.0, 30.0];
        let info = VolumeInfo {
            path: "t".into(),
            grid,
            dtype: Dtype::U8,
            endian: Endian::Little,
            format: "test".into(),
            components: 1,
        };
        let mut p = PadSource::new(Box::new(Counting { info, z: 0 }), -1.0).unwrap();
        let g = p.info().grid;
        assert_eq!(g.dims, [5, 4, 4]);
        assert_eq!(g.origin, [9.5, 19.0, 28.0]);
        let mut s = vec![0.0; 20];
        let b = -1.0;
        p.next_slice(&mut s).unwrap();
        assert!(s.iter().all(|&v| v == b));
        p.next_slice(&mut s).unwrap();
        #[rustfmt::skip]
        let want = [b, b, b, b, b,
                    b, 1.0, 2.0, 3.0, b,
                    b, 4.0, 5.0, 6.0, b,
                    b, b, b, b, b];
        assert_eq!(s, want);
        p.next_slice(&mut s).unwrap();
        assert_eq!(s[6], 7.0);
        p.next_slice(&mut s).unwrap();
        assert!(s.iter().all(|&v| v == b));
        assert!(p.next_slice(&mut s).is_err(), "no fifth slice");
    }

    #[test]
    fn the_probe_counts_crossings_on_the_faces_only() {
        let info = VolumeInfo {
            path: "t".into(),
            grid: Grid::new([3, 2, 2], [1.0; 3]),
            dtype: Dtype::U8,
            endian: Endian::Little,
            format: "test".into(),
            components: 1,
        };
        // Samples 1..12; iso 6.5: slice 0 is all below, slice 1 all above,
        // so the 6 z edges cross (all on the faces of a 3 x 2 x 2 grid).
        let (mut p, count) = BoundaryProbe::new(Box::new(Counting { info, z: 0 }), 6.5);
        let mut s = vec![0.0; 6];
        p.next_slice(&mut s).unwrap();
        p.next_slice(&mut s).unwrap();
        assert_eq!(count.load(Ordering::Relaxed), 6);
        // Padded, nothing inside touches the boundary.
        let info = VolumeInfo {
            path: "t".into(),
            grid: Grid::new([3, 2, 2], [1.0; 3]),
            dtype: Dtype::U8,
            endian: Endian::Little,
            format: "test".into(),
            components: 1,
        };
        let pad = PadSource::new(Box::new(Counting { info, z: 0 }), 0.0).unwrap();
        let (mut p, count) = BoundaryProbe::new(Box::new(pad), 0.5);
        let mut s = vec![0.0; 20];
        for _ in 0..4 {
            p.next_slice(&mut s).unwrap();
        }
        assert_eq!(count.load(Ordering::Relaxed), 0);
    }
}
