//! Every setting of a run, declared once: section, name, type, default, allowed range
//! and description. The sections are `[run]` (the schedule), `[env]` (the task's
//! wrappers), `[agent]` (the base agent's networks and update), `[replay]` (the buffer
//! and its minibatches), `[noise]` (the training episodes' policy noise), `[explore]`
//! (the exploration method, `Q_max` and the state-action metric) and one section per
//! method's own keys (`[explore.doie]`, `[explore.opiq]`, ...). Defaults apply before
//! the task and method presets ([`crate::experiment::presets`]).
//!
//! The named choices of settings (agent kinds, explorer kinds, methods, and the names
//! under which kernels, scalings, `Q_max` shapes and potentials are chosen) are here
//! too, as enums.

use super::schema::{
    choice, float, int, int_to, nonneg, nonneg_f32, pos, pos_f32, pos_or_inf, real, PerDim,
    MAX_THREADS,
};
use crate::choices;
use crate::env::Task;
use crate::explore::knownness::{Kernel, ScalingMode};
use crate::explore::q_max::QMaxKind;
use crate::explore::reward_shaping::Potential;

/// The base agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentKind {
    /// RBFDQN ([`crate::agent::rbfdqn`]).
    Rbfdqn,
    /// TD3 ([`crate::agent::td3`]).
    Td3,
    /// DDPG of `mrl` ([`crate::agent::ddpg`]), goal-conditioned runs (MEGA, OMEGA).
    Ddpg,
    /// Uniform random actions, no learning.
    Random,
}
choices!(AgentKind, "agent kind", { Rbfdqn = "rbfdqn", Td3 = "td3", Ddpg = "ddpg", Random = "random" });

/// The exploration method behind the agent's [`crate::explore::Explorer`] hooks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExploreKind {
    /// No directed exploration.
    None,
    /// DOIE: knownness-weighted optimism.
    Doie,
    /// OptBias: `Q_max` added to the value outputs.
    OptBias,
    /// Potential-based reward shaping (MountainCar).
    RewardShaping,
    /// Random network distillation: a bonus in the bootstrap.
    Rnd,
    /// Model prediction error: a bonus in the bootstrap.
    Mpe,
    /// OPIQ: count bonus and count-based optimism.
    Opiq,
    /// MEGA's goal choice (goal-conditioned DDPG with relabelling; `[omega]`).
    Mega,
    /// OMEGA: MEGA's goal choice mixed with the task's goal (`[omega]`).
    Omega,
}
choices!(ExploreKind, "explorer kind", {
    None = "none",
    Doie = "doie",
    OptBias = "opt_bias",
    RewardShaping = "reward_shaping",
    Rnd = "rnd",
    Mpe = "mpe",
    Opiq = "opiq",
    Mega = "mega",
    Omega = "omega",
});

/// The policy noise of training episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseKind {
    /// A uniform random action with probability `episode^(-1/epsilon_decay)`.
    EGreedy,
    /// The greedy action plus Gaussian noise.
    Gaussian,
    /// The (optimistic, where the explorer is) greedy action.
    Greedy,
}
choices!(NoiseKind, "policy noise", {
    EGreedy = "e_greedy",
    Gaussian = "gaussian",
    Greedy = "greedy",
});

/// What a run does when its loss or Q becomes non-finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnDivergence {
    /// Stop with an error naming the episode (the rows so far are kept).
    Stop,
    /// Go on and mark the run (`diverged_at` in the summary).
    Warn,
}
choices!(OnDivergence, "divergence handling", { Stop = "stop", Warn = "warn" });

