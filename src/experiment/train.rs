//! The training loop. Per episode: one training episode with the exploration policy
//! (the agent's optimistic greedy action plus the policy noise), the episode's
//! transitions into the replay buffer and the explorer, `updates_per_episode` updates,
//! then `eval_episodes` greedy evaluation episodes without optimism; one
//! [`MetricsRow`] per episode goes to a [`Sink`] (the run folder, a progress bar).

use std::time::Instant;

use rand::Rng as _;

use crate::agent::Agent;
use crate::env::Env;
use crate::explore::Explorer;
use crate::metrics::{CoverageGrid, StateCover};
use crate::replay::{Batch, Episode, ReplayBuffer};
use crate::rng::{self, Rng};

use super::build::{build_agent, build_env, build_explorer, BuildError};
use super::config::{Policy, Settings};

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsRow {
    /// Episode number, from 1.
    pub episode: usize,
    /// Environment (agent) steps so far.
    pub env_steps: usize,
    /// Return of the training episode.
    pub train_return: f64,
    /// Whether the training episode reached the goal.
    pub train_success: bool,
    /// Mean return of the evaluation episodes (NaN without evaluation).
    pub eval_return: f64,
    /// Share of evaluation episodes that reached the goal (NaN without evaluation).
    pub eval_success: f64,
    /// Size of the epsilon-cover of visited states so far.
    pub exploration: usize,
    /// PointMaze: visited cells of the 40 x 40 grid (None elsewhere).
    pub coverage: Option<usize>,
    /// Mean Q(s, a) over this episode's updates (NaN without updates).
    pub mean_q: f64,
    /// Mean loss over this episode's updates (NaN without updates).
    pub loss: f64,
    /// Explorer statistics, aligned with [`Explorer::stat_names`].
    pub explorer: Vec<f64>,
    /// Seconds in the training episode (acting and stepping).
    pub time_interaction: f64,
    /// Seconds in updates.
    pub time_updates: f64,
    /// Seconds of the updates spent in the explorer's optimistic values.
    pub time_optimism: f64,
    /// Seconds in evaluation.
    pub time_eval: f64,
}

/// Column names of the fixed part of `metrics.csv`, each with its unit in brackets.
/// Timing columns end in `[s]`.
pub const FIXED_COLUMNS: &[&str] = &[
    "episode[#]",
    "env_steps[steps]",
    "train_return[reward]",
    "train_success[0/1]",
    "eval_return[reward]",
    "eval_success[fraction]",
    "exploration[cover points]",
    "coverage[cells of 40x40]",
    "mean_q[value]",
    "loss[mse]",
];

/// Timing column names (at the end of each row).
pub const TIME_COLUMNS: &[&str] = &[
    "time_interaction[s]",
    "time_updates[s]",
    "time_optimism[s]",
    "time_eval[s]",
];

/// The full header for an explorer's statistics names.
pub fn header(explorer_stats: &[String]) -> Vec<String> {
    FIXED_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .chain(explorer_stats.iter().cloned())
        .chain(TIME_COLUMNS.iter().map(|s| s.to_string()))
        .collect()
}

impl MetricsRow {
    /// The row's cells as text, in [`header`] order.
    pub fn cells(&self) -> Vec<String> {
        let f = |x: f64| {
            if x.is_nan() {
                String::new()
            } else {
                format!("{x}")
            }
        };
        let mut c = vec![
            self.episode.to_string(),
            self.env_steps.to_string(),
            f(self.train_return),
            u8::from(self.train_success).to_string(),
            f(self.eval_return),
            f(self.eval_success),
            self.exploration.to_string(),
            self.coverage.map(|c| c.to_string()).unwrap_or_default(),
            f(self.mean_q),
            f(self.loss),
        ];
        c.extend(self.explorer.iter().map(|&x| f(x)));
        for t in [
            self.time_interaction,
            self.time_updates,
            self.time_optimism,
            self.time_eval,
        ] {
            c.push(format!("{t:.6}"));
        }
        c
    }
}

/// What the loop reports to; the run folder and the progress bar implement it.
pub trait Sink {
    /// Called once before the first episode with the metrics header.
    fn start(&mut self, _header: &[String]) -> std::io::Result<()> {
        Ok(())
    }
    /// Called after each episode with its row and the training episode's transitions.
    fn episode(&mut self, row: &MetricsRow, transitions: &Episode) -> std::io::Result<()>;
}

