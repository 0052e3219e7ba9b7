//! What a slice source is: the sample types ([`Dtype`], [`Endian`]), what a
//! reader knows before the samples ([`VolumeInfo`]), and the one trait every
//! input format implements ([`SliceSource`]). The format readers themselves live
//! in `crate::volume`; every stage that reads slices needs only this contract,
//! so it sits below them all.

use super::Grid;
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

    /// Moves past the next `n` slices without handing them out: a seek
    /// where the format allows it cheaply (memory-mapped files, a file per
    /// slice, Zarr chunks), else the slices are read into `scratch` (one
    /// slice long) and dropped. An error if fewer than `n` slices are left.
    fn skip_slices(&mut self, n: usize, scratch: &mut [f32]) -> crate::Result<()> {
        read_and_drop(self, n, scratch)
    }
}

/// Skips `n` slices of `src` by reading them into `scratch`: what
/// [`SliceSource::skip_slices`] does for a source that cannot seek.
pub fn read_and_drop<S: SliceSource + ?Sized>(
    src: &mut S,
    n: usize,
    scratch: &mut [f32],
) -> crate::Result<()> {
    for _ in 0..n {
        src.next_slice(scratch)?;
    }
    Ok(())
}

/// The position after skipping `n` slices from `z` of `nz`, or the error
/// [`SliceSource::skip_slices`] gives when fewer are left.
pub fn skipped_to(path: &str, z: usize, n: usize, nz: usize) -> crate::Result<usize> {
    z.checked_add(n).filter(|&to| to <= nz).ok_or_else(|| {
        crate::Error::Other(format!(
            "{path}: internal: {n} slices skipped from slice {z} of {nz}"
        ))
    })
}
