//! The fused displacement pass of the unguarded stage: per vertex the mask weight, `f(p)` (only
//! where the weight is non-zero), the displaced position and the report's tally, in one pass
//! over vertex chunks. Separate passes cost a full-size array each (heights, weights) written
//! once and read once; the stage is memory bound, so fusing them is most of its speed.
//!
//! The arithmetic is exactly that of [`crate::stage::displaced_position`] (`m·f` in `f64`,
//! rounded once, bed clamp), so the output is bit-identical to the field-then-apply path the
//! guard uses.

use rayon::prelude::*;
use solidtex_mesh::Vec3;

use crate::HeightField;
use crate::masks::Marks;
use crate::stage::Tally;

/// Vertices per work item.
const CHUNK: usize = 1 << 13;

/// Vertices per batch of `f` evaluations ([`HeightField::heights`]).
const BATCH: usize = 256;

/// One batch's weights and the heights of its unmasked vertices, on the stack.
struct Batch {
    weights: [f32; BATCH],
    points: [Vec3; BATCH],
    heights: [f32; BATCH],
    unmasked: usize,
}

impl Batch {
    fn new() -> Self {
        Batch {
            weights: [0.0; BATCH],
            points: [Vec3::ZERO; BATCH],
            heights: [0.0; BATCH],
            unmasked: 0,
        }
    }

    /// The weights of vertices `base..base + ps.len()` and `f` at the unmasked ones (in
    /// vertex order; `f` is not evaluated where `m = 0`).
    fn evaluate(&mut self, ps: &[Vec3], base: usize, field: &dyn HeightField, marks: &Marks) {
        let mut n = 0;
        for (i, &p) in ps.iter().enumerate() {
            let w = marks.weight(base + i);
            self.weights[i] = w;
            self.points[n] = p;
            n += (w != 0.0) as usize;
        }
        self.unmasked = n;
        field.heights(&self.points[..n], &mut self.heights[..n]);
    }

    fn heights(&self) -> &[f32] {
        &self.heights[..self.unmasked]
    }
}

/// New positions, the tally of `m·f` and the number of clamped vertices.
pub(crate) struct Displaced {
    pub positions: Vec<Vec3>,
    pub tally: Tally,
    pub clamped: usize,
}

/// Moves every vertex by `m·f·n` with `m` from `marks`, `f` from `field` and `n` from `dirs`.
/// `dirs` is consumed: each direction is read once, just before its slot receives the new
/// position, so its buffer is the output (no second 24 MB array to allocate and first-touch).
pub(crate) fn displace(
    positions: &[Vec3],
    mut dirs: Vec<Vec3>,
    field: &dyn HeightField,
    marks: &Marks,
) -> Displaced {
    assert_eq!(dirs.len(), positions.len());
    let bed_z = marks.bed_z;
    let (tally, clamped) = dirs
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let mut t = Tally::EMPTY;
            let mut clamped = 0;
            let mut batch = Batch::new();
            for (b, block) in out.chunks_mut(BATCH).enumerate() {
                let base = c * CHUNK + b * BATCH;
                let ps = &positions[base..base + block.len()];
                batch.evaluate(ps, base, field, marks);
                let mut heights = batch.heights().iter();
                for (i, o) in block.iter_mut().enumerate() {
                    let p = ps[i];
                    let w = batch.weights[i];
                    if w == 0.0 {
                        // Masked: exactly unchanged, `m·f = 0` (f is not evaluated).
                        *o = p;
                        t.masked += 1;
                        t.min_d = t.min_d.min(0.0);
                        t.max_d = t.max_d.max(0.0);
                        continue;
                    }
                    let h = *heights.next().expect("one height per unmasked vertex");
                    t.blended += (w < 1.0) as usize;
                    let wd = w * h;
                    t.min_d = t.min_d.min(wd);
                    t.max_d = t.max_d.max(wd);
                    let d = w as f64 * h as f64;
                    let n = *o;
                    let q = if d == 0.0 || n == Vec3::ZERO {
                        p
                    } else {
                        let mut q = (p.as_dvec3() + n.as_dvec3() * d).as_vec3();
                        if let Some(z) = bed_z.filter(|&z| q.z < z) {
                            q.z = z;
                            clamped += 1;
                        }
                        q
                    };
                    t.displaced += (q != p) as usize;
                    *o = q;
                }
            }
            (t, clamped)
        })
        .reduce(
            || (Tally::EMPTY, 0),
            |(a, ca), (b, cb)| (a.merge(b), ca + cb),
        );
    Displaced {
        positions: dirs,
        tally,
        clamped,
    }
}

#[cfg(test)]
mod tests {
    use solidtex_mesh::{NoProgress, primitives};

    use crate::{TextureParams, apply, displacement_field, texture, texture_owned};

    /// The fused unguarded pass writes exactly the positions of the field-then-apply path (the
    /// guard's), bit for bit, with the bed clamp, a falloff blend and a hard selector.
    #[test]
    fn fused_pass_equals_field_then_apply() {
        let m = primitives::box_mesh(
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::splat(6.0),
            30,
        );
        for json in [
            r#"{"pattern": {"kind": "scales", "size": 1.0, "height": 0.5}, "guard": {"enabled": false}}"#,
            r#"{"pattern": {"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "seed": 3}, "mask": {"falloff": 1.0, "z_range": [5, 7]}, "guard": {"enabled": false}}"#,
        ] {
            let params: TextureParams = serde_json::from_str(json).unwrap();
            let (field, _) = displacement_field(&m, &params, &NoProgress).unwrap();
            let expected = apply(&m, &field);
            let (out, report) = texture(&m, &params, &NoProgress).unwrap();
            assert_eq!(out.triangles, expected.triangles);
            let (owned, owned_report) = texture_owned(m.clone(), &params, &NoProgress).unwrap();
            assert_eq!(owned_report, report);
            assert_eq!(owned.triangles, expected.triangles);
            assert!(
                owned
                    .positions
                    .iter()
                    .zip(&out.positions)
                    .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits))
            );
            for (a, b) in out.positions.iter().zip(&expected.positions) {
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    b.to_array().map(f32::to_bits)
                );
            }
            let moved = m
                .positions
                .iter()
                .zip(&expected.positions)
                .filter(|(p, q)| p != q)
                .count();
            assert_eq!(report.displaced_vertices, moved);
            assert!(report.masked_vertices > 0 && moved > 0);
        }
    }
}
