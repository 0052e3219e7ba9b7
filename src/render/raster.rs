//! The z-buffered rasteriser: flat-coloured triangles and thick depth-tested
//! lines into a framebuffer of samples, then a box-filter resolve to pixels.
//!
//! Samples are addressed (x, y) with y down; sample (i, j) is the unit square
//! [i, i+1) × [j, j+1) and is tested at its centre (i + ½, j + ½). Depth is
//! larger toward the eye; the buffer starts at −∞ (background).
//!
//! ```text
//!   triangle: a sample is covered when its centre lies inside or on the
//!             triangle (all three edge functions have the sign of the area);
//!             the nearer fragment wins, the first one drawn on a tie.
//!   line:     walked in steps of ½ sample; at each step the sample under the
//!             centre line decides visibility (depth + bias ≥ z-buffer, so a
//!             line on the surface shows and one behind it does not), and a
//!             visible step stamps a disc of the line's half width.
//! ```
//!
//! Lines do not write depth: they are drawn after every triangle, over the
//! finished z-buffer. Everything here is pure and single-threaded, so the same
//! calls give the same bytes.

use crate::error::{Error, Result};

/// What a sample shows, for the statistics of a render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum SampleKind {
    /// Nothing drawn.
    Background = 0,
    /// A triangle seen from its front (its normal toward the eye).
    Front = 1,
    /// A triangle seen from behind (inside a hole or an inverted part).
    Back = 2,
    /// A line (sharp edge).
    Line = 3,
}

/// A depth, colour and kind per sample.
pub struct Framebuffer {
    width: usize,
    height: usize,
    depth: Vec<f32>,
    color: Vec<[u8; 3]>,
    kind: Vec<SampleKind>,
}

/// Bytes of memory per framebuffer sample (depth, colour, kind).
pub const BYTES_PER_SAMPLE: u64 = 8;

impl Framebuffer {
    /// A `width` × `height` framebuffer filled with `background`. Fails (instead
    /// of aborting) when the memory cannot be had.
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Result<Self> {
        let n = width
            .checked_mul(height)
            .ok_or_else(|| Error::Other(format!("framebuffer {width}×{height} is too large")))?;
        Ok(Framebuffer {
            width,
            height,
            depth: filled(n, f32::NEG_INFINITY)?,
            color: filled(n, background)?,
            kind: filled(n, SampleKind::Background)?,
        })
    }

    /// Width in samples.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in samples.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Colour of sample (x, y).
    pub fn color(&self, x: usize, y: usize) -> [u8; 3] {
        self.color[y * self.width + x]
    }

    /// Depth of sample (x, y) (−∞ for background).
    pub fn depth(&self, x: usize, y: usize) -> f32 {
        self.depth[y * self.width + x]
    }

    /// Kind of sample (x, y).
    pub fn kind(&self, x: usize, y: usize) -> SampleKind {
        self.kind[y * self.width + x]
    }

    /// Number of samples of each kind, indexed by `SampleKind as usize`.
    pub fn kind_counts(&self) -> [u64; 4] {
        let mut c = [0u64; 4];
        for k in &self.kind {
            c[*k as usize] += 1;
        }
        c
    }

    /// Draws a triangle of vertices (x, y, depth) in sample coordinates, in one
    /// colour; returns the number of samples it won. Degenerate or off-screen
    /// triangles draw nothing.
    pub fn triangle(&mut self, v: [[f64; 3]; 3], color: [u8; 3], kind: SampleKind) -> u64 {
        let [a, b, c] = v;
        let area = edge(a, b, c);
        if !area.is_finite() || area.abs() <= 1e-12 || v.iter().flatten().any(|x| !x.is_finite()) {
            return 0;
        }
        let (Some((x0, x1)), Some((y0, y1))) = (
            self.span(
                a[0].min(b[0]).min(c[0]),
                a[0].max(b[0]).max(c[0]),
                self.width,
            ),
            self.span(
                a[1].min(b[1]).min(c[1]),
                a[1].max(b[1]).max(c[1]),
                self.height,
            ),
        ) else {
            return 0;
        };
        let inv = 1.0 / area;
        let mut won = 0;
        for j in y0..=y1 {
            let py = j as f64 + 0.5;
            for i in x0..=x1 {
                let p = [i as f64 + 0.5, py, 0.0];
                let (wa, wb, wc) = (
                    edge(b, c, p) * inv,
                    edge(c, a, p) * inv,
                    edge(a, b, p) * inv,
                );
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = (wa * a[2] + wb * b[2] + wc * c[2]) as f32;
                let at = j * self.width + i;
                if z > self.depth[at] {
                    self.depth[at] = z;
                    self.color[at] = color;
                    self.kind[at] = kind;
                    won += 1;
                }
            }
        }
        won
    }

