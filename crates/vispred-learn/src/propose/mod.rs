//! Proposing candidate predicates. The offline grammar proposer is generic — its inputs are
//! the types, the learner-visible features, the visual vocabulary and the data, the same code
//! for every environment — and works in rounds as Algorithm 1 schedules proposals:
//! primitives ([`primitive`]) and derived rules over the given predicates, the current
//! selection and the most promising primitives ([`derived`]). Candidates are deduplicated by
//! their truth values on the data, and the pool entering selection is ranked by the round's
//! strategy ([`focus`]) and capped.

pub mod derived;
pub mod focus;
pub mod primitive;
pub mod vlm;

use vispred_core::{Environment, FxHashMap, TypeId};

use crate::candidate::{CandId, Candidate, Pool};
use crate::data::Dataset;
use crate::operators::Record;
use crate::truth::{Perception, ProgramRunner, TruthContext, Truths};
pub use derived::DerivedCaps;
pub use focus::{Focus, Strategy, rank};
pub use primitive::PrimitiveCaps;

#[derive(Clone, Debug)]
pub struct GrammarConfig {
    pub primitive: PrimitiveCaps,
    pub derived: DerivedCaps,
    /// Propose visual-vocabulary candidates (off for the sym-pred baseline).
    pub vocabulary: bool,
    /// Propose derived candidates (off for the sym-pred baseline).
    pub derived_rules: bool,
    /// Propose feature thresholds and comparisons (off when a VLM proposes the primitives
    /// and the grammar only adds rules over them, `--proposer grammar+vlm`).
    pub features: bool,
    /// How many of the best-ranked primitives join the given and selected predicates as the
    /// base of derived candidates.
    pub derived_base: usize,
}

impl Default for GrammarConfig {
    fn default() -> Self {
        GrammarConfig {
            primitive: PrimitiveCaps::default(),
            derived: DerivedCaps::default(),
            vocabulary: true,
            derived_rules: true,
            features: true,
            derived_base: 30,
        }
    }
}

/// What one proposal round needs.
pub struct RoundInput<'a> {
    pub data: &'a Dataset,
    pub env: &'a dyn Environment,
    pub perception: &'a Perception,
    pub programs: Option<&'a ProgramRunner>,
    /// The given predicates and the current selection.
    pub given: &'a [CandId],
    pub selection: &'a [CandId],
    /// Records and whether the current model accepts them.
    pub classified: &'a [(Record, bool)],
    pub iteration: usize,
    pub strategy: Strategy,
}

impl<'a> RoundInput<'a> {
    /// What evaluating truth values on this round's data reads, with the pool as it is now.
    pub fn truth_context<'b>(&'b self, pool: &'b Pool) -> TruthContext<'b> {
        TruthContext { pool, data: self.data, env: self.env, perception: self.perception, programs: self.programs }
    }
}

/// Counts of what a round added.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RoundStats {
    pub primitives: usize,
    pub derived: usize,
}

pub struct GrammarProposer {
    pub config: GrammarConfig,
    vocabulary_done: bool,
}

impl GrammarProposer {
    pub fn new(config: GrammarConfig) -> Self {
        GrammarProposer { config, vocabulary_done: false }
    }

    /// Adds a round's candidates to `pool` and evaluates them on the data.
    pub fn propose(&mut self, pool: &mut Pool, truths: &mut Truths, input: &RoundInput<'_>) -> RoundStats {
        let tag = Some(input.strategy.tag().to_string());
        let mut new: Vec<Candidate> = Vec::new();
        if self.config.vocabulary && !self.vocabulary_done {
            new.extend(primitive::vocabulary(pool.types(), input.iteration));
            self.vocabulary_done = true;
        }
        if self.config.features {
            new.extend(primitive::from_features(pool.types(), input.data, &self.config.primitive, input.iteration));
        }
        let mut stats = RoundStats::default();
        for mut c in new {
            c.provenance.strategy = tag.clone();
            stats.primitives += pool.add(c).is_ok() as usize;
        }
        truths.update(&input.truth_context(pool), None);
        if self.config.derived_rules {
            let focus = Focus::new(input.data, input.classified);
            let primitives: Vec<CandId> = eligible(pool, truths, input.data)
                .into_iter()
                .filter(|&c| !pool.get(c).template.is_derived() && !input.given.contains(&c))
                .collect();
            let ranked = rank(pool, truths, &focus, &primitives, input.strategy);
            // Closures, chains and counts build on the given and selected predicates that
            // are not already derived twice over: deeper nests of rules are not proposed.
            let mut core: Vec<CandId> =
                input.given.iter().chain(input.selection).copied().filter(|&c| derived::depth(pool, c) <= 1).collect();
            core.sort_unstable();
            core.dedup();
            let mut base = core.clone();
            base.extend(ranked.iter().take(self.config.derived_base).map(|r| r.0));
            base.retain(|&c| derived::depth(pool, c) <= 1);
            base.sort_unstable();
            base.dedup();
            // Two levels: rules over the base, then rules over the base and the first level's
            // binary results (a count over a chain needs both).
            for _ in 0..2 {
                let made = derived::propose(pool, &base, &core, &self.config.derived, input.iteration, Some("S3"));
                let mut added = Vec::new();
                for c in made {
                    if let Ok(id) = pool.add(c) {
                        added.push(id);
                    }
                }
                stats.derived += added.len();
                truths.update(&input.truth_context(pool), None);
                // A chain whose truths another candidate already has (a vocabulary relation,
                // say) joins the core through that one.
                let (_, reps) = classes(pool, truths, input.data);
                let chains: Vec<CandId> = added
                    .into_iter()
                    .filter(|c| pool.get(*c).arity() == 2 && pool.get(*c).provenance.origin.ends_with("chain"))
                    .filter_map(|c| reps.get(&c).copied())
                    .collect();
                core.extend(chains);
                core.sort_unstable();
                core.dedup();
            }
        }
        stats
    }
}

