//! A finished run as the database stores it: read from its run directory, and written as
//! its `runs`, `tasks` and `curve` rows.

use std::path::Path;

use rusqlite::{Connection, params};
use serde_json::Value;

use crate::exit::Exit;

/// One finished run, as the database stores it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub key: String,
    pub env: String,
    pub approach: String,
    pub seed: u64,
    /// The resolved configuration (the run directory's `config.toml`).
    pub config: String,
    pub results: Value,
    /// The learning curve's iterations (`learning_curve.json`, or MAPLE's cycles).
    pub curve: Vec<Value>,
    pub run_dir: String,
    /// The settings that decide the run's results ([`super::run_key::run_settings`]).
    pub run_settings: String,
    /// Their hash ([`super::run_key::run_key`]).
    pub run_key: String,
}

impl RunRecord {
    /// The record of the run in `dir` (its `results.json`, `config.toml` and curve).
    pub fn from_dir(dir: &Path, key: &str) -> Result<RunRecord, Exit> {
        let read = |name: &str| {
            vispred_core::input::read_text(&dir.join(name), vispred_core::input::Cap::JSON).map_err(Exit::from)
        };
        let results: Value = serde_json::from_str(&read("results.json")?)
            .map_err(|e| Exit::input(format!("{}: {e}", dir.join("results.json").display())))?;
        let config = read("config.toml").unwrap_or_default();
        let curve =
            match vispred_core::input::read_text(&dir.join("learning_curve.json"), vispred_core::input::Cap::JSON)
                .map_err(Exit::from)
            {
                Ok(text) => serde_json::from_str::<Vec<Value>>(&text)
                    .map_err(|e| Exit::input(format!("{}: {e}", dir.join("learning_curve.json").display())))?,
                Err(_) => maple_curve(&results),
            };
        let text = |k: &str| results[k].as_str().map(str::to_string).unwrap_or_default();
        let run_settings = super::run_key::run_settings(&config, &text("env"), &results);
        Ok(RunRecord {
            key: key.to_string(),
            run_key: super::run_key::run_key(&run_settings),
            run_settings,
            env: text("env"),
            approach: text("approach"),
            seed: results["seed"].as_u64().unwrap_or(0),
            config,
            results,
            curve,
            run_dir: dir.display().to_string(),
        })
    }
}

