//! Text from outside (a server's error, a model's reply, a proposed name) made safe to print
//! and to keep: control characters escaped so no terminal escape sequence or bidirectional
//! override reaches a terminal or a log, and long text cut to a length a line can hold.

use std::borrow::Cow;
use std::fmt::Write;

/// Whether `c` must not reach a terminal raw: C0 and C1 controls, DEL, and the Unicode
/// bidirectional overrides and isolates (which reorder what a reader sees).
fn is_unsafe(c: char) -> bool {
    c.is_control() || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

/// `text` with every control character written as an escape (`\n`, `\t`, `\u{1b}`), so it is
/// one printable line. Borrows when nothing needs escaping.
pub fn escape_control(text: &str) -> Cow<'_, str> {
    if !text.chars().any(is_unsafe) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if is_unsafe(c) => {
                let _ = write!(out, "\\u{{{:x}}}", c as u32);
            }
            c => out.push(c),
        }
    }
    Cow::Owned(out)
}

/// Like [`escape_control`] but keeps line breaks and tabs: for multi-line text shown as such
/// (a transcript, a reply printed by `vlm check`).
pub fn escape_control_keep_lines(text: &str) -> Cow<'_, str> {
    if !text.chars().any(|c| is_unsafe(c) && c != '\n' && c != '\t') {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '\n' | '\t' => out.push(c),
            c if is_unsafe(c) => {
                let _ = write!(out, "\\u{{{:x}}}", c as u32);
            }
            c => out.push(c),
        }
    }
    Cow::Owned(out)
}

/// `text` cut to at most `max` characters, ending in `… (N more characters)` when cut.
pub fn truncate_chars(text: &str, max: usize) -> Cow<'_, str> {
    match text.char_indices().nth(max) {
        None => Cow::Borrowed(text),
        Some((at, _)) => {
            let rest = text[at..].chars().count();
            Cow::Owned(format!("{}… ({rest} more characters)", &text[..at]))
        }
    }
}

/// Outside text as it goes into a one-line message: escaped, then cut to `max` characters.
pub fn for_message(text: &str, max: usize) -> String {
    truncate_chars(&escape_control(text), max).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_sequences_and_bidi_overrides_never_pass_raw() {
        let hostile = "slow down \u{1b}[31mred\u{1b}]0;TITLE\u{7} \u{9b}x \u{202e}evil\r\n";
        let s = escape_control(hostile);
        assert!(!s.chars().any(is_unsafe), "{s}");
        assert!(s.contains("\\u{1b}[31m") && s.contains("\\u{7}") && s.contains("\\u{202e}") && s.contains("\\r\\n"));
        assert!(matches!(escape_control("plain text"), Cow::Borrowed(_)));
        let kept = escape_control_keep_lines("a\n\tb\u{1b}c");
        assert_eq!(kept, "a\n\tb\\u{1b}c");
    }

    #[test]
    fn long_text_is_cut_on_a_character_boundary() {
        assert_eq!(truncate_chars("ééééé", 3), "ééé… (2 more characters)");
        assert_eq!(truncate_chars("abc", 3), "abc");
        assert_eq!(for_message(&"x\u{1b}".repeat(1000), 10), "x\\u{1b}x\\u… (6990 more characters)");
    }
}
