//! Random mixtures of defects on a sphere: the result is always print-ready by brute force, or a
//! refusal of the one kind that random hole punching can legitimately create (two holes
//! touching at a vertex).

mod common;

use common::*;
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_repair::{RepairError, RepairParams, repair};

/// A small deterministic generator (64-bit LCG, high bits).
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n
    }
}

#[test]
fn random_defects_are_repaired_or_refused_for_a_stated_reason() {
    let clean = primitives::uv_sphere(Vec3::ZERO, 10.0, 24, 12);
    let v_clean = clean.signed_volume();
    let params = RepairParams {
        max_hole_diameter: 8.0,
        ..RepairParams::default()
    };
    let (mut repaired, mut refused) = (0, 0);
    for seed in 0..200u64 {
        let mut rng = Lcg(seed);
        let mut m = clean.clone();
        for _ in 0..1 + rng.below(4) {
            let t = rng.below(m.triangles.len());
            m.triangles[t].swap(1, 2);
        }
        for _ in 0..rng.below(3) {
            let t = m.triangles[rng.below(m.triangles.len())];
            m.triangles.push(t);
        }
        for _ in 0..rng.below(3) {
            // A cap on a random edge.
            let t = rng.below(m.triangles.len());
            let [a, b, c] = m.triangles[t];
            if m.triangles.iter().filter(|x| **x == [a, b, c]).count() > 1 {
                continue; // keep duplicates simple
            }
            let mid = m.positions.len() as u32;
            let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
            m.positions.push((pa + pb) * 0.5);
            m.triangles[t] = [a, mid, c];
            m.triangles.extend([[mid, b, c], [mid, a, b]]);
        }
        for _ in 0..rng.below(3) {
            let t = rng.below(m.triangles.len());
            m.triangles.swap_remove(t);
        }
        match repair(&m, &params, &NoProgress) {
            Ok((out, r)) => {
                repaired += 1;
                assert_eq!(
                    accounted_triangles(&r),
                    out.triangle_count() as i64,
                    "seed {seed}: {r:?}"
                );
                assert!(closed_and_consistent(&out), "seed {seed}");
                assert_eq!(degenerate_count(&out), 0, "seed {seed}");
                assert_eq!(duplicate_count(&out), 0, "seed {seed}");
                let v = out.signed_volume();
                assert!(
                    v > 0.99 * v_clean && v < 1.001 * v_clean,
                    "seed {seed}: {v}"
                );
            }
            Err(RepairError::NonManifoldVertex { .. }) => refused += 1,
            Err(e) => panic!("seed {seed}: {e}"),
        }
    }
    assert!(repaired >= 190, "repaired {repaired}, refused {refused}");
}
