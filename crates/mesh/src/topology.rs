//! Topology analysis: the serialisable [`Topology`] report of a mesh, computed in linear time
//! from the pieces in [`crate::adjacency`].
//!
//! Definitions (they match `validate.py` where it has them):
//! - **open edge**: used by one triangle; **manifold**: two; **non-manifold**: three or more.
//!   `watertight` = no open and no non-manifold edge.
//! - **inconsistent edge**: a manifold edge whose two triangles run along it in the same
//!   direction (one of them is flipped). `consistently_oriented` = none.
//! - **non-manifold vertex**: a vertex whose corners form more than one fan
//!   ([`vertex_fans`](crate::adjacency::vertex_fans)).
//! - **degenerate triangle**: a repeated vertex index, or (near-)zero area: an area of at most
//!   [`degenerate_area_threshold`] (`1e-12 · d²`, d the bounding-box diagonal: the rule of
//!   `validate.py` and of `repair`), which includes every exactly collinear triangle
//!   ([`predicates::collinear`](crate::predicates::collinear)). A sliver that thin prints as
//!   nothing, and any `f32` transform of the mesh can turn it over (a translate by 10 mm made
//!   one cross its neighbours, audit18 F3). Repeated-vertex triangles are left out of every
//!   edge, fan and component count; near-zero-area ones are counted like proper triangles there
//!   (the self-intersection scan skips only the exactly flat ones).
//! - **duplicate triangle**: same vertex set as an earlier triangle (any order or winding); the
//!   count is the number of such later copies.
//! - **components**: vertex-connected. Per component: Euler characteristic `V − E + F`, and where
//!   the component is closed, vertex-manifold and consistently oriented, its genus
//!   `(2 − χ) / 2`.

use glam::Vec3;
use serde::Serialize;

use crate::Mesh;
use crate::adjacency::{self, EdgeTable, NONE, has_repeated_vertex};
use crate::extent::MAX_EXTENT_MM;

/// A triangle is degenerate when its area is at most this fraction of the square of the
/// bounding-box diagonal: `validate.py`'s rule (its `--area-eps` default) and the default of
/// `repair`'s `degenerate_area_ratio`, so that `check`, `repair` and `validate.py` agree.
pub const DEGENERATE_AREA_RATIO: f64 = 1e-12;

/// The largest area (mm²) of a degenerate triangle: `ratio · d²`, `d` the diagonal of the
/// bounding box of the finite vertices that `triangles` use (0 when there are none). `check`
/// uses [`DEGENERATE_AREA_RATIO`]; `repair` its `degenerate_area_ratio`.
///
/// `d` is capped at the diagonal of a cube [`MAX_EXTENT_MM`] across: a larger box is a corrupt
/// coordinate or the wrong units, which `check` names as such ([`crate::extent`]) and `repair`
/// refuses before this rule; its own diagonal would call every triangle flat (a cube with one
/// corner at 1e30 gave a threshold of 3e48 mm² and twelve "degenerate" triangles of 200 mm²).
///
/// # Panics
/// If a triangle index is out of range for `positions`.
pub fn degenerate_area_threshold(positions: &[Vec3], triangles: &[[u32; 3]], ratio: f64) -> f64 {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &v in triangles.iter().flatten() {
        let p = positions[v as usize];
        if p.is_finite() {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    if lo.x <= hi.x {
        let cap = 3.0 * MAX_EXTENT_MM * MAX_EXTENT_MM;
        ratio * lo.as_dvec3().distance_squared(hi.as_dvec3()).min(cap)
    } else {
        0.0
    }
}

/// Twice the area of triangle `t` (the length of its corners' cross product), in `f64` from the
/// `f32` corners: the quantity `validate.py` and `repair` compare.
#[inline]
pub fn doubled_area(mesh: &Mesh, t: usize) -> f64 {
    let [a, b, c] = mesh.corners_f64(t);
    (b - a).cross(c - a).length()
}

/// At most this many components are listed in [`Topology::component_info`].
pub const MAX_COMPONENT_DETAILS: usize = 1000;

/// Topology and validity counts of a mesh.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Topology {
    /// Number of triangles.
    pub triangles: usize,
    /// Number of vertices (including unreferenced ones).
    pub vertices: usize,
    /// Number of undirected edges.
    pub edges: usize,
    /// Edges used by exactly one triangle.
    pub open_edges: usize,
    /// Edges used by exactly two triangles.
    pub manifold_edges: usize,
    /// Edges used by three or more triangles.
    pub non_manifold_edges: usize,
    /// Vertices with more than one fan of triangles.
    pub non_manifold_vertices: usize,
    /// Manifold edges whose two triangles disagree in winding.
    pub inconsistent_edges: usize,
    /// Number of vertex-connected components.
    pub components: usize,
    /// Degenerate triangles (repeated vertex + zero area).
    pub degenerate_triangles: usize,
    /// Triangles with a repeated vertex index.
    pub repeated_vertex_triangles: usize,
    /// Triangles with distinct vertices and an area of at most
    /// [`degenerate_area_threshold`](Topology::degenerate_area_threshold) (or exactly zero).
    pub zero_area_triangles: usize,
    /// The area (mm²) at or below which a triangle counts as zero-area:
    /// [`DEGENERATE_AREA_RATIO`] · (bounding-box diagonal)².
    pub degenerate_area_threshold: f64,
    /// Later copies of a triangle with the same vertex set.
    pub duplicate_triangles: usize,
    /// Vertices no triangle uses.
    pub unreferenced_vertices: usize,
    /// No open and no non-manifold edges.
    pub watertight: bool,
    /// No non-manifold edges.
    pub edge_manifold: bool,
    /// No non-manifold vertices.
    pub vertex_manifold: bool,
    /// No inconsistent edges.
    pub consistently_oriented: bool,
    /// `V − E + F` of the whole mesh (referenced vertices, proper triangles).
    pub euler_characteristic: i64,
    /// The first [`MAX_COMPONENT_DETAILS`] components, in order of their lowest vertex index.
    pub component_info: Vec<ComponentInfo>,
    /// Where the first defect of each kind is, for messages.
    pub first: FirstDefects,
}

/// One connected component.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ComponentInfo {
    /// Triangles (without repeated-vertex ones).
    pub triangles: usize,
    /// Vertices.
    pub vertices: usize,
    /// Edges.
    pub edges: usize,
    /// Open edges.
    pub open_edges: usize,
    /// `V − E + F`.
    pub euler_characteristic: i64,
    /// No open or non-manifold edges.
    pub closed: bool,
    /// `(2 − χ) / 2` when closed, vertex-manifold and consistently oriented.
    pub genus: Option<i64>,
    /// Signed volume in mm³ (positive when a closed shell faces outwards).
    pub signed_volume: f64,
    /// Area in mm².
    pub area: f64,
}

