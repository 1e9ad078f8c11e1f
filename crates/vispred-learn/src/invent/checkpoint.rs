//! What a learning run records: the learning curve ([`Iteration`]) and the [`Checkpoint`] a
//! resumed run replays (the plans and probes each exploration executed, in a wire form of
//! names and object ids).

use serde::{Deserialize, Serialize};
use vispred_core::{GroundSkill, ObjectId};

use crate::probe::Probe;
use crate::walk::Walk;

/// One line of the learning curve.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Iteration {
    pub iteration: usize,
    /// Candidates in the pool, and those eligible (valid, distinct, informative).
    pub candidates: usize,
    pub eligible: usize,
    /// Whether candidates were proposed this iteration, and by which strategy.
    pub proposed: bool,
    pub strategy: Option<String>,
    pub score_kind: Option<String>,
    pub score: Option<f64>,
    pub score_evals: usize,
    /// The selected predicates (given ones included) and the HLAs learned.
    pub selected: Vec<String>,
    pub hlas: usize,
    /// Solve rate ρ and failed plans ν of the exploration that ended the iteration (ν
    /// counts failed probes too: each is a prediction of the model that failed).
    pub solve_rate: f64,
    pub failed_plans: usize,
    /// Probes of dropped preconditions run by that exploration, and those that failed.
    #[serde(default)]
    pub probes: usize,
    #[serde(default)]
    pub failed_probes: usize,
    /// Skills executed in training so far.
    pub interactions: usize,
    pub states: usize,
    pub transitions: usize,
    pub failures: usize,
    pub wall_s: f64,
}

/// A ground skill as it is written in a checkpoint: its name and its objects' ids.
pub type WireSkill = (String, Vec<u32>);

/// The plans of one exploration, per task.
pub type WirePlans = Vec<Vec<Vec<WireSkill>>>;

/// A probe as it is written in a checkpoint: its task, the skills replayed, the skill tried.
pub type WireProbe = (usize, Vec<WireSkill>, WireSkill);

/// A walk as it is written in a checkpoint: its task and the skills it tried.
pub type WireWalk = (usize, Vec<WireSkill>);

/// What a run recorded so that it can be resumed: per finished iteration, the decisions made
/// (whether it proposed, with which strategy), and the plans exploration executed.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    /// Plans executed by each exploration (index 0: before learning), per task.
    pub explorations: Vec<WirePlans>,
    /// Per exploration, the tasks explored with the relaxed model.
    #[serde(default)]
    pub relaxed: Vec<Vec<usize>>,
    /// Per exploration, the probes run after its plans.
    #[serde(default)]
    pub probes: Vec<Vec<WireProbe>>,
    /// Per exploration, the tests of blocking preconditions run after its plans (before the
    /// probes), and whether untested ones were left.
    #[serde(default)]
    pub blocker_tests: Vec<Vec<WireProbe>>,
    #[serde(default)]
    pub blockers_left: Vec<bool>,
    /// Per exploration, the walks taken after the blocker tests (before the probes).
    #[serde(default)]
    pub walks: Vec<Vec<WireWalk>>,
    /// The learning curve: one line per finished iteration.
    pub curve: Vec<Iteration>,
    pub done: bool,
}

impl Checkpoint {
    /// The plans of exploration `i` (0: before learning), per task.
    pub fn plans(&self, i: usize) -> Option<Vec<Vec<Vec<GroundSkill>>>> {
        self.explorations.get(i).map(|e| from_wire(e))
    }

    /// Records a finished exploration.
    pub(super) fn record_exploration(&mut self, e: Recorded<'_>) {
        self.explorations.push(to_wire(e.plans));
        self.relaxed.push(e.relaxed.to_vec());
        self.probes.push(e.probes.iter().map(probe_to_wire).collect());
        self.blocker_tests.push(e.tests.iter().map(probe_to_wire).collect());
        self.blockers_left.push(e.blockers_left);
        self.walks.push(e.walks.iter().map(walk_to_wire).collect());
    }

    /// How many walks each of `tasks` training tasks took in the explorations recorded (a
    /// task index out of range, which only a damaged checkpoint has, counts for none).
    pub(super) fn walks_per_task(&self, tasks: usize) -> Vec<usize> {
        let mut n = vec![0; tasks];
        for (t, _) in self.walks.iter().flatten() {
            if let Some(k) = n.get_mut(*t) {
                *k += 1;
            }
        }
        n
    }
}

/// A finished exploration, as recorded and replayed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Recorded<'a> {
    /// Its plans, per task.
    pub plans: &'a [Vec<Vec<GroundSkill>>],
    /// The tasks explored with the relaxed model.
    pub relaxed: &'a [usize],
    /// The tests of blocking preconditions run after the plans, and whether untested ones
    /// were left.
    pub tests: &'a [Probe],
    pub blockers_left: bool,
    /// The probes run after the tests and the walks.
    pub probes: &'a [Probe],
    /// The walks taken after the tests.
    pub walks: &'a [Walk],
}

/// A checkpoint's explorations decoded, to replay them in order.
#[derive(Default)]
pub(super) struct Replay {
    plans: Vec<Vec<Vec<Vec<GroundSkill>>>>,
    relaxed: Vec<Vec<usize>>,
    probes: Vec<Vec<Probe>>,
    tests: Vec<Vec<Probe>>,
    blockers_left: Vec<bool>,
    walks: Vec<Vec<Walk>>,
}

