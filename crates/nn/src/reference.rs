//! An independent f64 reference forward pass of a multilayer perceptron: the oracle of
//! the tests of [`super::linear`], [`super::mlp`] and the agents built on them.
//!
//! It lays the parameters out itself from the layer sizes (layer after layer, each
//! layer's `inp x out` row-major weights then its `out` biases), so comparing against
//! it also checks the parameter layout of the code under test.

use super::Activation;

/// The architecture of a reference MLP `sizes[0] -> ... -> sizes[L]`: `hidden` after
/// every layer but the last, `output` after the last.
#[derive(Debug, Clone, Copy)]
pub struct RefMlp<'a> {
    /// Layer widths, input first (at least two).
    pub sizes: &'a [usize],
    /// Activation of the hidden layers.
    pub hidden: Activation,
    /// Activation of the last layer.
    pub output: Activation,
}

impl RefMlp<'_> {
    /// Forward of `n` rows `x` (`n * sizes[0]`) with parameters `p` (from offset 0);
    /// returns `n * sizes[L]` outputs. `mask0`, when given, multiplies the output of
    /// layer 0 after its activation (a fixed dropout mask of a hidden layer 0).
    pub fn forward(&self, p: &[f64], x: &[f64], n: usize, mask0: Option<&[f32]>) -> Vec<f64> {
        let nl = self.sizes.len() - 1;
        assert!(nl >= 1, "a reference MLP needs at least one layer");
        assert!(
            mask0.is_none() || nl >= 2,
            "a mask applies to a hidden layer"
        );
        let mut h = x.to_vec();
        let mut off = 0;
        for l in 0..nl {
            let (i_n, o_n) = (self.sizes[l], self.sizes[l + 1]);
            let act = if l + 1 == nl {
                self.output
            } else {
                self.hidden
            };
            let mut y = vec![0.0; n * o_n];
            for r in 0..n {
                for o in 0..o_n {
                    let mut s = p[off + i_n * o_n + o];
                    for i in 0..i_n {
                        s += h[r * i_n + i] * p[off + i * o_n + o];
                    }
                    s = match act {
                        Activation::Identity => s,
                        Activation::Relu => s.max(0.0),
                        Activation::Tanh => s.tanh(),
                    };
                    if l == 0 {
                        if let Some(m) = mask0 {
                            s *= f64::from(m[r * o_n + o]);
                        }
                    }
                    y[r * o_n + o] = s;
                }
            }
            off += i_n * o_n + o_n;
            h = y;
        }
        h
    }
}
