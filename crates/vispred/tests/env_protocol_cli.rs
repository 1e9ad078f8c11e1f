//! The environment protocol end to end (docs/env-protocol.md): a built-in world served by
//! `vispred envs serve` and learned through `--env-cmd` gives the model, byte for byte, that
//! the in-process world gives (the protocol's regression test); `envs describe` reads the
//! same through it; a broken environment ends a run with one `error:` line naming the method.

mod common;

use std::path::Path;

use common::{temp_dir, text, vispred};

fn serve(env: &str) -> String {
    format!("{} envs serve {env}", env!("CARGO_BIN_EXE_vispred"))
}

/// Every file of a model folder, by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Learns `env` at `seed` in process and through the protocol and compares the models.
fn same_model_through_the_protocol(env: &str, seeds: &[u64]) {
    for &seed in seeds {
        let dir = temp_dir(&format!("proto-{env}-{seed}"));
        let cache = dir.join("cache");
        let (inside, outside) = (dir.join("in"), dir.join("out"));
        let s = seed.to_string();
        let common = ["--seed", &s, "--num-tasks", "5"];
        let a = vispred(&[&["learn", "--env", env, "--out", inside.to_str().unwrap()], &common[..]].concat(), &cache);
        assert!(a.status.success(), "{}", text(&a));
        let cmd = serve(env);
        let b = vispred(
            &[&["learn", "--env-cmd", &cmd, "--out", outside.to_str().unwrap()], &common[..]].concat(),
            &dir.join("cache2"),
        );
        assert!(b.status.success(), "{}", text(&b));
        let (ma, mb) = (files(&inside.join("model")), files(&outside.join("model")));
        assert!(!ma.is_empty());
        for ((na, fa), (nb, fb)) in ma.iter().zip(&mb) {
            assert_eq!(na, nb, "{env} seed {seed}: the model folders hold different files");
            assert!(fa == fb, "{env} seed {seed}: {na} differs through the protocol");
        }
        assert_eq!(ma.len(), mb.len());
        let results = std::fs::read_to_string(outside.join("results.json")).unwrap();
        let ra: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(inside.join("results.json")).unwrap()).unwrap();
        let rb: serde_json::Value = serde_json::from_str(&results).unwrap();
        assert_eq!(ra["success_rate"], rb["success_rate"], "{env} seed {seed}");
        assert_eq!(ra["learning"]["interactions"], rb["learning"]["interactions"], "{env} seed {seed}");
        assert!(outside.join("env-stderr.log").exists(), "the child's stderr is kept in the run directory");
    }
}

#[test]
fn cover_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("cover", &[1, 2, 3]);
}

#[test]
fn cover_heavy_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("cover-heavy", &[1, 2, 3]);
}

#[test]
fn blocks_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("blocks", &[1, 2, 3]);
}

#[test]
fn coffee_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("coffee", &[1, 2, 3]);
}

#[test]
fn balance_learned_through_the_protocol_is_the_same_model() {
    same_model_through_the_protocol("balance", &[1, 2, 3]);
}

#[test]
fn describe_through_the_protocol_reads_what_the_world_says_of_itself() {
    let cache = temp_dir("proto-describe");
    for env in ["cover", "coffee"] {
        let inside = vispred(&["envs", "describe", env], &cache);
        let outside = vispred(&["envs", "describe", "--env-cmd", &serve(env)], &cache);
        assert!(outside.status.success(), "{}", text(&outside));
        assert_eq!(text(&inside), text(&outside), "{env}");
    }
}

/// A shell script standing for an environment.
fn fake(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
    format!("sh {}", path.display())
}

