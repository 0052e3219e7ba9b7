//! Byte sources: where a volume's samples live and how they become `f32` slices.
//!
//! In: a [`VolumeInfo`] (what the header or the flags say) and a [`DataSpec`]
//! (which file, how many bytes or lines to skip, which codec). Out: a
//! [`SliceSource`] that decodes one z-slice per call.
//!
//! Two implementations share the work:
//!
//! * [`MappedSource`] — uncompressed files. The file is memory-mapped in windows
//!   of whole slices, at most [`MAP_WINDOW_BYTES`] each, and samples are decoded
//!   straight from the mapping into the caller's slice (no intermediate copy).
//!   The previous window is unmapped before the next is mapped, so resident
//!   memory (mapped pages count in RSS) stays bounded whatever the file size.
//! * [`StreamSource`] — gzip, zlib and zstd streams and stdin. Bytes are decoded
//!   slice by slice into one reused buffer. Truncation is only visible when the
//!   stream ends early, so the error names the slice where it happened.
//!
//! Everything a header can get wrong about the size of the data (too short,
//! too long for a raw file, dims that overflow) is checked here, up front where
//! the size is known.

use super::sample::decode;
use super::{Dtype, Endian, Grid, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use memmap2::{Mmap, MmapOptions};
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The most bytes of a file mapped at one time (a window holds whole slices; a
/// single slice larger than this is mapped alone).
pub const MAP_WINDOW_BYTES: usize = 16 << 20;

/// Capacity of the buffered reader under the decoders.
const STREAM_BUFFER_BYTES: usize = 1 << 20;

/// How the sample bytes are encoded on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codec {
    /// Plain samples: memory-mapped for files, streamed for stdin.
    Plain,
    /// A gzip stream (NRRD `encoding: gzip`, `*.gz` raw files).
    Gzip,
    /// A zlib stream (MetaImage `CompressedData = True`).
    Zlib,
    /// A zstd stream (`*.zst` data files).
    Zstd,
}

impl Codec {
    /// How an error message names the stream (`gzip stream`, ...).
    fn stream_name(self) -> &'static str {
        match self {
            Codec::Plain => "data",
            Codec::Gzip => "gzip stream",
            Codec::Zlib => "zlib stream",
            Codec::Zstd => "zstd stream",
        }
    }
}

/// Where the samples start, counted after `file_offset` and the skipped lines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Skip {
    /// Skip this many bytes (decoded bytes for a compressed stream).
    Bytes(u64),
    /// The samples are the last bytes of the file (NRRD `byte skip: -1`,
    /// MetaImage `HeaderSize = -1`); uncompressed files only.
    ToEnd,
}

/// The file that holds the samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DataFile {
    /// A file on disk.
    Path(PathBuf),
    /// Standard input (always streamed).
    Stdin,
}

/// Everything needed to find and decode the samples of a volume.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataSpec {
    /// The file holding the samples.
    pub file: DataFile,
    /// Bytes at the start of the file that are not data (an attached header).
    pub file_offset: u64,
    /// Lines skipped after `file_offset` (NRRD `line skip`), before decoding.
    pub line_skip: u64,
    /// Bytes skipped after the lines (after decoding, for compressed streams).
    pub skip: Skip,
    /// The encoding of the bytes.
    pub codec: Codec,
    /// True for raw inputs described by flags: an uncompressed file must hold
    /// exactly skip + data bytes, a compressed one must end with the last slice.
    pub exact_size: bool,
    /// The header that named the data file, for messages (`None` for raw input).
    pub named_by: Option<String>,
}

