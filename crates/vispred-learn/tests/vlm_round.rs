//! One VLM proposal round on the gates world, with a scripted model: S2's specs (one with a
//! type the world lacks), code with a syntax error and a program that raises in the recorded
//! states, the repair round, then S3's rule over what S2 added. The programs run in the
//! sandbox on the data's states before they are taken.

mod common;

use std::cell::RefCell;
use std::time::Duration;

use common::{Gates, perception, setup};
use vispred_core::Environment;
use vispred_learn::candidate::Template;
use vispred_learn::initial::{initial_domain, initial_hlas};
use vispred_learn::operators::Abstracted;
use vispred_learn::propose::vlm::dialogue::{DialogueError, Model};
use vispred_learn::propose::vlm::round::{VlmConfig, VlmProposer};
use vispred_learn::propose::{RoundInput, Strategy};
use vispred_learn::select::classify_records;
use vispred_learn::truth::{ProgramRunner, TruthContext};
use vispred_nsp::{Limits, LocalEngine, NspSet};
use vispred_perception::vlm::{Part, Reply, Request, Usage, VlmError};
use vispred_perception::{Perceiver, PerceiverConfig};

/// Replies in order; records the last user text of each request.
struct Script {
    replies: RefCell<Vec<String>>,
    asked: RefCell<Vec<String>>,
}

impl Model for Script {
    fn complete(&self, request: &Request) -> Result<Reply, VlmError> {
        let last = request
            .messages
            .last()
            .and_then(|m| m.parts.iter().find_map(|p| if let Part::Text(t) = p { Some(t.clone()) } else { None }));
        self.asked.borrow_mut().push(last.unwrap_or_default());
        let text =
            self.replies.borrow_mut().pop().ok_or_else(|| {
                VlmError::Cache(vispred_perception::vlm::ReplyCacheError::Other("script ran out".into()))
            })?;
        Ok(Reply {
            text,
            usage: Usage { input_tokens: 1, output_tokens: 1 },
            latency: Duration::ZERO,
            cached: false,
            attempts: 1,
        })
    }
}

/// A model whose replies have no text.
struct Empty;

impl Model for Empty {
    fn complete(&self, _: &Request) -> Result<Reply, VlmError> {
        Err(VlmError::Empty {
            provider: vispred_perception::vlm::Provider::OpenAi,
            url: "test".into(),
            detail: "finish_reason content_filter".into(),
        })
    }
}

const SPECS: &str = "# Predicate Proposals\n\
    Unlocked(?g: gate): the gate is not locked\n\
    Painted(?g: gate, ?c: colour): the gate has the colour\n\
    Wobbly(?g: gate): the gate wobbles\n";

const SPECS_AGAIN: &str =
    "# Predicate Proposals\nPaintedRed(?g: gate): the gate is red\nHue(?c: colour): still a colour\n";

const UNLOCKED_BROKEN: &str = "```python\n# Unlocked(?g: gate) — the gate is not locked\ndef holds(state, objects):\n    g, = objects\n    return state.get(g, \"locked\") <\n```\n\
    ```python\n# Wobbly(?g: gate) — the gate wobbles\ndef holds(state, objects):\n    g, = objects\n    return state.get(g, \"wobble\") > 0.5\n```";

const UNLOCKED: &str = "Here is the fix.\n```python\n# Unlocked(?g: gate) — the gate is not locked\ndef holds(state, objects):\n    g, = objects\n    return state.get(g, \"locked\") < 0.5\n```";

const CONCEPTS: &str = "# Predicate Proposals\nStillLocked(?g: gate): the gate is not Unlocked\n";

const RULES: &str = "```pddl\n(:derived (StillLocked ?g - gate) (not (Unlocked ?g)))\n```";

fn runner(env: &Gates) -> ProgramRunner {
    let set = NspSet::new(env.types());
    let engine = Box::new(LocalEngine::new(Limits::default()).unwrap());
    Perceiver::new(set, engine, perception().backend, None, PerceiverConfig::default()).unwrap()
}

