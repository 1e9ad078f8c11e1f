//! `vispred bench plan --suite FILE`: vispred against Fast Downward on a list of tasks from
//! outside the repository (the IPC collections), satisficing and optimal, one whole process
//! per run. Runs are appended to a CSV as they finish, so a suite that takes hours and is
//! interrupted keeps what it measured (`--resume` continues it; the CSV is `suite_csv.rs`);
//! the markdown report is `suite_report.rs`.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use super::plan::{Finished, Tools, memory_bytes, timed, tools};
use super::suite_csv::{self, RunsCsv};
use crate::cli::BenchPlanArgs;
use crate::exit::Exit;

/// One line of the suite file.
#[derive(Clone, Debug)]
pub struct Task {
    pub group: String,
    /// The paths as the suite spells them (what the report and the CSV show).
    pub domain: String,
    pub problem: String,
    pub domain_path: PathBuf,
    pub problem_path: PathBuf,
    /// The line's trailing comment.
    pub note: String,
}

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Config {
    Sat,
    Opt,
}

impl Config {
    pub fn name(self) -> &'static str {
        match self {
            Config::Sat => "sat",
            Config::Opt => "opt",
        }
    }

    pub(super) fn parse(s: &str) -> Option<Config> {
        [Config::Sat, Config::Opt].into_iter().find(|c| c.name() == s)
    }

    /// The heuristic sees the task's own costs in both, as in Fast Downward's configurations
    /// (`vispred plan` would otherwise give a greedy search unit costs on tasks with a metric).
    fn vispred_args(self) -> [&'static str; 6] {
        match self {
            Config::Sat => ["--search", "lazy-gbfs", "--heuristic", "ff", "--cost-type", "normal"],
            Config::Opt => ["--search", "astar", "--heuristic", "lmcut", "--cost-type", "normal"],
        }
    }

    /// The configurations the issue names; sat shares one ff between queue and preferred
    /// operators, as vispred's lazy GBFS does.
    fn fd_search(self) -> &'static str {
        match self {
            Config::Sat => "let(h, ff(), lazy_greedy([h], preferred=[h]))",
            Config::Opt => "astar(lmcut())",
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum System {
    Vispred,
    Fd,
}

impl System {
    pub fn name(self) -> &'static str {
        match self {
            System::Vispred => "vispred",
            System::Fd => "fd",
        }
    }

    pub(super) fn parse(s: &str) -> Option<System> {
        [System::Vispred, System::Fd].into_iter().find(|p| p.name() == s)
    }
}

/// One planner process on one task, as measured (and as a CSV row).
#[derive(Clone, Debug)]
pub struct TaskRun {
    pub group: String,
    pub domain: String,
    pub problem: String,
    pub config: Config,
    pub planner: System,
    pub solved: bool,
    pub wall_s: f64,
    /// The planner's own figure for its search alone.
    pub search_s: Option<f64>,
    pub expansions: Option<u64>,
    pub cost: Option<u64>,
    /// `0`, `12`, `signal 6`, `timeout`, ...
    pub exit: String,
    pub note: String,
}

impl TaskRun {
    fn unsolved(task: &Task, config: Config, planner: System) -> TaskRun {
        TaskRun {
            group: task.group.clone(),
            domain: task.domain.clone(),
            problem: task.problem.clone(),
            config,
            planner,
            solved: false,
            wall_s: 0.0,
            search_s: None,
            expansions: None,
            cost: None,
            exit: "not run".into(),
            note: String::new(),
        }
    }
}

