//! The seed distribution of each environment × approach: every seed's success for the strip
//! figure, and for `report.md` the worst seeds with why their learning stopped, so that a
//! mean ± std that hides a few failed seeds does not hide which ones and how they ended.

use std::fmt::Write as _;

use super::axes;
use crate::results::RunRow;

/// How many seeds below a cell's best are listed at most, unless more are below [`GOOD`].
const WORST: usize = 3;

/// Success (%) below which a seed is always listed.
const GOOD: f64 = 95.0;

/// A run's test success in %.
fn success(r: &RunRow) -> f64 {
    100.0 * r.success_rate
}

/// The runs of one environment × approach, by seed.
fn cell<'a>(runs: &'a [RunRow], env: &str, approach: &str) -> Vec<&'a RunRow> {
    let mut rs: Vec<&RunRow> = runs.iter().filter(|r| r.env == env && r.approach == approach).collect();
    rs.sort_by_key(|r| (r.seed, r.id));
    rs
}

/// The cell's worst seeds, lowest success first (ties by seed): those below the cell's best,
/// at most [`WORST`] of them, but every seed below [`GOOD`] whatever their number.
pub fn worst<'a>(runs: &[&'a RunRow]) -> Vec<&'a RunRow> {
    let best = runs.iter().map(|r| success(r)).fold(f64::NEG_INFINITY, f64::max);
    let mut below: Vec<&RunRow> = runs.iter().copied().filter(|r| success(r) < best).collect();
    below.sort_by(|a, b| success(a).total_cmp(&success(b)).then(a.seed.cmp(&b.seed)));
    let failing = below.iter().filter(|r| success(r) < GOOD).count();
    below.truncate(WORST.max(failing));
    below
}

/// A stop reason as the table shows it; `—` where the run recorded none.
fn reason(r: &RunRow) -> &str {
    r.stop_reason.as_deref().unwrap_or("—")
}

/// How often each stop reason ended the cell's runs, most frequent first.
fn reason_counts(runs: &[&RunRow]) -> String {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for r in runs {
        match counts.iter_mut().find(|(name, _)| *name == reason(r)) {
            Some((_, n)) => *n += 1,
            None => counts.push((reason(r), 1)),
        }
    }
    counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    counts.iter().map(|(name, n)| format!("{name} × {n}")).collect::<Vec<_>>().join(", ")
}

/// One cell's row of the seeds table.
fn row(env: &str, approach: &str, rs: &[&RunRow]) -> String {
    let listed = worst(rs);
    let seeds = if listed.is_empty() {
        format!("none (every seed at {:.1} %)", success(rs[0]))
    } else {
        let each: Vec<String> =
            listed.iter().map(|r| format!("seed {}: {:.1} % ({})", r.seed, success(r), reason(r))).collect();
        each.join("; ")
    };
    let failing = rs.iter().filter(|r| success(r) < GOOD).count();
    format!("| {env} | {approach} | {} | {failing} | {} | {seeds} |", rs.len(), reason_counts(rs))
}

/// `report.md`'s section on the seeds: per environment × approach, how many seeds fell below
/// [`GOOD`], how the runs' learning stopped, and the worst seeds with their stop reasons.
pub fn markdown(runs: &[RunRow]) -> String {
    let (envs, approaches) = axes(runs);
    let mut out = format!(
        "\n## Seeds\n\nThe worst seeds of each environment × approach: those below its best seed, lowest first, at \
         most {WORST} unless more fall below {GOOD:.0} % (then all of those), each with why its learning loop \
         stopped (`learning.stop_reason` of its `results.json`, such as `no_failed_plans` or \
         `iteration_limit`; — where the run has no learning loop, as oracle and MAPLE, or was stored before it \
         was recorded). The strip figure below shows every seed.\n\n\
         | environment | approach | seeds | below {GOOD:.0} % | stop reasons | worst seeds |\n\
         |---|---|---:|---:|---|---|\n"
    );
    for env in &envs {
        for approach in &approaches {
            let rs = cell(runs, env, approach);
            if !rs.is_empty() {
                let _ = writeln!(out, "{}", row(env, approach, &rs));
            }
        }
    }
    out
}

/// The horizontal offset of a cell's `k`-th seed in its strip, in [-0.5, 0.5): the golden
/// ratio's multiples spread any number of dots evenly without randomness, so the figure is
/// the same on every run.
pub fn jitter(k: usize) -> f64 {
    const PHI: f64 = 0.618_033_988_749_894_9;
    (k as f64 * PHI).fract() - 0.5
}

