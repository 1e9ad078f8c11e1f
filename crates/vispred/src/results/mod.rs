//! The results database: one SQLite file holding many runs — a row per run (its resolved
//! configuration, success, nodes, time, training interactions, VLM use), a row per (run, test
//! task), and a row per learning iteration. A run is written in one transaction, so a crash
//! leaves no partial run, and runs are keyed by a hash of their resolved configuration, so a
//! repeated sweep finds what is done. The schema is versioned (`PRAGMA user_version`), with
//! a migration per version.

use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};
use serde_json::Value;

use crate::exit::Exit;

/// The schema this code writes; older files are migrated on open.
const SCHEMA_VERSION: i64 = 2;

const SCHEMA_V1: &str = "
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
const RUN_COLUMNS: &str = "key, env, approach, seed, config, num_tasks, solved, success_rate, budget_used_pct, \
    mean_nodes, mean_time_s, wall_s, learn_wall_s, iterations, interactions, vlm_requests, vlm_input_tokens, \
    vlm_output_tokens, run_dir, mean_nodes_generated, vlm_cache_hits, perception_requests";

/// Version 2: runs gain the mean nodes generated (solved tasks, as `mean_nodes`), the VLM
/// cache hits and the perception requests of training; version-1 runs get the nodes
/// generated back from their task rows.
const MIGRATE_V2: &str = "
ALTER TABLE runs ADD COLUMN mean_nodes_generated REAL;
ALTER TABLE runs ADD COLUMN vlm_cache_hits INTEGER;
ALTER TABLE runs ADD COLUMN perception_requests INTEGER;
UPDATE runs SET mean_nodes_generated =
    (SELECT AVG(t.nodes_generated) FROM tasks t WHERE t.run_id = runs.id AND t.solved);
";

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
        Ok(RunRecord {
            key: key.to_string(),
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

/// The mean nodes generated over a run's solved tasks (as `mean_nodes` is over expanded);
/// none when no task planned.
fn mean_generated(results: &Value) -> Option<f64> {
    let xs: Vec<f64> = results["tasks"]
        .as_array()?
        .iter()
        .filter(|t| t["solved"].as_bool() == Some(true))
        .filter_map(|t| t["nodes_generated"].as_f64())
        .collect();
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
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

/// An open results database.
pub struct Db {
    conn: Connection,
    path: String,
}

/// A run's row, as `report` reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    pub id: i64,
    pub env: String,
    pub approach: String,
    pub seed: u64,
    pub num_tasks: u64,
    pub success_rate: f64,
    pub budget_used_pct: Option<f64>,
    pub mean_nodes: Option<f64>,
    pub mean_nodes_generated: Option<f64>,
    pub mean_time_s: Option<f64>,
    pub learn_wall_s: Option<f64>,
    pub interactions: Option<u64>,
    pub iterations: Option<u64>,
    pub run_dir: String,
}

/// One iteration of a run's learning curve, as `report` reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    pub env: String,
    pub approach: String,
    pub seed: u64,
    pub iteration: u64,
    pub solve_rate: Option<f64>,
    pub failed_plans: Option<f64>,
    pub selected: Option<f64>,
}

/// How long a sweep waits for another one that holds the database.
const BUSY_TIMEOUT: Duration = Duration::from_secs(60);

/// `f`, tried again while the database is busy, until [`BUSY_TIMEOUT`]. SQLite's busy handler
/// does not cover every lock: switching a new file to WAL while another process opens it
/// fails at once with "database is locked", so two sweeps started together on one new
/// database would otherwise lose one of them.
fn when_free<T>(mut f: impl FnMut() -> rusqlite::Result<T>) -> rusqlite::Result<T> {
    let deadline = std::time::Instant::now() + BUSY_TIMEOUT;
    let mut pause = Duration::from_millis(5);
    loop {
        match f() {
            Err(rusqlite::Error::SqliteFailure(e, _))
                if e.code == rusqlite::ErrorCode::DatabaseBusy && std::time::Instant::now() < deadline =>
            {
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(200));
            }
            r => return r,
        }
    }
}

