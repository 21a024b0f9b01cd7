//! Coordinates no printer can mean: a part larger than [`MAX_EXTENT_MM`], which is either in the
//! wrong units or carries a corrupt coordinate (one vertex at 1e30 from a broken exporter).
//!
//! `check` makes it a reason, `repair` refuses it and `info` warns, all with the same sentence
//! ([`ImplausibleExtent`]'s `Display`). Such a mesh also defeats the tolerances that scale with
//! the bounding box, and the bounding-box centre as origin of the volume sum: [`robust_centre`]
//! gives a point among the part's vertices instead.

use std::fmt;

use glam::Vec3;

use crate::Mesh;

/// Spacing (mm) of `f32` values at `far` mm from the origin: 2⁻²³ of the power of 2 at or below
/// it (50 km: 2¹⁵ mm, 3.9e-3 mm apart; `far·2⁻²³` said 6.0e-3, up to 2× high). 0 at 0 and for a
/// non-finite `far`. One definition for the plan's precision checks, the texture stage's scale
/// checks and the decimate stage's tolerance refusal.
pub fn f32_spacing(far: f64) -> f64 {
    if far > 0.0 && far.is_finite() {
        f64::from(f32::EPSILON) * far.log2().floor().exp2()
    } else {
        0.0
    }
}

/// Largest plausible part size in mm (100 m): the same bound as the translate stage's offsets.
/// Ten times any printer, so an unusual but real part is never refused.
pub const MAX_EXTENT_MM: f64 = 100_000.0;

/// Smallest plausible part size in mm (1 µm): no printer makes anything smaller, so the
/// coordinates are in the wrong units or corrupt (audit21 F5: a cube scaled to 2e-39 mm, every
/// coordinate subnormal, passed `check` as print-ready).
pub const MIN_EXTENT_MM: f64 = 0.001;

/// Below this size (mm) a part is plausible but most likely exported in metres: `info` says so.
pub const SMALL_EXTENT_MM: f64 = 1.0;

/// Sampled vertices for the median in [`robust_centre`].
const MEDIAN_SAMPLES: usize = 4095;

/// Fewer than this share of the vertices far from the median reads as corrupt vertices rather
/// than a part in the wrong units (whose vertices are nearly all far from any one point; the
/// cube of 8 vertices with one corrupt corner has 1 of 8).
const OUTLIER_SHARE: f64 = 0.25;

/// A mesh larger than [`MAX_EXTENT_MM`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImplausibleExtent {
    /// Largest side of the bounding box, mm.
    pub extent: f64,
    /// The vertex farthest from [`robust_centre`] (largest coordinate difference).
    pub vertex: u32,
    /// Its position.
    pub position: Vec3,
    /// Its distance from the centre along that axis, mm.
    pub distance: f64,
    /// Vertices more than half of [`MAX_EXTENT_MM`] from the centre along some axis.
    pub far_vertices: usize,
    /// The vertices triangles use.
    pub vertices: usize,
}

impl ImplausibleExtent {
    /// A few vertices far from the rest (corrupt coordinates), rather than a whole part too large.
    pub fn is_outlier(&self) -> bool {
        (self.far_vertices as f64) < OUTLIER_SHARE * self.vertices as f64
    }
}

impl fmt::Display for ImplausibleExtent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = format!("vertex {} at {}", self.vertex, fmt_coords(self.position));
        if self.is_outlier() {
            write!(
                f,
                "{at} lies {} mm from the rest of the part ({} of {} vertices that far; the \
                 part is {} mm across, limit {MAX_EXTENT_MM} mm): is a coordinate corrupt, or is \
                 it in the wrong units?",
                fmt_mm(self.distance),
                self.far_vertices,
                self.vertices,
                fmt_mm(self.extent)
            )
        } else {
            write!(
                f,
                "the part is {} mm across, larger than any printer (limit {MAX_EXTENT_MM} mm; \
                 farthest from its middle: {at}): is it in the wrong units, or is a coordinate \
                 corrupt?",
                fmt_mm(self.extent)
            )
        }
    }
}

/// `Some` when the bounding box of the finite positions that triangles use is larger than
/// [`MAX_EXTENT_MM`]. (An unused vertex is no part of the part: a 3MF vertex list may carry one,
/// repair drops it.)
pub fn implausible_extent(mesh: &Mesh) -> Option<ImplausibleExtent> {
    let all = mesh.bounding_box();
    let all_extent = f64::from(all.size().max_element());
    if all.is_empty() || !all_extent.is_finite() || all_extent <= MAX_EXTENT_MM {
        return None;
    }
    // Rare from here on: the box of the used vertices only.
    let mut used = vec![false; mesh.positions.len()];
    for &v in mesh.triangles.iter().flatten() {
        if let Some(u) = used.get_mut(v as usize) {
            *u = true;
        }
    }
    let is_used = |v: usize| used[v] && mesh.positions[v].is_finite();
    let (lo, hi) = (0..mesh.positions.len())
        .filter(|&v| is_used(v))
        .map(|v| mesh.positions[v])
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p), hi.max(p))
        });
    let extent = f64::from((hi - lo).max_element());
    if !extent.is_finite() || extent <= MAX_EXTENT_MM {
        return None;
    }
    let c = robust_centre(mesh).as_dvec3();
    let (mut vertex, mut distance, mut far_vertices, mut vertices) = (0u32, -1.0f64, 0usize, 0);
    for (v, p) in mesh.positions.iter().enumerate() {
        if !is_used(v) {
            continue;
        }
        vertices += 1;
        let d = (p.as_dvec3() - c).abs().max_element();
        far_vertices += usize::from(d > 0.5 * MAX_EXTENT_MM);
        if d > distance {
            (vertex, distance) = (v as u32, d);
        }
    }
    Some(ImplausibleExtent {
        extent,
        vertex,
        position: mesh.positions[vertex as usize],
        distance,
        far_vertices,
        vertices,
    })
}

