//! The first pass on both cores: the mesh cut into chunks, ranges of its Morton-ordered
//! triangles (compact regions), each reduced alone by the same loop with the vertices on and
//! next to the cuts frozen, then joined into one loop state in which the collapses go on
//! around the cuts.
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
//! Measured on the 0.05 mm scales cube (2.2 M triangles, 8 chunks; docs/decimate.md, "Chunks,
//! session 11"): on two threads 22 % less wall time and 20 % less CPU than the batches alone,
//! 0.08 % more triangles; the joined loop takes 18 k collapses around the cuts.

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress};

use super::{
    Decimator, Input, LoopState, Outcome, Rejected, Sample, Settings, bed_plane, vertex_quadric,
};
use crate::quadric::Quadric;
use crate::table::{NONE, Table};

/// Where the mesh is cut: the chunks' triangle ranges and the vertices at the cuts.
struct Cuts {
    /// First triangle of each chunk, then the number of triangles.
    starts: Vec<u32>,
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
    /// Each vertex sample's triangle and squared bound (`NONE` for an unreferenced vertex).
    at: Vec<(u32, f32)>,
    collapses: u64,
    rejected: Rejected,
    bound_out2: f64,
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
    progress.phase("decimate: collapse", Some(n as u64));
    // The input's surface (for the joined loop and the measure) is built beside the chunks.
    let (input, pieces) = rayon::join(
        || Input::with_table(mesh, table),
        || {
            (0..chunks)
                .into_par_iter()
                .map(|c| reduce_chunk(mesh, &cuts, c, s, bed_z, progress))
                .collect::<Vec<Piece>>()
        },
    );
    let (mut d, collapses) = Decimator::join(mesh, &input, s, bed_z, &cuts, pieces);
    let heap = d.rank_edges(|u, v| cuts.zone[u as usize] || cuts.zone[v as usize]);
    let more = d.collapse_all(heap, progress);
    let out = d.finish(collapses + more);
    (input, out)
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
/// returns its state.
fn reduce_chunk(
    mesh: &Mesh,
    cuts: &Cuts,
    c: usize,
    s: Settings,
    bed_z: Option<f32>,
    progress: &dyn Progress,
) -> Piece {
    let (first, end) = (cuts.starts[c], cuts.starts[c + 1]);
    let mut local = vec![NONE; mesh.positions.len()];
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
    drop(local);
    let sub = Mesh {
        positions: vmap.iter().map(|&v| mesh.positions[v as usize]).collect(),
        triangles,
    };
    let frozen: Vec<bool> = vmap.iter().map(|&v| cuts.frozen[v as usize]).collect();
    let input = Input::new(&sub);
    // Each chunk has its share of the target.
    let total = mesh.triangles.len() as f64;
    let s = Settings {
        target_triangles: (s.target_triangles as f64 * (end - first) as f64 / total) as usize,
        ..s
    };
    let mut d = Decimator::new(&sub, &input, s, &frozen, bed_z);
    let heap = d.rank_edges(|_, _| true);
    let collapses = d.collapse_all(heap, progress);
    d.into_piece(first, vmap, collapses)
}

impl<'a> Decimator<'a> {
    /// The state the chunk's loop leaves, with its numbering.
    fn into_piece(self, first: u32, vmap: Vec<u32>, collapses: u64) -> Piece {
        let mut at = vec![(NONE, 0.0); self.sample.len()];
        for (t, &h) in self.head.iter().enumerate() {
            let mut pt = h;
            while pt != NONE {
                let sp = self.sample[pt as usize];
                at[pt as usize] = (t as u32, sp.d2);
                pt = sp.next;
            }
        }
        Piece {
            first,
            vmap,
            t: self.t,
            pos: self.pos,
            quad: self.quad,
            anchor: self.anchor,
            at,
            collapses,
            rejected: self.rejected,
            bound_out2: self.bound_out2,
        }
    }

