//! Is a candidate edge an edge, or a curved face? (A departure from the paper,
//! [`super::PositionParams::max_curvature_share`].)
//!
//! The singular values of Σ n nᵀ measure only how far the normals spread: the
//! tangent normals of a face curved to a radius of 5–10 voxels, seen across the
//! 8×8×8 neighbourhood, spread as far as the two faces of an edge, and the
//! sharp/smooth test of paper Section 5 calls them an edge. On such faces
//! ScalarTest rejects most gradients (the level set bends away from the
//! tangent plane within its 5×5×5 window: 96 % rejected on a torus of tube
//! radius 9 where a box in the same scan loses 82 %), so the few normals left
//! come in clumps that look like two faces.
//!
//! What tells the two apart is how the normal changes with the position
//! *across* the candidate edge. Across an edge it jumps: flat on each face,
//! all of the turn is in the jump. Across a curved face it turns steadily:
//! each side turns as much per voxel as the whole. [`curvature_share`]
//! measures which: the within-side slope of the normals' angle against the
//! position across the edge, times the distance between the sides, over the
//! turn between them — ≈ 0 for an edge, ≈ 1 for a curved face. On the sweep's
//! poses the rank-2 cubes of boxes and prisms give ≤ 0.22 in 95 % of cases,
//! those of a torus ≥ 0.48 in 95 %.

/// Running weighted sums over a prefix of the sorted angles.
#[derive(Clone, Copy, Default)]
struct Moments {
    w: f64,
    wa: f64,
    waa: f64,
}

impl Moments {
    fn between(lo: Moments, hi: Moments) -> Moments {
        Moments {
            w: hi.w - lo.w,
            wa: hi.wa - lo.wa,
            waa: hi.waa - lo.waa,
        }
    }

    /// Σ w (a − mean)² of the samples summed.
    fn scatter(&self) -> f64 {
        (self.waa - self.wa * self.wa / self.w).max(0.0)
    }
}

/// Prefix sums of (angle, weight) pairs in the given order.
fn prefix_moments_of(items: impl ExactSizeIterator<Item = (f64, f64)>) -> Vec<Moments> {
    let mut acc = Moments::default();
    let mut prefix = Vec::with_capacity(items.len() + 1);
    prefix.push(acc);
    for (a, w) in items {
        acc.w += w;
        acc.wa += w * a;
        acc.waa += w * a * a;
        prefix.push(acc);
    }
    prefix
}

/// One normal seen across a candidate edge: its angle in the plane of the two
/// leading eigenvectors, where its plane passes on the axis across the edge,
/// and its weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileSample {
    /// atan2 of the normal's coordinates on the two leading eigenvectors.
    pub angle: f64,
    /// The plane's foot point on the second eigenvector (world units).
    pub across: f64,
    /// Its weight (> 0; others are ignored).
    pub weight: f64,
}

/// How much of the normals' turn across a candidate edge the faces' own
/// curvature explains: split the samples where a step fits best, fit the
/// angle's slope along `across` within each side (pooled), and return
/// slope × (distance between the sides' centres) / (angle between the sides'
/// means). ≈ 0 across an edge (flat faces, all the turn is in the jump),
/// ≈ 1 across a curved face (the turn is the curvature, there is no jump).
/// `None` with fewer than 6 samples, or when the sides have too little extent
/// along `across` to measure a slope, or no turn.
pub fn curvature_share(
    samples: &[ProfileSample],
    scratch: &mut Vec<(f64, f64, f64)>,
) -> Option<f64> {
    scratch.clear();
    scratch.extend(
        samples
            .iter()
            .filter(|s| s.weight > 0.0 && s.weight.is_finite())
            .filter(|s| s.angle.is_finite() && s.across.is_finite())
            .map(|s| (s.across, s.angle, s.weight)),
    );
    let n = scratch.len();
    if n < 6 {
        return None;
    }
    scratch.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let prefix = prefix_moments_of(scratch.iter().map(|&(_, a, w)| (a, w)));
    let split = (2..n - 1)
        .map(|j| {
            let lo = Moments::between(prefix[0], prefix[j]).scatter();
            (lo + Moments::between(prefix[j], prefix[n]).scatter(), j)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))?
        .1;
    let (lo, hi) = scratch.split_at(split);
    let (a, b) = (side_fit(lo), side_fit(hi));
    let spread = a.sss + b.sss;
    let total_w = a.w + b.w;
    // Less than ~0.3 voxel of spread along `across` per sample: no slope.
    if spread.is_nan() || spread <= 0.1 * total_w {
        return None;
    }
    let slope = (a.ssa + b.ssa) / spread;
    let turn = b.mean_angle - a.mean_angle;
    (turn.abs() > 1e-6).then(|| slope * (b.mean_across - a.mean_across) / turn)
}

/// Weighted centre and centred second moments of one side of a split.
struct SideFit {
    w: f64,
    mean_across: f64,
    mean_angle: f64,
    sss: f64,
    ssa: f64,
}

fn side_fit(side: &[(f64, f64, f64)]) -> SideFit {
    let w: f64 = side.iter().map(|p| p.2).sum();
    let ms = side.iter().map(|p| p.2 * p.0).sum::<f64>() / w;
    let ma = side.iter().map(|p| p.2 * p.1).sum::<f64>() / w;
    let (mut sss, mut ssa) = (0.0, 0.0);
    for &(s, a, wi) in side {
        sss += wi * (s - ms) * (s - ms);
        ssa += wi * (s - ms) * (a - ma);
    }
    SideFit {
        w,
        mean_across: ms,
        mean_angle: ma,
        sss,
        ssa,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile(points: &[(f64, f64)]) -> Vec<ProfileSample> {
        points
            .iter()
            .map(|&(across, deg)| ProfileSample {
                angle: deg.to_radians(),
                across,
                weight: 1.0,
            })
            .collect()
    }

    #[test]
    fn across_an_edge_the_turn_is_all_jump() {
        // Two faces 90° apart, normals constant on each, gradients 1–3 voxels out.
        let pts: Vec<(f64, f64)> = (1..=6)
            .flat_map(|i| {
                [
                    (-(i as f64) * 0.5, -45.0 + (i % 2) as f64),
                    (i as f64 * 0.5, 45.0),
                ]
            })
            .collect();
        let q = curvature_share(&profile(&pts), &mut Vec::new()).unwrap();
        assert!(q.abs() < 0.1, "{q}");
    }

    #[test]
    fn across_a_curved_face_the_turn_is_all_curvature_even_in_clumps() {
        // A face of radius 8: the normal turns 1/8 rad per unit across; two
        // clumps of gradients 4 apart, as RELIABLEGRAD leaves them.
        let pts: Vec<(f64, f64)> = [-2.6, -2.3, -2.0, -1.7, 1.7, 2.0, 2.3, 2.6]
            .into_iter()
            .map(|s: f64| (s, (s / 8.0).to_degrees()))
            .collect();
        let q = curvature_share(&profile(&pts), &mut Vec::new()).unwrap();
        assert!((q - 1.0).abs() < 0.1, "{q}");
    }

    #[test]
    fn too_few_samples_are_no_evidence() {
        assert_eq!(
            curvature_share(&profile(&[(0.0, 1.0); 5]), &mut Vec::new()),
            None
        );
    }
}
