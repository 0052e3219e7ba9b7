//! Volumes stored as one raw file per z-slice (MetaImage `ElementDataFile =
//! LIST` and numbered patterns such as `slice%03d.raw 0 99 1`).
//!
//! In: the volume's [`VolumeInfo`], the slice files in z order, where each
//! file's samples start ([`Skip`]) and their [`Codec`] (plain or zlib).
//! Out: a [`SliceSource`] that opens each file in turn, reads its one slice
//! into a reused buffer and closes it: one file open and one slice held at a
//! time.
//!
//! Every file is checked up front (it exists; an uncompressed one is long
//! enough), so a missing or truncated slice file fails before any work is
//! done, with the file's name and the expected and actual sizes.

use super::bytes::{volume_bytes, Codec, Skip};
use super::sample::decode;
use super::{SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// One file per z-slice, read in turn.
pub(crate) struct SliceFilesSource {
    info: VolumeInfo,
    files: Vec<PathBuf>,
    skip: Skip,
    codec: Codec,
    /// The header that named the files, for messages.
    named_by: String,
    buf: Vec<u8>,
    z: usize,
}

/// Opens `files` (one per z-slice of `info`, named by the header `named_by`)
/// as a stream of z-slices, after checking each file.
pub(crate) fn open_slice_files(
    info: VolumeInfo,
    files: Vec<PathBuf>,
    skip: Skip,
    codec: Codec,
    named_by: &str,
) -> Result<Box<dyn SliceSource>> {
    volume_bytes(info.grid.dims, info.components, info.dtype.size())
        .map_err(|m| Error::input(&info.path, m))?;
    let readable = matches!(
        (codec, skip),
        (Codec::Plain, _) | (Codec::Zlib, Skip::Bytes(_))
    );
    if !readable {
        return Err(Error::input(
            named_by,
            "per-slice files must be uncompressed, or zlib (CompressedData) with HeaderSize >= 0",
        ));
    }
    let nz = info.grid.dims[2];
    if files.len() != nz {
        return Err(Error::input(
            named_by,
            format!(
                "the header lists {} slice files, but the volume has {nz} slices",
                files.len()
            ),
        ));
    }
    let slice_bytes = info.grid.slice_len() * info.components * info.dtype.size();
    for (z, f) in files.iter().enumerate() {
        check_file(f, z, slice_bytes, skip, codec, named_by)?;
    }
    let mut buf = Vec::new();
    buf.try_reserve_exact(slice_bytes).map_err(|_| {
        Error::Other(format!(
            "{}: cannot allocate a slice buffer of {slice_bytes} bytes",
            info.path
        ))
    })?;
    buf.resize(slice_bytes, 0);
    Ok(Box::new(SliceFilesSource {
        info,
        files,
        skip,
        codec,
        named_by: named_by.to_string(),
        buf,
        z: 0,
    }))
}

/// Checks that slice file `z` exists and, uncompressed, holds its slice.
fn check_file(
    f: &Path,
    z: usize,
    slice_bytes: usize,
    skip: Skip,
    codec: Codec,
    named_by: &str,
) -> Result<()> {
    let meta = match std::fs::metadata(f) {
        Ok(m) if m.is_file() => m,
        Ok(_) => return Err(Error::input(f, "is not a file")),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(Error::input(
                f,
                format!("file not found (slice {z} of the data files named by {named_by})"),
            ))
        }
        Err(e) => return Err(Error::io(f, e)),
    };
    let expected = match skip {
        Skip::Bytes(n) => n.saturating_add(slice_bytes as u64),
        Skip::ToEnd => slice_bytes as u64,
    };
    if codec == Codec::Plain && meta.len() < expected {
        return Err(Error::input(
            f,
            format!(
                "truncated: slice {z} needs {expected} bytes ({slice_bytes} bytes of samples \
                 after {} header bytes), but the file holds only {} bytes",
                expected - slice_bytes as u64,
                meta.len()
            ),
        ));
    }
    Ok(())
}

impl SliceFilesSource {
    /// Reads slice `z`'s samples into the buffer.
    fn read_file(&mut self, z: usize) -> Result<()> {
        let path = &self.files[z];
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let mut reader = BufReader::new(file);
        let len = self.buf.len();
        let codec = self.codec;
        let eof = |e: io::Error| {
            if e.kind() == io::ErrorKind::UnexpectedEof {
                Error::input(
                    path,
                    format!("truncated: the file ends before its {len} bytes of samples"),
                )
            } else if codec == Codec::Plain {
                Error::io(path, e)
            } else {
                Error::input(path, format!("corrupt zlib stream: {e}"))
            }
        };
        match (self.codec, self.skip) {
            (Codec::Plain, Skip::Bytes(n)) => {
                reader
                    .seek(SeekFrom::Start(n))
                    .map_err(|e| Error::io(path, e))?;
                reader.read_exact(&mut self.buf).map_err(eof)
            }
            (Codec::Plain, Skip::ToEnd) => {
                let back = -(self.buf.len() as i64);
                reader
                    .seek(SeekFrom::End(back))
                    .map_err(|e| Error::io(path, e))?;
                reader.read_exact(&mut self.buf).map_err(eof)
            }
            (Codec::Zlib, Skip::Bytes(n)) => {
                let mut dec = flate2::bufread::ZlibDecoder::new(reader);
                io::copy(&mut (&mut dec).take(n), &mut io::sink()).map_err(eof)?;
                dec.read_exact(&mut self.buf).map_err(eof)
            }
            _ => Err(Error::Other(format!(
                "{}: internal: unsupported per-slice codec",
                self.named_by
            ))),
        }
    }
}

impl SliceSource for SliceFilesSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        let want = self.info.grid.slice_len() * self.info.components;
        if z >= self.files.len() || out.len() != want {
            return Err(Error::Other(format!(
                "{}: internal: slice {z} of {} requested with a buffer of {} values",
                self.info.path,
                self.files.len(),
                out.len()
            )));
        }
        self.read_file(z)?;
        decode(&self.buf, self.info.dtype, self.info.endian, out);
        self.z += 1;
        Ok(())
    }

    fn skip_slices(&mut self, n: usize, _scratch: &mut [f32]) -> Result<()> {
        self.z = crate::grid::skipped_to(&self.info.path, self.z, n, self.files.len())?;
        Ok(())
    }
}
