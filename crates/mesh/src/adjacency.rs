//! Reusable adjacency built from the flat triangle list in linear time: the undirected edge table
//! with the faces around each edge, per-vertex fan counts, connected components, and the
//! classification of degenerate triangles.
//!
//! Conventions: half-edge `h = 3·t + k` runs from corner `k` of triangle `t` to corner
//! `(k + 1) % 3`; corner `c = 3·t + k` is corner `k` of triangle `t`. Triangles with a repeated
//! vertex index have no well-defined edges and are left out of the edge table, fans and
//! components (as `validate.py` does); zero-area triangles with distinct indices are kept.

use rayon::prelude::*;

use crate::Mesh;
use crate::predicates::collinear;

/// Marker for "no edge / no label".
pub const NONE: u32 = u32::MAX;

/// Why a triangle is degenerate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Degeneracy {
    /// Two or three corners use the same vertex index.
    RepeatedVertex,
    /// Distinct vertices whose positions are exactly collinear (or coincide): zero area in exact
    /// arithmetic. A tiny but proper triangle is never classified so.
    ZeroArea,
}

/// Classifies triangle `t` of `mesh`; `None` for a proper triangle.
#[inline]
pub fn degeneracy(mesh: &Mesh, t: usize) -> Option<Degeneracy> {
    let [a, b, c] = mesh.triangles[t];
    if a == b || b == c || c == a {
        return Some(Degeneracy::RepeatedVertex);
    }
    let [p, q, r] = mesh.corners(t);
    collinear(p, q, r).then_some(Degeneracy::ZeroArea)
}

/// Whether triangle `t` has a repeated vertex index.
#[inline(always)]
pub(crate) fn has_repeated_vertex(tri: &[u32; 3]) -> bool {
    tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0]
}

/// One undirected edge and the half-edges on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// End vertices, `vertices[0] < vertices[1]`.
    pub vertices: [u32; 2],
    /// Start of this edge's half-edges in [`EdgeTable::halfedges`].
    pub first: u32,
    /// Number of half-edges (faces) on this edge: 1 open, 2 manifold, more non-manifold.
    pub count: u32,
}

/// The undirected edges of a mesh with their incident faces.
#[derive(Debug, Clone, Default)]
pub struct EdgeTable {
    /// Edges sorted by `(vertices[0], vertices[1])`.
    pub edges: Vec<Edge>,
    /// Half-edge ids grouped by edge (ascending within an edge).
    pub halfedges: Vec<u32>,
    /// Edge index of every half-edge id `3·t + k` ([`NONE`] for repeated-vertex triangles).
    pub edge_of_halfedge: Vec<u32>,
}

