//! Predicates: a name and typed parameters. Primitive predicates are computed from the raw
//! state (by a classifier outside this crate); derived ones from other predicates' atoms.

use std::collections::HashMap;

use crate::error::CoreError;
use crate::types::TypeId;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PredicateId(pub u32);

impl PredicateId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PredicateKind {
    /// Read off the state: a classifier (feature test, perception program) decides its atoms.
    /// In a PDDL domain these are the ordinary fluents and static facts.
    Primitive,
    /// Defined by `:derived` rules over other predicates' atoms.
    Derived,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Predicate {
    pub name: String,
    pub params: Vec<TypeId>,
    /// Parameter names as written (`?x`), for printing; may be empty.
    pub param_names: Vec<String>,
    pub kind: PredicateKind,
}

impl Predicate {
    pub fn arity(&self) -> usize {
        self.params.len()
    }
}

/// Predicates of a domain, unique by name.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct PredicateTable {
    preds: Vec<Predicate>,
    by_name: HashMap<String, PredicateId>,
}

impl PredicateTable {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, pred: Predicate) -> Result<PredicateId, CoreError> {
        if self.by_name.contains_key(&pred.name.to_lowercase()) {
            return Err(CoreError::Duplicate { what: "predicate", name: pred.name });
        }
        if pred.params.len() > crate::atom::MAX_ARITY {
            return Err(CoreError::TooManyParams { arity: pred.params.len(), pred: pred.name });
        }
        let id = PredicateId(self.preds.len() as u32);
        self.by_name.insert(pred.name.to_lowercase(), id);
        self.preds.push(pred);
        Ok(id)
    }

    pub fn get(&self, name: &str) -> Option<PredicateId> {
        self.by_name.get(crate::error::name_key(name).as_ref()).copied()
    }

    pub fn pred(&self, id: PredicateId) -> &Predicate {
        &self.preds[id.index()]
    }

    pub fn pred_mut(&mut self, id: PredicateId) -> &mut Predicate {
        &mut self.preds[id.index()]
    }

    pub fn name(&self, id: PredicateId) -> &str {
        &self.preds[id.index()].name
    }

    pub fn len(&self) -> usize {
        self.preds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.preds.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = (PredicateId, &Predicate)> {
        self.preds.iter().enumerate().map(|(i, p)| (PredicateId(i as u32), p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pred(name: &str, arity: usize) -> Predicate {
        Predicate {
            name: name.into(),
            params: vec![TypeId::OBJECT; arity],
            param_names: vec![],
            kind: PredicateKind::Primitive,
        }
    }

    #[test]
    fn predicates_get_dense_ids_and_unique_case_insensitive_names() {
        let mut table = PredicateTable::new();
        let on = table.add(pred("On", 2)).unwrap();
        let clear = table.add(pred("clear", 1)).unwrap();
        assert_eq!((on, clear), (PredicateId(0), PredicateId(1)));
        assert_eq!(table.get("on"), Some(on));
        assert_eq!(table.get("CLEAR"), Some(clear));
        assert!(matches!(table.add(pred("ON", 1)), Err(CoreError::Duplicate { what: "predicate", .. })));
        assert_eq!(table.len(), 2);
    }

    #[test]
    fn an_arity_past_the_atom_size_is_refused() {
        let mut table = PredicateTable::new();
        assert!(table.add(pred("wide", crate::atom::MAX_ARITY)).is_ok());
        let too_many = crate::atom::MAX_ARITY + 1;
        assert_eq!(
            table.add(pred("wider", too_many)),
            Err(CoreError::TooManyParams { pred: "wider".into(), arity: too_many })
        );
        assert_eq!(table.get("wider"), None);
    }
}
