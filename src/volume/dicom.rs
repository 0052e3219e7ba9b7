//! DICOM input: a folder (or glob, or one file) of single-frame DICOM images
//! holding a series, read one file per z-slice.
//!
//! In: a path as the user gave it and [`RawLayout::series`] (`--series UID`).
//! Out: a [`SliceSource`] whose slices are the series' images in order along
//! the slice normal, values in the modality's units (Hounsfield units for CT:
//! Rescale Slope and Intercept applied).
//!
//! * **Which files.** A directory gives its visible files, a glob the files
//!   it matches (natural order, as for TIFF stacks; not recursive). Files
//!   without the DICOM Part 10 marker (`DICM` after the 128-byte preamble) are
//!   skipped and counted, so a `README.txt` or `Thumbs.db` beside the slices
//!   does no harm; DICOM files that are not images (no Rows/Columns: a
//!   DICOMDIR, a structured report) are skipped and counted too. A DICOM file
//!   that cannot be parsed is an error naming it. One file given alone stands
//!   for its series in its folder (as a viewer opens it).
//! * **Which series.** The files are grouped by Series Instance UID. One
//!   series is used as it is; several need `--series UID`, and the error
//!   lists them ([`list_series`] gives the same list to `crease info`).
//! * **Order and spacing.** The slice normal is the cross product of the row
//!   and column direction cosines of Image Orientation (Patient); slices are
//!   sorted by Image Position (Patient) projected on it. x is the column index
//!   (along the row direction), spacing Pixel Spacing\[1\] (column spacing); y
//!   the row index, spacing Pixel Spacing\[0\] (row spacing); z spacing the
//!   median gap between slice positions. Gaps that differ from it by more than
//!   [`GAP_TOLERANCE`] (a missing slice, two stacks in one series) and two
//!   slices at one position are errors naming the files; so are slices whose
//!   positions drift sideways (gantry tilt: the grid would be sheared). Without
//!   positions the slices are ordered by Instance Number and z spacing is
//!   Spacing Between Slices, else Slice Thickness, else 1 (said in the format).
//! * **Frame.** Grid axes are the image axes; the origin is the first slice's
//!   Image Position projected on them. For axial slices with the identity
//!   orientation that is the patient (LPS) frame, in mm; otherwise it is the
//!   patient frame rotated onto the image axes.
//! * **Values.** Stored values (Bits Stored, Pixel Representation, High Bit)
//!   times Rescale Slope plus Rescale Intercept, per file. The reported dtype
//!   is the smallest integer type that holds every possible rescaled value
//!   exactly when slopes and intercepts are integers (12-bit CT with intercept
//!   −1024 gives `i16`, 16-bit unsigned with intercept −1024 `i32`), else `f32`.
//! * **Streaming.** Opening reads each file's header only, stopping before
//!   Pixel Data; a slice's pixels are read and decoded (uncompressed, RLE,
//!   JPEG baseline/extended/lossless, deflate, as the dicom-rs crates decode
//!   them) when that slice is requested, one file at a time.
//!
//! Monochrome single-frame images only: colour, multi-frame (Enhanced CT)
//! and floating-point pixel data are refused with a message saying so.

use super::bytes::{check_spacing, volume_bytes};
use super::files::stack_files;
use super::{Dtype, Endian, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use dicom_dictionary_std::tags;
use dicom_encoding::transfer_syntax::TransferSyntaxIndex;
use dicom_object::{DefaultDicomObject, OpenFileOptions, Tag};
use dicom_pixeldata::PixelDecoder;
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest relative difference between a slice gap and the median gap that is
/// still an even spacing (DICOM positions are decimal strings of at most 16
/// characters, so real series scatter far less than this).
pub const GAP_TOLERANCE: f64 = 0.01;

/// Largest sideways drift of the slice positions (in-plane, between the first
/// and the last slice) that still counts as a stack, in pixels.
const DRIFT_TOLERANCE_PX: f64 = 0.1;

/// True if the file starts with a DICOM Part 10 preamble (`DICM` at byte 128).
pub(crate) fn has_dicom_magic(path: &Path) -> bool {
    let Ok(file) = std::fs::File::open(path) else {
        return false;
    };
    let mut head = Vec::with_capacity(132);
    if file.take(132).read_to_end(&mut head).is_err() || head.len() < 132 {
        return false;
    }
    &head[128..132] == b"DICM"
}

/// True if `path` is a DICOM input: a `.dcm` file or a file with the DICOM
/// marker, or a directory or glob whose files hold no TIFF name and at least
/// one DICOM file (a TIFF stack keeps its meaning).
pub(crate) fn is_dicom_input(path: &str) -> bool {
    let p = Path::new(path);
    if p.is_file() {
        let lower = path.to_ascii_lowercase();
        return lower.ends_with(".dcm") || lower.ends_with(".dicom") || has_dicom_magic(p);
    }
    if !(p.is_dir() || super::files::is_glob(path)) {
        return false;
    }
    let Ok(files) = stack_files(path, "DICOM", |_| true) else {
        return false;
    };
    !files
        .iter()
        .any(|f| super::tiff::is_tiff_name(&f.to_string_lossy()))
        && files.iter().any(|f| has_dicom_magic(f))
}

/// One series found in a DICOM folder, for listings.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesSummary {
    /// Series Instance UID (what `--series` takes).
    pub uid: String,
    /// Series Number, if the files give one.
    pub number: Option<i64>,
    /// Modality (`CT`, ...), empty if absent.
    pub modality: String,
    /// Series Description, empty if absent.
    pub description: String,
    /// Image files of the series.
    pub files: usize,
    /// Columns × Rows of the first image.
    pub size: [usize; 2],
}

