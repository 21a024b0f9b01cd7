//! solidtex repair of real-world input.
//!
//! [`repair`] takes a [`Mesh`] as read from an STL file and either returns a closed, manifold,
//! consistently and outwardly oriented mesh without degenerate or duplicate triangles, with a
//! [`RepairReport`] of exactly what changed, or refuses with a [`RepairError`] that names the
//! defect and where it is (vertex indices of the input and coordinates).
//!
//! The passes, in order (each a function of its own module):
//! 1. weld bit-identical vertices ([`clean`]);
//! 2. delete triangles that repeat a vertex ([`clean`]);
//! 3. delete duplicate triangles ([`clean`]), keeping one of a facet and its reversed copy
//!    where the surface around needs it;
//!    3b. merge near-duplicate vertices on open edges, within `weld_boundary_tolerance`
//!    ([`weld`]), which zips the slits unwelded copies leave;
//! 4. build the half-edge table, refusing non-manifold edges ([`table`]);
//! 5. make each shell's winding consistent ([`orient`]), then refuse non-manifold vertices;
//! 6. remove zero-area triangles by edge collapses and flips ([`degenerate`]);
//! 7. refuse open shells that lie wholly in one plane (a single facet, a surface body: no fill
//!    makes them solid), fill the holes within the size limits ([`holes`], [`triangulate`],
//!    [`refine`]), then clean the patches once more with pass 6;
//! 8. turn each shell outward by its nesting ([`orient`]: a cavity or a solid inside another is
//!    kept, an odd-depth shell is reversed only with its container);
//! 9. find intersecting triangles (exact test of `solidtex_mesh::intersect`, the count capped
//!    like `check`'s: [`pairs`]) and folds of flat faces ([`flat`]: one triangle turned over
//!    onto its neighbour in a plane, which the exact test sees or not depending on how the
//!    rounding of a turned part fell) and, within a bounded change of shape, cut them out with
//!    a ring of neighbours and re-fill the holes ([`untangle`], after MeshFix), refusing what is
//!    left; drop unreferenced vertices.
//!
//! What is refused rather than repaired, and why, is described in `docs/repair.md`.
//!
//! ```
//! use solidtex_mesh::{NoProgress, Vec3, primitives};
//! use solidtex_repair::{RepairParams, repair};
//!
//! // A 20 mm cube (2.5 mm cells) with one facet missing and another one flipped.
//! let mut mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 8);
//! mesh.triangles.remove(10);
//! mesh.triangles[20].swap(1, 2);
//! let (fixed, report) = repair(&mesh, &RepairParams::default(), &NoProgress).unwrap();
//! assert_eq!(report.holes_filled.len(), 1);
//! assert_eq!(report.flipped_faces, 1);
//! assert!((fixed.signed_volume() - 8000.0).abs() < 1e-3);
//! ```

mod clean;
mod degenerate;
mod flat;
mod holes;
mod orient;
mod pairs;
pub mod params;
mod refine;
pub mod report;
mod table;
mod triangulate;
mod untangle;
mod weld;

use glam::Vec3;
use solidtex_mesh::params::Validate;
use solidtex_mesh::{Mesh, Progress};

pub use params::RepairParams;
pub use report::{FilledHole, RepairError, RepairReport, SelfIntersectionRemoval};

use degenerate::Rule;
use table::{NONE, Table};

