//! The first pass on both cores: the mesh cut into chunks, ranges of its Morton-ordered
//! triangles (compact regions), each reduced alone under the same rules, one collapse at a
//! time (`greedy`), with the vertices on and next to the cuts frozen, then joined into one
//! loop state in which the collapses go on around the cuts (in batches, `batch`).
//!
//! Why the result is what one loop would certify: a chunk's input samples are its own input
//! vertices (each sample of a vertex on a cut is tracked by every chunk it is in; the join keeps
//! one), and its output → input walks see only its own input triangles, a subset of the input,
//! so the distances they bound are upper bounds of the distances to the whole input. No
//! collapse of a chunk reads or changes a triangle of another one: a vertex on a cut (used by
//! triangles of two chunks) and its neighbours are frozen, so the ends of a collapse are at
//! least two rings from a cut and their fans, their neighbours' fans and the triangles across
//! their link edges are all the chunk's own. The triangles at a cut vertex therefore keep their
//! three corners, and the chunks' outputs meet along the cuts as the input did.
//!
//! The joined state is compacted: the chunks leave about 6 % of the triangles, so it holds
//! only the live triangles and the vertices they use, each renumbered in the mesh's order; the
//! samples keep the input's vertex numbers and the anchors the input's triangles (the joined
//! loop walks the whole input's surface, as before). A renumbering that keeps the order changes
//! no decision of the loop — its queue is filled in half-edge order, `h < o` picks the same
//! half-edge of an edge, the claims see the same sets — so the output, and the bound, are those
//! of the state in the mesh's numbering (byte-identical on the 0.05 mm scales cube); the joined
//! loop certifies every collapse against the whole input either way. Its arrays, its ranking
//! and its output pass are then about 6 % of the mesh's, where the serial join wrote about
//! 190 MB of fresh memory on one core (docs/decimate.md, "Chunks, session 12").
//!
//! Measured on the 0.05 mm scales cube (2.2 M triangles, 8 chunks; docs/decimate.md, "Chunks,
//! session 11"): on two threads 22 % less wall time and 20 % less CPU than the batches alone,
//! 0.08 % more triangles; the joined loop takes 18 k collapses around the cuts. Since session
//! 15 the chunks are smaller (`CHUNK_TRIANGLES`), so that each one's working set stays in the
//! cache, and the joined loop takes more (about 70 k collapses on the 0.05 mm bench cube).

use std::sync::Mutex;

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress};

use super::{
    Decimator, Entry, Input, LoopState, Outcome, Rejected, Sample, Settings, bed_plane, face_plane,
    vertex_quadric,
};
use crate::quadric::Quadric;
use crate::queue::BucketQueue;
use crate::surface::Surface;
use crate::table::{NONE, Table};

/// Where the mesh is cut: the chunks' triangle ranges and the vertices at the cuts.
struct Cuts {
    /// First triangle of each chunk, then the number of triangles.
    starts: Vec<u32>,
    /// The first chunk whose triangles use each vertex (`NONE` for an unreferenced one): the
    /// only one for a vertex off the cuts, the one whose sample and anchor the join keeps for
    /// a vertex on a cut.
    owner: Vec<u32>,
    /// Vertices used by triangles of more than one chunk.
    border: Vec<bool>,
    /// The border vertices and their neighbours: no collapse of a chunk touches them.
    frozen: Vec<bool>,
    /// The frozen vertices and their neighbours: the joined loop ranks the edges at them.
    zone: Vec<bool>,
}

/// One chunk's loop state after its collapses, in the chunk's own numbering: vertex `i` is
/// the mesh's vertex `vmap[i]`, triangle `t` the mesh's `first + t`.
struct Piece {
    first: u32,
    vmap: Vec<u32>,
    t: Table,
    pos: Vec<Vec3>,
    quad: Vec<Quadric>,
    anchor: Vec<u32>,
    /// The vertices the chunk owns (see `Cuts::owner`) in increasing mesh numbering, with their
    /// own numbers and the next sample on the same triangle (mesh numbering, `NONE` at the end
    /// of the list): the joined state's sample lists, each in decreasing vertex order.
    owned: Vec<Owned>,
    /// The first sample on each of the chunk's triangles (mesh numbering).
    head: Vec<u32>,
    /// Each live triangle's rank among the chunk's live triangles (`NONE` for a removed one),
    /// and their number.
    rank: Vec<u32>,
    live: usize,
    collapses: u64,
    rejected: Rejected,
    bound_out2: f64,
}

