//! 3MF reader: package → root model part → build items instantiated into one mesh.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;

use glam::{DAffine3, Vec3};
use quick_xml::events::Event;
use quick_xml::{Reader, XmlVersion};
use solidtex_mesh::Mesh;
use zip::ZipArchive;

use crate::error::{ErrorKind, ThreeMfError};
use crate::parse::{Part, Reference, parse_model};
use crate::{MODEL_PART, MODEL_RELATIONSHIP_TYPE};

/// Reads the printable model of a 3MF file as one mesh in millimetres: every build item's
/// objects and components, transforms applied, merged (see the crate documentation).
pub fn read_3mf(path: &Path) -> Result<Mesh, ThreeMfError> {
    let file = File::open(path).map_err(|e| ThreeMfError::new(path, e))?;
    read_package(BufReader::with_capacity(1 << 16, file))
        .map_err(|kind| ThreeMfError::new(path, kind))
}

/// Like [`read_3mf`] from any seekable reader; errors name the file as `<reader>`.
pub fn read_3mf_from<R: Read + Seek>(reader: R) -> Result<Mesh, ThreeMfError> {
    read_package(reader).map_err(|kind| ThreeMfError::new("<reader>", kind))
}

fn read_package<R: Read + Seek>(reader: R) -> Result<Mesh, ErrorKind> {
    let mut zip = ZipArchive::new(reader)?;
    let root = root_model_part(&mut zip)?;
    let parts = load_parts(&mut zip, &root)?;
    let root_part = &parts[&root];
    if root_part.build.is_empty() {
        return Err(ErrorKind::EmptyBuild);
    }
    let unit = root_part.unit_scale;
    let to_mm = (unit != 1.0).then(|| DAffine3::from_scale(glam::DVec3::splat(unit)));
    let mut mesh = Mesh::default();
    let mut stack = Vec::new();
    for item in &root_part.build {
        let transform = compose(to_mm, item.transform);
        instantiate(
            &parts,
            &root,
            "build item",
            item,
            transform,
            &mut stack,
            &mut mesh,
        )?;
    }
    Ok(mesh)
}

/// The target of the package's 3D-model relationship, or failing that (packages written by
/// tools that skip the relationships) the conventional `3D/3dmodel.model` or any `*.model`.
fn root_model_part<R: Read + Seek>(zip: &mut ZipArchive<R>) -> Result<String, ErrorKind> {
    if let Some(rels) = find_part(zip, "_rels/.rels") {
        let mut xml = String::new();
        zip.by_name(&rels)?.read_to_string(&mut xml)?;
        if let Some(target) = model_relationship_target(&xml) {
            return find_part(zip, &target).ok_or(ErrorKind::MissingPart(target));
        }
    }
    if let Some(name) = find_part(zip, MODEL_PART) {
        return Ok(name);
    }
    zip.file_names()
        .flatten()
        .find(|n| n.to_ascii_lowercase().ends_with(".model"))
        .map(|n| n.into_owned())
        .ok_or(ErrorKind::NoModelPart)
}

/// The `Target` of the first `Relationship` of the 3D-model type (without its leading `/`).
fn model_relationship_target(rels: &str) -> Option<String> {
    let mut xml = Reader::from_str(rels);
    loop {
        match xml.read_event().ok()? {
            Event::Start(e) | Event::Empty(e) if e.local_name().as_ref() == "Relationship" => {
                let value = |key: &str| {
                    e.attributes()
                        .flatten()
                        .find(|a| a.key.as_ref() == key)
                        .and_then(|a| a.normalized_value(XmlVersion::Implicit1_0).ok())
                        .map(|v| v.into_owned())
                };
                if value("Type").as_deref() == Some(MODEL_RELATIONSHIP_TYPE) {
                    return value("Target").map(|t| t.trim_start_matches('/').to_owned());
                }
            }
            Event::Eof => return None,
            _ => {}
        }
    }
}

