//! The layer order of the crate docs (src/lib.rs, "# Layers") is the order the
//! code keeps: every `crate::X`, `crease::X` and `super::X` path in
//! `src/**/*.rs` (comments and string literals aside, test modules included)
//! names a top-level module X at or below its own, and docs/how-it-works.md
//! lists the same order. A new upward import fails here, naming the file.
//!
//! The documented list is a text block, one layer a line: the module names
//! before the description, comma-separated. A module may import from any
//! line above its own, and from the modules left of it on its line.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The modules of the first text block after `marker` in `doc`, bottom layer
/// first (module names: the comma-separated words before two spaces).
fn documented_order(doc: &str, marker: &str) -> Vec<String> {
    let after = &doc[doc.find(marker).unwrap_or_else(|| panic!("no {marker:?}"))..];
    let mut lines = after
        .lines()
        .skip_while(|l| !l.trim_start().contains("```"));
    lines.next();
    let mut order = Vec::new();
    for line in lines {
        let line = line.trim_start_matches("//!").trim_start();
        if line.starts_with("```") {
            break;
        }
        let names = line.split("  ").next().unwrap_or("");
        if line.starts_with(|c: char| c.is_ascii_lowercase()) {
            order.extend(names.split(',').map(|n| n.trim().to_string()));
        }
    }
    order
}