#[test]
fn a_broken_environment_ends_the_run_with_one_line_naming_the_method_and_field() {
    let dir = temp_dir("proto-broken");
    let cases = [
        ("junk", "read l; echo 'hello there'", "describe: its line is not JSON"),
        (
            "wrong-id",
            r#"read l; echo '{"jsonrpc":"2.0","id":9,"result":{}}'"#,
            "describe: id: the response is to request 9",
        ),
        ("exits", "read l; echo 'cannot load the scene' >&2; exit 4", "cannot load the scene"),
        (
            "no-types",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"result":{"protocol":1,"name":"x","skills":[],"goal_predicates":[]}}'"#,
            "describe: types: missing field `types`",
        ),
        (
            "keyword-predicate",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"result":{"protocol":1,"name":"x","types":[{"name":"thing"}],"skills":[],"goal_predicates":[],"initial_model":"(define (domain x) (:requirements :strips :typing) (:types thing) (:predicates (In ?a - thing)))"}}'"#,
            "describe: initial_model: predicate `In`: `In` is a reserved Starlark word",
        ),
        (
            "skill-spelling",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"result":{"protocol":1,"name":"x","types":[{"name":"thing"}],"skills":[{"name":"Pick","params":["thing"]}],"goal_predicates":[],"initial_model":"(define (domain x) (:requirements :strips :typing) (:types thing) (:predicates (P ?a - thing)) (:action pick :parameters (?a - thing) :precondition (and) :effect (and (P ?a))))"}}'"#,
            "describe: initial_model: action `pick` runs skill `pick`: write it `Pick`",
        ),
        (
            "version",
            r#"read l; echo '{"jsonrpc":"2.0","id":1,"error":{"code":-32001,"message":"I speak 2","data":{"field":"protocol"}}}'"#,
            "describe: protocol: it does not speak protocol version 1",
        ),
    ];
    for (name, body, want) in cases {
        let cmd = fake(&dir, name, body);
        let out = vispred(&["envs", "describe", "--env-cmd", &cmd], &dir.join("cache"));
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        let t = text(&out);
        let errors: Vec<&str> = t.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{name}: {t}");
        assert!(errors[0].contains(want), "{name}: {t}");
        assert!(errors[0].contains(&format!("environment `sh {}", dir.join(name).display())), "{name}: {t}");
    }
}

#[test]
fn a_hanging_environment_is_stopped_at_its_time_limit() {
    let dir = temp_dir("proto-hang");
    let cmd = fake(&dir, "hang", "read l; sleep 30");
    let out = vispred(&["envs", "describe", "--env-cmd", &cmd, "--set", "env.timeout_s=0.5"], &dir.join("cache"));
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("describe: no answer within 0.5 s (env.timeout_s)"), "{}", text(&out));
}

/// A Python wrapper around `vispred envs serve cover` that misbehaves as `mode` says:
/// `crash-once N` exits after N requests the first time only (a marker in its working
/// directory, the run directory, says it crashed before); `crash N` exits after N requests
/// unless `../ok` exists; `bad-handle` sends `execute` a handle the server cannot restore;
/// `no-perceive` renames `perceive` so that the server does not know it.
fn wrapper(dir: &Path) -> String {
    let path = dir.join("wrapper.py");
    let serve = env!("CARGO_BIN_EXE_vispred");
    std::fs::write(
        &path,
        format!(
            r#"import json, os, subprocess, sys
serve = ["{serve}", "envs", "serve", "cover"]
mode = sys.argv[1]
limit = int(sys.argv[2]) if len(sys.argv) > 2 else -1
if os.path.exists("../ok") or os.path.exists("crashed"):
    os.execv(serve[0], serve)
if mode == "crash-once":
    open("crashed", "w").close()
child = subprocess.Popen(serve, stdin=subprocess.PIPE)
for i, line in enumerate(sys.stdin.buffer):
    if mode.startswith("crash") and i >= limit:
        print("wrapper: giving up after", i, "requests", file=sys.stderr)
        os._exit(3)
    req = json.loads(line)
    if mode == "bad-handle" and req.get("method") == "execute":
        req["params"]["state"] = "not a handle"
    if mode == "no-perceive" and req.get("method") == "perceive":
        req["method"] = "perceive2"
    child.stdin.write((json.dumps(req) + "\n").encode())
    child.stdin.flush()
"#
        ),
    )
    .unwrap();
    format!("python3 {}", path.display())
}

fn learn_cover(cmd: Option<&str>, out: &Path, cache: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["learn", "--seed", "1", "--num-tasks", "5", "--out", out.to_str().unwrap()];
    match cmd {
        Some(c) => args.extend(["--env-cmd", c]),
        None => args.extend(["--env", "cover"]),
    }
    args.extend(extra);
    vispred(&args, cache)
}

