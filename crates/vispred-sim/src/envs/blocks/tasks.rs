//! Blocks' task generator (docs/environments.md §4 "Initial states" and "Goals").

use vispred_core::{EnvError, GroundAtom, ObjectId, PredicateId, Split, State, Task};

use super::{BlocksWorld, workspace_y};
use crate::envs::piles::{self, Piles, X_LB, X_UB};
use crate::rng::Rng;

/// Each block after the first starts a new pile with this probability.
pub const NEW_PILE_PROB: f64 = 0.2;
/// Draws per pile spot before the partition is redrawn. The reference redraws the spot forever;
/// the paper's counts never need a second partition.
const TRIES_PER_PILE: usize = 1000;
const PARTITION_RESTARTS: usize = 1000;

pub fn generate(env: &BlocksWorld, split: Split, n: usize, rng: &mut Rng) -> Result<Vec<Task>, EnvError> {
    let (counts, weights) = env.base.common.counts(split);
    let (on, on_table) = (env.base.goal_pred("On"), env.base.goal_pred("OnTable"));
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let k = counts[rng.weighted(weights)];
        let mut init = State::zeros(env.base.types.clone(), env.objects(k));
        let p = Piles::of(&init);
        let start = initial_piles(k, &mut init, &p, rng)?;
        let goal = loop {
            let goal = sample_goal(k, &start, &p.blocks, on, on_table, rng);
            // Only a goal equal to the start would hold already, and sample_goal excludes it;
            // the check keeps the reference's rule explicit.
            if !goal.iter().all(|a| goal_atom_holds(&init, a, on)) {
                break goal;
            }
        };
        out.push(Task { init, goal });
    }
    Ok(out)
}

/// Samples the starting piles and their spots into `state`.
fn initial_piles(k: usize, state: &mut State, p: &Piles, rng: &mut Rng) -> Result<Vec<Vec<usize>>, EnvError> {
    let (y_lb, y_ub) = workspace_y(k);
    for _ in 0..PARTITION_RESTARTS {
        let partition = piles::sample_partition(k, NEW_PILE_PROB, usize::MAX, rng);
        let draw = |r: &mut Rng| (r.uniform(X_LB, X_UB), r.uniform(y_lb, y_ub));
        if let Some(xys) = piles::sample_pile_xys(partition.len(), TRIES_PER_PILE, rng, draw) {
            piles::place_piles(state, p, &partition, &xys, rng);
            return Ok(partition);
        }
    }
    Err(EnvError::Config(format!("cannot lay out {k} blocks in piles clear of each other on the table")))
}

/// A different partition as OnTable(bottom) and On(upper, lower) atoms.
fn sample_goal(
    k: usize,
    start: &[Vec<usize>],
    blocks: &[ObjectId],
    on: PredicateId,
    on_table: PredicateId,
    rng: &mut Rng,
) -> Vec<GroundAtom> {
    let goal_piles = loop {
        let g = piles::sample_partition(k, NEW_PILE_PROB, usize::MAX, rng);
        if g != start {
            break g;
        }
    };
    let mut atoms = Vec::new();
    for pile in &goal_piles {
        atoms.push(GroundAtom::new(on_table, &[blocks[pile[0]]]));
        for w in pile.windows(2) {
            atoms.push(GroundAtom::new(on, &[blocks[w[1]], blocks[w[0]]]));
        }
    }
    atoms
}

fn goal_atom_holds(state: &State, a: &GroundAtom, on: PredicateId) -> bool {
    if a.pred == on {
        piles::on(state, a.args.get(0), a.args.get(1))
    } else {
        piles::at_table_height(state, a.args.get(0))
    }
}
