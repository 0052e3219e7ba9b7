//! A streaming PLY reader: header first, then vertices and faces one at a time,
//! never the whole mesh in memory. Used by `crease edges` and by tests.
//!
//! Supported: `ascii`, `binary_little_endian` and `binary_big_endian` 1.0; every
//! PLY scalar type (`char`…`double` and the `int8`…`float64` aliases); elements
//! other than `vertex` and `face` are skipped, as are unknown properties. The
//! vertex element needs scalar `x`, `y`, `z`; `sharp` is optional (0 when
//! absent). Faces come from the list property `vertex_indices` (or
//! `vertex_index`); a face of n > 3 vertices is fan-split into the n − 2
//! triangles (v0, vk, vk+1), which is exact for convex planar polygons. The
//! `vertex` element must come before `face`.
//!
//! Header parsing is a pure function over bytes ([`PlyHeader::parse`]) so it can be
//! fuzzed; every malformed header or truncated body is an [`Error::Input`] naming
//! the file and what was wrong, never a panic.

use crate::error::{Error, Result};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Longest header accepted (bytes); real headers are a few hundred.
pub(crate) const MAX_HEADER_BYTES: u64 = 1 << 20;
/// Most vertices accepted in one face (fan-split faces are buffered).
pub(crate) const MAX_FACE_VERTICES: u64 = 1 << 20;
/// Longest ASCII token accepted.
const MAX_TOKEN: usize = 512;

/// The body encoding named by the `format` line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyFormat {
    /// Whitespace-separated decimal numbers.
    Ascii,
    /// Packed binary, least significant byte first.
    BinaryLittleEndian,
    /// Packed binary, most significant byte first.
    BinaryBigEndian,
}

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarType {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl ScalarType {
    /// Parses a PLY type name (both the classic and the sized spellings).
    pub fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => ScalarType::I8,
            "uchar" | "uint8" => ScalarType::U8,
            "short" | "int16" => ScalarType::I16,
            "ushort" | "uint16" => ScalarType::U16,
            "int" | "int32" => ScalarType::I32,
            "uint" | "uint32" => ScalarType::U32,
            "float" | "float32" => ScalarType::F32,
            "double" | "float64" => ScalarType::F64,
            _ => return None,
        })
    }

    /// Bytes in the binary encodings.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// True for the integer types.
    pub fn is_integer(self) -> bool {
        !matches!(self, ScalarType::F32 | ScalarType::F64)
    }
}

/// A property of an element: a scalar or a list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PropertyKind {
    /// One value.
    Scalar(ScalarType),
    /// A count of type `count`, then that many values of type `item`.
    List {
        /// Type of the length prefix (an integer type).
        count: ScalarType,
        /// Type of the items.
        item: ScalarType,
    },
}

/// One `property` line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlyProperty {
    /// Property name (`x`, `sharp`, `vertex_indices`, ...).
    pub name: String,
    /// Scalar or list, with types.
    pub kind: PropertyKind,
}

/// One `element` line and its properties.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlyElement {
    /// Element name (`vertex`, `face`, ...).
    pub name: String,
    /// Number of records.
    pub count: u64,
    /// Properties in record order.
    pub properties: Vec<PlyProperty>,
}

/// A parsed PLY header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlyHeader {
    /// Body encoding.
    pub format: PlyFormat,
    /// Elements in file order.
    pub elements: Vec<PlyElement>,
    /// `comment` and `obj_info` lines, without the keyword.
    pub comments: Vec<String>,
}

