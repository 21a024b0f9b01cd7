//! No pattern steps at its features' boundaries (audit17 E6 found one in tall `dots`).
//!
//! Each pattern is sampled along lines that cross many features; every sample interval whose
//! values differ by more than a small threshold `T` is halved, both halves kept while they still
//! differ by more than `T`, down to intervals of `1e-9` mm. A continuous `f` (even one with
//! unbounded slope at a rim, `√` like a hemisphere's) differs by far less than `T` over such an
//! interval; a step of `T` or more survives every halving and is reported with its position.

use glam::DVec3;

use super::Pattern;

/// `d` in frame coordinates, in `f64`, for each pattern (the `HeightField` methods take `f32`
/// points, too coarse to halve an interval 30 times).
fn evaluator(p: &Pattern) -> Box<dyn Fn(DVec3) -> f64> {
    match p {
        Pattern::Scales(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Dots(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Dimples(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Wood(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Marble(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Noise(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Knurl(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
        Pattern::Cells(p) => {
            let f = p.build();
            Box::new(move |q| f.height_local(q))
        }
    }
}

/// The largest step found along `origin + t·dir`, `t ∈ [0, length]`, sampled every `delta`:
/// `(step, t)`, or `None` when every interval closes below `threshold`.
fn largest_step(
    f: &dyn Fn(DVec3) -> f64,
    origin: DVec3,
    dir: DVec3,
    length: f64,
    delta: f64,
    threshold: f64,
) -> Option<(f64, f64)> {
    let at = |t: f64| f(origin + dir * t);
    let mut worst: Option<(f64, f64)> = None;
    let mut stack = Vec::new();
    let n = (length / delta).ceil() as usize;
    let mut prev = at(0.0);
    for i in 1..=n {
        let t1 = i as f64 * delta;
        let v1 = at(t1);
        if (v1 - prev).abs() > threshold {
            stack.push((t1 - delta, prev, t1, v1));
        }
        while let Some((t0, v0, t1, v1)) = stack.pop() {
            if t1 - t0 < 1e-9 {
                let step = (v1 - v0).abs();
                if worst.is_none_or(|(s, _)| step > s) {
                    worst = Some((step, t0));
                }
                continue;
            }
            let tm = 0.5 * (t0 + t1);
            let vm = at(tm);
            if (vm - v0).abs() > threshold {
                stack.push((t0, v0, tm, vm));
            }
            if (v1 - vm).abs() > threshold {
                stack.push((tm, vm, t1, v1));
            }
        }
        prev = v1;
    }
    worst
}

/// Patterns at the study's sizes and at the edges of their parameter ranges (tall and sunk dots,
/// rims as wide as allowed, touching features, full jitter, waviness, turbulence).
const CASES: &[&str] = &[
    r#"{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}"#,
    r#"{"kind": "dots", "diameter": 4, "height": 2.0, "spacing": 4}"#,
    r#"{"kind": "dots", "diameter": 4, "height": 2.5, "spacing": 5}"#,
    r#"{"kind": "dots", "diameter": 4, "height": -3, "spacing": 4.5}"#,
    r#"{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5, "profile": "flat", "rim": 2}"#,
    r#"{"kind": "scales", "size": 1.5, "height": 0.5}"#,
    r#"{"kind": "scales", "size": 1.5, "height": 0.5, "concave": true, "waviness": 1}"#,
    r#"{"kind": "dimples", "diameter": 5, "diameter_jitter": 1.5, "depth": 1, "spacing": 7}"#,
    r#"{"kind": "dimples", "diameter": 5, "diameter_jitter": 2.5, "depth": 1, "spacing": 2, "rim": 1.2}"#,
    r#"{"kind": "cells", "cell_size": 2, "depth": 0.3}"#,
    r#"{"kind": "cells", "cell_size": 2, "depth": 0.3, "jitter": 0, "groove_width": 2}"#,
    r#"{"kind": "knurl", "pitch": 1, "depth": 0.3}"#,
    r#"{"kind": "knurl", "pitch": 1, "depth": 0.3, "angle": 89}"#,
    r#"{"kind": "wood", "width": 0.6, "depth": 0.3, "spacing": 1.5, "turbulence": 1, "anisotropy": 1}"#,
    r#"{"kind": "wood", "width": 1.5, "depth": 0.3, "spacing": 1.5, "flank": 0.75}"#,
    r#"{"kind": "marble", "spacing": 4, "depth": 0.5, "width": 4, "turbulence": 2}"#,
    r#"{"kind": "noise", "amplitude": 0.3, "feature_size": 3, "octaves": 4}"#,
];

#[test]
fn no_pattern_steps_at_its_feature_boundaries() {
    use solidtex_mesh::params::Validate;
    // Five lines 60 mm long, none along a lattice axis, two in the plane of the origin's layer
    // of sites (z = 0), so they cross many features of every pattern and its cell boundaries.
    let lines = [
        (DVec3::new(-0.3, 0.0, 0.0), DVec3::new(1.0, 0.37, 0.0)),
        (DVec3::new(0.1, -0.2, 0.0), DVec3::new(0.3, 1.0, 0.0)),
        (DVec3::new(0.2, 0.7, -5.1), DVec3::new(0.61, 0.43, 1.0)),
        (DVec3::new(-20.3, 3.1, 1.7), DVec3::new(1.0, -0.21, 0.13)),
        (DVec3::new(4.4, -9.0, 2.9), DVec3::new(-0.52, 1.0, 0.29)),
    ];
    let length = 60.0;
    for json in CASES {
        let pattern: Pattern = serde_json::from_str(json).unwrap();
        pattern.validate().unwrap();
        let f = evaluator(&pattern);
        let threshold = 2e-3 * pattern.relief();
        // The lines cross the features: the samples span most of the relief.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (origin, dir) in lines {
            for i in 0..=(length / 0.01) as usize {
                let v = f(origin + dir.normalize() * (i as f64 * 0.01));
                (lo, hi) = (lo.min(v), hi.max(v));
            }
        }
        assert!(
            hi - lo > 0.5 * pattern.relief(),
            "{json}: the lines see {lo}..{hi} mm only"
        );
        for (origin, dir) in lines {
            let found = largest_step(&*f, origin, dir.normalize(), length, 0.01, threshold);
            assert!(
                found.is_none(),
                "{json}: a step of {:?} mm (at t) along {origin} + t·{dir}",
                found
            );
        }
    }
}

/// The scan finds a step: the old `dots` formula for `|H| > a` (its sphere's upper half),
/// 0.9 mm at the rim for Ø 4 mm and 2.5 mm high, and a step of just over the threshold.
#[test]
fn the_scan_finds_steps() {
    let (a, h) = (2.0f64, 2.5f64);
    let sphere = (a * a + h * h) / (2.0 * h);
    let old = move |q: DVec3| {
        let (r2, _) = crate::lattice::nearest_close_packed(q, 5.0);
        if r2 >= a * a {
            0.0
        } else {
            ((sphere * sphere - r2).sqrt() - (sphere - h)).max(0.0)
        }
    };
    let (step, t) = largest_step(&old, DVec3::ZERO, DVec3::X, 10.0, 0.01, 2.5e-3).unwrap();
    assert!((step - 2.0 * (h - sphere)).abs() < 1e-6, "{step}");
    let m = t % 5.0;
    assert!((m - a).abs() < 1e-6 || (m - (5.0 - a)).abs() < 1e-6, "{t}");
    let small = |q: DVec3| {
        if q.x > 1.234 {
            0.3 * q.x + 1.1e-3
        } else {
            0.3 * q.x
        }
    };
    let (step, t) = largest_step(&small, DVec3::ZERO, DVec3::X, 3.0, 0.01, 1e-3).unwrap();
    assert!(step > 1e-3 && (t - 1.234).abs() < 1e-6, "{step} {t}");
}
