//! Command-line definitions (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use vispred_plan::{HeuristicKind, SearchKind};

mod bench;
pub use bench::*;

/// vispred: learn abstract world models (predicates + high-level actions) from interaction,
/// and plan with them.
#[derive(Parser, Debug)]
#[command(name = "vispred", version, propagate_version = true, max_term_width = 100)]
pub struct Cli {
    /// Show the libraries' log on standard error: -v info, -vv debug, -vvv trace (default:
    /// warnings). RUST_LOG, as tracing-subscriber's EnvFilter reads it (`vispred_learn=debug`),
    /// overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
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
    /// Exit codes (as Fast Downward's): 0 solved, 2 bad input, 12 proven unsolvable, 22 out of
    /// memory (--memory-limit), 23 timeout.
    Plan(PlanArgs),
    /// Check a plan against a PDDL domain and problem by simulating it.
    ///
    /// Exit codes: 0 valid, 1 invalid (the failing step and condition are named), 2 bad input.
    Validate(ValidateArgs),
    /// The simulated environments: list them, or describe one (types, learner-visible and
    /// hidden features, skills, settings).
    #[command(subcommand)]
    Envs(EnvsCommand),
    /// Render a task's initial state to PNG (with set-of-marks labels).
    Render(RenderArgs),
    /// Perception programs (Starlark NSPs).
    #[command(subcommand)]
    Predicate(PredicateCommand),
    /// Evaluate an approach on an environment's test tasks: plan with its model, execute the
    /// plans' skills, count the tasks whose goal holds at the end. Prints a results table and,
    /// last, where results.json is.
    Eval(EvalArgs),
    /// Learn an abstract world model online on an environment's training tasks (paper Alg. 1:
    /// explore by planning with the current model, propose candidate predicates, select a set,
    /// learn HLAs, repeat until no plan fails), then evaluate it on the test tasks. The run
    /// directory holds the model, the learning curve, a checkpoint and results.json.
    Learn(LearnArgs),
    /// Measure vispred against reference tools; results go into docs/benchmarks.md.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Vision-language model utilities.
    #[command(subcommand)]
    Vlm(VlmCommand),
    /// Run an experiment's environment × approach × seed grid (`vispred learn` per cell) on
    /// a local pool of workers, storing finished runs in a results database. Cells already
    /// stored are skipped, so a repeated or interrupted sweep does only what is left.
    Sweep(SweepArgs),
    /// The paper's tables from a results database: success per environment × approach (mean ±
    /// std over seeds), planning budget used, nodes, time, interactions; Markdown and CSV with
    /// `--out DIR`.
    Report(ReportArgs),
    /// Experiment configuration: `vispred config keys` lists every setting a config file or
    /// `--set` may give, with its type, default and meaning.
    #[command(subcommand)]
    Config(ConfigCommand),
    /// Internal: serve perception-program evaluations over stdin/stdout for a sandboxed
    /// worker pool (the binary re-executes itself with this).
    #[command(name = "__nsp-worker", hide = true)]
    NspWorker,
}