impl Db {
    /// Opens an existing results database for reading (`report`, a `--merge` source): a file
    /// that is missing, empty or another program's database is refused, and nothing is
    /// written into it (an older vispred schema is still migrated).
    pub fn open_existing(path: &Path) -> Result<Db, Exit> {
        let name = path.display().to_string();
        match std::fs::metadata(path) {
            Err(_) => return Err(Exit::input(format!("{name}: no such results database"))),
            Ok(m) if !m.is_file() => return Err(Exit::input(format!("{name}: not a results database (not a file)"))),
            Ok(m) if m.len() == 0 => {
                return Err(Exit::input(format!(
                    "{name}: not a results database (an empty file; `vispred sweep --db {name}` makes one)"
                )));
            }
            Ok(_) => {}
        }
        Db::open_with(path, false)
    }

    /// Opens (creating if needed) the database at `path`, migrating an older schema. An
    /// existing SQLite file with tables of its own is another program's and is refused.
    pub fn open(path: &Path) -> Result<Db, Exit> {
        Db::open_with(path, true)
    }

    fn open_with(path: &Path, create: bool) -> Result<Db, Exit> {
        let name = path.display().to_string();
        let fail = |e: rusqlite::Error| Exit::context(format!("results database {name}"), e);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| Exit::input(format!("results database {name}: cannot create {}: {e}", dir.display())))?;
        }
        let flags = if create {
            rusqlite::OpenFlags::default()
        } else {
            rusqlite::OpenFlags::default() - rusqlite::OpenFlags::SQLITE_OPEN_CREATE
        };
        let mut conn = Connection::open_with_flags(path, flags).map_err(fail)?;
        conn.busy_timeout(BUSY_TIMEOUT).map_err(fail)?;
        // Whose database this is is read before anything is written (even the WAL switch
        // rewrites the file's header).
        let version: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0)).map_err(fail)?;
        if version == 0 {
            let tables: Vec<String> = conn
                .prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")
                .and_then(|mut q| q.query_map([], |r| r.get(0))?.collect())
                .map_err(fail)?;
            if !create || !tables.is_empty() {
                let what = if tables.is_empty() {
                    "no vispred schema".to_string()
                } else {
                    format!("tables {}", tables.join(", "))
                };
                return Err(Exit::input(format!("{name}: not a vispred results database ({what})")));
            }
        }
        when_free(|| conn.pragma_update(None, "journal_mode", "WAL")).map_err(fail)?;
        conn.pragma_update(None, "foreign_keys", "ON").map_err(fail)?;
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(fail)?;
        // Read again inside the transaction: another sweep may have created the schema since.
        let version: i64 = tx.pragma_query_value(None, "user_version", |r| r.get(0)).map_err(fail)?;
        match version {
            0 | 1 => {
                if version == 0 {
                    tx.execute_batch(SCHEMA_V1).map_err(fail)?;
                }
                tx.execute_batch(MIGRATE_V2).map_err(fail)?;
                tx.pragma_update(None, "user_version", SCHEMA_VERSION).map_err(fail)?;
            }
            SCHEMA_VERSION => {}
            v => {
                return Err(Exit::input(format!(
                    "results database {name}: schema version {v} is newer than this vispred's ({SCHEMA_VERSION})"
                )));
            }
        }
        tx.commit().map_err(fail)?;
        Ok(Db { conn, path: name })
    }

    fn fail(&self, e: rusqlite::Error) -> Exit {
        Exit::context(format!("results database {}", self.path), e)
    }

    /// Whether a run with this key is stored.
    pub fn has(&self, key: &str) -> Result<bool, Exit> {
        self.conn
            .query_row("SELECT 1 FROM runs WHERE key = ?1", [key], |_| Ok(()))
            .optional()
            .map(|r| r.is_some())
            .map_err(|e| self.fail(e))
    }

    /// Stores a run with its tasks and curve in one transaction; a key already stored is left
    /// as it is (returns false).
    pub fn insert(&mut self, r: &RunRecord) -> Result<bool, Exit> {
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| Exit::context(format!("results database {path}"), e);
        let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(fail)?;
        let exists =
            tx.query_row("SELECT 1 FROM runs WHERE key = ?1", [&r.key], |_| Ok(())).optional().map_err(fail)?;
        if exists.is_some() {
            return Ok(false);
        }
        let id = insert_run(&tx, r).map_err(fail)?;
        insert_tasks(&tx, id, &r.results).map_err(fail)?;
        insert_curve(&tx, id, &r.curve).map_err(fail)?;
        tx.commit().map_err(fail)?;
        Ok(true)
    }

    /// Every run, ordered by environment, approach and seed.
    pub fn runs(&self) -> Result<Vec<RunRow>, Exit> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT id, env, approach, seed, num_tasks, success_rate, budget_used_pct, mean_nodes, mean_time_s, \
                 learn_wall_s, interactions, iterations, run_dir, mean_nodes_generated FROM runs ORDER BY env, approach, seed, id",
            )
            .map_err(|e| self.fail(e))?;
        let rows = stmt
            .query_map([], |r| {
                Ok(RunRow {
                    id: r.get(0)?,
                    env: r.get(1)?,
                    approach: r.get(2)?,
                    seed: r.get::<_, i64>(3)? as u64,
                    num_tasks: r.get::<_, i64>(4)? as u64,
                    success_rate: r.get(5)?,
                    budget_used_pct: r.get(6)?,
                    mean_nodes: r.get(7)?,
                    mean_time_s: r.get(8)?,
                    learn_wall_s: r.get(9)?,
                    interactions: r.get::<_, Option<i64>>(10)?.map(|x| x as u64),
                    iterations: r.get::<_, Option<i64>>(11)?.map(|x| x as u64),
                    run_dir: r.get(12)?,
                    mean_nodes_generated: r.get(13)?,
                })
            })
            .map_err(|e| self.fail(e))?;
        rows.collect::<Result<Vec<_>, _>>().map_err(|e| self.fail(e))
    }

    /// Copies the runs of the database at `src` that this one does not hold (by key), with
    /// their tasks and curves, in one transaction; returns how many were new.
    pub fn merge(&mut self, src: &Path) -> Result<usize, Exit> {
        // Opening checks (or migrates) the source's schema first.
        drop(Db::open_existing(src)?);
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| Exit::context(format!("results database {path}: merging {}", src.display()), e);
        self.conn.execute("ATTACH DATABASE ?1 AS src", [src.display().to_string()]).map_err(fail)?;
        let result = (|| {
            let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            tx.execute_batch(&format!(
                "CREATE TEMP TABLE new_keys AS SELECT key FROM src.runs WHERE key NOT IN (SELECT key FROM main.runs);
                 INSERT INTO main.runs ({RUN_COLUMNS}) SELECT {RUN_COLUMNS} FROM src.runs WHERE key IN (SELECT key FROM new_keys);
                 INSERT INTO main.tasks SELECT m.id, t.task, t.solved, t.plans_tried, t.nodes, t.nodes_generated,
                     t.skills_executed, t.time_s, t.error
                   FROM src.tasks t JOIN src.runs s ON s.id = t.run_id JOIN main.runs m ON m.key = s.key
                   WHERE s.key IN (SELECT key FROM new_keys);
                 INSERT INTO main.curve SELECT m.id, c.iteration, c.solve_rate, c.failed_plans, c.selected, c.candidates,
                     c.interactions, c.wall_s
                   FROM src.curve c JOIN src.runs s ON s.id = c.run_id JOIN main.runs m ON m.key = s.key
                   WHERE s.key IN (SELECT key FROM new_keys);"
            ))?;
            let n: i64 = tx.query_row("SELECT COUNT(*) FROM new_keys", [], |r| r.get(0))?;
            tx.execute_batch("DROP TABLE temp.new_keys")?;
            tx.commit()?;
            Ok(n as usize)
        })();
        let detached = self.conn.execute("DETACH DATABASE src", []);
        let n = result.map_err(fail)?;
        detached.map_err(fail)?;
        Ok(n)
    }

    /// Every learning-curve row with its run's environment, approach and seed.
    pub fn curves(&self) -> Result<Vec<CurveRow>, Exit> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT r.env, r.approach, r.seed, c.iteration, c.solve_rate, c.failed_plans, c.selected \
                 FROM curve c JOIN runs r ON r.id = c.run_id ORDER BY r.env, r.approach, r.seed, c.iteration",
            )
            .map_err(|e| self.fail(e))?;
        let rows = stmt
            .query_map([], |r| {
                Ok(CurveRow {
                    env: r.get(0)?,
                    approach: r.get(1)?,
                    seed: r.get::<_, i64>(2)? as u64,
                    iteration: r.get::<_, i64>(3)? as u64,
                    solve_rate: r.get(4)?,
                    failed_plans: r.get::<_, Option<i64>>(5)?.map(|x| x as f64),
                    selected: r.get::<_, Option<i64>>(6)?.map(|x| x as f64),
                })
            })
            .map_err(|e| self.fail(e))?;
        rows.collect::<Result<Vec<_>, _>>().map_err(|e| self.fail(e))
    }

    /// The number of rows of a table.
    #[cfg(test)]
    pub fn count(&self, table: &str) -> Result<u64, Exit> {
        let sql = match table {
            "runs" => "SELECT COUNT(*) FROM runs",
            "tasks" => "SELECT COUNT(*) FROM tasks",
            _ => "SELECT COUNT(*) FROM curve",
        };
        self.conn.query_row(sql, [], |r| r.get::<_, i64>(0)).map(|n| n as u64).map_err(|e| self.fail(e))
    }
}

