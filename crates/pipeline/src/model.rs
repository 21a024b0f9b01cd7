//! The pipeline file: [`Pipeline`] and its [`Stage`]s.
//!
//! The stage table below is the one place that lists the stages: it generates the [`Stage`] enum
//! (serde's internally tagged form `{"stage": "name", ...params}`, used for serialising and for
//! the JSON Schema), the list of names, and the dispatch to each stage's
//! [`StageOp`](crate::StageOp) and parser.

use schemars::JsonSchema;
use serde::Serialize;
use serde_json::Value;

use crate::stage::StageOp;
use crate::stages::check::CheckParams;
use crate::stages::decimate::DecimateParams;
use crate::stages::place_on_bed::PlaceOnBedParams;
use crate::stages::remesh::RemeshParams;
use crate::stages::repair::RepairParams;
use crate::stages::rotate::RotateParams;
use crate::stages::scale::ScaleParams;
use crate::stages::texture::TextureParams;
use crate::stages::translate::TranslateParams;

/// A pipeline: stages run in order on one mesh.
#[derive(Debug, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Optional URI or path of the JSON Schema (ignored; lets editors validate the file).
    #[serde(rename = "$schema", default, skip_serializing_if = "Option::is_none")]
    pub schema: Option<String>,
    /// What the pipeline is for (free text, optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The stages, run in order (at least one).
    #[schemars(length(min = 1))]
    pub stages: Vec<Stage>,
    /// Check the final mesh before it is written (default `true`): when the pipeline does not
    /// end with a full `check` (one with the self-intersection test; a placement after the last
    /// check counts, since its `f32` rounding can break the mesh), the plan appends one with its
    /// default parameters, so nothing that is not print-ready is ever written. `false` writes the
    /// result unchecked (with a warning), e.g. for open surfaces or one-stage regression runs.
    #[serde(default = "default_final_check")]
    pub final_check: bool,
}

fn default_final_check() -> bool {
    true
}

