//! Potential-based reward shaping for MountainCar (paper appendix 6; Ng, Harada and
//! Russell 1999): the training reward becomes `r + alpha * (gamma * V(s') - V(s))`,
//! `alpha = 10`, with a potential of the position's distance to the goal `0.45`.
//!
//! # The sign
//!
//! The paper writes `V(s) = |s - s_g|`, which is *largest far from the goal*: with it
//! the shaping term pays for moving away from the goal, the opposite of the
//! "proportional to the progress made towards the goal" the text describes. The
//! default here is the potential that rewards progress, `V(s) = -|position - 0.45|`;
//! the literal formula stays reachable as [`Potential::PaperLiteral`]. (The release has
//! no reward-shaping code, so there is nothing else to follow.)
//!
//! # Terminal transitions
//!
//! For the shaping to leave the optimal policy unchanged in an episodic task, the
//! potential of a terminal state must be 0 (otherwise reaching the goal earns a
//! spurious `gamma * V(goal)`): by default, when the transition is terminal
//! (`terminated`, not a time-limit truncation) `V(s') = 0` is used. Truncated
//! transitions keep `gamma * V(s')`, since the episode would have continued. With the
//! default potential `V` is at most ~0.15 at the goal anyway, so the difference is
//! small; [`RewardShaping::zero_terminal_potential`] turns it off.

use super::Explorer;
use crate::replay::Batch;

/// MountainCar's goal position.
const GOAL: f32 = 0.45;

/// Which potential of the position `p = state[0]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Potential {
    /// `V(s) = -|p - 0.45|`: rewards progress towards the goal (default).
    #[default]
    Progress,
    /// `V(s) = |p - 0.45|`, the paper's formula as written (rewards moving away).
    PaperLiteral,
}

crate::choices!(Potential, "shaping potential", { Progress = "progress", PaperLiteral = "paper" });

impl Potential {
    /// `V(s)` at a state (position = `state[0]`).
    pub fn value(self, state: &[f32]) -> f32 {
        let d = (state[0] - GOAL).abs();
        match self {
            Potential::Progress => -d,
            Potential::PaperLiteral => d,
        }
    }
}

/// Potential-based reward shaping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardShaping {
    /// Shaping weight `alpha` (paper: 10).
    pub alpha: f32,
    /// Discount factor `gamma`.
    pub gamma: f32,
    /// The potential.
    pub potential: Potential,
    /// Use `V(s') = 0` on terminal transitions (default true).
    pub zero_terminal_potential: bool,
}

impl RewardShaping {
    /// The paper's setting (`alpha = 10`) with the progress potential.
    pub fn new(gamma: f32) -> Self {
        RewardShaping {
            alpha: 10.0,
            gamma,
            potential: Potential::Progress,
            zero_terminal_potential: true,
        }
    }

    /// The shaping term `alpha * (gamma * V(s') - V(s))` of one transition.
    pub fn bonus(&self, s: &[f32], s2: &[f32], terminal: bool) -> f32 {
        let v2 = if terminal && self.zero_terminal_potential {
            0.0
        } else {
            self.potential.value(s2)
        };
        self.alpha * (self.gamma * v2 - self.potential.value(s))
    }
}

impl Explorer for RewardShaping {
    fn name(&self) -> &str {
        "reward_shaping"
    }

    fn shape_rewards(&mut self, batch: &Batch, rewards: &mut [f32]) {
        let o = batch.obs_dim;
        for (j, r) in rewards.iter_mut().enumerate().take(batch.size) {
            let s = &batch.states[j * o..(j + 1) * o];
            let s2 = &batch.next_states[j * o..(j + 1) * o];
            *r += self.bonus(s, s2, batch.terminals[j] > 0.5);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::Episode;

    #[test]
    fn shaped_rewards_on_hand_worked_numbers() {
        let mut ep = Episode::new(2, 1);
        ep.push(&[-0.55, 0.0], &[1.0], -0.1, &[-0.45, 0.01], false); // progress 0.1
        ep.push(&[-0.45, 0.0], &[1.0], -0.1, &[-0.55, 0.01], false); // regress 0.1
        ep.push(&[0.44, 0.05], &[1.0], 99.9, &[0.49, 0.05], true); // goal
        let batch = Batch::from_episode(&ep);
        let mut sh = RewardShaping::new(0.99);
        let mut r = batch.rewards.clone();
        sh.shape_rewards(&batch, &mut r);
        // 10 * (0.99 * -0.9 - -1.0) = 1.09; 10 * (0.99 * -1.0 + 0.9) = -0.9;
        // terminal: 10 * (0 - (-0.01)) = 0.1.
        assert!((r[0] - (-0.1 + 1.09)).abs() < 1e-5, "{}", r[0]);
        assert!((r[1] - (-0.1 - 0.9)).abs() < 1e-5, "{}", r[1]);
        assert!((r[2] - (99.9 + 0.1)).abs() < 1e-4, "{}", r[2]);
        // The literal paper potential flips the sign of the progress reward.
        sh.potential = Potential::PaperLiteral;
        let mut r = batch.rewards.clone();
        sh.shape_rewards(&batch, &mut r);
        assert!((r[0] - (-0.1 + 10.0 * (0.99 * 0.9 - 1.0))).abs() < 1e-5);
    }

    #[test]
    fn potential_terms_telescope_along_an_episode() {
        // Sum of gamma^t * F_t = gamma^T V(s_T) - V(s_0) (with V(s_T) = 0 at a terminal).
        let sh = RewardShaping::new(0.9);
        let pos = [-0.5f32, -0.6, -0.4, -0.1, 0.2, 0.5];
        let mut total = 0.0f64;
        for t in 0..5 {
            let f = sh.bonus(&[pos[t]], &[pos[t + 1]], t == 4);
            total += 0.9f64.powi(t as i32) * f64::from(f);
        }
        let want = 10.0 * (0.0 - f64::from(Potential::Progress.value(&[pos[0]])));
        assert!((total - want).abs() < 1e-4, "{total} vs {want}");
    }
}
