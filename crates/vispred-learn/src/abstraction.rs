//! Abstracting states for a model: classify its primitive predicates (by any
//! [`Classifier`] — perception programs, or an environment's ground truth) and complete the
//! derived ones with the model's rules.

use vispred_core::{AbstractState, Classifier, Domain, Environment, GroundAtom, PredicateId, PredicateTable, State};
use vispred_perception::{Perceiver, PerceptionError};

use crate::error::LearnError;
use crate::execute::Abstractor;

/// A model's view of states: `classifier` decides the primitive atoms (with the model's
/// predicate ids), the model's derived rules the rest.
pub struct ModelAbstractor<'d, C> {
    pub domain: &'d Domain,
    pub classifier: C,
}

impl<C> Abstractor for ModelAbstractor<'_, C>
where
    C: Classifier,
    C::Error: std::error::Error + Send + Sync + 'static,
{
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError> {
        let atoms = self.classifier.classify(state).map_err(|e| LearnError::Perception(Box::new(e)))?;
        let primitive = AbstractState::from_atoms(atoms);
        Ok(if self.domain.derived.is_empty() {
            primitive
        } else {
            self.domain.derived.evaluate(&primitive, &state.objects, &state.types, &self.domain.predicates)
        })
    }
}

/// The given predicates (the paper's Ψ0), classified by the environment's ground truth
/// through [`Environment::classify_given`].
pub struct GivenClassifier<'e> {
    pub env: &'e dyn Environment,
    pub preds: PredicateTable,
}

impl Classifier for GivenClassifier<'_> {
    type Error = vispred_core::EnvError;

    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, vispred_core::EnvError> {
        self.env.classify_given(state, &self.preds)
    }
}

/// Perception programs as a classifier of a model's predicates: the perceiver's atoms are over
/// its own predicate table, mapped to the model's by name.
pub struct ProgramClassifier {
    pub perceiver: Perceiver,
    to_model: Vec<Option<PredicateId>>,
}

impl ProgramClassifier {
    /// `programs` is the table `NspSet::from_programs` returned; every program must be one of
    /// the model's primitive predicates with the same arity.
    pub fn new(perceiver: Perceiver, programs: &PredicateTable, model: &PredicateTable) -> Result<Self, LearnError> {
        let mut to_model = Vec::with_capacity(programs.len());
        for (_, p) in programs.iter() {
            let id = model.get(&p.name).ok_or_else(|| {
                LearnError::Model(format!("perception program `{}` is not a predicate of the model", p.name))
            })?;
            let m = model.pred(id);
            if m.params != p.params {
                return Err(LearnError::Model(format!(
                    "perception program `{}` has parameter types that differ from the model's",
                    p.name
                )));
            }
            to_model.push(Some(id));
        }
        Ok(ProgramClassifier { perceiver, to_model })
    }
}

impl Classifier for ProgramClassifier {
    type Error = PerceptionError;

    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, PerceptionError> {
        let atoms = self.perceiver.classify(state)?;
        Ok(atoms
            .into_iter()
            .filter_map(|a| {
                self.to_model.get(a.pred.index()).copied().flatten().map(|pred| GroundAtom { pred, args: a.args })
            })
            .collect())
    }
}

/// Why a learned model's classifier could not classify a state.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    /// The environment's ground truth of the given predicates failed.
    #[error(transparent)]
    Given(#[from] vispred_core::EnvError),
    /// The perception programs failed.
    #[error(transparent)]
    Programs(#[from] PerceptionError),
}

/// A learned model's view of states: the given predicates by the environment's ground truth,
/// the learned primitives by their perception programs (mapped to the model's ids by name).
pub struct ModelClassifier<'e> {
    given: GivenClassifier<'e>,
    /// Model id of each predicate of `given.preds`.
    given_ids: Vec<PredicateId>,
    programs: Option<ProgramClassifier>,
}

impl<'e> ModelClassifier<'e> {
    /// `given` names the model's given predicates.
    pub fn new(
        env: &'e dyn Environment,
        model: &PredicateTable,
        given: &[String],
        programs: Option<ProgramClassifier>,
    ) -> Result<Self, LearnError> {
        let mut preds = PredicateTable::new();
        let mut given_ids = Vec::new();
        for name in given {
            let id = model
                .get(name)
                .ok_or_else(|| LearnError::Model(format!("given predicate `{name}` is not in the model")))?;
            preds.add(model.pred(id).clone()).map_err(|e| LearnError::Model(e.to_string()))?;
            given_ids.push(id);
        }
        Ok(ModelClassifier { given: GivenClassifier { env, preds }, given_ids, programs })
    }
}

impl Classifier for ModelClassifier<'_> {
    type Error = ClassifyError;

    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, ClassifyError> {
        let mut out: Vec<GroundAtom> = if self.given_ids.is_empty() {
            Vec::new()
        } else {
            self.given
                .classify(state)?
                .into_iter()
                .map(|a| GroundAtom { pred: self.given_ids[a.pred.index()], args: a.args })
                .collect()
        };
        if let Some(p) = &self.programs {
            out.extend(p.classify(state)?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::Gates;

    /// A classifier's error is the source of the abstractor's, not flattened to text.
    #[test]
    fn a_classifier_error_is_kept_as_the_source() {
        let mut env = Gates::new(1);
        env.given_fails = true;
        let domain = crate::initial::initial_domain(&env).unwrap();
        let state = env.state(&[false], &[0.0]);
        let classifier = GivenClassifier { env: &env, preds: domain.predicates.clone() };
        let err = ModelAbstractor { domain: &domain, classifier }.abstract_state(&state).unwrap_err();
        assert_eq!(err.to_string(), "perception");
        let source = std::error::Error::source(&err).expect("a source");
        assert!(source.downcast_ref::<vispred_core::EnvError>().is_some(), "{source:?}");
        assert!(source.to_string().contains("the ground truth is down"), "{source}");
    }
}
