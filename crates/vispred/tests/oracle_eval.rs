//! The acceptance run of the environments: `vispred eval --approach oracle` with the oracle's
//! perception programs answered by simulated perception (error rate 0) solves at least 99 % of
//! 50 test tasks, for seeds 1-5, at the paper's test object counts and at twice them.

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn run(env: &str, seed: u64, set: Option<&str>) -> f64 {
    let base = std::env::temp_dir().join(format!("vispred-oracle-eval-{}", std::process::id()));
    let out: PathBuf = base.join(format!("{env}-{seed}-{}", set.is_some()));
    let mut args = vec!["eval".to_string(), "--env".into(), env.into(), "--approach".into(), "oracle".into()];
    args.extend(["--seed".to_string(), seed.to_string(), "--out".into(), out.display().to_string()]);
    if let Some(s) = set {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(&args)
        .env("VISPRED_CACHE_DIR", base.join("cache"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(r["num_tasks"].as_u64(), Some(50));
    assert_eq!(r["perception"], "sim");
    r["success_rate"].as_f64().unwrap()
}

fn check(env: &str, double: &str) {
    for seed in 1..=5 {
        for set in [None, Some(double)] {
            let rate = run(env, seed, set);
            assert!(rate >= 0.99, "{env} seed {seed} {set:?}: success {rate}");
        }
    }
}

#[test]
fn cover() {
    check("cover", "env.test_objects=[6]");
}

#[test]
fn cover_heavy() {
    check("cover-heavy", "env.test_objects=[6]");
}

#[test]
fn blocks() {
    check("blocks", "env.test_objects=[10,12]");
}

#[test]
fn coffee() {
    check("coffee", "env.test_objects=[4,6]");
}

#[test]
fn balance() {
    check("balance", "env.test_objects=[8,12]");
}

/// The paper's initial model (Ψ0, Ω0) without learning: far below the oracle everywhere, in the
/// direction of the paper's "No invent" column (Cover 68 %, Blocks 1.3 %, Cover Heavy 36.7 %,
/// Coffee 0 %, Balance 25.3 %).
#[test]
fn no_invent_is_far_weaker() {
    let base = std::env::temp_dir().join(format!("vispred-no-invent-{}", std::process::id()));
    for env in ["cover", "cover-heavy", "blocks", "coffee", "balance"] {
        let out = base.join(env);
        let o = Command::new(env!("CARGO_BIN_EXE_vispred"))
            .args(["eval", "--env", env, "--approach", "no-invent", "--out", out.to_str().unwrap()])
            .env("VISPRED_CACHE_DIR", base.join("cache"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0));
        let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        let rate = r["success_rate"].as_f64().unwrap();
        assert!(rate <= 0.75, "{env}: no-invent solves {rate}");
    }
}
