//! Coffee (`coffee`): fill every cup from a jug that must first be filled in the coffee
//! machine (docs/environments.md §5). The reference runs PyBullet itself as its option model; here each skill
//! is one event (docs/environments.md §8) with the reference's initiable checks, stalls and quirks: a rotated
//! jug must be twisted before it can be picked, the machine turns on only with the jug in it
//! (and only once), Pour with an empty jug or into a filled cup stalls, and the jug never
//! empties. Liquid levels, the jug's rotation and the machine's state are hidden.

mod scene;
mod skills;
mod tasks;
mod truth;

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use vispred_core::{EnvError, JudgeError, ObjectId, Objects, SkillOutcome, Split, State, Task, VisualQuery};

use super::{Base, Models, World, build_types, oracle_predicates, predicate_table, skill_specs};
use crate::config::{CommonDefaults, CommonSettings, ConfigError, CountRule, EnvConfig, SettingsReader};
use crate::render::{COFFEE_VIEW, Renderer, View};
use crate::rng::Rng;
use crate::truth::GroundTruth;

pub use truth::CoffeeTruth;

pub const TABLE_TOP: f64 = 0.2;
/// The end effector's home pose: position, tilt (π/2: the hand level) and wrist.
pub const HOME: (f64, f64, f64) = (0.75, 1.35, 0.65);
pub const HOME_TILT: f64 = FRAC_PI_2;
pub const HOME_WRIST: f64 = -FRAC_PI_2;
pub const POUR_TILT: f64 = PI / 4.0;
pub const FINGERS_OPEN: f64 = 0.4;
pub const FINGERS_CLOSED: f64 = 0.1;
/// Where the jug stands when it is in the machine.
pub const DISPENSE_XY: (f64, f64) = (0.98, 1.40);
/// The machine's button (facing the robot, −y).
pub const BUTTON: (f64, f64, f64) = (0.98, 1.3625, 0.46);
pub const JUG_HEIGHT: f64 = 0.0825;
/// The jug's centre height on the table (its `z` feature).
pub const JUG_Z: f64 = TABLE_TOP + JUG_HEIGHT / 2.0;
/// The handle's grasp point: this far from the jug's axis, in direction rot − π/2.
pub const HANDLE_OFFSET: f64 = 0.0675;
/// How far the grasp point sits above the jug's centre.
pub const HANDLE_RISE: f64 = 0.02;
/// The handle height the reference's above-cup test subtracts from the hand's z.
pub const JUG_HANDLE_HEIGHT: f64 = 3.0 * JUG_HEIGHT / 4.0;
/// A rotated jug starts at exactly this rot; an upright one within ±0.1 of 0.
pub const ROTATED_ROT: f64 = 2.0 * PI / 3.0;
pub const PICKABLE_ROT: f64 = 0.1;
/// Liquid added per pour step, and the pour point's offset from the cup (x, y) and height.
pub const POUR_STEP: f64 = 0.00825;
pub const POUR_OFFSET: (f64, f64, f64) = (0.0135, -0.108, 0.40625);
/// Tolerances of the reference's predicates, on squared distances.
pub const DISPENSE_TOL: f64 = 1e-2;
pub const GRASP_TOL: f64 = 1e-2;
pub const BUTTON_TOL: f64 = 1e-3;
pub const POUR_POS_TOL: f64 = 1.0;
/// The reference's cup colours, (244, 27, 63), (121, 37, 117) and (35, 100, 54) over 255.
pub const CUP_COLOURS: [[f64; 3]; 3] = [
    [244.0 / 255.0, 27.0 / 255.0, 63.0 / 255.0],
    [121.0 / 255.0, 37.0 / 255.0, 117.0 / 255.0],
    [35.0 / 255.0, 100.0 / 255.0, 54.0 / 255.0],
];

const SUMMARY: &str = "A jug, a coffee machine and cups on a table; the goal is every cup filled. The jug \
    must be filled in the machine: pick it (a jug whose handle points away must be twisted first), place it in \
    the machine, press the button (which works only with the jug inside, and only once), pick it again and pour \
    into each cup. The jug never empties. Pouring with an empty jug, or into a filled cup, stalls and fails. \
    Liquid, the jug's rotation and the machine's state are visible only in the image.";

/// The settings only Coffee has.
#[derive(Clone, Debug, PartialEq)]
pub struct CoffeeSettings {
    /// Probability that the jug starts rotated (handle away from the robot).
    pub rotated_jug_ratio: f64,
}

pub struct Coffee {
    base: Base,
    extra: CoffeeSettings,
    truth: CoffeeTruth,
}