#[test]
fn a_scripted_round_repairs_drops_and_adds_with_provenance() {
    let env = Gates::new(3);
    let (mut pool, _truths, data, given) = setup(&env, 6);
    let initial = initial_domain(&env).unwrap();
    let hlas = initial_hlas(&initial, &pool).unwrap();
    let truths = {
        let mut t = vispred_learn::truth::Truths::new();
        t.update(
            &TruthContext { pool: &pool, data: &data, env: &env, perception: &perception(), programs: None },
            None,
        );
        t
    };
    let mut abs = Abstracted::new(&truths, &given);
    let classified = classify_records(&data, &hlas, &mut abs);
    let programs = runner(&env);
    let p = perception();
    let input = RoundInput {
        data: &data,
        env: &env,
        perception: &p,
        programs: Some(&programs),
        given: &given,
        selection: &given,
        classified: &classified,
        iteration: 2,
        strategy: Strategy::Transitions,
    };
    let script = Script {
        replies: RefCell::new(
            [SPECS, SPECS_AGAIN, UNLOCKED_BROKEN, UNLOCKED, CONCEPTS, RULES]
                .iter()
                .rev()
                .map(|s| s.to_string())
                .collect(),
        ),
        asked: RefCell::default(),
    };
    let mut proposer = VlmProposer::new(VlmConfig { repair_rounds: 1, ..VlmConfig::default() });
    let added = proposer.propose(&script, &mut pool, &input, 0).unwrap();

    let names: Vec<&str> = added.iter().map(|&c| pool.get(c).name.as_str()).collect();
    assert_eq!(names, ["Unlocked", "StillLocked"]);
    let unlocked = pool.get(added[0]);
    assert!(matches!(unlocked.template, Template::Program { .. }));
    let prov = &unlocked.provenance;
    assert_eq!((prov.origin.as_str(), prov.strategy.as_deref(), prov.iteration), ("vlm", Some("S2"), 2));
    assert_eq!(prov.prompt.as_deref(), Some("repair"));
    assert_eq!(prov.reply.as_deref(), Some(proposer.transcript[3].turn.reply_hash.as_str()));
    let still = pool.get(added[1]);
    assert!(matches!(&still.template, Template::Derived { deps, .. } if deps == &vec![added[0]]));
    assert_eq!(still.provenance.strategy.as_deref(), Some("S3"));

    // The repair prompt carried the syntax error's place and the run's fault; the type the
    // world lacks and the program that never ran are dropped with their reasons.
    let asked = script.asked.borrow();
    assert_eq!(asked.len(), 6);
    assert!(asked[1].contains("`colour` does not exist"), "the spec line goes back: {}", asked[1]);
    assert!(asked[2].contains("PaintedRed(?g: gate): the gate is red"), "the repaired spec is coded: {}", asked[2]);
    assert!(asked[3].contains("`Unlocked`: proposal:4:"), "{}", asked[3]);
    assert!(asked[3].contains("`Wobbly`: ") && asked[3].contains("wobble"), "{}", asked[3]);
    let dropped: Vec<String> = proposer.dropped.iter().map(|(_, what, why)| format!("{what}: {why}")).collect();
    assert!(dropped.iter().any(|d| d.contains("Hue") && d.contains("`colour` does not exist")), "{dropped:?}");
    assert!(dropped.iter().any(|d| d.starts_with("`Wobbly`") && d.contains("wobble")), "{dropped:?}");
    let strategies: Vec<&str> = proposer.transcript.iter().map(|e| e.strategy).collect();
    assert_eq!(strategies, ["S2", "S2", "S2", "S2", "S3", "S3"]);
    let templates: Vec<&str> = proposer.transcript.iter().map(|e| e.turn.template).collect();
    assert_eq!(templates, ["s2_specs", "repair_specs", "code", "repair", "s3_specs", "rules"]);

    // A model that fails ends the batch with its error, not a panic.
    let silent = Script { replies: RefCell::default(), asked: RefCell::default() };
    let err = proposer.propose(&silent, &mut pool, &input, 1).unwrap_err();
    assert!(matches!(err, DialogueError::Model(_)), "{err}");
    // A reply without text (a refusal, a filtered answer) ends the batch, not the run.
    let added = proposer.propose(&Empty, &mut pool, &input, 1).unwrap();
    assert!(added.is_empty());
    assert!(proposer.dropped.last().unwrap().2.contains("gave no text"), "{:?}", proposer.dropped.last());
}

