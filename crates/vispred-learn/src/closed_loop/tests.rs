//! Closed loop in the gate world of `crate::testkit`, with hand-written models and an
//! abstractor that reads the gates' features (and may misread the first state it is shown).

use std::cell::Cell;

use vispred_core::{AbstractState, Domain, Environment, GroundAtom, State, Task};

use crate::error::LearnError;
use crate::execute::{Abstractor, ExecConfig, ExecMode, TaskOutcome, View, run_task};
use crate::testkit::{Gates, gate};

/// The right model: a gate opens only when closed and unlocked.
const RIGHT: &str = "(define (domain gates)
  (:requirements :strips :typing :negative-preconditions)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate) (Locked ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate)
    :precondition (and (not (Locked ?g)) (not (IsOpen ?g))) :effect (and (IsOpen ?g)))
  ;; vispred: skill Unlock ?r ?g
  (:action Unlock :parameters (?r - robot ?g - gate)
    :precondition (and (Locked ?g)) :effect (and (not (Locked ?g)))))";

/// A model that misses Open's precondition: it expects Open to work on a locked gate.
const OPTIMISTIC: &str = "(define (domain gates)
  (:requirements :strips :typing)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate) (Unlocked ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate) :precondition () :effect (and (IsOpen ?g)))
  ;; vispred: skill Unlock ?r ?g
  (:action Unlock :parameters (?r - robot ?g - gate) :precondition () :effect (and (Unlocked ?g))))";

fn model(text: &str) -> Domain {
    vispred_plan::pddl::parse_domain(text, "gates/test/domain.pddl").unwrap()
}

/// Reads `IsOpen`, `Locked` and `Unlocked` (those of them the model has) from the features;
/// on its first call only it does not see the lock of gate `lie` (if set).
struct Features<'d> {
    domain: &'d Domain,
    lie: Option<u32>,
    calls: Cell<usize>,
}

impl<'d> Features<'d> {
    fn new(domain: &'d Domain, lie: Option<u32>) -> Self {
        Features { domain, lie, calls: Cell::new(0) }
    }
}

impl Abstractor for Features<'_> {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        let first = self.calls.replace(self.calls.get() + 1) == 0;
        let mut atoms = Vec::new();
        for (o, obj) in state.objects.iter() {
            if state.types.name(obj.ty) != "gate" {
                continue;
            }
            let lied = first && self.lie.is_some_and(|g| gate(g) == o);
            let locked = state.get(o, "locked").unwrap() > 0.5 && !lied;
            let facts = [("IsOpen", state.get(o, "open").unwrap() > 0.5), ("Locked", locked), ("Unlocked", !locked)];
            for (name, holds) in facts {
                if let (true, Some(p)) = (holds, self.domain.predicates.get(name)) {
                    atoms.push(GroundAtom::new(p, &[o]));
                }
            }
        }
        Ok(AbstractState::from_atoms(atoms))
    }
}

fn closed_loop() -> ExecConfig {
    ExecConfig { mode: ExecMode::ClosedLoop, observe: false, ..ExecConfig::default() }
}

/// A task over `env`'s gates (all closed, locked as `locked`) whose goal is every gate in
/// `open` open.
fn task(env: &Gates, locked: &[bool], open: &[u32]) -> Task {
    let init = env.state(locked, &vec![0.5; locked.len()]);
    Task { init, goal: open.iter().map(|&g| GroundAtom::new(vispred_core::PredicateId(0), &[gate(g)])).collect() }
}

fn run(env: &Gates, task: &Task, domain: &Domain, lie: Option<u32>) -> TaskOutcome {
    let mut out = run_task(env, task, domain, &Features::new(domain, lie), &closed_loop());
    out.time_s = 0.0;
    out
}

#[test]
fn the_default_mode_resets() {
    assert_eq!(ExecConfig::default().mode, ExecMode::Reset);
}

#[test]
fn a_misperceived_lock_fails_the_first_step_and_the_replan_reaches_the_goal() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let out = run(&env, &t, &domain, Some(0));
    assert!(out.solved, "{out:?}");
    assert_eq!((out.plans_tried, out.replans, out.skills_executed), (2, 1, 3));
    assert_eq!(out.attempts[0].skills, ["Open(robby:robot, g0:gate)"]);
    assert_eq!(out.attempts[0].failed_at, Some(0));
    assert_eq!(out.attempts[1].skills, ["Unlock(robby:robot, g0:gate)", "Open(robby:robot, g0:gate)"]);
    assert!(out.attempts[1].reached_goal);
    // With resets the same misperception is seen again before every plan: no plan works.
    let reset = ExecConfig { mode: ExecMode::Reset, ..closed_loop() };
    let lying_always = run_task(&env, &t, &domain, &Features::new(&domain, Some(0)), &reset);
    assert_eq!((lying_always.solved, lying_always.plans_tried), (false, 1));
}