impl EdgeTable {
    /// The two half-edges `(h1, h2)` of every manifold edge (two triangles: `h1 / 3` and
    /// `h2 / 3`), in parallel.
    pub fn manifold_pairs(&self) -> impl ParallelIterator<Item = (u32, u32)> + '_ {
        self.edges.par_iter().filter(|e| e.count == 2).map(|e| {
            let i = e.first as usize;
            (self.halfedges[i], self.halfedges[i + 1])
        })
    }

    /// Builds the table with a counting sort by lower vertex, then small per-vertex sorts: linear
    /// in the mesh size for bounded valence.
    pub fn build(mesh: &Mesh) -> Self {
        let tris = &mesh.triangles;
        let nv = mesh.positions.len();
        let endpoints = |h: u32| {
            let t = &tris[(h / 3) as usize];
            let k = (h % 3) as usize;
            (t[k], t[(k + 1) % 3])
        };
        // Count half-edges per lower vertex, then place them (counting sort).
        let mut start = vec![0u32; nv + 1];
        for t in tris.iter().filter(|t| !has_repeated_vertex(t)) {
            for k in 0..3 {
                start[t[k].min(t[(k + 1) % 3]) as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut halfedges = vec![0u32; start[nv] as usize];
        for (t, tri) in tris.iter().enumerate() {
            if has_repeated_vertex(tri) {
                continue;
            }
            for k in 0..3 {
                let lo = tri[k].min(tri[(k + 1) % 3]) as usize;
                halfedges[fill[lo] as usize] = 3 * t as u32 + k as u32;
                fill[lo] += 1;
            }
        }
        drop(fill);
        // Within each vertex bucket, group by the upper vertex.
        let key = |h: u32| {
            let (a, b) = endpoints(h);
            ((a.max(b) as u64) << 32) | h as u64
        };
        let mut buckets: Vec<&mut [u32]> = Vec::with_capacity(nv);
        let mut rest: &mut [u32] = &mut halfedges;
        for v in 0..nv {
            let (b, r) = rest.split_at_mut((start[v + 1] - start[v]) as usize);
            buckets.push(b);
            rest = r;
        }
        buckets
            .par_iter_mut()
            .with_min_len(4096)
            .for_each(|b| b.sort_unstable_by_key(|&h| key(h)));
        drop(buckets);
        let mut edges = Vec::with_capacity(halfedges.len() / 2 + 1);
        let mut edge_of_halfedge = vec![NONE; 3 * tris.len()];
        let mut i = 0;
        while i < halfedges.len() {
            let (a, b) = endpoints(halfedges[i]);
            let (lo, hi) = (a.min(b), a.max(b));
            let mut j = i + 1;
            while j < halfedges.len() && {
                let (c, d) = endpoints(halfedges[j]);
                c.min(d) == lo && c.max(d) == hi
            } {
                j += 1;
            }
            let e = edges.len() as u32;
            for &h in &halfedges[i..j] {
                edge_of_halfedge[h as usize] = e;
            }
            edges.push(Edge {
                vertices: [lo, hi],
                first: i as u32,
                count: (j - i) as u32,
            });
            i = j;
        }
        EdgeTable {
            edges,
            halfedges,
            edge_of_halfedge,
        }
    }

    /// Number of edges.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// Whether there are no edges.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The half-edges on edge `e`.
    #[inline]
    pub fn halfedges_of(&self, e: u32) -> &[u32] {
        let edge = &self.edges[e as usize];
        &self.halfedges[edge.first as usize..(edge.first + edge.count) as usize]
    }

    /// The triangles on edge `e` (a triangle appears once per half-edge it has there).
    pub fn faces_of(&self, e: u32) -> impl Iterator<Item = u32> + '_ {
        self.halfedges_of(e).iter().map(|h| h / 3)
    }

    /// The other half-edge of a manifold edge (`None` if open, non-manifold or excluded).
    #[inline]
    pub fn opposite(&self, h: u32) -> Option<u32> {
        let e = self.edge_of_halfedge[h as usize];
        if e == NONE {
            return None;
        }
        match self.halfedges_of(e) {
            [x, y] => Some(if *x == h { *y } else { *x }),
            _ => None,
        }
    }
}

/// A union–find forest over `0..n` (path halving, union by index: deterministic roots, each
/// the smallest index of its set).
#[derive(Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    /// The root of `x`'s set.
    #[inline]
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let g = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = g;
            x = g;
        }
        x
    }

    /// Joins the sets of `a` and `b`.
    #[inline]
    pub fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            // The smaller index becomes the root.
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi as usize] = lo;
        }
    }
}

