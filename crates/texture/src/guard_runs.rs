//! The certificate's neighbourhood part on *runs* of triangles instead of a per-triangle cell
//! grid (session 9, docs/textures.md "The flat-patch certificate").
//!
//! A run is a maximal stretch of at most [`RUN_LEN`] consecutive triangles with one patch key
//! and a box at most `R/2` wide, with the exact box of their corners. Meshes whose triangle
//! order follows the surface (grids, remeshed output) give small runs, and most of them lie in
//! the middle of a flat patch: then
//! every run within reach has the same key, which a coarse grid of the runs (cells of `R/2`)
//! shows for the whole run at once, and none of its triangles is read again. Only the runs near
//! another key (the bands along sharp edges, non-flat triangles) are looked at triangle by
//! triangle, against the short list of their *foreign* runs (another key, or none) within
//! reach, with the exact box distances:
//! - a triangle is **flagged** (its pairs are tested) when a foreign run's box is within `2D` of
//!   its box on every axis: otherwise every triangle within `2D` has its own key, which is what
//!   the flat-patch argument needs (see `guard_cert`); a flagged triangle is cleared again
//!   when the crease rule (`guard_crease`) proves it meets nothing (a whole run at once when
//!   it can);
//! - a vertex's ray may be **skipped** when it is a corner of a keyed triangle `T` and every
//!   foreign run's box either misses the ray's (padded) segment box or lies *behind* the
//!   vertex on an axis the ray leaves at a slope of at least ½ ([`behind`], session 16: on a
//!   convex edge the other face, for the outward rays and the crease's own vertices): every
//!   other triangle the ray could hit then has `T`'s key, lies in `T`'s plane through the
//!   vertex, which the ray crosses at `t = 0` (no hit). A vertex is cast as soon as one of its
//!   triangles cannot skip it (conservative: casting is always exact);
//! - a skipped *inward* ray is still **re-checked** on the displaced surface (pass 1b,
//!   `guard_wall`) when a foreign run's box comes within `D` of its segment box and pass 1b's
//!   exit rule could accept a hit on that run ([`may_count`], session 16: decided exactly from
//!   the undisplaced normals when that run, the vertex's faces and its own run are all in axis
//!   planes; the other face of a convex edge never passes it): a displaced triangle lies within
//!   `D` of its original, so only those can meet the re-cast segment (which lies on the pass-1
//!   one). Same-key triangles cannot be the wall's other side there: they share the
//!   orientation of the vertex's own triangles, towards which its direction points (the keys
//!   require both, `guard_cert`), so the re-check's exit rule rejects them (unless a face of
//!   the opposite orientation is around the vertex; that face's run is within `D` and passes
//!   [`may_count`], so the ray is re-checked).
//!
//! Nothing here needs a premise on the mesh beyond the keys' own (`guard_cert`); a shuffled
//! triangle order only makes the runs short and the boxes large (more work, same answer).

use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress, Vec3};

use crate::guard::Rays;
use crate::guard_cert::{Grid, NO_KEY, axis_key_normal, dilate};
use crate::guard_crease::{Crease, Plane, RunTable};
use crate::guard_wall::MIN_OPPOSITION;
use crate::stage::Field;

/// Most triangles per run: longer runs mean fewer boxes but coarser ones (a run near an edge is
/// looked at triangle by triangle as a whole).
pub(crate) const RUN_LEN: usize = 32;
/// Run-grid cells per reach `R`: finer cells leave fewer runs near another key to be looked
/// at triangle by triangle, at more cells to dilate.
const CELLS_PER_REACH: f32 = 2.0;
/// Run-grid state: no run in the cell.
const EMPTY: u64 = u64::MAX - 2;
/// Run-grid state: runs of several keys, or of none. (`NO_KEY` itself.)
const MIXED: u64 = NO_KEY;

/// A run of consecutive triangles `start..end` sharing `key`, and their box.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Run {
    pub lo: Vec3,
    pub hi: Vec3,
    pub key: u64,
    pub start: u32,
    pub end: u32,
}

/// The runs of `keys` (per triangle) on `mesh`, in triangle order, each at most `max_extent`
/// wide (consecutive triangles need not be neighbours: a grid's next row starts at the far side).
pub(crate) fn runs(mesh: &Mesh, keys: &[u64], max_extent: f32) -> Vec<Run> {
    const CHUNK: usize = 4096;
    let per_chunk: Vec<Vec<Run>> = mesh
        .triangles
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, tris)| {
            let mut out = Vec::with_capacity(tris.len() / RUN_LEN + 8);
            let base = c * CHUNK;
            let mut cur: Option<Run> = None;
            for (i, tri) in tris.iter().enumerate() {
                let t = (base + i) as u32;
                let [a, b, d] = tri.map(|v| mesh.positions[v as usize]);
                let (lo, hi) = (a.min(b).min(d), a.max(b).max(d));
                let key = keys[t as usize];
                match &mut cur {
                    Some(r)
                        if r.key == key
                            && (t - r.start) < RUN_LEN as u32
                            && (r.hi.max(hi) - r.lo.min(lo)).max_element() <= max_extent =>
                    {
                        r.lo = r.lo.min(lo);
                        r.hi = r.hi.max(hi);
                        r.end = t + 1;
                    }
                    _ => {
                        out.extend(cur.take());
                        cur = Some(Run {
                            lo,
                            hi,
                            key,
                            start: t,
                            end: t + 1,
                        });
                    }
                }
            }
            out.extend(cur);
            out
        })
        .collect();
    per_chunk.concat()
}

