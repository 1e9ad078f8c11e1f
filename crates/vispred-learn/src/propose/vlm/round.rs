//! One VLM proposal round (docs/design.md §3.1): the loop's strategy picks S1
//! (discrimination: properties, then specs, in one chat) or S2 (transition modelling: specs
//! from before/after states); their specs become programs through the code dialogue; then S3
//! asks, in a chat of its own, for derived concepts over the predicates so far, written as
//! `:derived` rules. Every proposal is checked and run on some of the data's states before it
//! joins the pool, with its strategy, iteration, prompt template and reply hash.

use std::sync::Arc;

use vispred_core::text::for_message;
use vispred_nsp::{Limits, NspProgram, NspSet};
use vispred_perception::vlm::{VlmError, images};

use super::check::Checked;
use super::dialogue::{
    Budget, Chat, DialogueError, Model, Outcome, RepairConfig, RunError, Turn, code_dialogue, used_by,
};
use super::performance::{BlockConfig, Purpose, examples, performance_block, state_dict};
use super::prompts::{self, CodeContext};
use super::specs::{Spec, SpecProblem, parse_specs};
use crate::candidate::{CandId, Candidate, Pool, Provenance, Template};
use crate::data::{Dataset, StateIx};
use crate::propose::RoundInput;
use crate::propose::focus::Strategy;
use crate::truth::ProgramRunner;

/// How the VLM proposer asks.
#[derive(Clone, Debug)]
pub struct VlmConfig {
    /// Repair rounds after a code reply.
    pub repair_rounds: usize,
    pub max_tokens: u32,
    pub block: BlockConfig,
    /// States each new program is run on before it is taken.
    pub checked_states: usize,
    /// The run's seed (per-call seeds are derived from it, iteration and batch).
    pub seed: u64,
    /// Whether S3 (derived concepts) follows every S1/S2 batch.
    pub concepts: bool,
    /// What the run may spend (`vlm.max_requests`, `vlm.max_tokens`); no limit by default.
    pub budget: Budget,
}

impl Default for VlmConfig {
    fn default() -> Self {
        VlmConfig {
            repair_rounds: 2,
            max_tokens: 4096,
            block: BlockConfig::default(),
            checked_states: 3,
            seed: 0,
            concepts: true,
            budget: Budget::default(),
        }
    }
}

/// A transcript entry: one exchange of a round.
#[derive(Clone, Debug, PartialEq)]
pub struct Exchange {
    pub iteration: usize,
    pub strategy: &'static str,
    pub turn: Turn,
}

/// The VLM proposer: its settings, and what it asked and dropped so far.
#[derive(Default)]
pub struct VlmProposer {
    pub cfg: VlmConfig,
    pub transcript: Vec<Exchange>,
    /// (iteration, what, why) for every proposal not taken.
    pub dropped: Vec<(usize, String, String)>,
    /// Why proposing stopped for good (the budget was spent), once it has.
    pub spent: Option<String>,
}

/// One batch's S1 or S2 request: the seed of its chat and performance block, the
/// strategy's tag and what the prompt asks for.
#[derive(Clone, Copy)]
struct Request {
    seed: u64,
    tag: &'static str,
    purpose: Purpose,
}

impl VlmProposer {
    pub fn new(cfg: VlmConfig) -> Self {
        VlmProposer { cfg, ..VlmProposer::default() }
    }

    /// One batch of the round of `input`: adds what it accepts to `pool` and returns their
    /// ids. S3 follows the first batch of a round. A spent budget ([`VlmProposer::spent`]) or a
    /// reply without text ends the batch with what it added; another model error ends it with
    /// the error (what was added before stays in the pool).
    pub fn propose(
        &mut self,
        model: &dyn Model,
        pool: &mut Pool,
        input: &RoundInput<'_>,
        batch: usize,
    ) -> Result<Vec<CandId>, DialogueError> {
        let seed = self.cfg.seed * 100 + (input.iteration as u64 + 1) * 10 + batch as u64;
        let (tag, purpose) = match input.strategy {
            Strategy::Discrimination => ("S1", Purpose::Discrimination),
            Strategy::Transitions => ("S2", Purpose::Transitions),
        };
        let mut added = Vec::new();
        let mut result = self.primitives(model, pool, input, Request { seed, tag, purpose }, &mut added);
        if result.is_ok() && self.spent.is_none() && self.cfg.concepts && batch == 0 {
            result = self.concepts(model, pool, input, seed, &mut added);
        }
        match result {
            Ok(()) => Ok(added),
            Err(DialogueError::Budget(why)) => {
                self.spent = Some(why);
                Ok(added)
            }
            Err(DialogueError::Model(VlmError::Empty { detail, .. })) => {
                let why = format!("the model gave no text ({detail}); the batch ends");
                self.dropped.push((input.iteration, "a reply".into(), why));
                Ok(added)
            }
            Err(e) => Err(e),
        }
    }

