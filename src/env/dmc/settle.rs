//! No-op settling (the paper's "made hard" suite tasks): at every reset, `settle_steps`
//! zero actions let the system come to rest, usually far from reward, before the
//! episode begins.
//!
//! The paper: "we modify the environments by performing 1000 no-op actions at the
//! beginning of each episode in order to settle to a state far from the rewarding
//! region". The authors' release adds: if the reward is still non-zero after settling,
//! reset again, up to 10 times. "After settling" is read here as the reward of the last
//! settling step, i.e. the reward of the state the episode starts in; rewards earned in
//! passing during settling do not count. If every try still rewards, the last one is
//! kept (and counted in [`SettleStats::unsettled`]).

use crate::env::{Env, EnvError, EnvSpec, StepResult};

/// Re-resets allowed after the first try (the release's 10).
pub const MAX_RE_RESETS: usize = 10;

/// Counts gathered over the resets of a [`Settle`] wrapper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SettleStats {
    /// Episodes started (calls of `reset`).
    pub episodes: u64,
    /// Re-resets done because the reward was non-zero after settling, over all episodes.
    pub re_resets: u64,
    /// Episodes that needed at least one re-reset.
    pub episodes_with_re_reset: u64,
    /// Largest number of re-resets in one episode.
    pub max_re_resets: usize,
    /// Episodes that still had a non-zero reward after the last allowed re-reset.
    pub unsettled: u64,
}

/// Settles the wrapped task with zero actions at every reset (see the module docs).
pub struct Settle<E: Env> {
    inner: E,
    steps: usize,
    zeros: Vec<f64>,
    last_re_resets: usize,
    stats: SettleStats,
}

impl<E: Env> Settle<E> {
    /// Wraps `inner`; `steps = 0` disables settling (and the re-reset check).
    pub fn new(inner: E, steps: usize) -> Self {
        let zeros = vec![0.0; inner.spec().act_dim];
        Settle {
            inner,
            steps,
            zeros,
            last_re_resets: 0,
            stats: SettleStats::default(),
        }
    }

    /// Settling steps per try.
    pub fn settle_steps(&self) -> usize {
        self.steps
    }

    /// Re-resets done by the most recent `reset`.
    pub fn last_re_resets(&self) -> usize {
        self.last_re_resets
    }

    /// Counts over all resets so far.
    pub fn stats(&self) -> SettleStats {
        self.stats
    }

    /// The wrapped task.
    pub fn inner(&self) -> &E {
        &self.inner
    }
}

impl<E: Env> Env for Settle<E> {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        let mut obs = self.inner.reset(seed);
        self.stats.episodes += 1;
        self.last_re_resets = 0;
        if self.steps == 0 {
            return obs;
        }
        loop {
            let mut reward = 0.0;
            for _ in 0..self.steps {
                let r = self.inner.step(&self.zeros);
                obs = r.obs;
                reward = r.reward;
            }
            if reward == 0.0 {
                break;
            }
            if self.last_re_resets == MAX_RE_RESETS {
                self.stats.unsettled += 1;
                break;
            }
            self.last_re_resets += 1;
            // Continue the generator's stream: a new initial state, same seed lineage.
            obs = self.inner.reset(None);
        }
        let n = self.last_re_resets;
        self.stats.re_resets += n as u64;
        self.stats.episodes_with_re_reset += u64::from(n > 0);
        self.stats.max_re_resets = self.stats.max_re_resets.max(n);
        obs
    }

    fn step(&mut self, action: &[f64]) -> StepResult {
        self.inner.step(action)
    }

    /// Places the task exactly at `state`, without settling.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.inner.set_state(state)
    }

    fn save_state(&self, out: &mut crate::persist::Encoder) {
        self.inner.save_state(out)
    }

    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        self.inner.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A task whose state after settling rewards for the first `bad` resets: the reward
    /// of a step is 1 while `resets <= bad`, then 0. Counts steps and resets.
    struct Sticky {
        spec: EnvSpec,
        bad: usize,
        resets: usize,
        steps: usize,
        seeds: Vec<Option<u64>>,
    }

    impl Sticky {
        fn new(bad: usize) -> Self {
            Sticky {
                spec: EnvSpec {
                    name: "sticky".into(),
                    obs_dim: 1,
                    act_dim: 2,
                    action_low: vec![-1.0; 2],
                    action_high: vec![1.0; 2],
                    obs_low: None,
                    obs_high: None,
                    max_episode_steps: 1000,
                    goal_directed: false,
                    state_names: vec!["x".into()],
                    floor_plan: None,
                },
                bad,
                resets: 0,
                steps: 0,
                seeds: vec![],
            }
        }
    }

    impl Env for Sticky {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }
        fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
            self.resets += 1;
            self.seeds.push(seed);
            vec![-(self.resets as f64)]
        }
        fn step(&mut self, a: &[f64]) -> StepResult {
            assert_eq!(a, &[0.0, 0.0], "settling uses zero actions");
            self.steps += 1;
            StepResult {
                obs: vec![self.steps as f64],
                reward: if self.resets <= self.bad { 1.0 } else { 0.0 },
                terminated: false,
                truncated: false,
                success: false,
            }
        }
        fn set_state(&mut self, s: &[f64]) -> Result<Vec<f64>, EnvError> {
            Ok(s.to_vec())
        }
    }

    #[test]
    fn settles_with_zero_actions_and_returns_the_last_observation() {
        let mut e = Settle::new(Sticky::new(0), 5);
        assert_eq!(e.reset(Some(3)), vec![5.0]);
        assert_eq!(e.last_re_resets(), 0);
        assert_eq!(e.inner().steps, 5);
        assert_eq!(e.inner().seeds, vec![Some(3)]);
    }

    #[test]
    fn re_resets_while_the_settled_state_rewards() {
        let mut e = Settle::new(Sticky::new(3), 4);
        e.reset(Some(9));
        assert_eq!(e.last_re_resets(), 3);
        assert_eq!(e.inner().steps, 16, "four tries of four steps");
        // Only the first reset takes the seed; re-resets continue the stream.
        assert_eq!(e.inner().seeds, vec![Some(9), None, None, None]);
        let st = e.stats();
        assert_eq!(
            st,
            SettleStats {
                episodes: 1,
                re_resets: 3,
                episodes_with_re_reset: 1,
                max_re_resets: 3,
                unsettled: 0
            }
        );
        e.reset(None);
        assert_eq!(e.last_re_resets(), 0);
        assert_eq!(e.stats().episodes, 2);
        assert_eq!(e.stats().re_resets, 3);
    }

    #[test]
    fn gives_up_after_ten_re_resets() {
        let mut e = Settle::new(Sticky::new(usize::MAX), 2);
        e.reset(None);
        assert_eq!(e.last_re_resets(), MAX_RE_RESETS);
        assert_eq!(e.inner().resets, 1 + MAX_RE_RESETS);
        assert_eq!(e.stats().unsettled, 1);
    }

    #[test]
    fn zero_steps_disable_settling_and_set_state_passes_through() {
        let mut e = Settle::new(Sticky::new(usize::MAX), 0);
        assert_eq!(e.reset(None), vec![-1.0]);
        assert_eq!(e.inner().steps, 0);
        assert_eq!(e.last_re_resets(), 0);
        assert_eq!(e.set_state(&[0.5]).unwrap(), vec![0.5]);
        assert_eq!(e.inner().steps, 0, "no settling after set_state");
    }
}
