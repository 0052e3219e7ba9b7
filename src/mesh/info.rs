//! What `crease info` says about a mesh file: counts, bounding box, MERGESHARP
//! class counts, and whether the mesh is closed and manifold — streamed in
//! bounded memory, however large the mesh.
//!
//! In: a vertex-then-triangle stream (a [`PlyReader`], or any [`MeshSink`]
//! producer: [`MeshInspector`] is one). Out: a [`MeshSummary`].
//!
//! **Edges** are counted with FINDSHARP's edge table (`sharp_edges/table.rs`):
//! three half-edges per triangle, keyed by vertex pair, hash-partitioned and
//! spilled to zstd blocks on disk so that one partition fits the memory budget,
//! then grouped partition by partition. Each group is one mesh edge:
//!
//! ```text
//!  faces on the edge   1 → boundary      2 → interior      ≥ 3 → non-manifold
//!  interior edge: the two faces run it a→b and b→a → consistent, else an orientation flip
//! ```
//!
//! **Closed**: the mesh has triangles and every edge has exactly two faces (no
//! boundary, no non-manifold edge). **Manifold** (edge-manifold and oriented):
//! no edge has more than two faces and every interior edge is traversed once in
//! each direction. Vertices where two sheets touch at a single point (a "bow
//! tie") are not detected: that needs the fan around every vertex.
//!
//! **Degenerate triangles**: a repeated vertex index (their edges are not
//! entered, as in FINDSHARP) or zero area (edges entered; no normal).
//!
//! Vertex positions are needed for the area test and are held like FINDSHARP
//! holds them: in RAM (13 bytes per vertex) when that fits half the budget,
//! else in a memory-mapped temporary file.

use super::sharp_edges::table::{HalfEdge, HalfEdgeTable, FLAG_FORWARD, PLAIN_BYTES};
use super::sharp_edges::vertices::{VertexStore, RAM_BYTES_PER_VERTEX};
use super::sharp_edges::{face_normal, DEFAULT_MEMORY_BUDGET};
use super::{MeshSink, PlyReader, CLASS_CORNER, CLASS_EDGE, CLASS_SMOOTH, MAX_VERTICES};
use crate::error::{Error, Result};
use serde::Serialize;
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// The mesh extensions `crease info` treats as meshes (not volumes).
pub(crate) const MESH_EXTENSIONS: [&str; 5] = ["ply", "off", "obj", "stl", "vtp"];
/// The mesh extensions [`inspect_mesh_file`] can read.
pub(crate) const READABLE_EXTENSIONS: [&str; 1] = ["ply"];

/// True if `path`'s extension (case-insensitive) is a mesh format.
pub(crate) fn is_mesh_path(path: &Path) -> bool {
    let ext = extension(path);
    MESH_EXTENSIONS.contains(&ext.as_str())
}

fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Memory and temporary files of an inspection.
#[derive(Clone, Debug)]
pub struct InspectParams {
    /// Bytes of memory for vertex positions and the edge table together.
    pub memory_budget: u64,
    /// Where spill files go (the system temporary directory when `None`).
    pub temp_dir: Option<PathBuf>,
}

impl Default for InspectParams {
    fn default() -> Self {
        InspectParams {
            memory_budget: DEFAULT_MEMORY_BUDGET,
            temp_dir: None,
        }
    }
}

/// The axis-aligned bounding box of the vertices, in world units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BoundingBox {
    /// Smallest x, y, z.
    pub min: [f32; 3],
    /// Largest x, y, z.
    pub max: [f32; 3],
}

impl BoundingBox {
    /// The box's extent per axis.
    pub fn size(&self) -> [f32; 3] {
        [0, 1, 2].map(|k| self.max[k] - self.min[k])
    }

    fn grow(b: Option<Self>, p: [f32; 3]) -> Option<Self> {
        if !p.iter().all(|c| c.is_finite()) {
            return b;
        }
        Some(match b {
            None => BoundingBox { min: p, max: p },
            Some(b) => BoundingBox {
                min: [0, 1, 2].map(|k| b.min[k].min(p[k])),
                max: [0, 1, 2].map(|k| b.max[k].max(p[k])),
            },
        })
    }
}

/// Vertices per MERGESHARP class (the PLY `sharp` property).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ClassCounts {
    /// Class 0.
    pub smooth: u64,
    /// Class 1: on a sharp edge.
    pub edge: u64,
    /// Class 2: sharp corner.
    pub corner: u64,
    /// Any other value (not written by crease).
    pub other: u64,
}

