//! ASCII OFF writer (geomview's Object File Format): `OFF`, the counts, one
//! `x y z` line per vertex, one `3 a b c` line per triangle. No sharp flags.
//!
//! Floats are printed in Rust's shortest round-trip form, so reading the file
//! back gives the exact `f32` positions. Written through
//! [`AtomicFile`](crate::output::AtomicFile).

use super::{MeshFile, MeshSink};
use crate::error::Result;
use std::path::Path;

/// Streams a mesh into an ASCII `.off` file.
pub(crate) struct OffWriter {
    file: MeshFile,
}

impl OffWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(OffWriter {
            file: MeshFile::create(path)?,
        })
    }
}

impl MeshSink for OffWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.file.begin(n_vertices, n_triangles)?;
        writeln!(self.file, "OFF\n{n_vertices} {n_triangles} 0")
    }

    fn vertex(&mut self, pos: [f32; 3], _class: u8) -> Result<()> {
        self.file.vertex()?;
        writeln!(self.file, "{} {} {}", pos[0], pos[1], pos[2])
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.file.triangle(t)?;
        writeln!(self.file, "3 {} {} {}", t[0], t[1], t[2])
    }

    fn finish(&mut self) -> Result<()> {
        self.file.finish()
    }
}
