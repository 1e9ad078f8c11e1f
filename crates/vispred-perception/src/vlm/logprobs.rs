//! Token log-probabilities as the OpenAI-compatible and Gemini APIs report them, made safe to
//! keep: each token is placed on the reply text it produced (a byte range, so no server text
//! is kept that the reply text does not already hold), the alternatives listed at a position
//! are kept only when they are short and could start a verdict (what perception reads; the
//! rest is text the reply never held, and would only fill the cache), and every number is
//! checked. Malformed or hostile fields never
//! fail a reply: a token that cannot be read or placed has no log-probability, and a reply
//! none of whose tokens can be read has none at all.

use serde_json::{Value, json};

use super::confidence::verdict_class;
use super::guard::{Redactor, clean_text};

/// Alternatives asked for per position (OpenAI's `top_logprobs`, Gemini's `logprobs`): five
/// is within every API's range and is plenty to find the opposite of a true/false word.
pub(crate) const TOP_ASKED: u32 = 5;
/// Tokens read per reply at most; perception replies are some hundreds of tokens.
const MAX_TOKENS: usize = 16_384;
/// Alternatives kept per position at most.
const MAX_TOP: usize = 20;
/// Alternatives longer than this (in bytes, cleaned) are dropped: a verdict word's token is
/// short.
const MAX_ALT_BYTES: usize = 16;
/// How far past the previous token (in bytes) a token may be found in the text: servers
/// sometimes report tokens the text renders slightly differently (a space, a marker).
const SLACK: usize = 8;

/// One generated token: where it is in the reply text, its log-probability, and those of the
/// most likely tokens at its position that could start a true/false word
/// ([`super::confidence`]), with theirs (the chosen token may be among them).
#[derive(Clone, Debug, PartialEq)]
pub struct TokenLogprob {
    /// Byte range in [`super::Reply::text`].
    pub start: usize,
    pub end: usize,
    /// Natural log of the token's probability: finite, at most 0.
    pub logprob: f64,
    pub top: Vec<(String, f64)>,
}

/// A token as the server sent it, before it is placed on the text.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RawToken {
    pub token: String,
    pub logprob: f64,
    pub top: Vec<(String, f64)>,
}

/// A log-probability as kept: finite and at most 0 (rounding may make a certain token's a
/// hair above 0; that is 0). Anything else is no log-probability.
fn checked(v: Option<&Value>) -> Option<f64> {
    let lp = v?.as_f64()?;
    match lp {
        lp if !lp.is_finite() || lp > 1e-6 => None,
        lp => Some(lp.min(0.0)),
    }
}

fn alternatives(list: Option<&Value>, token: &str, logprob: &str) -> Vec<(String, f64)> {
    let Some(list) = list.and_then(Value::as_array) else { return Vec::new() };
    list.iter()
        .take(MAX_TOP)
        .filter_map(|alt| Some((alt.get(token)?.as_str()?.to_string(), checked(alt.get(logprob))?)))
        .collect()
}

/// `choices[0].logprobs.content[]` of an OpenAI-compatible reply: `token`, `logprob`,
/// `top_logprobs[]` of `{token, logprob}`. `None` when there is no such list.
pub(crate) fn read_openai(choice: &Value) -> Option<Vec<RawToken>> {
    let content = choice.get("logprobs")?.get("content")?.as_array()?;
    let tokens: Vec<RawToken> = content
        .iter()
        .take(MAX_TOKENS)
        .filter_map(|t| {
            Some(RawToken {
                token: t.get("token")?.as_str()?.to_string(),
                logprob: checked(t.get("logprob"))?,
                top: alternatives(t.get("top_logprobs"), "token", "logprob"),
            })
        })
        .collect();
    (!tokens.is_empty()).then_some(tokens)
}