impl PlyHeader {
    /// Parses a header from the start of `bytes`; returns it and the number of
    /// bytes it occupies (the body starts there). Pure: no I/O, never panics; the
    /// error is a one-line description of the first problem.
    pub fn parse(bytes: &[u8]) -> std::result::Result<(PlyHeader, usize), String> {
        let mut pos = 0usize;
        let mut lineno = 0usize;
        let mut builder = HeaderBuilder::default();
        while pos < bytes.len() {
            let end = bytes[pos..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(bytes.len(), |i| pos + i + 1);
            let raw = &bytes[pos..end];
            pos = end;
            lineno += 1;
            let line = std::str::from_utf8(raw)
                .map_err(|_| format!("header line {lineno} is not text"))?
                .trim_end_matches(['\n', '\r']);
            if builder.line(line, lineno)? {
                if !raw.ends_with(b"\n") {
                    return Err("header ends without a newline after end_header".into());
                }
                return Ok((builder.finish()?, pos));
            }
        }
        Err("header has no end_header line (not a PLY file, or truncated)".into())
    }

    /// The first element called `name`, with its index.
    pub fn element(&self, name: &str) -> Option<(usize, &PlyElement)> {
        self.elements
            .iter()
            .enumerate()
            .find(|(_, e)| e.name == name)
    }
}

/// Header state while lines come in.
#[derive(Default)]
struct HeaderBuilder {
    magic: bool,
    format: Option<PlyFormat>,
    elements: Vec<PlyElement>,
    comments: Vec<String>,
}

impl HeaderBuilder {
    /// Takes one line; true at `end_header`.
    fn line(&mut self, line: &str, lineno: usize) -> std::result::Result<bool, String> {
        if !self.magic {
            if line != "ply" {
                return Err("not a PLY file (first line is not 'ply')".into());
            }
            self.magic = true;
            return Ok(false);
        }
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let at = |msg: &str| format!("header line {lineno} ('{}'): {msg}", clip(line));
        match words.first().copied() {
            Some("comment") | Some("obj_info") => {
                let rest = line.trim_start().split_once(char::is_whitespace);
                self.comments
                    .push(rest.map_or("", |r| r.1).trim().to_string());
            }
            Some("format") => self.format_line(&words).map_err(|m| at(&m))?,
            Some("element") => self.element_line(&words).map_err(|m| at(&m))?,
            Some("property") => self.property_line(&words).map_err(|m| at(&m))?,
            Some("end_header") if words.len() == 1 => return Ok(true),
            None => return Err(at("empty line")),
            Some(_) => return Err(at("unknown keyword")),
        }
        Ok(false)
    }

    fn format_line(&mut self, w: &[&str]) -> std::result::Result<(), String> {
        if self.format.is_some() {
            return Err("second format line".into());
        }
        if w.len() != 3 || !matches!(w[2], "1.0" | "1") {
            return Err(
                "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'".into(),
            );
        }
        self.format = Some(match w[1] {
            "ascii" => PlyFormat::Ascii,
            "binary_little_endian" => PlyFormat::BinaryLittleEndian,
            "binary_big_endian" => PlyFormat::BinaryBigEndian,
            _ => return Err(format!("unknown format '{}'", clip(w[1]))),
        });
        Ok(())
    }

    fn element_line(&mut self, w: &[&str]) -> std::result::Result<(), String> {
        if w.len() != 3 {
            return Err("expected 'element <name> <count>'".into());
        }
        let count = w[2].parse::<u64>().map_err(|_| {
            format!(
                "element count '{}' is not a non-negative integer",
                clip(w[2])
            )
        })?;
        self.elements.push(PlyElement {
            name: w[1].to_string(),
            count,
            properties: Vec::new(),
        });
        Ok(())
    }

    fn property_line(&mut self, w: &[&str]) -> std::result::Result<(), String> {
        let ty =
            |s: &str| ScalarType::from_name(s).ok_or_else(|| format!("unknown type '{}'", clip(s)));
        let (name, kind) = match w {
            [_, "list", c, i, name] => {
                let count = ty(c)?;
                if !count.is_integer() {
                    return Err("list count type must be an integer type".into());
                }
                (
                    *name,
                    PropertyKind::List {
                        count,
                        item: ty(i)?,
                    },
                )
            }
            [_, t, name] if *t != "list" => (*name, PropertyKind::Scalar(ty(t)?)),
            _ => {
                return Err(
                    "expected 'property <type> <name>' or 'property list <type> <type> <name>'"
                        .into(),
                )
            }
        };
        let elem = self
            .elements
            .last_mut()
            .ok_or_else(|| "property before any element".to_string())?;
        elem.properties.push(PlyProperty {
            name: name.to_string(),
            kind,
        });
        Ok(())
    }

