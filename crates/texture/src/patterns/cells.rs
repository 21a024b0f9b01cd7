//! `cells`: Voronoi cells separated by grooves (leather-like relief).
//!
//! Sites: one per cubic lattice cell of size `C`, at `(c + ½ + j·(u − ½))·C` with `u ∈ [0, 1)³`
//! from a seeded hash of the cell `c` (jitter `j ∈ [0, 1]`). With `F1 ≤ F2` the distances to the
//! nearest and second-nearest site, `e = (F2 − F1)/2` measures the distance to the Voronoi
//! border (exact on the bisector plane, a lower bound elsewhere), and
//! `d = −h·(1 − smoothstep(e / (g/2)))`: a groove of depth `h` and width `g` along every border,
//! flat cell tops elsewhere. `F1` and `F2` are exact: the search grows ring by ring until no
//! unvisited cell can hold a closer site, so `f` is continuous.

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use super::smoothstep;
use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::lattice::for_each_cell_in_ring;
use crate::noise::{hash, unit};

/// Parameters of `cells`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CellsParams {
    /// Mean cell size `C` (mm). Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub cell_size: f64,
    /// Groove depth `h` (mm), positive. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub depth: f64,
    /// Site jitter `j ∈ [0, 1]`: 0 gives a regular cubic lattice. Default 1.
    #[serde(default = "default_jitter")]
    #[schemars(range(min = 0, max = 1))]
    pub jitter: f64,
    /// Groove width `g` (mm) across a border. Default `C / 5`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub groove_width: Option<f64>,
    /// Seed. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

fn default_jitter() -> f64 {
    1.0
}

impl Validate for CellsParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("cell_size", self.cell_size, 1000.0, "mm")?;
        check_positive("depth", self.depth, 100.0, "mm")?;
        check_range("jitter", self.jitter, 0.0, 1.0, "")?;
        if let Some(g) = self.groove_width {
            check_positive(
                "groove_width",
                g,
                self.cell_size,
                "mm (at most the cell size)",
            )?;
        }
        Ok(())
    }
}

impl CellsParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Cells {
        Cells {
            c: self.cell_size,
            h: self.depth,
            j: self.jitter,
            g: self.groove_width.unwrap_or(0.2 * self.cell_size),
            seed: self.seed,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `cells` evaluator.
#[derive(Debug, Clone)]
pub struct Cells {
    c: f64,
    h: f64,
    j: f64,
    g: f64,
    seed: u64,
    frame: FrameXform,
}

impl Cells {
    /// The site of lattice cell `c`.
    #[inline]
    pub fn site(&self, c: [i64; 3]) -> DVec3 {
        let u = DVec3::new(
            unit(hash(c, self.seed, 1)),
            unit(hash(c, self.seed, 2)),
            unit(hash(c, self.seed, 3)),
        );
        (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + DVec3::splat(0.5) + (u - 0.5) * self.j)
            * self.c
    }

    /// Distances `(F1, F2)` to the nearest and second-nearest site.
    #[inline]
    pub fn nearest_two(&self, q: DVec3) -> (f64, f64) {
        let g = q / self.c;
        let cell = g.floor();
        let f = g - cell;
        // Any site in a cell outside ring r is at least (r + margin)·C away.
        let margin = f.min(DVec3::ONE - f).min_element();
        let c = [cell.x as i64, cell.y as i64, cell.z as i64];
        let (mut f1, mut f2) = (f64::INFINITY, f64::INFINITY);
        for r in 0.. {
            for_each_cell_in_ring(c, r, |cc| {
                let d2 = (q - self.site(cc)).length_squared();
                if d2 < f1 {
                    f2 = f1;
                    f1 = d2;
                } else if d2 < f2 {
                    f2 = d2;
                }
            });
            let bound = (r as f64 + margin) * self.c;
            if r >= 1 && f2 <= bound * bound {
                break;
            }
        }
        (f1.sqrt(), f2.sqrt())
    }

    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let (f1, f2) = self.nearest_two(q);
        let e = 0.5 * (f2 - f1);
        -self.h * (1.0 - smoothstep(e / (0.5 * self.g)))
    }
}

impl HeightField for Cells {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.h as f32
    }
    fn smallest_feature(&self) -> f32 {
        self.g as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(j: f64) -> Cells {
        CellsParams {
            cell_size: 2.0,
            depth: 0.3,
            jitter: j,
            groove_width: None,
            seed: 4,
            frame: None,
        }
        .build()
    }

    #[test]
    fn nearest_two_matches_brute_force() {
        let f = cells(1.0);
        for n in 0..3000 {
            let t = n as f64;
            let q = DVec3::new((t * 0.37).sin() * 9.0, (t * 0.71).cos() * 9.0, t * 0.003);
            let mut d: Vec<f64> = Vec::new();
            for x in -8..=8 {
                for y in -8..=8 {
                    for z in -4..=8 {
                        d.push((q - f.site([x, y, z])).length());
                    }
                }
            }
            d.sort_by(f64::total_cmp);
            let (f1, f2) = f.nearest_two(q);
            assert!(
                (f1 - d[0]).abs() < 1e-12 && (f2 - d[1]).abs() < 1e-12,
                "{q}"
            );
        }
    }

    #[test]
    fn regular_lattice_hand_computed() {
        // Jitter 0: sites at cell centres (2k + 1). The point (2, 1, 1) lies on the border
        // between the sites (1, 1, 1) and (3, 1, 1): full depth. A cell centre: F1 = 0, F2 = 2
        // → e = 1 ≥ g/2 = 0.2: flat top, 0.
        let f = cells(0.0);
        assert_eq!(f.height_local(DVec3::new(2.0, 1.0, 1.0)), -0.3);
        assert_eq!(f.height_local(DVec3::new(1.0, 1.0, 1.0)), 0.0);
        // 0.1 from the border: F1 = 0.9, F2 = 1.1 → e = 0.1 = half of g/2 → smoothstep 0.5.
        assert!((f.height_local(DVec3::new(1.9, 1.0, 1.0)) + 0.15).abs() < 1e-12);
        // Periodic with the lattice when regular.
        for k in 0..200 {
            let q = DVec3::new(k as f64 * 0.047, 0.3, -0.8);
            assert!(
                (f.height_local(q) - f.height_local(q + DVec3::new(4.0, -2.0, 6.0))).abs() < 1e-12
            );
        }
    }
}
