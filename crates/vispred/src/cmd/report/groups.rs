//! Which configuration each run of a report belongs to, so that no row or figure pools runs
//! made with different settings: runs are kept apart by their run key (the settings that
//! decide their results, `results::run_key`), or by the values of `--group-by` keys; where an
//! environment × approach holds more than one configuration, each of its rows is labelled
//! with the settings in which it differs from the others, and the report's configurations
//! section says which rows ran which configuration. `--where KEY=VALUE` keeps only some runs.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;

use crate::exit::Exit;
use crate::results::RunRow;
use crate::results::run_key::{default_value, is_known, parse_lines};

/// Keys a run has beyond its settings lines.
const RUN_FIELDS: [&str; 4] = ["env", "approach", "seed", "run_key"];

/// A key's value in a run, and whether it is the default (not set by the run).
fn value_of(r: &RunRow, key: &str) -> (String, bool) {
    match key {
        "env" => return (r.env.clone(), false),
        "approach" => return (r.approach.clone(), false),
        "seed" => return (r.seed.to_string(), false),
        "run_key" => return (r.run_key.clone(), false),
        _ => {}
    }
    if let Some((_, v)) = parse_lines(&r.run_settings).into_iter().find(|(k, _)| *k == key) {
        return (v.to_string(), false);
    }
    (default_value(&r.env, key).unwrap_or_else(|| "unset".into()), true)
}

/// `KEY` checked as something runs have; else the error, with the nearest setting.
fn check_key(flag: &str, key: &str) -> Result<(), Exit> {
    if RUN_FIELDS.contains(&key) || is_known(key) {
        return Ok(());
    }
    let hint = crate::config::keys::nearest(key).map(|n| format!(" (did you mean `{n}`?)")).unwrap_or_default();
    Err(Exit::input(format!(
        "{flag} {key}: not a setting, {}, or what a run used{hint}; `vispred config keys` lists the settings",
        RUN_FIELDS.join(", ")
    )))
}

/// The runs that pass every `--where KEY=VALUE`.
pub fn filter(runs: Vec<RunRow>, wheres: &[String]) -> Result<Vec<RunRow>, Exit> {
    let mut conds = Vec::new();
    for w in wheres {
        let (k, v) = w
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .ok_or_else(|| Exit::input(format!("--where {w}: expected KEY=VALUE")))?;
        check_key("--where", k)?;
        conds.push((k, v));
    }
    Ok(runs.into_iter().filter(|r| conds.iter().all(|(k, v)| value_of(r, k).0 == *v)).collect())
}

/// `k=v` for a label, marked when it is the default.
fn shown(r: &RunRow, key: &str) -> String {
    match value_of(r, key) {
        (v, true) => format!("{key}={v} (default)"),
        (v, false) => format!("{key}={v}"),
    }
}

/// The keys whose values are not the same in every one of `reps` (one run per configuration).
fn varying(reps: &[&RunRow]) -> Vec<String> {
    let keys: BTreeSet<&str> =
        reps.iter().flat_map(|r| parse_lines(&r.run_settings).into_iter().map(|(k, _)| k)).collect();
    keys.into_iter()
        .filter(|k| reps.iter().map(|r| value_of(r, k).0).collect::<BTreeSet<_>>().len() > 1)
        .map(str::to_string)
        .collect()
}

/// One run per run key of `runs`, by key.
fn representatives<'a>(runs: impl Iterator<Item = &'a RunRow>) -> Vec<&'a RunRow> {
    let mut by_key: BTreeMap<&str, &RunRow> = BTreeMap::new();
    for r in runs {
        by_key.entry(r.run_key.as_str()).or_insert(r);
    }
    by_key.into_values().collect()
}

/// Each run's configuration label, by run id: empty where its environment × approach holds
/// one configuration (and no `--group-by`); else the settings in which its configuration
/// differs from the others of its environment × approach, or the `--group-by` keys' values,
/// with the settings that differ between the runs a row pools.
pub fn labels(runs: &[RunRow], group_by: &[String]) -> Result<HashMap<i64, String>, Exit> {
    for k in group_by {
        check_key("--group-by", k)?;
    }
    let mut out = HashMap::new();
    if group_by.is_empty() {
        // Per environment × approach: how many configurations, and the keys they differ in.
        let mut per_cell: HashMap<(&str, &str), (usize, Vec<String>)> = HashMap::new();
        for r in runs {
            let (n, keys) = per_cell.entry((&r.env, &r.approach)).or_insert_with(|| {
                let here = representatives(runs.iter().filter(|x| x.env == r.env && x.approach == r.approach));
                (here.len(), if here.len() > 1 { varying(&here) } else { Vec::new() })
            });
            let label = match (*n, keys.is_empty()) {
                (0 | 1, _) => String::new(),
                (_, true) => format!("run key {}", r.run_key),
                (_, false) => keys.iter().map(|k| shown(r, k)).collect::<Vec<_>>().join(", "),
            };
            out.insert(r.id, label);
        }
        return Ok(out);
    }
    let row_of = |r: &RunRow| group_by.iter().map(|k| shown(r, k)).collect::<Vec<_>>().join(", ");
    let mut rows: BTreeMap<(String, String, String), Vec<&RunRow>> = BTreeMap::new();
    for r in runs {
        rows.entry((r.env.clone(), r.approach.clone(), row_of(r))).or_default().push(r);
    }
    for ((_, _, label), members) in &rows {
        let reps = representatives(members.iter().copied());
        let mut text = label.clone();
        if reps.len() > 1 {
            let _ = write!(text, "; pools {} configurations differing in {}", reps.len(), varying(&reps).join(", "));
        }
        for r in members {
            out.insert(r.id, text.clone());
        }
    }
    Ok(out)
}

