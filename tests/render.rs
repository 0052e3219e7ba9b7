//! `crease render` and `extract --preview`: the library on hand-built cubes
//! (framing, two-sided shading, edges on and behind the surface, every edge-file
//! encoding), and the binary on a small synth block mesh with its sharp edges —
//! PNGs decoded with the png crate, bad inputs, views and determinism.

mod common;

use common::{assert_clean_failure, run, run_ok};
use crease::mesh::create_writer;
use crease::render::{render, EdgeSource, RenderOptions, View};
use std::path::{Path, PathBuf};

/// A decoded 8-bit RGB picture.
struct Picture {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Picture {
    fn read(path: &Path) -> Picture {
        let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(f).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        Picture {
            width: info.width,
            height: info.height,
            rgb: buf,
        }
    }

    fn pixels(&self) -> impl Iterator<Item = [u8; 3]> + '_ {
        self.rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]])
    }

    fn at(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y * self.width + x) as usize;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Pixels where red clearly dominates (the sharp-edge colour, also blended).
    fn red(&self) -> usize {
        self.pixels().filter(|&p| is_red(p)).count()
    }

    /// Share of pixels that are not the white background.
    fn drawn_share(&self) -> f64 {
        let n = self.pixels().filter(|&p| p != [255, 255, 255]).count();
        n as f64 / (self.width * self.height) as f64
    }
}

fn is_red([r, g, b]: [u8; 3]) -> bool {
    i32::from(r) > i32::from(g) + 80 && i32::from(r) > i32::from(b) + 80
}

/// The unit cube [0,1]³ as 12 triangles, outward (or, `inverted`, inward).
fn write_cube(path: &Path, inverted: bool) {
    let corner = |i: u32| [i & 1, (i >> 1) & 1, (i >> 2) & 1].map(|c| c as f32);
    // Each face as a quad of corner ids (x + 2y + 4z), any winding: fixed below.
    let quads = [
        [0, 2, 6, 4],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 5, 7, 6],
    ];
    let mut tris = Vec::new();
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let [a, b, c] = t.map(corner);
            let u = [0, 1, 2].map(|k| b[k] - a[k]);
            let v = [0, 1, 2].map(|k| c[k] - a[k]);
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let out: f32 = (0..3)
                .map(|k| n[k] * ((a[k] + b[k] + c[k]) / 3.0 - 0.5))
                .sum();
            let outward = out > 0.0;
            tris.push(if outward != inverted {
                t
            } else {
                [t[0], t[2], t[1]]
            });
        }
    }
    let mut w = create_writer(path).unwrap();
    w.begin(8, tris.len() as u64).unwrap();
    for i in 0..8 {
        w.vertex(corner(i), 0).unwrap();
    }
    for t in tris {
        w.triangle(t).unwrap();
    }
    w.finish().unwrap();
}

/// Small options for library renders: 64×48, no anti-aliasing.
fn small(view: &str) -> RenderOptions {
    RenderOptions {
        width: 64,
        height: 48,
        view: View::parse(view).unwrap(),
        supersample: 1,
        ..RenderOptions::default()
    }
}

#[test]
fn a_cube_seen_from_the_top_is_a_centred_grey_square() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("cube.ply");
    write_cube(&mesh, false);
    let (img, stats) = render(&mesh, EdgeSource::None, &small("z")).unwrap();
    assert_eq!(
        (img.width, img.height, img.rgb.len()),
        (64, 48, 64 * 48 * 3)
    );
    assert_eq!((stats.vertices, stats.triangles), (8, 12));
    assert_eq!(stats.back_face_share, 0.0);
    // Fitted: 92 % of the height is 44.16 pixels, centred.
    let side = 0.92 * 48.0;
    let expect = side * side / (64.0 * 48.0);
    assert!((stats.coverage - expect).abs() < 0.03, "{}", stats.coverage);
    let px = |x: usize, y: usize| {
        let i = 3 * (y * 64 + x);
        [img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]]
    };
    assert_eq!(px(0, 0), [255, 255, 255]);
    assert_eq!(px(5, 24), [255, 255, 255], "left of the square");
    let c = px(32, 24);
    assert!(
        c[0] > 100 && c[0] < 255 && c[0].abs_diff(c[2]) < 10,
        "grey: {c:?}"
    );
}