#[derive(Subcommand, Debug)]
pub enum EnvsCommand {
    /// The environments and their default object counts.
    List,
    /// Types, features (hidden ones in brackets), skills and settings of one environment.
    Describe {
        /// The environment (`vispred envs list` lists them).
        #[arg(value_parser = parse_env, required_unless_present = "env_cmd", conflicts_with = "env_cmd")]
        env: Option<String>,
        /// An external environment instead: the command that starts it (docs/env-protocol.md).
        #[arg(long, value_name = "CMD")]
        env_cmd: Option<String>,
        /// Environment settings, e.g. `--set env.test_objects=[10,12]`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Serve a built-in environment over the environment protocol (docs/env-protocol.md) on
    /// stdin and stdout, until stdin ends: the protocol's reference implementation, e.g.
    /// `vispred learn --env-cmd "vispred envs serve cover"`.
    Serve {
        /// The environment (`vispred envs list` lists them).
        #[arg(value_parser = parse_env)]
        env: String,
        /// Environment settings, e.g. `--set env.test_objects=[10,12]` (the client's
        /// `describe` settings apply over them).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// Which task of which environment.
#[derive(Args, Debug, Clone)]
pub struct TaskArgs {
    /// The environment (`vispred envs list` lists them).
    #[arg(long, value_parser = parse_env_or_empty, required_unless_present = "env_cmd", conflicts_with = "env_cmd", default_value = "")]
    pub env: String,
    /// An external environment instead: the command that starts it (docs/env-protocol.md;
    /// `render` only).
    #[arg(long, value_name = "CMD")]
    pub env_cmd: Option<String>,
    /// Which task distribution.
    #[arg(long, default_value = "test", value_parser = ["train", "test"])]
    pub split: String,
    /// Index of the task in its split.
    #[arg(long, default_value_t = 0)]
    pub task: usize,
    /// Seed of the task generator (tasks of seed S: train rng S, test rng S + 10000).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Settings, `env.*` for the environment (see `vispred envs describe ENV`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    /// Draw the image without set-of-marks labels.
    #[arg(long)]
    pub no_labels: bool,
    /// Where to write the PNG.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
}

/// Who answers the assertions of perception programs.
#[derive(Args, Debug, Clone)]
pub struct PerceptionArgs {
    /// sim: simulated perception (the environment judges a generic visual vocabulary);
    /// replay: answers from the cache only; vlm: a vision-language model (needs --vlm);
    /// truth: skip perception programs, classify with the environment's ground truth.
    #[arg(long, default_value = "sim", value_parser = ["sim", "replay", "vlm", "truth"])]
    pub perception: String,
    /// Simulated perception: one probability of misjudging any question (deterministic in the
    /// seed and the question; paraphrases are misjudged together). Shorthand for a uniform
    /// perception profile.
    #[arg(long, value_name = "RATE", conflicts_with = "perception_profile")]
    pub error_rate: Option<f64>,
    /// Simulated perception: error rates per relation and property, growth for small or
    /// occluded objects, and sight limits, from a TOML file or a preset (perfect, uniform-5,
    /// uniform-10, vlm-like, vlm-sticky). Default: perfect.
    #[arg(long, value_name = "FILE|PRESET")]
    pub perception_profile: Option<String>,
    /// PROVIDER:MODEL for --perception vlm (and ViLa), e.g. openai:gpt-4o.
    #[arg(long, value_name = "PROVIDER:MODEL", value_parser = parse_vlm)]
    pub vlm: Option<vispred_perception::vlm::VlmSpec>,
    /// The VLM API's base URL (default: the provider's, or $VISPRED_VLM_BASE_URL).
    #[arg(long, value_name = "URL")]
    pub vlm_base_url: Option<String>,
    /// At most this many assertions per perception request.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_per_request: u32,
}

#[derive(Subcommand, Debug)]
pub enum PredicateCommand {
    /// Evaluate one perception program on a task's initial state: prints the ground atoms that
    /// hold, the assertions asked and their answers. Programs run sandboxed in a worker process.
    Eval {
        /// The program (`# Name(?x: type, ...) — meaning` header, `def holds(state, objects)`).
        program: PathBuf,
        #[command(flatten)]
        task: TaskArgs,
        #[command(flatten)]
        perception: PerceptionArgs,
    },
}

#[derive(Args, Debug, Clone)]
pub struct EvalArgs {
    /// The environment (`vispred envs list` lists them).
    #[arg(long, value_parser = parse_env_or_empty, conflicts_with = "env_cmd", default_value = "")]
    pub env: String,
    /// An external environment instead: the command that starts it (docs/env-protocol.md);
    /// it runs in the run directory, as with `learn --env-cmd`.
    #[arg(long, value_name = "CMD")]
    pub env_cmd: Option<String>,
    /// oracle: the hand-written model (its perception programs answered by --perception);
    /// no-invent: the paper's initial predicates and HLAs (ground-truth classifiers);
    /// vila: open-loop plans from a VLM shown the labelled image (needs --vlm). A MAPLE
    /// policy is trained by `learn --approach maple` and evaluated with `--model RUN/model`.
    #[arg(long, value_parser = ["oracle", "no-invent", "vila", "maple"], required_unless_present = "model", conflicts_with = "model")]
    pub approach: Option<String>,
    /// Evaluate a saved model instead: a folder `vispred learn` wrote (`RUN/model`), with
    /// `domain.pddl`, `model.json` and `predicates/*.star` (or MAPLE's `maple.json`, run on
    /// test tasks at the training object counts).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// Also write each test task as a PDDL problem over the model's predicates (the abstracted
    /// initial state and the goal) into DIR, so any planner can be run on it.
    #[arg(long, value_name = "DIR")]
    pub export_problems: Option<PathBuf>,
    /// Seed: the test tasks of seed S come from rng S + 10000.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many test tasks (default: the environment's, 50; at most 100000).
    #[arg(long, value_parser = parse_num_tasks)]
    pub num_tasks: Option<usize>,
    /// Settings, KEY=VALUE: `env.*` (`vispred envs describe ENV`), `plan.*`, `exec.*`,
    /// `perception.*` and `vlm.*` (`vispred config keys`).
    #[arg(
        long = "set",
        value_name = "KEY=VALUE",
        long_help = crate::config::docs::set_help(&["plan", "exec", "perception", "vlm"])
    )]
    pub set: Vec<String>,
    /// An experiment's TOML file (see `vispred config keys`); `--set` overrides its keys.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    /// The run directory (default runs/eval-ENV-APPROACH-sSEED).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the run in --out (the files an earlier run wrote there are removed first);
    /// without it, a directory holding a run is refused.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The experiment (`[experiment]` envs, approaches, seeds, num_tasks, proposer,
    /// perception; every other table applies to each run). `configs/paper.toml` is the
    /// paper's protocol, `configs/quick.toml` a quick look.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Environments, comma-separated (overrides experiment.envs).
    #[arg(long, value_name = "A,B")]
    pub envs: Option<String>,
    /// Approaches, comma-separated (overrides experiment.approaches).
    #[arg(long, value_name = "X,Y")]
    pub approaches: Option<String>,
    /// Seeds: `1..5`, `1,2,7` or one (overrides experiment.seeds).
    #[arg(long, value_name = "SEEDS")]
    pub seeds: Option<String>,
    /// Settings for every run (see `vispred config keys`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Runs at once (each a `vispred learn` process; 1 to 256).
    #[arg(long, default_value_t = 1, value_parser = parse_workers)]
    pub workers: usize,
    /// The results database (SQLite; created if missing).
    #[arg(long, value_name = "FILE")]
    pub db: PathBuf,
    /// Where the runs' directories go.
    #[arg(long, value_name = "DIR", default_value = "runs/sweep")]
    pub runs: PathBuf,
    /// Print the runs that would be made (with `--backend slurm`, the sbatch scripts), and
    /// make none.
    #[arg(long)]
    pub dry_run: bool,
    /// local: run on this machine with `--workers`; slurm: write an sbatch job array (one
    /// element per run, each into a database of its own under RUNS/slurm/db) and a merge job
    /// that folds them into `--db` when the array ends, and submit both with `sbatch`.
    #[arg(long, default_value = "local", value_parser = ["local", "slurm"])]
    pub backend: String,
    /// An extra `#SBATCH` line for the Slurm scripts, e.g. `--sbatch-arg=--partition=long`
    /// or `--sbatch-arg=--time=04:00:00` (repeatable).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
    /// Run only grid cell N (what each Slurm array element does).
    #[arg(long, value_name = "N", hide = true)]
    pub cell: Option<usize>,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The results database a sweep wrote.
    #[arg(long, value_name = "FILE")]
    pub db: PathBuf,
    /// Also write report.md, summary.csv, runs.csv, the figures (PNG and SVG) and an HTML
    /// page per learned model here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// First fold these databases' runs into `--db` (created if missing), skipping runs it
    /// holds already: how a Slurm sweep's per-run databases are gathered.
    #[arg(long, value_name = "DB", num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// Only the runs whose KEY is VALUE (repeatable; all must hold): a setting
    /// (`learn.iterations=1`; a run that does not set it has its default), `env`, `approach`,
    /// `seed`, `run_key`, or what a run used (`num_tasks`, `perception`, `perception_profile`,
    /// `proposer`, `vlm`).
    #[arg(long = "where", value_name = "KEY=VALUE")]
    pub filter: Vec<String>,
    /// Rows by these keys' values (repeatable) instead of by the whole configuration: runs
    /// that differ in other settings share a row, which names the settings that differ.
    #[arg(long, value_name = "KEY")]
    pub group_by: Vec<String>,
}

#[derive(Subcommand, Debug)]
pub enum ConfigCommand {
    /// Every setting: key, type, default, the environments' own defaults, meaning (a Markdown
    /// table).
    Keys {
        /// As a whole document (what docs/settings.md holds).
        #[arg(long)]
        markdown: bool,
    },
}

#[derive(Subcommand, Debug)]
pub enum VlmCommand {
    /// Send one tiny text + image request and print the reply, latency and token counts: a
    /// quick test of a key or a local server before a long run. Nothing is cached.
    Check(VlmArgs),
}

#[derive(Args, Debug, Clone)]
pub struct LearnArgs {
    /// The environment (`vispred envs list` lists them).
    #[arg(long, value_parser = parse_env_or_empty, conflicts_with = "env_cmd", default_value = "")]
    pub env: String,
    /// An external environment instead: the command that starts it, e.g. `--env-cmd
    /// "python3 -m vispred_env.examples.jars"` (docs/env-protocol.md; in a config file,
    /// `[env] command = "..."`). It runs in the run directory; its stderr is kept there as
    /// env-stderr.log; `--set env.KEY=VALUE` settings go to it, `env.timeout_s` (default 60,
    /// 0: none) limits each call.
    #[arg(long, value_name = "CMD")]
    pub env_cmd: Option<String>,
    /// ours (the paper's approach), sym-pred (feature-only candidates: no perception
    /// assertions, no derived predicates), ablate-op (intersection preconditions as the final
    /// HLA learner), no-invent (explore with the initial model, learn nothing), oracle (the
    /// hand-written model, evaluated the same way), maple (goal-conditioned Q-learning over
    /// the skills, no predicates or planning; 1000 training tasks, evaluated on test tasks at
    /// the training object counts, as in the paper).
    #[arg(long, default_value = "ours", value_parser = ["ours", "sym-pred", "ablate-op", "no-invent", "oracle", "maple"])]
    pub approach: String,
    /// Who proposes candidate predicates: grammar (offline; types, visible features, the
    /// visual vocabulary and the data), or vlm (the model of --vlm writes them: strategies
    /// S1/S2 and S3, programs checked in the sandbox and repaired; every prompt and reply is
    /// written to transcript.md in the run directory), or grammar+vlm (the VLM's candidates,
    /// then the grammar's derived templates over them).
    #[arg(long, default_value = "grammar", value_parser = ["grammar", "vlm", "grammar+vlm"])]
    pub proposer: String,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    /// Seed: training tasks of seed S come from rng S, test tasks from S + 10000.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many test tasks (default: the environment's, 50; at most 100000).
    #[arg(long, value_parser = parse_num_tasks)]
    pub num_tasks: Option<usize>,
    /// Settings, KEY=VALUE: `env.*` (`vispred envs describe ENV`), `plan.*`, `exec.*`,
    /// `perception.*`, `learn.*`, `vlm.*` and `maple.*` (`vispred config keys`).
    #[arg(
        long = "set",
        value_name = "KEY=VALUE",
        long_help = crate::config::docs::set_help(&["plan", "exec", "perception", "learn", "vlm", "maple"])
    )]
    pub set: Vec<String>,
    /// An experiment's TOML file (see `vispred config keys`; `configs/` has the paper's
    /// protocol and a quick one); `--set` overrides its keys. The resolved configuration is
    /// written to the run directory as `config.toml`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The run directory (default runs/learn-ENV-APPROACH-sSEED).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out after its last finished iteration (a run of the same
    /// --env, --approach and --seed).
    #[arg(long)]
    pub resume: bool,
    /// Replace the run in --out: the files an earlier run wrote there are removed first.
    /// Without --resume or --force, a directory holding a run is refused.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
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
    s.parse().map_err(|e: vispred_perception::vlm::VlmSpecError| e.to_string())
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
    /// Heuristic: ff, add, max, lmcut (not with conditional effects that remain after grounding), goal-count or blind.
    #[arg(long, default_value = "ff", value_parser = parse_heuristic)]
    pub heuristic: HeuristicKind,
    /// Find up to K distinct plans, cheapest first, with the plan stream (A* over plan
    /// prefixes; exact cost order with blind or max). K > 1 ignores --search and keeps the
    /// actions the goal does not depend on (one plan drops them, as Fast Downward does).
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    pub plans: u32,
    /// Give up after this many seconds (exit code 23): reading, grounding and search together.
    /// At most a week.
    #[arg(long, value_name = "SECS", value_parser = parse_timeout, allow_negative_numbers = true)]
    pub timeout: Option<f64>,
    /// Give up once the process's resident memory exceeds SIZE (exit code 22), in grounding or
    /// search: bytes, or a number with a binary unit K, M, G or T (200M, 8G). Default: 3/4 of
    /// the machine's memory (MemTotal, or the cgroup's memory limit if lower), 8G where
    /// neither can be read.
    #[arg(long, value_name = "SIZE", value_parser = |s: &str| vispred_plan::limits::parse_memory_size(s)
        .ok_or_else(|| format!("`{s}` is not a memory size (bytes, or with K, M, G or T: 200M, 8G)")))]
    pub memory_limit: Option<u64>,
    /// Also write the plan to FILE (with --plans K > 1: FILE.1 ... FILE.K).
    #[arg(long, value_name = "FILE")]
    pub plan_file: Option<PathBuf>,
    /// Print only the plan and its cost, no statistics.
    #[arg(long, short)]
    pub quiet: bool,
    /// Never bind one object to two parameters of an action (what models of a robot's skills
    /// want; `eval` and `learn` do it by default). Off: standard PDDL semantics.
    #[arg(long)]
    pub distinct_objects: bool,
    /// The action costs the heuristic sees (Fast Downward's cost transform): normal (the
    /// task's), one (every action 1) or plusone (cost + 1). The search's g values and the
    /// plan's cost always use the task's costs. Default: one for the greedy searches on
    /// tasks with action costs (as LAMA's first iteration does: a greedy search ignores g,
    /// and zero-cost actions flatten cost estimates), normal for A* (whose optimality needs
    /// it).
    #[arg(long, value_name = "TYPE", value_parser = ["normal", "one", "plusone"])]
    pub cost_type: Option<String>,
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
    s.parse().map_err(|e: vispred_plan::UnknownName| e.to_string())
}

