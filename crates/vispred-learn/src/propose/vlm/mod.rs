//! The VLM proposer (docs/design.md §3): prompts that ask a vision-language model for predicates
//! ([`prompts`], with the operator-performance block of [`performance`]), and the way back
//! from its replies to candidates — specifications ([`specs`]), programs and rules cut out of
//! the reply text ([`reply`]), and checked before they join the pool ([`check`]), with errors
//! written for the repair prompt.

pub mod check;
pub mod dialogue;
pub mod performance;
pub mod prompts;
pub mod reply;
pub mod round;
pub mod specs;

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::Arc;

    use vispred_core::{Feature, Predicate, PredicateKind, PredicateTable, TypeTable};

    use crate::candidate::Pool;

    /// A robot (visible `fingers`) and blocks (visible `pose_z`, hidden `colour`).
    pub(crate) fn blocks_types() -> TypeTable {
        let mut t = TypeTable::new();
        t.add_with_features("robot", None, vec![Feature::visible("fingers")]).unwrap();
        t.add_with_features("block", None, vec![Feature::visible("pose_z"), Feature::hidden("colour")]).unwrap();
        t
    }

    /// A pool over [`blocks_types`] with the given predicate `Atop(block, block)`.
    pub(crate) fn blocks_pool() -> Pool {
        let types = Arc::new(blocks_types());
        let block = types.get("block").unwrap();
        let mut given = PredicateTable::new();
        let on = Predicate {
            name: "Atop".into(),
            params: vec![block, block],
            param_names: Vec::new(),
            kind: PredicateKind::Primitive,
        };
        given.add(on).unwrap();
        Pool::new(types, &given)
    }
}