/// `candidates[0].logprobsResult` of a Gemini reply: `chosenCandidates[]` of `{token,
/// logProbability}`, and `topCandidates[i].candidates[]` for the alternatives at step `i`.
/// Gemini writes protobuf JSON, which leaves out fields at their default, so a missing
/// `logProbability` is 0 (the token was certain).
pub(crate) fn read_gemini(candidate: &Value) -> Option<Vec<RawToken>> {
    let result = candidate.get("logprobsResult")?;
    let chosen = result.get("chosenCandidates")?.as_array()?;
    let top = result.get("topCandidates").and_then(Value::as_array);
    let lp = |c: &Value| match c.get("logProbability") {
        None => Some(0.0),
        v => checked(v),
    };
    let tokens: Vec<RawToken> = chosen
        .iter()
        .take(MAX_TOKENS)
        .enumerate()
        .filter_map(|(i, c)| {
            let alts = top.and_then(|t| t.get(i)).and_then(|t| t.get("candidates")).and_then(Value::as_array);
            let top = alts
                .into_iter()
                .flatten()
                .take(MAX_TOP)
                .filter_map(|a| Some((a.get("token")?.as_str()?.to_string(), lp(a)?)))
                .collect();
            Some(RawToken { token: c.get("token")?.as_str()?.to_string(), logprob: lp(c)?, top })
        })
        .collect();
    (!tokens.is_empty()).then_some(tokens)
}

/// The tokens placed on `text` (the reply text as callers see it: cleaned and redacted), in
/// order: each token, cleaned the way the text was, is looked for where the previous one
/// ended, or a few bytes further, and failing that without its leading and trailing spaces.
/// Tokens that are not found (a redacted key, text the server did not send) are left out;
/// alternatives are cleaned, redacted, and kept when short and verdict-like.
/// `None` when no token is placed.
pub(crate) fn place(text: &str, raw: &[RawToken], redactor: &Redactor) -> Option<Vec<TokenLogprob>> {
    let mut pos = 0;
    let mut placed = Vec::new();
    for t in raw.iter().take(MAX_TOKENS) {
        let token = clean_text(&t.token);
        if token.is_empty() {
            continue;
        }
        // A server may render a token's spaces differently from the text it returns.
        let trimmed = token.trim();
        let found = find_near(text, pos, &token)
            .map(|at| (at, token.len()))
            .or_else(|| (!trimmed.is_empty()).then(|| find_near(text, pos, trimmed).map(|at| (at, trimmed.len())))?);
        let Some((start, len)) = found else { continue };
        pos = start + len;
        let top = t
            .top
            .iter()
            .take(MAX_TOP)
            .filter_map(|(alt, lp)| {
                let alt = redactor.reply(&clean_text(alt)).into_owned();
                kept_alternative(&alt).then_some((alt, *lp))
            })
            .collect();
        placed.push(TokenLogprob { start, end: pos, logprob: t.logprob, top });
    }
    (!placed.is_empty()).then_some(placed)
}

fn kept_alternative(alt: &str) -> bool {
    alt.len() <= MAX_ALT_BYTES && verdict_class(alt).is_some()
}

/// Where `token` starts in `text` at `pos` or at most [`SLACK`] bytes after it.
fn find_near(text: &str, pos: usize, token: &str) -> Option<usize> {
    let mut end = (pos + SLACK + token.len()).min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let window = text.get(pos..end)?;
    window.find(token).map(|at| pos + at)
}

/// The tokens as the reply cache keeps them: `[start, end, logprob, [[alt, logprob], …]]`.
pub(crate) fn to_json(tokens: &[TokenLogprob]) -> Value {
    Value::Array(
        tokens
            .iter()
            .map(|t| {
                let top: Vec<Value> = t.top.iter().map(|(a, lp)| json!([a, lp])).collect();
                json!([t.start, t.end, t.logprob, top])
            })
            .collect(),
    )
}

