//! Shared test helpers: building environments and tasks, and planning with an environment's
//! oracle model (ground truth → abstract state → `vispred_plan` → skills executed in the
//! environment → goal checked on the true state), as the evaluation loop will.

#![allow(dead_code)]

use vispred_core::{
    Domain, Episode, Goal, GroundSkill, ObjectId, Objects, Problem, SkillOutcome, Split, State, Task, abstract_state,
};
use vispred_plan::heuristic::{self, HeuristicKind};
use vispred_plan::search::{self, SearchKind};
use vispred_plan::{Limits, PlanStream, Space, StreamItem};
use vispred_sim::rng::Rng;
use vispred_sim::{EnvConfig, SimEnvironment, TruthClassifier, make_env};

pub fn env(name: &str) -> Box<dyn SimEnvironment> {
    make_env(name, &EnvConfig::new()).unwrap()
}

pub fn env_with(name: &str, settings: &[&str]) -> Box<dyn SimEnvironment> {
    make_env(name, &EnvConfig::from_assignments(settings.iter().copied()).unwrap()).unwrap()
}

pub fn tasks(env: &dyn SimEnvironment, split: Split, n: usize, seed: u64) -> Vec<Task> {
    env.tasks(split, n, seed).unwrap()
}

/// Runs `name(args...)` (objects by name) from `state`.
pub fn run(env: &dyn SimEnvironment, state: &State, name: &str, args: &[&str]) -> SkillOutcome {
    let ids: Vec<_> = args.iter().map(|a| state.objects.get(a).unwrap_or_else(|| panic!("no object {a}"))).collect();
    env.execute(state, &GroundSkill::new(name, &ids)).unwrap()
}

/// The successor of a skill that must succeed.
pub fn ok(env: &dyn SimEnvironment, state: &State, name: &str, args: &[&str]) -> State {
    match run(env, state, name, args) {
        SkillOutcome::Success(s) => s,
        SkillOutcome::Failure { reason } => panic!("{name}{args:?} failed: {reason}"),
    }
}

/// The reason of a skill that must fail.
pub fn fails(env: &dyn SimEnvironment, state: &State, name: &str, args: &[&str]) -> String {
    match run(env, state, name, args) {
        SkillOutcome::Success(_) => panic!("{name}{args:?} succeeded but should fail"),
        SkillOutcome::Failure { reason } => reason,
    }
}

/// The successors of `steps` random ground skills (failures leave the state as it was).
pub fn random_walk(e: &dyn SimEnvironment, start: &State, steps: usize, rng: &mut Rng) -> Vec<State> {
    let objects: Vec<ObjectId> = start.objects.iter().map(|(id, _)| id).collect();
    let mut s = start.clone();
    let mut out = Vec::new();
    for _ in 0..steps {
        let spec = &e.skills()[rng.below(e.skills().len())];
        let args: Vec<ObjectId> = spec
            .params
            .iter()
            .map(|&ty| {
                let of: Vec<ObjectId> =
                    objects.iter().copied().filter(|&o| s.types.is_subtype(s.objects.object(o).ty, ty)).collect();
                of[rng.below(of.len())]
            })
            .collect();
        if let SkillOutcome::Success(next) = e.execute(&s, &GroundSkill::new(spec.name.clone(), &args)).unwrap() {
            s = next;
            out.push(s.clone());
        }
    }
    out
}

pub fn get(state: &State, obj: &str, feature: &str) -> f64 {
    state.get(state.objects.get(obj).unwrap(), feature).unwrap()
}

pub fn set(state: &mut State, obj: &str, feature: &str, v: f64) {
    let o = state.objects.get(obj).unwrap();
    state.set(o, feature, v).unwrap();
}

/// Whether the ground truth says `pred(args)` holds.
pub fn holds(env: &dyn SimEnvironment, state: &State, pred: &str, args: &[&str]) -> bool {
    let ids: Vec<_> = args.iter().map(|a| state.objects.get(a).unwrap()).collect();
    vispred_sim::truth::atom_holds(env.ground_truth(), state, pred, &ids)
}

pub fn oracle(env: &dyn SimEnvironment) -> Domain {
    vispred_plan::pddl::parse_domain(env.models().oracle, "oracle/domain.pddl").unwrap()
}