/// Reads a suite file. Relative paths are joined to `root`; each must name an existing file
/// unless `check_files` is off (extraction writes them).
pub fn parse_suite(file: &Path, root: Option<&Path>, check_files: bool) -> Result<Vec<Task>, Exit> {
    let text = crate::cmd::read_text(file, vispred_core::input::Cap::SUITE)?;
    let mut tasks: Vec<Task> = Vec::new();
    let mut seen = std::collections::HashMap::new();
    let mut missing: Vec<String> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let at = format!("{}:{}", file.display(), i + 1);
        let (body, note) = raw.split_once('#').unwrap_or((raw, ""));
        let fields: Vec<&str> = body.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let [group, domain, problem] = fields[..] else {
            return Err(Exit::input(format!(
                "{at}: expected `GROUP DOMAIN_FILE PROBLEM_FILE`, found {} field(s): `{}`",
                fields.len(),
                body.trim()
            )));
        };
        let resolve = |p: &str| -> Result<PathBuf, Exit> {
            let path = Path::new(p);
            match root {
                _ if path.is_absolute() => Ok(path.to_path_buf()),
                Some(r) => Ok(r.join(path)),
                None => Err(Exit::input(format!(
                    "{at}: `{p}` is relative, but there is no root to resolve it against \
                     (pass --root DIR or set VISPRED_BENCHMARKS)"
                ))),
            }
        };
        let (domain_path, problem_path) = (resolve(domain)?, resolve(problem)?);
        if let Some(first) = seen.insert((domain.to_string(), problem.to_string()), i + 1) {
            return Err(Exit::input(format!("{at}: the same task as line {first}")));
        }
        if check_files {
            for (what, p, path) in [("domain", domain, &domain_path), ("problem", problem, &problem_path)] {
                if !path.is_file() {
                    missing.push(format!("{at}: {what} file `{p}` not found ({})", path.display()));
                }
            }
        }
        tasks.push(Task {
            group: group.to_string(),
            domain: domain.to_string(),
            problem: problem.to_string(),
            domain_path,
            problem_path,
            note: note.trim().to_string(),
        });
    }
    if let Some(first) = missing.first() {
        let more = match missing.len() {
            1 => String::new(),
            n => format!(
                "\n(and {} more missing files: is --root right? `--extract-from GITDIR` copies them out of a \
                 downward-benchmarks clone)",
                n - 1
            ),
        };
        return Err(Exit::input(format!("{first}{more}")));
    }
    if tasks.is_empty() {
        return Err(Exit::input(format!("{}: no tasks (every line is blank or a comment)", file.display())));
    }
    Ok(tasks)
}