/// A mesh smaller than [`MIN_EXTENT_MM`] across.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TinyExtent {
    /// Largest side of the bounding box, mm.
    pub extent: f64,
}

impl fmt::Display for TinyExtent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the part is only {:.3e} mm across, smaller than any printer can make (limit \
             {MIN_EXTENT_MM} mm): is it in the wrong units, or are its coordinates corrupt?",
            self.extent
        )
    }
}

/// The largest side of the bounding box of `mesh`'s finite positions (`None` without any).
fn largest_side(mesh: &Mesh) -> Option<f64> {
    let bb = mesh.bounding_box();
    let extent = f64::from(bb.size().max_element());
    (!bb.is_empty() && extent.is_finite()).then_some(extent)
}

/// `Some` when the part is smaller than [`MIN_EXTENT_MM`] across (`check` makes it a reason,
/// as it does [`implausible_extent`]).
pub fn tiny_extent(mesh: &Mesh) -> Option<TinyExtent> {
    let extent = largest_side(mesh)?;
    (extent < MIN_EXTENT_MM && !mesh.triangles.is_empty()).then_some(TinyExtent { extent })
}

/// A warning for a part between [`MIN_EXTENT_MM`] and [`SMALL_EXTENT_MM`] across: printable
/// at most as a speck, far more likely a part exported in metres.
pub fn small_extent_warning(mesh: &Mesh) -> Option<String> {
    let extent = largest_side(mesh)?;
    ((MIN_EXTENT_MM..SMALL_EXTENT_MM).contains(&extent) && !mesh.triangles.is_empty()).then(|| {
        format!(
            "the part is only {} mm across: if it was exported in metres, a `scale` stage with \
             \"factor\": 1000 makes it millimetres",
            fmt_mm(extent)
        )
    })
}

/// The per-axis median of (at most 4095 evenly spaced) finite vertex positions: a point in the
/// middle of the part that a few corrupt vertices cannot move, unlike the bounding-box centre.
/// The same on every run; `Vec3::ZERO` without finite positions.
pub fn robust_centre(mesh: &Mesh) -> Vec3 {
    let step = mesh.positions.len().div_ceil(MEDIAN_SAMPLES).max(1);
    let sample: Vec<Vec3> = mesh
        .positions
        .iter()
        .step_by(step)
        .filter(|p| p.is_finite())
        .copied()
        .collect();
    if sample.is_empty() {
        return Vec3::ZERO;
    }
    let median = |axis: usize| {
        let mut xs: Vec<f32> = sample.iter().map(|p| p[axis]).collect();
        let mid = xs.len() / 2;
        *xs.select_nth_unstable_by(mid, f32::total_cmp).1
    };
    Vec3::new(median(0), median(1), median(2))
}

/// Millimetres for messages: plain up to 1e6, scientific beyond (a 1e30 coordinate has 31 digits).
pub fn fmt_mm(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// `(x, y, z)` with [`fmt_mm`].
pub fn fmt_coords(p: Vec3) -> String {
    format!(
        "({}, {}, {})",
        fmt_mm(p.x.into()),
        fmt_mm(p.y.into()),
        fmt_mm(p.z.into())
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::box_mesh;

    #[test]
    fn a_normal_part_is_plausible() {
        let m = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
        assert_eq!(implausible_extent(&m), None);
        // Far from the origin but small: plausible (the extent counts, not the position).
        let mut far = m.clone();
        far.transform_positions(|p| p + Vec3::splat(5e6));
        assert_eq!(implausible_extent(&far), None);
    }

    /// audit21 F5: the cube at 20 nm and at 2e-39 mm (subnormal coordinates) is no part; at
    /// 0.02 mm (a metres export) it is warned about; at 20 mm neither.
    #[test]
    fn a_part_below_a_micrometre_is_implausible_a_small_one_warned() {
        let m = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
        assert_eq!(tiny_extent(&m), None);
        assert_eq!(small_extent_warning(&m), None);
        for factor in [1e-6f32, 1e-40] {
            let mut tiny = m.clone();
            tiny.transform_positions(|p| p * factor);
            let e = tiny_extent(&tiny).expect("tiny");
            assert!(e.to_string().contains("smaller than any printer"), "{e}");
        }
        let mut metres = m.clone();
        metres.transform_positions(|p| p * 0.001);
        assert_eq!(tiny_extent(&metres), None);
        let w = small_extent_warning(&metres).expect("a warning");
        assert!(w.starts_with("the part is only 0.0200 mm across"), "{w}");
    }

    #[test]
    fn one_corrupt_vertex_is_named() {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 8);
        let v = m.positions.len() as u32 - 1;
        m.positions[v as usize] = Vec3::splat(1e30);
        let e = implausible_extent(&m).unwrap();
        assert_eq!((e.vertex, e.far_vertices), (v, 1));
        assert!(e.is_outlier());
        assert!(robust_centre(&m).max_element() <= 20.0);
        let text = e.to_string();
        assert!(
            text.starts_with(&format!(
                "vertex {v} at (1.000e30, 1.000e30, 1.000e30) lies 1.000e30 mm from the rest"
            )),
            "{text}"
        );
        assert!(text.contains("is a coordinate corrupt"), "{text}");
    }

    #[test]
    fn a_part_in_the_wrong_units_is_called_too_large() {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
        m.transform_positions(|p| p * 1e28);
        let e = implausible_extent(&m).unwrap();
        assert!(!e.is_outlier());
        assert!(
            e.to_string()
                .starts_with("the part is 2.000e29 mm across, larger than any printer"),
            "{e}"
        );
    }
}
