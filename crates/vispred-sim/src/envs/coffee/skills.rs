//! Coffee's skills as events (docs/environments.md §5 "Skills", §8): each checks the reference's initiable
//! condition and the conditions under which its PyBullet policy stalls or ends at once, then
//! moves the hand and objects to where the policy leaves them.

use glam::DVec3;
use vispred_core::{ObjectId, SkillOutcome, State};

use super::truth::{cup_filled, hand_empty, holding, jug_filled, jug_in_machine, machine_on, nominal_grasp, pickable};
use super::{
    BUTTON, DISPENSE_XY, FINGERS_CLOSED, FINGERS_OPEN, HOME, HOME_TILT, HOME_WRIST, JUG_Z, Layout, PICKABLE_ROT,
    POUR_STEP, POUR_TILT,
};
use crate::envs::{failure, feat, set_feat};

/// Each step of a twist turns the jug by this much, until it is within the pickable tolerance.
const TWIST_STEP: f64 = 0.1;
/// Where the fingertips touch the button's face: in front of it, within the press tolerance.
const PRESS_STANDOFF: f64 = 0.012;

fn set_hand(next: &mut State, l: &Layout, at: DVec3, tilt: f64, wrist: f64, fingers: f64) {
    set_feat(next, l.robot, "x", at.x);
    set_feat(next, l.robot, "y", at.y);
    set_feat(next, l.robot, "z", at.z);
    set_feat(next, l.robot, "tilt", tilt);
    set_feat(next, l.robot, "wrist", wrist);
    set_feat(next, l.robot, "fingers", fingers);
}

fn home() -> DVec3 {
    DVec3::new(HOME.0, HOME.1, HOME.2)
}

/// `Twist(?robot, ?jug)`: turns the jug by the shortest way until |rot| ≤ 0.1, then the hand
/// returns home open. Twisting an upright jug still succeeds (the hand goes and comes back).
pub fn twist(state: &State, l: &Layout) -> SkillOutcome {
    if holding(state, l) {
        return failure("Twist is not initiable: the jug is held");
    }
    if jug_in_machine(state, l) {
        return failure("Twist is not initiable: the jug is in the machine");
    }
    let rot = feat(state, l.jug, "rot");
    let steps = ((rot.abs() - PICKABLE_ROT) / TWIST_STEP).ceil().max(0.0);
    let mut next = state.clone();
    set_feat(&mut next, l.jug, "rot", rot - rot.signum() * steps * TWIST_STEP);
    set_hand(&mut next, l, home(), HOME_TILT, HOME_WRIST, FINGERS_OPEN);
    SkillOutcome::Success(next)
}

/// `PickJug(?robot, ?jug)`: only with the handle towards the robot; the hand closes on the
/// handle, from the table or from the machine. The jug stays where it stands. The hand comes in
/// square (the reference does not turn the wrist) and at table height, where the jug stands
/// whenever it is not held, not following the hidden rot and z.
pub fn pick_jug(state: &State, l: &Layout) -> SkillOutcome {
    if !pickable(state, l) {
        return failure("PickJug is not initiable: the jug's handle points away from the robot");
    }
    if holding(state, l) {
        return failure("PickJug: the jug is already held (the skill ends at once)");
    }
    let mut next = state.clone();
    let centre = DVec3::new(feat(state, l.jug, "x"), feat(state, l.jug, "y"), JUG_Z);
    set_hand(&mut next, l, nominal_grasp(centre, HOME_TILT), HOME_TILT, HOME_WRIST, FINGERS_CLOSED);
    set_feat(&mut next, l.jug, "is_held", 1.0);
    SkillOutcome::Success(next)
}

/// `PlaceJugInMachine(?robot, ?jug, ?machine)`: carries the held jug onto the dispense plate
/// and lets go, the hand beside the machine. Without the jug in hand the motion never arrives.
pub fn place_jug_in_machine(state: &State, l: &Layout) -> SkillOutcome {
    if !holding(state, l) {
        return failure("PlaceJugInMachine: the jug is not held (the motion never reaches the machine)");
    }
    let mut next = state.clone();
    set_feat(&mut next, l.jug, "x", DISPENSE_XY.0);
    set_feat(&mut next, l.jug, "y", DISPENSE_XY.1);
    set_feat(&mut next, l.jug, "z", JUG_Z);
    set_feat(&mut next, l.jug, "is_held", 0.0);
    // Released, the jug stands upright; the open hand stays at its handle (as PickJug, where
    // the handle of a jug at rot 0 is).
    let at = nominal_grasp(DVec3::new(DISPENSE_XY.0, DISPENSE_XY.1, JUG_Z), HOME_TILT);
    set_hand(&mut next, l, at, HOME_TILT, feat(state, l.robot, "wrist"), FINGERS_OPEN);
    SkillOutcome::Success(next)
}

/// `TurnMachineOn(?robot, ?machine)`: with an empty hand, press the button. The machine turns
/// on — and fills the jug — only if the jug is in it; otherwise pressing does nothing and the
/// skill stalls. A machine already on ends the skill at once, so the jug fills only once.
pub fn turn_machine_on(state: &State, l: &Layout) -> SkillOutcome {
    if !hand_empty(state, l) {
        return failure("TurnMachineOn is not initiable: the hand is not empty");
    }
    if machine_on(state, l) {
        return failure("TurnMachineOn: the machine is already on (the skill ends at once)");
    }
    if !jug_in_machine(state, l) {
        return failure("TurnMachineOn: the button does nothing without the jug in the machine (the skill stalls)");
    }
    let mut next = state.clone();
    set_feat(&mut next, l.machine, "is_on", 1.0);
    set_feat(&mut next, l.jug, "is_filled", 1.0);
    let at = DVec3::new(BUTTON.0, BUTTON.1 - PRESS_STANDOFF, BUTTON.2);
    set_hand(&mut next, l, at, HOME_TILT, HOME_WRIST, feat(state, l.robot, "fingers"));
    SkillOutcome::Success(next)
}

/// `Pour(?robot, ?jug, ?cup)`: with the jug in hand, go to the cup's pour point and tip the
/// jug; while the jug is filled each step adds a fixed amount until the cup holds more than its
/// target. An empty jug pours nothing (a stall) and a filled cup ends the skill at once. The
/// jug never empties; the hand stays tipped at the pour point.
pub fn pour(state: &State, l: &Layout, cup: ObjectId) -> SkillOutcome {
    if !holding(state, l) {
        return failure("Pour is not initiable: the jug is not held");
    }
    if cup_filled(state, cup) {
        return failure("Pour: the cup is already filled (the skill ends at once)");
    }
    if !jug_filled(state, l) {
        return failure("Pour: the jug is empty, nothing comes out (the skill stalls)");
    }
    let (current, target) = (feat(state, cup, "current_liquid"), feat(state, cup, "target_liquid"));
    let mut level = current;
    while level <= target {
        level += POUR_STEP;
    }
    let mut next = state.clone();
    set_feat(&mut next, cup, "current_liquid", level);
    let p = super::truth::pour_point(state, cup);
    set_feat(&mut next, l.jug, "x", p.x);
    set_feat(&mut next, l.jug, "y", p.y);
    set_feat(&mut next, l.jug, "z", p.z);
    // The hand holds the handle (placed as PickJug places it) of the jug tipped for pouring.
    let wrist = feat(state, l.robot, "wrist");
    set_hand(&mut next, l, nominal_grasp(p, POUR_TILT), POUR_TILT, wrist, FINGERS_CLOSED);
    SkillOutcome::Success(next)
}
