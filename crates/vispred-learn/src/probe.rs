//! Probing dropped preconditions (ours; not in the paper or the reference). The optimistic
//! learner (docs/design.md §6.3) drops a precondition every positive had when no recorded failure needs
//! it — but the failures recorded are only those the planner happened to try, and a model
//! that never planned a skill where it fails has no data against the shortcut. Blocks shows
//! it: with three or four blocks the planner never stacked onto a covered block, so Stack lost
//! "the block below is clear", and on ten blocks the learned model plans exactly that.
//!
//! A probe is the experiment that settles one dropped precondition `d` of an HLA: find a state
//! the robot has already reached where the skill's objects look exactly as in one of the
//! HLA's positives — the same atoms of the model over them — except that `d` is false, and
//! which no intersection HLA of the skill accepts (so the outcome speaks for `d` alone); walk
//! there again by replaying the recorded skills from the task's initial state, and run the
//! skill. (Matching only the other preconditions was not enough: in Coffee a Pour probed for
//! "the jug is upright" went to a cup already filled, failed for that, and taught the wrong
//! lesson.) A failure is a negative the next learning step must explain; a
//! success is a positive that shows `d` is not needed. A probe's outcome is recorded like any
//! skill's, never as a plan's (a probe has no goal to miss).

use std::collections::BTreeSet;

use vispred_core::{Environment, GroundAtom, GroundSkill, ObjectId, Task, TypeId};

use crate::data::{Dataset, Failure, StateIx, Transition};
use crate::error::LearnError;
use crate::explore::{Renders, initial_state, run_plan};
use crate::hla::cluster::lift_bound;
use crate::hla::{LAtom, LearnedHla};
use crate::operators::{Abstracted, Intersected, objects_of};

/// Bindings tried per (state, HLA, dropped precondition): bounds the search on states with
/// many objects; the first bindings found are as good an experiment as any.
const MAX_BINDINGS: usize = 4_096;

/// A skill to try in a state reached by replaying `prefix` from task `task`'s initial state.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Probe {
    pub task: usize,
    pub prefix: Vec<GroundSkill>,
    pub skill: GroundSkill,
}

/// A probe and the experiment it is: the HLA (an index into the final HLAs) whose dropped
/// precondition `dropped` it tests.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Planned {
    pub probe: Probe,
    pub hla: usize,
    pub dropped: LAtom,
}

/// What a probe's skill did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeResult {
    /// It ran: the dropped precondition is not needed there.
    Succeeded,
    /// It failed: a negative the next learning step must explain.
    Failed,
    /// The replayed prefix did not reach the probe's state (or the skill-call cap stopped
    /// it), so the skill never ran.
    NotReached,
}

/// What running probes did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProbeOutcome {
    /// The probes whose skill failed.
    pub failed: usize,
    /// Skills executed (the replayed prefixes included).
    pub interactions: usize,
    /// Per probe, in order, what its skill did.
    pub results: Vec<ProbeResult>,
}

/// Up to `max` probes of the dropped preconditions of `hlas` (the final HLAs), each against
/// `intersection[k]`, the intersection HLA `hlas[k]` was learned from and its positives (HLAs
/// past the end of `intersection` were inherited, not learned, and are not probed). `abs` gives the
/// model's atoms. States are taken in the order the tasks' satisficing trajectories and
/// failed plans' prefixes reached them, and a (state, skill) pair already recorded is never
/// probed again.
pub fn plan_probes(
    data: &Dataset,
    abs: &mut Abstracted<'_>,
    hlas: &[LearnedHla],
    intersection: &[Intersected],
    max: usize,
) -> Vec<Planned> {
    let mut out: Vec<Planned> = Vec::new();
    if max == 0 {
        return out;
    }
    let reached = reached_states(data);
    let mut tried: BTreeSet<(StateIx, GroundSkill)> = data.transitions().map(|t| (t.before, t.skill.clone())).collect();
    tried.extend(data.failures().map(|f| (f.state, f.skill.clone())));
    for (k, (h, ix)) in hlas.iter().zip(intersection).enumerate() {
        let ih = &ix.hla;
        let siblings: Vec<&LearnedHla> = intersection.iter().map(|o| &o.hla).filter(|o| o.skill == h.skill).collect();
        for (i, d) in ih.pre.iter().enumerate() {
            if out.len() >= max {
                return out;
            }
            if h.pre.contains(d) {
                continue;
            }
            let rest: Vec<LAtom> = ih.pre.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, a)| a.clone()).collect();
            let experiment = Experiment { ix, rest: &rest, d, siblings: &siblings };
            if let Some(probe) = find_probe(data, abs, &reached, &mut tried, &experiment) {
                tracing::debug!(skill = ?probe.skill, prefix = probe.prefix.len(), task = probe.task, dropped = ?d, "probe planned");
                out.push(Planned { probe, hla: k, dropped: d.clone() });
            }
        }
    }
    out
}

