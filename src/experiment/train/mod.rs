//! The training loop. Per episode: one training episode with the exploration policy
//! (the agent's optimistic greedy action plus the policy noise), the episode's
//! transitions into the replay buffer and the explorer, `updates_per_episode` updates,
//! then `eval_episodes` greedy evaluation episodes ([`Phase::Evaluate`]: no optimism); one
//! [`MetricsRow`] per episode goes to a [`Sink`] (the run folder, a progress bar).
//!
//! The loop owns saving, as Stable-Baselines3's base algorithm does:
//! [`Trainer::run_into`] writes the run folder (rows as episodes finish, a checkpoint
//! every `run.checkpoint_every` episodes and on SIGINT/SIGTERM/SIGHUP (see
//! [`super::interrupt`]), then the last checkpoint, the explorer's state and the
//! summary), so whoever drives a run only builds the settings and picks the folder.
//! [`Trainer::resume`] continues from a checkpoint (see [`super::resume`]).

use std::time::Instant;

use rand::Rng as _;

use crate::agent::Agent;
use crate::env::Env;
use crate::explore::{Explorer, Phase};
use crate::metrics::row::header;
use crate::metrics::summary::RunFacts;
use crate::metrics::tensorboard::{TensorBoard, TENSORBOARD_DIR};
use crate::metrics::{CoverageGrid, MetricsRow, Sink, Summary, Tee};
use crate::replay::{Batch, Episode, ReplayBuffer};
use crate::rng::{self, Rng};
use crate::runs::{RunDir, RunDirError};

use super::build::{build_agent, build_env, build_evaluation_agent, build_explorer, BuildError};
use super::interrupt;
use super::settings::{OnDivergence, Policy, Settings};
use crate::explore::none::NoExplorer;
use crate::explore::reward_free::RewardFree;

