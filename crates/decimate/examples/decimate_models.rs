//! Decimates every STL in a folder (default `/work/shared/models`) at a tolerance (default
//! 0.01 mm) and prints the guarantees side by side: print-readiness in and out (the mesh core's
//! `check`), reduction, measured Hausdorff distance and an independent re-measure.
//!
//! ```text
//! cargo run --release -p solidtex-decimate --example decimate_models -- [DIR] [TOL]
//! ```
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_decimate::{DecimateParams, decimate, hausdorff};
use solidtex_mesh::check::{CheckParams, check};
use solidtex_mesh::{Mesh, NoProgress, Vec3};

/// Minimal binary STL reader with an exact weld; drops triangles with repeated corners.
fn read_binary_stl(path: &Path) -> Option<Mesh> {
    let b = std::fs::read(path).ok()?;
    let n = u32::from_le_bytes(b.get(80..84)?.try_into().ok()?) as usize;
    if b.len() < 84 + 50 * n {
        return None;
    }
    let f = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    let corners: Vec<Vec3> = (0..3 * n)
        .map(|i| 84 + 50 * (i / 3) + 12 + 12 * (i % 3))
        .map(|o| Vec3::new(f(o), f(o + 4), f(o + 8)))
        .collect();
    let key = |p: &Vec3| p.to_array().map(f32::to_bits);
    let mut order: Vec<u32> = (0..corners.len() as u32).collect();
    order.sort_unstable_by_key(|&i| key(&corners[i as usize]));
    let mut id = vec![0u32; corners.len()];
    let mut mesh = Mesh::default();
    for (j, &i) in order.iter().enumerate() {
        if j == 0 || key(&corners[order[j - 1] as usize]) != key(&corners[i as usize]) {
            mesh.positions.push(corners[i as usize]);
        }
        id[i as usize] = mesh.positions.len() as u32 - 1;
    }
    mesh.triangles = id
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    Some(mesh)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args.first().map_or("/work/shared/models", String::as_str);
    let tol: f32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.01);
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("models folder")
        .flatten()
        .map(|e| e.path())
        .collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "stl"));
    files.sort();
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy();
        let Some(m) = read_binary_stl(&path) else {
            println!("{name}: unreadable");
            continue;
        };
        let ready_in = check(&m, &CheckParams::default()).print_ready;
        let t = Instant::now();
        match decimate(&m, &DecimateParams::with_tolerance(tol), &NoProgress) {
            Ok((out, r)) => {
                let secs = t.elapsed().as_secs_f64();
                let ready_out = check(&out, &CheckParams::default()).print_ready;
                let again = hausdorff(&out, &m, 0.25 * tol.max(0.01)).max;
                println!(
                    "{name}: {} -> {} tris ({:.1} %), Hausdorff {:.5} (re-measured {again:.5}), print-ready {ready_in} -> {ready_out}, passes {}, {secs:.2} s",
                    r.triangles_in,
                    r.triangles_out,
                    100.0 * r.reduction,
                    r.max_deviation,
                    r.attempts
                );
            }
            Err(e) => println!("{name}: {e}"),
        }
    }
}