/// The `runs` row of `r`; its row id.
fn insert_run(conn: &Connection, r: &RunRecord) -> rusqlite::Result<i64> {
    let v = &r.results;
    let l = &v["learning"];
    conn.execute(
        "INSERT INTO runs (key, env, approach, seed, config, num_tasks, solved, success_rate, budget_used_pct, \
         mean_nodes, mean_time_s, wall_s, learn_wall_s, iterations, interactions, vlm_requests, vlm_input_tokens, \
         vlm_output_tokens, run_dir, mean_nodes_generated, vlm_cache_hits, perception_requests) VALUES (?1, ?2, ?3, \
         ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22)",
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
            v["mean_nodes"].as_f64(),
            v["mean_time_s"].as_f64(),
            v["wall_s"].as_f64(),
            l["wall_s"].as_f64(),
            l["iterations"].as_i64().or_else(|| l["cycles"].as_i64()),
            l["interactions"].as_i64(),
            l["vlm_requests"].as_i64(),
            l["vlm_input_tokens"].as_i64(),
            l["vlm_output_tokens"].as_i64(),
            r.run_dir,
            mean_generated(v),
            l["vlm_cache_hits"].as_i64(),
            l["perception_requests"].as_i64(),
        ],
    )?;
    Ok(conn.last_insert_rowid())
}

