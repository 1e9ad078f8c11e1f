//! Fuzzing of every parser here that reads outside input: the three reply formats (through
//! the client's acceptance of a body, as a server's bytes reach it), error bodies,
//! `Retry-After`, numbered answers and perception profiles. Without a nightly toolchain for
//! cargo-fuzz, these are proptest runs over random inputs and mutations of a small seed
//! corpus (random byte edits, deletions, duplications and splices of JSON or TOML tokens),
//! with a fixed seed so that every run tests the same inputs, sized to take seconds.
//!
//! Each asserts that nothing panics and that what comes out is clean: text without control
//! characters (but line breaks and tabs) and without the key, within its caps; errors on one
//! line, short, without the key.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

use crate::sim::PerceptionProfile;
use crate::vlm::answers::{AnswerError, parse_numbered_answers};
use crate::vlm::guard::{self, DETAIL_CHARS, MAX_REPLY_BYTES, Redactor, Rejected};
use crate::vlm::{Message, Part, Provider, Request, wire};

const KEY: &str = "sk-fuzz/KEY+0123456789";

fn config(cases: u32) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(0x5eed_f022), failure_persistence: None, ..Config::default() }
}

/// Tokens spliced into inputs: JSON and TOML syntax, odd numbers, escapes, the key.
const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    "\"",
    ":",
    ",",
    "\\",
    "null",
    "true",
    "false",
    "-1",
    "0",
    "1e999",
    "-0.0",
    "1.5",
    "18446744073709551616",
    "99999999999999999999999999",
    "\"\\ud800\"",
    "\"\\u001b[31m\"",
    "\"\\u0000\"",
    "\"\\r\"",
    "\u{1b}]0;T\u{7}",
    "\u{202e}",
    "\u{7f}",
    "\r\n",
    "\n",
    "=",
    "#",
    "'''",
    "\"\"\"",
    "[rates]",
    "[sight]",
    "[difficulty]",
    "default",
    "unseen",
    "\"choices\"",
    "\"message\"",
    "\"content\"",
    "\"text\"",
    "\"type\"",
    "\"usage\"",
    "\"candidates\"",
    "\"parts\"",
    "\"error\"",
    "\"prompt_tokens\"",
    "\"output_tokens\"",
    KEY,
    "1. a: True",
    "2) b: false",
    "**3.**",
    "not",
    "yes",
    "no",
];

