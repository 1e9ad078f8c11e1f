//! Cover (`cover`) and Cover Heavy (`cover-heavy`): blocks and targets on one line across a
//! table; the goal is to cover targets with blocks (docs/environments.md §2, §3).
//!
//! Positions are normalized (u ∈ [0, 1] ↦ world y = 0.4 + 0.7 u). The logic is the reference's
//! abstract simulator, quirks included: `width` is in normalized units while the drawn block is
//! that many metres wide, `Place` puts down whichever block is held, and in Cover Heavy a heavy
//! block cannot be picked while heaviness shows only as colour (red heavy, green light).

mod scene;
mod skills;
mod tasks;
mod truth;

use std::sync::Arc;

use vispred_core::{EnvError, JudgeError, ObjectId, Objects, SkillOutcome, Split, State, Task, VisualQuery};

use super::{Base, Models, World, build_types, oracle_predicates, predicate_table, skill_specs};
use crate::config::{CommonDefaults, CommonSettings, ConfigError, CountRule, EnvConfig, SettingsReader};
use crate::render::{Renderer, TABLE_VIEW, View};
use crate::rng::Rng;
use crate::truth::GroundTruth;

pub use truth::CoverTruth;

/// World y of normalized position 0 and 1.
pub const Y_LB: f64 = 0.4;
pub const Y_UB: f64 = 1.1;
/// The line blocks and targets lie on, and the hand's resting height.
pub const WORKSPACE_X: f64 = 1.35;
pub const WORKSPACE_Z: f64 = 0.65;
/// Block widths by index (normalized units), cycled for more blocks than listed.
pub const BLOCK_WIDTHS: [f64; 4] = [0.06, 0.06, 0.06, 0.04];
pub const TARGET_WIDTH: f64 = 0.02;
/// Block depth (x) and height (z) in metres; a block's centre rests at z = 0.2225.
pub const BLOCK_SIZE: f64 = 0.045;
pub const TABLE_TOP: f64 = 0.2;

/// Normalized position to world y.
pub fn world_y(u: f64) -> f64 {
    Y_LB + (Y_UB - Y_LB) * u
}

const SUMMARY_COVER: &str = "Blocks and targets lie on one line across a table; the goal is to cover targets \
    with blocks (Covers). Block i and target i share a colour. Pick(block) grasps a block; Place(block, target) \
    puts down whichever block is held (its block argument is ignored) and fails on a covered target or next to \
    another block. Test goals only name the first two pairs; the third pair is a distractor.";
const SUMMARY_HEAVY: &str = "Cover with heavy blocks: each block is heavy with probability 0.5, and a heavy block \
    cannot be picked. Heaviness is hidden and shows only as colour (red heavy, green light; targets are blue). \
    A goal naming a heavy block is impossible and counts as solved only when the model proves it unreachable.";

/// Which of the two variants.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    Cover,
    Heavy,
}

/// The settings only Cover has.
#[derive(Clone, Debug, PartialEq)]
pub struct CoverSettings {
    /// Probability that a task starts with a random block held (0 in the paper's NSP runs).
    pub initial_holding_prob: f64,
    /// Probability that a block is heavy (Cover Heavy only).
    pub heavy_prob: f64,
}

pub struct Cover {
    base: Base,
    variant: Variant,
    extra: CoverSettings,
    truth: CoverTruth,
}

