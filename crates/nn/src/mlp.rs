//! Multilayer perceptrons with explicit forward and backward passes and dropout, over
//! preallocated workspaces. The activations live in [`super::activation`];
//! [`Activation`] is re-exported here.

use rand::RngCore as _;

pub use super::activation::Activation;
use super::linear::Linear;
use doie_base::rng::Rng;

/// Inverted dropout: in training, each unit is zeroed with probability `p` and the
/// survivors are scaled by `1 / (1 - p)` (PyTorch's `nn.Dropout`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dropout {
    /// Drop probability in `[0, 1)`.
    pub p: f32,
}

impl Dropout {
    /// Writes a fresh mask of multipliers (`0` or `1 / (1 - p)`) into `mask`.
    ///
    /// Each unit uses 16 random bits (drop iff `bits < round(p * 65536)`), so `p` is
    /// resolved to 1/65536.
    pub fn sample_mask(&self, rng: &mut Rng, mask: &mut [f32]) {
        let thr = (f64::from(self.p) * 65536.0).round() as u32;
        let keep = 1.0 / (1.0 - self.p);
        let mut chunks = mask.chunks_exact_mut(4);
        for c in &mut chunks {
            let w = rng.next_u64();
            for (i, m) in c.iter_mut().enumerate() {
                let bits = ((w >> (16 * i)) & 0xffff) as u32;
                *m = if bits < thr { 0.0 } else { keep };
            }
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            let w = rng.next_u64();
            for (i, m) in rest.iter_mut().enumerate() {
                let bits = ((w >> (16 * i)) & 0xffff) as u32;
                *m = if bits < thr { 0.0 } else { keep };
            }
        }
    }
}

/// A multilayer perceptron `sizes[0] -> sizes[1] -> ... -> sizes[L]`: `L` linear
/// layers, the hidden activation after every layer but the last, the output
/// activation after the last, and optional dropout after a hidden layer (applied
/// after its activation, which for ReLU equals dropout before it).
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    layers: Vec<Linear>,
    hidden: Activation,
    output: Activation,
    dropout: Vec<Option<Dropout>>,
    n_params: usize,
}

/// Preallocated buffers of one [`Mlp`] for batches of up to `cap` rows: every
/// layer's (post-activation) output, dropout masks, and two backward scratch
/// buffers.
#[derive(Debug, Clone)]
pub struct MlpWork {
    cap: usize,
    acts: Vec<Vec<f32>>,
    masks: Vec<Vec<f32>>,
    dropped: Vec<bool>,
    da: Vec<f32>,
    db: Vec<f32>,
}

impl MlpWork {
    /// Batch capacity.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// The output of layer `l` (post-activation, with dropout if it was applied),
    /// `cap * width` values of which the first `n * width` are the last forward's.
    pub fn layer_output(&self, l: usize) -> &[f32] {
        &self.acts[l]
    }

    /// The dropout mask multipliers of hidden layer `l` used by the last forward
    /// (empty when that layer has no dropout).
    pub fn mask(&self, l: usize) -> &[f32] {
        &self.masks[l]
    }
}

impl Mlp {
    /// A network with the given layer sizes (at least two) and activations; parameters
    /// are laid out layer by layer from offset 0.
    pub fn new(sizes: &[usize], hidden: Activation, output: Activation) -> Self {
        assert!(
            sizes.len() >= 2,
            "an MLP needs at least an input and an output size"
        );
        assert!(sizes.iter().all(|&s| s > 0), "MLP sizes must be positive");
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for w in sizes.windows(2) {
            let l = Linear::new(w[0], w[1], off);
            off += l.n_params();
            layers.push(l);
        }
        let nl = layers.len();
        Mlp {
            layers,
            hidden,
            output,
            dropout: vec![None; nl],
            n_params: off,
        }
    }

    /// Adds dropout with probability `p` after hidden layer `layer` (not the last).
    pub fn with_dropout(mut self, layer: usize, p: f32) -> Self {
        assert!(
            layer + 1 < self.layers.len(),
            "dropout only after hidden layers"
        );
        assert!(
            (0.0..1.0).contains(&p),
            "dropout probability must be in [0, 1)"
        );
        self.dropout[layer] = if p > 0.0 { Some(Dropout { p }) } else { None };
        self
    }

    /// The linear layers.
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// Total number of parameters.
    pub fn n_params(&self) -> usize {
        self.n_params
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.layers[0].inp
    }

