//! The results database's schema: version 1's tables and the migration to each later
//! version, applied in order to an older file when it is opened; version 4's run keys are
//! computed in code (`backfill_run_keys`), since SQL cannot resolve a configuration.

use rusqlite::{Connection, params};

/// The schema this code writes; older files are migrated on open.
pub(super) const SCHEMA_VERSION: i64 = 5;

pub(super) const SCHEMA_V1: &str = "
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    key TEXT NOT NULL UNIQUE,
    env TEXT NOT NULL,
    approach TEXT NOT NULL,
    seed INTEGER NOT NULL,
    config TEXT NOT NULL,
    num_tasks INTEGER NOT NULL,
    solved INTEGER NOT NULL,
    success_rate REAL NOT NULL,
    budget_used_pct REAL,
    mean_nodes REAL,
    mean_time_s REAL,
    wall_s REAL,
    learn_wall_s REAL,
    iterations INTEGER,
    interactions INTEGER,
    vlm_requests INTEGER,
    vlm_input_tokens INTEGER,
    vlm_output_tokens INTEGER,
    run_dir TEXT NOT NULL
);
CREATE TABLE tasks (
    run_id INTEGER NOT NULL REFERENCES runs(id),
    task INTEGER NOT NULL,
    solved INTEGER NOT NULL,
    plans_tried INTEGER,
    nodes INTEGER,
    nodes_generated INTEGER,
    skills_executed INTEGER,
    time_s REAL,
    error TEXT,
    PRIMARY KEY (run_id, task)
);
CREATE TABLE curve (
    run_id INTEGER NOT NULL REFERENCES runs(id),
    iteration INTEGER NOT NULL,
    solve_rate REAL,
    failed_plans INTEGER,
    selected INTEGER,
    candidates INTEGER,
    interactions INTEGER,
    wall_s REAL,
    PRIMARY KEY (run_id, iteration)
);
";

/// The columns of `runs` but its id (what a merge copies).
pub(super) const RUN_COLUMNS: &str = "key, env, approach, seed, config, num_tasks, solved, success_rate, budget_used_pct, \
    mean_nodes, mean_time_s, wall_s, learn_wall_s, iterations, interactions, vlm_requests, vlm_input_tokens, \
    vlm_output_tokens, run_dir, mean_nodes_generated, vlm_cache_hits, perception_requests, stop_reason, run_key, \
    run_settings, mean_nodes_all, mean_time_s_all, exec_mode, mean_skills, mean_replans, mean_mismatches, \
    questions_per_solved, mean_reasks";

/// The columns of `tasks` (what a merge copies, after the run id).
pub(super) const TASK_COLUMNS: &str = "task, solved, plans_tried, nodes, nodes_generated, skills_executed, time_s, \
    error, replans, mismatches, questions, reasks";

/// Version 2: runs gain the mean nodes generated (solved tasks, as `mean_nodes`), the VLM
/// cache hits and the perception requests of training; version-1 runs get the nodes
/// generated back from their task rows.
pub(super) const MIGRATE_V2: &str = "
ALTER TABLE runs ADD COLUMN mean_nodes_generated REAL;
ALTER TABLE runs ADD COLUMN vlm_cache_hits INTEGER;
ALTER TABLE runs ADD COLUMN perception_requests INTEGER;
UPDATE runs SET mean_nodes_generated =
    (SELECT AVG(t.nodes_generated) FROM tasks t WHERE t.run_id = runs.id AND t.solved);
";

/// Version 3: runs gain why the learning loop stopped (`results.json`'s
/// `learning.stop_reason`, the trace's name of it). Older runs did not record it and keep
/// NULL, as do runs without a learning loop (oracle, MAPLE).
pub(super) const MIGRATE_V3: &str = "
ALTER TABLE runs ADD COLUMN stop_reason TEXT;
";

/// Version 4: runs gain their configuration (`run_settings`, the lines of `run_key.rs`, and
/// `run_key`, their hash: what the report groups by, and with env, approach and seed what
/// makes a run the same run), and the mean nodes and time over all their test tasks beside
/// the means over the solved ones (`mean_nodes`, `mean_time_s`). Runs that do not plan
/// (MAPLE: no budget) get no mean nodes. The keys of older runs and the unique index over
/// the run's identity follow in code ([`backfill_run_keys`]).
pub(super) const MIGRATE_V4: &str = "
ALTER TABLE runs ADD COLUMN run_key TEXT;
ALTER TABLE runs ADD COLUMN run_settings TEXT;
ALTER TABLE runs ADD COLUMN mean_nodes_all REAL;
ALTER TABLE runs ADD COLUMN mean_time_s_all REAL;
UPDATE runs SET
    mean_nodes_all = CASE WHEN budget_used_pct IS NULL THEN NULL
        ELSE (SELECT AVG(t.nodes) FROM tasks t WHERE t.run_id = runs.id) END,
    mean_time_s_all = (SELECT AVG(t.time_s) FROM tasks t WHERE t.run_id = runs.id);
