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

impl Relation {
    pub const ALL: [Relation; 11] = [
        Relation::Holding,
        Relation::OnTop,
        Relation::DirectlyOnTop,
        Relation::Inside,
        Relation::Covers,
        Relation::Touching,
        Relation::NextTo,
        Relation::Above,
        Relation::Below,
        Relation::LeftOf,
        Relation::RightOf,
    ];

    /// The relation's name in settings and profiles (`on_top`, `left_of`).
    pub fn key(self) -> &'static str {
        match self {
            Relation::Holding => "holding",
            Relation::OnTop => "on_top",
            Relation::DirectlyOnTop => "directly_on_top",
            Relation::Inside => "inside",
            Relation::Covers => "covers",
            Relation::Touching => "touching",
            Relation::NextTo => "next_to",
            Relation::Above => "above",
            Relation::Below => "below",
            Relation::LeftOf => "left_of",
            Relation::RightOf => "right_of",
        }
    }

    /// A plain English assertion of the relation between two named objects, in the wording
    /// the simulated perception parses back to this relation.
    pub fn phrase(self, a: &str, b: &str) -> String {
        match self {
            Relation::Holding => format!("{a} is holding {b}"),
            Relation::OnTop => format!("{a} is on top of {b}"),
            Relation::DirectlyOnTop => format!("{a} is directly on top of {b}"),
            Relation::Inside => format!("{a} is inside {b}"),
            Relation::Covers => format!("{a} covers {b}"),
            Relation::Touching => format!("{a} is touching {b}"),
            Relation::NextTo => format!("{a} is next to {b}"),
            Relation::Above => format!("{a} is above {b}"),
            Relation::Below => format!("{a} is below {b}"),
            Relation::LeftOf => format!("{a} is left of {b}"),
            Relation::RightOf => format!("{a} is right of {b}"),
        }
    }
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
    /// Resting on the table (the object named `table` is a relation's, not this).
    OnTable,
    Colour(Colour),
}

impl Property {
    /// Every property, colours last.
    pub fn all() -> Vec<Property> {
        let mut v = vec![
            Property::Open,
            Property::Closed,
            Property::Empty,
            Property::Filled,
            Property::TurnedOn,
            Property::TurnedOff,
            Property::Upright,
            Property::Tilted,
            Property::Clear,
            Property::OnTable,
        ];
        v.extend(Colour::ALL.map(Property::Colour));
        v
    }

    /// The property's name in settings and profiles; every colour is `colour`.
    pub fn key(self) -> &'static str {
        match self {
            Property::Open => "open",
            Property::Closed => "closed",
            Property::Empty => "empty",
            Property::Filled => "filled",
            Property::TurnedOn => "turned_on",
            Property::TurnedOff => "turned_off",
            Property::Upright => "upright",
            Property::Tilted => "tilted",
            Property::Clear => "clear",
            Property::OnTable => "on_table",
            Property::Colour(_) => "colour",
        }
    }

    /// Every distinct [`Property::key`].
    pub const KEYS: [&'static str; 11] = [
        "open",
        "closed",
        "empty",
        "filled",
        "turned_on",
        "turned_off",
        "upright",
        "tilted",
        "clear",
        "on_table",
        "colour",
    ];

    /// A plain English assertion of the property of a named object, in the wording the
    /// simulated perception parses back to this property.
    pub fn phrase(self, a: &str) -> String {
        match self {
            Property::Open => format!("{a} is open"),
            Property::Closed => format!("{a} is closed"),
            Property::Empty => format!("{a} is empty"),
            Property::Filled => format!("{a} is filled"),
            Property::TurnedOn => format!("{a} is turned on"),
            Property::TurnedOff => format!("{a} is turned off"),
            Property::Upright => format!("{a} is upright"),
            Property::Tilted => format!("{a} is tilted"),
            Property::Clear => format!("{a} is clear"),
            Property::OnTable => format!("{a} is on the table"),
            Property::Colour(c) => format!("{a} is {}", c.name()),
        }
    }

    /// A short identifier for names built from the property (`Open`, `TurnedOn`, `Red`).
    pub fn ident(self) -> String {
        match self {
            Property::Colour(c) => {
                let n = c.name();
                n[..1].to_uppercase() + &n[1..]
            }
            other => format!("{other:?}"),
        }
    }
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

impl VisualQuery {
    /// The objects the query is about, in order.
    pub fn objects(&self) -> Vec<ObjectId> {
        match *self {
            VisualQuery::Relation { a, b, .. } => vec![a, b],
            VisualQuery::Property { a, .. } => vec![a],
        }
    }

    /// The relation's or property's [`Relation::key`] / [`Property::key`].
    pub fn key(&self) -> &'static str {
        match self {
            VisualQuery::Relation { rel, .. } => rel.key(),
            VisualQuery::Property { prop, .. } => prop.key(),
        }
    }

    /// The question without its negation: what a perceiver's error belongs to, so that a
    /// question and its paraphrases (or its negation) are misjudged together.
    pub fn question(&self) -> VisualQuery {
        match *self {
            VisualQuery::Relation { rel, a, b, .. } => VisualQuery::Relation { rel, a, b, negated: false },
            VisualQuery::Property { prop, a, .. } => VisualQuery::Property { prop, a, negated: false },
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

    /// The truth of each of `queries` in `state`. One call for a batch, so that a judge in
    /// another process (an external world's `perceive`) is asked once per batch; the default
    /// asks [`Judge::judge`] for each.
    fn judge_all(&self, state: &State, queries: &[VisualQuery]) -> Vec<Result<bool, JudgeError>> {
        queries.iter().map(|q| self.judge(state, q)).collect()
    }
}
