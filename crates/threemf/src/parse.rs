//! Streaming parser of one 3MF model part into objects and build items.
//!
//! Only elements in the 3MF core namespace are interpreted (resolved through the document's
//! namespace declarations, whatever prefix they use); extension elements and attributes are
//! skipped, as the specification allows for extensions a consumer does not support.

use std::collections::HashMap;
use std::io::BufRead;

use glam::{DAffine3, DVec3, Vec3};
use quick_xml::events::{BytesStart, Event};
use quick_xml::name::{Namespace, ResolveResult};
use quick_xml::{NsReader, XmlVersion};

use crate::CORE_NAMESPACE;
use crate::error::ErrorKind;

/// A parsed model part.
#[derive(Debug, Default)]
pub(crate) struct Part {
    /// Millimetres per model unit.
    pub unit_scale: f64,
    pub objects: HashMap<u64, Object>,
    pub build: Vec<Reference>,
}

/// A resource object: a mesh, components, or (in principle) both.
#[derive(Debug, Default)]
pub(crate) struct Object {
    /// False for `solidsupport`, `support`, `surface` and `other` objects, which are not the part.
    pub printable: bool,
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub components: Vec<Reference>,
}

/// A build item or component: an object (in `path`, another part, if given) and its transform.
#[derive(Debug, Clone)]
pub(crate) struct Reference {
    pub object: u64,
    /// `None` is the identity (kept apart so untransformed coordinates are copied bit for bit).
    pub transform: Option<DAffine3>,
    pub path: Option<String>,
}

/// Element context that decides what a `vertex`, `triangle`, `component` or `item` means.
#[derive(Debug, Default)]
struct Context {
    depth: usize,
    root_seen: bool,
    object: Option<(u64, Object)>,
    in_build: bool,
}

pub(crate) fn parse_model(input: impl BufRead, part: &str) -> Result<Part, ErrorKind> {
    let mut xml = NsReader::from_reader(input);
    xml.config_mut().trim_text(true);
    let mut buf = Vec::with_capacity(1024);
    let mut out = Part {
        unit_scale: 1.0,
        ..Default::default()
    };
    let mut cx = Context::default();
    loop {
        let position = xml.buffer_position();
        let err = |message: String| ErrorKind::Xml {
            part: part.to_owned(),
            position,
            message,
        };
        let (ns, event) = match xml.read_resolved_event_into(&mut buf) {
            Ok(r) => r,
            Err(e) => {
                return Err(ErrorKind::Xml {
                    part: part.to_owned(),
                    position: xml.error_position(),
                    message: e.to_string(),
                });
            }
        };
        let core = matches!(ns, ResolveResult::Bound(Namespace(n)) if n == CORE_NAMESPACE);
        match event {
            Event::Start(e) => {
                cx.depth += 1;
                if core {
                    start_element(&e, &mut cx, &mut out, &err)?;
                } else if !cx.root_seen {
                    return Err(err(root_error(&e)));
                }
            }
            Event::Empty(e) => {
                if core {
                    cx.depth += 1;
                    start_element(&e, &mut cx, &mut out, &err)?;
                    end_element(e.local_name().as_ref(), &mut cx, &mut out, part)?;
                    cx.depth -= 1;
                } else if !cx.root_seen {
                    return Err(err(root_error(&e)));
                }
            }
            Event::End(e) => {
                if core {
                    end_element(e.local_name().as_ref(), &mut cx, &mut out, part)?;
                }
                cx.depth -= 1;
            }
            Event::Eof => {
                if cx.depth > 0 || !cx.root_seen {
                    return Err(err(
                        "unexpected end of the part (unclosed elements or no <model>)".into(),
                    ));
                }
                return Ok(out);
            }
            _ => {}
        }
        buf.clear();
    }
}

fn root_error(e: &BytesStart<'_>) -> String {
    format!(
        "root element <{}> is not a 3MF core <model> (namespace {CORE_NAMESPACE})",
        e.name().as_ref()
    )
}

type ErrFn<'a> = dyn Fn(String) -> ErrorKind + 'a;