/// The strip figure's dots: `points[e][a]` holds (offset, success %) for each seed of
/// approach `a` in environment `e`, by seed.
pub fn strip_points(runs: &[RunRow], envs: &[String], approaches: &[String]) -> Vec<Vec<Vec<(f64, f64)>>> {
    envs.iter()
        .map(|e| {
            approaches
                .iter()
                .map(|a| cell(runs, e, a).iter().enumerate().map(|(k, r)| (jitter(k), success(r))).collect())
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(env: &str, approach: &str, seed: u64, rate: f64, reason: Option<&str>) -> RunRow {
        RunRow {
            id: seed as i64,
            env: env.into(),
            approach: approach.into(),
            seed,
            num_tasks: 50,
            success_rate: rate,
            budget_used_pct: None,
            mean_nodes: None,
            mean_nodes_generated: None,
            mean_time_s: None,
            learn_wall_s: None,
            interactions: None,
            iterations: None,
            stop_reason: reason.map(str::to_string),
            ..RunRow::default()
        }
    }

    fn seeds_of(rs: &[&RunRow]) -> Vec<u64> {
        rs.iter().map(|r| r.seed).collect()
    }

    #[test]
    fn the_worst_are_below_the_best_at_most_three_unless_more_fail() {
        let rates = [1.0, 0.98, 0.96, 0.97, 0.99, 1.0];
        let runs: Vec<RunRow> =
            rates.iter().enumerate().map(|(i, &x)| run("b", "ours", i as u64 + 1, x, None)).collect();
        let refs: Vec<&RunRow> = runs.iter().collect();
        assert_eq!(seeds_of(&worst(&refs)), [3, 4, 2], "the three lowest, lowest first");
        let rates = [0.1, 1.0, 0.0, 0.9, 0.0, 0.5, 0.99];
        let runs: Vec<RunRow> =
            rates.iter().enumerate().map(|(i, &x)| run("b", "ours", i as u64 + 1, x, None)).collect();
        let refs: Vec<&RunRow> = runs.iter().collect();
        assert_eq!(seeds_of(&worst(&refs)), [3, 5, 1, 6, 4], "every seed below 95 %, ties by seed");
        let all_good = [run("b", "ours", 1, 1.0, None), run("b", "ours", 2, 1.0, None)];
        assert!(worst(&all_good.iter().collect::<Vec<_>>()).is_empty(), "no seed is below the best");
    }

    #[test]
    fn the_table_lists_each_cell_with_its_worst_seeds_and_stop_reasons() {
        let runs = [
            run("balance", "ours", 1, 1.0, Some("no_failed_plans")),
            run("balance", "ours", 2, 0.0, Some("no_failed_plans")),
            run("balance", "ours", 3, 0.26, Some("iteration_limit")),
            run("cover", "oracle", 1, 1.0, None),
            run("cover", "ours", 1, 1.0, Some("no_failed_plans")),
            run("cover", "ours", 2, 1.0, None),
        ];
        let md = markdown(&runs);
        let lines: Vec<&str> = md.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| environment")).collect();
        assert_eq!(
            lines,
            [
                "| cover | ours | 2 | 0 | no_failed_plans × 1, — × 1 | none (every seed at 100.0 %) |",
                "| cover | oracle | 1 | 0 | — × 1 | none (every seed at 100.0 %) |",
                "| balance | ours | 3 | 2 | no_failed_plans × 2, iteration_limit × 1 | seed 2: 0.0 % (no_failed_plans); \
                 seed 3: 26.0 % (iteration_limit) |",
            ],
            "{md}"
        );
    }

    #[test]
    fn the_strip_has_one_dot_per_seed_spread_the_same_way_every_time() {
        let runs: Vec<RunRow> =
            (1..=20).map(|s| run("cover", "ours", s, if s == 7 { 0.5 } else { 1.0 }, None)).collect();
        let envs = vec!["cover".to_string(), "blocks".to_string()];
        let approaches = vec!["ours".to_string()];
        let points = strip_points(&runs, &envs, &approaches);
        assert_eq!((points.len(), points[0][0].len(), points[1][0].len()), (2, 20, 0));
        assert_eq!(points[0][0][6].1, 50.0, "seed 7's success in %");
        assert!(points[0][0].iter().all(|&(x, _)| (-0.5..0.5).contains(&x)));
        let mut xs: Vec<f64> = points[0][0].iter().map(|p| p.0).collect();
        xs.sort_by(f64::total_cmp);
        assert!(xs.windows(2).all(|w| w[1] - w[0] > 0.01), "no two dots on top of each other: {xs:?}");
        assert_eq!(points, strip_points(&runs, &envs, &approaches), "deterministic");
    }
}
