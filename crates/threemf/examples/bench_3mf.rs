//! 3MF size and speed: real models (binary STL, welded exactly) and a ~2 M-triangle displaced
//! box as after remeshing and texturing, each written as `solidtex` wrote it before session 5
//! (Morton order as given, deflate level 5) and with the writer's defaults (compact order,
//! deflate level 7 up to 100 k triangles), in the same run;
//! with `LEVELS=1`, also the deflate level trade-off on the compact model part.
//!
//! `cargo run --release -p solidtex-3mf --example bench_3mf [-- FILE.stl ...]`
//! (default: every `*.stl` in /work/shared/models; `NO_BOX=1` skips the box). Leaves /tmp/displaced_box_410_*.3mf behind.

#![allow(clippy::print_stdout)] // a benchmark reports on stdout

use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use solidtex_3mf::{WriteOptions, WriteOrder, read_3mf, write_3mf_with};
use solidtex_mesh::bench::best_of;
use solidtex_mesh::order::spatially_ordered;
use solidtex_mesh::primitives::box_mesh;
use solidtex_mesh::{Mesh, Vec3};

/// Measures `mesh` written the way `solidtex` wrote 3MF before session 5 (Morton order as
/// given, `before`) and with the default compact order (`after`), in the same run.
fn measure(name: &str, mesh: &Mesh, dir: &Path) {
    let stl = 84 + 50 * mesh.triangle_count() as u64;
    println!(
        "{name}: {} tri, {} vtx, binary STL {stl} B",
        mesh.triangle_count(),
        mesh.vertex_count()
    );
    let morton = spatially_ordered(mesh);
    // Level 5 was the only level before session 5.
    let given = WriteOptions {
        order: WriteOrder::AsGiven,
        deflate_level: Some(5),
    };
    let before = measure_one(&format!("{name}_before"), &morton, &given, dir, stl);
    let after = measure_one(
        &format!("{name}_after"),
        mesh,
        &WriteOptions::default(),
        dir,
        stl,
    );
    println!(
        "  after / before: {:.3} of the size ({:+.1} %)",
        after as f64 / before as f64,
        100.0 * (after as f64 / before as f64 - 1.0)
    );
    if std::env::var_os("LEVELS").is_some() {
        deflate_levels(&dir.join(format!("{name}_after.3mf")));
    }
}

fn measure_one(name: &str, mesh: &Mesh, opts: &WriteOptions, dir: &Path, stl: u64) -> u64 {
    let path = dir.join(format!("{name}.3mf"));
    let write = best_of(3, || write_3mf_with(&path, mesh, opts).expect("write"));
    let size = std::fs::metadata(&path).unwrap().len();
    let t = Instant::now();
    let back = read_3mf(&path).expect("read");
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(
        back.oriented_triangle_set(),
        mesh.oriented_triangle_set(),
        "round trip of {name}"
    );
    println!(
        "  {:<8} 3MF {size:>9} B  ratio {:>5.2}  write {:.3} s wall (best of 3), {:.3} s CPU (mean)  read {read_s:.3} s",
        format!("{:?}", opts.order),
        stl as f64 / size as f64,
        write.wall,
        write.cpu,
    );
    size
}

/// Re-compresses the model part of `file` at several deflate levels.
fn deflate_levels(file: &Path) {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(file).unwrap()).unwrap();
    let mut xml = Vec::new();
    let t = Instant::now();
    zip.by_name("3D/3dmodel.model")
        .unwrap()
        .read_to_end(&mut xml)
        .unwrap();
    println!(
        "model part: {} B of XML, inflated in {:.3} s (the reader's share of unpacking)",
        xml.len(),
        t.elapsed().as_secs_f64()
    );
    for level in [1, 2, 3, 4, 5, 6, 7, 8, 9] {
        let deflate = || {
            let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated)
                .compression_level(Some(level));
            w.start_file("m", opts).unwrap();
            w.write_all(&xml).unwrap();
            w.finish().unwrap().into_inner().len()
        };
        let n = deflate();
        let t = best_of(3, deflate);
        println!(
            "  deflate level {level}: {n:>10} B  {:.3} s wall (best of 3), {:.3} s CPU (mean)",
            t.wall, t.cpu
        );
    }
}

fn main() {
    let mut files: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if files.is_empty() {
        files = std::fs::read_dir("/work/shared/models")
            .map(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|e| e == "stl"))
                    .collect()
            })
            .unwrap_or_default();
        files.sort();
    }
    let dir = tempfile::tempdir().unwrap();
    for f in &files {
        measure(
            &f.file_stem().unwrap().to_string_lossy(),
            &solidtex_stl::read_stl(f).expect("read stl"),
            dir.path(),
        );
    }
    if std::env::var_os("NO_BOX").is_some() {
        return;
    }
    let mut big = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 410);
    let bump = |p: Vec3| 0.15 * ((p.x * 1.9).sin() + (p.y * 1.9).sin() + (p.z * 1.9).sin());
    big.transform_positions(|p| p + (p - Vec3::splat(10.0)).normalize() * bump(p));
    // Kept in /tmp, to be opened in a slicer (`prusa-slicer --info /tmp/displaced_box_410_after.3mf`).
    measure("displaced_box_410", &big, Path::new("/tmp"));
}
