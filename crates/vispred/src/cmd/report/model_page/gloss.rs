//! Plain words for a learned predicate, read off its definition — a program's header line
//! (`# bbox_upper_gt_582_block(?a: block) — the bbox_upper of ?a is above 582.0`) or a
//! `:derived` rule — so that a generated name such as `bbox_upper_gt_582_block` reads as "the
//! block's box's upper edge is above 582 px". Nothing here knows an environment: the words
//! come from the definition's own feature names, types and formula.

/// The gloss of a predicate defined by `program` (its source) or `rule` (its `:derived`
/// text); `None` when neither says anything to gloss.
pub fn gloss(program: Option<&str>, rule: Option<&str>) -> Option<String> {
    match (program, rule) {
        (Some(src), _) => program_gloss(src),
        (None, Some(rule)) => rule_gloss(rule),
        (None, None) => None,
    }
}

/// How each parameter is called: `the block`, or `the first block` and `the second block`
/// when two share a type.
fn phrases(params: &[(String, String)]) -> Vec<(String, String)> {
    params
        .iter()
        .enumerate()
        .map(|(i, (var, ty))| {
            let same: Vec<usize> = params.iter().enumerate().filter(|(_, (_, t))| t == ty).map(|(j, _)| j).collect();
            let phrase = if same.len() == 1 {
                format!("the {ty}")
            } else {
                let k = same.iter().position(|&j| j == i).unwrap_or(0);
                let nth = ["first", "second", "third", "fourth"].get(k).copied().unwrap_or("next");
                format!("the {nth} {ty}")
            };
            (var.clone(), phrase)
        })
        .collect()
}

/// A feature's name in words: `bbox_upper` is the box's upper edge, `pose_x` the x position.
fn feature_words(feature: &str) -> String {
    if let Some(side) = feature.strip_prefix("bbox_") {
        return format!("box's {side} edge");
    }
    if let Some(axis) = feature.strip_prefix("pose_") {
        return format!("{axis} position");
    }
    feature.replace('_', " ")
}

/// `582.0` → `582`, `0.123456` → `0.12`; not a number → `None`.
fn number_words(word: &str) -> Option<String> {
    let x: f64 = word.parse().ok()?;
    if !x.is_finite() {
        return None;
    }
    let r = if x.abs() >= 100.0 { format!("{x:.0}") } else { format!("{x:.2}") };
    Some(if r.contains('.') { r.trim_end_matches('0').trim_end_matches('.').to_string() } else { r })
}

fn program_gloss(src: &str) -> Option<String> {
    let header = src.lines().next()?.strip_prefix('#')?.trim();
    let (sig, meaning) = header.split_once('—')?;
    let inside = sig.split_once('(')?.1.rsplit_once(')')?.0;
    let params: Vec<(String, String)> = inside
        .split(',')
        .filter_map(|p| p.split_once(':'))
        .map(|(v, t)| (v.trim().to_string(), t.trim().to_string()))
        .collect();
    let names = phrases(&params);
    let var = |w: &str| names.iter().find(|(v, _)| v == w).map(|(_, p)| p.clone());
    let meaning = meaning.trim();
    let meaning = meaning.strip_prefix("asks whether ").unwrap_or(meaning);
    let words: Vec<&str> = meaning.split_whitespace().collect();
    let mut out: Vec<String> = Vec::new();
    let mut pixels = false;
    let mut i = 0;
    while i < words.len() {
        // "the F of ?v" → "?v's F"
        if words[i] == "the"
            && i + 3 < words.len()
            && words[i + 2] == "of"
            && let Some(p) = var(words[i + 3])
        {
            pixels |= words[i + 1].starts_with("bbox_");
            out.push(format!("{p}'s {}", feature_words(words[i + 1])));
            i += 4;
            continue;
        }
        let w = words[i];
        let (core, tail) = w.split_at(w.trim_end_matches([',', '.', ';']).len());
        let word = if let Some(p) = var(core) {
            p
        } else if let Some(n) = number_words(core) {
            if pixels { format!("{n} px") } else { n }
        } else if core.contains('_') && core.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            feature_words(core)
        } else {
            core.to_string()
        };
        out.push(format!("{word}{tail}"));
        i += 1;
    }
    (!out.is_empty()).then(|| out.join(" "))
}

/// An s-expression: a word or a list.
#[derive(Debug)]
enum Sx {
    Word(String),
    List(Vec<Sx>),
}

fn parse_sx(text: &str) -> Option<Sx> {
    let spaced = text.replace('(', " ( ").replace(')', " ) ");
    let mut stack: Vec<Vec<Sx>> = vec![Vec::new()];
    for tok in spaced.split_whitespace() {
        match tok {
            "(" => stack.push(Vec::new()),
            ")" => {
                let done = stack.pop()?;
                stack.last_mut()?.push(Sx::List(done));
            }
            w => stack.last_mut()?.push(Sx::Word(w.to_string())),
        }
    }
    let mut top = stack.pop()?;
    (stack.is_empty() && top.len() == 1).then(|| top.remove(0))
}