/// A method preset: the named combination of agent and explorer that a run is built
/// from (see [`crate::experiment::presets::method_preset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// The base agent with its policy noise (e-greedy, or the task's Gaussian), no
    /// directed exploration. Also accepted as `rbfdqn`.
    EGreedy,
    /// Uniform random actions.
    Random,
    /// DOIE.
    Doie,
    /// DOIE with MountainCar value shaping.
    DoieShaped,
    /// DOIE with MountainCar anti-shaping.
    DoieAntishaped,
    /// Reward shaping.
    RewardShaping,
    /// OptBias.
    OptBias,
    /// RND.
    Rnd,
    /// MPE.
    Mpe,
    /// OPIQ.
    Opiq,
    /// MEGA (Pitis et al. 2020) on goal-conditioned DDPG.
    Mega,
    /// OMEGA (Pitis et al. 2020): MEGA mixed with the task's goal.
    Omega,
}
choices!(Method, "method", {
    EGreedy = "e-greedy",
    Random = "random",
    Doie = "doie",
    DoieShaped = "doie-shaped",
    DoieAntishaped = "doie-antishaped",
    RewardShaping = "reward-shaping",
    OptBias = "opt-bias",
    Rnd = "rnd",
    Mpe = "mpe",
    Opiq = "opiq",
    Mega = "mega",
    Omega = "omega",
} aliases { EGreedy = "rbfdqn" });

impl Method {
    /// One line on what the method does.
    pub fn doc(self) -> &'static str {
        match self {
            Method::EGreedy => {
                "RBFDQN with e-greedy (or the task's Gaussian) noise, no directed exploration"
            }
            Method::Random => "uniform random actions, no learning",
            Method::Doie => {
                "DOIE: knownness over an epsilon-covering set, optimistic Q+ in bootstrapping and acting"
            }
            Method::DoieShaped => {
                "DOIE with MountainCar value shaping Q_max(s) = 100 gamma^m (mountaincar only)"
            }
            Method::DoieAntishaped => {
                "DOIE with MountainCar anti-shaping Q_max(s) = 100 gamma^-m (mountaincar only)"
            }
            Method::RewardShaping => {
                "RBFDQN with potential-based reward shaping, alpha 10 (mountaincar only)"
            }
            Method::OptBias => "OptBias: Q_max added to the value network's outputs",
            Method::Rnd => "RND: random network distillation error of s' added in the bootstrap",
            Method::Mpe => "MPE: error of a learned residual dynamics model added in the bootstrap",
            Method::Opiq => {
                "OPIQ: count bonus beta/sqrt(N) and optimism C/(N+1)^M on hypercube counts"
            }
            Method::Mega => {
                "MEGA: goal-conditioned DDPG with relabelling pursuing the least dense achieved goal whose Q passes a cutoff (pointmaze)"
            }
            Method::Omega => {
                "OMEGA: MEGA, keeping the task's goal with probability alpha = 1/max(b + log p_dg - log p_ag, 1) (pointmaze)"
            }
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(crate::choice::Choice::name(*self))
    }
}

super::schema::settings_section! {
    /// `[run]`: what is run and its schedule.
    RunSettings, "run" {
        /// task to train on
        task: Task = Task::PointMaze, choice::<Task>();
        /// method preset the run was built from (informational once resolved)
        method: Method = Method::Doie, choice::<Method>();
        /// seed of every random stream of the run
        seed: u64 = 0, int(0);
        /// training episodes
        episodes: usize = 300, int(1);
        /// gradient updates after each training episode
        updates_per_episode: usize = 100, int(0);
        /// greedy evaluation episodes after each training episode (no optimism; DOIE clips at Q_max as the release does)
        eval_episodes: usize = 5, int(0);
        /// radius of the epsilon-cover of visited (scaled) states that measures exploration amount
        exploration_radius: f64 = 0.05, pos();
        /// write every visited training state to visited.csv
        save_visited: bool = true, bool_kind();
        /// also write TensorBoard scalars of every metrics column, step = episode, to tensorboard/events.out.tfevents.* in the run folder as episodes finish (a resumed run adds a file); changes nothing else
        tensorboard: bool = false, bool_kind();
        /// write checkpoint.bin (the whole run's state: networks, optimisers, replay, explorer, random streams) at the end
        checkpoint: bool = true, bool_kind();
        /// also write checkpoint.bin every this many episodes, so `doie train --resume` can continue an interrupted run (0: only at the end; none when run.checkpoint = false)
        checkpoint_every: usize = 50, int(0);
        /// threads of one run's updates (0: every core; `sweep --jobs N` with N > 1 gives each run 1; at most 4 times the machine's cores); results are the same for every count
        threads: usize = 0, int_to(0, MAX_THREADS as i64);
        /// a non-finite loss or Q: stop with an error naming the episode, or warn (go on and mark the run's summary)
        on_divergence: OnDivergence = OnDivergence::Stop, choice::<OnDivergence>();
        /// reward-free exploration (the release's --ignore_reward): updates see no extrinsic reward, only the explorer's optimism and bonuses; coverage is the result
        reward_free: bool = false, bool_kind();
        /// a second agent, trained on the extrinsic reward alone from the same replay batches (no optimism, no bonus), is the one evaluated (the release's --evaluation_agent)
        evaluation_agent: bool = false, bool_kind();
    }
}