/// A run as registered in one cell of `classify`'s run grid: its box and key, its index, and
/// per axis (bit `a`) whether the cell is the first of the run's range on that axis.
#[derive(Clone, Copy, Default)]
struct Entry {
    lo: Vec3,
    hi: Vec3,
    key: u64,
    run: u32,
    first: u8,
}

/// What [`classify`] leaves for the exact queries.
pub(crate) struct Classes {
    /// Triangles whose pairs must be tested, ascending.
    pub flagged: Vec<u32>,
    /// Per vertex: cast its ray (empty without `rays`).
    pub ray_needed: Vec<bool>,
    /// The vertices whose inward ray is certified empty on the input but must be re-cast on
    /// the displaced surface (pass 1b), ascending, none with `ray_needed`.
    pub recheck: Vec<u32>,
    /// Vertices with `ray_needed` whose inward ray pass 1b need not cast again: its exit rule
    /// can accept no hit within its reach ([`may_count`]), ascending.
    pub quiet: Vec<u32>,
    /// Triangles the cast rays can reach, ascending.
    pub support: Vec<u32>,
}

/// Whether boxes `a` and `b` are within `r` of each other on every axis (`false`: more than `r`
/// apart on some axis). No slack of its own: the callers widen `r` or the boxes for rounding.
#[inline]
fn within(a: (Vec3, Vec3), b: (Vec3, Vec3), r: f32) -> bool {
    let e = Vec3::splat(r);
    (b.0.cmple(a.1 + e) & a.0.cmple(b.1 + e)).all()
}

/// Whether the crease rule (`RunTable::clears`, `clears_run`) must fail for a triangle of the
/// plane `own` (`None`: the rule does not apply to it: no table, or not an axis-plane key)
/// whose foreign runs within reach include the runs [`Hopeless::add`]ed so far. The rule needs
/// one common axis plane of all of them, other than `own`: it fails as soon as one keyed run's
/// plane is `own`, is none, or differs from another's (unkeyed runs decide nothing here, their
/// plane is found from their corners). Only a sufficient test: `false` decides nothing.
struct Hopeless {
    own: Option<Plane>,
    seen: Option<Plane>,
}

impl Hopeless {
    fn new(own: Option<Plane>) -> Hopeless {
        Hopeless { own, seen: None }
    }

    /// Adds a foreign run of `key`; `true`: the rule fails with it among the runs.
    #[inline]
    fn add(&mut self, key: u64) -> bool {
        let Some(own) = self.own else {
            return true;
        };
        if key == NO_KEY {
            return false;
        }
        match Crease::key_plane(key) {
            Some(p) if p != own => match self.seen {
                Some(q) => q != p,
                None => {
                    self.seen = Some(p);
                    false
                }
            },
            _ => true,
        }
    }
}

