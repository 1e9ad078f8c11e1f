//! A run's learning trace (`trace.jsonl`) as a timeline on its model page: per iteration,
//! what was explored, the candidates scored, the set selected against the runner-up and why,
//! the HLAs with the records behind each precondition, the probes, and why the loop stopped.
//!
//! Events are read as JSON values, not as `vispred_learn::trace::TraceEvent`, so a trace of
//! another version shows what it has: an unknown event or a missing field is left out.

use std::fmt::Write as _;

use serde_json::Value;

use super::model_page::esc;

/// How many scored sets each iteration shows.
const TOP: usize = 5;

/// The events of a `trace.jsonl` text (lines that are not JSON objects are skipped).
pub fn events(text: &str) -> Vec<Value> {
    text.lines().filter_map(|l| serde_json::from_str::<Value>(l).ok()).filter(Value::is_object).collect()
}

fn s(v: &Value, key: &str) -> String {
    match &v[key] {
        Value::String(t) => t.clone(),
        Value::Null => "—".into(),
        other => other.to_string(),
    }
}

/// A list of names, `none` when empty.
fn list(v: &Value) -> String {
    match v.as_array() {
        Some(a) if a.is_empty() => "none".into(),
        Some(a) => {
            a.iter().map(|p| p.as_str().map_or_else(|| p.to_string(), str::to_string)).collect::<Vec<_>>().join(", ")
        }
        None => "—".into(),
    }
}

/// A predicate set (its invented predicates; the given ones are in every set).
fn set(v: &Value) -> String {
    match v.as_array() {
        Some(a) if a.is_empty() => "(none invented)".into(),
        _ => list(v),
    }
}

fn percent(v: &Value) -> String {
    v.as_f64().map_or("—".into(), |x| format!("{:.1}%", 100.0 * x))
}

fn score(v: &Value) -> String {
    v.as_f64().map_or("∞".into(), |x| format!("{x:.4}"))
}

/// `right/records` of a scored set, if classification scored it.
fn accuracy(v: &Value) -> String {
    match (v["right"].as_u64(), v["records"].as_u64()) {
        (Some(r), Some(n)) => format!("{r}/{n}"),
        _ => "—".into(),
    }
}

/// One event as HTML.
fn event(h: &mut String, e: &Value) {
    match e["event"].as_str().unwrap_or_default() {
        "iteration_start" => {
            let strategy = e["strategy"].as_str().map(|t| format!(", strategy {t}")).unwrap_or_default();
            let proposes = if e["proposes"].as_bool() == Some(true) { ", proposes" } else { "" };
            let _ = writeln!(h, "<h3>Iteration {}{}{}</h3>", s(e, "iteration"), esc(&strategy), proposes);
        }
        "explored" => {
            // Walks run only where no relaxation plans: most explorations have none to name.
            let walks = match e["walks"].as_u64() {
                Some(n) if n > 0 => format!(", {n} walks ({} reached the goal)", s(e, "walks_reached")),
                _ => String::new(),
            };
            let _ = writeln!(
                h,
                "<p><b>Explored</b>: solve rate {}, {} failed plans, {} tasks without a plan ({} explored relaxed{}), \
                 {} skills run; the data: {} states, {} transitions, {} failures.</p>",
                percent(&e["solve_rate"]),
                s(e, "failed_plans"),
                s(e, "tasks_without_plan"),
                s(e, "relaxed_tasks"),
                esc(&walks),
                s(e, "interactions"),
                s(e, "states"),
                s(e, "transitions"),
                s(e, "failures")
            );
        }
        "proposed" => {
            let _ = writeln!(
                h,
                "<p><b>Proposed</b> ({}): {} new candidates, {} in the pool.</p>",
                esc(&s(e, "strategy")),
                s(e, "new_candidates"),
                s(e, "pool_size")
            );
        }
        "scored" => scored(h, e),
        "selected" => selected(h, e),
        "hla" => hla(h, e),
        "probe" => {
            let what = match (e["hla"].as_str(), e["precondition"].as_str()) {
                (Some(hla), Some(pre)) => format!("{hla} without {pre}"),
                _ => "(replayed)".into(),
            };
            let _ = writeln!(
                h,
                "<p><b>Probe</b> on task {}: {} ({}) → {}.</p>",
                s(e, "task"),
                esc(&s(e, "skill")),
                esc(&what),
                esc(&s(e, "outcome"))
            );
        }
        "stopped" => {
            let _ = writeln!(
                h,
                "<p><b>Stopped</b> at iteration {}: {}. The model kept is iteration {}'s (solve rate {}, {} failed \
                 plans).</p>",
                s(e, "iteration"),
                esc(&s(e, "reason").replace('_', " ")),
                s(e, "best_iteration"),
                percent(&e["solve_rate"]),
                s(e, "failed_plans")
            );
        }
        _ => {}
    }
}

