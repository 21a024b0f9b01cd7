//! Small procedural meshes for tests, fixtures and benchmarks.
//!
//! Every generator returns a welded, watertight, outward-oriented mesh (except [`grid_plate`],
//! which is open by design), deterministic for given arguments.

use std::collections::HashMap;

use glam::{DVec3, Vec3};

use crate::Mesh;

/// An axis-aligned box from `min` to `max`, each face a regular grid of `n × n` cells split into
/// two triangles each (`12·n²` triangles). `box_mesh(ZERO, 20³, 11)` is the study's 20 mm cube of
/// 1 452 triangles.
pub fn box_mesh(min: Vec3, max: Vec3, n: u32) -> Mesh {
    box_mesh_cells(min, max, [n, n, n])
}

/// An axis-aligned box with `cells[i]` grid cells along axis `i` on every face.
pub fn box_mesh_cells(min: Vec3, max: Vec3, cells: [u32; 3]) -> Mesh {
    let cells = cells.map(|c| c.max(1));
    let mut builder = LatticeBuilder::default();
    let lattice_point = |i: [u32; 3]| -> Vec3 {
        let mut p = [0.0f32; 3];
        for a in 0..3 {
            // Exact endpoints: the faces meet on identical coordinates.
            p[a] = if i[a] == cells[a] {
                max[a]
            } else {
                min[a] + (max[a] - min[a]) * i[a] as f32 / cells[a] as f32
            };
        }
        Vec3::from(p)
    };
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0, cells[axis]] {
            let outward = if side == 0 { -1.0 } else { 1.0 };
            for a in 0..cells[u] {
                for b in 0..cells[v] {
                    let corner = |da: u32, db: u32| {
                        let mut i = [0u32; 3];
                        i[axis] = side;
                        i[u] = a + da;
                        i[v] = b + db;
                        i
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]
                        .map(|i| builder.vertex(i, lattice_point(i)));
                    builder.quad(q, axis, outward);
                }
            }
        }
    }
    builder.mesh
}

/// A cube of edge `size` with one corner at the origin and about `size / edge` cells per edge.
pub fn cube(size: f32, edge: f32) -> Mesh {
    let n = (size / edge).round().max(1.0) as u32;
    box_mesh(Vec3::ZERO, Vec3::splat(size), n)
}

/// An open square plate in the plane `z = 0` from `(0, 0)` to `(size, size)`, `n × n` cells,
/// facing +Z.
pub fn grid_plate(size: f32, n: u32) -> Mesh {
    let n = n.max(1);
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for j in 0..=n {
        for i in 0..=n {
            positions.push(Vec3::new(
                size * i as f32 / n as f32,
                size * j as f32 / n as f32,
                0.0,
            ));
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let mut triangles = Vec::with_capacity((2 * n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(positions, triangles)
}

/// A UV sphere of `radius` centred at `center`, with `segments` around and `rings` from pole to
/// pole.
pub fn uv_sphere(center: Vec3, radius: f32, segments: u32, rings: u32) -> Mesh {
    let (segments, rings) = (segments.max(3), rings.max(2));
    let mut positions = vec![center + Vec3::new(0.0, 0.0, radius)];
    for r in 1..rings {
        let theta = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            let d = DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            positions.push(center + (d * radius as f64).as_vec3());
        }
    }
    positions.push(center - Vec3::new(0.0, 0.0, radius));
    let south = positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + (s % segments);
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, ring(1, s), ring(1, s + 1)]);
        triangles.push([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s + 1),
                ring(r + 1, s),
            );
            triangles.push([a, d, c]);
            triangles.push([a, c, b]);
        }
    }
    Mesh::new(positions, triangles)
}

