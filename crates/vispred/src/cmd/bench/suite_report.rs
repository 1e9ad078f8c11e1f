//! The markdown section of `vispred bench plan --suite`: coverage and time per domain, the
//! issue's acceptance targets as met / not met with their numbers, and the tasks behind any
//! difference (solved by one planner only, optimal costs that disagree).

use std::fmt::Write;

use super::report::{machine, today};
use super::suite::{Config, System, Task, TaskRun};
use crate::cli::BenchPlanArgs;

/// The targets: vispred's median whole-process time at most this fraction of FD's.
const WALL_TARGET: f64 = 0.5;

/// vispred prints times with four decimals, so anything below is rounding, not speed; ratios
/// of such times would be 0 or unbounded.
const TIME_FLOOR_S: f64 = 1e-4;

use super::report::median;

fn ratio(x: Option<f64>) -> String {
    x.map_or("-".into(), |r| format!("{r:.3}×"))
}

fn code(s: &str) -> String {
    format!("`{s}`")
}

/// One task's runs in one configuration.
struct Pair<'a> {
    task: &'a Task,
    vispred: Option<&'a TaskRun>,
    fd: Option<&'a TaskRun>,
}

impl Pair<'_> {
    fn both(&self) -> Option<(&TaskRun, &TaskRun)> {
        match (self.vispred, self.fd) {
            (Some(v), Some(f)) if v.solved && f.solved => Some((v, f)),
            _ => None,
        }
    }

    fn wall_ratio(&self) -> Option<f64> {
        self.both().map(|(v, f)| v.wall_s.max(TIME_FLOOR_S) / f.wall_s.max(TIME_FLOOR_S))
    }

    fn search_ratio(&self) -> Option<f64> {
        let (v, f) = self.both()?;
        Some(v.search_s?.max(TIME_FLOOR_S) / f.search_s?.max(TIME_FLOOR_S))
    }
}

fn pairs<'a>(runs: &'a [TaskRun], tasks: &'a [&'a Task], config: Config) -> Vec<Pair<'a>> {
    let find = |t: &Task, p: System| {
        runs.iter().find(|r| r.config == config && r.planner == p && r.domain == t.domain && r.problem == t.problem)
    };
    tasks.iter().map(|t| Pair { task: t, vispred: find(t, System::Vispred), fd: find(t, System::Fd) }).collect()
}

/// Coverage and median ratios of some tasks in one configuration.
struct Line {
    vispred: usize,
    fd: Option<usize>,
    wall: Option<f64>,
    search: Option<f64>,
    both: usize,
}

fn line(ps: &[Pair], fd_ran: bool) -> Line {
    let solved = |r: Option<&TaskRun>| r.is_some_and(|r| r.solved);
    Line {
        vispred: ps.iter().filter(|p| solved(p.vispred)).count(),
        fd: fd_ran.then(|| ps.iter().filter(|p| solved(p.fd)).count()),
        wall: median(ps.iter().filter_map(Pair::wall_ratio).collect()),
        search: median(ps.iter().filter_map(Pair::search_ratio).collect()),
        both: ps.iter().filter(|p| p.both().is_some()).count(),
    }
}

fn why(r: Option<&TaskRun>) -> String {
    match r {
        None => "not run".into(),
        Some(r) if r.note.is_empty() => format!("exit {}", r.exit),
        Some(r) => r.note.clone(),
    }
}

fn command(args: &BenchPlanArgs) -> String {
    let mut c = format!(
        "vispred bench plan --suite {} --configs {} --timeout {}",
        args.suite.as_ref().map_or(String::new(), |s| s.display().to_string()),
        args.configs.join(","),
        args.timeout
    );
    if args.planners.len() != 2 {
        let _ = write!(c, " --planners {}", args.planners.join(","));
    }
    if args.memory_limit != 8.0 {
        let _ = write!(c, " --memory-limit {}", args.memory_limit);
    }
    if let Some(n) = args.limit {
        let _ = write!(c, " --limit {n}");
    }
    c
}

