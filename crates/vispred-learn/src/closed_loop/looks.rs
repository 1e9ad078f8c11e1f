//! The closed loop's looks (docs/design.md §7): what the robot perceives after a step and
//! before a replan, and how it weighs a look against its model's prediction and against
//! other views of the same state.

use std::collections::{BTreeMap, HashMap, HashSet};

use vispred_core::{AbstractState, Episode, GroundAtom, PredicateKind, State};
use vispred_plan::task::GroundAction;
use vispred_plan::validate::successor;

use super::{Loop, flipped, plan_step};
use crate::error::LearnError;
use crate::execute::{TaskOutcome, View};
use crate::problem::problem_over;
use crate::watch::{Watch, primitive};

impl Loop<'_> {
    /// The belief after `done` ran: the model's prediction from `belief`, with the atoms the
    /// monitor watches before `next` (its preconditions) as perceived now. `done`'s effects
    /// are looked at when a step needs them: by then the features alone often decide them
    /// (a block put down is no longer above the one it left), and an effect no step needs
    /// cannot make the rest of the plan fail.
    pub(super) fn look(
        &self,
        episode: &Episode<'_>,
        belief: &AbstractState,
        done: &GroundAction,
        next: &GroundAction,
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let state = episode.state();
        let predicted = self.predict(episode, belief, done);
        let watch = Watch::before(self.domain, &state.objects, (&self.domain.hlas[next.hla], &next.args));
        if watch.is_empty() {
            return Ok(predicted);
        }
        let wanted = watch.groundings(self.domain, &state.objects);
        let view = self.abstractor.look(state, Some(&wanted))?;
        out.reasks += view.reasks;
        let within: HashSet<GroundAtom> = wanted.into_iter().collect();
        let seen = self.confirm(state, &predicted, &view, Some(&within), out)?;
        Ok(watch.update(&predicted, &seen, &view.unsure))
    }

    /// The primitive atoms of `view`, where each atom the view contradicts `belief` on, and
    /// is not sure of, was asked again from `cfg.reask.max` other views: the view's answer
    /// stands only if every look gives it, else the belief's does. `within`: the atoms
    /// the view looked at (all when `None`).
    fn confirm(
        &self,
        state: &State,
        belief: &AbstractState,
        view: &View,
        within: Option<&HashSet<GroundAtom>>,
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let atoms = primitive(self.domain, &view.atoms);
        let differs: Vec<GroundAtom> = atoms
            .iter()
            .filter(|a| !belief.contains(a))
            .chain(belief.iter().filter(|a| !atoms.contains(a)))
            .filter(|a| within.is_none_or(|w| w.contains(a)))
            .filter(|a| !view.unsure.contains(a) && view.confidences.contains_key(a))
            .copied()
            .collect();
        if differs.is_empty() || self.cfg.reask.max == 0 {
            return Ok(atoms);
        }
        let mut against: HashMap<GroundAtom, u32> = differs.iter().map(|a| (*a, 1)).collect();
        for k in 1..=self.cfg.reask.max {
            let again = self.abstractor.reask(state, &differs, k)?;
            out.reasks += again.reasks;
            for a in &differs {
                if again.atoms.contains(a) != belief.contains(a) {
                    *against.entry(*a).or_default() += 1;
                }
            }
        }
        tracing::debug!(?differs, ?against, "closed loop: looks that contradict the belief");
        // The model's prediction after a skill that ran is evidence too: only a view every
        // look agrees on overrules it.
        let looks = 1 + self.cfg.reask.max;
        let overruled: HashSet<GroundAtom> = differs.into_iter().filter(|a| against[a] < looks).collect();
        let mut kept: Vec<GroundAtom> = atoms.iter().filter(|a| !overruled.contains(a)).copied().collect();
        kept.extend(overruled.iter().filter(|a| belief.contains(a)));
        Ok(AbstractState::from_atoms(kept))
    }

    /// After `failed`'s skill failed from `seen`: some precondition the robot saw did not hold.
    pub(super) fn doubt_step(
        &mut self,
        episode: &Episode<'_>,
        seen: &AbstractState,
        failed: &GroundAction,
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let objects = &episode.state().objects;
        let watch = Watch::before(self.domain, objects, (&self.domain.hlas[failed.hla], &failed.args));
        let sure = self.doubts.clone();
        self.doubt(episode, seen, &sure, &watch.groundings(self.domain, objects), out)
    }

    /// After `failed`'s skill failed and its preconditions were doubted: if the view `seen`
    /// still has them hold, it is wrong somewhere they read. The least sure of those atoms
    /// whose other value makes the step inapplicable is assumed the other way round (each
    /// assumption once an episode, as at a dead end); sure atoms are never assumed away, so
    /// a skill that fails for a reason the model does not know leaves the view as it is.
    pub(super) fn explain_failure(
        &mut self,
        episode: &Episode<'_>,
        seen: AbstractState,
        failed: &GroundAction,
    ) -> AbstractState {
        if self.cfg.reask.max == 0 {
            return seen;
        }
        let state = episode.state();
        let problem = problem_over("task", self.domain, &state.objects, &seen, &self.goal);
        let applies = |view: &AbstractState| successor(self.domain, &problem, view, &plan_step(failed)).is_ok();
        let view = primitive(self.domain, &seen);
        if !applies(&view) {
            return seen;
        }
        let watch = Watch::before(self.domain, &state.objects, (&self.domain.hlas[failed.hla], &failed.args));
        let mut doubtful: Vec<(GroundAtom, f64)> = watch
            .groundings(self.domain, &state.objects)
            .into_iter()
            .filter_map(|a| self.doubts.get(&a).map(|c| (a, *c)))
            .filter(|(_, c)| *c < 1.0)
            .collect();
        doubtful.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        for (a, _) in doubtful {
            if self.assumed.contains(&vec![a]) {
                continue;
            }
            let other = flipped(&view, &[a]);
            if !applies(&other) {
                tracing::debug!(assumed = ?a, "closed loop: a failure explained by an unsure atom the other way round");
                self.assumed.insert(vec![a]);
                return self.complete(state, other);
            }
        }
        seen
    }

    /// After a plan that ran (or was empty) without reaching the goal: the goal's atoms in
    /// `seen` are doubtful.
    pub(super) fn doubt_goal(
        &mut self,
        episode: &Episode<'_>,
        seen: &AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let objects = &episode.state().objects;
        let goal = Watch::of(self.domain, objects, &self.goal).groundings(self.domain, objects);
        let sure = self.doubts.clone();
        self.doubt(episode, seen, &sure, &goal, out)
    }

    /// The atoms in `doubtful` asked again from up to `cfg.reask.max` other views; each takes
    /// what the looks (`seen`'s, of confidences `sure`, included) say of it, weighed by their
    /// confidences: the sum of each answer's log-odds, ±ln(c / (1 − c)), which is what
    /// independent calibrated answers make of it; a tie keeps `seen`'s.
    fn doubt(
        &mut self,
        episode: &Episode<'_>,
        seen: &AbstractState,
        sure: &BTreeMap<GroundAtom, f64>,
        doubtful: &[GroundAtom],
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let state = episode.state();
        if doubtful.is_empty() || self.cfg.reask.max == 0 {
            return Ok(seen.clone());
        }
        let vote = |holds: bool, c: Option<&f64>| if holds { log_odds(c) } else { -log_odds(c) };
        let mut score: HashMap<GroundAtom, f64> =
            doubtful.iter().map(|a| (*a, vote(seen.contains(a), sure.get(a)))).collect();
        for _ in 0..self.cfg.reask.max {
            self.views = self.views.saturating_add(1);
            let again = self.abstractor.reask(state, doubtful, self.views)?;
            out.reasks += again.reasks;
            for a in doubtful {
                *score.entry(*a).or_default() += vote(again.atoms.contains(a), again.confidences.get(a));
            }
        }
        let mut atoms = primitive(self.domain, seen);
        for (a, x) in score {
            if x > 0.0 {
                atoms.insert(a);
            } else if x < 0.0 {
                atoms.remove(&a);
            }
        }
        Ok(self.complete(state, atoms))
    }

    /// A new look in which every atom perception was less than sure of is asked again from
    /// other views, each taking what most looks say of it; `None` when nothing was unsure or
    /// the view is `seen` again.
    pub(super) fn relook(
        &mut self,
        episode: &Episode<'_>,
        seen: &AbstractState,
        out: &mut TaskOutcome,
    ) -> Result<Option<AbstractState>, LearnError> {
        let state = episode.state();
        let first = self.abstractor.look(state, None)?;
        out.reasks += first.reasks;
        self.doubts.clone_from(&first.confidences);
        let doubtful: Vec<GroundAtom> = first
            .confidences
            .keys()
            .filter(|a| self.domain.predicates.pred(a.pred).kind == PredicateKind::Primitive)
            .copied()
            .collect();
        if doubtful.is_empty() {
            return Ok(None);
        }
        let view = self.doubt(episode, &first.atoms, &first.confidences, &doubtful, out)?;
        tracing::debug!(doubtful = doubtful.len(), changed = view != *seen, "closed loop: no plan, looked again");
        Ok((view != *seen).then_some(view))
    }

    /// A whole new look at the episode's state (the view a replan starts from). An atom
    /// perception stays unsure of keeps what `belief` (the model's prediction) says of it,
    /// when there is one; else it is false, as an atom no program found true.
    pub(super) fn look_all(
        &mut self,
        episode: &Episode<'_>,
        belief: Option<&AbstractState>,
        out: &mut TaskOutcome,
    ) -> Result<AbstractState, LearnError> {
        let state = episode.state();
        let view = self.abstractor.look(state, None)?;
        out.reasks += view.reasks;
        self.doubts.clone_from(&view.confidences);
        let Some(belief) = belief else { return Ok(view.atoms) };
        let confirmed = self.confirm(state, belief, &view, None, out)?;
        let mut atoms: Vec<GroundAtom> = confirmed.iter().filter(|a| !view.unsure.contains(a)).copied().collect();
        atoms.extend(view.unsure.iter().filter(|a| belief.contains(a)).copied());
        let primitive = AbstractState::from_atoms(atoms);
        Ok(self.complete(state, primitive))
    }
}

impl Loop<'_> {
    /// What the model predicts after `done` ran from `belief` (`belief` itself if the model
    /// would not have run it).
    pub(super) fn predict(&self, episode: &Episode<'_>, belief: &AbstractState, done: &GroundAction) -> AbstractState {
        let problem = problem_over("task", self.domain, &episode.state().objects, belief, &self.goal);
        successor(self.domain, &problem, belief, &plan_step(done)).unwrap_or_else(|_| belief.clone())
    }

    /// `primitive` with the model's derived atoms completed.
    pub(super) fn complete(&self, state: &State, primitive: AbstractState) -> AbstractState {
        if self.domain.derived.is_empty() {
            primitive
        } else {
            self.domain.derived.evaluate(&primitive, &state.objects, &state.types, &self.domain.predicates)
        }
    }
}

/// How much an answer of confidence `c` says (none: sure), capped so that a sure answer does
/// not outvote every other look.
fn log_odds(c: Option<&f64>) -> f64 {
    let c = c.copied().unwrap_or(1.0).clamp(0.5, 0.99);
    (c / (1.0 - c)).ln()
}
