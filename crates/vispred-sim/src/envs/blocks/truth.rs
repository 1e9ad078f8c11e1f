//! Blocks' ground-truth predicates (docs/environments.md §4 table; Clear symbolic, as the oracle's derived
//! Clear is checked against it) and its visual judge.

use vispred_core::{Colour, JudgeError, ObjectId, Property, Relation, State, VisualQuery};

use super::BlocksWorld;
use crate::envs::judge::{cannot, spatial, type_of};
use crate::envs::piles::{self, Piles};
use crate::envs::{World, feat};
use crate::truth::{GroundTruth, TruthPredicate};

pub struct BlocksTruth;

const PREDICATES: &[TruthPredicate] = &[
    TruthPredicate { name: "On", params: &["block", "block"] },
    TruthPredicate { name: "OnTable", params: &["block"] },
    TruthPredicate { name: "GripperOpen", params: &["robot"] },
    TruthPredicate { name: "Holding", params: &["block"] },
    TruthPredicate { name: "Clear", params: &["block"] },
];

impl GroundTruth for BlocksTruth {
    fn truth_predicates(&self) -> &'static [TruthPredicate] {
        PREDICATES
    }

    fn holds(&self, state: &State, pred: usize, args: &[ObjectId]) -> bool {
        match pred {
            0 => piles::on(state, args[0], args[1]),
            1 => piles::at_table_height(state, args[0]),
            2 => piles::gripper_open(state, args[0]),
            3 => piles::held_block(state, &Piles::of(state)) == Some(args[0]),
            _ => piles::clear(state, &Piles::of(state), args[0]),
        }
    }
}

pub fn judge(env: &BlocksWorld, state: &State, q: &VisualQuery) -> Result<bool, JudgeError> {
    if let Some(r) = spatial(&env.scene(state), env.view(), state, q) {
        return r;
    }
    let p = Piles::of(state);
    match *q {
        VisualQuery::Relation { rel, a, b, .. } => {
            let (ta, tb) = (type_of(state, a), type_of(state, b));
            Ok(match (rel, ta, tb) {
                (Relation::Holding, "robot", "block") => piles::is_held(state, b),
                (Relation::Holding, _, _) => false,
                (Relation::DirectlyOnTop, "block", "block") => piles::on(state, a, b),
                (Relation::OnTop, "block", "block") => piles::above_in_tower(state, &p, a, b),
                (Relation::DirectlyOnTop, "block", "table") => piles::at_table_height(state, a),
                (Relation::OnTop, "block", "table") => !piles::is_held(state, a),
                (Relation::OnTop | Relation::DirectlyOnTop, _, _) => false,
                _ => return Err(cannot(state, q, "not a relation of this world")),
            })
        }
        VisualQuery::Property { prop, a, .. } => {
            let ta = type_of(state, a);
            Ok(match (prop, ta) {
                (Property::Open, "robot") => piles::gripper_open(state, a),
                (Property::Closed, "robot") => !piles::gripper_open(state, a),
                (Property::Empty, "robot") => piles::held_block(state, &p).is_none(),
                (Property::Clear, "block") => !p.blocks.iter().any(|&o| piles::on(state, o, a)),
                (Property::OnTable, "block") => piles::at_table_height(state, a),
                (Property::Colour(c), "block") => {
                    Colour::nearest([feat(state, a, "color_r"), feat(state, a, "color_g"), feat(state, a, "color_b")])
                        == c
                }
                (Property::Colour(c), "table") => c == Colour::White,
                (Property::Colour(c), "robot") => c == Colour::Grey,
                _ => return Err(cannot(state, q, &format!("a {ta} has no such property here"))),
            })
        }
    }
}
