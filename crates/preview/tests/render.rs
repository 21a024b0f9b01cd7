//! Rendering tests: geometry of views, occlusion, coverage, colour modes, determinism, PNG I/O.

use solidtex_mesh::primitives::{box_mesh, grid_plate, uv_sphere};
use solidtex_mesh::{Mesh, Vec3};
use solidtex_preview::{
    BackFaces, ColorMode, Image, PreviewError, PreviewParams, View, render, write_png,
};

const BG: [u8; 4] = [255, 255, 255, 255];

fn params(view: View, width: u32, height: u32) -> PreviewParams {
    PreviewParams {
        view,
        width,
        height,
        ..Default::default()
    }
}

/// Bounding box `(x0, y0, x1, y1)` (inclusive) of the non-background pixels, and their count.
fn occupancy(img: &Image) -> ((u32, u32, u32, u32), usize) {
    let (mut x0, mut y0, mut x1, mut y1, mut n) = (u32::MAX, u32::MAX, 0, 0, 0);
    for y in 0..img.height {
        for x in 0..img.width {
            if img.pixel(x, y) != BG {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                n += 1;
            }
        }
    }
    ((x0, y0, x1, y1), n)
}

fn merge(a: &Mesh, b: &Mesh) -> Mesh {
    let mut m = a.clone();
    let off = m.positions.len() as u32;
    m.positions.extend(&b.positions);
    m.triangles
        .extend(b.triangles.iter().map(|t| t.map(|i| i + off)));
    m
}

#[test]
fn cube_has_background_corners_and_a_lit_centre() {
    let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 4);
    let img = render(&cube, &params(View::Iso, 200, 150), None).unwrap();
    assert_eq!(
        (img.width, img.height, img.rgba.len()),
        (200, 150, 200 * 150 * 4)
    );
    for (x, y) in [(0, 0), (199, 0), (0, 149), (199, 149)] {
        assert_eq!(img.pixel(x, y), BG);
    }
    let c = img.pixel(100, 75);
    assert_ne!(c, BG);
    // Lit: well above black, and not saturated to white.
    let luminance = c[..3].iter().map(|&v| v as u32).sum::<u32>() / 3;
    assert!((60..250).contains(&luminance), "centre {c:?}");
    // The three visible faces of the iso view face different lights, so they differ in shade.
    let faces = [img.pixel(100, 30), img.pixel(70, 100), img.pixel(130, 100)];
    assert!(
        faces[0] != faces[1] && faces[1] != faces[2] && faces[0] != faces[2],
        "{faces:?}"
    );
}

