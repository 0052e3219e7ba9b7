//! NRRD volumes (`.nrrd` attached, `.nhdr` detached), after the teem format
//! specification (NRRD0001–NRRD0005).
//!
//! In: a header path. Out: a [`SliceSource`] over the samples, which live after
//! the header's blank line (attached) or in the `data file` it names (detached,
//! relative to the header's directory). [`parse_nrrd_header`] is a pure function
//! over bytes; [`open_nrrd`] adds the I/O.
//!
//! Read: `dimension` (3, or 4 with a first axis of 3 vector components), `type`
//! (every spelling of 8/16/32-bit integers, `float`, `double`), `sizes`,
//! `endian`, `encoding` (`raw`, `gzip`), `spacings` or axis-aligned
//! `space directions`, `space origin`, `byte skip` (−1: data at the end),
//! `line skip`, `data file` (a `*.zst` data file is zstd-decoded). Comments,
//! `key:=value` pairs and descriptive fields (`kinds`, `content`, ...) are ignored.

use super::bytes::{
    check_spacing, open_data, resolve_data_file, volume_bytes, Codec, DataFile, DataSpec,
    HeaderVolume, OpenOptions, Skip,
};
use super::text::{
    escape_prefix, line_text, parse_f64s, parse_paren_vector, parse_usizes, read_prefix,
    split_vector_list, Lines, HEADER_LIMIT,
};
use super::{Dtype, Endian, RawLayout, SliceSource};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

type Msg<T> = std::result::Result<T, String>;

/// The encodings crease reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NrrdEncoding {
    /// `raw`: plain samples.
    Raw,
    /// `gzip` / `gz`.
    Gzip,
}

/// What a NRRD header says, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct NrrdHeader {
    /// The `N` of the `NRRD000N` magic.
    pub version: u8,
    /// Samples along x, y, z (the spatial axes).
    pub dims: [usize; 3],
    /// 1, or 3 for a 4-D file whose first axis holds vector components.
    pub components: usize,
    /// Sample type.
    pub dtype: Dtype,
    /// Byte order (`None` when absent: only allowed for 1-byte types).
    pub endian: Option<Endian>,
    /// Encoding of the data.
    pub encoding: NrrdEncoding,
    /// Spacing of the spatial axes, from `space directions` or `spacings`.
    pub spacing: Option<[f64; 3]>,
    /// `space origin`.
    pub origin: Option<[f64; 3]>,
    /// `byte skip`; −1 means the data are the last bytes of the file.
    pub byte_skip: i64,
    /// `line skip`.
    pub line_skip: u64,
    /// `data file` (detached header), as written.
    pub data_file: Option<String>,
    /// Bytes of header, including the blank line that ends it (if any).
    pub header_len: usize,
    /// True if a blank line ended the header (attached data follow it).
    pub blank_line: bool,
}

/// The raw text of the fields crease uses, gathered before validation.
#[derive(Default)]
struct Fields {
    dimension: Option<String>,
    dtype: Option<String>,
    sizes: Option<String>,
    endian: Option<String>,
    encoding: Option<String>,
    spacings: Option<String>,
    directions: Option<String>,
    origin: Option<String>,
    byte_skip: Option<String>,
    line_skip: Option<String>,
    data_file: Option<String>,
}

impl Fields {
    /// The slot for a field name (lower case, single spaces), or `None` for
    /// fields crease ignores.
    fn slot(&mut self, name: &str) -> Option<&mut Option<String>> {
        Some(match name {
            "dimension" => &mut self.dimension,
            "type" => &mut self.dtype,
            "sizes" => &mut self.sizes,
            "endian" => &mut self.endian,
            "encoding" => &mut self.encoding,
            "spacings" => &mut self.spacings,
            "space directions" => &mut self.directions,
            "space origin" => &mut self.origin,
            "byte skip" | "byteskip" => &mut self.byte_skip,
            "line skip" | "lineskip" => &mut self.line_skip,
            "data file" | "datafile" => &mut self.data_file,
            _ => return None,
        })
    }
}

