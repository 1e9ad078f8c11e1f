//! The `bench:growth` section: per environment a table with a row per point (mean ± std over
//! the seeds of learning time, score evaluations and interactions) and, in its caption, the
//! growth exponent of each cost along each axis.

use std::fmt::Write as _;

use super::growth::{Axis, Measured, Outcome, Point};
use super::report::{machine, today};
use crate::cli::BenchGrowthArgs;
use crate::cmd::report::mean_std;

/// One environment's points and, per point, the runs made at it (seed, outcome); a seed
/// without a run was left out because a run at that point or a smaller one was stopped.
#[derive(Clone, Debug)]
pub(super) struct EnvGrowth {
    pub env: String,
    pub seeds: Vec<u64>,
    pub points: Vec<Point>,
    pub runs: Vec<Vec<(u64, Outcome)>>,
}

/// A cost the tables, fits and plots show.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Cost {
    Learn,
    Selection,
    Evals,
    Interactions,
}

impl Cost {
    pub const ALL: [Cost; 4] = [Cost::Learn, Cost::Selection, Cost::Evals, Cost::Interactions];

    pub fn name(self) -> &'static str {
        match self {
            Cost::Learn => "learning time",
            Cost::Selection => "selection time",
            Cost::Evals => "score evaluations",
            Cost::Interactions => "interactions",
        }
    }

    pub fn of(self, m: &Measured) -> f64 {
        match self {
            Cost::Learn => m.learn_s,
            Cost::Selection => m.selection_s,
            Cost::Evals => m.score_evals,
            Cost::Interactions => m.interactions,
        }
    }
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Tasks => "training tasks",
            Axis::Objects => "objects per training task",
        }
    }
}

