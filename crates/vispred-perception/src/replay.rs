//! The replay backend: answers only what a previous run stored in the cache, under that run's
//! backend namespace. A miss is an error for that assertion, never a guess.

use std::sync::Arc;

use vispred_nsp::Answer;

use crate::cache::{AssertionKey, Cache};
use crate::request::{AssertionRequest, Backend, BackendError};

pub struct ReplayBackend {
    cache: Arc<Cache>,
    namespace: String,
}

impl ReplayBackend {
    /// Replays the answers stored under `namespace` (a backend's [`Backend::namespace`]).
    pub fn new(cache: Arc<Cache>, namespace: &str) -> Self {
        ReplayBackend { cache, namespace: namespace.to_string() }
    }
}

impl Backend for ReplayBackend {
    fn namespace(&self) -> String {
        self.namespace.clone()
    }

    fn describe(&self) -> String {
        format!("replay of `{}` from {}", self.namespace, self.cache.path())
    }

    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        let state = request.state.fingerprint();
        let keys: Vec<AssertionKey> = request
            .assertions
            .iter()
            .map(|a| AssertionKey { namespace: self.namespace.clone(), state, crop: a.crop, text: a.text.clone() })
            .collect();
        let found = self.cache.get_assertions(&keys)?;
        Ok(found
            .into_iter()
            .map(|a| a.ok_or_else(|| format!("not in the perception cache (replaying `{}`)", self.namespace)))
            .collect())
    }
}
