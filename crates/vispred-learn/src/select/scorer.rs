//! [`Scorer`]: the score of a predicate set on fixed data, with what makes scoring thousands
//! of sets fast (classes of alike states, cached liftings and acceptances).

use std::cmp::Ordering;
use std::rc::Rc;

use vispred_core::{FxHashMap, FxHashSet, GroundAtom, GroundSkill, ObjectId, PredicateKind, TypeId};

use super::expected::expected_nodes;
use super::{ScoreKind, SelectConfig};
use crate::candidate::{CandId, Pool, Template};
use crate::data::{Dataset, StateIx};
use crate::hla::cluster::{Effects, Lifted, cluster_lifted, intersect_with, lift_bound, lift_effects};
use crate::hla::{LAtom, LearnedHla};
use crate::operators::{Abstracted, Record, Step, learning_steps, objects_of, records};
use crate::truth::Truths;

/// What decides whether an HLA accepts a record: its skill, its variables' types, the
/// variables passed as skill arguments and its preconditions (not its effects).
#[derive(Clone, PartialEq, Eq, Hash)]
struct AcceptKey {
    skill: String,
    params: Vec<TypeId>,
    skill_args: Vec<u16>,
    pre: Vec<LAtom>,
}

impl AcceptKey {
    fn of(h: &LearnedHla, pre: Vec<LAtom>) -> Self {
        AcceptKey { skill: h.skill.clone(), params: h.params.clone(), skill_args: h.skill_args.clone(), pre }
    }
}

/// A set the scorer evaluated, for the learning trace.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluated {
    /// The set as scored (sorted, dependencies not added).
    pub set: Vec<CandId>,
    pub score: f64,
    /// Records its intersection HLAs classify right (classification only), of `records`.
    pub right: Option<usize>,
    pub records: usize,
}

/// Scores predicate sets on fixed data.
pub struct Scorer<'a> {
    data: &'a Dataset,
    truths: &'a Truths,
    pool: &'a Pool,
    kind: ScoreKind,
    config: SelectConfig,
    records: Vec<Record>,
    /// The steps HLAs are learned from (the data do not change while scoring).
    steps: Vec<Step>,
    /// The ground skill of each record and of each step, as a small number.
    record_skills: Vec<u32>,
    step_skills: Vec<u32>,
    /// Per state, which objects (ids and types) it has, as a small number.
    objects_sig: Vec<u32>,
    /// Per objects' class, per type id, the objects of that type (subtypes included).
    objects_by_type: Vec<Vec<Vec<ObjectId>>>,
    /// Per candidate, per state, which atoms it has there, as a small number (filled on
    /// first use: a candidate's truths do not change while scoring).
    atom_classes: std::cell::RefCell<FxHashMap<CandId, Rc<Vec<u32>>>>,
    /// Per skill name, its records.
    records_by_skill: FxHashMap<String, SkillRecords>,
    /// How many records are failures.
    negatives: usize,
    /// Per HLA (what decides acceptance: see [`AcceptKey`]), whether it accepts each record
    /// of its skill: sets that differ by a predicate share most HLAs, and an HLA accepts a
    /// record or not whatever else the set holds.
    acceptance: std::cell::RefCell<FxHashMap<AcceptKey, Rc<Vec<bool>>>>,
    /// Per list of predicates (a scored set, or the predicates an HLA tests), each state's
    /// class under them alone: a few megabytes per thousand lists on the benchmark's data.
    pred_classes: std::cell::RefCell<FxHashMap<Vec<CandId>, Rc<Vec<u32>>>>,
    /// Per (ground skill, effects) met, its lifting: a step's effects under a set are
    /// mostly those it had under the set's parent in the search.
    lifted: std::cell::RefCell<FxHashMap<LiftKey, Rc<Lifted>>>,
    /// Score evaluations made.
    evals: usize,
    /// The best sets evaluated, best first (ties: the first evaluated first), at most `keep`.
    top: Vec<Evaluated>,
    keep: usize,
}

/// The records of one skill.
#[derive(Default)]
struct SkillRecords {
    /// Their indices, in order.
    indices: Vec<usize>,
    /// Whether each is positive.
    positive: Vec<bool>,
    /// How many are failures.
    negatives: usize,
}

/// A segment as lifting reads it: the ground skill (as its number), what it added and deleted.
#[derive(PartialEq, Eq, Hash)]
struct LiftKey {
    skill: u32,
    add: Vec<GroundAtom>,
    del: Vec<GroundAtom>,
}

