//! Zarr arrays (v2 and v3) on the local filesystem, read through the `zarrs`
//! crate (it implements both versions, their codecs and chunk grids).
//!
//! In: a directory holding an array (`.zarray` for v2, `zarr.json` for v3),
//! or a group holding exactly one array, or an OME-Zarr multiscale image
//! (level 0 is read). Out: a [`SliceSource`] of z-slices.
//!
//! Axes: arrays written from Python are `(Z, Y, X)` in C order, the last axis
//! fastest, as for the numpy arrays of crease's Python package; a z-slice is
//! then one contiguous plane, x fastest. A 4-D array with a leading axis of
//! size 1 (`(1, Z, Y, X)`, e.g. one channel) is read as its 3-D volume.
//!
//! Streaming: slices come in z order. The chunks of one z chunk index (one
//! *layer*) are decoded once, together, and their slices handed out one by
//! one, so no chunk is decoded twice — as long as one layer's samples fit
//! [`LAYER_BUDGET_BYTES`] (or the budget of [`OpenOptions`]). Larger layers are
//! read slice by slice (each chunk then decoded once per slice it holds, which
//! `info` and the format line say). Either way at most one layer or one slice
//! is held: memory does not grow with the depth of the volume.
//!
//! A chunk missing from the store reads as the fill value, as Zarr specifies.

use super::bytes::{check_request, check_spacing, volume_bytes, OpenOptions};
use super::sample::{decode, NATIVE_ENDIAN};
use super::{Dtype, Endian, Grid, RawLayout, SliceSource, VolumeInfo};
use crate::error::{Error, Result};
use serde_json::Value;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use zarrs::array::data_type::{
    Float32DataType, Float64DataType, Int16DataType, Int32DataType, Int8DataType, UInt16DataType,
    UInt32DataType, UInt8DataType,
};
use zarrs::array::{Array, ArrayBytes, ArrayCreateError, DataType};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;
use zarrs::plugin::PluginCreateError;

/// The most bytes of decoded samples one chunk layer may take before the reader
/// falls back to reading slice by slice (256 MiB: a 4096² u16 layer of 8
/// slices).
pub const LAYER_BUDGET_BYTES: usize = 256 << 20;

/// The metadata files that make a directory a Zarr node.
const METADATA_FILES: [&str; 3] = [".zarray", ".zgroup", "zarr.json"];

/// A Zarr array opened from the filesystem.
type FsArray = Array<FilesystemStore>;

/// True if `path` names a Zarr array or group: a directory holding `.zarray`,
/// `.zgroup` or `zarr.json`, or any path ending in `.zarr` (so that a broken
/// one is reported as Zarr, not as a TIFF stack).
pub fn is_zarr_path(path: &str) -> bool {
    let p = Path::new(path);
    let trimmed = path.trim_end_matches('/').to_ascii_lowercase();
    trimmed.ends_with(".zarr") || (p.is_dir() && METADATA_FILES.iter().any(|f| p.join(f).is_file()))
}

/// Opens the Zarr array (or single-array group, or OME-Zarr image) at `path`.
///
/// `layout.spacing` overrides the OME-Zarr scale; the other raw flags are
/// ignored (the metadata says what they would).
pub fn open_zarr(
    path: &str,
    layout: &RawLayout,
    opts: &OpenOptions,
) -> Result<Box<dyn SliceSource>> {
    let store = open_store(path)?;
    let located = locate_array(path, &store)?;
    let array =
        FsArray::open(store, &located.array_path).map_err(|e| array_open_error(path, &e))?;
    let shape = VolumeShape::of(path, array.shape())?;
    let dtype = crease_dtype(path, array.data_type(), &metadata_json(&array))?;
    volume_bytes(shape.dims, 1, dtype.size()).map_err(|m| Error::input(path, m))?;
    let (spacing, spacing_source) = match layout.spacing {
        Some(s) => (s, "spacing from --spacing".to_string()),
        None => located.ome_spacing.clone().unwrap_or((
            [1.0; 3],
            "spacing 1 (no OME-Zarr scale; give --spacing)".into(),
        )),
    };
    check_spacing(spacing).map_err(|m| Error::input(path, m))?;
    let reading = plan_reading(path, &array, &shape, dtype, opts.zarr_layer_bytes)?;
    let description = describe(&array, &located, &reading, &spacing_source);
    let info = VolumeInfo {
        path: path.to_string(),
        grid: Grid::new(shape.dims, spacing),
        dtype,
        endian: metadata_endian(&metadata_json(&array)),
        format: description,
        components: 1,
    };
    Ok(Box::new(ZarrSource {
        info,
        array,
        shape,
        reading,
        layer: Vec::new(),
        layer_z: 0..0,
        z: 0,
    }))
}