/// What [`MeshInspector`] found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MeshSummary {
    /// Vertices.
    pub vertices: u64,
    /// Triangles (PLY polygons fan-split, as every crease tool reads them).
    pub triangles: u64,
    /// Bounding box of the vertices (`None` without finite vertices).
    pub bounding_box: Option<BoundingBox>,
    /// Class counts, when the mesh carries the `sharp` flag.
    pub sharp: Option<ClassCounts>,
    /// Distinct edges.
    pub edges: u64,
    /// Edges of exactly one triangle.
    pub boundary_edges: u64,
    /// Edges of more than two triangles.
    pub non_manifold_edges: u64,
    /// Two-triangle edges both triangles run the same way (orientation flips).
    pub inconsistent_edges: u64,
    /// Triangles with a repeated vertex or zero area.
    pub degenerate_triangles: u64,
    /// Triangles with a repeated vertex (a subset of `degenerate_triangles`).
    pub repeated_vertex_triangles: u64,
    /// Every edge has exactly two triangles (and there are triangles).
    pub closed: bool,
    /// No edge has more than two triangles and orientation is consistent.
    pub manifold: bool,
}

/// Streams a mesh and summarises it; use it as a [`MeshSink`] or through
/// [`inspect_ply`].
pub struct MeshInspector {
    params: InspectParams,
    vertices: Option<VertexStore>,
    table: Option<HalfEdgeTable>,
    classes: ClassCounts,
    announced: Option<(u64, u64)>,
    summary: MeshSummary,
}

impl MeshInspector {
    /// An inspector with `params`.
    pub fn new(params: InspectParams) -> Self {
        MeshInspector {
            params,
            vertices: None,
            table: None,
            classes: ClassCounts::default(),
            announced: None,
            summary: MeshSummary::default(),
        }
    }

    /// Starts a mesh of exactly `n_vertices` vertices and about
    /// `expected_triangles` triangles (sizes the stores).
    pub fn start(&mut self, n_vertices: u64, expected_triangles: u64) -> Result<()> {
        if self.vertices.is_some() {
            return Err(Error::Other("mesh inspection started twice".into()));
        }
        if n_vertices > MAX_VERTICES {
            return Err(super::too_many_vertices(n_vertices));
        }
        let budget = self.params.memory_budget;
        let dir = self.params.temp_dir.as_deref();
        let store = VertexStore::new(n_vertices, budget / 2, dir)?;
        let table_budget = if store.in_ram() {
            budget - n_vertices * RAM_BYTES_PER_VERTEX
        } else {
            budget
        };
        // No half-edge carries a normal here.
        self.table = Some(HalfEdgeTable::new(
            expected_triangles.saturating_mul(3 * PLAIN_BYTES),
            table_budget,
            dir,
            1,
        ));
        self.vertices = Some(store);
        Ok(())
    }

    /// Adds the next vertex.
    pub fn add_vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        let store = self.vertices.as_mut().ok_or_else(not_started)?;
        store.push(pos, class)?;
        self.summary.vertices += 1;
        self.summary.bounding_box = BoundingBox::grow(self.summary.bounding_box, pos);
        match class {
            CLASS_SMOOTH => self.classes.smooth += 1,
            CLASS_EDGE => self.classes.edge += 1,
            CLASS_CORNER => self.classes.corner += 1,
            _ => self.classes.other += 1,
        }
        Ok(())
    }

    /// Adds the next triangle.
    pub fn add_triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let store = self.vertices.as_mut().ok_or_else(not_started)?;
        store.seal()?;
        let table = self.table.as_mut().ok_or_else(not_started)?;
        let index = self.summary.triangles;
        self.summary.triangles += 1;
        let mut p = [[0f32; 3]; 3];
        for (p, &i) in p.iter_mut().zip(&t) {
            *p = store.get(i).map(|v| v.0).ok_or_else(|| {
                Error::Other(format!(
                    "triangle {index} refers to vertex {i}, but the mesh has {} vertices",
                    store.len()
                ))
            })?;
        }
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            self.summary.degenerate_triangles += 1;
            self.summary.repeated_vertex_triangles += 1;
            return Ok(());
        }
        if face_normal(p).is_none() {
            self.summary.degenerate_triangles += 1;
        }
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let (lo, hi) = (a.min(b), a.max(b));
            table.push(HalfEdge {
                key: (u64::from(lo) << 32) | u64::from(hi),
                normal: [0.0; 3],
                flags: if a < b { FLAG_FORWARD } else { 0 },
            })?;
        }
        Ok(())
    }

    /// Groups the edges and returns the summary; `has_sharp` says whether the
    /// class counts mean anything (the mesh has the `sharp` property).
    pub fn finish_summary(&mut self, has_sharp: bool) -> Result<MeshSummary> {
        let mut store = self.vertices.take().ok_or_else(not_started)?;
        store.seal()?;
        let table = self.table.take().ok_or_else(not_started)?;
        let s = &mut self.summary;
        table.process(&mut |g| {
            s.edges += 1;
            match g {
                [_] => s.boundary_edges += 1,
                [a, b] => {
                    if (a.flags & FLAG_FORWARD) == (b.flags & FLAG_FORWARD) {
                        s.inconsistent_edges += 1;
                    }
                }
                _ => s.non_manifold_edges += 1,
            }
        })?;
        s.closed = s.triangles > 0 && s.boundary_edges == 0 && s.non_manifold_edges == 0;
        s.manifold = s.non_manifold_edges == 0 && s.inconsistent_edges == 0;
        s.sharp = has_sharp.then_some(self.classes);
        Ok(std::mem::take(&mut self.summary))
    }
}

