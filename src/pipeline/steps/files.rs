//! The files of a work directory: frame files (zstd frames, a JSON footer, a
//! magic tail), the slab part writer and the parts read back as one store.
//!
//! ```text
//!  frame file:  frame* │ footer (JSON) │ footer length (u64 LE) │ magic (8 bytes)
//! ```
//!
//! Every file is written under a temporary name beside its final one and
//! renamed when complete, so a file that exists is whole, and a retried task
//! (same plan, same slab) renames the same bytes over it. Nothing in a file
//! depends on the run (no times, no host, no thread count).

use crate::error::{Error, Result};
use crate::mesh::finalize::SlabRecords;
use crate::mesh::{QuadRecord, VertexRecord};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// zstd level of the frames: fast; the records compress well at any level.
const ZSTD_LEVEL: i32 = 1;
/// Bytes of one vertex record: x, y, z (f32), class (u8).
const VERTEX_BYTES: usize = 13;
/// Bytes of one quad record: four ids relative to the slab's base (i64).
const QUAD_BYTES: usize = 32;
/// Largest raw-to-compressed ratio a frame may claim (zstd reaches a few
/// thousand only on runs of one byte; records stay far below).
const MAX_RATIO: u64 = 1 << 16;
/// The last 8 bytes of every frame file.
const MAGIC: &[u8; 8] = b"CREASE1\n";

/// Where one frame lies: its offset, compressed and raw lengths.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Frame {
    pub(crate) offset: u64,
    pub(crate) bytes: u64,
    pub(crate) raw: u64,
}

/// A frame file being written under its temporary name.
pub(crate) struct FrameWriter {
    out: Option<BufWriter<File>>,
    tmp: PathBuf,
    path: PathBuf,
    end: u64,
}

impl FrameWriter {
    /// Starts `path` (written as `path.tmp.PID` until [`FrameWriter::finish`]).
    pub(crate) fn create(path: &Path) -> Result<Self> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(format!(".tmp.{}", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        crate::cleanup::register(&tmp);
        Ok(FrameWriter {
            out: Some(BufWriter::with_capacity(1 << 20, file)),
            tmp,
            path: path.to_path_buf(),
            end: 0,
        })
    }

    /// Compresses `raw` and appends it as a frame (empty: no bytes).
    pub(crate) fn frame(&mut self, raw: &[u8]) -> Result<Frame> {
        let packed = if raw.is_empty() {
            Vec::new()
        } else {
            zstd::bulk::compress(raw, ZSTD_LEVEL).map_err(|e| Error::io(&self.tmp, e))?
        };
        let f = Frame {
            offset: self.end,
            bytes: packed.len() as u64,
            raw: raw.len() as u64,
        };
        self.write(&packed)?;
        Ok(f)
    }

    /// Bytes written so far.
    pub(crate) fn len(&self) -> u64 {
        self.end
    }

    fn write(&mut self, b: &[u8]) -> Result<()> {
        let out = self.out.as_mut().ok_or_else(|| {
            Error::Other(format!(
                "internal: {} written after it was finished",
                self.tmp.display()
            ))
        })?;
        out.write_all(b).map_err(|e| Error::io(&self.tmp, e))?;
        self.end += b.len() as u64;
        Ok(())
    }

    /// Writes `footer` and the tail, syncs, and renames the file into place.
    pub(crate) fn finish(mut self, footer: &impl Serialize) -> Result<()> {
        let json = serde_json::to_vec(footer)
            .map_err(|e| Error::Other(format!("cannot encode a step's footer: {e}")))?;
        self.write(&json)?;
        self.write(&(json.len() as u64).to_le_bytes())?;
        self.write(MAGIC)?;
        let out = self.out.take().ok_or_else(|| {
            Error::Other(format!("internal: {} finished twice", self.tmp.display()))
        })?;
        let file = out
            .into_inner()
            .map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.tmp, e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))?;
        crate::cleanup::unregister(&self.tmp);
        Ok(())
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        // Not renamed: an unfinished file is not left behind.
        let _ = std::fs::remove_file(&self.tmp);
        crate::cleanup::unregister(&self.tmp);
    }
}

/// A complete frame file opened for reading, with its footer.
pub(crate) struct FrameReader {
    file: File,
    path: PathBuf,
    /// The file's length: no frame reaches past it.
    len: u64,
}

