//! Output files that are never left half-written (architecture §1).
//!
//! [`AtomicFile`] writes to a hidden temporary name beside the destination and
//! renames it into place only on [`AtomicFile::commit`]. Dropping it without a
//! commit (an error, a panic unwinding) removes the temporary file.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written under a temporary name until it is committed.
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

/// Whether `name` is an [`AtomicFile`]'s temporary (`.{name}.crease-tmp-{pid}`).
pub(crate) fn is_atomic_temporary(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(".crease-tmp-")
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

impl AtomicFile {
    /// Starts writing `dest` (through `.{name}.crease-tmp-{pid}` in the same directory).
    pub fn create(dest: impl AsRef<Path>) -> Result<Self> {
        let dest = dest.as_ref().to_path_buf();
        let name = dest
            .file_name()
            .ok_or_else(|| Error::Usage(format!("{}: not a file name", dest.display())))?
            .to_string_lossy()
            .to_string();
        check_destination(&dest)?;
        let tmp = dest.with_file_name(format!(".{name}.crease-tmp-{}", std::process::id()));
        let file = File::create(&tmp).map_err(|e| create_error(&dest, e))?;
        crate::cleanup::register(&tmp);
        Ok(AtomicFile {
            dest,
            tmp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// The final destination path.
    pub fn path(&self) -> &Path {
        &self.dest
    }

    /// Flushes, syncs and renames the file into place. On any failure the
    /// temporary file is removed and the destination is left as it was.
    pub fn commit(mut self) -> Result<()> {
        let w = self.writer.take().expect("writer present until commit");
        let done = w
            .into_inner()
            .map_err(|e| Error::io(&self.dest, e.into_error()))
            .and_then(|file| file.sync_all().map_err(|e| Error::io(&self.dest, e)))
            .and_then(|()| {
                std::fs::rename(&self.tmp, &self.dest).map_err(|e| Error::io(&self.dest, e))
            });
        if done.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        crate::cleanup::unregister(&self.tmp);
        done
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.as_mut().expect("not committed").write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.writer.as_mut().expect("not committed").write_all(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.as_mut().expect("not committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
            crate::cleanup::unregister(&self.tmp);
        }
    }
}

/// Checks up front that `dest` can be an output file: not a directory, and in
/// a directory that exists — so a long run does not fail only at its end.
pub(crate) fn check_destination(dest: &Path) -> Result<()> {
    if dest.is_dir() {
        return Err(Error::Usage(format!(
            "{}: is a directory; give a file name for the output",
            dest.display()
        )));
    }
    match dest.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) if !d.is_dir() => Err(missing_dir(dest, d)),
        _ => Ok(()),
    }
}

/// The usage error for an output in a directory that does not exist.
fn missing_dir(dest: &Path, dir: &Path) -> Error {
    Error::Usage(format!(
        "{}: cannot write the output: directory {} does not exist",
        dest.display(),
        dir.display()
    ))
}

/// The error for a temporary output file that cannot be created: a missing
/// directory is named as such (it is the user's path, exit 2); anything else
/// (permissions, a full disk) stays an I/O error.
fn create_error(dest: &Path, e: std::io::Error) -> Error {
    match dest.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) if e.kind() == std::io::ErrorKind::NotFound && !d.is_dir() => missing_dir(dest, d),
        _ => Error::io(dest, e),
    }
}
