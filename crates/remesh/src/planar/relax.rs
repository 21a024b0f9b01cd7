//! Tangential relaxation of the seam band: the lattice is perfect inside, the rows next to the
//! boundary are not (the boundary points are spaced by their runs, not by the lattice). The
//! vertices within two rings of the boundary move to the area-weighted centroid of their
//! one-ring (as in the iterative path's relaxation), then the patch is re-triangulated
//! (constrained Delaunay again), for a few rounds. Boundary points never move.

use glam::DVec2;
use solidtex_mesh::adjacency::vertex_triangles;

use super::patch::triangulate;

/// Relaxes the band of interior vertices (ids `>= nb`) near the boundary of the 2-D patch mesh
/// `pts`/`tris`, re-triangulating after every round; `None` if a re-triangulation fails, or if
/// a vertex marked in `on_outline` (the core's outline, whose triangles are not all in `tris`;
/// empty: none) is within the two rings.
pub(crate) fn relax_band(
    pts: &mut [DVec2],
    tris: &mut Vec<[u32; 3]>,
    nb: usize,
    rounds: u32,
    constraints: &[[usize; 2]],
    on_outline: &[bool],
) -> Option<()> {
    let n = pts.len();
    for _ in 0..rounds {
        let (off, list) = vertex_triangles(n, tris);
        // Ring 0: boundary; rings 1 and 2: interior vertices sharing a triangle with the ring
        // before.
        let mut ring = vec![u8::MAX; n];
        ring[..nb].fill(0);
        for r in 1..=2u8 {
            for t in tris.iter() {
                if t.iter().any(|&v| ring[v as usize] == r - 1) {
                    for &v in t {
                        if ring[v as usize] == u8::MAX {
                            ring[v as usize] = r;
                        }
                    }
                }
            }
        }
        if (nb..n).any(|v| ring[v] <= 2 && on_outline.get(v).copied().unwrap_or(false)) {
            return None;
        }
        let moved: Vec<(usize, DVec2)> = (nb..n)
            .filter(|&v| ring[v] <= 2)
            .filter_map(|v| {
                let around = &list[off[v] as usize..off[v + 1] as usize];
                let (mut c, mut w) = (DVec2::ZERO, 0.0);
                for &t in around {
                    let [a, b, d] = tris[t as usize].map(|i| pts[i as usize]);
                    let area = 0.5 * (b - a).perp_dot(d - a);
                    c += (a + b + d) / 3.0 * area;
                    w += area;
                }
                if w <= 0.0 {
                    return None;
                }
                let target = c / w;
                // Keep every triangle around it counter-clockwise (no fold).
                let ok = around.iter().all(|&t| {
                    let q = tris[t as usize].map(|i| {
                        if i as usize == v {
                            target
                        } else {
                            pts[i as usize]
                        }
                    });
                    (q[1] - q[0]).perp_dot(q[2] - q[0]) > 0.0
                });
                ok.then_some((v, target))
            })
            .collect();
        for (v, p) in moved {
            pts[v] = p;
        }
        *tris = triangulate(pts, nb, on_outline, constraints)?;
    }
    Some(())
}