/// The codecs this build decodes, named as the metadata names them.
pub const SUPPORTED_CODECS: &str =
    "bytes, transpose, gzip, zlib, zstd, blosc, sharding_indexed, crc32c";

/// A failure to open the array, with the supported codecs when the cause is
/// one `zarrs` (as built here) does not know.
fn array_open_error(path: &str, e: &ArrayCreateError) -> Error {
    let hint = match e {
        ArrayCreateError::CodecsCreateError(PluginCreateError::Unsupported(_))
        | ArrayCreateError::UnsupportedZarrV2Array(_) => {
            format!(" (crease reads the Zarr codecs {SUPPORTED_CODECS})")
        }
        _ => String::new(),
    };
    Error::input(path, format!("cannot open the Zarr array: {e}{hint}"))
}

/// The filesystem store rooted at `path`, or an error saying why it is not one.
fn open_store(path: &str) -> Result<Arc<FilesystemStore>> {
    let p = Path::new(path);
    if !p.exists() {
        return Err(Error::input(path, "file not found"));
    }
    if !p.is_dir() || !METADATA_FILES.iter().any(|f| p.join(f).is_file()) {
        return Err(Error::input(
            path,
            "not a Zarr array or group: a Zarr directory holds .zarray (v2), .zgroup (v2) or \
             zarr.json (v3)",
        ));
    }
    let store = FilesystemStore::new(p)
        .map_err(|e| Error::input(path, format!("cannot open the Zarr store: {e}")))?;
    Ok(Arc::new(store))
}

/// Which array of the store to read, and the spacing an OME-Zarr image gives.
#[derive(Clone, Debug)]
struct LocatedArray {
    /// The array's node path in the store (`/` when `path` is the array).
    array_path: String,
    /// How it was found, for the format line (`group with one array`, ...).
    found_as: String,
    /// The OME-Zarr scale of level 0 as (x, y, z) spacing, and its description.
    ome_spacing: Option<([f64; 3], String)>,
}

/// Whether `path` is an array or a group, from its metadata file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NodeKind {
    Array,
    Group,
}

/// The node kind `.zarray`/`.zgroup`/`zarr.json` in `dir` declare.
fn node_kind(path: &str) -> Result<NodeKind> {
    let dir = Path::new(path);
    if dir.join(".zarray").is_file() {
        return Ok(NodeKind::Array);
    }
    if dir.join(".zgroup").is_file() {
        return Ok(NodeKind::Group);
    }
    let file = dir.join("zarr.json");
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    let json: Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(&file, format!("not valid JSON: {e}")))?;
    match json.get("node_type").and_then(Value::as_str) {
        Some("array") => Ok(NodeKind::Array),
        Some("group") => Ok(NodeKind::Group),
        other => Err(Error::input(
            &file,
            format!("node_type is {other:?}: a Zarr v3 node is an \"array\" or a \"group\""),
        )),
    }
}

/// Finds the array to read: `path` itself, the level 0 of an OME-Zarr
/// multiscale group, or the one array of a group.
fn locate_array(path: &str, store: &Arc<FilesystemStore>) -> Result<LocatedArray> {
    if node_kind(path)? == NodeKind::Array {
        return locate_array_itself(path);
    }
    let group = Group::open(store.clone(), "/")
        .map_err(|e| Error::input(path, format!("cannot open the Zarr group: {e}")))?;
    if let Some(multiscale) = ome_multiscale(group.attributes()) {
        return locate_ome_level0(path, multiscale);
    }
    let arrays = group
        .child_array_paths()
        .map_err(|e| Error::input(path, format!("cannot list the Zarr group: {e}")))?;
    match arrays.as_slice() {
        [one] => Ok(LocatedArray {
            array_path: one.as_str().to_string(),
            found_as: format!("group with one array, {}", one.as_str().trim_start_matches('/')),
            ome_spacing: None,
        }),
        [] => Err(Error::input(
            path,
            "the Zarr group holds no array (and no OME-Zarr multiscales): give the array's directory",
        )),
        several => Err(Error::input(
            path,
            format!(
                "the Zarr group holds {} arrays ({}): give the one to read, e.g. {}/{}",
                several.len(),
                several
                    .iter()
                    .map(|p| p.as_str().trim_start_matches('/'))
                    .collect::<Vec<_>>()
                    .join(", "),
                path.trim_end_matches('/'),
                several[0].as_str().trim_start_matches('/'),
            ),
        )),
    }
}

