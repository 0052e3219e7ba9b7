//! VTK XML PolyData (`.vtp`) writer: the mesh as ParaView reads it, with the
//! MERGESHARP class as point data (architecture §3: ParaView's PLY reader drops
//! custom vertex properties, so this is how the `sharp` flags reach ParaView).
//!
//! ```text
//! <VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">
//!  <PolyData><Piece NumberOfPoints="N" NumberOfPolys="M" …>
//!   <PointData Scalars="sharp"> UInt8 "sharp"                 offset = 8+12N
//!   <Points>  Float32 × 3 "Points"                            offset = 0
//!   <Polys>   Int32|Int64 "connectivity" (3 per triangle)     offset = 16+13N
//!             Int32|Int64 "offsets" (3, 6, 9, …)              offset = 24+13N+3Ms
//!  </Piece></PolyData>
//!  <AppendedData encoding="raw">_[u64 12N][points][u64 N][sharp][u64 3Ms][conn][u64 Ms][offsets]
//! ```
//!
//! All binary data live in one appended raw section, each array a block of a
//! UInt64 byte count followed by the bytes. [`MeshSink::begin`] gives the exact
//! counts, so every offset is known before the first byte and the file streams
//! front to back: positions go straight to the file as vertices arrive, the
//! `sharp` byte of each vertex is spooled to a temporary file (1 byte per
//! vertex; it must follow all positions) and copied in when the first triangle
//! arrives, the connectivity streams, and the offsets are generated at the end.
//! Nothing of the mesh is held in memory. The cell arrays are Int32 when every
//! offset fits (up to 715 million triangles), Int64 beyond.
//!
//! The sharp-edge `.vtp` of [`super::sharp_edges`] uses the same layout
//! helpers (`header`, `block_header`, `FOOTER`) with `Lines` cells.

use super::scratch::Spool;
use super::{MeshFile, MeshSink};
use crate::error::Result;
use std::path::{Path, PathBuf};

/// The text after the appended data.
pub(crate) const FOOTER: &str = "\n  </AppendedData>\n</VTKFile>\n";

/// Where an array sits in the XML.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Section {
    /// `<PointData>`: one value (or tuple) per point.
    PointData,
    /// `<Points>`: the coordinates.
    Points,
    /// `<Polys>` or `<Lines>`: connectivity and offsets.
    Cells,
}

/// The kind of cells a piece holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum CellKind {
    /// Polylines (the sharp-edge graph: 2-point lines).
    Lines,
    /// Polygons (the mesh: triangles).
    Polys,
}

/// One array of the appended section, in data order.
#[derive(Clone, Debug)]
pub(crate) struct Array {
    /// Where it sits in the XML.
    pub section: Section,
    /// VTK type name (`Float32`, `UInt8`, `Int32`, `Int64`).
    pub vtk_type: &'static str,
    /// The array's name.
    pub name: &'static str,
    /// Components per tuple.
    pub components: u32,
    /// Its length in bytes (without the block header).
    pub bytes: u64,
}

impl Array {
    /// An appended array of `components` × `vtk_type` taking `bytes` bytes.
    pub(crate) fn new(
        section: Section,
        vtk_type: &'static str,
        name: &'static str,
        components: u32,
        bytes: u64,
    ) -> Self {
        Array {
            section,
            vtk_type,
            name,
            components,
            bytes,
        }
    }
}

/// Integer type of connectivity and offsets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum IndexType {
    /// `Int32`.
    I32,
    /// `Int64`.
    I64,
}

impl IndexType {
    /// The narrowest type holding every value up to `max`.
    pub(crate) fn for_max(max: u64) -> Self {
        if max <= i32::MAX as u64 {
            IndexType::I32
        } else {
            IndexType::I64
        }
    }

    /// The VTK type name.
    pub(crate) fn name(self) -> &'static str {
        match self {
            IndexType::I32 => "Int32",
            IndexType::I64 => "Int64",
        }
    }

    /// Bytes per value.
    pub(crate) fn size(self) -> u64 {
        match self {
            IndexType::I32 => 4,
            IndexType::I64 => 8,
        }
    }

    /// Appends `v` little endian (callers keep `v` within [`for_max`](Self::for_max)).
    pub(crate) fn put(self, v: u64, out: &mut Vec<u8>) {
        match self {
            IndexType::I32 => out.extend_from_slice(&(v as u32).to_le_bytes()),
            IndexType::I64 => out.extend_from_slice(&v.to_le_bytes()),
        }
    }
}