/// The least-squares slope of ln y on ln x: the exponent b of y ∝ x^b. `None` without two
/// distinct sizes; points that are not positive are left out (no logarithm).
pub(super) fn exponent(points: &[(f64, f64)]) -> Option<f64> {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = logs.len() as f64;
    let (mx, my) = (logs.iter().map(|p| p.0).sum::<f64>() / n, logs.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = logs.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    (logs.len() >= 2 && sxx > 1e-12).then(|| sxy / sxx)
}

impl EnvGrowth {
    /// The axes this environment was measured along.
    pub fn axes(&self) -> Vec<Axis> {
        let mut axes: Vec<Axis> = self.points.iter().map(|p| p.axis).collect();
        axes.dedup();
        axes
    }

    /// The costs some finished run recorded (selection time is not recorded by every
    /// learner).
    pub fn costs(&self) -> Vec<Cost> {
        let axes = self.axes();
        Cost::ALL
            .into_iter()
            .filter(|&c| axes.iter().any(|&a| self.samples(a, c).iter().any(|s| s.1.is_finite())))
            .collect()
    }

    /// The finished runs of each point of `axis`, with the point.
    fn done(&self, axis: Axis) -> impl Iterator<Item = (&Point, Vec<&Measured>)> {
        self.points.iter().zip(&self.runs).filter(move |(p, _)| p.axis == axis).map(|(p, runs)| {
            let done = runs.iter().filter_map(|(_, o)| if let Outcome::Done(m) = o { Some(m) } else { None });
            (p, done.collect())
        })
    }

    /// (size, cost) of every finished run along `axis`: what the exponent is fitted to.
    pub fn samples(&self, axis: Axis, cost: Cost) -> Vec<(f64, f64)> {
        self.done(axis).flat_map(|(p, ms)| ms.into_iter().map(move |m| (p.size, cost.of(m)))).collect()
    }

    /// (size, mean cost) per point of `axis` with a finished run.
    pub fn means(&self, axis: Axis, cost: Cost) -> Vec<(f64, f64)> {
        self.done(axis)
            .filter_map(|(p, ms)| {
                let xs: Vec<f64> = ms.iter().map(|m| cost.of(m)).filter(|x| x.is_finite()).collect();
                (!xs.is_empty()).then(|| (p.size, mean_std(&xs).0))
            })
            .collect()
    }

    /// (size, seconds) of each point of `axis` whose runs were all stopped: learning there
    /// took at least that long.
    pub fn stopped(&self, axis: Axis) -> Vec<(f64, f64)> {
        self.points
            .iter()
            .zip(&self.runs)
            .filter(|(p, runs)| p.axis == axis && !runs.is_empty())
            .filter_map(|(p, runs)| {
                let secs = runs.iter().map(|(_, o)| if let Outcome::TimedOut(s, _) = o { Some(*s) } else { None });
                secs.collect::<Option<Vec<f64>>>().map(|s| (p.size, s.into_iter().fold(0.0, f64::max)))
            })
            .collect()
    }

    pub fn exponent(&self, axis: Axis, cost: Cost) -> Option<f64> {
        exponent(&self.samples(axis, cost))
    }
}

impl Cost {
    /// Its column's header and the digits its means are shown with.
    fn column(self) -> (&'static str, usize) {
        match self {
            Cost::Learn => ("learning s", 2),
            Cost::Selection => ("selection s", 2),
            Cost::Evals => ("score evaluations", 0),
            Cost::Interactions => ("interactions", 0),
        }
    }
}

/// A run's outcome in a progress line.
pub(super) fn outcome_text(o: &Outcome) -> String {
    match o {
        Outcome::Done(m) => {
            let selection =
                if m.selection_s.is_finite() { format!(", selection {:.2} s", m.selection_s) } else { String::new() };
            format!(
                "learning {:.2} s{selection}, {} score evaluations, {} interactions, {} iterations",
                m.learn_s, m.score_evals, m.interactions, m.iterations
            )
        }
        Outcome::TimedOut(s, progress) => format!("stopped after {s:.0} s, still learning ({progress})"),
        Outcome::Failed(why) => format!("failed: {why}"),
    }
}

fn b_text(b: Option<f64>) -> String {
    b.map_or("not fitted (fewer than two sizes)".into(), |b| format!("b = {b:.2}"))
}

/// The caption: each axis' exponents.
fn caption(g: &EnvGrowth) -> String {
    let axes: Vec<String> = g
        .axes()
        .into_iter()
        .map(|axis| {
            let bs: Vec<String> =
                g.costs().iter().map(|&c| format!("{} {}", c.name(), b_text(g.exponent(axis, c)))).collect();
            format!("against {}: {}", axis.name(), bs.join(", "))
        })
        .collect();
    format!("**{}**: cost ∝ size^b, {}.", g.env, axes.join("; "))
}

/// Mean ± std of the finite values, or a dash.
fn mean_pm(xs: &[f64], digits: usize) -> String {
    let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if xs.is_empty() {
        return "—".into();
    }
    let (m, s) = mean_std(&xs);
    format!("{m:.digits$} ± {s:.digits$}")
}

/// A point's row: means over its finished runs; runs that did not finish are named in the
/// first cost's cell.
fn row(p: &Point, runs: &[(u64, Outcome)], costs: &[Cost], seeds: &[u64]) -> String {
    let done: Vec<&Measured> =
        runs.iter().filter_map(|(_, o)| if let Outcome::Done(m) = o { Some(m) } else { None }).collect();
    let mut notes: Vec<String> = runs
        .iter()
        .filter_map(|(seed, o)| match o {
            Outcome::Done(_) => None,
            Outcome::TimedOut(s, progress) => Some(match progress.as_str() {
                "" => format!("seed {seed} stopped after {s:.0} s"),
                p => format!("seed {seed} stopped after {s:.0} s, still learning: {p}"),
            }),
            Outcome::Failed(why) => Some(format!("seed {seed} failed: {}", why.replace('|', "\\|"))),
        })
        .collect();
    let left: Vec<String> =
        seeds.iter().filter(|s| !runs.iter().any(|(r, _)| r == *s)).map(|s| s.to_string()).collect();
    if runs.is_empty() {
        notes.push("not run: a smaller point of this axis was stopped".into());
    } else if !left.is_empty() {
        notes.push(format!("seed{} {} not run", if left.len() > 1 { "s" } else { "" }, left.join(", ")));
    }
    let mut cells: Vec<String> =
        costs.iter().map(|&c| mean_pm(&done.iter().map(|m| c.of(m)).collect::<Vec<_>>(), c.column().1)).collect();
    cells.push(mean_pm(&done.iter().map(|m| m.iterations).collect::<Vec<_>>(), 1));
    if !notes.is_empty() {
        let notes = notes.join("; ");
        cells[0] = if done.is_empty() { notes } else { format!("{} ({notes})", cells[0]) };
    }
    format!(
        "| {} | {} | {} | {} | {}/{} | {} |",
        p.axis.name(),
        p.label,
        p.tasks,
        super::growth::counts_text(&p.objects),
        done.len(),
        runs.len(),
        cells.join(" | ")
    )
}

fn env_table(out: &mut String, g: &EnvGrowth) {
    let _ = writeln!(out, "### {}\n\n{}\n", g.env, caption(g));
    let costs = g.costs();
    let heads: Vec<&str> = costs.iter().map(|c| c.column().0).collect();
    let _ = writeln!(
        out,
        "| axis | point | training tasks | objects per task | runs | {} | iterations |\n|---|---|---:|---|---:|{}---:|",
        heads.join(" | "),
        "---:|".repeat(heads.len())
    );
    for (p, runs) in g.points.iter().zip(&g.runs) {
        let _ = writeln!(out, "{}", row(p, runs, &costs, &g.seeds));
    }
    let _ = writeln!(out, "\n![{}: learning cost against size, log-log](figures/growth-{}.png)\n", g.env, g.env);
}

/// The command line that made the section.
fn command(args: &BenchGrowthArgs, seeds: &[u64]) -> String {
    let join = |xs: Vec<String>| xs.join(",");
    let objects: Vec<String> = args
        .objects
        .iter()
        .map(|a| match a.env.as_str() {
            "" => " --objects none".to_string(),
            env => {
                let ranges = a.ranges.iter().map(|(l, h)| if l == h { l.to_string() } else { format!("{l}-{h}") });
                format!(" --objects {env}:{}", join(ranges.collect()))
            }
        })
        .collect();
    format!(
        "vispred bench growth --envs {} --seeds {} --scales {}{} --run-timeout {}{}",
        args.envs.join(","),
        join(seeds.iter().map(|s| s.to_string()).collect()),
        join(args.scales.iter().map(|s| s.to_string()).collect()),
        objects.concat(),
        args.run_timeout,
        args.set.iter().map(|s| format!(" --set {s}")).collect::<String>()
    )
}

/// What the section says selection's cost is measured by.
fn selection_text(envs: &[EnvGrowth]) -> &'static str {
    let timed = envs.iter().any(|g| g.costs().contains(&Cost::Selection));
    if timed {
        "Selection s is `learning.selection_s`, the time the runs spent selecting; score evaluations are the sets \
         selection's subset search scored, summed over the run's selections."
    } else {
        "The learner records no selection time (its learning curve has only the wall time at the end of each \
         iteration), so selection is measured by its score evaluations: the sets its subset search scored, summed \
         over the run's selections. Each selection stops at a fixed number of evaluations (`learn.max_evals` \
         and the refinement's), so they grow with the iterations, not with the data each evaluation reads."
    }
}

