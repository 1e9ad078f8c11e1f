//! Exploration (docs/design.md §2): for each training task, stream plans from the current model (up to
//! `n_abstract`), execute them in the environment, and record what happened — positive
//! transitions, failed (state, skill) pairs (for a plan that ran but missed its goal, its last
//! skill), the shortest satisficing trajectories and the successful prefixes of failed plans.
//! Counts the solve rate ρ and the failed plans ν.
//!
//! Every state a plan reaches is rendered, once: renders are kept by state fingerprint.

use std::sync::Arc;
use std::time::{Duration, Instant};

use vispred_core::{
    AbstractState, Domain, EnvError, Environment, FxHashMap, GroundSkill, History, Observation, SkillOutcome, State,
    Task, fill_bbox_features,
};
use vispred_plan::{
    Budget, GroundConfig, HeuristicKind, Limits, PlanError, PlanStream, Space, StreamItem, ground_with_limits,
    heuristic,
};

use crate::data::{Dataset, Failure, StateIx, Trajectory, Transition};
use crate::error::LearnError;
use crate::problem::{problem_for, skill_call};

#[derive(Clone, Debug)]
pub struct ExploreConfig {
    /// Plans tried per task (`n_abstract`).
    pub max_plans: usize,
    pub heuristic: HeuristicKind,
    /// Planning time per task, grounding included.
    pub plan_timeout: Duration,
    /// Grounding and search stop with an error past this many bytes of the process.
    pub memory_limit: Option<u64>,
    /// Most nodes the plan stream expands for one task.
    pub max_expansions: Option<u64>,
    pub ground: GroundConfig,
    /// Explore a task the model finds no plan for with the model's preconditions over
    /// invented predicates dropped (see [`explore`]). Off by default: on seeds 1–5 it cost
    /// Cover Heavy more than it gained (docs/results.md).
    pub relaxed_when_stuck: bool,
    /// Most probes of dropped preconditions per exploration (see [`crate::probe`]); 0: none.
    /// Probes run only after an exploration in which no plan failed, at the best solve rate.
    pub probes: usize,
    /// Most tests per exploration of preconditions that block training tasks (see
    /// [`crate::blockers`]); 0: none. They run when the probes do.
    pub blocker_tests: usize,
    /// Most blocker tests per training task over the whole run: past it, the task's
    /// blockers count as tested (a task that stays impossible costs at most this many).
    pub blocker_tests_per_task: usize,
    /// Most walks per exploration from tasks no relaxation of the model plans for (see
    /// [`crate::walk`]); 0: none. They run when the blocker tests do.
    pub walks: usize,
    /// Most walks from one training task over the whole run.
    pub walks_per_task: usize,
    /// Most skills one walk runs.
    pub walk_length: usize,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig {
            max_plans: 8,
            heuristic: HeuristicKind::Max,
            plan_timeout: Duration::from_secs(10),
            memory_limit: Some(vispred_plan::limits::default_memory_limit()),
            max_expansions: Some(50_000),
            ground: GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false },
            relaxed_when_stuck: false,
            probes: 4,
            blocker_tests: 16,
            blocker_tests_per_task: 3,
            walks: 8,
            walks_per_task: 2,
            walk_length: 16,
        }
    }
}

/// What exploring every training task once gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExploreOutcome {
    /// Tasks solved (a plan reached the goal).
    pub solved: usize,
    /// Plans tried that did not reach the goal (ν).
    pub failed_plans: usize,
    /// Skills executed.
    pub interactions: usize,
    /// The plans tried, per task, in order.
    pub plans: Vec<Vec<Vec<GroundSkill>>>,
    /// The tasks whose plans came from the relaxed model (the model itself found none).
    pub relaxed: Vec<usize>,
    /// Probes of dropped preconditions run after the plans, and those that failed (also
    /// counted in `failed_plans`).
    pub probes: usize,
    pub failed_probes: usize,
    /// Tests of blocking preconditions run after the plans, and those whose skill succeeded
    /// (the model was wrong to reject it; also counted in `failed_plans`).
    pub blocker_tests: usize,
    pub blockers_wrong: usize,
    /// Whether untested blocking preconditions were left past the tests' cap.
    pub blockers_left: bool,
    /// Whether plans tried before were passed over for novel ones (see [`explore`]).
    pub novel: bool,
    /// Walks from tasks no relaxation of the model plans for ([`crate::walk`]), and those
    /// that reached the goal (also counted in `failed_plans`: the model was wrong to find
    /// no plan).
    pub walks: usize,
    pub walks_reached: usize,
}

/// Renders states once each.
#[derive(Default)]
pub struct Renders {
    cache: FxHashMap<[u8; 32], Arc<Observation>>,
}

