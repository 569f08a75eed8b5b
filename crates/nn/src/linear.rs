//! The fully connected layer `y = x W + b` over a flat parameter slice.

use super::activation::Activation;
use super::matmul::{matmul, Op};

/// A fully connected layer from `inp` to `out` features, whose parameters live in a
/// network's flat parameter vector at `offset`: first the weights `W` as an
/// `inp x out` row-major matrix (the transpose of PyTorch's `weight`), then the bias
/// (`out` values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Linear {
    /// Input features.
    pub inp: usize,
    /// Output features.
    pub out: usize,
    /// Offset of the weights in the flat parameter vector.
    pub offset: usize,
}

impl Linear {
    /// A layer whose parameters start at `offset`.
    pub fn new(inp: usize, out: usize, offset: usize) -> Self {
        Linear { inp, out, offset }
    }

    /// Number of parameters (`inp * out + out`).
    pub fn n_params(&self) -> usize {
        self.inp * self.out + self.out
    }

    /// The weights (`inp x out`, row-major) inside `params`.
    pub fn weights<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.offset..self.offset + self.inp * self.out]
    }

    /// The bias inside `params`.
    pub fn bias<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        let b = self.offset + self.inp * self.out;
        &params[b..b + self.out]
    }

    /// `y = x W + b` for `n` rows: `x` is `n x inp`, `y` is `n x out`.
    pub fn forward(&self, params: &[f32], x: &[f32], n: usize, y: &mut [f32]) {
        self.forward_act(params, x, n, y, Activation::Identity);
    }

    /// `y = act(x W + b)`, with the bias and the activation fused in one pass.
    pub fn forward_act(&self, params: &[f32], x: &[f32], n: usize, y: &mut [f32], act: Activation) {
        let y = &mut y[..n * self.out];
        matmul(
            n,
            self.out,
            self.inp,
            y,
            false,
            x,
            Op::N,
            self.weights(params),
            Op::N,
        );
        let b = self.bias(params);
        super::simd::vectorized(
            #[inline(always)]
            || {
                for row in y.chunks_exact_mut(self.out) {
                    match act {
                        Activation::Identity => {
                            for (v, &bb) in row.iter_mut().zip(b) {
                                *v += bb;
                            }
                        }
                        Activation::Relu => {
                            for (v, &bb) in row.iter_mut().zip(b) {
                                *v = (*v + bb).max(0.0);
                            }
                        }
                        Activation::Tanh => {
                            for (v, &bb) in row.iter_mut().zip(b) {
                                *v = super::simd::tanh(*v + bb);
                            }
                        }
                    }
                }
            },
        );
    }

    /// Backward pass for `n` rows given `dy = dL/dy` (`n x out`): writes (overwrites)
    /// `dL/dW` and `dL/db` into this layer's slots of `grads` and, when `dx` is given,
    /// `dL/dx = dy W^T` (`n x inp`).
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        dy: &[f32],
        n: usize,
        grads: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        let (inp, out) = (self.inp, self.out);
        let dy = &dy[..n * out];
        let g = &mut grads[self.offset..self.offset + inp * out + out];
        let (gw, gb) = g.split_at_mut(inp * out);
        // dW = x^T dy  (inp x out)
        matmul(inp, out, n, gw, false, x, Op::T, dy, Op::N);
        gb.fill(0.0);
        super::simd::vectorized(
            #[inline(always)]
            || {
                for row in dy.chunks_exact(out) {
                    for (b, &d) in gb.iter_mut().zip(row) {
                        *b += d;
                    }
                }
            },
        );
        if let Some(dx) = dx {
            // dx = dy W^T  (n x inp)
            matmul(
                n,
                inp,
                out,
                dx,
                false,
                dy,
                Op::N,
                self.weights(params),
                Op::T,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_close, numeric_grad};
    use crate::reference::RefMlp;
    use rand::Rng as _;

    /// The layer as a one-layer reference MLP over the parameters from `off` on.
    fn reference(inp: usize, out: usize, off: usize, p: &[f64], x: &[f64], n: usize) -> Vec<f64> {
        let net = RefMlp {
            sizes: &[inp, out],
            hidden: Activation::Identity,
            output: Activation::Identity,
        };
        net.forward(&p[off..], x, n, None)
    }

    #[test]
    fn forward_matches_reference_and_backward_matches_finite_differences() {
        let mut rng = doie_base::rng::stream(1, "test");
        let (inp, out, n, off) = (5, 4, 3, 2);
        let l = Linear::new(inp, out, off);
        let total = off + l.n_params() + 1;
        let p: Vec<f32> = (0..total).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let x: Vec<f32> = (0..n * inp).map(|_| rng.gen_range(-1.0..1.0)).collect();
        // Loss L = sum_j u_j y_j with fixed random u.
        let u: Vec<f32> = (0..n * out).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut y = vec![0.0f32; n * out];
        l.forward(&p, &x, n, &mut y);
        let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
        let x64: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let u64_: Vec<f64> = u.iter().map(|&v| f64::from(v)).collect();
        for (a, b) in y.iter().zip(reference(inp, out, off, &p64, &x64, n)) {
            assert!((f64::from(*a) - b).abs() < 1e-5);
        }
        let mut g = vec![0.0f32; total];
        let mut dx = vec![0.0f32; n * inp];
        l.backward(&p, &x, &u, n, &mut g, Some(&mut dx));
        let loss = |pp: &[f64], xx: &[f64]| -> f64 {
            reference(inp, out, off, pp, xx, n)
                .iter()
                .zip(&u64_)
                .map(|(a, b)| a * b)
                .sum()
        };
        let ng = numeric_grad(&p64, 1e-6, |pp| loss(pp, &x64));
        // Slots outside the layer must stay untouched (zero).
        assert_close(&g, &ng, 1e-4, 1e-6).unwrap();
        let nx = numeric_grad(&x64, 1e-6, |xx| loss(&p64, xx));
        assert_close(&dx, &nx, 1e-4, 1e-6).unwrap();
    }
}
