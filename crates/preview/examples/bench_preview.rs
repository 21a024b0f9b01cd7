//! Preview speed on ~2 M triangles: a 20 mm box of 410² cells per face, displaced by a bumpy
//! field, rendered at 1200 × 900 in several configurations.
//!
//! `cargo run --release -p solidtex-preview --example bench_preview [-- OUT.png]`
//!
//! Prints wall time (best of 3) and CPU time (user + system of the process, mean of the 3 runs,
//! from `/proc/self/stat`), since wall time is meaningless on a shared machine. The target is
//! ≤ 2 s for 2 M triangles.

#![allow(clippy::print_stdout)] // a benchmark/sample program reports on stdout

use std::time::Instant;

use solidtex_mesh::Vec3;
use solidtex_mesh::bench::cpu_seconds;
use solidtex_mesh::primitives::box_mesh;
use solidtex_preview::{BackFaces, ColorMode, PreviewParams, View, render, write_png};

fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/bench_preview.png".into());
    let mut mesh = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 410);
    let centre = Vec3::splat(10.0);
    let bump = |p: Vec3| 0.15 * ((p.x * 1.9).sin() + (p.y * 1.9).sin() + (p.z * 1.9).sin());
    let displacement: Vec<f32> = mesh.positions.iter().map(|&p| bump(p)).collect();
    mesh.transform_positions(|p| p + (p - centre).normalize() * bump(p));
    println!(
        "mesh: {} triangles, {} vertices; rayon threads: {}",
        mesh.triangle_count(),
        mesh.vertex_count(),
        rayon::current_num_threads()
    );

    let base = PreviewParams {
        view: View::Iso,
        width: 1200,
        height: 900,
        ..Default::default()
    };
    let configs = [
        ("shaded, 2x2 supersampling (default)", base.clone(), false),
        (
            "shaded, back faces culled",
            PreviewParams {
                back_faces: BackFaces::Cull,
                ..base.clone()
            },
            false,
        ),
        (
            "shaded, no supersampling",
            PreviewParams {
                supersampling: 1,
                ..base.clone()
            },
            false,
        ),
        (
            "curvature",
            PreviewParams {
                color: ColorMode::Curvature,
                ..base.clone()
            },
            false,
        ),
        (
            "displacement",
            PreviewParams {
                color: ColorMode::Displacement,
                ..base.clone()
            },
            true,
        ),
    ];
    // Warm-up (page faults of the first allocation of the buffers).
    render(&mesh, &base, None).expect("render");
    for (name, params, with_scalars) in &configs {
        let runs = 3;
        let mut best = f64::INFINITY;
        let cpu0 = cpu_seconds();
        for _ in 0..runs {
            let t = Instant::now();
            let img =
                render(&mesh, params, with_scalars.then_some(&displacement[..])).expect("render");
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(img);
        }
        let cpu = (cpu_seconds() - cpu0) / runs as f64;
        println!("{name:<40} wall best of {runs}: {best:.3} s   CPU mean: {cpu:.3} s");
    }
    let img = render(&mesh, &base, None).expect("render");
    let t = Instant::now();
    write_png(std::path::Path::new(&out), &img).expect("png");
    println!(
        "write_png {}x{}: {:.3} s -> {out}",
        img.width,
        img.height,
        t.elapsed().as_secs_f64()
    );
}
