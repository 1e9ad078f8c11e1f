//! A small multilayer perceptron with one output, trained by Adam on mean squared error — what
//! MAPLE's Q-function needs, and nothing more (no tensor crate: the network has a few thousand
//! weights, and a build that stays lean matters more here than generality).
//!
//! Inputs are *dense* values (object features) plus a few *hot* positions (the goal's and the
//! option's one-hot entries). The first layer is stored input-major, so a hot input adds one
//! contiguous column and its gradient touches only that column: evaluating Q for every option
//! of a state costs one dense pass plus one column per option.
//!
//! Dense inputs and targets are standardised with statistics of the training set (the
//! reference's regressor normalises its data too); weights are initialised from a seed, and
//! every loop runs in a fixed order, so the same data and seed give the same weights, bit for
//! bit.

use serde::{Deserialize, Serialize};
use vispred_core::rng::Rng;

/// One input: dense values and the indices (into `0..n_hot`) of the hot entries, which are 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Input<'a> {
    pub dense: &'a [f64],
    pub hot: &'a [usize],
}

/// How a fit runs.
#[derive(Clone, Debug, PartialEq)]
pub struct FitConfig {
    pub learning_rate: f64,
    pub batch: usize,
    /// Most Adam steps.
    pub max_iters: usize,
    /// Stop when the minibatch loss has not improved for this many steps.
    pub n_iter_no_change: usize,
    pub seed: u64,
}

/// The network: layer sizes `[n_dense + n_hot, hidden…, 1]`, ReLU between layers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub n_dense: usize,
    pub n_hot: usize,
    pub hidden: Vec<usize>,
    /// First layer, input-major: `first[i * h1 + o]` is the weight from input `i` to unit `o`.
    first: Vec<f64>,
    /// Later layers, output-major: `layers[l][o * n_in + i]`.
    layers: Vec<Vec<f64>>,
    /// Biases of every layer after the input (the first layer's, the hidden ones', the output's).
    biases: Vec<Vec<f64>>,
    /// Standardisation of the dense inputs (mean, scale) and of the target.
    x_mean: Vec<f64>,
    x_scale: Vec<f64>,
    y_mean: f64,
    y_scale: f64,
}

/// The activations of one forward pass, kept for the backward pass; reused across samples
/// so that a fit allocates nothing per sample.
struct Trace {
    /// Per layer after the input: pre-activations, then activations.
    pre: Vec<Vec<f64>>,
    act: Vec<Vec<f64>>,
    /// The standardised dense input.
    x: Vec<f64>,
    /// Backward buffers, one per layer after the input.
    delta: Vec<Vec<f64>>,
}

impl Trace {
    fn for_net(m: &Mlp) -> Self {
        let sizes: Vec<usize> = m.biases.iter().map(Vec::len).collect();
        Trace {
            pre: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            act: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            x: vec![0.0; m.n_dense],
            delta: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }
}

impl Mlp {
    /// A network with He-uniform weights drawn from `seed` and zero biases, no standardisation.
    pub fn new(n_dense: usize, n_hot: usize, hidden: &[usize], seed: u64) -> Self {
        assert!(!hidden.is_empty(), "at least one hidden layer");
        let mut rng = Rng::new(seed ^ 0x6d6c_705f_696e_6974);
        let n_in = n_dense + n_hot;
        let mut draw = |fan_in: usize, n: usize| -> Vec<f64> {
            let bound = (6.0 / fan_in.max(1) as f64).sqrt();
            (0..n).map(|_| rng.uniform(-bound, bound)).collect()
        };
        let first = draw(n_in, n_in * hidden[0]);
        let mut layers = Vec::new();
        let mut sizes: Vec<usize> = hidden.to_vec();
        sizes.push(1);
        for w in sizes.windows(2) {
            layers.push(draw(w[0], w[0] * w[1]));
        }
        Mlp {
            n_dense,
            n_hot,
            hidden: hidden.to_vec(),
            first,
            layers,
            biases: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            x_mean: vec![0.0; n_dense],
            x_scale: vec![1.0; n_dense],
            y_mean: 0.0,
            y_scale: 1.0,
        }
    }