/// Repairs `mesh` as far as `params` allow; see the crate documentation for the passes.
pub fn repair(
    mesh: &Mesh,
    params: &RepairParams,
    progress: &dyn Progress,
) -> Result<(Mesh, RepairReport), RepairError> {
    params.validate()?;
    check_input(mesh)?;
    let mut report = RepairReport {
        triangles_in: mesh.triangle_count(),
        vertices_in: mesh.vertex_count(),
        volume_in: mesh.signed_volume(),
        ..RepairReport::default()
    };
    let mut positions = mesh.positions.clone();
    let mut tris = mesh.triangles.clone();

    progress.phase("repair: weld and clean", None);
    if params.weld {
        report.vertices_welded = clean::weld_identical(&positions, &mut tris);
    }
    let rule = degeneracy_rule(&positions, &tris, params);
    if let Some(t) = tris
        .iter()
        .find(|t| clean::repeats_vertex(t))
        .filter(|_| !params.remove_degenerate)
    {
        return Err(unresolved(
            &positions,
            *t,
            tris.iter().filter(|t| clean::repeats_vertex(t)).count(),
        ));
    }
    report.repeated_vertex_triangles = clean::drop_repeated_vertex(&mut tris);
    let all_zero_area = || {
        tris.iter()
            .all(|t| degenerate::is_degenerate(&positions, *t, rule))
    };
    if !mesh.triangles.is_empty() && (tris.is_empty() || all_zero_area()) {
        return Err(RepairError::NothingLeft {
            triangles: mesh.triangle_count(),
        });
    }
    if params.remove_duplicates {
        let d = clean::drop_duplicates(&mut tris);
        report.duplicates_removed = d.removed;
        report.opposite_duplicates_kept = d.opposite_kept;
    }
    // The weld's tolerance in mm, and the ratio it comes from (for the crack message).
    let weld_tolerance = if params.weld {
        (
            params.weld_boundary_tolerance * bounding_diagonal(&positions, &tris),
            params.weld_boundary_tolerance,
        )
    } else {
        (0.0, 0.0)
    };
    if weld_tolerance.0 > 0.0 {
        let w = weld::weld_boundary(&positions, &mut tris, weld_tolerance.0, rule.area2_eps);
        report.boundary_vertices_welded = w.merged;
        report.max_boundary_weld_distance = w.max_distance;
    }
    report.zero_area_triangles = tris
        .iter()
        .filter(|t| degenerate::is_degenerate(&positions, **t, rule))
        .count();

    progress.phase("repair: edge table", None);
    let mut table = build_table(tris, &positions)?;
    progress.phase("repair: orientation", None);
    table = unify_orientation(table, &positions, params, &mut report)?;
    progress.phase("repair: vertex fans", None);
    if table.non_manifold_vertex().is_some() && params.fill_holes {
        // Holes that touch at a corner make it a bowtie: filled here, before the passes that
        // walk vertex fans, they close it.
        fill_pinched_holes(
            &mut table,
            &mut positions,
            params,
            weld_tolerance,
            &mut report,
        )?;
    }
    if let Some((vertex, fans)) = table.non_manifold_vertex() {
        return Err(RepairError::NonManifoldVertex {
            vertex,
            position: positions[vertex as usize],
            fans,
            open_edges: table.open_edges_at(vertex),
        });
    }

    progress.phase(
        "repair: degenerate triangles",
        Some(report.zero_area_triangles as u64),
    );
    if params.remove_degenerate {
        // A degenerate triangle on a hole's rim may need the patch to flip against: with
        // filling on, those wait for the second run of this pass.
        remove_degenerate(&mut table, &positions, rule, params.fill_holes, &mut report)?;
    }

    progress.phase("repair: holes", None);
    let loops = holes::boundary_loops(&table);
    if params.fill_holes && !loops.is_empty() {
        holes::refuse_flat_sheets(&table, &positions, &loops)?;
        holes::check_limits(
            &positions,
            &loops,
            params.max_hole_edges,
            params.max_hole_diameter,
            weld_tolerance,
        )?;
        let mut patches = Vec::new();
        let filled = holes::fill(
            &table,
            &loops,
            &mut positions,
            &mut patches,
            params.refine_holes,
        )?;
        report.holes_filled.extend(filled);
        table
            .append(&patches, positions.len())
            .map_err(|e| nm(&positions, e))?;
        if params.remove_degenerate {
            remove_degenerate(&mut table, &positions, rule, false, &mut report)?;
        }
        if let Some(e) = open_edge(&table, &positions) {
            return Err(e);
        }
    }

    progress.phase("repair: outward shells", None);
    let shells = orient::shells(&table, &positions);
    report.shells = shells.len();
    if params.orient {
        // Reverses whole shells in place; the twin links are not needed after this.
        let (reversed, cavities) = orient::make_outward(&shells, &mut table.tris, &positions);
        report.shells_reoriented = reversed;
        for c in cavities {
            // Nested shells are ambiguous in STL; say what was chosen.
            report.warnings.push(format!(
                "a shell of {:.3} mm³ near ({:.3}, {:.3}, {:.3}) faced outwards inside a shell \
                 that was inside out: it was reversed with it, into a cavity (the signed volume \
                 drops by {:.3} mm³); if it is meant as solid, fix the orientation in CAD or set \
                 `orient` off",
                c.volume,
                c.at.x,
                c.at.y,
                c.at.z,
                2.0 * c.volume
            ));
        }
    }
    let mut tris = table.live_triangles();

    progress.phase("repair: self-intersections", None);
    // The mesh as it stands before the removal: scanned for pairs, then for folds.
    let scanned = Mesh::new(positions.clone(), tris.clone());
    let mut pairs = match pairs::scan(&scanned) {
        pairs::Pairs::All(pairs) => pairs,
        pairs::Pairs::Capped {
            first: [i, j],
            between_shells,
        } => {
            let (first, second) = (tris[i as usize], tris[j as usize]);
            let error = RepairError::TooManySelfIntersections {
                at_least: pairs::LIMIT,
                triangles_in: report.triangles_in,
                first,
                second,
                position: first.iter().map(|&v| positions[v as usize]).sum::<Vec3>() / 3.0,
                shells_hint: if between_shells {
                    " (between two different shells: overlapping solids need a boolean union, \
                     which repair does not do)"
                } else {
                    ""
                },
            };
            if params.refuse_self_intersections {
                return Err(error);
            }
            // Kept as they are, counted as at least the cap.
            report.self_intersecting_pairs_capped = true;
            if params.remove_self_intersections {
                report.self_intersections_kept_because = Some(error.to_string());
            }
            Vec::new()
        }
    };
    // Folds of flat faces are removed with the pairs: whether the exact test sees one depends on
    // the rounding of a turned part (`flat::folds`).
    let folds = if params.remove_self_intersections && !report.self_intersecting_pairs_capped {
        flat::folds_of(&scanned)
    } else {
        Vec::new()
    };
    if (!pairs.is_empty() || !folds.is_empty()) && params.remove_self_intersections {
        progress.phase(
            "repair: remove self-intersections",
            Some(pairs.len() as u64),
        );
        let mut seeds = pairs.clone();
        seeds.extend(&folds);
        seeds.sort_unstable();
        seeds.dedup();
        // Upright a fold is also an intersecting pair: count only those the exact test missed.
        let folds_in = seeds.len() - pairs.len();
        // On a copy: with `refuse_self_intersections` off a refusal leaves the surface as it was.
        let removal = |seeds: Vec<[u32; 2]>, folds: bool| {
            let mut new_positions = positions.clone();
            untangle::untangle(
                &mut new_positions,
                tris.clone(),
                seeds,
                rule,
                params.refine_holes,
                params.max_self_intersection_deviation,
                folds,
            )
            .map(|u| (new_positions, u))
        };
        let mut outcome = removal(seeds, true);
        // Where the folds cannot be re-filled (the input's, or ones the patches made on a
        // turned face), the pairs alone may still be removable (session 24's reviews): then
        // the folds left are counted on the result and warned about, as without pairs.
        let mut folds_left = None;
        if outcome.is_err()
            && !pairs.is_empty()
            && let Ok((p, u)) = removal(pairs.clone(), false)
        {
            folds_left = Some(flat::folds_of(&Mesh::new(p.clone(), u.tris.clone())).len());
            outcome = Ok((p, u));
        }
        match outcome {
            Ok((new_positions, u)) => {
                report.self_intersections_removed = Some(SelfIntersectionRemoval {
                    pairs_in: pairs.len(),
                    // Without the folds as seeds, none was removed as one.
                    folds_in: if folds_left.is_some() { 0 } else { folds_in },
                    rounds: u.rounds,
                    triangles_removed: u.triangles_removed,
                    triangles_added: u.triangles_added,
                    holes_filled: u.holes_filled,
                    max_deviation: u.max_deviation,
                    deviation_at: u.deviation_at.to_array(),
                    sample_spacing: u.sample_spacing,
                });
                positions = new_positions;
                tris = u.tris;
                if let Some(left) = folds_left.filter(|&n| n > 0) {
                    report.warnings.push(format!(
                        "{left} folded flat face edge(s) (a triangle turned over onto its \
                         neighbour in one plane) are left: removing them with the {} \
                         intersecting pair(s) was refused, the pairs alone were removed; a \
                         remesh or texture of that face may cross itself there",
                        pairs.len()
                    ));
                }
                // The removal tested its patches; one full scan more makes the verdict of this
                // pass independent of that bookkeeping.
                pairs = solidtex_mesh::intersect::self_intersections(&Mesh::new(
                    positions.clone(),
                    tris.clone(),
                ));
            }
            // Folds alone pass `check` (no exact pair), so they are left with a warning rather
            // than refused.
            Err(e) if pairs.is_empty() => {
                let at = untangle::centroid(&scanned, folds[0][0]);
                report.warnings.push(format!(
                    "{} folded flat face edge(s) (a triangle turned over onto its neighbour in \
                     one plane, e.g. near ({:.3}, {:.3}, {:.3})) were left as they are: {}; a \
                     remesh or texture of that face may cross itself there",
                    folds.len(),
                    at.x,
                    at.y,
                    at.z,
                    with_folds(e, 0, folds_in)
                ));
            }
            Err(e) if params.refuse_self_intersections => {
                return Err(with_folds(e, pairs.len(), folds_in));
            }
            Err(e) => {
                report.self_intersections_kept_because =
                    Some(with_folds(e, pairs.len(), folds_in).to_string());
            }
        }
    }
    report.self_intersecting_pairs = Some(if report.self_intersecting_pairs_capped {
        pairs::LIMIT
    } else {
        pairs.len()
    });
    if let (Some(&[i, j]), true) = (pairs.first(), params.refuse_self_intersections) {
        let (first, second) = (tris[i as usize], tris[j as usize]);
        let position = first.iter().map(|&v| positions[v as usize]).sum::<Vec3>() / 3.0;
        return Err(RepairError::SelfIntersecting {
            pairs: pairs.len(),
            first,
            second,
            position,
        });
    }

    let (out, dropped) = clean::compact(&positions, &tris);
    report.unreferenced_vertices_removed = dropped;
    report.degenerate_removed = report.repeated_vertex_triangles + report.zero_area_triangles;
    report.triangles_out = out.triangle_count();
    report.vertices_out = out.vertex_count();
    report.volume_out = out.signed_volume();
    Ok((out, report))
}