/// Tuning of the byte sources; [`OpenOptions::default`] is what `open` uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OpenOptions {
    /// The most bytes mapped at a time by [`MappedSource`] (at least one slice is
    /// always mapped). Smaller values trade a few more `mmap` calls for less RSS.
    pub map_window_bytes: usize,
    /// The most decoded bytes a Zarr reader holds for one z layer of chunks
    /// ([`LAYER_BUDGET_BYTES`](super::zarr::LAYER_BUDGET_BYTES) by default);
    /// deeper layers are read slice by slice.
    pub zarr_layer_bytes: usize,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions {
            map_window_bytes: MAP_WINDOW_BYTES,
            zarr_layer_bytes: super::zarr::LAYER_BUDGET_BYTES,
        }
    }
}

/// Checks that a volume of `dims` with `components` values of `sample_size`
/// bytes per vertex is one crease can work on, and returns its size in bytes.
///
/// Errors (as text, for the caller to attach the file name): an axis with
/// fewer than 2 samples, and sizes whose product overflows 64 bits.
pub fn volume_bytes(
    dims: [usize; 3],
    components: usize,
    sample_size: usize,
) -> std::result::Result<u64, String> {
    for (axis, &n) in ["x", "y", "z"].iter().zip(dims.iter()) {
        if n < 2 {
            return Err(format!(
                "the volume has {n} sample(s) along {axis}: crease needs at least 2 samples along each axis"
            ));
        }
    }
    if components == 0 {
        return Err("the volume has 0 values per sample".into());
    }
    let overflow = || {
        format!(
            "sizes {} x {} x {} (x {components} components x {sample_size} bytes) overflow 64 bits",
            dims[0], dims[1], dims[2]
        )
    };
    let mut total = sample_size as u64;
    for n in [components, dims[0], dims[1], dims[2]] {
        total = total.checked_mul(n as u64).ok_or_else(overflow)?;
    }
    // A slice must be addressable on this machine.
    usize::try_from(total / dims[2] as u64).map_err(|_| overflow())?;
    Ok(total)
}

/// Checks that every spacing is a finite positive number.
pub(crate) fn check_spacing(spacing: [f64; 3]) -> std::result::Result<(), String> {
    for (axis, &s) in ["x", "y", "z"].iter().zip(spacing.iter()) {
        if !(s.is_finite() && s > 0.0) {
            return Err(format!(
                "spacing along {axis} is {s}: spacings must be finite positive numbers"
            ));
        }
    }
    Ok(())
}

/// What the header of a NRRD or MetaImage file says about its volume, before
/// the `--spacing` flag and the defaults (spacing 1, origin 0) apply.
#[derive(Clone, Debug)]
pub(crate) struct HeaderVolume<'a> {
    /// The header file as the user named it.
    pub path: &'a str,
    /// Human-readable format (`NRRD (detached, gzip)`, ...).
    pub format: String,
    /// Grid size.
    pub dims: [usize; 3],
    /// The header's spacing, if it gives one.
    pub spacing: Option<[f64; 3]>,
    /// The header's origin, if it gives one.
    pub origin: Option<[f64; 3]>,
    /// Sample type on disk.
    pub dtype: Dtype,
    /// Byte order on disk.
    pub endian: Endian,
    /// Values per grid vertex.
    pub components: usize,
}

impl HeaderVolume<'_> {
    /// The [`VolumeInfo`]: spacing from `flag_spacing` (the `--spacing` flag),
    /// else the header, else 1, and it must be finite and positive (an input
    /// error naming the file otherwise); origin from the header, else 0.
    pub fn info(self, flag_spacing: Option<[f64; 3]>) -> Result<VolumeInfo> {
        let spacing = flag_spacing.or(self.spacing).unwrap_or([1.0; 3]);
        check_spacing(spacing).map_err(|m| Error::input(self.path, m))?;
        Ok(VolumeInfo {
            path: self.path.to_string(),
            grid: Grid {
                dims: self.dims,
                spacing,
                origin: self.origin.unwrap_or([0.0; 3]),
            },
            dtype: self.dtype,
            endian: self.endian,
            format: self.format,
            components: self.components,
        })
    }
}

