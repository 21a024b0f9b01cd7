//! 3MF tests: exact round trip, size against binary STL, transforms and units, bad inputs, and
//! that PrusaSlicer opens what we write.

use std::io::{Cursor, Write};
use std::path::Path;

use proptest::prelude::*;
use solidtex_3mf::{
    ErrorKind, InvalidMesh, MAX_NESTING, ReadReport, WriteOptions, WriteOrder, read_3mf,
    read_3mf_from, read_3mf_from_reported, write_3mf, write_3mf_to, write_3mf_to_with,
    write_3mf_with,
};
use solidtex_mesh::order::spatially_ordered;
use solidtex_mesh::primitives::{box_mesh, uv_sphere};
use solidtex_mesh::{Mesh, Vec3};

const CORE: &str = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02";

/// A package with the given parts (name, content), written with the zip crate directly.
fn package(parts: &[(&str, &str)]) -> Vec<u8> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    for (name, content) in parts {
        zip.start_file(*name, zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(content.as_bytes()).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

const RELS: &str = r#"<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>"#;

/// A model part: `resources` and `build` are inner XML.
fn model(unit: &str, resources: &str, build: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?><model unit="{unit}" xmlns="{CORE}"><resources>{resources}</resources><build>{build}</build></model>"#
    )
}

/// The unit tetrahedron (outward, volume 1/6) as a 3MF `<object>`.
fn tetra_object(id: u32) -> String {
    format!(
        r#"<object id="{id}" type="model"><mesh><vertices><vertex x="0" y="0" z="0"/><vertex x="1" y="0" z="0"/><vertex x="0" y="1" z="0"/><vertex x="0" y="0" z="1"/></vertices><triangles><triangle v1="0" v2="2" v3="1"/><triangle v1="0" v2="1" v3="3"/><triangle v1="0" v2="3" v3="2"/><triangle v1="1" v2="2" v3="3"/></triangles></mesh></object>"#
    )
}

fn read_model(model_xml: &str) -> Result<Mesh, solidtex_3mf::ThreeMfError> {
    read_3mf_from(Cursor::new(package(&[
        ("_rels/.rels", RELS),
        ("3D/3dmodel.model", model_xml),
    ])))
}

const AS_GIVEN: WriteOptions = WriteOptions {
    order: WriteOrder::AsGiven,
    deflate_level: None,
};

/// A triangle as its corner positions (bits) in its smallest rotation: the same for every
/// rotation of the corners (which keeps the orientation), different for the reversed triangle.
/// The smallest rotation rather than the one starting at the smallest corner, which is
/// ambiguous for a triangle with a repeated corner.
fn canonical(c: [Vec3; 3]) -> [[u32; 3]; 3] {
    let c = c.map(|p| p.to_array().map(f32::to_bits));
    [c, [c[1], c[2], c[0]], [c[2], c[0], c[1]]]
        .into_iter()
        .min()
        .unwrap()
}

/// The mesh's triangles as a sorted list of corner triples (`Mesh::oriented_triangle_set`, checked
/// against [`canonical`] by hand below).
fn triangle_set(m: &Mesh) -> Vec<[[u32; 3]; 3]> {
    m.oriented_triangle_set()
}

/// The vertex positions (bits), sorted.
fn position_set(m: &Mesh) -> Vec<[u32; 3]> {
    let mut p: Vec<_> = m
        .positions
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect();
    p.sort_unstable();
    p
}

fn round_trip(m: &Mesh, opts: &WriteOptions) -> Mesh {
    let bytes = write_3mf_to_with(Cursor::new(Vec::new()), m, opts)
        .unwrap()
        .into_inner();
    read_3mf_from(Cursor::new(bytes)).unwrap()
}

/// A mesh with coordinates that need all nine significant digits, plus special values.
fn awkward_mesh() -> Mesh {
    let mut m = uv_sphere(Vec3::new(0.1, -0.2, 0.3), 7.3, 40, 20);
    m.transform_positions(|p| p * 1.000_000_1 + Vec3::splat(1e-3));
    m.positions[0] = Vec3::new(-0.0, 1e-7, 3.402_823e38);
    m.positions[1] = Vec3::new(f32::MIN_POSITIVE, 1.0e-42, -123_456.79); // includes a subnormal
    m.positions[2] = Vec3::new(0.1, 1.0 / 3.0, 16_777_217.0);
    m
}

#[test]
fn write_then_read_gives_identical_bits() {
    let mesh = awkward_mesh();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("awkward.3mf");
    write_3mf_with(&path, &mesh, &AS_GIVEN).unwrap();
    let back = read_3mf(&path).unwrap();
    assert_eq!(back.triangles, mesh.triangles);
    assert_eq!(back.positions.len(), mesh.positions.len());
    for (a, b) in mesh.positions.iter().zip(&back.positions) {
        assert_eq!(
            a.to_array().map(f32::to_bits),
            b.to_array().map(f32::to_bits)
        );
    }
    // Atomic write: only the final file is left.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // The package has the parts a consumer looks for, and the unit.
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
    for part in ["[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"] {
        assert!(zip.by_name(part).is_ok(), "{part}");
    }
    let mut xml = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("3D/3dmodel.model").unwrap(), &mut xml).unwrap();
    assert!(xml.contains(r#"unit="millimeter""#));
    // The default (compact) order: the same triangles and positions, bit for bit.
    write_3mf(&path, &mesh).unwrap();
    let back = read_3mf(&path).unwrap();
    assert_eq!(triangle_set(&back), triangle_set(&mesh));
    assert_eq!(position_set(&back), position_set(&mesh));
}

#[test]
fn the_compact_order_keeps_every_triangle_with_its_orientation() {
    // The unit tetrahedron, outward, its triangles in a scrambled order and corner rotation,
    // plus an unreferenced vertex (index 2).
    let p = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
    let mesh = Mesh::new(
        vec![
            p(0.0, 1.0, 0.0),
            p(1.0, 0.0, 0.0),
            p(7.0, 7.0, 7.0),
            p(0.0, 0.0, 1.0),
            p(0.0, 0.0, 0.0),
        ],
        vec![[3, 1, 0], [4, 3, 0], [1, 3, 4], [0, 1, 4]],
    );
    assert!((mesh.signed_volume() - 1.0 / 6.0).abs() < 1e-9);
    let back = round_trip(&mesh, &WriteOptions::default());
    // Hand-checked: each face of the outward tetrahedron, counter-clockwise seen from outside.
    let mut faces = vec![
        canonical([p(0.0, 0.0, 0.0), p(0.0, 1.0, 0.0), p(1.0, 0.0, 0.0)]), // z = 0
        canonical([p(0.0, 0.0, 0.0), p(0.0, 0.0, 1.0), p(0.0, 1.0, 0.0)]), // x = 0
        canonical([p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 0.0, 1.0)]), // y = 0
        canonical([p(0.0, 0.0, 1.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)]), // slanted
    ];
    faces.sort_unstable();
    assert_eq!(triangle_set(&mesh), faces);
    assert_eq!(triangle_set(&back), faces);
    // The comparison sees orientation: the mirrored tetrahedron does not match.
    let mut flipped = back.clone();
    flipped.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    assert_ne!(triangle_set(&flipped), faces);
    assert!((back.signed_volume() - 1.0 / 6.0).abs() < 1e-9);
    // The unreferenced vertex is kept, last.
    assert_eq!(back.vertex_count(), 5);
    assert_eq!(back.positions[4], p(7.0, 7.0, 7.0));
    assert_eq!(position_set(&back), position_set(&mesh));
}

/// Coordinates as a decimated, textured mesh has them (up to nine digits) and awkward ones:
/// signed zeros, a subnormal, huge values. Drawn from a small pool, so some positions repeat
/// at different indices (as in an unwelded mesh).
fn awkward_coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        (-2000i32..2000).prop_map(|i| i as f32 * 0.013_717_3),
        Just(0.0f32),
        Just(-0.0f32),
        Just(1.0e-42f32),
        Just(3.402_823e38f32),
        Just(-123_456.79f32),
    ]
}

