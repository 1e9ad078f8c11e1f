//! The SQLite cache: versioned schema, concurrent readers and writers, and no half-written
//! entries when a writer is killed mid-write.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use vispred_core::BBox;
use vispred_perception::{AssertionKey, Cache, CacheError, CachedAnswer, CachedResponse, ResponseKey, SCHEMA_VERSION};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vispred-cache-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir.join("cache.sqlite")
}

fn key(i: u32, text: &str) -> AssertionKey {
    AssertionKey {
        namespace: "ns".into(),
        state: *blake3::hash(&i.to_le_bytes()).as_bytes(),
        crop: BBox { left: i, lower: 1, right: i + 10, upper: 20 },
        text: text.into(),
        view: 0,
    }
}

fn yes(answer: bool) -> CachedAnswer {
    CachedAnswer::certain(answer)
}

#[test]
fn answers_and_responses_round_trip_and_the_first_answer_wins() {
    let c = Cache::in_memory().unwrap();
    let unsure = CachedAnswer { answer: false, confidence: 0.1 + 0.2 };
    c.put_assertions(&[(key(1, "a"), yes(true)), (key(2, "a"), unsure)]).unwrap();
    c.put_assertions(&[(key(1, "a"), yes(false))]).unwrap();
    let got = c.get_assertions(&[key(1, "a"), key(2, "a"), key(3, "a"), key(1, "b")]).unwrap();
    assert_eq!(got, [Some(yes(true)), Some(unsure), None, None]);
    // Bit for bit: a confidence comes back as the very double stored.
    assert_eq!(got[1].unwrap().confidence.to_bits(), (0.1f64 + 0.2).to_bits());
    let k = ResponseKey::new("openai", "gpt-4o", "[{\"role\":\"user\"}]", "{\"temperature\":0}");
    assert_ne!(k, ResponseKey::new("openai", "gpt-4o", "[{\"role\":\"user\"}]{", "\"temperature\":0}"));
    assert_eq!(c.get_response(&k).unwrap(), None);
    let r = CachedResponse {
        provider: "openai".into(),
        model: "gpt-4o".into(),
        request: "{}".into(),
        response: "1. x: True".into(),
    };
    c.put_response(&k, &r).unwrap();
    assert_eq!(c.get_response(&k).unwrap(), Some(r));
}

