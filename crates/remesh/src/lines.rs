//! Feature lines resampled in one dimension: the right number of edges, evenly spaced.
//!
//! Splits and collapses with the 4/5–4/3 band leave a chain of feature edges at whatever uniform
//! spacing refinement produced (e.g. 0.114 mm for L = 0.1 on the study cube), and relaxation
//! along a line is a 1-D diffusion far too slow to fix the count. So each iteration every line
//! gets `round(length / L)` edges (splitting the longest, collapsing the shortest) and its
//! vertices are placed at equal arc length on the input polyline; the triangles beside it then
//! relax towards equilateral.

use crate::ops::move_ok;
use crate::surface::{Kind, NONE, Surface};
use crate::table::{Table, prev};

/// Scratch state reused across lines and iterations.
#[derive(Debug, Default)]
pub(crate) struct LineBuffers {
    chain: Vec<u32>,
    param: Vec<f64>,
    rep: Vec<u32>,
    /// Output vertex of each input corner (ids change when the table is renumbered).
    corner: Vec<u32>,
}

/// Resamples every feature line of the table to spacing ≈ `l`.
pub(crate) fn resample_lines(t: &mut Table, s: &Surface, l: f64, hi2: f64, buf: &mut LineBuffers) {
    buf.rep.clear();
    buf.rep.resize(s.lines.len(), NONE);
    buf.corner.clear();
    buf.corner.resize(s.pos.len(), NONE);
    for v in 0..t.pos.len() {
        match t.kind[v] {
            Kind::Line => buf.rep[t.tag[v] as usize] = v as u32,
            Kind::Corner => buf.corner[t.home[v] as usize] = v as u32,
            _ => {}
        }
    }
    for line in 0..s.lines.len() as u32 {
        let info = s.lines[line as usize];
        let start = if info.closed {
            buf.rep[line as usize]
        } else {
            buf.corner[s.line_vid[info.start as usize] as usize]
        };
        if start == NONE {
            continue;
        }
        let min_edges = if info.closed { 3 } else { 1 };
        let want = ((info.length / l).round() as usize).max(min_edges);
        collect_chain(t, s, line, start, buf);
        let have = buf.chain.len() - 1;
        if have < want {
            // Spread the splits evenly along the chain (last first, so indices stay valid).
            let k = want - have;
            for j in (0..k).rev() {
                split_at(t, s, line, (2 * j + 1) * have / (2 * k), buf);
            }
        }
        if have > want {
            let k = have - want;
            for j in (0..k).rev() {
                collapse_at(t, line, (2 * j + 1) * have / (2 * k), hi2, buf);
            }
        }
        place_evenly(t, s, line, buf);
    }
}

/// The two neighbours of `v` across edges of line `l` (NONE where missing).
fn line_neighbors(t: &Table, v: u32, l: u32) -> [u32; 2] {
    let mut out = [NONE; 2];
    let mut k = 0;
    let mut push = |x: u32| {
        if k < 2 {
            out[k] = x;
        }
        k += 1;
    };
    let start = t.vout[v as usize];
    let mut h = start;
    loop {
        if t.eline[h as usize] == l {
            push(t.to(h));
        }
        let p = prev(h);
        let o = t.opp[p as usize];
        if o == NONE {
            if t.eline[p as usize] == l {
                push(t.vert[p as usize]);
            }
            break;
        }
        if o == start {
            break;
        }
        h = o;
    }
    out
}

