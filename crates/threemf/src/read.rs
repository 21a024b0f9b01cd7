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
use crate::parse::Object;
use crate::parse::{Part, Reference, parse_model};
use crate::{MAX_NESTING, MAX_TRIANGLES, MAX_VERTICES, MODEL_PART, MODEL_RELATIONSHIP_TYPE};

/// What [`read_3mf_reported`] read besides the mesh: what it left out, so a caller can say so
/// (a part marked `support`, `surface` or `other` by mistake would otherwise vanish without a word).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadReport {
    /// Instances of objects of a type other than `model` (`solidsupport`, `support`,
    /// `surface`, `other`) that the build refers to (directly or
    /// as components), each counted once per reference.
    pub left_out_objects: u64,
    /// Triangles of those instances' own meshes.
    pub left_out_triangles: u64,
}

/// Reads the printable model of a 3MF file as one mesh in millimetres: every build item's
/// objects and components, transforms applied, merged (see the crate documentation).
pub fn read_3mf(path: &Path) -> Result<Mesh, ThreeMfError> {
    read_3mf_reported(path).map(|(mesh, _)| mesh)
}

/// Like [`read_3mf`] from any seekable reader; errors name the file as `<reader>`.
pub fn read_3mf_from<R: Read + Seek>(reader: R) -> Result<Mesh, ThreeMfError> {
    read_3mf_from_reported(reader).map(|(mesh, _)| mesh)
}

/// [`read_3mf`], also saying what was left out.
pub fn read_3mf_reported(path: &Path) -> Result<(Mesh, ReadReport), ThreeMfError> {
    let file = File::open(path).map_err(|e| ThreeMfError::new(path, e))?;
    read_package(BufReader::with_capacity(1 << 16, file))
        .map_err(|kind| ThreeMfError::new(path, kind))
}

/// [`read_3mf_from`], also saying what was left out.
pub fn read_3mf_from_reported<R: Read + Seek>(
    reader: R,
) -> Result<(Mesh, ReadReport), ThreeMfError> {
    read_package(reader).map_err(|kind| ThreeMfError::new("<reader>", kind))
}

fn read_package<R: Read + Seek>(reader: R) -> Result<(Mesh, ReadReport), ErrorKind> {
    let mut zip = ZipArchive::new(reader)?;
    let root = root_model_part(&mut zip)?;
    let parts = load_parts(&mut zip, &root)?;
    let root_part = &parts[&root];
    if root_part.build.is_empty() {
        return Err(ErrorKind::EmptyBuild);
    }
    let unit = root_part.unit_scale;
    let to_mm = (unit != 1.0).then(|| DAffine3::from_scale(glam::DVec3::splat(unit)));
    let mut total = Expansion::default();
    let mut memo = HashMap::new();
    for item in &root_part.build {
        total.add(expansion(&parts, &root, item, &mut memo)?);
    }
    if total.triangles > MAX_TRIANGLES || total.vertices > MAX_VERTICES {
        return Err(ErrorKind::TooLarge {
            triangles: total.triangles,
            vertices: total.vertices,
            depth: total.depth,
            max_triangles: MAX_TRIANGLES,
            max_vertices: MAX_VERTICES,
        });
    }
    let mut mesh = Mesh::default();
    // Within the limits just checked, so the casts are exact.
    mesh.positions.reserve_exact(total.vertices as usize);
    mesh.triangles.reserve_exact(total.triangles as usize);
    for item in &root_part.build {
        instantiate(
            &parts,
            &root,
            item,
            compose(to_mm, item.transform),
            &mut mesh,
        )?;
    }
    let report = ReadReport {
        left_out_objects: total.left_out_objects,
        left_out_triangles: total.left_out_triangles,
    };
    Ok((mesh, report))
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

/// What an object instantiates: its own mesh and every component's, once per reference.
#[derive(Debug, Default, Clone, Copy)]
struct Expansion {
    triangles: u64,
    vertices: u64,
    /// Levels of components below the object (0 for a plain mesh).
    depth: u64,
    /// Instances of objects that are not the part (not of type `model`) met, and their own
    /// triangles.
    left_out_objects: u64,
    left_out_triangles: u64,
}

impl Expansion {
    /// The object's own mesh, before its components are added; nothing for an object that is
    /// not printed (its components are not instantiated either).
    fn own(object: &Object) -> Self {
        if !object.printable {
            return Expansion {
                left_out_objects: 1,
                left_out_triangles: object.triangles.len() as u64,
                ..Expansion::default()
            };
        }
        Expansion {
            triangles: object.triangles.len() as u64,
            vertices: object.positions.len() as u64,
            ..Expansion::default()
        }
    }

    /// Adds an instance of `other` (as a sibling: the depths do not add up). Saturating: the
    /// counts are only compared with the limits.
    fn add(&mut self, other: Expansion) {
        self.triangles = self.triangles.saturating_add(other.triangles);
        self.vertices = self.vertices.saturating_add(other.vertices);
        self.depth = self.depth.max(other.depth);
        self.left_out_objects = self.left_out_objects.saturating_add(other.left_out_objects);
        self.left_out_triangles = self
            .left_out_triangles
            .saturating_add(other.left_out_triangles);
    }
}

/// The object a build item or component refers to, and the part it is in.
fn resolve<'a>(
    parts: &'a HashMap<String, Part>,
    part: &'a str,
    referrer: &dyn Fn() -> String,
    r: &'a Reference,
) -> Result<(&'a str, &'a Object), ErrorKind> {
    let part = r.path.as_deref().unwrap_or(part);
    let object = parts[part]
        .objects
        .get(&r.object)
        .ok_or_else(|| ErrorKind::UnknownObject {
            part: part.to_owned(),
            referrer: referrer(),
            object: r.object,
        })?;
    Ok((part, object))
}

