//! Parameter initialisations used by the authors' release (`rbfdqn/RBFDQN.py`):
//! PyTorch's default `nn.Linear` initialisation, Xavier uniform with a zero bias, and
//! plain uniform draws.

use rand::Rng as _;

use super::linear::Linear;
use doie_base::rng::Rng;

/// Fills `x` with draws from `U(-bound, bound)`.
pub fn uniform(rng: &mut Rng, x: &mut [f32], bound: f32) {
    if bound == 0.0 {
        x.fill(0.0);
        return;
    }
    for v in x {
        *v = rng.gen_range(-bound..bound);
    }
}

/// PyTorch's default `nn.Linear` initialisation: weights and bias from
/// `U(-1/sqrt(fan_in), 1/sqrt(fan_in))` (`kaiming_uniform_(a = sqrt(5))` for the
/// weights reduces to that bound).
pub fn torch_default(rng: &mut Rng, layer: &Linear, params: &mut [f32]) {
    let bound = 1.0 / (layer.inp as f32).sqrt();
    let o = layer.offset;
    let nw = layer.inp * layer.out;
    uniform(rng, &mut params[o..o + nw], bound);
    uniform(rng, &mut params[o + nw..o + nw + layer.out], bound);
}

/// Xavier (Glorot) uniform weights, `U(-a, a)` with `a = sqrt(6 / (fan_in + fan_out))`,
/// and a zero bias.
pub fn xavier_uniform_zero_bias(rng: &mut Rng, layer: &Linear, params: &mut [f32]) {
    let bound = (6.0 / (layer.inp + layer.out) as f32).sqrt();
    let o = layer.offset;
    let nw = layer.inp * layer.out;
    uniform(rng, &mut params[o..o + nw], bound);
    params[o + nw..o + nw + layer.out].fill(0.0);
}

/// Weights from `U(-w_bound, w_bound)` and bias from `U(-b_bound, b_bound)` (the
/// release's last location layer uses 0.1 and 1).
pub fn uniform_layer(
    rng: &mut Rng,
    layer: &Linear,
    params: &mut [f32],
    w_bound: f32,
    b_bound: f32,
) {
    let o = layer.offset;
    let nw = layer.inp * layer.out;
    uniform(rng, &mut params[o..o + nw], w_bound);
    uniform(rng, &mut params[o + nw..o + nw + layer.out], b_bound);
}

/// Orthogonal weights times `scale` and a zero bias (`torch.nn.init.orthogonal_`, as
/// `mrl`'s `layer_init`): Gram-Schmidt on Gaussian draws, so the `inp x out` matrix has
/// orthonormal rows or columns, whichever are fewer.
pub fn orthogonal_zero_bias(rng: &mut Rng, layer: &Linear, params: &mut [f32], scale: f32) {
    let (inp, out) = (layer.inp, layer.out);
    let (k, m) = (inp.min(out), inp.max(out));
    let mut v: Vec<f64> = (0..k * m).map(|_| doie_base::rng::normal(rng)).collect();
    for i in 0..k {
        for j in 0..i {
            let dot: f64 = (0..m).map(|c| v[i * m + c] * v[j * m + c]).sum();
            for c in 0..m {
                v[i * m + c] -= dot * v[j * m + c];
            }
        }
        let norm = (0..m)
            .map(|c| v[i * m + c].powi(2))
            .sum::<f64>()
            .sqrt()
            .max(1e-12);
        for c in 0..m {
            v[i * m + c] /= norm;
        }
    }
    let o = layer.offset;
    for r in 0..inp {
        for c in 0..out {
            // Vector i runs along the longer side.
            let x = if inp <= out {
                v[r * m + c]
            } else {
                v[c * m + r]
            };
            params[o + r * out + c] = (x * f64::from(scale)) as f32;
        }
    }
    params[o + inp * out..o + inp * out + out].fill(0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(x: &[f32]) -> (f32, f32) {
        x.iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)))
    }

    #[test]
    fn bounds_and_spread() {
        let mut rng = doie_base::rng::stream(0, "init-test");
        let l = Linear::new(100, 50, 0);
        let mut p = vec![0.0f32; l.n_params()];
        torch_default(&mut rng, &l, &mut p);
        let (lo, hi) = range(&p);
        // bound 0.1; 5050 draws fill the range closely
        assert!(
            lo >= -0.1 && hi <= 0.1 && lo < -0.099 && hi > 0.099,
            "{lo} {hi}"
        );
        let mut p = vec![1.0f32; l.n_params()];
        xavier_uniform_zero_bias(&mut rng, &l, &mut p);
        let b = (6.0f32 / 150.0).sqrt();
        let (lo, hi) = range(&p[..5000]);
        assert!(lo >= -b && hi <= b && lo < -0.99 * b && hi > 0.99 * b);
        assert!(p[5000..].iter().all(|&v| v == 0.0));
        uniform_layer(&mut rng, &l, &mut p, 0.1, 1.0);
        let (lo, hi) = range(&p[..5000]);
        assert!(lo >= -0.1 && hi <= 0.1 && hi > 0.099);
        let (lo, hi) = range(&p[5000..]);
        // 50 draws: P(max < 0.8) = 0.9^50 < 0.01
        assert!(lo >= -1.0 && hi <= 1.0 && hi > 0.8 && lo < -0.8);
        // mean of U(-1,1) over 5000 draws: sd 0.008
        let m: f32 = p[..5000].iter().sum::<f32>() / 5000.0;
        assert!(m.abs() < 0.005);
    }
}
