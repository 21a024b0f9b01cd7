//! Hole filling: boundary loops, size limits, one triangulated patch per loop.

use glam::{DVec3, Vec3};
use rustc_hash::FxHashMap;

use crate::report::{FilledHole, RepairError};
use crate::table::{NONE, Table, next};
use crate::triangulate::triangulate_loop;

/// A boundary loop: vertices in the mesh's boundary direction (each `loop[i] → loop[i+1]` is a
/// boundary half-edge).
pub(crate) type Loop = Vec<u32>;

/// The boundary loops of the live triangles. Every vertex must be manifold (one fan), so each
/// boundary vertex has exactly one outgoing boundary half-edge and the loops are well defined.
pub(crate) fn boundary_loops(table: &Table) -> Vec<Loop> {
    let mut seen = vec![false; table.twin.len()];
    let mut loops = Vec::new();
    for h0 in 0..table.twin.len() as u32 {
        if seen[h0 as usize] || table.twin(h0) != NONE || !table.alive[(h0 / 3) as usize] {
            continue;
        }
        loops.push(walk_loop(table, h0, &mut seen, |h| {
            boundary_successor(table, h)
        }));
    }
    loops
}

/// The holes through pinch vertices, where two fans of triangles meet with boundary edges at
/// the same vertex: two dropped facets that share one corner, or three round a facet that is
/// left joined to the rest only by its corners. At a vertex with two such fans the hole's
/// boundary crosses over to the other fan (the triangle that is missing spans the two), so each
/// hole comes out as its own loop; at a vertex with more fans the walk stays in its fan and the
/// resulting closed walk is cut at its repeated vertices. Loops through no pinch vertex are
/// left to the hole pass.
pub(crate) fn pinched_loops(table: &Table) -> Vec<Loop> {
    let open = |h: u32| table.twin(h) == NONE && table.alive[(h / 3) as usize];
    let mut leaving: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for h in (0..table.twin.len() as u32).filter(|&h| open(h)) {
        leaving.entry(table.origin(h)).or_default().push(h);
    }
    leaving.retain(|_, hs| hs.len() >= 2);
    let mut seen = vec![false; table.twin.len()];
    let mut loops = Vec::new();
    for (_, starts) in leaving.iter() {
        for &h0 in starts {
            if seen[h0 as usize] {
                continue;
            }
            let lp = walk_loop(table, h0, &mut seen, |h| {
                let same_fan = boundary_successor(table, h);
                match leaving.get(&table.dest(h)).map(Vec::as_slice) {
                    Some(&[a, b]) if a == same_fan => b,
                    Some(&[a, _]) => a,
                    _ => same_fan,
                }
            });
            loops.extend(split_at_repeats(&lp));
        }
    }
    loops
}

/// The loop of origins from boundary half-edge `h0`, following `successor` until it comes
/// back (or meets a half-edge already walked), marking each half-edge in `seen`.
fn walk_loop(table: &Table, h0: u32, seen: &mut [bool], successor: impl Fn(u32) -> u32) -> Loop {
    let mut lp = Vec::new();
    let mut h = h0;
    loop {
        seen[h as usize] = true;
        lp.push(table.origin(h));
        h = successor(h);
        if h == h0 || seen[h as usize] || lp.len() > table.twin.len() {
            return lp;
        }
    }
}

/// The boundary half-edge leaving `dest(h)` in the fan of `h`'s triangle: turn round `dest(h)`
/// until the twin is missing.
fn boundary_successor(table: &Table, h: u32) -> u32 {
    let mut g = next(h);
    let mut guard = 0;
    while table.twin(g) != NONE && guard < 4096 {
        g = next(table.twin(g));
        guard += 1;
    }
    g
}

