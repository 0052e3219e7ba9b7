//! Mesh output: the on-disk chunk store of pass 1, the merge map, the final
//! merge-and-write pass, and the mesh writers and readers (architecture §2, §3).
//!
//! In: per-slab [`VertexRecord`]s and [`QuadRecord`]s from the cube stage, written
//! to a [`ChunkStore`] (a zstd-compressed temporary file); a [`MergeMap`] built by
//! the global selection pass (paper Section 5: every unselected vertex covered by
//! a selected cube collapses onto that cube's vertex).
//! Out: a triangle mesh written by a [`MeshSink`] (`.ply`, `.off`, `.obj`, `.stl`,
//! `.vtp`), never half-written, and [`FinalStats`].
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

mod caps;
pub mod chunk;
pub mod deviation;
pub mod finalize;
pub mod info;
pub mod merge;
pub mod obj;
pub mod off;
pub mod ply;
mod pockets;
pub mod reader;
mod resplit;
pub(crate) mod scratch;
pub mod sharp_edges;
pub mod stl;
mod unpinch;
pub mod vtp;

pub use chunk::{ChunkStore, Slab};
pub(crate) use finalize::finalize_on;
pub use finalize::{finalize, FinalStats, RepairParams};
pub use merge::MergeMap;
pub use reader::{PlyFormat, PlyHeader, PlyReader, PlyVertex};

use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Vertex class "smooth" (the PLY `sharp` property value 0).
pub const CLASS_SMOOTH: u8 = 0;
/// Vertex class "on a sharp edge" (PLY `sharp` = 1).
pub const CLASS_EDGE: u8 = 1;
/// Vertex class "sharp corner" (PLY `sharp` = 2).
pub const CLASS_CORNER: u8 = 2;

/// Largest vertex count a mesh may have: PLY `int` vertex indices (architecture §3).
pub(crate) const MAX_VERTICES: u64 = i32::MAX as u64;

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
pub(crate) const SUPPORTED_EXTENSIONS: [&str; 5] = ["ply", "off", "obj", "stl", "vtp"];

/// What a mesh writer may need besides the destination.
#[derive(Clone, Debug, Default)]
pub struct WriterOptions {
    /// The solid's name, written in the `.stl` header as `crease: NAME` (the
    /// input volume's file stem, say); `None` uses the output's file stem.
    pub name: Option<String>,
    /// Where `.stl` and `.vtp` spool what arrives before they may write it
    /// (positions, `sharp` flags); `None` is the system temporary directory.
    pub temp_dir: Option<PathBuf>,
}

/// Opens the writer chosen by `path`'s extension with default [`WriterOptions`].
pub fn create_writer(path: &Path) -> Result<Box<dyn MeshSink>> {
    create_writer_with(path, &WriterOptions::default())
}

/// Opens the writer chosen by `path`'s extension (`.ply`, `.off`, `.obj`, `.stl`
/// or `.vtp`, case-insensitive). Unknown extensions are an [`Error::Usage`]
/// listing the supported ones.
pub fn create_writer_with(path: &Path, options: &WriterOptions) -> Result<Box<dyn MeshSink>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let temp_dir = options.temp_dir.as_deref();
    match ext.as_str() {
        "ply" => Ok(Box::new(ply::PlyWriter::create(path)?)),
        "off" => Ok(Box::new(off::OffWriter::create(path)?)),
        "obj" => Ok(Box::new(obj::ObjWriter::create(path)?)),
        "stl" => {
            let stem = path.file_stem().map(|s| s.to_string_lossy().to_string());
            let name = options.name.clone().or(stem).unwrap_or_default();
            Ok(Box::new(stl::StlWriter::create(path, &name, temp_dir)?))
        }
        "vtp" => Ok(Box::new(vtp::VtpWriter::create(path, temp_dir)?)),
        _ => Err(Error::Usage(format!(
            "{}: unknown mesh format '.{ext}'; supported extensions: {}",
            path.display(),
            SUPPORTED_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
        ))),
    }
}

