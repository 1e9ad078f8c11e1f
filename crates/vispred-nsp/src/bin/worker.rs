//! A stand-alone NSP worker process (for tests and benchmarks; the vispred binary serves the
//! same protocol from a hidden subcommand).

fn main() {
    if let Err(e) = vispred_nsp::worker::serve_stdio() {
        eprintln!("vispred-nsp-worker: {e}");
        std::process::exit(1);
    }
}