/// Every state some learning trajectory or failed plan's prefix reached, with the task and
/// skills that reach it (the first recorded path), in the order they were recorded.
fn reached_states(data: &Dataset) -> Vec<(StateIx, usize, Vec<GroundSkill>)> {
    let mut seen: BTreeSet<StateIx> = BTreeSet::new();
    let mut out = Vec::new();
    for td in data.tasks() {
        for traj in td.demos.iter().chain(&td.prefixes) {
            for (i, &s) in traj.states.iter().enumerate() {
                if seen.insert(s) {
                    out.push((s, traj.task, traj.skills[..i].to_vec()));
                }
            }
        }
    }
    out
}

/// What one probe would test: a dropped precondition `d` of the intersection HLA of `ix`,
/// with the rest of its preconditions and the intersection HLAs of the same skill.
struct Experiment<'a> {
    ix: &'a Intersected,
    rest: &'a [LAtom],
    d: &'a LAtom,
    siblings: &'a [&'a LearnedHla],
}

/// The first reached state and binding of `ix`'s HLA under which the atoms over the bound
/// objects are one of its positives' less `d` (so `rest` holds and `d` does not), whose skill
/// no HLA in `siblings` accepts and which was not tried; marks it tried.
fn find_probe(
    data: &Dataset,
    abs: &mut Abstracted<'_>,
    reached: &[(StateIx, usize, Vec<GroundSkill>)],
    tried: &mut BTreeSet<(StateIx, GroundSkill)>,
    experiment: &Experiment<'_>,
) -> Option<Probe> {
    let Experiment { ix, rest, d, siblings } = *experiment;
    let ih = &ix.hla;
    for (s, task, prefix) in reached {
        let state = data.state(*s);
        let atoms = abs.of(*s);
        let holds = |a: &GroundAtom| atoms.binary_search(a).is_ok();
        let objects = |t: TypeId| objects_of(state, t);
        let mut found: Option<GroundSkill> = None;
        let mut budget = MAX_BINDINGS;
        for_each_binding(ih, rest, &objects, &holds, &mut |binding| {
            budget -= 1;
            if holds(&d.ground(binding)) {
                return budget == 0;
            }
            let mut context = lift_bound(atoms, binding);
            context.push(d.clone());
            context.sort();
            if ix.contexts.binary_search(&context).is_err() {
                return budget == 0;
            }
            let args: Vec<ObjectId> = ih.skill_args.iter().map(|&v| binding[v as usize]).collect();
            let skill = GroundSkill::new(ih.skill.clone(), &args);
            let explained = siblings.iter().any(|o| o.applicable(&args, &objects, &holds));
            if !explained && !tried.contains(&(*s, skill.clone())) {
                found = Some(skill);
                return true;
            }
            budget == 0
        });
        if let Some(skill) = found {
            tried.insert((*s, skill.clone()));
            return Some(Probe { task: *task, prefix: prefix.clone(), skill });
        }
    }
    None
}

/// Calls `visit` with every binding of `ih`'s variables (distinct objects of their types)
/// under which `rest` holds; stops when `visit` returns true.
fn for_each_binding(
    ih: &LearnedHla,
    rest: &[LAtom],
    objects: &dyn Fn(TypeId) -> Vec<ObjectId>,
    holds: &dyn Fn(&GroundAtom) -> bool,
    visit: &mut dyn FnMut(&[ObjectId]) -> bool,
) {
    let n = ih.params.len();
    let order: Vec<usize> = (0..n).collect();
    // The atoms of `rest` checked as soon as their last variable is bound.
    let mut at: Vec<Vec<&LAtom>> = vec![Vec::new(); order.len() + 1];
    for a in rest {
        let depth = a.args.iter().map(|&v| order.iter().position(|&x| x == v as usize).map_or(0, |p| p + 1)).max();
        at[depth.unwrap_or(0)].push(a);
    }
    let unbound = ObjectId(u32::MAX);
    let mut cur = vec![unbound; n];
    if !at[0].iter().all(|a| holds(&a.ground(&cur))) {
        return;
    }
    let domains: Vec<Vec<ObjectId>> = order.iter().map(|&v| objects(ih.params[v])).collect();
    fn rec(
        depth: usize,
        order: &[usize],
        domains: &[Vec<ObjectId>],
        at: &[Vec<&LAtom>],
        cur: &mut Vec<ObjectId>,
        holds: &dyn Fn(&GroundAtom) -> bool,
        visit: &mut dyn FnMut(&[ObjectId]) -> bool,
    ) -> bool {
        if depth == order.len() {
            return visit(cur);
        }
        let v = order[depth];
        for &o in &domains[depth] {
            if cur.contains(&o) {
                continue;
            }
            cur[v] = o;
            if at[depth + 1].iter().all(|a| holds(&a.ground(cur)))
                && rec(depth + 1, order, domains, at, cur, holds, visit)
            {
                cur[v] = ObjectId(u32::MAX);
                return true;
            }
            cur[v] = ObjectId(u32::MAX);
        }
        false
    }
    rec(0, &order, &domains, &at, &mut cur, holds, visit);
}