/// Opens the samples described by `spec` as a stream of z-slices for `info`.
pub(crate) fn open_data(
    info: VolumeInfo,
    spec: &DataSpec,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let data_bytes = volume_bytes(info.grid.dims, info.components, info.dtype.size())
        .map_err(|m| Error::input(&info.path, m))?;
    match &spec.file {
        DataFile::Stdin => {
            let reader = BufReader::with_capacity(STREAM_BUFFER_BYTES, io::stdin());
            let label = "stdin".to_string();
            let path = info.path.clone();
            StreamSource::start(info, path, label, Box::new(Tagged(reader)), spec, false)
                .map(|s| Box::new(s) as Box<dyn SliceSource>)
        }
        DataFile::Path(path) => open_file_data(info, path, spec, data_bytes, opts),
    }
}

/// Opens a data file on disk: mapped if plain, streamed through its decoder otherwise.
fn open_file_data(
    info: VolumeInfo,
    path: &Path,
    spec: &DataSpec,
    data_bytes: u64,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let file = open_existing(path, spec.named_by.as_deref())?;
    let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut reader = BufReader::with_capacity(STREAM_BUFFER_BYTES, file);
    let start = skip_prefix(&mut reader, path, spec.file_offset, spec.line_skip)?;
    if spec.codec == Codec::Plain {
        let data_start = plain_data_start(path, spec, start, size, data_bytes)?;
        let file = reader.into_inner();
        let src = MappedSource::new(info, file, path, data_start, opts.map_window_bytes)?;
        return Ok(Box::new(src));
    }
    let decoder = decoder_for(spec.codec, reader, path)?;
    let label = spec.codec.stream_name().to_string();
    let path = path.display().to_string();
    let src = StreamSource::start(info, path, label, decoder, spec, true)?;
    Ok(Box::new(src))
}

/// The reader that turns the file's bytes into sample bytes for `codec`.
fn decoder_for(codec: Codec, reader: BufReader<File>, path: &Path) -> Result<Box<dyn Read + Send>> {
    let reader = Tagged(reader);
    Ok(match codec {
        Codec::Plain => Box::new(reader),
        Codec::Gzip => Box::new(flate2::bufread::MultiGzDecoder::new(reader)),
        Codec::Zlib => Box::new(flate2::bufread::ZlibDecoder::new(reader)),
        Codec::Zstd => Box::new(
            zstd::stream::read::Decoder::with_buffer(reader).map_err(|e| Error::io(path, e))?,
        ),
    })
}

/// A data file named by the header at `header`: relative names are relative
/// to the header's directory, absolute names stay as they are.
pub(crate) fn resolve_data_file(header: &str, name: &str) -> PathBuf {
    let n = Path::new(name);
    if n.is_absolute() {
        return n.to_path_buf();
    }
    Path::new(header)
        .parent()
        .map(|d| d.join(n))
        .unwrap_or_else(|| n.to_path_buf())
}

/// Opens `path` for reading; a missing file or a directory is bad input, not
/// an I/O failure.
pub(crate) fn open_existing(path: &Path, named_by: Option<&str>) -> Result<File> {
    if path.is_dir() {
        return Err(Error::input(path, "is a directory, not a volume file"));
    }
    File::open(path).map_err(|e| {
        if e.kind() == io::ErrorKind::NotFound {
            let by = named_by
                .map(|h| format!(" (the data file named by {h})"))
                .unwrap_or_default();
            Error::input(path, format!("file not found{by}"))
        } else {
            Error::io(path, e)
        }
    })
}

/// Moves `reader` past `offset` bytes and `lines` lines; returns the position reached.
fn skip_prefix(reader: &mut BufReader<File>, path: &Path, offset: u64, lines: u64) -> Result<u64> {
    reader
        .seek(SeekFrom::Start(offset))
        .map_err(|e| Error::io(path, e))?;
    let mut pos = offset;
    let mut line = Vec::new();
    for n in 0..lines {
        line.clear();
        let got = reader
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::io(path, e))?;
        if got == 0 {
            return Err(Error::input(
                path,
                format!("the file ends after {n} of the {lines} lines of 'line skip'"),
            ));
        }
        pos += got as u64;
    }
    Ok(pos)
}

