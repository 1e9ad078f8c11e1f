//! End-to-end test of the report's seed distribution: runs record why their learning stopped
//! (`results.json`'s `learning.stop_reason`, a column of the results database), and
//! `vispred report` lists each environment × approach's worst seeds with it and draws every
//! seed's success as a strip, also from a database written before the column (and the run
//! keys) existed.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{CoverSweep, temp_dir, text};

fn vispred(cache: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vispred")).args(args).env("VISPRED_CACHE_DIR", cache).output().unwrap()
}

/// A sweep of Cover with ours and oracle on seeds 1 and 2, one test task each.
fn sweep(cache: &Path, db: &Path, runs: &Path) {
    let sweep =
        CoverSweep { approaches: "ours,oracle", seeds: "1,2", num_tasks: 1, workers: 1, sets: &["learn.iterations=1"] };
    let args = sweep.args(db, runs);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = vispred(cache, &args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// The run directory of `approach` on `seed` in a sweep's runs folder.
fn run_dir(runs: &Path, approach: &str, seed: u64) -> PathBuf {
    let prefix = format!("cover-{approach}-s{seed}-");
    std::fs::read_dir(runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(&prefix))
        .unwrap_or_else(|| panic!("no run directory {prefix}* in {}", runs.display()))
}

fn results(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

/// The report of `db` in `out`: its `report.md`.
fn report(cache: &Path, db: &Path, out: &Path) -> String {
    let o = vispred(cache, &["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::read_to_string(out.join("report.md")).unwrap()
}

/// The seeds table's row of `approach` on Cover.
fn seeds_row<'a>(md: &'a str, approach: &str) -> &'a str {
    let seeds = &md[md.find("## Seeds").expect("a seeds section")..];
    seeds.lines().find(|l| l.starts_with(&format!("| cover | {approach} |"))).unwrap_or_else(|| panic!("{md}"))
}

#[test]
fn the_report_lists_the_worst_seeds_with_their_stop_reasons_and_draws_every_seed() {
    let dir = temp_dir("report-seeds");
    let (cache, runs) = (dir.join("cache"), dir.join("runs"));
    sweep(&cache, &dir.join("first.sqlite"), &runs);
    let ours2 = run_dir(&runs, "ours", 2);
    let reason = results(&ours2)["learning"]["stop_reason"].as_str().map(str::to_string).unwrap();
    assert!(!reason.is_empty() && reason.chars().all(|c| c.is_ascii_lowercase() || c == '_'), "{reason}");
    assert!(results(&run_dir(&runs, "oracle", 1))["learning"]["stop_reason"].is_null(), "oracle runs no loop");

    // Seed 2 of ours made to fail its test task, then stored (a sweep on a new database
    // stores the finished runs it finds without running them again).
    let mut r = results(&ours2);
    r["success_rate"] = 0.0.into();
    r["solved"] = 0.into();
    std::fs::write(ours2.join("results.json"), serde_json::to_string_pretty(&r).unwrap()).unwrap();
    let db = dir.join("r.sqlite");
    sweep(&cache, &db, &runs);

    let out = dir.join("report");
    let md = report(&cache, &db, &out);
    let row = seeds_row(&md, "ours");
    assert!(row.starts_with("| cover | ours | 2 | 1 |"), "{row}");
    assert!(row.ends_with(&format!("| seed 2: 0.0 % ({reason}) |")), "{row}");
    assert!(seeds_row(&md, "oracle").contains("| — × 2 | none (every seed at "), "{md}");
    assert!(md.contains("(success_seeds.png)"), "{md}");
    let svg = std::fs::read_to_string(out.join("success_seeds.svg")).unwrap();
    assert_eq!(svg.matches("<circle").count(), 2 * 4, "a dot (fill and outline) per run");
    assert!(out.join("success_seeds.png").is_file());
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",stop_reason") && csv.contains(&reason), "{csv}");

    // A database from before the column: its runs read as having no stop reason.
    let old = dir.join("old.sqlite");
    rusqlite::Connection::open(&db).unwrap().execute("VACUUM INTO ?1", [old.to_str().unwrap()]).unwrap();
    let c = rusqlite::Connection::open(&old).unwrap();
    c.execute_batch(
        "DROP INDEX runs_identity; ALTER TABLE runs DROP COLUMN run_key; ALTER TABLE runs DROP COLUMN run_settings;
         ALTER TABLE runs DROP COLUMN mean_nodes_all; ALTER TABLE runs DROP COLUMN mean_time_s_all;
         ALTER TABLE runs DROP COLUMN stop_reason; ALTER TABLE runs DROP COLUMN exec_mode;
         ALTER TABLE runs DROP COLUMN mean_skills; ALTER TABLE runs DROP COLUMN mean_replans;
         ALTER TABLE runs DROP COLUMN mean_mismatches; ALTER TABLE runs DROP COLUMN questions_per_solved;
         ALTER TABLE runs DROP COLUMN mean_reasks; ALTER TABLE tasks DROP COLUMN replans;
         ALTER TABLE tasks DROP COLUMN mismatches; ALTER TABLE tasks DROP COLUMN questions;
         ALTER TABLE tasks DROP COLUMN reasks; PRAGMA user_version = 2;",
    )
    .unwrap();
    drop(c);
    let md = report(&cache, &old, &dir.join("old-report"));
    assert!(md.lines().any(|l| l.starts_with("| cover | ours | 2 | 50.0 ± 50.0 |")), "{md}");
    assert!(seeds_row(&md, "ours").ends_with("| — × 2 | seed 2: 0.0 % (—) |"), "{md}");
}