/// The mean of `field` over a run's tasks (only the solved ones with `solved_only`); none
/// when there is no such task.
fn task_mean(results: &Value, field: &str, solved_only: bool) -> Option<f64> {
    let xs: Vec<f64> = results["tasks"]
        .as_array()?
        .iter()
        .filter(|t| !solved_only || t["solved"].as_bool() == Some(true))
        .filter_map(|t| t[field].as_f64())
        .collect();
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// A run's mean of `what` (`nodes`, `time_s`) over its solved or all test tasks: the results'
/// `mean_{what}_{solved|all}`, else (results written before those fields) the older
/// `mean_{what}` for solved tasks — whose 0 meant "no task solved" — or the tasks' own values.
/// Runs that do not plan (no budget: MAPLE) have no mean nodes.
fn mean(v: &Value, what: &str, solved: bool) -> Option<f64> {
    if what == "nodes" && v["budget_used_pct"].is_null() {
        return None;
    }
    let name = format!("mean_{what}_{}", if solved { "solved" } else { "all" });
    if v.get(&name).is_some() {
        return v[&name].as_f64();
    }
    match v["tasks"].as_array() {
        Some(_) => task_mean(v, what, solved),
        None if solved && v["solved"].as_u64() != Some(0) => v[format!("mean_{what}")].as_f64(),
        None => None,
    }
}

/// MAPLE's cycles as curve rows: the share of training episodes that reached their goal.
fn maple_curve(results: &Value) -> Vec<Value> {
    let Some(cycles) = results["learning"]["curve"].as_array() else { return Vec::new() };
    cycles
        .iter()
        .map(|c| {
            let episodes = c["episodes"].as_f64().unwrap_or(0.0).max(1.0);
            serde_json::json!({
                "iteration": c["cycle"],
                "solve_rate": c["reached"].as_f64().unwrap_or(0.0) / episodes,
                "interactions": c["interactions"],
                "wall_s": c["wall_s"],
            })
        })
        .collect()
}

/// The `runs` row of `r`; its row id.
pub(super) fn insert_run(conn: &Connection, r: &RunRecord) -> rusqlite::Result<i64> {
    let v = &r.results;
    let l = &v["learning"];
    conn.execute(
        "INSERT INTO runs (key, env, approach, seed, config, num_tasks, solved, success_rate, budget_used_pct, \
         mean_nodes, mean_time_s, wall_s, learn_wall_s, iterations, interactions, vlm_requests, vlm_input_tokens, \
         vlm_output_tokens, run_dir, mean_nodes_generated, vlm_cache_hits, perception_requests, stop_reason, run_key, \
         run_settings, mean_nodes_all, mean_time_s_all, exec_mode, mean_skills, mean_replans, mean_mismatches, \
         questions_per_solved, mean_reasks) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, \
         ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24, ?25, ?26, ?27, ?28, ?29, ?30, ?31, ?32, ?33)",
        params![
            r.key,
            r.env,
            r.approach,
            r.seed as i64,
            r.config,
            v["num_tasks"].as_i64().unwrap_or(0),
            v["solved"].as_i64().unwrap_or(0),
            v["success_rate"].as_f64().unwrap_or(0.0),
            v["budget_used_pct"].as_f64(),
            mean(v, "nodes", true),
            mean(v, "time_s", true),
            v["wall_s"].as_f64(),
            l["wall_s"].as_f64(),
            l["iterations"].as_i64().or_else(|| l["cycles"].as_i64()),
            l["interactions"].as_i64(),
            l["vlm_requests"].as_i64(),
            l["vlm_input_tokens"].as_i64(),
            l["vlm_output_tokens"].as_i64(),
            r.run_dir,
            if v["budget_used_pct"].is_null() { None } else { task_mean(v, "nodes_generated", true) },
            l["vlm_cache_hits"].as_i64(),
            l["perception_requests"].as_i64(),
            l["stop_reason"].as_str(),
            r.run_key,
            r.run_settings,
            mean(v, "nodes", false),
            mean(v, "time_s", false),
            v["exec_mode"].as_str(),
            v["mean_skills_all"].as_f64(),
            v["mean_replans_all"].as_f64(),
            v["mean_mismatches_all"].as_f64(),
            v["questions_per_solved"].as_f64(),
            v["mean_reasks_all"].as_f64(),
        ],
    )?;
    Ok(conn.last_insert_rowid())
}

/// The `tasks` rows of run `id`, from its results' `tasks`.
pub(super) fn insert_tasks(conn: &Connection, id: i64, v: &Value) -> rusqlite::Result<()> {
    for (i, t) in v["tasks"].as_array().map(Vec::as_slice).unwrap_or(&[]).iter().enumerate() {
        conn.execute(
            "INSERT INTO tasks (run_id, task, solved, plans_tried, nodes, nodes_generated, skills_executed, time_s, \
             error, replans, mismatches, questions, reasks) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, \
             ?12, ?13)",
            params![
                id,
                t["index"].as_i64().unwrap_or(i as i64),
                t["solved"].as_bool().unwrap_or(false),
                t["plans_tried"].as_i64(),
                t["nodes"].as_i64(),
                t["nodes_generated"].as_i64(),
                t["skills_executed"].as_i64(),
                t["time_s"].as_f64(),
                t["error"].as_str(),
                t["replans"].as_i64(),
                t["mismatches"].as_i64(),
                t["questions"].as_i64(),
                t["reasks"].as_i64(),
            ],
        )?;
    }
    Ok(())
}

/// The `curve` rows of run `id`, one per iteration.
pub(super) fn insert_curve(conn: &Connection, id: i64, curve: &[Value]) -> rusqlite::Result<()> {
    for c in curve {
        conn.execute(
            "INSERT INTO curve (run_id, iteration, solve_rate, failed_plans, selected, candidates, interactions, \
             wall_s) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            params![
                id,
                c["iteration"].as_i64().unwrap_or(0),
                c["solve_rate"].as_f64(),
                c["failed_plans"].as_i64(),
                c["selected"].as_array().map(|s| s.len() as i64),
                c["candidates"].as_i64(),
                c["interactions"].as_i64(),
                c["wall_s"].as_f64(),
            ],
        )?;
    }
    Ok(())
}
