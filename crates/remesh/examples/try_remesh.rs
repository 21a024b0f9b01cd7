//! Quick manual run: `cargo run --release -p solidtex-remesh --example try_remesh -- L [n]`.
#![allow(clippy::print_stdout)]
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_remesh::{RemeshParams, remesh};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let l: f32 = args.get(1).map_or(0.5, |s| s.parse().unwrap());
    let n: u32 = args.get(2).map_or(11, |s| s.parse().unwrap());
    let m = match args.get(3).map(String::as_str) {
        Some("plate") => primitives::grid_plate(10.0, n),
        Some("cyl") => primitives::cylinder(10.0, 30.0, 48, 3),
        Some("box") => primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(5.0, 3.0, 2.0), [3, 2, 1]),
        Some(path) if path.ends_with(".stl") => {
            let mut f = std::fs::File::open(path).unwrap();
            let stl = stl_io::read_stl(&mut f).unwrap();
            solidtex_mesh::Mesh::new(
                stl.vertices.iter().map(|v| Vec3::new(v[0], v[1], v[2])).collect(),
                stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect(),
            )
        }
        _ => primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), n),
    };
    let t = std::time::Instant::now();
    let (out, rep) = remesh(&m, &RemeshParams::new(l), &NoProgress).unwrap();
    println!("{:.3}s {}", t.elapsed().as_secs_f64(), serde_json::to_string(&rep).unwrap());
    let mut worst: Vec<(f64, usize)> = (0..out.triangle_count())
        .map(|t| {
            let [a, b, c] = out.corners_f64(t);
            let ang = |p: glam::DVec3, q: glam::DVec3, r: glam::DVec3| (q - p).angle_between(r - p);
            (ang(a, b, c).min(ang(b, c, a)).min(ang(c, a, b)).to_degrees(), t)
        })
        .collect();
    worst.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(a, t) in worst.iter().take(12) {
        let c = out.corners(t);
        println!("{a:.1} {:?}", c);
    }
}
