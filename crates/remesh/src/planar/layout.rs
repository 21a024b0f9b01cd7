//! Global analysis for the planar fast path: planar patches, feature polylines cut into straight
//! runs, and every run subdivided once into points shared by the patches on both of its sides.
//!
//! Conformity is by construction: a run's points are computed once, from the run alone, and
//! both neighbouring patches refer to the same point ids, so the result is watertight without
//! any stitching.

use glam::DVec3;

use crate::surface::{NONE, Surface};

/// A straight piece of a feature polyline between two fixed points, subdivided evenly.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Run {
    /// `run_pts[start..start + count]`: global point ids from one end to the other.
    pub start: u32,
    pub count: u32,
    /// The run lies on the mesh boundary (one patch only).
    pub boundary: bool,
    /// The run has a curved (non-planar) patch on one side: its points then come from the
    /// iterative remesh of the curved part, not from this subdivision.
    pub interface: bool,
}

/// A patch: its plane (if planar) and the runs that bound it.
#[derive(Debug, Clone)]
pub(crate) struct Patch {
    /// All its triangles lie on the plane (`normal`, `offset`) to `tol`.
    pub planar: bool,
    /// Area, mm².
    pub area: f64,
    pub normal: DVec3,
    pub offset: f64,
    pub runs: Vec<u32>,
}

/// The whole input, ready to be meshed patch by patch.
#[derive(Debug)]
pub(crate) struct Layout {
    /// Global fixed points: every input vertex (corners and run ends keep their input position)
    /// followed by the run subdivision points.
    pub pos: Vec<DVec3>,
    pub runs: Vec<Run>,
    pub run_pts: Vec<u32>,
    pub patches: Vec<Patch>,
    /// Vertices with other than two feature edges, or two that turn by more than the feature
    /// angle (the same definition as the iterative path's corners).
    pub corners: usize,
    /// Distance within which points count as on a plane or on a straight line, mm.
    pub tol: f64,
    /// Patch of every input triangle.
    pub tri_patch: Vec<u32>,
}

impl Layout {
    /// `None` when a feature edge has a planar patch on both sides (a fin), or when some patch
    /// is curved and `curved_ok()` says the caller has no use for that (the curved input the
    /// default mode iterates: the rest of the analysis, runs and their points, is skipped):
    /// the fast path does not apply.
    pub fn analyse(
        s: &Surface,
        feature_angle_deg: f32,
        l: f64,
        curved_ok: impl FnOnce() -> bool,
    ) -> Option<Layout> {
        let tol = tolerance(s);
        let feature = feature_edges(s, feature_angle_deg);
        let (tri_patch, patches) = patches_and_planes(s, &feature, tol);
        if patches.iter().any(|p| !p.planar) && !curved_ok() {
            return None;
        }
        for (h, &f) in feature.iter().enumerate() {
            let o = s.opp[h];
            let p = tri_patch[h / 3];
            if f && o != NONE && p == tri_patch[o as usize / 3] && patches[p as usize].planar {
                return None;
            }
        }
        let mut layout = Layout {
            pos: s.pos.clone(),
            runs: Vec::new(),
            run_pts: Vec::new(),
            patches,
            corners: 0,
            tol,
            tri_patch,
        };
        let hrun = layout.trace_runs(s, &feature, feature_angle_deg, l);
        for (h, &f) in feature.iter().enumerate() {
            if f {
                let p = layout.tri_patch[h / 3] as usize;
                layout.patches[p].runs.push(hrun[h]);
                if !layout.patches[p].planar {
                    layout.runs[hrun[h] as usize].interface = true;
                }
            }
        }
        for p in &mut layout.patches {
            p.runs.sort_unstable();
            p.runs.dedup();
        }
        Some(layout)
    }

    pub fn run_points(&self, r: u32) -> &[u32] {
        let run = self.runs[r as usize];
        &self.run_pts[run.start as usize..(run.start + run.count) as usize]
    }

