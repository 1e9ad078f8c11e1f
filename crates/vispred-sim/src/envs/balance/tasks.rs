//! Balance's task generator (docs/environments.md §6 "Initial states").

use vispred_core::{EnvError, GroundAtom, Split, State, Task};

use super::{Balance, Layout};
use crate::envs::piles::{self, Piles, X_LB, X_UB};
use crate::envs::set_feat;
use crate::rng::Rng;

/// Each later block starts the second (and last) pile with this probability.
pub const NEW_PILE_PROB: f64 = 0.4;
pub const MAX_PILES: usize = 2;
/// Pile centres: y on plate1's or plate3's side, 0.1 in from the plate's inner edge.
pub const PLATE1_Y: (f64, f64) = (0.40, 0.55);
pub const PLATE3_Y: (f64, f64) = (0.95, 1.10);
const TRIES_PER_PILE: usize = 1000;

pub fn generate(env: &Balance, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
    let (counts, weights) = env.base.common.counts(split);
    let machine_on = env.base.goal_pred("MachineOn");
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let k = counts[rng.weighted(weights)];
        let mut init = State::zeros(env.base.types.clone(), env.objects(k));
        let p = Piles::of(&init);
        let partition = piles::sample_partition(k, NEW_PILE_PROB, MAX_PILES, rng);
        // Each draw picks a plate with probability 1/2, then a spot on its side.
        let draw = |r: &mut Rng| {
            let x = r.uniform(X_LB, X_UB);
            let (lo, hi) = if r.bernoulli(0.5) { PLATE1_Y } else { PLATE3_Y };
            (x, r.uniform(lo, hi))
        };
        // Two piles always fit: each side is 0.15 wide and the clearance 0.09.
        let xys = piles::sample_pile_xys(partition.len(), TRIES_PER_PILE, rng, draw)
            .ok_or_else(|| EnvError::Config("cannot place two piles apart".to_string()))?;
        piles::place_piles(&mut init, &p, &partition, &xys, rng);
        let l = Layout::of(&init);
        set_feat(&mut init, l.machine, "is_on", 0.0);
        out.push(Task { init, goal: vec![GroundAtom::new(machine_on, &[l.machine])] });
    }
    Ok(out)
}
