//! The execution loop: abstract a task's initial state with a model, stream plans from the
//! planner, run each plan's skills in the environment (open loop) until one fails, and count
//! the task solved only when the goal holds in the true final state.

use std::time::{Duration, Instant};

use vispred_core::{
    AbstractState, Domain, EnvError, Environment, Episode, GroundAtom, GroundSkill, SkillOutcome, State, Task,
};
use vispred_plan::search::search_within;
use vispred_plan::{
    Budget, GroundConfig, HeuristicKind, Limits, Outcome, Plan, PlanError, PlanStream, SearchKind, Space, StreamItem,
    ground_with_limits, heuristic,
};

use crate::error::LearnError;

/// How a model sees a state: the true atoms of its predicates (derived ones included).
pub trait Abstractor {
    fn abstract_state(&self, state: &State) -> Result<AbstractState, LearnError>;

    /// A look at `wanted` (primitive atoms; every atom, derived ones completed, when `None`):
    /// the closed-loop monitor's look after a step, and its full look before replanning.
    /// Atoms outside `wanted` may come along and mean nothing. By default the whole
    /// abstraction, sure of everything; a perceiver that asks questions asks only those
    /// `wanted` needs, and re-asks unsure answers.
    fn look(&self, state: &State, wanted: Option<&[GroundAtom]>) -> Result<View, LearnError> {
        let mut atoms = self.abstract_state(state)?;
        if let Some(wanted) = wanted {
            let wanted: std::collections::HashSet<&GroundAtom> = wanted.iter().collect();
            atoms = AbstractState::from_atoms(atoms.iter().filter(|a| wanted.contains(a)).cloned().collect());
        }
        Ok(View { atoms, ..View::default() })
    }

    /// `atoms` asked again from another view (`view` > 0), primitive atoms only; by default
    /// a look at them.
    fn reask(&self, state: &State, atoms: &[GroundAtom], view: u32) -> Result<View, LearnError> {
        let _ = view;
        self.look(state, Some(atoms))
    }

    /// Perception questions answered so far (from a cache or a backend), over the
    /// abstractor's life: a task's count is the difference across it. 0 for classifiers that
    /// ask none.
    fn questions_asked(&self) -> u64 {
        0
    }
}

/// What an [`Abstractor::look`] saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct View {
    pub atoms: AbstractState,
    /// Atoms perception could not decide with the confidence asked for, after re-asks.
    pub unsure: Vec<GroundAtom>,
    /// Questions asked again from another view.
    pub reasks: u64,
    /// The confidence of each atom answered with less than certainty (the others are sure).
    pub confidences: std::collections::BTreeMap<GroundAtom, f64>,
}

#[derive(Clone, Debug)]
pub struct ExecConfig {
    /// The planning budget `n_abstract`: distinct plans tried per task.
    pub max_plans: usize,
    /// Guides the plan stream (A* over plan prefixes): `max` keeps plans in exact cost order.
    pub heuristic: HeuristicKind,
    /// Try a satisficing search's plan first (fast on large tasks), then the stream's plans
    /// (skipping that one). `None`: the stream only, cheapest plans first — what exploration
    /// wants.
    pub first_plan: Option<(SearchKind, HeuristicKind)>,
    /// Wall-clock limit on planning for one task, grounding included.
    pub plan_timeout: Duration,
    /// Grounding and search stop with an error once the process holds more than this many
    /// bytes (a hostile or mistaken model can ground to billions of actions).
    pub memory_limit: Option<u64>,
    /// Most nodes expanded planning one task (bounds memory as well as time).
    pub max_expansions: Option<u64>,
    /// Render the initial state (perception programs that look at images need it).
    pub observe: bool,
    /// Also render every state a plan's execution reaches (for data collection; evaluation
    /// runs plans open loop and checks the goal on the true state, so it needs none).
    pub observe_steps: bool,
    /// How HLAs are instantiated; by default never with one object for two parameters.
    pub ground: GroundConfig,
    /// Break ties of the plan stream at random from this seed (the paper's planner) instead
    /// of by lower h.
    pub random_ties: Option<u64>,
    /// How a task's plans are run: reset to the initial state per plan (the paper's
    /// protocol), or one episode monitored and replanned ([`crate::closed_loop`]).
    pub mode: ExecMode,
    /// When a closed-loop look asks an unsure answer again (perception programs only).
    pub reask: crate::abstraction::Reask,
}

