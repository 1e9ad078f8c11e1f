//! Balance (`balance`): blocks in at most two piles on two plates, and a button that turns the
//! machine on only when both plates carry the same number of blocks (docs/environments.md §6). Pick and Stack
//! are Blocks' skills; PutOnPlate drops at one fixed spot per plate; TurnMachineOn is
//! initiable only with an open gripper and balanced plates. Balance is by counts, not
//! heights, and the plates are just the two halves of y around 0.75.

mod tasks;
mod truth;

use std::sync::Arc;

use glam::Vec3;
use vispred_core::{EnvError, JudgeError, ObjectId, Objects, SkillOutcome, Split, State, Task, VisualQuery};

use super::piles::{self, Piles};
use super::{
    Base, Models, World, build_types, failure, feat, oracle_predicates, predicate_table, set_feat, skill_specs,
};
use crate::config::{CommonDefaults, CommonSettings, ConfigError, CountRule, EnvConfig, SettingsReader};
use crate::render::{Renderer, TABLE_VIEW, View};
use crate::rng::Rng;
use crate::truth::GroundTruth;
use crate::world::{Body, Scene, Shape, floor};

pub use truth::BalanceTruth;

/// The y that splits the two plates.
pub const MID_Y: f64 = 0.75;
/// PutOnPlate's fixed (oracle-sampler) spots, as normalized (x, y).
pub const PLATE1_SPOT: (f64, f64) = (0.09, 0.06);
pub const PLATE3_SPOT: (f64, f64) = (0.09, 0.84);
/// The button (the machine): a sphere on the middle pedestal.
pub const BUTTON: (f64, f64, f64) = (1.35, 0.75, 0.2);
pub const BUTTON_RADIUS: f32 = 0.04;

const SUMMARY: &str = "Blocks stand in at most two piles on two plates (plate1 left, plate3 right); the goal is \
    to turn the machine on by pressing its button, which works only when both plates carry the same number of \
    blocks (counts, not heights) and the gripper is open. PutOnPlate drops the held block at one fixed spot per \
    plate and fails if another block is within 0.09 (in y). The learner starts from Blocks-style predicates and \
    must invent something like OnPlate and Balanced.";

pub struct Balance {
    base: Base,
    truth: BalanceTruth,
}

impl Balance {
    pub fn new(config: &EnvConfig) -> Result<Self, ConfigError> {
        let mut r = SettingsReader::new(config, "balance");
        let common = CommonSettings::read(
            &mut r,
            &CommonDefaults {
                train_objects: &[2, 4],
                test_objects: &[4, 6],
                weights: Some(&[0.3, 0.7]),
                num_train_tasks: 10,
                // Odd counts can never balance (a held block counts for neither side, but the
                // button needs an open gripper).
                rule: CountRule { min: 2, max: 14, even: true, what: "blocks" },
            },
        )?;
        let settings = r.finish()?;
        let types = build_types(&[
            ("robot", &[("pose_x", true), ("pose_y", true), ("pose_z", true), ("fingers", true)]),
            ("plate", &[]),
            ("machine", &[("is_on", true)]),
            (
                "block",
                &[
                    ("pose_x", true),
                    ("pose_y", true),
                    ("pose_z", true),
                    ("held", true),
                    ("color_r", true),
                    ("color_g", true),
                    ("color_b", true),
                ],
            ),
        ]);
        let goal_preds = predicate_table(&types, &[("MachineOn", &["machine"])]);
        let skills = skill_specs(
            &types,
            &[
                ("Pick", &["robot", "block"]),
                ("Stack", &["robot", "block"]),
                ("PutOnPlate", &["robot", "plate"]),
                ("TurnMachineOn", &["robot", "plate", "plate"]),
            ],
        );
        let base = Base {
            name: "balance",
            summary: SUMMARY,
            types,
            skills,
            goal_preds,
            common,
            settings,
            renderer: Renderer::new(),
        };
        Ok(Balance { base, truth: BalanceTruth })
    }

    /// Robot 1, plate1 4 and plate3 3 (the reference's body ids; 2 and 5 are the unlabelled
    /// pedestal and beam), the machine 6, blocks from 7.
    fn objects(&self, n: usize) -> Arc<Objects> {
        let b = &self.base;
        let mut o = Objects::new();
        o.add("robby", b.ty("robot"), 1).expect("unique");
        o.add("plate1", b.ty("plate"), 4).expect("unique");
        o.add("plate3", b.ty("plate"), 3).expect("unique");
        o.add("mac", b.ty("machine"), 6).expect("unique");
        for i in 0..n as u32 {
            o.add(&format!("block{i}"), b.ty("block"), 7 + i).expect("unique");
        }
        Arc::new(o)
    }
}

/// Where the objects of a Balance state are.
pub(crate) struct Layout {
    pub plate1: ObjectId,
    pub plate3: ObjectId,
    pub machine: ObjectId,
}

impl Layout {
    pub fn of(state: &State) -> Layout {
        let get = |n: &str| state.objects.get(n).unwrap_or_else(|| panic!("balance states have {n}"));
        Layout { plate1: get("plate1"), plate3: get("plate3"), machine: get("mac") }
    }
}