    fn finish(self) -> std::result::Result<PlyHeader, String> {
        let format = self.format.ok_or("header has no format line")?;
        Ok(PlyHeader {
            format,
            elements: self.elements,
            comments: self.comments,
        })
    }
}

/// At most 60 characters of `s`, for messages.
fn clip(s: &str) -> String {
    s.chars().take(60).collect()
}

/// One vertex as read: position and `sharp` class (0 if the file has none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlyVertex {
    /// Position.
    pub pos: [f32; 3],
    /// The `sharp` property, 0 when absent.
    pub sharp: u8,
}

/// Where the properties the reader needs sit in their records.
#[derive(Clone, Copy, Debug)]
struct Layout {
    vertex_elem: usize,
    xyz: [usize; 3],
    sharp: Option<usize>,
    face_elem: Option<usize>,
    indices: usize,
}

/// Streams a PLY file: [`next_vertex`](Self::next_vertex) until `None`, then
/// [`next_triangle`](Self::next_triangle) until `None`. Asking for triangles
/// first skips (reads past) the remaining vertices.
pub struct PlyReader<R: BufRead> {
    name: String,
    header: PlyHeader,
    layout: Layout,
    body: Body<R>,
    /// Element being read and records left in it.
    elem: usize,
    left: u64,
    vertices_read: u64,
    faces_read: u64,
    pending: VecDeque<[u32; 3]>,
    face_buf: Vec<u32>,
    values: Vec<f64>,
}

impl PlyReader<BufReader<File>> {
    /// Opens `path` and reads its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let f = File::open(path).map_err(|e| Error::io(path, e))?;
        PlyReader::new(
            BufReader::with_capacity(1 << 16, f),
            path.display().to_string(),
        )
    }
}

impl<R: BufRead> PlyReader<R> {
    /// Reads the header from `reader`; `name` is the file named in errors.
    pub fn new(mut reader: R, name: impl Into<String>) -> Result<Self> {
        let name = name.into();
        let bytes = read_header_bytes(&mut reader, &name)?;
        let (header, _) = PlyHeader::parse(&bytes).map_err(|m| Error::input(&name, m))?;
        let layout = layout(&header).map_err(|m| Error::input(&name, m))?;
        let left = header.elements.first().map_or(0, |e| e.count);
        Ok(PlyReader {
            body: Body::new(reader, header.format),
            name,
            header,
            layout,
            elem: 0,
            left,
            vertices_read: 0,
            faces_read: 0,
            pending: VecDeque::new(),
            face_buf: Vec::new(),
            values: Vec::new(),
        })
    }

    /// The parsed header.
    pub fn header(&self) -> &PlyHeader {
        &self.header
    }

    /// Number of vertices the header announces.
    pub fn n_vertices(&self) -> u64 {
        self.header.elements[self.layout.vertex_elem].count
    }

    /// Number of faces the header announces (not triangles: n-gons give n − 2).
    pub fn n_faces(&self) -> u64 {
        self.layout
            .face_elem
            .map_or(0, |i| self.header.elements[i].count)
    }

    /// True if vertices carry the `sharp` property.
    pub fn has_sharp(&self) -> bool {
        self.layout.sharp.is_some()
    }

