//! Input that is not a part at all: a triangle soup (millions of intersecting pairs) and
//! absurd coordinates (a corrupt vertex at 1e30). `check`, `info` and `repair` answer with a
//! bounded cost and name what is wrong (audit11 G15, G2).

use std::path::{Path, PathBuf};

use solidtex_mesh::{Mesh, Vec3, primitives};
use solidtex_stl::{StlFormat, write_stl};

use crate::support::*;

fn save(dir: &Path, name: &str, mesh: &Mesh) -> PathBuf {
    let p = dir.join(name);
    write_stl(&p, mesh, StlFormat::Binary).expect("write test STL");
    p
}

/// The 20 mm cube (12 triangles) with its corner (20, 20, 20) moved to (1e30, 1e30, 1e30); the
/// vertex index in the file as read back (welded in order of appearance).
fn cube_with_corrupt_corner(dir: &Path) -> (PathBuf, usize) {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let corner = Vec3::splat(20.0);
    m.positions
        .iter_mut()
        .filter(|p| **p == corner)
        .for_each(|p| *p = Vec3::splat(1e30));
    let path = save(dir, "corrupt.stl", &m);
    let read = read_mesh(&path);
    let v = read
        .positions
        .iter()
        .position(|&p| p == Vec3::splat(1e30))
        .unwrap();
    (path, v)
}

