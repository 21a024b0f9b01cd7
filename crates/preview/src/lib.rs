//! solidtex preview: a software rendering of a mesh, so a user sees a texture without a slicer.
//!
//! [`render`] draws a [`Mesh`] with an orthographic camera ([`View`]: iso, front, top, …) fitted
//! to the mesh, into an RGBA [`Image`] that [`write_png`] saves. Parameters are in
//! [`PreviewParams`] (also the JSON form of a pipeline `preview` stage).
//!
//! The renderer is a z-buffer rasteriser on the CPU, built for meshes of millions of triangles:
//! 1. project the vertices onto a fixed-point sample grid (supersampled for anti-aliasing);
//! 2. rasterise triangle chunks in parallel, each into its own (depth, triangle id) buffer with
//!    exact integer coverage (no cracks between triangles), and merge the buffers in order, which
//!    keeps what a sequential pass would: the result does not depend on the thread count;
//! 3. shade each sample from the triangle it shows (deferred shading: crease-aware corner
//!    normals interpolated per sample, so smooth surfaces look smooth and sharp edges stay sharp;
//!    two lights and ambient; colour from the chosen [`ColorMode`]) and average the samples of
//!    each pixel.
//!
//! Output is deterministic: the same mesh and parameters give the same bytes.
//!
//! [`signed_distances`] gives the per-vertex scalars of `--color displacement`: the signed
//! distance from a reference mesh, signed by the closest feature's angle-weighted pseudo-normal.

mod camera;
mod image;
mod params;
mod raster;
mod shade;
mod signed;
mod surface;

use std::path::PathBuf;

use rayon::prelude::*;
use solidtex_mesh::Mesh;
use solidtex_mesh::params::{InvalidParam, Validate};

pub use image::{Image, prepare_png, write_png};
pub use params::{BackFaces, ColorMode, MAX_SAMPLES, PreviewParams, View, parse_size};
pub use signed::signed_distances;

use camera::Basis;
use shade::{Albedo, ColorMap, Shader};

/// Faces meeting at more than this angle's cosine (about 35°) are shaded as a sharp edge.
const CREASE_COS: f32 = 0.82;

