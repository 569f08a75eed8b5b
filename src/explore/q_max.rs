//! `Q_max` providers: the optimistic envelope that unknown state-actions are pinned to
//! (paper eq. 2, "value shaping" section and appendix 5).
//!
//! - [`ConstantQMax`]: the goal reward for goal-directed tasks (PointMaze 1, MountainCar
//!   100), `r_max / (1 - gamma)` otherwise (dm_control: 100).
//! - [`MountainCarQMax`] shaping: `Q_max(s) = 100 * gamma^m`, `m = max(0, (0.45 -
//!   position) / 0.07)` (paper eq. 12 as the release implements it; position =
//!   `state[0]`). Anti-shaping: `100 * gamma^(-m)`, highest far from the goal.
//!
//! # How tight is the shaped bound?
//!
//! Speed is clipped to `0.07` and position moves by the speed each step, so from
//! position `p` the goal `0.45` needs at least `t >= m` transitions. The goal reward
//! (at most 100; every step also costs `0.1 a^2 >= 0`) then arrives on transition `t`
//! and is discounted by `gamma^(t - 1)` in `Q(s, a)`, so the sound bound is
//! `Q* <= 100 * gamma^max(0, m - 1)`. The paper's `100 * gamma^m` is lower by a factor
//! `gamma`: e.g. at position 0.38 with speed 0.07 and action 1 the car reaches 0.45 in
//! one step and earns 99.9, above `100 * 0.99 = 99`. The violation is at most a factor
//! `1 / gamma` (1 % at gamma 0.99), harmless in practice; the default follows the
//! paper and the release, and [`MountainCarQMax::strict`] gives the sound variant. The
//! tests check both claims by simulating the dynamics.
//!
//! Anti-shaping grows without bound as the position decreases; nothing caps it (the
//! release caps nothing). Over MountainCar's positions `[-1.2, 0.6]` it stays below
//! `100 * gamma^(-1.65 / 0.07)` (~126.7 at gamma 0.99), which is what
//! [`QMax::upper_bound`] reports.

use std::fmt::Debug;
use std::str::FromStr;

/// An optimistic envelope: a value at each state and a bound over all states.
pub trait QMax: Send + Sync + Debug {
    /// `Q_max(s)` (the same for every action).
    fn value(&self, state: &[f32]) -> f32;
    /// An upper bound of [`QMax::value`] over all states of the task.
    fn upper_bound(&self) -> f32;
    /// Name for logs (`constant`, `shaping`, `anti-shaping`, ...).
    fn name(&self) -> &str;
}

/// The same `Q_max` everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantQMax(pub f32);

impl QMax for ConstantQMax {
    fn value(&self, _state: &[f32]) -> f32 {
        self.0
    }
    fn upper_bound(&self) -> f32 {
        self.0
    }
    fn name(&self) -> &str {
        "constant"
    }
}

/// MountainCar's goal position.
pub const MC_GOAL: f32 = 0.45;
/// MountainCar's speed limit.
pub const MC_MAX_SPEED: f32 = 0.07;
/// MountainCar's lowest position.
pub const MC_MIN_POSITION: f32 = -1.2;
/// MountainCar's goal reward.
pub const MC_GOAL_REWARD: f32 = 100.0;

/// MountainCar value shaping or anti-shaping (position = `state[0]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountainCarQMax {
    /// Discount factor.
    pub gamma: f32,
    /// Goal reward `r_g` (100).
    pub goal_reward: f32,
    /// True: anti-shaping `r_g * gamma^(-m)`.
    pub anti: bool,
    /// True: use the exponent `max(0, m - 1)` (a sound bound, see the module docs)
    /// instead of the paper's `m`.
    pub strict: bool,
}

impl MountainCarQMax {
    /// The paper's value shaping `100 * gamma^m`.
    pub fn shaping(gamma: f32) -> Self {
        MountainCarQMax {
            gamma,
            goal_reward: MC_GOAL_REWARD,
            anti: false,
            strict: false,
        }
    }

    /// The paper's anti-shaping `100 * gamma^(-m)`.
    pub fn anti_shaping(gamma: f32) -> Self {
        MountainCarQMax {
            anti: true,
            ..Self::shaping(gamma)
        }
    }

