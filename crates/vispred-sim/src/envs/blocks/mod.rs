//! Blocks (`blocks`): cubes in piles on a table; the goal is a new arrangement of piles
//! (docs/environments.md §4). Skills are the reference's abstract `blocks` simulator: Pick (from the table or
//! a pile), Stack, and PutOnTable with its own sampler for the spot. `held` and the colours are
//! hidden; colours are random per task, so they are no identity cue.
//!
//! Tasks with more blocks than the paper's (at most 6) are a documented variant: the blocks
//! may use the whole visible length of the table, and PutOnTable packs the held block beside
//! another instead of drawing a random spot ([`WIDE_Y`]).

mod tasks;
mod truth;

use std::sync::Arc;

use vispred_core::{EnvError, JudgeError, ObjectId, Objects, SkillOutcome, Split, State, Task, VisualQuery};

use super::piles::{self, Piles, X_LB, X_UB, Y_LB, Y_UB};
use super::{Base, Models, World, build_types, failure, oracle_predicates, predicate_table, skill_specs};
use crate::config::{CommonDefaults, CommonSettings, ConfigError, CountRule, EnvConfig, SettingsReader};
use crate::render::{Renderer, TABLE_VIEW, View};
use crate::rng::{Rng, SeedHasher};
use crate::truth::GroundTruth;
use crate::world::{Body, Scene, floor};

/// The most blocks a task of the paper has.
pub const PAPER_MAX_BLOCKS: usize = 6;
/// The y range of block centres for tasks with more blocks than the paper's: the width the camera
/// sees along the blocks' line (the table is drawn that long too). The reference's workspace
/// holds at most eight piles 0.09 apart and, with random spots, about five, which 10–12 blocks
/// (three piles to start with, more while rearranging) overrun.
pub const WIDE_Y: (f64, f64) = (0.25, 1.25);

/// The y range of block centres (initial piles and PutOnTable's spots) for `n` blocks.
pub fn workspace_y(n: usize) -> (f64, f64) {
    if n <= PAPER_MAX_BLOCKS { (Y_LB, Y_UB) } else { WIDE_Y }
}

pub use truth::BlocksTruth;

const SUMMARY: &str = "Cubes stand in piles on a table; the goal is a different arrangement of piles, stated \
    with On and OnTable for every block. Pick takes a clear block when the gripper is open; Stack puts the held \
    block on a clear block; PutOnTable samples its own spot and fails when the spot is within 0.09 (in y) of any \
    block, the held block's old spot included. Block colours are random; `held` is hidden. Tasks with more \
    than the paper's 6 blocks may use the whole table top.";

/// PutOnTable's tries. The reference samples 10 spots per plan step but backtracks into earlier
/// steps' spots when all fail, so a spot is given up only after a much wider search; a skill
/// cannot backtrack into earlier skills, so it searches wider itself.
pub const DEFAULT_PUT_TRIES: usize = 100;

pub struct BlocksWorld {
    base: Base,
    /// How many uniform spots PutOnTable's sampler tries.
    put_tries: usize,
    truth: BlocksTruth,
}

impl BlocksWorld {
    pub fn new(config: &EnvConfig) -> Result<Self, ConfigError> {
        let mut r = SettingsReader::new(config, "blocks");
        let common = CommonSettings::read(
            &mut r,
            &CommonDefaults {
                train_objects: &[3, 4],
                test_objects: &[5, 6],
                weights: None,
                num_train_tasks: 20,
                rule: CountRule { min: 2, max: 16, even: false, what: "blocks" },
            },
        )?;
        let put_tries = r.integer(
            "env.put_on_table_tries",
            DEFAULT_PUT_TRIES,
            1,
            "spots PutOnTable's uniform sampler tries before it fails (tasks of up to 6 blocks)",
        )?;
        let settings = r.finish()?;
        let types = build_types(&[
            ("robot", &[("pose_x", true), ("pose_y", true), ("pose_z", true), ("fingers", true)]),
            ("table", &[]),
            (
                "block",
                &[
                    ("pose_x", true),
                    ("pose_y", true),
                    ("pose_z", true),
                    ("held", false),
                    ("color_r", false),
                    ("color_g", false),
                    ("color_b", false),
                ],
            ),
        ]);
        let goal_preds = predicate_table(&types, &[("On", &["block", "block"]), ("OnTable", &["block"])]);
        let skills = skill_specs(
            &types,
            &[("Pick", &["robot", "block"]), ("Stack", &["robot", "block"]), ("PutOnTable", &["robot"])],
        );
        let base = Base {
            name: "blocks",
            summary: SUMMARY,
            types,
            skills,
            goal_preds,
            common,
            settings,
            renderer: Renderer::new(),
        };
        Ok(BlocksWorld { base, put_tries, truth: BlocksTruth })
    }

    /// Robot 1, table 2, blocks from 3 in index order.
    fn objects(&self, n: usize) -> Arc<Objects> {
        let b = &self.base;
        let mut o = Objects::new();
        o.add("robby", b.ty("robot"), 1).expect("unique");
        o.add("table", b.ty("table"), 2).expect("unique");
        for i in 0..n as u32 {
            o.add(&format!("block{i}"), b.ty("block"), 3 + i).expect("unique");
        }
        Arc::new(o)
    }

