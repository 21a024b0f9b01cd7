//! The texture catalogue: one module per pattern, each a pure function `f(p) -> d` (mm).
//!
//! Every pattern has a serde parameter struct (`XxxParams`, the JSON form) and a compiled
//! evaluator implementing [`HeightField`](crate::HeightField), built by [`Pattern::height_field`].

pub mod cells;
pub mod dimples;
pub mod dots;
pub mod knurl;
pub mod marble;
pub mod noise;
pub mod scales;
#[cfg(test)]
mod steps;
pub mod wood;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate};

use crate::HeightField;
use crate::frame::Frame;

/// A texture pattern, tagged by `kind` in JSON: `{"kind": "scales", "size": 1.5, "height": 0.5}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Pattern {
    /// Fish/reptile scales: spherical caps on a close-packed lattice.
    Scales(scales::ScalesParams),
    /// Regular raised or sunk round dots on a close-packed lattice.
    Dots(dots::DotsParams),
    /// Flat-bottomed random depressions on a jittered lattice.
    Dimples(dimples::DimplesParams),
    /// Wood grain: concentric trapezoidal grooves around the frame's Z axis.
    Wood(wood::WoodParams),
    /// Marble veins: turbulent parallel grooves.
    Marble(marble::MarbleParams),
    /// Fractal turbulence as a relief.
    Noise(noise::NoiseParams),
    /// Diamond knurling from two crossed families of V-grooves.
    Knurl(knurl::KnurlParams),
    /// Voronoi cells separated by grooves (leather-like).
    Cells(cells::CellsParams),
}

impl Pattern {
    /// The `kind` name as in JSON.
    pub fn kind(&self) -> &'static str {
        match self {
            Pattern::Scales(_) => "scales",
            Pattern::Dots(_) => "dots",
            Pattern::Dimples(_) => "dimples",
            Pattern::Wood(_) => "wood",
            Pattern::Marble(_) => "marble",
            Pattern::Noise(_) => "noise",
            Pattern::Knurl(_) => "knurl",
            Pattern::Cells(_) => "cells",
        }
    }

    /// The pattern's frame, if any.
    pub fn frame(&self) -> Option<&Frame> {
        match self {
            Pattern::Scales(p) => p.frame.as_ref(),
            Pattern::Dots(p) => p.frame.as_ref(),
            Pattern::Dimples(p) => p.frame.as_ref(),
            Pattern::Wood(p) => p.frame.as_ref(),
            Pattern::Marble(p) => p.frame.as_ref(),
            Pattern::Noise(p) => p.frame.as_ref(),
            Pattern::Knurl(p) => p.frame.as_ref(),
            Pattern::Cells(p) => p.frame.as_ref(),
        }
    }

    /// Peak-to-valley height of the relief (mm): the pattern's height or depth (twice the
    /// amplitude for `noise`).
    pub fn relief(&self) -> f64 {
        match self {
            Pattern::Scales(p) => p.height.abs(),
            Pattern::Dots(p) => p.height.abs(),
            Pattern::Dimples(p) => p.depth,
            Pattern::Wood(p) => p.depth,
            Pattern::Marble(p) => p.depth,
            Pattern::Noise(p) => 2.0 * p.amplitude,
            Pattern::Knurl(p) => p.depth,
            Pattern::Cells(p) => p.depth,
        }
    }

    /// The distance over which the pattern repeats (mm): its lattice spacing, scale size, ring
    /// or vein spacing, knurl pitch, cell size or noise feature size. A part a few periods
    /// across shows the pattern; one about a period across shows one feature or none.
    pub fn period(&self) -> f64 {
        match self {
            Pattern::Scales(p) => p.size,
            Pattern::Dots(p) => p.spacing,
            Pattern::Dimples(p) => p.spacing,
            Pattern::Wood(p) => p.spacing,
            Pattern::Marble(p) => p.spacing,
            Pattern::Noise(p) => p.feature_size,
            Pattern::Knurl(p) => p.pitch,
            Pattern::Cells(p) => p.cell_size,
        }
    }

    /// Fields given that change nothing with the others as they are, each with why (the plan
    /// warns about them by path, as about a mask's; audit26 F6: a dots `rim` without the flat
    /// profile gave a byte-identical file and no word). Seeds count when non-zero, the default.
    pub fn ignored_fields(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let unseeded = "seeds the turbulence, and `turbulence` is 0: it does nothing; give a \
                        turbulence too, or leave it out";
        match self {
            Pattern::Dots(p) if p.rim.is_some() && p.profile == dots::DotProfile::Cap => {
                out.push((
                    "rim",
                    "is the rim width of the `flat` profile, and the profile is `cap`: it does \
                     nothing; give \"profile\": \"flat\" too, or leave it out"
                        .to_owned(),
                ));
            }
            Pattern::Wood(p) if p.turbulence == 0.0 && p.seed != 0 => {
                out.push(("seed", unseeded.to_owned()));
            }
            Pattern::Marble(p) if p.turbulence == 0.0 => {
                if p.seed != 0 {
                    out.push(("seed", unseeded.to_owned()));
                }
                if p.octaves != marble::DEFAULT_OCTAVES {
                    out.push((
                        "octaves",
                        "are the turbulence's, and `turbulence` is 0: they do nothing; give a \
                         turbulence too, or leave them out"
                            .to_owned(),
                    ));
                }
            }
            _ => {}
        }
        out
    }

    /// Compiles the pattern into an evaluator. Call after [`Validate::validate`].
    pub fn height_field(&self) -> Box<dyn HeightField> {
        match self {
            Pattern::Scales(p) => Box::new(p.build()),
            Pattern::Dots(p) => Box::new(p.build()),
            Pattern::Dimples(p) => Box::new(p.build()),
            Pattern::Wood(p) => Box::new(p.build()),
            Pattern::Marble(p) => Box::new(p.build()),
            Pattern::Noise(p) => Box::new(p.build()),
            Pattern::Knurl(p) => Box::new(p.build()),
            Pattern::Cells(p) => Box::new(p.build()),
        }
    }
}

impl Validate for Pattern {
    fn validate(&self) -> Result<(), InvalidParam> {
        match self {
            Pattern::Scales(p) => p.validate(),
            Pattern::Dots(p) => p.validate(),
            Pattern::Dimples(p) => p.validate(),
            Pattern::Wood(p) => p.validate(),
            Pattern::Marble(p) => p.validate(),
            Pattern::Noise(p) => p.validate(),
            Pattern::Knurl(p) => p.validate(),
            Pattern::Cells(p) => p.validate(),
        }?;
        if let Some(f) = self.frame() {
            f.validate().map_err(|e| e.within("frame"))?;
        }
        Ok(())
    }
}

/// Smoothstep `3t² − 2t³` of `t` clamped to `[0, 1]`.
#[inline]
pub(crate) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}