/// Writes the tasks' files that are missing from a git repository's HEAD; returns how many.
fn extract(tasks: &[Task], gitdir: &Path) -> Result<usize, Exit> {
    let mut wanted: Vec<(&str, &Path)> = Vec::new();
    for t in tasks {
        for (rel, path) in [(&t.domain, &t.domain_path), (&t.problem, &t.problem_path)] {
            if !path.is_file() && !wanted.iter().any(|(_, p)| *p == path.as_path()) {
                wanted.push((rel, path));
            }
        }
    }
    for (rel, path) in &wanted {
        let out = Command::new("git")
            .arg("-C")
            .arg(gitdir)
            .args(["show", &format!("HEAD:{rel}")])
            .output()
            .map_err(|e| Exit::input(format!("cannot run git: {e}")))?;
        if !out.status.success() {
            return Err(Exit::input(format!(
                "{}: cannot read {rel} at HEAD: {}",
                gitdir.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
        }
        std::fs::write(path, &out.stdout).map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))?;
    }
    Ok(wanted.len())
}

/// What vispred's validator says about a plan file.
enum Check {
    Valid(u64),
    Invalid(String),
    /// vispred cannot read the task, so it cannot judge the plan either.
    Unreadable(String),
}

fn check_plan(domain: &Path, problem: &Path, plan: &Path) -> Check {
    let (d, p) = match crate::cmd::read_pddl(domain, problem) {
        Ok(dp) => dp,
        Err(e) => return Check::Unreadable(first_line(&e.message)),
    };
    let text = match std::fs::read_to_string(plan) {
        Ok(t) => t,
        Err(e) => return Check::Invalid(e.to_string()),
    };
    let steps = match vispred_plan::plan::parse_plan(&text, &plan.display().to_string(), &d, &p) {
        Ok(s) => s,
        Err(e) => return Check::Invalid(e.to_string()),
    };
    if let Err(e) = vispred_plan::validate::validate(&d, &p, &steps) {
        return Check::Invalid(e.to_string());
    }
    match vispred_plan::validate::plan_cost(&d, &p, &steps) {
        Ok(c) => Check::Valid(c),
        Err(e) => Check::Invalid(e.to_string()),
    }
}

fn first_line(s: &str) -> String {
    let l = s.lines().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
    // Notes go into table cells and CSV fields; a traceback line can be very long.
    if l.chars().count() > 200 { format!("{}...", l.chars().take(200).collect::<String>()) } else { l.to_string() }
}

/// The value between `prefix` and `suffix` (empty: the end of the line) on the last line that
/// has one: planners print progress lines with the same words before their final figures.
fn grab<T: std::str::FromStr>(text: &str, prefix: &str, suffix: &str) -> Option<T> {
    text.lines().rev().find_map(|l| {
        let rest = &l[l.find(prefix)? + prefix.len()..];
        let end = if suffix.is_empty() { rest.len() } else { rest.find(suffix)? };
        rest[..end].trim().parse().ok()
    })
}

/// Why a run that produced no plan failed, from its exit and output.
fn failure_note(planner: System, f: &Finished, memory_gib: f64) -> String {
    let memory = format!("memory limit ({memory_gib} GiB)");
    if f.timed_out {
        return "timeout".into();
    }
    // Rust's allocator reports a failed allocation and aborts; FD has its own exit codes.
    if f.output.contains("memory allocation of") || f.output.contains("MemoryError") {
        return memory;
    }
    match (planner, f.code) {
        (_, None) => format!("killed by signal {}", f.signal.unwrap_or(0)),
        (System::Vispred, Some(12)) => "proven unsolvable".into(),
        (System::Vispred, Some(_)) => {
            let line = f.output.lines().find(|l| l.contains("error") || l.contains("unsupported")).unwrap_or("");
            let line = line.trim().trim_start_matches("error: ");
            // The path is in the CSV already; what matters is the construct it refused.
            let why = line.find("unsupported:").map_or(line, |i| &line[i..]);
            format!("exit {}: {}", f.code.unwrap_or(0), first_line(why))
        }
        (System::Fd, Some(20 | 22 | 24)) => memory,
        (System::Fd, Some(c @ 10..=12)) => format!("exit {c}: FD found no plan (unsolvable or incomplete)"),
        (System::Fd, Some(c @ 30..=39)) => {
            let stage = match c {
                30 | 31 => "translator",
                32..=34 => "search",
                _ => "driver",
            };
            // FD says what it lacks ("This configuration does not support axioms!") a few
            // lines before its generic last words; a translator crash ends in the exception.
            let lines: Vec<&str> = f.output.lines().map(str::trim).filter(|l| !l.starts_with("INFO")).collect();
            let said = |pred: &dyn Fn(&str) -> bool| lines.iter().rev().copied().find(|l| pred(l));
            let why = said(&|l| l.contains("not support"))
                .or_else(|| said(&|l| l.contains("Error") || l.contains("error:") || l.contains("unsupported")))
                .unwrap_or("");
            format!("exit {c}: FD {stage} refused the task: {}", first_line(why))
        }
        (_, Some(c)) => format!("exit {c}"),
    }
}

/// Runs one planner on one task and checks its plan.
fn run_task(
    planner: System,
    config: Config,
    task: &Task,
    tools: Option<&Tools>,
    work: &Path,
    timeout: Duration,
    memory_gib: f64,
) -> TaskRun {
    let plan_file = work.join("plan");
    let _ = std::fs::remove_file(&plan_file);
    let mut cmd = match (planner, tools) {
        (System::Vispred, _) => {
            let mut c = Command::new(std::env::current_exe().unwrap_or_else(|_| PathBuf::from("vispred")));
            c.arg("plan").arg(&task.domain_path).arg(&task.problem_path).args(config.vispred_args());
            c.arg("--plan-file").arg(&plan_file);
            c
        }
        (System::Fd, Some(tools)) => {
            let mut c = Command::new(&tools.python);
            c.arg(&tools.fd_driver).arg("--plan-file").arg(&plan_file).arg(&task.domain_path).arg(&task.problem_path);
            c.args(["--search", config.fd_search()]);
            c
        }
        (System::Fd, None) => {
            return TaskRun {
                note: "Fast Downward is not installed".into(),
                ..TaskRun::unsolved(task, config, planner)
            };
        }
    };
    cmd.current_dir(work);
    let f = timed(cmd, timeout, Some(memory_bytes(memory_gib)));
    let (expansions, search_s, reported_cost) = match planner {
        System::Vispred => (
            grab(&f.output, "expanded ", ","),
            grab(&f.output, "search time ", " s"),
            grab(&f.output, "; cost = ", " ("),
        ),
        System::Fd => (
            grab(&f.output, "Expanded ", " state(s)"),
            grab(&f.output, "Search time: ", "s"),
            grab(&f.output, "Plan cost: ", ""),
        ),
    };
    let produced = !f.timed_out && f.code == Some(0) && plan_file.is_file();
    let (solved, cost, note) = if !produced {
        (false, None, failure_note(planner, &f, memory_gib))
    } else {
        match check_plan(&task.domain_path, &task.problem_path, &plan_file) {
            Check::Valid(c) => {
                let note = match reported_cost {
                    Some(r) if r != c => format!("reported cost {r}, validator's {c}"),
                    _ => String::new(),
                };
                (true, Some(c), note)
            }
            Check::Invalid(why) => (false, None, format!("invalid plan: {why}")),
            // Not counting FD's plans here would credit vispred's own gaps to FD.
            Check::Unreadable(why) => {
                (true, reported_cost, format!("plan not validated (vispred cannot read the task: {why})"))
            }
        }
    };
    let exit = if f.timed_out {
        "timeout".to_string()
    } else {
        f.code.map_or_else(|| format!("signal {}", f.signal.unwrap_or(0)), |c| c.to_string())
    };
    TaskRun {
        solved,
        wall_s: f.wall_s,
        search_s: if solved { search_s } else { None },
        expansions,
        cost,
        exit,
        note,
        ..TaskRun::unsolved(task, config, planner)
    }
}

fn default_csv(out: &Path) -> PathBuf {
    let stem = out.file_stem().map_or("benchmarks".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}-plan-suite.csv"))
}

fn root(args: &BenchPlanArgs) -> Option<PathBuf> {
    args.root.clone().or_else(|| std::env::var_os("VISPRED_BENCHMARKS").map(PathBuf::from))
}

pub fn run(args: &BenchPlanArgs) -> Result<u8, Exit> {
    let suite = check_args(args)?;
    let root = absolute_root(args)?;
    if let Some(gitdir) = &args.extract_from {
        let tasks = parse_suite(suite, root.as_deref(), false)?;
        let n = extract(&tasks, gitdir)?;
        println!(
            "extracted {n} files for {} tasks into {}",
            tasks.len(),
            root.as_deref().unwrap_or(Path::new("")).display()
        );
        return Ok(0);
    }
    let mut tasks = parse_suite(suite, root.as_deref(), true)?;
    if let Some(n) = args.limit {
        tasks.truncate(n);
    }
    let configs: Vec<Config> = unique(args.configs.iter().filter_map(|c| Config::parse(c)));
    let planners: Vec<System> = unique(args.planners.iter().filter_map(|p| System::parse(p)));
    let tools = if planners.contains(&System::Fd) { Some(tools(args)?) } else { None };
    let csv_path = args.csv.clone().unwrap_or_else(|| default_csv(&args.out));
    let mut runs = if args.resume { suite_csv::read(&csv_path, args.timeout, args.memory_limit)? } else { Vec::new() };
    // Rows of tasks, configs or planners no longer asked for stay in the CSV but not in the report.
    let mut csv = RunsCsv::open(&csv_path, args.resume && !runs.is_empty())?;
    eprintln!("runs are appended to {} as they finish", csv_path.display());
    let grid = Grid { tasks: &tasks, configs: &configs, planners: &planners };
    grid.run(args, tools.as_ref(), &mut runs, &mut csv)?;
    let kept: HashSet<(&str, &str)> = tasks.iter().map(|t| (t.domain.as_str(), t.problem.as_str())).collect();
    runs.retain(|r| {
        kept.contains(&(r.domain.as_str(), r.problem.as_str()))
            && configs.contains(&r.config)
            && planners.contains(&r.planner)
    });
    let report = super::suite_report::suite_report(&runs, &tasks, &configs, &planners, args);
    super::report::write_section(&args.out, &args.section, &report)?;
    println!("{report}");
    println!("results: {} (section {})\nruns: {}", args.out.display(), args.section, csv_path.display());
    Ok(0)
}

/// Refuses a bad `--section`, `--timeout` or `--memory-limit`; the `--suite` file.
fn check_args(args: &BenchPlanArgs) -> Result<&Path, Exit> {
    if args.section.is_empty() || !args.section.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
        return Err(Exit::input(format!("--section `{}`: use letters, digits and `-`", args.section)));
    }
    let Some(suite) = &args.suite else { return Err(Exit::input("--suite FILE is required here")) };
    if !(args.timeout > 0.0 && args.timeout.is_finite()) {
        return Err(Exit::input(format!("--timeout must be a positive number of seconds, not {}", args.timeout)));
    }
    if !(args.memory_limit > 0.0 && args.memory_limit.is_finite()) {
        return Err(Exit::input(format!("--memory-limit must be a positive number of GiB, not {}", args.memory_limit)));
    }
    Ok(suite)
}

