//! Writing volumes slice by slice: NRRD (attached `.nrrd`, detached `.nhdr`),
//! MetaImage (`.mhd`, `.mha`), raw (`.raw`, `.raw.zst`) and `-` (raw to stdout).
//!
//! Used by `crease synth` (test volumes) and `crease gradients` (3-vector fields).
//! Files are written through [`AtomicFile`], so a failed or interrupted run never
//! leaves a half-written volume behind.

use super::sample::encode;
use super::{Dtype, Endian, Grid};
use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How the sample data of a written volume is compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Compression {
    /// Plain samples (memory-mappable when read back).
    #[default]
    None,
    /// A zstd stream in a detached `*.raw.zst` data file.
    Zstd,
    /// NRRD `encoding: gzip`.
    Gzip,
}

/// What is being written.
#[derive(Clone, Debug, PartialEq)]
pub struct WriteSpec {
    /// Geometry of the volume.
    pub grid: Grid,
    /// Sample type on disk.
    pub dtype: Dtype,
    /// Byte order on disk.
    pub endian: Endian,
    /// Values per vertex (1 scalar, 3 gradient vectors).
    pub components: usize,
    /// Compression of the data.
    pub compression: Compression,
}

/// The container a path's extension asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Container {
    Stdout,
    NrrdAttached,
    NrrdDetached,
    MetaAttached,
    MetaDetached,
    Raw,
}

fn container_of(path: &str) -> Result<Container> {
    let lower = path.to_ascii_lowercase();
    Ok(if path == "-" {
        Container::Stdout
    } else if lower.ends_with(".nrrd") {
        Container::NrrdAttached
    } else if lower.ends_with(".nhdr") {
        Container::NrrdDetached
    } else if lower.ends_with(".mha") {
        Container::MetaAttached
    } else if lower.ends_with(".mhd") {
        Container::MetaDetached
    } else if lower.ends_with(".raw") || lower.ends_with(".raw.zst") {
        Container::Raw
    } else {
        return Err(Error::Usage(format!(
            "{path}: unknown volume extension: expected .nhdr, .nrrd, .mhd, .mha, .raw, .raw.zst or - for stdout"
        )));
    })
}

/// A volume being written one z-slice at a time.
pub struct VolumeWriter {
    spec: WriteSpec,
    header: Option<(AtomicFile, String)>,
    data: DataSink,
    buf: Vec<u8>,
    slices_written: usize,
    path: String,
}

enum DataSink {
    Plain(Box<dyn Write>, Option<AtomicFile>),
    Zstd(zstd::stream::write::Encoder<'static, AtomicFile>),
    Gzip(flate2::write::GzEncoder<AtomicFile>),
}

fn nrrd_type(d: Dtype) -> &'static str {
    match d {
        Dtype::U8 => "uint8",
        Dtype::I8 => "int8",
        Dtype::U16 => "uint16",
        Dtype::I16 => "int16",
        Dtype::U32 => "uint32",
        Dtype::I32 => "int32",
        Dtype::F32 => "float",
        Dtype::F64 => "double",
    }
}

fn meta_type(d: Dtype) -> &'static str {
    match d {
        Dtype::U8 => "MET_UCHAR",
        Dtype::I8 => "MET_CHAR",
        Dtype::U16 => "MET_USHORT",
        Dtype::I16 => "MET_SHORT",
        Dtype::U32 => "MET_UINT",
        Dtype::I32 => "MET_INT",
        Dtype::F32 => "MET_FLOAT",
        Dtype::F64 => "MET_DOUBLE",
    }
}

