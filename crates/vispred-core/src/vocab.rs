//! The generic visual vocabulary: the relations and properties a simulated perception backend
//! understands in assertions, shared by every environment. Perception parses assertion text
//! into a [`VisualQuery`]; an environment's [`Judge`] decides it from the true (hidden) state.
//! It stands in for what a VLM knows and must not be tailored to one environment.

use std::fmt;

use crate::object::ObjectId;
use crate::state::State;

/// Binary relations between two objects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Relation {
    /// `a` (a robot or gripper) is holding `b`.
    Holding,
    /// `a` is on top of `b`, resting on it directly or on something that is.
    OnTop,
    /// `a` rests directly on `b`.
    DirectlyOnTop,
    /// `a` is inside / in `b` (a jug in a machine, liquid in a cup, a block on a plate region).
    Inside,
    /// `a` covers `b` (a block covering a target).
    Covers,
    Touching,
    NextTo,
    Above,
    Below,
    LeftOf,
    RightOf,
}

/// Unary properties of one object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Property {
    Open,
    Closed,
    Empty,
    /// Filled / has liquid.
    Filled,
    TurnedOn,
    TurnedOff,
    Upright,
    /// Tilted / rotated.
    Tilted,
    /// Nothing on top of it.
    Clear,
    OnTable,
    Colour(Colour),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Colour {
    Red,
    Green,
    Blue,
    Yellow,
    Black,
    White,
    Grey,
    Brown,
    Orange,
}

impl Colour {
    pub const ALL: [Colour; 9] = [
        Colour::Red,
        Colour::Green,
        Colour::Blue,
        Colour::Yellow,
        Colour::Black,
        Colour::White,
        Colour::Grey,
        Colour::Brown,
        Colour::Orange,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Colour::Red => "red",
            Colour::Green => "green",
            Colour::Blue => "blue",
            Colour::Yellow => "yellow",
            Colour::Black => "black",
            Colour::White => "white",
            Colour::Grey => "grey",
            Colour::Brown => "brown",
            Colour::Orange => "orange",
        }
    }

    /// The nearest named colour of an RGB value in [0, 1] (what a viewer would call it).
    pub fn nearest(rgb: [f64; 3]) -> Colour {
        const REF: [(Colour, [f64; 3]); 9] = [
            (Colour::Red, [0.9, 0.1, 0.1]),
            (Colour::Green, [0.1, 0.8, 0.1]),
            (Colour::Blue, [0.1, 0.1, 0.9]),
            (Colour::Yellow, [0.95, 0.9, 0.1]),
            (Colour::Black, [0.05, 0.05, 0.05]),
            (Colour::White, [0.95, 0.95, 0.95]),
            (Colour::Grey, [0.5, 0.5, 0.5]),
            (Colour::Brown, [0.45, 0.25, 0.08]),
            (Colour::Orange, [1.0, 0.55, 0.05]),
        ];
        let d = |c: &[f64; 3]| (0..3).map(|i| (c[i] - rgb[i]).powi(2)).sum::<f64>();
        REF.iter().min_by(|a, b| d(&a.1).total_cmp(&d(&b.1))).map(|(c, _)| *c).unwrap_or(Colour::Grey)
    }
}

/// A parsed assertion: a relation between two objects or a property of one, maybe negated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum VisualQuery {
    Relation { rel: Relation, a: ObjectId, b: ObjectId, negated: bool },
    Property { prop: Property, a: ObjectId, negated: bool },
}

impl VisualQuery {
    pub fn negated(&self) -> bool {
        match self {
            VisualQuery::Relation { negated, .. } | VisualQuery::Property { negated, .. } => *negated,
        }
    }
}

/// Why a judge could not answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JudgeError(pub String);

impl fmt::Display for JudgeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for JudgeError {}

/// Decides visual queries from the true state of one environment. Implementations answer the
/// queries their world can decide and return an error (not `false`) for the others.
pub trait Judge: Send + Sync {
    /// The truth of `query` in `state`, before applying `negated` (the caller flips it).
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError>;
}
