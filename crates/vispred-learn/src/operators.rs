//! From data and a predicate set to HLAs: segments of the learning trajectories abstracted
//! with the set, clustered, and given preconditions by intersection (cheap, used inside
//! predicate scoring) or by the optimistic learner (the final step, docs/design.md §6.4).

use std::sync::Arc;

use vispred_core::{FxHashMap, GroundAtom, GroundSkill, ObjectId, PredicateKind, State, TypeId};

use crate::candidate::{CandId, Pool};
use crate::data::{Dataset, StateIx};
use crate::hla::{
    Cluster, LAtom, LearnedHla, Negative, PreSearch, Segment, cluster_and_intersect, learn_preconditions_keeping,
};
use crate::truth::Truths;

/// Which precondition learner makes the final HLAs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FinalLearner {
    /// The optimistic learner (ours).
    Optimistic(PreSearch),
    /// Intersection preconditions (the "Ablate op." baseline).
    Intersection,
}

/// Which segments HLAs are learned from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentSource {
    /// The learning trajectories: shortest satisficing ones, or failed plans' prefixes when
    /// nothing was solved (the reference's `trajs`).
    Trajectories,
    /// Every positive transition recorded (a skill that ran is evidence of what it does,
    /// whether or not its plan reached the goal).
    Transitions,
}

/// Atoms of a predicate set on the dataset's states, computed on demand, and the atoms
/// perception was unsure of.
pub struct Abstracted<'a> {
    truths: &'a Truths,
    set: Vec<CandId>,
    atoms: FxHashMap<StateIx, std::sync::Arc<[GroundAtom]>>,
    /// Whether any answer was unsure.
    unsure: bool,
}

impl<'a> Abstracted<'a> {
    pub fn new(truths: &'a Truths, set: &[CandId]) -> Self {
        Abstracted { truths, set: set.to_vec(), atoms: FxHashMap::default(), unsure: truths.any_unsure() }
    }

    /// The unsure atoms of state `s`, sorted.
    fn unsure_of(&self, s: StateIx) -> Vec<GroundAtom> {
        if self.unsure { self.truths.state_unsure(&self.set, s) } else { Vec::new() }
    }

    pub fn set(&self) -> &[CandId] {
        &self.set
    }

    /// The sorted atoms of the set in state `s`.
    pub fn of(&mut self, s: StateIx) -> &[GroundAtom] {
        self.shared(s)
    }

    /// The same atoms, as a shared list.
    fn shared(&mut self, s: StateIx) -> &std::sync::Arc<[GroundAtom]> {
        let (truths, set) = (self.truths, &self.set);
        self.atoms.entry(s).or_insert_with(|| truths.shared_state_atoms(set, s))
    }

    /// The atoms of two states at once (each computed if needed), the first shared.
    fn pair(&mut self, a: StateIx, b: StateIx) -> (std::sync::Arc<[GroundAtom]>, &[GroundAtom]) {
        let first = self.shared(a).clone();
        (first, self.shared(b))
    }
}

/// The objects of `state` of type `t` (subtypes included).
pub fn objects_of(state: &State, t: TypeId) -> Vec<ObjectId> {
    state.objects.of_type(&state.types, t)
}

/// The segments `source` names.
pub fn learning_segments(data: &Dataset, source: SegmentSource, abs: &mut Abstracted<'_>, pool: &Pool) -> Vec<Segment> {
    segments_of(&learning_steps(data, source), abs, pool)
}

/// The (state before, skill, state after) steps `source` names, in a fixed order.
pub fn learning_steps(data: &Dataset, source: SegmentSource) -> Vec<Step> {
    match source {
        SegmentSource::Trajectories => data
            .learning_trajectories()
            .iter()
            .flat_map(|t| t.skills.iter().enumerate().map(|(i, k)| (t.states[i], Arc::new(k.clone()), t.states[i + 1])))
            .collect(),
        SegmentSource::Transitions => {
            data.transitions().map(|t| (t.before, Arc::new(t.skill.clone()), t.after)).collect()
        }
    }
}

/// A step HLAs are learned from: the state before, the skill, the state after.
pub type Step = (StateIx, Arc<GroundSkill>, StateIx);