fn nrrd_header(spec: &WriteSpec, encoding: &str, data_file: Option<&str>) -> String {
    let g = &spec.grid;
    let vec = spec.components > 1;
    let mut h = String::from("NRRD0004\n# written by crease\n");
    h += &format!("type: {}\n", nrrd_type(spec.dtype));
    h += &format!("dimension: {}\n", if vec { 4 } else { 3 });
    let sizes = format!("{} {} {}", g.dims[0], g.dims[1], g.dims[2]);
    if vec {
        h += &format!("sizes: {} {sizes}\n", spec.components);
    } else {
        h += &format!("sizes: {sizes}\n");
    }
    h += "space dimension: 3\n";
    let [sx, sy, sz] = g.spacing;
    let dirs = format!("({sx},0,0) (0,{sy},0) (0,0,{sz})");
    if vec {
        h += &format!("space directions: none {dirs}\n");
        h += "kinds: vector domain domain domain\n";
    } else {
        h += &format!("space directions: {dirs}\n");
        h += "kinds: domain domain domain\n";
    }
    let [ox, oy, oz] = g.origin;
    h += &format!("space origin: ({ox},{oy},{oz})\n");
    if spec.dtype.size() > 1 {
        h += &format!("endian: {}\n", spec.endian.name());
    }
    h += &format!("encoding: {encoding}\n");
    if let Some(f) = data_file {
        h += &format!("data file: {f}\n");
    } else {
        h += "\n";
    }
    h
}

fn meta_header(spec: &WriteSpec, data_file: &str) -> String {
    let g = &spec.grid;
    let mut h = String::from("ObjectType = Image\nNDims = 3\n");
    h += &format!("DimSize = {} {} {}\n", g.dims[0], g.dims[1], g.dims[2]);
    h += &format!(
        "ElementSpacing = {} {} {}\n",
        g.spacing[0], g.spacing[1], g.spacing[2]
    );
    h += &format!("Offset = {} {} {}\n", g.origin[0], g.origin[1], g.origin[2]);
    if spec.components > 1 {
        h += &format!("ElementNumberOfChannels = {}\n", spec.components);
    }
    h += &format!(
        "BinaryDataByteOrderMSB = {}\n",
        if spec.endian == Endian::Big {
            "True"
        } else {
            "False"
        }
    );
    h += &format!("ElementType = {}\n", meta_type(spec.dtype));
    h += &format!("ElementDataFile = {data_file}\n");
    h
}

/// The data file that goes with a detached header: `<stem>.raw` (`.raw.zst`, `.raw.gz`).
fn data_path(header: &Path, compression: Compression) -> PathBuf {
    let ext = match compression {
        Compression::None => "raw",
        Compression::Zstd => "raw.zst",
        Compression::Gzip => "raw.gz",
    };
    header.with_extension(ext)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default()
}

impl VolumeWriter {
    /// Starts writing a volume to `path`; the container follows the extension.
    pub fn create(path: &str, spec: WriteSpec) -> Result<Self> {
        let container = container_of(path)?;
        let p = Path::new(path);
        let comp = spec.compression;
        let lower = path.to_ascii_lowercase();
        let bad = |msg: &str| Err(Error::Usage(format!("{path}: {msg}")));
        let mut header = None;
        let data = match container {
            Container::Stdout => {
                if comp != Compression::None {
                    return bad("stdout receives raw samples; compression is not available there");
                }
                DataSink::Plain(
                    Box::new(std::io::BufWriter::with_capacity(
                        1 << 20,
                        std::io::stdout(),
                    )),
                    None,
                )
            }
            Container::Raw => {
                let zst = lower.ends_with(".zst");
                match (zst, comp) {
                    (true, Compression::None | Compression::Zstd) => {
                        Self::zstd_sink(AtomicFile::create(p)?, path)?
                    }
                    (false, Compression::None) => {
                        DataSink::Plain(Box::new(std::io::sink()), Some(AtomicFile::create(p)?))
                    }
                    _ => {
                        return bad(
                            "a raw file is written uncompressed (.raw) or as zstd (.raw.zst)",
                        )
                    }
                }
            }
            Container::NrrdAttached | Container::MetaAttached => {
                let mut f = AtomicFile::create(p)?;
                let text = if container == Container::NrrdAttached {
                    let enc =
                        match comp {
                            Compression::None => "raw",
                            Compression::Gzip => "gzip",
                            Compression::Zstd => return bad(
                                "zstd needs a detached header (.nhdr): NRRD has no zstd encoding",
                            ),
                        };
                    nrrd_header(&spec, enc, None)
                } else {
                    if comp != Compression::None {
                        return bad("MetaImage is written uncompressed");
                    }
                    meta_header(&spec, "LOCAL")
                };
                f.write_all(text.as_bytes()).map_err(|e| Error::io(p, e))?;
                match comp {
                    Compression::Gzip => DataSink::Gzip(flate2::write::GzEncoder::new(
                        f,
                        flate2::Compression::fast(),
                    )),
                    _ => DataSink::Plain(Box::new(std::io::sink()), Some(f)),
                }
            }
            Container::NrrdDetached | Container::MetaDetached => {
                if container == Container::MetaDetached && comp != Compression::None {
                    return bad("MetaImage is written uncompressed");
                }
                let dp = data_path(p, comp);
                let dname = file_name(&dp);
                let text = if container == Container::NrrdDetached {
                    let enc = if comp == Compression::Gzip {
                        "gzip"
                    } else {
                        "raw"
                    };
                    nrrd_header(&spec, enc, Some(&dname))
                } else {
                    meta_header(&spec, &dname)
                };
                header = Some((AtomicFile::create(p)?, text));
                let f = AtomicFile::create(&dp)?;
                match comp {
                    Compression::None => DataSink::Plain(Box::new(std::io::sink()), Some(f)),
                    Compression::Zstd => Self::zstd_sink(f, path)?,
                    Compression::Gzip => DataSink::Gzip(flate2::write::GzEncoder::new(
                        f,
                        flate2::Compression::fast(),
                    )),
                }
            }
        };
        Ok(VolumeWriter {
            spec,
            header,
            data,
            buf: Vec::new(),
            slices_written: 0,
            path: path.to_string(),
        })
    }