/// Where the samples of an uncompressed file start, after checking the file is
/// long enough (and, for raw inputs, exactly long enough).
fn plain_data_start(
    path: &Path,
    spec: &DataSpec,
    start: u64,
    size: u64,
    data_bytes: u64,
) -> Result<u64> {
    let data_start = match spec.skip {
        Skip::Bytes(n) => start.saturating_add(n),
        Skip::ToEnd => {
            if size < start.saturating_add(data_bytes) {
                return Err(Error::input(
                    path,
                    format!(
                        "truncated: expected {data_bytes} bytes of samples at the end of the file, \
                         but only {} bytes follow the header (file size {size} bytes)",
                        size.saturating_sub(start)
                    ),
                ));
            }
            size - data_bytes
        }
    };
    let expected_end = data_start.saturating_add(data_bytes);
    if size < expected_end {
        return Err(Error::input(
            path,
            format!(
                "truncated: expected {data_bytes} bytes of samples starting at byte {data_start} \
                 ({expected_end} bytes in all), but the file holds only {size} bytes"
            ),
        ));
    }
    if spec.exact_size && size != expected_end {
        return Err(Error::input(
            path,
            format!(
                "the file holds {size} bytes, but the dims and dtype call for {expected_end} bytes \
                 ({data_start} header bytes + {data_bytes} bytes of samples): check --dims, --dtype \
                 and --header-bytes"
            ),
        ));
    }
    Ok(data_start)
}

/// Checks the caller's buffer and the slice counter shared by both sources
/// (and by the Zarr reader).
pub(crate) fn check_request(info: &VolumeInfo, z: usize, out: &[f32]) -> Result<()> {
    let nz = info.grid.dims[2];
    if z >= nz {
        return Err(Error::Other(format!(
            "{}: internal: slice {z} requested from a volume of {nz} slices",
            info.path
        )));
    }
    let want = info.grid.slice_len() * info.components;
    if out.len() != want {
        return Err(Error::Other(format!(
            "{}: internal: slice buffer of {} values where {want} are needed",
            info.path,
            out.len()
        )));
    }
    Ok(())
}

/// An uncompressed file, memory-mapped window by window and decoded in place.
pub struct MappedSource {
    info: VolumeInfo,
    file: File,
    path: PathBuf,
    data_start: u64,
    slice_bytes: usize,
    slices_per_window: usize,
    /// The mapped window: z of its first slice, and the mapping.
    window: Option<(usize, Mmap)>,
    z: usize,
}

impl MappedSource {
    /// A source over `file`, whose samples for `info` start at byte `data_start`;
    /// at most `window_bytes` (but at least one slice) are mapped at a time.
    /// The caller has checked that the file holds all the samples.
    pub fn new(
        info: VolumeInfo,
        file: File,
        path: &Path,
        data_start: u64,
        window_bytes: usize,
    ) -> Result<Self> {
        let slice_bytes = info.grid.slice_len() * info.components * info.dtype.size();
        if slice_bytes == 0 {
            return Err(Error::input(path, "the volume has empty slices"));
        }
        Ok(MappedSource {
            info,
            file,
            path: path.to_path_buf(),
            data_start,
            slice_bytes,
            slices_per_window: (window_bytes / slice_bytes).max(1),
            window: None,
            z: 0,
        })
    }

