//! Unit tests of vertex positioning on small grids with exact analytic gradients.

use super::*;
use crate::geom::{cross, dot, norm, sub};
use crate::grid::Grid;

/// A solid {x : nᵢ·x ≤ dᵢ for all i}: the field min_i (dᵢ − nᵢ·x) (≥ 0 inside,
/// isovalue 0) and its exact gradient −n of the minimising piece.
fn min_field(planes: &[([f64; 3], f64)], p: [f64; 3]) -> (f32, [f32; 3]) {
    let mut best = (f64::INFINITY, [0.0f64; 3]);
    for &(n, d) in planes {
        let s = d - dot(n, p);
        if s < best.0 {
            best = (s, n);
        }
    }
    (best.0 as f32, best.1.map(|c| -c as f32))
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    a.map(|c| c / n)
}

/// The planes through world point `p` with the given normals.
fn planes_through(p: [f64; 3], normals: &[[f64; 3]]) -> Vec<([f64; 3], f64)> {
    normals.iter().map(|&n| (n, dot(n, p))).collect()
}

fn samples(grid: &Grid, planes: &[([f64; 3], f64)]) -> ArraySamples {
    ArraySamples::from_fn(grid, |p| min_field(planes, p)).unwrap()
}

/// A positioner with the defaults, but with `set` and without a minimum plane
/// count (the hand-built cubes have 8 planes; tests/fidelity.rs tests the minimum).
fn positioner(grid: Grid, set: GradientSet) -> Positioner {
    let params = PositionParams {
        gradient_set: set,
        min_sharp_planes: 0,
        ..PositionParams::default()
    };
    Positioner::new(grid, 0.0, params).unwrap()
}

/// The cube (lowest corner) containing world point `p`.
fn cube_of(grid: &Grid, p: [f64; 3]) -> [i64; 3] {
    grid.to_unit(p).map(|u| u.floor() as i64)
}

fn selected_vertices(pos: &Positioner) -> Vec<[i64; 3]> {
    pos.last_selection().iter().map(|s| s.vertex).collect()
}

const AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Box corner at binary-fraction coordinates: every sample is exact in f32.
fn box_corner_case(spacing: [f64; 3], corner: [f64; 3]) -> (Grid, ArraySamples, [i64; 3]) {
    let grid = Grid::new([12, 12, 12], spacing);
    let s = samples(&grid, &planes_through(corner, &AXES));
    let cube = cube_of(&grid, corner);
    (grid, s, cube)
}

#[test]
fn corner_of_three_planes_is_recovered_exactly() {
    let corner = [5.25, 5.5, 5.375];
    let (grid, s, cube) = box_corner_case([1.0; 3], corner);
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube).unwrap();
    assert_eq!(v.class, VertexClass::Corner);
    assert_eq!(v.rank, 3);
    assert_eq!(v.fallback, Fallback::None);
    assert!(v.is_candidate());
    assert!(norm(sub(v.position, corner)) <= 1e-6, "{:?}", v.position);
    let expect_linf = [0.25f64, 0.0, 0.125].iter().fold(0.0f64, |a, &b| a.max(b));
    assert!((v.linf_dist - expect_linf).abs() < 1e-9);
}

#[test]
fn corner_with_anisotropic_spacing_is_in_world_units() {
    // World corner (5.25, 5.5, 7.875) is index (5.25, 5.5, 5.25) with sz = 1.5.
    let corner = [5.25, 5.5, 7.875];
    let (grid, s, cube) = box_corner_case([1.0, 1.0, 1.5], corner);
    assert_eq!(cube, [5, 5, 5]);
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube).unwrap();
    assert_eq!(v.class, VertexClass::Corner);
    assert!(norm(sub(v.position, corner)) <= 1e-6, "{:?}", v.position);
    // τ-space distance from the cube centre (5.5, 5.5, 5.5): max(0.25, 0, 0.25).
    assert!((v.linf_dist - 0.25).abs() < 1e-9, "{}", v.linf_dist);
}