/// Meshes of 1–60 vertices and 1–120 triangles, with repeated corners (degenerate triangles),
/// repeated triangles and unreferenced vertices.
fn any_mesh() -> impl Strategy<Value = Mesh> {
    proptest::collection::vec(
        (
            awkward_coordinate(),
            awkward_coordinate(),
            awkward_coordinate(),
        ),
        1..60,
    )
    .prop_flat_map(|positions| {
        let n = positions.len() as u32;
        (
            Just(positions),
            proptest::collection::vec((0..n, 0..n, 0..n), 1..120),
        )
    })
    .prop_map(|(positions, triangles)| {
        Mesh::new(
            positions
                .into_iter()
                .map(|(x, y, z)| Vec3::new(x, y, z))
                .collect(),
            triangles.into_iter().map(|(a, b, c)| [a, b, c]).collect(),
        )
    })
}

proptest! {
    #[test]
    fn any_mesh_reads_back_as_the_same_triangles(mesh in any_mesh()) {
        let back = round_trip(&mesh, &WriteOptions::default());
        prop_assert_eq!(back.triangle_count(), mesh.triangle_count());
        prop_assert_eq!(triangle_set(&back), triangle_set(&mesh));
        prop_assert_eq!(position_set(&back), position_set(&mesh));
        // Written as given, it reads back index for index.
        prop_assert_eq!(round_trip(&mesh, &AS_GIVEN), mesh);
    }
}

