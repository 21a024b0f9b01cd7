//! One `displacement_directions` call on a 0.5 M-vertex cube, for profilers (callgrind/perf).
//!
//! `valgrind --tool=callgrind target/release/examples/profile_dirs [CELLS]`
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions};

fn main() {
    let n: u32 = std::env::args().nth(1).map_or(289, |s| s.parse().unwrap());
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(0.1 * n as f32), n);
    let params = SetupParams {
        smoothing_radius: Some(0.5),
        ..SetupParams::default()
    };
    std::hint::black_box(displacement_directions(&mesh, &params, &NoProgress));
}
