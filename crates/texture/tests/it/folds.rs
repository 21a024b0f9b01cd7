//! No knife edges: the texture must not turn two faces that share an edge back onto each other.
//! A fold across a shared edge is not an intersection (`check` and validate.py pass it), but a
//! fin a few degrees wide cannot be printed. Audit 12 found them at the rims of grooves and
//! recesses (41 edges on its 20 mm grooved block with scales, 12 on the Voron design cube's logo
//! and bore); the guard's fold rule (`guard_fold`) opens them.

use std::collections::HashMap;

use solidtex_mesh::{Mesh, Vec3, primitives};

use crate::common::{params, run};

const SCALES: &str = r#"{"kind": "scales", "size": 1.0, "height": 0.5}"#;

/// A 12 × 10 × 8 mm block (0.25 mm cells) with a groove 1 mm wide and 0.75 mm deep along y
/// across its top, at 9.5 ≤ x ≤ 10.5 (where audit 12's block had one: the pattern's lattice
/// puts crests on these rims).
fn grooved_block() -> Mesh {
    primitives::voxel_boundary([48, 40, 32], 0.25, |i, _, k| {
        !((38..42).contains(&i) && k >= 29)
    })
}

fn normal(m: &Mesh, t: [u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|v| m.positions[v as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// For each interior edge (shared by exactly two triangles), the dot product of its two faces'
/// unit normals.
fn edge_dots(m: &Mesh) -> HashMap<(u32, u32), f32> {
    let mut faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (f, t) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            faces.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    faces
        .into_iter()
        .filter(|(_, fs)| fs.len() == 2)
        .map(|(e, fs)| {
            let d = normal(m, m.triangles[fs[0]]).dot(normal(m, m.triangles[fs[1]]));
            (e, d)
        })
        .collect()
}

/// The edges of `out` folded to a knife edge (normals' dot below −0.9) where `input`'s were not
/// (the texture moves vertices only: the edges are the same), with their midpoints.
fn new_folds(input: &Mesh, out: &Mesh) -> Vec<(Vec3, f32)> {
    let before = edge_dots(input);
    edge_dots(out)
        .into_iter()
        .filter(|(e, d)| *d < -0.9 && before[e] >= -0.9)
        .map(|(e, d)| {
            let mid = 0.5 * (out.positions[e.0 as usize] + out.positions[e.1 as usize]);
            (mid, d)
        })
        .collect()
}

/// `scales` 1 mm / 0.5 mm on the grooved block: the rim vertices sit on a crest, their
/// neighbours one edge away in a trough, and both faces of the 90° rim turn by the pattern's
/// slope until they nearly meet (the unguarded stage makes knife edges along the rims). With
/// the guard no edge folds, the report counts what it opened, and away from the groove the
/// texture is exactly the unguarded one (`m = 1`: bit for bit).
#[test]
fn groove_rims_get_no_knife_edges() {
    let block = grooved_block();
    let unguarded = run(&block, &params(SCALES, r#""guard": {"enabled": false}"#)).0;
    let folds = new_folds(&block, &unguarded);
    assert!(
        folds
            .iter()
            .any(|(p, _)| (p.x - 9.5).abs() < 0.3 || (p.x - 10.5).abs() < 0.3),
        "the unguarded texture should fold the groove rims: {folds:?}"
    );
    for certificate in [true, false] {
        let extra = format!(r#""guard": {{"certificate": {certificate}}}"#);
        let (out, report) = run(&block, &params(SCALES, &extra));
        let folds = new_folds(&block, &out);
        assert!(
            folds.is_empty(),
            "certificate {certificate}: {} edges folded to a knife edge, e.g. {:?}",
            folds.len(),
            &folds[..folds.len().min(3)]
        );
        let g = &report.guard;
        assert!(g.folded_edges_before > 0, "{g:?}");
        assert_eq!(g.folded_edges_after, 0, "{g:?}");
        assert_eq!(g.intersecting_pairs_after, 0, "{g:?}");
        // Far from the groove and the block's own edges (more than the falloff and twice the
        // smoothing radius), the top face keeps the texture exactly.
        let far = |p: Vec3| p.z == 8.0 && (1.5..7.0).contains(&p.x) && (1.5..8.5).contains(&p.y);
        let kept: Vec<usize> = (0..block.positions.len())
            .filter(|&v| far(block.positions[v]))
            .collect();
        assert!(kept.len() > 100, "{}", kept.len());
        for &v in &kept {
            assert_eq!(out.positions[v], unguarded.positions[v], "vertex {v}");
        }
    }
}