#[test]
fn an_inverted_cube_shows_only_back_faces_in_the_other_tint() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("inverted.ply");
    write_cube(&mesh, true);
    let (img, stats) = render(&mesh, EdgeSource::None, &small("iso")).unwrap();
    assert_eq!(stats.back_face_share, 1.0);
    let i = 3 * (24 * 64 + 32);
    let c = &img.rgb[i..i + 3];
    assert!(c[2] > c[0] + 30, "bluish: {c:?}");
}

/// An ASCII edge PLY with the given vertices and edges.
fn ascii_edges(path: &Path, v: &[[f32; 3]], e: &[[u32; 2]]) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nelement edge {}\nproperty int vertex1\nproperty int vertex2\n\
         property uchar red\nend_header\n",
        v.len(),
        e.len()
    );
    for p in v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for x in e {
        s += &format!("{} {} 255\n", x[0], x[1]);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn an_edge_on_the_near_face_is_red_and_one_on_the_far_face_is_hidden() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("cube.ply");
    write_cube(&mesh, false);
    let top = dir.path().join("top.ply");
    ascii_edges(&top, &[[0.2, 0.5, 1.0], [0.8, 0.5, 1.0]], &[[0, 1]]);
    let bottom = dir.path().join("bottom.ply");
    ascii_edges(&bottom, &[[0.2, 0.5, 0.0], [0.8, 0.5, 0.0]], &[[1, 0]]);
    let red = |rgb: &[u8]| {
        rgb.chunks_exact(3)
            .filter(|c| is_red([c[0], c[1], c[2]]))
            .count()
    };

    let (img, stats) = render(&mesh, EdgeSource::Ply(&top), &small("z")).unwrap();
    assert_eq!((stats.edges, stats.visible_edges), (1, 1));
    // 0.6 of the 44-pixel square, 3 pixels wide.
    let n = red(&img.rgb);
    assert!((60..=140).contains(&n), "{n} red pixels");
    let i = 3 * (24 * 64 + 32);
    assert!(is_red([img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]]));

    let (img, stats) = render(&mesh, EdgeSource::Ply(&bottom), &small("z")).unwrap();
    assert_eq!((stats.edges, stats.visible_edges), (1, 0));
    assert_eq!(
        red(&img.rgb),
        0,
        "an edge behind the cube does not show through"
    );
    // From below, the same edge is in front.
    let (_, stats) = render(&mesh, EdgeSource::Ply(&bottom), &small("-z")).unwrap();
    assert_eq!(stats.visible_edges, 1);
}