/// The `tasks` rows of run `id`, from its results' `tasks`.
fn insert_tasks(conn: &Connection, id: i64, v: &Value) -> rusqlite::Result<()> {
    for (i, t) in v["tasks"].as_array().map(Vec::as_slice).unwrap_or(&[]).iter().enumerate() {
        conn.execute(
            "INSERT INTO tasks (run_id, task, solved, plans_tried, nodes, nodes_generated, skills_executed, time_s, \
             error) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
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
            ],
        )?;
    }
    Ok(())
}

/// The `curve` rows of run `id`, one per iteration.
fn insert_curve(conn: &Connection, id: i64, curve: &[Value]) -> rusqlite::Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
                "learning": {"iterations": 1, "interactions": 40, "wall_s": 1.0, "vlm_requests": 0},
                "tasks": [{"index": 0, "solved": true, "plans_tried": 1, "nodes_generated": 5}, {"index": 1, "solved": false}],
            }),
            curve: vec![serde_json::json!({"iteration": 0, "solve_rate": 0.4, "selected": ["A", "B"]})],
            run_dir: "runs/x".into(),
        }
    }

    #[test]
    fn a_version_1_database_is_migrated_in_place() {
        let dir = std::env::temp_dir().join(format!("vispred-db-v1-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("v1.sqlite");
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
    }

    #[test]
    fn a_run_is_stored_once_with_its_tasks_and_curve() {
        let dir = std::env::temp_dir().join(format!("vispred-db-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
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
        // A newer schema is refused, not overwritten.
        db.conn.pragma_update(None, "user_version", 9).unwrap();
        drop(db);
        assert!(Db::open(&path).err().unwrap().message.contains("schema version 9 is newer"));
    }
}