impl FrameReader {
    /// Opens `path` and decodes its footer; `what` names the step that writes
    /// it, for the error when it is missing or incomplete.
    pub(crate) fn open<T: DeserializeOwned>(path: &Path, what: &str) -> Result<(Self, T)> {
        let file = File::open(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::Usage(format!(
                    "{} is missing: run {what} first (or again, if it failed)",
                    path.display()
                ))
            } else {
                Error::io(path, e)
            }
        })?;
        let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let r = FrameReader {
            file,
            path: path.to_path_buf(),
            len,
        };
        let footer = r.footer(what)?;
        Ok((r, footer))
    }

    fn footer<T: DeserializeOwned>(&self, what: &str) -> Result<T> {
        let len = self.len;
        let bad = || {
            Error::input(
                &self.path,
                format!("not a complete file of {what} (truncated or foreign); run {what} again"),
            )
        };
        if len < 16 {
            return Err(bad());
        }
        let mut tail = [0u8; 16];
        self.read_at(&mut tail, len - 16)?;
        if &tail[8..] != MAGIC {
            return Err(bad());
        }
        let n = u64::from_le_bytes(tail[..8].try_into().map_err(|_| bad())?);
        if n > len - 16 {
            return Err(bad());
        }
        let mut json = vec![0u8; usize::try_from(n).map_err(|_| bad())?];
        self.read_at(&mut json, len - 16 - n)?;
        serde_json::from_slice(&json).map_err(|_| bad())
    }

    fn read_at(&self, buf: &mut [u8], offset: u64) -> Result<()> {
        self.file
            .read_exact_at(buf, offset)
            .map_err(|e| Error::io(&self.path, e))
    }

    /// Decodes frame `f`.
    pub(crate) fn frame(&self, f: &Frame) -> Result<Vec<u8>> {
        if f.bytes == 0 {
            return Ok(Vec::new());
        }
        let corrupt = || {
            Error::io(
                &self.path,
                std::io::Error::new(std::io::ErrorKind::InvalidData, "a frame does not decode"),
            )
        };
        // A frame inside the file, decoding to at most MAX_RATIO times its size:
        // a damaged footer is an error, not a huge allocation.
        let inside = f
            .offset
            .checked_add(f.bytes)
            .is_some_and(|end| end <= self.len);
        if !inside || f.raw / MAX_RATIO > f.bytes {
            return Err(corrupt());
        }
        let mut packed = vec![0u8; usize::try_from(f.bytes).map_err(|_| corrupt())?];
        self.read_at(&mut packed, f.offset)?;
        let raw = zstd::bulk::decompress(&packed, usize::try_from(f.raw).map_err(|_| corrupt())?)
            .map_err(|_| corrupt())?;
        if raw.len() as u64 != f.raw {
            return Err(corrupt());
        }
        Ok(raw)
    }
}

/// Little-endian fields out of a byte slice, in order.
pub(crate) struct Fields<'a>(pub(crate) &'a [u8]);

impl Fields<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut b = [0u8; N];
        let n = N.min(self.0.len());
        b[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        b
    }
    pub(crate) fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub(crate) fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    pub(crate) fn f32x3(&mut self) -> [f32; 3] {
        [self.f32(), self.f32(), self.f32()]
    }
}

/// Appends `f32`s little endian.
pub(crate) fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// One owned slab's two frames in a part file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct SlabFrames {
    pub(crate) vertices: Frame,
    pub(crate) quads: Frame,
    pub(crate) n_vertices: u64,
    pub(crate) n_quads: u64,
}

/// Writes a slab part's records, slab by slab, into its part file. Ids are
/// the part's own (its first owned slab's first vertex is 0).
pub(crate) struct PartWriter {
    pub(crate) file: FrameWriter,
    /// The first owned slab.
    pub(crate) first: usize,
    pub(crate) slabs: Vec<SlabFrames>,
    pub(crate) vertices: u64,
    raw: Vec<u8>,
}

impl PartWriter {
    /// A part file at `path` for the slabs from `first` on.
    pub(crate) fn create(path: &Path, first: usize) -> Result<Self> {
        Ok(PartWriter {
            file: FrameWriter::create(path)?,
            first,
            slabs: Vec::new(),
            vertices: 0,
            raw: Vec::new(),
        })
    }

