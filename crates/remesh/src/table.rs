//! The working mesh: a corner table (implicit half-edges) in flat arrays with `u32` ids.
//!
//! Half-edge `h = 3·f + k` of face `f` runs from `vert[h]` to `vert[next(h)]`; `opp[h]` is its
//! twin or [`NONE`] on a boundary. `vout[v]` is one half-edge leaving `v`; for a boundary vertex
//! it is the boundary half-edge leaving it, so that rotating with `opp(prev(h))` sweeps the whole
//! fan. Deleted faces and vertices go on free lists and are reused; nothing is allocated per
//! element and nothing is hashed.

use glam::DVec3;
use solidtex_mesh::Mesh;

use crate::surface::{Kind, NONE, Surface};

#[inline]
pub(crate) fn next(h: u32) -> u32 {
    if h % 3 == 2 { h - 2 } else { h + 1 }
}

#[inline]
pub(crate) fn prev(h: u32) -> u32 {
    if h.is_multiple_of(3) { h + 2 } else { h - 1 }
}

#[derive(Debug, Clone)]
pub(crate) struct Table {
    pub vert: Vec<u32>,
    pub opp: Vec<u32>,
    /// Feature line of each half-edge's edge, or [`NONE`].
    pub eline: Vec<u32>,
    /// Patch of each face, [`NONE`] for a deleted face.
    pub fpatch: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vout: Vec<u32>,
    pub kind: Vec<Kind>,
    pub onb: Vec<bool>,
    /// Line id for line vertices.
    pub tag: Vec<u32>,
    /// Projection hint: input triangle (smooth), segment of the line (line), input vertex (corner).
    pub home: Vec<u32>,
    pub val: Vec<u16>,
    pub target: Vec<u8>,
    pub free_faces: Vec<u32>,
    pub free_verts: Vec<u32>,
    /// Scratch marks for link-condition tests.
    pub mark: Vec<u32>,
    pub stamp: u32,
    /// Largest distance (mm) between the old and the new diagonal of a flipped quad (a flip
    /// across a crease below the feature angle cuts through the solid by that much); infinite
    /// except while the driver's pre-refinement flips run.
    pub flip_tol: f64,
}

impl Table {
    /// The table of the (cleaned) input surface, with its features.
    pub fn from_surface(s: &Surface) -> Table {
        let nv = s.pos.len();
        let nf = s.tris.len();
        let mut t = Table {
            vert: s.tris.iter().flatten().copied().collect(),
            opp: s.opp.clone(),
            eline: s.edge_line.clone(),
            fpatch: s.tri_patch.clone(),
            pos: s.pos.clone(),
            vout: vec![NONE; nv],
            kind: s.vkind.clone(),
            onb: vec![false; nv],
            tag: vec![NONE; nv],
            home: vec![NONE; nv],
            val: vec![0; nv],
            target: vec![6; nv],
            free_faces: Vec::new(),
            free_verts: Vec::new(),
            mark: vec![0; nv],
            stamp: 0,
            flip_tol: f64::INFINITY,
        };
        for h in 0..3 * nf as u32 {
            let v = t.vert[h as usize] as usize;
            if t.vout[v] == NONE || t.opp[h as usize] == NONE {
                t.vout[v] = h;
            }
            if t.opp[h as usize] == NONE {
                t.onb[v] = true;
                t.onb[t.vert[next(h) as usize] as usize] = true;
            }
        }
        for v in 0..nv as u32 {
            let vi = v as usize;
            match t.kind[vi] {
                Kind::Smooth => t.home[vi] = s.tris_around(v)[0],
                Kind::Line => {
                    let (l, i) = s.vline[vi];
                    t.tag[vi] = l;
                    t.home[vi] = i.min(s.lines[l as usize].segments() - 1);
                }
                Kind::Corner => t.home[vi] = v,
                Kind::Dead => {
                    t.free_verts.push(v);
                    continue;
                }
            }
            let mut n = 0u16;
            t.for_each_neighbor(v, |_, _| n += 1);
            t.val[vi] = n;
            if t.onb[vi] {
                t.target[vi] = 4;
            }
            if t.kind[vi] == Kind::Corner {
                t.target[vi] = t.corner_target(v);
            }
        }
        t
    }

