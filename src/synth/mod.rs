//! `crease synth`: CT-like test volumes whose sharp geometry is known exactly.
//!
//! In: a [`SynthSpec`] (shape, grid, placement, blur, noise, sample type).
//! Out: a [`SynthVolume`], a [`SliceSource`](crate::grid::SliceSource) that
//! generates the volume slice after slice (nothing but the current slice in
//! memory), and its [`GroundTruth`]: corners, sharp edges, expected degree counts
//! of the sharp-edge graph (architecture §5) and the exact distance to the true
//! surface.
//!
//! The density is the CT model
//!
//! ```text
//!   f(p) = BG + (MAT − BG)·(1_solid ⊛ G_σ)(p) + noise(i, j, k)
//! ```
//!
//! with G_σ an isotropic Gaussian point spread, σ_world = blur × the smallest
//! spacing. The isotropic Gaussian is rotation invariant, so the blurred box is
//! exact in any orientation (products of erf differences in the box frame);
//! cylinders and flanges are exact along their axis and accurate to 1e-9 across it;
//! the octahedron to 1e-9 (see the `blur` module for how, and the tests for the
//! measured errors against brute-force convolutions). On flat faces the level
//! set f = (BG + MAT)/2 is the true surface, which makes that the isovalue.
//!
//! `noise(i, j, k)` is uniform in [−A, A], a pure function of (seed, i, j, k)
//! (splitmix64), so the bytes do not depend on thread count or slab size.

mod blur;
mod convex;
mod erf;
mod geometry;
mod smooth;
mod truth;
mod volume;

pub use erf::{erf, erfc};
pub use geometry::{Frame, Geometry, Shape};
pub use truth::{ground_truth, Corner, ExpectedDegree, GroundTruth, SharpEdge};
pub use volume::SynthVolume;

use crate::error::{Error, Result};
use crate::grid::{Dtype, Grid};

/// Everything `crease synth` can be asked for. `Default` is a 64³ axis-aligned
/// box, unit spacing, blur 0.8 voxel, no noise, u16.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthSpec {
    /// Which solid.
    pub shape: Shape,
    /// Grid size X, Y, Z (each ≥ 2).
    pub dims: [usize; 3],
    /// Voxel spacing (world units, e.g. mm).
    pub spacing: [f64; 3],
    /// World position of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Rotation in degrees about the fixed x, then y, then z axis (R = Rz·Ry·Rx).
    pub rotate_deg: [f64; 3],
    /// The shape's local bounding box A, B, C (world units); `None` = the default,
    /// see [`SynthSpec::size`].
    pub size: Option<[f64; 3]>,
    /// The shape's centre (world); `None` = the centre of the volume.
    pub center: Option<[f64; 3]>,
    /// Gaussian point spread σ in voxels of the smallest spacing; 0 = no blur.
    pub blur: f64,
    /// Uniform noise amplitude A (data units): noise in [−A, A].
    pub noise: f64,
    /// Noise seed.
    pub seed: u64,
    /// Sample type; integers are rounded.
    pub dtype: Dtype,
    /// Background and material density; `None` = [`SynthSpec::default_range`].
    pub range: Option<[f64; 2]>,
    /// Worker threads for slice generation; 0 = all cores.
    pub threads: usize,
    /// Number of sides of a `prism` (≥ 3).
    pub sides: usize,
    /// Acute angle of a `rhombus`, degrees (10 to 90).
    pub angle_deg: f64,
    /// Through-hole radius of `drilled` and `counterbore`, in voxels of the
    /// smallest spacing.
    pub hole_radius: f64,
}

impl Default for SynthSpec {
    fn default() -> Self {
        SynthSpec {
            shape: Shape::Box,
            dims: [64; 3],
            spacing: [1.0; 3],
            origin: [0.0; 3],
            rotate_deg: [0.0; 3],
            size: None,
            center: None,
            blur: 0.8,
            noise: 0.0,
            seed: 1,
            dtype: Dtype::U16,
            range: None,
            threads: 0,
            sides: 6,
            angle_deg: 60.0,
            hole_radius: 3.0,
        }
    }
}

/// Share of the smallest world extent the default size takes: 0.9/√3 ≈ 0.52, the
/// largest cube whose every rotation stays inside 90% of the grid.
pub const DEFAULT_SIZE_FRACTION: f64 = 0.519_615_242_270_663_2;