/// The first OME-Zarr `multiscales` entry of a group's attributes: at the top
/// (OME-NGFF 0.4, Zarr v2) or under `ome` (0.5, Zarr v3).
fn ome_multiscale(attributes: &serde_json::Map<String, Value>) -> Option<&Value> {
    let list = attributes
        .get("multiscales")
        .or_else(|| attributes.get("ome")?.get("multiscales"))?;
    list.as_array()?.first()
}

/// Level 0 of an OME-Zarr multiscale image, with its scale as spacing.
fn locate_ome_level0(path: &str, multiscale: &Value) -> Result<LocatedArray> {
    let bad = |what: &str| Error::input(path, format!("OME-Zarr multiscales: {what}"));
    let level0 = multiscale
        .get("datasets")
        .and_then(Value::as_array)
        .and_then(|d| d.first())
        .ok_or_else(|| bad("no datasets"))?;
    let level_path = level0
        .get("path")
        .and_then(Value::as_str)
        .ok_or_else(|| bad("datasets[0] has no path"))?;
    Ok(LocatedArray {
        array_path: format!("/{}", level_path.trim_matches('/')),
        found_as: format!("OME-Zarr multiscales, level 0 = {level_path}"),
        ome_spacing: dataset_spacing(path, multiscale, level0)?,
    })
}

/// `path` as the array: with the scale its parent OME-Zarr group gives it
/// when `path` is one of that group's levels (`image.zarr/0`).
fn locate_array_itself(path: &str) -> Result<LocatedArray> {
    let p = Path::new(path.trim_end_matches('/'));
    let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    let parent_attributes = p.parent().and_then(group_attributes_on_disk);
    let level = parent_attributes.as_ref().and_then(|attributes| {
        let multiscale = ome_multiscale(attributes)?;
        let datasets = multiscale.get("datasets")?.as_array()?;
        let dataset = datasets
            .iter()
            .find(|d| d.get("path").and_then(Value::as_str) == Some(name))?;
        Some((multiscale, dataset))
    });
    let (found_as, ome_spacing) = match level {
        Some((multiscale, dataset)) => (
            format!("array, level {name} of an OME-Zarr multiscales group"),
            dataset_spacing(path, multiscale, dataset)?,
        ),
        None => ("array".to_string(), None),
    };
    Ok(LocatedArray {
        array_path: "/".into(),
        found_as,
        ome_spacing,
    })
}

/// The attributes of the group at `dir` (`.zattrs` of v2, `zarr.json` of v3),
/// if it is one whose metadata parses.
fn group_attributes_on_disk(dir: &Path) -> Option<serde_json::Map<String, Value>> {
    let read = |name: &str| -> Option<Value> {
        serde_json::from_str(&std::fs::read_to_string(dir.join(name)).ok()?).ok()
    };
    let attributes = if dir.join(".zgroup").is_file() {
        read(".zattrs")?
    } else {
        let metadata = read("zarr.json")?;
        if metadata.get("node_type")?.as_str()? != "group" {
            return None;
        }
        metadata.get("attributes")?.clone()
    };
    match attributes {
        Value::Object(map) => Some(map),
        _ => None,
    }
}

/// The spacing one level (`dataset`) of an OME-Zarr multiscale gives, if any
/// scale applies to it.
fn dataset_spacing(
    path: &str,
    multiscale: &Value,
    dataset: &Value,
) -> Result<Option<([f64; 3], String)>> {
    let dataset_scale = scale_of(dataset.get("coordinateTransformations"));
    let global_scale = scale_of(multiscale.get("coordinateTransformations"));
    match (dataset_scale, global_scale) {
        (None, None) => Ok(None),
        (d, g) => Ok(Some(zyx_scale_to_spacing(path, d, g, multiscale)?)),
    }
}

