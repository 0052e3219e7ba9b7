//! Raw volumes without a header: a file (`.raw`, or any name), a compressed
//! file (`*.zst`, `*.gz`) or stdin (`-`), described by the command line's
//! `--dims X,Y,Z --dtype T [--endian E] [--spacing SX,SY,SZ] [--header-bytes N]`.
//!
//! Samples are x fastest, then y, then z. An uncompressed file must hold exactly
//! `header_bytes + dims·dtype size` bytes (anything else means wrong flags); a
//! compressed one must end with the last slice. `header_bytes` counts decoded
//! bytes for compressed files and stdin.

use super::bytes::{check_spacing, open_data, Codec, DataFile, DataSpec, OpenOptions, Skip};
use super::{Dtype, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use std::path::PathBuf;

/// The geometry and type the flags give, or a usage error naming the missing flag.
fn layout_info(path: &str, layout: &RawLayout, format: &str) -> Result<VolumeInfo> {
    let need = |flag: &str| {
        Error::Usage(format!(
            "{path}: a raw volume has no header, so it needs {flag} (e.g. --dims 256,256,128 --dtype u16)"
        ))
    };
    let dims = layout.dims.ok_or_else(|| need("--dims X,Y,Z"))?;
    let dtype: Dtype = layout.dtype.ok_or_else(|| need("--dtype"))?;
    let spacing = layout.spacing.unwrap_or([1.0; 3]);
    check_spacing(spacing).map_err(|m| Error::Usage(format!("{path}: --spacing: {m}")))?;
    Ok(VolumeInfo {
        path: path.to_string(),
        grid: Grid::new(dims, spacing),
        dtype,
        endian: layout.endian.unwrap_or_default(),
        format: format.to_string(),
        components: 1,
    })
}

/// The codec a raw file's name asks for: `*.zst` zstd, `*.gz` gzip, else plain.
fn codec_of(path: &str) -> Codec {
    let lower = path.to_ascii_lowercase();
    if lower.ends_with(".zst") {
        Codec::Zstd
    } else if lower.ends_with(".gz") {
        Codec::Gzip
    } else {
        Codec::Plain
    }
}

/// Opens a raw file (plain, `*.zst` or `*.gz`) described by `layout`.
pub(crate) fn open_raw(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let codec = codec_of(path);
    let format = match codec {
        Codec::Zstd => "raw (zstd)",
        Codec::Gzip => "raw (gzip)",
        _ => "raw",
    };
    let info = layout_info(path, layout, format)?;
    let spec = DataSpec {
        file: DataFile::Path(PathBuf::from(path)),
        file_offset: 0,
        line_skip: 0,
        skip: Skip::Bytes(layout.header_bytes.unwrap_or(0)),
        codec,
        exact_size: true,
        named_by: None,
    };
    open_data(info, &spec, opts)
}

/// Opens stdin as a raw stream described by `layout`, decoded slice by slice.
pub(crate) fn open_stdin(layout: &RawLayout, opts: &OpenOptions) -> Result<Box<dyn SliceSource>> {
    let info = layout_info("-", layout, "raw (stdin)")?;
    let spec = DataSpec {
        file: DataFile::Stdin,
        file_offset: 0,
        line_skip: 0,
        skip: Skip::Bytes(layout.header_bytes.unwrap_or(0)),
        codec: Codec::Plain,
        exact_size: false,
        named_by: None,
    };
    open_data(info, &spec, opts)
}
