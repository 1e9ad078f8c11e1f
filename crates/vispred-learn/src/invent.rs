//! Online predicate invention (paper Alg. 1, docs/design.md §1 with docs/design.md §10's decisions): explore
//! with the current model; propose candidates at the first iteration and whenever the solve
//! rate fell or tied without fewer failed plans; select a predicate set; learn HLAs; explore
//! again; keep the best model; stop when no plan fails at the best solve rate.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use vispred_core::{AbstractState, Environment, GroundAtom, GroundSkill, Task};

use crate::candidate::{CandId, Pool, Template};
use crate::data::{Dataset, StateIx};
use crate::error::LearnError;
use crate::explore::{ExploreConfig, ExploreOutcome, Renders, explore, replay};
use crate::hla::LearnedHla;
use crate::initial::{given_predicates, initial_domain, initial_hlas};
use crate::model::model_domain;
use crate::operators::{Abstracted, FinalLearner, Intersected, learn_hlas};
use crate::probe::{Probe, plan_probes, run_probes};
use crate::propose::vlm::dialogue::{DialogueError, Model};
use crate::propose::vlm::round::{VlmConfig, VlmProposer};
use crate::propose::{Focus, GrammarConfig, GrammarProposer, RoundInput, Strategy, eligible, rank};
use crate::select::{ScoreKind, Scorer, SelectConfig, classify_records, select};
use crate::truth::{Perception, ProgramRunner, Truths};

#[derive(Clone, Debug)]
pub struct InventConfig {
    /// Iterations after the first exploration (`n_max_ite`).
    pub max_iterations: usize,
    pub explore: ExploreConfig,
    pub select: SelectConfig,
    /// How many candidates enter selection (ranked by the round's strategy).
    pub pool_cap: usize,
    pub grammar: GrammarConfig,
    pub final_learner: FinalLearner,
    /// The strategy of the first proposal round; rounds alternate S1/S2 after it.
    pub first_strategy: Strategy,
    /// Switch to the expected-nodes score once the best solve rate exceeds this (the paper:
    /// 0, i.e. once any training task has been solved); `None` (the default) never switches:
    /// measured on seeds 1–3, the switch lost 4–58 points of test success in Cover, Cover
    /// Heavy and Balance, because with the grammar's large pool a few short demonstrations
    /// cannot tell informative predicates from noise that makes them easy to plan for.
    pub expected_nodes_after: Option<f64>,
    /// Learn nothing: evaluate the initial model (no-invent) after one exploration.
    pub learn: bool,
    /// Learn the HLAs of a skill the current ones already classify perfectly with
    /// intersection preconditions (no optimistic dropping).
    pub keep_perfect_hlas: bool,
    /// Propose with a vision-language model instead of the grammar (`--proposer vlm`); the
    /// model itself is given with [`Invention::with_vlm`].
    pub vlm: Option<VlmConfig>,
    /// Batches per VLM proposal round (docs/design.md §3.1: 1, Cover Heavy 2, Balance 3).
    pub vlm_batches: usize,
    /// After the VLM's round, the grammar proposes too, as `grammar` configures it (for
    /// `--proposer grammar+vlm`: its derived templates over the VLM's primitives).
    pub vlm_then_grammar: bool,
}

impl Default for InventConfig {
    fn default() -> Self {
        InventConfig {
            max_iterations: 10,
            explore: ExploreConfig::default(),
            select: SelectConfig::default(),
            pool_cap: 200,
            grammar: GrammarConfig::default(),
            final_learner: FinalLearner::Optimistic(Default::default()),
            first_strategy: Strategy::Transitions,
            expected_nodes_after: None,
            learn: true,
            keep_perfect_hlas: true,
            vlm: None,
            vlm_batches: 1,
            vlm_then_grammar: false,
        }
    }
}

