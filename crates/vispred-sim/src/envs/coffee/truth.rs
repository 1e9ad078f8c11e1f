//! Coffee's ground-truth predicates with the reference's tolerances (docs/environments.md §5 table), the jug's
//! geometry they and the skills share, and the visual judge.

use glam::{DQuat, DVec3};
use vispred_core::{Colour, JudgeError, ObjectId, Property, Relation, State, VisualQuery};

use super::{
    BUTTON, BUTTON_TOL, Coffee, DISPENSE_TOL, DISPENSE_XY, GRASP_TOL, HANDLE_OFFSET, HANDLE_RISE, HOME_TILT,
    JUG_HANDLE_HEIGHT, JUG_HEIGHT, Layout, PICKABLE_ROT, POUR_OFFSET, POUR_POS_TOL,
};
use crate::envs::judge::{cannot, spatial, type_of};
use crate::envs::{World, feat};
use crate::truth::{GroundTruth, TruthPredicate};

pub struct CoffeeTruth;

const PREDICATES: &[TruthPredicate] = &[
    TruthPredicate { name: "CupFilled", params: &["cup"] },
    TruthPredicate { name: "JugFilled", params: &["jug"] },
    TruthPredicate { name: "Holding", params: &["robot", "jug"] },
    TruthPredicate { name: "HandEmpty", params: &["robot"] },
    TruthPredicate { name: "JugInMachine", params: &["jug", "coffee_machine"] },
    TruthPredicate { name: "OnTable", params: &["jug"] },
    TruthPredicate { name: "MachineOn", params: &["coffee_machine"] },
    TruthPredicate { name: "JugPickable", params: &["jug"] },
    TruthPredicate { name: "Twisting", params: &["robot", "jug"] },
    TruthPredicate { name: "PressingButton", params: &["robot", "coffee_machine"] },
    TruthPredicate { name: "RobotAboveCup", params: &["robot", "cup"] },
    TruthPredicate { name: "JugAboveCup", params: &["jug", "cup"] },
    TruthPredicate { name: "NotAboveCup", params: &["robot", "jug"] },
    TruthPredicate { name: "NotSameCup", params: &["cup", "cup"] },
];

fn xyz(state: &State, o: ObjectId) -> DVec3 {
    DVec3::new(feat(state, o, "x"), feat(state, o, "y"), feat(state, o, "z"))
}

pub fn holding(state: &State, l: &Layout) -> bool {
    feat(state, l.jug, "is_held") > 0.5
}

pub fn jug_filled(state: &State, l: &Layout) -> bool {
    feat(state, l.jug, "is_filled") > 0.5
}

pub fn machine_on(state: &State, l: &Layout) -> bool {
    feat(state, l.machine, "is_on") > 0.5
}

pub fn cup_filled(state: &State, c: ObjectId) -> bool {
    feat(state, c, "current_liquid") > feat(state, c, "target_liquid")
}

/// Not held, and standing within the dispense tolerance of the machine's plate.
pub fn jug_in_machine(state: &State, l: &Layout) -> bool {
    let (x, y) = (feat(state, l.jug, "x"), feat(state, l.jug, "y"));
    !holding(state, l) && (x - DISPENSE_XY.0).powi(2) + (y - DISPENSE_XY.1).powi(2) < DISPENSE_TOL
}

pub fn pickable(state: &State, l: &Layout) -> bool {
    feat(state, l.jug, "rot").abs() <= PICKABLE_ROT
}

/// Yaw rot − π/2 (so the handle, on the local +x axis, points along rot − π/2), tipped forward
/// about x as far as the hand's `tilt` is from level.
fn jug_rotation(rot: f64, tilt: f64) -> DQuat {
    DQuat::from_rotation_x(tilt - HOME_TILT) * DQuat::from_rotation_z(rot - std::f64::consts::FRAC_PI_2)
}

/// The jug's pose: centre at its (x, y, z), turned by its rot, and tipped with the hand while
/// it is held.
pub fn jug_pose(state: &State, l: &Layout) -> (DVec3, DQuat) {
    let tilt = if holding(state, l) { feat(state, l.robot, "tilt") } else { HOME_TILT };
    (xyz(state, l.jug), jug_rotation(feat(state, l.jug, "rot"), tilt))
}

/// The handle's grasp point in the world.
pub fn handle_grasp(state: &State, l: &Layout) -> DVec3 {
    let (p, r) = jug_pose(state, l);
    p + r * DVec3::new(HANDLE_OFFSET, 0.0, HANDLE_RISE)
}

/// Where the skills put the hand on the handle of a jug centred at `centre`, with the hand at
/// `tilt`: where the handle of a jug at rot 0 is. The jug's rot and height are hidden, so the
/// hand's (visible) pose must not follow them; a graspable jug is within 0.1 of rot 0 anyway.
pub fn nominal_grasp(centre: DVec3, tilt: f64) -> DVec3 {
    centre + jug_rotation(0.0, tilt) * DVec3::new(HANDLE_OFFSET, 0.0, HANDLE_RISE)
}

/// The hand is at the jug's top (the reference takes the absolute height 0.0825 — below the
/// table top, so this never holds: a kept quirk) and nearer to it than to the handle.
pub fn twisting(state: &State, l: &Layout) -> bool {
    let ee = xyz(state, l.robot);
    let top = DVec3::new(feat(state, l.jug, "x"), feat(state, l.jug, "y"), JUG_HEIGHT);
    let (to_top, to_handle) = (ee.distance_squared(top), ee.distance_squared(handle_grasp(state, l)));
    to_handle >= to_top && to_top < GRASP_TOL
}

