//! Piles of cubes, shared by Blocks and Balance: the reference's `blocks`/`balance` abstract
//! simulators (pick, stack, put down at a point), their geometric predicates and tolerances,
//! pile sampling, and how blocks and the gripper are drawn.

use glam::Vec3;
use vispred_core::{ObjectId, State};

use super::{feat, set_feat};
use crate::rng::Rng;
use crate::world::{Body, Gripper, Pose, Scene};

pub const BLOCK_SIZE: f64 = 0.045;
pub const TABLE_HEIGHT: f64 = 0.2;
/// Centre height of a block resting on the table (or a plate).
pub const ON_TABLE_Z: f64 = TABLE_HEIGHT + BLOCK_SIZE / 2.0;
/// Carry height, and the robot's resting height.
pub const PICK_Z: f64 = 0.7;
pub const X_LB: f64 = 1.325;
pub const X_UB: f64 = 1.375;
pub const Y_LB: f64 = 0.4;
pub const Y_UB: f64 = 1.1;
pub const HELD_TOL: f64 = 0.5;
pub const PICK_TOL: f64 = 1e-4;
pub const ON_TOL: f64 = 0.01;
/// Two points are clear of each other when they differ by more than this in x (or in y).
pub const CLEARANCE: f64 = 2.0 * BLOCK_SIZE;
pub const ROBOT_BASE: Vec3 = Vec3::new(0.75, 0.7441, 0.0);

/// numpy's `isclose` (relative tolerance 1e-5 included), which the reference's tests use.
fn close(a: f64, b: f64, atol: f64) -> bool {
    (a - b).abs() <= atol + 1e-5 * b.abs()
}

/// The robot and the blocks of a state.
pub struct Piles {
    pub robot: ObjectId,
    pub blocks: Vec<ObjectId>,
}

impl Piles {
    pub fn of(state: &State) -> Piles {
        let t = &state.types;
        let of = |name: &str| t.get(name).map(|ty| state.objects.of_type(t, ty)).unwrap_or_default();
        Piles { robot: of("robot")[0], blocks: of("block") }
    }
}

pub fn pos(state: &State, b: ObjectId) -> (f64, f64, f64) {
    (feat(state, b, "pose_x"), feat(state, b, "pose_y"), feat(state, b, "pose_z"))
}

pub fn is_held(state: &State, b: ObjectId) -> bool {
    feat(state, b, "held") >= HELD_TOL
}

/// `On(b1, b2)`: neither held, and b1's centre is b2's centre plus one block height.
pub fn on(state: &State, b1: ObjectId, b2: ObjectId) -> bool {
    if is_held(state, b1) || is_held(state, b2) {
        return false;
    }
    let ((x1, y1, z1), (x2, y2, z2)) = (pos(state, b1), pos(state, b2));
    close(x1, x2, ON_TOL) && close(y1, y2, ON_TOL) && close(z1, z2 + BLOCK_SIZE, ON_TOL)
}

/// Not held and resting at table (plate) height.
pub fn at_table_height(state: &State, b: ObjectId) -> bool {
    let z = feat(state, b, "pose_z");
    !is_held(state, b) && ON_TABLE_Z - ON_TOL < z && z < ON_TABLE_Z + ON_TOL
}

pub fn gripper_open(state: &State, robot: ObjectId) -> bool {
    feat(state, robot, "fingers") == 1.0
}

pub fn held_block(state: &State, p: &Piles) -> Option<ObjectId> {
    p.blocks.iter().copied().find(|&b| is_held(state, b))
}

/// The reference's symbolic Clear: not held, and no block on it.
pub fn clear(state: &State, p: &Piles, b: ObjectId) -> bool {
    held_block(state, p) != Some(b) && !p.blocks.iter().any(|&o| on(state, o, b))
}

/// `a` rests on `b` directly or through a tower of blocks (what "a is on top of b" means to
/// the visual judges).
pub fn above_in_tower(state: &State, p: &Piles, a: ObjectId, b: ObjectId) -> bool {
    let mut cur = a;
    for _ in 0..p.blocks.len() {
        let Some(&below) = p.blocks.iter().find(|&&o| on(state, cur, o)) else { return false };
        if below == b {
            return true;
        }
        cur = below;
    }
    false
}

