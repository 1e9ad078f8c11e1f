//! Closed-loop execution (`ExecMode::ClosedLoop`, docs/design.md §7): one episode per task and
//! no resets, as a robot would have to run. After every skill the state is perceived again and
//! compared with what the plan expects; on a mismatch or a failed skill the task is replanned
//! from the perceived state.
//!
//! What the monitor expects after a step: that the rest of the plan, simulated in the model from
//! the perceived state, runs and reaches the goal. So an effect of the executed step that did
//! not show is caught before the first step that needs it, the next step's preconditions at
//! once. A ground action whose skill
//! failed is not the first step of a plan from the same perceived state again (the plan
//! stream's plans that start with it are skipped), since the same view gives the same plan and
//! the same failure otherwise.

use std::collections::{BTreeMap, HashSet};
use std::time::{Duration, Instant};

use vispred_core::{
    AbstractState, Domain, EnvError, Environment, Episode, GroundAtom, ObjectId, SkillOutcome, State, Task,
};
use vispred_plan::axioms::AxiomScratch;
use vispred_plan::plan::PlanStep;
use vispred_plan::state::Layout;
use vispred_plan::task::{FactId, GroundAction};
use vispred_plan::validate::{Invalid, is_goal, validate};
use vispred_plan::{Limits, Plan, PlanError, Space, StreamItem};

use crate::error::LearnError;
use crate::execute::{
    Abstractor, ExecConfig, FirstPlan, Grounding, PlanAttempt, TaskOutcome, first_plan, ground_space, plan_stream,
};
use crate::problem::{goal_in_model, problem_over, skill_of};
use crate::watch::primitive;

mod looks;

/// At a dead end, the least sure atoms assumed the other way round one at a time, and the
/// least sure of them two at a time (each assumption costs a grounding, no question).
const MAX_ASSUMED: usize = 12;
const MAX_PAIRED: usize = 8;

/// A ground action that failed from a perceived state: the state, the HLA and its arguments.
type Forbidden = (AbstractState, usize, Vec<ObjectId>);

/// Runs `task` in one episode, replanning from perceived states, until the goal holds (on the
/// true state), no plan exists, the episode's skill cap is reached or `cfg.max_plans` plans
/// were made. Fills `out` as [`crate::execute::run_task`] does, with `replans` and
/// `mismatches`.
pub(crate) fn run_episode(
    env: &dyn Environment,
    task: &Task,
    domain: &Domain,
    abstractor: &dyn Abstractor,
    cfg: &ExecConfig,
    out: &mut TaskOutcome,
) -> Result<(), LearnError> {
    // Perception may look at images after every step, not only at the initial state.
    let mut episode = Episode::new(env, &task.init, cfg.observe || cfg.observe_steps)?;
    let goal = goal_in_model(env, task, domain)?;
    let mut run = Loop {
        env,
        task,
        domain,
        abstractor,
        cfg,
        goal,
        forbidden: HashSet::new(),
        planning: Duration::ZERO,
        doubts: BTreeMap::new(),
        missed: 0,
        assumed: HashSet::new(),
        spent: HashSet::new(),
        views: 0,
    };
    let mut seen = run.look_all(&episode, None, out)?;
    while out.plans_tried < cfg.max_plans {
        let found = match run.plan_from(&episode, &seen, out)? {
            Some(found) => Some(found),
            None => run.dead_end(&episode, &mut seen, out)?,
        };
        let Some((space, plan)) = found else { return Ok(()) };
        out.plans_tried += 1;
        if out.plans_tried > 1 {
            out.replans += 1;
        }
        match run.follow(&mut episode, &space, &plan, &mut seen, out)? {
            Next::Solved | Next::Stop => return Ok(()),
            Next::Replan => {
                tracing::debug!(plans = out.plans_tried, "closed loop: replanning from the perceived state")
            }
        }
    }
    Ok(())
}

/// How following one plan ended.
enum Next {
    /// The goal holds in the true state.
    Solved,
    /// Nothing more to try: the skill cap, or the model sees its goal where the true goal
    /// does not hold (a replan from that view would plan nothing).
    Stop,
    /// A failed skill or a mismatch: plan again from the perceived state.
    Replan,
}

