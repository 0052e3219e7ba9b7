//! Temporary files of the mesh stage: created with a fresh name in the temporary
//! directory, registered with [`crate::cleanup`] so SIGINT/SIGTERM remove them,
//! and removed on drop. A [`Spool`] is such a file written once, then read
//! through a memory map.

use crate::error::{Error, Result};
use memmap2::Mmap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A read-write temporary file that deletes itself when dropped.
#[derive(Debug)]
pub(crate) struct ScratchFile {
    path: PathBuf,
    file: File,
}

/// Whether `name` is a [`ScratchFile`]'s (`crease-<pid>-<n>-<kind>.tmp`).
pub(crate) fn is_scratch_name(name: &str) -> bool {
    name.strip_prefix("crease-")
        .and_then(|rest| rest.strip_suffix(".tmp"))
        .and_then(|rest| rest.split('-').next())
        .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

impl ScratchFile {
    /// Creates `crease-<pid>-<n>-<kind>.tmp` in `dir` (the system temporary
    /// directory when `None`), never reusing an existing name.
    pub(crate) fn create(dir: Option<&Path>, kind: &str) -> Result<Self> {
        let dir = dir
            .map(Path::to_path_buf)
            .unwrap_or_else(std::env::temp_dir);
        if !dir.is_dir() {
            return Err(Error::Usage(format!(
                "{}: the temporary directory (--temp-dir, or TMPDIR) does not exist or is not a directory",
                dir.display()
            )));
        }
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let path = dir.join(format!("crease-{}-{n}-{kind}.tmp", std::process::id()));
            match OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(file) => {
                    crate::cleanup::register(&path);
                    return Ok(ScratchFile { path, file });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
    }

    /// The file's path (for error messages and tests).
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// The open file handle.
    pub(crate) fn file(&self) -> &File {
        &self.file
    }
}

impl Drop for ScratchFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        crate::cleanup::unregister(&self.path);
    }
}

/// An append-only temporary file that becomes a read-only memory map: the
/// writers that receive data before they may write it (`.stl` needs vertex
/// positions per triangle, `.vtp` writes the `sharp` flags after all positions)
/// park it here instead of in RAM. The kernel's page cache holds what fits.
///
/// ```text
///  append … append ──seal()──▶ bytes(): &[u8] (mapped), no more appends
/// ```
pub(crate) struct Spool {
    file: ScratchFile,
    writer: Option<BufWriter<File>>,
    map: Option<Mmap>,
    len: u64,
}

impl Spool {
    /// A new empty spool file `crease-<pid>-<n>-<kind>.tmp` in `dir` (the system
    /// temporary directory when `None`).
    pub(crate) fn create(dir: Option<&Path>, kind: &str) -> Result<Self> {
        let file = ScratchFile::create(dir, kind)?;
        let handle = file
            .file()
            .try_clone()
            .map_err(|e| Error::io(file.path(), e))?;
        Ok(Spool {
            file,
            writer: Some(BufWriter::with_capacity(1 << 16, handle)),
            map: None,
            len: 0,
        })
    }

    /// Appends `bytes`; an error after [`seal`](Self::seal).
    pub(crate) fn append(&mut self, bytes: &[u8]) -> Result<()> {
        let w = self.writer.as_mut().ok_or_else(|| {
            Error::Other(format!(
                "{}: spool written after it was sealed",
                self.file.path().display()
            ))
        })?;
        w.write_all(bytes)
            .map_err(|e| Error::io(self.file.path(), e))?;
        self.len += bytes.len() as u64;
        Ok(())
    }

    /// Ends the writing phase and maps the file read-only. Idempotent.
    pub(crate) fn seal(&mut self) -> Result<()> {
        let Some(w) = self.writer.take() else {
            return Ok(());
        };
        let path = self.file.path().to_path_buf();
        drop(
            w.into_inner()
                .map_err(|e| Error::io(&path, e.into_error()))?,
        );
        if self.len == 0 {
            return Ok(());
        }
        // SAFETY: the file is our own scratch file (created with create_new, never
        // shared), fully written and flushed above, and nothing writes to or
        // truncates it while the map lives: the spool owns both.
        let map = unsafe { Mmap::map(self.file.file()) }.map_err(|e| Error::io(&path, e))?;
        if (map.len() as u64) < self.len {
            return Err(Error::Other(format!(
                "{}: spool holds {} bytes, expected {}",
                path.display(),
                map.len(),
                self.len
            )));
        }
        self.map = Some(map);
        Ok(())
    }

    /// Everything appended, once sealed (empty before).
    pub(crate) fn bytes(&self) -> &[u8] {
        match &self.map {
            Some(m) => &m[..self.len as usize],
            None => &[],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spool_maps_what_was_appended_and_cleans_up() {
        let mut s = Spool::create(None, "spool-test").unwrap();
        let path = s.file.path().to_path_buf();
        assert!(s.bytes().is_empty());
        for k in 0..1000u32 {
            s.append(&k.to_le_bytes()).unwrap();
        }
        s.seal().unwrap();
        s.seal().unwrap();
        assert_eq!(s.bytes().len(), 4000);
        assert_eq!(&s.bytes()[4 * 999..], &999u32.to_le_bytes());
        assert!(s.append(&[1]).is_err(), "append after seal");
        drop(s);
        assert!(!path.exists());
        let mut empty = Spool::create(None, "spool-test").unwrap();
        empty.seal().unwrap();
        assert!(empty.bytes().is_empty());
    }
}