    /// The number of weights and biases.
    pub fn num_params(&self) -> usize {
        self.first.len()
            + self.layers.iter().map(Vec::len).sum::<usize>()
            + self.biases.iter().map(Vec::len).sum::<usize>()
    }

    /// The first layer's pre-activation for the dense part of an input (bias included): what
    /// every option of a state shares. Add [`Mlp::hot_column`]s, then call [`Mlp::finish`].
    pub fn dense_part(&self, dense: &[f64]) -> Vec<f64> {
        let h1 = self.hidden[0];
        let mut out = self.biases[0].clone();
        for (i, &v) in dense.iter().enumerate() {
            let x = (v - self.x_mean[i]) / self.x_scale[i];
            if x != 0.0 {
                let col = &self.first[i * h1..(i + 1) * h1];
                for (o, w) in out.iter_mut().zip(col) {
                    *o += x * w;
                }
            }
        }
        out
    }

    /// Adds hot input `j`'s column to a first-layer pre-activation.
    pub fn add_hot(&self, pre: &mut [f64], j: usize) {
        let h1 = self.hidden[0];
        let i = self.n_dense + j;
        for (o, w) in pre.iter_mut().zip(&self.first[i * h1..(i + 1) * h1]) {
            *o += w;
        }
    }

    /// The output (in target units) from a first-layer pre-activation.
    pub fn finish(&self, pre: &[f64]) -> f64 {
        let mut a: Vec<f64> = pre.iter().map(|&x| x.max(0.0)).collect();
        for (l, w) in self.layers.iter().enumerate() {
            let n_out = self.biases[l + 1].len();
            let n_in = a.len();
            let last = l + 1 == self.layers.len();
            let next: Vec<f64> = (0..n_out)
                .map(|o| {
                    let z = self.biases[l + 1][o] + dot(&w[o * n_in..(o + 1) * n_in], &a);
                    if last { z } else { z.max(0.0) }
                })
                .collect();
            a = next;
        }
        a[0] * self.y_scale + self.y_mean
    }

    /// The output for one input.
    pub fn predict(&self, input: &Input<'_>) -> f64 {
        let mut pre = self.dense_part(input.dense);
        for &j in input.hot {
            self.add_hot(&mut pre, j);
        }
        self.finish(&pre)
    }

    fn forward(&self, input: &Input<'_>, t: &mut Trace) {
        for (i, (x, v)) in t.x.iter_mut().zip(input.dense).enumerate() {
            *x = (v - self.x_mean[i]) / self.x_scale[i];
        }
        let h1 = self.hidden[0];
        let pre0 = &mut t.pre[0];
        pre0.copy_from_slice(&self.biases[0]);
        for (i, &xi) in t.x.iter().enumerate() {
            if xi != 0.0 {
                axpy(pre0, xi, &self.first[i * h1..(i + 1) * h1]);
            }
        }
        for &j in input.hot {
            let i = self.n_dense + j;
            axpy(pre0, 1.0, &self.first[i * h1..(i + 1) * h1]);
        }
        relu(&t.pre[0], &mut t.act[0]);
        let n_layers = self.layers.len();
        for (l, w) in self.layers.iter().enumerate() {
            let (before, after) = t.act.split_at_mut(l + 1);
            let a = &before[l];
            let n_in = a.len();
            let z = &mut t.pre[l + 1];
            for (o, zo) in z.iter_mut().enumerate() {
                *zo = self.biases[l + 1][o] + dot(&w[o * n_in..(o + 1) * n_in], a);
            }
            if l + 1 == n_layers {
                after[0].copy_from_slice(z);
            } else {
                relu(z, &mut after[0]);
            }
        }
    }

