//! Abstracting states for a model: classify its primitive predicates (by any
//! [`Classifier`] — perception programs, or an environment's ground truth) and complete the
//! derived ones with the model's rules.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::atomic::{AtomicU64, Ordering};
use vispred_core::{AbstractState, Classifier, Domain, Environment, GroundAtom, PredicateId, PredicateTable, State};

use vispred_core::Look;
use vispred_perception::{Abstraction, Perceiver, PerceptionError};

use crate::error::LearnError;
use crate::execute::{Abstractor, View};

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
        Ok(self.complete(state, AbstractState::from_atoms(atoms)))
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let look = self.classifier.look(state, wanted).map_err(|e| LearnError::Perception(Box::new(e)))?;
        let primitive = AbstractState::from_atoms(look.atoms);
        // A partial look is of primitive atoms: the monitor completes derived ones itself.
        let atoms = if wanted.is_some() { primitive } else { self.complete(state, primitive) };
        Ok(View {
            atoms,
            unsure: look.unsure,
            reasks: look.reasks,
            confidences: look.confidences.into_iter().collect(),
        })
    }

    fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<View, LearnError> {
        let look = self.classifier.reask(state, atoms, view).map_err(|e| LearnError::Perception(Box::new(e)))?;
        Ok(View {
            atoms: AbstractState::from_atoms(look.atoms),
            unsure: look.unsure,
            reasks: look.reasks,
            confidences: look.confidences.into_iter().collect(),
        })
    }

    fn questions_asked(&self) -> u64 {
        self.classifier.questions_asked()
    }
}

impl<C> ModelAbstractor<'_, C> {
    fn complete(&self, state: &State, primitive: AbstractState) -> AbstractState {
        if self.domain.derived.is_empty() {
            primitive
        } else {
            self.domain.derived.evaluate(&primitive, &state.objects, &state.types, &self.domain.predicates)
        }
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

/// When a look asks again (docs/design.md §7): an answer whose confidence is below `below`
/// is asked again from up to `max` other views (wider crops), the most confident answer
/// kept; one still below `below` is unsure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reask {
    pub below: f64,
    pub max: u32,
}

impl Default for Reask {
    /// Never: every answer is taken as it comes, as the paper does.
    fn default() -> Self {
        Reask { below: 0.0, max: 0 }
    }
}

/// Perception programs as a classifier of a model's predicates: the perceiver's atoms are over
/// its own predicate table, mapped to the model's by name.
pub struct ProgramClassifier {
    pub perceiver: Perceiver,
    to_model: Vec<Option<PredicateId>>,
    /// Model predicate id to the perceiver's.
    from_model: HashMap<PredicateId, PredicateId>,
    /// Questions answered over the classifier's life.
    asked: AtomicU64,
    reask: Reask,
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
        let from_model =
            to_model.iter().enumerate().filter_map(|(i, m)| Some(((*m)?, PredicateId(i as u32)))).collect();
        Ok(ProgramClassifier { perceiver, to_model, from_model, asked: AtomicU64::new(0), reask: Reask::default() })
    }

    /// The same classifier, re-asking unsure answers as `reask` says when it looks.
    pub fn with_reask(self, reask: Reask) -> Self {
        ProgramClassifier { reask, ..self }
    }

    fn to_model(&self, atoms: impl IntoIterator<Item = GroundAtom>) -> Vec<GroundAtom> {
        atoms
            .into_iter()
            .filter_map(|a| {
                self.to_model.get(a.pred.index()).copied().flatten().map(|pred| GroundAtom { pred, args: a.args })
            })
            .collect()
    }

    fn counted(&self, a: Abstraction) -> Abstraction {
        self.asked.fetch_add(a.questions() as u64, Ordering::Relaxed);
        a
    }

    /// The atoms of a look, re-asked as [`Reask`] says: (true atoms, unsure atoms, questions
    /// re-asked), over the perceiver's predicates.
    fn look_programs(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<Look, PerceptionError> {
        let first = self.counted(match wanted {
            Some(w) => self.perceiver.abstract_atoms(state, w)?,
            None => self.perceiver.abstract_state(state)?,
        });
        let mut truth: BTreeMap<GroundAtom, (bool, f64)> = BTreeMap::new();
        let held: HashSet<&GroundAtom> = first.atoms().iter().collect();
        for (atom, c) in first.confidences() {
            truth.insert(atom, (held.contains(&atom), c));
        }
        let mut atoms: Vec<GroundAtom> = first.atoms().to_vec();
        let mut reasks = 0;
        let low = |truth: &BTreeMap<GroundAtom, (bool, f64)>| -> Vec<GroundAtom> {
            truth.iter().filter(|(_, (_, c))| *c < self.reask.below).map(|(a, _)| *a).collect()
        };
        for view in 1..=self.reask.max {
            let unsure = low(&truth);
            if unsure.is_empty() {
                break;
            }
            let again = self.counted(self.perceiver.reask(state, &unsure, view)?);
            reasks += again.questions() as u64;
            let held: HashSet<&GroundAtom> = again.atoms().iter().collect();
            for (atom, c) in again.confidences() {
                if let Some(t) = truth.get_mut(&atom).filter(|t| c > t.1) {
                    *t = (held.contains(&atom), c);
                }
            }
        }
        if reasks > 0 {
            // The re-asked atoms hold as their most confident answer says.
            atoms.retain(|a| truth.get(a).is_none_or(|t| t.0));
            let now: HashSet<GroundAtom> = atoms.iter().cloned().collect();
            atoms.extend(truth.iter().filter(|(a, t)| t.0 && !now.contains(*a)).map(|(a, _)| *a));
        }
        let confidences = truth.iter().filter(|(_, t)| t.1 < 1.0).map(|(a, t)| (*a, t.1)).collect();
        Ok(Look { atoms, unsure: low(&truth), reasks, confidences })
    }

    /// A look over the perceiver's predicates in the model's.
    fn in_model(&self, look: Look) -> Look {
        let confidences =
            look.confidences.into_iter().filter_map(|(a, c)| self.to_model([a]).pop().map(|a| (a, c))).collect();
        Look { atoms: self.to_model(look.atoms), unsure: self.to_model(look.unsure), reasks: look.reasks, confidences }
    }

    fn ours(&self, atoms: &[GroundAtom]) -> Vec<GroundAtom> {
        atoms
            .iter()
            .filter_map(|a| self.from_model.get(&a.pred).map(|&pred| GroundAtom { pred, args: a.args }))
            .collect()
    }
}

