//! Digest of the texture stage's outputs: a hash of the written positions (bit patterns) and of
//! the report, per pattern and mesh, with the guard off and on. Used to check that performance
//! changes leave every output bit unchanged (compare the printout of two builds).
//!
//! `cargo run --release -p solidtex-texture --example digest_texture [-- STL...]`
#![allow(clippy::print_stdout)]

use std::hash::{DefaultHasher, Hash, Hasher};

use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_texture::{TextureParams, texture};

const PATTERNS: [&str; 6] = [
    r#"{"pattern": {"kind": "scales", "size": 1.0, "height": 0.5}}"#,
    r#"{"pattern": {"kind": "wood", "width": 0.8, "depth": 0.3, "spacing": 2.0, "rotation": [10, 20, 0], "turbulence": 0.5, "seed": 2}}"#,
    r#"{"pattern": {"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 4, "seed": 4}}"#,
    r#"{"pattern": {"kind": "scales", "size": 1.0, "height": 0.5}, "mask": {"falloff": 1.5, "facing": [1, 0, 0], "within_deg": 40}}"#,
    r#"{"pattern": {"kind": "dots", "diameter": 1.0, "height": -0.3, "spacing": 2.0}, "mask": {"bed": false, "z_range": [0, 3]}}"#,
    r#"{"pattern": {"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 2, "seed": 1}, "mask": {"invert": true, "box": {"min": [0,0,0], "max": [10,10,10]}, "falloff": 0.5}, "direction_smoothing": {"radius": 0}}"#,
];

fn digest(mesh: &Mesh) -> u64 {
    let mut h = DefaultHasher::new();
    for p in &mesh.positions {
        p.to_array().map(f32::to_bits).hash(&mut h);
    }
    mesh.triangles.hash(&mut h);
    h.finish()
}

fn main() {
    let mut meshes: Vec<(String, Mesh)> = vec![
        (
            "cube 20 mm / 0.1".into(),
            primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 200),
        ),
        (
            "cube 5 mm / 0.5 (coarse)".into(),
            primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 10),
        ),
    ];
    for path in std::env::args().skip(1) {
        let m = solidtex_stl::read_stl(std::path::Path::new(&path)).unwrap();
        meshes.push((path, m));
    }
    for (name, mesh) in &meshes {
        for (i, json) in PATTERNS.iter().enumerate() {
            for guard in [false, true] {
                if guard && mesh.positions.len() > 300_000 {
                    continue;
                }
                let mut params: TextureParams = serde_json::from_str(json).unwrap();
                params.guard.enabled = guard;
                // The raw models are coarser than most patterns' features: the digest follows
                // what the stage does to them anyway (the scale checks would refuse them).
                params.force = true;
                let (out, report) = texture(mesh, &params, &NoProgress).unwrap();
                let mut h = DefaultHasher::new();
                format!("{report:?}").hash(&mut h);
                println!(
                    "{name:<40} p{i} guard={guard:<5} positions {:016x} report {:016x} displaced {} d [{:?}, {:?}]",
                    digest(&out),
                    h.finish(),
                    report.displaced_vertices,
                    report.min_displacement,
                    report.max_displacement
                );
            }
        }
    }
}
