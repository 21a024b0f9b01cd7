//! Writes sample previews of a bumpy sphere and a textured box, one per colour mode and a few
//! views, and of the binary STL files given, to look at:
//! `cargo run --release -p solidtex-preview --example render_samples [-- DIR [FILE.stl ...]]`.

#![allow(clippy::print_stdout)] // a benchmark/sample program reports on stdout

use std::path::PathBuf;

use solidtex_mesh::primitives::{box_mesh, uv_sphere};
use solidtex_mesh::{Mesh, Vec3};
use solidtex_preview::{ColorMode, PreviewParams, View, render, write_png};

/// Minimal binary STL reader with exact welding (only for this example).
fn read_binary_stl(path: &std::path::Path) -> Mesh {
    let bytes = std::fs::read(path).expect("read stl");
    let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
    assert_eq!(
        bytes.len(),
        84 + 50 * n,
        "{} is not a binary STL",
        path.display()
    );
    let mut ids = std::collections::HashMap::new();
    let mut mesh = Mesh::default();
    for t in 0..n {
        let rec = &bytes[84 + 50 * t..];
        let mut tri = [0u32; 3];
        for (k, v) in tri.iter_mut().enumerate() {
            let f =
                |i: usize| f32::from_le_bytes(rec[12 + 12 * k + 4 * i..][..4].try_into().unwrap());
            let p = Vec3::new(f(0), f(1), f(2));
            *v = *ids
                .entry(p.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    mesh.positions.push(p);
                    mesh.positions.len() as u32 - 1
                });
        }
        mesh.triangles.push(tri);
    }
    mesh
}

/// Displaces `mesh` radially from `centre` by `field`, returning the displacement per vertex.
fn displace(mesh: &mut Mesh, centre: Vec3, field: impl Fn(Vec3) -> f32) -> Vec<f32> {
    let d: Vec<f32> = mesh.positions.iter().map(|&p| field(p)).collect();
    for (p, d) in mesh.positions.iter_mut().zip(&d) {
        *p += (*p - centre).normalize() * *d;
    }
    d
}

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "/tmp".into()));
    let mut sphere = uv_sphere(Vec3::ZERO, 15.0, 720, 360);
    let dots = |p: Vec3| {
        let q = (p * 0.8).to_array().map(|c| (c - c.round()).abs());
        let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        0.6 * (1.0 - (r / 0.35).min(1.0)).powi(2)
    };
    let d = displace(&mut sphere, Vec3::ZERO, dots);
    let mut cube = box_mesh(Vec3::ZERO, Vec3::new(40.0, 20.0, 30.0), 300);
    let dc = displace(&mut cube, Vec3::new(20.0, 10.0, 15.0), |p| {
        0.25 * ((p.x * 1.3).sin() * (p.y * 1.1 + p.z).cos())
    });
    let jobs: [(&str, &Mesh, Option<&[f32]>, PreviewParams); 6] = [
        ("preview_cube.png", &sphere, None, PreviewParams::default()),
        (
            "preview_sphere_curvature.png",
            &sphere,
            None,
            PreviewParams {
                color: ColorMode::Curvature,
                ..Default::default()
            },
        ),
        (
            "preview_sphere_displacement.png",
            &sphere,
            Some(&d),
            PreviewParams {
                color: ColorMode::Displacement,
                ..Default::default()
            },
        ),
        ("preview_box_iso.png", &cube, None, PreviewParams::default()),
        (
            "preview_box_top.png",
            &cube,
            None,
            PreviewParams {
                view: View::Top,
                ..Default::default()
            },
        ),
        (
            "preview_box_front.png",
            &cube,
            Some(&dc),
            PreviewParams {
                view: View::Front,
                color: ColorMode::Displacement,
                ..Default::default()
            },
        ),
    ];
    for stl in std::env::args().skip(2) {
        let mesh = read_binary_stl(std::path::Path::new(&stl));
        let stem = std::path::Path::new(&stl)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        for (suffix, color) in [
            ("", ColorMode::Shaded),
            ("_curvature", ColorMode::Curvature),
        ] {
            let img = render(
                &mesh,
                &PreviewParams {
                    color,
                    ..Default::default()
                },
                None,
            )
            .expect("render");
            let path = dir.join(format!("preview_{stem}{suffix}.png"));
            write_png(&path, &img).expect("write");
            println!("{}", path.display());
        }
    }
    for (name, mesh, scalars, params) in jobs {
        let t = std::time::Instant::now();
        let img = render(mesh, &params, scalars).expect("render");
        let path = dir.join(name);
        write_png(&path, &img).expect("write");
        println!(
            "{} ({} triangles): {:.3} s",
            path.display(),
            mesh.triangle_count(),
            t.elapsed().as_secs_f64()
        );
    }
}