super::schema::settings_section! {
    /// `[env]`: the task's wrappers.
    EnvSettings, "env" {
        /// episode limit in agent steps (after frame skip)
        max_episode_steps: usize = 1000, int_to(1, 1_000_000);
        /// repeat each action this many times, rewards summed (times env.max_episode_steps at most 1000000 base steps)
        frame_skip: usize = 1, int_to(1, 1000);
        /// no-op settling steps at reset (MuJoCo tasks; 0 disables)
        settle_steps: usize = 0, int_to(0, 1_000_000);
    }
}

super::schema::settings_section! {
    /// `[agent]`: the base agent's networks and update.
    AgentSettings, "agent" {
        /// base agent
        kind: AgentKind = AgentKind::Rbfdqn, choice::<AgentKind>();
        /// hidden width H of the networks
        hidden: usize = 512, int(1);
        /// hidden layers of the value network (RBFDQN) or of each critic (TD3)
        value_layers: usize = 3, int(1);
        /// RBF centroids N
        centroids: usize = 20, int(1);
        /// RBF temperature beta
        temperature: f64 = 1.0, pos();
        /// value-side learning rate (RMSprop; RBFDQN's value network, TD3's critics)
        lr_value: f64 = 5e-4, pos();
        /// location-side learning rate (RMSprop)
        lr_location: f64 = 5e-5, pos();
        /// dropout probability in the location network
        dropout: f64 = 0.4, float(0.0, 0.99);
        /// Polyak rate of the target network
        tau: f64 = 0.005, float(0.0, 1.0);
        /// discount factor
        gamma: f64 = 0.99, float(0.0, 1.0);
        /// rewards clipped to +-reward_clip in updates (inf: no clipping)
        reward_clip: f64 = 20.0, pos_or_inf();
        /// TD3: the actor's learning rate (RMSprop; release 1e-4)
        lr_actor: f64 = 1e-4, pos();
        /// TD3: standard deviation of the target policy smoothing noise
        policy_noise: f64 = 0.2, nonneg();
        /// TD3: the target policy noise is clipped to +-noise_clip
        noise_clip: f64 = 0.5, nonneg();
    }
}

super::schema::settings_section! {
    /// `[replay]`: the replay buffer and its minibatches.
    ReplaySettings, "replay" {
        /// minibatch size of each update
        batch_size: usize = 256, int(1);
        /// replay capacity (transitions)
        buffer_size: usize = 500_000, int(1);
    }
}

super::schema::settings_section! {
    /// `[noise]`: the policy noise of training episodes.
    NoiseSettings, "noise" {
        /// training-episode policy noise: e_greedy (uniform action with prob episode^(-1/epsilon_decay)), gaussian, or greedy
        kind: NoiseKind = NoiseKind::EGreedy, choice::<NoiseKind>();
        /// e-greedy: random-action probability is episode^(-1/epsilon_decay) (release: 2.75)
        epsilon_decay: f64 = 2.75, pos();
        /// gaussian noise: standard deviation per action dimension
        gaussian_std: f64 = 0.05, nonneg();
        /// gaussian noise: clip noisy actions to the bounds (the release does not)
        gaussian_clip: bool = false, bool_kind();
    }
}