/// How plans are executed (docs/design.md §7).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ExecMode {
    /// Every plan from the task's initial state, open loop.
    #[default]
    Reset,
    /// One episode per task without resets: observe after every skill, replan on a mismatch
    /// or a failed skill.
    ClosedLoop,
}

impl ExecMode {
    /// The name `exec.mode` and `results.json` use.
    pub fn name(self) -> &'static str {
        match self {
            ExecMode::Reset => "reset",
            ExecMode::ClosedLoop => "closed-loop",
        }
    }
}

impl Default for ExecConfig {
    fn default() -> Self {
        ExecConfig {
            max_plans: 8,
            heuristic: HeuristicKind::Max,
            first_plan: None,
            plan_timeout: Duration::from_secs(300),
            memory_limit: Some(vispred_plan::limits::default_memory_limit()),
            max_expansions: Some(1_000_000),
            observe: true,
            observe_steps: false,
            ground: GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false },
            random_ties: None,
            mode: ExecMode::Reset,
            reask: crate::abstraction::Reask::default(),
        }
    }
}

/// One plan tried on a task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlanAttempt {
    /// The ground skills, as `Pick(robot1:robot, block3:block)`.
    pub skills: Vec<String>,
    /// Index of the skill that failed, if one did.
    pub failed_at: Option<usize>,
    pub failure: Option<String>,
    /// All skills ran and the goal held at the end.
    pub reached_goal: bool,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct TaskOutcome {
    pub solved: bool,
    /// Plans tried (the last one is the successful one when solved).
    pub plans_tried: usize,
    /// The model proved the goal unreachable (in the delete relaxation) before any plan.
    pub proved_unreachable: bool,
    pub nodes_expanded: u64,
    pub nodes_generated: u64,
    pub skills_executed: usize,
    pub time_s: f64,
    pub attempts: Vec<PlanAttempt>,
    /// Why the task could not even be planned (bad model, perception failure).
    pub error: Option<String>,
    /// Closed loop: plans made after the first one (from a perceived state).
    pub replans: usize,
    /// Closed loop: steps after which the perceived state differed from the plan's.
    pub mismatches: usize,
    /// Perception questions answered for this task (cache hits included).
    pub questions: u64,
    /// Closed loop: questions asked again from another view because the first answer was
    /// not confident enough.
    pub reasks: u64,
}

impl TaskOutcome {
    /// Plans tried that did not reach the goal (the paper's ν for this task).
    pub fn failed_plans(&self) -> usize {
        self.attempts.iter().filter(|a| !a.reached_goal).count()
    }
}

pub use crate::problem::{goal_in_model, skill_of};

/// Checks that the model's HLAs run skills the environment has, with the right arity.
pub fn check_skills(env: &dyn Environment, domain: &Domain) -> Result<(), LearnError> {
    for h in &domain.hlas {
        match env.skills().iter().find(|s| s.name == h.skill.name) {
            None => {
                return Err(LearnError::Model(format!(
                    "HLA `{}` runs skill `{}`, which environment `{}` does not have",
                    h.name,
                    h.skill.name,
                    env.name()
                )));
            }
            Some(s) if s.params.len() != h.skill.args.len() => {
                return Err(LearnError::Model(format!(
                    "HLA `{}` passes {} argument(s) to skill `{}`, which takes {}",
                    h.name,
                    h.skill.args.len(),
                    s.name,
                    s.params.len()
                )));
            }
            Some(_) => {}
        }
    }
    if !domain.constants.is_empty() {
        return Err(LearnError::Model("a model for an environment cannot declare constants".into()));
    }
    Ok(())
}