/// Parses and validates a NRRD header from the start of `bytes`.
///
/// The header ends at the first blank line (attached data follow) or at the
/// end of `bytes` (a detached header). Errors are messages for the user,
/// without the file name.
pub fn parse_nrrd_header(bytes: &[u8]) -> Msg<NrrdHeader> {
    let mut lines = Lines::new(bytes);
    let version = check_magic(lines.next().map(|l| l.bytes).unwrap_or(b""))?;
    let mut fields = Fields::default();
    let mut header_len = bytes.len();
    let mut blank_line = false;
    for line in lines {
        if line.bytes.is_empty() {
            (header_len, blank_line) = (line.end, true);
            break;
        }
        let text = line_text(&line)?;
        read_line(text, line.number, &mut fields)?;
    }
    let mut h = validate(&fields, version)?;
    h.header_len = header_len;
    h.blank_line = blank_line;
    Ok(h)
}

/// Checks the `NRRD000N` magic line and returns N.
fn check_magic(first: &[u8]) -> Msg<u8> {
    let found = escape_prefix(first, 16);
    let rest = first.strip_prefix(b"NRRD000").ok_or_else(|| {
        format!("bad magic: not a NRRD file (expected NRRD0001..NRRD0005, found \"{found}\")")
    })?;
    match rest.trim_ascii_end() {
        [v @ b'1'..=b'5'] => Ok(v - b'0'),
        _ => Err(format!(
            "unsupported NRRD version \"{found}\": crease reads NRRD0001..NRRD0005"
        )),
    }
}

/// Files one header line (comment, `key:=value` or `field: value`) into `fields`.
fn read_line(text: &str, number: usize, fields: &mut Fields) -> Msg<()> {
    if text.starts_with('#') {
        return Ok(());
    }
    let field = text.find(": ");
    let pair = text.find(":=");
    match (field, pair) {
        (_, Some(p)) if field.is_none_or(|f| p < f) => Ok(()), // key:=value: ignored
        (Some(f), _) => {
            let name = text[..f].split_whitespace().collect::<Vec<_>>().join(" ");
            let name = name.to_ascii_lowercase();
            let value = text[f + 2..].trim().to_string();
            match fields.slot(&name) {
                Some(slot) if slot.is_some() => {
                    Err(format!("field '{name}' appears twice (line {number})"))
                }
                Some(slot) => {
                    *slot = Some(value);
                    Ok(())
                }
                None => Ok(()), // kinds, content, centers, space, units...: not needed
            }
        }
        _ => Err(format!(
            "line {number} is neither 'field: value', 'key:=value' nor a comment: '{text}'"
        )),
    }
}

/// Turns the gathered field text into a validated header.
fn validate(f: &Fields, version: u8) -> Msg<NrrdHeader> {
    let dimension = parse_dimension(f.dimension.as_deref())?;
    let dtype = nrrd_dtype(f.dtype.as_deref().ok_or("missing 'type' field")?)?;
    let sizes = f.sizes.as_deref().ok_or("missing 'sizes' field")?;
    let (dims, components) = parse_sizes(sizes, dimension)?;
    volume_bytes(dims, components, dtype.size())?;
    let encoding = parse_encoding(f.encoding.as_deref().ok_or("missing 'encoding' field")?)?;
    let endian = parse_endian(f.endian.as_deref(), dtype)?;
    let spacing = match (&f.directions, &f.spacings) {
        (Some(d), _) => Some(parse_directions(d, dimension)?),
        (None, Some(s)) => Some(parse_spacings(s, dimension)?),
        (None, None) => None,
    };
    let origin = f.origin.as_deref().map(parse_origin).transpose()?;
    let byte_skip = parse_int(f.byte_skip.as_deref(), "byte skip", -1)?;
    let line_skip = parse_int(f.line_skip.as_deref(), "line skip", 0)? as u64;
    if byte_skip == -1 && encoding != NrrdEncoding::Raw {
        return Err("'byte skip: -1' (data at the end of the file) needs encoding raw".into());
    }
    let data_file = f.data_file.as_deref().map(check_data_file).transpose()?;
    Ok(NrrdHeader {
        version,
        dims,
        components,
        dtype,
        endian,
        encoding,
        spacing,
        origin,
        byte_skip,
        line_skip,
        data_file,
        header_len: 0,
        blank_line: false,
    })
}

/// `dimension`: 3, or 4 for a field of vectors.
fn parse_dimension(v: Option<&str>) -> Msg<usize> {
    let v = v.ok_or("missing 'dimension' field")?;
    match v.parse::<usize>() {
        Ok(d @ (3 | 4)) => Ok(d),
        Ok(d) => Err(format!(
            "'dimension: {d}' is not supported: crease reads 3-D volumes (and 4-D files whose first axis holds 3-vectors)"
        )),
        Err(_) => Err(format!("'dimension' must be an integer, found '{v}'")),
    }
}

