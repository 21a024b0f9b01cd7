//! The interior of a patch (its core): the lattice triangles far from the boundary, known in
//! closed form.
//!
//! Away from the boundary the constrained Delaunay triangulation of the lattice is the lattice's
//! own triangulation: an equilateral triangle's circumcircle (radius h/√3) holds no other lattice
//! point (the nearest are 2h/√3 from its centre), so it is Delaunay, and no constraint crosses
//! it. Only the band along the boundary needs spade (session 5: the two bulk loads of every
//! whole patch were ~70 % of the 350 MB case's remesh). The triangles whose three corners are at
//! least `gap` from every boundary segment form the core; the band triangulation gets the core's
//! outline as extra constraints (edges of the full triangulation, so that changes nothing) and
//! never sees the points inside it.

use glam::DVec2;

use super::lattice::{Lattice, NearTest};

/// The core of one patch, in the patch's local ids (`nb` boundary points, then the lattice).
#[derive(Debug, Default)]
pub(crate) struct Core {
    /// Lattice triangles with all three corners at least `gap` from the boundary,
    /// counter-clockwise.
    pub tris: Vec<[u32; 3]>,
    /// Edges of core triangles whose other side is not a core triangle.
    pub outline: Vec<[u32; 2]>,
    /// The points the band triangulation sees, increasing: the boundary (`0..nb`), the lattice
    /// points that are not corners of a core triangle, and the outline's points.
    pub band: Vec<u32>,
    /// Per entry of `band`: the point is on the outline (so it must not move).
    pub on_outline: Vec<bool>,
}

/// Dense lookup of lattice points by (row, column).
struct Grid {
    j0: i64,
    /// Per row `j - j0`: first column and the point ids (`u32::MAX`: none) from there on.
    rows: Vec<(i32, Vec<u32>)>,
}

impl Grid {
    fn new(lattice: &Lattice) -> Grid {
        let n = lattice.points.len() as u32;
        let (j0, j1) = match (lattice.rows.first(), lattice.rows.last()) {
            (Some(a), Some(b)) => (a.0, b.0),
            _ => (0, -1),
        };
        let mut rows: Vec<(i32, Vec<u32>)> = vec![(0, Vec::new()); (j1 - j0 + 1).max(0) as usize];
        for (r, &(j, first)) in lattice.rows.iter().enumerate() {
            let end = lattice.rows.get(r + 1).map_or(n, |x| x.1);
            let cols = &lattice.cols[first as usize..end as usize];
            let (c0, c1) = (cols[0], cols[cols.len() - 1]);
            let mut ids = vec![u32::MAX; (c1 - c0 + 1) as usize];
            for (k, &c) in cols.iter().enumerate() {
                ids[(c - c0) as usize] = first + k as u32;
            }
            rows[(j - j0) as usize] = (c0, ids);
        }
        Grid { j0, rows }
    }

    /// The point at column `i` of row `j`.
    fn at(&self, i: i64, j: i64) -> Option<u32> {
        let (c0, ids) = self.rows.get(usize::try_from(j - self.j0).ok()?)?;
        let k = usize::try_from(i - *c0 as i64).ok()?;
        ids.get(k).copied().filter(|&v| v != u32::MAX)
    }
}

/// Doubled x coordinate (in units of h/2) of column `i` of row `j`, and back: on this axis the
/// lattice is a plain integer lattice, where the point across an edge is `a + b - c`.
fn doubled(i: i64, j: i64) -> i64 {
    2 * i + j.rem_euclid(2)
}

fn undoubled(q: i64, j: i64) -> i64 {
    (q - j.rem_euclid(2)).div_euclid(2)
}