/// Flags triangles and rays from the runs (module docs). `crease`: clear flagged triangles by
/// the crease rule (`guard_crease`) where it applies. `pair_reach` is `2D`, `reach` the
/// longest ray (the larger of the two sets the run grid's cells).
#[allow(clippy::too_many_arguments)]
pub(crate) fn classify(
    mesh: &Mesh,
    field: &Field,
    runs: &[Run],
    pair_reach: f32,
    reach: f32,
    rays: Option<&Rays>,
    crease: Option<&Crease>,
    progress: &dyn Progress,
) -> Classes {
    // The re-check of a skipped inward ray looks `D` (half the pair reach) beyond its segment:
    // the ray window covers that too (cells of that size: the window stays two cells wide).
    let reach = reach.max(pair_reach);
    let recheck_d = 0.5 * pair_reach * 1.001;
    let reach = if rays.is_some() {
        reach + recheck_d
    } else {
        reach
    };
    let grid = Grid::new(mesh, reach, CELLS_PER_REACH);
    let pad = grid.pad;
    let recheck_pad = recheck_d + 2.0 * pad;
    let k = grid.radius(reach);
    let range = |lo: Vec3, hi: Vec3| {
        let p = Vec3::splat(pad);
        (grid.coord(lo - p), grid.coord(hi + p))
    };
    // The runs registered in each cell (those whose padded box meets it), ascending, by a
    // counting sort; and each cell's state (EMPTY, the one key of its runs, or MIXED).
    let ranges: Vec<([usize; 3], [usize; 3])> = runs
        .par_iter()
        .with_min_len(1024)
        .map(|r| range(r.lo, r.hi))
        .collect();
    let cells_of = |(lo, hi): ([usize; 3], [usize; 3])| {
        let grid = &grid;
        (lo[2]..=hi[2]).flat_map(move |z| {
            (lo[1]..=hi[1]).flat_map(move |y| (lo[0]..=hi[0]).map(move |x| grid.index([x, y, z])))
        })
    };
    let mut starts = vec![0u32; grid.cells() + 1];
    let mut state = vec![EMPTY; grid.cells()];
    for (r, &rg) in runs.iter().zip(&ranges) {
        for c in cells_of(rg) {
            starts[c + 1] += 1;
            state[c] = match state[c] {
                EMPTY => r.key,
                s if s == r.key => s,
                _ => MIXED,
            };
        }
    }
    for c in 0..grid.cells() {
        starts[c + 1] += starts[c];
    }
    // Each entry holds what the queries test (not an index into `runs`): on narrow gaps
    // every cell holds many runs of other keys, and the scans below dominate the certificate.
    let mut fill = starts.clone();
    let mut entries = vec![Entry::default(); starts[grid.cells()] as usize];
    for (i, (r, &rg)) in runs.iter().zip(&ranges).enumerate() {
        for z in rg.0[2]..=rg.1[2] {
            for y in rg.0[1]..=rg.1[1] {
                for x in rg.0[0]..=rg.1[0] {
                    let c = grid.index([x, y, z]);
                    let first = [x, y, z].into_iter().zip(rg.0);
                    entries[fill[c] as usize] = Entry {
                        lo: r.lo,
                        hi: r.hi,
                        key: r.key,
                        run: i as u32,
                        first: first
                            .enumerate()
                            .map(|(a, (x, l))| ((x == l) as u8) << a)
                            .sum(),
                    };
                    fill[c] += 1;
                }
            }
        }
    }
    drop(fill);
    let cell_runs = |c: usize| &entries[starts[c] as usize..starts[c + 1] as usize];
    let combine = |a: u64, b: u64| match (a, b) {
        (EMPTY, x) | (x, EMPTY) => x,
        (a, b) if a == b => a,
        _ => MIXED,
    };
    progress.phase("guard: certificate: run window", None);
    let pair_r = pair_reach * 1.001 + 2.0 * pad;
    // Per cell, the combined state of the cells within the pair reach and within the ray reach
    // (`kp ≤ k`; windows compose): a run whose cells all see only its own key there has no
    // foreign run within that reach.
    let kp = grid.radius(pair_r).min(k);
    let pair_window = dilate(&grid, state.clone(), kp, EMPTY, combine);
    let window = dilate(&grid, pair_window.clone(), k - kp, EMPTY, combine);
    progress.phase("guard: certificate: near runs", None);
    // Per uncertified run: its flagged triangles, the vertices it cannot clear, and the box of
    // those vertices' segments.
    let open: Vec<(u32, bool)> = runs
        .par_iter()
        .enumerate()
        .with_min_len(64)
        .filter_map(|(i, r)| {
            let (lo, hi) = ranges[i];
            let (mut pure, mut pair_pure) = (r.key != NO_KEY, r.key != NO_KEY);
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let c = grid.index([x, y, z]);
                        pure &= window[c] == r.key;
                        pair_pure &= pair_window[c] == r.key;
                    }
                }
            }
            (!pure).then_some((i as u32, pair_pure))
        })
        .collect();
    // The crease rule's per-run data, for the runs not pure within the pair window: a run
    // foreign to another within the pair reach sees that run's key there (`RunTable::new`).
    let table = crease.map(|c| RunTable::new(c, runs, &open));
    // The runs of `key` foreign to it (another key, or none; `skip_pure`: `key` is not NO_KEY,
    // so that a cell whose runs all have `key`, or an empty one, holds none) whose boxes meet
    // `b`, each once: a run is taken in its *owner* cell only, the per-axis max of the lower
    // cells of the two ranges (`coord` is monotone, so that cell is `coord(max(lo_b, lo_o) −
    // pad)`, and `max(lo_b, lo_o) ≤ min(hi_b, hi_o)` for boxes that meet: it lies in both
    // ranges, and it holds that run, so it is not skipped). Handed to `found`, in cell order.
    let foreign = |b: (Vec3, Vec3), key: u64, skip_pure: bool, found: &mut dyn FnMut(&Entry)| {
        let (lo, hi) = range(b.0, b.1);
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    let c = grid.index([x, y, z]);
                    if skip_pure && (state[c] == key || state[c] == EMPTY) {
                        continue;
                    }
                    // The owner test `max(lo, ol) == (x, y, z)` per axis: this cell is in both
                    // ranges (`ol ≤ x`, `lo ≤ x`), so it holds where either starts here.
                    let here = [x, y, z].into_iter().zip(lo);
                    let need = 7 & !here
                        .enumerate()
                        .map(|(a, (x, l))| ((x == l) as u8) << a)
                        .sum::<u8>();
                    for o in cell_runs(c) {
                        if o.first & need == need
                            && (o.key != key || o.key == NO_KEY)
                            && within(b, (o.lo, o.hi), 0.0)
                        {
                            found(o);
                        }
                    }
                }
            }
        }
    };
    /// One rayon job's output (runs in order) and its scratch buffers.
    #[derive(Default)]
    struct Acc {
        flagged: Vec<u32>,
        needed: Vec<u32>,
        /// Per run with a cast ray: its key and the box of its cast segments.
        reach: Vec<(u64, (Vec3, Vec3))>,
        near: Vec<u32>,
        /// `near`'s boxes and keys, in its order (read per triangle: no gather from `runs`).
        near_boxes: Vec<(Vec3, Vec3, u64)>,
        /// The boxes and [`run_normal`]s of the foreign runs that may stop one of the run's
        /// rays.
        hit: Vec<(Vec3, Vec3, u8)>,
        rel: Vec<u32>,
        corners: Vec<u32>,
        /// Per corner with a ray: its segment box, direction and whether the ray is inward.
        segs: Vec<(u32, (Vec3, Vec3), Vec3, bool)>,
        recheck: Vec<u32>,
        quiet: Vec<u32>,
    }
    let per_job: Vec<Acc> = open
        .par_iter()
        .with_min_len(16)
        .fold(Acc::default, |mut acc, &(i, pair_pure)| {
            let r = &runs[i as usize];
            acc.near.clear();
            acc.near_boxes.clear();
            if !pair_pure && r.key != NO_KEY {
                let e = Vec3::splat(pair_r);
                let (near, boxes) = (&mut acc.near, &mut acc.near_boxes);
                foreign((r.lo - e, r.hi + e), r.key, true, &mut |o| {
                    near.push(o.run);
                    boxes.push((o.lo, o.hi, o.key));
                });
            }
            let (near, near_boxes) = (&acc.near, &acc.near_boxes);
            if r.key == NO_KEY {
                acc.flagged.extend(r.start..r.end);
            } else if !near.is_empty() && !table.as_ref().is_some_and(|c| c.clears_run(i, r, near))
            {
                // A triangle with a foreign run within the pair reach is flagged unless the
                // crease rule clears it against exactly those runs. Where the rule cannot
                // apply (see `Hopeless`), the answer is known before the list is complete:
                // flagged, without reading the rest (narrow gaps make these lists long).
                let own = table.as_ref().and(Crease::key_plane(r.key));
                let (rel, (lo, hi)) = (&mut acc.rel, (r.lo, r.hi));
                // The runs within reach of every triangle of `r` (their boxes lie in `r`'s):
                // when they already make the rule fail, every triangle is flagged.
                let mut whole = Hopeless::new(own);
                if near_boxes.iter().any(|&(olo, ohi, key)| {
                    let e = Vec3::splat(pair_r);
                    (olo.cmple(lo + e) & hi.cmple(ohi + e)).all() && whole.add(key)
                }) {
                    acc.flagged.extend(r.start..r.end);
                } else {
                    for t in r.start..r.end {
                        let [a, b, c] =
                            mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
                        let tb = (a.min(b).min(c), a.max(b).max(c));
                        rel.clear();
                        let mut tri = Hopeless::new(own);
                        let hopeless = near.iter().zip(near_boxes).any(|(&o, &(olo, ohi, key))| {
                            within(tb, (olo, ohi), pair_r) && {
                                rel.push(o);
                                tri.add(key)
                            }
                        });
                        if hopeless
                            || (!rel.is_empty()
                                && !table.as_ref().is_some_and(|c| c.clears(t, r.key, rel)))
                        {
                            acc.flagged.push(t);
                        }
                    }
                }
            }
            if let Some(rays) = rays {
                // The run's corners and their segments; only the foreign runs meeting the hull
                // of those segments can stop one.
                let corners = &mut acc.corners;
                corners.clear();
                corners.extend((r.start..r.end).flat_map(|t| mesh.triangles[t as usize]));
                corners.sort_unstable();
                corners.dedup();
                let segs = &mut acc.segs;
                segs.clear();
                segs.extend(corners.iter().filter_map(|&v| {
                    let (seg, dir, inward) = segment_box(mesh, field, rays, v as usize, pad)?;
                    Some((v, seg, dir, inward))
                }));
                // Inward segments widened by the re-check's `D`.
                let e = Vec3::splat(recheck_pad);
                let hull = segs
                    .iter()
                    .fold(None, |h: Option<(Vec3, Vec3)>, &(_, s, _, inward)| {
                        let s = if inward { (s.0 - e, s.1 + e) } else { s };
                        Some(h.map_or(s, |h| (h.0.min(s.0), h.1.max(s.1))))
                    });
                acc.hit.clear();
                if let Some(h) = hull {
                    // A run without a key casts every ray; its list (every run near its
                    // segments, its own included) only decides which pass 1b may skip.
                    let hit = &mut acc.hit;
                    foreign(h, r.key, r.key != NO_KEY, &mut |o| {
                        hit.push((o.lo, o.hi, run_normal(mesh, &runs[o.run as usize])));
                    });
                }
                let mut reach_box: Option<(Vec3, Vec3)> = None;
                let hit = &acc.hit;
                let own_normal = run_normal(mesh, r);
                for &(v, seg, dir, inward) in segs.iter() {
                    let p = mesh.positions[v as usize];
                    // A run can stop the ray when its box meets the segment's, unless it lies
                    // behind the vertex on an axis the ray leaves steeply ([`behind`]).
                    let stops = |&(lo, hi, _): &(Vec3, Vec3, u8)| {
                        within(seg, (lo, hi), 0.0) && !behind(p, dir, (lo, hi))
                    };
                    // For an inward ray: whether pass 1b's exit rule may accept a hit within its
                    // reach. The normals of the faces around the vertex are the run's own and
                    // those of the runs of `hit` whose box holds it (any other run with a
                    // triangle there meets the segment's box, so it is among `hit`); the runs
                    // within `D` of the segment are those of `hit` and, for a keyed run, runs of
                    // its own key, which the rule rejects (module docs).
                    let counts = || {
                        // Found once the first run within `D` asks for it (most rays have none).
                        let mut ring = None;
                        hit.iter().any(|&(lo, hi, n)| {
                            within(seg, (lo, hi), recheck_pad)
                                && may_count(
                                    n,
                                    dir,
                                    *ring.get_or_insert_with(|| {
                                        hit.iter()
                                            .filter(|&&(lo, hi, _)| within((p, p), (lo, hi), 0.0))
                                            .fold(normal_bit(own_normal), |m, h| {
                                                m | normal_bit(h.2)
                                            })
                                    }),
                                )
                        })
                    };
                    if r.key == NO_KEY || hit.iter().any(stops) {
                        acc.needed.push(v);
                        reach_box = Some(match reach_box {
                            Some((l, h)) => (l.min(seg.0), h.max(seg.1)),
                            None => seg,
                        });
                        if inward && !counts() {
                            acc.quiet.push(v);
                        }
                    } else if inward && counts() {
                        acc.recheck.push(v);
                    }
                }
                acc.reach.extend(reach_box.map(|b| (r.key, b)));
            }
            acc
        })
        .collect();
    // Jobs in run order, runs in triangle order: ascending.
    let flagged: Vec<u32> = per_job
        .iter()
        .flat_map(|o| o.flagged.iter().copied())
        .collect();
    let Some(_) = rays else {
        return Classes {
            flagged,
            ray_needed: Vec::new(),
            recheck: Vec::new(),
            quiet: Vec::new(),
            support: Vec::new(),
        };
    };
    let mut ray_needed = vec![false; mesh.positions.len()];
    for o in &per_job {
        for &v in &o.needed {
            ray_needed[v as usize] = true;
        }
    }
    // A vertex of several runs is cast if one of them cannot skip it.
    let mut recheck: Vec<u32> = per_job
        .iter()
        .flat_map(|o| o.recheck.iter().copied())
        .filter(|&v| !ray_needed[v as usize])
        .collect();
    recheck.par_sort_unstable();
    recheck.dedup();
    // One run's list proves a quiet ray (it holds every run near the segment).
    let mut quiet: Vec<u32> = per_job
        .iter()
        .flat_map(|o| o.quiet.iter().copied())
        .collect();
    quiet.par_sort_unstable();
    quiet.dedup();
    progress.phase("guard: certificate: ray support", None);
    // The rays' BVH: every triangle whose box meets the segment box of an uncertified run's
    // rays (a ray can only hit a triangle whose box meets its segment's).
    // A ray cast from a run of key K starts in K's plane and leaves it at t = 0: the triangles
    // of K cannot give it a hit (t ≥ eps) and stay out of its support.
    let reach_boxes: Vec<(u64, (Vec3, Vec3))> = per_job
        .iter()
        .flat_map(|o| o.reach.iter().copied())
        .collect();
    drop(per_job);
    let mut support: Vec<u32> = reach_boxes
        .par_iter()
        .flat_map_iter(|&(own, seg)| {
            // Runs of another key than `own` (every run when `own` has none), each once.
            let mut near: Vec<u32> = Vec::new();
            foreign(seg, own, false, &mut |o| near.push(o.run));
            let mut tris = Vec::new();
            for s in near {
                let o = &runs[s as usize];
                for t in o.start..o.end {
                    let [a, b, c] = mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
                    if within(seg, (a.min(b).min(c), a.max(b).max(c)), 0.0) {
                        tris.push(t);
                    }
                }
            }
            tris
        })
        .collect();
    support.par_sort_unstable();
    support.dedup();
    Classes {
        flagged,
        ray_needed,
        recheck,
        quiet,
        support,
    }
}

