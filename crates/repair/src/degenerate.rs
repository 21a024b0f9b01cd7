//! Removal of zero-area triangles with three distinct vertices, keeping the surface closed.
//!
//! A zero-area triangle has its three vertices (nearly) on a line. Two local edits remove it
//! without opening the surface:
//! - **collapse** its shortest edge when that edge is at most `collapse_length` long (needles
//!   and tiny triangles): one endpoint moves onto the other, the two triangles on the edge
//!   disappear. Guarded by the link condition (the endpoints share exactly the two opposite
//!   vertices, so no edge becomes non-manifold) and by a normal test (no surviving triangle
//!   turns over).
//! - **flip** its longest edge otherwise (caps: the middle vertex lies on the long edge). The
//!   quad formed with the neighbour is re-split through the middle vertex, which splits the
//!   neighbour where the cap's vertex lies: nothing moves, the volume changes by the cap's
//!   vanishing tetrahedron only.
//!
//! Triangles that become degenerate through an edit are queued again; the pass stops when none
//! is left or no edit is possible (then the caller refuses the mesh).

use glam::{DVec3, Vec3};

use crate::table::{NONE, Table, next, prev};

/// Counts of what the pass did.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct DegenerateStats {
    pub collapsed: usize,
    /// Triangles the collapses deleted: the two on each collapsed edge (one on a boundary
    /// edge), degenerate or not, so that the triangle count can be accounted for.
    pub collapse_removed: usize,
    pub flipped: usize,
    pub max_collapse_length: f32,
}

/// The degeneracy rule: twice the area (|cross product|) at most `area2_eps`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rule {
    pub area2_eps: f64,
    pub collapse_length: f64,
}

#[inline]
fn normal(positions: &[Vec3], t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|v| positions[v as usize].as_dvec3());
    (b - a).cross(c - a)
}

/// Whether live triangle `t` is degenerate under `rule`.
#[inline]
pub(crate) fn is_degenerate(positions: &[Vec3], t: [u32; 3], rule: Rule) -> bool {
    normal(positions, t).length() <= rule.area2_eps
}

/// Scratch buffers for the local edits, so the queue loop does not allocate.
#[derive(Default)]
struct Scratch {
    fan: Vec<u32>,
    fan2: Vec<u32>,
    ring_u: Vec<u32>,
    ring_v: Vec<u32>,
}

/// Removes every degenerate triangle it can. Returns the stats and the live degenerate
/// triangles that are left (empty on success).
pub(crate) fn remove_zero_area(
    table: &mut Table,
    positions: &[Vec3],
    rule: Rule,
) -> (DegenerateStats, Vec<u32>) {
    let mut stats = DegenerateStats::default();
    let mut queue: std::collections::VecDeque<(u32, u8)> = (0..table.tris.len() as u32)
        .filter(|&t| {
            table.alive[t as usize] && is_degenerate(positions, table.tris[t as usize], rule)
        })
        .map(|t| (t, 0))
        .collect();
    let mut s = Scratch::default();
    let mut touched = Vec::new();
    // Each edit either removes a vertex (collapse) or removes a degenerate triangle without
    // creating one (flip), so the work is bounded; the budget only guards against surprises.
    let mut budget = 16 * queue.len() + 64;
    while let Some((t, tries)) = queue.pop_front() {
        if budget == 0 {
            break;
        }
        budget -= 1;
        if !table.alive[t as usize] || !is_degenerate(positions, table.tris[t as usize], rule) {
            continue;
        }
        touched.clear();
        if try_remove(table, positions, rule, t, &mut s, &mut stats, &mut touched) {
            for &u in &touched {
                if table.alive[u as usize] && is_degenerate(positions, table.tris[u as usize], rule)
                {
                    queue.push_back((u, 0));
                }
            }
        } else if tries < 3 {
            // A neighbour's edit may make this one possible.
            queue.push_back((t, tries + 1));
        }
    }
    let left = (0..table.tris.len() as u32)
        .filter(|&t| {
            table.alive[t as usize] && is_degenerate(positions, table.tris[t as usize], rule)
        })
        .collect();
    (stats, left)
}

fn edge_len(positions: &[Vec3], table: &Table, h: u32) -> f64 {
    let (a, b) = (table.origin(h), table.dest(h));
    positions[a as usize]
        .as_dvec3()
        .distance(positions[b as usize].as_dvec3())
}

/// One edit on degenerate triangle `t`; the triangles it changed go to `touched`.
fn try_remove(
    table: &mut Table,
    positions: &[Vec3],
    rule: Rule,
    t: u32,
    s: &mut Scratch,
    stats: &mut DegenerateStats,
    touched: &mut Vec<u32>,
) -> bool {
    let hs = [3 * t, 3 * t + 1, 3 * t + 2];
    let len = hs.map(|h| edge_len(positions, table, h));
    let shortest = (0..3)
        .min_by(|&i, &j| len[i].total_cmp(&len[j]))
        .unwrap_or(0);
    let longest = (0..3)
        .max_by(|&i, &j| len[i].total_cmp(&len[j]))
        .unwrap_or(0);
    if len[shortest] <= rule.collapse_length {
        let h = hs[shortest];
        // Keep the lower-numbered endpoint first (deterministic); else try the other way.
        let keep_dest_first = table.dest(h) < table.origin(h);
        for keep_dest in [keep_dest_first, !keep_dest_first] {
            if let Some(removed) = collapse(table, positions, rule, h, keep_dest, s, touched) {
                stats.collapsed += 1;
                stats.collapse_removed += removed;
                stats.max_collapse_length = stats.max_collapse_length.max(len[shortest] as f32);
                return true;
            }
        }
    }
    if flip(table, positions, rule, hs[longest], s, touched) {
        stats.flipped += 1;
        return true;
    }
    false
}