    /// Value shaping with the sound exponent `max(0, m - 1)`.
    pub fn strict(gamma: f32) -> Self {
        MountainCarQMax {
            strict: true,
            ..Self::shaping(gamma)
        }
    }

    /// The exponent at a position: `m` (or `max(0, m - 1)` when strict).
    pub fn steps(&self, position: f32) -> f32 {
        let m = ((MC_GOAL - position) / MC_MAX_SPEED).max(0.0);
        if self.strict {
            (m - 1.0).max(0.0)
        } else {
            m
        }
    }
}

impl QMax for MountainCarQMax {
    fn value(&self, state: &[f32]) -> f32 {
        let m = self.steps(state.first().copied().unwrap_or(MC_GOAL));
        let e = if self.anti { -m } else { m };
        self.goal_reward * self.gamma.powf(e)
    }
    fn upper_bound(&self) -> f32 {
        if self.anti {
            self.value(&[MC_MIN_POSITION])
        } else {
            self.goal_reward
        }
    }
    fn name(&self) -> &str {
        match (self.anti, self.strict) {
            (true, _) => "anti-shaping",
            (false, false) => "shaping",
            (false, true) => "shaping-strict",
        }
    }
}

/// Which provider, by name (the `explore.q_max_shape` setting): `constant` (needs a
/// value), `shaped`, `shaped-strict`, `antishaped`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QMaxKind {
    /// [`ConstantQMax`].
    #[default]
    Constant,
    /// [`MountainCarQMax::shaping`].
    Shaping,
    /// [`MountainCarQMax::anti_shaping`].
    AntiShaping,
    /// [`MountainCarQMax::strict`].
    ShapingStrict,
}

crate::choices!(QMaxKind, "Q_max shape", {
    Constant = "constant",
    Shaping = "shaped",
    ShapingStrict = "shaped-strict",
    AntiShaping = "antishaped",
});

impl FromStr for QMaxKind {
    type Err = crate::choice::UnknownChoice;
    /// The exact name (as in settings files): one parser, [`crate::choice::Choice`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        <QMaxKind as crate::choice::Choice>::parse_choice(s)
    }
}