/// Cuts a closed walk into simple loops at its repeated vertices, in the walk's direction:
/// `[a, v, d, c, v, b]` → `[v, d, c]` and `[a, v, b]`.
fn split_at_repeats(lp: &Loop) -> Vec<Loop> {
    let mut loops = Vec::new();
    let mut stack: Vec<u32> = Vec::with_capacity(lp.len());
    for &v in lp {
        match stack.iter().position(|&w| w == v) {
            Some(k) => {
                loops.push(stack[k..].to_vec());
                stack.truncate(k + 1);
            }
            None => stack.push(v),
        }
    }
    loops.push(stack);
    loops.retain(|l| l.len() >= 3);
    loops
}

fn diameter(positions: &[Vec3], lp: &Loop) -> f32 {
    let mut d2 = 0f32;
    for (i, &a) in lp.iter().enumerate() {
        for &b in &lp[i + 1..] {
            d2 = d2.max(positions[a as usize].distance_squared(positions[b as usize]));
        }
    }
    d2.sqrt()
}

/// Refuses the first open shell that lies wholly in one plane (within 1e-5 of its size): a single
/// facet, a flat surface body. Its hole is its own outline, which a missing-facet fill would accept
/// whatever its size, and the patch would be the sheet's reversed copy: zero volume, reported later
/// as crossings. One walk over the triangles of each shell that has a loop.
pub(crate) fn refuse_flat_sheets(
    table: &Table,
    positions: &[Vec3],
    loops: &[Loop],
) -> Result<(), RepairError> {
    let mut visited = vec![false; table.tris.len()];
    let mut shell = Vec::new();
    for lp in loops {
        let seed = table.vhe[lp[0] as usize];
        if seed == NONE || visited[(seed / 3) as usize] {
            continue;
        }
        collect_shell(table, seed / 3, &mut visited, &mut shell);
        if is_flat(table, positions, &shell) {
            let vertex = lp[0];
            return Err(RepairError::FlatSheet {
                triangles: shell.len(),
                edges: lp.len(),
                vertex,
                position: positions[vertex as usize],
            });
        }
    }
    Ok(())
}

/// The live triangles connected to `t0` through shared edges, into `out`.
fn collect_shell(table: &Table, t0: u32, visited: &mut [bool], out: &mut Vec<u32>) {
    out.clear();
    visited[t0 as usize] = true;
    out.push(t0);
    let mut i = 0;
    while i < out.len() {
        let t = out[i];
        i += 1;
        for h in 3 * t..3 * t + 3 {
            let twin = table.twin(h);
            if twin == NONE {
                continue;
            }
            let u = twin / 3;
            if table.alive[u as usize] && !visited[u as usize] {
                visited[u as usize] = true;
                out.push(u);
            }
        }
    }
}

/// Whether every corner of `shell` lies within 1e-5 of the shell's size of one plane: the plane
/// through its first corner normal to its summed vector area (for a flat sheet, its own normal;
/// a curved open shell fails at its first corner off that plane).
fn is_flat(table: &Table, positions: &[Vec3], shell: &[u32]) -> bool {
    let corner = |t: u32, k: usize| positions[table.tris[t as usize][k] as usize].as_dvec3();
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let mut area2 = DVec3::ZERO;
    for &t in shell {
        let [a, b, c] = [corner(t, 0), corner(t, 1), corner(t, 2)];
        area2 += (b - a).cross(c - a);
        lo = lo.min(a.min(b).min(c));
        hi = hi.max(a.max(b).max(c));
    }
    let size = lo.distance(hi);
    if area2.length() <= 1e-9 * size * size {
        return false;
    }
    let n = area2.normalize();
    let p0 = corner(shell[0], 0);
    shell
        .iter()
        .all(|&t| (0..3).all(|k| (corner(t, k) - p0).dot(n).abs() <= 1e-5 * size))
}

