//! Layer normalisation and the GELU activation, as PyTorch's `nn.LayerNorm` (biased
//! variance, `eps = 1e-5`, a gain and a bias per feature) and `F.gelu` (the exact
//! `x Phi(x)` form), with their backward passes. OMEGA's networks (`mrl`'s `FCBody`:
//! Linear, LayerNorm, GELU per hidden layer; see [`super::ln_mlp`]) are built of them.

/// PyTorch's default `eps` of `nn.LayerNorm`.
pub const LAYER_NORM_EPS: f32 = 1e-5;

/// `erf(x)` to about 1.2e-7 relative (Numerical Recipes' Chebyshev fit of `erfc`), in
/// `f64`: enough for an `f32` activation.
pub fn erf(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        1.0 - erfc
    } else {
        erfc - 1.0
    }
}

/// `gelu(x) = x Phi(x) = x (1 + erf(x / sqrt 2)) / 2`.
#[inline]
pub fn gelu(x: f32) -> f32 {
    gelu_with_derivative(x).0
}

/// `gelu'(x) = Phi(x) + x phi(x)`.
#[inline]
pub fn gelu_derivative(x: f32) -> f32 {
    gelu_with_derivative(x).1
}

/// `(gelu(x), gelu'(x))` in `f32` arithmetic that auto-vectorises: `Phi` from
/// Abramowitz and Stegun's 7.1.26 (absolute error of erf below 1.5e-7), whose
/// `exp(-x^2 / 2)` is also `sqrt(2 pi) phi(x)`, so one [`super::simd::exp`] gives both.
#[inline(always)]
pub fn gelu_with_derivative(x: f32) -> (f32, f32) {
    const P: f32 = 0.327_591_1;
    const A: [f32; 5] = [
        0.254_829_6,
        -0.284_496_74,
        1.421_413_8,
        -1.453_152_1,
        1.061_405_4,
    ];
    const INV_SQRT_2PI: f32 = 0.398_942_3;
    let z = x.abs() * std::f32::consts::FRAC_1_SQRT_2;
    let t = 1.0 / (1.0 + P * z);
    let e = super::simd::exp(-0.5 * x * x);
    let poly = t * (A[0] + t * (A[1] + t * (A[2] + t * (A[3] + t * A[4]))));
    let erf_abs = 1.0 - poly * e;
    let erf = if x < 0.0 { -erf_abs } else { erf_abs };
    let cdf = 0.5 * (1.0 + erf);
    (x * cdf, cdf + x * e * INV_SQRT_2PI)
}

/// Layer normalisation of `n` rows of width `d` in place of `y` from `z`:
/// `y = gain * (z - mean) / sqrt(var + eps) + bias` per row, and `xhat` (the normalised
/// rows) and `inv_std` (one per row) kept for the backward pass.
#[allow(clippy::too_many_arguments)]
pub fn layer_norm_forward(
    z: &[f32],
    n: usize,
    d: usize,
    gain: &[f32],
    bias: &[f32],
    y: &mut [f32],
    xhat: &mut [f32],
    inv_std: &mut [f32],
) {
    for r in 0..n {
        let row = &z[r * d..(r + 1) * d];
        let mean = row.iter().map(|&v| f64::from(v)).sum::<f64>() / d as f64;
        let var = row
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / d as f64;
        let is = (1.0 / (var + f64::from(LAYER_NORM_EPS)).sqrt()) as f32;
        inv_std[r] = is;
        let m = mean as f32;
        let (yr, xr) = (&mut y[r * d..(r + 1) * d], &mut xhat[r * d..(r + 1) * d]);
        for i in 0..d {
            let h = (row[i] - m) * is;
            xr[i] = h;
            yr[i] = gain[i] * h + bias[i];
        }
    }
}

