//! `vispred report --db F [--out DIR]`: the paper's tables from a results database — success
//! per environment × approach as mean ± std over seeds, planning budget used, nodes and time
//! (appendix Table 3), training interactions and learning time — in the terminal, and as
//! Markdown (`report.md`) and CSV (`summary.csv`, and `runs.csv` with one row per run).

use std::fmt::Write as _;

use crate::Exit;
use crate::cli::ReportArgs;
use crate::config::{APPROACHES, ENVS};
use crate::results::{Db, RunRow};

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
    pub time_s: Option<f64>,
    pub interactions: Option<f64>,
    pub learn_wall_s: Option<f64>,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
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
        "| environment | approach | seeds | success % | budget used % | nodes | time s | interactions | learning s |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for c in cells {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.1} ± {:.1} | {} | {} | {} | {} | {} |",
            c.env,
            c.approach,
            c.seeds,
            c.success.0,
            c.success.1,
            opt(c.budget_used, 1),
            opt(c.nodes, 1),
            opt(c.time_s, 3),
            opt(c.interactions, 0),
            opt(c.learn_wall_s, 1)
        );
    }
    out
}

/// A CSV field: quoted when it holds a comma, quote or newline.
fn csv(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn summary_csv(cells: &[Summary]) -> String {
    let mut out = String::from(
        "env,approach,seeds,success_mean,success_std,budget_used_pct,nodes,time_s,interactions,learn_wall_s\n",
    );
    let o = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    for c in cells {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            csv(&c.env),
            csv(&c.approach),
            c.seeds,
            c.success.0,
            c.success.1,
            o(c.budget_used),
            o(c.nodes),
            o(c.time_s),
            o(c.interactions),
            o(c.learn_wall_s)
        );
    }
    out
}

fn runs_csv(runs: &[RunRow]) -> String {
    let mut out = String::from(
        "run,env,approach,seed,num_tasks,success_rate,budget_used_pct,mean_nodes,mean_time_s,interactions,iterations,learn_wall_s\n",
    );
    let o = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    for r in runs {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.id,
            csv(&r.env),
            csv(&r.approach),
            r.seed,
            r.num_tasks,
            r.success_rate,
            o(r.budget_used_pct),
            o(r.mean_nodes),
            o(r.mean_time_s),
            r.interactions.map_or(String::new(), |x| x.to_string()),
            r.iterations.map_or(String::new(), |x| x.to_string()),
            o(r.learn_wall_s)
        );
    }
    out
}

pub fn run(args: &ReportArgs) -> Result<u8, Exit> {
    if !args.db.is_file() {
        return Err(Exit::input(format!("{}: no such results database", args.db.display())));
    }
    let db = Db::open(&args.db)?;
    let runs = db.runs()?;
    if runs.is_empty() {
        return Err(Exit::input(format!("{}: the database holds no runs", args.db.display())));
    }
    let cells = summarise(&runs);
    let table = markdown(&cells);
    print!("{table}");
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| Exit::input(format!("cannot create {}: {e}", dir.display())))?;
        let md = format!(
            "# Results\n\nFrom `{}`: {} runs. Success is mean ± population std over seeds; budget used, nodes \
             (expanded by the plan stream) and time are means over the runs' test tasks; interactions are skills \
             executed in training.\n\n{table}",
            args.db.display(),
            runs.len()
        );
        for (name, text) in [("report.md", md), ("summary.csv", summary_csv(&cells)), ("runs.csv", runs_csv(&runs))] {
            super::eval::write_atomic(&dir.join(name), &text)?;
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
            mean_time_s: Some(0.5),
            learn_wall_s: None,
            interactions: Some(100 * seed),
            iterations: Some(1),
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
        assert!(md.contains("| cover | ours | 2 | 75.0 ± 25.0 | 50.0 | — | 0.500 | 150 | — |"), "{md}");
        assert_eq!(csv("a,b"), "\"a,b\"");
    }
}
