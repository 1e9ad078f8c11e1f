//! The learner's view of an environment: what a robot sees. States handed out carry only the
//! learner-visible features (hidden ones read 0); the true state rides along as an opaque
//! payload that only this crate can open, so skills run, renders draw and goals are checked
//! on the truth while a learner holding the view cannot read it. The view offers no judge,
//! no ground truth beyond the given predicates, and no oracle model.

use std::any::Any;
use std::sync::Arc;

use vispred_core::{
    EnvDescription, EnvError, Environment, GroundAtom, GroundSkill, Observation, Payload, PredicateTable, SkillOutcome,
    SkillSpec, Split, State, Task, TypeTable,
};

use crate::envs::SimEnvironment;

/// The true state behind a view's state.
#[derive(Debug)]
struct TrueState(State);

impl Payload for TrueState {
    fn fingerprint(&self) -> [u8; 32] {
        self.0.fingerprint()
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The true state behind `state` if it came from a [`LearnerView`]: for simulated perception,
/// which judges what the image shows from the truth.
pub fn reveal(state: &State) -> Option<&State> {
    state.payload.as_ref()?.as_any().downcast_ref::<TrueState>().map(|t| &t.0)
}

/// An environment as a learner may see it.
pub struct LearnerView {
    env: Arc<dyn SimEnvironment>,
}

impl LearnerView {
    pub fn new(env: Arc<dyn SimEnvironment>) -> Self {
        LearnerView { env }
    }

    /// The simulator behind the view (for whoever wires up simulated perception).
    pub fn inner(&self) -> &Arc<dyn SimEnvironment> {
        &self.env
    }

    /// `truth` as the learner sees it: hidden features zeroed, the truth as payload.
    fn mask(truth: State) -> State {
        let mut seen = truth.clone();
        seen.payload = None;
        let ids: Vec<_> = truth.objects.iter().map(|(id, o)| (id, o.ty)).collect();
        for (id, ty) in ids {
            for f in truth.types.ty(ty).features.iter().filter(|f| !f.visible) {
                // Every feature of the object's type exists.
                let _ = seen.set(id, &f.name, 0.0);
            }
        }
        let mut bare = truth;
        bare.observation = None;
        bare.history = None;
        seen.payload = Some(Arc::new(TrueState(bare)));
        seen
    }

    fn truth<'s>(&self, state: &'s State) -> Result<&'s State, EnvError> {
        reveal(state).ok_or_else(|| {
            EnvError::Skill(format!(
                "this state was not produced by environment `{}` (a learner can only act on states it was given)",
                self.env.name()
            ))
        })
    }
}

impl Environment for LearnerView {
    fn name(&self) -> &str {
        self.env.name()
    }

    fn types(&self) -> Arc<TypeTable> {
        self.env.types()
    }

    fn skills(&self) -> &[SkillSpec] {
        self.env.skills()
    }

    fn goal_predicates(&self) -> &PredicateTable {
        self.env.goal_predicates()
    }

    fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError> {
        Ok(self
            .env
            .tasks(split, n, seed)?
            .into_iter()
            .map(|t| Task { init: Self::mask(t.init), goal: t.goal })
            .collect())
    }

    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        Ok(match self.env.execute(self.truth(state)?, skill)? {
            SkillOutcome::Success(next) => SkillOutcome::Success(Self::mask(next)),
            failure => failure,
        })
    }

    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
        self.truth(state).is_ok_and(|t| self.env.goal_holds(t, goal))
    }

    fn describe(&self) -> EnvDescription {
        self.env.describe()
    }

    fn default_num_tasks(&self, split: Split) -> usize {
        self.env.default_num_tasks(split)
    }

    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        self.env.setting_defaults()
    }

    fn max_skill_calls(&self) -> Option<usize> {
        self.env.max_skill_calls()
    }

    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        self.env.render(self.truth(state)?)
    }

    fn initial_model(&self) -> Option<&str> {
        self.env.initial_model()
    }

    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        self.env.classify_given(self.truth(state)?, preds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EnvConfig, make_env};

    #[test]
    fn views_hide_hidden_features_but_act_render_and_judge_goals_on_the_truth() {
        let sim: Arc<dyn SimEnvironment> = Arc::from(make_env("cover-heavy", &EnvConfig::new()).unwrap());
        let view = LearnerView::new(sim.clone());
        let truth = sim.tasks(Split::Train, 3, 1).unwrap();
        let seen = view.tasks(Split::Train, 3, 1).unwrap();
        let heavy = |s: &State| -> Vec<f64> {
            let block = s.types.get("block").unwrap();
            s.objects.of_type(&s.types, block).into_iter().map(|b| s.get(b, "is_heavy").unwrap()).collect()
        };
        assert!(truth.iter().any(|t| heavy(&t.init).contains(&1.0)), "some block is heavy");
        for (t, s) in truth.iter().zip(&seen) {
            assert!(heavy(&s.init).iter().all(|&h| h == 0.0), "the view hides is_heavy");
            assert_eq!(reveal(&s.init).unwrap().fingerprint(), t.init.fingerprint());
            assert_ne!(s.init.fingerprint(), t.init.fingerprint());
            // Renders come from the truth (heavy blocks are drawn red).
            assert_eq!(view.render(&s.init).unwrap(), sim.render(&t.init).unwrap());
            assert_eq!(view.goal_holds(&s.init, &s.goal), sim.goal_holds(&t.init, &t.goal));
        }
        // Skills run on the truth: Pick fails on a heavy block exactly as in the simulator.
        let robot_free: Vec<_> = sim.skills().iter().map(|s| s.name.clone()).collect();
        assert!(robot_free.contains(&"Pick".to_string()));
        for (t, s) in truth.iter().zip(&seen) {
            let block = t.init.types.get("block").unwrap();
            for b in t.init.objects.of_type(&t.init.types, block) {
                let skill = GroundSkill::new("Pick", &[b]);
                let a = sim.execute(&t.init, &skill).unwrap();
                let v = view.execute(&s.init, &skill).unwrap();
                assert_eq!(a.is_success(), v.is_success());
                if let (SkillOutcome::Success(a), SkillOutcome::Success(v)) = (a, v) {
                    assert_eq!(reveal(&v).unwrap().fingerprint(), a.fingerprint());
                }
            }
        }
        // A state the learner made up cannot be acted on, and only given predicates classify.
        let made_up = State::zeros(seen[0].init.types.clone(), seen[0].init.objects.clone());
        assert!(view.execute(&made_up, &GroundSkill::new("Pick", &[vispred_core::ObjectId(2)])).is_err());
        let mut oracle_only = PredicateTable::new();
        let block = seen[0].init.types.get("block").unwrap();
        oracle_only
            .add(vispred_core::Predicate {
                name: "IsLight".into(),
                params: vec![block],
                param_names: vec![],
                kind: vispred_core::PredicateKind::Primitive,
            })
            .unwrap();
        let e = view.classify_given(&seen[0].init, &oracle_only).unwrap_err().to_string();
        assert!(e.contains("`IsLight` is not a given predicate"), "{e}");
    }
}
