//! Online predicate invention (paper Alg. 1, docs/design.md §1 with docs/design.md §10's
//! decisions): explore with the current model; propose candidates at the first iteration and
//! whenever the solve rate fell or tied without fewer failed plans; select a predicate set;
//! learn HLAs; explore again; keep the best model; stop when no plan fails at the best solve
//! rate. [`Invention::run`] is the loop; `steps.rs` holds its steps, `schedule.rs` when it
//! proposes and when it stops, `explain.rs` the trace events it reports.

mod checkpoint;
mod explain;
mod schedule;
mod steps;

use std::time::Instant;

use vispred_core::{Environment, Task};

pub use checkpoint::{Checkpoint, Iteration, WirePlans, WireProbe, WireSkill};

use crate::candidate::{CandId, Pool, Template};
use crate::data::Dataset;
use crate::error::LearnError;
use crate::explore::{ExploreConfig, Renders, Run, record_run};
use crate::hla::LearnedHla;
use crate::initial::{given_predicates, initial_domain, initial_hlas};
use crate::operators::{FinalLearner, Intersected};
use crate::problem::goal_in_pool;
use crate::propose::vlm::dialogue::Model;
use crate::propose::vlm::round::{VlmConfig, VlmProposer};
use crate::propose::{GrammarConfig, GrammarProposer, Strategy};
use crate::select::SelectConfig;
use crate::trace::{StopReason, TraceEvent};
use crate::truth::{Perception, ProgramRunner, TruthContext, Truths};
use checkpoint::Replay;
use schedule::{Outcome, Schedule, stop_reason};
use steps::Decisions;

#[derive(Clone, Debug)]
pub struct InventConfig {
    /// Iterations after the first exploration (`n_max_ite`).
    pub max_iterations: usize,
    pub explore: ExploreConfig,
    pub select: SelectConfig,
    /// How many candidates enter selection (ranked by the round's strategy).
    pub pool_cap: usize,
    pub grammar: GrammarConfig,
    pub final_learner: FinalLearner,
    /// The strategy of the first proposal round; rounds alternate S1/S2 after it.
    pub first_strategy: Strategy,
    /// Switch to the expected-nodes score once the best solve rate exceeds this (the paper:
    /// 0, i.e. once any training task has been solved); `None` (the default) never switches:
    /// measured on seeds 1–3, the switch lost 4–58 points of test success in Cover, Cover
    /// Heavy and Balance, because with the grammar's large pool a few short demonstrations
    /// cannot tell informative predicates from noise that makes them easy to plan for.
    pub expected_nodes_after: Option<f64>,
    /// Learn nothing: evaluate the initial model (no-invent) after one exploration.
    pub learn: bool,
    /// Learn the HLAs of a skill the current ones already classify perfectly with
    /// intersection preconditions (no optimistic dropping).
    pub keep_perfect_hlas: bool,
    /// Propose with a vision-language model instead of the grammar (`--proposer vlm`); the
    /// model itself is given with [`Invention::with_vlm`].
    pub vlm: Option<VlmConfig>,
    /// Batches per VLM proposal round (docs/design.md §3.1: 1, Cover Heavy 2, Balance 3).
    pub vlm_batches: usize,
    /// After the VLM's round, the grammar proposes too, as `grammar` configures it (for
    /// `--proposer grammar+vlm`: its derived templates over the VLM's primitives).
    pub vlm_then_grammar: bool,
    /// How many of the best predicate sets each iteration's `scored` trace event lists.
    pub trace_top: usize,
}

impl Default for InventConfig {
    fn default() -> Self {
        InventConfig {
            max_iterations: 10,
            explore: ExploreConfig::default(),
            select: SelectConfig::default(),
            pool_cap: 200,
            grammar: GrammarConfig::default(),
            final_learner: FinalLearner::Optimistic(Default::default()),
            first_strategy: Strategy::Transitions,
            expected_nodes_after: None,
            learn: true,
            keep_perfect_hlas: true,
            vlm: None,
            vlm_batches: 1,
            vlm_then_grammar: false,
            trace_top: 10,
        }
    }
}

/// Told about progress (the binary draws bars) and about what the loop decides.
pub trait Observer {
    fn phase(&mut self, name: &str, total: usize);
    fn tick(&mut self);
    /// An iteration finished; `checkpoint` is what a resumed run needs up to it.
    fn iteration(&mut self, it: &Iteration, checkpoint: &Checkpoint);
    /// The VLM proposer finished a batch of exchanges (its transcript grew), so a run killed
    /// later still has what the model was asked.
    fn proposed(&mut self, _proposer: &VlmProposer) {}
    /// A step of the learning trace (see [`crate::trace`]).
    fn trace(&mut self, _event: &TraceEvent) {}
    /// Whether [`Observer::trace`] is wanted: the evidence behind some events (what each
    /// precondition rules out) costs work an observer that drops them need not pay for.
    fn traces(&self) -> bool {
        true
    }
}