/// What the monitor found after a step.
enum Check {
    Goal,
    AsExpected,
    /// The expected atoms the perceived state contradicts.
    Differs(String),
}

/// One task's episode under way.
struct Loop<'r> {
    env: &'r dyn Environment,
    task: &'r Task,
    domain: &'r Domain,
    abstractor: &'r dyn Abstractor,
    cfg: &'r ExecConfig,
    /// The task's goal in the model's predicates.
    goal: Vec<GroundAtom>,
    forbidden: HashSet<Forbidden>,
    /// Planning time spent so far: `cfg.plan_timeout` bounds planning over all replans.
    planning: Duration,
    /// The confidence of each atom the last whole look was less than sure of.
    doubts: BTreeMap<GroundAtom, f64>,
    /// Plans that ran (or were empty) and missed the goal so far.
    missed: u32,
    /// Plans (ground actions in order) that ran to their end without reaching the goal: not
    /// run again in the episode, as a reset protocol moves on to its next plan.
    spent: HashSet<Vec<(usize, Vec<ObjectId>)>>,
    /// The assumptions a dead end planned on so far: each is made once an episode, so a task
    /// the robot cannot do ends, still proved impossible from what it sees.
    assumed: HashSet<Vec<GroundAtom>>,
    /// The last view a doubt asked from: each doubt asks from views not asked before, so that
    /// doubting the same state again is not answered from the same views again.
    views: u32,
}

