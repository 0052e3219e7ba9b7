//! What [`Extractor`](super::Extractor) reads: a file of any supported format,
//! any [`Read`] with its dims and sample type, an in-memory array, or any
//! [`SliceSource`].

use crate::error::{Error, Result};
use crate::grid::{Dtype, Endian, Grid, SliceSource, VolumeInfo};
use crate::volume::bytes::volume_bytes;
use crate::volume::sample::decode;
use crate::volume::RawLayout;
use std::io::Read;

/// A volume to extract from. Made by one of the constructors:
///
/// * [`Input::path`]: a file (or `-` for stdin) in any format `crease extract`
///   reads, chosen by its extension or header; [`Input::raw`] for headerless
///   raw files;
/// * [`Input::reader`]: any [`Read`] of raw samples, x fastest, with explicit
///   dims and sample type;
/// * [`Input::array`]: an in-memory array ([`VolumeView`]), read in place;
/// * [`Input::source`]: any [`SliceSource`] of your own.
///
/// Files and readers stream slice by slice: memory does not grow with the
/// number of slices. Only a path or an array can be read twice, which the
/// ISO50 default isovalue needs (see [`Extractor::iso50`](super::Extractor::iso50)).
pub struct Input<'a> {
    pub(super) kind: InputKind<'a>,
}

pub(super) enum InputKind<'a> {
    Path {
        path: String,
        layout: RawLayout,
    },
    Reader {
        reader: Box<dyn Read + Send + 'a>,
        info: VolumeInfo,
    },
    Array(Box<dyn Fn() -> Box<dyn SliceSource + 'a> + 'a>),
    Source(Box<dyn SliceSource + 'a>),
}

impl<'a> Input<'a> {
    /// A volume file in any supported format (NRRD, MetaImage, TIFF, VGStudio,
    /// raw, `*.raw.zst`, ...; `-` is stdin), as `crease extract INPUT` opens it.
    /// Raw files and stdin also need [`Input::raw`]'s dims and sample type.
    pub fn path(path: impl AsRef<std::path::Path>) -> Self {
        Input::with_layout(path, RawLayout::default())
    }

    /// A headerless raw file (`.raw`, `*.raw.zst`, `*.raw.gz`, or `-` for
    /// stdin) of `dims` = `[nx, ny, nz]` samples of `dtype`, little endian,
    /// x fastest, then y, then z.
    pub fn raw(path: impl AsRef<std::path::Path>, dims: [usize; 3], dtype: Dtype) -> Self {
        Input::with_layout(
            path,
            RawLayout {
                dims: Some(dims),
                dtype: Some(dtype),
                ..RawLayout::default()
            },
        )
    }

    /// A file with every raw-layout flag of the command line (`--dims`,
    /// `--dtype`, `--endian`, `--spacing`, `--header-bytes`).
    pub fn with_layout(path: impl AsRef<std::path::Path>, layout: RawLayout) -> Self {
        Input {
            kind: InputKind::Path {
                path: path.as_ref().to_string_lossy().into_owned(),
                layout,
            },
        }
    }

    /// Raw samples from any reader: `dims` = `[nx, ny, nz]` samples of `dtype`
    /// in byte order `endian`, x fastest, then y, then z; spacing 1 unless
    /// [`Extractor::spacing`](super::Extractor::spacing) says otherwise.
    /// Read once, one slice at a time, so it needs an explicit isovalue.
    ///
    /// ```
    /// use crease::volume::{Dtype, Endian};
    /// let bytes: Vec<u8> = (0..4 * 4 * 4).map(|i| if i % 4 == 2 { 200 } else { 0 }).collect();
    /// let input = crease::Input::reader(std::io::Cursor::new(bytes), [4, 4, 4], Dtype::U8, Endian::Little);
    /// let (mesh, _) = crease::Extractor::new().iso(100.0).to_mesh(input)?;
    /// assert!(!mesh.triangles.is_empty());
    /// # Ok::<(), crease::Error>(())
    /// ```
    pub fn reader(
        reader: impl Read + Send + 'a,
        dims: [usize; 3],
        dtype: Dtype,
        endian: Endian,
    ) -> Self {
        Input {
            kind: InputKind::Reader {
                reader: Box::new(reader),
                info: VolumeInfo {
                    path: "reader".into(),
                    grid: Grid::new(dims, [1.0; 3]),
                    dtype,
                    endian,
                    format: "raw (reader)".into(),
                    components: 1,
                },
            },
        }
    }

