//! MetaImage volumes (ITK/VTK `.mhd` with a separate data file, `.mha` with
//! the data after the header).
//!
//! In: a header path. Out: a [`SliceSource`]. The header is `Key = Value` lines
//! (keys case-insensitive, spaces around `=` optional, Windows line endings
//! allowed) ending with `ElementDataFile`, after which `LOCAL` data begin.
//! [`parse_meta_header`] is a pure function over bytes; [`open_meta`] adds the I/O.
//!
//! Read: `NDims` (3), `DimSize`, `ElementType`, `ElementSpacing` (or
//! `ElementSize`), `Offset`/`Origin`/`Position`, `ElementNumberOfChannels`,
//! `BinaryDataByteOrderMSB`/`ElementByteOrderMSB`, `HeaderSize` (−1: data at the
//! end), `CompressedData` (zlib), `TransformMatrix` (identity only),
//! `ElementDataFile`: `LOCAL`, one file name, `LIST` (one file per z-slice,
//! the names on the lines after it; `LIST 2D` likewise), or a numbered
//! pattern `slice%03d.raw MIN MAX STEP` (printf `%d` with optional width and
//! zero padding). Per-slice files are read in turn by [`super::slicefiles`];
//! `HeaderSize` applies to each of them.

use super::bytes::{
    check_spacing, open_data, resolve_data_file, volume_bytes, Codec, DataFile, DataSpec,
    HeaderVolume, OpenOptions, Skip,
};
use super::slicefiles::open_slice_files;
use super::text::{
    line_text, parse_f64s, parse_triple, parse_usizes, read_prefix, Lines, HEADER_LIMIT,
};
use super::{Dtype, Endian, RawLayout, SliceSource};
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

type Msg<T> = std::result::Result<T, String>;

/// Where a MetaImage's samples are.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MetaDataFile {
    /// `LOCAL`: right after the header, in the same file.
    Local,
    /// A file name, relative to the header's directory.
    File(String),
    /// `LIST`: one file per z-slice, in z order, relative to the header's directory.
    List(Vec<String>),
    /// `pattern MIN MAX STEP`: the pattern and the file names it expands to.
    Numbered { pattern: String, files: Vec<String> },
}

/// What a MetaImage header says, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct MetaHeader {
    /// `DimSize`.
    pub dims: [usize; 3],
    /// `ElementNumberOfChannels` (default 1).
    pub components: usize,
    /// `ElementType`.
    pub dtype: Dtype,
    /// From `BinaryDataByteOrderMSB` / `ElementByteOrderMSB` (default little).
    pub endian: Endian,
    /// `ElementSpacing` (or `ElementSize`).
    pub spacing: Option<[f64; 3]>,
    /// `Offset` / `Origin` / `Position`.
    pub origin: Option<[f64; 3]>,
    /// `ElementDataFile`.
    pub data_file: MetaDataFile,
    /// `HeaderSize`: bytes to skip before the data; −1 = data at the end.
    pub header_size: i64,
    /// `CompressedData = True` (a zlib stream).
    pub compressed: bool,
    /// Offset just past the `ElementDataFile` line (where `LOCAL` data start).
    pub header_len: usize,
}

/// Parses and validates a MetaImage header from the start of `bytes`; stops
/// after the `ElementDataFile` line. Errors are messages without the file name.
pub fn parse_meta_header(bytes: &[u8]) -> Msg<MetaHeader> {
    let mut keys: HashMap<String, String> = HashMap::new();
    for line in Lines::new(bytes) {
        let text = line_text(&line)?;
        if text.trim().is_empty() || text.trim_start().starts_with('#') {
            continue;
        }
        let (key, value) = text.split_once('=').ok_or_else(|| {
            format!(
                "line {} is not 'Key = Value': '{text}' (not a MetaImage header?)",
                line.number
            )
        })?;
        let key = key.trim().to_ascii_lowercase();
        let value = value.trim().to_string();
        if key == "elementdatafile" {
            if !line.terminated && value.is_empty() {
                break;
            }
            return validate(&keys, &value, line.end, &bytes[line.end..]);
        }
        if keys.insert(key.clone(), value).is_some() {
            return Err(format!("key '{key}' appears twice (line {})", line.number));
        }
    }
    Err("missing 'ElementDataFile' (it must be the last line of a MetaImage header)".into())
}

