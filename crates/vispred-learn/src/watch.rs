//! What the closed-loop monitor looks at after a step (docs/design.md §7): the executed
//! HLA's effects and the next step's preconditions, over the objects they name. Everything
//! else the robot believes is the model's prediction; perceiving only these atoms keeps the
//! questions per step small, and a model whose frame is wrong about an atom no step reads is
//! not caught out by it.

use std::collections::BTreeSet;

use vispred_core::{
    AbstractState, CountExpr, Domain, Formula, GroundAtom, Hla, LiftedAtom, ObjectId, Objects, PredicateId,
    PredicateKind, Term,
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
    /// What to perceive after running `done` with `done_args`, when `next` (if any) is the
    /// plan's next step.
    pub fn after(domain: &Domain, done: (&Hla, &[ObjectId]), next: Option<(&Hla, &[ObjectId])>) -> Watch {
        let mut w = Watch::default();
        let (hla, args) = done;
        for a in hla.add.iter().chain(&hla.del) {
            w.lifted(a, hla.num_params, args);
        }
        for e in &hla.effects {
            // Conditional effects depend on their condition: perceive what they touch whole.
            for a in e.add.iter().chain(&e.del) {
                w.preds.insert(a.pred);
            }
        }
        if let Some((hla, args)) = next {
            w.formula(&hla.pre, hla.num_params, args, false);
        }
        w.expand_derived(domain);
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

    /// `belief` with what `seen` says of the watched atoms (both primitive atom sets).
    pub fn update(&self, belief: &AbstractState, seen: &AbstractState) -> AbstractState {
        let mut out: Vec<GroundAtom> =
            belief.iter().filter(|a| !self.preds.contains(&a.pred) && !self.atoms.contains(a)).cloned().collect();
        out.extend(seen.iter().filter(|a| self.preds.contains(&a.pred) || self.atoms.contains(a)).cloned());
        AbstractState::from_atoms(out)
    }

    fn lifted(&mut self, a: &LiftedAtom, num_params: usize, args: &[ObjectId]) {
        let ground = a.args.iter().all(|t| match t {
            Term::Var(s) => (*s as usize) < num_params,
            Term::Const(_) => true,
        });
        if ground {
            self.atoms.insert(a.ground(args));
        } else {
            self.preds.insert(a.pred);
        }
    }

    /// The atoms of a precondition; `nested` once inside a quantifier or a count.
    fn formula(&mut self, f: &Formula, num_params: usize, args: &[ObjectId], nested: bool) {
        match f {
            Formula::Atom(a) if !nested => self.lifted(a, num_params, args),
            Formula::Atom(a) => {
                self.preds.insert(a.pred);
            }
            Formula::Eq(..) => {}
            Formula::Not(g) => self.formula(g, num_params, args, nested),
            Formula::And(gs) | Formula::Or(gs) => gs.iter().for_each(|g| self.formula(g, num_params, args, nested)),
            Formula::Imply(a, b) => {
                self.formula(a, num_params, args, nested);
                self.formula(b, num_params, args, nested);
            }
            Formula::Exists(_, g) | Formula::Forall(_, g) => self.formula(g, num_params, args, true),
            Formula::Compare(_, a, b) => {
                for c in [a, b] {
                    if let CountExpr::Count { body, .. } = c {
                        self.formula(body, num_params, args, true);
                    }
                }
            }
        }
    }

    /// Replaces derived predicates (ground or whole) by the predicates their rules read,
    /// transitively.
    fn expand_derived(&mut self, domain: &Domain) {
        let derived = |p: PredicateId| domain.predicates.pred(p).kind != PredicateKind::Primitive;
        let mut todo: Vec<PredicateId> =
            self.atoms.iter().map(|a| a.pred).chain(self.preds.iter().copied()).filter(|&p| derived(p)).collect();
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
    fn the_effects_and_the_next_preconditions_are_watched_over_their_objects() {
        let d = domain();
        let (fill, close) = (&d.hlas[0], &d.hlas[1]);
        let b = [ObjectId(1)];
        let w = Watch::after(&d, (fill, &b), Some((close, &b)));
        let p = |n: &str| d.predicates.get(n).unwrap();
        // fill's effect (full b1) and close's (open b1) ground; the derived `anyfull` is read
        // through `full`, which it quantifies over: `full` whole.
        assert_eq!(w.atoms, [GroundAtom::new(p("full"), &b), GroundAtom::new(p("open"), &b)].into_iter().collect());
        assert_eq!(w.preds, [p("full")].into_iter().collect());
        assert!(!w.preds.contains(&p("anyfull")));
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
        let after = w.update(&belief, &seen);
        assert_eq!(after, AbstractState::from_atoms(vec![GroundAtom::new(p("shut"), &b2)]));
    }
}