pub fn hand_empty(state: &State, l: &Layout) -> bool {
    !twisting(state, l) && !holding(state, l)
}

pub fn pressing_button(state: &State, l: &Layout) -> bool {
    xyz(state, l.robot).distance_squared(DVec3::new(BUTTON.0, BUTTON.1, BUTTON.2)) < BUTTON_TOL
}

/// Where the jug goes to pour into `cup`.
pub fn pour_point(state: &State, cup: ObjectId) -> DVec3 {
    DVec3::new(feat(state, cup, "x") + POUR_OFFSET.0, feat(state, cup, "y") + POUR_OFFSET.1, POUR_OFFSET.2)
}

/// The reference's `_robot_jug_above_cup`: held, and within the (very loose) pour tolerance.
pub fn above_cup(state: &State, l: &Layout, cup: ObjectId) -> bool {
    let jug =
        DVec3::new(feat(state, l.jug, "x"), feat(state, l.jug, "y"), feat(state, l.robot, "z") - JUG_HANDLE_HEIGHT);
    holding(state, l) && jug.distance_squared(pour_point(state, cup)) < POUR_POS_TOL
}

impl GroundTruth for CoffeeTruth {
    fn truth_predicates(&self) -> &'static [TruthPredicate] {
        PREDICATES
    }

    fn holds(&self, state: &State, pred: usize, args: &[ObjectId]) -> bool {
        let l = Layout::of(state);
        match pred {
            0 => cup_filled(state, args[0]),
            1 => jug_filled(state, &l),
            2 => holding(state, &l),
            3 => hand_empty(state, &l),
            4 => jug_in_machine(state, &l),
            5 => !holding(state, &l) && !jug_in_machine(state, &l),
            6 => machine_on(state, &l),
            7 => pickable(state, &l),
            8 => twisting(state, &l),
            9 => pressing_button(state, &l),
            10 | 11 => above_cup(state, &l, args[1]),
            12 => !l.cups.iter().any(|&c| above_cup(state, &l, c)),
            _ => args[0] != args[1],
        }
    }
}

pub fn judge(env: &Coffee, state: &State, q: &VisualQuery) -> Result<bool, JudgeError> {
    if let Some(r) = spatial(&env.scene(state), env.view(), state, q) {
        return r;
    }
    let l = Layout::of(state);
    match *q {
        VisualQuery::Relation { rel, a, b, .. } => {
            let (ta, tb) = (type_of(state, a), type_of(state, b));
            Ok(match (rel, ta, tb) {
                (Relation::Holding, "robot", "jug") => holding(state, &l),
                (Relation::Holding, _, _) => false,
                (Relation::Inside, "jug", "coffee_machine") => jug_in_machine(state, &l),
                (Relation::Inside, _, _) => false,
                (Relation::OnTop | Relation::DirectlyOnTop, "jug", "table") => !holding(state, &l),
                (Relation::OnTop | Relation::DirectlyOnTop, "cup", "table") => true,
                (Relation::OnTop | Relation::DirectlyOnTop, _, _) => false,
                _ => return Err(cannot(state, q, "not a relation of this world")),
            })
        }
        VisualQuery::Property { prop, a, .. } => {
            let ta = type_of(state, a);
            let fingers_open = feat(state, l.robot, "fingers") > (super::FINGERS_OPEN + super::FINGERS_CLOSED) / 2.0;
            Ok(match (prop, ta) {
                (Property::Open, "robot") => fingers_open,
                (Property::Closed, "robot") => !fingers_open,
                (Property::Empty, "robot") => !holding(state, &l),
                (Property::Filled, "jug") => jug_filled(state, &l),
                (Property::Empty, "jug") => !jug_filled(state, &l),
                (Property::Filled, "cup") => feat(state, a, "current_liquid") > 0.0,
                (Property::Empty, "cup") => feat(state, a, "current_liquid") <= 0.0,
                (Property::TurnedOn, "coffee_machine") => machine_on(state, &l),
                (Property::TurnedOff, "coffee_machine") => !machine_on(state, &l),
                (Property::Upright, "jug") => !jug_tilted(state, &l),
                (Property::Tilted, "jug") => jug_tilted(state, &l),
                (Property::Tilted, "robot") => (feat(state, a, "tilt") - HOME_TILT).abs() > 0.1,
                (Property::Upright, "robot") => (feat(state, a, "tilt") - HOME_TILT).abs() <= 0.1,
                (Property::OnTable, "jug") => !holding(state, &l) && !jug_in_machine(state, &l),
                (Property::OnTable, "cup") => true,
                (Property::Clear, "cup" | "jug" | "table" | "coffee_machine") => true,
                (Property::Colour(c), _) => Colour::nearest(super::scene::colour_of(state, &l, a)) == c,
                _ => return Err(cannot(state, q, &format!("a {ta} has no such property here"))),
            })
        }
    }
}

/// Turned away from the robot (not pickable) or tipped for pouring.
fn jug_tilted(state: &State, l: &Layout) -> bool {
    !pickable(state, l) || (holding(state, l) && (feat(state, l.robot, "tilt") - HOME_TILT).abs() > 0.1)
}