/// An observer that does nothing.
pub struct Quiet;

impl Observer for Quiet {
    fn phase(&mut self, _: &str, _: usize) {}
    fn tick(&mut self) {}
    fn iteration(&mut self, _: &Iteration, _: &Checkpoint) {}
    fn traces(&self) -> bool {
        false
    }
}

/// The learned model: the best predicate set and HLAs.
#[derive(Clone, Debug)]
pub struct Learned {
    pub set: Vec<CandId>,
    pub hlas: Vec<LearnedHla>,
    pub solve_rate: f64,
    pub failed_plans: usize,
    /// While learning, the iteration that learned it; at the end, the iterations run.
    pub iterations: usize,
    pub interactions: usize,
    /// Why the loop ended (`None` while it runs).
    pub stop_reason: Option<StopReason>,
}

impl Learned {
    /// Whether an exploration's outcome beats this model's: a higher solve rate, or the same
    /// with fewer failed plans.
    fn beaten_by(&self, now: Outcome) -> bool {
        now.solve_rate > self.solve_rate || (now.solve_rate == self.solve_rate && now.failed_plans < self.failed_plans)
    }
}

/// What the loop learns in and from: the environment, the training tasks, and who answers
/// the candidates' assertions.
struct World<'a> {
    env: &'a dyn Environment,
    tasks: Vec<Task>,
    perception: Perception,
    programs: Option<&'a ProgramRunner>,
}

impl World<'_> {
    fn truth_context<'b>(&'b self, pool: &'b Pool, data: &'b Dataset) -> TruthContext<'b> {
        TruthContext { pool, data, env: self.env, perception: &self.perception, programs: self.programs }
    }
}

/// Who proposes candidates: the grammar, or a VLM (and the model it asks).
struct Proposers<'a> {
    grammar: GrammarProposer,
    vlm: Option<(VlmProposer, &'a dyn Model)>,
}

/// The current model: the given predicates Ψ0 (the root of every selection), the selected
/// set, its HLAs and the intersection HLAs they were learned from (empty before learning).
struct Current {
    given: Vec<CandId>,
    set: Vec<CandId>,
    hlas: Vec<LearnedHla>,
    intersection: Vec<Intersected>,
}

/// What the run has recorded: the checkpoint (with the learning curve), the skills executed,
/// the score evaluations of the last selection, when it started (for the curve's wall time).
struct RunLog {
    checkpoint: Checkpoint,
    interactions: usize,
    last_evals: usize,
    started: Instant,
}

/// The state of a learning run.
pub struct Invention<'a> {
    world: World<'a>,
    cfg: InventConfig,
    pool: Pool,
    truths: Truths,
    data: Dataset,
    renders: Renders,
    proposers: Proposers<'a>,
    model: Current,
    best: Learned,
    log: RunLog,
}

impl<'a> Invention<'a> {
    pub fn new(
        env: &'a dyn Environment,
        tasks: Vec<Task>,
        cfg: InventConfig,
        perception: Perception,
        programs: Option<&'a ProgramRunner>,
    ) -> Result<Self, LearnError> {
        let initial = initial_domain(env)?;
        let types = env.types();
        let given_table = given_predicates(&initial, &types)?;
        let pool = Pool::new(types, &given_table);
        let hlas = initial_hlas(&initial, &pool)?;
        let given: Vec<CandId> = (0..pool.len() as CandId).collect();
        let goals = tasks.iter().map(|t| goal_in_pool(env, t, &pool)).collect::<Result<Vec<_>, _>>()?;
        let best = Learned {
            set: given.clone(),
            hlas: hlas.clone(),
            solve_rate: 0.0,
            failed_plans: usize::MAX,
            iterations: 0,
            interactions: 0,
            stop_reason: None,
        };
        Ok(Invention {
            world: World { env, tasks, perception, programs },
            proposers: Proposers { grammar: GrammarProposer::new(cfg.grammar.clone()), vlm: None },
            cfg,
            pool,
            truths: Truths::new(),
            data: Dataset::new(goals),
            renders: Renders::default(),
            model: Current { set: given.clone(), given, hlas, intersection: Vec::new() },
            best,
            log: RunLog { checkpoint: Checkpoint::default(), interactions: 0, last_evals: 0, started: Instant::now() },
        })
    }

    pub fn config(&self) -> &InventConfig {
        &self.cfg
    }

    /// Proposes with `model` (the config's `vlm` settings, defaults if unset) instead of the
    /// grammar.
    pub fn with_vlm(mut self, model: &'a dyn Model) -> Self {
        let cfg = self.cfg.vlm.clone().unwrap_or_default();
        self.proposers.vlm = Some((VlmProposer::new(cfg), model));
        self
    }

    /// The VLM proposer's record (transcript, dropped proposals), when it is used.
    pub fn vlm_proposer(&self) -> Option<&VlmProposer> {
        self.proposers.vlm.as_ref().map(|(p, _)| p)
    }