/// One edit of a byte string.
#[derive(Clone, Debug)]
enum Edit {
    Set(usize, u8),
    Insert(usize, usize),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(i, t)| Edit::Insert(i, t)),
        (any::<usize>(), 1usize..16).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), 1usize..32).prop_map(|(i, n)| Edit::Duplicate(i, n)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

/// `seed` with `edits` applied, as text (invalid UTF-8 replaced, as a server's bytes are read).
fn mutate(seed: &str, edits: &[Edit]) -> String {
    let mut b = seed.as_bytes().to_vec();
    for e in edits {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % (len + 1) };
        match *e {
            Edit::Set(i, v) if !b.is_empty() => {
                let i = i % b.len();
                b[i] = v;
            }
            Edit::Set(..) => b.push(b'x'),
            Edit::Insert(i, t) => {
                let i = at(i, b.len());
                b.splice(i..i, TOKENS[t].bytes());
            }
            Edit::Delete(i, n) => {
                let i = at(i, b.len());
                b.drain(i..(i + n).min(b.len()));
            }
            Edit::Duplicate(i, n) => {
                let i = at(i, b.len());
                let piece: Vec<u8> = b[i..(i + n).min(b.len())].to_vec();
                b.splice(i..i, piece);
            }
            Edit::Truncate(i) => b.truncate(at(i, b.len())),
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn mutated(seeds: &'static [&'static str]) -> impl Strategy<Value = String> {
    (prop::sample::select(seeds), prop::collection::vec(edit(), 0..12)).prop_map(|(s, e)| mutate(s, &e))
}

const REPLY_SEEDS: &[&str] = &[
    r#"{"choices":[{"message":{"role":"assistant","content":"1. a: True"},"finish_reason":"stop"}],"usage":{"prompt_tokens":11,"completion_tokens":3}}"#,
    r#"{"choices":[{"message":{"content":[{"type":"text","text":"x"},{"text":"\u001b[31m sk-fuzz/KEY+0123456789"}]}}]}"#,
    r#"{"choices":[{"message":{"content":null},"finish_reason":"content_filter"}],"usage":{}}"#,
    r#"{"type":"message","content":[{"type":"text","text":"1. yes: True\r\n"}],"stop_reason":"end_turn","usage":{"input_tokens":20,"output_tokens":4}}"#,
    r#"{"type":"error","error":{"type":"overloaded","message":"slow down \u001b]0;T\u0007 sk-fuzz%2FKEY%2B0123456789"}}"#,
    r#"{"candidates":[{"content":{"role":"model","parts":[{"text":"1. x: "},{"text":"False"}]},"finishReason":"STOP"}],"usageMetadata":{"promptTokenCount":30,"candidatesTokenCount":5}}"#,
    r#"{"promptFeedback":{"blockReason":"SAFETY"}}"#,
    r#"{"error":{"message":"Bearer sk-fuzz/KEY+0123456789 is invalid"}}"#,
    "",
    "[]",
];

/// JSON values built from the reply formats' own keys, to reach deep into the parsers.
fn json_value() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::Value;
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>().prop_map(|f| serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)),
        prop::sample::select(TOKENS).prop_map(|t| Value::String(t.to_string())),
        "\\PC{0,40}".prop_map(Value::String),
    ];
    const KEYS: &[&str] = &[
        "choices",
        "message",
        "content",
        "text",
        "type",
        "usage",
        "prompt_tokens",
        "completion_tokens",
        "finish_reason",
        "input_tokens",
        "output_tokens",
        "stop_reason",
        "candidates",
        "parts",
        "finishReason",
        "usageMetadata",
        "promptTokenCount",
        "candidatesTokenCount",
        "promptFeedback",
        "blockReason",
        "error",
    ];
    leaf.prop_recursive(5, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..5)
                .prop_map(|kv| Value::Object(kv.into_iter().map(|(k, v)| (k.to_string(), v)).collect())),
        ]
    })
}

fn request() -> Request {
    Request {
        messages: vec![
            Message::system("Answer each assertion."),
            Message::user(vec![
                Part::Text("1. block3 is on block4".into()),
                Part::Png(std::sync::Arc::new(b"png".to_vec())),
            ]),
        ],
        temperature: 0.0,
        max_tokens: 64,
        seed: None,
    }
}

/// Only line breaks and tabs of all control characters (and no bidirectional override).
fn clean_lines(s: &str) -> bool {
    let bidi = |c: char| matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
    !s.chars().any(|c| (c.is_control() && c != '\n' && c != '\t') || bidi(c))
}

/// One line, short, no key: what an error message may carry of server text.
fn assert_detail(d: &str) {
    assert!(!d.chars().any(char::is_control) && clean_lines(d), "{d:?}");
    assert!(d.chars().count() <= DETAIL_CHARS + 40, "{} characters", d.chars().count());
    assert!(!d.contains(KEY), "{d}");
}

