//! The module graph of the composite crate (issue 28): no two modules import each other, directly
//! or through others. A module is a top-level file or folder of `src/` (a folder's files are one
//! module: `spec/derive.rs` belongs to `spec`); an import is a `crate::m` path in code (comments
//! and doc links do not count), a `crate::item` path to an item that `lib.rs` re-exports from
//! `m`, or a name brought in by `use crate::{…}`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The code of a file with every `//` comment (doc comments too) and every string literal's
/// contents removed.
fn code(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = ' ';
        let mut kept = String::new();
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if !in_str && c == '/' && chars.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' {
                in_str = !in_str;
                kept.push(c);
            } else if !in_str {
                kept.push(c);
            }
            prev = c;
            i += 1;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    out
}

/// The module a file belongs to.
fn module_of(path: &Path) -> String {
    let rel = path.strip_prefix(src()).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.trim_end_matches(".rs").to_string()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Every identifier path `crate::a::b…` in `code`, as its segments, with `use crate::{x, y::z}`
/// groups expanded to one path per entry (its first segment is what matters here).
fn crate_paths(code: &str) -> Vec<Vec<String>> {
    let mut paths = vec![];
    let bytes: Vec<char> = code.chars().collect();
    let mut i = 0;
    let key: Vec<char> = "crate::".chars().collect();
    while i + key.len() <= bytes.len() {
        let before_ok = i == 0 || !(bytes[i - 1].is_alphanumeric() || bytes[i - 1] == '_');
        if before_ok && bytes[i..i + key.len()] == key[..] {
            i += key.len();
            if bytes.get(i) == Some(&'{') {
                // A group: split its top-level entries.
                let mut depth = 0;
                let mut entry = String::new();
                while i < bytes.len() {
                    let c = bytes[i];
                    match c {
                        '{' => {
                            depth += 1;
                            if depth > 1 {
                                entry.push(c);
                            }
                        }
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                paths.push(segments(&entry));
                                break;
                            }
                            entry.push(c);
                        }
                        ',' if depth == 1 => {
                            paths.push(segments(&entry));
                            entry.clear();
                        }
                        _ => entry.push(c),
                    }
                    i += 1;
                }
            } else {
                let mut entry = String::new();
                while i < bytes.len() && (bytes[i].is_alphanumeric() || bytes[i] == '_' || bytes[i] == ':') {
                    entry.push(bytes[i]);
                    i += 1;
                }
                paths.push(segments(&entry));
            }
        } else {
            i += 1;
        }
    }
    paths.into_iter().filter(|p| !p.is_empty()).collect()
}

fn segments(entry: &str) -> Vec<String> {
    entry.split("::").map(|s| s.trim().trim_start_matches('{').to_string()).filter(|s| !s.is_empty()).take(1).collect()
}

/// lib.rs's `pub use m::{a, b}` / `pub use m::a`: re-exported name → module.
fn reexports(lib: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let code = code(lib);
    let mut rest = code.as_str();
    while let Some(k) = rest.find("pub use ") {
        rest = &rest[k + 8..];
        let end = rest.find(';').unwrap();
        let stmt: String = rest[..end].split_whitespace().collect();
        let (module, names) = stmt.split_once("::").unwrap();
        let names = names.trim_start_matches('{').trim_end_matches('}');
        for name in names.split(',').filter(|n| !n.is_empty()) {
            map.insert(name.split("::").last().unwrap().to_string(), module.to_string());
        }
        rest = &rest[end..];
    }
    map
}

/// The import graph: module → the modules it imports.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut files = vec![];
    rust_files(&src(), &mut files);
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(f)).filter(|m| m != "lib").collect();
    let names = reexports(&lib);
    let mut g: BTreeMap<String, BTreeSet<String>> = modules.iter().map(|m| (m.clone(), BTreeSet::new())).collect();
    for f in &files {
        let from = module_of(f);
        if from == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        for path in crate_paths(&code(&text)) {
            let first = &path[0];
            let to = if modules.contains(first) { Some(first.clone()) } else { names.get(first).cloned() };
            if let Some(to) = to.filter(|t| *t != from) {
                g.get_mut(&from).unwrap().insert(to);
            }
        }
    }
    g
}

/// A cycle through `start`, if any (depth-first).
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(g: &BTreeMap<String, BTreeSet<String>>, m: &str, stack: &mut Vec<String>, done: &mut BTreeSet<String>) -> Option<Vec<String>> {
        if let Some(k) = stack.iter().position(|s| s == m) {
            let mut c = stack[k..].to_vec();
            c.push(m.to_string());
            return Some(c);
        }
        if done.contains(m) {
            return None;
        }
        stack.push(m.to_string());
        for next in &g[m] {
            if let Some(c) = visit(g, next, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        if let Some(c) = visit(g, m, &mut vec![], &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_two_modules_of_composite_import_each_other() {
    let g = graph();
    // The parser sees the imports that are there (a graph without edges has no cycle either).
    for (from, to) in [("chain", "metrics"), ("scenario", "state"), ("spec", "varying"), ("chain_spec", "chain"), ("truth", "projection")] {
        assert!(g[from].contains(to), "{from} → {to} not found: {g:?}");
    }
    let listing: Vec<String> = g.iter().map(|(m, to)| format!("{m} → {}", to.iter().cloned().collect::<Vec<_>>().join(", "))).collect();
    if let Some(c) = cycle(&g) {
        panic!("an import cycle: {}\nthe graph:\n{}", c.join(" → "), listing.join("\n"));
    }
}

/// The detector itself: a hand-made graph with a cycle is found, one without is not; the parser
/// reads groups, re-exports and skips comments and strings.
#[test]
fn the_cycle_detector_finds_a_planted_cycle_and_reads_imports() {
    let g = |edges: &[(&str, &str)]| {
        let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in edges {
            g.entry(a.to_string()).or_default().insert(b.to_string());
            g.entry(b.to_string()).or_default();
        }
        g
    };
    assert_eq!(cycle(&g(&[("a", "b"), ("b", "c"), ("c", "a")])), Some(vec!["a".into(), "b".into(), "c".into(), "a".into()]));
    assert_eq!(cycle(&g(&[("a", "b"), ("b", "c"), ("a", "c")])), None);
    let text = "use crate::{alpha::X, beta, gamma::{Y, Z}};\n// crate::delta in a comment\nlet s = \"crate::eps\"; crate::zeta::f();\n";
    let firsts: Vec<String> = crate_paths(&code(text)).into_iter().map(|p| p[0].clone()).collect();
    assert_eq!(firsts, ["alpha", "beta", "gamma", "zeta"]);
    let names = reexports("pub use a::{B, c::D};\npub use e::F;\n");
    assert_eq!(names.get("B").map(String::as_str), Some("a"));
    assert_eq!(names.get("D").map(String::as_str), Some("a"));
    assert_eq!(names.get("F").map(String::as_str), Some("e"));
}
