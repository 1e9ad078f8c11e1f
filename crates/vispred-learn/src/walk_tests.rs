use super::*;
use crate::testkit::{Gates, open, unlock};

/// The gate world with `locked.len()` gates and one task per gate `goals`, each from the
/// same state, whose goal is that gate open.
fn world(locked: &[bool], goals: &[u32]) -> Gates {
    let mut env = Gates::new(locked.len() as u32);
    let colours = vec![0.5; locked.len()];
    for &g in goals {
        let s = env.state(locked, &colours);
        env.task(s, g);
    }
    env
}

/// (state fingerprint, skill) pairs.
type Pairs = BTreeSet<([u8; 32], GroundSkill)>;

/// The (state, skill) pairs a dataset holds, by physical state, that succeeded and failed:
/// what the robot knows.
fn known(data: &Dataset) -> (Pairs, Pairs) {
    let k = Known::of(data);
    (k.ok, k.failed)
}

#[test]
fn every_skill_over_distinct_typed_objects_is_a_choice() {
    let env = world(&[false, false], &[0]);
    let init = env.all_tasks()[0].init.clone();
    assert_eq!(ground_skills(&env, &init), vec![open(0), open(1), unlock(0), unlock(1)]);
}

#[test]
fn a_walk_reaches_a_goal_the_model_cannot_plan_for_and_keeps_only_its_successful_steps() {
    let env = world(&[true], &[0]);
    let mut data = env.dataset();
    let mut renders = Renders::default();
    let (walk, walked) = take_walk(&env, env.all_tasks(), 0, 0, 16, &mut data, &mut renders).unwrap();
    assert!(walked.reached_goal, "{walk:?}");
    assert_eq!(walked.interactions, walk.skills.len());
    // The gate must be unlocked, then opened; a failed try (Open while locked, or Unlock
    // once unlocked) may come between, and every failure leaves the state as it was.
    assert!(walk.skills.len() <= 4, "no pair is tried twice while another is untried: {walk:?}");
    let demo = &data.tasks()[0].demos;
    assert_eq!(demo.len(), 1);
    assert_eq!(demo[0].skills, vec![unlock(0), open(0)]);
    assert_eq!(data.num_transitions(), 2);
    assert_eq!(data.num_failures(), walk.skills.len() - 2);
}

#[test]
fn a_walk_tries_what_is_untried_first_then_what_is_known_to_succeed() {
    // Three gates, all unlocked, goal g2 open: each Open succeeds once, each Unlock fails.
    let env = world(&[false, false, false], &[2]);
    let mut data = env.dataset();
    let mut renders = Renders::default();
    let (walk, walked) = take_walk(&env, env.all_tasks(), 0, 0, 64, &mut data, &mut renders).unwrap();
    assert!(walked.reached_goal);
    let (ok, failed) = known(&data);
    assert_eq!(ok.len() + failed.len(), walk.skills.len(), "no (state, skill) pair twice: {walk:?}");
    // A second walk from the same task starts with a skill the first did not try there.
    let init = env.all_tasks()[0].init.fingerprint();
    let tried_at_init: Vec<&GroundSkill> =
        ok.iter().chain(&failed).filter(|(fp, _)| *fp == init).map(|(_, k)| k).collect();
    assert!(tried_at_init.len() < 6, "the goal was reached before every skill was tried: {walk:?}");
    let (second, _) = take_walk(&env, env.all_tasks(), 0, 1, 64, &mut data, &mut renders).unwrap();
    assert!(!tried_at_init.contains(&&second.skills[0]), "{second:?} after {walk:?}");
}

#[test]
fn once_every_skill_was_tried_a_walk_takes_one_known_to_succeed() {
    // One locked gate: Open fails at the start, Unlock succeeds. With both recorded there
    // (replayed one-skill walks), nothing is untried at the start, and a walk unlocks.
    let env = world(&[true], &[0]);
    let (mut data, mut renders) = (env.dataset(), Renders::default());
    for skill in [open(0), unlock(0)] {
        replay_walk(&env, env.all_tasks(), &Walk { task: 0, skills: vec![skill] }, &mut data, &mut renders).unwrap();
    }
    let init = env.all_tasks()[0].init.fingerprint();
    let k = Known::of(&data);
    assert!(!k.succeeded(&init, &open(0)) && k.tried(&init, &open(0)) && k.succeeded(&init, &unlock(0)));
    for nth in 0..4 {
        let (walk, walked) = take_walk(&env, env.all_tasks(), 0, nth, 16, &mut data, &mut renders).unwrap();
        assert_eq!(walk.skills[0], unlock(0), "never the skill known to fail there");
        assert!(walked.reached_goal);
    }
}

#[test]
fn a_walk_stops_at_its_length_and_at_the_worlds_skill_cap() {
    // Two locked gates, goal g1: the goal takes two skills, more with failed tries.
    let mut env = world(&[true, true], &[1]);
    let mut data = env.dataset();
    let mut renders = Renders::default();
    let (walk, walked) = take_walk(&env, env.all_tasks(), 0, 0, 1, &mut data, &mut renders).unwrap();
    assert_eq!((walk.skills.len(), walked.interactions, walked.reached_goal), (1, 1, false));
    assert!(data.tasks()[0].demos.is_empty());
    env.cap = Some(2);
    let mut data = env.dataset();
    let (walk, walked) = take_walk(&env, env.all_tasks(), 0, 0, 16, &mut data, &mut renders).unwrap();
    assert_eq!((walk.skills.len(), walked.interactions), (2, 2));
}

#[test]
fn a_recorded_walk_replays_to_the_same_data() {
    let env = world(&[true, false, true], &[2, 0]);
    let (tasks, mut renders) = (env.all_tasks(), Renders::default());
    let mut data = env.dataset();
    let mut walks = Vec::new();
    for (t, nth) in [(0, 0), (1, 0), (0, 1)] {
        walks.push(take_walk(&env, tasks, t, nth, 6, &mut data, &mut renders).unwrap());
    }
    let mut again = env.dataset();
    for (walk, walked) in &walks {
        assert_eq!(replay_walk(&env, tasks, walk, &mut again, &mut renders).unwrap(), *walked);
    }
    assert_eq!(again.num_states(), data.num_states());
    assert_eq!(again.transitions().collect::<Vec<_>>(), data.transitions().collect::<Vec<_>>());
    assert_eq!(again.failures().collect::<Vec<_>>(), data.failures().collect::<Vec<_>>());
    for t in 0..2 {
        assert_eq!(again.tasks()[t].demos, data.tasks()[t].demos);
        assert_eq!(again.tasks()[t].prefixes, data.tasks()[t].prefixes);
    }
    // The same walk taken twice is the same walk: no seed, no clock.
    let mut fresh = env.dataset();
    let (first, _) = take_walk(&env, tasks, 0, 0, 6, &mut fresh, &mut renders).unwrap();
    assert_eq!(first, walks[0].0);
}

#[test]
fn a_walk_from_a_task_a_checkpoint_does_not_have_is_an_error() {
    let env = world(&[false], &[0]);
    let walk = Walk { task: 7, skills: vec![open(0)] };
    let mut data = env.dataset();
    let err = replay_walk(&env, env.all_tasks(), &walk, &mut data, &mut Renders::default()).unwrap_err();
    assert!(err.to_string().contains("task 7"), "{err}");
}
