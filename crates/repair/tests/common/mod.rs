//! Independent checks for the repair tests: brute-force edge counting, degeneracy by the
//! checker's rule, STL reading with stl_io. Nothing here uses the code under test.
#![allow(dead_code)]

use std::collections::HashMap;

use solidtex_mesh::{Mesh, Vec3};

/// Every directed edge occurs exactly once and its reverse exactly once: closed, edge-manifold
/// and consistently oriented.
pub fn closed_and_consistent(m: &Mesh) -> bool {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    directed
        .iter()
        .all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
}

/// Number of undirected edges used by exactly one triangle.
pub fn open_edges(m: &Mesh) -> usize {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    count.values().filter(|&&n| n == 1).count()
}

/// Triangles that repeat a vertex or whose area is at most `1e-12 · diag²` (validate.py's rule).
pub fn degenerate_count(m: &Mesh) -> usize {
    let d = m.bounding_box().size().as_dvec3().length();
    (0..m.triangle_count())
        .filter(|&t| {
            let [a, b, c] = m.triangles[t];
            a == b || b == c || a == c || 0.5 * m.triangle_normal_f64(t).length() <= 1e-12 * d * d
        })
        .count()
}

/// Triangles with the same vertex set as an earlier one.
pub fn duplicate_count(m: &Mesh) -> usize {
    let mut seen = std::collections::HashSet::new();
    m.triangles
        .iter()
        .filter(|t| {
            let mut s = **t;
            s.sort_unstable();
            !seen.insert(s)
        })
        .count()
}

/// Whether no position is unused.
pub fn all_vertices_referenced(m: &Mesh) -> bool {
    let mut used = vec![false; m.vertex_count()];
    for t in &m.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    used.iter().all(|&u| u)
}

/// Reads an STL with stl_io (an independent reader).
pub fn read_stl(path: &std::path::Path) -> Mesh {
    let mut f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let m = stl_io::read_stl(&mut f).unwrap();
    Mesh::new(
        m.vertices.iter().map(|v| Vec3::from(v.0)).collect(),
        m.faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect(),
    )
}

/// Path of a shared model (`shared/` lies beside the repository).
pub fn shared_model(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/models")
        .join(name)
}

// Fixtures shared by the defect and hole tests.

use solidtex_mesh::{NoProgress, primitives};
use solidtex_repair::{RepairError, RepairParams, RepairReport, repair};

pub fn cube() -> Mesh {
    primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 4)
}

pub fn run(m: &Mesh) -> Result<(Mesh, RepairReport), RepairError> {
    repair(m, &RepairParams::default(), &NoProgress)
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The make_fixtures.py degenerate case: edge a–b of one triangle split at `m`, plus the cap
/// `(m, a, b)` which keeps the mesh closed.
pub fn cap_at(f: f32) -> Mesh {
    let mut m = cube();
    let [a, b, c] = m.triangles[0];
    let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
    let mid = m.positions.len() as u32;
    m.positions.push(pa + (pb - pa) * f);
    m.triangles.remove(0);
    m.triangles.extend([[a, mid, c], [mid, b, c], [mid, a, b]]);
    m
}

/// The output's triangle count as the report accounts for it (audit17 E7): the input's, less the
/// triangles deleted (repeated vertex, duplicates, edge collapses), plus the hole patches and
/// the self-intersection removal's net change. Flips change no count.
pub fn accounted_triangles(r: &RepairReport) -> i64 {
    let patches: usize = r.holes_filled.iter().map(|h| h.triangles).sum();
    let untangled = r
        .self_intersections_removed
        .as_ref()
        .map_or(0, |s| s.triangles_added as i64 - s.triangles_removed as i64);
    r.triangles_in as i64
        - r.repeated_vertex_triangles as i64
        - r.duplicates_removed as i64
        - r.triangles_removed_by_collapses as i64
        + patches as i64
        + untangled
}
