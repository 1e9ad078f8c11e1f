//! The registry and settings, skill-argument checks, the skill cap, episode histories.

mod common;

use common::{env, env_with, ok, tasks};
use vispred_core::{EnvError, Episode, GroundSkill, ObjectId, SkillOutcome, Split};
use vispred_sim::{ConfigError, ENV_NAMES, EnvConfig, env_summaries, make_env};

#[test]
fn every_environment_builds_and_unknown_ones_are_refused() {
    for name in ENV_NAMES {
        let e = env(name);
        assert_eq!(e.name(), name);
        assert!(!e.describe().summary.is_empty());
    }
    let err = make_env("kitchen", &EnvConfig::new()).err().unwrap();
    assert!(matches!(err, ConfigError::UnknownEnv { .. }));
    assert!(err.to_string().contains("cover, blocks, coffee, cover-heavy, balance"), "{err}");
    assert_eq!(env_summaries().len(), 5);
}

fn config_error(name: &str, setting: &str) -> ConfigError {
    make_env(name, &EnvConfig::from_assignments([setting]).unwrap())
        .err()
        .unwrap_or_else(|| panic!("{setting} accepted"))
}

#[test]
fn bad_keys_and_values_get_one_clear_error() {
    let e = config_error("blocks", "env.colour=red");
    assert!(matches!(e, ConfigError::UnknownKey { .. }));
    assert!(e.to_string().contains("env.train_objects"), "lists the allowed keys: {e}");
    // A key another environment has is still unknown here.
    assert!(matches!(config_error("blocks", "env.heavy_prob=0.5"), ConfigError::UnknownKey { .. }));
    for (name, bad) in [
        ("blocks", "env.test_objects=[0]"),
        ("blocks", "env.test_objects=[1]"),
        ("blocks", "env.test_objects=abc"),
        ("blocks", "env.test_objects=[2.5]"),
        ("balance", "env.test_objects=[3,5]"),
        ("coffee", "env.rotated_jug_ratio=1.5"),
        ("coffee", "env.test_objects=[7]"),
        ("cover", "env.max_skill_calls=0"),
        ("cover", "env.test_objects_weights=[1,2]"),
        ("cover-heavy", "env.heavy_prob=-1"),
    ] {
        let e = config_error(name, bad);
        assert!(matches!(e, ConfigError::BadValue { .. }), "{name} {bad}: {e}");
    }
    assert!(matches!(EnvConfig::from_assignments(["planner.k=3"]), Err(ConfigError::NotEnvKey { .. })));
}

#[test]
fn settings_are_described_with_their_values() {
    let e = env_with("blocks", &["env.test_objects=[10,12]"]);
    let d = e.describe();
    let get = |k: &str| d.settings.iter().find(|s| s.key == k).map(|s| s.value.clone());
    assert_eq!(get("env.test_objects").as_deref(), Some("[10, 12]"));
    assert_eq!(get("env.train_objects").as_deref(), Some("[3, 4]"));
    assert!(d.settings.iter().all(|s| !s.doc.is_empty()));
}

#[test]
fn default_task_counts_are_the_papers() {
    for (name, train) in [("cover", 5), ("cover-heavy", 10), ("blocks", 20), ("coffee", 5), ("balance", 10)] {
        let e = env(name);
        assert_eq!((e.default_num_tasks(Split::Train), e.default_num_tasks(Split::Test)), (train, 50), "{name}");
    }
    let e = env_with("coffee", &["env.num_train_tasks=8"]);
    assert_eq!(e.default_num_tasks(Split::Train), 8);
}

#[test]
fn bad_skill_calls_are_errors_not_failures() {
    let e = env("blocks");
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let (robot, block) = (s.objects.get("robby").unwrap(), s.objects.get("block0").unwrap());
    let call = |name: &str, args: &[ObjectId]| e.execute(&s, &GroundSkill::new(name, args));
    assert!(matches!(call("Fly", &[robot]), Err(EnvError::Skill(m)) if m.contains("Pick")));
    assert!(matches!(call("Pick", &[robot]), Err(EnvError::Skill(m)) if m.contains("2 arguments")));
    assert!(matches!(call("Pick", &[block, robot]), Err(EnvError::Skill(m)) if m.contains("not a robot")));
    assert!(matches!(call("Pick", &[robot, ObjectId(99)]), Err(EnvError::Skill(_))));
}

#[test]
fn episodes_stop_at_the_skill_cap() {
    let e = env_with("cover", &["env.max_skill_calls=3"]);
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let pick = GroundSkill::new("Pick", &[s.objects.get("block0").unwrap()]);
    let mut ep = Episode::new(e.as_ref(), &s, false).unwrap();
    assert!(ep.step(&pick).unwrap().is_success());
    // Picking the held block again fails (it is not over a target); failed calls count too.
    assert!(!ep.step(&pick).unwrap().is_success());
    assert!(!ep.step(&pick).unwrap().is_success());
    assert_eq!(ep.step(&pick), Err(EnvError::SkillCap { cap: 3 }));
    assert_eq!(ep.calls(), 3);
}

#[test]
fn episodes_keep_the_history_and_can_observe() {
    let e = env("blocks");
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let top = (0..).map(|i| format!("block{i}")).find(|b| common::holds(e.as_ref(), &s, "Clear", &[b])).unwrap();
    let mut ep = Episode::new(e.as_ref(), &s, true).unwrap();
    assert!(ep.state().observation.is_some());
    let pick = GroundSkill::new("Pick", &[s.objects.get("robby").unwrap(), s.objects.get(&top).unwrap()]);
    let SkillOutcome::Success(n) = ep.step(&pick).unwrap() else { panic!("pick failed") };
    let h = n.history.clone().unwrap();
    assert_eq!(h.skills, vec![format!("Pick(robby:robot, {top}:block)")]);
    assert!(h.prev.as_ref().unwrap().same_features(ep.state().history.as_ref().unwrap().prev.as_ref().unwrap()));
    assert!(n.observation.is_some(), "observed episodes render every state");
    assert!(ok(e.as_ref(), &s, "Pick", &["robby", &top]).observation.is_none(), "execute alone does not render");
}

#[test]
fn describe_text_lists_types_features_skills_and_settings() {
    let text = vispred_sim::describe_text(env("coffee").as_ref());
    assert!(text.contains("jug: x, y, [z], [rot], [is_held], [is_filled], bbox_left"), "{text}");
    assert!(text.contains("Pour(robot, jug, cup)"), "{text}");
    assert!(text.contains("env.rotated_jug_ratio = 0.5"), "{text}");
}
