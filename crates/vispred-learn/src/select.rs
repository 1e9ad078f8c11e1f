//! Predicate selection (docs/design.md §5): greedy best-first search over predicate sets, from the given
//! predicates Ψ0 adding one candidate at a time, capped at a number of score evaluations.
//! Scores are minimised:
//! * classification: `−100·(right − support·k)/records + α·Σcost + w·|HLAs| + w_x·extra`,
//!   where `right` is how many records the set's HLAs (learned by cluster-and-intersect)
//!   classify right, `k` the invented predicates in the set (each must set `support` records
//!   right; off by default), `|HLAs|` their size and `extra` their parameters that are not
//!   skill arguments — the spec's `−acc + α·complexity` with terms for small data;
//! * expected nodes (Silver et al. 2023): how many search nodes the set's HLAs would need to
//!   find each demonstration's plan, with a large penalty when they would not find one.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

use vispred_core::{
    Domain, FxHashMap, FxHashSet, Goal, GroundAtom, GroundSkill, ObjectId, PredicateKind, Problem, TypeId,
};
use vispred_plan::{
    Budget, GroundConfig, HeuristicKind, Limits, PlanStream, Space, StreamItem, ground_with_limits, heuristic,
};

use crate::candidate::{CandId, Pool, Template};
use crate::data::{Dataset, StateIx};
use crate::hla::LearnedHla;
use crate::hla::cluster::{Effects, Lifted, cluster_lifted, intersect_with, lift_bound, lift_effects};
use crate::model::model_domain;
use crate::operators::{Abstracted, Record, SegmentSource, accepts, learning_steps, objects_of, records};
use crate::truth::Truths;

/// What decides whether an HLA accepts a record: its skill, its variables' types, the
/// variables passed as skill arguments and its preconditions (not its effects).
type AcceptKey = (String, Vec<TypeId>, Vec<u16>, Vec<crate::hla::LAtom>);

/// Which score.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScoreKind {
    Classification,
    ExpectedNodes,
}

#[derive(Clone, Debug)]
pub struct SelectConfig {
    /// Most score evaluations (the reference's `grammar_search_gbfs_num_evals`).
    pub max_evals: usize,
    /// Score evaluations for improving the search's result by local moves afterwards
    /// (dropping a predicate, or swapping one for another); 0 turns it off.
    pub refine_evals: usize,
    /// Weight of the complexity cost (per unit of candidate cost).
    pub alpha: f64,
    /// Weight of the HLAs' size (parameters, preconditions and effects, summed over HLAs): predicates
    /// whose truth changes for objects a skill does not touch make HLAs large.
    pub hla_weight: f64,
    /// Classification: how many records each invented predicate in the set must set right to
    /// pay for itself (0 by default: measured on seeds 1–5, 1 record kept Coffee from
    /// learning that the jug must be turned, which one record shows).
    pub support: f64,
    /// Weight of each HLA parameter that is not a skill argument, on top of `hla_weight`:
    /// such a parameter is an object the HLA must find in the state, and a predicate that
    /// needs one to explain a record or two (a target "left of" the table) usually fits
    /// where the training tasks put things rather than what the skill needs.
    pub extra_param_weight: f64,
    /// Expected nodes: plans tried per demonstration and the planning timeout.
    pub max_plans: usize,
    pub plan_timeout: Duration,
    pub heuristic: HeuristicKind,
    /// The segments HLAs are learned from, in scoring and in the final step.
    pub segments: SegmentSource,
}

impl Default for SelectConfig {
    fn default() -> Self {
        SelectConfig {
            max_evals: 1000,
            refine_evals: 500,
            alpha: 1e-4,
            hla_weight: 0.05,
            support: 0.0,
            extra_param_weight: 1.0,
            max_plans: 8,
            plan_timeout: Duration::from_secs(1),
            heuristic: HeuristicKind::GoalCount,
            segments: SegmentSource::Transitions,
        }
    }
}

