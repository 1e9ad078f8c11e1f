//! Testing the preconditions that block training tasks (ours; docs/design.md §2.1).
//!
//! The loop stops when no plan fails (paper Alg. 1). A model that finds *no plan* for a
//! training task fails no plan there either, so a precondition learned wrongly — true in
//! every positive by chance, like "every block is clear" for switching a balance machine on —
//! can make most tasks look impossible and end learning at once. Probing
//! ([`crate::probe`]) only tests preconditions the optimistic learner dropped, never one it
//! added.
//!
//! A precondition *blocks* a task when the model with it dropped (that one alone, over
//! invented predicates; the given predicates Ψ0 are the environment's truth) finds a plan.
//! The plan's first step that the full model rejects is where the precondition decides:
//! the test replays the plan's steps before it and runs that step's skill. If it succeeds
//! the model was wrong (a positive without the precondition, which the next learning step
//! must respect); if it fails the precondition is confirmed there. A (state, skill) pair the
//! robot has already tried is never tested again, so a precondition that failures support —
//! Cover Heavy's heavy blocks, tried and dropped — is not retested forever: its tasks stay
//! impossible. When no single precondition blocks a task, the model with every invented
//! precondition dropped is tried the same way.

use vispred_core::{AbstractState, Domain, Environment, Formula, FxHashMap, FxHashSet, GroundSkill, Span, Task};
use vispred_plan::plan::PlanStep;
use vispred_plan::validate::{Invalid, validate};

use crate::candidate::CandId;
use crate::data::{Dataset, StateIx};
use crate::error::LearnError;
use crate::explore::{ExploreConfig, HlaSteps, PlanSearch, next_plan};
use crate::hla::{LAtom, LearnedHla};
use crate::probe::Probe;
use crate::problem::{problem_for, skill_call};

/// Plans streamed per (task, relaxation) in search of one whose blocked step is untested.
const PLANS_PER_RELAXATION: usize = 32;

/// A test of a blocking precondition: the probe to run, the HLA (an index into the model's)
/// whose precondition blocks, and that precondition (`None`: several together, from the
/// model with every invented precondition dropped).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockerTest {
    pub probe: Probe,
    pub hla: usize,
    pub precondition: Option<LAtom>,
}

/// A training task the model found no plan for: its index, its initial state in the data,
/// and the model's atoms there.
pub struct Blocked {
    pub task: usize,
    pub init: StateIx,
    pub atoms: AbstractState,
}

/// What the search is over: the environment and tasks, the data, the model (its domain and
/// the HLAs it was made from, in the same order) and the given predicates Ψ0.
pub struct BlockerSearch<'a> {
    pub env: &'a dyn Environment,
    pub tasks: &'a [Task],
    pub data: &'a Dataset,
    pub domain: &'a Domain,
    pub hlas: &'a [LearnedHla],
    pub given: &'a [CandId],
    pub cfg: &'a ExploreConfig,
}

/// The tests found, whether more untested blockers were left past the cap, and the tasks no
/// relaxation plans for at all (nothing blocks them: the model lacks what reaches their goal,
/// and [`crate::walk`] explores them).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Found {
    pub tests: Vec<BlockerTest>,
    pub more: bool,
    pub beyond: Vec<usize>,
}

/// Up to `max` tests of the preconditions that block the `blocked` tasks, at most one per
/// (task, precondition), in task order.
pub fn find_blocker_tests(search: &BlockerSearch<'_>, blocked: &[Blocked], max: usize) -> Result<Found, LearnError> {
    let mut found = Found::default();
    if max == 0 || blocked.is_empty() || search.domain.hlas.len() != search.hlas.len() {
        return Ok(found);
    }
    let (singles, all) = relaxations(search.domain, search.hlas, search.given);
    let known = Known::of(search.data);
    let mut chosen: FxHashSet<Probe> = FxHashSet::default();
    for b in blocked {
        let mut planned = false;
        for r in singles.iter().chain(&all) {
            if r.precondition.is_none() && planned {
                break;
            }
            let (test, any) = test_for(search, b, r, &known, &chosen)?;
            planned |= any;
            let Some(test) = test else { continue };
            if found.tests.len() == max {
                found.more = true;
                return Ok(found);
            }
            chosen.insert(test.probe.clone());
            found.tests.push(test);
        }
        if !planned {
            found.beyond.push(b.task);
        }
    }
    Ok(found)
}

