//! What the client does to everything a server sends before anyone else sees it: the body is
//! capped, the reply text is cleaned of control characters and of the API key, and the token
//! counts are checked against what was exchanged. A server is not trusted to be honest: a
//! hostile or broken one may echo the key, send terminal escapes, send gigabytes, or report
//! zero tokens to slip past a run's token budget.

use std::borrow::Cow;

use base64::Engine;
use vispred_core::text::{escape_control_keep_lines, for_message};

use super::logprobs::{self, TokenLogprob};
use super::wire::{self, ParseError};
use super::{Part, Provider, Request, Usage};

/// The most a reply may hold, in bytes: the HTTP body as read (after decompression), and the
/// reply text after cleaning. A reply over it is an error and is never cached. Replies to the
/// prompts vispred sends are a few KiB (`max_tokens` is at most some thousands); 4 MiB leaves
/// room for any honest reply and keeps a hostile one from filling memory or the cache.
pub const MAX_REPLY_BYTES: u64 = 4 << 20;

/// How many characters of server text an error message carries.
pub(crate) const DETAIL_CHARS: usize = 300;

/// Keys shorter than this are not removed from reply text: they are the dummy keys of local
/// servers (`EMPTY`, `none`), not secrets, and removing them would change ordinary words.
const MIN_REPLY_KEY: usize = 8;
/// Error messages are redacted down to this length (mangling a message costs nothing).
const MIN_MESSAGE_KEY: usize = 4;

const REDACTED: &str = "<redacted>";

/// Removes the API key, in the forms a server may echo it, from text.
///
/// The forms: the key itself (so also inside an echoed `Bearer …` or `x-api-key` header),
/// percent-encoded (upper- and lower-case hex), JSON-escaped (also with `\/`), and base64 of
/// the key (standard and URL-safe alphabets, without padding). All but base64 are matched
/// ignoring ASCII case, since a server may upper-case what it echoes.
pub(crate) struct Redactor {
    /// Lower-cased patterns matched ignoring ASCII case, longest first.
    folded: Vec<String>,
    /// Patterns matched exactly.
    exact: Vec<String>,
    key_len: usize,
}

impl Redactor {
    pub fn new(key: &str) -> Self {
        let key = key.trim();
        if key.is_empty() {
            return Redactor { folded: Vec::new(), exact: Vec::new(), key_len: 0 };
        }
        let json = serde_json::to_string(key).unwrap_or_default();
        let json = json.trim_matches('"').to_string();
        let mut folded = vec![
            key.to_string(),
            percent_encode(key, true),
            percent_encode(key, false),
            json.replace('/', "\\/"),
            json,
        ];
        folded.iter_mut().for_each(|p| p.make_ascii_lowercase());
        folded.sort_by(|a, b| b.len().cmp(&a.len()).then(a.cmp(b)));
        folded.dedup();
        let b64 = |e: &base64::engine::GeneralPurpose| e.encode(key.as_bytes()).trim_end_matches('=').to_string();
        let mut exact =
            vec![b64(&base64::engine::general_purpose::STANDARD), b64(&base64::engine::general_purpose::URL_SAFE)];
        exact.dedup();
        Redactor { folded, exact, key_len: key.chars().count() }
    }

    /// `text` without the key, for reply text (keys shorter than 8 characters are left).
    pub fn reply<'t>(&self, text: &'t str) -> Cow<'t, str> {
        if self.key_len < MIN_REPLY_KEY { Cow::Borrowed(text) } else { self.apply(text) }
    }

    /// `text` without the key, for error messages.
    pub fn message<'t>(&self, text: &'t str) -> Cow<'t, str> {
        if self.key_len < MIN_MESSAGE_KEY { Cow::Borrowed(text) } else { self.apply(text) }
    }

    fn apply<'t>(&self, text: &'t str) -> Cow<'t, str> {
        let mut out = Cow::Borrowed(text);
        for p in &self.folded {
            if let Some(replaced) = replace_ignoring_ascii_case(&out, p) {
                out = Cow::Owned(replaced);
            }
        }
        for p in &self.exact {
            if out.contains(p.as_str()) {
                out = Cow::Owned(out.replace(p.as_str(), REDACTED));
            }
        }
        out
    }
}

/// Every byte outside RFC 3986's unreserved set as `%XX`.
fn percent_encode(s: &str, upper: bool) -> String {
    let mut out = String::with_capacity(s.len() * 3);
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else if upper {
            out.push_str(&format!("%{b:02X}"));
        } else {
            out.push_str(&format!("%{b:02x}"));
        }
    }
    out
}

/// `text` with each match of `lower` (already lower-cased), ignoring ASCII case, replaced;
/// `None` when there is none. ASCII lower-casing keeps every byte in place, and a match of
/// valid UTF-8 in valid UTF-8 starts and ends on character boundaries, so the offsets found
/// in the folded copy cut the original.
fn replace_ignoring_ascii_case(text: &str, lower: &str) -> Option<String> {
    if lower.is_empty() || text.len() < lower.len() {
        return None;
    }
    let folded = text.to_ascii_lowercase();
    let mut out = String::new();
    let mut last = 0;
    for (at, _) in folded.match_indices(lower) {
        out.push_str(&text[last..at]);
        out.push_str(REDACTED);
        last = at + lower.len();
    }
    if last == 0 {
        return None;
    }
    out.push_str(&text[last..]);
    Some(out)
}

