//! Preview parameters: the Rust API and the JSON form of a `preview` pipeline stage.

use std::fmt;
use std::str::FromStr;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range, parse_name};

/// Upper bound on `width × height × supersampling²` (memory: 8 bytes per sample per thread).
pub const MAX_SAMPLES: u64 = 1 << 26;

/// How a preview is rendered. Every field is optional in JSON; the defaults are documented per
/// field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PreviewParams {
    /// Direction the mesh is looked at from (Z is up, as on a print bed). Default `iso`.
    pub view: View,
    /// Image width in pixels, 16 to 8192. Default 1200.
    pub width: u32,
    /// Image height in pixels, 16 to 8192. Default 900.
    pub height: u32,
    /// What the surface colour shows. Default `shaded`.
    pub color: ColorMode,
    /// Surface colour of `shaded` mode, sRGB. Default `[190, 200, 215]` (light blue-grey).
    pub base_color: [u8; 3],
    /// Background colour, sRGB. Default `[255, 255, 255]` (white).
    pub background: [u8; 3],
    /// Free border around the mesh as a fraction of the smaller image side, 0 to 0.45.
    /// Default 0.04.
    pub margin: f32,
    /// Samples per pixel along each axis (anti-aliasing), 1 to 4: the cost grows with its
    /// square, and `width × height × supersampling²` is at most [`MAX_SAMPLES`]. Default 2.
    pub supersampling: u32,
    /// Scalar value range mapped onto the colour scale of `displacement` (mm) and `curvature`
    /// (1/mm) modes, as `[low, high]`. Default: automatic (displacement: the scalars' minimum and
    /// maximum; curvature: symmetric around 0 at the 95th percentile of the magnitudes).
    pub color_range: Option<[f32; 2]>,
    /// What to do with triangles seen from behind (holes in the mesh, inverted triangles).
    /// Default `tint`.
    pub back_faces: BackFaces,
}

impl Default for PreviewParams {
    fn default() -> Self {
        PreviewParams {
            view: View::Iso,
            width: 1200,
            height: 900,
            color: ColorMode::Shaded,
            base_color: [190, 200, 215],
            background: [255, 255, 255],
            margin: 0.04,
            supersampling: 2,
            color_range: None,
            back_faces: BackFaces::Tint,
        }
    }
}

impl Validate for PreviewParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_range("width", self.width as f64, 16.0, 8192.0, "pixels")?;
        check_range("height", self.height as f64, 16.0, 8192.0, "pixels")?;
        check_range("margin", self.margin as f64, 0.0, 0.45, "")?;
        check_range("supersampling", self.supersampling as f64, 1.0, 4.0, "")?;
        // Each rendering thread keeps 8 bytes per sample: 2^26 samples is 0.5 GB per thread.
        let samples = self.width as u64 * self.height as u64 * (self.supersampling as u64).pow(2);
        if samples > MAX_SAMPLES {
            return Err(InvalidParam::new(
                "supersampling",
                format!(
                    "width × height × supersampling² must be at most {MAX_SAMPLES} samples, got {samples}; lower the supersampling or the size"
                ),
            ));
        }
        if let Some([lo, hi]) = self.color_range
            && !(lo.is_finite() && hi.is_finite() && lo < hi)
        {
            return Err(InvalidParam::new(
                "color_range",
                format!("must be two finite numbers [low, high] with low < high, got [{lo}, {hi}]"),
            ));
        }
        Ok(())
    }
}

/// Viewing direction of the orthographic camera. Z is up; `front` looks along +Y (from the −Y
/// side), like a slicer's front view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// From the front-right-top corner (direction (1, −1, 1) towards the camera), Z up.
    #[default]
    Iso,
    /// From −Y: X to the right, Z up.
    Front,
    /// From +Y: −X to the right, Z up.
    Back,
    /// From −X: −Y to the right, Z up.
    Left,
    /// From +X: Y to the right, Z up.
    Right,
    /// From +Z: X to the right, Y up.
    Top,
    /// From −Z: X to the right, −Y up.
    Bottom,
}