/// A binary edge PLY, big endian, with a face element before the edges and a
/// list property inside the edge element: every branch of the edge reader.
fn big_endian_edges(path: &Path) {
    let mut b = b"ply\nformat binary_big_endian 1.0\ncomment x\nelement vertex 3\n\
        property double x\nproperty double y\nproperty double z\nelement face 1\n\
        property list uchar int vertex_indices\nelement edge 2\nproperty list uchar uchar tags\n\
        property ushort vertex2\nproperty uint vertex1\nend_header\n"
        .to_vec();
    for p in [[0.2f64, 0.2, 1.0], [0.8, 0.2, 1.0], [0.8, 0.8, 1.0]] {
        for c in p {
            b.extend_from_slice(&c.to_be_bytes());
        }
    }
    b.push(3);
    for i in [0i32, 1, 2] {
        b.extend_from_slice(&i.to_be_bytes());
    }
    for (v1, v2) in [(0u32, 1u16), (1, 2)] {
        b.extend_from_slice(&[2, 7, 7]);
        b.extend_from_slice(&v2.to_be_bytes());
        b.extend_from_slice(&v1.to_be_bytes());
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn edge_files_in_every_encoding_and_their_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("cube.ply");
    write_cube(&mesh, false);
    let be = dir.path().join("be.ply");
    big_endian_edges(&be);
    let (img, stats) = render(&mesh, EdgeSource::Ply(&be), &small("z")).unwrap();
    assert_eq!((stats.edges, stats.visible_edges), (2, 2));
    let red = img
        .rgb
        .chunks_exact(3)
        .filter(|c| is_red([c[0], c[1], c[2]]))
        .count();
    assert!(red > 100, "{red}");

    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "range.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
              property float z\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n\
              end_header\n0 0 0\n0 5\n"
                .to_vec(),
            "vertex index 5",
        ),
        (
            "noedge.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
              property float z\nend_header\n0 0 0\n"
                .to_vec(),
            "no 'element edge'",
        ),
        (
            "short.ply",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
              property float z\nelement edge 2\nproperty int vertex1\nproperty int vertex2\n\
              end_header\n0 0 0\n1 1 1\n0 1\n1\n"
                .to_vec(),
            "truncated",
        ),
        (
            "order.ply",
            b"ply\nformat ascii 1.0\nelement edge 0\nproperty int vertex1\nproperty int vertex2\n\
              element vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
                .to_vec(),
            "must follow the vertex element",
        ),
        (
            "names.ply",
            b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n\
              property float z\nelement edge 0\nproperty int a\nproperty int b\nend_header\n"
                .to_vec(),
            "'vertex1'",
        ),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = render(&mesh, EdgeSource::Ply(&p), &small("z"))
            .err()
            .unwrap();
        let msg = e.to_string();
        assert_eq!(e.exit_code(), 2, "{name}: {msg}");
        assert!(msg.contains(name) && msg.contains(needle), "{name}: {msg}");
    }
}

#[test]
fn bad_options_are_refused_by_the_library() {
    let mut o = RenderOptions::default();
    assert!(o.validate().is_ok());
    for (w, h, s) in [
        (0, 0, 1),
        (100_000, 100_000, 1),
        (16384, 16384, 2),
        (10, 10, 0),
        (10, 10, 5),
    ] {
        o.width = w;
        o.height = h;
        o.supersample = s;
        assert!(o.validate().is_err(), "{w}×{h}×{s}");
    }
    let o = RenderOptions {
        edge_width: f64::NAN,
        ..RenderOptions::default()
    };
    assert!(o.validate().is_err());
}

/// A small rotated block (synth + extract with edges), made once per test.
struct Block {
    dir: tempfile::TempDir,
    mesh: PathBuf,
    edges: PathBuf,
}

