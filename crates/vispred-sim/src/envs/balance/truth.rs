//! Balance's ground-truth predicates (docs/environments.md §6 table, OnPlate and Balanced included as the
//! state-level twins of the oracle's derived predicates) and its visual judge.

use vispred_core::{Colour, JudgeError, ObjectId, Property, Relation, State, VisualQuery};

use super::{Balance, Layout, MID_Y};
use crate::envs::judge::{cannot, spatial, type_of};
use crate::envs::piles::{self, Piles};
use crate::envs::{World, feat};
use crate::truth::{GroundTruth, TruthPredicate};

pub struct BalanceTruth;

pub const PLATE_GREY: [f32; 3] = [0.6, 0.6, 0.62];

pub fn button_rgb(on: bool) -> [f32; 3] {
    if on { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] }
}

const PREDICATES: &[TruthPredicate] = &[
    TruthPredicate { name: "DirectlyOn", params: &["block", "block"] },
    TruthPredicate { name: "DirectlyOnPlate", params: &["block", "plate"] },
    TruthPredicate { name: "ClearPlate", params: &["plate"] },
    TruthPredicate { name: "GripperOpen", params: &["robot"] },
    TruthPredicate { name: "Holding", params: &["block"] },
    TruthPredicate { name: "Clear", params: &["block"] },
    TruthPredicate { name: "MachineOn", params: &["machine"] },
    TruthPredicate { name: "OnPlate", params: &["block", "plate"] },
    TruthPredicate { name: "Balanced", params: &["plate", "plate"] },
];

/// Not held, at plate height, and on the plate's side of y = 0.75 (plate1 low y, plate3 high).
pub fn directly_on_plate(state: &State, b: ObjectId, plate: ObjectId) -> bool {
    let y = feat(state, b, "pose_y");
    piles::at_table_height(state, b) && if state.objects.name(plate) == "plate1" { y < MID_Y } else { y > MID_Y }
}

/// On the plate directly or through a tower.
pub fn on_plate(state: &State, p: &Piles, b: ObjectId, plate: ObjectId) -> bool {
    let mut cur = b;
    for _ in 0..=p.blocks.len() {
        if directly_on_plate(state, cur, plate) {
            return true;
        }
        let Some(&below) = p.blocks.iter().find(|&&o| piles::on(state, cur, o)) else { return false };
        cur = below;
    }
    false
}

/// Blocks in all towers resting on the plate (held blocks count for neither side).
pub fn plate_count(state: &State, p: &Piles, plate: ObjectId) -> usize {
    p.blocks.iter().filter(|&&b| on_plate(state, p, b, plate)).count()
}

/// Different plates carrying equally many blocks.
pub fn balanced(state: &State, p: &Piles, p1: ObjectId, p2: ObjectId) -> bool {
    p1 != p2 && plate_count(state, p, p1) == plate_count(state, p, p2)
}

impl GroundTruth for BalanceTruth {
    fn truth_predicates(&self) -> &'static [TruthPredicate] {
        PREDICATES
    }

    fn holds(&self, state: &State, pred: usize, args: &[ObjectId]) -> bool {
        let p = Piles::of(state);
        match pred {
            0 => piles::on(state, args[0], args[1]),
            1 => directly_on_plate(state, args[0], args[1]),
            2 => !p.blocks.iter().any(|&b| directly_on_plate(state, b, args[0])),
            3 => piles::gripper_open(state, args[0]),
            4 => piles::held_block(state, &p) == Some(args[0]),
            5 => piles::clear(state, &p, args[0]),
            6 => feat(state, args[0], "is_on") > 0.5,
            7 => on_plate(state, &p, args[0], args[1]),
            _ => balanced(state, &p, args[0], args[1]),
        }
    }
}

pub fn judge(env: &Balance, state: &State, q: &VisualQuery) -> Result<bool, JudgeError> {
    if let Some(r) = spatial(&env.scene(state), env.view(), state, q) {
        return r;
    }
    let p = Piles::of(state);
    let l = Layout::of(state);
    match *q {
        VisualQuery::Relation { rel, a, b, .. } => {
            let (ta, tb) = (type_of(state, a), type_of(state, b));
            Ok(match (rel, ta, tb) {
                (Relation::Holding, "robot", "block") => piles::is_held(state, b),
                (Relation::Holding, _, _) => false,
                (Relation::DirectlyOnTop, "block", "block") => piles::on(state, a, b),
                (Relation::DirectlyOnTop, "block", "plate") => directly_on_plate(state, a, b),
                (Relation::OnTop, "block", "block") => a != b && piles::above_in_tower(state, &p, a, b),
                (Relation::OnTop | Relation::Inside, "block", "plate") => on_plate(state, &p, a, b),
                (Relation::OnTop | Relation::DirectlyOnTop | Relation::Inside, _, _) => false,
                _ => return Err(cannot(state, q, "not a relation of this world")),
            })
        }
        VisualQuery::Property { prop, a, .. } => {
            let ta = type_of(state, a);
            let on = feat(state, l.machine, "is_on") > 0.5;
            Ok(match (prop, ta) {
                (Property::Open, "robot") => piles::gripper_open(state, a),
                (Property::Closed, "robot") => !piles::gripper_open(state, a),
                (Property::Empty, "robot") => piles::held_block(state, &p).is_none(),
                (Property::Clear, "block") => !p.blocks.iter().any(|&o| piles::on(state, o, a)),
                (Property::Clear | Property::Empty, "plate") => {
                    !p.blocks.iter().any(|&b| directly_on_plate(state, b, a))
                }
                (Property::TurnedOn, "machine") => on,
                (Property::TurnedOff, "machine") => !on,
                (Property::Colour(c), "block") => {
                    Colour::nearest([feat(state, a, "color_r"), feat(state, a, "color_g"), feat(state, a, "color_b")])
                        == c
                }
                (Property::Colour(c), "machine") => Colour::nearest(button_rgb(on).map(f64::from)) == c,
                (Property::Colour(c), "plate" | "robot") => c == Colour::Grey,
                _ => return Err(cannot(state, q, &format!("a {ta} has no such property here"))),
            })
        }
    }
}
