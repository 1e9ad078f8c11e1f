//! The `vispred bench` subcommands' arguments.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::parse_timeout;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// vispred vs Fast Downward (lazy greedy hFF with preferred operators) vs pyperplan (GBFS
    /// hFF) on the planning sets of benchmarks/pddl, or with --suite on a list of IPC tasks
    /// (also A* LM-cut). Installs both from PyPI into --venv on first use (with
    /// scripts/bench-setup.sh). Runs one whole process per (planner, problem).
    Plan(BenchPlanArgs),
    /// Learning wall time and training interactions per environment and approach: one
    /// `vispred learn` process per (environment, approach, seed), one at a time; the table
    /// replaces the `bench:learn` section of --out.
    Learn(BenchLearnArgs),
    /// How learning cost grows: learning wall time, selection's score evaluations and
    /// training interactions of `ours` against the number of training tasks (--scales times
    /// each environment's default) and against the objects per training task (--objects),
    /// one `vispred learn` process per point and seed, one at a time. Replaces the
    /// `bench:growth` section of --out (a table per environment, with the fitted growth
    /// exponents) and draws a log-log plot per environment into `figures/growth-ENV.png`
    /// beside --out.
    Growth(BenchGrowthArgs),
}

#[derive(Args, Debug)]
pub struct BenchLearnArgs {
    /// Environments, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "cover,blocks,coffee,cover-heavy,balance")]
    pub envs: Vec<String>,
    /// Approaches that learn (ours, sym-pred, ablate-op, no-invent, maple), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "ours")]
    pub approaches: Vec<String>,
    /// Seeds: `1..5`, `1,2,7` or one.
    #[arg(long, default_value = "1..5")]
    pub seeds: String,
    /// Settings for every run (see `vispred config keys`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Where the runs' directories go (replaced on each run).
    #[arg(long, value_name = "DIR", default_value_os_t = bench_learn_runs())]
    pub runs: PathBuf,
    /// The markdown report to update (only its learn section is replaced).
    #[arg(long, default_value = "docs/benchmarks.md")]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct BenchGrowthArgs {
    /// Environments, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "cover,blocks,coffee,cover-heavy,balance")]
    pub envs: Vec<String>,
    /// Seeds: `1..3`, `1,2,7` or one.
    #[arg(long, default_value = "1..3")]
    pub seeds: String,
    /// Training-task counts as multiples of each environment's default (`env.num_train_tasks`
    /// after --set), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub scales: Vec<u32>,
    /// The object axis of one environment: `ENV:RANGES`, each range `LO-HI` (or one count) of
    /// objects per training task, set as `env.train_objects`, at the default number of
    /// training tasks; repeat for several environments; `none` for no object axis.
    /// Environments not in --envs are left out.
    #[arg(long, value_name = "ENV:RANGES", default_value = "blocks:3-4,6-8,10-12", value_parser = parse_object_axis)]
    pub objects: Vec<ObjectAxis>,
    /// A run still learning after this many seconds is stopped and reported as such; the
    /// larger points of its axis are then not run.
    #[arg(long, value_name = "SECS", default_value_t = 600.0, value_parser = parse_timeout)]
    pub run_timeout: f64,
    /// Settings for every run (see `vispred config keys`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Where the runs' directories go (replaced on each run), each with its `log.txt`.
    #[arg(long, value_name = "DIR", default_value_os_t = std::env::temp_dir().join("vispred-bench-growth"))]
    pub runs: PathBuf,
    /// The markdown report to update (only its growth section is replaced); the plots go into
    /// `figures/` beside it.
    #[arg(long, default_value = "docs/benchmarks.md")]
    pub out: PathBuf,
}

/// One environment's object axis: its ranges of objects per training task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjectAxis {
    /// Empty for `none`.
    pub env: String,
    /// Inclusive (lowest, highest) counts.
    pub ranges: Vec<(usize, usize)>,
}

/// `ENV:LO-HI,LO-HI,...` or `none`.
fn parse_object_axis(s: &str) -> Result<ObjectAxis, String> {
    if s == "none" {
        return Ok(ObjectAxis { env: String::new(), ranges: Vec::new() });
    }
    let bad = || format!("`{s}` is not ENV:RANGES (e.g. blocks:3-4,6-8,10-12) or none");
    let (env, ranges) = s.split_once(':').ok_or_else(bad)?;
    let env = super::parse_env(env.trim())?;
    let count = |v: &str| v.trim().parse::<usize>().ok().filter(|&n| n > 0);
    let ranges = ranges
        .split(',')
        .map(|r| match r.split_once('-') {
            Some((lo, hi)) => count(lo).zip(count(hi)).filter(|(lo, hi)| lo <= hi),
            None => count(r).map(|n| (n, n)),
        })
        .collect::<Option<Vec<_>>>()
        .ok_or_else(bad)?;
    Ok(ObjectAxis { env, ranges })
}

