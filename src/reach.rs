//! The bit planes' old path: [`BitPlane`] and [`active_cubes_row`] live in
//! [`crate::grid::bits`] with the other types every stage shares, and are
//! re-exported here so that code written against `crease::reach` still builds.

pub use crate::grid::bits::{active_cubes_row, BitPlane};
