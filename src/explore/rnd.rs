//! RND, random network distillation, as released: the error of a trained predictor
//! against a frozen random network of the next state, added to the bootstrap value.
//! Target and predictor are `S -> H -> H -> 2` (ReLU, PyTorch's default
//! initialisation); the per-output squared error is normalised by running mean and
//! variance ([`RunningMeanStd`]) and averaged over the outputs; the predictor's loss is
//! the mean normalised error, the statistics updated with each batch first.

use super::normalizer::RunningMeanStd;
use super::prediction::{squared_errors, BonusStats, PredictionConfig, Predictor};
use super::Explorer;
use crate::nn::{init, Activation, Mlp, MlpWork};
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};

/// Random network distillation.
#[derive(Debug)]
pub struct Rnd {
    cfg: PredictionConfig,
    obs_dim: usize,
    target: Mlp,
    target_params: Vec<f32>,
    target_work: MlpWork,
    predictor: Predictor,
    norm: RunningMeanStd,
    err: Vec<f32>,
    d_out: Vec<f32>,
    target_out: Vec<f32>,
    stats: BonusStats,
}

/// RND's output dimension (the release's 2).
pub const RND_OUTPUTS: usize = 2;

impl Rnd {
    /// RND over `obs_dim`-dimensional states; `seed` draws both networks.
    pub fn new(cfg: PredictionConfig, obs_dim: usize, seed: u64) -> Self {
        let sizes = [obs_dim, cfg.hidden, cfg.hidden, RND_OUTPUTS];
        let mut rng = crate::rng::stream(seed, "rnd-init");
        let target = Mlp::new(&sizes, Activation::Relu, Activation::Identity);
        let mut target_params = vec![0.0; target.n_params()];
        for l in target.layers() {
            init::torch_default(&mut rng, l, &mut target_params);
        }
        let predictor = Predictor::new(&sizes, cfg.lr, &mut rng, false);
        Rnd {
            target_work: target.work(1),
            target,
            target_params,
            predictor,
            norm: RunningMeanStd::new(RND_OUTPUTS),
            err: Vec::new(),
            d_out: Vec::new(),
            target_out: Vec::new(),
            stats: BonusStats::default(),
            obs_dim,
            cfg,
        }
    }

    /// The raw squared errors of `n` states into `self.err` (`n * 2`).
    fn errors(&mut self, states: &[f32], n: usize) {
        if self.target_work.capacity() < n {
            self.target_work = self.target.work(n);
        }
        self.predictor.ensure(n);
        let x = &states[..n * self.obs_dim];
        let t = self
            .target
            .forward(&self.target_params, x, n, &mut self.target_work, None);
        self.target_out.clear();
        self.target_out.extend_from_slice(t);
        let p = &mut self.predictor;
        let out = p.net.forward(&p.params, x, n, &mut p.work, None);
        squared_errors(&self.target_out, out, &mut self.err);
    }

    /// The unscaled bonus of each of `n` states: the mean normalised squared error.
    pub fn bonus_of(&mut self, states: &[f32], n: usize, out: &mut [f32]) {
        self.errors(states, n);
        for (j, o) in out[..n].iter_mut().enumerate() {
            let e = &self.err[j * RND_OUTPUTS..(j + 1) * RND_OUTPUTS];
            let s: f32 = (0..RND_OUTPUTS).map(|c| self.norm.normalize(c, e[c])).sum();
            *o = s / RND_OUTPUTS as f32;
        }
    }

    /// One predictor step on `n` states: the statistics take the batch's errors
    /// first, then one Adam step on the mean normalised error; returns that loss.
    pub fn train_on(&mut self, states: &[f32], n: usize) -> f64 {
        if n == 0 {
            return 0.0;
        }
        self.errors(states, n);
        self.norm.update(&self.err);
        let loss = self.loss_and_grad(states, n);
        let p = &mut self.predictor;
        p.opt.step(&mut p.params, &p.grads);
        loss
    }

    /// The mean normalised error of `n` states under the current statistics, and its
    /// gradient into the predictor's gradient buffer (after [`Rnd::errors`] on them).
    fn loss_and_grad(&mut self, states: &[f32], n: usize) -> f64 {
        let m = (n * RND_OUTPUTS) as f32;
        let p = &mut self.predictor;
        let out = p.work.layer_output(p.net.layers().len() - 1);
        self.d_out.clear();
        let mut loss = 0.0f64;
        for (i, (&t, &y)) in self
            .target_out
            .iter()
            .zip(&out[..n * RND_OUTPUTS])
            .enumerate()
        {
            let c = i % RND_OUTPUTS;
            loss += f64::from(self.norm.normalize(c, self.err[i]));
            // d/dy of ((t - y)^2 - mean) / sd, averaged.
            self.d_out.push(-2.0 * (t - y) * self.norm.inv_std(c) / m);
        }
        let x = &states[..n * self.obs_dim];
        p.net.backward(
            &p.params,
            x,
            n,
            &mut p.work,
            &self.d_out,
            &mut p.grads,
            None,
        );
        loss / f64::from(m)
    }
}

