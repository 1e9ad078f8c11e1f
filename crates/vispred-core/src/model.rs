//! The abstract world model: a [`Domain`] (types, predicates, derived predicates, HLAs) and
//! abstract planning [`Problem`]s over it. A learned model is exactly a domain whose primitive
//! predicates come with perception programs.

use crate::atom::{AbstractState, GroundAtom};
use crate::derived::DerivedSet;
use crate::formula::{Formula, LiftedAtom, Slot, VarDecl};
use crate::object::Objects;
use crate::predicate::{PredicateKind, PredicateTable};
use crate::types::TypeTable;

/// Which skill an HLA runs, and which of the HLA's parameters become the skill's arguments.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SkillCall {
    pub name: String,
    /// Parameter slots of the HLA, in the skill's argument order.
    pub args: Vec<Slot>,
}

/// A high-level action: a lifted operator over a skill (the paper's HLA / NSRT).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Hla {
    pub name: String,
    /// Parameters first (`num_params` of them), then any variables quantified in `pre`.
    pub vars: Vec<VarDecl>,
    pub num_params: usize,
    pub pre: Formula,
    pub add: Vec<LiftedAtom>,
    pub del: Vec<LiftedAtom>,
    pub skill: SkillCall,
}

impl Hla {
    pub fn params(&self) -> &[VarDecl] {
        &self.vars[..self.num_params]
    }
}

/// Types, predicates, derived predicates and HLAs.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Domain {
    pub name: String,
    /// PDDL requirement flags as read or to be written (`:strips`, `:typing`, ...).
    pub requirements: Vec<String>,
    pub types: TypeTable,
    /// Objects every problem of the domain has (PDDL `:constants`).
    pub constants: Objects,
    pub predicates: PredicateTable,
    pub derived: DerivedSet,
    pub hlas: Vec<Hla>,
}

impl Domain {
    /// `true` when some predicate is derived (the planner then evaluates axioms).
    pub fn has_derived(&self) -> bool {
        self.predicates.iter().any(|(_, p)| p.kind == PredicateKind::Derived)
    }
}

/// The goal of a problem: a closed formula, with the variables its quantifiers introduce.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Goal {
    pub vars: Vec<VarDecl>,
    pub formula: Formula,
}

impl Goal {
    /// A conjunction of ground atoms.
    pub fn atoms(atoms: &[GroundAtom]) -> Goal {
        let parts = atoms
            .iter()
            .map(|a| {
                Formula::Atom(LiftedAtom {
                    pred: a.pred,
                    args: a.args.iter().map(crate::formula::Term::Const).collect(),
                })
            })
            .collect();
        Goal { vars: Vec::new(), formula: Formula::And(parts) }
    }
}

/// An abstract planning problem: objects (the domain's constants first), the initial atoms of
/// the primitive predicates, and a goal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    pub name: String,
    pub domain_name: String,
    pub objects: Objects,
    pub init: AbstractState,
    pub goal: Goal,
}