impl SeriesSummary {
    /// One line for listings: UID, number, modality, description, files, size.
    pub fn describe(&self) -> String {
        let mut s = self.uid.clone();
        if let Some(n) = self.number {
            s += &format!("  #{n}");
        }
        if !self.modality.is_empty() {
            s += &format!("  {}", self.modality);
        }
        if !self.description.is_empty() {
            s += &format!("  '{}'", self.description);
        }
        s + &format!(
            "  {} files of {} x {}",
            self.files, self.size[0], self.size[1]
        )
    }
}

/// What one file's header says (everything before Pixel Data).
#[derive(Clone, Debug)]
struct SliceHeader {
    path: PathBuf,
    series_uid: String,
    series_number: Option<i64>,
    modality: String,
    description: String,
    rows: usize,
    cols: usize,
    bits_allocated: u16,
    bits_stored: u16,
    high_bit: u16,
    signed: bool,
    samples_per_pixel: u16,
    photometric: String,
    frames: u32,
    float_pixels: bool,
    position: Option<[f64; 3]>,
    orientation: Option<[f64; 6]>,
    pixel_spacing: Option<[f64; 2]>,
    slice_thickness: Option<f64>,
    spacing_between: Option<f64>,
    slope: f64,
    intercept: f64,
    instance: Option<i64>,
    transfer_syntax: String,
}

/// The image files of a DICOM input, grouped by series.
struct Scan {
    /// Series UID → its files' headers, in file order.
    series: BTreeMap<String, Vec<SliceHeader>>,
    /// Files without the DICOM marker.
    non_dicom: usize,
    /// DICOM files that are not images.
    non_image: usize,
    /// The series of the single file the user named, if it was one file.
    named_file_series: Option<String>,
}

impl Scan {
    /// The series, ordered by Series Number, then UID.
    fn summaries(&self) -> Vec<SeriesSummary> {
        let mut v: Vec<SeriesSummary> = self
            .series
            .iter()
            .map(|(uid, h)| SeriesSummary {
                uid: uid.clone(),
                number: h[0].series_number,
                modality: h[0].modality.clone(),
                description: h[0].description.clone(),
                files: h.len(),
                size: [h[0].cols, h[0].rows],
            })
            .collect();
        v.sort_by(|a, b| {
            (a.number.is_none(), a.number, &a.uid).cmp(&(b.number.is_none(), b.number, &b.uid))
        });
        v
    }
}

/// Lists the series of a DICOM input (a folder, glob or one file), reading
/// headers only.
pub fn list_series(path: &str) -> Result<Vec<SeriesSummary>> {
    Ok(scan(path)?.summaries())
}

/// The files a DICOM input names, and the one file if it was a file.
fn input_files(path: &str) -> Result<(Vec<PathBuf>, Option<PathBuf>)> {
    let p = Path::new(path);
    if p.is_file() {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let files = stack_files(&dir.to_string_lossy(), "DICOM", |_| true)?;
        return Ok((files, Some(p.to_path_buf())));
    }
    if !(p.is_dir() || super::files::is_glob(path)) {
        return Err(Error::input(path, "file not found"));
    }
    Ok((stack_files(path, "DICOM", |_| true)?, None))
}

/// Reads every file's header and groups the images by series.
fn scan(path: &str) -> Result<Scan> {
    let (files, named) = input_files(path)?;
    let mut out = Scan {
        series: BTreeMap::new(),
        non_dicom: 0,
        non_image: 0,
        named_file_series: None,
    };
    for f in &files {
        if !has_dicom_magic(f) {
            out.non_dicom += 1;
            continue;
        }
        let Some(h) = read_header(f)? else {
            out.non_image += 1;
            continue;
        };
        if named.as_deref() == Some(f.as_path()) {
            out.named_file_series = Some(h.series_uid.clone());
        }
        out.series.entry(h.series_uid.clone()).or_default().push(h);
    }
    if let Some(n) = &named {
        if out.named_file_series.is_none() {
            return Err(Error::input(
                n,
                "is not a DICOM image (no DICOM marker, or no Rows/Columns)",
            ));
        }
    }
    if out.series.is_empty() {
        return Err(Error::input(
            path,
            format!(
                "no DICOM image found ({} files without the DICOM marker, {} DICOM files that \
                 are not images)",
                out.non_dicom, out.non_image
            ),
        ));
    }
    Ok(out)
}

