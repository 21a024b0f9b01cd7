//! Pass 1b of the print-ready guard: the inward rays of pass 1 cast again on the *displaced*
//! surface. [`thicken_walls`] lowers the weights smoothly where a wall still came out thinner
//! than `min_wall`; [`thinnest_wall`] measures the output's thinnest wall along the same rays
//! (the report's `min_wall_after`). Both decide the other side of a wall with one rule,
//! [`other_side_hit`].

use std::borrow::Cow;

use rayon::prelude::*;
use solidtex_mesh::{Aabb, Mesh, TriangleBvh, Vec3};

use crate::guard::{MAX_EXTRA_ZERO_ROUNDS, ROUND_FACTOR, ZERO_ROUNDS, lower_around};
use crate::guard_runs::Run;
use crate::stage::{Field, displaced_position};

/// Hits a re-cast wall ray ([`other_side_hit`]) skips (its own side, entries) before it gives
/// up.
const MAX_SKIPPED_HITS: usize = 16;
/// Smallest `−n_hit · n_own` between the undisplaced normal of the face a re-cast wall ray
/// leaves through and the undisplaced normal of one face around the ray's vertex (or the ray's
/// direction `n`) for the hit to be the other side of a wall: the two faces meet at less than
/// ≈ 84° (a plate, a wedge, a bore's far side). The own side's relief, and the neighbouring face
/// of a box edge, meet the vertex's faces at 90° or more (cosine ≥ 0).
pub(crate) const MIN_OPPOSITION: f32 = 0.1;
/// Slack of the wall re-check, relative to `min_wall`: a wall counts as thin below
/// `min(min_wall, input wall) − WALL_SLACK · min_wall`.
const WALL_SLACK: f32 = 0.01;
/// Cells per axis of the grid that selects the triangles near the re-cast wall rays, at most.
const GRID_CELLS: u32 = 128;

/// An inward ray of pass 1: the vertex, the distance `t` (mm) to the first triangle on the
/// undisplaced mesh (infinite when none within reach), and whether pass 1 capped the vertex.
pub(crate) struct WallRay {
    pub vertex: u32,
    pub t: f32,
    pub capped: bool,
}

/// The settings of the wall re-check ([`thicken_walls`]).
pub(crate) struct WallCheck {
    pub min_wall: f32,
    /// How far the measure for `min_wall_after` looks (`min_wall + max|f|`, mm).
    pub report_reach: f32,
    pub falloff: f32,
    pub max_rounds: u32,
    pub mean_edge: f32,
}

/// The undisplaced unit normals of the faces around each wall ray's vertex (its 1-ring), by
/// ray: ray `i`'s are `normals[start[i]..start[i + 1]]`.
pub(crate) struct Rings {
    start: Vec<u32>,
    normals: Vec<Vec3>,
}

impl Rings {
    fn of(&self, ray: usize) -> &[Vec3] {
        &self.normals[self.start[ray] as usize..self.start[ray + 1] as usize]
    }
}

