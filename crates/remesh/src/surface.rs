//! The input surface, analysed once: cleaned connectivity, sharp features and patches.
//!
//! Every output vertex stays on this surface. Smooth vertices project onto the triangles of their
//! own *patch* (a connected region bounded by feature edges), so a vertex never jumps across a
//! thin wall; feature vertices project onto their own feature *line* (a polyline of input feature
//! edges between two corners, or a closed loop); corners never move.

use glam::DVec3;
use solidtex_mesh::Mesh;
use solidtex_mesh::adjacency::vertex_triangles;
use solidtex_mesh::bvh::TriangleBvh;

use crate::RemeshError;

/// Marks "no element" in every `u32` id array of this crate.
pub(crate) const NONE: u32 = u32::MAX;

/// How a vertex may move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub(crate) enum Kind {
    /// Moves on its patch.
    Smooth = 0,
    /// Moves along its feature line.
    Line = 1,
    /// Fixed.
    Corner = 2,
    /// Deleted (on the free list).
    Dead = 3,
}

/// A feature polyline: `points[start..start + len]`, closed loops repeat no point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line {
    pub start: u32,
    pub len: u32,
    pub closed: bool,
    /// All points on the segment from the first to the last point (projection is then exact).
    pub straight: bool,
    /// Arc length, mm (including the closing segment of a loop).
    pub length: f64,
}

impl Line {
    /// Number of segments.
    pub fn segments(&self) -> u32 {
        if self.closed { self.len } else { self.len - 1 }
    }
}

/// The analysed input surface.
#[derive(Debug)]
pub(crate) struct Surface {
    pub pos: Vec<DVec3>,
    pub tris: Vec<[u32; 3]>,
    /// Twin of each input half-edge `3·t + k` (from corner `k` to `k + 1`), or [`NONE`].
    pub opp: Vec<u32>,
    /// Vertex → incident triangles, CSR.
    pub vtri_off: Vec<u32>,
    pub vtri: Vec<u32>,
    pub tri_patch: Vec<u32>,
    /// `Some((unit normal, offset))` for a planar patch.
    pub patch_plane: Vec<Option<(DVec3, f64)>>,
    /// Line of each input half-edge, or [`NONE`] if the edge is not a feature.
    pub edge_line: Vec<u32>,
    pub vkind: Vec<Kind>,
    /// For line vertices: (line, index of the point on the line).
    pub vline: Vec<(u32, u32)>,
    pub lines: Vec<Line>,
    pub line_pts: Vec<DVec3>,
    /// Input vertex of each line point.
    pub line_vid: Vec<u32>,
    /// Arc length from the line's first point to each point.
    pub line_cum: Vec<f64>,
    /// Triangles dropped because two of their corners were the same vertex after welding.
    pub dropped_degenerate: usize,
    /// Triangles kept although their three distinct corners are collinear.
    pub zero_area: usize,
    /// BVH over `tris` (same indices): the fallback of the projection walk.
    pub bvh: TriangleBvh,
    /// A projection walk that ends this close to the surface (mm; 1/20 of the clean-up
    /// tolerance, L/1000 on the iterative path) is not confirmed by the BVH: a wrong local
    /// minimum that near is still on the surface within it, and the confirmation was 18 % of
    /// the run on a sphere.
    pub confirm_beyond: f64,
    /// BVH over the input as given, when the clean-up changed it: the report's deviation is
    /// measured against the input, not against the cleaned surface.
    pub input_bvh: Option<TriangleBvh>,
    /// The clean-up left the exact weld's triangles as they were (see [`Surface::rebuild_at`]).
    weld_only: bool,
}

impl Surface {
    /// Cleans the input (exact weld, tiny edges merged and caps flipped within `tol` mm,
    /// folded needles merged within 5·`tol`, see `clean`) and builds the adjacency; fails on non-manifold or inconsistently oriented input.
    pub fn build(mesh: &Mesh, feature_angle_deg: f32, tol: f64) -> Result<Surface, RemeshError> {
        Self::from_cleaned(mesh, crate::clean::clean(mesh, tol), feature_angle_deg, tol)
    }

