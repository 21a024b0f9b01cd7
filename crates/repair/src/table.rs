//! The private half-edge table the repair passes edit in place.
//!
//! Half-edge `h = 3·t + k` runs from corner `k` of triangle `t` to corner `k + 1`; its twin is
//! the half-edge of the other triangle on the same undirected edge, or [`NONE`] on a boundary.
//! Twins are paired by undirected edge regardless of direction, so the table can be built
//! before orientation is made consistent (the orientation pass reads the directions); the fan
//! walks and the local edits (flip, collapse) assume consistent orientation.

use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// "No half-edge / no vertex".
pub(crate) const NONE: u32 = u32::MAX;

/// Guard against walking forever round a corrupted fan (no real vertex has this many triangles).
const MAX_FAN: usize = 1 << 16;

/// An edge used by more than two triangles.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NonManifoldEdge {
    pub a: u32,
    pub b: u32,
    pub faces: usize,
}

/// Triangles with twin links and one outgoing half-edge per vertex.
#[derive(Debug, Clone)]
pub(crate) struct Table {
    pub tris: Vec<[u32; 3]>,
    pub twin: Vec<u32>,
    pub alive: Vec<bool>,
    /// One outgoing half-edge per vertex (any live one), or [`NONE`] when unreferenced.
    pub vhe: Vec<u32>,
}

#[inline]
pub(crate) fn next(h: u32) -> u32 {
    if h % 3 == 2 { h - 2 } else { h + 1 }
}

#[inline]
pub(crate) fn prev(h: u32) -> u32 {
    if h.is_multiple_of(3) { h + 2 } else { h - 1 }
}