/// The planning problem of `state` with `goal` over `domain`: the state's objects in order
/// (so object ids agree), the ground-truth abstract state, and the goal atoms renamed into the
/// domain's predicates.
pub fn problem(env: &dyn SimEnvironment, domain: &Domain, state: &State, goal: &[vispred_core::GroundAtom]) -> Problem {
    let mut objects = Objects::new();
    for (_, o) in state.objects.iter() {
        let ty = domain.types.get(state.types.name(o.ty)).unwrap();
        objects.add(&o.name, ty, o.id).unwrap();
    }
    let classifier = TruthClassifier::new(env.name(), env.ground_truth(), &domain.predicates, &domain.types).unwrap();
    let init = abstract_state(state, &classifier, &domain.derived, &domain.predicates).unwrap();
    let goal: Vec<_> = goal
        .iter()
        .map(|a| {
            let name = env.goal_predicates().name(a.pred);
            vispred_core::GroundAtom { pred: domain.predicates.get(name).unwrap(), args: a.args }
        })
        .collect();
    Problem {
        name: "task".into(),
        domain_name: domain.name.clone(),
        objects,
        init,
        goal: Goal::atoms(&goal),
        function_values: Default::default(),
        metric: false,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// A plan's execution reached the goal in the real state.
    Solved {
        plans_tried: usize,
    },
    /// The model proves the goal unreachable (delete relaxation).
    ProvedUnreachable,
    Failed {
        plans_tried: usize,
    },
}

/// The skills of a ground plan.
fn skills_of(space: &Space, domain: &Domain, plan: &[u32]) -> Vec<GroundSkill> {
    plan.iter()
        .map(|&a| {
            let act = &space.task.actions[a as usize];
            let call = &domain.hlas[act.hla].skill;
            GroundSkill { name: call.name.clone(), args: call.args.iter().map(|&s| act.args[s as usize]).collect() }
        })
        .collect()
}

/// Executes `skills` from the task's initial state; whether the goal then holds.
fn execute(env: &dyn SimEnvironment, task: &Task, skills: &[GroundSkill]) -> bool {
    let mut ep = Episode::new(env, &task.init, false).unwrap();
    for s in skills {
        match ep.step(s) {
            Ok(SkillOutcome::Success(_)) => {}
            Ok(SkillOutcome::Failure { .. }) | Err(_) => return false,
        }
    }
    env.goal_holds(ep.state(), &task.goal)
}

/// Search limits by expansions rather than time, so results do not depend on machine load.
fn expansions(n: u64) -> Limits {
    Limits { deadline: None, max_expansions: Some(n) }
}

/// Searches that each give one plan, in the order they are tried: different searches give
/// different plans, which is what a failed plan needs next.
const PORTFOLIO: [(SearchKind, HeuristicKind); 3] = [
    (SearchKind::LazyGbfs, HeuristicKind::Ff),
    (SearchKind::Gbfs, HeuristicKind::Add),
    (SearchKind::LazyGbfs, HeuristicKind::Add),
];

/// Plans open-loop with the oracle from the initial abstract state and executes each plan in
/// the environment, trying the next of up to `n_abstract` distinct plans after a failure: first
/// one plan from each search of [`PORTFOLIO`], then plans from the plan stream.
pub fn solve(env: &dyn SimEnvironment, domain: &Domain, task: &Task, n_abstract: usize) -> Verdict {
    let prob = problem(env, domain, &task.init, &task.goal);
    let gt = vispred_plan::ground(domain, &prob).unwrap();
    if gt.goal_unreachable {
        return Verdict::ProvedUnreachable;
    }
    let space = Space::new(gt);
    let mut tried: Vec<Vec<u32>> = Vec::new();
    let attempt = |plan: Vec<u32>, tried: &mut Vec<Vec<u32>>| -> Option<Verdict> {
        if tried.contains(&plan) || tried.len() >= n_abstract {
            return None;
        }
        let reached = execute(env, task, &skills_of(&space, domain, &plan));
        tried.push(plan);
        reached.then_some(Verdict::Solved { plans_tried: tried.len() })
    };
    for (kind, hk) in PORTFOLIO {
        let mut h = heuristic::make(hk, &space).unwrap();
        if let (search::Outcome::Solved(plan), _) = search::search(&space, kind, h.as_mut(), &expansions(1_000_000))
            && let Some(v) = attempt(plan.actions, &mut tried)
        {
            return v;
        }
    }
    let h = heuristic::make(HeuristicKind::Ff, &space).unwrap();
    let mut stream = PlanStream::new(&space, h, n_abstract + PORTFOLIO.len(), expansions(200_000));
    while tried.len() < n_abstract {
        let StreamItem::Plan(plan) = stream.next_plan() else { break };
        if let Some(v) = attempt(plan.actions, &mut tried) {
            return v;
        }
    }
    Verdict::Failed { plans_tried: tried.len() }
}

/// How a set of tasks went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// Reached, or (when impossible tasks count) proved unreachable.
    pub solved: f64,
    /// Reached with the first plan tried.
    pub first_plan: f64,
    pub proved_unreachable: f64,
}

/// Solve rates over `tasks`; proved-unreachable tasks count as solved when
/// `unreachable_counts` (Cover Heavy's impossible tasks).
pub fn solve_rate(env: &dyn SimEnvironment, tasks: &[Task], n_abstract: usize, unreachable_counts: bool) -> Rates {
    let domain = oracle(env);
    let verdicts: Vec<Verdict> = tasks.iter().map(|t| solve(env, &domain, t, n_abstract)).collect();
    let frac = |f: &dyn Fn(&Verdict) -> bool| verdicts.iter().filter(|v| f(v)).count() as f64 / tasks.len() as f64;
    Rates {
        solved: frac(&|v| match v {
            Verdict::Solved { .. } => true,
            Verdict::ProvedUnreachable => unreachable_counts,
            Verdict::Failed { .. } => false,
        }),
        first_plan: frac(&|v| matches!(v, Verdict::Solved { plans_tried: 1 })),
        proved_unreachable: frac(&|v| matches!(v, Verdict::ProvedUnreachable)),
    }
}
