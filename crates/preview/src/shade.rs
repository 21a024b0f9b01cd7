//! Deferred shading: turns the (depth, triangle) samples into pixels.
//!
//! Per sample, the covering triangle's barycentric weights are recomputed at the sample centre
//! (exactly, from the fixed-point vertices) and used to interpolate the corner normals (Phong
//! shading; crease-aware, so sharp edges stay sharp) and the colour scalar. Lighting is
//! computed in linear RGB (ambient, a key and a fill directional light fixed to the camera, a
//! Blinn highlight from the key light) and the samples of a pixel are averaged before sRGB
//! encoding.

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use crate::Image;
use crate::camera::{Basis, SUBPIXEL_BITS, ScreenVertex};
use crate::raster::{BACK_FACE_BIT, NO_TRIANGLE, SampleBuffer, edge};
use crate::surface::CornerNormals;

// Chosen so the three faces of a box in the iso view read clearly apart: top ≈ 0.96, left
// ≈ 0.46, right ≈ 0.30 in linear light (0.98, 0.71, 0.58 in sRGB).
const AMBIENT: f32 = 0.08;
/// (direction towards the light in camera space: x right, y up, z towards the viewer; intensity).
const KEY_LIGHT: (Vec3, f32) = (Vec3::new(-0.30, 0.60, 0.74), 0.85);
const FILL_LIGHT: (Vec3, f32) = (Vec3::new(0.50, -0.10, 0.86), 0.25);
const SPECULAR: f32 = 0.20;
/// Colour (sRGB) of triangles seen from behind.
const BACK_FACE_COLOR: [u8; 3] = [215, 55, 45];

/// How a sample gets its unlit colour.
pub(crate) enum Albedo<'a> {
    /// One colour (linear RGB).
    Uniform(Vec3),
    /// A per-vertex scalar, interpolated, mapped through `map` over `[lo, hi]`.
    Scalar {
        values: &'a [f32],
        lo: f32,
        hi: f32,
        map: &'a ColorMap,
    },
}

/// A colour scale sampled at 256 steps, in linear RGB.
pub(crate) struct ColorMap(Vec<Vec3>);

impl ColorMap {
    /// Piecewise-linear scale through sRGB control points spread evenly over [0, 1].
    fn through(points: &[[u8; 3]]) -> ColorMap {
        let steps = (0..256)
            .map(|k| {
                let x = k as f32 / 255.0 * (points.len() - 1) as f32;
                let i = (x as usize).min(points.len() - 2);
                let f = x - i as f32;
                let (a, b) = (
                    Vec3::from(points[i].map(|c| c as f32)),
                    Vec3::from(points[i + 1].map(|c| c as f32)),
                );
                let srgb = a.lerp(b, f) / 255.0;
                Vec3::new(
                    srgb_to_linear(srgb.x),
                    srgb_to_linear(srgb.y),
                    srgb_to_linear(srgb.z),
                )
            })
            .collect();
        ColorMap(steps)
    }

    /// Sequential scale for displacement: dark blue, teal, green, yellow.
    pub fn sequential() -> ColorMap {
        ColorMap::through(&[
            [68, 1, 84],
            [59, 82, 139],
            [33, 145, 140],
            [94, 201, 98],
            [253, 231, 37],
        ])
    }

    /// Diverging scale for curvature: blue (concave), light grey (flat), red (convex).
    pub fn diverging() -> ColorMap {
        ColorMap::through(&[
            [50, 80, 190],
            [140, 170, 235],
            [225, 225, 225],
            [240, 150, 120],
            [185, 25, 35],
        ])
    }

    fn at(&self, t: f32) -> Vec3 {
        let k = (t.clamp(0.0, 1.0) * 255.0 + 0.5) as usize;
        self.0[k.min(255)]
    }
}

pub(crate) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

pub(crate) fn srgb8_to_linear(c: [u8; 3]) -> Vec3 {
    Vec3::from(c.map(|c| srgb_to_linear(c as f32 / 255.0)))
}

/// Everything the shading of one sample needs.
pub(crate) struct Shader<'a> {
    pub mesh: &'a Mesh,
    pub screen: &'a [ScreenVertex],
    /// Unit normal per triangle.
    pub faces: &'a [Vec3],
    /// Shading normals per triangle corner.
    pub corners: &'a CornerNormals,
    pub albedo: Albedo<'a>,
    pub basis: Basis,
    pub background: Vec3,
}

