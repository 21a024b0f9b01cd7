//! ASCII STL: a strict, line-tracking parser and a writer.
//!
//! Grammar (keywords case-insensitive, any whitespace between tokens):
//! ```text
//! file   := solid+
//! solid  := "solid" [name to end of line] facet* "endsolid" [name to end of line]
//! facet  := "facet" "normal" f f f "outer" "loop" ("vertex" f f f)* "endloop" "endfacet"
//! ```
//! A facet must have exactly three vertices. Numbers are parsed by Rust's correctly rounded
//! `f32` parser, so an ASCII file holding the shortest round-trip text of `f32` values reads back
//! bit for bit. Facet normals must be numbers but are otherwise ignored (they follow from the
//! winding); vertex coordinates must be finite.

use std::io::{self, Write};

use glam::Vec3;
use solidtex_mesh::Mesh;

use crate::error::{AsciiProblem, Location, StlError};

/// Whether `bytes` begin (after optional whitespace) with the keyword `solid`.
pub(crate) fn starts_with_solid(bytes: &[u8]) -> bool {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    bytes[start..]
        .get(..5)
        .is_some_and(|w| w.eq_ignore_ascii_case(b"solid"))
}

/// Whether the bytes could be text at all: no NUL or other control bytes except whitespace.
/// Binary STL almost always has some (the triangle count's high byte, small floats), so this
/// decides which of two parse failures to report for a file that begins with `solid`.
pub(crate) fn looks_like_text(bytes: &[u8]) -> bool {
    bytes
        .iter()
        .all(|&b| b >= 0x20 || matches!(b, b'\t' | b'\n' | b'\r' | 0x0c))
}

/// A parsed ASCII STL: corners of every facet, and the name of the first solid.
pub(crate) struct Parsed {
    pub corners: Vec<[Vec3; 3]>,
    pub name: String,
}

/// Parses ASCII STL; see the module docs for the grammar.
pub(crate) fn parse(bytes: &[u8], file: &str) -> Result<Parsed, StlError> {
    let mut p = Parser {
        bytes,
        pos: 0,
        line: 1,
        file,
    };
    let mut corners = Vec::new();
    let mut name = None;
    loop {
        p.expect("solid", "`solid`")?;
        let opened = p.line;
        let solid_name = p.rest_of_line();
        name.get_or_insert(solid_name);
        loop {
            let line = p.line_of_next_token();
            match p.token() {
                Some(t) if t.eq_ignore_ascii_case(b"endsolid") => {
                    p.rest_of_line();
                    break;
                }
                Some(t) if t.eq_ignore_ascii_case(b"facet") => {
                    corners.push(p.facet(corners.len() as u64, line)?);
                }
                Some(t) => return Err(p.error(line, expected("`facet` or `endsolid`", Some(t)))),
                None => {
                    return Err(p.error(p.last_line(), AsciiProblem::MissingEndsolid { opened }));
                }
            }
        }
        let line = p.line_of_next_token();
        match p.peek() {
            None => break,
            Some(t) if t.eq_ignore_ascii_case(b"solid") => continue,
            Some(t) => {
                let found = lossy(t);
                return Err(p.error(line, AsciiProblem::TrailingData { found }));
            }
        }
    }
    Ok(Parsed {
        corners,
        name: name.unwrap_or_default(),
    })
}

/// Whether `token` is a decimal number (digits, maybe a sign, point and exponent) rather than
/// a word Rust's float parser also reads (`inf`, `infinity`, `nan`).
fn is_decimal(token: &[u8]) -> bool {
    let unsigned = token.strip_prefix(b"-").or(token.strip_prefix(b"+"));
    matches!(unsigned.unwrap_or(token).first(), Some(b'0'..=b'9' | b'.'))
}

fn lossy(token: &[u8]) -> String {
    // Keep messages short even for a binary blob mistaken for a token.
    let shown = &token[..token.len().min(40)];
    let mut s = String::from_utf8_lossy(shown).into_owned();
    if token.len() > shown.len() {
        s.push('…');
    }
    s
}

fn expected(what: &'static str, found: Option<&[u8]>) -> AsciiProblem {
    let found = found.map_or_else(|| "end of file".to_owned(), |t| format!("`{}`", lossy(t)));
    AsciiProblem::Expected {
        expected: what,
        found,
    }
}

struct Parser<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// Line of `pos`, counting from 1.
    line: u64,
    file: &'a str,
}

impl<'a> Parser<'a> {
    fn error(&self, line: u64, problem: AsciiProblem) -> StlError {
        StlError::Ascii {
            file: self.file.to_owned(),
            line,
            problem,
        }
    }

    fn skip_whitespace(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            if !b.is_ascii_whitespace() {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
    }

    /// The last line that has any content (the line counter sits past a final newline).
    fn last_line(&self) -> u64 {
        if self.bytes.ends_with(b"\n") {
            (self.line - 1).max(1)
        } else {
            self.line
        }
    }

    /// Line on which the next token starts.
    fn line_of_next_token(&mut self) -> u64 {
        self.skip_whitespace();
        self.line
    }

    fn peek(&mut self) -> Option<&'a [u8]> {
        self.skip_whitespace();
        let start = self.pos;
        let len = self.bytes[start..]
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(self.bytes.len() - start);
        (len > 0).then(|| &self.bytes[start..start + len])
    }

