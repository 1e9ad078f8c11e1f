//! Reading a model's numbered answers (`3. block3 is on block4: True`) tolerantly: lines are
//! matched by their index, not their position, and every assertion gets its own verdict —
//! a missing, unclear or contradictory answer is an error for that assertion only.

use std::ops::Range;

use vispred_core::text::for_message;

/// How much of an unclear line its error quotes.
const QUOTED_CHARS: usize = 160;

/// Why one assertion has no usable answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AnswerError {
    /// No line carries this assertion's number.
    Missing,
    /// Its line says neither true nor false (quoted escaped, and cut to 160 characters).
    Unclear(String),
    /// It was answered twice, once true and once false.
    Conflicting,
}

impl std::fmt::Display for AnswerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AnswerError::Missing => write!(f, "the reply has no answer for it"),
            AnswerError::Unclear(line) => write!(f, "its answer says neither True nor False: `{line}`"),
            AnswerError::Conflicting => write!(f, "the reply answers it both True and False"),
        }
    }
}

/// The verdicts for assertions `1..=n`.
pub fn parse_numbered_answers(reply: &str, n: usize) -> Vec<Result<bool, AnswerError>> {
    verdicts_at(reply, n).into_iter().map(|v| v.map(|(b, _)| b)).collect()
}

/// A verdict and where its word is, or why there is none.
pub(crate) type Located = Result<(bool, Range<usize>), AnswerError>;

/// [`parse_numbered_answers`] with, for each clear verdict, the byte range in `reply` of the
/// word that gave it (`True`, `no`, …): where the model chose between true and false, which
/// is what its token log-probabilities are read at. Where an index is answered more than
/// once, the range is that of the line whose verdict stands.
pub(crate) fn verdicts_at(reply: &str, n: usize) -> Vec<Located> {
    let mut verdicts: Vec<Option<Located>> = vec![None; n];
    let mut at = 0;
    for raw in reply.split_inclusive('\n') {
        let line_start = at;
        at += raw.len();
        let Some((index, rest)) = split_index(raw) else { continue };
        if index == 0 || index > n {
            continue; // an extra line; the assertions we asked about are judged on their own
        }
        let rest_start = line_start + (raw.len() - rest.len());
        let verdict = verdict_of(rest)
            .map(|(b, word)| (b, word.start + rest_start..word.end + rest_start))
            .ok_or_else(|| AnswerError::Unclear(for_message(raw.trim(), QUOTED_CHARS)));
        let slot = &mut verdicts[index - 1];
        *slot = Some(match (slot.take(), verdict) {
            (None, v) => v,
            (Some(Ok(a)), Ok(b)) if a.0 == b.0 => Ok(a),
            (Some(Ok(_)), Ok(_)) => Err(AnswerError::Conflicting),
            (Some(Err(AnswerError::Conflicting)), _) => Err(AnswerError::Conflicting),
            // A clear answer wins over an unclear repetition, and vice versa.
            (Some(Ok(a)), Err(_)) => Ok(a),
            (Some(Err(_)), Ok(b)) => Ok(b),
            (Some(Err(e)), Err(_)) => Err(e),
        });
    }
    verdicts.into_iter().map(|v| v.unwrap_or(Err(AnswerError::Missing))).collect()
}

/// `  **3.** text` -> (3, "text"); lines that do not start with a number are prose. The text
/// returned is a suffix of `line`.
fn split_index(line: &str) -> Option<(usize, &str)> {
    let s = line.trim_start().trim_start_matches(['-', '*', '#', '>', ' ', '`', '(', '[']);
    let digits = s.bytes().take_while(u8::is_ascii_digit).count();
    if digits == 0 || digits > 6 {
        return None;
    }
    let index: usize = s[..digits].parse().ok()?;
    let rest = s[digits..].trim_start_matches(['*', ']', ')']);
    let rest = rest.strip_prefix(['.', ':', ')']).unwrap_or(rest);
    Some((index, rest))
}

