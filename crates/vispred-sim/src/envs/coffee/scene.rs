//! Coffee's scene: table, black machine with its dispense plate and a button and light bar
//! that are red when off and green when on, the translucent green jug (handle and spout show
//! which way it faces; brown coffee shows through when it is filled), open cups with their
//! liquid, and the gripper, which carries and tips the jug.

use glam::{DQuat, Quat, Vec3};
use vispred_core::{ObjectId, State};

use super::truth::{holding, jug_filled, jug_pose, machine_on};
use super::{BUTTON, DISPENSE_XY, FINGERS_CLOSED, FINGERS_OPEN, JUG_HEIGHT, Layout, TABLE_TOP};
use crate::envs::feat;
use crate::world::{Body, Gripper, Pose, ROBOT_GREY, Scene, Shape, floor};

const ROBOT_BASE: Vec3 = Vec3::new(0.75, 0.72, 0.0);
const MACHINE_BLACK: [f32; 3] = [0.1, 0.1, 0.1];
/// The reference's (0.5, 0.2, 0.2) and (0.2, 0.5, 0.2), brightened: on the black machine and
/// under shading the reference's shades are too dark to tell apart at a glance.
const BUTTON_OFF: [f32; 3] = [0.95, 0.22, 0.2];
const BUTTON_ON: [f32; 3] = [0.2, 0.95, 0.25];
const JUG_GREEN: [f32; 3] = [0.5, 1.0, 0.0];
const COFFEE: [f32; 3] = [0.3, 0.075, 0.0];
const CUP_LIQUID: [f32; 3] = [0.35, 0.1, 0.0];
const TABLE_GREY: [f32; 3] = [0.93, 0.93, 0.93];
/// The drawn jug is wider than the reference's nominal 0.0225 radius, so that its handle
/// (0.0675 from the axis) sits on its side as on the kettle mesh.
const JUG_RADIUS: f32 = 0.04;

fn v(p: glam::DVec3) -> Vec3 {
    p.as_vec3()
}

/// The colour an object is drawn in (for the judge's colour words).
pub fn colour_of(state: &State, l: &Layout, o: ObjectId) -> [f64; 3] {
    let rgb: [f32; 3] = if o == l.table {
        TABLE_GREY
    } else if o == l.machine {
        MACHINE_BLACK
    } else if o == l.jug {
        JUG_GREEN
    } else if o == l.robot {
        ROBOT_GREY
    } else {
        return [feat(state, o, "color_r"), feat(state, o, "color_g"), feat(state, o, "color_b")];
    };
    rgb.map(f64::from)
}

pub fn build(state: &State) -> Scene {
    let l = Layout::of(state);
    let mut s = Scene::default();
    s.push(floor());
    s.push(Body::cuboid(
        Vec3::new(0.75, 1.35, 0.0),
        Vec3::new(0.45, 0.25, TABLE_TOP as f32),
        TABLE_GREY,
        Some(l.table),
    ));
    machine(&mut s, state, &l);
    jug(&mut s, state, &l);
    for &c in &l.cups {
        cup(&mut s, state, c);
    }
    gripper(&mut s, state, &l);
    s
}

fn machine(s: &mut Scene, state: &State, l: &Layout) {
    let m = Some(l.machine);
    s.push(Body::cuboid(Vec3::new(0.98, 1.5125, 0.3375), Vec3::new(0.14, 0.0375, 0.1375), MACHINE_BLACK, m));
    // The top overhang reaching over the dispense plate.
    s.push(Body::cuboid(Vec3::new(0.98, 1.4175, 0.4575), Vec3::new(0.1, 0.0575, 0.0175), MACHINE_BLACK, m));
    let (dx, dy) = (DISPENSE_XY.0 as f32, DISPENSE_XY.1 as f32);
    let top = TABLE_TOP as f32;
    // The reference's base and plate are black; grey ones keep the coffee in the glass jug
    // visible when the jug stands on them.
    s.push(Body::cuboid(Vec3::new(dx, dy + 0.01, top + 0.0015), Vec3::new(0.08, 0.075, 0.0015), [0.3; 3], None));
    let disc = Shape::Cylinder { radius: 0.063, half_height: 0.002, open_top: false };
    s.push(Body::new(disc, Pose::at(Vec3::new(dx, dy, top + 0.005)), [0.55; 3], None));
    let light = if machine_on(state, l) { BUTTON_ON } else { BUTTON_OFF };
    let face = BUTTON.1 as f32 - 0.004;
    let button = Shape::Cylinder { radius: 0.015, half_height: 0.004, open_top: false };
    let facing_robot = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
    s.push(Body::new(button, Pose::new(Vec3::new(BUTTON.0 as f32, face, BUTTON.2 as f32), facing_robot), light, None));
    s.push(Body::cuboid(Vec3::new(BUTTON.0 as f32, face + 0.001, 0.432), Vec3::new(0.07, 0.003, 0.007), light, None));
}