/// The undisplaced unit normal of triangle `t` (zero when degenerate).
fn face_normal(mesh: &Mesh, t: [u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|u| mesh.positions[u as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// Cells per axis of the grid of the rays' vertices that [`rings`] tests the runs' boxes on, at
/// most.
const RING_GRID_CELLS: u32 = 64;

/// The 1-rings of the `walls` rays' vertices (one pass over the triangles). With `runs` (the
/// certificate's, on a mesh whose positions are all finite), only the triangles of the runs
/// whose box meets a cell of a coarse grid holding one of those vertices are looked at: a
/// triangle at a vertex has it among its corners, so inside its run's box, and the cell
/// coordinates are monotone, so that vertex's cell is in the range of the box's. The same
/// triangles, in the same (ascending) order.
pub(crate) fn rings(mesh: &Mesh, walls: &[WallRay], runs: Option<&[Run]>) -> Rings {
    if walls.is_empty() {
        return Rings {
            start: vec![0],
            normals: Vec::new(),
        };
    }
    debug_assert!(walls.windows(2).all(|w| w[0].vertex < w[1].vertex));
    let mut is_ray = vec![false; mesh.positions.len()];
    for w in walls {
        is_ray[w.vertex as usize] = true;
    }
    let touches = |t: &u32| {
        mesh.triangles[*t as usize]
            .iter()
            .any(|&u| is_ray[u as usize])
    };
    let touching: Vec<u32> = match runs.filter(|r| covers(mesh, r)) {
        Some(runs) => {
            let grid = VertexGrid::new(mesh, walls);
            runs.par_iter()
                .with_min_len(256)
                .flat_map_iter(|r| {
                    // An empty range for a run far from every ray's vertex: not read.
                    let ts = if grid.meets(r.lo, r.hi) {
                        r.start..r.end
                    } else {
                        r.end..r.end
                    };
                    ts.filter(touches)
                })
                .collect()
        }
        None => (0..mesh.triangles.len() as u32)
            .into_par_iter()
            .with_min_len(4096)
            .filter(touches)
            .collect(),
    };
    // `walls` is by ascending vertex (pass 1's order).
    let ray_of = |u: u32| walls.binary_search_by_key(&u, |w| w.vertex).ok();
    let mut pairs: Vec<(u32, Vec3)> = touching
        .par_iter()
        .flat_map_iter(|&t| {
            let tri = mesh.triangles[t as usize];
            let n = face_normal(mesh, tri);
            tri.into_iter()
                .filter_map(move |u| ray_of(u).map(|i| (i as u32, n)))
        })
        .collect();
    // Only `any` over a ring is asked, so the order of a ring's normals does not matter.
    pairs.par_sort_unstable_by_key(|p| p.0);
    let mut start = vec![0u32; walls.len() + 1];
    for p in &pairs {
        start[p.0 as usize + 1] += 1;
    }
    for i in 0..walls.len() {
        start[i + 1] += start[i];
    }
    Rings {
        start,
        normals: pairs.into_iter().map(|p| p.1).collect(),
    }
}

/// Which cells of a grid over the box of the `walls` rays' (undisplaced) vertices hold one
/// ([`rings`]); at most [`RING_GRID_CELLS`] per axis.
struct VertexGrid {
    lo: Vec3,
    hi: Vec3,
    inv: f32,
    dims: glam::UVec3,
    occupied: Vec<bool>,
}

impl VertexGrid {
    fn new(mesh: &Mesh, walls: &[WallRay]) -> VertexGrid {
        let at = |w: &WallRay| mesh.positions[w.vertex as usize];
        let first = at(&walls[0]);
        let (lo, hi) = walls
            .iter()
            .fold((first, first), |(l, h), w| (l.min(at(w)), h.max(at(w))));
        let inv = 1.0 / ((hi - lo).max_element() / RING_GRID_CELLS as f32).max(1e-6);
        let dims = ((hi - lo) * inv)
            .as_uvec3()
            .min(glam::UVec3::splat(RING_GRID_CELLS))
            + 1;
        let mut grid = VertexGrid {
            lo,
            hi,
            inv,
            dims,
            occupied: vec![false; dims.element_product() as usize],
        };
        for w in walls {
            let i = grid.index(grid.coord(at(w)));
            grid.occupied[i] = true;
        }
        grid
    }

    /// Cell coordinates of `p`, clamped to the grid (monotone in each coordinate: truncation of
    /// `max(q, 0)` is `floor` there).
    fn coord(&self, p: Vec3) -> glam::UVec3 {
        let q = (p - self.lo) * self.inv;
        let c = |x: f32, n: u32| (x.max(0.0) as u32).min(n - 1);
        glam::UVec3::new(
            c(q.x, self.dims.x),
            c(q.y, self.dims.y),
            c(q.z, self.dims.z),
        )
    }

    fn index(&self, c: glam::UVec3) -> usize {
        ((c.z * self.dims.y + c.y) * self.dims.x + c.x) as usize
    }

    /// Whether the box `lo..hi` meets an occupied cell (`false` when it misses the vertices'
    /// box).
    fn meets(&self, lo: Vec3, hi: Vec3) -> bool {
        if !(lo.cmple(self.hi).all() && self.lo.cmple(hi).all()) {
            return false;
        }
        let (a, b) = (self.coord(lo), self.coord(hi));
        (a.z..=b.z).any(|z| {
            (a.y..=b.y)
                .any(|y| (a.x..=b.x).any(|x| self.occupied[self.index(glam::UVec3::new(x, y, z))]))
        })
    }
}

/// Whether `runs` are consecutive stretches of triangles covering every triangle of `mesh` once
/// (the certificate's always are).
fn covers(mesh: &Mesh, runs: &[Run]) -> bool {
    let n = mesh.triangles.len() as u32;
    let consecutive = runs
        .windows(2)
        .all(|w| w[0].end == w[1].start && w[0].start < w[0].end);
    consecutive
        && runs.first().map_or(n == 0, |r| r.start == 0)
        && runs.last().is_none_or(|r| r.end == n && r.start < r.end)
}

/// The wall ray of vertex `v` cast again from its displaced position in `out`, in the same
/// direction `−n`, up to `t_max`: the first hit on the other side of the wall. A hit counts when
/// the ray leaves the *displaced* solid there (the displaced triangle faces along the ray) and
/// the hit triangle's *undisplaced* face opposes one of the faces around `v` (`ring`) or the
/// direction `n` itself (session 10's rule, which pass 1's caps agree with), by more than
/// [`MIN_OPPOSITION`]; the vertex's own 1-ring is skipped. Deciding the exit on the
/// displaced triangle sees a far side that the ray meets only because it moved, at a grazing
/// angle of its undisplaced face (a steep wedge: the far face moves 1/cos of the angle farther
/// along this ray); deciding the side by the undisplaced faces keeps the own side's relief (a
/// cell rim the ray runs into, whatever its displaced shape) and the neighbouring faces of a
/// convex edge out: a feature of the texture, not a wall. A ray that keeps hitting its own side
/// is dropped (`None`).
#[allow(clippy::too_many_arguments)]
fn other_side_hit(
    mesh: &Mesh,
    out: &Mesh,
    bvh: &TriangleBvh,
    field: &Field,
    v: u32,
    ring: &[Vec3],
    eps: f32,
    t_max: f32,
) -> Option<(f32, u32)> {
    let dir = -field.directions[v as usize];
    let origin = out.positions[v as usize];
    let mut t_min = eps;
    for _ in 0..MAX_SKIPPED_HITS {
        let hit = bvh.ray_cast(origin, dir, t_min, t_max)?;
        let tri = mesh.triangles[hit.triangle as usize];
        if !tri.contains(&v) && face_normal(out, tri).dot(dir) > 0.0 {
            let n = face_normal(mesh, tri);
            if n.dot(dir) > MIN_OPPOSITION || ring.iter().any(|f| f.dot(n) < -MIN_OPPOSITION) {
                return Some((hit.t, hit.triangle));
            }
        }
        t_min = hit.t;
    }
    None
}

/// `mesh` displaced by `field`'s current weights, and the largest displacement (mm).
fn displaced(mesh: &Mesh, field: &Field) -> (Mesh, f32) {
    let positions: Vec<Vec3> = (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| displaced_position(mesh, field, v).0)
        .collect();
    let largest = positions
        .par_iter()
        .zip(&mesh.positions)
        .map(|(q, p)| q.distance(*p))
        .reduce(|| 0.0, f32::max);
    (Mesh::new(positions, mesh.triangles.clone()), largest)
}

/// A BVH over the triangles of `out` whose boxes meet the cells of a coarse grid that the segment
/// of one of the `walls` rays (from the displaced vertex along `−n`, `len` long) meets, and
/// whose undisplaced face could oppose a face around one of those rays' vertices (or its
/// direction): a superset of
/// the triangles [`other_side_hit`] can accept. The grid spans the segments' union box, at most
/// [`GRID_CELLS`] cells per axis and no finer than the longest segment box, so marking the
/// segments and testing each triangle's box are a few lookups. Each cell holds the signs of the
/// ring normals' components of its rays ([`sign_mask`]); `n_hit · n_own < −MIN_OPPOSITION` needs
/// one component product below `−MIN_OPPOSITION / 3`, hence opposite signs on some axis, both
/// of size above that, so a triangle without such a sign in any of its cells is left out
/// (a convex box's edges and corners: nothing, and the re-check casts on an empty tree).
///
/// With `runs` (the certificate's, `guard_runs`: consecutive stretches of triangles covering
/// them all, with the boxes of their original corners), a run's triangles are looked at only
/// when its box widened by the largest per-axis displacement (and rounding) passes the same
/// two tests, union box and signs: a displaced triangle's box lies in that widened box, and
/// `cell_of` is monotone, so its cells are among the run's. Same triangles, from a look at
/// every run and at the triangles of the few runs near the rays instead of at every triangle.
fn near_rays_bvh(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    walls: &[WallRay],
    rings: &Rings,
    len: f32,
    runs: Option<&[Run]>,
) -> TriangleBvh {
    let near = near_ray_triangles(mesh, out, field, walls, rings, len, runs);
    TriangleBvh::build_subset(out, &near)
}

/// The triangles of [`near_rays_bvh`], ascending.
fn near_ray_triangles(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    walls: &[WallRay],
    rings: &Rings,
    len: f32,
    runs: Option<&[Run]>,
) -> Vec<u32> {
    let boxes: Vec<Aabb> = walls
        .iter()
        .map(|w| {
            let a = out.positions[w.vertex as usize];
            let b = a - field.directions[w.vertex as usize] * len;
            Aabb {
                min: a.min(b),
                max: a.max(b),
            }
        })
        .collect();
    let union = boxes.iter().fold(Aabb::EMPTY, |u, b| Aabb {
        min: u.min.min(b.min),
        max: u.max.max(b.max),
    });
    let longest = boxes
        .iter()
        .map(|b| (b.max - b.min).max_element())
        .fold(0.0f32, f32::max);
    let cell = longest
        .max((union.max - union.min).max_element() / GRID_CELLS as f32)
        .max(1e-3);
    let dims = ((union.max - union.min) / cell).floor().as_uvec3() + 1;
    // `floor(q)` clamped to the grid, as a truncation of `max(q, 0)` (the same for `q ≥ 0`;
    // negatives and NaN go to 0 either way) without the non-inlined `floorf` calls: this runs
    // twice per triangle of the mesh.
    let cell_of = |p: Vec3| {
        let q = (p - union.min) / cell;
        let c = |x: f32, n: u32| (x.max(0.0) as u32).min(n - 1);
        glam::UVec3::new(c(q.x, dims.x), c(q.y, dims.y), c(q.z, dims.z))
    };
    let index = |c: glam::UVec3| ((c.z * dims.y + c.y) * dims.x + c.x) as usize;
    // Per cell, the signs of its rays' ring normals (0: no ray).
    let mut signs = vec![0u8; (dims.x * dims.y * dims.z) as usize];
    for (i, b) in boxes.iter().enumerate() {
        let own = sign_mask(field.directions[walls[i].vertex as usize]);
        let mask = rings.of(i).iter().fold(own, |m, &n| m | sign_mask(n));
        if mask == 0 {
            continue;
        }
        let (lo, hi) = (cell_of(b.min), cell_of(b.max));
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    signs[index(glam::UVec3::new(x, y, z))] |= mask;
                }
            }
        }
    }
    // The signs of the cells a box meets (0 when it misses the union box).
    let cell_signs = |min: Vec3, max: Vec3| {
        if !(min.cmple(union.max).all() && union.min.cmple(max).all()) {
            return 0;
        }
        let (lo, hi) = (cell_of(min), cell_of(max));
        let mut near = 0u8;
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    near |= signs[index(glam::UVec3::new(x, y, z))];
                }
            }
        }
        near
    };
    let meets = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|u| out.positions[u as usize]);
        let near = cell_signs(a.min(b).min(c), a.max(b).max(c));
        // The opposite signs of this face's normal, if any cell holds them.
        near != 0 && near & opposite(sign_mask(face_normal(mesh, *t))) != 0
    };
    if let Some((runs, e)) = runs.and_then(|r| run_widening(mesh, out, r).map(|e| (r, e))) {
        let e = Vec3::splat(e);
        return runs
            .par_iter()
            .with_min_len(256)
            .flat_map_iter(|r| {
                // An empty range for a run far from the rays: its triangles are not read.
                let near = cell_signs(r.lo - e, r.hi + e) != 0;
                let ts = if near { r.start..r.end } else { r.end..r.end };
                ts.filter(|&t| meets(&out.triangles[t as usize]))
            })
            .collect();
    }
    (0..out.triangles.len() as u32)
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&t| meets(&out.triangles[t as usize]))
        .collect()
}

