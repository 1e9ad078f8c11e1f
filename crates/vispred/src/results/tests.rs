//! The database's migrations, round trips and merges.

use super::schema::{MIGRATE_V2, MIGRATE_V3, SCHEMA_V1};
use super::*;

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vispred-db-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn record(key: &str) -> RunRecord {
    RunRecord {
        key: key.into(),
        env: "cover".into(),
        approach: "ours".into(),
        seed: 1,
        config: "plan.budget = 8\n".into(),
        results: serde_json::json!({
            "num_tasks": 2, "solved": 1, "success_rate": 0.5, "budget_used_pct": 60.0,
            "mean_nodes": 3.0, "mean_time_s": 0.1, "wall_s": 2.0,
            "learning": {"iterations": 1, "interactions": 40, "wall_s": 1.0, "vlm_requests": 0, "stop_reason": "no_failed_plans"},
            "tasks": [{"index": 0, "solved": true, "plans_tried": 1, "nodes_generated": 5}, {"index": 1, "solved": false}],
        }),
        curve: vec![serde_json::json!({"iteration": 0, "solve_rate": 0.4, "selected": ["A", "B"]})],
        run_dir: "runs/x".into(),
        run_settings: "plan.budget=8\n".into(),
        run_key: "rk".into(),
    }
}

#[test]
fn a_version_1_database_is_migrated_in_place() {
    let path = scratch("v1").join("v1.sqlite");
    {
        let c = Connection::open(&path).unwrap();
        c.execute_batch(SCHEMA_V1).unwrap();
        c.pragma_update(None, "user_version", 1).unwrap();
        c.execute_batch(
            "INSERT INTO runs (id, key, env, approach, seed, config, num_tasks, solved, success_rate, run_dir) \
             VALUES (1, 'k', 'cover', 'ours', 1, '', 2, 1, 0.5, 'runs/x');
             INSERT INTO tasks (run_id, task, solved, nodes, nodes_generated) VALUES (1, 0, 1, 3, 7), (1, 1, 0, 9, 40);",
        )
        .unwrap();
    }
    let db = Db::open(&path).unwrap();
    let v: i64 = db.conn.pragma_query_value(None, "user_version", |r| r.get(0)).unwrap();
    assert_eq!(v, SCHEMA_VERSION);
    let rows = db.runs().unwrap();
    assert_eq!((rows.len(), rows[0].mean_nodes_generated), (1, Some(7.0)), "backfilled from the solved task");
    assert_eq!(rows[0].stop_reason, None);
}

#[test]
fn a_version_2_database_gains_the_stop_reason_with_null_for_its_old_runs() {
    let dir = scratch("v2");
    let path = dir.join("v2.sqlite");
    {
        let c = Connection::open(&path).unwrap();
        c.execute_batch(SCHEMA_V1).unwrap();
        c.execute_batch(MIGRATE_V2).unwrap();
        c.pragma_update(None, "user_version", 2).unwrap();
        c.execute_batch(
            "INSERT INTO runs (id, key, env, approach, seed, config, num_tasks, solved, success_rate, run_dir, \
             mean_nodes_generated) VALUES (1, 'old', 'cover', 'ours', 1, '', 2, 1, 0.5, 'runs/x', 4.0);",
        )
        .unwrap();
    }
    let mut db = Db::open(&path).unwrap();
    let v: i64 = db.conn.pragma_query_value(None, "user_version", |r| r.get(0)).unwrap();
    assert_eq!(v, SCHEMA_VERSION);
    assert_eq!(db.insert(&record("new")).unwrap(), Stored::New);
    // A run whose results name no stop reason (MAPLE has no learning loop) stores NULL.
    let mut maple = record("maple");
    (maple.approach, maple.results["learning"]) = ("maple".into(), serde_json::json!({"cycles": 2}));
    maple.results["budget_used_pct"] = serde_json::Value::Null;
    assert_eq!(db.insert(&maple).unwrap(), Stored::New);
    let rows = db.runs().unwrap();
    let reasons: Vec<(&str, Option<&str>)> =
        rows.iter().map(|r| (r.approach.as_str(), r.stop_reason.as_deref())).collect();
    assert_eq!(reasons, [("maple", None), ("ours", None), ("ours", Some("no_failed_plans"))]);
    assert_eq!(rows[1].mean_nodes_generated, Some(4.0), "the old row keeps its values");
    // A version-2 source is migrated as it is merged, and its runs arrive with NULL.
    let src = dir.join("src.sqlite");
    {
        let c = Connection::open(&src).unwrap();
        c.execute_batch(SCHEMA_V1).unwrap();
        c.execute_batch(MIGRATE_V2).unwrap();
        c.pragma_update(None, "user_version", 2).unwrap();
        c.execute_batch(
            "INSERT INTO runs (id, key, env, approach, seed, config, num_tasks, solved, success_rate, run_dir) \
             VALUES (1, 'other', 'cover', 'ours', 2, '', 2, 2, 1.0, 'runs/y');",
        )
        .unwrap();
    }
    assert_eq!(db.merge(&src).unwrap(), 1);
    let merged = db.runs().unwrap().into_iter().find(|r| r.seed == 2).unwrap();
    assert_eq!((merged.run_dir.as_str(), merged.stop_reason), ("runs/y", None));
}

