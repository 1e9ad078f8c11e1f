//! A proposal dialogue with the model: prompts sent in one chat (a later step sees the earlier
//! ones' images and answers, docs/design.md §3.3), every exchange kept for the transcript, and the
//! repair loop — what a code reply held is checked, and what failed goes back with its errors
//! for a bounded number of rounds; what still fails is dropped and reported, never fatal.

use std::sync::Arc;

use vispred_core::text::{escape_control_keep_lines, for_message, truncate_chars};
use vispred_perception::vlm::{Message, Part, Reply, Request, Role, VlmClient, VlmError};

use super::check::{Checked, Rejection, check_program, check_rule};
use super::prompts::{self, Prompt};
use super::reply::{Piece, extract};
use crate::candidate::Pool;

/// Why a dialogue stopped.
#[derive(Debug, thiserror::Error)]
pub enum DialogueError {
    #[error("the model: {0}")]
    Model(#[from] VlmError),
    #[error(transparent)]
    Prompt(#[from] super::prompts::PromptError),
    /// The run's request or token budget is spent (`vlm.max_requests`, `vlm.max_tokens`).
    #[error("{0}")]
    Budget(String),
}

/// Why a checked program failed when run on recorded states; its text goes back to the model
/// in the repair prompt.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("programs cannot be run in this session")]
    NoRunner,
    #[error(transparent)]
    Load(#[from] vispred_nsp::LoadError),
    #[error(transparent)]
    Set(#[from] vispred_nsp::SetError),
    #[error(transparent)]
    Perceiver(#[from] vispred_perception::PerceptionError),
    /// It failed on some objects of a recorded state (the error names them).
    #[error("{0} (in one of the recorded states; the program must run in every state)")]
    Failed(vispred_nsp::CallError),
}

/// What a run may spend on the model: replies and tokens (in plus out). A reply from the cache
/// counts as much as a fresh one, so a budgeted rerun or a resumed run stops at the same
/// question as the first run did and learns the same model; retried attempts of one question
/// are not counted (providers do not bill failed requests).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Budget {
    pub max_requests: Option<u64>,
    pub max_tokens: Option<u64>,
}

/// What answers prompts: the VLM client, or a script in tests.
pub trait Model {
    fn complete(&self, request: &Request) -> Result<Reply, VlmError>;
}

impl Model for VlmClient {
    fn complete(&self, request: &Request) -> Result<Reply, VlmError> {
        VlmClient::complete(self, request)
    }
}

/// One exchange, as the transcript shows it: images by name, never their bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Turn {
    pub template: &'static str,
    pub prompt: String,
    pub images: Vec<String>,
    /// The images' PNG bytes, in the order of `images` (for the run directory's copies).
    pub pngs: Vec<Arc<Vec<u8>>>,
    pub reply: String,
    /// blake3 of the reply text (hex, 16 digits): what a candidate's provenance names.
    pub reply_hash: String,
    pub cached: bool,
    pub input_tokens: u64,
    pub output_tokens: u64,
}

/// A chat: its messages so far and its turns.
pub struct Chat<'m> {
    model: &'m dyn Model,
    messages: Vec<Message>,
    pub turns: Vec<Turn>,
    pub max_tokens: u32,
    /// Fixed per call (the reference's `seed*100 + (ite+1)*10 + batch`): part of the cache key.
    pub seed: Option<u64>,
    /// Checked before each question.
    pub budget: Budget,
    /// Replies and tokens the run used before this chat (its earlier chats).
    pub used_before: (u64, u64),
}

impl<'m> Chat<'m> {
    pub fn new(model: &'m dyn Model, max_tokens: u32, seed: Option<u64>) -> Self {
        Chat {
            model,
            messages: Vec::new(),
            turns: Vec::new(),
            max_tokens,
            seed,
            budget: Budget::default(),
            used_before: (0, 0),
        }
    }

    /// Replies and tokens used so far by the run, this chat included.
    pub fn used(&self) -> (u64, u64) {
        used_by(&self.turns, self.used_before)
    }