/// The benchmarks' root made absolute, since planners run in a scratch directory; made
/// first when tasks are to be extracted into it.
fn absolute_root(args: &BenchPlanArgs) -> Result<Option<PathBuf>, Exit> {
    Ok(match root(args) {
        Some(r) if args.extract_from.is_some() => {
            std::fs::create_dir_all(&r).map_err(|e| Exit::input(format!("cannot create {}: {e}", r.display())))?;
            Some(r.canonicalize().map_err(|e| Exit::input(format!("root {}: {e}", r.display())))?)
        }
        Some(r) => Some(r.canonicalize().map_err(|e| Exit::input(format!("root {}: {e}", r.display())))?),
        None => None,
    })
}

/// The items in their first order, each once.
fn unique<T: PartialEq>(items: impl Iterator<Item = T>) -> Vec<T> {
    let mut out = Vec::new();
    for x in items {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// Every task in every configuration by every planner.
struct Grid<'a> {
    tasks: &'a [Task],
    configs: &'a [Config],
    planners: &'a [System],
}

impl Grid<'_> {
    /// Runs what `runs` does not hold yet, appending each run to `runs` and the CSV as it
    /// finishes.
    fn run(
        &self,
        args: &BenchPlanArgs,
        tools: Option<&Tools>,
        runs: &mut Vec<TaskRun>,
        csv: &mut RunsCsv,
    ) -> Result<(), Exit> {
        let done: HashSet<(String, String, Config, System)> =
            runs.iter().map(|r| (r.domain.clone(), r.problem.clone(), r.config, r.planner)).collect();
        let work = std::env::temp_dir().join(format!("vispred-bench-suite-{}", std::process::id()));
        std::fs::create_dir_all(&work).map_err(|e| Exit::input(format!("cannot create {}: {e}", work.display())))?;
        let timeout = Duration::from_secs_f64(args.timeout);
        let total = self.tasks.len() * self.configs.len() * self.planners.len();
        let mut n = 0;
        for task in self.tasks {
            for &config in self.configs {
                for &planner in self.planners {
                    n += 1;
                    if done.contains(&(task.domain.clone(), task.problem.clone(), config, planner)) {
                        continue;
                    }
                    let r = run_task(planner, config, task, tools, &work, timeout, args.memory_limit);
                    csv.append(&r, args.timeout, args.memory_limit)?;
                    eprintln!(
                        "[{n}/{total}] {} {} {} {}: {}",
                        task.group,
                        task.problem,
                        config.name(),
                        planner.name(),
                        brief(&r)
                    );
                    runs.push(r);
                }
            }
        }
        let _ = std::fs::remove_dir_all(&work);
        Ok(())
    }
}

/// One run as a progress line.
fn brief(r: &TaskRun) -> String {
    let mut s = if r.solved { "solved".to_string() } else { "unsolved".to_string() };
    let _ = write!(s, " in {:.3} s", r.wall_s);
    if let Some(c) = r.cost {
        let _ = write!(s, ", cost {c}");
    }
    if !r.note.is_empty() {
        let _ = write!(s, " ({})", r.note);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_come_from_the_last_matching_line() {
        let out = "[t=0.1s] Search time: 0.5s\n[t=0.2s] Search time: 0.25s\n[t=0.2s] Total time: 0.3s\n";
        assert_eq!(grab::<f64>(out, "Search time: ", "s"), Some(0.25));
        assert_eq!(grab::<f64>("; search: astar with lmcut; search time 0.0123 s", "search time ", " s"), Some(0.0123));
    }
}
