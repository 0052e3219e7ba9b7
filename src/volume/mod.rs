//! Volume input: every format as one stream of z-slices (architecture §2).
//!
//! In: a path (or `-` for stdin) plus optional raw-layout flags ([`RawLayout`]).
//! Out: a [`SliceSource`] that yields the volume one z-slice at a time as `f32`
//! samples, x fastest, then y. Nothing here ever holds more than a slice or two
//! of the volume; uncompressed files are memory-mapped window by window, and
//! compressed or piped inputs are decoded slice by slice.
//!
//! Samples are converted to `f32` on the way in. That is exact for the 8- and
//! 16-bit integers CT reconstructions produce and for `f32`; 32-bit integers and
//! `f64` keep 24 bits of mantissa (relative error below 6e-8), far below CT noise.

pub mod bytes;
pub mod dicom;
pub mod files;
pub mod follow;
pub mod metaimage;
pub mod nrrd;
pub mod open;
pub mod pad;
pub mod raw;
pub mod sample;
pub mod slicefiles;
pub mod stats;
pub mod text;
pub mod tiff;
pub mod vgi;
pub mod window;
pub mod writer;

pub use open::open;
pub use window::SliceWindow;
pub use writer::{Compression, VolumeWriter, WriteSpec};

use std::fmt;

/// Sample type of a volume on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dtype {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl Dtype {
    /// Every dtype, in the order of the command line's list.
    pub const ALL: [Dtype; 8] = [
        Dtype::U8,
        Dtype::I8,
        Dtype::U16,
        Dtype::I16,
        Dtype::U32,
        Dtype::I32,
        Dtype::F32,
        Dtype::F64,
    ];

    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 | Dtype::I8 => 1,
            Dtype::U16 | Dtype::I16 => 2,
            Dtype::U32 | Dtype::I32 | Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }

    /// The short name used on the command line and in reports (`u16`, `f32`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Dtype::U8 => "u8",
            Dtype::I8 => "i8",
            Dtype::U16 => "u16",
            Dtype::I16 => "i16",
            Dtype::U32 => "u32",
            Dtype::I32 => "i32",
            Dtype::F32 => "f32",
            Dtype::F64 => "f64",
        }
    }

    /// Parses the command line's short names (`u8` ... `f64`).
    pub fn from_name(s: &str) -> Option<Dtype> {
        Dtype::ALL.into_iter().find(|d| d.name() == s)
    }

    /// True for the integer types.
    pub fn is_integer(self) -> bool {
        !matches!(self, Dtype::F32 | Dtype::F64)
    }

    /// The smallest and largest value the type can hold (as f64).
    pub fn value_range(self) -> (f64, f64) {
        match self {
            Dtype::U8 => (0.0, u8::MAX as f64),
            Dtype::I8 => (i8::MIN as f64, i8::MAX as f64),
            Dtype::U16 => (0.0, u16::MAX as f64),
            Dtype::I16 => (i16::MIN as f64, i16::MAX as f64),
            Dtype::U32 => (0.0, u32::MAX as f64),
            Dtype::I32 => (i32::MIN as f64, i32::MAX as f64),
            Dtype::F32 => (f32::MIN as f64, f32::MAX as f64),
            Dtype::F64 => (f64::MIN, f64::MAX),
        }
    }
}

impl fmt::Display for Dtype {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Byte order of multi-byte samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Endian {
    #[default]
    Little,
    Big,
}

impl Endian {
    /// `little` or `big`.
    pub fn name(self) -> &'static str {
        match self {
            Endian::Little => "little",
            Endian::Big => "big",
        }
    }
}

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

/// What a reader knows about a volume before reading its samples.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeInfo {
    /// The input as the user named it (a path, or `-` for stdin).
    pub path: String,
    /// Dims, spacing, origin.
    pub grid: Grid,
    /// Sample type on disk.
    pub dtype: Dtype,
    /// Byte order on disk.
    pub endian: Endian,
    /// Human-readable description of the format (`NRRD (detached, gzip)`, ...).
    pub format: String,
    /// Values per grid vertex: 1 for scalar volumes, 3 for gradient files
    /// (4-D NRRD whose first axis has size 3). A slice holds `nx·ny·components`
    /// values, components fastest.
    pub components: usize,
}

/// A volume as a stream of z-slices: the one trait every input format implements.
///
/// Slices come in order z = 0, 1, ..., nz−1. Each call to
/// [`SliceSource::next_slice`] fills `out` (length `nx·ny·components`) with the
/// next slice, converted to `f32`, x fastest (components faster still).
pub trait SliceSource: Send {
    /// Geometry and type of the volume.
    fn info(&self) -> &VolumeInfo;

    /// Reads the next z-slice into `out`. An error (never a short slice) if the
    /// data ends early or is corrupt; an error if called more than nz times.
    fn next_slice(&mut self, out: &mut [f32]) -> crate::Result<()>;
}

/// Raw-layout flags for inputs without a header (raw files, stdin, `*.raw.zst`),
/// and overrides for inputs with one (`spacing`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawLayout {
    /// `--dims X,Y,Z`
    pub dims: Option<[usize; 3]>,
    /// `--dtype`
    pub dtype: Option<Dtype>,
    /// `--endian` (default little)
    pub endian: Option<Endian>,
    /// `--spacing SX,SY,SZ`; overrides the header's spacing when given.
    pub spacing: Option<[f64; 3]>,
    /// `--header-bytes N`: bytes to skip before the first sample.
    pub header_bytes: Option<u64>,
    /// `--series UID`: which DICOM series of a folder to read.
    pub series: Option<String>,
}