/// The block header of an appended array: its byte count as UInt64.
pub(crate) fn block_header(bytes: u64) -> [u8; 8] {
    bytes.to_le_bytes()
}

/// The XML up to and including the `_` that opens the appended data, for a
/// piece of `n_points` points and `n_cells` cells of `kind`, whose appended
/// arrays are `arrays` in data order (their offsets follow from the sizes).
pub(crate) fn header(
    comment: &str,
    n_points: u64,
    kind: CellKind,
    n_cells: u64,
    arrays: &[Array],
) -> String {
    let mut offsets = Vec::with_capacity(arrays.len());
    let mut at = 0u64;
    for a in arrays {
        offsets.push(at);
        at += 8 + a.bytes;
    }
    let (n_lines, n_polys, tag) = match kind {
        CellKind::Lines => (n_cells, 0, "Lines"),
        CellKind::Polys => (0, n_cells, "Polys"),
    };
    let section = |s: Section| -> String {
        arrays
            .iter()
            .zip(&offsets)
            .filter(|(a, _)| a.section == s)
            .map(|(a, off)| {
                let comps = if a.components > 1 {
                    format!(" NumberOfComponents=\"{}\"", a.components)
                } else {
                    String::new()
                };
                format!(
                    "        <DataArray type=\"{}\" Name=\"{}\"{comps} format=\"appended\" offset=\"{off}\"/>\n",
                    a.vtk_type, a.name
                )
            })
            .collect()
    };
    let scalars = arrays
        .iter()
        .find(|a| a.section == Section::PointData)
        .map(|a| format!(" Scalars=\"{}\"", a.name))
        .unwrap_or_default();
    format!(
        "<?xml version=\"1.0\"?>\n<!-- {} -->\n\
         <VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
         \x20 <PolyData>\n\
         \x20   <Piece NumberOfPoints=\"{n_points}\" NumberOfVerts=\"0\" NumberOfLines=\"{n_lines}\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"{n_polys}\">\n\
         \x20     <PointData{scalars}>\n{}\x20     </PointData>\n\
         \x20     <Points>\n{}\x20     </Points>\n\
         \x20     <{tag}>\n{}\x20     </{tag}>\n\
         \x20   </Piece>\n\
         \x20 </PolyData>\n\
         \x20 <AppendedData encoding=\"raw\">\n   _",
        comment.replace("--", "- -"),
        section(Section::PointData),
        section(Section::Points),
        section(Section::Cells),
    )
}

/// Streams a mesh into a `.vtp` file (VTK XML PolyData, appended raw binary)
/// with the `sharp` class as UInt8 point data.
pub(crate) struct VtpWriter {
    file: MeshFile,
    temp_dir: Option<PathBuf>,
    /// The `sharp` bytes until all positions are written (`None` before
    /// `begin` and after they were copied into the file).
    sharp: Option<Spool>,
    index: IndexType,
    n_vertices: u64,
    n_triangles: u64,
    begun: bool,
    cells_started: bool,
    buf: Vec<u8>,
}

impl VtpWriter {
    /// Starts writing `path` (under a temporary name until [`MeshSink::finish`]);
    /// the `sharp` spool goes to `temp_dir` (the system temporary directory when `None`).
    pub fn create(path: &Path, temp_dir: Option<&Path>) -> Result<Self> {
        Ok(VtpWriter {
            file: MeshFile::create(path)?,
            temp_dir: temp_dir.map(Path::to_path_buf),
            sharp: None,
            index: IndexType::I32,
            n_vertices: 0,
            n_triangles: 0,
            begun: false,
            cells_started: false,
            buf: Vec::with_capacity(24),
        })
    }

    /// The appended arrays of a mesh of `n` vertices and `m` triangles.
    fn arrays(&self, n: u64, m: u64) -> [Array; 4] {
        let s = self.index.size();
        let arr = Array::new;
        [
            arr(Section::Points, "Float32", "Points", 3, 12 * n),
            arr(Section::PointData, "UInt8", "sharp", 1, n),
            arr(
                Section::Cells,
                self.index.name(),
                "connectivity",
                1,
                3 * m * s,
            ),
            arr(Section::Cells, self.index.name(), "offsets", 1, m * s),
        ]
    }