    /// The rest of [`Surface::build`], from the clean-up of `mesh` at `tol`.
    fn from_cleaned(
        mesh: &Mesh,
        cleaned: crate::clean::Cleaned,
        feature_angle_deg: f32,
        tol: f64,
    ) -> Result<Surface, RemeshError> {
        let input_bvh = (cleaned.merged + cleaned.flipped > 0).then(|| TriangleBvh::build(mesh));
        let weld_only = cleaned.weld_only;
        let (pos, tris, dropped) = (cleaned.pos, cleaned.tris, cleaned.dropped);
        if tris.is_empty() {
            return Err(RemeshError::EmptyMesh);
        }
        // The checks know the welded vertex ids only; the message needs the place.
        let locate = |d: Defect| RemeshError::NonManifold {
            count: d.count,
            what: d.what,
            at: pos[d.vertex as usize].as_vec3().to_array(),
        };
        // The clean-up's own adjacency of these triangles when it has one (the same lists).
        let (vtri_off, vtri, opp) = match cleaned.adjacency {
            Some(a) => (a.off, a.list, a.opp),
            None => {
                let (off, list) = vertex_triangles(pos.len(), &tris);
                let opp = match_twins(&tris, &off, &list).map_err(locate)?;
                (off, list, opp)
            }
        };
        check_vertex_manifold(&tris, &opp, &vtri_off).map_err(locate)?;
        // Welded positions are the input's f32 values, so this BVH sees the input exactly.
        let bvh = TriangleBvh::build(&Mesh::new(
            pos.iter().map(|p| p.as_vec3()).collect(),
            tris.clone(),
        ));
        let mut s = Surface {
            pos,
            tris,
            opp,
            vtri_off,
            vtri,
            tri_patch: Vec::new(),
            patch_plane: Vec::new(),
            edge_line: Vec::new(),
            vkind: Vec::new(),
            vline: Vec::new(),
            lines: Vec::new(),
            line_pts: Vec::new(),
            line_vid: Vec::new(),
            line_cum: Vec::new(),
            dropped_degenerate: dropped,
            zero_area: 0,
            bvh,
            confirm_beyond: tol / 20.0,
            input_bvh,
            weld_only,
        };
        let feature = s.detect_feature_edges(feature_angle_deg);
        s.classify_vertices(&feature, feature_angle_deg);
        s.trace_lines(&feature);
        s.grow_patches();
        Ok(s)
    }

    /// What [`Surface::build`] of `mesh` (the input this surface was built from, with the same
    /// feature angle) makes with clean-up tolerance `tol`, built from as much of this surface as
    /// is the same. The tolerance enters only through the clean-up (and
    /// [`Surface::confirm_beyond`]). When this surface's clean-up was the exact weld alone and
    /// the one at `tol` would be too ([`crate::clean::untouched`]), it is the same surface and is
    /// returned as it is; when only the first holds, the clean-up at `tol` starts from this
    /// surface's vertices and triangles, which are then the weld's (the rest is dropped first,
    /// so the peak memory is that of one surface); else `mesh` is built again. The planar fast
    /// path's surface comes here when that path declines an input (audit19 F8: building it
    /// twice was ~10 % of the remesh of a 2 M-triangle curved input).
    pub fn rebuild_at(
        self,
        mesh: &Mesh,
        feature_angle_deg: f32,
        tol: f64,
    ) -> Result<Surface, RemeshError> {
        Ok(self.rebuild_how(mesh, feature_angle_deg, tol)?.0)
    }

    /// [`Surface::rebuild_at`], and which of its three ways it took.
    fn rebuild_how(
        mut self,
        mesh: &Mesh,
        feature_angle_deg: f32,
        tol: f64,
    ) -> Result<(Surface, Rebuilt), RemeshError> {
        if !self.weld_only {
            drop(self);
            return Ok((Self::build(mesh, feature_angle_deg, tol)?, Rebuilt::Anew));
        }
        if crate::clean::untouched(&self.pos, &self.tris, &self.opp, tol) {
            self.confirm_beyond = tol / 20.0;
            return Ok((self, Rebuilt::HandedOn));
        }
        let cleaned = crate::clean::clean_welded(self.into_weld(), tol);
        let s = Self::from_cleaned(mesh, cleaned, feature_angle_deg, tol)?;
        Ok((s, Rebuilt::FromWeld))
    }