/// One line of the learning curve.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Iteration {
    pub iteration: usize,
    /// Candidates in the pool, and those eligible (valid, distinct, informative).
    pub candidates: usize,
    pub eligible: usize,
    /// Whether candidates were proposed this iteration, and by which strategy.
    pub proposed: bool,
    pub strategy: Option<String>,
    pub score_kind: Option<String>,
    pub score: Option<f64>,
    pub score_evals: usize,
    /// The selected predicates (given ones included) and the HLAs learned.
    pub selected: Vec<String>,
    pub hlas: usize,
    /// Solve rate ρ and failed plans ν of the exploration that ended the iteration (ν
    /// counts failed probes too: each is a prediction of the model that failed).
    pub solve_rate: f64,
    pub failed_plans: usize,
    /// Probes of dropped preconditions run by that exploration, and those that failed.
    #[serde(default)]
    pub probes: usize,
    #[serde(default)]
    pub failed_probes: usize,
    /// Skills executed in training so far.
    pub interactions: usize,
    pub states: usize,
    pub transitions: usize,
    pub failures: usize,
    pub wall_s: f64,
}

/// A ground skill as it is written in a checkpoint: its name and its objects' ids.
pub type WireSkill = (String, Vec<u32>);

/// A finished exploration to replay: its plans per task, the tasks explored relaxed, and
/// the probes run after the plans.
type Recorded<'a> = (&'a [Vec<Vec<GroundSkill>>], &'a [usize], &'a [Probe]);

/// The plans of one exploration, per task.
pub type WirePlans = Vec<Vec<Vec<WireSkill>>>;

/// A probe as it is written in a checkpoint: its task, the skills replayed, the skill tried.
pub type WireProbe = (usize, Vec<WireSkill>, WireSkill);

/// What a run recorded so that it can be resumed: per finished iteration, the decisions made
/// (whether it proposed, with which strategy), and the plans exploration executed.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    /// Plans executed by each exploration (index 0: before learning), per task.
    pub explorations: Vec<WirePlans>,
    /// Per exploration, the tasks explored with the relaxed model.
    #[serde(default)]
    pub relaxed: Vec<Vec<usize>>,
    /// Per exploration, the probes run after its plans.
    #[serde(default)]
    pub probes: Vec<Vec<WireProbe>>,
    pub curve: Vec<Iteration>,
    pub done: bool,
}

impl Checkpoint {
    /// The plans of exploration `i` (0: before learning), per task.
    pub fn plans(&self, i: usize) -> Option<Vec<Vec<Vec<GroundSkill>>>> {
        self.explorations.get(i).map(|e| from_wire(e))
    }
}

/// Told about progress (the binary draws bars).
pub trait Observer {
    fn phase(&mut self, name: &str, total: usize);
    fn tick(&mut self);
    /// An iteration finished; `checkpoint` is what a resumed run needs up to it.
    fn iteration(&mut self, it: &Iteration, checkpoint: &Checkpoint);
    /// The VLM proposer finished a batch of exchanges (its transcript grew), so a run killed
    /// later still has what the model was asked.
    fn proposed(&mut self, _proposer: &VlmProposer) {}
}

/// An observer that does nothing.
pub struct Quiet;

impl Observer for Quiet {
    fn phase(&mut self, _: &str, _: usize) {}
    fn tick(&mut self) {}
    fn iteration(&mut self, _: &Iteration, _: &Checkpoint) {}
}

/// The learned model: the best predicate set and HLAs.
#[derive(Clone, Debug)]
pub struct Learned {
    pub set: Vec<CandId>,
    pub hlas: Vec<LearnedHla>,
    pub solve_rate: f64,
    pub failed_plans: usize,
    pub iterations: usize,
    pub interactions: usize,
}

/// The state of a learning run.
pub struct Invention<'a> {
    env: &'a dyn Environment,
    tasks: Vec<Task>,
    cfg: InventConfig,
    perception: Perception,
    programs: Option<&'a ProgramRunner>,
    pub pool: Pool,
    pub truths: Truths,
    pub data: Dataset,
    renders: Renders,
    proposer: GrammarProposer,
    /// The VLM proposer and the model it asks, when proposing with one.
    vlm: Option<(VlmProposer, &'a dyn Model)>,
    given: Vec<CandId>,
    set: Vec<CandId>,
    hlas: Vec<LearnedHla>,
    /// The intersection HLAs `hlas` were learned from (empty before any learning).
    intersection: Vec<Intersected>,
    best: Learned,
    pub curve: Vec<Iteration>,
    pub checkpoint: Checkpoint,
    interactions: usize,
    last_evals: usize,
    started: Instant,
}