#[test]
fn rotated_corner_is_recovered() {
    let corner = [5.3, 5.6, 5.2];
    let normals = [
        unit([1.0, 0.2, 0.1]),
        unit([-0.1, 1.0, 0.25]),
        unit([0.15, -0.2, 1.0]),
    ];
    let grid = Grid::new([12, 12, 12], [1.0, 1.0, 1.5]);
    let corner_w = [corner[0], corner[1], corner[2] * 1.5];
    let s = samples(&grid, &planes_through(corner_w, &normals));
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube_of(&grid, corner_w)).unwrap();
    assert_eq!(v.class, VertexClass::Corner);
    // Samples are f32: ~1e-7 relative error in the data.
    assert!(norm(sub(v.position, corner_w)) <= 1e-5, "{:?}", v.position);
}

#[test]
fn edge_point_lies_on_the_edge_nearest_the_centroid() {
    let p = [5.3, 5.6, 5.2];
    let normals = [unit([1.0, 0.3, 0.2]), unit([-0.2, 1.0, 0.35])];
    let grid = Grid::new([12, 12, 12], [1.0; 3]);
    let s = samples(&grid, &planes_through(p, &normals));
    let cube = cube_of(&grid, p);
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube).unwrap();
    assert_eq!(v.class, VertexClass::Edge);
    assert_eq!(v.rank, 2);
    let dir = unit(cross(normals[0], normals[1]));
    // On the line: no component orthogonal to the direction.
    let off = sub(v.position, p);
    let along = dot(off, dir);
    let perp = sub(off, dir.map(|c| c * along));
    assert!(norm(perp) <= 1e-5, "distance from edge {}", norm(perp));
    // Nearest the centroid x0: x − x0 is orthogonal to the edge.
    let x0 = pos.crossing_centroid(&s, cube).unwrap();
    assert!(dot(sub(v.position, x0), dir).abs() <= 1e-5);
    // The reported edge direction is the line's direction.
    assert!((dot(v.edge_dir, dir).abs() - 1.0).abs() <= 1e-6);
    assert!(v.is_candidate());
}

#[test]
fn plane_point_is_the_projection_of_the_centroid() {
    let n = unit([0.3, -0.5, 1.0]);
    let p = [5.4, 5.45, 5.6];
    let grid = Grid::new([12, 12, 12], [1.0, 1.0, 1.5]);
    let s = samples(&grid, &planes_through(p, &[n]));
    let cube = cube_of(&grid, p);
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube).unwrap();
    assert_eq!(v.class, VertexClass::Smooth);
    assert_eq!(v.rank, 1);
    assert!(!v.is_candidate());
    let x0 = pos.crossing_centroid(&s, cube).unwrap();
    let want = sub(x0, n.map(|c| c * (dot(n, x0) - dot(n, p))));
    assert!(
        norm(sub(v.position, want)) <= 1e-5,
        "{:?} vs {want:?}",
        v.position
    );
}

#[test]
fn extended_set_reaches_past_zeroed_corners() {
    // RELIABLEGRAD-like: every gradient within index L∞ 1.5 of the corner is
    // rejected, so all 8 corners of the corner's cube are zero.
    let corner = [5.25, 5.5, 5.25];
    let (grid, mut s, cube) = box_corner_case([1.0; 3], corner);
    let near = |v: [i64; 3]| (0..3).all(|d| (v[d] as f64 - corner[d]).abs() <= 1.5);
    s.zero_gradients_where(near);
    let mut dc = positioner(grid, GradientSet::CubeCorners);
    let d = dc.position(&s, cube).unwrap();
    assert_eq!(d.fallback, Fallback::NoGradient);

    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, cube).unwrap();
    assert_eq!(v.class, VertexClass::Corner);
    assert!(norm(sub(v.position, corner)) <= 1e-6, "{:?}", v.position);
    let stats = pos.last_stats();
    assert!(stats.component >= 27, "{stats:?}");
    // Every chosen vertex is on the boundary of the zeroed block, none inside it.
    for sv in pos.last_selection() {
        assert!(!near(sv.vertex));
    }
    assert!(selected_vertices(&pos).contains(&[5, 3, 5]));
}

