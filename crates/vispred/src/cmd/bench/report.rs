//! Markdown for benchmark results, and updating one section of `docs/benchmarks.md` between
//! markers so each `vispred bench ...` keeps the other sections intact.

use std::collections::HashMap;
use std::fmt::Write;
use std::path::Path;

use super::plan::{Planner, Run, Set};
use crate::cli::BenchPlanArgs;
use crate::exit::Exit;

pub(super) fn median(mut xs: Vec<f64>) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    Some(if n % 2 == 1 { xs[n / 2] } else { (xs[n / 2 - 1] + xs[n / 2]) / 2.0 })
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

struct Summary {
    solved: usize,
    total: usize,
    wall_med: Option<f64>,
    wall_mean: Option<f64>,
    wall_max: Option<f64>,
    exp_med: Option<f64>,
    len_med: Option<f64>,
}

fn summarize(runs: &[&Run]) -> Summary {
    let solved: Vec<&&Run> = runs.iter().filter(|r| r.solved).collect();
    let walls: Vec<f64> = solved.iter().map(|r| r.wall_s).collect();
    Summary {
        solved: solved.len(),
        total: runs.len(),
        wall_med: median(walls.clone()),
        wall_mean: mean(&walls),
        wall_max: walls.iter().copied().reduce(f64::max),
        exp_med: median(solved.iter().filter_map(|r| r.expansions.map(|e| e as f64)).collect()),
        len_med: median(solved.iter().filter_map(|r| r.plan_length.map(|e| e as f64)).collect()),
    }
}

fn f3(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.4}"))
}

fn f0(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| if v.fract() == 0.0 { format!("{v:.0}") } else { format!("{v:.1}") })
}

/// Today's date (UTC) as YYYY-MM-DD.
pub fn today() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let days = secs.div_euclid(86_400);
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cores} cores, {cpu}")
}

pub fn plan_report(runs: &[Run], sets: &[Set], args: &BenchPlanArgs) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Planner: vispred vs Fast Downward vs pyperplan\n");
    let _ = writeln!(
        s,
        "Measured {} on {} by `vispred bench plan --sets {} --timeout {}{}` (release build). \
         Every run is a whole process (start-up, parsing, grounding/translation, search), one at a time, \
         with a {} s timeout; every plan was checked with vispred's validator, and only valid plans count as solved. \
         Configurations: vispred `plan --search lazy-gbfs --heuristic ff`; Fast Downward 26.6 (PyPI `up-fast-downward` 1.0.0) \
         `let(h, ff(), lazy_greedy([h], preferred=[h]))`; pyperplan 2.1 `-s gbf -H hff` (STRIPS sets only: it has no axioms).\n",
        today(),
        machine(),
        args.sets.join(","),
        args.timeout,
        args.limit.map(|n| format!(" --limit {n}")).unwrap_or_default(),
        args.timeout,
    );
    let _ =
        writeln!(s, "| set | planner | solved | wall s median / mean / max | expansions median | plan length median |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    let mut checks = Vec::new();
    for set in sets {
        let summaries = set_rows(&mut s, runs, set);
        checks.extend(set_checks(set, &summaries));
    }
    let _ = writeln!(s, "\nTargets:\n");
    for c in checks {
        let _ = writeln!(s, "- {c}");
    }
    let failures: Vec<&Run> = runs.iter().filter(|r| !r.solved).collect();
    if !failures.is_empty() {
        let _ = writeln!(s, "\nUnsolved runs:\n");
        for r in failures.iter().take(40) {
            let _ = writeln!(s, "- {} {} {}: {}", r.planner.label(), r.set, r.problem, r.note);
        }
    }
    s
}

/// The table's rows of `set`, one per planner that ran on it; their summaries.
fn set_rows(s: &mut String, runs: &[Run], set: &Set) -> HashMap<Planner, Summary> {
    let mut summaries = HashMap::new();
    for planner in [Planner::Vispred, Planner::FastDownward, Planner::Pyperplan] {
        let rs: Vec<&Run> = runs.iter().filter(|r| r.set == set.name && r.planner == planner).collect();
        if rs.is_empty() {
            continue;
        }
        let m = summarize(&rs);
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} | {} / {} / {} | {} | {} |",
            set.name,
            planner.label(),
            m.solved,
            m.total,
            f3(m.wall_med),
            f3(m.wall_mean),
            f3(m.wall_max),
            f0(m.exp_med),
            f0(m.len_med)
        );
        summaries.insert(planner, m);
    }
    summaries
}

/// `set`'s targets, met or missed: vispred's coverage, its median wall time against Fast
/// Downward's, and on IPC sets its coverage against Fast Downward's, else its time against
/// pyperplan's.
fn set_checks(set: &Set, summaries: &HashMap<Planner, Summary>) -> Vec<String> {
    let mut checks = Vec::new();
    let wall_med = |p: Planner| summaries.get(&p).and_then(|m| m.wall_med);
    let v = wall_med(Planner::Vispred);
    let (vs, vt) = summaries.get(&Planner::Vispred).map_or((0, 0), |m| (m.solved, m.total));
    checks.push(format!("{}: coverage {vs}/{vt} {}", set.name, mark(vs == vt)));
    let ipc = set.name.starts_with("ipc/");
    if let (Some(v), Some(fd)) = (v, wall_med(Planner::FastDownward)) {
        let limit = if ipc { 0.5 } else { 0.25 };
        checks.push(format!(
            "{}: median wall {:.3}× Fast Downward's (target ≤ {limit}×) {}",
            set.name,
            v / fd,
            mark(v / fd <= limit)
        ));
    }
    if ipc {
        if let Some(fs) = summaries.get(&Planner::FastDownward).map(|m| m.solved) {
            checks.push(format!("{}: coverage {vs} vs Fast Downward's {fs} (target ≥) {}", set.name, mark(vs >= fs)));
        }
    } else if let (Some(v), Some(pp)) = (v, wall_med(Planner::Pyperplan)) {
        checks.push(format!(
            "{}: median wall {:.3}× pyperplan's (target ≤ 0.1×) {}",
            set.name,
            v / pp,
            mark(v / pp <= 0.1)
        ));
    }
    checks
}

fn mark(ok: bool) -> &'static str {
    if ok { "— met" } else { "— **missed**" }
}

/// Replaces (or appends) the section `name` of a markdown file, delimited by HTML comments.
pub fn write_section(path: &Path, name: &str, body: &str) -> Result<(), Exit> {
    let start = format!("<!-- bench:{name}:start -->");
    let end = format!("<!-- bench:{name}:end -->");
    let old = std::fs::read_to_string(path).unwrap_or_else(|_| "# Benchmarks\n\nFigures measured on the project machine; each section names the command that produced it.\n".into());
    let block = format!("{start}\n{body}{end}");
    let new = match (old.find(&start), old.find(&end)) {
        (Some(a), Some(b)) if a < b => format!("{}{}{}", &old[..a], block, &old[b + end.len()..]),
        _ => format!("{}\n{}\n", old.trim_end(), block),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
    }
    // Write to a temporary file first so an interrupted run never truncates the report.
    let tmp = path.with_extension("md.tmp");
    std::fs::write(&tmp, new).map_err(|e| Exit::input(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| Exit::input(format!("cannot write {}: {e}", path.display())))
}