/// The `scale` vector of a list of OME-Zarr coordinate transformations.
fn scale_of(transformations: Option<&Value>) -> Option<Vec<f64>> {
    transformations?
        .as_array()?
        .iter()
        .find(|t| t.get("type").and_then(Value::as_str) == Some("scale"))?
        .get("scale")?
        .as_array()?
        .iter()
        .map(Value::as_f64)
        .collect()
}

/// The (x, y, z) spacing of level 0: its scale times the multiscale's own
/// scale, the last three axes being (z, y, x); and where it came from.
fn zyx_scale_to_spacing(
    path: &str,
    dataset: Option<Vec<f64>>,
    global: Option<Vec<f64>>,
    multiscale: &Value,
) -> Result<([f64; 3], String)> {
    let n = dataset.as_ref().or(global.as_ref()).map_or(0, Vec::len);
    let dataset = dataset.unwrap_or_else(|| vec![1.0; n]);
    let global = global.unwrap_or_else(|| vec![1.0; n]);
    if n < 3 || dataset.len() != global.len() {
        return Err(Error::input(
            path,
            format!(
                "OME-Zarr multiscales: a scale of {} and one of {} entries; a volume needs (z, y, x)",
                dataset.len(),
                global.len()
            ),
        ));
    }
    let scale: Vec<f64> = dataset.iter().zip(&global).map(|(d, g)| d * g).collect();
    let spacing = [scale[n - 1], scale[n - 2], scale[n - 3]];
    let unit = multiscale
        .get("axes")
        .and_then(Value::as_array)
        .and_then(|a| a.last())
        .and_then(|x| x.get("unit"))
        .and_then(Value::as_str)
        .map_or(String::new(), |u| format!(" ({u})"));
    Ok((spacing, format!("spacing from the OME-Zarr scale{unit}")))
}

/// How the array's axes map onto the volume: (z, y, x), or (1, z, y, x).
#[derive(Clone, Debug)]
struct VolumeShape {
    /// nx, ny, nz.
    dims: [usize; 3],
    /// Leading axes of size 1 (0 or 1), always read at index 0.
    leading: usize,
}

impl VolumeShape {
    /// The volume of an array of `shape`, or an error for other dimensionalities.
    fn of(path: &str, shape: &[u64]) -> Result<VolumeShape> {
        let leading = match shape {
            [_, _, _] => 0,
            [1, _, _, _] => 1,
            _ => {
                return Err(Error::input(
                    path,
                    format!(
                        "the Zarr array has shape {shape:?}: crease reads 3-D arrays (z, y, x), \
                         or 4-D ones whose first axis has size 1"
                    ),
                ))
            }
        };
        let to_usize = |n: u64| {
            usize::try_from(n)
                .map_err(|_| Error::input(path, format!("shape {shape:?} is too large")))
        };
        let [z, y, x] = [shape[leading], shape[leading + 1], shape[leading + 2]];
        Ok(VolumeShape {
            dims: [to_usize(x)?, to_usize(y)?, to_usize(z)?],
            leading,
        })
    }

    /// The array subset of slices `z` (all of y and x).
    fn slab(&self, z: Range<usize>) -> Vec<Range<u64>> {
        let mut ranges = vec![0..1; self.leading];
        ranges.push(z.start as u64..z.end as u64);
        ranges.push(0..self.dims[1] as u64);
        ranges.push(0..self.dims[0] as u64);
        ranges
    }

    /// The chunk index of z chunk `k` (the others 0).
    fn chunk_index(&self, k: u64) -> Vec<u64> {
        let mut index = vec![0; self.leading + 3];
        index[self.leading] = k;
        index
    }
}

/// The crease sample type of a Zarr data type, or an error naming it.
fn crease_dtype(path: &str, data_type: &DataType, metadata: &Value) -> Result<Dtype> {
    let known = [
        (data_type.is::<UInt8DataType>(), Dtype::U8),
        (data_type.is::<Int8DataType>(), Dtype::I8),
        (data_type.is::<UInt16DataType>(), Dtype::U16),
        (data_type.is::<Int16DataType>(), Dtype::I16),
        (data_type.is::<UInt32DataType>(), Dtype::U32),
        (data_type.is::<Int32DataType>(), Dtype::I32),
        (data_type.is::<Float32DataType>(), Dtype::F32),
        (data_type.is::<Float64DataType>(), Dtype::F64),
    ];
    known
        .into_iter()
        .find_map(|(is, dtype)| is.then_some(dtype))
        .ok_or_else(|| {
            let name = metadata
                .get("data_type")
                .or_else(|| metadata.get("dtype"))
                .map_or("unknown".to_string(), Value::to_string);
            Error::input(
                path,
                format!(
                    "Zarr data type {name} is not supported: crease reads u8, i8, u16, i16, u32, \
                     i32, f32 and f64"
                ),
            )
        })
}

