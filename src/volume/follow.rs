//! `extract --follow`: read a reconstruction while it is being written.
//!
//! In: a directory or glob of TIFF or DICOM slice files that a reconstruction
//! writes one by one in natural name order, or an uncompressed raw file that
//! grows slice by slice; the expected slice count ([`FollowParams::slices`],
//! else `--dims`' z); a timeout. Out: a [`SliceSource`] that hands slice z to
//! the pipeline as soon as it is complete, so the mesh is ready moments after
//! the last slice is written.
//!
//! * **Complete.** A slice file counts as complete when a later file exists
//!   (the writer has moved on), or its size has not changed over one poll and
//!   its last change is at least [`FollowParams::settle`] old; then it is
//!   read, and a file that does not read (still being written, or written in
//!   several steps) is read again after the next change, until the timeout.
//!   Files renamed into place (`slice_0007.tif.part` → `slice_0007.tif`)
//!   and hidden files never match the stack until they have their final name.
//!   A raw slice is complete when the file holds all its bytes.
//! * **Which files.** TIFF: the `.tif`/`.tiff` files of the directory or the
//!   glob's matches; DICOM (decided by the first file's `DICM` marker): the
//!   DICOM files among them, other files skipped. Slice z is the z-th file in
//!   natural order, so the writer must name the files in slice order; DICOM
//!   files must also lie at the next position along the slice normal (the
//!   first two fix the gap), so a slice written out of order is an error, not
//!   a sheared mesh.
//! * **Timeout.** When slice z is not complete within
//!   [`FollowParams::timeout`] of the previous slice (or of the start), the
//!   read fails with an input error naming the slice, the file and the last
//!   read error: no mesh is written.

use super::bytes::{check_spacing, volume_bytes};
use super::dicom::{has_dicom_magic, DicomFollower};
use super::files::{glob_match, is_glob, natural_cmp};
use super::sample::decode;
use super::tiff::{is_tiff_name, read_slice_file, slice_file, SliceFile};
use super::{Endian, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use std::collections::HashSet;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// How `--follow` waits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FollowParams {
    /// Expected number of slices (`--slices N`); `None`: `--dims`' z.
    pub slices: Option<usize>,
    /// Longest wait for one slice.
    pub timeout: Duration,
    /// Time between looks at the folder or file.
    pub poll: Duration,
    /// Age of a file's last change after which an unchanged size counts as
    /// complete (when no later file exists yet).
    pub settle: Duration,
}

impl Default for FollowParams {
    fn default() -> Self {
        FollowParams {
            slices: None,
            timeout: Duration::from_secs(60),
            poll: Duration::from_millis(100),
            settle: Duration::from_millis(300),
        }
    }
}

/// Opens `path` to be followed as it is written (see the module docs).
pub(crate) fn open_follow(
    path: &str,
    layout: &RawLayout,
    params: &FollowParams,
) -> Result<Box<dyn SliceSource>> {
    let p = Path::new(path);
    if path == "-" {
        return Err(Error::Usage(
            "--follow reads a folder of slices or a growing raw file, not stdin (which \
             streams anyway)"
                .into(),
        ));
    }
    let nz = params.slices.or(layout.dims.map(|d| d[2]));
    if p.is_dir() || is_glob(path) {
        let nz = nz.ok_or_else(|| {
            Error::Usage(format!(
                "--follow on {path} needs the number of slices to wait for: --slices N"
            ))
        })?;
        return open_stack(path, layout, params, nz);
    }
    open_raw(path, layout, params, nz)
}

/// What the stack's files are.
enum Reader {
    Tiff { first: SliceFile, buf: Vec<u8> },
    Dicom(Box<DicomFollower>),
}

/// A followed folder or glob of slice files.
struct FollowStack {
    info: VolumeInfo,
    lister: Lister,
    reader: Reader,
    params: FollowParams,
    z: usize,
}

/// Lists the stack's files in natural order, as they are now.
struct Lister {
    path: String,
    dir: PathBuf,
    pattern: Option<String>,
    dicom: bool,
    /// Names known not to be DICOM (DICOM stacks skip them).
    not_dicom: HashSet<PathBuf>,
}

impl Lister {
    fn new(path: &str) -> Result<Lister> {
        let p = Path::new(path);
        let (dir, pattern) = if p.is_dir() {
            (p.to_path_buf(), None)
        } else {
            let dir = match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            (dir, name)
        };
        if !dir.is_dir() {
            return Err(Error::input(path, "the folder to follow does not exist"));
        }
        Ok(Lister {
            path: path.to_string(),
            dir,
            pattern,
            dicom: false,
            not_dicom: HashSet::new(),
        })
    }

