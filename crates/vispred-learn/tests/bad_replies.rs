//! A corpus of realistic bad replies to the code prompt — the mistakes models make when they
//! write predicate programs and rules — run through extraction and checking as the proposer
//! does. Each must end in a taken piece or a rejection whose message says what is wrong and
//! where, never a panic; the repair prompt sends these messages back verbatim.

use std::sync::Arc;

use std::cell::RefCell;
use std::time::Duration;
use vispred_core::{Feature, Predicate, PredicateKind, PredicateTable, TypeTable};

use vispred_learn::candidate::{AddError, Candidate, Pool, Provenance};
use vispred_learn::propose::vlm::check::{Checked, Rejection, check_program, check_rule};
use vispred_learn::propose::vlm::dialogue::{Chat, Model, RepairConfig, code_dialogue};
use vispred_learn::propose::vlm::prompts::Prompt;
use vispred_learn::propose::vlm::reply::{Piece, extract};
use vispred_learn::propose::vlm::specs::parse_specs;
use vispred_nsp::Limits;
use vispred_perception::vlm::{Part, Reply, Request, Usage, VlmError};

/// A robot (visible `fingers`) and blocks (visible `pose_z`), with `Atop(block, block)` given.
fn pool() -> Pool {
    let mut t = TypeTable::new();
    t.add_with_features("robot", None, vec![Feature::visible("fingers")]).unwrap();
    t.add_with_features("block", None, vec![Feature::visible("pose_z")]).unwrap();
    let types = Arc::new(t);
    let block = types.get("block").unwrap();
    let mut given = PredicateTable::new();
    given
        .add(Predicate {
            name: "Atop".into(),
            params: vec![block, block],
            param_names: Vec::new(),
            kind: PredicateKind::Primitive,
        })
        .unwrap();
    Pool::new(types, &given)
}

/// Each piece of `reply`: the name it was taken under, or the rejection's message.
fn outcomes(reply: &str) -> Vec<Result<String, String>> {
    let pool = pool();
    let limits = Limits::default();
    extract(reply)
        .pieces
        .iter()
        .map(|piece| {
            let checked = match piece {
                Piece::Program(src) => check_program(src, &pool, &limits),
                Piece::Rule(rule) => check_rule(rule, &pool),
            };
            checked.map(|c| c.name).map_err(|e| match e {
                Rejection::Repair(m) => m,
                Rejection::Duplicate(n) => format!("duplicate {n}"),
            })
        })
        .collect()
}

