//! What abstracting a state yields: the evaluation, every assertion asked with its answer,
//! where the answer came from and how sure its backend was, and what it cost.

use std::collections::BTreeMap;

use vispred_core::{GroundAtom, PredicateId};
use vispred_nsp::{Answer, AssertionQuery, CallError, Evaluation};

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
    /// The assertion as asked: for a re-ask (`view` > 0), with its widened crop.
    pub query: AssertionQuery,
    /// The atoms whose programs asked it.
    pub origins: Vec<GroundAtom>,
    pub answer: Option<Answer>,
    pub source: AnswerSource,
    /// The backend's (or the cache's stored) confidence in the answer, in [0, 1]; 1 for an
    /// answer given without one, for an error and for no answer.
    pub confidence: f64,
    /// 0 for the program's own crop, k > 0 for the k-th re-ask.
    pub view: u32,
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
    /// (negation, body) predicate pairs of the set: a negation is as sure as its body.
    pub(crate) negations: Vec<(PredicateId, PredicateId)>,
}

impl Abstraction {
    pub fn atoms(&self) -> &[GroundAtom] {
        &self.evaluation.atoms
    }

    pub fn errors(&self) -> &[CallError] {
        &self.evaluation.errors
    }

    /// Every decided atom whose program asked an assertion (true or false), with the least
    /// confidence of the answers its program was given; a negation has its body's. Atoms
    /// decided without a question are not in the map: they are certain.
    pub fn confidences(&self) -> BTreeMap<GroundAtom, f64> {
        let mut out: BTreeMap<GroundAtom, f64> = BTreeMap::new();
        for a in self.assertions.iter().filter(|a| matches!(a.answer, Some(Ok(_)))) {
            for atom in a.origins.iter().filter(|o| self.evaluation.values.contains_key(o)) {
                let c = out.entry(*atom).or_insert(1.0);
                *c = c.min(a.confidence);
            }
        }
        let bodies: Vec<(GroundAtom, f64)> = out.iter().map(|(a, c)| (*a, *c)).collect();
        for &(negation, body) in &self.negations {
            for (atom, c) in bodies.iter().filter(|(a, _)| a.pred == body) {
                let not = GroundAtom { pred: negation, args: atom.args };
                if self.evaluation.values.contains_key(&not) {
                    out.insert(not, *c);
                }
            }
        }
        out
    }

    /// The assertions answered for this state, from the cache or the backend (the context's
    /// previous states not counted): the questions it took.
    pub fn questions(&self) -> usize {
        self.assertions.iter().filter(|a| a.source != AnswerSource::None).count()
    }
}
