//! The hexagonal lattice inside a patch: rows of spacing `h·√3/2`, points `h` apart, every
//! other row shifted by `h/2` (equilateral triangles of side `h`), kept where they are inside
//! the patch (even-odd rule along each row) and at least `gap` from every boundary segment.

use glam::DVec2;

/// Kept lattice points with their lattice coordinates: point `k` is column `cols[k]` of row
/// `j` at `(shift(j) + cols[k]·h, j·h·√3/2)`, `shift(j)` = `h/2` on odd rows, else 0.
#[derive(Debug, Default)]
pub(crate) struct Lattice {
    pub points: Vec<DVec2>,
    pub cols: Vec<i32>,
    /// `(j, first point of the row)` for every row that has points, in increasing `j`; the
    /// points of a row are in increasing column.
    pub rows: Vec<(i64, u32)>,
}

/// Lattice points inside the closed polygon(s) `segs` (any orientation, holes allowed), in
/// row-major order.
pub(crate) fn points_inside(segs: &[[DVec2; 2]], h: f64, gap: f64) -> Lattice {
    let mut out = Lattice::default();
    if segs.is_empty() {
        return out;
    }
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for s in segs {
        for p in s {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
    }
    let row_h = h * 3f64.sqrt() / 2.0;
    let (j0, j1) = ((lo.y / row_h).ceil() as i64, (hi.y / row_h).floor() as i64);
    if j1 < j0 {
        return out;
    }
    let rows = (j1 - j0 + 1) as usize;
    // Row crossings, bucketed by row: each segment only visits the rows it spans.
    let mut crossings: Vec<Vec<f64>> = vec![Vec::new(); rows];
    for [a, b] in segs {
        let (a, b) = if a.y <= b.y { (*a, *b) } else { (*b, *a) };
        if a.y == b.y {
            continue;
        }
        // Half-open [a.y, b.y) so a vertex on a row is counted once.
        let first = ((a.y / row_h).ceil() as i64).max(j0);
        for j in first..=j1 {
            let y = j as f64 * row_h;
            if y >= b.y {
                break;
            }
            if y >= a.y {
                crossings[(j - j0) as usize].push(a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y));
            }
        }
    }
    let grid = SegmentGrid::new(segs, lo, hi, gap);
    for (r, xs) in crossings.iter_mut().enumerate() {
        xs.sort_unstable_by(f64::total_cmp);
        let j = j0 + r as i64;
        let first = out.points.len() as u32;
        let y = j as f64 * row_h;
        let shift = if j.rem_euclid(2) == 1 { 0.5 * h } else { 0.0 };
        for pair in xs.chunks_exact(2) {
            let (i0, i1) = (
                ((pair[0] - shift) / h).ceil() as i64,
                ((pair[1] - shift) / h).floor() as i64,
            );
            for i in i0..=i1 {
                let p = DVec2::new(shift + i as f64 * h, y);
                if !grid.near(p, segs) {
                    out.points.push(p);
                    out.cols.push(i as i32);
                }
            }
        }
        if out.points.len() as u32 > first {
            out.rows.push((j, first));
        }
    }
    out
}

/// The segments within `gap` of a point, in O(1): see [`SegmentGrid`].
pub(crate) struct NearTest<'a> {
    grid: SegmentGrid,
    segs: &'a [[DVec2; 2]],
}

impl<'a> NearTest<'a> {
    pub fn new(segs: &'a [[DVec2; 2]], gap: f64) -> NearTest<'a> {
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for s in segs {
            for p in s {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        NearTest {
            grid: SegmentGrid::new(segs, lo, hi, gap),
            segs,
        }
    }

    /// `p` is within `gap` of a segment.
    pub fn near(&self, p: DVec2) -> bool {
        self.grid.near(p, self.segs)
    }
}

/// Uniform grid of cell size `gap` over the segments, each segment listed in every cell its
/// bounding box grown by `gap` touches: "is p within `gap` of a segment" then looks at one cell.
struct SegmentGrid {
    lo: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    off: Vec<u32>,
    list: Vec<u32>,
    gap2: f64,
}

impl SegmentGrid {
    fn new(segs: &[[DVec2; 2]], lo: DVec2, hi: DVec2, gap: f64) -> SegmentGrid {
        let cell = gap
            .max((hi - lo).max_element() / 2048.0)
            .max(f64::MIN_POSITIVE);
        let lo = lo - DVec2::splat(gap);
        let size = hi + DVec2::splat(gap) - lo;
        let nx = ((size.x / cell) as usize + 1).max(1);
        let ny = ((size.y / cell) as usize + 1).max(1);
        let cells = |s: &[DVec2; 2]| {
            let (a, b) = (
                s[0].min(s[1]) - DVec2::splat(gap),
                s[0].max(s[1]) + DVec2::splat(gap),
            );
            let c0 = ((a - lo) / cell).floor();
            let c1 = ((b - lo) / cell).floor();
            let (x0, y0) = (c0.x.max(0.0) as usize, c0.y.max(0.0) as usize);
            let (x1, y1) = ((c1.x as usize).min(nx - 1), (c1.y as usize).min(ny - 1));
            (y0..=y1).flat_map(move |y| (x0..=x1).map(move |x| y * nx + x))
        };
        let mut off = vec![0u32; nx * ny + 1];
        for s in segs {
            for c in cells(s) {
                off[c + 1] += 1;
            }
        }
        for c in 0..nx * ny {
            off[c + 1] += off[c];
        }
        let mut fill = off.clone();
        let mut list = vec![0u32; off[nx * ny] as usize];
        for (i, s) in segs.iter().enumerate() {
            for c in cells(s) {
                list[fill[c] as usize] = i as u32;
                fill[c] += 1;
            }
        }
        SegmentGrid {
            lo,
            cell,
            nx,
            ny,
            off,
            list,
            gap2: gap * gap,
        }
    }

    fn near(&self, p: DVec2, segs: &[[DVec2; 2]]) -> bool {
        let c = ((p - self.lo) / self.cell).floor();
        if c.x < 0.0 || c.y < 0.0 {
            return false;
        }
        let (x, y) = (c.x as usize, c.y as usize);
        if x >= self.nx || y >= self.ny {
            return false;
        }
        let i = y * self.nx + x;
        self.list[self.off[i] as usize..self.off[i + 1] as usize]
            .iter()
            .any(|&s| {
                let [a, b] = segs[s as usize];
                let ab = b - a;
                let t =
                    ((p - a).dot(ab) / ab.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
                (a + ab * t - p).length_squared() < self.gap2
            })
    }
}
