//! The `Environment` trait: how planning and learning see a world. Learning never depends on
//! a concrete simulator, only on this trait, so another simulator (or a robot) can plug in.
//!
//! Besides tasks and skills, an environment may render states ([`Environment::render`],
//! [`Environment::observe`]), give the learner its initial model and ground-truth classifiers
//! of the given predicates, describe itself for `vispred envs describe`, and cap the skill
//! calls of an episode. It offers nothing more: how perception judges what a state shows is
//! wired into the perception backend by whoever builds it, so a learner holding an
//! `Environment` sees what a robot sees. [`Episode`] runs skills from a task's initial state, enforcing that cap
//! and keeping the [`History`] perception needs.

use std::sync::Arc;

use crate::atom::GroundAtom;
use crate::object::ObjectId;
use crate::predicate::PredicateTable;
use crate::state::{History, Observation, State};
use crate::types::{TypeId, TypeTable};

/// The four per-object features filled in from a render: the object's mask box in pixels,
/// origin at the bottom-left (the reference's `env_include_bbox_features`).
pub const BBOX_FEATURES: [&str; 4] = ["bbox_left", "bbox_right", "bbox_upper", "bbox_lower"];

/// A skill the robot has: a name and typed object arguments (continuous parameters, if any,
/// are chosen by the skill's own sampler).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SkillSpec {
    pub name: String,
    pub params: Vec<TypeId>,
}

/// A skill applied to objects.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GroundSkill {
    pub name: String,
    pub args: Vec<ObjectId>,
}

impl GroundSkill {
    pub fn new(name: impl Into<String>, args: &[ObjectId]) -> Self {
        GroundSkill { name: name.into(), args: args.to_vec() }
    }

    /// `Pick(robby:robot, block0:block)`: the form option histories and prompts use.
    pub fn label(&self, state: &State) -> String {
        let args: Vec<String> = self
            .args
            .iter()
            .map(|&a| {
                let o = state.objects.object(a);
                format!("{}:{}", o.name, state.types.name(o.ty))
            })
            .collect();
        format!("{}({})", self.name, args.join(", "))
    }
}

/// What executing a skill did. A failed skill leaves the state unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum SkillOutcome {
    Success(State),
    Failure { reason: String },
}

impl SkillOutcome {
    pub fn is_success(&self) -> bool {
        matches!(self, SkillOutcome::Success(_))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    Train,
    Test,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
        }
    }
}

/// A task: an initial low-level state and a goal over the environment's goal predicates.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub init: State,
    pub goal: Vec<GroundAtom>,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum EnvError {
    #[error("{0}")]
    Config(String),
    #[error("{0}")]
    Skill(String),
    /// An episode has used its per-task budget of skill calls.
    #[error("the episode reached its cap of {cap} skill calls")]
    SkillCap { cap: usize },
    #[error("{0}")]
    Render(String),
    /// An environment in another process failed or broke its protocol (docs/env-protocol.md):
    /// not a skill's failure but the run's end.
    #[error("{0}")]
    Process(String),
}

/// One setting an environment accepts (`--set KEY=VALUE`), with its current value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SettingInfo {
    pub key: String,
    pub value: String,
    pub doc: String,
}

/// What `vispred envs describe` prints beside the types, features and skills.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct EnvDescription {
    /// A paragraph on the world, its goals and what only the image shows.
    pub summary: String,
    pub settings: Vec<SettingInfo>,
}

pub trait Environment: Send + Sync {
    fn name(&self) -> &str;
    fn types(&self) -> Arc<TypeTable>;
    fn skills(&self) -> &[SkillSpec];
    /// The predicates goals are stated in (classified from the true state).
    fn goal_predicates(&self) -> &PredicateTable;
    /// `n` tasks of a split, deterministic in `seed`.
    fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError>;
    /// Runs a skill from `state`.
    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError>;
    /// Whether the goal atoms hold in the true state.
    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool;

    /// Summary and settings for `vispred envs describe`.
    fn describe(&self) -> EnvDescription {
        EnvDescription::default()
    }

    /// How many tasks of `split` an experiment uses unless told otherwise. The default is the
    /// paper's 50 for both splits; environments with fewer training tasks override it.
    fn default_num_tasks(&self, split: Split) -> usize {
        let _ = split;
        50
    }

