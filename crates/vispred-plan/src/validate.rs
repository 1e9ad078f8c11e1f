//! Plan validation by lifted simulation: preconditions are evaluated as formulas (derived
//! predicates by the core's fixed-point evaluator), effects applied delete-then-add (the
//! conditions of conditional effects read in the state before the step), and the goal
//! checked at the end. It shares no code with grounding or search, so it checks them.

use vispred_core::formula::{EvalCtx, FormulaFmt};
use vispred_core::{AbstractState, Domain, Formula, GroundAtom, Hla, Literal, ObjectId, Problem};

use crate::plan::PlanStep;

/// Why a plan is invalid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Invalid {
    /// Step `step` (0-based) is not applicable; `reason` names the failed condition.
    #[error("step {} {action} is not applicable: {}", step + 1, reason.reason)]
    Precondition {
        step: usize,
        action: String,
        #[source]
        reason: NotApplicable,
    },
    /// All steps apply, but the goal does not hold at the end.
    #[error("the goal does not hold after all {steps} steps")]
    Goal { steps: usize },
}

/// Why a step cannot be taken in a state: the precondition that fails, with its arguments.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{reason}")]
pub struct NotApplicable {
    pub reason: String,
}

fn complete(domain: &Domain, problem: &Problem, state: &AbstractState) -> AbstractState {
    if domain.derived.is_empty() {
        state.clone()
    } else {
        domain.derived.evaluate(state, &problem.objects, &domain.types, &domain.predicates)
    }
}

/// Simulates `steps` from the problem's initial state. `Ok(n)` when valid (n steps).
pub fn validate(domain: &Domain, problem: &Problem, steps: &[PlanStep]) -> Result<usize, Invalid> {
    let by_type = problem.objects.by_type(&domain.types);
    let mut state = problem.init.clone();
    for (i, step) in steps.iter().enumerate() {
        state = apply_step(domain, problem, &by_type, &state, step).map_err(|reason| Invalid::Precondition {
            step: i,
            action: step.text.clone(),
            reason,
        })?;
    }
    if goal_holds(domain, problem, &by_type, &state) {
        Ok(steps.len())
    } else {
        Err(Invalid::Goal { steps: steps.len() })
    }
}

/// The state after `step` in `state` (primitive atoms only), or why it is not applicable.
pub fn successor(
    domain: &Domain,
    problem: &Problem,
    state: &AbstractState,
    step: &PlanStep,
) -> Result<AbstractState, NotApplicable> {
    apply_step(domain, problem, &problem.objects.by_type(&domain.types), state, step)
}

/// Whether the problem's goal holds in `state` (primitive atoms; derived ones are computed).
pub fn is_goal(domain: &Domain, problem: &Problem, state: &AbstractState) -> bool {
    goal_holds(domain, problem, &problem.objects.by_type(&domain.types), state)
}

fn apply_step(
    domain: &Domain,
    problem: &Problem,
    by_type: &[Vec<ObjectId>],
    state: &AbstractState,
    step: &PlanStep,
) -> Result<AbstractState, NotApplicable> {
    let h = &domain.hlas[step.hla];
    let full = complete(domain, problem, state);
    let var_types: Vec<_> = h.vars.iter().map(|v| v.ty).collect();
    let mut binding = vec![ObjectId(0); h.vars.len().max(1)];
    binding[..step.args.len()].copy_from_slice(&step.args);
    let ctx = EvalCtx { db: &full, by_type, var_types: &var_types };
    if !h.pre.eval(&ctx, &mut binding) {
        return Err(NotApplicable { reason: failed_condition(domain, problem, &h.pre, &h.vars, &ctx, &mut binding) });
    }
    let (add, del) = fired_effects(h, &ctx, by_type, &mut binding);
    let mut next = state.clone();
    for d in h.del.iter().map(|d| d.ground(&binding)).chain(del) {
        next.remove(&d);
    }
    for a in h.add.iter().map(|a| a.ground(&binding)).chain(add) {
        next.insert(a);
    }
    Ok(next)
}

fn goal_holds(domain: &Domain, problem: &Problem, by_type: &[Vec<ObjectId>], state: &AbstractState) -> bool {
    let full = complete(domain, problem, state);
    let var_types: Vec<_> = problem.goal.vars.iter().map(|v| v.ty).collect();
    let mut binding = vec![ObjectId(0); problem.goal.vars.len().max(1)];
    let ctx = EvalCtx { db: &full, by_type, var_types: &var_types };
    problem.goal.formula.eval(&ctx, &mut binding)
}

