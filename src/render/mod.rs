//! `crease render`: a headless software renderer for meshes and their sharp
//! edges, in the style of the paper's figures (light grey mesh, red sharp edges,
//! white background). No GPU and no display: a z-buffered rasteriser into an RGB
//! framebuffer, written as PNG.
//!
//! In: a triangle mesh as a PLY file (any PLY [`PlyReader`] reads), optionally
//! sharp edges (an edge PLY as `crease edges -o` / `extract --edges` write, or a
//! [`SharpGraph`] in memory), [`RenderOptions`] (view, size, supersampling).
//! Out: an [`Image`] (RGB, rows top to bottom) and [`RenderStats`];
//! [`Image::write_png`] writes it through [`AtomicFile`].
//!
//! ```text
//!  mesh.ply ──vertices──▶ extent on the view's axes ─┐   positions ──▶ VertexStore
//!     │                                               ▼                (temp file, mmapped)
//!     └──────triangles──▶ project 3 positions ──▶ flat Lambert colour ──▶ z-buffer
//!  edges.ply ─vertices─▶ VertexStore; edges ──▶ thick red lines, depth-tested ──┘
//!                                                      resolve s×s ──▶ PNG
//! ```
//!
//! **One pass over the mesh.** A PLY lists its vertices before its faces, and the
//! view direction is known up front, so the vertex pass both fits the
//! orthographic camera (the extent of the vertices along the screen axes, which
//! frames the silhouette more tightly than a bounding box) and spools the world
//! positions to a memory-mapped temporary file of 16 bytes per vertex; the face
//! pass then projects each triangle's three vertices from it. Memory is the
//! framebuffer (8 bytes per sample: `--size` × supersampling², 25 MB by default)
//! whatever the size of the mesh; nothing of the mesh is held in RAM but the
//! kernel's page cache of the spool file.
//!
//! **Shading** ([`shade`]): flat, per triangle, Lambert with a light attached to
//! the camera plus a little ambient; two-sided: back faces (seen through a hole,
//! or a part with inverted orientation) are a dark blue instead of grey.
//! **Edges** ([`raster::Framebuffer::line`]): drawn after all triangles, three
//! pixels wide by default, visible where the surface under the line's centre is
//! not nearer than the line by more than a depth bias of 1.5 pixels (in world
//! units), so edges show on the surface but not through it.
//! **Anti-aliasing**: `supersample` × `supersample` samples per pixel, averaged.
//! Single-threaded and free of clocks and randomness: the same input and options
//! give the same PNG bytes.

pub mod camera;
pub mod edge_file;
pub mod legend;
pub mod raster;
pub mod shade;

pub use camera::{Camera, Extent, View};
pub use edge_file::EdgeFile;
pub use raster::{Framebuffer, SampleKind};

use crate::error::{Error, Result};
use crate::mesh::sharp_edges::vertices::VertexStore;
use crate::mesh::sharp_edges::SharpGraph;
use crate::mesh::PlyReader;
use crate::output::AtomicFile;
use camera::cross;
use shade::Shader;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Default picture size in pixels.
pub const DEFAULT_SIZE: [u32; 2] = [1024, 768];
/// Largest width or height accepted.
pub const MAX_SIDE: u32 = 16384;
/// Most framebuffer samples (width × height × supersample²) accepted: 256 MiB.
pub const MAX_SAMPLES: u64 = 1 << 25;
/// Free border around the fitted mesh, as a fraction of each side.
pub const MARGIN: f64 = 0.04;
/// Default width of the sharp-edge lines, in pixels.
pub const DEFAULT_EDGE_WIDTH: f64 = 3.0;
/// How far behind the surface (in pixels, converted to world units) a line may
/// lie and still show: enough for faces up to ~70° from the view next to a
/// concave edge, small enough that edges behind a wall stay hidden.
pub const EDGE_DEPTH_BIAS_PIXELS: f64 = 1.5;

