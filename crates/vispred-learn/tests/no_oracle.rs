//! Learning sees an environment only as a robot does. Here the simulator behind the learner's
//! view refuses — by panicking — everything a learner must not use: the oracle models and
//! their programs, the ground truth of non-given predicates, the judge, the scene. Learning
//! (and evaluating what it learned) runs to the end, so it used none of them. Simulated
//! perception gets its judge from a second copy of the environment, as the binary wires it.

use std::sync::Arc;

use vispred_core::{
    EnvDescription, EnvError, Environment, GroundAtom, GroundSkill, Judge, JudgeError, Observation, PredicateTable,
    SkillOutcome, SkillSpec, Split, State, Task, TypeTable, VisualQuery,
};
use vispred_learn::invent::{InventConfig, Invention, Quiet};
use vispred_learn::truth::Perception;
use vispred_perception::{SimBackend, SimConfig};
use vispred_sim::config::CommonSettings;
use vispred_sim::render::{Rendered, View};
use vispred_sim::world::Scene;
use vispred_sim::{EnvConfig, GroundTruth, LearnerView, Models, SimEnvironment, make_env, reveal};

/// Delegates what a learner may use; panics on the rest.
struct Spy(Box<dyn SimEnvironment>);

impl Environment for Spy {
    fn name(&self) -> &str {
        self.0.name()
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
    fn describe(&self) -> EnvDescription {
        self.0.describe()
    }
    fn default_num_tasks(&self, split: Split) -> usize {
        self.0.default_num_tasks(split)
    }
    fn max_skill_calls(&self) -> Option<usize> {
        self.0.max_skill_calls()
    }
    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        self.0.render(state)
    }
    fn initial_model(&self) -> Option<&str> {
        self.0.initial_model()
    }
    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        self.0.classify_given(state, preds)
    }
}

impl SimEnvironment for Spy {
    fn judge(&self) -> Option<&dyn Judge> {
        panic!("learning asked for the judge")
    }
    fn ground_truth(&self) -> &dyn GroundTruth {
        panic!("learning asked for the ground truth")
    }
    fn models(&self) -> Models {
        panic!("learning asked for the oracle models")
    }
    fn settings(&self) -> &CommonSettings {
        panic!("learning asked for the simulator's settings")
    }
    fn scene(&self, _: &State) -> Scene {
        panic!("learning asked for the scene")
    }
    fn view(&self) -> View {
        panic!("learning asked for the camera")
    }
    fn render_labelled(&self, _: &State) -> Rendered {
        panic!("learning asked for the labelled render")
    }
}

struct EnvJudge(Arc<dyn SimEnvironment>);

impl Judge for EnvJudge {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        self.0.judge().expect("a judge").judge(reveal(state).unwrap_or(state), query)
    }
}

#[test]
fn learning_never_touches_the_oracle_the_judge_or_hidden_state() {
    let spy: Arc<dyn SimEnvironment> = Arc::new(Spy(make_env("cover", &EnvConfig::new()).unwrap()));
    let view = LearnerView::new(spy);
    let judge: Arc<dyn SimEnvironment> = Arc::from(make_env("cover", &EnvConfig::new()).unwrap());
    let backend = Arc::new(SimBackend::new("cover", Arc::new(EnvJudge(judge)), SimConfig::default()).unwrap());
    let perception = Perception { backend, cache: None, max_per_request: 10, unsure_below: 0.0 };
    let tasks = view.tasks(Split::Train, 5, 1).unwrap();
    let cfg = InventConfig { max_iterations: 3, ..InventConfig::default() };
    let mut inv = Invention::new(&view, tasks, cfg, perception, None).unwrap();
    let learned = inv.run(None, &mut Quiet).unwrap();
    assert!(learned.solve_rate > 0.0);
    assert!(learned.set.len() > 1, "something was learned");
    // The states the learner holds have no hidden values.
    for s in inv.data().states() {
        let block = s.types.get("block").unwrap();
        for b in s.objects.of_type(&s.types, block) {
            assert_eq!(s.get(b, "grasp").unwrap(), 0.0, "hidden features read 0 in the learner's states");
        }
    }
}
