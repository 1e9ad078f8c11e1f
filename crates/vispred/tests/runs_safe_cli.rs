//! Nothing is overwritten or faked: a run directory holding a run is refused without
//! `--resume` or `--force`, and resuming a run of another environment is refused saying what
//! the run is; a replay cache miss is an error naming the question; a run's `config.toml`
//! holds the resolved values and runs it again; every run writes `log.txt`; `learn` ends with
//! what it learned; `sweep --dry-run` makes no database.

use std::path::Path;

mod common;

use common::{temp_dir, text, vispred};

const TINY: [&str; 6] = ["--num-tasks", "2", "--set", "learn.iterations=1", "--set", "env.num_train_tasks=2"];

fn learn(env: &str, out: &Path, cache: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["learn", "--env", env, "--out", out.to_str().unwrap()];
    args.extend(TINY);
    args.extend(extra);
    vispred(&args, cache)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn model_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "predicates"] {
        let Ok(entries) = std::fs::read_dir(dir.join("model").join(sub)) else { continue };
        for e in entries.flatten().filter(|e| e.path().is_file()) {
            out.push((format!("{sub}/{}", e.file_name().to_string_lossy()), std::fs::read(e.path()).unwrap()));
        }
    }
    out.sort();
    out
}

#[test]
fn a_run_directory_is_refused_resumed_only_as_itself_and_replaced_only_with_force() {
    let (cache, root) = (temp_dir("cache"), temp_dir("runs"));
    let run = root.join("blocks-run");
    let o = learn("blocks", &run, &cache, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let results = read(&run.join("results.json"));
    // Again into the same directory: refused, naming it and the run it holds; nothing changes.
    let o = learn("blocks", &run, &cache, &["--set", "plan.budget=4"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains(&run.display().to_string()) && t.contains("a blocks learn run (approach ours, seed 1)"), "{t}");
    assert!(t.contains("--resume") && t.contains("--force"), "{t}");
    assert_eq!(read(&run.join("results.json")), results, "a refused run leaves the old one as it was");
    // Resuming it as a run of another environment says what the run is.
    let o = learn("cover", &run, &cache, &["--resume"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("is a blocks learn run (approach ours, seed 1), not a cover learn run"), "{t}");
    assert!(!t.contains("has no skill"), "{t}");
    // --force replaces it.
    let o = learn("cover", &run, &cache, &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(read(&run.join("results.json")).contains("\"env\": \"cover\""));
    // A count out of its documented range is an error naming the flag and the range.
    let zero = root.join("zero");
    let o = vispred(&["learn", "--env", "cover", "--num-tasks", "0", "--out", zero.to_str().unwrap()], &cache);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("--num-tasks") && t.contains("1..=100000"), "{t}");
    // eval's run directories are kept the same way.
    let e = root.join("eval");
    let eval = |extra: &[&str]| {
        let mut a = vec!["eval", "--env", "cover", "--approach", "oracle", "--num-tasks", "1", "--out"];
        a.push(e.to_str().unwrap());
        a.extend(extra);
        vispred(&a, &cache)
    };
    assert_eq!(eval(&[]).status.code(), Some(0));
    let o = eval(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("a cover eval run (approach oracle, seed 1)"), "{}", text(&o));
    assert_eq!(eval(&["--force"]).status.code(), Some(0));
}

#[test]
fn a_replay_cache_miss_is_an_error_naming_the_question() {
    let (cache, out) = (temp_dir("cache"), temp_dir("replay"));
    let args =
        ["eval", "--env", "blocks", "--approach", "oracle", "--perception", "replay", "--num-tasks", "1", "--out"];
    let mut args = args.to_vec();
    let run = out.join("run");
    args.push(run.to_str().unwrap());
    let o = vispred(&args, &cache);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("--perception replay: `block") && t.contains("is not in the perception cache"), "{t}");
    assert!(!run.join("results.json").exists(), "no results of a run that could not perceive");
    // After a run that fills the cache, the replay answers everything.
    let fill = vispred(
        &[
            "eval",
            "--env",
            "blocks",
            "--approach",
            "oracle",
            "--num-tasks",
            "1",
            "--out",
            out.join("sim").to_str().unwrap(),
        ],
        &cache,
    );
    assert_eq!(fill.status.code(), Some(0), "{}", text(&fill));
    let o = vispred(&[&args[..], &["--force"]].concat(), &cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn config_toml_holds_resolved_values_and_reruns_the_run_and_every_run_logs() {
    let (cache, root) = (temp_dir("cache"), temp_dir("runs"));
    let first = root.join("first");
    let o = learn("cover", &first, &cache, &[]);
    let printed = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let config = read(&first.join("config.toml"));
    assert!(config.contains("learn.probes = 4  # default") && !config.contains("# learn.probes"), "{config}");
    assert!(
        config.contains("learn.iterations = 1  # --set") && config.contains("experiment.num_tasks = 2"),
        "{config}"
    );
    assert!(config.contains("[env.cover]") && config.contains("num_train_tasks = 2"), "{config}");
    // Its config alone runs the run again, to the same model.
    let again = root.join("again");
    let cfg = first.join("config.toml");
    let o = vispred(
        &["learn", "--env", "cover", "--config", cfg.to_str().unwrap(), "--out", again.to_str().unwrap()],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(!model_bytes(&first).is_empty());
    assert_eq!(model_bytes(&first), model_bytes(&again));
    // log.txt holds what was printed, and the library log.
    let log = read(&first.join("log.txt"));
    assert!(log.starts_with("$ vispred learn --env cover"), "{log}");
    for line in printed.lines().filter(|l| !l.trim().is_empty()) {
        assert!(log.contains(line), "log.txt lacks `{line}`:\n{log}");
    }
    assert!(log.contains("INFO"), "{log}");
    // learn ends with the model and why it stopped, under a table with a header and units.
    for needle in
        ["iter  solve %", "iter s  total s", "predicates (", "HLAs (", "stopped (", "given by the environment"]
    {
        assert!(printed.contains(needle), "`{needle}` missing:\n{printed}");
    }
    assert!(printed.lines().last().unwrap().starts_with("results: "), "{printed}");
    // An oracle run is not called a learned model.
    let o = learn("cover", &root.join("oracle"), &cache, &["--approach", "oracle"]);
    let t = text(&o);
    assert!(t.contains("oracle model") && !t.contains("learned model"), "{t}");
}

#[test]
fn a_dry_run_sweep_makes_no_database() {
    let root = temp_dir("sweep");
    let db = root.join("db").join("results.sqlite");
    let o = vispred(
        &[
            "sweep",
            "--dry-run",
            "--db",
            db.to_str().unwrap(),
            "--envs",
            "cover",
            "--seeds",
            "1",
            "--runs",
            root.join("runs").to_str().unwrap(),
        ],
        &root,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("vispred learn --env cover"), "{}", text(&o));
    assert!(!db.exists() && !db.parent().unwrap().exists(), "a dry run writes nothing");
}
