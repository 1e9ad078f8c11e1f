//! The five environments. Each module implements [`World`] — its types, skills, task
//! generator, scene, ground truth and judge — and [`Sim`] turns a world into a
//! [`vispred_core::Environment`], so skill-argument checking, goal tests, rendering, the skill
//! cap and descriptions are written once.

pub mod balance;
pub mod blocks;
pub mod coffee;
pub mod cover;
mod judge;
mod piles;

use std::sync::Arc;

use vispred_core::{
    EnvDescription, EnvError, Environment, GroundAtom, GroundSkill, Judge, JudgeError, ObjectId, Observation,
    PredicateId, PredicateTable, SettingInfo, SkillOutcome, SkillSpec, Split, State, Task, TypeId, TypeTable,
    VisualQuery,
};

use crate::config::CommonSettings;
use crate::render::{Rendered, Renderer, View};
use crate::rng::Rng;
use crate::truth::{GroundTruth, atom_holds};
use crate::world::Scene;

/// Test tasks draw from `seed + TEST_SEED_OFFSET`, as the reference's test rng does.
pub const TEST_SEED_OFFSET: u64 = 10_000;

/// The model files of an environment, as text: the oracle and the paper's initial model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Models {
    /// `models/<env>/oracle/domain.pddl`.
    pub oracle: &'static str,
    /// `models/<env>/initial/domain.pddl`.
    pub initial: &'static str,
    /// The oracle's perception programs, `models/<env>/oracle/predicates/*.star`, as (file name,
    /// source) in file-name order: one per primitive predicate of the oracle domain. They are
    /// text to this crate; the NSP runtime parses and runs them.
    pub oracle_predicates: &'static [(&'static str, &'static str)],
}

/// `(file name, source)` of the named `.star` files in `models/<env>/oracle/predicates/`.
macro_rules! oracle_predicates {
    ($env:literal, [$($name:literal),+ $(,)?]) => {
        &[$((
            concat!($name, ".star"),
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/models/", $env, "/oracle/predicates/", $name, ".star")),
        )),+]
    };
}
pub(crate) use oracle_predicates;

/// What every environment shares: identity, vocabulary, settings and the renderer.
pub struct Base {
    pub name: &'static str,
    pub summary: &'static str,
    pub types: Arc<TypeTable>,
    pub skills: Vec<SkillSpec>,
    pub goal_preds: PredicateTable,
    pub common: CommonSettings,
    pub settings: Vec<SettingInfo>,
    pub renderer: Renderer,
}

impl Base {
    /// The id of a type the environment declared (a typo is a bug in this crate).
    pub fn ty(&self, name: &str) -> TypeId {
        self.types.get(name).unwrap_or_else(|| panic!("environment {} declares type {name}", self.name))
    }

    pub fn goal_pred(&self, name: &str) -> PredicateId {
        self.goal_preds.get(name).unwrap_or_else(|| panic!("environment {} declares goal predicate {name}", self.name))
    }

    /// The index of `skill` in the skill list, after checking its arguments' count and types.
    fn check_skill(&self, state: &State, skill: &GroundSkill) -> Result<usize, EnvError> {
        let Some(i) = self.skills.iter().position(|s| s.name == skill.name) else {
            let names: Vec<&str> = self.skills.iter().map(|s| s.name.as_str()).collect();
            return Err(EnvError::Skill(format!(
                "environment `{}` has no skill `{}` (its skills: {})",
                self.name,
                skill.name,
                names.join(", ")
            )));
        };
        let spec = &self.skills[i];
        let want: Vec<&str> = spec.params.iter().map(|&t| self.types.name(t)).collect();
        let sig = format!("{}({})", spec.name, want.join(", "));
        if skill.args.len() != spec.params.len() {
            return Err(EnvError::Skill(format!("{sig} takes {} arguments, got {}", want.len(), skill.args.len())));
        }
        for (&a, &t) in skill.args.iter().zip(&spec.params) {
            if a.index() >= state.objects.len() {
                return Err(EnvError::Skill(format!("{sig}: object id {} is not in the state", a.0)));
            }
            let o = state.objects.object(a);
            if !self.types.is_subtype(o.ty, t) {
                return Err(EnvError::Skill(format!(
                    "{sig}: `{}` is a {}, not a {}",
                    o.name,
                    self.types.name(o.ty),
                    self.types.name(t)
                )));
            }
        }
        Ok(i)
    }
}

/// An environment's own behaviour; [`Sim`] supplies the rest of [`Environment`].
pub trait World: Send + Sync + 'static {
    fn base(&self) -> &Base;
    fn view(&self) -> &View;
    fn models(&self) -> Models;
    fn truth(&self) -> &dyn GroundTruth;
    /// `n` tasks of `split` drawn from `rng`.
    fn generate(&self, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError>;
    /// Runs skill number `skill` (its arguments already checked). A success returns the new
    /// state's features; a failure must leave `state` as it was.
    fn run(&self, state: &State, skill: usize, args: &[ObjectId]) -> SkillOutcome;
    fn scene(&self, state: &State) -> Scene;
    /// The truth of a visual query, before negation.
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError>;
    /// See [`Environment::setting_defaults`].
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &[]
    }
}