impl Loop<'_> {
    /// No plan from the view `seen`: perception may have misjudged what hides every plan. Look
    /// again from other views; if there is still none, assume atoms perception was less than
    /// sure of the other way round, the least sure first, one and then two at a time, and take
    /// the first view so changed that has a plan (executing it tests the assumption).
    fn dead_end(
        &mut self,
        episode: &Episode<'_>,
        seen: &mut AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<Option<(Space, Plan)>, LearnError> {
        if self.cfg.reask.max == 0 {
            return Ok(None);
        }
        // What the view itself says, whatever the assumptions below find.
        let unreachable = out.proved_unreachable;
        if let Some(view) = self.relook(episode, seen, out)? {
            *seen = view;
            out.proved_unreachable = false;
            if let Some(found) = self.plan_from(episode, seen, out)? {
                return Ok(Some(found));
            }
        }
        // The least sure first: single atoms, then pairs of the least sure.
        let mut doubtful: Vec<(GroundAtom, f64)> = self.doubts.iter().map(|(a, c)| (*a, *c)).collect();
        doubtful.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        let atoms: Vec<GroundAtom> = doubtful.into_iter().map(|(a, _)| a).take(MAX_ASSUMED).collect();
        let pairs = atoms
            .iter()
            .take(MAX_PAIRED)
            .enumerate()
            .flat_map(|(i, a)| atoms.iter().take(MAX_PAIRED).skip(i + 1).map(move |b| vec![*a, *b]));
        for flip in atoms.iter().map(|a| vec![*a]).chain(pairs) {
            if self.assumed.contains(&flip) {
                continue;
            }
            let view = flipped(&primitive(self.domain, seen), &flip);
            let state = episode.state();
            let view = self.complete(state, view);
            if let Some(found) = self.plan_from(episode, &view, out)? {
                tracing::debug!(assumed = ?flip, "closed loop: planning on unsure atoms the other way round");
                self.assumed.insert(flip);
                *seen = view;
                out.proved_unreachable = false;
                return Ok(Some(found));
            }
        }
        out.proved_unreachable = unreachable;
        Ok(None)
    }

    /// A plan from the perceived state `seen` whose first step did not fail from it before;
    /// `None` when there is none (proved unreachable, out of budget, stream exhausted).
    fn plan_from(
        &mut self,
        episode: &Episode<'_>,
        seen: &AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<Option<(Space, Plan)>, LearnError> {
        let t0 = Instant::now();
        let deadline = t0 + self.cfg.plan_timeout.saturating_sub(self.planning);
        let state = episode.state();
        let problem = problem_over("task", self.domain, &state.objects, seen, &self.goal);
        let space = match ground_space(self.domain, &problem, self.cfg, deadline)? {
            Grounding::Ready(space) => *space,
            Grounding::Timeout => return Ok(None),
            Grounding::Unreachable => {
                out.proved_unreachable = true;
                return Ok(None);
            }
        };
        let plan = self.search(&space, state, seen, deadline, out);
        self.planning += t0.elapsed();
        Ok(plan?.map(|p| (space, p)))
    }

    /// A plan from `space`'s initial state (the view `seen`) whose first step is allowed.
    fn search(
        &self,
        space: &Space,
        state: &State,
        seen: &AbstractState,
        deadline: Instant,
        out: &mut TaskOutcome,
    ) -> Result<Option<Plan>, LearnError> {
        let (plan, skipped) = self.search_once(space, state, Some(seen), deadline, out)?;
        if plan.is_some() || !skipped {
            return Ok(plan);
        }
        // The stream holds only `max_plans` plans, and those that differ only after a
        // forbidden first step can fill it: look one step ahead instead.
        self.around_forbidden(space, state, seen, deadline, out)
    }

    /// The satisficing search's plan (if configured and allowed), else the stream's first
    /// allowed plan; and whether a plan was skipped for its first step. Every plan is allowed
    /// without `seen`.
    fn search_once(
        &self,
        space: &Space,
        state: &State,
        seen: Option<&AbstractState>,
        deadline: Instant,
        out: &mut TaskOutcome,
    ) -> Result<(Option<Plan>, bool), LearnError> {
        let limits = Limits { deadline: Some(deadline), max_expansions: self.cfg.max_expansions };
        let allowed = |plan: &Plan| seen.is_none_or(|seen| self.allowed(space, seen, plan));
        let mut skipped = false;
        if let Some((kind, hk)) = self.cfg.first_plan {
            match first_plan(space, kind, hk, &limits, self.cfg, out)? {
                // A complete search proved the model has no plan: the stream has none either.
                FirstPlan::Unsolvable => return Ok((None, false)),
                FirstPlan::Found(plan) if allowed(&plan) => return Ok((Some(plan), false)),
                FirstPlan::Found(_) => skipped = true,
                FirstPlan::None => {}
            }
        }
        let mut stream = plan_stream(space, state, limits, self.cfg)?;
        let found: Result<Option<Plan>, LearnError> = loop {
            match stream.next_plan() {
                StreamItem::Plan(plan) if allowed(&plan) => break Ok(Some(plan)),
                StreamItem::Plan(_) => skipped = true,
                StreamItem::OutOfMemory { limit, used } => {
                    break Err(PlanError::OutOfMemory { phase: vispred_plan::Phase::Search, limit, used }.into());
                }
                _ => break Ok(None),
            }
        };
        out.nodes_expanded += stream.stats().expanded;
        out.nodes_generated += stream.stats().generated;
        Ok((found?, skipped))
    }

    /// The cheapest plan that starts with an allowed step from `seen`: a plan from each model
    /// successor of one (no regrounding: a successor's reachable facts and actions are among
    /// its predecessor's).
    fn around_forbidden(
        &self,
        space: &Space,
        state: &State,
        seen: &AbstractState,
        deadline: Instant,
        out: &mut TaskOutcome,
    ) -> Result<Option<Plan>, LearnError> {
        let mut scratch = AxiomScratch::default();
        let bits = space.initial_state(&mut scratch);
        let mut firsts = Vec::new();
        space.applicable(&bits, &mut firsts);
        let (mut best, mut next): (Option<Plan>, Vec<u64>) = (None, Vec::new());
        for a in firsts {
            let action = &space.task.actions[a as usize];
            if self.forbidden.contains(&key(seen, action)) || Instant::now() >= deadline {
                continue;
            }
            space.apply(&bits, a, &mut next, &mut scratch);
            let mut task = space.task.clone();
            task.init = (0..task.n_basic as FactId).filter(|&f| Layout::get(&next, f)).collect();
            let Some(rest) = self.search_once(&Space::new(task), state, None, deadline, out)?.0 else {
                continue;
            };
            let cost = action.cost + rest.cost;
            if best.as_ref().is_none_or(|b| cost < b.cost) {
                best = Some(Plan { actions: std::iter::once(a).chain(rest.actions).collect(), cost });
            }
        }
        Ok(best)
    }

    /// Whether `plan`'s first step did not fail from `seen` before.
    fn allowed(&self, space: &Space, seen: &AbstractState, plan: &Plan) -> bool {
        plan.actions.first().is_none_or(|&a| !self.forbidden.contains(&key(seen, &space.task.actions[a as usize])))
            && (plan.actions.is_empty() || !self.spent.contains(&ground(space, plan)))
    }

    /// Runs `plan` step by step under the monitor; its attempt is recorded in `out`.
    fn follow(
        &mut self,
        episode: &mut Episode<'_>,
        space: &Space,
        plan: &Plan,
        seen: &mut AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<Next, LearnError> {
        let mut attempt = PlanAttempt { skills: Vec::new(), failed_at: None, failure: None, reached_goal: false };
        let next = if plan.actions.is_empty() {
            let belief = primitive(self.domain, seen);
            self.at_end(episode, &belief, seen, out)?
        } else {
            self.steps(episode, space, plan, seen, &mut attempt, out)?
        };
        attempt.reached_goal = matches!(next, Next::Solved);
        out.solved |= attempt.reached_goal;
        out.attempts.push(attempt);
        Ok(next)
    }

    /// The plan ran (or was empty) and the model sees its goal: done if the true goal holds.
    /// Else the belief is wrong somewhere, likely about the goal: look again, and doubt what
    /// the look says of the goal's atoms.
    fn at_end(
        &mut self,
        episode: &Episode<'_>,
        belief: &AbstractState,
        seen: &mut AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<Next, LearnError> {
        if self.env.goal_holds(episode.state(), &self.task.goal) {
            return Ok(Next::Solved);
        }
        // Each miss doubts the goal from new views; past a few, perception cannot tell.
        self.missed += 1;
        if self.missed > 1 + 2 * self.cfg.reask.max {
            return Ok(Next::Stop);
        }
        *seen = self.look_all(episode, Some(belief), out)?;
        *seen = self.doubt_goal(episode, seen, out)?;
        Ok(Next::Replan)
    }

    fn steps(
        &mut self,
        episode: &mut Episode<'_>,
        space: &Space,
        plan: &Plan,
        seen: &mut AbstractState,
        attempt: &mut PlanAttempt,
        out: &mut TaskOutcome,
    ) -> Result<Next, LearnError> {
        // What the robot believes: the model's prediction, corrected after each step by what it
        // looks at (docs/design.md §7).
        let mut belief = primitive(self.domain, seen);
        for (i, &a) in plan.actions.iter().enumerate() {
            let action = &space.task.actions[a as usize];
            let skill = skill_of(self.domain, action);
            attempt.skills.push(skill.label(episode.state()));
            match episode.step(&skill) {
                Ok(SkillOutcome::Success(_)) => out.skills_executed += 1,
                Ok(SkillOutcome::Failure { reason }) => {
                    out.skills_executed += 1;
                    attempt.failed_at = Some(i);
                    attempt.failure = Some(reason);
                    // Keyed by the view after the failure: the state did not change, and this
                    // latest look at it is the one the replan starts from (the view before may
                    // have been the misperception that made the step look possible).
                    *seen = self.look_all(episode, Some(&belief), out)?;
                    *seen = self.doubt_step(episode, seen, action, out)?;
                    // Forbidden from the view as perceived too: a later look may give it again.
                    self.forbidden.insert(key(seen, action));
                    *seen = self.explain_failure(episode, std::mem::take(seen), action);
                    self.forbidden.insert(key(seen, action));
                    return Ok(Next::Replan);
                }
                Err(EnvError::SkillCap { cap }) => {
                    attempt.failed_at = Some(i);
                    attempt.failure = Some(format!("skill-call cap of {cap} reached"));
                    return Ok(Next::Stop);
                }
                Err(e) => return Err(e.into()),
            }
            let Some(next) = plan.actions.get(i + 1).map(|&n| &space.task.actions[n as usize]) else {
                // The plan has run: whether it reached the goal is the true state's say, as
                // after a plan with resets (a look at the goal could only be wrong).
                belief = self.predict(episode, &belief, action);
                if !self.env.goal_holds(episode.state(), &self.task.goal) {
                    self.spent.insert(ground(space, plan));
                }
                break;
            };
            belief = self.look(episode, &belief, action, next, out)?;
            match self.monitor(episode, space, &plan.actions[i + 1..], &belief) {
                Check::Goal => return Ok(Next::Solved),
                Check::AsExpected => {}
                Check::Differs(wrong) => {
                    out.mismatches += 1;
                    tracing::debug!(step = i, why = %wrong, "closed loop: the plan does not fit the perceived state");
                    attempt.failed_at = Some(i);
                    attempt.failure = Some(format!("perceived after this step: {wrong}"));
                    // The replan starts from a whole new look, not from the belief.
                    *seen = self.look_all(episode, Some(&belief), out)?;
                    return Ok(Next::Replan);
                }
            }
        }
        self.at_end(episode, &belief, seen, out)
    }

    /// What the belief says of the plan's steps still to run, `rest`.
    fn monitor(&self, episode: &Episode<'_>, space: &Space, rest: &[u32], belief: &AbstractState) -> Check {
        let problem = problem_over("task", self.domain, &episode.state().objects, belief, &self.goal);
        // The robot stops once it believes its goal holds; whether it is done is the true
        // state's say.
        if is_goal(self.domain, &problem, belief) && self.env.goal_holds(episode.state(), &self.task.goal) {
            return Check::Goal;
        }
        match mismatch(self.domain, &problem, space, rest) {
            None => Check::AsExpected,
            Some(wrong) => Check::Differs(wrong),
        }
    }
}

/// Why the rest of the plan would not reach the goal from the problem's initial state (the
/// belief) in the model: the first step whose precondition fails (the next one's when the
/// executed step's effects did not show), or the goal at the end. Simulated on the lifted
/// model, so a fact the plan's grounding folded away is still checked. Atoms the monitor did
/// not look at are the model's prediction, so a frame the model gets wrong about an atom no
/// step reads does not stop the plan (Coffee's oracle HLAs leave the jug "above a cup" while
/// it sits in the machine, and the skills do not mind).
fn mismatch(domain: &Domain, problem: &vispred_core::Problem, space: &Space, rest: &[u32]) -> Option<String> {
    let steps: Vec<PlanStep> = rest.iter().map(|&a| plan_step(&space.task.actions[a as usize])).collect();
    match validate(domain, problem, &steps) {
        Ok(_) => None,
        Err(Invalid::Precondition { step, action, reason }) => {
            Some(format!("{action}, {} step(s) on, cannot run: {}", step + 1, reason.reason))
        }
        Err(Invalid::Goal { .. }) => Some("the goal would not hold at the end".into()),
    }
}

fn plan_step(a: &GroundAction) -> PlanStep {
    PlanStep { hla: a.hla, args: a.args.clone(), span: Default::default(), text: a.name.clone() }
}

/// A plan as its ground actions (HLA and arguments), in order.
fn ground(space: &Space, plan: &Plan) -> Vec<(usize, Vec<ObjectId>)> {
    plan.actions
        .iter()
        .map(|&a| (space.task.actions[a as usize].hla, space.task.actions[a as usize].args.clone()))
        .collect()
}

/// `view` with each of `atoms` the other way round: what the robot assumes when it doubts them.
fn flipped(view: &AbstractState, atoms: &[GroundAtom]) -> AbstractState {
    let mut out = view.clone();
    for a in atoms {
        if !out.remove(a) {
            out.insert(*a);
        }
    }
    out
}

fn key(seen: &AbstractState, action: &GroundAction) -> Forbidden {
    (seen.clone(), action.hla, action.args.clone())
}

#[cfg(test)]
mod tests;
