//! How closed shells nest: the depth of each (how many other shells contain it), which fixes
//! the orientation it must have. A shell no other contains bounds a solid (positive signed
//! volume); one inside another is a cavity (negative); inside two, a solid again; and so on.
//! Containment is decided by the generalised winding number of a point of the shell with
//! respect to each other shell (|w| ≈ 1 inside, ≈ 0 outside), which does not depend on that
//! other shell's orientation. Shells are assumed not to intersect (that is checked elsewhere).

use glam::DVec3;

/// What [`nesting_depths`] needs of a shell: its bounding box and a point of it.
#[derive(Debug, Clone, Copy)]
pub struct ShellProbe {
    /// Bounding box.
    pub min: DVec3,
    /// Bounding box.
    pub max: DVec3,
    /// A point on the shell (e.g. a corner of its first triangle).
    pub probe: DVec3,
}

/// The nesting depth of each shell: how many of the other shells contain its probe point.
/// `winding(j, p)` is the winding number of `p` with respect to shell `j` (see
/// [`winding_number`]); it is asked only for shells whose box contains the other's (a nested
/// shell lies wholly inside its container's box, which also keeps intersecting shells apart).
pub fn nesting_depths(shells: &[ShellProbe], winding: impl Fn(usize, DVec3) -> f64) -> Vec<usize> {
    shells
        .iter()
        .enumerate()
        .map(|(i, s)| {
            shells
                .iter()
                .enumerate()
                .filter(|&(j, r)| {
                    j != i
                        && s.min.cmpge(r.min).all()
                        && s.max.cmple(r.max).all()
                        && winding(j, s.probe).abs() > 0.5
                })
                .count()
        })
        .collect()
}

/// Generalised winding number of `p` with respect to the closed surface made of `triangles`
/// (van Oosterom–Strackee solid angles): ±1 inside, 0 outside.
pub fn winding_number(p: DVec3, triangles: impl Iterator<Item = [DVec3; 3]>) -> f64 {
    let mut omega = 0.0;
    for [a, b, c] in triangles {
        let (a, b, c) = (a - p, b - p, c - p);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        omega += 2.0 * num.atan2(den);
    }
    omega / (4.0 * std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::box_mesh;
    use crate::{Mesh, Vec3};

    fn corners(m: &Mesh) -> impl Iterator<Item = [DVec3; 3]> + '_ {
        (0..m.triangles.len()).map(|t| m.corners_f64(t))
    }

    fn probe(m: &Mesh) -> ShellProbe {
        let b = m.bounding_box();
        ShellProbe {
            min: b.min.as_dvec3(),
            max: b.max.as_dvec3(),
            probe: m.positions[m.triangles[0][0] as usize].as_dvec3(),
        }
    }

    /// A box inside a box inside a box, and one beside them: depths 0, 1, 2 and 0, whatever
    /// the shells' orientations; the winding number is ±1 inside and 0 outside.
    #[test]
    fn depths_count_the_containing_shells() {
        let outer = box_mesh(Vec3::ZERO, Vec3::splat(30.0), 1);
        let mut middle = box_mesh(Vec3::splat(5.0), Vec3::splat(25.0), 1);
        for t in &mut middle.triangles {
            t.swap(1, 2);
        }
        let inner = box_mesh(Vec3::splat(10.0), Vec3::splat(20.0), 1);
        let beside = box_mesh(Vec3::new(40.0, 0.0, 0.0), Vec3::new(50.0, 10.0, 10.0), 1);
        let shells = [&outer, &middle, &inner, &beside];
        let probes: Vec<ShellProbe> = shells.iter().map(|m| probe(m)).collect();
        let depths = nesting_depths(&probes, |j, p| winding_number(p, corners(shells[j])));
        assert_eq!(depths, vec![0, 1, 2, 0]);
        let w = |m: &Mesh, p: DVec3| winding_number(p, corners(m));
        assert!((w(&outer, DVec3::splat(15.0)) - 1.0).abs() < 1e-9);
        assert!((w(&middle, DVec3::splat(15.0)) + 1.0).abs() < 1e-9);
        assert!(w(&outer, DVec3::splat(45.0)).abs() < 1e-9);
    }
}