/// A closed cylinder around the Z axis from `z = 0` to `z = height`, `segments` around,
/// `stacks` along the axis, capped with fans.
pub fn cylinder(radius: f32, height: f32, segments: u32, stacks: u32) -> Mesh {
    let (segments, stacks) = (segments.max(3), stacks.max(1));
    let mut positions = Vec::new();
    for k in 0..=stacks {
        let z = if k == stacks {
            height
        } else {
            height * k as f32 / stacks as f32
        };
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            positions.push(Vec3::new(
                (radius as f64 * phi.cos()) as f32,
                (radius as f64 * phi.sin()) as f32,
                z,
            ));
        }
    }
    let bottom = positions.len() as u32;
    positions.push(Vec3::ZERO);
    positions.push(Vec3::new(0.0, 0.0, height));
    let top = bottom + 1;
    let at = |k: u32, s: u32| k * segments + (s % segments);
    let mut triangles = Vec::new();
    for k in 0..stacks {
        for s in 0..segments {
            let (a, b, c, d) = (at(k, s), at(k, s + 1), at(k + 1, s + 1), at(k + 1, s));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    for s in 0..segments {
        triangles.push([bottom, at(0, s + 1), at(0, s)]);
        triangles.push([top, at(stacks, s), at(stacks, s + 1)]);
    }
    Mesh::new(positions, triangles)
}

/// Welds lattice points into vertices while building a box surface.
#[derive(Default)]
struct LatticeBuilder {
    ids: HashMap<[u32; 3], u32>,
    mesh: Mesh,
}

impl LatticeBuilder {
    fn vertex(&mut self, key: [u32; 3], p: Vec3) -> u32 {
        *self.ids.entry(key).or_insert_with(|| {
            self.mesh.positions.push(p);
            self.mesh.positions.len() as u32 - 1
        })
    }

    /// Adds quad `q` (in lattice order) as two triangles facing `outward` along `axis`.
    fn quad(&mut self, q: [u32; 4], axis: usize, outward: f32) {
        let p = q.map(|i| self.mesh.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        let [a, b, c, d] = if n[axis] * outward > 0.0 {
            q
        } else {
            [q[0], q[3], q[2], q[1]]
        };
        self.mesh.triangles.push([a, b, c]);
        self.mesh.triangles.push([a, c, d]);
    }
}

/// The boundary of a union of grid cells (`filled(i, j, k)` for `0 ≤ i < dims[0]` …, cube cells
/// of edge `h` mm from the origin), welded on the lattice: watertight, outward, and manifold when
/// no two cells touch along an edge or at a corner only. Procedural hard cases for tests (inside
/// corners, thin walls, slots, steps) are unions of cells.
pub fn voxel_boundary(dims: [u32; 3], h: f32, filled: impl Fn(i32, i32, i32) -> bool) -> Mesh {
    let inside = |c: [i32; 3]| {
        (0..3).all(|a| c[a] >= 0 && c[a] < dims[a] as i32) && filled(c[0], c[1], c[2])
    };
    let mut index: HashMap<[i32; 3], u32> = HashMap::new();
    let mut mesh = Mesh::default();
    let mut vertex = |l: [i32; 3], mesh: &mut Mesh| {
        *index.entry(l).or_insert_with(|| {
            mesh.positions
                .push(Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32) * h);
            mesh.positions.len() as u32 - 1
        })
    };
    for i in 0..dims[0] as i32 {
        for j in 0..dims[1] as i32 {
            for k in 0..dims[2] as i32 {
                let c = [i, j, k];
                if !inside(c) {
                    continue;
                }
                for a in 0..3 {
                    for s in [-1, 1] {
                        let mut nb = c;
                        nb[a] += s;
                        if inside(nb) {
                            continue;
                        }
                        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
                        let corner = |du: i32, dv: i32| {
                            let mut l = c;
                            l[a] += (s + 1) / 2;
                            l[u] += du;
                            l[v] += dv;
                            l
                        };
                        // (u, v) counter-clockwise about +a; reversed for the −a face.
                        let mut q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]
                            .map(|l| vertex(l, &mut mesh));
                        if s < 0 {
                            q.reverse();
                        }
                        mesh.triangles.push([q[0], q[1], q[2]]);
                        mesh.triangles.push([q[0], q[2], q[3]]);
                    }
                }
            }
        }
    }
    mesh
}