    /// An in-memory array, read in place (never copied).
    pub fn array<T: Sample>(view: VolumeView<'a, T>) -> Self {
        Input {
            kind: InputKind::Array(Box::new(move || {
                Box::new(ArraySource::new(view)) as Box<dyn SliceSource + 'a>
            })),
        }
    }

    /// Any stream of z-slices. Read once, so it needs an explicit isovalue.
    pub fn source(source: Box<dyn SliceSource + 'a>) -> Self {
        Input {
            kind: InputKind::Source(source),
        }
    }

    /// The name messages and reports give the input (its path, `-` for stdin,
    /// `reader`, `array`, or the source's own).
    pub fn name(&self) -> String {
        match &self.kind {
            InputKind::Path { path, .. } => path.clone(),
            InputKind::Reader { info, .. } => info.path.clone(),
            InputKind::Array(_) => "array".into(),
            InputKind::Source(s) => s.info().path.clone(),
        }
    }

    /// The volume's header as far as known before reading: `None` for a path
    /// (opened only by the run), the geometry given for a reader or array.
    pub fn info(&self) -> Option<VolumeInfo> {
        match &self.kind {
            InputKind::Path { .. } => None,
            InputKind::Reader { info, .. } => Some(info.clone()),
            InputKind::Array(make) => Some(make().info().clone()),
            InputKind::Source(s) => Some(s.info().clone()),
        }
    }

    /// True if the input can be read more than once (a file or an array; not
    /// stdin, a reader or a source).
    pub fn rereadable(&self) -> bool {
        match &self.kind {
            InputKind::Path { path, .. } => path != "-",
            InputKind::Array(_) => true,
            _ => false,
        }
    }

    /// Opens a second, independent stream of the same volume, if the input can
    /// be read again.
    pub(super) fn reopen(&self) -> Option<Result<Box<dyn SliceSource + 'a>>> {
        match &self.kind {
            InputKind::Path { path, layout } if path != "-" => {
                Some(crate::volume::open(path, layout))
            }
            InputKind::Array(make) => Some(Ok(make())),
            _ => None,
        }
    }

    /// Opens the stream the extraction reads, with `spacing` (when given)
    /// overriding the header's.
    pub(super) fn open(self, spacing: Option<[f64; 3]>) -> Result<Box<dyn SliceSource + 'a>> {
        match self.kind {
            InputKind::Path { path, mut layout } => {
                if spacing.is_some() {
                    layout.spacing = spacing;
                }
                crate::volume::open(&path, &layout)
            }
            InputKind::Reader { reader, info } => {
                Ok(Box::new(ReaderSource::new(reader, info)?) as Box<dyn SliceSource + 'a>)
            }
            InputKind::Array(make) => Ok(make()),
            InputKind::Source(s) => Ok(s),
        }
    }

    /// The ISO50 isovalue of the input's histogram (what `crease info`
    /// prints): one extra pass over the volume. `Ok(None)` when the histogram
    /// has no two peaks; an error if the input can be read only once.
    pub fn iso50(&self) -> Result<Option<f32>> {
        let mut src = self.reopen_for_iso50()?;
        let stats = crate::volume::stats::scan(src.as_mut())?.summary();
        Ok(stats.iso50.map(|v| v as f32))
    }

    /// A second stream for the ISO50 pass, or the error saying why there is none.
    pub(super) fn reopen_for_iso50(&self) -> Result<Box<dyn SliceSource + 'a>> {
        self.reopen().ok_or_else(|| {
            Error::Usage(format!(
                "{}: the default isovalue (ISO50) takes an extra pass over the input for its \
                 histogram, and this input can be read only once: give an isovalue",
                self.name()
            ))
        })?
    }
}

