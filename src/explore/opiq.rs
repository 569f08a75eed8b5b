//! OPIQ (Rashid et al. 2020) as the paper runs it: counts `N(s, a)` of visited
//! state-actions in hypercubes of side `d0` of the same normalised, alpha-scaled space
//! as DOIE's knownness, a count bonus `beta / sqrt(N(s, a))` on the training reward, and
//! the optimistic `Q+(s, a) = Q(s, a) + C / (N(s, a) + 1)^M` in bootstrapping and acting.
//!
//! Release details kept: counts are `N + 0.01` (never 0), every count is 0 until 10
//! state-actions were observed, and the adaptive normalisation is
//! `(x - min + 1e-7) / ((max - min) / A + 1e-6)` per dimension (the fixed one `x A`),
//! with `A` the bound scale times alpha. The paper's `M = 2` is the default; the release
//! uses 5. The paper adds the count bonus to the reward; the release adds it inside the
//! bootstrap term (`gamma (1 - terminal) (max Q+ + bonus)`), `bonus_in_bootstrap`.

use std::collections::HashMap;

use super::knownness::ScalingMode;
use super::prediction::BonusStats;
use super::{Candidates, Explorer, Phase};
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};

/// Settings of the count explorer.
#[derive(Debug, Clone, PartialEq)]
pub struct CountsConfig {
    /// Side of the hypercubes in the normalised space (`d0`).
    pub cell: f64,
    /// Weight of the count bonus `beta / sqrt(N)`.
    pub beta: f32,
    /// Weight of the optimism `C / (N + 1)^M`.
    pub c: f32,
    /// The exponent `M` (paper 2, release 5).
    pub exponent: f32,
    /// Add the count bonus inside the bootstrap term (release) instead of to the reward
    /// (paper).
    pub bonus_in_bootstrap: bool,
    /// Fixed or adaptive normalisation.
    pub scaling: ScalingMode,
    /// `A`: the bound scale per state dimension, then bound scale times alpha per
    /// action dimension.
    pub factors: Vec<f64>,
    /// Counts are 0 until this many state-actions were observed (release: 10).
    pub min_points: usize,
}

/// Counts with their normalisation.
#[derive(Debug, Clone)]
pub struct Counts {
    cfg: CountsConfig,
    dim: usize,
    points: Vec<f32>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    counts: HashMap<Vec<i64>, u32>,
    key: Vec<i64>,
}

impl Counts {
    /// Counts over `dim`-dimensional concatenated state-actions.
    pub fn new(cfg: CountsConfig, dim: usize) -> Self {
        assert_eq!(cfg.factors.len(), dim, "one factor per dimension");
        Counts {
            cfg,
            dim,
            points: Vec::new(),
            lo: vec![f64::INFINITY; dim],
            hi: vec![f64::NEG_INFINITY; dim],
            counts: HashMap::new(),
            key: vec![0; dim],
        }
    }

    /// State-actions observed so far.
    pub fn observed(&self) -> usize {
        self.points.len() / self.dim
    }

    /// Cells holding at least one state-action.
    pub fn cells(&self) -> usize {
        self.counts.len()
    }

    /// The normalised coordinate `i` of `x`.
    pub fn normalized(&self, i: usize, x: f32) -> f64 {
        let a = self.cfg.factors[i];
        match self.cfg.scaling {
            ScalingMode::Fixed => f64::from(x) * a,
            ScalingMode::Adaptive => {
                (f64::from(x) - self.lo[i] + 1e-7) / ((self.hi[i] - self.lo[i]) / a + 1e-6)
            }
        }
    }

    fn fill_key(&mut self, x: &[f32]) {
        for (i, &v) in x.iter().enumerate().take(self.dim) {
            self.key[i] = (self.normalized(i, v) / self.cfg.cell).floor() as i64;
        }
    }

