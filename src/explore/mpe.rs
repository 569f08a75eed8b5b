//! MPE, model prediction error, as released: the error of a learned residual dynamics
//! model `(S + A) -> H -> H -> S` predicting `s' - s` (last layer zero-initialised) at
//! the next state, added to the bootstrap value. The bonus is the mean squared error
//! over the state dimensions, optionally normalised per dimension (the paper uses it on
//! Hopper only); the loss is the mean raw squared error.

use super::normalizer::RunningMeanStd;
use super::prediction::{squared_errors, BonusStats, PredictionConfig, Predictor};
use super::Explorer;
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};

/// Model prediction error.
#[derive(Debug)]
pub struct Mpe {
    cfg: PredictionConfig,
    obs_dim: usize,
    act_dim: usize,
    model: Predictor,
    norm: RunningMeanStd,
    input: Vec<f32>,
    pred: Vec<f32>,
    next: Vec<f32>,
    err: Vec<f32>,
    d_out: Vec<f32>,
    stats: BonusStats,
}

impl Mpe {
    /// MPE over `obs_dim` states and `act_dim` actions; `seed` draws the model.
    pub fn new(cfg: PredictionConfig, obs_dim: usize, act_dim: usize, seed: u64) -> Self {
        let sizes = [obs_dim + act_dim, cfg.hidden, cfg.hidden, obs_dim];
        let mut rng = crate::rng::stream(seed, "mpe-init");
        Mpe {
            model: Predictor::new(&sizes, cfg.lr, &mut rng, true),
            norm: RunningMeanStd::new(obs_dim),
            input: Vec::new(),
            pred: Vec::new(),
            next: Vec::new(),
            err: Vec::new(),
            d_out: Vec::new(),
            stats: BonusStats::default(),
            obs_dim,
            act_dim,
            cfg,
        }
    }

    /// Predicted next states `s + model(s, a)` of `n` transitions into `self.pred`,
    /// squared errors against `next` into `self.err`.
    fn errors(&mut self, s: &[f32], a: &[f32], next: &[f32], n: usize) {
        let (o, d) = (self.obs_dim, self.act_dim);
        self.input.clear();
        for j in 0..n {
            self.input.extend_from_slice(&s[j * o..(j + 1) * o]);
            self.input.extend_from_slice(&a[j * d..(j + 1) * d]);
        }
        self.model.ensure(n);
        let m = &mut self.model;
        let out = m.net.forward(&m.params, &self.input, n, &mut m.work, None);
        self.pred.clear();
        self.pred
            .extend(out.iter().zip(&s[..n * o]).map(|(r, x)| r + x));
        squared_errors(&self.pred, &next[..n * o], &mut self.err);
        self.next.clear();
        self.next.extend_from_slice(&next[..n * o]);
    }

    /// The unscaled bonus of each of `n` transitions: the mean squared error over the
    /// state dimensions (normalised per dimension when configured).
    pub fn bonus_of(&mut self, s: &[f32], a: &[f32], next: &[f32], n: usize, out: &mut [f32]) {
        self.errors(s, a, next, n);
        let o = self.obs_dim;
        for (j, b) in out[..n].iter_mut().enumerate() {
            let e = &self.err[j * o..(j + 1) * o];
            let sum: f32 = if self.cfg.normalize {
                (0..o).map(|c| self.norm.normalize(c, e[c])).sum()
            } else {
                e.iter().sum()
            };
            *b = sum / o as f32;
        }
    }

    /// One model step on `n` transitions; returns the loss (mean squared error).
    pub fn train_on(&mut self, s: &[f32], a: &[f32], next: &[f32], n: usize) -> f64 {
        if n == 0 {
            return 0.0;
        }
        self.errors(s, a, next, n);
        if self.cfg.normalize {
            self.norm.update(&self.err);
        }
        let loss = self.loss_and_grad(n);
        let md = &mut self.model;
        md.opt.step(&mut md.params, &md.grads);
        loss
    }

    /// The mean squared error of the `n` transitions of the last [`Mpe::errors`] and
    /// its gradient into the model's gradient buffer.
    fn loss_and_grad(&mut self, n: usize) -> f64 {
        let m = (n * self.obs_dim) as f32;
        self.d_out.clear();
        // pred = s + out, err = (pred - s')^2: d err / d out = 2 (pred - s').
        self.d_out.extend(
            self.pred
                .iter()
                .zip(&self.next)
                .map(|(p, y)| 2.0 * (p - y) / m),
        );
        let loss = self.err.iter().map(|&e| f64::from(e)).sum::<f64>() / f64::from(m);
        let md = &mut self.model;
        md.net.backward(
            &md.params,
            &self.input,
            n,
            &mut md.work,
            &self.d_out,
            &mut md.grads,
            None,
        );
        loss
    }
}