/// A removal error counted as the caller sees it: `pairs` intersecting pairs and `folds` flat
/// folds (the removal itself was given both as one list of seeds).
fn with_folds(e: RepairError, pairs: usize, folds: usize) -> RepairError {
    match e {
        RepairError::SelfIntersectionFixTooLarge {
            deviation,
            limit,
            position,
            rounds,
            ..
        } => RepairError::SelfIntersectionFixTooLarge {
            pairs,
            folds,
            deviation,
            limit,
            position,
            rounds,
        },
        RepairError::SelfIntersectionUnresolved {
            left,
            rounds,
            position,
            reason,
            ..
        } => RepairError::SelfIntersectionUnresolved {
            pairs,
            folds,
            left,
            rounds,
            position,
            reason,
        },
        e => e,
    }
}

/// Indices in range, finite coordinates and a plausible size, before anything else looks at the
/// mesh.
/// Fills the holes that touch another at a corner (see [`holes::pinched_loops`]), within the
/// same limits as the hole pass. What stays a bowtie after this is refused by the caller.
fn fill_pinched_holes(
    table: &mut Table,
    positions: &mut Vec<Vec3>,
    params: &RepairParams,
    weld_tolerance: (f64, f64),
    report: &mut RepairReport,
) -> Result<(), RepairError> {
    let loops = holes::pinched_loops(table);
    if loops.is_empty() {
        return Ok(());
    }
    holes::check_limits(
        positions,
        &loops,
        params.max_hole_edges,
        params.max_hole_diameter,
        weld_tolerance,
    )?;
    let mut patches = Vec::new();
    let filled = holes::fill(table, &loops, positions, &mut patches, params.refine_holes)?;
    report.holes_filled.extend(filled);
    table
        .append(&patches, positions.len())
        .map_err(|e| nm(positions, e))
}