#[test]
fn g_prime_rule_refuses_reliable_vertices_inside_the_boundary() {
    // All gradients reliable: G′ = Q_c, so vertex (5,3,5), two steps from c, is
    // not a candidate although it is bipolar and its plane meets the block
    // (it is chosen in `extended_set_reaches_past_zeroed_corners`, same data).
    let corner = [5.25, 5.5, 5.25];
    let (grid, s, cube) = box_corner_case([1.0; 3], corner);
    let mut pos = positioner(grid, GradientSet::Extended);
    pos.position(&s, cube).unwrap();
    let chosen = selected_vertices(&pos);
    assert!(!chosen.contains(&[5, 3, 5]));
    assert_eq!(pos.last_stats().component, 8);
    // Only c's corners and their direct neighbours are ever chosen.
    for v in &chosen {
        let excess: i64 = (0..3)
            .map(|d| (cube[d] - v[d]).max(v[d] - cube[d] - 1).max(0))
            .sum();
        assert!(excess <= 1, "{v:?} is not a corner or a corner's neighbour");
    }
}

#[test]
fn bipolar_filter_excludes_a_vertex() {
    let corner = [5.25, 5.5, 5.25];
    let (grid, mut s, cube) = box_corner_case([1.0; 3], corner);
    // (5,5,7): neighbour of corner (5,5,6), gradient (0,0,-1) whose plane z = 5.25
    // crosses the block, but all its neighbours are below the isovalue.
    let v = [5, 5, 7];
    let mut pos = positioner(grid, GradientSet::Extended);
    pos.position(&s, cube).unwrap();
    assert!(!selected_vertices(&pos).contains(&v));
    let before = pos.last_stats();
    assert!(before.not_bipolar >= 1);
    // Make one of its edges bipolar (the neighbour (5,5,8) ≥ iso) without
    // touching its own scalar or gradient: now it is chosen.
    s.set_scalar([5, 5, 8], 1.0);
    pos.position(&s, cube).unwrap();
    assert!(selected_vertices(&pos).contains(&v));
    assert_eq!(pos.last_stats().not_bipolar, before.not_bipolar - 1);
}

#[test]
fn plane_filter_excludes_a_vertex() {
    let corner = [5.25, 5.5, 5.25];
    let (grid, mut s, cube) = box_corner_case([1.0; 3], corner);
    let mut pos = positioner(grid, GradientSet::Extended);
    pos.position(&s, cube).unwrap();
    let before = pos.last_stats();
    // Corner (6,5,5) (s = -0.75, x-piece) is chosen with its true gradient.
    let v = [6, 5, 5];
    assert!(selected_vertices(&pos).contains(&v));
    // A 100× weaker gradient in the same direction puts its plane 75 voxels away.
    s.set_gradient(v, [-0.01, 0.0, 0.0]);
    pos.position(&s, cube).unwrap();
    assert!(!selected_vertices(&pos).contains(&v));
    assert_eq!(pos.last_stats().plane_misses, before.plane_misses + 1);
}

#[test]
fn cube_corners_set_uses_only_the_corners() {
    let corner = [5.3, 5.6, 5.2];
    let normals = [
        unit([1.0, 0.2, 0.1]),
        unit([-0.1, 1.0, 0.25]),
        unit([0.15, -0.2, 1.0]),
    ];
    let grid = Grid::new([12, 12, 12], [1.0; 3]);
    let mut s = samples(&grid, &planes_through(corner, &normals));
    let cube = cube_of(&grid, corner);
    let mut dc = positioner(grid, GradientSet::CubeCorners);
    let a = dc.position(&s, cube).unwrap();
    let chosen = selected_vertices(&dc);
    assert_eq!(chosen.len(), 8);
    for v in &chosen {
        assert!(
            (0..3).all(|d| v[d] == cube[d] || v[d] == cube[d] + 1),
            "{v:?}"
        );
    }
    // Garbage at a non-corner vertex changes nothing for CubeCorners...
    let mut ext = positioner(grid, GradientSet::Extended);
    let e1 = ext.position(&s, cube).unwrap();
    s.set_gradient([cube[0], cube[1] - 1, cube[2]], [0.3, 5.0, -2.0]);
    s.set_gradient([cube[0] - 1, cube[1], cube[2]], [3.0, -1.0, 0.5]);
    assert_eq!(dc.position(&s, cube).unwrap(), a);
    // ... but does for the extended set, which looks there.
    let e2 = ext.position(&s, cube).unwrap();
    assert_ne!(e1.position, e2.position);
}