/// Flips the edge of half-edge `h` (`a→b` in `(a, b, c)`, twin `b→a` in `(b, a, d)`) into
/// `c–d`, if both new triangles are non-degenerate and face the same way as the old pair.
fn flip(
    table: &mut Table,
    positions: &[Vec3],
    rule: Rule,
    h: u32,
    s: &mut Scratch,
    touched: &mut Vec<u32>,
) -> bool {
    let g = table.twin(h);
    if g == NONE {
        return false;
    }
    let (a, b, c, d) = (
        table.origin(h),
        table.dest(h),
        table.origin(prev(h)),
        table.origin(prev(g)),
    );
    if c == d {
        return false;
    }
    table.ring(c, &mut s.fan, &mut s.ring_u);
    if s.ring_u.contains(&d) {
        return false; // c–d exists already: the flip would make it non-manifold
    }
    let (n1, n2) = (normal(positions, [c, a, d]), normal(positions, [c, d, b]));
    let reference = normal(positions, [a, b, c]) + normal(positions, [b, a, d]);
    if n1.length() <= rule.area2_eps
        || n2.length() <= rule.area2_eps
        || n1.dot(n2) <= 0.0
        || n1.dot(reference) <= 0.0
        || n2.dot(reference) <= 0.0
    {
        return false;
    }
    let (t, t2) = table.flip_edge(h);
    touched.extend([t, t2]);
    true
}

/// Collapses the edge of half-edge `h` = `u→v`: removes `v` (moving its triangles onto `u`),
/// or removes `u` when `keep_dest`. Returns the number of triangles deleted (2, or 1 on a
/// boundary edge), `None` when the collapse is refused.
fn collapse(
    table: &mut Table,
    positions: &[Vec3],
    rule: Rule,
    h: u32,
    keep_dest: bool,
    s: &mut Scratch,
    touched: &mut Vec<u32>,
) -> Option<usize> {
    // Normalise so that `h` runs keep→gone.
    let h = if keep_dest {
        match table.twin(h) {
            NONE => return None, // boundary edge collapses are only done towards the origin
            g => g,
        }
    } else {
        h
    };
    let g = table.twin(h);
    let (keep, gone) = (table.origin(h), table.dest(h));
    let c = table.origin(prev(h));
    let d = if g == NONE {
        NONE
    } else {
        table.origin(prev(g))
    };

    // Link condition: the two endpoints share exactly the opposite vertices.
    let boundary_keep = table.ring(keep, &mut s.fan2, &mut s.ring_u);
    let boundary_gone = table.ring(gone, &mut s.fan, &mut s.ring_v);
    if g != NONE && boundary_keep && boundary_gone {
        return None; // an interior edge between two boundary vertices: would pinch the surface
    }
    let common = s
        .ring_u
        .iter()
        .filter(|x| s.ring_v.binary_search(x).is_ok())
        .count();
    let expected = if g == NONE { 1 } else { 2 };
    if common != expected || !s.ring_u.contains(&c) || (d != NONE && !s.ring_u.contains(&d)) {
        return None;
    }
    // A removed triangle whose two other edges are both boundary would leave a dangling vertex.
    if table.twin(next(h)) == NONE && table.twin(prev(h)) == NONE {
        return None;
    }
    if g != NONE && table.twin(next(g)) == NONE && table.twin(prev(g)) == NONE {
        return None;
    }
    // Geometry: no surviving triangle of `gone`'s fan may turn over.
    let (t, t2) = (h / 3, if g == NONE { NONE } else { g / 3 });
    for &f in &s.fan {
        let tri = f / 3;
        if tri == t || tri == t2 {
            continue;
        }
        let old = table.tris[tri as usize];
        let new = old.map(|x| if x == gone { keep } else { x });
        let (n0, n1) = (normal(positions, old), normal(positions, new));
        if n0.length() > rule.area2_eps && n0.dot(n1) <= 0.0 {
            return None;
        }
    }
    // Stitch the outer neighbours of the two removed triangles to each other.
    let (x, y) = (table.twin(next(h)), table.twin(prev(h)));
    table.link(x, y);
    if g != NONE {
        let (z, w) = (table.twin(next(g)), table.twin(prev(g)));
        table.link(z, w);
    }
    for dead in [t, t2] {
        if dead == NONE {
            continue;
        }
        table.alive[dead as usize] = false;
        for k in 0..3 {
            table.twin[(3 * dead + k) as usize] = NONE;
        }
    }
    // Move the rest of the fan of `gone` onto `keep`.
    for i in 0..s.fan.len() {
        let tri = s.fan[i] / 3;
        if tri == t || tri == t2 {
            continue;
        }
        for x in table.tris[tri as usize].iter_mut() {
            if *x == gone {
                *x = keep;
            }
        }
        touched.push(tri);
    }
    table.vhe[gone as usize] = NONE;
    for &tri in touched.iter() {
        table.touch(tri);
    }
    // `keep`'s own fan outside `gone`'s may hold its only live half-edge reference.
    for i in 0..s.fan2.len() {
        let tri = s.fan2[i] / 3;
        if table.alive[tri as usize] {
            table.touch(tri);
            touched.push(tri);
        }
    }
    Some(if t2 == NONE { 1 } else { 2 })
}
