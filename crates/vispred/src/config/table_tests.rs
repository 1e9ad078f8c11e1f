//! The settings table against the parser, the environments' defaults and the planners'
//! configurations the commands used before the table existed.

use std::time::Duration;

use vispred_learn::propose::Strategy;
use vispred_plan::{HeuristicKind, SearchKind};
use vispred_sim::ENV_NAMES;

use crate::config::keys::{Kind, find, nearest};
use crate::config::load;
use crate::config::settings::{Protocol, Settings};
use crate::config::table::KEYS;

fn set(env: Option<&str>, assignments: &[&str]) -> Settings {
    let set: Vec<String> = assignments.iter().map(|s| s.to_string()).collect();
    match load(None, &set, env) {
        Ok(l) => l.settings,
        Err(e) => panic!("{assignments:?}: {}", e.message),
    }
}

/// Every key takes its default (of every environment) as a value, and the value reads back.
#[test]
fn every_key_accepts_its_default() {
    for env in std::iter::once(None).chain(ENV_NAMES.iter().map(|e| Some(*e))) {
        let defaults = Settings::for_env(env).unwrap();
        for k in KEYS {
            let text = k.get(&defaults);
            let s = set(env, &[&format!("{}={text}", k.name)]);
            assert_eq!(k.get(&s), text, "{} in {env:?}", k.name);
        }
    }
}

/// A whole-number key holds its whole range (the field's type is wide enough).
#[test]
fn integer_keys_hold_their_range() {
    for k in KEYS {
        if let Kind::Int(min, max) = k.kind {
            for v in [min, max] {
                let s = set(None, &[&format!("{}={v}", k.name)]);
                assert_eq!(k.get(&s), v.to_string(), "{}", k.name);
            }
            let over = format!("{}={}", k.name, max as u128 + 1);
            assert!(load(None, std::slice::from_ref(&over), None).is_err(), "{over}");
        }
    }
}

/// Names are unique, docs present, an unknown key is refused with a hint.
#[test]
fn names_are_unique_and_unknown_ones_refused() {
    for (i, k) in KEYS.iter().enumerate() {
        assert!(KEYS[..i].iter().all(|o| o.name != k.name), "{} twice", k.name);
        assert!(!k.doc.is_empty() && find(k.name).is_some(), "{}", k.name);
    }
    assert_eq!(nearest("plan.budgte"), Some("plan.budget"));
    assert_eq!(nearest("zzz"), None);
    assert!(load(None, &["plan.nope=1".into()], None).is_err());
}

/// Every key the environments give a default is in the table, with a value it accepts.
#[test]
fn environment_defaults_are_settings() {
    for env in ENV_NAMES {
        for (key, value) in crate::config::settings::env_defaults(env) {
            let k = find(key).unwrap_or_else(|| panic!("{env}: `{key}` is not a setting"));
            let mut s = Settings::default();
            k.set(&mut s, value).unwrap_or_else(|e| panic!("{env}: {key} = {value}: {e}"));
        }
        Settings::for_env(Some(env)).unwrap();
    }
}

/// The values each environment ran with before its defaults moved into the environment.
#[test]
fn environments_keep_their_settings() {
    let iterations = |e| Settings::for_env(Some(e)).unwrap().invent.max_iterations;
    let strategy = |e| Settings::for_env(Some(e)).unwrap().invent.first_strategy;
    let batches = |e| Settings::for_env(Some(e)).unwrap().invent.vlm_batches;
    let episodes = |e| Settings::for_env(Some(e)).unwrap().maple.episodes_per_cycle;
    let budget = |e| Settings::for_env(Some(e)).unwrap().exec.max_plans;
    for e in ENV_NAMES {
        assert_eq!(iterations(e), if e == "cover-heavy" { 5 } else { 10 }, "{e}");
        let first =
            if matches!(e, "balance" | "cover-heavy") { Strategy::Discrimination } else { Strategy::Transitions };
        assert_eq!(strategy(e), first, "{e}");
        assert_eq!(batches(e), [("cover-heavy", 2), ("balance", 3)].iter().find(|x| x.0 == e).map_or(1, |x| x.1));
        let eps = [("blocks", 400), ("coffee", 500), ("balance", 100)].iter().find(|x| x.0 == e).map_or(40, |x| x.1);
        assert_eq!(episodes(e), eps, "{e}");
        let plans = if e == "coffee" { 100 } else { 8 };
        assert_eq!(budget(e), plans, "{e}");
        let s = Settings::for_env(Some(e)).unwrap();
        assert_eq!((s.invent.explore.max_plans, s.invent.explore.ground.distinct_objects), (plans, true), "{e}");
        // Ours.
        let x = s.exec_config(true, 7);
        assert_eq!(
            (x.heuristic, x.first_plan, x.random_ties),
            (HeuristicKind::Ff, Some((SearchKind::LazyGbfs, HeuristicKind::Ff)), None)
        );
        assert_eq!((x.plan_timeout, x.max_plans, x.ground.distinct_objects), (Duration::from_secs(300), plans, true));
        assert_eq!(x.mode, vispred_learn::ExecMode::ClosedLoop, "{e}: evaluation runs closed loop");
        // The paper's.
        let p = set(Some(e), &["plan.protocol=paper"]);
        assert_eq!(p.plan.protocol, Protocol::Paper);
        let x = p.exec_config(false, 7);
        let h = if matches!(e, "blocks" | "balance") { HeuristicKind::GoalCount } else { HeuristicKind::LmCut };
        let t = if e == "blocks" { 30_000 } else { 300 };
        assert_eq!((x.heuristic, x.first_plan, x.random_ties, x.observe), (h, None, Some(7), false), "{e}");
        assert_eq!(x.plan_timeout, Duration::from_secs(t), "{e}");
        assert_eq!(x.mode, vispred_learn::ExecMode::Reset, "{e}: the paper's protocol resets");
        let both = set(Some(e), &["exec.mode=closed-loop", "plan.protocol=paper"]);
        assert_eq!(both.exec_config(false, 7).mode, vispred_learn::ExecMode::Reset, "{e}");
    }
}

/// `plan.heuristic` and `plan.timeout` win over the paper protocol's whatever their order,
/// and set exploration's too.
#[test]
fn given_planning_settings_win_over_the_protocol() {
    for order in [["plan.heuristic=add", "plan.protocol=paper"], ["plan.protocol=paper", "plan.heuristic=add"]] {
        let s = set(Some("blocks"), &[order[0], order[1], "plan.timeout=2"]);
        let x = s.exec_config(true, 1);
        assert_eq!((x.heuristic, x.plan_timeout), (HeuristicKind::Add, Duration::from_secs(2)));
        assert_eq!(
            (s.invent.explore.heuristic, s.invent.explore.plan_timeout),
            (HeuristicKind::Add, Duration::from_secs(2))
        );
    }
    let d = Settings::default();
    assert_eq!(
        (d.invent.explore.heuristic, d.invent.explore.plan_timeout),
        (HeuristicKind::Max, Duration::from_secs(10))
    );
    // An environment's default is not a given setting.
    assert!(!Settings::for_env(Some("coffee")).unwrap().given("plan.budget"));
    assert!(set(None, &["plan.budget=3"]).given("plan.budget"));
}

/// The configs the repository ships name only settings of the table.
#[test]
fn shipped_configs_use_known_keys() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|x| x == "toml") {
            for env in ENV_NAMES {
                if let Err(e) = load(Some(&path), &[], Some(env)) {
                    panic!("{}: {}", path.display(), e.message);
                }
            }
        }
    }
}
