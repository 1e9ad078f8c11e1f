//! The abstract world model: a [`Domain`] (types, predicates, derived predicates, HLAs) and
//! abstract planning [`Problem`]s over it. A learned model is exactly a domain whose primitive
//! predicates come with perception programs.

use std::collections::BTreeMap;

use crate::atom::{AbstractState, GroundAtom};
use crate::derived::DerivedSet;
use crate::formula::{Formula, LiftedAtom, Slot, Term, VarDecl};
use crate::object::{ObjectId, Objects};
use crate::predicate::{PredicateKind, PredicateTable};
use crate::types::{TypeId, TypeTable};

/// A numeric function of a domain's `:functions` other than `total-cost`. With
/// `:action-costs` it is a static table of action costs, given by the problem's
/// `(= (NAME o ...) N)`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct FunctionDecl {
    pub name: String,
    pub params: Vec<TypeId>,
}

/// What an action adds to `total-cost` (`(increase (total-cost) N)` or
/// `(increase (total-cost) (f ?x ...))`, with `:action-costs`).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum CostTerm {
    Const(u32),
    /// Index into [`Domain::functions`], with the function's arguments.
    Function {
        function: usize,
        args: Vec<Term>,
    },
}

/// Which skill an HLA runs, and which of the HLA's parameters become the skill's arguments.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SkillCall {
    pub name: String,
    /// Parameter slots of the HLA, in the skill's argument order.
    pub args: Vec<Slot>,
}

/// A conditional or universally quantified effect (PDDL `when` / `forall` in an effect): for
/// every binding of `vars` under which `cond` holds in the state the action is applied in,
/// `del` is removed and `add` added (all effects see the state before the action).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CondEffect {
    /// Slots of [`Hla::vars`] the effect quantifies universally (empty for a plain `when`).
    pub vars: Vec<Slot>,
    /// [`Formula::truth`] when there is no `when`.
    pub cond: Formula,
    pub add: Vec<LiftedAtom>,
    pub del: Vec<LiftedAtom>,
}

/// A high-level action: a lifted operator over a skill (the paper's HLA / NSRT).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Hla {
    pub name: String,
    /// Parameters first (`num_params` of them), then any variables quantified in `pre` or in
    /// `effects`.
    pub vars: Vec<VarDecl>,
    pub num_params: usize,
    pub pre: Formula,
    pub add: Vec<LiftedAtom>,
    pub del: Vec<LiftedAtom>,
    /// Conditional and universal effects (PDDL only: learned HLAs have none).
    pub effects: Vec<CondEffect>,
    pub skill: SkillCall,
    /// Its `total-cost` increase, if any (`:action-costs`).
    pub cost: Option<CostTerm>,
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
    /// Numeric functions other than `total-cost` (`:action-costs`).
    pub functions: Vec<FunctionDecl>,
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
    /// `(= (f o ...) N)` of `:init`, by function index and arguments.
    pub function_values: BTreeMap<(usize, Vec<ObjectId>), u32>,
    /// `:metric minimize (total-cost)`: actions cost what they add to `total-cost` (0 when
    /// they add nothing). Without it every action costs 1, as in Fast Downward.
    pub metric: bool,
}