    /// Adds to `grad` the gradient of ½(out − y)² for one input, with `y` standardised;
    /// returns the squared error.
    fn backward(&self, input: &Input<'_>, y: f64, grad: &mut Grad, t: &mut Trace) -> f64 {
        self.forward(input, t);
        let n_layers = self.layers.len();
        let out = t.act[n_layers][0];
        t.delta[n_layers][0] = out - y;
        for l in (0..n_layers).rev() {
            let (lower, upper) = t.delta.split_at_mut(l + 1);
            let delta = &upper[0];
            let back = &mut lower[l];
            let a_in = &t.act[l];
            let n_in = a_in.len();
            let w = &self.layers[l];
            back.iter_mut().for_each(|b| *b = 0.0);
            for (o, &d) in delta.iter().enumerate() {
                grad.biases[l + 1][o] += d;
                axpy(&mut grad.layers[l][o * n_in..(o + 1) * n_in], d, a_in);
                axpy(back, d, &w[o * n_in..(o + 1) * n_in]);
            }
            for (b, z) in back.iter_mut().zip(&t.pre[l]) {
                if *z <= 0.0 {
                    *b = 0.0;
                }
            }
        }
        let h1 = self.hidden[0];
        let delta = &t.delta[0];
        for (g, d) in grad.biases[0].iter_mut().zip(delta) {
            *g += d;
        }
        for (i, &xi) in t.x.iter().enumerate() {
            if xi != 0.0 {
                axpy(&mut grad.first[i * h1..(i + 1) * h1], xi, delta);
            }
        }
        for &j in input.hot {
            let i = self.n_dense + j;
            axpy(&mut grad.first[i * h1..(i + 1) * h1], 1.0, delta);
        }
        (out - y) * (out - y)
    }

    /// Fits the network, re-initialised from `cfg.seed`, to `(inputs, targets)` by minibatch
    /// Adam; returns the last minibatch's mean squared error (standardised units) and the
    /// steps taken.
    pub fn fit(&mut self, inputs: &[Input<'_>], targets: &[f64], cfg: &FitConfig) -> (f64, usize) {
        assert_eq!(inputs.len(), targets.len());
        *self = Mlp::new(self.n_dense, self.n_hot, &self.hidden.clone(), cfg.seed);
        if inputs.is_empty() {
            return (0.0, 0);
        }
        self.standardise(inputs, targets);
        let ys: Vec<f64> = targets.iter().map(|y| (y - self.y_mean) / self.y_scale).collect();
        let mut rng = Rng::new(cfg.seed ^ 0x6669_745f_6261_7463);
        let mut adam = Adam::new(self, cfg.learning_rate);
        let mut order: Vec<usize> = (0..inputs.len()).collect();
        let mut at = order.len();
        let batch = cfg.batch.clamp(1, inputs.len());
        let (mut best, mut since_best, mut last) = (f64::INFINITY, 0, 0.0);
        let mut steps = 0;
        let mut trace = Trace::for_net(self);
        let mut grad = Grad::zeros(self);
        while steps < cfg.max_iters {
            grad.clear();
            let mut loss = 0.0;
            for _ in 0..batch {
                if at == order.len() {
                    shuffle(&mut order, &mut rng);
                    at = 0;
                }
                let k = order[at];
                at += 1;
                loss += self.backward(&inputs[k], ys[k], &mut grad, &mut trace);
            }
            grad.scale(1.0 / batch as f64);
            adam.step(self, &grad);
            steps += 1;
            last = loss / batch as f64;
            if last < best {
                (best, since_best) = (last, 0);
            } else {
                since_best += 1;
                if since_best >= cfg.n_iter_no_change {
                    break;
                }
            }
        }
        (last, steps)
    }

    fn standardise(&mut self, inputs: &[Input<'_>], targets: &[f64]) {
        let n = inputs.len() as f64;
        for i in 0..self.n_dense {
            let mean = inputs.iter().map(|x| x.dense[i]).sum::<f64>() / n;
            let var = inputs.iter().map(|x| (x.dense[i] - mean).powi(2)).sum::<f64>() / n;
            self.x_mean[i] = mean;
            self.x_scale[i] = if var.sqrt() > 1e-9 { var.sqrt() } else { 1.0 };
        }
        let mean = targets.iter().sum::<f64>() / n;
        let var = targets.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / n;
        self.y_mean = mean;
        self.y_scale = if var.sqrt() > 1e-9 { var.sqrt() } else { 1.0 };
    }
}

/// A dot product with four running sums, so that it vectorises (the order is fixed, so the
/// result is the same on every run).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `y += a · x`.
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

fn relu(z: &[f64], out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(z) {
        *o = v.max(0.0);
    }
}

/// Fisher–Yates with the crate's PRNG.
fn shuffle(v: &mut [usize], rng: &mut Rng) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.below(i + 1));
    }
}

