//! MEGA and OMEGA (Pitis et al. 2020, "Maximum Entropy Gain Exploration for Long
//! Horizon Multi-goal Reinforcement Learning"), as the authors' `mrl` runs them
//! (`experiments/mega/train_mega.py`, `mrl/modules/curiosity.py`, `density.py`): the
//! exploration of a goal-conditioned agent lies in the goal it pursues, so these
//! methods choose the *behavioural goal* of each training episode and raise the
//! random-action rate once it is reached; the agent (DDPG, [`crate::agent::ddpg`])
//! sees only `concat(state, goal)`.
//!
//! At each episode start ([`Omega::begin_episode`]):
//! 1. a Gaussian KDE ([`kde::Kde`], bandwidth 0.1 on standardised goals) is fitted to
//!    10,000 achieved goals drawn from the replay;
//! 2. MEGA: 100 achieved goals are drawn; those whose value `Q(s0, g)` at the start
//!    state is below the cutoff are disqualified, and the one of least density is
//!    chosen (none qualified: the one of largest `Q`; ties: the first drawn). The
//!    cutoff starts at -3 and moves by 1 after each 10 episodes whose behavioural-goal
//!    success is at least 0.7 (down) or at most 0.3 (up), within
//!    `[-(1 - r^(0.8 T)) / (1 - r), -3]`, `r = min(gamma, 0.99)`;
//! 3. OMEGA: the task's goal is kept with probability
//!    `alpha = 1 / max(b + mean log p_dg - mean log p_ag, 1)` (`b = -3`; both
//!    densities at 1,000 desired goals in the achieved goals' standardisation; `p_dg`
//!    a KDE of those desired goals), unless its own `Q(s0, g*)` is below the cutoff.
//!
//! Within an episode ([`Omega::observe_step`]), each step within the threshold of the
//! behavioural goal adds `go_explore` (0.1) to the random-action probability for the
//! rest of the episode (`mrl`'s go-explore). Relabelling ([`her`]) and the episode loop
//! ([`crate::experiment::train`]) complete the method.

pub mod her;
pub mod kde;

use std::collections::VecDeque;

use rand::Rng as _;

use crate::env::goal::GoalView;
use crate::persist::{Decoder, Encoder};
use crate::rng::Rng;
use her::GoalReplay;
use kde::Kde;

/// The settings of MEGA's goal choice and OMEGA's mixture (defaults: `mrl`'s).
#[derive(Debug, Clone, PartialEq)]
pub struct OmegaConfig {
    /// OMEGA's mixture with the task's goal (false: MEGA).
    pub mixture: bool,
    /// Achieved goals drawn as candidates (100).
    pub candidates: usize,
    /// Achieved goals the KDE is fitted to (10,000).
    pub kde_samples: usize,
    /// Desired goals alpha is estimated on (1,000).
    pub alpha_samples: usize,
    /// KDE bandwidth on standardised goals (0.1).
    pub bandwidth: f64,
    /// OMEGA's `b` (-3).
    pub beta: f64,
    /// The initial (and largest) cutoff (-3).
    pub initial_cutoff: f64,
    /// Success shares at or below / at or above which the cutoff rises / falls.
    pub thresholds: (f64, f64),
    /// Episodes of behavioural-goal success the cutoff looks at (10).
    pub history: usize,
    /// Random-action probability (0.1).
    pub random_action: f64,
    /// Added to it per step spent at the behavioural goal (0.1).
    pub go_explore: f64,
    /// The agent's discount (the cutoff's lower bound).
    pub gamma: f64,
    /// Episode length (the cutoff's lower bound).
    pub max_steps: usize,
}

impl OmegaConfig {
    /// `mrl`'s settings for an agent of discount `gamma` on episodes of `max_steps`.
    pub fn mrl(mixture: bool, gamma: f64, max_steps: usize) -> Self {
        OmegaConfig {
            mixture,
            candidates: 100,
            kde_samples: 10_000,
            alpha_samples: 1_000,
            bandwidth: 0.1,
            beta: -3.0,
            initial_cutoff: -3.0,
            thresholds: (0.3, 0.7),
            history: 10,
            random_action: 0.1,
            go_explore: 0.1,
            gamma,
            max_steps,
        }
    }

