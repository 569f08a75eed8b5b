//! The DOIE explorer: optimistic values `Q+ = k Q' + (1 - k) Q_max(s)` (paper eq. 2)
//! with `k` the knownness of `concat(s, a)` over the covering set of everything the
//! agent has done, used both to bootstrap (eq. 3) and to act (eq. 4).
//!
//! `Q' = min(Q, Q_max(s))` when `clip_targets` is on (the default; the release enables it
//! in every DOIE run), else `Q' = Q`. `Q_max(s)` comes from a [`QMax`] provider
//! evaluated at the candidate's state. After each training episode the knownness
//! absorbs that episode's `(s_t, a_t)`.
//!
//! Per-episode stats ([`Explorer::stat_names`], unit in brackets): `covering_points`,
//! `observed_points`, `kept_share` (covering / observed), and
//! `knownness_per_update[s]`, the mean time of one bootstrap-phase call, that is the
//! knownness time per update, averaged over the updates since the previous episode was
//! observed (if there were none, the previous window's mean). For RBFDQN with trees
//! the call is the bounded search of each next state's best candidate
//! ([`engine::best_candidates`]); otherwise (TD3, no trees, warm-up) the knownness
//! of every candidate plus the blend. Runs from before the bounded search timed every
//! candidate's knownness, so their column is not comparable with today's.

pub mod files;

use std::path::Path;
use std::time::Instant;

use self::files as io;
use super::knownness::{
    self as engine, blend, Blend, DoieConfig, DoieConfigError, HintCache, Knownness, StateLists,
};
use super::q_max::QMax;
use super::{Candidates, Explorer, Phase};
use crate::replay::Episode;

// The hint cache's "no state" key is the replay buffer's "no slot".
const _: () = assert!(crate::replay::NO_SLOT == engine::NO_KEY);

/// DOIE: knownness-weighted optimism.
#[derive(Debug)]
pub struct DoieExplorer {
    knownness: Knownness,
    /// Knownness over the state alone (`explore.doie.state_only_knownness`): the covering
    /// set holds states, and every candidate action of a state is as known as it.
    state_only: bool,
    /// One knownness per state of a call, when `state_only`.
    ks_buf: Vec<f32>,
    q_max: Box<dyn QMax>,
    clip_targets: bool,
    k_buf: Vec<f32>,
    /// `Q_max(s)` of each state of a call.
    qm_buf: Vec<f32>,
    /// The covering rows found near each next state's candidates and its neighbour
    /// list, by replay slot: the next search of the same state starts from them. Not
    /// saved with a checkpoint: they change no answer, only the time.
    hints: HintCache,
    /// Whether the TD target keeps neighbour lists (`None`: from
    /// [`engine::MIN_DIM`] dimensions on; set only to measure them).
    lists: Option<bool>,
    /// One call's hints and lists.
    hint_buf: Vec<u32>,
    list_buf: Vec<StateLists>,
    window_secs: f64,
    window_calls: u64,
    last_mean: f64,
}

impl DoieExplorer {
    /// Builds the explorer for a task (validates `cfg`).
    pub fn new(
        cfg: &DoieConfig,
        obs_dim: usize,
        act_dim: usize,
        q_max: Box<dyn QMax>,
    ) -> Result<Self, DoieConfigError> {
        Ok(Self::from_knownness(
            Knownness::new(cfg, obs_dim, act_dim)?,
            q_max,
            cfg.clip_targets,
        ))
    }

    /// The state-only ablation: knownness over the states alone (the action's settings
    /// of `cfg`, `alpha` and `action_bound_scale`, do not apply).
    pub fn state_only(
        cfg: &DoieConfig,
        obs_dim: usize,
        q_max: Box<dyn QMax>,
    ) -> Result<Self, DoieConfigError> {
        let cfg = DoieConfig {
            action_bound_scale: None,
            ..cfg.clone()
        };
        let mut x =
            Self::from_knownness(Knownness::new(&cfg, obs_dim, 0)?, q_max, cfg.clip_targets);
        x.state_only = true;
        Ok(x)
    }

    /// Wraps an existing knownness module (e.g. one loaded from a run); a module over
    /// states alone (no action dimension) makes a state-only explorer.
    pub fn from_knownness(knownness: Knownness, q_max: Box<dyn QMax>, clip_targets: bool) -> Self {
        DoieExplorer {
            state_only: knownness.act_dim() == 0,
            ks_buf: Vec::new(),
            knownness,
            q_max,
            clip_targets,
            k_buf: Vec::new(),
            qm_buf: Vec::new(),
            hints: HintCache::default(),
            lists: None,
            hint_buf: Vec::new(),
            list_buf: Vec::new(),
            window_secs: 0.0,
            window_calls: 0,
            last_mean: 0.0,
        }
    }

