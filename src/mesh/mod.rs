//! Mesh output: the on-disk chunk store of pass 1, the merge map, the final
//! merge-and-write pass, and the mesh writers and readers (architecture §2, §3).
//!
//! In: per-slab [`VertexRecord`]s and [`QuadRecord`]s from the cube stage, written
//! to a [`ChunkStore`] (a zstd-compressed temporary file); a [`MergeMap`] built by
//! the global selection pass (paper Section 5: every unselected vertex covered by
//! a selected cube collapses onto that cube's vertex).
//! Out: a triangle mesh written by a [`MeshSink`] (`.ply`, `.off`, `.obj`), never
//! half-written, and [`FinalStats`].
//!
//! ```text
//!  ChunkStore ──slab z quads──▶ map ids, triangulate, drop degenerate/duplicate
//!      │                          │ (positions from slabs z−2..z+2 only)
//!      │                          ▼
//!      │                 compact triangles ──▶ temporary zstd stream (counted)
//!      ▼                                                 │
//!  vertices (not merged away) ──▶ sink.begin(counts) ── vertex… ── triangle… ── finish
//! ```
//!
//! The mesh is never held in memory as a whole: memory is bounded by five decoded
//! slabs plus the merge map, whatever the number of slabs.

pub mod chunk;
pub mod finalize;
pub mod merge;
pub mod obj;
pub mod off;
pub mod ply;
pub mod reader;
mod scratch;
pub mod sharp_edges;

pub use chunk::{ChunkStore, Slab};
pub use finalize::{finalize, triangulate_quad, FinalStats, QuadSplit};
pub use merge::MergeMap;
pub use reader::{PlyFormat, PlyHeader, PlyReader, PlyVertex};

use crate::error::{Error, Result};
use std::path::Path;

/// Vertex class "smooth" (the PLY `sharp` property value 0).
pub const CLASS_SMOOTH: u8 = 0;
/// Vertex class "on a sharp edge" (PLY `sharp` = 1).
pub const CLASS_EDGE: u8 = 1;
/// Vertex class "sharp corner" (PLY `sharp` = 2).
pub const CLASS_CORNER: u8 = 2;

/// Largest vertex count a mesh may have: PLY `int` vertex indices (architecture §3).
pub const MAX_VERTICES: u64 = i32::MAX as u64;

/// One isosurface vertex as pass 1 writes it: world position and MERGESHARP class.
///
/// Vertex ids are implicit: slab z's vertices get ids `base(z) .. base(z) + n(z)`
/// in the order written (see [`ChunkStore`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexRecord {
    /// Position in world units.
    pub pos: [f32; 3],
    /// [`CLASS_SMOOTH`], [`CLASS_EDGE`] or [`CLASS_CORNER`] (the PLY `sharp` value).
    pub class: u8,
}

/// One DMC quad as pass 1 writes it: four global vertex ids in cyclic order,
/// already oriented (right-hand normal from the ≥ iso side to the < iso side).
///
/// A quad of slab z references vertices of slabs z−1, z and z+1 only.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct QuadRecord {
    /// Global vertex ids, cyclic order.
    pub v: [u64; 4],
}

/// A streaming mesh writer: counts first, then every vertex, then every triangle.
///
/// Counts must be exact before data (PLY and OFF headers need them); writers check
/// that exactly the announced numbers arrive and refuse to commit otherwise.
pub trait MeshSink {
    /// Starts the mesh with its exact vertex and triangle counts.
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()>;
    /// Writes the next vertex (output ids are 0, 1, 2, ... in call order).
    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()>;
    /// Writes the next triangle (output vertex ids, oriented).
    fn triangle(&mut self, t: [u32; 3]) -> Result<()>;
    /// Flushes and commits the file; after an error or without this call nothing
    /// is left on disk.
    fn finish(&mut self) -> Result<()>;
}

/// The mesh file extensions [`create_writer`] understands.
pub const SUPPORTED_EXTENSIONS: [&str; 3] = ["ply", "off", "obj"];

/// Opens the writer chosen by `path`'s extension (`.ply`, `.off` or `.obj`,
/// case-insensitive). Unknown extensions are an [`Error::Usage`] listing the
/// supported ones.
pub fn create_writer(path: &Path) -> Result<Box<dyn MeshSink>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "ply" => Ok(Box::new(ply::PlyWriter::create(path)?)),
        "off" => Ok(Box::new(off::OffWriter::create(path)?)),
        "obj" => Ok(Box::new(obj::ObjWriter::create(path)?)),
        _ => Err(Error::Usage(format!(
            "{}: unknown mesh format '.{ext}'; supported extensions: {}",
            path.display(),
            SUPPORTED_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
        ))),
    }
}

/// Bookkeeping shared by the writers: announced counts versus what arrived.
#[derive(Debug, Default)]
pub(crate) struct SinkCounts {
    begun: bool,
    n_vertices: u64,
    n_triangles: u64,
    vertices: u64,
    triangles: u64,
}

impl SinkCounts {
    /// Records the announced counts; refuses a second `begin` and too many vertices.
    pub(crate) fn begin(&mut self, path: &Path, n_vertices: u64, n_triangles: u64) -> Result<()> {
        if self.begun {
            return Err(Error::Other(format!(
                "{}: mesh writer started twice",
                path.display()
            )));
        }
        if n_vertices > MAX_VERTICES {
            return Err(too_many_vertices(n_vertices));
        }
        self.begun = true;
        self.n_vertices = n_vertices;
        self.n_triangles = n_triangles;
        Ok(())
    }

    /// Counts one vertex; an error if it is one more than announced.
    pub(crate) fn vertex(&mut self, path: &Path) -> Result<()> {
        if !self.begun || self.vertices >= self.n_vertices || self.triangles > 0 {
            return Err(order_error(path, "vertex"));
        }
        self.vertices += 1;
        Ok(())
    }

    /// Counts one triangle and checks its indices against the vertex count.
    pub(crate) fn triangle(&mut self, path: &Path, t: [u32; 3]) -> Result<()> {
        if !self.begun || self.vertices != self.n_vertices || self.triangles >= self.n_triangles {
            return Err(order_error(path, "triangle"));
        }
        if let Some(bad) = t.iter().find(|&&i| u64::from(i) >= self.n_vertices) {
            return Err(Error::Other(format!(
                "{}: triangle index {bad} out of range (mesh has {} vertices)",
                path.display(),
                self.n_vertices
            )));
        }
        self.triangles += 1;
        Ok(())
    }

    /// Checks that everything announced arrived.
    pub(crate) fn finish(&self, path: &Path) -> Result<()> {
        if !self.begun || self.vertices != self.n_vertices || self.triangles != self.n_triangles {
            return Err(Error::Other(format!(
                "{}: mesh incomplete: {} of {} vertices and {} of {} triangles written",
                path.display(),
                self.vertices,
                self.n_vertices,
                self.triangles,
                self.n_triangles
            )));
        }
        Ok(())
    }
}

/// The error for meshes whose indices do not fit PLY's `int`.
pub(crate) fn too_many_vertices(n: u64) -> Error {
    Error::Other(format!(
        "the mesh has {n} vertices, more than the 2^31-1 that PLY int vertex indices can address; \
         extract a sub-volume or coarser grid"
    ))
}

fn order_error(path: &Path, what: &str) -> Error {
    Error::Other(format!(
        "{}: {what} written out of order or beyond the announced count",
        path.display()
    ))
}
