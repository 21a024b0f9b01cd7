//! Shared helpers for the solidtex-mesh integration tests: deliberately broken meshes and an
//! independent exact triangle–triangle reference.
#![allow(dead_code)]

use solidtex_mesh::{Mesh, Vec3, primitives};

/// The 48-triangle 20 mm grid cube (`make_fixtures.py grid_cube(2)`).
pub fn cube2() -> Mesh {
    primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2)
}

fn two(a: &Mesh, offset: Vec3) -> Mesh {
    let mut m = a.clone();
    let n = a.positions.len() as u32;
    m.positions.extend(a.positions.iter().map(|&p| p + offset));
    m.triangles
        .extend(a.triangles.iter().map(|t| t.map(|v| v + n)));
    m
}

/// Welds exactly equal positions (what the STL reader does), keeping triangle order.
pub fn weld(m: &Mesh) -> Mesh {
    let mut ids = std::collections::HashMap::new();
    let mut out = Mesh::default();
    let remap: Vec<u32> = m
        .positions
        .iter()
        .map(|p| {
            *ids.entry(p.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    out.positions.push(*p);
                    out.positions.len() as u32 - 1
                })
        })
        .collect();
    out.triangles = m
        .triangles
        .iter()
        .map(|t| t.map(|v| remap[v as usize]))
        .collect();
    out
}

/// The defect cases of `make_fixtures.py --bad`, rebuilt on [`cube2`], welded like an STL load.
pub fn bad_fixtures() -> Vec<(&'static str, Mesh)> {
    let c = cube2();
    let mut out = Vec::new();
    out.push((
        "open",
        Mesh::new(c.positions.clone(), c.triangles[2..].to_vec()),
    ));
    let mut f = c.clone();
    f.triangles[5].reverse();
    out.push(("flipped_face", f));
    let mut io = c.clone();
    io.triangles.iter_mut().for_each(|t| t.reverse());
    out.push(("inside_out", io));
    out.push(("bowtie_vertex", weld(&two(&c, Vec3::splat(20.0)))));
    out.push(("shared_edge", weld(&two(&c, Vec3::new(20.0, 20.0, 0.0)))));
    out.push(("overlap", weld(&two(&c, Vec3::splat(7.0)))));
    let [a, b, cc] = c.triangles[0];
    let mut d = c.clone();
    let m = d.positions.len() as u32;
    d.positions
        .push((c.positions[a as usize] + c.positions[b as usize]) / 2.0);
    d.triangles = c.triangles[1..].to_vec();
    d.triangles.extend([[a, m, cc], [m, b, cc], [m, a, b]]);
    out.push(("degenerate", d));
    out
}

/// A small exact rational for the reference test (coordinates are small integers).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Q(i128, i128);

fn gcd(a: i128, b: i128) -> i128 {
    if b == 0 { a.abs() } else { gcd(b, a % b) }
}

impl Q {
    fn new(n: i128, d: i128) -> Q {
        let g = gcd(n, d).max(1) * d.signum();
        Q(n / g, d / g)
    }
    fn sub(self, o: Q) -> Q {
        Q::new(self.0 * o.1 - o.0 * self.1, self.1 * o.1)
    }
    fn mul(self, o: Q) -> Q {
        Q::new(self.0 * o.0, self.1 * o.1)
    }
    fn div(self, o: Q) -> Q {
        Q::new(self.0 * o.1, self.1 * o.0)
    }
    fn is_zero(self) -> bool {
        self.0 == 0
    }
}

/// Solves `A_S x = b` exactly for the columns `cols` of the 5×6 system; `None` unless the
/// columns are independent and the system is consistent.
fn solve(a: &[[i128; 6]; 5], b: &[i128; 5], cols: &[usize]) -> Option<Vec<Q>> {
    let n = cols.len();
    let mut m: Vec<Vec<Q>> = (0..5)
        .map(|r| {
            cols.iter()
                .map(|&c| Q(a[r][c], 1))
                .chain([Q(b[r], 1)])
                .collect()
        })
        .collect();
    let mut row = 0;
    for col in 0..n {
        let p = (row..5).find(|&r| !m[r][col].is_zero())?;
        m.swap(row, p);
        for r in 0..5 {
            if r != row && !m[r][col].is_zero() {
                let f = m[r][col].div(m[row][col]);
                let pivot_row = m[row].clone();
                for (x, &p) in m[r].iter_mut().zip(&pivot_row).skip(col) {
                    *x = x.sub(f.mul(p));
                }
            }
        }
        row += 1;
    }
    if (row..5).any(|r| !m[r][n].is_zero()) {
        return None;
    }
    Some((0..n).map(|i| m[i][n].div(m[i][i])).collect())
}

/// Independent exact reference: enumerates the basic feasible solutions of
/// `Σ α_i P_i = Σ β_j Q_j, Σα = Σβ = 1, α, β ≥ 0` (the vertices of the set of common points in
/// barycentric form) and reports an intersection when one of them gives weight to a corner of
/// `t0` that is not shared — i.e. a common point outside the shared vertices' hull. Requires
/// integer coordinates and non-degenerate triangles.
pub fn reference_intersect(t0: [Vec3; 3], ids0: [u32; 3], t1: [Vec3; 3], ids1: [u32; 3]) -> bool {
    let shared: Vec<bool> = ids0.iter().map(|i| ids1.contains(i)).collect();
    if shared.iter().all(|&s| s) {
        return true;
    }
    let mut a = [[0i128; 6]; 5];
    for k in 0..3 {
        for ax in 0..3 {
            a[ax][k] = t0[k][ax] as i128;
            a[ax][3 + k] = -(t1[k][ax] as i128);
        }
        a[3][k] = 1;
        a[4][3 + k] = 1;
    }
    let b = [0, 0, 0, 1, 1];
    for mask in 1u32..64 {
        let cols: Vec<usize> = (0..6).filter(|c| mask & (1 << c) != 0).collect();
        if cols.len() > 5 {
            continue;
        }
        let Some(x) = solve(&a, &b, &cols) else {
            continue;
        };
        if x.iter().any(|q| q.0 < 0) {
            continue;
        }
        if cols
            .iter()
            .zip(&x)
            .any(|(&c, q)| c < 3 && !shared[c] && q.0 > 0)
        {
            return true;
        }
    }
    false
}