/// True/False from the text after the last colon (assertions may contain colons themselves),
/// or from the whole line when it has none, with the byte range in `rest` of the first word
/// that says it. "not true" and "true or false" are unclear.
fn verdict_of(rest: &str) -> Option<(bool, Range<usize>)> {
    // ASCII lower-casing keeps every byte where it was, so ranges in `lower` are ranges in `rest`.
    let lower = rest.to_ascii_lowercase();
    let tail_start = lower.rfind(':').map_or(0, |c| c + 1);
    let mut words = Vec::new();
    let mut start = None;
    for (i, c) in lower[tail_start..].char_indices().chain(std::iter::once((lower.len() - tail_start, ' '))) {
        match (c.is_ascii_alphabetic(), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                words.push((&lower[tail_start + s..tail_start + i], tail_start + s..tail_start + i));
                start = None;
            }
            _ => {}
        }
    }
    let first = |wanted: [&str; 2]| words.iter().find(|(w, _)| wanted.contains(w)).map(|(_, r)| r.clone());
    let yes = first(["true", "yes"]);
    let no = first(["false", "no"]);
    let negated = words.iter().any(|(w, _)| *w == "not");
    match (yes, no, negated) {
        (Some(r), None, false) => Some((true, r)),
        (None, Some(r), _) => Some((false, r)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_numbered_lines_by_index() {
        let r = "1. block3 is on block4: True\n3. robot1 is holding block3: False\n2. the gripper is open: true";
        assert_eq!(parse_numbered_answers(r, 3), vec![Ok(true), Ok(true), Ok(false)]);
    }

    #[test]
    fn tolerates_formatting_and_colons_in_assertions() {
        let r = "```\n**1.** ratio: 3 blocks: **False**\n- 2) cup0 is filled: TRUE.\n```";
        assert_eq!(parse_numbered_answers(r, 2), vec![Ok(false), Ok(true)]);
    }

    #[test]
    fn missing_extra_unclear_and_conflicting_answers_are_per_assertion() {
        let r = "Sure! Here are my answers.\n1. a: True\n2. b: maybe\n4. d: True\n5. e: False\n4. d: False";
        let v = parse_numbered_answers(r, 4);
        assert_eq!(v[0], Ok(true));
        assert_eq!(v[1], Err(AnswerError::Unclear("2. b: maybe".into())));
        assert_eq!(v[2], Err(AnswerError::Missing));
        assert_eq!(v[3], Err(AnswerError::Conflicting));
    }

    #[test]
    fn prose_instead_of_answers_is_missing_everywhere() {
        let r = "The image shows a table with some blocks; I cannot tell which is which.";
        assert!(parse_numbered_answers(r, 3).iter().all(|v| *v == Err(AnswerError::Missing)));
    }

    #[test]
    fn negated_or_mixed_verdicts_are_unclear() {
        let v = parse_numbered_answers("1. a: not true\n2. b: true or false", 2);
        assert!(matches!(v[0], Err(AnswerError::Unclear(_))) && matches!(v[1], Err(AnswerError::Unclear(_))));
    }

    #[test]
    fn verdict_words_are_located_in_the_reply() {
        let r = "Sure.\n**1.** ratio: 3 blocks: **False**\n2) b: maybe\n2) b: Yes, true\n3. c: TRUE\n3. c: true";
        let v = verdicts_at(r, 3);
        let word = |i: usize| v[i].as_ref().map(|(b, range)| (*b, &r[range.clone()])).unwrap();
        assert_eq!(word(0), (false, "False"));
        assert_eq!(word(1), (true, "Yes"), "the clear repetition stands, at its first verdict word");
        assert_eq!(word(2), (true, "TRUE"), "an agreeing repetition keeps the first line");
        let bare = verdicts_at("1. True\n2 no", 2);
        assert_eq!(bare[0].as_ref().unwrap().1, 3..7);
        assert_eq!(bare[1].as_ref().unwrap().1, 10..12);
    }

    #[test]
    fn a_bare_verdict_after_the_index_counts() {
        assert_eq!(parse_numbered_answers("1. True\n2 False", 2), vec![Ok(true), Ok(false)]);
    }
}