fn skill_to_wire(s: &GroundSkill) -> WireSkill {
    (s.name.clone(), s.args.iter().map(|o| o.0).collect())
}

fn skill_from_wire((n, a): &WireSkill) -> GroundSkill {
    GroundSkill::new(n.clone(), &a.iter().map(|&o| vispred_core::ObjectId(o)).collect::<Vec<_>>())
}

fn to_wire(plans: &[Vec<Vec<GroundSkill>>]) -> WirePlans {
    plans.iter().map(|t| t.iter().map(|p| p.iter().map(skill_to_wire).collect()).collect()).collect()
}

fn from_wire(plans: &[Vec<Vec<WireSkill>>]) -> Vec<Vec<Vec<GroundSkill>>> {
    plans.iter().map(|t| t.iter().map(|p| p.iter().map(skill_from_wire).collect()).collect()).collect()
}

fn probes_to_wire(probes: &[Probe]) -> Vec<WireProbe> {
    probes.iter().map(|p| (p.task, p.prefix.iter().map(skill_to_wire).collect(), skill_to_wire(&p.skill))).collect()
}

fn probes_from_wire(probes: &[WireProbe]) -> Vec<Probe> {
    probes
        .iter()
        .map(|(task, prefix, skill)| Probe {
            task: *task,
            prefix: prefix.iter().map(skill_from_wire).collect(),
            skill: skill_from_wire(skill),
        })
        .collect()
}

impl<'a> Invention<'a> {
    pub fn new(
        env: &'a dyn Environment,
        tasks: Vec<Task>,
        cfg: InventConfig,
        perception: Perception,
        programs: Option<&'a ProgramRunner>,
    ) -> Result<Self, LearnError> {
        let initial = initial_domain(env)?;
        let types = env.types();
        let given_table = given_predicates(&initial, &types)?;
        let pool = Pool::new(types, &given_table);
        let hlas = initial_hlas(&initial, &pool)?;
        let given: Vec<CandId> = (0..pool.len() as CandId).collect();
        let goals = tasks.iter().map(|t| goal_atoms(env, t, &pool)).collect::<Result<Vec<_>, _>>()?;
        let proposer = GrammarProposer::new(cfg.grammar.clone());
        Ok(Invention {
            env,
            data: Dataset::new(goals),
            tasks,
            best: Learned {
                set: given.clone(),
                hlas: hlas.clone(),
                solve_rate: 0.0,
                failed_plans: usize::MAX,
                iterations: 0,
                interactions: 0,
            },
            set: given.clone(),
            given,
            hlas,
            intersection: Vec::new(),
            cfg,
            perception,
            programs,
            pool,
            truths: Truths::new(),
            renders: Renders::default(),
            proposer,
            vlm: None,
            curve: Vec::new(),
            checkpoint: Checkpoint::default(),
            interactions: 0,
            last_evals: 0,
            started: Instant::now(),
        })
    }

    pub fn config(&self) -> &InventConfig {
        &self.cfg
    }

    /// Proposes with `model` (the config's `vlm` settings, defaults if unset) instead of the
    /// grammar.
    pub fn with_vlm(mut self, model: &'a dyn Model) -> Self {
        let cfg = self.cfg.vlm.clone().unwrap_or_default();
        self.vlm = Some((VlmProposer::new(cfg), model));
        self
    }

    /// The VLM proposer's record (transcript, dropped proposals), when it is used.
    pub fn vlm_proposer(&self) -> Option<&VlmProposer> {
        self.vlm.as_ref().map(|(p, _)| p)
    }

