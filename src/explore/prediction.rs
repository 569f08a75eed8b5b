//! What the prediction-error bonuses share: RND ([`super::rnd`], random network
//! distillation) and MPE ([`super::mpe`], model prediction error) each train a
//! `Predictor` (a network with its Adam optimiser) on every agent update's batch and
//! add `scaling * bonus(s')` to the bootstrap value (inside `gamma * (1 - terminal)`,
//! through [`super::Explorer::bootstrap_bonus`]); [`BonusStats`] logs the mean bonus of
//! each episode.

use crate::nn::{init, Activation, Adam, Mlp, MlpWork};
use crate::persist::{Decoder, Encoder};
use crate::rng::Rng;

/// Settings of a prediction-error explorer.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionConfig {
    /// Multiplier of the bonus.
    pub scaling: f32,
    /// Hidden width of the networks (release: 128).
    pub hidden: usize,
    /// Adam learning rate of the predictor (release: PyTorch's default 1e-3).
    pub lr: f32,
    /// MPE: normalise the errors per dimension (RND always does).
    pub normalize: bool,
}

/// A trained network with its optimiser and workspace.
#[derive(Debug)]
pub(crate) struct Predictor {
    pub(crate) net: Mlp,
    pub(crate) params: Vec<f32>,
    pub(crate) grads: Vec<f32>,
    pub(crate) opt: Adam,
    pub(crate) work: MlpWork,
}

impl Predictor {
    pub(crate) fn new(sizes: &[usize], lr: f32, rng: &mut Rng, zero_last: bool) -> Self {
        let net = Mlp::new(sizes, Activation::Relu, Activation::Identity);
        let mut params = vec![0.0; net.n_params()];
        for l in net.layers() {
            init::torch_default(rng, l, &mut params);
        }
        if zero_last {
            let l = net.layers().last().expect("at least one layer");
            params[l.offset..l.offset + l.n_params()].fill(0.0);
        }
        Predictor {
            grads: vec![0.0; params.len()],
            opt: Adam::new(params.len(), lr),
            work: net.work(1),
            net,
            params,
        }
    }

    pub(crate) fn save_state(&self, out: &mut Encoder) {
        out.f32s(&self.params);
        self.opt.save_state(out);
    }

    pub(crate) fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        let params = inp.f32s_of("the predictor's parameters", self.params.len())?;
        self.opt.load_state(inp)?;
        self.params = params;
        Ok(())
    }

    pub(crate) fn ensure(&mut self, n: usize) {
        if self.work.capacity() < n {
            self.work = self.net.work(n);
        }
    }
}

/// The mean unscaled bonus of the updates of one episode (the explorers' logged
/// statistic): summed as bonuses are computed, closed after each episode.
#[derive(Debug, Clone, Default)]
pub struct BonusStats {
    sum: f64,
    n: usize,
    last: Option<f64>,
}

impl BonusStats {
    /// Writes the running sums and the last episode's mean for a checkpoint.
    pub fn save_state(&self, out: &mut Encoder) {
        out.f64(self.sum);
        out.usize(self.n);
        out.bool(self.last.is_some());
        out.f64(self.last.unwrap_or(0.0));
    }

    /// Restores what [`BonusStats::save_state`] wrote.
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        let (sum, n, some, last) = (inp.f64()?, inp.usize()?, inp.bool()?, inp.f64()?);
        *self = BonusStats {
            sum,
            n,
            last: some.then_some(last),
        };
        Ok(())
    }

    /// Adds the unscaled `bonus` values, then multiplies them by `scaling` in place.
    pub fn add_and_scale(&mut self, bonus: &mut [f32], scaling: f32) {
        for b in bonus.iter_mut() {
            self.sum += f64::from(*b);
            *b *= scaling;
        }
        self.n += bonus.len();
    }

    /// Adds unscaled bonus values.
    pub fn add(&mut self, bonus: &[f32]) {
        self.sum += bonus.iter().map(|&b| f64::from(b)).sum::<f64>();
        self.n += bonus.len();
    }

    /// Ends an episode: its mean becomes [`BonusStats::last`] (NaN without updates).
    pub fn close_episode(&mut self) {
        self.last = (self.n > 0).then(|| self.sum / self.n as f64);
        (self.sum, self.n) = (0.0, 0);
    }

    /// The mean of the last closed episode (NaN before any, or without updates).
    pub fn last(&self) -> f64 {
        self.last.unwrap_or(f64::NAN)
    }
}

/// Squared errors `(a - b)^2`, elementwise, into `out`.
pub(crate) fn squared_errors(a: &[f32], b: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend(a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)));
}

/// What the RND and MPE tests share: a small config and uniform points.
#[cfg(test)]
pub(crate) mod test_support {
    use super::PredictionConfig;
    use crate::rng::Rng;
    use rand::Rng as _;

    /// A small predictor's settings, with the bonus unscaled.
    pub(crate) fn cfg(normalize: bool) -> PredictionConfig {
        PredictionConfig {
            scaling: 1.0,
            hidden: 32,
            lr: 1e-3,
            normalize,
        }
    }

    /// `n` points of `d` coordinates uniform in `[lo, hi)`.
    pub(crate) fn points(rng: &mut Rng, n: usize, d: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n * d).map(|_| rng.gen_range(lo..hi)).collect()
    }
}