/// A vertex a chunk owns: its mesh and chunk numbers, and the next sample of its list.
#[derive(Clone, Copy)]
struct Owned {
    v: u32,
    lv: u32,
    next: u32,
    /// Squared bound of its sample (0 for a vertex without one, as the input has it).
    d2: f32,
}

/// The first pass of the loop over `mesh` in chunks of about `chunk_triangles` triangles, or
/// in one piece when the mesh is smaller than two chunks or not closed (the cuts assume every
/// edge has its twin); returns the input's corner table and surface with the outcome. `s` must
/// not sample carefully (its edge midpoints are not chunked).
pub(crate) fn run(
    mesh: &Mesh,
    s: Settings,
    chunk_triangles: usize,
    progress: &dyn Progress,
) -> (Input, Outcome) {
    progress.phase("decimate: prepare", None);
    let n = mesh.triangles.len();
    let chunks = n / chunk_triangles.max(1);
    let table = Table::build(mesh);
    if chunks < 2 || s.careful || !table.is_closed() {
        let input = Input::with_table(mesh, table);
        let frozen = vec![false; mesh.positions.len()];
        let out = super::run(mesh, &input, s, &frozen, progress);
        return (input, out);
    }
    let cuts = cut(mesh, chunks);
    let bed_z = bed_plane(mesh, s);
    let bar = super::CollapseBar::start(progress, n as u64);
    let (input, pieces) = reduce_chunks(mesh, table, &cuts, s, bed_z, &bar);
    let (mut d, collapses, vmap) = Decimator::join(mesh, &input, s, bed_z, &cuts, pieces);
    let zone = |v: u32| cuts.zone[vmap[v as usize] as usize];
    let heap = d.rank_edges(|u, v| zone(u) || zone(v));
    let more = d.collapse_all(heap, &bar);
    bar.finish();
    let out = d.finish(collapses + more);
    (input, out)
}

/// Reduces every chunk (in parallel); returns the input, whose surface (for the joined loop
/// and the measure) is built beside the chunks, with the chunks' states in order.
fn reduce_chunks(
    mesh: &Mesh,
    table: Table,
    cuts: &Cuts,
    s: Settings,
    bed_z: Option<f32>,
    progress: &dyn Progress,
) -> (Input, Vec<Piece>) {
    // At most one workspace per thread is in use at a time; each goes back for the next chunk.
    let pool = Mutex::new(Vec::<Workspace>::new());
    let (surface, pieces) = rayon::join(
        || Surface::new(mesh, &table.opp),
        || {
            (0..cuts.starts.len() - 1)
                .into_par_iter()
                .map(|c| {
                    let take = pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
                    let mut ws = take.unwrap_or_else(|| Workspace::new(mesh.positions.len()));
                    let piece = reduce_chunk(mesh, &table, cuts, c, s, bed_z, &mut ws, progress);
                    pool.lock().unwrap_or_else(|e| e.into_inner()).push(ws);
                    piece
                })
                .collect()
        },
    );
    (Input { table, surface }, pieces)
}

/// What a chunk's loop needs only while it runs, kept for the next chunk on the same thread:
/// the queue's buckets, the input surface's records and the map from the mesh's vertices to
/// the chunk's. Fresh for every chunk, they were memory to allocate, grow and fill again and
/// again (growing the queue's buckets, `realloc` with its copies and page faults, alone took
/// about 7 % of the reference job's CPU samples; docs/decimate.md, session 18). Reuse changes
/// no result: the queue pops by cost and push order only, the surface's records are written
/// anew, and the map is `NONE` everywhere between chunks.
struct Workspace {
    queue: BucketQueue<Entry>,
    surface: Surface,
    /// `NONE` for every vertex of the mesh, but while a chunk numbers its vertices.
    local: Vec<u32>,
}

impl Workspace {
    fn new(vertices: usize) -> Self {
        Workspace {
            queue: BucketQueue::new(),
            surface: Surface::empty(),
            local: vec![NONE; vertices],
        }
    }
}