    /// The cutoff's lower bound `-(1 - r^(0.8 T)) / (1 - r)`, `r = min(gamma, 0.99)`.
    pub fn lowest_cutoff(&self) -> f64 {
        if self.gamma < 1.0 {
            let r = self.gamma.min(0.99);
            -(1.0 - r.powf(self.max_steps as f64 * 0.8)) / (1.0 - r)
        } else {
            -(self.max_steps as f64) * 0.8
        }
    }
}

/// OMEGA's alpha from mean log densities: `1 / max(b + mean log p_dg - mean log p_ag, 1)`.
pub fn alpha(beta: f64, mean_log_p_dg: f64, mean_log_p_ag: f64) -> f64 {
    1.0 / (beta + mean_log_p_dg - mean_log_p_ag).max(1.0)
}

/// MEGA's choice among candidates: the index of least log density among those whose
/// value is at least the cutoff (the first on ties); when none is, the index of the
/// largest value (the first on ties).
pub fn choose(values: &[f32], log_density: &[f64], cutoff: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, (&q, &p)) in values.iter().zip(log_density).enumerate() {
        if f64::from(q) >= cutoff && best.is_none_or(|(_, b)| p < b) {
            best = Some((i, p));
        }
    }
    if let Some((i, _)) = best {
        return Some(i);
    }
    let mut top: Option<(usize, f32)> = None;
    for (i, &q) in values.iter().enumerate() {
        if top.is_none_or(|(_, b)| q > b) {
            top = Some((i, q));
        }
    }
    top.map(|(i, _)| i)
}

/// The cutoff of MEGA and its adaptation to behavioural-goal success.
#[derive(Debug, Clone, PartialEq)]
pub struct Cutoff {
    /// The cutoff.
    pub value: f64,
    /// The floor the cutoff may fall to, lowered towards the least candidate value.
    pub min: f64,
    lowest: f64,
    initial: f64,
    thresholds: (f64, f64),
    history: usize,
    successes: VecDeque<bool>,
}

impl Cutoff {
    /// A cutoff at `max(initial, lowest)`.
    pub fn new(cfg: &OmegaConfig) -> Self {
        let lowest = cfg.lowest_cutoff();
        let start = cfg.initial_cutoff.max(lowest);
        Cutoff {
            value: start,
            min: start,
            lowest,
            initial: cfg.initial_cutoff,
            thresholds: cfg.thresholds,
            history: cfg.history.max(1),
            successes: VecDeque::new(),
        }
    }

    /// Adapts to the last `history` episodes' success once there are as many (then
    /// forgets them when the cutoff moved), given the least candidate value.
    pub fn adapt(&mut self, least_value: f64) {
        if self.successes.len() < self.history {
            return;
        }
        self.min = self.lowest.max(least_value.min(self.min));
        let share = self.successes.iter().filter(|&&s| s).count() as f64 / self.history as f64;
        if share >= self.thresholds.1 {
            self.value = self.min.max(self.value - 1.0);
            self.successes.clear();
        } else if share <= self.thresholds.0 {
            self.value = (self.initial.min(self.value + 1.0)).max(self.lowest);
            self.successes.clear();
        }
    }

    /// Records an episode's behavioural-goal success.
    pub fn record(&mut self, success: bool) {
        self.successes.push_back(success);
        while self.successes.len() > self.history {
            self.successes.pop_front();
        }
    }

    fn save(&self, e: &mut Encoder) {
        e.f64(self.value);
        e.f64(self.min);
        e.usize(self.successes.len());
        for &s in &self.successes {
            e.bool(s);
        }
    }

    fn load(&mut self, d: &mut Decoder<'_>) -> std::io::Result<()> {
        self.value = d.f64()?;
        self.min = d.f64()?;
        let n = d.usize()?;
        if n > self.history {
            return Err(crate::persist::invalid("the cutoff's history is too long"));
        }
        self.successes.clear();
        for _ in 0..n {
            self.successes.push_back(d.bool()?);
        }
        Ok(())
    }
}

