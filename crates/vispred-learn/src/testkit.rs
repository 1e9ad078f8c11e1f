//! Hand-made data for the learner's unit tests: a world of gates small enough that every
//! count, score and precondition a test asserts can be worked out by hand.
//!
//! One robot (`robby`, object 0) and gates `g0`, `g1`, … (objects 1, 2, …) with the visible
//! features `open`, `locked` and `colour`. `Open(robot, gate)` opens a closed, unlocked gate
//! and fails otherwise; `Unlock(robot, gate)` unlocks a locked one and fails otherwise. The
//! given predicate is `IsOpen(gate)`. Tasks are set by hand ([`Gates::task`]); candidates are
//! feature thresholds ([`Kit::threshold`]), decided natively, so no assertion is ever asked.

use std::sync::Arc;

use vispred_core::{
    EnvError, Environment, Feature, GroundAtom, GroundSkill, ObjectId, Objects, Observation, Predicate, PredicateId,
    PredicateKind, PredicateTable, SkillOutcome, SkillSpec, Split, State, Task, TypeId, TypeTable,
};

use crate::candidate::{CandId, Candidate, Pool, Provenance, Template};
use crate::data::Dataset;
use crate::explore::{Renders, Run, initial_state, record_run, run_plan};
use crate::initial::{given_predicates, initial_domain};
use crate::truth::{Perception, TruthContext, Truths};

pub(crate) const INITIAL: &str = "(define (domain gates)
  (:requirements :strips :typing)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate) :precondition () :effect (and (IsOpen ?g)))
  ;; vispred: skill Unlock ?r ?g
  (:action Unlock :parameters (?r - robot ?g - gate) :precondition () :effect (and)))";

pub(crate) const ROBOT: ObjectId = ObjectId(0);

/// Gate `i`'s object.
pub(crate) fn gate(i: u32) -> ObjectId {
    ObjectId(1 + i)
}

pub(crate) fn open(g: u32) -> GroundSkill {
    GroundSkill::new("Open", &[ROBOT, gate(g)])
}

pub(crate) fn unlock(g: u32) -> GroundSkill {
    GroundSkill::new("Unlock", &[ROBOT, gate(g)])
}

/// The gate world with the tasks added so far.
pub(crate) struct Gates {
    types: Arc<TypeTable>,
    objects: Arc<Objects>,
    skills: Vec<SkillSpec>,
    goal_preds: PredicateTable,
    tasks: Vec<Task>,
    /// The skill-call cap of an episode.
    pub cap: Option<usize>,
    /// When set, the ground truth of the given predicates fails.
    pub given_fails: bool,
}

impl Gates {
    pub fn new(gates: u32) -> Self {
        let mut t = TypeTable::new();
        let robot = t.add_with_features("robot", None, vec![]).unwrap();
        let features = vec![Feature::visible("open"), Feature::visible("locked"), Feature::visible("colour")];
        let gate_ty = t.add_with_features("gate", None, features).unwrap();
        let mut o = Objects::new();
        o.add("robby", robot, 1).unwrap();
        for g in 0..gates {
            o.add(&format!("g{g}"), gate_ty, 2 + g).unwrap();
        }
        let mut goal_preds = PredicateTable::new();
        let is_open = Predicate {
            name: "IsOpen".into(),
            params: vec![gate_ty],
            param_names: vec![],
            kind: PredicateKind::Primitive,
        };
        goal_preds.add(is_open).unwrap();
        let skills = vec![
            SkillSpec { name: "Open".into(), params: vec![robot, gate_ty] },
            SkillSpec { name: "Unlock".into(), params: vec![robot, gate_ty] },
        ];
        Gates {
            types: Arc::new(t),
            objects: Arc::new(o),
            skills,
            goal_preds,
            tasks: Vec::new(),
            cap: Some(100),
            given_fails: false,
        }
    }

    pub fn gate_type(&self) -> TypeId {
        self.types.get("gate").unwrap()
    }

