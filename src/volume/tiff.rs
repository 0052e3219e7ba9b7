//! TIFF input: a stack of single-page slices (a directory or a glob pattern,
//! in natural order) or one multi-page file (each page one z-slice).
//!
//! In: a path as the user gave it. Out: a [`SliceSource`] that decodes one
//! slice per call with the `tiff` crate (strips or tiles; uncompressed, LZW,
//! Deflate or PackBits; predictors), into one reused byte buffer. Only one
//! file is open and one slice decoded at a time, never the stack.
//!
//! Slices are grayscale with one sample per pixel: 8/16/32-bit unsigned or
//! signed integers (`SampleFormat`) or 32/64-bit floats. The first slice fixes
//! the dims and the sample type; every later slice is checked when it is read
//! and a different size or type is an input error naming that file (and page).
//! TIFF row 0 is y = 0, column 0 is x = 0, slice (file or page) 0 is z = 0.
//!
//! Spacing, in order: `--spacing`; else the first slice's `XResolution` /
//! `YResolution` with `ResolutionUnit` inch or cm (converted to mm; z spacing
//! = x spacing); else ImageJ's calibration (`unit=` and `spacing=` in the
//! `ImageDescription`, with unit-less resolution tags); else 1. Where it came
//! from is part of [`VolumeInfo::format`], so `crease info` says it.

use super::bytes::{check_spacing, volume_bytes};
use super::files::stack_files;
use super::sample::{decode, NATIVE_ENDIAN};
use super::{Dtype, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use tiff::decoder::{ifd::Value, Decoder, DecodingSampleType, Limits};
use tiff::tags::Tag;
use tiff::{ColorType, TiffError};

/// A TIFF decoder over a buffered file.
type TiffDecoder = Decoder<BufReader<File>>;

/// True for the names a TIFF stack is made of (`.tif`, `.tiff`, any case).
pub(crate) fn is_tiff_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.ends_with(".tif") || n.ends_with(".tiff")
}

/// Size and sample type of one page: what every slice must share.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PageFormat {
    width: usize,
    height: usize,
    dtype: Dtype,
}

impl PageFormat {
    /// `40 x 40 u16` for messages.
    fn describe(&self) -> String {
        format!("{} x {} {}", self.width, self.height, self.dtype)
    }
}

/// Where the slices are.
#[derive(Clone, Debug)]
enum Layout {
    /// One single-page file per slice, in z order.
    Stack(Vec<PathBuf>),
    /// One file, one page per slice.
    Pages(PathBuf),
}

/// A TIFF stack or multi-page TIFF, read one slice at a time.
pub(crate) struct TiffSource {
    info: VolumeInfo,
    layout: Layout,
    /// The first slice's format, which every slice must have.
    first: PageFormat,
    /// For a multi-page file: the open decoder, positioned at the last page read.
    pages: Option<TiffDecoder>,
    /// The reused slice buffer (one slice of samples, host byte order).
    buf: Vec<u8>,
    z: usize,
}

/// Opens a TIFF input: a `.tif`/`.tiff` file, a directory of them, or a glob
/// pattern such as `scan/slice_*.tif`. `layout.spacing` overrides the tags.
pub(crate) fn open_tiff(path: &str, layout: &RawLayout) -> Result<Box<dyn SliceSource>> {
    let p = Path::new(path);
    let files = if p.is_file() {
        vec![p.to_path_buf()]
    } else if p.is_dir() || super::files::is_glob(path) {
        stack_files(path, ".tif/.tiff", is_tiff_name)?
    } else {
        return Err(Error::input(path, "file not found"));
    };
    let mut dec = open_decoder(&files[0], None)?;
    let first = page_format(&mut dec, &files[0], None)?;
    let compression = compression_name(&mut dec);
    let tags = tag_spacing(&mut dec);
    let (stack, count, what) = if files.len() == 1 {
        let pages = count_pages(&mut dec, &files[0])?;
        let file = files.into_iter().next().unwrap_or_default();
        (Layout::Pages(file), pages, "multi-page TIFF")
    } else {
        let n = files.len();
        (Layout::Stack(files), n, "TIFF stack")
    };
    drop(dec);
    let dims = [first.width, first.height, count];
    volume_bytes(dims, 1, first.dtype.size()).map_err(|m| Error::input(path, m))?;
    let (spacing, source) = choose_spacing(layout.spacing, tags);
    check_spacing(spacing).map_err(|m| Error::input(path, m))?;
    let unit = if matches!(stack, Layout::Pages(_)) {
        "pages"
    } else {
        "files"
    };
    let info = VolumeInfo {
        path: path.to_string(),
        grid: Grid::new(dims, spacing),
        dtype: first.dtype,
        endian: NATIVE_ENDIAN,
        format: format!("{what}, {count} {unit}, {compression}; {source}"),
        components: 1,
    };
    let buf = slice_buffer(path, first)?;
    Ok(Box::new(TiffSource {
        info,
        layout: stack,
        first,
        pages: None,
        buf,
        z: 0,
    }))
}

