//! `vispred report --db F [--out DIR]`: the paper's tables from a results database — success
//! per environment × approach as mean ± std over seeds, planning budget used, nodes and time
//! (appendix Table 3), training interactions and learning time — in the terminal, and as
//! Markdown (`report.md`) and CSV (`summary.csv`, and `runs.csv` with one row per run); the
//! seed distribution (`seeds`: the worst seeds with their stop reasons, a strip of every
//! seed); and the figures (`plots`) as PNG and SVG.

mod model_page;
pub(crate) mod plots;
mod seeds;
mod timeline;

use std::fmt::Write as _;

use crate::cli::ReportArgs;
use crate::config::APPROACHES;
use crate::exit::Exit;
use crate::results::{CurveRow, Db, RunRow};
use plots::{Bars, Curves, Figure, Strip};
use vispred_sim::ENV_NAMES as ENVS;

/// One environment × approach cell: its runs' values.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub env: String,
    pub approach: String,
    pub seeds: usize,
    /// Mean and population std of the success rate, in %.
    pub success: (f64, f64),
    pub budget_used: Option<f64>,
    pub nodes: Option<f64>,
    pub generated: Option<f64>,
    pub time_s: Option<f64>,
    pub interactions: Option<f64>,
    pub learn_wall_s: Option<f64>,
}

