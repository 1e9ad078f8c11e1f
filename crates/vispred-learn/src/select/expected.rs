//! The expected-nodes score (Silver et al. 2023, docs/design.md §5.7): how many search nodes
//! a set's HLAs would need to find each demonstration's plan.

use std::time::Instant;

use vispred_core::{AbstractState, Domain, GroundAtom, Problem};
use vispred_plan::{Budget, GroundConfig, Limits, PlanStream, Space, StreamItem, ground_with_limits, heuristic};

use super::SelectConfig;
use crate::candidate::{CandId, Pool};
use crate::data::Dataset;
use crate::hla::LearnedHla;
use crate::model::model_domain;
use crate::operators::Abstracted;
use crate::problem::problem_over;

/// Σ over demonstrations of the expected nodes created before a plan of the demonstration's
/// length is found; infinite when the set's model cannot be built or a goal not stated in it.
pub(super) fn expected_nodes(
    data: &Dataset,
    pool: &Pool,
    cfg: &SelectConfig,
    set: &[CandId],
    hlas: &[LearnedHla],
    abs: &mut Abstracted<'_>,
) -> f64 {
    const Q: f64 = 1.0 - 1e-5;
    let Ok((domain, to_model)) = model_domain(pool, set, hlas) else { return f64::INFINITY };
    let in_model = |a: &GroundAtom| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args });
    let mut total = 0.0;
    for task in data.tasks() {
        for demo in &task.demos {
            let init = AbstractState::from_atoms(abs.of(demo.states[0]).iter().filter_map(in_model).collect());
            let Some(goal) = task.goal.iter().map(in_model).collect::<Option<Vec<GroundAtom>>>() else {
                return f64::INFINITY;
            };
            let problem = problem_over("demo", &domain, &data.state(demo.states[0]).objects, &init, &goal);
            total += expected_for_demo(&domain, &problem, demo.len(), cfg, Q);
        }
    }
    total
}

fn expected_for_demo(domain: &Domain, problem: &Problem, demo_len: usize, cfg: &SelectConfig, q: f64) -> f64 {
    let mut e = 0.0;
    let mut p_not_found = 1.0;
    let ok = (|| -> Option<()> {
        // A candidate set whose model grounds past the planning time scores as finding no plan.
        let deadline = Instant::now() + cfg.plan_timeout;
        let task = ground_with_limits(
            domain,
            problem,
            &GroundConfig { distinct_objects: true, goal_relevance: false, sort_by_name: false },
            &Budget { deadline: Some(deadline), memory: None },
        )
        .ok()?;
        let space = Space::new(task);
        let h = heuristic::make(cfg.heuristic, &space).ok()?;
        let limits = Limits { deadline: Some(deadline), max_expansions: None };
        let mut stream = PlanStream::new(&space, h, cfg.max_plans, limits);
        for k in 0..cfg.max_plans {
            let StreamItem::Plan(plan) = stream.next_plan() else { break };
            let diff = (demo_len as i64 - plan.actions.len() as i64).unsigned_abs() as i32;
            let p_ref = q * (1.0 - q).powi(diff);
            e += p_not_found * p_ref * stream.stats().generated as f64;
            if k > 0 {
                e += p_not_found * p_ref * 1e3;
            }
            p_not_found *= 1.0 - p_ref;
        }
        Some(())
    })();
    let _ = ok;
    e + p_not_found * 1e5
}