    /// Maps the window starting at slice `z`, after unmapping the previous one.
    fn map_window(&mut self, z: usize) -> Result<()> {
        self.release(); // unmap first, so two windows are never resident at once
        let nz = self.info.grid.dims[2];
        let count = self.slices_per_window.min(nz - z);
        let offset = self.data_start + (z as u64) * (self.slice_bytes as u64);
        let len = count * self.slice_bytes;
        self.check_size(z + count - 1)?;
        // SAFETY: the file is open read-only and was just checked to extend past
        // the mapped range; memmap2 aligns the offset to a page itself. A file
        // truncated by another process while mapped is caught per slice by
        // `check_size` before its pages are touched; in the remaining race the
        // SIGBUS handler of `crate::cleanup` reports it and removes temporary files.
        let map = unsafe { MmapOptions::new().offset(offset).len(len).map(&self.file) }
            .map_err(|e| Error::io(&self.path, e))?;
        #[cfg(unix)]
        let _ = map.advise(memmap2::Advice::Sequential);
        crate::cleanup::set_mapped_input(Some(&self.path));
        self.window = Some((z, map));
        Ok(())
    }

    /// Errors unless the file still holds every byte of slices up to `last`
    /// (one `fstat`): a file that shrank while being read is a clear error
    /// instead of a SIGBUS on its mapped pages.
    fn check_size(&self, last: usize) -> Result<()> {
        let end = self.data_start + (last as u64 + 1) * (self.slice_bytes as u64);
        let size = self
            .file
            .metadata()
            .map_err(|e| Error::io(&self.path, e))?
            .len();
        if size < end {
            return Err(Error::input(
                &self.path,
                format!("the file shrank to {size} bytes while being read (slice {last} ends at byte {end})"),
            ));
        }
        Ok(())
    }

    /// Unmaps the current window.
    fn release(&mut self) {
        self.window = None;
        crate::cleanup::set_mapped_input(None);
    }

    /// Number of slices per mapped window (for tests and diagnostics).
    pub fn slices_per_window(&self) -> usize {
        self.slices_per_window
    }
}

impl SliceSource for MappedSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        check_request(&self.info, z, out)?;
        let held = matches!(&self.window, Some((first, _)) if z < first + self.slices_per_window);
        if held {
            self.check_size(z)?;
        } else {
            self.map_window(z)?;
        }
        if let Some((first, map)) = &self.window {
            let at = (z - first) * self.slice_bytes;
            decode(
                &map[at..at + self.slice_bytes],
                self.info.dtype,
                self.info.endian,
                out,
            );
        }
        self.z += 1;
        if self.z == self.info.grid.dims[2] {
            self.release(); // done: release the mapping right away
        }
        Ok(())
    }

    fn skip_slices(&mut self, n: usize, _scratch: &mut [f32]) -> Result<()> {
        let nz = self.info.grid.dims[2];
        self.z = crate::grid::skipped_to(&self.info.path, self.z, n, nz)?;
        let held =
            matches!(&self.window, Some((first, _)) if self.z < first + self.slices_per_window);
        if !held {
            self.release(); // the next slice maps its own window
        }
        Ok(())
    }
}

/// A decoded (or piped) byte stream, read one slice at a time into a reused buffer.
pub struct StreamSource {
    info: VolumeInfo,
    /// How messages name the stream (`zstd stream`, `stdin`).
    label: String,
    /// The file messages are attributed to (`-` for stdin).
    path: String,
    reader: Box<dyn Read + Send>,
    /// The reused slice buffer; its capacity is one slice.
    buf: Vec<u8>,
    slice_bytes: usize,
    z: usize,
    /// Read past the last slice to verify the stream's trailer (checksums).
    check_trailer: bool,
    /// Extra bytes after the last slice are an error (raw inputs).
    exact_size: bool,
}

