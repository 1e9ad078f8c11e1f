//! Abstracting a state with perception programs: the orchestration around an NSP session.
//! Each round's new assertions are looked up in the cache, the rest go to the backend in
//! batches of at most `max_per_request`, answers are stored, and the programs re-run.

use std::sync::{Arc, Mutex};

use vispred_core::{Classifier, GroundAtom, State};
use vispred_nsp::{Answer, AssertionQuery, CallError, Engine, Evaluation, NspSet, QueryRecord, Session, SessionConfig};

use crate::cache::{AssertionKey, Cache};
use crate::error::PerceptionError;
use crate::request::{Assertion, AssertionRequest, Backend, union};

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PerceiverConfig {
    /// Assertions per backend request (the paper's `max_evaluate_predicates` batches by
    /// predicate; this bounds the assertions themselves).
    pub max_per_request: usize,
    pub session: SessionConfig,
    /// Pass the previous state's truth values with each assertion, when the backend wants
    /// context (paper appendix B.1).
    pub include_prev_values: bool,
    /// How far back along the history previous states are abstracted for that context.
    pub history_depth: usize,
}

impl Default for PerceiverConfig {
    fn default() -> Self {
        PerceiverConfig {
            max_per_request: 10,
            session: SessionConfig::default(),
            include_prev_values: true,
            history_depth: 8,
        }
    }
}

/// Where an answer came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnswerSource {
    Cache,
    Backend,
    /// Never answered (the round bound was reached first).
    None,
}

/// An assertion a state's programs asked, and its answer.
#[derive(Clone, Debug, PartialEq)]
pub struct AnsweredAssertion {
    pub query: AssertionQuery,
    /// The atoms whose programs asked it.
    pub origins: Vec<GroundAtom>,
    pub answer: Option<Answer>,
    pub source: AnswerSource,
}

/// A state's abstraction and how it was obtained.
#[derive(Clone, Debug, PartialEq)]
pub struct Abstraction {
    pub evaluation: Evaluation,
    pub assertions: Vec<AnsweredAssertion>,
    /// Backend requests made for this state (cache hits need none).
    pub requests: usize,
    /// Backend requests made for the previous states abstracted as context.
    pub context_requests: usize,
}

impl Abstraction {
    pub fn atoms(&self) -> &[GroundAtom] {
        &self.evaluation.atoms
    }

    pub fn errors(&self) -> &[CallError] {
        &self.evaluation.errors
    }
}

/// Evaluates a predicate set on states, answering assertions from a cache and a backend.
pub struct Perceiver {
    set: NspSet,
    engine: Mutex<Box<dyn Engine>>,
    backend: Arc<dyn Backend>,
    cache: Option<Arc<Cache>>,
    config: PerceiverConfig,
    namespace: String,
}

impl Perceiver {
    pub fn new(
        set: NspSet,
        engine: Box<dyn Engine>,
        backend: Arc<dyn Backend>,
        cache: Option<Arc<Cache>>,
        config: PerceiverConfig,
    ) -> Result<Self, PerceptionError> {
        if config.max_per_request == 0 {
            return Err(PerceptionError::Config("max_per_request must be at least 1".into()));
        }
        if config.session.max_rounds == 0 {
            return Err(PerceptionError::Config("max_rounds must be at least 1".into()));
        }
        let namespace = backend.namespace();
        if namespace.is_empty() {
            return Err(PerceptionError::Config("the backend has an empty cache namespace".into()));
        }
        Ok(Perceiver { set, engine: Mutex::new(engine), backend, cache, config, namespace })
    }

    pub fn set(&self) -> &NspSet {
        &self.set
    }

    pub fn backend(&self) -> &dyn Backend {
        &*self.backend
    }

    /// The atoms that hold in `state`, the predicates that failed, and the assertions asked.
    pub fn abstract_state(&self, state: &State) -> Result<Abstraction, PerceptionError> {
        self.abstract_state_with(&self.set, state)
    }

    /// The same with another predicate set (for example candidates being scored). The engine
    /// keeps compiled programs across sets.
    pub fn abstract_state_with(&self, set: &NspSet, state: &State) -> Result<Abstraction, PerceptionError> {
        let (prev, context_requests) = self.previous(set, state, self.config.history_depth)?;
        let mut a = self.abstract_with(set, state, prev.as_ref())?;
        a.context_requests = context_requests;
        Ok(a)
    }

    /// The previous state's evaluation, when the backend wants it as context, and the requests
    /// it took.
    fn previous(
        &self,
        set: &NspSet,
        state: &State,
        depth: usize,
    ) -> Result<(Option<Evaluation>, usize), PerceptionError> {
        if !(self.backend.wants_context() && self.config.include_prev_values) || depth == 0 {
            return Ok((None, 0));
        }
        let Some(prev) = state.history.as_ref().and_then(|h| h.prev.as_ref()) else { return Ok((None, 0)) };
        let (before, requests) = self.previous(set, prev, depth - 1)?;
        let a = self.abstract_with(set, prev, before.as_ref())?;
        Ok((Some(a.evaluation), requests + a.requests))
    }

