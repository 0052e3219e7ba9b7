//! ASCII OFF writer (geomview's Object File Format): `OFF`, the counts, one
//! `x y z` line per vertex, one `3 a b c` line per triangle. No sharp flags.
//!
//! Floats are printed in Rust's shortest round-trip form, so reading the file
//! back gives the exact `f32` positions. Written through [`AtomicFile`].

use super::ply::finished;
use super::{MeshSink, SinkCounts};
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Streams a mesh into an ASCII `.off` file.
pub struct OffWriter {
    path: PathBuf,
    file: Option<AtomicFile>,
    counts: SinkCounts,
}

impl OffWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(OffWriter {
            path: path.to_path_buf(),
            file: Some(AtomicFile::create(path)?),
            counts: SinkCounts::default(),
        })
    }

    fn out(&mut self) -> Result<&mut AtomicFile> {
        self.file.as_mut().ok_or_else(|| finished(&self.path))
    }
}

impl MeshSink for OffWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.counts.begin(&self.path, n_vertices, n_triangles)?;
        let r = writeln!(self.out()?, "OFF\n{n_vertices} {n_triangles} 0");
        r.map_err(|e| Error::io(&self.path, e))
    }

    fn vertex(&mut self, pos: [f32; 3], _class: u8) -> Result<()> {
        self.counts.vertex(&self.path)?;
        let r = writeln!(self.out()?, "{} {} {}", pos[0], pos[1], pos[2]);
        r.map_err(|e| Error::io(&self.path, e))
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.counts.triangle(&self.path, t)?;
        let r = writeln!(self.out()?, "3 {} {} {}", t[0], t[1], t[2]);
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