#[test]
fn views_show_the_expected_extent_and_aspect() {
    // 20 × 10 × 5 box; 400 × 400 image, margin 0.1 → the longer projected side spans 320 px.
    let b = box_mesh(Vec3::ZERO, Vec3::new(20.0, 10.0, 5.0), 2);
    let cases = [
        (View::Top, 2.0),
        (View::Bottom, 2.0),
        (View::Front, 4.0),
        (View::Back, 4.0),
        (View::Left, 2.0),
        (View::Right, 2.0),
    ];
    for (view, aspect) in cases {
        let p = PreviewParams {
            margin: 0.1,
            ..params(view, 400, 400)
        };
        let img = render(&b, &p, None).unwrap();
        let ((x0, y0, x1, y1), n) = occupancy(&img);
        let (w, h) = ((x1 - x0 + 1) as f32, (y1 - y0 + 1) as f32);
        assert!((w - 320.0).abs() <= 2.0, "{view}: width {w}");
        assert!((w / h - aspect).abs() < 0.05 * aspect, "{view}: {w} × {h}");
        // Centred, and an axis view of a box fills its rectangle.
        assert!(
            ((x0 + x1) as f32 / 2.0 - 199.5).abs() <= 1.0
                && ((y0 + y1) as f32 / 2.0 - 199.5).abs() <= 1.0
        );
        assert!(n as f32 >= 0.99 * w * h, "{view}: {n} of {w} × {h}");
    }
    // The iso view of a box is a hexagon: it fills clearly less than its bounding rectangle.
    let img = render(&b, &params(View::Iso, 400, 400), None).unwrap();
    let ((x0, y0, x1, y1), n) = occupancy(&img);
    let rect = ((x1 - x0 + 1) * (y1 - y0 + 1)) as f32;
    assert!(
        n as f32 > 0.5 * rect && (n as f32) < 0.9 * rect,
        "{n} of {rect}"
    );
    // Opposite views of a box are mirror images; with a tab sticking out at +X on the -Y side
    // (x 20..24, y 0..3, z 3..5) each view shows it where the view's axes put it.
    let tab = box_mesh(Vec3::new(20.0, 0.0, 3.0), Vec3::new(24.0, 3.0, 5.0), 1);
    let m = merge(&b, &tab);
    // (view, tab on the right of the image?, tab in the lower half of the image?)
    for (view, right, low) in [
        (View::Top, true, true),
        (View::Bottom, true, false),
        (View::Front, true, false),
        (View::Back, false, false),
    ] {
        let img = render(&m, &params(view, 400, 400), None).unwrap();
        let ((x0, y0, x1, y1), _) = occupancy(&img);
        // The tab is alone in the outermost columns on its side: find where those pixels are.
        let column = if right { x1 - 2 } else { x0 + 2 };
        let rows: Vec<u32> = (y0..=y1).filter(|&y| img.pixel(column, y) != BG).collect();
        assert!(!rows.is_empty(), "{view}");
        let mean = rows.iter().sum::<u32>() as f32 / rows.len() as f32;
        assert_eq!(
            mean > (y0 + y1) as f32 / 2.0,
            low,
            "{view}: tab rows around {mean}"
        );
        // The column on the other side is the main box: it spans the box's full height.
        let other = if right { x0 + 2 } else { x1 - 2 };
        let spans = (y0..=y1).filter(|&y| img.pixel(other, y) != BG).count() as u32;
        assert!(spans + 2 > y1 - y0, "{view}: {spans} of {}", y1 - y0 + 1);
        // ... while the tab covers only part of it (3 of 10 mm, or 2 of 5 mm).
        assert!(
            (rows.len() as u32) < (y1 - y0 + 1) * 7 / 10,
            "{view}: tab {} rows",
            rows.len()
        );
    }
}

#[test]
fn a_nearer_small_box_occludes_a_big_one_whatever_the_order() {
    let big = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 3);
    // Seen from the front (−Y): `near` is between the camera and the big box, `far` behind it.
    let near = box_mesh(Vec3::new(8.0, -10.0, 8.0), Vec3::new(12.0, -5.0, 12.0), 1);
    let far = box_mesh(Vec3::new(8.0, 25.0, 8.0), Vec3::new(12.0, 30.0, 12.0), 1);
    // Colour by a scalar: 0 on the big box (dark end), 1 on the small one (yellow end).
    let scalars = |small_first: bool, small: &Mesh| {
        let (a, b) = (
            vec![0.0f32; big.positions.len()],
            vec![1.0f32; small.positions.len()],
        );
        if small_first {
            [b, a].concat()
        } else {
            [a, b].concat()
        }
    };
    let p = PreviewParams {
        color: ColorMode::Displacement,
        ..params(View::Front, 200, 200)
    };
    for small_first in [false, true] {
        for (small, expect_small) in [(&near, true), (&far, false)] {
            let mesh = if small_first {
                merge(small, &big)
            } else {
                merge(&big, small)
            };
            let img = render(&mesh, &p, Some(&scalars(small_first, small))).unwrap();
            let centre = img.pixel(100, 100);
            // Yellow has a high green channel; the dark purple end a low one.
            assert_eq!(
                centre[1] > 150,
                expect_small,
                "small first {small_first}, near {expect_small}: {centre:?}"
            );
            assert!(img.pixel(40, 100)[1] < 100);
        }
    }
}

#[test]
fn a_closed_fine_mesh_shows_no_cracks() {
    // Front view without anti-aliasing: every pixel inside the square's projection is covered.
    let b = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 60);
    let p = PreviewParams {
        supersampling: 1,
        margin: 0.1,
        ..params(View::Front, 300, 300)
    };
    let img = render(&b, &p, None).unwrap();
    let ((x0, y0, x1, y1), n) = occupancy(&img);
    assert_eq!(n as u32, (x1 - x0 + 1) * (y1 - y0 + 1));
    for y in y0..=y1 {
        for x in x0..=x1 {
            assert_ne!(img.pixel(x, y), BG, "crack at ({x}, {y})");
        }
    }
}

