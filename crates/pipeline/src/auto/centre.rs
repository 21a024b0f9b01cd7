//! Centring an axis-bound pattern on the part (audit14 B9).
//!
//! `wood`'s rings are circles about its frame's Z axis, by default the world's: a part the CAD
//! file placed at x 110–140, y 90–120 (the shared spur gear) got rings of radius ≈ 160 mm,
//! parallel straight grooves, and the look of one part changed with where it was exported.
//! The one-command path puts the frame origin at the part's bounding-box centre in x and y
//! (z stays 0), unless the pattern sets its own `frame`. The other patterns are left in the
//! world frame: their look does not depend on an axis (marble's veins are parallel planes),
//! and their outputs stay what they were.

use serde_json::{Value, json};
use solidtex_mesh::Mesh;

/// The pattern kinds whose look depends on where their frame's axis is.
pub const AXIS_PATTERNS: [&str; 1] = ["wood"];

/// `pattern` with its frame origin at `mesh`'s bounding-box centre (x, y, 0), and that
/// origin, when it is an axis-bound kind ([`AXIS_PATTERNS`]) without a `frame` of its own; else
/// `pattern` unchanged and `None`.
pub fn centre_on_part(pattern: &Value, mesh: &Mesh) -> (Value, Option<[f64; 3]>) {
    let kind = pattern.get("kind").and_then(Value::as_str).unwrap_or("");
    let b = mesh.bounding_box();
    if !AXIS_PATTERNS.contains(&kind) || pattern.get("frame").is_some() || b.is_empty() {
        return (pattern.clone(), None);
    }
    // Rounded to a micrometre, so the printed pipeline reads `125.0`, not `125.00000762939453`.
    let mid = |lo: f32, hi: f32| ((0.5 * (f64::from(lo) + f64::from(hi))) * 1e6).round() / 1e6;
    let origin = [mid(b.min.x, b.max.x), mid(b.min.y, b.max.y), 0.0];
    let mut centred = pattern.clone();
    centred["frame"] = json!({"origin": origin});
    (centred, Some(origin))
}