/// The block nearest (x, y, z) within the pick tolerance.
fn block_at(state: &State, p: &Piles, x: f64, y: f64, z: f64) -> Option<ObjectId> {
    p.blocks
        .iter()
        .copied()
        .filter(|&b| {
            let (bx, by, bz) = pos(state, b);
            close(x, bx, PICK_TOL) && close(y, by, PICK_TOL) && close(z, bz, PICK_TOL)
        })
        .min_by(|&a, &b| {
            let d = |o| {
                let (ox, oy, oz) = pos(state, o);
                (ox - x).powi(2) + (oy - y).powi(2) + (oz - z).powi(2)
            };
            d(a).total_cmp(&d(b))
        })
}

/// The highest block at (x, y) below height z.
fn highest_below(state: &State, p: &Piles, x: f64, y: f64, z: f64) -> Option<ObjectId> {
    p.blocks
        .iter()
        .copied()
        .filter(|&b| {
            let (bx, by, bz) = pos(state, b);
            close(x, bx, PICK_TOL) && close(y, by, PICK_TOL) && bz < z - PICK_TOL
        })
        .max_by(|&a, &b| feat(state, a, "pose_z").total_cmp(&feat(state, b, "pose_z")))
}

/// Whether (x, y) differs from every point by more than the clearance in x, or from every point
/// by more than it in y (so in practice: in y, as x spans only 0.05).
pub fn xy_is_clear(x: f64, y: f64, others: &[(f64, f64)]) -> bool {
    others.iter().all(|&(ox, _)| (x - ox).abs() > CLEARANCE) || others.iter().all(|&(_, oy)| (y - oy).abs() > CLEARANCE)
}

/// Moves the robot's end effector (our addition to the abstract model, as the reference's
/// PyBullet execution moves it: the hand ends above where it grasped or released).
fn move_robot(next: &mut State, robot: ObjectId, x: f64, y: f64, z: f64) {
    set_feat(next, robot, "pose_x", x);
    set_feat(next, robot, "pose_y", y);
    set_feat(next, robot, "pose_z", z);
}

/// `Pick(?robot, ?block)`: needs open fingers and a clear block, which rises to the carry
/// height with the hand closed around it.
pub fn pick(state: &State, p: &Piles, block: ObjectId) -> Result<State, &'static str> {
    if !gripper_open(state, p.robot) {
        return Err("the gripper is closed (it is already holding a block)");
    }
    let (x, y, z) = pos(state, block);
    let Some(b) = block_at(state, p, x, y, z) else { return Err("there is no block at that pose") };
    if !clear(state, p, b) {
        return Err("another block is on top of it");
    }
    let mut next = state.clone();
    set_feat(&mut next, b, "pose_x", x);
    set_feat(&mut next, b, "pose_y", y);
    set_feat(&mut next, b, "pose_z", PICK_Z);
    set_feat(&mut next, b, "held", 1.0);
    set_feat(&mut next, p.robot, "fingers", 0.0);
    move_robot(&mut next, p.robot, x, y, PICK_Z);
    Ok(next)
}

/// `Stack(?robot, ?otherblock)`: the held block snaps onto the highest block at the other
/// block's xy below one block above it, which must be clear and not the held block itself.
pub fn stack(state: &State, p: &Piles, other: ObjectId) -> Result<State, &'static str> {
    if gripper_open(state, p.robot) {
        return Err("the gripper is open (it holds nothing)");
    }
    let Some(held) = held_block(state, p) else { return Err("nothing is held") };
    let (ox, oy, oz) = pos(state, other);
    let Some(below) = highest_below(state, p, ox, oy, oz + BLOCK_SIZE) else {
        return Err("there is no block to stack onto");
    };
    if below == held {
        return Err("a block cannot be stacked onto itself");
    }
    if !clear(state, p, below) {
        return Err("the block to stack onto is not clear");
    }
    let (bx, by, bz) = pos(state, below);
    let mut next = state.clone();
    set_feat(&mut next, held, "pose_x", bx);
    set_feat(&mut next, held, "pose_y", by);
    set_feat(&mut next, held, "pose_z", bz + BLOCK_SIZE);
    set_feat(&mut next, held, "held", 0.0);
    set_feat(&mut next, p.robot, "fingers", 1.0);
    move_robot(&mut next, p.robot, bx, by, PICK_Z);
    Ok(next)
}

