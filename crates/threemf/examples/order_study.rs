//! Experiment behind `WriteOrder::Compact`: compressed size of the 3MF model XML under
//! different triangle orders (file, Morton, meshoptimizer's vertex-cache, strip and FIFO
//! orders), vertices numbered by first use, and corner rotations (none, smallest index first,
//! largest last, closest to the previous first index, longest shared digit prefixes). Prints,
//! per STL file, the deflated bytes (level 5, or `LEVEL=n`) of the vertices and triangles
//! sections, each compressed on its own, and binary STL size / their sum. The rotation rules
//! are re-implemented here (the writer's prefix rule breaks ties slightly differently).
//!
//! `cargo run --release -p solidtex-3mf --example order_study -- FILE.stl ...`

#![allow(clippy::print_stdout)] // an experiment reports on stdout

use std::io::{Cursor, Write};
use std::path::PathBuf;
use std::time::Instant;

use solidtex_mesh::order::spatially_ordered;
use solidtex_mesh::{Mesh, Vec3};

fn deflate(bytes: &[u8], level: i64) -> usize {
    let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .compression_level(Some(level));
    w.start_file("m", opts).unwrap();
    w.write_all(bytes).unwrap();
    let n = w.finish().unwrap().into_inner().len();
    n - 2 * 31 - 46 - 22 // roughly the headers
}

fn vertices_xml(p: &[Vec3]) -> Vec<u8> {
    let mut b = Vec::new();
    for p in p {
        writeln!(b, "<vertex x=\"{}\" y=\"{}\" z=\"{}\"/>", p.x, p.y, p.z).unwrap();
    }
    b
}

fn triangles_xml(t: &[[u32; 3]]) -> Vec<u8> {
    let mut b = Vec::new();
    for t in t {
        writeln!(
            b,
            "<triangle v1=\"{}\" v2=\"{}\" v3=\"{}\"/>",
            t[0], t[1], t[2]
        )
        .unwrap();
    }
    b
}

/// Renumbers vertices by first use in triangle order.
fn first_use(positions: &[Vec3], tris: &[[u32; 3]]) -> Mesh {
    let mut id = vec![u32::MAX; positions.len()];
    let mut out = Vec::with_capacity(positions.len());
    let tris = tris
        .iter()
        .map(|t| {
            t.map(|v| {
                if id[v as usize] == u32::MAX {
                    id[v as usize] = out.len() as u32;
                    out.push(positions[v as usize]);
                }
                id[v as usize]
            })
        })
        .collect();
    Mesh::new(out, tris)
}

fn rot_min(t: [u32; 3]) -> [u32; 3] {
    let [a, b, c] = t;
    if a <= b && a <= c {
        t
    } else if b <= c {
        [b, c, a]
    } else {
        [c, a, b]
    }
}

fn rot_max_last(t: [u32; 3]) -> [u32; 3] {
    let [a, b, c] = t;
    if c >= a && c >= b {
        t
    } else if b >= a {
        [c, a, b]
    } else {
        [b, c, a]
    }
}

/// Picks the rotation whose first index is closest to the previous triangle's first index
/// (ties: smallest first).
fn rot_follow(tris: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let mut prev = 0u32;
    tris.iter()
        .map(|&t| {
            let rots = [t, [t[1], t[2], t[0]], [t[2], t[0], t[1]]];
            let best = *rots
                .iter()
                .min_by_key(|r| (r[0].abs_diff(prev), r[0]))
                .unwrap();
            prev = best[0];
            best
        })
        .collect()
}

/// Picks the rotation whose formatted indices share the longest prefixes with the previous
/// triangle's indices in the same slots (ties: the largest index last).
fn rot_prefix(tris: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let mut prev = [String::new(), String::new(), String::new()];
    tris.iter()
        .map(|&t| {
            let rots = [t, [t[1], t[2], t[0]], [t[2], t[0], t[1]]];
            let score = |r: &[u32; 3]| -> usize {
                (0..3)
                    .map(|k| {
                        let s = r[k].to_string();
                        s.bytes()
                            .zip(prev[k].bytes())
                            .take_while(|(a, b)| a == b)
                            .count()
                    })
                    .sum()
            };
            let best = *rots
                .iter()
                .max_by_key(|r| (score(r), r[2] >= r[0] && r[2] >= r[1]))
                .unwrap();
            prev = best.map(|v| v.to_string());
            best
        })
        .collect()
}