#[test]
fn the_monitor_catches_a_misperceived_precondition_after_a_step_that_worked() {
    let env = Gates::new(2);
    let t = task(&env, &[false, true], &[0, 1]);
    let domain = model(RIGHT);
    let out = run(&env, &t, &domain, Some(1));
    assert!(out.solved, "{out:?}");
    assert_eq!(out.plans_tried, 2);
    // Open g0 worked; then g1 is seen locked, which the plan's next step rules out.
    let first = &out.attempts[0];
    assert_eq!(first.skills, ["Open(robby:robot, g0:gate)"]);
    assert_eq!(first.failed_at, Some(0));
    assert!(first.failure.as_deref().unwrap().contains("(Locked g1) is true"), "{first:?}");
    assert_eq!(out.attempts[1].skills, ["Unlock(robby:robot, g1:gate)", "Open(robby:robot, g1:gate)"]);
    assert_eq!((out.mismatches, out.replans, out.skills_executed), (1, 1, 3));
}

#[test]
fn a_failed_skill_is_not_tried_again_from_the_same_perceived_state() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(OPTIMISTIC);
    let out = run(&env, &t, &domain, None);
    assert!(out.solved, "{out:?}");
    assert_eq!(out.attempts[0].skills, ["Open(robby:robot, g0:gate)"]);
    assert_eq!(out.attempts[0].failed_at, Some(0));
    // The cheapest plan from the same view is Open g0 again; it is skipped.
    assert_eq!(out.attempts[1].skills, ["Unlock(robby:robot, g0:gate)", "Open(robby:robot, g0:gate)"]);
    assert_eq!((out.plans_tried, out.mismatches, out.skills_executed), (2, 0, 3));
}

#[test]
fn the_skill_cap_ends_the_episode() {
    let mut env = Gates::new(1);
    env.cap = Some(2);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let out = run(&env, &t, &domain, Some(0));
    assert!(!out.solved);
    assert_eq!((out.plans_tried, out.skills_executed), (2, 2));
    let last = out.attempts.last().unwrap();
    assert_eq!(last.failed_at, Some(1));
    assert!(last.failure.as_deref().unwrap().contains("cap of 2"), "{last:?}");
}

#[test]
fn no_plan_from_the_perceived_state_ends_the_episode_as_proved_unreachable() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    // Without Unlock the model cannot open a gate it sees locked.
    let domain =
        model(&RIGHT.replace("(Locked ?g)) :effect (and (not (Locked ?g)))", "(Locked ?g) (IsOpen ?g)) :effect (and)"));
    let out = run(&env, &t, &domain, Some(0));
    assert!(!out.solved);
    assert!(out.proved_unreachable, "{out:?}");
    assert_eq!((out.plans_tried, out.skills_executed), (1, 1));
}

#[test]
fn the_plan_budget_bounds_the_replans() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let cfg = ExecConfig { max_plans: 1, ..closed_loop() };
    let out = run_task(&env, &t, &domain, &Features::new(&domain, Some(0)), &cfg);
    assert!(!out.solved);
    assert_eq!((out.plans_tried, out.replans, out.attempts.len()), (1, 0, 1));
}

#[test]
fn closed_loop_runs_are_deterministic() {
    let env = Gates::new(2);
    let t = task(&env, &[true, true], &[0, 1]);
    for text in [RIGHT, OPTIMISTIC] {
        let domain = model(text);
        let a = run(&env, &t, &domain, Some(1));
        let b = run(&env, &t, &domain, Some(1));
        assert!(a.solved, "{a:?}");
        assert_eq!(a, b);
    }
}

#[test]
fn a_goal_seen_at_the_start_is_checked_on_the_true_state() {
    let env = Gates::new(1);
    let mut t = task(&env, &[false], &[0]);
    t.init.set(gate(0), "open", 1.0).unwrap();
    let domain = model(RIGHT);
    let out = run(&env, &t, &domain, None);
    assert!(out.solved && out.attempts[0].skills.is_empty(), "{out:?}");
    assert_eq!((out.plans_tried, out.skills_executed), (1, 0));
    assert!(env.goal_holds(&t.init, &t.goal));
}