    /// The hints kept for the TD target's states, by key (a benchmark puts back the
    /// ones an earlier call left, to time the same call again).
    pub fn hints_mut(&mut self) -> &mut HintCache {
        &mut self.hints
    }

    /// Keeps neighbour lists in the TD target or not, whatever the dimension (by
    /// default: from [`engine::MIN_DIM`] dimensions on). Changes no answer: for
    /// benchmarks that measure them.
    pub fn set_lists(&mut self, on: bool) {
        self.lists = Some(on);
    }

    /// Whether the TD target keeps neighbour lists.
    fn lists_on(&self) -> bool {
        self.lists
            .unwrap_or(self.knownness.cover().dim() >= engine::MIN_DIM)
    }

    /// Adds a call started at `t0` (see [`window_start`]) to the window behind
    /// `knownness_per_update`.
    fn count_window(&mut self, t0: Option<Instant>) {
        if let Some(t0) = t0 {
            self.window_secs += t0.elapsed().as_secs_f64();
            self.window_calls += 1;
        }
    }

    /// The knownness module.
    pub fn knownness(&self) -> &Knownness {
        &self.knownness
    }

    /// The knownness values of the last call that computed every candidate's
    /// (`n * k`): [`Explorer::optimistic_values`] outside evaluation, or an
    /// [`Explorer::optimistic_argmax`] that did not bound them (the warm-up, an index
    /// without trees, more than [`engine::MAX_CANDIDATES`] candidates). Evaluation
    /// computes none.
    pub fn last_knownness(&self) -> &[f32] {
        &self.k_buf
    }

    /// Loads a knownness module saved by [`Explorer::save`] from a run folder.
    pub fn load_knownness(dir: &Path) -> Result<Knownness, io::KnownnessIoError> {
        use crate::runs::{COVER_FILE, META_FILE};
        io::load(
            &dir.join(COVER_FILE),
            &dir.join(META_FILE),
            super::knownness::IndexKind::Auto,
        )
    }

    fn mean_call_secs(&self) -> f64 {
        if self.window_calls > 0 {
            self.window_secs / self.window_calls as f64
        } else {
            self.last_mean
        }
    }
}

/// The start of a call that `knownness_per_update` times: the TD target's only.
fn window_start(phase: Phase) -> Option<Instant> {
    (phase == Phase::Bootstrap).then(Instant::now)
}

impl Explorer for DoieExplorer {
    fn name(&self) -> &str {
        "doie"
    }

    fn observe_episode(&mut self, episode: &Episode) {
        let actions: &[f32] = if self.state_only {
            &[]
        } else {
            &episode.actions
        };
        self.knownness.observe(&episode.states, actions);
        if self.window_calls > 0 {
            self.last_mean = self.window_secs / self.window_calls as f64;
        }
        self.window_secs = 0.0;
        self.window_calls = 0;
    }

    fn is_optimistic(&self, phase: Phase) -> bool {
        phase != Phase::Evaluate || self.clip_targets
    }

    fn optimistic_values(&mut self, phase: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        let t0 = window_start(phase);
        let nk = c.n * c.k;
        assert_eq!(q.len(), nk, "Q-values must be n * k");
        if phase == Phase::Evaluate {
            // No optimism in evaluation; the release still clips at Q_max(s).
            if self.clip_targets {
                for i in 0..c.n {
                    let qm = self
                        .q_max
                        .value(&c.states[i * c.obs_dim..(i + 1) * c.obs_dim]);
                    for qv in &mut q[i * c.k..(i + 1) * c.k] {
                        *qv = qv.min(qm);
                    }
                }
            }
            return;
        }
        self.k_buf.resize(nk, 0.0);
        if self.state_only {
            // One query per state, shared by its candidates.
            self.ks_buf.resize(c.n, 0.0);
            self.knownness
                .knownness_candidates(c.n, 1, c.states, &[], &mut self.ks_buf);
            for (row, &k) in self.k_buf.chunks_exact_mut(c.k).zip(&self.ks_buf) {
                row.fill(k);
            }
        } else {
            self.knownness
                .knownness_candidates(c.n, c.k, c.states, c.actions, &mut self.k_buf);
        }
        for i in 0..c.n {
            let qm = self
                .q_max
                .value(&c.states[i * c.obs_dim..(i + 1) * c.obs_dim]);
            let row = i * c.k..(i + 1) * c.k;
            for (qv, &k) in q[row.clone()].iter_mut().zip(&self.k_buf[row]) {
                *qv = blend(*qv, k, qm, self.clip_targets);
            }
        }
        self.count_window(t0);
    }

