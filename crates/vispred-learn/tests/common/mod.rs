//! A tiny world for the learner's tests: gates that open only when unlocked. The lock is a
//! visible feature, so feature thresholds can explain the failures; a distractor feature
//! (colour) varies at random. Nothing here needs perception. `setup` explores the gate tasks
//! once with the initial model.
#![allow(dead_code)]

use std::sync::Arc;

use vispred_core::{
    AbstractState, EnvError, Environment, Feature, GroundAtom, GroundSkill, ObjectId, Objects, Predicate,
    PredicateKind, PredicateTable, SkillOutcome, SkillSpec, Split, State, Task, TypeTable,
};
use vispred_learn::candidate::Pool;
use vispred_learn::data::Dataset;
use vispred_learn::explore::{ExploreConfig, ExploreModel, Renders, explore};
use vispred_learn::initial::{given_predicates, initial_domain, initial_hlas};
use vispred_learn::model::model_domain;
use vispred_learn::truth::{TruthContext, Truths};

pub const INITIAL: &str = "(define (domain gates)
  (:requirements :strips :typing)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate) :precondition () :effect (and (IsOpen ?g)))
  ;; vispred: skill Unlock ?r ?g
  (:action Unlock :parameters (?r - robot ?g - gate) :precondition () :effect (and)))";

/// The same world's HLAs with Open's effect unknown: no model plans for any task.
pub const INITIAL_NO_EFFECT: &str = "(define (domain gates)
  (:requirements :strips :typing)
  (:types robot gate)
  (:predicates (IsOpen ?g - gate))
  ;; vispred: skill Open ?r ?g
  (:action Open :parameters (?r - robot ?g - gate) :precondition () :effect (and))
  ;; vispred: skill Unlock ?r ?g
  (:action Unlock :parameters (?r - robot ?g - gate) :precondition () :effect (and)))";

pub struct Gates {
    types: Arc<TypeTable>,
    skills: Vec<SkillSpec>,
    goal_preds: PredicateTable,
    pub gates: usize,
    /// The chance that a gate starts locked.
    pub locked: f64,
    /// The initial model it gives.
    pub initial: &'static str,
}

impl Gates {
    pub fn new(gates: usize) -> Self {
        let mut t = TypeTable::new();
        let robot = t.add_with_features("robot", None, vec![Feature::visible("x")]).unwrap();
        let gate = t
            .add_with_features(
                "gate",
                None,
                vec![Feature::visible("open"), Feature::visible("locked"), Feature::visible("colour")],
            )
            .unwrap();
        let mut goal_preds = PredicateTable::new();
        goal_preds
            .add(Predicate {
                name: "IsOpen".into(),
                params: vec![gate],
                param_names: vec![],
                kind: PredicateKind::Primitive,
            })
            .unwrap();
        let skills = vec![
            SkillSpec { name: "Open".into(), params: vec![robot, gate] },
            SkillSpec { name: "Unlock".into(), params: vec![robot, gate] },
        ];
        Gates { types: Arc::new(t), skills, goal_preds, gates, locked: 0.5, initial: INITIAL }
    }

