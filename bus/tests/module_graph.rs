#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code
//! The bus crate's modules form no cycle: each module's code (its unit tests aside, which may
//! use the whole crate) names only modules below it. Read from the sources, so a new
//! `use crate::…` that closes a loop fails here, not in a reviewer's head.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path (`bench::probe`) → the text of its non-test code, comments dropped.
fn modules(src: &Path) -> BTreeMap<String, String> {
    let mut found = BTreeMap::new();
    let mut dirs = vec![src.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir)
            .expect("bus/src is readable")
            .flatten()
        {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path
                .strip_prefix(src)
                .expect("under src")
                .with_extension("");
            let mut parts: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if parts.last().is_some_and(|p| p == "mod") {
                parts.pop();
            }
            if parts == ["lib"] {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("a source file is readable");
            // Unit tests sit at the end of a file, after `#[cfg(test)] mod tests`.
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
            let code: Vec<&str> = code
                .lines()
                .filter(|l| !l.trim_start().starts_with("//"))
                .collect();
            found.insert(parts.join("::"), code.join("\n"));
        }
    }
    found
}

/// The modules `code` (of module `name`) names: `crate::a`, `crate::a::b` if that is a
/// module, and `super::b` for a sibling.
fn uses(
    name: &str,
    code: &str,
    all: &BTreeMap<String, String>,
) -> Result<BTreeSet<String>, String> {
    let mut to = BTreeSet::new();
    let parent = name.rsplit_once("::").map(|(p, _)| p);
    for (head, prefix) in [("crate::", None), ("super::", parent)] {
        for (i, _) in code.match_indices(head) {
            let rest = &code[i + head.len()..];
            let words: Vec<&str> = rest
                .split("::")
                .take(2)
                .map(|w| {
                    w.split(|c: char| !c.is_alphanumeric() && c != '_')
                        .next()
                        .unwrap_or("")
                })
                .collect();
            let first = match prefix {
                Some(p) => format!("{p}::{}", words[0]),
                None if head == "super::" => continue,
                None => words[0].to_string(),
            };
            let nested = words.get(1).map(|w| format!("{first}::{w}"));
            let target = match nested {
                Some(n) if all.contains_key(&n) => n,
                _ => first,
            };
            if !all.contains_key(&target) {
                // The crate root only re-exports; naming it hides the module really used.
                return Err(format!(
                    "`{name}` names `crate::{}`, not a module",
                    words[0]
                ));
            }
            if target != name && !name.starts_with(&format!("{target}::")) {
                to.insert(target);
            }
        }
    }
    Ok(to)
}

/// A cycle of `graph`, if it has one.
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        done: &mut BTreeSet<String>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|p| p == n) {
            let mut found = path[at..].to_vec();
            found.push(n.to_string());
            return Some(found);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, graph, done, path) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut done, &mut Vec::new()))
}

#[test]
fn the_modules_of_the_bus_form_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let all = modules(&src);
    assert!(
        all.contains_key("bell") && all.contains_key("bench::probe"),
        "{:?}",
        all.keys()
    );
    let graph: BTreeMap<String, BTreeSet<String>> = all
        .iter()
        .map(|(name, code)| uses(name, code, &all).map(|to| (name.clone(), to)))
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("{e}"));
    // The reading itself works: the waiter sleeps on the doorbells.
    assert!(graph["waiter"].contains("bell"), "{graph:?}");
    assert_eq!(cycle(&graph), None, "{graph:#?}");
}

#[test]
fn a_cycle_is_found() {
    let graph: BTreeMap<String, BTreeSet<String>> = [
        ("a", &["b"][..]),
        ("b", &["c"][..]),
        ("c", &["a"][..]),
        ("d", &[][..]),
    ]
    .iter()
    .map(|(n, to)| (n.to_string(), to.iter().map(|t| t.to_string()).collect()))
    .collect();
    assert_eq!(
        cycle(&graph),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}
