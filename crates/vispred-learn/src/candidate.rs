//! Candidate predicates with a stable identity: an append-only pool. Every candidate is a
//! primitive — a perception program (`.star` source) — or a derived rule (`:derived`), with
//! its complexity cost and provenance (which template or strategy made it, in which
//! iteration). Its id is its index in the pool and its predicate id in [`Pool::table`]; the
//! given predicates Ψ0 come first.
//!
//! Candidates the grammar makes ([`Template`]) know how to write themselves as `.star`
//! programs and can also be evaluated natively (see `truth.rs`); a test checks that both give
//! the same truth values.

use std::fmt::Write;

use vispred_core::name::{NameError, check_name};
use vispred_core::{
    FxHashMap, Objects, Predicate, PredicateId, PredicateKind, PredicateTable, Property, Relation, TypeId, TypeTable,
};

/// Index of a candidate in its pool (and its predicate id in the pool's table).
pub type CandId = u32;

/// How a comparison of one feature between two objects reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Comparison {
    /// `f(a) < f(b)`.
    Less,
    /// `|f(a) - f(b)| < eps`.
    Close(f64),
}

/// How a candidate decides its atoms.
#[derive(Clone, Debug, PartialEq)]
pub enum Template {
    /// A given predicate (Ψ0): the environment's ground truth.
    Given,
    /// `a <relation> b`, asked about the crop of both objects.
    Relation(Relation),
    /// `a <property>`, asked about the crop of the object.
    Property(Property),
    /// `f(a) > value` (`above`) or `f(a) < value`.
    Threshold { feature: String, above: bool, value: f64 },
    /// A comparison of feature `f` of two objects.
    Compare { feature: String, cmp: Comparison },
    /// Any perception program (written by a person or a model).
    Program { source: String },
    /// A `:derived` rule, as PDDL text; `deps` are the candidates its body names.
    Derived { rule: String, deps: Vec<CandId> },
}

impl Template {
    pub fn is_derived(&self) -> bool {
        matches!(self, Template::Derived { .. })
    }

    /// Whether its truth comes from perception answers (what sym-pred may not use).
    pub fn asks_perception(&self) -> bool {
        match self {
            Template::Relation(_) | Template::Property(_) => true,
            Template::Program { source } => source.contains("evaluate_simple_assertion"),
            _ => false,
        }
    }
}

/// Where a candidate came from.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Provenance {
    /// `given`, `grammar:relation`, `grammar:threshold`, `grammar:derived:closure`, `vlm`, ...
    pub origin: String,
    /// The strategy whose round made it (`S1`, `S2`, `S3`), if any.
    pub strategy: Option<String>,
    /// The invention iteration that proposed it (0: before learning).
    pub iteration: usize,
    /// For a model's proposal: the prompt template whose reply held it.
    pub prompt: Option<String>,
    /// For a model's proposal: the hash of that reply (its transcript entry).
    pub reply: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub name: String,
    pub params: Vec<TypeId>,
    pub template: Template,
    /// Complexity: arity + 1 (the reference's cost), plus 1 per derivation step.
    pub cost: f64,
    pub provenance: Provenance,
}

impl Candidate {
    pub fn arity(&self) -> usize {
        self.params.len()
    }

    /// The candidate's perception program, for primitives other than given predicates.
    pub fn star_source(&self, types: &TypeTable) -> Option<String> {
        // One name per parameter up to the core's maximum arity (a model's program may use all).
        let vars = ["a", "b", "c", "d", "e", "f", "g", "h"];
        let header = |meaning: &str| {
            let params: Vec<String> =
                self.params.iter().enumerate().map(|(i, &t)| format!("?{}: {}", vars[i], types.name(t))).collect();
            format!("# {}({}) — {meaning}\n", self.name, params.join(", "))
        };
        let unpack = match self.arity() {
            0 => String::new(),
            1 => "    a, = objects\n".to_string(),
            n => format!("    {} = objects\n", vars[..n].join(", ")),
        };
        let distinct = if self.arity() == 2 && self.params[0] == self.params[1] {
            "    if a == b:\n        return False\n"
        } else {
            ""
        };
        let mut s = String::new();
        match &self.template {
            Template::Given | Template::Derived { .. } => return None,
            Template::Program { source } => return Some(source.clone()),
            Template::Relation(rel) => {
                let text = rel.phrase("{a.id_name}", "{b.id_name}");
                s.push_str(&header(&format!("asks whether {}", rel.phrase("?a", "?b"))));
                s.push_str("def holds(state, objects):\n");
                s.push_str(&unpack);
                s.push_str(distinct);
                let _ = writeln!(
                    s,
                    "    return state.evaluate_simple_assertion(f\"{text}\", state.crop_to_objects([a, b]))"
                );
            }
            Template::Property(prop) => {
                let text = prop.phrase("{a.id_name}");
                s.push_str(&header(&format!("asks whether {}", prop.phrase("?a"))));
                s.push_str("def holds(state, objects):\n");
                s.push_str(&unpack);
                let _ =
                    writeln!(s, "    return state.evaluate_simple_assertion(f\"{text}\", state.crop_to_objects([a]))");
            }
            Template::Threshold { feature, above, value } => {
                let op = if *above { ">" } else { "<" };
                s.push_str(&header(&format!(
                    "the {feature} of ?a is {} {value:?}",
                    if *above { "above" } else { "below" }
                )));
                s.push_str("def holds(state, objects):\n");
                s.push_str(&unpack);
                let _ = writeln!(s, "    return state.get(a, \"{feature}\") {op} {value:?}");
            }
            Template::Compare { feature, cmp } => {
                match cmp {
                    Comparison::Less => s.push_str(&header(&format!("the {feature} of ?a is below that of ?b"))),
                    Comparison::Close(eps) => {
                        s.push_str(&header(&format!("the {feature} of ?a and ?b differ by less than {eps:?}")))
                    }
                }
                s.push_str("def holds(state, objects):\n");
                s.push_str(&unpack);
                s.push_str(distinct);
                match cmp {
                    Comparison::Less => {
                        let _ = writeln!(s, "    return state.get(a, \"{feature}\") < state.get(b, \"{feature}\")");
                    }
                    Comparison::Close(eps) => {
                        let _ = writeln!(
                            s,
                            "    return abs(state.get(a, \"{feature}\") - state.get(b, \"{feature}\")) < {eps:?}"
                        );
                    }
                }
            }
        }
        Some(s)
    }
}

