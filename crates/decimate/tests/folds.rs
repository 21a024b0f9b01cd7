//! No knife edges from the collapses: three patches (about 1 000 triangles each) cut out of the
//! Voron drive frame remeshed to 0.26 mm and textured with `wood` (the one-command defaults),
//! where session 13's decimation at 0.008 mm closed a textured ridge into a fin (two faces
//! sharing an edge with normals' dot product below −0.9), one per patch: two new faces across
//! a spoke of the collapsed vertex, which the outer-edge fold test did not compare.

use std::collections::HashMap;
use std::path::Path;

use solidtex_decimate::{DecimateParams, decimate};
use solidtex_mesh::{Mesh, NoProgress, Vec3};

/// Edges of `m` shared by two triangles whose unit normals' dot product is below −0.9.
fn knife_edges(m: &Mesh) -> usize {
    let normal = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|v| m.positions[v as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut faces: HashMap<(u32, u32), Vec<Vec3>> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            faces
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(normal(t));
        }
    }
    faces
        .values()
        .filter(|n| n.len() == 2 && n[0].dot(n[1]) < -0.9)
        .count()
}

#[test]
fn collapses_do_not_close_ridges_into_fins() {
    for patch in ["a", "b", "c"] {
        let path = format!(
            "{}/../../fixtures/folds/frame_wood_{patch}.stl",
            env!("CARGO_MANIFEST_DIR")
        );
        let m = solidtex_stl::read_stl(Path::new(&path)).expect("the fixture");
        assert_eq!(knife_edges(&m), 0, "patch {patch}: the input has none");
        let (out, r) =
            decimate(&m, &DecimateParams::with_tolerance(0.008), &NoProgress).expect("decimated");
        assert!(r.reduction > 0.3, "patch {patch}: {r:?}");
        assert_eq!(knife_edges(&out), 0, "patch {patch}: {r:?}");
    }
}
