//! End-to-end tests of the environment commands: `envs`, `render`, `predicate eval`, `eval`.

use std::path::Path;
use std::process::Output;

mod common;

use common::{temp_dir, vispred};
use serde_json::Value;

fn out(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit code 2 with one clear line on stderr.
fn assert_bad(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "{}{}", out(o), err(o));
    assert_eq!(err(o).lines().count(), 1, "{}", err(o));
    assert!(err(o).contains(needle) && !err(o).contains("panicked"), "`{needle}` not in {}", err(o));
}

#[test]
fn envs_list_and_describe() {
    let cache = temp_dir("c");
    let o = vispred(&["envs", "list"], &cache);
    assert_eq!(o.status.code(), Some(0));
    for name in ["cover", "cover-heavy", "blocks", "coffee", "balance"] {
        assert!(out(&o).lines().any(|l| l.starts_with(name)), "{name} missing:\n{}", out(&o));
    }
    let o = vispred(&["envs", "describe", "cover-heavy"], &cache);
    let t = out(&o);
    assert!(t.contains("[is_heavy]"), "hidden features are marked: {t}");
    assert!(t.contains("Pick(block)") && t.contains("env.heavy_prob"), "{t}");
    let o = vispred(&["envs", "describe", "blocks", "--set", "env.test_objects=[10,12]"], &cache);
    assert!(
        out(&o).contains("env.test_objects = [10, 12]") || out(&o).contains("env.test_objects = [10,12]"),
        "{}",
        out(&o)
    );
    assert_bad(&vispred(&["envs", "describe", "kitchen"], &cache), "unknown environment `kitchen`");
}