    /// The next vertex, or `None` after the last one.
    pub fn next_vertex(&mut self) -> Result<Option<PlyVertex>> {
        if !self.seek_element(self.layout.vertex_elem)? {
            return Ok(None);
        }
        self.read_record()?;
        let v = &self.values;
        let idx = self.vertices_read;
        self.vertices_read += 1;
        let [x, y, z] = self.layout.xyz.map(|i| v[i] as f32);
        if ![x, y, z].iter().all(|c| c.is_finite()) {
            return Err(self.bad(format!("vertex {idx} has a non-finite coordinate")));
        }
        let sharp = match self.layout.sharp.map(|i| v[i]) {
            None => 0,
            Some(s) if s.fract() == 0.0 && (0.0..=255.0).contains(&s) => s as u8,
            Some(s) => {
                return Err(self.bad(format!("vertex {idx} has sharp = {s}, expected 0..=255")))
            }
        };
        Ok(Some(PlyVertex {
            pos: [x, y, z],
            sharp,
        }))
    }

    /// The next triangle (faces of n > 3 vertices fan-split), or `None` after the
    /// last face.
    pub fn next_triangle(&mut self) -> Result<Option<[u32; 3]>> {
        loop {
            if let Some(t) = self.pending.pop_front() {
                return Ok(Some(t));
            }
            let Some(face_elem) = self.layout.face_elem else {
                return Ok(None);
            };
            if !self.seek_element(face_elem)? {
                return Ok(None);
            }
            self.read_face()?;
        }
    }

    /// Moves to element `target` (skipping records before it); false when that
    /// element is exhausted or already behind us.
    fn seek_element(&mut self, target: usize) -> Result<bool> {
        while self.elem < target {
            if self.header.elements[self.elem].properties.is_empty() {
                self.left = 0; // records of no properties take no bytes: skip all at once
            }
            while self.left > 0 {
                self.read_record()?;
            }
            self.elem += 1;
            self.left = self.header.elements.get(self.elem).map_or(0, |e| e.count);
        }
        Ok(self.elem == target && self.left > 0)
    }

    /// Reads one record of the current element into `values` (lists of the face
    /// element's index property go to `face_buf`, other lists are skipped).
    fn read_record(&mut self) -> Result<()> {
        let elem = self.elem;
        let record = self.header.elements[elem].count - self.left;
        self.left -= 1;
        self.values.clear();
        let n_props = self.header.elements[elem].properties.len();
        for p in 0..n_props {
            let kind = self.header.elements[elem].properties[p].kind;
            let r = match kind {
                PropertyKind::Scalar(t) => self.body.scalar(t).map(|v| self.values.push(v)),
                PropertyKind::List { count, item } => {
                    let keep = Some(elem) == self.layout.face_elem && p == self.layout.indices;
                    self.values.push(0.0);
                    self.read_list(count, item, keep, record)
                }
            };
            r.map_err(|m| self.record_error(elem, record, m))?;
        }
        Ok(())
    }

    fn read_list(
        &mut self,
        count: ScalarType,
        item: ScalarType,
        keep: bool,
        record: u64,
    ) -> std::result::Result<(), String> {
        let n = self.body.scalar(count)?;
        if n < 0.0 || n.fract() != 0.0 || n > MAX_FACE_VERTICES as f64 {
            return Err(format!(
                "list length {n} (expected 0..={MAX_FACE_VERTICES})"
            ));
        }
        if keep {
            self.face_buf.clear();
        }
        for _ in 0..n as u64 {
            let v = self.body.scalar(item)?;
            if keep {
                let i = self.vertex_index(v, record)?;
                self.face_buf.push(i);
            }
        }
        Ok(())
    }

    fn vertex_index(&self, v: f64, record: u64) -> std::result::Result<u32, String> {
        if v < 0.0 || v.fract() != 0.0 || v >= self.n_vertices() as f64 || v > u32::MAX as f64 {
            return Err(format!(
                "face {record} has vertex index {v}, but the file has {} vertices",
                self.n_vertices()
            ));
        }
        Ok(v as u32)
    }