/// The NRRD `type` field, in any of its spellings.
pub(crate) fn nrrd_dtype(t: &str) -> Msg<Dtype> {
    let norm = t.split_whitespace().collect::<Vec<_>>().join(" ");
    Ok(match norm.to_ascii_lowercase().as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Dtype::U8,
        "signed char" | "int8" | "int8_t" => Dtype::I8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            Dtype::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => Dtype::U16,
        "int" | "signed int" | "int32" | "int32_t" => Dtype::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => Dtype::U32,
        "float" => Dtype::F32,
        "double" => Dtype::F64,
        "longlong" | "long long" | "long long int" | "signed long long"
        | "signed long long int" | "int64" | "int64_t" | "ulonglong" | "unsigned long long"
        | "unsigned long long int" | "uint64" | "uint64_t" => {
            return Err(format!(
                "type '{norm}' (64-bit integers) is not supported: convert to 32-bit integers or double"
            ))
        }
        "block" => return Err("type 'block' is not supported: crease reads numeric samples".into()),
        _ => return Err(format!("unknown type '{norm}'")),
    })
}

/// `sizes`: the spatial dims, and the component count of a 4-D file.
fn parse_sizes(s: &str, dimension: usize) -> Msg<([usize; 3], usize)> {
    let v = parse_usizes(s, "sizes")?;
    if v.len() != dimension {
        return Err(format!(
            "'sizes: {s}' has {} values but 'dimension' is {dimension}",
            v.len()
        ));
    }
    let (components, d) = if dimension == 4 {
        (v[0], &v[1..])
    } else {
        (1, &v[..])
    };
    if dimension == 4 && components != 3 {
        return Err(format!(
            "a 4-D NRRD must have a first (vector) axis of size 3, found {components}: \
             crease reads scalar volumes and 3-vector fields"
        ));
    }
    Ok(([d[0], d[1], d[2]], components))
}

/// `encoding`: raw or gzip.
fn parse_encoding(e: &str) -> Msg<NrrdEncoding> {
    match e.to_ascii_lowercase().as_str() {
        "raw" => Ok(NrrdEncoding::Raw),
        "gzip" | "gz" => Ok(NrrdEncoding::Gzip),
        other => Err(format!(
            "encoding '{other}' is not supported: crease reads 'raw' and 'gzip' \
             (convert with: unu save -e raw)"
        )),
    }
}

/// `endian`: required for multi-byte samples.
fn parse_endian(e: Option<&str>, dtype: Dtype) -> Msg<Option<Endian>> {
    match e.map(|s| s.to_ascii_lowercase()) {
        Some(s) if s == "little" => Ok(Some(Endian::Little)),
        Some(s) if s == "big" => Ok(Some(Endian::Big)),
        Some(s) => Err(format!("'endian' must be little or big, found '{s}'")),
        None if dtype.size() > 1 => Err(format!(
            "missing 'endian' field (required for {}-byte samples)",
            dtype.size()
        )),
        None => Ok(None),
    }
}

/// `spacings`: one per axis; the vector axis of a 4-D file may hold anything.
fn parse_spacings(s: &str, dimension: usize) -> Msg<[f64; 3]> {
    let v = parse_f64s(s, "spacings")?;
    if v.len() != dimension {
        return Err(format!(
            "'spacings: {s}' has {} values but 'dimension' is {dimension}",
            v.len()
        ));
    }
    let sp = &v[dimension - 3..];
    let spacing = [sp[0], sp[1], sp[2]];
    check_spacing(spacing)?;
    Ok(spacing)
}

/// `space directions`: axis-aligned vectors, whose lengths are the spacings.
fn parse_directions(s: &str, dimension: usize) -> Msg<[f64; 3]> {
    let items = split_vector_list(s)?;
    if items.len() != dimension {
        return Err(format!(
            "'space directions' has {} entries but 'dimension' is {dimension}",
            items.len()
        ));
    }
    if dimension == 4 && items[0] != "none" {
        return Err(format!(
            "'space directions': the vector axis must be 'none', found '{}'",
            items[0]
        ));
    }
    let mut spacing = [0.0; 3];
    for (axis, item) in items[dimension - 3..].iter().enumerate() {
        spacing[axis] = axis_length(item, axis)?;
    }
    check_spacing(spacing)?;
    Ok(spacing)
}

