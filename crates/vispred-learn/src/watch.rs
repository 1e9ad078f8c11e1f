//! What the closed-loop monitor looks at after a step (docs/design.md §7): the next step's
//! preconditions, over the objects they name. Everything else the robot believes is the
//! model's prediction, the executed HLA's effects included: an effect is looked at when a
//! step needs it, as that step's precondition (and the goal by the true state at the end).
//! Perceiving only these atoms keeps the questions per step small, and a model whose frame
//! is wrong about an atom no step reads is not caught out by it.

use std::collections::BTreeSet;

use vispred_core::{
    AbstractState, CountExpr, Domain, Formula, GroundAtom, Hla, ObjectId, Objects, PredicateId, PredicateKind, Slot,
    VarDecl,
};

/// The atoms to perceive: ground atoms, and predicates to perceive whole (an atom under a
/// quantifier or a count, or one a derived predicate reads, has no single grounding).
/// Derived predicates are never in it: they are completed from the primitive atoms.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Watch {
    pub atoms: BTreeSet<GroundAtom>,
    pub preds: BTreeSet<PredicateId>,
}

impl Watch {
    /// The preconditions of `step` over its objects: what the robot looks at before running
    /// it, and what makes a failed skill doubtful.
    pub fn before(domain: &Domain, objects: &Objects, step: (&Hla, &[ObjectId])) -> Watch {
        let mut w = Watch::default();
        let by_type = objects.by_type(&domain.types);
        let (hla, args) = step;
        let mut binding = vec![ObjectId(0); hla.vars.len()];
        binding[..args.len()].copy_from_slice(args);
        let mut g = Grounder { domain, by_type: &by_type, out: &mut w, expanded: BTreeSet::new() };
        g.formula(&hla.pre, &hla.vars, &mut binding);
        w.expand_derived(domain, &by_type);
        w
    }

    /// `atoms` (derived ones through their rules).
    pub fn of(domain: &Domain, objects: &Objects, atoms: &[GroundAtom]) -> Watch {
        let mut w = Watch { atoms: atoms.iter().copied().collect(), preds: BTreeSet::new() };
        w.expand_derived(domain, &objects.by_type(&domain.types));
        w
    }

    /// Whether nothing is to be perceived.
    pub fn is_empty(&self) -> bool {
        self.atoms.is_empty() && self.preds.is_empty()
    }

    /// Every ground atom the watch covers in a state with `objects`: its atoms, and every
    /// type-consistent grounding of its whole predicates.
    pub fn groundings(&self, domain: &Domain, objects: &Objects) -> Vec<GroundAtom> {
        let by_type = objects.by_type(&domain.types);
        let mut out: BTreeSet<GroundAtom> = self.atoms.clone();
        for &p in &self.preds {
            let params = &domain.predicates.pred(p).params;
            let mut tuples: Vec<Vec<ObjectId>> = vec![Vec::new()];
            for t in params {
                let options = by_type.get(t.index()).map(Vec::as_slice).unwrap_or(&[]);
                tuples = tuples
                    .into_iter()
                    .flat_map(|prefix| {
                        options.iter().map(move |&o| {
                            let mut v = prefix.clone();
                            v.push(o);
                            v
                        })
                    })
                    .collect();
            }
            out.extend(tuples.iter().map(|args| GroundAtom::new(p, args)));
        }
        out.into_iter().collect()
    }

    /// `belief` with what `seen` says of the watched atoms (both primitive atom sets), but
    /// for those perception was `unsure` of: there the belief stays.
    pub fn update(&self, belief: &AbstractState, seen: &AbstractState, unsure: &[GroundAtom]) -> AbstractState {
        let watched = |a: &GroundAtom| (self.preds.contains(&a.pred) || self.atoms.contains(a)) && !unsure.contains(a);
        let mut out: Vec<GroundAtom> = belief.iter().filter(|a| !watched(a)).cloned().collect();
        out.extend(seen.iter().filter(|a| watched(a)).cloned());
        AbstractState::from_atoms(out)
    }

    /// Replaces derived atoms by the primitive atoms their rules read under the atom's
    /// binding, and derived predicates watched whole by the predicates they read.
    fn expand_derived(&mut self, domain: &Domain, by_type: &[Vec<ObjectId>]) {
        let derived = |p: PredicateId| domain.predicates.pred(p).kind != PredicateKind::Primitive;
        let ground: Vec<GroundAtom> = self.atoms.iter().filter(|a| derived(a.pred)).cloned().collect();
        let mut g = Grounder { domain, by_type, out: self, expanded: BTreeSet::new() };
        for a in ground {
            g.derived(&a);
        }
        let mut todo: Vec<PredicateId> = self.preds.iter().copied().filter(|&p| derived(p)).collect();
        let mut done = BTreeSet::new();
        while let Some(p) = todo.pop() {
            if !done.insert(p) {
                continue;
            }
            for rule in domain.derived.rules().iter().filter(|r| r.pred == p) {
                rule.body.visit_predicates(&mut |q, _| {
                    if derived(q) {
                        todo.push(q);
                    } else {
                        self.preds.insert(q);
                    }
                });
            }
        }
        self.atoms.retain(|a| !derived(a.pred));
        self.preds.retain(|&p| !derived(p));
    }
}

