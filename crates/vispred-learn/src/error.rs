//! Errors of the learning crate.

#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("model: {0}")]
    Model(String),
    #[error("perception: {0}")]
    Perception(String),
    #[error("environment: {0}")]
    Env(#[from] vispred_core::EnvError),
    #[error("planner: {0}")]
    Plan(#[from] vispred_plan::PlanError),
    #[error("{0}")]
    Io(String),
    /// A file that could not be read: missing, not a regular file, over its cap, outside its
    /// folder.
    #[error(transparent)]
    Input(#[from] vispred_core::input::InputError),
    /// Settings that cannot work (no training tasks, a skill with no groundings).
    #[error("{0}")]
    Config(String),
    /// The VLM proposer failed (other than by spending its budget).
    #[error("proposing predicates")]
    Propose(#[source] crate::propose::vlm::dialogue::DialogueError),
}