impl Explorer for Mpe {
    fn name(&self) -> &str {
        "mpe"
    }

    fn observe_episode(&mut self, _episode: &Episode) {
        self.stats.close_episode();
    }

    fn bootstrap_bonus(&mut self, batch: &Batch, bonus: &mut [f32]) -> bool {
        let n = batch.size;
        self.bonus_of(&batch.states, &batch.actions, &batch.next_states, n, bonus);
        self.stats.add_and_scale(&mut bonus[..n], self.cfg.scaling);
        true
    }

    fn train(&mut self, batch: &Batch) {
        self.train_on(
            &batch.states,
            &batch.actions,
            &batch.next_states,
            batch.size,
        );
    }

    fn stat_names(&self) -> Vec<String> {
        vec!["mpe_bonus[error]".into()]
    }

    fn episode_stats(&self) -> Vec<(String, f64)> {
        vec![("mpe_bonus[error]".into(), self.stats.last())]
    }

    fn save_state(&self, out: &mut Encoder) {
        self.model.save_state(out);
        self.norm.save_state(out);
        self.stats.save_state(out);
    }

    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        self.model.load_state(inp)?;
        self.norm.load_state(inp)?;
        self.stats.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::prediction::test_support::{cfg, points};

    #[test]
    fn mpe_model_gradient_matches_finite_differences() {
        let mut rng = crate::rng::stream(4, "mpe-grad");
        let mut mpe = Mpe::new(cfg(false), 2, 1, 3);
        // Move the zero last layer away from zero so every layer's gradient is alive.
        let s = points(&mut rng, 6, 2, -1.0, 1.0);
        let a = points(&mut rng, 6, 1, -1.0, 1.0);
        let next = points(&mut rng, 6, 2, -1.0, 1.0);
        for _ in 0..5 {
            mpe.train_on(&s, &a, &next, 6);
        }
        mpe.errors(&s, &a, &next, 6);
        mpe.loss_and_grad(6);
        let analytic = mpe.model.grads.clone();
        let p0: Vec<f64> = mpe.model.params.iter().map(|&v| f64::from(v)).collect();
        let numeric = crate::nn::gradcheck::numeric_grad(&p0, 1e-3, |p| {
            mpe.model.params = p.iter().map(|&v| v as f32).collect();
            mpe.errors(&s, &a, &next, 6);
            mpe.loss_and_grad(6)
        });
        crate::nn::gradcheck::assert_close(&analytic, &numeric, 2e-2, 5e-4).unwrap();
    }

    #[test]
    fn mpe_starts_at_the_identity_model_and_learns_the_dynamics() {
        // s' = s + 0.5 a (a residual the model can learn); the zero-initialised last
        // layer predicts s' = s at first, so the first bonus is |0.5 a|^2 averaged.
        let mut rng = crate::rng::stream(3, "mpe-test");
        let mut mpe = Mpe::new(cfg(false), 2, 2, 5);
        let n = 64;
        let s = points(&mut rng, n, 2, -1.0, 1.0);
        let a = points(&mut rng, n, 2, -1.0, 1.0);
        let next: Vec<f32> = s.iter().zip(&a).map(|(x, u)| x + 0.5 * u).collect();
        let mut b = vec![0.0; n];
        mpe.bonus_of(&s, &a, &next, n, &mut b);
        for j in 0..n {
            let want = (0.25 * a[2 * j] * a[2 * j] + 0.25 * a[2 * j + 1] * a[2 * j + 1]) / 2.0;
            assert!((b[j] - want).abs() < 1e-6, "{} vs {want}", b[j]);
        }
        let first = mpe.train_on(&s, &a, &next, n);
        for _ in 0..500 {
            mpe.train_on(&s, &a, &next, n);
        }
        let last = mpe.train_on(&s, &a, &next, n);
        assert!(last < 0.05 * first, "loss {first} -> {last}");
        // Transitions the model never saw (another dynamics) keep a high bonus.
        let other: Vec<f32> = s.iter().zip(&a).map(|(x, u)| x - 2.0 * u).collect();
        let mut b2 = vec![0.0; n];
        mpe.bonus_of(&s, &a, &other, n, &mut b2);
        mpe.bonus_of(&s, &a, &next, n, &mut b);
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        assert!(mean(&b2) > 20.0 * mean(&b), "{} vs {}", mean(&b2), mean(&b));
    }
}