fn not_started() -> Error {
    Error::Other("mesh inspection: vertices or triangles before the mesh was started".into())
}

impl MeshSink for MeshInspector {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.start(n_vertices, n_triangles)?;
        self.announced = Some((n_vertices, n_triangles));
        Ok(())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.add_vertex(pos, class)
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.add_triangle(t)
    }

    /// Checks the announced counts arrived; the summary is then taken with
    /// [`finish_summary`](Self::finish_summary).
    fn finish(&mut self) -> Result<()> {
        let got = (self.summary.vertices, self.summary.triangles);
        match self.announced {
            Some(a) if a == got => Ok(()),
            Some((v, t)) => Err(Error::Other(format!(
                "mesh inspection: {} of {v} vertices and {} of {t} triangles arrived",
                got.0, got.1
            ))),
            None => Err(not_started()),
        }
    }
}

/// Summarises a PLY file read as a stream.
pub fn inspect_ply<R: BufRead>(
    reader: &mut PlyReader<R>,
    params: &InspectParams,
) -> Result<MeshSummary> {
    let mut m = MeshInspector::new(params.clone());
    m.start(reader.n_vertices(), reader.n_faces())?;
    while let Some(v) = reader.next_vertex()? {
        m.add_vertex(v.pos, v.sharp)?;
    }
    while let Some(t) = reader.next_triangle()? {
        m.add_triangle(t)?;
    }
    m.finish_summary(reader.has_sharp())
}

/// Summarises the mesh file `path`, chosen by extension. Formats crease writes
/// but cannot read back are an [`Error::Usage`] that says so.
pub(crate) fn inspect_mesh_file(path: &Path, params: &InspectParams) -> Result<MeshSummary> {
    match extension(path).as_str() {
        "ply" => inspect_ply(&mut PlyReader::open(path)?, params),
        ext => Err(Error::Usage(format!(
            "{}: crease cannot read .{ext} meshes (it writes them); mesh info reads {} — \
             the reference format that `crease extract -o MESH.ply` writes",
            path.display(),
            READABLE_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(verts: &[[f32; 3]], tris: &[[u32; 3]], budget: u64) -> MeshSummary {
        let mut m = MeshInspector::new(InspectParams {
            memory_budget: budget,
            temp_dir: None,
        });
        m.begin(verts.len() as u64, tris.len() as u64).unwrap();
        for (k, v) in verts.iter().enumerate() {
            m.vertex(*v, (k % 3) as u8).unwrap();
        }
        for t in tris {
            m.triangle(*t).unwrap();
        }
        m.finish().unwrap();
        m.finish_summary(true).unwrap()
    }

    const TETRA: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    const TETRA_FACES: [[u32; 3]; 4] = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];

    #[test]
    fn a_tetrahedron_is_closed_and_manifold_in_any_budget() {
        for budget in [1 << 20, 0] {
            let s = summary(&TETRA, &TETRA_FACES, budget);
            assert_eq!((s.vertices, s.triangles, s.edges), (4, 4, 6));
            assert!(s.closed && s.manifold, "{s:?}");
            assert_eq!(
                s.bounding_box,
                Some(BoundingBox {
                    min: [0.0; 3],
                    max: [1.0; 3]
                })
            );
            let c = s.sharp.unwrap();
            assert_eq!((c.smooth, c.edge, c.corner), (2, 1, 1));
        }
    }

    #[test]
    fn holes_flips_and_fins_are_counted() {
        let open = summary(&TETRA, &TETRA_FACES[..3], 1 << 20);
        assert!(!open.closed && open.manifold);
        assert_eq!(open.boundary_edges, 3);
        let mut flipped = TETRA_FACES;
        flipped[3] = [1, 3, 2];
        let f = summary(&TETRA, &flipped, 1 << 20);
        assert!(f.closed && !f.manifold);
        assert_eq!(f.inconsistent_edges, 3);
        let mut verts = TETRA.to_vec();
        verts.push([1.0, 1.0, 1.0]);
        let mut fin = TETRA_FACES.to_vec();
        fin.push([0, 1, 4]);
        fin.push([2, 2, 3]);
        let n = summary(&verts, &fin, 1 << 20);
        assert_eq!(n.non_manifold_edges, 1);
        assert_eq!(
            (n.degenerate_triangles, n.repeated_vertex_triangles),
            (1, 1)
        );
        assert!(!n.closed && !n.manifold);
    }

    #[test]
    fn unreadable_formats_say_so() {
        match inspect_mesh_file(Path::new("part.stl"), &InspectParams::default()) {
            Err(Error::Usage(m)) => assert!(m.contains("cannot read .stl") && m.contains(".ply")),
            other => panic!("{other:?}"),
        }
        assert!(is_mesh_path(Path::new("a.VTP")) && !is_mesh_path(Path::new("a.nhdr")));
    }
}
