//! How closed shells nest: the depth of each (how many other shells contain it), which fixes
//! the orientation it must have. A shell no other contains bounds a solid (positive signed
//! volume); one inside another is a cavity (negative); inside two, a solid again; and so on.
//! Containment is decided by the generalised winding number of a point of the shell with
//! respect to each other shell (|w| ≈ 1 inside, ≈ 0 outside), which does not depend on that
//! other shell's orientation. Shells are assumed not to intersect (that is checked elsewhere).

use glam::DVec3;
use rayon::prelude::*;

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
///
/// The candidate containers come from a grid over the shells' boxes ([`ContainerGrid`]), not
/// from all pairs: a plate of 80 000 small parts took 17 s in `repair` comparing every pair of
/// boxes (audit13). The same shells are asked as by the pairwise test, so the depths are equal.
pub fn nesting_depths(
    shells: &[ShellProbe],
    winding: impl Fn(usize, DVec3) -> f64 + Sync,
) -> Vec<usize> {
    containers(shells, winding).iter().map(Vec::len).collect()
}

/// Where a shell sits among the others: its [`nesting_depths`] depth and its immediate
/// container (the containing shell of the greatest depth), `None` at depth 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nesting {
    pub depth: usize,
    pub parent: Option<usize>,
}

/// The depth and immediate container of each shell (see [`nesting_depths`]): what a rule that
/// follows a shell's container needs, e.g. the inner shells of an inside-out part.
pub fn nesting(
    shells: &[ShellProbe],
    winding: impl Fn(usize, DVec3) -> f64 + Sync,
) -> Vec<Nesting> {
    let containers = containers(shells, winding);
    containers
        .iter()
        .map(|c| Nesting {
            depth: c.len(),
            parent: c.iter().copied().max_by_key(|&j| containers[j].len()),
        })
        .collect()
}

/// The shells that contain each shell.
fn containers(
    shells: &[ShellProbe],
    winding: impl Fn(usize, DVec3) -> f64 + Sync,
) -> Vec<Vec<usize>> {
    let grid = ContainerGrid::new(shells);
    shells
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            grid.candidates(s.min)
                .filter(|&j| j != i && inside(s, &shells[j], j, &winding))
                .collect()
        })
        .collect()
}

/// Whether shell `s` lies inside shell `r` (number `j`): its box within `r`'s and its probe
/// point enclosed by `r` (winding number ±1, not 0).
fn inside(
    s: &ShellProbe,
    r: &ShellProbe,
    j: usize,
    winding: &impl Fn(usize, DVec3) -> f64,
) -> bool {
    s.min.cmpge(r.min).all() && s.max.cmple(r.max).all() && winding(j, s.probe).abs() > 0.5
}

/// Shells whose boxes may contain a point: a uniform grid of about one cell per shell over all
/// the boxes, each box listed in every cell it overlaps, except boxes over more than
/// [`ContainerGrid::MAX_CELLS_PER_BOX`] cells, which are candidates everywhere (a few large
/// outer shells). A box that contains a point overlaps the point's cell (both are found by the
/// same clamped floor of the coordinates), so no container is missed.
struct ContainerGrid {
    origin: DVec3,
    inv_cell: f64,
    dims: [usize; 3],
    /// Per cell, the range of `listed` holding its boxes (counting-sort layout).
    starts: Vec<u32>,
    listed: Vec<u32>,
    everywhere: Vec<u32>,
}

impl ContainerGrid {
    const MAX_CELLS_PER_BOX: usize = 64;

    fn new(shells: &[ShellProbe]) -> Self {
        let (lo, hi) = shells.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), s| (lo.min(s.min), hi.max(s.max)),
        );
        let extent = (hi - lo).max(DVec3::splat(0.0));
        // About one cell per shell over the boxes' hull (its flat sides count as a thousandth
        // of the largest, so a plate of parts gets a plate of cells), at most 1024 per axis.
        let side = extent.max_element();
        let cell = if side > 0.0 && side.is_finite() {
            let volume: f64 = (0..3).map(|a| extent[a].max(1e-3 * side)).product();
            (volume / shells.len() as f64).cbrt()
        } else {
            1.0
        };
        let mut inv_cell = 1.0 / cell;
        let mut dims = [0, 1, 2].map(|a| ((extent[a] * inv_cell) as usize + 1).min(1024));
        // The cells' count stays linear in the shells' whatever the hull's shape.
        while dims.iter().product::<usize>() > 8 * shells.len() + 1024 {
            inv_cell *= 0.5;
            dims = [0, 1, 2].map(|a| ((extent[a] * inv_cell) as usize + 1).min(1024));
        }
        let mut grid = ContainerGrid {
            origin: if lo.is_finite() { lo } else { DVec3::ZERO },
            inv_cell,
            dims,
            starts: vec![0; dims[0] * dims[1] * dims[2] + 1],
            listed: Vec::new(),
            everywhere: Vec::new(),
        };
        let ranges: Vec<Option<([usize; 3], [usize; 3])>> = shells
            .iter()
            .map(|s| {
                let (a, b) = (grid.cell(s.min), grid.cell(s.max));
                let cells: usize = (0..3).map(|k| b[k] - a[k] + 1).product();
                (cells <= Self::MAX_CELLS_PER_BOX).then_some((a, b))
            })
            .collect();
        // Counting sort: sizes, prefix sums, then the lists.
        let dims = grid.dims;
        for r in ranges.iter().flatten() {
            for c in cells_in(dims, *r) {
                grid.starts[c + 1] += 1;
            }
        }
        for c in 1..grid.starts.len() {
            grid.starts[c] += grid.starts[c - 1];
        }
        let mut fill = grid.starts.clone();
        grid.listed = vec![0; *grid.starts.last().unwrap_or(&0) as usize];
        for (j, r) in ranges.iter().enumerate() {
            match r {
                Some(r) => {
                    for c in cells_in(dims, *r) {
                        grid.listed[fill[c] as usize] = j as u32;
                        fill[c] += 1;
                    }
                }
                None => grid.everywhere.push(j as u32),
            }
        }
        grid
    }

    /// The cell of `p`, clamped to the grid (NaN and points below the origin go to 0).
    fn cell(&self, p: DVec3) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            let q = ((p[a] - self.origin[a]) * self.inv_cell).max(0.0);
            (q as usize).min(self.dims[a] - 1)
        })
    }

    /// The shells whose boxes may contain `p`, each once.
    fn candidates(&self, p: DVec3) -> impl Iterator<Item = usize> + '_ {
        let [x, y, z] = self.cell(p);
        let c = x + self.dims[0] * (y + self.dims[1] * z);
        let listed = &self.listed[self.starts[c] as usize..self.starts[c + 1] as usize];
        listed.iter().chain(&self.everywhere).map(|&j| j as usize)
    }
}

