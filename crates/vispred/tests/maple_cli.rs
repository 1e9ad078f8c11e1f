//! End-to-end tests of the MAPLE baseline: `learn --approach maple` trains in every
//! environment (a short schedule), saves a policy that `eval --model` runs again with the
//! same result, gives the same weights for the same seed, and says that it was evaluated in
//! distribution only; bad settings are one clear line.

use std::path::Path;
use std::process::Output;

mod common;

use common::{temp_dir, text, vispred_fresh};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// A short MAPLE schedule on `env`, written to `out`.
fn learn(env: &str, seed: &str, out: &Path) -> Output {
    learn_with(env, seed, "8", out, &[])
}

/// [`learn`] with `num_tasks` test tasks and extra `--set` settings.
fn learn_with(env: &str, seed: &str, num_tasks: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "learn",
        "--env",
        env,
        "--approach",
        "maple",
        "--seed",
        seed,
        "--num-tasks",
        num_tasks,
        "--set",
        "learn.train_tasks=30",
        "--set",
        "maple.cycles=3",
        "--set",
        "maple.episodes=6",
        "--set",
        "maple.fit_iters=60",
        "--set",
        "maple.batch=32",
        "--set",
        "maple.horizon=40",
        "--out",
        out.to_str().unwrap(),
    ];
    for e in extra {
        args.extend(["--set", e]);
    }
    vispred_fresh(&args)
}

#[test]
fn maple_learns_in_every_environment_and_is_evaluated_in_distribution() {
    for env in ["cover", "cover-heavy", "blocks", "coffee", "balance"] {
        let out = temp_dir(&format!("maple-{env}"));
        let o = learn(env, "1", &out);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(0), "{env}: {t}");
        assert!(t.contains("cycle  2:") && t.contains("out-of-distribution test tasks were not attempted"), "{t}");
        let r = json(&out.join("results.json"));
        assert_eq!(r["approach"], "maple");
        assert_eq!(r["test_distribution"], "train");
        assert_eq!(r["num_tasks"], 8);
        assert_eq!(r["learning"]["cycles"], 3);
        let interactions = r["learning"]["interactions"].as_u64().unwrap();
        // Episodes of cycle c run at most 2^(c+1) skills: 6·(2 + 4 + 8) at most.
        assert!(interactions > 0 && interactions <= 84, "{env}: {interactions}");
        // The success rate is the share of the 8 task records that are solved, and the
        // greedy policy ran at most `maple.horizon` (40) skills on each.
        let tasks = r["tasks"].as_array().unwrap();
        assert_eq!(tasks.len(), 8, "{env}");
        let solved = tasks.iter().filter(|t| t["solved"] == true).count();
        assert_eq!(r["solved"].as_u64(), Some(solved as u64), "{env}");
        assert_eq!(r["success_rate"].as_f64(), Some(solved as f64 / 8.0), "{env}");
        assert!(tasks.iter().all(|t| t["skills_executed"].as_u64().is_some_and(|n| n <= 40)), "{env}: {tasks:?}");
        assert!(out.join("model/maple.json").is_file());
    }
}

#[test]
fn an_interaction_budget_stops_training_early() {
    let out = temp_dir("maple-budget");
    let o = learn_with("cover", "1", "4", &out, &["maple.max_interactions=9"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let r = json(&out.join("results.json"));
    let used = r["learning"]["interactions"].as_u64().unwrap();
    assert!(used > 0 && used <= 9, "{used} interactions for a budget of 9");
    // Cycle 0's six episodes run at most 2 skills each (12 > 9): the budget ends training
    // in cycle 0 or 1, not after the schedule's 3 cycles.
    assert!(r["learning"]["cycles"].as_u64().unwrap() <= 2, "{}", r["learning"]);
}

#[test]
fn the_same_seed_gives_the_same_weights_and_eval_reruns_the_saved_policy() {
    let (a, b, c) = (temp_dir("maple-a"), temp_dir("maple-b"), temp_dir("maple-c"));
    for (out, seed) in [(&a, "1"), (&b, "1"), (&c, "2")] {
        let o = learn("cover", seed, out);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let weights = |d: &Path| std::fs::read(d.join("model/maple.json")).unwrap();
    assert_eq!(weights(&a), weights(&b), "one seed, one set of weights");
    assert_ne!(weights(&a), weights(&c));
    let e = temp_dir("maple-eval");
    let model = a.join("model");
    let o = vispred_fresh(&[
        "eval",
        "--env",
        "cover",
        "--model",
        model.to_str().unwrap(),
        "--num-tasks",
        "8",
        "--out",
        e.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let (learned, evaluated) = (json(&a.join("results.json")), json(&e.join("results.json")));
    assert_eq!(learned["solved"], evaluated["solved"]);
    let skills =
        |r: &Value| r["tasks"].as_array().unwrap().iter().map(|t| t["skills_executed"].clone()).collect::<Vec<_>>();
    assert_eq!(skills(&learned), skills(&evaluated));
    // The policy was trained on Cover.
    let o = vispred_fresh(&[
        "eval",
        "--env",
        "blocks",
        "--model",
        model.to_str().unwrap(),
        "--out",
        e.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("trained on cover, not blocks"), "{}", text(&o));
}

#[test]
fn maple_settings_and_eval_misuse_are_clear_errors() {
    let out = temp_dir("maple-bad");
    for bad in ["maple.cycles=0", "maple.batch=x", "maple.speed=3"] {
        let o = vispred_fresh(&[
            "learn",
            "--env",
            "cover",
            "--approach",
            "maple",
            "--set",
            bad,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", text(&o));
        assert!(text(&o).contains(bad.split('=').next().unwrap()), "{}", text(&o));
    }
    let o = vispred_fresh(&["eval", "--env", "cover", "--approach", "maple"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("vispred learn --approach maple"), "{}", text(&o));
}