fn start_element(
    e: &BytesStart<'_>,
    cx: &mut Context,
    out: &mut Part,
    err: &ErrFn<'_>,
) -> Result<(), ErrorKind> {
    let name = e.local_name();
    if !cx.root_seen {
        if name.as_ref() != "model" || cx.depth != 1 {
            return Err(err(root_error(e)));
        }
        cx.root_seen = true;
        if let Some(unit) = attribute(e, "unit", err)? {
            out.unit_scale = unit_scale(&unit).ok_or(ErrorKind::UnknownUnit(unit))?;
        }
        return Ok(());
    }
    match name.as_ref() {
        "object" => {
            let id = required(e, "id", err)?;
            let id = parse_id(&id, "object id", err)?;
            let kind = attribute(e, "type", err)?;
            // Core specification 1.3's types: only `model` (the default) is the part; a solid
            // support is printed in support material, a surface is open by definition.
            let printable = !matches!(
                kind.as_deref(),
                Some("solidsupport" | "support" | "surface" | "other")
            );
            cx.object = Some((
                id,
                Object {
                    printable,
                    ..Default::default()
                },
            ));
        }
        "vertex" => {
            if let Some((_, object)) = cx.object.as_mut() {
                let n = object.positions.len();
                let [x, y, z] = numbers::<f32, 3>(e, ["x", "y", "z"], ("vertex", n), err)?;
                object.positions.push(Vec3::new(x, y, z));
            }
        }
        "triangle" => {
            if let Some((_, object)) = cx.object.as_mut() {
                let n = object.triangles.len();
                let v = numbers::<u64, 3>(e, ["v1", "v2", "v3"], ("triangle", n), err)?;
                // Range is checked when the object ends; u32::MAX is never in range.
                object
                    .triangles
                    .push(v.map(|i| u32::try_from(i).unwrap_or(u32::MAX)));
            }
        }
        "component" => {
            if let Some((_, object)) = cx.object.as_mut() {
                object.components.push(reference(e, err)?);
            }
        }
        "build" => cx.in_build = true,
        "item" if cx.in_build => out.build.push(reference(e, err)?),
        _ => {}
    }
    Ok(())
}

fn end_element(name: &str, cx: &mut Context, out: &mut Part, part: &str) -> Result<(), ErrorKind> {
    match name {
        "object" => {
            if let Some((id, object)) = cx.object.take() {
                check_object(id, &object, part)?;
                if out.objects.insert(id, object).is_some() {
                    return Err(ErrorKind::DuplicateObjectId {
                        part: part.to_owned(),
                        object: id,
                    });
                }
            }
        }
        "build" => cx.in_build = false,
        _ => {}
    }
    Ok(())
}

fn check_object(id: u64, object: &Object, part: &str) -> Result<(), ErrorKind> {
    let n = object.positions.len();
    for (t, tri) in object.triangles.iter().enumerate() {
        if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(ErrorKind::IndexOutOfRange {
                part: part.to_owned(),
                object: id,
                triangle: t,
                index: i as u64,
                vertex_count: n,
            });
        }
    }
    for (v, p) in object.positions.iter().enumerate() {
        if let Some(&value) = p.to_array().iter().find(|c| !c.is_finite()) {
            return Err(ErrorKind::NonFinite {
                part: part.to_owned(),
                object: id,
                vertex: v,
                value: value as f64,
            });
        }
    }
    Ok(())
}