/// A [`World`] as an [`Environment`].
pub struct Sim<W: World> {
    world: W,
}

impl<W: World> Sim<W> {
    pub fn new(world: W) -> Self {
        Sim { world }
    }

    pub fn world(&self) -> &W {
        &self.world
    }
}

/// Environment behaviour only the simulator has: ground truth, scenes, labels, model files.
pub trait SimEnvironment: Environment {
    /// The judge of the generic visual vocabulary for this environment's true states. It is
    /// for simulated perception, which the caller wires up; learners never get it.
    fn judge(&self) -> Option<&dyn Judge>;
    fn ground_truth(&self) -> &dyn GroundTruth;
    fn models(&self) -> Models;
    fn settings(&self) -> &CommonSettings;
    /// The 3D scene a state is drawn as.
    fn scene(&self, state: &State) -> Scene;
    fn view(&self) -> View;
    /// A render with the labels it drew.
    fn render_labelled(&self, state: &State) -> Rendered;
    /// A render before labelling (image, mask, coverage).
    fn render_frame(&self, state: &State) -> vispred_marks::Frame {
        let o = self.render_labelled(state).observation;
        vispred_marks::Frame { width: o.width, height: o.height, rgb: o.rgb, mask: o.mask, coverage: o.coverage }
    }
}

impl<W: World> Environment for Sim<W> {
    fn name(&self) -> &str {
        self.world.base().name
    }

    fn types(&self) -> Arc<TypeTable> {
        self.world.base().types.clone()
    }

    fn skills(&self) -> &[SkillSpec] {
        &self.world.base().skills
    }

    fn goal_predicates(&self) -> &PredicateTable {
        &self.world.base().goal_preds
    }

    fn tasks(&self, split: Split, n: usize, seed: u64) -> Result<Vec<Task>, EnvError> {
        let seed = match split {
            Split::Train => seed,
            Split::Test => seed.wrapping_add(TEST_SEED_OFFSET),
        };
        self.world.generate(split, n, &mut Rng::new(seed))
    }

    fn execute(&self, state: &State, skill: &GroundSkill) -> Result<SkillOutcome, EnvError> {
        let i = self.world.base().check_skill(state, skill)?;
        Ok(match self.world.run(state, i, &skill.args) {
            SkillOutcome::Success(next) => SkillOutcome::Success(successor(next)),
            failure => failure,
        })
    }

    fn goal_holds(&self, state: &State, goal: &[GroundAtom]) -> bool {
        let preds = &self.world.base().goal_preds;
        goal.iter().all(|a| atom_holds(self.world.truth(), state, preds.name(a.pred), &a.args.to_vec()))
    }

    fn describe(&self) -> EnvDescription {
        let b = self.world.base();
        EnvDescription { summary: b.summary.to_string(), settings: b.settings.clone() }
    }

    fn default_num_tasks(&self, split: Split) -> usize {
        self.world.base().common.num_tasks(split)
    }

    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        self.world.setting_defaults()
    }

    fn max_skill_calls(&self) -> Option<usize> {
        Some(self.world.base().common.max_skill_calls)
    }

    fn render(&self, state: &State) -> Result<Observation, EnvError> {
        Ok(self.render_labelled(state).observation)
    }

    fn initial_model(&self) -> Option<&str> {
        Some(self.world.models().initial)
    }

    fn classify_given(&self, state: &State, preds: &PredicateTable) -> Result<Vec<GroundAtom>, EnvError> {
        let given = self.given_predicates();
        let truth = self.world.truth();
        let mut out = Vec::new();
        for (id, p) in preds.iter() {
            if !given.iter().any(|g| g.eq_ignore_ascii_case(&p.name)) {
                return Err(EnvError::Config(format!(
                    "`{}` is not a given predicate of {} (given: {})",
                    p.name,
                    self.name(),
                    given.join(", ")
                )));
            }
            let domains: Vec<Vec<ObjectId>> =
                p.params.iter().map(|&t| state.objects.of_type(&state.types, t)).collect();
            crate::truth::for_each_tuple(&domains, &mut Vec::new(), &mut |args| {
                if atom_holds(truth, state, &p.name, args) {
                    out.push(GroundAtom::new(id, args));
                }
            });
        }
        Ok(out)
    }
}

