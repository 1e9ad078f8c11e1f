//! Cover's ground-truth predicates (docs/environments.md §2 table, IsLight from §3) and its visual judge.

use vispred_core::{Colour, JudgeError, ObjectId, Property, Relation, State, VisualQuery};

use super::{Cover, Layout, Variant};
use crate::envs::feat;
use crate::envs::judge::{cannot, spatial, type_of};
use crate::truth::{GroundTruth, TruthPredicate};

pub struct CoverTruth {
    pub(super) variant: Variant,
}

const PREDICATES: &[TruthPredicate] = &[
    TruthPredicate { name: "IsBlock", params: &["block"] },
    TruthPredicate { name: "IsTarget", params: &["target"] },
    TruthPredicate { name: "Covers", params: &["block", "target"] },
    TruthPredicate { name: "HandEmpty", params: &[] },
    TruthPredicate { name: "Holding", params: &["block"] },
    TruthPredicate { name: "IsLight", params: &["block"] },
];

/// b is not held and its interval contains t's interval.
pub fn covers(state: &State, b: ObjectId, t: ObjectId) -> bool {
    let (bp, bw) = (feat(state, b, "pose_y_norm"), feat(state, b, "width"));
    let (tp, tw) = (feat(state, t, "pose_y_norm"), feat(state, t, "width"));
    bp - bw / 2.0 <= tp - tw / 2.0 && bp + bw / 2.0 >= tp + tw / 2.0 && feat(state, b, "grasp") == -1.0
}

pub fn holding(state: &State, b: ObjectId) -> bool {
    feat(state, b, "grasp") != -1.0
}

impl GroundTruth for CoverTruth {
    fn truth_predicates(&self) -> &'static [TruthPredicate] {
        PREDICATES
    }

    fn holds(&self, state: &State, pred: usize, args: &[ObjectId]) -> bool {
        match pred {
            0 | 1 => true,
            2 => covers(state, args[0], args[1]),
            3 => Layout::of(state).blocks.iter().all(|&b| !holding(state, b)),
            4 => holding(state, args[0]),
            _ => self.variant == Variant::Cover || feat(state, args[0], "is_heavy") == 0.0,
        }
    }
}

/// The colour an object is drawn in.
pub fn colour_rgb(variant: Variant, state: &State, o: ObjectId) -> [f32; 3] {
    const PALETTE: [[f32; 3]; 3] = [[0.95, 0.05, 0.1], [0.05, 0.95, 0.1], [0.1, 0.05, 0.95]];
    let l = Layout::of(state);
    if let Some(i) = l.blocks.iter().position(|&b| b == o) {
        return match variant {
            Variant::Cover => PALETTE[i % 3],
            Variant::Heavy if feat(state, o, "is_heavy") != 0.0 => [1.0, 0.0, 0.0],
            Variant::Heavy => [0.0, 1.0, 0.0],
        };
    }
    if let Some(i) = l.targets.iter().position(|&t| t == o) {
        return match variant {
            Variant::Cover => PALETTE[i % 3],
            Variant::Heavy => [0.0, 0.0, 1.0],
        };
    }
    if o == l.table { [0.93, 0.93, 0.93] } else { crate::world::ROBOT_GREY }
}

pub fn judge(env: &Cover, state: &State, q: &VisualQuery) -> Result<bool, JudgeError> {
    if let Some(r) = spatial(&crate::envs::World::scene(env, state), &crate::render::TABLE_VIEW, state, q) {
        return r;
    }
    match *q {
        VisualQuery::Relation { rel, a, b, .. } => relation(state, q, rel, a, b),
        VisualQuery::Property { prop, a, .. } => property(env, state, q, prop, a),
    }
}

fn relation(state: &State, q: &VisualQuery, rel: Relation, a: ObjectId, b: ObjectId) -> Result<bool, JudgeError> {
    let (ta, tb) = (type_of(state, a), type_of(state, b));
    Ok(match rel {
        Relation::Holding => ta == "robot" && tb == "block" && holding(state, b),
        Relation::Covers => ta == "block" && tb == "target" && covers(state, a, b),
        Relation::OnTop | Relation::DirectlyOnTop => match (ta, tb) {
            ("block", "target") => covers(state, a, b),
            ("block", "table") => !holding(state, a),
            ("target", "table") => true,
            _ => false,
        },
        Relation::Inside => return Err(cannot(state, q, "nothing in Cover can be inside anything")),
        _ => return Err(cannot(state, q, "not a relation of this world")),
    })
}

fn property(env: &Cover, state: &State, q: &VisualQuery, prop: Property, a: ObjectId) -> Result<bool, JudgeError> {
    let ta = type_of(state, a);
    let l = Layout::of(state);
    Ok(match (prop, ta) {
        (Property::Open, "robot") => feat(state, a, "fingers") == 1.0,
        (Property::Closed, "robot") => feat(state, a, "fingers") != 1.0,
        (Property::Empty, "robot") => l.blocks.iter().all(|&b| !holding(state, b)),
        (Property::Clear, "target") => !l.blocks.iter().any(|&b| covers(state, b, a)),
        (Property::Clear, "block") => true,
        (Property::OnTable, "block") => !holding(state, a),
        (Property::OnTable, "target") => true,
        (Property::Colour(c), _) => Colour::nearest(colour_rgb(env.variant, state, a).map(f64::from)) == c,
        _ => return Err(cannot(state, q, &format!("a {ta} has no such property here"))),
    })
}