/// Cuts the triangle order into `chunks` ranges of equal size and marks the vertices at the
/// cuts, their neighbours and the next ring.
fn cut(mesh: &Mesh, chunks: usize) -> Cuts {
    let n = mesh.triangles.len();
    let nv = mesh.positions.len();
    let starts: Vec<u32> = (0..=chunks).map(|c| (c * n / chunks) as u32).collect();
    let mut first = vec![NONE; nv];
    let mut border = vec![false; nv];
    for c in 0..chunks {
        let range = starts[c] as usize..starts[c + 1] as usize;
        for &v in mesh.triangles[range].iter().flatten() {
            let f = &mut first[v as usize];
            if *f == NONE {
                *f = c as u32;
            } else if *f != c as u32 {
                border[v as usize] = true;
            }
        }
    }
    let frozen = grow(mesh, &border);
    let zone = grow(mesh, &frozen);
    Cuts {
        starts,
        owner: first,
        border,
        frozen,
        zone,
    }
}

/// `marked` and the neighbours of the marked vertices.
fn grow(mesh: &Mesh, marked: &[bool]) -> Vec<bool> {
    let mut out = marked.to_vec();
    for tri in &mesh.triangles {
        if tri.iter().any(|&v| marked[v as usize]) {
            for &v in tri {
                out[v as usize] = true;
            }
        }
    }
    out
}

/// Runs the loop on chunk `c` alone (its own corner table, input surface and samples) and
/// returns its state. (Every argument but `c` and `ws` is the same for all chunks; a struct
/// of them would only be unpacked again here.)
#[allow(clippy::too_many_arguments)]
fn reduce_chunk(
    mesh: &Mesh,
    table: &Table,
    cuts: &Cuts,
    c: usize,
    s: Settings,
    bed_z: Option<f32>,
    ws: &mut Workspace,
    progress: &dyn Progress,
) -> Piece {
    let (first, end) = (cuts.starts[c], cuts.starts[c + 1]);
    let local = &mut ws.local;
    let mut vmap = Vec::new();
    let triangles: Vec<[u32; 3]> = mesh.triangles[first as usize..end as usize]
        .iter()
        .map(|tri| {
            tri.map(|v| {
                let l = &mut local[v as usize];
                if *l == NONE {
                    *l = vmap.len() as u32;
                    vmap.push(v);
                }
                *l
            })
        })
        .collect();
    // The chunk's table from the mesh's (closed, or there would be no chunks).
    let sub_table = table.restricted(first..end, local, vmap.len());
    for &v in &vmap {
        local[v as usize] = NONE;
    }
    let sub = Mesh {
        positions: vmap.iter().map(|&v| mesh.positions[v as usize]).collect(),
        triangles,
    };
    let frozen: Vec<bool> = vmap.iter().map(|&v| cuts.frozen[v as usize]).collect();
    let mut surface = std::mem::replace(&mut ws.surface, Surface::empty());
    surface.rebuild(&sub, &sub_table.opp);
    let input = Input {
        table: sub_table,
        surface,
    };
    // Each chunk has its share of the target.
    let total = mesh.triangles.len() as f64;
    let s = Settings {
        target_triangles: (s.target_triangles as f64 * (end - first) as f64 / total) as usize,
        ..s
    };
    let mut d = Decimator::new(&sub, &input, s, &frozen, bed_z);
    // On its own core: ranked on it, then one collapse at a time (`greedy`), not in batches.
    d.rank_edges_here(&mut ws.queue);
    let collapses = d.collapse_greedy(&mut ws.queue, progress);
    ws.queue.clear();
    let piece = d.into_piece(first, vmap, &cuts.owner, c as u32, collapses);
    ws.surface = input.surface;
    piece
}

