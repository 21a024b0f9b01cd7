//! One test per malformed file in `fixtures/bad/`: the error names the file, the problem and
//! where it is. Expected numbers follow from how `fixtures/bad/make_bad.py` builds each file
//! (2-triangle square; triangle t at byte 84 + 50t, vertex v at 84 + 50t + 12 + 12v).

use std::path::{Path, PathBuf};

use solidtex_stl::{AsciiProblem, Location, StlError, read_stl, read_stl_bytes};

fn bad(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/bad")
        .join(name)
}

/// Reads the fixture both from the path and from memory; both must fail with the same
/// message (apart from the file name), which must name the file.
fn error_of(name: &str) -> (StlError, String) {
    let path = bad(name);
    let err = read_stl(&path).expect_err(name);
    let msg = err.to_string();
    assert!(msg.contains(name), "message does not name the file: {msg}");
    assert_eq!(err.file(), path.display().to_string());
    let bytes = std::fs::read(&path).unwrap();
    let mem = read_stl_bytes(&bytes, "<mem>").expect_err(name).to_string();
    assert_eq!(
        mem.replace("<mem>", ""),
        msg.replace(&path.display().to_string(), "")
    );
    (err, msg)
}

fn assert_contains(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "expected `{p}` in: {msg}");
    }
}

#[test]
fn empty_file() {
    let (e, msg) = error_of("empty.stl");
    assert!(matches!(e, StlError::Empty { .. }), "{e:?}");
    assert_contains(&msg, &["empty", "0 bytes"]);
}

#[test]
fn shorter_than_header() {
    let (e, msg) = error_of("too_short.stl");
    assert!(matches!(e, StlError::TooShort { len: 40, .. }), "{e:?}");
    assert_contains(&msg, &["only 40 bytes", "84-byte"]);
}

