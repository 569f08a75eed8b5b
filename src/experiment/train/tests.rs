//! The training loop's tests.

use super::*;
use crate::agent::UpdateStats;
use crate::env::{EnvError, EnvSpec, StepResult};
use crate::experiment::presets::Profile;
use crate::experiment::settings_for;
use crate::metrics::NullSink;
use std::sync::{Arc, Mutex};

/// A 2-D task whose episodes last `len` steps; the state counts steps. Its reward is
/// the action, or `pay` on every step when set.
struct Clock {
    spec: EnvSpec,
    t: usize,
    len: usize,
    pay: Option<f64>,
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
                floor_plan: None,
            },
            t: 0,
            len,
            pay: None,
        }
    }

    /// The same task paying `r` on every step whatever the action.
    fn paying(len: usize, r: f64) -> Self {
        Clock {
            pay: Some(r),
            ..Clock::new(len)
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
            reward: self.pay.unwrap_or(a[0]),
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
    fn act(&mut self, _o: &[f32], _e: &mut dyn Explorer, p: Phase, a: &mut [f32]) {
        let mut l = self.log.lock().unwrap();
        match p {
            Phase::Act => {
                // Episode index is tracked by the explorer's observe calls.
                let ep = self.episode;
                if l.greedy_with_explorer.len() <= ep {
                    l.greedy_with_explorer.resize(ep + 1, 0);
                }
                l.greedy_with_explorer[ep] += 1;
            }
            _ => l.greedy_without += 1,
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
            "replay.batch_size=150".into(),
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
    )
    .unwrap();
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

// -----------------------------------------------------------------------------
// Terminal flags and the Gaussian policy noise, through the real loop.

use crate::env::{make_env, TaskOptions};
use crate::explore::none::NoExplorer;
use crate::metrics::MetricsRow;

/// Always acts with the same action; does not learn.
struct Constant(Vec<f32>);

impl Agent for Constant {
    fn name(&self) -> &str {
        "constant"
    }
    fn act(&mut self, _o: &[f32], _e: &mut dyn Explorer, _p: Phase, a: &mut [f32]) {
        a.copy_from_slice(&self.0);
    }
    fn update(&mut self, _b: &Batch, _e: &mut dyn Explorer) -> UpdateStats {
        UpdateStats::default()
    }
    fn learns(&self) -> bool {
        false
    }
    fn save(&self, _w: &mut dyn std::io::Write) -> std::io::Result<()> {
        Ok(())
    }
    fn load(&mut self, _r: &mut dyn std::io::Read) -> std::io::Result<()> {
        Ok(())
    }
}

/// Keeps every training episode the loop reports.
#[derive(Default)]
struct EpisodeSink(Vec<Episode>);

impl Sink for EpisodeSink {
    fn episode(&mut self, _row: &MetricsRow, t: &Episode) -> std::io::Result<()> {
        self.0.push(t.clone());
        Ok(())
    }
}

/// Starts every episode of `inner` at `start` (through `set_state`).
struct StartAt {
    inner: Box<dyn Env>,
    start: Vec<f64>,
}

impl Env for StartAt {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.inner.reset(seed);
        self.inner.set_state(&self.start).unwrap()
    }
    fn step(&mut self, a: &[f64]) -> StepResult {
        self.inner.step(a)
    }
    fn set_state(&mut self, s: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.inner.set_state(s)
    }
}

fn mountaincar(limit: usize) -> Box<dyn Env> {
    let opts = TaskOptions {
        max_episode_steps: limit,
        frame_skip: 1,
        settle_steps: 0,
    };
    make_env("mountaincar", &opts).unwrap()
}

/// Runs `episodes` greedy training episodes of the constant action 0.5 on `env`
/// (no updates, no evaluation); returns the reported episodes and the trainer.
fn run_constant(env: Box<dyn Env>, episodes: usize) -> (Vec<Episode>, Trainer) {
    let s = settings_for(
        "mountaincar",
        "rbfdqn",
        Profile::Paper,
        None,
        &[
            "noise.kind=greedy".into(),
            format!("run.episodes={episodes}"),
            "run.eval_episodes=0".into(),
            "run.updates_per_episode=0".into(),
        ],
    )
    .unwrap();
    let mut t = Trainer::with_parts(
        s,
        env,
        mountaincar(5),
        Box::new(Constant(vec![0.5])),
        Box::new(NoExplorer),
    )
    .unwrap();
    let mut sink = EpisodeSink::default();
    t.run(&mut sink).unwrap();
    (sink.0, t)
}

#[test]
fn transitions_cut_by_the_time_limit_are_stored_as_not_terminal() {
    // MountainCar starts at position <= -0.4 with speed 0 and moves at most 0.07 per
    // step: after 5 steps it is at most at -0.05, far from the goal at 0.45, so every
    // episode ends by truncation.
    let (eps, t) = run_constant(mountaincar(5), 3);
    assert_eq!(eps.len(), 3);
    for ep in &eps {
        assert_eq!(ep.len(), 5, "the time limit ends the episode");
        assert_eq!(
            ep.terminals,
            vec![false; 5],
            "time-limit cut is bootstrapped"
        );
        assert!((0..5).all(|i| ep.next_state(i)[0] <= -0.05 + 1e-6));
    }
    let r = t.replay();
    assert_eq!(r.len(), 15);
    assert!((0..15).all(|i| !r.get(i).4), "replay holds a terminal flag");
}

#[test]
fn transitions_that_reach_the_goal_are_stored_as_terminal() {
    // From position 0.25, speed 0.07 with action 0.5 (speed += 0.5 * 0.0015 -
    // 0.0025 cos(3 position), position += speed), worked out by hand:
    // positions 0.318921, 0.387151, 0.455136: the goal (>= 0.45, speed >= 0) is
    // reached on step 3, with rewards -0.025, -0.025, 100 - 0.025.
    let want_pos = [0.318921, 0.387151, 0.455136];
    let want_r = [-0.025, -0.025, 99.975];
    // With a limit of 10 the goal ends the episode; with a limit of 3 the time limit
    // also fires on the goal step, and the flag must still be terminal.
    for limit in [10, 3] {
        let env = StartAt {
            inner: mountaincar(limit),
            start: vec![0.25, 0.07],
        };
        let (eps, t) = run_constant(Box::new(env), 2);
        assert_eq!(eps.len(), 2);
        for ep in &eps {
            assert_eq!(ep.state(0), &[0.25, 0.07]);
            assert_eq!(ep.terminals, vec![false, false, true], "limit {limit}");
            for i in 0..3 {
                let p = f64::from(ep.next_state(i)[0]);
                assert!((p - want_pos[i]).abs() < 1e-5, "limit {limit}: {p}");
                let r = f64::from(ep.rewards[i]);
                assert!((r - want_r[i]).abs() < 1e-4, "limit {limit}: {r}");
            }
        }
        let r = t.replay();
        assert_eq!(r.len(), 6);
        let flags: Vec<bool> = (0..6).map(|i| r.get(i).4).collect();
        assert_eq!(flags, [false, false, true, false, false, true]);
    }
}

/// A task with a 2-D action in `[-1, 1]^2` and episodes of `len` steps that
/// records every action it is stepped with.
struct ActionLog {
    spec: EnvSpec,
    t: usize,
    len: usize,
    log: Arc<Mutex<Vec<[f64; 2]>>>,
}

impl ActionLog {
    fn new(len: usize, log: Arc<Mutex<Vec<[f64; 2]>>>) -> Self {
        ActionLog {
            spec: EnvSpec {
                name: "action-log".into(),
                obs_dim: 2,
                act_dim: 2,
                action_low: vec![-1.0, -1.0],
                action_high: vec![1.0, 1.0],
                obs_low: None,
                obs_high: None,
                max_episode_steps: len,
                goal_directed: false,
                state_names: vec!["x".into(), "y".into()],
                floor_plan: None,
            },
            t: 0,
            len,
            log,
        }
    }
}

impl Env for ActionLog {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
        self.t = 0;
        vec![0.0, 0.0]
    }
    fn step(&mut self, a: &[f64]) -> StepResult {
        self.log.lock().unwrap().push([a[0], a[1]]);
        self.t += 1;
        StepResult {
            obs: vec![self.t as f64, 0.0],
            reward: 0.0,
            terminated: false,
            truncated: self.t >= self.len,
            success: false,
        }
    }
    fn set_state(&mut self, _s: &[f64]) -> Result<Vec<f64>, EnvError> {
        unimplemented!()
    }
}

/// The actions a Gaussian-noise training run with the constant greedy action
/// `greedy` sends to the environment (40 episodes of 100 steps), and the episodes
/// the loop reported.
fn gaussian_run(greedy: [f32; 2], std: f64, clip: bool) -> (Vec<[f64; 2]>, Vec<Episode>) {
    let s = settings_for(
        "pointmaze",
        "rbfdqn",
        Profile::Paper,
        None,
        &[
            "noise.kind=gaussian".into(),
            format!("noise.gaussian_std={std}"),
            format!("noise.gaussian_clip={clip}"),
            "run.episodes=40".into(),
            "run.eval_episodes=0".into(),
            "run.updates_per_episode=0".into(),
        ],
    )
    .unwrap();
    assert_eq!(s.policy(), Policy::Gaussian { std, clip });
    let log = Arc::new(Mutex::new(Vec::new()));
    let unused = Arc::new(Mutex::new(Vec::new()));
    let mut t = Trainer::with_parts(
        s,
        Box::new(ActionLog::new(100, log.clone())),
        Box::new(ActionLog::new(100, unused)),
        Box::new(Constant(greedy.to_vec())),
        Box::new(NoExplorer),
    )
    .unwrap();
    let mut sink = EpisodeSink::default();
    t.run(&mut sink).unwrap();
    let actions = log.lock().unwrap().clone();
    assert_eq!(actions.len(), 4000);
    (actions, sink.0)
}

#[test]
fn gaussian_noise_has_mean_zero_and_the_configured_std_per_dimension() {
    let std = 0.3;
    let greedy = [0.2f32, -0.3];
    let (actions, _) = gaussian_run(greedy, std, false);
    let n = actions.len() as f64;
    let noise: Vec<[f64; 2]> = actions
        .iter()
        .map(|a| [a[0] - f64::from(greedy[0]), a[1] - f64::from(greedy[1])])
        .collect();
    // Tolerances: 5 standard errors of each statistic under N(0, std^2) i.i.d.:
    // mean std/sqrt(n), sample std std/sqrt(2n), the share within one std
    // sqrt(p(1-p)/n) with p = 0.6827, a correlation 1/sqrt(n).
    let p1 = 0.682_689_5;
    for dim in 0..2 {
        let x: Vec<f64> = noise.iter().map(|e| e[dim]).collect();
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!(mean.abs() < 5.0 * std / n.sqrt(), "dim {dim}: mean {mean}");
        assert!(
            (sd - std).abs() < 5.0 * std / (2.0 * n).sqrt(),
            "dim {dim}: std {sd}"
        );
        let within = x.iter().filter(|v| v.abs() < std).count() as f64 / n;
        assert!(
            (within - p1).abs() < 5.0 * (p1 * (1.0 - p1) / n).sqrt(),
            "dim {dim}: share within one std {within} (normal: {p1})"
        );
        // Fresh draws each step: no lag-1 correlation.
        let lag: f64 = x.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1.0);
        assert!(
            (lag / (std * std)).abs() < 5.0 / n.sqrt(),
            "dim {dim}: lag-1 correlation {}",
            lag / (std * std)
        );
    }
    // Independent draws per dimension.
    let cross = noise.iter().map(|e| e[0] * e[1]).sum::<f64>() / n;
    assert!(
        (cross / (std * std)).abs() < 5.0 / n.sqrt(),
        "correlation between dimensions {}",
        cross / (std * std)
    );
}

