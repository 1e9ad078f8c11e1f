//! Fitted Q-iteration, as MAPLE runs it once per cycle: every transition of the replay buffer
//! gets the target `r` (terminal) or `r + γ · max Q(s', g, o')` over a few next options drawn
//! from those available in `s'`, with the previous cycle's network; a freshly initialised
//! network is then fit to the targets. Nothing here knows about environments: a transition is
//! already encoded.

use std::collections::VecDeque;
use std::sync::Arc;

use vispred_core::rng::Rng;

use super::mlp::{FitConfig, Input, Mlp};

/// One encoded step: `option` taken in `dense` towards goal `goal`.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub dense: Arc<Vec<f64>>,
    /// The goal's hot index; `None` for a goal outside the training goals.
    pub goal: Option<usize>,
    /// The option's index (in the encoder's option list).
    pub option: usize,
    pub next_dense: Arc<Vec<f64>>,
    /// The options available in the next state.
    pub next_options: Arc<Vec<usize>>,
    pub reward: f64,
    pub terminal: bool,
}

/// A network read as a Q-function: its hot inputs are the goals, then the options from
/// `option_offset` on (the number of goals).
#[derive(Clone, Copy)]
pub struct QNet<'a> {
    pub net: &'a Mlp,
    pub option_offset: usize,
}

impl QNet<'_> {
    /// Q of every option in `options`, in order: one dense pass, one column per option.
    pub fn values(&self, dense: &[f64], goal: Option<usize>, options: &[usize]) -> Vec<f64> {
        let mut shared = self.net.dense_part(dense);
        if let Some(g) = goal {
            self.net.add_hot(&mut shared, g);
        }
        options
            .iter()
            .map(|&o| {
                let mut pre = shared.clone();
                self.net.add_hot(&mut pre, self.option_offset + o);
                self.net.finish(&pre)
            })
            .collect()
    }

    /// The option of highest Q (the first of equals).
    pub fn best(&self, dense: &[f64], goal: Option<usize>, options: &[usize]) -> usize {
        let values = self.values(dense, goal, options);
        let mut best = 0;
        for (i, v) in values.iter().enumerate() {
            if *v > values[best] {
                best = i;
            }
        }
        options[best]
    }

    /// The hot inputs of (goal, option).
    pub fn hot(&self, goal: Option<usize>, option: usize) -> Vec<usize> {
        goal.into_iter().chain(std::iter::once(self.option_offset + option)).collect()
    }
}

/// How a target looks one step ahead: `reward + discount · max Q(next, o)` over up to
/// `lookahead` options `o` sampled from the next state's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookahead {
    pub discount: f64,
    pub lookahead: usize,
}

/// The targets of `buffer` under `previous` (none before the first fit: every value is 0).
pub fn targets(
    previous: Option<&QNet<'_>>,
    buffer: &VecDeque<Transition>,
    ahead: Lookahead,
    rng: &mut Rng,
) -> Vec<f64> {
    let Lookahead { discount, lookahead } = ahead;
    buffer
        .iter()
        .map(|t| {
            let next = match previous {
                Some(q) if !t.terminal && !t.next_options.is_empty() => {
                    let sampled = sample(&t.next_options, lookahead, rng);
                    q.values(&t.next_dense, t.goal, &sampled).into_iter().fold(f64::NEG_INFINITY, f64::max)
                }
                _ => 0.0,
            };
            t.reward + discount * next
        })
        .collect()
}

/// Up to `k` distinct options drawn uniformly from `options`.
fn sample(options: &[usize], k: usize, rng: &mut Rng) -> Vec<usize> {
    if options.len() <= k {
        return options.to_vec();
    }
    let mut pool = options.to_vec();
    for i in 0..k {
        let j = i + rng.below(pool.len() - i);
        pool.swap(i, j);
    }
    pool.truncate(k);
    pool
}