    fn token(&mut self) -> Option<&'a [u8]> {
        let t = self.peek()?;
        self.pos += t.len();
        Some(t)
    }

    /// The rest of the current line, trimmed (a solid's name); consumes the newline.
    fn rest_of_line(&mut self) -> String {
        let start = self.pos;
        let len = self.bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .unwrap_or(self.bytes.len() - start);
        self.pos += len;
        String::from_utf8_lossy(&self.bytes[start..start + len])
            .trim()
            .to_owned()
    }

    fn expect(&mut self, keyword: &str, shown: &'static str) -> Result<(), StlError> {
        let line = self.line_of_next_token();
        match self.token() {
            Some(t) if t.eq_ignore_ascii_case(keyword.as_bytes()) => Ok(()),
            t => Err(self.error(line, expected(shown, t))),
        }
    }

    /// The next token as an `f32`, its line and the token as written.
    fn number(&mut self, what: impl Fn() -> String) -> Result<(f32, u64, &'a [u8]), StlError> {
        let line = self.line_of_next_token();
        let Some(t) = self.token() else {
            return Err(self.error(line, expected("a number", None)));
        };
        match std::str::from_utf8(t)
            .ok()
            .and_then(|s| s.parse::<f32>().ok())
        {
            Some(x) => Ok((x, line, t)),
            None => Err(self.error(
                line,
                AsciiProblem::MalformedNumber {
                    token: lossy(t),
                    what: what(),
                },
            )),
        }
    }

    /// Parses one facet after its `facet` keyword (on `line`).
    fn facet(&mut self, index: u64, line: u64) -> Result<[Vec3; 3], StlError> {
        self.expect("normal", "`normal`")?;
        for axis in ["x", "y", "z"] {
            self.number(|| format!("{axis} component of the normal of facet {index}"))?;
        }
        self.expect("outer", "`outer`")?;
        self.expect("loop", "`loop`")?;
        let mut corners = [Vec3::ZERO; 3];
        let mut count = 0u64;
        loop {
            let at = self.line_of_next_token();
            match self.token() {
                Some(t) if t.eq_ignore_ascii_case(b"vertex") => {
                    let mut v = [0f32; 3];
                    for (a, x) in v.iter_mut().enumerate() {
                        let axis = ['x', 'y', 'z'][a];
                        let what =
                            || format!("{axis} coordinate of vertex {count} of facet {index}");
                        let (value, at, written) = self.number(what)?;
                        // A finite decimal beyond `f32` (`1e40`) parses as infinity: name it
                        // as written (audit18: it was reported as "is inf").
                        if value.is_infinite() && is_decimal(written) {
                            return Err(self.error(
                                at,
                                AsciiProblem::OutOfRange {
                                    token: lossy(written),
                                    what: what(),
                                },
                            ));
                        }
                        if !value.is_finite() {
                            return Err(StlError::NonFinite {
                                file: self.file.to_owned(),
                                triangle: index,
                                vertex: count.min(255) as u8,
                                axis,
                                value,
                                location: Location::Line(at),
                            });
                        }
                        *x = value;
                    }
                    if let Some(slot) = corners.get_mut(count as usize) {
                        *slot = Vec3::from(v);
                    }
                    count += 1;
                }
                Some(t) if t.eq_ignore_ascii_case(b"endloop") => break,
                t => return Err(self.error(at, expected("`vertex` or `endloop`", t))),
            }
        }
        if count != 3 {
            return Err(self.error(
                line,
                AsciiProblem::VertexCount {
                    facet: index,
                    count,
                },
            ));
        }
        self.expect("endfacet", "`endfacet`")?;
        Ok(corners)
    }
}

/// Writes `mesh` as ASCII STL named `name`. Numbers are the shortest text that reads back to
/// the same `f32`, so a write → read round trip is exact. Indices must have been checked.
pub(crate) fn write(w: &mut impl Write, mesh: &Mesh, name: &str) -> io::Result<()> {
    writeln!(w, "solid {name}")?;
    for t in 0..mesh.triangles.len() {
        let corners = mesh.corners(t);
        let n = crate::binary::facet_normal(corners);
        writeln!(w, "  facet normal {:e} {:e} {:e}", n.x, n.y, n.z)?;
        writeln!(w, "    outer loop")?;
        for c in corners {
            writeln!(w, "      vertex {:e} {:e} {:e}", c.x, c.y, c.z)?;
        }
        writeln!(w, "    endloop")?;
        writeln!(w, "  endfacet")?;
    }
    writeln!(w, "endsolid {name}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facet_with(x: &str) -> String {
        format!(
            "solid s\nfacet normal 0 0 1\nouter loop\nvertex {x} 0 0\nvertex 1 0 0\nvertex 0 1 0\n\
             endloop\nendfacet\nendsolid s\n"
        )
    }

    /// A decimal beyond `f32` is named as written, with its line and coordinate; the words
    /// `inf` and `nan` stay non-finite values (audit18: `1e40` was reported as "is inf").
    #[test]
    fn a_coordinate_beyond_f32_is_named_as_written() {
        for written in ["1e40", "-3.5e38", "+1E39", ".9e39"] {
            let e = parse(facet_with(written).as_bytes(), "f.stl")
                .err()
                .expect("refused");
            let msg = e.to_string();
            assert!(
                matches!(&e, StlError::Ascii { line: 4, problem: AsciiProblem::OutOfRange { token, .. }, .. } if token == written),
                "{msg}"
            );
            assert!(
                msg.contains(&format!(
                    "line 4: `{written}` (x coordinate of vertex 0 of facet 0) is out of the f32 range"
                )),
                "{msg}"
            );
            assert!(!msg.contains("is inf"), "{msg}");
        }
        for word in ["inf", "-infinity", "NaN"] {
            let e = parse(facet_with(word).as_bytes(), "f.stl")
                .err()
                .expect("refused");
            assert!(matches!(e, StlError::NonFinite { axis: 'x', .. }), "{e}");
        }
        // The largest f32 itself is in range.
        assert!(parse(facet_with("3.4028235e38").as_bytes(), "f.stl").is_ok());
    }
}