/// Refuses the largest loop beyond the limits (a missing facet excepted, see
/// [`is_missing_facet`]). A loop that is a slit between near-duplicate vertices (see
/// [`crack_width`]) is refused as a crack, not as a hole to close in CAD: `weld` gives the
/// boundary weld's tolerance (mm) and ratio for that message.
pub(crate) fn check_limits(
    positions: &[Vec3],
    loops: &[Loop],
    max_edges: u32,
    max_diameter: f32,
    weld: (f64, f64),
) -> Result<(), RepairError> {
    let mut worst: Option<(usize, f32, u32, usize)> = None;
    for (i, lp) in loops.iter().enumerate() {
        if is_missing_facet(positions, lp) {
            continue;
        }
        let d = if lp.len() > max_edges as usize {
            f32::INFINITY
        } else {
            diameter(positions, lp)
        };
        if lp.len() > max_edges as usize || d > max_diameter {
            let d = if d.is_finite() {
                d
            } else {
                lp_bbox_diagonal(positions, lp)
            };
            if worst.is_none_or(|w| lp.len() > w.0) {
                worst = Some((lp.len(), d, lp[0], i));
            }
        }
    }
    let Some((edges, diameter, vertex, i)) = worst else {
        return Ok(());
    };
    if let Some((width, a, b)) = crack_width(positions, &loops[i]) {
        let (tolerance, ratio) = weld;
        return Err(RepairError::Crack {
            width,
            a,
            b,
            pa: positions[a as usize],
            pb: positions[b as usize],
            edges,
            length: diameter,
            ratio,
            tolerance,
            why: if (width as f64) <= tolerance {
                "did not merge them, since the merge would make an edge non-manifold or a \
                 triangle turned over or degenerate"
            } else if tolerance > 0.0 {
                "merges only vertices closer than that"
            } else {
                "is off"
            },
            holes: loops.len(),
        });
    }
    Err(RepairError::HoleTooLarge {
        edges,
        diameter,
        max_edges,
        max_diameter,
        vertex,
        position: positions[vertex as usize],
        holes: loops.len(),
    })
}

/// Largest loop examined for a crack (the test compares every pair of its vertices).
const MAX_CRACK_LOOP: usize = 4096;

/// If the loop is a slit rather than a hole, its width and the widest pair of near-duplicate
/// vertices across it. A slit encloses almost no area (vector area at most 1e-3 of its diameter
/// squared) and has vertices on one side within 1e-3 of its diameter of vertices on the other
/// (non-adjacent in the loop): unwelded copies of the same vertex. The width is the largest
/// distance between such a vertex and its nearest copy across the slit.
pub(crate) fn crack_width(positions: &[Vec3], lp: &Loop) -> Option<(f32, u32, u32)> {
    let n = lp.len();
    if !(4..=MAX_CRACK_LOOP).contains(&n) {
        return None;
    }
    let p: Vec<DVec3> = lp
        .iter()
        .map(|&v| positions[v as usize].as_dvec3())
        .collect();
    let size = diameter(positions, lp) as f64;
    let area2 = (0..n).map(|i| p[i].cross(p[(i + 1) % n])).sum::<DVec3>();
    if size <= 0.0 || area2.length() > 2e-3 * size * size {
        return None;
    }
    let near = 1e-3 * size;
    let mut widest: Option<(f64, usize, usize)> = None;
    for i in 0..n {
        let nearest = (0..n)
            .filter(|&j| j != i && j != (i + 1) % n && (j + 1) % n != i)
            .map(|j| (p[i].distance(p[j]), j))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, j)) = nearest.filter(|&(d, _)| d <= near)
            && widest.is_none_or(|w| d > w.0)
        {
            widest = Some((d, i, j));
        }
    }
    widest.map(|(d, i, j)| (d as f32, lp[i], lp[j]))
}