    /// Explores with the current model, or (resuming) replays recorded plans.
    fn explore(
        &mut self,
        recorded: Option<Recorded<'_>>,
        obs: &mut dyn Observer,
    ) -> Result<ExploreOutcome, LearnError> {
        obs.phase("exploration", self.tasks.len());
        let replayed_probes = recorded.map(|r| r.2);
        let mut out = match recorded {
            Some((plans, relaxed, _)) => {
                replay(self.env, &self.tasks, plans, relaxed, &mut self.data, &mut self.renders)?
            }
            None => {
                let (domain, to_model) = model_domain(&self.pool, &self.set, &self.hlas)?;
                let preds = crate::model::model_predicates(&self.pool, &self.set, &self.hlas);
                let relaxed = if self.cfg.explore.relaxed_when_stuck { self.relaxed_domain(&preds)? } else { None };
                let (pool, env, perception, programs) = (&self.pool, self.env, &self.perception, self.programs);
                let truths = &mut self.truths;
                let mut abstract_init = |data: &mut Dataset, s: StateIx| -> Result<AbstractState, LearnError> {
                    truths.update(pool, data, env, perception, programs, Some(&preds));
                    let atoms: Vec<GroundAtom> = truths
                        .state_atoms(&preds, s)
                        .into_iter()
                        .filter_map(|a| to_model(a.pred).map(|p| GroundAtom { pred: p, args: a.args }))
                        .collect();
                    Ok(AbstractState::from_atoms(atoms))
                };
                explore(
                    self.env,
                    &self.tasks,
                    &domain,
                    relaxed.as_ref(),
                    &mut abstract_init,
                    &mut self.data,
                    &mut self.renders,
                    &self.cfg.explore,
                    |_| obs.tick(),
                )?
            }
        };
        // Probes test a model that looks done — no plan failed, at the best solve rate so
        // far, so the loop would stop on it: before that, the failed plans are evidence
        // enough, and probe failures in mid-learning only shifted the selection (Coffee,
        // seeds 1–3, lost every test task).
        let n = self.tasks.len().max(1) as f64;
        let looks_done = out.failed_plans == 0 && out.solved as f64 / n >= self.best.solve_rate;
        let probes = match replayed_probes {
            Some(p) => p.to_vec(),
            None if looks_done => self.plan_probes(),
            None => Vec::new(),
        };
        let probed = run_probes(self.env, &self.tasks, &probes, &mut self.data, &mut self.renders)?;
        out.interactions += probed.interactions;
        out.failed_plans += probed.failed;
        (out.probes, out.failed_probes) = (probes.len(), probed.failed);
        self.interactions += out.interactions;
        self.checkpoint.explorations.push(to_wire(&out.plans));
        self.checkpoint.relaxed.push(out.relaxed.clone());
        self.checkpoint.probes.push(probes_to_wire(&probes));
        Ok(out)
    }

    /// The probes of the current HLAs' dropped preconditions, on the data so far.
    fn plan_probes(&mut self) -> Vec<Probe> {
        if self.cfg.explore.probes == 0 || self.intersection.is_empty() {
            return Vec::new();
        }
        let preds = crate::model::model_predicates(&self.pool, &self.set, &self.hlas);
        self.truths.update(&self.pool, &self.data, self.env, &self.perception, self.programs, Some(&preds));
        let mut abs = Abstracted::new(&self.truths, &preds);
        plan_probes(&self.data, &mut abs, &self.hlas, &self.intersection, self.cfg.explore.probes)
    }

    /// The current model with the preconditions over invented predicates dropped (those
    /// over the given predicates Ψ0 kept), over the same predicates `preds`; `None` when no
    /// precondition would be dropped.
    fn relaxed_domain(&self, preds: &[CandId]) -> Result<Option<vispred_core::Domain>, LearnError> {
        let mut hlas = self.hlas.clone();
        let mut dropped = false;
        for h in &mut hlas {
            let n = h.pre.len();
            h.pre.retain(|a| self.given.contains(&a.pred.0));
            dropped |= h.pre.len() < n;
        }
        if !dropped {
            return Ok(None);
        }
        Ok(Some(model_domain(&self.pool, preds, &hlas)?.0))
    }

