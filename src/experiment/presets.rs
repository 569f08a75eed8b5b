//! Presets: the paper's settings for each task and method, applied to typed settings that the
//! settings model ([`super::settings`]) checks.
//!
//! A run's raw settings are, in order of precedence (last wins): the declared
//! defaults, the task preset ([`task_preset`]), the method preset ([`method_preset`]),
//! a config file, and `--set` overrides.
//!
//! Where the paper's tables (Appendix 4, Table 1) and the authors' released parameter
//! files differ, the [`Profile::Paper`] presets follow the paper and
//! [`Profile::Release`] the release's parameter files (`rbfdqn/rbf_hyper_parameters/*.hyper`):
//!
//! | task | setting | paper | release |
//! |---|---|---|---|
//! | pendulum | updates per episode | 1000 | 100 |
//! | ball_in_cup | updates per episode | 1000 | 100 |
//! | mountaincar | updates per episode | 1000 | 200 |
//! | mountaincar | DOIE d0 | 0.3 | 0.25 |
//! | hopper | DOIE epsilon | 0.25 | 0.6 |
//! | hopper | DOIE alpha | 2.0 | 1.0 |
//! | pendulum, acrobot, ball_in_cup | adaptive scaling | yes | no |
//!
//! [`Profile::Release`] also takes the baselines' numbers from the release's run
//! commands (`commands.txt`) where they differ from the paper's tables:
//!
//! | task | method | setting | paper | release |
//! |---|---|---|---|---|
//! | pointmaze | OPIQ | cell side, C | 0.1, 0.001 | 0.01, 0.01 |
//! | hopper (RBFDQN and TD3) | OPIQ | C | 0.001 | 0.0001 |
//! | hopper, TD3 | OPIQ | cell side | 0.5 | 0.3 |
//! | pendulum, acrobot / ball_in_cup | OPIQ | episodes (1000 updates each) | 300 | 600 / 350 |
//! | pendulum, acrobot, ball_in_cup | MPE | normalised | no | yes |
//! | acrobot / hopper | MPE | scaling | 3.0 / 0.003 | 0.01 / 0.0001 |
//! | hopper, TD3 | RND | scaling | 0.003 | 0.01 |
//! | hopper, TD3 | DOIE | alpha | 2.0 | 1.0 |

use super::settings::schema::PerDim;
use super::settings::{AgentKind, ExploreKind, Method, NoiseKind, UncheckedSettings};
use crate::env::Task;
use crate::explore::knownness::ScalingMode;
use crate::explore::q_max::QMaxKind;

/// Which source of numbers the presets follow where paper and release differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Profile {
    /// The paper's tables.
    #[default]
    Paper,
    /// The authors' released parameter files.
    Release,
    /// The paper's tables, and for MEGA and OMEGA `mrl`'s `protoge_config` as the
    /// OMEGA authors ran it (batch 2000, one update per step; see [`method_preset`]).
    Mrl,
}
crate::choices!(Profile, "profile", { Paper = "paper", Release = "release", Mrl = "mrl" });

impl std::str::FromStr for Profile {
    type Err = crate::choice::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        <Profile as crate::choice::Choice>::parse_choice(s)
    }
}

impl std::fmt::Display for Profile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(crate::choice::Choice::name(*self))
    }
}