    /// In the TD target and in acting, with trees: [`engine::best_candidates`],
    /// which searches exactly only the candidates that may be the best (the same
    /// answers as every value's argmax). Elsewhere (evaluation, the warm-up, a scan
    /// only, more than [`engine::MAX_CANDIDATES`] candidates) every value, as the
    /// default does. In the TD target, when the states have keys, each search starts
    /// from the rows kept for that state the last time (its hints). Only the TD
    /// target's calls count in `knownness_per_update`.
    fn optimistic_argmax(
        &mut self,
        phase: Phase,
        c: &Candidates<'_>,
        q: &mut [f32],
        best: &mut [(usize, f32)],
    ) {
        // State-only knownness is one query per state: every value is as cheap.
        let bounded = matches!(phase, Phase::Bootstrap | Phase::Act)
            && !self.state_only
            && c.k <= engine::MAX_CANDIDATES
            && !self.knownness.warming_up()
            && self.knownness.cover().index().uses_tree();
        if !bounded {
            return super::every_value_argmax(self, phase, c, q, best);
        }
        let t0 = window_start(phase);
        assert_eq!(q.len(), c.n * c.k, "Q-values must be n * k");
        assert_eq!(best.len(), c.n, "one best candidate per state");
        self.qm_buf.clear();
        for i in 0..c.n {
            let s = &c.states[i * c.obs_dim..(i + 1) * c.obs_dim];
            self.qm_buf.push(self.q_max.value(s));
        }
        let b = Blend {
            kernel: self.knownness.kernel(),
            d0: self.knownness.d0(),
            clip: self.clip_targets,
        };
        // Hints in the TD target, whose states have keys (their replay slots).
        let keys = c
            .keys
            .filter(|k| phase == Phase::Bootstrap && k.len() == c.n);
        self.hint_buf.clear();
        self.hint_buf.resize(c.n * c.k, engine::NO_ROW);
        self.list_buf.clear();
        if let Some(keys) = keys {
            if self.lists_on() {
                self.list_buf.resize(c.n, StateLists::default());
            }
            self.hints
                .gather(keys, c.k, &mut self.hint_buf, &mut self.list_buf);
        }
        let (cover, scaled) = self
            .knownness
            .scaled_candidates(c.n, c.k, c.states, c.actions);
        let values = engine::CandidateValues {
            scaled,
            k: c.k,
            q,
            q_max: &self.qm_buf,
        };
        engine::best_candidates(
            cover,
            b,
            &values,
            &mut self.hint_buf,
            &mut self.list_buf,
            best,
        );
        if let Some(keys) = keys {
            self.hints.store(keys, c.k, &self.hint_buf, &self.list_buf);
        }
        self.count_window(t0);
    }