/// The model with some invented preconditions dropped: of HLA `hla`, precondition
/// `precondition` (`None`: every invented precondition of every HLA).
struct Relaxation {
    hla: usize,
    precondition: Option<usize>,
    domain: Domain,
}

/// The single-precondition relaxations, in HLA and precondition order, and the one that
/// drops every invented precondition (none when there is no invented precondition).
fn relaxations(domain: &Domain, hlas: &[LearnedHla], given: &[CandId]) -> (Vec<Relaxation>, Option<Relaxation>) {
    let invented = |a: &LAtom| !given.contains(&a.pred.0);
    let mut singles = Vec::new();
    for (k, h) in hlas.iter().enumerate() {
        for (i, a) in h.pre.iter().enumerate() {
            if invented(a) {
                let domain = dropping(domain, &|hk, pi| hk == k && pi == i);
                singles.push(Relaxation { hla: k, precondition: Some(i), domain });
            }
        }
    }
    let all = (!singles.is_empty()).then(|| {
        let domain = dropping(domain, &|hk, pi| invented(&hlas[hk].pre[pi]));
        Relaxation { hla: usize::MAX, precondition: None, domain }
    });
    (singles, all)
}

/// `domain` without the preconditions `drop(hla, index)` selects (a learned HLA's
/// precondition is the conjunction of its atoms, in order).
fn dropping(domain: &Domain, drop: &dyn Fn(usize, usize) -> bool) -> Domain {
    let mut out = domain.clone();
    for (k, h) in out.hlas.iter_mut().enumerate() {
        if let Formula::And(parts) = &mut h.pre {
            let mut i = 0;
            parts.retain(|_| {
                let keep = !drop(k, i);
                i += 1;
                keep
            });
        }
    }
    out
}

/// The first of `r`'s plans for `b` whose blocked step is untested, as a test; and whether
/// `r` found any plan at all.
fn test_for(
    search: &BlockerSearch<'_>,
    b: &Blocked,
    r: &Relaxation,
    known: &Known,
    chosen: &FxHashSet<Probe>,
) -> Result<(Option<BlockerTest>, bool), LearnError> {
    let task = &search.tasks[b.task];
    let init = search.data.state(b.init);
    let problem = problem_for(search.env, task, &r.domain, init, &b.atoms)?;
    let Some(plans) = PlanSearch::new(&r.domain, &problem, search.cfg)? else {
        tracing::debug!(task = b.task, hla = r.hla, pre = ?r.precondition, "relaxation: goal unreachable");
        return Ok((None, false));
    };
    let mut stream = plans.stream(PLANS_PER_RELAXATION)?;
    let mut any = false;
    while let Some(steps) = next_plan(&mut stream, &plans.space)? {
        any = true;
        let Some(j) = blocked_step(search.domain, &problem, &steps) else {
            tracing::debug!(task = b.task, hla = r.hla, "relaxed plan valid in the model");
            continue;
        };
        let skills: Vec<GroundSkill> = steps.iter().map(|(h, args)| skill_call(search.domain, *h, args)).collect();
        let Some(probe) = known.untested(b.task, b.init, &skills, j) else {
            tracing::debug!(task = b.task, hla = r.hla, step = j, "blocked step tried before");
            continue;
        };
        if chosen.contains(&probe) {
            continue;
        }
        tracing::debug!(task = b.task, hla = r.hla, prefix = ?probe.prefix, skill = ?probe.skill, "blocker test");
        let hla = if r.precondition.is_some() { r.hla } else { steps[j].0 };
        let precondition = r.precondition.map(|i| search.hlas[r.hla].pre[i].clone());
        return Ok((Some(BlockerTest { probe, hla, precondition }), true));
    }
    Ok((None, any))
}

