//! The intersecting-pair scan of pass 9, capped like `check`'s.
//!
//! Storing every pair is quadratic in the worst case: n large triangles through one point cross
//! pairwise, and after the hole fill backs each with a second triangle there are about 2n² pairs
//! (audit14 B11: 8 000 input triangles, 128 million pairs, 3 GB). Past
//! [`MAX_COUNTED_PAIRS`] the verdict is certain anyway (no bounded cut-and-refill untangles a
//! million crossings), so the pairs are counted first, without being stored, and collected only
//! below the cap.

use solidtex_mesh::Mesh;
use solidtex_mesh::adjacency::components;
use solidtex_mesh::check::MAX_COUNTED_PAIRS;
use solidtex_mesh::intersect::{
    count_self_intersections, first_self_intersection, pair_scan_bvh, self_intersections_with,
};

/// What the scan found.
pub(crate) enum Pairs {
    /// Every intersecting pair `[i, j]` (`i < j`, sorted); below the cap.
    All(Vec<[u32; 2]>),
    /// At least [`MAX_COUNTED_PAIRS`] pairs (counting stopped there); the smallest pair, and
    /// whether it joins two different shells.
    Capped {
        first: [u32; 2],
        between_shells: bool,
    },
}

/// The cap: there are at least this many pairs when [`Pairs::Capped`].
pub(crate) const LIMIT: usize = MAX_COUNTED_PAIRS;

/// Scans `mesh` for intersecting triangle pairs, storing them only below [`LIMIT`].
pub(crate) fn scan(mesh: &Mesh) -> Pairs {
    let bvh = pair_scan_bvh(mesh);
    // A model without intersections (the usual case) costs one scan, as before; one with a few
    // pays a second, collecting scan.
    match count_self_intersections(mesh, &bvh, Some(LIMIT)) {
        0 => Pairs::All(Vec::new()),
        n if n < LIMIT => Pairs::All(self_intersections_with(mesh, &bvh)),
        _ => {
            let first = first_self_intersection(mesh, &bvh)
                .expect("a scan that counted pairs finds the first of them");
            let labels = components(mesh).triangle_label;
            Pairs::Capped {
                first,
                between_shells: labels[first[0] as usize] != labels[first[1] as usize],
            }
        }
    }
}
