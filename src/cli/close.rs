//! `extract --close` on the command line: pad the input with background
//! ([`crate::volume::pad`]), or, without the flag, count where the surface
//! leaves the volume and say that `--close` closes it.

use super::InputArgs;
use crate::volume::pad::{close_background, BoundaryProbe, PadSource};
use crate::volume::SliceSource;
use crate::{Error, Result};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The source `extract` reads, and the boundary probe's counter (without `--close`).
pub type Wrapped = (Box<dyn SliceSource>, Option<Arc<AtomicU64>>);

/// The source `extract` reads: `src` padded when `close` is given (with its
/// value, or the background [`close_background`] picks from one pass over
/// the input), else `src` behind a [`BoundaryProbe`] whose counter is returned.
pub fn wrap(
    src: Box<dyn SliceSource>,
    close: Option<Option<f32>>,
    iso: f32,
    input: &InputArgs,
) -> Result<Wrapped> {
    let background = match close {
        None => {
            let (probe, count) = BoundaryProbe::new(src, iso);
            return Ok((Box::new(probe), Some(count)));
        }
        Some(Some(v)) if v.is_finite() && v < iso => v,
        Some(Some(v)) => {
            return Err(Error::Usage(format!(
                "--close={v}: the background must be a finite value below the isovalue {iso} \
                 (the side the surface's normals point to)"
            )))
        }
        Some(None) if input.input == "-" => {
            return Err(Error::Usage(
                "--close on stdin needs the background value, --close=VALUE (below the \
                 isovalue): finding it takes a pass over the input, and stdin can be read once"
                    .into(),
            ))
        }
        Some(None) => {
            let stats = crate::volume::stats::scan(input.open()?.as_mut())?.summary();
            close_background(iso, &stats)
        }
    };
    Ok((Box::new(PadSource::new(src, background)?), None))
}

/// Says, on stderr, how open the mesh is at the volume's boundary and that
/// `--close` closes it: the exact boundary-edge count when the sharp-edge pass
/// counted them (`--report`, `--edges`, `--truth`), else the probe's count of
/// crossings on the volume's faces. Silent when the mesh is closed there.
pub fn hint(boundary_edges: Option<u64>, probe: Option<Arc<AtomicU64>>) {
    let Some(probe) = probe else {
        return;
    };
    match boundary_edges {
        Some(0) => {}
        Some(n) => eprintln!(
            "crease: the mesh has {n} boundary edges where the surface leaves the volume; \
             --close closes it there"
        ),
        None => {
            let n = probe.load(Ordering::Relaxed);
            if n > 0 {
                eprintln!(
                    "crease: the surface leaves the volume (it crosses the isovalue on {n} grid \
                     edges of the volume's faces), so the mesh has boundary edges there; \
                     --close closes it (--report counts them)"
                );
            }
        }
    }
}
