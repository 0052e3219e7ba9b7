//! Corner completion: where three straight sharp edges run into one point and
//! no cube found a corner there, the point where their lines meet is a corner.
//!
//! MERGESHARP finds a corner when one cube's extended neighbourhood holds
//! gradients of three faces. RELIABLEGRAD rejects every gradient within about
//! three voxels of an edge (its 5×5×5 ScalarTest window reaches across it), and
//! a corner is near three edges: at some poses (a box at 45°,45°) the 8×8×8
//! subgrid of the corner cube then holds almost no gradient, every nearby cube
//! is classed edge, and the three edge chains stop 1.5–4 voxels short of the
//! corner, which is rounded off. The edge vertices along those chains are good:
//! each knows its edge's direction (the null direction of its two planes).
//!
//! For every edge candidate e, the edge candidates within [`CornerParams::radius`]
//! of it (τ-space, voxels) form a group. The group makes a corner when
//!
//! * its directions span at least three lines pairwise more than
//!   [`CornerParams::min_angle_deg`] apart (a curve's or a single edge's do not),
//! * the point q nearest all the group's lines (least squares) lies within the
//!   radius of e, and its RMS distance from those lines is at most
//!   [`CornerParams::max_residual`] (the lines meet: an edge's vertices lie within
//!   about 0.1 voxel of it, the tangents of a curved edge or of a rounded smooth
//!   part do not meet),
//! * no corner candidate lies within [`CornerParams::clear_radius`] of q (where
//!   MERGESHARP found the corner itself, it is left alone).
//!
//! Found points closer than 2 voxels to a better one (smaller residual) are the
//! same corner. Each becomes a corner candidate carried by the candidate whose
//! cube centre is nearest q (L∞): its point moves to q and it is classed corner,
//! before the greedy selection runs. Everything is in RAM on the sharp-vertex
//! table (a few entries per voxel of feature length), deterministic, and
//! independent of the order candidates were gathered in.

use super::candidate::{cube_key, SharpCandidate};
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Spatial buckets of candidate indices.
type Buckets = HashMap<[i64; 3], Vec<usize>, BuildHasherDefault<BucketHasher>>;

/// A multiply-rotate hash for the bucket keys: the index is looked up 27
/// times per seed, and SipHash (the std default, built against adversarial
/// keys, which these are not) was most of the lookup.
#[derive(Default)]
struct BucketHasher(u64);

impl Hasher for BucketHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(23) ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }

    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
}

/// Tunables of corner completion (τ-space distances, in voxels).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CornerParams {
    /// Off switch (`--no-corner-completion`).
    pub enabled: bool,
    /// Edge candidates within this distance of a seed form its group: the
    /// chains stop up to about 4 voxels short of a corner.
    pub radius: f32,
    /// Two edge directions are different lines when more than this apart.
    pub min_angle_deg: f32,
    /// Largest RMS distance of the corner from its group's lines.
    pub max_residual: f32,
    /// No completion within this distance of an existing corner candidate.
    pub clear_radius: f32,
    /// Threads for the seeds' groups (the result is the same for any count).
    #[serde(skip)]
    pub threads: usize,
}

impl Default for CornerParams {
    fn default() -> Self {
        CornerParams {
            enabled: true,
            radius: 4.0,
            min_angle_deg: 30.0,
            max_residual: 0.1,
            clear_radius: 4.0,
            threads: 1,
        }
    }
}

/// Corners found by [`complete_corners`]: which candidate carries each, and
/// where.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CompletedCorners {
    /// (index into the table, new point in τ-space), by index.
    pub moved: Vec<(usize, [f32; 3])>,
}

/// Bucket width (cubes) of the spatial index.
const BUCKET: f32 = 4.0;

fn bucket(p: [f32; 3]) -> [i64; 3] {
    p.map(|c| (c / BUCKET).floor() as i64)
}

fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