    fn primitives(
        &mut self,
        model: &dyn Model,
        pool: &mut Pool,
        input: &RoundInput<'_>,
        request: Request,
        added: &mut Vec<CandId>,
    ) -> Result<(), DialogueError> {
        let Request { seed, tag, purpose } = request;
        let data = input.data;
        let types = pool.types().clone();
        let block_cfg = BlockConfig { seed, ..self.cfg.block.clone() };
        // A state without an image is told by its features (the model sees nothing else).
        let describe = |s: StateIx| {
            let state = data.state(s);
            state_dict(state, state.observation.is_none())
        };
        let block = performance_block(&examples(data, input.classified), purpose, &block_cfg, &describe);
        let pictures = labelled_images(input, &block.images);
        let mut chat = self.chat(model, seed);
        let asked = match purpose {
            Purpose::Discrimination => prompts::s1_properties(&types, &block.text)
                .and_then(|p| Ok((p, prompts::s1_specs(&types)?)))
                .map_err(DialogueError::Prompt)
                .and_then(|(properties, specs)| {
                    chat.ask(&properties, &pictures, 0.5)?;
                    chat.ask(&specs, &[], 0.0)
                }),
            Purpose::Transitions => {
                let sigs = signatures(pool, input.selection);
                let p = prompts::s2_specs(&types, &sigs, &block.text).map_err(DialogueError::Prompt)?;
                chat.ask(&p, &pictures, 0.0)
            }
        };
        let result = asked.and_then(|reply| {
            let specs = self.specs_of(&mut chat, &reply, pool, input.iteration)?;
            if specs.is_empty() {
                return Ok(());
            }
            let ctx_states: Vec<String> =
                block.images.iter().enumerate().map(|(k, &s)| format!("state_{k}: {}", describe(s))).collect();
            let known = signatures(pool, &known_predicates(pool, input));
            let sources: Vec<String> = input
                .selection
                .iter()
                .filter_map(|&c| match &pool.get(c).template {
                    Template::Program { source } => Some(source.clone()),
                    _ => None,
                })
                .collect();
            let ctx = CodeContext { predicates: &known, examples: &sources, states: &ctx_states };
            let lines: Vec<String> = specs.iter().map(|s| format!("{}: {}", s.signature(), s.assertion)).collect();
            let prompt = prompts::code(&types, &ctx, &lines).map_err(DialogueError::Prompt)?;
            let outcome = self.dialogue(&mut chat, prompt, pool, input)?;
            self.take(pool, outcome, tag, input.iteration, added);
            Ok(())
        });
        self.keep(&chat, tag, input.iteration);
        result
    }

    fn concepts(
        &mut self,
        model: &dyn Model,
        pool: &mut Pool,
        input: &RoundInput<'_>,
        seed: u64,
        added: &mut Vec<CandId>,
    ) -> Result<(), DialogueError> {
        let types = pool.types().clone();
        let mut over: Vec<CandId> = known_predicates(pool, input);
        for &c in added.iter() {
            if !over.contains(&c) {
                over.push(c);
            }
        }
        let described: Vec<String> = over.iter().map(|&c| described(pool, c)).collect();
        let mut chat = self.chat(model, seed + 5);
        let result = (|| {
            let p = prompts::s3_specs(&types, &described).map_err(DialogueError::Prompt)?;
            let reply = chat.ask(&p, &[], 0.0)?;
            let specs = self.specs_of(&mut chat, &reply, pool, input.iteration)?;
            if specs.is_empty() {
                return Ok(());
            }
            let sigs = signatures(pool, &over);
            let lines: Vec<String> = specs.iter().map(|s| format!("{}: {}", s.signature(), s.assertion)).collect();
            let prompt = prompts::rules(&types, &sigs, &lines).map_err(DialogueError::Prompt)?;
            let outcome = self.dialogue(&mut chat, prompt, pool, input)?;
            self.take(pool, outcome, "S3", input.iteration, added);
            Ok(())
        })();
        self.keep(&chat, "S3", input.iteration);
        result
    }

