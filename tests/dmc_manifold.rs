//! Dual Marching Cubes, through the public API only: the mesh of every slab call
//! together is a closed, consistently oriented 2-manifold with the right topology,
//! and so is the marching-cubes mesh obtained by fan-triangulating the patch loops.

use crease::dmc::{PatchRef, SlabDmc, SlabExtractor, CORNER_OFFSETS, EDGE_AXIS, EDGE_CORNERS};
use crease::volume::SliceWindow;
use std::collections::{BTreeMap, HashMap};

/// A volume in memory, x fastest.
struct Volume {
    dims: [usize; 3],
    data: Vec<f32>,
}

impl Volume {
    fn from_fn(dims: [usize; 3], mut f: impl FnMut(f64, f64, f64) -> f64) -> Self {
        let mut data = Vec::with_capacity(dims.iter().product());
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    data.push(f(x as f64, y as f64, z as f64) as f32);
                }
            }
        }
        Volume { dims, data }
    }

    fn at(&self, p: [usize; 3]) -> f32 {
        self.data[(p[2] * self.dims[1] + p[1]) * self.dims[0] + p[0]]
    }
}

/// Both meshes of one run, plus counters.
struct Meshes {
    /// DMC: quads over patch vertices.
    dmc: Vec<Vec<usize>>,
    dmc_pos: Vec<[f64; 3]>,
    /// Marching cubes: fan triangles over grid-edge vertices.
    mc: Vec<Vec<usize>>,
    mc_pos: Vec<[f64; 3]>,
    split_faces: usize,
    patches: usize,
}

/// Runs the slab extractor for every z with a 5-slice window, as the pipeline does.
fn extract(vol: &Volume, iso: f32) -> Vec<SlabDmc> {
    let [nx, ny, nz] = vol.dims;
    let len = nx * ny;
    let mut window = SliceWindow::new(len, 5, nz);
    let mut ex = SlabExtractor::new(vol.dims, iso).unwrap();
    let mut slabs = Vec::new();
    for z in 0..nz - 1 {
        while window.next_z() <= (z + SlabExtractor::WINDOW_AHEAD).min(nz - 1) {
            let k = window.next_z();
            window.push(&vol.data[k * len..(k + 1) * len]);
        }
        let mut out = SlabDmc::default();
        ex.extract(&window, z, &mut out).unwrap();
        slabs.push(out);
    }
    slabs
}

/// Midpoint of cube edge `e` of the cube at `c`, in grid coordinates.
fn edge_mid(c: [u32; 3], e: u8) -> [f64; 3] {
    let [a, b] = EDGE_CORNERS[e as usize];
    let (oa, ob) = (CORNER_OFFSETS[a as usize], CORNER_OFFSETS[b as usize]);
    [0, 1, 2].map(|k| c[k] as f64 + (oa[k] + ob[k]) as f64 / 2.0)
}

/// The global key of cube edge `e` of cube `c`: its lower grid vertex and axis.
fn edge_key(c: [u32; 3], e: u8) -> ([u32; 3], u8) {
    let o = CORNER_OFFSETS[EDGE_CORNERS[e as usize][0] as usize];
    (
        [c[0] + o[0] as u32, c[1] + o[1] as u32, c[2] + o[2] as u32],
        EDGE_AXIS[e as usize],
    )
}