impl Table {
    /// Pairs the half-edges of `tris` (which must not repeat a vertex) by undirected edge.
    pub fn build(tris: Vec<[u32; 3]>, vertex_count: usize) -> Result<Table, NonManifoldEdge> {
        // One sort of (edge key, half-edge) groups the half-edges of every undirected edge.
        let mut keys: Vec<(u64, u32)> = tris
            .par_iter()
            .enumerate()
            .flat_map_iter(|(t, tri)| {
                (0..3).map(move |k| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
                    (key, (3 * t + k) as u32)
                })
            })
            .collect();
        keys.par_sort_unstable();
        let mut twin = vec![NONE; keys.len()];
        let mut i = 0;
        while i < keys.len() {
            let mut j = i + 1;
            while j < keys.len() && keys[j].0 == keys[i].0 {
                j += 1;
            }
            match j - i {
                1 => {}
                2 => {
                    twin[keys[i].1 as usize] = keys[i + 1].1;
                    twin[keys[i + 1].1 as usize] = keys[i].1;
                }
                faces => {
                    let key = keys[i].0;
                    return Err(NonManifoldEdge {
                        a: (key >> 32) as u32,
                        b: key as u32,
                        faces,
                    });
                }
            }
            i = j;
        }
        let mut vhe = vec![NONE; vertex_count];
        for (t, tri) in tris.iter().enumerate() {
            for k in 0..3 {
                vhe[tri[k] as usize] = (3 * t + k) as u32;
            }
        }
        let alive = vec![true; tris.len()];
        Ok(Table {
            tris,
            twin,
            alive,
            vhe,
        })
    }

    /// Adds triangles (e.g. hole patches) and pairs their half-edges with each other and with
    /// the existing boundary half-edges, without rebuilding the rest. `vertex_count` covers any
    /// new vertices.
    pub fn append(&mut self, new: &[[u32; 3]], vertex_count: usize) -> Result<(), NonManifoldEdge> {
        let key = |a: u32, b: u32| ((a.min(b) as u64) << 32) | a.max(b) as u64;
        let mut open: FxHashMap<u64, (u32, usize)> = FxHashMap::default();
        for h in 0..self.twin.len() as u32 {
            if self.twin[h as usize] == NONE && self.alive[(h / 3) as usize] {
                open.insert(key(self.origin(h), self.dest(h)), (h, 1));
            }
        }
        let first = self.tris.len() as u32;
        self.tris.extend_from_slice(new);
        self.twin.resize(self.tris.len() * 3, NONE);
        self.alive.resize(self.tris.len(), true);
        self.vhe.resize(vertex_count, NONE);
        for t in first..self.tris.len() as u32 {
            for k in 0..3u32 {
                let h = 3 * t + k;
                let (a, b) = (self.origin(h), self.dest(h));
                match open.get_mut(&key(a, b)) {
                    None => {
                        open.insert(key(a, b), (h, 1));
                    }
                    Some((g, n)) => {
                        *n += 1;
                        if *n > 2 || self.twin[*g as usize] != NONE {
                            return Err(NonManifoldEdge { a, b, faces: 3 });
                        }
                        let g = *g;
                        self.link(h, g);
                    }
                }
            }
            self.touch(t);
        }
        Ok(())
    }

    /// Flips the edge of interior half-edge `h` (`a→b` in `(a, b, c)`, twin `b→a` in
    /// `(b, a, d)`) into `c–d`, giving `(c, a, d)` and `(c, d, b)` in the same two slots. The
    /// caller has checked that the twin exists, `c != d` and `c–d` is not an edge yet.
    pub fn flip_edge(&mut self, h: u32) -> (u32, u32) {
        let g = self.twin(h);
        let (t, t2) = (h / 3, g / 3);
        let (a, b, c, d) = (
            self.origin(h),
            self.dest(h),
            self.origin(prev(h)),
            self.origin(prev(g)),
        );
        let (x, y) = (self.twin(next(h)), self.twin(prev(h))); // across b–c, c–a
        let (z, w) = (self.twin(next(g)), self.twin(prev(g))); // across a–d, d–b
        self.tris[t as usize] = [c, a, d];
        self.tris[t2 as usize] = [c, d, b];
        self.link(3 * t, y);
        self.link(3 * t + 1, z);
        self.link(3 * t + 2, 3 * t2);
        self.link(3 * t2 + 1, w);
        self.link(3 * t2 + 2, x);
        self.touch(t);
        self.touch(t2);
        (t, t2)
    }

    /// Origin vertex of half-edge `h`.
    #[inline]
    pub fn origin(&self, h: u32) -> u32 {
        self.tris[(h / 3) as usize][(h % 3) as usize]
    }

    /// Destination vertex of half-edge `h`.
    #[inline]
    pub fn dest(&self, h: u32) -> u32 {
        self.origin(next(h))
    }

    #[inline]
    pub fn twin(&self, h: u32) -> u32 {
        self.twin[h as usize]
    }

    /// Links `a` and `b` as twins (either may be [`NONE`]).
    #[inline]
    pub fn link(&mut self, a: u32, b: u32) {
        if a != NONE {
            self.twin[a as usize] = b;
        }
        if b != NONE {
            self.twin[b as usize] = a;
        }
    }

    /// The outgoing half-edges of `v` in fan order, and whether `v` is on a boundary.
    /// Assumes consistent orientation around `v`.
    pub fn fan(&self, v: u32, out: &mut Vec<u32>) -> bool {
        match self.vhe[v as usize] {
            NONE => {
                out.clear();
                false
            }
            h0 => self.fan_from(h0, out),
        }
    }

    /// The fan containing outgoing half-edge `h0` (see [`Table::fan`]).
    pub fn fan_from(&self, h0: u32, out: &mut Vec<u32>) -> bool {
        out.clear();
        // One way round: twin(prev(h)) leaves the vertex again in the next triangle.
        let mut h = h0;
        loop {
            out.push(h);
            let g = self.twin(prev(h));
            if g == NONE {
                break;
            }
            if g == h0 || out.len() > MAX_FAN {
                return false;
            }
            h = g;
        }
        // Hit a boundary: walk the other way from h0 as well.
        let mut h = h0;
        loop {
            let g = self.twin(h);
            if g == NONE {
                return true;
            }
            h = next(g);
            if h == h0 || out.len() > MAX_FAN {
                return true;
            }
            out.push(h);
        }
    }

    /// The neighbour vertices of `v` (appended to `out`, unsorted, without duplicates for a
    /// manifold vertex) and whether `v` is on a boundary.
    pub fn ring(&self, v: u32, fan: &mut Vec<u32>, out: &mut Vec<u32>) -> bool {
        let boundary = self.fan(v, fan);
        out.clear();
        for &h in fan.iter() {
            out.push(self.dest(h));
            out.push(self.origin(prev(h)));
        }
        out.sort_unstable();
        out.dedup();
        boundary
    }

    /// Resets the outgoing half-edge of every corner of live triangle `t`.
    pub fn touch(&mut self, t: u32) {
        for k in 0..3 {
            self.vhe[self.tris[t as usize][k] as usize] = 3 * t + k as u32;
        }
    }

    /// The live triangles.
    pub fn live_triangles(&self) -> Vec<[u32; 3]> {
        self.tris
            .iter()
            .zip(&self.alive)
            .filter(|(_, a)| **a)
            .map(|(t, _)| *t)
            .collect()
    }

    /// Open (boundary) edges of the live triangles that end at `v`. A scan of every half-edge:
    /// for error messages.
    pub fn open_edges_at(&self, v: u32) -> usize {
        (0..self.twin.len() as u32)
            .filter(|&h| self.alive[(h / 3) as usize] && self.twin(h) == NONE)
            .filter(|&h| self.origin(h) == v || self.dest(h) == v)
            .count()
    }

    /// The first vertex that has more than one fan of triangles (a "bowtie"), with its number
    /// of fans. Needs consistent orientation (run after the
    /// winding pass): then a vertex is manifold exactly when one fan walk visits all its corners.
    pub fn non_manifold_vertex(&self) -> Option<(u32, usize)> {
        let mut corners = vec![0u32; self.vhe.len()];
        for (t, tri) in self.tris.iter().enumerate() {
            if self.alive[t] {
                for &v in tri {
                    corners[v as usize] += 1;
                }
            }
        }
        let bad = (0..self.vhe.len() as u32)
            .into_par_iter()
            .map_init(Vec::new, |fan, v| {
                if corners[v as usize] == 0 {
                    return None;
                }
                self.fan(v, fan);
                (fan.len() < corners[v as usize] as usize).then_some(v)
            })
            .find_first(|x| x.is_some())
            .flatten()?;
        // Count the fans for the message: walk from every corner not yet visited.
        let mut seen: Vec<u32> = Vec::new(); // few corners: a linear search is fine
        let mut fan = Vec::new();
        let mut fans = 0;
        for (t, tri) in self.tris.iter().enumerate() {
            if let Some(k) = tri.iter().position(|&x| x == bad).filter(|_| self.alive[t]) {
                let h = (3 * t + k) as u32;
                if seen.contains(&h) {
                    continue;
                }
                self.fan_from(h, &mut fan);
                seen.extend_from_slice(&fan);
                fans += 1;
            }
        }
        Some((bad, fans))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    #[test]
    fn closed_box_has_no_boundary_and_full_fans() {
        let m = primitives::box_mesh(glam::Vec3::ZERO, glam::Vec3::ONE, 2);
        let t = Table::build(m.triangles.clone(), m.positions.len()).unwrap();
        assert!(t.twin.iter().all(|&g| g != NONE));
        let (mut fan, mut ring) = (Vec::new(), Vec::new());
        for v in 0..m.positions.len() as u32 {
            let boundary = t.ring(v, &mut fan, &mut ring);
            assert!(!boundary);
            // Brute force: count triangles using v.
            let uses = m.triangles.iter().filter(|tr| tr.contains(&v)).count();
            assert_eq!(fan.len(), uses);
            assert_eq!(
                ring.len(),
                uses,
                "closed manifold: as many neighbours as triangles"
            );
        }
        assert!(t.non_manifold_vertex().is_none());
    }

    #[test]
    fn four_faces_on_an_edge_are_refused() {
        let tris = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]];
        let e = Table::build(tris, 6).unwrap_err();
        assert_eq!((e.a, e.b, e.faces), (0, 1, 4));
    }
}