/// What build item `item` of part `root` expands to, counted without building it: a
/// depth-first walk of the component graph with an explicit stack (no recursion, whatever the
/// nesting), each object counted once (`memo`) however many times it is referenced, so a
/// file of nested components that describes 10¹⁰ triangles costs microseconds. Finds the
/// errors that instantiation would (unknown objects, cycles) before anything is allocated.
fn expansion<'a>(
    parts: &'a HashMap<String, Part>,
    root: &'a str,
    item: &'a Reference,
    memo: &mut HashMap<(&'a str, u64), Option<Expansion>>,
) -> Result<Expansion, ErrorKind> {
    struct Frame<'a> {
        part: &'a str,
        id: u64,
        object: &'a Object,
        next: usize,
        sum: Expansion,
    }
    let (part, object) = resolve(parts, root, &|| "build item".to_owned(), item)?;
    if let Some(&Some(done)) = memo.get(&(part, item.object)) {
        return Ok(done);
    }
    // `None` in `memo`: on the current path, so meeting it again is a cycle.
    memo.insert((part, item.object), None);
    let mut path = vec![Frame {
        part,
        id: item.object,
        object,
        next: 0,
        sum: Expansion::own(object),
    }];
    loop {
        let top = path.last_mut().expect("the item's frame is popped last");
        let component = if top.object.printable {
            top.object.components.get(top.next)
        } else {
            None
        };
        if let Some(c) = component {
            top.next += 1;
            let id = top.id;
            let referrer = || format!("a component of object {id}");
            let (part, object) = resolve(parts, top.part, &referrer, c)?;
            match memo.get(&(part, c.object)) {
                Some(Some(done)) => top.sum.add(Expansion {
                    depth: done.depth + 1,
                    ..*done
                }),
                Some(None) => {
                    return Err(ErrorKind::ComponentCycle {
                        part: part.to_owned(),
                        object: c.object,
                    });
                }
                None => {
                    if path.len() as u64 > MAX_NESTING {
                        return Err(ErrorKind::TooDeep {
                            part: part.to_owned(),
                            object: c.object,
                            max: MAX_NESTING,
                        });
                    }
                    memo.insert((part, c.object), None);
                    path.push(Frame {
                        part,
                        id: c.object,
                        object,
                        next: 0,
                        sum: Expansion::own(object),
                    });
                }
            }
        } else {
            let done = path.pop().expect("not empty in the loop");
            memo.insert((done.part, done.id), Some(done.sum));
            match path.last_mut() {
                Some(parent) => parent.sum.add(Expansion {
                    depth: done.sum.depth + 1,
                    ..done.sum
                }),
                None => return Ok(done.sum),
            }
        }
    }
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
/// [`expansion`] has checked the references and the nesting (no cycle, at most
/// [`MAX_NESTING`] levels) and that the result fits the limits.
fn instantiate(
    parts: &HashMap<String, Part>,
    part: &str,
    r: &Reference,
    transform: Option<DAffine3>,
    mesh: &mut Mesh,
) -> Result<(), ErrorKind> {
    let (part, object) = resolve(parts, part, &|| "build item".to_owned(), r)?;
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
    for c in &object.components {
        instantiate(parts, part, c, compose(transform, c.transform), mesh)?;
    }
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
