//! Abstracting a state with perception programs: the orchestration around an NSP session.
//! Each round's new assertions are looked up in the cache, the rest go to the backend in
//! batches of at most `max_per_request`, answers are stored with their confidences, and the
//! programs re-run. A state can be abstracted whole, for some atoms only
//! ([`Perceiver::abstract_atoms`]), or for some atoms again from another view
//! ([`Perceiver::reask`]).

use std::sync::{Arc, Mutex};

use vispred_core::{BBox, Classifier, GroundAtom, State};
use vispred_nsp::{Answer, Engine, EntryKind, Evaluation, NspSet, QueryRecord, Session, SessionConfig};

pub use crate::abstraction::{Abstraction, AnswerSource, AnsweredAssertion};
use crate::cache::{AssertionKey, Cache, CachedAnswer};
use crate::error::PerceptionError;
use crate::request::{Assertion, AssertionRequest, Backend, Judged, union};

/// How much each re-ask widens a crop: this share of the crop's width (height) is added on
/// each side per view, so view k is (1 + 2·0.05·k) times as wide, clamped to the image. Little:
/// a re-ask is another look at the same thing, and a much wider crop makes small objects
/// smaller (simulated perception misjudges them more, as a VLM would).
pub const WIDEN_PER_VIEW: f64 = 0.05;

/// The crop asked for at `view` of a program's `crop` in a `width` × `height` image: view 0
/// is the crop itself; view k > 0 adds ⌈0.05·j·w⌉ pixels left and right and ⌈0.05·j·h⌉ below
/// and above (w, h the crop's size; j = 1 + (k − 1) mod 4), clamped to the image. A wider look shows more of the
/// objects' surroundings (and of objects the crop cut), as a VLM asked again would see.
pub fn widen(crop: BBox, width: u32, height: u32, view: u32) -> BBox {
    if view == 0 || width == 0 || height == 0 {
        return crop;
    }
    // Integer percent: the same crop on every platform. Views past the fourth cycle through
    // the first four crops (each view still asks afresh), so many re-asks do not shrink the
    // objects in view without end.
    let percent = (WIDEN_PER_VIEW * 100.0).round() as u64 * u64::from(1 + (view - 1) % 4);
    let grow = |size: u32| (u64::from(size).saturating_mul(percent).div_ceil(100)).min(u64::from(u32::MAX)) as u32;
    let (dx, dy) = (grow(crop.right.saturating_sub(crop.left) + 1), grow(crop.upper.saturating_sub(crop.lower) + 1));
    BBox {
        left: crop.left.saturating_sub(dx),
        lower: crop.lower.saturating_sub(dy),
        right: crop.right.saturating_add(dx).min(width - 1),
        upper: crop.upper.saturating_add(dy).min(height - 1),
    }
}

/// Which calls of a set a state's abstraction evaluates, and from which view it asks.
#[derive(Clone, Copy)]
struct Scope<'w> {
    /// `None`: every call.
    wanted: Option<&'w [GroundAtom]>,
    view: u32,
}

