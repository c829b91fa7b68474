//! The engine's modules form a hierarchy: no module imports a module that imports it back
//! (directly or through others), and nothing inside the crate imports through the crate root's
//! re-exports (an item is imported from the module that defines it).
//!
//! The graph is read from the sources: an edge `a → b` for every `crate::…`, `super::…` or
//! `$crate::…` path in module `a` (outside comments and its `#[cfg(test)]` tests) that names
//! module `b`; a parent's `pub use child::…` is an edge like any other.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path of a source file (`src/shield/rows.rs` → `shield::rows`, `src/lib.rs` → ``).
fn module_of(rel: &Path) -> String {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts.join("::")
}

fn sources(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).unwrap();
            out.insert(module_of(rel), std::fs::read_to_string(&path).unwrap());
        }
    }
}

/// The code of a file without comments and without its `#[cfg(test)] mod tests`.
fn code(src: &str) -> String {
    let mut out = String::new();
    let lines: Vec<&str> = src.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]")
            && lines
                .get(i + 1)
                .is_some_and(|n| n.trim_start().starts_with("mod tests"))
        {
            break;
        }
        if t.starts_with("//") {
            continue;
        }
        let line = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Every path a piece of code names after `crate::`, `$crate::`, `super::` or `self::`, and
/// every `use` of a child module (`use rows::X`), resolved from module `m` to a list of segments
/// (groups `{a, b::c}` expanded).
fn paths(modules: &BTreeSet<String>, m: &str, code: &str) -> Vec<Vec<String>> {
    let own: Vec<String> = m
        .split("::")
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    let parent: Vec<String> = own[..own.len().saturating_sub(1)].to_vec();
    let child = |name: &str| {
        let mut p = own.clone();
        p.push(name.to_string());
        modules.contains(&p.join("::"))
    };
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut i = 0;
    while i < code.len() {
        if !code.is_char_boundary(i) {
            i += 1;
            continue;
        }
        let rest = &code[i..];
        let (base, skip) = if rest.starts_with("$crate::") {
            (Vec::new(), 8)
        } else if rest.starts_with("crate::") && (i == 0 || !is_ident(bytes[i - 1])) {
            (Vec::new(), 7)
        } else if rest.starts_with("super::") && (i == 0 || !is_ident(bytes[i - 1])) {
            (parent.clone(), 7)
        } else if rest.starts_with("self::") && (i == 0 || !is_ident(bytes[i - 1])) {
            (own.clone(), 6)
        } else if rest.starts_with("use ")
            && (i == 0 || !is_ident(bytes[i - 1]))
            && rest[4..]
                .split("::")
                .next()
                .is_some_and(|first| child(first.trim()))
        {
            (own.clone(), 4)
        } else {
            i += 1;
            continue;
        };
        i += skip;
        let (found, used) = chain(&code[i..], base);
        out.extend(found);
        i += used.max(1);
    }
    out
}