/// One segment per step: the set's atoms before, and what the skill added and deleted.
pub fn segments_of<'s>(
    steps: impl IntoIterator<Item = &'s Step>,
    abs: &mut Abstracted<'_>,
    pool: &Pool,
) -> Vec<Segment> {
    let derived = |a: &GroundAtom| pool.table().pred(a.pred).kind == PredicateKind::Derived;
    let mut out = Vec::new();
    for (s0, skill, s1) in steps {
        let (init, fin) = abs.pair(*s0, *s1);
        let (mut add, mut del) = (Vec::new(), Vec::new());
        // Both lists are sorted: one merge finds what only one of them has.
        let (mut i, mut j) = (0, 0);
        while i < init.len() || j < fin.len() {
            match (init.get(i), fin.get(j)) {
                (Some(a), Some(b)) if a == b => (i, j) = (i + 1, j + 1),
                (Some(a), Some(b)) if a < b => {
                    del.push(*a);
                    i += 1;
                }
                (Some(_), Some(b)) | (None, Some(b)) => {
                    add.push(*b);
                    j += 1;
                }
                (Some(a), None) => {
                    del.push(*a);
                    i += 1;
                }
                (None, None) => unreachable!("the loop stops when both are done"),
            }
        }
        // Derived atoms never appear in effects: the planner recomputes them.
        add.retain(|a| !derived(a));
        del.retain(|a| !derived(a));
        // An atom unsure before or after is not known to have changed, and one unsure before
        // may have held.
        let unsure = if abs.unsure {
            let before = abs.unsure_of(*s0);
            let after = abs.unsure_of(*s1);
            let known = |a: &GroundAtom| before.binary_search(a).is_err() && after.binary_search(a).is_err();
            add.retain(known);
            del.retain(known);
            before
        } else {
            Vec::new()
        };
        out.push(Segment { skill: skill.clone(), init, add, del, state: *s0, unsure });
    }
    out
}

/// Clusters with intersection preconditions for the set.
pub fn clusters(data: &Dataset, segs: &[Segment]) -> Vec<Cluster> {
    cluster_and_intersect(segs, &|i, o| data.state(segs[i].state).objects.object(o).ty)
}

/// A state where a skill ran (`positive`) or failed.
#[derive(Clone, Debug)]
pub struct Record {
    pub state: StateIx,
    pub skill: GroundSkill,
    pub positive: bool,
}

/// Every positive and negative record of the dataset, in a fixed order.
pub fn records(data: &Dataset) -> Vec<Record> {
    let mut out: Vec<Record> =
        data.transitions().map(|t| Record { state: t.before, skill: t.skill.clone(), positive: true }).collect();
    out.extend(data.failures().map(|f| Record { state: f.state, skill: f.skill.clone(), positive: false }));
    out
}

/// Whether some HLA of the record's skill accepts it.
pub fn accepts(hlas: &[&LearnedHla], rec: &Record, state: &State, atoms: &[GroundAtom]) -> bool {
    let objects = |t: TypeId| objects_of(state, t);
    let holds = |a: &GroundAtom| atoms.binary_search(a).is_ok();
    hlas.iter().filter(|h| h.skill == rec.skill.name).any(|h| h.applicable(&rec.skill.args, &objects, &holds))
}

/// A negative for precondition learning: the state, its atoms and the skill's objects.
type NegativeDatum = (StateIx, Vec<GroundAtom>, Vec<ObjectId>);

/// A cluster's HLA with intersection preconditions, and what its positives looked like: per
/// member, the lifted atoms over the member's objects (sorted, distinct).
#[derive(Clone, Debug, PartialEq)]
pub struct Intersected {
    pub hla: LearnedHla,
    pub contexts: Vec<Vec<LAtom>>,
    /// How many positive segments the cluster has (more than `contexts` when some look alike).
    pub segments: usize,
}

impl Intersected {
    fn of(c: &Cluster, segs: &[Segment]) -> Self {
        let mut contexts: Vec<Vec<LAtom>> =
            c.members.iter().map(|(s, b)| crate::hla::cluster::lift_bound(segs[*s].init.iter(), b)).collect();
        contexts.sort();
        contexts.dedup();
        Intersected { hla: c.hla.clone(), contexts, segments: c.members.len() }
    }
}