impl SynthSpec {
    /// The default (background, material) densities of a sample type: u8 20, 200;
    /// i8 10, 100; 16- and 32-bit integers 1000, 30000; floats 0, 1.
    pub fn default_range(dtype: Dtype) -> [f64; 2] {
        match dtype {
            Dtype::U8 => [20.0, 200.0],
            Dtype::I8 => [10.0, 100.0],
            Dtype::U16 | Dtype::I16 | Dtype::U32 | Dtype::I32 => [1000.0, 30000.0],
            Dtype::F32 | Dtype::F64 => [0.0, 1.0],
        }
    }

    /// The grid (dims, spacing, origin).
    pub fn grid(&self) -> Grid {
        Grid {
            dims: self.dims,
            spacing: self.spacing,
            origin: self.origin,
        }
    }

    /// (background, material).
    pub fn range(&self) -> [f64; 2] {
        self.range
            .unwrap_or_else(|| Self::default_range(self.dtype))
    }

    /// The isovalue whose level set is the true surface on faces: (BG + MAT)/2.
    pub fn isovalue(&self) -> f64 {
        let [bg, mat] = self.range();
        0.5 * (bg + mat)
    }

    /// σ in world units: blur × the smallest spacing (isotropic in world space).
    pub fn sigma_world(&self) -> f64 {
        self.blur * min3(self.spacing)
    }

    /// The volume's smallest world extent, (dims − 1)·spacing.
    fn min_extent(&self) -> f64 {
        min3([0, 1, 2].map(|d| self.dims[d].saturating_sub(1) as f64 * self.spacing[d]))
    }

    /// The shape's local bounding box: as given, or [`DEFAULT_SIZE_FRACTION`] of
    /// the smallest world extent on every side.
    pub fn size(&self) -> [f64; 3] {
        self.size
            .unwrap_or([DEFAULT_SIZE_FRACTION * self.min_extent(); 3])
    }

    /// The shape's centre: as given, or the centre of the volume.
    pub fn center(&self) -> [f64; 3] {
        self.center.unwrap_or_else(|| {
            let g = self.grid();
            g.world([0, 1, 2].map(|d| 0.5 * (self.dims[d].saturating_sub(1)) as f64))
        })
    }

    /// The placed solid.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            shape: self.shape,
            size: self.size(),
            frame: Frame::new(self.center(), self.rotate_deg),
            sides: (self.shape == Shape::Prism).then_some(self.sides),
            angle_deg: (self.shape == Shape::Rhombus).then_some(self.angle_deg),
            hole_radius: matches!(self.shape, Shape::Drilled | Shape::Counterbore)
                .then(|| self.hole_radius * min3(self.spacing)),
        }
    }

    /// Distance from a world point to the surface of the unblurred solid.
    pub fn distance_to_surface(&self, p: [f64; 3]) -> f64 {
        self.geometry().distance_to_surface(p)
    }

    /// Signed distance to the unblurred solid's surface (negative inside).
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        self.geometry().signed_distance(p)
    }

    /// Checks every option; the message names the flag and what was expected.
    pub fn validate(&self) -> Result<()> {
        let usage = |m: String| Err(Error::Usage(m));
        if self.dims.iter().any(|&d| d < 2) {
            return usage(format!(
                "--dims: every size must be at least 2, got {:?}",
                self.dims
            ));
        }
        let bytes = self
            .grid()
            .checked_len()
            .and_then(|n| n.checked_mul(self.dtype.size() as u64));
        if bytes.is_none() || self.dims[0].checked_mul(self.dims[1]).is_none() {
            return usage(format!("--dims: {:?} is too large to address", self.dims));
        }
        check_finite("--spacing", &self.spacing, true)?;
        check_finite("origin", &self.origin, false)?;
        check_finite("--rotate", &self.rotate_deg, false)?;
        if let Some(s) = &self.size {
            check_finite("--size", s, true)?;
        }
        if let Some(c) = &self.center {
            check_finite("--center", c, false)?;
        }
        if !self.blur.is_finite() || self.blur < 0.0 {
            return usage(format!(
                "--blur: σ must be a finite number ≥ 0 (voxels), got {}",
                self.blur
            ));
        }
        if !self.noise.is_finite() || self.noise < 0.0 {
            return usage(format!(
                "--noise: the amplitude must be a finite number ≥ 0, got {}",
                self.noise
            ));
        }
        self.validate_shape_options()?;
        self.validate_range()
    }

    fn validate_shape_options(&self) -> Result<()> {
        let usage = |m: String| Err(Error::Usage(m));
        if self.shape == Shape::Prism && !(3..=64).contains(&self.sides) {
            return usage(format!(
                "--sides: a prism needs 3 to 64 sides, got {}",
                self.sides
            ));
        }
        if self.shape == Shape::Rhombus
            && !(self.angle_deg.is_finite() && (10.0..=90.0).contains(&self.angle_deg))
        {
            return usage(format!(
                "--angle: the rhombus's acute angle must be 10 to 90 degrees, got {}",
                self.angle_deg
            ));
        }
        if matches!(self.shape, Shape::Drilled | Shape::Counterbore) {
            let size = self.size();
            let m = 0.5 * size[0].min(size[1]);
            // Drilled: the holes at (±A/4, ±B/4) stay apart and inside the plate
            // for r < m/2; counterbore: the bore (2r) stays inside for 2r < m.
            let max_world = 0.45 * m;
            let r = self.hole_radius * min3(self.spacing);
            if !(self.hole_radius.is_finite() && self.hole_radius > 0.0 && r < max_world) {
                return usage(format!(
                    "--hole-radius: must be positive and below {:.3} voxels for this size, got {}",
                    max_world / min3(self.spacing),
                    self.hole_radius
                ));
            }
        }
        Ok(())
    }

    fn validate_range(&self) -> Result<()> {
        let [bg, mat] = self.range();
        if !bg.is_finite() || !mat.is_finite() || bg == mat {
            return Err(Error::Usage(format!(
                "--range: background and material must be two different finite numbers, got {bg},{mat}"
            )));
        }
        let (lo, hi) = self.dtype.value_range();
        let (vlo, vhi) = (bg.min(mat) - self.noise, bg.max(mat) + self.noise);
        if vlo < lo || vhi > hi {
            return Err(Error::Usage(format!(
                "--range {bg},{mat} with --noise {}: values span {vlo}..{vhi}, outside the {} range {lo}..{hi}",
                self.noise, self.dtype
            )));
        }
        Ok(())
    }
}