/// Cube (5,5,5) of a 12³ grid with s = x − 5.5 and gradients only where set.
fn hand_built() -> (Grid, ArraySamples) {
    let grid = Grid::new([12, 12, 12], [1.0; 3]);
    let s = ArraySamples::from_fn(&grid, |p| ((p[0] - 5.5) as f32, [0.0; 3])).unwrap();
    (grid, s)
}

/// Gives vertex `v` the gradient along `n` whose isovalue plane is n·x = d.
fn set_plane(s: &mut ArraySamples, v: [i64; 3], n: [f64; 3], d: f64) {
    let sv = s.scalar(v).unwrap() as f64;
    let m = sv / (dot(n, v.map(|c| c as f64)) - d);
    s.set_gradient(v, n.map(|c| (c * m) as f32));
}

/// The cube c = (5, 5, 5) of [`hand_built`] with two planes that meet 4 voxels
/// from its centre: x = 5.5 at its lower corners, a plane at 45° to it through
/// (9.5, 5.5, ·) at its upper ones.
fn far_edge_samples() -> (Grid, ArraySamples) {
    let (grid, mut s) = hand_built();
    let n1 = [1.0, 0.0, 0.0];
    let a = 45f64.to_radians();
    let n2 = [a.cos(), a.sin(), 0.0];
    let d2 = dot(n2, [9.5, 5.5, 5.5]);
    for v in crate::dmc::CORNER_OFFSETS.map(|o| o.map(|c| 5 + c as i64)) {
        if v[2] == 5 {
            set_plane(&mut s, v, n1, 5.5);
        } else {
            set_plane(&mut s, v, n2, d2);
        }
    }
    (grid, s)
}

#[test]
fn far_edge_point_retries_with_one_singular_value() {
    // k = 2 is beyond far_dist 2; the k = 1 point is 1.5 voxels out, allowed
    // when smooth points may lie as far out as any (the paper).
    let (grid, s) = far_edge_samples();
    let params = PositionParams {
        gradient_set: GradientSet::CubeCorners,
        smooth_far_dist: 2.0,
        min_sharp_planes: 0,
        ..PositionParams::default()
    };
    let mut pos = Positioner::new(grid, 0.0, params).unwrap();
    let v = pos.position(&s, [5, 5, 5]).unwrap();
    assert_eq!(v.fallback, Fallback::Reduced { from: 2 });
    assert_eq!(v.rank, 1);
    assert_eq!(v.class, VertexClass::Smooth);
    assert!(!v.is_candidate());
    assert!(v.linf_dist <= 1.5);
    assert!(v.singular_values[1] >= 0.1);
}

#[test]
fn smooth_point_outside_its_cube_falls_back_to_the_centroid() {
    // By default a k = 1 point must lie inside its cube: the retry's point,
    // 1.5 voxels out, is refused and the vertex is the crossing centroid.
    let (grid, s) = far_edge_samples();
    let mut pos = positioner(grid, GradientSet::CubeCorners);
    let v = pos.position(&s, [5, 5, 5]).unwrap();
    assert_eq!(v.fallback, Fallback::FarCentroid { from: 2 });
    assert_eq!(v.class, VertexClass::Smooth);
    assert!(v.linf_dist <= 0.5, "{}", v.linf_dist);
}