    /// The vertices, triangles and dropped count of a surface whose clean-up was the weld alone;
    /// everything else is dropped here (a partly moved `self` would keep it to the caller's end).
    fn into_weld(self) -> crate::clean::Welded {
        (self.pos, self.tris, self.dropped_degenerate)
    }

    pub fn tri_pos(&self, t: u32) -> [DVec3; 3] {
        self.tris[t as usize].map(|v| self.pos[v as usize])
    }

    pub fn tris_around(&self, v: u32) -> &[u32] {
        &self.vtri[self.vtri_off[v as usize] as usize..self.vtri_off[v as usize + 1] as usize]
    }

    /// A triangle of `patch` incident to input vertex `v`, if any.
    pub fn patch_tri_at_vertex(&self, v: u32, patch: u32) -> Option<u32> {
        self.tris_around(v)
            .iter()
            .copied()
            .find(|&t| self.tri_patch[t as usize] == patch)
    }

    /// Arc-length parameter of `p` (on segment `seg`) along line `l`.
    pub fn line_param(&self, l: u32, seg: u32, p: DVec3) -> f64 {
        let line = self.lines[l as usize];
        let pts = self.line_points(l);
        if line.straight {
            return (p - pts[0]).length();
        }
        self.line_cum[(line.start + seg) as usize] + (p - pts[seg as usize]).length()
    }