/// The indices of the cells from `a` to `b` (inclusive, each axis) in a grid of `dims`.
fn cells_in(dims: [usize; 3], (a, b): ([usize; 3], [usize; 3])) -> impl Iterator<Item = usize> {
    (a[2]..=b[2]).flat_map(move |z| {
        (a[1]..=b[1]).flat_map(move |y| (a[0]..=b[0]).map(move |x| x + dims[0] * (y + dims[1] * z)))
    })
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
        // The immediate container is the nearest one, not the outermost.
        let parents: Vec<Option<usize>> =
            nesting(&probes, |j, p| winding_number(p, corners(shells[j])))
                .iter()
                .map(|n| n.parent)
                .collect();
        assert_eq!(parents, vec![None, Some(0), Some(1), None]);
        let w = |m: &Mesh, p: DVec3| winding_number(p, corners(m));
        assert!((w(&outer, DVec3::splat(15.0)) - 1.0).abs() < 1e-9);
        assert!((w(&middle, DVec3::splat(15.0)) + 1.0).abs() < 1e-9);
        assert!(w(&outer, DVec3::splat(45.0)).abs() < 1e-9);
    }

    /// The pairwise test the grid replaced: every other shell whose box contains this one's.
    fn brute_force(shells: &[ShellProbe], winding: impl Fn(usize, DVec3) -> f64) -> Vec<usize> {
        (0..shells.len())
            .map(|i| {
                let s = &shells[i];
                (0..shells.len())
                    .filter(|&j| j != i && inside(s, &shells[j], j, &winding))
                    .count()
            })
            .collect()
    }

    /// Boxes of sizes from 1e-3 to 10 of the scene (so some span more cells than the grid
    /// lists), with shared faces and equal copies: the grid finds exactly the containers the
    /// pairwise test finds, with a winding that says "inside" for every other shell, and with
    /// one that depends on the shell and the point.
    #[test]
    fn grid_candidates_give_the_pairwise_depths() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut shells: Vec<ShellProbe> = (0..700)
            .map(|_| {
                let c = DVec3::new(next(), next(), next()) * 100.0;
                let h = DVec3::splat(10f64.powf(-3.0 + 4.0 * next()) * 50.0);
                ShellProbe {
                    min: c - h,
                    max: c + h,
                    probe: c - h,
                }
            })
            .collect();
        // Equal boxes and a box sharing a face with its container.
        shells.push(shells[3]);
        let mut inner = shells[5];
        inner.max.x = inner.min.x + 0.5 * (inner.max.x - inner.min.x);
        shells.push(inner);
        let all = |_: usize, _: DVec3| 1.0;
        let depths = nesting_depths(&shells, all);
        assert_eq!(depths, brute_force(&shells, all));
        assert!(depths.iter().any(|&d| d >= 2), "the scene nests");
        let some = |j: usize, p: DVec3| ((j as f64 + p.x).sin() > 0.0) as u8 as f64;
        assert_eq!(nesting_depths(&shells, some), brute_force(&shells, some));
    }

    /// Many small disjoint parts (a plate of 100 000): every depth 0, and each shell is asked
    /// about a handful of candidates, not all the others.
    #[test]
    fn many_disjoint_shells_are_not_compared_pairwise() {
        let shells: Vec<ShellProbe> = (0..100_000)
            .map(|i| {
                let c = DVec3::new((i % 400) as f64, (i / 400) as f64, 0.0);
                ShellProbe {
                    min: c,
                    max: c + DVec3::splat(0.5),
                    probe: c,
                }
            })
            .collect();
        let asked = std::sync::atomic::AtomicUsize::new(0);
        let depths = nesting_depths(&shells, |_, _| {
            asked.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            1.0
        });
        assert!(depths.iter().all(|&d| d == 0));
        assert_eq!(asked.into_inner(), 0, "no box contains another");
        let grid = ContainerGrid::new(&shells);
        let most = shells
            .iter()
            .map(|s| grid.candidates(s.min).count())
            .max()
            .unwrap();
        assert!(most <= 16, "{most} candidates for one shell");
    }
}