/// A gradient, shaped like the network's parameters.
struct Grad {
    first: Vec<f64>,
    layers: Vec<Vec<f64>>,
    biases: Vec<Vec<f64>>,
}

impl Grad {
    fn zeros(m: &Mlp) -> Self {
        Grad {
            first: vec![0.0; m.first.len()],
            layers: m.layers.iter().map(|l| vec![0.0; l.len()]).collect(),
            biases: m.biases.iter().map(|b| vec![0.0; b.len()]).collect(),
        }
    }

    fn clear(&mut self) {
        for v in self.slices_mut() {
            v.iter_mut().for_each(|g| *g = 0.0);
        }
    }

    fn scale(&mut self, s: f64) {
        for v in self.slices_mut() {
            v.iter_mut().for_each(|g| *g *= s);
        }
    }

    fn slices_mut(&mut self) -> impl Iterator<Item = &mut Vec<f64>> {
        std::iter::once(&mut self.first).chain(self.layers.iter_mut()).chain(self.biases.iter_mut())
    }
}

/// Adam (Kingma and Ba 2015), with PyTorch's defaults β = (0.9, 0.999), ε = 1e-8, no weight
/// decay.
struct Adam {
    lr: f64,
    t: i32,
    m: Grad,
    v: Grad,
}

impl Adam {
    fn new(net: &Mlp, lr: f64) -> Self {
        Adam { lr, t: 0, m: Grad::zeros(net), v: Grad::zeros(net) }
    }