/// Applies the task preset (the paper's Appendix 4, Table 1; the release's files under
/// [`Profile::Release`]).
pub fn task_preset(s: &mut UncheckedSettings, task: Task, profile: Profile) {
    let paper = profile != Profile::Release;
    s.run.task = task;
    let (run, env, agent, explore) = (&mut s.run, &mut s.env, &mut s.agent, &mut s.explore);
    match task {
        Task::PointMaze => {
            run.episodes = 2000;
            run.updates_per_episode = 100;
            env.max_episode_steps = 50;
            agent.lr_value = 2.5e-4;
            agent.lr_location = 1e-4;
            agent.centroids = 30;
            agent.temperature = 0.2;
            agent.reward_clip = 1.0;
            explore.q_max = 1.0;
            // State then action dimensions (the release's bound scale for actions: 0.53).
            explore.bound_scale = PerDim::Each(vec![0.1, 0.1, 0.53, 0.53]);
            s.doie.d0 = 0.1;
            s.doie.epsilon = 0.001;
            explore.alpha = 0.01;
            explore.scaling = ScalingMode::Fixed;
        }
        Task::MountainCar => {
            run.episodes = 200;
            run.updates_per_episode = if paper { 1000 } else { 200 };
            env.max_episode_steps = 80;
            agent.lr_value = 5e-4;
            agent.lr_location = 1e-4;
            agent.centroids = 30;
            agent.temperature = 1.0;
            agent.reward_clip = 100.0;
            explore.q_max = 100.0;
            // State then action dimensions (the release's bound scale for actions: 0.50).
            explore.bound_scale = PerDim::Each(vec![0.55, 7.14, 0.50]);
            s.doie.d0 = if paper { 0.3 } else { 0.25 };
            s.doie.epsilon = 0.0;
            explore.alpha = 1.0;
            explore.scaling = ScalingMode::Fixed;
        }
        Task::Pendulum | Task::Acrobot | Task::BallInCup | Task::Hopper => {
            // (updates paper, updates release, lr value, lr location, beta,
            //  d0, epsilon paper, epsilon release, alpha paper, alpha release,
            //  adaptive in release)
            let (up, ur, lv, ll, beta, d0, ep, er, ap, ar, adaptive_release) = match task {
                Task::Pendulum => (1000, 100, 1e-3, 1e-4, 1.0, 2.0, 0.1, 0.1, 4.0, 4.0, false),
                Task::Acrobot => (
                    1000, 1000, 5e-4, 5e-5, 0.5, 0.3, 0.25, 0.25, 2.0, 2.0, false,
                ),
                Task::BallInCup => (1000, 100, 5e-4, 5e-5, 1.0, 2.0, 0.75, 0.75, 2.0, 2.0, false),
                _ => (1000, 1000, 1e-4, 1e-5, 2.0, 1.0, 0.25, 0.6, 2.0, 1.0, true),
            };
            run.episodes = 300;
            run.updates_per_episode = if paper { up } else { ur };
            // Episodes of 1000 steps and updates take a minute or more: checkpoint often.
            run.checkpoint_every = 5;
            // The release's `volume_counting_radius`.
            run.exploration_radius = match task {
                Task::BallInCup => 0.4,
                Task::Hopper => 3.0,
                _ => 0.1,
            };
            // 1000 physics steps; Acrobot's frame skip of 2 sits outside the limit in
            // the release, so 500 agent steps.
            env.max_episode_steps = if task == Task::Acrobot { 500 } else { 1000 };
            env.settle_steps = 1000;
            env.frame_skip = if task == Task::Acrobot { 2 } else { 1 };
            agent.lr_value = lv;
            agent.lr_location = ll;
            agent.centroids = 20;
            agent.temperature = beta;
            agent.reward_clip = 20.0;
            if task == Task::Acrobot {
                s.noise.kind = NoiseKind::Gaussian;
            }
            explore.q_max = 100.0;
            explore.bound_scale = PerDim::All(1.0);
            s.doie.d0 = d0;
            s.doie.epsilon = if paper { ep } else { er };
            explore.alpha = if paper { ap } else { ar };
            explore.scaling = if paper || adaptive_release {
                ScalingMode::Adaptive
            } else {
                ScalingMode::Fixed
            };
        }
    }
}

/// Applies the method preset (some methods' numbers depend on the task and profile).
pub fn method_preset(s: &mut UncheckedSettings, method: Method, profile: Profile) {
    s.run.method = method;
    let e = &mut s.explore;
    match method {
        Method::EGreedy => e.kind = ExploreKind::None,
        Method::Random => {
            s.agent.kind = AgentKind::Random;
            e.kind = ExploreKind::None;
            s.run.updates_per_episode = 0;
            // A random run takes a fraction of a second: nothing to resume.
            s.run.checkpoint = false;
            s.run.checkpoint_every = 0;
        }
        Method::Doie => e.kind = ExploreKind::Doie,
        Method::DoieShaped => {
            e.kind = ExploreKind::Doie;
            e.q_max_shape = QMaxKind::Shaping;
        }
        Method::DoieAntishaped => {
            e.kind = ExploreKind::Doie;
            e.q_max_shape = QMaxKind::AntiShaping;
        }
        Method::RewardShaping => e.kind = ExploreKind::RewardShaping,
        Method::OptBias => e.kind = ExploreKind::OptBias,
        Method::Rnd => {
            e.kind = ExploreKind::Rnd;
            // The paper's table 3 (bold values; Pendulum's is the release's).
            s.rnd.scaling = match s.run.task {
                Task::Pendulum => 1.0,
                Task::Acrobot => 0.03,
                Task::BallInCup => 0.1,
                _ => 0.01,
            };
        }
        Method::Mpe => {
            e.kind = ExploreKind::Mpe;
            // The paper's table 4; normalised on Hopper only. The release's commands
            // normalise on every control-suite task, with two other scalings.
            let release = profile == Profile::Release;
            s.mpe.scaling = match s.run.task {
                Task::Pendulum => 3000.0,
                Task::Acrobot if release => 0.01,
                Task::Acrobot => 3.0,
                Task::BallInCup => 10.0,
                Task::Hopper if release => 1e-4,
                Task::Hopper => 0.003,
                _ => 0.01,
            };
            s.mpe.normalize = s.run.task == Task::Hopper || (release && s.run.task.is_mujoco());
        }
        Method::Mega | Method::Omega => {
            e.kind = if method == Method::Omega {
                ExploreKind::Omega
            } else {
                ExploreKind::Mega
            };
            omega_preset(s, profile);
        }
        Method::Opiq => {
            e.kind = ExploreKind::Opiq;
            // The paper's table 2 (cell side d0, beta, C, action scaling alpha); adaptive
            // normalisation on the DMC tasks. Hopper's C is not marked in the table:
            // the smaller value swept is taken.
            let (d0, beta, c, alpha) = match s.run.task {
                Task::PointMaze | Task::MountainCar => (0.1, 0.001, 0.001, 0.01),
                Task::Pendulum | Task::Acrobot | Task::BallInCup => (0.3, 0.1, 0.01, 1.0),
                Task::Hopper => (0.5, 0.001, 0.001, 0.5),
            };
            let o = &mut s.opiq;
            (o.cell, o.beta, o.c, e.alpha) = (d0, beta, c, alpha);
            if s.run.task.is_mujoco() {
                e.scaling = ScalingMode::Adaptive;
            }
            if profile == Profile::Release {
                // The release's exponent, and its bonus inside the bootstrap term.
                o.exponent = 5.0;
                o.bonus_in_bootstrap = true;
                // Its run commands: other cells and C, and longer runs at 1000 updates.
                match s.run.task {
                    Task::PointMaze => (o.cell, o.c) = (0.01, 0.01),
                    Task::Hopper => o.c = 1e-4,
                    Task::Pendulum | Task::Acrobot | Task::BallInCup => {
                        s.run.episodes = if s.run.task == Task::BallInCup {
                            350
                        } else {
                            600
                        };
                        s.run.updates_per_episode = 1000;
                    }
                    Task::MountainCar => {}
                }
            }
        }
    }
}