#[test]
fn is_several_times_smaller_than_binary_stl() {
    // A finely tessellated, irregularly displaced box: coordinates with full f32 digits, as
    // after remeshing and texturing.
    let mut m = box_mesh(Vec3::ZERO, Vec3::new(40.0, 20.0, 30.0), 60);
    m.transform_positions(|p| {
        p + Vec3::splat(0.3 * (p.x * 1.37).sin() * (p.y * 0.91 + p.z * 1.13).cos())
    });
    let bytes = write_3mf_to(Cursor::new(Vec::new()), &m)
        .unwrap()
        .into_inner();
    let stl = 84 + 50 * m.triangle_count();
    let ratio = stl as f64 / bytes.len() as f64;
    assert!(
        ratio > 3.0,
        "binary STL {stl} B, 3MF {} B: ratio {ratio:.2}",
        bytes.len()
    );
    // Smaller than the same mesh in Morton order written as given (what `solidtex` wrote
    // before the compact order).
    let morton = write_3mf_to_with(Cursor::new(Vec::new()), &spatially_ordered(&m), &AS_GIVEN)
        .unwrap()
        .into_inner();
    assert!(
        (bytes.len() as f64) < 0.97 * morton.len() as f64,
        "compact {} B vs Morton {} B",
        bytes.len(),
        morton.len()
    );
    let back = read_3mf_from(Cursor::new(bytes)).unwrap();
    assert_eq!(triangle_set(&back), triangle_set(&m));
}

#[test]
fn build_transforms_units_and_components_are_applied() {
    // Item 1: translated by (10, 0, 0). Item 2: mirrored in x (its winding must be reversed).
    // Object 3: components = object 1 scaled by 2. Unit: centimetre (×10 to millimetres).
    let resources = format!(
        r#"{}<object id="3"><components><component objectid="1" transform="2 0 0 0 2 0 0 0 2 0 0 5"/></components></object>"#,
        tetra_object(1)
    );
    let build = r#"<item objectid="1" transform="1 0 0 0 1 0 0 0 1 10 0 0"/><item objectid="1" transform="-1 0 0 0 1 0 0 0 1 0 0 0"/><item objectid="3"/>"#;
    let m = read_model(&model("centimeter", &resources, build)).unwrap();
    assert_eq!((m.vertex_count(), m.triangle_count()), (12, 12));
    // Expected positions computed by hand: tetra corners (0,0,0), x, y, z.
    let corners = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    for (k, c) in corners.iter().enumerate() {
        assert_eq!(m.positions[k], (*c + Vec3::new(10.0, 0.0, 0.0)) * 10.0);
        assert_eq!(m.positions[4 + k], Vec3::new(-c.x, c.y, c.z) * 10.0);
        assert_eq!(
            m.positions[8 + k],
            (*c * 2.0 + Vec3::new(0.0, 0.0, 5.0)) * 10.0
        );
    }
    // Every copy keeps outward orientation: volume = (1/6)·10³·(1 + 1 + 8).
    assert!(
        (m.signed_volume() - 1000.0 / 6.0 * 10.0).abs() < 1e-3,
        "{}",
        m.signed_volume()
    );
}