fn check_input(mesh: &Mesh) -> Result<(), RepairError> {
    let n = mesh.positions.len();
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&v| v as usize >= n) {
            return Err(RepairError::IndexOutOfRange {
                triangle,
                index,
                vertex_count: n,
            });
        }
    }
    if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(RepairError::NonFinite {
            vertex: v as u32,
            position: mesh.positions[v],
        });
    }
    if let Some(e) = solidtex_mesh::extent::implausible_extent(mesh) {
        return Err(RepairError::ImplausibleExtent(e));
    }
    Ok(())
}

/// The degeneracy rule of the check (`solidtex_mesh::topology::degenerate_area_threshold`, with
/// this stage's ratio): area at most `ratio · d²`, `d` the bounding-box diagonal of the
/// referenced vertices. Twice the area is compared (|cross product|), with a margin of 2 so that
/// the check's own rounding never finds one that this pass let through.
fn degeneracy_rule(positions: &[Vec3], tris: &[[u32; 3]], params: &RepairParams) -> Rule {
    let area = solidtex_mesh::topology::degenerate_area_threshold(
        positions,
        tris,
        params.degenerate_area_ratio,
    );
    Rule {
        area2_eps: 2.0 * 2.0 * area,
        collapse_length: params.collapse_length as f64,
    }
}