/// Builds the header from its keys and the `ElementDataFile` value (`rest`:
/// the bytes after that line, where a `LIST` names its files).
fn validate(
    keys: &HashMap<String, String>,
    data_file: &str,
    header_len: usize,
    rest: &[u8],
) -> Msg<MetaHeader> {
    let get = |k: &str| keys.get(k).map(String::as_str);
    if let Some(t) = get("objecttype") {
        if !t.eq_ignore_ascii_case("image") {
            return Err(format!("'ObjectType = {t}': crease reads images only"));
        }
    }
    match get("ndims") {
        Some("3") => {}
        Some(n) => {
            return Err(format!(
                "'NDims = {n}' is not supported: crease reads 3-D images"
            ))
        }
        None => return Err("missing 'NDims'".into()),
    }
    let dims = parse_dims(get("dimsize").ok_or("missing 'DimSize'")?)?;
    let dtype = meta_dtype(get("elementtype").ok_or("missing 'ElementType'")?)?;
    let components = parse_channels(get("elementnumberofchannels"))?;
    volume_bytes(dims, components, dtype.size())?;
    if get("binarydata").is_some_and(|v| parse_bool(v, "BinaryData") == Ok(false)) {
        return Err("'BinaryData = False' (ASCII samples) is not supported".into());
    }
    let msb = get("binarydatabyteordermsb").or(get("elementbyteordermsb"));
    let msb = msb
        .map(|v| parse_bool(v, "BinaryDataByteOrderMSB"))
        .transpose()?;
    let spacing = get("elementspacing").or(get("elementsize"));
    let spacing = spacing
        .map(|s| parse_triple(s, "ElementSpacing"))
        .transpose()?;
    if let Some(s) = spacing {
        check_spacing(s)?;
    }
    let origin = get("offset").or(get("origin")).or(get("position"));
    let origin = origin.map(|s| parse_triple(s, "Offset")).transpose()?;
    for key in ["transformmatrix", "rotation", "orientation"] {
        if let Some(m) = get(key) {
            check_identity(m, key)?;
        }
    }
    let compressed = get("compresseddata")
        .map(|v| parse_bool(v, "CompressedData"))
        .transpose()?;
    let header_size = parse_header_size(get("headersize"))?;
    if compressed == Some(true) && header_size == -1 {
        return Err("'HeaderSize = -1' (data at the end) needs uncompressed data".into());
    }
    Ok(MetaHeader {
        dims,
        components,
        dtype,
        endian: if msb == Some(true) {
            Endian::Big
        } else {
            Endian::Little
        },
        spacing,
        origin,
        data_file: parse_data_file(data_file, rest, dims[2])?,
        header_size,
        compressed: compressed == Some(true),
        header_len,
    })
}

/// `DimSize`: three sizes.
fn parse_dims(s: &str) -> Msg<[usize; 3]> {
    match parse_usizes(s, "DimSize")?[..] {
        [x, y, z] => Ok([x, y, z]),
        ref v => Err(format!(
            "'DimSize = {s}' has {} values; NDims is 3",
            v.len()
        )),
    }
}

/// The MetaImage `ElementType`.
pub(crate) fn meta_dtype(t: &str) -> Msg<Dtype> {
    Ok(match t.to_ascii_uppercase().as_str() {
        "MET_UCHAR" => Dtype::U8,
        "MET_CHAR" => Dtype::I8,
        "MET_USHORT" => Dtype::U16,
        "MET_SHORT" => Dtype::I16,
        "MET_UINT" => Dtype::U32,
        "MET_INT" => Dtype::I32,
        "MET_FLOAT" => Dtype::F32,
        "MET_DOUBLE" => Dtype::F64,
        "MET_LONG" | "MET_ULONG" | "MET_LONG_LONG" | "MET_ULONG_LONG" => {
            return Err(format!(
                "ElementType {t} is not supported: crease reads 8-, 16- and 32-bit integers, float and double"
            ))
        }
        _ => return Err(format!("unknown ElementType '{t}'")),
    })
}