/// Location of the first defect of each kind (lowest index), if any.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FirstDefects {
    /// First open edge (its vertices).
    pub open_edge: Option<[u32; 2]>,
    /// First non-manifold edge.
    pub non_manifold_edge: Option<[u32; 2]>,
    /// First non-manifold vertex.
    pub non_manifold_vertex: Option<u32>,
    /// First inconsistently wound edge.
    pub inconsistent_edge: Option<[u32; 2]>,
    /// First degenerate triangle (of either kind).
    pub degenerate_triangle: Option<u32>,
    /// First zero-area triangle (distinct vertices) and its area in mm².
    pub zero_area_triangle: Option<(u32, f64)>,
    /// First duplicate triangle (a later copy).
    pub duplicate_triangle: Option<u32>,
}

/// Analyses `mesh`. Linear time and memory (counting sort of the half-edges, union–find).
///
/// # Panics
/// If a triangle index is out of range for `mesh.positions`.
pub fn analyze(mesh: &Mesh) -> Topology {
    let edges = EdgeTable::build(mesh);
    analyze_with(mesh, &edges)
}

/// [`analyze`] reusing an already built [`EdgeTable`] of `mesh`.
pub fn analyze_with(mesh: &Mesh, edges: &EdgeTable) -> Topology {
    let tris = &mesh.triangles;
    let mut r = Topology {
        triangles: tris.len(),
        vertices: mesh.positions.len(),
        ..Default::default()
    };

    // Pass 1: degenerate triangles: twice the area against twice the threshold.
    r.degenerate_area_threshold =
        degenerate_area_threshold(&mesh.positions, tris, DEGENERATE_AREA_RATIO);
    let area2_max = 2.0 * r.degenerate_area_threshold;
    for (t, tri) in tris.iter().enumerate() {
        if has_repeated_vertex(tri) {
            r.repeated_vertex_triangles += 1;
        } else {
            let area2 = doubled_area(mesh, t);
            // This also catches every exactly flat triangle (`predicates::collinear`): for
            // collinear corners the `f64` cross product is zero up to a rounding error of a few
            // ε·d² (ε = 2.2e-16), far below 2e-12·d², and exactly zero for a box of no extent.
            let flat = area2 <= area2_max;
            if !flat {
                continue;
            }
            r.zero_area_triangles += 1;
            r.first
                .zero_area_triangle
                .get_or_insert((t as u32, 0.5 * area2));
        }
        r.first.degenerate_triangle.get_or_insert(t as u32);
    }
    r.degenerate_triangles = r.repeated_vertex_triangles + r.zero_area_triangles;

    // Pass 2: edge multiplicities and winding.
    r.edges = edges.len();
    for e in &edges.edges {
        match e.count {
            1 => {
                r.open_edges += 1;
                r.first.open_edge.get_or_insert(e.vertices);
            }
            2 => {
                r.manifold_edges += 1;
                let h = edges.halfedges[e.first as usize];
                let g = edges.halfedges[e.first as usize + 1];
                if halfedge_from(mesh, h) == halfedge_from(mesh, g) {
                    r.inconsistent_edges += 1;
                    r.first.inconsistent_edge.get_or_insert(e.vertices);
                }
            }
            _ => {
                r.non_manifold_edges += 1;
                r.first.non_manifold_edge.get_or_insert(e.vertices);
            }
        }
    }
    r.watertight = r.open_edges == 0 && r.non_manifold_edges == 0;
    r.edge_manifold = r.non_manifold_edges == 0;
    r.consistently_oriented = r.inconsistent_edges == 0;

    // Pass 3: duplicates, found among the triangles sharing each triangle's first edge.
    for (t, tri) in tris.iter().enumerate() {
        let e = edges.edge_of_halfedge[3 * t];
        if e == NONE {
            continue;
        }
        let key = sorted(*tri);
        if edges
            .faces_of(e)
            .any(|u| (u as usize) < t && sorted(tris[u as usize]) == key)
        {
            r.duplicate_triangles += 1;
            r.first.duplicate_triangle.get_or_insert(t as u32);
        }
    }

    // Pass 4: vertex fans.
    let fans = adjacency::vertex_fans(mesh, edges);
    for (v, &f) in fans.iter().enumerate() {
        if f > 1 {
            r.non_manifold_vertices += 1;
            r.first.non_manifold_vertex.get_or_insert(v as u32);
        }
    }
    r.vertex_manifold = r.non_manifold_vertices == 0;
    let mut referenced = vec![false; mesh.positions.len()];
    for t in tris {
        for &v in t {
            referenced[v as usize] = true;
        }
    }
    r.unreferenced_vertices = referenced.iter().filter(|&&u| !u).count();

    // Pass 5: components and their Euler characteristic, volume, area.
    let comps = adjacency::components(mesh);
    r.components = comps.count;
    r.component_info = component_details(mesh, edges, &comps, &fans);
    let used_vertices = comps.vertex_label.iter().filter(|&&l| l != NONE).count() as i64;
    let proper = (tris.len() - r.repeated_vertex_triangles) as i64;
    r.euler_characteristic = used_vertices - edges.len() as i64 + proper;
    r
}

