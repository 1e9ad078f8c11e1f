//! The `Environment` trait: how planning and learning see a world. Learning never depends on
//! a concrete simulator, only on this trait, so another simulator (or a robot) can plug in.

use std::sync::Arc;

use crate::atom::GroundAtom;
use crate::object::ObjectId;
use crate::predicate::PredicateTable;
use crate::state::State;
use crate::types::{TypeId, TypeTable};

/// A skill the robot has: a name and typed object arguments (continuous parameters, if any,
/// are chosen by the skill's own sampler).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SkillSpec {
    pub name: String,
    pub params: Vec<TypeId>,
}

/// A skill applied to objects.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct GroundSkill {
    pub name: String,
    pub args: Vec<ObjectId>,
}

/// What executing a skill did. A failed skill leaves the state unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum SkillOutcome {
    Success(State),
    Failure { reason: String },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    Train,
    Test,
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
}