/// Why a preview could not be rendered or written.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// A parameter is out of range.
    #[error("invalid preview parameter {0}")]
    InvalidParam(#[from] InvalidParam),
    /// `displacement` colour needs per-vertex scalars and none were given.
    #[error(
        "colour mode `displacement` needs one scalar per vertex (the displacement), none given"
    )]
    MissingScalars,
    /// The per-vertex scalars do not match the mesh.
    #[error("per-vertex scalars: expected one per vertex ({expected}), got {got}")]
    ScalarCount {
        /// Number of vertices.
        expected: usize,
        /// Number of scalars given.
        got: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// Triangle number.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// More triangles than the renderer's ids can tell apart (2³¹ − 1).
    #[error("too many triangles to render ({0})")]
    TooManyTriangles(usize),
    /// Creating, writing or renaming the PNG file failed. (The cause is in the message and not
    /// a `source()`, so chain-printing reporters do not say it twice.)
    #[error("writing {}: {error}", path.display())]
    Io {
        /// The PNG file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("encoding PNG {}: {error}", path.display())]
    Encode {
        /// The PNG file.
        path: PathBuf,
        /// The encoder's error.
        error: png::EncodingError,
    },
}

/// Renders `mesh` as `params` say.
///
/// `per_vertex_scalar` (one value per vertex, e.g. the texture displacement in mm) is the colour
/// source of [`ColorMode::Displacement`] and is required there; other modes ignore it, but its
/// length is checked whenever it is given. Non-finite vertices and the triangles using them are
/// not drawn; an empty mesh gives a background-only image.
pub fn render(
    mesh: &Mesh,
    params: &PreviewParams,
    per_vertex_scalar: Option<&[f32]>,
) -> Result<Image, PreviewError> {
    check_inputs(mesh, params, per_vertex_scalar)?;
    let s = params.supersampling;
    let (width, height) = (params.width * s, params.height * s);
    let basis = Basis::of(params.view);
    let margin = params.margin * params.width.min(params.height) as f32 * s as f32;

    let screen = camera::project(&mesh.positions, &basis, width, height, margin);
    let buffer = raster::rasterize(
        &screen,
        &mesh.triangles,
        width,
        height,
        params.back_faces == BackFaces::Cull,
    );
    let faces = surface::face_normals(mesh);
    let corners = surface::CornerNormals::new(mesh, &faces, CREASE_COS);

    let (sequential, diverging) = (ColorMap::sequential(), ColorMap::diverging());
    let curvature;
    let albedo = match params.color {
        ColorMode::Shaded => Albedo::Uniform(shade::srgb8_to_linear(params.base_color)),
        ColorMode::Displacement => {
            let values = per_vertex_scalar.ok_or(PreviewError::MissingScalars)?;
            let [lo, hi] = params.color_range.unwrap_or_else(|| min_max(values));
            Albedo::Scalar {
                values,
                lo,
                hi,
                map: &sequential,
            }
        }
        ColorMode::Curvature => {
            curvature = surface::mean_curvature(mesh, corners.vertex_normals());
            let [lo, hi] = params
                .color_range
                .unwrap_or_else(|| symmetric_percentile(&curvature, 0.95));
            Albedo::Scalar {
                values: &curvature,
                lo,
                hi,
                map: &diverging,
            }
        }
    };
    let shader = Shader {
        mesh,
        screen: &screen,
        faces: &faces,
        corners: &corners,
        albedo,
        basis,
        background: shade::srgb8_to_linear(params.background),
    };
    Ok(shade::resolve(&buffer, &shader, s))
}

fn check_inputs(
    mesh: &Mesh,
    params: &PreviewParams,
    scalars: Option<&[f32]>,
) -> Result<(), PreviewError> {
    params.validate()?;
    if let Some(v) = scalars
        && v.len() != mesh.positions.len()
    {
        return Err(PreviewError::ScalarCount {
            expected: mesh.positions.len(),
            got: v.len(),
        });
    }
    if mesh.triangles.len() >= raster::BACK_FACE_BIT as usize {
        return Err(PreviewError::TooManyTriangles(mesh.triangles.len()));
    }
    let n = mesh.positions.len();
    if let Some(t) = mesh
        .triangles
        .par_iter()
        .position_first(|t| t.iter().any(|&i| i as usize >= n))
    {
        let index = *mesh.triangles[t]
            .iter()
            .find(|&&i| i as usize >= n)
            .unwrap_or(&0);
        return Err(PreviewError::IndexOutOfRange {
            triangle: t,
            index,
            vertex_count: n,
        });
    }
    Ok(())
}

/// Range of the finite values, widened if they are all equal (so the scale is defined).
fn min_max(values: &[f32]) -> [f32; 2] {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    widen([lo, hi])
}

/// `[-r, r]` with `r` the `q`-quantile of the finite magnitudes: robust to the few extreme
/// values that sharp corners give a curvature estimate.
fn symmetric_percentile(values: &[f32], q: f32) -> [f32; 2] {
    let mut mags: Vec<f32> = values
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    if mags.is_empty() {
        return widen([0.0, 0.0]);
    }
    let k = ((mags.len() - 1) as f32 * q) as usize;
    let (_, r, _) = mags.select_nth_unstable_by(k, f32::total_cmp);
    widen([-*r, *r])
}

fn widen([lo, hi]: [f32; 2]) -> [f32; 2] {
    if !(lo.is_finite() && hi.is_finite()) {
        return [-1.0, 1.0];
    }
    if hi - lo > f32::EPSILON * lo.abs().max(hi.abs()).max(1e-6) {
        [lo, hi]
    } else {
        [lo - 1e-6, hi + 1e-6]
    }
}