/// Scores predicate sets on fixed data.
pub struct Scorer<'a> {
    pub data: &'a Dataset,
    pub truths: &'a Truths,
    pub pool: &'a Pool,
    pub kind: ScoreKind,
    pub config: SelectConfig,
    records: Vec<Record>,
    /// The steps HLAs are learned from (the data do not change while scoring).
    steps: Vec<crate::operators::Step>,
    /// The ground skill of each record and of each step, as a small number.
    record_skills: Vec<u32>,
    step_skills: Vec<u32>,
    /// Per state, which objects (ids and types) it has, as a small number.
    objects_sig: Vec<u32>,
    /// Per objects' class, per type id, the objects of that type (subtypes included).
    objects_by_type: Vec<Vec<Vec<ObjectId>>>,
    /// Per candidate, per state, which atoms it has there, as a small number (filled on
    /// first use: a candidate's truths do not change while scoring).
    atom_classes: std::cell::RefCell<FxHashMap<CandId, std::rc::Rc<Vec<u32>>>>,
    /// Per skill name, its records.
    records_by_skill: FxHashMap<String, SkillRecords>,
    /// How many records are failures.
    negatives: usize,
    /// Per HLA (what decides acceptance: see [`AcceptKey`]), whether it accepts each record
    /// of its skill: sets that differ by a predicate share most HLAs, and an HLA accepts a
    /// record or not whatever else the set holds.
    acceptance: std::cell::RefCell<FxHashMap<AcceptKey, std::rc::Rc<Vec<bool>>>>,
    /// Per list of predicates (a scored set, or the predicates an HLA tests), each state's
    /// class under them alone: a few megabytes per thousand lists on the benchmark's data.
    pred_classes: std::cell::RefCell<FxHashMap<Vec<CandId>, std::rc::Rc<Vec<u32>>>>,
    /// Per (ground skill, effects) met, its lifting: a step's effects under a set are
    /// mostly those it had under the set's parent in the search.
    lifted: std::cell::RefCell<FxHashMap<LiftKey, std::rc::Rc<Lifted>>>,
    /// Score evaluations made.
    pub evals: usize,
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
type LiftKey = (u32, Vec<GroundAtom>, Vec<GroundAtom>);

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
        }
    }

    /// Per state, its class under the set: states with the same objects and the same atoms
    /// share one. Segments and records of one class and skill are alike for every learner
    /// and every test below, so each is computed once per class.
    /// Built by refining the objects' classes by each candidate's atom classes in turn, so no
    /// atom list is copied or hashed per evaluation.
    fn classes(&self, abs: &Abstracted<'_>) -> std::rc::Rc<Vec<u32>> {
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

    fn atom_classes_of(&self, c: CandId) -> std::rc::Rc<Vec<u32>> {
        if let Some(v) = self.atom_classes.borrow().get(&c) {
            return v.clone();
        }
        let mut index: FxHashMap<&[GroundAtom], u32> = FxHashMap::default();
        let v: Vec<u32> = (0..self.data.num_states() as StateIx)
            .map(|s| {
                let n = index.len() as u32;
                *index.entry(self.truths.atoms(c, s)).or_insert(n)
            })
            .collect();
        let v = std::rc::Rc::new(v);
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
        let primitive: Vec<(CandId, std::rc::Rc<Vec<u32>>)> = set
            .iter()
            .filter(|&&c| table.pred(Pool::pred_id(c)).kind == PredicateKind::Primitive)
            .map(|&c| (c, self.atom_classes_of(c)))
            .collect();
        let mut seen: FxHashSet<(u32, u32, u32)> = FxHashSet::default();
        let mut segs: Vec<(StateIx, &str, std::rc::Rc<Lifted>)> = Vec::new();
        let mut lifted = self.lifted.borrow_mut();
        for ((b, skill, a), k) in self.steps.iter().zip(&self.step_skills) {
            if !seen.insert((classes[*b as usize], classes[*a as usize], *k)) {
                continue;
            }
            let (mut add, mut del) = (Vec::new(), Vec::new());
            for (c, of_c) in &primitive {
                if of_c[*b as usize] != of_c[*a as usize] {
                    diff_sorted(self.truths.atoms(*c, *b), self.truths.atoms(*c, *a), &mut add, &mut del);
                }
            }
            let key = (*k, add, del);
            let l = match lifted.get(&key) {
                Some(l) => l.clone(),
                None => {
                    let l = std::rc::Rc::new(lift_effects(Effects { skill, add: &key.1, del: &key.2 }));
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
                |i, binding| lift_bound(set.iter().flat_map(|&p| self.truths.atoms(p, segs[i].0)), binding),
                |i, a| self.truths.atoms(a.pred.0, segs[i].0).binary_search(a).is_ok(),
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
            let key: AcceptKey = (h.skill.clone(), h.params.clone(), h.skill_args.clone(), h.pre.clone());
            let cached = self.acceptance.borrow().get(&key).cloned();
            let by_h = match cached {
                Some(v) => v,
                None => {
                    let bound = self.acceptance_bound(h, mine.len());
                    let v = std::rc::Rc::new(self.test_hla(h, mine, bound.as_deref()));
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
        let mut key: AcceptKey = (h.skill.clone(), h.params.clone(), h.skill_args.clone(), Vec::new());
        // The preconditions are sorted, so each predicate's atoms are one run.
        let mut start = 0;
        while start < h.pre.len() {
            let p = h.pre[start].pred;
            let end = start + h.pre[start..].iter().take_while(|a| a.pred == p).count();
            key.3.clear();
            key.3.extend_from_slice(&h.pre[..start]);
            key.3.extend_from_slice(&h.pre[end..]);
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
    fn classes_under(&self, preds: &[CandId]) -> std::rc::Rc<Vec<u32>> {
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
        let v = std::rc::Rc::new(match parent {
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
        match self.kind {
            ScoreKind::Classification => {
                let (right, total) = self.accuracy_of(&hlas);
                // Counted over the set the search chose (a rule's parts come with it free): a
                // rule over a selected primitive costs one record, not two. Measured on seeds
                // 1–5, counting the closure (or only primitives) lost more than it gained.
                let invented = set.iter().filter(|&&c| !matches!(self.pool.get(c).template, Template::Given)).count();
                let owed = self.config.support * invented as f64;
                -100.0 * (right as f64 - owed) / total.max(1) as f64 + penalty
            }
            ScoreKind::ExpectedNodes => self.expected_nodes(&full, &hlas, &mut abs) + penalty,
        }
    }

    /// Σ over demonstrations of the expected nodes created before a plan of the
    /// demonstration's length is found (docs/design.md §5.7).
    fn expected_nodes(&self, set: &[CandId], hlas: &[LearnedHla], abs: &mut Abstracted<'_>) -> f64 {
        const Q: f64 = 1.0 - 1e-5;
        let Ok((domain, to_model)) = model_domain(self.pool, set, hlas) else { return f64::INFINITY };
        let mut total = 0.0;
        for task in self.data.tasks() {
            for demo in &task.demos {
                let init_state = self.data.state(demo.states[0]);
                let init: Vec<GroundAtom> = abs
                    .of(demo.states[0])
                    .iter()
                    .filter(|a| self.pool.table().pred(a.pred).kind == PredicateKind::Primitive)
                    .filter_map(|a| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args }))
                    .collect();
                let goal: Option<Vec<GroundAtom>> =
                    task.goal.iter().map(|a| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args })).collect();
                let Some(goal) = goal else { return f64::INFINITY };
                let problem = Problem {
                    name: "demo".into(),
                    domain_name: domain.name.clone(),
                    objects: (*init_state.objects).clone(),
                    init: vispred_core::AbstractState::from_atoms(init),
                    goal: Goal::atoms(&goal),
                    function_values: Default::default(),
                    metric: false,
                };
                total += expected_for_demo(&domain, &problem, demo.len(), &self.config, Q);
            }
        }
        total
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

/// A set in the search queue, ordered by score then by when it was found.
struct Entry {
    score: f64,
    order: usize,
    set: Vec<CandId>,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Max-heap: the lowest score, then the earliest, comes out first.
        other.score.total_cmp(&self.score).then(other.order.cmp(&self.order))
    }
}

/// The outcome of a selection.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The best set found (sorted; it starts from the root).
    pub set: Vec<CandId>,
    pub score: f64,
    pub evals: usize,
}

/// Greedy best-first search from `root` over `root` plus candidates of `pool_cands`.
pub fn select(scorer: &mut Scorer<'_>, root: &[CandId], pool_cands: &[CandId]) -> Selection {
    let mut root: Vec<CandId> = root.to_vec();
    root.sort_unstable();
    // Candidates in the order given (the proposer's ranking): when the budget ends a level
    // early, the most promising have been tried.
    let mut seen_cands: FxHashSet<CandId> = FxHashSet::default();
    let cands: Vec<CandId> =
        pool_cands.iter().copied().filter(|c| !root.contains(c) && seen_cands.insert(*c)).collect();
    let start = scorer.evals;
    let s0 = scorer.score(&root);
    let mut best = Selection { set: root.clone(), score: s0, evals: 0 };
    let mut seen: FxHashSet<Vec<CandId>> = FxHashSet::default();
    seen.insert(root.clone());
    let mut open = BinaryHeap::new();
    let mut order = 0;
    open.push(Entry { score: s0, order, set: root.clone() });
    let trace = std::env::var_os("VISPRED_DEBUG_GBFS").is_some();
    'search: while let Some(Entry { set, score, .. }) = open.pop() {
        if trace {
            let names: Vec<&str> =
                set.iter().filter(|c| !root.contains(c)).map(|&c| scorer.pool.get(c).name.as_str()).collect();
            eprintln!("   expand {score:.4} {names:?}");
        }
        for &c in &cands {
            if set.binary_search(&c).is_ok() {
                continue;
            }
            let mut child = set.clone();
            child.insert(child.binary_search(&c).unwrap_err(), c);
            if !seen.insert(child.clone()) {
                continue;
            }
            if scorer.evals - start >= scorer.config.max_evals {
                break 'search;
            }
            let s = scorer.score(&child);
            order += 1;
            if s < best.score {
                best = Selection { set: child.clone(), score: s, evals: 0 };
            }
            open.push(Entry { score: s, order, set: child });
        }
    }
    best = refine(scorer, best, &root, &cands);
    best.evals = scorer.evals - start;
    best
}

/// First-improvement local search from `best`: drop a selected predicate, add one, or swap one
/// for an unselected candidate, whenever that lowers the score, until no move does or the budget is
/// spent. Greedy search adds predicates one at a time by immediate gain, so it can end with
/// a set whose members a cheaper set explains as well (a pixel-box test where a named visual
/// relation does the same); these moves find such sets.
fn refine(scorer: &mut Scorer<'_>, mut best: Selection, root: &[CandId], cands: &[CandId]) -> Selection {
    let budget = scorer.config.refine_evals;
    let start = scorer.evals;
    let mut tried: FxHashSet<Vec<CandId>> = FxHashSet::default();
    'improve: loop {
        let chosen: Vec<CandId> = best.set.iter().copied().filter(|c| !root.contains(c)).collect();
        let mut moves: Vec<Vec<CandId>> = Vec::new();
        for &x in &chosen {
            moves.push(best.set.iter().copied().filter(|&c| c != x).collect());
        }
        // Additions (the search may have stopped a level short), then swaps, by candidate
        // rank, so the budget goes to the most promising.
        for &y in cands {
            if best.set.binary_search(&y).is_err() {
                let mut m = best.set.clone();
                m.insert(m.binary_search(&y).unwrap_err(), y);
                moves.push(m);
            }
        }
        for &y in cands {
            if best.set.binary_search(&y).is_ok() {
                continue;
            }
            for &x in &chosen {
                let mut m: Vec<CandId> = best.set.iter().copied().filter(|&c| c != x).collect();
                m.insert(m.binary_search(&y).unwrap_err(), y);
                moves.push(m);
            }
        }
        for m in moves {
            if scorer.evals - start >= budget {
                break 'improve;
            }
            if !tried.insert(m.clone()) {
                continue;
            }
            let s = scorer.score(&m);
            if s < best.score {
                best = Selection { set: m, score: s, evals: 0 };
                continue 'improve;
            }
        }
        break;
    }
    best
}

/// Per record, whether the HLAs accept it (for reports and proposal focus).
pub fn classify_records(data: &Dataset, hlas: &[LearnedHla], abs: &mut Abstracted<'_>) -> Vec<(Record, bool)> {
    let refs: Vec<&LearnedHla> = hlas.iter().collect();
    records(data)
        .into_iter()
        .map(|r| {
            let state = data.state(r.state);
            let ok = accepts(&refs, &r, state, abs.of(r.state));
            (r, ok)
        })
        .collect()
}

/// Objects of a state by type, for callers that enumerate groundings.
pub fn typed_objects(data: &Dataset, s: StateIx) -> impl Fn(TypeId) -> Vec<ObjectId> + '_ {
    move |t| objects_of(data.state(s), t)
}
