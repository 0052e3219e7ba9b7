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
//! `int` indices). Written through [`AtomicFile`], so a failed run leaves no file.

use super::{MeshSink, SinkCounts};
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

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
pub struct PlyWriter {
    path: PathBuf,
    file: Option<AtomicFile>,
    counts: SinkCounts,
}

impl PlyWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(PlyWriter {
            path: path.to_path_buf(),
            file: Some(AtomicFile::create(path)?),
            counts: SinkCounts::default(),
        })
    }

    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let f = self.file.as_mut().ok_or_else(|| finished(&self.path))?;
        f.write_all(bytes).map_err(|e| Error::io(&self.path, e))
    }
}

impl MeshSink for PlyWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.counts.begin(&self.path, n_vertices, n_triangles)?;
        self.write(ply_header(n_vertices, n_triangles).as_bytes())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.counts.vertex(&self.path)?;
        let mut rec = [0u8; 13];
        for (chunk, c) in rec.chunks_exact_mut(4).zip(pos) {
            chunk.copy_from_slice(&c.to_le_bytes());
        }
        rec[12] = class;
        self.write(&rec)
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.counts.triangle(&self.path, t)?;
        let mut rec = [3u8; 13];
        for (chunk, i) in rec[1..].chunks_exact_mut(4).zip(t) {
            chunk.copy_from_slice(&i.to_le_bytes());
        }
        self.write(&rec)
    }

    fn finish(&mut self) -> Result<()> {
        self.counts.finish(&self.path)?;
        self.file
            .take()
            .ok_or_else(|| finished(&self.path))?
            .commit()
    }
}

/// The error for writing after [`MeshSink::finish`].
pub(crate) fn finished(path: &Path) -> Error {
    Error::Other(format!("{}: mesh already finished", path.display()))
}