/// `ElementNumberOfChannels`: a positive count, 1 when absent.
fn parse_channels(v: Option<&str>) -> Msg<usize> {
    match v.map(str::parse::<usize>) {
        None => Ok(1),
        Some(Ok(n)) if n >= 1 => Ok(n),
        _ => Err(format!(
            "'ElementNumberOfChannels' must be a positive integer, found '{}'",
            v.unwrap_or_default()
        )),
    }
}

/// `True`/`False` (also `1`/`0`), case-insensitive.
fn parse_bool(v: &str, key: &str) -> Msg<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(format!("'{key}' must be True or False, found '{v}'")),
    }
}

/// `HeaderSize`: an integer ≥ −1, 0 when absent.
fn parse_header_size(v: Option<&str>) -> Msg<i64> {
    match v.map(str::parse::<i64>) {
        None => Ok(0),
        Some(Ok(n)) if n >= -1 => Ok(n),
        _ => Err(format!(
            "'HeaderSize' must be an integer >= -1, found '{}'",
            v.unwrap_or_default()
        )),
    }
}

/// A 3×3 orientation must be the identity: crease reads axis-aligned grids.
fn check_identity(m: &str, key: &str) -> Msg<()> {
    let v = parse_f64s(m, key)?;
    let identity = v.len() == 9
        && v.iter()
            .enumerate()
            .all(|(i, &x)| (x - if i % 4 == 0 { 1.0 } else { 0.0 }).abs() <= 1e-6);
    if identity {
        Ok(())
    } else {
        Err(format!(
            "'{key} = {m}' is not the identity: rotated grids are not supported, because the \
             paper's cube geometry assumes axes along x, y and z; resample the volume first"
        ))
    }
}

/// `ElementDataFile`: `LOCAL`, one file, `LIST` (names in `rest`) or a
/// numbered pattern; per-slice forms must name exactly `nz` files.
fn parse_data_file(v: &str, rest: &[u8], nz: usize) -> Msg<MetaDataFile> {
    if v.is_empty() {
        return Err("'ElementDataFile' is empty".into());
    }
    if v.eq_ignore_ascii_case("local") {
        return Ok(MetaDataFile::Local);
    }
    let tokens: Vec<&str> = v.split_whitespace().collect();
    if tokens[0].eq_ignore_ascii_case("list") {
        return parse_list(&tokens[1..], rest, nz).map(MetaDataFile::List);
    }
    if tokens[0].contains('%') {
        let files = expand_pattern(&tokens, nz)?;
        let pattern = tokens[0].to_string();
        return Ok(MetaDataFile::Numbered { pattern, files });
    }
    Ok(MetaDataFile::File(v.to_string()))
}

/// The file names of `ElementDataFile = LIST [2D]`: the non-blank lines after it.
fn parse_list(args: &[&str], rest: &[u8], nz: usize) -> Msg<Vec<String>> {
    match args {
        [] => {}
        [d] if d.eq_ignore_ascii_case("2d") || *d == "2" => {}
        _ => {
            return Err(format!(
                "'ElementDataFile = LIST {}': crease reads lists of 2-D slice files only",
                args.join(" ")
            ))
        }
    }
    let mut names = Vec::new();
    for line in Lines::new(rest) {
        let text = line_text(&line).map_err(|_| {
            format!(
                "line {} of the LIST of slice files is not a file name",
                line.number
            )
        })?;
        if !text.trim().is_empty() {
            names.push(text.trim().to_string());
        }
    }
    if names.len() != nz {
        return Err(format!(
            "'ElementDataFile = LIST' names {} slice files, but DimSize has {nz} slices",
            names.len()
        ));
    }
    Ok(names)
}

