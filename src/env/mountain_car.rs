//! MountainCar with a continuous action, with the dynamics of Gym's
//! `MountainCarContinuous-v0`: an under-powered car in a valley must rock back and forth
//! to reach the flag at position 0.45 on the right hill.
//!
//! One step with action `a`: `force = clip(a, -1, 1)`;
//! `speed += force * 0.0015 - 0.0025 * cos(3 * position)`, clipped to `[-0.07, 0.07]`;
//! `position += speed`, clipped to `[-1.2, 0.6]`; at the left bound a negative speed
//! becomes 0. The episode terminates with success when `position >= 0.45` and
//! `speed >= 0`; the reward is `100` then, and every step costs `0.1 * force^2`.
//! The start is position `U(-0.6, -0.4)`, speed 0. The task never truncates: the time
//! limit (80 steps in the paper) is the [`TimeLimit`](super::wrappers::TimeLimit)
//! wrapper's job.
//!
//! Differences from Gym, on purpose: the state is kept in `f64` (Gym rounds it to `f32`
//! after every step); the action cost uses the clipped action (Gym's code squares the raw
//! `action[0]`, which differs only for actions outside `[-1, 1]`; our [`Env`] contract is
//! that out-of-bound actions act as the clipped action); a NaN action counts as 0.

use rand::Rng as _;

use super::{check_state, Env, EnvError, EnvSpec, StepResult};
use crate::rng::Rng;

/// Left bound of the position.
pub const MIN_POSITION: f64 = -1.2;
/// Right bound of the position.
pub const MAX_POSITION: f64 = 0.6;
/// Bound of the speed's magnitude.
pub const MAX_SPEED: f64 = 0.07;
/// Position of the flag.
pub const GOAL_POSITION: f64 = 0.45;
/// Minimum speed at the flag for success.
pub const GOAL_VELOCITY: f64 = 0.0;
/// Engine power per unit of force.
pub const POWER: f64 = 0.0015;
/// Reward on reaching the goal.
pub const GOAL_REWARD: f64 = 100.0;
/// Per-step cost coefficient on the squared (clipped) action.
pub const ACTION_COST: f64 = 0.1;
/// Default episode limit (the paper's).
pub const DEFAULT_MAX_STEPS: usize = 80;

/// The MountainCar task.
pub struct MountainCar {
    spec: EnvSpec,
    rng: Rng,
    position: f64,
    speed: f64,
}

fn seeded(seed: u64) -> Rng {
    crate::rng::stream(seed, "mountaincar")
}

impl MountainCar {
    /// A new task (generator seeded with 0 until the first seeded reset), at position
    /// -0.5 with speed 0.
    pub fn new() -> Self {
        MountainCar {
            spec: EnvSpec {
                name: "mountaincar".into(),
                obs_dim: 2,
                act_dim: 1,
                action_low: vec![-1.0],
                action_high: vec![1.0],
                obs_low: Some(vec![MIN_POSITION, -MAX_SPEED]),
                obs_high: Some(vec![MAX_POSITION, MAX_SPEED]),
                max_episode_steps: DEFAULT_MAX_STEPS,
                goal_directed: true,
                state_names: vec!["position".into(), "speed".into()],
                floor_plan: None,
            },
            rng: seeded(0),
            position: -0.5,
            speed: 0.0,
        }
    }

    /// The current `(position, speed)`.
    pub fn state(&self) -> [f64; 2] {
        [self.position, self.speed]
    }
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for MountainCar {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn save_state(&self, out: &mut crate::persist::Encoder) {
        out.rng(&self.rng);
    }
    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        self.rng = inp.rng()?;
        Ok(())
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(s) = seed {
            self.rng = seeded(s);
        }
        self.position = self.rng.gen_range(-0.6..-0.4);
        self.speed = 0.0;
        vec![self.position, self.speed]
    }

    fn step(&mut self, action: &[f64]) -> StepResult {
        assert_eq!(action.len(), 1, "MountainCar takes 1-D actions");
        let a = action[0];
        let force = if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) };
        let mut speed = self.speed + force * POWER - 0.0025 * (3.0 * self.position).cos();
        speed = speed.clamp(-MAX_SPEED, MAX_SPEED);
        let mut position = (self.position + speed).clamp(MIN_POSITION, MAX_POSITION);
        if position <= MIN_POSITION && speed < 0.0 {
            position = MIN_POSITION;
            speed = 0.0;
        }
        self.position = position;
        self.speed = speed;
        let success = position >= GOAL_POSITION && speed >= GOAL_VELOCITY;
        let mut reward = if success { GOAL_REWARD } else { 0.0 };
        reward -= ACTION_COST * force * force;
        StepResult {
            obs: vec![position, speed],
            reward,
            terminated: success,
            truncated: false,
            success,
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        check_state(
            &self.spec,
            state,
            &[(MIN_POSITION, MAX_POSITION), (-MAX_SPEED, MAX_SPEED)],
        )?;
        let (p, v) = (state[0], state[1]);
        self.position = p;
        self.speed = v;
        Ok(vec![p, v])
    }
}