/// The length of one spatial axis's direction vector, which must point along
/// that axis (a negative direction is read as its length: the grid is not flipped).
fn axis_length(item: &str, axis: usize) -> Msg<f64> {
    let v = parse_paren_vector(item, "space directions")?;
    if v.len() != 3 {
        return Err(format!(
            "'space directions': '{item}' has {} components; crease reads 3-D space",
            v.len()
        ));
    }
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let off_axis = (0..3)
        .filter(|&j| j != axis)
        .map(|j| v[j].abs())
        .fold(0.0, f64::max);
    if len == 0.0 || off_axis > 1e-6 * len {
        return Err(format!(
            "'space directions' {item} of axis {axis} is not axis-aligned, which is unsupported: crease reads only \
             grids whose axes run along x, y and z (diagonal direction vectors), because the \
             paper's cube geometry and spacing map assume it; resample the volume first"
        ));
    }
    Ok(len)
}

/// `space origin: (x,y,z)`.
fn parse_origin(s: &str) -> Msg<[f64; 3]> {
    let v = parse_paren_vector(s, "space origin")?;
    match v[..] {
        [x, y, z] => Ok([x, y, z]),
        _ => Err(format!(
            "'space origin' must have 3 components, found '{s}'"
        )),
    }
}

/// An integer field at least `min`, 0 when absent.
fn parse_int(v: Option<&str>, name: &str, min: i64) -> Msg<i64> {
    let Some(v) = v else { return Ok(0) };
    match v.parse::<i64>() {
        Ok(n) if n >= min => Ok(n),
        _ => Err(format!("'{name}' must be an integer >= {min}, found '{v}'")),
    }
}

/// `data file`: a single file name; the multi-file forms are refused.
fn check_data_file(v: &str) -> Msg<String> {
    if v.is_empty() {
        return Err("'data file' is empty".into());
    }
    if v == "LIST" || v.starts_with("LIST ") {
        return Err("'data file: LIST' (one file per slice) is not supported yet".into());
    }
    if v.contains('%') {
        return Err(format!(
            "'data file: {v}' (numbered files from a format string) is not supported yet"
        ));
    }
    Ok(v.to_string())
}

/// Opens a NRRD file (attached or detached) as a stream of z-slices.
///
/// `layout.spacing`, when given, replaces the header's spacing; the other raw
/// flags do not apply to a file with a header and are ignored.
pub fn open_nrrd(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let p = Path::new(path);
    let (prefix, size) = read_prefix(p, HEADER_LIMIT)?;
    let h = parse_nrrd_header(&prefix).map_err(|m| Error::input(path, m))?;
    let (spec, where_) = data_spec(path, &h, prefix.len() as u64, size)?;
    let enc = match spec.codec {
        Codec::Zstd => "zstd",
        Codec::Gzip => "gzip",
        _ => "raw",
    };
    let info = HeaderVolume {
        path,
        format: format!("NRRD ({where_}, {enc})"),
        dims: h.dims,
        spacing: h.spacing,
        origin: h.origin,
        dtype: h.dtype,
        endian: h.endian.unwrap_or_default(),
        components: h.components,
    }
    .info(layout.spacing)?;
    open_data(info, &spec, opts)
}