/// Walks line `l` from `start` into `buf.chain` (ordered by increasing arc length) and
/// `buf.param` (unwrapped arc length of each chain vertex).
fn collect_chain(t: &Table, s: &Surface, l: u32, start: u32, buf: &mut LineBuffers) {
    let info = s.lines[l as usize];
    buf.chain.clear();
    buf.chain.push(start);
    let (mut prev_v, mut cur) = (NONE, start);
    loop {
        let [x, y] = line_neighbors(t, cur, l);
        let nxt = if x != prev_v && x != NONE { x } else { y };
        if nxt == NONE || nxt == start || buf.chain.len() > t.pos.len() {
            break;
        }
        buf.chain.push(nxt);
        if t.kind[nxt as usize] != Kind::Line {
            break;
        }
        (prev_v, cur) = (cur, nxt);
    }
    let raw = |v: u32| -> f64 {
        if t.kind[v as usize] == Kind::Line {
            s.line_param(l, t.home[v as usize], t.p(v))
        } else {
            0.0
        }
    };
    buf.param.clear();
    if info.closed {
        let len = info.length;
        let forward = buf.chain.len() < 2
            || (raw(buf.chain[1]) - raw(buf.chain[0])).rem_euclid(len) < 0.5 * len;
        if !forward {
            buf.chain[1..].reverse();
        }
        let mut u = raw(buf.chain[0]);
        buf.param.push(u);
        for i in 1..buf.chain.len() {
            u += (raw(buf.chain[i]) - raw(buf.chain[i - 1])).rem_euclid(len);
            buf.param.push(u);
        }
        // The closing edge back to the first vertex.
        buf.chain.push(buf.chain[0]);
        buf.param.push(buf.param[0] + len);
    } else {
        let n = buf.chain.len();
        if n > 2 && raw(buf.chain[1]) > raw(buf.chain[n - 2]) {
            buf.chain.reverse();
        }
        buf.param.push(0.0);
        for i in 1..n - 1 {
            let v = buf.chain[i];
            buf.param.push(raw(v));
        }
        if n > 1 {
            buf.param.push(info.length);
        }
    }
}

fn find_halfedge(t: &Table, a: u32, b: u32) -> u32 {
    let mut found = NONE;
    t.for_each_out(a, |h| {
        if t.to(h) == b {
            found = h;
        }
    });
    if found == NONE {
        t.for_each_out(b, |h| {
            if t.to(h) == a {
                found = h;
            }
        });
    }
    found
}

fn split_at(t: &mut Table, s: &Surface, l: u32, i: usize, buf: &mut LineBuffers) {
    let h = find_halfedge(t, buf.chain[i], buf.chain[i + 1]);
    if h == NONE || t.eline[h as usize] != l {
        return;
    }
    let m = t.split(h, s);
    let u = 0.5 * (buf.param[i] + buf.param[i + 1]);
    let (p, seg) = s.line_point_at(l, u);
    t.pos[m as usize] = p;
    t.home[m as usize] = seg;
    buf.chain.insert(i + 1, m);
    buf.param.insert(i + 1, u);
}

/// Collapses chain edge `i` (removing a line-vertex end), if allowed. The merged line edge is
/// about twice the spacing until the chain is re-spaced, so the length limit is doubled here; the
/// split pass takes care of any long edge left beside the line.
fn collapse_at(t: &mut Table, l: u32, i: usize, hi2: f64, buf: &mut LineBuffers) {
    let (a, b) = (buf.chain[i], buf.chain[i + 1]);
    let h = find_halfedge(t, a, b);
    if h == NONE || t.eline[h as usize] != l {
        return;
    }
    let origin = t.vert[h as usize];
    for keep_origin in [true, false] {
        let rm = if keep_origin { t.to(h) } else { origin };
        let last = buf.chain.len() - 1;
        if t.kind[rm as usize] == Kind::Line
            && rm != buf.chain[0]
            && rm != buf.chain[last]
            && t.try_collapse(h, keep_origin, 4.0 * hi2)
        {
            let k = if rm == a { i } else { i + 1 };
            buf.chain.remove(k);
            buf.param.remove(k);
            return;
        }
    }
}

/// Moves the chain's line vertices to equal arc-length steps, each only if no triangle around it
/// would flip.
fn place_evenly(t: &mut Table, s: &Surface, l: u32, buf: &LineBuffers) {
    let n = buf.chain.len() - 1;
    if n < 2 {
        return;
    }
    let (u0, u1) = (buf.param[0], buf.param[n]);
    for i in 1..n {
        let v = buf.chain[i];
        if t.kind[v as usize] != Kind::Line {
            continue;
        }
        let p = t.p(v);
        let goal = u0 + (u1 - u0) * i as f64 / n as f64;
        // Back off towards the current position where the full step would spoil a triangle.
        for f in [1.0, 0.5, 0.25] {
            let (q, seg) = s.line_point_at(l, buf.param[i] + f * (goal - buf.param[i]));
            let mut ok = true;
            t.for_each_out(v, |h| {
                let (x, y) = (t.p(t.to(h)), t.p(t.vert[prev(h) as usize]));
                ok &= move_ok([p, x, y], [q, x, y], || t.ring_normal(v));
            });
            if ok {
                t.pos[v as usize] = q;
                t.home[v as usize] = seg;
                break;
            }
        }
    }
}