fn scored(h: &mut String, e: &Value) {
    let _ = writeln!(
        h,
        "<p><b>Scored</b> ({}): {} candidates, {} evaluations. Best sets:</p>\n<table>\n<tr><th>set</th><th>score \
         (lower is better)</th><th>records right</th></tr>",
        esc(&s(e, "score_kind")),
        s(e, "candidates"),
        s(e, "evaluations")
    );
    for t in e["top"].as_array().into_iter().flatten().take(TOP) {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&set(&t["predicates"])),
            score(&t["score"]),
            accuracy(t)
        );
    }
    h.push_str("</table>\n");
}

fn selected(h: &mut String, e: &Value) {
    let runner = match &e["runner_up"] {
        Value::Null => "no runner-up".to_string(),
        r => format!("runner-up {} (score {}, {} right)", set(&r["predicates"]), score(&r["score"]), accuracy(r)),
    };
    let _ = writeln!(
        h,
        "<p><b>Selected</b> {} (score {}) over the {}: {}</p>",
        esc(&set(&e["set"])),
        score(&e["score"]),
        esc(&runner),
        esc(&s(e, "why"))
    );
    let skills = e["per_skill"].as_array().cloned().unwrap_or_default();
    if !skills.is_empty() {
        h.push_str(
            "<table>\n<tr><th>skill</th><th>positives accepted</th><th>positives refused</th><th>failures \
             accepted</th><th>failures refused</th></tr>\n",
        );
        for k in &skills {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&s(k, "skill")),
                s(k, "true_positives"),
                s(k, "false_negatives"),
                s(k, "false_positives"),
                s(k, "true_negatives")
            );
        }
        h.push_str("</table>\n");
    }
}

fn hla(h: &mut String, e: &Value) {
    let args = list(&e["skill_args"]);
    let _ = writeln!(
        h,
        "<p><b>HLA</b> {} — skill {}({}), parameters {}; learned from {} positive segments. Add: {}. Delete: {}.</p>",
        esc(&s(e, "name")),
        esc(&s(e, "skill")),
        esc(&args),
        esc(&list(&e["parameters"])),
        s(e, "segments"),
        esc(&list(&e["add"])),
        esc(&list(&e["delete"]))
    );
    let pres = e["preconditions"].as_array().cloned().unwrap_or_default();
    if pres.is_empty() {
        return;
    }
    h.push_str("<ul>\n");
    for p in &pres {
        let first = p["failures"]
            .as_array()
            .and_then(|f| f.first())
            .map(|f| format!(" (the first: failure {} in state {}, {})", s(f, "failure"), s(f, "state"), s(f, "skill")))
            .unwrap_or_default();
        let _ = writeln!(
            h,
            "<li>{}: holds in all {} positive segments; rules out {} failures the HLA without it would accept{}</li>",
            esc(&s(p, "atom")),
            s(p, "positives"),
            s(p, "rules_out"),
            esc(&first)
        );
    }
    h.push_str("</ul>\n");
}

/// The timeline section of a model page (empty without events).
pub fn section(events: &[Value]) -> String {
    if events.is_empty() {
        return String::new();
    }
    let mut h = String::from(
        "<h2>Learning timeline</h2>\n<p>From the run's <code>trace.jsonl</code>: what each iteration explored, scored \
         and chose, and the records behind each precondition.</p>\n",
    );
    for e in events {
        event(&mut h, e);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_reads_as_a_timeline() {
        let text = concat!(
            r#"{"event":"iteration_start","iteration":1,"strategy":"S2","proposes":true}"#,
            "\nnot json\n",
            r#"{"event":"selected","iteration":1,"set":["Holding"],"score":-3.5,"runner_up":{"predicates":[],"score":null,"right":3,"records":5},"why":"it tells <b> apart","per_skill":[{"skill":"Pick","true_positives":4,"false_negatives":0,"false_positives":1,"true_negatives":2}]}"#,
            "\n",
            r#"{"event":"hla","iteration":1,"name":"Pick0","skill":"Pick","skill_args":["?r"],"parameters":["?r - robot"],"preconditions":[{"atom":"HandEmpty(?r)","positives":4,"rules_out":2,"failures":[{"failure":0,"state":7,"skill":"Pick(robot1:robot)"}]}],"add":["Holding(?r)"],"delete":[],"segments":4}"#,
            "\n",
            r#"{"event":"stopped","iteration":2,"reason":"no_failed_plans","best_iteration":2,"solve_rate":1.0,"failed_plans":0}"#,
            "\n",
            r#"{"event":"from_the_future","iteration":3}"#,
        );
        let ev = events(text);
        assert_eq!(ev.len(), 5);
        let h = section(&ev);
        assert!(h.contains("<h3>Iteration 1, strategy S2, proposes</h3>"), "{h}");
        assert!(
            h.contains("Selected</b> Holding (score -3.5000) over the runner-up (none invented) (score ∞, 3/5 right)"),
            "{h}"
        );
        assert!(h.contains("it tells &lt;b&gt; apart") && !h.contains("<b> apart"), "{h}");
        assert!(h.contains("HandEmpty(?r): holds in all 4 positive segments; rules out 2 failures"), "{h}");
        assert!(h.contains("failure 0 in state 7, Pick(robot1:robot)"), "{h}");
        assert!(h.contains("Stopped</b> at iteration 2: no failed plans"), "{h}");
        assert_eq!(section(&[]), "");
    }
}
