//! `vispred plan`: ground, search, print an IPC plan with statistics.
//!
//! `--timeout` and `--memory-limit` hold for the whole command: reading, grounding and search
//! run under one deadline and one memory budget, and hitting either ends the command with Fast
//! Downward's exit code (23 time, 22 memory).

use std::io::Write;
use std::time::Instant;

use vispred_plan::heuristic::Heuristic;
use vispred_plan::limits::{Bytes, default_memory_limit};
use vispred_plan::plan::format_plan;
use vispred_plan::search::search_within;
use vispred_plan::{
    Budget, GroundConfig, GroundTask, Limits, Outcome, Phase, PlanError, PlanStream, Space, StreamItem,
    ground_with_limits, heuristic,
};

use super::files::read_pddl;
use crate::cli::PlanArgs;
use crate::exit::Exit;

const EXIT_UNSOLVABLE: u8 = 12;
const EXIT_OUT_OF_MEMORY: u8 = 22;
const EXIT_TIMEOUT: u8 = 23;

/// The exit code and line of a limit that stopped the command, or the error to report.
fn stopped(e: PlanError, args: &PlanArgs, out: &mut impl Write, t0: Instant) -> Result<u8, Exit> {
    let code = match &e {
        PlanError::Timeout { phase } => {
            let secs = args.timeout.unwrap_or_default();
            writeln!(out, "; no plan: time limit of {secs} s reached while {phase}").ok();
            EXIT_TIMEOUT
        }
        PlanError::OutOfMemory { phase, limit, used } => {
            let (limit, used) = (Bytes(*limit), Bytes(*used));
            writeln!(out, "; no plan: memory limit of {limit} reached while {phase} ({used} resident)").ok();
            EXIT_OUT_OF_MEMORY
        }
        _ => return Err(e.into()),
    };
    if !args.quiet {
        writeln!(out, "; total time {:.4} s", t0.elapsed().as_secs_f64()).ok();
    }
    Ok(code)
}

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
    let mut out = std::io::stdout().lock();
    let budget = budget(args);
    let limits = Limits { deadline: budget.deadline, max_expansions: None };
    let (domain, problem) = read_pddl(&args.domain, &args.problem)?;
    // One plan: drop what the goal does not depend on, as Fast Downward's translator does. A
    // stream of K plans keeps every action, since plans that differ only in such steps are
    // distinct plans.
    let config =
        GroundConfig { distinct_objects: args.distinct_objects, goal_relevance: args.plans == 1, sort_by_name: true };
    let task = match ground_with_limits(&domain, &problem, &config, &budget) {
        Ok(task) => task,
        Err(e) => return stopped(e, args, &mut out, t0),
    };
    let space = Space::new(task);
    let translate_s = t0.elapsed().as_secs_f64();
    // Building the heuristic and evaluating the initial state are not checked as they go, but
    // both are linear in the ground task, which was built within the budget.
    if let Err(e) = budget.check(Phase::Search) {
        return stopped(e, args, &mut out, t0);
    }
    let mut h = make_heuristic(args, &space)?;
    if let Err(e) = budget.check(Phase::Search) {
        return stopped(e, args, &mut out, t0);
    }
    if !args.quiet {
        print_task(&mut out, &space.task, translate_s);
        print_initial_h(&mut out, args, &space, h.as_mut());
    }
    if args.plans > 1 {
        return stream(args, &space, h, (limits, budget), t0, &mut out);
    }
    let (outcome, stats) = match search_within(&space, args.search, h.as_mut(), &limits, budget.memory) {
        Ok(result) => result,
        Err(e) => return stopped(e, args, &mut out, t0),
    };
    let code = print_outcome(args, &space, &outcome, &mut out)?;
    if !args.quiet {
        writeln!(out, "; search: {} with {}; {stats}", args.search, args.heuristic).ok();
        writeln!(out, "; total time {:.4} s", t0.elapsed().as_secs_f64()).ok();
    }
    Ok(code)
}

/// The command's time and memory budget: `--timeout`, `--memory-limit` (or the default).
fn budget(args: &PlanArgs) -> Budget {
    let budget = Budget::unlimited().with_memory(args.memory_limit.unwrap_or_else(default_memory_limit));
    match args.timeout {
        Some(secs) => budget.with_timeout(secs),
        None => budget,
    }
}

/// The heuristic of `--heuristic`, with the cost transform of [`cost_type`].
fn make_heuristic(args: &PlanArgs, space: &Space) -> Result<Box<dyn Heuristic>, Exit> {
    Ok(match cost_type(args, space) {
        "one" | "plusone" if args.plans == 1 => {
            // The heuristic is built over a copy with the transformed costs; it indexes the
            // same actions and facts, so it evaluates the real task's states.
            let plus = u32::from(cost_type(args, space) == "plusone");
            let mut seen = space.task.clone();
            seen.actions.iter_mut().for_each(|a| a.cost = if plus == 1 { a.cost.saturating_add(1) } else { 1 });
            heuristic::make(args.heuristic, &Space::new(seen))?
        }
        _ => heuristic::make(args.heuristic, space)?,
    })
}

/// The ground task's size and how long grounding took.
fn print_task(out: &mut impl Write, t: &GroundTask, translate_s: f64) {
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

/// As Fast Downward's "Initial heuristic value": the first thing to compare when two
/// planners' searches differ.
fn print_initial_h(out: &mut impl Write, args: &PlanArgs, space: &Space, h: &mut dyn Heuristic) {
    let init = space.initial_state(&mut vispred_plan::axioms::AxiomScratch::default());
    match h.evaluate(space, &init, &mut Vec::new()) {
        Some(v) => writeln!(out, "; initial h = {v} ({})", args.heuristic).ok(),
        None => writeln!(out, "; initial h = infinity ({}: a dead end)", args.heuristic).ok(),
    };
}

/// Prints the plan found (and writes `--plan-file`) or why there is none; the exit code.
fn print_outcome(args: &PlanArgs, space: &Space, outcome: &Outcome, out: &mut impl Write) -> Result<u8, Exit> {
    Ok(match outcome {
        Outcome::Solved(plan) => {
            let text = format_plan(space, plan);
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
    })
}

fn stream(
    args: &PlanArgs,
    space: &Space,
    h: Box<dyn Heuristic>,
    (limits, budget): (Limits, Budget),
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
    if let Some(bytes) = budget.memory {
        ps = ps.with_memory_limit(bytes);
    }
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
            StreamItem::OutOfMemory { limit, used } => {
                if found > 0 {
                    break 0;
                }
                let (limit, used) = (Bytes(limit), Bytes(used));
                writeln!(out, "; no plan: memory limit of {limit} reached while searching ({used} resident)").ok();
                break EXIT_OUT_OF_MEMORY;
            }
        }
    };
    if !args.quiet {
        writeln!(out, "; {found} plan(s) of at most {} requested; {}", args.plans, ps.stats()).ok();
        writeln!(out, "; total time {:.4} s", t0.elapsed().as_secs_f64()).ok();
    }
    Ok(code)
}