/// Whether precondition `q` of old HLA `old` says what atom `a` of new HLA `new` says: the
/// same predicate, each skill argument in the same place, other variables free.
fn corresponds(q: &LAtom, old: &LearnedHla, a: &LAtom, new: &LearnedHla) -> bool {
    q.pred == a.pred
        && q.args.len() == a.args.len()
        && q.args.iter().zip(a.args.iter()).all(|(&x, &y)| {
            match (old.skill_args.iter().position(|&v| v == x), new.skill_args.iter().position(|&v| v == y)) {
                (Some(i), Some(j)) => i == j,
                (None, None) => true,
                _ => false,
            }
        })
}

/// What the final HLAs of a set are learned from.
#[derive(Clone, Copy)]
pub struct HlaInputs<'a> {
    pub data: &'a Dataset,
    pub truths: &'a Truths,
    pub pool: &'a Pool,
    /// The set, dependencies included (sorted).
    pub set: &'a [CandId],
    pub learner: FinalLearner,
    /// The optimistic learner's weight of the preconditions' number.
    pub alpha: f64,
    pub source: SegmentSource,
    /// The current HLAs: skills without data keep theirs.
    pub previous: &'a [LearnedHla],
    /// Skills whose preconditions in `previous` are kept (their HLAs classify every record right).
    pub conservative: &'a [String],
}

/// The final HLAs of a set: clusters of the learning trajectories, preconditions by the
/// learner; for the skills in `conservative`, the preconditions the `previous` HLAs had are
/// kept. Skills without data keep the HLAs of `previous` (docs/design.md §6.4), appended last.
///
/// Also returns the clusters' intersection HLAs: the `k`-th is the one the `k`-th final HLA
/// was learned from (what probing compares them with).
pub fn learn_hlas(inputs: &HlaInputs<'_>) -> (Vec<LearnedHla>, Vec<Intersected>) {
    let HlaInputs { data, truths, pool, set, .. } = *inputs;
    let mut abs = Abstracted::new(truths, set);
    let segs = learning_segments(data, inputs.source, &mut abs, pool);
    let clusters = clusters(data, &segs);
    let intersection: Vec<Intersected> = clusters.iter().map(|c| Intersected::of(c, &segs)).collect();
    let mut out: Vec<LearnedHla> = clusters.iter().map(|c| c.hla.clone()).collect();
    if let FinalLearner::Optimistic(search) = inputs.learner {
        let learning = Optimistic { inputs, segs: &segs, clusters: &clusters, search };
        let negatives = learning.negative_data(&mut abs);
        for (h, pre) in out.iter_mut().zip(learning.preconditions(&negatives)) {
            h.pre = pre;
        }
    }
    for p in inputs.previous {
        if !out.iter().any(|h| h.skill == p.skill) {
            out.push(p.clone());
        }
    }
    (out, intersection)
}

/// The optimistic learner's pass over one set's clusters.
struct Optimistic<'a, 'b> {
    inputs: &'b HlaInputs<'a>,
    segs: &'b [Segment],
    clusters: &'b [Cluster],
    search: PreSearch,
}

