//! The memory plan of a run: what `extract` needs in memory before it has
//! seen any surface (the windows, the reader's slices, the base), the default
//! limit, and the check of the limit in force against the plan.

use super::*;

/// Slices the reader thread keeps in flight: the full channel, the buffers
/// handed back for reuse and the one being filled.
pub(super) const READER_FULL: usize = 2;
pub(super) const READER_SPARE: usize = 2;
pub(super) const READER_SLICES: usize = READER_FULL + READER_SPARE + 1;

/// Memory of a run that does not depend on the volume: code, thread stacks and
/// pools, allocator slack, the input's mapping window
/// ([`MAP_WINDOW_BYTES`](crate::volume::bytes::MAP_WINDOW_BYTES)).
pub const BASE_MEMORY_BYTES: u64 = (32 << 20) + crate::volume::bytes::MAP_WINDOW_BYTES as u64;

/// The smallest default memory limit.
pub const MIN_DEFAULT_MEMORY_LIMIT: u64 = 512 << 20;

/// What one `extract` run needs in memory before it has seen any surface
/// (architecture §2): the sliding windows, set by the slice size alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct MemoryPlan {
    /// Vertices of one slice (nx·ny).
    pub slice_vertices: u64,
    /// Bytes per slice vertex of the windows: 4 per scalar slice (reader and
    /// scalar window), 12 per gradient slice, 2 for the masks.
    pub bytes_per_slice_vertex: u64,
    /// The windows: `slice_vertices × bytes_per_slice_vertex`.
    pub windows_bytes: u64,
    /// Windows plus [`BASE_MEMORY_BYTES`].
    pub total_bytes: u64,
}

/// The window memory of a run with `params` on `grid`.
pub fn memory_plan(grid: &Grid, params: &ExtractParams) -> MemoryPlan {
    let reach = Reach::new(params);
    let scalar_slices = (reach.scalar_capacity() + READER_SLICES) as u64;
    let grad_slices = if params.method == Method::Mc {
        0
    } else {
        reach.grad_capacity() as u64
    };
    let per = 4 * scalar_slices + 12 * grad_slices + 2;
    let n = grid.dims[0] as u64 * grid.dims[1] as u64;
    let windows = n.saturating_mul(per);
    MemoryPlan {
        slice_vertices: n,
        bytes_per_slice_vertex: per,
        windows_bytes: windows,
        total_bytes: windows.saturating_add(BASE_MEMORY_BYTES),
    }
}

/// The memory limit when none is given: twice the plan's total, at least
/// [`MIN_DEFAULT_MEMORY_LIMIT`]. What the windows leave over holds the
/// sharp-vertex table, the merge map and the sharp-edge table (which spills).
pub fn default_memory_limit(plan: &MemoryPlan) -> u64 {
    plan.total_bytes
        .saturating_mul(2)
        .max(MIN_DEFAULT_MEMORY_LIMIT)
}

/// The limit in force, what the surface-sized tables may take of it, and the
/// window plan; a usage error, naming the size needed, when the windows alone
/// do not fit.
pub(super) fn check_memory(grid: &Grid, params: &ExtractParams) -> Result<(u64, u64, MemoryPlan)> {
    let plan = memory_plan(grid, params);
    let limit = params
        .memory_limit
        .unwrap_or_else(|| default_memory_limit(&plan));
    if plan.total_bytes > limit {
        return Err(Error::Usage(format!(
            "--memory-limit {} is too small for {}x{} slices: the sliding windows need {} \
             ({} bytes per slice voxel x {} + {} fixed); give at least {}",
            format_bytes(limit),
            grid.dims[0],
            grid.dims[1],
            format_bytes(plan.total_bytes),
            plan.bytes_per_slice_vertex,
            plan.slice_vertices,
            format_bytes(BASE_MEMORY_BYTES),
            format_bytes(plan.total_bytes.div_ceil(1 << 20) << 20),
        )));
    }
    Ok((limit, limit - plan.total_bytes, plan))
}
