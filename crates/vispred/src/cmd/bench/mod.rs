//! `vispred bench ...`: measured comparisons whose results go into `docs/benchmarks.md`.

mod growth;
mod growth_plot;
mod growth_table;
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
        BenchCommand::Growth(args) => growth::run(args),
    }
}