    fn abstract_with(
        &self,
        set: &NspSet,
        state: &State,
        prev: Option<&Evaluation>,
    ) -> Result<Abstraction, PerceptionError> {
        let mut session = Session::new(state, set, self.config.session.clone())?;
        // Held for the whole state: the engine's compiled programs and workers are not shared
        // between concurrent evaluations.
        let mut engine = self.engine.lock().unwrap_or_else(|p| p.into_inner());
        let fingerprint = state.fingerprint();
        let mut sources: Vec<AnswerSource> = Vec::new();
        let mut requests = 0;
        loop {
            let asked = session.run_round(&mut **engine);
            if asked.is_empty() {
                break;
            }
            sources.resize(session.queries().len(), AnswerSource::None);
            let misses = self.answer_from_cache(&mut session, &asked, &fingerprint, &mut sources)?;
            for chunk in misses.chunks(self.config.max_per_request) {
                requests += 1;
                self.answer_from_backend(&mut session, chunk, state, &fingerprint, prev)?;
                for &i in chunk {
                    sources[i] = AnswerSource::Backend;
                }
            }
        }
        let evaluation = session.finish();
        sources.resize(evaluation.queries.len(), AnswerSource::None);
        let assertions = evaluation
            .queries
            .iter()
            .zip(&sources)
            .map(|(q, s)| AnsweredAssertion {
                query: q.query.clone(),
                origins: q.origins.clone(),
                answer: q.answer.clone(),
                source: *s,
            })
            .collect();
        Ok(Abstraction { evaluation, assertions, requests, context_requests: 0 })
    }

    fn key(&self, fingerprint: &[u8; 32], q: &QueryRecord) -> AssertionKey {
        AssertionKey {
            namespace: self.namespace.clone(),
            state: *fingerprint,
            crop: q.query.crop,
            text: q.query.text.clone(),
        }
    }

    /// Answers what the cache knows; returns the rest.
    fn answer_from_cache(
        &self,
        session: &mut Session,
        asked: &[usize],
        fingerprint: &[u8; 32],
        sources: &mut [AnswerSource],
    ) -> Result<Vec<usize>, PerceptionError> {
        let Some(cache) = &self.cache else { return Ok(asked.to_vec()) };
        let keys: Vec<AssertionKey> = asked.iter().map(|&i| self.key(fingerprint, &session.queries()[i])).collect();
        let found = cache.get_assertions(&keys)?;
        let mut misses = Vec::new();
        for (&i, hit) in asked.iter().zip(found) {
            match hit {
                Some(b) => {
                    session.answer(i, Ok(b));
                    sources[i] = AnswerSource::Cache;
                }
                None => misses.push(i),
            }
        }
        Ok(misses)
    }

    /// One backend request for `chunk`; successful answers are cached.
    fn answer_from_backend(
        &self,
        session: &mut Session,
        chunk: &[usize],
        state: &State,
        fingerprint: &[u8; 32],
        prev: Option<&Evaluation>,
    ) -> Result<(), PerceptionError> {
        let request = self.request(state, chunk.iter().map(|&i| &session.queries()[i]), prev);
        let mut answers = self.backend.answer(&request)?.into_iter();
        let mut store = Vec::new();
        for &i in chunk {
            // A reply with too few answers is a per-assertion error, not a failed request.
            let answer = answers.next().unwrap_or_else(|| Err("the backend's reply had no answer for it".into()));
            if let Ok(b) = answer {
                store.push((self.key(fingerprint, &session.queries()[i]), b));
            }
            session.answer(i, answer);
        }
        if let Some(cache) = &self.cache {
            cache.put_assertions(&store)?;
        }
        Ok(())
    }

    fn request<'a, 'q>(
        &self,
        state: &'a State,
        queries: impl Iterator<Item = &'q QueryRecord>,
        prev: Option<&Evaluation>,
    ) -> AssertionRequest<'a> {
        let history = state.history.as_deref();
        let prev_state = history.and_then(|h| h.prev.as_deref());
        let assertions: Vec<Assertion> = queries
            .map(|q| Assertion {
                text: q.query.text.clone(),
                crop: q.query.crop,
                objects: q.query.objects.clone(),
                prev_value: prev.and_then(|p| q.origins.first().and_then(|a| p.truth(a))),
            })
            .collect();
        let prev_image_box = prev_state.and_then(|p| p.observation.as_ref()).and_then(|obs| {
            union(
                assertions.iter().flat_map(|a| &a.objects).filter_map(|o| obs.bboxes.get(o.index()).copied().flatten()),
            )
        });
        AssertionRequest {
            state,
            prev_state,
            prev_action: history.and_then(|h| h.skills.last()).map(String::as_str),
            image_box: union(assertions.iter().map(|a| a.crop)),
            prev_image_box,
            assertions,
        }
    }
}

/// Strict: any failed predicate makes classification fail (with the atoms that did hold).
impl Classifier for Perceiver {
    type Error = PerceptionError;

    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, PerceptionError> {
        let a = self.abstract_state(state)?;
        if a.evaluation.errors.is_empty() {
            Ok(a.evaluation.atoms)
        } else {
            Err(PerceptionError::Predicates { errors: a.evaluation.errors, atoms: a.evaluation.atoms })
        }
    }
}
