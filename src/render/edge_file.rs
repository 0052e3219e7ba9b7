//! Reading a sharp-edge PLY (`crease edges -o E.ply`, `extract --edges E.ply`, or
//! MeshLab's edge PLYs): `element vertex` with `x y z`, then `element edge` with
//! integer `vertex1`, `vertex2` (other edge properties are skipped).
//!
//! The vertex part goes through [`PlyReader`], which leaves its reader exactly
//! at the first byte after the last element it read; the edge element is then
//! decoded here, record by record (ASCII or binary of either byte order). The
//! vertex positions go to a `VertexStore` on disk (a memory-mapped temporary
//! file), so memory does not grow with the number of edges or vertices.
//! Supported element orders: `vertex`, `edge` or `vertex`, `face`, `edge`
//! (anything before `vertex` is skipped).

use crate::error::{Error, Result};
use crate::mesh::reader::{PlyFormat, PlyHeader, PropertyKind, ScalarType};
use crate::mesh::sharp_edges::vertices::VertexStore;
use crate::mesh::PlyReader;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Longest ASCII token accepted in an edge record.
const MAX_TOKEN: usize = 512;

/// An open edge file: its vertices stored, its edges still to read.
pub struct EdgeFile {
    name: String,
    reader: BufReader<File>,
    format: PlyFormat,
    properties: Vec<PropertyKind>,
    ends: [usize; 2],
    vertices: VertexStore,
    n_edges: u64,
    read: u64,
}

/// Where the edge element sits and whether faces come between.
struct Plan {
    properties: Vec<PropertyKind>,
    ends: [usize; 2],
    n_edges: u64,
    faces_first: bool,
}

impl EdgeFile {
    /// Opens `path`, checks its header and stores its vertices (in a temporary
    /// file in `temp_dir`, the system's when `None`).
    pub fn open(path: &Path, temp_dir: Option<&Path>) -> Result<Self> {
        let name = path.display().to_string();
        let file = super::open_input(path, "edge file")?;
        let mut reader = BufReader::with_capacity(1 << 16, file);
        let (plan, vertices, format) = {
            let mut ply = PlyReader::new(&mut reader, name.as_str())?;
            let plan = plan(ply.header()).map_err(|m| Error::input(path, m))?;
            let format = ply.header().format;
            let mut store = VertexStore::new(ply.n_vertices(), 0, temp_dir)?;
            while let Some(v) = ply.next_vertex()? {
                store.push(v.pos, v.sharp)?;
            }
            if plan.faces_first {
                while ply.next_triangle()?.is_some() {}
            }
            (plan, store, format)
        };
        let mut vertices = vertices;
        vertices.seal()?;
        Ok(EdgeFile {
            name,
            reader,
            format,
            properties: plan.properties,
            ends: plan.ends,
            vertices,
            n_edges: plan.n_edges,
            read: 0,
        })
    }

    /// Number of edges the header announces.
    pub fn n_edges(&self) -> u64 {
        self.n_edges
    }

    /// The next edge's two end positions, or `None` after the last edge.
    pub fn next_edge(&mut self) -> Result<Option<[[f32; 3]; 2]>> {
        if self.read == self.n_edges {
            return Ok(None);
        }
        let record = self.read;
        self.read += 1;
        let mut ends = [0.0f64; 2];
        for p in 0..self.properties.len() {
            let kind = self.properties[p];
            let v = self
                .property(kind)
                .map_err(|m| self.bad(format!("edge {record} of {}: {m}", self.n_edges)))?;
            for (slot, &at) in ends.iter_mut().zip(&self.ends) {
                if at == p {
                    *slot = v;
                }
            }
        }
        let mut pos = [[0.0f32; 3]; 2];
        for (out, v) in pos.iter_mut().zip(ends) {
            let n = self.vertices.len();
            let found = (v >= 0.0 && v.fract() == 0.0 && v < n as f64 && v <= u32::MAX as f64)
                .then(|| self.vertices.get(v as u32))
                .flatten();
            *out = found
                .ok_or_else(|| {
                    self.bad(format!(
                        "edge {record} has vertex index {v}, but the file has {n} vertices"
                    ))
                })?
                .0;
        }
        Ok(Some(pos))
    }