#[test]
fn a_run_is_stored_once_with_its_tasks_and_curve() {
    let dir = scratch("round-trip");
    let path = dir.join("r.sqlite");
    let mut db = Db::open(&path).unwrap();
    assert_eq!(db.insert(&record("k1")).unwrap(), Stored::New);
    assert_eq!(db.insert(&record("k1")).unwrap(), Stored::Kept, "a key already stored is left alone");
    assert!(db.has("k1").unwrap() && !db.has("k2").unwrap());
    assert_eq!((db.count("runs").unwrap(), db.count("tasks").unwrap(), db.count("curve").unwrap()), (1, 2, 1));
    let rows = db.runs().unwrap();
    assert_eq!(rows[0].interactions, Some(40));
    assert_eq!(rows[0].budget_used_pct, Some(60.0));
    assert_eq!(rows[0].mean_nodes_generated, Some(5.0));
    assert_eq!(rows[0].stop_reason.as_deref(), Some("no_failed_plans"));
    let curve = db.curves().unwrap();
    assert_eq!((curve.len(), curve[0].selected, curve[0].solve_rate), (1, Some(2.0), Some(0.4)));
    // Reopening finds the schema in place.
    drop(db);
    let db = Db::open(&path).unwrap();
    assert_eq!(db.count("runs").unwrap(), 1);
    // Merging copies only the runs a database lacks.
    let other = dir.join("o.sqlite");
    let mut o = Db::open(&other).unwrap();
    o.insert(&record("k1")).unwrap();
    let mut other_seed = record("k2");
    other_seed.seed = 2;
    o.insert(&other_seed).unwrap();
    let mut db = db;
    assert_eq!(db.merge(&other).unwrap(), 1);
    assert_eq!(db.merge(&other).unwrap(), 0);
    assert_eq!((db.count("runs").unwrap(), db.count("tasks").unwrap(), db.count("curve").unwrap()), (2, 4, 2));
    assert!(db.runs().unwrap().iter().all(|r| r.stop_reason.as_deref() == Some("no_failed_plans")), "merged with it");
    // A newer schema is refused, not overwritten.
    db.conn.pragma_update(None, "user_version", 9).unwrap();
    drop(db);
    assert!(Db::open(&path).err().unwrap().message.contains("schema version 9 is newer"));
}

#[test]
fn a_run_stored_twice_is_one_row_the_last_stored() {
    let dir = scratch("twice");
    let mut db = Db::open(&dir.join("t.sqlite")).unwrap();
    assert_eq!(db.insert(&record("cell-a")).unwrap(), Stored::New);
    // The same run (run key, env, approach, seed) from another sweep cell: it replaces the first.
    let mut again = record("cell-b");
    (again.run_dir, again.results["success_rate"]) = ("elsewhere/x".into(), 1.0.into());
    assert_eq!(db.insert(&again).unwrap(), Stored::Replaced);
    assert_eq!((db.count("runs").unwrap(), db.count("tasks").unwrap(), db.count("curve").unwrap()), (1, 2, 1));
    let rows = db.runs().unwrap();
    assert_eq!((rows[0].run_dir.as_str(), rows[0].success_rate), ("elsewhere/x", 1.0), "the last stored wins");
    // Another configuration of the same seed is another run.
    let mut other = record("cell-c");
    other.run_key = "rk2".into();
    assert_eq!(db.insert(&other).unwrap(), Stored::New);
    assert_eq!(db.count("runs").unwrap(), 2);
    // Merging a source that holds the same run again replaces it too.
    let src_path = dir.join("src.sqlite");
    let mut src = Db::open(&src_path).unwrap();
    let mut merged = record("cell-d");
    merged.run_dir = "merged/x".into();
    src.insert(&merged).unwrap();
    drop(src);
    assert_eq!(db.merge(&src_path).unwrap(), 1);
    assert_eq!((db.count("runs").unwrap(), db.count("tasks").unwrap(), db.count("curve").unwrap()), (2, 4, 2));
    let dirs: Vec<String> = db.runs().unwrap().into_iter().map(|r| r.run_dir).collect();
    assert!(dirs.contains(&"merged/x".to_string()) && !dirs.contains(&"elsewhere/x".to_string()), "{dirs:?}");
}

