//! The results database's schema: version 1's tables and the migration to each later
//! version, applied in order to an older file when it is opened.

/// The schema this code writes; older files are migrated on open.
pub(super) const SCHEMA_VERSION: i64 = 3;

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
    vlm_output_tokens, run_dir, mean_nodes_generated, vlm_cache_hits, perception_requests, stop_reason";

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

/// The SQL that brings a database at schema `version` to [`SCHEMA_VERSION`], in order
/// (version 0 is a new file); none when the file is newer than this code.
pub(super) fn upgrade(version: i64) -> Option<&'static [&'static str]> {
    static STEPS: [&str; 3] = [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3];
    usize::try_from(version).ok().and_then(|v| STEPS.get(v..))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_version_runs_the_steps_after_it() {
        assert_eq!(upgrade(0).unwrap(), [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3]);
        assert_eq!(upgrade(2).unwrap(), [MIGRATE_V3]);
        assert!(upgrade(SCHEMA_VERSION).unwrap().is_empty());
        assert_eq!((upgrade(SCHEMA_VERSION + 1), upgrade(-1)), (None, None));
    }
}