    /// Ideal valence of a fixed corner: one triangle per 60° of its angle sum.
    fn corner_target(&self, v: u32) -> u8 {
        let mut sum = 0.0;
        self.for_each_out(v, |h| {
            let p = self.pos[v as usize];
            let a = self.pos[self.vert[next(h) as usize] as usize] - p;
            let b = self.pos[self.vert[prev(h) as usize] as usize] - p;
            sum += a.angle_between(b);
        });
        let tris = (sum / std::f64::consts::FRAC_PI_3).round().max(1.0);
        (tris as u8).saturating_add(self.onb[v as usize] as u8)
    }

    #[inline]
    pub fn to(&self, h: u32) -> u32 {
        self.vert[next(h) as usize]
    }

    #[inline]
    pub fn p(&self, v: u32) -> DVec3 {
        self.pos[v as usize]
    }

    #[inline]
    pub fn len2(&self, h: u32) -> f64 {
        (self.p(self.to(h)) - self.p(self.vert[h as usize])).length_squared()
    }

    pub fn face_alive(&self, f: u32) -> bool {
        self.fpatch[f as usize] != NONE
    }

    pub fn face_count(&self) -> u32 {
        self.fpatch.len() as u32
    }

    /// Calls `f` with every half-edge leaving `v`, counter-clockwise.
    #[inline]
    pub fn for_each_out(&self, v: u32, mut f: impl FnMut(u32)) {
        let start = self.vout[v as usize];
        let mut h = start;
        loop {
            f(h);
            let o = self.opp[prev(h) as usize];
            if o == NONE || o == start {
                return;
            }
            h = o;
        }
    }

    /// Calls `f(neighbour, half-edge v→neighbour or NONE)` for every neighbour of `v`; the last
    /// neighbour of a boundary vertex is reached by an incoming boundary half-edge only.
    #[inline]
    pub fn for_each_neighbor(&self, v: u32, mut f: impl FnMut(u32, u32)) {
        let start = self.vout[v as usize];
        let mut h = start;
        loop {
            f(self.to(h), h);
            let p = prev(h);
            let o = self.opp[p as usize];
            if o == NONE {
                f(self.vert[p as usize], NONE);
                return;
            }
            if o == start {
                return;
            }
            h = o;
        }
    }

    /// Restores the boundary invariant of `vout[v]` after local changes.
    pub fn fix_vout(&mut self, v: u32) {
        if !self.onb[v as usize] {
            return;
        }
        let mut h = self.vout[v as usize];
        let mut guard = 0;
        while self.opp[h as usize] != NONE && guard < 1 << 16 {
            h = next(self.opp[h as usize]);
            guard += 1;
        }
        self.vout[v as usize] = h;
    }

    pub fn new_face(&mut self) -> u32 {
        if let Some(f) = self.free_faces.pop() {
            return f;
        }
        let f = self.fpatch.len() as u32;
        self.vert.extend_from_slice(&[NONE; 3]);
        self.opp.extend_from_slice(&[NONE; 3]);
        self.eline.extend_from_slice(&[NONE; 3]);
        self.fpatch.push(NONE);
        f
    }

    pub fn new_vertex(&mut self, p: DVec3, kind: Kind) -> u32 {
        let v = match self.free_verts.pop() {
            Some(v) => v,
            None => {
                self.pos.push(p);
                self.vout.push(NONE);
                self.kind.push(kind);
                self.onb.push(false);
                self.tag.push(NONE);
                self.home.push(NONE);
                self.val.push(0);
                self.target.push(6);
                self.mark.push(0);
                self.pos.len() as u32 - 1
            }
        };
        let vi = v as usize;
        self.pos[vi] = p;
        self.kind[vi] = kind;
        self.onb[vi] = false;
        self.target[vi] = 6;
        v
    }

    pub fn delete_face(&mut self, f: u32) {
        for k in 0..3 {
            let h = (3 * f + k) as usize;
            self.vert[h] = NONE;
            self.opp[h] = NONE;
            self.eline[h] = NONE;
        }
        self.fpatch[f as usize] = NONE;
        self.free_faces.push(f);
    }

    pub fn delete_vertex(&mut self, v: u32) {
        self.kind[v as usize] = Kind::Dead;
        self.vout[v as usize] = NONE;
        self.free_verts.push(v);
    }

    pub fn live_faces(&self) -> usize {
        self.fpatch.len() - self.free_faces.len()
    }

