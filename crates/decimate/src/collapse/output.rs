//! The loop's result as a mesh, with the seeds of the final measure.

use super::Decimator;
use crate::measure::Seeds;
use crate::table::NONE;
use solidtex_mesh::Mesh;

impl Decimator<'_> {
    /// The live triangles as a mesh (in table order, vertices numbered by first use), and for
    /// the measure: the output triangle each input vertex is tracked on, an input triangle
    /// near each output vertex and triangle, and the output's edge twins.
    pub(super) fn output(&self) -> (Mesh, Seeds) {
        let nt = self.t.vert.len() / 3;
        let mut face_id = vec![NONE; nt];
        let mut vertex_id = vec![NONE; self.pos.len()];
        let mut mesh = Mesh::default();
        let mut vertex_anchor = Vec::new();
        for (t, id) in face_id.iter_mut().enumerate() {
            if !self.t.alive(t as u32) {
                continue;
            }
            *id = mesh.triangles.len() as u32;
            let tri = [0, 1, 2].map(|k| {
                let v = self.t.vert[3 * t + k] as usize;
                if vertex_id[v] == NONE {
                    vertex_id[v] = mesh.positions.len() as u32;
                    mesh.positions.push(self.pos[v]);
                    vertex_anchor.push(self.anchor[v]);
                }
                vertex_id[v]
            });
            mesh.triangles.push(tri);
        }
        let nv_in = self.input.positions.len();
        let mut vertex_face = vec![NONE; nv_in];
        let mut face_anchor = vec![NONE; mesh.triangles.len()];
        let mut opp = vec![NONE; 3 * mesh.triangles.len()];
        for t in 0..nt {
            let f = face_id[t];
            if f == NONE {
                continue;
            }
            for k in 0..3 {
                let o = self.t.opp[3 * t + k];
                if o != NONE {
                    opp[3 * f as usize + k] = 3 * face_id[(o / 3) as usize] + o % 3;
                }
            }
            let mut pt = self.head[t];
            while pt != NONE {
                // Vertex samples only (edge midpoints follow them in the sample list).
                if (pt as usize) < nv_in {
                    vertex_face[pt as usize] = f;
                    if face_anchor[f as usize] == NONE {
                        face_anchor[f as usize] = self.in_out_face(pt);
                    }
                }
                pt = self.sample[pt as usize].next;
            }
            if face_anchor[f as usize] == NONE {
                face_anchor[f as usize] = self.anchor[self.t.vert[3 * t] as usize];
            }
        }
        let seeds = Seeds {
            vertex_face,
            vertex_anchor,
            face_anchor,
            opp,
        };
        (mesh, seeds)
    }

    /// An input triangle of input vertex `v`.
    fn in_out_face(&self, v: u32) -> u32 {
        let h = self.in_table_out[v as usize];
        if h == NONE { NONE } else { h / 3 }
    }
}
