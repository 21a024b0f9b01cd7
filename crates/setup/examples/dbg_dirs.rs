#![allow(clippy::print_stdout)]
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions};
fn main() {
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 100);
    let p = SetupParams { smoothing_radius: Some(0.375), ..Default::default() };
    let (d, _) = displacement_directions(&mesh, &p, &NoProgress);
    for (q, n) in mesh.positions.iter().zip(&d) {
        if (q.z - 1.1).abs() < 1e-4 && (q.x < 0.6 && q.y == 0.0 || q.y < 0.6 && q.x == 0.0) {
            println!("{q:.2} {n:.4}");
        }
    }
}
