//! VGStudio `.vgi` headers with their raw data file (`.raw` / `.vol`).
//!
//! In: a `.vgi` path. Out: a [`SliceSource`] over the data file, read through
//! the shared raw path (memory-mapped window by window, see [`super::bytes`]),
//! so it streams like every other input. [`parse_vgi`] is a pure function
//! over the header's bytes; [`open_vgi`] adds the file system.
//!
//! A `.vgi` is an INI-like text: `{volume1}` blocks hold `[section]`s of
//! `key = value` lines. Read:
//! * `[file1]`: `Size` (X Y Z), `Datatype` (`unsigned integer`, `signed
//!   integer`, `float`) and/or `BitsPerElement` (8/16/32/64), `SkipHeader`
//!   (bytes before the samples), `Name` (the data file, relative to the
//!   `.vgi`; a Windows path falls back to its last component beside the
//!   `.vgi`, a missing name to the `.vgi`'s stem + `.raw` / `.vol`),
//!   `FileFormat` (raw), `Endian` / `ByteOrder` if present (default little);
//!   `[representation]` supplies `size`/`datatype`/`bitsperelement` when
//!   `[file1]` lacks them.
//! * `[geometry]`: `resolution` (1 or 3 numbers: the spacing) and `unit`
//!   (mm by default; µm, cm, m and inch are converted to mm).
//!
//! Tolerated: a UTF-8 BOM, Windows line endings, blank lines, `;` and `#`
//! comment lines, keys in any case, spaces around `=`, and any number of
//! unknown sections and blocks (`[description]`, `{volumeprimitive12}`, ...).
//! Sample values follow `BitsPerElement` alone as VGStudio writes them:
//! 8 → u8, 16 → u16, 32 → f32, 64 → f64, unless `Datatype` says otherwise.

use super::bytes::{
    check_spacing, open_data, resolve_data_file, volume_bytes, Codec, DataFile, DataSpec,
    OpenOptions, Skip,
};
use super::text::{read_prefix, Lines, HEADER_LIMIT};
use super::{Dtype, Endian, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

type Msg<T> = std::result::Result<T, String>;

/// What a `.vgi` header says, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct VgiHeader {
    /// `Size`: samples along x, y, z.
    pub dims: [usize; 3],
    /// From `Datatype` and `BitsPerElement`.
    pub dtype: Dtype,
    /// `Endian` / `ByteOrder` (default little).
    pub endian: Endian,
    /// `SkipHeader`: bytes before the first sample.
    pub skip: u64,
    /// `Name`: the data file as written (may be absent).
    pub name: Option<String>,
    /// `[geometry] resolution`, converted to mm.
    pub spacing: Option<[f64; 3]>,
    /// `[geometry] unit` as written (`mm` when absent).
    pub unit: String,
}

/// One `[section]` of the header: its block (`volume1`), name and keys.
#[derive(Debug, Default)]
struct Section {
    block: String,
    name: String,
    keys: HashMap<String, String>,
}

/// The sections of a header, in order.
struct Sections {
    list: Vec<Section>,
    first_block: Option<String>,
}

impl Sections {
    /// Splits the header text into sections; keys are lower-cased, the first
    /// occurrence of a key in a section wins.
    fn parse(bytes: &[u8]) -> Sections {
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let mut list: Vec<Section> = Vec::new();
        let mut block = String::new();
        let mut first_block = None;
        for line in Lines::new(bytes) {
            let text = String::from_utf8_lossy(line.bytes);
            let t = text.trim();
            if t.is_empty() || t.starts_with(';') || t.starts_with('#') {
                continue;
            }
            if let Some(b) = t.strip_prefix('{').and_then(|r| r.strip_suffix('}')) {
                block = b.trim().to_ascii_lowercase();
                first_block.get_or_insert_with(|| block.clone());
            } else if let Some(s) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
                list.push(Section {
                    block: block.clone(),
                    name: s.trim().to_ascii_lowercase(),
                    keys: HashMap::new(),
                });
            } else if let (Some((k, v)), Some(sec)) = (t.split_once('='), list.last_mut()) {
                let key = k.trim().to_ascii_lowercase();
                sec.keys.entry(key).or_insert_with(|| v.trim().to_string());
            }
        }
        Sections { list, first_block }
    }

    /// The section `name`, preferring the first block's (the first volume).
    fn find(&self, name: &str) -> Option<&Section> {
        let mut named = self.list.iter().filter(|s| s.name == name);
        let first = self.first_block.as_deref();
        self.list
            .iter()
            .find(|s| s.name == name && Some(s.block.as_str()) == first)
            .or_else(|| named.next())
    }

    /// `key` of section `name`.
    fn get(&self, name: &str, key: &str) -> Option<&str> {
        self.find(name)?.keys.get(key).map(String::as_str)
    }
}