    fn zstd_sink(f: AtomicFile, path: &str) -> Result<DataSink> {
        let mut enc = zstd::stream::write::Encoder::new(f, 3).map_err(|e| Error::io(path, e))?;
        // Multithreaded zstd would change nothing in the bytes but needs a feature flag;
        // level 3 keeps up with the synthesis on one core.
        enc.include_checksum(true).map_err(|e| Error::io(path, e))?;
        Ok(DataSink::Zstd(enc))
    }

    /// The spec being written.
    pub fn spec(&self) -> &WriteSpec {
        &self.spec
    }

    /// Writes the next z-slice (`nx·ny·components` values), converting to the dtype
    /// (integers round to nearest and saturate).
    pub fn write_slice(&mut self, slice: &[f32]) -> Result<()> {
        let expect = self.spec.grid.slice_len() * self.spec.components;
        if slice.len() != expect {
            return Err(Error::Other(format!(
                "internal: slice of {} values written where {expect} were expected",
                slice.len()
            )));
        }
        if self.slices_written >= self.spec.grid.dims[2] {
            return Err(Error::Other(
                "internal: more slices written than the volume has".into(),
            ));
        }
        self.buf.clear();
        encode(slice, self.spec.dtype, self.spec.endian, &mut self.buf);
        let path = &self.path;
        let r = match &mut self.data {
            DataSink::Plain(w, None) => w.write_all(&self.buf),
            DataSink::Plain(_, Some(f)) => f.write_all(&self.buf),
            DataSink::Zstd(e) => e.write_all(&self.buf),
            DataSink::Gzip(e) => e.write_all(&self.buf),
        };
        r.map_err(|e| Error::io(path, e))?;
        self.slices_written += 1;
        Ok(())
    }

    /// Finishes the streams and renames every file into place. Fails if fewer
    /// slices were written than the volume has.
    pub fn finish(self) -> Result<()> {
        let path = self.path;
        if self.slices_written != self.spec.grid.dims[2] {
            return Err(Error::Other(format!(
                "{path}: internal: {} of {} slices written",
                self.slices_written, self.spec.grid.dims[2]
            )));
        }
        let io = |e| Error::io(&path, e);
        match self.data {
            DataSink::Plain(mut w, None) => w.flush().map_err(io)?,
            DataSink::Plain(_, Some(f)) => f.commit()?,
            DataSink::Zstd(e) => e.finish().map_err(io)?.commit()?,
            DataSink::Gzip(e) => e.finish().map_err(io)?.commit()?,
        }
        if let Some((mut h, text)) = self.header {
            h.write_all(text.as_bytes()).map_err(io)?;
            h.commit()?;
        }
        Ok(())
    }
}