#[test]
fn the_schema_is_versioned() {
    let path = temp("version");
    drop(Cache::open(&path).unwrap());
    let conn = rusqlite::Connection::open(&path).unwrap();
    let v: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0)).unwrap();
    assert_eq!(v, SCHEMA_VERSION);
    conn.pragma_update(None, "user_version", SCHEMA_VERSION + 1).unwrap();
    drop(conn);
    assert!(matches!(Cache::open(&path), Err(CacheError::Version { found, .. }) if found == SCHEMA_VERSION + 1));
    std::fs::write(&path, b"this is not a database, just some text that is long enough").unwrap();
    assert!(matches!(Cache::open(&path), Err(CacheError::Sqlite { .. })));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn readers_run_while_another_connection_writes() {
    let path = temp("concurrent");
    let writer = Cache::open(&path).unwrap();
    writer.put_assertions(&[(key(0, "seed"), yes(true))]).unwrap();
    std::thread::scope(|s| {
        let w = s.spawn(|| {
            for i in 1..200 {
                writer.put_assertions(&[(key(i, "x"), yes(i % 2 == 0)), (key(i, "y"), yes(true))]).unwrap();
            }
        });
        let readers: Vec<_> = (0..3)
            .map(|_| {
                s.spawn(|| {
                    let reader = Cache::open(&path).unwrap();
                    for i in 1..200 {
                        let got = reader.get_assertions(&[key(0, "seed"), key(i, "x"), key(i, "y")]).unwrap();
                        assert_eq!(got[0], Some(yes(true)));
                        // Both entries of a write appear together or not at all.
                        assert_eq!(got[1].is_some(), got[2].is_some(), "half an entry at {i}");
                    }
                })
            })
            .collect();
        w.join().unwrap();
        readers.into_iter().for_each(|r| r.join().unwrap());
    });
    assert_eq!(Cache::open(&path).unwrap().assertion_rows().unwrap().len(), 1 + 2 * 199);
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

/// Run by `a_killed_writer_leaves_no_half_entry` in a child process: writes pairs until killed.
#[test]
#[ignore = "helper run in a child process"]
fn child_writer() {
    let Some(path) = std::env::var_os("VISPRED_TEST_CACHE") else { return };
    let c = Cache::open(Path::new(&path)).unwrap();
    for i in 0.. {
        let entries: Vec<_> = (0..50).map(|j| (key(i, &format!("t{j}")), yes(true))).collect();
        c.put_assertions(&entries).unwrap();
    }
}

#[test]
fn a_killed_writer_leaves_no_half_entry() {
    let path = temp("crash");
    drop(Cache::open(&path).unwrap());
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "child_writer", "--nocapture"])
        .env("VISPRED_TEST_CACHE", &path)
        .spawn()
        .unwrap();
    let c = Cache::open(&path).unwrap();
    // Bounded so that a writer that makes no progress fails the test below instead of hanging it.
    let give_up = Instant::now() + Duration::from_secs(20);
    while c.assertion_rows().unwrap().len() < 500 && Instant::now() < give_up {
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    drop(c);
    let c = Cache::open(&path).unwrap();
    let rows = c.assertion_rows().unwrap();
    assert!(rows.len() >= 500, "the writer made no progress");
    assert_eq!(rows.len() % 50, 0, "a transaction was half written: {} rows", rows.len());
    let conn = rusqlite::Connection::open(&path).unwrap();
    let check: String = conn.query_row("PRAGMA integrity_check", [], |r| r.get(0)).unwrap();
    assert_eq!(check, "ok");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn many_openers_of_a_new_cache_all_succeed() {
    // A sweep's workers open one new cache at the same moment; none may see "locked".
    for round in 0..5 {
        let path = temp(&format!("openers-{round}"));
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let barrier = std::sync::Arc::new(std::sync::Barrier::new(8));
        let handles: Vec<_> = (0..8)
            .map(|i| {
                let (path, barrier) = (path.clone(), barrier.clone());
                std::thread::spawn(move || {
                    barrier.wait();
                    let c = Cache::open(&path)?;
                    c.put_assertions(&[(key(i, "x"), yes(i % 2 == 0))])?;
                    Ok::<_, CacheError>(())
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap().unwrap();
        }
        let c = Cache::open(&path).unwrap();
        let keys: Vec<_> = (0..8).map(|i| key(i, "x")).collect();
        assert!(c.get_assertions(&keys).unwrap().iter().all(|a| a.is_some()));
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}

#[test]
fn views_are_distinct_keys_and_view_zero_is_the_plain_key() {
    let c = Cache::in_memory().unwrap();
    let again = AssertionKey { view: 1, ..key(1, "a") };
    c.put_assertions(&[(key(1, "a"), yes(true)), (again.clone(), CachedAnswer { answer: false, confidence: 0.7 })])
        .unwrap();
    let got = c.get_assertions(&[key(1, "a"), again, AssertionKey { view: 2, ..key(1, "a") }]).unwrap();
    assert_eq!(got, [Some(yes(true)), Some(CachedAnswer { answer: false, confidence: 0.7 }), None]);
}

#[test]
fn bad_confidences_are_refused_and_nothing_of_their_batch_is_stored() {
    let c = Cache::in_memory().unwrap();
    for bad in [f64::NAN, -0.1, 1.5, f64::INFINITY] {
        let batch = [(key(1, "ok"), yes(true)), (key(2, "bad"), CachedAnswer { answer: true, confidence: bad })];
        let e = c.put_assertions(&batch).unwrap_err();
        assert!(matches!(&e, CacheError::Confidence { text, .. } if text == "bad"), "{e}");
    }
    assert!(c.assertion_rows().unwrap().is_empty());
}

/// The version-1 schema, as the first cache files were written.
const V1: &str = "
CREATE TABLE assertion (
    namespace TEXT NOT NULL,
    state BLOB NOT NULL CHECK (length(state) = 32),
    crop_left INTEGER NOT NULL, crop_lower INTEGER NOT NULL,
    crop_right INTEGER NOT NULL, crop_upper INTEGER NOT NULL,
    text TEXT NOT NULL,
    answer INTEGER NOT NULL CHECK (answer IN (0, 1)),
    PRIMARY KEY (namespace, state, crop_left, crop_lower, crop_right, crop_upper, text)
) WITHOUT ROWID;
CREATE TABLE vlm_response (
    key BLOB PRIMARY KEY CHECK (length(key) = 32),
    provider TEXT NOT NULL, model TEXT NOT NULL, request TEXT NOT NULL, response TEXT NOT NULL
) WITHOUT ROWID;
PRAGMA user_version = 1;
";

#[test]
fn a_version_one_cache_migrates_in_place_with_certain_view_zero_answers() {
    let path = temp("migrate");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    {
        let conn = rusqlite::Connection::open(&path).unwrap();
        conn.execute_batch(V1).unwrap();
        for (i, answer) in [(1u32, 1i64), (2, 0)] {
            let k = key(i, "a");
            let c = k.crop;
            conn.execute(
                "INSERT INTO assertion VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                rusqlite::params![k.namespace, &k.state[..], c.left, c.lower, c.right, c.upper, k.text, answer],
            )
            .unwrap();
        }
        conn.execute(
            "INSERT INTO vlm_response VALUES (?1, 'p', 'm', '{}', 'r')",
            rusqlite::params![&ResponseKey::new("p", "m", "x", "y").0[..]],
        )
        .unwrap();
    }
    let c = Cache::open(&path).unwrap();
    assert_eq!(c.get_assertions(&[key(1, "a"), key(2, "a")]).unwrap(), [Some(yes(true)), Some(yes(false))]);
    assert_eq!(c.get_response(&ResponseKey::new("p", "m", "x", "y")).unwrap().unwrap().response, "r");
    c.put_assertions(&[(AssertionKey { view: 3, ..key(1, "a") }, CachedAnswer { answer: false, confidence: 0.6 })])
        .unwrap();
    drop(c);
    let conn = rusqlite::Connection::open(&path).unwrap();
    let v: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0)).unwrap();
    assert_eq!(v, SCHEMA_VERSION);
    drop(conn);
    // Opening again finds version 2 and changes nothing.
    let rows = Cache::open(&path).unwrap().assertion_rows().unwrap();
    assert_eq!(
        rows.iter().map(|r| (r.key.view, r.answer, r.confidence)).collect::<Vec<_>>(),
        [(0, true, 1.0), (3, false, 0.6), (0, false, 1.0)]
    );
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}