    /// Adds state-actions (`n * dim`, concatenated).
    pub fn add(&mut self, points: &[f32]) {
        let before = self.points.len();
        self.points.extend_from_slice(points);
        let mut moved = false;
        for x in points.chunks_exact(self.dim) {
            for (i, &xi) in x.iter().enumerate() {
                let v = f64::from(xi);
                if v < self.lo[i] {
                    (self.lo[i], moved) = (v, true);
                }
                if v > self.hi[i] {
                    (self.hi[i], moved) = (v, true);
                }
            }
        }
        let adaptive = self.cfg.scaling == ScalingMode::Adaptive;
        // With adaptive normalisation a new range moves every cell: count again.
        let from = if adaptive && moved {
            self.counts.clear();
            0
        } else {
            before
        };
        let all = std::mem::take(&mut self.points);
        for x in all[from..].chunks_exact(self.dim) {
            self.fill_key(x);
            *self.counts.entry(self.key.clone()).or_insert(0) += 1;
        }
        self.points = all;
    }

    /// Writes the observed points and ranges for a checkpoint (the counts follow from
    /// them).
    pub fn save_state(&self, out: &mut Encoder) {
        out.usize(self.dim);
        out.f32s(&self.points);
        out.f64s(&self.lo);
        out.f64s(&self.hi);
    }

    /// Restores what [`Counts::save_state`] wrote and counts the points again under
    /// the restored ranges (the counts an uninterrupted run holds: every point counted
    /// in the cells of the current ranges).
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        inp.expect_usize("the count dimension", self.dim)?;
        let points = inp.f32s()?;
        if points.len() % self.dim.max(1) != 0 {
            return Err(crate::persist::invalid(format!(
                "the counts hold {} values, not a multiple of their dimension {}",
                points.len(),
                self.dim
            )));
        }
        let lo = inp.f64s_of("the count minima", self.dim)?;
        let hi = inp.f64s_of("the count maxima", self.dim)?;
        (self.lo, self.hi) = (lo, hi);
        self.counts.clear();
        for x in points.chunks_exact(self.dim) {
            self.fill_key(x);
            *self.counts.entry(self.key.clone()).or_insert(0) += 1;
        }
        self.points = points;
        Ok(())
    }

    /// `N(x) + 0.01`: the count of `x`'s cell (0 during the warm-up) plus the release's
    /// 0.01.
    pub fn count(&mut self, x: &[f32]) -> f32 {
        if self.observed() < self.cfg.min_points {
            return 0.01;
        }
        self.fill_key(x);
        self.counts.get(self.key.as_slice()).copied().unwrap_or(0) as f32 + 0.01
    }
}

/// The OPIQ explorer.
#[derive(Debug, Clone)]
pub struct Opiq {
    counts: Counts,
    obs_dim: usize,
    act_dim: usize,
    x: Vec<f32>,
    /// The batch's count bonuses (reused across updates).
    bonus_buf: Vec<f32>,
    stats: BonusStats,
}

impl Opiq {
    /// OPIQ over `obs_dim` states and `act_dim` actions.
    pub fn new(cfg: CountsConfig, obs_dim: usize, act_dim: usize) -> Self {
        Opiq {
            counts: Counts::new(cfg, obs_dim + act_dim),
            obs_dim,
            act_dim,
            x: Vec::new(),
            bonus_buf: Vec::new(),
            stats: BonusStats::default(),
        }
    }

    /// The counts.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    fn concat(&mut self, s: &[f32], a: &[f32]) {
        self.x.clear();
        self.x.extend_from_slice(s);
        self.x.extend_from_slice(a);
    }

    /// `beta / sqrt(N(s_j, a_j))` for each transition of the batch.
    fn count_bonus(&mut self, batch: &Batch, out: &mut [f32]) {
        let (o, d) = (self.obs_dim, self.act_dim);
        for (j, b) in out[..batch.size].iter_mut().enumerate() {
            self.concat(
                &batch.states[j * o..(j + 1) * o],
                &batch.actions[j * d..(j + 1) * d],
            );
            let x = std::mem::take(&mut self.x);
            *b = self.counts.cfg.beta / self.counts.count(&x).sqrt();
            self.x = x;
        }
        self.stats.add(&out[..batch.size]);
    }
}

impl Explorer for Opiq {
    fn name(&self) -> &str {
        "opiq"
    }