/// Reads one file's header up to Pixel Data; `None` if it is not an image.
fn read_header(path: &Path) -> Result<Option<SliceHeader>> {
    let obj = OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| Error::input(path, format!("not a readable DICOM file: {e}")))?;
    let (Some(rows), Some(cols)) = (int(&obj, tags::ROWS), int(&obj, tags::COLUMNS)) else {
        return Ok(None);
    };
    let bits_allocated = int(&obj, tags::BITS_ALLOCATED).unwrap_or(16) as u16;
    let bits_stored = int(&obj, tags::BITS_STORED).unwrap_or(bits_allocated as i64) as u16;
    let h = SliceHeader {
        path: path.to_path_buf(),
        series_uid: text(&obj, tags::SERIES_INSTANCE_UID)
            .unwrap_or_else(|| "(no Series Instance UID)".into()),
        series_number: int(&obj, tags::SERIES_NUMBER),
        modality: text(&obj, tags::MODALITY).unwrap_or_default(),
        description: text(&obj, tags::SERIES_DESCRIPTION).unwrap_or_default(),
        rows: rows.max(0) as usize,
        cols: cols.max(0) as usize,
        bits_allocated,
        bits_stored,
        high_bit: int(&obj, tags::HIGH_BIT).unwrap_or(bits_stored as i64 - 1) as u16,
        signed: int(&obj, tags::PIXEL_REPRESENTATION) == Some(1),
        samples_per_pixel: int(&obj, tags::SAMPLES_PER_PIXEL).unwrap_or(1) as u16,
        photometric: text(&obj, tags::PHOTOMETRIC_INTERPRETATION)
            .unwrap_or_else(|| "MONOCHROME2".into()),
        frames: int(&obj, tags::NUMBER_OF_FRAMES).unwrap_or(1).max(1) as u32,
        float_pixels: obj.get(tags::FLOAT_PIXEL_DATA).is_some()
            || obj.get(tags::DOUBLE_FLOAT_PIXEL_DATA).is_some(),
        position: floats::<3>(&obj, tags::IMAGE_POSITION_PATIENT),
        orientation: floats::<6>(&obj, tags::IMAGE_ORIENTATION_PATIENT),
        pixel_spacing: floats::<2>(&obj, tags::PIXEL_SPACING)
            .or_else(|| floats::<2>(&obj, tags::IMAGER_PIXEL_SPACING)),
        slice_thickness: float(&obj, tags::SLICE_THICKNESS),
        spacing_between: float(&obj, tags::SPACING_BETWEEN_SLICES),
        slope: float(&obj, tags::RESCALE_SLOPE).unwrap_or(1.0),
        intercept: float(&obj, tags::RESCALE_INTERCEPT).unwrap_or(0.0),
        instance: int(&obj, tags::INSTANCE_NUMBER),
        transfer_syntax: obj
            .meta()
            .transfer_syntax()
            .trim_end_matches(['\0', ' '])
            .to_string(),
    };
    Ok(Some(h))
}

/// A text attribute, trimmed; `None` if absent or empty.
fn text(obj: &DefaultDicomObject, tag: Tag) -> Option<String> {
    let s = obj.get(tag)?.to_str().ok()?;
    let s = s.trim_matches(['\0', ' ']).to_string();
    (!s.is_empty()).then_some(s)
}

/// An integer attribute (US, IS, ...); `None` if absent or not a number.
fn int(obj: &DefaultDicomObject, tag: Tag) -> Option<i64> {
    obj.get(tag)?.to_int::<i64>().ok()
}

/// A finite decimal attribute (DS, FD, ...).
fn float(obj: &DefaultDicomObject, tag: Tag) -> Option<f64> {
    obj.get(tag)?.to_float64().ok().filter(|v| v.is_finite())
}

/// A multi-valued decimal attribute of exactly `N` finite values.
fn floats<const N: usize>(obj: &DefaultDicomObject, tag: Tag) -> Option<[f64; N]> {
    let v = obj.get(tag)?.to_multi_float64().ok()?;
    if v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    v.try_into().ok()
}

