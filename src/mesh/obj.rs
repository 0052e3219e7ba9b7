//! ASCII Wavefront OBJ writer: a comment, `v x y z` per vertex, `f a b c` per
//! triangle with 1-based indices. No sharp flags.
//!
//! Floats are printed in Rust's shortest round-trip form. Written through
//! [`AtomicFile`](crate::output::AtomicFile).

use super::{MeshFile, MeshSink};
use crate::error::Result;
use std::path::Path;

/// Streams a mesh into an ASCII `.obj` file.
pub(crate) struct ObjWriter {
    file: MeshFile,
}

impl ObjWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(ObjWriter {
            file: MeshFile::create(path)?,
        })
    }
}

impl MeshSink for ObjWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.file.begin(n_vertices, n_triangles)?;
        writeln!(
            self.file,
            "# written by crease {}: {n_vertices} vertices, {n_triangles} triangles",
            env!("CARGO_PKG_VERSION")
        )
    }

    fn vertex(&mut self, pos: [f32; 3], _class: u8) -> Result<()> {
        self.file.vertex()?;
        writeln!(self.file, "v {} {} {}", pos[0], pos[1], pos[2])
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.file.triangle(t)?;
        let [a, b, c] = t.map(|i| u64::from(i) + 1);
        writeln!(self.file, "f {a} {b} {c}")
    }

    fn finish(&mut self) -> Result<()> {
        self.file.finish()
    }
}