/// Why [`Pool::add`] refused a candidate.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AddError {
    /// The pool has a candidate of that name (compared case-insensitively; the first stays).
    #[error("a predicate named `{0}` exists")]
    Taken(String),
    /// The name breaks the identifier rule: whichever proposer made it, it would break the
    /// saved model (`(and ?b0)` in its domain, a file name too long for its folder).
    #[error(transparent)]
    BadName(#[from] NameError),
}

/// The append-only candidate pool and the predicate table its ids index.
pub struct Pool {
    cands: Vec<Candidate>,
    table: PredicateTable,
    by_name: FxHashMap<String, CandId>,
    types: std::sync::Arc<TypeTable>,
}

impl Pool {
    /// A pool that starts with the given predicates of `given` (their ids are kept).
    pub fn new(types: std::sync::Arc<TypeTable>, given: &PredicateTable) -> Self {
        let mut pool = Pool { cands: Vec::new(), table: PredicateTable::new(), by_name: FxHashMap::default(), types };
        for (_, p) in given.iter() {
            let c = Candidate {
                name: p.name.clone(),
                params: p.params.clone(),
                template: Template::Given,
                cost: p.arity() as f64 + 1.0,
                provenance: Provenance { origin: "given".into(), ..Provenance::default() },
            };
            // Names of a parsed domain are distinct, and they keep PDDL's own grammar: the
            // identifier rule is for names that a proposer invents.
            pool.insert(c).expect("given predicates have distinct names");
        }
        pool
    }

    pub fn types(&self) -> &std::sync::Arc<TypeTable> {
        &self.types
    }

    /// Adds `cand`, whose name must keep the identifier rule ([`check_name`]) and be new: the
    /// last check before a candidate can reach a saved model, whichever proposer made it.
    pub fn add(&mut self, cand: Candidate) -> Result<CandId, AddError> {
        check_name(&cand.name)?;
        self.insert(cand)
    }

    fn insert(&mut self, cand: Candidate) -> Result<CandId, AddError> {
        if self.by_name.contains_key(&cand.name.to_lowercase()) {
            return Err(AddError::Taken(cand.name));
        }
        let id = self.cands.len() as CandId;
        let kind = if cand.template.is_derived() { PredicateKind::Derived } else { PredicateKind::Primitive };
        let pred = Predicate { name: cand.name.clone(), params: cand.params.clone(), param_names: Vec::new(), kind };
        // The name was checked above; the table and the pool grow together.
        let pid = self.table.add(pred).map_err(|_| AddError::Taken(cand.name.clone()))?;
        debug_assert_eq!(pid.0, id);
        self.by_name.insert(cand.name.to_lowercase(), id);
        self.cands.push(cand);
        Ok(id)
    }

    pub fn get(&self, id: CandId) -> &Candidate {
        &self.cands[id as usize]
    }

    pub fn len(&self) -> usize {
        self.cands.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cands.is_empty()
    }

    pub fn find(&self, name: &str) -> Option<CandId> {
        self.by_name.get(&name.to_lowercase()).copied()
    }

    pub fn iter(&self) -> impl Iterator<Item = (CandId, &Candidate)> {
        self.cands.iter().enumerate().map(|(i, c)| (i as CandId, c))
    }

    /// The predicate table of the whole pool (id = candidate id).
    pub fn table(&self) -> &PredicateTable {
        &self.table
    }

    /// The candidates a derived candidate's rule names, transitively (not itself).
    pub fn dependencies(&self, id: CandId) -> Vec<CandId> {
        let mut out = Vec::new();
        let mut stack = vec![id];
        while let Some(c) = stack.pop() {
            if let Template::Derived { deps, .. } = &self.get(c).template {
                for &d in deps {
                    if d != id && !out.contains(&d) {
                        out.push(d);
                        stack.push(d);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// `set` with every dependency of its members, sorted.
    pub fn closure(&self, set: &[CandId]) -> Vec<CandId> {
        let mut out: Vec<CandId> = set.to_vec();
        for &c in set {
            out.extend(self.dependencies(c));
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    pub fn pred_id(id: CandId) -> PredicateId {
        PredicateId(id)
    }

    /// Objects of `objects` typed for parameter list `params` (every tuple, repeats included).
    pub fn groundings(types: &TypeTable, objects: &Objects, params: &[TypeId]) -> Vec<Vec<vispred_core::ObjectId>> {
        let domains: Vec<Vec<vispred_core::ObjectId>> = params.iter().map(|&t| objects.of_type(types, t)).collect();
        let mut out = vec![Vec::new()];
        for d in &domains {
            out = out
                .into_iter()
                .flat_map(|prefix| {
                    d.iter().map(move |&o| {
                        let mut v = prefix.clone();
                        v.push(o);
                        v
                    })
                })
                .collect();
        }
        out
    }
}
