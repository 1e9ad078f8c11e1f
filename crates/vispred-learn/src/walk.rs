//! Walks: exploring a training task no model plans for (ours; docs/design.md §2.2).
//!
//! Blocker tests ([`crate::blockers`]) reach a task that a learned precondition blocks: some
//! relaxation of the model plans for it. A task can also lie beyond every relaxation — the
//! initial HLAs a world gives may lack the effect its goal needs, or the goal may need a
//! predicate nobody has invented yet — and then the model plans nothing there, no plan fails,
//! and the loop would stop without a single skill run. A walk gathers the data instead: from
//! the task's initial state it runs up to `walk_length` ground skills, each one not yet tried
//! in the (physical) state the walk is in — among those, a pseudo-random one chosen by a hash
//! of the state, the task, the walk and the step, so walks are deterministic without a seed —
//! and, once every skill was tried there, one known to succeed. It stops at the goal. A skill
//! that fails leaves the state as it was and the walk goes on from there.
//!
//! Every step is recorded as a skill's outcome is (a transition or a failure; a walk has no
//! plan whose last skill could be blamed for missing a goal), the walk's successful steps as
//! a trajectory — a demonstration when it reached the goal, with the loops it made back to a
//! state of the same dataset key cut out, otherwise a prefix. A walk is recorded by its skills and replays exactly (environments are
//! deterministic), failed skills included.

use std::collections::BTreeSet;

use vispred_core::{Environment, GroundSkill, ObjectId, SkillOutcome, State, Task};

use crate::data::{Dataset, Failure, StateIx, Trajectory, Transition};
use crate::error::LearnError;
use crate::explore::{Renders, initial_state, successor};
use crate::operators::objects_of;

/// Ground skills a walk chooses among in one task: bounds worlds with many objects and
/// many-parameter skills. The bound is shared out over the skills, so that each keeps some of
/// its groundings.
const MAX_GROUND_SKILLS: usize = 4_096;

/// A walk as recorded: the task it started from and every skill it tried, in order.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Walk {
    pub task: usize,
    pub skills: Vec<GroundSkill>,
}

/// What a walk did: skills executed, and whether it reached the task's goal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Walked {
    pub interactions: usize,
    pub reached_goal: bool,
}

/// Takes a new walk from task `t` (`tasks[t]`), its `nth` over the run, of at most `max_len`
/// skills (and never past the world's skill cap), recording it in `data`.
pub fn take_walk(
    env: &dyn Environment,
    tasks: &[Task],
    t: usize,
    nth: usize,
    max_len: usize,
    data: &mut Dataset,
    renders: &mut Renders,
) -> Result<(Walk, Walked), LearnError> {
    let task = task_of(tasks, t)?;
    let mut known = Known::of(data);
    let init = initial_state(env, renders, task)?;
    let options = ground_skills(env, &init);
    let mut skills = Vec::new();
    let walked = run_walk(env, task, t, max_len, init, data, renders, &mut |state, step, outcome| match outcome {
        None => known.choose(&options, &state.fingerprint(), (t, nth, step)),
        Some((skill, fp, ok)) => {
            known.record(fp, skill.clone(), ok);
            skills.push(skill.clone());
            None
        }
    })?;
    Ok((Walk { task: t, skills }, walked))
}

/// Replays a recorded walk (resuming a run): the same data as taking it gave.
pub fn replay_walk(
    env: &dyn Environment,
    tasks: &[Task],
    walk: &Walk,
    data: &mut Dataset,
    renders: &mut Renders,
) -> Result<Walked, LearnError> {
    let task = task_of(tasks, walk.task)?;
    let init = initial_state(env, renders, task)?;
    let mut next = walk.skills.iter();
    run_walk(env, task, walk.task, walk.skills.len(), init, data, renders, &mut |_, _, outcome| match outcome {
        None => next.next().cloned(),
        Some(_) => None,
    })
}

fn task_of(tasks: &[Task], t: usize) -> Result<&Task, LearnError> {
    // A checkpoint's task index is input: one out of range is an error, not a panic.
    tasks.get(t).ok_or_else(|| LearnError::Model(format!("walk from unknown training task {t}")))
}

/// What a step of a walk tells its driver: the skill run, the fingerprint of the state it
/// ran in, and whether it succeeded.
type StepOutcome<'a> = Option<(&'a GroundSkill, [u8; 32], bool)>;

