//! The VLM proposer (spec §3): prompts that ask a vision-language model for predicates
//! ([`prompts`], with the operator-performance block of [`performance`]), and the way back
//! from its replies to candidates — specifications ([`specs`]), programs and rules cut out of
//! the reply text ([`reply`]), and checked before they join the pool ([`check`]), with errors
//! written for the repair prompt.

pub mod check;
pub mod performance;
pub mod prompts;
pub mod reply;
pub mod specs;