/// `PutOnPlate(?robot, ?plate)`: the plate only picks the sampler's fixed spot; the skill then
/// checks nothing about the plate, only that no other block is within the clearance.
fn put_on_plate(state: &State, plate: ObjectId) -> SkillOutcome {
    let (xn, yn) = if state.objects.name(plate) == "plate1" { PLATE1_SPOT } else { PLATE3_SPOT };
    let (x, y) = (piles::X_LB + (piles::X_UB - piles::X_LB) * xn, piles::Y_LB + (piles::Y_UB - piles::Y_LB) * yn);
    match piles::put_down(state, &Piles::of(state), x, y, false) {
        Ok(next) => SkillOutcome::Success(next),
        Err(why) => failure(format!("PutOnPlate: {why}")),
    }
}

/// `TurnMachineOn(?robot, ?plate1, ?plate2)`: initiable with an open gripper and the two
/// plates balanced; pressing turns the machine on if it is off and the plates balance.
fn turn_machine_on(state: &State, p1: ObjectId, p2: ObjectId) -> SkillOutcome {
    let p = Piles::of(state);
    if !piles::gripper_open(state, p.robot) {
        return failure("TurnMachineOn is not initiable: the gripper is closed");
    }
    if !truth::balanced(state, &p, p1, p2) {
        return failure("TurnMachineOn is not initiable: the plates are not balanced");
    }
    let l = Layout::of(state);
    if feat(state, l.machine, "is_on") > 0.5 {
        return failure("TurnMachineOn: the machine is already on (pressing changes nothing)");
    }
    if !truth::balanced(state, &p, l.plate1, l.plate3) {
        return failure("TurnMachineOn: the plates are not balanced (pressing changes nothing)");
    }
    let mut next = state.clone();
    set_feat(&mut next, l.machine, "is_on", 1.0);
    set_feat(&mut next, p.robot, "pose_x", BUTTON.0);
    set_feat(&mut next, p.robot, "pose_y", BUTTON.1);
    set_feat(&mut next, p.robot, "pose_z", BUTTON.2);
    SkillOutcome::Success(next)
}

impl World for Balance {
    fn base(&self) -> &Base {
        &self.base
    }

    /// The paper's: proposing starts with S1 in 3 VLM batches a round (docs/design.md §3.1);
    /// the reference's MAPLE episodes per cycle; goal-count for the paper's A*, as the model
    /// has derived predicates that LM-cut does not take.
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &[
            ("learn.first_strategy", "discrimination"),
            ("vlm.batches", "3"),
            ("maple.episodes", "100"),
            ("plan.paper_heuristic", "goal-count"),
        ]
    }

    fn view(&self) -> &View {
        &TABLE_VIEW
    }

    fn models(&self) -> Models {
        Models {
            oracle: include_str!("../../../models/balance/oracle/domain.pddl"),
            initial: include_str!("../../../models/balance/initial/domain.pddl"),
            oracle_predicates: oracle_predicates!(
                "balance",
                ["Clear", "ClearPlate", "DirectlyOn", "DirectlyOnPlate", "GripperOpen", "Holding", "MachineOn"]
            ),
        }
    }

    fn truth(&self) -> &dyn GroundTruth {
        &self.truth
    }

    fn generate(&self, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
        tasks::generate(self, split, n, rng)
    }

    fn run(&self, state: &State, skill: usize, args: &[ObjectId]) -> SkillOutcome {
        let p = Piles::of(state);
        let (name, result) = match skill {
            0 => ("Pick", piles::pick(state, &p, args[1])),
            1 => ("Stack", piles::stack(state, &p, args[1])),
            2 => return put_on_plate(state, args[1]),
            _ => return turn_machine_on(state, args[1], args[2]),
        };
        match result {
            Ok(next) => SkillOutcome::Success(next),
            Err(why) => failure(format!("{name}: {why}")),
        }
    }

    fn scene(&self, state: &State) -> Scene {
        let l = Layout::of(state);
        let mut s = Scene::default();
        s.push(floor());
        s.push(Body::cuboid(Vec3::new(1.35, 0.75, 0.0), Vec3::new(0.1, 0.05, 0.2), [0.9; 3], None));
        s.push(Body::cuboid(Vec3::new(1.35, 0.75, 0.15), Vec3::new(0.01, 0.3, 0.01), [0.5; 3], None));
        for (plate, y) in [(l.plate1, 0.5), (l.plate3, 1.0)] {
            s.push(Body::cuboid(Vec3::new(1.35, y, 0.19), Vec3::new(0.25, 0.15, 0.01), truth::PLATE_GREY, Some(plate)));
        }
        let on = feat(state, l.machine, "is_on") > 0.5;
        let button = Shape::Sphere { radius: BUTTON_RADIUS };
        let at = Vec3::new(BUTTON.0 as f32, BUTTON.1 as f32, BUTTON.2 as f32);
        s.push(Body::new(button, crate::world::Pose::at(at), truth::button_rgb(on), Some(l.machine)));
        piles::draw_blocks_and_gripper(&mut s, state, &Piles::of(state));
        s
    }

    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        truth::judge(self, state, query)
    }
}