    /// Reads one property; a list's value is its length (lists are skipped).
    fn property(&mut self, kind: PropertyKind) -> std::result::Result<f64, String> {
        match kind {
            PropertyKind::Scalar(t) => self.scalar(t),
            PropertyKind::List { count, item } => {
                let n = self.scalar(count)?;
                if !(0.0..=1e6).contains(&n) {
                    return Err(format!("list length {n}"));
                }
                for _ in 0..n as u64 {
                    self.scalar(item)?;
                }
                Ok(n)
            }
        }
    }

    fn scalar(&mut self, t: ScalarType) -> std::result::Result<f64, String> {
        match self.format {
            PlyFormat::Ascii => ascii(&mut self.reader, t),
            PlyFormat::BinaryLittleEndian => binary(&mut self.reader, t, false),
            PlyFormat::BinaryBigEndian => binary(&mut self.reader, t, true),
        }
    }

    fn bad(&self, msg: String) -> Error {
        Error::input(&self.name, msg)
    }
}

/// Checks the element order and finds the edge element's index properties.
fn plan(h: &PlyHeader) -> std::result::Result<Plan, String> {
    let (ei, edge) = h.element("edge").ok_or(
        "no 'element edge' in the header (an edge file as crease edges -o E.ply writes is expected)",
    )?;
    let (vi, _) = h.element("vertex").ok_or("no 'element vertex' in header")?;
    let between: Vec<&str> = h.elements[vi.min(ei) + 1..ei.max(vi)]
        .iter()
        .map(|e| e.name.as_str())
        .collect();
    let faces_first = match (ei > vi, between.as_slice()) {
        (true, []) => false,
        (true, ["face"]) => true,
        _ => {
            return Err(
                "the edge element must follow the vertex element (and at most a face element)"
                    .into(),
            )
        }
    };
    let find = |name: &str| {
        edge.properties
            .iter()
            .position(|p| {
                p.name == name && matches!(p.kind, PropertyKind::Scalar(t) if t.is_integer())
            })
            .ok_or(format!("edge element has no integer property '{name}'"))
    };
    Ok(Plan {
        properties: edge.properties.iter().map(|p| p.kind).collect(),
        ends: [find("vertex1")?, find("vertex2")?],
        n_edges: edge.count,
        faces_first,
    })
}

/// One binary value of type `t` as f64 (exact for every PLY integer type).
fn binary(r: &mut impl Read, t: ScalarType, big: bool) -> std::result::Result<f64, String> {
    crate::mesh::reader::read_binary_scalar(r, t, big)
}

/// One whitespace-separated ASCII value of type `t`.
fn ascii(r: &mut impl BufRead, t: ScalarType) -> std::result::Result<f64, String> {
    let mut token = Vec::new();
    loop {
        let buf = r.fill_buf().map_err(|e| io_message(&e))?;
        if buf.is_empty() {
            break;
        }
        let mut used = 0;
        let mut done = false;
        for &b in buf {
            used += 1;
            if b.is_ascii_whitespace() {
                if !token.is_empty() {
                    done = true;
                    break;
                }
            } else if token.len() < MAX_TOKEN {
                token.push(b);
            } else {
                return Err(format!("ASCII token longer than {MAX_TOKEN} bytes"));
            }
        }
        r.consume(used);
        if done {
            break;
        }
    }
    if token.is_empty() {
        return Err("data ends early (file truncated)".into());
    }
    let s = String::from_utf8_lossy(&token);
    let v = if t.is_integer() {
        s.parse::<i64>().ok().map(|i| i as f64)
    } else {
        s.parse::<f64>().ok()
    };
    v.ok_or_else(|| format!("'{s}' is not a valid {t:?} value"))
}

fn io_message(e: &std::io::Error) -> String {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        "data ends early (file truncated)".into()
    } else {
        e.to_string()
    }
}
