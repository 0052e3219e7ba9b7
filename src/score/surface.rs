//! Surface distance and folded triangles of a mesh against a [`Truth`], as a
//! [`MeshSink`] that `crease extract` tees its output into (never the whole
//! mesh: positions only, 13 bytes per vertex in RAM or a memory-mapped
//! temporary file as FINDSHARP keeps them, and each triangle scored as it
//! arrives).
//!
//! Samples: every vertex once, and on every triangle its three edge midpoints
//! and its centroid; each sample's absolute distance to the true surface in
//! voxels ([`Truth::surface_distance_voxels`]). A triangle is folded when its
//! right-hand normal points against the true outward normal at its centroid
//! ([`Truth::folded`]).

use super::truth::Truth;
use crate::error::{Error, Result};
use crate::mesh::sharp_edges::vertices::VertexStore;
use crate::mesh::MeshSink;
use serde::Serialize;
use std::path::PathBuf;

/// The surface figures of a mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SurfaceScore {
    /// Points measured: every vertex, and 3 edge midpoints + the centroid per triangle.
    pub samples: u64,
    /// Triangles scored.
    pub triangles: u64,
    /// Mean absolute distance of the samples to the true surface (voxels).
    pub distance_mean_voxels: f64,
    /// Largest one (voxels).
    pub distance_max_voxels: f64,
    /// How distances are made voxels (`world distance / smallest spacing` for a
    /// synth truth, `voxels after tau (per-axis)` for a mesh truth).
    pub distance_units: String,
    /// Triangles whose normal points against the true outward normal at their centroid.
    pub folded_triangles: u64,
    /// `folded_triangles / triangles` (0 without triangles).
    pub folded_share: f64,
    /// Zero-area triangles (no normal, not judged for folds).
    pub degenerate_triangles: u64,
}

/// The streaming accumulator (see the module comment).
pub struct SurfaceScorer<'a> {
    truth: &'a Truth,
    budget: u64,
    temp_dir: Option<PathBuf>,
    store: Option<VertexStore>,
    n_vertices: u64,
    samples: u64,
    sum: f64,
    max: f64,
    triangles: u64,
    folded: u64,
    degenerate: u64,
}

impl<'a> SurfaceScorer<'a> {
    /// A scorer against `truth` keeping positions in RAM up to `budget` bytes
    /// (else in a temporary file in `temp_dir`).
    pub fn new(truth: &'a Truth, budget: u64, temp_dir: Option<PathBuf>) -> Self {
        SurfaceScorer {
            truth,
            budget,
            temp_dir,
            store: None,
            n_vertices: 0,
            samples: 0,
            sum: 0.0,
            max: 0.0,
            triangles: 0,
            folded: 0,
            degenerate: 0,
        }
    }

    fn sample(&mut self, p: [f64; 3]) {
        let d = self.truth.surface_distance_voxels(p);
        self.samples += 1;
        self.sum += d;
        self.max = self.max.max(d);
    }

    /// The figures so far.
    pub fn score(&self) -> SurfaceScore {
        SurfaceScore {
            samples: self.samples,
            triangles: self.triangles,
            distance_mean_voxels: if self.samples > 0 {
                self.sum / self.samples as f64
            } else {
                0.0
            },
            distance_max_voxels: self.max,
            distance_units: self.truth.distance_units().to_string(),
            folded_triangles: self.folded,
            folded_share: if self.triangles > 0 {
                self.folded as f64 / self.triangles as f64
            } else {
                0.0
            },
            degenerate_triangles: self.degenerate,
        }
    }
}

impl MeshSink for SurfaceScorer<'_> {
    fn begin(&mut self, n_vertices: u64, _n_triangles: u64) -> Result<()> {
        self.store = Some(VertexStore::new(
            n_vertices,
            self.budget,
            self.temp_dir.as_deref(),
        )?);
        self.n_vertices = n_vertices;
        Ok(())
    }

    fn vertex(&mut self, pos: [f32; 3], class: u8) -> Result<()> {
        let store = self.store.as_mut().ok_or_else(not_started)?;
        store.push(pos, class)?;
        self.sample(pos.map(f64::from));
        Ok(())
    }

    fn triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let store = self.store.as_mut().ok_or_else(not_started)?;
        store.seal()?;
        let mut p = [[0.0; 3]; 3];
        let mut cls = [0u8; 3];
        for (k, &i) in t.iter().enumerate() {
            let (q, c) = store.get(i).ok_or_else(|| {
                Error::Other(format!(
                    "surface score: triangle refers to vertex {i} of {}",
                    self.n_vertices
                ))
            })?;
            p[k] = q.map(f64::from);
            cls[k] = c;
        }
        self.triangles += 1;
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            self.sample([0, 1, 2].map(|d| 0.5 * (p[a][d] + p[b][d])));
        }
        self.sample([0, 1, 2].map(|d| (p[0][d] + p[1][d] + p[2][d]) / 3.0));
        match self.truth.folded(p) {
            Some(true) => {
                self.folded += 1;
                dump_fold(t, cls);
            }
            Some(false) => {}
            None => self.degenerate += 1,
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.store = None;
        Ok(())
    }
}

/// A diagnostic for developers: with `CREASE_DUMP_FOLDS=FILE` in the
/// environment, every folded triangle is appended to FILE as its three output
/// vertex ids and their sharp classes (`tools/fold_edges.py` turns the list
/// into an edge PLY for `crease render --edges`). Best effort: a file that
/// cannot be written is skipped, the score is the same either way.
fn dump_fold(t: [u32; 3], cls: [u8; 3]) {
    use std::io::Write;
    let Some(path) = std::env::var_os("CREASE_DUMP_FOLDS") else {
        return;
    };
    let file = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path);
    if let Ok(mut f) = file {
        let _ = writeln!(
            f,
            "{} {} {} {} {} {}",
            t[0], t[1], t[2], cls[0], cls[1], cls[2]
        );
    }
}

fn not_started() -> Error {
    Error::Other("surface score: data before the mesh was started".into())
}
