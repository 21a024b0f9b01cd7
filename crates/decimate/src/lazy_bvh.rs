//! The input's BVH, built on first use.
//!
//! Without the fast mode, the stage's input BVH serves only the exact searches of the final
//! measure (samples whose seeded bound may be the maximum) and the failure
//! paths (a self-intersection count of the input, the regions to freeze). A run with no such
//! sample does not build it (0.36–0.41 CPU s on the 2.2 M-triangle scales cube, session 7),
//! nor does one with a few: the measure then searches them in a BVH of just the input triangles
//! near them (`measure::near_balls`, session 16). Only many searches (more than 1/16 of the
//! input's triangle count) build it, once, in the measure instead of beside the collapse loop.
//!
//! Re-entrancy: `get` blocks while another caller builds, and the Morton build runs rayon tasks,
//! during which its thread may run other stolen tasks. A stolen task that called `get` on the
//! same cell would wait on its own thread's build. So the first `get` must not be reached from
//! a parallel loop over tasks that may call `get` too: the measure builds it before its parallel
//! passes when one of them might search (an unseeded sample), and otherwise only in its serial
//! search for the maximum.

use std::sync::OnceLock;

use solidtex_mesh::Mesh;
use solidtex_mesh::bvh::TriangleBvh;

/// A mesh's triangle BVH, built (Morton order) when first asked for.
pub(crate) struct LazyBvh<'a> {
    mesh: &'a Mesh,
    cell: OnceLock<TriangleBvh>,
}

impl<'a> LazyBvh<'a> {
    /// Built on first use.
    pub(crate) fn new(mesh: &'a Mesh) -> Self {
        LazyBvh {
            mesh,
            cell: OnceLock::new(),
        }
    }

    /// Already built: `bvh` must be a BVH of `mesh`.
    pub(crate) fn built(mesh: &'a Mesh, bvh: TriangleBvh) -> Self {
        LazyBvh {
            mesh,
            cell: OnceLock::from(bvh),
        }
    }

    /// The BVH, built now if it was not yet (see the module's note on re-entrancy).
    pub(crate) fn get(&self) -> &TriangleBvh {
        self.cell
            .get_or_init(|| TriangleBvh::build_morton(self.mesh))
    }

    /// Whether it has been built.
    #[cfg(test)]
    pub(crate) fn is_built(&self) -> bool {
        self.cell.get().is_some()
    }
}