#[test]
fn gaussian_noise_is_clipped_to_the_bounds_only_when_asked() {
    // Greedy action on the bounds: half the noisy actions fall outside them.
    let greedy = [1.0f32, -1.0];
    let n: f64 = 4000.0;
    let half_tol = 5.0 * (0.25f64 / n).sqrt();
    let (clipped, eps) = gaussian_run(greedy, 0.3, true);
    assert!(clipped
        .iter()
        .all(|a| a.iter().all(|v| (-1.0..=1.0).contains(v))));
    let at_bound = clipped.iter().filter(|a| a[0] == 1.0).count() as f64 / n;
    assert!(
        (at_bound - 0.5).abs() < half_tol,
        "share clipped {at_bound}"
    );
    let at_low = clipped.iter().filter(|a| a[1] == -1.0).count() as f64 / n;
    assert!((at_low - 0.5).abs() < half_tol, "share clipped {at_low}");
    // The episodes (hence the replay buffer) hold the executed, noisy actions.
    let stored: Vec<f32> = eps.iter().flat_map(|e| e.actions.iter().copied()).collect();
    let sent: Vec<f32> = clipped
        .iter()
        .flat_map(|a| [a[0] as f32, a[1] as f32])
        .collect();
    assert_eq!(stored, sent);

    let (raw, _) = gaussian_run(greedy, 0.3, false);
    let above = raw.iter().filter(|a| a[0] > 1.0).count() as f64 / n;
    assert!(
        (above - 0.5).abs() < half_tol,
        "share above the bound {above}"
    );
    let below = raw.iter().filter(|a| a[1] < -1.0).count() as f64 / n;
    assert!(
        (below - 0.5).abs() < half_tol,
        "share below the bound {below}"
    );
    // P(noise > 1.5 std) = 0.0668: about 267 of 4000 beyond 1.45.
    assert!(raw.iter().filter(|a| a[0] > 1.45).count() > 150);
}

