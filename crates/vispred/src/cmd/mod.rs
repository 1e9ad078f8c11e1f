//! One module per subcommand.

// Every line a command prints also goes to its run's `log.txt` (`run_log`): these shadow the
// standard macros in every module below, so no print is left out of the log.
macro_rules! println {
    () => {
        $crate::cmd::run_log::line("")
    };
    ($($arg:tt)*) => {
        $crate::cmd::run_log::line(&format!($($arg)*))
    };
}
macro_rules! print {
    ($($arg:tt)*) => {
        $crate::cmd::run_log::text(&format!($($arg)*))
    };
}
macro_rules! eprintln {
    () => {
        $crate::cmd::run_log::error_line("")
    };
    ($($arg:tt)*) => {
        $crate::cmd::run_log::error_line(&format!($($arg)*))
    };
}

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
pub mod run_log;
pub mod setup;
mod sweep;
mod trace;
mod validate;
mod vlm;
mod world;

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
