//! `dimples`: flat-bottomed random depressions (study: Ø 5.0 ± 1.5 mm on a 170 mm part; those
//! are the balls' diameters: a face cuts them off-centre and shows smaller and shallower ones,
//! see `a_face_shows_slices_of_the_dimples`).
//!
//! **Interpretation** (the study's "point location" with random diameters): a jittered cubic
//! lattice of cell `spacing`; cell `c` holds one site at `(c + u)·spacing` with `u ∈ [0, 1)³`
//! and one diameter `D + J·v`, `v ∈ [−1, 1)`, all from a seeded hash of `c`. A site of radius
//! `R` depresses the surface by `depth` within `R − rim` of it, rising along a smoothstep rim to
//! 0 at `R` (3-D distance, so a surface sees dimples of random size). Overlapping dimples take
//! the deepest value (`min`), which keeps `f` continuous.

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use super::smoothstep;
use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::noise::{hash, signed, unit};

/// Parameters of `dimples`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DimplesParams {
    /// Mean diameter `D` (mm). Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub diameter: f64,
    /// Diameter jitter `J` (mm): diameters are uniform in `D ± J`; `J < D`. Default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 990))]
    pub diameter_jitter: f64,
    /// Depth (mm), positive. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub depth: f64,
    /// Lattice cell size (mm): one dimple per cell on average. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 2000))]
    pub spacing: f64,
    /// Width of the sloped rim (mm). Default `min(depth, (D − J)/4)`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 500))]
    pub rim: Option<f64>,
    /// Seed of the random sites and diameters. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

impl Validate for DimplesParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("diameter", self.diameter, 1000.0, "mm")?;
        check_range(
            "diameter_jitter",
            self.diameter_jitter,
            0.0,
            0.99 * self.diameter,
            "mm (below the diameter)",
        )?;
        check_positive("depth", self.depth, 100.0, "mm")?;
        check_positive("spacing", self.spacing, 2000.0, "mm")?;
        let largest = self.diameter + self.diameter_jitter;
        if self.spacing * 8.0 < largest {
            return Err(InvalidParam::new(
                "spacing",
                format!(
                    "{} mm is below 1/8 of the largest diameter (diameter + diameter_jitter = \
                     {largest} mm): at least {} mm",
                    self.spacing,
                    largest / 8.0
                ),
            ));
        }
        if let Some(rim) = self.rim {
            let r_min = 0.5 * (self.diameter - self.diameter_jitter);
            check_positive("rim", rim, r_min, "mm (at most the smallest radius)")?;
        }
        Ok(())
    }
}

