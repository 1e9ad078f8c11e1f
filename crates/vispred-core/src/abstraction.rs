//! `abstract_state()`: from a low-level state to the set of ground atoms that hold in it, by
//! classifying the primitive predicates and completing the derived ones to a fixed point.

use crate::atom::{AbstractState, GroundAtom};
use crate::derived::DerivedSet;
use crate::predicate::PredicateTable;
use crate::state::State;

/// Decides the primitive predicates of a state: feature tests, perception programs, or a
/// simulator's ground truth.
pub trait Classifier {
    type Error;
    /// Every true ground atom of the classifier's predicates in `state`.
    fn classify(&self, state: &State) -> Result<Vec<GroundAtom>, Self::Error>;
}

/// The abstract state of `state`: the classifier's primitive atoms plus all derived atoms.
pub fn abstract_state<C: Classifier + ?Sized>(
    state: &State,
    classifier: &C,
    derived: &DerivedSet,
    preds: &PredicateTable,
) -> Result<AbstractState, C::Error> {
    let primitive = AbstractState::from_atoms(classifier.classify(state)?);
    if derived.is_empty() {
        return Ok(primitive);
    }
    Ok(derived.evaluate(&primitive, &state.objects, &state.types, preds))
}
