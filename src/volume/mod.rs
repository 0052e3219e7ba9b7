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
pub mod writer;
pub mod zarr;

pub use open::open;
// The shared types now live in `crate::grid`; re-exported at their old paths.
pub use crate::grid::{Dtype, Endian, Grid, SliceSource, SliceWindow, VolumeInfo};
pub use writer::{Compression, VolumeWriter, WriteSpec};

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
