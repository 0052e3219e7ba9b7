//! The chunk store: pass-1 vertex and quad records on disk, one zstd block per
//! slab (architecture §2).
//!
//! A [`ChunkStore`] is one temporary file. [`ChunkStore::write_slab`] appends a
//! block per slab, slabs in increasing z; an in-memory index keeps, per slab,
//! where its block lies, how many records it holds and its base vertex id.
//! Slab z's vertices get ids `base(z) .. base(z) + n(z)` in the order written, so
//! the ids are known before the quads that use them are written.
//!
//! Block layout (all little endian), two independent zstd frames so that the
//! final pass can decode vertices without quads:
//!
//! ```text
//!  vertex frame: n × { x: f32, y: f32, z: f32, class: u8 }          (13 bytes each)
//!  quad frame:   n × 4 × zigzag-LEB128( id − base(z) )               (wrapping i64)
//! ```
//!
//! Quad ids are delta-encoded against the slab's own base: they reference slabs
//! z−1..z+1, so the deltas are small and take one to three bytes each.

use super::scratch::ScratchFile;
use super::{QuadRecord, VertexRecord, CLASS_CORNER};
use crate::error::{Error, Result};
use std::os::unix::fs::FileExt;
use std::path::Path;

/// zstd level of the chunk blocks: fast, and records compress well at any level.
const ZSTD_LEVEL: i32 = 1;
/// Bytes of one encoded vertex record.
const VERTEX_BYTES: usize = 13;

/// Where one slab's block lies and what it holds.
#[derive(Clone, Copy, Debug, Default)]
struct SlabEntry {
    offset: u64,
    vertex_frame: u64,
    quad_frame: u64,
    quad_raw: u64,
    n_vertices: u64,
    n_quads: u64,
    base: u64,
}

/// One decoded slab: its records and the id of its first vertex.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Slab {
    /// Slab index.
    pub z: usize,
    /// Global id of `vertices[0]`.
    pub base: u64,
    /// Vertices in id order.
    pub vertices: Vec<VertexRecord>,
    /// Quads (global ids).
    pub quads: Vec<QuadRecord>,
}

/// Pass-1 records on disk: a temporary file of per-slab zstd blocks and its
/// in-memory index. Removed when dropped (and on SIGINT/SIGTERM).
#[derive(Debug)]
pub struct ChunkStore {
    file: ScratchFile,
    dir: Option<std::path::PathBuf>,
    index: Vec<SlabEntry>,
    end: u64,
    total_vertices: u64,
    total_quads: u64,
    raw: Vec<u8>,
}

impl ChunkStore {
    /// Creates an empty store in `temp_dir` (`--temp-dir`), or in the system
    /// temporary directory when `None`.
    pub fn create(temp_dir: Option<&Path>) -> Result<Self> {
        Ok(ChunkStore {
            file: ScratchFile::create(temp_dir, "chunks")?,
            dir: temp_dir.map(Path::to_path_buf),
            index: Vec::new(),
            end: 0,
            total_vertices: 0,
            total_quads: 0,
            raw: Vec::new(),
        })
    }

    /// Path of the temporary file (named in every I/O error).
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    /// The temporary directory given at creation (`None`: the system's); other
    /// scratch files of the mesh stage go there too.
    pub fn temp_dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// Number of slabs, i.e. one more than the highest z written (skipped slabs
    /// count as empty).
    pub fn n_slabs(&self) -> usize {
        self.index.len()
    }

    /// Total vertices written; also the id the next written vertex will get.
    pub fn total_vertices(&self) -> u64 {
        self.total_vertices
    }

    /// Total quads written.
    pub fn total_quads(&self) -> u64 {
        self.total_quads
    }

    /// Compressed bytes on disk.
    pub fn stored_bytes(&self) -> u64 {
        self.end
    }

    /// Base id of slab `z` (`None` if it was not written yet).
    pub fn base(&self, z: usize) -> Option<u64> {
        self.index.get(z).map(|e| e.base)
    }

    /// Number of vertices of slab `z` (0 if not written).
    pub fn n_vertices(&self, z: usize) -> u64 {
        self.index.get(z).map_or(0, |e| e.n_vertices)
    }