fn vcache(m: &Mesh) -> Vec<[u32; 3]> {
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let o = meshopt::optimize_vertex_cache(&idx, m.vertex_count());
    o.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn vcache_fifo(m: &Mesh, cache: u32) -> Vec<[u32; 3]> {
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let o = meshopt::optimize_vertex_cache_fifo(&idx, m.vertex_count(), cache);
    o.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn vcache_strip(m: &Mesh) -> Vec<[u32; 3]> {
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let o = meshopt::optimize_vertex_cache_strip(&idx, m.vertex_count());
    o.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn report(name: &str, m: &Mesh, level: i64) -> usize {
    let v = deflate(&vertices_xml(&m.positions), level);
    let t = deflate(&triangles_xml(&m.triangles), level);
    let stl = 84 + 50 * m.triangle_count();
    println!(
        "  {name:<28} vtx {v:>9}  tri {t:>9}  sum {:>9}  ratio {:.2}",
        v + t,
        stl as f64 / (v + t) as f64
    );
    v + t
}

fn with_rot(m: &Mesh, f: fn([u32; 3]) -> [u32; 3]) -> Mesh {
    Mesh::new(
        m.positions.clone(),
        m.triangles.iter().map(|&t| f(t)).collect(),
    )
}

fn main() {
    let files: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let level = std::env::var("LEVEL")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    for f in &files {
        let mesh = solidtex_stl::read_stl(f).expect("read stl");
        println!(
            "{} ({} tri, {} vtx)",
            f.display(),
            mesh.triangle_count(),
            mesh.vertex_count()
        );
        let file = first_use(&mesh.positions, &mesh.triangles);
        report("file", &file, level);
        report("file rotmin", &with_rot(&file, rot_min), level);
        let morton = spatially_ordered(&mesh);
        report("morton", &morton, level);
        report("morton rotmin", &with_rot(&morton, rot_min), level);
        let t = Instant::now();
        let vc = vcache(&morton);
        let vc_s = t.elapsed().as_secs_f64();
        let vcm = first_use(&morton.positions, &vc);
        report("vcache(morton)", &vcm, level);
        report("vcache(morton) rotmin", &with_rot(&vcm, rot_min), level);
        report(
            "vcache(morton) rotmaxlast",
            &with_rot(&vcm, rot_max_last),
            level,
        );
        report(
            "vcache(morton) follow",
            &Mesh::new(vcm.positions.clone(), rot_follow(&vcm.triangles)),
            level,
        );
        report(
            "vcache(morton) prefix",
            &Mesh::new(vcm.positions.clone(), rot_prefix(&vcm.triangles)),
            level,
        );
        let vf = first_use(&file.positions, &vcache(&file));
        report("vcache(file) rotmin", &with_rot(&vf, rot_min), level);
        let t = Instant::now();
        let vs = vcache_strip(&morton);
        let vs_s = t.elapsed().as_secs_f64();
        let vsm = first_use(&morton.positions, &vs);
        report("strip(morton)", &vsm, level);
        report("strip(morton) rotmin", &with_rot(&vsm, rot_min), level);
        report(
            "strip(morton) rotmaxlast",
            &with_rot(&vsm, rot_max_last),
            level,
        );
        report(
            "strip(morton) prefix",
            &Mesh::new(vsm.positions.clone(), rot_prefix(&vsm.triangles)),
            level,
        );
        for cache in [12, 16, 20, 24] {
            let t = Instant::now();
            let ff = vcache_fifo(&morton, cache);
            let s = t.elapsed().as_secs_f64();
            let ffm = first_use(&morton.positions, &ff);
            report(
                &format!("fifo{cache}(morton) prefix"),
                &Mesh::new(ffm.positions.clone(), rot_prefix(&ffm.triangles)),
                level,
            );
            println!("  fifo {s:.3} s");
        }
        println!("  vcache {vc_s:.3} s, strip {vs_s:.3} s");
    }
}