impl Replay {
    pub fn of(checkpoint: Option<&Checkpoint>) -> Self {
        let Some(c) = checkpoint else { return Replay::default() };
        Replay {
            plans: c.explorations.iter().map(|e| from_wire(e)).collect(),
            relaxed: c.relaxed.clone(),
            probes: c.probes.iter().map(|p| p.iter().map(probe_from_wire).collect()).collect(),
            tests: c.blocker_tests.iter().map(|p| p.iter().map(probe_from_wire).collect()).collect(),
            blockers_left: c.blockers_left.clone(),
            walks: c.walks.iter().map(|w| w.iter().map(walk_from_wire).collect()).collect(),
        }
    }

    /// Exploration `i` (0: before learning), if it was recorded.
    pub fn at(&self, i: usize) -> Option<Recorded<'_>> {
        self.plans.get(i).map(|plans| Recorded {
            plans,
            relaxed: self.relaxed.get(i).map_or(&[][..], |r| &r[..]),
            probes: self.probes.get(i).map_or(&[][..], |r| &r[..]),
            tests: self.tests.get(i).map_or(&[][..], |r| &r[..]),
            blockers_left: self.blockers_left.get(i).copied().unwrap_or(false),
            walks: self.walks.get(i).map_or(&[][..], |r| &r[..]),
        })
    }
}

fn skill_to_wire(s: &GroundSkill) -> WireSkill {
    (s.name.clone(), s.args.iter().map(|o| o.0).collect())
}

fn skill_from_wire((n, a): &WireSkill) -> GroundSkill {
    GroundSkill::new(n.clone(), &a.iter().map(|&o| ObjectId(o)).collect::<Vec<_>>())
}

fn to_wire(plans: &[Vec<Vec<GroundSkill>>]) -> WirePlans {
    plans.iter().map(|t| t.iter().map(|p| p.iter().map(skill_to_wire).collect()).collect()).collect()
}

fn from_wire(plans: &[Vec<Vec<WireSkill>>]) -> Vec<Vec<Vec<GroundSkill>>> {
    plans.iter().map(|t| t.iter().map(|p| p.iter().map(skill_from_wire).collect()).collect()).collect()
}

fn probe_to_wire(p: &Probe) -> WireProbe {
    (p.task, p.prefix.iter().map(skill_to_wire).collect(), skill_to_wire(&p.skill))
}

fn probe_from_wire((task, prefix, skill): &WireProbe) -> Probe {
    Probe { task: *task, prefix: prefix.iter().map(skill_from_wire).collect(), skill: skill_from_wire(skill) }
}

fn walk_to_wire(w: &Walk) -> WireWalk {
    (w.task, w.skills.iter().map(skill_to_wire).collect())
}

fn walk_from_wire((task, skills): &WireWalk) -> Walk {
    Walk { task: *task, skills: skills.iter().map(skill_from_wire).collect() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn skill(name: &str, args: &[u32]) -> GroundSkill {
        GroundSkill::new(name.to_string(), &args.iter().map(|&o| ObjectId(o)).collect::<Vec<_>>())
    }

    #[test]
    fn explorations_replay_as_recorded() {
        let plans = vec![vec![vec![skill("Pick", &[1]), skill("Place", &[1, 2])]], vec![]];
        let probe = Probe { task: 0, prefix: vec![skill("Pick", &[1])], skill: skill("Place", &[1, 3]) };
        let mut c = Checkpoint::default();
        let test = Probe { task: 0, prefix: vec![], skill: skill("Pick", &[2]) };
        let (probes, tests) = (std::slice::from_ref(&probe), std::slice::from_ref(&test));
        let walk = Walk { task: 0, skills: vec![skill("Pick", &[2]), skill("Pick", &[1])] };
        let walks = std::slice::from_ref(&walk);
        c.record_exploration(Recorded { plans: &plans, relaxed: &[1], tests, blockers_left: true, probes, walks });
        let none = Recorded { plans: &[], relaxed: &[], tests: &[], blockers_left: false, probes: &[], walks: &[] };
        c.record_exploration(none);
        let json = serde_json::to_string(&c).unwrap();
        let back: Checkpoint = serde_json::from_str(&json).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.plans(0), Some(plans.clone()));
        let replay = Replay::of(Some(&back));
        let first = replay.at(0).expect("recorded");
        assert_eq!((first.plans, first.relaxed, first.probes), (&plans[..], &[1][..], &[probe][..]));
        assert_eq!((first.tests, first.blockers_left), (&[test][..], true));
        assert_eq!(first.walks, &[walk][..]);
        assert_eq!(back.walks_per_task(2), vec![1, 0]);
        assert!(replay.at(1).is_some_and(|r| r.plans.is_empty() && r.probes.is_empty()));
        assert!(replay.at(2).is_none());
        assert!(Replay::of(None).at(0).is_none());
    }

    #[test]
    fn old_checkpoints_without_probes_read() {
        let c: Checkpoint =
            serde_json::from_str(r#"{"explorations":[[[[["Pick",[1]]]]]],"curve":[],"done":false}"#).unwrap();
        let replay = Replay::of(Some(&c));
        let r = replay.at(0).unwrap();
        assert_eq!(r.plans, &[vec![vec![skill("Pick", &[1])]]][..]);
        assert!(r.relaxed.is_empty() && r.probes.is_empty() && r.tests.is_empty() && !r.blockers_left);
        assert!(r.walks.is_empty());
    }
}
