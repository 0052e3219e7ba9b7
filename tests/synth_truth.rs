//! Ground truth of the synthetic shapes: corner and edge counts, dihedral angles,
//! placement under rotation, JSON round trip, distances to the true surface.

use crease::synth::{ground_truth, GroundTruth, Shape, SynthSpec};

fn spec(shape: Shape) -> SynthSpec {
    SynthSpec {
        shape,
        dims: [40, 40, 40],
        ..Default::default()
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Equal up to the last bit serde_json's float parser may lose.
fn assert_same(a: &GroundTruth, b: &GroundTruth) {
    assert_eq!(
        (&a.shape, a.dims, &a.dtype, a.expected_degree),
        (&b.shape, b.dims, &b.dtype, b.expected_degree)
    );
    assert_eq!(
        (a.corners.len(), a.sharp_edges.len()),
        (b.corners.len(), b.sharp_edges.len())
    );
    for (x, y) in a.corners.iter().zip(&b.corners) {
        assert!(dist(x.position, y.position) < 1e-12 && x.edges == y.edges);
    }
    for (x, y) in a.sharp_edges.iter().zip(&b.sharp_edges) {
        assert_eq!(
            (x.polyline.len(), x.convex, x.closed),
            (y.polyline.len(), y.convex, y.closed)
        );
        assert!(
            (x.dihedral_deg - y.dihedral_deg).abs() < 1e-12 && (x.length - y.length).abs() < 1e-12
        );
    }
    assert_eq!(a.geometry.shape, b.geometry.shape);
    assert!((a.isovalue - b.isovalue).abs() < 1e-9);
}

#[test]
fn axis_aligned_box_has_8_corners_of_degree_3_and_12_right_angle_edges() {
    let s = SynthSpec {
        size: Some([10.0, 12.0, 14.0]),
        ..spec(Shape::Box)
    };
    let t = ground_truth(&s);
    assert_eq!(t.shape, "box");
    assert_eq!(t.corners.len(), 8);
    assert!(t.corners.iter().all(|c| c.edges == 3));
    assert_eq!(t.sharp_edges.len(), 12);
    for e in &t.sharp_edges {
        assert!((e.dihedral_deg - 90.0).abs() < 1e-12, "{}", e.dihedral_deg);
        assert!(e.convex && !e.closed);
        assert_eq!(e.polyline.len(), 2);
    }
    assert!((t.total_edge_length() - 4.0 * (10.0 + 12.0 + 14.0)).abs() < 1e-9);
    assert_eq!(
        (
            t.expected_degree.deg1,
            t.expected_degree.deg3,
            t.expected_degree.gt3
        ),
        (0, 8, 0)
    );
    // Corners at centre ± half sizes: the centre of a 40³ grid is 19.5.
    for c in &t.corners {
        let off = [0, 1, 2].map(|d| (c.position[d] - 19.5).abs());
        assert!(
            (off[0] - 5.0).abs() < 1e-12
                && (off[1] - 6.0).abs() < 1e-12
                && (off[2] - 7.0).abs() < 1e-12
        );
    }
    // Every edge end is a corner.
    for e in &t.sharp_edges {
        for p in &e.polyline {
            assert!(t.corners.iter().any(|c| dist(c.position, *p) < 1e-9));
        }
    }
}

#[test]
fn block_has_16_corners_24_edges_2_of_them_concave() {
    let t = ground_truth(&spec(Shape::Block));
    assert_eq!(t.corners.len(), 16);
    assert!(t.corners.iter().all(|c| c.edges == 3));
    assert_eq!(t.sharp_edges.len(), 24);
    assert_eq!(t.sharp_edges.iter().filter(|e| !e.convex).count(), 2);
    assert!(t
        .sharp_edges
        .iter()
        .all(|e| (e.dihedral_deg - 90.0).abs() < 1e-12));
    assert_eq!((t.expected_degree.deg3, t.expected_degree.gt3), (16, 0));
    // Each corner is the end of exactly 3 edges.
    for c in &t.corners {
        let n = t
            .sharp_edges
            .iter()
            .flat_map(|e| [e.polyline[0], e.polyline[1]])
            .filter(|p| dist(*p, c.position) < 1e-9)
            .count();
        assert_eq!(n, 3, "corner {:?}", c.position);
    }
    // The concave edges run along y at the two inner step corners.
    for e in t.sharp_edges.iter().filter(|e| !e.convex) {
        let d = [0, 1, 2].map(|i| (e.polyline[1][i] - e.polyline[0][i]).abs());
        assert!(d[0] < 1e-12 && d[2] < 1e-12 && d[1] > 1.0);
    }
}

#[test]
fn cylinder_flange_and_octahedron_counts() {
    let c = ground_truth(&spec(Shape::Cylinder));
    assert!(c.corners.is_empty());
    assert_eq!(c.sharp_edges.len(), 2);
    assert!(c
        .sharp_edges
        .iter()
        .all(|e| e.closed && e.convex && (e.dihedral_deg - 90.0).abs() < 1e-12));
    assert_eq!((c.expected_degree.deg3, c.expected_degree.gt3), (0, 0));

    let f = ground_truth(&spec(Shape::Flange));
    assert!(f.corners.is_empty());
    assert_eq!(f.sharp_edges.len(), 4);
    assert_eq!(f.sharp_edges.iter().filter(|e| !e.convex).count(), 1);
    assert!(f
        .sharp_edges
        .iter()
        .all(|e| (e.dihedral_deg - 90.0).abs() < 1e-12));

    let o = ground_truth(&spec(Shape::Octahedron));
    assert_eq!(o.corners.len(), 6);
    assert!(o.corners.iter().all(|c| c.edges == 4));
    assert_eq!(o.sharp_edges.len(), 12);
    let octa = 180.0 - (1.0f64 / 3.0).acos().to_degrees();
    assert!((octa - 109.471_220_634_490_7).abs() < 1e-9);
    assert!(o
        .sharp_edges
        .iter()
        .all(|e| (e.dihedral_deg - octa).abs() < 1e-9 && e.convex));
    assert_eq!((o.expected_degree.deg3, o.expected_degree.gt3), (0, 6));
}

#[test]
fn circles_are_closed_polylines_with_segments_under_a_quarter_voxel() {
    let s = SynthSpec {
        spacing: [0.5, 0.5, 0.7],
        rotate_deg: [20.0, 35.0, -10.0],
        ..spec(Shape::Flange)
    };
    let t = ground_truth(&s);
    for e in &t.sharp_edges {
        assert!(e.closed);
        assert!(dist(e.polyline[0], *e.polyline.last().unwrap()) < 1e-12);
        let mut len = 0.0;
        for w in e.polyline.windows(2) {
            let d = dist(w[0], w[1]);
            assert!(d <= 0.25 * 0.5 + 1e-12, "segment {d}");
            len += d;
        }
        assert!(
            len <= e.length && len > e.length * (1.0 - 1e-3),
            "{len} vs {}",
            e.length
        );
        // Every point lies on the true surface.
        for p in &e.polyline {
            assert!(t.distance_to_surface(*p) < 1e-9);
        }
    }
}

#[test]
fn rotated_box_corners_are_r_applied_to_the_unrotated_ones() {
    let base = SynthSpec {
        size: Some([9.0, 11.0, 13.0]),
        ..spec(Shape::Box)
    };
    let (rx, ry, rz) = (30f64, -20f64, 50f64);
    let rotated = SynthSpec {
        rotate_deg: [rx, ry, rz],
        ..base.clone()
    };
    let c = base.center();
    // R = Rz·Ry·Rx built here independently.
    let rot = |v: [f64; 3]| {
        let (s, k) = rx.to_radians().sin_cos();
        let v = [v[0], k * v[1] - s * v[2], s * v[1] + k * v[2]];
        let (s, k) = ry.to_radians().sin_cos();
        let v = [k * v[0] + s * v[2], v[1], -s * v[0] + k * v[2]];
        let (s, k) = rz.to_radians().sin_cos();
        [k * v[0] - s * v[1], s * v[0] + k * v[1], v[2]]
    };
    let t0 = ground_truth(&base);
    let t1 = ground_truth(&rotated);
    assert_eq!(t0.corners.len(), t1.corners.len());
    for (a, b) in t0.corners.iter().zip(&t1.corners) {
        let local = [0, 1, 2].map(|d| a.position[d] - c[d]);
        let r = rot(local);
        let expect = [0, 1, 2].map(|d| c[d] + r[d]);
        assert!(
            dist(expect, b.position) < 1e-12,
            "{expect:?} vs {:?}",
            b.position
        );
    }
    // Rotation keeps the angles.
    assert!(t1
        .sharp_edges
        .iter()
        .all(|e| (e.dihedral_deg - 90.0).abs() < 1e-12));
}

#[test]
fn distance_to_surface_on_known_points_and_after_a_json_round_trip() {
    let s = SynthSpec {
        size: Some([10.0, 10.0, 10.0]),
        center: Some([20.0, 20.0, 20.0]),
        rotate_deg: [0.0, 0.0, 45.0],
        ..spec(Shape::Box)
    };
    let t = ground_truth(&s);
    let back = GroundTruth::from_json(&t.to_json(), "truth.json").unwrap();
    assert_same(&back, &t);
    // A 45° turn about z: the face x' = 5 lies along the diagonal direction (1,1)/√2.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for truth in [&t, &back] {
        assert!((truth.distance_to_surface([20.0, 20.0, 20.0]) - 5.0).abs() < 1e-12);
        assert!((truth.signed_distance([20.0, 20.0, 20.0]) + 5.0).abs() < 1e-12);
        let p = [20.0 + 7.0 * h, 20.0 + 7.0 * h, 20.0];
        assert!((truth.distance_to_surface(p) - 2.0).abs() < 1e-12);
        assert!((truth.distance_to_surface([20.0, 20.0, 26.0]) - 1.0).abs() < 1e-12);
        // Beyond a rotated corner (5√2 along x from the centre), 1 farther out.
        let p = [20.0 + 5.0 * 2f64.sqrt() + 1.0, 20.0, 20.0];
        assert!((truth.signed_distance(p) - 1.0).abs() < 1e-12);
    }
    let e = GroundTruth::from_json("{\"shape\": 3}", "bad.json").unwrap_err();
    assert!(e.to_string().contains("bad.json"));
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn truth_json_has_the_documented_fields() {
    let t = ground_truth(&spec(Shape::Block));
    let v: serde_json::Value = serde_json::from_str(&t.to_json()).unwrap();
    assert_eq!(v["isovalue"], 15500.0);
    assert_eq!(v["shape"], "block");
    assert_eq!(v["expected_degree"]["1"], 0);
    assert_eq!(v["expected_degree"]["3"], 16);
    assert_eq!(v["expected_degree"]["gt3"], 0);
    assert_eq!(v["corners"][0]["edges"], 3);
    assert!(v["corners"][0]["position"].as_array().unwrap().len() == 3);
    let e = &v["sharp_edges"][0];
    for k in ["polyline", "dihedral_deg", "convex", "length"] {
        assert!(!e[k].is_null(), "{k}");
    }
    assert_eq!(v["geometry"]["shape"], "block");
}

#[test]
fn truth_file_is_written_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.json");
    let t = ground_truth(&spec(Shape::Octahedron));
    t.write(&p).unwrap();
    assert_same(&GroundTruth::read(&p).unwrap(), &t);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(leftovers.len(), 1);
    assert!(t.write(dir.path().join("missing/dir/t.json")).is_err());
}
