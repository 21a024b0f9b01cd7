//! Point location in the lattices of the point-location textures.
//!
//! The close-packed lattice of the study (`scales`, `dots`): with nearest-neighbour distance `a`,
//! sites sit at `((2i + ((j + k) mod 2))·a/2, j·(√3/2)·a, k·(√3/2)·a)`: rows along X with spacing
//! `a`, each row and each layer shifted by `a/2` from its neighbours. For `a = 2s` this is the
//! study's cell `2s × √3s × √3s` (**Interpretation**: the printed cell sizes fix row and layer
//! spacing to `√3·s`; this is the packing of touching spheres of radius `s` with those spacings).

use glam::DVec3;

const HALF_SQRT3: f64 = 0.866_025_403_784_438_6;

/// `x.floor()` without the `floor` library call it is on x86-64 targets without SSE4.1 (the
/// default): truncate, then step down for negative non-integers. Exact for `|x| < 2^63`;
/// beyond that (or NaN) it saturates like `as i64`, far outside any part.
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// The nearest integer to `x`, ties upwards (`floor(x + ½)`): for the nearest lattice site
/// either neighbour of a tie is equally near.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    floor(x + 0.5)
}

/// Squared distance from `q` to the nearest site of the close-packed lattice of nearest-neighbour
/// distance `a`, and that site.
///
/// Only the rows `j0, j0+1` and layers `k0, k0+1` around `q` can hold the nearest site: the best
/// of those four rows is within `(a/2)² + 2·(√3a/4)² = 0.625a²`, while any other row is at least
/// `(√3a/2)² = 0.75a²` away in Y or Z alone.
#[inline]
pub fn nearest_close_packed(q: DVec3, a: f64) -> (f64, DVec3) {
    let row = HALF_SQRT3 * a;
    let j0 = floor(q.y / row) as i64;
    let k0 = floor(q.z / row) as i64;
    let mut best = (f64::INFINITY, DVec3::ZERO);
    for j in j0..=j0 + 1 {
        for k in k0..=k0 + 1 {
            let shift = ((j + k).rem_euclid(2)) as f64 * 0.5;
            // Nearest site along the row: x = (i + shift)·a.
            let i = round(q.x / a - shift);
            let site = DVec3::new((i + shift) * a, j as f64 * row, k as f64 * row);
            let d2 = (q - site).length_squared();
            if d2 < best.0 {
                best = (d2, site);
            }
        }
    }
    best
}

/// Calls `visit` for every integer cell at Chebyshev distance exactly `r` from `c`.
#[inline]
pub fn for_each_cell_in_ring(c: [i64; 3], r: i64, mut visit: impl FnMut([i64; 3])) {
    for dx in -r..=r {
        for dy in -r..=r {
            let edge = dx.abs() == r || dy.abs() == r;
            if edge {
                for dz in -r..=r {
                    visit([c[0] + dx, c[1] + dy, c[2] + dz]);
                }
            } else {
                visit([c[0] + dx, c[1] + dy, c[2] - r]);
                if r > 0 {
                    visit([c[0] + dx, c[1] + dy, c[2] + r]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force nearest site over a block of lattice indices.
    fn brute(q: DVec3, a: f64) -> f64 {
        let row = HALF_SQRT3 * a;
        let mut best = f64::INFINITY;
        for i in -8..8 {
            for j in -8..8 {
                for k in -8..8 {
                    let shift = ((j + k) as i64).rem_euclid(2) as f64 * 0.5;
                    let s = DVec3::new((i as f64 + shift) * a, j as f64 * row, k as f64 * row);
                    best = best.min((q - s).length_squared());
                }
            }
        }
        best
    }

    #[test]
    fn fast_floor_and_round() {
        for x in [
            -3.5,
            -2.0,
            -1e-300,
            -0.0,
            0.0,
            0.3,
            0.5,
            2.5,
            7.0,
            -7.25,
            1e15 + 0.5,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(round(x), (x + 0.5).floor(), "{x}");
        }
    }

    #[test]
    fn nearest_site_matches_brute_force() {
        for n in 0..3000 {
            let t = n as f64;
            let q = DVec3::new(
                (t * 0.731).sin() * 4.0,
                (t * 0.377).cos() * 4.0,
                (t * 0.173).sin() * 4.0,
            );
            let (d2, _) = nearest_close_packed(q, 1.3);
            assert!((d2 - brute(q, 1.3)).abs() < 1e-12, "{q}");
        }
    }

    #[test]
    fn ring_visits_each_shell_cell_once() {
        for r in 0..4 {
            let mut seen = std::collections::HashSet::new();
            for_each_cell_in_ring([5, -2, 7], r, |c| assert!(seen.insert(c)));
            let side = 2 * r + 1;
            let inner = if r == 0 { 0 } else { (2 * r - 1).pow(3) };
            assert_eq!(seen.len() as i64, side.pow(3) - inner);
            assert!(
                seen.iter()
                    .all(|c| (c[0] - 5).abs().max((c[1] + 2).abs()).max((c[2] - 7).abs()) == r)
            );
        }
    }
}