    /// Reads one face and queues its fan triangles.
    fn read_face(&mut self) -> Result<()> {
        let record = self.faces_read;
        self.read_record()?;
        self.faces_read += 1;
        let f = &self.face_buf;
        if f.len() < 3 {
            return Err(self.bad(format!(
                "face {record} has {} vertices (at least 3 needed)",
                f.len()
            )));
        }
        for k in 1..f.len() - 1 {
            self.pending.push_back([f[0], f[k], f[k + 1]]);
        }
        Ok(())
    }

    fn record_error(&self, elem: usize, record: u64, msg: String) -> Error {
        let e = &self.header.elements[elem];
        Error::input(
            &self.name,
            format!("{} {record} of {}: {msg}", e.name, e.count),
        )
    }

    fn bad(&self, msg: String) -> Error {
        Error::input(&self.name, msg)
    }
}

/// Reads header lines up to and including `end_header`, at most
/// [`MAX_HEADER_BYTES`], leaving the reader at the first body byte.
fn read_header_bytes<R: BufRead>(reader: &mut R, name: &str) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    loop {
        let start = bytes.len();
        let budget = MAX_HEADER_BYTES.saturating_sub(start as u64);
        let n = reader
            .take(budget)
            .read_until(b'\n', &mut bytes)
            .map_err(|e| Error::io(name, e))?;
        let line = &bytes[start..];
        if n == 0 || !line.ends_with(b"\n") {
            let msg = if bytes.len() as u64 >= MAX_HEADER_BYTES {
                format!("PLY header longer than {MAX_HEADER_BYTES} bytes")
            } else {
                // Let the pure parser say what is wrong (no 'ply', no end_header...).
                PlyHeader::parse(&bytes).err().unwrap_or_default()
            };
            return Err(Error::input(name, msg));
        }
        let trimmed = line.strip_suffix(b"\n").unwrap_or(line);
        let trimmed = trimmed.strip_suffix(b"\r").unwrap_or(trimmed);
        if trimmed == b"end_header" {
            return Ok(bytes);
        }
        if start == 0 && trimmed != b"ply" {
            return Err(Error::input(
                name,
                "not a PLY file (first line is not 'ply')",
            ));
        }
    }
}

/// Finds the vertex and face properties the reader needs.
fn layout(h: &PlyHeader) -> std::result::Result<Layout, String> {
    let (vertex_elem, v) = h.element("vertex").ok_or("no 'element vertex' in header")?;
    let scalar = |name: &str| {
        v.properties
            .iter()
            .position(|p| p.name == name && matches!(p.kind, PropertyKind::Scalar(_)))
    };
    let coord =
        |name: &str| scalar(name).ok_or(format!("vertex element has no scalar property '{name}'"));
    let xyz = [coord("x")?, coord("y")?, coord("z")?];
    let sharp = scalar("sharp");
    let (face_elem, indices) = match h.element("face") {
        None => (None, 0),
        Some((fi, f)) => {
            if fi < vertex_elem {
                return Err(
                    "the face element comes before the vertex element (not supported)".into(),
                );
            }
            let idx = f
                .properties
                .iter()
                .position(|p| matches!(p.name.as_str(), "vertex_indices" | "vertex_index"))
                .ok_or("face element has no 'vertex_indices' list")?;
            match f.properties[idx].kind {
                PropertyKind::List { item, .. } if item.is_integer() => {}
                _ => return Err("face 'vertex_indices' must be a list of integers".into()),
            }
            (Some(fi), idx)
        }
    };
    Ok(Layout {
        vertex_elem,
        xyz,
        sharp,
        face_elem,
        indices,
    })
}

/// The body decoder: binary (either endianness) or ASCII tokens.
struct Body<R> {
    reader: R,
    format: PlyFormat,
    token: Vec<u8>,
}

impl<R: BufRead> Body<R> {
    fn new(reader: R, format: PlyFormat) -> Self {
        Body {
            reader,
            format,
            token: Vec::new(),
        }
    }

