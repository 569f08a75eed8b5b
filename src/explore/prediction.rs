//! Prediction-error bonuses, as released: RND ([`Rnd`], random network distillation:
//! the error of a trained predictor against a frozen random network of the next state)
//! and MPE ([`Mpe`], model prediction error: the error of a learned residual dynamics
//! model at the next state). Both add `scaling * bonus(s')` to the bootstrap value
//! (inside `gamma * (1 - terminal)`, through [`Explorer::bootstrap_bonus`]) and train
//! their predictor on every agent update's batch ([`Explorer::train`]), with Adam.
//!
//! - RND: target and predictor `S -> H -> H -> 2` (ReLU, PyTorch's default
//!   initialisation); the per-output squared error is normalised by running mean and
//!   variance ([`RunningMeanStd`]) and averaged over the outputs; the predictor's loss
//!   is the mean normalised error, the statistics updated with each batch first.
//! - MPE: `(S + A) -> H -> H -> S` predicting `s' - s` (last layer zero-initialised);
//!   the bonus is the mean squared error over the state dimensions, optionally
//!   normalised per dimension (the paper uses it on Hopper only); the loss is the mean
//!   raw squared error.

use super::normalizer::RunningMeanStd;
use super::Explorer;
use crate::nn::{init, Activation, Adam, Mlp, MlpWork};
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};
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
struct Predictor {
    net: Mlp,
    params: Vec<f32>,
    grads: Vec<f32>,
    opt: Adam,
    work: MlpWork,
}

impl Predictor {
    fn new(sizes: &[usize], lr: f32, rng: &mut Rng, zero_last: bool) -> Self {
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

    fn save_state(&self, out: &mut Encoder) {
        out.f32s(&self.params);
        self.opt.save_state(out);
    }

    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        let params = inp.f32s_of("the predictor's parameters", self.params.len())?;
        self.opt.load_state(inp)?;
        self.params = params;
        Ok(())
    }

    fn ensure(&mut self, n: usize) {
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
fn squared_errors(a: &[f32], b: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend(a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)));
}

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
    use rand::Rng as _;

    fn cfg(normalize: bool) -> PredictionConfig {
        PredictionConfig {
            scaling: 1.0,
            hidden: 32,
            lr: 1e-3,
            normalize,
        }
    }

    fn points(rng: &mut Rng, n: usize, d: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n * d).map(|_| rng.gen_range(lo..hi)).collect()
    }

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