/// How far to widen the runs' original boxes so that each holds its triangles' boxes on `out`
/// after the `f32` rounding of the widening: the largest per-axis displacement `|q − p|`, by
/// 0.1 % more, plus a few ulps of the largest coordinate. `None` (look at every triangle) when
/// `runs` are not consecutive stretches covering every triangle of `mesh` once, or a corner is
/// not finite (the box tests of a NaN corner do not bound anything).
fn run_widening(mesh: &Mesh, out: &Mesh, runs: &[Run]) -> Option<f32> {
    if out.positions.len() != mesh.positions.len() || !covers(mesh, runs) {
        return None;
    }
    const CHUNK: usize = 1 << 13;
    let (shift, coord, finite) = mesh
        .positions
        .par_chunks(CHUNK)
        .zip(out.positions.par_chunks(CHUNK))
        .map(|(ps, qs)| {
            let (mut shift, mut coord, mut finite) = (0.0f32, 0.0f32, true);
            for (&p, &q) in ps.iter().zip(qs) {
                finite &= p.is_finite() & q.is_finite();
                // (A NaN never replaces the maximum; `finite` rejects it anyway.)
                let d = (q - p).abs().max_element();
                let c = p.abs().max(q.abs()).max_element();
                if d > shift {
                    shift = d;
                }
                if c > coord {
                    coord = c;
                }
            }
            (shift, coord, finite)
        })
        .reduce(
            || (0.0, 0.0, true),
            |a, b| (a.0.max(b.0), a.1.max(b.1), a.2 & b.2),
        );
    if !finite {
        return None;
    }
    // `q − p` and `lo − e` each round by at most half an ulp of a value below `2·coord`.
    let e = shift * 1.001 + 8.0 * f32::EPSILON * coord;
    e.is_finite().then_some(e)
}