#[test]
fn a_version_3_database_gets_run_keys_and_its_runs_stored_twice_become_one() {
    let path = scratch("v3").join("v3.sqlite");
    {
        let c = Connection::open(&path).unwrap();
        for sql in [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3] {
            c.execute_batch(sql).unwrap();
        }
        c.pragma_update(None, "user_version", 3).unwrap();
        // Two sweep cells of one configuration (a default written out in one of them), and
        // one of another; their run directories are gone, so the stored config is read.
        c.execute_batch(
            "INSERT INTO runs (id, key, env, approach, seed, config, num_tasks, solved, success_rate, budget_used_pct, \
             run_dir) VALUES
               (1, 'a', 'cover', 'ours', 1, 'plan.budget = 8', 2, 1, 0.5, 50.0, '/nonexistent/a'),
               (2, 'b', 'cover', 'ours', 1, 'plan.budget = 8\nlearn.probes = 4', 2, 2, 1.0, 50.0, '/nonexistent/b'),
               (3, 'c', 'cover', 'ours', 1, 'learn.iterations = 1', 2, 0, 0.0, 100.0, '/nonexistent/c');
             INSERT INTO tasks (run_id, task, solved, nodes, time_s) VALUES (1, 0, 1, 3, 1.0), (1, 1, 0, 9, 3.0),
               (2, 0, 1, 3, 1.0), (3, 0, 0, 5, 2.0);",
        )
        .unwrap();
    }
    let probes = super::run_key::default_value("cover", "learn.probes").unwrap();
    assert_eq!(probes, "4", "the fixture writes learn.probes at its default");
    let db = Db::open(&path).unwrap();
    let rows = db.runs().unwrap();
    let kept: Vec<(i64, &str)> = rows.iter().map(|r| (r.id, r.run_settings.as_str())).collect();
    assert_eq!(kept.len(), 2, "{kept:?}");
    assert!(kept.iter().any(|(id, _)| *id == 2), "the later of the two stored runs is kept: {kept:?}");
    assert!(rows.iter().all(|r| r.run_key.len() == 16 && r.run_settings.contains("num_tasks=2")));
    assert_eq!(db.count("tasks").unwrap(), 2, "the dropped run's tasks go with it");
    let c = rows.iter().find(|r| r.id == 3).unwrap();
    assert_eq!((c.mean_nodes_all, c.mean_time_s_all), (Some(5.0), Some(2.0)), "means over all tasks backfilled");
}

#[test]
fn a_version_4_database_learns_its_runs_were_reset_runs_without_replans() {
    let path = scratch("v4").join("v4.sqlite");
    {
        let c = Connection::open(&path).unwrap();
        for sql in [SCHEMA_V1, MIGRATE_V2, MIGRATE_V3, super::schema::MIGRATE_V4] {
            c.execute_batch(sql).unwrap();
        }
        c.pragma_update(None, "user_version", 4).unwrap();
        c.execute_batch(
            "INSERT INTO runs (id, key, env, approach, seed, config, num_tasks, solved, success_rate, run_dir, \
             run_key, run_settings) VALUES (1, 'k', 'cover', 'oracle', 1, '', 2, 1, 0.5, 'runs/x', 'rk', '');
             INSERT INTO tasks (run_id, task, solved, skills_executed) VALUES (1, 0, 1, 4), (1, 1, 0, 8);",
        )
        .unwrap();
    }
    let db = Db::open(&path).unwrap();
    let e = &db.runs().unwrap()[0].exec;
    assert_eq!(e.mode.as_deref(), Some("reset"));
    assert_eq!((e.mean_skills, e.mean_replans, e.mean_mismatches), (Some(6.0), Some(0.0), Some(0.0)));
    assert_eq!((e.questions_per_solved, e.mean_reasks), (None, None), "not recorded then");
}

#[test]
fn a_closed_loop_runs_execution_costs_are_stored_and_merged() {
    let dir = scratch("exec");
    let mut r = record("cl");
    let v = r.results.as_object_mut().unwrap();
    for (k, x) in [
        ("exec_mode", serde_json::json!("closed-loop")),
        ("mean_skills_all", serde_json::json!(7.5)),
        ("mean_replans_all", serde_json::json!(1.5)),
        ("mean_mismatches_all", serde_json::json!(0.5)),
        ("questions_per_solved", serde_json::json!(30.0)),
        ("mean_reasks_all", serde_json::json!(2.0)),
    ] {
        v.insert(k.into(), x);
    }
    v["tasks"][0].as_object_mut().unwrap().insert("replans".into(), serde_json::json!(3));
    let src = dir.join("src.sqlite");
    Db::open(&src).unwrap().insert(&r).unwrap();
    let mut db = Db::open(&dir.join("main.sqlite")).unwrap();
    assert_eq!(db.merge(&src).unwrap(), 1);
    let e = &db.runs().unwrap()[0].exec;
    assert_eq!(e.mode.as_deref(), Some("closed-loop"));
    assert_eq!((e.mean_replans, e.questions_per_solved, e.mean_reasks), (Some(1.5), Some(30.0), Some(2.0)));
    let replans: i64 = db.conn.query_row("SELECT replans FROM tasks WHERE task = 0", [], |row| row.get(0)).unwrap();
    assert_eq!(replans, 3, "the task rows keep their replans through a merge");
}