    /// Appends slab `z`'s records (slabs in increasing z; skipped slabs empty).
    pub(crate) fn write_slab(
        &mut self,
        z: usize,
        vertices: &[VertexRecord],
        quads: &[QuadRecord],
    ) -> Result<()> {
        let k = z.checked_sub(self.first).filter(|&k| k >= self.slabs.len());
        let Some(k) = k else {
            return Err(Error::Other(format!(
                "internal: slab {z} written out of order to {}",
                self.file.path.display()
            )));
        };
        self.slabs.resize(k, SlabFrames::default());
        let base = self.vertices;
        self.raw.clear();
        for v in vertices {
            put_f32s(&mut self.raw, &v.pos);
            self.raw.push(v.class);
        }
        let vf = self.file.frame(&self.raw)?;
        self.raw.clear();
        for q in quads {
            for id in q.v {
                self.raw
                    .extend_from_slice(&id.wrapping_sub(base).to_le_bytes());
            }
        }
        let qf = self.file.frame(&self.raw)?;
        self.slabs.push(SlabFrames {
            vertices: vf,
            quads: qf,
            n_vertices: vertices.len() as u64,
            n_quads: quads.len() as u64,
        });
        self.vertices += vertices.len() as u64;
        Ok(())
    }

    /// Compressed bytes written so far.
    pub(crate) fn stored_bytes(&self) -> u64 {
        self.file.len()
    }
}

/// One part as the stitch reads it.
pub(crate) struct PartRecords {
    pub(crate) reader: FrameReader,
    /// Its first owned slab.
    pub(crate) first: usize,
    pub(crate) slabs: Vec<SlabFrames>,
    /// Global id of its first vertex.
    pub(crate) base: u64,
}

/// Every part of a plan read as one store: slab z of the volume is slab
/// z − first of the part that owns it, its ids offset by the part's base.
pub(crate) struct PartsStore {
    pub(crate) parts: Vec<PartRecords>,
    /// (global base of each slab, part index, slab index in part).
    pub(crate) index: Vec<(u64, usize, usize)>,
    pub(crate) total: u64,
    pub(crate) temp_dir: Option<PathBuf>,
}

impl PartsStore {
    /// The store of `parts` (in slab order, each starting where the one
    /// before ended), `n_slabs` slabs in all.
    pub(crate) fn new(
        mut parts: Vec<PartRecords>,
        n_slabs: usize,
        temp_dir: Option<PathBuf>,
    ) -> Self {
        let mut index = Vec::with_capacity(n_slabs);
        let mut total = 0u64;
        for (p, part) in parts.iter_mut().enumerate() {
            part.base = total;
            for (k, s) in part.slabs.iter().enumerate() {
                while index.len() < part.first + k {
                    index.push((total, p, usize::MAX));
                }
                index.push((total, p, k));
                total += s.n_vertices;
            }
        }
        while index.len() < n_slabs {
            index.push((total, parts.len(), usize::MAX));
        }
        PartsStore {
            parts,
            index,
            total,
            temp_dir,
        }
    }

    fn slab(&self, z: usize) -> Option<(&PartRecords, &SlabFrames, u64)> {
        let &(base, p, k) = self.index.get(z)?;
        let part = self.parts.get(p)?;
        Some((part, part.slabs.get(k)?, base))
    }
}

impl SlabRecords for PartsStore {
    fn n_slabs(&self) -> usize {
        self.index.len()
    }
    fn base(&self, z: usize) -> Option<u64> {
        self.index.get(z).map(|e| e.0)
    }
    fn total_vertices(&self) -> u64 {
        self.total
    }
    fn read_vertices_into(&self, z: usize, out: &mut Vec<VertexRecord>) -> Result<()> {
        out.clear();
        let Some((part, s, _)) = self.slab(z) else {
            return Ok(());
        };
        let raw = part.reader.frame(&s.vertices)?;
        out.extend(raw.chunks_exact(VERTEX_BYTES).map(|c| {
            let mut f = Fields(c);
            VertexRecord {
                pos: f.f32x3(),
                class: f.u8(),
            }
        }));
        Ok(())
    }
    fn read_quads_into(&self, z: usize, out: &mut Vec<QuadRecord>) -> Result<()> {
        out.clear();
        let Some((part, s, base)) = self.slab(z) else {
            return Ok(());
        };
        let raw = part.reader.frame(&s.quads)?;
        out.extend(raw.chunks_exact(QUAD_BYTES).map(|c| {
            let mut f = Fields(c);
            QuadRecord {
                v: [0; 4].map(|_: u64| f.u64().wrapping_add(base)),
            }
        }));
        Ok(())
    }
    fn temp_dir(&self) -> Option<&Path> {
        self.temp_dir.as_deref()
    }
}