/// Reply text as it may be kept and shown: line ends as `\n`, every other control character
/// (escape sequences, bidirectional overrides, NUL) written as an escape; tabs stay.
pub(crate) fn clean_text(text: &str) -> Cow<'_, str> {
    if text.contains('\r') {
        let unified = text.replace("\r\n", "\n").replace('\r', "\n");
        return Cow::Owned(escape_control_keep_lines(&unified).into_owned());
    }
    escape_control_keep_lines(text)
}

/// Why a successful (2xx) body was not accepted. Details are escaped, cut and redacted.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Rejected {
    Malformed(String),
    Empty(String),
    /// The reply text, cleaned, exceeds [`MAX_REPLY_BYTES`].
    TooLarge,
}

/// A 2xx body made into what callers see: its text cleaned ([`clean_text`]), without the key,
/// bounded by [`MAX_REPLY_BYTES`], with [`accounted_usage`] as its token counts. (The client
/// uses [`accept_scored`]; the fuzz tests check the text this way.)
#[cfg(test)]
pub(crate) fn accept(
    provider: Provider,
    redactor: &Redactor,
    request: &Request,
    body: &str,
) -> Result<(String, Usage), Rejected> {
    accept_scored(provider, redactor, request, body).map(|(text, usage, _)| (text, usage))
}

/// [`accept`], with the reply's token log-probabilities placed on the text it returns
/// ([`logprobs::place`]), where it has any.
pub(crate) fn accept_scored(
    provider: Provider,
    redactor: &Redactor,
    request: &Request,
    body: &str,
) -> Result<(String, Usage, Option<Vec<TokenLogprob>>), Rejected> {
    let parsed = wire::parse(provider, body).map_err(|e| match e {
        ParseError::Malformed(d) => Rejected::Malformed(detail(redactor, &d)),
        ParseError::Empty(d) => Rejected::Empty(detail(redactor, &d)),
    })?;
    let text = finish(redactor, &parsed.text).ok_or(Rejected::TooLarge)?;
    let usage = accounted_usage(request, &text, parsed.usage);
    let tokens = parsed.logprobs.and_then(|raw| logprobs::place(&text, &raw, redactor));
    Ok((text, usage, tokens))
}

/// Reply text (fresh or from the cache) cleaned, redacted and checked against the cap; `None`
/// when it is too large. Applying it twice changes nothing, so cached replies (already
/// finished when stored) come back as they were, and older entries are finished on reading.
pub(crate) fn finish(redactor: &Redactor, text: &str) -> Option<String> {
    let cleaned = clean_text(text);
    let text = redactor.reply(&cleaned).into_owned();
    (text.len() as u64 <= MAX_REPLY_BYTES).then_some(text)
}

/// `request` with the key removed from its texts, for the cache's description of it (a prompt
/// may quote an earlier reply or a file that holds the key).
pub(crate) fn redact_request(redactor: &Redactor, request: &Request) -> Request {
    let mut out = request.clone();
    for part in out.messages.iter_mut().flat_map(|m| m.parts.iter_mut()) {
        if let Part::Text(t) = part
            && let Cow::Owned(r) = redactor.reply(t)
        {
            *t = r;
        }
    }
    out
}

/// An error message's detail made from server text: redacted, escaped, cut.
pub(crate) fn detail(redactor: &Redactor, text: &str) -> String {
    for_message(&redactor.message(text), DETAIL_CHARS)
}

/// Tokens of input per image at most (the largest any provider bills is some thousands).
const IMAGE_TOKENS_MAX: u64 = 16_384;
/// Tokens of input beyond the text at most: chat templates and role markers.
const TEMPLATE_TOKENS_MAX: u64 = 4_096;