/// Runs `skills` one by one until one fails (or the episode's skill cap is reached). The
/// attempt's goal is not checked here.
pub fn execute_skills(
    episode: &mut Episode<'_>,
    skills: impl IntoIterator<Item = GroundSkill>,
    executed: &mut usize,
) -> Result<PlanAttempt, LearnError> {
    let mut attempt = PlanAttempt { skills: Vec::new(), failed_at: None, failure: None, reached_goal: false };
    for (i, skill) in skills.into_iter().enumerate() {
        attempt.skills.push(skill.label(episode.state()));
        match episode.step(&skill) {
            Ok(SkillOutcome::Success(_)) => *executed += 1,
            Ok(SkillOutcome::Failure { reason }) => {
                *executed += 1;
                attempt.failed_at = Some(i);
                attempt.failure = Some(reason);
                break;
            }
            Err(EnvError::SkillCap { cap }) => {
                attempt.failed_at = Some(i);
                attempt.failure = Some(format!("skill-call cap of {cap} reached"));
                break;
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(attempt)
}

/// Plans for `task` with `domain` and executes the plans in `env`.
pub fn run_task(
    env: &dyn Environment,
    task: &Task,
    domain: &Domain,
    abstractor: &dyn Abstractor,
    cfg: &ExecConfig,
) -> TaskOutcome {
    let t0 = Instant::now();
    let asked = abstractor.questions_asked();
    let mut out = TaskOutcome::default();
    let run = match cfg.mode {
        ExecMode::Reset => plan_and_execute(env, task, domain, abstractor, cfg, &mut out),
        ExecMode::ClosedLoop => crate::closed_loop::run_episode(env, task, domain, abstractor, cfg, &mut out),
    };
    if let Err(e) = run {
        out.error = Some(vispred_core::error::chain(&e));
        out.solved = false;
    }
    out.time_s = t0.elapsed().as_secs_f64();
    out.questions = abstractor.questions_asked().saturating_sub(asked);
    out
}

fn plan_and_execute(
    env: &dyn Environment,
    task: &Task,
    domain: &Domain,
    abstractor: &dyn Abstractor,
    cfg: &ExecConfig,
    out: &mut TaskOutcome,
) -> Result<(), LearnError> {
    let start = Episode::new(env, &task.init, cfg.observe)?;
    let init = start.state().clone();
    let abs = abstractor.abstract_state(&init)?;
    let problem = crate::problem::problem_for(env, task, domain, &init, &abs)?;
    let deadline = Instant::now() + cfg.plan_timeout;
    let space = match ground_space(domain, &problem, cfg, deadline)? {
        Grounding::Ready(space) => *space,
        Grounding::Timeout => return Ok(()),
        Grounding::Unreachable => {
            out.proved_unreachable = true;
            return Ok(());
        }
    };
    let limits = Limits { deadline: Some(deadline), max_expansions: cfg.max_expansions };
    let first = match cfg.first_plan {
        Some((kind, hk)) => match first_plan(&space, kind, hk, &limits, cfg, out)? {
            // A complete search proved the model has no plan: the stream cannot find one either.
            FirstPlan::Unsolvable => return Ok(()),
            FirstPlan::Found(plan) => Some(plan),
            FirstPlan::None => None,
        },
        None => None,
    };
    let mut stream = plan_stream(&space, &init, limits, cfg)?;
    let run = Attempts { env, task, domain, space: &space, init: &init, cfg };
    run.try_plans(first, &mut stream, out)
}

/// What grounding a problem gave.
pub(crate) enum Grounding {
    Ready(Box<Space>),
    /// Out of planning time while grounding: no plan within the budget, as a search timeout.
    Timeout,
    /// The goal is unreachable in the delete relaxation: the model proves there is no plan.
    Unreachable,
}

/// Grounds `problem` under the planning budget that ends at `deadline`.
pub(crate) fn ground_space(
    domain: &Domain,
    problem: &vispred_core::Problem,
    cfg: &ExecConfig,
    deadline: Instant,
) -> Result<Grounding, LearnError> {
    let budget = Budget { deadline: Some(deadline), memory: cfg.memory_limit };
    let space = match ground_with_limits(domain, problem, &cfg.ground, &budget) {
        Ok(task) => Box::new(Space::new(task)),
        Err(PlanError::Timeout { .. }) => return Ok(Grounding::Timeout),
        Err(e) => return Err(e.into()),
    };
    Ok(if space.task.goal_unreachable { Grounding::Unreachable } else { Grounding::Ready(space) })
}

/// What the satisficing search before the plan stream gave.
pub(crate) enum FirstPlan {
    Found(Plan),
    Unsolvable,
    None,
}

/// The satisficing search run before the plan stream (its nodes counted in `out`).
pub(crate) fn first_plan(
    space: &Space,
    kind: SearchKind,
    hk: HeuristicKind,
    limits: &Limits,
    cfg: &ExecConfig,
    out: &mut TaskOutcome,
) -> Result<FirstPlan, LearnError> {
    let mut h = heuristic::make(hk, space)?;
    let (outcome, stats) = search_within(space, kind, h.as_mut(), limits, cfg.memory_limit)?;
    out.nodes_expanded += stats.expanded;
    out.nodes_generated += stats.generated;
    Ok(match outcome {
        Outcome::Solved(plan) => FirstPlan::Found(plan),
        Outcome::Unsolvable => FirstPlan::Unsolvable,
        Outcome::Timeout | Outcome::LimitReached => FirstPlan::None,
    })
}

/// The plan stream of the configured heuristic, memory limit and tie-breaking.
pub(crate) fn plan_stream<'s>(
    space: &'s Space,
    init: &State,
    limits: Limits,
    cfg: &ExecConfig,
) -> Result<PlanStream<'s>, LearnError> {
    let kind = if cfg.heuristic == HeuristicKind::LmCut && space.has_axioms() {
        // LM-cut cannot see axioms; the reference's LM-cut ignored derived atoms altogether,
        // which goal-count does too, so the paper's protocol falls back to it.
        HeuristicKind::GoalCount
    } else {
        cfg.heuristic
    };
    let h = heuristic::make(kind, space)?;
    let mut stream = PlanStream::new(space, h, cfg.max_plans, limits);
    if let Some(bytes) = cfg.memory_limit {
        stream = stream.with_memory_limit(bytes);
    }
    if let Some(seed) = cfg.random_ties {
        // One tie-breaking sequence per task, not the same one for every task.
        let fp = init.fingerprint();
        stream = stream.with_random_ties(seed ^ u64::from_le_bytes(fp[..8].try_into().expect("8 bytes")));
    }
    Ok(stream)
}

/// Executing one task's plans open loop until one reaches the goal.
struct Attempts<'r> {
    env: &'r dyn Environment,
    task: &'r Task,
    domain: &'r Domain,
    space: &'r Space,
    init: &'r State,
    cfg: &'r ExecConfig,
}