/// The names of `ElementDataFile = pattern MIN MAX STEP [2]`.
fn expand_pattern(tokens: &[&str], nz: usize) -> Msg<Vec<String>> {
    let bad = || {
        format!(
            "'ElementDataFile = {}': a numbered pattern needs 'name%03d.raw MIN MAX STEP'",
            tokens.join(" ")
        )
    };
    let num = |i: usize| tokens.get(i).and_then(|t| t.parse::<i64>().ok());
    let (Some(min), Some(max), Some(step)) = (num(1), num(2), num(3)) else {
        return Err(bad());
    };
    if step == 0 || tokens.len() > 5 || (max - min).signum() * step.signum() < 0 {
        return Err(bad());
    }
    let count = (max - min) / step + 1;
    if count != nz as i64 {
        return Err(format!(
            "'ElementDataFile = {}' names {count} slice files, but DimSize has {nz} slices",
            tokens.join(" ")
        ));
    }
    (0..count)
        .map(|k| printf_int(tokens[0], min + k * step))
        .collect()
}

/// Formats `n` into `pattern`'s one `%d` / `%i` conversion (flags `0`,
/// width); `%%` is a literal `%`.
pub(crate) fn printf_int(pattern: &str, n: i64) -> Msg<String> {
    let mut out = String::new();
    let mut chars = pattern.chars().peekable();
    let mut used = false;
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        let mut spec = String::new();
        while let Some(&d) = chars.peek().filter(|d| d.is_ascii_digit()) {
            spec.push(d);
            chars.next();
        }
        if used || !matches!(chars.next(), Some('d' | 'i')) {
            return Err(format!(
                "'{pattern}': the pattern must hold exactly one %d conversion"
            ));
        }
        used = true;
        let width: usize = spec.parse().unwrap_or(0);
        if spec.starts_with('0') {
            out.push_str(&format!("{n:0width$}"));
        } else {
            out.push_str(&format!("{n:width$}"));
        }
    }
    if !used {
        return Err(format!("'{pattern}': the pattern has no %d conversion"));
    }
    Ok(out)
}

/// Opens a MetaImage file (`.mhd` or `.mha`) as a stream of z-slices.
///
/// `layout.spacing`, when given, replaces the header's spacing; the other raw
/// flags do not apply to a file with a header and are ignored.
pub fn open_meta(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let (prefix, _) = read_prefix(Path::new(path), HEADER_LIMIT)?;
    let h = parse_meta_header(&prefix).map_err(|m| Error::input(path, m))?;
    let where_ = match &h.data_file {
        MetaDataFile::Local => "attached".to_string(),
        MetaDataFile::File(_) => "detached".to_string(),
        MetaDataFile::List(f) => format!("LIST of {} slice files", f.len()),
        MetaDataFile::Numbered { pattern, files } => {
            format!("{} slice files {pattern}", files.len())
        }
    };
    let enc = if h.compressed { "zlib" } else { "raw" };
    let info = HeaderVolume {
        path,
        format: format!("MetaImage ({where_}, {enc})"),
        dims: h.dims,
        spacing: h.spacing,
        origin: h.origin,
        dtype: h.dtype,
        endian: h.endian,
        components: h.components,
    }
    .info(layout.spacing)?;
    match &h.data_file {
        MetaDataFile::List(names) | MetaDataFile::Numbered { files: names, .. } => {
            let files = names.iter().map(|n| resolve_data_file(path, n)).collect();
            let spec = data_spec(path, &h);
            open_slice_files(info, files, spec.skip, spec.codec, path)
        }
        _ => open_data(info, &data_spec(path, &h), opts),
    }
}

