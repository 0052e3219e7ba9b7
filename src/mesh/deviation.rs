//! Nominal/actual comparison: the signed distance from each vertex of a scanned
//! ("actual") mesh to a nominal (CAD) surface, an optional best-fit rigid
//! alignment of the scan onto the nominal (point-to-plane ICP), and the
//! statistics CT metrology reports (mean, RMS, extremes, percentiles, a
//! histogram). No I/O here: `crease deviation` streams the scan through
//! [`Nominal::signed_distance`] and [`DeviationStats::add`].
//!
//! Sign convention (VGStudio MAX's): positive = the actual surface lies
//! outside the nominal one (material added), negative = inside (material
//! missing). Outside is the side the nominal's outward normals point to; an
//! inward-facing nominal (negative signed volume) has its normals reversed
//! first, so the convention holds for either orientation of a closed part.
//!
//! The nominal is held in memory (a CAD mesh is small) and indexed by the
//! same uniform grid as a `--truth` mesh ([`TruthMesh`]); distances are exact
//! point-to-triangle distances in the nominal's world units.

use super::sharp_edges::{MeshData, TruthMesh, VoxelFrame};
use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// A nominal surface indexed for signed-distance queries (world units).
#[derive(Clone, Debug)]
pub struct Nominal {
    mesh: TruthMesh,
    frame: VoxelFrame,
    diagonal: f64,
}

impl Nominal {
    /// Indexes `mesh`. The index cell is about one mean edge length; an error
    /// for a mesh without a non-degenerate triangle.
    pub fn new(mesh: &MeshData) -> Result<Self> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &mesh.vertices {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let diagonal = (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum::<f64>().sqrt();
        let (mut sum, mut n) = (0.0, 0usize);
        for t in &mesh.triangles {
            for k in 0..3 {
                let a = mesh.vertices[t[k] as usize];
                let b = mesh.vertices[t[(k + 1) % 3] as usize];
                sum += (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt();
                n += 1;
            }
        }
        let edge = if n > 0 { sum / n as f64 } else { 0.0 };
        if !(diagonal.is_finite() && diagonal > 0.0 && edge > 0.0) {
            return Err(Error::input(
                "nominal",
                "the nominal mesh is empty or degenerate (zero size)",
            ));
        }
        // TruthMesh cells are 2 τ units: a spacing of half an edge makes a
        // cell about one edge long.
        let s = edge / 2.0;
        let frame = VoxelFrame::new(lo, [s; 3])?;
        Ok(Nominal {
            mesh: TruthMesh::new(mesh, &frame),
            frame,
            diagonal,
        })
    }

    /// The length of the nominal's bounding-box diagonal (world units).
    pub fn diagonal(&self) -> f64 {
        self.diagonal
    }

    /// True if the nominal was inward-facing and its normals were reversed.
    pub fn reversed(&self) -> bool {
        self.mesh.reversed()
    }

    /// Signed distance (world units; positive outside, see the module notes)
    /// from `p` to the nearest point of the nominal, and the outward unit
    /// normal of the nearest triangle.
    pub fn signed_distance(&self, p: [f64; 3]) -> (f64, [f64; 3]) {
        let tau = self.frame.apply(p);
        let (d, t) = self
            .mesh
            .nearest_signed(tau)
            .expect("a nominal has at least one triangle");
        // The frame is isotropic: τ distances scale by the spacing and
        // normals keep their direction.
        (d * self.frame.spacing[0], self.mesh.normal(t))
    }
}

/// A rigid motion p ↦ R·p + t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation matrix, rows.
    pub rotation: [[f64; 3]; 3],
    /// Translation.
    pub translation: [f64; 3],
}

impl Default for Rigid {
    fn default() -> Self {
        Rigid::IDENTITY
    }
}

impl Rigid {
    /// No motion.
    pub const IDENTITY: Rigid = Rigid {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// The motion applied to `p`.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.translation[i])
    }

    /// `self` after `first` (p ↦ self(first(p))).
    pub fn after(&self, first: &Rigid) -> Rigid {
        let (a, b) = (&self.rotation, &first.rotation);
        let rotation =
            [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()));
        Rigid {
            rotation,
            translation: self.apply(first.translation),
        }
    }