impl Attempts<'_> {
    /// Runs `first` (if any), then the stream's plans, until one reaches the goal or
    /// `max_plans` were tried.
    fn try_plans(
        &self,
        first: Option<Plan>,
        stream: &mut PlanStream<'_>,
        out: &mut TaskOutcome,
    ) -> Result<(), LearnError> {
        let (base_expanded, base_generated) = (out.nodes_expanded, out.nodes_generated);
        let mut pending_first = first.clone();
        while out.plans_tried < self.cfg.max_plans {
            let plan = match pending_first.take() {
                Some(p) => p,
                None => {
                    let item = stream.next_plan();
                    out.nodes_expanded = base_expanded + stream.stats().expanded;
                    out.nodes_generated = base_generated + stream.stats().generated;
                    let plan = match item {
                        StreamItem::Plan(plan) => plan,
                        StreamItem::OutOfMemory { limit, used } => {
                            return Err(
                                PlanError::OutOfMemory { phase: vispred_plan::Phase::Search, limit, used }.into()
                            );
                        }
                        _ => break,
                    };
                    if first.as_ref().is_some_and(|f| f.actions == plan.actions) {
                        continue; // already tried
                    }
                    plan
                }
            };
            out.plans_tried += 1;
            if self.execute(&plan, out)? {
                return Ok(());
            }
        }
        Ok(())
    }

    /// Runs `plan` from the initial state; whether it reached the goal (recorded in `out`).
    fn execute(&self, plan: &Plan, out: &mut TaskOutcome) -> Result<bool, LearnError> {
        let mut episode = Episode::new(self.env, self.init, self.cfg.observe_steps)?;
        let skills = plan.actions.iter().map(|&a| skill_of(self.domain, &self.space.task.actions[a as usize]));
        let mut attempt = execute_skills(&mut episode, skills, &mut out.skills_executed)?;
        let reached = attempt.failed_at.is_none() && self.env.goal_holds(episode.state(), &self.task.goal);
        attempt.reached_goal = reached;
        out.attempts.push(attempt);
        out.solved |= reached;
        Ok(reached)
    }
}

/// The goal atoms of `task` as text for prompts: `Covers(block3, target6)`, objects by `id_name`.
pub fn goal_in_model_names(env: &dyn Environment, task: &Task, state: &State) -> Vec<String> {
    let preds = env.goal_predicates();
    task.goal
        .iter()
        .map(|a| {
            let args: Vec<String> = a.args.iter().map(|o| state.objects.object(o).name.clone()).collect();
            format!("{}({})", preds.name(a.pred), args.join(", "))
        })
        .collect()
}
