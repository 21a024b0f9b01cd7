//! Same input, same seed → bit-identical output for any thread count.

use solidtex_mesh::{Vec3, primitives};

use crate::common::{PATTERNS, params, run};

#[test]
fn identical_output_on_1_and_3_threads() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 40);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    for (name, json) in PATTERNS {
        let p = params(json, "");
        let a = one.install(|| run(&cube, &p));
        let b = three.install(|| run(&cube, &p));
        let c = run(&cube, &p); // default pool
        assert_eq!(a.0, b.0, "{name}");
        assert_eq!(a.0, c.0, "{name}");
        assert_eq!(a.1, b.1, "{name}");
    }
    // Large enough for several chunks of the normals' sums on three threads and one on one
    // (145 200 triangles; audit20 F13: the cube above makes one chunk on any count).
    let large = primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 110);
    let (name, json) = PATTERNS[0];
    let p = params(json, "");
    let a = one.install(|| run(&large, &p));
    let b = three.install(|| run(&large, &p));
    assert_eq!(a.0, b.0, "{name} on the large cube");
    assert_eq!(a.1, b.1, "{name} on the large cube");
}

#[test]
fn seeds_change_random_patterns() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 20);
    for json in [PATTERNS[2].1, PATTERNS[5].1, PATTERNS[7].1] {
        let a = run(&cube, &params(json, "")).0;
        let other = json.replace(r#""seed": "#, r#""seed": 1"#);
        let b = run(&cube, &params(&other, "")).0;
        assert_ne!(a, b, "{json}");
    }
}
