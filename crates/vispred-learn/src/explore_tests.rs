//! Exploration's bookkeeping on the gate world: what a run adds to the dataset, and the
//! solve count, failed plans ν and interactions of an exploration and of a replay.

use super::*;
use crate::initial::initial_hlas;
use crate::model::model_domain;
use crate::testkit::{Gates, IS_OPEN, Kit, open, unlock};
use crate::truth::TruthContext;

/// Task 0 from g0 unlocked and g1 locked, goal g0 open; task 1 from both locked, goal g1.
fn two_tasks() -> Kit {
    let mut env = Gates::new(2);
    env.task(env.state(&[false, true], &[0.0, 0.0]), 0);
    env.task(env.state(&[true, true], &[0.0, 0.0]), 1);
    Kit::new(env)
}

fn counts(data: &Dataset) -> (usize, usize, usize) {
    (data.num_states(), data.num_transitions(), data.num_failures())
}

/// A run that reaches the goal: every step a positive, the run a demonstration. A run that
/// fails: the steps before a positive, the failed one a failure, the steps before a prefix.
/// A run that ends but misses the goal: its last skill is the failure. Recording a run again
/// adds nothing.
#[test]
fn recording_a_run_adds_its_states_transitions_failures_and_trajectory() {
    let mut kit = two_tasks();
    let run = kit.record(0, &[open(0)]);
    assert!(run.reached_goal && run.failed_at.is_none() && run.executed == 1);
    assert_eq!(counts(&kit.data), (2, 1, 0));
    let demo = Trajectory { task: 0, states: vec![0, 1], skills: vec![open(0)] };
    assert_eq!(kit.data.tasks()[0].demos, [demo]);
    let t = kit.data.transitions().next().unwrap();
    assert_eq!((t.before, &t.skill, t.after), (0, &open(0), 1));

    let run = kit.record(0, &[unlock(0), open(0)]);
    assert_eq!((run.failed_at, run.executed, run.states.len()), (Some(0), 1, 1));
    assert_eq!(counts(&kit.data), (2, 1, 1), "the initial state is known; Unlock of an unlocked gate failed there");
    assert_eq!(kit.data.failures().next(), Some(&Failure { state: 0, skill: unlock(0) }));
    assert!(kit.data.tasks()[0].prefixes.is_empty(), "an empty prefix is not kept");

    let run = kit.record(0, &[unlock(1), open(1)]);
    assert!(!run.reached_goal && run.failed_at.is_none() && run.executed == 2);
    assert_eq!(counts(&kit.data), (4, 2, 2), "Open g1 ran, but as the last skill of a plan that missed its goal");
    assert!(kit.data.failures().any(|f| f.skill == open(1) && f.state == 2));
    assert_eq!(kit.data.tasks()[0].prefixes, [Trajectory { task: 0, states: vec![0, 2], skills: vec![unlock(1)] }]);

    kit.record(0, &[unlock(1), open(1)]);
    kit.record(0, &[open(0)]);
    assert_eq!(counts(&kit.data), (4, 2, 2));
    assert_eq!((kit.data.tasks()[0].demos.len(), kit.data.tasks()[0].prefixes.len()), (1, 1));
}

/// The skill-call cap stops a run as a failure of the skill it stopped at.
#[test]
fn the_skill_cap_ends_a_run() {
    let mut kit = two_tasks();
    kit.env.cap = Some(1);
    let run = kit.record(1, &[unlock(1), open(1)]);
    assert_eq!((run.failed_at, run.executed, run.reached_goal), (Some(1), 1, false));
    assert_eq!(counts(&kit.data), (2, 1, 1));
}

/// Replaying recorded plans: a task is solved when one of its plans reached the goal, every
/// other plan counts in ν, and a task whose plans came from the relaxed model is never
/// solved: its successful plan counts as failed instead.
#[test]
fn replay_counts_solved_tasks_and_failed_plans() {
    let mut kit = two_tasks();
    let plans = vec![vec![vec![unlock(0)], vec![open(0)]], vec![vec![open(1)], vec![unlock(1), open(1)]]];
    let tasks = kit.env.all_tasks().to_vec();
    let out = replay(&kit.env, &tasks, &plans, &[], &mut kit.data, &mut kit.renders).unwrap();
    assert_eq!((out.solved, out.failed_plans, out.interactions), (2, 2, 5));
    assert_eq!(out.plans, plans);
    assert_eq!(counts(&kit.data), (5, 3, 2));
    assert!(kit.data.tasks().iter().all(|t| t.plans_seen.len() == 2));
    let mut fresh = two_tasks();
    let out = replay(&fresh.env, &tasks, &plans, &[1], &mut fresh.data, &mut fresh.renders).unwrap();
    assert_eq!((out.solved, out.failed_plans, out.relaxed), (1, 3, vec![1]));
}

/// Exploring with the initial model (Open needs nothing), one plan per task: task 0 is
/// solved by Open g0; task 1's Open g1 fails on the locked gate (ν = 1).
#[test]
fn exploring_with_a_model_records_its_plans_and_counts() {
    let mut kit = two_tasks();
    let initial = crate::initial::initial_domain(&kit.env).unwrap();
    let hlas = initial_hlas(&initial, &kit.pool).unwrap();
    let given = [IS_OPEN];
    let (domain, to_model) = model_domain(&kit.pool, &given, &hlas).unwrap();
    let cfg = ExploreConfig { max_plans: 1, ..ExploreConfig::default() };
    let tasks = kit.env.all_tasks().to_vec();
    let Kit { env, pool, data, truths, renders, perception } = &mut kit;
    let mut abstract_init = |d: &mut Dataset, s: StateIx| -> Result<AbstractState, LearnError> {
        truths.update(&TruthContext { pool, data: d, env: &*env, perception, programs: None }, None);
        let atoms = truths
            .state_atoms(&given, s)
            .into_iter()
            .filter_map(|a| to_model(a.pred).map(|p| vispred_core::GroundAtom { pred: p, args: a.args }));
        Ok(AbstractState::from_atoms(atoms.collect()))
    };
    let mut ticks = Vec::new();
    let model = ExploreModel { domain: &domain, relaxed: None, abstract_init: &mut abstract_init, novel: false };
    let out = explore(&*env, &tasks, model, data, renders, &cfg, |t| ticks.push(t)).unwrap();
    assert_eq!(ticks, [0, 1]);
    assert_eq!((out.solved, out.failed_plans, out.interactions), (1, 1, 2));
    assert_eq!(out.plans, [vec![vec![open(0)]], vec![vec![open(1)]]]);
    assert!(out.relaxed.is_empty());
    assert_eq!(counts(data), (3, 1, 1));
    assert_eq!(data.failures().next(), Some(&Failure { state: 2, skill: open(1) }));
    assert!(data.any_solved() && data.tasks()[1].demos.is_empty());
}