/// Parses and validates a `.vgi` header. Errors are messages without the
/// file name.
pub fn parse_vgi(bytes: &[u8]) -> Msg<VgiHeader> {
    let s = Sections::parse(bytes);
    if s.find("file1").is_none() {
        return Err("no [file1] section: not a VGStudio .vgi header?".into());
    }
    let either = |key: &str| s.get("file1", key).or(s.get("representation", key));
    let size = either("size").ok_or("[file1] has no 'Size = X Y Z'")?;
    let dims = parse_size(size)?;
    let dtype = vgi_dtype(either("datatype"), either("bitsperelement"))?;
    volume_bytes(dims, 1, dtype.size())?;
    let skip = match s.get("file1", "skipheader") {
        None => 0,
        Some(v) => v
            .parse::<u64>()
            .map_err(|_| format!("'SkipHeader = {v}' must be a non-negative integer"))?,
    };
    if let Some(f) = s.get("file1", "fileformat") {
        let f = f.to_ascii_lowercase();
        if !(f.is_empty() || f.starts_with("raw") || f.starts_with("vol")) {
            return Err(format!(
                "'FileFormat = {f}': crease reads raw data files (FileFormat = raw)"
            ));
        }
    }
    let endian = parse_endian(s.get("file1", "endian").or(s.get("file1", "byteorder")))?;
    let name = s
        .get("file1", "name")
        .map(|n| n.trim_matches('"').to_string())
        .filter(|n| !n.is_empty());
    let unit = s.get("geometry", "unit").unwrap_or("mm").to_string();
    let spacing = match s.get("geometry", "resolution") {
        None => None,
        Some(r) => Some(parse_resolution(r, &unit)?),
    };
    Ok(VgiHeader {
        dims,
        dtype,
        endian,
        skip,
        name,
        spacing,
        unit,
    })
}

/// `Size = X Y Z`.
fn parse_size(v: &str) -> Msg<[usize; 3]> {
    let n = super::text::parse_usizes(v, "Size")?;
    match n[..] {
        [x, y, z] => Ok([x, y, z]),
        _ => Err(format!("'Size = {v}' must be three numbers X Y Z")),
    }
}

/// The sample type from `Datatype` and `BitsPerElement` (either may be absent).
pub(crate) fn vgi_dtype(datatype: Option<&str>, bits: Option<&str>) -> Msg<Dtype> {
    let bits = bits
        .map(|b| {
            b.parse::<u32>()
                .map_err(|_| format!("'BitsPerElement = {b}' must be 8, 16, 32 or 64"))
        })
        .transpose()?;
    let kind = datatype.map(|d| d.split_whitespace().collect::<Vec<_>>().join(" "));
    let kind = kind.as_deref().map(str::to_ascii_lowercase);
    let dtype = match (kind.as_deref(), bits) {
        (None, None) => return Err("[file1] has neither 'Datatype' nor 'BitsPerElement'".into()),
        (None, Some(8)) => Some(Dtype::U8),
        (None, Some(16)) => Some(Dtype::U16),
        (None, Some(32)) => Some(Dtype::F32),
        (None, Some(64)) => Some(Dtype::F64),
        (Some(k), b) if k.starts_with("unsigned") || k == "uint" => match b.unwrap_or(16) {
            8 => Some(Dtype::U8),
            16 => Some(Dtype::U16),
            32 => Some(Dtype::U32),
            _ => None,
        },
        (Some("signed integer" | "signed" | "integer" | "int" | "sint"), b) => {
            match b.unwrap_or(16) {
                8 => Some(Dtype::I8),
                16 => Some(Dtype::I16),
                32 => Some(Dtype::I32),
                _ => None,
            }
        }
        (Some("float" | "floating point" | "real"), b) => match b.unwrap_or(32) {
            32 => Some(Dtype::F32),
            64 => Some(Dtype::F64),
            _ => None,
        },
        (Some("double"), None | Some(64)) => Some(Dtype::F64),
        (Some(k), _) => {
            return Err(format!(
                "unknown 'Datatype = {k}' (expected unsigned integer, signed integer or float)"
            ))
        }
        (None, Some(_)) => None,
    };
    dtype.ok_or_else(|| {
        format!(
            "'Datatype = {}' with 'BitsPerElement = {}' is not a sample type crease reads \
             (8/16/32-bit integers, 32/64-bit floats)",
            datatype.unwrap_or("-"),
            bits.map(|b| b.to_string()).unwrap_or_else(|| "-".into())
        )
    })
}

