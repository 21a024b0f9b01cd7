//! Shared conventions for algorithm parameters.
//!
//! Every stage exposes a `Params` struct (serde, `deny_unknown_fields`, documented defaults and
//! units) that is both its Rust API and its JSON pipeline form. After deserialisation, semantic
//! checks (ranges, consistency) go through [`Validate`], which names the offending field by its
//! path relative to the struct (e.g. `pattern.height`); the pipeline prefixes the stage's path.

use std::fmt;

/// A parameter that parsed but is out of range or inconsistent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct InvalidParam {
    /// Dotted path of the field relative to the params struct, e.g. `pattern.height`.
    pub field: String,
    /// What is wrong, with the allowed range where there is one.
    pub message: String,
}

impl fmt::Display for InvalidParam {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

/// Parses a case-insensitive `name` into the item of `all` at its position in `names` (the two
/// lists run in parallel), as the command line gives names; `field` names the parameter in the
/// error, which lists every accepted name.
pub fn parse_name<T: Copy>(
    name: &str,
    names: &[&str],
    all: &[T],
    field: &str,
) -> Result<T, InvalidParam> {
    let wanted = name.trim().to_ascii_lowercase();
    names
        .iter()
        .position(|&n| n == wanted)
        .and_then(|i| all.get(i).copied())
        .ok_or_else(|| {
            InvalidParam::new(
                field,
                format!(
                    "unknown {field} `{name}`, expected one of {}",
                    names.join(", ")
                ),
            )
        })
}

impl InvalidParam {
    /// Builds an error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        InvalidParam {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Prefixes the field path with `parent` (`parent.field`).
    pub fn within(mut self, parent: &str) -> Self {
        self.field = if self.field.is_empty() {
            parent.to_owned()
        } else {
            format!("{parent}.{}", self.field)
        };
        self
    }
}

/// Semantic validation of a parameter struct after parsing.
pub trait Validate {
    /// Checks ranges and consistency; the first problem found is returned.
    fn validate(&self) -> Result<(), InvalidParam>;
}

/// Checks that `value` is finite and within `[min, max]`, naming `field` otherwise.
pub fn check_range(
    field: &str,
    value: f64,
    min: f64,
    max: f64,
    unit: &str,
) -> Result<(), InvalidParam> {
    if !value.is_finite() || value < min || value > max {
        return Err(InvalidParam::new(
            field,
            format!(
                "must be between {} and {}{}, got {}",
                bound(min, value),
                bound(max, value),
                spaced(unit),
                shortest(value)
            ),
        ));
    }
    Ok(())
}

/// Checks that `value` is finite and strictly positive, at most `max`.
pub fn check_positive(field: &str, value: f64, max: f64, unit: &str) -> Result<(), InvalidParam> {
    if !value.is_finite() || value <= 0.0 || value > max {
        return Err(InvalidParam::new(
            field,
            format!(
                "must be greater than 0 and at most {}{}, got {}",
                bound(max, value),
                spaced(unit),
                shortest(value)
            ),
        ));
    }
    Ok(())
}

/// ` unit`, or nothing for a unitless bound.
fn spaced(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// `value` as the user most likely wrote it: fields parsed as `f32` arrive here widened
/// (`0.1` as `0.10000000149011612`), so a value that is exactly an `f32` prints as one; far
/// from 1 in exponent form (`1e300`, not 301 digits: audit21 F6).
fn shortest(value: f64) -> String {
    let narrow = value as f32;
    let exact_f32 = f64::from(narrow) == value;
    let magnitude = value.abs();
    if value != 0.0 && magnitude.is_finite() && !(1e-4..1e7).contains(&magnitude) {
        return if exact_f32 {
            format!("{narrow:e}")
        } else {
            format!("{value:e}")
        };
    }
    if exact_f32 {
        narrow.to_string()
    } else {
        value.to_string()
    }
}

/// A range bound for a message about `value`: six significant digits (a bound computed from
/// other fields, `0.99 × 3`, reads 2.97, not 2.9699999999999998), unless that rounding would put
/// it on the other side of, or onto, the value the message refuses; then all its digits.
fn bound(b: f64, value: f64) -> String {
    if !b.is_finite() || b == 0.0 {
        return shortest(b);
    }
    let rounded: f64 = format!("{b:.5e}").parse().unwrap_or(b);
    let same_side = rounded.partial_cmp(&value) == b.partial_cmp(&value);
    if same_side || !value.is_finite() {
        shortest(rounded)
    } else {
        shortest(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_errors_name_field_and_bounds() {
        let e = check_range("height", f64::NAN, 0.0, 5.0, "mm").unwrap_err();
        assert_eq!(e.field, "height");
        assert!(e.message.contains("between 0 and 5 mm"), "{}", e.message);
        assert_eq!(
            e.within("pattern").to_string(),
            "pattern.height: must be between 0 and 5 mm, got NaN"
        );
        assert!(check_positive("l", 0.0, 1.0, "mm").is_err());
        // Unitless bounds without a stray space; an f32 field's value as it was written.
        let e = check_range("waviness", 5.0, 0.0, 1.0, "").unwrap_err();
        assert_eq!(e.message, "must be between 0 and 1, got 5");
        let e = check_positive("tolerance", f64::from(-0.1f32), 100.0, "mm").unwrap_err();
        assert_eq!(
            e.message,
            "must be greater than 0 and at most 100 mm, got -0.1"
        );
        let e = check_positive("factor", 0.0, 1000.0, "").unwrap_err();
        assert_eq!(e.message, "must be greater than 0 and at most 1000, got 0");
        // A genuine f64 keeps its digits.
        let e = check_range("x", 0.1, 0.2, 1.0, "mm").unwrap_err();
        assert_eq!(e.message, "must be between 0.2 and 1 mm, got 0.1");
        assert!(check_positive("l", 0.5, 1.0, "mm").is_ok());
        // audit21 F6: huge and tiny values in exponent form, computed bounds rounded.
        let e = check_range("degrees", 1e300, -360.0, 360.0, "").unwrap_err();
        assert_eq!(e.message, "must be between -360 and 360, got 1e300");
        let e = check_range("offset", -1e-300, 0.0, 1000.0, "mm").unwrap_err();
        assert_eq!(e.message, "must be between 0 and 1000 mm, got -1e-300");
        let e = check_range("jitter", 3.0, 0.0, 0.99 * 3.0, "mm").unwrap_err();
        assert_eq!(e.message, "must be between 0 and 2.97 mm, got 3");
        // A value that the rounded bound would seem to allow: the bound keeps its digits.
        let e = check_range("jitter", 2.97, 0.0, 0.99 * 3.0, "mm").unwrap_err();
        assert_eq!(
            e.message,
            "must be between 0 and 2.9699999999999998 mm, got 2.97"
        );
        assert_eq!(shortest(1e7), "1e7");
        assert_eq!(shortest(9_999_999.0), "9999999");
        assert_eq!(shortest(0.0001), "0.0001");
    }
}
