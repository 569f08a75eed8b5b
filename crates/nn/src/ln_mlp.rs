//! The network of `mrl`'s goal-conditioned agents (`FCBody` with `nn.LayerNorm` and
//! GELU, then a linear head): every hidden layer is Linear, LayerNorm, GELU; the last
//! layer is Linear with an output activation (identity for a critic, tanh for an
//! actor). Forward and backward passes over a preallocated workspace, like
//! [`super::Mlp`]; the backward also yields the gradient with respect to the input.
//!
//! Parameters are one flat vector: per hidden layer its weights (`inp x out`) and bias,
//! then the LayerNorm gain and bias (`out` each); then the head's weights and bias.

use super::activation::Activation;
use super::layer_norm::{gelu_with_derivative, layer_norm_backward, layer_norm_forward};
use super::linear::Linear;
use doie_base::rng::Rng;

/// A LayerNorm-GELU perceptron `sizes[0] -> ... -> sizes[L]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LnMlp {
    layers: Vec<Linear>,
    /// Offsets of each hidden layer's LayerNorm gain (its bias follows).
    norms: Vec<usize>,
    output: Activation,
    n_params: usize,
}

/// Buffers of one [`LnMlp`] for batches of up to `cap` rows.
#[derive(Debug, Clone)]
pub struct LnMlpWork {
    cap: usize,
    /// Per hidden layer: the linear output before normalisation.
    z: Vec<Vec<f32>>,
    /// Per hidden layer: the normalised rows (before gain and bias).
    xhat: Vec<Vec<f32>>,
    inv_std: Vec<Vec<f32>>,
    /// Per hidden layer: GELU's derivative at its input (kept from the forward pass).
    dgelu: Vec<Vec<f32>>,
    /// Per hidden layer: the layer's output `gelu(layer_norm(z))`.
    h: Vec<Vec<f32>>,
    out: Vec<f32>,
    da: Vec<f32>,
    db: Vec<f32>,
}

impl LnMlpWork {
    /// Batch capacity.
    pub fn capacity(&self) -> usize {
        self.cap
    }
}

impl LnMlp {
    /// A network with the given widths (at least one hidden layer) and the head's
    /// activation.
    pub fn new(sizes: &[usize], output: Activation) -> Self {
        assert!(sizes.len() >= 3, "an LnMlp needs a hidden layer");
        assert!(sizes.iter().all(|&s| s > 0), "widths must be positive");
        let (mut layers, mut norms, mut off) = (Vec::new(), Vec::new(), 0);
        for (i, w) in sizes.windows(2).enumerate() {
            let l = Linear::new(w[0], w[1], off);
            off += l.n_params();
            layers.push(l);
            if i + 2 < sizes.len() {
                norms.push(off);
                off += 2 * w[1];
            }
        }
        LnMlp {
            layers,
            norms,
            output,
            n_params: off,
        }
    }

    /// The linear layers.
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// Parameter count.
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