/// A zeroed buffer for one slice of `f`, or an error if it cannot be had.
fn slice_buffer(path: &str, f: PageFormat) -> Result<Vec<u8>> {
    let n = f.width * f.height * f.dtype.size();
    let mut buf = Vec::new();
    buf.try_reserve_exact(n).map_err(|_| {
        Error::Other(format!(
            "{path}: cannot allocate a slice buffer of {n} bytes"
        ))
    })?;
    buf.resize(n, 0);
    Ok(buf)
}

/// How messages name page `page` of `file` (no page for stack files).
fn place(file: &Path, page: Option<usize>) -> String {
    match page {
        Some(p) => format!("{} (page {})", file.display(), p + 1),
        None => file.display().to_string(),
    }
}

/// Turns a decoder error into crease's: I/O failures stay I/O errors (a file
/// that ends early is truncated input); anything about the data is bad input.
fn tiff_error(file: &Path, page: Option<usize>, e: TiffError) -> Error {
    let at = place(file, page);
    match e {
        TiffError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => Error::input(
            at,
            "truncated: the file ends before the TIFF data it promises",
        ),
        TiffError::IoError(io) => Error::io(at, io),
        other => Error::input(at, format!("cannot read this TIFF: {other}")),
    }
}

/// Opens `file` and reads its first page's directory.
fn open_decoder(file: &Path, slice_bytes: Option<usize>) -> Result<TiffDecoder> {
    let f = super::bytes::open_existing(file, None)?;
    let dec = Decoder::new(BufReader::new(f)).map_err(|e| tiff_error(file, None, e))?;
    let mut limits = Limits::default();
    if let Some(n) = slice_bytes {
        // One slice, strip or tile may be as large as the slice itself.
        limits.decoding_buffer_size = limits.decoding_buffer_size.max(n);
        limits.intermediate_buffer_size = limits.intermediate_buffer_size.max(n);
    }
    Ok(dec.with_limits(limits))
}

/// The size and sample type of the decoder's current page, or an input error
/// for pages crease cannot use (colour, palette, odd bit depths).
fn page_format(dec: &mut TiffDecoder, file: &Path, page: Option<usize>) -> Result<PageFormat> {
    let err = |e| tiff_error(file, page, e);
    let (w, h) = dec.dimensions().map_err(err)?;
    let bits = match dec.colortype().map_err(err)? {
        ColorType::Gray(b) => b,
        ColorType::Multiband {
            bit_depth,
            num_samples: 1,
        } => bit_depth,
        other => {
            return Err(Error::input(
                place(file, page),
                format!(
                    "the image is {other:?}: crease reads grayscale slices (one sample per pixel)"
                ),
            ))
        }
    };
    let layout = dec.image_buffer_layout().map_err(err)?;
    let dtype = match (bits, layout.sample_type) {
        (8, Some(DecodingSampleType::U8)) => Dtype::U8,
        (8, Some(DecodingSampleType::I8)) => Dtype::I8,
        (16, Some(DecodingSampleType::U16)) => Dtype::U16,
        (16, Some(DecodingSampleType::I16)) => Dtype::I16,
        (32, Some(DecodingSampleType::U32)) => Dtype::U32,
        (32, Some(DecodingSampleType::I32)) => Dtype::I32,
        (32, Some(DecodingSampleType::F32)) => Dtype::F32,
        (64, Some(DecodingSampleType::F64)) => Dtype::F64,
        (b, t) => {
            return Err(Error::input(
                place(file, page),
                format!(
                    "{b}-bit samples ({t:?}) are not supported: crease reads 8/16/32-bit \
                     integer and 32/64-bit float slices"
                ),
            ))
        }
    };
    let f = PageFormat {
        width: w as usize,
        height: h as usize,
        dtype,
    };
    if layout.len != f.width * f.height * dtype.size() {
        return Err(Error::input(
            place(file, page),
            format!(
                "unexpected TIFF layout: {} bytes for a {} slice",
                layout.len,
                f.describe()
            ),
        ));
    }
    Ok(f)
}