/// Sees what it is asked about right; what it is not asked about it gets wrong (every lock
/// the other way round). With `locked`, it sees every gate it is asked about locked, and
/// says it is unsure of that when `locked` is `Some(true)`.
struct Blinkered<'d> {
    eyes: Features<'d>,
    locked: Option<bool>,
}

impl Abstractor for Blinkered<'_> {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        self.eyes.abstract_state(state)
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let truth = self.eyes.abstract_state(state)?;
        let Some(wanted) = wanted else { return Ok(View { atoms: truth, ..View::default() }) };
        let locked = self.eyes.domain.predicates.get("Locked").unwrap();
        let mut atoms: Vec<GroundAtom> = truth.iter().filter(|a| wanted.contains(a)).cloned().collect();
        let mut unsure = Vec::new();
        for (o, _) in state.objects.iter().filter(|(_, obj)| state.types.name(obj.ty) == "gate") {
            let lock = GroundAtom::new(locked, &[o]);
            if !wanted.contains(&lock) {
                if !truth.contains(&lock) {
                    atoms.push(lock);
                }
            } else if let Some(unsure_of_it) = self.locked {
                if !atoms.contains(&lock) {
                    atoms.push(lock);
                }
                if unsure_of_it {
                    unsure.push(lock);
                }
            }
        }
        Ok(View { atoms: AbstractState::from_atoms(atoms), unsure, ..View::default() })
    }
}

#[test]
fn what_the_monitor_does_not_look_at_is_what_the_model_predicts() {
    let env = Gates::new(2);
    let t = task(&env, &[true, false], &[0, 1]);
    let domain = model(RIGHT);
    let eyes = Blinkered { eyes: Features::new(&domain, None), locked: None };
    let out = run_task(&env, &t, &domain, &eyes, &closed_loop());
    // Every look after a step gets the unwatched locks wrong; the plan goes on regardless.
    assert!(out.solved, "{out:?}");
    assert_eq!((out.plans_tried, out.mismatches, out.skills_executed), (1, 0, 3));
}

#[test]
fn an_atom_perception_is_unsure_of_keeps_what_the_model_predicts() {
    // A locked gate to open: after Unlock the robot looks at what Open needs (after the last
    // step it does not: the true state says whether the plan reached the goal).
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let unsure = Blinkered { eyes: Features::new(&domain, None), locked: Some(true) };
    let out = run_task(&env, &t, &domain, &unsure, &closed_loop());
    // The gate was unlocked, perception cannot tell: the robot believes its model, and is
    // right.
    assert!(out.solved, "{out:?}");
    assert_eq!((out.plans_tried, out.mismatches, out.skills_executed), (1, 0, 2));
    // The same "locked" said surely is a mismatch, and the replan's whole new look sees the
    // gate unlocked.
    let sure = Blinkered { eyes: Features::new(&domain, None), locked: Some(false) };
    let out = run_task(&env, &t, &domain, &sure, &closed_loop());
    assert!(out.solved, "{out:?}");
    assert_eq!((out.plans_tried, out.mismatches, out.skills_executed), (2, 1, 2));
}

/// Sees everything right but for one atom, which its first look (view 0) gets wrong and is
/// unsure of (confidence 0.6); any other view gets it right. With `spare_first`, its very
/// first look (the task's initial state) is right too.
struct Squint<'d> {
    eyes: Features<'d>,
    atom: GroundAtom,
    spare_first: bool,
    looks: Cell<usize>,
}

impl<'d> Squint<'d> {
    fn new(domain: &'d Domain, atom: GroundAtom, spare_first: bool) -> Self {
        Squint { eyes: Features::new(domain, None), atom, spare_first, looks: Cell::new(0) }
    }
}

impl Squint<'_> {
    fn truth(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<AbstractState, LearnError> {
        let all = self.eyes.abstract_state(state)?;
        Ok(AbstractState::from_atoms(all.iter().filter(|a| wanted.is_none_or(|w| w.contains(a))).copied().collect()))
    }
}

impl Abstractor for Squint<'_> {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        self.eyes.abstract_state(state)
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let mut atoms = self.truth(state, wanted)?;
        let first = self.looks.replace(self.looks.get() + 1) == 0;
        if first && self.spare_first {
            return Ok(View { atoms, ..View::default() });
        }
        if !atoms.remove(&self.atom) {
            atoms.insert(self.atom);
        }
        let confidences = [(self.atom, 0.6)].into_iter().collect();
        Ok(View { atoms, confidences, ..View::default() })
    }

    fn reask(&self, state: &State, atoms: &[GroundAtom], _view: u32) -> Result<View, LearnError> {
        Ok(View { atoms: self.truth(state, Some(atoms))?, reasks: atoms.len() as u64, ..View::default() })
    }
}

