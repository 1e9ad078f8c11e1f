//! End-to-end tests of `vispred learn` and `vispred eval --model`: a small learning run on
//! Cover writes a model that plans, evaluates and exports; two runs give the same model byte
//! for byte; a run killed with SIGKILL resumes to the same model and trace; bad input is one
//! clear line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;

use common::{temp_dir, text, vispred};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// Every file of a model folder, by relative path, with its bytes.
fn model_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "predicates"] {
        let d = dir.join(sub);
        let mut names: Vec<PathBuf> =
            std::fs::read_dir(&d).unwrap().flatten().map(|e| e.path()).filter(|p| p.is_file()).collect();
        names.sort();
        for p in names {
            out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
        }
    }
    out
}

fn learn(env: &str, out: &Path, cache: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["learn", "--env", env, "--num-tasks", "10", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    vispred(&args, cache)
}

#[test]
fn learn_on_cover_writes_a_model_that_plans_and_is_deterministic() {
    let cache = temp_dir("c");
    let run = temp_dir("run");
    let o = learn("cover", &run, &cache, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    // The iteration table: a header, then a row per iteration.
    assert!(t.contains("iter  solve %") && t.lines().any(|l| l.trim_start().starts_with("1 ")), "{t}");
    assert!(String::from_utf8_lossy(&o.stdout).lines().last().unwrap().starts_with("results: "));
    let r = json(&run.join("results.json"));
    for key in ["env", "approach", "seed", "success_rate", "num_tasks", "tasks", "model"] {
        assert!(!r[key].is_null(), "results.json lacks {key}");
    }
    for key in ["iterations", "interactions", "wall_s", "vlm_requests"] {
        assert!(!r["learning"][key].is_null(), "results.json lacks learning.{key}");
    }
    assert!(r["learning"]["interactions"].as_u64().unwrap() > 0);
    assert_eq!(r["num_tasks"].as_u64(), Some(10));
    let model = run.join("model");
    for f in ["domain.pddl", "model.json"] {
        assert!(model.join(f).exists(), "{f}");
    }
    let m = json(&model.join("model.json"));
    let preds = m["predicates"].as_array().unwrap();
    assert!(preds.iter().any(|p| p["kind"] == "given" && p["name"] == "Covers"));
    assert!(preds.iter().all(|p| !p["origin"].is_null() && !p["iteration"].is_null()));
    for p in preds.iter().filter(|p| !p["program"].is_null()) {
        assert!(model.join("predicates").join(p["program"].as_str().unwrap()).exists());
    }
    let curve = json(&run.join("learning_curve.json"));
    assert!(curve.as_array().unwrap().len() >= 2);
    assert!(std::fs::read_to_string(run.join("learning_curve.csv")).unwrap().starts_with("iteration,"));
    // The saved model evaluates, and its exported problems plan with `vispred plan`.
    let ev = temp_dir("ev");
    let exported = temp_dir("problems");
    let o = vispred(
        &[
            "eval",
            "--env",
            "cover",
            "--model",
            model.to_str().unwrap(),
            "--num-tasks",
            "10",
            "--export-problems",
            exported.to_str().unwrap(),
            "--out",
            ev.to_str().unwrap(),
        ],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(json(&ev.join("results.json"))["success_rate"], r["success_rate"], "eval --model gives learn's result");
    let o = vispred(
        &["plan", exported.join("domain.pddl").to_str().unwrap(), exported.join("task-000.pddl").to_str().unwrap()],
        &cache,
    );
    assert!(matches!(o.status.code(), Some(0) | Some(12)), "{}", text(&o));
    // The same seed and settings give the same model, byte for byte.
    let again = temp_dir("again");
    let o = learn("cover", &again, &cache, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(model_files(&model), model_files(&again.join("model")));
}

#[test]
fn a_run_killed_with_sigkill_resumes_to_the_same_model() {
    let cache = temp_dir("c");
    let whole = temp_dir("whole");
    let settings = ["--set", "learn.iterations=4"];
    let o = learn("blocks", &whole, &cache, &settings);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let killed = temp_dir("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["learn", "--env", "blocks", "--num-tasks", "10", "--out", killed.to_str().unwrap()])
        .args(settings)
        .env("VISPRED_CACHE_DIR", &cache)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once the checkpoint holds the first learning iteration.
    let checkpoint = killed.join("checkpoint.json");
    let give_up = Instant::now() + Duration::from_secs(600);
    loop {
        let done = std::fs::read_to_string(&checkpoint)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .is_some_and(|c| c["curve"].as_array().is_some_and(|a| a.len() >= 2));
        if done || child.try_wait().unwrap().is_some() || Instant::now() > give_up {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    // Every file the run left is whole: the checkpoint parses.
    let c = json(&checkpoint);
    assert!(!c["done"].as_bool().unwrap_or(true) || c["curve"].as_array().unwrap().len() >= 2);
    let o = learn("blocks", &killed, &cache, &["--set", "learn.iterations=4", "--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(model_files(&whole.join("model")), model_files(&killed.join("model")));
    assert_eq!(json(&whole.join("results.json"))["success_rate"], json(&killed.join("results.json"))["success_rate"]);
    // The trace continues after the last finished iteration: the same events as the run
    // that was not interrupted, each once.
    let trace = |dir: &Path| std::fs::read_to_string(dir.join("trace.jsonl")).unwrap();
    assert_eq!(trace(&whole), trace(&killed));
    assert_eq!(trace(&whole).matches("\"event\":\"stopped\"").count(), 1);
    // The whole run probed a dropped precondition; resuming it from its finished record
    // replays every exploration, probes included, to the same model.
    let probes = json(&whole.join("checkpoint.json"))["probes"].clone();
    assert!(probes.as_array().unwrap().iter().any(|p| !p.as_array().unwrap().is_empty()), "{probes}");
    let model = model_files(&whole.join("model"));
    let before = trace(&whole);
    let o = learn("blocks", &whole, &cache, &["--set", "learn.iterations=4", "--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(model, model_files(&whole.join("model")));
    assert_eq!(before, trace(&whole), "a finished run's trace stays as it was");
}

#[test]
fn learn_refuses_bad_input_with_one_line() {
    let cache = temp_dir("c");
    let run = temp_dir("run");
    let bad = |args: &[&str], needle: &str| {
        let o = vispred(args, &cache);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(needle) && !err.contains("panicked"), "`{needle}` not in {err}");
    };
    bad(&["learn", "--env", "kitchen"], "kitchen");
    bad(&["learn", "--env", "cover", "--set", "learn.speed=3"], "unknown setting `learn.speed`");
    bad(&["learn", "--env", "cover", "--set", "learn.iterations=0"], "learn.iterations");
    bad(&["learn", "--env", "cover", "--set", "learn.support=-1"], "`learn.support` must be a number in [0, 1000000]");
    bad(&["learn", "--env", "cover", "--set", "learn.relaxed_exploration=yes"], "`true` or `false`");
    bad(&["learn", "--env", "cover", "--set", "learn.extra_param_weight=inf"], "learn.extra_param_weight");
    bad(&["learn", "--env", "cover", "--set", "learn.probes=-1"], "`learn.probes` must be a whole number in 0..=10000");
    bad(&["learn", "--env", "cover", "--approach", "magic"], "magic");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("checkpoint.json"), "{ not json").unwrap();
    bad(
        &["learn", "--env", "cover", "--out", run.to_str().unwrap(), "--resume"],
        "checkpoint.json: not a learning checkpoint",
    );
    bad(&["eval", "--env", "cover", "--model", "/nonexistent/model"], "/nonexistent/model/domain.pddl");
}
