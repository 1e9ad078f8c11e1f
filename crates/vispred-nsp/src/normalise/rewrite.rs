//! Expression rewrites from Python to Starlark: `is` / `is not`, generator arguments, `**`, and
//! chained comparisons. Each works on tokens and keeps every newline, so line numbers of the
//! output match the input.

use super::lexer::{Kind, Tok};
use super::nav::{Nav, one_line, synth};
use crate::error::SourceProblem;

/// Each rewrite rescans the program, so their number is bounded: a hostile source must not make
/// normalisation itself slow.
const MAX_REWRITES: usize = 256;

fn spend(budget: usize, at: &Tok, what: &str) -> Result<usize, SourceProblem> {
    budget.checked_sub(1).ok_or_else(|| SourceProblem {
        line: at.line,
        col: at.col,
        message: format!("more than {MAX_REWRITES} {what} to rewrite"),
        suggestion: Some("simplify the program".into()),
    })
}

/// `a is not b` → `a != b`, `a is b` → `a == b` (Starlark has no identity test; for `None`,
/// booleans and the values predicates use, equality means the same).
pub(crate) fn rewrite_is(toks: Vec<Tok>) -> Vec<Tok> {
    let nav = Nav::new(&toks);
    let mut out = Vec::with_capacity(toks.len());
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        let binary = t.is_name("is") && nav.prev(i).is_some_and(|p| nav.ends_operand(p));
        if !binary {
            out.push(t.clone());
            i += 1;
            continue;
        }
        match nav.next(i) {
            Some(n) if toks[n].is_name("not") => {
                out.push(synth(Kind::Op, "!=", t));
                out.extend(nav.newlines_in(i + 1..n));
                i = n + 1;
            }
            _ => {
                out.push(synth(Kind::Op, "==", t));
                i += 1;
            }
        }
    }
    out
}

/// `robot, = objects` → `(robot,) = objects`: Starlark wants a one-element target tuple in
/// parentheses.
pub(crate) fn rewrite_trailing_comma_targets(toks: Vec<Tok>) -> Vec<Tok> {
    let nav = Nav::new(&toks);
    let mut open_before = vec![false; toks.len()];
    let mut close_after = vec![false; toks.len()];
    let mut start = nav.next_from(0);
    while let Some(first) = start {
        let end = (first..toks.len()).find(|&j| nav.depth[j] == 0 && toks[j].kind == Kind::Newline);
        let eq = (first..end.unwrap_or(toks.len())).find(|&j| nav.depth[j] == 0 && toks[j].is_op("="));
        if let Some(eq) = eq
            && let Some(comma) = nav.prev(eq).filter(|&c| c >= first && toks[c].is_op(","))
        {
            open_before[first] = true;
            close_after[comma] = true;
        }
        start = end.and_then(|e| nav.next_from(e + 1));
    }
    let mut out = Vec::with_capacity(toks.len() + 2);
    for (i, t) in toks.iter().enumerate() {
        if open_before[i] {
            out.push(synth(Kind::Open, "(", t));
        }
        out.push(t.clone());
        if close_after[i] {
            out.push(synth(Kind::Close, ")", t));
        }
    }
    out
}

/// `f(x for x in xs)` → `f([x for x in xs])` and `(x for x in xs)` → `[x for x in xs]`:
/// Starlark has list comprehensions but no generators.
pub(crate) fn rewrite_generators(toks: Vec<Tok>) -> Vec<Tok> {
    let nav = Nav::new(&toks);
    let mut before: Vec<Option<&str>> = vec![None; toks.len()];
    let mut after: Vec<Option<&str>> = vec![None; toks.len()];
    let mut replace: Vec<Option<&str>> = vec![None; toks.len()];
    for open in 0..toks.len() {
        if !toks[open].is(Kind::Open, "(") {
            continue;
        }
        let Some(close) = nav.partner(open) else { continue };
        let inner = nav.depth[open] + 1;
        let at_top = |k: &usize| nav.depth[*k] == inner && toks[*k].kind != Kind::Close;
        let has_for = (open + 1..close).filter(at_top).any(|k| toks[k].is_name("for"));
        let has_comma = (open + 1..close).filter(at_top).any(|k| toks[k].is_op(","));
        if !has_for || has_comma {
            continue;
        }
        if nav.prev(open).is_some_and(|p| nav.ends_operand(p)) {
            after[open] = Some("[");
            before[close] = Some("]");
        } else {
            replace[open] = Some("[");
            replace[close] = Some("]");
        }
    }
    let mut out = Vec::with_capacity(toks.len() + 2);
    for (i, t) in toks.iter().enumerate() {
        if let Some(b) = before[i] {
            out.push(synth(Kind::Close, b, t));
        }
        match replace[i] {
            Some(r) => out.push(synth(if r == "[" { Kind::Open } else { Kind::Close }, r, t)),
            None => out.push(t.clone()),
        }
        if let Some(a) = after[i] {
            out.push(synth(Kind::Open, a, t));
        }
    }
    out
}