impl Coffee {
    pub fn new(config: &EnvConfig) -> Result<Self, ConfigError> {
        let mut r = SettingsReader::new(config, "coffee");
        let common = CommonSettings::read(
            &mut r,
            &CommonDefaults {
                train_objects: &[1],
                test_objects: &[2, 3],
                weights: None,
                num_train_tasks: 5,
                rule: CountRule { min: 1, max: 6, even: false, what: "cups" },
            },
        )?;
        let rotated_jug_ratio = r.probability(
            "env.rotated_jug_ratio",
            0.5,
            "probability that the jug starts rotated by 2π/3 (the NSP configs' 0.5; the code default is 1)",
        )?;
        let settings = r.finish()?;
        let types = build_types(&[
            ("robot", &[("x", true), ("y", true), ("z", true), ("tilt", true), ("wrist", true), ("fingers", true)]),
            ("table", &[]),
            ("coffee_machine", &[("is_on", false)]),
            (
                "jug",
                &[("x", true), ("y", true), ("z", false), ("rot", false), ("is_held", false), ("is_filled", false)],
            ),
            (
                "cup",
                &[
                    ("x", true),
                    ("y", true),
                    ("z", false),
                    ("capacity_liquid", false),
                    ("target_liquid", false),
                    ("current_liquid", false),
                    ("color_r", false),
                    ("color_g", false),
                    ("color_b", false),
                ],
            ),
        ]);
        let goal_preds = predicate_table(&types, &[("CupFilled", &["cup"])]);
        let skills = skill_specs(
            &types,
            &[
                ("Twist", &["robot", "jug"]),
                ("PickJug", &["robot", "jug"]),
                ("PlaceJugInMachine", &["robot", "jug", "coffee_machine"]),
                ("TurnMachineOn", &["robot", "coffee_machine"]),
                ("Pour", &["robot", "jug", "cup"]),
            ],
        );
        let base = Base {
            name: "coffee",
            summary: SUMMARY,
            types,
            skills,
            goal_preds,
            common,
            settings,
            renderer: Renderer::new(),
        };
        Ok(Coffee { base, extra: CoffeeSettings { rotated_jug_ratio }, truth: CoffeeTruth })
    }

    /// Robot 1, table 2, machine 3, jug 6 (4 and 5 are the reference's unlabelled dispense
    /// plate and button), cups from 7.
    fn objects(&self, n_cups: usize) -> Arc<Objects> {
        let b = &self.base;
        let mut o = Objects::new();
        o.add("robby", b.ty("robot"), 1).expect("unique");
        o.add("table", b.ty("table"), 2).expect("unique");
        o.add("coffee_machine", b.ty("coffee_machine"), 3).expect("unique");
        o.add("jug", b.ty("jug"), 6).expect("unique");
        for i in 0..n_cups as u32 {
            o.add(&format!("cup{i}"), b.ty("cup"), 7 + i).expect("unique");
        }
        Arc::new(o)
    }
}

/// Where the objects of a Coffee state are.
pub(crate) struct Layout {
    pub robot: ObjectId,
    pub table: ObjectId,
    pub machine: ObjectId,
    pub jug: ObjectId,
    pub cups: Vec<ObjectId>,
}

impl Layout {
    pub fn of(state: &State) -> Layout {
        let t = &state.types;
        let of = |name: &str| t.get(name).map(|ty| state.objects.of_type(t, ty)).unwrap_or_default();
        Layout {
            robot: of("robot")[0],
            table: of("table")[0],
            machine: of("coffee_machine")[0],
            jug: of("jug")[0],
            cups: of("cup"),
        }
    }
}

impl World for Coffee {
    fn base(&self) -> &Base {
        &self.base
    }

    /// The paper's planning budget (n_abstract) for Coffee, whose tasks take many more plans
    /// to find one that works; the reference's MAPLE episodes per cycle.
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &[("plan.budget", "100"), ("maple.episodes", "500")]
    }

    fn view(&self) -> &View {
        &COFFEE_VIEW
    }

    fn models(&self) -> Models {
        Models {
            oracle: include_str!("../../../models/coffee/oracle/domain.pddl"),
            initial: include_str!("../../../models/coffee/initial/domain.pddl"),
            oracle_predicates: oracle_predicates!(
                "coffee",
                [
                    "CupFilled",
                    "HandEmpty",
                    "Holding",
                    "JugAboveCup",
                    "JugFilled",
                    "JugInMachine",
                    "JugPickable",
                    "MachineOn",
                    "NotAboveCup",
                    "NotSameCup",
                    "OnTable",
                    "PressingButton",
                    "RobotAboveCup",
                    "Twisting"
                ]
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
        let l = Layout::of(state);
        match skill {
            0 => skills::twist(state, &l),
            1 => skills::pick_jug(state, &l),
            2 => skills::place_jug_in_machine(state, &l),
            3 => skills::turn_machine_on(state, &l),
            _ => skills::pour(state, &l, args[2]),
        }
    }

    fn scene(&self, state: &State) -> crate::world::Scene {
        scene::build(state)
    }

    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        truth::judge(self, state, query)
    }
}
