//! The results database: one SQLite file holding many runs — a row per run (its resolved
//! configuration, success, nodes, time, training interactions, VLM use), a row per (run, test
//! task), and a row per learning iteration. A run is written in one transaction, so a crash
//! leaves no partial run, and runs are keyed by a hash of their resolved configuration, so a
//! repeated sweep finds what is done. Each run also holds its run key (`run_key.rs`: the
//! settings that decide its results, without seed or paths), by which `report` groups runs;
//! a run stored twice — the same run key, environment, approach and seed, say from two
//! sweeps that set a default differently or wrote elsewhere — is one row, the last stored.
//! The schema is versioned (`PRAGMA user_version`), with a migration per version
//! (`schema.rs`); `record.rs` reads a run directory and writes its rows.

mod record;
pub mod run_key;
mod schema;

use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, TransactionBehavior};

use crate::exit::Exit;
pub use record::RunRecord;
use record::{insert_curve, insert_run, insert_tasks};
use schema::{RUN_COLUMNS, SCHEMA_VERSION, TASK_COLUMNS};

/// An open results database.
pub struct Db {
    conn: Connection,
    path: String,
}

/// What [`Db::insert`] did with a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stored {
    /// A run not stored before.
    New,
    /// It replaced the row of the same run (run key, environment, approach, seed).
    Replaced,
    /// Its sweep cell's key was stored already; nothing changed.
    Kept,
}

/// A run's row, as `report` reads it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunRow {
    pub id: i64,
    pub env: String,
    pub approach: String,
    pub seed: u64,
    pub num_tasks: u64,
    pub success_rate: f64,
    /// Over all test tasks (an unsolved one counts its whole budget).
    pub budget_used_pct: Option<f64>,
    /// Over the solved test tasks; none when none was solved (or the run does not plan).
    pub mean_nodes: Option<f64>,
    /// Over the solved test tasks, as `mean_nodes`.
    pub mean_nodes_generated: Option<f64>,
    /// Over the solved test tasks, as `mean_nodes`.
    pub mean_time_s: Option<f64>,
    /// Over all test tasks; none for runs that do not plan (MAPLE).
    pub mean_nodes_all: Option<f64>,
    /// Over all test tasks.
    pub mean_time_s_all: Option<f64>,
    pub learn_wall_s: Option<f64>,
    pub interactions: Option<u64>,
    pub iterations: Option<u64>,
    /// Why the learning loop stopped (`no_failed_plans`, ...); none for runs without a loop
    /// (oracle, MAPLE) and for runs stored before it was recorded.
    pub stop_reason: Option<String>,
    pub run_dir: String,
    /// The hash of `run_settings` (see [`run_key`]).
    pub run_key: String,
    /// The settings that decide the run's results, a `key=value` line each.
    pub run_settings: String,
    pub exec: ExecRow,
}

/// How a run executed its test tasks, and what that cost (none where a run did not record it).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExecRow {
    /// `reset` or `closed-loop`.
    pub mode: Option<String>,
    /// Skills executed per task.
    pub mean_skills: Option<f64>,
    pub mean_replans: Option<f64>,
    pub mean_mismatches: Option<f64>,
    /// Perception questions over all tasks per solved task.
    pub questions_per_solved: Option<f64>,
    pub mean_reasks: Option<f64>,
}