impl<'a> Scorer<'a> {
    pub fn new(data: &'a Dataset, truths: &'a Truths, pool: &'a Pool, kind: ScoreKind, config: SelectConfig) -> Self {
        let mut sigs: FxHashMap<Vec<(ObjectId, TypeId)>, u32> = FxHashMap::default();
        let mut objects_by_type: Vec<Vec<Vec<ObjectId>>> = Vec::new();
        let objects_sig = data
            .states()
            .iter()
            .map(|s| {
                let objs: Vec<(ObjectId, TypeId)> = s.objects.iter().map(|(id, o)| (id, o.ty)).collect();
                let n = sigs.len() as u32;
                *sigs.entry(objs).or_insert_with(|| {
                    objects_by_type.push((0..s.types.len()).map(|t| objects_of(s, TypeId(t as u32))).collect());
                    n
                })
            })
            .collect();
        let steps = learning_steps(data, config.segments);
        let records = records(data);
        let mut skills: FxHashMap<&GroundSkill, u32> = FxHashMap::default();
        let mut skill_id = |k| {
            let n = skills.len() as u32;
            *skills.entry(k).or_insert(n)
        };
        let record_skills = records.iter().map(|r| skill_id(&r.skill)).collect();
        let mut records_by_skill: FxHashMap<String, SkillRecords> = FxHashMap::default();
        for (i, r) in records.iter().enumerate() {
            let of = records_by_skill.entry(r.skill.name.clone()).or_default();
            of.indices.push(i);
            of.positive.push(r.positive);
            of.negatives += usize::from(!r.positive);
        }
        let negatives = records.iter().filter(|r| !r.positive).count();
        let step_skills = steps.iter().map(|(_, k, _)| skill_id(k)).collect();
        drop(skills);
        Scorer {
            data,
            truths,
            pool,
            kind,
            config,
            records,
            steps,
            record_skills,
            step_skills,
            objects_sig,
            objects_by_type,
            atom_classes: Default::default(),
            records_by_skill,
            negatives,
            acceptance: Default::default(),
            pred_classes: Default::default(),
            lifted: Default::default(),
            evals: 0,
            top: Vec::new(),
            keep: 0,
        }
    }

    /// Keeps the `n` best sets evaluated (see [`Scorer::top`]); none by default.
    pub fn keeping_top(mut self, n: usize) -> Self {
        self.keep = n;
        self
    }

    /// Score evaluations made so far.
    pub fn evals(&self) -> usize {
        self.evals
    }

    pub fn kind(&self) -> ScoreKind {
        self.kind
    }

    pub fn config(&self) -> &SelectConfig {
        &self.config
    }