fn jug(s: &mut Scene, state: &State, l: &Layout) {
    let (p, r) = jug_pose(state, l);
    let frame = Pose::new(v(p), r.as_quat());
    let j = Some(l.jug);
    let hh = JUG_HEIGHT as f32 / 2.0;
    let glass = |shape: Shape, at: Vec3| Body::new(shape, frame.then(&Pose::at(at)), JUG_GREEN, j).with_alpha(0.5);
    s.push(glass(Shape::Cylinder { radius: JUG_RADIUS, half_height: hh, open_top: false }, Vec3::ZERO));
    s.push(glass(Shape::Cuboid { half: Vec3::new(0.016, 0.007, 0.027) }, Vec3::new(JUG_RADIUS + 0.016, 0.0, 0.004)));
    s.push(glass(
        Shape::Cuboid { half: Vec3::new(0.013, 0.011, 0.006) },
        Vec3::new(-JUG_RADIUS - 0.01, 0.0, hh - 0.012),
    ));
    if jug_filled(state, l) {
        let liquid = Shape::Cylinder { radius: 0.034, half_height: 0.029, open_top: false };
        s.push(Body::new(liquid, frame.then(&Pose::at(Vec3::new(0.0, 0.0, -0.008))), COFFEE, None));
    }
}

fn cup(s: &mut Scene, state: &State, c: ObjectId) {
    let cap = feat(state, c, "capacity_liquid") as f32;
    let radius = 0.5 * cap + 0.012;
    let (x, y) = (feat(state, c, "x") as f32, feat(state, c, "y") as f32);
    let rgb = [feat(state, c, "color_r"), feat(state, c, "color_g"), feat(state, c, "color_b")].map(|x| x as f32);
    // The cup's bottom sits a millimetre above the table top, so the two never z-fight.
    let bottom = TABLE_TOP as f32 + 0.001;
    let wall = Shape::Cylinder { radius, half_height: cap / 2.0, open_top: true };
    s.push(Body::new(wall, Pose::at(Vec3::new(x, y, bottom + cap / 2.0)), rgb, Some(c)));
    let level = (feat(state, c, "current_liquid") as f32).min(0.97 * cap);
    if level > 0.0 {
        let liquid = Shape::Cylinder { radius: radius - 0.004, half_height: level / 2.0, open_top: false };
        s.push(Body::new(liquid, Pose::at(Vec3::new(x, y, bottom + 0.001 + level / 2.0)), CUP_LIQUID, None));
    }
}

fn gripper(s: &mut Scene, state: &State, l: &Layout) {
    let f = |n: &str| feat(state, l.robot, n);
    let rot = DQuat::from_rotation_z(f("wrist") + std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_x(f("tilt"));
    let ee = Pose::new(Vec3::new(f("x") as f32, f("y") as f32, f("z") as f32), rot.as_quat());
    let open = f("fingers") > (FINGERS_OPEN + FINGERS_CLOSED) / 2.0;
    let half_gap = match (open, holding(state, l)) {
        (true, _) => Gripper::OPEN,
        (false, true) => 0.007,
        (false, false) => Gripper::SHUT,
    };
    s.extend(Gripper { ee, half_gap, base: ROBOT_BASE, owner: l.robot }.bodies());
}