/// The box of vertex `v`'s ray segment (exactly the one pass 1 casts), padded for the rounding
/// of its far end and of the hit test, the ray's direction, and whether the ray is inward (a
/// wall ray); `None` when `v` casts none.
#[inline]
fn segment_box(
    mesh: &Mesh,
    field: &Field,
    rays: &Rays,
    v: usize,
    pad: f32,
) -> Option<((Vec3, Vec3), Vec3, bool)> {
    let ray = rays.ray(field, v)?;
    let p = mesh.positions[v];
    let q = p + ray.dir * ray.t_max;
    let e = Vec3::splat(pad + 1e-4 * ray.t_max.abs());
    Some(((p.min(q) - e, p.max(q) + e), ray.dir, ray.inward()))
}

/// Whether the ray from `p` along the unit `dir` provably hits nothing of a run whose corners
/// lie in the box `o` (pass 1, on the undisplaced mesh): on some axis `b` the ray leaves `p`'s
/// coordinate at a slope of at least ½ (`|dir_b| ≥ ½`) towards the side away from the box,
/// which lies in the closed half-space behind `p` there (`o.hi_b ≤ p_b` for `dir_b > 0`; exact
/// `f32` comparisons). Every point of the ray at `t > 0` is strictly beyond that half-space, by
/// at least `t/2`, so no hit at `t ≥ eps` — the argument of the plane through the vertex
/// (`guard_cert`), which is the case of a box in that plane, extended to a box behind it: on a
/// convex edge the other face lies behind the plane of this one for the outward rays
/// (`b` the face's own axis), and behind the other face's plane through a crease vertex for
/// its rays that leave both faces. Up to the `f32` rounding of the hit test, like that
/// argument: the ray is `eps/2` (a 2000th of the mean edge) away from the box at `t = eps`.
#[inline]
fn behind(p: Vec3, dir: Vec3, o: (Vec3, Vec3)) -> bool {
    let half = Vec3::splat(0.5);
    ((dir.cmpge(half) & o.1.cmple(p)) | (dir.cmple(-half) & o.0.cmpge(p))).any()
}

