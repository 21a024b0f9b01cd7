//! Decimates one STL file and prints the report with CPU seconds per phase, to iterate on the
//! decimator alone (save the pre-decimate mesh once with a pipeline without the decimate stage).
//!
//! ```text
//! cargo run --release -p solidtex-decimate --example decimate_stl -- IN.stl [TOL] [-o OUT.stl]
//! ```
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_decimate::{DecimateParams, decimate};
use solidtex_mesh::check::{CheckParams, check};
use solidtex_mesh::{Mesh, Vec3};

/// CPU seconds (user + system) of this process so far.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Records the CPU second at which each phase starts.
struct PhaseTimes(std::sync::Mutex<Vec<(String, f64)>>);

impl solidtex_mesh::Progress for PhaseTimes {
    fn phase(&self, name: &str, _total: Option<u64>) {
        if let Ok(mut v) = self.0.lock() {
            v.push((name.to_string(), cpu_seconds()));
        }
    }
}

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

fn write_binary_stl(path: &Path, m: &Mesh) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(84 + 50 * m.triangles.len());
    buf.extend_from_slice(&[0u8; 80]);
    buf.extend_from_slice(&(m.triangles.len() as u32).to_le_bytes());
    for t in 0..m.triangles.len() {
        let c = m.corners(t);
        let n = m.triangle_normal_f64(t).normalize_or_zero().as_vec3();
        for v in [n, c[0], c[1], c[2]] {
            for x in v.to_array() {
                buf.extend_from_slice(&x.to_le_bytes());
            }
        }
        buf.extend_from_slice(&[0, 0]);
    }
    std::fs::write(path, buf)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args
        .first()
        .expect("usage: decimate_stl IN.stl [TOL] [-o OUT.stl]");
    let tol: f32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.01);
    let out_path = args
        .iter()
        .position(|a| a == "-o")
        .and_then(|i| args.get(i + 1));
    let m = read_binary_stl(Path::new(input)).expect("readable binary STL");
    let phases = PhaseTimes(std::sync::Mutex::new(Vec::new()));
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let result = decimate(&m, &DecimateParams::with_tolerance(tol), &phases);
    let (cpu, wall) = (cpu_seconds() - c0, t0.elapsed().as_secs_f64());
    let v = phases.0.lock().map(|v| v.clone()).unwrap_or_default();
    let mut split = String::new();
    for (i, (name, t)) in v.iter().enumerate() {
        let next = v.get(i + 1).map_or(c0 + cpu, |n| n.1);
        split += &format!(" {}={:.2}", name.trim_start_matches("decimate: "), next - t);
    }
    match result {
        Ok((out, r)) => {
            let ready = check(&out, &CheckParams::default()).print_ready;
            let zmin_in = m.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
            let zmin_out = out.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
            println!(
                "{input}: {} -> {} tris ({:.1} %), Hausdorff {:.5} (in->out {:.5}, out->in {:.5}, bound {:.5}), print-ready {ready}, passes {}, z_min {zmin_in} -> {zmin_out}, CPU {cpu:.2} s, wall {wall:.2} s",
                r.triangles_in,
                r.triangles_out,
                100.0 * r.reduction,
                r.max_deviation,
                r.deviation_input_to_output,
                r.deviation_output_to_input,
                r.bound,
                r.attempts
            );
            println!("  collapses {}, rejected {:?}", r.collapses, r.rejected);
            println!("  phases (CPU s):{split}");
            if let Some(p) = out_path {
                write_binary_stl(Path::new(p), &out).expect("write");
            }
        }
        Err(e) => println!("{input}: {e}; CPU {cpu:.2} s"),
    }
}