/// `Endian` / `ByteOrder`: little (default) or big.
fn parse_endian(v: Option<&str>) -> Msg<Endian> {
    match v.map(str::to_ascii_lowercase).as_deref() {
        None | Some("little" | "little endian" | "littleendian" | "intel" | "lsb") => {
            Ok(Endian::Little)
        }
        Some("big" | "big endian" | "bigendian" | "motorola" | "msb") => Ok(Endian::Big),
        Some(o) => Err(format!("'Endian = {o}' must be little or big")),
    }
}

/// Millimetres per `unit` as a fraction (multiply, then divide: exact for
/// decimal values such as 20 µm = 0.02 mm), `None` for unknown units.
fn mm_per_unit(unit: &str) -> Option<(f64, f64)> {
    Some(match unit.to_ascii_lowercase().as_str() {
        "mm" | "millimeter" | "millimetre" => (1.0, 1.0),
        "um" | "µm" | "micron" | "microns" | "micrometer" | "micrometre" => (1.0, 1000.0),
        "cm" => (10.0, 1.0),
        "m" => (1000.0, 1.0),
        "in" | "inch" => (25.4, 1.0),
        _ => return None,
    })
}

/// `resolution = s` or `resolution = sx sy sz`, in `unit`, as mm.
fn parse_resolution(v: &str, unit: &str) -> Msg<[f64; 3]> {
    let n = super::text::parse_f64s(v, "resolution")?;
    let s = match n[..] {
        [s] => [s; 3],
        [x, y, z] => [x, y, z],
        _ => return Err(format!("'resolution = {v}' must be one or three numbers")),
    };
    let (num, den) = mm_per_unit(unit).ok_or_else(|| {
        format!(
            "[geometry] 'unit = {unit}' is not a length unit crease knows (mm, um, cm, m, inch)"
        )
    })?;
    let s = s.map(|v| v * num / den);
    check_spacing(s).map_err(|m| format!("[geometry] resolution: {m}"))?;
    Ok(s)
}

/// The data file the header names, or an input error listing what was tried.
fn find_data_file(vgi: &str, name: Option<&str>) -> Result<PathBuf> {
    let dir = Path::new(vgi).parent().unwrap_or(Path::new(""));
    let mut tried = Vec::new();
    match name {
        Some(n) => {
            tried.push(resolve_data_file(vgi, n));
            // A path written on Windows or another machine: its last part beside the .vgi.
            if let Some(last) = n.rsplit(['\\', '/']).next().filter(|l| *l != n) {
                tried.push(dir.join(last));
            }
        }
        None => {
            let stem = Path::new(vgi).file_stem().unwrap_or_default();
            for ext in ["raw", "vol"] {
                tried.push(dir.join(stem).with_extension(ext));
            }
        }
    }
    if let Some(found) = tried.iter().find(|p| p.is_file()) {
        return Ok(found.clone());
    }
    let list: Vec<String> = tried.iter().map(|p| p.display().to_string()).collect();
    let what = match name {
        Some(n) => format!("the data file '{n}' named by [file1] Name"),
        None => "the data file ([file1] has no Name)".to_string(),
    };
    Err(Error::input(
        vgi,
        format!("{what} was not found (looked for {})", list.join(", ")),
    ))
}

