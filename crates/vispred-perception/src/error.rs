//! Errors of perception: configuration, the cache, a backend, or predicates that failed.

use vispred_core::GroundAtom;
use vispred_nsp::CallError;

use crate::cache::CacheError;
use crate::request::BackendError;

#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    #[error("perception configuration: {0}")]
    Config(String),
    #[error("perception cache: {0}")]
    Cache(#[from] CacheError),
    #[error("perception backend: {0}")]
    Backend(#[from] BackendError),
    #[error("{0}")]
    Session(#[from] vispred_nsp::SessionError),
    /// Some predicates failed on the state (only from the strict [`vispred_core::Classifier`]
    /// interface; `Perceiver::abstract_state` reports them alongside the atoms).
    #[error("{} predicate evaluation(s) failed; first: {}", .errors.len(), first(.errors))]
    Predicates { errors: Vec<CallError>, atoms: Vec<GroundAtom> },
}

fn first(errors: &[CallError]) -> String {
    errors.first().map_or_else(|| "(none)".to_string(), |e| e.to_string())
}
