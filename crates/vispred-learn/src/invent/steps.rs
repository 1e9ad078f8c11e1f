//! The loop's steps: explore (and probe), propose, select and learn HLAs, record the curve.

use vispred_core::{AbstractState, GroundAtom};

use super::checkpoint::Recorded;
use super::explain::{self, Tested};
use super::schedule::Outcome;
use super::{Invention, Iteration, Observer};
use crate::blockers::{Blocked, BlockerSearch, find_blocker_tests};
use crate::candidate::CandId;
use crate::data::{Dataset, StateIx};
use crate::error::LearnError;
use crate::explore::{ExploreModel, ExploreOutcome, explore, initial_state, replay};
use crate::model::{model_domain, model_predicates};
use crate::operators::{Abstracted, HlaInputs, learn_hlas};
use crate::probe::{Probe, ProbeResult, plan_probes, run_probes};
use crate::propose::vlm::dialogue::DialogueError;
use crate::propose::{Focus, RoundInput, Strategy, eligible, rank};
use crate::select::{ScoreKind, Scorer, classify_records, select};
use crate::trace::TraceEvent;
use crate::walk::{Walk, Walked, replay_walk, take_walk};

/// Blocker tests with what each tests, and the tasks no relaxation of the model plans for.
type BlockerTests = (Vec<(Probe, Option<Tested>)>, Vec<usize>);

/// Counts a walk into an exploration's outcome: one that reached the goal showed the model
/// wrong to find no plan, like a failed plan.
fn count_walk(out: &mut ExploreOutcome, walked: Walked) {
    out.interactions += walked.interactions;
    out.walks += 1;
    if walked.reached_goal {
        out.walks_reached += 1;
        out.failed_plans += 1;
    }
}

/// What an iteration decided, for its line of the curve.
pub(super) struct Decisions {
    pub proposed: bool,
    pub strategy: Strategy,
    pub kind: ScoreKind,
    pub score: f64,
}

