//! Cover's task generator (docs/environments.md §2 "Initial state sampling" and "Goals", §3 for heaviness).

use vispred_core::{EnvError, GroundAtom, ObjectId, Split, State, Task};

use super::{BLOCK_WIDTHS, Cover, Layout, TARGET_WIDTH, Variant, WORKSPACE_X, WORKSPACE_Z};
use crate::envs::set_feat;
use crate::rng::Rng;

/// Draws per object before a whole state is redrawn. The paper's counts never come close; for
/// twice the test counts (6 blocks and 6 targets) about one state in 700 fits the spacing
/// rules, so the generator redraws whole states, which conditions the reference's process on
/// everything fitting.
const TRIES_PER_OBJECT: usize = 100;
const STATE_RESTARTS: usize = 100_000;

pub fn generate(env: &Cover, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
    let (counts, weights) = env.base.common.counts(split);
    let covers = env.base.goal_pred("Covers");
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let k = counts[rng.weighted(weights)];
        let objects = env.objects(k);
        let state = State::zeros(env.base.types.clone(), objects);
        let init = initial_state(env, state, rng)?;
        let l = Layout::of(&init);
        let goal = goal_for(i, &l.blocks, &l.targets, covers);
        out.push(Task { init, goal });
    }
    Ok(out)
}

/// The three goals, cycled by task index: {Covers(b0, t0)}, {Covers(b1, t1)}, both.
pub fn goal_for(
    index: usize,
    blocks: &[ObjectId],
    targets: &[ObjectId],
    covers: vispred_core::PredicateId,
) -> Vec<GroundAtom> {
    let pair = |j: usize| GroundAtom::new(covers, &[blocks[j], targets[j]]);
    if blocks.len() < 2 || targets.len() < 2 {
        return vec![pair(0)];
    }
    match index % 3 {
        0 => vec![pair(0)],
        1 => vec![pair(1)],
        _ => vec![pair(0), pair(1)],
    }
}

fn initial_state(env: &Cover, mut state: State, rng: &mut Rng) -> Result<State, EnvError> {
    let l = Layout::of(&state);
    // Heaviness is drawn before the positions, once per task.
    let heavy: Vec<bool> = match env.variant {
        Variant::Heavy => l.blocks.iter().map(|_| rng.bernoulli(env.extra.heavy_prob)).collect(),
        Variant::Cover => vec![false; l.blocks.len()],
    };
    let block_widths: Vec<f64> = (0..l.blocks.len()).map(|i| BLOCK_WIDTHS[i % BLOCK_WIDTHS.len()]).collect();
    let poses =
        (0..STATE_RESTARTS).find_map(|_| sample_poses(&block_widths, l.targets.len(), rng)).ok_or_else(|| {
            EnvError::Config(format!(
                "cannot place {} blocks and {} targets on the line with the reference's spacing rules",
                l.blocks.len(),
                l.targets.len()
            ))
        })?;
    for (i, &b) in l.blocks.iter().enumerate() {
        set_feat(&mut state, b, "is_block", 1.0);
        set_feat(&mut state, b, "is_target", 0.0);
        set_feat(&mut state, b, "width", block_widths[i]);
        set_feat(&mut state, b, "pose_y_norm", poses[i]);
        set_feat(&mut state, b, "grasp", -1.0);
        if env.variant == Variant::Heavy {
            set_feat(&mut state, b, "is_heavy", if heavy[i] { 1.0 } else { 0.0 });
        }
    }
    for (i, &t) in l.targets.iter().enumerate() {
        set_feat(&mut state, t, "is_target", 1.0);
        set_feat(&mut state, t, "width", TARGET_WIDTH);
        set_feat(&mut state, t, "pose_y_norm", poses[l.blocks.len() + i]);
    }
    set_feat(&mut state, l.robot, "pose_y_norm", 0.5);
    set_feat(&mut state, l.robot, "pose_x", WORKSPACE_X);
    set_feat(&mut state, l.robot, "pose_z", WORKSPACE_Z);
    set_feat(&mut state, l.robot, "fingers", 1.0);
    if rng.bernoulli(env.extra.initial_holding_prob) {
        let b = l.blocks[rng.below(l.blocks.len())];
        let u = state.get(b, "pose_y_norm").unwrap_or(0.5);
        set_feat(&mut state, l.robot, "pose_y_norm", u);
        set_feat(&mut state, l.robot, "fingers", 0.0);
        set_feat(&mut state, b, "grasp", 0.0);
    }
    Ok(state)
}

/// Block poses in index order, each clear of the blocks before it by half their widths; then
/// target poses clear of every object before them by 1.5 times the widths (so targets start
/// uncovered and away from blocks). `None` when some object does not fit.
fn sample_poses(block_widths: &[f64], n_targets: usize, rng: &mut Rng) -> Option<Vec<f64>> {
    let mut placed: Vec<(f64, f64)> = Vec::with_capacity(block_widths.len() + n_targets);
    let widths = block_widths.iter().map(|&w| (w, 0.5)).chain((0..n_targets).map(|_| (TARGET_WIDTH, 1.5)));
    for (w, gap) in widths {
        let pose = (0..TRIES_PER_OBJECT)
            .map(|_| rng.uniform(w / 2.0, 1.0 - w / 2.0))
            .find(|&p| placed.iter().all(|&(q, wq)| (p - q).abs() > (w + wq) * gap))?;
        placed.push((pose, w));
    }
    Some(placed.into_iter().map(|(p, _)| p).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampled_poses_keep_the_spacing_rules() {
        let mut rng = Rng::new(5);
        for _ in 0..200 {
            let Some(p) = sample_poses(&[0.06, 0.06, 0.06], 3, &mut rng) else { continue };
            for i in 0..3 {
                for j in 0..3 {
                    if i != j {
                        assert!((p[i] - p[j]).abs() > 0.06);
                    }
                    assert!((p[i] - p[3 + j]).abs() > 1.5 * 0.08);
                }
            }
            assert!(p.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }
}