/// `a ** b` → `pow(a, b)`, honouring Python's precedence: `**` binds tighter than a unary minus
/// on its left, looser than one on its right, and groups to the right.
pub(crate) fn rewrite_pow(mut toks: Vec<Tok>) -> Result<Vec<Tok>, SourceProblem> {
    // Rewriting the rightmost `**` first makes right-associativity fall out: its result is a
    // primary expression (a call) for the `**` to its left.
    let mut budget = MAX_REWRITES;
    while let Some(op) = last_binary_pow(&toks) {
        budget = spend(budget, &toks[op], "`**` operators")?;
        let nav = Nav::new(&toks);
        let problem = || SourceProblem {
            line: toks[op].line,
            col: toks[op].col,
            message: "cannot tell the operands of `**` apart here".into(),
            suggestion: Some("write `pow(base, exponent)`".into()),
        };
        let left_end = nav.prev(op).ok_or_else(problem)?;
        let left_start = nav.primary_start(left_end).ok_or_else(problem)?;
        let right_start = nav.next(op).ok_or_else(problem)?;
        let right_end = nav.power_operand_end(right_start).ok_or_else(problem)?;
        let mut new = Vec::with_capacity(toks.len() + 4);
        new.extend_from_slice(&toks[..left_start]);
        new.push(synth(Kind::Name, "pow", &toks[op]));
        new.push(synth(Kind::Open, "(", &toks[op]));
        new.extend_from_slice(&toks[left_start..=left_end]);
        new.push(synth(Kind::Op, ",", &toks[op]));
        new.push(synth(Kind::Space, " ", &toks[op]));
        new.extend(nav.newlines_in(left_end + 1..right_start));
        new.extend_from_slice(&toks[right_start..=right_end]);
        new.push(synth(Kind::Close, ")", &toks[op]));
        new.extend_from_slice(&toks[right_end + 1..]);
        toks = new;
    }
    Ok(toks)
}

fn last_binary_pow(toks: &[Tok]) -> Option<usize> {
    let nav = Nav::new(toks);
    (0..toks.len()).rev().find(|&i| toks[i].is_op("**") && nav.prev(i).is_some_and(|p| nav.ends_operand(p)))
}

const COMPARISONS: [&str; 6] = ["<", ">", "<=", ">=", "==", "!="];

/// Keywords that end a comparison operand (they bind looser than comparisons, or start a
/// different construct).
const BOUNDARY_KEYWORDS: [&str; 16] = [
    "and", "or", "if", "else", "elif", "for", "while", "return", "lambda", "yield", "assert", "del", "def", "pass",
    "break", "continue",
];

/// A chain found in the token list: the significant span of the whole comparison and the
/// inclusive token ranges of its operators.
struct Chain {
    first: usize,
    last: usize,
    ops: Vec<(usize, usize)>,
}

