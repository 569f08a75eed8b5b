//! Exploration methods behind one trait, [`Explorer`].
//!
//! The agent never knows which method it runs: it calls the explorer's hooks at fixed
//! points of its update and action selection, and each method overrides only the hooks
//! where it differs:
//!
//! | hook | who uses it |
//! |---|---|
//! | [`Explorer::observe_episode`] | DOIE (covering set, scaling), OPIQ (counts) |
//! | [`Explorer::value_bias`] | OptBias (`Q_max` added to the value outputs) |
//! | [`Explorer::shape_rewards`] | reward shaping, OPIQ's count bonus |
//! | [`Explorer::bootstrap_bonus`] | RND, MPE |
//! | [`Explorer::optimistic_values`] | DOIE (`Q+`), OPIQ (`Q + C (N+1)^-M`) |
//! | [`Explorer::optimistic_argmax`] | DOIE (the best `Q+` without every candidate's knownness) |
//! | [`Explorer::train`] | RND, MPE (their predictors) |
//!
//! Evaluation episodes act with [`Phase::Evaluate`], where no method adds optimism
//! (DOIE clips at `Q_max`, as the release does) and no value bias applies.

pub mod doie;
pub use doie_knownness as knownness;
pub mod mpe;
pub mod none;
pub mod normalizer;
pub mod omega;
pub mod opiq;
pub mod opt_bias;
pub mod prediction;
pub mod q_max;
pub mod reward_free;
pub mod reward_shaping;
pub mod rnd;

use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, Episode};

/// Where optimistic values are asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// In the TD target, at the target network's candidate actions of each next state.
    Bootstrap,
    /// In action selection of training episodes, at the online network's candidate
    /// actions.
    Act,
    /// In greedy evaluation, at the online network's candidate actions: no optimism
    /// (DOIE only clips `Q` at `Q_max(s)` when target clipping is on, as the release
    /// does).
    Evaluate,
}

/// Candidate actions of a batch of states and their Q-values, in the layout every
/// agent passes to [`Explorer::optimistic_values`].
#[derive(Debug)]
pub struct Candidates<'a> {
    /// Number of states `n`.
    pub n: usize,
    /// Candidates per state `k` (RBFDQN: the centroids; TD3: 1).
    pub k: usize,
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// `n * obs_dim` states.
    pub states: &'a [f32],
    /// `n * k * act_dim` actions, candidate `j` of state `i` at row `i * k + j`.
    pub actions: &'a [f32],
    /// Per state, when known, a key that names it across calls (in the TD target, the
    /// replay slot of each next state, [`crate::replay::Batch::slots`]; `NO_SLOT` for
    /// none): an explorer may keep work done on a state under its key and start from it
    /// the next time the key comes. A key may be reused by another state (a replay
    /// slot is overwritten once the buffer is full), so what is kept must serve only to
    /// find an answer faster, never change it.
    pub keys: Option<&'a [u32]>,
}

/// What [`Explorer::optimistic_argmax`] does by default: every candidate's value by
/// [`Explorer::optimistic_values`], then each row's argmax. For overrides that fall
/// back to it.
pub fn every_value_argmax<E: Explorer + ?Sized>(
    explorer: &mut E,
    phase: Phase,
    cands: &Candidates<'_>,
    q: &mut [f32],
    best: &mut [(usize, f32)],
) {
    explorer.optimistic_values(phase, cands, q);
    argmax_rows(q, cands.k, best);
}

/// `best[i]` = [`crate::nn::rbf::argmax`] of row `i` of `q` (rows of `k` values).
pub fn argmax_rows(q: &[f32], k: usize, best: &mut [(usize, f32)]) {
    assert_eq!(q.len(), best.len() * k, "rows of k values");
    for (i, b) in best.iter_mut().enumerate() {
        *b = crate::nn::rbf::argmax(&q[i * k..(i + 1) * k]);
    }
}

/// One exploration method. All hooks but [`Explorer::name`] have neutral defaults.
pub trait Explorer: Send {
    /// Method name (for logs).
    fn name(&self) -> &str;

    /// Learns from a finished training episode (called once per episode, after it ends,
    /// with every transition of it).
    fn observe_episode(&mut self, _episode: &Episode) {}

    /// A constant added to every value-network output (OptBias). Default 0.
    fn value_bias(&self) -> f32 {
        0.0
    }

    /// Modifies the batch's training rewards in place (after the agent's reward
    /// clipping): reward shaping, count bonuses.
    fn shape_rewards(&mut self, _batch: &Batch, _rewards: &mut [f32]) {}

    /// Writes a bonus per transition that the agent adds to the bootstrap value of the
    /// next state, inside `gamma * (1 - terminal) * (...)`. `bonus` starts zeroed.
    /// Return false (the default) when the method adds none, so the agent can skip it.
    fn bootstrap_bonus(&mut self, _batch: &Batch, _bonus: &mut [f32]) -> bool {
        false
    }

    /// Whether [`Explorer::optimistic_values`] changes anything in this phase (lets
    /// the agent skip the call).
    fn is_optimistic(&self, _phase: Phase) -> bool {
        false
    }

    /// Turns the candidates' Q-values (`n * k`, row-major) into optimistic values in
    /// place.
    fn optimistic_values(&mut self, _phase: Phase, _cands: &Candidates<'_>, _q: &mut [f32]) {}

    /// The best candidate of each state under the optimistic values: `best[i]` gets
    /// the index and value of the first largest of [`Explorer::optimistic_values`]'s
    /// values in state `i`'s row, as [`crate::nn::rbf::argmax`] picks it, for agents
    /// that need only that (RBFDQN's TD target and action). `q` holds the agent's
    /// values and is left unspecified. The default computes every value; DOIE overrides
    /// it to search exactly only the candidates that may win (the same answers).
    fn optimistic_argmax(
        &mut self,
        phase: Phase,
        cands: &Candidates<'_>,
        q: &mut [f32],
        best: &mut [(usize, f32)],
    ) {
        every_value_argmax(self, phase, cands, q, best);
    }

    /// Trains the method's own models on the agent's batch (once per agent update).
    fn train(&mut self, _batch: &Batch) {}

    /// Numbers to log after an episode (name, value), e.g. the covering-set size.
    fn episode_stats(&self) -> Vec<(String, f64)> {
        Vec::new()
    }

    /// Column names of [`Explorer::episode_stats`], fixed for the whole run (so the
    /// metrics header is known before the first episode).
    fn stat_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Saves whatever a later inspection needs (e.g. the covering set and its scaling)
    /// into the run folder at the end of a run.
    fn save(&self, _dir: &std::path::Path) -> std::io::Result<()> {
        Ok(())
    }

    /// Writes everything the method learned or counted so far (models, optimisers,
    /// running statistics, covering sets, counts), for a checkpoint taken between
    /// episodes. A method with such state must write it: a resumed run must continue
    /// exactly as an uninterrupted one (the resume tests check every method).
    fn save_state(&self, _out: &mut Encoder) {}

    /// Restores what [`Explorer::save_state`] wrote, for an explorer built from the
    /// same settings.
    fn load_state(&mut self, _inp: &mut Decoder<'_>) -> std::io::Result<()> {
        Ok(())
    }
}
