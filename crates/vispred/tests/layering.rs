//! The binary's top-level modules form layers (see the crate documentation in `src/main.rs`):
//! a module may use modules below it, never one above. This test reads the sources and fails
//! on any `crate::` path that closes a cycle between top-level modules, and on any use of
//! `cmd` from the modules commands are built from.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The modules below `cmd`: a command uses them, they never use a command.
const BELOW_CMD: [&str; 5] = ["exit", "config", "cli", "results", "progress"];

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

/// The top-level module a file belongs to (`src/cmd/learn.rs` → `cmd`, `src/exit.rs` →
/// `exit`); `None` for the crate root, which sits above every module.
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.as_str() {
        "main.rs" => None,
        _ => Some(first.trim_end_matches(".rs").to_string()),
    }
}

/// The first segments of the `crate::` paths in `text`, comments left out.
fn crate_paths(text: &str) -> BTreeSet<String> {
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
            if let Some(group) = rest.strip_prefix('{') {
                // `crate::{a::X, b}`: the first segment of each item at the group's top level.
                let mut depth = 0;
                let mut start = true;
                for (j, c) in group.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => start = true,
                        c if start && !c.is_whitespace() => {
                            used.insert(ident(&group[j..]));
                            start = false;
                        }
                        _ => {}
                    }
                }
            } else {
                used.insert(ident(rest));
            }
        }
    }
    used.retain(|m| !m.is_empty());
    used
}

/// What the crate root re-exports, by name: `pub use exit::Exit;` → `Exit` → `exit`. A
/// path `crate::Exit` is a use of `exit`.
fn root_reexports(root: &str) -> BTreeMap<String, String> {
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

/// Which top-level modules each top-level module uses.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let reexports = root_reexports(&std::fs::read_to_string(src.join("main.rs")).unwrap());
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in files {
        let Some(module) = top_module(&src, &file) else { continue };
        let text = std::fs::read_to_string(&file).unwrap();
        let used = crate_paths(&text).into_iter().map(|m| reexports.get(&m).cloned().unwrap_or(m));
        let uses = graph.entry(module.clone()).or_default();
        uses.extend(used.filter(|m| *m != module));
    }
    graph
}

/// A cycle through `start` in `graph`, as a path of modules, if there is one.
fn cycle_from(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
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

#[test]
fn top_level_modules_have_no_import_cycle() {
    let graph = module_graph();
    let cycles: Vec<String> = graph.keys().filter_map(|m| cycle_from(&graph, m)).map(|c| c.join(" → ")).collect();
    assert!(cycles.is_empty(), "import cycles between top-level modules:\n{}", cycles.join("\n"));
}

#[test]
fn the_modules_below_cmd_never_use_it() {
    let graph = module_graph();
    // A module renamed or removed would otherwise drop out of the check unnoticed.
    for m in BELOW_CMD {
        assert!(graph.contains_key(m), "`{m}` is no longer a top-level module: update BELOW_CMD and src/main.rs");
    }
    let mut wrong = Vec::new();
    for m in BELOW_CMD {
        // Also through another module: `config` using `cli` using `cmd` counts.
        let mut reach = BTreeSet::new();
        let mut todo = vec![m.to_string()];
        while let Some(n) = todo.pop() {
            for next in graph.get(&n).into_iter().flatten() {
                if reach.insert(next.clone()) {
                    todo.push(next.clone());
                }
            }
        }
        if reach.contains("cmd") {
            wrong.push(m);
        }
    }
    assert!(wrong.is_empty(), "these modules use `crate::cmd`, directly or through another: {wrong:?}");
}

#[test]
fn the_crate_documentation_names_every_top_level_module() {
    let root = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/main.rs")).unwrap();
    let doc: String = root.lines().filter_map(|l| l.strip_prefix("//!")).collect::<Vec<_>>().join("\n");
    let missing: Vec<String> = module_graph().into_keys().filter(|m| !doc.contains(&format!("`{m}`"))).collect();
    assert!(missing.is_empty(), "src/main.rs's layering does not name {missing:?}");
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
fn a_cycle_is_reported_as_a_path() {
    let graph: BTreeMap<String, BTreeSet<String>> = [
        ("a".to_string(), BTreeSet::from(["b".to_string()])),
        ("b".to_string(), BTreeSet::from(["c".to_string()])),
        ("c".to_string(), BTreeSet::from(["a".to_string()])),
    ]
    .into();
    assert_eq!(cycle_from(&graph, "a").unwrap(), ["a", "b", "c", "a"]);
    let dag: BTreeMap<String, BTreeSet<String>> = [("a".to_string(), BTreeSet::from(["b".to_string()]))].into();
    assert_eq!(cycle_from(&dag, "a"), None);
}
