//! Writing: round trips, facet normals, header, atomic replacement.

use std::io::Write;

use glam::Vec3;
use solidtex_mesh::{Mesh, primitives};
use solidtex_stl::{StlError, StlFormat, read_stl, read_stl_bytes, weld, write_stl, write_stl_to};

/// A primitive renumbered into first-occurrence order, the order the reader produces.
fn canonical(mesh: &Mesh) -> Mesh {
    let soup: Vec<[Vec3; 3]> = (0..mesh.triangles.len()).map(|t| mesh.corners(t)).collect();
    weld(&soup)
}

fn meshes() -> Vec<Mesh> {
    vec![
        primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11),
        primitives::uv_sphere(Vec3::new(1.5, -2.0, 0.25), 7.3, 24, 12),
        primitives::cylinder(3.3, 10.1, 17, 3),
        primitives::grid_plate(5.0, 4),
    ]
}

#[test]
fn write_then_read_gives_the_same_mesh_in_both_formats() {
    let dir = tempfile::tempdir().unwrap();
    for (i, mesh) in meshes().iter().enumerate() {
        let expected = canonical(mesh);
        // The primitives are welded already: renumbering must not change the vertex count.
        assert_eq!(expected.positions.len(), mesh.positions.len());
        for format in [StlFormat::Binary, StlFormat::Ascii] {
            let path = dir.path().join(format!("m{i}_{format:?}.stl"));
            write_stl(&path, mesh, format).unwrap();
            let back = read_stl(&path).unwrap();
            assert_eq!(back, expected, "mesh {i} {format:?}");
            // And corner for corner against the original numbering.
            for t in 0..mesh.triangles.len() {
                assert_eq!(back.corners(t), mesh.corners(t));
            }
        }
    }
}

#[test]
fn odd_values_round_trip_exactly() {
    // Subnormal, huge, negative and tiny values; -0.0 welds with +0.0 and comes back as +0.0.
    let p = [
        Vec3::new(1e-40, -3.4e38, 0.1),
        Vec3::new(-0.0, 123_456.79, -1.0e-7),
        Vec3::new(0.0, f32::MIN_POSITIVE, 7.0),
        Vec3::new(0.0, 1e-40, 0.1),
    ];
    let mesh = Mesh::new(p.to_vec(), vec![[0, 1, 2], [2, 1, 3]]);
    for format in [StlFormat::Binary, StlFormat::Ascii] {
        let mut bytes = Vec::new();
        write_stl_to(&mut bytes, &mesh, format).unwrap();
        let back = read_stl_bytes(&bytes, "<mem>").unwrap();
        for t in 0..2 {
            let (a, b) = (back.corners(t), mesh.corners(t));
            for k in 0..3 {
                // Bitwise equal except the sign of zero.
                let bits = |v: Vec3| v.to_array().map(|x| if x == 0.0 { 0 } else { x.to_bits() });
                assert_eq!(bits(a[k]), bits(b[k]), "{format:?} t{t} k{k}");
            }
        }
        assert!(
            back.positions
                .iter()
                .all(|v| v.to_array().iter().all(|x| x.to_bits() != 0x8000_0000))
        );
    }
}

/// The 50-byte records of a binary STL.
fn records(bytes: &[u8]) -> Vec<[f32; 12]> {
    bytes[84..]
        .chunks_exact(50)
        .map(|r| {
            std::array::from_fn(|k| f32::from_le_bytes(r[4 * k..4 * k + 4].try_into().unwrap()))
        })
        .collect()
}

#[test]
fn binary_header_and_facet_normals() {
    let mesh = primitives::box_mesh(Vec3::new(-1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 9.0), 3);
    let mut bytes = Vec::new();
    write_stl_to(&mut bytes, &mesh, StlFormat::Binary).unwrap();
    let header = String::from_utf8_lossy(&bytes[..80]);
    let text = format!(
        "binary STL written by solidtex {}",
        env!("CARGO_PKG_VERSION")
    );
    assert!(header.starts_with(&text), "{header}");
    // NUL padding, and never a leading `solid` that format sniffers take for ASCII.
    assert!(bytes[text.len()..80].iter().all(|&b| b == 0), "{header}");
    assert!(!bytes.starts_with(b"solid"));
    assert_eq!(
        u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize,
        mesh.triangles.len()
    );
    assert_eq!(bytes.len(), 84 + 50 * mesh.triangles.len());
    let center = Vec3::new(1.5, 3.5, 6.0);
    for (t, rec) in records(&bytes).iter().enumerate() {
        let n = Vec3::new(rec[0], rec[1], rec[2]);
        // A box face normal is the unit axis pointing away from the centre.
        let c = mesh.corners(t);
        let offset = (c[0] + c[1] + c[2]) / 3.0 - center;
        let axis = [offset.x / 2.5, offset.y / 1.5, offset.z / 3.0]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map(|(a, v)| Vec3::AXES[a] * v.signum())
            .unwrap();
        assert_eq!(n, axis, "triangle {t}");
        assert_eq!(
            &rec[3..],
            &[c[0].to_array(), c[1].to_array(), c[2].to_array()].concat()[..]
        );
    }
}