#[test]
fn a_corrupt_far_vertex_is_named_not_called_inside_out() {
    let dir = tempdir();
    let (path, v) = cube_with_corrupt_corner(dir.path());
    let file = path.to_str().unwrap();
    let named =
        format!("vertex {v} at (1.000e30, 1.000e30, 1.000e30) lies 1.000e30 mm from the rest");

    let out = solidtex(&["check", file]);
    assert_eq!(out.code, 1, "{out:?}");
    assert!(out.stdout.contains(&named), "{}", out.stdout);
    assert!(
        out.stdout.contains("is a coordinate corrupt"),
        "{}",
        out.stdout
    );
    assert!(!out.stdout.contains("inside-out"), "{}", out.stdout);
    let j = solidtex(&["check", file, "--json"]).json();
    assert_eq!(j["implausible_extent"], true);
    assert_eq!(j["outward"], true);
    assert_eq!(j["reasons"].as_array().unwrap().len(), 1, "{j}");

    let out = solidtex(&["info", file]);
    out.assert_ok();
    assert!(
        out.stderr.contains(&format!("warning: {named}")),
        "{}",
        out.stderr
    );
    assert!(
        out.stdout
            .contains("winding                consistent, outward"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout.contains(".. [1.000e30, 1.000e30, 1.000e30] mm"),
        "{}",
        out.stdout
    );
    let j = solidtex(&["info", file, "--json"]).json();
    assert!(
        j["warnings"][0].as_str().unwrap().starts_with(&named),
        "{j}"
    );

    let output = dir.path().join("out.stl");
    let out = solidtex(&["run", "repair", file, "-o", output.to_str().unwrap()]);
    out.assert_fails(2, &[&named, "is a coordinate corrupt", "nothing written"]);
    assert!(!out.stderr.contains("degenerate"), "{}", out.stderr);
    assert!(!output.exists());
}

#[test]
fn a_part_in_absurd_units_is_not_print_ready() {
    let dir = tempdir();
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    m.transform_positions(|p| p * 5e28);
    let path = save(dir.path(), "huge.stl", &m);
    let out = solidtex(&["check", path.to_str().unwrap()]);
    assert_eq!(out.code, 1, "{out:?}");
    assert!(
        out.stdout
            .contains("the part is 1.000e30 mm across, larger than any printer"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout.contains("is it in the wrong units"),
        "{}",
        out.stdout
    );
}

/// 5 000 random triangles across a 10 mm box: about 3 M intersecting pairs. The count stops at
/// the cap (1 000 000), said as "at least", and the run repeats exactly.
#[test]
fn a_triangle_soup_is_counted_up_to_the_cap() {
    let dir = tempdir();
    let mut seed = 2026u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32 * 10.0
    };
    let n = 5000u32;
    let positions = (0..3 * n)
        .map(|_| Vec3::new(next(), next(), next()))
        .collect();
    let triangles = (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    let path = save(dir.path(), "soup.stl", &Mesh::new(positions, triangles));
    let file = path.to_str().unwrap();

    let out = solidtex(&["check", file]);
    assert_eq!(out.code, 1, "{out:?}");
    assert!(
        out.stdout.contains(
            "at least 1000000 self-intersecting triangle pairs (counting stopped there; first: \
             triangles 0 and "
        ),
        "{}",
        out.stdout
    );
    assert!(out.stdout.contains("15000 open edges"), "{}", out.stdout);
    let j = solidtex(&["check", file, "--json"]).json();
    assert_eq!(j["self_intersecting_pairs"], 1_000_000);
    assert_eq!(j["self_intersecting_pairs_capped"], true);
    assert!(j["self_intersecting_triangles"].is_null(), "{j}");
    let again = solidtex(&["check", file, "--json"]).json();
    assert_eq!(j, again);
}

/// audit21 F5: the 20 mm cube scaled to 20 nm is no part (check refuses it, `run` writes
/// nothing); scaled to 0.02 mm (exported in metres) it is a part, and `info` says what to do.
#[test]
fn a_part_below_a_micrometre_is_refused_a_metres_export_warned() {
    let dir = tempdir();
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let scaled = |factor: f32, name: &str| {
        let mut m = cube.clone();
        m.transform_positions(|p| p * factor);
        save(dir.path(), name, &m)
    };
    let nano = scaled(1e-6, "nano.stl");
    let out = solidtex(&["check", nano.to_str().unwrap()]);
    assert_eq!(out.code, 1, "{out:?}");
    assert!(
        out.stdout.contains("smaller than any printer can make"),
        "{}",
        out.stdout
    );
    let pipeline = write(dir.path(), "p.json", r#"{"stages": [{"stage": "check"}]}"#);
    let output = dir.path().join("out.stl");
    let out = solidtex(&[
        "run",
        pipeline.to_str().unwrap(),
        nano.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ]);
    assert_ne!(out.code, 0, "{out:?}");
    assert!(!output.exists());

    let metres = scaled(0.001, "metres.stl");
    solidtex(&["check", metres.to_str().unwrap()]).assert_ok();
    let out = solidtex(&["info", metres.to_str().unwrap()]);
    out.assert_ok();
    assert!(
        out.stderr
            .contains("the part is only 0.0200 mm across: if it was exported in metres"),
        "{}",
        out.stderr
    );
}

/// A decimate tolerance below the spacing of the part's `f32` coordinates is refused before any
/// collapse on a part with faces off the axis planes, with no output (audit25 F3: 1e-9 mm on the
/// pulley ran 23 s and four passes before it failed); a box, whose faces hold any tolerance,
/// decimates; `texture --tolerance` is refused before any stage runs.
#[test]
fn a_tolerance_below_the_coordinate_spacing_is_refused_before_any_work() {
    let dir = tempdir();
    let pipeline = dir.path().join("tiny.json");
    std::fs::write(
        &pipeline,
        r#"{"stages": [{"stage": "decimate", "tolerance": 1e-9}]}"#,
    )
    .unwrap();
    let out_path = dir.path().join("out.stl");
    let (p, o) = (pipeline.to_str().unwrap(), out_path.to_str().unwrap());
    let sphere = save(
        dir.path(),
        "sphere.stl",
        &primitives::uv_sphere(Vec3::splat(5.0), 10.0, 24, 12),
    );
    let out = solidtex(&["run", p, sphere.to_str().unwrap(), "-o", o]);
    assert_eq!(out.code, 2, "{out:?}");
    assert!(
        out.stderr
            .contains("the tolerance 0.000000001 mm is below the spacing of `f32` coordinates")
            && out.stderr.contains("faces off the axis planes"),
        "{}",
        out.stderr
    );
    assert!(!out_path.exists());
    let cube = save(
        dir.path(),
        "cube.stl",
        &primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 4),
    );
    let out = solidtex(&["run", p, cube.to_str().unwrap(), "-o", o]);
    out.assert_ok();
    assert!(out_path.exists());
    std::fs::remove_file(&out_path).unwrap();
    let c = cube.to_str().unwrap();
    let out = solidtex(&[
        "texture",
        c,
        "-o",
        o,
        "--pattern",
        "dots",
        "--tolerance",
        "1e-9",
    ]);
    assert_eq!(out.code, 2, "{out:?}");
    assert!(
        out.stderr.contains("is below the spacing"),
        "{}",
        out.stderr
    );
    assert!(!out_path.exists());
}