impl<'a> Decimator<'a> {
    /// The state the chunk's loop leaves, with its numbering, and the sample lists of the
    /// vertices it owns (chunk `c` in `owner`) as the joined state will hold them.
    fn into_piece(
        self,
        first: u32,
        vmap: Vec<u32>,
        owner: &[u32],
        c: u32,
        collapses: u64,
    ) -> Piece {
        // Each sample's triangle (the loop keeps lists per triangle, not a triangle per sample).
        let mut at = vec![NONE; self.sample.len()];
        for (t, &h) in self.head.iter().enumerate() {
            let mut pt = h;
            while pt != NONE {
                at[pt as usize] = t as u32;
                pt = self.sample[pt as usize].next;
            }
        }
        let mut owned: Vec<Owned> = vmap
            .iter()
            .enumerate()
            .filter(|&(_, &v)| owner[v as usize] == c)
            .map(|(lv, &v)| Owned {
                v,
                lv: lv as u32,
                next: NONE,
                d2: 0.0,
            })
            .collect();
        owned.sort_unstable_by_key(|o| o.v);
        // Pushed in increasing order, each list ends up in decreasing order.
        let mut head = vec![NONE; self.head.len()];
        for o in &mut owned {
            let t = at[o.lv as usize];
            if t != NONE {
                o.next = std::mem::replace(&mut head[t as usize], o.v);
                o.d2 = self.sample[o.lv as usize].d2;
            }
        }
        let mut live = 0;
        let rank = (0..self.head.len() as u32)
            .map(|t| {
                if !self.t.alive(t) {
                    return NONE;
                }
                live += 1;
                live as u32 - 1
            })
            .collect();
        Piece {
            first,
            vmap,
            rank,
            live,
            t: self.t,
            pos: self.pos,
            quad: self.quad,
            anchor: self.anchor,
            owned,
            head,
            collapses,
            rejected: self.rejected,
            bound_out2: self.bound_out2,
        }
    }