/// Averages `samples × samples` shaded samples per pixel into a `width × height` image.
pub(crate) fn resolve(buffer: &SampleBuffer, shader: &Shader<'_>, samples: u32) -> Image {
    let (width, height) = (buffer.width / samples, buffer.height / samples);
    let lights = Lights::new(&shader.basis);
    let encode = SrgbEncoder::new();
    let back_color = srgb8_to_linear(BACK_FACE_COLOR);
    let mut rgba = vec![0u8; width as usize * height as usize * 4];
    let inv = 1.0 / (samples * samples) as f32;
    rgba.par_chunks_mut(width as usize * 4)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..width as usize {
                let mut acc = Vec3::ZERO;
                for sy in 0..samples as usize {
                    let j = y * samples as usize + sy;
                    for sx in 0..samples as usize {
                        let i = x * samples as usize + sx;
                        let id = buffer.id[j * buffer.width as usize + i];
                        acc += if id == NO_TRIANGLE {
                            shader.background
                        } else {
                            shader.sample(id, i as i64, j as i64, &lights, back_color)
                        };
                    }
                }
                let c = acc * inv;
                row[x * 4..x * 4 + 4].copy_from_slice(&[
                    encode.at(c.x),
                    encode.at(c.y),
                    encode.at(c.z),
                    255,
                ]);
            }
        });
    Image {
        width,
        height,
        rgba,
    }
}

/// The lights in world space.
struct Lights {
    key: Vec3,
    fill: Vec3,
    half: Vec3,
}

impl Lights {
    fn new(basis: &Basis) -> Lights {
        let key = basis.to_world(KEY_LIGHT.0.normalize());
        Lights {
            key,
            fill: basis.to_world(FILL_LIGHT.0.normalize()),
            half: (key + basis.toward_viewer).normalize(),
        }
    }
}

impl Shader<'_> {
    fn sample(&self, id: u32, i: i64, j: i64, lights: &Lights, back_color: Vec3) -> Vec3 {
        let back = id & BACK_FACE_BIT != 0;
        let t = (id & !BACK_FACE_BIT) as usize;
        let tri = self.mesh.triangles[t];
        let [a, b, c] = tri.map(|v| self.screen[v as usize]);
        let one = 1i64 << SUBPIXEL_BITS;
        let (px, py) = (i * one + one / 2, j * one + one / 2);
        let area = edge(a, b, c.x as i64, c.y as i64) as f32;
        let w = Vec3::new(
            edge(b, c, px, py) as f32,
            edge(c, a, px, py) as f32,
            edge(a, b, px, py) as f32,
        ) / area;
        // The sample is inside the triangle up to the boundary rule; clamp the rounding.
        let w = w.max(Vec3::ZERO);
        let w = w / (w.x + w.y + w.z).max(f32::MIN_POSITIVE);

        let face = self.faces[t];
        let [na, nb, nc] = [0, 1, 2].map(|k| self.corners.get(t, k, tri[k]));
        let n = (na * w.x + nb * w.y + nc * w.z).normalize_or(face);
        let n = if back { -n } else { n };

        let albedo = if back {
            back_color
        } else {
            match &self.albedo {
                Albedo::Uniform(c) => *c,
                Albedo::Scalar {
                    values,
                    lo,
                    hi,
                    map,
                } => {
                    let s = values[tri[0] as usize] * w.x
                        + values[tri[1] as usize] * w.y
                        + values[tri[2] as usize] * w.z;
                    map.at((s - lo) / (hi - lo))
                }
            }
        };
        let diffuse = AMBIENT
            + KEY_LIGHT.1 * n.dot(lights.key).max(0.0)
            + FILL_LIGHT.1 * n.dot(lights.fill).max(0.0);
        // Blinn highlight, exponent 32 by repeated squaring.
        let mut s = n.dot(lights.half).max(0.0);
        for _ in 0..5 {
            s *= s;
        }
        albedo * diffuse + Vec3::splat(SPECULAR * s)
    }
}

/// Linear [0, 1] → sRGB byte through a table (4096 steps).
struct SrgbEncoder(Vec<u8>);

impl SrgbEncoder {
    const STEPS: usize = 4096;

    fn new() -> Self {
        SrgbEncoder(
            (0..=Self::STEPS)
                .map(|k| (linear_to_srgb(k as f32 / Self::STEPS as f32) * 255.0 + 0.5) as u8)
                .collect(),
        )
    }

    fn at(&self, c: f32) -> u8 {
        self.0[(c.clamp(0.0, 1.0) * Self::STEPS as f32 + 0.5) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_conversions_invert_each_other() {
        let enc = SrgbEncoder::new();
        for v in [0u8, 1, 10, 64, 128, 200, 255] {
            let lin = srgb_to_linear(v as f32 / 255.0);
            assert!((enc.at(lin) as i32 - v as i32).abs() <= 1, "{v}");
        }
    }

    #[test]
    fn color_maps_hit_their_end_points() {
        let m = ColorMap::sequential();
        assert!((m.at(0.0) - srgb8_to_linear([68, 1, 84])).length() < 1e-6);
        assert!((m.at(2.0) - srgb8_to_linear([253, 231, 37])).length() < 1e-6);
        let d = ColorMap::diverging();
        assert!((d.at(0.5) - srgb8_to_linear([225, 225, 225])).length() < 0.01);
    }
}
