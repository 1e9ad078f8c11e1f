//! A stand-alone NSP worker process (for tests and benchmarks; the vispred binary serves the
//! same protocol from a hidden subcommand).

use std::io::Write;

use vispred_nsp::worker::{WorkerError, serve_stdio};

fn main() {
    if let Err(e) = serve_stdio() {
        report(&e);
        std::process::exit(1);
    }
}

/// Stdout carries the protocol, so the worker's one diagnostic — why it stopped, with its
/// causes — goes to its own stderr, whose tail the parent reads to explain the worker's end.
fn report(error: &WorkerError) {
    let _ = writeln!(std::io::stderr().lock(), "vispred-nsp-worker: {}", vispred_core::error::chain(error));
}
