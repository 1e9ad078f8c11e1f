//! What exploration collects (paper Alg. 1's D, docs/design.md §2): the states the robot saw, the skills
//! that ran from them (positive transitions), the (state, skill) pairs that failed, and per
//! training task the shortest satisficing trajectories and the successful prefixes of failed
//! plans. It is never reset: every iteration adds to it.
//!
//! States are kept once each, keyed by what perception can tell apart — the state's
//! fingerprint, the previous state's and the last action — so a state reached along two paths
//! keeps both contexts (the reference reused the first one it rendered).

use std::collections::BTreeSet;

use vispred_core::{FxHashMap, FxHashSet, GroundAtom, GroundSkill, State};

/// Index of a state in a [`Dataset`].
pub type StateIx = u32;

/// A skill that ran: the state before it, the ground skill, and the state it produced.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Transition {
    pub before: StateIx,
    pub skill: GroundSkill,
    pub after: StateIx,
}

/// A skill that failed in a state (or, for a plan that ran but missed its goal, its last
/// skill: the reference records that one as a negative too).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Failure {
    pub state: StateIx,
    pub skill: GroundSkill,
}

/// A run of skills from a task's initial state: `states[i]` is the state before `skills[i]`,
/// and the last state is where the run ended.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Trajectory {
    pub task: usize,
    pub states: Vec<StateIx>,
    pub skills: Vec<GroundSkill>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.skills.len()
    }

    pub fn is_empty(&self) -> bool {
        self.skills.is_empty()
    }
}

/// What was seen, by the robot, while exploring.
#[derive(Default)]
pub struct Dataset {
    states: Vec<State>,
    index: FxHashMap<[u8; 32], StateIx>,
    transitions: BTreeSet<Transition>,
    failures: BTreeSet<Failure>,
    /// Per task: the goal, the shortest satisficing trajectories, the successful prefixes of
    /// failed plans, and the plans already processed.
    tasks: Vec<TaskData>,
}

#[derive(Default, Clone)]
pub struct TaskData {
    pub goal: Vec<GroundAtom>,
    pub demos: Vec<Trajectory>,
    pub prefixes: Vec<Trajectory>,
    pub plans_seen: FxHashSet<Vec<GroundSkill>>,
}

impl Dataset {
    /// A dataset for tasks with these goals.
    pub fn new(goals: Vec<Vec<GroundAtom>>) -> Self {
        Dataset {
            tasks: goals.into_iter().map(|goal| TaskData { goal, ..TaskData::default() }).collect(),
            ..Default::default()
        }
    }

    /// The identity of a state for the dataset: features, the previous state and action.
    pub fn key(state: &State) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(&state.fingerprint());
        if let Some(hist) = &state.history {
            if let Some(prev) = &hist.prev {
                h.update(&prev.fingerprint());
            }
            if let Some(last) = hist.skills.last() {
                h.update(last.as_bytes());
            }
        }
        *h.finalize().as_bytes()
    }

    /// The index of `state`, adding it if it is new.
    pub fn add_state(&mut self, state: &State) -> StateIx {
        let key = Self::key(state);
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let i = self.states.len() as StateIx;
        self.states.push(state.clone());
        self.index.insert(key, i);
        i
    }

    pub fn lookup(&self, state: &State) -> Option<StateIx> {
        self.index.get(&Self::key(state)).copied()
    }

    pub fn state(&self, i: StateIx) -> &State {
        &self.states[i as usize]
    }

    pub fn states(&self) -> &[State] {
        &self.states
    }

    pub fn num_states(&self) -> usize {
        self.states.len()
    }

    /// Records a transition; `false` if it was known.
    pub fn add_transition(&mut self, t: Transition) -> bool {
        self.transitions.insert(t)
    }

    pub fn add_failure(&mut self, f: Failure) -> bool {
        self.failures.insert(f)
    }

    /// Positive transitions in a fixed order (by state index, then skill).
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.transitions.iter()
    }

    pub fn failures(&self) -> impl Iterator<Item = &Failure> {
        self.failures.iter()
    }

    pub fn num_transitions(&self) -> usize {
        self.transitions.len()
    }

    pub fn num_failures(&self) -> usize {
        self.failures.len()
    }

    pub fn tasks(&self) -> &[TaskData] {
        &self.tasks
    }

    pub fn task_mut(&mut self, task: usize) -> &mut TaskData {
        &mut self.tasks[task]
    }

    /// Keeps `traj` among task `traj.task`'s demonstrations if it is no longer than those
    /// kept (strictly shorter ones replace them).
    pub fn add_demo(&mut self, traj: Trajectory) {
        let demos = &mut self.tasks[traj.task].demos;
        match demos.first().map(Trajectory::len) {
            Some(n) if traj.len() > n => {}
            Some(n) if traj.len() < n => *demos = vec![traj],
            _ => {
                if !demos.contains(&traj) {
                    demos.push(traj);
                }
            }
        }
    }

    pub fn add_prefix(&mut self, traj: Trajectory) {
        let prefixes = &mut self.tasks[traj.task].prefixes;
        if !traj.is_empty() && !prefixes.contains(&traj) {
            prefixes.push(traj);
        }
    }

    /// The trajectories HLAs are learned from (docs/design.md §1): the shortest satisficing ones of
    /// every task, or — when no task has one — the successful prefixes of failed plans.
    pub fn learning_trajectories(&self) -> Vec<&Trajectory> {
        let demos: Vec<&Trajectory> = self.tasks.iter().flat_map(|t| &t.demos).collect();
        if !demos.is_empty() {
            return demos;
        }
        self.tasks.iter().flat_map(|t| &t.prefixes).collect()
    }

    /// Whether some task has a satisficing trajectory.
    pub fn any_solved(&self) -> bool {
        self.tasks.iter().any(|t| !t.demos.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(task: usize, n: usize) -> Trajectory {
        Trajectory {
            task,
            states: (0..=n as u32).collect(),
            skills: (0..n).map(|i| GroundSkill::new(format!("S{i}"), &[])).collect(),
        }
    }

    #[test]
    fn demos_keep_the_shortest_and_ties() {
        let mut d = Dataset::new(vec![vec![], vec![]]);
        d.add_demo(traj(0, 3));
        d.add_demo(traj(0, 4));
        assert_eq!(d.tasks()[0].demos.len(), 1);
        let mut other = traj(0, 3);
        other.skills[0].name = "T".into();
        d.add_demo(other);
        assert_eq!(d.tasks()[0].demos.len(), 2);
        d.add_demo(traj(0, 2));
        assert_eq!(d.tasks()[0].demos, vec![traj(0, 2)]);
        assert!(d.any_solved());
        assert_eq!(d.learning_trajectories().len(), 1);
    }

    #[test]
    fn prefixes_stand_in_when_nothing_was_solved() {
        let mut d = Dataset::new(vec![vec![]]);
        d.add_prefix(traj(0, 0));
        d.add_prefix(traj(0, 2));
        d.add_prefix(traj(0, 2));
        assert!(!d.any_solved());
        assert_eq!(d.learning_trajectories().len(), 1);
    }
}
