//! Navigation over a token list: significant neighbours, operand boundaries, and splicing.

use super::lexer::{Kind, Tok, depths, is_keyword};

pub(crate) struct Nav<'a> {
    pub toks: &'a [Tok],
    pub depth: Vec<usize>,
    /// For every bracket, the index of its partner (`usize::MAX` when unbalanced).
    partner: Vec<usize>,
}

impl<'a> Nav<'a> {
    pub fn new(toks: &'a [Tok]) -> Self {
        let mut partner = vec![usize::MAX; toks.len()];
        let mut stack = Vec::new();
        for (i, t) in toks.iter().enumerate() {
            match t.kind {
                Kind::Open => stack.push(i),
                Kind::Close => {
                    if let Some(o) = stack.pop() {
                        partner[o] = i;
                        partner[i] = o;
                    }
                }
                _ => {}
            }
        }
        Nav { toks, depth: depths(toks), partner }
    }

    /// The bracket matching the one at `i`.
    pub fn partner(&self, i: usize) -> Option<usize> {
        Some(self.partner[i]).filter(|&p| p != usize::MAX)
    }

    /// Trivia, or a newline inside brackets (where Python ignores it).
    pub fn insignificant(&self, i: usize) -> bool {
        let t = &self.toks[i];
        t.is_trivia() || (t.kind == Kind::Newline && self.depth[i] > 0)
    }

    pub fn prev(&self, i: usize) -> Option<usize> {
        (0..i).rev().find(|&j| !self.insignificant(j))
    }

    /// The first significant token at or after `i`.
    pub fn next_from(&self, i: usize) -> Option<usize> {
        (i..self.toks.len()).find(|&j| !self.insignificant(j))
    }

    pub fn next(&self, i: usize) -> Option<usize> {
        (i + 1..self.toks.len()).find(|&j| !self.insignificant(j))
    }

    /// Whether the token at `i` can end an operand (so a following `**`, `is`, `(` is binary or
    /// a call rather than a prefix).
    pub fn ends_operand(&self, i: usize) -> bool {
        let t = &self.toks[i];
        match t.kind {
            Kind::Name => !is_keyword(&t.text),
            Kind::Number | Kind::Str | Kind::FStr | Kind::Close => true,
            _ => false,
        }
    }

    /// Start of the primary expression (atom plus trailers: calls, subscripts, attributes) that
    /// ends at `end`.
    pub fn primary_start(&self, end: usize) -> Option<usize> {
        let mut k = end;
        loop {
            let t = &self.toks[k];
            let start = match t.kind {
                Kind::Close => self.partner(k)?,
                Kind::Name if !is_keyword(&t.text) => k,
                Kind::Number | Kind::Str | Kind::FStr => k,
                _ => return None,
            };
            match self.prev(start) {
                // `f(...)`, `a[...]`: the group is a trailer of what precedes it.
                Some(p) if t.kind == Kind::Close && self.toks[start].text != "{" && self.ends_operand(p) => k = p,
                // `a.b`: an attribute of the operand before the dot.
                Some(p) if t.kind == Kind::Name && self.toks[p].is_op(".") => k = self.prev(p)?,
                _ => return Some(start),
            }
        }
    }

    /// End of the unary-prefixed primary expression starting at `start` (the right operand of
    /// `**`).
    pub fn power_operand_end(&self, start: usize) -> Option<usize> {
        let mut k = start;
        while self.toks[k].kind == Kind::Op && matches!(self.toks[k].text.as_str(), "-" | "+" | "~") {
            k = self.next(k)?;
        }
        let t = &self.toks[k];
        let mut end = match t.kind {
            Kind::Open => self.partner(k)?,
            Kind::Name if !is_keyword(&t.text) => k,
            Kind::Number | Kind::Str | Kind::FStr => k,
            _ => return None,
        };
        loop {
            match self.next(end) {
                Some(n) if self.toks[n].is_op(".") => {
                    let attr = self.next(n)?;
                    if self.toks[attr].kind != Kind::Name {
                        return None;
                    }
                    end = attr;
                }
                Some(n) if self.toks[n].kind == Kind::Open && self.toks[n].text != "{" => {
                    end = self.partner(n)?;
                }
                _ => return Some(end),
            }
        }
    }

    /// The newline tokens in `range` (kept when the surrounding tokens are dropped, so that line
    /// numbers never move).
    pub fn newlines_in(&self, range: std::ops::Range<usize>) -> Vec<Tok> {
        self.toks[range].iter().filter(|t| t.kind == Kind::Newline).cloned().collect()
    }

    /// The significant span `[a, b]` trimmed of insignificant tokens at both ends.
    pub fn trim(&self, a: usize, b: usize) -> Option<(usize, usize)> {
        let a = (a..=b).find(|&i| !self.insignificant(i))?;
        let b = (a..=b).rev().find(|&i| !self.insignificant(i))?;
        Some((a, b))
    }
}

/// A synthetic token at the position of `at`.
pub(crate) fn synth(kind: Kind, text: &str, at: &Tok) -> Tok {
    Tok::new(kind, text, at.line, at.col)
}

/// A copy of `toks` that occupies a single line: comments dropped, newlines made spaces. Used
/// when an operand is duplicated, so the duplicate cannot add lines or comment out code.
pub(crate) fn one_line(toks: &[Tok]) -> Vec<Tok> {
    toks.iter()
        .filter(|t| t.kind != Kind::Comment)
        .map(|t| if t.kind == Kind::Newline { synth(Kind::Space, " ", t) } else { t.clone() })
        .collect()
}
