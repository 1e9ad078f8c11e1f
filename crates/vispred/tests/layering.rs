//! The binary's top-level modules form layers (see the crate documentation in `src/main.rs`):
//! a module may use modules below it, never one above. This test reads the sources and fails
//! on any `crate::` path that closes a cycle between top-level modules, and on any use of
//! `cmd` from the modules commands are built from. The graph reader is shared with
//! vispred-nsp's layering test.

#[path = "../../vispred-nsp/tests/support/module_graph.rs"]
mod module_graph;

use std::path::Path;

use module_graph::Graph;

/// The modules below `cmd`: a command uses them, they never use a command.
const BELOW_CMD: [&str; 5] = ["exit", "config", "cli", "results", "progress"];

fn src() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The graph, with `crate::Exit`-style paths through a root re-export counted as uses of
/// the module they come from.
fn graph() -> Graph {
    let reexports = module_graph::root_reexports(&std::fs::read_to_string(src().join("main.rs")).unwrap());
    module_graph::module_graph(&src(), &["main.rs"], |m| reexports.get(&m).cloned().unwrap_or(m))
}

#[test]
fn top_level_modules_have_no_import_cycle() {
    let cycles = module_graph::cycles(&graph());
    assert!(cycles.is_empty(), "import cycles between top-level modules:\n{}", cycles.join("\n"));
}

#[test]
fn the_modules_below_cmd_never_use_it() {
    let graph = graph();
    // A module renamed or removed would otherwise drop out of the check unnoticed.
    for m in BELOW_CMD {
        assert!(graph.contains_key(m), "`{m}` is no longer a top-level module: update BELOW_CMD and src/main.rs");
    }
    // Also through another module: `config` using `cli` using `cmd` counts.
    let wrong: Vec<&str> =
        BELOW_CMD.into_iter().filter(|m| module_graph::reachable(&graph, m).contains("cmd")).collect();
    assert!(wrong.is_empty(), "these modules use `crate::cmd`, directly or through another: {wrong:?}");
}

#[test]
fn the_crate_documentation_names_every_top_level_module() {
    let root = std::fs::read_to_string(src().join("main.rs")).unwrap();
    let doc: String = root.lines().filter_map(|l| l.strip_prefix("//!")).collect::<Vec<_>>().join("\n");
    let missing: Vec<String> = graph().into_keys().filter(|m| !doc.contains(&format!("`{m}`"))).collect();
    assert!(missing.is_empty(), "src/main.rs's layering does not name {missing:?}");
}
