//! The orthographic camera: a view's basis and the projection that fits the mesh in the frame.

use glam::Vec3;
use rayon::prelude::*;

use crate::View;

/// Sub-pixel bits of the fixed-point screen coordinates: coverage is decided exactly on this grid,
/// so triangles sharing an edge neither overlap nor leave cracks.
pub(crate) const SUBPIXEL_BITS: u32 = 8;
pub(crate) const SUBPIXEL: f32 = (1 << SUBPIXEL_BITS) as f32;

/// An orthonormal right-handed camera frame: `right × up = toward_viewer`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Basis {
    pub right: Vec3,
    pub up: Vec3,
    pub toward_viewer: Vec3,
}

impl Basis {
    pub fn of(view: View) -> Basis {
        // (direction towards the viewer, screen up); right = up × toward.
        let (toward, up) = match view {
            View::Iso => (Vec3::new(1.0, -1.0, 1.0), Vec3::Z),
            View::Front => (Vec3::NEG_Y, Vec3::Z),
            View::Back => (Vec3::Y, Vec3::Z),
            View::Left => (Vec3::NEG_X, Vec3::Z),
            View::Right => (Vec3::X, Vec3::Z),
            View::Top => (Vec3::Z, Vec3::Y),
            View::Bottom => (Vec3::NEG_Z, Vec3::NEG_Y),
        };
        let toward_viewer = toward.normalize();
        let right = up.cross(toward_viewer).normalize();
        let up = toward_viewer.cross(right);
        Basis {
            right,
            up,
            toward_viewer,
        }
    }

    /// A camera-space direction (x right, y up, z towards the viewer) in world space.
    pub fn to_world(self, d: Vec3) -> Vec3 {
        self.right * d.x + self.up * d.y + self.toward_viewer * d.z
    }
}

/// A vertex on the sample grid: fixed-point `x`, `y` (sample units × [`SUBPIXEL`], y down) and
/// depth `z` in mm (larger is nearer). `x == i32::MIN` marks a vertex with non-finite position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScreenVertex {
    pub x: i32,
    pub y: i32,
    pub z: f32,
}

impl ScreenVertex {
    pub const INVALID: ScreenVertex = ScreenVertex {
        x: i32::MIN,
        y: 0,
        z: 0.0,
    };

    pub fn is_valid(&self) -> bool {
        self.x != i32::MIN
    }
}

/// Projects every vertex orthographically onto a `width × height` sample grid, scaled so that
/// the mesh's projected extent fills the grid less `margin` samples on every side, centred.
pub(crate) fn project(
    positions: &[Vec3],
    basis: &Basis,
    width: u32,
    height: u32,
    margin: f32,
) -> Vec<ScreenVertex> {
    let to_camera = |p: Vec3| {
        Vec3::new(
            p.dot(basis.right),
            p.dot(basis.up),
            p.dot(basis.toward_viewer),
        )
    };
    // Tight fit on the projected vertices (not the box corners) so the iso view is not too small.
    let (lo, hi) = positions
        .par_iter()
        .filter(|p| p.is_finite())
        .map(|&p| {
            let c = to_camera(p);
            (c, c)
        })
        .reduce(
            || (Vec3::INFINITY, Vec3::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    if lo.x > hi.x {
        return vec![ScreenVertex::INVALID; positions.len()];
    }
    let extent = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE));
    let (w, h) = (width as f32, height as f32);
    let usable = |side: f32| (side - 2.0 * margin).max(1.0);
    let scale = (usable(w) / extent.x).min(usable(h) / extent.y);
    let scale = if scale.is_finite() { scale } else { 1.0 };
    let centre = (lo + hi) * 0.5;
    positions
        .par_iter()
        .map(|&p| {
            if !p.is_finite() {
                return ScreenVertex::INVALID;
            }
            let c = to_camera(p);
            let sx = w * 0.5 + (c.x - centre.x) * scale;
            let sy = h * 0.5 - (c.y - centre.y) * scale;
            ScreenVertex {
                x: (sx * SUBPIXEL).round() as i32,
                y: (sy * SUBPIXEL).round() as i32,
                z: c.z,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bases_are_orthonormal_and_right_handed() {
        for v in View::ALL {
            let b = Basis::of(v);
            assert!(
                (b.right.cross(b.up) - b.toward_viewer).length() < 1e-6,
                "{v}"
            );
            assert!(
                (b.right.length() - 1.0).abs() < 1e-6 && b.right.dot(b.up).abs() < 1e-6,
                "{v}"
            );
        }
        // Spot checks against the documented conventions.
        assert_eq!(Basis::of(View::Front).right, Vec3::X);
        assert_eq!(Basis::of(View::Left).right, Vec3::NEG_Y);
        assert_eq!(Basis::of(View::Top).up, Vec3::Y);
        assert_eq!(Basis::of(View::Bottom).right, Vec3::X);
    }

    #[test]
    fn projection_fits_and_centres() {
        // A 20 × 10 rectangle seen from the top in a 200 × 200 grid, margin 10: width limits.
        let ps = [Vec3::ZERO, Vec3::new(20.0, 10.0, 0.0)];
        let s = project(&ps, &Basis::of(View::Top), 200, 200, 10.0);
        let px = |v: i32| v as f32 / SUBPIXEL;
        assert_eq!((px(s[0].x), px(s[1].x)), (10.0, 190.0));
        assert_eq!((px(s[0].y), px(s[1].y)), (145.0, 55.0)); // y down, centred
        let bad = project(&[Vec3::NAN], &Basis::of(View::Top), 64, 64, 0.0);
        assert!(!bad[0].is_valid());
    }
}