impl View {
    /// Every view, in the order of their names in [`View::NAMES`].
    pub const ALL: [View; 7] = [
        View::Iso,
        View::Front,
        View::Back,
        View::Left,
        View::Right,
        View::Top,
        View::Bottom,
    ];
    /// The JSON / command-line names of [`View::ALL`].
    pub const NAMES: [&'static str; 7] = ["iso", "front", "back", "left", "right", "top", "bottom"];

    /// The view's JSON / command-line name.
    pub fn name(self) -> &'static str {
        Self::NAMES[Self::ALL.iter().position(|&v| v == self).unwrap_or(0)]
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for View {
    type Err = InvalidParam;

    /// Parses a view name (`iso`, `front`, …), as given to `--view`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_name(s, &Self::NAMES, &Self::ALL, "view")
    }
}

/// What the surface colour shows. Lighting (two directional lights and ambient) is applied in
/// every mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ColorMode {
    /// Uniform `base_color`.
    #[default]
    Shaded,
    /// The per-vertex scalars passed to [`render`](crate::render) (e.g. the texture's
    /// displacement in mm) on a sequential colour scale (dark blue → green → yellow).
    Displacement,
    /// Estimated mean curvature (1/mm, positive where convex) on a diverging scale
    /// (blue concave, white flat, red convex).
    Curvature,
}

/// Treatment of triangles whose back is seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum BackFaces {
    /// Drawn in a red tint, so holes and inverted triangles stand out.
    #[default]
    Tint,
    /// Not drawn (faster; a hole shows what lies behind it).
    Cull,
}

/// Parses an image size written `WIDTHxHEIGHT` (e.g. `1200x900`), as given to `--size`.
pub fn parse_size(s: &str) -> Result<(u32, u32), InvalidParam> {
    let bad = || {
        InvalidParam::new(
            "size",
            format!("expected WIDTHxHEIGHT in pixels (e.g. 1200x900), got `{s}`"),
        )
    };
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    check_range("size", w as f64, 16.0, 8192.0, "pixels")?;
    check_range("size", h as f64, 16.0, 8192.0, "pixels")?;
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_unknown_fields_are_rejected() {
        let p: PreviewParams = serde_json::from_str("{}").unwrap();
        assert_eq!(p, PreviewParams::default());
        assert!(p.validate().is_ok());
        let p: PreviewParams =
            serde_json::from_str(r#"{"view": "top", "color": "curvature", "width": 640}"#).unwrap();
        assert_eq!(
            (p.view, p.color, p.width, p.height),
            (View::Top, ColorMode::Curvature, 640, 900)
        );
        assert!(serde_json::from_str::<PreviewParams>(r#"{"colour": "shaded"}"#).is_err());
        let json = serde_json::to_string(&PreviewParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<PreviewParams>(&json).unwrap(),
            PreviewParams::default()
        );
    }

    #[test]
    fn validation_names_the_field() {
        let p = PreviewParams {
            supersampling: 5,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "supersampling");
        let p = PreviewParams {
            color_range: Some([1.0, 1.0]),
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "color_range");
        let p = PreviewParams {
            width: 8,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "width");
    }

    #[test]
    fn views_and_sizes_parse() {
        for (v, n) in View::ALL.iter().zip(View::NAMES) {
            assert_eq!(n.parse::<View>().unwrap(), *v);
            assert_eq!(v.to_string(), n);
            assert_eq!(serde_json::to_string(v).unwrap(), format!("\"{n}\""));
        }
        assert!("diagonal".parse::<View>().is_err());
        assert_eq!(parse_size("1200x900").unwrap(), (1200, 900));
        assert_eq!(parse_size(" 640X480 ").unwrap(), (640, 480));
        assert!(parse_size("1200").is_err());
        assert!(parse_size("10x900").is_err());
    }
}
