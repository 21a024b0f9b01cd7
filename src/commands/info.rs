//! `solidtex info FILE [--json]`: what the mesh is, without a verdict.

use serde::Serialize;
use solidtex_mesh::extent::{fmt_mm, implausible_extent, small_extent_warning, tiny_extent};
use solidtex_mesh::stats::{AngleStats, EdgeStats, angle_stats, edge_length_stats};
use solidtex_mesh::topology::analyze;
use solidtex_pipeline::MeshSummary;
use solidtex_pipeline::summary::BoxSummary;

use std::path::Path;

use super::Outcome;
use crate::cli::InfoArgs;
use crate::mesh_io::{MeshFormat, display_name, read_mesh_with_format};
use crate::ui;

/// The `--json` object. Keys are stable: add, never rename.
#[derive(Serialize)]
struct InfoJson {
    file: String,
    format: MeshFormat,
    bytes: u64,
    triangles: usize,
    vertices: usize,
    edges: usize,
    bbox: BoxSummary,
    area_mm2: f64,
    volume_mm3: f64,
    components: usize,
    watertight: bool,
    edge_manifold: bool,
    vertex_manifold: bool,
    consistently_oriented: bool,
    outward: bool,
    open_edges: usize,
    non_manifold_edges: usize,
    non_manifold_vertices: usize,
    inconsistent_edges: usize,
    degenerate_triangles: usize,
    duplicate_triangles: usize,
    unreferenced_vertices: usize,
    euler_characteristic: i64,
    edge_length: EdgeStats,
    angles: AngleStats,
    /// What makes the numbers above doubtful (a part larger than any printer: a corrupt
    /// coordinate or the wrong units), also printed as `warning:` lines.
    warnings: Vec<String>,
}

pub fn run(args: &InfoArgs) -> anyhow::Result<Outcome> {
    let (mesh, format, bytes) = read_mesh_with_format(&args.file)?;
    let topo = analyze(&mesh);
    let summary = MeshSummary::of(&mesh);
    let info = InfoJson {
        file: args.file.display().to_string(),
        format,
        bytes,
        triangles: topo.triangles,
        vertices: topo.vertices,
        edges: topo.edges,
        bbox: summary.bbox,
        area_mm2: summary.area_mm2,
        volume_mm3: summary.volume_mm3,
        components: topo.components,
        watertight: topo.watertight,
        edge_manifold: topo.edge_manifold,
        vertex_manifold: topo.vertex_manifold,
        consistently_oriented: topo.consistently_oriented,
        outward: summary.volume_mm3 > 0.0,
        open_edges: topo.open_edges,
        non_manifold_edges: topo.non_manifold_edges,
        non_manifold_vertices: topo.non_manifold_vertices,
        inconsistent_edges: topo.inconsistent_edges,
        degenerate_triangles: topo.degenerate_triangles,
        duplicate_triangles: topo.duplicate_triangles,
        unreferenced_vertices: topo.unreferenced_vertices,
        euler_characteristic: topo.euler_characteristic,
        edge_length: edge_length_stats(&mesh),
        angles: angle_stats(&mesh),
        warnings: implausible_extent(&mesh)
            .map(|e| e.to_string())
            .into_iter()
            .chain(tiny_extent(&mesh).map(|e| e.to_string()))
            .chain(small_extent_warning(&mesh))
            .collect(),
    };
    if args.json {
        ui::out(&serde_json::to_string_pretty(&info)?)?;
    } else {
        ui::out(&text(&info))?;
        for w in &info.warnings {
            ui::warning(w);
        }
    }
    Ok(Outcome::Success)
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn text(i: &InfoJson) -> String {
    // Plain figures for any real part; a corrupt 1e30 coordinate in scientific notation, not
    // 31 digits.
    let [sx, sy, sz] = i.bbox.size.map(fmt_mm);
    let [x0, y0, z0] = i.bbox.min.map(fmt_mm);
    let [x1, y1, z1] = i.bbox.max.map(fmt_mm);
    let big = |x: f64| {
        if x.abs() < 1e15 {
            format!("{x:.4}")
        } else {
            format!("{x:.3e}")
        }
    };
    let format = i.format.label();
    let winding = if i.consistently_oriented {
        if i.outward {
            "consistent, outward"
        } else {
            "consistent, inward (negative volume)"
        }
    } else {
        "inconsistent"
    };
    let e = &i.edge_length;
    let a = &i.angles;
    [
        format!(
            "file                   {} ({format}, {} bytes)",
            display_name(Path::new(&i.file)),
            i.bytes
        ),
        format!("triangles              {}", i.triangles),
        format!("vertices (welded)      {}", i.vertices),
        format!("bounding box           [{x0}, {y0}, {z0}] .. [{x1}, {y1}, {z1}] mm"),
        format!("size                   {sx} × {sy} × {sz} mm"),
        format!("area                   {} mm²", big(i.area_mm2)),
        format!("volume                 {} mm³", big(i.volume_mm3)),
        format!("components             {}", i.components),
        format!("watertight             {}", yes_no(i.watertight)),
        format!("open edges             {}", i.open_edges),
        format!("non-manifold edges     {}", i.non_manifold_edges),
        format!("non-manifold vertices  {}", i.non_manifold_vertices),
        format!("degenerate triangles   {}", i.degenerate_triangles),
        format!("duplicate triangles    {}", i.duplicate_triangles),
        format!("winding                {winding}"),
        format!(
            "edge length            min {}  mean {} ± {}  max {} mm ({} edges)",
            fmt_mm(e.min),
            fmt_mm(e.mean),
            fmt_mm(e.std),
            fmt_mm(e.max),
            e.count
        ),
        format!(
            "angles                 min {:.2}°  1st percentile {:.2}°  max {:.2}°",
            a.min, a.p01_min, a.max
        ),
    ]
    .join("\n")
}