    /// The rotation about axis `w` by |w| radians (Rodrigues), then translation `t`.
    pub fn from_rotation_vector(w: [f64; 3], t: [f64; 3]) -> Rigid {
        let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if th == 0.0 {
            return Rigid {
                translation: t,
                ..Rigid::IDENTITY
            };
        }
        let k = w.map(|c| c / th);
        let (s, c) = th.sin_cos();
        let v = 1.0 - c;
        let rotation = [
            [
                c + k[0] * k[0] * v,
                k[0] * k[1] * v - k[2] * s,
                k[0] * k[2] * v + k[1] * s,
            ],
            [
                k[1] * k[0] * v + k[2] * s,
                c + k[1] * k[1] * v,
                k[1] * k[2] * v - k[0] * s,
            ],
            [
                k[2] * k[0] * v - k[1] * s,
                k[2] * k[1] * v + k[0] * s,
                c + k[2] * k[2] * v,
            ],
        ];
        Rigid {
            rotation,
            translation: t,
        }
    }

    /// The 4×4 homogeneous matrix, rows.
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            [r[0][0], r[0][1], r[0][2], t[0]],
            [r[1][0], r[1][1], r[1][2], t[1]],
            [r[2][0], r[2][1], r[2][2], t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Rotation angle in degrees.
    pub fn angle_deg(&self) -> f64 {
        let r = &self.rotation;
        (((r[0][0] + r[1][1] + r[2][2]) - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }
}

/// Point-to-plane ICP settings.
#[derive(Clone, Copy, Debug)]
pub struct AlignParams {
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop when an iteration moves no point farther than this fraction of
    /// the nominal's diagonal.
    pub tolerance: f64,
    /// After the first iteration, pairs farther than this many RMS are left
    /// out of the fit (outliers: scan regions the nominal lacks).
    pub reject_rms: f64,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            max_iterations: 100,
            tolerance: 1e-9,
            reject_rms: 3.0,
        }
    }
}

/// What [`align`] found.
#[derive(Clone, Copy, Debug)]
pub struct Alignment {
    /// The motion that takes the scan onto the nominal.
    pub transform: Rigid,
    /// Iterations run.
    pub iterations: usize,
    /// RMS signed distance of the sample before alignment.
    pub rms_before: f64,
    /// RMS signed distance of the sample after alignment.
    pub rms_after: f64,
}

/// Best-fit rigid alignment of `points` (a sample of the scan's vertices)
/// onto `nominal`: point-to-plane ICP (Chen & Medioni), each step the
/// linearised least-squares motion of the points along the nearest
/// triangles' normals. An error for fewer than 6 points.
pub fn align(nominal: &Nominal, points: &[[f64; 3]], params: &AlignParams) -> Result<Alignment> {
    if points.len() < 6 {
        return Err(Error::input(
            "scan",
            format!(
                "--align needs at least 6 scan vertices, got {}",
                points.len()
            ),
        ));
    }
    let n = points.len() as f64;
    let centroid = [0, 1, 2].map(|d| points.iter().map(|p| p[d]).sum::<f64>() / n);
    let mut total = Rigid::IDENTITY;
    let mut rms_before = 0.0;
    let mut iterations = 0;
    let tol = params.tolerance * nominal.diagonal();
    for it in 0..params.max_iterations {
        let pairs: Vec<([f64; 3], f64, [f64; 3])> = points
            .iter()
            .map(|&p| {
                let q = total.apply(p);
                let (d, nrm) = nominal.signed_distance(q);
                (q, d, nrm)
            })
            .collect();
        let cur = (pairs.iter().map(|x| x.1 * x.1).sum::<f64>() / n).sqrt();
        if it == 0 {
            rms_before = cur;
        }
        let limit = if it == 0 {
            f64::INFINITY
        } else {
            params.reject_rms * cur
        };
        // Normal equations of Σ (d + (c×n)·ω + n·τ)², c = q − centroid (of
        // the moved points: rotations about it are well conditioned).
        let c0 = total.apply(centroid);
        let mut a = [[0.0f64; 6]; 6];
        let mut b = [0.0f64; 6];
        for (q, d, nrm) in &pairs {
            if d.abs() > limit {
                continue;
            }
            let c = [q[0] - c0[0], q[1] - c0[1], q[2] - c0[2]];
            let cn = crate::geom::cross(c, *nrm);
            let j = [cn[0], cn[1], cn[2], nrm[0], nrm[1], nrm[2]];
            for r in 0..6 {
                for s in 0..6 {
                    a[r][s] += j[r] * j[s];
                }
                b[r] -= j[r] * d;
            }
        }
        let trace: f64 = (0..6).map(|i| a[i][i]).sum();
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += 1e-12 * trace.max(f64::MIN_POSITIVE);
        }
        let Some(x) = solve6(a, b) else { break };
        iterations = it + 1;
        // Rotation ω about c0, then translation τ.
        let rot = Rigid::from_rotation_vector([x[0], x[1], x[2]], [0.0; 3]);
        let rc0 = rot.apply(c0);
        let step = Rigid {
            rotation: rot.rotation,
            translation: [0, 1, 2].map(|d| c0[d] - rc0[d] + x[3 + d]),
        };
        total = step.after(&total);
        // Largest move of a point within the sample's extent.
        let radius = points
            .iter()
            .map(|p| crate::geom::norm(crate::geom::sub(*p, centroid)))
            .fold(0.0, f64::max);
        let w = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        let t = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt();
        if w * radius + t <= tol {
            break;
        }
    }
    let after = (points
        .iter()
        .map(|&p| nominal.signed_distance(total.apply(p)).0.powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    Ok(Alignment {
        transform: total,
        iterations,
        rms_before,
        rms_after: after,
    })
}

/// Solves a 6×6 system by Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let piv = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col] == 0.0 || !a[piv][col].is_finite() {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let prow = a[col];
        for r in col + 1..6 {
            let f = a[r][col] / prow[col];
            for (c, v) in a[r].iter_mut().enumerate().skip(col) {
                *v -= f * prow[c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for r in (0..6).rev() {
        let s: f64 = (r + 1..6).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Streaming statistics of signed deviations: exact count, mean, RMS and
/// extremes; percentiles from a histogram of `resolution`-wide bins (so
/// within one resolution of the exact value), memory bounded by the number
/// of distinct bins, not the number of vertices.
#[derive(Clone, Debug)]
pub struct DeviationStats {
    resolution: f64,
    count: u64,
    sum: f64,
    sum_sq: f64,
    min: f64,
    max: f64,
    bins: BTreeMap<i64, u64>,
}

/// One bar of the report's histogram: deviations in `[lo, hi)` (the last bar
/// includes `hi`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HistogramBin {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Vertices in the bar.
    pub count: u64,
}

/// The summary of a set of signed deviations (world units).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DeviationSummary {
    /// Vertices measured.
    pub count: u64,
    /// Mean signed deviation.
    pub mean: f64,
    /// Root mean square of the signed deviations.
    pub rms: f64,
    /// Standard deviation about the mean.
    pub std_dev: f64,
    /// Most negative deviation (deepest inside the nominal).
    pub min: f64,
    /// Most positive deviation (farthest outside).
    pub max: f64,
    /// Largest absolute deviation.
    pub max_abs: f64,
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Width of the bins the percentiles are read from.
    pub percentile_resolution: f64,
    /// Equal-width bars from `min` to `max`.
    pub histogram: Vec<HistogramBin>,
}

impl DeviationStats {
    /// Empty statistics; percentiles to within `resolution` (> 0).
    pub fn new(resolution: f64) -> Self {
        DeviationStats {
            resolution: if resolution > 0.0 && resolution.is_finite() {
                resolution
            } else {
                1e-9
            },
            count: 0,
            sum: 0.0,
            sum_sq: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            bins: BTreeMap::new(),
        }
    }

    /// Adds one deviation.
    pub fn add(&mut self, d: f64) {
        self.count += 1;
        self.sum += d;
        self.sum_sq += d * d;
        self.min = self.min.min(d);
        self.max = self.max.max(d);
        let k = (d / self.resolution).floor() as i64;
        *self.bins.entry(k).or_insert(0) += 1;
    }

    /// The value at fraction `q` (0..=1) of the sorted deviations: the centre
    /// of its bin, clamped to the exact extremes.
    fn quantile(&self, q: f64) -> f64 {
        let target = ((q * (self.count - 1) as f64).round() as u64).min(self.count - 1);
        let mut seen = 0u64;
        for (&k, &c) in &self.bins {
            seen += c;
            if seen > target {
                let v = (k as f64 + 0.5) * self.resolution;
                return v.clamp(self.min, self.max);
            }
        }
        self.max
    }

    /// The summary with a `bars`-bar histogram; `None` without deviations.
    pub fn summary(&self, bars: usize) -> Option<DeviationSummary> {
        if self.count == 0 {
            return None;
        }
        let n = self.count as f64;
        let mean = self.sum / n;
        let rms = (self.sum_sq / n).sqrt();
        let bars = bars.max(1);
        let width = (self.max - self.min) / bars as f64;
        let mut histogram: Vec<HistogramBin> = (0..bars)
            .map(|i| HistogramBin {
                lo: self.min + width * i as f64,
                hi: if i + 1 == bars {
                    self.max
                } else {
                    self.min + width * (i + 1) as f64
                },
                count: 0,
            })
            .collect();
        for (&k, &c) in &self.bins {
            let v = ((k as f64 + 0.5) * self.resolution).clamp(self.min, self.max);
            let i = if width > 0.0 {
                (((v - self.min) / width) as usize).min(bars - 1)
            } else {
                0
            };
            histogram[i].count += c;
        }
        Some(DeviationSummary {
            count: self.count,
            mean,
            rms,
            std_dev: (rms * rms - mean * mean).max(0.0).sqrt(),
            min: self.min,
            max: self.max,
            max_abs: self.min.abs().max(self.max.abs()),
            p5: self.quantile(0.05),
            p50: self.quantile(0.5),
            p95: self.quantile(0.95),
            percentile_resolution: self.resolution,
            histogram,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box [0,4]³ (outward faces) as a triangle mesh.
    fn cube() -> MeshData {
        let v = vec![
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 4.0, 0.0],
            [0.0, 4.0, 0.0],
            [0.0, 0.0, 4.0],
            [4.0, 0.0, 4.0],
            [4.0, 4.0, 4.0],
            [0.0, 4.0, 4.0],
        ];
        let quads = [
            [0, 3, 2, 1],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [1, 2, 6, 5],
            [2, 3, 7, 6],
            [3, 0, 4, 7],
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        MeshData {
            vertices: v,
            triangles: t,
        }
    }

    #[test]
    fn signed_distance_to_faces_edges_and_corners() {
        let n = Nominal::new(&cube()).unwrap();
        let d = |p| n.signed_distance(p).0;
        assert!((d([2.0, 2.0, 4.5]) - 0.5).abs() < 1e-12);
        assert!((d([2.0, 2.0, 3.75]) + 0.25).abs() < 1e-12);
        // Beside a convex edge and corner: outside, positive.
        assert!((d([4.3, 2.0, 4.4]) - 0.5).abs() < 1e-12);
        assert!((d([5.0, 5.0, 5.0]) - 3f64.sqrt()).abs() < 1e-12);
        // Inside near a corner: negative, distance to the nearest face.
        assert!((d([3.9, 3.8, 3.7]) + 0.1).abs() < 1e-12);
        // Reversed nominal: same signs.
        let mut r = cube();
        for t in &mut r.triangles {
            t.swap(1, 2);
        }
        let rn = Nominal::new(&r).unwrap();
        assert!(rn.reversed());
        assert!((rn.signed_distance([2.0, 2.0, 4.5]).0 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn stats_percentiles_and_histogram() {
        let mut s = DeviationStats::new(1e-6);
        for i in 0..=100 {
            s.add(i as f64 / 100.0 - 0.5);
        }
        let m = s.summary(10).unwrap();
        assert_eq!(m.count, 101);
        assert!(m.mean.abs() < 1e-12);
        assert!((m.p5 + 0.45).abs() < 2e-6, "{}", m.p5);
        assert!((m.p95 - 0.45).abs() < 2e-6, "{}", m.p95);
        assert_eq!(m.max_abs, 0.5);
        assert_eq!(m.histogram.iter().map(|b| b.count).sum::<u64>(), 101);
        assert!(DeviationStats::new(1.0).summary(5).is_none());
    }

    #[test]
    fn icp_undoes_a_small_motion() {
        let cube = cube();
        let nominal = Nominal::new(&cube).unwrap();
        // Points on the faces of the cube, moved by a known motion.
        let mut pts = Vec::new();
        for i in 1..8 {
            for j in 1..8 {
                let (a, b) = (i as f64 * 0.5, j as f64 * 0.5);
                pts.extend([
                    [a, b, 0.0],
                    [a, b, 4.0],
                    [a, 0.0, b],
                    [a, 4.0, b],
                    [0.0, a, b],
                    [4.0, a, b],
                ]);
            }
        }
        let m = Rigid::from_rotation_vector([0.02, -0.03, 0.05], [0.1, -0.05, 0.08]);
        let moved: Vec<_> = pts.iter().map(|&p| m.apply(p)).collect();
        let a = align(&nominal, &moved, &AlignParams::default()).unwrap();
        assert!(a.rms_before > 0.05, "{a:?}");
        assert!(a.rms_after < 1e-6, "{a:?}");
    }
}