    /// Output width.
    pub fn out_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].out
    }

    /// A workspace for batches of up to `cap` rows.
    pub fn work(&self, cap: usize) -> MlpWork {
        let cap = cap.max(1);
        let widest = self
            .layers
            .iter()
            .map(|l| l.inp.max(l.out))
            .max()
            .unwrap_or(1);
        MlpWork {
            cap,
            acts: self.layers.iter().map(|l| vec![0.0; cap * l.out]).collect(),
            masks: self
                .layers
                .iter()
                .zip(&self.dropout)
                .map(|(l, d)| {
                    if d.is_some() {
                        vec![0.0; cap * l.out]
                    } else {
                        Vec::new()
                    }
                })
                .collect(),
            dropped: vec![false; self.layers.len()],
            da: vec![0.0; cap * widest],
            db: vec![0.0; cap * widest],
        }
    }

    /// Forward pass of `n <= work.capacity()` rows `x` (`n x in_dim`); returns the
    /// output (`n x out_dim`). Dropout is applied (with fresh masks from `rng`) only
    /// when `rng` is given.
    pub fn forward<'w>(
        &self,
        params: &[f32],
        x: &[f32],
        n: usize,
        work: &'w mut MlpWork,
        mut rng: Option<&mut Rng>,
    ) -> &'w [f32] {
        assert!(
            n <= work.cap,
            "batch {n} exceeds workspace capacity {}",
            work.cap
        );
        assert!(params.len() >= self.n_params);
        let nl = self.layers.len();
        for l in 0..nl {
            let layer = &self.layers[l];
            let (before, after) = work.acts.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                x
            } else {
                &before[l - 1][..n * layer.inp]
            };
            let out = &mut after[0][..n * layer.out];
            let act = if l + 1 == nl {
                self.output
            } else {
                self.hidden
            };
            layer.forward_act(params, input, n, out, act);
            work.dropped[l] = false;
            if let (Some(d), Some(r)) = (self.dropout[l], rng.as_deref_mut()) {
                let mask = &mut work.masks[l][..n * layer.out];
                d.sample_mask(r, mask);
                for (v, &m) in out.iter_mut().zip(mask.iter()) {
                    *v *= m;
                }
                work.dropped[l] = true;
            }
        }
        &work.acts[nl - 1][..n * self.out_dim()]
    }

    /// Backward pass after [`Mlp::forward`] on the same `x`, `n` and workspace:
    /// given `d_out = dL/d(output)` (`n x out_dim`), overwrites `grads` (length
    /// [`Mlp::n_params`]) with `dL/dparams` and, when `d_input` is given, writes
    /// `dL/dx` (`n x in_dim`) into it.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        n: usize,
        work: &mut MlpWork,
        d_out: &[f32],
        grads: &mut [f32],
        mut d_input: Option<&mut [f32]>,
    ) {
        assert!(n <= work.cap);
        let nl = self.layers.len();
        let out_w = self.out_dim();
        {
            let y = &work.acts[nl - 1][..n * out_w];
            let da = &mut work.da[..n * out_w];
            let act = self.output;
            for ((d, &g), &yy) in da.iter_mut().zip(&d_out[..n * out_w]).zip(y) {
                *d = g * act.derivative_from_output(yy);
            }
        }
        for l in (0..nl).rev() {
            let layer = &self.layers[l];
            let input: &[f32] = if l == 0 {
                x
            } else {
                &work.acts[l - 1][..n * layer.inp]
            };
            let delta = &work.da[..n * layer.out];
            if l == 0 {
                layer.backward(params, input, delta, n, grads, d_input.as_deref_mut());
                break;
            }
            let dx = &mut work.db[..n * layer.inp];
            layer.backward(params, input, delta, n, grads, Some(&mut *dx));
            // Through the activation (and dropout) of hidden layer l - 1 (branch-free
            // selects: ReLU masks are unpredictable).
            let h = &work.acts[l - 1][..n * layer.inp];
            let act = self.hidden;
            let dropped = work.dropped[l - 1];
            let masks = &work.masks[l - 1];
            super::simd::vectorized(
                #[inline(always)]
                || {
                    match (act, dropped) {
                        (Activation::Relu, false) => {
                            for (d, &hh) in dx.iter_mut().zip(h) {
                                *d = if hh > 0.0 { *d } else { 0.0 };
                            }
                        }
                        (Activation::Relu, true) => {
                            // h > 0 iff the unit was kept and its pre-activation was positive.
                            let mask = &masks[..n * layer.inp];
                            for ((d, &hh), &m) in dx.iter_mut().zip(h).zip(mask) {
                                *d *= if hh > 0.0 { m } else { 0.0 };
                            }
                        }
                        (_, true) => {
                            let mask = &masks[..n * layer.inp];
                            for ((d, &hh), &m) in dx.iter_mut().zip(h).zip(mask) {
                                *d = if m == 0.0 {
                                    0.0
                                } else {
                                    *d * m * act.derivative_from_output(hh / m)
                                };
                            }
                        }
                        (_, false) => {
                            for (d, &hh) in dx.iter_mut().zip(h) {
                                *d *= act.derivative_from_output(hh);
                            }
                        }
                    }
                },
            );
            std::mem::swap(&mut work.da, &mut work.db);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_close, numeric_grad};
    use crate::reference::RefMlp;
    use rand::Rng as _;

    /// The f64 reference forward of the same architecture, with a fixed dropout mask
    /// for hidden layer 0 (multipliers; `None` = no dropout).
    fn reference(net: &Mlp, p: &[f64], x: &[f64], n: usize, mask0: Option<&[f32]>) -> Vec<f64> {
        let sizes: Vec<usize> = std::iter::once(net.in_dim())
            .chain(net.layers().iter().map(|l| l.out))
            .collect();
        let r = RefMlp {
            sizes: &sizes,
            hidden: net.hidden,
            output: net.output,
        };
        r.forward(p, x, n, mask0)
    }

    fn check(net: &Mlp, dropout: bool, seed: u64) {
        let mut rng = doie_base::rng::stream(seed, "mlp-test");
        let n = 4;
        let p: Vec<f32> = (0..net.n_params())
            .map(|_| rng.gen_range(-0.8..0.8))
            .collect();
        let x: Vec<f32> = (0..n * net.in_dim())
            .map(|_| rng.gen_range(-1.0..1.0))
            .collect();
        let u: Vec<f32> = (0..n * net.out_dim())
            .map(|_| rng.gen_range(-1.0..1.0))
            .collect();
        let mut work = net.work(n + 3);
        let mut drng = doie_base::rng::stream(seed, "mlp-dropout");
        let y = net
            .forward(
                &p,
                &x,
                n,
                &mut work,
                if dropout { Some(&mut drng) } else { None },
            )
            .to_vec();
        let mask = if dropout {
            Some(work.mask(0).to_vec())
        } else {
            None
        };
        if let Some(m) = &mask {
            assert!(m.contains(&0.0) && m.iter().any(|&v| v > 1.0));
        }
        let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
        let x64: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let yr = reference(net, &p64, &x64, n, mask.as_deref());
        for (a, b) in y.iter().zip(&yr) {
            assert!((f64::from(*a) - b).abs() < 1e-5, "{a} vs {b}");
        }
        let mut g = vec![0.0f32; net.n_params()];
        let mut dx = vec![0.0f32; n * net.in_dim()];
        net.backward(&p, &x, n, &mut work, &u, &mut g, Some(&mut dx));
        let loss = |pp: &[f64], xx: &[f64]| -> f64 {
            reference(net, pp, xx, n, mask.as_deref())
                .iter()
                .zip(&u)
                .map(|(a, &b)| a * f64::from(b))
                .sum()
        };
        let ng = numeric_grad(&p64, 1e-6, |pp| loss(pp, &x64));
        assert_close(&g, &ng, 1e-3, 1e-5).unwrap();
        let nx = numeric_grad(&x64, 1e-6, |xx| loss(&p64, xx));
        assert_close(&dx, &nx, 1e-3, 1e-5).unwrap();
    }

    #[test]
    fn relu_mlp_gradients_match_finite_differences() {
        let net = Mlp::new(&[3, 6, 5, 2], Activation::Relu, Activation::Identity);
        check(&net, false, 1);
    }

    #[test]
    fn tanh_mlp_gradients_match_finite_differences() {
        let net = Mlp::new(&[3, 5, 4], Activation::Tanh, Activation::Tanh);
        check(&net, false, 2);
    }

    #[test]
    fn dropout_mlp_gradients_match_finite_differences() {
        let net = Mlp::new(&[3, 8, 6], Activation::Relu, Activation::Tanh).with_dropout(0, 0.4);
        check(&net, true, 3);
        let net = Mlp::new(&[3, 8, 6], Activation::Tanh, Activation::Identity).with_dropout(0, 0.3);
        check(&net, true, 4);
    }

    #[test]
    fn dropout_mask_rate_and_scale() {
        let d = Dropout { p: 0.4 };
        let mut rng = doie_base::rng::stream(9, "mask");
        let mut m = vec![0.0f32; 100_003];
        d.sample_mask(&mut rng, &mut m);
        let zeros = m.iter().filter(|&&v| v == 0.0).count() as f64 / m.len() as f64;
        // sd of the rate ~ 0.0015
        assert!((zeros - 0.4).abs() < 0.01, "{zeros}");
        assert!(m.iter().all(|&v| v == 0.0 || (v - 1.0 / 0.6).abs() < 1e-6));
    }
}
