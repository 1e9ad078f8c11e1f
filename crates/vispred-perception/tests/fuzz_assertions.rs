//! Fuzzing the simulated perception's assertion parser, whose input is the text programs ask
//! (programs a model may have written): random text and sentences of its own words, with a
//! fixed proptest seed so each run tests the same inputs. Nothing may panic; the same text
//! always parses the same; errors quote the text escaped and short.

mod common;

use common::state;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use vispred_core::State;
use vispred_perception::AssertionParser;

const WORDS: &[&str] = &[
    "robot1",
    "block3",
    "block4",
    "jug7",
    "robby",
    "block0",
    "the",
    "a",
    "is",
    "isn't",
    "not",
    "no",
    "longer",
    "holding",
    "held",
    "by",
    "on",
    "top",
    "of",
    "directly",
    "inside",
    "covers",
    "touching",
    "next",
    "to",
    "above",
    "below",
    "left",
    "right",
    "open",
    "closed",
    "empty",
    "filled",
    "turned",
    "off",
    "upright",
    "tilted",
    "clear",
    "table",
    "red",
    "green",
    "gray",
    "gripper",
    "'s",
    "hand",
    "and",
    "or",
    ".",
    ",",
    "!",
    "?",
    "",
    " ",
    "\u{1b}[31m",
    "\u{202e}",
    "\0",
    "é",
    "ß",
    "İ",
    "ﬃ",
    "block3's",
    "robot1's",
    "doesn't",
    "can't",
    "won't",
];

fn config(cases: u32) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(0xa55e_7101), failure_persistence: None, ..Config::default() }
}

thread_local! {
    static WORLD: (State, AssertionParser) = (state(2, &[]), AssertionParser::new());
}

fn check(text: &str) {
    WORLD.with(|(s, p)| {
        let first = p.parse(text, s);
        assert_eq!(first, p.parse(text, s), "{text:?}");
        if let Err(e) = first {
            let m = e.to_string();
            assert!(!m.chars().any(|c| c.is_control() || c == '\u{202e}'), "{m:?}");
            assert!(m.chars().count() < 700, "{} characters", m.chars().count());
        }
    });
}

proptest! {
    #![proptest_config(config(4_000))]

    #[test]
    fn sentences_of_the_parsers_words_parse_or_fail_cleanly(
        words in prop::collection::vec(prop::sample::select(WORDS), 0..14),
        sep in prop::sample::select(vec![" ", "  ", "\t", "-", "_", ""]),
    ) {
        check(&words.join(sep));
    }

    #[test]
    fn any_text_parses_or_fails_cleanly(text in "\\PC{0,120}") {
        check(&text);
    }
}