/// The goal side of a MEGA or OMEGA run: the behavioural goal, the cutoff, alpha,
/// go-explore, and what the metrics report.
#[derive(Debug, Clone)]
pub struct Omega {
    cfg: OmegaConfig,
    view: GoalView,
    rng: Rng,
    cutoff: Cutoff,
    alpha: f64,
    goal: Vec<f32>,
    /// Steps of this episode spent at the behavioural goal.
    at_goal: usize,
    /// Whether this episode reached its behavioural goal (not saved: set anew in each
    /// episode, read at its end).
    reached: bool,
    /// The previous episode's behavioural-goal success, recorded after the next choice
    /// (as `mrl` does).
    pending: Option<bool>,
    replaced: bool,
    // Buffers.
    cands: Vec<f32>,
    rows: Vec<f32>,
    values: Vec<f32>,
}

/// What scores candidate goals: writes `Q(s, pi(s))` of `n` rows into the slice and
/// returns false when it has no values.
pub type Values<'a> = dyn FnMut(&[f32], usize, &mut [f32]) -> bool + 'a;

/// Metrics columns of a goal-conditioned run.
pub const STAT_NAMES: [&str; 4] = [
    "omega_alpha[probability]",
    "omega_cutoff[value]",
    "bg_success[0/1]",
    "bg_replaced[0/1]",
];

impl Omega {
    /// The goal side of a run on `view`'s task, its random stream from `seed`.
    pub fn new(cfg: OmegaConfig, view: GoalView, seed: u64) -> Self {
        Omega {
            cutoff: Cutoff::new(&cfg),
            goal: view.desired.clone(),
            rng: crate::rng::stream(seed, "omega-goals"),
            alpha: 0.0,
            at_goal: 0,
            reached: false,
            pending: None,
            replaced: false,
            cands: Vec::new(),
            rows: Vec::new(),
            values: Vec::new(),
            view,
            cfg,
        }
    }

    /// The settings.
    pub fn config(&self) -> &OmegaConfig {
        &self.cfg
    }

    /// The behavioural goal of the current episode.
    pub fn goal(&self) -> &[f32] {
        &self.goal
    }

    /// The current alpha (0 until first estimated; 0 for MEGA: never kept).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The current cutoff.
    pub fn cutoff(&self) -> f64 {
        self.cutoff.value
    }