    /// `mrl`'s initialisation: orthogonal weights (the head's times `head_scale`), zero
    /// biases, LayerNorm gains 1 and biases 0.
    pub fn init(&self, rng: &mut Rng, head_scale: f32, params: &mut [f32]) {
        let nl = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            let scale = if i + 1 == nl { head_scale } else { 1.0 };
            super::init::orthogonal_zero_bias(rng, l, params, scale);
        }
        for (&g, l) in self.norms.iter().zip(&self.layers) {
            params[g..g + l.out].fill(1.0);
            params[g + l.out..g + 2 * l.out].fill(0.0);
        }
    }

    /// A workspace for up to `cap` rows.
    pub fn work(&self, cap: usize) -> LnMlpWork {
        let cap = cap.max(1);
        let hidden = &self.layers[..self.layers.len() - 1];
        let per = |f: &dyn Fn(&Linear) -> usize| -> Vec<Vec<f32>> {
            hidden.iter().map(|l| vec![0.0; cap * f(l)]).collect()
        };
        let widest = self
            .layers
            .iter()
            .map(|l| l.inp.max(l.out))
            .max()
            .unwrap_or(1);
        LnMlpWork {
            cap,
            z: per(&|l| l.out),
            xhat: per(&|l| l.out),
            inv_std: per(&|_| 1),
            dgelu: per(&|l| l.out),
            h: per(&|l| l.out),
            out: vec![0.0; cap * self.out_dim()],
            da: vec![0.0; cap * widest],
            db: vec![0.0; cap * widest],
        }
    }

    /// Forward pass of `n <= cap` rows; returns the `n x out_dim` outputs.
    pub fn forward<'w>(
        &self,
        params: &[f32],
        x: &[f32],
        n: usize,
        w: &'w mut LnMlpWork,
    ) -> &'w [f32] {
        assert!(n <= w.cap, "batch {n} exceeds workspace capacity {}", w.cap);
        let nh = self.norms.len();
        for l in 0..nh {
            let layer = &self.layers[l];
            let d = layer.out;
            let (before, after) = w.h.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                x
            } else {
                &before[l - 1][..n * layer.inp]
            };
            let z = &mut w.z[l][..n * d];
            layer.forward(params, input, n, z);
            let g = self.norms[l];
            let out = &mut after[0][..n * d];
            layer_norm_forward(
                z,
                n,
                d,
                &params[g..g + d],
                &params[g + d..g + 2 * d],
                out,
                &mut w.xhat[l][..n * d],
                &mut w.inv_std[l][..n],
            );
            let dgelu = &mut w.dgelu[l][..n * d];
            super::simd::vectorized(
                #[inline(always)]
                || {
                    for (v, dg) in out.iter_mut().zip(dgelu.iter_mut()) {
                        (*v, *dg) = gelu_with_derivative(*v);
                    }
                },
            );
        }
        let head = &self.layers[nh];
        let input = &w.h[nh - 1][..n * head.inp];
        let out = &mut w.out[..n * head.out];
        head.forward_act(params, input, n, out, self.output);
        &w.out[..n * head.out]
    }

    /// Backward pass after [`LnMlp::forward`] on the same `x`, `n` and workspace: from
    /// `d_out` (`n x out_dim`), overwrites `grads` with `dL/dparams` and writes `dL/dx`
    /// into `d_input` when given.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        n: usize,
        w: &mut LnMlpWork,
        d_out: &[f32],
        grads: &mut [f32],
        d_input: Option<&mut [f32]>,
    ) {
        assert!(n <= w.cap);
        let nh = self.norms.len();
        let head = &self.layers[nh];
        {
            let y = &w.out[..n * head.out];
            let da = &mut w.da[..n * head.out];
            for ((d, &g), &yy) in da.iter_mut().zip(&d_out[..n * head.out]).zip(y) {
                *d = g * self.output.derivative_from_output(yy);
            }
        }
        let dh = &mut w.db[..n * head.inp];
        head.backward(
            params,
            &w.h[nh - 1][..n * head.inp],
            &w.da[..n * head.out],
            n,
            grads,
            Some(dh),
        );
        let mut d_input = d_input;
        for l in (0..nh).rev() {
            let layer = &self.layers[l];
            let d = layer.out;
            // Through GELU: du = dh * gelu'(u), in db.
            for (v, &g) in w.db[..n * d].iter_mut().zip(&w.dgelu[l][..n * d]) {
                *v *= g;
            }
            let gi = self.norms[l];
            let (dgain, rest) = grads[gi..].split_at_mut(d);
            let dbias = &mut rest[..d];
            dgain.fill(0.0);
            dbias.fill(0.0);
            layer_norm_backward(
                &w.db[..n * d],
                n,
                d,
                &params[gi..gi + d],
                &w.xhat[l][..n * d],
                &w.inv_std[l][..n],
                dgain,
                dbias,
                &mut w.da[..n * d],
            );
            if l == 0 {
                layer.backward(params, x, &w.da[..n * d], n, grads, d_input.take());
            } else {
                let input = &w.h[l - 1][..n * layer.inp];
                layer.backward(
                    params,
                    input,
                    &w.da[..n * d],
                    n,
                    grads,
                    Some(&mut w.db[..n * layer.inp]),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_close, numeric_grad};
    use crate::layer_norm::erf;
    use rand::Rng as _;

    /// An independent f64 forward of the same architecture and layout.
    fn reference(sizes: &[usize], tanh: bool, p: &[f64], x: &[f64], n: usize) -> Vec<f64> {
        let mut h = x.to_vec();
        let mut off = 0;
        let nl = sizes.len() - 1;
        for l in 0..nl {
            let (i, o) = (sizes[l], sizes[l + 1]);
            let mut y = vec![0.0; n * o];
            for r in 0..n {
                for c in 0..o {
                    let mut s = p[off + i * o + c];
                    for k in 0..i {
                        s += h[r * i + k] * p[off + k * o + c];
                    }
                    y[r * o + c] = s;
                }
            }
            off += i * o + o;
            if l + 1 < nl {
                for r in 0..n {
                    let row = &mut y[r * o..(r + 1) * o];
                    let m = row.iter().sum::<f64>() / o as f64;
                    let v = row.iter().map(|a| (a - m).powi(2)).sum::<f64>() / o as f64;
                    for (c, a) in row.iter_mut().enumerate() {
                        let t = p[off + c] * (*a - m) / (v + 1e-5).sqrt() + p[off + o + c];
                        *a = 0.5 * t * (1.0 + erf(t / std::f64::consts::SQRT_2));
                    }
                }
                off += 2 * o;
            } else if tanh {
                y.iter_mut().for_each(|a| *a = a.tanh());
            }
            h = y;
        }
        h
    }

    fn check(tanh: bool) {
        let sizes = [3, 5, 4, 2];
        let act = if tanh {
            Activation::Tanh
        } else {
            Activation::Identity
        };
        let net = LnMlp::new(&sizes, act);
        let mut rng = doie_base::rng::stream(7, "ln-mlp-test");
        let n = 3;
        let mut p = vec![0.0f32; net.n_params()];
        net.init(&mut rng, 0.5, &mut p);
        // Perturb the gains and biases so every parameter matters.
        for v in p.iter_mut() {
            *v += rng.gen_range(-0.3..0.3);
        }
        let x: Vec<f32> = (0..n * 3).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let u: Vec<f32> = (0..n * 2).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut w = net.work(n + 1);
        let y = net.forward(&p, &x, n, &mut w).to_vec();
        let c = |v: &[f32]| v.iter().map(|&a| f64::from(a)).collect::<Vec<f64>>();
        let (p64, x64, u64_) = (c(&p), c(&x), c(&u));
        for (a, b) in y.iter().zip(reference(&sizes, tanh, &p64, &x64, n)) {
            assert!((f64::from(*a) - b).abs() < 1e-5, "{a} vs {b}");
        }
        let mut g = vec![0.0f32; net.n_params()];
        let mut dx = vec![0.0f32; n * 3];
        net.backward(&p, &x, n, &mut w, &u, &mut g, Some(&mut dx));
        let loss = |pp: &[f64], xx: &[f64]| -> f64 {
            reference(&sizes, tanh, pp, xx, n)
                .iter()
                .zip(&u64_)
                .map(|(a, b)| a * b)
                .sum()
        };
        assert_close(
            &g,
            &numeric_grad(&p64, 1e-6, |pp| loss(pp, &x64)),
            2e-3,
            2e-5,
        )
        .unwrap();
        assert_close(
            &dx,
            &numeric_grad(&x64, 1e-6, |xx| loss(&p64, xx)),
            2e-3,
            2e-5,
        )
        .unwrap();
    }

    #[test]
    fn critic_gradients_match_finite_differences() {
        check(false);
    }

    #[test]
    fn actor_gradients_match_finite_differences() {
        check(true);
    }
}
