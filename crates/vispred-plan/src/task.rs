//! The ground task: the clean representation between grounding and search (Fast Downward's
//! translate/search split). Facts are dense integers: basic facts `0..n_basic` are changed by
//! actions, derived facts `n_basic..` are computed by the axiom program.

use vispred_core::{CmpOp, FxHashMap, GroundAtom, ObjectId};

pub type FactId = u32;

/// A conditional effect of a ground action: when its condition holds in the state the action
/// is applied in, `del` is removed and `add` added (with every other effect, deletes first).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroundEffect {
    pub cond_pos: Vec<FactId>,
    pub cond_neg: Vec<FactId>,
    pub add: Vec<FactId>,
    pub del: Vec<FactId>,
}

impl GroundEffect {
    /// Whether the condition holds in `bits`.
    #[inline]
    pub fn fires(&self, bits: &[u64]) -> bool {
        self.cond_pos.iter().all(|&f| crate::state::Layout::get(bits, f))
            && !self.cond_neg.iter().any(|&f| crate::state::Layout::get(bits, f))
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroundAction {
    /// `(name arg1 arg2)`, as in an IPC plan file.
    pub name: String,
    /// Index of the HLA (action schema) in the domain.
    pub hla: usize,
    pub args: Vec<ObjectId>,
    pub pre_pos: Vec<FactId>,
    pub pre_neg: Vec<FactId>,
    pub add: Vec<FactId>,
    pub del: Vec<FactId>,
    /// Effects with a condition (unconditional ones are folded into `add` and `del`).
    pub effects: Vec<GroundEffect>,
    pub cost: u32,
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum CountSide {
    Int(i64),
    /// The number of these facts that are true.
    Facts(Vec<FactId>),
}

/// `lhs op rhs` between counts (negated when `negated`).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CountCond {
    pub op: CmpOp,
    pub negated: bool,
    pub lhs: CountSide,
    pub rhs: CountSide,
}

/// `head <- pos, not neg, counts` (a ground axiom).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct GroundRule {
    pub head: FactId,
    pub pos: Vec<FactId>,
    pub neg: Vec<FactId>,
    pub counts: Vec<CountCond>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fact {
    /// The atom, over the domain's predicates and auxiliary ones (ids past the domain's).
    pub atom: GroundAtom,
    pub name: String,
}

#[derive(Clone, Debug)]
pub struct GroundTask {
    pub facts: Vec<Fact>,
    pub n_basic: usize,
    pub actions: Vec<GroundAction>,
    /// Axioms by stratum, lowest first.
    pub axiom_strata: Vec<Vec<GroundRule>>,
    /// Basic facts true initially.
    pub init: Vec<FactId>,
    pub goal_pos: Vec<FactId>,
    pub goal_neg: Vec<FactId>,
    /// The goal is unreachable even in the delete relaxation (a proof of unsolvability).
    pub goal_unreachable: bool,
    /// Names of the domain's and the auxiliary predicates, by predicate id.
    pub pred_names: Vec<String>,
    /// Actions cost what they add to `total-cost` (`:metric minimize (total-cost)`);
    /// otherwise each costs 1.
    pub metric: bool,
    pub(crate) fact_of: FxHashMap<GroundAtom, FactId>,
}

impl GroundTask {
    pub fn n_facts(&self) -> usize {
        self.facts.len()
    }

    pub fn n_derived(&self) -> usize {
        self.facts.len() - self.n_basic
    }

    /// Some action has a conditional effect.
    pub fn has_conditional_effects(&self) -> bool {
        self.actions.iter().any(|a| !a.effects.is_empty())
    }

    pub fn has_axioms(&self) -> bool {
        self.axiom_strata.iter().any(|s| !s.is_empty())
    }

    /// The fact of an atom over the domain's predicates, if it is reachable at all.
    pub fn fact(&self, atom: &GroundAtom) -> Option<FactId> {
        self.fact_of.get(atom).copied()
    }

    pub fn is_derived(&self, f: FactId) -> bool {
        f as usize >= self.n_basic
    }
}
