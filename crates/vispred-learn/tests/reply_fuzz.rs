//! A fuzz test of the reply parsers (`propose/vlm/`: `specs.rs`, `reply.rs`, `check.rs`):
//! replies made by mutating a small seed corpus — tokens inserted, ranges cut, doubled and
//! spliced, characters swapped for control characters, bidirectional overrides and long runs —
//! never panic, and whatever passes keeps the identifier rule. Cases come from a fixed seed so
//! every run checks the same replies; `VISPRED_FUZZ_CASES` runs more.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use vispred_core::name::check_name;
use vispred_core::rng::Rng;
use vispred_core::{Feature, Predicate, PredicateKind, PredicateTable, TypeTable};
use vispred_learn::candidate::Pool;
use vispred_learn::propose::vlm::check::{Rejection, check_program, check_rule};
use vispred_learn::propose::vlm::reply::{Piece, extract};
use vispred_learn::propose::vlm::specs::parse_specs;
use vispred_nsp::Limits;

fn pool() -> Pool {
    let mut t = TypeTable::new();
    t.add_with_features("robot", None, vec![Feature::visible("fingers")]).unwrap();
    t.add_with_features("block", None, vec![Feature::visible("pose_z")]).unwrap();
    let types = Arc::new(t);
    let block = types.get("block").unwrap();
    let mut given = PredicateTable::new();
    let kind = PredicateKind::Primitive;
    given.add(Predicate { name: "Atop".into(), params: vec![block, block], param_names: Vec::new(), kind }).unwrap();
    Pool::new(types, &given)
}

const SEEDS: &[&str] = &[
    "# Predicate Proposals\n1. **Grasped(?r: robot, ?b: block)**: the robot holds the block.\n- `Bare(?b:block)`: nothing is on it\n",
    "Sure!\n```python\n# Raised(?b: block) — the block is up\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0.1\n```\nDone.",
    "```python\n_M = 0.1\ndef _near(a, b):\n    return abs(a - b) < _M\n\n# Near(?a: block, ?b: block) — close\ndef holds(state, objects):\n    a, b = objects\n    return _near(state.get(a, \"pose_z\"), state.get(b, \"pose_z\"))\n\n# Low(?b: block) — low\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") <= 0.1\n```",
    "```pddl\n(:derived (Above ?a - block ?b - block)\n  (or (Atop ?a ?b) (exists (?c - block) (and (Atop ?a ?c) (Above ?c ?b)))))\n(:derived (Clear ?b - block) (not (exists (?x - block) (Atop ?x ?b))))\n```",
    "The concept is:\n(:derived (Covered ?b - block) (exists (?x - block) (Atop ?x ?b)))\nand a program:\n# Up(?b: block) — up\ndef holds(state, objects):\n    b, = objects\n    return state.get(b, \"pose_z\") > 0",
    "```python\nimport numpy as np\n# and(?b: block) — x\ndef holds(state: State, objects) -> bool:\n    b, = objects\n    try:\n        return np.abs(state.get(b, \"pose_z\")) > 0.1\n    except KeyError:\n        return False\n",
];

/// Pieces a mutation inserts: the syntax the parsers look for, and what breaks names and lines.
const TOKENS: &[&str] = &[
    "```",
    "```python\n",
    "~~~",
    "\n",
    "(",
    ")",
    "(?",
    "()",
    "?b: block",
    "?x - block",
    ":",
    " — ",
    "#",
    "# ",
    "(:derived",
    "(:derived (",
    "def holds(state, objects):\n",
    "def _X_NSP_holds(state, objects):\n",
    "    ",
    "\t",
    "return ",
    "objects",
    "b, = objects\n",
    "\"",
    "'''",
    "\"\"\"",
    ";",
    "and",
    "not",
    "exists",
    "Exists",
    "forall",
    "lambda",
    "../",
    "/",
    ".",
    "\u{1b}[31m",
    "\u{202e}",
    "\u{0}",
    "\r\n",
    "é",
    "Ü",
    "—",
    "**",
    "`",
    "1. ",
    "- ",
    "Name",
    "_x",
    "9",
];