super::schema::settings_section! {
    /// `[explore]`: the exploration method, its optimistic envelope, and the
    /// state-action metric that DOIE's knownness and OPIQ's counts share.
    ExploreSettings, "explore" {
        /// exploration method
        kind: ExploreKind = ExploreKind::None, choice::<ExploreKind>();
        /// optimistic envelope Q_max of DOIE and OptBias (goal reward, or r_max / (1 - gamma))
        q_max: f64 = 100.0, real();
        /// constant Q_max, or MountainCar value shaping 100 gamma^m (shaped: the paper's m; shaped-strict: max(0, m-1), a sound bound) / anti-shaping 100 gamma^-m
        q_max_shape: QMaxKind = QMaxKind::Constant, choice::<QMaxKind>();
        /// scale factors of the state-action metric per state then action dimension (action ones are multiplied by alpha; one number applies to all)
        bound_scale: PerDim = PerDim::All(1.0), super::schema::Kind::PerDim;
        /// action scaling alpha of the state-action metric
        alpha: f64 = 1.0, pos();
        /// scaling of the state-action metric: fixed (bound_scale, alpha) or adaptive (appendix 2)
        scaling: ScalingMode = ScalingMode::Fixed, choice::<ScalingMode>();
        /// warm-up: knownness (and OPIQ's counts) are 0 until this many covering-set points (epsilon > 0) or observed points (epsilon = 0) exist (release: 10)
        min_points: usize = 10, int(0);
    }
}

super::schema::settings_section! {
    /// `[explore.doie]`: DOIE's knownness and blend.
    DoieSettings, "explore.doie" {
        /// knownness lengthscale d0
        d0: f64 = 1.0, pos_f32();
        /// covering radius epsilon (0 keeps every distinct point: exact knownness)
        epsilon: f64 = 0.0, nonneg_f32();
        /// knownness kernel of the distance
        kernel: Kernel = Kernel::Polynomial, choice::<Kernel>();
        /// clip Q to Q_max before the optimistic blend (the release always does)
        clip_targets: bool = true, bool_kind();
        /// knownness over the state alone (the release's --only_state_knownness, an ablation): every action of a state is as known as the state
        state_only_knownness: bool = false, bool_kind();
    }
}

super::schema::settings_section! {
    /// `[explore.reward_shaping]`: potential-based reward shaping (MountainCar).
    RewardShapingSettings, "explore.reward_shaping" {
        /// weight of the potential-based term
        alpha: f64 = 10.0, nonneg();
        /// potential: progress V=-|x-x_g| (rewards progress) or paper V=|x-x_g| (as printed)
        potential: Potential = Potential::Progress, choice::<Potential>();
    }
}

super::schema::settings_section! {
    /// `[explore.rnd]`: random network distillation.
    RndSettings, "explore.rnd" {
        /// multiplier of the normalised prediction error added in the bootstrap
        scaling: f64 = 0.01, nonneg();
    }
}

super::schema::settings_section! {
    /// `[explore.mpe]`: model prediction error.
    MpeSettings, "explore.mpe" {
        /// multiplier of the model's prediction error added in the bootstrap
        scaling: f64 = 0.01, nonneg();
        /// normalise the errors per dimension by running statistics (the paper: Hopper only)
        normalize: bool = false, bool_kind();
    }
}

super::schema::settings_section! {
    /// `[explore.predictor]`: the learned predictor that RND and MPE share.
    PredictorSettings, "explore.predictor" {
        /// hidden width of RND's and MPE's networks (release: 128)
        hidden: usize = 128, int(1);
        /// Adam learning rate of their predictors (release: PyTorch's 1e-3)
        lr: f64 = 1e-3, pos();
    }
}

super::schema::settings_section! {
    /// `[explore.opiq]`: OPIQ's counts, bonus and optimism.
    OpiqSettings, "explore.opiq" {
        /// side of the hypercubes counts are kept in (the paper's d0 for OPIQ), in the normalised space of explore.bound_scale, explore.alpha and explore.scaling
        cell: f64 = 0.1, pos();
        /// weight beta of the count bonus beta / sqrt(N(s, a))
        beta: f64 = 0.001, nonneg();
        /// weight C of the optimism C / (N + 1)^M in bootstrapping and acting
        c: f64 = 0.001, nonneg();
        /// exponent M of the optimism (paper 2, release 5)
        exponent: f64 = 2.0, pos();
        /// add the count bonus inside the bootstrap term (release) instead of to the reward (paper)
        bonus_in_bootstrap: bool = false, bool_kind();
    }
}

