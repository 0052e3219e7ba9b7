//! Helpers shared by the text headers (NRRD, MetaImage): reading a header's
//! bytes, splitting lines, checking that a header is text, parsing numbers.
//!
//! Everything except [`read_prefix`] is a pure function over bytes or strings,
//! so header parsers built on them can be fuzzed without files.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The most header bytes read before parsing. An attached header longer than
/// this is refused as "no end of header found".
pub(crate) const HEADER_LIMIT: usize = 1 << 20;

/// Reads the first `limit` bytes of `path` (fewer if the file is shorter) and
/// returns them with the file's total size.
pub fn read_prefix(path: &Path, limit: usize) -> Result<(Vec<u8>, u64)> {
    let file = super::bytes::open_existing(path, None)?;
    let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut buf = Vec::with_capacity(limit.min(size as usize));
    file.take(limit as u64)
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, e))?;
    Ok((buf, size))
}

/// One header line: its 1-based number, its bytes without the line ending,
/// and the offset just past its line ending.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Line<'a> {
    /// 1-based line number.
    pub number: usize,
    /// The line without `\n` or `\r\n`.
    pub bytes: &'a [u8],
    /// Offset in the input just past this line's `\n` (or the input's end).
    pub end: usize,
    /// False for a last line that the input ended before its `\n`.
    pub terminated: bool,
}

/// Splits bytes into [`Line`]s (Unix or Windows line endings).
pub struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    number: usize,
}

impl<'a> Lines<'a> {
    /// Lines of `bytes`, from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        Lines {
            bytes,
            pos: 0,
            number: 0,
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = Line<'a>;

    fn next(&mut self) -> Option<Line<'a>> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let (raw, end, terminated) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], self.pos + i + 1, true),
            None => (rest, self.bytes.len(), false),
        };
        let bytes = raw.strip_suffix(b"\r").unwrap_or(raw);
        self.pos = end;
        self.number += 1;
        Some(Line {
            number: self.number,
            bytes,
            end,
            terminated,
        })
    }
}

/// The line as text, or an error if it holds bytes no text header has
/// (invalid UTF-8, NUL and other control characters except tab).
pub(crate) fn line_text<'a>(line: &Line<'a>) -> std::result::Result<&'a str, String> {
    let bad = line
        .bytes
        .iter()
        .position(|&b| (b < 0x20 && b != b'\t') || b == 0x7f);
    let text = std::str::from_utf8(line.bytes).ok();
    match (bad, text) {
        (None, Some(t)) => Ok(t),
        _ => Err(format!(
            "the header is not text: line {} holds binary bytes (is the header missing, \
             or does the data start without the blank line that ends the header?)",
            line.number
        )),
    }
}

/// Parses whitespace-separated non-negative integers for field `what`.
pub(crate) fn parse_usizes(s: &str, what: &str) -> std::result::Result<Vec<usize>, String> {
    s.split_whitespace()
        .map(|t| {
            t.parse::<usize>().map_err(|_| {
                format!("'{what}' must be non-negative integers, found '{t}' in '{s}'")
            })
        })
        .collect()
}

/// Parses whitespace-separated numbers (`nan` allowed; checked by the caller).
pub(crate) fn parse_f64s(s: &str, what: &str) -> std::result::Result<Vec<f64>, String> {
    s.split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("'{what}' must be numbers, found '{t}' in '{s}'"))
        })
        .collect()
}

/// Parses exactly three whitespace-separated finite numbers for field `what`.
pub(crate) fn parse_triple(s: &str, what: &str) -> std::result::Result<[f64; 3], String> {
    let v = parse_f64s(s, what)?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "'{what}' must be 3 finite numbers, found '{}'",
            s.trim()
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Parses a NRRD vector `(a,b,c)` of any length into its finite components.
pub(crate) fn parse_paren_vector(s: &str, what: &str) -> std::result::Result<Vec<f64>, String> {
    let t = s.trim();
    let inner = t
        .strip_prefix('(')
        .and_then(|r| r.strip_suffix(')'))
        .ok_or_else(|| format!("'{what}': expected a vector like (1,0,0), found '{t}'"))?;
    inner
        .split(',')
        .map(|c| {
            let c = c.trim();
            match c.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "'{what}': vector component '{c}' in '{t}' is not a finite number"
                )),
            }
        })
        .collect()
}

/// Splits a NRRD list of vectors and `none`s: `none (1,0,0) (0, 1, 0)` gives
/// `["none", "(1,0,0)", "(0, 1, 0)"]` (spaces inside parentheses allowed).
pub(crate) fn split_vector_list(s: &str) -> std::result::Result<Vec<&str>, String> {
    let mut items = Vec::new();
    let mut rest = s.trim_start();
    while !rest.is_empty() {
        let end = if rest.starts_with('(') {
            rest.find(')')
                .map(|i| i + 1)
                .ok_or_else(|| format!("unclosed '(' in '{}'", s.trim()))?
        } else {
            rest.find(char::is_whitespace).unwrap_or(rest.len())
        };
        items.push(&rest[..end]);
        rest = rest[end..].trim_start();
    }
    Ok(items)
}

/// A short printable rendering of possibly binary bytes, for messages.
pub(crate) fn escape_prefix(bytes: &[u8], max: usize) -> String {
    bytes
        .iter()
        .take(max)
        .flat_map(|&b| std::ascii::escape_default(b))
        .map(char::from)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_strip_both_line_endings_and_report_offsets() {
        let v: Vec<_> = Lines::new(b"a\r\nbc\n\nd").collect();
        assert_eq!(v.len(), 4);
        assert_eq!((v[0].bytes, v[0].end), (&b"a"[..], 3));
        assert_eq!((v[1].bytes, v[1].end), (&b"bc"[..], 6));
        assert_eq!((v[2].bytes, v[2].end), (&b""[..], 7));
        assert_eq!((v[3].bytes, v[3].terminated), (&b"d"[..], false));
    }

    #[test]
    fn binary_lines_are_not_text() {
        let line = Lines::new(b"ab\x00c\n").next().unwrap();
        assert!(line_text(&line).unwrap_err().contains("not text"));
        let line = Lines::new(b"type:\tfloat\n").next().unwrap();
        assert_eq!(line_text(&line).unwrap(), "type:\tfloat");
    }

    #[test]
    fn vector_lists_split_on_parentheses() {
        let v = split_vector_list(" none (1, 0,0) (0,2,0)(0,0,3) ").unwrap();
        assert_eq!(v, ["none", "(1, 0,0)", "(0,2,0)", "(0,0,3)"]);
        assert_eq!(
            parse_paren_vector("(1, 0,0)", "x").unwrap(),
            [1.0, 0.0, 0.0]
        );
        assert!(parse_paren_vector("(1,nan,0)", "x").is_err());
        assert!(split_vector_list("(1,0,0").is_err());
    }

    #[test]
    fn number_lists_name_the_bad_token() {
        assert_eq!(parse_usizes("3 4  5", "sizes").unwrap(), [3, 4, 5]);
        assert!(parse_usizes("3 x 5", "sizes").unwrap_err().contains("'x'"));
        assert!(parse_usizes("3 -4 5", "sizes").is_err());
        assert!(parse_triple("1 2", "Offset").is_err());
    }
}