#[test]
fn a_crashed_environment_is_restarted_once_and_the_model_is_the_same() {
    let dir = temp_dir("proto-restart");
    let reference = dir.join("in");
    assert!(learn_cover(None, &reference, &dir.join("c1"), &[]).status.success());
    let cmd = format!("{} crash-once 300", wrapper(&dir));
    let out = learn_cover(Some(&cmd), &dir.join("out"), &dir.join("c2"), &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(dir.join("out/crashed").exists(), "the wrapper did crash once");
    assert_eq!(files(&reference.join("model")), files(&dir.join("out/model")));
}

#[test]
fn a_run_whose_environment_keeps_failing_ends_with_its_error_and_resumes_from_its_checkpoint() {
    let dir = temp_dir("proto-resume");
    let reference = dir.join("runs/in");
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    assert!(learn_cover(None, &reference, &dir.join("c1"), &[]).status.success());
    let cmd = format!("{} crash 300", wrapper(&dir));
    let run = dir.join("runs/out");
    let out = learn_cover(Some(&cmd), &run, &dir.join("c2"), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let t = text(&out);
    let errors: Vec<&str> = t.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{t}");
    assert!(errors[0].contains("the environment process stopped"), "{t}");
    assert!(errors[0].contains("(its last stderr line: wrapper: giving up after 300 requests)"), "{t}");
    assert!(run.join("checkpoint.json").exists(), "the finished iterations are kept");
    // Fixed (`../ok` from the run directory), the run continues where it stopped.
    std::fs::write(dir.join("runs/ok"), "").unwrap();
    let again = learn_cover(Some(&cmd), &run, &dir.join("c2"), &["--resume"]);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(files(&reference.join("model")), files(&run.join("model")));
}

#[test]
fn a_handle_the_environment_cannot_restore_or_a_method_it_lacks_ends_the_run() {
    let dir = temp_dir("proto-refusals");
    for (mode, want) in [
        ("bad-handle", "execute: state: it cannot restore the state handle (error -32000"),
        ("no-perceive", "perceive: it does not offer this method (error -32601"),
    ] {
        let cmd = format!("{} {mode}", wrapper(&dir));
        let out = learn_cover(Some(&cmd), &dir.join(mode), &dir.join("cache"), &[]);
        assert_eq!(out.status.code(), Some(2), "{mode}: {}", text(&out));
        let t = text(&out);
        let errors: Vec<&str> = t.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{mode}: {t}");
        assert!(errors[0].contains(want), "{mode}: {t}");
    }
}

#[test]
fn eval_and_render_through_the_protocol_agree_with_the_built_in_world() {
    let dir = temp_dir("proto-eval");
    let cache = dir.join("cache");
    let learned = dir.join("learned");
    assert!(learn_cover(None, &learned, &cache, &[]).status.success());
    let model = learned.join("model");
    let cmd = serve("cover");
    let mut results = Vec::new();
    for (name, env) in [("in", vec!["--env", "cover"]), ("out", vec!["--env-cmd", &cmd])] {
        let out_dir = dir.join(format!("eval-{name}"));
        let mut args =
            vec!["eval", "--model", model.to_str().unwrap(), "--num-tasks", "8", "--out", out_dir.to_str().unwrap()];
        args.extend(&env);
        let out = vispred(&args, &cache);
        assert!(out.status.success(), "{}", text(&out));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap()).unwrap();
        let solved: Vec<_> =
            r["tasks"].as_array().unwrap().iter().map(|t| (t["solved"].clone(), t["skills"].clone())).collect();
        results.push((r["success_rate"].clone(), solved));
    }
    assert_eq!(results[0], results[1]);
    let (a, b) = (dir.join("a.png"), dir.join("b.png"));
    for (png, env) in [(&a, vec!["--env", "coffee"]), (&b, vec!["--env-cmd", &serve("coffee")])] {
        let mut args = vec!["render", "--task", "2", "--out", png.to_str().unwrap()];
        args.extend(&env);
        let out = vispred(&args, &cache);
        assert!(out.status.success(), "{}", text(&out));
    }
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "the same labelled image");
}

/// `python3 -m vispred_env.examples.jars` with the repository's SDK on the path.
fn jars(args: &[&str], cache: &Path) -> std::process::Output {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python");
    std::process::Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .env("VISPRED_CACHE_DIR", cache)
        .env("PYTHONPATH", python)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap()
}

#[test]
fn the_example_world_is_learned_offline_the_same_way_twice() {
    let dir = temp_dir("proto-jars");
    let cmd = "python3 -m vispred_env.examples.jars";
    let mut models = Vec::new();
    for run in ["a", "b"] {
        let out_dir = dir.join(run);
        let out = jars(
            &["learn", "--env-cmd", cmd, "--seed", "1", "--num-tasks", "20", "--out", out_dir.to_str().unwrap()],
            &dir.join(format!("cache-{run}")),
        );
        assert!(out.status.success(), "{}", text(&out));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap()).unwrap();
        assert!(r["success_rate"].as_f64().unwrap() >= 0.95, "{r}");
        let domain = std::fs::read_to_string(out_dir.join("model/domain.pddl")).unwrap();
        // What only the image shows (a closed lid) and what only a derived predicate says
        // (no item in the jar) are both in the learned PutIn.
        assert!(domain.contains("Open_jar"), "{domain}");
        assert!(domain.contains("(not (exists"), "{domain}");
        models.push(files(&out_dir.join("model")));
    }
    assert_eq!(models[0], models[1], "the same seed gives the same model");
}