    fn state(&self, seed: u64) -> State {
        let mut o = Objects::new();
        o.add("robby", self.types.get("robot").unwrap(), 1).unwrap();
        for g in 0..self.gates {
            o.add(&format!("gate{g}"), self.types.get("gate").unwrap(), 2 + g as u32).unwrap();
        }
        let objects = Arc::new(o);
        let mut s = State::zeros(self.types.clone(), objects);
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 1000) as f64 / 1000.0
        };
        s.set(ObjectId(0), "x", next()).unwrap();
        for g in 0..self.gates {
            let id = ObjectId(1 + g as u32);
            s.set(id, "locked", if next() < self.locked { 1.0 } else { 0.0 }).unwrap();
            s.set(id, "colour", next()).unwrap();
        }
        s
    }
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
    fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError> {
        let base = if split == Split::Test { seed + 10_000 } else { seed };
        Ok((0..n)
            .map(|i| {
                let init = self.state(base * 1000 + i as u64);
                let goal =
                    vec![GroundAtom::new(vispred_core::PredicateId(0), &[ObjectId(1 + (i % self.gates) as u32)])];
                Task { init, goal }
            })
            .collect())
    }
    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        let g = skill.args[1];
        let mut next = state.clone();
        match skill.name.as_str() {
            "Open" if state.get(g, "locked").unwrap() < 0.5 && state.get(g, "open").unwrap() < 0.5 => {
                next.set(g, "open", 1.0).unwrap();
            }
            "Unlock" if state.get(g, "locked").unwrap() > 0.5 => {
                next.set(g, "locked", 0.0).unwrap();
            }
            _ => return Ok(SkillOutcome::Failure { reason: "nothing happened".into() }),
        }
        // The robot walks to the gate: a feature that changes but explains nothing.
        next.set(ObjectId(0), "x", (state.get(ObjectId(0), "x").unwrap() + 0.37).fract()).unwrap();
        Ok(SkillOutcome::Success(next))
    }
    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
        goal.iter().all(|a| state.get(a.args.get(0), "open").unwrap() > 0.5)
    }
    fn max_skill_calls(&self) -> Option<usize> {
        Some(100)
    }
    fn render(&self, state: &State) -> Result<vispred_core::Observation, EnvError> {
        Ok(vispred_core::Observation {
            width: 4,
            height: 4,
            rgb: vec![0; 48],
            labelled: vec![0; 48],
            mask: vec![0; 16],
            bboxes: vec![None; state.objects.len()],
            coverage: vec![],
        })
    }
    fn initial_model(&self) -> Option<&str> {
        Some(self.initial)
    }
    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        let mut out = Vec::new();
        for (id, p) in preds.iter() {
            if p.name != "IsOpen" {
                return Err(EnvError::Config(format!("`{}` is not given", p.name)));
            }
            for (o, obj) in state.objects.iter() {
                if state.types.name(obj.ty) == "gate" && state.get(o, "open").unwrap() > 0.5 {
                    out.push(GroundAtom::new(id, &[o]));
                }
            }
        }
        Ok(out)
    }
}

/// A backend for worlds without images: every assertion is an error (the gates need none).
pub struct NoPerception;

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

pub fn perception() -> vispred_learn::truth::Perception {
    vispred_learn::truth::Perception {
        backend: Arc::new(NoPerception),
        cache: None,
        max_per_request: 10,
        unsure_below: 0.0,
    }
}

/// The model's atoms of state `s` over the given predicates (what exploration plans from).
pub fn given_atoms(
    truths: &mut Truths,
    pool: &Pool,
    data: &Dataset,
    env: &Gates,
    given: &[u32],
    to_model: &dyn Fn(vispred_core::PredicateId) -> Option<vispred_core::PredicateId>,
    s: u32,
) -> AbstractState {
    truths.update(&TruthContext { pool, data, env, perception: &perception(), programs: None }, None);
    let atoms: Vec<GroundAtom> = truths
        .state_atoms(given, s)
        .into_iter()
        .filter_map(|a| to_model(a.pred).map(|q| GroundAtom { pred: q, args: a.args }))
        .collect();
    AbstractState::from_atoms(atoms)
}

/// Explores the gate tasks once with the initial model and proposes feature candidates.
pub fn setup(env: &Gates, n: usize) -> (Pool, Truths, Dataset, Vec<u32>) {
    let initial = initial_domain(env).unwrap();
    let pool = Pool::new(env.types(), &given_predicates(&initial, &env.types()).unwrap());
    let hlas = initial_hlas(&initial, &pool).unwrap();
    let tasks = env.tasks(Split::Train, n, 1).unwrap();
    let goals = tasks.iter().map(|t| t.goal.clone()).collect();
    let mut data = Dataset::new(goals);
    let mut truths = Truths::new();
    let given: Vec<u32> = vec![0];
    let (domain, to_model) = model_domain(&pool, &given, &hlas).unwrap();
    let mut abstract_init = |d: &mut Dataset, s: u32| Ok(given_atoms(&mut truths, &pool, d, env, &given, &to_model, s));
    let cfg = ExploreConfig::default();
    let model = ExploreModel { domain: &domain, relaxed: None, abstract_init: &mut abstract_init, novel: false };
    explore(env, &tasks, model, &mut data, &mut Renders::default(), &cfg, |_| {}).unwrap();
    (pool, truths, data, given)
}