/// Tokens the reply cache kept for `text`, checked as [`place`] makes them; `None` (no
/// log-probabilities: the answers are certain) for anything else, so an entry written before
/// log-probabilities were kept, or damaged since, still gives its reply.
pub(crate) fn from_json(v: &Value, text: &str) -> Option<Vec<TokenLogprob>> {
    let list = v.as_array()?;
    if list.is_empty() || list.len() > MAX_TOKENS {
        return None;
    }
    let mut pos = 0;
    let mut tokens = Vec::with_capacity(list.len());
    for t in list {
        let (start, end) = (t.get(0)?.as_u64()? as usize, t.get(1)?.as_u64()? as usize);
        if start < pos || start >= end || end > text.len() {
            return None;
        }
        pos = end;
        let top = t.get(3)?.as_array()?;
        if top.len() > MAX_TOP {
            return None;
        }
        let alternative = |a: &Value| {
            let alt = a.get(0)?.as_str().filter(|alt| kept_alternative(alt))?;
            Some((alt.to_string(), checked(a.get(1))?))
        };
        let top = top.iter().map(alternative).collect::<Option<Vec<_>>>()?;
        tokens.push(TokenLogprob { start, end, logprob: checked(t.get(2))?, top });
    }
    Some(tokens)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(token: &str, logprob: f64) -> RawToken {
        RawToken { token: token.into(), logprob, top: vec![(" True".into(), logprob), (" False".into(), -3.0)] }
    }

    #[test]
    fn tokens_are_placed_on_the_text_and_unplaceable_ones_left_out() {
        let text = "1. a: True\n2. b: False";
        let tokens = [raw("1", 0.0), raw(".", 0.0), raw(" a", 0.0), raw(":", 0.0), raw(" True", -0.1)];
        let placed = place(text, &tokens, &Redactor::new("")).unwrap();
        let spans: Vec<&str> = placed.iter().map(|t| &text[t.start..t.end]).collect();
        assert_eq!(spans, ["1", ".", " a", ":", " True"]);
        // A token the text does not hold is skipped; the next one is found again.
        let odd = [raw("1.", 0.0), raw("<nothing>", 0.0), raw(" a:", 0.0), raw(" False", -1.0)];
        let placed = place(text, &odd, &Redactor::new("")).unwrap();
        let spans: Vec<&str> = placed.iter().map(|t| &text[t.start..t.end]).collect();
        assert_eq!(spans, ["1.", " a:"], "` False` is beyond the slack from where `a:` ended");
        assert!(place(text, &[raw("zzz", 0.0)], &Redactor::new("")).is_none());
        // Spaces the text does not have.
        let placed = place("1.True", &[raw("1.", 0.0), raw(" True ", -0.5)], &Redactor::new("")).unwrap();
        assert_eq!((placed[1].start, placed[1].end), (2, 6));
    }

    #[test]
    fn kept_tokens_come_back_bit_for_bit_and_damaged_ones_not_at_all() {
        let text = "1. True";
        let lp = -0.123_456_789_012_345_68_f64;
        let tokens = place(text, &[raw("1. ", -1e-300), raw("True", lp)], &Redactor::new("")).unwrap();
        let back = from_json(&serde_json::from_str(&to_json(&tokens).to_string()).unwrap(), text).unwrap();
        assert_eq!(back, tokens);
        assert_eq!(back[1].logprob.to_bits(), lp.to_bits());
        for damaged in [
            json!([[0, 99, -0.1, []]]),
            json!([[3, 2, -0.1, []]]),
            json!([[0, 1, 0.5, []]]),
            json!([[0, 1, "x", []]]),
            json!([[0, 1, -0.1, [["a-very-long-alternative", -1]]]]),
            json!([[0, 1, -0.1, [["Maybe", -1]]]]),
            json!({"start": 0}),
            json!([]),
        ] {
            assert_eq!(from_json(&damaged, text), None, "{damaged}");
        }
    }

    #[test]
    fn hostile_numbers_are_no_log_probability() {
        // As a server sends it: numbers no f64 holds among them.
        let choice: Value = serde_json::from_str(
            r#"{"logprobs": {"content": [
                {"token": "1", "logprob": 1e400},
                {"token": ".", "logprob": 3.0},
                {"token": " ", "logprob": "-0.1"},
                {"token": 7, "logprob": -0.1},
                {"token": "T", "logprob": null},
                {"token": "True", "logprob": -0.2, "top_logprobs": [{"token": "True", "logprob": -1e999}, {"token": "False"}, "x"]}
            ]}}"#,
        )
        .unwrap();
        let read = read_openai(&choice).unwrap();
        assert_eq!(read, vec![RawToken { token: "True".into(), logprob: -0.2, top: vec![] }]);
        assert_eq!(read_openai(&json!({"logprobs": null})), None);
        assert_eq!(read_openai(&json!({"logprobs": {"content": "no"}})), None);
        let gemini = json!({"logprobsResult": {"chosenCandidates": [{"token": "True"}], "topCandidates": [{"candidates": [{"token": "True"}, {"token": "False", "logProbability": -4.5}]}]}});
        let read = read_gemini(&gemini).unwrap();
        assert_eq!(read[0].logprob, 0.0, "protobuf JSON leaves a zero out");
        assert_eq!(read[0].top, vec![("True".into(), 0.0), ("False".into(), -4.5)]);
    }

    mod fuzz {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, RngSeed};

        use super::*;
        use crate::vlm::confidence::answer_confidences;

        const KEY: &str = "sk-fuzz-logprobs/KEY+0123456789";

        fn config(cases: u32) -> Config {
            Config { cases, rng_seed: RngSeed::Fixed(0x10_9b05), failure_persistence: None, ..Config::default() }
        }

        const TEXTS: &[&str] = &["1. a: True\n2. b: False", "1. é: **TRUE**\r\n2) ü: no", "", "2. x: yes\n1. y: False"];
        const PIECES: &[&str] = &[
            "True",
            " True",
            "Tr",
            "ue",
            "False",
            " Fal",
            "se",
            " no",
            "yes",
            "\n",
            "1.",
            ":",
            " ",
            "",
            "é",
            "\u{1b}[2J",
            "\r",
            "\u{202e}",
            KEY,
            "sk-fuzz",
            "Maybe",
        ];

        const NAMES: &[&str] = &[
            "token",
            "logprob",
            "top_logprobs",
            "logProbability",
            "candidates",
            "chosenCandidates",
            "topCandidates",
            "content",
            "bytes",
            "x",
        ];

        /// Any JSON, biased towards the field names and values log-probabilities have.
        fn json_value() -> impl Strategy<Value = Value> {
            let leaf = prop_oneof![
                Just(Value::Null),
                any::<bool>().prop_map(Value::from),
                any::<f64>().prop_map(|f| json!(f)),
                (-30.0f64..1.0).prop_map(|f| json!(f)),
                any::<i64>().prop_map(Value::from),
                prop::sample::select(PIECES).prop_map(Value::from),
                ".{0,12}".prop_map(Value::from),
            ];
            leaf.prop_recursive(4, 64, 6, |inner| {
                prop_oneof![
                    prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
                    prop::collection::vec((prop::sample::select(NAMES), inner), 0..5)
                        .prop_map(|kv| { Value::Object(kv.into_iter().map(|(k, v)| (k.to_string(), v)).collect()) }),
                ]
            })
        }

        /// Whatever is placed is well formed, survives the cache unchanged, and gives
        /// confidences in [0.5, 1], one per answer.
        fn check(text: &str, raw: Option<Vec<RawToken>>) -> Result<(), TestCaseError> {
            let redactor = Redactor::new(KEY);
            let Some(placed) = raw.and_then(|raw| place(text, &raw, &redactor)) else { return Ok(()) };
            let mut pos = 0;
            for t in &placed {
                prop_assert!(pos <= t.start && t.start < t.end && t.end <= text.len(), "{t:?} in {} bytes", text.len());
                prop_assert!(text.is_char_boundary(t.start) && text.is_char_boundary(t.end));
                prop_assert!(t.logprob.is_finite() && t.logprob <= 0.0);
                prop_assert!(t.top.iter().all(|(a, lp)| a.len() <= MAX_ALT_BYTES && !a.contains(KEY) && *lp <= 0.0));
                pos = t.end;
            }
            let stored: Value = serde_json::from_str(&to_json(&placed).to_string()).unwrap();
            prop_assert_eq!(from_json(&stored, text), Some(placed.clone()));
            for c in answer_confidences(text, &placed, 3) {
                prop_assert!((0.5..=1.0).contains(&c), "{c}");
            }
            Ok(())
        }

        proptest! {
            #![proptest_config(config(3_000))]

            #[test]
            fn hostile_log_probability_fields_never_break_a_reply(v in json_value(), t in 0..TEXTS.len()) {
                let text = TEXTS[t].replace("\r\n", "\n");
                check(&text, read_openai(&json!({"logprobs": v.clone()})))?;
                check(&text, read_openai(&json!({"logprobs": {"content": v.clone()}})))?;
                check(&text, read_gemini(&json!({"logprobsResult": v.clone()})))?;
                check(&text, read_gemini(&json!({"logprobsResult": {"chosenCandidates": v.clone(), "topCandidates": v}})))?;
            }

            #[test]
            fn tokens_of_any_split_and_value_align_or_are_left_out(
                t in 0..TEXTS.len(),
                cuts in prop::collection::vec(0usize..40, 0..12),
                lps in prop::collection::vec(prop_oneof![Just(0.0), -20.0f64..0.0, Just(-9999.0)], 12),
                alts in prop::collection::vec((prop::sample::select(PIECES), -20.0f64..0.0), 0..4),
                noise in prop::sample::select(PIECES),
            ) {
                let text = TEXTS[t].replace("\r\n", "\n");
                let mut cuts: Vec<usize> = cuts.into_iter().filter(|c| *c < text.len() && text.is_char_boundary(*c)).collect();
                cuts.extend([0, text.len()]);
                cuts.sort_unstable();
                cuts.dedup();
                let mut raw: Vec<RawToken> = cuts
                    .windows(2)
                    .zip(lps.iter().cycle())
                    .map(|(w, lp)| RawToken {
                        token: text[w[0]..w[1]].to_string(),
                        logprob: *lp,
                        top: alts.iter().map(|(a, l)| (a.to_string(), *l)).collect(),
                    })
                    .collect();
                raw.insert(raw.len() / 2, RawToken { token: noise.to_string(), logprob: -1.0, top: vec![] });
                check(&text, Some(raw.clone()))?;
                // Certain tokens with nothing listed: certain answers.
                let certain: Vec<RawToken> = raw.into_iter().map(|r| RawToken { logprob: 0.0, top: vec![], ..r }).collect();
                if let Some(placed) = place(&text, &certain, &Redactor::new(KEY)) {
                    prop_assert_eq!(answer_confidences(&text, &placed, 3), vec![1.0; 3]);
                }
            }

            #[test]
            fn any_token_list_gives_confidences_in_range(
                t in 0..TEXTS.len(),
                tokens in prop::collection::vec(
                    (0usize..64, 0usize..64, prop_oneof![any::<f64>(), -5.0f64..0.0], prop::collection::vec((prop::sample::select(PIECES), any::<f64>()), 0..3)),
                    0..10,
                ),
            ) {
                let text = TEXTS[t];
                let tokens: Vec<TokenLogprob> = tokens
                    .into_iter()
                    .map(|(start, end, logprob, top)| TokenLogprob { start, end, logprob, top: top.into_iter().map(|(a, l)| (a.to_string(), l)).collect() })
                    .collect();
                let c = answer_confidences(text, &tokens, 3);
                prop_assert_eq!(c.len(), 3);
                prop_assert!(c.iter().all(|c| (0.5..=1.0).contains(c)), "{c:?}");
            }
        }
    }
}
