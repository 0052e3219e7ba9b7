//! The view: a direction given by azimuth and elevation, its screen axes, and an
//! orthographic camera fitted to the mesh's extent on those axes.
//!
//! ```text
//!            z (up)            toward_eye = (cos el·cos az, cos el·sin az, sin el)
//!            │   ╱ eye         right      = (−sin az, cos az, 0)
//!            │  ╱ el           up         = right × (−toward_eye)
//!            │ ╱
//!            └──────── y       az is measured in the xy-plane from +x toward +y,
//!           ╱ ╲  az            el above that plane; `x` = (0, 0) looks from +x,
//!          x                   `iso` = (45, 35.26) from (+1, +1, +1).
//! ```
//!
//! The right axis is horizontal for every view, so the straight-down views
//! (`z`, `-z`) need no special case: `z` (az −90, el 90) shows x to the right and
//! y up. Pure arithmetic, no I/O.

/// Elevation of the isometric view: atan(1/√2) in degrees.
pub const ISO_ELEVATION_DEG: f64 = 35.264_389_682_754_654;

/// A viewing direction: the eye sits far away in direction (azimuth, elevation)
/// from the object and looks at it (orthographic, so distance does not matter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Degrees in the xy-plane from +x toward +y.
    pub azimuth_deg: f64,
    /// Degrees above the xy-plane (−90 ..= 90).
    pub elevation_deg: f64,
}

impl View {
    /// The default: isometric, from (+1, +1, +1).
    pub const ISO: View = View {
        azimuth_deg: 45.0,
        elevation_deg: ISO_ELEVATION_DEG,
    };

    /// Parses `iso`, `x`, `y`, `z`, `-x`, `-y`, `-z` (looking from that axis
    /// toward the object) or `AZ,EL` in degrees. The error says what is accepted.
    pub fn parse(s: &str) -> Result<View, String> {
        let named = |az: f64, el: f64| View {
            azimuth_deg: az,
            elevation_deg: el,
        };
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "iso" => View::ISO,
            "x" | "+x" => named(0.0, 0.0),
            "-x" => named(180.0, 0.0),
            "y" | "+y" => named(90.0, 0.0),
            "-y" => named(-90.0, 0.0),
            "z" | "+z" => named(-90.0, 90.0),
            "-z" => named(-90.0, -90.0),
            other => return Self::parse_angles(other),
        })
    }

    fn parse_angles(s: &str) -> Result<View, String> {
        let bad = || {
            format!(
                "view {s:?}: expected iso, x, y, z, -x, -y, -z or AZ,EL in degrees (e.g. 30,20)"
            )
        };
        let (a, e) = s.split_once(',').ok_or_else(bad)?;
        let az: f64 = a.trim().parse().map_err(|_| bad())?;
        let el: f64 = e.trim().parse().map_err(|_| bad())?;
        if !az.is_finite() || !el.is_finite() {
            return Err(bad());
        }
        if !(-90.0..=90.0).contains(&el) {
            return Err(format!(
                "view {s:?}: elevation {el} is outside -90..=90 degrees"
            ));
        }
        Ok(View {
            azimuth_deg: az,
            elevation_deg: el,
        })
    }

    /// The screen axes of this view (unit vectors, right-handed:
    /// right × up = toward_eye).
    pub fn basis(&self) -> Basis {
        let (sa, ca) = self.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = self.elevation_deg.to_radians().sin_cos();
        let toward_eye = [ce * ca, ce * sa, se];
        let right = [-sa, ca, 0.0];
        let up = cross(right, toward_eye.map(|c| -c));
        Basis {
            right,
            up,
            toward_eye,
        }
    }
}

/// Screen axes in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Basis {
    /// Image x grows along this.
    pub right: [f64; 3],
    /// Image y grows (upward on screen) along this.
    pub up: [f64; 3],
    /// From the object toward the eye; depth grows along it (larger = nearer).
    pub toward_eye: [f64; 3],
}

impl Basis {
    /// (right, up, depth) coordinates of world point `p`.
    pub fn coords(&self, p: [f32; 3]) -> [f64; 3] {
        let p = p.map(f64::from);
        [dot(self.right, p), dot(self.up, p), dot(self.toward_eye, p)]
    }
}

/// The extent of a point set along a view's screen axes and depth, accumulated
/// one point at a time (the first streaming pass needs nothing else).
#[derive(Clone, Copy, Debug)]
pub struct Extent {
    basis: Basis,
    min: [f64; 3],
    max: [f64; 3],
    count: u64,
}

impl Extent {
    /// An empty extent along `basis`.
    pub fn new(basis: Basis) -> Self {
        Extent {
            basis,
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
            count: 0,
        }
    }

    /// Adds one world point.
    pub fn add(&mut self, p: [f32; 3]) {
        let c = self.basis.coords(p);
        for ((lo, hi), v) in self.min.iter_mut().zip(&mut self.max).zip(c) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
        self.count += 1;
    }

    /// Number of points added.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// An orthographic camera mapping world points to framebuffer samples:
/// x to the right, y downward (image rows), depth larger toward the eye.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    basis: Basis,
    /// Framebuffer samples per world unit.
    scale: f64,
    center: [f64; 2],
    half: [f64; 2],
    depth_range: f64,
}