    /// Whether the budget allows another question.
    fn check_budget(&self) -> Result<(), DialogueError> {
        let (requests, tokens) = self.used();
        if let Some(max) = self.budget.max_requests.filter(|&m| requests >= m) {
            return Err(DialogueError::Budget(format!(
                "the VLM request budget is spent ({requests} replies of vlm.max_requests={max})"
            )));
        }
        if let Some(max) = self.budget.max_tokens.filter(|&m| tokens >= m) {
            return Err(DialogueError::Budget(format!(
                "the VLM token budget is spent ({tokens} of vlm.max_tokens={max})"
            )));
        }
        Ok(())
    }

    /// Sends `prompt` (with named PNG images, shown before the text) in this chat and keeps
    /// the reply as the model's turn.
    pub fn ask(
        &mut self,
        prompt: &Prompt,
        images: &[(String, Arc<Vec<u8>>)],
        temperature: f64,
    ) -> Result<String, DialogueError> {
        self.check_budget()?;
        let mut parts: Vec<Part> = images.iter().map(|(_, png)| Part::Png(png.clone())).collect();
        parts.push(Part::Text(prompt.text.clone()));
        self.messages.push(Message::user(parts));
        let request =
            Request { messages: self.messages.clone(), temperature, max_tokens: self.max_tokens, seed: self.seed };
        let reply = match self.model.complete(&request) {
            Ok(r) => r,
            Err(e) => {
                // The chat stays as it was before the failed question.
                self.messages.pop();
                return Err(e.into());
            }
        };
        self.messages.push(Message { role: Role::Assistant, parts: vec![Part::Text(reply.text.clone())] });
        self.turns.push(Turn {
            template: prompt.template,
            prompt: prompt.text.clone(),
            images: images.iter().map(|(n, _)| n.clone()).collect(),
            pngs: images.iter().map(|(_, png)| png.clone()).collect(),
            reply: reply.text.clone(),
            reply_hash: reply_hash(&reply.text),
            cached: reply.cached,
            input_tokens: reply.usage.input_tokens,
            output_tokens: reply.usage.output_tokens,
        });
        Ok(reply.text)
    }
}

/// `before` plus the replies and tokens of `turns`.
pub fn used_by<'t>(turns: impl IntoIterator<Item = &'t Turn>, before: (u64, u64)) -> (u64, u64) {
    turns
        .into_iter()
        .fold(before, |(r, t), turn| (r + 1, t.saturating_add(turn.input_tokens).saturating_add(turn.output_tokens)))
}

/// blake3 of a reply, hex, 16 digits.
pub fn reply_hash(text: &str) -> String {
    blake3::hash(text.as_bytes()).to_hex()[..16].to_string()
}

/// A candidate a dialogue produced, with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Proposed {
    pub checked: Checked,
    /// The template of the prompt whose reply held it (`code`, `rules` or `repair`).
    pub template: &'static str,
    pub reply_hash: String,
    /// Repair rounds it took (0: right the first time).
    pub repairs: usize,
}

/// What a code dialogue gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcome {
    pub proposed: Vec<Proposed>,
    /// What was dropped, and why (still failing after the last round, or a duplicate name).
    pub dropped: Vec<(String, String)>,
    /// Set when the budget ran out before a repair question: what was accepted stays.
    pub spent: Option<String>,
}

/// How a code dialogue checks and repairs.
pub struct RepairConfig<'a> {
    /// Repair rounds after the first answer.
    pub rounds: usize,
    pub limits: &'a vispred_nsp::Limits,
    /// Runs a checked program or rule on the data's states (in the sandbox); `Err` says how
    /// it failed, with the objects and state where it can.
    pub run: &'a dyn Fn(&Checked) -> Result<(), RunError>,
}