/// The file half shared by the mesh writers: the destination, the [`AtomicFile`]
/// until it is committed, and the [`SinkCounts`] that decide whether it may be.
///
/// Every write error names the destination path; writing after
/// [`MeshFile::finish`] is an error, not a panic.
struct MeshFile {
    path: PathBuf,
    file: Option<AtomicFile>,
    counts: SinkCounts,
}

impl MeshFile {
    /// Starts writing `path` under a temporary name.
    fn create(path: &Path) -> Result<Self> {
        Ok(MeshFile {
            path: path.to_path_buf(),
            file: Some(AtomicFile::create(path)?),
            counts: SinkCounts::default(),
        })
    }

    /// The open file, or the "already finished" error.
    fn out(&mut self) -> Result<&mut AtomicFile> {
        self.file.as_mut().ok_or_else(|| finished(&self.path))
    }

    /// Writes raw bytes (binary PLY records).
    fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let r = self.out()?.write_all(bytes);
        r.map_err(|e| Error::io(&self.path, e))
    }

    /// Writes formatted text; lets `write!`/`writeln!` target a `MeshFile`.
    fn write_fmt(&mut self, args: std::fmt::Arguments<'_>) -> Result<()> {
        let r = self.out()?.write_fmt(args);
        r.map_err(|e| Error::io(&self.path, e))
    }

    /// [`SinkCounts::begin`] for this file.
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.counts.begin(&self.path, n_vertices, n_triangles)
    }

    /// [`SinkCounts::vertex`] for this file.
    fn vertex(&mut self) -> Result<()> {
        self.counts.vertex(&self.path)
    }

    /// [`SinkCounts::triangle`] for this file.
    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.counts.triangle(&self.path, t)
    }

    /// Checks that everything announced arrived, then commits the file.
    fn finish(&mut self) -> Result<()> {
        self.counts.finish(&self.path)?;
        self.file
            .take()
            .ok_or_else(|| finished(&self.path))?
            .commit()
    }
}

/// The error for writing after [`MeshSink::finish`].
fn finished(path: &Path) -> Error {
    Error::Other(format!("{}: mesh already finished", path.display()))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// One triangle through every writer; `finish` commits, and any call after
    /// it is the "already finished" error naming the file (the shared `MeshFile`).
    #[test]
    fn writers_commit_once_and_refuse_writes_after_finish() {
        let dir = tempfile::tempdir().unwrap();
        for ext in SUPPORTED_EXTENSIONS {
            let path = dir.path().join(format!("t.{ext}"));
            let mut w = create_writer(&path).unwrap();
            w.begin(3, 1).unwrap();
            for p in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0]] {
                w.vertex(p, CLASS_EDGE).unwrap();
            }
            w.triangle([0, 1, 2]).unwrap();
            assert!(!path.exists(), "{ext}: committed before finish");
            w.finish().unwrap();
            assert!(path.exists(), "{ext}");
            let err = w.finish().unwrap_err().to_string();
            assert!(err.contains("already finished"), "{err}");
            assert!(err.contains(&path.display().to_string()), "{err}");
            let err = w.begin(3, 1).unwrap_err().to_string();
            assert!(err.contains("started twice"), "{err}");
        }
        let off = std::fs::read_to_string(dir.path().join("t.off")).unwrap();
        assert_eq!(off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1.5 0\n3 0 1 2\n");
        let obj = std::fs::read_to_string(dir.path().join("t.obj")).unwrap();
        assert!(
            obj.ends_with("v 0 0 0\nv 1 0 0\nv 0 1.5 0\nf 1 2 3\n"),
            "{obj}"
        );
        let ply = std::fs::read(dir.path().join("t.ply")).unwrap();
        assert_eq!(ply.len(), ply::ply_header(3, 1).len() + 4 * 13);
    }
}
