//! `vispred report --db F [--out DIR]`: the paper's tables from a results database — success
//! per environment × approach as mean ± std over seeds, planning budget used, nodes and time
//! (appendix Table 3), training interactions and learning time — in the terminal, and as
//! Markdown (`report.md`) and CSV (`summary.csv`, and `runs.csv` with one row per run); runs of
//! different configurations are kept apart (`groups`: by run key, `--group-by`, `--where`);
//! the seed distribution (`seeds`: the worst seeds with their stop reasons, a strip of every
//! seed); and the figures (`plots`) as SVG and print-resolution PNG.

mod curves;
mod execution;
mod groups;
mod model_page;
pub(crate) mod plots;
mod seeds;
mod tables;
mod timeline;

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use crate::cli::ReportArgs;
use crate::exit::Exit;
use crate::results::{CurveRow, Db, RunRow};
use plots::{Bars, Curves, Figure, Strip};
use tables::{AVERAGES, markdown, runs_csv, series_order, summarise, summary_csv};
use vispred_sim::ENV_NAMES as ENVS;

/// Mean and population std (0, 0 for none).
pub(crate) fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    (mean, (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// Rank of a name in the paper's order (unknown names last, by name).
fn rank(list: &[&str], name: &str) -> usize {
    list.iter().position(|n| *n == name).unwrap_or(list.len())
}

/// Environments and series of `runs`, in the paper's order.
fn axes(runs: &[RunRow]) -> (Vec<String>, Vec<String>) {
    let mut envs: Vec<String> = runs.iter().map(|r| r.env.clone()).collect();
    let mut approaches: Vec<String> = runs.iter().map(|r| r.approach.clone()).collect();
    envs.sort_by(|a, b| (rank(&ENVS, a), a).cmp(&(rank(&ENVS, b), b)));
    approaches.sort_by(|a, b| series_order(a, b));
    envs.dedup();
    approaches.dedup();
    (envs, approaches)
}

/// Grouped bars of `value` (mean ± std over seeds); series without a value are left out.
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

/// One series' curve of `f`: per iteration (ascending, each once) the mean over the seeds
/// that reached it, ± their std, and how many they were.
fn line(series: &str, rows: &[&CurveRow], f: &dyn Fn(&CurveRow) -> Option<f64>) -> plots::Line {
    let mine: Vec<&CurveRow> = rows.iter().copied().filter(|r| r.approach == series).collect();
    let seeds = mine.iter().map(|r| r.run).collect::<HashSet<_>>().len();
    let mut its: Vec<u64> = mine.iter().map(|r| r.iteration).collect();
    its.sort_unstable();
    its.dedup();
    let points = its
        .iter()
        .filter_map(|&i| {
            let xs: Vec<f64> = mine.iter().filter(|r| r.iteration == i).filter_map(|r| f(r)).collect();
            (!xs.is_empty()).then(|| {
                let (mean, std) = mean_std(&xs);
                plots::CurvePoint { x: i as f64, mean, std, n: xs.len() }
            })
        })
        .collect();
    plots::Line { name: series.to_string(), seeds, points }
}

/// An environment's learning curves: each series' mean over seeds per iteration. MAPLE's
/// cycles are not learning iterations and are left out.
fn curves(env: &str, rows: &[CurveRow]) -> Option<Curves> {
    let rows: Vec<&CurveRow> =
        rows.iter().filter(|r| r.env == env && groups::approach_of(&r.approach) != "maple").collect();
    if rows.is_empty() {
        return None;
    }
    let mut series: Vec<&str> = rows.iter().map(|r| r.approach.as_str()).collect();
    series.sort_by(|a, b| series_order(a, b));
    series.dedup();
    let panel = |label: &str, scale: plots::Scale, f: &dyn Fn(&CurveRow) -> Option<f64>| plots::Panel {
        label: label.to_string(),
        scale,
        lines: series.iter().map(|a| line(a, &rows, f)).filter(|l| !l.points.is_empty()).collect(),
    };
    Some(Curves {
        title: format!("{env}: learning curves (mean ± std over seeds)"),
        panels: vec![
            panel("failed plans", plots::Scale::Count, &|r| r.failed_plans),
            panel("training solve rate (%)", plots::Scale::Percent, &|r| r.solve_rate.map(|x| 100.0 * x)),
            panel("selected predicates", plots::Scale::Count, &|r| r.selected),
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
        md.push_str("![Share of the planning budget used on all test tasks](budget_used.png)\n\n");
    }
    for env in axes(runs).0 {
        if let Some(c) = curves(&env, rows) {
            Figure::Curves(c).save(dir, &format!("learning_{env}"))?;
            let _ = writeln!(
                md,
                "![{env}: learning curves, mean (line) ± std (band) over the seeds that reached each iteration; \
                 where fewer seeds remain the line is dashed and marked with their number](learning_{env}.png)\n"
            );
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

/// The database's runs that `--where` keeps, with their configuration labels; an error when
/// none is left.
fn selected(args: &ReportArgs, db: &Db) -> Result<(Vec<RunRow>, HashMap<i64, String>), Exit> {
    let all = db.runs()?;
    if all.is_empty() {
        return Err(Exit::input(format!("{}: the database holds no runs", args.db.display())));
    }
    let total = all.len();
    let runs = groups::filter(all, &args.filter)?;
    if runs.is_empty() {
        return Err(Exit::input(format!(
            "--where {}: none of the {total} runs matches",
            args.filter.join(" --where ")
        )));
    }
    let labels = groups::labels(&runs, &args.group_by)?;
    Ok((runs, labels))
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
    let (runs, labels) = selected(args, &db)?;
    let label = |r: &RunRow| labels.get(&r.id).cloned().unwrap_or_default();
    // Rows, seeds and figures go by series: an approach, and its configuration if several.
    let series: Vec<RunRow> =
        runs.iter().map(|r| RunRow { approach: groups::series(&r.approach, &label(r)), ..r.clone() }).collect();
    let cells = summarise(&series);
    let table = markdown(&cells);
    print!("{table}");
    let configs = runs.iter().map(|r| &r.run_key).collect::<HashSet<_>>().len();
    if configs > 1 {
        println!(
            "report: {configs} configurations (run keys), kept apart and labelled by the settings that differ; \
             --where KEY=VALUE keeps some, --group-by KEY pools by chosen keys"
        );
    }
    if let Some(dir) = &args.out {
        crate::cmd::files::make_out_dir("--out", dir, &["report.md", "summary.csv", "runs.csv"])?;
        let by_id: HashMap<i64, &str> = series.iter().map(|r| (r.id, r.approach.as_str())).collect();
        let curve_rows: Vec<CurveRow> = db
            .curves()?
            .into_iter()
            .filter_map(|c| Some(CurveRow { approach: by_id.get(&c.run)?.to_string(), ..c }))
            .collect();
        let md = format!("# Results\n\nFrom `{}`: {} runs. {AVERAGES}\n\n{table}", args.db.display(), runs.len())
            + &groups::markdown(&runs)
            + &execution::markdown(&series)
            + &seeds::markdown(&series)
            + &figures(dir, &series, &curve_rows)?
            + &model_pages(dir, &runs);
        let csv = runs_csv(&runs, &label);
        for (name, text) in [("report.md", md), ("summary.csv", summary_csv(&cells)), ("runs.csv", csv)] {
            crate::cmd::files::write_atomic(&dir.join(name), &text)?;
        }
        println!("report: {}", dir.join("report.md").display());
    }
    Ok(0)
}
