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
use solidtex_mesh::{Aabb, Mesh, Progress, Vec3};

use crate::guard::Rays;
use crate::guard_cert::{Grid, NO_KEY, axis_key_normal, dilate};
use crate::guard_crease::{Crease, OneByOne, Plane, RunTable, Span};
use crate::guard_wall::MIN_OPPOSITION;
use crate::stage::Field;

/// Most triangles per run: longer runs mean fewer boxes but coarser ones (a run near an edge is
/// looked at triangle by triangle as a whole).
pub(crate) const RUN_LEN: usize = 32;
/// Triangles per chunk of [`runs`] (its parallel work items): a run never crosses the start of
/// a chunk, so that the runs do not depend on the thread count (`guard_cert::keyed_runs`
/// builds the same ones).
pub(crate) const RUN_CHUNK: usize = 4096;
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
    let per_chunk: Vec<Vec<Run>> = mesh
        .triangles
        .par_chunks(RUN_CHUNK)
        .enumerate()
        .map(|(c, tris)| {
            let mut out = Vec::with_capacity(tris.len() / RUN_LEN + 8);
            let base = c * RUN_CHUNK;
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

/// A run as registered in one cell of `classify`'s run grid: its box and key, its index, per
/// axis (bit `a`) whether the cell is the first of the run's range on that axis, and its
/// [`run_normal`] (found once per run, not per query that meets it; 0 without rays).
#[derive(Clone, Copy, Default)]
struct Entry {
    lo: Vec3,
    hi: Vec3,
    key: u64,
    run: u32,
    first: u8,
    normal: u8,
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

/// Whether the crease rule (`RunTable::clears_one_by_one`, `clears_run`) must fail for a
/// triangle of the plane `own` (`None`: the rule does not apply to it: no table, or not an
/// axis-plane key) whose foreign runs within reach include the runs [`Hopeless::add`]ed so far. The rule needs
/// one common axis plane of all of them other than `own`, except the runs of `own`'s plane
/// beyond the lateral reach (session 20; per triangle): it fails as soon as one keyed run's
/// plane is none or differs from another's other than `own` (unkeyed runs and keyed runs of
/// `own`'s plane decide nothing here: the plane of the first is found from their corners, the
/// second depend on the triangle). Only a sufficient test: `false` decides nothing.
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
            Some(p) if p == own => false,
            Some(p) => match self.seen {
                Some(q) => q != p,
                None => {
                    self.seen = Some(p);
                    false
                }
            },
            None => true,
        }
    }
}