    /// Chains feature edges between fixed points, cuts the chains into straight runs and
    /// subdivides each run into `max(1, round(length / L))` equal segments. Returns the run of
    /// every feature half-edge.
    fn trace_runs(&mut self, s: &Surface, feature: &[bool], angle_deg: f32, l: f64) -> Vec<u32> {
        let n = s.pos.len();
        // Undirected feature edges, each once, as (a, b, half-edge).
        let edges: Vec<(u32, u32, u32)> = (0..feature.len() as u32)
            .filter(|&h| {
                let o = s.opp[h as usize];
                feature[h as usize] && (o == NONE || o > h)
            })
            .map(|h| {
                let (a, b) = s.edge(h);
                (a, b, h)
            })
            .collect();
        let mut off = vec![0u32; n + 1];
        for &(a, b, _) in &edges {
            off[a as usize + 1] += 1;
            off[b as usize + 1] += 1;
        }
        for v in 0..n {
            off[v + 1] += off[v];
        }
        let mut fill = off.clone();
        let mut adj = vec![0u32; off[n] as usize];
        for (i, &(a, b, _)) in edges.iter().enumerate() {
            for v in [a, b] {
                adj[fill[v as usize] as usize] = i as u32;
                fill[v as usize] += 1;
            }
        }
        let other = |e: u32, v: u32| {
            let (a, b, _) = edges[e as usize];
            if a == v { b } else { a }
        };
        let cos_turn = (angle_deg as f64).to_radians().cos();
        let fixed: Vec<bool> = (0..n as u32)
            .map(|v| {
                let around = &adj[off[v as usize] as usize..off[v as usize + 1] as usize];
                if around.len() != 2 {
                    return !around.is_empty();
                }
                let d = [around[0], around[1]]
                    .map(|e| (s.pos[other(e, v) as usize] - s.pos[v as usize]).normalize_or_zero());
                -d[0].dot(d[1]) < cos_turn
            })
            .collect();
        self.corners = fixed.iter().filter(|f| **f).count();
        let mut used = vec![false; edges.len()];
        let mut hrun = vec![NONE; feature.len()];
        let mut chain = Vec::new();
        let mut chain_edges = Vec::new();
        // Open chains from fixed points first, then closed loops from their first edge.
        let open = (0..n as u32)
            .filter(|&v| fixed[v as usize])
            .flat_map(|v| (off[v as usize]..off[v as usize + 1]).map(move |i| (v, i)))
            .map(|(v, i)| (v, adj[i as usize]));
        let closed = (0..edges.len() as u32).map(|e| (edges[e as usize].0, e));
        for (v0, e0) in open.chain(closed) {
            if used[e0 as usize] {
                continue;
            }
            chain.clear();
            chain_edges.clear();
            chain.push(v0);
            let (mut v, mut e) = (v0, e0);
            loop {
                used[e as usize] = true;
                chain_edges.push(e);
                let w = other(e, v);
                chain.push(w);
                if fixed[w as usize] || w == v0 {
                    break;
                }
                let around = &adj[off[w as usize] as usize..off[w as usize + 1] as usize];
                match around.iter().copied().find(|&g| !used[g as usize]) {
                    Some(g) => (v, e) = (w, g),
                    None => break,
                }
            }
            self.cut_chain(s, &chain, &chain_edges, &edges, l, &mut hrun);
        }
        hrun
    }

    /// Greedy straight runs along one chain (`chain[i]`–`chain[i + 1]` is edge
    /// `chain_edges[i]`): a run grows while every point it skips is within `tol` of its chord.
    fn cut_chain(
        &mut self,
        s: &Surface,
        chain: &[u32],
        chain_edges: &[u32],
        edges: &[(u32, u32, u32)],
        l: f64,
        hrun: &mut [u32],
    ) {
        let p = |i: usize| s.pos[chain[i] as usize];
        let mut i = 0;
        while i + 1 < chain.len() {
            let mut j = i + 1;
            while j + 1 < chain.len() && {
                let (a, b) = (p(i), p(j + 1));
                let axis = (b - a).normalize_or_zero();
                (i + 1..=j).all(|k| {
                    let d = p(k) - a;
                    axis != DVec3::ZERO
                        && axis.dot(d) > 0.0
                        && (d - axis * axis.dot(d)).length() <= self.tol
                })
            } {
                j += 1;
            }
            let id = self.runs.len() as u32;
            let (a, b) = (p(i), p(j));
            let segments = ((b - a).length() / l).round().max(1.0) as u32;
            let start = self.run_pts.len() as u32;
            self.run_pts.push(chain[i]);
            for k in 1..segments {
                self.run_pts.push(self.pos.len() as u32);
                self.pos.push(a + (b - a) * (k as f64 / segments as f64));
            }
            self.run_pts.push(chain[j]);
            let mut boundary = false;
            for &e in &chain_edges[i..j] {
                let h = edges[e as usize].2;
                hrun[h as usize] = id;
                let o = s.opp[h as usize];
                if o == NONE {
                    boundary = true;
                } else {
                    hrun[o as usize] = id;
                }
            }
            self.runs.push(Run {
                start,
                count: segments + 1,
                boundary,
                interface: false,
            });
            i = j;
        }
    }
}

