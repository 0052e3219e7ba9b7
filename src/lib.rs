//! # crease
//!
//! Triangle meshes with real sharp edges and corners from CT scans: RELIABLEGRAD
//! (reliable gradients from scalar data) followed by MERGESHARP (dual contouring
//! with selection and merging of sharp vertices), after Bhattacharya, Wenger et al.,
//! "Constructing isosurfaces with sharp features from scalar data".
//!
//! Every stage streams: a volume is read as a sequence of z-slices
//! ([`volume::SliceSource`]) through sliding windows ([`volume::SliceWindow`]), so
//! memory does not grow with the number of slices.

pub mod cleanup;
pub mod dmc;
pub mod error;
pub(crate) mod geom;
pub mod grad;
pub mod mesh;
pub mod output;
pub mod pipeline;
pub mod progress;
pub mod reach;
pub mod render;
pub mod sharp;
pub mod synth;
pub mod sysinfo;
pub mod volume;
mod workers;

pub use error::{Error, Result};