/// Opens a DICOM input as a stream of z-slices (see the module docs).
pub(crate) fn open_dicom(path: &str, layout: &RawLayout) -> Result<Box<dyn SliceSource>> {
    let mut scan = scan(path)?;
    let chosen = choose_series(path, &scan, layout.series.as_deref())?;
    let slices = scan.series.remove(&chosen).unwrap_or_default();
    let (non_dicom, non_image) = (scan.non_dicom, scan.non_image);
    let Series {
        slices,
        spacing,
        origin,
        spacing_from,
    } = arrange(path, slices)?;
    let first = &slices[0];
    let dims = [first.cols, first.rows, slices.len()];
    volume_bytes(dims, 1, 4).map_err(|m| Error::input(path, m))?;
    let spacing = layout.spacing.unwrap_or(spacing);
    check_spacing(spacing).map_err(|m| Error::input(path, m))?;
    let dtype = output_dtype(first.bits_stored, first.signed, &slices);
    let mut format = format!(
        "DICOM series {}{}, {} files, {}; spacing from {}",
        chosen,
        match (first.modality.as_str(), first.description.as_str()) {
            ("", "") => String::new(),
            (m, "") => format!(" ({m})"),
            ("", d) => format!(" ('{d}')"),
            (m, d) => format!(" ({m}, '{d}')"),
        },
        slices.len(),
        ts_name(&first.transfer_syntax),
        if layout.spacing.is_some() {
            "--spacing".to_string()
        } else {
            spacing_from
        }
    );
    let rescales = distinct_rescales(&slices);
    if rescales.len() > 1 {
        format += &format!("; {} different rescales (per file)", rescales.len());
    } else if rescales[0] != (1.0, 0.0) {
        let (s, b) = rescales[0];
        format += &format!("; rescale slope {s}, intercept {b}");
    }
    if non_dicom + non_image > 0 {
        format += &format!("; skipped {non_dicom} non-DICOM and {non_image} non-image DICOM files");
    }
    finish(path, dims, spacing, origin, dtype, format, slices)
}

/// Builds the source once everything is known.
fn finish(
    path: &str,
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    dtype: Dtype,
    format: String,
    slices: Vec<SliceHeader>,
) -> Result<Box<dyn SliceSource>> {
    let mut grid = Grid::new(dims, spacing);
    grid.origin = origin;
    let info = VolumeInfo {
        path: path.to_string(),
        grid,
        dtype,
        endian: Endian::Little,
        format,
        components: 1,
    };
    Ok(Box::new(DicomSource { info, slices, z: 0 }))
}

/// The series to read: `--series`, the named file's, or the only one.
fn choose_series(path: &str, scan: &Scan, wanted: Option<&str>) -> Result<String> {
    let list = || {
        scan.summaries()
            .iter()
            .map(|s| format!("\n  {}", s.describe()))
            .collect::<String>()
    };
    if let Some(uid) = wanted {
        if scan.series.contains_key(uid) {
            return Ok(uid.to_string());
        }
        return Err(Error::input(
            path,
            format!("holds no series {uid}; its series are:{}", list()),
        ));
    }
    if let Some(uid) = &scan.named_file_series {
        return Ok(uid.clone());
    }
    if scan.series.len() == 1 {
        return Ok(scan.series.keys().next().cloned().unwrap_or_default());
    }
    Err(Error::input(
        path,
        format!(
            "holds {} DICOM series; choose one with --series UID:{}",
            scan.series.len(),
            list()
        ),
    ))
}

/// A series in slice order with its grid.
struct Series {
    slices: Vec<SliceHeader>,
    spacing: [f64; 3],
    origin: [f64; 3],
    spacing_from: String,
}