/// Mean and population std (0, 0 for none).
pub(crate) fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    (mean, (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

fn mean_of(xs: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = xs.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Rank of a name in the paper's order (unknown names last, by name).
fn rank(list: &[&str], name: &str) -> usize {
    list.iter().position(|n| *n == name).unwrap_or(list.len())
}

/// The cells of `runs`, environments and approaches in the paper's order.
pub fn summarise(runs: &[RunRow]) -> Vec<Summary> {
    let mut keys: Vec<(String, String)> = runs.iter().map(|r| (r.env.clone(), r.approach.clone())).collect();
    keys.sort_by(|a, b| {
        (rank(&ENVS, &a.0), &a.0, rank(&APPROACHES, &a.1), &a.1).cmp(&(
            rank(&ENVS, &b.0),
            &b.0,
            rank(&APPROACHES, &b.1),
            &b.1,
        ))
    });
    keys.dedup();
    keys.into_iter()
        .map(|(env, approach)| {
            let rs: Vec<&RunRow> = runs.iter().filter(|r| r.env == env && r.approach == approach).collect();
            let success: Vec<f64> = rs.iter().map(|r| 100.0 * r.success_rate).collect();
            Summary {
                seeds: rs.len(),
                success: mean_std(&success),
                budget_used: mean_of(rs.iter().map(|r| r.budget_used_pct)),
                nodes: mean_of(rs.iter().map(|r| r.mean_nodes)),
                generated: mean_of(rs.iter().map(|r| r.mean_nodes_generated)),
                time_s: mean_of(rs.iter().map(|r| r.mean_time_s)),
                interactions: mean_of(rs.iter().map(|r| r.interactions.map(|x| x as f64))),
                learn_wall_s: mean_of(rs.iter().map(|r| r.learn_wall_s)),
                env,
                approach,
            }
        })
        .collect()
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("—".into(), |v| format!("{v:.digits$}"))
}

/// The Markdown table of `cells`.
pub fn markdown(cells: &[Summary]) -> String {
    let mut out = String::from(
        "| environment | approach | seeds | success % | budget used % | nodes expanded | nodes generated | time s | interactions | learning s |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for c in cells {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.1} ± {:.1} | {} | {} | {} | {} | {} | {} |",
            c.env,
            c.approach,
            c.seeds,
            c.success.0,
            c.success.1,
            opt(c.budget_used, 1),
            opt(c.nodes, 1),
            opt(c.generated, 1),
            opt(c.time_s, 3),
            opt(c.interactions, 0),
            opt(c.learn_wall_s, 1)
        );
    }
    out
}

/// An optional number as a CSV field (empty when absent).
fn field(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

fn summary_csv(cells: &[Summary]) -> String {
    let header = [
        "env",
        "approach",
        "seeds",
        "success_mean",
        "success_std",
        "budget_used_pct",
        "nodes_expanded",
        "nodes_generated",
        "time_s",
        "interactions",
        "learn_wall_s",
    ];
    crate::cmd::files::csv_text(
        &header,
        cells.iter().map(|c| {
            vec![
                c.env.clone(),
                c.approach.clone(),
                c.seeds.to_string(),
                c.success.0.to_string(),
                c.success.1.to_string(),
                field(c.budget_used),
                field(c.nodes),
                field(c.generated),
                field(c.time_s),
                field(c.interactions),
                field(c.learn_wall_s),
            ]
        }),
    )
}

fn runs_csv(runs: &[RunRow]) -> String {
    let header = [
        "run",
        "env",
        "approach",
        "seed",
        "num_tasks",
        "success_rate",
        "budget_used_pct",
        "mean_nodes",
        "mean_nodes_generated",
        "mean_time_s",
        "interactions",
        "iterations",
        "learn_wall_s",
        "stop_reason",
    ];
    let int = |x: Option<u64>| x.map_or(String::new(), |v| v.to_string());
    crate::cmd::files::csv_text(
        &header,
        runs.iter().map(|r| {
            vec![
                r.id.to_string(),
                r.env.clone(),
                r.approach.clone(),
                r.seed.to_string(),
                r.num_tasks.to_string(),
                r.success_rate.to_string(),
                field(r.budget_used_pct),
                field(r.mean_nodes),
                field(r.mean_nodes_generated),
                field(r.mean_time_s),
                int(r.interactions),
                int(r.iterations),
                field(r.learn_wall_s),
                r.stop_reason.clone().unwrap_or_default(),
            ]
        }),
    )
}

/// Environments and approaches of `runs`, in the paper's order.
fn axes(runs: &[RunRow]) -> (Vec<String>, Vec<String>) {
    let mut envs: Vec<String> = runs.iter().map(|r| r.env.clone()).collect();
    let mut approaches: Vec<String> = runs.iter().map(|r| r.approach.clone()).collect();
    envs.sort_by(|a, b| (rank(&ENVS, a), a).cmp(&(rank(&ENVS, b), b)));
    approaches.sort_by(|a, b| (rank(&APPROACHES, a), a).cmp(&(rank(&APPROACHES, b), b)));
    envs.dedup();
    approaches.dedup();
    (envs, approaches)
}

/// Grouped bars of `value` (mean ± std over seeds); approaches without a value are left out.
fn bars(runs: &[RunRow], title: &str, y_desc: &str, value: impl Fn(&RunRow) -> Option<f64>) -> Bars {
    let (envs, all) = axes(runs);
    let approaches: Vec<String> =
        all.into_iter().filter(|a| runs.iter().any(|r| &r.approach == a && value(r).is_some())).collect();
    let values = envs
        .iter()
        .map(|e| {
            approaches
                .iter()
                .map(|a| {
                    let xs: Vec<f64> =
                        runs.iter().filter(|r| &r.env == e && &r.approach == a).filter_map(&value).collect();
                    (!xs.is_empty()).then(|| mean_std(&xs))
                })
                .collect()
        })
        .collect();
    Bars { title: title.into(), y_desc: y_desc.into(), y_max: 100.0, envs, approaches, values }
}

/// An environment's learning curves: each approach's mean over seeds per iteration. MAPLE's
/// cycles are not learning iterations and are left out.
fn curves(env: &str, rows: &[CurveRow]) -> Option<Curves> {
    let rows: Vec<&CurveRow> = rows.iter().filter(|r| r.env == env && r.approach != "maple").collect();
    if rows.is_empty() {
        return None;
    }
    let mut approaches: Vec<&str> = rows.iter().map(|r| r.approach.as_str()).collect();
    approaches.sort_by_key(|a| (rank(&APPROACHES, a), *a));
    approaches.dedup();
    let line = |a: &str, f: &dyn Fn(&CurveRow) -> Option<f64>| {
        let mut its: Vec<u64> = rows.iter().filter(|r| r.approach == a).map(|r| r.iteration).collect();
        its.dedup();
        let pts: Vec<(f64, f64)> = its
            .iter()
            .filter_map(|&i| {
                let xs: Vec<f64> =
                    rows.iter().filter(|r| r.approach == a && r.iteration == i).filter_map(|r| f(r)).collect();
                (!xs.is_empty()).then(|| (i as f64, mean_std(&xs).0))
            })
            .collect();
        (a.to_string(), pts)
    };
    let panel = |label: &str, f: &dyn Fn(&CurveRow) -> Option<f64>| {
        (label.to_string(), approaches.iter().map(|a| line(a, f)).filter(|l| !l.1.is_empty()).collect::<Vec<_>>())
    };
    Some(Curves {
        title: format!("{env}: learning curves (mean over seeds)"),
        panels: vec![
            panel("failed plans", &|r| r.failed_plans),
            panel("training solve rate (%)", &|r| r.solve_rate.map(|x| 100.0 * x)),
            panel("selected predicates", &|r| r.selected),
        ],
    })
}

/// Writes the figures into `dir`; returns their Markdown.
fn figures(dir: &std::path::Path, runs: &[RunRow], rows: &[CurveRow]) -> Result<String, Exit> {
    let mut md = String::from("\n## Figures\n\n");
    let success = bars(runs, "Test success rate", "success rate (%)", |r| Some(100.0 * r.success_rate));
    Figure::Bars(success.clone()).save(dir, "success")?;
    md.push_str("![Test success rate per environment and approach, mean ± std over seeds](success.png)\n\n");
    let points = seeds::strip_points(runs, &success.envs, &success.approaches);
    let strip = Bars { title: "Test success rate per seed".into(), ..success };
    Figure::Strip(Strip { bars: strip, points }).save(dir, "success_seeds")?;
    md.push_str("![Test success rate of every seed (dots) over the mean (faded bars) ± std](success_seeds.png)\n\n");
    let budget = bars(runs, "Planning budget used", "budget used (%)", |r| r.budget_used_pct);
    if !budget.approaches.is_empty() {
        Figure::Bars(budget).save(dir, "budget_used")?;
        md.push_str("![Share of the planning budget used on test tasks](budget_used.png)\n\n");
    }
    for env in axes(runs).0 {
        if let Some(c) = curves(&env, rows) {
            Figure::Curves(c).save(dir, &format!("learning_{env}"))?;
            let _ = writeln!(md, "![{env}: learning curves](learning_{env}.png)\n");
        }
    }
    Ok(md)
}

/// An HTML page per learned model (runs that plan with predicates and kept their model);
/// returns their Markdown list. A page that cannot be made is reported and skipped.
fn model_pages(dir: &std::path::Path, runs: &[RunRow]) -> String {
    let mut md = String::new();
    let pages = dir.join("models");
    for r in runs {
        let run_dir = std::path::Path::new(&r.run_dir);
        if r.approach == "maple"
            || !run_dir.join("model/model.json").is_file()
            || !run_dir.join("checkpoint.json").is_file()
        {
            continue;
        }
        let name = run_dir.file_name().map_or_else(|| format!("run{}", r.id), |n| n.to_string_lossy().into_owned());
        match model_page::write(run_dir, &pages, &name) {
            Ok(_) => {
                let _ = writeln!(md, "- [{} {} seed {}](models/{name}.html)", r.env, r.approach, r.seed);
            }
            Err(e) => eprintln!("report: no model page for {}: {}", run_dir.display(), e.message),
        }
    }
    if md.is_empty() { md } else { format!("\n## Learned models\n\n{md}") }
}

pub fn run(args: &ReportArgs) -> Result<u8, Exit> {
    if !args.merge.is_empty() {
        let mut db = Db::open(&args.db)?;
        for src in &args.merge {
            let n = db.merge(src).map_err(|e| Exit::input(format!("--merge {}", e.message)))?;
            println!("report: merged {n} new run(s) from {}", src.display());
        }
    }
    let db = Db::open_existing(&args.db)?;
    let runs = db.runs()?;
    if runs.is_empty() {
        return Err(Exit::input(format!("{}: the database holds no runs", args.db.display())));
    }
    let cells = summarise(&runs);
    let table = markdown(&cells);
    print!("{table}");
    if let Some(dir) = &args.out {
        crate::cmd::files::make_out_dir("--out", dir, &["report.md", "summary.csv", "runs.csv"])?;
        let md = format!(
            "# Results\n\nFrom `{}`: {} runs. Success is mean ± population std over seeds; budget used, nodes \
             (expanded by the plan stream) and time are means over the runs' test tasks; interactions are skills \
             executed in training.\n\n{table}",
            args.db.display(),
            runs.len()
        ) + &seeds::markdown(&runs)
            + &figures(dir, &runs, &db.curves()?)?
            + &model_pages(dir, &runs);
        for (name, text) in [("report.md", md), ("summary.csv", summary_csv(&cells)), ("runs.csv", runs_csv(&runs))] {
            crate::cmd::files::write_atomic(&dir.join(name), &text)?;
        }
        println!("report: {}", dir.join("report.md").display());
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(env: &str, approach: &str, seed: u64, rate: f64) -> RunRow {
        RunRow {
            id: seed as i64,
            env: env.into(),
            approach: approach.into(),
            seed,
            num_tasks: 10,
            success_rate: rate,
            budget_used_pct: Some(50.0),
            mean_nodes: None,
            mean_nodes_generated: None,
            mean_time_s: Some(0.5),
            learn_wall_s: None,
            interactions: Some(100 * seed),
            iterations: Some(1),
            stop_reason: None,
            ..RunRow::default()
        }
    }

    #[test]
    fn cells_follow_the_papers_order_with_mean_and_population_std() {
        let runs = [
            row("blocks", "ours", 1, 1.0),
            row("cover", "oracle", 1, 1.0),
            row("cover", "ours", 1, 0.5),
            row("cover", "ours", 2, 1.0),
        ];
        let cells = summarise(&runs);
        let order: Vec<(&str, &str)> = cells.iter().map(|c| (c.env.as_str(), c.approach.as_str())).collect();
        assert_eq!(order, [("cover", "ours"), ("cover", "oracle"), ("blocks", "ours")]);
        assert_eq!(cells[0].success, (75.0, 25.0));
        assert_eq!(cells[0].interactions, Some(150.0));
        assert_eq!(cells[0].nodes, None);
        let md = markdown(&cells);
        assert!(md.contains("| cover | ours | 2 | 75.0 ± 25.0 | 50.0 | — | — | 0.500 | 150 | — |"), "{md}");
        let text = crate::cmd::files::csv_text(&["a", "b"], [vec!["x,y".to_string(), "say \"hi\"\r".to_string()]]);
        assert_eq!(text, "a,b\n\"x,y\",\"say \"\"hi\"\"\r\"\n");
    }
}