/// The series name of a run in tables and figures: its approach, and its label if it has one.
pub fn series(approach: &str, label: &str) -> String {
    if label.is_empty() { approach.to_string() } else { format!("{approach} [{label}]") }
}

/// The approach of a series name.
pub fn approach_of(series: &str) -> &str {
    series.split(" [").next().unwrap_or(series)
}

/// `report.md`'s section on the configurations: each run key with how many runs it has and
/// its settings (those that differ from the defaults, and what the runs used).
pub fn markdown(runs: &[RunRow]) -> String {
    let reps = representatives(runs.iter());
    let settings = |r: &RunRow| {
        let lines: Vec<String> = parse_lines(&r.run_settings).iter().map(|(k, v)| format!("`{k}={v}`")).collect();
        if lines.is_empty() { "all defaults".to_string() } else { lines.join(", ") }
    };
    let mut out = String::from("\n## Configurations\n\n");
    if reps.len() == 1 {
        let _ =
            writeln!(out, "Every run has one configuration (run key `{}`): {}.", reps[0].run_key, settings(reps[0]));
        return out;
    }
    let _ = writeln!(
        out,
        "The runs hold {} configurations (run keys: the settings that decide a run's results, without seed and \
         paths). Tables and figures keep them apart, each row labelled with the settings in which it differs; \
         `vispred report --where KEY=VALUE` keeps some, `--group-by KEY` pools by chosen keys.\n\n\
         | run key | runs | environment × approach | settings |\n|---|---:|---|---|",
        reps.len()
    );
    for r in reps {
        let mine: Vec<&RunRow> = runs.iter().filter(|x| x.run_key == r.run_key).collect();
        let cells: BTreeSet<String> = mine.iter().map(|x| format!("{} {}", x.env, x.approach)).collect();
        let cells = cells.into_iter().collect::<Vec<_>>().join(", ");
        let _ = writeln!(out, "| `{}` | {} | {cells} | {} |", r.run_key, mine.len(), settings(r));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(id: i64, env: &str, seed: u64, settings: &str) -> RunRow {
        RunRow {
            id,
            env: env.into(),
            approach: "ours".into(),
            seed,
            run_key: crate::results::run_key::run_key(settings),
            run_settings: settings.into(),
            ..RunRow::default()
        }
    }

    #[test]
    fn configurations_are_labelled_by_the_settings_that_differ() {
        let runs = [
            run(1, "cover", 1, "num_tasks=2\n"),
            run(2, "cover", 2, "num_tasks=2\n"),
            run(3, "cover", 1, "learn.iterations=1\nnum_tasks=2\n"),
        ];
        let l = labels(&runs, &[]).unwrap();
        let iterations = default_value("cover", "learn.iterations").unwrap();
        assert_eq!(l[&1], format!("learn.iterations={iterations} (default)"));
        assert_eq!((l[&1] == l[&2], l[&3].as_str()), (true, "learn.iterations=1"));
        // One configuration per environment × approach: no labels.
        assert!(labels(&runs[..2], &[]).unwrap().values().all(String::is_empty));
        let other = RunRow { approach: "oracle".into(), ..runs[2].clone() };
        assert!(labels(&[runs[0].clone(), other], &[]).unwrap().values().all(String::is_empty));
        // Grouped by num_tasks, the two configurations share a row that says where they differ.
        let g = labels(&runs, &["num_tasks".into()]).unwrap();
        assert_eq!(g[&1], "num_tasks=2; pools 2 configurations differing in learn.iterations");
        assert_eq!(g[&1], g[&3]);
        assert_eq!(series("ours", &g[&1]), format!("ours [{}]", g[&1]));
        assert_eq!(approach_of(&series("ours", &g[&1])), "ours");
    }

    #[test]
    fn where_keeps_the_runs_whose_key_has_the_value_defaults_included() {
        let runs = vec![run(1, "cover", 1, "num_tasks=2\n"), run(2, "cover", 2, "learn.iterations=1\n")];
        let iterations = default_value("cover", "learn.iterations").unwrap();
        let kept = |w: &str| filter(runs.clone(), &[w.to_string()]).unwrap().iter().map(|r| r.id).collect::<Vec<_>>();
        assert_eq!(kept("learn.iterations=1"), [2]);
        assert_eq!(kept(&format!("learn.iterations={iterations}")), [1]);
        assert_eq!(kept("seed=1"), [1]);
        let e = filter(runs.clone(), &["learn.iteratons=1".into()]).err().unwrap().message;
        assert!(e.contains("did you mean `learn.iterations`"), "{e}");
        assert!(filter(runs, &["seed".into()]).err().unwrap().message.contains("expected KEY=VALUE"));
    }
}
