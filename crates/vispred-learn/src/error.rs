//! Errors of the learning crate.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A model that does not fit together (a predicate, HLA or program it names is missing
    /// or malformed), said in words.
    #[error("model: {0}")]
    Model(String),
    /// A classifier could not abstract a state.
    #[error("perception")]
    Perception(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("environment")]
    Env(#[from] vispred_core::EnvError),
    #[error("planner")]
    Plan(#[from] vispred_plan::PlanError),
    /// A file or folder that could not be written.
    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file that could not be read: missing, not a regular file, over its cap, outside its
    /// folder.
    #[error(transparent)]
    Input(#[from] vispred_core::input::InputError),
    /// MAPLE was given no training tasks.
    #[error("MAPLE needs training tasks")]
    NoTrainingTasks,
    /// The skills have no groundings over the training tasks' objects.
    #[error("the skills have no groundings over the training objects")]
    NoGroundings,
    /// ViLa was given a state without an image.
    #[error("ViLa needs a rendered initial state")]
    NoImage,
    /// The prompt or image of a request could not be made.
    #[error("preparing a request")]
    Prompt(#[from] vispred_perception::vlm::template::TemplateError),
    #[error("preparing an image")]
    Image(#[from] vispred_perception::vlm::images::ImageError),
    /// The vision-language model could not answer.
    #[error("the vision-language model")]
    Vlm(#[from] vispred_perception::vlm::VlmError),
    /// The VLM proposer failed (other than by spending its budget).
    #[error("proposing predicates")]
    Propose(#[source] crate::propose::vlm::dialogue::DialogueError),
}
