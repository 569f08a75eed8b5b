//! Elementwise activations of the layers and networks ([`Activation`]), in a module of
//! their own so that [`super::linear`] (which fuses them into its forward pass) and
//! [`super::mlp`] (which builds networks from layers) both depend on it without
//! depending on each other.

/// An elementwise activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// `f(z) = z`.
    Identity,
    /// `f(z) = max(z, 0)` (derivative 0 at 0, as PyTorch).
    Relu,
    /// `f(z) = tanh(z)`.
    Tanh,
}

impl Activation {
    /// Applies the activation in place.
    pub fn apply(self, x: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => {
                for v in x {
                    *v = v.max(0.0);
                }
            }
            Activation::Tanh => {
                for v in x {
                    *v = super::simd::tanh(*v);
                }
            }
        }
    }

    /// The derivative `f'(z)` expressed through the output `y = f(z)`.
    #[inline]
    pub fn derivative_from_output(self, y: f32) -> f32 {
        match self {
            Activation::Identity => 1.0,
            Activation::Relu => {
                if y > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::Tanh => 1.0 - y * y,
        }
    }
}