/// The source with comments and string/char literals blanked out.
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        let rest = &src[i..];
        if rest.starts_with("//") {
            let end = rest.find('\n').unwrap_or(rest.len());
            i += end;
        } else if rest.starts_with("/*") {
            let (mut depth, mut j) = (0, i);
            while j < b.len() {
                if src[j..].starts_with("/*") {
                    depth += 1;
                    j += 2;
                } else if src[j..].starts_with("*/") {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            i = j;
        } else if let Some(hashes) = raw_string_start(rest) {
            let close = format!("\"{}", "#".repeat(hashes));
            let body = 2 + hashes;
            let end = rest[body..]
                .find(&close)
                .map_or(rest.len(), |e| body + e + close.len());
            out.push_str("\"\"");
            i += end;
        } else if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            out.push_str("\"\"");
            i = j + 1;
        } else if b[i] == b'\'' {
            // A char literal ('x', '\n', '\u{..}', '"'), else a lifetime.
            let lit = rest.char_indices().nth(2).filter(|&(_, c)| c == '\'');
            if rest[1..].starts_with('\\') {
                i += 3 + rest
                    .get(3..)
                    .and_then(|r| r.find('\''))
                    .map_or(0, |e| e + 1);
                out.push_str("' '");
            } else if let Some((k, _)) = lit {
                out.push_str("' '");
                i += k + 1;
            } else {
                out.push('\'');
                i += 1;
            }
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// `Some(#count)` if `s` opens a raw string (`r"`, `r#"`, `br"` ...).
fn raw_string_start(s: &str) -> Option<usize> {
    let s = s.strip_prefix('b').unwrap_or(s);
    let s = s.strip_prefix('r')?;
    let hashes = s.len() - s.trim_start_matches('#').len();
    s[hashes..].starts_with('"').then_some(hashes)
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The top-level modules a file's code names, with `module` (its path inside
/// the crate, e.g. `["mesh", "sharp_edges", "truth_mesh"]`) resolving `super`.
fn imports(code: &str, module: &[String], modules: &BTreeSet<String>) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let chars: Vec<char> = code.chars().collect();
    let word_at =
        |i: usize| -> String { chars[i..].iter().take_while(|&&c| is_ident(c)).collect() };
    let mut i = 0;
    while i < chars.len() {
        let prev = if i == 0 { ' ' } else { chars[i - 1] };
        if !is_ident(chars[i]) || is_ident(prev) || prev == '$' || prev == ':' {
            i += 1;
            continue;
        }
        let word = word_at(i);
        let mut j = i + word.len();
        let root_path = match word.as_str() {
            "crate" | "crease" => true,
            "super" => {
                let mut supers = 1;
                while chars[j..].starts_with(&[':', ':', 's', 'u', 'p', 'e', 'r']) {
                    supers += 1;
                    j += 7;
                }
                supers >= module.len()
            }
            _ => false,
        };
        if root_path && chars[j..].starts_with(&[':', ':']) {
            j += 2;
            if chars.get(j) == Some(&'{') {
                // A group: every name at depth 1 that starts a path.
                let (mut depth, mut expect) = (0, true);
                while j < chars.len() {
                    match chars[j] {
                        '{' => {
                            depth += 1;
                            expect = depth == 1;
                        }
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        ',' => expect = depth == 1,
                        c if c.is_whitespace() => {}
                        c if is_ident(c) && expect => {
                            found.insert(word_at(j));
                            expect = false;
                        }
                        _ => expect = false,
                    }
                    j += 1;
                }
            } else {
                found.insert(word_at(j));
            }
        }
        i = j.max(i + 1);
    }
    found.retain(|m| modules.contains(m) && Some(m) != module.first());
    found
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// A file's module path: `src/mesh/sharp_edges/mod.rs` → mesh, sharp_edges.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The violations of `order` by `files` (module path → code): "file: a
/// imports b, which is above it".
fn violations(order: &[String], files: &BTreeMap<String, (Vec<String>, String)>) -> Vec<String> {
    let rank: BTreeMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    let modules: BTreeSet<String> = order.iter().cloned().collect();
    let mut bad = Vec::new();
    for (name, (module, code)) in files {
        let Some(&own) = module.first().and_then(|m| rank.get(m.as_str())) else {
            bad.push(format!(
                "{name}: module {module:?} is not in the documented order"
            ));
            continue;
        };
        for target in imports(code, module, &modules) {
            if rank[target.as_str()] > own {
                bad.push(format!(
                    "{name}: {} imports {target}, which is above it",
                    module[0]
                ));
            }
        }
    }
    bad
}

fn crate_files() -> BTreeMap<String, (Vec<String>, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut paths = Vec::new();
    rust_files(&src, &mut paths);
    let mut files = BTreeMap::new();
    for p in paths {
        let module = module_path(&src, &p);
        if module == ["lib"] {
            continue; // the root declares every module and re-exports the API
        }
        let code = code_only(&fs::read_to_string(&p).unwrap());
        files.insert(
            p.strip_prefix(&src).unwrap().display().to_string(),
            (module, code),
        );
    }
    files
}

fn lib_order() -> Vec<String> {
    let lib = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    documented_order(&lib, "//! # Layers")
}

#[test]
fn imports_run_down_the_documented_layers() {
    let order = lib_order();
    let bad = violations(&order, &crate_files());
    assert!(
        bad.is_empty(),
        "upward imports (order {order:?}):\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_module_is_in_the_documented_order_once() {
    let order = lib_order();
    let listed: BTreeSet<&String> = order.iter().collect();
    assert_eq!(
        listed.len(),
        order.len(),
        "a module listed twice: {order:?}"
    );
    let actual: BTreeSet<String> = crate_files()
        .into_values()
        .map(|(m, _)| m[0].clone())
        .collect();
    let listed: BTreeSet<String> = order.iter().cloned().collect();
    assert_eq!(
        listed, actual,
        "the documented layers and src/ name different modules"
    );
}

#[test]
fn how_it_works_lists_the_same_order() {
    let doc =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/how-it-works.md"))
            .unwrap();
    assert_eq!(documented_order(&doc, "**Layers.**"), lib_order());
}

#[test]
fn an_upward_import_is_caught() {
    let order: Vec<String> = ["error", "grid", "mesh", "synth"]
        .map(String::from)
        .to_vec();
    let file = |module: &[&str], code: &str| {
        let m = module.iter().map(|s| s.to_string()).collect();
        (m, code_only(code))
    };
    let mut files = BTreeMap::new();
    files.insert(
        "ok".into(),
        file(&["synth"], "use crate::{error::Error, mesh};"),
    );
    files.insert(
        "comment".into(),
        file(&["grid"], "// crate::synth\nlet s = \"crate::mesh\";"),
    );
    files.insert(
        "lifetime".into(),
        file(
            &["grid"],
            "fn f<'a>(c: char) { if c == '\"' { crate::error::x() } }",
        ),
    );
    assert_eq!(violations(&order, &files), Vec::<String>::new());
    files.insert(
        "up".into(),
        file(&["mesh", "truth"], "use crate::synth::GroundTruth;"),
    );
    files.insert(
        "group".into(),
        file(
            &["grid"],
            "use crate::{\n    error::Result,\n    mesh::X,\n};",
        ),
    );
    files.insert(
        "bin".into(),
        file(&["error"], "let g = crease::grid::Grid::new();"),
    );
    files.insert(
        "super".into(),
        file(&["grid", "bits"], "use super::super::synth::Shape;"),
    );
    assert_eq!(
        violations(&order, &files),
        [
            "bin: error imports grid, which is above it",
            "group: grid imports mesh, which is above it",
            "super: grid imports synth, which is above it",
            "up: mesh imports synth, which is above it",
        ]
    );
}