/// Flags triangles and rays from the runs (module docs). `bb` is the box of the mesh's
/// positions (the run grid's extent); `finite`: every position is known to be finite (`false`
/// only gives up [`axial_hull`]). `crease`: clear flagged triangles by the crease rule
/// (`guard_crease`) where it applies. `pair_reach` is `2D`, `reach` the longest ray (the larger
/// of the two sets the run grid's cells).
#[allow(clippy::too_many_arguments)]
pub(crate) fn classify(
    mesh: &Mesh,
    bb: Aabb,
    finite: bool,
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
    let grid = Grid::over(bb, reach, CELLS_PER_REACH);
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
    let normals: Vec<u8> = if rays.is_some() {
        runs.par_iter()
            .with_min_len(1024)
            .map(|r| run_normal(mesh, r))
            .collect()
    } else {
        vec![0; runs.len()]
    };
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
                        normal: normals[i],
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
    // `boxes[i]`, each once per box: a run is taken in its *owner* cell only, the per-axis max
    // of the lower cells of the two ranges (`coord` is monotone, so that cell is
    // `coord(max(lo_b, lo_o) − pad)`, and `max(lo_b, lo_o) ≤ min(hi_b, hi_o)` for boxes that
    // meet: it lies in both ranges, and it holds that run, so it is not skipped). Handed to
    // `found` with the box's index `i`, in cell order per box: the same lists, in the same
    // order, as one scan per box, from one pass over the cells of both ranges (the cells the
    // two share are read once).
    let foreign_in = |boxes: [Option<(Vec3, Vec3)>; 2],
                      key: u64,
                      skip_pure: bool,
                      found: &mut dyn FnMut(usize, &Entry)| {
        let ranges = boxes.map(|b| b.map(|b| range(b.0, b.1)));
        let Some((lo, hi)) = ranges.iter().flatten().fold(None, |u, &(l, h)| {
            Some(u.map_or((l, h), |(ul, uh): ([usize; 3], [usize; 3])| {
                (
                    [0, 1, 2].map(|a| ul[a].min(l[a])),
                    [0, 1, 2].map(|a| uh[a].max(h[a])),
                )
            }))
        }) else {
            return;
        };
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    // Per box: whether the cell is in its range, and the owner test
                    // `max(lo, ol) == (x, y, z)` per axis: this cell is in both ranges
                    // (`ol ≤ x`, `lo ≤ x`), so it holds where either starts here.
                    let need = ranges.map(|rg| {
                        rg.filter(|(l, h)| {
                            (l[0]..=h[0]).contains(&x)
                                && (l[1]..=h[1]).contains(&y)
                                && (l[2]..=h[2]).contains(&z)
                        })
                        .map(|(l, _)| {
                            7 & ![x, y, z]
                                .into_iter()
                                .zip(l)
                                .enumerate()
                                .map(|(a, (x, l))| ((x == l) as u8) << a)
                                .sum::<u8>()
                        })
                    });
                    if need == [None, None] {
                        continue;
                    }
                    let c = grid.index([x, y, z]);
                    if skip_pure && (state[c] == key || state[c] == EMPTY) {
                        continue;
                    }
                    for o in cell_runs(c) {
                        if o.key == key && o.key != NO_KEY {
                            continue;
                        }
                        for (i, (n, b)) in need.iter().zip(&boxes).enumerate() {
                            if let (Some(n), Some(b)) = (n, b)
                                && o.first & n == *n
                                && within(*b, (o.lo, o.hi), 0.0)
                            {
                                found(i, o);
                            }
                        }
                    }
                }
            }
        }
    };
    // The same for one box.
    let foreign = |b: (Vec3, Vec3), key: u64, skip_pure: bool, found: &mut dyn FnMut(&Entry)| {
        foreign_in([Some(b), None], key, skip_pure, &mut |_, o| found(o));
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
        /// `near`'s planes and spans for the crease rule (`RunTable::near_spans`).
        near_spans: Vec<Option<(Plane, [Span; 2])>>,
        /// Scratch lists of `RunTable::flag_one_by_one`.
        one_by_one: OneByOne,
        corners: Vec<u32>,
        seen: CornerSet,
        /// Per corner with a ray: its segment box, direction and whether the ray is inward.
        segs: Vec<(u32, (Vec3, Vec3), Vec3, bool)>,
        recheck: Vec<u32>,
        quiet: Vec<u32>,
        /// The entries of `hit` that may stop one of the run's rays, and those that may
        /// count for one of its inward rays (`RayBounds`).
        stop: Vec<u32>,
        count: Vec<u32>,
    }
    let per_job: Vec<Acc> = open
        .par_iter()
        .with_min_len(16)
        .fold(Acc::default, |mut acc, &(i, pair_pure)| {
            let r = &runs[i as usize];
            // The run's corners and their segments (with rays); only the foreign runs meeting
            // the hull of those segments can stop one.
            acc.segs.clear();
            let segments = |acc: &mut Acc, rays: &Rays| {
                let corners = &mut acc.corners;
                corners.clear();
                acc.seen.insert_all(
                    mesh.triangles[r.start as usize..r.end as usize]
                        .iter()
                        .flatten()
                        .copied(),
                    corners,
                );
                // One loop for the segments and their hull, inward segments widened by the
                // re-check's `D` (session 22: `extend` of a `filter_map` and a second `fold`
                // over the list cost a few more instructions per segment).
                let e = Vec3::splat(recheck_pad);
                let mut hull: Option<(Vec3, Vec3)> = None;
                for &v in corners.iter() {
                    let Some((seg, dir, inward)) = segment_box(mesh, field, rays, v as usize, pad)
                    else {
                        continue;
                    };
                    acc.segs.push((v, seg, dir, inward));
                    let s = if inward { (seg.0 - e, seg.1 + e) } else { seg };
                    hull = Some(match hull {
                        Some(h) => (h.0.min(s.0), h.1.max(s.1)),
                        None => s,
                    });
                }
                hull
            };
            // Session 22: where every ray of a keyed run runs along its plane's axis, a box
            // holding the hull is known from the run's box and three maxima over its corners
            // ([`axial_hull`]); the scan takes that box, and the segments are only found when
            // a foreign run meets it (most such runs have none: no ray of theirs needs a test).
            let axial = rays
                .filter(|_| finite && r.key != NO_KEY)
                .and_then(|rays| axial_hull(mesh, field, rays, r, pad, recheck_pad));
            let hull = match axial {
                Some(b) => Some(b),
                None => rays.and_then(|rays| segments(&mut acc, rays)),
            };
            // Both lists from one scan of the cells: the foreign runs within the pair reach
            // (keyed runs not pure in the pair window) and those meeting the hull (a run
            // without a key casts every ray; its list, every run near its segments, its own
            // included, only decides which pass 1b may skip).
            acc.near.clear();
            acc.near_boxes.clear();
            acc.hit.clear();
            let pair_box = (!pair_pure && r.key != NO_KEY).then(|| {
                let e = Vec3::splat(pair_r);
                (r.lo - e, r.hi + e)
            });
            let (near, boxes, hit) = (&mut acc.near, &mut acc.near_boxes, &mut acc.hit);
            foreign_in([pair_box, hull], r.key, r.key != NO_KEY, &mut |which, o| {
                if which == 0 {
                    near.push(o.run);
                    boxes.push((o.lo, o.hi, o.key));
                } else {
                    hit.push((o.lo, o.hi, o.normal));
                }
            });
            // The runs meeting the axial box, each once, are a superset of those meeting the
            // hull: keep those (the same set as a scan of the hull, in another order, which no
            // use of `hit` below depends on: each reads it through `any` or a union of bits).
            if let (Some(rays), Some(_)) = (rays, axial)
                && !acc.hit.is_empty()
            {
                let hull = segments(&mut acc, rays);
                acc.hit
                    .retain(|&(lo, hi, _)| hull.is_some_and(|h| within(h, (lo, hi), 0.0)));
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
                let (lo, hi) = (r.lo, r.hi);
                // The runs within reach of every triangle of `r` (their boxes lie in `r`'s):
                // when they already make the rule fail, every triangle is flagged.
                let mut whole = Hopeless::new(own);
                if near_boxes.iter().any(|&(olo, ohi, key)| {
                    let e = Vec3::splat(pair_r);
                    (olo.cmple(lo + e) & hi.cmple(ohi + e)).all() && whole.add(key)
                }) {
                    acc.flagged.extend(r.start..r.end);
                } else if let (Some(table), Some(a)) = (&table, own) {
                    // Each foreign run's plane and spans against `a`, once for all the
                    // triangles, and what does not depend on the triangle once for the run
                    // (`RunTable::flag_one_by_one`).
                    let spans = &mut acc.near_spans;
                    spans.clear();
                    spans.extend(near.iter().map(|&o| table.near_spans(a, o)));
                    table.flag_one_by_one(
                        a,
                        r,
                        near_boxes,
                        spans,
                        pair_r,
                        &mut acc.one_by_one,
                        &mut acc.flagged,
                    );
                } else {
                    // No rule: a triangle with a foreign run within the pair reach is flagged.
                    for t in r.start..r.end {
                        let [p, q, c] =
                            mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
                        let tb = (p.min(q).min(c), p.max(q).max(c));
                        if near_boxes
                            .iter()
                            .any(|&(olo, ohi, _)| within(tb, (olo, ohi), pair_r))
                        {
                            acc.flagged.push(t);
                        }
                    }
                }
            }
            // A keyed run whose rays' hull meets no foreign run (most open runs: the cells
            // saw another key within the ray reach, the segments do not): every `stop` and
            // `count` below would be empty, so no corner is cast, re-checked or quiet.
            if rays.is_some() && !(r.key != NO_KEY && acc.hit.is_empty()) {
                let mut reach_box: Option<(Vec3, Vec3)> = None;
                let (hit, segs) = (&acc.hit, &acc.segs);
                let own_normal = normals[i as usize];
                // Most entries of `hit` are decided for every corner at once (`RayBounds`):
                // the per-corner tests below read only the others.
                let (stop, count) = (&mut acc.stop, &mut acc.count);
                stop.clear();
                count.clear();
                match RayBounds::new(mesh, r, segs) {
                    Some(b) => {
                        let ring = run_ring(own_normal, (r.lo, r.hi), hit);
                        for (k, &(lo, hi, n)) in hit.iter().enumerate() {
                            if b.may_stop(r, (lo, hi)) {
                                stop.push(k as u32);
                            }
                            if b.may_count(n, (lo, hi), ring, recheck_pad) {
                                count.push(k as u32);
                            }
                        }
                    }
                    None => {
                        stop.extend(0..hit.len() as u32);
                        count.extend(0..hit.len() as u32);
                    }
                }
                let (stop, count) = (&acc.stop, &acc.count);
                // The same when every entry of `hit` is decided for all rays at once: a keyed
                // run's corner is cast only for an entry of `stop`, re-checked or quiet only
                // for one of `count`.
                let decided = r.key != NO_KEY && stop.is_empty() && count.is_empty();
                let segs = if decided { &[][..] } else { &segs[..] };
                for &(v, seg, dir, inward) in segs.iter() {
                    let p = mesh.positions[v as usize];
                    // A run can stop the ray when its box meets the segment's, unless it lies
                    // behind the vertex on an axis the ray leaves steeply ([`behind`]).
                    let stops = |&k: &u32| {
                        let (lo, hi, _) = hit[k as usize];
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
                        count.iter().any(|&k| {
                            let (lo, hi, n) = hit[k as usize];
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
                    if r.key == NO_KEY || stop.iter().any(stops) {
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

/// A box holding the segment box of every ray of `run` (each widened by `widen`, the re-check's
/// reach, as in the hull of `classify`) without finding them, when `run` has an axis-plane key
/// of axis `a` and every corner with a ray ([`Rays::ray`]: `d = w·h ≠ 0`) has a finite `d` and a
/// direction `n` with `n_b = n_c = 0` exactly on the two other axes and `n_a` finite; `None`
/// otherwise (and for negative margins or `widen`, or NaN). The corners must be finite (`classify`'s `finite`),
/// so that `run`'s box holds them exactly. Every bound is one monotone `f32` operation on
/// larger operands than the segment's own (IEEE rounding is monotone): with `T = (max(min_wall,
/// min_gap) + max|d|) + max_abs ≥ t_max` and `X = max|n_a|·T ≥ |dir_a·t_max|`, a segment from
/// `p` keeps `p_b`, `p_c` exactly (`p_b + (±0)·t_max = p_b`) and its far end's `q_a` lies in
/// `[lo_a − X, hi_a + X]`; its box's padding `pad + 10⁻⁴·t_max` is at most `E = pad + 10⁻⁴·T`.
/// The box is `run`'s box grown by `X` on axis `a`, then by `E`, then by `widen`. Reads `w`,
/// `h` and `n` per corner instead of a segment box per distinct corner (session 22).
fn axial_hull(
    mesh: &Mesh,
    field: &Field,
    rays: &Rays,
    run: &Run,
    pad: f32,
    widen: f32,
) -> Option<(Vec3, Vec3)> {
    let a = Crease::key_plane(run.key)?.axis;
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    // Non-negative margins make `T` bound every `t_max`; a non-negative `widen` makes the
    // widened box hold the outward segments, which the hull takes unwidened.
    if !(rays.min_wall >= 0.0 && rays.min_gap >= 0.0 && rays.max_abs >= 0.0 && widen >= 0.0) {
        return None;
    }
    let (mut d_max, mut n_max) = (0.0f32, 0.0f32);
    for tri in &mesh.triangles[run.start as usize..run.end as usize] {
        for &v in tri {
            let v = v as usize;
            // As `Rays::ray` finds it: no ray where it is 0.
            let d = field.weights[v] * field.heights[v];
            if d == 0.0 {
                continue;
            }
            let n = field.directions[v];
            if !(d.is_finite() && n[b] == 0.0 && n[c] == 0.0 && n[a].is_finite()) {
                return None;
            }
            d_max = d_max.max(d.abs());
            n_max = n_max.max(n[a].abs());
        }
    }
    let t = rays.min_wall.max(rays.min_gap) + d_max + rays.max_abs;
    let x = n_max * t;
    let e = pad + 1e-4 * t;
    if !(t.is_finite() && x.is_finite() && e.is_finite()) {
        return None;
    }
    let (mut lo, mut hi) = (run.lo, run.hi);
    lo[a] -= x;
    hi[a] += x;
    let (e, w) = (Vec3::splat(e), Vec3::splat(widen));
    Some(((lo - e) - w, (hi + e) + w))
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

/// The normals (bits of [`normal_bit`]) of the faces around any vertex of a run with normal
/// `own` and box `b`: its own and those of the foreign runs of `hit` whose boxes meet `b` (a
/// run with a triangle at a vertex holds it in its box, and the vertex lies in `b`). A superset
/// of each vertex's ring in `classify` (the runs of `hit` whose box holds the vertex), which
/// `RayBounds::may_count` needs.
fn run_ring(own: u8, b: (Vec3, Vec3), hit: &[(Vec3, Vec3, u8)]) -> u8 {
    hit.iter()
        .filter(|&&(lo, hi, _)| within(b, (lo, hi), 0.0))
        .fold(normal_bit(own), |m, h| m | normal_bit(h.2))
}

/// A set of a run's corners (at most `3·RUN_LEN`), for listing each once: open addressing
/// in a table of [`CornerSet::SLOTS`] (session 17: sorting the corners of each uncertified run
/// took a twelfth of its ray work; the order does not matter, every use of the list is a set).
#[derive(Default)]
struct CornerSet {
    slots: Vec<u32>,
}

impl CornerSet {
    /// Table size: a power of two, at least twice the most corners of a run.
    const SLOTS: usize = 256;
    const EMPTY: u32 = u32::MAX;

    /// Appends each distinct vertex of `vs` to `out` once, in the order of first occurrence.
    fn insert_all(&mut self, vs: impl Iterator<Item = u32>, out: &mut Vec<u32>) {
        const { assert!(Self::SLOTS >= 6 * RUN_LEN && Self::SLOTS.is_power_of_two()) };
        self.slots.clear();
        self.slots.resize(Self::SLOTS, Self::EMPTY);
        let mask = Self::SLOTS - 1;
        for v in vs {
            // Fibonacci hashing: the top bits of the product (consecutive ids spread out).
            let mut h = (v.wrapping_mul(0x9E37_79B1) >> 24) as usize & mask;
            loop {
                let s = self.slots[h];
                if s == v {
                    break;
                }
                if s == Self::EMPTY {
                    self.slots[h] = v;
                    out.push(v);
                    break;
                }
                h = (h + 1) & mask;
            }
        }
    }
}

/// Bounds of a run's rays (session 17): the directions of all of them and of the inward ones
/// (per-axis `min`/`max`), and the boxes of their segments, from which [`RayBounds::may_stop`]
/// and [`RayBounds::may_count`] decide a foreign run for every ray of the run at once. Each is
/// `true` whenever the per-ray test (`behind` and the segment box, `may_count` and the segment
/// box widened by the re-check's reach) is `true` for one of the rays: every ray's direction
/// lies in the bounds, its vertex in the run's box, its segment box in the hull, and both tests
/// are monotone in those (the face normals around a vertex are among the normals of the
/// foreign runs meeting the run's box).
struct RayBounds {
    /// Over all rays: direction bounds and the hull of the segment boxes.
    dir: (Vec3, Vec3),
    hull: (Vec3, Vec3),
    /// The same over the inward rays (`None`: none).
    inward: Option<((Vec3, Vec3), (Vec3, Vec3))>,
}

impl RayBounds {
    /// The bounds of `segs` (vertex, segment box, direction, inward) of `run`; `None` when
    /// there is no ray or a corner or direction is not finite (`min`/`max` would drop a NaN
    /// that the per-ray tests see).
    fn new(mesh: &Mesh, run: &Run, segs: &[(u32, (Vec3, Vec3), Vec3, bool)]) -> Option<RayBounds> {
        let join = |a: Option<((Vec3, Vec3), (Vec3, Vec3))>, dir: Vec3, seg: (Vec3, Vec3)| {
            Some(match a {
                None => ((dir, dir), seg),
                Some((d, h)) => (
                    (d.0.min(dir), d.1.max(dir)),
                    (h.0.min(seg.0), h.1.max(seg.1)),
                ),
            })
        };
        let (mut all, mut inward) = (None, None);
        for &(v, seg, dir, is_inward) in segs {
            let p = mesh.positions[v as usize];
            if !(p.is_finite() && dir.is_finite() && seg.0.is_finite() && seg.1.is_finite()) {
                return None;
            }
            all = join(all, dir, seg);
            if is_inward {
                inward = join(inward, dir, seg);
            }
        }
        // The run's box holds its corners (finite here).
        debug_assert!(segs.iter().all(|&(v, ..)| {
            let p = mesh.positions[v as usize];
            run.lo.cmple(p).all() && p.cmple(run.hi).all()
        }));
        let (dir, hull) = all?;
        Some(RayBounds { dir, hull, inward })
    }

    /// Whether a run whose corners lie in `o` may stop a ray of `run` (pass 1's hit test): its
    /// box meets the hull, and on no axis does every ray leave at a slope of at least ½ away
    /// from `o`, which lies behind the run's box there ([`behind`] for every vertex at once).
    #[inline]
    fn may_stop(&self, run: &Run, o: (Vec3, Vec3)) -> bool {
        let half = Vec3::splat(0.5);
        let behind = (self.dir.0.cmpge(half) & o.1.cmple(run.lo))
            | (self.dir.1.cmple(-half) & o.0.cmpge(run.hi));
        within(self.hull, o, 0.0) && !behind.any()
    }

    /// Whether pass 1b's exit rule may accept a hit on a run of normal `n` with box `o` for an
    /// inward ray of the run: `o` within `pad` of the inward hull, and [`may_count`] with the
    /// largest component of the inward directions towards `n` and `ring`, the normals of the
    /// run and of every foreign run meeting its box.
    #[inline]
    fn may_count(&self, n: u8, o: (Vec3, Vec3), ring: u8, pad: f32) -> bool {
        let Some((dir, hull)) = self.inward else {
            return false;
        };
        if !within(hull, o, pad) {
            return false;
        }
        if n == ANY_NORMAL {
            return true;
        }
        // The direction within the bounds that goes farthest towards `n`: `may_count` reads
        // only that component.
        let axis = (n / 2) as usize;
        let mut towards = Vec3::ZERO;
        towards[axis] = if n & 1 == 1 { dir.0[axis] } else { dir.1[axis] };
        may_count(n, towards, ring)
    }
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
    use crate::guard_cert::axis_key;
    use solidtex_mesh::primitives;

    /// Box of triangle `t`'s corners.
    fn tri_box(mesh: &Mesh, t: usize) -> (Vec3, Vec3) {
        let [a, b, c] = mesh.corners(t);
        (a.min(b).min(c), a.max(b).max(c))
    }

    /// `RayBounds` decides a foreign run for all of a run's rays at once only where every ray's
    /// own test decides the same: when `may_stop` says no, no ray's segment box meets the run
    /// unless it lies behind the ray's vertex (`behind`); when `may_count` says no, no inward
    /// ray's widened segment box meets it with `may_count` true for the ray's direction and the
    /// run's ring (the largest set a ray's own ring can be). Random runs on an axis plane whose
    /// rays leave it along jittered normals (outward and inward), with foreign boxes around and
    /// behind them, every normal code and rings with and without the opposite normal. Not
    /// vacuous: many foreign runs are cleared that some ray's segment box meets.
    #[test]
    fn ray_bounds_decide_only_what_every_ray_decides() {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        const LEAST: usize = 300;
        let (mut cleared_stop, mut cleared_count) = (0, 0);
        let pad = 0.3;
        for _ in 0..800 {
            // A run's corners on the plane z = 1 (or a box around it), its rays along ±z
            // tilted by up to 60° (some beyond the slope of ½), lengths up to 1.5.
            let flat = next() < 0.7;
            let corners: Vec<Vec3> = (0..12)
                .map(|_| {
                    let z = if flat { 1.0 } else { 0.8 + 0.4 * next() };
                    Vec3::new(next(), next(), z)
                })
                .collect();
            let tilt = 1.8 * next();
            // All outward, all inward, or mixed.
            let inward_share = [0.0, 1.0, 0.5][(3.0 * next()) as usize % 3];
            let segs: Vec<(u32, (Vec3, Vec3), Vec3, bool)> = corners
                .iter()
                .enumerate()
                .map(|(v, &p)| {
                    let inward = next() < inward_share;
                    let lateral = Vec3::new(next() - 0.5, next() - 0.5, 0.0) * tilt;
                    let dir = (Vec3::Z + lateral).normalize() * if inward { -1.0 } else { 1.0 };
                    let q = p + dir * (0.2 + 1.3 * next());
                    let e = Vec3::splat(1e-4);
                    (v as u32, (p.min(q) - e, p.max(q) + e), dir, inward)
                })
                .collect();
            let mesh = Mesh::new(corners.clone(), Vec::new());
            let (lo, hi) = corners
                .iter()
                .fold((corners[0], corners[0]), |(l, h), &p| (l.min(p), h.max(p)));
            let run = Run {
                lo,
                hi,
                key: 0,
                start: 0,
                end: 0,
            };
            let b = RayBounds::new(&mesh, &run, &segs).expect("finite rays");
            for _ in 0..40 {
                // Foreign boxes around the run, often flat and at or below its plane.
                let c = Vec3::new(3.0 * next() - 1.0, 3.0 * next() - 1.0, 3.0 * next() - 0.5);
                let mut size = Vec3::new(next(), next(), next()) * 0.6;
                if next() < 0.5 {
                    size.z = 0.0;
                }
                let mut o = (c, c + size);
                let side = next();
                if side < 0.3 {
                    // Touching the plane from below, as the other face of a convex edge.
                    o.1.z = lo.z;
                    o.0.z = lo.z - size.z - 0.1;
                } else if side < 0.45 {
                    // From above.
                    o.0.z = hi.z;
                    o.1.z = hi.z + size.z + 0.1;
                }
                let stops = segs.iter().any(|&(v, seg, dir, _)| {
                    within(seg, o, 0.0) && !behind(corners[v as usize], dir, o)
                });
                let meets = segs.iter().any(|&(_, seg, ..)| within(seg, o, 0.0));
                if !b.may_stop(&run, o) {
                    assert!(!stops, "a ray is stopped by a run its bounds cleared");
                    cleared_stop += meets as usize;
                }
                for n in 0..=ANY_NORMAL {
                    for ring in [1u8 << 4, 1 << 5, (1 << 4) | (1 << n), 1 << ANY_NORMAL] {
                        let counts = segs.iter().any(|&(_, seg, dir, inward)| {
                            inward && within(seg, o, pad) && may_count(n, dir, ring)
                        });
                        let near = segs
                            .iter()
                            .any(|&(_, seg, _, inward)| inward && within(seg, o, pad));
                        if !b.may_count(n, o, ring, pad) {
                            assert!(!counts, "an inward ray counts a run its bounds cleared");
                            cleared_count += near as usize;
                        }
                    }
                }
            }
        }
        assert!(
            cleared_stop > LEAST && cleared_count > LEAST,
            "{cleared_stop} runs cleared for stopping, {cleared_count} for counting"
        );
    }

    /// `run_ring` holds the ring of every vertex of the run's box (its own normal and those of
    /// the foreign runs whose box holds the vertex, as `classify` finds it per vertex), on random
    /// boxes around a run, some touching it at a face or corner only.
    #[test]
    fn run_ring_holds_every_vertex_ring() {
        let mut state = 0x1234_5678_9abc_def1_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut foreign_bits = 0;
        for _ in 0..300 {
            let b = (Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0));
            let hit: Vec<(Vec3, Vec3, u8)> = (0..8)
                .map(|_| {
                    let lo = Vec3::new(2.0 * next() - 0.5, 2.0 * next() - 0.5, next() - 0.5);
                    let mut hi = lo + Vec3::new(next(), next(), next()) * 0.5;
                    if next() < 0.3 {
                        hi.z = 0.0;
                    }
                    (lo, hi, (7.0 * next()) as u8 % 7)
                })
                .collect();
            let own = 4;
            let ring = run_ring(own, b, &hit);
            for _ in 0..50 {
                let p = Vec3::new(next(), next(), 0.0);
                let at_p = hit
                    .iter()
                    .filter(|&&(lo, hi, _)| within((p, p), (lo, hi), 0.0))
                    .fold(normal_bit(own), |m, h| m | normal_bit(h.2));
                assert_eq!(at_p & !ring, 0, "a vertex ring outside the run's");
                foreign_bits += (at_p != normal_bit(own)) as usize;
            }
        }
        assert!(
            foreign_bits > 200,
            "{foreign_bits} vertex rings with a foreign normal"
        );
    }

    /// `CornerSet` lists each vertex once, in the order of first occurrence, for inputs with
    /// many repeats, ids that collide in the table (multiples of a power of two) and the most
    /// corners a run can have; and it starts empty for each run (the same set twice).
    #[test]
    fn corner_set_lists_each_vertex_once() {
        let mut set = CornerSet::default();
        let mut state = 0x9e37_79b9_u32;
        for case in 0..300u32 {
            let n = (case as usize * 7) % (3 * RUN_LEN + 1);
            let vs: Vec<u32> = (0..n)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 17;
                    state ^= state << 5;
                    match case % 3 {
                        0 => state % 40,
                        1 => (state % 64) << 8,
                        _ => state,
                    }
                })
                .collect();
            let mut expected: Vec<u32> = Vec::new();
            for &v in &vs {
                if !expected.contains(&v) {
                    expected.push(v);
                }
            }
            for _ in 0..2 {
                let mut out = Vec::new();
                set.insert_all(vs.iter().copied(), &mut out);
                assert_eq!(out, expected, "case {case}");
            }
        }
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
        let key = |axis: u64, c: f32, neg: u64| axis_key(axis as usize, c.to_bits(), neg == 1);
        let own = Crease::key_plane(key(0, 1.0, 0));
        assert!(own.is_some());
        assert!(Hopeless::new(None).add(NO_KEY));
        let mut h = Hopeless::new(own);
        assert!(!h.add(key(0, 1.6, 1)));
        assert!(!h.add(NO_KEY));
        assert!(!h.add(key(0, 1.6, 0)));
        assert!(h.add(key(2, 0.0, 0)));
        // The other orientation of `own`'s plane: per triangle (the lateral reach).
        assert!(!Hopeless::new(own).add(key(0, 1.0, 1)));
        assert!(Hopeless::new(own).add(2 << 62 | 5));
    }

    /// The axis-plane key of triangle `t` of a voxel-boundary mesh (`guard_cert`'s layout:
    /// tag, orientation, axis, coordinate bits).
    fn axis_plane_key(mesh: &Mesh, t: usize) -> u64 {
        let [p, q, r] = mesh.corners(t);
        let axis = (0..3).find(|&i| p[i] == q[i] && p[i] == r[i]).unwrap();
        let negative = (q - p).cross(r - p)[axis] < 0.0;
        axis_key(axis, p[axis].to_bits(), negative)
    }

    /// `axial_hull`'s box holds every ray's segment box of the run (inward ones widened by
    /// `widen`), as `classify`'s hull of them: random weights, heights (zero, signed, large),
    /// margins, paddings and widths on the runs of a box whose directions run along one axis
    /// (lengths 0 to 1.5, signed zeros off the axis, some corners tilted by 10⁻³⁰, where the
    /// hull must be given up). Not vacuous: many runs with rays get a box, the box is tight on
    /// the two other axes (some segment box reaches both bounds to within 10⁻³ of its size),
    /// and many segments reach beyond the run's box along the axis by more than the padding,
    /// so dropping the growth along the axis, the padding or the widening fails it.
    #[test]
    fn axial_hull_holds_every_segment_box() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mesh = primitives::box_mesh(Vec3::new(-1.5, 0.25, 2.0), Vec3::new(3.0, 2.0, 4.0), 6);
        let keys: Vec<u64> = (0..mesh.triangles.len())
            .map(|t| axis_plane_key(&mesh, t))
            .collect();
        let all = runs(&mesh, &keys, 1.0);
        let nv = mesh.positions.len();
        let (mut boxes, mut tight, mut given_up) = (0, [0usize; 2], 0);
        for round in 0..300 {
            let along = round % 3;
            let pick = |x: f32, p: f32| x < p;
            let directions: Vec<Vec3> = (0..nv)
                .map(|_| {
                    let mut n = Vec3::ZERO;
                    for a in 0..3 {
                        n[a] = if next() < 0.5 { -0.0 } else { 0.0 };
                    }
                    let len = if pick(next(), 0.1) { 0.0 } else { 1.5 * next() };
                    n[along] = if next() < 0.5 { -len } else { len };
                    if pick(next(), 0.003) {
                        n[(along + 1 + (round / 3) % 2) % 3] = 1e-30;
                    }
                    n
                })
                .collect();
            let heights: Vec<f32> = (0..nv)
                .map(|_| match (4.0 * next()) as usize {
                    0 => 0.0,
                    1 => 3.0 * (next() - 0.5),
                    _ => next() - 0.5,
                })
                .collect();
            let weights: Vec<f32> = (0..nv)
                .map(|_| match (5.0 * next()) as usize {
                    0 => 0.0,
                    1 => 1.0,
                    _ => next(),
                })
                .collect();
            let field = Field {
                directions,
                heights,
                weights,
                bed_z: None,
            };
            let rays = Rays {
                max_abs: 1.5 * next(),
                min_wall: next(),
                min_gap: 0.2 * next(),
            };
            let pad = if round % 4 == 0 { 0.0 } else { 1e-3 * next() };
            let widen = if round % 5 == 0 { 0.0 } else { 0.3 * next() };
            for r in &all {
                let Some(h) = axial_hull(&mesh, &field, &rays, r, pad, widen) else {
                    given_up += 1;
                    continue;
                };
                let mut hull: Option<(Vec3, Vec3)> = None;
                for t in r.start..r.end {
                    for v in mesh.triangles[t as usize] {
                        let v = v as usize;
                        let n = field.directions[v];
                        let d = field.weights[v] * field.heights[v];
                        let a = Crease::key_plane(r.key).unwrap().axis;
                        assert!(
                            d == 0.0 || (0..3).all(|b| b == a || n[b] == 0.0),
                            "a box for a corner off the axis"
                        );
                        let Some((seg, _, inward)) = segment_box(&mesh, &field, &rays, v, pad)
                        else {
                            continue;
                        };
                        let e = Vec3::splat(if inward { widen } else { 0.0 });
                        let s = (seg.0 - e, seg.1 + e);
                        assert!(
                            h.0.cmple(s.0).all() && s.1.cmple(h.1).all(),
                            "round {round}: {s:?} not in {h:?}"
                        );
                        hull = Some(hull.map_or(s, |u| (u.0.min(s.0), u.1.max(s.1))));
                    }
                }
                let Some(u) = hull else { continue };
                boxes += 1;
                let size = (h.1 - h.0).max(Vec3::splat(1e-3));
                let close = |x: Vec3, y: Vec3| (x - y).abs().cmple(1e-3 * size).into();
                let a = Crease::key_plane(r.key).unwrap().axis;
                let lo: [bool; 3] = close(u.0, h.0);
                let hi: [bool; 3] = close(u.1, h.1);
                tight[0] += (0..3).all(|b| b == a || (lo[b] && hi[b])) as usize;
                // A segment beyond the run's box by more than the padding along the axis.
                tight[1] += ((u.1[a] - r.hi[a]).max(r.lo[a] - u.0[a]) > widen + 0.01) as usize;
            }
        }
        assert!(boxes > 3000, "{boxes} boxes");
        assert!(given_up > 3000, "{given_up} runs given up");
        assert!(
            tight[0] > boxes / 8 && tight[1] > boxes / 2,
            "{tight:?} of {boxes} tight, reaching along the axis"
        );
    }

    /// `classify` with the axial hulls (`finite`) finds exactly what it finds without them:
    /// the same flagged triangles, cast, re-checked and quiet rays and support, with the crease
    /// rule. A box and a slab 0.4 mm apart along x (the outward rays of the facing faces reach
    /// across), shifted on y and z, the slab 1.33 mm thick (its inward rays, 1.3 mm, stop short
    /// of its far face, but within the re-check's `D`), axis-plane keys, directions along the
    /// axis of each vertex's largest offset from its box's centre (so the runs of a face have
    /// the face's axis except at its rim), signed heights. Not vacuous: most runs get an axial
    /// box, the facing faces cast rays from them and the slab's re-checks them, so a box not
    /// grown along the axis fails it.
    #[test]
    fn axial_hulls_classify_as_the_segments_do() {
        let (size, slab) = (Vec3::splat(8.0), Vec3::new(1.33, 8.0, 8.0));
        let shift = Vec3::new(8.4, 0.7, -0.4);
        let mut mesh = primitives::box_mesh(Vec3::ZERO, size, 20);
        let b = primitives::box_mesh(shift, slab, 20);
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(b.positions);
        mesh.triangles
            .extend(b.triangles.iter().map(|t| t.map(|v| v + base)));
        let n = mesh.triangles.len();
        let keys: Vec<u64> = (0..n).map(|t| axis_plane_key(&mesh, t)).collect();
        let nv = mesh.positions.len();
        let directions: Vec<Vec3> = (0..nv)
            .map(|v| {
                let c = if (v as u32) < base {
                    0.5 * size
                } else {
                    shift + 0.5 * slab
                };
                let o = mesh.positions[v] - c;
                let axis = (0..3)
                    .max_by(|&i, &j| o[i].abs().total_cmp(&o[j].abs()).then(j.cmp(&i)))
                    .unwrap();
                let mut n = Vec3::ZERO;
                n[axis] = o[axis].signum();
                n
            })
            .collect();
        let field = Field {
            heights: (0..nv).map(|v| [-0.25, 0.25, 0.2, 0.0][v % 4]).collect(),
            weights: vec![1.0; nv],
            directions,
            bed_z: None,
        };
        let rays = Rays {
            max_abs: 0.25,
            min_wall: 0.8,
            min_gap: 0.05,
        };
        let (pair_reach, reach) = (0.1, 1.3);
        let runs = runs(&mesh, &keys, 0.5 * reach);
        let moved: Vec<Vec3> = (0..nv)
            .map(|v| mesh.positions[v] + field.directions[v] * field.weights[v] * field.heights[v])
            .collect();
        let bb = mesh.bounding_box();
        let crease = Crease::new(&mesh, &moved, 0.25, bb);
        assert!(crease.is_some());
        let classes = |finite: bool| {
            classify(
                &mesh,
                bb,
                finite,
                &field,
                &runs,
                pair_reach,
                reach,
                Some(&rays),
                crease.as_ref(),
                &solidtex_mesh::NoProgress,
            )
        };
        let (got, want) = (classes(true), classes(false));
        assert_eq!(got.flagged, want.flagged);
        assert_eq!(got.ray_needed, want.ray_needed);
        assert_eq!(got.recheck, want.recheck);
        assert_eq!(got.quiet, want.quiet);
        assert_eq!(got.support, want.support);
        // Not vacuous: axial boxes, and rays cast from their runs.
        let grid = Grid::new(&mesh, reach, CELLS_PER_REACH);
        let axial: Vec<&Run> = runs
            .iter()
            .filter(|r| axial_hull(&mesh, &field, &rays, r, grid.pad, 0.05).is_some())
            .collect();
        assert!(
            axial.len() > runs.len() / 2,
            "{} of {}",
            axial.len(),
            runs.len()
        );
        let cast = axial
            .iter()
            .flat_map(|r| r.start..r.end)
            .flat_map(|t| mesh.triangles[t as usize])
            .filter(|&v| got.ray_needed[v as usize])
            .count();
        assert!(cast > 100, "{cast} rays cast from axial runs");
        assert!(
            !got.flagged.is_empty() && !got.recheck.is_empty(),
            "{} flagged, {} re-checked, {} quiet",
            got.flagged.len(),
            got.recheck.len(),
            got.quiet.len()
        );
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
            mesh.bounding_box(),
            mesh.positions.iter().all(|p| p.is_finite()),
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