impl Renders {
    /// `state` with its observation and bbox features.
    pub fn observe(&mut self, env: &dyn Environment, state: &State) -> Result<State, EnvError> {
        let key = state.fingerprint();
        let obs = match self.cache.get(&key) {
            Some(o) => o.clone(),
            None => {
                let o = Arc::new(env.render(state)?);
                self.cache.insert(key, o.clone());
                o
            }
        };
        let mut out = state.clone();
        fill_bbox_features(&mut out, &obs);
        out.observation = Some(obs);
        Ok(out)
    }

    pub fn len(&self) -> usize {
        self.cache.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cache.is_empty()
    }
}

/// A task's initial state as the learner sees it: rendered, with an empty history.
pub fn initial_state(env: &dyn Environment, renders: &mut Renders, task: &Task) -> Result<State, EnvError> {
    let mut s = renders.observe(env, &task.init)?;
    s.history = Some(Arc::new(History::default()));
    Ok(s)
}

/// What running one plan did.
pub struct Run {
    /// The states (rendered) before each skill that was attempted, and the last state reached.
    pub states: Vec<State>,
    pub skills: Vec<GroundSkill>,
    /// The index of the skill that failed, if one did.
    pub failed_at: Option<usize>,
    pub reached_goal: bool,
    pub executed: usize,
}

/// Runs `skills` from `init` (open loop) until one fails or the skill cap is reached.
pub fn run_plan(
    env: &dyn Environment,
    renders: &mut Renders,
    init: &State,
    skills: &[GroundSkill],
    goal: &[vispred_core::GroundAtom],
) -> Result<Run, LearnError> {
    let cap = env.max_skill_calls().unwrap_or(usize::MAX);
    let mut run =
        Run { states: vec![init.clone()], skills: Vec::new(), failed_at: None, reached_goal: false, executed: 0 };
    for (i, skill) in skills.iter().enumerate() {
        let cur = run.states.last().expect("a run starts with a state").clone();
        run.skills.push(skill.clone());
        if run.executed >= cap {
            run.failed_at = Some(i);
            break;
        }
        run.executed += 1;
        match env.execute(&cur, skill)? {
            SkillOutcome::Success(next) => run.states.push(successor(env, renders, &cur, skill, &next)?),
            SkillOutcome::Failure { .. } => {
                run.failed_at = Some(i);
                break;
            }
        }
    }
    run.reached_goal = run.failed_at.is_none() && env.goal_holds(run.states.last().expect("a state"), goal);
    Ok(run)
}

/// The state `next` that `skill` reached from `cur`, rendered, with its history: the skills
/// so far and `cur` as the previous state.
pub(crate) fn successor(
    env: &dyn Environment,
    renders: &mut Renders,
    cur: &State,
    skill: &GroundSkill,
    next: &State,
) -> Result<State, EnvError> {
    let mut next = renders.observe(env, next)?;
    let mut hist = cur.history.as_ref().map(|h| h.skills.clone()).unwrap_or_default();
    hist.push(skill.label(cur));
    let mut prev = cur.clone();
    // The previous state's own history is not needed as context two steps back.
    prev.history = None;
    next.history = Some(Arc::new(History { skills: hist, prev: Some(Arc::new(prev)) }));
    Ok(next)
}

/// Records a run in `data` for task `task` (docs/design.md §2 ProcessResults).
pub fn record_run(data: &mut Dataset, task: usize, run: &Run) {
    let ids: Vec<StateIx> = run.states.iter().map(|s| data.add_state(s)).collect();
    let n = run.skills.len();
    // A plan that ran but missed its goal: its last skill is a negative, not a positive.
    let positives = match run.failed_at {
        Some(k) => k,
        None if run.reached_goal => n,
        None => n.saturating_sub(1),
    };
    for i in 0..positives {
        data.add_transition(Transition { before: ids[i], skill: run.skills[i].clone(), after: ids[i + 1] });
    }
    if positives < n {
        data.add_failure(Failure { state: ids[positives], skill: run.skills[positives].clone() });
    }
    let traj = Trajectory { task, states: ids[..=positives].to_vec(), skills: run.skills[..positives].to_vec() };
    if run.reached_goal {
        data.add_demo(traj);
    } else {
        data.add_prefix(traj);
    }
}

/// The model exploration plans with: its domain, the relaxed domain for the tasks it finds
/// no plan for (see [`explore`]), and how a (rendered) initial state looks to it.
pub struct ExploreModel<'a> {
    pub domain: &'a Domain,
    pub relaxed: Option<&'a Domain>,
    /// The model's atoms of an initial state, which is added to the dataset first.
    pub abstract_init: &'a mut dyn FnMut(&mut Dataset, StateIx) -> Result<AbstractState, LearnError>,
    /// Look further down the plan stream for plans not tried before (see [`explore`]).
    pub novel: bool,
}