/// Grounds what a formula reads under a binding, quantifiers and counts over every object
/// of their types, derived atoms through their rules.
struct Grounder<'a> {
    domain: &'a Domain,
    by_type: &'a [Vec<ObjectId>],
    out: &'a mut Watch,
    /// Derived atoms already expanded (recursive rules, such as a transitive closure).
    expanded: BTreeSet<GroundAtom>,
}

impl Grounder<'_> {
    fn formula(&mut self, f: &Formula, vars: &[VarDecl], binding: &mut [ObjectId]) {
        match f {
            Formula::Atom(a) => {
                let atom = a.ground(binding);
                if self.domain.predicates.pred(atom.pred).kind == PredicateKind::Primitive {
                    self.out.atoms.insert(atom);
                } else {
                    self.derived(&atom);
                }
            }
            Formula::Eq(..) => {}
            Formula::Not(g) => self.formula(g, vars, binding),
            Formula::And(gs) | Formula::Or(gs) => gs.iter().for_each(|g| self.formula(g, vars, binding)),
            Formula::Imply(a, b) => {
                self.formula(a, vars, binding);
                self.formula(b, vars, binding);
            }
            Formula::Exists(slots, g) | Formula::Forall(slots, g) => self.each(slots, g, vars, binding),
            Formula::Compare(_, a, b) => {
                for c in [a, b] {
                    if let CountExpr::Count { vars: slots, body } = c {
                        self.each(slots, body, vars, binding);
                    }
                }
            }
        }
    }

    /// `f` under every binding of `slots`.
    fn each(&mut self, slots: &[Slot], f: &Formula, vars: &[VarDecl], binding: &mut [ObjectId]) {
        let Some((&first, rest)) = slots.split_first() else { return self.formula(f, vars, binding) };
        let ty = vars[first as usize].ty;
        for &o in self.by_type.get(ty.index()).map(Vec::as_slice).unwrap_or(&[]) {
            binding[first as usize] = o;
            self.each(rest, f, vars, binding);
        }
    }

    /// What the rules of a derived atom read.
    fn derived(&mut self, atom: &GroundAtom) {
        if !self.expanded.insert(*atom) {
            return;
        }
        for rule in self.domain.derived.rules().iter().filter(|r| r.pred == atom.pred) {
            let mut binding = vec![ObjectId(0); rule.vars.len()];
            for (slot, o) in binding.iter_mut().zip(atom.args.iter()) {
                *slot = o;
            }
            self.formula(&rule.body, &rule.vars, &mut binding);
        }
    }
}

/// The primitive atoms of `state` (derived ones are recomputed from them where needed).
pub fn primitive(domain: &Domain, state: &AbstractState) -> AbstractState {
    state.restricted(|p| domain.predicates.pred(p).kind == PredicateKind::Primitive)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOMAIN: &str = "(define (domain d) (:requirements :strips :typing :derived-predicates)
      (:types box)
      (:predicates (open ?b - box) (full ?b - box) (shut ?b - box) (anyfull))
      (:derived (anyfull) (exists (?x - box) (full ?x)))
      (:action fill :parameters (?b - box) :precondition (and (open ?b) (not (full ?b)))
         :effect (and (full ?b)))
      (:action close :parameters (?b - box) :precondition (and (anyfull) (open ?b))
         :effect (and (shut ?b) (not (open ?b)))))";

    fn domain() -> Domain {
        vispred_plan::pddl::parse_domain(DOMAIN, "watch/test/domain.pddl").unwrap()
    }

    #[test]
    fn a_steps_preconditions_are_watched_over_their_objects() {
        let d = domain();
        let close = &d.hlas[1];
        let box_ty = d.types.get("box").unwrap();
        let mut objects = vispred_core::Objects::new();
        let b1 = objects.add("b1", box_ty, 0).unwrap();
        let b2 = objects.add("b2", box_ty, 1).unwrap();
        let w = Watch::before(&d, &objects, (close, &[b1]));
        let p = |n: &str| d.predicates.get(n).unwrap();
        // close's (open b1); the derived `anyfull` is read through `full` of every box, which
        // its rule quantifies over.
        let atom = |n: &str, o| GroundAtom::new(p(n), &[o]);
        assert_eq!(w.atoms, [atom("full", b1), atom("full", b2), atom("open", b1)].into_iter().collect());
        assert!(w.preds.is_empty(), "{:?}", w.preds);
        assert!(!w.atoms.iter().any(|a| a.pred == p("anyfull")));
    }

    #[test]
    fn an_update_keeps_the_prediction_off_the_watch_and_takes_the_view_on_it() {
        let d = domain();
        let p = |n: &str| d.predicates.get(n).unwrap();
        let (b1, b2) = ([ObjectId(1)], [ObjectId(2)]);
        let w = Watch { atoms: [GroundAtom::new(p("open"), &b1)].into_iter().collect(), preds: BTreeSet::new() };
        let belief = AbstractState::from_atoms(vec![GroundAtom::new(p("open"), &b1), GroundAtom::new(p("shut"), &b2)]);
        // The view says b1 is not open and b2 is not shut: only the watched atom changes.
        let seen = AbstractState::from_atoms(vec![GroundAtom::new(p("open"), &b2)]);
        let after = w.update(&belief, &seen, &[]);
        assert_eq!(after, AbstractState::from_atoms(vec![GroundAtom::new(p("shut"), &b2)]));
        // Unsure of b1's lid: the belief keeps it open.
        assert_eq!(w.update(&belief, &seen, &[GroundAtom::new(p("open"), &b1)]), belief);
    }
}