/// How to draw the picture.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
    /// Viewing direction.
    pub view: View,
    /// Samples per pixel along each axis (1 = no anti-aliasing, 2 = 2×2).
    pub supersample: u32,
    /// Width of the sharp-edge lines in pixels.
    pub edge_width: f64,
    /// Where the vertex spool files go (the system temporary directory when `None`).
    pub temp_dir: Option<PathBuf>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: DEFAULT_SIZE[0],
            height: DEFAULT_SIZE[1],
            view: View::ISO,
            supersample: 2,
            edge_width: DEFAULT_EDGE_WIDTH,
            temp_dir: None,
        }
    }
}

impl RenderOptions {
    /// Checks the size, supersampling and line width; a usage error says which
    /// value is wrong and what is accepted.
    pub fn validate(&self) -> Result<()> {
        let (w, h, s) = (self.width, self.height, self.supersample);
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            return Err(Error::Usage(format!(
                "--size {w},{h}: width and height must each be 1..={MAX_SIDE} pixels"
            )));
        }
        if !(1..=4).contains(&s) {
            return Err(Error::Usage(format!(
                "--supersample {s}: expected 1, 2, 3 or 4"
            )));
        }
        let samples = u64::from(w) * u64::from(h) * u64::from(s * s);
        if samples > MAX_SAMPLES {
            return Err(Error::Usage(format!(
                "--size {w},{h} with --supersample {s} needs {samples} samples ({} MiB); \
                 at most {MAX_SAMPLES} ({} MiB) are allowed: use a smaller size or --supersample 1",
                (samples * raster::BYTES_PER_SAMPLE) >> 20,
                (MAX_SAMPLES * raster::BYTES_PER_SAMPLE) >> 20
            )));
        }
        if !(self.edge_width.is_finite() && (0.5..=64.0).contains(&self.edge_width)) {
            return Err(Error::Usage(format!(
                "--edge-width {}: expected 0.5..=64 pixels",
                self.edge_width
            )));
        }
        Ok(())
    }
}

/// Where the sharp edges to draw come from.
#[derive(Clone, Copy)]
pub enum EdgeSource<'a> {
    /// No edges.
    None,
    /// An edge PLY file.
    Ply(&'a Path),
    /// A graph already in memory (`crease extract --preview`).
    Graph(&'a SharpGraph),
}

/// An RGB picture, 8 bits per channel, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

impl Image {
    /// Writes the picture as an 8-bit RGB PNG through [`AtomicFile`] (nothing is
    /// left at `path` if it fails).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let mut f = AtomicFile::create(path)?;
        self.encode_png(&mut f).map_err(|e| match e {
            png::EncodingError::IoError(e) => Error::io(path, e),
            other => Error::Other(format!("{}: PNG encoding: {other}", path.display())),
        })?;
        f.commit()
    }

    /// Encodes the picture as PNG into `w` (deterministic: no time stamp).
    pub fn encode_png<W: Write>(&self, w: W) -> std::result::Result<(), png::EncodingError> {
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        enc.add_text_chunk("Software".into(), "crease render".into())?;
        let mut writer = enc.write_header()?;
        writer.write_image_data(&self.rgb)?;
        writer.finish()
    }
}

/// What a render drew.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Mesh vertices read.
    pub vertices: u64,
    /// Mesh triangles read.
    pub triangles: u64,
    /// Triangles with no area (no normal), not drawn.
    pub degenerate_triangles: u64,
    /// Sharp edges read.
    pub edges: u64,
    /// Sharp edges of which some part is visible.
    pub visible_edges: u64,
    /// Share of the picture's samples showing the mesh or an edge (0..=1).
    pub coverage: f64,
    /// Share of the mesh's visible samples that show back faces (0..=1):
    /// near 0 for a closed, consistently oriented mesh.
    pub back_face_share: f64,
}

/// Checks that `path` names a `.png` file (before any long work).
pub fn check_png_path(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("png") {
        return Err(Error::Usage(format!(
            "{}: the picture is written as PNG; give a file name ending in .png",
            path.display()
        )));
    }
    Ok(())
}