/// A [`run_normal`] that is not known exactly.
const ANY_NORMAL: u8 = 6;

/// The undisplaced unit normal shared by every triangle of `run`, as a code `2·axis +
/// negative` (`±e_axis`), or [`ANY_NORMAL`]: for an axis-plane key, its normal
/// (`axis_key_normal`); for a run without a key, the axis plane all its corners lie in exactly
/// and the one orientation of all its triangles (the sign of `det`, the normal's axis
/// component, exact in `f64` as in `guard_cert`'s keys), when there are such. (Along a crease
/// of a steep pattern many flat triangles lose their key to the lateral compression of their
/// displacement; their undisplaced normal, all pass 1b's exit rule reads, is still the
/// face's.) A key's triangle has `f32` face normal `±e_axis` (zero off the axis, a few ulps of
/// length), the sign of `det` unless it is degenerate to `f32` rounding, which pass 1b's exit
/// rule already assumes for same-key triangles.
fn run_normal(mesh: &Mesh, run: &Run) -> u8 {
    if let Some(n) = axis_key_normal(run.key) {
        let axis = if n.x != 0.0 {
            0
        } else if n.y != 0.0 {
            1
        } else {
            2
        };
        return 2 * axis as u8 + (n[axis] < 0.0) as u8;
    }
    if run.key != NO_KEY {
        return ANY_NORMAL;
    }
    let tris = &mesh.triangles[run.start as usize..run.end as usize];
    let corner = |t: &[u32; 3], k: usize| mesh.positions[t[k] as usize];
    let p0 = corner(&tris[0], 0);
    let Some(axis) = (0..3).find(|&a| {
        tris.iter()
            .all(|t| (0..3).all(|k| corner(t, k)[a] == p0[a]))
    }) else {
        return ANY_NORMAL;
    };
    let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut sign = 0.0f64;
    for t in tris {
        let [a, b, c] = [0, 1, 2].map(|k| corner(t, k));
        let e = |x: Vec3, i: usize| x[i] as f64 - a[i] as f64;
        let det = e(b, u) * e(c, w) - e(c, u) * e(b, w);
        // Non-zero, finite and of one sign over the run (NaN fails every comparison).
        if !(det.abs() > 0.0 && det.abs() < f64::INFINITY) || det * sign < 0.0 {
            return ANY_NORMAL;
        }
        sign = det;
    }
    2 * axis as u8 + (sign < 0.0) as u8
}