#[test]
fn a_sweep_runs_an_external_world_from_its_config_and_the_report_shows_its_models() {
    let dir = temp_dir("proto-sweep");
    let config = dir.join("exp.toml");
    std::fs::write(
        &config,
        "[experiment]\nseeds = [1, 2]\nnum_tasks = 5\n\n[env]\ncommand = [\"python3\", \"-m\", \"vispred_env.examples.jars\"]\n",
    )
    .unwrap();
    let (runs, db, rep) = (dir.join("runs"), dir.join("results.db"), dir.join("report"));
    let (c, r, d, o) = (config.to_str().unwrap(), runs.to_str().unwrap(), db.to_str().unwrap(), rep.to_str().unwrap());
    let cache = dir.join("cache");
    let sweep = jars(&["sweep", "--config", c, "--runs", r, "--db", d], &cache);
    assert!(sweep.status.success(), "{}", text(&sweep));
    assert!(text(&sweep).contains("2 cells (1 environments"), "{}", text(&sweep));
    // Each run's config.toml names the command, so `--config` alone runs it again.
    let cell = std::fs::read_dir(&runs).unwrap().flatten().next().unwrap().path();
    let toml = std::fs::read_to_string(cell.join("config.toml")).unwrap();
    assert!(toml.contains("[env]\ncommand = \"python3 -m vispred_env.examples.jars\""), "{toml}");
    let report = jars(&["report", "--db", d, "--out", o], &cache);
    assert!(report.status.success(), "{}", text(&report));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("| jars | ours | 2 | 100.0 ± 0.0 |"), "{md}");
    let pages = std::fs::read_dir(rep.join("models"))
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "html"))
        .count();
    assert_eq!(pages, 2, "a model page per run of the external world: {}", text(&report));
}

#[test]
fn the_environment_runs_in_the_run_directory_and_never_sees_api_keys() {
    let dir = temp_dir("proto-secrets");
    // Logs its working directory and environment, then serves cover.
    let cmd = fake(&dir, "nosy", &format!("pwd >&2; env >&2; exec {} envs serve cover", env!("CARGO_BIN_EXE_vispred")));
    let run = dir.join("run");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(["learn", "--env-cmd", &cmd, "--seed", "1", "--num-tasks", "2", "--out", run.to_str().unwrap()])
        .env("VISPRED_CACHE_DIR", dir.join("cache"))
        .env("OPENAI_API_KEY", "sk-secret-test-value")
        .env("VISPRED_VLM_BASE_URL", "http://127.0.0.1:9")
        .env("VISPRED_HARMLESS", "kept")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let log = std::fs::read_to_string(run.join("env-stderr.log")).unwrap();
    assert!(log.contains(&std::fs::canonicalize(&run).unwrap().display().to_string()), "{log}");
    assert!(log.contains("VISPRED_HARMLESS=kept"), "{log}");
    assert!(!log.contains("sk-secret-test-value") && !log.contains("VISPRED_VLM_BASE_URL"), "{log}");
}

/// A world whose initial HLAs reach no goal — the counter of `python/tests/raw_env.py`, where
/// no HLA adds `Full` — gives no model a plan and so no failed plan: the loop used to stop at
/// once, having run no skill, with every test task failed. Walks from its training tasks
/// (docs/design.md §2.2) give the data that says what `Inc` does.
#[test]
fn a_world_whose_initial_model_plans_nothing_is_walked_and_learned() {
    let dir = temp_dir("proto-walk");
    let world = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/tests/raw_env.py");
    let cmd = format!("python3 {}", world.display());
    let learn = |name: &str, extra: &[&str]| {
        let out_dir = dir.join(name);
        let mut args = vec!["learn", "--env-cmd", &cmd, "--seed", "1", "--num-tasks", "10"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out_dir.to_str().unwrap()]);
        let out = vispred(&args, &dir.join(format!("cache-{name}")));
        assert!(out.status.success(), "{}", text(&out));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap()).unwrap();
        let trace = std::fs::read_to_string(out_dir.join("trace.jsonl")).unwrap();
        let walks: u64 = trace
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter_map(|e| e["walks"].as_u64())
            .sum();
        (r, walks)
    };
    let (stuck, walks) = learn("off", &["--set", "learn.walks=0"]);
    assert_eq!((stuck["learning"]["interactions"].as_u64(), walks), (Some(0), 0), "{stuck}");
    assert_eq!(stuck["success_rate"].as_f64(), Some(0.0), "{stuck}");
    let (walked, walks) = learn("on", &[]);
    assert!(walks > 0, "{walked}");
    assert_eq!(walked["success_rate"].as_f64(), Some(1.0), "{walked}");
}
