//! Cover's skills as the reference's abstract simulator runs them (`CoverEnv.simulate` with the
//! typed options): both move the hand to a normalized position `u` and then grasp or release.

use vispred_core::{ObjectId, SkillOutcome, State};

use super::{Cover, Layout, Variant};
use crate::envs::{failure, feat, set_feat};

/// `Pick(?block)`: the hand goes to the block's position. Not initiable for a heavy block in
/// Cover Heavy.
pub fn pick(env: &Cover, state: &State, block: ObjectId) -> SkillOutcome {
    if env.variant == Variant::Heavy && feat(state, block, "is_heavy") != 0.0 {
        return failure("Pick is not initiable: the block cannot be lifted");
    }
    let u = feat(state, block, "pose_y_norm");
    move_hand(state, u).unwrap_or_else(|why| failure(format!("Pick: {}", why.text(Skill::Pick))))
}

/// `Place(?block, ?target)`: the hand goes to the target's position and puts down whatever it
/// holds; the block argument is ignored (a kept quirk). Not initiable with an empty hand.
pub fn place(state: &State, target: ObjectId) -> SkillOutcome {
    let l = Layout::of(state);
    if held_block(state, &l).is_none() {
        return failure("Place is not initiable: the hand is empty");
    }
    let u = feat(state, target, "pose_y_norm");
    move_hand(state, u).unwrap_or_else(|why| failure(format!("Place: {}", why.text(Skill::Place))))
}

#[derive(Clone, Copy)]
enum Skill {
    Pick,
    Place,
}

/// Why the hand's move changed nothing (the reference's noop).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Noop {
    OutsideHandRegions,
    HoldingAndAboveBlock,
    NothingToGrasp,
    Collision,
    NoTarget,
}

impl Noop {
    fn text(self, skill: Skill) -> &'static str {
        match (self, skill) {
            (Noop::OutsideHandRegions, _) => "the hand cannot go there",
            (Noop::HoldingAndAboveBlock, Skill::Pick) => "another block is already held",
            (Noop::HoldingAndAboveBlock, Skill::Place) => "the target is already covered by a block",
            (Noop::NothingToGrasp, _) => "there is no block there",
            (Noop::Collision, _) => "the block would collide with another block",
            (Noop::NoTarget, _) => "the block would not land on a target",
        }
    }
}

fn held_block(state: &State, l: &Layout) -> Option<ObjectId> {
    l.blocks.iter().copied().find(|&b| feat(state, b, "grasp") != -1.0)
}

fn extent(state: &State, o: ObjectId) -> (f64, f64) {
    let (p, w) = (feat(state, o, "pose_y_norm"), feat(state, o, "width"));
    (p - w / 2.0, p + w / 2.0)
}

/// The simulator's step for a hand move to `u`: grasp the block there if the hand is empty,
/// place the held block there if no other block is there, else nothing.
fn move_hand(state: &State, u: f64) -> Result<SkillOutcome, Noop> {
    let l = Layout::of(state);
    let in_region = l.blocks.iter().any(|&b| {
        let (lo, hi) = extent(state, b);
        lo <= u && u <= hi
    }) || l.targets.iter().any(|&t| {
        let (p, w) = (feat(state, t, "pose_y_norm"), feat(state, t, "width"));
        p - w / 10.0 <= u && u <= p + w / 10.0
    });
    if !in_region {
        return Err(Noop::OutsideHandRegions);
    }
    let held = held_block(state, &l);
    let above = l.blocks.iter().copied().find(|&b| {
        let (lo, hi) = extent(state, b);
        feat(state, b, "grasp") == -1.0 && lo <= u && u <= hi
    });
    let mut next = state.clone();
    match (held, above) {
        (None, Some(b)) => {
            // The grasped block's pose stays where it was; only the grasp records the hand.
            set_feat(&mut next, b, "grasp", u - feat(state, b, "pose_y_norm"));
            set_feat(&mut next, l.robot, "pose_y_norm", u);
            set_feat(&mut next, l.robot, "fingers", 0.0);
        }
        (Some(h), None) => {
            let new_pose = u - feat(state, h, "grasp");
            let w = feat(state, h, "width");
            let collides = l
                .blocks
                .iter()
                .filter(|&&b| b != h)
                .any(|&b| (feat(state, b, "pose_y_norm") - new_pose).abs() <= (w + feat(state, b, "width")) * 0.5);
            if collides {
                return Err(Noop::Collision);
            }
            let on_target = l.targets.iter().any(|&t| {
                let (lo, hi) = extent(state, t);
                lo <= u && u <= hi
            });
            if !on_target {
                return Err(Noop::NoTarget);
            }
            set_feat(&mut next, l.robot, "pose_y_norm", u);
            set_feat(&mut next, l.robot, "fingers", 1.0);
            set_feat(&mut next, h, "pose_y_norm", new_pose);
            set_feat(&mut next, h, "grasp", -1.0);
        }
        (Some(_), Some(_)) => return Err(Noop::HoldingAndAboveBlock),
        (None, None) => return Err(Noop::NothingToGrasp),
    }
    Ok(SkillOutcome::Success(next))
}