impl DimplesParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Dimples {
        let r_min = 0.5 * (self.diameter - self.diameter_jitter);
        let r_max = 0.5 * (self.diameter + self.diameter_jitter);
        Dimples {
            d: self.diameter,
            j: self.diameter_jitter,
            depth: self.depth,
            spacing: self.spacing,
            rim: self.rim.unwrap_or(self.depth.min(0.5 * r_min)),
            r_min,
            reach: (r_max / self.spacing).ceil() as i64,
            seed: self.seed,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `dimples` evaluator.
#[derive(Debug, Clone)]
pub struct Dimples {
    d: f64,
    j: f64,
    depth: f64,
    spacing: f64,
    rim: f64,
    r_min: f64,
    /// Cells to search on each side: a site anywhere in its cell reaches this far.
    reach: i64,
    seed: u64,
    frame: FrameXform,
}

impl Dimples {
    /// Site and radius of lattice cell `c`.
    #[inline]
    pub fn site(&self, c: [i64; 3]) -> (DVec3, f64) {
        let u = DVec3::new(
            unit(hash(c, self.seed, 1)),
            unit(hash(c, self.seed, 2)),
            unit(hash(c, self.seed, 3)),
        );
        let site = (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + u) * self.spacing;
        (
            site,
            0.5 * (self.d + self.j * signed(hash(c, self.seed, 4))),
        )
    }

    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let c = (q / self.spacing).floor();
        let c = [c.x as i64, c.y as i64, c.z as i64];
        let mut deepest = 0.0f64;
        let n = self.reach;
        for dx in -n..=n {
            for dy in -n..=n {
                for dz in -n..=n {
                    let (site, radius) = self.site([c[0] + dx, c[1] + dy, c[2] + dz]);
                    let r2 = (q - site).length_squared();
                    if r2 >= radius * radius {
                        continue;
                    }
                    let t = (radius - r2.sqrt()) / self.rim; // 0 at the edge, ≥ 1 on the floor
                    deepest = deepest.min(-self.depth * smoothstep(t));
                }
            }
        }
        deepest
    }
}

impl HeightField for Dimples {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.depth as f32
    }
    fn smallest_feature(&self) -> f32 {
        self.r_min.min(2.0 * self.rim) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dimples(seed: u64) -> Dimples {
        DimplesParams {
            diameter: 5.0,
            diameter_jitter: 1.5,
            depth: 0.4,
            spacing: 7.0,
            rim: None,
            seed,
            frame: None,
        }
        .build()
    }

    #[test]
    fn a_spacing_below_an_eighth_of_the_largest_diameter_is_refused_with_the_figures() {
        let p = |spacing: f64| DimplesParams {
            diameter: 5.0,
            diameter_jitter: 1.0,
            depth: 0.4,
            spacing,
            rim: None,
            seed: 0,
            frame: None,
        };
        let e = p(0.7).validate().unwrap_err();
        assert_eq!(e.field, "spacing");
        assert!(
            e.message.contains("= 6 mm") && e.message.contains("at least 0.75 mm"),
            "{e}"
        );
        assert!(p(0.75).validate().is_ok());
    }

    #[test]
    fn hand_computed_around_one_site() {
        let f = dimples(3);
        let (site, radius) = f.site([0, 0, 0]);
        assert!((1.75..3.25).contains(&radius));
        // At the site: the flat floor (unless another, deeper dimple overlaps: none deeper).
        assert_eq!(f.height_local(site), -0.4);
        // rim = min(0.4, 1.75/2) = 0.4. Half-way up the rim (t = 0.5): −depth/2, unless a
        // neighbouring dimple overlaps that point.
        let q = site + DVec3::new(radius - 0.2, 0.0, 0.0);
        let others = (-1..=1)
            .flat_map(|x| (-1..=1).flat_map(move |y| (-1..=1).map(move |z| [x, y, z])))
            .filter(|c| *c != [0, 0, 0])
            .all(|c| {
                let (s, r) = f.site(c);
                (q - s).length() >= r
            });
        if others {
            assert!((f.height_local(q) + 0.2).abs() < 1e-12);
        }
        // Just outside every dimple: 0; and the value is never below −depth.
        for n in 0..5000 {
            let p = DVec3::new(n as f64 * 0.013, (n as f64 * 0.1).sin() * 10.0, 1.0);
            let d = f.height_local(p);
            assert!((-0.4..=0.0).contains(&d));
        }
    }

    #[test]
    fn brute_force_agrees() {
        // Reference: the same sites over a wide block of cells.
        let f = dimples(9);
        for n in 0..2000 {
            let t = n as f64;
            let q = DVec3::new((t * 0.37).sin() * 20.0, (t * 0.11).cos() * 20.0, t * 0.01);
            let mut e = 0.0f64;
            for x in -5..=5 {
                for y in -5..=5 {
                    for z in -2..=3 {
                        let (s, r) = f.site([x, y, z]);
                        let dist = (q - s).length();
                        if dist < r {
                            e = e.min(-0.4 * smoothstep((r - dist) / 0.4));
                        }
                    }
                }
            }
            assert!((f.height_local(q) - e).abs() < 1e-12, "{q}");
        }
    }

    /// What a face shows (audit12 H8): the slices of the balls its plane cuts, Ø `2√(R² − t²)`
    /// for a site at distance `t`, full depth only where `t ≤ R − rim`. The study's dimples
    /// (D 5, J 1.5, depth 1, spacing 7: rim 0.875) on 20 planes 60 × 60 mm: the figures
    /// docs/textures.md quotes.
    #[test]
    fn a_face_shows_slices_of_the_dimples() {
        let study = DimplesParams {
            diameter: 5.0,
            diameter_jitter: 1.5,
            depth: 1.0,
            spacing: 7.0,
            rim: None,
            seed: 0,
            frame: None,
        }
        .build();
        let (mut diameters, mut shallow, mut centre_checked) = (Vec::new(), 0, 0);
        for plane in 0..20 {
            let z0 = 0.37 * plane as f64 + 7.0 * plane as f64;
            let k0 = (z0 / 7.0).floor() as i64;
            for i in 0..9 {
                for j in 0..9 {
                    for k in [k0 - 1, k0, k0 + 1] {
                        let (site, r) = study.site([i, j, k]);
                        let t = (site.z - z0).abs();
                        let inside = (0.0..60.0).contains(&site.x) && (0.0..60.0).contains(&site.y);
                        if t >= r || !inside {
                            continue;
                        }
                        let d = 2.0 * (r * r - t * t).sqrt();
                        assert!(d <= 5.0 + 1.5, "{d}");
                        diameters.push(d);
                        let at_centre = study.height_local(DVec3::new(site.x, site.y, z0));
                        if t > r - study.rim {
                            shallow += 1;
                        } else {
                            // On the floor unless a neighbour is deeper (it cannot be: full depth).
                            assert_eq!(at_centre, -1.0, "{site} {r} {t}");
                            centre_checked += 1;
                        }
                    }
                }
            }
        }
        diameters.sort_by(f64::total_cmp);
        let n = diameters.len();
        assert_eq!((n, centre_checked), (1081, 705));
        // Median Ø 4.22 mm, a tenth under 2.07 mm, a tenth over 5.79 mm: not "5 ± 1.5".
        let at = |q: usize| diameters[q * n / 10];
        assert!((4.1..4.3).contains(&at(5)), "{}", at(5));
        assert!((2.0..2.2).contains(&at(1)), "{}", at(1));
        assert!((5.7..5.9).contains(&at(9)), "{}", at(9));
        // A third shallower than the depth: the share rim / R̄ = 0.875 / 2.5 of a uniform `t`.
        let shallow = shallow as f64 / n as f64;
        assert!((0.33..0.37).contains(&shallow), "{shallow}");
    }

    #[test]
    fn seed_changes_the_pattern_reproducibly() {
        let q = DVec3::new(1.0, 2.0, 3.0);
        let samples = |s| {
            (0..200)
                .map(|k| dimples(s).height_local(q + DVec3::X * k as f64 * 0.3))
                .collect::<Vec<_>>()
        };
        assert_eq!(samples(1), samples(1));
        assert_ne!(samples(1), samples(2));
    }
}
