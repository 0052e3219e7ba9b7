//! ASCII Wavefront OBJ writer: a comment, `v x y z` per vertex, `f a b c` per
//! triangle with 1-based indices. No sharp flags.
//!
//! Floats are printed in Rust's shortest round-trip form. Written through
//! [`AtomicFile`].

use super::ply::finished;
use super::{MeshSink, SinkCounts};
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Streams a mesh into an ASCII `.obj` file.
pub struct ObjWriter {
    path: PathBuf,
    file: Option<AtomicFile>,
    counts: SinkCounts,
}

impl ObjWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(ObjWriter {
            path: path.to_path_buf(),
            file: Some(AtomicFile::create(path)?),
            counts: SinkCounts::default(),
        })
    }

    fn out(&mut self) -> Result<&mut AtomicFile> {
        self.file.as_mut().ok_or_else(|| finished(&self.path))
    }
}

impl MeshSink for ObjWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.counts.begin(&self.path, n_vertices, n_triangles)?;
        let r = writeln!(
            self.out()?,
            "# written by crease {}: {n_vertices} vertices, {n_triangles} triangles",
            env!("CARGO_PKG_VERSION")
        );
        r.map_err(|e| Error::io(&self.path, e))
    }

    fn vertex(&mut self, pos: [f32; 3], _class: u8) -> Result<()> {
        self.counts.vertex(&self.path)?;
        let r = writeln!(self.out()?, "v {} {} {}", pos[0], pos[1], pos[2]);
        r.map_err(|e| Error::io(&self.path, e))
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.counts.triangle(&self.path, t)?;
        let [a, b, c] = t.map(|i| u64::from(i) + 1);
        let r = writeln!(self.out()?, "f {a} {b} {c}");
        r.map_err(|e| Error::io(&self.path, e))
    }

    fn finish(&mut self) -> Result<()> {
        self.counts.finish(&self.path)?;
        self.file
            .take()
            .ok_or_else(|| finished(&self.path))?
            .commit()
    }
}
