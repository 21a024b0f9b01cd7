//! Spatial renumbering of the corner table: vertices in Morton (Z-order) of their position,
//! faces in the order of their first vertex. Refinement appends elements in creation order,
//! scattering neighbours across memory; after renumbering, a vertex's one-ring is mostly in
//! nearby cache lines, which is what the relaxation and the sweeps are bound by.

use glam::DVec3;

use crate::surface::{Kind, NONE};
use crate::table::Table;

/// Spreads the low 21 bits of `x` to every third bit.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    (x | x << 2) & 0x1249249249249249
}

impl Table {
    /// Renumbers live vertices and faces spatially and drops the free lists.
    pub fn reorder(&mut self) {
        let nv = self.pos.len();
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for v in 0..nv {
            if self.kind[v] != Kind::Dead {
                lo = lo.min(self.pos[v]);
                hi = hi.max(self.pos[v]);
            }
        }
        let scale = DVec3::splat(2_097_151.0) / (hi - lo).max(DVec3::splat(1e-30));
        let mut keys: Vec<(u64, u32)> = (0..nv as u32)
            .filter(|&v| self.kind[v as usize] != Kind::Dead)
            .map(|v| {
                let q = ((self.pos[v as usize] - lo) * scale).as_u64vec3();
                (spread(q.x) | spread(q.y) << 1 | spread(q.z) << 2, v)
            })
            .collect();
        keys.sort_unstable();
        let mut vmap = vec![NONE; nv];
        for (i, &(_, v)) in keys.iter().enumerate() {
            vmap[v as usize] = i as u32;
        }
        let mut faces: Vec<(u32, u32)> = (0..self.face_count())
            .filter(|&f| self.face_alive(f))
            .map(|f| (vmap[self.vert[3 * f as usize] as usize], f))
            .collect();
        faces.sort_unstable();
        let mut fmap = vec![NONE; self.face_count() as usize];
        for (i, &(_, f)) in faces.iter().enumerate() {
            fmap[f as usize] = i as u32;
        }
        let hmap = |h: u32| {
            if h == NONE {
                NONE
            } else {
                3 * fmap[(h / 3) as usize] + h % 3
            }
        };
        let nf = faces.len();
        let (mut vert, mut opp, mut eline, mut fpatch) = (
            vec![0; 3 * nf],
            vec![0; 3 * nf],
            vec![0; 3 * nf],
            vec![0; nf],
        );
        for (i, &(_, f)) in faces.iter().enumerate() {
            fpatch[i] = self.fpatch[f as usize];
            for k in 0..3 {
                let (old, new) = ((3 * f + k) as usize, 3 * i + k as usize);
                vert[new] = vmap[self.vert[old] as usize];
                opp[new] = hmap(self.opp[old]);
                eline[new] = self.eline[old];
            }
        }
        (self.vert, self.opp, self.eline, self.fpatch) = (vert, opp, eline, fpatch);
        let order: Vec<usize> = keys.iter().map(|&(_, v)| v as usize).collect();
        self.vout = order.iter().map(|&v| hmap(self.vout[v])).collect();
        permute_vec(&mut self.pos, &order);
        permute_vec(&mut self.kind, &order);
        permute_vec(&mut self.onb, &order);
        permute_vec(&mut self.tag, &order);
        permute_vec(&mut self.home, &order);
        permute_vec(&mut self.val, &order);
        permute_vec(&mut self.target, &order);
        self.mark = vec![0; order.len()];
        self.stamp = 0;
        self.free_faces.clear();
        self.free_verts.clear();
    }
}

fn permute_vec<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
    *v = order.iter().map(|&i| v[i]).collect();
}
