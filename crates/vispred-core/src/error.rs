//! Errors of the core model and the derived-predicate language.

use std::fmt;

/// A 1-based line and column in a source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, PartialOrd, Ord, Hash)]
pub struct Span {
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// A problem found at a position of a named source (a file path, or `<input>`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyntaxError {
    pub source_name: String,
    pub span: Span,
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.source_name, self.span, self.message)
    }
}

impl std::error::Error for SyntaxError {}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum CoreError {
    #[error("{0}")]
    Syntax(#[from] SyntaxError),
    #[error("duplicate {what} `{name}`")]
    Duplicate { what: &'static str, name: String },
    #[error(
        "derived predicates are not stratifiable: {cycle} (negation, `forall`, `imply` and `count` must only look at lower strata)"
    )]
    NotStratifiable { cycle: String },
    #[error("{0}")]
    Invalid(String),
}

/// The lookup key of a PDDL name: names are case-insensitive. Borrows when already lower case.
pub fn name_key(name: &str) -> std::borrow::Cow<'_, str> {
    if name.bytes().any(|b| b.is_ascii_uppercase()) || !name.is_ascii() {
        std::borrow::Cow::Owned(name.to_lowercase())
    } else {
        std::borrow::Cow::Borrowed(name)
    }
}