#[test]
fn far_plane_falls_back_to_the_centroid() {
    // Only the x = 5 corners have gradients, 100× too weak: their planes are x = 55.
    let (grid, mut s) = hand_built();
    for v in crate::dmc::CORNER_OFFSETS.map(|o| o.map(|c| 5 + c as i64)) {
        if v[0] == 5 {
            s.set_gradient(v, [0.01, 0.0, 0.0]);
        }
    }
    let mut pos = positioner(grid, GradientSet::CubeCorners);
    let v = pos.position(&s, [5, 5, 5]).unwrap();
    assert_eq!(v.fallback, Fallback::FarCentroid { from: 1 });
    assert_eq!(v.class, VertexClass::Smooth);
    assert_eq!(v.num_gradients, 4);
    assert!(!v.is_candidate());
    let x0 = pos.crossing_centroid(&s, [5, 5, 5]).unwrap();
    assert_eq!(v.position, x0);
    assert!(norm(sub(x0, [5.5, 5.5, 5.5])) < 1e-12);
}

#[test]
fn no_gradient_gives_the_centroid_and_rank_zero() {
    let (grid, s) = hand_built();
    for set in [GradientSet::Extended, GradientSet::CubeCorners] {
        let mut pos = positioner(grid, set);
        let v = pos.position(&s, [5, 5, 5]).unwrap();
        assert_eq!(v.fallback, Fallback::NoGradient);
        assert_eq!(
            (v.rank, v.class, v.num_gradients),
            (0, VertexClass::Smooth, 0)
        );
        assert_eq!(v.edge_dir, [0.0; 3]);
        assert!(!v.is_candidate());
        assert!(norm(sub(v.position, [5.5, 5.5, 5.5])) < 1e-12);
    }
}

#[test]
fn patch_centroid_averages_the_patch_edges() {
    // Corners 0 and 7 of cube (0,0,0) above the isovalue: two patches.
    let grid = Grid::new([2, 2, 2], [1.0, 1.0, 2.0]);
    let vals = [1.0f32, -1.0, -1.0, -3.0, -3.0, -3.0, -3.0, 1.0];
    let s = ArraySamples::new([2, 2, 2], vals.to_vec(), vec![[0.0; 3]; 8]).unwrap();
    let pos = positioner(grid, GradientSet::Extended);
    // Patch around corner 0: edges 0 (x), 4 (y), 8 (z); crossings at t = 0.5,
    // 0.5, 0.25 → world (0.5,0,0), (0,0.5,0), (0,0,0.5).
    let c = pos.patch_centroid(&s, [0, 0, 0], &[0, 4, 8]).unwrap();
    let want = [0.5 / 3.0, 0.5 / 3.0, 0.5 / 3.0];
    assert!(norm(sub(c, want)) < 1e-12, "{c:?}");
    assert!(pos.patch_centroid(&s, [0, 0, 0], &[12]).is_err());
    assert!(pos.patch_centroid(&s, [0, 0, 0], &[]).is_err());
}