/// Plans streamed per task, as a multiple of `n_abstract`, when exploration looks for novel
/// plans.
const NOVEL_STREAM: usize = 4;

/// How a task's plans are streamed and which are run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Streaming {
    /// The model's first `n_abstract` plans, all run.
    Model,
    /// The model's first plan, then only plans not tried before, up to `n_abstract` run, from
    /// a stream `NOVEL_STREAM` times longer.
    Novel,
    /// The relaxed model's first `n_abstract` plans, those tried before passed over.
    Relaxed,
}

/// Explores every task once with `model.domain`.
///
/// A task the domain finds no plan for is explored with `model.relaxed` (the same model
/// with fewer preconditions) if given: a learned precondition can make a solvable task look
/// impossible, and a model that plans nothing gathers no data against itself. The model did
/// not solve such a task, so it is never counted solved; each relaxed plan counts as a failed
/// plan (a relaxed plan that reaches the goal shows the model wrong to find none).
///
/// With `model.novel` (the loop asks for it when an iteration changed nothing: the same
/// selection, no better solve rate), each task still runs the model's first plan — it is the
/// test of the model, and what ρ counts — but then plans already tried are passed over, down
/// a longer stream: re-running the same failed plans would record nothing new, and the next
/// selection would see the same data again.
pub fn explore(
    env: &dyn Environment,
    tasks: &[Task],
    model: ExploreModel<'_>,
    data: &mut Dataset,
    renders: &mut Renders,
    cfg: &ExploreConfig,
    mut progress: impl FnMut(usize),
) -> Result<ExploreOutcome, LearnError> {
    let ExploreModel { domain, relaxed, abstract_init, novel } = model;
    let first = if novel { Streaming::Novel } else { Streaming::Model };
    let mut x = Explorer { env, cfg, data, renders, out: ExploreOutcome::default() };
    for (t, task) in tasks.iter().enumerate() {
        let init = initial_state(env, x.renders, task)?;
        let ix = x.data.add_state(&init);
        let atoms = abstract_init(x.data, ix)?;
        let start = Start { task, index: t, init: &init, atoms: &atoms };
        let mut plans = Vec::new();
        let solved = x.try_plans(&start, domain, first, &mut plans)?;
        if let (true, Some(relaxed)) = (plans.is_empty(), relaxed) {
            if x.try_plans(&start, relaxed, Streaming::Relaxed, &mut plans)? {
                x.out.failed_plans += 1;
            }
            if !plans.is_empty() {
                x.out.relaxed.push(t);
            }
        }
        x.out.solved += solved as usize;
        x.out.plans.push(plans);
        progress(t);
    }
    Ok(x.out)
}

/// One exploration under way: where it runs and records, and what it has counted.
struct Explorer<'a> {
    env: &'a dyn Environment,
    cfg: &'a ExploreConfig,
    data: &'a mut Dataset,
    renders: &'a mut Renders,
    out: ExploreOutcome,
}

/// A task as exploration starts it: its index, its rendered initial state and the model's
/// atoms of that state.
struct Start<'a> {
    task: &'a Task,
    index: usize,
    init: &'a State,
    atoms: &'a AbstractState,
}

impl Explorer<'_> {
    /// Streams plans for the task from `domain` and runs them, as `mode` says, until one
    /// reaches the goal or the budget is spent, recording every run; whether one reached the
    /// goal. Plans tried before (in any exploration) are passed over in the relaxed and the
    /// novel modes: they would teach nothing new.
    fn try_plans(
        &mut self,
        start: &Start<'_>,
        domain: &Domain,
        mode: Streaming,
        plans: &mut Vec<Vec<GroundSkill>>,
    ) -> Result<bool, LearnError> {
        let (env, cfg, t) = (self.env, self.cfg, start.index);
        let problem = problem_for(env, start.task, domain, start.init, start.atoms)?;
        let Some(search) = PlanSearch::new(domain, &problem, cfg)? else { return Ok(false) };
        let streamed =
            if mode == Streaming::Novel { cfg.max_plans.saturating_mul(NOVEL_STREAM) } else { cfg.max_plans };
        let mut stream = search.stream(streamed)?;
        let (mut tried, mut seen) = (0, 0);
        while tried < cfg.max_plans && seen < streamed {
            let Some(steps) = next_plan(&mut stream, &search.space)? else { break };
            let skills: Vec<GroundSkill> = steps.iter().map(|(hla, args)| skill_call(domain, *hla, args)).collect();
            seen += 1;
            let old = self.data.tasks()[t].plans_seen.contains(&skills);
            match mode {
                Streaming::Model => tried += 1,
                Streaming::Relaxed => {
                    tried += 1;
                    if old {
                        continue;
                    }
                }
                Streaming::Novel if old && seen > 1 => continue,
                Streaming::Novel => tried += 1,
            }
            let run = run_plan(env, self.renders, start.init, &skills, &start.task.goal)?;
            self.out.interactions += run.executed;
            record_run(self.data, t, &run);
            self.data.task_mut(t).plans_seen.insert(skills.clone());
            plans.push(skills);
            if run.reached_goal {
                return Ok(true);
            }
            self.out.failed_plans += 1;
        }
        Ok(false)
    }
}