    fn observe_episode(&mut self, episode: &Episode) {
        let (o, d) = (self.obs_dim, self.act_dim);
        let mut pts = Vec::with_capacity(episode.len() * (o + d));
        for t in 0..episode.len() {
            pts.extend_from_slice(&episode.states[t * o..(t + 1) * o]);
            pts.extend_from_slice(&episode.actions[t * d..(t + 1) * d]);
        }
        self.counts.add(&pts);
        self.stats.close_episode();
    }

    fn shape_rewards(&mut self, batch: &Batch, rewards: &mut [f32]) {
        if !self.counts.cfg.bonus_in_bootstrap {
            let mut b = std::mem::take(&mut self.bonus_buf);
            b.resize(batch.size, 0.0);
            self.count_bonus(batch, &mut b);
            for (r, b) in rewards.iter_mut().zip(&b) {
                *r += b;
            }
            self.bonus_buf = b;
        }
    }

    fn bootstrap_bonus(&mut self, batch: &Batch, bonus: &mut [f32]) -> bool {
        if !self.counts.cfg.bonus_in_bootstrap {
            return false;
        }
        self.count_bonus(batch, bonus);
        true
    }

    fn is_optimistic(&self, phase: Phase) -> bool {
        phase != Phase::Evaluate
    }

    fn optimistic_values(&mut self, phase: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        if phase == Phase::Evaluate {
            return;
        }
        let (cw, m) = (self.counts.cfg.c, self.counts.cfg.exponent);
        for i in 0..c.n {
            for j in 0..c.k {
                let r = i * c.k + j;
                self.concat(
                    &c.states[i * c.obs_dim..(i + 1) * c.obs_dim],
                    &c.actions[r * c.act_dim..(r + 1) * c.act_dim],
                );
                let x = std::mem::take(&mut self.x);
                q[r] += cw / (self.counts.count(&x) + 1.0).powf(m);
                self.x = x;
            }
        }
    }

    fn stat_names(&self) -> Vec<String> {
        vec!["count_cells[cells]".into(), "count_bonus[reward]".into()]
    }

    fn episode_stats(&self) -> Vec<(String, f64)> {
        vec![
            ("count_cells[cells]".into(), self.counts.cells() as f64),
            ("count_bonus[reward]".into(), self.stats.last()),
        ]
    }

    fn save_state(&self, out: &mut Encoder) {
        self.counts.save_state(out);
        self.stats.save_state(out);
    }

    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        self.counts.load_state(inp)?;
        self.stats.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    fn cfg(scaling: ScalingMode) -> CountsConfig {
        CountsConfig {
            cell: 0.25,
            beta: 0.5,
            c: 2.0,
            exponent: 2.0,
            bonus_in_bootstrap: false,
            scaling,
            factors: vec![1.0, 2.0, 0.5],
            min_points: 10,
        }
    }

    /// Brute force: the number of observed points whose every normalised coordinate
    /// falls in the query's interval `[k d0, (k + 1) d0)`.
    fn histogram(points: &[f32], q: &[f32], norm: &dyn Fn(usize, f32) -> f64, d0: f64) -> u32 {
        let cell = |i: usize, v: f32| (norm(i, v) / d0).floor();
        points
            .chunks_exact(3)
            .filter(|p| (0..3).all(|i| cell(i, p[i]) == cell(i, q[i])))
            .count() as u32
    }

    #[test]
    fn counts_equal_a_brute_force_histogram() {
        for scaling in [ScalingMode::Fixed, ScalingMode::Adaptive] {
            let mut rng = crate::rng::stream(8, "counts");
            let mut c = Counts::new(cfg(scaling), 3);
            let mut all = Vec::new();
            for _ in 0..5 {
                let pts: Vec<f32> = (0..3 * 200).map(|_| rng.gen_range(-1.0..1.0)).collect();
                c.add(&pts);
                all.extend_from_slice(&pts);
            }
            // Independent normalisation, written from the formulas.
            let (lo, hi): (Vec<f64>, Vec<f64>) = (0..3)
                .map(|i| {
                    let col = all.iter().skip(i).step_by(3).map(|&v| f64::from(v));
                    (
                        col.clone().fold(f64::INFINITY, f64::min),
                        col.fold(f64::NEG_INFINITY, f64::max),
                    )
                })
                .unzip();
            let a = [1.0, 2.0, 0.5];
            let norm = |i: usize, v: f32| match scaling {
                ScalingMode::Fixed => f64::from(v) * a[i],
                ScalingMode::Adaptive => {
                    (f64::from(v) - lo[i] + 1e-7) / ((hi[i] - lo[i]) / a[i] + 1e-6)
                }
            };
            let mut nonzero = 0;
            for t in 0..300 {
                // Half the queries are observed points, half fresh ones.
                let q: Vec<f32> = if t % 2 == 0 {
                    all[3 * t..3 * t + 3].to_vec()
                } else {
                    (0..3).map(|_| rng.gen_range(-1.2..1.2)).collect()
                };
                let want = histogram(&all, &q, &norm, 0.25);
                assert_eq!(c.count(&q), want as f32 + 0.01, "{scaling:?} query {q:?}");
                nonzero += usize::from(want > 0);
            }
            assert!(nonzero > 150, "the queries hit counted cells: {nonzero}");
        }
    }