impl Cover {
    pub fn new(variant: Variant, config: &EnvConfig) -> Result<Self, ConfigError> {
        let name = match variant {
            Variant::Cover => "cover",
            Variant::Heavy => "cover-heavy",
        };
        let mut r = SettingsReader::new(config, name);
        let common = CommonSettings::read(
            &mut r,
            &CommonDefaults {
                train_objects: &[2],
                test_objects: &[3],
                weights: None,
                num_train_tasks: if variant == Variant::Cover { 5 } else { 10 },
                rule: CountRule { min: 1, max: 6, even: false, what: "blocks (and as many targets)" },
            },
        )?;
        let initial_holding_prob = r.probability(
            "env.initial_holding_prob",
            0.0,
            "probability that a task starts with a random block held (0 in the paper's runs; 0.5 in its baselines)",
        )?;
        let heavy_prob = match variant {
            Variant::Heavy => r.probability("env.heavy_prob", 0.5, "probability that a block is heavy")?,
            Variant::Cover => 0.0,
        };
        let settings = r.finish()?;
        let mut block_feats: Vec<(&str, bool)> =
            vec![("is_block", false), ("is_target", false), ("width", false), ("pose_y_norm", true), ("grasp", false)];
        if variant == Variant::Heavy {
            block_feats.push(("is_heavy", false));
        }
        let types = build_types(&[
            ("robot", &[("pose_y_norm", true), ("pose_x", true), ("pose_z", true), ("fingers", true)]),
            ("table", &[]),
            ("block", &block_feats),
            ("target", &[("is_block", false), ("is_target", false), ("width", false), ("pose_y_norm", true)]),
        ]);
        let goal_preds = predicate_table(&types, &[("Covers", &["block", "target"])]);
        let skills = skill_specs(&types, &[("Pick", &["block"]), ("Place", &["block", "target"])]);
        let base = Base {
            name,
            summary: if variant == Variant::Cover { SUMMARY_COVER } else { SUMMARY_HEAVY },
            types,
            skills,
            goal_preds,
            common,
            settings,
            renderer: Renderer::new(),
        };
        Ok(Cover {
            base,
            variant,
            extra: CoverSettings { initial_holding_prob, heavy_prob },
            truth: CoverTruth { variant },
        })
    }

    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The objects of a task with `n` blocks and `n` targets. Ids follow the reference's body
    /// order: robot 1, table 2, then blocks and targets laid out for the largest count in use.
    fn objects(&self, n: usize) -> Arc<Objects> {
        let b = &self.base;
        let most = b.common.max_objects() as u32;
        let mut o = Objects::new();
        // Names are distinct by construction.
        o.add("robby", b.ty("robot"), 1).expect("unique");
        o.add("table", b.ty("table"), 2).expect("unique");
        for i in 0..n as u32 {
            o.add(&format!("block{i}"), b.ty("block"), 3 + i).expect("unique");
        }
        for i in 0..n as u32 {
            o.add(&format!("target{i}"), b.ty("target"), 3 + most + i).expect("unique");
        }
        Arc::new(o)
    }
}

/// Where the objects of a Cover state are.
pub(crate) struct Layout {
    pub robot: ObjectId,
    pub table: ObjectId,
    pub blocks: Vec<ObjectId>,
    pub targets: Vec<ObjectId>,
}

impl Layout {
    pub fn of(state: &State) -> Layout {
        let types = &state.types;
        let of = |name: &str| types.get(name).map(|t| state.objects.of_type(types, t)).unwrap_or_default();
        Layout { robot: of("robot")[0], table: of("table")[0], blocks: of("block"), targets: of("target") }
    }
}

impl World for Cover {
    fn base(&self) -> &Base {
        &self.base
    }

    /// Cover Heavy: the paper's 5 iterations, proposing from S1 in 2 VLM batches a round
    /// (docs/design.md §3.1). Cover keeps the settings' defaults.
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        match self.variant {
            Variant::Cover => &[],
            Variant::Heavy => {
                &[("learn.iterations", "5"), ("learn.first_strategy", "discrimination"), ("vlm.batches", "2")]
            }
        }
    }

    fn view(&self) -> &View {
        &TABLE_VIEW
    }

    fn models(&self) -> Models {
        match self.variant {
            Variant::Cover => Models {
                oracle: include_str!("../../../models/cover/oracle/domain.pddl"),
                initial: include_str!("../../../models/cover/initial/domain.pddl"),
                oracle_predicates: oracle_predicates!(
                    "cover",
                    ["Covers", "HandEmpty", "Holding", "IsBlock", "IsTarget"]
                ),
            },
            Variant::Heavy => Models {
                oracle: include_str!("../../../models/cover-heavy/oracle/domain.pddl"),
                initial: include_str!("../../../models/cover-heavy/initial/domain.pddl"),
                oracle_predicates: oracle_predicates!(
                    "cover-heavy",
                    ["Covers", "HandEmpty", "Holding", "IsBlock", "IsLight", "IsTarget"]
                ),
            },
        }
    }

    fn truth(&self) -> &dyn GroundTruth {
        &self.truth
    }

    fn generate(&self, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
        tasks::generate(self, split, n, rng)
    }

    fn run(&self, state: &State, skill: usize, args: &[ObjectId]) -> SkillOutcome {
        match skill {
            0 => skills::pick(self, state, args[0]),
            _ => skills::place(state, args[1]),
        }
    }

    fn scene(&self, state: &State) -> crate::world::Scene {
        scene::build(self, state)
    }

    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        truth::judge(self, state, query)
    }
}