pub fn suite_report(
    runs: &[TaskRun],
    tasks: &[Task],
    configs: &[Config],
    planners: &[System],
    args: &BenchPlanArgs,
) -> String {
    let mut groups: Vec<&str> = Vec::new();
    for t in tasks {
        if !groups.contains(&t.group.as_str()) {
            groups.push(&t.group);
        }
    }
    let r = Report { runs, configs, fd_ran: planners.contains(&System::Fd), all: tasks.iter().collect(), groups };
    let mut s = String::new();
    r.intro(&mut s, args);
    r.table(&mut s);
    let _ = writeln!(s, "\nTargets:\n");
    for &c in configs {
        r.targets(&mut s, c);
    }
    r.differences(&mut s);
    s
}

/// What the report's sections read: the runs, the configurations, the tasks and their
/// domains (in the suite's order).
struct Report<'a> {
    runs: &'a [TaskRun],
    configs: &'a [Config],
    fd_ran: bool,
    all: Vec<&'a Task>,
    groups: Vec<&'a str>,
}

impl Report<'_> {
    /// The tasks of domain `g`.
    fn group(&self, g: &str) -> Vec<&Task> {
        self.all.iter().copied().filter(|t| t.group == g).collect()
    }

    /// The title and how the numbers were measured.
    fn intro(&self, s: &mut String, args: &BenchPlanArgs) {
        let suite = args.suite.as_deref().and_then(|p| p.file_name()).map(|n| n.to_string_lossy()).unwrap_or_default();
        let _ = writeln!(s, "## Planning suite `{suite}`: vispred vs Fast Downward\n");
        let _ = writeln!(
            s,
            "Measured {} on {} by `{}` (release build; `--root` at a checkout of aibasel/downward-benchmarks): \
             {} tasks in {} domain(s). Every run is a whole process, one at a time, killed after {} s, its address space \
             limited to {} GiB; a plan counts as solved only if vispred's validator accepts it (except Fast Downward's \
             plans for tasks vispred cannot read, counted unvalidated and marked). Configurations: sat — vispred \
             `plan --search lazy-gbfs --heuristic ff --cost-type normal`, Fast Downward \
             `let(h, ff(), lazy_greedy([h], preferred=[h]))`; opt — vispred \
             `plan --search astar --heuristic lmcut --cost-type normal`, Fast Downward `astar(lmcut())`; Fast Downward 26.6 \
             (PyPI `up-fast-downward` 1.0.0, driver, translator and search). Ratios are vispred / Fast Downward per task \
             over the tasks both solve, and the tables give their median: wall is the whole process (for Fast Downward \
             driver, translator and search), search is each planner's own report of its search alone (vispred's \
             `search time`, Fast Downward's `Search time`; times under {} s count as {} s).\n",
            today(),
            machine(),
            command(args),
            self.all.len(),
            self.groups.len(),
            args.timeout,
            args.memory_limit,
            TIME_FLOOR_S,
            TIME_FLOOR_S,
        );
    }

    /// Coverage and median ratios per domain and over all tasks, one column group per
    /// configuration.
    fn table(&self, s: &mut String) {
        let mut head = "| domain | tasks |".to_string();
        let mut rule = "|---|---|".to_string();
        for c in self.configs {
            let n = c.name();
            let _ = write!(head, " {n} solved vispred / FD | {n} wall ratio | {n} search ratio |");
            rule.push_str("---|---|---|");
        }
        let _ = writeln!(s, "{head} note |\n{rule}---|");
        let row = |name: &str, ts: &[&Task], note: &str| {
            let mut r = format!("| {name} | {} |", ts.len());
            for &c in self.configs {
                let l = line(&pairs(self.runs, ts, c), self.fd_ran);
                let fd = l.fd.map_or("-".into(), |n| n.to_string());
                let _ = write!(r, " {} / {fd} | {} | {} |", l.vispred, ratio(l.wall), ratio(l.search));
            }
            let _ = write!(r, " {note} |");
            r
        };
        for g in &self.groups {
            let ts = self.group(g);
            let mut notes: Vec<&str> = ts.iter().map(|t| t.note.as_str()).filter(|n| !n.is_empty()).collect();
            notes.dedup();
            let _ = writeln!(s, "{}", row(g, &ts, &notes.join("; ")));
        }
        let _ = writeln!(s, "{}", row("**all**", &self.all, ""));
    }

    /// Configuration `c`'s targets, met or not, with their numbers.
    fn targets(&self, s: &mut String, c: Config) {
        let n = c.name();
        if !self.fd_ran {
            let _ = writeln!(s, "- {n}: not measured (Fast Downward was not run)");
            return;
        }
        let mut short = Vec::new();
        for g in &self.groups {
            let l = line(&pairs(self.runs, &self.group(g), c), true);
            if l.vispred < l.fd.unwrap_or(0) {
                short.push(format!("{g} {} vs {}", l.vispred, l.fd.unwrap_or(0)));
            }
        }
        let groups = self.groups.len();
        let _ = writeln!(
            s,
            "- {n}: coverage ≥ Fast Downward's in every domain — {}",
            if short.is_empty() {
                format!("met ({groups} domains)")
            } else {
                format!("**not met**: short in {} of {groups} domains ({})", short.len(), short.join(", "))
            }
        );
        let ps = pairs(self.runs, &self.all, c);
        let l = line(&ps, true);
        let both: Vec<(&TaskRun, &TaskRun)> = ps.iter().filter_map(Pair::both).collect();
        let vm = median(both.iter().map(|(v, _)| v.wall_s).collect());
        let fm = median(both.iter().map(|(_, f)| f.wall_s).collect());
        let _ = writeln!(
            s,
            "- {n}: median whole-process time ≤ {WALL_TARGET}× Fast Downward's — {}",
            match l.wall {
                None => "not measured (no task both solve)".into(),
                Some(w) => format!(
                    "{}: {w:.3}× over the {} tasks both solve (median wall vispred {:.3} s, Fast Downward {:.3} s; \
                     median search-time ratio {})",
                    if w <= WALL_TARGET { "met" } else { "**not met**" },
                    l.both,
                    vm.unwrap_or(0.0),
                    fm.unwrap_or(0.0),
                    ratio(l.search)
                ),
            }
        );
        if c == Config::Opt {
            let mismatches = both.iter().filter(|(v, f)| v.cost != f.cost).count();
            let _ = writeln!(
                s,
                "- opt: A* LM-cut costs equal Fast Downward's on every task both solve — {}",
                match (l.both, mismatches) {
                    (0, _) => "not measured (no task both solve)".into(),
                    (b, 0) => format!("met ({b} tasks)"),
                    (b, m) => format!("**not met**: {m} of {b} tasks differ (listed below)"),
                }
            );
        }
    }

    /// The tasks behind the differences: solved by one planner only, by neither, and optimal
    /// costs that differ.
    fn differences(&self, s: &mut String) {
        let mut one = Vec::new();
        let mut neither = Vec::new();
        let mut costs = Vec::new();
        for &c in self.configs {
            for p in pairs(self.runs, &self.all, c) {
                let (v, f) = (p.vispred.is_some_and(|r| r.solved), p.fd.is_some_and(|r| r.solved));
                let task = format!("{} {} {}", c.name(), p.task.group, code(&p.task.problem));
                if v != f && self.fd_ran {
                    let (who, other, r) = if v { ("vispred", "FD", p.fd) } else { ("FD", "vispred", p.vispred) };
                    let winner = if v { p.vispred } else { p.fd };
                    let mark =
                        winner.filter(|r| !r.note.is_empty()).map_or(String::new(), |r| format!(" ({})", r.note));
                    one.push(format!("- {task}: {who} only{mark}; {other}: {}", why(r)));
                } else if !v && !f {
                    let fd = if self.fd_ran { format!("; FD: {}", why(p.fd)) } else { String::new() };
                    neither.push(format!("- {task}: vispred: {}{fd}", why(p.vispred)));
                }
                if let (Config::Opt, Some((vr, fr))) = (c, p.both())
                    && vr.cost != fr.cost
                {
                    let n = |x: Option<u64>| x.map_or("?".into(), |x| x.to_string());
                    costs.push(format!(
                        "- {} {}: vispred {}, FD {}",
                        p.task.group,
                        code(&p.task.problem),
                        n(vr.cost),
                        n(fr.cost)
                    ));
                }
            }
        }
        for (title, list) in [
            ("Solved by one planner only", &one),
            (if self.fd_ran { "Solved by neither" } else { "Unsolved" }, &neither),
            ("Optimal costs that differ", &costs),
        ] {
            if !list.is_empty() {
                let _ = writeln!(s, "\n{title}:\n");
                for l in list {
                    let _ = writeln!(s, "{l}");
                }
            }
        }
    }
}