/// A sink that keeps nothing.
pub struct NullSink;

impl Sink for NullSink {
    fn episode(&mut self, _row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        Ok(())
    }
}

/// Fans a row out to several sinks.
pub struct Tee<'a>(pub Vec<&'a mut dyn Sink>);

impl Sink for Tee<'_> {
    fn start(&mut self, header: &[String]) -> std::io::Result<()> {
        for s in &mut self.0 {
            s.start(header)?;
        }
        Ok(())
    }
    fn episode(&mut self, row: &MetricsRow, t: &Episode) -> std::io::Result<()> {
        for s in &mut self.0 {
            s.episode(row, t)?;
        }
        Ok(())
    }
}

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Building the pieces failed.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// Writing outputs failed.
    #[error("writing run outputs: {0}")]
    Io(#[from] std::io::Error),
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Episodes run.
    pub episodes: usize,
    /// Environment steps.
    pub env_steps: usize,
    /// First training episode that reached the goal.
    pub first_train_success: Option<usize>,
    /// First episode whose evaluation reached the goal.
    pub first_eval_success: Option<usize>,
    /// Mean evaluation return of the last episode.
    pub final_eval_return: Option<f64>,
    /// Mean evaluation return over the last 10% of episodes.
    pub last10pct_eval_return: Option<f64>,
    /// Evaluation success rate of the last episode.
    pub final_eval_success: Option<f64>,
    /// Exploration amount at the end.
    pub final_exploration: usize,
    /// PointMaze coverage at the end (cells of 1600).
    pub final_coverage: Option<usize>,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Training environment steps per wall-clock second (whole run).
    pub steps_per_second: f64,
    /// Seconds in updates.
    pub update_seconds: f64,
    /// Number of updates.
    pub updates: usize,
    /// Explorer statistics at the end.
    pub explorer: Vec<(String, f64)>,
}

/// Everything a run owns.
pub struct Trainer {
    /// Settings.
    pub settings: Settings,
    /// Training environment.
    pub env: Box<dyn Env>,
    /// Evaluation environment (own seed stream).
    pub eval_env: Box<dyn Env>,
    /// Agent.
    pub agent: Box<dyn Agent>,
    /// Explorer.
    pub explorer: Box<dyn Explorer>,
    /// Replay buffer.
    pub replay: ReplayBuffer,
    policy_rng: Rng,
    replay_rng: Rng,
    env_seed: Option<u64>,
    eval_seed: Option<u64>,
}

impl Trainer {
    /// Builds the run's pieces from settings.
    pub fn new(settings: Settings) -> Result<Trainer, TrainError> {
        let env = build_env(&settings)?;
        let eval_env = build_env(&settings)?;
        let spec = env.spec().clone();
        let agent = build_agent(&settings, &spec)?;
        let explorer = build_explorer(&settings, &spec)?;
        Ok(Trainer::with_parts(
            settings, env, eval_env, agent, explorer,
        ))
    }

    /// Assembles a trainer from pieces built elsewhere (your own environment, agent or
    /// explorer); the schedule and the policy noise come from `settings`.
    pub fn with_parts(
        settings: Settings,
        env: Box<dyn Env>,
        eval_env: Box<dyn Env>,
        agent: Box<dyn Agent>,
        explorer: Box<dyn Explorer>,
    ) -> Trainer {
        let spec = env.spec().clone();
        let replay = ReplayBuffer::new(settings.agent.buffer_size, spec.obs_dim, spec.act_dim);
        let seed = settings.run.seed;
        Trainer {
            env,
            eval_env,
            agent,
            explorer,
            replay,
            policy_rng: rng::stream(seed, "policy"),
            replay_rng: rng::stream(seed, "replay"),
            env_seed: Some(rng::splitmix(seed ^ 0xe)),
            eval_seed: Some(rng::splitmix(seed ^ 0xe7a1)),
            settings,
        }
    }