/// MEGA's and OMEGA's agent: `mrl`'s `protoge_config` (DDPG, 3 LayerNorm-GELU layers
/// of 512, Adam 1e-3, gamma 0.98, Polyak 0.05 every 40 updates), with the schedule of
/// the profile:
///
/// | | ours (default) | `mrl` |
/// |---|---|---|
/// | batch | 256 | 2000 |
/// | updates | 50 after each episode | one per environment step |
/// | replay | 500,000 | 1,000,000 |
///
/// Ours keeps `mrl`'s networks and its one update per step of a full episode, with
/// DOIE's batch, so an episode's updates cost about a DOIE episode's; `mrl`'s batch
/// of 2000 costs several times more (docs/omega.md has both measured).
fn omega_preset(s: &mut UncheckedSettings, profile: Profile) {
    let (a, r) = (&mut s.agent, &mut s.replay);
    a.kind = AgentKind::Ddpg;
    a.hidden = 512;
    a.value_layers = 3;
    a.lr_value = 1e-3;
    a.lr_actor = 1e-3;
    a.gamma = 0.98;
    a.tau = 0.05;
    a.reward_clip = f64::INFINITY;
    // The goal loop draws its own noise (omega.action_noise, omega.random_action).
    s.noise.kind = NoiseKind::Greedy;
    if profile == Profile::Mrl {
        r.batch_size = 2000;
        r.buffer_size = 1_000_000;
        s.omega.updates_per_step = true;
        // mrl's layer_init of the critic's output layer.
        s.omega.critic_head_scale = 0.1;
    } else {
        r.batch_size = 256;
        s.run.updates_per_episode = 50;
        s.omega.updates_per_step = false;
    }
}

/// Applies the base agent's preset: `agent.kind` and, for TD3, the paper's TD3 Hopper
/// column (tables 1 to 4) where it differs from RBFDQN's, and the release's
/// `40_TD3.hyper` (critic learning rate 2.5e-4, actor 1e-4).
pub fn agent_preset(s: &mut UncheckedSettings, agent: AgentKind, profile: Profile) {
    s.agent.kind = agent;
    if agent != AgentKind::Td3 {
        return;
    }
    s.agent.lr_value = 2.5e-4;
    s.agent.lr_actor = 1e-4;
    if s.run.task == Task::Hopper {
        let e = &mut s.explore;
        let d = &mut s.doie;
        let release = profile == Profile::Release;
        match s.run.method {
            // DOIE, TD3 Hopper: d0 1.0, epsilon 0.5 (alpha not marked: Hopper's 2.0;
            // the release's hyper file 40: 1.0).
            Method::Doie => {
                (d.d0, d.epsilon) = (1.0, 0.5);
                e.alpha = if release { 1.0 } else { 2.0 };
            }
            Method::Rnd => s.rnd.scaling = if release { 0.01 } else { 0.003 },
            Method::Mpe => s.mpe.scaling = 0.1,
            // The release's TD3 Hopper OPIQ command: cells of 0.3 (C as on RBFDQN).
            Method::Opiq if release => s.opiq.cell = 0.3,
            _ => {}
        }
    }
}

/// A run's settings from the defaults and the presets (before any file or override).
pub fn resolve(task: Task, method: Method, profile: Profile) -> UncheckedSettings {
    let mut s = UncheckedSettings::defaults(task, method);
    task_preset(&mut s, task, profile);
    method_preset(&mut s, method, profile);
    s
}