    /// A state with every gate closed, gate `i` locked when `locked[i]` and of colour `colour[i]`.
    pub fn state(&self, locked: &[bool], colour: &[f64]) -> State {
        let mut s = State::zeros(self.types.clone(), self.objects.clone());
        for (i, (&l, &c)) in locked.iter().zip(colour).enumerate() {
            s.set(gate(i as u32), "locked", if l { 1.0 } else { 0.0 }).unwrap();
            s.set(gate(i as u32), "colour", c).unwrap();
        }
        s
    }

    /// Adds a task from `state` whose goal is gate `g` open; its index.
    pub fn task(&mut self, init: State, g: u32) -> usize {
        self.tasks.push(Task { init, goal: vec![GroundAtom::new(PredicateId(0), &[gate(g)])] });
        self.tasks.len() - 1
    }

    pub fn all_tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// An empty dataset for the tasks.
    pub fn dataset(&self) -> Dataset {
        Dataset::new(self.tasks.iter().map(|t| t.goal.clone()).collect())
    }
}

fn is(state: &State, o: ObjectId, feature: &str) -> bool {
    state.get(o, feature).unwrap() > 0.5
}

impl Environment for Gates {
    fn name(&self) -> &str {
        "gates"
    }
    fn types(&self) -> Arc<TypeTable> {
        self.types.clone()
    }
    fn skills(&self) -> &[SkillSpec] {
        &self.skills
    }
    fn goal_predicates(&self) -> &PredicateTable {
        &self.goal_preds
    }
    fn tasks(&self, _split: Split, n: usize, _seed: u64) -> Result<Vec<Task>, EnvError> {
        Ok(self.tasks.iter().take(n).cloned().collect())
    }
    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        let g = skill.args[1];
        let mut next = state.clone();
        match skill.name.as_str() {
            "Open" if !is(state, g, "locked") && !is(state, g, "open") => next.set(g, "open", 1.0).unwrap(),
            "Unlock" if is(state, g, "locked") => next.set(g, "locked", 0.0).unwrap(),
            _ => return Ok(SkillOutcome::Failure { reason: "nothing happened".into() }),
        }
        Ok(SkillOutcome::Success(next))
    }
    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
        goal.iter().all(|a| is(state, a.args.get(0), "open"))
    }
    fn max_skill_calls(&self) -> Option<usize> {
        self.cap
    }
    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        Ok(Observation {
            width: 1,
            height: 1,
            rgb: vec![0; 3],
            labelled: vec![0; 3],
            mask: vec![0; 1],
            bboxes: vec![None; state.objects.len()],
            coverage: vec![],
        })
    }
    fn initial_model(&self) -> Option<&str> {
        Some(INITIAL)
    }
    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        if self.given_fails {
            return Err(EnvError::Config("the ground truth is down".into()));
        }
        let mut out = Vec::new();
        for (id, p) in preds.iter() {
            assert_eq!(p.name, "IsOpen", "only IsOpen is given");
            for (o, obj) in state.objects.iter() {
                if obj.ty == self.gate_type() && is(state, o, "open") {
                    out.push(GroundAtom::new(id, &[o]));
                }
            }
        }
        Ok(out)
    }
}

/// A backend that is never asked: threshold candidates are decided natively.
struct NoPerception;

impl vispred_perception::Backend for NoPerception {
    fn namespace(&self) -> String {
        "none".into()
    }
    fn describe(&self) -> String {
        "no perception".into()
    }
    fn answer(
        &self,
        r: &vispred_perception::AssertionRequest<'_>,
    ) -> Result<Vec<vispred_nsp::Answer>, vispred_perception::BackendError> {
        Ok(vec![Err("this world has no perception".into()); r.assertions.len()])
    }
}

/// The gate world, a pool over it (the given `IsOpen` is candidate 0), the data recorded and
/// the truth table.
pub(crate) struct Kit {
    pub env: Gates,
    pub pool: Pool,
    pub data: Dataset,
    pub truths: Truths,
    pub renders: Renders,
    pub perception: Perception,
}