impl StreamSource {
    /// Wraps `reader`, skips the spec's leading bytes, and allocates the slice buffer.
    fn start(
        info: VolumeInfo,
        path: String,
        label: String,
        reader: Box<dyn Read + Send>,
        spec: &DataSpec,
        check_trailer: bool,
    ) -> Result<Self> {
        let slice_bytes = info.grid.slice_len() * info.components * info.dtype.size();
        let mut buf = Vec::new();
        buf.try_reserve_exact(slice_bytes).map_err(|_| {
            Error::Other(format!(
                "{path}: cannot allocate a slice buffer of {slice_bytes} bytes"
            ))
        })?;
        // Not zero-filled: pages are only touched as decoded bytes arrive, so a
        // header promising huge slices over a short stream costs no memory.
        let mut src = StreamSource {
            info,
            label,
            path,
            reader,
            buf,
            slice_bytes,
            z: 0,
            check_trailer,
            exact_size: spec.exact_size,
        };
        match spec.skip {
            Skip::Bytes(n) => src.skip(n)?,
            Skip::ToEnd => {
                return Err(Error::input(
                    &src.path,
                    format!(
                        "{}: data at the end of the file (byte skip -1 / HeaderSize -1) \
                         needs an uncompressed file",
                        src.label
                    ),
                ))
            }
        }
        Ok(src)
    }

    /// Reads and discards `n` bytes before the first sample.
    fn skip(&mut self, n: u64) -> Result<()> {
        let got = io::copy(&mut (&mut self.reader).take(n), &mut io::sink())
            .map_err(|e| self.stream_error(e, "the bytes skipped before the samples"))?;
        if got < n {
            return Err(Error::input(
                &self.path,
                format!(
                    "{} ends after {got} of the {n} bytes to skip before the samples",
                    self.label
                ),
            ));
        }
        Ok(())
    }

    /// Turns a read error into crease's error: the source's own I/O failures stay
    /// I/O errors, anything the decoder reports is corrupt input.
    fn stream_error(&self, e: io::Error, place: &str) -> Error {
        if e.get_ref().is_some_and(|r| r.is::<SourceError>()) {
            let inner = e
                .into_inner()
                .and_then(|b| b.downcast::<SourceError>().ok())
                .map(|s| s.0)
                .unwrap_or_else(|| io::Error::other("read failed"));
            return Error::io(&self.path, inner);
        }
        if e.kind() == io::ErrorKind::UnexpectedEof {
            return Error::input(
                &self.path,
                format!("truncated: {} ends early, in {place}", self.label),
            );
        }
        Error::input(
            &self.path,
            format!("corrupt {}: {e} (in {place})", self.label),
        )
    }

    /// After the last slice: reads the stream to its end, so the decoder verifies
    /// its trailer (gzip CRC, zstd checksum), and for raw inputs checks that no
    /// data follow the last slice.
    fn finish(&mut self) -> Result<()> {
        if !self.check_trailer {
            return Ok(());
        }
        let got = io::copy(&mut self.reader, &mut io::sink())
            .map_err(|e| self.stream_error(e, "the end of the stream"))?;
        if got > 0 && self.exact_size {
            let d = self.info.grid.dims;
            return Err(Error::input(
                &self.path,
                format!(
                    "{} holds more data than --dims {},{},{} --dtype {} call for",
                    self.label, d[0], d[1], d[2], self.info.dtype
                ),
            ));
        }
        Ok(())
    }
}

impl SliceSource for StreamSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        check_request(&self.info, z, out)?;
        let nz = self.info.grid.dims[2];
        let place = format!("z-slice {z} of {nz}");
        self.buf.clear();
        let want = self.slice_bytes as u64;
        let got = match (&mut self.reader).take(want).read_to_end(&mut self.buf) {
            Ok(n) => n,
            Err(e) => return Err(self.stream_error(e, &place)),
        };
        if got < self.slice_bytes {
            return Err(Error::input(
                &self.path,
                format!(
                    "truncated: {} ends early, in {place} ({got} of its {want} bytes were read)",
                    self.label
                ),
            ));
        }
        decode(&self.buf, self.info.dtype, self.info.endian, out);
        self.z += 1;
        if self.z == nz {
            self.finish()?;
        }
        Ok(())
    }
}