    /// Runs the whole schedule, reporting each episode to `sink`.
    pub fn run(&mut self, sink: &mut dyn Sink) -> Result<Summary, TrainError> {
        let start = Instant::now();
        let spec = self.env.spec().clone();
        let (obs_dim, act_dim) = (spec.obs_dim, spec.act_dim);
        let s = self.settings.clone();
        sink.start(&header(&self.explorer.stat_names()))?;

        let mut cover = StateCover::new(s.explore.bound_scale.clone(), s.run.exploration_radius);
        let mut grid = (spec.name == "pointmaze").then(CoverageGrid::point_maze);
        let mut batch = Batch::new(s.agent.batch_size, obs_dim, act_dim);
        let mut env_steps = 0usize;
        let mut updates = 0usize;
        let mut update_seconds = 0.0;
        let mut first_train_success = None;
        let mut first_eval_success = None;
        let mut evals: Vec<f64> = Vec::with_capacity(s.run.episodes);
        let mut last_row: Option<MetricsRow> = None;
        let low: Vec<f32> = spec.action_low.iter().map(|&x| x as f32).collect();
        let high: Vec<f32> = spec.action_high.iter().map(|&x| x as f32).collect();
        let mut action = vec![0f32; act_dim];
        let mut action64 = vec![0f64; act_dim];
        let mut obs32 = vec![0f32; obs_dim];
        let mut next32 = vec![0f32; obs_dim];

        for episode in 1..=s.run.episodes {
            // Training episode.
            let t0 = Instant::now();
            let mut ep = Episode::new(obs_dim, act_dim);
            let mut obs = self.env.reset(self.env_seed.take());
            to_f32(&obs, &mut obs32);
            visit(grid.as_mut(), &obs32);
            let mut ret = 0.0;
            let mut success = false;
            let random_prob = random_action_probability(s.agent.policy, episode);
            loop {
                if random_prob > 0.0 && self.policy_rng.gen::<f64>() < random_prob {
                    for i in 0..act_dim {
                        action[i] = self.policy_rng.gen_range(low[i]..=high[i]);
                    }
                } else {
                    self.agent
                        .act(&obs32, Some(self.explorer.as_mut()), &mut action);
                    if let Policy::Gaussian { std, clip } = s.agent.policy {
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
                env_steps += 1;
                to_f32(&r.obs, &mut next32);
                ep.push(&obs32, &action, r.reward as f32, &next32, r.terminated);
                visit(grid.as_mut(), &next32);
                ret += r.reward;
                success |= r.success;
                obs = r.obs;
                std::mem::swap(&mut obs32, &mut next32);
                if r.terminated || r.truncated {
                    break;
                }
            }
            let _ = obs;
            if success && first_train_success.is_none() {
                first_train_success = Some(episode);
            }
            if !ep.is_empty() {
                cover.offer(ep.state(0));
                cover.offer(&ep.next_states);
            }
            self.replay.push_episode(&ep);
            self.explorer.observe_episode(&ep);
            let time_interaction = t0.elapsed().as_secs_f64();

            // Updates.
            let t1 = Instant::now();
            let (mut loss, mut q, mut opt_time, mut n_up) = (0.0, 0.0, 0.0, 0usize);
            if self.agent.learns() && self.replay.len() >= s.agent.batch_size {
                for _ in 0..s.run.updates_per_episode {
                    self.replay.sample_into(&mut self.replay_rng, &mut batch);
                    let st = self.agent.update(&batch, self.explorer.as_mut());
                    loss += st.loss;
                    q += st.mean_q;
                    opt_time += st.explore_seconds;
                    n_up += 1;
                }
            }
            updates += n_up;
            let time_updates = t1.elapsed().as_secs_f64();
            update_seconds += time_updates;

            // Evaluation.
            let t2 = Instant::now();
            let (eval_return, eval_success) = self.evaluate(s.run.eval_episodes);
            if eval_success > 0.0 && first_eval_success.is_none() {
                first_eval_success = Some(episode);
            }
            if !eval_return.is_nan() {
                evals.push(eval_return);
            }
            let time_eval = t2.elapsed().as_secs_f64();

            let mean = |x: f64| if n_up > 0 { x / n_up as f64 } else { f64::NAN };
            let row = MetricsRow {
                episode,
                env_steps,
                train_return: ret,
                train_success: success,
                eval_return,
                eval_success,
                exploration: cover.len(),
                coverage: grid.as_ref().map(CoverageGrid::count),
                mean_q: mean(q),
                loss: mean(loss),
                explorer: self.explorer.episode_stats().iter().map(|x| x.1).collect(),
                time_interaction,
                time_updates,
                time_optimism: opt_time,
                time_eval,
            };
            sink.episode(&row, &ep)?;
            last_row = Some(row);
        }

        let wall = start.elapsed().as_secs_f64();
        let last = last_row.expect("at least one episode");
        let tail = (evals.len() / 10).max(1).min(evals.len());
        Ok(Summary {
            task: s.run.task.clone(),
            method: s.run.method.clone(),
            seed: s.run.seed,
            episodes: s.run.episodes,
            env_steps,
            first_train_success,
            first_eval_success,
            final_eval_return: (!last.eval_return.is_nan()).then_some(last.eval_return),
            last10pct_eval_return: (!evals.is_empty())
                .then(|| evals[evals.len() - tail..].iter().sum::<f64>() / tail as f64),
            final_eval_success: (!last.eval_success.is_nan()).then_some(last.eval_success),
            final_exploration: last.exploration,
            final_coverage: last.coverage,
            wall_seconds: wall,
            steps_per_second: env_steps as f64 / wall.max(1e-9),
            update_seconds,
            updates,
            explorer: self.explorer.episode_stats(),
        })
    }

    /// Runs `n` greedy episodes without optimism; returns (mean return, success rate),
    /// NaN for both when `n = 0`.
    pub fn evaluate(&mut self, n: usize) -> (f64, f64) {
        if n == 0 {
            return (f64::NAN, f64::NAN);
        }
        let spec = self.eval_env.spec().clone();
        let mut obs32 = vec![0f32; spec.obs_dim];
        let mut action = vec![0f32; spec.act_dim];
        let mut action64 = vec![0f64; spec.act_dim];
        let (mut total, mut successes) = (0.0, 0usize);
        for _ in 0..n {
            let obs = self.eval_env.reset(self.eval_seed.take());
            to_f32(&obs, &mut obs32);
            loop {
                self.agent.act(&obs32, None, &mut action);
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

/// A standard normal draw (Box-Muller).
pub fn normal(rng: &mut Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::UpdateStats;
    use crate::env::{EnvError, EnvSpec, StepResult};
    use crate::experiment::presets::Profile;
    use crate::experiment::settings_for;
    use std::sync::{Arc, Mutex};

    /// A 2-D task whose episodes last `len` steps; the state counts steps.
    struct Clock {
        spec: EnvSpec,
        t: usize,
        len: usize,
    }

    impl Clock {
        fn new(len: usize) -> Self {
            Clock {
                spec: EnvSpec {
                    name: "clock".into(),
                    obs_dim: 2,
                    act_dim: 1,
                    action_low: vec![-1.0],
                    action_high: vec![1.0],
                    obs_low: None,
                    obs_high: None,
                    max_episode_steps: len,
                    goal_directed: false,
                    state_names: vec!["t".into(), "zero".into()],
                },
                t: 0,
                len,
            }
        }
    }

    impl Env for Clock {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }
        fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
            self.t = 0;
            vec![0.0, 0.0]
        }
        fn step(&mut self, a: &[f64]) -> StepResult {
            self.t += 1;
            StepResult {
                obs: vec![self.t as f64, 0.0],
                reward: a[0],
                terminated: false,
                truncated: self.t >= self.len,
                success: false,
            }
        }
        fn set_state(&mut self, _s: &[f64]) -> Result<Vec<f64>, EnvError> {
            unimplemented!()
        }
    }

    #[derive(Default)]
    struct Log {
        greedy_with_explorer: Vec<usize>,
        greedy_without: usize,
        updates: usize,
        episodes_seen: Vec<usize>,
    }

    /// Records how it is called; acts with 0.5 always.
    struct Spy {
        log: Arc<Mutex<Log>>,
        episode: usize,
    }

    impl Agent for Spy {
        fn name(&self) -> &str {
            "spy"
        }
        fn act(&mut self, _o: &[f32], e: Option<&mut dyn Explorer>, a: &mut [f32]) {
            let mut l = self.log.lock().unwrap();
            match e {
                Some(_) => {
                    // Episode index is tracked by the explorer's observe calls.
                    let ep = self.episode;
                    if l.greedy_with_explorer.len() <= ep {
                        l.greedy_with_explorer.resize(ep + 1, 0);
                    }
                    l.greedy_with_explorer[ep] += 1;
                }
                None => l.greedy_without += 1,
            }
            a[0] = 0.5;
        }
        fn update(&mut self, _b: &Batch, _e: &mut dyn Explorer) -> UpdateStats {
            let mut l = self.log.lock().unwrap();
            l.updates += 1;
            // An update happens after the episode: the next acts belong to the next one.
            self.episode = l.episodes_seen.len();
            UpdateStats {
                loss: 1.0,
                mean_q: 2.0,
                explore_seconds: 0.0,
            }
        }
        fn save(&self, _w: &mut dyn std::io::Write) -> std::io::Result<()> {
            Ok(())
        }
        fn load(&mut self, _r: &mut dyn std::io::Read) -> std::io::Result<()> {
            Ok(())
        }
    }

    struct SpyExplorer(Arc<Mutex<Log>>);

    impl Explorer for SpyExplorer {
        fn name(&self) -> &str {
            "spy"
        }
        fn observe_episode(&mut self, ep: &Episode) {
            self.0.lock().unwrap().episodes_seen.push(ep.len());
        }
    }

    #[test]
    fn e_greedy_schedule_matches_its_closed_form() {
        let p = |e| random_action_probability(Policy::EGreedy { decay: 2.75 }, e);
        assert_eq!(p(1), 1.0);
        // episode^(-1/2.75) = 1/2 at episode 2^2.75 = 6.727; = 1/10 at 10^2.75 = 562.3.
        assert!(p(6) > 0.5 && p(7) < 0.5);
        assert!(p(562) > 0.1 && p(563) < 0.1);
        assert!((p(100) - 100f64.powf(-1.0 / 2.75)).abs() < 1e-15);
        for e in 1..1000 {
            assert!(p(e + 1) < p(e));
        }
        assert_eq!(random_action_probability(Policy::Greedy, 5), 0.0);
    }

    #[test]
    fn the_loop_follows_the_schedule_and_calls_every_hook_in_order() {
        let log = Arc::new(Mutex::new(Log::default()));
        let episodes = 120;
        let len = 100;
        let s = settings_for(
            "mountaincar",
            "rbfdqn",
            Profile::Paper,
            None,
            &[
                format!("run.episodes={episodes}"),
                "run.updates_per_episode=2".into(),
                "run.eval_episodes=1".into(),
                "agent.batch_size=150".into(),
            ],
        )
        .unwrap();
        let mut t = Trainer::with_parts(
            s,
            Box::new(Clock::new(len)),
            Box::new(Clock::new(len)),
            Box::new(Spy {
                log: log.clone(),
                episode: 0,
            }),
            Box::new(SpyExplorer(log.clone())),
        );
        let summary = t.run(&mut NullSink).unwrap();
        assert_eq!(summary.env_steps, episodes * len);
        let l = log.lock().unwrap();
        // One observe per episode with all its transitions.
        assert_eq!(l.episodes_seen, vec![len; episodes]);
        // Updates start once the buffer holds a batch (after episode 2).
        assert_eq!(l.updates, 2 * (episodes - 1));
        assert_eq!(summary.updates, l.updates);
        // Evaluation acts without the explorer: one episode of `len` steps each time.
        assert_eq!(l.greedy_without, episodes * len);
        // Episode 1 is all random; later the greedy share follows 1 - e^(-1/2.75).
        // (Episode 1 has no update before episode 2, so its acts land in slot 0
        // together with episode 2's: compare episodes 3.. only.)
        let mut expected = 0.0;
        let mut var = 0.0;
        let mut got = 0usize;
        for e in 3..=episodes {
            let p = random_action_probability(Policy::EGreedy { decay: 2.75 }, e);
            expected += (1.0 - p) * len as f64;
            var += p * (1.0 - p) * len as f64;
            got += l.greedy_with_explorer.get(e - 1).copied().unwrap_or(0);
        }
        let z = (got as f64 - expected) / var.sqrt();
        assert!(
            z.abs() < 5.0,
            "greedy acts {got}, expected {expected:.0} (z = {z:.2})"
        );
        assert!(l.greedy_with_explorer.first().copied().unwrap_or(0) > 0);
    }
}
