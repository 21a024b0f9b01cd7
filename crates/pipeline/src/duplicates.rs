//! Duplicate keys in a pipeline's JSON text.
//!
//! JSON allows an object to repeat a key and `serde_json::Value` keeps the last one, so
//! `{"edge_length": 0.1, "edge_length": 1}` would run at 1 mm without a word. The parsed value
//! cannot tell any more, so the text is walked once more with a visitor that remembers the keys of
//! every object, and the first repeated one is reported with its JSON path and position.

use std::cell::RefCell;
use std::collections::HashSet;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};

/// A key given twice in one object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Duplicate {
    /// JSON path of the object holding the key (`""` for the top level, `stages[1].pattern`).
    pub object: String,
    /// The repeated key.
    pub key: String,
    /// 1-based line and column of the closing quote of the key's second occurrence.
    pub line: usize,
    pub column: usize,
}

/// The first repeated key of `text`, if any. `text` must be JSON (syntax errors are the value
/// parser's to report; here they only end the walk).
pub(crate) fn first_duplicate(text: &str) -> Option<Duplicate> {
    let found = RefCell::new(None);
    let mut de = serde_json::Deserializer::from_str(text);
    let walk = Walk {
        path: String::new(),
        found: &found,
    };
    let error = walk.deserialize(&mut de).err()?;
    let (object, key) = found.into_inner()?;
    Some(Duplicate {
        object,
        key,
        line: error.line(),
        column: error.column(),
    })
}

/// Visits one value at `path`, recording the first duplicate key in `found`.
struct Walk<'a> {
    path: String,
    found: &'a RefCell<Option<(String, String)>>,
}

impl Walk<'_> {
    fn child(&self, path: String) -> Self {
        Walk {
            path,
            found: self.found,
        }
    }
}

impl<'de> DeserializeSeed<'de> for Walk<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<(), D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Walk<'_> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }

    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }

    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }

    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }

    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }

    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0;
        while seq
            .next_element_seed(self.child(format!("{}[{i}]", self.path)))?
            .is_some()
        {
            i += 1;
        }
        Ok(())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if seen.contains(&key) {
                *self.found.borrow_mut() = Some((self.path.clone(), key));
                // Ends the walk; serde_json adds the position to the error.
                return Err(de::Error::custom("duplicate key"));
            }
            let path = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            map.next_value_seed(self.child(path))?;
            seen.insert(key);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dup(text: &str) -> Option<(String, String, usize, usize)> {
        first_duplicate(text).map(|d| (d.object, d.key, d.line, d.column))
    }

    #[test]
    fn finds_the_first_repeated_key_with_its_object_and_position() {
        assert_eq!(
            dup(r#"{"stages": [], "stages": []}"#),
            Some((String::new(), "stages".into(), 1, 23))
        );
        let text = "{\"stages\": [{\"stage\": \"check\"},\n  {\"stage\": \"remesh\", \"edge_length\": 1,\n   \"edge_length\": 2}]}";
        assert_eq!(
            dup(text),
            Some(("stages[1]".into(), "edge_length".into(), 3, 16))
        );
        assert_eq!(
            dup(r#"{"stages": [{"pattern": {"kind": "dots", "a": {"x": 1, "x": 2}}}]}"#),
            Some(("stages[0].pattern.a".into(), "x".into(), 1, 58))
        );
    }

    #[test]
    fn the_same_key_in_different_objects_is_no_duplicate() {
        let text = r#"{"stages": [{"stage": "check"}, {"stage": "check", "x": {"stage": 1}}],
            "description": "stage", "n": [1, -2, 3.5, null, true, "s", [], {}]}"#;
        assert_eq!(dup(text), None);
        assert_eq!(dup("[1, 2]"), None);
        assert_eq!(dup("3"), None);
        // Not JSON: nothing to report here (the value parser reports the syntax error).
        assert_eq!(dup(r#"{"a": 1,, "b": 2}"#), None);
    }
}
