//! Command-line definitions (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use vispred_plan::{HeuristicKind, SearchKind};

/// vispred: learn abstract world models (predicates + high-level actions) from interaction,
/// and plan with them.
#[derive(Parser, Debug)]
#[command(name = "vispred", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Plan for a PDDL domain and problem (STRIPS, typing, negative/disjunctive/quantified
    /// preconditions, equality, derived predicates with vispred's `count` extension).
    ///
    /// Prints the plan in IPC format (one `(action args)` per line) followed by `;` comment
    /// lines with statistics, so standard output is itself a valid plan file.
    /// Exit codes: 0 solved, 2 bad input, 12 proven unsolvable, 23 timeout.
    Plan(PlanArgs),
    /// Check a plan against a PDDL domain and problem by simulating it.
    ///
    /// Exit codes: 0 valid, 1 invalid (the failing step and condition are named), 2 bad input.
    Validate(ValidateArgs),
}

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The PDDL domain file.
    pub domain: PathBuf,
    /// The PDDL problem file.
    pub problem: PathBuf,
    /// Search algorithm: lazy-gbfs (lazy greedy best-first with preferred operators),
    /// gbfs (eager greedy best-first with preferred operators) or astar (optimal with an
    /// admissible heuristic: blind, max, lmcut).
    #[arg(long, default_value = "lazy-gbfs", value_parser = parse_search)]
    pub search: SearchKind,
    /// Heuristic: ff, add, max, lmcut (no derived predicates), goal-count or blind.
    #[arg(long, default_value = "ff", value_parser = parse_heuristic)]
    pub heuristic: HeuristicKind,
    /// Find up to K distinct plans, cheapest first, with the plan stream (A* over plan
    /// prefixes; exact cost order with blind or max). K > 1 ignores --search.
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    pub plans: u32,
    /// Give up after this many seconds (exit code 23).
    #[arg(long, value_name = "SECS", value_parser = parse_timeout)]
    pub timeout: Option<f64>,
    /// Also write the plan to FILE (with --plans K > 1: FILE.1 ... FILE.K).
    #[arg(long, value_name = "FILE")]
    pub plan_file: Option<PathBuf>,
    /// Print only the plan and its cost, no statistics.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// The PDDL domain file.
    pub domain: PathBuf,
    /// The PDDL problem file.
    pub problem: PathBuf,
    /// The plan file (IPC format: one `(action args)` per line, `;` comments).
    pub plan: PathBuf,
}

fn parse_search(s: &str) -> Result<SearchKind, String> {
    s.parse()
}

fn parse_heuristic(s: &str) -> Result<HeuristicKind, String> {
    s.parse()
}

fn parse_timeout(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}
