//! End-to-end tests of the loop's robustness rules (docs/design.md §2 and §2.1) on seeds
//! where they decide: Balance seed 7, where the first selection gives TurnMachineOn a
//! precondition that blocks most training tasks (before blocker tests the loop stopped after
//! one iteration and the model solved no test task), and Blocks seed 7, where a wrongly added
//! colour precondition on Stack blocks the tasks. The runs write `stop_reason`, the trace
//! shows the blocker tests, and a run killed mid-way resumes to the same model bytes.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{temp_dir, text, vispred};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn learn(env: &str, seed: &str, out: &Path, cache: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["learn", "--env", env, "--seed", seed, "--num-tasks", "10", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    vispred(&args, cache)
}

/// The trace's events of kind `event`.
fn events(dir: &Path, event: &str) -> Vec<Value> {
    std::fs::read_to_string(dir.join("trace.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| e["event"] == event)
        .collect()
}

/// A blocker test that succeeded refuted the precondition, so learning went on past the
/// first iteration and the model plans for the test tasks.
fn assert_blockers_refuted(run: &Path, o: &Output) {
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    assert!(text(o).contains("stopped (no_failed_plans)"), "{}", text(o));
    let r = json(&run.join("results.json"));
    assert_eq!(r["learning"]["stop_reason"], "no_failed_plans");
    assert!(r["learning"]["iterations"].as_u64().unwrap() >= 2, "{}", r["learning"]);
    let tests: Vec<Value> = events(run, "probe").into_iter().filter(|p| p["blocking"] == true).collect();
    assert!(tests.iter().any(|t| t["outcome"] == "succeeded"), "no blocker test refuted its precondition: {tests:?}");
    assert!(tests.iter().all(|t| t["precondition"].is_string() && t["hla"].is_string()), "{tests:?}");
    let explored = events(run, "explored");
    assert!(explored.iter().any(|e| e["blockers_wrong"].as_u64() > Some(0)), "{explored:?}");
    assert!(r["success_rate"].as_f64().unwrap() >= 0.9, "success {}", r["success_rate"]);
}

#[test]
fn a_precondition_that_blocks_balance_tasks_is_tested_before_the_loop_stops() {
    let cache = temp_dir("c");
    let run = temp_dir("balance");
    let o = learn("balance", "7", &run, &cache, &[]);
    assert_blockers_refuted(&run, &o);
}

#[test]
fn a_wrongly_added_stack_precondition_in_blocks_is_tested_and_dropped() {
    let cache = temp_dir("c");
    let run = temp_dir("blocks");
    let o = learn("blocks", "7", &run, &cache, &[]);
    assert_blockers_refuted(&run, &o);
}

#[test]
fn without_blocker_tests_the_balance_run_stops_on_a_model_that_plans_for_few_tasks() {
    let cache = temp_dir("c");
    let run = temp_dir("off");
    let o = learn("balance", "7", &run, &cache, &["--set", "learn.blocker_tests=0"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r = json(&run.join("results.json"));
    assert_eq!(r["learning"]["iterations"].as_u64(), Some(1), "{}", r["learning"]);
    assert!(events(&run, "probe").iter().all(|p| p["blocking"] != true));
}

#[test]
fn a_balance_run_killed_after_its_blocker_tests_resumes_to_the_same_model() {
    let cache = temp_dir("c");
    let whole = temp_dir("whole");
    let o = learn("balance", "7", &whole, &cache, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let killed = temp_dir("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["learn", "--env", "balance", "--seed", "7", "--num-tasks", "10", "--out", killed.to_str().unwrap()])
        .env("VISPRED_CACHE_DIR", &cache)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once the checkpoint holds an exploration that ran blocker tests.
    let checkpoint = killed.join("checkpoint.json");
    let give_up = Instant::now() + Duration::from_secs(600);
    loop {
        let tested =
            std::fs::read_to_string(&checkpoint).ok().and_then(|t| serde_json::from_str::<Value>(&t).ok()).is_some_and(
                |c| c["blocker_tests"].as_array().is_some_and(|a| a.iter().any(|t| t != &Value::Array(vec![]))),
            );
        if tested || child.try_wait().unwrap().is_some() || Instant::now() > give_up {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    let o = learn("balance", "7", &killed, &cache, &["--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let model = |dir: &Path| {
        let m = dir.join("model");
        (std::fs::read(m.join("domain.pddl")).unwrap(), std::fs::read(m.join("model.json")).unwrap())
    };
    assert_eq!(model(&whole), model(&killed));
    let trace = |dir: &Path| std::fs::read_to_string(dir.join("trace.jsonl")).unwrap();
    assert_eq!(trace(&whole), trace(&killed));
    assert!(
        json(&whole.join("checkpoint.json"))["blocker_tests"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t != &Value::Array(vec![]))
    );
}