    fn chat<'m>(&self, model: &'m dyn Model, seed: u64) -> Chat<'m> {
        let mut chat = Chat::new(model, self.cfg.max_tokens, Some(seed));
        chat.budget = self.cfg.budget;
        chat.used_before = used_by(self.transcript.iter().map(|e| &e.turn), (0, 0));
        chat
    }

    /// The specs in a reply that name no predicate the pool has. Lines that could not be used
    /// go back once (when repairs are on) in the same chat; what is still unusable, and the
    /// names taken, are recorded as dropped.
    fn specs_of(
        &mut self,
        chat: &mut Chat<'_>,
        reply: &str,
        pool: &Pool,
        iteration: usize,
    ) -> Result<Vec<Spec>, DialogueError> {
        let (mut specs, mut problems) = parse_specs(reply, pool.types());
        if !problems.is_empty() && self.cfg.repair_rounds > 0 {
            let list: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
            let prompt = prompts::repair_specs(&list).map_err(DialogueError::Prompt)?;
            let again = chat.ask(&prompt, &[], 0.0)?;
            let (more, still) = parse_specs(&again, pool.types());
            for s in more {
                if !specs.iter().any(|k| k.name.eq_ignore_ascii_case(&s.name)) {
                    specs.push(s);
                }
            }
            // A line sent back that did not come back under its name, right or wrong, is
            // dropped with the reason it was sent back for.
            let named = |p: &SpecProblem, name: &str| p.name.eq_ignore_ascii_case(name);
            problems.retain(|p| !specs.iter().any(|s| named(p, &s.name)) && !still.iter().any(|q| named(p, &q.name)));
            problems.extend(still);
        }
        self.dropped.extend(problems.into_iter().map(|p| (iteration, p.text.clone(), p.message)));
        specs.retain(|s| {
            let taken = pool.find(&s.name).is_some();
            if taken {
                self.dropped.push((iteration, s.signature(), format!("a predicate named `{}` exists", s.name)));
            }
            !taken
        });
        Ok(specs)
    }

    fn dialogue(
        &mut self,
        chat: &mut Chat<'_>,
        prompt: prompts::Prompt,
        pool: &Pool,
        input: &RoundInput<'_>,
    ) -> Result<Outcome, DialogueError> {
        let limits = Limits::default();
        let states = checked_states(input, self.cfg.checked_states);
        let run = |c: &Checked| run_on_states(c, pool, input.programs, &limits, input.data, &states);
        let cfg = RepairConfig { rounds: self.cfg.repair_rounds, limits: &limits, run: &run };
        code_dialogue(chat, prompt, &[], pool, &cfg)
    }

    /// Adds a dialogue's proposals to the pool (a name taken meanwhile is dropped), and notes
    /// a budget the dialogue found spent.
    fn take(
        &mut self,
        pool: &mut Pool,
        outcome: Outcome,
        tag: &'static str,
        iteration: usize,
        added: &mut Vec<CandId>,
    ) {
        if let Some(why) = outcome.spent {
            self.spent.get_or_insert(why);
        }
        for (what, why) in outcome.dropped {
            self.dropped.push((iteration, what, why));
        }
        for p in outcome.proposed {
            let name = p.checked.name.clone();
            let deps_cost: f64 = match &p.checked.template {
                Template::Derived { deps, .. } => deps.iter().map(|&d| pool.get(d).cost).sum(),
                _ => 0.0,
            };
            let cand = Candidate {
                name: name.clone(),
                cost: p.checked.params.len() as f64 + 1.0 + 0.5 * deps_cost,
                params: p.checked.params,
                template: p.checked.template,
                provenance: Provenance {
                    origin: "vlm".into(),
                    strategy: Some(tag.into()),
                    iteration,
                    prompt: Some(p.template.into()),
                    reply: Some(p.reply_hash),
                },
            };
            // The checks above keep the rule; the pool's own check is the last word.
            match pool.add(cand) {
                Ok(id) => added.push(id),
                Err(e) => self.dropped.push((iteration, for_message(&name, 60), e.to_string())),
            }
        }
    }

    fn keep(&mut self, chat: &Chat<'_>, strategy: &'static str, iteration: usize) {
        self.transcript.extend(chat.turns.iter().map(|t| Exchange { iteration, strategy, turn: t.clone() }));
    }
}

