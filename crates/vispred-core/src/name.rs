//! The one identifier rule for names vispred makes or is given to keep: predicates, types,
//! HLAs and objects that a proposer invents or a model folder declares.
//!
//! A name must survive every place it goes: a PDDL domain (`(and ?b0)` is not a predicate),
//! a program file name (`NAME.star`), a Starlark program, an error line. So: an ASCII letter,
//! then ASCII letters, digits, `_` or `-`; at most [`MAX_NAME_LEN`] characters; not a reserved
//! PDDL or Starlark word (compared case-insensitively, as PDDL names are). The PDDL reader
//! keeps PDDL's own, wider grammar for the domains a user gives; this rule is for names that
//! enter a learned model.

/// The longest name a model may hold.
pub const MAX_NAME_LEN: usize = 64;

/// Words of PDDL (and vispred's `count` extension) that a name may not be.
pub const PDDL_RESERVED: &[&str] = &[
    "define",
    "domain",
    "problem",
    "and",
    "or",
    "not",
    "imply",
    "exists",
    "forall",
    "when",
    "either",
    "object",
    "count",
    "increase",
    "decrease",
    "assign",
    "number",
    "total-cost",
    "minimize",
    "maximize",
];

/// Starlark's keywords and constants (also reserved by Python, whose style VLM code follows).
pub const STARLARK_RESERVED: &[&str] = &[
    "and", "as", "assert", "async", "await", "break", "class", "continue", "def", "del", "elif", "else", "except",
    "finally", "for", "from", "global", "if", "import", "in", "is", "lambda", "load", "nonlocal", "not", "or", "pass",
    "raise", "return", "try", "while", "with", "yield", "true", "false", "none",
];

/// Why a name breaks the rule.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    #[error("a name may not be empty")]
    Empty,
    #[error("`{shown}` is {len} characters long; a name has at most {MAX_NAME_LEN}")]
    TooLong { shown: String, len: usize },
    #[error("`{shown}` must start with an ASCII letter")]
    BadStart { shown: String },
    #[error("`{shown}` has {what} at character {at}; a name has only ASCII letters, digits, `_` and `-`")]
    BadChar { shown: String, what: String, at: usize },
    #[error("`{shown}` is a reserved {lang} word")]
    Reserved { shown: String, lang: &'static str },
}

/// `name` as it may be shown in a message: at most 40 characters, control characters escaped.
fn shown(name: &str) -> String {
    let cut: String = name.chars().take(40).collect();
    let more = if name.chars().count() > 40 { "…" } else { "" };
    format!("{}{more}", crate::text::escape_control(&cut))
}

/// Checks `name` against the identifier rule.
pub fn check_name(name: &str) -> Result<(), NameError> {
    let Some(first) = name.chars().next() else { return Err(NameError::Empty) };
    let len = name.chars().count();
    if len > MAX_NAME_LEN {
        return Err(NameError::TooLong { shown: shown(name), len });
    }
    if !first.is_ascii_alphabetic() {
        return Err(NameError::BadStart { shown: shown(name) });
    }
    if let Some((at, c)) =
        name.chars().enumerate().find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        let what = if c.is_whitespace() || c.is_control() {
            format!("{:?}", c)
        } else {
            format!("`{}`", crate::text::escape_control(&c.to_string()))
        };
        return Err(NameError::BadChar { shown: shown(name), what, at: at + 1 });
    }
    let key = name.to_ascii_lowercase();
    if PDDL_RESERVED.contains(&key.as_str()) {
        return Err(NameError::Reserved { shown: shown(name), lang: "PDDL" });
    }
    if STARLARK_RESERVED.contains(&key.as_str()) {
        return Err(NameError::Reserved { shown: shown(name), lang: "Starlark" });
    }
    Ok(())
}

/// A name that keeps the rule, made from `name` by a generator that composes names (the
/// grammar proposer's `not_via_A_B`): returned as is when it keeps the rule; otherwise bad
/// characters become `_`, a bad start gets a `p_` prefix, and a name too long is cut and
/// ends in a hash of the whole, so distinct long names stay distinct and the same input
/// always gives the same name.
pub fn fit_name(name: &str) -> String {
    if check_name(name).is_ok() {
        return name.to_string();
    }
    let mut s: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect();
    if !s.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
        s.insert_str(0, "p_");
    }
    let key = s.to_ascii_lowercase();
    if PDDL_RESERVED.contains(&key.as_str()) || STARLARK_RESERVED.contains(&key.as_str()) {
        s.push_str("_p");
    }
    if s.len() > MAX_NAME_LEN {
        let hash = blake3::hash(name.as_bytes()).to_hex();
        s.truncate(MAX_NAME_LEN - 9);
        s.push('_');
        s.push_str(&hash[..8]);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_names_pass() {
        for ok in ["On", "Holding", "not_Inside_block_target", "total-costs", "a", "Clear-1", &"x".repeat(64)] {
            assert_eq!(check_name(ok), Ok(()), "{ok}");
        }
    }

    #[test]
    fn keywords_of_either_language_are_refused_in_any_case() {
        for bad in ["and", "NOT", "exists", "forall", "either", "object", "def", "lambda", "True", "None", "count"] {
            assert!(matches!(check_name(bad), Err(NameError::Reserved { .. })), "{bad}");
        }
    }

    #[test]
    fn long_names_strange_characters_and_bad_starts_are_refused_with_a_short_message() {
        let long = "x".repeat(10_000);
        let e = check_name(&long).unwrap_err();
        assert!(matches!(e, NameError::TooLong { len: 10_000, .. }));
        assert!(e.to_string().len() < 200, "{e}");
        assert!(matches!(check_name("1abc"), Err(NameError::BadStart { .. })));
        for bad in ["_x", "../x", "Ünï", "(and"] {
            assert!(matches!(check_name(bad), Err(NameError::BadStart { .. })), "{bad}");
        }
        for bad in ["a b", "a/b", "a/../x", "a.star", "a(b)", "a\u{1b}[31m", "aÜ"] {
            assert!(matches!(check_name(bad), Err(NameError::BadChar { .. })), "{bad}");
        }
        assert!(!check_name("a\u{1b}]0;T\u{7}").unwrap_err().to_string().contains('\u{1b}'));
        assert_eq!(check_name(""), Err(NameError::Empty));
    }

    #[test]
    fn fitted_names_keep_the_rule_stay_distinct_and_are_stable() {
        let a = format!("not_via_{}", "Long".repeat(30));
        let b = format!("not_via_{}x", "Long".repeat(30));
        let (fa, fb) = (fit_name(&a), fit_name(&b));
        assert!(check_name(&fa).is_ok() && check_name(&fb).is_ok());
        assert_ne!(fa, fb);
        assert_eq!(fa, fit_name(&a));
        assert_eq!(fit_name("On_block_block"), "On_block_block");
        assert!(check_name(&fit_name("and")).is_ok());
        assert!(check_name(&fit_name("9 lives")).is_ok());
    }
}
