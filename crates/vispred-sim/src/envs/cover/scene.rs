//! Cover's scene: the table, translucent (Cover) or blue (Cover Heavy) targets, blocks, and
//! the gripper above the line, with a held block between its closed fingers.

use glam::Vec3;
use vispred_core::State;

use super::truth::{colour_rgb, holding};
use super::{BLOCK_SIZE, Cover, Layout, TABLE_TOP, Variant, WORKSPACE_X, world_y};
use crate::envs::feat;
use crate::world::{Body, Gripper, Pose, Scene, floor};

/// Targets are drawn 1 mm thick (the reference's 0.1 mm slab would z-fight with the table).
const TARGET_THICKNESS: f32 = 0.001;
pub const ROBOT_BASE: Vec3 = Vec3::new(0.75, 0.7441, 0.0);

pub fn build(env: &Cover, state: &State) -> Scene {
    let l = Layout::of(state);
    let mut s = Scene::default();
    s.push(floor());
    s.push(Body::cuboid(
        Vec3::new(1.35, 0.75, 0.0),
        Vec3::new(0.25, 0.45, TABLE_TOP as f32),
        colour_rgb(env.variant, state, l.table),
        Some(l.table),
    ));
    for &t in &l.targets {
        let half = Vec3::new(BLOCK_SIZE as f32 / 2.0, feat(state, t, "width") as f32 / 2.0, TARGET_THICKNESS / 2.0);
        let centre = Vec3::new(WORKSPACE_X as f32, world_y(feat(state, t, "pose_y_norm")) as f32, TABLE_TOP as f32);
        let body =
            Body::cuboid(centre + Vec3::Z * (TARGET_THICKNESS / 2.0), half, colour_rgb(env.variant, state, t), Some(t));
        s.push(if env.variant == Variant::Cover { body.with_alpha(0.5) } else { body });
    }
    let ee = Vec3::new(
        feat(state, l.robot, "pose_x") as f32,
        world_y(feat(state, l.robot, "pose_y_norm")) as f32,
        feat(state, l.robot, "pose_z") as f32,
    );
    let mut half_gap = if feat(state, l.robot, "fingers") == 1.0 { Gripper::OPEN } else { Gripper::SHUT };
    for &b in &l.blocks {
        let w = feat(state, b, "width") as f32;
        let half = Vec3::new(BLOCK_SIZE as f32 / 2.0, w / 2.0, BLOCK_SIZE as f32 / 2.0);
        let centre = if holding(state, b) {
            // Attached: the block hangs in the hand at the grasp offset.
            half_gap = w / 2.0;
            let u = feat(state, l.robot, "pose_y_norm") - feat(state, b, "grasp");
            Vec3::new(ee.x, world_y(u) as f32, ee.z)
        } else {
            Vec3::new(
                WORKSPACE_X as f32,
                world_y(feat(state, b, "pose_y_norm")) as f32,
                (TABLE_TOP + BLOCK_SIZE / 2.0) as f32,
            )
        };
        s.push(Body::cuboid(centre, half, colour_rgb(env.variant, state, b), Some(b)));
    }
    s.extend(Gripper { ee: Pose::at(ee), half_gap, base: ROBOT_BASE, owner: l.robot }.bodies());
    s
}
