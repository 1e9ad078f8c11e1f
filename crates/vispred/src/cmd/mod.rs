//! One module per subcommand.

mod bench;
mod envs;
mod eval;
mod learn;
mod maple;
mod plan;
mod predicate;
mod render;
mod report;
pub mod setup;
mod sweep;
mod validate;
mod vlm;

use std::path::Path;

use crate::Exit;
use crate::cli::{Cli, Command};

/// Where `vispred bench learn` puts its runs by default.
pub fn bench_learn_runs() -> std::path::PathBuf {
    std::env::temp_dir().join("vispred-bench-learn")
}

pub fn run(cli: Cli) -> Result<u8, Exit> {
    match cli.command {
        Command::Plan(args) => plan::run(&args),
        Command::Validate(args) => validate::run(&args),
        Command::Bench(cmd) => bench::run(&cmd),
        Command::Vlm(cmd) => vlm::run(&cmd),
        Command::Envs(cmd) => envs::run(&cmd),
        Command::Render(args) => render::run(&args),
        Command::Predicate(cmd) => predicate::run(&cmd),
        Command::Eval(args) => eval::run(&args),
        Command::Learn(args) => learn::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Config(crate::cli::ConfigCommand::Keys) => {
            print!("{}", crate::config::print_keys());
            Ok(0)
        }
        Command::NspWorker => {
            // stdout carries the worker protocol: nothing else may be printed here.
            vispred_nsp::worker::serve_stdio().map_err(|e| Exit::input(format!("worker: {e}")))?;
            Ok(0)
        }
    }
}

/// Reads a text file, naming it in the error.
pub fn read_text(path: &Path) -> Result<String, Exit> {
    std::fs::read_to_string(path).map_err(|e| Exit::input(format!("cannot read {}: {}", path.display(), io_reason(&e))))
}

fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::InvalidData => "not UTF-8 text".into(),
        _ => e.to_string(),
    }
}

/// Reads and parses a PDDL domain and problem.
pub fn read_pddl(domain: &Path, problem: &Path) -> Result<(vispred_core::Domain, vispred_core::Problem), Exit> {
    let dtext = read_text(domain)?;
    let ptext = read_text(problem)?;
    let d = vispred_plan::pddl::parse_domain(&dtext, &domain.display().to_string())?;
    let p = vispred_plan::pddl::parse_problem(&ptext, &problem.display().to_string(), &d)?;
    Ok((d, p))
}
