//! Shell orientation: consistent winding by breadth-first search over manifold edges, then
//! every shell outward by its nesting.
//!
//! A closed shell that no other shell contains (depth 0), or that lies inside an even number of
//! shells, must have positive signed volume: the rule `check` applies (`solidtex_mesh::nesting`).
//! A shell at an odd depth may be a cavity (negative) or a solid body inside another
//! (positive: slicers print the union); it is reversed only with its immediate container, so
//! an inside-out part's cavities stay cavities and a file `check` accepts keeps its meaning.
//! Shells are assumed not to intersect (that is refused elsewhere).

use glam::{DVec3, Vec3};
use solidtex_mesh::nesting::{ShellProbe, nesting, winding_number};

use crate::table::{NONE, Table};

/// A shell's triangles and its bounding box.
#[derive(Debug, Clone)]
pub(crate) struct Shell {
    pub triangles: Vec<u32>,
    pub min: DVec3,
    pub max: DVec3,
}

/// The connected shells (triangles joined through paired edges) of the live triangles.
pub(crate) fn shells(table: &Table, positions: &[Vec3]) -> Vec<Shell> {
    let n = table.tris.len();
    let mut label = vec![NONE; n];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for seed in 0..n {
        if !table.alive[seed] || label[seed] != NONE {
            continue;
        }
        let id = out.len() as u32;
        let mut shell = Shell {
            triangles: Vec::new(),
            min: DVec3::INFINITY,
            max: DVec3::NEG_INFINITY,
        };
        label[seed] = id;
        stack.push(seed as u32);
        while let Some(t) = stack.pop() {
            shell.triangles.push(t);
            for k in 0..3 {
                let p = positions[table.tris[t as usize][k] as usize].as_dvec3();
                shell.min = shell.min.min(p);
                shell.max = shell.max.max(p);
                let g = table.twin(3 * t + k as u32);
                if g != NONE && label[(g / 3) as usize] == NONE {
                    label[(g / 3) as usize] = id;
                    stack.push(g / 3);
                }
            }
        }
        out.push(shell);
    }
    out
}

/// Reverses triangles so that every paired edge is traversed in opposite directions by its two
/// triangles. Within each shell the smaller of the two consistent classes is reversed. Returns
/// the number of triangles reversed, or the first edge where the shell is non-orientable.
pub(crate) fn unify(table: &mut Table) -> Result<usize, (u32, u32)> {
    let n = table.tris.len();
    // flip[t]: 0 keep, 1 reverse, NONE unvisited.
    let mut flip = vec![NONE; n];
    let mut reversed = 0;
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for seed in 0..n {
        if !table.alive[seed] || flip[seed] != NONE {
            continue;
        }
        members.clear();
        flip[seed] = 0;
        stack.push(seed as u32);
        while let Some(t) = stack.pop() {
            members.push(t);
            for k in 0..3u32 {
                let h = 3 * t + k;
                let g = table.twin(h);
                if g == NONE {
                    continue;
                }
                // Same origin on both sides = same direction = one of them must be reversed.
                let same = table.origin(h) == table.origin(g);
                let want = flip[t as usize] ^ u32::from(same);
                let u = (g / 3) as usize;
                if flip[u] == NONE {
                    flip[u] = want;
                    stack.push(u as u32);
                } else if flip[u] != want {
                    return Err((table.origin(h), table.dest(h)));
                }
            }
        }
        let ones = members.iter().filter(|&&t| flip[t as usize] == 1).count();
        let invert = 2 * ones > members.len();
        for &t in &members {
            if (flip[t as usize] == 1) != invert {
                reverse_in_place(table, t);
                reversed += 1;
            }
        }
    }
    Ok(reversed)
}

/// Reverses triangle `t` = `(a, b, c)` into `(a, c, b)`, keeping the twin links right: its new
/// edges 0 (`a→c`) and 2 (`b→a`) are its old edges 2 and 0; edge 1 stays in place.
fn reverse_in_place(table: &mut Table, t: u32) {
    let [a, b, c] = table.tris[t as usize];
    table.tris[t as usize] = [a, c, b];
    let (x0, x2) = (table.twin(3 * t), table.twin(3 * t + 2));
    table.link(3 * t, x2);
    table.link(3 * t + 2, x0);
    table.touch(t);
}

/// Signed volume of a shell (relative to `o`, for conditioning).
fn shell_volume(shell: &Shell, tris: &[[u32; 3]], positions: &[Vec3], o: DVec3) -> f64 {
    shell
        .triangles
        .iter()
        .map(|&t| {
            let [a, b, c] = tris[t as usize].map(|v| positions[v as usize].as_dvec3() - o);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Which shells to reverse: at an even depth, those with negative volume; at an odd depth,
/// those whose immediate container is reversed (shells are decided in order of depth, so the
/// container's verdict is known). A zero volume is left alone.
fn reversals(nests: &[solidtex_mesh::nesting::Nesting], volumes: &[f64]) -> Vec<bool> {
    let mut order: Vec<usize> = (0..nests.len()).collect();
    order.sort_by_key(|&i| nests[i].depth);
    let mut reverse = vec![false; nests.len()];
    for i in order {
        reverse[i] = volumes[i] != 0.0
            && if nests[i].depth.is_multiple_of(2) {
                volumes[i] < 0.0
            } else {
                nests[i].parent.is_some_and(|p| reverse[p])
            };
    }
    reverse
}

/// A shell that faced outwards like a solid of its own but lies inside another shell and was
/// reversed with it into a cavity (its container was inside out): said, since an STL cannot
/// tell a cavity of an inside-out part from a solid body inside an inside-out one.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MadeCavity {
    /// Its volume before the reversal (mm³, positive).
    pub volume: f64,
    /// A point of it (its first triangle's first corner).
    pub at: Vec3,
}

/// Reverses whole shells so that each faces the way its nesting asks (module doc). Returns the
/// number of shells reversed and those of them that were solids made cavities.
pub(crate) fn make_outward(
    shells: &[Shell],
    tris: &mut [[u32; 3]],
    positions: &[Vec3],
) -> (usize, Vec<MadeCavity>) {
    let o = shells
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.min), hi.max(s.max))
        });
    let o = (o.0 + o.1) * 0.5;
    let probes: Vec<ShellProbe> = shells
        .iter()
        .map(|s| ShellProbe {
            min: s.min,
            max: s.max,
            probe: positions[tris[s.triangles[0] as usize][0] as usize].as_dvec3(),
        })
        .collect();
    let shared: &[[u32; 3]] = tris;
    let corners = |t: &u32| shared[*t as usize].map(|v| positions[v as usize].as_dvec3());
    let nests = nesting(&probes, |j, p| {
        winding_number(p, shells[j].triangles.iter().map(corners))
    });
    let volumes: Vec<f64> = shells
        .iter()
        .map(|s| shell_volume(s, tris, positions, o))
        .collect();
    let reverse = reversals(&nests, &volumes);
    let (mut reversed, mut cavities) = (0, Vec::new());
    for ((s, &v), _) in shells
        .iter()
        .zip(&volumes)
        .zip(&reverse)
        .filter(|(_, r)| **r)
    {
        if v > 0.0 {
            let at = positions[tris[s.triangles[0] as usize][0] as usize];
            cavities.push(MadeCavity { volume: v, at });
        }
        for &t in &s.triangles {
            let [a, b, c] = tris[t as usize];
            tris[t as usize] = [a, c, b];
        }
        reversed += 1;
    }
    (reversed, cavities)
}
