//! Lists of slice files: the files of a directory or of a glob pattern, in
//! natural order, as TIFF stacks and other one-file-per-slice inputs need them.
//!
//! In: a directory (`scan/`) or a pattern whose file-name part holds `*` or
//! `?` (`scan/slice_*.tif`). Out: the matching files in *natural* order, where
//! runs of digits compare as numbers, so `slice_2` comes before `slice_10`
//! (what a user means by a stack written with unpadded numbers).
//!
//! Only file names are held in memory, never file contents. Hidden files
//! (names starting with `.`, e.g. the `._slice_1.tif` files macOS leaves on
//! shared drives) are never part of a stack.

use crate::error::{Error, Result};
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

/// True if the file-name part of `path` holds a glob wildcard (`*` or `?`)
/// and no file of that literal name exists.
pub(crate) fn is_glob(path: &str) -> bool {
    let name = Path::new(path)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    (name.contains('*') || name.contains('?')) && !Path::new(path).exists()
}

/// Matches `name` against `pattern`: `*` is any run of characters (also
/// none), `?` exactly one character, everything else itself.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let n: Vec<char> = name.chars().collect();
    // Iterative matcher with one backtrack point (the last `*`): linear in
    // practice and never recursive, whatever the pattern.
    let (mut pi, mut ni) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some((pi, ni));
            pi += 1;
        } else if let Some((sp, sn)) = star {
            pi = sp + 1;
            ni = sn + 1;
            star = Some((sp, sn + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// Compares two file names in natural order: digit runs by their numeric
/// value (any length, leading zeros ignored), other characters as they are;
/// equal-valued names fall back to plain comparison so the order is total.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    while !x.is_empty() && !y.is_empty() {
        let ord = if x[0].is_ascii_digit() && y[0].is_ascii_digit() {
            let (dx, rx) = split_digits(x);
            let (dy, ry) = split_digits(y);
            x = rx;
            y = ry;
            cmp_digit_runs(dx, dy)
        } else {
            let o = x[0].cmp(&y[0]);
            x = &x[1..];
            y = &y[1..];
            o
        };
        if ord != Ordering::Equal {
            return ord;
        }
    }
    x.len().cmp(&y.len()).then_with(|| a.cmp(b))
}

/// Splits off the leading run of ASCII digits.
fn split_digits(s: &[u8]) -> (&[u8], &[u8]) {
    let end = s
        .iter()
        .position(|c| !c.is_ascii_digit())
        .unwrap_or(s.len());
    s.split_at(end)
}

/// Compares two digit runs by value without parsing (no overflow).
fn cmp_digit_runs(a: &[u8], b: &[u8]) -> Ordering {
    let strip = |s: &[u8]| -> usize { s.iter().take_while(|&&c| c == b'0').count() };
    let (a, b) = (&a[strip(a)..], &b[strip(b)..]);
    a.len().cmp(&b.len()).then_with(|| a.cmp(b))
}

/// The visible files in `dir` whose names satisfy `keep`, in natural order.
fn list_dir(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            Error::input(dir, "directory not found")
        } else {
            Error::io(dir, e)
        }
    })?;
    let mut names = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !keep(&name) {
            continue;
        }
        if entry.path().is_file() {
            names.push(name);
        }
    }
    names.sort_by(|a, b| natural_cmp(a, b));
    Ok(names.into_iter().map(|n| dir.join(n)).collect())
}

/// The files a directory or glob input names, in natural order.
///
/// A directory gives its files whose extension satisfies `ext_ok`
/// (`what` names them in messages, e.g. `.tif/.tiff`); a pattern gives the
/// files of its directory whose names match it. No match is an input error
/// naming the directory or the pattern.
pub(crate) fn stack_files(
    path: &str,
    what: &str,
    ext_ok: impl Fn(&str) -> bool,
) -> Result<Vec<PathBuf>> {
    let p = Path::new(path);
    if p.is_dir() {
        let files = list_dir(p, |n| ext_ok(&n.to_ascii_lowercase()))?;
        if files.is_empty() {
            return Err(Error::input(
                p,
                format!("the directory holds no {what} files (expected a stack of slices)"),
            ));
        }
        return Ok(files);
    }
    let pattern = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::input(
            path,
            format!(
                "the directory {} of the pattern does not exist",
                dir.display()
            ),
        ));
    }
    let files = list_dir(&dir, |n| glob_match(&pattern, n))?;
    if files.is_empty() {
        return Err(Error::input(
            path,
            format!(
                "no file in {} matches the pattern '{pattern}'",
                dir.display()
            ),
        ));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_compares_numbers_by_value() {
        let mut v = vec![
            "slice_10.tif",
            "slice_2.tif",
            "slice_1.tif",
            "slice_002.tif",
            "slice_100.tif",
            "a.tif",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.tif",
                "slice_1.tif",
                "slice_002.tif",
                "slice_2.tif",
                "slice_10.tif",
                "slice_100.tif"
            ]
        );
        let long = "9".repeat(40);
        assert_eq!(natural_cmp(&format!("x{long}"), "x1"), Ordering::Greater);
    }

    #[test]
    fn glob_matches_stars_and_question_marks() {
        assert!(glob_match("slice_*.tif", "slice_12.tif"));
        assert!(glob_match("slice_*.tif", "slice_.tif"));
        assert!(!glob_match("slice_*.tif", "slice_12.tiff"));
        assert!(glob_match("s?ice*", "slice_1"));
        assert!(!glob_match("s?ice", "sice"));
        assert!(glob_match("*a*b*", "xxaxxbxx"));
        assert!(!glob_match("*a*b", "xxbxxa"));
        assert!(glob_match("*", ""));
    }
}