/// `a < b < c` → `(a < b and b < c)`. The middle operand is evaluated twice, which only matters
/// for side effects; predicate code has none.
pub(crate) fn rewrite_chains(mut toks: Vec<Tok>) -> Result<Vec<Tok>, SourceProblem> {
    let mut budget = MAX_REWRITES;
    while let Some(chain) = find_chain(&toks) {
        budget = spend(budget, &toks[chain.first], "chained comparisons")?;
        let nav = Nav::new(&toks);
        let mut bounds = vec![chain.first];
        for &(a, b) in &chain.ops {
            bounds.push(a);
            bounds.push(b);
        }
        bounds.push(chain.last);
        // Operand k spans bounds[2k] .. bounds[2k+1], exclusive of the operator tokens.
        let operand = |k: usize| -> (usize, usize) {
            let a = if k == 0 { bounds[0] } else { bounds[2 * k] + 1 };
            let b = if k == chain.ops.len() { bounds[2 * k + 1] } else { bounds[2 * k + 1] - 1 };
            nav.trim(a, b).unwrap_or((a, b))
        };
        let at = toks[chain.first].clone();
        let mut new = toks[..chain.first].to_vec();
        new.push(synth(Kind::Open, "(", &at));
        for (k, &(op_a, op_b)) in chain.ops.iter().enumerate() {
            let (la, lb) = operand(k);
            let (ra, rb) = operand(k + 1);
            if k == 0 {
                new.extend_from_slice(&toks[la..=lb]);
            } else {
                new.push(synth(Kind::Space, " ", &at));
                new.push(synth(Kind::Name, "and", &at));
                new.push(synth(Kind::Space, " ", &at));
                new.extend(one_line(&toks[la..=lb]));
            }
            new.push(synth(Kind::Space, " ", &at));
            let op_text: Vec<&str> =
                (op_a..=op_b).filter(|&i| !nav.insignificant(i)).map(|i| toks[i].text.as_str()).collect();
            new.push(synth(Kind::Op, &op_text.join(" "), &toks[op_a]));
            new.push(synth(Kind::Space, " ", &at));
            new.extend(nav.newlines_in(lb + 1..ra));
            new.extend_from_slice(&toks[ra..=rb]);
        }
        new.push(synth(Kind::Close, ")", &at));
        new.extend_from_slice(&toks[chain.last + 1..]);
        toks = new;
    }
    Ok(toks)
}

fn find_chain(toks: &[Tok]) -> Option<Chain> {
    let nav = Nav::new(toks);
    // Every bracket group, and the top level, is a context whose depth-level tokens split into
    // comparison segments.
    let mut contexts = vec![(0usize, toks.len(), 0usize)];
    for (i, t) in toks.iter().enumerate() {
        if t.kind == Kind::Open
            && let Some(close) = nav.partner(i)
        {
            contexts.push((i + 1, close, nav.depth[i] + 1));
        }
    }
    contexts.into_iter().find_map(|(start, end, depth)| chain_in_context(&nav, start, end, depth))
}

fn chain_in_context(nav: &Nav, start: usize, end: usize, depth: usize) -> Option<Chain> {
    let toks = nav.toks;
    let mut seg: Option<(usize, usize)> = None;
    let mut ops: Vec<(usize, usize)> = Vec::new();
    let mut for_target = false;
    let mut i = start;
    while i < end {
        if nav.depth[i] != depth || nav.insignificant(i) {
            i += 1;
            continue;
        }
        let t = &toks[i];
        let operand_before = nav.prev(i).is_some_and(|p| p >= start && nav.ends_operand(p));
        let not_in = t.is_name("not") && operand_before && nav.next(i).is_some_and(|n| toks[n].is_name("in"));
        let is_cmp = (t.kind == Kind::Op && COMPARISONS.contains(&t.text.as_str()))
            || (t.is_name("in") && !for_target && operand_before)
            || not_in;
        let boundary = t.kind == Kind::Newline
            || (t.kind == Kind::Op && !is_cmp && matches!(t.text.as_str(), "," | ":" | ";" | "->" | ":="))
            || (t.kind == Kind::Op && t.text.ends_with('=') && !is_cmp)
            || (t.kind == Kind::Name && BOUNDARY_KEYWORDS.contains(&t.text.as_str()))
            || (t.is_name("not") && !not_in)
            || (t.is_name("in") && for_target);
        if t.is_name("for") {
            for_target = true;
        } else if t.is_name("in") && for_target {
            for_target = false;
        }
        if boundary {
            if let Some(chain) = complete_chain(seg, &ops) {
                return Some(chain);
            }
            seg = None;
            ops.clear();
            i += 1;
            continue;
        }
        if is_cmp {
            let op_end = if not_in { nav.next(i)? } else { i };
            ops.push((i, op_end));
            i = op_end + 1;
            continue;
        }
        // An operand token (a bracket group counts up to its closer).
        let last = if t.kind == Kind::Open { nav.partner(i).unwrap_or(i) } else { i };
        seg = Some((seg.map_or(i, |s| s.0), last));
        i = last + 1;
    }
    complete_chain(seg, &ops)
}

/// A chain of at least two comparisons with an operand before the first and after the last.
fn complete_chain(seg: Option<(usize, usize)>, ops: &[(usize, usize)]) -> Option<Chain> {
    let (first, last) = seg?;
    let well_formed = ops.len() >= 2 && first < ops[0].0 && last > ops[ops.len() - 1].1;
    well_formed.then(|| Chain { first, last, ops: ops.to_vec() })
}