    /// Flattens into a [`Mesh`], dropping deleted elements.
    pub fn to_mesh(&self) -> Mesh {
        let mut remap = vec![NONE; self.pos.len()];
        let mut positions = Vec::with_capacity(self.pos.len() - self.free_verts.len());
        let mut triangles = Vec::with_capacity(self.live_faces());
        for f in 0..self.face_count() {
            if !self.face_alive(f) {
                continue;
            }
            let tri = [0, 1, 2].map(|k| {
                let v = self.vert[(3 * f + k) as usize] as usize;
                if remap[v] == NONE {
                    remap[v] = positions.len() as u32;
                    positions.push(self.pos[v].as_vec3());
                }
                remap[v]
            });
            triangles.push(tri);
        }
        Mesh::new(positions, triangles)
    }
}

impl Table {
    /// Checks every structural invariant; the first violation found (tests and debugging).
    #[allow(dead_code)]
    pub fn validate(&self) -> Result<(), String> {
        for h in 0..self.vert.len() as u32 {
            let f = h / 3;
            if !self.face_alive(f) {
                continue;
            }
            let o = self.opp[h as usize];
            if o != NONE {
                if !self.face_alive(o / 3) || self.opp[o as usize] != h {
                    return Err(format!("opp of {h} broken"));
                }
                if self.vert[o as usize] != self.to(h) || self.to(o) != self.vert[h as usize] {
                    return Err(format!("twin {h}/{o} vertices differ"));
                }
                if self.eline[o as usize] != self.eline[h as usize] {
                    return Err(format!("twin {h}/{o} feature differs"));
                }
            } else if self.eline[h as usize] == NONE {
                return Err(format!("boundary half-edge {h} not a feature"));
            }
            let v = self.vert[h as usize];
            let w = self.to(h);
            if h % 3 == 0 {
                let u = self.vert[prev(h) as usize];
                if crate::ops::quality(self.p(v), self.p(w), self.p(u)) < 1e-6 {
                    return Err(format!(
                        "degenerate face {f}: {v} {:?} {:?}, {w} {:?} {:?}, {u} {:?} {:?}",
                        self.kind[v as usize],
                        self.p(v),
                        self.kind[w as usize],
                        self.p(w),
                        self.kind[u as usize],
                        self.p(u)
                    ));
                }
            }
            // Chords (non-feature edges between two vertices of one line) come with CAD input
            // (fan-triangulated faces) and are kept: splitting them all made folds on the
            // pulley and the gear. The operators never create new ones (`Table::same_line`).
            if self.kind[v as usize] == Kind::Dead {
                return Err(format!("face {f} uses dead vertex {v}"));
            }
        }
        for v in 0..self.pos.len() as u32 {
            let vi = v as usize;
            if self.kind[vi] == Kind::Dead {
                continue;
            }
            if !self.pos[vi].is_finite() {
                return Err(format!(
                    "vertex {v} ({:?}) at {:?}",
                    self.kind[vi], self.pos[vi]
                ));
            }
            let h = self.vout[vi];
            if h == NONE || !self.face_alive(h / 3) || self.vert[h as usize] != v {
                return Err(format!("vout of {v} broken"));
            }
            if self.onb[vi] != (self.opp[h as usize] == NONE) {
                let mut outs = Vec::new();
                for g in 0..self.vert.len() as u32 {
                    if self.face_alive(g / 3) && self.vert[g as usize] == v {
                        outs.push((g, self.to(g), self.opp[g as usize]));
                    }
                }
                return Err(format!(
                    "boundary invariant of {v} broken: onb {} vout {h} opp {} outs {outs:?}",
                    self.onb[vi], self.opp[h as usize]
                ));
            }
            let mut n = 0;
            let mut lines = 0;
            self.for_each_neighbor(v, |_, g| {
                n += 1;
                if g != NONE && self.eline[g as usize] != NONE {
                    lines += 1;
                }
            });
            if self.onb[vi] {
                lines += 1;
            }
            if n != self.val[vi] as usize {
                return Err(format!(
                    "valence of {v}: stored {} counted {n}",
                    self.val[vi]
                ));
            }
            if (self.kind[vi] == Kind::Line) != (lines == 2 && self.kind[vi] != Kind::Corner)
                && self.kind[vi] != Kind::Corner
            {
                return Err(format!(
                    "line vertex {v} ({:?}) has {lines} feature edges",
                    self.kind[vi]
                ));
            }
        }
        Ok(())
    }
}