impl QMaxKind {
    /// Builds the provider: `constant` uses `value`; the MountainCar ones use `gamma`
    /// (and the goal reward 100).
    pub fn build(self, value: f32, gamma: f32) -> Box<dyn QMax> {
        match self {
            QMaxKind::Constant => Box::new(ConstantQMax(value)),
            QMaxKind::Shaping => Box::new(MountainCarQMax::shaping(gamma)),
            QMaxKind::AntiShaping => Box::new(MountainCarQMax::anti_shaping(gamma)),
            QMaxKind::ShapingStrict => Box::new(MountainCarQMax::strict(gamma)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// MountainCarContinuous dynamics written out here (independent of `env`).
    /// Returns (position, speed, reward, reached goal).
    fn step(p: f64, v: f64, a: f64) -> (f64, f64, f64, bool) {
        let a = a.clamp(-1.0, 1.0);
        let mut v = v + a * 0.0015 - 0.0025 * (3.0 * p).cos();
        v = v.clamp(-0.07, 0.07);
        let mut p = p + v;
        p = p.clamp(-1.2, 0.6);
        if p <= -1.2 && v < 0.0 {
            v = 0.0;
        }
        let done = p >= 0.45 && v >= 0.0;
        let r = if done { 100.0 } else { 0.0 } - 0.1 * a * a;
        (p, v, r, done)
    }

    /// Discounted return and steps of a rollout from (p, v) under `policy`, or None if
    /// the goal is not reached within `limit` steps.
    fn rollout(
        mut p: f64,
        mut v: f64,
        gamma: f64,
        limit: usize,
        mut policy: impl FnMut(f64, f64) -> f64,
    ) -> Option<(f64, usize)> {
        let mut ret = 0.0;
        for t in 0..limit {
            let (p2, v2, r, done) = step(p, v, policy(p, v));
            ret += gamma.powi(t as i32) * r;
            if done {
                return Some((ret, t + 1));
            }
            p = p2;
            v = v2;
        }
        None
    }

    #[test]
    fn shaped_bounds_against_simulated_returns() {
        let gamma = 0.99f32;
        let paper = MountainCarQMax::shaping(gamma);
        let strict = MountainCarQMax::strict(gamma);
        let mut reached = 0;
        let mut paper_violated = false;
        for pi in 0..=60u32 {
            for vi in 0..=14u32 {
                let p = -1.2 + 1.649 * f64::from(pi) / 60.0;
                let v = -0.07 + 0.14 * f64::from(vi) / 14.0;
                let mut r = crate::rng::stream(u64::from(pi * 100 + vi), "qmax");
                let policies: Vec<Box<dyn FnMut(f64, f64) -> f64>> = vec![
                    Box::new(|_, _| 1.0),
                    // energy pumping: push along the speed (a near-optimal swing-up)
                    Box::new(|_, v| if v >= 0.0 { 1.0 } else { -1.0 }),
                    Box::new(|_, v| if v > 0.0 { 1.0 } else { -1.0 }),
                    Box::new(move |_, _| r.gen_range(-1.0..1.0)),
                ];
                for pol in policies {
                    if let Some((ret, t)) = rollout(p, v, f64::from(gamma), 400, pol) {
                        reached += 1;
                        let m = (0.45 - p) / 0.07;
                        assert!(t as f64 >= m - 1e-9, "reached in {t} < m = {m} steps");
                        let s = [p as f32, v as f32];
                        assert!(
                            ret <= f64::from(strict.value(&s)) + 1e-3,
                            "strict bound {} < return {ret} at ({p}, {v})",
                            strict.value(&s)
                        );
                        // The paper's bound holds up to one discount factor.
                        assert!(ret <= f64::from(paper.value(&s)) / f64::from(gamma) + 1e-3);
                        if ret > f64::from(paper.value(&s)) + 1e-3 {
                            paper_violated = true;
                        }
                    }
                }
            }
        }
        assert!(
            reached > 500,
            "too few rollouts reached the goal: {reached}"
        );
        // Hand-worked case from the module docs: one step from (0.38, 0.07) earns 99.9.
        let (p2, _, rw, done) = step(0.38, 0.07, 1.0);
        assert!(done && p2 >= 0.45 && (rw - 99.9).abs() < 1e-9);
        assert!(f64::from(paper.value(&[0.38, 0.07])) < 99.9);
        assert!(
            paper_violated,
            "expected the paper's bound to be exceeded somewhere"
        );
    }

    #[test]
    fn closed_forms_and_bounds() {
        let g = 0.99f32;
        let s = MountainCarQMax::shaping(g);
        let a = MountainCarQMax::anti_shaping(g);
        assert_eq!(s.value(&[0.45, 0.0]), 100.0);
        assert_eq!(s.value(&[0.6, 0.0]), 100.0);
        // position 0.31: m = 2 exactly -> 100 * 0.99^2 = 98.01.
        assert!((s.value(&[0.31, 0.0]) - 98.01).abs() < 1e-3);
        assert!((a.value(&[0.31, 0.0]) - 100.0 / 0.9801).abs() < 1e-3);
        assert!((MountainCarQMax::strict(g).value(&[0.31, 0.0]) - 99.0).abs() < 1e-3);
        assert_eq!(s.upper_bound(), 100.0);
        let ub = a.upper_bound();
        assert!((ub - 100.0 * 0.99f32.powf(-1.65 / 0.07)).abs() < 1e-2 && ub > 126.0);
        for i in 0..=180 {
            let p = -1.2 + i as f32 * 0.01;
            assert!(s.value(&[p]) <= s.upper_bound() && a.value(&[p]) <= ub + 1e-3);
            assert!(s.value(&[p]) <= 100.0 && a.value(&[p]) >= 100.0);
        }
        assert_eq!(ConstantQMax(1.0).value(&[5.0]), 1.0);
        assert_eq!(
            "antishaped".parse::<QMaxKind>().unwrap(),
            QMaxKind::AntiShaping
        );
        assert!("foo"
            .parse::<QMaxKind>()
            .unwrap_err()
            .to_string()
            .contains("shaped, shaped-strict, antishaped"));
    }
}
