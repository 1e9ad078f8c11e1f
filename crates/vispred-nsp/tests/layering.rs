//! The crate's top-level modules form layers (see the crate documentation in `src/lib.rs`):
//! a module may use modules below it, never one above. This test reads the sources and fails
//! on any `crate::` path that closes a cycle between top-level modules.

#[path = "support/module_graph.rs"]
mod module_graph;

use std::path::Path;

#[test]
fn top_level_modules_have_no_import_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = module_graph::module_graph(&src, &["lib.rs", "bin"], |m| m);
    assert!(graph.contains_key("engine") && graph.contains_key("api"), "the reader found the modules: {graph:?}");
    let cycles = module_graph::cycles(&graph);
    assert!(cycles.is_empty(), "import cycles between top-level modules:\n{}", cycles.join("\n"));
}
