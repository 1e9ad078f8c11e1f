//! The SQLite cache: versioned schema, concurrent readers and writers, and no half-written
//! entries when a writer is killed mid-write.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use vispred_core::BBox;
use vispred_perception::{AssertionKey, Cache, CacheError, CachedResponse, ResponseKey, SCHEMA_VERSION};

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
    }
}

#[test]
fn answers_and_responses_round_trip_and_the_first_answer_wins() {
    let c = Cache::in_memory().unwrap();
    c.put_assertions(&[(key(1, "a"), true), (key(2, "a"), false)]).unwrap();
    c.put_assertions(&[(key(1, "a"), false)]).unwrap();
    assert_eq!(
        c.get_assertions(&[key(1, "a"), key(2, "a"), key(3, "a"), key(1, "b")]).unwrap(),
        [Some(true), Some(false), None, None]
    );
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
    writer.put_assertions(&[(key(0, "seed"), true)]).unwrap();
    std::thread::scope(|s| {
        let w = s.spawn(|| {
            for i in 1..200 {
                writer.put_assertions(&[(key(i, "x"), i % 2 == 0), (key(i, "y"), true)]).unwrap();
            }
        });
        let readers: Vec<_> = (0..3)
            .map(|_| {
                s.spawn(|| {
                    let reader = Cache::open(&path).unwrap();
                    for i in 1..200 {
                        let got = reader.get_assertions(&[key(0, "seed"), key(i, "x"), key(i, "y")]).unwrap();
                        assert_eq!(got[0], Some(true));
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
        let entries: Vec<_> = (0..50).map(|j| (key(i, &format!("t{j}")), true)).collect();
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
                    c.put_assertions(&[(key(i, "x"), i % 2 == 0)])?;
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
