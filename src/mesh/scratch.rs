//! Temporary files of the mesh stage: created with a fresh name in the temporary
//! directory, registered with [`crate::cleanup`] so SIGINT/SIGTERM remove them,
//! and removed on drop.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A read-write temporary file that deletes itself when dropped.
#[derive(Debug)]
pub(crate) struct ScratchFile {
    path: PathBuf,
    file: File,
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