/// Whether a loop is one missing facet: three edges, or four in one plane (within 1e-4 of its
/// size), around a non-zero area. Its filling is the facet itself (for four, either diagonal of a
/// plane quadrilateral), so it is filled whatever its size: the commonest defect of coarse CAD
/// exports, where one facet can span the part.
fn is_missing_facet(positions: &[Vec3], lp: &Loop) -> bool {
    let p: Vec<DVec3> = lp
        .iter()
        .map(|&v| positions[v as usize].as_dvec3())
        .collect();
    if !(3..=4).contains(&p.len()) {
        return false;
    }
    // Twice the vector area (Newell), and the loop's size.
    let area2 = (0..p.len())
        .map(|i| p[i].cross(p[(i + 1) % p.len()]))
        .sum::<DVec3>();
    let size = diameter(positions, lp) as f64;
    if area2.length() <= 1e-9 * size * size {
        return false;
    }
    let n = area2.normalize();
    p.iter().all(|&q| (q - p[0]).dot(n).abs() <= 1e-4 * size)
}

/// Bounding-box diagonal of a loop: a cheap stand-in for the diameter of huge loops, which are
/// refused anyway.
fn lp_bbox_diagonal(positions: &[Vec3], lp: &Loop) -> f32 {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &v in lp {
        lo = lo.min(positions[v as usize]);
        hi = hi.max(positions[v as usize]);
    }
    lo.distance(hi)
}

/// Fills every loop, appending vertices to `positions` and patch triangles to `out`.
pub(crate) fn fill(
    table: &Table,
    loops: &[Loop],
    positions: &mut Vec<Vec3>,
    out: &mut Vec<[u32; 3]>,
    refine: bool,
) -> Result<Vec<FilledHole>, RepairError> {
    let mut filled = Vec::with_capacity(loops.len());
    let (mut fan, mut ring) = (Vec::new(), Vec::new());
    for lp in loops {
        // The patch runs against the boundary direction so its edges pair with the mesh's.
        let poly: Vec<u32> = lp.iter().rev().copied().collect();
        let n = poly.len();
        let pts: Vec<DVec3> = poly
            .iter()
            .map(|&v| positions[v as usize].as_dvec3())
            .collect();
        // Chords that are already mesh edges: looked up in each loop vertex's ring.
        let mut existing = Vec::new();
        for (i, &v) in poly.iter().enumerate() {
            table.ring(v, &mut fan, &mut ring);
            for (j, &w) in poly.iter().enumerate() {
                if j > i && ring.contains(&w) {
                    existing.push((i, j));
                }
            }
        }
        let forbidden = |i: usize, j: usize| existing.contains(&(i.min(j), i.max(j)));
        let patch = triangulate_loop(&pts, &forbidden, refine).ok_or(RepairError::HoleNotFillable {
            edges: n,
            vertex: poly[0],
            position: positions[poly[0] as usize],
            reason: "every triangulation would reuse an existing edge or the loop is too long for the \
                     minimum-area fallback",
        })?;
        let base = positions.len() as u32;
        positions.extend(patch.new_points.iter().map(|p| p.as_vec3()));
        let global = |i: u32| {
            if (i as usize) < n {
                poly[i as usize]
            } else {
                base + i - n as u32
            }
        };
        out.extend(patch.triangles.iter().map(|t| t.map(global)));
        let mean_edge = (0..n)
            .map(|i| pts[i].distance(pts[(i + 1) % n]))
            .sum::<f64>()
            / n as f64;
        filled.push(FilledHole {
            edges: n,
            diameter: diameter(positions, lp),
            mean_edge: mean_edge as f32,
            triangles: patch.triangles.len(),
            vertices_added: patch.new_points.len(),
            method: patch.method,
            at: positions[poly[0] as usize].to_array(),
        });
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_eight_splits_into_its_two_holes() {
        assert_eq!(
            split_at_repeats(&vec![1, 9, 4, 3, 9, 2]),
            vec![vec![9, 4, 3], vec![1, 9, 2]]
        );
        // Three holes round one vertex, and a simple loop left whole.
        assert_eq!(
            split_at_repeats(&vec![9, 1, 2, 9, 3, 4, 9, 5, 6]),
            vec![vec![9, 1, 2], vec![9, 3, 4], vec![9, 5, 6]]
        );
        assert_eq!(split_at_repeats(&vec![1, 2, 3, 4]), vec![vec![1, 2, 3, 4]]);
    }
}
