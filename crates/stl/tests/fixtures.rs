//! The shipped fixtures read as the generator says, in both formats, and the reader agrees with
//! `stl_io` (an independent implementation) on every shared real-world model.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use solidtex_stl::{ReadOptions, StlFormat, WeldMethod, read_stl, read_stl_with};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

#[test]
fn generated_fixtures_have_the_generator_counts() {
    // Counts printed by make_fixtures.py (its own numpy weld), see fixtures/README.md.
    for (name, tris, verts) in [
        ("cube20_grid.stl", 1452, 728),
        ("cube20_12.stl", 12, 8),
        ("cyl_r10_h30.stl", 256, 130),
        ("sphere_r15.stl", 5120, 2562),
    ] {
        let (mesh, report) = read_stl_with(&fixture(name), &ReadOptions::default()).unwrap();
        assert_eq!(report.format, StlFormat::Binary, "{name}");
        assert_eq!(
            (mesh.triangles.len(), mesh.positions.len()),
            (tris, verts),
            "{name}"
        );
        assert_eq!(report.triangles, tris);
        assert_eq!(report.vertices_after_weld, verts);
        assert_eq!(report.bytes, 84 + 50 * tris as u64);
        assert_eq!(report.name, "bench stlutil binary STL");
    }
}

#[test]
fn cube20_grid_is_the_20mm_cube() {
    let mesh = read_stl(&fixture("cube20_grid.stl")).unwrap();
    let bb = mesh.bounding_box();
    assert_eq!(bb.min, glam::Vec3::ZERO);
    assert_eq!(bb.max, glam::Vec3::splat(20.0));
    assert!((mesh.area() - 6.0 * 400.0).abs() < 1e-6, "{}", mesh.area());
    assert!(
        (mesh.signed_volume() - 8000.0).abs() < 1e-6,
        "{}",
        mesh.signed_volume()
    );
}

#[test]
fn ascii_fixtures_equal_their_binary_sources() {
    for (ascii, binary, name) in [
        ("ascii/cube20_12_ascii.stl", "cube20_12.stl", "cube20_12"),
        (
            "ascii/cyl_r10_h30_ascii.stl",
            "cyl_r10_h30.stl",
            "cyl_r10_h30",
        ),
    ] {
        let (a, report) = read_stl_with(&fixture(ascii), &ReadOptions::default()).unwrap();
        assert_eq!(report.format, StlFormat::Ascii);
        assert_eq!(report.name, name);
        assert_eq!(a, read_stl(&fixture(binary)).unwrap(), "{ascii}");
    }
}

#[test]
fn binary_file_whose_header_starts_with_solid_is_binary() {
    let (mesh, report) =
        read_stl_with(&fixture("binary_solid_header.stl"), &ReadOptions::default()).unwrap();
    assert_eq!(report.format, StlFormat::Binary);
    assert!(report.name.starts_with("solid "));
    assert_eq!(mesh, read_stl(&fixture("cube20_12.stl")).unwrap());
}

#[test]
fn defect_fixtures_are_valid_stl() {
    // Bad topology, valid files: they must read (the CLI reports their defects).
    for name in [
        "bad_open",
        "bad_flipped_face",
        "bad_inside_out",
        "bad_bowtie_vertex",
        "bad_shared_edge",
        "bad_overlap",
        "bad_degenerate",
    ] {
        let mesh = read_stl(&fixture(&format!("defects/{name}.stl"))).unwrap();
        assert!(!mesh.triangles.is_empty(), "{name}");
    }
}

/// Compares our reading of `path` with stl_io's: same triangles corner for corner, and the
/// same vertex numbering (both number vertices by first occurrence), with -0.0 = +0.0 on our
/// side.
fn cross_check(path: &Path) {
    let mut file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let peer = stl_io::read_stl(&mut file).unwrap();
    for method in [WeldMethod::Hash, WeldMethod::Sort] {
        let (ours, _) = read_stl_with(path, &ReadOptions { weld: method }).unwrap();
        assert_eq!(ours.triangles.len(), peer.faces.len(), "{}", path.display());
        for (t, face) in peer.faces.iter().enumerate() {
            for k in 0..3 {
                let p = peer.vertices[face.vertices[k]].0;
                let q = ours.positions[ours.triangles[t][k] as usize].to_array();
                assert_eq!(p, q, "{} triangle {t} corner {k}", path.display());
            }
        }
        // Unique canonical coordinates of the peer's vertices = our vertex count.
        let unique: BTreeSet<[u32; 3]> = peer
            .vertices
            .iter()
            .map(|v| v.0.map(|x| if x == 0.0 { 0 } else { x.to_bits() }))
            .collect();
        assert_eq!(ours.positions.len(), unique.len(), "{}", path.display());
        let has_negative_zero = peer
            .vertices
            .iter()
            .any(|v| v.0.iter().any(|x| x.to_bits() == 0x8000_0000));
        if !has_negative_zero {
            let peer_tris: Vec<[u32; 3]> = peer
                .faces
                .iter()
                .map(|f| f.vertices.map(|v| v as u32))
                .collect();
            assert_eq!(ours.triangles, peer_tris, "{}", path.display());
        }
    }
}

#[test]
fn agrees_with_stl_io_on_shared_models_and_fixtures() {
    let mut checked = 0;
    // `shared/` lies beside the repository, on developer machines and in CI alike.
    let models = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models"
    ));
    // Missing, the models' half would be skipped and the fixtures alone meet a bare count
    // (audit21 F8): the README says these tests need `../shared/models`.
    let entries = std::fs::read_dir(models)
        .unwrap_or_else(|e| panic!("{}: {e} (README: ../shared/models)", models.display()));
    for e in entries {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "stl") {
            cross_check(&path);
            checked += 1;
        }
    }
    let shared = checked;
    for name in [
        "cube20_grid.stl",
        "sphere_r15.stl",
        "cyl_r10_h30.stl",
        "ascii/cube20_12_ascii.stl",
        "ascii/cyl_r10_h30_ascii.stl",
    ] {
        cross_check(&fixture(name));
        checked += 1;
    }
    // The six models of ../shared/models/README.md, and the five fixtures.
    assert!(
        shared >= 6 && checked == shared + 5,
        "{shared} models, {checked} files"
    );
}
