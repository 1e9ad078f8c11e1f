//! The database's migrations, round trips and merges.

use super::schema::{MIGRATE_V2, SCHEMA_V1};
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
    assert!(db.insert(&record("new")).unwrap());
    // A run whose results name no stop reason (MAPLE has no learning loop) stores NULL.
    let mut maple = record("maple");
    (maple.approach, maple.results["learning"]) = ("maple".into(), serde_json::json!({"cycles": 2}));
    assert!(db.insert(&maple).unwrap());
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
    assert!(db.insert(&record("k1")).unwrap());
    assert!(!db.insert(&record("k1")).unwrap(), "a key already stored is left alone");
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
    o.insert(&record("k2")).unwrap();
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
