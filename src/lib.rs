//! # crease
//!
//! Triangle meshes with real sharp edges and corners from CT scans: RELIABLEGRAD
//! (reliable gradients from scalar data) followed by MERGESHARP (dual contouring
//! with selection and merging of sharp vertices), after Bhattacharya, Wenger et al.,
//! "Constructing isosurfaces with sharp features from scalar data".
//!
//! Every stage streams: a volume is read as a sequence of z-slices
//! ([`grid::SliceSource`]) through sliding windows ([`grid::SliceWindow`]), so
//! memory does not grow with the number of slices.
//!
//! # The way in: [`Extractor`]
//!
//! [`Extractor`] runs the whole job of `crease extract`: a builder for the
//! isovalue (or ISO50), spacing, method, gradients, threads, memory limit,
//! temporary folder and a progress callback, run on an [`Input`] (a file in
//! any supported format, any `Read`, an in-memory [`VolumeView`] of any
//! sample type, or any slice source) into a mesh file, an in-memory [`Mesh`]
//! or any [`mesh::MeshSink`]. It returns an [`Extraction`]: the report of
//! every stage, the isovalue used, the sharp-edge graph when asked for.
//!
//! ```no_run
//! use crease::{Extractor, Input};
//! // File to file, as `crease extract scan.nhdr -o part.ply` (ISO50, all cores).
//! let run = Extractor::new().to_file(Input::path("scan.nhdr"), "part.ply")?;
//! eprintln!("isovalue {}, {} triangles", run.isovalue, run.report.mesh.triangles);
//! # Ok::<(), crease::Error>(())
//! ```
//!
//! ```
//! use crease::{Extractor, Input, VolumeView};
//! // An array to a mesh in memory: a box of 1000s in a 12³ u16 volume of 0s,
//! // its faces ramped over one voxel as a CT scan's blur leaves them.
//! let n = 12;
//! let mut data = vec![0u16; n * n * n];
//! for (i, v) in data.iter_mut().enumerate() {
//!     let p = [i % n, (i / n) % n, i / (n * n)].map(|c| (c as f32 - 5.5).abs());
//!     let d = (p[0] - 3.3).max(p[1] - 2.2).max(p[2] - 2.2);
//!     *v = (1000.0 * (0.5 - d).clamp(0.0, 1.0)) as u16;
//! }
//! let view = VolumeView::new(&data, [n, n, n])?; // x fastest, then y, then z
//! let (mesh, run) = Extractor::new().iso(500.0).to_mesh(Input::array(view))?;
//! assert_eq!(mesh.triangles.len() as u64, run.report.mesh.triangles);
//! let corners = mesh.sharp.iter().filter(|&&c| c == 2).count();
//! assert_eq!(corners, 8); // the cube's corners are mesh vertices
//! let edges = mesh.sharp_edges()?; // SELECTIVEFINDSHARP
//! assert!(!edges.is_empty());
//! # Ok::<(), crease::Error>(())
//! ```
//!
//! `examples/file_to_file.rs` and `examples/array_to_mesh.rs` are complete
//! programs; the Python package in `python/` is built on the same API.
//!
//! The other modules are the pipeline's stages, public for the tools and
//! tests that drive them one by one; their interfaces may change.
//!
//! # Layers
//!
//! Imports run one way, down this list: a module imports only from the lines
//! above its own and from the modules left of it on its line
//! (`tests/layers.rs` checks every `crate::`, `crease::` and `super::` path
//! in `src/` against this list, which it reads from here):
//!
//! ```text
//! error, geom, cleanup, output, sysinfo, workers, progress   helpers
//! grid                  the types every stage shares: Grid, SliceSource,
//!                       VolumeInfo, Dtype, SliceWindow, BitPlane
//! reach                 the old path of grid's bit planes
//! volume                the format readers and writers
//! grad                  RELIABLEGRAD
//! dmc                   Dual Marching Cubes
//! sharp                 vertex positions, corner completion, selection
//! mesh                  chunk store, final pass, writers, sharp edges
//! synth                 test volumes and their ground truth
//! score                 graph and mesh measured against a truth
//! render                `crease render`
//! pipeline              the passes wired together
//! api                   Extractor, Input, Mesh
//! cli                   the command line
//! main                  the binary (src/main.rs)
//! ```
//!
//! [`grid`]'s types are re-exported at their old paths (`volume::Grid`,
//! `volume::SliceWindow`, `reach::BitPlane`, ...) for code written before
//! they moved.

pub mod api;
#[doc(hidden)] // the binary's signal and out-of-memory handling, not API
pub mod cleanup;
pub mod dmc;
pub mod error;
pub(crate) mod geom;
pub mod grad;
pub mod grid;
pub mod mesh;
pub mod output;
pub mod pipeline;
pub mod progress;
pub mod reach;
pub mod render;
pub mod score;
pub mod sharp;
pub mod synth;
#[doc(hidden)] // peak RSS for the binary's reports, not API
pub mod sysinfo;
pub mod volume;
mod workers;

pub use api::{Extraction, Extractor, Input, Mesh, ProgressEvent, Sample, Stage, VolumeView};
pub use error::{Error, Result};
pub use grad::GradientMode;
pub use grid::{Dtype, Endian};
pub use pipeline::{ExtractReport, Method};
pub use progress::ProgressMode;