    /// The candidate files now, in natural order. Before the format is
    /// known, TIFF names and files that may be DICOM; a TIFF stack keeps
    /// only TIFF names, a DICOM stack drops files shown not to be DICOM.
    fn files(&mut self, tiff_only: bool) -> Result<Vec<PathBuf>> {
        let entries = std::fs::read_dir(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        let mut names = Vec::new();
        for e in entries {
            let e = e.map_err(|e| Error::io(&self.dir, e))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let keep = !name.starts_with('.')
                && self.pattern.as_ref().is_none_or(|p| glob_match(p, &name))
                && (!tiff_only || is_tiff_name(&name));
            if keep && e.path().is_file() {
                names.push(name);
            }
        }
        names.sort_by(|a, b| natural_cmp(a, b));
        let mut files: Vec<PathBuf> = names.into_iter().map(|n| self.dir.join(n)).collect();
        if self.dicom {
            files.retain(|f| !self.not_dicom.contains(f));
        }
        Ok(files)
    }

    /// For a DICOM stack: drops `f` for good if it shows it has no DICOM
    /// marker (it is long enough to hold one, or has not changed for
    /// `settle`); true if it was dropped.
    fn drop_if_not_dicom(&mut self, f: &Path, settle: Duration) -> bool {
        let decided = std::fs::metadata(f).is_ok_and(|m| {
            m.len() >= 132
                || m.modified()
                    .ok()
                    .and_then(|t| SystemTime::now().duration_since(t).ok())
                    .is_some_and(|age| age >= settle)
        });
        if self.dicom && decided && !has_dicom_magic(f) {
            self.not_dicom.insert(f.to_path_buf());
            return true;
        }
        false
    }
}

/// Waits until file `z` of the stack is complete and `read` succeeds on it.
fn wait_for<T>(
    lister: &mut Lister,
    tiff_only: bool,
    z: usize,
    params: &FollowParams,
    mut read: impl FnMut(&Path) -> Result<T>,
) -> Result<T> {
    let start = Instant::now();
    let mut seen: Option<(PathBuf, u64)> = None;
    let mut last_err: Option<Error> = None;
    let mut tried: Option<(PathBuf, u64)> = None;
    loop {
        let files = lister.files(tiff_only)?;
        if let Some(f) = files.get(z).cloned() {
            if lister.drop_if_not_dicom(&f, params.settle) {
                continue;
            }
            let meta = std::fs::metadata(&f).ok();
            let size = meta.as_ref().map_or(0, |m| m.len());
            let old = meta
                .and_then(|m| m.modified().ok())
                .and_then(|t| SystemTime::now().duration_since(t).ok())
                .is_some_and(|age| age >= params.settle);
            let stable = seen.as_ref() == Some(&(f.clone(), size)) && old;
            let complete = files.len() > z + 1 || stable;
            if complete && size > 0 && tried.as_ref() != Some(&(f.clone(), size)) {
                match read(&f) {
                    Ok(v) => return Ok(v),
                    Err(e) => {
                        last_err = Some(e);
                        tried = Some((f.clone(), size));
                    }
                }
            }
            seen = Some((f, size));
        }
        if start.elapsed() >= params.timeout {
            let what = match &seen {
                Some((f, n)) => format!("{} ({n} bytes)", f.display()),
                None => "no such file yet".to_string(),
            };
            let why = last_err.map_or(String::new(), |e| format!("; last read: {e}"));
            return Err(Error::input(
                &lister.path,
                format!(
                    "--follow: slice {} ({what}) was not complete within {:.1} s{why}",
                    z + 1,
                    params.timeout.as_secs_f64()
                ),
            ));
        }
        std::thread::sleep(params.poll);
    }
}

/// Waits for the first TIFF name (a TIFF stack) or DICOM file (a DICOM
/// stack) to appear; other files do not decide.
fn detect(lister: &mut Lister, params: &FollowParams) -> Result<bool> {
    let start = Instant::now();
    loop {
        let files = lister.files(false)?;
        if files.iter().any(|f| is_tiff_name(&f.to_string_lossy())) {
            return Ok(false);
        }
        if files.iter().any(|f| has_dicom_magic(f)) {
            return Ok(true);
        }
        if start.elapsed() >= params.timeout {
            return Err(Error::input(
                &lister.path,
                format!(
                    "--follow: no TIFF slice or DICOM file appeared within {:.1} s",
                    params.timeout.as_secs_f64()
                ),
            ));
        }
        std::thread::sleep(params.poll);
    }
}

/// Opens a followed stack once its first file (two for DICOM) can be read.
fn open_stack(
    path: &str,
    layout: &RawLayout,
    params: &FollowParams,
    nz: usize,
) -> Result<Box<dyn SliceSource>> {
    let mut lister = Lister::new(path)?;
    let dicom = detect(&mut lister, params)?;
    lister.dicom = dicom;
    let (info, reader) = if dicom {
        let first = wait_for(&mut lister, false, 0, params, |f| Ok(f.to_path_buf()))?;
        let second = wait_for(&mut lister, false, 1, params, |f| Ok(f.to_path_buf()))?;
        let (follower, info) = wait_for(&mut lister, false, 1, params, |_| {
            DicomFollower::new(path, [&first, &second], nz, layout)
        })?;
        (info, Reader::Dicom(Box::new(follower)))
    } else {
        let first = wait_for(&mut lister, true, 0, params, |f| slice_file(f, layout))?;
        let dims = [first.size[0], first.size[1], nz];
        volume_bytes(dims, 1, first.dtype.size()).map_err(|m| Error::input(path, m))?;
        check_spacing(first.spacing.0).map_err(|m| Error::input(path, m))?;
        let info = VolumeInfo {
            path: path.to_string(),
            grid: Grid::new(dims, first.spacing.0),
            dtype: first.dtype,
            endian: Endian::Little,
            format: format!(
                "TIFF stack followed as it is written, {nz} files, {}; {}",
                first.compression, first.spacing.1
            ),
            components: 1,
        };
        let buf = Vec::new();
        (info, Reader::Tiff { first, buf })
    };
    Ok(Box::new(FollowStack {
        info,
        lister,
        reader,
        params: *params,
        z: 0,
    }))
}

impl SliceSource for FollowStack {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        check_request(&self.info, z, out.len())?;
        let tiff_only = matches!(self.reader, Reader::Tiff { .. });
        let reader = &mut self.reader;
        wait_for(
            &mut self.lister,
            tiff_only,
            z,
            &self.params,
            |f| match reader {
                Reader::Tiff { first, buf } => read_slice_file(f, first, buf, out),
                Reader::Dicom(d) => d.read(z, f, out),
            },
        )?;
        self.z += 1;
        Ok(())
    }
}