/// Bits `2k` (component `k` above `MIN_OPPOSITION / 3`) and `2k + 1` (below its negative) of a
/// unit normal, `k` = x, y, z.
fn sign_mask(n: Vec3) -> u8 {
    let c = MIN_OPPOSITION / 3.0;
    let mut mask = 0;
    for (k, x) in n.to_array().into_iter().enumerate() {
        if x >= c {
            mask |= 1 << (2 * k);
        }
        if x <= -c {
            mask |= 2 << (2 * k);
        }
    }
    mask
}

/// The mask of the opposite signs (`+` and `−` swapped on each axis).
fn opposite(mask: u8) -> u8 {
    ((mask & 0b01_0101) << 1) | ((mask & 0b10_1010) >> 1)
}

/// Pass 1b: re-casts the inward rays of pass 1 on the displaced surface and lowers the weights
/// around every ray whose wall came out thinner than `min_wall` (or than the input's own wall
/// `t` along that ray, if thinner; both less [`WALL_SLACK`]), with the smooth kernel of the
/// intersection rounds, until none is left. Pass 1 budgets each side by its own ray, but the
/// other side of a wedge (a taper, a fin, a chamfered rib) moves along *its* normal, oblique to
/// this ray (1/cos of the angle farther along it), and its own ray may miss this side
/// altogether, so the caps alone can leave a wall far thinner than `min_wall` (the Voron frame:
/// 0.09 mm), even where this ray found no wall within reach on the input. `max_rounds`
/// halvings, then zeroing rounds: each flattens the ray's vertex and the hit triangle, and a hit
/// closer than `t` needs a displaced vertex (the input's first hit is at `t`), so the rounds
/// end; they are capped like the intersection rounds. Returns the vertices lowered here that
/// pass 1 had not capped, and the first measure's thinnest wall. Nothing runs without inward
/// rays; until a thin wall is found, the BVH covers only the triangles near the rays.
/// `moved`: `mesh` displaced by the current weights, when known (the certificate's, when pass
/// 1 capped nothing; read only). `runs`: the certificate's (`guard_runs`),
/// when there is one: the triangles near the rays are then found run by run
/// ([`near_rays_bvh`]), the same ones.
pub(crate) fn thicken_walls(
    mesh: &Mesh,
    field: &mut Field,
    walls: &[WallRay],
    rings: &Rings,
    check: &WallCheck,
    moved: Option<Displaced>,
    runs: Option<&[Run]>,
) -> Thickened {
    let mut result = Thickened {
        lowered: 0,
        changed: false,
        first_thinnest: None,
    };
    if walls.is_empty() {
        return result;
    }
    let eps = 1e-3 * check.mean_edge.max(1e-6);
    // Where the input's wall is thinner than min_wall, the texture may not thin it further; a
    // slack of 1 % of min_wall (far below print resolution) lets the halving rounds settle
    // instead of chasing float-sized remainders.
    let tol = eps.max(WALL_SLACK * check.min_wall);
    // The given displaced mesh is copied only if a round changes it (not where no wall is thin).
    let (mut out, reach) = match moved {
        Some(m) => (Cow::Borrowed(m.mesh), m.largest),
        None => {
            let (m, largest) = displaced(mesh, field);
            (Cow::Owned(m), largest)
        }
    };
    let mut bvh = near_rays_bvh(mesh, &out, field, walls, rings, check.report_reach, runs);
    let mut full = false;
    // Allocated when a round first lowers a weight (most runs have no thin wall).
    let mut lowered: Vec<bool> = Vec::new();
    // Rays to cast (indices into `walls`): all in the first round, then those whose result a
    // round's change can have changed (`affected_rays`): lowering a weight does not always
    // thicken a wall (a far side a signed pattern moved outwards comes back in; a cell rim
    // reshaped by a partial reduction can move into a ray), so not only the thin ones.
    let mut pending: Vec<u32> = (0..walls.len() as u32).collect();
    // Per ray, the triangle of its last other-side hit (`u32::MAX`: none).
    let mut last_hit = vec![u32::MAX; walls.len()];
    for round in 0..check.max_rounds + ZERO_ROUNDS + MAX_EXTRA_ZERO_ROUNDS {
        // Cast as far as the report looks: the first round's thinnest wall is `min_wall_after`
        // when no weight changes afterwards.
        let hits: Vec<(u32, f32, u32)> = pending
            .par_iter()
            .with_min_len(256)
            .filter_map(|&i| {
                let w = &walls[i as usize];
                let ring = rings.of(i as usize);
                let (t, tri) = other_side_hit(
                    mesh,
                    &out,
                    &bvh,
                    field,
                    w.vertex,
                    ring,
                    eps,
                    check.report_reach,
                )?;
                Some((i, t, tri))
            })
            .collect();
        if round == 0 {
            result.first_thinnest = hits
                .iter()
                .map(|&(i, t, _)| (t, walls[i as usize].vertex))
                .reduce(thinner);
        }
        for &i in &pending {
            last_hit[i as usize] = u32::MAX;
        }
        for &(i, _, tri) in &hits {
            last_hit[i as usize] = tri;
        }
        let thin: Vec<(u32, u32)> = hits
            .into_iter()
            .filter(|&(i, t, _)| t < check.min_wall.min(walls[i as usize].t) - tol)
            .map(|(i, _, tri)| (i, tri))
            .collect();
        if thin.is_empty() {
            break;
        }
        result.changed = true;
        if lowered.is_empty() {
            lowered = vec![false; mesh.positions.len()];
        }
        // The kernel's neighbourhoods and the later re-casts need the whole displaced mesh.
        if !full {
            bvh = TriangleBvh::build_morton(&out);
            full = true;
        }
        let seeds: Vec<u32> = thin
            .iter()
            .flat_map(|&(i, t)| {
                std::iter::once(walls[i as usize].vertex).chain(mesh.triangles[t as usize])
            })
            .collect();
        let strength = if round < check.max_rounds {
            ROUND_FACTOR
        } else {
            1.0
        };
        let changed = lower_around(mesh, &bvh, field, seeds, check.falloff, reach, strength);
        let positions = &mut out.to_mut().positions;
        for &u in &changed {
            positions[u as usize] = displaced_position(mesh, field, u as usize).0;
            lowered[u as usize] = true;
        }
        bvh.refit(&out);
        let mut next = affected_rays(mesh, &out, field, walls, &last_hit, &changed, check, eps);
        next.extend(thin.iter().map(|&(i, _)| i));
        next.par_sort_unstable();
        next.dedup();
        pending = next;
    }
    // Nothing lowered without a change: no count over every vertex then.
    if result.changed {
        for w in walls.iter().filter(|w| w.capped) {
            lowered[w.vertex as usize] = false;
        }
        result.lowered = lowered.iter().filter(|&&l| l).count();
    }
    result
}