    /// The loop state over the whole mesh from the chunks' states: their triangles, twins,
    /// positions, quadrics and samples in the mesh's numbering; at the cuts, whose triangles are
    /// unchanged, the input's twins and the feature flags and quadrics the whole mesh gives.
    /// Returns the chunks' collapses too.
    fn join(
        mesh: &'a Mesh,
        input: &'a Input,
        s: Settings,
        bed_z: Option<f32>,
        cuts: &Cuts,
        pieces: Vec<Piece>,
    ) -> (Self, u64) {
        let (nv, nh) = (mesh.positions.len(), 3 * mesh.triangles.len());
        let g = &input.table;
        let mut t = Table {
            vert: vec![NONE; nh],
            opp: vec![NONE; nh],
            out: g.out.clone(),
            feature: vec![false; nh],
            pinned: g.pinned.clone(),
            open: g.open.clone(),
        };
        let mut pos = mesh.positions.clone();
        let mut quad = vec![Quadric::default(); nv];
        let mut anchor = vec![NONE; nv];
        let mut at = vec![(NONE, 0f32); nv];
        let (mut collapses, mut rejected, mut bound_out2) = (0, Rejected::default(), 0f64);
        let cos_feature = s.cos_feature;
        let normal = |f: u32| mesh.triangle_normal_f64(f as usize).normalize_or_zero();
        // Half-edges: each piece fills its own range of triangles (in parallel).
        let ranges: Vec<usize> = pieces.iter().map(|p| 3 * p.first as usize).collect();
        let slices = split_ranges(&mut t.vert, &ranges)
            .zip(split_ranges(&mut t.opp, &ranges))
            .zip(split_ranges(&mut t.feature, &ranges));
        pieces.par_iter().zip(slices.collect::<Vec<_>>()).for_each(
            |(p, ((vert, opp), feature))| {
                let h0 = 3 * p.first;
                for (lh, &lv) in p.t.vert.iter().enumerate() {
                    if lv == NONE {
                        continue;
                    }
                    vert[lh] = p.vmap[lv as usize];
                    let lo = p.t.opp[lh];
                    if lo != NONE {
                        opp[lh] = h0 + lo;
                        feature[lh] = p.t.feature[lh];
                    } else {
                        // An edge along a cut (the input is closed): its triangles are unchanged.
                        let gh = h0 + lh as u32;
                        let o = g.opp[gh as usize];
                        opp[lh] = o;
                        feature[lh] = normal(gh / 3).dot(normal(o / 3)) < cos_feature;
                    }
                }
            },
        );
        // Vertices: in the order of the pieces, so a vertex at a cut gets the first one's
        // sample and anchor.
        for p in pieces {
            let h0 = 3 * p.first;
            let tri = |lt: u32| if lt == NONE { NONE } else { p.first + lt };
            for (lv, &v) in p.vmap.iter().enumerate() {
                let v = v as usize;
                if anchor[v] == NONE {
                    anchor[v] = tri(p.anchor[lv]);
                }
                if at[v].0 == NONE && p.at[lv].0 != NONE {
                    at[v] = (tri(p.at[lv].0), p.at[lv].1);
                }
                if cuts.border[v] {
                    continue;
                }
                pos[v] = p.pos[lv];
                quad[v] = p.quad[lv];
                anchor[v] = tri(p.anchor[lv]);
                let lout = p.t.out[lv];
                t.out[v] = if lout == NONE { NONE } else { h0 + lout };
                t.open[v] = p.t.open[lv];
            }
            collapses += p.collapses;
            add_rejected(&mut rejected, &p.rejected);
            bound_out2 = bound_out2.max(p.bound_out2);
        }
        let quad_at_cuts: Vec<(usize, Quadric)> = (0..nv)
            .into_par_iter()
            .filter(|&v| cuts.border[v])
            .map_init(Vec::new, |fan, v| {
                (v, vertex_quadric(&t, &pos, v as u32, fan))
            })
            .collect();
        for (v, q) in quad_at_cuts {
            quad[v] = q;
        }
        let mut head = vec![NONE; mesh.triangles.len()];
        let sample = (0..nv)
            .map(|v| {
                let (f, d2) = at[v];
                let mut next = NONE;
                if f != NONE {
                    next = head[f as usize];
                    head[f as usize] = v as u32;
                }
                Sample {
                    p: mesh.positions[v],
                    d2,
                    next,
                }
            })
            .collect();
        let live = (0..mesh.triangles.len() as u32)
            .filter(|&f| t.alive(f))
            .count();
        let state = LoopState {
            t,
            pos,
            quad,
            sample,
            head,
            anchor,
            live,
            rejected,
            bound_out2,
        };
        let frozen = vec![false; nv];
        let d = Decimator::assemble(mesh, input, s, &frozen, bed_z, state);
        (d, collapses)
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
    use crate::collapse::tests::{run_for_test, settings_for_test};
    use solidtex_mesh::NoProgress;
    use solidtex_mesh::order::spatially_ordered;
    use solidtex_mesh::primitives::uv_sphere;
    use solidtex_mesh::topology::analyze;

    /// A bumpy sphere in Morton order (as the stage gives it to the loop).
    fn bumpy_sphere() -> Mesh {
        let mut m = uv_sphere(glam::Vec3::ZERO, 2.0, 128, 64);
        m.transform_positions(|p| p * (1.0 + 0.004 * (7.0 * p.x).sin() * (5.0 * p.y).cos()));
        spatially_ordered(&m)
    }

    /// Cut into 4 chunks, the pass keeps the tracked bound within its budget, the output
    /// within it by an independent measure, closed, and nearly as small as one loop over the
    /// whole mesh makes it; the vertices at the cuts, which no chunk may touch, are
    /// mostly gone, so the joined loop reduced around the cuts. (The debug build's checks of
    /// the joined state — every sample on a live triangle within its bound, every class
    /// current — run at the end of the pass.)
    #[test]
    fn chunks_reduce_like_one_loop() {
        let input = bumpy_sphere();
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

    /// The chunks are cut by size, not by threads: one thread and three give the same output.
    #[test]
    fn chunked_output_does_not_depend_on_threads() {
        let input = bumpy_sphere();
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

    /// An open mesh is not cut (the cuts assume every edge has its twin): the pass is the one
    /// loop's.
    #[test]
    fn open_meshes_run_in_one_piece() {
        let mut input = bumpy_sphere();
        input.triangles.truncate(input.triangles.len() - 40);
        let side = Input::new(&input);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let n = input.triangles.len();
        let (_, chunked) = run(&input, s, n / 8, &NoProgress);
        assert_eq!(chunked.mesh, run_for_test(&input, &side, s).mesh);
    }
}
