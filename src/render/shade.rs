//! Flat Lambert shading with a light that moves with the camera, two-sided.
//!
//! The light comes from slightly above and to the left of the eye (a pure
//! headlight would give the three faces of a box seen in the isometric view the
//! same brightness). Front faces — normal toward the eye, i.e. the outside of a
//! part, since crease orients normals out of the dense side — are light grey;
//! back faces, seen through a hole or on an inverted part, are a dark blue, so
//! they cannot be mistaken for the outside. Colours are in sRGB bytes.

use super::camera::{dot, Basis};
use super::raster::SampleKind;

/// Picture background (white, as in the paper's figures).
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Fully lit front face.
pub const FRONT: [f64; 3] = [232.0, 232.0, 228.0];
/// Fully lit back face.
pub const BACK: [f64; 3] = [70.0, 95.0, 170.0];
/// Sharp edges.
pub const EDGE: [u8; 3] = [225, 20, 20];
/// Share of the light that reaches every face whatever its direction.
pub const AMBIENT: f64 = 0.28;
/// The light's direction in camera coordinates (right, up, toward the eye),
/// before normalisation: a little left of and above the eye.
const LIGHT_CAMERA: [f64; 3] = [-0.25, 0.35, 1.0];

/// Face colours for one view.
#[derive(Clone, Copy, Debug)]
pub struct Shader {
    light: [f64; 3],
    toward_eye: [f64; 3],
}

impl Shader {
    /// The shader for a view with screen axes `basis`.
    pub fn new(basis: &Basis) -> Self {
        let n = dot(LIGHT_CAMERA, LIGHT_CAMERA).sqrt();
        let l = LIGHT_CAMERA.map(|c| c / n);
        let light = [0, 1, 2]
            .map(|k| l[0] * basis.right[k] + l[1] * basis.up[k] + l[2] * basis.toward_eye[k]);
        Shader {
            light,
            toward_eye: basis.toward_eye,
        }
    }

    /// The colour and kind of a triangle with (unnormalised) world normal `n`, or
    /// `None` if the normal is zero (a degenerate triangle).
    pub fn face(&self, n: [f64; 3]) -> Option<([u8; 3], SampleKind)> {
        let len = dot(n, n).sqrt();
        if !len.is_finite() || len <= 0.0 {
            return None;
        }
        let mut n = n.map(|c| c / len);
        let front = dot(n, self.toward_eye) >= 0.0;
        if !front {
            n = n.map(|c| -c);
        }
        let lambert = dot(n, self.light).max(0.0);
        let k = AMBIENT + (1.0 - AMBIENT) * lambert;
        let (base, kind) = if front {
            (FRONT, SampleKind::Front)
        } else {
            (BACK, SampleKind::Back)
        };
        Some((base.map(|c| (c * k).round().clamp(0.0, 255.0) as u8), kind))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::View;

    #[test]
    fn the_three_visible_faces_of_a_box_get_three_shades_in_the_iso_view() {
        let s = Shader::new(&View::ISO.basis());
        let shades: Vec<u8> = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            .iter()
            .map(|&n| s.face(n).unwrap().0[0])
            .collect();
        assert!(shades[0] != shades[1] && shades[1] != shades[2] && shades[0] != shades[2]);
        assert!(shades.iter().all(|&c| c > 60 && c < 250), "{shades:?}");
    }

    #[test]
    fn back_faces_get_the_other_tint_and_degenerate_faces_none() {
        let s = Shader::new(&View::parse("z").unwrap().basis());
        let (front, fk) = s.face([0.0, 0.0, 2.0]).unwrap();
        let (back, bk) = s.face([0.0, 0.0, -2.0]).unwrap();
        assert_eq!((fk, bk), (SampleKind::Front, SampleKind::Back));
        assert!(front[0] > 150 && front[0] == front[1]);
        assert!(back[2] > back[0], "bluish: {back:?}");
        assert!(s.face([0.0; 3]).is_none());
        assert!(s.face([f64::NAN, 0.0, 1.0]).is_none());
        // A face lit from behind the light still gets the ambient share.
        let (dark, _) = s.face([1.0, -1.0, 0.01]).unwrap();
        assert!(dark[0] >= (FRONT[0] * AMBIENT) as u8);
    }
}