const CORPUS: &[(&str, &str)] = &[
    (
        "python_fence_with_prose",
        "Sure! Here is the predicate:\n\n```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```\n\nThis checks the height.",
    ),
    (
        "import_numpy",
        "```python\nimport numpy as np\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return np.abs(state.get(b, \"pose_z\")) > 0.1\n```",
    ),
    (
        "fstring",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    z = state.get(b, \"pose_z\")\n    print(f\"z is {z}\")\n    return z > 0.1\n```",
    ),
    (
        "while_loop",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    z = state.get(b, \"pose_z\")\n    while z > 1:\n        z = z - 1\n    return z > 0.1\n```",
    ),
    (
        "class_def",
        "```python\nclass Helper:\n    pass\n\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "try_except",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    try:\n        return state.get(b, \"pose_z\") > 0.1\n    except KeyError:\n        return False\n```",
    ),
    (
        "with_statement",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    with open(\"log\") as f:\n        pass\n    return True\n```",
    ),
    (
        "lambda_sort",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    blocks = sorted(state.get_objects(\"block\"), key=lambda o: state.get(o, \"pose_z\"))\n    return blocks[-1] == b\n```",
    ),
    (
        "yield_generator",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    yield state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "tabs",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n\tb, = objects\n\treturn state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "mixed_indentation",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n\treturn state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "no_header",
        "```python\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "header_unknown_type",
        "```python\n# Raised(?b: cube) — the cube is up\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "header_without_question_mark",
        "```python\n# Raised(b: block) — up\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "holds_renamed",
        "```python\n# Raised(?b: block) — the block is off the table\ndef _Raised_NSP_holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "holds_wrong_arity",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state):\n    return True\n```",
    ),
    (
        "unclosed_paren",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return (state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "python2_print",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    print \"checking\"\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "smart_quotes",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \u{201c}pose_z\u{201d}) > 0.1\n```",
    ),
    (
        "type_annotations",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state: State, objects: Sequence[Object]) -> bool:\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
    (
        "python_idioms_normalised",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    z = state.get(b, \"pose_z\")\n    top = None\n    if top is None and 0.1 < z < 2.0:\n        return z ** 2 > 0.01\n    return False\n```",
    ),
    (
        "crlf_line_endings",
        "```python\r\n# Raised(?b: block) — up\r\ndef holds(state, objects):\r\n    b, = objects\r\n    return state.get(b, \"pose_z\") > 0.1\r\n```",
    ),
    (
        "given_name_reused",
        "```python\n# Atop(?a: block, ?b: block) — a is on b\ndef holds(state, objects):\n    a, b = objects\n    return state.get(a, \"pose_z\") > state.get(b, \"pose_z\")\n```",
    ),
    (
        "two_programs_one_block",
        "```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n\n# Low(?b: block) — on the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") <= 0.1\n```",
    ),
    (
        "cut_off_mid_function",
        "Here you go:\n```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"po",
    ),
    ("prose_only", "A block is raised when it is above the table. I would check its height against a threshold."),
    (
        "bare_code_in_prose",
        "The predicate can be written as\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\nand it works on any block.",
    ),
    ("rule_lisp_fence", "```lisp\n(:derived (Covered ?b - block) (exists (?x - block) (Atop ?x ?b)))\n```"),
    ("rule_unknown_predicate", "```pddl\n(:derived (Clear ?b - block) (not (exists (?x - block) (On ?x ?b))))\n```"),
    ("rule_unknown_type", "```pddl\n(:derived (Clear ?b - cube) (not (exists (?x - block) (Atop ?x ?b))))\n```"),
    ("rule_self_negating", "```pddl\n(:derived (Odd ?b - block) (not (Odd ?b)))\n```"),
    ("rule_unbalanced", "```pddl\n(:derived (Clear ?b - block) (not (exists (?x - block) (Atop ?x ?b)))\n```"),
    ("rule_unbound_variable", "```pddl\n(:derived (Clear ?b - block) (not (Atop ?x ?b)))\n```"),
    ("rule_wrong_arity", "```pddl\n(:derived (Clear ?b - block) (not (Atop ?b)))\n```"),
    (
        "rule_python_style",
        "```python\ndef Clear(atoms, objects):\n    return not any(a.predicate == 'Atop' for a in atoms)\n```",
    ),
    (
        "holds_over_atoms",
        "```python\n# Covered(?b: block) — something is on it\ndef holds(atoms, objects):\n    b, = objects\n    return any([a.predicate == \"Atop\" and a.objects[1] == b for a in atoms])\n```",
    ),
    (
        "rule_and_program_mixed",
        "```pddl\n(:derived (Covered ?b - block) (exists (?x - block) (Atop ?x ?b)))\n```\n```python\n# Raised(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```",
    ),
];

/// What each reply of [`CORPUS`] must give, piece by piece: `ok NAME`, or `err` and the
/// `|`-separated parts its message must hold (its place first, where it has one).
const EXPECTED: &[(&str, &[&str])] = &[
    ("python_fence_with_prose", &["ok Raised"]),
    ("import_numpy", &["err proposal:1:1|module `numpy` is not available|instead: delete the import"]),
    ("fstring", &["ok Raised"]),
    ("while_loop", &["err proposal:5:5|`while`|for _ in range(N):"]),
    ("class_def", &["err proposal:1:1|`class`"]),
    ("try_except", &["err proposal:4:5|`try`|6:5: `except`|test the condition first"]),
    ("with_statement", &["err proposal:4:5|`with`"]),
    ("lambda_sort", &["ok Raised"]),
    ("yield_generator", &["err proposal:4:5|`yield`|build a list"]),
    ("tabs", &["ok Raised"]),
    ("mixed_indentation", &["ok Raised"]),
    ("no_header", &["err no header found|# Holding(?robot: robot"]),
    ("header_unknown_type", &["err proposal:1:|`cube` does not exist|robot, block"]),
    ("header_without_question_mark", &["ok Raised"]),
    ("holds_renamed", &["ok Raised"]),
    ("holds_wrong_arity", &["err proposal:2:5|def holds(state, objects)|1 parameter"]),
    ("unclosed_paren", &["err proposal:5:1|expected symbol ')'"]),
    ("python2_print", &["err proposal:4:11|the line reads `print"]),
    ("smart_quotes", &["err proposal:4:25|invalid input `“`"]),
    ("type_annotations", &["ok Raised"]),
    ("python_idioms_normalised", &["ok Raised"]),
    ("crlf_line_endings", &["ok Raised"]),
    ("given_name_reused", &["err duplicate Atop"]),
    ("two_programs_one_block", &["ok Raised", "ok Low"]),
    ("cut_off_mid_function", &["err proposal:4:25|unterminated string literal"]),
    ("prose_only", &[]),
    ("bare_code_in_prose", &["ok Raised"]),
    ("rule_lisp_fence", &["ok Covered"]),
    ("rule_unknown_predicate", &["err rule:1:57|unknown predicate `On`"]),
    ("rule_unknown_type", &["err rule:1:23|unknown type `cube`"]),
    ("rule_self_negating", &["err `Odd`|not stratifiable|only positively"]),
    ("rule_unbalanced", &["err rule:1:1|unclosed `(`"]),
    ("rule_unbound_variable", &["err rule:1:41|unbound variable ?x"]),
    ("rule_wrong_arity", &["err rule:1:35|`Atop` takes 2 argument(s), found 1"]),
    ("rule_python_style", &["err no header found|written as one `(:derived"]),
    ("holds_over_atoms", &["err proposal:2:|not atoms|`(:derived (Name ?x - type) body)`"]),
    ("rule_and_program_mixed", &["ok Covered", "ok Raised"]),
];

#[test]
fn every_bad_reply_is_taken_or_rejected_with_a_message_that_says_where() {
    assert_eq!(CORPUS.len(), EXPECTED.len());
    for ((name, reply), (expected_name, expected)) in CORPUS.iter().zip(EXPECTED) {
        assert_eq!(name, expected_name);
        let got = outcomes(reply);
        assert_eq!(got.len(), expected.len(), "{name}: {got:?}");
        for (g, e) in got.iter().zip(expected.iter()) {
            match (g, e.split_once(' ').unwrap()) {
                (Ok(n), ("ok", want)) => assert_eq!(n, want, "{name}"),
                (Err(m), ("err", parts)) => {
                    for part in parts.split('|') {
                        assert!(m.contains(part), "{name}: `{part}` not in {m:?}");
                    }
                }
                (g, _) => panic!("{name}: expected {e}, got {g:?}"),
            }
        }
    }
}

#[test]
fn prose_only_and_cut_off_replies_are_told_apart() {
    let prose = extract(CORPUS.iter().find(|c| c.0 == "prose_only").unwrap().1);
    assert!(prose.pieces.is_empty() && !prose.fenced);
    let cut = extract(CORPUS.iter().find(|c| c.0 == "cut_off_mid_function").unwrap().1);
    assert!(cut.unterminated && cut.fenced);
}

/// Names a hostile model proposes, each with what its message must hold. Every one would break
/// the saved model: `(and ?b0)` in the domain, a file name over the system's limit, an escape
/// sequence in a log line, a program file outside its folder.
fn bad_names() -> Vec<(String, &'static str)> {
    vec![
        ("and".into(), "`and` is a reserved PDDL word"),
        ("not".into(), "`not` is a reserved PDDL word"),
        ("exists".into(), "`exists` is a reserved PDDL word"),
        ("Exists".into(), "`Exists` is a reserved PDDL word"),
        ("lambda".into(), "`lambda` is a reserved Starlark word"),
        ("x".repeat(250), "is 250 characters long; a name has at most 64"),
        ("y".repeat(10_000), "is 10000 characters long; a name has at most 64"),
        ("Is\u{1b}[31mRed".into(), "`Is\\u{1b}[31mRed` has '\\u{1b}' at character 3"),
        ("Up/Down".into(), "`Up/Down` has `/` at character 3"),
        ("../Raised".into(), "`../Raised` must start with an ASCII letter"),
    ]
}

/// What a rule's bad name is refused with: the PDDL reader refuses a control character
/// before the name is read.
fn rule_why<'a>(name: &str, why: &'a str) -> &'a str {
    if name.contains('\u{1b}') { "unexpected character '\\u{1b}'" } else { why }
}

fn program_named(name: &str) -> String {
    format!(
        "```python\n# {name}(?b: block) — the block is off the table\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```"
    )
}

fn rule_named(name: &str) -> String {
    format!("```pddl\n(:derived ({name} ?b - block) (exists (?x - block) (Atop ?x ?b)))\n```")
}

/// A message that may go back to a model and into a log: short, one line, nothing raw.
fn assert_short(m: &str) {
    assert!(m.len() < 400, "{} characters: {}", m.len(), &m[..400]);
    assert!(!m.contains('\u{1b}') && !m.contains('\n'), "{m:?}");
}

#[test]
fn names_that_break_the_identifier_rule_are_refused_with_a_short_message() {
    for (name, why) in bad_names() {
        let got = outcomes(&program_named(&name));
        let [Err(m)] = &got[..] else { panic!("{name:.40?}: {got:?}") };
        assert!(m.starts_with("proposal:1:3: the predicate name ") && m.contains(why), "{m}");
        assert!(m.contains("a name is an ASCII letter"), "the rule is stated: {m}");
        assert_short(m);
        let got = outcomes(&rule_named(&name));
        let [Err(m)] = &got[..] else { panic!("{name:.40?}: {got:?}") };
        assert!(m.starts_with("rule:1:1") && m.contains(rule_why(&name, why)), "{m}");
        assert_short(m);
    }
    // Spec lines too, with the line cut and escaped.
    for (name, why) in bad_names() {
        let reply = format!(
            "# Predicate Proposals\nRaised(?b: block): the block is up\n- {name}(?b: block): the block is up\n"
        );
        let (specs, problems) = parse_specs(&reply, pool().types());
        assert_eq!(specs.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["Raised"]);
        let [p] = &problems[..] else { panic!("{name:.40?}: {problems:?}") };
        assert_eq!(p.line, 3);
        assert!(p.message.contains(why), "{p}");
        assert_short(&p.to_string());
    }
    // Long variables and types are cut too; a variable may be a Python word.
    let long = "v".repeat(10_000);
    for reply in [
        format!("```pddl\n(:derived (Covered ?{long} - block) (exists (?x - block) (Atop ?x ?{long})))\n```"),
        format!("```pddl\n(:derived (Covered ?b - {long}) (exists (?x - block) (Atop ?x ?b)))\n```"),
        program_named("Raised").replace("?b: block", &format!("?{long}: block")),
        program_named("Raised").replace("?b: block", &format!("?b: {long}")),
    ] {
        let got = outcomes(&reply);
        let [Err(m)] = &got[..] else { panic!("{got:?}") };
        assert_short(m);
    }
    assert_eq!(outcomes(&program_named("Raised").replace("?b: block", "?in: block")), [Ok("Raised".to_string())]);
}

/// Answers from a script, in order, and records each request's last user text.
struct Script {
    replies: RefCell<Vec<String>>,
    asked: RefCell<Vec<String>>,
}

impl Script {
    fn new(replies: &[String]) -> Self {
        Script { replies: RefCell::new(replies.iter().rev().cloned().collect()), asked: RefCell::default() }
    }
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

fn candidate(c: Checked) -> Candidate {
    Candidate {
        name: c.name,
        cost: c.params.len() as f64 + 1.0,
        params: c.params,
        template: c.template,
        provenance: Provenance { origin: "vlm".into(), ..Provenance::default() },
    }
}

#[test]
fn a_bad_name_goes_back_to_the_model_and_the_repaired_predicate_enters_the_pool() {
    let limits = Limits::default();
    let run = |_: &Checked| Ok(());
    for (name, why) in bad_names() {
        for (bad, good, template) in [
            (program_named(&name), program_named("Raised"), "code"),
            (rule_named(&name), rule_named("Covered"), "rules"),
        ] {
            let mut pool = pool();
            let model = Script::new(&[bad, good]);
            let mut chat = Chat::new(&model, 1000, None);
            let cfg = RepairConfig { rounds: 1, limits: &limits, run: &run };
            let prompt = Prompt { template, text: "write them".into() };
            let out = code_dialogue(&mut chat, prompt, &[], &pool, &cfg).unwrap();
            let asked = model.asked.borrow();
            assert_eq!(asked.len(), 2, "{name:.40?}: one repair round");
            let why = if template == "rules" { rule_why(&name, why) } else { why };
            assert!(asked[1].contains(why) && asked[1].len() < 2000, "{name:.40?}: {}", asked[1]);
            assert!(!asked[1].contains('\u{1b}') && !asked[1].contains(&"y".repeat(100)));
            let [p] = &out.proposed[..] else { panic!("{name:.40?}: {:?}", out.proposed) };
            assert_eq!((p.template, p.repairs), ("repair", 1));
            let id = pool.add(candidate(p.checked.clone())).unwrap();
            assert!(["Raised", "Covered"].contains(&pool.get(id).name.as_str()));
            // The bad name itself is recorded as dropped, cut.
            assert!(out.dropped.iter().all(|(n, _)| n.len() < 100), "{:?}", out.dropped);
        }
    }
}

#[test]
fn a_bad_name_still_wrong_after_the_last_round_is_dropped_not_taken() {
    let limits = Limits::default();
    let run = |_: &Checked| Ok(());
    let model = Script::new(&[program_named("and"), program_named("and")]);
    let mut chat = Chat::new(&model, 1000, None);
    let cfg = RepairConfig { rounds: 1, limits: &limits, run: &run };
    let out = code_dialogue(&mut chat, Prompt { template: "code", text: "write".into() }, &[], &pool(), &cfg).unwrap();
    assert!(out.proposed.is_empty());
    let [(what, why)] = &out.dropped[..] else { panic!("{:?}", out.dropped) };
    assert_eq!(what, "`and`");
    assert!(why.contains("reserved PDDL word"), "{why}");
}

#[test]
fn the_pool_refuses_what_breaks_the_rule_whichever_proposer_made_it() {
    let mut pool = pool();
    let checked = check_rule("(:derived (Covered ?b - block) (exists (?x - block) (Atop ?x ?b)))", &pool).unwrap();
    for bad in ["and", "Exists", &"z".repeat(250), "a/b", "Is\u{1b}[31mRed"] {
        let mut c = candidate(checked.clone());
        c.name = bad.to_string();
        assert!(matches!(pool.add(c), Err(AddError::BadName(_))), "{bad:.40}");
    }
    assert_eq!(pool.len(), 1, "only the given predicate");
    let id = pool.add(candidate(checked.clone())).unwrap();
    assert_eq!(pool.get(id).name, "Covered");
    assert_eq!(pool.add(candidate(checked)), Err(AddError::Taken("Covered".into())));
}