/// S2 and S3 from a hostile model: names that are PDDL words, a 10 KB name, a name renamed to
/// a keyword in the code reply. Each goes back in the repair round with a short message; what
/// the repair names well enters the pool, and nothing that breaks the rule does.
#[test]
fn a_hostile_round_sends_bad_names_back_and_keeps_them_out_of_the_pool() {
    let env = Gates::new(3);
    let (mut pool, _truths, data, given) = setup(&env, 6);
    let initial = initial_domain(&env).unwrap();
    let hlas = initial_hlas(&initial, &pool).unwrap();
    let truths = {
        let mut t = vispred_learn::truth::Truths::new();
        t.update(
            &TruthContext { pool: &pool, data: &data, env: &env, perception: &perception(), programs: None },
            None,
        );
        t
    };
    let mut abs = Abstracted::new(&truths, &given);
    let classified = classify_records(&data, &hlas, &mut abs);
    let programs = runner(&env);
    let p = perception();
    let input = RoundInput {
        data: &data,
        env: &env,
        perception: &p,
        programs: Some(&programs),
        given: &given,
        selection: &given,
        classified: &classified,
        iteration: 1,
        strategy: Strategy::Transitions,
    };
    let long = "G".repeat(10_000);
    let program = |name: &str, feature: &str| {
        format!(
            "```python\n# {name}(?g: gate) — x\ndef holds(state, objects):\n    g, = objects\n    return state.get(g, \"{feature}\") < 0.5\n```\n"
        )
    };
    let replies = [
        format!(
            "# Predicate Proposals\nand(?g: gate): the gate is open\n{long}(?g: gate): long\nUnlocked(?g: gate): not locked\n"
        ),
        "# Predicate Proposals\nAjar(?g: gate): the gate is open\n".to_string(),
        format!("{}{}", program("Exists", "locked"), program("Ajar", "open")),
        program("Unlocked", "locked"),
        "# Predicate Proposals\nnot(?g: gate): not Unlocked\nStillLocked(?g: gate): not Unlocked\n".to_string(),
        "# Predicate Proposals\n".to_string(),
        "```pddl\n(:derived (forall ?g - gate) (not (Unlocked ?g)))\n```".to_string(),
        "```pddl\n(:derived (StillLocked ?g - gate) (not (Unlocked ?g)))\n```".to_string(),
    ];
    let script = Script { replies: RefCell::new(replies.into_iter().rev().collect()), asked: RefCell::default() };
    let mut proposer = VlmProposer::new(VlmConfig { repair_rounds: 1, ..VlmConfig::default() });
    let before = pool.len();
    let added = proposer.propose(&script, &mut pool, &input, 0).unwrap();

    let names: Vec<&str> = added.iter().map(|&c| pool.get(c).name.as_str()).collect();
    assert_eq!(names, ["Ajar", "Unlocked", "StillLocked"]);
    assert_eq!(pool.len(), before + 3);
    for (_, c) in pool.iter() {
        assert!(vispred_core::name::check_name(&c.name).is_ok(), "{:.40}", c.name);
    }
    let asked = script.asked.borrow();
    assert_eq!(asked.len(), 8);
    for (k, why) in [
        (1, "`and` is a reserved PDDL word"),
        (1, "is 10000 characters long"),
        (3, "`Exists` is a reserved PDDL word"),
        (5, "`not` is a reserved PDDL word"),
        (7, "`forall` is a reserved PDDL word"),
    ] {
        assert!(asked[k].contains(why), "{why} in request {k}: {}", asked[k]);
    }
    assert!(asked.iter().all(|a| !a.contains(&"G".repeat(200))), "the long name is never sent back whole");
    // What never came back right is dropped with its reason, cut.
    let dropped: Vec<String> = proposer.dropped.iter().map(|(_, what, why)| format!("{what}: {why}")).collect();
    for why in [
        "`and` is a reserved",
        "is 10000 characters long",
        "`Exists` is a reserved",
        "`not` is a reserved",
        "`forall` is a reserved",
    ] {
        assert!(dropped.iter().any(|d| d.contains(why)), "{why} not in {dropped:?}");
    }
    assert!(dropped.iter().all(|d| d.len() < 500), "{dropped:?}");
}