/// The first page's compression, for the format line.
fn compression_name(dec: &mut TiffDecoder) -> String {
    let c = dec
        .find_tag_unsigned::<u16>(Tag::Compression)
        .ok()
        .flatten()
        .unwrap_or(1);
    match c {
        1 => "uncompressed".into(),
        5 => "LZW".into(),
        8 | 32946 => "Deflate".into(),
        32773 => "PackBits".into(),
        n => format!("compression {n}"),
    }
}

/// Counts the pages of a file whose decoder stands at its first page.
fn count_pages(dec: &mut TiffDecoder, file: &Path) -> Result<usize> {
    let mut n = 1;
    while dec.more_images() {
        dec.next_image().map_err(|e| tiff_error(file, Some(n), e))?;
        n += 1;
    }
    Ok(n)
}

/// A spacing the TIFF tags give, with how it was found.
#[derive(Clone, Debug, PartialEq)]
struct TagSpacing {
    spacing: [f64; 3],
    source: String,
}

/// The spacing to use and the words saying where it came from.
fn choose_spacing(flag: Option<[f64; 3]>, tags: Option<TagSpacing>) -> ([f64; 3], String) {
    match (flag, tags) {
        (Some(s), _) => (s, "spacing from --spacing".into()),
        (None, Some(t)) => (t.spacing, t.source),
        (None, None) => (
            [1.0; 3],
            "spacing 1 (no resolution tags; give --spacing)".into(),
        ),
    }
}

/// A numeric tag value as f64 (rationals divided out).
fn tag_number(v: Value) -> Option<f64> {
    match v {
        Value::Rational(n, d) => (d != 0).then(|| n as f64 / d as f64),
        Value::Float(f) => Some(f as f64),
        Value::Double(f) => Some(f),
        Value::Short(n) => Some(n as f64),
        Value::Unsigned(n) => Some(n as f64),
        Value::List(mut l) if !l.is_empty() => tag_number(l.swap_remove(0)),
        _ => None,
    }
}

/// Spacing from the first page's resolution tags (or ImageJ's calibration),
/// in mm; `None` when the tags are absent, unit-less or not positive.
fn tag_spacing(dec: &mut TiffDecoder) -> Option<TagSpacing> {
    let mut number = |t: Tag| dec.find_tag(t).ok().flatten().and_then(tag_number);
    let xres = number(Tag::XResolution)?;
    let yres = number(Tag::YResolution).unwrap_or(xres);
    // TIFF 6.0: ResolutionUnit defaults to inch.
    let unit = dec
        .find_tag_unsigned::<u16>(Tag::ResolutionUnit)
        .ok()
        .flatten()
        .unwrap_or(2);
    let desc = dec.get_tag_ascii_string(Tag::ImageDescription).ok();
    let (mm_per_unit, z, source) = match unit {
        2 => (
            25.4,
            None,
            "spacing from TIFF resolution tags (inch), z = x".to_string(),
        ),
        3 => (
            10.0,
            None,
            "spacing from TIFF resolution tags (cm), z = x".to_string(),
        ),
        _ => {
            let ij = imagej_calibration(desc.as_deref()?)?;
            let z = ij.z_spacing.map(|s| s * ij.mm_per_unit);
            let zs = if z.is_some() { "spacing=" } else { "z = x" };
            let src = format!("spacing from ImageJ calibration (unit={}, {zs})", ij.unit);
            (ij.mm_per_unit, z, src)
        }
    };
    let sx = mm_per_unit / xres;
    let sy = mm_per_unit / yres;
    let spacing = [sx, sy, z.unwrap_or(sx)];
    check_spacing(spacing).ok()?;
    Some(TagSpacing { spacing, source })
}