/// Bounding-box diagonal of the referenced vertices (mm), the scale of the boundary weld.
fn bounding_diagonal(positions: &[Vec3], tris: &[[u32; 3]]) -> f64 {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &v in tris.iter().flatten() {
        lo = lo.min(positions[v as usize]);
        hi = hi.max(positions[v as usize]);
    }
    if lo.x > hi.x {
        0.0
    } else {
        lo.as_dvec3().distance(hi.as_dvec3())
    }
}

fn nm(positions: &[Vec3], e: table::NonManifoldEdge) -> RepairError {
    RepairError::NonManifoldEdge {
        a: e.a,
        b: e.b,
        pa: positions[e.a as usize],
        pb: positions[e.b as usize],
        faces: e.faces,
    }
}

fn build_table(tris: Vec<[u32; 3]>, positions: &[Vec3]) -> Result<Table, RepairError> {
    Table::build(tris, positions.len()).map_err(|e| nm(positions, e))
}

fn unresolved(positions: &[Vec3], t: [u32; 3], remaining: usize) -> RepairError {
    let [p0, p1, p2] = t.map(|v| positions[v as usize]);
    let [a, b, c] = [p0, p1, p2].map(Vec3::as_dvec3);
    RepairError::DegenerateUnresolved {
        vertices: t,
        area: 0.5 * (b - a).cross(c - a).length(),
        p0,
        p1,
        p2,
        remaining,
    }
}

/// Pass 5: consistent winding per shell (or, with `orient` off, a refusal if it is not).
fn unify_orientation(
    table: Table,
    positions: &[Vec3],
    params: &RepairParams,
    report: &mut RepairReport,
) -> Result<Table, RepairError> {
    let edge = |a: u32, b: u32| (a, b, positions[a as usize], positions[b as usize]);
    if !params.orient {
        let bad = (0..table.twin.len() as u32)
            .find(|&h| table.twin(h) != NONE && table.origin(h) == table.origin(table.twin(h)));
        return match bad {
            None => Ok(table),
            Some(h) => {
                let (a, b, pa, pb) = edge(table.origin(h), table.dest(h));
                Err(RepairError::InconsistentOrientation { a, b, pa, pb })
            }
        };
    }
    let mut table = table;
    match orient::unify(&mut table) {
        Err((a, b)) => {
            let (a, b, pa, pb) = edge(a, b);
            Err(RepairError::NonOrientable { a, b, pa, pb })
        }
        Ok(flipped) => {
            report.flipped_faces = flipped;
            Ok(table)
        }
    }
}

/// Pass 6, refusing what it cannot remove (except, with `defer_rim`, triangles on a boundary).
fn remove_degenerate(
    table: &mut Table,
    positions: &[Vec3],
    rule: Rule,
    defer_rim: bool,
    report: &mut RepairReport,
) -> Result<(), RepairError> {
    let (stats, mut left) = degenerate::remove_zero_area(table, positions, rule);
    report.edges_collapsed += stats.collapsed;
    report.triangles_removed_by_collapses += stats.collapse_removed;
    report.edges_flipped += stats.flipped;
    report.max_collapse_length = report.max_collapse_length.max(stats.max_collapse_length);
    if defer_rim {
        left.retain(|&t| (0..3).all(|k| table.twin(3 * t + k) != NONE));
    }
    match left.first() {
        None => Ok(()),
        Some(&t) => Err(unresolved(positions, table.tris[t as usize], left.len())),
    }
}

/// The first boundary edge left, as an error.
fn open_edge(table: &Table, positions: &[Vec3]) -> Option<RepairError> {
    let open: Vec<u32> = (0..table.twin.len() as u32)
        .filter(|&h| table.alive[(h / 3) as usize] && table.twin(h) == NONE)
        .collect();
    let &h = open.first()?;
    let (a, b) = (table.origin(h), table.dest(h));
    Some(RepairError::OpenShell {
        a,
        b,
        pa: positions[a as usize],
        pb: positions[b as usize],
        open_edges: open.len(),
    })
}