/// Backward pass of [`layer_norm_forward`]: from `dy` (`n x d`), adds the gain's and
/// the bias's gradients into `dgain`, `dbias` (which the caller zeroes) and writes
/// `dz` (`n x d`).
#[allow(clippy::too_many_arguments)]
pub fn layer_norm_backward(
    dy: &[f32],
    n: usize,
    d: usize,
    gain: &[f32],
    xhat: &[f32],
    inv_std: &[f32],
    dgain: &mut [f32],
    dbias: &mut [f32],
    dz: &mut [f32],
) {
    for r in 0..n {
        let (dyr, xr) = (&dy[r * d..(r + 1) * d], &xhat[r * d..(r + 1) * d]);
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for i in 0..d {
            dgain[i] += dyr[i] * xr[i];
            dbias[i] += dyr[i];
            let g = f64::from(dyr[i] * gain[i]);
            s1 += g;
            s2 += g * f64::from(xr[i]);
        }
        let (m1, m2) = ((s1 / d as f64) as f32, (s2 / d as f64) as f32);
        let dzr = &mut dz[r * d..(r + 1) * d];
        for i in 0..d {
            dzr[i] = inv_std[r] * (dyr[i] * gain[i] - m1 - xr[i] * m2);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_close, numeric_grad};
    use rand::Rng as _;

    #[test]
    fn erf_matches_known_values() {
        // Abramowitz and Stegun, table 7.1.
        for (x, want) in [
            (0.0, 0.0),
            (0.5, 0.520_499_877_8),
            (1.0, 0.842_700_792_9),
            (2.0, 0.995_322_265_0),
            (-1.5, -0.966_105_146_5),
        ] {
            assert!((erf(x) - want).abs() < 2e-7, "erf({x}) = {}", erf(x));
        }
    }

    #[test]
    fn gelu_values_and_derivative_against_finite_differences() {
        // gelu(1) = Phi(1) = 0.841344746..., gelu(-1) = -(1 - Phi(1)).
        assert!((gelu(1.0) - 0.841_344_7).abs() < 1e-6);
        assert!((gelu(-1.0) + 0.158_655_25).abs() < 1e-6);
        for &x in &[-3.0f64, -1.2, -0.3, 0.0, 0.4, 1.7, 3.5] {
            let h = 1e-4;
            let fd =
                (f64::from(gelu((x + h) as f32)) - f64::from(gelu((x - h) as f32))) / (2.0 * h);
            // The f64 formula differentiated numerically, for a tight check.
            let g = |v: f64| 0.5 * v * (1.0 + erf(v / std::f64::consts::SQRT_2));
            let fd64 = (g(x + 1e-6) - g(x - 1e-6)) / 2e-6;
            let a = f64::from(gelu_derivative(x as f32));
            assert!((a - fd64).abs() < 1e-5, "gelu'({x}) {a} vs {fd64}");
            assert!(
                (a - fd).abs() < 1e-2,
                "gelu'({x}) {a} vs f32 differences {fd}"
            );
        }
    }

    /// `f64` LayerNorm of one set of rows (the reference for the differences).
    fn reference(z: &[f64], n: usize, d: usize, gain: &[f64], bias: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; n * d];
        for r in 0..n {
            let row = &z[r * d..(r + 1) * d];
            let m = row.iter().sum::<f64>() / d as f64;
            let v = row.iter().map(|x| (x - m).powi(2)).sum::<f64>() / d as f64;
            for i in 0..d {
                y[r * d + i] = gain[i] * (row[i] - m) / (v + 1e-5).sqrt() + bias[i];
            }
        }
        y
    }

    #[test]
    fn layer_norm_gradients_match_finite_differences() {
        let mut rng = doie_base::rng::stream(3, "test");
        let (n, d) = (3, 6);
        let z: Vec<f32> = (0..n * d).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let gain: Vec<f32> = (0..d).map(|_| rng.gen_range(0.5..1.5)).collect();
        let bias: Vec<f32> = (0..d).map(|_| rng.gen_range(-0.5..0.5)).collect();
        let u: Vec<f32> = (0..n * d).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let (mut y, mut xh, mut is) = (vec![0.0; n * d], vec![0.0; n * d], vec![0.0; n]);
        layer_norm_forward(&z, n, d, &gain, &bias, &mut y, &mut xh, &mut is);
        let c = |x: &[f32]| x.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
        let (z64, g64, b64, u64_) = (c(&z), c(&gain), c(&bias), c(&u));
        for (a, b) in y.iter().zip(reference(&z64, n, d, &g64, &b64)) {
            assert!((f64::from(*a) - b).abs() < 1e-5);
        }
        let (mut dg, mut db, mut dz) = (vec![0.0; d], vec![0.0; d], vec![0.0; n * d]);
        layer_norm_backward(&u, n, d, &gain, &xh, &is, &mut dg, &mut db, &mut dz);
        let loss = |zz: &[f64], gg: &[f64], bb: &[f64]| -> f64 {
            reference(zz, n, d, gg, bb)
                .iter()
                .zip(&u64_)
                .map(|(a, b)| a * b)
                .sum()
        };
        assert_close(
            &dz,
            &numeric_grad(&z64, 1e-6, |zz| loss(zz, &g64, &b64)),
            1e-3,
            1e-5,
        )
        .unwrap();
        assert_close(
            &dg,
            &numeric_grad(&g64, 1e-6, |gg| loss(&z64, gg, &b64)),
            1e-3,
            1e-5,
        )
        .unwrap();
        assert_close(
            &db,
            &numeric_grad(&b64, 1e-6, |bb| loss(&z64, &g64, bb)),
            1e-3,
            1e-5,
        )
        .unwrap();
        // A wrong gradient is caught: drop the mean term.
        let mut wrong = dz.clone();
        wrong[0] += 0.05;
        assert!(assert_close(
            &wrong,
            &numeric_grad(&z64, 1e-6, |zz| loss(zz, &g64, &b64)),
            1e-3,
            1e-5
        )
        .is_err());
    }
}