fn check_body(body: &str) {
    let redactor = Redactor::new(KEY);
    let req = request();
    for provider in [Provider::OpenAi, Provider::Anthropic, Provider::Gemini] {
        match guard::accept(provider, &redactor, &req, body) {
            Ok((text, usage)) => {
                assert!(clean_lines(&text), "{text:?}");
                assert!(!text.contains(KEY) && text.len() as u64 <= MAX_REPLY_BYTES, "{text}");
                assert_eq!(guard::accounted_usage(&req, &text, usage), usage);
                let text_in = "Answer each assertion.1. block3 is on block4".len() as u64;
                assert!(usage.input_tokens <= text_in + 4096 + 16_384, "{usage:?}");
                assert!(usage.output_tokens <= 64.max((text.len() as u64).div_ceil(4)), "{usage:?}");
            }
            Err(Rejected::Malformed(d) | Rejected::Empty(d)) => assert_detail(&d),
            Err(Rejected::TooLarge) => panic!("a small body is never too large"),
        }
        assert_detail(&guard::detail(&redactor, &wire::error_detail(body)));
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn mutated_replies_are_parsed_or_rejected_cleanly(body in mutated(REPLY_SEEDS)) {
        check_body(&body);
    }
}

proptest! {
    #![proptest_config(config(5_000))]

    #[test]
    fn structured_replies_are_parsed_or_rejected_cleanly(v in json_value()) {
        check_body(&v.to_string());
    }

    #[test]
    fn any_text_as_a_body_is_rejected_cleanly(body in "\\PC{0,200}") {
        check_body(&body);
    }

    #[test]
    fn retry_after_never_panics(v in prop_oneof![
        "\\PC{0,20}",
        any::<f64>().prop_map(|f| f.to_string()),
        any::<f64>().prop_map(|f| format!("{f:e}")),
    ]) {
        let _ = crate::vlm::client::parse_retry_after(&v);
    }
}

const ANSWER_SEEDS: &[&str] = &[
    "1. block3 is on block4: True\n2. the gripper is open: false\n3) x: yes",
    "```\n**1.** ratio: 3 blocks: **False**\n- 2) cup0 is filled: TRUE.\n```",
    "Sure! Here are my answers.\n1. a: True\n2. b: maybe\n4. d: True\n5. e: False\n4. d: False",
    "1. True\r\n2 False\r\n999999. x: True\n0. y: no",
];

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn numbered_answers_give_one_verdict_per_assertion(
        reply in prop_oneof![mutated(ANSWER_SEEDS), "\\PC{0,300}"],
        n in 0usize..12,
    ) {
        let verdicts = parse_numbered_answers(&reply, n);
        prop_assert_eq!(verdicts.len(), n);
        for v in verdicts {
            if let Err(AnswerError::Unclear(line)) = v {
                prop_assert!(!line.chars().any(char::is_control) && line.chars().count() <= 200, "{:?}", line);
            }
        }
    }
}

const PROFILE_SEEDS: &[&str] = &[
    include_str!("../profiles/vlm-like.toml"),
    include_str!("../profiles/vlm-sticky.toml"),
    include_str!("../profiles/uniform-5.toml"),
    "name = \"x\"\n[rates]\ndefault = 0.1\nholding = 0.2\n[difficulty]\nsmall_fraction = 0.1\nsmall_rate = 0.2\n\
     occluded_rate = 0.4\n[sight]\nmin_in_crop = 0.3\nmin_visible = 0.3\nunseen = \"error\"\n",
    "[rates\n",
];

fn check_profile(text: &str) {
    match PerceptionProfile::parse(text, "fuzz.toml") {
        Ok(p) => {
            let rates = [p.default_rate, p.difficulty.small_rate, p.sight.min_in_crop, p.sight.min_visible];
            assert!(rates.iter().chain(p.rates.values()).all(|r| (0.0..=1.0).contains(r)), "{p:?}");
            assert!(!p.name.chars().any(char::is_control), "{:?}", p.name);
        }
        Err(e) => {
            assert_eq!(e.file, "fuzz.toml");
            assert!(e.line <= text.lines().count() + 1, "line {} of {}", e.line, text.lines().count());
            assert!(!e.message.is_empty());
        }
    }
}

proptest! {
    #![proptest_config(config(3_000))]

    #[test]
    fn mutated_profiles_load_or_fail_with_a_located_error(text in mutated(PROFILE_SEEDS)) {
        check_profile(&text);
    }

    #[test]
    fn any_text_as_a_profile_fails_with_a_located_error(text in "\\PC{0,200}") {
        check_profile(&text);
    }
}