impl Classifier for ProgramClassifier {
    type Error = PerceptionError;

    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, PerceptionError> {
        let a = self.counted(self.perceiver.abstract_state(state)?);
        if !a.evaluation.errors.is_empty() {
            return Err(PerceptionError::Predicates { errors: a.evaluation.errors, atoms: a.evaluation.atoms });
        }
        Ok(self.to_model(a.evaluation.atoms))
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<Look, PerceptionError> {
        let ours = wanted.map(|w| self.ours(w));
        let look = self.look_programs(state, ours.as_deref())?;
        Ok(self.in_model(look))
    }

    fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<Look, PerceptionError> {
        let again = self.counted(self.perceiver.reask(state, &self.ours(atoms), view)?);
        let confidences = again.confidences().into_iter().filter(|(_, c)| *c < 1.0).collect();
        let look =
            Look { atoms: again.atoms().to_vec(), unsure: Vec::new(), reasks: again.questions() as u64, confidences };
        Ok(self.in_model(look))
    }

    fn questions_asked(&self) -> u64 {
        self.asked.load(Ordering::Relaxed)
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

    fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<Look, ClassifyError> {
        // The given predicates are the environment's truth: asking again changes nothing.
        let mut look = self.given_look(state, Some(atoms))?;
        if let Some(p) = &self.programs {
            let again = p.reask(state, atoms, view)?;
            look.atoms.extend(again.atoms);
            look = Look { reasks: again.reasks, confidences: again.confidences, unsure: again.unsure, ..look };
        }
        Ok(look)
    }

    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<Look, ClassifyError> {
        let mut look = match &self.programs {
            Some(p) => p.look(state, wanted)?,
            None => Look::default(),
        };
        look.atoms.extend(self.given_look(state, wanted)?.atoms);
        Ok(look)
    }

    fn questions_asked(&self) -> u64 {
        self.programs.as_ref().map_or(0, |p| p.questions_asked())
    }
}

impl ModelClassifier<'_> {
    /// The given predicates' atoms among `wanted`: the environment's truth, sure, and asked
    /// of nobody.
    fn given_look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<Look, ClassifyError> {
        let mut look = Look::default();
        if !self.given_ids.is_empty() {
            let mut atoms: Vec<GroundAtom> = self
                .given
                .classify(state)?
                .into_iter()
                .map(|a| GroundAtom { pred: self.given_ids[a.pred.index()], args: a.args })
                .collect();
            if let Some(w) = wanted {
                let w: HashSet<&GroundAtom> = w.iter().collect();
                atoms.retain(|a| w.contains(a));
            }
            look.atoms.extend(atoms);
        }
        Ok(look)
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
