//! The kinematic 3D world an environment state is drawn as: rigid bodies (boxes, cylinders,
//! spheres) with poses, colours and the state object they belong to, a two-finger gripper on a
//! stylised arm, and attachments (a held object posed relative to the gripper).
//!
//! Environments keep their logic on features (as the reference's simulators do); a [`Scene`]
//! is built from a state whenever it is rendered or judged geometrically.

mod mesh;

pub use mesh::{Triangle, tessellate};

use glam::{Mat3, Quat, Vec3};
use vispred_core::ObjectId;

/// A rigid transform: rotate, then translate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub pos: Vec3,
    pub rot: Quat,
}

impl Pose {
    pub fn at(pos: Vec3) -> Self {
        Pose { pos, rot: Quat::IDENTITY }
    }

    pub fn new(pos: Vec3, rot: Quat) -> Self {
        Pose { pos, rot }
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.pos + self.rot * p
    }

    /// `self` after `local`: the world pose of something posed `local` in this frame.
    pub fn then(&self, local: &Pose) -> Pose {
        Pose { pos: self.apply(local.pos), rot: self.rot * local.rot }
    }

    pub fn inverse(&self) -> Pose {
        let rot = self.rot.inverse();
        Pose { pos: -(rot * self.pos), rot }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box with these half extents.
    Cuboid {
        half: Vec3,
    },
    /// A cylinder along its local z axis. An open top (a cup) is drawn from both sides, so the
    /// inside shows.
    Cylinder {
        radius: f32,
        half_height: f32,
        open_top: bool,
    },
    Sphere {
        radius: f32,
    },
}

/// One rigid body. `owner` is the state object whose mask it belongs to (`None`: scenery such
/// as the floor, a pedestal or liquid, which is drawn but never labelled).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub shape: Shape,
    pub pose: Pose,
    /// Linear RGB in [0, 1] and opacity.
    pub rgba: [f32; 4],
    pub owner: Option<ObjectId>,
}

impl Body {
    pub fn new(shape: Shape, pose: Pose, rgb: [f32; 3], owner: Option<ObjectId>) -> Self {
        Body { shape, pose, rgba: [rgb[0], rgb[1], rgb[2], 1.0], owner }
    }

    pub fn cuboid(centre: Vec3, half: Vec3, rgb: [f32; 3], owner: Option<ObjectId>) -> Self {
        Body::new(Shape::Cuboid { half }, Pose::at(centre), rgb, owner)
    }

    pub fn with_alpha(mut self, alpha: f32) -> Self {
        self.rgba[3] = alpha;
        self
    }

    pub fn is_transparent(&self) -> bool {
        self.rgba[3] < 1.0
    }

    /// A box from `a` to `b` with a square cross-section (an arm link).
    pub fn link(a: Vec3, b: Vec3, thickness: f32, rgb: [f32; 3], owner: Option<ObjectId>) -> Self {
        let d = b - a;
        let len = d.length().max(1e-6);
        let rot = Quat::from_rotation_arc(Vec3::Z, d / len);
        let half = Vec3::new(thickness / 2.0, thickness / 2.0, len / 2.0);
        Body::new(Shape::Cuboid { half }, Pose::new((a + b) / 2.0, rot), rgb, owner)
    }

    /// The body's corner points (boxes) or a bounding sample of its surface, in world frame.
    fn extreme_points(&self) -> Vec<Vec3> {
        let local: Vec<Vec3> = match self.shape {
            Shape::Cuboid { half } => corners(half),
            Shape::Cylinder { radius, half_height, .. } => corners(Vec3::new(radius, radius, half_height)),
            Shape::Sphere { radius } => corners(Vec3::splat(radius)),
        };
        local.into_iter().map(|p| self.pose.apply(p)).collect()
    }
}

fn corners(h: Vec3) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                out.push(Vec3::new(sx * h.x, sy * h.y, sz * h.z));
            }
        }
    }
    out
}

/// An axis-aligned box in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) / 2.0
    }

    /// The gap between the boxes along the axis where they are farthest apart (negative when
    /// they overlap on every axis).
    pub fn gap(&self, o: &Aabb) -> f32 {
        let g = (o.min - self.max).max(self.min - o.max);
        g.max_element()
    }

    /// Whether the xy footprints overlap by more than `margin`.
    pub fn footprints_overlap(&self, o: &Aabb, margin: f32) -> bool {
        self.min.x + margin < o.max.x
            && o.min.x + margin < self.max.x
            && self.min.y + margin < o.max.y
            && o.min.y + margin < self.max.y
    }
}

/// Everything drawn for one state.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub bodies: Vec<Body>,
}

impl Scene {
    pub fn push(&mut self, body: Body) {
        self.bodies.push(body);
    }

    pub fn extend(&mut self, bodies: impl IntoIterator<Item = Body>) {
        self.bodies.extend(bodies);
    }

    /// The world box around every body of `obj` (`None` if it has none).
    pub fn object_aabb(&self, obj: ObjectId) -> Option<Aabb> {
        let mut it = self.bodies.iter().filter(|b| b.owner == Some(obj)).flat_map(Body::extreme_points);
        let first = it.next()?;
        let (min, max) = it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
        Some(Aabb { min, max })
    }
}

/// The arm is darker than the hand, so the hand stands out even in front of the arm's column.
pub const ROBOT_GREY: [f32; 3] = [0.40, 0.43, 0.50];
pub const HAND_GREY: [f32; 3] = [0.80, 0.81, 0.83];
pub const FINGER_GREY: [f32; 3] = [0.12, 0.12, 0.14];

