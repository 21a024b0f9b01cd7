//! `solidtex preview` and `--preview` on `run` / `texture`: pictures decoded with the `png`
//! crate and looked at (size, mesh pixels against background), every bad option refused before
//! anything is written.

use std::path::Path;

use crate::support::*;

/// (width, height, RGB pixels) of a PNG.
fn decode(p: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

#[test]
fn preview_draws_the_mesh_in_the_middle_on_a_white_background() {
    let dir = tempdir();
    let png = dir.path().join("cube.png");
    let out = solidtex(&[
        "preview",
        CUBE,
        "-o",
        png.to_str().unwrap(),
        "--size",
        "160x120",
    ]);
    out.assert_ok();
    assert!(out.stderr.contains("wrote "), "{}", out.stderr);
    let (w, h, px) = decode(&png);
    assert_eq!((w, h), (160, 120));
    // -q: the same picture, nothing printed.
    let quiet_png = dir.path().join("quiet.png");
    let quiet = solidtex(&[
        "preview",
        CUBE,
        "-o",
        quiet_png.to_str().unwrap(),
        "--size",
        "160x120",
        "-q",
    ]);
    quiet.assert_ok();
    assert_eq!((quiet.stdout.as_str(), quiet.stderr.as_str()), ("", ""));
    assert_eq!(
        std::fs::read(&quiet_png).unwrap(),
        std::fs::read(&png).unwrap()
    );
    let at = |x: u32, y: u32| px[(y * w + x) as usize];
    assert_eq!(at(0, 0), [255, 255, 255], "corner is background");
    assert_ne!(at(80, 60), [255, 255, 255], "centre shows the cube");
    // The top view of a cube is a square: covered pixels span equal widths and heights.
    let top = dir.path().join("top.png");
    solidtex(&[
        "preview",
        CUBE,
        "-o",
        top.to_str().unwrap(),
        "--view",
        "top",
        "--size",
        "100x100",
    ])
    .assert_ok();
    let (w, h, px) = decode(&top);
    let covered: Vec<(u32, u32)> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| px[(y * w + x) as usize] != [255, 255, 255])
        .collect();
    let span = |f: fn(&(u32, u32)) -> u32| {
        covered.iter().map(f).max().unwrap() - covered.iter().map(f).min().unwrap()
    };
    let (sx, sy) = (span(|p| p.0), span(|p| p.1));
    assert!(
        sx.abs_diff(sy) <= 2 && sx > 80,
        "top view spans {sx} × {sy}"
    );
}

#[test]
fn curvature_and_displacement_colours_render() {
    let dir = tempdir();
    let curv = dir.path().join("c.png");
    solidtex(&[
        "preview",
        "fixtures/sphere_r15.stl",
        "-o",
        curv.to_str().unwrap(),
        "--color",
        "curvature",
        "--size",
        "64x64",
    ])
    .assert_ok();
    // Displacement from a reference: the sphere against itself is zero everywhere (one colour);
    // against the cube it varies.
    let disp = dir.path().join("d.png");
    let out = solidtex(&[
        "preview",
        CUBE,
        "-o",
        disp.to_str().unwrap(),
        "--color",
        "displacement",
        "--reference",
        "fixtures/sphere_r15.stl",
        "--size",
        "64x64",
    ]);
    out.assert_ok();
    // The picture has no legend: the range of its colours is printed.
    let scale = out
        .stderr
        .lines()
        .find_map(|l| l.split_once("colour scale: dark purple "))
        .unwrap_or_else(|| panic!("no colour scale:\n{}", out.stderr))
        .1;
    let mm: Vec<f32> = scale
        .split(" mm")
        .take(2)
        .map(|t| t.trim_start_matches(" … yellow ").parse().unwrap())
        .collect();
    assert!(mm[0] < mm[1], "{scale}");
    assert!(
        scale.contains("signed distance from fixtures/sphere_r15.stl"),
        "{scale}"
    );
    assert!(
        decode(&disp).2.iter().any(|p| p[0] != p[2]),
        "coloured, not grey"
    );
}

#[test]
fn bad_preview_options_are_refused_and_nothing_is_written() {
    let dir = tempdir();
    let png = dir.path().join("p.png");
    let p = png.to_str().unwrap();
    let jpg = dir.path().join("p.jpg");
    let cases: [(&[&str], &str); 8] = [
        (
            &["preview", CUBE, "-o", p, "--view", "diagonal"],
            "unknown view `diagonal`",
        ),
        (
            &["preview", CUBE, "-o", p, "--size", "1200"],
            "expected WIDTHxHEIGHT",
        ),
        (&["preview", CUBE, "-o", p, "--size", "10x900"], "size"),
        (
            &["preview", CUBE, "-o", p, "--color", "rainbow"],
            "unknown colour mode `rainbow`",
        ),
        (
            &["preview", CUBE, "-o", p, "--color", "displacement"],
            "needs --reference",
        ),
        (
            &["preview", CUBE, "-o", p, "--reference", CUBE],
            "only with --color displacement",
        ),
        (&["preview", "fixtures/bad/empty.stl", "-o", p], "empty"),
        (
            &["preview", CUBE, "-o", jpg.to_str().unwrap()],
            ".png extension",
        ),
    ];
    for (args, message) in cases {
        solidtex(args).assert_fails(2, &[message]);
    }
    assert_only(dir.path(), &[]);
}

#[test]
fn preview_never_overwrites_its_input() {
    let dir = tempdir();
    let input = dir.path().join("m.png");
    std::fs::copy(repo(CUBE), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    solidtex(&[
        "preview",
        input.to_str().unwrap(),
        "-o",
        input.to_str().unwrap(),
    ])
    .assert_fails(2, &["over the input"]);
    assert_eq!(std::fs::read(&input).unwrap(), before);
}

#[test]
fn run_preview_writes_the_picture_with_the_output_and_never_alone() {
    let dir = tempdir();
    let out = dir.path().join("o.3mf");
    let png = dir.path().join("o.png");
    solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
        "--preview-size",
        "80x60",
        "--preview-view",
        "front",
    ])
    .assert_ok();
    assert_eq!(decode(&png).0, 80);
    assert!(out.exists());
    // A failed check writes neither.
    let dir = tempdir();
    let out = dir.path().join("o.stl");
    let png = dir.path().join("o.png");
    let r = solidtex(&[
        "run",
        "check_only",
        "fixtures/defects/bad_open.stl",
        "-o",
        out.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert_only(dir.path(), &[]);
    // Bad preview options are refused before anything runs.
    let cases: [(&[&str], &str); 4] = [
        (&["--preview", "x.jpg"], ".png extension"),
        (&["--preview-view", "top"], "give --preview FILE.png too"),
        (
            &["--preview", "p.png", "--preview-color", "displacement"],
            "--preview-color displacement is not available here",
        ),
        (
            &["--preview", "p.png", "--preview-size", "5x5"],
            "--preview-size",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec!["run", "check_only", CUBE, "-o", out.to_str().unwrap()];
        let extra: Vec<String> = extra
            .iter()
            .map(|a| {
                if a.ends_with(".png") || a.ends_with(".jpg") {
                    dir.path().join(a).display().to_string()
                } else {
                    a.to_string()
                }
            })
            .collect();
        args.extend(extra.iter().map(String::as_str));
        solidtex(&args).assert_fails(2, &[message]);
    }
    assert_only(dir.path(), &[]);
}
