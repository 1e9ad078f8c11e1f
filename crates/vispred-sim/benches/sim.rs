//! `cargo bench -p vispred-sim`: skill executions per second without rendering (random ground
//! skills from test tasks, successes and failures alike), and the time of one render (RGB,
//! mask, boxes and labels) per environment, on one thread.

use std::time::{Duration, Instant};

use vispred_core::{GroundSkill, ObjectId, Split, State};
use vispred_sim::rng::Rng;
use vispred_sim::{ENV_NAMES, EnvConfig, SimEnvironment, make_env};

/// All ground skills of a state (every type-correct argument tuple).
fn ground_skills(e: &dyn SimEnvironment, s: &State) -> Vec<GroundSkill> {
    let objects: Vec<ObjectId> = s.objects.iter().map(|(id, _)| id).collect();
    let mut out = Vec::new();
    for spec in e.skills() {
        let mut tuples: Vec<Vec<ObjectId>> = vec![Vec::new()];
        for &ty in &spec.params {
            let of: Vec<ObjectId> =
                objects.iter().copied().filter(|&o| s.types.is_subtype(s.objects.object(o).ty, ty)).collect();
            tuples = tuples.into_iter().flat_map(|t| of.iter().map(move |&o| [t.clone(), vec![o]].concat())).collect();
        }
        out.extend(tuples.into_iter().map(|args| GroundSkill::new(spec.name.clone(), &args)));
    }
    out
}

/// Executions per second and the fraction that succeeded, over `budget` of wall time.
fn skills_per_second(e: &dyn SimEnvironment, budget: Duration) -> (f64, f64) {
    let tasks = e.tasks(Split::Test, 50, 1).unwrap();
    let skills: Vec<Vec<GroundSkill>> = tasks.iter().map(|t| ground_skills(e, &t.init)).collect();
    let mut rng = Rng::new(7);
    let (mut n, mut ok) = (0u64, 0u64);
    let start = Instant::now();
    let mut task = 0;
    while start.elapsed() < budget {
        let mut s = tasks[task].init.clone();
        for _ in 0..50 {
            let g = &skills[task][rng.below(skills[task].len())];
            n += 1;
            if let vispred_core::SkillOutcome::Success(next) = e.execute(&s, g).unwrap() {
                s = next;
                ok += 1;
            }
        }
        task = (task + 1) % tasks.len();
    }
    (n as f64 / start.elapsed().as_secs_f64(), ok as f64 / n as f64)
}

/// Minimum and median milliseconds of `n` renders of a test task's initial state.
fn render_ms(e: &dyn SimEnvironment, n: usize) -> (f64, f64) {
    let s = &e.tasks(Split::Test, 1, 1).unwrap()[0].init;
    let mut times: Vec<f64> = (0..n)
        .map(|_| {
            let t = Instant::now();
            let obs = e.render(s).unwrap();
            std::hint::black_box(obs);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[0], times[n / 2])
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument narrows the environments.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    println!(
        "{:<12} {:>16} {:>9} {:>11} {:>14} {:>14}",
        "env", "skills/s", "success", "image", "render min ms", "render med ms"
    );
    for name in ENV_NAMES.iter().filter(|n| filter.as_deref().is_none_or(|f| n.contains(f))) {
        let e = make_env(name, &EnvConfig::new()).unwrap();
        let (rate, success) = skills_per_second(e.as_ref(), Duration::from_secs(2));
        let view = e.view();
        let (min, med) = render_ms(e.as_ref(), 30);
        println!(
            "{:<12} {:>16.0} {:>8.0}% {:>11} {:>14.1} {:>14.1}",
            name,
            rate,
            success * 100.0,
            format!("{}x{}", view.width, view.height),
            min,
            med
        );
    }
}
