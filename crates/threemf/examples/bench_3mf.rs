//! 3MF size and speed: real models (binary STL, welded exactly) and a ~2 M-triangle displaced
//! box as after remeshing and texturing; plus, for each, the deflate level trade-off on the
//! ordered model part.
//!
//! `cargo run --release -p solidtex-3mf --example bench_3mf [-- FILE.stl ...]`
//! (default: every `*.stl` in /work/shared/models). Leaves /tmp/displaced_box_410.3mf behind.

#![allow(clippy::print_stdout)] // a benchmark reports on stdout

use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use solidtex_3mf::{read_3mf, write_3mf};
use solidtex_mesh::order::spatially_ordered;
use solidtex_mesh::primitives::box_mesh;
use solidtex_mesh::{Mesh, Vec3};

/// Measures `mesh` as given and in the spatial order `solidtex` writes 3MF in.
fn measure(name: &str, mesh: &Mesh, dir: &Path) {
    measure_one(name, mesh, dir);
    let ordered = format!("{name} (ordered)");
    measure_one(&ordered, &spatially_ordered(mesh), dir);
    deflate_levels(&dir.join(format!("{}.3mf", ordered.replace(' ', "_"))));
}

fn measure_one(name: &str, mesh: &Mesh, dir: &Path) {
    let path = dir.join(format!("{}.3mf", name.replace(' ', "_")));
    let t = Instant::now();
    write_3mf(&path, mesh).expect("write");
    let write_s = t.elapsed().as_secs_f64();
    let size = std::fs::metadata(&path).unwrap().len();
    let t = Instant::now();
    let back = read_3mf(&path).expect("read");
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(&back, mesh, "round trip of {name}");
    let stl = 84 + 50 * mesh.triangle_count() as u64;
    println!(
        "{name:<34} {:>9} tri {:>9} vtx  STL {:>10} B  3MF {:>9} B  ratio {:>5.2}  write {write_s:.3} s  read {read_s:.3} s",
        mesh.triangle_count(),
        mesh.vertex_count(),
        stl,
        size,
        stl as f64 / size as f64
    );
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
    for level in [1, 2, 3, 4, 5, 6, 9] {
        let t = Instant::now();
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .compression_level(Some(level));
        w.start_file("m", opts).unwrap();
        w.write_all(&xml).unwrap();
        let n = w.finish().unwrap().into_inner().len();
        println!(
            "  deflate level {level}: {n:>10} B  {:.3} s",
            t.elapsed().as_secs_f64()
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
    let mut big = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 410);
    let bump = |p: Vec3| 0.15 * ((p.x * 1.9).sin() + (p.y * 1.9).sin() + (p.z * 1.9).sin());
    big.transform_positions(|p| p + (p - Vec3::splat(10.0)).normalize() * bump(p));
    // Kept in /tmp, to be opened in a slicer (`prusa-slicer --info /tmp/displaced_box_410.3mf`).
    measure("displaced_box_410", &big, Path::new("/tmp"));
}