/// Splits the lattice (local ids `nb..`) of a patch bounded by `segs` into the core (triangles
/// with all corners at least `gap` from `segs`) and the band.
pub(crate) fn split(lattice: &Lattice, segs: &[[DVec2; 2]], gap: f64, nb: usize) -> Core {
    let n = lattice.points.len();
    let mut core = Core::default();
    if n == 0 || segs.is_empty() {
        core.band = (0..(nb + n) as u32).collect();
        core.on_outline = vec![false; nb + n];
        return core;
    }
    let test = NearTest::new(segs, gap);
    let far: Vec<bool> = lattice.points.iter().map(|&p| !test.near(p)).collect();
    let grid = Grid::new(lattice);
    let far_at = |i: i64, j: i64| grid.at(i, j).filter(|&v| far[v as usize]);

    // Core triangles, lattice ids, row pair by row pair: "up" triangles on an edge of the lower
    // row, "down" triangles on an edge of the upper row (both counter-clockwise). An edge whose
    // apex on the other side (a + b - c on the doubled axis) is not a far point is on the
    // outline: its other triangle is not core.
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut in_core = vec![false; n];
    let mut on_outline = vec![false; n];
    let mut outline: Vec<[u32; 2]> = Vec::new();
    let mut emit = |t: [u32; 3], c: [(i64, i64); 3]| {
        let d = c.map(|(i, j)| (doubled(i, j), j));
        for k in 0..3 {
            in_core[t[k] as usize] = true;
            let (a, b, o) = (d[k], d[(k + 1) % 3], d[(k + 2) % 3]);
            let (q, j) = (a.0 + b.0 - o.0, a.1 + b.1 - o.1);
            if far_at(undoubled(q, j), j).is_none() {
                outline.push([t[k], t[(k + 1) % 3]]);
                on_outline[t[k] as usize] = true;
                on_outline[t[(k + 1) % 3] as usize] = true;
            }
        }
        tris.push(t);
    };
    let rows = &lattice.rows;
    for r in 0..rows.len().saturating_sub(1) {
        let ((j, lo_first), (j_up, up_first)) = (rows[r], rows[r + 1]);
        if j_up != j + 1 {
            continue;
        }
        let up_end = rows.get(r + 2).map_or(n as u32, |x| x.1);
        let even = j.rem_euclid(2) == 0;
        for v in lo_first..up_first {
            let i = lattice.cols[v as usize] as i64;
            let k = if even { i } else { i + 1 };
            if far[v as usize]
                && let (Some(b), Some(c)) = (far_at(i + 1, j), far_at(k, j_up))
            {
                emit([v, b, c], [(i, j), (i + 1, j), (k, j_up)]);
            }
        }
        for v in up_first..up_end {
            let k = lattice.cols[v as usize] as i64;
            let i = if even { k + 1 } else { k };
            if far[v as usize]
                && let (Some(b), Some(c)) = (far_at(i, j), far_at(k + 1, j_up))
            {
                emit([v, b, c], [(k, j_up), (i, j), (k + 1, j_up)]);
            }
        }
    }

    let off = nb as u32;
    core.band = (0..off).collect();
    core.on_outline = vec![false; nb];
    for v in 0..n {
        if !in_core[v] || on_outline[v] {
            core.band.push(off + v as u32);
            core.on_outline.push(on_outline[v]);
        }
    }
    for t in &mut tris {
        *t = t.map(|v| off + v);
    }
    for e in &mut outline {
        *e = e.map(|v| off + v);
    }
    core.tris = tris;
    core.outline = outline;
    core
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planar::lattice::points_inside;

    fn square(a: f64) -> Vec<[DVec2; 2]> {
        let c = [
            DVec2::new(0.0, 0.0),
            DVec2::new(a, 0.0),
            DVec2::new(a, a),
            DVec2::new(0.0, a),
        ];
        (0..4).map(|k| [c[k], c[(k + 1) % 4]]).collect()
    }

    #[test]
    fn core_triangles_are_equilateral_counter_clockwise_and_far() {
        let segs = square(10.0);
        let lattice = points_inside(&segs, 1.0, 0.6);
        let core = split(&lattice, &segs, 3.0, 0);
        assert!(!core.tris.is_empty());
        let p = |v: u32| lattice.points[v as usize];
        for t in &core.tris {
            let [a, b, c] = t.map(p);
            assert!((b - a).perp_dot(c - a) > 0.0, "clockwise {t:?}");
            for (x, y) in [(a, b), (b, c), (c, a)] {
                assert!(((x - y).length() - 1.0).abs() < 1e-9);
            }
            for q in [a, b, c] {
                assert!(q.min_element() >= 3.0 && q.max_element() <= 7.0, "{q}");
            }
        }
        // A square's core is one region: its outline is a closed loop (every point on it has
        // as many outline edges leaving as arriving).
        let mut degree = std::collections::HashMap::new();
        for e in &core.outline {
            *degree.entry(e[0]).or_insert(0i32) += 1;
            *degree.entry(e[1]).or_insert(0i32) -= 1;
        }
        assert!(degree.values().all(|&d| d == 0));
        // Every core triangle's corner is either on the outline (in the band) or not in the
        // band at all.
        for t in &core.tris {
            for &v in t {
                if let Ok(k) = core.band.binary_search(&v) {
                    assert!(core.on_outline[k]);
                }
            }
        }
    }

    #[test]
    fn narrow_patch_has_no_core() {
        let segs = square(4.0);
        let lattice = points_inside(&segs, 1.0, 0.6);
        let core = split(&lattice, &segs, 3.0, 4);
        assert!(core.tris.is_empty() && core.outline.is_empty());
        assert_eq!(core.band.len(), 4 + lattice.points.len());
    }
}