/// What the machine's load was while the runs went: other processes on its cores make every
/// time longer.
fn load_text(loads: &[f64]) -> String {
    let mut l = loads.to_vec();
    l.sort_by(f64::total_cmp);
    match (l.first(), l.last()) {
        (Some(lo), Some(hi)) => {
            let range = if hi - lo < 0.05 {
                format!("{lo:.1}")
            } else {
                format!("{lo:.1}–{hi:.1} (median {:.1})", super::report::median(l.clone()).unwrap_or(*lo))
            };
            format!(
                " The 1-minute load average before each run was {range} on {} cores: above 1, other processes \
                 shared the cores, and the times are longer than on an idle machine.",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            )
        }
        _ => String::new(),
    }
}

/// The section's Markdown.
pub(super) fn section(envs: &[EnvGrowth], args: &BenchGrowthArgs, seeds: &[u64], loads: &[f64]) -> String {
    let mut out = format!(
        "## Learning: how its cost grows\n\n\
         Measured {} on {} by `{}` (release build): one `vispred learn --approach ours --num-tasks 1` process per \
         point and seed, one at a time.{} The task axis multiplies each environment's default number of training \
         tasks; the object axis sets the objects per training task (`env.train_objects`) at the default number of \
         tasks. Learning s is `learning.wall_s` (exploration, proposal, selection and HLA learning, without the \
         test task). {} Means ± population std over the finished runs; a run still learning \
         after {} s is stopped, and the larger points of its axis are not run. The exponent b of each cost is the \
         least-squares slope of ln cost on ln size over every finished run (size: training tasks, or the mean \
         objects per training task). The plots (each cost's mean over its value at the smallest size, log-log, \
         with a dashed line of slope 1; a triangle where learning was stopped, at the time it had taken) are \
         written by the command to `figures/` beside this file.\n\n",
        today(),
        machine(),
        command(args, seeds),
        load_text(loads),
        selection_text(envs),
        args.run_timeout,
    );
    for g in envs {
        env_table(&mut out, g);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measured(learn_s: f64, interactions: f64) -> Outcome {
        Outcome::Done(Measured { learn_s, selection_s: f64::NAN, score_evals: 100.0, interactions, iterations: 2.0 })
    }

    fn point(axis: Axis, tasks: usize, objects: Vec<usize>, size: f64) -> Point {
        Point { axis, label: format!("{size}"), tasks, objects, size, extra: Vec::new() }
    }

    /// Cover-like: learning time grows with the square of the tasks, interactions linearly;
    /// the object axis has one point stopped and one not run.
    fn growth() -> EnvGrowth {
        let points = vec![
            point(Axis::Tasks, 5, vec![2], 5.0),
            point(Axis::Tasks, 10, vec![2], 10.0),
            point(Axis::Tasks, 20, vec![2], 20.0),
            point(Axis::Objects, 5, vec![3, 4], 3.5),
            point(Axis::Objects, 5, vec![6, 7, 8], 7.0),
            point(Axis::Objects, 5, vec![10, 11, 12], 11.0),
        ];
        let runs = vec![
            vec![(1, measured(1.0, 50.0)), (2, measured(1.0, 50.0))],
            vec![(1, measured(4.0, 100.0)), (2, measured(4.0, 100.0))],
            vec![(1, measured(16.0, 200.0)), (2, Outcome::Failed("exit status: 2: error: x | y".into()))],
            vec![(1, measured(2.0, 10.0))],
            vec![(1, Outcome::TimedOut(600.0, "8 iterations done, training solve rate 0 %, 1639 interactions".into()))],
            vec![],
        ];
        EnvGrowth { env: "cover".into(), seeds: vec![1, 2], points, runs }
    }

    #[test]
    fn exponent_is_the_log_log_slope() {
        let cube: Vec<(f64, f64)> = [1.0, 2.0, 4.0, 8.0].iter().map(|&x: &f64| (x, 3.0 * x.powi(3))).collect();
        assert!((exponent(&cube).unwrap() - 3.0).abs() < 1e-9);
        // Noise around y ∝ x: the slope of the least-squares line, not of any pair.
        let noisy = [(1.0, 1.0), (1.0, 4.0), (4.0, 8.0), (4.0, 8.0)];
        assert!((exponent(&noisy).unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(exponent(&[(2.0, 1.0), (2.0, 5.0)]), None);
        assert_eq!(exponent(&[(1.0, 1.0)]), None);
        // A non-positive cost has no logarithm: left out.
        assert!((exponent(&[(1.0, 0.0), (1.0, 2.0), (2.0, 4.0)]).unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn fits_take_finished_runs_only() {
        let g = growth();
        assert!((g.exponent(Axis::Tasks, Cost::Learn).unwrap() - 2.0).abs() < 1e-9);
        assert!((g.exponent(Axis::Tasks, Cost::Interactions).unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(g.exponent(Axis::Objects, Cost::Learn), None);
        assert_eq!(g.means(Axis::Tasks, Cost::Learn), vec![(5.0, 1.0), (10.0, 4.0), (20.0, 16.0)]);
        assert_eq!(g.axes(), vec![Axis::Tasks, Axis::Objects]);
        assert_eq!(g.stopped(Axis::Objects), vec![(7.0, 600.0)]);
        assert!(g.stopped(Axis::Tasks).is_empty());
    }

    #[test]
    fn table_has_exponents_in_its_caption_and_a_row_per_point() {
        let mut out = String::new();
        env_table(&mut out, &growth());
        assert!(
            out.starts_with("### cover\n\n**cover**: cost ∝ size^b, against training tasks: learning time b = 2.00")
        );
        assert!(
            out.contains("interactions b = 1.00; against objects per training task: learning time not fitted"),
            "{out}"
        );
        assert_eq!(out.lines().filter(|l| l.starts_with("| training tasks |")).count(), 3);
        assert!(
            out.contains(
                "| training tasks | 20 | 20 | 2 | 1/2 | 16.00 ± 0.00 (seed 2 failed: exit status: 2: error: x \\| y) |"
            ),
            "{out}"
        );
        assert!(
            out.contains("| objects per training task | 7 | 5 | 6–8 | 0/1 | seed 1 stopped after 600 s, still learning: 8 iterations done, training solve rate 0 %, 1639 interactions; seed 2 not run | — | — | — |"),
            "{out}"
        );
        assert!(out.contains("| 10–12 | 0/0 | not run: a smaller point of this axis was stopped |"), "{out}");
        assert!(out.contains("](figures/growth-cover.png)"));
        assert!(!out.contains("selection s"));
    }

    #[test]
    fn a_recorded_selection_time_gets_its_column_and_exponent() {
        let mut g = growth();
        for (p, runs) in g.points.iter().zip(g.runs.iter_mut()) {
            for (_, o) in runs.iter_mut() {
                if let Outcome::Done(m) = o {
                    m.selection_s = 0.1 * p.tasks as f64;
                }
            }
        }
        let mut out = String::new();
        env_table(&mut out, &g);
        assert!(
            out.contains("| runs | learning s | selection s | score evaluations | interactions | iterations |"),
            "{out}"
        );
        assert!(out.contains("learning time b = 2.00, selection time b = 1.00,"), "{out}");
        assert!(
            out.contains("| 1/2 | 16.00 ± 0.00 (seed 2 failed: exit status: 2: error: x \\| y) | 2.00 ± 0.00 |"),
            "{out}"
        );
        assert!(selection_text(&[g]).starts_with("Selection s is `learning.selection_s`"));
        assert!(selection_text(&[growth()]).starts_with("The learner records no selection time"));
        assert!(load_text(&[2.0, 0.5, 3.0]).contains("was 0.5–3.0 (median 2.0) on "));
        assert!(load_text(&[1.0, 1.02]).contains("was 1.0 on "));
        assert_eq!(load_text(&[]), "");
    }

    #[test]
    fn the_section_replaces_only_its_own_markers() {
        let dir = std::env::temp_dir().join(format!("vispred-growth-section-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("benchmarks.md");
        let learn = "<!-- bench:learn:start -->\nlearn table\n<!-- bench:learn:end -->";
        std::fs::write(&path, format!("# Benchmarks\n\n{learn}\n\n## After\n")).unwrap();
        super::super::report::write_section(&path, "growth", "first\n").unwrap();
        super::super::report::write_section(&path, "growth", "second\n").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(learn) && text.contains("## After"), "{text}");
        assert!(text.contains("<!-- bench:growth:start -->\nsecond\n<!-- bench:growth:end -->"), "{text}");
        assert!(!text.contains("first"));
        assert_eq!(text.matches("bench:growth:start").count(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