impl Kit {
    /// The world's tasks must be added before: the dataset is made for them.
    pub fn new(env: Gates) -> Self {
        let initial = initial_domain(&env).unwrap();
        let pool = Pool::new(env.types(), &given_predicates(&initial, &env.types()).unwrap());
        let data = env.dataset();
        let perception =
            Perception { backend: Arc::new(NoPerception), cache: None, max_per_request: 10, unsure_below: 0.0 };
        Kit { env, pool, data, truths: Truths::new(), renders: Renders::default(), perception }
    }

    /// A gate candidate true where `feature` is above (or below) `value`.
    pub fn threshold(&mut self, name: &str, feature: &str, above: bool, value: f64) -> CandId {
        let template = Template::Threshold { feature: feature.into(), above, value };
        self.add(name, vec![self.env.gate_type()], template)
    }

    pub fn add(&mut self, name: &str, params: Vec<TypeId>, template: Template) -> CandId {
        let cost = params.len() as f64 + 1.0;
        let c = Candidate { name: name.into(), params, template, cost, provenance: Provenance::default() };
        self.pool.add(c).unwrap()
    }

    /// Brings the truth table up to date with the pool and the data.
    pub fn update(&mut self) {
        self.update_only(None);
    }

    /// [`Kit::update`] of some candidates (and their dependencies) only.
    pub fn update_only(&mut self, only: Option<&[CandId]>) {
        let ctx = TruthContext {
            pool: &self.pool,
            data: &self.data,
            env: &self.env,
            perception: &self.perception,
            programs: None,
        };
        self.truths.update(&ctx, only);
    }

    /// Runs `plan` from task `task`'s initial state and records it as exploration does.
    pub fn record(&mut self, task: usize, plan: &[GroundSkill]) -> Run {
        let t = &self.env.all_tasks()[task];
        let init = initial_state(&self.env, &mut self.renders, t).unwrap();
        let run = run_plan(&self.env, &mut self.renders, &init, plan, &t.goal).unwrap();
        record_run(&mut self.data, task, &run);
        run
    }
}

/// The records selection and HLA learning are tested on, with the thresholds `Locked`,
/// `Colour` (colour above 0.5, a distractor) and `Unlocked`, in that order (ids 1, 2, 3):
/// * task 0 from A (g0 unlocked, colour 0.8; g1 locked, 0.3), goal g0: `Open g1` fails,
///   `Open g0` runs;
/// * task 1 from B (both unlocked; colours 0.2, 0.9), goal g1: `Unlock g0` fails, `Open g1` runs;
/// * task 2 from C (both locked; colours 0.7, 0.4), goal g1: `Open g0` fails, then
///   `Unlock g1` and `Open g1` run.
///
/// So Open ran 3 times (on unlocked gates of colours 0.8, 0.9 and 0.4) and failed twice (on
/// locked gates), Unlock ran once (on a locked gate) and failed once: 7 records.
pub(crate) fn gate_records() -> Kit {
    let mut env = Gates::new(2);
    let a = env.task(env.state(&[false, true], &[0.8, 0.3]), 0);
    let b = env.task(env.state(&[false, false], &[0.2, 0.9]), 1);
    let c = env.task(env.state(&[true, true], &[0.7, 0.4]), 1);
    let mut kit = Kit::new(env);
    kit.threshold("Locked", "locked", true, 0.5);
    kit.threshold("Colour", "colour", true, 0.5);
    kit.threshold("Unlocked", "locked", false, 0.5);
    kit.record(a, &[open(1)]);
    kit.record(a, &[open(0)]);
    kit.record(b, &[unlock(0)]);
    kit.record(b, &[open(1)]);
    kit.record(c, &[open(0)]);
    kit.record(c, &[unlock(1), open(1)]);
    kit.update();
    kit
}

pub(crate) const IS_OPEN: CandId = 0;
pub(crate) const LOCKED: CandId = 1;
pub(crate) const COLOUR: CandId = 2;
pub(crate) const UNLOCKED: CandId = 3;
