//! `cargo bench -p vispred-learn`: the performance target of one selection plus HLA-learning
//! step (≤ 2 s on one core with 200 candidates and 2 000 transitions). Per environment it
//! collects at least 2 000 positive transitions by random skill walks from training tasks
//! (through the learner's view, rendered, failures recorded too), runs one grammar proposal
//! round over them (timed apart: it includes computing truth values), then times the loop's
//! selection step — ranking, greedy search capped at 1 000 score evaluations plus refinement,
//! and the final optimistic HLA learner — with the pool cap at 200. Single-threaded. The step
//! runs five times from the same model (each must learn the same model); the fastest run is
//! reported, with the thread's CPU time and the median.
//!
//! `cargo bench -p vispred-learn -- ENV...` limits the run to the environments named.

use std::sync::Arc;
use std::time::Instant;

use vispred_core::{Environment, GroundSkill, Judge, JudgeError, ObjectId, Split, State, VisualQuery};
use vispred_learn::explore::{Renders, initial_state, run_plan};
use vispred_learn::invent::{InventConfig, Invention, Quiet};
use vispred_learn::propose::{Strategy, eligible};
use vispred_learn::truth::Perception;
use vispred_perception::{SimBackend, SimConfig};
use vispred_sim::rng::Rng;
use vispred_sim::{ENV_NAMES, EnvConfig, LearnerView, SimEnvironment, make_env, reveal};

const TRANSITIONS: usize = 2000;
const POOL_CAP: usize = 200;
const REPEATS: usize = 5;

struct EnvJudge(Arc<dyn SimEnvironment>);

impl Judge for EnvJudge {
    fn judge(&self, state: &State, query: &VisualQuery) -> Result<bool, JudgeError> {
        self.0.judge().expect("simulated environments judge").judge(reveal(state).unwrap_or(state), query)
    }
}

/// A random sequence of type-correct ground skills over the objects of `s`.
fn random_plan(env: &dyn Environment, s: &State, rng: &mut Rng, len: usize) -> Vec<GroundSkill> {
    let skills = env.skills();
    (0..len)
        .filter_map(|_| {
            let spec = &skills[rng.below(skills.len())];
            let args: Option<Vec<ObjectId>> = spec
                .params
                .iter()
                .map(|&t| {
                    let of = s.objects.of_type(&s.types, t);
                    (!of.is_empty()).then(|| of[rng.below(of.len())])
                })
                .collect();
            args.map(|a| GroundSkill::new(spec.name.clone(), &a))
        })
        .collect()
}

fn bench(name: &str) {
    let sim: Arc<dyn SimEnvironment> = Arc::from(make_env(name, &EnvConfig::new()).expect("a known environment"));
    let view = LearnerView::new(sim.clone());
    let tasks = view.tasks(Split::Train, 100, 1).expect("training tasks");
    let backend = Arc::new(SimBackend::new(name, Arc::new(EnvJudge(sim.clone())), SimConfig::default()).unwrap());
    let perception = Perception { backend, cache: None, max_per_request: 10, unsure_below: 0.0 };
    let cfg = InventConfig { pool_cap: POOL_CAP, ..InventConfig::default() };
    let mut inv = Invention::new(&view, tasks.clone(), cfg, perception, None).expect("an invention run");

    let t = Instant::now();
    let mut renders = Renders::default();
    let mut rng = Rng::new(7);
    let mut walks = 0usize;
    while inv.data().num_transitions() < TRANSITIONS && walks < 200_000 {
        let task = walks % tasks.len();
        let init = initial_state(&view, &mut renders, &tasks[task]).expect("a rendered start");
        let plan = random_plan(&view, &init, &mut rng, 12);
        let run = run_plan(&view, &mut renders, &init, &plan, &tasks[task].goal).expect("skills run");
        inv.record_run(task, &run);
        walks += 1;
    }
    let collect_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    inv.propose(1, Strategy::Transitions, &mut Quiet).expect("the grammar proposes");
    let propose_s = t.elapsed().as_secs_f64();
    let eligible = eligible(inv.pool(), inv.truths(), inv.data()).len();

    // The step is repeated from the same model and the fastest run reported: on a shared
    // machine one run varies by ±20 %, and the work is the same each time.
    let (set, hlas) = inv.model();
    let mut runs: Vec<(f64, Option<f64>)> = Vec::new();
    let mut outcome = None;
    for _ in 0..REPEATS {
        inv.set_model(set.clone(), hlas.clone());
        let t = Instant::now();
        let cpu = thread_cpu_s();
        let (kind, score) = inv.select_and_learn(1, Strategy::Transitions, &mut Quiet);
        runs.push((t.elapsed().as_secs_f64(), thread_cpu_s().zip(cpu).map(|(b, a)| b - a)));
        let o = (kind, score, inv.model());
        assert!(outcome.as_ref().is_none_or(|p| *p == o), "a repeated step learned the same model");
        outcome = Some(o);
    }
    let (kind, score, _) = outcome.expect("one run");
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (step_s, step_cpu) = runs[0];
    let median_s = runs[runs.len() / 2].0;
    println!(
        "{name:<12} transitions {:>5}  failures {:>5}  states {:>5}  pool {:>5}  eligible {:>5}  entering selection {:>3}  \
         collect {collect_s:>6.2} s  propose {propose_s:>6.2} s  select+HLAs {step_s:>6.3} s (cpu {}; median of {REPEATS} {median_s:.3} s) ({kind:?} score {score:.4})",
        inv.data().num_transitions(),
        inv.data().num_failures(),
        inv.data().num_states(),
        inv.pool().len(),
        eligible,
        eligible.min(POOL_CAP),
        step_cpu.map_or("unknown".to_string(), |c| format!("{c:.2} s")),
    );
}

/// The CPU time this thread has used (user and system), from `/proc/thread-self/stat`: on a
/// shared or virtual machine, wall time also counts the time the thread waited for a core.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the 14th and 15th.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() {
    let wanted: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    for name in ENV_NAMES {
        if wanted.is_empty() || wanted.iter().any(|w| w == name) {
            bench(name);
        }
    }
}
