//! Features stay continuous across the sharp edges of a cube: between neighbouring vertices on
//! either side of an edge, the displacement steps no more than the texture's own slope allows.

use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_texture::displacement_field;

use crate::common::{PATTERNS, params, run};

/// The cube faces a vertex lies on, as a bit set (6 bits).
fn faces(p: Vec3, size: f32) -> u8 {
    let mut f = 0;
    for a in 0..3 {
        if p[a] == 0.0 {
            f |= 1 << (2 * a);
        }
        if p[a] == size {
            f |= 2 << (2 * a);
        }
    }
    f
}

#[test]
fn displacement_is_continuous_across_cube_edges() {
    let size = 6.0;
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(size), 60); // 0.1 mm
    for (name, json) in PATTERNS {
        let p = params(json, r#""mask": {"bed": false}"#);
        let (out, _) = run(&cube, &p);
        let (field, _) = displacement_field(&cube, &p, &NoProgress).unwrap();
        // Signed displacement of every vertex measured on the output mesh.
        let d: Vec<f32> = (0..cube.positions.len())
            .map(|v| (out.positions[v] - cube.positions[v]).dot(field.directions[v]))
            .collect();
        // Slope of the texture as sampled by mesh edges inside a single face, and the largest
        // step over mesh edges whose ends lie on different faces (across a cube edge).
        let (mut inside, mut across) = (0.0f32, 0.0f32);
        for t in &cube.triangles {
            for k in 0..3 {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                let (pa, pb) = (cube.positions[a], cube.positions[b]);
                let slope = (d[a] - d[b]).abs() / (pa - pb).length();
                let (fa, fb) = (faces(pa, size), faces(pb, size));
                if fa == fb && fa.count_ones() == 1 {
                    inside = inside.max(slope);
                } else if fa & fb == 0 || fa != fb {
                    across = across.max(slope);
                }
            }
        }
        assert!(inside > 0.0, "{name}");
        assert!(
            across <= 1.05 * inside,
            "{name}: step slope {across} across edges vs {inside} inside faces"
        );
    }
}
