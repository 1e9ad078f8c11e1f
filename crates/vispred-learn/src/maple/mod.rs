//! The MAPLE baseline (docs/design.md §8): goal-conditioned Q-learning over the environment's skills,
//! with no predicates and no planning. A Q-network ([`mlp::Mlp`]) over (visible object
//! features, goal one-hot, ground-skill one-hot) ([`encode::Encoder`]) is refit from scratch
//! every cycle on a FIFO replay buffer, with targets `r + γ · max` over a few sampled next
//! skills under the previous cycle's network ([`fitted_q`]); exploration is ε-greedy over all
//! ground skills (MAPLE's operators have no preconditions), in episodes that grow
//! geometrically with the cycle. At test time the greedy policy runs on tasks of the training
//! distribution only: the goal one-hot cannot express a goal over more objects.
//!
//! Deviations from the reference, on purpose:
//! * ε falls linearly over the episodes of all cycles (the reference's step assumes 10
//!   episodes per cycle, so it reaches its floor early);
//! * a refit takes at most 10 000 Adam steps by default (`maple.fit_iters`), not 640 000: the
//!   reference fits on a GPU, and on one CPU core the refits would take hours per run. The
//!   early stop after 5 000 steps without a lower minibatch loss is the reference's.

pub mod encode;
pub mod fitted_q;
pub mod mlp;

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use vispred_core::rng::Rng;
use vispred_core::{Environment, SkillOutcome, State, Task};

use crate::error::LearnError;
use crate::eval::TaskRecord;
use encode::Encoder;
use fitted_q::{QNet, Transition};
use mlp::{FitConfig, Mlp};

/// MAPLE's settings; the defaults are the reference's (docs/design.md §8) except where noted.
#[derive(Clone, Debug, PartialEq)]
pub struct MapleConfig {
    /// Online learning cycles (20).
    pub cycles: usize,
    /// Episodes per cycle (the reference's requests per cycle: Cover and Cover Heavy 40,
    /// Blocks 400, Coffee 500, Balance 100).
    pub episodes_per_cycle: usize,
    /// An episode of cycle c lasts at most `min(base^(c+1), max_episode_steps)` skills.
    pub explore_length_base: usize,
    pub max_episode_steps: usize,
    pub discount: f64,
    /// Next skills sampled for the target's max (5).
    pub lookahead: usize,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    /// Replay buffer capacity, in transitions (10⁶, FIFO).
    pub buffer: usize,
    pub hidden: Vec<usize>,
    /// Each cycle's fit (the reference's Adam, learning rate 10⁻³, batch 512, stop after 5 000
    /// steps without improvement; at most 10 000 steps here); the seed is mixed with the
    /// cycle's number.
    pub fit: FitConfig,
    /// Most skills the greedy policy runs on a test task (1000).
    pub horizon: usize,
    /// Stop training once this many skills have been executed (the last episode is cut
    /// short; its cycle still refits): MAPLE on another approach's interaction budget.
    pub max_interactions: Option<usize>,
    pub seed: u64,
}

impl Default for MapleConfig {
    fn default() -> Self {
        MapleConfig {
            cycles: 20,
            episodes_per_cycle: 40,
            explore_length_base: 2,
            max_episode_steps: 1000,
            discount: 0.8,
            lookahead: 5,
            epsilon_start: 0.5,
            epsilon_end: 0.05,
            buffer: 1_000_000,
            hidden: vec![32, 32],
            fit: FitConfig { learning_rate: 1e-3, batch: 512, max_iters: 10_000, n_iter_no_change: 5_000, seed: 0 },
            horizon: 1000,
            max_interactions: None,
            seed: 0,
        }
    }
}

/// What a cycle did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    pub cycle: usize,
    pub episodes: usize,
    /// Episodes that reached their goal.
    pub reached: usize,
    pub interactions: usize,
    pub buffer: usize,
    /// The fit's last minibatch loss (standardised units) and its Adam steps.
    pub loss: f64,
    pub fit_steps: usize,
    pub wall_s: f64,
}

