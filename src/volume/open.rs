//! [`open`]: the one entry point from a path to a [`SliceSource`].
//!
//! The format follows the extension: `.nrrd`/`.nhdr` NRRD, `.mhd`/`.mha`
//! MetaImage, `.vgi` VGStudio, a directory holding `.zarray`, `.zgroup` or
//! `zarr.json` (or named `*.zarr`) a Zarr array, `.tif`/`.tiff` (multi-page) TIFF, `.dcm` or a
//! file with the DICOM marker a DICOM series (the file's, from its folder), a
//! directory or a glob pattern (`scan/slice_*.tif`) a TIFF stack — or a DICOM
//! series when it holds DICOM files and no TIFF name —, `-` stdin (raw),
//! anything else raw (`*.zst` and `*.gz` decoded) — unless the file starts
//! with the NRRD magic `NRRD000`, which is read as NRRD whatever its name.

use super::bytes::OpenOptions;
use super::metaimage::open_meta;
use super::nrrd::open_nrrd;
use super::raw::{open_raw, open_stdin};
use super::tiff::{is_tiff_name, open_tiff};
use super::vgi::open_vgi;
use super::{RawLayout, SliceSource};
use crate::error::{Error, Result};
use std::io::Read;

/// Opens the volume at `path` (or `-` for stdin) as a stream of z-slices.
///
/// `layout` describes raw inputs (`dims` and `dtype` are required there) and
/// its `spacing` overrides a header's spacing. For inputs with a header the
/// other raw flags are ignored: the header says what they would.
pub fn open(path: &str, layout: &RawLayout) -> Result<Box<dyn SliceSource>> {
    open_with(path, layout, &OpenOptions::default())
}

/// [`open`] with explicit tuning of the byte sources (mapping window size).
pub fn open_with(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    if path == "-" {
        return open_stdin(layout, opts);
    }
    let lower = path.to_ascii_lowercase();
    if lower.ends_with(".nrrd") || lower.ends_with(".nhdr") {
        open_nrrd(path, layout, opts)
    } else if lower.ends_with(".mhd") || lower.ends_with(".mha") {
        open_meta(path, layout, opts)
    } else if lower.ends_with(".vgi") {
        open_vgi(path, layout, opts)
    } else if super::zarr::is_zarr_path(path) {
        super::zarr::open_zarr(path, layout, opts)
    } else if super::dicom::is_dicom_input(path) {
        super::dicom::open_dicom(path, layout)
    } else if is_tiff_name(&lower)
        || std::path::Path::new(path).is_dir()
        || super::files::is_glob(path)
    {
        open_tiff(path, layout)
    } else if starts_with_nrrd_magic(path)? {
        open_nrrd(path, layout, opts)
    } else {
        open_raw(path, layout, opts)
    }
}

/// True if the file begins with `NRRD000` (a NRRD file under another name).
fn starts_with_nrrd_magic(path: &str) -> Result<bool> {
    let file = super::bytes::open_existing(std::path::Path::new(path), None)?;
    let mut head = Vec::with_capacity(7);
    file.take(7)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    Ok(head == b"NRRD000")
}
