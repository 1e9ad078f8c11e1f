//! The abstract world model of vispred, shared by every other crate.
//!
//! * the vocabulary: [`TypeTable`] (types with parents and features), [`Objects`],
//!   [`PredicateTable`]; objects, predicates and atoms are small integers ([`ObjectId`],
//!   [`PredicateId`], `Copy` [`GroundAtom`]s) so hot paths stay cheap;
//! * low-level [`State`]s (features plus an optional [`Observation`]) and
//!   [`AbstractState`]s (sets of ground atoms);
//! * the model: [`Domain`] (predicates, derived predicates, [`Hla`]s) and [`Problem`];
//! * the derived-predicate language ([`derived`]): PDDL `:derived` syntax with `count`,
//!   stratification and a fixed-point evaluator;
//! * the [`Environment`] trait, [`abstract_state`], and the generic visual vocabulary
//!   ([`vocab`]) that simulated perception parses assertions into and environments judge;
//! * [`rlimit`]: the OS resource limits child processes start with (async-signal-safe);
//! * [`rng::Rng`], the seeded PRNG that task generators, skill samplers and learners share;
//! * hardening shared by every crate: [`input`] (size-capped reads of regular files, paths kept
//!   inside their folder), [`name`] (the identifier rule of names a model holds) and [`text`]
//!   (outside text escaped before it is printed or kept).
//!
//! Nothing here knows about planning, perception programs or a particular simulator.

pub mod abstraction;
pub mod atom;
pub mod derived;
pub mod env;
pub mod error;
pub mod formula;
pub mod input;
pub mod model;
pub mod name;
pub mod object;
pub mod parse;
pub mod predicate;
pub mod rlimit;
pub mod rng;
pub mod sexpr;
pub mod state;
pub mod text;
pub mod types;
pub mod vocab;

pub use abstraction::{Classifier, Look, abstract_state};
pub use atom::{AbstractState, Args, GroundAtom, MAX_ARITY};
pub use derived::{DerivedRule, DerivedSet};
pub use env::{
    BBOX_FEATURES, EnvDescription, EnvError, Environment, Episode, GroundSkill, SettingInfo, SkillOutcome, SkillSpec,
    Split, Task, fill_bbox_features,
};
pub use error::{CoreError, Span, SyntaxError};
pub use formula::{CmpOp, CountExpr, Formula, LiftedAtom, Literal, Slot, Term, VarDecl};
pub use model::{CondEffect, CostTerm, Domain, FunctionDecl, Goal, Hla, Problem, SkillCall};
pub use object::{Object, ObjectId, Objects};
pub use predicate::{Predicate, PredicateId, PredicateKind, PredicateTable};
/// Fast, deterministic hash maps for small keys (integers, atoms): the hot paths' tables.
pub use rustc_hash::{FxHashMap, FxHashSet};
pub use state::{BBox, Coverage, History, Observation, Payload, State, StateError};
pub use types::{Feature, Type, TypeId, TypeTable};
pub use vocab::{Colour, Judge, JudgeError, Property, Relation, VisualQuery};