    fn step(&mut self, net: &mut Mlp, grad: &Grad) {
        const B1: f64 = 0.9;
        const B2: f64 = 0.999;
        self.t += 1;
        let (c1, c2) = (1.0 - B1.powi(self.t), 1.0 - B2.powi(self.t));
        let params = std::iter::once(&mut net.first).chain(net.layers.iter_mut()).chain(net.biases.iter_mut());
        let grads = std::iter::once(&grad.first).chain(grad.layers.iter()).chain(grad.biases.iter());
        let ms = self.m.slices_mut();
        let vs = self.v.slices_mut();
        for (((p, g), m), v) in params.zip(grads).zip(ms).zip(vs) {
            for k in 0..p.len() {
                m[k] = B1 * m[k] + (1.0 - B1) * g[k];
                v[k] = B2 * v[k] + (1.0 - B2) * g[k] * g[k];
                p[k] -= self.lr * (m[k] / c1) / ((v[k] / c2).sqrt() + 1e-8);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Mlp {
        fn flat(&self) -> Vec<f64> {
            std::iter::once(&self.first).chain(&self.layers).chain(&self.biases).flatten().copied().collect()
        }

        fn set_flat(&mut self, values: &[f64]) {
            let mut it = values.iter();
            let slices = std::iter::once(&mut self.first).chain(self.layers.iter_mut()).chain(self.biases.iter_mut());
            for v in slices {
                v.iter_mut().for_each(|x| *x = *it.next().expect("as many values as parameters"));
            }
        }
    }

    fn loss(net: &Mlp, input: &Input<'_>, y: f64) -> f64 {
        // In standardised units, as `backward` computes it (no standardisation is set here).
        let out = net.predict(input);
        0.5 * (out - y) * (out - y)
    }

    /// Every parameter's analytic gradient matches a central finite difference.
    #[test]
    fn gradients_match_finite_differences() {
        let mut net = Mlp::new(3, 4, &[5, 4], 11);
        // Non-zero biases, so that ReLUs sit on both sides.
        let mut rng = Rng::new(3);
        for b in net.biases.iter_mut() {
            b.iter_mut().for_each(|x| *x = rng.uniform(-0.3, 0.3));
        }
        let dense = [0.7, -1.2, 0.4];
        let hot = [1, 3];
        let input = Input { dense: &dense, hot: &hot };
        let y = 0.25;
        let mut grad = Grad::zeros(&net);
        net.backward(&input, y, &mut grad, &mut Trace::for_net(&net));
        let analytic: Vec<f64> = std::iter::once(&grad.first)
            .chain(grad.layers.iter())
            .chain(grad.biases.iter())
            .flat_map(|v| v.iter().copied())
            .collect();
        let flat = net.flat();
        let h = 1e-6;
        let mut checked = 0;
        for (k, &a) in analytic.iter().enumerate() {
            let nudged = |d: f64| {
                let mut p = flat.clone();
                p[k] += d;
                let mut n = net.clone();
                n.set_flat(&p);
                loss(&n, &input, y)
            };
            let numeric = (nudged(h) - nudged(-h)) / (2.0 * h);
            assert!((numeric - a).abs() < 1e-6 * (1.0 + a.abs()), "parameter {k}: {a} vs {numeric}");
            if a != 0.0 {
                checked += 1;
            }
        }
        let k = analytic.len();
        assert_eq!(k, net.num_params());
        assert!(checked > net.num_params() / 4, "most gradients are non-zero ({checked})");
    }

    /// Adam fits y = 2·x0 − x1 + 3·[hot 1] to a small error, and the same seed gives the
    /// same weights.
    #[test]
    fn fits_a_function_of_dense_and_hot_inputs_deterministically() {
        let mut rng = Rng::new(5);
        let data: Vec<(Vec<f64>, Vec<usize>, f64)> = (0..400)
            .map(|_| {
                let x = vec![rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
                let hot = vec![rng.below(3)];
                let y = 2.0 * x[0] - x[1] + if hot[0] == 1 { 3.0 } else { 0.0 };
                (x, hot, y)
            })
            .collect();
        let inputs: Vec<Input<'_>> = data.iter().map(|(x, h, _)| Input { dense: x, hot: h }).collect();
        let ys: Vec<f64> = data.iter().map(|d| d.2).collect();
        let cfg = FitConfig { learning_rate: 1e-2, batch: 64, max_iters: 3000, n_iter_no_change: 3000, seed: 9 };
        let mut a = Mlp::new(2, 3, &[32, 32], 0);
        a.fit(&inputs, &ys, &cfg);
        let mse: f64 = inputs.iter().zip(&ys).map(|(x, y)| (a.predict(x) - y).powi(2)).sum::<f64>() / ys.len() as f64;
        assert!(mse < 0.01, "mse {mse}");
        let mut b = Mlp::new(2, 3, &[32, 32], 0);
        b.fit(&inputs, &ys, &cfg);
        assert_eq!(a, b, "the same data and seed give the same weights");
        let mut c = Mlp::new(2, 3, &[32, 32], 0);
        c.fit(&inputs, &ys, &FitConfig { seed: 10, ..cfg });
        assert_ne!(a, c);
    }

    #[test]
    fn the_shared_dense_part_plus_a_column_is_the_full_prediction() {
        let net = Mlp::new(2, 5, &[8, 8], 1);
        let dense = [0.3, -0.9];
        let mut pre = net.dense_part(&dense);
        net.add_hot(&mut pre, 4);
        net.add_hot(&mut pre, 0);
        assert_eq!(net.finish(&pre), net.predict(&Input { dense: &dense, hot: &[4, 0] }));
    }
}