/// The bit of a [`run_normal`] in a set of them (one bit for [`ANY_NORMAL`]).
#[inline]
fn normal_bit(n: u8) -> u8 {
    1 << n
}

/// Whether pass 1b's exit rule (`guard_wall::other_side_hit`) may accept a hit on a displaced
/// triangle of a run of [`run_normal`] `n` for the inward ray along `dir` of a vertex that
/// this ray's run does not stop, whose faces have the normals of the set `ring` (bits of
/// [`normal_bit`]). The rule accepts a hit only if the hit triangle's *undisplaced* normal
/// `n_hit` has `n_hit·dir > MIN_OPPOSITION` or opposes a face around the vertex
/// (`n_hit·n_f < −MIN_OPPOSITION`). With all these normals `±e_axis` (up to a few ulps of
/// length in `f32`) both tests are decided here: the first with 1 % slack for that length,
/// the second exactly (the products are −1, 0 or 1: only the opposite orientation of the
/// same axis opposes). `false` (the ray cannot count this run) needs every normal known; on a
/// convex edge with directions smoothed across it, the other face's normal is at 90° to this
/// face's and at an obtuse angle to the inward ray, which turns away from it.
#[inline]
fn may_count(n: u8, dir: Vec3, ring: u8) -> bool {
    if n == ANY_NORMAL || ring & normal_bit(ANY_NORMAL) != 0 {
        return true;
    }
    let axis = (n / 2) as usize;
    let towards = if n & 1 == 1 { -dir[axis] } else { dir[axis] };
    towards > 0.99 * MIN_OPPOSITION || ring & normal_bit(n ^ 1) != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    /// Box of triangle `t`'s corners.
    fn tri_box(mesh: &Mesh, t: usize) -> (Vec3, Vec3) {
        let [a, b, c] = mesh.corners(t);
        (a.min(b).min(c), a.max(b).max(c))
    }

    /// `may_count` never says "cannot count" where pass 1b's exit rule (`other_side_hit`'s test,
    /// written out here on `f32` unit axis normals) accepts a hit: every axis normal of the hit
    /// run, every set of face normals around the vertex (with or without an unknown one) and
    /// directions spread over the sphere, several exactly at the rule's threshold. Not vacuous:
    /// it also says "cannot count" where the rule rejects.
    #[test]
    fn may_count_covers_the_exit_rule() {
        let axis_normal = |code: u8| {
            let mut n = Vec3::ZERO;
            n[(code / 2) as usize] = if code & 1 == 1 { -1.0 } else { 1.0 };
            n
        };
        let mut dirs: Vec<Vec3> = Vec::new();
        let steps = 24;
        for i in 0..=steps {
            for j in 0..2 * steps {
                let (th, ph) = (
                    std::f32::consts::PI * i as f32 / steps as f32,
                    std::f32::consts::PI * j as f32 / steps as f32,
                );
                dirs.push(Vec3::new(
                    th.sin() * ph.cos(),
                    th.sin() * ph.sin(),
                    th.cos(),
                ));
            }
        }
        for a in 0..3 {
            for s in [-1.0f32, 1.0] {
                for c in [MIN_OPPOSITION, 0.99 * MIN_OPPOSITION, 1.01 * MIN_OPPOSITION] {
                    let mut d = Vec3::splat(0.3);
                    d[a] = s * c;
                    dirs.push(d);
                }
            }
        }
        let (mut rejected, mut silent) = (0, 0);
        for n in 0..ANY_NORMAL {
            for ring in 0u8..(1 << 7) {
                for &dir in &dirs {
                    let nh = axis_normal(n);
                    let faces: Vec<Vec3> = (0..ANY_NORMAL)
                        .filter(|&f| ring & normal_bit(f) != 0)
                        .map(axis_normal)
                        .collect();
                    let unknown = ring & normal_bit(ANY_NORMAL) != 0;
                    let rule = nh.dot(dir) > MIN_OPPOSITION
                        || faces.iter().any(|f| f.dot(nh) < -MIN_OPPOSITION);
                    let got = may_count(n, dir, ring);
                    if rule || unknown {
                        assert!(got, "normal {n}, ring {ring:#b}, dir {dir}");
                    } else {
                        rejected += 1;
                        silent += !got as usize;
                    }
                }
            }
            assert!(may_count(ANY_NORMAL, Vec3::X, 0));
        }
        assert!(silent > rejected / 2, "{silent} of {rejected}");
    }

    /// `run_normal` of runs without a key: the face normal (`f32` cross product) of every
    /// triangle of the run is that axis normal, with its sign; a run across two faces, or with
    /// a triangle turned over, has none.
    #[test]
    fn run_normal_of_unkeyed_runs_is_their_face_normal() {
        let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::new(2.0, 3.0, 4.0), 6);
        let keys = vec![NO_KEY; mesh.triangles.len()];
        let all = runs(&mesh, &keys, 1.0);
        let mut known = 0;
        for r in &all {
            let code = run_normal(&mesh, r);
            let normals: Vec<Vec3> = (r.start..r.end)
                .map(|t| {
                    let [a, b, c] = mesh.corners(t as usize);
                    (b - a).cross(c - a).normalize()
                })
                .collect();
            if code == ANY_NORMAL {
                continue;
            }
            known += 1;
            let mut n = Vec3::ZERO;
            n[(code / 2) as usize] = if code & 1 == 1 { -1.0 } else { 1.0 };
            for f in &normals {
                assert!(f.dot(n) > 0.999, "run {r:?}: {f} against {n}");
            }
        }
        assert!(known > all.len() / 2, "{known} of {}", all.len());
        // A run over two faces (`box_mesh` lists the faces one after another, 72 triangles
        // each here), and one with a triangle turned over.
        let run = |start: u32, end: u32| Run {
            start,
            end,
            ..all[0]
        };
        assert_eq!(run_normal(&mesh, &run(70, 74)), ANY_NORMAL);
        let mut turned = mesh.clone();
        turned.triangles[10].swap(1, 2);
        assert_eq!(run_normal(&turned, &run(8, 12)), ANY_NORMAL);
        assert_ne!(run_normal(&turned, &run(12, 16)), ANY_NORMAL);
    }

    /// The crease rule's early failure is decided by the planes of the keyed runs alone: one
    /// other axis plane (with unkeyed runs) leaves it open; a second plane, the run's own plane
    /// (the other side of it), a non-axis key, or no own plane ends it.
    #[test]
    fn hopeless_follows_the_planes_of_keyed_runs() {
        use crate::guard_cert::AXIS_TAG;
        let key =
            |axis: u64, c: f32, neg: u64| AXIS_TAG | neg << 34 | axis << 32 | c.to_bits() as u64;
        let own = Crease::key_plane(key(0, 1.0, 0));
        assert!(own.is_some());
        assert!(Hopeless::new(None).add(NO_KEY));
        let mut h = Hopeless::new(own);
        assert!(!h.add(key(0, 1.6, 1)));
        assert!(!h.add(NO_KEY));
        assert!(!h.add(key(0, 1.6, 0)));
        assert!(h.add(key(2, 0.0, 0)));
        assert!(Hopeless::new(own).add(key(0, 1.0, 1)));
        assert!(Hopeless::new(own).add(2 << 62 | 5));
    }

    /// Two boxes 0.3 mm apart (their facing faces are different patches within the pair reach),
    /// part of the triangle order reversed (runs then jump across the mesh), some triangles
    /// without a key. The run classification must flag every triangle that has a triangle of
    /// another key (or none) within the pair reach, cast every ray whose segment meets a
    /// triangle of another key than each of its vertex's triangles, and put in the support every
    /// triangle a cast ray's segment box meets: the per-triangle rule, by brute force.
    #[test]
    fn runs_cover_the_per_triangle_rule() {
        check_runs_rule(
            Vec3::splat(8.0),
            Vec3::new(8.3, 0.7, -0.4),
            (0.5, 1.1),
            true,
        );
    }

    /// Two slabs 0.8 mm apart, beyond the pair reach (0.1) but within the rays' reach (1.3, the
    /// longest ray `min_wall + 2·max_abs`): only the ray window can keep their facing faces'
    /// runs uncertified, so this case fails if runs are certified by the pair window alone.
    #[test]
    fn runs_cover_the_rays_beyond_the_pair_reach() {
        check_runs_rule(
            Vec3::new(8.0, 8.0, 1.0),
            Vec3::new(8.8, 0.7, -0.4),
            (0.1, 1.3),
            false,
        );
    }

    /// The brute-force comparison of both tests: box `size` and its copy moved by `shift`,
    /// `(pair_reach, reach)`; `some_flagged`: the pair rule must flag something.
    fn check_runs_rule(
        size: Vec3,
        shift: Vec3,
        (pair_reach, reach): (f32, f32),
        some_flagged: bool,
    ) {
        let a = primitives::box_mesh(Vec3::ZERO, size, 20);
        let mut mesh = a.clone();
        let base = a.positions.len() as u32;
        mesh.positions
            .extend(a.positions.iter().map(|p| *p + shift));
        mesh.triangles
            .extend(a.triangles.iter().map(|t| t.map(|v| v + base)));
        let n = mesh.triangles.len();
        mesh.triangles[n / 3..n / 2].reverse();
        let keys: Vec<u64> = (0..n)
            .map(|t| {
                let [p, q, r] = mesh.corners(t);
                let axis = (0..3).find(|&i| p[i] == q[i] && p[i] == r[i]).unwrap();
                if t % 997 == 5 {
                    NO_KEY
                } else {
                    (axis as u64) << 32 | p[axis].to_bits() as u64
                }
            })
            .collect();
        let centre = |v: usize| {
            if (v as u32) < base {
                0.5 * size
            } else {
                0.5 * size + shift
            }
        };
        let nv = mesh.positions.len();
        let field = Field {
            directions: (0..nv)
                .map(|v| (mesh.positions[v] - centre(v)).normalize())
                .collect(),
            heights: (0..nv)
                .map(|v| if v % 3 == 0 { -0.25 } else { 0.25 })
                .collect(),
            weights: vec![1.0; nv],
            bed_z: None,
        };
        let rays = Rays {
            max_abs: 0.25,
            min_wall: 0.8,
            min_gap: 0.05,
        };
        let runs = runs(&mesh, &keys, 0.5 * reach);
        let got = classify(
            &mesh,
            &field,
            &runs,
            pair_reach,
            reach,
            Some(&rays),
            None,
            &solidtex_mesh::NoProgress,
        );
        let boxes: Vec<(Vec3, Vec3)> = (0..n).map(|t| tri_box(&mesh, t)).collect();
        let flagged: std::collections::HashSet<u32> = got.flagged.iter().copied().collect();
        let support: std::collections::HashSet<u32> = got.support.iter().copied().collect();
        for t in 0..n {
            let want = keys[t] == NO_KEY
                || (0..n).any(|f| {
                    (keys[f] != keys[t] || keys[f] == NO_KEY)
                        && within(boxes[t], boxes[f], pair_reach)
                });
            if want {
                assert!(flagged.contains(&(t as u32)), "triangle {t} not flagged");
            }
        }
        // Incident triangles per vertex.
        let mut star = vec![Vec::new(); nv];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for &v in tri {
                star[v as usize].push(t);
            }
        }
        let grid = Grid::new(&mesh, reach, CELLS_PER_REACH);
        let mut cast = 0;
        for (v, around) in star.iter().enumerate() {
            let Some((seg, dir, _)) = segment_box(&mesh, &field, &rays, v, grid.pad) else {
                continue;
            };
            let p = mesh.positions[v];
            let clear = around.iter().any(|&t| {
                keys[t] != NO_KEY
                    && (0..n).all(|f| {
                        keys[f] == keys[t]
                            || !within(seg, boxes[f], 0.0)
                            || behind(p, dir, boxes[f])
                    })
            });
            if !clear {
                assert!(got.ray_needed[v], "vertex {v} must cast");
            }
            if got.ray_needed[v] {
                cast += 1;
                // A triangle of a patch whose plane holds `v` gives no hit at t ≥ eps.
                let planes: Vec<u64> = around
                    .iter()
                    .map(|&t| keys[t])
                    .filter(|&k| k != NO_KEY)
                    .collect();
                for f in 0..n {
                    if within(seg, boxes[f], 0.0) && !planes.contains(&keys[f]) {
                        assert!(support.contains(&(f as u32)), "{f} not in {v}'s support");
                    }
                }
            }
        }
        // Not vacuous: the facing faces are flagged and cast, the far faces are not.
        assert!(cast > 0 && cast < nv / 2, "{cast} of {nv}");
        let f = got.flagged.len();
        assert!((f > 0 || !some_flagged) && f < n / 2, "{f} of {n} flagged");
        let mut sorted = got.flagged.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, got.flagged);
    }
}