#[test]
fn bad_cubes_and_parameters_are_errors_not_panics() {
    let (grid, s) = hand_built();
    let mut pos = positioner(grid, GradientSet::Extended);
    assert!(pos.position(&s, [0, 0, 0]).is_err()); // not active
    assert!(pos.position(&s, [11, 5, 5]).is_err()); // off the grid
    assert!(pos.position(&s, [-1, 5, 5]).is_err());
    assert!(pos.position(&s, [i64::MAX, i64::MIN, 5]).is_err());
    let mut sel = GradientSelector::new(8).unwrap();
    for cube in [
        [i64::MAX; 3],
        [i64::MIN; 3],
        [i64::MAX - 2, 0, 0],
        [-3, -3, -3],
    ] {
        assert!(sel
            .select(&s, &grid, cube, 0.0, GradientSet::Extended)
            .is_empty());
        assert!(sel
            .select(&s, &grid, cube, 0.0, GradientSet::CubeCorners)
            .is_empty());
    }
    let (mut sc, mut gr) = ([0.0f32; 8], [[0.0f32; 3]; 8]);
    assert_eq!(s.row([i64::MIN, 0, 0], &mut sc, &mut gr), 0);
    assert_eq!(s.row([i64::MAX, 0, 0], &mut sc, &mut gr), 0);
    assert_eq!(s.row([-3, 2, 2], &mut sc, &mut gr), 0b1111_1000);
    assert_eq!(s.row([9, 2, 2], &mut sc, &mut gr), 0b0000_0111);
    assert_eq!(sc[0], s.scalar([9, 2, 2]).unwrap());
    for bad in [
        PositionParams {
            sv_threshold: 0.0,
            ..Default::default()
        },
        PositionParams {
            merge_subgrid: 17,
            ..Default::default()
        },
        PositionParams {
            far_dist: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(Positioner::new(grid, 0.0, bad).is_err());
    }
    assert!(Positioner::new(grid, f32::NAN, PositionParams::default()).is_err());
    let flat = Grid::new([12, 12, 12], [1.0, 0.0, 1.0]);
    assert!(Positioner::new(flat, 0.0, PositionParams::default()).is_err());
}

#[test]
fn nan_and_garbage_data_do_not_panic() {
    let corner = [5.25, 5.5, 5.25];
    let (grid, mut s, _) = box_corner_case([1.0; 3], corner);
    s.set_scalar([5, 6, 6], f32::NAN);
    s.set_scalar([4, 4, 4], f32::INFINITY);
    s.set_gradient([5, 4, 5], [f32::NAN, 1.0, 0.0]);
    s.set_gradient([4, 5, 5], [f32::INFINITY, 0.0, 0.0]);
    s.set_gradient([6, 6, 5], [1e-38, 0.0, 0.0]);
    s.set_gradient([6, 5, 6], [3e38, 3e38, 3e38]);
    for cube in [[5, 5, 5], [0, 0, 0], [10, 10, 10], [5, 5, 0]] {
        let mut pos = positioner(grid, GradientSet::Extended);
        if let Ok(v) = pos.position(&s, cube) {
            assert!(v.position.iter().all(|c| c.is_finite()));
        }
    }
}

#[test]
fn boundary_cubes_see_a_clipped_subgrid() {
    // The corner in the first cube of the grid: the subgrid hangs off the grid.
    let corner = [0.25, 0.5, 0.375];
    let grid = Grid::new([6, 6, 6], [1.0; 3]);
    let s = samples(&grid, &planes_through(corner, &AXES));
    let mut pos = positioner(grid, GradientSet::Extended);
    let v = pos.position(&s, [0, 0, 0]).unwrap();
    assert_eq!(v.class, VertexClass::Corner);
    assert!(norm(sub(v.position, corner)) <= 1e-6);
    for sv in pos.last_selection() {
        assert!(sv.vertex.iter().all(|&c| (0..6).contains(&c)));
    }
}

#[test]
fn subgrid_centring_and_window() {
    assert_eq!(subgrid_offsets(8), (-3, 4));
    assert_eq!(subgrid_offsets(7), (-3, 3));
    assert_eq!(subgrid_offsets(2), (0, 1));
    assert_eq!(PositionParams::default().window_reach(), (3, 4));
    let dc = PositionParams {
        gradient_set: GradientSet::CubeCorners,
        ..Default::default()
    };
    assert_eq!(dc.window_reach(), (0, 1));
}

#[test]
fn smaller_subgrid_cannot_reach_far_gradients() {
    // With zeros within L∞ 1.5 of the corner the reliable ones start at offset
    // −2 / +2 from c; a 4×4×4 subgrid (−1 ..= 2) sees only part of them.
    let corner = [5.25, 5.5, 5.25];
    let (grid, mut s, cube) = box_corner_case([1.0; 3], corner);
    s.zero_gradients_where(|v| (0..3).all(|d| (v[d] as f64 - corner[d]).abs() <= 1.5));
    let params = PositionParams {
        merge_subgrid: 4,
        ..Default::default()
    };
    let mut small = Positioner::new(grid, 0.0, params).unwrap();
    small.position(&s, cube).unwrap();
    let mut big = positioner(grid, GradientSet::Extended);
    big.position(&s, cube).unwrap();
    assert!(small.last_selection().len() < big.last_selection().len());
    for sv in small.last_selection() {
        assert!((0..3).all(|d| (-1..=2).contains(&(sv.vertex[d] - cube[d]))));
    }
}

/// A source that only has the two required methods, so the default
/// [`GridSamples::row`] is used.
struct PerVertex<'a>(&'a ArraySamples);