/// Asks `prompt` (a code or rules prompt) in `chat` and repairs what fails: each piece is
/// checked ([`check_program`], [`check_rule`]) and run; the errors go back in a repair prompt
/// while rounds remain. Candidates accepted in a round are visible (as names taken) to the
/// checks of later rounds through `pool_names`; the pool itself is not changed here.
pub fn code_dialogue(
    chat: &mut Chat<'_>,
    prompt: Prompt,
    images: &[(String, Arc<Vec<u8>>)],
    pool: &Pool,
    cfg: &RepairConfig<'_>,
) -> Result<Outcome, DialogueError> {
    let mut out = Outcome::default();
    let mut prompt = prompt;
    let mut images = images;
    // What was sent back and has not come back right yet: dropped, with its last error, if
    // the rounds end first (a repair reply may leave a piece out).
    let mut open: Vec<(String, String)> = Vec::new();
    for round in 0..=cfg.rounds {
        let reply = match chat.ask(&prompt, images, 0.0) {
            Ok(r) => r,
            Err(DialogueError::Budget(why)) if round > 0 => {
                out.spent = Some(why);
                break;
            }
            Err(e) => return Err(e),
        };
        let hash = reply_hash(&reply);
        let extracted = extract(&reply);
        let mut errors: Vec<(String, String)> = Vec::new();
        if extracted.pieces.is_empty() {
            errors.push((
                "the reply".into(),
                "no program or rule was found: answer with one fenced code block per predicate".into(),
            ));
        }
        if extracted.unterminated {
            errors.push(("the reply".into(), "it was cut off inside a code block: keep each block short".into()));
        }
        for (k, piece) in extracted.pieces.iter().enumerate() {
            let name = piece_name(piece, k);
            let checked = match piece {
                Piece::Program(src) => check_program(src, pool, cfg.limits),
                Piece::Rule(rule) => check_rule(rule, pool),
            };
            match checked {
                Ok(c) if out.proposed.iter().any(|p| p.checked.name.eq_ignore_ascii_case(&c.name)) => {
                    out.dropped.push((c.name.clone(), "proposed twice; the first stands".into()));
                }
                Ok(c) => match (cfg.run)(&c) {
                    Ok(()) => {
                        open.retain(|(n, _)| *n != name);
                        out.proposed.push(Proposed {
                            checked: c,
                            template: prompt.template,
                            reply_hash: hash.clone(),
                            repairs: round,
                        });
                    }
                    Err(e) => errors.push((name, bounded(&e.to_string()))),
                },
                Err(Rejection::Duplicate(n)) => {
                    open.retain(|(m, _)| *m != name);
                    out.dropped.push((n.clone(), format!("a predicate named `{n}` exists")));
                }
                Err(Rejection::Repair(e)) => errors.push((name, bounded(&e))),
            }
        }
        for (n, e) in &errors {
            match open.iter_mut().find(|(m, _)| m == n) {
                Some(entry) => entry.1 = e.clone(),
                None => open.push((n.clone(), e.clone())),
            }
        }
        if errors.is_empty() || round == cfg.rounds {
            break;
        }
        let list: Vec<String> = errors.iter().map(|(n, e)| format!("{n}: {e}")).collect();
        prompt = prompts::repair(&list).map_err(DialogueError::Prompt)?;
        images = &[];
    }
    // Whole-reply problems ("no program was found") are not pieces left open.
    out.dropped.extend(open.into_iter().filter(|(n, _)| n != "the reply"));
    Ok(out)
}

/// How errors name a piece: its header's or head's name, else its place in the reply.
fn piece_name(piece: &Piece, k: usize) -> String {
    let named = match piece {
        Piece::Program(src) => vispred_nsp::header::find_header(src).ok().map(|h| h.name),
        Piece::Rule(rule) => rule
            .trim_start_matches('(')
            .trim_start()
            .strip_prefix(":derived")
            .and_then(|r| r.trim_start().strip_prefix('('))
            .and_then(|r| r.split(|c: char| c.is_whitespace() || c == ')').next())
            .filter(|n| !n.is_empty())
            .map(str::to_string),
    };
    named.map_or_else(|| format!("block {} of the reply", k + 1), |n| format!("`{}`", for_message(&n, 60)))
}

/// The longest error message sent back or kept for one piece, in characters.
const MAX_MESSAGE: usize = 2000;

