//! Vertex positions and MERGESHARP classes while FINDSHARP reads the triangles.
//!
//! Face normals need the positions of every triangle's three vertices, and the
//! triangles may reference any vertex in any order (a PLY written by another
//! program), so the positions must be randomly accessible. A [`VertexStore`]
//! keeps them in RAM (13 bytes per vertex: 1.3 GB for 100 million vertices) when
//! that fits the memory budget, and otherwise writes them to a temporary file of
//! 16-byte records that is memory-mapped read-only once the last vertex arrived:
//! the kernel's page cache then holds what fits, and crease's own memory stays
//! bounded whatever the vertex count.
//!
//! ```text
//!  disk record (16 bytes, little endian):  x: f32 | y: f32 | z: f32 | class: u8 | 3 × 0
//! ```

use crate::error::{Error, Result};
use crate::mesh::scratch::ScratchFile;
use memmap2::Mmap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Bytes per vertex kept in RAM (three `f32` and the class byte).
pub(crate) const RAM_BYTES_PER_VERTEX: u64 = 13;
/// Bytes per vertex record in the temporary file.
const DISK_RECORD: usize = 16;

/// Positions and classes of the mesh's vertices, by vertex id.
pub(crate) enum VertexStore {
    /// Both arrays in memory.
    Ram {
        /// Positions by id.
        pos: Vec<[f32; 3]>,
        /// Classes by id.
        class: Vec<u8>,
    },
    /// Records in a temporary file, mapped after [`VertexStore::seal`].
    Disk(DiskVertices),
}

/// The temporary-file variant of [`VertexStore`].
pub(crate) struct DiskVertices {
    file: ScratchFile,
    writer: Option<BufWriter<File>>,
    map: Option<Mmap>,
    len: u64,
}

impl VertexStore {
    /// A store for `n` vertices: in RAM if `n` × 13 bytes fits `ram_budget`, else
    /// on disk in `temp_dir` (the system temporary directory when `None`).
    pub(crate) fn new(n: u64, ram_budget: u64, temp_dir: Option<&Path>) -> Result<Self> {
        if n.saturating_mul(RAM_BYTES_PER_VERTEX) <= ram_budget {
            if let Some(store) = Self::try_ram(n) {
                return Ok(store);
            }
        }
        let file = ScratchFile::create(temp_dir, "edge-vertices")?;
        let handle = file
            .file()
            .try_clone()
            .map_err(|e| Error::io(file.path(), e))?;
        Ok(VertexStore::Disk(DiskVertices {
            file,
            writer: Some(BufWriter::with_capacity(1 << 16, handle)),
            map: None,
            len: 0,
        }))
    }

    /// The RAM variant, or `None` if the allocation is refused.
    fn try_ram(n: u64) -> Option<Self> {
        let n = usize::try_from(n).ok()?;
        let mut pos = Vec::new();
        let mut class = Vec::new();
        pos.try_reserve_exact(n).ok()?;
        class.try_reserve_exact(n).ok()?;
        Some(VertexStore::Ram { pos, class })
    }

    /// True if the vertices are held in memory.
    pub(crate) fn in_ram(&self) -> bool {
        matches!(self, VertexStore::Ram { .. })
    }

    /// Number of vertices stored so far.
    pub(crate) fn len(&self) -> u64 {
        match self {
            VertexStore::Ram { pos, .. } => pos.len() as u64,
            VertexStore::Disk(d) => d.len,
        }
    }

    /// Appends the next vertex (ids are 0, 1, 2, ... in call order).
    pub(crate) fn push(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        match self {
            VertexStore::Ram { pos: p, class: c } => {
                p.push(pos);
                c.push(class);
                Ok(())
            }
            VertexStore::Disk(d) => d.push(pos, class),
        }
    }

    /// Ends the vertex phase: maps the temporary file. Idempotent.
    pub(crate) fn seal(&mut self) -> Result<()> {
        match self {
            VertexStore::Ram { .. } => Ok(()),
            VertexStore::Disk(d) => d.seal(),
        }
    }

    /// Position and class of vertex `i` (`None` past the end or before
    /// [`seal`](Self::seal) on disk).
    pub(crate) fn get(&self, i: u32) -> Option<([f32; 3], u8)> {
        match self {
            VertexStore::Ram { pos, class } => {
                let i = i as usize;
                Some((*pos.get(i)?, *class.get(i)?))
            }
            VertexStore::Disk(d) => d.get(i),
        }
    }
}

impl DiskVertices {
    fn push(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        let w = self.writer.as_mut().ok_or_else(|| {
            Error::Other(format!(
                "{}: vertex added after the triangles started",
                self.file.path().display()
            ))
        })?;
        let mut rec = [0u8; DISK_RECORD];
        for (chunk, c) in rec.chunks_exact_mut(4).zip(pos) {
            chunk.copy_from_slice(&c.to_le_bytes());
        }
        rec[12] = class;
        w.write_all(&rec)
            .map_err(|e| Error::io(self.file.path(), e))?;
        self.len += 1;
        Ok(())
    }

    fn seal(&mut self) -> Result<()> {
        let Some(w) = self.writer.take() else {
            return Ok(());
        };
        let path = self.file.path().to_path_buf();
        let file = w
            .into_inner()
            .map_err(|e| Error::io(&path, e.into_error()))?;
        drop(file);
        if self.len == 0 {
            return Ok(());
        }
        // SAFETY: the file is our own scratch file (created with create_new, never
        // shared), fully written and flushed above, and nothing writes to or
        // truncates it while the map lives: the store owns both.
        let map = unsafe { Mmap::map(self.file.file()) }.map_err(|e| Error::io(&path, e))?;
        let expected = self.len.saturating_mul(DISK_RECORD as u64);
        if (map.len() as u64) < expected {
            return Err(Error::Other(format!(
                "{}: vertex file holds {} bytes, expected {expected}",
                path.display(),
                map.len()
            )));
        }
        self.map = Some(map);
        Ok(())
    }

    fn get(&self, i: u32) -> Option<([f32; 3], u8)> {
        if u64::from(i) >= self.len {
            return None;
        }
        let at = i as usize * DISK_RECORD;
        let rec = self.map.as_ref()?.get(at..at + DISK_RECORD)?;
        let f = |k: usize| f32::from_le_bytes([rec[k], rec[k + 1], rec[k + 2], rec[k + 3]]);
        Some(([f(0), f(4), f(8)], rec[12]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fill(store: &mut VertexStore, n: u32) {
        for i in 0..n {
            let f = i as f32;
            store.push([f, -f, 0.5 * f], (i % 3) as u8).unwrap();
        }
        store.seal().unwrap();
    }

    #[test]
    fn ram_and_disk_stores_agree() {
        let mut ram = VertexStore::new(100, 1 << 20, None).unwrap();
        let mut disk = VertexStore::new(100, 10, None).unwrap();
        assert!(ram.in_ram());
        assert!(!disk.in_ram());
        fill(&mut ram, 100);
        fill(&mut disk, 100);
        assert_eq!(disk.len(), 100);
        for i in 0..100 {
            assert_eq!(ram.get(i), disk.get(i));
        }
        assert_eq!(disk.get(7), Some(([7.0, -7.0, 3.5], 1)));
        assert_eq!(ram.get(100), None);
        assert_eq!(disk.get(100), None);
    }

    #[test]
    fn disk_store_refuses_vertices_after_seal_and_allows_empty() {
        let mut disk = VertexStore::new(5, 0, None).unwrap();
        disk.seal().unwrap();
        assert!(disk.push([0.0; 3], 0).is_err());
        assert_eq!(disk.get(0), None);
    }
}