    /// Number of quads of slab `z` (0 if not written).
    pub fn n_quads(&self, z: usize) -> u64 {
        self.index.get(z).map_or(0, |e| e.n_quads)
    }

    /// Appends slab `z`'s records; its vertices get ids from
    /// [`total_vertices`](Self::total_vertices) on. Slabs must come in strictly
    /// increasing z; skipped slabs are empty. Classes must be 0..=2, positions
    /// finite, and quad ids no lower than slab z−1's base.
    pub fn write_slab(
        &mut self,
        z: usize,
        vertices: &[VertexRecord],
        quads: &[QuadRecord],
    ) -> Result<()> {
        self.check_slab(z, vertices, quads)?;
        while self.index.len() < z {
            self.push_empty();
        }
        let base = self.total_vertices;
        let offset = self.end;
        let (vertex_frame, _) = self.write_frame(|raw| encode_vertices(vertices, raw))?;
        let (quad_frame, quad_raw) = self.write_frame(|raw| encode_quads(quads, base, raw))?;
        self.index.push(SlabEntry {
            offset,
            vertex_frame,
            quad_frame,
            quad_raw,
            n_vertices: vertices.len() as u64,
            n_quads: quads.len() as u64,
            base,
        });
        self.total_vertices += vertices.len() as u64;
        self.total_quads += quads.len() as u64;
        Ok(())
    }

    /// Decodes slab `z` entirely.
    pub fn read_slab(&self, z: usize) -> Result<Slab> {
        let mut slab = Slab {
            z,
            base: self.base(z).unwrap_or(self.total_vertices),
            ..Slab::default()
        };
        self.read_vertices_into(z, &mut slab.vertices)?;
        self.read_quads_into(z, &mut slab.quads)?;
        Ok(slab)
    }

    /// Decodes slab `z`'s vertices into `out` (cleared first; empty beyond the
    /// last slab).
    pub fn read_vertices_into(&self, z: usize, out: &mut Vec<VertexRecord>) -> Result<()> {
        out.clear();
        let Some(e) = self.index.get(z).copied() else {
            return Ok(());
        };
        let raw = self.read_frame(e.offset, e.vertex_frame, e.n_vertices * VERTEX_BYTES as u64)?;
        decode_vertices(&raw, out);
        Ok(())
    }

    /// Decodes slab `z`'s quads into `out` (cleared first; empty beyond the last
    /// slab).
    pub fn read_quads_into(&self, z: usize, out: &mut Vec<QuadRecord>) -> Result<()> {
        out.clear();
        let Some(e) = self.index.get(z).copied() else {
            return Ok(());
        };
        let raw = self.read_frame(e.offset + e.vertex_frame, e.quad_frame, e.quad_raw)?;
        decode_quads(&raw, e.base, e.n_quads, out)
            .ok_or_else(|| self.corrupt(format!("quad block of slab {z} is malformed")))
    }

    fn check_slab(&self, z: usize, vertices: &[VertexRecord], quads: &[QuadRecord]) -> Result<()> {
        if z < self.index.len() {
            return Err(Error::Other(format!(
                "chunk store: slab {z} written after slab {}; slabs must come in increasing z",
                self.index.len() - 1
            )));
        }
        if let Some(v) = vertices
            .iter()
            .find(|v| v.class > CLASS_CORNER || !v.pos.iter().all(|c| c.is_finite()))
        {
            return Err(Error::Other(format!(
                "chunk store: slab {z} has an invalid vertex {v:?} (class must be 0..=2, position finite)"
            )));
        }
        let lowest = self.lowest_allowed_id(z);
        if let Some(q) = quads.iter().find(|q| q.v.iter().any(|&id| id < lowest)) {
            return Err(Error::Other(format!(
                "chunk store: quad {:?} of slab {z} references a vertex below slab {}",
                q.v,
                z.saturating_sub(1)
            )));
        }
        Ok(())
    }