/// ImageJ's calibration in an `ImageDescription`.
#[derive(Clone, Debug, PartialEq)]
struct ImageJ {
    unit: String,
    mm_per_unit: f64,
    z_spacing: Option<f64>,
}

/// Parses ImageJ's `key=value` description (`ImageJ=1.53t`, `unit=mm`,
/// `spacing=0.05`); `None` unless it is ImageJ's with a length unit.
fn imagej_calibration(desc: &str) -> Option<ImageJ> {
    if !desc.starts_with("ImageJ=") {
        return None;
    }
    let value = |key: &str| {
        desc.lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
            .map(str::trim)
    };
    let unit = value("unit")?;
    let mm_per_unit = match unit {
        "mm" => 1.0,
        "cm" => 10.0,
        "m" => 1000.0,
        "nm" => 1e-6,
        "inch" | "in" => 25.4,
        "um" | "micron" | "microns" | "µm" | "\\u00B5m" => 1e-3,
        _ => return None,
    };
    let z_spacing = value("spacing").and_then(|s| s.parse::<f64>().ok());
    Some(ImageJ {
        unit: unit.to_string(),
        mm_per_unit,
        z_spacing,
    })
}

impl TiffSource {
    /// The file and page of slice `z` (page `None` for stack files).
    fn slice_place(&self, z: usize) -> (PathBuf, Option<usize>) {
        match &self.layout {
            Layout::Stack(files) => (files[z].clone(), None),
            Layout::Pages(file) => (file.clone(), Some(z)),
        }
    }

    /// Positions a decoder at slice `z`: opens the stack file (which must have
    /// one page), or steps the multi-page decoder to its next page.
    fn decoder_at(&mut self, z: usize) -> Result<&mut TiffDecoder> {
        let (file, page) = self.slice_place(z);
        let bytes = self.buf.len();
        if page.is_none() || z == 0 {
            let dec = open_decoder(&file, Some(bytes))?;
            if page.is_none() && dec.more_images() {
                return Err(Error::input(
                    &file,
                    "the file has more than one page: a stack of files needs single-page \
                     slices (give a multi-page TIFF on its own)",
                ));
            }
            self.pages = Some(dec);
        } else if let Some(dec) = self.pages.as_mut() {
            if !dec.more_images() {
                return Err(Error::input(
                    place(&file, page),
                    "the file has fewer pages than when it was opened",
                ));
            }
            dec.next_image().map_err(|e| tiff_error(&file, page, e))?;
        }
        self.pages
            .as_mut()
            .ok_or_else(|| Error::Other(format!("{}: internal: no decoder", file.display())))
    }

    /// Decodes slice `z` into the reused buffer, after checking its format.
    fn read_slice(&mut self, z: usize) -> Result<()> {
        let (file, page) = self.slice_place(z);
        let first = self.first;
        let first_place = {
            let (f0, p0) = self.slice_place(0);
            place(&f0, p0.map(|_| 0))
        };
        let mut buf = std::mem::take(&mut self.buf);
        let dec = self.decoder_at(z)?;
        let result = (|| {
            let f = page_format(dec, &file, page)?;
            if f != first {
                return Err(Error::input(
                    place(&file, page),
                    format!(
                        "the slice at z = {z} is {}, but the first slice ({first_place}) is \
                         {}: every slice of a stack must have the same size and sample type",
                        f.describe(),
                        first.describe()
                    ),
                ));
            }
            dec.read_image_bytes(&mut buf)
                .map_err(|e| tiff_error(&file, page, e))
        })();
        self.buf = buf;
        if matches!(self.layout, Layout::Stack(_)) {
            self.pages = None; // close the slice's file right away
        }
        result
    }
}