    /// The run settings whose defaults differ in this environment, as (key, value) in the
    /// syntax of `--set KEY=VALUE` (`learn.iterations`, `plan.budget`; `vispred config keys`
    /// lists the keys). They apply over the settings' own defaults and under a config file
    /// and `--set`.
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &[]
    }

    /// The most skill calls one episode (one run from a task's initial state) may make;
    /// [`Episode`] enforces it. `None`: no cap.
    fn max_skill_calls(&self) -> Option<usize> {
        None
    }

    /// Renders `state`: image, labelled image, mask and boxes.
    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        let _ = state;
        Err(EnvError::Render(format!("environment `{}` cannot render states", self.name())))
    }

    /// `state` with its observation attached and the [`BBOX_FEATURES`] of every object whose
    /// type has them filled in from that observation (zeros for an object not in view).
    fn observe(&self, state: &State) -> Result<State, EnvError> {
        let obs = self.render(state)?;
        let mut out = state.clone();
        fill_bbox_features(&mut out, &obs);
        out.observation = Some(Arc::new(obs));
        Ok(out)
    }

    /// The model a learner starts from — the paper's given predicates Ψ0 and initial HLAs Ω0 —
    /// as PDDL domain text, if the environment has one.
    fn initial_model(&self) -> Option<&str> {
        None
    }

    /// The atoms of the given predicates that hold in `state`, decided by the environment's
    /// ground truth (the paper gives Ψ0 as ground-truth classifiers). `preds` are the
    /// predicates to classify, matched by name to those of [`Environment::initial_model`];
    /// asking for any other predicate is an error.
    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        let _ = (state, preds);
        Err(EnvError::Config(format!("environment `{}` gives no predicates", self.name())))
    }
}

/// Writes the mask boxes of `obs` into the bbox features of `state`.
pub fn fill_bbox_features(state: &mut State, obs: &Observation) {
    let ids: Vec<ObjectId> = state.objects.iter().map(|(id, _)| id).collect();
    for id in ids {
        let ty = state.objects.object(id).ty;
        if state.types.feature_index(ty, BBOX_FEATURES[0]).is_none() {
            continue;
        }
        let b = obs.bboxes.get(id.index()).copied().flatten().unwrap_or_default();
        for (name, v) in BBOX_FEATURES.iter().zip([b.left, b.right, b.upper, b.lower]) {
            // The feature exists (checked above for the first; types declare all four).
            let _ = state.set(id, name, f64::from(v));
        }
    }
}

/// A run of skills from a task's initial state: counts calls against the environment's cap,
/// records the [`History`] of every successor, and renders states when asked to.
pub struct Episode<'a> {
    env: &'a dyn Environment,
    state: State,
    calls: usize,
    observe: bool,
}