/// A trained MAPLE agent: what `model/maple.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapleModel {
    pub encoder: Encoder,
    pub net: Option<Mlp>,
}

/// Told about each finished cycle.
pub trait MapleObserver {
    fn cycle(&mut self, _: &Cycle) {}
}

impl MapleObserver for () {}

/// The result of training.
pub struct Trained {
    pub model: MapleModel,
    pub cycles: Vec<Cycle>,
    pub interactions: usize,
}

/// Trains MAPLE on `train` (the training tasks).
pub fn train(
    env: &dyn Environment,
    train: &[Task],
    cfg: &MapleConfig,
    obs: &mut dyn MapleObserver,
) -> Result<Trained, LearnError> {
    if train.is_empty() {
        return Err(LearnError::NoTrainingTasks);
    }
    let encoder = Encoder::new(&env.types(), env.skills(), env.goal_predicates(), train);
    if encoder.options().is_empty() {
        return Err(LearnError::NoGroundings);
    }
    let mut rng = Rng::new(cfg.seed ^ 0x6d61_706c_655f_7131);
    let mut net: Option<Mlp> = None;
    let mut buffer: VecDeque<Transition> = VecDeque::new();
    let mut cycles = Vec::new();
    let mut interactions = 0;
    let total_episodes = (cfg.cycles * cfg.episodes_per_cycle).max(1);
    let options_of: Vec<Arc<Vec<usize>>> = train.iter().map(|t| Arc::new(encoder.options_in(&t.init))).collect();
    for c in 0..cfg.cycles {
        let t0 = Instant::now();
        let max_steps = cfg.explore_length_base.saturating_pow(c as u32 + 1).min(cfg.max_episode_steps).max(1);
        let (mut reached, mut used, mut episodes) = (0, 0, 0);
        for e in 0..cfg.episodes_per_cycle {
            let left = cfg.max_interactions.map_or(usize::MAX, |cap| cap.saturating_sub(interactions + used));
            if left == 0 {
                break;
            }
            let max_steps = max_steps.min(left);
            episodes += 1;
            let done = (c * cfg.episodes_per_cycle + e) as f64 / (total_episodes - 1).max(1) as f64;
            let epsilon = cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * done;
            let k = rng.below(train.len());
            let q = net.as_ref().map(|n| QNet { net: n, option_offset: encoder.num_goals() });
            let episode = Episode { env, encoder: &encoder, task: &train[k], options: &options_of[k] };
            let (steps, goal) = episode.explore(q.as_ref(), epsilon, max_steps, &mut rng, &mut |t| {
                buffer.push_back(t);
                if buffer.len() > cfg.buffer {
                    buffer.pop_front();
                }
            })?;
            used += steps;
            reached += usize::from(goal);
        }
        interactions += used;
        let fit = FitConfig { seed: cfg.fit.seed ^ (cfg.seed.wrapping_mul(1_000_003)) ^ c as u64, ..cfg.fit.clone() };
        let previous = net.as_ref().map(|n| QNet { net: n, option_offset: encoder.num_goals() });
        let mut fresh = Mlp::new(encoder.n_dense(), encoder.n_hot(), &cfg.hidden, fit.seed);
        let (loss, fit_steps) = fitted_q::refit(
            &mut fresh,
            encoder.num_goals(),
            previous.as_ref(),
            &buffer,
            fitted_q::Lookahead { discount: cfg.discount, lookahead: cfg.lookahead },
            &fit,
            &mut rng,
        );
        net = Some(fresh);
        let cycle = Cycle {
            cycle: c,
            episodes,
            reached,
            interactions: used,
            buffer: buffer.len(),
            loss,
            fit_steps,
            wall_s: t0.elapsed().as_secs_f64(),
        };
        obs.cycle(&cycle);
        cycles.push(cycle);
        if cfg.max_interactions.is_some_and(|cap| interactions >= cap) {
            break;
        }
    }
    Ok(Trained { model: MapleModel { encoder, net }, cycles, interactions })
}