    /// The loop state over the whole mesh from the chunks' states, compacted: their live
    /// triangles, in the mesh's order, and the vertices they use, in the mesh's order, with
    /// their twins, positions, quadrics and anchors; at the cuts, whose triangles are unchanged,
    /// the input's twins and the feature flags and quadrics the whole mesh gives. The samples
    /// keep the mesh's numbering (input vertices), the anchors the input's triangles. Returns
    /// the chunks' collapses and each vertex's number in the mesh.
    ///
    /// Both renumberings keep the order, so the joined loop takes the collapses it would take
    /// on the state in the mesh's numbering, and the output is the same; but its arrays are
    /// about 6 % of the mesh's (the chunks removed 94 % of the triangles), not 190 MB of fresh
    /// memory to write on one core, and its ranking, loop and output pass see only them.
    fn join(
        mesh: &'a Mesh,
        input: &'a Input,
        s: Settings,
        bed_z: Option<f32>,
        cuts: &Cuts,
        pieces: Vec<Piece>,
    ) -> (Self, u64, Vec<u32>) {
        let nv = mesh.positions.len();
        let g = &input.table;
        let cos_feature = s.cos_feature;
        let normal = |f: u32| mesh.triangle_normal_f64(f as usize).normalize_or_zero();
        // Where each vertex is in the piece that owns it (the pieces' owned vertices are
        // disjoint but scattered over the numbering), and the live vertices' new numbers.
        let mut slot = vec![0u32; nv];
        for p in &pieces {
            for (i, o) in p.owned.iter().enumerate() {
                slot[o.v as usize] = i as u32;
            }
        }
        let owned = |v: usize| {
            let c = cuts.owner[v];
            (c != NONE).then(|| {
                let p = &pieces[c as usize];
                (p, p.owned[slot[v] as usize])
            })
        };
        let mut new_v = vec![NONE; nv];
        let mut vmap = Vec::new();
        for (v, id) in new_v.iter_mut().enumerate() {
            // A vertex on a cut keeps its triangles; one off the cuts lives while its chunk
            // left it a corner.
            if owned(v).is_some_and(|(p, o)| cuts.border[v] || p.t.out[o.lv as usize] != NONE) {
                *id = vmap.len() as u32;
                vmap.push(v as u32);
            }
        }
        // New triangle numbers: the pieces' live triangles in order.
        let offsets: Vec<u32> = pieces
            .iter()
            .scan(0, |at, p| {
                let o = *at;
                *at += p.live as u32;
                Some(o)
            })
            .collect();
        let nt = pieces.iter().map(|p| p.live).sum::<usize>();
        let piece_of = |f: u32| cuts.starts.partition_point(|&x| x <= f) - 1;
        // A half-edge of chunk `c` (`new_h`) or of the mesh (`global_h`) in the new numbering.
        let new_h = |c: usize, lh: u32| {
            let p = &pieces[c];
            3 * (offsets[c] + p.rank[(lh / 3) as usize]) + lh % 3
        };
        let global_h = |h: u32| {
            let c = piece_of(h / 3);
            new_h(c, h - 3 * pieces[c].first)
        };
        let mut vert = vec![0u32; 3 * nt];
        let mut opp = vec![0u32; 3 * nt];
        let mut feature = vec![false; 3 * nt];
        let mut head = vec![0u32; nt];
        let corners: Vec<usize> = offsets.iter().map(|&o| 3 * o as usize).collect();
        let firsts: Vec<usize> = offsets.iter().map(|&o| o as usize).collect();
        let slices = split_ranges(&mut vert, &corners)
            .zip(split_ranges(&mut opp, &corners))
            .zip(split_ranges(&mut feature, &corners))
            .zip(split_ranges(&mut head, &firsts));
        pieces
            .par_iter()
            .enumerate()
            .zip(slices.collect::<Vec<_>>())
            .for_each(|((c, p), (((vert, opp), feature), head))| {
                let h0 = 3 * p.first;
                let mut k = 0;
                for (lt, &r) in p.rank.iter().enumerate() {
                    if r == NONE {
                        continue;
                    }
                    head[r as usize] = p.head[lt];
                    for lh in 3 * lt..3 * lt + 3 {
                        vert[k] = new_v[p.vmap[p.t.vert[lh] as usize] as usize];
                        let lo = p.t.opp[lh];
                        if lo != NONE {
                            opp[k] = new_h(c, lo);
                            feature[k] = p.t.feature[lh];
                        } else {
                            // An edge along a cut (the input is closed): its triangles are
                            // unchanged.
                            let gh = h0 + lh as u32;
                            let o = g.opp[gh as usize];
                            opp[k] = global_h(o);
                            feature[k] = normal(gh / 3).dot(normal(o / 3)) < cos_feature;
                        }
                        k += 1;
                    }
                }
            });
        // Off the cuts, the owner's state; on them, the input's (their triangles are
        // unchanged) but the first chunk's anchor.
        let each = |f: &(dyn Fn(usize, &Piece, Owned) -> u32 + Sync)| -> Vec<u32> {
            vmap.par_iter()
                .map(|&v| {
                    let (p, o) = owned(v as usize).expect("a live vertex has an owner");
                    f(v as usize, p, o)
                })
                .collect()
        };
        let out = each(&|v, p, o| {
            if cuts.border[v] {
                global_h(g.out[v])
            } else {
                let lout = p.t.out[o.lv as usize];
                new_h(cuts.owner[v] as usize, lout)
            }
        });
        let anchor = each(&|_, p, o| match p.anchor[o.lv as usize] {
            NONE => NONE,
            lt => p.first + lt,
        });
        let open: Vec<bool> = vmap
            .par_iter()
            .map(|&v| match owned(v as usize) {
                Some((p, o)) if !cuts.border[v as usize] => p.t.open[o.lv as usize],
                _ => g.open[v as usize],
            })
            .collect();
        let pinned: Vec<bool> = vmap.iter().map(|&v| g.pinned[v as usize]).collect();
        let pos: Vec<Vec3> = vmap
            .par_iter()
            .map(|&v| match owned(v as usize) {
                Some((p, o)) if !cuts.border[v as usize] => p.pos[o.lv as usize],
                _ => mesh.positions[v as usize],
            })
            .collect();
        let sample: Vec<Sample> = (0..nv)
            .into_par_iter()
            .map(|v| {
                let (d2, next) = owned(v).map_or((0.0, NONE), |(_, o)| (o.d2, o.next));
                Sample {
                    p: mesh.positions[v],
                    d2,
                    next,
                }
            })
            .collect();
        let t = Table {
            vert,
            opp,
            out,
            feature,
            pinned,
            open,
        };
        // The quadrics of the vertices on the cuts are the whole mesh's, from their fans in
        // the joined table (whose triangles there are the mesh's, corners in the same order).
        let plane = |g: u32| {
            let f = 3 * (g / 3) as usize;
            face_plane([f, f + 1, f + 2].map(|k| pos[t.vert[k] as usize].as_dvec3()))
        };
        let quad: Vec<Quadric> = (0..vmap.len())
            .into_par_iter()
            .map_init(Vec::new, |fan, nv| {
                let v = vmap[nv] as usize;
                match owned(v) {
                    _ if cuts.border[v] => vertex_quadric(&t, &pos, nv as u32, fan, plane),
                    Some((p, o)) => p.quad[o.lv as usize],
                    None => unreachable!("a live vertex has an owner"),
                }
            })
            .collect();
        let (mut collapses, mut rejected, mut bound_out2) = (0, Rejected::default(), 0f64);
        for p in &pieces {
            collapses += p.collapses;
            add_rejected(&mut rejected, &p.rejected);
            bound_out2 = bound_out2.max(p.bound_out2);
        }
        drop(slot);
        drop(new_v);
        pieces.into_par_iter().for_each(drop);
        let state = LoopState {
            t,
            pos,
            quad,
            sample,
            head,
            anchor,
            live: nt,
            rejected,
            bound_out2,
        };
        let frozen = vec![false; vmap.len()];
        let d = Decimator::assemble(mesh, input, s, &frozen, bed_z, state);
        (d, collapses, vmap)
    }
}