/// Learns nothing; its loss becomes NaN from the third update on.
struct Diverging(usize);

impl Agent for Diverging {
    fn name(&self) -> &str {
        "diverging"
    }
    fn act(&mut self, _o: &[f32], _e: &mut dyn Explorer, _p: Phase, a: &mut [f32]) {
        a[0] = 0.0;
    }
    fn update(&mut self, _b: &Batch, _e: &mut dyn Explorer) -> UpdateStats {
        self.0 += 1;
        UpdateStats {
            loss: if self.0 >= 3 { f64::NAN } else { 1.0 },
            mean_q: 0.0,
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

#[test]
fn divergence_stops_the_run_naming_the_episode_or_marks_it() {
    let run = |mode: &str| {
        let s = settings_for(
            "mountaincar",
            "e-greedy",
            Profile::Paper,
            None,
            &[
                "run.episodes=6".into(),
                "run.updates_per_episode=2".into(),
                "run.eval_episodes=0".into(),
                "replay.batch_size=8".into(),
                format!("run.on_divergence={mode}"),
            ],
        )
        .unwrap();
        let mut t = Trainer::with_parts(
            s,
            Box::new(Clock::new(10)),
            Box::new(Clock::new(10)),
            Box::new(Diverging(0)),
            Box::new(crate::explore::none::NoExplorer),
        )
        .unwrap();
        t.run(&mut NullSink)
    };
    // Updates 1 and 2 in episode 1 are finite; update 3, in episode 2, is not.
    let e = run("stop").unwrap_err();
    assert!(matches!(e, TrainError::Diverged { episode: 2, .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("episode 2") && msg.contains("agent.lr_value"),
        "{msg}"
    );
    let summary = run("warn").unwrap();
    assert_eq!((summary.episodes, summary.diverged_at), (6, Some(2)));
}

#[test]
fn results_are_bit_identical_for_every_thread_count() {
    // Sizes where the products run as two halves and the optimisers split their passes
    // (hidden 256: the value network has more than MIN_PARALLEL_LEN parameters).
    let state_after = |agent: &str, threads: usize| {
        let mut s = settings_for(
            "pointmaze",
            "doie",
            Profile::Paper,
            None,
            &[
                "run.episodes=3".into(),
                "run.updates_per_episode=4".into(),
                "run.eval_episodes=1".into(),
                "agent.hidden=256".into(),
                format!("run.threads={threads}"),
            ],
        )
        .unwrap();
        if agent == "td3" {
            let mut u = s.to_unchecked();
            crate::experiment::presets::agent_preset(
                &mut u,
                crate::experiment::settings::AgentKind::Td3,
                Profile::Paper,
            );
            u.agent.hidden = 256;
            s = u.check().unwrap();
        }
        let mut t = Trainer::new(s).unwrap();
        t.run(&mut NullSink).unwrap();
        // Two threads even on a one-core machine (the pool is sized by the request).
        assert_eq!(crate::nn::parallel::threads(), threads);
        let c = t.checkpoint();
        c.sections()
            .map(|(n, _)| c.section(n).unwrap().to_vec())
            .collect::<Vec<_>>()
    };
    for agent in ["rbfdqn", "td3"] {
        assert!(
            state_after(agent, 1) == state_after(agent, 2),
            "{agent}: the run's state after 3 episodes differs between 1 and 2 threads"
        );
    }
}

// -----------------------------------------------------------------------------
// The release's research modes: reward-free runs, the evaluation agent.

/// Counts the explorer hooks an agent calls and keeps the largest reward magnitude
/// that reached [`Explorer::shape_rewards`].
#[derive(Default)]
struct HookLog {
    shape: usize,
    bootstrap: usize,
    optimistic: usize,
    evaluate: usize,
    train: usize,
    largest_reward: f32,
}

struct Probe(Arc<Mutex<HookLog>>);

impl Explorer for Probe {
    fn name(&self) -> &str {
        "probe"
    }
    fn shape_rewards(&mut self, _b: &Batch, r: &mut [f32]) {
        let mut l = self.0.lock().unwrap();
        l.shape += 1;
        l.largest_reward = r.iter().fold(l.largest_reward, |m, x| m.max(x.abs()));
    }
    fn bootstrap_bonus(&mut self, _b: &Batch, _bonus: &mut [f32]) -> bool {
        self.0.lock().unwrap().bootstrap += 1;
        false
    }
    fn is_optimistic(&self, _p: Phase) -> bool {
        true
    }
    fn optimistic_values(&mut self, p: Phase, _c: &crate::explore::Candidates<'_>, _q: &mut [f32]) {
        let mut l = self.0.lock().unwrap();
        match p {
            Phase::Evaluate => l.evaluate += 1,
            _ => l.optimistic += 1,
        }
    }
    fn train(&mut self, _b: &Batch) {
        self.0.lock().unwrap().train += 1;
    }
}

/// A short RBFDQN run (mountaincar's shapes) on `env` with `extra` settings and the
/// probe as its explorer: the per-episode rows and the probe's log.
fn probed_run(env: Clock, extra: &[&str]) -> (Vec<MetricsRow>, HookLog) {
    let mut set: Vec<String> = [
        "run.episodes=4",
        "run.updates_per_episode=6",
        "run.eval_episodes=1",
        "replay.batch_size=16",
        "agent.hidden=16",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    set.extend(extra.iter().map(|x| x.to_string()));
    let s = settings_for("mountaincar", "rbfdqn", Profile::Paper, None, &set).unwrap();
    let spec = env.spec.clone();
    let agent = crate::experiment::build::build_agent(&s, &spec).unwrap();
    let log = Arc::new(Mutex::new(HookLog::default()));
    let len = env.len;
    let mut t = Trainer::with_parts(
        s,
        Box::new(env),
        Box::new(Clock::new(len)),
        agent,
        Box::new(Probe(log.clone())),
    )
    .unwrap();
    t.run(&mut NullSink).unwrap();
    let rows = t.done.rows.clone();
    drop(t);
    let log = Arc::try_unwrap(log).ok().unwrap().into_inner().unwrap();
    (rows, log)
}

#[test]
fn reward_free_updates_see_no_extrinsic_reward() {
    // A task whose only reward is a trap: -1 on every step.
    let (_, paid) = probed_run(Clock::paying(20, -1.0), &[]);
    assert_eq!(
        paid.largest_reward, 1.0,
        "the ordinary run learns from the trap"
    );
    let (trap, free) = probed_run(Clock::paying(20, -1.0), &["run.reward_free=true"]);
    assert!(free.shape > 0);
    assert_eq!(free.largest_reward, 0.0);
    // The agent learns exactly as on a task without any reward: the same losses and Q.
    let (plain, _) = probed_run(Clock::paying(20, 0.0), &["run.reward_free=true"]);
    let learned = |rows: &[MetricsRow]| -> Vec<(u64, u64)> {
        rows.iter()
            .map(|r| (r.loss.to_bits(), r.mean_q.to_bits()))
            .collect()
    };
    assert_eq!(learned(&trap), learned(&plain));
    // ... while its training return still counts the trap.
    assert!(trap.iter().all(|r| r.train_return == -20.0));
}

#[test]
fn the_evaluation_agent_learns_the_extrinsic_reward_without_the_explorer() {
    let trap = || Clock::paying(20, -1.0);
    let (alone, hooks_alone) = probed_run(trap(), &["run.reward_free=true"]);
    let (with, hooks_with) = probed_run(
        trap(),
        &["run.reward_free=true", "run.evaluation_agent=true"],
    );
    // The explorer's hooks are called by the main agent only: the same calls in its
    // updates and acts, and none in evaluation, which the evaluation agent does.
    assert_eq!((hooks_alone.evaluate, hooks_with.evaluate), (4 * 20, 0));
    assert_eq!(
        (
            hooks_alone.shape,
            hooks_alone.bootstrap,
            hooks_alone.optimistic,
            hooks_alone.train
        ),
        (
            hooks_with.shape,
            hooks_with.bootstrap,
            hooks_with.optimistic,
            hooks_with.train
        )
    );
    // The main agent learns the same with or without it beside it.
    let main = |rows: &[MetricsRow]| -> Vec<(u64, u64)> {
        rows.iter()
            .map(|r| (r.loss.to_bits(), r.mean_q.to_bits()))
            .collect()
    };
    assert_eq!(main(&alone), main(&with));
    // Its own columns follow the explorer's; on the trap its Q goes below the
    // reward-free agent's (which sees no reward) and below its own on a task that
    // pays nothing.
    assert!(alone.iter().all(|r| r.explorer.is_empty()));
    let eval_q = |rows: &[MetricsRow]| rows.last().unwrap().explorer[0];
    let (zero, _) = probed_run(
        Clock::paying(20, 0.0),
        &["run.reward_free=true", "run.evaluation_agent=true"],
    );
    let (q_trap, q_zero) = (eval_q(&with), eval_q(&zero));
    assert!(q_trap < q_zero - 0.05, "trap {q_trap}, no reward {q_zero}");
    assert!(q_trap < with.last().unwrap().mean_q - 0.05);
}