#[test]
fn support_objects_are_left_out_and_other_parts_are_followed() {
    let support = tetra_object(2).replace(r#"type="model""#, r#"type="support""#);
    let root = format!(
        r#"<?xml version="1.0"?><model unit="millimeter" xmlns="{CORE}" xmlns:p="http://schemas.microsoft.com/3dmanufacturing/production/2015/06"><resources>{support}<object id="5"><components><component p:path="/3D/Objects/a.model" objectid="7" transform="1 0 0 0 1 0 0 0 1 0 0 3"/></components></object></resources><build><item objectid="2"/><item objectid="5"/></build></model>"#
    );
    let other = model("millimeter", &tetra_object(7), "");
    let bytes = package(&[
        ("_rels/.rels", RELS),
        ("3D/3dmodel.model", &root),
        ("3D/Objects/a.model", &other),
    ]);
    let (m, report) = read_3mf_from_reported(Cursor::new(bytes.clone())).unwrap();
    assert_eq!(m.triangle_count(), 4);
    assert_eq!(m.positions[3], Vec3::new(0.0, 0.0, 4.0));
    // The support tetrahedron is said to be left out, once, with its 4 triangles.
    assert_eq!(
        report,
        ReadReport {
            left_out_objects: 1,
            left_out_triangles: 4
        }
    );
    assert_eq!(read_3mf_from(Cursor::new(bytes)).unwrap(), m);
}

/// Of the core specification's object types (1.3: `model`, `solidsupport`, `support`,
/// `surface`, `other`) only `model` (the default) is the part: a solid support is printed in
/// support material and a surface object is open by definition, so neither may be textured
/// and merged into the part.
#[test]
fn only_model_objects_are_the_part() {
    for (kind, printed) in [
        (None, true),
        (Some("model"), true),
        (Some("solidsupport"), false),
        (Some("support"), false),
        (Some("surface"), false),
        (Some("other"), false),
    ] {
        let second = match kind {
            Some(kind) => tetra_object(2).replace(r#"type="model""#, &format!(r#"type="{kind}""#)),
            None => tetra_object(2).replace(r#" type="model""#, ""),
        };
        let xml = model(
            "millimeter",
            &format!("{}{second}", tetra_object(1)),
            r#"<item objectid="1"/><item objectid="2" transform="1 0 0 0 1 0 0 0 1 5 0 0"/>"#,
        );
        let bytes = package(&[("_rels/.rels", RELS), ("3D/3dmodel.model", &xml)]);
        let (m, report) = read_3mf_from_reported(Cursor::new(bytes)).unwrap();
        let left_out = u64::from(!printed);
        assert_eq!(m.triangle_count(), if printed { 8 } else { 4 }, "{kind:?}");
        assert_eq!(
            report,
            ReadReport {
                left_out_objects: left_out,
                left_out_triangles: 4 * left_out
            },
            "{kind:?}"
        );
    }
}

#[test]
fn left_out_objects_are_counted_per_reference() {
    // Object 3 (type other, 4 triangles) is a component of object 4, which two build items
    // place: two instances left out; object 1 is printed once.
    let other = tetra_object(3).replace(r#"type="model""#, r#"type="other""#);
    let xml = model(
        "millimeter",
        &format!(
            r#"{}{other}<object id="4"><components><component objectid="3"/></components></object>"#,
            tetra_object(1)
        ),
        r#"<item objectid="1"/><item objectid="4"/><item objectid="4" transform="1 0 0 0 1 0 0 0 1 5 0 0"/>"#,
    );
    let bytes = package(&[("_rels/.rels", RELS), ("3D/3dmodel.model", &xml)]);
    let (m, report) = read_3mf_from_reported(Cursor::new(bytes)).unwrap();
    assert_eq!(m.triangle_count(), 4);
    assert_eq!(report.left_out_objects, 2);
    assert_eq!(report.left_out_triangles, 8);
}

#[test]
fn prefixed_core_elements_and_missing_relationships_are_accepted() {
    let xml = model("millimeter", &tetra_object(1), r#"<item objectid="1"/>"#)
        .replace(
            &format!(r#"xmlns="{CORE}""#),
            &format!(r#"xmlns:c="{CORE}""#),
        )
        .replace('<', "<c:")
        .replace("<c:/", "</c:")
        .replace("<c:?xml", "<?xml");
    // No _rels/.rels: found by the conventional part name.
    let m = read_3mf_from(Cursor::new(package(&[("3D/3dmodel.model", &xml)]))).unwrap();
    assert_eq!(m.triangle_count(), 4);
}

fn err_of(model_xml: &str) -> (ErrorKind, String) {
    let e = read_model(model_xml).unwrap_err();
    let text = e.to_string();
    (e.kind, text)
}

#[test]
fn bad_inputs_give_clear_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let not_zip = dir.path().join("notes.3mf");
    std::fs::write(&not_zip, "solid ascii stl, not a zip").unwrap();
    let e = read_3mf(&not_zip).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: not a readable 3MF (ZIP) package",
            not_zip.display()
        )),
        "{e}"
    );
    let e = read_3mf(&dir.path().join("absent.3mf"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.3mf"), "{e}");

    let no_model = dir.path().join("empty.3mf");
    std::fs::write(&no_model, package(&[("readme.txt", "hello")])).unwrap();
    let e = read_3mf(&no_model).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::NoModelPart), "{e}");
    assert!(e.to_string().contains("empty.3mf: no 3D model part"), "{e}");

    // Malformed XML: a vertex element is not closed; the position points near it.
    let good = model("millimeter", &tetra_object(1), r#"<item objectid="1"/>"#);
    let broken = good.replacen(
        r#"<vertex x="1" y="0" z="0"/>"#,
        r#"<vertex x="1" y="0" z="0">"#,
        1,
    );
    let (kind, text) = err_of(&broken);
    let ErrorKind::Xml { part, position, .. } = kind else {
        panic!("{text}")
    };
    assert_eq!(part, "3D/3dmodel.model");
    assert!(position as usize > good.find("<vertex").unwrap(), "{text}");
    assert!(
        text.contains("<reader>: malformed XML in `3D/3dmodel.model` at byte"),
        "{text}"
    );

    let (kind, text) = err_of(&good.replace(r#"v1="1" v2="2" v3="3""#, r#"v1="1" v2="2" v3="4""#));
    assert!(
        matches!(
            kind,
            ErrorKind::IndexOutOfRange {
                triangle: 3,
                index: 4,
                vertex_count: 4,
                ..
            }
        ),
        "{text}"
    );
    assert!(
        text.contains("triangle 3 refers to vertex 4, but the object has 4 vertices"),
        "{text}"
    );

    let (kind, text) = err_of(&good.replacen(r#"x="1""#, r#"x="NaN""#, 1));
    assert!(
        matches!(kind, ErrorKind::NonFinite { vertex: 1, .. }),
        "{text}"
    );
    let (kind, text) = err_of(&good.replacen(r#"x="1""#, r#"x="1,5""#, 1));
    assert!(
        matches!(kind, ErrorKind::Xml { .. })
            && text.contains(r#"vertex 1: x="1,5" is not a number"#),
        "{text}"
    );
    let (_, text) = err_of(&good.replacen(r#"v1="0""#, r#"v1="-1""#, 1));
    assert!(
        text.contains(r#"triangle 0: v1="-1" is not a vertex index (a whole number, 0 or more)"#),
        "{text}"
    );
    let (kind, text) = err_of(&good.replace(r#"objectid="1""#, r#"objectid="9""#));
    assert!(
        matches!(kind, ErrorKind::UnknownObject { object: 9, .. }),
        "{text}"
    );
    let twice = format!("{}{}", tetra_object(1), tetra_object(1));
    let (kind, text) = err_of(&model("millimeter", &twice, r#"<item objectid="1"/>"#));
    assert!(
        matches!(kind, ErrorKind::DuplicateObjectId { object: 1, .. })
            && text.contains("two objects have the id 1"),
        "{text}"
    );
    let (kind, _) = err_of(&model("millimeter", &tetra_object(1), ""));
    assert!(matches!(kind, ErrorKind::EmptyBuild));
    let (kind, _) = err_of(&good.replace("millimeter", "furlong"));
    assert!(matches!(kind, ErrorKind::UnknownUnit(u) if u == "furlong"));
    let (kind, text) = err_of(&good.replace(
        r#"<item objectid="1"/>"#,
        r#"<item objectid="1" transform="1 0 0"/>"#,
    ));
    assert!(
        matches!(kind, ErrorKind::Xml { .. }) && text.contains("transform"),
        "{text}"
    );
    let cyclic = model(
        "millimeter",
        r#"<object id="1"><components><component objectid="2"/></components></object><object id="2"><components><component objectid="1"/></components></object>"#,
        r#"<item objectid="1"/>"#,
    );
    assert!(matches!(
        err_of(&cyclic).0,
        ErrorKind::ComponentCycle { .. }
    ));
    let (kind, text) = err_of(&good[..good.len() - 30]);
    assert!(matches!(kind, ErrorKind::Xml { .. }), "{text}");
}

#[test]
fn unwritable_meshes_and_paths_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.3mf");
    let e = write_3mf(&path, &Mesh::default()).unwrap_err();
    assert!(
        matches!(e.kind, ErrorKind::InvalidMesh(InvalidMesh::Empty)),
        "{e}"
    );
    let mut m = box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    m.positions[3].y = f32::INFINITY;
    let e = write_3mf(&path, &m).unwrap_err();
    assert!(
        e.to_string()
            .contains("vertex 3 has a non-finite coordinate"),
        "{e}"
    );
    let mut m = box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    m.triangles[2][0] = 8;
    assert!(matches!(
        write_3mf(&path, &m).unwrap_err().kind,
        ErrorKind::InvalidMesh(InvalidMesh::IndexOutOfRange { triangle: 2, .. })
    ));
    assert!(!path.exists());
    let e = write_3mf(
        Path::new("/nonexistent-dir/x.3mf"),
        &box_mesh(Vec3::ZERO, Vec3::ONE, 1),
    )
    .unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent-dir/x.3mf: "), "{e}");
    for level in [0, 10] {
        let opts = WriteOptions {
            deflate_level: Some(level),
            ..WriteOptions::default()
        };
        let e = write_3mf_with(&path, &box_mesh(Vec3::ZERO, Vec3::ONE, 1), &opts).unwrap_err();
        assert!(
            matches!(e.kind, ErrorKind::DeflateLevel(l) if l == level),
            "{e}"
        );
        assert!(e.to_string().contains("levels are 1 (fastest) to 9"), "{e}");
        assert!(!path.exists());
    }
}

/// Ignored by default, so that a machine without the slicer does not count it as passed
/// (audit20 F6); `cargo test -- --ignored` runs it, and it fails without the slicer.
#[test]
#[ignore = "needs prusa-slicer on the PATH (apt-get install prusa-slicer): cargo test -- --ignored"]
fn prusa_slicer_opens_the_written_file() {
    let slicer = "prusa-slicer";
    assert!(
        std::process::Command::new(slicer)
            .arg("--help")
            .output()
            .is_ok(),
        "`{slicer}` is not installed (apt-get install prusa-slicer)"
    );
    let mut mesh = box_mesh(Vec3::new(-5.0, 0.0, 0.0), Vec3::new(15.0, 10.0, 5.0), 8);
    mesh.transform_positions(|p| p + Vec3::splat(0.05 * (p.x * 2.1).sin() * (p.y * 1.7).cos()));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("box.3mf");
    write_3mf(&path, &mesh).unwrap();
    let out = std::process::Command::new(slicer)
        .arg("--info")
        .arg(&path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{slicer} --info failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    let value = |key: &str| -> f64 {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("no `{key}` in:\n{stdout}"));
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    assert_eq!(value("number_of_facets") as usize, mesh.triangle_count());
    assert!(stdout.contains("manifold = yes"), "{stdout}");
    let bb = mesh.bounding_box().size();
    assert!(
        (value("size_x") - bb.x as f64).abs() < 1e-3
            && (value("size_z") - bb.z as f64).abs() < 1e-3,
        "{stdout}"
    );
    assert!(
        (value("volume") - mesh.signed_volume()).abs() < 1e-3 * mesh.signed_volume(),
        "{stdout}"
    );
}

/// A writer that fails once `limit` bytes have been written.
struct FailingWriter {
    inner: Cursor<Vec<u8>>,
    limit: u64,
}

impl Write for FailingWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.inner.position() + buf.len() as u64 > self.limit {
            return Err(std::io::Error::other("disk full"));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for FailingWriter {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn a_write_error_midway_is_reported_not_hung() {
    // Several XML chunks' worth, so the formatter thread is blocked sending when the error hits.
    let m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 80);
    let w = FailingWriter {
        inner: Cursor::new(Vec::new()),
        limit: 20_000,
    };
    let e = write_3mf_to(w, &m).err().expect("the write must fail");
    // audit13 A8: said as the STL writer says it (was "<writer>: disk full", and a failure in
    // the archive's finishing records read "not a readable 3MF (ZIP) package").
    assert!(matches!(e.kind, ErrorKind::Write(_)), "{e:?}");
    assert_eq!(e.to_string(), "<writer>: cannot write: disk full");
}

/// Objects 2..=`levels` + 1, each with ten components of the previous one (the first a
/// tetrahedron), shifted apart; the last one is the build item: 4·10^`levels` triangles.
fn nested_components(levels: u32) -> String {
    let mut resources = tetra_object(1);
    for level in 2..=levels + 1 {
        let components: String = (0..10)
            .map(|k| {
                format!(
                    r#"<component objectid="{}" transform="1 0 0 0 1 0 0 0 1 {} 0 0"/>"#,
                    level - 1,
                    2 * k * 10u64.pow(level - 2)
                )
            })
            .collect();
        resources.push_str(&format!(
            r#"<object id="{level}" type="model"><components>{components}</components></object>"#
        ));
    }
    model(
        "millimeter",
        &resources,
        &format!(r#"<item objectid="{}"/>"#, levels + 1),
    )
}

/// audit13 A10: components instantiate multiplicatively; ten levels of ten components of a
/// tetrahedron (a 1.4 kB file) describe 4·10¹⁰ triangles. Refused with the count and the
/// nesting before anything is allocated (before the fix `solidtex info` of such a file died
/// with "memory allocation of 3221225472 bytes failed" under a 4 GB limit, and without one
/// took all the machine's memory).
#[test]
fn components_that_expand_past_the_limit_are_refused_before_allocating() {
    let e = read_model(&nested_components(10)).expect_err("4e10 triangles must be refused");
    assert!(
        matches!(
            e.kind,
            ErrorKind::TooLarge {
                triangles: 40_000_000_000,
                vertices: 40_000_000_000,
                depth: 10,
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("40000000000 triangles") && text.contains("nested 10 levels deep"),
        "{text}"
    );
    // Within the limit a nested build reads with every instance, placed by its transform.
    let m = read_model(&nested_components(3)).unwrap();
    assert_eq!(m.triangles.len(), 4_000);
    assert_eq!(m.positions.len(), 4_000);
    let right = m.positions.iter().map(|p| p.x).fold(f32::MIN, f32::max);
    assert_eq!(right, 1.0 + 2.0 * (9.0 + 90.0 + 900.0));
}

/// Each object one component of the previous: deeper than [`MAX_NESTING`] is an error (not a
/// stack overflow), at the limit the single tetrahedron reads.
#[test]
fn a_chain_of_components_deeper_than_the_limit_is_refused() {
    let chain = |levels: u64| {
        let mut resources = tetra_object(1);
        for id in 2..=levels + 1 {
            resources.push_str(&format!(
                r#"<object id="{id}" type="model"><components><component objectid="{}"/></components></object>"#,
                id - 1
            ));
        }
        model(
            "millimeter",
            &resources,
            &format!(r#"<item objectid="{}"/>"#, levels + 1),
        )
    };
    let m = read_model(&chain(MAX_NESTING)).unwrap();
    assert_eq!(m.triangles.len(), 4);
    let e = read_model(&chain(MAX_NESTING + 1)).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::TooDeep { .. }), "{e:?}");
    assert!(e.to_string().contains("more than 1000 levels deep"), "{e}");
}