impl Invention<'_> {
    /// Explores with the current model, or (resuming) replays recorded plans; then, when the
    /// model looks done, tests the preconditions that block tasks it found no plan for and
    /// probes dropped ones, and records the exploration in the checkpoint.
    pub(super) fn explore(
        &mut self,
        ite: usize,
        recorded: Option<Recorded<'_>>,
        novel: bool,
        obs: &mut dyn Observer,
    ) -> Result<ExploreOutcome, LearnError> {
        obs.phase("exploration", self.world.tasks.len());
        let mut out = match recorded {
            Some(r) => {
                replay(self.world.env, &self.world.tasks, r.plans, r.relaxed, &mut self.data, &mut self.renders)?
            }
            None => self.explore_with_model(novel, obs)?,
        };
        out.novel = novel;
        // Tests and probes examine a model that looks done — no plan failed, at the best
        // solve rate so far, so the loop would stop on it: before that, the failed plans are
        // evidence enough, and probe failures in mid-learning only shifted the selection
        // (Coffee, seeds 1–3, lost every test task).
        let looks_done = out.failed_plans == 0 && self.outcome(&out).solve_rate >= self.best.solve_rate;
        let (tests, probes, beyond) = match recorded {
            Some(r) => {
                out.blockers_left = r.blockers_left;
                (
                    r.tests.iter().map(|p| (p.clone(), None)).collect(),
                    r.probes.iter().map(|p| (p.clone(), None)).collect(),
                    Vec::new(),
                )
            }
            None if looks_done => {
                let (tests, beyond) = self.blocker_tests(&mut out)?;
                (tests, self.plan_probes(), beyond)
            }
            None => (Vec::new(), Vec::new(), Vec::new()),
        };
        self.run_tests(ite, &tests, &mut out, obs)?;
        let walks = match recorded {
            Some(r) => self.replay_walks(r.walks, &mut out)?,
            None => self.take_walks(&beyond, &mut out)?,
        };
        let probes_only: Vec<Probe> = probes.iter().map(|(p, _)| p.clone()).collect();
        let probed =
            run_probes(self.world.env, &self.world.tasks, &probes_only, &mut self.data, &mut self.renders, false)?;
        out.interactions += probed.interactions;
        out.failed_plans += probed.failed;
        (out.probes, out.failed_probes) = (probes.len(), probed.failed);
        self.log.interactions += out.interactions;
        let tests_only: Vec<Probe> = tests.iter().map(|(p, _)| p.clone()).collect();
        self.log.checkpoint.record_exploration(Recorded {
            plans: &out.plans,
            relaxed: &out.relaxed,
            tests: &tests_only,
            blockers_left: out.blockers_left,
            probes: &probes_only,
            walks: &walks,
        });
        for ((probe, why), result) in probes.iter().zip(&probed.results) {
            obs.trace(&explain::probe(ite, &self.world.tasks, probe, why.as_ref(), *result, false));
        }
        obs.trace(&explain::explored(ite, &out, self.outcome(&out).solve_rate, &self.data));
        Ok(out)
    }

    /// Runs blocker tests and counts them into `out`: a test whose skill succeeded refuted
    /// the model, like a failed plan.
    fn run_tests(
        &mut self,
        ite: usize,
        tests: &[(Probe, Option<Tested>)],
        out: &mut ExploreOutcome,
        obs: &mut dyn Observer,
    ) -> Result<(), LearnError> {
        let probes: Vec<Probe> = tests.iter().map(|(p, _)| p.clone()).collect();
        let ran = run_probes(self.world.env, &self.world.tasks, &probes, &mut self.data, &mut self.renders, true)?;
        let wrong = ran.results.iter().filter(|r| **r == ProbeResult::Succeeded).count();
        out.interactions += ran.interactions;
        out.failed_plans += wrong;
        (out.blocker_tests, out.blockers_wrong) = (tests.len(), wrong);
        for ((probe, why), result) in tests.iter().zip(&ran.results) {
            obs.trace(&explain::probe(ite, &self.world.tasks, probe, why.as_ref(), *result, true));
        }
        Ok(())
    }

    /// One walk from each task of `beyond` (in order) that has walks left, up to the
    /// exploration's cap, counted into `out`.
    fn take_walks(&mut self, beyond: &[usize], out: &mut ExploreOutcome) -> Result<Vec<Walk>, LearnError> {
        let cfg = &self.cfg.explore;
        let mut taken = self.log.checkpoint.walks_per_task(self.world.tasks.len());
        let mut walks = Vec::new();
        for &t in beyond {
            if walks.len() >= cfg.walks {
                break;
            }
            let Some(n) = taken.get_mut(t).filter(|n| **n < cfg.walks_per_task) else { continue };
            let (env, tasks) = (self.world.env, &self.world.tasks);
            let (walk, walked) = take_walk(env, tasks, t, *n, cfg.walk_length, &mut self.data, &mut self.renders)?;
            *n += 1;
            // A walk that ran nothing (its task's goal held already) learned nothing.
            if walk.skills.is_empty() {
                continue;
            }
            tracing::debug!(task = t, skills = walk.skills.len(), reached = walked.reached_goal, "walk");
            count_walk(out, walked);
            walks.push(walk);
        }
        Ok(walks)
    }

    /// Replays recorded walks (resuming), counted into `out`.
    fn replay_walks(&mut self, walks: &[Walk], out: &mut ExploreOutcome) -> Result<Vec<Walk>, LearnError> {
        for w in walks {
            let walked = replay_walk(self.world.env, &self.world.tasks, w, &mut self.data, &mut self.renders)?;
            count_walk(out, walked);
        }
        Ok(walks.to_vec())
    }

    /// The tests of the preconditions that block the tasks `out` found no plan for, with
    /// what each tests, and the tasks no relaxation of the model plans for; notes in `out`
    /// whether untested blockers were left past the cap.
    fn blocker_tests(&mut self, out: &mut ExploreOutcome) -> Result<BlockerTests, LearnError> {
        let max = self.cfg.explore.blocker_tests;
        let mut tested = vec![0usize; out.plans.len()];
        for p in self.log.checkpoint.blocker_tests.iter().flatten() {
            // A checkpoint's task index is input: one out of range counts for no task.
            if let Some(n) = tested.get_mut(p.0) {
                *n += 1;
            }
        }
        let budget = self.cfg.explore.blocker_tests_per_task;
        let unplanned: Vec<usize> =
            (0..out.plans.len()).filter(|&t| out.plans[t].is_empty() && tested[t] < budget).collect();
        if max == 0 || unplanned.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        let (domain, to_model) = model_domain(&self.pool, &self.model.set, &self.model.hlas)?;
        let preds = model_predicates(&self.pool, &self.model.set, &self.model.hlas);
        self.update_truths(Some(&preds));
        let mut blocked = Vec::new();
        for t in unplanned {
            let init = initial_state(self.world.env, &mut self.renders, &self.world.tasks[t])?;
            let init = self.data.add_state(&init);
            let atoms: Vec<GroundAtom> = self
                .truths
                .state_atoms(&preds, init)
                .into_iter()
                .filter_map(|a| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args }))
                .collect();
            blocked.push(Blocked { task: t, init, atoms: AbstractState::from_atoms(atoms) });
        }
        let search = BlockerSearch {
            env: self.world.env,
            tasks: &self.world.tasks,
            data: &self.data,
            domain: &domain,
            hlas: &self.model.hlas,
            given: &self.model.given,
            cfg: &self.cfg.explore,
        };
        let found = find_blocker_tests(&search, &blocked, max)?;
        out.blockers_left = found.more;
        let (pool, hlas) = (&self.pool, &self.model.hlas);
        let tests = found
            .tests
            .into_iter()
            .map(|b| {
                let why = Tested::of(pool, hlas, b.hla, b.precondition.as_ref());
                (b.probe, Some(why))
            })
            .collect();
        Ok((tests, found.beyond))
    }

    /// ρ and ν of an exploration.
    pub(super) fn outcome(&self, out: &ExploreOutcome) -> Outcome {
        let n = self.world.tasks.len().max(1) as f64;
        Outcome {
            solve_rate: out.solved as f64 / n,
            failed_plans: out.failed_plans,
            untested: out.blocker_tests > 0 || out.blockers_left || out.walks > 0,
        }
    }

    /// Streams plans from the current model for every task (and from the relaxed model, if
    /// configured, where it finds none) and runs them.
    fn explore_with_model(&mut self, novel: bool, obs: &mut dyn Observer) -> Result<ExploreOutcome, LearnError> {
        let (domain, to_model) = model_domain(&self.pool, &self.model.set, &self.model.hlas)?;
        let preds = model_predicates(&self.pool, &self.model.set, &self.model.hlas);
        let relaxed = if self.cfg.explore.relaxed_when_stuck { self.relaxed_domain(&preds)? } else { None };
        let (world, pool, truths) = (&self.world, &self.pool, &mut self.truths);
        let mut abstract_init = |data: &mut Dataset, s: StateIx| -> Result<AbstractState, LearnError> {
            truths.update(&world.truth_context(pool, data), Some(&preds));
            let atoms: Vec<GroundAtom> = truths
                .state_atoms(&preds, s)
                .into_iter()
                .filter_map(|a| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args }))
                .collect();
            Ok(AbstractState::from_atoms(atoms))
        };
        let model =
            ExploreModel { domain: &domain, relaxed: relaxed.as_ref(), abstract_init: &mut abstract_init, novel };
        explore(world.env, &world.tasks, model, &mut self.data, &mut self.renders, &self.cfg.explore, |_| obs.tick())
    }

    /// The probes of the current HLAs' dropped preconditions, on the data so far, with what
    /// each tests.
    fn plan_probes(&mut self) -> Vec<(Probe, Option<Tested>)> {
        if self.cfg.explore.probes == 0 || self.model.intersection.is_empty() {
            return Vec::new();
        }
        let preds = model_predicates(&self.pool, &self.model.set, &self.model.hlas);
        self.update_truths(Some(&preds));
        let mut abs = Abstracted::new(&self.truths, &preds);
        let planned =
            plan_probes(&self.data, &mut abs, &self.model.hlas, &self.model.intersection, self.cfg.explore.probes);
        planned
            .into_iter()
            .map(|p| {
                let why = Tested::of(&self.pool, &self.model.hlas, p.hla, Some(&p.dropped));
                (p.probe, Some(why))
            })
            .collect()
    }

    /// The current model with the preconditions over invented predicates dropped (those
    /// over the given predicates Ψ0 kept), over the same predicates `preds`; `None` when no
    /// precondition would be dropped.
    fn relaxed_domain(&self, preds: &[CandId]) -> Result<Option<vispred_core::Domain>, LearnError> {
        let mut hlas = self.model.hlas.clone();
        let mut dropped = false;
        for h in &mut hlas {
            let n = h.pre.len();
            h.pre.retain(|a| self.model.given.contains(&a.pred.0));
            dropped |= h.pre.len() < n;
        }
        if !dropped {
            return Ok(None);
        }
        Ok(Some(model_domain(&self.pool, preds, &hlas)?.0))
    }

    /// One proposal round of the loop: the grammar (or the VLM) adds candidates focused by
    /// `strategy` on the data so far. Public so that benchmarks and tools can run the loop's
    /// steps alone. A VLM that cannot be reached ends the run with the error; the checkpoint
    /// of the last finished iteration stays, for `--resume`.
    pub fn propose(&mut self, ite: usize, strategy: Strategy, obs: &mut dyn Observer) -> Result<(), LearnError> {
        obs.phase("proposal", 1);
        let before = self.pool.len();
        self.update_truths(None);
        let mut abs = Abstracted::new(&self.truths, &self.pool.closure(&self.model.set));
        let classified = classify_records(&self.data, &self.model.hlas, &mut abs);
        let input = RoundInput {
            data: &self.data,
            env: self.world.env,
            perception: &self.world.perception,
            programs: self.world.programs,
            given: &self.model.given,
            selection: &self.model.set,
            classified: &classified,
            iteration: ite,
            strategy,
        };
        let proposers = &mut self.proposers;
        match &mut proposers.vlm {
            None => {
                proposers.grammar.propose(&mut self.pool, &mut self.truths, &input);
            }
            Some((vlm, model)) => {
                let mut added = Vec::new();
                for batch in 0..self.cfg.vlm_batches.max(1) {
                    let proposed = vlm.propose(*model, &mut self.pool, &input, batch);
                    obs.proposed(vlm);
                    match proposed {
                        Ok(new) => {
                            added.extend(new);
                            if vlm.spent.is_some() {
                                break;
                            }
                        }
                        // A spent budget ends proposing, not the run: this iteration goes on with
                        // what was proposed, and the loop stops after it.
                        Err(DialogueError::Budget(why)) => {
                            vlm.spent = Some(why);
                            break;
                        }
                        Err(e) => return Err(LearnError::Propose(e)),
                    }
                }
                self.truths.update(&input.truth_context(&self.pool), Some(&added));
                if self.cfg.vlm_then_grammar {
                    proposers.grammar.propose(&mut self.pool, &mut self.truths, &input);
                }
            }
        }
        obs.trace(&TraceEvent::Proposed {
            iteration: ite,
            strategy: strategy.tag().into(),
            new_candidates: self.pool.len() - before,
            pool_size: self.pool.len(),
        });
        obs.tick();
        Ok(())
    }

    /// The candidates entering selection, best first by `strategy`'s ranking (the current
    /// selection first: the search can keep or swap it), and how many were eligible.
    fn ranked_candidates(&self, strategy: Strategy) -> (Vec<CandId>, usize) {
        let elig = eligible(&self.pool, &self.truths, &self.data);
        let cands: Vec<CandId> = elig.iter().copied().filter(|c| !self.model.given.contains(c)).collect();
        let mut abs = Abstracted::new(&self.truths, &self.pool.closure(&self.model.set));
        let classified = classify_records(&self.data, &self.model.hlas, &mut abs);
        let focus = Focus::new(&self.data, &classified);
        let mut ranked: Vec<CandId> =
            self.pool.closure(&self.model.set).into_iter().filter(|c| cands.contains(c)).collect();
        let keep = self.cfg.pool_cap.max(ranked.len());
        for (c, _) in rank(&self.pool, &self.truths, &focus, &cands, strategy) {
            if ranked.len() >= keep {
                break;
            }
            if !ranked.contains(&c) {
                ranked.push(c);
            }
        }
        (ranked, cands.len())
    }

    /// The score selection uses: expected nodes once the best solve rate passed the
    /// configured threshold and some task was solved, classification otherwise.
    fn score_kind(&self) -> ScoreKind {
        let switch = self.cfg.expected_nodes_after.is_some_and(|t| self.best.solve_rate > t);
        if switch && self.data.any_solved() { ScoreKind::ExpectedNodes } else { ScoreKind::Classification }
    }

    /// Selects a set and learns its HLAs; the score used and the best score. The step the
    /// performance target of one selection plus HLA learning measures.
    pub fn select_and_learn(&mut self, ite: usize, strategy: Strategy, obs: &mut dyn Observer) -> (ScoreKind, f64) {
        obs.phase("selection", 1);
        let (ranked, eligible) = self.ranked_candidates(strategy);
        let kind = self.score_kind();
        tracing::debug!(iteration = ite, ?kind, ranked = ranked.len(), eligible, "selection");
        if tracing::enabled!(tracing::Level::TRACE) {
            let names: Vec<&str> = ranked.iter().map(|&c| self.pool.get(c).name.as_str()).collect();
            tracing::trace!(iteration = ite, ?names, "candidates entering selection, best ranked first");
        }
        let mut scorer = Scorer::new(&self.data, &self.truths, &self.pool, kind, self.cfg.select.clone())
            .keeping_top(self.cfg.trace_top.max(2));
        let sel = select(&mut scorer, &self.model.given, &ranked);
        if obs.traces() {
            let given = &self.model.given;
            obs.trace(&explain::scored(ite, ranked.len(), &scorer, given, self.cfg.trace_top));
            obs.trace(&explain::selected(ite, &sel, &scorer, given));
        }
        drop(scorer);
        obs.tick();
        obs.phase("HLA learning", 1);
        self.learn_hlas(&sel.set);
        if obs.traces() {
            let full = self.pool.closure(&sel.set);
            let mut abs = Abstracted::new(&self.truths, &full);
            let (hlas, ix) = (&self.model.hlas, &self.model.intersection);
            for e in explain::hlas(ite, &self.pool, &self.data, &mut abs, hlas, ix, self.cfg.trace_top) {
                obs.trace(&e);
            }
        }
        obs.tick();
        self.log.last_evals = sel.evals;
        (kind, sel.score)
    }

    /// Makes `set` the current selection and learns its final HLAs.
    fn learn_hlas(&mut self, set: &[CandId]) {
        let full = self.pool.closure(set);
        // Skills the current HLAs already classify perfectly learn conservatively: the
        // optimistic learner would drop preconditions no failure has needed yet, because the
        // current model never let the planner try the skill where it fails.
        let conservative = if self.cfg.keep_perfect_hlas { self.perfect_skills() } else { Vec::new() };
        (self.model.hlas, self.model.intersection) = learn_hlas(&HlaInputs {
            data: &self.data,
            truths: &self.truths,
            pool: &self.pool,
            set: &full,
            learner: self.cfg.final_learner,
            alpha: self.cfg.select.alpha,
            source: self.cfg.select.segments,
            previous: &self.model.hlas,
            conservative: &conservative,
        });
        self.model.set = set.to_vec();
    }

    /// The skills whose current HLAs classify every one of their records right.
    fn perfect_skills(&self) -> Vec<String> {
        let preds = model_predicates(&self.pool, &self.model.set, &self.model.hlas);
        let mut abs = Abstracted::new(&self.truths, &preds);
        let classified = classify_records(&self.data, &self.model.hlas, &mut abs);
        let mut out: Vec<String> = Vec::new();
        for h in &self.model.hlas {
            let mut mine = classified.iter().filter(|(r, _)| r.skill.name == h.skill).peekable();
            let some = mine.peek().is_some();
            if some && mine.all(|(r, ok)| r.positive == *ok) && !out.contains(&h.skill) {
                out.push(h.skill.clone());
            }
        }
        out
    }

    /// Appends iteration `ite`'s line to the curve (`decided`: what it decided; `None` for
    /// the first exploration) and tells the observer.
    pub(super) fn push_curve(
        &mut self,
        ite: usize,
        decided: Option<Decisions>,
        out: &ExploreOutcome,
        obs: &mut dyn Observer,
    ) {
        let it = Iteration {
            iteration: ite,
            candidates: self.pool.len(),
            eligible: if ite == 0 {
                self.model.given.len()
            } else {
                eligible(&self.pool, &self.truths, &self.data).len()
            },
            proposed: decided.as_ref().is_some_and(|d| d.proposed),
            strategy: decided.as_ref().map(|d| d.strategy.tag().to_string()),
            score_kind: decided.as_ref().map(|d| format!("{:?}", d.kind)),
            score: decided.as_ref().map(|d| d.score),
            score_evals: if ite == 0 { 0 } else { self.log.last_evals },
            selected: self.model.set.iter().map(|&c| self.pool.get(c).name.clone()).collect(),
            hlas: self.model.hlas.len(),
            solve_rate: self.outcome(out).solve_rate,
            failed_plans: out.failed_plans,
            probes: out.probes,
            failed_probes: out.failed_probes,
            interactions: self.log.interactions,
            states: self.data.num_states(),
            transitions: self.data.num_transitions(),
            failures: self.data.num_failures(),
            wall_s: self.log.started.elapsed().as_secs_f64(),
        };
        self.log.checkpoint.curve.push(it);
        obs.iteration(self.log.checkpoint.curve.last().expect("just pushed"), &self.log.checkpoint);
    }
}