/// One episode of a task.
struct Episode<'a> {
    env: &'a dyn Environment,
    encoder: &'a Encoder,
    task: &'a Task,
    options: &'a Arc<Vec<usize>>,
}

impl Episode<'_> {
    /// Explores ε-greedily for at most `max_steps` skills, handing each transition to `keep`;
    /// returns the skills run and whether the goal was reached.
    fn explore(
        &self,
        q: Option<&QNet<'_>>,
        epsilon: f64,
        max_steps: usize,
        rng: &mut Rng,
        keep: &mut dyn FnMut(Transition),
    ) -> Result<(usize, bool), LearnError> {
        let preds = self.env.goal_predicates();
        let goal = self.encoder.goal(&self.task.goal, preds, &self.task.init);
        let mut state = self.task.init.clone();
        let mut dense: Arc<Vec<f64>> = Arc::new(self.encoder.dense(&state));
        for step in 0..max_steps {
            let option = match q {
                Some(q) if !rng.bernoulli(epsilon) => q.best(&dense, goal, self.options),
                _ => self.options[rng.below(self.options.len())],
            };
            let next = self.run(&state, option)?;
            let reward = if self.env.goal_holds(&next, &self.task.goal) { 1.0 } else { 0.0 };
            let next_dense = Arc::new(self.encoder.dense(&next));
            let terminal = reward > 0.0 || step + 1 == max_steps;
            keep(Transition {
                dense: dense.clone(),
                goal,
                option,
                next_dense: next_dense.clone(),
                next_options: self.options.clone(),
                reward,
                terminal,
            });
            if reward > 0.0 {
                return Ok((step + 1, true));
            }
            (state, dense) = (next, next_dense);
        }
        Ok((max_steps, false))
    }

    /// The state after option `o` (unchanged when the skill fails).
    fn run(&self, state: &State, o: usize) -> Result<State, LearnError> {
        let skill = self.encoder.ground(state, o);
        match self.env.execute(state, &skill)? {
            SkillOutcome::Success(next) => Ok(next),
            SkillOutcome::Failure { .. } => Ok(state.clone()),
        }
    }
}

/// Runs the greedy policy of `model` on each task, for at most `horizon` skills (or the
/// environment's cap of skill calls, if lower).
pub fn evaluate(env: &dyn Environment, model: &MapleModel, tasks: &[Task], horizon: usize) -> Vec<TaskRecord> {
    let horizon = env.max_skill_calls().map_or(horizon, |cap| cap.min(horizon));
    let preds = env.goal_predicates();
    tasks
        .iter()
        .enumerate()
        .map(|(index, task)| {
            let t0 = Instant::now();
            let options = Arc::new(model.encoder.options_in(&task.init));
            let goal = model.encoder.goal(&task.goal, preds, &task.init);
            let episode = Episode { env, encoder: &model.encoder, task, options: &options };
            let mut state = task.init.clone();
            let mut solved = env.goal_holds(&state, &task.goal);
            let mut executed = 0;
            let mut error = None;
            while !solved && executed < horizon && !options.is_empty() {
                let dense = model.encoder.dense(&state);
                let option = match &model.net {
                    Some(net) => QNet { net, option_offset: model.encoder.num_goals() }.best(&dense, goal, &options),
                    None => options[0],
                };
                match episode.run(&state, option) {
                    Ok(next) => state = next,
                    Err(e) => {
                        error = Some(vispred_core::error::chain(&e));
                        break;
                    }
                }
                executed += 1;
                solved = env.goal_holds(&state, &task.goal);
            }
            TaskRecord {
                index,
                solved,
                plans_tried: 1,
                failed_plans: usize::from(!solved),
                nodes: 0,
                nodes_generated: 0,
                skills_executed: executed,
                replans: 0,
                mismatches: 0,
                questions: 0,
                reasks: 0,
                time_s: t0.elapsed().as_secs_f64(),
                proved_unreachable: false,
                solvable: true,
                error,
                plan_failures: Vec::new(),
            }
        })
        .collect()
}