/// The rays (indices into `walls`) whose re-cast can differ after the weights of `changed`
/// moved (`out` holds the new positions): the ray's own vertex moved, its last hit
/// (`last_hit`) is on a triangle that moved, or its segment up to `report_reach` meets a moved
/// triangle where it is now. Any other ray meets exactly the triangles it met before, from the
/// same origin, so its hit is unchanged.
#[allow(clippy::too_many_arguments)]
fn affected_rays(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    walls: &[WallRay],
    last_hit: &[u32],
    changed: &[u32],
    check: &WallCheck,
    eps: f32,
) -> Vec<u32> {
    if changed.is_empty() {
        return Vec::new();
    }
    let mut moved = vec![false; mesh.positions.len()];
    for &u in changed {
        moved[u as usize] = true;
    }
    let moved_triangle = |t: u32| {
        mesh.triangles[t as usize]
            .iter()
            .any(|&u| moved[u as usize])
    };
    let triangles: Vec<u32> = (0..mesh.triangles.len() as u32)
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&t| moved_triangle(t))
        .collect();
    let bvh = TriangleBvh::build_subset(out, &triangles);
    (0..walls.len() as u32)
        .into_par_iter()
        .with_min_len(256)
        .filter(|&i| {
            let v = walls[i as usize].vertex as usize;
            let hit = last_hit[i as usize];
            moved[v]
                || (hit != u32::MAX && moved_triangle(hit))
                || bvh
                    .ray_cast(
                        out.positions[v],
                        -field.directions[v],
                        eps,
                        check.report_reach,
                    )
                    .is_some()
        })
        .collect()
}