/// A sample type an in-memory volume may hold: every type `crease` reads
/// from files, plus 64-bit integers. Values become `f32` as they are read,
/// as from files.
pub trait Sample: Copy + Send + Sync + 'static {
    /// The dtype reports name (64-bit integers report as `f64`, the type that
    /// holds their range; the format string names them).
    const DTYPE: Dtype;
    /// The type's name in the report's format string (`uint16`, `int64`, ...).
    const NAME: &'static str;
    /// The value as the pipeline sees it.
    fn to_f32(self) -> f32;
}

macro_rules! sample {
    ($ty:ty, $dtype:expr, $name:expr) => {
        impl Sample for $ty {
            const DTYPE: Dtype = $dtype;
            const NAME: &'static str = $name;
            #[inline]
            fn to_f32(self) -> f32 {
                self as f32
            }
        }
    };
}

sample!(u8, Dtype::U8, "uint8");
sample!(i8, Dtype::I8, "int8");
sample!(u16, Dtype::U16, "uint16");
sample!(i16, Dtype::I16, "int16");
sample!(u32, Dtype::U32, "uint32");
sample!(i32, Dtype::I32, "int32");
sample!(u64, Dtype::F64, "uint64");
sample!(i64, Dtype::F64, "int64");
sample!(f32, Dtype::F32, "float32");
sample!(f64, Dtype::F64, "float64");

/// A 3-D array in memory, borrowed: `dims` = `[nx, ny, nz]` samples with
/// element `(x, y, z)` at `data[offset + x·sx + y·sy + z·sz]` for strides
/// `[sx, sy, sz]` (in elements, any sign). [`VolumeView::new`] is the plain
/// layout: x fastest, then y, then z.
///
/// A NumPy array shaped `(Z, Y, X)` in C order is exactly `new(data, [X, Y,
/// Z])`; any other layout (Fortran order, slices with steps, reversed axes)
/// is the same data with other strides, read in place.
///
/// ```
/// // A 3×3×3 block of 1s in a 6×6×6 volume of 0s.
/// let mut data = vec![0u8; 6 * 6 * 6];
/// for z in 1..4 { for y in 1..4 { for x in 1..4 { data[x + 6 * (y + 6 * z)] = 1; } } }
/// let view = crease::VolumeView::new(&data, [6, 6, 6])?.spacing([0.5, 0.5, 1.0]);
/// let (mesh, extraction) = crease::Extractor::new().iso(0.5).to_mesh(crease::Input::array(view))?;
/// assert_eq!(extraction.report.mesh.triangles as usize, mesh.triangles.len());
/// # Ok::<(), crease::Error>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct VolumeView<'a, T> {
    data: &'a [T],
    dims: [usize; 3],
    strides: [isize; 3],
    offset: usize,
    spacing: [f64; 3],
    origin: [f64; 3],
    finite_only: bool,
}

impl<'a, T: Sample> VolumeView<'a, T> {
    /// `data` as `dims` = `[nx, ny, nz]` samples, x fastest, then y, then z.
    /// An error unless `data` holds exactly `nx·ny·nz` samples and each axis
    /// at least 2.
    pub fn new(data: &'a [T], dims: [usize; 3]) -> Result<Self> {
        let n = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        if n != Some(data.len()) {
            return Err(Error::Usage(format!(
                "array: {} samples, but dims {}×{}×{} call for {}",
                data.len(),
                dims[0],
                dims[1],
                dims[2],
                n.map_or("more than fit in memory".to_string(), |n| n.to_string())
            )));
        }
        let strides = [1, dims[0] as isize, (dims[0] * dims[1]) as isize];
        Self::with_strides(data, dims, strides, 0)
    }

