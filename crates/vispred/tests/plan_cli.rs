//! End-to-end tests of `vispred plan` and `vispred validate`: the bundled example, the
//! repository's benchmark sets (`benchmarks/pddl`), exit codes, and bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

fn vispred(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vispred")).args(args).output().expect("run vispred")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The planning sets committed with the repository.
fn benchmarks() -> PathBuf {
    root().join("benchmarks/pddl")
}

fn temp_path(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!("vispred-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", N.fetch_add(1, Ordering::Relaxed)))
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = temp_path(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Plans with the default configuration (lazy GBFS, hFF) and validates the plan.
fn solve_and_validate(domain: &Path, problem: &Path) -> usize {
    let plan = temp_path("plan");
    let o = vispred(&["plan", s(domain), s(problem), "--timeout", "60", "--plan-file", s(&plan)]);
    assert_eq!(o.status.code(), Some(0), "{}: {}{}", problem.display(), stdout(&o), stderr(&o));
    let v = vispred(&["validate", s(domain), s(problem), s(&plan)]);
    assert_eq!(v.status.code(), Some(0), "{}: {}", problem.display(), stdout(&v));
    std::fs::read_to_string(&plan).unwrap().lines().filter(|l| l.starts_with('(')).count()
}

#[test]
fn the_bundled_example_solves_and_validates() {
    let d = root().join("examples/balance/domain.pddl");
    let p = root().join("examples/balance/problem.pddl");
    assert_eq!(solve_and_validate(&d, &p), 3);
    let o = vispred(&["plan", s(&d), s(&p)]);
    let out = stdout(&o);
    assert!(out.contains("; search: lazy-gbfs with ff; expanded"), "{out}");
    assert!(out.contains("; cost = 3 (unit cost)"));
    // The initial state's value, as Fast Downward's "Initial heuristic value".
    assert!(out.contains("; initial h = 1 (ff)"), "{out}");
}

fn problems(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "pddl") && p.file_name().unwrap() != "domain.pddl")
        .collect();
    v.sort();
    v
}

#[test]
fn solves_and_validates_every_benchmark_problem() {
    let sets = benchmarks();
    let mut dirs: Vec<PathBuf> = ["a", "b", "c", "c_strips"].iter().map(|v| sets.join("generated").join(v)).collect();
    dirs.extend(["blocks", "gripper", "logistics00"].iter().map(|v| sets.join("ipc").join(v)));
    for dir in dirs {
        let ps = problems(&dir);
        assert!(!ps.is_empty(), "{}", dir.display());
        for p in ps {
            solve_and_validate(&dir.join("domain.pddl"), &p);
        }
    }
}