impl GridSamples for PerVertex<'_> {
    fn scalar(&self, v: [i64; 3]) -> Option<f32> {
        self.0.scalar(v)
    }
    fn gradient(&self, v: [i64; 3]) -> Option<[f32; 3]> {
        self.0.gradient(v)
    }
}

/// A small deterministic generator (64-bit LCG) for randomised cases.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() * n as f64) as usize % n
    }
}

/// The extended gradient set computed straight from the definition of paper
/// Section 6 (breadth-first G′, per-vertex tests): the reference the
/// bit-parallel selector must match.
fn reference_selection(
    s: &ArraySamples,
    grid: &Grid,
    cube: [i64; 3],
    iso: f32,
    n: usize,
) -> Vec<[i64; 3]> {
    use std::collections::{HashSet, VecDeque};
    let (lo, hi) = subgrid_offsets(n);
    let in_s = |v: [i64; 3]| (0..3).all(|d| (cube[d] + lo..=cube[d] + hi).contains(&v[d]));
    let on = |v: [i64; 3]| in_s(v) && s.scalar(v).is_some();
    let good = |g: [f32; 3]| g.iter().all(|c| c.is_finite()) && g.iter().any(|&c| c != 0.0);
    let usable_at = |v: [i64; 3]| on(v) && good(s.gradient(v).unwrap());
    let below = |v: [i64; 3]| {
        let x = s.scalar(v).unwrap();
        x < iso || x.is_nan()
    };
    let nbrs = |v: [i64; 3]| {
        let mut out = Vec::new();
        for d in 0..3 {
            for step in [-1, 1] {
                let mut w = v;
                w[d] += step;
                if on(w) {
                    out.push(w);
                }
            }
        }
        out
    };
    let corners: Vec<[i64; 3]> = crate::dmc::CORNER_OFFSETS
        .iter()
        .map(|o| [0, 1, 2].map(|d| cube[d] + o[d] as i64))
        .filter(|&v| on(v))
        .collect();
    let mut comp: HashSet<[i64; 3]> = corners.iter().copied().collect();
    let mut queue: VecDeque<[i64; 3]> = corners.iter().copied().collect();
    while let Some(v) = queue.pop_front() {
        for w in nbrs(v) {
            if !usable_at(w) && comp.insert(w) {
                queue.push_back(w);
            }
        }
    }
    let mut out = Vec::new();
    for z in cube[2] + lo..=cube[2] + hi {
        for y in cube[1] + lo..=cube[1] + hi {
            for x in cube[0] + lo..=cube[0] + hi {
                let v = [x, y, z];
                if !usable_at(v) {
                    continue;
                }
                let corner = corners.contains(&v);
                let boundary = !comp.contains(&v) && nbrs(v).iter().any(|w| comp.contains(w));
                let bipolar = nbrs(v).iter().any(|&w| below(w) != below(v));
                let (sv, g) = (s.scalar(v).unwrap() as f64, s.gradient(v).unwrap());
                // Plane meets [c−1, c+2]³: evaluate s + g′·(u − v) − iso at all 8 box corners.
                let vals: Vec<f64> = (0..8)
                    .map(|k| {
                        (0..3).fold(sv - iso as f64, |acc, d| {
                            let u = cube[d] as f64 + if k >> d & 1 == 1 { 2.0 } else { -1.0 };
                            acc + g[d] as f64 * grid.spacing[d] * (u - v[d] as f64)
                        })
                    })
                    .collect();
                let meets = vals.iter().any(|&f| f <= 0.0) && vals.iter().any(|&f| f >= 0.0);
                if (corner || boundary) && bipolar && meets {
                    out.push(v);
                }
            }
        }
    }
    out
}