    /// Reads one value of type `t`, as f64 (exact for every PLY integer type).
    fn scalar(&mut self, t: ScalarType) -> std::result::Result<f64, String> {
        match self.format {
            PlyFormat::Ascii => self.ascii(t),
            PlyFormat::BinaryLittleEndian => self.binary(t, false),
            PlyFormat::BinaryBigEndian => self.binary(t, true),
        }
    }

    fn binary(&mut self, t: ScalarType, big: bool) -> std::result::Result<f64, String> {
        read_binary_scalar(&mut self.reader, t, big)
    }

    fn ascii(&mut self, t: ScalarType) -> std::result::Result<f64, String> {
        self.next_token()?;
        let s = std::str::from_utf8(&self.token)
            .map_err(|_| "non-text byte in ASCII body".to_string())?;
        let v = if t.is_integer() {
            s.parse::<i64>().map(|i| i as f64).ok()
        } else {
            s.parse::<f64>().ok()
        };
        let v = v.ok_or_else(|| format!("'{}' is not a valid {t:?} value", clip(s)))?;
        if t.is_integer() && !integer_fits(t, v) {
            return Err(format!("{v} does not fit type {t:?}"));
        }
        Ok(v)
    }

    /// Reads the next whitespace-separated token into `self.token`.
    fn next_token(&mut self) -> std::result::Result<(), String> {
        self.token.clear();
        loop {
            let buf = self.reader.fill_buf().map_err(|e| io_message(&e))?;
            if buf.is_empty() {
                return if self.token.is_empty() {
                    Err("data ends early (file truncated)".into())
                } else {
                    Ok(())
                };
            }
            let mut used = 0;
            let mut done = false;
            for &b in buf {
                used += 1;
                if b.is_ascii_whitespace() {
                    if !self.token.is_empty() {
                        done = true;
                        break;
                    }
                } else {
                    self.token.push(b);
                    if self.token.len() > MAX_TOKEN {
                        return Err(format!("ASCII token longer than {MAX_TOKEN} bytes"));
                    }
                }
            }
            self.reader.consume(used);
            if done {
                return Ok(());
            }
        }
    }
}

/// True if integer `v` lies in the range of integer type `t`.
fn integer_fits(t: ScalarType, v: f64) -> bool {
    let (lo, hi) = match t {
        ScalarType::I8 => (i8::MIN as f64, i8::MAX as f64),
        ScalarType::U8 => (0.0, u8::MAX as f64),
        ScalarType::I16 => (i16::MIN as f64, i16::MAX as f64),
        ScalarType::U16 => (0.0, u16::MAX as f64),
        ScalarType::I32 => (i32::MIN as f64, i32::MAX as f64),
        ScalarType::U32 => (0.0, u32::MAX as f64),
        ScalarType::F32 | ScalarType::F64 => return true,
    };
    (lo..=hi).contains(&v)
}

fn io_message(e: &std::io::Error) -> String {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        "data ends early (file truncated)".into()
    } else {
        e.to_string()
    }
}