#[test]
fn count_larger_than_data() {
    let (e, msg) = error_of("count_too_large.stl");
    assert!(
        matches!(
            e,
            StlError::SizeMismatch {
                claimed: 5,
                needed: 334,
                actual: 184,
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &[
            "claims 5 triangles",
            "needs 334 bytes",
            "has 184 bytes",
            "150 bytes missing",
            "2 whole triangles",
        ],
    );
}

#[test]
fn count_smaller_than_data() {
    let (e, msg) = error_of("count_too_small.stl");
    assert!(
        matches!(
            e,
            StlError::SizeMismatch {
                claimed: 1,
                needed: 134,
                actual: 184,
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &[
            "claims 1 triangles",
            "needs 134 bytes",
            "2 whole triangles, 1 more than claimed",
        ],
    );
}

#[test]
fn trailing_garbage() {
    let (e, msg) = error_of("trailing_garbage.stl");
    assert!(
        matches!(
            e,
            StlError::SizeMismatch {
                claimed: 2,
                needed: 184,
                actual: 191,
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(&msg, &["7 bytes of trailing data", "byte offset 184"]);
}

#[test]
fn huge_claimed_count_is_not_allocated() {
    let (e, msg) = error_of("huge_count.stl");
    let needed = 84 + 50 * u64::from(u32::MAX);
    assert!(
        matches!(
            e,
            StlError::SizeMismatch {
                claimed: u32::MAX,
                actual: 184,
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &[
            "claims 4294967295 triangles",
            &format!("needs {needed} bytes"),
        ],
    );
}

#[test]
fn nan_coordinate() {
    let (e, msg) = error_of("nan_coordinate.stl");
    let offset = 84 + 50 + 12 + 12 + 4;
    assert!(
        matches!(e, StlError::NonFinite { triangle: 1, vertex: 1, axis: 'y', location: Location::Byte(o), .. } if o == offset),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &[
            "triangle 1 vertex 1",
            "y coordinate is NaN",
            &format!("byte offset {offset}"),
        ],
    );
}

#[test]
fn infinite_coordinate() {
    let (e, msg) = error_of("inf_coordinate.stl");
    let offset = 84 + 12 + 24 + 8;
    assert!(
        matches!(e, StlError::NonFinite { triangle: 0, vertex: 2, axis: 'z', location: Location::Byte(o), .. } if o == offset),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &[
            "triangle 0 vertex 2",
            "z coordinate is inf",
            &format!("byte offset {offset}"),
        ],
    );
}

#[test]
fn binary_with_solid_header_and_wrong_count_reports_binary_problem() {
    let (e, msg) = error_of("solid_header_bad_count.stl");
    assert!(
        matches!(
            e,
            StlError::SizeMismatch {
                claimed: 3,
                needed: 234,
                actual: 184,
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(&msg, &["begins with `solid`", "not ASCII STL"]);
}

#[test]
fn ascii_malformed_number() {
    let (e, msg) = error_of("ascii_malformed_number.stl");
    assert!(
        matches!(&e, StlError::Ascii { line: 5, problem: AsciiProblem::MalformedNumber { token, .. }, .. } if token == "2.x"),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &["line 5", "`2.x`", "y coordinate of vertex 1 of facet 0"],
    );
}

#[test]
fn ascii_missing_endsolid() {
    let (e, msg) = error_of("ascii_missing_endsolid.stl");
    // The file has 8 lines; the solid opened on line 1 is never closed.
    assert!(
        matches!(
            e,
            StlError::Ascii {
                line: 8,
                problem: AsciiProblem::MissingEndsolid { opened: 1 },
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(&msg, &["line 8", "without `endsolid`"]);
}

#[test]
fn ascii_facet_with_four_vertices() {
    let (e, msg) = error_of("ascii_four_vertices.stl");
    assert!(
        matches!(
            e,
            StlError::Ascii {
                line: 9,
                problem: AsciiProblem::VertexCount { facet: 1, count: 4 },
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(&msg, &["line 9", "facet 1", "4 vertices", "exactly 3"]);
}

#[test]
fn ascii_facet_with_two_vertices() {
    let (e, msg) = error_of("ascii_two_vertices.stl");
    assert!(
        matches!(
            e,
            StlError::Ascii {
                line: 2,
                problem: AsciiProblem::VertexCount { facet: 0, count: 2 },
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(&msg, &["line 2", "2 vertices"]);
}

#[test]
fn ascii_infinite_coordinate() {
    let (e, msg) = error_of("ascii_inf_coordinate.stl");
    assert!(
        matches!(
            e,
            StlError::NonFinite {
                triangle: 0,
                vertex: 2,
                axis: 'z',
                location: Location::Line(6),
                ..
            }
        ),
        "{e:?}"
    );
    assert_contains(
        &msg,
        &["triangle 0 vertex 2", "z coordinate is inf", "line 6"],
    );
}

#[test]
fn ascii_trailing_garbage() {
    let (e, msg) = error_of("ascii_trailing_garbage.stl");
    assert!(
        matches!(&e, StlError::Ascii { line: 10, problem: AsciiProblem::TrailingData { found }, .. } if found == "this"),
        "{e:?}"
    );
    assert_contains(&msg, &["line 10", "after `endsolid`"]);
}

/// NUL padding after an ASCII file's `endsolid` is named as such, not read as a binary header
/// with an absurd triangle count (audit25 F7: "binary STL header claims 170929712 triangles").
#[test]
fn ascii_with_nul_padding() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/ascii/cube20_12_ascii.stl");
    let mut bytes = std::fs::read(path).unwrap();
    bytes.extend_from_slice(&[0; 10]);
    let e = read_stl_bytes(&bytes, "padded.stl").unwrap_err();
    assert!(
        matches!(&e, StlError::Ascii { problem: AsciiProblem::TrailingData { found }, .. } if found.len() == 10),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("10 NUL bytes after `endsolid`"),
        "{e}"
    );
}

#[test]
fn directory() {
    let path = bad("directory.stl");
    let e = read_stl(&path).unwrap_err();
    assert!(matches!(e, StlError::IsDirectory { .. }), "{e:?}");
    assert_contains(&e.to_string(), &["directory.stl", "is a directory"]);
}

#[test]
fn missing_file() {
    let path = bad("does_not_exist.stl");
    let e = read_stl(&path).unwrap_err();
    assert!(
        matches!(&e, StlError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound),
        "{e:?}"
    );
    assert_contains(&e.to_string(), &["does_not_exist.stl", "cannot read"]);
}

#[test]
fn every_bad_fixture_is_covered() {
    // A new fixture without a test above would silently go untested.
    let tested = [
        "empty.stl",
        "too_short.stl",
        "count_too_large.stl",
        "count_too_small.stl",
        "trailing_garbage.stl",
        "huge_count.stl",
        "nan_coordinate.stl",
        "inf_coordinate.stl",
        "solid_header_bad_count.stl",
        "ascii_malformed_number.stl",
        "ascii_missing_endsolid.stl",
        "ascii_four_vertices.stl",
        "ascii_two_vertices.stl",
        "ascii_inf_coordinate.stl",
        "ascii_trailing_garbage.stl",
        "directory.stl",
    ];
    for entry in std::fs::read_dir(bad("")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".stl") {
            assert!(tested.contains(&name.as_str()), "untested fixture {name}");
            assert!(read_stl(&bad(&name)).is_err(), "{name} must be rejected");
        }
    }
}

#[test]
fn first_non_finite_of_a_large_binary_is_reported() {
    // Large enough for the parallel weld; two bad coordinates, the earlier one must be named.
    let mesh = solidtex_mesh::primitives::box_mesh(glam::Vec3::ZERO, glam::Vec3::ONE, 40);
    let mut bytes = Vec::new();
    solidtex_stl::write_stl_to(&mut bytes, &mesh, solidtex_stl::StlFormat::Binary).unwrap();
    let at = |t: usize, v: usize, axis: usize| 84 + 50 * t + 12 + 12 * v + 4 * axis;
    bytes[at(15_000, 2, 0)..at(15_000, 2, 0) + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    bytes[at(9_001, 1, 2)..at(9_001, 1, 2) + 4].copy_from_slice(&f32::NEG_INFINITY.to_le_bytes());
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for weld in [
            solidtex_stl::WeldMethod::Hash,
            solidtex_stl::WeldMethod::Sort,
        ] {
            let opts = solidtex_stl::ReadOptions { weld };
            let e = pool
                .install(|| solidtex_stl::read_stl_bytes_with(&bytes, "big.stl", &opts))
                .unwrap_err();
            let offset = at(9_001, 1, 2) as u64;
            assert!(
                matches!(e, StlError::NonFinite { triangle: 9_001, vertex: 1, axis: 'z', location: Location::Byte(o), .. } if o == offset),
                "{threads} threads {weld:?}: {e:?}"
            );
            assert!(e.to_string().contains("-inf"), "{e}");
        }
    }
}

#[test]
fn text_that_is_not_stl_says_so() {
    let text = "This is a README, not a mesh. It is long enough to hold a binary STL header of 84 bytes.\n";
    let e = read_stl_bytes(text.as_bytes(), "notes.txt").unwrap_err();
    assert!(matches!(e, StlError::SizeMismatch { .. }), "{e:?}");
    assert_contains(
        &e.to_string(),
        &["notes.txt", "does not begin with `solid`"],
    );
}
