//! When the loop proposes, with which strategy, and when it stops (docs/design.md §1).

use super::Learned;
use crate::propose::Strategy;
use crate::trace::StopReason;

/// What an exploration measured: the solve rate ρ, the failed plans ν (blocking
/// preconditions a test refuted included), and whether blocking preconditions were tested
/// or left untested (either way the data may still change the model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Outcome {
    pub solve_rate: f64,
    pub failed_plans: usize,
    pub untested: bool,
}

/// Proposal rounds run at the first iteration and after one that did not improve on the
/// exploration before it (ρ fell, or tied without fewer failed plans); rounds alternate
/// strategies, starting from the configured one. An iteration that does not propose ranks
/// candidates by the last round's strategy.
pub(super) struct Schedule {
    first: Strategy,
    rounds: usize,
    strategy: Strategy,
    last: Outcome,
    stalled: bool,
    stagnant: bool,
}

impl Schedule {
    /// The schedule after the first exploration, which measured `start`.
    pub fn new(first: Strategy, start: Outcome) -> Self {
        Schedule { first, rounds: 0, strategy: first, last: start, stalled: false, stagnant: false }
    }

    /// Whether iteration `ite` (from 1) proposes, and the strategy it follows.
    pub fn next(&mut self, ite: usize) -> (bool, Strategy) {
        let proposes = ite == 1 || self.stalled;
        if proposes {
            self.strategy = if self.rounds.is_multiple_of(2) { self.first } else { other(self.first) };
            self.rounds += 1;
        }
        (proposes, self.strategy)
    }

    /// The iteration's exploration measured `now`; `kept` says whether its selection was
    /// the previous one.
    pub fn explored(&mut self, now: Outcome, kept: bool) {
        self.stalled = now.solve_rate < self.last.solve_rate
            || (now.solve_rate == self.last.solve_rate && now.failed_plans >= self.last.failed_plans);
        self.stagnant = kept && now.solve_rate <= self.last.solve_rate;
        self.last = now;
    }

    /// Whether the last iteration changed nothing the model plans with — the same selection,
    /// no better ρ — so that the next exploration must look for plans not tried before (the
    /// same plans would record the same data, and the next selection would repeat it).
    pub fn stagnant(&self) -> bool {
        self.stagnant
    }
}

fn other(s: Strategy) -> Strategy {
    match s {
        Strategy::Discrimination => Strategy::Transitions,
        Strategy::Transitions => Strategy::Discrimination,
    }
}

/// Why the loop stops after an iteration whose exploration measured `now` (`best` already
/// updated with it), if it does: no plan failed at the best solve rate and no blocking
/// precondition is left untested, or the VLM's budget is spent.
pub(super) fn stop_reason(now: Outcome, best: &Learned, vlm_spent: bool) -> Option<StopReason> {
    if now.failed_plans == 0 && !now.untested && now.solve_rate == best.solve_rate {
        Some(StopReason::NoFailedPlans)
    } else if vlm_spent {
        Some(StopReason::VlmBudgetSpent)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(solve_rate: f64, failed_plans: usize) -> Outcome {
        Outcome { solve_rate, failed_plans, untested: false }
    }

    fn best(solve_rate: f64, failed_plans: usize) -> Learned {
        Learned {
            set: vec![],
            hlas: vec![],
            solve_rate,
            failed_plans,
            iterations: 0,
            interactions: 0,
            stop_reason: None,
        }
    }

    #[test]
    fn proposes_first_and_after_no_improvement_alternating_strategies() {
        let mut s = Schedule::new(Strategy::Transitions, at(0.0, 5));
        assert_eq!(s.next(1), (true, Strategy::Transitions));
        s.explored(at(0.5, 3), false);
        assert_eq!(s.next(2), (false, Strategy::Transitions), "it improved: no round");
        s.explored(at(0.5, 3), false);
        assert_eq!(s.next(3), (true, Strategy::Discrimination), "a tie without fewer failed plans stalls");
        s.explored(at(0.25, 0), false);
        assert_eq!(s.next(4), (true, Strategy::Transitions), "a lower solve rate stalls; rounds alternate");
        s.explored(at(0.25, 0), false);
        assert_eq!(s.next(5), (true, Strategy::Discrimination));
        s.explored(at(0.5, 9), false);
        assert_eq!(s.next(6), (false, Strategy::Discrimination), "a higher solve rate is progress whatever ν");
    }

    #[test]
    fn an_iteration_that_kept_its_selection_without_a_better_solve_rate_is_stagnant() {
        let mut s = Schedule::new(Strategy::Transitions, at(0.5, 10));
        assert!(!s.stagnant(), "nothing ran yet");
        s.explored(at(0.5, 8), true);
        assert!(s.stagnant(), "the same selection, the same ρ (fewer failed plans do not count: the plans repeat)");
        s.explored(at(0.75, 8), true);
        assert!(!s.stagnant(), "ρ rose");
        s.explored(at(0.5, 8), false);
        assert!(!s.stagnant(), "the selection moved");
        s.explored(at(0.25, 8), true);
        assert!(s.stagnant(), "ρ fell with the same selection");
    }

    #[test]
    fn stops_when_no_plan_fails_at_the_best_solve_rate_or_the_budget_is_spent() {
        assert_eq!(stop_reason(at(1.0, 0), &best(1.0, 0), false), Some(StopReason::NoFailedPlans));
        assert_eq!(stop_reason(at(0.5, 0), &best(1.0, 2), false), None, "below the best solve rate");
        assert_eq!(stop_reason(at(1.0, 1), &best(1.0, 1), false), None, "a plan failed");
        assert_eq!(stop_reason(at(1.0, 1), &best(1.0, 1), true), Some(StopReason::VlmBudgetSpent));
        assert_eq!(stop_reason(at(1.0, 0), &best(1.0, 0), true), Some(StopReason::NoFailedPlans));
    }

    #[test]
    fn the_loop_goes_on_while_blocking_preconditions_were_tested_or_are_left() {
        let tested = Outcome { untested: true, ..at(0.4, 0) };
        assert_eq!(stop_reason(tested, &best(0.4, 0), false), None, "a blocker test ran: the data changed");
        assert_eq!(stop_reason(tested, &best(0.4, 0), true), Some(StopReason::VlmBudgetSpent));
        assert_eq!(stop_reason(at(0.4, 0), &best(0.4, 0), false), Some(StopReason::NoFailedPlans));
    }

    #[test]
    fn a_model_is_beaten_by_a_higher_solve_rate_or_fewer_failed_plans() {
        let b = best(0.5, 3);
        assert!(b.beaten_by(at(0.75, 10)));
        assert!(b.beaten_by(at(0.5, 2)));
        assert!(!b.beaten_by(at(0.5, 3)));
        assert!(!b.beaten_by(at(0.25, 0)));
    }
}