impl Scope<'_> {
    const FULL: Scope<'static> = Scope { wanted: None, view: 0 };
}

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
        self.abstract_scoped(set, state, Scope::FULL)
    }

    /// Only what `wanted` needs: the program calls of the wanted atoms of this perceiver's
    /// set, and for a wanted negation `NOT-P(o…)` its body `P(o…)` (see
    /// [`Session::for_atoms`]); atoms of predicates outside the set are ignored, so a caller
    /// wanting a model's derived atom passes the primitive atoms its rule reads.
    ///
    /// The contract: the result's `atoms()` are the true ones among the evaluated calls and
    /// their negations (an atom not wanted and not evaluated is absent, which says nothing
    /// of its truth); `evaluation.values` holds every decided one, `errors()` the evaluated
    /// calls that failed, `confidences()` and `questions()` what those calls asked. Answers
    /// are the ones a full [`abstract_state`](Self::abstract_state) gives (same cache keys).
    /// The previous states' values passed as context are restricted to the same atoms.
    pub fn abstract_atoms(&self, state: &State, wanted: &[GroundAtom]) -> Result<Abstraction, PerceptionError> {
        self.abstract_scoped(&self.set, state, Scope { wanted: Some(wanted), view: 0 })
    }

    /// Asks the assertions behind `atoms` again, from `view` (k > 0: the k-th re-ask) on the
    /// crops [`widen`] makes of the programs' own, and abstracts those atoms from the new
    /// answers alone (as [`abstract_atoms`](Self::abstract_atoms) does; combining them with
    /// the first look is the caller's choice). Re-asks are cached under their view, apart
    /// from view 0's answers; `view` 0 is `abstract_atoms` itself.
    pub fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<Abstraction, PerceptionError> {
        self.abstract_scoped(&self.set, state, Scope { wanted: Some(atoms), view })
    }

    fn abstract_scoped(&self, set: &NspSet, state: &State, scope: Scope<'_>) -> Result<Abstraction, PerceptionError> {
        // The context is the previous states' first look (view 0), over the same atoms.
        let context = Scope { view: 0, ..scope };
        let (prev, context_requests) = self.previous(set, state, self.config.history_depth, context)?;
        let mut a = self.abstract_with(set, state, prev.as_ref(), scope)?;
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
        scope: Scope<'_>,
    ) -> Result<(Option<Evaluation>, usize), PerceptionError> {
        if !(self.backend.wants_context() && self.config.include_prev_values) || depth == 0 {
            return Ok((None, 0));
        }
        let Some(prev) = state.history.as_ref().and_then(|h| h.prev.as_ref()) else { return Ok((None, 0)) };
        let (before, requests) = self.previous(set, prev, depth - 1, scope)?;
        let a = self.abstract_with(set, prev, before.as_ref(), scope)?;
        Ok((Some(a.evaluation), requests + a.requests))
    }

    fn abstract_with(
        &self,
        set: &NspSet,
        state: &State,
        prev: Option<&Evaluation>,
        scope: Scope<'_>,
    ) -> Result<Abstraction, PerceptionError> {
        let mut session = match scope.wanted {
            None => Session::new(state, set, self.config.session.clone())?,
            Some(wanted) => Session::for_atoms(state, set, self.config.session.clone(), wanted)?,
        };
        // Held for the whole state: the engine's compiled programs and workers are not shared
        // between concurrent evaluations.
        let mut engine = self.engine.lock().unwrap_or_else(|p| p.into_inner());
        let ask = Asking { state, fingerprint: state.fingerprint(), view: scope.view, prev };
        let mut got: Vec<Got> = Vec::new();
        let mut requests = 0;
        loop {
            let asked = session.run_round(&mut **engine);
            if asked.is_empty() {
                break;
            }
            got.resize(session.queries().len(), Got::NONE);
            let misses = self.answer_from_cache(&mut session, &asked, &ask, &mut got)?;
            for chunk in misses.chunks(self.config.max_per_request) {
                requests += 1;
                self.answer_from_backend(&mut session, chunk, &ask, &mut got)?;
            }
        }
        got.resize(session.queries().len(), Got::NONE);
        // An atom's confidence is the least of the answers its program read; which it read
        // without asking is known only by tracing, needless when every answer is certain.
        if got.iter().any(|g| g.confidence < 1.0) {
            session.trace_reads(&mut **engine);
        }
        let evaluation = session.finish();
        let assertions = evaluation
            .queries
            .iter()
            .zip(&got)
            .map(|(q, g)| {
                let mut query = q.query.clone();
                query.crop = ask.crop(q);
                AnsweredAssertion {
                    query,
                    origins: q.origins.clone(),
                    answer: q.answer.clone(),
                    source: g.source,
                    confidence: g.confidence,
                    view: scope.view,
                }
            })
            .collect();
        let negations = set
            .entries()
            .iter()
            .filter_map(|e| match e.kind {
                EntryKind::Negation(body) => Some((e.pred, set.entries()[body].pred)),
                EntryKind::Program(_) => None,
            })
            .collect();
        Ok(Abstraction { evaluation, assertions, requests, context_requests: 0, negations })
    }

    fn key(&self, ask: &Asking<'_>, q: &QueryRecord) -> AssertionKey {
        AssertionKey {
            namespace: self.namespace.clone(),
            state: ask.fingerprint,
            crop: ask.crop(q),
            text: q.query.text.clone(),
            view: ask.view,
        }
    }

    /// Answers what the cache knows; returns the rest.
    fn answer_from_cache(
        &self,
        session: &mut Session,
        asked: &[usize],
        ask: &Asking<'_>,
        got: &mut [Got],
    ) -> Result<Vec<usize>, PerceptionError> {
        let Some(cache) = &self.cache else { return Ok(asked.to_vec()) };
        let keys: Vec<AssertionKey> = asked.iter().map(|&i| self.key(ask, &session.queries()[i])).collect();
        let found = cache.get_assertions(&keys)?;
        let mut misses = Vec::new();
        for (&i, hit) in asked.iter().zip(found) {
            match hit {
                Some(h) => {
                    session.answer(i, Ok(h.answer));
                    got[i] = Got { source: AnswerSource::Cache, confidence: h.confidence };
                }
                None => misses.push(i),
            }
        }
        Ok(misses)
    }

    /// One backend request for `chunk`; successful answers are cached with their confidences.
    fn answer_from_backend(
        &self,
        session: &mut Session,
        chunk: &[usize],
        ask: &Asking<'_>,
        got: &mut [Got],
    ) -> Result<(), PerceptionError> {
        let request = self.request(ask, chunk.iter().map(|&i| &session.queries()[i]));
        let mut answers = self.backend.answer_judged(&request)?.into_iter();
        let mut store = Vec::new();
        for &i in chunk {
            // A reply with too few answers is a per-assertion error, not a failed request.
            let judged = answers
                .next()
                .unwrap_or_else(|| Judged::certain(Err("the backend's reply had no answer for it".into())));
            let (answer, confidence) = sanitise(judged);
            if let Ok(b) = answer {
                store.push((self.key(ask, &session.queries()[i]), CachedAnswer { answer: b, confidence }));
            }
            session.answer(i, answer);
            got[i] = Got { source: AnswerSource::Backend, confidence };
        }
        if let Some(cache) = &self.cache {
            cache.put_assertions(&store)?;
        }
        Ok(())
    }

    fn request<'a, 'q>(
        &self,
        ask: &Asking<'a>,
        queries: impl Iterator<Item = &'q QueryRecord>,
    ) -> AssertionRequest<'a> {
        let state = ask.state;
        let history = state.history.as_deref();
        let prev_state = history.and_then(|h| h.prev.as_deref());
        let assertions: Vec<Assertion> = queries
            .map(|q| Assertion {
                text: q.query.text.clone(),
                crop: ask.crop(q),
                objects: q.query.objects.clone(),
                prev_value: ask.prev.and_then(|p| q.origins.first().and_then(|a| p.truth(a))),
                view: ask.view,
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

/// One state being asked about: the state, its fingerprint, the view, the context.
struct Asking<'a> {
    state: &'a State,
    fingerprint: [u8; 32],
    view: u32,
    prev: Option<&'a Evaluation>,
}

impl Asking<'_> {
    /// The crop asked for a query of the programs, at this view.
    fn crop(&self, q: &QueryRecord) -> BBox {
        match self.state.observation.as_deref() {
            Some(obs) => widen(q.query.crop, obs.width, obs.height, self.view),
            None => q.query.crop,
        }
    }
}

/// How a query was answered: the source and the confidence.
#[derive(Clone, Copy)]
struct Got {
    source: AnswerSource,
    confidence: f64,
}

impl Got {
    const NONE: Got = Got { source: AnswerSource::None, confidence: 1.0 };
}

/// A backend's answer fit to keep: its confidence clamped into [0, 1], a NaN confidence an
/// error (nothing can be concluded from it, and the cache must not store it), an error's
/// confidence 1.
fn sanitise(j: Judged) -> (Answer, f64) {
    match j.answer {
        Err(e) => (Err(e), 1.0),
        Ok(_) if j.confidence.is_nan() => (Err("the backend's confidence in its answer is not a number".into()), 1.0),
        Ok(b) => (Ok(b), j.confidence.clamp(0.0, 1.0)),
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