/// An I/O error of the underlying file or pipe, as opposed to one a decoder
/// raises about its data.
#[derive(Debug)]
struct SourceError(io::Error);

impl std::fmt::Display for SourceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for SourceError {}

/// Marks the errors of the wrapped reader as [`SourceError`]s, so that errors
/// coming out of a decoder can be told apart (I/O failure vs corrupt stream).
struct Tagged<R>(R);

impl<R: Read> Read for Tagged<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.0.read(buf).map_err(tag)
    }
}

impl<R: BufRead> BufRead for Tagged<R> {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        self.0.fill_buf().map_err(tag)
    }
    fn consume(&mut self, amt: usize) {
        self.0.consume(amt)
    }
}

fn tag(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::Interrupted {
        e
    } else {
        io::Error::new(e.kind(), SourceError(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::sample::encode;
    use crate::volume::{Dtype, Endian, Grid};
    use std::io::Write;

    fn info(dims: [usize; 3], dtype: Dtype) -> VolumeInfo {
        VolumeInfo {
            path: "test".into(),
            grid: Grid::new(dims, [1.0; 3]),
            dtype,
            endian: Endian::Big,
            format: "raw".into(),
            components: 1,
        }
    }

    #[test]
    fn mapped_windows_hold_whole_slices_and_decode_every_slice() {
        let dims = [3, 2, 7];
        let values: Vec<f32> = (0..42).map(|v| v as f32).collect();
        let mut bytes = vec![9u8; 5];
        encode(&values, Dtype::U16, Endian::Big, &mut bytes);
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(&bytes).unwrap();
        let file = File::open(f.path()).unwrap();
        // 2 slices of 12 bytes fit in 25 bytes: windows of 2 slices.
        let mut src = MappedSource::new(info(dims, Dtype::U16), file, f.path(), 5, 25).unwrap();
        assert_eq!(src.slices_per_window(), 2);
        let mut out = [0f32; 6];
        for z in 0..7 {
            src.next_slice(&mut out).unwrap();
            assert_eq!(out[..], values[z * 6..z * 6 + 6]);
        }
        assert!(src.window.is_none(), "the last window is released");
        assert!(matches!(src.next_slice(&mut out), Err(Error::Other(_))));
    }

    #[test]
    fn volume_bytes_rejects_thin_and_overflowing_volumes() {
        assert_eq!(volume_bytes([2, 3, 4], 3, 2), Ok(144));
        assert!(volume_bytes([1, 3, 4], 1, 1)
            .unwrap_err()
            .contains("at least 2"));
        let big = 1usize << 40;
        assert!(volume_bytes([big, big, 2], 1, 1)
            .unwrap_err()
            .contains("overflow"));
    }

    #[test]
    fn spacing_must_be_finite_and_positive() {
        assert!(check_spacing([1.0, 0.5, 2.0]).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(check_spacing([1.0, bad, 1.0]).is_err(), "{bad}");
        }
    }

    #[test]
    fn source_errors_are_told_apart_from_decoder_errors() {
        struct Failing;
        impl Read for Failing {
            fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
                Err(io::Error::new(io::ErrorKind::PermissionDenied, "denied"))
            }
        }
        let spec = DataSpec {
            file: DataFile::Stdin,
            file_offset: 0,
            line_skip: 0,
            skip: Skip::Bytes(0),
            codec: Codec::Plain,
            exact_size: false,
            named_by: None,
        };
        let reader = Box::new(Tagged(Failing));
        let mut src = StreamSource::start(
            info([2, 2, 2], Dtype::U8),
            "-".into(),
            "t".into(),
            reader,
            &spec,
            false,
        )
        .unwrap();
        let mut out = [0f32; 4];
        assert!(matches!(src.next_slice(&mut out), Err(Error::Io { .. })));
    }
}
