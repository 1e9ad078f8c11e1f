//! The perception cache: one SQLite file shared by all runs, so a rerun asks nothing twice and
//! replays bit-identically. Assertion answers, with the confidence their backend gave, are
//! keyed by (backend namespace, state fingerprint, crop, text, view); VLM request/response
//! pairs (used by the VLM client) by a hash of (provider, model, messages, parameters).
//!
//! Schema 2 added the view (0 = the program's own crop) to the key and the confidence to the
//! answer; a schema-1 file is migrated in place on opening, its rows becoming view-0 answers
//! with confidence 1 (they were stored as certain).
//!
//! WAL mode lets readers run while another process writes; every write is one transaction, so
//! a crash leaves either the whole entry or none of it. Rows carry no timestamps: the same
//! answers give the same file contents.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};
use vispred_core::BBox;

/// The schema this code reads and writes (`PRAGMA user_version`).
pub const SCHEMA_VERSION: i64 = 2;

const ASSERTION_V2: &str = "
CREATE TABLE assertion (
    namespace TEXT NOT NULL,
    state BLOB NOT NULL CHECK (length(state) = 32),
    crop_left INTEGER NOT NULL,
    crop_lower INTEGER NOT NULL,
    crop_right INTEGER NOT NULL,
    crop_upper INTEGER NOT NULL,
    text TEXT NOT NULL,
    view INTEGER NOT NULL CHECK (view >= 0),
    answer INTEGER NOT NULL CHECK (answer IN (0, 1)),
    confidence REAL NOT NULL CHECK (confidence >= 0.0 AND confidence <= 1.0),
    PRIMARY KEY (namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, view)
) WITHOUT ROWID;
";

const RESPONSE_V1: &str = "
CREATE TABLE vlm_response (
    key BLOB PRIMARY KEY CHECK (length(key) = 32),
    provider TEXT NOT NULL,
    model TEXT NOT NULL,
    request TEXT NOT NULL,
    response TEXT NOT NULL
) WITHOUT ROWID;
";

/// Schema 1 to 2: the assertion table rebuilt with a view and a confidence (SQLite cannot
/// change a primary key in place); old rows are view 0, certain.
const MIGRATE_V1: &str = "ALTER TABLE assertion RENAME TO assertion_v1;";
const MIGRATE_V1_COPY: &str = "
INSERT INTO assertion (namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, view, answer, confidence)
    SELECT namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, 0, answer, 1.0 FROM assertion_v1;
DROP TABLE assertion_v1;
";

#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("{path}: {source}")]
    Sqlite { path: String, source: rusqlite::Error },
    #[error("{path}: cache schema version {found} is not the one this program reads ({SCHEMA_VERSION})")]
    Version { path: String, found: i64 },
    #[error("{path}: cannot create the cache directory: {source}")]
    Dir { path: String, source: std::io::Error },
    /// An answer's confidence is not a number in [0, 1]; nothing of the batch was stored.
    #[error("{path}: refusing to store `{text}` with confidence {confidence} (not in [0, 1])")]
    Confidence { path: String, text: String, confidence: f64 },
}

/// The key of one cached assertion answer.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct AssertionKey {
    /// The backend's namespace (`sim:cover:seed=1:error_rate=0`, a model id, ...).
    pub namespace: String,
    pub state: [u8; 32],
    pub crop: BBox,
    pub text: String,
    /// 0: asked on the program's own crop (the only view before re-asking existed, so old
    /// rows keep answering); k > 0: the k-th re-ask, on a widened crop.
    pub view: u32,
}

/// A cached answer and its backend's confidence in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CachedAnswer {
    pub answer: bool,
    /// In [0, 1]; 1 for an answer given without one.
    pub confidence: f64,
}

impl CachedAnswer {
    pub fn certain(answer: bool) -> Self {
        CachedAnswer { answer, confidence: 1.0 }
    }
}

/// The key of a cached VLM exchange.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ResponseKey(pub [u8; 32]);

impl ResponseKey {
    /// Hashes the parts that determine a reply. Each part is length-prefixed, so no two
    /// different part lists hash alike.
    pub fn new(provider: &str, model: &str, messages_json: &str, params_json: &str) -> Self {
        let mut h = blake3::Hasher::new();
        for part in [provider, model, messages_json, params_json] {
            h.update(&(part.len() as u64).to_le_bytes());
            h.update(part.as_bytes());
        }
        ResponseKey(*h.finalize().as_bytes())
    }
}