/// `mesh` displaced by the current weights, as the certificate computed it.
pub(crate) struct Displaced<'a> {
    pub mesh: &'a Mesh,
    /// Its largest vertex displacement `max |q − p|` (mm).
    pub largest: f32,
}

/// What [`thicken_walls`] did.
pub(crate) struct Thickened {
    /// Vertices it lowered that pass 1 had not capped.
    pub lowered: usize,
    /// Whether it changed any weight.
    pub changed: bool,
    /// The thinnest wall its first measure found, up to `report_reach` (before any change):
    /// its thickness (mm) and the vertex whose ray found it.
    pub first_thinnest: Option<(f32, u32)>,
}

/// The thinner of two (thickness, vertex) walls; of equal ones the lower vertex, so the place
/// reported does not depend on the thread count.
fn thinner(a: (f32, u32), b: (f32, u32)) -> (f32, u32) {
    if (b.0, b.1) < (a.0, a.1) { b } else { a }
}

/// The thinnest wall of the output `out` (the displacement by `field`'s final weights) along the
/// inward rays of pass 1, each cast again from the displaced vertex on the displaced triangles
/// of the wall's other side ([`other_side_hit`]), up to `reach`: its thickness (mm) and the
/// vertex whose ray found it; `None` when none is that close.
pub(crate) fn thinnest_wall(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    walls: &[WallRay],
    rings: &Rings,
    reach: f32,
    mean_edge: f32,
) -> Option<(f32, u32)> {
    if walls.is_empty() {
        return None;
    }
    let eps = 1e-3 * mean_edge.max(1e-6);
    let bvh = near_rays_bvh(mesh, out, field, walls, rings, reach, None);
    walls
        .par_iter()
        .enumerate()
        .with_min_len(256)
        .filter_map(|(i, w)| {
            other_side_hit(mesh, out, &bvh, field, w.vertex, rings.of(i), eps, reach)
                .map(|h| (h.0, w.vertex))
        })
        .reduce_with(thinner)
}

#[cfg(test)]
mod tests;