/// Checks that the slices form one regular stack and orders them.
fn arrange(path: &str, mut slices: Vec<SliceHeader>) -> Result<Series> {
    let first = slices[0].clone();
    check_image(&first)?;
    for s in &slices[1..] {
        check_image(s)?;
        let same = s.rows == first.rows
            && s.cols == first.cols
            && s.bits_allocated == first.bits_allocated
            && s.bits_stored == first.bits_stored
            && s.signed == first.signed;
        if !same {
            return Err(Error::input(
                &s.path,
                format!(
                    "is {} x {} with {} bits ({} stored, {}), but {} of the same series is {} x {} \
                     with {} bits ({} stored, {}): a series must hold one image format",
                    s.cols,
                    s.rows,
                    s.bits_allocated,
                    s.bits_stored,
                    signedness(s.signed),
                    first.path.display(),
                    first.cols,
                    first.rows,
                    first.bits_allocated,
                    first.bits_stored,
                    signedness(first.signed)
                ),
            ));
        }
        if !close_all(&s.orientation, &first.orientation, 1e-4) {
            return Err(Error::input(
                &s.path,
                format!(
                    "Image Orientation (Patient) {:?} differs from {:?} of {}: the series is not \
                     one stack",
                    s.orientation,
                    first.orientation,
                    first.path.display()
                ),
            ));
        }
        if !close_all(&s.pixel_spacing, &first.pixel_spacing, 1e-4) {
            return Err(Error::input(
                &s.path,
                format!(
                    "Pixel Spacing {:?} differs from {:?} of {}",
                    s.pixel_spacing,
                    first.pixel_spacing,
                    first.path.display()
                ),
            ));
        }
    }
    let (row_spacing, col_spacing) = match first.pixel_spacing {
        Some([r, c]) => (r, c),
        None => (1.0, 1.0),
    };
    let o = first.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let row = unit([o[0], o[1], o[2]]);
    let col = unit([o[3], o[4], o[5]]);
    let normal = unit(cross(row, col));
    if normal.iter().all(|v| *v == 0.0) || dot(row, col).abs() > 1e-3 {
        return Err(Error::input(
            &first.path,
            format!("Image Orientation (Patient) {o:?} is not two orthogonal directions"),
        ));
    }
    let with_positions = slices.iter().filter(|s| s.position.is_some()).count();
    let xy = if first.pixel_spacing.is_some() {
        "Pixel Spacing"
    } else {
        "nothing (no Pixel Spacing: x, y spacing 1)"
    };
    if with_positions == 0 {
        // No positions: Instance Number order, spacing from the header.
        slices.sort_by_key(|s| s.instance);
        let (sz, z_from) = match (first.spacing_between, first.slice_thickness) {
            (Some(d), _) if d > 0.0 => (d, "Spacing Between Slices"),
            (_, Some(t)) if t > 0.0 => (t, "Slice Thickness"),
            _ => (1.0, "nothing (z spacing 1)"),
        };
        return Ok(Series {
            slices,
            spacing: [col_spacing, row_spacing, sz],
            origin: [0.0; 3],
            spacing_from: format!(
                "{xy} and {z_from} (no Image Position: slices in Instance Number order)"
            ),
        });
    }
    if with_positions < slices.len() {
        let missing = slices.iter().find(|s| s.position.is_none());
        return Err(Error::input(
            missing.map(|s| s.path.as_path()).unwrap_or(Path::new(path)),
            "has no Image Position (Patient), but other files of the series have one",
        ));
    }
    let pos = |s: &SliceHeader| s.position.unwrap_or_default();
    let depth = |s: &SliceHeader| dot(pos(s), normal);
    slices.sort_by(|a, b| depth(a).total_cmp(&depth(b)));
    if slices.len() < 2 {
        return Err(Error::input(
            path,
            "the series has one image: crease needs at least 2 slices",
        ));
    }
    let gaps: Vec<f64> = slices
        .windows(2)
        .map(|w| depth(&w[1]) - depth(&w[0]))
        .collect();
    let mut sorted = gaps.clone();
    sorted.sort_by(f64::total_cmp);
    // The median gap is the series' spacing; with two gaps (three slices)
    // the smaller, so that one missing slice reads as missing.
    let median = if sorted.len() == 2 {
        sorted[0]
    } else {
        sorted[sorted.len() / 2]
    };
    for (k, &g) in gaps.iter().enumerate() {
        let (a, b) = (&slices[k], &slices[k + 1]);
        if g <= median * GAP_TOLERANCE || g <= 1e-6 {
            return Err(Error::input(
                path,
                format!(
                    "{} and {} lie at the same slice position {:.4} (two acquisitions or \
                     echoes in one series?)",
                    a.path.display(),
                    b.path.display(),
                    depth(a)
                ),
            ));
        }
        if (g - median).abs() > GAP_TOLERANCE * median {
            return Err(Error::input(
                path,
                format!(
                    "uneven slice gaps: {:.4} between {} (position {:.4}) and {} (position \
                     {:.4}), but {:.4} elsewhere ({}); crease needs evenly spaced slices",
                    g,
                    a.path.display(),
                    depth(a),
                    b.path.display(),
                    depth(b),
                    median,
                    if g > median * 1.5 {
                        format!("{} slice(s) missing?", (g / median).round() as i64 - 1)
                    } else {
                        "a mixed stack?".to_string()
                    }
                ),
            ));
        }
    }
    let p0 = pos(&slices[0]);
    let last = &slices[slices.len() - 1];
    let d = sub(pos(last), p0);
    let drift = [dot(d, row) / col_spacing, dot(d, col) / row_spacing];
    if drift.iter().any(|v| v.abs() > DRIFT_TOLERANCE_PX) {
        return Err(Error::input(
            path,
            format!(
                "the slice positions drift sideways by {:.2} x {:.2} pixels from {} to {} \
                 (gantry tilt or a sheared stack): crease needs slices stacked along their normal",
                drift[0],
                drift[1],
                slices[0].path.display(),
                last.path.display()
            ),
        ));
    }
    let spacing_from = format!("{xy} and slice positions");
    Ok(Series {
        slices,
        spacing: [col_spacing, row_spacing, median],
        origin: [dot(p0, row), dot(p0, col), dot(p0, normal)],
        spacing_from,
    })
}

