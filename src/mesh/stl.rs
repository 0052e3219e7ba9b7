//! Binary STL writer, for CAD and metrology software (architecture §3).
//!
//! ```text
//!  80 bytes   header: "crease: <solid name>", padded with spaces
//!  u32        triangle count
//!  per triangle, 50 bytes:  normal f32×3 | v1 f32×3 | v2 f32×3 | v3 f32×3 | u16 0
//! ```
//!
//! All little endian. The normal is the unit normal by the right-hand rule over
//! (v1, v2, v3), the mesh's own orientation (out of the dense part), or
//! (0, 0, 0) for a triangle of zero area. No sharp flags: STL has no vertices.
//!
//! STL repeats the positions in every triangle while [`MeshSink`] delivers the
//! vertices first: the positions (12 bytes per vertex) go to a temporary file
//! that is memory-mapped when the first triangle arrives, so crease's own
//! memory does not grow with the mesh (the page cache holds what fits).

use super::scratch::Spool;
use super::{MeshFile, MeshSink};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Bytes of the STL header.
pub(crate) const HEADER_BYTES: usize = 80;
/// Bytes of one STL triangle record.
pub(crate) const RECORD_BYTES: usize = 50;

/// The 80-byte header naming the solid: `crease: NAME`, cut at a character
/// boundary if too long, padded with spaces. It never starts with `solid`, so
/// readers cannot mistake the file for ASCII STL.
pub(crate) fn stl_header(name: &str) -> [u8; HEADER_BYTES] {
    let mut text = format!("crease: {name}");
    while text.len() > HEADER_BYTES {
        text.pop();
    }
    let mut h = [b' '; HEADER_BYTES];
    h[..text.len()].copy_from_slice(text.as_bytes());
    h
}

/// The unit normal of the triangle (a, b, c) by the right-hand rule, computed in
/// f64; (0, 0, 0) when it has no area (or a coordinate is not finite).
pub(crate) fn unit_normal(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> [f32; 3] {
    let d = |p: [f32; 3]| [0, 1, 2].map(|k| f64::from(p[k]) - f64::from(a[k]));
    let (u, v) = (d(b), d(c));
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len > 0.0 && len.is_finite() {
        n.map(|x| (x / len) as f32)
    } else {
        [0.0; 3]
    }
}

/// Streams a mesh into a binary `.stl` file.
pub(crate) struct StlWriter {
    file: MeshFile,
    name: String,
    temp_dir: Option<PathBuf>,
    /// Vertex positions, 12 bytes each, mapped once the triangles start.
    positions: Option<Spool>,
    sealed: bool,
}

impl StlWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`])
    /// for the solid `name`; the position spool goes to `temp_dir` (the system
    /// temporary directory when `None`).
    pub fn create(path: &Path, name: &str, temp_dir: Option<&Path>) -> Result<Self> {
        Ok(StlWriter {
            file: MeshFile::create(path)?,
            name: name.to_string(),
            temp_dir: temp_dir.map(Path::to_path_buf),
            positions: None,
            sealed: false,
        })
    }

    /// Position of vertex `i` from the sealed spool (the index was checked
    /// against the vertex count by the caller).
    fn position(&self, i: u32) -> Result<[f32; 3]> {
        let bytes = self.positions.as_ref().map(Spool::bytes).unwrap_or(&[]);
        let at = i as usize * 12;
        let rec = bytes.get(at..at + 12).ok_or_else(|| {
            Error::Other(format!(
                "{}: vertex {i} missing from the position spool",
                self.file.path.display()
            ))
        })?;
        let f = |k: usize| f32::from_le_bytes([rec[k], rec[k + 1], rec[k + 2], rec[k + 3]]);
        Ok([f(0), f(4), f(8)])
    }
}

impl MeshSink for StlWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        let count = u32::try_from(n_triangles).map_err(|_| {
            Error::Other(format!(
                "{}: {n_triangles} triangles are more than binary STL's 32-bit count can hold; \
                 write .ply or .vtp instead",
                self.file.path.display()
            ))
        })?;
        self.file.begin(n_vertices, n_triangles)?;
        self.positions = Some(Spool::create(self.temp_dir.as_deref(), "stl-positions")?);
        self.file.write_all(&stl_header(&self.name))?;
        self.file.write_all(&count.to_le_bytes())
    }

    fn vertex(&mut self, pos: [f32; 3], _class: u8) -> Result<()> {
        self.file.vertex()?;
        let mut rec = [0u8; 12];
        for (chunk, c) in rec.chunks_exact_mut(4).zip(pos) {
            chunk.copy_from_slice(&c.to_le_bytes());
        }
        match self.positions.as_mut() {
            Some(s) => s.append(&rec),
            None => Ok(()),
        }
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.file.triangle(t)?;
        if !self.sealed {
            if let Some(s) = self.positions.as_mut() {
                s.seal()?;
            }
            self.sealed = true;
        }
        let [a, b, c] = [
            self.position(t[0])?,
            self.position(t[1])?,
            self.position(t[2])?,
        ];
        let mut rec = [0u8; RECORD_BYTES];
        let floats = unit_normal(a, b, c).into_iter().chain(a).chain(b).chain(c);
        for (chunk, x) in rec[..48].chunks_exact_mut(4).zip(floats) {
            chunk.copy_from_slice(&x.to_le_bytes());
        }
        self.file.write_all(&rec)
    }

    fn finish(&mut self) -> Result<()> {
        self.file.finish()?;
        self.positions = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_names_the_solid_and_is_never_ascii_stl() {
        let h = stl_header("part");
        assert_eq!(&h[..12], b"crease: part");
        assert!(h[12..].iter().all(|&b| b == b' '));
        let long = stl_header(&"é".repeat(100));
        assert!(std::str::from_utf8(&long).is_ok(), "cut at a char boundary");
        assert!(!stl_header("solid").starts_with(b"solid"));
    }

    #[test]
    fn normals_follow_the_right_hand_rule() {
        let n = unit_normal([0.0; 3], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]);
        assert_eq!(n, [0.0, 0.0, 1.0]);
        let n = unit_normal([0.0; 3], [0.0, 3.0, 0.0], [2.0, 0.0, 0.0]);
        assert_eq!(n, [0.0, 0.0, -1.0]);
        assert_eq!(unit_normal([1.0; 3], [1.0; 3], [2.0; 3]), [0.0; 3]);
    }
}
