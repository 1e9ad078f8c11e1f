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

    /// A look at `wanted` (every atom when `None`): the true atoms among them (others may come
    /// along and mean nothing), and those whose answers were too unsure to decide after any
    /// re-asks. By default [`classify`](Self::classify), sure of everything.
    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<Look, Self::Error> {
        let mut atoms = self.classify(state)?;
        if let Some(wanted) = wanted {
            let wanted: std::collections::HashSet<&GroundAtom> = wanted.iter().collect();
            atoms.retain(|a| wanted.contains(a));
        }
        Ok(Look { atoms, ..Look::default() })
    }

    /// `atoms` asked again from another view (`view` > 0: the view-th re-ask); by default a
    /// look at them (a classifier without views answers the same).
    fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<Look, Self::Error> {
        let _ = view;
        self.look(state, Some(atoms))
    }

    /// Perception questions answered so far over the classifier's life (0 for classifiers
    /// that ask none): a task's count is the difference across it.
    fn questions_asked(&self) -> u64 {
        0
    }
}

/// What a [`Classifier::look`] saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Look {
    /// True atoms.
    pub atoms: Vec<GroundAtom>,
    /// Atoms whose answers stayed below the confidence asked for: neither true nor false.
    pub unsure: Vec<GroundAtom>,
    /// Questions asked again from another view for this look.
    pub reasks: u64,
    /// The confidence of each atom answered with less than certainty (the others are sure).
    pub confidences: Vec<(GroundAtom, f64)>,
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
