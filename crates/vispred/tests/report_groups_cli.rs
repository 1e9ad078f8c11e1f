//! End-to-end test of the report's configurations: two sweeps into one database, one with
//! `--set learn.iterations=1`, are two rows of two seeds each, not one row of four; a run
//! stored again from a sweep that spelled its settings differently stays one run;
//! `--where` keeps one configuration and `--group-by` pools by a chosen key and says which
//! settings the pooled runs differ in.

use std::path::Path;

mod common;

use common::{CoverSweep, temp_dir, text, vispred};

/// A sweep of Cover without invented predicates (no learning: a second each) on seeds 1
/// and 2, one test task each, with `sets` added.
fn sweep(cache: &Path, db: &Path, runs: &Path, sets: &[&str]) {
    let args = CoverSweep { approaches: "no-invent", seeds: "1,2", num_tasks: 1, workers: 2, sets }.args(db, runs);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = vispred(&args, cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// The report's table rows (what it prints on standard output).
fn rows(cache: &Path, db: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = vec!["report", "--db", db.to_str().unwrap()];
    args.extend(extra);
    let o = vispred(&args, cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    String::from_utf8_lossy(&o.stdout).lines().filter(|l| l.starts_with("| cover |")).map(str::to_string).collect()
}

#[test]
fn two_configurations_in_one_database_are_two_rows_and_a_run_stored_twice_is_one() {
    let dir = temp_dir("report-groups");
    let (cache, db) = (dir.join("cache"), dir.join("r.sqlite"));
    sweep(&cache, &db, &dir.join("runs"), &[]);
    sweep(&cache, &db, &dir.join("runs"), &["learn.iterations=1"]);
    let table = rows(&cache, &db, &[]);
    assert_eq!(table.len(), 2, "one row per configuration: {table:#?}");
    assert!(table.iter().all(|r| r.contains("] | 2 |")), "two seeds each, not four pooled: {table:#?}");
    assert!(table.iter().any(|r| r.starts_with("| cover | no-invent [learn.iterations=1] | 2 |")), "{table:#?}");
    assert!(table.iter().any(|r| r.starts_with("| cover | no-invent [learn.iterations=3] | 2 |")), "{table:#?}");

    // The same runs again from a sweep that writes a default out (another sweep cell key,
    // the same run key) and runs elsewhere: they replace the stored ones.
    // (learn.probes is 4 by default: the results database's unit tests check it.)
    sweep(&cache, &db, &dir.join("runs-again"), &["learn.iterations=1", "learn.probes=4"]);
    let c = rusqlite::Connection::open(&db).unwrap();
    let n: i64 = c.query_row("SELECT COUNT(*) FROM runs", [], |r| r.get(0)).unwrap();
    assert_eq!(n, 4, "a run stored twice is one run");
    let again: i64 =
        c.query_row("SELECT COUNT(*) FROM runs WHERE run_dir LIKE '%runs-again%'", [], |r| r.get(0)).unwrap();
    assert_eq!(again, 2, "the last stored wins");
    let heads =
        |rs: &[String]| rs.iter().map(|r| r.split(" | ").take(4).collect::<Vec<_>>().join(" | ")).collect::<Vec<_>>();
    assert_eq!(heads(&rows(&cache, &db, &[])), heads(&table), "the same two rows of two seeds");

    // --where keeps one configuration; --group-by pools by a key and says what differs.
    let only = rows(&cache, &db, &["--where", "learn.iterations=1", "--where", "approach=no-invent"]);
    assert_eq!(only.len(), 1, "{only:#?}");
    assert!(only[0].starts_with("| cover | no-invent | 2 |"), "one configuration left: {only:#?}");
    let pooled = rows(&cache, &db, &["--group-by", "num_tasks"]);
    assert_eq!(pooled.len(), 1, "{pooled:#?}");
    assert!(
        pooled[0].starts_with(
            "| cover | no-invent [num_tasks=1; pools 2 configurations differing in learn.iterations] | 4 |"
        ),
        "{pooled:#?}"
    );
    let o = vispred(&["report", "--db", db.to_str().unwrap(), "--where", "learn.iteratons=1"], &cache);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("did you mean `learn.iterations`"), "{}", text(&o));

    // report.md lists the configurations, runs.csv each run's run key.
    let out = dir.join("report");
    let o = vispred(&["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap()], &cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("The runs hold 2 configurations") && md.contains("`learn.iterations=1`"), "{md}");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",run_key,configuration,"), "{csv}");
}

#[test]
fn eval_says_what_its_means_are_over_and_a_mean_of_no_solved_task_is_not_zero() {
    // Coffee without invented predicates solves no test task with resets, yet expands nodes on
    // each.
    let dir = temp_dir("eval-means");
    let out = dir.join("run");
    let args = [
        "eval",
        "--env",
        "coffee",
        "--approach",
        "no-invent",
        "--num-tasks",
        "2",
        "--set",
        "exec.mode=reset",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = vispred(&args, &dir.join("cache"));
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(stdout.contains("| mean nodes (solved) | mean nodes (all tasks) |"), "{stdout}");
    let row = stdout.lines().find(|l| l.starts_with("| coffee | no-invent |")).unwrap_or_else(|| panic!("{stdout}"));
    let cells: Vec<&str> = row.split(" | ").collect();
    assert_eq!(cells[4], "0/2", "{row}");
    assert_eq!(cells[7], "—", "no solved task: no mean over solved tasks, not 0.0: {row}");
    assert!(cells[8].parse::<f64>().unwrap() > 0.0, "the mean over all tasks counts their nodes: {row}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert!(results["mean_nodes_solved"].is_null() && results["mean_time_s_solved"].is_null(), "{results}");
    let per_task: Vec<f64> =
        results["tasks"].as_array().unwrap().iter().map(|t| t["nodes"].as_f64().unwrap()).collect();
    let all = results["mean_nodes_all"].as_f64().unwrap();
    assert_eq!(all, per_task.iter().sum::<f64>() / per_task.len() as f64);
    assert!(results["averaged_over"].as_str().unwrap().contains("*_solved: the solved test tasks"), "{results}");
    assert!(results.get("mean_nodes").is_none(), "no field leaves its average unnamed");
}