fn block() -> Block {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let (vol, mesh, edges) = (p("block.nhdr"), p("block.ply"), p("block-edges.ply"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    run_ok(&[
        "synth",
        "block",
        "--dims",
        "40,40,40",
        "--rotate",
        "30,20,10",
        "-o",
        &s(&vol),
    ]);
    run_ok(&[
        "extract",
        &s(&vol),
        "--iso",
        "15500",
        "-o",
        &s(&mesh),
        "--edges",
        &s(&edges),
        "--quiet",
    ]);
    Block { dir, mesh, edges }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn render_draws_the_block_with_red_edges_and_without_them_none() {
    let b = block();
    let with = b.dir.path().join("with.png");
    let out = run_ok(&[
        "render",
        s(&b.mesh),
        "--edges",
        s(&b.edges),
        "-o",
        s(&with),
        "--size",
        "320,240",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("sharp edges") && stderr.contains("with.png"),
        "{stderr}"
    );
    let pic = Picture::read(&with);
    assert_eq!((pic.width, pic.height), (320, 240));
    assert!(pic.red() > 200, "{} red pixels", pic.red());
    assert!(pic.drawn_share() > 0.15, "{}", pic.drawn_share());
    // Shaded: several distinct greys, not one flat colour.
    let mut greys: Vec<u8> = pic
        .pixels()
        .filter(|&[r, g, b]| r == g && r < 250 && b.abs_diff(r) < 8)
        .map(|p| p[0] / 16)
        .collect();
    greys.sort_unstable();
    greys.dedup();
    assert!(greys.len() >= 3, "{greys:?}");

    let without = b.dir.path().join("without.png");
    let out = run(&[
        "render",
        s(&b.mesh),
        "-o",
        s(&without),
        "--size",
        "320,240",
        "-q",
    ]);
    assert!(out.status.success());
    assert!(out.stderr.is_empty(), "--quiet");
    let bare = Picture::read(&without);
    assert_eq!(bare.red(), 0);
    assert!((bare.drawn_share() - pic.drawn_share()).abs() < 0.03);
}

#[test]
fn views_differ_and_the_same_input_gives_the_same_bytes() {
    let b = block();
    let png = |name: &str, view: &str| {
        let p = b.dir.path().join(name);
        let out = run(&[
            "render",
            s(&b.mesh),
            "--edges",
            s(&b.edges),
            "-o",
            s(&p),
            "--size",
            "200,150",
            "--view",
            view,
            "-q",
        ]);
        assert!(
            out.status.success(),
            "{view}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(p).unwrap()
    };
    let iso = png("a.png", "iso");
    assert_eq!(iso, png("b.png", "iso"), "deterministic");
    assert_eq!(iso, png("c.png", "45,35.264389682754654"), "iso = 45,35.26");
    let mut seen = vec![iso];
    for v in ["x", "-y", "z", "-z", "30,20"] {
        let bytes = png(&format!("{}.png", v.replace(',', "_")), v);
        assert!(!seen.contains(&bytes), "{v} looks like another view");
        seen.push(bytes);
    }
    let p = Picture::read(&b.dir.path().join("z.png"));
    assert!(p.red() > 0 && p.drawn_share() > 0.1);
}

#[test]
fn bad_inputs_give_clear_errors_and_leave_no_picture() {
    let b = block();
    let d = b.dir.path();
    let png = d.join("out.png");
    let not_ply = d.join("block.nhdr");
    let missing = d.join("missing.ply");
    let (jpg, vtk) = (d.join("out.jpg"), d.join("e.vtk"));
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            vec!["render", s(&missing), "-o", s(&png)],
            &["missing.ply", "not found"],
        ),
        (
            vec!["render", s(&not_ply), "-o", s(&png)],
            &["block.nhdr", "not a PLY"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&png), "--size", "0,0"],
            &["--size 0,0"],
        ),
        (
            vec![
                "render",
                s(&b.mesh),
                "-o",
                s(&png),
                "--size",
                "100000,100000",
            ],
            &["--size 100000,100000"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&png), "--size", "9000,9000"],
            &["--supersample 1"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&png), "--size", "12x4"],
            &["W,H"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&png), "--view", "up"],
            &["iso, x, y, z"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&png), "--supersample", "8"],
            &["--supersample 8"],
        ),
        (
            vec!["render", s(&b.mesh), "-o", s(&jpg)],
            &["out.jpg", ".png"],
        ),
        (
            vec!["render", s(&b.mesh), "--edges", s(&b.mesh), "-o", s(&png)],
            &["block.ply", "element edge"],
        ),
        (
            vec!["render", s(&b.mesh), "--edges", s(&vtk), "-o", s(&png)],
            &["e.vtk", "edge .ply"],
        ),
        (
            vec!["render", s(&b.mesh), "--edges", s(&missing), "-o", s(&png)],
            &["missing.ply", "not found"],
        ),
    ];
    for (args, needles) in cases {
        let out = run(&args);
        assert_clean_failure(&out, 2, needles);
        assert!(!png.exists(), "{args:?} left a picture");
    }
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("crease-tmp") || n.ends_with(".png") || n.ends_with(".jpg"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_mesh_without_triangles_gives_an_empty_picture() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("empty.ply");
    let mut w = create_writer(&mesh).unwrap();
    w.begin(0, 0).unwrap();
    w.finish().unwrap();
    let png = dir.path().join("empty.png");
    let out = run(&["render", s(&mesh), "-o", s(&png), "--size", "40,30"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no triangles"));
    let pic = Picture::read(&png);
    assert_eq!(pic.drawn_share(), 0.0);
    assert_eq!(pic.at(20, 15), [255, 255, 255]);
}

#[test]
fn extract_preview_draws_the_written_mesh_and_its_edges() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let out = run(&[
        "synth",
        "block",
        "--dims",
        "36,36,36",
        "--rotate",
        "30,20,10",
        "-o",
        &p("v.nhdr"),
    ]);
    assert!(out.status.success());
    run_ok(&[
        "extract",
        &p("v.nhdr"),
        "--iso",
        "15500",
        "-o",
        &p("m.ply"),
        "--edges",
        &p("e.obj"),
        "--preview",
        &p("preview.png"),
        "--quiet",
    ]);
    let pic = Picture::read(&dir.path().join("preview.png"));
    assert_eq!((pic.width, pic.height), (1024, 768));
    assert!(
        pic.red() > 500,
        "edges from the in-memory graph (written as .obj)"
    );
    let out = run(&[
        "extract",
        &p("v.nhdr"),
        "--iso",
        "15500",
        "-o",
        &p("m2.ply"),
        "--preview",
        &p("bare.png"),
        "--quiet",
    ]);
    assert!(out.status.success());
    let bare = Picture::read(&dir.path().join("bare.png"));
    assert_eq!(bare.red(), 0, "no --edges, no red");
    assert!(bare.drawn_share() > 0.1);
    // A mesh format the renderer cannot read back is refused before the run.
    let out = run(&[
        "extract",
        &p("v.nhdr"),
        "--iso",
        "15500",
        "-o",
        &p("m.off"),
        "--preview",
        &p("x.png"),
    ]);
    assert_clean_failure(&out, 2, &["--preview", ".ply"]);
    assert!(!dir.path().join("m.off").exists() && !dir.path().join("x.png").exists());
}

#[test]
fn the_demo_writes_its_preview() {
    let dir = tempfile::tempdir().unwrap();
    run_ok(&["demo", "--out", s(dir.path()), "--quiet"]);
    let pic = Picture::read(&dir.path().join("preview.png"));
    assert_eq!((pic.width, pic.height), (1024, 768));
    assert!(pic.red() > 1000, "{}", pic.red());
    // The demo's figures, not just its picture. The mesh it wrote is closed and
    // manifold, read back by `crease info`.
    let info = run(&["info", s(&dir.path().join("block.ply")), "--json"]);
    assert!(info.status.success());
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["boundary_edges"], 0, "{info}");
    assert_eq!(info["non_manifold_edges"], 0, "{info}");
    assert_eq!(info["inconsistent_edges"], 0, "{info}");
    assert_eq!(
        (&info["closed"], &info["manifold"]),
        (&true.into(), &true.into())
    );
    // The truth comparison in its report. Measured (seed 7, any thread count):
    // 16 of 16 corners matched, 100 % of the true edge length covered,
    // spurious share 0.0137, surface distance mean 0.0108 voxel.
    let report = std::fs::read_to_string(dir.path().join("block-report.json")).unwrap();
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(report["mesh"]["triangles"], info["triangles"]);
    assert_eq!(report["sharp_graph"]["mesh_edges"]["non_manifold_edges"], 0);
    let t = &report["sharp_graph"]["truth"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or_else(|| panic!("not a number: {t}"));
    assert_eq!(t["truth_kind"], "synth");
    assert_eq!(t["expected_degree"]["3"], 16, "{t}");
    assert!(f(&t["corners_matched"]) >= 15.0, "corners matched: {t}");
    assert!(f(&t["edge_length_share"]) >= 0.99, "covered share: {t}");
    assert!(f(&t["spurious_edge_share"]) <= 0.02, "spurious share: {t}");
    let mean = f(&t["surface"]["distance_mean_voxels"]);
    assert!(mean <= 0.02, "surface distance mean {mean} voxel: {t}");
}