super::schema::settings_section! {
    /// `[omega]`: MEGA's and OMEGA's goal-conditioned agent (`agent.kind = "ddpg"`), its
    /// relabelling and goal choice (`mrl`'s `protoge_config` and `train_mega.py`).
    OmegaSettings, "omega" {
        /// achieved goals drawn from the replay as candidate behavioural goals at each episode start
        candidates: usize = 100, int_to(1, 100_000);
        /// achieved goals the Gaussian KDE is fitted to at each episode start
        kde_samples: usize = 10_000, int_to(1, 10_000_000);
        /// desired goals OMEGA's alpha is estimated on
        alpha_samples: usize = 1_000, int_to(1, 10_000_000);
        /// KDE bandwidth on standardised achieved goals
        bandwidth: f64 = 0.1, pos();
        /// OMEGA's b in alpha = 1 / max(b + mean log p_dg - mean log p_ag, 1)
        beta: f64 = -3.0, real();
        /// initial (and largest) Q cutoff of candidate goals
        initial_cutoff: f64 = -3.0, real();
        /// probability of a uniform random action in training episodes (eexplore)
        random_action: f64 = 0.1, float(0.0, 1.0);
        /// added to the random-action probability per step spent within the threshold of the behavioural goal (go_eexplore)
        go_explore: f64 = 0.1, float(0.0, 1.0);
        /// standard deviation of the Gaussian action noise, in units of the action bound
        action_noise: f64 = 0.1, nonneg();
        /// the first this many transitions act uniformly at random (initial_explore)
        initial_random: usize = 5_000, int(0);
        /// no update until the replay holds this many transitions (warm_up)
        warm_up: usize = 2_500, int(0);
        /// only future relabelling until this many transitions (future_warm_up)
        future_warm_up: usize = 25_000, int(0);
        /// updates after each episode: one per step of the episode (mrl: one per environment step) instead of run.updates_per_episode
        updates_per_step: bool = false, bool_kind();
        /// relabelling share of the transition's own behavioural goal
        relabel_real: f64 = 1.0, nonneg();
        /// relabelling share of a later achieved goal of the same trajectory
        relabel_future: f64 = 4.0, nonneg();
        /// relabelling share of a random transition's desired goal (mrl's "actual")
        relabel_desired: f64 = 3.0, nonneg();
        /// relabelling share of a random transition's achieved goal
        relabel_achieved: f64 = 1.0, nonneg();
        /// relabelling share of a random transition's behavioural goal
        relabel_behavioural: f64 = 1.0, nonneg();
        /// Polyak averaging of the targets (rate agent.tau) every this many updates
        target_every: usize = 40, int(1);
        /// weight of the actor's L2 penalty on actions / bound
        action_l2: f64 = 0.1, nonneg();
        /// gradient values clipped to +-grad_clip (0: none)
        grad_clip: f64 = 5.0, nonneg();
        /// normalised inputs clipped to +-obs_clip
        obs_clip: f64 = 5.0, pos();
        /// clip TD targets to (-1/(1-gamma), 0), the range of -1/0 rewards
        clip_targets: bool = true, bool_kind();
        /// scale of the critic head's orthogonal initialisation (ours: 1; --profile mrl: mrl's layer_init 0.1)
        critic_head_scale: f64 = 1.0, nonneg();
    }
}

super::schema::choice_settings!(
    Task,
    Method,
    AgentKind,
    ExploreKind,
    NoiseKind,
    OnDivergence,
    Kernel,
    ScalingMode,
    QMaxKind,
    Potential,
);

const fn bool_kind() -> super::schema::Kind {
    super::schema::Kind::Bool
}