/// An error message as it goes back to the model and into the transcript: control characters
/// escaped (a reply's own text may be quoted in it) and cut, so that nothing a reply holds
/// can make a repair prompt or a report line unbounded.
fn bounded(message: &str) -> String {
    truncate_chars(&escape_control_keep_lines(message), MAX_MESSAGE).into_owned()
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::time::Duration;

    use vispred_perception::vlm::Usage;

    use super::*;

    /// Answers from a script, in order, and records what it was asked.
    struct Script {
        replies: RefCell<Vec<String>>,
        asked: RefCell<Vec<Request>>,
    }

    impl Script {
        fn new(replies: &[&str]) -> Self {
            Script {
                replies: RefCell::new(replies.iter().rev().map(|s| s.to_string()).collect()),
                asked: Default::default(),
            }
        }
    }

    impl Model for Script {
        fn complete(&self, request: &Request) -> Result<Reply, VlmError> {
            self.asked.borrow_mut().push(request.clone());
            let text = self.replies.borrow_mut().pop().ok_or_else(|| VlmError::Empty {
                provider: vispred_perception::vlm::Provider::OpenAi,
                url: "script".into(),
                detail: "the script has no more replies".into(),
            })?;
            Ok(Reply {
                text,
                usage: Usage { input_tokens: 10, output_tokens: 5 },
                latency: Duration::ZERO,
                cached: false,
                attempts: 1,
            })
        }
    }

    const BARE: &str = "# Bare(?b: block) — nothing is on the block\n\
                         def holds(state, objects):\n    b, = objects\n    return state.get(b, \"z\") > 0\n";

    fn prompt() -> Prompt {
        Prompt { template: "code", text: "write Bare and Tall".into() }
    }

    fn run_all(_: &Checked) -> Result<(), RunError> {
        Ok(())
    }

    #[test]
    fn a_broken_program_is_sent_back_with_its_error_and_repaired() {
        let pool = super::super::tests::blocks_pool();
        let broken = BARE.replace("> 0\n", ">\n");
        let first = format!("```python\n{broken}```\n```python\n{}```", BARE.replace("Bare", "Tall"));
        let second = format!("Fixed:\n```python\n{BARE}```");
        let model = Script::new(&[&first, &second]);
        let mut chat = Chat::new(&model, 1000, Some(7));
        let limits = vispred_nsp::Limits::default();
        let cfg = RepairConfig { rounds: 2, limits: &limits, run: &run_all };
        let out = code_dialogue(&mut chat, prompt(), &[], &pool, &cfg).unwrap();
        let names: Vec<(&str, usize, &str)> =
            out.proposed.iter().map(|p| (p.checked.name.as_str(), p.repairs, p.template)).collect();
        assert_eq!(names, [("Tall", 0, "code"), ("Bare", 1, "repair")]);
        assert!(out.dropped.is_empty(), "{:?}", out.dropped);
        // The repair prompt names the predicate and the line, in the same chat.
        let asked = model.asked.borrow();
        assert_eq!(asked.len(), 2);
        assert_eq!(asked[1].messages.len(), 3, "question, answer, repair");
        assert_eq!(asked[1].messages[1].role, Role::Assistant);
        let Part::Text(repair) = &asked[1].messages[2].parts[0] else { panic!() };
        assert!(repair.contains("`Bare`: proposal:4:"), "{repair}");
        assert_eq!(chat.turns.len(), 2);
        assert_eq!(chat.turns[1].reply_hash, reply_hash(&second));
    }

    #[test]
    fn prose_without_code_a_failing_run_and_exhausted_rounds_are_reported_not_fatal() {
        let pool = super::super::tests::blocks_pool();
        let model = Script::new(&["I think Bare means nothing is on top.", &format!("```python\n{BARE}```")]);
        let mut chat = Chat::new(&model, 1000, None);
        let limits = vispred_nsp::Limits::default();
        let fails = |c: &Checked| {
            let message = "state.get: no feature `z`".to_string();
            let fault = vispred_nsp::Fault::Runtime { message };
            Err(RunError::Failed(vispred_nsp::CallError {
                predicate: c.name.clone(),
                objects: vec!["block3".into()],
                fault,
            }))
        };
        let cfg = RepairConfig { rounds: 1, limits: &limits, run: &fails };
        let out = code_dialogue(&mut chat, prompt(), &[], &pool, &cfg).unwrap();
        assert!(out.proposed.is_empty());
        let why = "Bare(block3): state.get: no feature `z` (in one of the recorded states; the program must run in \
                   every state)";
        assert_eq!(out.dropped, [("`Bare`".to_string(), why.to_string())]);
        let asked = model.asked.borrow();
        let Part::Text(repair) = &asked[1].messages[2].parts[0] else { panic!() };
        assert!(repair.contains("no program or rule was found"), "{repair}");
        // A model error ends the dialogue with the error, and the chat is as before it.
        let empty = Script::new(&[]);
        let mut chat = Chat::new(&empty, 1000, None);
        assert!(matches!(
            code_dialogue(&mut chat, prompt(), &[], &pool, &cfg),
            Err(DialogueError::Model(VlmError::Empty { .. }))
        ));
        assert!(chat.turns.is_empty() && chat.messages.is_empty());
    }

    #[test]
    fn rules_names_taken_and_repeats_are_dropped_with_reasons() {
        let pool = super::super::tests::blocks_pool();
        let reply = "```pddl\n(:derived (Atop ?a - block ?b - block) (Atop ?b ?a))\n(:derived (Above ?a - block ?b - block) (Atop ?a ?b))\n(:derived (above ?a - block ?b - block) (Atop ?b ?a))\n```";
        let model = Script::new(&[reply]);
        let mut chat = Chat::new(&model, 1000, None);
        let limits = vispred_nsp::Limits::default();
        let cfg = RepairConfig { rounds: 0, limits: &limits, run: &run_all };
        let out =
            code_dialogue(&mut chat, Prompt { template: "rules", text: "rules".into() }, &[], &pool, &cfg).unwrap();
        assert_eq!(out.proposed.len(), 1);
        assert_eq!(out.proposed[0].checked.name, "Above");
        let why: Vec<&str> = out.dropped.iter().map(|d| d.1.as_str()).collect();
        assert_eq!(why, ["a predicate named `Atop` exists", "proposed twice; the first stands"]);
    }

    /// docs/design.md §3.5: a code reply that writes a concept as Python over atoms is asked for it as a
    /// rule, and the rule the repair gives joins with the code round's programs.
    #[test]
    fn a_concept_written_over_atoms_comes_back_as_a_rule() {
        let pool = super::super::tests::blocks_pool();
        let over_atoms = "# Covered(?b: block) — something is on the block\n\
                          def holds(atoms, objects):\n    b, = objects\n    \
                          return any([a.predicate == \"Atop\" and a.objects[1] == b for a in atoms])\n";
        let first = format!("```python\n{BARE}```\n```python\n{over_atoms}```");
        let second = "```pddl\n(:derived (Covered ?b - block) (exists (?x - block) (Atop ?x ?b)))\n```";
        let model = Script::new(&[&first, second]);
        let mut chat = Chat::new(&model, 1000, None);
        let limits = vispred_nsp::Limits::default();
        let cfg = RepairConfig { rounds: 1, limits: &limits, run: &run_all };
        let out = code_dialogue(&mut chat, prompt(), &[], &pool, &cfg).unwrap();
        let names: Vec<(&str, &str)> = out.proposed.iter().map(|p| (p.checked.name.as_str(), p.template)).collect();
        assert_eq!(names, [("Bare", "code"), ("Covered", "repair")]);
        assert!(matches!(out.proposed[1].checked.template, crate::candidate::Template::Derived { .. }));
        let asked = model.asked.borrow();
        let Part::Text(repair) = &asked[1].messages[2].parts[0] else { panic!() };
        assert!(repair.contains("`Covered`") && repair.contains("(:derived"), "{repair}");
    }
}