/// The first step of `steps` the full model `domain` rejects, if one does.
fn blocked_step(domain: &Domain, problem: &vispred_core::Problem, steps: &HlaSteps) -> Option<usize> {
    let plan: Vec<PlanStep> = steps
        .iter()
        .map(|(hla, args)| PlanStep { hla: *hla, args: args.clone(), span: Span::default(), text: String::new() })
        .collect();
    match validate(domain, problem, &plan) {
        Err(Invalid::Precondition { step, .. }) => Some(step),
        _ => None,
    }
}

/// What the robot has tried: the recorded transitions, by (state, skill), and failures.
struct Known {
    after: FxHashMap<(StateIx, GroundSkill), StateIx>,
    failed: FxHashSet<(StateIx, GroundSkill)>,
}

impl Known {
    fn of(data: &Dataset) -> Self {
        Known {
            after: data.transitions().map(|t| ((t.before, t.skill.clone()), t.after)).collect(),
            failed: data.failures().map(|f| (f.state, f.skill.clone())).collect(),
        }
    }

    /// The probe of step `j` of `skills` from task `task`'s initial state `init`, unless the
    /// robot has tried it: walking the recorded transitions, step `j`'s skill was already run
    /// in the state its prefix reaches, or a step before it is known to fail. A prefix that
    /// leaves what was recorded is untested.
    fn untested(&self, task: usize, init: StateIx, skills: &[GroundSkill], j: usize) -> Option<Probe> {
        let probe = || Probe { task, prefix: skills[..j].to_vec(), skill: skills[j].clone() };
        let mut s = init;
        for skill in &skills[..j] {
            let key = (s, skill.clone());
            match self.after.get(&key) {
                Some(&next) => s = next,
                None if self.failed.contains(&key) => return None,
                None => return Some(probe()),
            }
        }
        let key = (s, skills[j].clone());
        if self.after.contains_key(&key) || self.failed.contains(&key) { None } else { Some(probe()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candidate::Pool;
    use crate::model::{model_domain, model_predicates};
    use crate::operators::Abstracted;
    use crate::probe::{ProbeResult, run_probes};
    use crate::testkit::{Gates, IS_OPEN, Kit, open};

    fn atom(c: CandId) -> LAtom {
        LAtom { pred: Pool::pred_id(c), args: vec![1].into() }
    }

    /// Three tasks, goal "g0 is open", and a model whose Open needs `Unlocked` (right) and
    /// `Colour` above 0.5 (added wrongly: every gate Open ran on was bright). Task 0 (g0
    /// unlocked and bright) has a plan and ran it; task 1 (g0 unlocked, dark) and task 2 (g0
    /// locked, bright) have none. The model has no Unlock HLA.
    fn blocked_world() -> (Kit, Vec<CandId>, Vec<LearnedHla>) {
        let mut env = Gates::new(2);
        let p = env.task(env.state(&[false, true], &[0.8, 0.9]), 0);
        env.task(env.state(&[false, false], &[0.3, 0.3]), 0);
        env.task(env.state(&[true, false], &[0.8, 0.3]), 0);
        let mut kit = Kit::new(env);
        let unlocked = kit.threshold("Unlocked", "locked", false, 0.5);
        let colour = kit.threshold("Colour", "colour", true, 0.5);
        kit.record(p, &[open(0)]);
        for t in 1..3 {
            let init = initial_state(&kit.env, &mut kit.renders, &kit.env.all_tasks()[t]).unwrap();
            kit.data.add_state(&init);
        }
        kit.update();
        let types = kit.env.types();
        let open_hla = LearnedHla {
            skill: "Open".into(),
            params: vec![types.get("robot").unwrap(), kit.env.gate_type()],
            skill_args: vec![0, 1],
            pre: vec![atom(unlocked), atom(colour)],
            add: vec![atom(IS_OPEN)],
            del: vec![],
        };
        (kit, vec![IS_OPEN, unlocked, colour], vec![open_hla])
    }

    use crate::explore::initial_state;

    /// The model's tests for tasks 1 and 2 on the kit's data so far.
    fn tests(kit: &mut Kit, set: &[CandId], hlas: &[LearnedHla], max: usize) -> Found {
        let (domain, to_model) = model_domain(&kit.pool, set, hlas).unwrap();
        let preds = model_predicates(&kit.pool, set, hlas);
        let mut abs = Abstracted::new(&kit.truths, &preds);
        let tasks = kit.env.all_tasks().to_vec();
        let blocked: Vec<Blocked> = (1..3)
            .map(|t| {
                let init = initial_state(&kit.env, &mut kit.renders, &tasks[t]).unwrap();
                let init = kit.data.lookup(&init).unwrap();
                let atoms = abs
                    .of(init)
                    .iter()
                    .filter_map(|a| to_model(a.pred).map(|p| vispred_core::GroundAtom { pred: p, args: a.args }))
                    .collect();
                Blocked { task: t, init, atoms: AbstractState::from_atoms(atoms) }
            })
            .collect();
        let cfg = ExploreConfig::default();
        let search = BlockerSearch {
            env: &kit.env,
            tasks: &tasks,
            data: &kit.data,
            domain: &domain,
            hlas,
            given: &[IS_OPEN],
            cfg: &cfg,
        };
        find_blocker_tests(&search, &blocked, max).unwrap()
    }

    /// Each blocking precondition is tested where it decides: `Colour` by opening the dark
    /// unlocked g0 of task 1, `Unlocked` by opening the locked g0 of task 2. The first test
    /// refutes `Colour`; the second confirms `Unlocked`. Both (state, skill) pairs are then
    /// tried and never tested again: a precondition a failure supports keeps task 2
    /// impossible instead of being retested forever, while task 1's next plan (open the
    /// dark g1 first) is a new experiment.
    #[test]
    fn blocking_preconditions_are_tested_once_where_they_decide() {
        let (mut kit, set, hlas) = blocked_world();
        let found = tests(&mut kit, &set, &hlas, 8);
        let probe = |task| Probe { task, prefix: vec![], skill: open(0) };
        let want = vec![
            BlockerTest { probe: probe(1), hla: 0, precondition: Some(atom(set[2])) },
            BlockerTest { probe: probe(2), hla: 0, precondition: Some(atom(set[1])) },
        ];
        assert_eq!(found, Found { tests: want.clone(), more: false, beyond: vec![] });
        assert_eq!(tests(&mut kit, &set, &hlas, 1), Found { tests: want[..1].to_vec(), more: true, beyond: vec![] });
        let tasks = kit.env.all_tasks().to_vec();
        let probes: Vec<Probe> = want.iter().map(|t| t.probe.clone()).collect();
        let ran = run_probes(&kit.env, &tasks, &probes, &mut kit.data, &mut kit.renders, true).unwrap();
        assert_eq!(ran.results, [ProbeResult::Succeeded, ProbeResult::Failed]);
        kit.update();
        let next = BlockerTest { probe: Probe { task: 1, prefix: vec![], skill: open(1) }, ..want[0].clone() };
        assert_eq!(tests(&mut kit, &set, &hlas, 8), Found { tests: vec![next], more: false, beyond: vec![] });
    }

    /// Given predicates are the environment's truth: a precondition over them is never
    /// dropped, so a model whose only blocker is given tests nothing; its tasks lie beyond
    /// every relaxation, for walks to explore.
    #[test]
    fn preconditions_over_given_predicates_are_not_tested() {
        let (mut kit, set, mut hlas) = blocked_world();
        hlas[0].pre = vec![LAtom { pred: Pool::pred_id(IS_OPEN), args: vec![1].into() }];
        assert_eq!(tests(&mut kit, &set, &hlas, 8), Found { tests: vec![], more: false, beyond: vec![1, 2] });
    }
}