/// Opens an input file, saying "not found" (a bad-input error) when it is absent.
pub(crate) fn open_input(path: &Path, what: &str) -> Result<File> {
    match File::open(path) {
        Ok(f) if f.metadata().map(|m| m.is_dir()).unwrap_or(false) => {
            Err(Error::input(path, format!("{what} is a directory")))
        }
        Ok(f) => Ok(f),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(Error::input(path, format!("{what} not found")))
        }
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Renders the PLY mesh at `mesh` and the sharp edges of `edges`.
pub fn render(
    mesh: &Path,
    edges: EdgeSource,
    opts: &RenderOptions,
) -> Result<(Image, RenderStats)> {
    opts.validate()?;
    // Open the edge file first: a bad one fails before the long mesh pass.
    let mut edge_file = match edges {
        EdgeSource::Ply(p) => Some(EdgeFile::open(p, opts.temp_dir.as_deref())?),
        _ => None,
    };
    let s = opts.supersample as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    let mut fb = Framebuffer::new(w, h, shade::BACKGROUND)?;
    let mut stats = RenderStats::default();
    let camera = draw_mesh(mesh, opts, &mut fb, &mut stats, None)?;
    if let Some(cam) = &camera {
        let mut lines = LinePainter::new(cam, opts);
        match (edges, edge_file.as_mut()) {
            (_, Some(f)) => {
                while let Some([a, b]) = f.next_edge()? {
                    lines.draw(&mut fb, a, b, &mut stats);
                }
            }
            (EdgeSource::Graph(g), None) => draw_graph(g, &mut lines, &mut fb, &mut stats)?,
            _ => {}
        }
    }
    let counts = fb.kind_counts();
    let total = (w * h) as f64;
    stats.coverage = (total - counts[SampleKind::Background as usize] as f64) / total;
    let surface = counts[SampleKind::Front as usize] + counts[SampleKind::Back as usize];
    if surface > 0 {
        stats.back_face_share = counts[SampleKind::Back as usize] as f64 / surface as f64;
    }
    let image = Image {
        width: opts.width,
        height: opts.height,
        rgb: fb.resolve(s),
    };
    Ok((image, stats))
}

/// [`render`], then [`Image::write_png`] to `out` (checked to be a `.png` name
/// first).
pub fn render_to_png(
    mesh: &Path,
    edges: EdgeSource,
    opts: &RenderOptions,
    out: &Path,
) -> Result<RenderStats> {
    check_png_path(out)?;
    let (image, stats) = render(mesh, edges, opts)?;
    image.write_png(out)?;
    Ok(stats)
}

/// Per-vertex colouring for [`render_tinted`]: called once per vertex, in file
/// order, with its position; returns the position to draw it at and its index
/// in the [`legend::diverging`] colour map.
pub type VertexTint<'a> = &'a mut dyn FnMut([f32; 3]) -> Result<([f32; 3], u8)>;

/// Draws the PLY mesh at `mesh` with front faces coloured per vertex by
/// `tint` (each triangle the colour of its corners' mean index, shaded), and
/// a legend for the scale ±`range`.
pub fn render_tinted(
    mesh: &Path,
    opts: &RenderOptions,
    tint: VertexTint,
    range: f64,
) -> Result<(Image, RenderStats)> {
    opts.validate()?;
    let s = opts.supersample as usize;
    let (w, h) = (opts.width as usize * s, opts.height as usize * s);
    let mut fb = Framebuffer::new(w, h, shade::BACKGROUND)?;
    let mut stats = RenderStats::default();
    draw_mesh(mesh, opts, &mut fb, &mut stats, Some(tint))?;
    let mut image = Image {
        width: opts.width,
        height: opts.height,
        rgb: fb.resolve(s),
    };
    legend::draw_legend(&mut image, range);
    Ok((image, stats))
}

/// The mesh pass: vertices to the spool and the extent, then every triangle into
/// the framebuffer. Returns the camera (`None` for a mesh without vertices).
/// With `tint`, vertices are moved and coloured by it (the index rides in the
/// spool's flag byte).
fn draw_mesh(
    path: &Path,
    opts: &RenderOptions,
    fb: &mut Framebuffer,
    stats: &mut RenderStats,
    mut tint: Option<VertexTint>,
) -> Result<Option<Camera>> {
    let file = open_input(path, "mesh file")?;
    let mut ply = PlyReader::new(
        std::io::BufReader::with_capacity(1 << 16, file),
        path.display().to_string(),
    )?;
    let basis = opts.view.basis();
    let mut extent = Extent::new(basis);
    let mut store = VertexStore::new(ply.n_vertices(), 0, opts.temp_dir.as_deref())?;
    while let Some(v) = ply.next_vertex()? {
        let (pos, flag) = match tint.as_mut() {
            Some(f) => f(v.pos)?,
            None => (v.pos, v.sharp),
        };
        extent.add(pos);
        store.push(pos, flag)?;
    }
    store.seal()?;
    stats.vertices = extent.count();
    let Some(camera) = Camera::fit(&extent, fb.width(), fb.height(), MARGIN) else {
        return Ok(None);
    };
    let shader = Shader::new(&basis);
    while let Some(t) = ply.next_triangle()? {
        stats.triangles += 1;
        let p = t.map(|i| store.get(i));
        let [Some((a, fa)), Some((b, fb_)), Some((c, fc))] = p else {
            return Err(Error::input(
                path,
                format!(
                    "triangle {} refers to a vertex the file does not have",
                    stats.triangles - 1
                ),
            ));
        };
        let n = cross(sub(b, a), sub(c, a));
        let Some((mut color, kind)) = shader.face(n) else {
            stats.degenerate_triangles += 1;
            continue;
        };
        if tint.is_some() && kind == SampleKind::Front {
            let mean = (u32::from(fa) + u32::from(fb_) + u32::from(fc) + 1) / 3;
            let base = legend::diverging(mean.min(255) as u8);
            let k = f64::from(color[0]) / shade::FRONT[0];
            color = base.map(|c| (f64::from(c) * k).round().clamp(0.0, 255.0) as u8);
        }
        fb.triangle([a, b, c].map(|q| camera.project(q)), color, kind);
    }
    Ok(Some(camera))
}

/// Draws the edges of an in-memory graph.
fn draw_graph(
    g: &SharpGraph,
    lines: &mut LinePainter,
    fb: &mut Framebuffer,
    stats: &mut RenderStats,
) -> Result<()> {
    for e in &g.edges {
        let [Some(&a), Some(&b)] = e.map(|i| g.positions.get(i as usize)) else {
            return Err(Error::Other(format!(
                "sharp graph edge {e:?} refers to a vertex it does not have"
            )));
        };
        lines.draw(fb, a, b, stats);
    }
    Ok(())
}

/// Projects and draws sharp edges with one width and depth bias.
struct LinePainter<'c> {
    camera: &'c Camera,
    half_width: f64,
    bias: f64,
}

impl<'c> LinePainter<'c> {
    fn new(camera: &'c Camera, opts: &RenderOptions) -> Self {
        let s = f64::from(opts.supersample);
        let pixel = camera.world_per_sample() * s;
        LinePainter {
            camera,
            half_width: 0.5 * opts.edge_width * s,
            bias: EDGE_DEPTH_BIAS_PIXELS * pixel + 1e-5 * camera.depth_range(),
        }
    }

    fn draw(&mut self, fb: &mut Framebuffer, a: [f32; 3], b: [f32; 3], stats: &mut RenderStats) {
        stats.edges += 1;
        let (pa, pb) = (self.camera.project(a), self.camera.project(b));
        if fb.line(pa, pb, self.half_width, self.bias, shade::EDGE) {
            stats.visible_edges += 1;
        }
    }
}

/// `a − b` in f64.
fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| f64::from(a[k]) - f64::from(b[k]))
}