fn reasking() -> ExecConfig {
    ExecConfig { reask: crate::abstraction::Reask { below: 0.5, max: 2 }, ..closed_loop() }
}

#[test]
fn a_failed_step_makes_its_preconditions_doubtful_and_other_views_set_them_right() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let locked = GroundAtom::new(domain.predicates.get("Locked").unwrap(), &[gate(0)]);
    // The first look always misses the lock: Open fails, and only other views tell why.
    let out = run_task(&env, &t, &domain, &Squint::new(&domain, locked, false), &reasking());
    assert!(out.solved, "{out:?}");
    assert_eq!(out.attempts[0].skills, ["Open(robby:robot, g0:gate)"]);
    assert_eq!(out.attempts[1].skills, ["Unlock(robby:robot, g0:gate)", "Open(robby:robot, g0:gate)"]);
    assert!(out.reasks > 0);
    // Without other views the robot never learns why Open failed.
    let once = ExecConfig { reask: crate::abstraction::Reask { below: 0.5, max: 0 }, ..closed_loop() };
    let blind = run_task(&env, &t, &domain, &Squint::new(&domain, locked, false), &once);
    assert!(!blind.solved, "{blind:?}");
}

#[test]
fn a_look_overrules_what_the_model_predicts_only_when_every_view_agrees() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let locked0 = GroundAtom::new(domain.predicates.get("Locked").unwrap(), &[gate(0)]);
    // After the initial look, every first look gets g0's lock wrong; after Unlock the other
    // views do not agree with it, so the prediction (unlocked) stands.
    let out = run_task(&env, &t, &domain, &Squint::new(&domain, locked0, true), &reasking());
    assert!(out.solved, "{out:?}");
    assert_eq!((out.plans_tried, out.mismatches, out.skills_executed), (1, 0, 2), "{out:?}");
    assert!(out.reasks > 0);
    // Taking the first look at its word, the robot sees a mismatch and replans.
    let once = ExecConfig { reask: crate::abstraction::Reask { below: 0.5, max: 0 }, ..closed_loop() };
    let gullible = run_task(&env, &t, &domain, &Squint::new(&domain, locked0, true), &once);
    assert!(gullible.mismatches > 0, "{gullible:?}");
}

#[test]
fn a_goal_the_robot_sees_but_does_not_reach_is_doubted_and_looked_at_again() {
    let env = Gates::new(1);
    let t = task(&env, &[false], &[0]);
    let domain = model(RIGHT);
    let open0 = GroundAtom::new(domain.predicates.get("IsOpen").unwrap(), &[gate(0)]);
    // The first look sees the closed gate open: nothing to do, says the model; the task is not
    // done, so the goal's atoms are asked again from other views, which see it closed.
    let out = run_task(&env, &t, &domain, &Squint::new(&domain, open0, false), &reasking());
    assert!(out.solved, "{out:?}");
    assert_eq!(out.attempts.len(), 2);
    assert!(out.attempts[0].skills.is_empty());
    assert_eq!(out.attempts[1].skills, ["Open(robby:robot, g0:gate)"]);
}

/// A model without Unlock: a locked gate cannot be opened.
const NO_KEY: &str = "(define (domain gates)
  (:requirements :strips :typing :negative-preconditions)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate) (Locked ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate)
    :precondition (and (not (Locked ?g)) (not (IsOpen ?g))) :effect (and (IsOpen ?g))))";

/// Always sees gate 0 locked, from every view, and is never sure of it.
struct SeesLocked<'d> {
    eyes: Features<'d>,
    locked: GroundAtom,
}

impl Abstractor for SeesLocked<'_> {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        self.eyes.abstract_state(state)
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let all = self.eyes.abstract_state(state)?;
        let mut atoms: AbstractState =
            AbstractState::from_atoms(all.iter().filter(|a| wanted.is_none_or(|w| w.contains(a))).copied().collect());
        atoms.insert(self.locked);
        Ok(View { atoms, confidences: [(self.locked, 0.6)].into_iter().collect(), ..View::default() })
    }

    fn reask(&self, state: &State, atoms: &[GroundAtom], _view: u32) -> Result<View, LearnError> {
        self.look(state, Some(atoms))
    }
}