/// Where the samples of header `h` (read from `path`) are, and whether the
/// header is attached or detached.
fn data_spec(path: &str, h: &NrrdHeader, read: u64, size: u64) -> Result<(DataSpec, &'static str)> {
    let skip = if h.byte_skip == -1 {
        Skip::ToEnd
    } else {
        Skip::Bytes(h.byte_skip as u64)
    };
    let mut spec = DataSpec {
        file: DataFile::Path(PathBuf::from(path)),
        file_offset: h.header_len as u64,
        line_skip: h.line_skip,
        skip,
        codec: if h.encoding == NrrdEncoding::Gzip {
            Codec::Gzip
        } else {
            Codec::Plain
        },
        exact_size: false,
        named_by: None,
    };
    let Some(name) = &h.data_file else {
        if !h.blank_line {
            let why = if read < size {
                "no blank line ends the header within its first MiB"
            } else {
                "the header names no 'data file' and has no blank line followed by data"
            };
            return Err(Error::input(path, format!("no sample data: {why}")));
        }
        return Ok((spec, "attached"));
    };
    let data = resolve_data_file(path, name);
    if name.to_ascii_lowercase().ends_with(".zst") {
        if spec.codec != Codec::Plain {
            return Err(Error::input(
                path,
                format!("data file '{name}' is zstd but 'encoding' is gzip: write 'encoding: raw' for a .zst data file"),
            ));
        }
        spec.codec = Codec::Zstd;
    }
    spec.file = DataFile::Path(data);
    spec.file_offset = 0;
    spec.named_by = Some(path.to_string());
    Ok((spec, "detached"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Msg<NrrdHeader> {
        parse_nrrd_header(s.as_bytes())
    }

    #[test]
    fn attached_header_ends_at_the_blank_line() {
        let text = "NRRD0004\n# c\ntype: float\ndimension: 3\nsizes: 2 3 4\nendian: big\n\
                    encoding: raw\nfoo:=bar: baz\nspacings: 1 2 3\n\n\x00\x01binary";
        let h = parse(text).unwrap();
        assert_eq!(h.dims, [2, 3, 4]);
        assert_eq!(h.dtype, Dtype::F32);
        assert_eq!(h.endian, Some(Endian::Big));
        assert_eq!(h.spacing, Some([1.0, 2.0, 3.0]));
        assert!(h.blank_line);
        assert_eq!(&text.as_bytes()[h.header_len..], b"\x00\x01binary");
    }

    #[test]
    fn vector_files_have_three_components_and_any_first_spacing() {
        let h = parse("NRRD0002\ntype: float\ndimension: 4\nsizes: 3 10 11 12\nspacings: nan 1 1 2\nendian: little\nencoding: raw\n").unwrap();
        assert_eq!((h.dims, h.components), ([10, 11, 12], 3));
        assert_eq!(h.spacing, Some([1.0, 1.0, 2.0]));
        assert!(!h.blank_line);
    }

    #[test]
    fn every_type_spelling_is_known() {
        for (names, d) in [
            ("uchar|unsigned char|uint8|uint8_t", Dtype::U8),
            ("signed char|int8|int8_t", Dtype::I8),
            (
                "short|short int|signed short|signed short int|int16|int16_t",
                Dtype::I16,
            ),
            (
                "ushort|unsigned short|unsigned short int|uint16|uint16_t",
                Dtype::U16,
            ),
            ("int|signed int|int32|int32_t", Dtype::I32),
            ("uint|unsigned int|uint32|uint32_t", Dtype::U32),
            ("float", Dtype::F32),
            ("double", Dtype::F64),
        ] {
            for n in names.split('|') {
                assert_eq!(nrrd_dtype(n), Ok(d), "{n}");
            }
        }
        assert!(nrrd_dtype("int64").unwrap_err().contains("not supported"));
        assert!(nrrd_dtype("quaternion")
            .unwrap_err()
            .contains("unknown type"));
    }

    #[test]
    fn space_directions_give_spacing_and_must_be_axis_aligned() {
        let base = "NRRD0005\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
        let h = parse(&format!(
            "{base}space directions: (0.5,0,0) (0, -2,0) (0,0,3)\n"
        ))
        .unwrap();
        assert_eq!(h.spacing, Some([0.5, 2.0, 3.0]));
        let e = parse(&format!(
            "{base}space directions: (1,1,0) (0,1,0) (0,0,1)\n"
        ))
        .unwrap_err();
        assert!(e.contains("not axis-aligned"), "{e}");
        let e = parse(&format!(
            "{base}space directions: (0,1,0) (1,0,0) (0,0,1)\n"
        ))
        .unwrap_err();
        assert!(e.contains("not axis-aligned"), "{e}");
    }

    #[test]
    fn multi_file_forms_and_other_encodings_are_refused() {
        let base = "NRRD0005\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n";
        for enc in ["bzip2", "ascii", "hex"] {
            let e = parse(&format!("{base}encoding: {enc}\n")).unwrap_err();
            assert!(e.contains("not supported"), "{e}");
        }
        let e = parse(&format!("{base}encoding: raw\ndata file: LIST\n")).unwrap_err();
        assert!(e.contains("LIST"), "{e}");
        let e = parse(&format!(
            "{base}encoding: raw\ndata file: s%03d.raw 1 9 1\n"
        ))
        .unwrap_err();
        assert!(e.contains("not supported"), "{e}");
        let e = parse(&format!("{base}encoding: gzip\nbyte skip: -1\n")).unwrap_err();
        assert!(e.contains("byte skip"), "{e}");
    }
}
