//! Neural-network pieces written out by hand over the `gemm` crate's matrix kernels
//! (`doie-nn`, re-exported by the application as `doie::nn`):
//! [`linear::Linear`] layers, activations ([`activation::Activation`]), dropout, the
//! [`mlp::Mlp`] multilayer perceptron with explicit forward and backward passes (the
//! backward also yields the gradient with respect to the network input, for critics),
//! the RBF centroid head of RBFDQN ([`rbf`]), the MSE loss, the RMSprop and Adam
//! optimisers with PyTorch's semantics ([`optim`]), Polyak averaging, the release's
//! initialisations ([`init`]), finite-difference gradient checks ([`gradcheck`]), and
//! run-time selected AVX2 code for the crate's own elementwise loops ([`simd`]).
//!
//! Every network keeps its parameters in one flat `Vec<f32>` (layer after layer, each
//! layer's weights then its bias), so optimisers, Polyak averaging and checkpoints work
//! on plain slices. Matrices are row-major; a batch of `n` inputs of width `d` is one
//! slice of `n * d` values. Workspaces are preallocated for a batch capacity, so the
//! forward and backward passes allocate nothing themselves (the `gemm` kernels may use
//! small internal packing buffers).

#![warn(missing_docs)]

pub mod activation;
pub mod gradcheck;
pub mod init;
pub mod layer_norm;
pub mod linear;
pub mod ln_mlp;
pub mod matmul;
pub mod mlp;
pub mod optim;
pub use doie_base::parallel;
pub mod rbf;
pub mod reference;
pub use doie_base::simd;

pub use activation::Activation;
pub use linear::Linear;
pub use ln_mlp::{LnMlp, LnMlpWork};
pub use mlp::{Mlp, MlpWork};
pub use optim::{polyak, Adam, RmsProp};

/// Mean squared error `mean((pred - target)^2)` over `pred.len()` values; writes the
/// gradient `2 (pred - target) / n` into `grad` and returns the loss (accumulated in
/// `f64`).
pub fn mse(pred: &[f32], target: &[f32], grad: &mut [f32]) -> f64 {
    assert_eq!(pred.len(), target.len());
    assert_eq!(pred.len(), grad.len());
    let n = pred.len().max(1) as f64;
    let scale = (2.0 / n) as f32;
    let mut loss = 0.0f64;
    for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(target) {
        let e = p - t;
        loss += f64::from(e) * f64::from(e);
        *g = scale * e;
    }
    loss / n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mse_value_and_gradient() {
        let p = [1.0f32, 2.0, -1.0];
        let t = [0.0f32, 4.0, -1.5];
        let mut g = [0.0f32; 3];
        let l = mse(&p, &t, &mut g);
        // (1 + 4 + 0.25) / 3
        assert!((l - 5.25 / 3.0).abs() < 1e-9);
        let want = [2.0 / 3.0, -4.0 / 3.0, 1.0 / 3.0];
        for (a, b) in g.iter().zip(want) {
            assert!((a - b).abs() < 1e-6);
        }
    }
}