/// Runs `probes` (replaying each prefix from its task's initial state) and records each
/// outcome in `data`: the replayed skills as the positives they were, the probed skill as a
/// positive transition or a failure. With `new_prefixes` the prefixes were never run before
/// (blocker tests, [`crate::blockers`]), so a prefix skill that fails is recorded as the
/// failure it is; a replayed prefix failing would be the simulator's nondeterminism.
pub fn run_probes(
    env: &dyn Environment,
    tasks: &[Task],
    probes: &[Probe],
    data: &mut Dataset,
    renders: &mut Renders,
    new_prefixes: bool,
) -> Result<ProbeOutcome, LearnError> {
    let mut out = ProbeOutcome::default();
    for p in probes {
        let task = tasks.get(p.task).ok_or_else(|| LearnError::Model(format!("probe of unknown task {}", p.task)))?;
        let init = initial_state(env, renders, task)?;
        let mut skills = p.prefix.clone();
        skills.push(p.skill.clone());
        let run = run_plan(env, renders, &init, &skills, &[])?;
        out.interactions += run.executed;
        let ids: Vec<StateIx> = run.states.iter().map(|s| data.add_state(s)).collect();
        let ran = run.failed_at.unwrap_or(skills.len());
        for i in 0..ran {
            data.add_transition(Transition { before: ids[i], skill: skills[i].clone(), after: ids[i + 1] });
        }
        // Only the probed skill's own failure is an answer: a replayed skill failing would
        // be the simulator's nondeterminism, and a probe stopped by the skill-call cap never
        // ran its skill.
        let result = if ran == skills.len() {
            ProbeResult::Succeeded
        } else if ran == p.prefix.len() && run.executed == skills.len() {
            out.failed += 1;
            data.add_failure(Failure { state: ids[ran], skill: skills[ran].clone() });
            ProbeResult::Failed
        } else {
            if new_prefixes && ran < p.prefix.len() && run.failed_at == Some(ran) && run.executed == ran + 1 {
                data.add_failure(Failure { state: ids[ran], skill: skills[ran].clone() });
            }
            ProbeResult::NotReached
        };
        out.results.push(result);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candidate::{CandId, Pool};
    use crate::hla::PreSearch;
    use crate::operators::{FinalLearner, HlaInputs, SegmentSource, learn_hlas};
    use crate::testkit::{Gates, IS_OPEN, Kit, open};

    /// Two tasks where Open ran only on unlocked gates of a high colour, and never failed:
    /// task 0 from P (g0 unlocked, colour 0.8; g1 locked, 0.9), goal g0, and task 1 from Q
    /// (both unlocked; colours 0.3, 0.7), goal g1. Candidates `Unlocked` and `Colour`.
    fn unchallenged() -> (Kit, Vec<CandId>) {
        let mut env = Gates::new(2);
        let p = env.task(env.state(&[false, true], &[0.8, 0.9]), 0);
        let q = env.task(env.state(&[false, false], &[0.3, 0.7]), 1);
        let mut kit = Kit::new(env);
        let unlocked = kit.threshold("Unlocked", "locked", false, 0.5);
        let colour = kit.threshold("Colour", "colour", true, 0.5);
        kit.record(p, &[open(0)]);
        kit.record(q, &[open(1)]);
        kit.update();
        (kit, vec![IS_OPEN, unlocked, colour])
    }

    fn learn(kit: &Kit, set: &[CandId]) -> (Vec<LearnedHla>, Vec<Intersected>) {
        learn_hlas(&HlaInputs {
            data: &kit.data,
            truths: &kit.truths,
            pool: &kit.pool,
            set,
            learner: FinalLearner::Optimistic(PreSearch::default()),
            alpha: 1e-4,
            source: SegmentSource::Transitions,
            previous: &[],
            conservative: &[],
        })
    }

    fn lifted(c: CandId) -> LAtom {
        LAtom { pred: Pool::pred_id(c), args: vec![1].into() }
    }

    fn planned(kit: &Kit, set: &[CandId], hlas: &[LearnedHla], ix: &[Intersected], max: usize) -> Vec<Planned> {
        plan_probes(&kit.data, &mut Abstracted::new(&kit.truths, set), hlas, ix, max)
    }

    fn probe(task: usize, prefix: Vec<GroundSkill>, skill: GroundSkill, dropped: CandId) -> Planned {
        Planned { probe: Probe { task, prefix, skill }, hla: 0, dropped: lifted(dropped) }
    }

    /// Without failures the optimistic learner drops both preconditions. Each is probed
    /// where the skill's gate looks as in the positives but for it: the locked gate g1 of
    /// colour 0.9 in P for `Unlocked`, the unlocked gate g0 of colour 0.3 in Q for `Colour`.
    #[test]
    fn each_dropped_precondition_is_probed_where_only_it_differs() {
        let (kit, set) = unchallenged();
        let (hlas, ix) = learn(&kit, &set);
        assert!(hlas[0].pre.is_empty(), "{:?}", hlas[0]);
        assert_eq!(ix[0].hla.pre, [lifted(set[1]), lifted(set[2])]);
        let want = vec![probe(0, vec![], open(1), set[1]), probe(1, vec![], open(0), set[2])];
        assert_eq!(planned(&kit, &set, &hlas, &ix, 4), want);
        assert_eq!(planned(&kit, &set, &hlas, &ix, 1), want[..1]);
        assert_eq!(planned(&kit, &set, &hlas, &ix, 0), []);
        // A precondition the final HLA kept is not probed.
        let mut kept = hlas.clone();
        kept[0].pre = vec![lifted(set[1])];
        assert_eq!(planned(&kit, &set, &kept, &ix, 4), want[1..]);
    }

    /// The failed probe is a failure that the next learning step explains by restoring
    /// `Unlocked`; the successful one a positive without `Colour`, which is then no longer
    /// in the intersection either. Probed (state, skill) pairs are not probed again: the
    /// next probes go one step further along the recorded runs.
    #[test]
    fn a_failed_probe_restores_its_precondition_and_a_successful_one_confirms_the_drop() {
        let (mut kit, set) = unchallenged();
        let (hlas, ix) = learn(&kit, &set);
        let probes: Vec<Probe> = planned(&kit, &set, &hlas, &ix, 4).into_iter().map(|p| p.probe).collect();
        let tasks = kit.env.all_tasks().to_vec();
        let out = run_probes(&kit.env, &tasks, &probes, &mut kit.data, &mut kit.renders, false).unwrap();
        assert_eq!(
            out,
            ProbeOutcome { failed: 1, interactions: 2, results: vec![ProbeResult::Failed, ProbeResult::Succeeded] }
        );
        assert_eq!((kit.data.num_transitions(), kit.data.num_failures()), (3, 1));
        kit.update();
        let again = planned(&kit, &set, &hlas, &ix, 4);
        assert_eq!(again, [probe(0, vec![open(0)], open(1), set[1]), probe(1, vec![open(1)], open(0), set[2])]);
        let (hlas, ix) = learn(&kit, &set);
        assert_eq!(hlas[0].pre, [lifted(set[1])], "Unlocked is back");
        assert_eq!(ix[0].hla.pre, [lifted(set[1])], "Colour is gone from the intersection");
    }

    /// A probe whose prefix uses up the skill-call cap never runs its skill; a probe of a
    /// task that does not exist is an error.
    #[test]
    fn a_probe_stopped_by_the_cap_is_not_reached_and_an_unknown_task_is_an_error() {
        let (mut kit, _) = unchallenged();
        kit.env.cap = Some(1);
        let tasks = kit.env.all_tasks().to_vec();
        let capped = Probe { task: 0, prefix: vec![open(0)], skill: open(1) };
        let out = run_probes(&kit.env, &tasks, &[capped], &mut kit.data, &mut kit.renders, false).unwrap();
        assert_eq!((out.failed, out.interactions, out.results), (0, 1, vec![ProbeResult::NotReached]));
        assert_eq!(kit.data.num_failures(), 0, "a probe that did not run is no failure");
        let lost = Probe { task: 7, prefix: vec![], skill: open(1) };
        let err = run_probes(&kit.env, &tasks, &[lost], &mut kit.data, &mut kit.renders, false).unwrap_err();
        assert!(matches!(err, LearnError::Model(_)), "{err}");
    }
}