pub(crate) mod goal;
pub mod state;
use goal::GoalSide;
use state::LoopState;

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Building the pieces failed.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// Writing outputs failed.
    #[error("writing run outputs: {0}")]
    Io(#[from] std::io::Error),
    /// The run folder could not be written.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// SIGINT, SIGTERM or SIGHUP stopped the run at the end of an episode.
    #[error("{} stopped the run after episode {episode}; {}", interrupt::name(*signal), match resume { Some(dir) => format!("its checkpoint is written: continue with `doie train --resume {dir}`"), None => "no checkpoint was written (run.checkpoint = false), so it cannot be resumed".into() })]
    Interrupted {
        /// The last finished episode.
        episode: usize,
        /// The signal.
        signal: i32,
        /// The run folder to resume, when a checkpoint was written.
        resume: Option<String>,
    },
    /// A checkpoint does not fit these settings or is malformed.
    #[error("cannot resume from {path}: {reason}")]
    Resume {
        /// The checkpoint.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The loss or Q became non-finite (with `run.on_divergence = "stop"`).
    #[error("training diverged at episode {episode}: mean loss {loss}, mean Q {q}; lower agent.lr_value or agent.lr_location, or clip rewards harder (agent.reward_clip); --set run.on_divergence=warn goes on and marks the run")]
    Diverged {
        /// The episode.
        episode: usize,
        /// Its mean loss.
        loss: f64,
        /// Its mean Q.
        q: f64,
    },
}

/// The metrics columns of the evaluation agent (`run.evaluation_agent`), after the
/// explorer's: its mean Q and loss over the episode's updates.
pub const EVALUATION_AGENT_COLUMNS: [&str; 2] = ["eval_agent_q[value]", "eval_agent_loss[mse]"];

/// Everything a run owns: settings, the training and evaluation environments, the
/// agent, the explorer, the replay buffer and the random streams of the loop.
pub struct Trainer {
    pub(crate) settings: Settings,
    pub(crate) env: Box<dyn Env>,
    pub(crate) eval_env: Box<dyn Env>,
    pub(crate) agent: Box<dyn Agent>,
    /// `run.evaluation_agent`: a second agent trained on the extrinsic reward of the
    /// same batches without the explorer, the one evaluated.
    pub(crate) eval_agent: Option<Box<dyn Agent>>,
    pub(crate) explorer: Box<dyn Explorer>,
    pub(crate) replay: ReplayBuffer,
    pub(crate) policy_rng: Rng,
    pub(crate) replay_rng: Rng,
    pub(crate) env_seed: Option<u64>,
    pub(crate) eval_seed: Option<u64>,
    pub(crate) done: LoopState,
    /// Goal-conditioned runs (MEGA, OMEGA): the behavioural goals, the relabelling
    /// replay and their streams.
    pub(crate) goal: Option<GoalSide>,
}

impl Trainer {
    /// Builds the run's pieces from settings.
    pub fn new(settings: Settings) -> Result<Trainer, TrainError> {
        let env = build_env(&settings)?;
        let eval_env = build_env(&settings)?;
        let spec = env.spec().clone();
        let agent = build_agent(&settings, &spec)?;
        let explorer = build_explorer(&settings, &spec)?;
        Trainer::with_parts(settings, env, eval_env, agent, explorer)
    }

    /// Assembles a trainer from pieces built elsewhere (your own environment, agent or
    /// explorer); the schedule, the policy noise and the exploration metric come from
    /// `settings`, whose task must have the environment's state dimension (the metric's
    /// scale, `explore.bound_scale`, has one factor per state dimension). With
    /// `run.reward_free` the explorer is wrapped in [`RewardFree`]; with
    /// `run.evaluation_agent` the evaluation agent is built from `settings`.
    pub fn with_parts(
        settings: Settings,
        env: Box<dyn Env>,
        eval_env: Box<dyn Env>,
        agent: Box<dyn Agent>,
        explorer: Box<dyn Explorer>,
    ) -> Result<Trainer, TrainError> {
        let spec = env.spec().clone();
        let want = settings.bound_scale().len();
        if spec.obs_dim != want || eval_env.spec().obs_dim != spec.obs_dim {
            return Err(BuildError::Invalid(format!(
                "environment '{}' has {} state dimensions, the settings' task '{}' {want}: give settings of a task of the same dimension",
                spec.name,
                spec.obs_dim,
                settings.task()
            ))
            .into());
        }
        let replay = ReplayBuffer::new(settings.replay().buffer_size, spec.obs_dim, spec.act_dim);
        let seed = settings.run().seed;
        let done = LoopState::new(&settings, &spec);
        let explorer: Box<dyn Explorer> = if settings.run().reward_free {
            Box::new(RewardFree(explorer))
        } else {
            explorer
        };
        let eval_agent = if settings.run().evaluation_agent {
            Some(build_evaluation_agent(&settings, &spec)?)
        } else {
            None
        };
        let goal = GoalSide::new(&settings, &spec)?;
        Ok(Trainer {
            goal,
            done,
            env,
            eval_env,
            agent,
            eval_agent,
            explorer,
            replay,
            policy_rng: rng::stream(seed, "policy"),
            replay_rng: rng::stream(seed, "replay"),
            env_seed: Some(rng::splitmix(seed ^ 0xe)),
            eval_seed: Some(rng::splitmix(seed ^ 0xe7a1)),
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The training environment.
    pub fn env(&self) -> &dyn Env {
        self.env.as_ref()
    }

    /// The agent.
    pub fn agent(&self) -> &dyn Agent {
        self.agent.as_ref()
    }

    /// The agent, to act with or inspect.
    pub fn agent_mut(&mut self) -> &mut dyn Agent {
        self.agent.as_mut()
    }

    /// The explorer.
    pub fn explorer(&self) -> &dyn Explorer {
        self.explorer.as_ref()
    }

    /// The evaluation agent (`run.evaluation_agent`), if the run has one.
    pub fn evaluation_agent_mut(&mut self) -> Option<&mut (dyn Agent + 'static)> {
        self.eval_agent.as_deref_mut()
    }

    /// The explorer's metrics columns, then the evaluation agent's.
    pub fn stat_names(&self) -> Vec<String> {
        let mut names = self.explorer.stat_names();
        if self.goal.is_some() {
            names.extend(GoalSide::stat_names());
        }
        if self.eval_agent.is_some() {
            names.extend(EVALUATION_AGENT_COLUMNS.iter().map(|c| c.to_string()));
        }
        names
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The replay buffer, to fill before training (demonstrations, a benchmark).
    pub fn replay_mut(&mut self) -> &mut ReplayBuffer {
        &mut self.replay
    }

    /// Runs the whole schedule (or what is left of it after [`Trainer::resume`]) into a
    /// run folder: each episode's row (and visited states) as it finishes, also
    /// reported to `observer` (e.g. a progress bar) and, with `run.tensorboard`, to a
    /// new TensorBoard event file in the folder; a checkpoint every
    /// `run.checkpoint_every` episodes, and at the end of the current episode when
    /// SIGINT, SIGTERM or SIGHUP arrives ([`TrainError::Interrupted`]); then the last
    /// checkpoint (when `run.checkpoint`), the explorer's state, and the summary last.
    pub fn run_into(
        &mut self,
        dir: &mut RunDir,
        observer: &mut dyn Sink,
    ) -> Result<Summary, TrainError> {
        let summary = if self.settings.run().tensorboard {
            // A new event file per start, so a resumed run adds one.
            let header = header(&self.stat_names());
            let mut tb =
                TensorBoard::create(dir.path(), &header).map_err(|source| RunDirError::Io {
                    path: dir.path().join(TENSORBOARD_DIR).display().to_string(),
                    source,
                })?;
            self.run_loop(Some(&mut *dir), &mut Tee(vec![observer, &mut tb]))?
        } else {
            self.run_loop(Some(&mut *dir), observer)?
        };
        self.save_state(dir)?;
        dir.finish(&summary)?;
        Ok(summary)
    }

    /// Writes the checkpoint (when `run.checkpoint`) and the explorer's state into the
    /// run folder.
    pub fn save_state(&self, dir: &mut RunDir) -> Result<(), TrainError> {
        if self.settings.run().checkpoint {
            dir.write_checkpoint(&self.checkpoint())?;
        }
        self.explorer
            .save(dir.path())
            .map_err(|source| RunDirError::Io {
                path: dir.path().display().to_string(),
                source,
            })?;
        Ok(())
    }

    /// Runs the whole schedule (or what is left of it), reporting each episode to
    /// `sink`; nothing is saved (see [`Trainer::run_into`]) and signals are not
    /// watched.
    pub fn run(&mut self, sink: &mut dyn Sink) -> Result<Summary, TrainError> {
        self.run_loop(None, sink)
    }

    /// Episodes finished so far (after [`Trainer::resume`], the checkpoint's).
    pub fn episodes_done(&self) -> usize {
        self.done.episode
    }

    /// Environment steps taken so far.
    pub fn steps_done(&self) -> usize {
        self.done.env_steps
    }

    fn run_loop(
        &mut self,
        mut dir: Option<&mut RunDir>,
        sink: &mut dyn Sink,
    ) -> Result<Summary, TrainError> {
        let start = Instant::now();
        let spec = self.env.spec().clone();
        let (obs_dim, act_dim) = (spec.obs_dim, spec.act_dim);
        let s = self.settings.clone();
        let (run, policy) = (s.run(), s.policy());
        crate::nn::parallel::set_threads(match run.threads {
            0 => crate::nn::parallel::available_cores(),
            n => n,
        });
        if self.done.episode == 0 {
            let header = header(&self.stat_names());
            if let Some(d) = dir.as_deref_mut() {
                d.start(&header)?;
            }
            sink.start(&header)?;
        }

        let mut batch = Batch::new(s.replay().batch_size, obs_dim, act_dim);
        let batch_size = s.replay().batch_size;
        let low: Vec<f32> = spec.action_low.iter().map(|&x| x as f32).collect();
        let high: Vec<f32> = spec.action_high.iter().map(|&x| x as f32).collect();
        let mut action = vec![0f32; act_dim];
        let mut action64 = vec![0f64; act_dim];
        let mut obs32 = vec![0f32; obs_dim];
        let mut next32 = vec![0f32; obs_dim];

        for episode in self.done.episode + 1..=run.episodes {
            // Training episode.
            let t0 = Instant::now();
            if let Some(g) = self.goal.as_mut() {
                let grid = &mut self.done.grid;
                let (ep, ret, success) = g.episode(
                    self.env.as_mut(),
                    self.env_seed.take(),
                    self.agent.as_mut(),
                    self.explorer.as_mut(),
                    &mut |s| visit(grid.as_mut(), s),
                );
                self.done.env_steps += ep.len();
                if !ep.is_empty() {
                    self.done.cover.offer(ep.state(0));
                    self.done.cover.offer(&ep.next_states);
                }
                let time_interaction = t0.elapsed().as_secs_f64();
                let t1 = Instant::now();
                let (agent, explorer) = (&mut self.agent, &mut self.explorer);
                let (mut loss, mut q, mut n_up) = (0.0, 0.0, 0);
                crate::nn::parallel::on_pool(|| {
                    (loss, q, n_up) = g.updates(
                        agent.as_mut(),
                        explorer.as_mut(),
                        run.updates_per_episode,
                        ep.len(),
                    );
                });
                let stats = g.stats();
                let time_updates = t1.elapsed().as_secs_f64();
                self.finish_episode(
                    &mut dir,
                    sink,
                    Finished {
                        episode,
                        ep,
                        ret,
                        success,
                        sums: (loss, q, 0.0, n_up),
                        eval_sums: (0.0, 0.0),
                        extra: stats,
                        time_interaction,
                        time_updates,
                    },
                )?;
                continue;
            }
            let mut ep = Episode::new(obs_dim, act_dim);
            let obs = self.env.reset(self.env_seed.take());
            to_f32(&obs, &mut obs32);
            visit(self.done.grid.as_mut(), &obs32);
            let mut ret = 0.0;
            let mut success = false;
            let random_prob = random_action_probability(policy, episode);
            loop {
                if random_prob > 0.0 && self.policy_rng.gen::<f64>() < random_prob {
                    for i in 0..act_dim {
                        action[i] = self.policy_rng.gen_range(low[i]..=high[i]);
                    }
                } else {
                    self.agent
                        .act(&obs32, self.explorer.as_mut(), Phase::Act, &mut action);
                    if let Policy::Gaussian { std, clip } = policy {
                        for i in 0..act_dim {
                            action[i] += (std * normal(&mut self.policy_rng)) as f32;
                            if clip {
                                action[i] = action[i].clamp(low[i], high[i]);
                            }
                        }
                    }
                }
                for i in 0..act_dim {
                    action64[i] = f64::from(action[i]);
                }
                let r = self.env.step(&action64);
                self.done.env_steps += 1;
                to_f32(&r.obs, &mut next32);
                ep.push(&obs32, &action, r.reward as f32, &next32, r.terminated);
                visit(self.done.grid.as_mut(), &next32);
                ret += r.reward;
                success |= r.success;
                std::mem::swap(&mut obs32, &mut next32);
                if r.terminated || r.truncated {
                    break;
                }
            }
            if !ep.is_empty() {
                self.done.cover.offer(ep.state(0));
                self.done.cover.offer(&ep.next_states);
            }
            self.replay.push_episode(&ep);
            self.explorer.observe_episode(&ep);
            let time_interaction = t0.elapsed().as_secs_f64();

            // Updates.
            let t1 = Instant::now();
            let (mut loss, mut q, mut opt_time, mut n_up) = (0.0, 0.0, 0.0, 0usize);
            let (mut eval_loss, mut eval_q) = (0.0, 0.0);
            if self.agent.learns() && self.replay.len() >= batch_size {
                // The episode's updates on a worker of the pool (see `on_pool`).
                let (agent, explorer) = (&mut self.agent, &mut self.explorer);
                let eval_agent = &mut self.eval_agent;
                let (replay, rng, batch) = (&self.replay, &mut self.replay_rng, &mut batch);
                crate::nn::parallel::on_pool(|| {
                    for _ in 0..run.updates_per_episode {
                        replay.sample_into(rng, batch);
                        let st = agent.update(batch, explorer.as_mut());
                        loss += st.loss;
                        q += st.mean_q;
                        opt_time += st.explore_seconds;
                        n_up += 1;
                        // The same batch, its extrinsic reward, no explorer.
                        if let Some(e) = eval_agent.as_mut() {
                            let st = e.update(batch, &mut NoExplorer);
                            eval_loss += st.loss;
                            eval_q += st.mean_q;
                        }
                    }
                });
            }
            let time_updates = t1.elapsed().as_secs_f64();
            self.finish_episode(
                &mut dir,
                sink,
                Finished {
                    episode,
                    ep,
                    ret,
                    success,
                    sums: (loss, q, opt_time, n_up),
                    eval_sums: (eval_loss, eval_q),
                    extra: Vec::new(),
                    time_interaction,
                    time_updates,
                },
            )?;
        }

        let facts = RunFacts {
            task: s.task().to_string(),
            method: s.method().to_string(),
            seed: run.seed,
            coverage_cells: self.done.grid.as_ref().map(CoverageGrid::total),
            wall_seconds: self.done.earlier_seconds + start.elapsed().as_secs_f64(),
            updates: self.done.updates,
            explorer: self.explorer.episode_stats(),
            diverged_at: self.done.diverged_at,
            provenance: Some(crate::provenance::Provenance::current()),
        };
        Ok(Summary::from_rows(facts, &self.done.rows))
    }

    /// After an episode's training and updates: the evaluation, the metrics row (to
    /// the folder and the sink), the divergence check, the periodic checkpoint and the
    /// signal check.
    fn finish_episode(
        &mut self,
        dir: &mut Option<&mut RunDir>,
        sink: &mut dyn Sink,
        f: Finished,
    ) -> Result<(), TrainError> {
        let run = self.settings.run().clone();
        let (loss, q, opt_time, n_up) = f.sums;
        let (eval_loss, eval_q) = f.eval_sums;
        let episode = f.episode;
        self.done.updates += n_up;
        let t2 = Instant::now();
        let (eval_return, eval_success) = self.evaluate(run.eval_episodes);
        let time_eval = t2.elapsed().as_secs_f64();

        let mean = |x: f64| if n_up > 0 { x / n_up as f64 } else { f64::NAN };
        let mut stats: Vec<f64> = self.explorer.episode_stats().iter().map(|x| x.1).collect();
        stats.extend(f.extra);
        if self.eval_agent.is_some() {
            stats.extend([mean(eval_q), mean(eval_loss)]);
        }
        let row = MetricsRow {
            episode,
            env_steps: self.done.env_steps,
            train_return: f.ret,
            train_success: f.success,
            eval_return,
            eval_success,
            exploration: self.done.cover.len(),
            coverage: self.done.grid.as_ref().map(CoverageGrid::count),
            mean_q: mean(q),
            loss: mean(loss),
            explorer: stats,
            time_interaction: f.time_interaction,
            time_updates: f.time_updates,
            time_optimism: opt_time,
            time_eval,
        };
        let ep = &f.ep;
        if let Some(d) = dir.as_deref_mut() {
            d.episode(&row, ep)?;
        }
        sink.episode(&row, ep)?;
        let diverged = n_up > 0 && !(row.loss.is_finite() && row.mean_q.is_finite());
        self.done.episode = episode;
        self.done.rows.push(row);
        if diverged && self.done.diverged_at.is_none() {
            let row = self.done.rows.last().expect("just pushed");
            if run.on_divergence == OnDivergence::Stop {
                return Err(TrainError::Diverged {
                    episode,
                    loss: row.loss,
                    q: row.mean_q,
                });
            }
            self.done.diverged_at = Some(episode);
        }
        if let Some(d) = dir.as_deref_mut() {
            let last = episode == run.episodes;
            let every = run.checkpoint_every;
            if every > 0 && episode.is_multiple_of(every) && !last {
                d.write_checkpoint(&self.checkpoint())?;
            }
            if let (Some(signal), false) = (interrupt::requested(), last) {
                let resume = if run.checkpoint {
                    d.write_checkpoint(&self.checkpoint())?;
                    Some(d.path().display().to_string())
                } else {
                    None
                };
                return Err(TrainError::Interrupted {
                    episode,
                    signal,
                    resume,
                });
            }
        }
        Ok(())
    }

    /// Runs `n` greedy episodes ([`Phase::Evaluate`]: no optimism, DOIE clips at `Q_max`);
    /// returns (mean return, success rate), NaN for both when `n = 0`. With an
    /// evaluation agent, that agent acts, without the explorer.
    pub fn evaluate(&mut self, n: usize) -> (f64, f64) {
        if n == 0 {
            return (f64::NAN, f64::NAN);
        }
        let spec = self.eval_env.spec().clone();
        let mut obs32 = vec![0f32; spec.obs_dim];
        let mut action = vec![0f32; spec.act_dim];
        let mut action64 = vec![0f64; spec.act_dim];
        let (mut total, mut successes) = (0.0, 0usize);
        let mut input = Vec::new();
        for _ in 0..n {
            let obs = self.eval_env.reset(self.eval_seed.take());
            to_f32(&obs, &mut obs32);
            loop {
                // Goal-conditioned runs pursue the task's goal.
                let x: &[f32] = match &self.goal {
                    Some(g) => {
                        g.evaluation_input(&obs32, &mut input);
                        &input
                    }
                    None => &obs32,
                };
                match self.eval_agent.as_mut() {
                    Some(e) => e.act(x, &mut NoExplorer, Phase::Evaluate, &mut action),
                    None => self
                        .agent
                        .act(x, self.explorer.as_mut(), Phase::Evaluate, &mut action),
                }
                for i in 0..spec.act_dim {
                    action64[i] = f64::from(action[i]);
                }
                let r = self.eval_env.step(&action64);
                total += r.reward;
                if r.success {
                    successes += 1;
                }
                to_f32(&r.obs, &mut obs32);
                if r.terminated || r.truncated {
                    break;
                }
            }
        }
        (total / n as f64, successes as f64 / n as f64)
    }
}

/// What an episode's training and updates leave for [`Trainer::finish_episode`].
struct Finished {
    episode: usize,
    ep: Episode,
    ret: f64,
    success: bool,
    /// Summed loss, summed mean Q, optimism seconds, updates.
    sums: (f64, f64, f64, usize),
    /// The evaluation agent's summed loss and mean Q.
    eval_sums: (f64, f64),
    /// Metrics after the explorer's (a goal-conditioned run's).
    extra: Vec<f64>,
    time_interaction: f64,
    time_updates: f64,
}

/// Probability of a uniform random action in training episode `episode` (from 1):
/// `episode^(-1/decay)` for e-greedy (the release's schedule, decay 2.75), else 0.
pub fn random_action_probability(policy: Policy, episode: usize) -> f64 {
    match policy {
        Policy::EGreedy { decay } => (episode.max(1) as f64).powf(-1.0 / decay),
        _ => 0.0,
    }
}

fn to_f32(x: &[f64], out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = v as f32;
    }
}

fn visit(grid: Option<&mut CoverageGrid>, s: &[f32]) {
    if let Some(g) = grid {
        g.visit(f64::from(s[0]), f64::from(s[1]));
    }
}

pub use crate::rng::normal;

#[cfg(test)]
mod tests;