/// A two-finger gripper on a stub, carried by a stylised arm from a fixed base.
///
/// In the gripper frame the fingers point along −z from the end effector (EE) and open along
/// ±y; the EE is the point between the fingertips' grasp surfaces.
#[derive(Clone, Copy, Debug)]
pub struct Gripper {
    pub ee: Pose,
    /// Half the gap between the fingers' inner faces.
    pub half_gap: f32,
    /// Where the arm's column stands on the floor.
    pub base: Vec3,
    pub owner: ObjectId,
}

impl Gripper {
    /// Half gap of open fingers: wide enough to be told apart from closed ones at a glance.
    pub const OPEN: f32 = 0.045;
    /// Half gap of closed, empty fingers.
    pub const SHUT: f32 = 0.006;
    const FINGER_LEN: f32 = 0.035;
    const FINGER_T: f32 = 0.008;
    const COLUMN_H: f32 = 0.78;
    const ELBOW_RISE: f32 = 0.3;

    /// The gripper's bodies, arm included, all owned by the robot.
    pub fn bodies(&self) -> Vec<Body> {
        let o = Some(self.owner);
        let frame = self.ee;
        let mut out = Vec::with_capacity(8);
        for side in [-1.0f32, 1.0] {
            let centre = Vec3::new(0.0, side * (self.half_gap + Self::FINGER_T / 2.0), 0.005);
            let half = Vec3::new(0.011, Self::FINGER_T / 2.0, Self::FINGER_LEN / 2.0 + 0.005);
            out.push(Body::new(Shape::Cuboid { half }, frame.then(&Pose::at(centre)), FINGER_GREY, o));
        }
        let palm_z = Self::FINGER_LEN / 2.0 + 0.02;
        let palm_half = Vec3::new(0.016, self.half_gap + Self::FINGER_T + 0.006, 0.01);
        out.push(Body::new(Shape::Cuboid { half: palm_half }, frame.then(&Pose::at(Vec3::Z * palm_z)), HAND_GREY, o));
        let wrist_a = frame.apply(Vec3::Z * (palm_z + 0.01));
        let wrist_b = frame.apply(Vec3::Z * (palm_z + 0.09));
        out.push(Body::link(wrist_a, wrist_b, 0.028, HAND_GREY, o));
        // The arm: column, shoulder, an elbow lifted above the reach, forearm to the wrist.
        let column_top = self.base + Vec3::Z * Self::COLUMN_H;
        out.push(Body::cuboid(
            self.base + Vec3::Z * (Self::COLUMN_H / 2.0),
            Vec3::new(0.06, 0.06, Self::COLUMN_H / 2.0),
            ROBOT_GREY,
            o,
        ));
        let shoulder = column_top + Vec3::Z * 0.08;
        out.push(Body::link(column_top, shoulder, 0.07, ROBOT_GREY, o));
        // The elbow stands right above the wrist, so the forearm is vertical and hides as
        // little of the workspace as possible.
        let elbow = wrist_b + Vec3::Z * (Self::ELBOW_RISE.max(shoulder.z + 0.05 - wrist_b.z));
        out.push(Body::link(shoulder, elbow, 0.05, ROBOT_GREY, o));
        out.push(Body::link(elbow, wrist_b, 0.035, ROBOT_GREY, o));
        out
    }
}

/// The ground plane under everything (scenery: never labelled).
pub fn floor() -> Body {
    Body::cuboid(Vec3::new(1.0, 1.0, -0.01), Vec3::new(6.0, 6.0, 0.01), [0.72, 0.73, 0.7], None)
}

/// The rotation with columns `x`, `y`, `z` (an orthonormal frame).
pub fn frame_rotation(x: Vec3, y: Vec3, z: Vec3) -> Quat {
    Quat::from_mat3(&Mat3::from_cols(x, y, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_composition_and_inverse() {
        let p = Pose::new(Vec3::new(1.0, 2.0, 3.0), Quat::from_rotation_z(0.7));
        let q = Pose::new(Vec3::new(-0.5, 0.1, 0.0), Quat::from_rotation_x(0.3));
        let v = Vec3::new(0.2, -0.4, 0.9);
        assert!((p.then(&q).apply(v) - p.apply(q.apply(v))).length() < 1e-5);
        assert!((p.inverse().apply(p.apply(v)) - v).length() < 1e-5);
    }

    #[test]
    fn link_spans_its_end_points() {
        let a = Vec3::new(0.0, 0.0, 0.0);
        let b = Vec3::new(0.3, 0.4, 0.0);
        let l = Body::link(a, b, 0.02, [1.0; 3], None);
        let Shape::Cuboid { half } = l.shape else { panic!() };
        assert!((half.z * 2.0 - 0.5).abs() < 1e-5);
        assert!((l.pose.apply(Vec3::Z * half.z) - b).length() < 1e-5);
    }

    #[test]
    fn aabb_of_an_object() {
        let mut s = Scene::default();
        let id = ObjectId(2);
        s.push(Body::cuboid(Vec3::ZERO, Vec3::splat(0.5), [1.0; 3], Some(id)));
        s.push(Body::cuboid(Vec3::X * 2.0, Vec3::splat(0.5), [1.0; 3], Some(id)));
        let bb = s.object_aabb(id).unwrap();
        assert!((bb.max.x - 2.5).abs() < 1e-6 && (bb.min.x + 0.5).abs() < 1e-6);
        assert!(s.object_aabb(ObjectId(0)).is_none());
    }
}