#[test]
fn sloped_and_degenerate_normals() {
    let p = vec![
        Vec3::ZERO,
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, 3.0, 4.0),
        Vec3::new(4.0, 0.0, 0.0),
    ];
    // Triangle 1 is degenerate (collinear), triangle 2 has a repeated vertex.
    let mesh = Mesh::new(p, vec![[0, 1, 2], [0, 1, 3], [2, 2, 1]]);
    let mut bytes = Vec::new();
    write_stl_to(&mut bytes, &mesh, StlFormat::Binary).unwrap();
    let r = records(&bytes);
    // (2,0,0) × (0,3,4) = (0,-8,6), length 10.
    let expected = [0.0f32, -0.8, 0.6];
    for (got, want) in r[0][..3].iter().zip(expected) {
        assert!((got - want).abs() <= f32::EPSILON, "{got} vs {want}");
    }
    assert_eq!(&r[1][..3], &[0.0, 0.0, 0.0]);
    assert_eq!(&r[2][..3], &[0.0, 0.0, 0.0]);
}

#[test]
fn invalid_mesh_is_refused_and_existing_file_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.stl");
    std::fs::write(&path, b"previous contents").unwrap();
    let out_of_range = Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2], [0, 1, 7]]);
    let e = write_stl(&path, &out_of_range, StlFormat::Binary).unwrap_err();
    assert!(matches!(e, StlError::InvalidMesh { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("triangle 1 corner 2 refers to vertex 7"),
        "{e}"
    );
    let nan = Mesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::NAN, 0.0)],
        vec![[0, 1, 2]],
    );
    let e = write_stl(&path, &nan, StlFormat::Ascii).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"previous contents");
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names,
        vec![std::ffi::OsString::from("keep.stl")],
        "no temporary file left"
    );
}

#[test]
fn replacing_an_existing_file_is_complete_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.stl");
    std::fs::write(&path, vec![7u8; 100_000]).unwrap();
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 2);
    write_stl(&path, &mesh, StlFormat::Binary).unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 84 + 50 * 48);
    assert_eq!(read_stl(&path).unwrap(), canonical(&mesh));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn write_errors_are_reported_not_panicked() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    // Target is a directory.
    let e = write_stl(dir.path(), &mesh, StlFormat::Binary).unwrap_err();
    assert!(matches!(e, StlError::IsDirectory { .. }), "{e:?}");
    // Target directory does not exist: nothing is created.
    let missing = dir.path().join("no/such/dir/out.stl");
    let e = write_stl(&missing, &mesh, StlFormat::Binary).unwrap_err();
    assert!(matches!(e, StlError::Write { .. }), "{e:?}");
    assert!(e.to_string().contains("out.stl"), "{e}");
    assert!(!dir.path().join("no").exists());

    // A writer that fails half way.
    struct Failing(usize);
    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.0 < buf.len() {
                return Err(std::io::Error::other("disk full"));
            }
            self.0 -= buf.len();
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    for format in [StlFormat::Binary, StlFormat::Ascii] {
        let e = write_stl_to(&mut Failing(100), &mesh, format).unwrap_err();
        assert!(e.to_string().contains("cannot write"), "{e}");
        // The reason is the error's source (error-chain reporters print it after the message).
        let source = std::error::Error::source(&e).expect("the I/O error as the source");
        assert!(source.to_string().contains("disk full"), "{source}");
    }
}

#[test]
fn empty_mesh_round_trips() {
    for format in [StlFormat::Binary, StlFormat::Ascii] {
        let mut bytes = Vec::new();
        write_stl_to(&mut bytes, &Mesh::default(), format).unwrap();
        assert_eq!(read_stl_bytes(&bytes, "<mem>").unwrap(), Mesh::default());
    }
}