/// The token counts a reply is accounted with, in [`super::Accounting`] and in run budgets
/// (`vlm.max_tokens` counts `Reply::usage`): the server's `usage`, checked against the bytes
/// exchanged, since a server may report nothing, zero, or any number at all.
///
/// For each direction the estimate is a quarter of the text's UTF-8 bytes, rounded up (the
/// usual four bytes per token; images are not estimated, as their cost depends on the
/// provider and the resolution):
///
/// * a reported count below a quarter of the estimate (16 bytes or more per token; missing
///   and zero counts included) is replaced by the estimate: no tokenizer averages that many
///   bytes per token on real text, so an honest count is never replaced;
/// * input is capped at one token per text byte plus 4,096 (templates) plus 16,384 per image;
/// * output is capped at the request's `max_tokens`, or the estimate when that is larger (a
///   reply longer than it was allowed to be counts as long as it is).
///
/// Applying the rule to counts it gave returns them unchanged, so cached replies (stored with
/// accounted counts) count the same when read back.
pub fn accounted_usage(request: &Request, reply_text: &str, reported: Usage) -> Usage {
    let mut text_in = 0u64;
    let mut images = 0u64;
    for part in request.messages.iter().flat_map(|m| &m.parts) {
        match part {
            Part::Text(t) => text_in += t.len() as u64,
            Part::Png(_) => images += 1,
        }
    }
    let estimate_in = text_in.div_ceil(4);
    let estimate_out = (reply_text.len() as u64).div_ceil(4);
    let max_in = text_in.saturating_add(TEMPLATE_TOKENS_MAX).saturating_add(images.saturating_mul(IMAGE_TOKENS_MAX));
    let max_out = u64::from(request.max_tokens).max(estimate_out);
    let checked = |reported: u64, estimate: u64, max: u64| {
        let plausible = if reported.saturating_mul(4) < estimate { estimate } else { reported };
        plausible.min(max)
    };
    Usage {
        input_tokens: checked(reported.input_tokens, estimate_in, max_in),
        output_tokens: checked(reported.output_tokens, estimate_out, max_out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::Message;

    const KEY: &str = "sk-Test/key+with=odd chars-0123";

    #[test]
    fn every_echoed_form_of_the_key_is_redacted() {
        let r = Redactor::new(KEY);
        let b64 = base64::engine::general_purpose::STANDARD.encode(KEY);
        let url_b64 = base64::engine::general_purpose::URL_SAFE.encode(KEY);
        let echoes = [
            format!("Authorization: Bearer {KEY}"),
            format!("key={}", percent_encode(KEY, true)),
            format!("key={}", percent_encode(KEY, false)),
            format!("\"{}\"", serde_json::to_string(KEY).unwrap().trim_matches('"').replace('/', "\\/")),
            KEY.to_ascii_uppercase(),
            format!("basic {b64} / {url_b64}"),
        ];
        for echo in echoes {
            let out = r.reply(&echo);
            assert!(out.contains(REDACTED), "{echo} -> {out}");
            for form in ["sk-test", "sk-Test", "SK-TEST", &b64[..20], &url_b64[..20]] {
                assert!(!out.contains(form), "{echo} -> {out}");
            }
        }
        assert_eq!(r.reply("no key here: é"), "no key here: é");
        // Placeholder keys stay in replies, not in messages.
        let short = Redactor::new("EMPTY");
        assert_eq!(short.reply("the cup is empty"), "the cup is empty");
        assert_eq!(short.message("bad key EMPTY"), "bad key <redacted>");
    }

    #[test]
    fn control_characters_are_escaped_and_line_ends_unified() {
        assert_eq!(clean_text("a\r\nb\rc\n\td\u{1b}[31m\u{7}\u{202e}"), "a\nb\nc\n\td\\u{1b}[31m\\u{7}\\u{202e}");
        assert!(matches!(clean_text("plain\n\ttext"), Cow::Borrowed(_)));
        let r = Redactor::new(KEY);
        let once = finish(&r, &format!("x\u{1b}]0;{KEY}\u{7}\r\n")).unwrap();
        assert_eq!(finish(&r, &once).unwrap(), once, "finishing is idempotent");
    }

    fn request(text: &str, images: usize, max_tokens: u32) -> Request {
        let mut parts = vec![Part::Text(text.into())];
        parts.extend((0..images).map(|_| Part::Png(std::sync::Arc::new(vec![0u8; 10]))));
        Request { messages: vec![Message::user(parts)], temperature: 0.0, max_tokens, seed: None }
    }

    #[test]
    fn token_counts_are_estimated_when_implausibly_small_and_clamped_when_absurd() {
        let req = request(&"x".repeat(4000), 1, 256);
        let reply = "y".repeat(400);
        let u = |i, o| Usage { input_tokens: i, output_tokens: o };
        // Honest counts stand, including a tokenizer a little better than 4 bytes per token.
        assert_eq!(accounted_usage(&req, &reply, u(900, 80)), u(900, 80));
        assert_eq!(accounted_usage(&req, &reply, u(300, 30)), u(300, 30));
        // Missing, zero or implausibly small: the estimate.
        assert_eq!(accounted_usage(&req, &reply, u(0, 0)), u(1000, 100));
        assert_eq!(accounted_usage(&req, &reply, u(200, 20)), u(1000, 100));
        // Absurd: capped.
        assert_eq!(accounted_usage(&req, &reply, u(u64::MAX, u64::MAX)), u(4000 + 4096 + 16_384, 256));
        // A reply longer than max_tokens allows counts as long as it is.
        let long = "z".repeat(8000);
        assert_eq!(accounted_usage(&req, &long, u(5, u64::MAX)).output_tokens, 2000);
        for r in [u(0, 0), u(200, 20), u(900, 80), u(u64::MAX, u64::MAX)] {
            let once = accounted_usage(&req, &reply, r);
            assert_eq!(accounted_usage(&req, &reply, once), once, "idempotent for {r:?}");
        }
    }
}
