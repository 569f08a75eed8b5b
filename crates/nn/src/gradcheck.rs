//! Finite-difference gradient checks in `f64`: central differences of a scalar
//! function and a mixed relative/absolute comparison against an analytic gradient.
//!
//! The intended use (see the tests of every layer): write an independent `f64`
//! reference of the forward pass, differentiate it numerically here, and compare with
//! the `f32` backward pass of the fast implementation.

/// Central differences `(f(x + h e_i) - f(x - h e_i)) / 2h` for every coordinate.
pub fn numeric_grad<F: FnMut(&[f64]) -> f64>(x: &[f64], h: f64, mut f: F) -> Vec<f64> {
    let mut xx = x.to_vec();
    let mut g = vec![0.0; x.len()];
    for i in 0..x.len() {
        let orig = xx[i];
        xx[i] = orig + h;
        let fp = f(&xx);
        xx[i] = orig - h;
        let fm = f(&xx);
        xx[i] = orig;
        g[i] = (fp - fm) / (2.0 * h);
    }
    g
}

/// Checks `|analytic - numeric| <= atol + rtol * max(|analytic|, |numeric|)` per
/// coordinate, and that the overall relative error `||a - n|| / max(||a||, ||n||)`
/// stays below `rtol`. Returns the first failure.
pub fn assert_close(
    analytic: &[f32],
    numeric: &[f64],
    rtol: f64,
    atol: f64,
) -> Result<(), GradMismatch> {
    if analytic.len() != numeric.len() {
        return Err(GradMismatch::Length(analytic.len(), numeric.len()));
    }
    let (mut diff2, mut a2, mut n2) = (0.0f64, 0.0f64, 0.0f64);
    for (i, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let a = f64::from(a);
        let d = (a - n).abs();
        if d > atol + rtol * a.abs().max(n.abs()) {
            return Err(GradMismatch::Coordinate(i, a, n));
        }
        diff2 += d * d;
        a2 += a * a;
        n2 += n * n;
    }
    let scale = a2.max(n2).sqrt();
    if scale > 0.0 && diff2.sqrt() / scale > rtol {
        return Err(GradMismatch::Overall(diff2.sqrt() / scale));
    }
    Ok(())
}

/// Where an analytic gradient and its finite differences disagree.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GradMismatch {
    /// The two have other lengths.
    #[error("length mismatch: analytic {0} vs numeric {1}")]
    Length(usize, usize),
    /// A coordinate is off: index, analytic, numeric.
    #[error("coordinate {0}: analytic {1:e} vs numeric {2:e}")]
    Coordinate(usize, f64, f64),
    /// The relative error of the whole vector.
    #[error("overall relative error {0:e}")]
    Overall(f64),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_grad_of_a_cubic() {
        let g = numeric_grad(&[2.0, -1.0], 1e-5, |x| x[0].powi(3) + 3.0 * x[0] * x[1]);
        assert!((g[0] - (12.0 - 3.0)).abs() < 1e-6);
        assert!((g[1] - 6.0).abs() < 1e-6);
    }

    #[test]
    fn comparison_rejects_a_wrong_gradient() {
        assert!(assert_close(&[1.0, 2.0], &[1.0, 2.0 + 1e-7], 1e-4, 1e-6).is_ok());
        assert!(assert_close(&[1.0, 2.0], &[1.0, 2.1], 1e-4, 1e-6).is_err());
    }
}