impl Explorer for Rnd {
    fn name(&self) -> &str {
        "rnd"
    }

    fn observe_episode(&mut self, _episode: &Episode) {
        self.stats.close_episode();
    }

    fn bootstrap_bonus(&mut self, batch: &Batch, bonus: &mut [f32]) -> bool {
        let n = batch.size;
        self.bonus_of(&batch.next_states, n, bonus);
        self.stats.add_and_scale(&mut bonus[..n], self.cfg.scaling);
        true
    }

    fn train(&mut self, batch: &Batch) {
        self.train_on(&batch.next_states, batch.size);
    }

    fn stat_names(&self) -> Vec<String> {
        vec!["rnd_bonus[normalised error]".into()]
    }

    fn episode_stats(&self) -> Vec<(String, f64)> {
        vec![("rnd_bonus[normalised error]".into(), self.stats.last())]
    }

    fn save_state(&self, out: &mut Encoder) {
        out.f32s(&self.target_params);
        self.predictor.save_state(out);
        self.norm.save_state(out);
        self.stats.save_state(out);
    }

    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        self.target_params = inp.f32s_of("RND's target network", self.target_params.len())?;
        self.predictor.load_state(inp)?;
        self.norm.load_state(inp)?;
        self.stats.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::prediction::test_support::{cfg, points};

    #[test]
    fn rnd_bonus_falls_where_it_trains_and_stays_high_elsewhere() {
        let mut rng = crate::rng::stream(1, "rnd-test");
        let mut rnd = Rnd::new(cfg(true), 2, 7);
        let seen = points(&mut rng, 64, 2, -0.2, 0.2);
        let new = points(&mut rng, 64, 2, 3.0, 4.0);
        let mean = |rnd: &mut Rnd, x: &[f32]| {
            let mut b = vec![0.0; 64];
            rnd.bonus_of(x, 64, &mut b);
            b.iter().map(|&v| f64::from(v)).sum::<f64>() / 64.0
        };
        let first_loss = rnd.train_on(&seen, 64);
        let mut last_loss = first_loss;
        for _ in 0..400 {
            last_loss = rnd.train_on(&seen, 64);
        }
        // Normalised errors: the seen data's bonus is below the running mean (< 0), the
        // new data's far above it.
        let (b_seen, b_new) = (mean(&mut rnd, &seen), mean(&mut rnd, &new));
        assert!(b_new > b_seen + 1.0, "seen {b_seen}, new {b_new}");
        assert!(last_loss < first_loss, "loss {first_loss} -> {last_loss}");
        // The raw error itself fell on the seen data.
        rnd.errors(&seen, 64);
        let raw: f32 = rnd.err.iter().sum::<f32>() / rnd.err.len() as f32;
        let mut fresh = Rnd::new(cfg(true), 2, 7);
        fresh.errors(&seen, 64);
        let raw0: f32 = fresh.err.iter().sum::<f32>() / fresh.err.len() as f32;
        assert!(raw < 0.1 * raw0, "raw error {raw0} -> {raw}");
    }

    #[test]
    fn rnd_predictor_gradient_matches_finite_differences() {
        // The loss is mean_i ((t_i - y_i)^2 - mu_c) / sd_c under fixed statistics.
        let mut rng = crate::rng::stream(2, "rnd-grad");
        let mut rnd = Rnd::new(cfg(true), 3, 11);
        let x = points(&mut rng, 5, 3, -1.0, 1.0);
        rnd.errors(&x, 5);
        rnd.norm.update(&rnd.err);
        rnd.errors(&x, 5);
        rnd.loss_and_grad(&x, 5);
        let analytic = rnd.predictor.grads.clone();
        let p0: Vec<f64> = rnd.predictor.params.iter().map(|&v| f64::from(v)).collect();
        let numeric = crate::nn::gradcheck::numeric_grad(&p0, 1e-3, |p| {
            rnd.predictor.params = p.iter().map(|&v| v as f32).collect();
            rnd.errors(&x, 5);
            rnd.loss_and_grad(&x, 5)
        });
        crate::nn::gradcheck::assert_close(&analytic, &numeric, 2e-2, 5e-4).unwrap();
    }
}