/// The candidates (indices) within `r` of `p`, ascending.
fn within(index: &Buckets, cands: &[SharpCandidate], p: [f32; 3], r: f32) -> Vec<usize> {
    let b = bucket(p);
    let reach = (r / BUCKET).ceil() as i64;
    let mut out = Vec::new();
    for dz in -reach..=reach {
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                if let Some(list) = index.get(&[b[0] + dx, b[1] + dy, b[2] + dz]) {
                    out.extend(
                        list.iter()
                            .copied()
                            .filter(|&i| dist2(cands[i].unit_pos, p) <= r * r),
                    );
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// The point nearest the lines (point, unit direction) and its RMS distance
/// from them; `None` if the lines are (nearly) parallel.
fn meeting_point(lines: &[([f32; 3], [f32; 3])]) -> Option<([f32; 3], f32)> {
    let mut a = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    let projector = |d: [f32; 3]| {
        let d = Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
        Matrix3::identity() - d * d.transpose()
    };
    for &(p, d) in lines {
        let m = projector(d);
        a += m;
        b += m * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    }
    let q = a.try_inverse()? * b;
    let ss: f64 = lines
        .iter()
        .map(|&(p, d)| {
            let x = q - Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            (projector(d) * x).norm_squared()
        })
        .sum();
    let rms = (ss / lines.len() as f64).sqrt();
    let q = [q[0] as f32, q[1] as f32, q[2] as f32];
    (q.iter().all(|c| c.is_finite()) && rms.is_finite()).then_some((q, rms as f32))
}

/// At least three directions pairwise more than the angle apart.
fn spans_three_lines(dirs: impl Iterator<Item = [f32; 3]>, cos_max: f32) -> bool {
    let mut reps: Vec<[f32; 3]> = Vec::new();
    for d in dirs {
        let dot = |r: &[f32; 3]| (0..3).map(|k| r[k] * d[k]).sum::<f32>().abs();
        if reps.iter().all(|r| dot(r) < cos_max) {
            reps.push(d);
            if reps.len() == 3 {
                return true;
            }
        }
    }
    false
}

/// A usable edge direction: finite and of unit length (corners have none).
fn has_direction(c: &SharpCandidate) -> bool {
    let n2: f32 = c.edge_dir.iter().map(|v| v * v).sum();
    !c.corner && (n2 - 1.0).abs() < 1e-3
}

/// Finds the corners of the table's edge chains that no cube found (see the
/// module text). `dims` orders ties by cube.
pub fn complete_corners(
    cands: &[SharpCandidate],
    dims: [usize; 3],
    params: &CornerParams,
) -> CompletedCorners {
    if !params.enabled {
        return CompletedCorners::default();
    }
    let mut edges = Buckets::default();
    let mut corners = Buckets::default();
    let mut all = Buckets::default();
    for (i, c) in cands.iter().enumerate() {
        let b = bucket(c.unit_pos);
        all.entry(b).or_default().push(i);
        if c.corner {
            corners.entry(b).or_default().push(i);
        } else if has_direction(c) {
            edges.entry(b).or_default().push(i);
        }
    }
    let cos_max = params.min_angle_deg.to_radians().cos();
    // (residual, seed cube key, point) of every group that makes a corner.
    let mut seeds: Vec<usize> = edges.values().flatten().copied().collect();
    seeds.sort_unstable();
    // Each seed alone: contiguous runs of seeds on the threads, the results
    // concatenated in seed order.
    let corner_of = |i: usize| -> Option<(f32, u64, [f32; 3])> {
        let seed = &cands[i];
        let group = within(&edges, cands, seed.unit_pos, params.radius);
        if !spans_three_lines(group.iter().map(|&j| cands[j].edge_dir), cos_max) {
            return None;
        }
        let lines: Vec<_> = group
            .iter()
            .map(|&j| (cands[j].unit_pos, cands[j].edge_dir))
            .collect();
        let (q, rms) = meeting_point(&lines)?;
        let near_seed = dist2(q, seed.unit_pos) <= params.radius * params.radius;
        if !near_seed || rms > params.max_residual {
            return None;
        }
        if !within(&corners, cands, q, params.clear_radius).is_empty() {
            return None;
        }
        Some((rms, cube_key(seed.cube, dims), q))
    };
    let run = |part: &[usize]| {
        part.iter()
            .filter_map(|&i| corner_of(i))
            .collect::<Vec<_>>()
    };
    let threads = params.threads.clamp(1, seeds.len().div_ceil(256).max(1));
    let per = seeds.len().div_ceil(threads).max(1);
    let mut found: Vec<(f32, u64, [f32; 3])> =
        crate::workers::run_parts(seeds.chunks(per).collect(), run)
            .into_iter()
            .flatten()
            .collect();
    found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut kept: Vec<[f32; 3]> = Vec::new();
    let mut moved: Vec<(usize, [f32; 3])> = Vec::new();
    for (_, _, q) in found {
        if kept.iter().any(|&k| dist2(k, q) < 4.0) {
            continue;
        }
        if let Some(carrier) = nearest_cube(&all, cands, q, params.radius, &moved) {
            kept.push(q);
            moved.push((carrier, q));
        }
    }
    moved.sort_unstable_by_key(|m| m.0);
    CompletedCorners { moved }
}

/// The candidate (not already carrying a corner) whose cube centre is nearest
/// `q` in L∞, ties by index.
fn nearest_cube(
    all: &Buckets,
    cands: &[SharpCandidate],
    q: [f32; 3],
    r: f32,
    taken: &[(usize, [f32; 3])],
) -> Option<usize> {
    let linf = |c: &SharpCandidate| {
        (0..3)
            .map(|k| (c.cube[k] as f32 + 0.5 - q[k]).abs())
            .fold(0.0f32, f32::max)
    };
    within(all, cands, q, r)
        .into_iter()
        .filter(|i| taken.iter().all(|t| t.0 != *i))
        .min_by(|&a, &b| linf(&cands[a]).total_cmp(&linf(&cands[b])).then(a.cmp(&b)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Edge candidates every `step` voxels along the three edges of a corner at
    /// `at` (directions +x, +y, +z), starting `gap` voxels from it.
    fn three_chains(at: [f32; 3], gap: f32, step: f32) -> Vec<SharpCandidate> {
        let mut out = Vec::new();
        for axis in 0..3 {
            for k in 0..4 {
                let mut p = at;
                p[axis] += gap + step * k as f32;
                let mut d = [0.0; 3];
                d[axis] = 1.0;
                out.push(SharpCandidate {
                    vertex: out.len() as u64,
                    cube: p.map(|c| c.floor() as u32),
                    corner: false,
                    linf: 0.3,
                    unit_pos: p,
                    edge_dir: d,
                    centroid: p,
                });
            }
        }
        out
    }

    const DIMS: [usize; 3] = [40, 40, 40];

    #[test]
    fn three_chains_stopping_short_make_a_corner_where_their_lines_meet() {
        let cands = three_chains([10.3, 10.4, 10.2], 2.0, 1.0);
        let c = complete_corners(&cands, DIMS, &CornerParams::default());
        assert_eq!(c.moved.len(), 1);
        let (carrier, q) = c.moved[0];
        for k in 0..3 {
            assert!((q[k] - [10.3, 10.4, 10.2][k]).abs() < 1e-3, "{q:?}");
        }
        // Carried by a chain's first vertex, two voxels out.
        assert!(dist2(cands[carrier].unit_pos, q) <= 4.0 + 1e-3);
    }

    #[test]
    fn threads_find_the_same_corners() {
        // Many corners (enough seeds for several threads), some chains close
        // enough to compete.
        let mut cands = Vec::new();
        for k in 0..150 {
            let at = [
                3.0 + (k % 10) as f32 * 7.3,
                3.0 + (k / 10 % 5) as f32 * 6.1,
                3.0 + (k / 50) as f32 * 9.7,
            ];
            for mut c in three_chains(at, 2.0, 1.0) {
                c.vertex = cands.len() as u64;
                cands.push(c);
            }
        }
        let one = complete_corners(&cands, [80, 40, 40], &CornerParams::default());
        assert!(one.moved.len() > 100, "{}", one.moved.len());
        for threads in [2, 3, 8] {
            let p = CornerParams {
                threads,
                ..CornerParams::default()
            };
            assert_eq!(
                complete_corners(&cands, [80, 40, 40], &p),
                one,
                "{threads} threads"
            );
        }
    }

    #[test]
    fn no_corner_from_two_chains_a_found_corner_or_a_curve() {
        let p = CornerParams::default();
        // Two chains only.
        let two: Vec<_> = three_chains([10.3, 10.4, 10.2], 2.0, 1.0)
            .into_iter()
            .filter(|c| c.edge_dir[2] == 0.0)
            .collect();
        assert!(complete_corners(&two, DIMS, &p).moved.is_empty());
        // MERGESHARP found the corner itself.
        let mut found = three_chains([10.3, 10.4, 10.2], 2.0, 1.0);
        let mut corner = found[0];
        corner.corner = true;
        corner.unit_pos = [10.4, 10.4, 10.3];
        corner.vertex = 99;
        found.push(corner);
        assert!(complete_corners(&found, DIMS, &p).moved.is_empty());
        // Tangents of a circle of radius 5 (a curved edge) do not meet.
        let circle: Vec<_> = (0..16)
            .map(|k| {
                let a = k as f32 * 0.25;
                let p = [20.0 + 5.0 * a.cos(), 20.0 + 5.0 * a.sin(), 20.0];
                SharpCandidate {
                    vertex: k,
                    cube: p.map(|c| c.floor() as u32),
                    corner: false,
                    linf: 0.3,
                    unit_pos: p,
                    edge_dir: [-a.sin(), a.cos(), 0.0],
                    centroid: p,
                }
            })
            .collect();
        assert!(complete_corners(&circle, DIMS, &p).moved.is_empty());
        // Switched off.
        let off = CornerParams {
            enabled: false,
            ..p
        };
        let cands = three_chains([10.3, 10.4, 10.2], 2.0, 1.0);
        assert!(complete_corners(&cands, DIMS, &off).moved.is_empty());
    }
}
