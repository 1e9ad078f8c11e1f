//! Coffee's task generator (docs/environments.md §5 "Initial states").

use vispred_core::{EnvError, GroundAtom, Split, State, Task};

use super::{
    CUP_COLOURS, Coffee, FINGERS_OPEN, HOME, HOME_TILT, HOME_WRIST, JUG_Z, Layout, PICKABLE_ROT, ROTATED_ROT, TABLE_TOP,
};
use crate::envs::set_feat;
use crate::rng::Rng;

/// The paper's cup region (x, y ranges of cup centres), which fits at most three cups.
const CUP_REGION: ((f64, f64), (f64, f64)) = ((0.4635, 0.8465), (1.2675, 1.32));
/// For more cups, the free table left of the machine, in front of and behind the paper's row.
const WIDE_CUP_REGION: ((f64, f64), (f64, f64)) = ((0.3635, 0.7765), (1.1635, 1.5365));
/// Cups' circles of this radius must not intersect.
const CUP_CLEARANCE_RADIUS: f64 = 0.0635;
const CAPACITY: (f64, f64) = (0.04125, 0.0825);
const TARGET_FRACTION: f64 = 0.75;
const JUG_X: (f64, f64) = (0.96, 1.0);
const JUG_Y: (f64, f64) = (1.2175, 1.2975);
/// The reference tries each cup 10 times before redrawing all cups.
const TRIES_PER_CUP: usize = 10;
const CUP_RESTARTS: usize = 100_000;

pub fn generate(env: &Coffee, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
    let (counts, weights) = env.base.common.counts(split);
    let filled = env.base.goal_pred("CupFilled");
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let k = counts[rng.weighted(weights)];
        let mut init = State::zeros(env.base.types.clone(), env.objects(k));
        let l = Layout::of(&init);
        place_cups(&mut init, &l, rng)?;
        place_jug(&mut init, &l, env.extra.rotated_jug_ratio, rng);
        set_feat(&mut init, l.robot, "x", HOME.0);
        set_feat(&mut init, l.robot, "y", HOME.1);
        set_feat(&mut init, l.robot, "z", HOME.2);
        set_feat(&mut init, l.robot, "tilt", HOME_TILT);
        set_feat(&mut init, l.robot, "wrist", HOME_WRIST);
        set_feat(&mut init, l.robot, "fingers", FINGERS_OPEN);
        let goal = l.cups.iter().map(|&c| GroundAtom::new(filled, &[c])).collect();
        out.push(Task { init, goal });
    }
    Ok(out)
}

fn place_cups(state: &mut State, l: &Layout, rng: &mut Rng) -> Result<(), EnvError> {
    let ((x0, x1), (y0, y1)) = if l.cups.len() <= 3 { CUP_REGION } else { WIDE_CUP_REGION };
    let spots = (0..CUP_RESTARTS)
        .find_map(|_| {
            let mut spots: Vec<(f64, f64)> = Vec::with_capacity(l.cups.len());
            for _ in &l.cups {
                let fits = |&(x, y): &(f64, f64)| {
                    spots.iter().all(|&(ox, oy)| (x - ox).hypot(y - oy) > 2.0 * CUP_CLEARANCE_RADIUS)
                };
                let spot = (0..TRIES_PER_CUP).map(|_| (rng.uniform(x0, x1), rng.uniform(y0, y1))).find(fits)?;
                spots.push(spot);
            }
            Some(spots)
        })
        .ok_or_else(|| EnvError::Config(format!("cannot place {} cups apart on the table", l.cups.len())))?;
    for (&c, (x, y)) in l.cups.iter().zip(spots) {
        let cap = rng.uniform(CAPACITY.0, CAPACITY.1);
        let colour = CUP_COLOURS[rng.below(CUP_COLOURS.len())];
        for (f, v) in [
            ("x", x),
            ("y", y),
            ("z", TABLE_TOP + cap / 2.0),
            ("capacity_liquid", cap),
            ("target_liquid", TARGET_FRACTION * cap),
            ("current_liquid", 0.0),
            ("color_r", colour[0]),
            ("color_g", colour[1]),
            ("color_b", colour[2]),
        ] {
            set_feat(state, c, f, v);
        }
    }
    Ok(())
}

fn place_jug(state: &mut State, l: &Layout, rotated_ratio: f64, rng: &mut Rng) {
    let (x, y) = (rng.uniform(JUG_X.0, JUG_X.1), rng.uniform(JUG_Y.0, JUG_Y.1));
    // The upright rot is drawn either way, so whether a jug is rotated (hidden) does not shift
    // the draws of the next tasks' visible features.
    let rotated = rng.bernoulli(rotated_ratio);
    let upright = rng.uniform(-PICKABLE_ROT, PICKABLE_ROT);
    let rot = if rotated { ROTATED_ROT } else { upright };
    for (f, v) in [("x", x), ("y", y), ("z", JUG_Z), ("rot", rot), ("is_held", 0.0), ("is_filled", 0.0)] {
        set_feat(state, l.jug, f, v);
    }
}