";

/// Version 5: how test tasks were executed (`exec_mode`: `reset` or `closed-loop`; older
/// runs were all `reset`) and what execution cost: per task the replans, the mismatches the
/// closed-loop monitor found, the perception questions answered and re-asked; per run their
/// means over all tasks (skills too) and the questions per solved task. Older runs keep NULL
/// for what they did not record, but replans and mismatches, which the reset protocol never
/// has.
pub(super) const MIGRATE_V5: &str = "
ALTER TABLE runs ADD COLUMN exec_mode TEXT;
ALTER TABLE runs ADD COLUMN mean_skills REAL;
ALTER TABLE runs ADD COLUMN mean_replans REAL;
ALTER TABLE runs ADD COLUMN mean_mismatches REAL;
ALTER TABLE runs ADD COLUMN questions_per_solved REAL;
ALTER TABLE runs ADD COLUMN mean_reasks REAL;
ALTER TABLE tasks ADD COLUMN replans INTEGER;
ALTER TABLE tasks ADD COLUMN mismatches INTEGER;
ALTER TABLE tasks ADD COLUMN questions INTEGER;
ALTER TABLE tasks ADD COLUMN reasks INTEGER;
UPDATE runs SET exec_mode = 'reset', mean_replans = 0, mean_mismatches = 0,
    mean_skills = (SELECT AVG(t.skills_executed) FROM tasks t WHERE t.run_id = runs.id);
UPDATE tasks SET replans = 0, mismatches = 0;
";

/// The unique index that makes a run stored twice one row.
pub(super) const IDENTITY_INDEX: &str =
    "CREATE UNIQUE INDEX IF NOT EXISTS runs_identity ON runs (run_key, env, approach, seed);";

/// Gives every run without a run key its key, from its run directory's `results.json` and
/// `config.toml` when they are still there, else from the configuration and task count the
/// database holds; then keeps the last stored of each run stored twice (the highest id) and
/// adds the unique index over (run key, env, approach, seed).
pub(super) fn backfill_run_keys(conn: &Connection) -> rusqlite::Result<()> {
    let old: Vec<(i64, String, String, String, i64)> = conn
        .prepare("SELECT id, env, config, run_dir, num_tasks FROM runs WHERE run_key IS NULL")?
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)))?
        .collect::<rusqlite::Result<_>>()?;
    for (id, env, config, run_dir, num_tasks) in old {
        let dir = std::path::Path::new(&run_dir);
        let read = |name: &str| vispred_core::input::read_text(&dir.join(name), vispred_core::input::Cap::JSON).ok();
        let results = read("results.json")
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .unwrap_or_else(|| serde_json::json!({ "num_tasks": num_tasks }));
        let config = read("config.toml").unwrap_or(config);
        let settings = super::run_key::run_settings(&config, &env, &results);
        conn.execute(
            "UPDATE runs SET run_key = ?1, run_settings = ?2 WHERE id = ?3",
            params![super::run_key::run_key(&settings), settings, id],
        )?;
    }
    let dropped = "(SELECT id FROM runs r WHERE EXISTS (SELECT 1 FROM runs n WHERE n.run_key = r.run_key \
        AND n.env = r.env AND n.approach = r.approach AND n.seed = r.seed AND n.id > r.id))";
    conn.execute_batch(&format!(
        "DELETE FROM tasks WHERE run_id IN {dropped}; DELETE FROM curve WHERE run_id IN {dropped}; \
         DELETE FROM runs WHERE id IN {dropped}; {IDENTITY_INDEX}"
    ))
}

/// The SQL that brings a database at schema `version` to [`SCHEMA_VERSION`], in order
/// (version 0 is a new file); none when the file is newer than this code.
pub(super) fn upgrade(version: i64) -> Option<&'static [&'static str]> {
    static STEPS: [&str; 5] = [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3, MIGRATE_V4, MIGRATE_V5];
    usize::try_from(version).ok().and_then(|v| STEPS.get(v..))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_version_runs_the_steps_after_it() {
        assert_eq!(upgrade(0).unwrap(), [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3, MIGRATE_V4, MIGRATE_V5]);
        assert_eq!(upgrade(2).unwrap(), [MIGRATE_V3, MIGRATE_V4, MIGRATE_V5]);
        assert!(upgrade(SCHEMA_VERSION).unwrap().is_empty());
        assert_eq!((upgrade(SCHEMA_VERSION + 1), upgrade(-1)), (None, None));
    }
}