/// The given and selected predicates.
fn known_predicates(pool: &Pool, input: &RoundInput<'_>) -> Vec<CandId> {
    let mut v: Vec<CandId> = input.given.to_vec();
    for c in pool.closure(input.selection) {
        if !v.contains(&c) {
            v.push(c);
        }
    }
    v
}

/// `Name(?a: t, …)` of each candidate.
fn signatures(pool: &Pool, cands: &[CandId]) -> Vec<String> {
    cands.iter().map(|&c| signature(pool, c)).collect()
}

fn signature(pool: &Pool, c: CandId) -> String {
    let cand = pool.get(c);
    let vars = ["a", "b", "c", "d", "e", "f", "g", "h"];
    let params: Vec<String> = cand
        .params
        .iter()
        .enumerate()
        .map(|(i, &t)| format!("?{}: {}", vars.get(i).copied().unwrap_or("x"), pool.types().name(t)))
        .collect();
    format!("{}({})", cand.name, params.join(", "))
}

/// A candidate's signature with what it means, where that is written down (a program's
/// header, a rule's text).
fn described(pool: &Pool, c: CandId) -> String {
    let cand = pool.get(c);
    let meaning = match &cand.template {
        Template::Derived { rule, .. } => Some(rule.split_whitespace().collect::<Vec<_>>().join(" ")),
        _ => cand
            .star_source(pool.types())
            .and_then(|s| vispred_nsp::header::find_header(&s).ok())
            .map(|h| h.meaning)
            .filter(|m| !m.is_empty()),
    };
    match meaning {
        Some(m) => format!("{}: {m}", signature(pool, c)),
        None => signature(pool, c),
    }
}

/// The images of `states`, each labelled `state_k` at its top left; a state without an image
/// is left out.
fn labelled_images(input: &RoundInput<'_>, states: &[StateIx]) -> Vec<(String, Arc<Vec<u8>>)> {
    states
        .iter()
        .enumerate()
        .filter_map(|(k, &s)| {
            let obs = input.data.state(s).observation.as_ref()?;
            let mut img = images::crop(obs, None).ok()?;
            let label = format!("state_{k}");
            images::caption(&mut img, &label);
            Some((format!("{label}.png"), Arc::new(images::png(&img).ok()?)))
        })
        .collect()
}

/// The states a new program is run on: the first training task's start (the reference's
/// check), then others spread over the data.
fn checked_states(input: &RoundInput<'_>, n: usize) -> Vec<StateIx> {
    let total = input.data.num_states();
    if total == 0 || n == 0 {
        return Vec::new();
    }
    let mut out: Vec<StateIx> = Vec::new();
    let first = input.data.tasks().iter().flat_map(|t| t.demos.iter().chain(&t.prefixes)).map(|t| t.states[0]).next();
    out.extend(first);
    let step = (total / n).max(1);
    for s in (0..total).step_by(step).map(|s| s as StateIx) {
        if out.len() >= n {
            break;
        }
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

/// Runs a checked program on `states` in the sandbox; rules are left to the truth update
/// (a rule cannot raise: it can only be unstratifiable with the others).
fn run_on_states(
    c: &Checked,
    pool: &Pool,
    runner: Option<&ProgramRunner>,
    limits: &Limits,
    data: &Dataset,
    states: &[StateIx],
) -> Result<(), RunError> {
    let Template::Program { source } = &c.template else { return Ok(()) };
    let Some(runner) = runner else { return Err(RunError::NoRunner) };
    let program = NspProgram::parse(&c.name, source, pool.types(), limits)?;
    let (set, _) = NspSet::from_programs(pool.types().clone(), [Arc::new(program)])?;
    for &s in states {
        let a = runner.abstract_state_with(&set, data.state(s))?;
        if let Some(e) = a.errors().first() {
            return Err(RunError::Failed(e.clone()));
        }
    }
    Ok(())
}