    #[test]
    fn warm_up_bonus_and_optimism_follow_their_formulas() {
        let mut o = Opiq::new(
            CountsConfig {
                factors: vec![1.0, 1.0],
                ..cfg(ScalingMode::Fixed)
            },
            1,
            1,
        );
        let mut ep = Episode::new(1, 1);
        // 12 visits of the cell of (0.1, 0.1), one of (0.6, 0.1).
        for _ in 0..12 {
            ep.push(&[0.1], &[0.1], 0.0, &[0.1], false);
        }
        ep.push(&[0.6], &[0.1], 0.0, &[0.6], false);
        let mut batch = Batch::new(2, 1, 1);
        batch.states[..2].copy_from_slice(&[0.1, 0.6]);
        batch.actions[..2].copy_from_slice(&[0.1, 0.1]);
        // Before 10 points: every count is 0.01.
        let mut r = [1.0f32, 1.0];
        o.shape_rewards(&batch, &mut r);
        let warm = 0.5 / 0.01f32.sqrt();
        assert!((r[0] - (1.0 + warm)).abs() < 1e-4 && (r[1] - (1.0 + warm)).abs() < 1e-4);
        o.observe_episode(&ep);
        let mut r = [1.0f32, 1.0];
        o.shape_rewards(&batch, &mut r);
        assert!((r[0] - (1.0 + 0.5 / 12.01f32.sqrt())).abs() < 1e-6, "{r:?}");
        assert!((r[1] - (1.0 + 0.5 / 1.01f32.sqrt())).abs() < 1e-6, "{r:?}");
        assert!(
            !o.bootstrap_bonus(&batch, &mut [0.0; 2]),
            "the paper's bonus is a reward"
        );
        // Q+ = Q + C / (N + 1)^2 at the candidates; nothing in evaluation.
        let states = [0.1f32];
        let actions = [0.1f32, 0.9];
        let cands = Candidates {
            n: 1,
            k: 2,
            obs_dim: 1,
            act_dim: 1,
            states: &states,
            actions: &actions,
            keys: None,
        };
        let mut q = [0.0f32, 0.0];
        o.optimistic_values(Phase::Bootstrap, &cands, &mut q);
        assert!((q[0] - 2.0 / 13.01f32.powi(2)).abs() < 1e-7, "{q:?}");
        assert!((q[1] - 2.0 / 1.01f32.powi(2)).abs() < 1e-6, "{q:?}");
        assert!(!o.is_optimistic(Phase::Evaluate) && o.is_optimistic(Phase::Act));
        // The release's variant: the bonus goes into the bootstrap term instead.
        let mut rel = Opiq::new(
            CountsConfig {
                bonus_in_bootstrap: true,
                factors: vec![1.0, 1.0],
                ..cfg(ScalingMode::Fixed)
            },
            1,
            1,
        );
        rel.observe_episode(&ep);
        let mut r = [1.0f32, 1.0];
        rel.shape_rewards(&batch, &mut r);
        assert_eq!(r, [1.0, 1.0]);
        let mut b = [0.0f32; 2];
        assert!(rel.bootstrap_bonus(&batch, &mut b));
        assert!((b[1] - 0.5 / 1.01f32.sqrt()).abs() < 1e-6);
    }
}
