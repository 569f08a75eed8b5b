//! Wrappers: [`TimeLimit`] (truncation after a number of steps) and [`FrameSkip`]
//! (repeat an action, summing rewards). MuJoCo's no-op settling lives in `dmc`.

use super::{Env, EnvError, EnvSpec, StepResult};

/// Ends episodes with `truncated = true` after `max_steps` steps (unless the task
/// terminated on that step, in which case only `terminated` is set, as in Gymnasium
/// where both may be true; we report both).
pub struct TimeLimit<E: Env> {
    inner: E,
    spec: EnvSpec,
    max_steps: usize,
    t: usize,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `inner`; the spec's `max_episode_steps` becomes `max_steps`.
    pub fn new(inner: E, max_steps: usize) -> Self {
        let mut spec = inner.spec().clone();
        spec.max_episode_steps = max_steps;
        TimeLimit {
            inner,
            spec,
            max_steps,
            t: 0,
        }
    }

    /// Steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.t
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.t = 0;
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> StepResult {
        let mut r = self.inner.step(action);
        self.t += 1;
        if self.t >= self.max_steps {
            r.truncated = true;
        }
        r
    }
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.t = 0;
        self.inner.set_state(state)
    }
    fn save_state(&self, out: &mut crate::persist::Encoder) {
        self.inner.save_state(out)
    }
    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        self.inner.load_state(inp)
    }
}

/// Repeats each action `skip` times; rewards are summed, the last observation is
/// returned, and the repetition stops early when the episode ends.
pub struct FrameSkip<E: Env> {
    inner: E,
    skip: usize,
}

impl<E: Env> FrameSkip<E> {
    /// Wraps `inner` with `skip >= 1` repeats per action.
    pub fn new(inner: E, skip: usize) -> Self {
        FrameSkip {
            inner,
            skip: skip.max(1),
        }
    }
}

impl<E: Env> Env for FrameSkip<E> {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> StepResult {
        let mut total = 0.0;
        let mut last = None;
        for _ in 0..self.skip {
            let r = self.inner.step(action);
            total += r.reward;
            let done = r.terminated || r.truncated;
            last = Some(r);
            if done {
                break;
            }
        }
        let mut r = last.expect("skip >= 1");
        r.reward = total;
        r
    }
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

    /// A counter task: state x, reward = x after the step, terminates at x >= 100.
    struct Counter {
        spec: EnvSpec,
        x: f64,
    }

    impl Counter {
        fn new() -> Self {
            Counter {
                spec: EnvSpec {
                    name: "counter".into(),
                    obs_dim: 1,
                    act_dim: 1,
                    action_low: vec![-1.0],
                    action_high: vec![1.0],
                    obs_low: None,
                    obs_high: None,
                    max_episode_steps: usize::MAX,
                    goal_directed: false,
                    state_names: vec!["x".into()],
                    floor_plan: None,
                },
                x: 0.0,
            }
        }
    }

    impl Env for Counter {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }
        fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
            self.x = 0.0;
            vec![0.0]
        }
        fn step(&mut self, a: &[f64]) -> StepResult {
            self.x += 1.0 + a[0];
            StepResult {
                obs: vec![self.x],
                reward: self.x,
                terminated: self.x >= 100.0,
                truncated: false,
                success: false,
            }
        }
        fn set_state(&mut self, s: &[f64]) -> Result<Vec<f64>, EnvError> {
            self.x = s[0];
            Ok(vec![self.x])
        }
    }

    #[test]
    fn time_limit_truncates_exactly_at_the_limit() {
        let mut e = TimeLimit::new(Counter::new(), 3);
        assert_eq!(e.spec().max_episode_steps, 3);
        e.reset(None);
        assert!(!e.step(&[0.0]).truncated);
        assert!(!e.step(&[0.0]).truncated);
        let r = e.step(&[0.0]);
        assert!(r.truncated && !r.terminated);
        e.reset(None);
        assert!(!e.step(&[0.0]).truncated, "reset restarts the count");
    }

    #[test]
    fn frame_skip_sums_rewards_and_stops_at_termination() {
        let mut e = FrameSkip::new(Counter::new(), 3);
        e.reset(None);
        let r = e.step(&[0.0]);
        assert_eq!(r.obs, vec![3.0]);
        assert_eq!(r.reward, 1.0 + 2.0 + 3.0);
        e.set_state(&[98.0]).unwrap();
        let r = e.step(&[0.0]);
        // 99 then 100 (terminates): the third repeat is not taken.
        assert_eq!(r.obs, vec![100.0]);
        assert_eq!(r.reward, 199.0);
        assert!(r.terminated);
    }
}
