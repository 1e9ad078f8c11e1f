//! A set of perception predicates evaluated together: programs, and negations of programs
//! (`NOT-<P>`), each bound to a predicate id of the caller's table.

use std::sync::Arc;

use vispred_core::{CoreError, Predicate, PredicateId, PredicateKind, PredicateTable, TypeId, TypeTable};

use crate::program::NspProgram;

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum SetError {
    #[error("predicate `{0}` is already in the set")]
    Duplicate(String),
    #[error("program `{0}` was loaded against a different type table than the set's")]
    TypesDiffer(String),
    #[error("negation `{name}`: predicate #{of} is not a program of this set")]
    NotAProgram { name: String, of: u32 },
    /// The program's predicate cannot be added to the table (e.g. a name clash).
    #[error(transparent)]
    Table(#[from] CoreError),
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EntryKind {
    /// `programs()[i]`.
    Program(usize),
    /// The negation of the entry at this index (a program entry).
    Negation(usize),
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SetEntry {
    pub pred: PredicateId,
    pub name: String,
    pub params: Vec<TypeId>,
    pub kind: EntryKind,
}

#[derive(Clone, Debug)]
pub struct NspSet {
    types: Arc<TypeTable>,
    programs: Vec<Arc<NspProgram>>,
    entries: Vec<SetEntry>,
}

impl NspSet {
    pub fn new(types: Arc<TypeTable>) -> Self {
        NspSet { types, programs: Vec::new(), entries: Vec::new() }
    }

    /// A set of programs with a fresh predicate table (ids in the programs' order).
    pub fn from_programs(
        types: Arc<TypeTable>,
        programs: impl IntoIterator<Item = Arc<NspProgram>>,
    ) -> Result<(NspSet, PredicateTable), SetError> {
        let mut set = NspSet::new(types);
        let mut table = PredicateTable::new();
        for p in programs {
            let id = table.add(p.predicate())?;
            set.add_program(id, p)?;
        }
        Ok((set, table))
    }

    pub fn types(&self) -> &Arc<TypeTable> {
        &self.types
    }

    pub fn programs(&self) -> &[Arc<NspProgram>] {
        &self.programs
    }

    pub fn entries(&self) -> &[SetEntry] {
        &self.entries
    }

    fn check_new_name(&self, name: &str) -> Result<(), SetError> {
        if self.entries.iter().any(|e| e.name.eq_ignore_ascii_case(name)) {
            return Err(SetError::Duplicate(name.to_string()));
        }
        Ok(())
    }

    pub fn add_program(&mut self, pred: PredicateId, program: Arc<NspProgram>) -> Result<(), SetError> {
        self.check_new_name(&program.name)?;
        if !Arc::ptr_eq(program.types(), &self.types) && **program.types() != *self.types {
            return Err(SetError::TypesDiffer(program.name.clone()));
        }
        self.entries.push(SetEntry {
            pred,
            name: program.name.clone(),
            params: program.params.iter().map(|p| p.ty).collect(),
            kind: EntryKind::Program(self.programs.len()),
        });
        self.programs.push(program);
        Ok(())
    }

    /// Adds `name` as the negation of the program entry with predicate `of`. It is evaluated
    /// after its body, from the body's final values.
    pub fn add_negation(&mut self, pred: PredicateId, name: &str, of: PredicateId) -> Result<(), SetError> {
        self.check_new_name(name)?;
        let body = self
            .entries
            .iter()
            .position(|e| e.pred == of && matches!(e.kind, EntryKind::Program(_)))
            .ok_or(SetError::NotAProgram { name: name.to_string(), of: of.0 })?;
        let params = self.entries[body].params.clone();
        self.entries.push(SetEntry { pred, name: name.to_string(), params, kind: EntryKind::Negation(body) });
        Ok(())
    }

    /// The predicate a negation entry stands for, for adding to a table.
    pub fn negation_predicate(name: &str, body: &Predicate) -> Predicate {
        Predicate {
            name: name.to_string(),
            params: body.params.clone(),
            param_names: body.param_names.clone(),
            kind: PredicateKind::Primitive,
        }
    }

    /// `(program, name)` pairs where a program calls `_<name>_NSP_holds` and `name` is not a
    /// program of the set.
    pub fn missing_references(&self) -> Vec<(String, String)> {
        self.programs
            .iter()
            .flat_map(|p| p.references.iter().map(move |r| (p, r)))
            .filter(|(_, r)| !self.programs.iter().any(|q| &q.name == *r))
            .map(|(p, r)| (p.name.clone(), r.clone()))
            .collect()
    }
}