impl<'a> Episode<'a> {
    /// Starts at `init` (rendered first when `observe`).
    pub fn new(env: &'a dyn Environment, init: &State, observe: bool) -> Result<Self, EnvError> {
        let mut state = if observe { env.observe(init)? } else { init.clone() };
        if state.history.is_none() {
            state.history = Some(Arc::new(History::default()));
        }
        Ok(Episode { env, state, calls: 0, observe })
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    pub fn into_state(self) -> State {
        self.state
    }

    /// Skill calls made so far, failed ones included.
    pub fn calls(&self) -> usize {
        self.calls
    }

    /// Runs `skill`. On success the episode moves to the new state; on failure it stays. Past
    /// the cap every call is refused with [`EnvError::SkillCap`].
    pub fn step(&mut self, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        if let Some(cap) = self.env.max_skill_calls()
            && self.calls >= cap
        {
            return Err(EnvError::SkillCap { cap });
        }
        self.calls += 1;
        let outcome = self.env.execute(&self.state, skill)?;
        let SkillOutcome::Success(next) = outcome else {
            return Ok(outcome);
        };
        let mut next = if self.observe { self.env.observe(&next)? } else { next };
        let mut skills = self.state.history.as_ref().map(|h| h.skills.clone()).unwrap_or_default();
        skills.push(skill.label(&self.state));
        next.history = Some(Arc::new(History { skills, prev: Some(Arc::new(self.state.clone())) }));
        self.state = next.clone();
        Ok(SkillOutcome::Success(next))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::Objects;
    use crate::state::BBox;
    use crate::types::Feature;

    /// A counter that one skill increments up to 2; renders a fixed box.
    struct Counter {
        types: Arc<TypeTable>,
        skills: Vec<SkillSpec>,
        preds: PredicateTable,
    }

    impl Counter {
        fn new() -> Self {
            let mut t = TypeTable::new();
            let mut feats = vec![Feature::visible("n")];
            feats.extend(BBOX_FEATURES.iter().map(|f| Feature::visible(*f)));
            let thing = t.add_with_features("thing", None, feats).unwrap();
            Counter {
                types: Arc::new(t),
                skills: vec![SkillSpec { name: "Inc".into(), params: vec![thing] }],
                preds: PredicateTable::new(),
            }
        }

        fn state(&self) -> State {
            let mut o = Objects::new();
            o.add("c", self.types.get("thing").unwrap(), 7).unwrap();
            State::zeros(self.types.clone(), Arc::new(o))
        }
    }

    impl Environment for Counter {
        fn name(&self) -> &str {
            "counter"
        }
        fn types(&self) -> Arc<TypeTable> {
            self.types.clone()
        }
        fn skills(&self) -> &[SkillSpec] {
            &self.skills
        }
        fn goal_predicates(&self) -> &PredicateTable {
            &self.preds
        }
        fn tasks(&self, _: Split, n: usize, _: u64) -> Result<Vec<Task>, EnvError> {
            Ok(vec![Task { init: self.state(), goal: Vec::new() }; n])
        }
        fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
            let n = state.get(skill.args[0], "n").unwrap();
            if n >= 2.0 {
                return Ok(SkillOutcome::Failure { reason: "full".into() });
            }
            let mut next = state.clone();
            next.set(skill.args[0], "n", n + 1.0).unwrap();
            Ok(SkillOutcome::Success(next))
        }
        fn goal_holds(&self, _: &State, _: &[GroundAtom]) -> bool {
            true
        }
        fn max_skill_calls(&self) -> Option<usize> {
            Some(3)
        }
        fn render(&self, state: &State) -> Result<Observation, EnvError> {
            let b = BBox { left: 1, lower: 2, right: 3, upper: 4 };
            Ok(Observation {
                width: 1,
                height: 1,
                rgb: vec![0; 3],
                labelled: vec![0; 3],
                mask: vec![1],
                bboxes: vec![Some(b); state.objects.len()],
                coverage: vec![Default::default(); state.objects.len()],
            })
        }
    }

    #[test]
    fn episodes_count_calls_keep_history_and_observe() {
        let env = Counter::new();
        let s = env.state();
        let inc = GroundSkill::new("Inc", &[crate::ObjectId(0)]);
        let mut ep = Episode::new(&env, &s, true).unwrap();
        assert_eq!(ep.state().get(crate::ObjectId(0), "bbox_upper").unwrap(), 4.0);
        assert!(ep.step(&inc).unwrap().is_success());
        assert!(ep.step(&inc).unwrap().is_success());
        assert!(!ep.step(&inc).unwrap().is_success(), "a failure leaves the state");
        assert_eq!(ep.state().get(crate::ObjectId(0), "n").unwrap(), 2.0);
        assert_eq!(ep.step(&inc), Err(EnvError::SkillCap { cap: 3 }));
        let h = ep.state().history.clone().unwrap();
        assert_eq!(h.skills, vec!["Inc(c:thing)".to_string(); 2]);
        assert_eq!(h.prev.as_ref().unwrap().get(crate::ObjectId(0), "n").unwrap(), 1.0);
        assert!(ep.state().observation.is_some());
    }

    #[test]
    fn environments_without_a_renderer_say_so() {
        struct Blind(Counter);
        impl Environment for Blind {
            fn name(&self) -> &str {
                "blind"
            }
            fn types(&self) -> Arc<TypeTable> {
                self.0.types()
            }
            fn skills(&self) -> &[SkillSpec] {
                self.0.skills()
            }
            fn goal_predicates(&self) -> &PredicateTable {
                self.0.goal_predicates()
            }
            fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError> {
                self.0.tasks(split, n, seed)
            }
            fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
                self.0.execute(state, skill)
            }
            fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
                self.0.goal_holds(state, goal)
            }
        }
        let env = Blind(Counter::new());
        assert!(matches!(env.observe(&env.0.state()), Err(EnvError::Render(_))));
        assert!(env.initial_model().is_none() && env.max_skill_calls().is_none());
        assert!(env.classify_given(&env.0.state(), &PredicateTable::new()).is_err());
        assert_eq!(env.default_num_tasks(Split::Test), 50);
    }
}
