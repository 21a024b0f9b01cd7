//! Textures every catalogue pattern onto a cube (and optionally an STL file), checks each result
//! for print-readiness with `solidtex_mesh::check`, and writes the outputs to a directory.
//!
//! `cargo run --release -p solidtex-texture --example print_ready -- [OUT_DIR] [SIZE_MM] [CELLS] [plain]`
//! (defaults: /tmp/solidtex_textures, 20 mm, 200 cells = 0.1 mm; `plain` turns direction
//! smoothing off to show the folds it prevents).
#![allow(clippy::print_stdout)]

use std::path::PathBuf;
use std::time::Instant;

use solidtex_mesh::{CheckParams, Vec3, check, primitives};
use solidtex_stl::StlFormat;
use solidtex_texture::{DirectionSmoothing, TextureParams, texture};

/// Prints each phase with the time since the previous one (with `SOLIDTEX_PHASES=1`).
struct PhaseTimer(std::sync::Mutex<Instant>);

impl solidtex_mesh::Progress for PhaseTimer {
    fn phase(&self, name: &str, _total: Option<u64>) {
        let mut t = self.0.lock().unwrap();
        if std::env::var_os("SOLIDTEX_PHASES").is_some() {
            println!("    {:>8.3} s before '{name}'", t.elapsed().as_secs_f64());
        }
        *t = Instant::now();
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(args.get(1).map_or("/tmp/solidtex_textures", |s| s.as_str()));
    let size: f32 = args.get(2).map_or(20.0, |s| s.parse().unwrap());
    let cells: u32 = args.get(3).map_or(200, |s| s.parse().unwrap());
    let plain = args.iter().any(|a| a == "plain");
    std::fs::create_dir_all(&out).unwrap();
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(size), cells);
    println!(
        "cube {size} mm, {} triangles, edge {:.3} mm",
        mesh.triangle_count(),
        size / cells as f32
    );
    println!(
        "{:<8} {:>9} {:>7} {:>7} {:>9} {:>6}  warnings",
        "pattern", "seconds", "min d", "max d", "selfint", "ready"
    );
    for (name, json) in sane_patterns() {
        let mut params: TextureParams =
            serde_json::from_str(&format!(r#"{{"pattern": {json}}}"#)).unwrap();
        if plain {
            params.direction_smoothing = DirectionSmoothing {
                radius: Some(0.0),
                ..Default::default()
            };
        }
        let t = Instant::now();
        let (textured, rep) = texture(&mesh, &params, &PhaseTimer(Instant::now().into())).unwrap();
        let secs = t.elapsed().as_secs_f64();
        let c = check(&textured, &CheckParams::default());
        println!(
            "{name:<8} {secs:>9.3} {:>7.3} {:>7.3} {:>9} {:>6}  {:?}",
            rep.min_displacement,
            rep.max_displacement,
            c.self_intersecting_triangles.unwrap_or(0),
            c.print_ready,
            rep.warnings
        );
        let path = out.join(format!("cube_{name}.stl"));
        solidtex_stl::write_stl(&path, &textured, StlFormat::Binary).unwrap();
    }
}

/// Default-ish parameters per pattern for a 20 mm part.
pub fn sane_patterns() -> Vec<(&'static str, &'static str)> {
    vec![
        (
            "scales",
            r#"{"kind": "scales", "size": 1.0, "height": 0.5}"#,
        ),
        (
            "dots",
            r#"{"kind": "dots", "diameter": 2.0, "height": 0.4, "spacing": 2.5}"#,
        ),
        (
            "dimples",
            r#"{"kind": "dimples", "diameter": 3.0, "diameter_jitter": 1.0, "depth": 0.4, "spacing": 4.0, "seed": 1}"#,
        ),
        (
            "wood",
            r#"{"kind": "wood", "width": 0.8, "depth": 0.3, "spacing": 2.0, "rotation": [10, 20, 0], "turbulence": 0.5, "seed": 2}"#,
        ),
        (
            "marble",
            r#"{"kind": "marble", "spacing": 4.0, "depth": 0.5, "width": 1.0, "turbulence": 0.5, "pitch": 20, "yaw": 30, "seed": 3}"#,
        ),
        (
            "noise",
            r#"{"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 3, "seed": 4}"#,
        ),
        (
            "knurl",
            r#"{"kind": "knurl", "pitch": 1.5, "depth": 0.3, "angle": 30}"#,
        ),
        (
            "cells",
            r#"{"kind": "cells", "cell_size": 3.0, "depth": 0.3, "seed": 5}"#,
        ),
    ]
}