/// One iteration of a run's learning curve, as `report` reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    pub env: String,
    pub approach: String,
    pub seed: u64,
    /// The run's id (as [`RunRow::id`]), which ties the curve to its run's configuration.
    pub run: i64,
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
        let Some(steps) = schema::upgrade(version) else {
            return Err(Exit::input(format!(
                "results database {name}: schema version {version} is newer than this vispred's ({SCHEMA_VERSION})"
            )));
        };
        if !steps.is_empty() {
            for sql in steps {
                tx.execute_batch(sql).map_err(fail)?;
            }
            schema::backfill_run_keys(&tx).map_err(fail)?;
            tx.pragma_update(None, "user_version", SCHEMA_VERSION).map_err(fail)?;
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

    /// Stores a run with its tasks and curve in one transaction. A sweep cell's key already
    /// stored is left as it is ([`Stored::Kept`]: the cell is done); a run stored before with
    /// the same run key, environment, approach and seed is replaced, so the last stored wins.
    pub fn insert(&mut self, r: &RunRecord) -> Result<Stored, Exit> {
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| Exit::context(format!("results database {path}"), e);
        let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(fail)?;
        let exists =
            tx.query_row("SELECT 1 FROM runs WHERE key = ?1", [&r.key], |_| Ok(())).optional().map_err(fail)?;
        if exists.is_some() {
            return Ok(Stored::Kept);
        }
        let twin: Option<i64> = tx
            .query_row(
                "SELECT id FROM runs WHERE run_key = ?1 AND env = ?2 AND approach = ?3 AND seed = ?4",
                rusqlite::params![r.run_key, r.env, r.approach, r.seed as i64],
                |row| row.get(0),
            )
            .optional()
            .map_err(fail)?;
        if let Some(old) = twin {
            for sql in [
                "DELETE FROM tasks WHERE run_id = ?1",
                "DELETE FROM curve WHERE run_id = ?1",
                "DELETE FROM runs WHERE id = ?1",
            ] {
                tx.execute(sql, [old]).map_err(fail)?;
            }
        }
        let id = insert_run(&tx, r).map_err(fail)?;
        insert_tasks(&tx, id, &r.results).map_err(fail)?;
        insert_curve(&tx, id, &r.curve).map_err(fail)?;
        tx.commit().map_err(fail)?;
        Ok(if twin.is_some() { Stored::Replaced } else { Stored::New })
    }

    /// Every run, ordered by environment, approach and seed.
    pub fn runs(&self) -> Result<Vec<RunRow>, Exit> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT id, env, approach, seed, num_tasks, success_rate, budget_used_pct, mean_nodes, mean_time_s, \
                 learn_wall_s, interactions, iterations, run_dir, mean_nodes_generated, stop_reason, run_key, \
                 run_settings, mean_nodes_all, mean_time_s_all, exec_mode, mean_skills, mean_replans, mean_mismatches, \
                 questions_per_solved, mean_reasks FROM runs ORDER BY env, approach, seed, id",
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
                    stop_reason: r.get(14)?,
                    run_key: r.get::<_, Option<String>>(15)?.unwrap_or_default(),
                    run_settings: r.get::<_, Option<String>>(16)?.unwrap_or_default(),
                    mean_nodes_all: r.get(17)?,
                    mean_time_s_all: r.get(18)?,
                    exec: ExecRow {
                        mode: r.get(19)?,
                        mean_skills: r.get(20)?,
                        mean_replans: r.get(21)?,
                        mean_mismatches: r.get(22)?,
                        questions_per_solved: r.get(23)?,
                        mean_reasks: r.get(24)?,
                    },
                })
            })
            .map_err(|e| self.fail(e))?;
        rows.collect::<Result<Vec<_>, _>>().map_err(|e| self.fail(e))
    }

    /// Copies the runs of the database at `src` that this one does not hold (by key), with
    /// their tasks and curves, in one transaction; returns how many were new. A copied run
    /// replaces this database's run of the same run key, environment, approach and seed (the
    /// source is the later one).
    pub fn merge(&mut self, src: &Path) -> Result<usize, Exit> {
        // Opening checks (or migrates) the source's schema first.
        drop(Db::open_existing(src)?);
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| Exit::context(format!("results database {path}: merging {}", src.display()), e);
        self.conn.execute("ATTACH DATABASE ?1 AS src", [src.display().to_string()]).map_err(fail)?;
        let result = (|| {
            let tx = self.conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            let task_columns =
                TASK_COLUMNS.split(", ").map(|c| format!("t.{}", c.trim())).collect::<Vec<_>>().join(", ");
            tx.execute_batch(&format!(
                "CREATE TEMP TABLE new_keys AS SELECT key FROM src.runs WHERE key NOT IN (SELECT key FROM main.runs);
                 CREATE TEMP TABLE replaced AS SELECT m.id FROM main.runs m JOIN src.runs s
                   ON s.run_key = m.run_key AND s.env = m.env AND s.approach = m.approach AND s.seed = m.seed
                   WHERE s.key IN (SELECT key FROM new_keys);
                 DELETE FROM main.tasks WHERE run_id IN (SELECT id FROM temp.replaced);
                 DELETE FROM main.curve WHERE run_id IN (SELECT id FROM temp.replaced);
                 DELETE FROM main.runs WHERE id IN (SELECT id FROM temp.replaced);
                 INSERT INTO main.runs ({RUN_COLUMNS}) SELECT {RUN_COLUMNS} FROM src.runs WHERE key IN (SELECT key FROM new_keys);
                 INSERT INTO main.tasks (run_id, {TASK_COLUMNS}) SELECT m.id, {task_columns}
                   FROM src.tasks t JOIN src.runs s ON s.id = t.run_id JOIN main.runs m ON m.key = s.key
                   WHERE s.key IN (SELECT key FROM new_keys);
                 INSERT INTO main.curve SELECT m.id, c.iteration, c.solve_rate, c.failed_plans, c.selected, c.candidates,
                     c.interactions, c.wall_s
                   FROM src.curve c JOIN src.runs s ON s.id = c.run_id JOIN main.runs m ON m.key = s.key
                   WHERE s.key IN (SELECT key FROM new_keys);"
            ))?;
            let n: i64 = tx.query_row("SELECT COUNT(*) FROM new_keys", [], |r| r.get(0))?;
            tx.execute_batch("DROP TABLE temp.new_keys; DROP TABLE temp.replaced")?;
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
                "SELECT r.env, r.approach, r.seed, c.iteration, c.solve_rate, c.failed_plans, c.selected, r.id \
                 FROM curve c JOIN runs r ON r.id = c.run_id ORDER BY r.env, r.approach, r.seed, r.id, c.iteration",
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
                    run: r.get(7)?,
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

#[cfg(test)]
mod tests;