impl Optimistic<'_, '_> {
    /// Negatives per cluster: failures of its skill, and the other clusters' segments of it.
    fn negative_data(&self, abs: &mut Abstracted<'_>) -> Vec<Vec<NegativeDatum>> {
        let (clusters, segs) = (self.clusters, self.segs);
        clusters
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let mut v: Vec<NegativeDatum> = Vec::new();
                for f in self.inputs.data.failures().filter(|f| f.skill.name == c.hla.skill) {
                    v.push((f.state, abs.of(f.state).to_vec(), f.skill.args.clone()));
                }
                // A sibling's segment this HLA would predict right is no evidence against
                // applying it there (docs/design.md §6.3).
                for (j, other) in clusters.iter().enumerate() {
                    if j != k && other.hla.skill == c.hla.skill {
                        for (s, _) in other.members.iter().filter(|(s, _)| !c.hla.predicts(&segs[*s])) {
                            v.push((segs[*s].state, segs[*s].init.to_vec(), segs[*s].skill.args.clone()));
                        }
                    }
                }
                v
            })
            .collect()
    }

    /// Cluster `k`'s preconditions, keeping whatever `keep` says must stay.
    fn learn(&self, k: usize, negative_data: &[NegativeDatum], keep: &dyn Fn(&LAtom) -> bool) -> Vec<LAtom> {
        let (c, segs, data) = (&self.clusters[k], self.segs, self.inputs.data);
        let positives: Vec<(&[GroundAtom], &[ObjectId])> =
            c.members.iter().map(|(s, b)| (&segs[*s].init[..], &b[..])).collect();
        let object_lists: Vec<Box<dyn Fn(TypeId) -> Vec<ObjectId> + '_>> = negative_data
            .iter()
            .map(|(s, _, _)| {
                let st = data.state(*s);
                Box::new(move |t: TypeId| objects_of(st, t)) as Box<dyn Fn(TypeId) -> Vec<ObjectId>>
            })
            .collect();
        let negatives: Vec<Negative<'_>> = negative_data
            .iter()
            .zip(&object_lists)
            .map(|((_, atoms, args), objs)| Negative { atoms, skill_args: args, objects_of: objs.as_ref() })
            .collect();
        learn_preconditions_keeping(&c.hla, &positives, &negatives, self.inputs.alpha, self.search, keep)
    }

    /// Whether `a` of `h` says what a precondition of a previous HLA of a conservative skill says.
    fn inherited(&self, h: &LearnedHla, a: &LAtom) -> bool {
        let HlaInputs { previous, conservative, .. } = *self.inputs;
        conservative.contains(&h.skill)
            && previous.iter().filter(|p| p.skill == h.skill).any(|p| p.pre.iter().any(|q| corresponds(q, p, a, h)))
    }

    /// Every cluster's preconditions, in two passes: what one HLA of a skill needs about the
    /// skill's arguments, its siblings keep too. Whether a skill can run is a property of the
    /// skill, and a sibling whose data happens to lack the failure that shows it would
    /// otherwise drop it.
    fn preconditions(&self, negatives: &[Vec<NegativeDatum>]) -> Vec<Vec<LAtom>> {
        let clusters = self.clusters;
        let first: Vec<Vec<LAtom>> = (0..clusters.len())
            .map(|k| self.learn(k, &negatives[k], &|a| self.inherited(&clusters[k].hla, a)))
            .collect();
        (0..clusters.len())
            .map(|k| {
                let h = &clusters[k].hla;
                let shared = |a: &LAtom| {
                    clusters.iter().enumerate().any(|(j, other)| {
                        j != k
                            && other.hla.skill == h.skill
                            && first[j].iter().any(|q| corresponds(q, &other.hla, a, h))
                    })
                };
                let pre = self.learn(k, &negatives[k], &|a| self.inherited(h, a) || shared(a));
                tracing::debug!(
                    skill = %h.skill,
                    positives = clusters[k].members.len(),
                    negatives = negatives[k].len(),
                    first_pass = first[k].len(),
                    kept = pre.len(),
                    of = h.pre.len(),
                    "final preconditions"
                );
                pre
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{IS_OPEN, Kit, UNLOCKED, gate_records};

    /// The gate records with `Closed` (the gate is not open), which every Open and Unlock,
    /// run or failed, found true: the set Ψ0 ∪ {Unlocked, Closed}.
    fn with_closed() -> (Kit, Vec<CandId>) {
        let mut kit = gate_records();
        let closed = kit.threshold("Closed", "open", false, 0.5);
        kit.update();
        (kit, vec![IS_OPEN, UNLOCKED, closed])
    }

    fn inputs<'a>(kit: &'a Kit, set: &'a [CandId], learner: FinalLearner) -> HlaInputs<'a> {
        HlaInputs {
            data: &kit.data,
            truths: &kit.truths,
            pool: &kit.pool,
            set,
            learner,
            alpha: 1e-4,
            source: SegmentSource::Transitions,
            previous: &[],
            conservative: &[],
        }
    }

    fn described(kit: &Kit, hlas: &[LearnedHla]) -> Vec<String> {
        hlas.iter().map(|h| h.describe(kit.pool.table(), kit.pool.types())).collect()
    }

    const OPEN_INTERSECTED: &str =
        "Open(?r0, ?g1): pre [Unlocked(?g1), Closed(?g1)] add [IsOpen(?g1)] del [Closed(?g1)]";
    const UNLOCK_INTERSECTED: &str = "Unlock(?r0, ?g1): pre [Closed(?g1)] add [Unlocked(?g1)] del []";

    /// Intersection keeps what every positive had; the optimistic learner drops `Closed`,
    /// which no failure needs (the failed Opens and Unlock had closed gates too), and keeps
    /// `Unlocked`, which the failed Opens lacked.
    #[test]
    fn the_optimistic_learner_drops_what_no_failure_needs_and_keeps_what_one_does() {
        let (kit, set) = with_closed();
        let (hlas, ix) = learn_hlas(&inputs(&kit, &set, FinalLearner::Intersection));
        assert_eq!(described(&kit, &hlas), [OPEN_INTERSECTED, UNLOCK_INTERSECTED]);
        assert_eq!(ix.iter().map(|i| i.hla.clone()).collect::<Vec<_>>(), hlas);
        let (hlas, ix) = learn_hlas(&inputs(&kit, &set, FinalLearner::Optimistic(PreSearch::default())));
        assert_eq!(
            described(&kit, &hlas),
            [
                "Open(?r0, ?g1): pre [Unlocked(?g1)] add [IsOpen(?g1)] del [Closed(?g1)]",
                "Unlock(?r0, ?g1): pre [] add [Unlocked(?g1)] del []",
            ]
        );
        assert_eq!(
            described(&kit, &ix.iter().map(|i| i.hla.clone()).collect::<Vec<_>>()),
            [OPEN_INTERSECTED, UNLOCK_INTERSECTED]
        );
        // Open's three positives looked alike over the skill's objects: one context.
        let lifted = |c: CandId| LAtom { pred: Pool::pred_id(c), args: vec![1].into() };
        assert_eq!((ix[0].segments, ix[0].contexts.clone()), (3, vec![vec![lifted(UNLOCKED), lifted(set[2])]]));
        assert_eq!((ix[1].segments, ix[1].contexts.clone()), (1, vec![vec![lifted(set[2])]]));
    }

    /// A conservative skill keeps the preconditions its previous HLA had; a skill without
    /// data keeps its previous HLA, appended last; a previous HLA of a skill with data goes.
    #[test]
    fn previous_hlas_stand_for_skills_without_data_and_conservative_skills_keep_theirs() {
        let (kit, set) = with_closed();
        let (old, _) = learn_hlas(&inputs(&kit, &set, FinalLearner::Intersection));
        let mut paint = old[0].clone();
        paint.skill = "Paint".into();
        let previous = vec![old[0].clone(), old[1].clone(), paint.clone()];
        let conservative = vec!["Unlock".to_string()];
        let learner = FinalLearner::Optimistic(PreSearch::default());
        let (hlas, ix) =
            learn_hlas(&HlaInputs { previous: &previous, conservative: &conservative, ..inputs(&kit, &set, learner) });
        assert_eq!(hlas.len(), 3);
        assert_eq!(ix.len(), 2, "the inherited HLA was not learned");
        assert_eq!(hlas[2], paint);
        assert_eq!(described(&kit, &hlas[1..2]), [UNLOCK_INTERSECTED], "Unlock is conservative");
        assert_eq!(
            described(&kit, &hlas[..1]),
            ["Open(?r0, ?g1): pre [Unlocked(?g1)] add [IsOpen(?g1)] del [Closed(?g1)]"],
            "Open is learned afresh"
        );
    }

    /// The records of the data: transitions first, then failures, each with its skill.
    #[test]
    fn records_are_the_transitions_then_the_failures() {
        let kit = gate_records();
        let rs = records(&kit.data);
        let kinds: Vec<(bool, &str)> = rs.iter().map(|r| (r.positive, r.skill.name.as_str())).collect();
        assert_eq!(kinds.iter().filter(|k| k.0).count(), 4);
        assert!(kinds[..4].iter().all(|k| k.0) && kinds[4..].iter().all(|k| !k.0));
        assert_eq!(kinds.iter().filter(|k| k.1 == "Unlock").count(), 2);
    }
}