/// The triangles at each vertex, as a compressed list: those of vertex `v` are
/// `list[off[v]..off[v + 1]]`, in increasing order (a counting sort of the corners; a triangle
/// with a repeated vertex is listed at it twice).
pub fn vertex_triangles(nv: usize, tris: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
    let mut off = vec![0u32; nv + 1];
    for t in tris {
        for &v in t {
            off[v as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        off[v + 1] += off[v];
    }
    let mut fill = off.clone();
    let mut list = vec![0u32; off[nv] as usize];
    for (i, t) in tris.iter().enumerate() {
        for &v in t {
            list[fill[v as usize] as usize] = i as u32;
            fill[v as usize] += 1;
        }
    }
    (off, list)
}

/// Number of corner fans around each vertex: corners of one vertex are in the same fan when
/// their triangles are linked through manifold (2-face) edges at that vertex. A manifold vertex
/// has exactly one fan (closed or, on a boundary, open); 0 means unreferenced (or only used by
/// repeated-vertex triangles); more than one is a non-manifold ("bowtie") vertex. Corners across a
/// non-manifold edge are not linked, so the end vertices of such an edge count several fans.
pub fn vertex_fans(mesh: &Mesh, edges: &EdgeTable) -> Vec<u32> {
    let tris = &mesh.triangles;
    let mut uf = UnionFind::new(3 * tris.len());
    for e in &edges.edges {
        if e.count != 2 {
            continue;
        }
        let (h1, h2) = (
            edges.halfedges[e.first as usize],
            edges.halfedges[e.first as usize + 1],
        );
        let next = |h: u32| h - h % 3 + (h % 3 + 1) % 3;
        let vert = |c: u32| tris[(c / 3) as usize][(c % 3) as usize];
        let (from1, to1, from2, to2) = (h1, next(h1), h2, next(h2));
        if vert(from1) == vert(to2) {
            uf.union(from1, to2);
            uf.union(to1, from2);
        } else {
            uf.union(from1, from2);
            uf.union(to1, to2);
        }
    }
    let mut fans = vec![0u32; mesh.positions.len()];
    for (t, tri) in tris.iter().enumerate() {
        if has_repeated_vertex(tri) {
            continue;
        }
        for k in 0..3 {
            let c = 3 * t as u32 + k as u32;
            if uf.find(c) == c {
                fans[tri[k] as usize] += 1;
            }
        }
    }
    fans
}

/// Vertex-connected components (through triangles without a repeated vertex).
#[derive(Debug, Clone, Default)]
pub struct Components {
    /// Number of components.
    pub count: usize,
    /// Component of each vertex, numbered `0..count` in order of the lowest vertex index;
    /// [`NONE`] for vertices no proper triangle uses.
    pub vertex_label: Vec<u32>,
    /// Component of each triangle ([`NONE`] for repeated-vertex triangles).
    pub triangle_label: Vec<u32>,
}

/// Labels the vertex-connected components of `mesh`.
pub fn components(mesh: &Mesh) -> Components {
    let nv = mesh.positions.len();
    let mut uf = UnionFind::new(nv);
    let mut used = vec![false; nv];
    for t in mesh.triangles.iter().filter(|t| !has_repeated_vertex(t)) {
        uf.union(t[0], t[1]);
        uf.union(t[0], t[2]);
        for &v in t {
            used[v as usize] = true;
        }
    }
    let mut vertex_label = vec![NONE; nv];
    let mut count = 0u32;
    for v in 0..nv {
        if !used[v] {
            continue;
        }
        let r = uf.find(v as u32) as usize;
        // Roots are the smallest index of their set, so they are labelled before any member.
        if r == v {
            vertex_label[v] = count;
            count += 1;
        } else {
            vertex_label[v] = vertex_label[r];
        }
    }
    let triangle_label = mesh
        .triangles
        .iter()
        .map(|t| {
            if has_repeated_vertex(t) {
                NONE
            } else {
                vertex_label[t[0] as usize]
            }
        })
        .collect();
    Components {
        count: count as usize,
        vertex_label,
        triangle_label,
    }
}

/// Flat patches: triangles joined across manifold edges whose two triangles are exactly
/// coplanar (exact predicate), labelled by the smallest triangle index of the patch; every
/// triangle of one label lies in one plane (coplanarity through a shared edge of proper
/// triangles is transitive). Zero-area and repeated-vertex triangles get [`NONE`].
pub fn flat_patches(mesh: &Mesh, edges: &EdgeTable) -> Vec<u32> {
    patches_joined(mesh, edges, |t, opposite| {
        let [a, b, c] = mesh.corners(t as usize);
        crate::predicates::orient3d(a, b, c, mesh.positions[opposite as usize]) == 0
    })
}

/// Patches of proper triangles joined across the manifold edges where `joined(t1, v)` holds,
/// `v` being the vertex of the other triangle `t2` opposite the edge (tested in parallel; the
/// unions are sequential, so the labels are deterministic): each triangle is labelled by the
/// smallest triangle index of its patch, zero-area and repeated-vertex triangles by [`NONE`].
pub fn patches_joined(
    mesh: &Mesh,
    edges: &EdgeTable,
    joined: impl Fn(u32, u32) -> bool + Sync,
) -> Vec<u32> {
    let tris = &mesh.triangles;
    let proper: Vec<bool> = (0..tris.len())
        .into_par_iter()
        .map(|t| degeneracy(mesh, t).is_none())
        .collect();
    let joins: Vec<(u32, u32)> = edges
        .manifold_pairs()
        .filter_map(|(h1, h2)| {
            let (t1, t2) = (h1 / 3, h2 / 3);
            let opposite = tris[t2 as usize][((h2 % 3 + 2) % 3) as usize];
            (proper[t1 as usize] && proper[t2 as usize] && joined(t1, opposite)).then_some((t1, t2))
        })
        .collect();
    let mut uf = UnionFind::new(tris.len());
    for (a, b) in joins {
        uf.union(a, b);
    }
    (0..tris.len() as u32)
        .map(|t| if proper[t as usize] { uf.find(t) } else { NONE })
        .collect()
}