    /// PutOnTable: the held block goes to a clear spot its sampler finds, seeded by the state's
    /// physical features (so execution is deterministic and independent of renders).
    fn put_on_table(&self, state: &State) -> SkillOutcome {
        let p = Piles::of(state);
        if piles::gripper_open(state, p.robot) {
            return failure("PutOnTable: the gripper is open (it holds nothing)");
        }
        let mut rng = Rng::new(physical_seed(state, &p));
        let x = X_LB + (X_UB - X_LB) * rng.next_f64();
        let result = if p.blocks.len() > PAPER_MAX_BLOCKS {
            put_packed(state, &p, x)
        } else {
            put_uniform(state, &p, &mut rng, self.put_tries)
        };
        match result {
            Ok(next) => SkillOutcome::Success(next),
            Err(why) => failure(format!("PutOnTable: {why}")),
        }
    }
}

/// The reference's sampler: uniform spots in the workspace, the first clear one wins.
fn put_uniform(state: &State, p: &Piles, rng: &mut Rng, tries: usize) -> Result<State, String> {
    let (y_lb, y_ub) = workspace_y(p.blocks.len());
    let mut last = "";
    for _ in 0..tries {
        let (x, y) = (X_LB + (X_UB - X_LB) * rng.next_f64(), y_lb + (y_ub - y_lb) * rng.next_f64());
        match piles::put_down(state, p, x, y, true) {
            Ok(next) => return Ok(next),
            Err(why) => last = why,
        }
    }
    Err(format!("{last} (tried {tries} spots)"))
}

/// Beyond the paper's counts, where random spots would fragment a crowded table: the clear spot
/// that fits tightest, beside a block (just past the clearance) or at a workspace end.
fn put_packed(state: &State, p: &Piles, x: f64) -> Result<State, String> {
    const PAST_CLEARANCE: f64 = 1e-3;
    let (lo, hi) = workspace_y(p.blocks.len());
    let beside = p.blocks.iter().flat_map(|&b| {
        let y = super::feat(state, b, "pose_y");
        [y - piles::CLEARANCE - PAST_CLEARANCE, y + piles::CLEARANCE + PAST_CLEARANCE]
    });
    let mut spots: Vec<f64> = [lo, hi].into_iter().chain(beside).filter(|y| (lo..=hi).contains(y)).collect();
    spots.sort_by(f64::total_cmp);
    spots
        .iter()
        .filter_map(|&y| piles::put_down(state, p, x, y, true).ok().map(|next| (slack(state, p, y, (lo, hi)), next)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, next)| next)
        .ok_or_else(|| "no spot on the table is clear of the other blocks".to_string())
}

/// How much room a spot at `y` leaves to its nearest block (recorded spots included) or the
/// end of the workspace.
fn slack(state: &State, p: &Piles, y: f64, (lo, hi): (f64, f64)) -> f64 {
    p.blocks
        .iter()
        .map(|&b| (super::feat(state, b, "pose_y") - y).abs() - piles::CLEARANCE)
        .fold((y - lo).min(hi - y), f64::min)
}

/// A seed from every block's pose and held flag and the robot's fingers.
fn physical_seed(state: &State, p: &Piles) -> u64 {
    let mut h = SeedHasher::new(0xB10C);
    for &b in &p.blocks {
        let (x, y, z) = piles::pos(state, b);
        for v in [x, y, z, super::feat(state, b, "held")] {
            h.add_f64(v);
        }
    }
    h.add_f64(super::feat(state, p.robot, "fingers"));
    h.finish()
}

impl World for BlocksWorld {
    fn base(&self) -> &Base {
        &self.base
    }

    /// The reference's MAPLE episodes per cycle; the paper's A* uses goal-count (the model
    /// has derived predicates, which LM-cut does not take) and the reference's 30000 s.
    fn setting_defaults(&self) -> &[(&'static str, &'static str)] {
        &[("maple.episodes", "400"), ("plan.paper_heuristic", "goal-count"), ("plan.paper_timeout", "30000")]
    }

    fn view(&self) -> &View {
        &TABLE_VIEW
    }

    fn models(&self) -> Models {
        Models {
            oracle: include_str!("../../../models/blocks/oracle/domain.pddl"),
            initial: include_str!("../../../models/blocks/initial/domain.pddl"),
            oracle_predicates: oracle_predicates!("blocks", ["GripperOpen", "Holding", "On", "OnTable"]),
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
            _ => return self.put_on_table(state),
        };
        match result {
            Ok(next) => SkillOutcome::Success(next),
            Err(why) => failure(format!("{name}: {why}")),
        }
    }

    fn scene(&self, state: &State) -> Scene {
        let p = Piles::of(state);
        let mut s = Scene::default();
        s.push(floor());
        // Tasks beyond the paper's counts use a longer table (see WIDE_Y).
        let half_y = if p.blocks.len() > PAPER_MAX_BLOCKS { 0.53 } else { 0.45 };
        s.push(Body::cuboid(
            glam::Vec3::new(1.35, 0.75, 0.0),
            glam::Vec3::new(0.25, half_y, piles::TABLE_HEIGHT as f32),
            [0.93, 0.93, 0.93],
            state.objects.get("table"),
        ));
        piles::draw_blocks_and_gripper(&mut s, state, &p);
        s
    }

    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        truth::judge(self, state, query)
    }
}