    /// `data` as `dims` samples with element `(x, y, z)` at `data[offset + x·sx
    /// + y·sy + z·sz]`, `strides` = `[sx, sy, sz]` in elements. An error if any
    /// element would fall outside `data` or an axis has fewer than 2 samples.
    pub fn with_strides(
        data: &'a [T],
        dims: [usize; 3],
        strides: [isize; 3],
        offset: usize,
    ) -> Result<Self> {
        volume_bytes(dims, 1, std::mem::size_of::<T>())
            .map_err(|m| Error::Usage(format!("array: {m}")))?;
        let (mut lo, mut hi) = (offset as i128, offset as i128);
        for (&n, &s) in dims.iter().zip(strides.iter()) {
            let reach = (n as i128 - 1) * s as i128;
            if reach < 0 {
                lo += reach;
            } else {
                hi += reach;
            }
        }
        if lo < 0 || hi >= data.len() as i128 {
            return Err(Error::Usage(format!(
                "array: dims {dims:?} with strides {strides:?} from offset {offset} reach \
                 elements {lo} ..= {hi}, outside the {} given",
                data.len()
            )));
        }
        Ok(VolumeView {
            data,
            dims,
            strides,
            offset,
            spacing: [1.0; 3],
            origin: [0.0; 3],
            finite_only: false,
        })
    }

    /// Sample spacing along x, y, z (world units; default 1, 1, 1).
    /// [`Extractor::spacing`](super::Extractor::spacing) overrides it.
    pub fn spacing(mut self, spacing: [f64; 3]) -> Self {
        self.spacing = spacing;
        self
    }

    /// World position of sample (0, 0, 0) (default the origin).
    pub fn origin(mut self, origin: [f64; 3]) -> Self {
        self.origin = origin;
        self
    }

    /// Refuse NaN and infinite samples: reading stops at the first with an
    /// error naming its (x, y, z) index. Off by default, as for files, where
    /// they count as below any isovalue and the report counts them.
    pub fn finite_only(mut self, yes: bool) -> Self {
        self.finite_only = yes;
        self
    }

    /// `[nx, ny, nz]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// True when the samples lie x fastest, then y, then z, without gaps.
    pub fn is_standard_layout(&self) -> bool {
        let [nx, ny, _] = self.dims;
        self.strides == [1, nx as isize, (nx * ny) as isize]
    }
}

/// A [`VolumeView`] as a [`SliceSource`].
struct ArraySource<'a, T> {
    view: VolumeView<'a, T>,
    info: VolumeInfo,
    z: usize,
}

impl<'a, T: Sample> ArraySource<'a, T> {
    fn new(view: VolumeView<'a, T>) -> Self {
        let layout = if view.is_standard_layout() {
            "in place"
        } else {
            "strided, in place"
        };
        ArraySource {
            info: VolumeInfo {
                path: "array".into(),
                grid: Grid {
                    dims: view.dims,
                    spacing: view.spacing,
                    origin: view.origin,
                },
                dtype: T::DTYPE,
                endian: Endian::default(),
                format: format!("in-memory array ({}, {layout})", T::NAME),
                components: 1,
            },
            view,
            z: 0,
        }
    }
}

impl<T: Sample> SliceSource for ArraySource<'_, T> {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let v = &self.view;
        let [nx, ny, nz] = v.dims;
        if self.z >= nz || out.len() != nx * ny {
            return Err(Error::Other(format!(
                "array: internal: slice {} of {nz} requested into {} values",
                self.z,
                out.len()
            )));
        }
        let base = v.offset as isize + self.z as isize * v.strides[2];
        for (y, row) in out.chunks_exact_mut(nx).enumerate() {
            let start = base + y as isize * v.strides[1];
            if v.strides[0] == 1 {
                let src = &v.data[start as usize..start as usize + nx];
                for (o, &s) in row.iter_mut().zip(src) {
                    *o = s.to_f32();
                }
            } else {
                for (x, o) in row.iter_mut().enumerate() {
                    *o = v.data[(start + x as isize * v.strides[0]) as usize].to_f32();
                }
            }
            if v.finite_only {
                if let Some(x) = row.iter().position(|s| !s.is_finite()) {
                    let z = self.z;
                    return Err(Error::Usage(format!(
                        "array: the sample at x = {x}, y = {y}, z = {z} (numpy index [{z}, {y}, {x}]) \
                         is {}: the volume must be finite (replace NaN and infinities first, \
                         e.g. numpy.nan_to_num)",
                        row[x]
                    )));
                }
            }
        }
        self.z += 1;
        Ok(())
    }
}

/// Raw samples from a [`Read`], one slice at a time.
struct ReaderSource<'a> {
    reader: Box<dyn Read + Send + 'a>,
    info: VolumeInfo,
    buf: Vec<u8>,
    z: usize,
}

