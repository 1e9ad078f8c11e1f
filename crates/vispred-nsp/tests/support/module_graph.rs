//! Reading a crate's module graph from its sources, for the layering tests of vispred-nsp
//! (`tests/layering.rs`) and of the binary (`crates/vispred/tests/layering.rs`, which includes
//! this file by path): which top-level modules each top-level module names through `crate::`
//! paths, and cycles in that graph.

#![allow(dead_code)] // each including test uses its own part

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Which top-level modules each top-level module uses.
pub type Graph = BTreeMap<String, BTreeSet<String>>;

/// The graph of the crate whose sources are in `src`. Files and folders named in `roots`
/// (`lib.rs`, `main.rs`, `bin`) sit above every module and are left out; `resolve` maps a
/// path's first segment to the module it stands for (a root re-export to its module).
pub fn module_graph(src: &Path, roots: &[&str], resolve: impl Fn(String) -> String) -> Graph {
    let mut files = Vec::new();
    sources(src, &mut files);
    let mut graph = Graph::new();
    for file in files {
        let Some(module) = top_module(src, &file, roots) else { continue };
        let text = std::fs::read_to_string(&file).unwrap();
        let used = crate_paths(&text).into_iter().map(&resolve);
        let uses = graph.entry(module.clone()).or_default();
        uses.extend(used.filter(|m| *m != module));
    }
    graph
}

/// Every `.rs` file under `dir`, recursively.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file belongs to (`src/api/state.rs` → `api`, `src/engine.rs` →
/// `engine`); `None` for the roots.
fn top_module(src: &Path, file: &Path, roots: &[&str]) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    if roots.contains(&first.as_str()) {
        return None;
    }
    Some(first.trim_end_matches(".rs").to_string())
}

/// The first segments of the `crate::` paths in `text`, comments left out.
pub fn crate_paths(text: &str) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        for (i, _) in code.match_indices("crate::") {
            let before = code[..i].chars().next_back();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // e.g. `vispred_crate::`
            }
            let rest = &code[i + "crate::".len()..];
            match rest.strip_prefix('{') {
                Some(group) => used.extend(group_heads(group).into_iter().map(&ident)),
                None => {
                    used.insert(ident(rest));
                }
            }
        }
    }
    used.retain(|m| !m.is_empty());
    used
}

/// `a::X, b, d::{E, F}}...`: the start of each item at the group's top level.
fn group_heads(group: &str) -> Vec<&str> {
    let mut heads = Vec::new();
    let (mut depth, mut start) = (0, true);
    for (j, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => start = true,
            c if start && !c.is_whitespace() => {
                heads.push(&group[j..]);
                start = false;
            }
            _ => {}
        }
    }
    heads
}

/// What a crate root re-exports, by name: `pub use exit::Exit;` → `Exit` → `exit`, so a path
/// `crate::Exit` is a use of `exit`.
pub fn root_reexports(root: &str) -> BTreeMap<String, String> {
    let mut names = BTreeMap::new();
    for line in root.lines() {
        let Some(path) = line.trim().strip_prefix("pub use ").and_then(|p| p.strip_suffix(';')) else { continue };
        let path = path.trim_start_matches("crate::").trim_start_matches("self::");
        let Some((module, _)) = path.split_once("::") else { continue };
        let item = path.rsplit("::").next().unwrap_or(path);
        let item = item.rsplit(" as ").next().unwrap_or(item).trim();
        names.insert(item.to_string(), module.to_string());
    }
    names
}

/// A cycle through `start` in `graph`, as a path of modules, if there is one.
pub fn cycle_from(graph: &Graph, start: &str) -> Option<Vec<String>> {
    let mut stack = vec![(start.to_string(), vec![start.to_string()])];
    let mut seen = BTreeSet::new();
    while let Some((node, path)) = stack.pop() {
        for next in graph.get(&node).into_iter().flatten() {
            if next == start {
                let mut cycle = path.clone();
                cycle.push(start.to_string());
                return Some(cycle);
            }
            if seen.insert(next.clone()) {
                let mut p = path.clone();
                p.push(next.clone());
                stack.push((next.clone(), p));
            }
        }
    }
    None
}

/// Every cycle of `graph`, each as `a → b → a`.
pub fn cycles(graph: &Graph) -> Vec<String> {
    graph.keys().filter_map(|m| cycle_from(graph, m)).map(|c| c.join(" → ")).collect()
}

/// The modules `from` uses, directly or through others.
pub fn reachable(graph: &Graph, from: &str) -> BTreeSet<String> {
    let mut reach = BTreeSet::new();
    let mut todo = vec![from.to_string()];
    while let Some(n) = todo.pop() {
        for next in graph.get(&n).into_iter().flatten() {
            if reach.insert(next.clone()) {
                todo.push(next.clone());
            }
        }
    }
    reach
}

#[test]
fn the_reader_finds_plain_grouped_and_nested_paths() {
    let text = "use crate::a::X;\nuse crate::{b::Y, c, d::{E, F}};\nlet z = crate::e::f(); // crate::g\n";
    let found: Vec<String> = crate_paths(text).into_iter().collect();
    assert_eq!(found, ["a", "b", "c", "d", "e"]);
}

#[test]
fn a_root_reexport_counts_as_its_module() {
    let names = root_reexports("mod exit;\npub use exit::Exit;\npub use config::X as Y;\n");
    assert_eq!(names.get("Exit").map(String::as_str), Some("exit"));
    assert_eq!(names.get("Y").map(String::as_str), Some("config"));
}

#[test]
fn a_cycle_is_reported_as_a_path_and_reach_follows_edges() {
    let graph: Graph = [
        ("a".to_string(), BTreeSet::from(["b".to_string()])),
        ("b".to_string(), BTreeSet::from(["c".to_string()])),
        ("c".to_string(), BTreeSet::from(["a".to_string()])),
    ]
    .into();
    assert_eq!(cycle_from(&graph, "a").unwrap(), ["a", "b", "c", "a"]);
    assert_eq!(reachable(&graph, "a"), BTreeSet::from(["a".to_string(), "b".to_string(), "c".to_string()]));
    let dag: Graph = [("a".to_string(), BTreeSet::from(["b".to_string()]))].into();
    assert_eq!(cycle_from(&dag, "a"), None);
    assert!(cycles(&dag).is_empty());
}