/// Opens a VGStudio `.vgi` header and its raw data file as a stream of
/// z-slices. `layout.spacing`, when given, replaces `[geometry] resolution`.
pub fn open_vgi(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let (prefix, _) = read_prefix(Path::new(path), HEADER_LIMIT)?;
    let h = parse_vgi(&prefix).map_err(|m| Error::input(path, m))?;
    let data = find_data_file(path, h.name.as_deref())?;
    let (spacing, source) = match (layout.spacing, h.spacing) {
        (Some(s), _) => (s, "spacing from --spacing".to_string()),
        (None, Some(s)) => (
            s,
            format!("spacing from [geometry] resolution ({})", h.unit),
        ),
        (None, None) => ([1.0; 3], "spacing 1 (no [geometry] resolution)".to_string()),
    };
    check_spacing(spacing).map_err(|m| Error::input(path, m))?;
    let info = VolumeInfo {
        path: path.to_string(),
        grid: Grid::new(h.dims, spacing),
        dtype: h.dtype,
        endian: h.endian,
        format: format!("VGStudio .vgi + raw ({}); {source}", data.display()),
        components: 1,
    };
    let spec = DataSpec {
        file: DataFile::Path(data),
        file_offset: 0,
        line_skip: 0,
        skip: Skip::Bytes(h.skip),
        codec: Codec::Plain,
        exact_size: false,
        named_by: Some(path.to_string()),
    };
    open_data(info, &spec, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    const REAL: &str = "{volume1}\r\n[representation]\r\nsize = 512 512 400\r\n\
        datatype = unsigned integer\r\ndatarange = 0 65535\r\nbitsperelement = 16\r\n\
        [file1]\r\nSkipHeader = 0\r\nFileFormat = raw\r\nSize = 512 512 400\r\n\
        Name = part.vol\r\nDatatype = unsigned integer\r\nBitsPerElement = 16\r\n\
        {volume1}\r\n[geometry]\r\nresolution = 0.05 0.05 0.05\r\nunit = mm\r\n";

    #[test]
    fn a_real_header_with_windows_line_endings_parses() {
        let h = parse_vgi(REAL.as_bytes()).unwrap();
        assert_eq!(h.dims, [512, 512, 400]);
        assert_eq!(h.dtype, Dtype::U16);
        assert_eq!(h.name.as_deref(), Some("part.vol"));
        assert_eq!(h.spacing, Some([0.05; 3]));
        assert_eq!((h.skip, h.endian), (0, Endian::Little));
    }

    #[test]
    fn bom_comments_case_and_other_blocks_are_tolerated() {
        let text = "\u{FEFF}; written by hand\n{volume1}\n\n[FILE1]\nsize=4 5 6\n\
            BITSPERELEMENT= 8\n# comment\nname =a.raw\nskipheader = 12\n\
            {volumeprimitive12}\n[geometry]\nresolution = 9 9 9\n\
            {volume1}\n[Geometry]\nResolution = 20 20 40\nUnit = um\n[description]\ntext = x = y\n";
        let h = parse_vgi(text.as_bytes()).unwrap();
        assert_eq!((h.dims, h.dtype, h.skip), ([4, 5, 6], Dtype::U8, 12));
        assert_eq!(h.spacing, Some([0.02, 0.02, 0.04]));
    }

    #[test]
    fn datatypes_and_bits_combine() {
        assert_eq!(vgi_dtype(None, Some("32")), Ok(Dtype::F32));
        assert_eq!(
            vgi_dtype(Some("signed  integer"), Some("16")),
            Ok(Dtype::I16)
        );
        assert_eq!(vgi_dtype(Some("float"), None), Ok(Dtype::F32));
        assert_eq!(
            vgi_dtype(Some("unsigned integer"), Some("32")),
            Ok(Dtype::U32)
        );
        assert!(vgi_dtype(Some("complex"), Some("64"))
            .unwrap_err()
            .contains("unknown"));
        assert!(vgi_dtype(Some("float"), Some("16")).is_err());
        assert!(vgi_dtype(None, None).is_err());
        assert!(parse_vgi(b"[file1]\nSize = 2 2 2\nBitsPerElement = 12\n").is_err());
        assert!(parse_vgi(b"[geometry]\nresolution = 1\n")
            .unwrap_err()
            .contains("[file1]"));
    }
}