    pub fn pool(&self) -> &'a Pool {
        self.pool
    }

    pub fn data(&self) -> &'a Dataset {
        self.data
    }

    pub fn truths(&self) -> &'a Truths {
        self.truths
    }

    /// The best distinct sets evaluated so far, best first; a set scored twice is listed once.
    pub fn top(&self) -> &[Evaluated] {
        &self.top
    }

    fn remember(&mut self, set: &[CandId], score: f64, right: Option<usize>) {
        let full = self.top.len() >= self.keep;
        if self.keep == 0 || (full && self.top.last().is_some_and(|w| w.score.total_cmp(&score) != Ordering::Greater)) {
            return;
        }
        if self.top.iter().any(|e| e.set == set) {
            return;
        }
        let at = self.top.partition_point(|e| e.score.total_cmp(&score) != Ordering::Greater);
        self.top.insert(at, Evaluated { set: set.to_vec(), score, right, records: self.records.len() });
        self.top.truncate(self.keep);
    }

    /// Per state, its class under the set: states with the same objects and the same atoms
    /// share one. Segments and records of one class and skill are alike for every learner
    /// and every test below, so each is computed once per class.
    /// Built by refining the objects' classes by each candidate's atom classes in turn, so no
    /// atom list is copied or hashed per evaluation.
    fn classes(&self, abs: &Abstracted<'_>) -> Rc<Vec<u32>> {
        self.classes_under(abs.set())
    }

    /// `base` (each state's class) refined by each of `preds`' atom classes: two states
    /// share a class when they shared one and have the same atoms of each.
    fn refined_by(&self, base: &[u32], preds: &[CandId]) -> Vec<u32> {
        let mut classes = base.to_vec();
        let mut index: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for &c in preds {
            let of_c = self.atom_classes_of(c);
            index.clear();
            for (k, &a) in classes.iter_mut().zip(of_c.iter()) {
                let n = index.len() as u32;
                *k = *index.entry((*k, a)).or_insert(n);
            }
        }
        classes
    }

    fn atom_classes_of(&self, c: CandId) -> Rc<Vec<u32>> {
        if let Some(v) = self.atom_classes.borrow().get(&c) {
            return v.clone();
        }
        // States alike in what the candidate says and in what it is unsure of.
        let mut index: FxHashMap<(&[GroundAtom], &[GroundAtom]), u32> = FxHashMap::default();
        let v: Vec<u32> = (0..self.data.num_states() as StateIx)
            .map(|s| {
                let n = index.len() as u32;
                *index.entry((self.truths.atoms(c, s), self.truths.unsure(c, s))).or_insert(n)
            })
            .collect();
        let v = Rc::new(v);
        self.atom_classes.borrow_mut().insert(c, v.clone());
        v
    }

    /// The HLAs cluster-and-intersect learns for `set` (sorted, dependencies included).
    pub fn hlas(&self, abs: &mut Abstracted<'_>) -> Vec<LearnedHla> {
        let classes = self.classes(abs);
        self.hlas_of(abs.set(), &classes)
    }

    /// Cluster-and-intersect over the distinct steps: a repeated (class before, skill, class
    /// after) step changes no cluster's effects or intersection, and clusters keep the order
    /// of their first segment, so the HLAs are those of all steps.
    ///
    /// The same HLAs as [`crate::operators::clusters`] over [`crate::operators::segments_of`],
    /// without building any state's atom list: a step's effects are the changes of the
    /// predicates whose atoms differ before and after (each predicate's atoms sort after the
    /// previous one's, so they come out sorted), liftings are cached by effects, and
    /// intersection reads each predicate's own sorted truths.
    fn hlas_of(&self, set: &[CandId], classes: &[u32]) -> Vec<LearnedHla> {
        let table = self.pool.table();
        // Derived atoms never appear in effects: the planner recomputes them.
        let primitive: Vec<(CandId, Rc<Vec<u32>>)> = set
            .iter()
            .filter(|&&c| table.pred(Pool::pred_id(c)).kind == PredicateKind::Primitive)
            .map(|&c| (c, self.atom_classes_of(c)))
            .collect();
        let mut seen: FxHashSet<(u32, u32, u32)> = FxHashSet::default();
        let mut segs: Vec<(StateIx, &str, Rc<Lifted>)> = Vec::new();
        let mut lifted = self.lifted.borrow_mut();
        for ((b, skill, a), k) in self.steps.iter().zip(&self.step_skills) {
            if !seen.insert((classes[*b as usize], classes[*a as usize], *k)) {
                continue;
            }
            let (mut add, mut del) = (Vec::new(), Vec::new());
            for (c, of_c) in &primitive {
                if of_c[*b as usize] != of_c[*a as usize] {
                    let (n_add, n_del) = (add.len(), del.len());
                    diff_sorted(self.truths.atoms(*c, *b), self.truths.atoms(*c, *a), &mut add, &mut del);
                    // An atom unsure before or after is not known to have changed.
                    let (ub, ua) = (self.truths.unsure(*c, *b), self.truths.unsure(*c, *a));
                    if !(ub.is_empty() && ua.is_empty()) {
                        let known = |x: &GroundAtom| ub.binary_search(x).is_err() && ua.binary_search(x).is_err();
                        retain_from(&mut add, n_add, known);
                        retain_from(&mut del, n_del, known);
                    }
                }
            }
            let key = LiftKey { skill: *k, add, del };
            let l = match lifted.get(&key) {
                Some(l) => l.clone(),
                None => {
                    let l = Rc::new(lift_effects(Effects { skill, add: &key.add, del: &key.del }));
                    lifted.insert(key, l.clone());
                    l
                }
            };
            segs.push((*b, skill.name.as_str(), l));
        }
        drop(lifted);
        let type_of = |i: usize, o: ObjectId| self.data.state(segs[i].0).objects.object(o).ty;
        let mut clusters = cluster_lifted(segs.iter().map(|(_, name, l)| (*name, &**l)), &type_of);
        for c in &mut clusters {
            c.hla.pre = intersect_with(
                &c.members,
                |i, binding| lift_bound(set.iter().flat_map(|&p| self.truths.positive(p, segs[i].0)), binding),
                |i, a| self.truths.positive(a.pred.0, segs[i].0).binary_search(a).is_ok(),
                |i, a| self.truths.unsure(a.pred.0, segs[i].0).binary_search(a).is_err(),
            );
        }
        clusters.into_iter().map(|c| c.hla).collect()
    }

    /// How many records the HLAs classify right, of how many.
    pub fn accuracy(&self, hlas: &[LearnedHla], _abs: &mut Abstracted<'_>) -> (usize, usize) {
        self.accuracy_of(hlas)
    }

    /// A record is accepted when some HLA of its skill accepts it. An HLA met in an earlier
    /// evaluation answers from its cached acceptance; a new one is tested once per group of
    /// its skill's records that it cannot tell apart (see [`Scorer::test_hla`]).
    fn accuracy_of(&self, hlas: &[LearnedHla]) -> (usize, usize) {
        // Per skill with HLAs, whether each of its records is accepted (in the skill's order,
        // so merging an HLA's answers is one pass over two arrays).
        let mut accepted: Vec<(&str, Vec<bool>)> = Vec::new();
        for h in hlas {
            let Some(SkillRecords { indices: mine, .. }) = self.records_by_skill.get(&h.skill) else { continue };
            let key = AcceptKey::of(h, h.pre.clone());
            let cached = self.acceptance.borrow().get(&key).cloned();
            let by_h = match cached {
                Some(v) => v,
                None => {
                    let bound = self.acceptance_bound(h, mine.len());
                    let v = Rc::new(self.test_hla(h, mine, bound.as_deref()));
                    self.acceptance.borrow_mut().insert(key, v.clone());
                    v
                }
            };
            let slot = match accepted.iter().position(|(k, _)| *k == h.skill) {
                Some(i) => i,
                None => {
                    accepted.push((h.skill.as_str(), vec![false; mine.len()]));
                    accepted.len() - 1
                }
            };
            accepted[slot].1.iter_mut().zip(by_h.iter()).for_each(|(a, &ok)| *a |= ok);
        }
        // A record of a skill without HLAs is rejected: right when it is a failure.
        let mut right = self.negatives;
        for (skill, acc) in &accepted {
            let of = &self.records_by_skill[*skill];
            right += of.positive.iter().zip(acc).filter(|(p, a)| p == a).count() - of.negatives;
        }
        (right, self.records.len())
    }

    /// A bound on what `h` accepts, from cached HLAs that are `h` without one predicate's
    /// preconditions: more preconditions accept no more records, so `h` can accept only what
    /// all of them accept. `None` when none is cached. Sibling sets differ by a predicate, so
    /// most new HLAs have such a cached ancestor, and it rules out most of the records.
    fn acceptance_bound(&self, h: &LearnedHla, n: usize) -> Option<Vec<bool>> {
        let cache = self.acceptance.borrow();
        let mut bound: Option<Vec<bool>> = None;
        let mut key = AcceptKey::of(h, Vec::new());
        // The preconditions are sorted, so each predicate's atoms are one run.
        let mut start = 0;
        while start < h.pre.len() {
            let p = h.pre[start].pred;
            let end = start + h.pre[start..].iter().take_while(|a| a.pred == p).count();
            key.pre.clear();
            key.pre.extend_from_slice(&h.pre[..start]);
            key.pre.extend_from_slice(&h.pre[end..]);
            if let Some(v) = cache.get(&key) {
                match &mut bound {
                    None => bound = Some(v.to_vec()),
                    Some(b) => b.iter_mut().zip(v.iter()).for_each(|(x, &y)| *x &= y),
                }
            }
            start = end;
        }
        debug_assert!(bound.as_ref().is_none_or(|b| b.len() == n));
        bound
    }

    /// Per state, its class under the predicates `preds` alone (sorted): the same objects and
    /// the same atoms of each. Computed once per list of predicates.
    /// A list one predicate short of a cached one (a set's child in the search, an HLA with
    /// one more precondition) is that list's classes refined once.
    fn classes_under(&self, preds: &[CandId]) -> Rc<Vec<u32>> {
        let cache = self.pred_classes.borrow();
        if let Some(v) = cache.get(preds) {
            return v.clone();
        }
        let mut sub: Vec<CandId> = Vec::with_capacity(preds.len());
        let parent = (0..preds.len()).rev().find_map(|i| {
            sub.clear();
            sub.extend_from_slice(&preds[..i]);
            sub.extend_from_slice(&preds[i + 1..]);
            cache.get(&sub).map(|v| (v.clone(), preds[i]))
        });
        drop(cache);
        let v = Rc::new(match parent {
            Some((base, c)) => self.refined_by(&base, &[c]),
            None => self.refined_by(&self.objects_sig, preds),
        });
        self.pred_classes.borrow_mut().insert(preds.to_vec(), v.clone());
        v
    }

    /// Whether `h` accepts each of the records `mine` (indices). Whether it accepts a record
    /// depends only on the ground skill, the state's objects and the atoms of the predicates
    /// `h` tests, so one record per such group is tested.
    /// Records `bound` rules out are not tested.
    fn test_hla(&self, h: &LearnedHla, mine: &[usize], bound: Option<&[bool]>) -> Vec<bool> {
        let mut preds: Vec<CandId> = h.pre.iter().map(|a| a.pred.0).collect();
        preds.sort_unstable();
        preds.dedup();
        let classes = self.classes_under(&preds);
        let plan = h.search_plan();
        let mut memo: FxHashMap<(u32, u32), bool> = FxHashMap::default();
        let mut objects: Vec<&[ObjectId]> = Vec::new();
        mine.iter()
            .enumerate()
            .map(|(k, &i)| {
                if bound.is_some_and(|b| !b[k]) {
                    return false;
                }
                let r = &self.records[i];
                *memo.entry((classes[r.state as usize], self.record_skills[i])).or_insert_with(|| {
                    let sig = &self.objects_by_type[self.objects_sig[r.state as usize] as usize];
                    // An HLA's atoms are over the set's candidates (a predicate id is its
                    // candidate id), so each is looked up in its candidate's own sorted truths.
                    let holds = |a: &GroundAtom| self.truths.atoms(a.pred.0, r.state).binary_search(a).is_ok();
                    objects.clear();
                    objects.extend(plan.order.iter().map(|&v| &sig[h.params[v].0 as usize][..]));
                    h.applicable_with(&plan, &r.skill.args, &objects, &holds)
                })
            })
            .collect()
    }

    /// The complexity of a set: the sum of its candidates' costs.
    pub fn complexity(&self, set: &[CandId]) -> f64 {
        set.iter().map(|&c| self.pool.get(c).cost).sum()
    }

    /// The score of `set` (lower is better).
    pub fn score(&mut self, set: &[CandId]) -> f64 {
        self.evals += 1;
        let full = self.pool.closure(set);
        let mut abs = Abstracted::new(self.truths, &full);
        let classes = self.classes(&abs);
        let hlas = self.hlas_of(&full, &classes);
        let size: usize = hlas.iter().map(|h| h.params.len() + h.pre.len() + h.add.len() + h.del.len()).sum();
        let extra: usize = hlas.iter().map(|h| h.params.len() - distinct(&h.skill_args)).sum();
        let penalty = self.config.alpha * self.complexity(&full)
            + self.config.hla_weight * size as f64
            + self.config.extra_param_weight * extra as f64;
        let (score, right) = match self.kind {
            ScoreKind::Classification => {
                let (right, total) = self.accuracy_of(&hlas);
                // Counted over the set the search chose (a rule's parts come with it free): a
                // rule over a selected primitive costs one record, not two. Measured on seeds
                // 1–5, counting the closure (or only primitives) lost more than it gained.
                let invented = set.iter().filter(|&&c| !matches!(self.pool.get(c).template, Template::Given)).count();
                let owed = self.config.support * invented as f64;
                (-100.0 * (right as f64 - owed) / total.max(1) as f64 + penalty, Some(right))
            }
            ScoreKind::ExpectedNodes => {
                (expected_nodes(self.data, self.pool, &self.config, &full, &hlas, &mut abs) + penalty, None)
            }
        };
        self.remember(set, score, right);
        score
    }
}