    /// After the last vertex: copies the spooled `sharp` bytes in and opens the
    /// connectivity block.
    fn start_cells(&mut self) -> Result<()> {
        if self.cells_started {
            return Ok(());
        }
        self.cells_started = true;
        let n = self.n_vertices;
        self.file.write_all(&block_header(n))?;
        if let Some(mut spool) = self.sharp.take() {
            spool.seal()?;
            self.file.write_all(spool.bytes())?;
        }
        let conn = 3 * self.n_triangles * self.index.size();
        self.file.write_all(&block_header(conn))
    }

    /// The offsets block (3, 6, 9, …) and the closing XML.
    fn write_tail(&mut self) -> Result<()> {
        let m = self.n_triangles;
        self.file.write_all(&block_header(m * self.index.size()))?;
        let mut chunk = Vec::with_capacity(1 << 16);
        for k in 1..=m {
            self.index.put(3 * k, &mut chunk);
            if chunk.len() >= (1 << 16) - 8 {
                self.file.write_all(&chunk)?;
                chunk.clear();
            }
        }
        self.file.write_all(&chunk)?;
        self.file.write_all(FOOTER.as_bytes())
    }
}

impl MeshSink for VtpWriter {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.file.begin(n_vertices, n_triangles)?;
        self.begun = true;
        self.n_vertices = n_vertices;
        self.n_triangles = n_triangles;
        self.index = IndexType::for_max(n_triangles.saturating_mul(3));
        self.sharp = Some(Spool::create(self.temp_dir.as_deref(), "vtp-sharp")?);
        let comment = format!(
            "written by crease {}: {n_vertices} vertices, {n_triangles} triangles; \
             point data sharp: 0 smooth, 1 on a sharp edge, 2 sharp corner",
            env!("CARGO_PKG_VERSION")
        );
        let arrays = self.arrays(n_vertices, n_triangles);
        let text = header(&comment, n_vertices, CellKind::Polys, n_triangles, &arrays);
        self.file.write_all(text.as_bytes())?;
        self.file.write_all(&block_header(12 * n_vertices))
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.file.vertex()?;
        let mut rec = [0u8; 12];
        for (chunk, c) in rec.chunks_exact_mut(4).zip(pos) {
            chunk.copy_from_slice(&c.to_le_bytes());
        }
        self.file.write_all(&rec)?;
        match self.sharp.as_mut() {
            Some(s) => s.append(&[class]),
            None => Ok(()),
        }
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.file.triangle(t)?;
        self.start_cells()?;
        self.buf.clear();
        for i in t {
            self.index.put(u64::from(i), &mut self.buf);
        }
        let buf = std::mem::take(&mut self.buf);
        let r = self.file.write_all(&buf);
        self.buf = buf;
        r
    }

    fn finish(&mut self) -> Result<()> {
        if self.begun && self.file.file.is_some() {
            // Counts are checked by `file.finish`; an incomplete file is
            // written to its temporary name and never committed.
            self.start_cells()?;
            self.write_tail()?;
        }
        self.file.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_follow_block_sizes_and_index_type_widens() {
        let arrays = [
            Array {
                section: Section::Points,
                vtk_type: "Float32",
                name: "Points",
                components: 3,
                bytes: 36,
            },
            Array {
                section: Section::PointData,
                vtk_type: "UInt8",
                name: "sharp",
                components: 1,
                bytes: 3,
            },
        ];
        let h = header("a -- b", 3, CellKind::Polys, 1, &arrays);
        assert!(
            h.contains("Name=\"Points\" NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"")
        );
        assert!(h.contains("Name=\"sharp\" format=\"appended\" offset=\"44\""));
        assert!(h.contains("<PointData Scalars=\"sharp\">"));
        assert!(h.contains("<!-- a - - b -->"));
        assert!(h.ends_with('_'));
        assert_eq!(IndexType::for_max(i32::MAX as u64), IndexType::I32);
        assert_eq!(IndexType::for_max(i32::MAX as u64 + 1), IndexType::I64);
        let mut v = Vec::new();
        IndexType::I64.put(1 << 40, &mut v);
        assert_eq!(v, (1u64 << 40).to_le_bytes());
    }
}