/// Refuses images crease cannot read, naming the file and the reason.
fn check_image(s: &SliceHeader) -> Result<()> {
    let refuse = |m: String| Err(Error::input(&s.path, m));
    if s.float_pixels {
        return refuse("holds floating-point pixel data, which crease does not read".into());
    }
    if s.samples_per_pixel != 1 || !s.photometric.starts_with("MONOCHROME") {
        return refuse(format!(
            "is a {} image with {} samples per pixel: crease reads monochrome (grayscale) images",
            s.photometric, s.samples_per_pixel
        ));
    }
    if s.frames > 1 {
        return refuse(format!(
            "is a multi-frame image ({} frames, e.g. Enhanced CT): crease reads series of \
             single-frame images",
            s.frames
        ));
    }
    if !matches!(s.bits_allocated, 8 | 16 | 32)
        || s.bits_stored == 0
        || s.bits_stored > s.bits_allocated
        || s.high_bit + 1 < s.bits_stored
        || s.high_bit >= s.bits_allocated
    {
        return refuse(format!(
            "has Bits Allocated {}, Bits Stored {}, High Bit {}: crease reads 8, 16 or 32 bits \
             allocated with the stored bits inside them",
            s.bits_allocated, s.bits_stored, s.high_bit
        ));
    }
    if s.rows == 0 || s.cols == 0 {
        return refuse(format!("has {} rows and {} columns", s.rows, s.cols));
    }
    match TransferSyntaxRegistry.get(&s.transfer_syntax) {
        Some(ts) if ts.can_decode_all() => Ok(()),
        Some(ts) => refuse(format!(
            "uses the transfer syntax {} ({}), which this build of crease cannot decode \
             (it reads uncompressed, deflate, RLE and JPEG baseline/extended/lossless)",
            ts.name(),
            ts.uid()
        )),
        None => refuse(format!(
            "uses the unknown transfer syntax {}",
            s.transfer_syntax
        )),
    }
}

/// `signed` or `unsigned`.
fn signedness(signed: bool) -> &'static str {
    if signed {
        "signed"
    } else {
        "unsigned"
    }
}

/// The transfer syntax's name, or its UID when unknown.
fn ts_name(uid: &str) -> String {
    TransferSyntaxRegistry
        .get(uid)
        .map(|ts| ts.name().to_string())
        .unwrap_or_else(|| uid.to_string())
}

/// True if both are absent, or both present and equal within `tol` each.
fn close_all<const N: usize>(a: &Option<[f64; N]>, b: &Option<[f64; N]>, tol: f64) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => a
            .iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs()))),
        _ => false,
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 && n.is_finite() {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [0.0; 3]
    }
}

/// The distinct (slope, intercept) pairs of the slices, in first-seen order.
fn distinct_rescales(slices: &[SliceHeader]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = Vec::new();
    for s in slices {
        if !v.contains(&(s.slope, s.intercept)) {
            v.push((s.slope, s.intercept));
        }
    }
    v
}

/// The range of stored values `bits` wide.
fn stored_range(bits: u16, signed: bool) -> (f64, f64) {
    let full = 2f64.powi(bits as i32);
    if signed {
        (-full / 2.0, full / 2.0 - 1.0)
    } else {
        (0.0, full - 1.0)
    }
}

/// The smallest integer dtype holding every rescaled value of every slice
/// exactly, or `f32` when a slope or intercept is not an integer.
fn output_dtype(bits_stored: u16, signed: bool, slices: &[SliceHeader]) -> Dtype {
    let (lo, hi) = stored_range(bits_stored, signed);
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for (s, b) in distinct_rescales(slices) {
        if s.fract() != 0.0 || b.fract() != 0.0 {
            return Dtype::F32;
        }
        for v in [s * lo + b, s * hi + b] {
            min = min.min(v);
            max = max.max(v);
        }
    }
    [
        Dtype::U8,
        Dtype::I8,
        Dtype::U16,
        Dtype::I16,
        Dtype::U32,
        Dtype::I32,
    ]
    .into_iter()
    .find(|d| {
        let (a, b) = d.value_range();
        a <= min && max <= b
    })
    .unwrap_or(Dtype::F32)
}

/// A DICOM series, one file read and decoded per slice.
pub(crate) struct DicomSource {
    info: VolumeInfo,
    slices: Vec<SliceHeader>,
    z: usize,
}

impl SliceSource for DicomSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        let want = self.info.grid.slice_len();
        if z >= self.slices.len() || out.len() != want {
            return Err(Error::Other(format!(
                "{}: internal: slice {z} of {} requested with a buffer of {} values",
                self.info.path,
                self.slices.len(),
                out.len()
            )));
        }
        read_slice(&self.slices[z], out)?;
        self.z += 1;
        Ok(())
    }

    fn skip_slices(&mut self, n: usize, _scratch: &mut [f32]) -> Result<()> {
        self.z = crate::grid::skipped_to(&self.info.path, self.z, n, self.slices.len())?;
        Ok(())
    }
}