/// Puts the held block down at (x, y) on the table or a plate if the point is clear of the
/// other blocks — and of the held block's own recorded xy when `check_held` (Blocks does,
/// Balance does not).
pub fn put_down(state: &State, p: &Piles, x: f64, y: f64, check_held: bool) -> Result<State, &'static str> {
    if gripper_open(state, p.robot) {
        return Err("the gripper is open (it holds nothing)");
    }
    let Some(held) = held_block(state, p) else { return Err("nothing is held") };
    let others: Vec<(f64, f64)> = p
        .blocks
        .iter()
        .filter(|&&b| check_held || b != held)
        .map(|&b| (feat(state, b, "pose_x"), feat(state, b, "pose_y")))
        .collect();
    if !xy_is_clear(x, y, &others) {
        return Err("the spot is too close to another block");
    }
    let mut next = state.clone();
    set_feat(&mut next, held, "pose_x", x);
    set_feat(&mut next, held, "pose_y", y);
    set_feat(&mut next, held, "pose_z", ON_TABLE_Z);
    set_feat(&mut next, held, "held", 0.0);
    set_feat(&mut next, p.robot, "fingers", 1.0);
    move_robot(&mut next, p.robot, x, y, PICK_Z);
    Ok(next)
}

/// Splits blocks `0..n` into piles in index order: block 0 starts a pile, each later block
/// starts a new one with probability `p_new` while fewer than `max_piles` exist.
pub fn sample_partition(n: usize, p_new: f64, max_piles: usize, rng: &mut Rng) -> Vec<Vec<usize>> {
    let mut piles: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        // The draw happens whether or not a new pile is allowed, as in the reference.
        if (i == 0 || rng.bernoulli(p_new)) && piles.len() < max_piles {
            piles.push(Vec::new());
        }
        piles.last_mut().expect("block 0 starts a pile").push(i);
    }
    piles
}

/// Sets the poses and colours of a state's blocks from piles and the piles' (x, y).
pub fn place_piles(state: &mut State, p: &Piles, piles: &[Vec<usize>], xys: &[(f64, f64)], rng: &mut Rng) {
    let mut placed = vec![(0usize, 0usize); p.blocks.len()];
    for (i, pile) in piles.iter().enumerate() {
        for (j, &b) in pile.iter().enumerate() {
            placed[b] = (i, j);
        }
    }
    for (b, &(i, j)) in placed.iter().enumerate() {
        let o = p.blocks[b];
        let (x, y) = xys[i];
        set_feat(state, o, "pose_x", x);
        set_feat(state, o, "pose_y", y);
        set_feat(state, o, "pose_z", TABLE_HEIGHT + BLOCK_SIZE * (0.5 + j as f64));
        set_feat(state, o, "held", 0.0);
        set_feat(state, o, "color_r", rng.next_f64());
        set_feat(state, o, "color_g", rng.next_f64());
        set_feat(state, o, "color_b", rng.next_f64());
    }
    set_feat(state, p.robot, "pose_x", (X_LB + X_UB) / 2.0);
    set_feat(state, p.robot, "pose_y", (Y_LB + Y_UB) / 2.0);
    set_feat(state, p.robot, "pose_z", PICK_Z);
    set_feat(state, p.robot, "fingers", 1.0);
}

/// One (x, y) per pile, each clear of the earlier ones, from `draw`; `None` if some pile finds
/// no spot in `tries` draws.
pub fn sample_pile_xys(
    n_piles: usize,
    tries: usize,
    rng: &mut Rng,
    mut draw: impl FnMut(&mut Rng) -> (f64, f64),
) -> Option<Vec<(f64, f64)>> {
    let mut xys: Vec<(f64, f64)> = Vec::with_capacity(n_piles);
    for _ in 0..n_piles {
        let xy = (0..tries).map(|_| draw(rng)).find(|&(x, y)| xy_is_clear(x, y, &xys))?;
        xys.push(xy);
    }
    Some(xys)
}

/// The blocks as coloured cubes and the gripper at the robot's pose, closed around the held
/// block if there is one.
pub fn draw_blocks_and_gripper(scene: &mut Scene, state: &State, p: &Piles) {
    let half = Vec3::splat(BLOCK_SIZE as f32 / 2.0);
    for &b in &p.blocks {
        let (x, y, z) = pos(state, b);
        let rgb = [feat(state, b, "color_r"), feat(state, b, "color_g"), feat(state, b, "color_b")].map(|c| c as f32);
        scene.push(Body::cuboid(Vec3::new(x as f32, y as f32, z as f32), half, rgb, Some(b)));
    }
    let (rx, ry, rz) = pos(state, p.robot);
    let half_gap = if gripper_open(state, p.robot) {
        Gripper::OPEN
    } else if held_block(state, p).is_some() {
        BLOCK_SIZE as f32 / 2.0
    } else {
        Gripper::SHUT
    };
    let ee = Pose::at(Vec3::new(rx as f32, ry as f32, rz as f32));
    scene.extend(Gripper { ee, half_gap, base: ROBOT_BASE, owner: p.robot }.bodies());
}