/// `v` split at the given starts (the first one 0, the last slice to the end).
fn split_ranges<'s, T>(mut v: &'s mut [T], starts: &[usize]) -> impl Iterator<Item = &'s mut [T]> {
    let mut out = Vec::with_capacity(starts.len());
    let mut at = 0;
    for &next in starts.iter().skip(1) {
        let (head, tail) = v.split_at_mut(next - at);
        out.push(head);
        v = tail;
        at = next;
    }
    out.push(v);
    out.into_iter()
}

fn add_rejected(sum: &mut Rejected, r: &Rejected) {
    sum.link += r.link;
    sum.feature += r.feature;
    sum.bed += r.bed;
    sum.normal_flip += r.normal_flip;
    sum.fold += r.fold;
    sum.quality += r.quality;
    sum.tolerance_input += r.tolerance_input;
    sum.tolerance_output += r.tolerance_output;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::tests::{bumpy_sphere, run_for_test, settings_for_test};
    use solidtex_mesh::NoProgress;
    use solidtex_mesh::topology::analyze;

    /// Cut into 4 chunks, the pass keeps the tracked bound within its budget, the output
    /// within it by an independent measure, closed, and nearly as small as one loop over the
    /// whole mesh makes it; the vertices at the cuts, which no chunk may touch, are
    /// mostly gone, so the joined loop reduced around the cuts. (The debug build's checks of
    /// the joined state — every sample on a live triangle within its bound, every class
    /// current — run at the end of the pass.)
    #[test]
    fn chunks_reduce_like_one_loop() {
        let input = bumpy_sphere(128, 64);
        let side = Input::new(&input);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let whole = run_for_test(&input, &side, s);
        let n = input.triangles.len();
        let (_, out) = run(&input, s, n / 4, &NoProgress);
        assert!(out.bound <= 0.004 * (1.0 + 1e-6), "bound {}", out.bound);
        let h = crate::hausdorff(&out.mesh, &input, 0.01);
        assert!(h.a_to_b.max(h.b_to_a) <= 0.0045, "{h:?}");
        assert!(analyze(&out.mesh).watertight);
        let (a, b) = (out.mesh.triangles.len(), whole.mesh.triangles.len());
        assert!(a < n / 4, "{a} of {n} left");
        // The cuts cost about a triangle per vertex on them (on this small mesh a 10th of the
        // output; on the 2.2 M-triangle cube in 8 chunks, 0.08 %); without the joined loop's
        // collapses around them, 31 % more.
        assert!(a as f64 <= 1.12 * b as f64, "chunked {a}, one loop {b}");
        let cuts = cut(&input, 4);
        let at_cuts: std::collections::HashSet<[u32; 3]> = input
            .positions
            .iter()
            .zip(&cuts.border)
            .filter(|x| *x.1)
            .map(|(p, _)| p.to_array().map(f32::to_bits))
            .collect();
        let kept = out
            .mesh
            .positions
            .iter()
            .filter(|p| at_cuts.contains(&p.to_array().map(f32::to_bits)))
            .count();
        assert!(at_cuts.len() > 200, "{} vertices at cuts", at_cuts.len());
        assert!(
            4 * kept < at_cuts.len(),
            "{kept} of {} vertices at the cuts kept",
            at_cuts.len()
        );
    }

    /// The joined state, compacted, is a closed corner table in the mesh's order: every live
    /// half-edge's twin points back and runs the other way, every vertex's outgoing half-edge
    /// starts at it, the vertices on the cuts are where the input has them, every input sample
    /// is on one triangle within its bound and every class is current. Fails if a twin across a
    /// cut or inside a chunk, or a sample list, is renumbered wrongly.
    #[test]
    fn joined_state_is_a_consistent_table() {
        let input = bumpy_sphere(128, 64);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let cuts = cut(&input, 4);
        let bed_z = bed_plane(&input, s);
        let table = Table::build(&input);
        let (side, pieces) = reduce_chunks(&input, table, &cuts, s, bed_z, &NoProgress);
        let (d, collapses, vmap) = Decimator::join(&input, &side, s, bed_z, &cuts, pieces);
        assert!(collapses > 0);
        assert!(vmap.windows(2).all(|w| w[0] < w[1]), "order not kept");
        let t = &d.t;
        let nh = t.vert.len() as u32;
        assert_eq!(d.live as u32 * 3, nh);
        assert!(d.live < input.triangles.len() / 2, "{} live", d.live);
        for h in 0..nh {
            let o = t.opp[h as usize];
            assert_ne!(o, NONE, "half-edge {h} without a twin");
            assert_eq!(t.opp[o as usize], h);
            assert_eq!(t.vert[h as usize], t.target(o));
            assert_eq!(t.target(h), t.vert[o as usize]);
        }
        let mut on_cuts = 0;
        for (v, &gv) in vmap.iter().enumerate() {
            let h = t.out[v];
            assert_ne!(h, NONE);
            assert_eq!(t.vert[h as usize], v as u32);
            if cuts.border[gv as usize] {
                assert_eq!(d.pos[v], input.positions[gv as usize]);
                on_cuts += 1;
            }
        }
        assert!(on_cuts > 200, "{on_cuts} vertices on the cuts");
        assert!(d.samples_are_consistent());
        assert!(d.classes_are_current());
    }

    /// The chunks are cut by size, not by threads: one thread and three give the same output.
    #[test]
    fn chunked_output_does_not_depend_on_threads() {
        let input = bumpy_sphere(128, 64);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let n = input.triangles.len();
        let with = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| run(&input, s, n / 8, &NoProgress).1.mesh)
        };
        let (one, three) = (with(1), with(3));
        assert!(one.triangles.len() < n / 4);
        assert_eq!(one, three);
    }

    /// With a target count (the reference job runs to 35 % in about 60 chunks), each
    /// chunk stops at its share of the target: the pass ends within a triangle or two per chunk
    /// of the target, inside the budget by an independent measure, closed. Four chunks, so
    /// that the chunks, not the joined loop, do most of the collapses: fails if each chunk is
    /// given the whole target (10 404 left: the joined loop cannot reach it around the cuts)
    /// or none (4 552 left: the chunks go on below it).
    #[test]
    fn chunks_share_a_target_count() {
        let input = bumpy_sphere(128, 64);
        let n = input.triangles.len();
        let target = 35 * n / 100;
        let s = Settings {
            target_triangles: target,
            ..settings_for_test(0.004, 0.004, 0.02, false)
        };
        let chunks = 4;
        let (_, out) = run(&input, s, n / chunks, &NoProgress);
        let left = out.mesh.triangles.len();
        assert!(
            left.abs_diff(target) <= 2 * chunks,
            "{left} left, target {target}"
        );
        assert!(out.bound <= 0.004 * (1.0 + 1e-6), "bound {}", out.bound);
        let h = crate::hausdorff(&out.mesh, &input, 0.01);
        assert!(h.a_to_b.max(h.b_to_a) <= 0.0045, "{h:?}");
        assert!(analyze(&out.mesh).watertight);
    }

    /// An open mesh is not cut (the cuts assume every edge has its twin): the pass is the one
    /// loop's.
    #[test]
    fn open_meshes_run_in_one_piece() {
        let mut input = bumpy_sphere(128, 64);
        input.triangles.truncate(input.triangles.len() - 40);
        let side = Input::new(&input);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let n = input.triangles.len();
        let (_, chunked) = run(&input, s, n / 8, &NoProgress);
        assert_eq!(chunked.mesh, run_for_test(&input, &side, s).mesh);
    }
}