fn parse_heuristic(s: &str) -> Result<HeuristicKind, String> {
    s.parse().map_err(|e: vispred_plan::UnknownName| e.to_string())
}

/// A timeout in seconds: above 0 and at most a week (a `Duration` cannot hold every float).
fn parse_timeout(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 604_800.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number of seconds in (0, 604800]")),
    }
}

/// `--workers`: 1 to 256 runs at once.
fn parse_workers(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=256).contains(&n) => Ok(n),
        _ => Err(format!("`{s}` is not a number of workers in 1..=256")),
    }
}

/// An environment's name, one of vispred-sim's.
fn parse_env(s: &str) -> Result<String, String> {
    match vispred_sim::ENV_NAMES.contains(&s) {
        true => Ok(s.to_string()),
        false => {
            let hint = crate::config::keys::did_you_mean(s, vispred_sim::ENV_NAMES);
            Err(format!("unknown environment `{s}`{hint} (one of {})", vispred_sim::ENV_NAMES.join(", ")))
        }
    }
}

/// `--env` where `--env-cmd` may stand instead (the empty default: none given).
fn parse_env_or_empty(s: &str) -> Result<String, String> {
    if s.is_empty() { Ok(String::new()) } else { parse_env(s) }
}

/// `--num-tasks`: a count in the range `experiment.num_tasks` documents.
fn parse_num_tasks(value: &str) -> Result<usize, String> {
    crate::config::table::num_tasks(value)
}