#[test]
fn a_dead_end_plans_on_an_unsure_atom_the_other_way_round_once() {
    let env = Gates::new(1);
    let domain = model(NO_KEY);
    let locked = GroundAtom::new(domain.predicates.get("Locked").unwrap(), &[gate(0)]);
    let eyes = || SeesLocked { eyes: Features::new(&domain, None), locked };
    // The gate is not locked: assuming so, the robot opens it.
    let open = task(&env, &[false], &[0]);
    let out = run_task(&env, &open, &domain, &eyes(), &reasking());
    assert!(out.solved, "{out:?}");
    assert_eq!(out.attempts.last().unwrap().skills, ["Open(robby:robot, g0:gate)"]);
    // It is locked: the assumption fails once, and the task ends proved impossible from what
    // the robot sees, without trying the same assumption again.
    let shut = task(&env, &[true], &[0]);
    let out = run_task(&env, &shut, &domain, &eyes(), &reasking());
    assert!(!out.solved && out.proved_unreachable, "{out:?}");
    assert_eq!(out.skills_executed, 1, "{out:?}");
}

/// A model that believes opening one gate opens another (and may open an open gate).
const CROSSED: &str = "(define (domain gates)
  (:requirements :strips :typing)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Crossed :parameters (?r - robot ?g - gate ?h - gate) :precondition () :effect (and (IsOpen ?h)))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate) :precondition () :effect (and (IsOpen ?g))))";

#[test]
fn a_plan_that_ran_and_missed_the_goal_is_not_run_again() {
    let env = Gates::new(2);
    let t = task(&env, &[false, false], &[1]);
    let domain = model(CROSSED);
    let out = run(&env, &t, &domain, None);
    assert!(out.solved, "{out:?}");
    let plans: Vec<&Vec<String>> = out.attempts.iter().map(|a| &a.skills).collect();
    for (i, p) in plans.iter().enumerate() {
        assert!(!plans[..i].contains(p) || p.is_empty(), "plan {i} ran before: {plans:?}");
    }
}

/// Sees everything right but `atom`, which no look and no other view sees, saying so with
/// confidence `confidence`: a misjudgement no other view undoes.
struct Stubborn<'d> {
    eyes: Features<'d>,
    atom: GroundAtom,
    confidence: f64,
}

impl Stubborn<'_> {
    fn view(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let all = self.eyes.abstract_state(state)?;
        let mut atoms =
            AbstractState::from_atoms(all.iter().filter(|a| wanted.is_none_or(|w| w.contains(a))).copied().collect());
        atoms.remove(&self.atom);
        let confidences = [(self.atom, self.confidence)].into_iter().collect();
        Ok(View { atoms, confidences, ..View::default() })
    }
}

impl Abstractor for Stubborn<'_> {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        self.eyes.abstract_state(state)
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        self.view(state, wanted)
    }

    fn reask(&self, state: &State, atoms: &[GroundAtom], _view: u32) -> Result<View, LearnError> {
        Ok(View { reasks: atoms.len() as u64, ..self.view(state, Some(atoms))? })
    }
}

#[test]
fn a_failure_no_view_explains_is_put_down_to_the_least_sure_atom_it_read() {
    let env = Gates::new(1);
    let t = task(&env, &[true], &[0]);
    let domain = model(RIGHT);
    let locked = GroundAtom::new(domain.predicates.get("Locked").unwrap(), &[gate(0)]);
    // Every view misses the lock, at 0.9: Open fails, the views still say it could not
    // have, so the robot takes the lock as there after all, unlocks and opens.
    let eyes = Stubborn { eyes: Features::new(&domain, None), atom: locked, confidence: 0.9 };
    let out = run_task(&env, &t, &domain, &eyes, &reasking());
    assert!(out.solved, "{out:?}");
    assert_eq!(out.attempts[0].skills, ["Open(robby:robot, g0:gate)"]);
    assert_eq!(out.attempts[1].skills, ["Unlock(robby:robot, g0:gate)", "Open(robby:robot, g0:gate)"]);
    // An answer perception was sure of is not put down to a failure: the robot gets there
    // only through a dead end (no plan once Open is ruled out), which looks again first
    // (and, as this abstractor lists its sure answer among its confidences, assumes it).
    let sure = Stubborn { eyes: Features::new(&domain, None), atom: locked, confidence: 1.0 };
    let slow = run_task(&env, &t, &domain, &sure, &reasking());
    assert!(slow.solved, "{slow:?}");
    assert!(slow.reasks > out.reasks, "{} <= {}", slow.reasks, out.reasks);
}