/// A raw file followed as it grows.
struct FollowRaw {
    info: VolumeInfo,
    file: PathBuf,
    header: u64,
    buf: Vec<u8>,
    params: FollowParams,
    z: usize,
}

/// Opens a raw file that may still be growing (or not exist yet).
fn open_raw(
    path: &str,
    layout: &RawLayout,
    params: &FollowParams,
    nz: Option<usize>,
) -> Result<Box<dyn SliceSource>> {
    let lower = path.to_ascii_lowercase();
    if lower.ends_with(".zst") || lower.ends_with(".gz") {
        return Err(Error::Usage(format!(
            "--follow reads an uncompressed raw file as it grows, not {path}"
        )));
    }
    let (Some(dims), Some(dtype)) = (layout.dims, layout.dtype) else {
        return Err(Error::Usage(format!(
            "--follow on the raw file {path} needs --dims X,Y,Z and --dtype (a header-less \
             file that grows; for a folder of slices give the folder)"
        )));
    };
    let dims = [dims[0], dims[1], nz.unwrap_or(dims[2])];
    volume_bytes(dims, 1, dtype.size()).map_err(|m| Error::input(path, m))?;
    let spacing = layout.spacing.unwrap_or([1.0; 3]);
    check_spacing(spacing).map_err(|m| Error::input(path, m))?;
    let endian = layout.endian.unwrap_or_default();
    let info = VolumeInfo {
        path: path.to_string(),
        grid: Grid::new(dims, spacing),
        dtype,
        endian,
        format: format!("raw file followed as it grows ({} endian)", endian.name()),
        components: 1,
    };
    Ok(Box::new(FollowRaw {
        buf: vec![0; dims[0] * dims[1] * dtype.size()],
        info,
        file: PathBuf::from(path),
        header: layout.header_bytes.unwrap_or(0),
        params: *params,
        z: 0,
    }))
}

impl SliceSource for FollowRaw {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        check_request(&self.info, z, out.len())?;
        let n = self.buf.len() as u64;
        let end = self.header + (z as u64 + 1) * n;
        let start = Instant::now();
        loop {
            let len = std::fs::metadata(&self.file).map_or(0, |m| m.len());
            if len >= end {
                break;
            }
            if start.elapsed() >= self.params.timeout {
                return Err(Error::input(
                    &self.file,
                    format!(
                        "--follow: slice {} was not complete within {:.1} s: the file holds \
                         {len} bytes, the slice ends at byte {end}",
                        z + 1,
                        self.params.timeout.as_secs_f64()
                    ),
                ));
            }
            std::thread::sleep(self.params.poll);
        }
        let mut f = std::fs::File::open(&self.file).map_err(|e| Error::io(&self.file, e))?;
        f.seek(SeekFrom::Start(end - n))
            .and_then(|_| f.read_exact(&mut self.buf))
            .map_err(|e| Error::io(&self.file, e))?;
        decode(&self.buf, self.info.dtype, self.info.endian, out);
        self.z += 1;
        Ok(())
    }
}

/// The error for a slice asked for past the end or with a wrong-sized buffer
/// (both followers share it).
fn check_request(info: &VolumeInfo, z: usize, len: usize) -> Result<()> {
    if z >= info.grid.dims[2] || len != info.grid.slice_len() {
        return Err(Error::Other(format!(
            "{}: internal: followed slice {z} requested with a buffer of {len} values",
            info.path
        )));
    }
    Ok(())
}