/// Scalars uniform in [−1, 1) with 1 % NaN, gradients zero with probability
/// `zero_share`, else uniform in [−1, 1)³.
fn random_field(rng: &mut Lcg, dims: [usize; 3], zero_share: f64) -> ArraySamples {
    let nv = dims.iter().product::<usize>();
    let scalars: Vec<f32> = (0..nv)
        .map(|_| {
            if rng.next() < 0.01 {
                f32::NAN
            } else {
                (rng.next() * 2.0 - 1.0) as f32
            }
        })
        .collect();
    let grads: Vec<[f32; 3]> = (0..nv)
        .map(|_| {
            if rng.next() < zero_share {
                [0.0; 3]
            } else {
                [0; 3].map(|_| (rng.next() * 2.0 - 1.0) as f32)
            }
        })
        .collect();
    ArraySamples::new(dims, scalars, grads).unwrap()
}

#[test]
fn bit_parallel_selection_matches_the_definition() {
    let mut rng = Lcg(0x5eed);
    let dims = [10usize, 9, 11];
    let grid = Grid::new(dims, [1.0, 0.7, 1.5]);
    for case in 0..300 {
        let zero_share = 0.2 + 0.6 * rng.next();
        let s = random_field(&mut rng, dims, zero_share);
        let n = 2 + rng.below(9);
        let cube = [0, 1, 2].map(|d| rng.below(dims[d] - 1) as i64);
        let mut sel = GradientSelector::new(n).unwrap();
        let got: Vec<[i64; 3]> = sel
            .select(&s, &grid, cube, 0.0, GradientSet::Extended)
            .iter()
            .map(|g| g.vertex)
            .collect();
        let want = reference_selection(&s, &grid, cube, 0.0, n);
        assert_eq!(got, want, "case {case}: n {n}, cube {cube:?}");
        // The per-vertex default of GridSamples::row gives the same selection.
        let slow: Vec<[i64; 3]> = sel
            .select(&PerVertex(&s), &grid, cube, 0.0, GradientSet::Extended)
            .iter()
            .map(|g| g.vertex)
            .collect();
        assert_eq!(slow, want);
    }
}

#[test]
fn vertex_facts_give_the_same_selection_cube_after_cube() {
    let mut rng = Lcg(0xfac7);
    let dims = [12usize, 11, 10];
    let grid = Grid::new(dims, [1.0, 0.7, 1.5]);
    let s = random_field(&mut rng, dims, 0.5);
    let mut facts = VertexFacts::new();
    let (mut plain, mut cached) = (
        GradientSelector::new(8).unwrap(),
        GradientSelector::new(8).unwrap(),
    );
    let mut crossings = 0;
    // Two isovalues through one cache: the second must not see the first's.
    for iso in [0.0f32, 0.3] {
        for z in 0..dims[2] as i64 - 1 {
            for y in 0..dims[1] as i64 - 1 {
                for x in 0..dims[0] as i64 - 1 {
                    let c = [x, y, z];
                    let want = plain
                        .select(&s, &grid, c, iso, GradientSet::Extended)
                        .to_vec();
                    let got = cached.select_with(
                        &s,
                        &grid,
                        c,
                        iso,
                        GradientSet::Extended,
                        Some(&mut facts),
                    );
                    // Bit patterns: a NaN scalar gives NaN crossings.
                    let bits = |gs: &[SelectedGradient]| -> Vec<_> {
                        gs.iter()
                            .map(|g| (g.vertex, g.crossing.map(|p| p.map(f64::to_bits))))
                            .collect()
                    };
                    assert_eq!(got.len(), want.len());
                    assert_eq!(bits(got), bits(&want), "cube {c:?} iso {iso}");
                    crossings += want.iter().filter(|g| g.crossing.is_some()).count();
                }
            }
        }
    }
    assert!(crossings > 1000, "{crossings}");
}