/// Where the samples of header `h` (read from `path`) are. `HeaderSize` counts
/// from the start of a separate data file, and from the end of the header for
/// `LOCAL` data.
fn data_spec(path: &str, h: &MetaHeader) -> DataSpec {
    let skip = if h.header_size == -1 {
        Skip::ToEnd
    } else {
        Skip::Bytes(h.header_size as u64)
    };
    let (file, offset, named_by) = match &h.data_file {
        MetaDataFile::Local => (PathBuf::from(path), h.header_len as u64, None),
        MetaDataFile::File(name) => (resolve_data_file(path, name), 0, Some(path.to_string())),
        // Per-slice files are opened one by one; only skip and codec apply.
        MetaDataFile::List(_) | MetaDataFile::Numbered { .. } => {
            (PathBuf::from(path), 0, Some(path.to_string()))
        }
    };
    DataSpec {
        file: DataFile::Path(file),
        file_offset: offset,
        line_skip: 0,
        skip,
        codec: if h.compressed {
            Codec::Zlib
        } else {
            Codec::Plain
        },
        exact_size: false,
        named_by,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_case_insensitive_and_local_data_follow_the_last_line() {
        let text = b"objecttype=Image\r\nNDIMS = 3\r\nDimSize= 4 5 6\r\nelementtype =MET_SHORT\r\n\
                    ElementSize = 0.5 0.5 2\r\nPosition = 1 2 3\r\nElementByteOrderMSB = True\r\n\
                    ElementDataFile = LOCAL\r\n\x00\xffdata";
        let h = parse_meta_header(text).unwrap();
        assert_eq!(h.dims, [4, 5, 6]);
        assert_eq!(h.dtype, Dtype::I16);
        assert_eq!(h.endian, Endian::Big);
        assert_eq!(h.spacing, Some([0.5, 0.5, 2.0]));
        assert_eq!(h.origin, Some([1.0, 2.0, 3.0]));
        assert_eq!(h.data_file, MetaDataFile::Local);
        assert_eq!(&text[h.header_len..], b"\x00\xffdata");
    }

    #[test]
    fn rotations_lists_and_64_bit_types_are_refused() {
        let base = "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n";
        let e = parse_meta_header(
            format!("{base}TransformMatrix = 0 1 0 1 0 0 0 0 1\nElementDataFile = LOCAL\n")
                .as_bytes(),
        )
        .unwrap_err();
        assert!(e.contains("not the identity"), "{e}");
        assert!(parse_meta_header(
            format!("{base}TransformMatrix = 1 0 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n")
                .as_bytes()
        )
        .is_ok());
        let e = parse_meta_header(format!("{base}ElementDataFile = LIST\na.raw\n").as_bytes())
            .unwrap_err();
        assert!(e.contains("names 1 slice files"), "{e}");
        assert!(meta_dtype("MET_LONG_LONG")
            .unwrap_err()
            .contains("not supported"));
        let e = parse_meta_header(base.as_bytes()).unwrap_err();
        assert!(e.contains("ElementDataFile"), "{e}");
    }

    #[test]
    fn lists_and_numbered_patterns_name_one_file_per_slice() {
        let base = "NDims = 3\nDimSize = 2 2 3\nElementType = MET_UCHAR\n";
        let text =
            format!("{base}ElementDataFile = LIST 2D\r\ns1.raw\r\n\r\nsub/s 2.raw\r\ns3.raw\r\n");
        let h = parse_meta_header(text.as_bytes()).unwrap();
        let names = ["s1.raw", "sub/s 2.raw", "s3.raw"]
            .map(String::from)
            .to_vec();
        assert_eq!(h.data_file, MetaDataFile::List(names));
        let text = format!("{base}ElementDataFile = im%03d.raw 8 12 2\n");
        let h = parse_meta_header(text.as_bytes()).unwrap();
        let files = ["im008.raw", "im010.raw", "im012.raw"]
            .map(String::from)
            .to_vec();
        let pattern = "im%03d.raw".to_string();
        assert_eq!(h.data_file, MetaDataFile::Numbered { pattern, files });
        let e = parse_meta_header(format!("{base}ElementDataFile = im%d.raw 0 9 1\n").as_bytes())
            .unwrap_err();
        assert!(e.contains("names 10 slice files"), "{e}");
        assert!(
            parse_meta_header(format!("{base}ElementDataFile = im%d.raw\n").as_bytes()).is_err()
        );
        assert_eq!(printf_int("a%4d", 7).unwrap(), "a   7");
        assert_eq!(printf_int("100%%_%i", 3).unwrap(), "100%_3");
        assert!(printf_int("a%d%d", 1).is_err());
        assert!(printf_int("a%s", 1).is_err());
    }
}
