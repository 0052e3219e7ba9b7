//! # crease
//!
//! Triangle meshes with real sharp edges and corners from CT scans: RELIABLEGRAD
//! (reliable gradients from scalar data) followed by MERGESHARP (dual contouring
//! with selection and merging of sharp vertices), after Bhattacharya, Wenger et al.,
//! "Constructing isosurfaces with sharp features from scalar data".
//!
//! Every stage streams: a volume is read as a sequence of z-slices
//! ([`SliceSource`]) through sliding windows (`grid::SliceWindow`), so
//! memory does not grow with the number of slices.
//!
//! # The way in: [`Extractor`]
//!
//! [`Extractor`] runs the whole job of `crease extract`: a builder for the
//! isovalue (or ISO50), spacing, method, gradients, threads, memory limit,
//! temporary folder and a progress callback, run on an [`Input`] (a file in
//! any supported format, any `Read`, an in-memory [`VolumeView`] of any
//! sample type, or any slice source) into a mesh file, an in-memory [`Mesh`]
//! or any [`MeshSink`]. It returns an [`Extraction`]: the report of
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
//! # What is public, and why
//!
//! The API is the items on this page: [`Extractor`] and what its methods take
//! and return ([`Input`], [`VolumeView`], [`Sample`], [`Mesh`],
//! [`Extraction`], [`Error`]), the report types ([`ExtractReport`],
//! [`GradStats`], [`SelectStats`], [`MeshCounts`], [`Timings`], [`StageRss`],
//! [`SharpGraph`], [`DegreeCounts`], [`MeshEdgeStats`]), the parameter types
//! its builder accepts ([`ExtractParams`], [`GradParams`], [`PositionParams`],
//! [`SelectParams`], [`RepairParams`], [`SharpEdgeParams`] and their enums),
//! and the two traits a caller implements to bring its own input or output
//! ([`SliceSource`], with [`VolumeInfo`] and [`Grid`]; [`MeshSink`]).
//!
//! The stage modules (`volume`, `grad`, `dmc`, `sharp`, `mesh`, `synth`,
//! `score`, `render`, `pipeline`, ...) are `#[doc(hidden)]`: the integration
//! tests, benches, fuzz targets and the Python crate drive the stages one by
//! one through them, so they stay reachable, but their interfaces change
//! with the algorithms and are not API. Inside them, what no code outside
//! the crate names is `pub(crate)`, except where a public signature or doc
//! link names it; `dmc`, `grad`, `sharp`, `render` and `score` still have
//! `pub` items that only their unit tests or the CLI's own `pub` signatures
//! use (left for the passes that refactor those modules).
//!
//! **The command line is in the library**, as the hidden module `cli`;
//! `src/main.rs` only installs the signal and out-of-memory handlers and
//! calls `cli::run`. The subcommands other than `extract` (`info`, `synth`,
//! `compare`, `edges`, `render`, `deviation`, `follow`, ...) are tools built
//! on stage internals (volume statistics, padding, the renderer, the truth
//! scores); making all of those stable API for the binary's sake would freeze
//! the internals, while a crate-internal CLI reaches them as `pub(crate)`
//! items. `crease extract` itself runs through [`Extractor`], as a library
//! user would.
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

#[doc(hidden)] // reached through the re-exports below; `api::file_sink` for the CLI
pub mod api;
#[doc(hidden)] // the binary's signal and out-of-memory handling, not API
pub mod cleanup;
#[doc(hidden)] // the command line, see "What is public" above
pub mod cli;
#[doc(hidden)] // stage: tests drive DMC directly
pub mod dmc;
#[doc(hidden)] // Error and Result are re-exported below
pub mod error;
pub(crate) mod geom;
#[doc(hidden)] // stage: tests and benches drive RELIABLEGRAD directly
pub mod grad;
#[doc(hidden)] // its API types are re-exported below
pub mod grid;
#[doc(hidden)] // stage: tests and the Python crate read and write meshes directly
pub mod mesh;
#[doc(hidden)] // atomic output files, for tests and the CLI
pub mod output;
#[doc(hidden)] // stage: the passes, for tests that run one of them
pub mod pipeline;
#[doc(hidden)] // ProgressMode is re-exported below
pub mod progress;
#[doc(hidden)] // the old path of grid's bit planes, for old callers and tests
pub mod reach;
#[doc(hidden)] // `crease render`, for its tests
pub mod render;
#[doc(hidden)] // truth scores, for tests and the sweep
pub mod score;
#[doc(hidden)] // stage: the sharp-vertex routines, for tests
pub mod sharp;
#[doc(hidden)] // test volumes and their truth, for tests, benches and the Python tests
pub mod synth;
#[doc(hidden)] // peak RSS for the binary's reports, not API
pub mod sysinfo;
#[doc(hidden)] // stage: format readers, for tests, benches and fuzz targets
pub mod volume;
mod workers;

pub use api::{Extraction, Extractor, Input, Mesh, ProgressEvent, Sample, Stage, VolumeView};
pub use error::{Error, Result};
pub use grad::{GradParams, GradStats, GradientMode};
pub use grid::{Dtype, Endian, Grid, SliceSource, VolumeInfo};
pub use mesh::sharp_edges::{DegreeCounts, MeshEdgeStats, SharpEdgeParams, SharpGraph};
pub use mesh::{MeshSink, RepairParams};
pub use pipeline::{ExtractParams, ExtractReport, MeshCounts, Method, StageRss, Timings};
pub use progress::ProgressMode;
pub use sharp::select::{SelectParams, SelectStats};
pub use sharp::{PlaneOffset, PositionParams};
pub use volume::RawLayout;