/// The numeric attributes `names` of `e`, in one pass without allocating (the hot path: one
/// call per vertex and per triangle). `(what, n)` (e.g. `("vertex", 12)`) names the element in
/// error messages.
fn numbers<T: std::str::FromStr + Default + Copy, const N: usize>(
    e: &BytesStart<'_>,
    names: [&str; N],
    (what, n): (&str, usize),
    err: &ErrFn<'_>,
) -> Result<[T; N], ErrorKind> {
    let mut out = [T::default(); N];
    let mut seen = [false; N];
    for a in e.attributes().with_checks(false) {
        let a = a.map_err(|x| err(x.to_string()))?;
        if let Some(k) = names.iter().position(|&n| n == a.key.as_ref()) {
            let text: &str = &a.value;
            out[k] = text.trim().parse().map_err(|_| {
                // A number the type cannot hold: a vertex index that is negative or fractional.
                let kind = if text.trim().parse::<f64>().is_ok() {
                    "is not a vertex index (a whole number, 0 or more)"
                } else {
                    "is not a number"
                };
                err(format!("{what} {n}: {}=\"{text}\" {kind}", names[k]))
            })?;
            seen[k] = true;
        }
    }
    if let Some(k) = seen.iter().position(|&s| !s) {
        return Err(err(format!(
            "{what} {n}: <{}> lacks the required attribute `{}`",
            e.local_name().as_ref(),
            names[k]
        )));
    }
    Ok(out)
}

/// `objectid`, optional `transform`, optional production-extension `path` (any prefix).
fn reference(e: &BytesStart<'_>, err: &ErrFn<'_>) -> Result<Reference, ErrorKind> {
    let object = parse_id(&required(e, "objectid", err)?, "objectid", err)?;
    let transform = attribute(e, "transform", err)?
        .map(|t| parse_transform(&t, err))
        .transpose()?;
    let mut path = None;
    for a in e.attributes().with_checks(false) {
        let a = a.map_err(|x| err(x.to_string()))?;
        if a.key.prefix().is_some() && a.key.local_name().as_ref() == "path" {
            let p = a
                .normalized_value(XmlVersion::Implicit1_0)
                .map_err(|x| err(x.to_string()))?;
            path = Some(p.trim_start_matches('/').to_owned());
        }
    }
    Ok(Reference {
        object,
        transform,
        path,
    })
}

/// The value of the unprefixed attribute `name` (3MF core attributes are in no namespace).
fn attribute(e: &BytesStart<'_>, name: &str, err: &ErrFn<'_>) -> Result<Option<String>, ErrorKind> {
    for a in e.attributes().with_checks(false) {
        let a = a.map_err(|x| err(x.to_string()))?;
        if a.key.as_ref() == name {
            return Ok(Some(
                a.normalized_value(XmlVersion::Implicit1_0)
                    .map_err(|x| err(x.to_string()))?
                    .into_owned(),
            ));
        }
    }
    Ok(None)
}

fn required(e: &BytesStart<'_>, name: &str, err: &ErrFn<'_>) -> Result<String, ErrorKind> {
    attribute(e, name, err)?.ok_or_else(|| {
        err(format!(
            "<{}> lacks the required attribute `{}`",
            e.local_name().as_ref(),
            name
        ))
    })
}

fn parse_id(s: &str, what: &str, err: &ErrFn<'_>) -> Result<u64, ErrorKind> {
    s.trim()
        .parse()
        .map_err(|_| err(format!("{what} \"{s}\" is not a positive integer")))
}

/// `m00 m01 m02 m10 m11 m12 m20 m21 m22 m30 m31 m32`: rows of a 4×3 matrix applied to row
/// vectors, i.e. `x' = m00·x + m10·y + m20·z + m30`.
fn parse_transform(s: &str, err: &ErrFn<'_>) -> Result<DAffine3, ErrorKind> {
    let m: Vec<f64> = s
        .split_ascii_whitespace()
        .map(|v| v.parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| err(format!("transform \"{s}\" is not 12 numbers")))?;
    if m.len() != 12 || m.iter().any(|v| !v.is_finite()) {
        return Err(err(format!("transform \"{s}\" is not 12 finite numbers")));
    }
    let col = |k: usize| DVec3::new(m[3 * k], m[3 * k + 1], m[3 * k + 2]);
    Ok(DAffine3::from_cols(col(0), col(1), col(2), col(3)))
}

fn unit_scale(unit: &str) -> Option<f64> {
    Some(match unit {
        "micron" => 0.001,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "inch" => 25.4,
        "foot" => 304.8,
        "meter" => 1000.0,
        _ => return None,
    })
}
