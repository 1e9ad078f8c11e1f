//! End-to-end tests of `vispred sweep` and `vispred report`: a small grid on two workers fills
//! the results database with whole runs, a repeated sweep does no new work, a sweep killed
//! midway completes on rerun with no duplicate or partial rows, the report writes its tables,
//! and bad input (unknown key, environment or approach; an unwritable database) exits 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;

use common::temp_dir;

fn quick() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/quick.toml")
}

fn cmd(cache: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vispred"));
    c.args(args).env("VISPRED_CACHE_DIR", cache);
    c
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A small grid: Cover, two baselines that learn nothing (fast) and `ours` for one seed.
fn sweep_args<'a>(db: &'a str, runs: &'a str, approaches: &'a str, workers: &'a str) -> Vec<&'a str> {
    let cfg = Box::leak(quick().display().to_string().into_boxed_str());
    vec![
        "sweep",
        "--config",
        cfg,
        "--envs",
        "cover",
        "--approaches",
        approaches,
        "--seeds",
        "1,2",
        "--set",
        "experiment.num_tasks=3",
        "--set",
        "learn.iterations=1",
        "--workers",
        workers,
        "--db",
        db,
        "--runs",
        runs,
    ]
}

/// (runs, task rows, runs whose task rows differ from their num_tasks, duplicate keys).
fn db_counts(db: &Path) -> (i64, i64, i64, i64) {
    let c = rusqlite::Connection::open(db).unwrap();
    let q = |sql: &str| c.query_row(sql, [], |r| r.get::<_, i64>(0)).unwrap();
    (
        q("SELECT COUNT(*) FROM runs"),
        q("SELECT COUNT(*) FROM tasks"),
        q("SELECT COUNT(*) FROM runs r WHERE r.num_tasks != (SELECT COUNT(*) FROM tasks t WHERE t.run_id = r.id)"),
        q("SELECT COUNT(*) - COUNT(DISTINCT key) FROM runs"),
    )
}

#[test]
fn a_sweep_fills_the_database_once_and_the_report_reads_it() {
    let dir = temp_dir("sweep");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let runs = dir.join("runs");
    let (d, r) = (db.to_str().unwrap(), runs.to_str().unwrap());
    let o = cmd(&cache, &sweep_args(d, r, "no-invent,oracle", "2")).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("4 to run on 2 worker(s)"), "{}", text(&o));
    assert_eq!(db_counts(&db), (4, 12, 0, 0));
    // Each run's directory holds its log and its resolved config.
    let dirs: Vec<_> = std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(dirs.len(), 4);
    for d in &dirs {
        assert!(d.join("log.txt").is_file() && d.join("config.toml").is_file(), "{}", d.display());
    }

    // A repeated sweep does no new work.
    let o = cmd(&cache, &sweep_args(d, r, "no-invent,oracle", "2")).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("4 done, 0 to run"), "{}", text(&o));
    assert_eq!(db_counts(&db), (4, 12, 0, 0));

    let out = dir.join("report");
    let o = cmd(&cache, &["report", "--db", d, "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| cover | no-invent | 2 |") && md.contains("| cover | oracle | 2 |"), "{md}");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap().lines().count(), 5);
}

#[test]
fn a_sweep_killed_midway_completes_on_rerun_without_duplicates() {
    let dir = temp_dir("sweep-kill");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let runs = dir.join("runs");
    let (d, r) = (db.to_str().unwrap(), runs.to_str().unwrap());
    let args = sweep_args(d, r, "oracle,ours", "1");
    // Kill the sweep (and its `learn` child: one process group) once one run is stored.
    let mut c = cmd(&cache, &args);
    std::os::unix::process::CommandExt::process_group(&mut c, 0);
    let mut child = c.stdout(std::process::Stdio::null()).spawn().unwrap();
    let t0 = Instant::now();
    let stored = || db.is_file() && db_counts(&db).0 >= 1;
    while !stored() && t0.elapsed() < Duration::from_secs(600) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: signalling the process group this test started.
    unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
    let _ = child.wait();
    let (n, _, partial, dup) = db_counts(&db);
    assert!(n >= 1 && partial == 0 && dup == 0, "after the kill: {n} runs, {partial} partial, {dup} duplicates");

    let o = cmd(&cache, &args).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(db_counts(&db), (4, 12, 0, 0));
}

#[test]
fn bad_sweep_input_is_one_clear_error_with_exit_2() {
    let dir = temp_dir("sweep-bad");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let (d, r) = (db.to_str().unwrap(), dir.join("runs").display().to_string());
    let run = |args: &[&str]| cmd(&cache, args).output().unwrap();

    let o = run(&["sweep", "--db", d, "--runs", &r, "--envs", "kitchen"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("unknown environment `kitchen`"), "{}", text(&o));

    let o = run(&["sweep", "--db", d, "--runs", &r, "--approaches", "ours,magic"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("unknown approach `magic`"), "{}", text(&o));

    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[experiment]\nenvs = [\"cover\"]\n\n[learn]\niteratons = 2\n").unwrap();
    let o = run(&["sweep", "--config", bad.to_str().unwrap(), "--db", d, "--runs", &r]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains(&format!("{}:5", bad.display())) && text(&o).contains("iteratons"), "{}", text(&o));

    let o =
        run(&["sweep", "--config", bad.to_str().unwrap(), "--db", d, "--runs", &r, "--set", "experiment.seeds=\"x\""]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));

    // A database under a regular file cannot be created.
    let file = dir.join("plain");
    std::fs::write(&file, "").unwrap();
    let under = file.join("r.sqlite");
    let o = run(&[
        "sweep",
        "--envs",
        "cover",
        "--approaches",
        "oracle",
        "--seeds",
        "1",
        "--db",
        under.to_str().unwrap(),
        "--runs",
        &r,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("results database") && text(&o).contains("plain"), "{}", text(&o));

    let o = run(&["report", "--db", dir.join("none.sqlite").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no such results database"), "{}", text(&o));
}