/// Points within this distance of a plane (or a chord) count as on it: 1e-7 of the model's
/// size, but never below four f32 ulps of its largest coordinate (the input's own rounding).
fn tolerance(s: &Surface) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &s.pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let big = lo.abs().max(hi.abs()).max_element();
    (1e-7 * (hi - lo).length()).max(4.0 * f32::EPSILON as f64 * big)
}

/// Boundary edges and edges whose dihedral angle exceeds the feature angle (the rule of the
/// iterative path's analysis, so both paths see the same features).
fn feature_edges(s: &Surface, feature_angle_deg: f32) -> Vec<bool> {
    let normals: Vec<DVec3> = (0..s.tris.len() as u32)
        .map(|t| {
            let [a, b, c] = s.tri_pos(t);
            (b - a).cross(c - a)
        })
        .collect();
    let scale = normals.iter().map(|n| n.length()).fold(0.0, f64::max);
    let degenerate = |n: DVec3| n.length() <= 1e-12 * scale;
    let cos_limit = (feature_angle_deg as f64).to_radians().cos();
    (0..s.opp.len())
        .map(|h| {
            let o = s.opp[h];
            if o == NONE {
                return true;
            }
            let (n0, n1) = (normals[h / 3], normals[o as usize / 3]);
            !degenerate(n0) && !degenerate(n1) && n0.normalize().dot(n1.normalize()) < cos_limit
        })
        .collect()
}

/// Patches flood-filled across non-feature edges, each with its plane if it is planar to `tol`.
fn patches_and_planes(s: &Surface, feature: &[bool], tol: f64) -> (Vec<u32>, Vec<Patch>) {
    let nt = s.tris.len();
    let mut tri_patch = vec![NONE; nt];
    let mut patches = Vec::new();
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for seed in 0..nt {
        if tri_patch[seed] != NONE {
            continue;
        }
        let id = patches.len() as u32;
        tri_patch[seed] = id;
        stack.push(seed as u32);
        members.clear();
        while let Some(t) = stack.pop() {
            members.push(t);
            for k in 0..3 {
                let h = 3 * t as usize + k;
                let o = s.opp[h];
                if o != NONE && !feature[h] && tri_patch[o as usize / 3] == NONE {
                    tri_patch[o as usize / 3] = id;
                    stack.push(o / 3);
                }
            }
        }
        patches.push(plane_of(s, &members, tol));
    }
    (tri_patch, patches)
}

fn plane_of(s: &Surface, members: &[u32], tol: f64) -> Patch {
    let mut n = DVec3::ZERO;
    for &t in members {
        let [a, b, c] = s.tri_pos(t);
        n += (b - a).cross(c - a);
    }
    let area = 0.5
        * members
            .iter()
            .map(|&t| {
                let [a, b, c] = s.tri_pos(t);
                (b - a).cross(c - a).length()
            })
            .sum::<f64>();
    let curved = Patch {
        planar: false,
        area,
        normal: DVec3::ZERO,
        offset: 0.0,
        runs: Vec::new(),
    };
    let Some(n) = n.try_normalize() else {
        return curved;
    };
    let pts = || members.iter().flat_map(|&t| s.tri_pos(t));
    let d = pts().map(|p| n.dot(p)).sum::<f64>() / (3 * members.len()) as f64;
    if pts().any(|p| (n.dot(p) - d).abs() > tol) {
        return curved;
    }
    // Axis-aligned planes get their exact offset, so their points stay exactly on them.
    let d = if n.abs().max_element() == 1.0 {
        n.dot(s.pos[s.tris[members[0] as usize][0] as usize])
    } else {
        d
    };
    Patch {
        planar: true,
        area,
        normal: n,
        offset: d,
        runs: Vec::new(),
    }
}