/// The array's metadata as stored (`.zarray` or `zarr.json`), as JSON.
fn metadata_json(array: &FsArray) -> Value {
    serde_json::to_value(array.metadata()).unwrap_or(Value::Null)
}

/// The byte order the metadata gives the samples on disk: v3's `bytes` codec
/// `endian`, v2's dtype prefix (`<`, `>`); little when it says none (one-byte types).
fn metadata_endian(metadata: &Value) -> Endian {
    let v3_endian = codec_list(metadata)
        .iter()
        .find(|c| c.get("name").and_then(Value::as_str) == Some("bytes"))
        .and_then(|c| c.get("configuration")?.get("endian")?.as_str())
        .map(str::to_string);
    let v2_big = metadata
        .get("dtype")
        .and_then(Value::as_str)
        .is_some_and(|d| d.starts_with('>'));
    if v3_endian.as_deref() == Some("big") || v2_big {
        Endian::Big
    } else {
        Endian::Little
    }
}

/// The v3 `codecs` list (empty for v2).
fn codec_list(metadata: &Value) -> Vec<Value> {
    metadata
        .get("codecs")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default()
}

/// The codec names in decoding order of writing: v3 `codecs`, or v2 `filters`
/// then `compressor` (`none` when there is neither).
fn codec_names(metadata: &Value) -> Vec<String> {
    let name_of = |c: &Value| {
        c.get("name")
            .or_else(|| c.get("id"))
            .and_then(Value::as_str)
            .unwrap_or("?")
            .to_string()
    };
    let mut names: Vec<String> = codec_list(metadata).iter().map(name_of).collect();
    if let Some(filters) = metadata.get("filters").and_then(Value::as_array) {
        names.extend(filters.iter().map(name_of));
    }
    if let Some(compressor) = metadata.get("compressor").filter(|c| !c.is_null()) {
        names.push(name_of(compressor));
    }
    if names.is_empty() {
        names.push("none".into());
    }
    names
}

/// How the slices are read.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Reading {
    /// One z layer of chunks at a time.
    Layers {
        /// The layers' z ranges, in order.
        ranges: Vec<Range<usize>>,
        /// The largest layer's decoded bytes (what the reader holds at most).
        layer_bytes: u64,
    },
    /// Slice by slice: a layer is over the budget.
    PerSlice {
        /// The largest layer's decoded bytes.
        layer_bytes: u64,
        /// The budget it exceeds.
        budget: usize,
    },
}

/// Reads by layers when the largest chunk layer fits `budget` (or is one
/// slice deep, which must be held anyway), else per slice.
fn plan_reading(
    path: &str,
    array: &FsArray,
    shape: &VolumeShape,
    dtype: Dtype,
    budget: usize,
) -> Result<Reading> {
    let ranges = chunk_layers(path, array, shape)?;
    let slice_bytes = (shape.dims[0] * shape.dims[1] * dtype.size()) as u64;
    let deepest = ranges.iter().map(|r| r.len()).max().unwrap_or(1) as u64;
    let layer_bytes = deepest.saturating_mul(slice_bytes);
    if deepest == 1 || layer_bytes <= budget as u64 {
        Ok(Reading::Layers {
            ranges,
            layer_bytes,
        })
    } else {
        Ok(Reading::PerSlice {
            layer_bytes,
            budget,
        })
    }
}

/// Bytes in MiB with one decimal, for the format line.
fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
}

/// The z ranges of the chunk layers, clipped to the array.
fn chunk_layers(path: &str, array: &FsArray, shape: &VolumeShape) -> Result<Vec<Range<usize>>> {
    let nz = shape.dims[2];
    let count = array
        .chunk_grid_shape()
        .get(shape.leading)
        .copied()
        .unwrap_or(0);
    let mut layers = Vec::new();
    for k in 0..count {
        let subset = array
            .chunk_subset(&shape.chunk_index(k))
            .map_err(|e| Error::input(path, format!("Zarr chunk grid: {e}")))?;
        let start = subset.start()[shape.leading] as usize;
        let end = (start + subset.shape()[shape.leading] as usize).min(nz);
        if start < end {
            layers.push(start..end);
        }
    }
    Ok(layers)
}