    /// Lowest id a quad of slab `z` may use: the base of slab z−1.
    fn lowest_allowed_id(&self, z: usize) -> u64 {
        if z == 0 {
            return 0;
        }
        self.index
            .get(z - 1)
            .map_or(self.total_vertices, |e| e.base)
    }

    fn push_empty(&mut self) {
        self.index.push(SlabEntry {
            offset: self.end,
            base: self.total_vertices,
            ..SlabEntry::default()
        });
    }

    /// Lets `fill` encode into the (cleared) scratch buffer, compresses it and
    /// appends it; returns the compressed and raw lengths (nothing is written for
    /// an empty frame).
    fn write_frame(&mut self, fill: impl FnOnce(&mut Vec<u8>)) -> Result<(u64, u64)> {
        self.raw.clear();
        fill(&mut self.raw);
        if self.raw.is_empty() {
            return Ok((0, 0));
        }
        let packed =
            zstd::bulk::compress(&self.raw, ZSTD_LEVEL).map_err(|e| Error::io(self.path(), e))?;
        self.file
            .file()
            .write_all_at(&packed, self.end)
            .map_err(|e| Error::io(self.path(), e))?;
        self.end += packed.len() as u64;
        Ok((packed.len() as u64, self.raw.len() as u64))
    }

    fn read_frame(&self, offset: u64, len: u64, raw_len: u64) -> Result<Vec<u8>> {
        if len == 0 {
            return Ok(Vec::new());
        }
        let mut packed = vec![0u8; to_usize(len, self)?];
        self.file
            .file()
            .read_exact_at(&mut packed, offset)
            .map_err(|e| Error::io(self.path(), e))?;
        let raw = zstd::bulk::decompress(&packed, to_usize(raw_len, self)?)
            .map_err(|e| Error::io(self.path(), e))?;
        if raw.len() as u64 != raw_len {
            return Err(self.corrupt(format!(
                "block at offset {offset} decodes to {} bytes, expected {raw_len}",
                raw.len()
            )));
        }
        Ok(raw)
    }

    fn corrupt(&self, msg: String) -> Error {
        Error::io(
            self.path(),
            std::io::Error::new(std::io::ErrorKind::InvalidData, msg),
        )
    }
}

fn to_usize(n: u64, store: &ChunkStore) -> Result<usize> {
    usize::try_from(n).map_err(|_| store.corrupt(format!("block of {n} bytes is too large")))
}

/// Vertex frame: 13 bytes per record, little endian.
fn encode_vertices(vertices: &[VertexRecord], raw: &mut Vec<u8>) {
    raw.reserve(vertices.len() * VERTEX_BYTES);
    for v in vertices {
        for c in v.pos {
            raw.extend_from_slice(&c.to_le_bytes());
        }
        raw.push(v.class);
    }
}

fn decode_vertices(raw: &[u8], out: &mut Vec<VertexRecord>) {
    out.reserve(raw.len() / VERTEX_BYTES);
    for rec in raw.chunks_exact(VERTEX_BYTES) {
        let f = |i: usize| f32::from_le_bytes([rec[i], rec[i + 1], rec[i + 2], rec[i + 3]]);
        out.push(VertexRecord {
            pos: [f(0), f(4), f(8)],
            class: rec[12],
        });
    }
}

/// Quad frame: each id as zigzag LEB128 of the wrapping difference to `base`.
fn encode_quads(quads: &[QuadRecord], base: u64, raw: &mut Vec<u8>) {
    for q in quads {
        for id in q.v {
            let d = id.wrapping_sub(base) as i64;
            put_varint(raw, ((d << 1) ^ (d >> 63)) as u64);
        }
    }
}

fn decode_quads(raw: &[u8], base: u64, n: u64, out: &mut Vec<QuadRecord>) -> Option<()> {
    let mut pos = 0usize;
    for _ in 0..n {
        let mut v = [0u64; 4];
        for slot in &mut v {
            let z = get_varint(raw, &mut pos)?;
            let d = ((z >> 1) as i64) ^ -((z & 1) as i64);
            *slot = base.wrapping_add(d as u64);
        }
        out.push(QuadRecord { v });
    }
    (pos == raw.len()).then_some(())
}

