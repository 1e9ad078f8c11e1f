//! The one place a planning problem is built from a task and a model: the task's objects, the
//! model's primitive atoms of the (abstracted) initial state, and the goal in the model's
//! predicates; and the ground skill a planned HLA instance runs.

use vispred_core::{
    AbstractState, Domain, Environment, Goal, GroundAtom, GroundSkill, PredicateKind, Problem, State, Task,
};

use crate::error::LearnError;

/// The goal atoms of `task` (over the environment's goal predicates) in `domain`'s predicates.
pub fn goal_in_model(env: &dyn Environment, task: &Task, domain: &Domain) -> Result<Vec<GroundAtom>, LearnError> {
    let env_preds = env.goal_predicates();
    task.goal
        .iter()
        .map(|a| {
            let name = env_preds.name(a.pred);
            let id = domain
                .predicates
                .get(name)
                .ok_or_else(|| LearnError::Model(format!("the model has no goal predicate `{name}`")))?;
            if domain.predicates.pred(id).arity() != a.args.len() {
                return Err(LearnError::Model(format!("the model's `{name}` has the wrong arity")));
            }
            Ok(GroundAtom { pred: id, args: a.args })
        })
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
    Ok(Problem {
        name: "task".into(),
        domain_name: domain.name.clone(),
        objects: (*init.objects).clone(),
        init: atoms.restricted(|p| domain.predicates.pred(p).kind == PredicateKind::Primitive),
        goal: Goal::atoms(&goal),
        function_values: Default::default(),
        metric: false,
    })
}

/// The ground skill an HLA instance runs.
pub fn skill_of(domain: &Domain, action: &vispred_plan::task::GroundAction) -> GroundSkill {
    let hla = &domain.hlas[action.hla];
    GroundSkill {
        name: hla.skill.name.clone(),
        args: hla.skill.args.iter().map(|&s| action.args[s as usize]).collect(),
    }
}
