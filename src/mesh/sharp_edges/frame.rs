//! [`VoxelFrame`], τ: the map of a grid's world coordinates to the unit grid,
//! in which every distance of the paper is measured (a truth mesh is indexed
//! in it, the truth scores and `crease deviation` measure in it).

use crate::error::{Error, Result};
use serde::Serialize;

/// τ: world → unit grid, (p − origin) / spacing per axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VoxelFrame {
    /// World position of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Voxel spacing along x, y, z (world units).
    pub spacing: [f64; 3],
}

impl VoxelFrame {
    /// A frame; an error unless the spacing is three positive finite numbers.
    pub fn new(origin: [f64; 3], spacing: [f64; 3]) -> Result<Self> {
        if !spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(Error::input(
                "ground truth",
                format!("spacing {spacing:?} must be three positive numbers"),
            ));
        }
        Ok(VoxelFrame { origin, spacing })
    }

    /// τ of a world point.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|d| (p[d] - self.origin[d]) / self.spacing[d])
    }

    pub(crate) fn apply32(&self, p: [f32; 3]) -> [f64; 3] {
        self.apply(p.map(f64::from))
    }

    /// The smallest of the three spacings.
    pub fn min_spacing(&self) -> f64 {
        self.spacing[0].min(self.spacing[1]).min(self.spacing[2])
    }
}