    /// Draws a line from `a` to `b` (x, y, depth in sample coordinates),
    /// `half_width` samples either side of the centre line, where the surface
    /// under the centre line is not nearer than the line by more than `bias`
    /// (depth units). Returns true if any part of it was visible.
    pub fn line(
        &mut self,
        a: [f64; 3],
        b: [f64; 3],
        half_width: f64,
        bias: f64,
        color: [u8; 3],
    ) -> bool {
        if a.iter().chain(&b).any(|x| !x.is_finite()) || half_width.is_nan() || half_width <= 0.0 {
            return false;
        }
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        // At most one step per half sample; a line longer than the framebuffer's
        // diagonal is clipped to the steps that can land on it.
        let steps = ((len / 0.5).ceil() as u64).clamp(1, 1 << 24);
        let mut visible = false;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let p = [0, 1, 2].map(|d| a[d] + t * (b[d] - a[d]));
            if self.sees(p, bias) {
                self.stamp(p, half_width, color);
                visible = true;
            }
        }
        visible
    }

    /// True if point `p` (x, y, depth) is on screen and not behind the surface
    /// there by more than `bias`.
    fn sees(&self, p: [f64; 3], bias: f64) -> bool {
        let (x, y) = (p[0].floor(), p[1].floor());
        if x < 0.0 || y < 0.0 || x >= self.width as f64 || y >= self.height as f64 {
            return false;
        }
        let surface = self.depth[y as usize * self.width + x as usize];
        p[2] + bias >= f64::from(surface)
    }

    /// Colours the samples whose centres lie within `r` of (p.x, p.y).
    fn stamp(&mut self, p: [f64; 3], r: f64, color: [u8; 3]) {
        let (Some((x0, x1)), Some((y0, y1))) = (
            self.span(p[0] - r, p[0] + r, self.width),
            self.span(p[1] - r, p[1] + r, self.height),
        ) else {
            return;
        };
        for j in y0..=y1 {
            let dy = j as f64 + 0.5 - p[1];
            for i in x0..=x1 {
                let dx = i as f64 + 0.5 - p[0];
                if dx * dx + dy * dy <= r * r {
                    let at = j * self.width + i;
                    self.color[at] = color;
                    self.kind[at] = SampleKind::Line;
                }
            }
        }
    }

    /// The samples whose centres lie in [lo, hi], clipped to 0..n; `None` if none.
    fn span(&self, lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
        let first = (lo - 0.5).ceil().max(0.0);
        let last = (hi - 0.5).floor().min(n as f64 - 1.0);
        (first <= last).then_some((first as usize, last as usize))
    }

    /// Averages each `s` × `s` block of samples into one pixel (rounded), giving
    /// a `width / s` × `height / s` RGB image, rows top to bottom.
    pub fn resolve(&self, s: usize) -> Vec<u8> {
        let s = s.max(1);
        let (w, h) = (self.width / s, self.height / s);
        let mut out = Vec::with_capacity(w * h * 3);
        let n = (s * s) as u32;
        for y in 0..h {
            for x in 0..w {
                let mut sum = [0u32; 3];
                for j in y * s..(y + 1) * s {
                    for c in &self.color[j * self.width + x * s..j * self.width + (x + 1) * s] {
                        for k in 0..3 {
                            sum[k] += u32::from(c[k]);
                        }
                    }
                }
                out.extend(sum.map(|v| ((v + n / 2) / n) as u8));
            }
        }
        out
    }
}