fn optimal_cost(domain: &Path, problem: &Path, heuristic: &str) -> u32 {
    let o = vispred(&["plan", s(domain), s(problem), "--search", "astar", "--heuristic", heuristic, "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let line = out.lines().find(|l| l.starts_with("; cost = ")).unwrap();
    line["; cost = ".len()..].split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn optimal_lengths_agree_across_strips_and_derived_twins() {
    let g = benchmarks().join("generated");
    for (strips, derived) in [("a", "b"), ("c_strips", "c")] {
        let (sd, dd) = (g.join(strips).join("domain.pddl"), g.join(derived).join("domain.pddl"));
        let mut total = 0;
        for p in problems(&g.join(strips)) {
            let twin = g.join(derived).join(p.file_name().unwrap());
            let a = optimal_cost(&sd, &p, "lmcut");
            let b = optimal_cost(&dd, &twin, "blind");
            assert_eq!(a, b, "{}", p.display());
            // LM-cut over the derived twin's axioms is admissible too.
            assert_eq!(optimal_cost(&dd, &twin, "lmcut"), b, "{}", twin.display());
            total += a;
        }
        // The anchors measured with Fast Downward: mean optimal length 10.80 (Blocks), 3.68 (Balance).
        let want = if strips == "a" { 540 } else { 184 };
        assert_eq!(total, want, "{strips}");
    }
}

#[test]
fn several_plans_come_cheapest_first() {
    let d = root().join("examples/balance/domain.pddl");
    let p = root().join("examples/balance/problem.pddl");
    let o = vispred(&["plan", s(&d), s(&p), "--plans", "6", "--heuristic", "max"]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    let costs: Vec<u32> = out
        .lines()
        .filter_map(|l| l.strip_prefix("; cost = "))
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(costs.len(), 6, "{out}");
    assert!(costs.windows(2).all(|w| w[0] <= w[1]), "{costs:?}");
    assert_eq!(costs[0], 3);
}

const TINY_DOMAIN: &str = "(define (domain t) (:requirements :strips :negative-preconditions)
  (:predicates (p) (q))
  (:action make-p :parameters () :precondition (not (q)) :effect (p)))";

#[test]
fn exit_codes_follow_fast_downward() {
    let d = write("d.pddl", TINY_DOMAIN);
    let unsolvable = write("u.pddl", "(define (problem u) (:domain t) (:init) (:goal (q)))");
    let o = vispred(&["plan", s(&d), s(&unsolvable)]);
    assert_eq!(o.status.code(), Some(12), "{}", stdout(&o));
    assert!(stdout(&o).contains("unsolvable"));
    assert!(stdout(&o).contains("; initial h = infinity (ff: a dead end)"), "{}", stdout(&o));
    // A 12-block tower inversion with A* and no heuristic takes far longer than 50 ms.
    let blocks: Vec<String> = (0..12).map(|i| format!("b{i}")).collect();
    let mut init = String::from("(handempty) (ontable b0) (clear b11)");
    let mut goal = String::from("(and");
    for i in 1..12 {
        init.push_str(&format!(" (on b{i} b{})", i - 1));
        goal.push_str(&format!(" (on b{} b{i})", i - 1));
    }
    goal.push(')');
    let bd = write(
        "blocks.pddl",
        "(define (domain bw) (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
          (:action pick-up :parameters (?x) :precondition (and (clear ?x) (ontable ?x) (handempty))
            :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
          (:action put-down :parameters (?x) :precondition (holding ?x)
            :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
          (:action stack :parameters (?x ?y) :precondition (and (holding ?x) (clear ?y))
            :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
          (:action unstack :parameters (?x ?y) :precondition (and (on ?x ?y) (clear ?x) (handempty))
            :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty)) (not (on ?x ?y)))))",
    );
    let bp = write(
        "bp.pddl",
        &format!("(define (problem p) (:domain bw) (:objects {}) (:init {init}) (:goal {goal}))", blocks.join(" ")),
    );
    let o = vispred(&["plan", s(&bd), s(&bp), "--search", "astar", "--heuristic", "blind", "--timeout", "0.05"]);
    assert_eq!(o.status.code(), Some(23), "{}", stdout(&o));
    assert!(stdout(&o).contains("time limit"));
}

/// Bad input: exit code 2, exactly one line on stderr, no panic.
fn assert_bad_input(args: &[&str], needle: &str) {
    let o = vispred(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: one line wanted, got:\n{err}");
    assert!(!err.contains("panicked") && !err.contains("backtrace"), "{err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
}

#[test]
fn bad_input_gets_one_clear_line_and_exit_code_2() {
    let d = write("d.pddl", TINY_DOMAIN);
    let p = write("p.pddl", "(define (problem p) (:domain t) (:init) (:goal (p)))");
    let unbalanced = write("bad.pddl", "(define (domain t)\n  (:predicates (p)\n");
    assert_bad_input(&["plan", s(&unbalanced), s(&p)], &format!("{}:2:3: unclosed `(`", s(&unbalanced)));
    let numeric = write(
        "fuel.pddl",
        "(define (domain t) (:predicates (p) (q)) (:functions (fuel))\n (:action a :parameters () :precondition ()\n  :effect (when (p) (decrease (fuel) 1))))",
    );
    assert_bad_input(&["plan", s(&numeric), s(&p)], &format!("{}:3:21: unsupported: numeric effects", s(&numeric)));
    let cyc = write(
        "cyc.pddl",
        "(define (domain t) (:requirements :derived-predicates) (:predicates (p) (q) (r))\n (:derived (p) (not (q)))\n (:derived (q) (p)))",
    );
    assert_bad_input(&["plan", s(&cyc), s(&p)], "not stratifiable: p -(negated)-> q -> p");
    let bad_problem = write("bp.pddl", "(define (problem p) (:domain t) (:init (nope)) (:goal (p)))");
    assert_bad_input(&["plan", s(&d), s(&bad_problem)], &format!("{}:1:41: unknown predicate `nope`", s(&bad_problem)));
    assert_bad_input(&["plan", s(&d), s(&p), "--heuristic", "hmm"], "unknown heuristic `hmm`");
    assert_bad_input(&["plan", s(&d), s(&p), "--search", "dfs"], "unknown search `dfs`");
    assert_bad_input(&["plan", s(&d), s(&p), "--timeout", "-1"], "invalid value '-1' for '--timeout <SECS>'");
    assert_bad_input(
        &["plan", s(&d), "/nonexistent/problem.pddl"],
        "cannot read /nonexistent/problem.pddl: no such file",
    );
    let derived = write(
        "der.pddl",
        "(define (domain t) (:requirements :derived-predicates) (:predicates (p) (q)) (:derived (q) (p))\n (:action a :parameters () :precondition () :effect (p)))",
    );
    let pq = write("pq.pddl", "(define (problem p) (:domain t) (:init) (:goal (q)))");
    // LM-cut plans with derived predicates (axioms are free operators of its relaxation).
    let o = vispred(&["plan", s(&derived), s(&pq), "--search", "astar", "--heuristic", "lmcut"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("(a)"));
    assert_bad_input(&["plan", s(&d)], "required");
    let plan = write("plan.txt", "(make-p)\n(fly)\n");
    assert_bad_input(&["validate", s(&d), s(&p), s(&plan)], &format!("{}:2:2: unknown action `fly`", s(&plan)));
}

#[test]
fn validate_names_the_failing_step() {
    let d = write("d.pddl", TINY_DOMAIN);
    let p = write("p.pddl", "(define (problem p) (:domain t) (:init (q)) (:goal (p)))");
    let plan = write("plan.txt", "; a comment\n(make-p)\n");
    let o = vispred(&["validate", s(&d), s(&p), s(&plan)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stdout(&o).contains("step 1 (make-p) is not applicable: (q) is true"), "{}", stdout(&o));
    let p2 = write("p2.pddl", "(define (problem p) (:domain t) (:init) (:goal (p)))");
    let empty = write("empty.txt", "");
    let o = vispred(&["validate", s(&d), s(&p2), s(&empty)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stdout(&o).contains("goal does not hold after all 0 steps"));
    let o = vispred(&["validate", s(&d), s(&p2), s(&plan)]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
}

const ROADS: &str = "(define (domain roads) (:requirements :typing :action-costs) (:types place)
  (:predicates (at ?p - place) (road ?a ?b - place) (visited ?p - place))
  (:functions (total-cost) - number (len ?a ?b - place) - number)
  (:action drive :parameters (?a ?b - place) :precondition (and (at ?a) (road ?a ?b))
    :effect (and (at ?b) (visited ?b) (not (at ?a)) (increase (total-cost) (len ?a ?b))))
  (:action teleport :parameters (?a ?b - place) :precondition (at ?a)
    :effect (and (at ?b) (visited ?b) (not (at ?a)) (increase (total-cost) 10))))";

const TRIP: &str = "(define (problem trip) (:domain roads) (:objects a b c - place)
  (:init (at a) (road a b) (road b c) (road a c) (= (len a b) 2) (= (len b c) 3) (= (len a c) 7))
  (:goal (visited c)) (:metric minimize (total-cost)))";

/// A briefcase: moving it moves what is inside (`forall` + `when`); costs by distance.
const BRIEFCASE: &str = "(define (domain briefcase)
  (:requirements :typing :conditional-effects :action-costs)
  (:types place thing)
  (:predicates (at-b ?p - place) (at ?t - thing ?p - place) (in ?t - thing))
  (:functions (total-cost) - number (dist ?a ?b - place) - number)
  (:action move :parameters (?a ?b - place) :precondition (at-b ?a)
    :effect (and (at-b ?b) (not (at-b ?a)) (increase (total-cost) (dist ?a ?b))
                 (forall (?t - thing) (when (in ?t) (and (at ?t ?b) (not (at ?t ?a)))))))
  (:action put-in :parameters (?t - thing ?p - place) :precondition (and (at ?t ?p) (at-b ?p) (not (in ?t)))
    :effect (and (in ?t) (increase (total-cost) 1)))
  (:action take-out :parameters (?t - thing) :precondition (in ?t)
    :effect (and (not (in ?t)) (increase (total-cost) 1))))";

const OFFICE: &str = "(define (problem office) (:domain briefcase)
  (:objects home office shop - place paper keys - thing)
  (:init (at-b home) (at paper home) (at keys shop)
         (= (dist home office) 4) (= (dist office home) 4) (= (dist home shop) 2) (= (dist shop home) 2)
         (= (dist shop office) 1) (= (dist office shop) 1) (= (dist home home) 0) (= (dist office office) 0)
         (= (dist shop shop) 0))
  (:goal (and (at paper office) (at keys office) (not (in paper)) (not (in keys))))
  (:metric minimize (total-cost)))";

#[test]
fn conditional_effects_are_planned_validated_and_optimal_with_a_star_max() {
    let (d, p) = (write("briefcase.pddl", BRIEFCASE), write("office.pddl", OFFICE));
    let plan = temp_path("office.plan");
    let o = vispred(&["plan", s(&d), s(&p), "--plan-file", s(&plan)]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let v = vispred(&["validate", s(&d), s(&p), s(&plan)]);
    assert_eq!(v.status.code(), Some(0), "{v:?}");
    // put-in paper, move home shop, put-in keys, move shop office, take-out both: 1+2+1+1+1+1.
    for h in ["max", "blind"] {
        assert_eq!(optimal_cost(&d, &p, h), 7, "{h}");
    }
    // A plan that forgets the paper fails on the goal, which only the conditional effect reaches.
    let bad = write("bad.plan", "(move home shop)\n(put-in keys shop)\n(move shop office)\n(take-out keys)\n");
    let v = vispred(&["validate", s(&d), s(&p), s(&bad)]);
    assert_eq!(v.status.code(), Some(1), "{v:?}");
    let o = vispred(&["plan", s(&d), s(&p), "--search", "astar", "--heuristic", "lmcut"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does not support conditional effects"), "{}", stderr(&o));
}

#[test]
fn action_costs_are_planned_validated_and_optimal_with_a_star() {
    let (d, p) = (write("roads.pddl", ROADS), write("trip.pddl", TRIP));
    let plan = temp_path("trip.plan");
    let o = vispred(&["plan", s(&d), s(&p), "--plan-file", s(&plan)]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let cost: u32 =
        out.lines().find_map(|l| l.strip_prefix("; cost = ")).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(out.contains("(general cost)"), "{out}");
    let v = vispred(&["validate", s(&d), s(&p), s(&plan)]);
    assert!(String::from_utf8_lossy(&v.stdout).contains(&format!("cost {cost} (total-cost)")), "{v:?}");
    for h in ["lmcut", "max", "blind"] {
        assert_eq!(optimal_cost(&d, &p, h), 5, "{h}: drive a b, drive b c");
    }
    for ct in ["normal", "one", "plusone"] {
        let o = vispred(&["plan", s(&d), s(&p), "--cost-type", ct]);
        assert_eq!(o.status.code(), Some(0), "{ct}");
    }
    let o = vispred(&["plan", s(&d), s(&p), "--cost-type", "double"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Runs vispred and waits for it to end, at most `guard`: a run still going then is killed and
/// fails the test. A guard against hanging, not a measurement: the runs it watches end within
/// a few seconds when the limits work, and never (or only after minutes) when they do not.
fn vispred_ending(args: &[&str], guard: std::time::Duration) -> Output {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_vispred"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run vispred");
    let start = std::time::Instant::now();
    while child.try_wait().expect("wait for vispred").is_none() {
        if start.elapsed() > guard {
            child.kill().ok();
            let o = child.wait_with_output().unwrap();
            panic!("vispred {args:?} had not ended after {guard:?}: {}", stdout(&o));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// One action with six parameters over 100 objects: 10^12 instances to enumerate (finding 7 of
/// the adversarial pass; it grew about 1.5 GB/s under `--timeout 5`).
fn six_parameters(name: &str, precondition: &str) -> (PathBuf, PathBuf) {
    let d = write(
        &format!("{name}-d.pddl"),
        &format!(
            "(define (domain six) (:requirements :typing :equality) (:types obj)
              (:predicates (p ?a ?b ?c ?d ?e ?f - obj) (done))
              (:action a :parameters (?a ?b ?c ?d ?e ?f - obj) :precondition {precondition}
                :effect (and (p ?a ?b ?c ?d ?e ?f) (done))))"
        ),
    );
    let objects: Vec<String> = (0..100).map(|i| format!("o{i}")).collect();
    let p = write(
        &format!("{name}-p.pddl"),
        &format!("(define (problem six) (:domain six) (:objects {} - obj) (:init) (:goal (done)))", objects.join(" ")),
    );
    (d, p)
}

const GUARD: std::time::Duration = std::time::Duration::from_secs(120);

#[test]
fn grounding_ends_at_the_timeout_with_exit_code_23() {
    // The precondition fails only once the last parameter is bound: 10^12 bindings to try,
    // none kept, so time runs out long before memory does.
    let (d, p) = six_parameters("slow", "(and (= ?e ?f) (not (= ?e ?f)))");
    let o = vispred_ending(&["plan", s(&d), s(&p), "--timeout", "2"], GUARD);
    assert_eq!(o.status.code(), Some(23), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("; no plan: time limit of 2 s reached while grounding"), "{}", stdout(&o));
}

#[test]
fn grounding_ends_at_the_memory_limit_with_exit_code_22() {
    // Every binding is an action: the grounder's memory grows until the limit stops it.
    let (d, p) = six_parameters("big", "()");
    let o = vispred_ending(&["plan", s(&d), s(&p), "--memory-limit", "200M"], GUARD);
    assert_eq!(o.status.code(), Some(22), "{}{}", stdout(&o), stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("; no plan: memory limit of 200 MiB reached while grounding ("), "{out}");
    // The same with the timeout the finding was run with: memory ends it first.
    let o = vispred_ending(&["plan", s(&d), s(&p), "--timeout", "60", "--memory-limit", "200M"], GUARD);
    assert_eq!(o.status.code(), Some(22), "{}{}", stdout(&o), stderr(&o));
}

#[test]
fn search_ends_at_the_memory_limit_with_exit_code_22() {
    // 2^30 states, all with g below the goal's: blind A* must keep them all.
    let d = write(
        "lamps.pddl",
        "(define (domain lamps) (:requirements :negative-preconditions) (:predicates (lit ?x))
          (:action on :parameters (?x) :precondition (not (lit ?x)) :effect (lit ?x))
          (:action off :parameters (?x) :precondition (lit ?x) :effect (not (lit ?x))))",
    );
    let lamps: Vec<String> = (0..30).map(|i| format!("l{i}")).collect();
    let goal: String = lamps.iter().map(|l| format!(" (lit {l})")).collect();
    let p = write(
        "lamps-p.pddl",
        &format!("(define (problem lamps) (:domain lamps) (:objects {}) (:init) (:goal (and{goal})))", lamps.join(" ")),
    );
    for extra in [&["--search", "astar"][..], &["--plans", "2"]] {
        let mut args = vec!["plan", s(&d), s(&p), "--heuristic", "blind", "--memory-limit", "100M"];
        args.extend(extra);
        let o = vispred_ending(&args, GUARD);
        assert_eq!(o.status.code(), Some(22), "{extra:?}: {}{}", stdout(&o), stderr(&o));
        assert!(stdout(&o).contains("; no plan: memory limit of 100 MiB reached while searching ("), "{}", stdout(&o));
    }
}

#[test]
fn limits_out_of_range_get_one_clear_line_and_exit_code_2() {
    let d = write("d.pddl", TINY_DOMAIN);
    let p = write("p.pddl", "(define (problem p) (:domain t) (:init) (:goal (p)))");
    // 1e20 s once panicked converting to a Duration (finding 5).
    for bad in ["1e20", "NaN", "inf", "0", "-0.5"] {
        assert_bad_input(&["plan", s(&d), s(&p), "--timeout", bad], &format!("invalid value '{bad}' for '--timeout"));
    }
    for bad in ["--memory-limit=lots", "--memory-limit=-1G", "--memory-limit=0", "--memory-limit=12Q"] {
        assert_bad_input(&["plan", s(&d), s(&p), bad], "is not a memory size");
    }
    let o = vispred(&["plan", s(&d), s(&p), "--timeout", "86400", "--memory-limit", "8G"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Help is wrapped to the terminal: compare with runs of white space as one space.
    let help = stdout(&vispred(&["plan", "--help"])).split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(help.contains("--memory-limit <SIZE>") && help.contains("3/4 of the machine's memory"), "{help}");
}

#[test]
fn a_chain_of_100000_derived_rules_plans() {
    // (:derived (p0) (p1)) ... (:derived (p100000) (base)), each rule before the one it waits
    // for: grounding it took minutes when every round looked at every rule (finding 8).
    let n = 100_000;
    let preds: String = (0..=n).map(|i| format!(" (p{i})")).collect();
    let rules: String = (0..n).map(|i| format!("(:derived (p{i}) (p{}))\n", i + 1)).collect();
    let d = write(
        "chain.pddl",
        &format!(
            "(define (domain chain) (:requirements :derived-predicates) (:predicates (base) (done){preds})\n{rules}(:derived (p{n}) (base))\n(:action finish :parameters () :precondition (p0) :effect (done)))"
        ),
    );
    let p = write("chain-p.pddl", "(define (problem c) (:domain chain) (:init (base)) (:goal (done)))");
    let o = vispred(&["plan", s(&d), s(&p)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("; task: 100002 facts (100001 derived), 1 actions, 100001 axioms in 1 strata"), "{out}");
    assert!(out.contains("(finish)"), "{out}");
}
