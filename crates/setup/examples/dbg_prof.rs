#![allow(clippy::print_stdout)]
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions};
fn main() {
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(57.7), 577);
    let params = SetupParams { smoothing_radius: Some(0.5), ..SetupParams::default() };
    for _ in 0..5 { std::hint::black_box(displacement_directions(&mesh, &params, &NoProgress)); }
}