    /// Runs the loop; `resume` replays a checkpoint's finished iterations first.
    pub fn run(&mut self, resume: Option<Checkpoint>, obs: &mut dyn Observer) -> Result<Learned, LearnError> {
        let recorded: Vec<Vec<Vec<Vec<GroundSkill>>>> =
            resume.as_ref().map(|c| c.explorations.iter().map(|e| from_wire(e)).collect()).unwrap_or_default();
        let relaxed: Vec<Vec<usize>> = resume.as_ref().map(|c| c.relaxed.clone()).unwrap_or_default();
        let probes: Vec<Vec<Probe>> =
            resume.as_ref().map(|c| c.probes.iter().map(|p| probes_from_wire(p)).collect()).unwrap_or_default();
        let recorded_at = |i: usize| {
            recorded.get(i).map(|p| {
                (&p[..], relaxed.get(i).map_or(&[][..], |r| &r[..]), probes.get(i).map_or(&[][..], |r| &r[..]))
            })
        };
        let n = self.tasks.len().max(1) as f64;
        let first = self.explore(recorded_at(0), obs)?;
        let (mut rho_prev, mut nu_prev) = (first.solved as f64 / n, first.failed_plans);
        self.best = Learned {
            set: self.set.clone(),
            hlas: self.hlas.clone(),
            solve_rate: rho_prev,
            failed_plans: nu_prev,
            iterations: 0,
            interactions: self.interactions,
        };
        self.push_curve(0, false, None, None, &first);
        obs.iteration(self.curve.last().expect("just pushed"), &self.checkpoint);
        if !self.cfg.learn {
            return Ok(self.best.clone());
        }
        let mut propose_round = 0usize;
        let mut no_improvement = false;
        let mut strategy = self.cfg.first_strategy;
        for ite in 1..=self.cfg.max_iterations {
            let proposed = ite == 1 || no_improvement;
            if proposed {
                strategy = if propose_round.is_multiple_of(2) {
                    self.cfg.first_strategy
                } else {
                    other(self.cfg.first_strategy)
                };
                propose_round += 1;
                self.propose(ite, strategy, obs)?;
            } else {
                self.truths.update(&self.pool, &self.data, self.env, &self.perception, self.programs, None);
            }
            let (score_kind, score) = self.select_and_learn(strategy, obs);
            let out = self.explore(recorded_at(ite), obs)?;
            let (rho, nu) = (out.solved as f64 / n, out.failed_plans);
            no_improvement = rho < rho_prev || (rho == rho_prev && nu >= nu_prev);
            if rho > self.best.solve_rate || (rho == self.best.solve_rate && nu < self.best.failed_plans) {
                self.best = Learned {
                    set: self.set.clone(),
                    hlas: self.hlas.clone(),
                    solve_rate: rho,
                    failed_plans: nu,
                    iterations: ite,
                    interactions: self.interactions,
                };
            }
            self.push_curve(ite, proposed, Some(strategy), Some((score_kind, score)), &out);
            obs.iteration(self.curve.last().expect("just pushed"), &self.checkpoint);
            (rho_prev, nu_prev) = (rho, nu);
            if nu == 0 && rho == self.best.solve_rate {
                break;
            }
            if self.vlm.as_ref().is_some_and(|(p, _)| p.spent.is_some()) {
                break;
            }
        }
        self.best.interactions = self.interactions;
        self.best.iterations = self.curve.len() - 1;
        self.checkpoint.done = true;
        Ok(self.best.clone())
    }

