//! End-to-end tests of `vispred sweep` and `vispred report`: a small grid on two workers fills
//! the results database with whole runs, a repeated sweep does no new work, a sweep killed
//! midway completes on rerun with no duplicate or partial rows, the report writes its tables,
//! and bad input (unknown key, environment or approach; an unwritable database) exits 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

mod common;

use common::{temp_dir, text};

fn quick() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/quick.toml")
}

fn cmd(cache: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vispred"));
    c.args(args).env("VISPRED_CACHE_DIR", cache);
    c
}

/// A small grid: Cover, two baselines that learn nothing (fast) and `ours` for one seed.
fn sweep_args<'a>(db: &'a str, runs: &'a str, approaches: &'a str, workers: &'a str) -> Vec<&'a str> {
    seeds_args(db, runs, approaches, workers, "1,2")
}

fn seeds_args<'a>(db: &'a str, runs: &'a str, approaches: &'a str, workers: &'a str, seeds: &'a str) -> Vec<&'a str> {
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
        seeds,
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

    // MAPLE (a tiny schedule) joins the same database: its rows sit beside the others.
    let mut maple = seeds_args(d, r, "maple", "1", "1");
    for s in [
        "learn.train_tasks=20",
        "maple.cycles=2",
        "maple.episodes=4",
        "maple.fit_iters=40",
        "maple.batch=16",
        "maple.horizon=20",
    ] {
        maple.extend(["--set", s]);
    }
    let o = cmd(&cache, &maple).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(db_counts(&db), (5, 15, 0, 0));

    let out = dir.join("report");
    let o = cmd(&cache, &["report", "--db", d, "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| cover | no-invent | 2 |") && md.contains("| cover | oracle | 2 |"), "{md}");
    // MAPLE plans nothing: no budget used, no nodes.
    assert!(
        md.contains("| cover | maple | 1 |")
            && md.lines().any(|l| l.starts_with("| cover | maple | 1 |") && l.contains("| — | — |")),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap().lines().count(), 6);
    assert!(std::fs::read_to_string(out.join("success.svg")).unwrap().contains("maple"));
    assert!(!std::fs::read_to_string(out.join("budget_used.svg")).unwrap().contains("maple"));
    for fig in ["success", "budget_used"] {
        assert!(out.join(format!("{fig}.png")).is_file(), "{fig}.png");
        let svg = std::fs::read_to_string(out.join(format!("{fig}.svg"))).unwrap();
        assert!(svg.contains("environment") && svg.contains("cover") && svg.contains("oracle"), "{fig}.svg");
        assert!(md.contains(&format!("({fig}.png)")), "{md}");
    }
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
    let stored = || db.is_file() && db_counts(&db).0 >= 1;
    while !stored() {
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

    // The report draws learning curves and a page per learned model (ours).
    let out = dir.join("report");
    let o = cmd(&cache, &["report", "--db", d, "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let svg = std::fs::read_to_string(out.join("learning_cover.svg")).unwrap();
    for label in ["iteration", "failed plans", "selected predicates", "ours"] {
        assert!(svg.contains(label), "learning curve lacks {label}");
    }
    let pages: Vec<PathBuf> = std::fs::read_dir(out.join("models"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "html"))
        .collect();
    assert_eq!(pages.len(), 2, "one page per ours run: {pages:?}");
    for page in &pages {
        check_page(page);
    }
}

/// A model page is well-formed HTML whose images exist, shows the model's parts, and (where
/// Chromium is installed) loads in a headless browser.
fn check_page(page: &Path) {
    let html = std::fs::read_to_string(page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    for part in [
        "<h2>Predicates</h2>",
        "<h2>High-level actions</h2>",
        "(:action ",
        "Covers(",
        "is <b>true</b>",
        "is <b>false</b>",
    ] {
        assert!(html.contains(part), "{} lacks {part}", page.display());
    }
    // Every element but the void ones is closed, in order.
    let mut stack: Vec<String> = Vec::new();
    let mut rest = html.as_str();
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        let end = rest.find('>').expect("an unclosed tag");
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if tag.starts_with('!') {
            continue;
        }
        let name: String = tag.trim_start_matches('/').chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
        if ["meta", "img", "br", "link"].contains(&name.as_str()) {
            continue;
        }
        if tag.starts_with('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.as_str()),
                "{}: </{name}> closes the wrong element",
                page.display()
            );
        } else {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "{}: unclosed {stack:?}", page.display());
    let dir = page.parent().unwrap();
    for src in html.split("src=\"").skip(1).map(|s| &s[..s.find('"').unwrap()]) {
        assert!(dir.join(src).is_file(), "{src} is missing");
    }
    let chromium = Path::new("/usr/bin/chromium");
    if !chromium.is_file() {
        assert!(
            std::env::var_os("VISPRED_REQUIRE_BROWSER").is_none(),
            "VISPRED_REQUIRE_BROWSER is set but Chromium is missing"
        );
        eprintln!("note: Chromium is not installed; the page was checked as HTML only");
        return;
    }
    let profile = temp_dir("chromium-profile");
    let o = Command::new(chromium)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(dom.contains("High-level actions") && dom.contains("<img"), "Chromium did not render {}", page.display());
}

#[test]
fn a_slurm_sweep_dry_run_prints_the_array_and_merge_scripts() {
    let dir = temp_dir("sweep-slurm-dry");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let runs = dir.join("runs");
    let mut args = sweep_args(db.to_str().unwrap(), runs.to_str().unwrap(), "oracle", "1");
    args.extend(["--backend", "slurm", "--dry-run", "--sbatch-arg=--time=00:10:00"]);
    let o = cmd(&cache, &args).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    for part in [
        "#SBATCH --array=0,1",
        "#SBATCH --time=00:10:00",
        "--cell \"$SLURM_ARRAY_TASK_ID\"",
        "cell-\"$SLURM_ARRAY_TASK_ID\".sqlite",
        "report --db",
        "--merge",
        "--set experiment.num_tasks=3",
    ] {
        assert!(t.contains(part), "{part} missing from:\n{t}");
    }
    assert!(!db.exists() || db_counts(&db).0 == 0, "a dry run makes no run");
    assert!(!runs.join("slurm").exists(), "a dry run writes no script");
}

/// Needs a Slurm cluster (`scripts/slurm-single-node.sh` starts one on this machine; `.ci/run`
/// does so and sets VISPRED_REQUIRE_SLURM, so that there the test cannot be skipped).
#[test]
fn a_slurm_sweep_runs_a_two_run_array_and_merges_the_results() {
    let up = Command::new("sinfo").args(["-h", "-o", "%t"]).output().is_ok_and(|o| {
        o.status.success()
            && String::from_utf8_lossy(&o.stdout).lines().any(|l| ["idle", "mix", "alloc"].contains(&l.trim()))
    });
    if !up {
        assert!(
            std::env::var_os("VISPRED_REQUIRE_SLURM").is_none(),
            "VISPRED_REQUIRE_SLURM is set but no Slurm node is up"
        );
        eprintln!("note: no Slurm cluster here (scripts/slurm-single-node.sh starts one); skipped");
        return;
    }
    let dir = temp_dir("sweep-slurm");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let runs = dir.join("runs");
    let mut args = sweep_args(db.to_str().unwrap(), runs.to_str().unwrap(), "oracle", "1");
    args.extend(["--backend", "slurm"]);
    let o = cmd(&cache, &args).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("2 to submit"), "{}", text(&o));
    // The merge job runs after the array: wait until the queue no longer holds either job
    // (the cluster decides when), then look at what they left.
    let t = text(&o);
    let job_after = |marker: &str| -> String {
        let rest = &t[t.find(marker).unwrap_or_else(|| panic!("no `{marker}` in: {t}")) + marker.len()..];
        rest.chars().take_while(|c| c.is_ascii_digit()).collect()
    };
    let jobs = format!("{},{}", job_after("array job "), job_after("as job "));
    loop {
        let q = Command::new("squeue").args(["-h", "-j", &jobs, "-o", "%i"]).output().unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    assert_eq!(db_counts(&db), (2, 6, 0, 0));
    assert!(runs.join("slurm/cell-0.out").is_file() && runs.join("slurm/cell-1.out").is_file());
    // Submitting again finds nothing left to do.
    let o = cmd(&cache, &args).output().unwrap();
    assert!(text(&o).contains("2 done, 0 to submit"), "{}", text(&o));
}

#[test]
fn a_closed_standard_output_ends_the_process_quietly() {
    let dir = temp_dir("sweep-pipe");
    let db = dir.join("r.sqlite");
    // A dry run of 1 500 cells prints far more than a pipe holds.
    let mut child = cmd(&dir.join("cache"), &["sweep", "--seeds", "1..300", "--dry-run", "--db", db.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(141), "{err}");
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

#[test]
fn two_sweeps_on_one_database_split_the_work_and_run_each_cell_once() {
    let dir = temp_dir("sweep-two");
    let cache = dir.join("cache");
    let db = dir.join("r.sqlite");
    let runs = dir.join("runs");
    let (d, r) = (db.to_str().unwrap(), runs.to_str().unwrap());
    let args = seeds_args(d, r, "no-invent,oracle", "1", "1..4");
    // Both start before either has finished a cell.
    let spawn = || cmd(&cache, &args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let children = [spawn(), spawn()];
    let outs: Vec<Output> = children.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
    for o in &outs {
        assert_eq!(o.status.code(), Some(0), "{}", text(o));
    }
    assert_eq!(db_counts(&db), (8, 24, 0, 0));
    // Every cell's log shows one run of it, whichever sweep took it.
    let dirs: Vec<_> = std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(dirs.len(), 8);
    for d in &dirs {
        let log = std::fs::read_to_string(d.join("log.txt")).unwrap();
        assert_eq!(log.matches("$ vispred learn").count(), 1, "{}: {log}", d.display());
    }
}

#[test]
fn report_refuses_a_file_that_is_not_its_database_and_leaves_it_unchanged() {
    let dir = temp_dir("report-bad");
    let cache = dir.join("cache");
    let empty = dir.join("empty.sqlite");
    std::fs::write(&empty, "").unwrap();
    let o = cmd(&cache, &["report", "--db", empty.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not a results database (an empty file"), "{}", text(&o));
    assert_eq!(std::fs::metadata(&empty).unwrap().len(), 0, "report wrote into the empty file");

    let other = dir.join("other.sqlite");
    rusqlite::Connection::open(&other).unwrap().execute_batch("CREATE TABLE notes (body TEXT);").unwrap();
    let before = std::fs::read(&other).unwrap();
    for args in [
        vec!["report", "--db", other.to_str().unwrap()],
        vec!["sweep", "--envs", "cover", "--approaches", "oracle", "--seeds", "1", "--db", other.to_str().unwrap()],
    ] {
        let o = cmd(&cache, &args).current_dir(&dir).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains("not a vispred results database (tables notes)"), "{}", text(&o));
    }
    assert!(std::fs::read(&other).unwrap() == before, "another program's database was changed");
    let text_file = dir.join("notes.txt");
    std::fs::write(&text_file, "just some text that is long enough to not be a database header").unwrap();
    let o = cmd(&cache, &["report", "--db", text_file.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}