fn put_varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

fn get_varint(raw: &[u8], pos: &mut usize) -> Option<u64> {
    let mut x = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *raw.get(*pos)?;
        *pos += 1;
        x |= u64::from(b & 0x7f) << shift;
        if b < 0x80 {
            return Some(x);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, class: u8) -> VertexRecord {
        VertexRecord {
            pos: [x, -x, 0.5 * x],
            class,
        }
    }

    #[test]
    fn varint_zigzag_roundtrip_extremes() {
        let ids = [0, 1, 5, 1 << 40, u64::MAX, u64::MAX - 3];
        for base in [0u64, 7, 1 << 50, u64::MAX] {
            let quads: Vec<QuadRecord> = ids
                .windows(4)
                .map(|w| QuadRecord {
                    v: [w[0], w[1], w[2], w[3]],
                })
                .collect();
            let mut raw = Vec::new();
            encode_quads(&quads, base, &mut raw);
            let mut out = Vec::new();
            decode_quads(&raw, base, quads.len() as u64, &mut out).unwrap();
            assert_eq!(out, quads);
        }
    }

    #[test]
    fn small_deltas_take_few_bytes() {
        let quads = vec![QuadRecord {
            v: [100, 101, 40, 200],
        }];
        let mut raw = Vec::new();
        encode_quads(&quads, 100, &mut raw);
        assert_eq!(raw.len(), 5); // deltas 0, 1, -60, +100: 1+1+1+2 bytes
    }

    #[test]
    fn truncated_quad_frame_is_detected() {
        let mut raw = Vec::new();
        encode_quads(&[QuadRecord { v: [1, 2, 300, 4] }], 0, &mut raw);
        let mut out = Vec::new();
        assert!(decode_quads(&raw[..raw.len() - 1], 0, 1, &mut out).is_none());
        assert!(decode_quads(&[0xff; 11], 0, 1, &mut out).is_none());
    }

    #[test]
    fn slabs_roundtrip_with_bases_and_gaps() {
        let mut s = ChunkStore::create(None).unwrap();
        s.write_slab(0, &[v(1.0, 0), v(2.0, 1)], &[]).unwrap();
        let q = QuadRecord { v: [2, 3, 4, 2] };
        s.write_slab(2, &[v(3.0, 2), v(4.0, 0)], &[q]).unwrap();
        s.write_slab(3, &[v(5.0, 0)], &[]).unwrap();
        assert_eq!(s.n_slabs(), 4);
        assert_eq!(s.base(1), Some(2));
        assert_eq!(s.base(2), Some(2));
        assert_eq!(s.base(3), Some(4));
        assert_eq!(s.total_vertices(), 5);
        assert_eq!(s.total_quads(), 1);
        let slab = s.read_slab(2).unwrap();
        assert_eq!(slab.base, 2);
        assert_eq!(slab.vertices, vec![v(3.0, 2), v(4.0, 0)]);
        assert_eq!(slab.quads, vec![q]);
        assert_eq!(s.read_slab(0).unwrap().vertices, vec![v(1.0, 0), v(2.0, 1)]);
        assert!(s.read_slab(1).unwrap().vertices.is_empty());
        assert!(s.read_slab(9).unwrap().quads.is_empty());
    }

    #[test]
    fn bad_slabs_are_refused() {
        let mut s = ChunkStore::create(None).unwrap();
        s.write_slab(0, &[v(1.0, 0)], &[]).unwrap();
        s.write_slab(1, &[v(1.0, 0)], &[]).unwrap();
        assert!(s.write_slab(1, &[], &[]).is_err(), "z not increasing");
        assert!(s.write_slab(2, &[v(1.0, 3)], &[]).is_err(), "class 3");
        assert!(s.write_slab(2, &[v(f32::NAN, 0)], &[]).is_err(), "NaN");
        let below = QuadRecord { v: [0, 1, 1, 1] };
        assert!(s.write_slab(3, &[], &[below]).is_err(), "id below slab z-1");
        assert_eq!(s.n_slabs(), 2, "refused slabs leave no trace");
    }
}