impl SliceSource for TiffSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        let nz = self.info.grid.dims[2];
        if z >= nz || out.len() != self.info.grid.slice_len() {
            return Err(Error::Other(format!(
                "{}: internal: slice {z} of {nz} requested with a buffer of {} values",
                self.info.path,
                out.len()
            )));
        }
        self.read_slice(z)?;
        decode(&self.buf, self.info.dtype, NATIVE_ENDIAN, out);
        self.z += 1;
        if self.z == nz {
            self.pages = None;
        }
        Ok(())
    }

    /// A stack of files seeks (each slice opens its own file); the pages of
    /// a multi-page file are read in turn.
    fn skip_slices(&mut self, n: usize, scratch: &mut [f32]) -> Result<()> {
        if !matches!(self.layout, Layout::Stack(_)) {
            return crate::grid::read_and_drop(self, n, scratch);
        }
        self.z = crate::grid::skipped_to(&self.info.path, self.z, n, self.info.grid.dims[2])?;
        Ok(())
    }
}

/// One single-page TIFF slice file read on its own, for `extract --follow`
/// (which meets the files one by one): its size and sample type fix every
/// later file's ([`read_slice_file`]).
#[derive(Clone, Debug)]
pub(crate) struct SliceFile {
    first: PageFormat,
    /// Width × height.
    pub size: [usize; 2],
    /// Sample type.
    pub dtype: Dtype,
    /// Spacing (`--spacing`, the tags, or 1) and where it came from.
    pub spacing: ([f64; 3], String),
    /// The compression, for the format line.
    pub compression: String,
}

/// Reads the format of the slice file `file` (`layout.spacing` overrides
/// its tags), as the first slice of a followed stack.
pub(crate) fn slice_file(file: &Path, layout: &RawLayout) -> Result<SliceFile> {
    let mut dec = open_decoder(file, None)?;
    let first = page_format(&mut dec, file, None)?;
    let compression = compression_name(&mut dec);
    let tags = tag_spacing(&mut dec);
    Ok(SliceFile {
        first,
        size: [first.width, first.height],
        dtype: first.dtype,
        spacing: choose_spacing(layout.spacing, tags),
        compression,
    })
}

/// Decodes the single-page slice file `file` into `out`, which must have the
/// first slice's size and sample type (`buf` is reused between calls).
pub(crate) fn read_slice_file(
    file: &Path,
    first: &SliceFile,
    buf: &mut Vec<u8>,
    out: &mut [f32],
) -> Result<()> {
    let n = first.first.width * first.first.height * first.first.dtype.size();
    buf.resize(n, 0);
    let mut dec = open_decoder(file, Some(n))?;
    let f = page_format(&mut dec, file, None)?;
    if f != first.first {
        return Err(Error::input(
            file,
            format!(
                "the slice is {}, but the first slice is {}: every slice of a stack must have \
                 the same size and sample type",
                f.describe(),
                first.first.describe()
            ),
        ));
    }
    dec.read_image_bytes(buf)
        .map_err(|e| tiff_error(file, None, e))?;
    decode(buf, f.dtype, NATIVE_ENDIAN, out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imagej_descriptions_give_unit_and_z_spacing() {
        let d = "ImageJ=1.53t\nimages=40\nslices=40\nunit=micron\nspacing=50.0\nloop=false\n";
        let ij = imagej_calibration(d).unwrap();
        assert_eq!(ij.mm_per_unit, 1e-3);
        assert_eq!(ij.z_spacing, Some(50.0));
        assert!(imagej_calibration("ImageJ=1.5\nunit=pixel\n").is_none());
        assert!(imagej_calibration("made by something else").is_none());
    }

    #[test]
    fn the_flag_wins_over_the_tags() {
        let tags = TagSpacing {
            spacing: [0.1; 3],
            source: "t".into(),
        };
        let (s, src) = choose_spacing(Some([2.0; 3]), Some(tags.clone()));
        assert_eq!((s, src.as_str()), ([2.0; 3], "spacing from --spacing"));
        assert_eq!(choose_spacing(None, Some(tags)).0, [0.1; 3]);
        assert_eq!(choose_spacing(None, None).0, [1.0; 3]);
    }
}