impl<W: World> Sim<W> {
    /// The names of the predicates of the initial model: what the learner is given.
    fn given_predicates(&self) -> Vec<String> {
        let text = self.world.models().initial;
        // The initial model is a file of this crate; tests check that it parses.
        let sexp = vispred_core::sexpr::parse_all(text, "initial model").map(|(s, _)| s).unwrap_or_default();
        given_names(&sexp)
    }
}

/// The predicate names declared in a domain's `(:predicates ...)` section.
fn given_names(sexp: &[vispred_core::sexpr::SExpr]) -> Vec<String> {
    let mut out = Vec::new();
    for top in sexp {
        let Some(items) = top.as_list() else { continue };
        for section in items {
            if section.head().is_some_and(|h| h.eq_ignore_ascii_case(":predicates")) {
                for decl in &section.as_list().unwrap_or_default()[1..] {
                    if let Some(name) = decl.head() {
                        out.push(name.to_string());
                    }
                }
            }
        }
    }
    out
}

impl<W: World> Judge for Sim<W> {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        self.world.judge(state, query)
    }
}

impl<W: World> SimEnvironment for Sim<W> {
    fn judge(&self) -> Option<&dyn Judge> {
        Some(self)
    }

    fn ground_truth(&self) -> &dyn GroundTruth {
        self.world.truth()
    }

    fn models(&self) -> Models {
        self.world.models()
    }

    fn settings(&self) -> &CommonSettings {
        &self.world.base().common
    }

    fn scene(&self, state: &State) -> Scene {
        self.world.scene(state)
    }

    fn view(&self) -> View {
        *self.world.view()
    }

    fn render_labelled(&self, state: &State) -> Rendered {
        let scene = self.world.scene(state);
        self.world.base().renderer.render(&scene, self.world.view(), state)
    }

    fn render_frame(&self, state: &State) -> vispred_marks::Frame {
        let scene = self.world.scene(state);
        self.world.base().renderer.frame(&scene, self.world.view(), state)
    }
}

/// A skill's successor as it leaves the environment: no observation or history yet, and bbox
/// features zero until it is observed, so a state's features never depend on past renders.
fn successor(mut next: State) -> State {
    next.observation = None;
    next.history = None;
    clear_bbox_features(&mut next);
    next
}

/// Zeroes every object's bbox features.
pub(crate) fn clear_bbox_features(state: &mut State) {
    let ids: Vec<ObjectId> = state.objects.iter().map(|(id, _)| id).collect();
    for id in ids {
        for f in vispred_core::BBOX_FEATURES {
            // Types without bbox features simply have nothing to clear.
            let _ = state.set(id, f, 0.0);
        }
    }
}

/// Adds the bbox features (visible) after each type's own features, as the reference does.
pub(crate) fn build_types(specs: &[(&str, &[(&str, bool)])]) -> Arc<TypeTable> {
    let mut t = TypeTable::new();
    for (name, feats) in specs {
        let mut features: Vec<vispred_core::Feature> = feats
            .iter()
            .map(
                |&(f, visible)| {
                    if visible { vispred_core::Feature::visible(f) } else { vispred_core::Feature::hidden(f) }
                },
            )
            .collect();
        features.extend(vispred_core::BBOX_FEATURES.iter().map(|f| vispred_core::Feature::visible(*f)));
        // Names are distinct literals of this crate.
        t.add_with_features(name, None, features).expect("distinct type names");
    }
    Arc::new(t)
}

/// A predicate table of `(name, parameter type names)`.
pub(crate) fn predicate_table(types: &TypeTable, preds: &[(&str, &[&str])]) -> PredicateTable {
    let mut table = PredicateTable::new();
    for (name, params) in preds {
        let params = params.iter().map(|p| types.get(p).expect("declared type")).collect();
        table
            .add(vispred_core::Predicate {
                name: name.to_string(),
                params,
                param_names: Vec::new(),
                kind: vispred_core::PredicateKind::Primitive,
            })
            .expect("distinct predicate names");
    }
    table
}

/// Skill specs of `(name, parameter type names)`.
pub(crate) fn skill_specs(types: &TypeTable, skills: &[(&str, &[&str])]) -> Vec<SkillSpec> {
    skills
        .iter()
        .map(|(name, params)| SkillSpec {
            name: name.to_string(),
            params: params.iter().map(|p| types.get(p).expect("declared type")).collect(),
        })
        .collect()
}

/// A failed skill.
pub(crate) fn failure(reason: impl Into<String>) -> SkillOutcome {
    SkillOutcome::Failure { reason: reason.into() }
}

/// Reads a feature the environment declared.
pub(crate) fn feat(state: &State, obj: ObjectId, name: &str) -> f64 {
    state.get(obj, name).unwrap_or_else(|e| panic!("{e}"))
}

/// Writes a feature the environment declared.
pub(crate) fn set_feat(state: &mut State, obj: ObjectId, name: &str, v: f64) {
    state.set(obj, name, v).unwrap_or_else(|e| panic!("{e}"));
}
