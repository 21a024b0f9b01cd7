//! Textures one STL file (the texture stage alone, guard on by default) and prints the report's
//! guard figures with CPU and wall seconds per phase, to iterate on the stage on a real input
//! (save the remeshed mesh once with a pipeline of only a remesh stage).
//!
//! ```text
//! cargo run --release -p solidtex-texture --example texture_stl -- IN.stl ['{"pattern": …}'] [-o OUT.stl]
//! ```
//! The second argument is the stage's parameters as JSON (default: scales, 2 mm, 0.6 mm high).
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_mesh::bench::{PhaseTimer, cpu_seconds};
use solidtex_texture::{TextureParams, texture};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args
        .first()
        .expect("usage: texture_stl IN.stl [PARAMS_JSON] [-o OUT.stl]");
    let json = args.get(1).filter(|a| *a != "-o").map_or(
        r#"{"pattern": {"kind": "scales", "size": 2.0, "height": 0.6}}"#,
        |s| s.as_str(),
    );
    let out_path = args
        .iter()
        .position(|a| a == "-o")
        .and_then(|i| args.get(i + 1));
    let params: TextureParams = serde_json::from_str(json).expect("texture parameters");
    let m = solidtex_stl::read_stl(Path::new(input)).expect("readable STL");
    let phases = PhaseTimer::default();
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let (out, report) = texture(&m, &params, &phases).expect("textured");
    let (cpu, end) = (cpu_seconds() - c0, Instant::now());
    let g = &report.guard;
    println!(
        "{input}: {} triangles, CPU {cpu:.2} s, wall {:.2} s | guard: attenuated {}, pairs before {}, \
         folds before {}, rounds {}, rays {}, scanned {}",
        m.triangles.len(),
        (end - t0).as_secs_f64(),
        g.vertices_attenuated,
        g.intersecting_pairs_before,
        g.folded_edges_before,
        g.rounds,
        g.rays_cast,
        g.triangles_scanned
    );
    for ((name, wall), (_, cpu)) in phases.phases(end).into_iter().zip(phases.cpu_phases()) {
        println!("    {name:<44} {wall:>6.3} s wall {cpu:>6.3} s CPU");
    }
    if let Some(p) = out_path {
        solidtex_stl::write_stl(Path::new(p), &out, solidtex_stl::StlFormat::Binary)
            .expect("written");
    }
}