    /// The point at arc length `u` along line `l` and its segment.
    pub fn line_point_at(&self, l: u32, u: f64) -> (DVec3, u32) {
        let line = self.lines[l as usize];
        let pts = self.line_points(l);
        let u = if line.closed {
            u.rem_euclid(line.length)
        } else {
            u.clamp(0.0, line.length)
        };
        if line.straight {
            let (a, b) = (pts[0], pts[pts.len() - 1]);
            return (a + (b - a) * (u / line.length), 0);
        }
        let cum = &self.line_cum[line.start as usize..(line.start + line.len) as usize];
        let seg = (cum.partition_point(|&c| c <= u).max(1) - 1).min(line.segments() as usize - 1);
        let (a, b) = (pts[seg], pts[(seg + 1) % line.len as usize]);
        let seg_len = (b - a).length();
        let f = if seg_len > 0.0 {
            ((u - cum[seg]) / seg_len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + (b - a) * f, seg as u32)
    }

    pub fn line_points(&self, l: u32) -> &[DVec3] {
        let line = self.lines[l as usize];
        &self.line_pts[line.start as usize..(line.start + line.len) as usize]
    }

    /// Boundary edges and edges whose dihedral angle exceeds the feature angle.
    fn detect_feature_edges(&mut self, feature_angle_deg: f32) -> Vec<bool> {
        let normals: Vec<DVec3> = (0..self.tris.len() as u32)
            .map(|t| {
                let [a, b, c] = self.tri_pos(t);
                (b - a).cross(c - a)
            })
            .collect();
        let scale = normals.iter().map(|n| n.length()).fold(0.0, f64::max);
        // Collinear triangles have no normal: their edges are not features (documented limit).
        let degenerate = |n: DVec3| n.length() <= 1e-12 * scale;
        self.zero_area = normals.iter().filter(|n| degenerate(**n)).count();
        let cos_limit = (feature_angle_deg as f64).to_radians().cos();
        (0..self.opp.len())
            .map(|h| {
                let o = self.opp[h];
                if o == NONE {
                    return true;
                }
                let (n0, n1) = (normals[h / 3], normals[o as usize / 3]);
                if degenerate(n0) || degenerate(n1) {
                    return false;
                }
                n0.normalize().dot(n1.normalize()) < cos_limit
            })
            .collect()
    }

    /// Corners: vertices with other than two feature edges, or two that turn sharply.
    fn classify_vertices(&mut self, feature: &[bool], feature_angle_deg: f32) {
        let n = self.pos.len();
        let mut count = vec![0u32; n];
        let mut dirs = vec![[DVec3::ZERO; 2]; n];
        for (h, _) in feature.iter().enumerate().filter(|(_, f)| **f) {
            let (a, b) = self.edge(h as u32);
            // Each interior feature edge has two half-edges: count it from its smaller end pair once.
            if self.opp[h] != NONE && self.opp[h] < h as u32 {
                continue;
            }
            for (v, w) in [(a, b), (b, a)] {
                let k = count[v as usize] as usize;
                if k < 2 {
                    dirs[v as usize][k] =
                        (self.pos[w as usize] - self.pos[v as usize]).normalize_or_zero();
                }
                count[v as usize] += 1;
            }
        }
        let cos_turn = (feature_angle_deg as f64).to_radians().cos();
        self.vkind = (0..n)
            .map(|v| match count[v] {
                0 => Kind::Smooth,
                // Straight through: the two directions are opposite.
                2 if -dirs[v][0].dot(dirs[v][1]) >= cos_turn => Kind::Line,
                _ => Kind::Corner,
            })
            .collect();
        // Unreferenced vertices never appear in the output; mark them dead.
        for v in 0..n {
            if self.vtri_off[v] == self.vtri_off[v + 1] {
                self.vkind[v] = Kind::Dead;
            }
        }
    }

    /// (from, to) of input half-edge `h`.
    pub fn edge(&self, h: u32) -> (u32, u32) {
        let t = self.tris[h as usize / 3];
        let k = h as usize % 3;
        (t[k], t[(k + 1) % 3])
    }

    /// Chains feature edges into polylines between corners, then closed loops.
    fn trace_lines(&mut self, feature: &[bool]) {
        let n = self.pos.len();
        // Per vertex, its feature half-edges leaving it (both halves of interior feature edges).
        let mut off = vec![0u32; n + 1];
        let leaving = |h: usize, visit: &mut dyn FnMut(u32, u32)| {
            let (a, b) = self.edge(h as u32);
            visit(a, h as u32);
            if self.opp[h] == NONE {
                // A boundary edge is walked from both ends; record it at its head too.
                visit(b, h as u32);
            }
        };
        for h in (0..feature.len()).filter(|&h| feature[h]) {
            leaving(h, &mut |v, _| off[v as usize + 1] += 1);
        }
        for v in 0..n {
            off[v + 1] += off[v];
        }
        let mut fill = off.clone();
        let mut adj = vec![0u32; off[n] as usize];
        for h in (0..feature.len()).filter(|&h| feature[h]) {
            leaving(h, &mut |v, h| {
                adj[fill[v as usize] as usize] = h;
                fill[v as usize] += 1;
            });
        }
        self.edge_line = vec![NONE; feature.len()];
        self.vline = vec![(NONE, NONE); n];
        let starts: Vec<u32> = (0..n as u32)
            .filter(|&v| self.vkind[v as usize] == Kind::Corner)
            .collect();
        let loops: Vec<u32> = (0..n as u32)
            .filter(|&v| self.vkind[v as usize] == Kind::Line)
            .collect();
        for (pass, list) in [starts, loops].into_iter().enumerate() {
            for v0 in list {
                for i in off[v0 as usize]..off[v0 as usize + 1] {
                    let h0 = adj[i as usize];
                    if self.edge_line[h0 as usize] == NONE
                        && (pass == 0 || self.vline[v0 as usize].0 == NONE)
                    {
                        self.walk_line(v0, h0, &off, &adj);
                    }
                }
            }
        }
    }

    /// Walks one line from `v0` along feature half-edge `h0` until a corner or back to `v0`.
    fn walk_line(&mut self, v0: u32, h0: u32, off: &[u32], adj: &[u32]) {
        let id = self.lines.len() as u32;
        let start = self.line_pts.len() as u32;
        let (mut v, mut h) = (v0, h0);
        loop {
            if self.vkind[v as usize] == Kind::Line {
                self.vline[v as usize] = (id, self.line_pts.len() as u32 - start);
            }
            self.push_point(v);
            self.mark_edge(h, id);
            let (a, b) = self.edge(h);
            let w = if a == v { b } else { a };
            if w == v0 || self.vkind[w as usize] != Kind::Line {
                let closed = w == v0 && self.vkind[w as usize] == Kind::Line;
                if !closed {
                    self.push_point(w);
                }
                break;
            }
            v = w;
            let next = (off[v as usize]..off[v as usize + 1])
                .map(|i| adj[i as usize])
                .find(|&g| self.edge_line[g as usize] == NONE);
            match next {
                Some(g) => h = g,
                None => {
                    self.push_point(v);
                    self.vline[v as usize] = (id, self.line_pts.len() as u32 - 1 - start);
                    break;
                }
            }
        }
        let len = self.line_pts.len() as u32 - start;
        let closed = len >= 3 && self.vkind[v0 as usize] == Kind::Line;
        let pts = self.line_pts[start as usize..].to_vec();
        let (p0, p1) = (pts[0], pts[pts.len() - 1]);
        let axis = (p1 - p0).normalize_or_zero();
        let tol = 1e-9 * (p1 - p0).length().max(1e-30);
        let straight = !closed
            && axis != DVec3::ZERO
            && pts
                .iter()
                .all(|&p| (p - p0 - axis * axis.dot(p - p0)).length() <= tol);
        let mut length = 0.0;
        for i in 0..len as usize {
            self.line_cum.push(length);
            let j = if i + 1 < len as usize {
                i + 1
            } else if closed {
                0
            } else {
                break;
            };
            length += (pts[j] - pts[i]).length();
        }
        self.lines.push(Line {
            start,
            len,
            closed,
            straight,
            length,
        });
    }

    fn push_point(&mut self, v: u32) {
        self.line_pts.push(self.pos[v as usize]);
        self.line_vid.push(v);
    }

    fn mark_edge(&mut self, h: u32, id: u32) {
        self.edge_line[h as usize] = id;
        let o = self.opp[h as usize];
        if o != NONE {
            self.edge_line[o as usize] = id;
        }
    }

    /// Flood-fills triangles across non-feature edges; records the plane of planar patches.
    fn grow_patches(&mut self) {
        let nt = self.tris.len();
        self.tri_patch = vec![NONE; nt];
        let mut stack = Vec::new();
        let mut members = Vec::new();
        for seed in 0..nt {
            if self.tri_patch[seed] != NONE {
                continue;
            }
            let id = self.patch_plane.len() as u32;
            self.tri_patch[seed] = id;
            stack.push(seed as u32);
            members.clear();
            while let Some(t) = stack.pop() {
                members.push(t);
                for k in 0..3 {
                    let h = 3 * t as usize + k;
                    let o = self.opp[h];
                    if o != NONE
                        && self.edge_line[h] == NONE
                        && self.tri_patch[o as usize / 3] == NONE
                    {
                        self.tri_patch[o as usize / 3] = id;
                        stack.push(o / 3);
                    }
                }
            }
            self.patch_plane.push(self.plane_of(&members));
        }
    }

    /// The plane through all triangles of a patch, if they are coplanar to 1e-7 of its size.
    fn plane_of(&self, members: &[u32]) -> Option<(DVec3, f64)> {
        let mut n = DVec3::ZERO;
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for &t in members {
            let [a, b, c] = self.tri_pos(t);
            n += (b - a).cross(c - a);
            for p in [a, b, c] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        let n = n.try_normalize()?;
        let p0 = self.pos[self.tris[members[0] as usize][0] as usize];
        let d = n.dot(p0);
        let tol = 1e-7 * (hi - lo).length();
        let flat = members
            .iter()
            .all(|&t| self.tri_pos(t).iter().all(|p| (n.dot(*p) - d).abs() <= tol));
        flat.then_some((n, d))
    }
}

/// How [`Surface::rebuild_at`] made its surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rebuilt {
    /// The same surface, handed on.
    HandedOn,
    /// Cleaned again from its vertices and triangles (the weld's).
    FromWeld,
    /// Built again from the input.
    Anew,
}

/// Twin half-edges through the vertex → triangle lists (no hashing).
pub(crate) fn match_twins(
    tris: &[[u32; 3]],
    off: &[u32],
    list: &[u32],
) -> Result<Vec<u32>, Defect> {
    let mut opp = vec![NONE; 3 * tris.len()];
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let (mut same, mut twin, mut twins) = (0, NONE, 0);
            for &u in &list[off[b as usize] as usize..off[b as usize + 1] as usize] {
                let tu = tris[u as usize];
                if tu[0] != tu[1] && tu[1] != tu[2] && tu[2] != tu[0] {
                    // `b` is exactly one corner `j` of `tu` (it is in `b`'s list): only the edge
                    // leaving it can be (b, a), only the one entering it (a, b). Looking at
                    // those two alone gives what the loop below does, at a third of the tests
                    // (this function was ~10 % of a remesh of a 2 M-triangle input).
                    let j = if tu[0] == b {
                        0
                    } else if tu[1] == b {
                        1
                    } else {
                        2
                    };
                    if tu[(j + 1) % 3] == a {
                        twin = 3 * u + j as u32;
                        twins += 1;
                    } else if tu[(j + 2) % 3] == a {
                        same += 1;
                    }
                    continue;
                }
                for j in 0..3 {
                    let (x, y) = (tu[j], tu[(j + 1) % 3]);
                    if x == b && y == a {
                        twin = 3 * u + j as u32;
                        twins += 1;
                    } else if x == a && y == b {
                        same += 1;
                    }
                }
            }
            if same > 1 || twins > 1 {
                return Err(Defect {
                    count: 1,
                    what: "an edge shared by more than two triangles or oriented inconsistently",
                    vertex: a,
                });
            }
            opp[3 * t + k] = twin;
        }
    }
    Ok(opp)
}