/// One mutation of `s` (at char boundaries), drawing from `rng`.
fn mutate(s: &str, rng: &mut Rng) -> String {
    let bounds: Vec<usize> = s.char_indices().map(|(i, _)| i).chain([s.len()]).collect();
    let at = |rng: &mut Rng| bounds[rng.below(bounds.len())];
    let (a, b) = {
        let (x, y) = (at(rng), at(rng));
        (x.min(y), x.max(y))
    };
    match rng.below(7) {
        0 | 1 => {
            let p = at(rng);
            format!("{}{}{}", &s[..p], TOKENS[rng.below(TOKENS.len())], &s[p..])
        }
        2 => format!("{}{}", &s[..a], &s[b..]),
        3 => format!("{}{}{}", &s[..b], &s[a..b], &s[b..]),
        4 => {
            let other = SEEDS[rng.below(SEEDS.len())];
            let cut = other.char_indices().map(|(i, _)| i).nth(rng.below(other.chars().count() + 1));
            format!("{}{}", &s[..a], &other[cut.unwrap_or(other.len())..])
        }
        5 => {
            let run = ["x", "(", "?", "#"][rng.below(4)].repeat(1 + rng.below(3000));
            format!("{}{run}{}", &s[..a], &s[a..])
        }
        _ => s[..b].to_string(),
    }
}

/// How many specs and pieces passed and were refused, so a corpus that stopped reaching the
/// checks would be noticed.
#[derive(Default)]
struct Tally {
    specs: usize,
    taken: usize,
    refused: usize,
}

/// Runs every parser on `reply` as the proposer does, checking what can be checked.
fn parse_everything(reply: &str, pool: &Pool, limits: &Limits, tally: &mut Tally) {
    let (specs, problems) = parse_specs(reply, pool.types());
    tally.specs += specs.len();
    for s in &specs {
        assert_eq!(check_name(&s.name), Ok(()), "a spec that passed breaks the rule");
    }
    for p in &problems {
        assert!(!p.message.is_empty() && p.text.chars().count() < 200);
    }
    for piece in extract(reply).pieces {
        let checked = match &piece {
            Piece::Program(src) => check_program(src, pool, limits),
            Piece::Rule(rule) => check_rule(rule, pool),
        };
        match checked {
            Ok(c) => {
                assert_eq!(check_name(&c.name), Ok(()), "a piece that passed breaks the rule");
                tally.taken += 1;
            }
            Err(Rejection::Repair(m)) => {
                assert!(!m.is_empty());
                tally.refused += 1;
            }
            Err(Rejection::Duplicate(n)) => assert!(pool.find(&n).is_some()),
        }
    }
}

#[test]
fn mutated_replies_never_panic_the_parsers_and_what_passes_keeps_the_rule() {
    let cases: usize = std::env::var("VISPRED_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(4000);
    let pool = pool();
    let limits = Limits::default();
    let mut rng = Rng::new(0x5eed_f022);
    let mut tally = Tally::default();
    for case in 0..cases {
        let mut reply = if rng.below(8) == 0 {
            (0..rng.below(40)).map(|_| TOKENS[rng.below(TOKENS.len())]).collect()
        } else {
            SEEDS[rng.below(SEEDS.len())].to_string()
        };
        for _ in 0..1 + rng.below(6) {
            reply = mutate(&reply, &mut rng);
        }
        if let Err(panic) = catch_unwind(AssertUnwindSafe(|| parse_everything(&reply, &pool, &limits, &mut tally))) {
            let why =
                panic.downcast_ref::<String>().cloned().or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!("case {case}: {why:?} on {:?}", vispred_core::text::truncate_chars(&reply, 2000));
        }
    }
    assert!(
        tally.specs > cases / 20 && tally.taken > cases / 10 && tally.refused > cases / 10,
        "{}, {}, {}",
        tally.specs,
        tally.taken,
        tally.refused
    );
}
