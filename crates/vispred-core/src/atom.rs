//! Ground atoms and abstract states (sets of ground atoms).
//!
//! A [`GroundAtom`] is a predicate id and up to [`MAX_ARITY`] object ids, stored inline so the
//! atom is `Copy`, hashes fast and sorts by predicate first.

use std::fmt;

use crate::object::{ObjectId, Objects};
use crate::predicate::{PredicateId, PredicateTable};

/// The largest predicate arity vispred supports.
pub const MAX_ARITY: usize = 8;

/// An argument tuple of at most [`MAX_ARITY`] objects. Unused slots are zero, so derived
/// equality, ordering and hashing agree with the logical tuple.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Args {
    len: u8,
    ids: [u32; MAX_ARITY],
}

impl Args {
    /// Panics if `ids` is longer than [`MAX_ARITY`]; tables refuse such predicates up front.
    #[inline]
    pub fn new(ids: &[ObjectId]) -> Self {
        assert!(ids.len() <= MAX_ARITY, "arity {} exceeds MAX_ARITY", ids.len());
        let mut a = Args { len: ids.len() as u8, ids: [0; MAX_ARITY] };
        for (slot, id) in a.ids.iter_mut().zip(ids) {
            *slot = id.0;
        }
        a
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    #[inline]
    pub fn get(&self, i: usize) -> ObjectId {
        debug_assert!(i < self.len());
        ObjectId(self.ids[i])
    }

    #[inline]
    pub fn iter(&self) -> impl Iterator<Item = ObjectId> + '_ {
        self.ids[..self.len()].iter().map(|&i| ObjectId(i))
    }

    #[inline]
    pub fn to_vec(&self) -> Vec<ObjectId> {
        self.iter().collect()
    }
}

impl fmt::Debug for Args {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.ids[..self.len()].iter()).finish()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GroundAtom {
    pub pred: PredicateId,
    pub args: Args,
}

impl GroundAtom {
    #[inline]
    pub fn new(pred: PredicateId, args: &[ObjectId]) -> Self {
        GroundAtom { pred, args: Args::new(args) }
    }

    /// `(name arg1 arg2)` with object names.
    pub fn display<'a>(&'a self, preds: &'a PredicateTable, objects: &'a Objects) -> impl fmt::Display + 'a {
        AtomDisplay { atom: self, preds, objects }
    }
}

struct AtomDisplay<'a> {
    atom: &'a GroundAtom,
    preds: &'a PredicateTable,
    objects: &'a Objects,
}

impl fmt::Display for AtomDisplay<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.preds.name(self.atom.pred))?;
        for o in self.atom.args.iter() {
            write!(f, " {}", self.objects.name(o))?;
        }
        write!(f, ")")
    }
}

/// A set of ground atoms, kept sorted and deduplicated: the abstract state of the paper.
/// Sorting by predicate first makes "all atoms of predicate P" a contiguous range.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct AbstractState {
    atoms: Vec<GroundAtom>,
}

impl AbstractState {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn from_atoms(mut atoms: Vec<GroundAtom>) -> Self {
        atoms.sort_unstable();
        atoms.dedup();
        AbstractState { atoms }
    }

    pub fn contains(&self, atom: &GroundAtom) -> bool {
        self.atoms.binary_search(atom).is_ok()
    }

    /// Inserts `atom`; returns `false` if it was already present.
    pub fn insert(&mut self, atom: GroundAtom) -> bool {
        match self.atoms.binary_search(&atom) {
            Ok(_) => false,
            Err(pos) => {
                self.atoms.insert(pos, atom);
                true
            }
        }
    }

    pub fn remove(&mut self, atom: &GroundAtom) -> bool {
        match self.atoms.binary_search(atom) {
            Ok(pos) => {
                self.atoms.remove(pos);
                true
            }
            Err(_) => false,
        }
    }

    pub fn len(&self) -> usize {
        self.atoms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.atoms.is_empty()
    }

    pub fn iter(&self) -> std::slice::Iter<'_, GroundAtom> {
        self.atoms.iter()
    }

    pub fn atoms(&self) -> &[GroundAtom] {
        &self.atoms
    }

    /// The atoms of one predicate (a contiguous, sorted slice).
    pub fn of_predicate(&self, pred: PredicateId) -> &[GroundAtom] {
        let lo = self.atoms.partition_point(|a| a.pred < pred);
        let hi = self.atoms.partition_point(|a| a.pred <= pred);
        &self.atoms[lo..hi]
    }

    /// Atoms in `self` but not in `other`.
    pub fn difference(&self, other: &AbstractState) -> Vec<GroundAtom> {
        self.atoms.iter().filter(|a| !other.contains(a)).copied().collect()
    }

    /// The atoms whose predicate satisfies `keep`.
    pub fn restricted(&self, mut keep: impl FnMut(PredicateId) -> bool) -> AbstractState {
        AbstractState { atoms: self.atoms.iter().filter(|a| keep(a.pred)).copied().collect() }
    }

    pub fn display<'a>(&'a self, preds: &'a PredicateTable, objects: &'a Objects) -> impl fmt::Display + 'a {
        StateDisplay { state: self, preds, objects }
    }
}

impl FromIterator<GroundAtom> for AbstractState {
    fn from_iter<I: IntoIterator<Item = GroundAtom>>(iter: I) -> Self {
        AbstractState::from_atoms(iter.into_iter().collect())
    }
}

struct StateDisplay<'a> {
    state: &'a AbstractState,
    preds: &'a PredicateTable,
    objects: &'a Objects,
}

impl fmt::Display for StateDisplay<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, a) in self.state.atoms.iter().enumerate() {
            if i > 0 {
                write!(f, " ")?;
            }
            write!(f, "{}", a.display(self.preds, self.objects))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn atom(p: u32, args: &[u32]) -> GroundAtom {
        GroundAtom::new(PredicateId(p), &args.iter().map(|&a| ObjectId(a)).collect::<Vec<_>>())
    }

    #[test]
    fn abstract_state_is_a_sorted_set() {
        let mut s = AbstractState::from_atoms(vec![atom(2, &[1]), atom(1, &[0, 1]), atom(2, &[1])]);
        assert_eq!(s.len(), 2);
        assert!(s.insert(atom(1, &[1, 0])));
        assert!(!s.insert(atom(1, &[1, 0])));
        assert_eq!(s.of_predicate(PredicateId(1)).len(), 2);
        assert_eq!(s.of_predicate(PredicateId(3)).len(), 0);
        assert!(s.remove(&atom(2, &[1])));
        assert!(!s.contains(&atom(2, &[1])));
    }

    #[test]
    fn args_compare_as_tuples() {
        assert_ne!(atom(0, &[0]), atom(0, &[0, 0]));
        assert!(atom(0, &[1]) < atom(0, &[2]));
    }
}