    /// The candidates proposed so far (the given predicates first).
    pub fn pool(&self) -> &Pool {
        &self.pool
    }

    /// The candidates' truth values on the data.
    pub fn truths(&self) -> &Truths {
        &self.truths
    }

    /// What exploration recorded.
    pub fn data(&self) -> &Dataset {
        &self.data
    }

    /// The learning curve: one line per finished iteration.
    pub fn curve(&self) -> &[Iteration] {
        &self.log.checkpoint.curve
    }

    /// What a resumed run needs (the curve included).
    pub fn checkpoint(&self) -> &Checkpoint {
        &self.log.checkpoint
    }

    /// Records a run of task `task`'s skills gathered outside exploration (benchmarks and
    /// tools that collect data by other walks).
    pub fn record_run(&mut self, task: usize, run: &Run) {
        record_run(&mut self.data, task, run);
    }

    /// The current model: the selected set and its HLAs.
    pub fn model(&self) -> (Vec<CandId>, Vec<LearnedHla>) {
        (self.model.set.clone(), self.model.hlas.clone())
    }

    /// Makes `set` and `hlas` the current model (benchmarks repeat a step from one model).
    pub fn set_model(&mut self, set: Vec<CandId>, hlas: Vec<LearnedHla>) {
        (self.model.set, self.model.hlas) = (set, hlas);
        self.model.intersection.clear();
    }

    /// Whether a candidate is a grammar primitive that asks perception (for reports).
    pub fn asks_perception(&self, c: CandId) -> bool {
        matches!(self.pool.get(c).template, Template::Relation(_) | Template::Property(_))
    }

    /// Runs the loop; `resume` replays a checkpoint's finished iterations first.
    pub fn run(&mut self, resume: Option<Checkpoint>, obs: &mut dyn Observer) -> Result<Learned, LearnError> {
        let replay = Replay::of(resume.as_ref());
        obs.trace(&TraceEvent::IterationStart { iteration: 0, strategy: None, proposes: false });
        let first = self.explore(0, replay.at(0), false, obs)?;
        let start = self.outcome(&first);
        self.best = self.learned(start, 0);
        self.push_curve(0, None, &first, obs);
        if !self.cfg.learn {
            self.stop(0, StopReason::LearningOff, obs);
            self.best.stop_reason = Some(StopReason::LearningOff);
            return Ok(self.best.clone());
        }
        let mut schedule = Schedule::new(self.cfg.first_strategy, start);
        let mut last = 0;
        let mut reason = StopReason::IterationLimit;
        for ite in 1..=self.cfg.max_iterations {
            last = ite;
            let (proposes, strategy) = schedule.next(ite);
            obs.trace(&TraceEvent::IterationStart { iteration: ite, strategy: Some(strategy.tag().into()), proposes });
            if proposes {
                self.propose(ite, strategy, obs)?;
            } else {
                self.update_truths(None);
            }
            let before = self.model.set.clone();
            let (kind, score) = self.select_and_learn(ite, strategy, obs);
            let out = self.explore(ite, replay.at(ite), schedule.stagnant(), obs)?;
            let now = self.outcome(&out);
            schedule.explored(now, self.model.set == before);
            if self.best.beaten_by(now) {
                self.best = self.learned(now, ite);
            }
            self.push_curve(ite, Some(Decisions { proposed: proposes, strategy, kind, score }), &out, obs);
            if let Some(why) = stop_reason(now, &self.best, self.vlm_spent()) {
                reason = why;
                break;
            }
        }
        self.stop(last, reason, obs);
        self.best.interactions = self.log.interactions;
        self.best.iterations = self.curve().len() - 1;
        self.best.stop_reason = Some(reason);
        self.log.checkpoint.done = true;
        Ok(self.best.clone())
    }

    /// The current model as the best so far, after an exploration with outcome `now`.
    fn learned(&self, now: Outcome, ite: usize) -> Learned {
        Learned {
            set: self.model.set.clone(),
            hlas: self.model.hlas.clone(),
            solve_rate: now.solve_rate,
            failed_plans: now.failed_plans,
            iterations: ite,
            interactions: self.log.interactions,
            stop_reason: None,
        }
    }

    fn vlm_spent(&self) -> bool {
        self.proposers.vlm.as_ref().is_some_and(|(p, _)| p.spent.is_some())
    }

    fn stop(&self, iteration: usize, reason: StopReason, obs: &mut dyn Observer) {
        tracing::info!(iteration, ?reason, best = self.best.iterations, "learning stopped");
        obs.trace(&TraceEvent::Stopped {
            iteration,
            reason,
            best_iteration: self.best.iterations,
            solve_rate: self.best.solve_rate,
            failed_plans: self.best.failed_plans,
        });
    }

    /// Brings the candidates' truth values up to date on the data (`only` some of them).
    fn update_truths(&mut self, only: Option<&[CandId]>) {
        let ctx = self.world.truth_context(&self.pool, &self.data);
        self.truths.update(&ctx, only);
    }
}