/// One cycle's fit: `net` (fresh) is fit to the targets of `buffer` under `previous`.
/// Returns the last minibatch loss and the Adam steps taken.
pub fn refit(
    net: &mut Mlp,
    option_offset: usize,
    previous: Option<&QNet<'_>>,
    buffer: &VecDeque<Transition>,
    ahead: Lookahead,
    fit: &FitConfig,
    rng: &mut Rng,
) -> (f64, usize) {
    let ys = targets(previous, buffer, ahead, rng);
    let layout = QNet { net, option_offset };
    let hots: Vec<Vec<usize>> = buffer.iter().map(|t| layout.hot(t.goal, t.option)).collect();
    let inputs: Vec<Input<'_>> = buffer.iter().zip(&hots).map(|(t, h)| Input { dense: &t.dense, hot: h }).collect();
    net.fit(&inputs, &ys, fit)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A corridor of 5 cells; options 0 (left), 1 (right), 2 (stay); reaching cell 4 gives
    /// reward 1 and ends the episode. With γ = 0.8 the optimal Q of moving right from cell c
    /// is 0.8^(3 − c), and moving right is the optimal policy everywhere.
    fn corridor(rng: &mut Rng) -> VecDeque<Transition> {
        let cell = |c: usize| Arc::new((0..5).map(|i| if i == c { 1.0 } else { 0.0 }).collect::<Vec<f64>>());
        let options = Arc::new(vec![0, 1, 2]);
        let mut buffer = VecDeque::new();
        for _ in 0..100 {
            let mut c = rng.below(4);
            for step in 0..30 {
                let option = rng.below(3);
                let next = match option {
                    0 => c.saturating_sub(1),
                    1 => c + 1,
                    _ => c,
                };
                let reward = if next == 4 { 1.0 } else { 0.0 };
                buffer.push_back(Transition {
                    dense: cell(c),
                    goal: Some(0),
                    option,
                    next_dense: cell(next),
                    next_options: options.clone(),
                    reward,
                    terminal: reward > 0.0 || step == 29,
                });
                if reward > 0.0 {
                    break;
                }
                c = next;
            }
        }
        buffer
    }

    #[test]
    fn fitted_q_iteration_finds_the_optimal_policy_of_a_corridor() {
        let mut rng = Rng::new(1);
        let buffer = corridor(&mut rng);
        let fit = FitConfig { learning_rate: 1e-2, batch: 128, max_iters: 800, n_iter_no_change: 800, seed: 4 };
        let mut net: Option<Mlp> = None;
        for cycle in 0..8 {
            let mut fresh = Mlp::new(5, 4, &[32, 32], cycle);
            let previous = net.as_ref().map(|n| QNet { net: n, option_offset: 1 });
            refit(
                &mut fresh,
                1,
                previous.as_ref(),
                &buffer,
                Lookahead { discount: 0.8, lookahead: 5 },
                &FitConfig { seed: cycle, ..fit.clone() },
                &mut rng,
            );
            net = Some(fresh);
        }
        let net = net.unwrap();
        let q = QNet { net: &net, option_offset: 1 };
        for c in 0..4 {
            let dense: Vec<f64> = (0..5).map(|i| if i == c { 1.0 } else { 0.0 }).collect();
            assert_eq!(q.best(&dense, Some(0), &[0, 1, 2]), 1, "right from cell {c}");
            let right = q.values(&dense, Some(0), &[1])[0];
            let optimal = 0.8f64.powi(3 - c);
            assert!((right - optimal).abs() < 0.1, "Q(cell {c}, right) = {right}, optimal {optimal}");
        }
    }

    #[test]
    fn terminal_targets_are_the_reward_and_others_look_ahead() {
        let net = Mlp::new(1, 3, &[4], 0);
        let q = QNet { net: &net, option_offset: 1 };
        let t = |terminal| Transition {
            dense: Arc::new(vec![0.5]),
            goal: Some(0),
            option: 0,
            next_dense: Arc::new(vec![1.0]),
            next_options: Arc::new(vec![0, 1]),
            reward: 0.25,
            terminal,
        };
        let buffer: VecDeque<Transition> = [t(true), t(false)].into_iter().collect();
        let mut rng = Rng::new(0);
        let ys = targets(Some(&q), &buffer, Lookahead { discount: 0.8, lookahead: 5 }, &mut rng);
        let best = q.values(&[1.0], Some(0), &[0, 1]).into_iter().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(ys, vec![0.25, 0.25 + 0.8 * best]);
        // Before the first fit, every value is 0.
        assert_eq!(targets(None, &buffer, Lookahead { discount: 0.8, lookahead: 5 }, &mut rng), vec![0.25, 0.25]);
    }
}