impl<'a> ReaderSource<'a> {
    fn new(reader: Box<dyn Read + Send + 'a>, info: VolumeInfo) -> Result<Self> {
        let path = info.path.clone();
        volume_bytes(info.grid.dims, 1, info.dtype.size()).map_err(|m| Error::input(&path, m))?;
        Ok(ReaderSource {
            buf: Vec::new(),
            reader,
            info,
            z: 0,
        })
    }
}

impl SliceSource for ReaderSource<'_> {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let nz = self.info.grid.dims[2];
        let n = self.info.grid.slice_len();
        if self.z >= nz || out.len() != n {
            return Err(Error::Other(format!(
                "reader: internal: slice {} of {nz} requested into {} values",
                self.z,
                out.len()
            )));
        }
        let bytes = n * self.info.dtype.size();
        self.buf.resize(bytes, 0);
        if let Err(e) = self.reader.read_exact(&mut self.buf) {
            let msg = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                format!(
                    "truncated: the reader ends early, in z-slice {} of {nz}",
                    self.z
                )
            } else {
                format!("reading z-slice {} of {nz}: {e}", self.z)
            };
            return Err(Error::input(&self.info.path, msg));
        }
        decode(&self.buf, self.info.dtype, self.info.endian, out);
        self.z += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every layout of the same values reads as the same slices.
    #[test]
    fn strided_views_read_like_the_standard_layout() {
        let dims = [3usize, 4, 5];
        let val = |x: usize, y: usize, z: usize| (x + 10 * y + 100 * z) as i64;
        let c: Vec<i64> = (0..60).map(|i| val(i % 3, (i / 3) % 4, i / 12)).collect();
        // Fortran order: z fastest.
        let f: Vec<i64> = (0..60).map(|i| val(i / 20, (i / 5) % 4, i % 5)).collect();
        let a = VolumeView::new(&c, dims).unwrap();
        let b = VolumeView::with_strides(&f, dims, [20, 5, 1], 0).unwrap();
        // x reversed: element x at 2 - x.
        let r: Vec<i64> = (0..60)
            .map(|i| val(2 - i % 3, (i / 3) % 4, i / 12))
            .collect();
        let rv = VolumeView::with_strides(&r, dims, [-1, 3, 12], 2).unwrap();
        let (mut sa, mut sb, mut sr) = (
            ArraySource::new(a),
            ArraySource::new(b),
            ArraySource::new(rv),
        );
        for _ in 0..5 {
            let (mut x, mut y, mut w) = (vec![0f32; 12], vec![0f32; 12], vec![0f32; 12]);
            sa.next_slice(&mut x).unwrap();
            sb.next_slice(&mut y).unwrap();
            sr.next_slice(&mut w).unwrap();
            assert_eq!(x, y);
            assert_eq!(x, w);
        }
        assert!(sa.next_slice(&mut [0f32; 12]).is_err());
    }

    #[test]
    fn views_out_of_bounds_or_too_small_are_refused() {
        let d = [0u8; 8];
        assert!(VolumeView::new(&d, [2, 2, 3]).is_err());
        assert!(VolumeView::with_strides(&d, [2, 2, 2], [1, 2, 5], 0).is_err());
        assert!(VolumeView::with_strides(&d, [2, 2, 2], [-1, 2, 4], 0).is_err());
        let e = VolumeView::new(&d[..4], [4, 1, 1]).unwrap_err().to_string();
        assert!(e.contains("at least 2 samples"), "{e}");
        assert!(VolumeView::new(&d, [2, 2, 2]).unwrap().is_standard_layout());
    }

    #[test]
    fn finite_only_names_the_first_bad_sample() {
        let mut d = vec![0f32; 8];
        d[5] = f32::NAN;
        let v = VolumeView::new(&d, [2, 2, 2]).unwrap().finite_only(true);
        let mut s = ArraySource::new(v);
        s.next_slice(&mut [0f32; 4]).unwrap();
        let e = s.next_slice(&mut [0f32; 4]).unwrap_err().to_string();
        assert!(
            e.contains("x = 1, y = 0, z = 1 (numpy index [1, 0, 1]) is NaN"),
            "{e}"
        );
    }
}