#[test]
fn output_is_deterministic_and_independent_of_thread_count() {
    let mut m = uv_sphere(Vec3::ZERO, 10.0, 240, 120); // ~57 k triangles: split into chunks
    m.transform_positions(|p| p * (1.0 + 0.05 * (p.x * 1.3).sin() * (p.y * 1.1).cos()));
    let p = PreviewParams {
        color: ColorMode::Curvature,
        ..params(View::Iso, 320, 240)
    };
    let a = render(&m, &p, None).unwrap();
    let b = render(&m, &p, None).unwrap();
    assert_eq!(a, b);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = pool.install(|| render(&m, &p, None).unwrap());
    assert_eq!(a, single);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    assert_eq!(a, pool.install(|| render(&m, &p, None).unwrap()));
}

#[test]
fn curvature_colours_convex_red_and_concave_blue() {
    let sphere = uv_sphere(Vec3::ZERO, 10.0, 96, 48);
    let p = PreviewParams {
        color: ColorMode::Curvature,
        color_range: Some([-0.2, 0.2]),
        ..params(View::Front, 200, 200)
    };
    let c = render(&sphere, &p, None).unwrap().pixel(100, 100);
    assert!(c[0] > c[2] + 40, "convex {c:?}");
    // The inside of a sphere (inverted triangles), with back faces culled... is invisible; so
    // look at a hemispherical dimple instead: a sphere seen from inside through a removed cap.
    let mut inside = sphere.clone();
    inside.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    inside
        .triangles
        .retain(|t| t.iter().all(|&v| inside.positions[v as usize].y > -7.0));
    let c = render(&inside, &p, None).unwrap().pixel(100, 100);
    assert!(c[2] > c[0] + 40, "concave {c:?}");
}

#[test]
fn back_faces_are_tinted_or_culled() {
    let plate = grid_plate(10.0, 4); // open, faces +Z
    let tinted = render(&plate, &params(View::Bottom, 100, 100), None)
        .unwrap()
        .pixel(50, 50);
    assert!(tinted[0] > tinted[1] + 60, "{tinted:?}");
    let p = PreviewParams {
        back_faces: BackFaces::Cull,
        ..params(View::Bottom, 100, 100)
    };
    assert_eq!(render(&plate, &p, None).unwrap().pixel(50, 50), BG);
    let front = render(&plate, &params(View::Top, 100, 100), None)
        .unwrap()
        .pixel(50, 50);
    assert!((front[0] as i32 - front[1] as i32).abs() < 30, "{front:?}");
}

#[test]
fn bad_inputs_are_reported() {
    let cube = box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    let disp = PreviewParams {
        color: ColorMode::Displacement,
        ..params(View::Iso, 64, 64)
    };
    assert!(matches!(
        render(&cube, &disp, None),
        Err(PreviewError::MissingScalars)
    ));
    let e = render(&cube, &disp, Some(&[0.0; 3])).unwrap_err();
    assert!(
        matches!(
            e,
            PreviewError::ScalarCount {
                expected: 8,
                got: 3
            }
        ),
        "{e}"
    );
    let mut broken = cube.clone();
    broken.triangles[5][1] = 99;
    let e = render(&broken, &params(View::Iso, 64, 64), None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "triangle 5 refers to vertex 99, but the mesh has 8 vertices"
    );
    let e = render(&cube, &params(View::Iso, 4, 64), None).unwrap_err();
    assert!(e.to_string().contains("width"), "{e}");
    // Empty meshes and NaN vertices are drawn as nothing, not errors.
    let empty = render(&Mesh::default(), &params(View::Top, 32, 32), None).unwrap();
    assert_eq!(occupancy(&empty).1, 0);
    let mut nan = cube.clone();
    nan.positions[0] = Vec3::NAN;
    assert!(occupancy(&render(&nan, &params(View::Iso, 64, 64), None).unwrap()).1 > 0);
}

#[test]
fn png_files_round_trip_and_errors_name_the_file() {
    let img = render(
        &uv_sphere(Vec3::ZERO, 5.0, 32, 16),
        &params(View::Iso, 120, 90),
        None,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sphere.png");
    write_png(&path, &img).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width, info.height, info.color_type),
        (120, 90, png::ColorType::Rgba)
    );
    assert_eq!(&buf[..info.buffer_size()], &img.rgba[..]);
    // No temporary file left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let missing = dir.path().join("no/such/dir/x.png");
    let e = write_png(&missing, &img).unwrap_err();
    assert!(e.to_string().contains("no/such/dir/x.png"), "{e}");
}