    fn stat_names(&self) -> Vec<String> {
        [
            "covering_points[points]",
            "observed_points[points]",
            "kept_share[fraction]",
            "knownness_per_update[s]",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn episode_stats(&self) -> Vec<(String, f64)> {
        let c = self.knownness.cover();
        let (kept, seen) = (c.len() as f64, c.observed() as f64);
        let names = self.stat_names();
        let vals = [
            kept,
            seen,
            if seen > 0.0 { kept / seen } else { 0.0 },
            self.mean_call_secs(),
        ];
        names.into_iter().zip(vals).collect()
    }

    fn save(&self, dir: &Path) -> std::io::Result<()> {
        use crate::runs::{COVER_FILE, META_FILE};
        io::save(&self.knownness, &dir.join(COVER_FILE), &dir.join(META_FILE))
    }

    fn save_state(&self, out: &mut crate::persist::Encoder) {
        self.knownness.save_state(out);
    }

    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        // Rows of another covering set would be poor hints (and its lists are refused:
        // the set's epoch changes); start afresh.
        self.hints = HintCache::default();
        self.knownness.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::q_max::{ConstantQMax, MountainCarQMax};
    use rand::Rng;

    fn explorer(clip: bool) -> DoieExplorer {
        let cfg = DoieConfig {
            d0: 1.0,
            epsilon: 0.0,
            min_points: 0,
            clip_targets: clip,
            ..DoieConfig::default()
        };
        DoieExplorer::new(&cfg, 1, 1, Box::new(ConstantQMax(10.0))).unwrap()
    }

    #[test]
    fn evaluation_only_clips_at_q_max() {
        // Nothing seen: acting would be fully optimistic (Q_max = 10 everywhere),
        // evaluating is not: it clips at Q_max (ties then go to the first centroid), and
        // without clipping leaves Q alone.
        let states = [5.0f32];
        let actions = [0.0f32, 0.5, -0.5];
        let c = Candidates {
            n: 1,
            k: 3,
            obs_dim: 1,
            act_dim: 1,
            states: &states,
            actions: &actions,
            keys: None,
        };
        let mut ex = explorer(true);
        assert!(ex.is_optimistic(Phase::Evaluate));
        let mut q = [20.0f32, 5.0, 30.0];
        ex.optimistic_values(Phase::Evaluate, &c, &mut q);
        assert_eq!(q, [10.0, 5.0, 10.0]);
        let mut acting = [20.0f32, 5.0, 30.0];
        ex.optimistic_values(Phase::Act, &c, &mut acting);
        assert_eq!(acting, [10.0, 10.0, 10.0]);
        assert_eq!(crate::nn::rbf::argmax(&q).0, 0);
        let ex = explorer(false);
        assert!(!ex.is_optimistic(Phase::Evaluate));
        assert!(ex.is_optimistic(Phase::Act) && ex.is_optimistic(Phase::Bootstrap));
    }

    #[test]
    fn state_only_knownness_is_the_states_knownness_by_brute_force() {
        // 2-D states, 2-D actions, per-state factors 0.5 and 2; exact knownness
        // (epsilon 0), polynomial kernel 1 / (1 + (d / d0)^2) with d0 = 0.7.
        let cfg = DoieConfig {
            d0: 0.7,
            epsilon: 0.0,
            min_points: 0,
            bound_scale: vec![0.5, 2.0],
            ..DoieConfig::default()
        };
        let mut ex = DoieExplorer::state_only(&cfg, 2, Box::new(ConstantQMax(1.0))).unwrap();
        let mut rng = crate::rng::stream(7, "state-only-test");
        let mut ep = Episode::new(2, 2);
        let mut seen = Vec::new();
        for _ in 0..60 {
            let s = [rng.gen_range(-1.0f32..1.0), rng.gen_range(-1.0f32..1.0)];
            let a = [rng.gen_range(-1.0f32..1.0), rng.gen_range(-1.0f32..1.0)];
            ep.push(&s, &a, 0.0, &s, false);
            seen.push(s);
        }
        ex.observe_episode(&ep);
        let (n, k) = (5, 4);
        let states: Vec<f32> = (0..n * 2).map(|_| rng.gen_range(-1.5f32..1.5)).collect();
        let actions: Vec<f32> = (0..n * k * 2)
            .map(|_| rng.gen_range(-1.0f32..1.0))
            .collect();
        let c = Candidates {
            n,
            k,
            obs_dim: 2,
            act_dim: 2,
            states: &states,
            actions: &actions,
            keys: None,
        };
        // Q = 0 and Q_max = 1: Q+ = 1 - k.
        let mut q = vec![0.0f32; n * k];
        ex.optimistic_values(Phase::Act, &c, &mut q);
        for i in 0..n {
            let d = seen
                .iter()
                .map(|p| {
                    let dx = 0.5 * f64::from(states[2 * i] - p[0]);
                    let dy = 2.0 * f64::from(states[2 * i + 1] - p[1]);
                    (dx * dx + dy * dy).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            let want = 1.0 / (1.0 + (d / 0.7).powi(2));
            for j in 0..k {
                let got = 1.0 - f64::from(q[i * k + j]);
                assert!(
                    (got - want).abs() < 1e-5,
                    "state {i} action {j}: {got} against {want}"
                );
            }
        }
        // The best candidate is the best Q's, whatever the actions.
        let mut best = vec![(0, 0.0); n];
        let mut qq: Vec<f32> = (0..n * k).map(|x| (x % k) as f32 * 0.1).collect();
        ex.optimistic_argmax(Phase::Bootstrap, &c, &mut qq, &mut best);
        assert!(best.iter().all(|b| b.0 == k - 1));
        // The covering set holds states only.
        assert_eq!(ex.knownness().cover().dim(), 2);
    }

    #[test]
    fn blend_on_hand_worked_numbers() {
        let mut ex = explorer(true);
        let mut ep = Episode::new(1, 1);
        ep.push(&[0.0], &[0.0], 0.0, &[0.0], false);
        ex.observe_episode(&ep);
        // Candidates at distance 0, 1 and 2 from the observed (0, 0) point, d0 = 1:
        // k = 1, 1/2, 1/5.
        let states = [0.0f32];
        let actions = [0.0f32, 1.0, 2.0];
        let c = Candidates {
            n: 1,
            k: 3,
            obs_dim: 1,
            act_dim: 1,
            states: &states,
            actions: &actions,
            keys: None,
        };
        let mut q = [4.0f32, 4.0, 30.0];
        ex.optimistic_values(Phase::Bootstrap, &c, &mut q);
        // 1*4 + 0*10 = 4; 0.5*4 + 0.5*10 = 7; clipped Q' = 10: 0.2*10 + 0.8*10 = 10.
        assert!((q[0] - 4.0).abs() < 1e-6);
        assert!((q[1] - 7.0).abs() < 1e-6);
        assert!((q[2] - 10.0).abs() < 1e-6);
        // Without clipping: 0.2*30 + 0.8*10 = 14.
        let mut ex = explorer(false);
        ex.observe_episode(&ep);
        let mut q = [4.0f32, 4.0, 30.0];
        ex.optimistic_values(Phase::Act, &c, &mut q);
        assert!((q[2] - 14.0).abs() < 1e-5);
        let stats = ex.episode_stats();
        assert_eq!(stats[0], ("covering_points[points]".to_string(), 1.0));
        assert_eq!(stats.len(), ex.stat_names().len());
    }

    #[test]
    fn optimism_never_lowers_q_below_q_max() {
        // Q+ >= Q whenever Q <= Q_max, for random knownness, shaped Q_max and both clip
        // settings.
        let mut r = crate::rng::stream(4, "doie-test");
        for clip in [true, false] {
            let cfg = DoieConfig {
                d0: 0.3,
                epsilon: 0.05,
                min_points: 0,
                clip_targets: clip,
                bound_scale: vec![0.55, 7.14],
                ..DoieConfig::default()
            };
            let mut ex =
                DoieExplorer::new(&cfg, 2, 1, Box::new(MountainCarQMax::shaping(0.99))).unwrap();
            let mut ep = Episode::new(2, 1);
            for _ in 0..300 {
                let s = [r.gen_range(-1.2..0.6), r.gen_range(-0.07..0.07)];
                ep.push(&s, &[r.gen_range(-1.0..1.0)], 0.0, &s, false);
            }
            ex.observe_episode(&ep);
            let (n, k) = (64, 8);
            let states: Vec<f32> = (0..n)
                .flat_map(|_| [r.gen_range(-1.2..0.6), r.gen_range(-0.07..0.07)])
                .collect();
            let actions: Vec<f32> = (0..n * k).map(|_| r.gen_range(-1.0..1.0)).collect();
            let qm = MountainCarQMax::shaping(0.99);
            let q0: Vec<f32> = (0..n * k)
                .map(|j| qm.value(&states[(j / k) * 2..]) * r.gen_range(-1.0..1.0))
                .collect();
            let mut q = q0.clone();
            let c = Candidates {
                n,
                k,
                obs_dim: 2,
                act_dim: 1,
                states: &states,
                actions: &actions,
                keys: None,
            };
            ex.optimistic_values(Phase::Bootstrap, &c, &mut q);
            let ks = ex.last_knownness().to_vec();
            assert!(
                ks.iter().any(|&v| v > 0.01 && v < 0.99),
                "knownness all 0/1"
            );
            for j in 0..n * k {
                assert!(q[j] >= q0[j] - 1e-4, "Q+ {} < Q {}", q[j], q0[j]);
                assert!(q[j] <= qm.value(&states[(j / k) * 2..]) + 1e-4);
            }
        }
    }

    #[test]
    fn warm_up_gives_full_optimism_and_save_writes_files() {
        let cfg = DoieConfig::default(); // min_points 10
        let mut ex = DoieExplorer::new(&cfg, 1, 1, Box::new(ConstantQMax(1.0))).unwrap();
        let c = Candidates {
            n: 1,
            k: 1,
            obs_dim: 1,
            act_dim: 1,
            states: &[0.0],
            actions: &[0.0],
            keys: None,
        };
        let mut q = [-3.0f32];
        ex.optimistic_values(Phase::Act, &c, &mut q);
        assert_eq!(q[0], 1.0);
        let dir = tempfile::tempdir().unwrap();
        ex.save(dir.path()).unwrap();
        let back = DoieExplorer::load_knownness(dir.path()).unwrap();
        assert_eq!(back.cover().len(), 0);
    }
}