/// Declares the stage table: `Variant(Params) = "name"`.
macro_rules! stage_table {
    ($( $(#[$doc:meta])* $variant:ident($params:ty) = $name:literal, )+) => {
        /// One stage of a pipeline: `{"stage": "<name>", ...parameters}`.
        // A pipeline holds a handful of stages: boxing the large ones would buy nothing.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Serialize, JsonSchema)]
        #[serde(tag = "stage", deny_unknown_fields)]
        pub enum Stage {
            $( $(#[$doc])* #[serde(rename = $name)] $variant($params), )+
        }

        impl Stage {
            /// Every stage name, in table order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// This stage's name (its `"stage"` value).
            pub fn name(&self) -> &'static str {
                match self { $( Stage::$variant(_) => $name, )+ }
            }

            /// The stage's behaviour.
            pub fn op(&self) -> &dyn StageOp {
                match self { $( Stage::$variant(p) => p, )+ }
            }

            /// Deserialises the parameters of stage `name` (the object without its `"stage"`
            /// key); `None` for an unknown name.
            pub(crate) fn from_params(
                name: &str,
                params: Value,
            ) -> Option<Result<Stage, serde_path_to_error::Error<serde_json::Error>>> {
                match name {
                    $( $name => Some(serde_path_to_error::deserialize(params).map(Stage::$variant)), )+
                    _ => None,
                }
            }
        }
    };
}

stage_table! {
    /// Print-readiness check; stops the pipeline (exit 1, nothing written) if it fails.
    Check(CheckParams) = "check",
    /// Resize by a factor or to a target size.
    Scale(ScaleParams) = "scale",
    /// Move by an offset in mm.
    Translate(TranslateParams) = "translate",
    /// Turn about the X, then Y, then Z axis.
    Rotate(RotateParams) = "rotate",
    /// Lowest point to z = 0, centred in x and y.
    PlaceOnBed(PlaceOnBedParams) = "place_on_bed",
    /// Fix small defects: weld, degenerate and duplicate triangles, orientation, small holes.
    Repair(RepairParams) = "repair",
    /// Isotropic remeshing to a target edge length, keeping sharp features.
    Remesh(RemeshParams) = "remesh",
    /// Displace vertices by a procedural texture, `p' = p + m(p)·f(p)·n`.
    Texture(TextureParams) = "texture",
    /// Quadric edge-collapse decimation within a distance tolerance to its input.
    Decimate(DecimateParams) = "decimate",
}

impl Pipeline {
    /// The JSON Schema of the pipeline format, its defaults written as the numbers the
    /// parameters are documented with ([`tidy_f32_defaults`]).
    pub fn json_schema() -> Value {
        let mut schema =
            serde_json::to_value(schemars::schema_for!(Pipeline)).unwrap_or(Value::Null);
        tidy_f32_defaults(&mut schema, false);
        schema
    }
}

/// Writes every number under a `default` that is an `f32` widened to `f64` as the shortest
/// decimal of that `f32`: schemars serializes an `f32` default of 0.01 as 0.009999999776482582,
/// which an editor shows as is (audit19 F7). The shorter number parses back to the same `f32`,
/// so what the parser reads is unchanged; a genuine `f64` default is left as it is.
fn tidy_f32_defaults(v: &mut Value, in_default: bool) {
    match v {
        Value::Object(map) => {
            for (k, x) in map.iter_mut() {
                tidy_f32_defaults(x, in_default || k == "default");
            }
        }
        Value::Array(items) => items
            .iter_mut()
            .for_each(|x| tidy_f32_defaults(x, in_default)),
        Value::Number(n) if in_default && !n.is_i64() && !n.is_u64() => {
            let Some(x) = n.as_f64() else { return };
            let narrow = x as f32;
            if narrow as f64 != x {
                return; // not an f32 value
            }
            if let Ok(short) = narrow.to_string().parse::<f64>()
                && short as f32 == narrow
                && let Some(tidy) = serde_json::Number::from_f64(short)
            {
                *n = tidy;
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod schema_tests {
    use super::*;

    /// The defaults of every property named `property` anywhere in `v`.
    fn find<'a>(v: &'a Value, property: &str) -> Vec<&'a Value> {
        let mut out = Vec::new();
        match v {
            Value::Object(map) => {
                if let Some(p) = map.get("properties").and_then(|p| p.get(property)) {
                    out.push(&p["default"]);
                }
                map.values().for_each(|x| out.extend(find(x, property)));
            }
            Value::Array(items) => items.iter().for_each(|x| out.extend(find(x, property))),
            _ => {}
        }
        out
    }

    /// `f32` defaults read as documented (audit19 F7: 0.009999999776482582 for 0.01), and
    /// each still parses to the parameter's own `f32` default.
    #[test]
    fn f32_defaults_are_written_as_documented() {
        let schema = Pipeline::json_schema();
        for (property, want, f32_default) in [
            (
                "collapse_length",
                0.01,
                RepairParams::default().collapse_length,
            ),
            (
                "max_self_intersection_deviation",
                0.2,
                RepairParams::default().max_self_intersection_deviation,
            ),
        ] {
            let got = find(&schema, property);
            assert!(!got.is_empty(), "{property} not in the schema");
            for d in got {
                assert_eq!(d.as_f64(), Some(want), "{property}: {d}");
                assert_eq!(d.as_f64().unwrap() as f32, f32_default, "{property}");
            }
        }
        // A genuine f64 default keeps every digit; integers stay integers.
        let mut v = serde_json::json!({"default": {"a": 0.1, "b": 64, "c": [0.5, 1e-12]}});
        let before = v.clone();
        tidy_f32_defaults(&mut v, false);
        assert_eq!(v, before);
        let mut v =
            serde_json::json!({"x": {"default": 0.10000000149011612}, "y": 0.10000000149011612});
        tidy_f32_defaults(&mut v, false);
        assert_eq!(
            v,
            serde_json::json!({"x": {"default": 0.1}, "y": 0.10000000149011612})
        );
    }
}