#[derive(Args, Debug)]
pub struct BenchPlanArgs {
    /// The folder of the planning sets (`generated/a`, ..., `ipc/blocks`, ...) [default: the
    /// repository's `benchmarks/pddl`].
    #[arg(long, value_name = "DIR", conflicts_with = "suite")]
    pub pddl: Option<PathBuf>,
    /// Which sets: `generated`, `ipc`, or names (a, b, c, c_strips, ipc/blocks, ...), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "generated,ipc", conflicts_with = "suite")]
    pub sets: Vec<String>,
    /// Per-run timeout in seconds (the suite figures use 300).
    #[arg(long, default_value_t = 60.0, value_parser = parse_timeout)]
    pub timeout: f64,
    /// Only the first N problems of each set; with --suite, the first N tasks of the suite.
    #[arg(long)]
    pub limit: Option<usize>,
    /// The Python virtual environment with Fast Downward and pyperplan.
    #[arg(long, default_value = "/tmp/planbench/venv")]
    pub venv: PathBuf,
    /// The markdown report to update (only its planner section is replaced; with --suite, only
    /// the `bench:plan-suite` section).
    #[arg(long, default_value = "docs/benchmarks.md")]
    pub out: PathBuf,
    /// Address-space limit of every planner process, in GiB; a run that hits it is reported
    /// as "memory limit".
    #[arg(long, value_name = "GIB", default_value_t = 8.0, value_parser = parse_gib)]
    pub memory_limit: f64,
    /// Run the tasks listed in FILE (instead of the sets of --pddl), vispred against Fast
    /// Downward, and replace the `bench:plan-suite` section of --out.
    ///
    /// The suite file has one task per line: `GROUP DOMAIN_FILE PROBLEM_FILE`, separated by
    /// whitespace. GROUP names the domain the task is counted under in the report (e.g.
    /// `airport`); the two paths are relative to --root (absolute paths are taken as they
    /// are) and may not contain spaces. `#` starts a comment; a comment after a task is kept as
    /// that task's note and shown in the report (e.g. `# conditional effects`). Blank lines
    /// are ignored. Example:
    ///
    ///     # IPC 1998
    ///     gripper   gripper/domain.pddl       gripper/prob01.pddl
    ///     airport   airport/p01-domain.pddl   airport/p01-airport1-p1.pddl
    ///     assembly  assembly/domain.pddl      assembly/prob01.pddl   # conditional effects
    ///
    /// Every (task, --configs, --planners) is one whole process with --timeout and
    /// --memory-limit, its plan checked by vispred's validator; each run's row is appended to
    /// --csv as it finishes. `benchmarks/ipc-suite.txt` is the IPC 1998-2014 suite (run it
    /// with --timeout 300).
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    pub suite: Option<PathBuf>,
    /// With --suite: the directory the suite's paths are relative to, e.g. a checkout of
    /// aibasel/downward-benchmarks [default: $VISPRED_BENCHMARKS].
    #[arg(long, value_name = "DIR", requires = "suite")]
    pub root: Option<PathBuf>,
    /// With --suite: sat (vispred lazy-gbfs ff vs FD lazy_greedy ff with preferred operators)
    /// and/or opt (vispred astar lmcut vs FD astar(lmcut())), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "sat,opt", value_parser = ["sat", "opt"])]
    pub configs: Vec<String>,
    /// With --suite: the section of --out the report replaces (`bench:NAME`), so several
    /// suites can share one report.
    #[arg(long, value_name = "NAME", default_value = "plan-suite", requires = "suite")]
    pub section: String,
    /// With --suite: which planners run, comma-separated: vispred, fd (without fd nothing is
    /// installed and the targets are reported as not measured).
    #[arg(long, value_delimiter = ',', default_value = "vispred,fd", value_parser = ["vispred", "fd"])]
    pub planners: Vec<String>,
    /// With --suite: the CSV of all runs, one row appended as each run finishes (without
    /// --resume an existing one is first renamed to FILE.prev) [default: beside --out,
    /// `<out name>-plan-suite.csv`].
    #[arg(long, value_name = "FILE", requires = "suite")]
    pub csv: Option<PathBuf>,
    /// With --suite: keep the rows already in --csv (same --timeout and --memory-limit) and run
    /// only the missing ones, e.g. after an interrupted run.
    #[arg(long, requires = "suite")]
    pub resume: bool,
    /// With --suite: copy the suite's files that are missing under --root out of the git
    /// repository GITDIR (a downward-benchmarks clone, bare or not, at HEAD), then exit
    /// without running anything.
    #[arg(long, value_name = "GITDIR", requires = "suite")]
    pub extract_from: Option<PathBuf>,
}

/// A memory limit in GiB: above 0, at most 1 TiB.
fn parse_gib(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1024.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number of GiB in (0, 1024]")),
    }
}

/// Where `vispred bench learn` puts its runs by default.
pub fn bench_learn_runs() -> PathBuf {
    std::env::temp_dir().join("vispred-bench-learn")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_axes_parse() {
        let a = parse_object_axis("blocks:3-4,6-8,10").unwrap();
        assert_eq!(a, ObjectAxis { env: "blocks".into(), ranges: vec![(3, 4), (6, 8), (10, 10)] });
        assert!(parse_object_axis("none").unwrap().env.is_empty());
        for bad in ["blocks", "blocks:4-3", "blocks:0-2", "blocks:", "nowhere:3-4", "blocks:3-x"] {
            assert!(parse_object_axis(bad).is_err(), "{bad}");
        }
    }
}
