//! Read + weld throughput of a ~100 MB binary STL: solidtex-stl (hash and sort welds, all
//! threads and one thread) against `stl_io` (`read_stl`, which includes its own hash weld),
//! measured in the same run on the same files. Two files: triangles in generation order (the
//! locality real exporters have) and the same triangles shuffled (no locality at all).
//!
//! `cargo run --release -p solidtex-stl --example bench_read [-- CELLS RUNS]`
//! (CELLS = grid cells per cube edge, default 408 → 1 997 568 triangles, 99.9 MB; RUNS default 5).
//!
//! Wall time depends on what else runs on the machine; the process CPU time per read (user +
//! system, from /proc/self/stat, 10 ms ticks) is printed next to it.
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use solidtex_mesh::bench::cpu_seconds;
use solidtex_mesh::{Mesh, primitives};
use solidtex_stl::{ReadOptions, StlFormat, WeldMethod, read_stl_with, write_stl};

struct Timing {
    median: f64,
    best: f64,
    cpu: f64,
}

/// Median and best wall time, and mean CPU time, of `runs` calls.
fn time(runs: usize, expect: usize, mut f: impl FnMut() -> usize) -> Timing {
    let mut times = Vec::new();
    let cpu0 = cpu_seconds();
    for _ in 0..runs {
        let t = Instant::now();
        let vertices = std::hint::black_box(f());
        times.push(t.elapsed().as_secs_f64());
        assert_eq!(vertices, expect, "vertex count");
    }
    let cpu = (cpu_seconds() - cpu0) / runs as f64;
    times.sort_by(f64::total_cmp);
    Timing {
        median: times[times.len() / 2],
        best: times[0],
        cpu,
    }
}

fn stl_io_read(path: &Path) -> usize {
    let mut file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    stl_io::read_stl(&mut file).unwrap().vertices.len()
}

/// The same triangles in a fixed pseudo-random order (xorshift Fisher–Yates).
fn shuffled(mesh: &Mesh) -> Mesh {
    let mut m = mesh.clone();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    for i in (1..m.triangles.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        m.triangles.swap(i, (state % (i as u64 + 1)) as usize);
    }
    m
}

fn bench(label: &str, path: &Path, vertices: usize, runs: usize) {
    let mb = std::fs::metadata(path).unwrap().len() as f64 / 1e6;
    let _ = std::fs::read(path).unwrap(); // page cache warm-up
    let ours = |weld| {
        move || {
            read_stl_with(path, &ReadOptions { weld })
                .unwrap()
                .0
                .positions
                .len()
        }
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let rows = [
        (
            "solidtex, hash weld",
            time(runs, vertices, ours(WeldMethod::Hash)),
        ),
        (
            "solidtex, sort weld",
            time(runs, vertices, ours(WeldMethod::Sort)),
        ),
        (
            "solidtex, hash weld, 1 thread",
            one.install(|| time(runs, vertices, ours(WeldMethod::Hash))),
        ),
        (
            "stl_io read_stl (read + weld)",
            time(runs.min(3), vertices, || stl_io_read(path)),
        ),
    ];
    let peer = rows[3].1.median;
    println!("\n{label}: {mb:.1} MB");
    println!(
        "{:<32} {:>8} {:>8} {:>11} {:>10} {:>10}",
        "reader", "best s", "median s", "MB/s (med)", "CPU s", "vs stl_io"
    );
    for (name, t) in rows {
        println!(
            "{name:<32} {:>8.3} {:>8.3} {:>11.0} {:>10.3} {:>9.1}x",
            t.best,
            t.median,
            mb / t.median,
            t.cpu,
            peer / t.median
        );
    }
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("numbers"))
        .collect();
    let cells = args.first().copied().unwrap_or(408) as u32;
    let runs = args.get(1).copied().unwrap_or(5);

    let dir = tempfile::tempdir().unwrap();
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(100.0), cells);
    let path = dir.path().join("ordered.stl");
    let t = Instant::now();
    write_stl(&path, &mesh, StlFormat::Binary).unwrap();
    let write_s = t.elapsed().as_secs_f64();
    let mb = std::fs::metadata(&path).unwrap().len() as f64 / 1e6;
    println!(
        "box_mesh n={cells}: {} triangles, {} vertices; rayon threads: {}; write_stl {:.0} MB/s",
        mesh.triangles.len(),
        mesh.positions.len(),
        rayon::current_num_threads(),
        mb / write_s
    );
    bench("generation order", &path, mesh.positions.len(), runs);
    let shuffled_path = dir.path().join("shuffled.stl");
    write_stl(&shuffled_path, &shuffled(&mesh), StlFormat::Binary).unwrap();
    std::fs::remove_file(&path).unwrap();
    bench(
        "shuffled triangles",
        &shuffled_path,
        mesh.positions.len(),
        runs,
    );
}
