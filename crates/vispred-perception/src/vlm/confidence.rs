//! How sure a model was of each numbered answer, read from the log-probabilities of the
//! tokens that wrote the answer's true/false word.

use super::answers::verdicts_at;
use super::logprobs::TokenLogprob;

/// The confidence of each of the answers `1..=n` in `text` (as [`super::answers`] reads
/// them), in [0.5, 1]: the probability the model gave the answer it gave.
///
/// For an answer, the verdict word (`True`, `false`, `Yes`, …) is located in the text and the
/// tokens overlapping it are found by their byte ranges, so a word split over tokens (`Tr`,
/// `ue`), a token that also carries the space or punctuation before the word (` True`,
/// `: False`) and any letter case are handled alike. The first such token is where the model
/// chose between true and false. Each token at that position (the chosen one and the listed
/// alternatives) is classed by its first run of ASCII letters, lower-cased, after leading
/// spaces, digits and punctuation: a prefix of `true` or `yes` is true, of `false` or `no` is
/// false, anything else neither. When the alternatives hold the opposite answer, the
/// confidence is p(given) / (p(true) + p(false)), each the sum of its tokens' probabilities;
/// otherwise it is the product of the probabilities of the tokens that spell the word (for a
/// word in one token, that token's). Below 0.5 (the model sampled its less likely answer) is
/// 0.5.
///
/// An answer is certain (1) when it is no clear answer, when no token covers its word, when
/// the first token covering it starts inside the word, or when that token's letters are not
/// its verdict: log-probabilities that cannot be aligned never make an answer less sure.
pub fn answer_confidences(text: &str, tokens: &[TokenLogprob], n: usize) -> Vec<f64> {
    verdicts_at(text, n)
        .into_iter()
        .map(|v| match v {
            Ok((verdict, word)) => confidence(text, tokens, verdict, word).unwrap_or(1.0),
            Err(_) => 1.0,
        })
        .collect()
}

fn confidence(text: &str, tokens: &[TokenLogprob], verdict: bool, word: std::ops::Range<usize>) -> Option<f64> {
    let mut covering = tokens.iter().filter(|t| t.start < word.end && t.end > word.start).peekable();
    let first = *covering.peek()?;
    if first.start > word.start {
        return None;
    }
    let inside = text.get(word.start..first.end.min(word.end))?;
    if verdict_class(inside) != Some(verdict) {
        return None;
    }
    let p_word: f64 = covering.map(|t| t.logprob.exp()).product();
    let chosen = text.get(first.start..first.end)?;
    let (mut given, mut opposite) = (first.logprob.exp(), 0.0);
    let mut seen: Vec<&str> = vec![chosen];
    for (alt, lp) in &first.top {
        if seen.contains(&alt.as_str()) {
            continue;
        }
        seen.push(alt);
        match verdict_class(alt) {
            Some(c) if c == verdict => given += lp.exp(),
            Some(_) => opposite += lp.exp(),
            None => {}
        }
    }
    let p = if opposite > 0.0 { given / (given + opposite) } else { p_word };
    Some(if p.is_finite() { p.clamp(0.5, 1.0) } else { 1.0 })
}

/// What a token says, by its first run of letters: true, false, or neither.
pub(crate) fn verdict_class(token: &str) -> Option<bool> {
    let letters = token.trim_start_matches(|c: char| !c.is_ascii_alphabetic());
    let end = letters.find(|c: char| !c.is_ascii_alphabetic()).unwrap_or(letters.len());
    let run = letters[..end].to_ascii_lowercase();
    if run.is_empty() {
        return None;
    }
    let says = |words: [&str; 2]| words.iter().any(|w| w.starts_with(run.as_str()));
    match (says(["true", "yes"]), says(["false", "no"])) {
        (true, false) => Some(true),
        (false, true) => Some(false),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tokens spelling `text` in the pieces given, each with its log-probability and
    /// alternatives.
    /// A token's text, log-probability and alternatives.
    type Piece<'a> = (&'a str, f64, &'a [(&'a str, f64)]);

    fn tokens(pieces: &[Piece<'_>]) -> (String, Vec<TokenLogprob>) {
        let mut text = String::new();
        let mut out = Vec::new();
        for (piece, lp, top) in pieces {
            let start = text.len();
            text.push_str(piece);
            let top = top.iter().map(|(a, l)| (a.to_string(), *l)).collect();
            out.push(TokenLogprob { start, end: text.len(), logprob: *lp, top });
        }
        (text, out)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn the_opposite_alternative_normalises_the_given_answer() {
        let (p, q) = (0.7f64, 0.2f64);
        let (text, t) = tokens(&[
            ("1. a:", 0.0, &[]),
            (" True", p.ln(), &[(" True", p.ln()), (" False", q.ln()), (" Maybe", -3.0)]),
            ("\n2. b: ", 0.0, &[]),
            ("False", q.ln(), &[("True", p.ln()), ("False", q.ln())]),
        ]);
        let c = answer_confidences(&text, &t, 2);
        assert!(close(c[0], p / (p + q)), "{c:?}");
        assert_eq!(c[1], 0.5, "a sampled less likely answer is clamped");
    }

    #[test]
    fn split_words_case_and_spaces_are_aligned() {
        let (text, t) = tokens(&[
            ("1", 0.0, &[]),
            (". x: ", 0.0, &[]),
            ("TR", 0.9f64.ln(), &[("TR", 0.9f64.ln()), ("FAL", 0.05f64.ln())]),
            ("UE", 0.99f64.ln(), &[]),
            ("\n2. y:", 0.0, &[]),
            (" n", 0.8f64.ln(), &[]),
            ("o", 0.9f64.ln(), &[]),
        ]);
        let c = answer_confidences(&text, &t, 2);
        assert!(close(c[0], 0.9 / 0.95), "{c:?}");
        // No opposite listed: the word's tokens' joint probability.
        assert!(close(c[1], 0.8 * 0.9), "{c:?}");
    }

    #[test]
    fn unaligned_or_missing_log_probabilities_leave_answers_certain() {
        let text = "1. a: True\n2. b: False\n3. c: maybe";
        assert_eq!(answer_confidences(text, &[], 3), vec![1.0; 3]);
        // A token starting inside the word, one whose letters are not the verdict, and
        // ranges outside the text.
        let odd = vec![
            TokenLogprob { start: 7, end: 10, logprob: -2.0, top: vec![] },
            TokenLogprob { start: 17, end: 22, logprob: -2.0, top: vec![("True".into(), -0.1)] },
            TokenLogprob { start: 500, end: 900, logprob: -2.0, top: vec![] },
        ];
        assert_eq!(answer_confidences(text, &odd, 3), vec![1.0, 0.5, 1.0]);
        let wrong_class = vec![TokenLogprob { start: 5, end: 10, logprob: -2.0, top: vec![] }];
        assert_eq!(answer_confidences("1. a:XTrue", &wrong_class, 1), vec![1.0]);
    }

    #[test]
    fn tokens_are_classed_by_their_first_letters() {
        for (t, c) in [
            (" True", Some(true)),
            ("tr", Some(true)),
            ("**Yes", Some(true)),
            (": F", Some(false)),
            ("n", Some(false)),
            ("NO.", Some(false)),
            ("\n", None),
            ("Maybe", None),
            ("", None),
        ] {
            assert_eq!(verdict_class(t), c, "{t:?}");
        }
    }
}