/// The vertex a half-edge starts at.
#[inline]
fn halfedge_from(mesh: &Mesh, h: u32) -> u32 {
    mesh.triangles[(h / 3) as usize][(h % 3) as usize]
}

#[inline]
fn sorted(mut t: [u32; 3]) -> [u32; 3] {
    t.sort_unstable();
    t
}

fn component_details(
    mesh: &Mesh,
    edges: &EdgeTable,
    comps: &adjacency::Components,
    fans: &[u32],
) -> Vec<ComponentInfo> {
    let n = comps.count.min(MAX_COMPONENT_DETAILS);
    let mut info = vec![ComponentInfo::default(); n];
    // Per component: non-manifold edges, and any defect that makes the genus meaningless.
    let mut non_manifold = vec![0usize; n];
    let mut bad = vec![false; n];
    let o = mesh.volume_origin();
    for (t, &l) in comps.triangle_label.iter().enumerate() {
        if (l as usize) < n {
            let c = &mut info[l as usize];
            c.triangles += 1;
            let [a, b, d] = mesh.corners_f64(t).map(|p| p - o);
            c.signed_volume += a.dot(b.cross(d)) / 6.0;
            c.area += 0.5 * (b - a).cross(d - a).length();
        }
    }
    for (v, &l) in comps.vertex_label.iter().enumerate() {
        if (l as usize) < n {
            info[l as usize].vertices += 1;
            bad[l as usize] |= fans[v] > 1;
        }
    }
    for e in &edges.edges {
        let l = comps.vertex_label[e.vertices[0] as usize] as usize;
        if l < n {
            let c = &mut info[l];
            c.edges += 1;
            c.open_edges += (e.count == 1) as usize;
            non_manifold[l] += (e.count > 2) as usize;
            let h = edges.halfedges[e.first as usize];
            bad[l] |= e.count == 2
                && halfedge_from(mesh, h)
                    == halfedge_from(mesh, edges.halfedges[e.first as usize + 1]);
        }
    }
    for (l, c) in info.iter_mut().enumerate() {
        c.euler_characteristic = c.vertices as i64 - c.edges as i64 + c.triangles as i64;
        c.closed = c.open_edges == 0 && non_manifold[l] == 0;
        c.genus = (c.closed && !bad[l] && c.euler_characteristic % 2 == 0)
            .then(|| (2 - c.euler_characteristic) / 2);
    }
    info
}