fn build(vol: &Volume, iso: f32) -> Meshes {
    let slabs = extract(vol, iso);
    let mut index: HashMap<PatchRef, usize> = HashMap::new();
    let mut m = Meshes {
        dmc: Vec::new(),
        dmc_pos: Vec::new(),
        mc: Vec::new(),
        mc_pos: Vec::new(),
        split_faces: 0,
        patches: 0,
    };
    let mut mc_index: HashMap<([u32; 3], u8), usize> = HashMap::new();
    for slab in &slabs {
        for cube in &slab.cubes {
            let table = cube.case.patches();
            assert_eq!(table.count(), cube.patches as usize);
            m.split_faces += usize::from(cube.case.split_face().is_some());
            for (p, lp) in table.loops().enumerate() {
                // DMC vertex at the centroid of its loop's edge midpoints.
                let mut c = [0.0; 3];
                for &e in lp {
                    let q = edge_mid(cube.cube, e);
                    (0..3).for_each(|k| c[k] += q[k] / lp.len() as f64);
                }
                let r = PatchRef {
                    cube: cube.cube,
                    patch: p as u8,
                };
                assert!(
                    index.insert(r, m.dmc_pos.len()).is_none(),
                    "patch listed twice"
                );
                m.dmc_pos.push(c);
                // Marching cubes: the loop itself, fan-triangulated.
                let ids: Vec<usize> = lp
                    .iter()
                    .map(|&e| {
                        let key = edge_key(cube.cube, e);
                        let next = m.mc_pos.len();
                        let id = *mc_index.entry(key).or_insert(next);
                        if id == next {
                            m.mc_pos.push(edge_mid(cube.cube, e));
                        }
                        id
                    })
                    .collect();
                for k in 1..ids.len() - 1 {
                    m.mc.push(vec![ids[0], ids[k], ids[k + 1]]);
                }
            }
        }
    }
    m.patches = m.dmc_pos.len();
    for slab in &slabs {
        for q in &slab.quads {
            check_quad_orientation(vol, iso, q);
            m.dmc.push(q.iter().map(|r| index[r]).collect());
        }
    }
    m
}

