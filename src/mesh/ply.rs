//! Binary little-endian PLY writer: the reference mesh format (architecture §3).
//!
//! ```text
//! ply
//! format binary_little_endian 1.0
//! comment written by crease <version>
//! element vertex N
//! property float x
//! property float y
//! property float z
//! property uchar sharp
//! element face M
//! property list uchar int vertex_indices
//! end_header
//! ```
//!
//! followed by N records of 13 bytes and M records of 13 bytes (count 3, three
//! `int` indices). Written through [`AtomicFile`](crate::output::AtomicFile), so a
//! failed run leaves no file.

use super::{MeshFile, MeshSink};
use crate::error::Result;
use std::path::Path;

/// The PLY header for `n_vertices` vertices and `n_triangles` triangles.
pub fn ply_header(n_vertices: u64, n_triangles: u64) -> String {
    format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by crease {}\n\
         element vertex {n_vertices}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar sharp\nelement face {n_triangles}\n\
         property list uchar int vertex_indices\nend_header\n",
        env!("CARGO_PKG_VERSION")
    )
}

/// Streams a mesh into a binary little-endian `.ply` file with `sharp` flags.
pub(crate) struct PlyWriter {
    file: MeshFile,
}

impl PlyWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(PlyWriter {
            file: MeshFile::create(path)?,
        })
    }
}

impl MeshSink for PlyWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.file.begin(n_vertices, n_triangles)?;
        self.file
            .write_all(ply_header(n_vertices, n_triangles).as_bytes())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.file.vertex()?;
        let mut rec = [0u8; 13];
        for (chunk, c) in rec.chunks_exact_mut(4).zip(pos) {
            chunk.copy_from_slice(&c.to_le_bytes());
        }
        rec[12] = class;
        self.file.write_all(&rec)
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.file.triangle(t)?;
        let mut rec = [3u8; 13];
        for (chunk, i) in rec[1..].chunks_exact_mut(4).zip(t) {
            chunk.copy_from_slice(&i.to_le_bytes());
        }
        self.file.write_all(&rec)
    }

    fn finish(&mut self) -> Result<()> {
        self.file.finish()
    }
}