    /// One proposal round of the loop: the grammar (or the VLM) adds candidates focused by
    /// `strategy` on the data so far. Public so that benchmarks and tools can run the loop's
    /// steps alone. A VLM that cannot be reached ends the run with the error; the checkpoint
    /// of the last finished iteration stays, for `--resume`.
    pub fn propose(&mut self, ite: usize, strategy: Strategy, obs: &mut dyn Observer) -> Result<(), LearnError> {
        obs.phase("proposal", 1);
        self.truths.update(&self.pool, &self.data, self.env, &self.perception, self.programs, None);
        let mut abs = Abstracted::new(&self.truths, &self.pool.closure(&self.set));
        let classified = classify_records(&self.data, &self.hlas, &mut abs);
        let input = RoundInput {
            data: &self.data,
            env: self.env,
            perception: &self.perception,
            programs: self.programs,
            given: &self.given,
            selection: &self.set,
            classified: &classified,
            iteration: ite,
            strategy,
        };
        match &mut self.vlm {
            None => {
                self.proposer.propose(&mut self.pool, &mut self.truths, &input);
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
                        Err(e) => return Err(LearnError::Perception(format!("proposing predicates: {e}"))),
                    }
                }
                self.truths.update(&self.pool, &self.data, self.env, &self.perception, self.programs, Some(&added));
                if self.cfg.vlm_then_grammar {
                    self.proposer.propose(&mut self.pool, &mut self.truths, &input);
                }
            }
        }
        obs.tick();
        Ok(())
    }

    /// The current model: the selected set and its HLAs.
    pub fn model(&self) -> (Vec<CandId>, Vec<LearnedHla>) {
        (self.set.clone(), self.hlas.clone())
    }

    /// Makes `set` and `hlas` the current model (benchmarks repeat a step from one model).
    pub fn set_model(&mut self, set: Vec<CandId>, hlas: Vec<LearnedHla>) {
        (self.set, self.hlas) = (set, hlas);
        self.intersection.clear();
    }

    /// Selects a set and learns its HLAs; the score used and the best score. The step the
    /// performance target of one selection plus HLA learning measures.
    pub fn select_and_learn(&mut self, strategy: Strategy, obs: &mut dyn Observer) -> (ScoreKind, f64) {
        obs.phase("selection", 1);
        let elig = eligible(&self.pool, &self.truths, &self.data);
        let cands: Vec<CandId> = elig.iter().copied().filter(|c| !self.given.contains(c)).collect();
        let mut abs = Abstracted::new(&self.truths, &self.pool.closure(&self.set));
        let classified = classify_records(&self.data, &self.hlas, &mut abs);
        let focus = Focus::new(&self.data, &classified);
        // The current selection stays in the pool, so the search can keep or swap it.
        let mut ranked: Vec<CandId> = self.pool.closure(&self.set).into_iter().filter(|c| cands.contains(c)).collect();
        let keep = self.cfg.pool_cap.max(ranked.len());
        for (c, _) in rank(&self.pool, &self.truths, &focus, &cands, strategy) {
            if ranked.len() >= keep {
                break;
            }
            if !ranked.contains(&c) {
                ranked.push(c);
            }
        }
        let switch = self.cfg.expected_nodes_after.is_some_and(|t| self.best.solve_rate > t);
        let kind = if switch && self.data.any_solved() { ScoreKind::ExpectedNodes } else { ScoreKind::Classification };
        let mut scorer = Scorer::new(&self.data, &self.truths, &self.pool, kind, self.cfg.select.clone());
        let sel = select(&mut scorer, &self.given, &ranked);
        if std::env::var_os("VISPRED_DEBUG_SELECT").is_some() {
            let root = scorer.score(&self.given);
            eprintln!(
                "-- selection ({kind:?}), root score {root:.4}, {} ranked of {} eligible",
                ranked.len(),
                cands.len()
            );
            let mut singles: Vec<(f64, CandId)> = ranked
                .iter()
                .map(|&c| {
                    let mut s = self.given.clone();
                    s.push(c);
                    s.sort_unstable();
                    (scorer.score(&s), c)
                })
                .collect();
            singles.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (sc, c) in singles.iter().take(25) {
                let (s1, s2) = focus.scores(&self.pool, &self.truths, *c);
                eprintln!("   {sc:>9.4}  s1 {s1:.2} s2 {s2:.2}  {}", self.pool.get(*c).name);
            }
            if let Ok(watch) = std::env::var("VISPRED_DEBUG_WATCH") {
                for (c, cand) in self.pool.iter() {
                    if watch.split(',').any(|w| cand.name.contains(w) || (w == "ROOT" && c == 0)) {
                        let pos = ranked.iter().position(|&r| r == c);
                        let single = singles.iter().find(|x| x.1 == c).map(|x| x.0);
                        let true_in =
                            (0..self.data.num_states() as u32).filter(|&s| !self.truths.atoms(c, s).is_empty()).count();
                        let mut set = self.given.clone();
                        if !set.contains(&c) {
                            set.push(c);
                        }
                        set.sort_unstable();
                        let full = self.pool.closure(&set);
                        let mut abs = Abstracted::new(&self.truths, &full);
                        let hl = scorer.hlas(&mut abs);
                        if std::env::var_os("VISPRED_DEBUG_HLAS").is_some() {
                            for h in &hl {
                                eprintln!("      {}", h.describe(self.pool.table(), self.pool.types()));
                            }
                        }
                        let classified = classify_records(&self.data, &hl, &mut abs);
                        let (mut tp, mut fn_, mut fp, mut tn) = (0, 0, 0, 0);
                        for (r, ok) in &classified {
                            match (r.positive, *ok) {
                                (true, true) => tp += 1,
                                (true, false) => fn_ += 1,
                                (false, true) => fp += 1,
                                (false, false) => tn += 1,
                            }
                        }
                        eprintln!(
                            "   watch {}: valid {} eligible {} rank {:?} single {:?} true in {true_in}/{} states; tp {tp} fn {fn_} fp {fp} tn {tn}; {} hlas ({:?})",
                            cand.name,
                            self.truths.is_valid(c),
                            elig.contains(&c),
                            pos,
                            single,
                            self.data.num_states(),
                            hl.len(),
                            self.truths.invalid_reason(c)
                        );
                    }
                }
            }
            if let Ok(names) = std::env::var("VISPRED_DEBUG_SET") {
                let mut set = self.given.clone();
                for n in names.split(',') {
                    match self.pool.find(n) {
                        Some(c) if !set.contains(&c) => set.push(c),
                        Some(_) => {}
                        None => eprintln!("   (no candidate {n})"),
                    }
                }
                set.sort_unstable();
                let sc = scorer.score(&set);
                let full = self.pool.closure(&set);
                let mut abs = Abstracted::new(&self.truths, &full);
                let hl = scorer.hlas(&mut abs);
                let (right, total) = scorer.accuracy(&hl, &mut abs);
                eprintln!("   set {names}: score {sc:.4} ({right}/{total})");
                for h in &hl {
                    eprintln!("      {}", h.describe(self.pool.table(), self.pool.types()));
                }
                for (r, accepted) in classify_records(&self.data, &hl, &mut abs) {
                    if accepted != r.positive {
                        let st = self.data.state(r.state);
                        eprintln!(
                            "      wrong: state {} {} {}",
                            r.state,
                            if r.positive { "positive" } else { "negative" },
                            r.skill.label(st)
                        );
                    }
                }
            }
            {
                let full = self.pool.closure(&sel.set);
                let mut abs = Abstracted::new(&self.truths, &full);
                let hl = scorer.hlas(&mut abs);
                let classified = classify_records(&self.data, &hl, &mut abs);
                let mut per: std::collections::BTreeMap<String, [usize; 4]> = Default::default();
                for (r, ok) in &classified {
                    let e = per.entry(r.skill.name.clone()).or_default();
                    e[match (r.positive, *ok) {
                        (true, true) => 0,
                        (true, false) => 1,
                        (false, true) => 2,
                        (false, false) => 3,
                    }] += 1;
                }
                for (k, v) in per {
                    eprintln!("   {k}: tp {} fn {} fp {} tn {}", v[0], v[1], v[2], v[3]);
                }
            }
            eprintln!(
                "   chosen: {:?} score {:.4}",
                sel.set.iter().map(|&c| self.pool.get(c).name.clone()).collect::<Vec<_>>(),
                sel.score
            );
        }
        obs.tick();
        obs.phase("HLA learning", 1);
        let full = self.pool.closure(&sel.set);
        // Skills the current HLAs already classify perfectly learn conservatively: the
        // optimistic learner would drop preconditions no failure has needed yet, because the
        // current model never let the planner try the skill where it fails.
        let conservative = if self.cfg.keep_perfect_hlas { self.perfect_skills() } else { Vec::new() };
        (self.hlas, self.intersection) = learn_hlas(
            &self.data,
            &self.truths,
            &self.pool,
            &full,
            self.cfg.final_learner,
            self.cfg.select.alpha,
            self.cfg.select.segments,
            &self.hlas,
            &conservative,
        );
        self.set = sel.set.clone();
        obs.tick();
        self.last_evals = sel.evals;
        (kind, sel.score)
    }

    /// The skills whose current HLAs classify every one of their records right.
    fn perfect_skills(&self) -> Vec<String> {
        let preds = crate::model::model_predicates(&self.pool, &self.set, &self.hlas);
        let mut abs = Abstracted::new(&self.truths, &preds);
        let classified = classify_records(&self.data, &self.hlas, &mut abs);
        let mut out: Vec<String> = Vec::new();
        for h in &self.hlas {
            let mine: Vec<&(crate::operators::Record, bool)> =
                classified.iter().filter(|(r, _)| r.skill.name == h.skill).collect();
            if !mine.is_empty() && mine.iter().all(|(r, ok)| r.positive == *ok) && !out.contains(&h.skill) {
                out.push(h.skill.clone());
            }
        }
        out
    }

    fn push_curve(
        &mut self,
        ite: usize,
        proposed: bool,
        strategy: Option<Strategy>,
        score: Option<(ScoreKind, f64)>,
        out: &ExploreOutcome,
    ) {
        let n = self.tasks.len().max(1) as f64;
        let it = Iteration {
            iteration: ite,
            candidates: self.pool.len(),
            eligible: if ite == 0 { self.given.len() } else { eligible(&self.pool, &self.truths, &self.data).len() },
            proposed,
            strategy: strategy.map(|s| s.tag().to_string()),
            score_kind: score.map(|(k, _)| format!("{k:?}")),
            score: score.map(|(_, s)| s),
            score_evals: if ite == 0 { 0 } else { self.last_evals },
            selected: self.set.iter().map(|&c| self.pool.get(c).name.clone()).collect(),
            hlas: self.hlas.len(),
            solve_rate: out.solved as f64 / n,
            failed_plans: out.failed_plans,
            probes: out.probes,
            failed_probes: out.failed_probes,
            interactions: self.interactions,
            states: self.data.num_states(),
            transitions: self.data.num_transitions(),
            failures: self.data.num_failures(),
            wall_s: self.started.elapsed().as_secs_f64(),
        };
        self.curve.push(it.clone());
        self.checkpoint.curve.push(it);
    }

    /// Whether a candidate is a grammar primitive that asks perception (for reports).
    pub fn asks_perception(&self, c: CandId) -> bool {
        matches!(self.pool.get(c).template, Template::Relation(_) | Template::Property(_))
    }
}

fn other(s: Strategy) -> Strategy {
    match s {
        Strategy::Discrimination => Strategy::Transitions,
        Strategy::Transitions => Strategy::Discrimination,
    }
}

/// A task's goal atoms over the pool's given predicates (matched by name).
fn goal_atoms(env: &dyn Environment, task: &Task, pool: &Pool) -> Result<Vec<GroundAtom>, LearnError> {
    task.goal
        .iter()
        .map(|a| {
            let name = env.goal_predicates().name(a.pred);
            let c =
                pool.find(name).ok_or_else(|| LearnError::Model(format!("goal predicate `{name}` is not given")))?;
            Ok(GroundAtom { pred: Pool::pred_id(c), args: a.args })
        })
        .collect()
}