/// Reads and decodes one file's pixels into `out`, rescaled.
fn read_slice(h: &SliceHeader, out: &mut [f32]) -> Result<()> {
    let path = &h.path;
    let obj = OpenFileOptions::new()
        .open_file(path)
        .map_err(|e| Error::input(path, format!("cannot read the DICOM file: {e}")))?;
    let px = obj
        .decode_pixel_data()
        .map_err(|e| Error::input(path, format!("cannot decode the pixel data: {e}")))?;
    if px.rows() as usize != h.rows
        || px.columns() as usize != h.cols
        || px.bits_allocated() != h.bits_allocated
    {
        return Err(Error::input(
            path,
            format!(
                "the pixel data decodes to {} x {} with {} bits, but the header says {} x {} \
                 with {} bits",
                px.columns(),
                px.rows(),
                px.bits_allocated(),
                h.cols,
                h.rows,
                h.bits_allocated
            ),
        ));
    }
    let bytes = (h.bits_allocated / 8) as usize;
    let data = px.data();
    if data.len() < out.len() * bytes {
        return Err(Error::input(
            path,
            format!(
                "truncated pixel data: {} bytes for {} samples of {} bytes",
                data.len(),
                out.len(),
                bytes
            ),
        ));
    }
    rescale_into(data, h, out);
    Ok(())
}

/// Stored values (masked to Bits Stored below High Bit, sign-extended when
/// signed) times the slope plus the intercept, as `f32`.
fn rescale_into(data: &[u8], h: &SliceHeader, out: &mut [f32]) {
    let shift = (h.high_bit + 1 - h.bits_stored) as u32;
    let bits = h.bits_stored as u32;
    let mask: u64 = (1u64 << bits) - 1;
    let sign: u64 = 1u64 << (bits - 1);
    let (slope, intercept) = (h.slope, h.intercept);
    let value = |raw: u64| -> f32 {
        let v = (raw >> shift) & mask;
        let stored = if h.signed && v & sign != 0 {
            v as i64 - (1i64 << bits)
        } else {
            v as i64
        };
        (stored as f64 * slope + intercept) as f32
    };
    match h.bits_allocated {
        8 => {
            for (o, &b) in out.iter_mut().zip(data) {
                *o = value(b as u64);
            }
        }
        16 => {
            for (o, c) in out.iter_mut().zip(data.chunks_exact(2)) {
                *o = value(u16::from_le_bytes([c[0], c[1]]) as u64);
            }
        }
        _ => {
            for (o, c) in out.iter_mut().zip(data.chunks_exact(4)) {
                *o = value(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64);
            }
        }
    }
}

/// A DICOM series met file by file, in file order, for `extract --follow`:
/// the first two files fix the image format and the slice gap, and every
/// later file must continue the stack (same format and orientation, the
/// next position along the normal).
pub(crate) struct DicomFollower {
    first: SliceHeader,
    normal: [f64; 3],
    /// Depth along the normal of the first slice, and the gap.
    depth0: f64,
    gap: f64,
}

impl DicomFollower {
    /// Reads the headers of the first two slice files; returns the follower
    /// and the volume's info for `nz` slices.
    pub fn new(
        path: &str,
        files: [&Path; 2],
        nz: usize,
        layout: &RawLayout,
    ) -> Result<(DicomFollower, VolumeInfo)> {
        let header = |f: &Path| {
            read_header(f)?.ok_or_else(|| Error::input(f, "is a DICOM file but not an image"))
        };
        let (a, b) = (header(files[0])?, header(files[1])?);
        check_image(&a)?;
        let o = a.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let (row, col) = (unit([o[0], o[1], o[2]]), unit([o[3], o[4], o[5]]));
        let normal = unit(cross(row, col));
        let (Some(p0), Some(p1)) = (a.position, b.position) else {
            return Err(Error::input(
                files[0],
                "--follow needs Image Position (Patient) in every file (it orders the slices)",
            ));
        };
        let (depth0, gap) = (dot(p0, normal), dot(sub(p1, p0), normal));
        if gap <= 0.0 {
            return Err(Error::input(
                path,
                format!(
                    "--follow reads the files in name order, and {} lies {} along the slice \
                     normal from {}: the files must be named in ascending slice position (read \
                     the finished folder without --follow)",
                    files[1].display(),
                    if gap == 0.0 {
                        "at the same position"
                    } else {
                        "backwards"
                    },
                    files[0].display()
                ),
            ));
        }
        let (rs, cs) = match a.pixel_spacing {
            Some([r, c]) => (r, c),
            None => (1.0, 1.0),
        };
        let spacing = layout.spacing.unwrap_or([cs, rs, gap]);
        check_spacing(spacing).map_err(|m| Error::input(path, m))?;
        let dims = [a.cols, a.rows, nz];
        volume_bytes(dims, 1, 4).map_err(|m| Error::input(path, m))?;
        let mut grid = Grid::new(dims, spacing);
        grid.origin = [dot(p0, row), dot(p0, col), depth0];
        let info = VolumeInfo {
            path: path.to_string(),
            grid,
            dtype: output_dtype(a.bits_stored, a.signed, std::slice::from_ref(&a)),
            endian: Endian::Little,
            format: format!(
                "DICOM series {} followed as it is written, {} files, {}; spacing from {}",
                a.series_uid,
                nz,
                ts_name(&a.transfer_syntax),
                if layout.spacing.is_some() {
                    "--spacing"
                } else {
                    "Pixel Spacing and the first two positions"
                }
            ),
            components: 1,
        };
        Ok((
            DicomFollower {
                first: a,
                normal,
                depth0,
                gap,
            },
            info,
        ))
    }

