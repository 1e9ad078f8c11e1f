//! `vispred bench ...`: measured comparisons whose results go into `docs/benchmarks.md`.

mod learn;
mod plan;
mod report;
mod suite;
mod suite_csv;
mod suite_report;

use crate::cli::BenchCommand;
use crate::exit::Exit;

pub fn run(cmd: &BenchCommand) -> Result<u8, Exit> {
    match cmd {
        BenchCommand::Plan(args) => plan::run(args),
        BenchCommand::Learn(args) => learn::run(args),
    }
}