/// A prism of height `h` over a 24-gon of radius 10 whose vertex 2 is pulled in to radius 9.25,
/// just inside the chord from vertex 0 to vertex 3 (at 9.32 in that direction): the outline is
/// non-convex there. The bottom is a fan from the centre (correct), the top a fan from vertex 0,
/// whose triangle (0, 2, 3) turns over and overlaps (0, 3, 4) in the plane, and (0, 3, 4)
/// pokes 0.07 mm out through the side walls: the vase's top in small (the repair and remesh
/// tests of folded flat faces).
pub fn prism_with_folded_top(h: f32) -> Mesh {
    let n = 24u32;
    let outline: Vec<Vec3> = (0..n)
        .map(|i| {
            let a = i as f32 * std::f32::consts::TAU / n as f32;
            let r = if i == 2 { 9.25 } else { 10.0 };
            Vec3::new(r * a.cos(), r * a.sin(), 0.0)
        })
        .collect();
    let mut positions: Vec<Vec3> = outline.clone(); // bottom ring 0..n
    positions.extend(outline.iter().map(|p| *p + Vec3::Z * h)); // top ring n..2n
    positions.push(Vec3::ZERO); // bottom centre
    let c = 2 * n;
    let mut tris = Vec::new();
    for i in 0..n {
        let j = (i + 1) % n;
        tris.push([c, j, i]);
        tris.push([i, j, n + j]);
        tris.push([i, n + j, n + i]);
    }
    for i in 1..n - 1 {
        tris.push([n, n + i, n + i + 1]);
    }
    Mesh::new(positions, tris)
}

/// `m` turned by `rx` then `ry` degrees about the x and y axes through the origin, in `f64` and
/// rounded to `f32` as a CAD export of the turned part would be: a face that was exactly planar
/// is then planar only to within the rounding (the turned-part tests of repair and remesh).
pub fn turned(m: &Mesh, rx: f64, ry: f64) -> Mesh {
    let (sx, cx) = rx.to_radians().sin_cos();
    let (sy, cy) = ry.to_radians().sin_cos();
    let positions = m
        .positions
        .iter()
        .map(|p| {
            let p = p.as_dvec3();
            let (y, z) = (cx * p.y - sx * p.z, sx * p.y + cx * p.z);
            let (x, z) = (cy * p.x + sy * z, -sy * p.x + cy * z);
            Vec3::new(x as f32, y as f32, z as f32)
        })
        .collect();
    Mesh::new(positions, m.triangles.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn directed_edges_unique_and_paired(m: &Mesh) -> bool {
        let mut edges = std::collections::HashSet::new();
        for t in &m.triangles {
            for k in 0..3 {
                if !edges.insert((t[k], t[(k + 1) % 3])) {
                    return false;
                }
            }
        }
        edges.iter().all(|&(a, b)| edges.contains(&(b, a)))
    }

    #[test]
    fn study_cube_has_1452_triangles_and_is_closed() {
        let m = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        assert_eq!(m.triangle_count(), 1452);
        assert_eq!(m.vertex_count(), 6 * 11 * 11 + 2);
        assert!(directed_edges_unique_and_paired(&m));
        assert!((m.signed_volume() - 8000.0).abs() < 1e-6);
    }

    #[test]
    fn sphere_and_cylinder_are_closed_and_outward() {
        let s = uv_sphere(Vec3::ZERO, 15.0, 32, 16);
        assert!(directed_edges_unique_and_paired(&s));
        assert!(s.signed_volume() > 0.9 * 4.0 / 3.0 * std::f64::consts::PI * 15f64.powi(3));
        let c = cylinder(10.0, 30.0, 48, 3);
        assert!(directed_edges_unique_and_paired(&c));
        let exact = std::f64::consts::PI * 100.0 * 30.0;
        assert!(c.signed_volume() > 0.98 * exact && c.signed_volume() < exact);
    }

    #[test]
    fn plate_faces_up() {
        let p = grid_plate(10.0, 4);
        assert_eq!(p.triangle_count(), 32);
        assert!((0..p.triangle_count()).all(|t| p.triangle_normal_f64(t).z > 0.0));
    }
}