    /// Chooses the behavioural goal of an episode starting at `start` (the task's
    /// desired goal while the replay is empty). `values` writes `Q(s, pi(s))` of `n`
    /// rows `concat(state, goal)`; it returns false when the agent has none (then no
    /// goal is disqualified).
    pub fn begin_episode(
        &mut self,
        start: &[f32],
        replay: &GoalReplay,
        values: &mut Values<'_>,
    ) -> &[f32] {
        let desired = self.view.desired.clone();
        self.goal.clone_from(&desired);
        self.replaced = false;
        if !replay.is_empty() {
            let g = self.view.dim;
            let mut samples = Vec::new();
            replay.sample_achieved(&mut self.rng, self.cfg.kde_samples, &mut samples);
            let ag = Kde::fit(&samples, g, self.cfg.bandwidth, true).expect("samples drawn");
            if self.cfg.mixture {
                replay.sample_desired(&mut self.rng, self.cfg.alpha_samples, &mut samples);
                let z: Vec<f64> = samples
                    .chunks_exact(g)
                    .flat_map(|r| ag.standardise(r))
                    .collect();
                let dg = kde::fit_standardised(z.clone(), g, self.cfg.bandwidth).expect("drawn");
                let (mut p_dg, mut p_ag) = (0.0, 0.0);
                // Equal desired goals (PointMaze has one) have equal densities: each
                // distinct one is scored once, the sums taken in the same order.
                let mut seen: std::collections::HashMap<Vec<u64>, (f64, f64)> =
                    std::collections::HashMap::new();
                for r in z.chunks_exact(g) {
                    let key: Vec<u64> = r.iter().map(|v| v.to_bits()).collect();
                    let (d, a) = *seen.entry(key).or_insert_with(|| {
                        (
                            dg.log_density_standardised(r),
                            ag.log_density_standardised(r),
                        )
                    });
                    p_dg += d;
                    p_ag += a;
                }
                let n = (z.len() / g) as f64;
                self.alpha = alpha(self.cfg.beta, p_dg / n, p_ag / n);
            }
            // Candidates and their values, the desired goal's last.
            let k = self.cfg.candidates.max(1);
            let mut cands = std::mem::take(&mut self.cands);
            replay.sample_achieved(&mut self.rng, k, &mut cands);
            let w = start.len() + g;
            self.rows.resize((k + 1) * w, 0.0);
            for (j, c) in cands
                .chunks_exact(g)
                .chain(std::iter::once(&desired[..]))
                .enumerate()
            {
                self.view.join(start, c, &mut self.rows[j * w..(j + 1) * w]);
            }
            self.values.resize(k + 1, 0.0);
            if !values(&self.rows, k + 1, &mut self.values) {
                self.values.fill(0.0);
            }
            let least = self.values[..k]
                .iter()
                .fold(f64::INFINITY, |m, &v| m.min(f64::from(v)));
            self.cutoff.adapt(least);
            let mut logp = vec![0.0; k];
            ag.log_density(&cands, &mut logp);
            let i = choose(&self.values[..k], &logp, self.cutoff.value).expect("k >= 1");
            let keep_desired = self.cfg.mixture
                && self.rng.gen::<f64>() <= self.alpha
                && f64::from(self.values[k]) >= self.cutoff.value;
            if !keep_desired {
                self.goal.copy_from_slice(&cands[i * g..(i + 1) * g]);
                self.replaced = true;
            }
            self.cands = cands;
        }
        if let Some(s) = self.pending.take() {
            self.cutoff.record(s);
        }
        self.at_goal = 0;
        self.reached = false;
        &self.goal
    }

    /// Counts a step that reached `next` (an observation); `over`: the episode ends
    /// with it, `terminated`: by the task (its goal reached). As `mrl`, a step at the
    /// time limit neither succeeds nor adds go-explore noise; unlike `mrl`'s tasks,
    /// PointMaze ends at its goal, and reaching the behavioural goal there succeeds.
    pub fn observe_step(&mut self, next: &[f32], over: bool, terminated: bool) {
        if (over && !terminated) || !self.view.reached(self.view.achieved(next), &self.goal) {
            return;
        }
        self.reached = true;
        if !over {
            self.at_goal += 1;
        }
    }

    /// The random-action probability of the next step.
    pub fn random_action_probability(&self) -> f64 {
        self.cfg.random_action + self.at_goal as f64 * self.cfg.go_explore
    }

    /// Closes the episode: its behavioural-goal success is recorded at the next choice.
    pub fn end_episode(&mut self) {
        self.pending = Some(self.reached);
    }

    /// This episode's metrics, in the order of [`STAT_NAMES`].
    pub fn stats(&self) -> Vec<f64> {
        vec![
            self.alpha,
            self.cutoff.value,
            f64::from(u8::from(self.reached)),
            f64::from(u8::from(self.replaced)),
        ]
    }

    /// Writes everything that carries over between episodes.
    pub fn save_state(&self, e: &mut Encoder) {
        e.rng(&self.rng);
        self.cutoff.save(e);
        e.f64(self.alpha);
        e.f32s(&self.goal);
        e.usize(self.at_goal);
        e.opt_u64(self.pending.map(u64::from));
        e.bool(self.replaced);
    }

    /// Restores what [`Omega::save_state`] wrote.
    pub fn load_state(&mut self, d: &mut Decoder<'_>) -> std::io::Result<()> {
        self.rng = d.rng()?;
        self.cutoff.load(d)?;
        self.alpha = d.f64()?;
        self.goal = d.f32s_of("the behavioural goal", self.view.dim)?;
        self.at_goal = d.usize()?;
        self.pending = d.opt_u64()?.map(|x| x != 0);
        self.replaced = d.bool()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