/// Twice the signed area of (a, b, p) in the xy-plane: the edge function of a→b.
fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// `n` copies of `v`, or an error if the allocation is refused.
fn filled<T: Copy>(n: usize, v: T) -> Result<Vec<T>> {
    let mut out = Vec::new();
    out.try_reserve_exact(n).map_err(|_| {
        Error::Other(format!(
            "cannot allocate a framebuffer of {n} samples; use a smaller --size or --supersample 1"
        ))
    })?;
    out.resize(n, v);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BG: [u8; 3] = [255, 255, 255];
    const GREY: [u8; 3] = [100, 100, 100];
    const BLUE: [u8; 3] = [0, 0, 200];
    const RED: [u8; 3] = [230, 20, 20];

    fn covered(fb: &Framebuffer) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for y in 0..fb.height() {
            for x in 0..fb.width() {
                if fb.kind(x, y) != SampleKind::Background {
                    v.push((x, y));
                }
            }
        }
        v
    }

    #[test]
    fn a_triangle_covers_exactly_the_samples_whose_centres_lie_inside() {
        let mut fb = Framebuffer::new(6, 5, BG).unwrap();
        // Right triangle (0,0) (4,0) (0,4): centre (i+½, j+½) inside iff i + j + 1 ≤ 4.
        let won = fb.triangle(
            [[0.0, 0.0, 1.0], [4.0, 0.0, 1.0], [0.0, 4.0, 1.0]],
            GREY,
            SampleKind::Front,
        );
        let expect: Vec<(usize, usize)> = (0..5)
            .flat_map(|y| (0..6).map(move |x| (x, y)))
            .filter(|(x, y)| x + y < 4)
            .collect();
        assert_eq!(covered(&fb), expect);
        assert_eq!(won, 10);
        assert_eq!(fb.color(0, 0), GREY);
        assert_eq!(fb.color(5, 4), BG);
        assert_eq!(fb.depth(1, 1), 1.0);
        // Clockwise winding covers the same samples.
        let mut cw = Framebuffer::new(6, 5, BG).unwrap();
        cw.triangle(
            [[0.0, 0.0, 1.0], [0.0, 4.0, 1.0], [4.0, 0.0, 1.0]],
            GREY,
            SampleKind::Front,
        );
        assert_eq!(covered(&cw), expect);
    }

    #[test]
    fn the_nearer_triangle_wins_whatever_the_order() {
        let far = [[0.0, 0.0, -5.0], [8.0, 0.0, -5.0], [0.0, 8.0, -5.0]];
        let near = [[0.0, 0.0, 2.0], [8.0, 0.0, 2.0], [0.0, 8.0, 2.0]];
        for order in [[far, near], [near, far]] {
            let mut fb = Framebuffer::new(8, 8, BG).unwrap();
            fb.triangle(
                order[0],
                if order[0] == near { BLUE } else { GREY },
                SampleKind::Front,
            );
            fb.triangle(
                order[1],
                if order[1] == near { BLUE } else { GREY },
                SampleKind::Back,
            );
            assert_eq!(fb.color(1, 1), BLUE);
            assert_eq!(fb.depth(1, 1), 2.0);
        }
        // Depth is interpolated: a tilted triangle through a flat one splits it.
        let mut fb = Framebuffer::new(8, 1, BG).unwrap();
        fb.triangle(
            [[0.0, -1.0, 0.0], [8.0, -1.0, 0.0], [0.0, 9.0, 0.0]],
            GREY,
            SampleKind::Front,
        );
        fb.triangle(
            [[0.0, -1.0, -4.0], [8.0, -1.0, 4.0], [0.0, 9.0, -4.0]],
            BLUE,
            SampleKind::Front,
        );
        let row: Vec<[u8; 3]> = (0..8).map(|x| fb.color(x, 0)).collect();
        assert_eq!(row[..4], [GREY; 4]);
        assert_eq!(row[4..6], [BLUE; 2]);
    }

    #[test]
    fn degenerate_and_offscreen_triangles_draw_nothing() {
        let mut fb = Framebuffer::new(4, 4, BG).unwrap();
        let cases = [
            [[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [4.0, 4.0, 0.0]],
            [[10.0, 10.0, 0.0], [20.0, 10.0, 0.0], [10.0, 20.0, 0.0]],
            [[-9.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [-9.0, 3.0, 0.0]],
            [[0.0, 0.0, f64::NAN], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]],
            [
                [0.0, 0.0, 0.0],
                [1e300, 0.0, 0.0],
                [0.0, f64::INFINITY, 0.0],
            ],
        ];
        for t in cases {
            assert_eq!(fb.triangle(t, GREY, SampleKind::Front), 0);
        }
        assert!(covered(&fb).is_empty());
    }

    #[test]
    fn a_line_on_the_front_face_is_drawn_and_one_behind_it_is_hidden() {
        let face = [[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [0.0, 20.0, 0.0]];
        let mut fb = Framebuffer::new(20, 20, BG).unwrap();
        fb.triangle(face, GREY, SampleKind::Front);
        // Behind the face by 3 depth units, bias 0.5: hidden.
        assert!(!fb.line([2.0, 5.0, -3.0], [10.0, 5.0, -3.0], 1.5, 0.5, RED));
        assert!(covered(&fb).iter().all(|&(x, y)| fb.color(x, y) == GREY));
        // On the face (its own depth): drawn, 3 samples wide, red.
        assert!(fb.line([2.0, 5.0, 0.0], [10.0, 5.0, 0.0], 1.5, 0.5, RED));
        assert_eq!(fb.color(6, 5), RED);
        assert_eq!(fb.color(6, 3), RED);
        assert_eq!(fb.color(6, 6), RED);
        assert_eq!(fb.color(6, 7), GREY, "beyond the half width");
        assert_eq!(fb.kind(6, 4), SampleKind::Line);
        assert_eq!(fb.depth(6, 5), 0.0, "lines do not write depth");
        // Slightly behind (within the bias) still shows; in front shows too.
        assert!(fb.line([2.0, 12.0, -0.4], [6.0, 12.0, -0.4], 1.0, 0.5, RED));
        assert!(fb.line([2.0, 15.0, 7.0], [3.0, 15.0, 7.0], 1.0, 0.5, RED));
        // Over the background a line is always visible.
        assert!(fb.line([19.0, 19.0, -100.0], [19.5, 19.5, -100.0], 0.5, 0.0, RED));
        assert_eq!(fb.color(19, 19), RED);
    }

    #[test]
    fn a_line_passes_partly_behind_a_face() {
        let mut fb = Framebuffer::new(20, 10, BG).unwrap();
        // A square occluder over x in 0..10, nearer than the line.
        fb.triangle(
            [[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [0.0, 10.0, 5.0]],
            GREY,
            SampleKind::Front,
        );
        fb.triangle(
            [[10.0, 0.0, 5.0], [10.0, 10.0, 5.0], [0.0, 10.0, 5.0]],
            GREY,
            SampleKind::Front,
        );
        assert!(fb.line([1.0, 5.0, 0.0], [19.0, 5.0, 0.0], 1.0, 0.1, RED));
        assert_eq!(fb.color(5, 5), GREY);
        assert_eq!(fb.color(15, 5), RED);
    }

    #[test]
    fn resolve_averages_blocks_and_rounds() {
        let mut fb = Framebuffer::new(4, 2, [0, 0, 0]).unwrap();
        fb.color[0] = [255, 4, 1];
        fb.color[1] = [255, 0, 1];
        let img = fb.resolve(2);
        assert_eq!(img.len(), 2 * 3);
        assert_eq!(&img[..3], &[128, 1, 1]); // 510/4 = 127.5 → 128; 4/4 = 1; 2/4 → 1
        assert_eq!(&img[3..], &[0, 0, 0]);
        assert_eq!(fb.resolve(1).len(), 4 * 2 * 3);
        assert_eq!(fb.kind_counts(), [8, 0, 0, 0]);
    }
}