fn check_finite(flag: &str, v: &[f64; 3], positive: bool) -> Result<()> {
    if v.iter().any(|x| !x.is_finite() || (positive && *x <= 0.0)) {
        let what = if positive {
            "finite and positive"
        } else {
            "finite"
        };
        return Err(Error::Usage(format!(
            "{flag}: values must be {what}, got {v:?}"
        )));
    }
    Ok(())
}

fn min3(v: [f64; 3]) -> f64 {
    v[0].min(v[1]).min(v[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_flag() {
        let bad = |s: SynthSpec, flag: &str| {
            let e = s.validate().unwrap_err();
            assert!(matches!(e, Error::Usage(_)));
            assert!(e.to_string().contains(flag), "{e}");
        };
        bad(
            SynthSpec {
                dims: [1, 5, 5],
                ..Default::default()
            },
            "--dims",
        );
        bad(
            SynthSpec {
                blur: -1.0,
                ..Default::default()
            },
            "--blur",
        );
        bad(
            SynthSpec {
                noise: f64::NAN,
                ..Default::default()
            },
            "--noise",
        );
        bad(
            SynthSpec {
                range: Some([0.0, 70000.0]),
                ..Default::default()
            },
            "--range",
        );
        bad(
            SynthSpec {
                dtype: Dtype::U8,
                noise: 30.0,
                ..Default::default()
            },
            "--range",
        );
        bad(
            SynthSpec {
                range: Some([5.0, 5.0]),
                ..Default::default()
            },
            "--range",
        );
        bad(
            SynthSpec {
                spacing: [1.0, 0.0, 1.0],
                ..Default::default()
            },
            "--spacing",
        );
        bad(
            SynthSpec {
                size: Some([1.0, -1.0, 1.0]),
                ..Default::default()
            },
            "--size",
        );
        bad(
            SynthSpec {
                dims: [usize::MAX, 4, 4],
                ..Default::default()
            },
            "--dims",
        );
        assert!(SynthSpec::default().validate().is_ok());
    }

    #[test]
    fn defaults_centre_and_size() {
        let s = SynthSpec {
            dims: [101, 51, 41],
            spacing: [1.0, 2.0, 0.5],
            ..Default::default()
        };
        assert_eq!(s.center(), [50.0, 50.0, 10.0]);
        let side = DEFAULT_SIZE_FRACTION * 20.0;
        assert_eq!(s.size(), [side; 3]);
        assert_eq!(s.sigma_world(), 0.4);
        assert_eq!(s.isovalue(), 15500.0);
        assert_eq!(SynthSpec::default_range(Dtype::F32), [0.0, 1.0]);
    }
}
