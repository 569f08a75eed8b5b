//! Reward-free exploration (`run.reward_free`, the release's `--ignore_reward`): any
//! explorer, with the extrinsic reward taken out of every update. The batch's rewards
//! reach the agent's update only through [`Explorer::shape_rewards`], which this
//! wrapper zeroes before the wrapped method adds its own terms (a shaping term, a count
//! bonus), so the agent learns from the method's optimism and bonuses alone and the
//! run's result is the coverage it reaches. Every other hook is the wrapped method's.

use super::{Candidates, Explorer, Phase};
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};

/// An explorer whose updates see no extrinsic reward.
pub struct RewardFree(pub Box<dyn Explorer>);

impl Explorer for RewardFree {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn observe_episode(&mut self, episode: &Episode) {
        self.0.observe_episode(episode)
    }
    fn value_bias(&self) -> f32 {
        self.0.value_bias()
    }
    fn shape_rewards(&mut self, batch: &Batch, rewards: &mut [f32]) {
        rewards.fill(0.0);
        self.0.shape_rewards(batch, rewards)
    }
    fn bootstrap_bonus(&mut self, batch: &Batch, bonus: &mut [f32]) -> bool {
        self.0.bootstrap_bonus(batch, bonus)
    }
    fn is_optimistic(&self, phase: Phase) -> bool {
        self.0.is_optimistic(phase)
    }
    fn optimistic_values(&mut self, phase: Phase, cands: &Candidates<'_>, q: &mut [f32]) {
        self.0.optimistic_values(phase, cands, q)
    }
    fn optimistic_argmax(
        &mut self,
        phase: Phase,
        cands: &Candidates<'_>,
        q: &mut [f32],
        best: &mut [(usize, f32)],
    ) {
        self.0.optimistic_argmax(phase, cands, q, best)
    }
    fn train(&mut self, batch: &Batch) {
        self.0.train(batch)
    }
    fn episode_stats(&self) -> Vec<(String, f64)> {
        self.0.episode_stats()
    }
    fn stat_names(&self) -> Vec<String> {
        self.0.stat_names()
    }
    fn save(&self, dir: &std::path::Path) -> std::io::Result<()> {
        self.0.save(dir)
    }
    fn save_state(&self, out: &mut Encoder) {
        self.0.save_state(out)
    }
    fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        self.0.load_state(inp)
    }
}