/// Runs a walk from `init` and records it. `drive(state, step, None)` names the next skill
/// (`None` ends the walk); `drive(state, step, Some(outcome))` is told what it did.
#[allow(clippy::too_many_arguments)]
fn run_walk(
    env: &dyn Environment,
    task: &Task,
    t: usize,
    max_len: usize,
    init: State,
    data: &mut Dataset,
    renders: &mut Renders,
    drive: &mut dyn FnMut(&State, usize, StepOutcome<'_>) -> Option<GroundSkill>,
) -> Result<Walked, LearnError> {
    let max_len = max_len.min(env.max_skill_calls().unwrap_or(usize::MAX));
    let mut cur = init;
    let mut cur_ix = data.add_state(&cur);
    let mut out = Walked::default();
    // The walk's successful steps with its loops cut out. A loop is a return to a state of the
    // same dataset key (what perception can tell apart, history included), so what is left is
    // a chain of recorded transitions; a state reached again along another path is another key.
    let mut traj = Trajectory { task: t, states: vec![cur_ix], skills: Vec::new() };
    for step in 0..max_len {
        if env.goal_holds(&cur, &task.goal) {
            out.reached_goal = true;
            break;
        }
        let Some(skill) = drive(&cur, step, None) else { break };
        out.interactions += 1;
        let fp = cur.fingerprint();
        match env.execute(&cur, &skill)? {
            SkillOutcome::Success(next) => {
                let next = successor(env, renders, &cur, &skill, &next)?;
                let next_ix = data.add_state(&next);
                data.add_transition(Transition { before: cur_ix, skill: skill.clone(), after: next_ix });
                drive(&cur, step, Some((&skill, fp, true)));
                match traj.states.iter().position(|&s| s == next_ix) {
                    Some(k) => {
                        traj.states.truncate(k + 1);
                        traj.skills.truncate(k);
                    }
                    None => {
                        traj.states.push(next_ix);
                        traj.skills.push(skill);
                    }
                }
                (cur, cur_ix) = (next, next_ix);
            }
            SkillOutcome::Failure { .. } => {
                data.add_failure(Failure { state: cur_ix, skill: skill.clone() });
                drive(&cur, step, Some((&skill, fp, false)));
            }
        }
    }
    // A walk that ran its last step has not looked at the state it reached.
    if !out.reached_goal && out.interactions == max_len {
        out.reached_goal = env.goal_holds(&cur, &task.goal);
    }
    if out.reached_goal {
        data.add_demo(traj);
    } else {
        data.add_prefix(traj);
    }
    Ok(out)
}

/// Every ground skill of the world over `state`'s objects (distinct objects per skill, in
/// skill and object order), at most [`MAX_GROUND_SKILLS`] shared equally by the skills.
pub fn ground_skills(env: &dyn Environment, state: &State) -> Vec<GroundSkill> {
    let skills = env.skills();
    let share = MAX_GROUND_SKILLS / skills.len().max(1);
    let mut out = Vec::new();
    for spec in skills {
        let per_param: Vec<Vec<ObjectId>> = spec.params.iter().map(|&ty| objects_of(state, ty)).collect();
        let mut args: Vec<ObjectId> = Vec::with_capacity(per_param.len());
        let mut mine = Vec::new();
        extend(&spec.name, &per_param, &mut args, &mut mine, share);
        out.extend(mine);
    }
    out
}

fn extend(name: &str, per_param: &[Vec<ObjectId>], args: &mut Vec<ObjectId>, out: &mut Vec<GroundSkill>, max: usize) {
    if out.len() >= max {
        return;
    }
    let Some(choices) = per_param.get(args.len()) else {
        out.push(GroundSkill::new(name, args));
        return;
    };
    for &o in choices {
        if !args.contains(&o) {
            args.push(o);
            extend(name, per_param, args, out, max);
            args.pop();
        }
    }
}

/// What the robot has tried, by physical state (fingerprint) and skill: a walk tells a
/// state it reached again along another path from the one it saw.
struct Known {
    ok: BTreeSet<([u8; 32], GroundSkill)>,
    failed: BTreeSet<([u8; 32], GroundSkill)>,
}

impl Known {
    fn of(data: &Dataset) -> Self {
        let fp = |s: StateIx| data.state(s).fingerprint();
        Known {
            ok: data.transitions().map(|t| (fp(t.before), t.skill.clone())).collect(),
            failed: data.failures().map(|f| (fp(f.state), f.skill.clone())).collect(),
        }
    }

    fn tried(&self, fp: &[u8; 32], skill: &GroundSkill) -> bool {
        let key = (*fp, skill.clone());
        self.ok.contains(&key) || self.failed.contains(&key)
    }

    fn succeeded(&self, fp: &[u8; 32], skill: &GroundSkill) -> bool {
        self.ok.contains(&(*fp, skill.clone()))
    }

    /// The next skill in the state `fp` among `options`: an untried one if there is one,
    /// else one known to succeed there (`None`: every option fails there); `at` (task, walk,
    /// step) varies the choice.
    fn choose(&self, options: &[GroundSkill], fp: &[u8; 32], at: (usize, usize, usize)) -> Option<GroundSkill> {
        let untried: Vec<&GroundSkill> = options.iter().filter(|k| !self.tried(fp, k)).collect();
        let pool =
            if untried.is_empty() { options.iter().filter(|k| self.succeeded(fp, k)).collect() } else { untried };
        (!pool.is_empty()).then(|| pool[pick_index(fp, at, pool.len())].clone())
    }

    fn record(&mut self, fp: [u8; 32], skill: GroundSkill, ok: bool) {
        if ok {
            self.ok.insert((fp, skill))
        } else {
            self.failed.insert((fp, skill))
        };
    }
}

/// A pseudo-random index below `n` from the state, task, walk and step (splitmix64's
/// finaliser over their mix): deterministic, and different for each walk of a task.
fn pick_index(fp: &[u8; 32], (task, nth, step): (usize, usize, usize), n: usize) -> usize {
    let head = u64::from_le_bytes(fp[..8].try_into().expect("eight bytes"));
    let mut z = head
        ^ (task as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (nth as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (step as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z % n as u64) as usize
}

#[cfg(test)]
#[path = "walk_tests.rs"]
mod tests;