/// The adds and deletes of `h`'s conditional effects that fire in `ctx`'s state under the
/// parameters in `binding`: every binding of an effect's quantified variables whose
/// condition holds.
fn fired_effects(
    h: &Hla,
    ctx: &EvalCtx<'_, AbstractState>,
    by_type: &[Vec<ObjectId>],
    binding: &mut [ObjectId],
) -> (Vec<GroundAtom>, Vec<GroundAtom>) {
    let (mut add, mut del) = (Vec::new(), Vec::new());
    for e in &h.effects {
        let domains: Vec<&[ObjectId]> =
            e.vars.iter().map(|&v| by_type[h.vars[v as usize].ty.index()].as_slice()).collect();
        if domains.iter().any(|d| d.is_empty()) {
            continue;
        }
        // Odometer over the quantified variables' objects.
        let mut idx = vec![0usize; e.vars.len()];
        loop {
            for (k, &v) in e.vars.iter().enumerate() {
                binding[v as usize] = domains[k][idx[k]];
            }
            if e.cond.eval(ctx, binding) {
                add.extend(e.add.iter().map(|a| a.ground(binding)));
                del.extend(e.del.iter().map(|a| a.ground(binding)));
            }
            let Some(k) = (0..idx.len()).rev().find(|&k| idx[k] + 1 < domains[k].len()) else {
                break;
            };
            idx[k] += 1;
            idx[k + 1..].iter_mut().for_each(|i| *i = 0);
        }
    }
    (add, del)
}

/// What `steps` cost: with `:metric minimize (total-cost)` the sum of their `total-cost`
/// increases, otherwise one per step.
pub fn plan_cost(domain: &Domain, problem: &Problem, steps: &[PlanStep]) -> Result<u64, crate::PlanError> {
    let mut total = 0u64;
    for step in steps {
        let binding: Vec<u32> = step.args.iter().map(|o| o.0).collect();
        total += u64::from(crate::ground::action_cost(domain, problem, step.hla, &binding)?);
    }
    Ok(total)
}

/// The first false literal of a conjunctive precondition, or the whole formula.
fn failed_condition(
    domain: &Domain,
    problem: &Problem,
    pre: &Formula,
    vars: &[vispred_core::VarDecl],
    ctx: &EvalCtx<'_, AbstractState>,
    binding: &mut [ObjectId],
) -> String {
    let fmt = FormulaFmt { vars, preds: &domain.predicates, types: &domain.types, constants: &problem.objects };
    if let Some(lits) = pre.as_literals() {
        for l in lits {
            let (f, text) = match &l {
                Literal::Atom { atom, positive } => {
                    let g = atom.ground(binding);
                    let name = g.display(&domain.predicates, &problem.objects).to_string();
                    let f = Formula::Atom(atom.clone());
                    if *positive {
                        (f, format!("{name} is false"))
                    } else {
                        (Formula::Not(Box::new(f)), format!("{name} is true"))
                    }
                }
                Literal::Eq { a, b, positive } => {
                    let (x, y) = (problem.objects.name(a.resolve(binding)), problem.objects.name(b.resolve(binding)));
                    let f = Formula::Eq(*a, *b);
                    if *positive {
                        (f, format!("{x} and {y} differ"))
                    } else {
                        (Formula::Not(Box::new(f)), format!("{x} and {y} are the same"))
                    }
                }
            };
            if !f.eval(ctx, binding) {
                return text;
            }
        }
    }
    format!("{} does not hold", fmt.formula(pre))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pddl::{parse_domain, parse_problem};
    use crate::plan::parse_plan;

    const DOMAIN: &str = "(define (domain d) (:requirements :strips :typing) (:types box)
        (:predicates (open ?b - box) (full ?b - box))
        (:action fill :parameters (?b - box) :precondition (open ?b) :effect (full ?b)))";
    const PROBLEM: &str = "(define (problem p) (:domain d) (:objects a b - box) (:init (open a)) (:goal (full b)))";

    #[test]
    fn a_step_that_cannot_be_taken_names_its_failed_condition() {
        let d = parse_domain(DOMAIN, "d.pddl").unwrap();
        let p = parse_problem(PROBLEM, "p.pddl", &d).unwrap();
        let steps = parse_plan("(fill a)\n(fill b)\n", "plan", &d, &p).unwrap();
        let next = successor(&d, &p, &p.init, &steps[0]).unwrap();
        assert_eq!(successor(&d, &p, &next, &steps[1]), Err(NotApplicable { reason: "(open b) is false".into() }));
        let e = validate(&d, &p, &steps).unwrap_err();
        assert!(matches!(&e, Invalid::Precondition { step: 1, .. }), "{e:?}");
        assert_eq!(e.to_string(), "step 2 (fill b) is not applicable: (open b) is false");
        assert_eq!(std::error::Error::source(&e).map(|s| s.to_string()).as_deref(), Some("(open b) is false"));
        assert_eq!(validate(&d, &p, &steps[..1]), Err(Invalid::Goal { steps: 1 }));
    }
}
