//! [`Mesh`]: an extracted mesh held in memory.

use crate::error::{Error, Result};
use crate::mesh::sharp_edges::{SharpEdgeFinder, SharpEdgeParams, SharpGraph};
use crate::mesh::{create_writer_with, MeshSink, WriterOptions, MAX_VERTICES};
use std::path::Path;

/// A triangle mesh in memory, as [`Extractor::to_mesh`](super::Extractor::to_mesh)
/// returns it: the same vertices and triangles, in the same order, that
/// [`Extractor::to_file`](super::Extractor::to_file) writes.
///
/// Positions are world coordinates `(x, y, z)`: sample `(i, j, k)` of the
/// volume sits at `origin + (i·sx, j·sy, k·sz)`. Triangles are oriented with
/// the right-hand normal pointing from the ≥ isovalue side to the < side
/// (outward for a bright object on a dark background).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, world units.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as three indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// MERGESHARP's class of each vertex: 0 smooth, 1 on a sharp edge, 2 a
    /// corner ([`CLASS_SMOOTH`](crate::mesh::CLASS_SMOOTH), ...); the PLY
    /// `sharp` property.
    pub sharp: Vec<u8>,
}

impl Mesh {
    /// Checks that `sharp` has one class per vertex, every class is 0, 1 or
    /// 2 and every triangle index names a vertex.
    pub fn validate(&self) -> Result<()> {
        let n = self.vertices.len();
        if self.sharp.len() != n {
            return Err(Error::Usage(format!(
                "mesh: {} sharp classes for {n} vertices",
                self.sharp.len()
            )));
        }
        if n as u64 > MAX_VERTICES {
            return Err(crate::mesh::too_many_vertices(n as u64));
        }
        if let Some(c) = self.sharp.iter().find(|&&c| c > 2) {
            return Err(Error::Usage(format!(
                "mesh: sharp class {c}: classes are 0 (smooth), 1 (edge) and 2 (corner)"
            )));
        }
        for (i, t) in self.triangles.iter().enumerate() {
            if let Some(v) = t.iter().find(|&&v| v as usize >= n) {
                return Err(Error::Usage(format!(
                    "mesh: triangle {i} uses vertex {v}, but the mesh has {n} vertices"
                )));
            }
        }
        Ok(())
    }

    /// Streams the mesh into any [`MeshSink`] (`begin`, every vertex, every
    /// triangle, `finish`).
    pub fn write_to(&self, sink: &mut dyn MeshSink) -> Result<()> {
        self.validate()?;
        sink.begin(self.vertices.len() as u64, self.triangles.len() as u64)?;
        for (&p, &c) in self.vertices.iter().zip(&self.sharp) {
            sink.vertex(p, c)?;
        }
        for &t in &self.triangles {
            sink.triangle(t)?;
        }
        sink.finish()
    }

    /// Writes the mesh to `path` in the format of its extension (`.ply` with
    /// the `sharp` property, `.vtp`, `.stl`, `.off`, `.obj`), atomically: the
    /// file appears complete or not at all.
    ///
    /// ```
    /// let mesh = crease::Mesh {
    ///     vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    ///     triangles: vec![[0, 1, 2]],
    ///     sharp: vec![0, 1, 2],
    /// };
    /// let dir = tempfile::tempdir()?;
    /// mesh.save(dir.path().join("t.ply"))?;
    /// assert!(mesh.save(dir.path().join("t.xyz")).is_err()); // unknown format
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.save_with(path, &WriterOptions::default())
    }

    /// [`Mesh::save`] with the writers' options (STL solid name, spool folder).
    pub fn save_with(&self, path: impl AsRef<Path>, options: &WriterOptions) -> Result<()> {
        self.validate()?;
        let mut sink = create_writer_with(path.as_ref(), options)?;
        self.write_to(sink.as_mut())
    }

    /// FINDSHARP or SELECTIVEFINDSHARP (paper Section 7) with `params`: the
    /// sharp-edge graph, as `crease edges` computes it.
    pub fn sharp_graph(&self, params: &SharpEdgeParams) -> Result<SharpGraph> {
        let mut finder = SharpEdgeFinder::new(params.clone())?;
        self.write_to(&mut finder)?;
        finder
            .take_graph()
            .ok_or_else(|| Error::Other("FINDSHARP: no graph after finish".into()))
    }

    /// The sharp edges of SELECTIVEFINDSHARP at the paper's 140° (the edges
    /// `crease extract --edges` writes), as pairs of vertex indices of this
    /// mesh, lower first, sorted.
    ///
    /// ```
    /// // Two triangles folded at a right angle along the edge 0–1, whose ends
    /// // MERGESHARP classed sharp.
    /// let mesh = crease::Mesh {
    ///     vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    ///     triangles: vec![[0, 1, 2], [1, 0, 3]],
    ///     sharp: vec![1, 1, 0, 0],
    /// };
    /// assert_eq!(mesh.sharp_edges()?, vec![[0, 1]]);
    /// # Ok::<(), crease::Error>(())
    /// ```
    pub fn sharp_edges(&self) -> Result<Vec<[u32; 2]>> {
        let g = self.sharp_graph(&SharpEdgeParams::default())?;
        Ok(graph_edges_as_mesh_ids(&g))
    }
}

/// A graph's edges in the ids of the mesh it was found on.
pub fn graph_edges_as_mesh_ids(g: &SharpGraph) -> Vec<[u32; 2]> {
    g.edges
        .iter()
        .map(|&[a, b]| [g.source_ids[a as usize], g.source_ids[b as usize]])
        .collect()
}

/// Fills a [`Mesh`] as a [`MeshSink`], checking the announced counts.
#[derive(Default)]
pub(super) struct MeshBuilder {
    pub(super) mesh: Mesh,
    counts: crate::mesh::SinkCounts,
}

impl MeshSink for MeshBuilder {
    fn begin(&mut self, n_vertices: u64, n_triangles: u64) -> Result<()> {
        self.counts
            .begin(Path::new("mesh"), n_vertices, n_triangles)?;
        let reserve = |what: &str| {
            Error::Other(format!(
                "cannot allocate the in-memory mesh's {what} ({n_vertices} vertices, \
                 {n_triangles} triangles): write it to a file instead"
            ))
        };
        let (nv, nt) = (n_vertices as usize, n_triangles as usize);
        let m = &mut self.mesh;
        m.vertices
            .try_reserve_exact(nv)
            .map_err(|_| reserve("vertices"))?;
        m.sharp
            .try_reserve_exact(nv)
            .map_err(|_| reserve("classes"))?;
        m.triangles
            .try_reserve_exact(nt)
            .map_err(|_| reserve("triangles"))?;
        Ok(())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        self.counts.vertex(Path::new("mesh"))?;
        self.mesh.vertices.push(pos);
        self.mesh.sharp.push(class);
        Ok(())
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        self.counts.triangle(Path::new("mesh"), t)?;
        self.mesh.triangles.push(t);
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.counts.finish(Path::new("mesh"))
    }
}