/// The format line: version, how the array was found, chunk shape, codecs,
/// spacing source and how it is read.
fn describe(array: &FsArray, located: &LocatedArray, reading: &Reading, spacing: &str) -> String {
    let metadata = metadata_json(array);
    let version = metadata
        .get("zarr_format")
        .and_then(Value::as_u64)
        .unwrap_or(0);
    let chunk = array
        .chunk_shape(&vec![0; array.dimensionality()])
        .map(|c| {
            c.iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join("x")
        })
        .unwrap_or_else(|_| "irregular".into());
    let reads = match reading {
        Reading::Layers { layer_bytes, .. } => {
            format!(
                "each chunk layer decoded once (at most {} held)",
                mib(*layer_bytes)
            )
        }
        Reading::PerSlice {
            layer_bytes,
            budget,
        } => format!(
            "read slice by slice, each chunk decoded once per slice: a chunk layer is {}, \
             over the {} budget",
            mib(*layer_bytes),
            mib(*budget as u64)
        ),
    };
    format!(
        "Zarr v{version} {}, chunks {chunk} (z,y,x), codecs {}; {spacing}; {reads}",
        located.found_as,
        codec_names(&metadata).join(", "),
    )
}

/// The stream of z-slices of a Zarr array.
struct ZarrSource {
    info: VolumeInfo,
    array: FsArray,
    shape: VolumeShape,
    reading: Reading,
    /// The decoded samples of the current layer (host byte order).
    layer: Vec<u8>,
    /// The slices `layer` holds.
    layer_z: Range<usize>,
    /// The next slice.
    z: usize,
}

impl ZarrSource {
    /// Decodes slices `z` (whole chunks when `z` is a layer) into host-order bytes.
    fn retrieve(&self, z: Range<usize>) -> Result<Vec<u8>> {
        let what = format!("slices {}..{}", z.start, z.end);
        let bytes: ArrayBytes<'static> = self
            .array
            .retrieve_array_subset(&self.shape.slab(z))
            .map_err(|e| Error::input(&self.info.path, format!("{what}: {e}")))?;
        let fixed = bytes
            .into_fixed()
            .map_err(|e| Error::input(&self.info.path, format!("{what}: {e}")))?;
        Ok(fixed.into_owned())
    }

    /// Makes `layer` hold slice `z`: the next layer of chunks, or slice `z`
    /// alone when reading per slice. The old layer is freed first.
    fn load(&mut self, z: usize) -> Result<()> {
        let range = match &self.reading {
            Reading::Layers { ranges, .. } => ranges
                .iter()
                .find(|r| r.contains(&z))
                .cloned()
                .unwrap_or(z..z + 1),
            Reading::PerSlice { .. } => z..z + 1,
        };
        self.layer = Vec::new();
        self.layer_z = 0..0;
        self.layer = self.retrieve(range.clone())?;
        self.layer_z = range;
        Ok(())
    }
}

impl SliceSource for ZarrSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn next_slice(&mut self, out: &mut [f32]) -> Result<()> {
        let z = self.z;
        check_request(&self.info, z, out)?;
        let n = self.info.grid.slice_len();
        if !self.layer_z.contains(&z) {
            self.load(z)?;
        }
        let slice_bytes = n * self.info.dtype.size();
        let start = (z - self.layer_z.start) * slice_bytes;
        let bytes = self.layer.get(start..start + slice_bytes).ok_or_else(|| {
            Error::input(&self.info.path, format!("slice {z}: chunk data too short"))
        })?;
        decode(bytes, self.info.dtype, NATIVE_ENDIAN, out);
        self.z += 1;
        if self.z == self.info.grid.dims[2] {
            self.layer = Vec::new();
        }
        Ok(())
    }

    /// Chunks are decoded when a slice of theirs is read: the layers
    /// skipped are never decoded.
    fn skip_slices(&mut self, n: usize, _scratch: &mut [f32]) -> Result<()> {
        self.z = crate::grid::skipped_to(&self.info.path, self.z, n, self.info.grid.dims[2])?;
        if !self.layer_z.contains(&self.z) {
            self.layer = Vec::new();
            self.layer_z = 0..0;
        }
        Ok(())
    }
}
