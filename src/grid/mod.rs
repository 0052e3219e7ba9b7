//! The types every stage shares, below all of them: the grid's geometry
//! ([`Grid`]), the stream of z-slices and what is known about it
//! ([`SliceSource`], [`VolumeInfo`], [`Dtype`], [`Endian`]), the sliding window
//! of slices a stage reads through ([`SliceWindow`]), and the bit planes that
//! say where the surface is ([`BitPlane`]).
//!
//! They used to live with the format readers in `crate::volume` and in
//! `crate::reach`; both paths still re-export them. Nothing here imports from
//! another stage: this is the bottom layer after `crate::geom` and
//! `crate::error` (the layer order is in the crate docs).

pub mod bits;
pub mod source;
pub mod window;

pub use bits::{active_cubes_row, usable_gradient, BitPlane};
pub use source::{read_and_drop, skipped_to, Dtype, Endian, SliceSource, VolumeInfo};
pub use window::SliceWindow;

/// The CT geometry of a regular grid: the one place that knows spacing, origin
/// and the affine map τ to the unit grid (paper Sections 4 and 5).
///
/// Grid vertex (i,j,k) sits at world position `origin + (i·sx, j·sy, k·sz)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Number of samples along x, y, z.
    pub dims: [usize; 3],
    /// Distance between samples along x, y, z (world units, e.g. mm).
    pub spacing: [f64; 3],
    /// World position of sample (0,0,0).
    pub origin: [f64; 3],
}

impl Grid {
    /// A grid with the given dims and spacing, origin at 0.
    pub fn new(dims: [usize; 3], spacing: [f64; 3]) -> Self {
        Grid {
            dims,
            spacing,
            origin: [0.0; 3],
        }
    }

    /// Samples in one z-slice.
    pub fn slice_len(&self) -> usize {
        self.dims[0] * self.dims[1]
    }

    /// Total number of samples (saturating; use [`Grid::checked_len`] to validate).
    pub fn len(&self) -> u64 {
        self.checked_len().unwrap_or(u64::MAX)
    }

    /// True if the grid has no samples.
    pub fn is_empty(&self) -> bool {
        self.dims.contains(&0)
    }

    /// Total number of samples, or `None` if it overflows 64 bits.
    pub fn checked_len(&self) -> Option<u64> {
        (self.dims[0] as u64)
            .checked_mul(self.dims[1] as u64)?
            .checked_mul(self.dims[2] as u64)
    }

    /// World position of grid vertex (i,j,k); fractional indices are allowed.
    pub fn world(&self, idx: [f64; 3]) -> [f64; 3] {
        [
            self.origin[0] + idx[0] * self.spacing[0],
            self.origin[1] + idx[1] * self.spacing[1],
            self.origin[2] + idx[2] * self.spacing[2],
        ]
    }

    /// τ: world position to unit-grid (index) coordinates.
    pub fn to_unit(&self, p: [f64; 3]) -> [f64; 3] {
        [
            (p[0] - self.origin[0]) / self.spacing[0],
            (p[1] - self.origin[1]) / self.spacing[1],
            (p[2] - self.origin[2]) / self.spacing[2],
        ]
    }

    /// τ applied to a world-space gradient: the gradient of the same field in
    /// unit-grid coordinates (each component times its spacing).
    pub fn gradient_to_unit(&self, g: [f64; 3]) -> [f64; 3] {
        [
            g[0] * self.spacing[0],
            g[1] * self.spacing[1],
            g[2] * self.spacing[2],
        ]
    }
}

/// Whether this CPU runs the AVX2 builds of the hot loops (AngleTest's
/// row loop, ScalarTest's column passes, the bit planes' classification and
/// the statistics scan). They are the same Rust code
/// compiled for 4 lanes: IEEE operations are exact per lane and never fused,
/// so results are bit-identical to the portable build.
pub(crate) fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