/// Appends to `add` what only `after` has and to `del` what only `before` has (both sorted).
fn diff_sorted(before: &[GroundAtom], after: &[GroundAtom], add: &mut Vec<GroundAtom>, del: &mut Vec<GroundAtom>) {
    let (mut i, mut j) = (0, 0);
    while i < before.len() && j < after.len() {
        match before[i].cmp(&after[j]) {
            Ordering::Equal => (i, j) = (i + 1, j + 1),
            Ordering::Less => {
                del.push(before[i]);
                i += 1;
            }
            Ordering::Greater => {
                add.push(after[j]);
                j += 1;
            }
        }
    }
    del.extend_from_slice(&before[i..]);
    add.extend_from_slice(&after[j..]);
}

/// How many distinct variables `args` names.
fn distinct(args: &[u16]) -> usize {
    let mut v = args.to_vec();
    v.sort_unstable();
    v.dedup();
    v.len()
}

/// Keeps the items of `v` from `from` on that `keep` accepts (those before stay).
fn retain_from(v: &mut Vec<GroundAtom>, from: usize, keep: impl Fn(&GroundAtom) -> bool) {
    let mut k = from;
    for i in from..v.len() {
        if keep(&v[i]) {
            v.swap(k, i);
            k += 1;
        }
    }
    v.truncate(k);
}