/// The candidates worth selecting from on this data: valid, not constant, and the cheapest
/// (then oldest) of those with the same truth values everywhere (primitives and derived ones
/// compared among themselves). Given predicates are always kept.
pub fn eligible(pool: &Pool, truths: &Truths, data: &Dataset) -> Vec<CandId> {
    classes(pool, truths, data).0
}

/// [`eligible`], and for every valid, non-constant candidate the eligible one with its truth
/// values.
pub fn classes(pool: &Pool, truths: &Truths, data: &Dataset) -> (Vec<CandId>, FxHashMap<CandId, CandId>) {
    let mut best: FxHashMap<[u8; 32], CandId> = FxHashMap::default();
    let mut key_of: Vec<(CandId, [u8; 32])> = Vec::new();
    let mut signature: FxHashMap<CandId, [u8; 32]> = FxHashMap::default();
    let mut out = Vec::new();
    let n = data.num_states() as u32;
    // Objects of each type per state, counted once: every candidate needs them.
    let counts: Vec<Vec<usize>> = data
        .states()
        .iter()
        .map(|st| (0..st.types.len()).map(|t| st.objects.of_type(&st.types, TypeId(t as u32)).len()).collect())
        .collect();
    let mut bytes: Vec<u8> = Vec::new();
    for (c, cand) in pool.iter() {
        if cand.template == crate::candidate::Template::Given {
            out.push(c);
            continue;
        }
        if !truths.is_valid(c) {
            continue;
        }
        let mut h = blake3::Hasher::new();
        // A derived candidate brings what it is built from into a model: two are the same only
        // if what they are built from is too (a rule over a relation is worth more than a
        // primitive with the rule's truths alone).
        h.update(&[cand.template.is_derived() as u8]);
        if let crate::candidate::Template::Derived { deps, .. } = &cand.template {
            for d in deps {
                match signature.get(d) {
                    Some(sig) => h.update(sig),
                    None => h.update(&d.to_le_bytes()),
                };
            }
        }
        for &t in &cand.params {
            h.update(&t.0.to_le_bytes());
        }
        let (mut any, mut all) = (false, true);
        // Hashed in one update: many small ones cost more than the hashing.
        bytes.clear();
        for s in 0..n {
            let atoms = truths.atoms(c, s);
            any |= !atoms.is_empty();
            let full: usize = cand.params.iter().map(|&t| counts[s as usize][t.0 as usize]).product();
            all &= atoms.len() == full;
            bytes.extend_from_slice(&(atoms.len() as u32).to_le_bytes());
            for a in atoms {
                for o in a.args.iter() {
                    bytes.extend_from_slice(&o.0.to_le_bytes());
                }
            }
        }
        h.update(&bytes);
        if !any || all {
            continue;
        }
        let key = *h.finalize().as_bytes();
        signature.insert(c, key);
        key_of.push((c, key));
        match best.get(&key) {
            Some(&prev) if pool.get(prev).cost <= cand.cost => {}
            _ => {
                best.insert(key, c);
            }
        }
    }
    let reps: FxHashMap<CandId, CandId> = key_of.iter().map(|(c, k)| (*c, best[k])).collect();
    let mut chosen: Vec<CandId> = best.into_values().collect();
    chosen.sort_unstable();
    out.extend(chosen);
    out.sort_unstable();
    (out, reps)
}