fn is_ident(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// The paths of `a::b::c`, `a::{b, c::d}`; returns them and the bytes read.
fn chain(s: &str, mut base: Vec<String>) -> (Vec<Vec<String>>, usize) {
    let bytes = s.as_bytes();
    let mut i = 0;
    loop {
        let start = i;
        while i < bytes.len() && is_ident(bytes[i]) {
            i += 1;
        }
        if i > start {
            base.push(s[start..i].to_string());
        }
        let group = if s[i..].starts_with("::{") {
            Some(i + 3)
        } else if i == 0 && s.starts_with('{') {
            Some(1)
        } else {
            None
        };
        if let Some(body_start) = group {
            // A group: split at the top-level commas.
            let mut depth = 1;
            let mut j = body_start;
            while j < bytes.len() && depth > 0 {
                match bytes[j] {
                    b'{' => depth += 1,
                    b'}' => depth -= 1,
                    _ => {}
                }
                j += 1;
            }
            let body = &s[body_start..j - 1];
            let mut items = Vec::new();
            let mut d = 0;
            let mut last = 0;
            for (k, c) in body.char_indices() {
                match c {
                    '{' => d += 1,
                    '}' => d -= 1,
                    ',' if d == 0 => {
                        items.push(&body[last..k]);
                        last = k + 1;
                    }
                    _ => {}
                }
            }
            items.push(&body[last..]);
            let mut out = Vec::new();
            for item in items {
                let item = item.trim();
                if item.is_empty() {
                    continue;
                }
                let (found, _) = chain(item, base.clone());
                out.extend(found);
            }
            return (out, j);
        }
        if s[i..].starts_with("::") {
            i += 2;
            continue;
        }
        return (vec![base], i);
    }
}

/// The module a path names: its longest prefix that is a module.
fn target(modules: &BTreeSet<String>, path: &[String]) -> String {
    (0..=path.len())
        .rev()
        .map(|k| path[..k].join("::"))
        .find(|p| modules.contains(p))
        .unwrap_or_default()
}

struct Graph {
    edges: BTreeMap<String, BTreeSet<String>>,
    through_root: Vec<(String, String)>,
}

fn graph(files: &BTreeMap<String, String>) -> Graph {
    let modules: BTreeSet<String> = files.keys().cloned().collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut through_root = Vec::new();
    for (m, src) in files {
        for p in paths(&modules, m, &code(src)) {
            let t = target(&modules, &p);
            if t.is_empty() && !m.is_empty() {
                through_root.push((m.clone(), p.join("::")));
            }
            if t != *m && !t.is_empty() {
                edges.entry(m.clone()).or_default().insert(t);
            }
        }
    }
    Graph {
        edges,
        through_root,
    }
}

/// The cycles of the graph (one per strongly connected component with more than one module).
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    fn reach(edges: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.to_string()];
        while let Some(n) = stack.pop() {
            for t in edges.get(&n).into_iter().flatten() {
                if seen.insert(t.clone()) {
                    stack.push(t.clone());
                }
            }
        }
        seen
    }
    let mut out = Vec::new();
    let mut done = BTreeSet::new();
    for m in edges.keys() {
        if done.contains(m) {
            continue;
        }
        let r = reach(edges, m);
        if r.contains(m) {
            let comp: Vec<String> = r
                .iter()
                .filter(|n| reach(edges, n).contains(m))
                .cloned()
                .collect();
            done.extend(comp.iter().cloned());
            out.push(comp);
        }
    }
    out
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = BTreeMap::new();
    sources(&root, &root, &mut files);
    let g = graph(&files);
    // The reader sees the imports it must see (a reader that saw nothing would pass).
    for (from, to) in [
        ("shield::filter", "shield::rows"),
        ("shield::rows", "barrier"),
        ("batch", "shield"),
        ("mpc::solver", "mpc::problem"),
        ("shield", "shield::filter"),
        ("settings", "schema"),
    ] {
        assert!(
            g.edges.get(from).is_some_and(|t| t.contains(to)),
            "expected an import {from} → {to}; read {:?}",
            g.edges.get(from)
        );
    }
    assert!(
        g.through_root.is_empty(),
        "imports through the crate root (import from the defining module): {:?}",
        g.through_root
    );
    let c = cycles(&g.edges);
    assert!(c.is_empty(), "modules that import each other: {c:?}");
}

#[test]
fn the_check_finds_a_cycle_and_an_import_through_the_root() {
    let files: BTreeMap<String, String> = [
        ("", "mod a;\nmod b;\npub use a::X;\n"),
        ("a", "use crate::b::Y;\npub struct X;\n"),
        (
            "b",
            "// use crate::c::Z; (a comment)\nuse crate::{a::X, Error};\npub struct Y;\n",
        ),
        (
            "c",
            "use super::a::X;\n#[cfg(test)]\nmod tests {\n use crate::b::Y;\n}\n",
        ),
    ]
    .into_iter()
    .map(|(m, s)| (m.to_string(), s.to_string()))
    .collect();
    let g = graph(&files);
    assert_eq!(
        cycles(&g.edges),
        vec![vec!["a".to_string(), "b".to_string()]]
    );
    assert_eq!(g.through_root, vec![("b".to_string(), "Error".to_string())]);
    assert_eq!(g.edges["c"], BTreeSet::from(["a".to_string()]));
}