/// `(?x - block ?y - robot)` or `(?x ?y - block)` as (variable, type) pairs.
fn typed_vars(items: &[Sx]) -> Vec<(String, String)> {
    let words: Vec<&str> =
        items.iter().filter_map(|s| if let Sx::Word(w) = s { Some(w.as_str()) } else { None }).collect();
    let (mut out, mut pending) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < words.len() {
        if words[i] == "-" && i + 1 < words.len() {
            out.extend(pending.drain(..).map(|v: &str| (v.to_string(), words[i + 1].to_string())));
            i += 2;
        } else {
            pending.push(words[i]);
            i += 1;
        }
    }
    out.extend(pending.into_iter().map(|v| (v.to_string(), "object".to_string())));
    out
}

fn rule_gloss(rule: &str) -> Option<String> {
    let Sx::List(top) = parse_sx(rule)? else { return None };
    let [Sx::Word(kw), Sx::List(head), body] = top.as_slice() else { return None };
    if kw != ":derived" {
        return None;
    }
    let names = phrases(&typed_vars(head.get(1..).unwrap_or_default()));
    Some(formula(body, &names))
}

/// A formula in words; `names` says how the head's variables are called.
fn formula(f: &Sx, names: &[(String, String)]) -> String {
    let term = |w: &str| {
        names.iter().find(|(v, _)| v == w).map_or_else(|| w.trim_start_matches('?').to_string(), |(_, p)| p.clone())
    };
    let Sx::List(items) = f else {
        return match f {
            Sx::Word(w) => term(w),
            Sx::List(_) => String::new(),
        };
    };
    let Some(Sx::Word(op)) = items.first() else { return "…".into() };
    let rest = &items[1..];
    let join = |sep: &str| rest.iter().map(|x| formula(x, names)).collect::<Vec<_>>().join(sep);
    let quantified = |vars: &Sx| match vars {
        Sx::List(v) => typed_vars(v).into_iter().map(|(v, t)| format!("{t} {}", term(&v))).collect::<Vec<_>>(),
        Sx::Word(_) => Vec::new(),
    };
    match (op.as_str(), rest) {
        ("and", _) => join(" and "),
        ("or", _) => format!("either {}", join(" or ")),
        ("not", [Sx::List(inner)])
            if matches!(inner.first(), Some(Sx::Word(w)) if w == "exists") && inner.len() == 3 =>
        {
            format!("there is no {} such that {}", quantified(&inner[1]).join(", "), formula(&inner[2], names))
        }
        ("not", [x]) => format!("not {}", formula(x, names)),
        ("exists", [vars, body]) => {
            format!("there is a {} such that {}", quantified(vars).join(", "), formula(body, names))
        }
        ("forall", [vars, body]) => format!("for every {}, {}", quantified(vars).join(", "), formula(body, names)),
        ("imply", [a, b]) => format!("if {} then {}", formula(a, names), formula(b, names)),
        ("=", [a, b]) => format!("{} is {}", formula(a, names), formula(b, names)),
        _ => format!("{op}({})", join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_read_as_the_box_edge_in_pixels() {
        let src =
            "# bbox_upper_gt_582_block(?a: block) — the bbox_upper of ?a is above 582.0\ndef holds(state, objects):\n";
        assert_eq!(gloss(Some(src), None).unwrap(), "the block's box's upper edge is above 582 px");
        let cmp = "# lt_pose_x(?a: block, ?b: block) — the pose_x of ?a is below that of ?b\n";
        assert_eq!(gloss(Some(cmp), None).unwrap(), "the first block's x position is below that of the second block");
        let rel = "# Holding_robot_block(?a: robot, ?b: block) — asks whether ?a is holding ?b\n";
        assert_eq!(gloss(Some(rel), None).unwrap(), "the robot is holding the block");
        assert_eq!(gloss(Some("def holds(state, objects):\n"), None), None, "no header, no gloss");
    }

    #[test]
    fn derived_rules_read_as_their_formula() {
        let rule = "(:derived (none0_On ?x1 - block)\n    (not (exists (?z - block) (On ?z ?x1))))";
        assert_eq!(gloss(None, Some(rule)).unwrap(), "there is no block z such that On(z, the block)");
        let and = "(:derived (both ?a ?b - block) (and (On ?a ?b) (not (Clear ?b))))";
        assert_eq!(
            gloss(None, Some(and)).unwrap(),
            "On(the first block, the second block) and not Clear(the second block)"
        );
        assert_eq!(gloss(None, Some("(not a rule")), None);
        assert_eq!(number_words("0.123456").as_deref(), Some("0.12"));
        assert_eq!(number_words("1234.56").as_deref(), Some("1235"));
    }
}