/// A topology defect of the welded input, before it is located for the user.
#[derive(Debug)]
pub(crate) struct Defect {
    /// How many were found (at least).
    count: usize,
    /// What kind, for the message.
    what: &'static str,
    /// The first offending vertex (welded id).
    vertex: u32,
}

/// Each vertex's triangles must form one fan (no bow-tie vertices).
pub(crate) fn check_vertex_manifold(
    tris: &[[u32; 3]],
    opp: &[u32],
    off: &[u32],
) -> Result<(), Defect> {
    let nv = off.len() - 1;
    let mut first = vec![NONE; nv];
    for (h, _) in opp.iter().enumerate() {
        let v = tris[h / 3][h % 3] as usize;
        // Prefer a boundary half-edge as the start so the rotation covers the whole fan.
        if first[v] == NONE || opp[h] == NONE {
            first[v] = h as u32;
        }
    }
    let (mut bad, mut first_bad) = (0, 0);
    for v in 0..nv {
        if first[v] == NONE {
            continue;
        }
        let (start, mut h, mut seen) = (first[v], first[v], 0u32);
        loop {
            seen += 1;
            let p = if h % 3 == 0 { h + 2 } else { h - 1 };
            let o = opp[p as usize];
            if o == NONE || o == start || seen > off[v + 1] - off[v] {
                break;
            }
            h = o;
        }
        if seen != off[v + 1] - off[v] {
            if bad == 0 {
                first_bad = v as u32;
            }
            bad += 1;
        }
    }
    if bad > 0 {
        return Err(Defect {
            count: bad,
            what: "a vertex whose triangles form more than one fan (a bow-tie)",
            vertex: first_bad,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::{Vec3, primitives};

    /// Edge length of these tests, mm: the planar path cleans at 1e-3, the iterations at 0.02.
    const L: f64 = 1.0;

    /// Every field (of the BVHs their sizes: both are built from the surface's own triangles).
    fn same(a: &Surface, b: &Surface) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    /// The iterations' surface of `m` made from the planar path's (and how), and the one they
    /// build themselves.
    fn rebuilt_and_built(m: &Mesh) -> (Surface, Rebuilt, Surface) {
        let tol = crate::passes::clean_up_tolerance(L);
        let planar = Surface::build(m, 45.0, 1e-3 * L).expect("surface");
        let (rebuilt, how) = planar.rebuild_how(m, 45.0, tol).expect("surface");
        let built = Surface::build(m, 45.0, tol).expect("surface");
        (rebuilt, how, built)
    }

    /// A UV sphere (radius 5, facets ~1 mm) with one equator vertex moved along its ring to
    /// `d` mm from its neighbour: an edge of length `d`.
    fn sphere_with_edge(d: f64) -> Mesh {
        let mut m = primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
        let (v, w) = (1 + 24 * 5, 2 + 24 * 5);
        let (pv, pw) = (m.positions[v].as_dvec3(), m.positions[w].as_dvec3());
        m.positions[v] = (pw + (pv - pw).normalize() * d).as_vec3();
        let got = (m.positions[v].as_dvec3() - pw).length();
        assert!((got - d).abs() < 1e-6 * L, "{got} vs {d}");
        m
    }

    /// A UV sphere with one facet's neighbour across edge `a`–`b` split at a point `h` mm off
    /// the middle of that edge: the cap (`b`, `a`, `m`) of height `h`.
    fn sphere_with_cap(h: f64) -> Mesh {
        let mut m = primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
        let t = m.triangles.len() / 2;
        let [a, b, _] = m.triangles[t];
        let g = m
            .triangles
            .iter()
            .position(|u| (0..3).any(|k| u[k] == b && u[(k + 1) % 3] == a))
            .expect("twin");
        let k = (0..3).find(|&k| m.triangles[g][k] == b).expect("corner");
        let d = m.triangles[g][(k + 2) % 3];
        let p = |v: u32| m.positions[v as usize].as_dvec3();
        let (pa, pb, pd) = (p(a), p(b), p(d));
        let mid = 0.5 * (pa + pb);
        let axis = (pb - pa).normalize();
        let towards = (pd - mid) - axis * axis.dot(pd - mid);
        let apex = (mid + towards.normalize() * h).as_vec3();
        let got = apex.as_dvec3() - pa;
        let height = (got - axis * axis.dot(got)).length();
        assert!((height - h).abs() < 1e-6 * L, "{height} vs {h}");
        let mv = m.positions.len() as u32;
        m.positions.push(apex);
        m.triangles[g] = [b, a, mv];
        m.triangles.push([mv, a, d]);
        m.triangles.push([b, mv, d]);
        m
    }

    /// The iterations' surface made from the planar path's is exactly the one they build
    /// (every field, the clean-up's record and the projection limit too): handed on for curved,
    /// planar and mixed inputs whose clean-ups change nothing (an edge just over L/50 and a cap
    /// just over L/500 included), cleaned again from the weld where only the iterations'
    /// clean-up merges an edge (just under L/50) or flips a cap (just under L/500), built again
    /// where the planar path's clean-up merged one (under L/1000).
    #[test]
    fn the_iterations_surface_made_from_the_planar_one_is_their_own() {
        let cases = [
            (
                primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12),
                Rebuilt::HandedOn,
            ),
            (primitives::cylinder(5.0, 6.0, 32, 4), Rebuilt::HandedOn),
            (
                primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 3),
                Rebuilt::HandedOn,
            ),
            (sphere_with_edge(0.0201 * L), Rebuilt::HandedOn),
            (sphere_with_cap(0.00201 * L), Rebuilt::HandedOn),
            (sphere_with_edge(0.0199 * L), Rebuilt::FromWeld),
            (sphere_with_cap(0.00199 * L), Rebuilt::FromWeld),
            (sphere_with_edge(0.0005 * L), Rebuilt::Anew),
        ];
        for (i, (m, how)) in cases.iter().enumerate() {
            let (rebuilt, made, built) = rebuilt_and_built(m);
            assert_eq!(made, *how, "input {i}");
            assert!(same(&rebuilt, &built), "input {i}");
        }
        // Where the clean-ups differ the surfaces do: handing the planar one on would be wrong.
        for m in [sphere_with_edge(0.0199 * L), sphere_with_cap(0.00199 * L)] {
            let planar = Surface::build(&m, 45.0, 1e-3 * L).expect("surface");
            let built = Surface::build(&m, 45.0, crate::passes::clean_up_tolerance(L));
            assert!(!same(&planar, &built.expect("surface")));
        }
    }
}