/// One binary PLY value of type `t` (big or little endian) from `r`, as f64
/// (exact for every PLY integer type); errors are messages without a file name.
pub(crate) fn read_binary_scalar(
    r: &mut impl std::io::Read,
    t: ScalarType,
    big: bool,
) -> std::result::Result<f64, String> {
    let mut b = [0u8; 8];
    let n = t.size();
    r.read_exact(&mut b[..n]).map_err(|e| io_message(&e))?;
    if big {
        b[..n].reverse();
    }
    let [b0, b1, b2, b3, ..] = b;
    Ok(match t {
        ScalarType::I8 => f64::from(b0 as i8),
        ScalarType::U8 => f64::from(b0),
        ScalarType::I16 => f64::from(i16::from_le_bytes([b0, b1])),
        ScalarType::U16 => f64::from(u16::from_le_bytes([b0, b1])),
        ScalarType::I32 => f64::from(i32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::U32 => f64::from(u32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::F32 => f64::from(f32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::F64 => f64::from_le_bytes(b),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "ply\nformat binary_little_endian 1.0\ncomment hi there\nelement vertex 2\n\
        property float x\nproperty float y\nproperty float z\nproperty uchar sharp\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n";

    #[test]
    fn parses_the_reference_header() {
        let mut bytes = HEAD.as_bytes().to_vec();
        bytes.extend_from_slice(b"\x00\x01binary");
        let (h, len) = PlyHeader::parse(&bytes).unwrap();
        assert_eq!(len, HEAD.len());
        assert_eq!(h.format, PlyFormat::BinaryLittleEndian);
        assert_eq!(h.comments, vec!["hi there".to_string()]);
        assert_eq!(h.elements.len(), 2);
        assert_eq!(h.elements[0].count, 2);
        assert_eq!(h.elements[0].properties[3].name, "sharp");
        assert_eq!(
            h.elements[1].properties[0].kind,
            PropertyKind::List {
                count: ScalarType::U8,
                item: ScalarType::I32
            }
        );
    }

    #[test]
    fn bad_headers_give_messages_not_panics() {
        let cases: &[&[u8]] = &[
            b"",
            b"plx\n",
            b"ply\n",
            b"ply\nformat ascii 1.0\n",
            b"ply\nformat ascii 2.0\nend_header\n",
            b"ply\nformat weird 1.0\nend_header\n",
            b"ply\nend_header\n",
            b"ply\nformat ascii 1.0\nproperty float x\nend_header\n",
            b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
            b"ply\nformat ascii 1.0\nelement f 1\nproperty list float int v\nend_header\n",
            b"ply\nformat ascii 1.0\nbogus\nend_header\n",
            b"ply\nformat ascii 1.0\n\xff\xfe\nend_header\n",
            b"ply\nformat ascii 1.0\nend_header",
        ];
        for c in cases {
            assert!(
                PlyHeader::parse(c).is_err(),
                "{:?}",
                String::from_utf8_lossy(c)
            );
        }
        // Every prefix of a good header is an error, never a panic.
        for n in 0..HEAD.len() {
            assert!(PlyHeader::parse(&HEAD.as_bytes()[..n]).is_err());
        }
    }

    #[test]
    fn crlf_and_sized_type_names() {
        let h =
            "ply\r\nformat ascii 1.0\r\nelement vertex 0\r\nproperty float32 x\r\nend_header\r\n";
        let (hdr, len) = PlyHeader::parse(h.as_bytes()).unwrap();
        assert_eq!(len, h.len());
        assert_eq!(
            hdr.elements[0].properties[0].kind,
            PropertyKind::Scalar(ScalarType::F32)
        );
    }

    fn read_all(data: &[u8]) -> Result<(Vec<PlyVertex>, Vec<[u32; 3]>)> {
        let mut r = PlyReader::new(data, "test.ply")?;
        let mut vs = Vec::new();
        while let Some(v) = r.next_vertex()? {
            vs.push(v);
        }
        let mut ts = Vec::new();
        while let Some(t) = r.next_triangle()? {
            ts.push(t);
        }
        Ok((vs, ts))
    }

    #[test]
    fn ascii_with_extra_elements_and_a_quad() {
        let data = b"ply\nformat ascii 1.0\nelement material 1\nproperty uchar r\n\
            element vertex 4\nproperty double x\nproperty double y\nproperty double z\n\
            property float nx\nelement face 1\nproperty uchar flags\n\
            property list uchar uint vertex_indices\nelement edge 1\nproperty int vertex1\n\
            property int vertex2\nend_header\n7\n0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n\
            9 4 0 1 2 3\n0 1\n";
        let (vs, ts) = read_all(data).unwrap();
        assert_eq!(vs.len(), 4);
        assert_eq!(vs[2].pos, [1.0, 1.0, 0.0]);
        assert_eq!(vs[2].sharp, 0);
        assert_eq!(ts, vec![[0, 1, 2], [0, 2, 3]], "quad fan-split");
    }

    #[test]
    fn big_endian_body() {
        let mut data = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n\
            property float y\nproperty float z\nproperty uchar sharp\nelement face 1\n\
            property list uchar int vertex_indices\nend_header\n"
            .to_vec();
        for (i, s) in [(0f32, 2u8), (1.0, 1), (2.0, 0)] {
            for c in [i, -i, 0.5] {
                data.extend_from_slice(&c.to_be_bytes());
            }
            data.push(s);
        }
        data.push(3);
        for i in [2i32, 1, 0] {
            data.extend_from_slice(&i.to_be_bytes());
        }
        let (vs, ts) = read_all(&data).unwrap();
        assert_eq!(vs[1].pos, [1.0, -1.0, 0.5]);
        assert_eq!(
            vs.iter().map(|v| v.sharp).collect::<Vec<_>>(),
            vec![2, 1, 0]
        );
        assert_eq!(ts, vec![[2, 1, 0]]);
    }

    #[test]
    fn malformed_bodies_are_input_errors() {
        let ascii = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
            property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let bodies = [
            "0 0 0\n1 0 0\n0 1 0\n3 0 1",       // truncated face
            "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",   // index out of range
            "0 0 0\n1 0 0\n0 1 0\n2 0 1\n",     // two-vertex face
            "0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n",  // negative index
            "0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n",   // not a number
            "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", // NaN
            "0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", // list count overflows uchar
        ];
        for b in bodies {
            let data = format!("{ascii}{b}");
            match read_all(data.as_bytes()) {
                Err(Error::Input { path, .. }) => assert_eq!(path, "test.ply"),
                other => panic!("{b:?}: expected an input error, got {other:?}"),
            }
        }
        let good = format!("{ascii}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert!(read_all(good.as_bytes()).is_ok());
    }

    #[test]
    fn missing_vertex_properties_are_refused() {
        let h = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n";
        assert!(matches!(read_all(h), Err(Error::Input { .. })));
        let h = b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\n\
            element vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        assert!(matches!(read_all(h), Err(Error::Input { .. })));
    }

    #[test]
    fn triangles_first_skips_vertices() {
        let mut data = HEAD.as_bytes().to_vec();
        for _ in 0..2 {
            data.extend_from_slice(&[0u8; 13]);
        }
        data.push(3);
        for i in [0i32, 1, 1] {
            data.extend_from_slice(&i.to_le_bytes());
        }
        let mut r = PlyReader::new(&data[..], "t.ply").unwrap();
        assert_eq!(r.next_triangle().unwrap(), Some([0, 1, 1]));
        assert_eq!(r.next_triangle().unwrap(), None);
        assert_eq!(r.next_vertex().unwrap(), None);
    }

    fn sample_binary() -> Vec<u8> {
        let mut data = HEAD.as_bytes().to_vec();
        for i in 0..2u8 {
            for c in [1.0f32, 2.0, 3.0] {
                data.extend_from_slice(&c.to_le_bytes());
            }
            data.push(i);
        }
        data.push(3);
        for i in [0i32, 1, 0] {
            data.extend_from_slice(&i.to_le_bytes());
        }
        data
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]

        #[test]
        fn header_parse_never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300)) {
            let _ = PlyHeader::parse(&bytes);
            let mut with_magic = b"ply\nformat ascii 1.0\n".to_vec();
            with_magic.extend_from_slice(&bytes);
            let _ = PlyHeader::parse(&with_magic);
        }

        #[test]
        fn reader_never_panics_on_damaged_files(
            edits in proptest::collection::vec((0usize..400, proptest::prelude::any::<u8>()), 0..6),
            cut in 0usize..400,
        ) {
            let mut data = sample_binary();
            for (at, b) in edits {
                let n = data.len();
                data[at % n] = b;
            }
            data.truncate(cut.max(1));
            let _ = read_all(&data);
        }
    }
}