/// The quad's normal over cube centres points from the ≥ iso end of its edge to
/// the < iso end.
fn check_quad_orientation(vol: &Volume, iso: f32, q: &[PatchRef; 4]) {
    let c: Vec<[f64; 3]> = q.iter().map(|r| r.cube.map(|v| v as f64 + 0.5)).collect();
    let n = cross(sub(c[2], c[0]), sub(c[3], c[1]));
    // The shared edge: its axis is the one along which all four cubes agree; its
    // lower end is the largest cube index in the other two axes.
    let d = (0..3)
        .find(|&k| q.iter().all(|r| r.cube[k] == q[0].cube[k]))
        .unwrap();
    let lo: [usize; 3] = [0, 1, 2].map(|k| q.iter().map(|r| r.cube[k] as usize).max().unwrap());
    let mut hi = lo;
    hi[d] += 1;
    let (a, b) = (vol.at(lo) >= iso, vol.at(hi) >= iso);
    assert_ne!(a, b, "quad on a non-bipolar edge");
    let towards_below = if a { 1.0 } else { -1.0 };
    assert!(n[d] * towards_below > 0.0, "quad {q:?} faces the wrong way");
    // The four cubes are cyclic: consecutive ones are face neighbours.
    for k in 0..4 {
        let (p, r) = (q[k].cube, q[(k + 1) % 4].cube);
        let dist: u32 = (0..3).map(|i| p[i].abs_diff(r[i])).sum();
        assert_eq!(dist, 1);
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Every edge lies on exactly two faces, once in each direction; no face repeats
/// a vertex. Returns the number of edges.
fn check_edge_manifold(faces: &[Vec<usize>], what: &str) -> usize {
    let mut directed: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for f in faces {
        for k in 0..f.len() {
            let (a, b) = (f[k], f[(k + 1) % f.len()]);
            assert_ne!(a, b, "{what}: degenerate face {f:?}");
            *directed.entry((a, b)).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(
            n, 1,
            "{what}: edge {a}->{b} used {n} times in one direction"
        );
        assert_eq!(
            directed.get(&(b, a)),
            Some(&1),
            "{what}: edge {a}-{b} not shared twice"
        );
    }
    directed.len() / 2
}

/// Every vertex's link (the edges opposite it in its faces) is one single cycle.
fn check_vertex_manifold(faces: &[Vec<usize>], nv: usize, what: &str) {
    let mut link: Vec<Vec<(usize, usize)>> = vec![Vec::new(); nv];
    for f in faces {
        for k in 0..f.len() {
            let prev = f[(k + f.len() - 1) % f.len()];
            let next = f[(k + 1) % f.len()];
            link[f[k]].push((next, prev));
        }
    }
    for (v, edges) in link.iter().enumerate() {
        assert!(
            edges.len() >= 3,
            "{what}: vertex {v} in {} faces",
            edges.len()
        );
        // Consistent orientation makes the link a permutation next -> prev.
        let succ: HashMap<usize, usize> = edges.iter().copied().collect();
        assert_eq!(succ.len(), edges.len(), "{what}: vertex {v} link branches");
        let start = edges[0].0;
        let (mut x, mut steps) = (start, 0);
        loop {
            x = *succ
                .get(&x)
                .unwrap_or_else(|| panic!("{what}: vertex {v} link open"));
            steps += 1;
            if x == start {
                break;
            }
            assert!(steps <= edges.len());
        }
        assert_eq!(
            steps,
            edges.len(),
            "{what}: vertex {v} link is several cycles"
        );
    }
}

/// Signed volume enclosed by the faces (fan-split), positive for outward normals.
fn signed_volume(faces: &[Vec<usize>], pos: &[[f64; 3]]) -> f64 {
    let mut vol = 0.0;
    for f in faces {
        for k in 1..f.len() - 1 {
            let (a, b, c) = (pos[f[0]], pos[f[k]], pos[f[k + 1]]);
            let n = cross(b, c);
            vol += (a[0] * n[0] + a[1] * n[1] + a[2] * n[2]) / 6.0;
        }
    }
    vol
}

/// All manifold checks on both meshes; returns the Euler characteristic.
fn check_closed_manifold(m: &Meshes, what: &str) -> i64 {
    assert!(!m.dmc.is_empty(), "{what}: empty mesh");
    let e = check_edge_manifold(&m.dmc, &format!("{what} dmc"));
    check_vertex_manifold(&m.dmc, m.patches, &format!("{what} dmc"));
    let euler = m.patches as i64 - e as i64 + m.dmc.len() as i64;
    let e_mc = check_edge_manifold(&m.mc, &format!("{what} mc"));
    check_vertex_manifold(&m.mc, m.mc_pos.len(), &format!("{what} mc"));
    let euler_mc = m.mc_pos.len() as i64 - e_mc as i64 + m.mc.len() as i64;
    assert_eq!(euler, euler_mc, "{what}: DMC and MC meshes are not dual");
    // The MC mesh has one vertex per quad: they are dual.
    assert_eq!(m.mc_pos.len(), m.dmc.len(), "{what}");
    euler
}

/// Number of samples ≥ iso: the volume a closed outward surface should enclose.
fn inside_count(vol: &Volume, iso: f32) -> f64 {
    vol.data.iter().filter(|&&v| v >= iso).count() as f64
}

fn check_volume(m: &Meshes, vol: &Volume, iso: f32, tol: f64, what: &str) {
    let want = inside_count(vol, iso);
    for (name, faces, pos) in [("dmc", &m.dmc, &m.dmc_pos), ("mc", &m.mc, &m.mc_pos)] {
        let v = signed_volume(faces, pos);
        assert!(v > 0.0, "{what} {name}: normals point inward (volume {v})");
        assert!(
            (v - want).abs() < tol * want,
            "{what} {name}: volume {v}, samples {want}"
        );
    }
}

#[test]
fn sphere_is_a_closed_outward_sphere() {
    let c = [13.3, 14.1, 12.7];
    let r = 9.5;
    let vol = Volume::from_fn([28, 29, 27], |x, y, z| {
        r - ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt()
    });
    let m = build(&vol, 0.0);
    assert_eq!(check_closed_manifold(&m, "sphere"), 2);
    check_volume(&m, &vol, 0.0, 0.15, "sphere");
    let exact = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let v = signed_volume(&m.dmc, &m.dmc_pos);
    assert!((v - exact).abs() < 0.1 * exact, "dmc volume {v} vs {exact}");
}

#[test]
fn torus_has_euler_characteristic_zero() {
    let c = [16.2, 15.6, 8.4];
    let (big, small) = (9.0, 3.6);
    let vol = Volume::from_fn([33, 32, 18], |x, y, z| {
        let (dx, dy, dz) = (x - c[0], y - c[1], z - c[2]);
        let q = (dx * dx + dy * dy).sqrt() - big;
        small - (q * q + dz * dz).sqrt()
    });
    let m = build(&vol, 0.0);
    assert_eq!(check_closed_manifold(&m, "torus"), 0);
    check_volume(&m, &vol, 0.0, 0.2, "torus");
}

#[test]
fn sum_of_gaussians_is_a_closed_manifold() {
    let blobs = [
        ([10.0, 12.0, 11.0], 4.0, 1.0),
        ([18.0, 13.0, 12.5], 3.5, 0.9),
        ([14.0, 20.0, 15.0], 3.0, 1.1),
        ([15.0, 15.0, 6.0], 2.5, 0.8),
    ];
    let vol = Volume::from_fn([30, 30, 24], |x, y, z| {
        blobs
            .iter()
            .map(|(c, s, a)| {
                let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2);
                a * (-d2 / (2.0 * s * s)).exp()
            })
            .sum()
    });
    for iso in [0.3f32, 0.55, 0.8] {
        let m = build(&vol, iso);
        let euler = check_closed_manifold(&m, &format!("gaussians {iso}"));
        assert_eq!(euler % 2, 0);
        check_volume(&m, &vol, iso, 0.25, &format!("gaussians {iso}"));
    }
}

/// Deterministic noise in [0, 1).
fn noise(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random noise inside, a border of 2 samples below the isovalue.
fn padded_noise(dims: [usize; 3], seed: u64, levels: Option<f64>) -> Volume {
    let mut rnd = noise(seed);
    Volume::from_fn(dims, |x, y, z| {
        let p = [x, y, z];
        let border = (0..3).any(|k| p[k] < 2.0 || p[k] > dims[k] as f64 - 3.0);
        let v = rnd();
        if border {
            -1.0
        } else if let Some(l) = levels {
            (v * l).floor() / l
        } else {
            v
        }
    })
}

#[test]
fn random_noise_is_a_closed_manifold() {
    let mut splits = 0;
    for seed in 1..=6u64 {
        for iso in [0.3f32, 0.5, 0.7] {
            let vol = padded_noise([18, 17, 16], seed, None);
            let m = build(&vol, iso);
            let euler = check_closed_manifold(&m, &format!("noise {seed} {iso}"));
            assert_eq!(euler % 2, 0);
            splits += m.split_faces;
        }
    }
    // The split-face rule (the only non-manifold case of a fixed face rule) must
    // actually have been exercised.
    assert!(splits > 0);
}

#[test]
fn isovalue_hitting_samples_exactly() {
    // Quantised noise: many samples equal the isovalue exactly (they count as ≥).
    for seed in [11u64, 12, 13] {
        let vol = padded_noise([16, 16, 16], seed, Some(4.0));
        let iso = 0.5f32;
        assert!(vol.data.iter().filter(|&&v| v == iso).count() > 100);
        let m = build(&vol, iso);
        check_closed_manifold(&m, &format!("quantised {seed}"));
    }
    // An integer digital ball whose boundary samples equal the isovalue.
    let vol = Volume::from_fn([22, 22, 22], |x, y, z| {
        100.0 - ((x - 11.0).powi(2) + (y - 10.0).powi(2) + (z - 11.0).powi(2))
    });
    let iso = 19.0f32; // radius 9: (9,0,0) and (7,4,4)... hit exactly
    assert!(vol.data.iter().filter(|&&v| v == iso).count() > 10);
    let m = build(&vol, iso);
    assert_eq!(check_closed_manifold(&m, "digital ball"), 2);
    check_volume(&m, &vol, iso, 0.2, "digital ball");
}

#[test]
fn nan_samples_count_as_below() {
    let c = [8.0, 8.0, 8.0];
    let vol = Volume::from_fn([17, 17, 17], |x, y, z| {
        let d = ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt();
        if d > 6.5 {
            f64::NAN
        } else {
            5.0 - d
        }
    });
    let m = build(&vol, 0.0);
    assert_eq!(check_closed_manifold(&m, "nan"), 2);
    // The same mesh as with the NaNs replaced by a below-iso value.
    let filled = Volume {
        dims: vol.dims,
        data: vol
            .data
            .iter()
            .map(|v| if v.is_nan() { -9.0 } else { *v })
            .collect(),
    };
    let m2 = build(&filled, 0.0);
    assert_eq!(m.dmc, m2.dmc);
}