impl Camera {
    /// Fits the extent into a `width` × `height` sample framebuffer, centred,
    /// same scale on both axes, leaving `margin` (a fraction of each side) free.
    /// `None` for an empty extent.
    pub fn fit(extent: &Extent, width: usize, height: usize, margin: f64) -> Option<Camera> {
        if extent.count == 0 {
            return None;
        }
        let span = |k: usize| extent.max[k] - extent.min[k];
        let (w, h) = (width as f64, height as f64);
        let usable = 1.0 - 2.0 * margin;
        // A point, or a flat mesh seen edge-on, still gets a finite scale.
        let floor = 1e-9 * (1.0 + extent.max[0].abs().max(extent.max[1].abs()));
        let scale = (w * usable / span(0).max(floor)).min(h * usable / span(1).max(floor));
        Some(Camera {
            basis: extent.basis,
            scale,
            center: [0, 1].map(|k| 0.5 * (extent.min[k] + extent.max[k])),
            half: [0.5 * w, 0.5 * h],
            depth_range: span(2),
        })
    }

    /// Framebuffer position (x, y in samples; y down) and depth of world point `p`.
    pub fn project(&self, p: [f32; 3]) -> [f64; 3] {
        let [r, u, d] = self.basis.coords(p);
        [
            self.half[0] + (r - self.center[0]) * self.scale,
            self.half[1] - (u - self.center[1]) * self.scale,
            d,
        ]
    }

    /// World units per framebuffer sample.
    pub fn world_per_sample(&self) -> f64 {
        1.0 / self.scale
    }

    /// Depth extent of the fitted points (world units).
    pub fn depth_range(&self) -> f64 {
        self.depth_range
    }

    /// The view's axes.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }
}

/// Dot product.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    #[test]
    fn named_views_have_the_expected_axes() {
        let b = View::parse("x").unwrap().basis();
        assert!(close(b.right, [0.0, 1.0, 0.0]) && close(b.up, [0.0, 0.0, 1.0]));
        let b = View::parse("-y").unwrap().basis();
        assert!(close(b.right, [1.0, 0.0, 0.0]) && close(b.up, [0.0, 0.0, 1.0]));
        let b = View::parse("z").unwrap().basis();
        assert!(close(b.right, [1.0, 0.0, 0.0]) && close(b.up, [0.0, 1.0, 0.0]));
        assert!(close(b.toward_eye, [0.0, 0.0, 1.0]));
        let b = View::parse("-z").unwrap().basis();
        assert!(close(b.toward_eye, [0.0, 0.0, -1.0]));
        let iso = View::parse("ISO").unwrap().basis();
        let s = 1.0 / 3f64.sqrt();
        assert!(close(iso.toward_eye, [s, s, s]));
    }

    #[test]
    fn every_basis_is_orthonormal_and_right_handed() {
        for v in [
            "iso",
            "x",
            "-x",
            "y",
            "-y",
            "z",
            "-z",
            "30,20",
            "-170,-89.5",
            "0,90",
        ] {
            let b = View::parse(v).unwrap().basis();
            for (a, c) in [
                (b.right, b.up),
                (b.up, b.toward_eye),
                (b.right, b.toward_eye),
            ] {
                assert!(dot(a, c).abs() < 1e-12, "{v}");
            }
            for a in [b.right, b.up, b.toward_eye] {
                assert!((dot(a, a) - 1.0).abs() < 1e-12, "{v}");
            }
            assert!(close(cross(b.right, b.up), b.toward_eye), "{v}");
        }
    }

    #[test]
    fn bad_views_are_refused() {
        for v in ["", "w", "30", "30,", "a,b", "10,95", "nan,0", "1,2,3"] {
            assert!(View::parse(v).is_err(), "{v:?}");
        }
        assert_eq!(
            View::parse(" 30 , -20 ").unwrap(),
            View {
                azimuth_deg: 30.0,
                elevation_deg: -20.0
            }
        );
    }

    #[test]
    fn the_camera_centres_and_fits_the_extent() {
        let mut e = Extent::new(View::parse("-y").unwrap().basis());
        assert!(Camera::fit(&e, 100, 50, 0.0).is_none());
        e.add([0.0, 3.0, 0.0]);
        e.add([10.0, -1.0, 2.0]);
        let cam = Camera::fit(&e, 100, 50, 0.1).unwrap();
        // Width 10 → 80 samples (the height 2 would allow 20 per unit): 8 per unit.
        assert!((cam.world_per_sample() - 0.125).abs() < 1e-12);
        let a = cam.project([0.0, 0.0, 0.0]);
        let b = cam.project([10.0, 0.0, 2.0]);
        assert!((a[0] - 10.0).abs() < 1e-9 && (b[0] - 90.0).abs() < 1e-9);
        assert!(
            (a[1] - 33.0).abs() < 1e-9 && (b[1] - 17.0).abs() < 1e-9,
            "z up = rows up"
        );
        assert!(
            a[2] > cam.project([0.0, 3.0, 0.0])[2],
            "-y view: larger y is farther"
        );
        let single = {
            let mut e = Extent::new(View::ISO.basis());
            e.add([1.0, 1.0, 1.0]);
            Camera::fit(&e, 10, 10, 0.0).unwrap()
        };
        assert!(single.world_per_sample().is_finite());
        let p = single.project([1.0, 1.0, 1.0]);
        assert!((p[0] - 5.0).abs() < 1e-9 && (p[1] - 5.0).abs() < 1e-9);
    }
}
