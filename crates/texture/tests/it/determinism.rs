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