#[test]
fn render_writes_a_png_of_the_specified_size() {
    let cache = temp_dir("c");
    let dir = temp_dir("render");
    for (env, w) in [("cover", 800u32), ("coffee", 1200)] {
        let path = dir.join(format!("{env}.png"));
        let o = vispred(&["render", "--env", env, "--task", "2", "--out", path.to_str().unwrap()], &cache);
        assert_eq!(o.status.code(), Some(0), "{}", err(&o));
        let img = std::fs::read(&path).unwrap();
        assert_eq!(&img[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR: width and height, big-endian, at bytes 16..24.
        let width = u32::from_be_bytes(img[16..20].try_into().unwrap());
        let height = u32::from_be_bytes(img[20..24].try_into().unwrap());
        assert_eq!((width, height), (w, 900));
    }
    let p = dir.join("x.png");
    let p = p.to_str().unwrap();
    assert_bad(
        &vispred(&["render", "--env", "blocks", "--task", "50", "--out", p], &cache),
        "--task 50 is out of range",
    );
    assert_bad(&vispred(&["render", "--env", "blocks", "--set", "env.colour=1", "--out", p], &cache), "env.colour");
    assert_bad(
        &vispred(&["render", "--env", "blocks", "--set", "env.test_objects=[x]", "--out", p], &cache),
        "env.test_objects",
    );
    assert_bad(&vispred(&["render", "--env", "blocks", "--set", "plan.budget=0", "--out", p], &cache), "plan.budget");
    assert_bad(&vispred(&["render", "--env", "blocks", "--set", "nokey", "--out", p], &cache), "expected KEY=VALUE");
}

const IS_GREEN: &str = r#"# IsGreen(?b: block) — the block is green
from typing import Sequence
def holds(state: State, objects: Sequence[Object]) -> bool:
    block, = objects
    return state.evaluate_simple_assertion(f"{block.id_name} is green", state.crop_to_objects([block]))
"#;

#[test]
fn predicate_eval_prints_atoms_assertions_and_answers() {
    let cache = temp_dir("c");
    let dir = temp_dir("prog");
    let prog = dir.join("IsGreen.star");
    std::fs::write(&prog, IS_GREEN).unwrap();
    let mut greens = 0;
    for task in ["0", "1", "2"] {
        let o = vispred(&["predicate", "eval", prog.to_str().unwrap(), "--env", "cover-heavy", "--task", task], &cache);
        assert_eq!(o.status.code(), Some(0), "{}", err(&o));
        let t = out(&o);
        assert!(t.contains("assertions asked (3, 1 request(s) to simulated perception"), "{t}");
        assert!(t.contains("\"block0 is green\"") && (t.contains("-> true") || t.contains("-> false")), "{t}");
        greens += t.lines().filter(|l| l.trim_start().starts_with("(IsGreen")).count();
    }
    assert!((1..9).contains(&greens), "light blocks are green, heavy ones are not: {greens} of 9");
    // Replay answers from the cache only.
    let o = vispred(
        &["predicate", "eval", prog.to_str().unwrap(), "--env", "cover-heavy", "--task", "0", "--perception", "replay"],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    assert!(out(&o).contains("(cached)"));
    let fresh = temp_dir("fresh");
    let o = vispred(
        &["predicate", "eval", prog.to_str().unwrap(), "--env", "cover-heavy", "--perception", "replay"],
        &fresh,
    );
    assert_eq!(o.status.code(), Some(1), "a replay miss is an error per assertion");
    assert!(out(&o).contains("errors"), "{}", out(&o));
}

#[test]
fn predicate_eval_contains_hostile_programs_and_refuses_bad_ones() {
    let cache = temp_dir("c");
    let dir = temp_dir("hostile");
    let bomb = dir.join("Bomb.star");
    std::fs::write(
        &bomb,
        "# Bomb(?b: block) — too big\ndef holds(state, objects):\n    xs = [0] * 2000000000\n    return len(xs) > 0\n",
    )
    .unwrap();
    let o = vispred(&["predicate", "eval", bomb.to_str().unwrap(), "--env", "blocks"], &cache);
    assert_eq!(o.status.code(), Some(1), "{}{}", out(&o), err(&o));
    assert!(out(&o).contains("memory exhausted (worker address-space limit"), "{}", out(&o));
    let bad = dir.join("Broken.star");
    std::fs::write(&bad, "# Broken(?b: block) — broken\ndef holds(state, objects):\n    while True:\n        pass\n")
        .unwrap();
    // A program with several problems lists them all, each with its line and column.
    let o = vispred(&["predicate", "eval", bad.to_str().unwrap(), "--env", "blocks"], &cache);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("Broken.star:3:5:") && err(&o).contains("`while` is not supported"), "{}", err(&o));
    let wrong_type = dir.join("Odd.star");
    std::fs::write(&wrong_type, "# Odd(?b: plate) — odd\ndef holds(state, objects):\n    return True\n").unwrap();
    assert_bad(&vispred(&["predicate", "eval", wrong_type.to_str().unwrap(), "--env", "blocks"], &cache), "plate");
    assert_bad(
        &vispred(&["predicate", "eval", "/nonexistent/P.star", "--env", "blocks"], &cache),
        "/nonexistent/P.star",
    );
}

fn results(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

#[test]
fn eval_oracle_and_no_invent_write_results() {
    let cache = temp_dir("c");
    let run = temp_dir("run");
    let o = vispred(
        &[
            "eval",
            "--env",
            "blocks",
            "--approach",
            "oracle",
            "--perception",
            "truth",
            "--num-tasks",
            "10",
            "--out",
            run.to_str().unwrap(),
        ],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    assert!(out(&o).lines().last().unwrap().starts_with("results: "));
    let r = results(&run);
    assert_eq!(r["success_rate"].as_f64(), Some(1.0));
    assert_eq!(r["num_tasks"].as_u64(), Some(10));
    for key in ["env", "approach", "seed", "tasks"] {
        assert!(!r[key].is_null(), "{key}");
    }
    for key in ["solved", "plans_tried", "nodes", "time_s"] {
        assert!(!r["tasks"][0][key].is_null(), "tasks[].{key}");
    }
    assert!(run.join("model/domain.pddl").exists());
    let run2 = temp_dir("run2");
    let o = vispred(
        &["eval", "--env", "blocks", "--approach", "no-invent", "--num-tasks", "10", "--out", run2.to_str().unwrap()],
        &cache,
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    assert!(results(&run2)["success_rate"].as_f64().unwrap() < 0.6, "no-invent is far weaker");
    assert_bad(
        &vispred(&["eval", "--env", "blocks", "--approach", "oracle", "--set", "plan.heuristic=nope"], &cache),
        "unknown heuristic",
    );
}

#[test]
fn eval_takes_perception_profiles_and_records_them() {
    let cache = temp_dir("c");
    let run = temp_dir("run");
    let args = |profile: &str, protocol: &str| {
        vec![
            "eval".to_string(),
            "--env".into(),
            "cover".into(),
            "--approach".into(),
            "oracle".into(),
            "--num-tasks".into(),
            "6".into(),
            "--perception-profile".into(),
            profile.to_string(),
            "--set".into(),
            format!("plan.protocol={protocol}"),
            "--out".into(),
            run.to_str().unwrap().to_string(),
            // One run directory for every case: each replaces the one before.
            "--force".into(),
        ]
    };
    let run_with = |profile: &str, protocol: &str| {
        let a = args(profile, protocol);
        vispred(&a.iter().map(String::as_str).collect::<Vec<_>>(), &cache)
    };
    let o = run_with("vlm-like", "paper");
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let r = results(&run);
    assert_eq!(r["perception_profile"]["name"].as_str(), Some("vlm-like"));
    assert_eq!(r["perception_profile"]["source"].as_str(), Some("preset"));
    assert_eq!(r["protocol"].as_str(), Some("paper"));
    // A profile file with an unknown relation or a rate outside [0, 1] names file, line, key.
    let dir = temp_dir("profiles");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"mine\"\n[rates]\nholding = 0.1\nlevitating = 0.3\n").unwrap();
    let o = run_with(bad.to_str().unwrap(), "ours");
    assert_bad(&o, &format!("{}:4: `rates.levitating`: unknown relation or property", bad.display()));
    std::fs::write(&bad, "[rates]\nleft_of = 2\n").unwrap();
    assert_bad(
        &run_with(bad.to_str().unwrap(), "ours"),
        "bad.toml:2: `rates.left_of` = 2: a rate must be between 0 and 1",
    );
    assert_bad(&run_with("no-such-preset", "ours"), "presets are: perfect, uniform-5, uniform-10, vlm-like");
    assert_bad(&run_with("perfect", "fast"), "`plan.protocol` must be `ours` or `paper`");
    let o = vispred(&["eval", "--env", "cover", "--error-rate", "0.1", "--perception-profile", "perfect"], &cache);
    assert_eq!(o.status.code(), Some(2), "--error-rate and --perception-profile conflict");
}