/// A grounded planning problem to stream plans from, within the exploration's limits.
pub(crate) struct PlanSearch {
    pub space: Space,
    deadline: Instant,
    max_expansions: Option<u64>,
    memory_limit: Option<u64>,
    heuristic: HeuristicKind,
}

/// A plan as ground HLAs: each step's HLA (an index into the domain's) and arguments.
pub(crate) type HlaSteps = Vec<(usize, Vec<vispred_core::ObjectId>)>;

impl PlanSearch {
    /// Grounds `problem` in `domain`; `None` when the planning time ran out grounding or
    /// the goal is unreachable in the relaxed sense (no plan to stream).
    pub fn new(
        domain: &Domain,
        problem: &vispred_core::Problem,
        cfg: &ExploreConfig,
    ) -> Result<Option<Self>, LearnError> {
        let deadline = Instant::now() + cfg.plan_timeout;
        let budget = Budget { deadline: Some(deadline), memory: cfg.memory_limit };
        let space = match ground_with_limits(domain, problem, &cfg.ground, &budget) {
            Ok(task) => Space::new(task),
            // No plan within the planning time: the task is not explored this time.
            Err(PlanError::Timeout { .. }) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        if space.task.goal_unreachable {
            return Ok(None);
        }
        let (max_expansions, memory_limit, heuristic) = (cfg.max_expansions, cfg.memory_limit, cfg.heuristic);
        Ok(Some(PlanSearch { space, deadline, max_expansions, memory_limit, heuristic }))
    }

    /// A stream of up to `max_plans` plans, best first.
    pub fn stream(&self, max_plans: usize) -> Result<PlanStream<'_>, LearnError> {
        let h = heuristic::make(self.heuristic, &self.space)?;
        let limits = Limits { deadline: Some(self.deadline), max_expansions: self.max_expansions };
        let mut stream = PlanStream::new(&self.space, h, max_plans, limits);
        if let Some(bytes) = self.memory_limit {
            stream = stream.with_memory_limit(bytes);
        }
        Ok(stream)
    }
}

/// The stream's next plan, `None` when it has no more within its limits.
pub(crate) fn next_plan(stream: &mut PlanStream<'_>, space: &Space) -> Result<Option<HlaSteps>, LearnError> {
    match stream.next_plan() {
        StreamItem::Plan(plan) => Ok(Some(
            plan.actions
                .iter()
                .map(|&a| {
                    let action = &space.task.actions[a as usize];
                    (action.hla, action.args.to_vec())
                })
                .collect(),
        )),
        StreamItem::OutOfMemory { limit, used } => {
            Err(PlanError::OutOfMemory { phase: vispred_plan::Phase::Search, limit, used }.into())
        }
        _ => Ok(None),
    }
}

/// Re-executes recorded plans (for resuming a run): the same data as exploring gave.
/// `relaxed` are the tasks whose plans came from the relaxed model.
pub fn replay(
    env: &dyn Environment,
    tasks: &[Task],
    plans: &[Vec<Vec<GroundSkill>>],
    relaxed: &[usize],
    data: &mut Dataset,
    renders: &mut Renders,
) -> Result<ExploreOutcome, LearnError> {
    let mut out = ExploreOutcome { relaxed: relaxed.to_vec(), ..ExploreOutcome::default() };
    for (t, (task, task_plans)) in tasks.iter().zip(plans).enumerate() {
        let init = initial_state(env, renders, task)?;
        data.add_state(&init);
        let mut solved = false;
        for skills in task_plans {
            let run = run_plan(env, renders, &init, skills, &task.goal)?;
            out.interactions += run.executed;
            record_run(data, t, &run);
            data.task_mut(t).plans_seen.insert(skills.clone());
            if run.reached_goal {
                solved = true;
            } else {
                out.failed_plans += 1;
            }
        }
        if solved && relaxed.contains(&t) {
            out.failed_plans += 1;
        } else {
            out.solved += solved as usize;
        }
        out.plans.push(task_plans.clone());
    }
    Ok(out)
}

#[cfg(test)]
#[path = "explore_tests.rs"]
mod tests;
