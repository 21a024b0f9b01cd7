#![allow(clippy::print_stdout)]
use solidtex_mesh::{NoProgress, Vec3, primitives, intersect::self_intersections};
use solidtex_texture::{TextureParams, texture};
fn main() {
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 100);
    let params: TextureParams = serde_json::from_str(r#"{"pattern": {"kind": "scales", "size": 1.0, "height": 0.5}}"#).unwrap();
    let (out, rep) = texture(&mesh, &params, &NoProgress).unwrap();
    println!("{:?}", rep.setup);
    let si = self_intersections(&out);
    println!("{} pairs", si.len());
    for pair in si.iter().take(10) {
        let c = mesh.corners(pair[0] as usize);
        let d = mesh.corners(pair[1] as usize);
        println!("{:?} | {:?}", c[0], d[0]);
    }
}
