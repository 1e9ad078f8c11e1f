//! The one place a planning problem is built from a task and a model: the task's objects, the
//! model's primitive atoms of the (abstracted) initial state, and the goal in the model's
//! predicates; and the ground skill a planned HLA instance runs.

use vispred_core::{
    AbstractState, Domain, Environment, Goal, GroundAtom, GroundSkill, Objects, PredicateId, PredicateKind, Problem,
    State, Task,
};

use crate::candidate::Pool;
use crate::error::LearnError;

/// The goal atoms of `task` (over the environment's goal predicates) in `domain`'s predicates.
pub fn goal_in_model(env: &dyn Environment, task: &Task, domain: &Domain) -> Result<Vec<GroundAtom>, LearnError> {
    map_goal(env, task, |name, arity| {
        let id = domain
            .predicates
            .get(name)
            .ok_or_else(|| LearnError::Model(format!("the model has no goal predicate `{name}`")))?;
        if domain.predicates.pred(id).arity() != arity {
            return Err(LearnError::Model(format!("the model's `{name}` has the wrong arity")));
        }
        Ok(id)
    })
}

/// The goal atoms of `task` over the learning pool's given predicates (matched by name).
pub fn goal_in_pool(env: &dyn Environment, task: &Task, pool: &Pool) -> Result<Vec<GroundAtom>, LearnError> {
    map_goal(env, task, |name, _| {
        let c = pool.find(name).ok_or_else(|| LearnError::Model(format!("goal predicate `{name}` is not given")))?;
        Ok(Pool::pred_id(c))
    })
}

/// The goal atoms of `task` with each predicate, named as the environment names it, looked up
/// by `find` (given the name and the atom's arity).
fn map_goal(
    env: &dyn Environment,
    task: &Task,
    find: impl Fn(&str, usize) -> Result<PredicateId, LearnError>,
) -> Result<Vec<GroundAtom>, LearnError> {
    let env_preds = env.goal_predicates();
    task.goal
        .iter()
        .map(|a| Ok(GroundAtom { pred: find(env_preds.name(a.pred), a.args.len())?, args: a.args }))
        .collect()
}

/// The problem of reaching `task`'s goal from `init` (the task's initial state as seen), whose
/// atoms in the model are `atoms` (derived ones are recomputed by the planner).
pub fn problem_for(
    env: &dyn Environment,
    task: &Task,
    domain: &Domain,
    init: &State,
    atoms: &AbstractState,
) -> Result<Problem, LearnError> {
    let goal = goal_in_model(env, task, domain)?;
    Ok(problem_over("task", domain, &init.objects, atoms, &goal))
}

/// The problem `name` of reaching `goal` (atoms of `domain`) from the state whose atoms in
/// `domain` are `atoms` (only the primitive ones are kept: the planner derives the others),
/// over `objects`.
pub fn problem_over(
    name: &str,
    domain: &Domain,
    objects: &Objects,
    atoms: &AbstractState,
    goal: &[GroundAtom],
) -> Problem {
    Problem {
        name: name.into(),
        domain_name: domain.name.clone(),
        objects: objects.clone(),
        init: atoms.restricted(|p| domain.predicates.pred(p).kind == PredicateKind::Primitive),
        goal: Goal::atoms(goal),
        function_values: Default::default(),
        metric: false,
    }
}

/// The ground skill an HLA instance runs.
pub fn skill_of(domain: &Domain, action: &vispred_plan::task::GroundAction) -> GroundSkill {
    skill_call(domain, action.hla, &action.args)
}

/// The skill call of `domain`'s HLA `hla` under arguments `args` (all its variables).
pub fn skill_call(domain: &Domain, hla: usize, args: &[vispred_core::ObjectId]) -> GroundSkill {
    let h = &domain.hlas[hla];
    GroundSkill { name: h.skill.name.clone(), args: h.skill.args.iter().map(|&s| args[s as usize]).collect() }
}