/// The archive entry named `name`, compared case-insensitively as OPC part names are.
fn find_part<R: Read + Seek>(zip: &ZipArchive<R>, name: &str) -> Option<String> {
    let name = name.trim_start_matches('/');
    if zip.index_for_name(name).is_some() {
        return Some(name.to_owned());
    }
    zip.file_names()
        .flatten()
        .find(|n| n.eq_ignore_ascii_case(name))
        .map(|n| n.into_owned())
}

/// Parses the root part and, transitively, every part that its items and components name.
fn load_parts<R: Read + Seek>(
    zip: &mut ZipArchive<R>,
    root: &str,
) -> Result<HashMap<String, Part>, ErrorKind> {
    let mut parts = HashMap::new();
    let mut pending = vec![root.to_owned()];
    while let Some(name) = pending.pop() {
        if parts.contains_key(&name) {
            continue;
        }
        let entry = find_part(zip, &name).ok_or_else(|| ErrorKind::MissingPart(name.clone()))?;
        let part = parse_model(
            BufReader::with_capacity(1 << 16, zip.by_name(&entry)?),
            &name,
        )?;
        let refs = part
            .build
            .iter()
            .chain(part.objects.values().flat_map(|o| &o.components));
        pending.extend(refs.filter_map(|r| r.path.clone()));
        parts.insert(name, part);
    }
    Ok(parts)
}

/// `outer ∘ inner`, keeping `None` for the identity.
fn compose(outer: Option<DAffine3>, inner: Option<DAffine3>) -> Option<DAffine3> {
    match (outer, inner) {
        (Some(a), Some(b)) => Some(a * b),
        (a, None) => a,
        (None, b) => b,
    }
}

/// Appends object `r.object` (of part `r.path`, else `part`) and its components to `mesh`.
fn instantiate(
    parts: &HashMap<String, Part>,
    part: &str,
    referrer: &str,
    r: &Reference,
    transform: Option<DAffine3>,
    stack: &mut Vec<(String, u64)>,
    mesh: &mut Mesh,
) -> Result<(), ErrorKind> {
    let part = r.path.as_deref().unwrap_or(part);
    let object = parts[part]
        .objects
        .get(&r.object)
        .ok_or_else(|| ErrorKind::UnknownObject {
            part: part.to_owned(),
            referrer: referrer.to_owned(),
            object: r.object,
        })?;
    if stack.iter().any(|(p, o)| p == part && *o == r.object) {
        return Err(ErrorKind::ComponentCycle {
            part: part.to_owned(),
            object: r.object,
        });
    }
    if !object.printable {
        return Ok(());
    }
    append_mesh(
        mesh,
        &object.positions,
        &object.triangles,
        transform,
        part,
        r.object,
    )?;
    stack.push((part.to_owned(), r.object));
    let referrer = format!("a component of object {}", r.object);
    for c in &object.components {
        instantiate(
            parts,
            part,
            &referrer,
            c,
            compose(transform, c.transform),
            stack,
            mesh,
        )?;
    }
    stack.pop();
    Ok(())
}

/// Appends transformed positions (computed in `f64`) and offset triangles, reversing the winding
/// when the transform mirrors so triangles stay counter-clockwise seen from outside.
fn append_mesh(
    mesh: &mut Mesh,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    transform: Option<DAffine3>,
    part: &str,
    object: u64,
) -> Result<(), ErrorKind> {
    let offset = mesh.positions.len() as u32;
    match transform {
        None => mesh.positions.extend_from_slice(positions),
        Some(t) => {
            for (v, p) in positions.iter().enumerate() {
                let q = t.transform_point3(p.as_dvec3()).as_vec3();
                if !q.is_finite() {
                    let value = q
                        .to_array()
                        .into_iter()
                        .find(|c| !c.is_finite())
                        .unwrap_or(f32::NAN) as f64;
                    return Err(ErrorKind::NonFinite {
                        part: part.to_owned(),
                        object,
                        vertex: v,
                        value,
                    });
                }
                mesh.positions.push(q);
            }
        }
    }
    let mirrored = transform.is_some_and(|t| t.matrix3.determinant() < 0.0);
    mesh.triangles.extend(triangles.iter().map(|t| {
        let t = t.map(|i| i + offset);
        if mirrored { [t[0], t[2], t[1]] } else { t }
    }));
    Ok(())
}