    /// Reads slice `z` from `file` into `out`, after checking that the file
    /// continues the stack.
    pub fn read(&mut self, z: usize, file: &Path, out: &mut [f32]) -> Result<()> {
        let h = read_header(file)?
            .ok_or_else(|| Error::input(file, "is a DICOM file but not an image"))?;
        check_image(&h)?;
        let f = &self.first;
        if (h.rows, h.cols, h.bits_allocated, h.bits_stored, h.signed)
            != (f.rows, f.cols, f.bits_allocated, f.bits_stored, f.signed)
            || !close_all(&h.orientation, &f.orientation, 1e-4)
        {
            return Err(Error::input(
                file,
                format!(
                    "is not of the series' image format or orientation (first file {})",
                    f.path.display()
                ),
            ));
        }
        let want = self.depth0 + z as f64 * self.gap;
        let depth = h.position.map(|p| dot(p, self.normal));
        if depth.is_none_or(|d| (d - want).abs() > GAP_TOLERANCE * self.gap) {
            return Err(Error::input(
                file,
                format!(
                    "lies at slice position {}, but slice {z} of an even stack belongs at \
                     {want:.4} (gap {:.4}): a missing or misplaced slice",
                    depth.map_or("(none)".to_string(), |d| format!("{d:.4}")),
                    self.gap
                ),
            ));
        }
        read_slice(&h, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(bits_allocated: u16, bits_stored: u16, signed: bool) -> SliceHeader {
        SliceHeader {
            path: PathBuf::from("x.dcm"),
            series_uid: "1.2".into(),
            series_number: None,
            modality: String::new(),
            description: String::new(),
            rows: 1,
            cols: 4,
            bits_allocated,
            bits_stored,
            high_bit: bits_stored - 1,
            signed,
            samples_per_pixel: 1,
            photometric: "MONOCHROME2".into(),
            frames: 1,
            float_pixels: false,
            position: None,
            orientation: None,
            pixel_spacing: None,
            slice_thickness: None,
            spacing_between: None,
            slope: 1.0,
            intercept: 0.0,
            instance: None,
            transfer_syntax: String::new(),
        }
    }

    #[test]
    fn stored_bits_are_masked_and_sign_extended() {
        // 12 bits stored in 16, signed: 0x0FFF is −1, 0x0800 is −2048; the
        // high nibble (overlay bits) is ignored.
        let mut h = header(16, 12, true);
        h.intercept = 10.0;
        h.slope = 2.0;
        let data: Vec<u8> = [0x0FFFu16, 0x0800, 0xF7FF, 0x0001]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut out = [0.0f32; 4];
        rescale_into(&data, &h, &mut out);
        assert_eq!(out, [8.0, -4086.0, 4104.0, 12.0]);
    }

    #[test]
    fn dtype_is_the_smallest_exact_integer_type_or_f32() {
        let mut h = header(16, 12, false);
        h.intercept = -1024.0;
        assert_eq!(output_dtype(12, false, &[h.clone()]), Dtype::I16);
        assert_eq!(output_dtype(16, false, &[h.clone()]), Dtype::I32);
        h.intercept = 0.0;
        assert_eq!(output_dtype(8, false, &[h.clone()]), Dtype::U8);
        assert_eq!(output_dtype(16, true, &[h.clone()]), Dtype::I16);
        h.slope = 0.5;
        assert_eq!(output_dtype(8, false, &[h.clone()]), Dtype::F32);
        // Two slices with different intercepts: the union of both ranges.
        let (mut a, mut b) = (header(16, 12, false), header(16, 12, false));
        a.intercept = -1024.0;
        b.intercept = 100.0;
        assert_eq!(output_dtype(12, false, &[a.clone(), b]), Dtype::I16);
        a.intercept = -60000.0;
        assert_eq!(output_dtype(12, false, &[a]), Dtype::I32);
    }
}
