//! One module per subcommand.

mod bench;
mod envs;
mod eval;
mod evaluate;
pub mod files;
mod learn;
mod learn_out;
mod maple;
mod plan;
mod predicate;
mod render;
mod report;
mod run_dir;
pub mod setup;
mod sweep;
mod trace;
mod validate;
mod vlm;

use crate::cli::{Cli, Command};
use crate::exit::Exit;

/// What `bench` reads through the parent (its own module names `files`).
pub use files::{read_pddl, read_text};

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
        Command::Config(crate::cli::ConfigCommand::Keys { markdown }) => {
            print!("{}", crate::config::docs::print_keys(markdown));
            Ok(0)
        }
        Command::NspWorker => {
            // stdout carries the worker protocol: nothing else may be printed here.
            vispred_nsp::worker::serve_stdio().map_err(|e| Exit::context("worker", e))?;
            Ok(0)
        }
    }
}
