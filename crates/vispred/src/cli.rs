//! Command-line definitions (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use vispred_plan::{HeuristicKind, SearchKind};

/// vispred: learn abstract world models (predicates + high-level actions) from interaction,
/// and plan with them.
#[derive(Parser, Debug)]
#[command(name = "vispred", version, propagate_version = true)]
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
    /// Measure vispred against reference tools; results go into docs/benchmarks.md.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Vision-language model utilities.
    #[command(subcommand)]
    Vlm(VlmCommand),
    /// Internal: serve perception-program evaluations over stdin/stdout for a sandboxed
    /// worker pool (the binary re-executes itself with this).
    #[command(name = "__nsp-worker", hide = true)]
    NspWorker,
}

#[derive(Subcommand, Debug)]
pub enum VlmCommand {
    /// Send one tiny text + image request and print the reply, latency and token counts: a
    /// quick test of a key or a local server before a long run. Nothing is cached.
    Check(VlmArgs),
}

/// Which model answers, and where.
#[derive(Args, Debug, Clone)]
pub struct VlmArgs {
    /// PROVIDER:MODEL, e.g. openai:gpt-4o, anthropic:claude-sonnet-4-5, gemini:gemini-1.5-pro.
    /// Keys come from OPENAI_API_KEY, ANTHROPIC_API_KEY or GEMINI_API_KEY.
    #[arg(long, value_name = "PROVIDER:MODEL", value_parser = parse_vlm)]
    pub vlm: vispred_perception::vlm::VlmSpec,
    /// The API's base URL (default: the provider's; also $VISPRED_VLM_BASE_URL), e.g.
    /// http://localhost:8000/v1 for vLLM, http://localhost:11434/v1 for Ollama.
    #[arg(long, value_name = "URL")]
    pub vlm_base_url: Option<String>,
}

fn parse_vlm(s: &str) -> Result<vispred_perception::vlm::VlmSpec, String> {
    s.parse()
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// vispred vs Fast Downward (lazy greedy hFF with preferred operators) vs pyperplan (GBFS
    /// hFF) on the shared planning sets. Installs both from PyPI into --venv on first use
    /// (with the shared bench/setup.sh). Runs one whole process per (planner, problem).
    Plan(BenchPlanArgs),
}

#[derive(Args, Debug)]
pub struct BenchPlanArgs {
    /// The shared folder holding pddl/ and bench/.
    #[arg(long, default_value = "../shared")]
    pub shared: PathBuf,
    /// Which sets: `generated`, `ipc`, or names (a, b, c, c_strips, ipc/blocks, ...), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "generated,ipc")]
    pub sets: Vec<String>,
    /// Per-run timeout in seconds.
    #[arg(long, default_value_t = 60.0)]
    pub timeout: f64,
    /// Only the first N problems of each set (for a quick look).
    #[arg(long)]
    pub limit: Option<usize>,
    /// The Python virtual environment with Fast Downward and pyperplan.
    #[arg(long, default_value = "/tmp/planbench/venv")]
    pub venv: PathBuf,
    /// The markdown report to update (only its planner section is replaced).
    #[arg(long, default_value = "docs/benchmarks.md")]
    pub out: PathBuf,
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
    #[arg(long, value_name = "SECS", value_parser = parse_timeout, allow_negative_numbers = true)]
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
