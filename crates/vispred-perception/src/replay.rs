//! The replay backend: answers only what a previous run stored in the cache, under that run's
//! backend namespace. A miss is an error for that assertion, never a guess; the backend also
//! keeps the first miss ([`ReplayBackend::first_miss`]), so that a run whose learner or
//! evaluation takes an unanswered assertion as a failed predicate can still end in an error
//! naming the question.

use std::sync::{Arc, Mutex};

use vispred_nsp::Answer;

use crate::cache::{AssertionKey, Cache};
use crate::request::{AssertionRequest, Backend, BackendError, Judged};

/// The questions a replay could not answer: the first, and how many in all.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{question}` is not in the perception cache (replaying `{namespace}`){}", others(*.count))]
pub struct ReplayMiss {
    pub question: String,
    pub namespace: String,
    /// Misses in all, the first included.
    pub count: usize,
}

fn others(count: usize) -> String {
    match count {
        0 | 1 => String::new(),
        n => format!(", nor are {} other question(s)", n - 1),
    }
}

pub struct ReplayBackend {
    cache: Arc<Cache>,
    namespace: String,
    misses: Mutex<Option<ReplayMiss>>,
    /// Whether the replayed backend asked with context: then the run abstracted previous
    /// states, and the replay must ask the same questions to find them.
    context: bool,
}

impl ReplayBackend {
    /// Replays the answers stored under `namespace` (a backend's [`Backend::namespace`]).
    pub fn new(cache: Arc<Cache>, namespace: &str) -> Self {
        ReplayBackend { cache, namespace: namespace.to_string(), misses: Mutex::new(None), context: true }
    }

    /// The same, for a replayed backend that does (or does not) want context
    /// ([`Backend::wants_context`]): the replay asks what the run asked.
    pub fn with_context(self, wants: bool) -> Self {
        ReplayBackend { context: wants, ..self }
    }

    /// The first question this backend could not answer, with the count of all of them.
    pub fn first_miss(&self) -> Option<ReplayMiss> {
        self.misses.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn missed(&self, question: &str) {
        let mut m = self.misses.lock().unwrap_or_else(|e| e.into_inner());
        match m.as_mut() {
            Some(first) => first.count += 1,
            None => *m = Some(ReplayMiss { question: question.into(), namespace: self.namespace.clone(), count: 1 }),
        }
    }
}

impl Backend for ReplayBackend {
    fn wants_context(&self) -> bool {
        self.context
    }

    fn namespace(&self) -> String {
        self.namespace.clone()
    }

    fn describe(&self) -> String {
        format!("replay of `{}` from {}", self.namespace, self.cache.path())
    }

    fn answer(&self, request: &AssertionRequest<'_>) -> Result<Vec<Answer>, BackendError> {
        Ok(self.answer_judged(request)?.into_iter().map(|j| j.answer).collect())
    }

    /// The cached answers with the confidences stored with them.
    fn answer_judged(&self, request: &AssertionRequest<'_>) -> Result<Vec<Judged>, BackendError> {
        let state = request.state.fingerprint();
        let keys: Vec<AssertionKey> = request
            .assertions
            .iter()
            .map(|a| AssertionKey {
                namespace: self.namespace.clone(),
                state,
                crop: a.crop,
                text: a.text.clone(),
                view: a.view,
            })
            .collect();
        let found = self.cache.get_assertions(&keys)?;
        Ok(found
            .into_iter()
            .zip(&keys)
            .map(|(a, key)| match a {
                Some(a) => Judged { answer: Ok(a.answer), confidence: a.confidence },
                None => {
                    self.missed(&key.text);
                    Judged::certain(Err(format!("not in the perception cache (replaying `{}`)", self.namespace)))
                }
            })
            .collect())
    }
}
