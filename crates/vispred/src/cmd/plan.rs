//! `vispred plan`: ground, search, print an IPC plan with statistics.

use std::io::Write;
use std::time::Instant;

use vispred_plan::plan::format_plan;
use vispred_plan::search::search;
use vispred_plan::{GroundConfig, Limits, Outcome, PlanStream, Space, StreamItem, ground_with, heuristic};

use super::read_pddl;
use crate::Exit;
use crate::cli::PlanArgs;

const EXIT_UNSOLVABLE: u8 = 12;
const EXIT_TIMEOUT: u8 = 23;

/// The heuristic's cost transform: as asked, or one for a greedy search of a task with
/// action costs (LAMA's first iteration), normal otherwise.
fn cost_type<'a>(args: &'a PlanArgs, space: &Space) -> &'a str {
    match &args.cost_type {
        Some(t) => t.as_str(),
        None if space.task.metric && args.search != vispred_plan::SearchKind::Astar => "one",
        None => "normal",
    }
}

pub fn run(args: &PlanArgs) -> Result<u8, Exit> {
    let t0 = Instant::now();
    let limits = args.timeout.map(Limits::timeout).unwrap_or_default();
    let (domain, problem) = read_pddl(&args.domain, &args.problem)?;
    // One plan: drop what the goal does not depend on, as Fast Downward's translator does. A
    // stream of K plans keeps every action, since plans that differ only in such steps are
    // distinct plans.
    let config =
        GroundConfig { distinct_objects: args.distinct_objects, goal_relevance: args.plans == 1, sort_by_name: true };
    let task = ground_with(&domain, &problem, &config)?;
    let space = Space::new(task);
    let translate_s = t0.elapsed().as_secs_f64();
    let mut h = match cost_type(args, &space) {
        "one" | "plusone" if args.plans == 1 => {
            // The heuristic is built over a copy with the transformed costs; it indexes the
            // same actions and facts, so it evaluates the real task's states.
            let plus = u32::from(cost_type(args, &space) == "plusone");
            let mut seen = space.task.clone();
            seen.actions.iter_mut().for_each(|a| a.cost = if plus == 1 { a.cost.saturating_add(1) } else { 1 });
            heuristic::make(args.heuristic, &Space::new(seen))?
        }
        _ => heuristic::make(args.heuristic, &space)?,
    };
    let mut out = std::io::stdout().lock();
    let t = &space.task;
    if !args.quiet {
        let n_axioms: usize = t.axiom_strata.iter().map(|s| s.len()).sum();
        writeln!(
            out,
            "; task: {} facts ({} derived), {} actions, {} axioms in {} strata; grounded in {:.4} s",
            t.n_facts(),
            t.n_derived(),
            t.actions.len(),
            n_axioms,
            t.axiom_strata.len(),
            translate_s
        )
        .ok();
    }
    if !args.quiet {
        // As Fast Downward's "Initial heuristic value": the first thing to compare when two
        // planners' searches differ.
        let init = space.initial_state(&mut vispred_plan::axioms::AxiomScratch::default());
        match h.evaluate(&space, &init, &mut Vec::new()) {
            Some(v) => writeln!(out, "; initial h = {v} ({})", args.heuristic).ok(),
            None => writeln!(out, "; initial h = infinity ({}: a dead end)", args.heuristic).ok(),
        };
    }
    if args.plans > 1 {
        return stream(args, &space, h, limits, t0, &mut out);
    }
    let (outcome, stats) = search(&space, args.search, h.as_mut(), &limits);
    let code = match &outcome {
        Outcome::Solved(plan) => {
            let text = format_plan(&space, plan);
            out.write_all(text.as_bytes()).ok();
            if let Some(f) = &args.plan_file {
                std::fs::write(f, &text).map_err(|e| Exit::input(format!("cannot write {}: {e}", f.display())))?;
            }
            0
        }
        Outcome::Unsolvable => {
            let why = if space.task.goal_unreachable {
                "the goal is unreachable even in the delete relaxation"
            } else {
                "search space exhausted"
            };
            writeln!(out, "; no plan: task is unsolvable ({why})").ok();
            EXIT_UNSOLVABLE
        }
        Outcome::Timeout | Outcome::LimitReached => {
            writeln!(out, "; no plan: time limit of {} s reached", args.timeout.unwrap_or_default()).ok();
            EXIT_TIMEOUT
        }
    };
    if !args.quiet {
        writeln!(out, "; search: {} with {}; {stats}", args.search, args.heuristic).ok();
        writeln!(out, "; total time {:.4} s", t0.elapsed().as_secs_f64()).ok();
    }
    Ok(code)
}

fn stream(
    args: &PlanArgs,
    space: &Space,
    h: Box<dyn vispred_plan::heuristic::Heuristic>,
    limits: Limits,
    t0: Instant,
    out: &mut impl Write,
) -> Result<u8, Exit> {
    if !args.heuristic.is_admissible() && !args.quiet {
        writeln!(
            out,
            "; note: {} is not admissible, so plans may come out of cost order (use max or blind for exact order)",
            args.heuristic
        )
        .ok();
    }
    let mut ps = PlanStream::new(space, h, args.plans as usize, limits);
    let mut found = 0;
    let code = loop {
        match ps.next_plan() {
            StreamItem::Plan(plan) => {
                found += 1;
                let text = format_plan(space, &plan);
                writeln!(out, "; plan {found}").ok();
                out.write_all(text.as_bytes()).ok();
                if let Some(f) = &args.plan_file {
                    let path = format!("{}.{found}", f.display());
                    std::fs::write(&path, &text).map_err(|e| Exit::input(format!("cannot write {path}: {e}")))?;
                }
            }
            StreamItem::Exhausted => break if found > 0 { 0 } else { EXIT_UNSOLVABLE },
            StreamItem::Timeout | StreamItem::LimitReached => break if found > 0 { 0 } else { EXIT_TIMEOUT },
        }
    };
    if !args.quiet {
        writeln!(out, "; {found} plan(s) of at most {} requested; {}", args.plans, ps.stats()).ok();
        writeln!(out, "; total time {:.4} s", t0.elapsed().as_secs_f64()).ok();
    }
    Ok(code)
}
