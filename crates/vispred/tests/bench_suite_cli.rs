//! `vispred bench plan --suite`: a tiny suite run with vispred alone (no Fast Downward, no
//! network), its CSV and report, `--resume`, `--extract-from`, and the errors a bad suite file
//! gives (each naming the file and line).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{temp_dir, text};

/// Two rooms; `move` goes either way. A ball can be carried only if it starts in a room.
const DOMAIN: &str = "(define (domain rooms)
  (:requirements :strips :typing)
  (:types room)
  (:predicates (at ?r - room) (door ?a ?b - room))
  (:action move :parameters (?a ?b - room)
    :precondition (and (at ?a) (door ?a ?b))
    :effect (and (at ?b) (not (at ?a)))))";

const REACHABLE: &str = "(define (problem near) (:domain rooms)
  (:objects a b c - room)
  (:init (at a) (door a b) (door b c))
  (:goal (at c)))";

/// No door leads to c.
const UNREACHABLE: &str = "(define (problem far) (:domain rooms)
  (:objects a b c - room)
  (:init (at a) (door a b) (door b a))
  (:goal (at c)))";

fn vispred(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env_remove("VISPRED_BENCHMARKS")
        .output()
        .expect("run vispred")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A root with the rooms domain and its two problems, and a suite file listing them.
struct Fixture {
    dir: PathBuf,
    root: PathBuf,
    suite: PathBuf,
    out: PathBuf,
    csv: PathBuf,
}

fn fixture(name: &str, suite: &str) -> Fixture {
    let dir = temp_dir(name);
    let root = dir.join("root");
    std::fs::create_dir_all(root.join("rooms")).unwrap();
    std::fs::write(root.join("rooms/domain.pddl"), DOMAIN).unwrap();
    std::fs::write(root.join("rooms/p01.pddl"), REACHABLE).unwrap();
    std::fs::write(root.join("rooms/p02.pddl"), UNREACHABLE).unwrap();
    let suite_path = dir.join("suite.txt");
    std::fs::write(&suite_path, suite).unwrap();
    Fixture { out: dir.join("bench.md"), csv: dir.join("runs.csv"), dir, root, suite: suite_path }
}

const SUITE: &str = "# a tiny suite
rooms  rooms/domain.pddl  rooms/p01.pddl   # the easy one

rooms  rooms/domain.pddl  rooms/p02.pddl
";

/// Runs the fixture's suite with vispred alone and a 60 s timeout (unless `extra` has one).
fn run_suite(f: &Fixture, extra: &[&str]) -> Output {
    let mut args = vec![
        "bench",
        "plan",
        "--suite",
        s(&f.suite),
        "--root",
        s(&f.root),
        "--planners",
        "vispred",
        "--out",
        s(&f.out),
        "--csv",
        s(&f.csv),
    ];
    if !extra.contains(&"--timeout") {
        args.extend_from_slice(&["--timeout", "60"]);
    }
    args.extend_from_slice(extra);
    vispred(&args)
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn a_vispred_only_suite_writes_rows_and_a_report_section() {
    let f = fixture("suite", SUITE);
    let other = "<!-- bench:plan:start -->\nthe planner section\n<!-- bench:plan:end -->\n";
    std::fs::write(&f.out, format!("# Benchmarks\n\n{other}")).unwrap();
    let o = run_suite(&f, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    let rows = csv_rows(&f.csv);
    assert_eq!(rows[0][..6], ["group", "domain", "problem", "config", "planner", "solved"]);
    assert_eq!(rows.len(), 5, "header and 2 tasks x 2 configs: {rows:?}");
    let row = |problem: &str, config: &str| {
        rows.iter().find(|r| r[2] == format!("rooms/{problem}") && r[3] == config).unwrap().clone()
    };
    for config in ["sat", "opt"] {
        let easy = row("p01.pddl", config);
        assert_eq!((easy[4].as_str(), easy[5].as_str(), easy[9].as_str()), ("vispred", "true", "2"), "{easy:?}");
        assert!(!easy[7].is_empty(), "search time recorded: {easy:?}");
        let hard = row("p02.pddl", config);
        assert_eq!(hard[5], "false", "{hard:?}");
        assert_eq!(hard[10], "12", "{hard:?}");
        assert_eq!(hard[13], "proven unsolvable", "{hard:?}");
    }

    let md = std::fs::read_to_string(&f.out).unwrap();
    assert!(md.contains(other), "the other section stays: {md}");
    assert!(md.contains("<!-- bench:plan-suite:start -->") && md.contains("<!-- bench:plan-suite:end -->"), "{md}");
    assert!(md.contains("| rooms | 2 | 1 / - | - | - | 1 / - | - | - | the easy one |"), "{md}");
    assert!(md.contains("| **all** | 2 | 1 / - |"), "{md}");
    assert!(md.contains("- sat: not measured (Fast Downward was not run)"), "{md}");
    assert!(
        md.contains("Unsolved:") && md.contains("- opt rooms `rooms/p02.pddl`: vispred: proven unsolvable"),
        "{md}"
    );
    assert!(text(&o).contains(s(&f.csv)), "the CSV's path is printed: {}", text(&o));

    // A resumed run finds every row there and runs nothing.
    let again = run_suite(&f, &["--resume"]);
    assert_eq!(again.status.code(), Some(0), "{}", text(&again));
    assert!(!text(&again).contains("[1/4]"), "nothing re-run: {}", text(&again));
    assert_eq!(csv_rows(&f.csv).len(), 5);
    assert!(std::fs::read_to_string(&f.out).unwrap().contains("| rooms | 2 | 1 / - |"));

    // --section names the report's section, so suites can share one report.
    let named = run_suite(&f, &["--resume", "--section", "plan-suite-hard"]);
    assert_eq!(named.status.code(), Some(0), "{}", text(&named));
    let md = std::fs::read_to_string(&f.out).unwrap();
    assert!(
        md.contains("<!-- bench:plan-suite:start -->") && md.contains("<!-- bench:plan-suite-hard:start -->"),
        "{md}"
    );
    let bad = run_suite(&f, &["--resume", "--section", "no spaces"]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(text(&bad).contains("--section `no spaces`"), "{}", text(&bad));

    // Rows measured under another timeout are not mixed into the resumed run.
    let mixed = run_suite(&f, &["--resume", "--timeout", "30"]);
    assert_eq!(mixed.status.code(), Some(2), "{}", text(&mixed));
    assert!(text(&mixed).contains("measured with --timeout 60"), "{}", text(&mixed));
    let _ = std::fs::remove_dir_all(&f.dir);
}

#[test]
fn limit_and_configs_select_runs() {
    let f = fixture("limit", SUITE);
    let o = run_suite(&f, &["--limit", "1", "--configs", "sat"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rows = csv_rows(&f.csv);
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert_eq!((rows[1][2].as_str(), rows[1][3].as_str()), ("rooms/p01.pddl", "sat"));
    let md = std::fs::read_to_string(&f.out).unwrap();
    assert!(md.contains("| rooms | 1 | 1 / - | - | - | the easy one |"), "{md}");
    assert!(!md.contains("opt solved"), "{md}");

    // A fresh run (no --resume) keeps the previous CSV aside instead of overwriting it.
    let o = run_suite(&f, &["--limit", "1", "--configs", "opt"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let prev = PathBuf::from(format!("{}.prev", f.csv.display()));
    assert_eq!(csv_rows(&prev)[1][3], "sat");
    assert_eq!(csv_rows(&f.csv)[1][3], "opt");
    let _ = std::fs::remove_dir_all(&f.dir);
}

/// A toll road (cost 10) beside a two-leg detour (cost 1 each): a greedy search whose
/// heuristic sees unit costs takes the toll; one that sees the task's costs, the detour.
const ROADS: &str = "(define (domain roads)
  (:requirements :strips :typing :action-costs)
  (:types place)
  (:predicates (at ?p - place) (road ?a ?b - place) (highway ?a ?b - place))
  (:functions (total-cost) - number)
  (:action drive :parameters (?a ?b - place)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (at ?b) (not (at ?a)) (increase (total-cost) 1)))
  (:action toll :parameters (?a ?b - place)
    :precondition (and (at ?a) (highway ?a ?b))
    :effect (and (at ?b) (not (at ?a)) (increase (total-cost) 10))))";

const DETOUR: &str = "(define (problem detour) (:domain roads)
  (:objects a b c - place)
  (:init (at a) (road a b) (road b c) (highway a c) (= (total-cost) 0))
  (:goal (at c))
  (:metric minimize (total-cost)))";

#[test]
fn both_configurations_plan_with_the_tasks_costs_as_fast_downward_does() {
    let f = fixture("costs", "roads  roads/domain.pddl  roads/p01.pddl\n");
    std::fs::create_dir_all(f.root.join("roads")).unwrap();
    std::fs::write(f.root.join("roads/domain.pddl"), ROADS).unwrap();
    std::fs::write(f.root.join("roads/p01.pddl"), DETOUR).unwrap();
    let o = run_suite(&f, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rows = csv_rows(&f.csv);
    for config in ["sat", "opt"] {
        let row = rows.iter().find(|r| r[3] == config).unwrap_or_else(|| panic!("no {config} row: {rows:?}"));
        assert_eq!((row[5].as_str(), row[9].as_str()), ("true", "2"), "{config}: the detour, not the toll: {row:?}");
    }
    let md = std::fs::read_to_string(&f.out).unwrap();
    assert!(md.contains("`plan --search lazy-gbfs --heuristic ff --cost-type normal`"), "{md}");
    let _ = std::fs::remove_dir_all(&f.dir);
}

#[test]
fn a_missing_file_names_the_suite_line() {
    let f = fixture("missing", &format!("{SUITE}rooms rooms/domain.pddl rooms/p03.pddl\n"));
    let o = run_suite(&f, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains(&format!("{}:5: problem file `rooms/p03.pddl` not found", f.suite.display())), "{t}");
    assert!(!f.csv.exists(), "nothing ran");
}

#[test]
fn a_malformed_line_names_the_suite_line() {
    let f = fixture("malformed", "rooms rooms/p01.pddl\n");
    let o = run_suite(&f, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains(&format!("{}:1: expected `GROUP DOMAIN_FILE PROBLEM_FILE`, found 2 field(s)", f.suite.display())),
        "{t}"
    );
}

#[test]
fn a_repeated_task_and_a_missing_root_are_errors() {
    let f = fixture("repeat", &format!("{SUITE}other rooms/domain.pddl rooms/p01.pddl\n"));
    let t = text(&run_suite(&f, &[]));
    assert!(t.contains(&format!("{}:5: the same task as line 2", f.suite.display())), "{t}");

    let o = vispred(&["bench", "plan", "--suite", s(&f.suite), "--planners", "vispred", "--out", s(&f.out)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains(":2: `rooms/domain.pddl` is relative") && text(&o).contains("--root"), "{}", text(&o));
}

#[test]
fn extract_from_copies_the_listed_files_out_of_a_git_repository() {
    let f = fixture("extract", SUITE);
    let git = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(&f.root)
            .args(["-c", "user.name=t", "-c", "user.email=t@example.com"])
            .args(args)
            .output()
    };
    if !git(&["init", "-q"]).is_ok_and(|o| o.status.success()) {
        eprintln!("note: git is not available; extraction not tested");
        return;
    }
    assert!(git(&["add", "."]).unwrap().status.success());
    assert!(git(&["commit", "-q", "-m", "tasks"]).unwrap().status.success());
    let fresh = f.dir.join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    let o = vispred(&["bench", "plan", "--suite", s(&f.suite), "--root", s(&fresh), "--extract-from", s(&f.root)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("extracted 3 files"), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(fresh.join("rooms/p02.pddl")).unwrap(), UNREACHABLE);
    let _ = std::fs::remove_dir_all(&f.dir);
}

#[test]
fn help_explains_the_suite_format() {
    let t = text(&vispred(&["bench", "plan", "--help"]));
    assert!(t.contains("GROUP DOMAIN_FILE PROBLEM_FILE") && t.contains("VISPRED_BENCHMARKS"), "{t}");
}