/// A cached VLM exchange.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CachedResponse {
    pub provider: String,
    pub model: String,
    pub request: String,
    pub response: String,
}

/// One cached assertion, as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct AssertionRow {
    pub key: AssertionKey,
    pub answer: bool,
    pub confidence: f64,
}

pub struct Cache {
    conn: Mutex<Connection>,
    path: String,
}

impl Cache {
    /// Opens (creating if needed) the cache at `path`.
    pub fn open(path: &Path) -> Result<Cache, CacheError> {
        let name = path.display().to_string();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| CacheError::Dir { path: name.clone(), source })?;
        }
        let conn = Connection::open(path).map_err(|source| CacheError::Sqlite { path: name.clone(), source })?;
        Self::init(conn, name, true)
    }

    /// A cache that lives in memory only (tests, one-off runs).
    pub fn in_memory() -> Result<Cache, CacheError> {
        let name = ":memory:".to_string();
        let conn = Connection::open_in_memory().map_err(|source| CacheError::Sqlite { path: name.clone(), source })?;
        Self::init(conn, name, false)
    }

    /// `$VISPRED_CACHE_DIR/perception.sqlite`, else the user's cache directory.
    pub fn default_path() -> PathBuf {
        let dir = std::env::var_os("VISPRED_CACHE_DIR").map(PathBuf::from).unwrap_or_else(|| {
            let base = std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
                .unwrap_or_else(std::env::temp_dir);
            base.join("vispred")
        });
        dir.join("perception.sqlite")
    }

    fn init(mut conn: Connection, path: String, wal: bool) -> Result<Cache, CacheError> {
        let sql = |source| CacheError::Sqlite { path: path.clone(), source };
        conn.busy_timeout(Duration::from_secs(30)).map_err(sql)?;
        // Several processes may open a new cache at once (a sweep's workers): switching it to
        // WAL and creating the schema can then report "database is locked" without waiting
        // on the busy handler, so those steps are retried for as long as the busy timeout.
        let mut attempts = 0;
        loop {
            match Self::prepare(&mut conn, wal) {
                Err(e) if is_busy(&e) && attempts < 600 => {
                    attempts += 1;
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(CacheError::Version { found, .. }) => return Err(CacheError::Version { path, found }),
                Err(CacheError::Sqlite { source, .. }) => return Err(sql(source)),
                Err(e) => return Err(e),
                Ok(()) => break,
            }
        }
        Ok(Cache { conn: Mutex::new(conn), path })
    }

    /// WAL mode and the schema (created when new, checked otherwise).
    fn prepare(conn: &mut Connection, wal: bool) -> Result<(), CacheError> {
        let sql = |source| CacheError::Sqlite { path: String::new(), source };
        if wal {
            conn.pragma_update(None, "journal_mode", "WAL").map_err(sql)?;
            conn.pragma_update(None, "synchronous", "NORMAL").map_err(sql)?;
        }
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate).map_err(sql)?;
        let version: i64 = tx.pragma_query_value(None, "user_version", |r| r.get(0)).map_err(sql)?;
        match version {
            0 => {
                tx.execute_batch(ASSERTION_V2).map_err(sql)?;
                tx.execute_batch(RESPONSE_V1).map_err(sql)?;
                tx.pragma_update(None, "user_version", SCHEMA_VERSION).map_err(sql)?;
            }
            // In the same transaction as the version check: a crash or a concurrent opener
            // sees either the old file or the migrated one.
            1 => {
                tx.execute_batch(MIGRATE_V1).map_err(sql)?;
                tx.execute_batch(ASSERTION_V2).map_err(sql)?;
                tx.execute_batch(MIGRATE_V1_COPY).map_err(sql)?;
                tx.pragma_update(None, "user_version", SCHEMA_VERSION).map_err(sql)?;
            }
            SCHEMA_VERSION => {}
            found => return Err(CacheError::Version { path: String::new(), found }),
        }
        tx.commit().map_err(sql)
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    fn with<R>(&self, f: impl FnOnce(&mut Connection) -> rusqlite::Result<R>) -> Result<R, CacheError> {
        // A panic while holding the lock cannot leave a half-written row (SQLite rolls back an
        // unfinished transaction), so a poisoned lock is safe to reuse.
        let mut conn = self.conn.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut conn).map_err(|source| CacheError::Sqlite { path: self.path.clone(), source })
    }

    /// The cached answers for `keys`, in order, with their confidences.
    pub fn get_assertions(&self, keys: &[AssertionKey]) -> Result<Vec<Option<CachedAnswer>>, CacheError> {
        if keys.is_empty() {
            return Ok(Vec::new());
        }
        self.with(|conn| {
            let tx = conn.transaction()?;
            let mut out = Vec::with_capacity(keys.len());
            {
                let mut stmt = tx.prepare_cached(
                    "SELECT answer, confidence FROM assertion WHERE namespace = ?1 AND state = ?2 AND crop_left = ?3 \
                     AND crop_lower = ?4 AND crop_right = ?5 AND crop_upper = ?6 AND text = ?7 AND view = ?8",
                )?;
                for k in keys {
                    let c = &k.crop;
                    let a = stmt
                        .query_row(
                            params![k.namespace, &k.state[..], c.left, c.lower, c.right, c.upper, k.text, k.view],
                            |r| Ok(CachedAnswer { answer: r.get::<_, i64>(0)? == 1, confidence: r.get(1)? }),
                        )
                        .optional()?;
                    out.push(a);
                }
            }
            tx.commit()?;
            Ok(out)
        })
    }

    /// Stores answers in one transaction. An answer already stored is kept (the first answer
    /// to a question is the answer). A confidence outside [0, 1] (or NaN) refuses the whole
    /// batch before anything is written.
    pub fn put_assertions(&self, entries: &[(AssertionKey, CachedAnswer)]) -> Result<(), CacheError> {
        if entries.is_empty() {
            return Ok(());
        }
        if let Some((k, a)) = entries.iter().find(|(_, a)| !(0.0..=1.0).contains(&a.confidence)) {
            return Err(CacheError::Confidence {
                path: self.path.clone(),
                text: k.text.clone(),
                confidence: a.confidence,
            });
        }
        self.with(|conn| {
            let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            {
                let mut stmt = tx.prepare_cached(
                    "INSERT OR IGNORE INTO assertion \
                     (namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, view, answer, confidence) \
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                )?;
                for (k, answer) in entries {
                    let c = &k.crop;
                    stmt.execute(params![
                        k.namespace,
                        &k.state[..],
                        c.left,
                        c.lower,
                        c.right,
                        c.upper,
                        k.text,
                        k.view,
                        answer.answer as i64,
                        answer.confidence
                    ])?;
                }
            }
            tx.commit()
        })
    }

    /// Every cached assertion, in key order.
    pub fn assertion_rows(&self) -> Result<Vec<AssertionRow>, CacheError> {
        self.with(|conn| {
            let mut stmt = conn.prepare(
                "SELECT namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, view, answer, confidence \
                 FROM assertion ORDER BY namespace, state, crop_left, crop_lower, crop_right, crop_upper, text, view",
            )?;
            let rows = stmt.query_map([], |r| {
                let state: Vec<u8> = r.get(1)?;
                Ok(AssertionRow {
                    key: AssertionKey {
                        namespace: r.get(0)?,
                        state: state.try_into().unwrap_or([0; 32]),
                        crop: BBox { left: r.get(2)?, lower: r.get(3)?, right: r.get(4)?, upper: r.get(5)? },
                        text: r.get(6)?,
                        view: r.get(7)?,
                    },
                    answer: r.get::<_, i64>(8)? == 1,
                    confidence: r.get(9)?,
                })
            })?;
            rows.collect()
        })
    }

    pub fn get_response(&self, key: &ResponseKey) -> Result<Option<CachedResponse>, CacheError> {
        self.with(|conn| {
            conn.query_row(
                "SELECT provider, model, request, response FROM vlm_response WHERE key = ?1",
                params![&key.0[..]],
                |r| {
                    Ok(CachedResponse {
                        provider: r.get(0)?,
                        model: r.get(1)?,
                        request: r.get(2)?,
                        response: r.get(3)?,
                    })
                },
            )
            .optional()
        })
    }

    /// Stores a VLM exchange (kept if already present), in one transaction.
    pub fn put_response(&self, key: &ResponseKey, response: &CachedResponse) -> Result<(), CacheError> {
        self.with(|conn| {
            let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            tx.execute(
                "INSERT OR IGNORE INTO vlm_response (key, provider, model, request, response) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![&key.0[..], response.provider, response.model, response.request, response.response],
            )?;
            tx.commit()
        })
    }
}

fn is_busy(e: &CacheError) -> bool {
    matches!(e, CacheError::Sqlite { source: rusqlite::Error::SqliteFailure(f, _), .. }
        if matches!(f.code, rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked))
}
