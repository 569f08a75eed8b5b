//! Knownness over an epsilon-covering set: the optimism module of DOIE.
//!
//! The knownness of a state-action `x = concat(s, a)` is `beta(d_hat(x))`, with `beta` a
//! [`Kernel`] of lengthscale `d0` and `d_hat` the approximate distance to the observed
//! state-actions (paper eq. 5 to 10): the scaled Euclidean distance ([`Scaling`]) to
//! the nearest point of an epsilon-covering set ([`CoveringSet`]) minus `epsilon`,
//! floored at 0, found with a [`NearestIndex`]. While the warm-up lasts every
//! knownness is 0, as in the release: fewer than `min_points` covering-set points when
//! `epsilon > 0`, fewer than `min_points` observed points when `epsilon = 0`.
//!
//! [`Knownness`] bundles these; [`DoieConfig`] holds and validates its settings. The
//! bounded search for each state's best candidate under any value monotone in the
//! nearest distance is [`best_candidates_by`] (DOIE's blend: [`best_candidates`]); what
//! a search keeps for a state across calls is a [`HintCache`] and [`StateLists`]. The
//! engine is exact: every search gives the bits of the plain scan, on every
//! instruction set and thread count (see the crate's README). The application `doie`
//! builds the DOIE explorer on it; this crate depends on nothing of it.

#![warn(missing_docs)]

mod best_candidate;
mod block;
mod cover;
mod hints;
mod index;
mod kernel;
mod near_list;
mod scaling;
mod sketch;
mod tree;

pub use best_candidate::{
    best_candidates, best_candidates_by, blend, Blend, CandidateValues, DistanceValues,
    MAX_CANDIDATES, NO_ROW,
};
pub use cover::CoveringSet;
pub use hints::{HintCache, NO_KEY};
pub use index::{IndexKind, NearestIndex, AUTO_TREE_MAX_DIM};
pub use kernel::Kernel;
pub use near_list::{StateLists, MIN_DIM};
pub use scaling::{Scaling, ScalingMode};

/// Settings of the knownness module and the DOIE blend (paper names).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DoieConfig {
    /// Kernel lengthscale `d0` (> 0).
    pub d0: f64,
    /// Covering radius `epsilon` (>= 0; 0 keeps every distinct point: exact knownness).
    pub epsilon: f64,
    /// Action scaling `alpha` (> 0): action dimensions are multiplied by it.
    pub alpha: f64,
    /// Knownness kernel.
    pub kernel: Kernel,
    /// Fixed or adaptive (appendix 2) scaling.
    pub scaling: ScalingMode,
    /// Per state dimension factor (the release's "state bound scale"; 1 when unknown).
    pub bound_scale: Vec<f64>,
    /// Per action dimension factor before `alpha` (None: 1 for every action dimension).
    pub action_bound_scale: Option<Vec<f64>>,
    /// Clip `Q` to at most `Q_max(s)` before blending (the release enables it in every
    /// DOIE run).
    pub clip_targets: bool,
    /// Knownness is 0 everywhere until this many covering-set points (`epsilon > 0`) or
    /// observed points (`epsilon = 0`) exist (release: 10).
    pub min_points: u64,
    /// `delta` of the adaptive denominator (> 0; paper `1e-6`).
    pub delta: f64,
    /// Nearest-neighbour backend.
    pub index: IndexKind,
}

impl Default for DoieConfig {
    /// The paper's defaults where it has them (polynomial kernel, `delta = 1e-6`, clip
    /// on, `min_points = 10`), `d0 = 1`, `epsilon = 0`, `alpha = 1`, fixed scaling, and an
    /// empty `bound_scale` (meaning "1 per state dimension", see
    /// [`DoieConfig::state_factors`]).
    fn default() -> Self {
        DoieConfig {
            d0: 1.0,
            epsilon: 0.0,
            alpha: 1.0,
            kernel: Kernel::Polynomial,
            scaling: ScalingMode::Fixed,
            bound_scale: Vec::new(),
            action_bound_scale: None,
            clip_targets: true,
            min_points: 10,
            delta: 1e-6,
            index: IndexKind::Auto,
        }
    }
}

/// An invalid setting: the field, its value and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid DOIE setting `{field}` = {value}: {allowed}")]
pub struct DoieConfigError {
    /// The setting's name.
    pub field: &'static str,
    /// The value given (formatted).
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

fn bad(field: &'static str, value: impl std::fmt::Display, allowed: &str) -> DoieConfigError {
    DoieConfigError {
        field,
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

impl DoieConfig {
    /// Checks every field for a task with the given dimensions. An empty `bound_scale`
    /// means 1 per state dimension; otherwise its length must be `obs_dim`.
    pub fn validate(&self, obs_dim: usize, act_dim: usize) -> Result<(), DoieConfigError> {
        // Both are used in f32: a value above f32's largest would become infinite
        // (the settings' own check, `schema::pos_f32`, says the same for files).
        // Subnormal or rounded to 0 in f32 is refused too.
        let normal = |x: f64| (x as f32).is_normal();
        if !(self.d0 > 0.0 && normal(self.d0)) {
            return Err(bad("d0", self.d0, "a number in [1.2e-38, 3.4e38]"));
        }
        if !(self.epsilon == 0.0 || (self.epsilon > 0.0 && normal(self.epsilon))) {
            return Err(bad(
                "epsilon",
                self.epsilon,
                "0 or a number in [1.2e-38, 3.4e38]",
            ));
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return Err(bad("alpha", self.alpha, "a finite number > 0"));
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return Err(bad(
                "delta",
                self.delta,
                "a finite number > 0 (paper: 1e-6)",
            ));
        }
        let check = |field: &'static str, v: &[f64], n: usize, what: &str| {
            if v.len() != n {
                return Err(bad(
                    field,
                    format!("{v:?}"),
                    &format!(
                        "a list of {n} numbers (one per {what} dimension), got {}",
                        v.len()
                    ),
                ));
            }
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                return Err(bad(
                    field,
                    format!("{v:?}"),
                    &format!("finite numbers > 0, found {x}"),
                ));
            }
            Ok(())
        };
        if !self.bound_scale.is_empty() {
            check("bound_scale", &self.bound_scale, obs_dim, "state")?;
        }
        if let Some(a) = &self.action_bound_scale {
            check("action_bound_scale", a, act_dim, "action")?;
        }
        Ok(())
    }

    /// `bound_scale_i * alpha_i` for the state dimensions (1 each when `bound_scale` is
    /// empty) followed by the action dimensions.
    pub fn base_factors(&self, obs_dim: usize, act_dim: usize) -> Vec<f64> {
        let mut f = self.state_factors(obs_dim);
        match &self.action_bound_scale {
            Some(a) => f.extend(a.iter().map(|x| x * self.alpha)),
            None => f.extend(std::iter::repeat_n(self.alpha, act_dim)),
        }
        f
    }

    /// The state part of [`DoieConfig::base_factors`].
    pub fn state_factors(&self, obs_dim: usize) -> Vec<f64> {
        if self.bound_scale.is_empty() {
            vec![1.0; obs_dim]
        } else {
            self.bound_scale.clone()
        }
    }
}

/// Knownness of state-actions: covering set, scaling, kernel and the `min_points` rule.
#[derive(Debug)]
pub struct Knownness {
    obs_dim: usize,
    act_dim: usize,
    kernel: Kernel,
    d0: f32,
    min_points: u64,
    cover: CoveringSet,
    scratch: Vec<f32>,
    buf: Vec<f32>,
    /// Separate choices for one state (acting when every value is computed: the
    /// warm-up, more than 64 centroids, a library caller) and batches (updates): their
    /// shapes, hence the faster search, differ.
    search: [SearchChoice; 2],
}

/// The three searches of an update's candidates, which give the same bits (tested),
/// so the choice between them changes speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Search {
    /// Each candidate through the trees, from the previous candidate's answer.
    OneByOne,
    /// One traversal per state for all its candidates.
    PerState,
    /// Every covering point, no tree.
    Scan,
}

/// Picks, by timing, among the searches ([`Search`]), for an update's candidates and
/// (separately) for one state's when acting. Which is fastest depends on the data:
/// candidates spread wide along the action dimensions favour one by one; tiny sets, or
/// points a k-d tree cannot split (uniform in many dimensions), favour the scan.
///
/// - The tree searches are timed at the start; the slower is re-tried every
///   [`SearchChoice::RETRY`] calls (while the scan leads, each in turn).
/// - The scan's time is linear in the covering points, so it is timed once (the first
///   call with points) and afterwards predicted from its time per query and point. It
///   runs when the prediction beats the faster tree search, re-timed each time; once
///   every `RETRY` calls when the prediction is within twice the tree's time; and once
///   every [`SearchChoice::RESCAN`] calls when within 8 times, since the prediction
///   rests on one set size and the trees may slow down as the set grows. It never runs
///   blindly on a large set, where it can cost many times a tree search.
/// - The scan's first timing costs a full scan: on a resumed run with a large set in
///   many dimensions, once, up to seconds (the scan column of `docs/speed-history.md`,
///   "The index alone, on every candidate (Intel Xeon)").
/// - The scan is a candidate only when `scan` allows it (the `auto` index).
#[derive(Debug, Clone, Default)]
struct SearchChoice {
    /// Smoothed seconds per query of the tree searches (one by one, per state).
    secs: [f64; 2],
    /// Seconds per query and covering point of the scan's latest timing.
    scan_unit: Option<f64>,
    calls: u64,
}

impl SearchChoice {
    const RETRY: u64 = 64;
    /// Calls between re-timings of a scan predicted up to 8 times slower (at most
    /// 8 / 1024 of the searches' time).
    const RESCAN: u64 = 16 * Self::RETRY + Self::RETRY / 4;

    fn pick(&self, points: usize, scan: bool) -> Search {
        let tree = |i: usize| {
            if i == 0 {
                Search::OneByOne
            } else {
                Search::PerState
            }
        };
        let faster = usize::from(self.secs[1] < self.secs[0]);
        let c = self.calls;
        if c < 2 {
            return tree(c as usize);
        }
        if scan && points > 0 && self.scan_unit.is_none() {
            // The scan's first timing (on a set with points: its time per point).
            return Search::Scan;
        }
        let scan_secs = match self.scan_unit {
            Some(u) if scan => u * points as f64,
            _ => f64::INFINITY,
        };
        let scanning = scan_secs < self.secs[faster];
        if c.is_multiple_of(Self::RESCAN) && !scanning && scan_secs < 8.0 * self.secs[faster] {
            // Rarely, whatever the prediction says within 8x: its time per point came
            // from one set size (per-query costs count as per-point ones), and the
            // trees may have slowed since.
            return Search::Scan;
        }
        if c % Self::RETRY == Self::RETRY / 2 && !scanning && scan_secs < 2.0 * self.secs[faster] {
            // Close: re-time the scan (its prediction carries per-query costs measured
            // on a smaller set), at most twice a tree search's cost every RETRY calls.
            return Search::Scan;
        }
        if c.is_multiple_of(Self::RETRY) {
            // Re-time a tree search: the slower one, or while the scan leads, each in
            // turn (their times grow with the set too).
            return if scanning {
                tree((c / Self::RETRY % 2) as usize)
            } else {
                tree(1 - faster)
            };
        }
        if scanning {
            Search::Scan
        } else {
            tree(faster)
        }
    }

    /// Records `secs` per query of a call of `mode` over `points` covering points.
    fn record(&mut self, mode: Search, secs: f64, points: usize) {
        let smooth =
            |old: f64, new: f64, first: bool| if first { new } else { 0.7 * old + 0.3 * new };
        match mode {
            Search::Scan => {
                // The latest timing: a scan's time hardly depends on the data, and a
                // re-timing must be able to correct an inflated first one at once.
                self.scan_unit = Some(secs / points.max(1) as f64);
            }
            Search::OneByOne | Search::PerState => {
                let i = usize::from(mode == Search::PerState);
                self.secs[i] = smooth(self.secs[i], secs, self.calls < 2);
            }
        }
        self.calls += 1;
    }
}

impl Knownness {
    /// Builds the module for a task; validates `cfg` first.
    pub fn new(cfg: &DoieConfig, obs_dim: usize, act_dim: usize) -> Result<Self, DoieConfigError> {
        cfg.validate(obs_dim, act_dim)?;
        let scaling = Scaling::new(cfg.scaling, cfg.base_factors(obs_dim, act_dim), cfg.delta);
        Ok(Self::from_parts(
            obs_dim,
            act_dim,
            cfg.kernel,
            cfg.d0 as f32,
            cfg.min_points,
            CoveringSet::new(cfg.epsilon as f32, scaling, cfg.index),
        ))
    }

    /// Assembles the module from an existing covering set (loading, tools).
    pub fn from_parts(
        obs_dim: usize,
        act_dim: usize,
        kernel: Kernel,
        d0: f32,
        min_points: u64,
        cover: CoveringSet,
    ) -> Self {
        Knownness {
            obs_dim,
            act_dim,
            kernel,
            d0,
            min_points,
            cover,
            scratch: Vec::new(),
            buf: Vec::new(),
            search: Default::default(),
        }
    }

    /// State dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// The kernel.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The lengthscale `d0`.
    pub fn d0(&self) -> f32 {
        self.d0
    }

    /// The `min_points` threshold.
    pub fn min_points(&self) -> u64 {
        self.min_points
    }

    /// Writes the covering set and scaling for a checkpoint.
    pub fn save_state(&self, out: &mut doie_base::persist::Encoder) {
        self.cover.save_state(out);
    }

    /// Restores what [`Knownness::save_state`] wrote.
    pub fn load_state(&mut self, inp: &mut doie_base::persist::Decoder<'_>) -> std::io::Result<()> {
        self.cover.load_state(inp)
    }

    /// The covering set.
    pub fn cover(&self) -> &CoveringSet {
        &self.cover
    }

    /// True while the warm-up lasts (all knownness 0), as in the release: fewer than
    /// `min_points` covering-set points when `epsilon > 0`, fewer than `min_points`
    /// observed points when `epsilon = 0` (where the release keeps every point).
    pub fn warming_up(&self) -> bool {
        let have = if self.cover.epsilon() > 0.0 {
            self.cover.len() as u64
        } else {
            self.cover.observed()
        };
        have < self.min_points
    }

    /// Adds one episode's state-actions: `states` (`T * obs_dim`) and `actions`
    /// (`T * act_dim`) row by row. Returns how many joined the covering set.
    pub fn observe(&mut self, states: &[f32], actions: &[f32]) -> usize {
        let (o, a) = (self.obs_dim, self.act_dim);
        let t = states
            .len()
            .checked_div(o)
            .unwrap_or_else(|| actions.len().checked_div(a).unwrap_or(0));
        self.buf.clear();
        for i in 0..t {
            self.buf.extend_from_slice(&states[i * o..(i + 1) * o]);
            self.buf.extend_from_slice(&actions[i * a..(i + 1) * a]);
        }
        let buf = std::mem::take(&mut self.buf);
        let added = self.cover.add_episode(&buf);
        self.buf = buf;
        added
    }

    /// Adds points that are already concatenated state-actions (`n * (obs+act)`).
    pub fn observe_points(&mut self, points: &[f32]) -> usize {
        self.cover.add_episode(points)
    }

    /// Approximate distances of unscaled concatenated points (`n * dim`, `out.len() =
    /// n`). Ignores `min_points`. Reuses internal buffers: no allocation once warm.
    pub fn approx_distances(&mut self, points: &[f32], out: &mut [f32]) {
        let d = self.cover.dim();
        self.scratch.resize(points.len(), 0.0);
        if d > 0 {
            for (p, s) in points.chunks_exact(d).zip(self.scratch.chunks_exact_mut(d)) {
                self.cover.scaling().apply(p, s);
            }
        }
        self.cover.approx_distances_scaled(&self.scratch, out);
    }

    /// Knownness of unscaled concatenated points (`n * dim`), applying `min_points`.
    pub fn knownness_points(&mut self, points: &[f32], out: &mut [f32]) {
        if self.warming_up() {
            out.fill(0.0);
            return;
        }
        self.approx_distances(points, out);
        let (k, d0) = (self.kernel, self.d0);
        for o in out.iter_mut() {
            *o = k.eval(*o, d0);
        }
    }

    /// The scaled concatenations of `n` states (`n * obs_dim`) each with `k` actions
    /// (`n * k * act_dim`), candidate `j` of state `i` at row `i * k + j`, with the
    /// covering set they are searched in. Reuses an internal buffer: no allocation
    /// once warm.
    pub fn scaled_candidates(
        &mut self,
        n: usize,
        k: usize,
        states: &[f32],
        actions: &[f32],
    ) -> (&CoveringSet, &[f32]) {
        self.scale_candidates(n, k, states, actions);
        (&self.cover, &self.scratch)
    }

    fn scale_candidates(&mut self, n: usize, k: usize, states: &[f32], actions: &[f32]) {
        let (o, a) = (self.obs_dim, self.act_dim);
        let d = o + a;
        assert_eq!(states.len(), n * o, "states length");
        assert_eq!(actions.len(), n * k * a, "actions length");
        self.scratch.resize(n * k * d, 0.0);
        let f = &self.cover.scaling().factors;
        for i in 0..n {
            let s = &states[i * o..(i + 1) * o];
            for j in 0..k {
                let row = i * k + j;
                let dst = &mut self.scratch[row * d..(row + 1) * d];
                for ((x, &v), &fa) in dst[..o].iter_mut().zip(s).zip(&f[..o]) {
                    *x = (f64::from(v) * fa) as f32;
                }
                let act = &actions[row * a..(row + 1) * a];
                for ((x, &v), &fa) in dst[o..].iter_mut().zip(act).zip(&f[o..]) {
                    *x = (f64::from(v) * fa) as f32;
                }
            }
        }
    }

    /// Knownness of candidates: `n` states (`n * obs_dim`) each with `k` actions
    /// (`n * k * act_dim`, candidate `j` of state `i` at row `i * k + j`), written to
    /// `out` (`n * k`). Builds the scaled concatenations directly in an internal buffer:
    /// no allocation once warm.
    pub fn knownness_candidates(
        &mut self,
        n: usize,
        k: usize,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) {
        assert_eq!(out.len(), n * k, "knownness output length");
        if self.warming_up() {
            out.fill(0.0);
            return;
        }
        let o = self.obs_dim;
        self.scale_candidates(n, k, states, actions);
        // The k candidates of a state share its coordinates: searched one by one, all
        // at once, or by the scan, whichever has been faster (the same results).
        let points = self.cover.len();
        let scan = self.cover.index().kind() == IndexKind::Auto;
        let choice = &mut self.search[usize::from(n > 1)];
        let mode = choice.pick(points, scan);
        let t = std::time::Instant::now();
        match mode {
            Search::PerState => self
                .cover
                .approx_distances_scaled_groups(&self.scratch, k, o, out),
            Search::OneByOne => self.cover.approx_distances_scaled(&self.scratch, out),
            Search::Scan => self.cover.approx_distances_scaled_scan(&self.scratch, out),
        }
        let per_query = t.elapsed().as_secs_f64() / (n * k).max(1) as f64;
        choice.record(mode, per_query, points);
        let (kern, d0) = (self.kernel, self.d0);
        for v in out.iter_mut() {
            *v = kern.eval(*v, d0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn cfg(d0: f64, eps: f64) -> DoieConfig {
        DoieConfig {
            d0,
            epsilon: eps,
            min_points: 0,
            ..DoieConfig::default()
        }
    }

    /// Exact knownness from all observed points, computed independently in f64.
    fn exact(all: &[f32], dim: usize, f: &[f64], q: &[f32], k: Kernel, d0: f64) -> f64 {
        let d = all
            .chunks_exact(dim)
            .map(|p| {
                p.iter()
                    .zip(q)
                    .zip(f)
                    .map(|((&x, &y), &s)| ((f64::from(x) - f64::from(y)) * s).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        f64::from(k.eval(d as f32, d0 as f32))
    }

    #[test]
    fn approximate_knownness_is_never_below_exact_knownness() {
        // Paper eq. 11, over many random sets, radii, scalings and queries.
        let mut r = doie_base::rng::stream(5, "eq11");
        for trial in 0..40 {
            let (o, a) = (r.gen_range(1..5), r.gen_range(1..3));
            let dim = o + a;
            let mut c = cfg(r.gen_range(0.05..1.0), r.gen_range(0.0..0.6));
            c.kernel = [
                Kernel::Polynomial,
                Kernel::Exponential,
                Kernel::Normal,
                Kernel::Step,
            ][trial % 4];
            c.alpha = r.gen_range(0.5..3.0);
            c.bound_scale = (0..o).map(|_| r.gen_range(0.3..3.0)).collect();
            c.scaling = if trial % 2 == 0 {
                ScalingMode::Fixed
            } else {
                ScalingMode::Adaptive
            };
            let mut kn = Knownness::new(&c, o, a).unwrap();
            let mut all = Vec::new();
            for _ in 0..r.gen_range(1..6) {
                let t = r.gen_range(1..120);
                let s: Vec<f32> = (0..t * o).map(|_| r.gen_range(-1.0..1.0)).collect();
                let ac: Vec<f32> = (0..t * a).map(|_| r.gen_range(-1.0..1.0)).collect();
                kn.observe(&s, &ac);
                for i in 0..t {
                    all.extend_from_slice(&s[i * o..(i + 1) * o]);
                    all.extend_from_slice(&ac[i * a..(i + 1) * a]);
                }
            }
            let f = kn.cover().scaling().factors.clone();
            let qs: Vec<f32> = (0..300 * dim).map(|_| r.gen_range(-1.5..1.5)).collect();
            let mut out = vec![0.0; 300];
            kn.knownness_points(&qs, &mut out);
            for (q, &k_hat) in qs.chunks_exact(dim).zip(&out) {
                let k = exact(&all, dim, &f, q, c.kernel, c.d0);
                assert!(
                    f64::from(k_hat) >= k - 1e-5,
                    "trial {trial}: k_hat {k_hat} < k {k}"
                );
            }
        }
    }

    #[test]
    fn exact_knownness_is_one_at_observed_points_and_vanishes_far_away() {
        let mut kn = Knownness::new(&cfg(0.3, 0.0), 2, 1).unwrap();
        let s = [0.1f32, 0.2, -0.5, 0.4, 0.9, -0.9];
        let a = [0.5f32, -0.5, 0.0];
        kn.observe(&s, &a);
        let mut out = [0.0f32; 3];
        kn.knownness_candidates(3, 1, &s, &a, &mut out);
        assert_eq!(out, [1.0, 1.0, 1.0]);
        // Far away: d >= 100, polynomial kernel <= 1/(1 + (100/0.3)^2).
        let mut far = [0.0f32; 1];
        kn.knownness_candidates(1, 1, &[100.0, 100.0], &[0.0], &mut far);
        assert!(far[0] < 1e-5);
        // Hand-worked: query (0.1, 0.2, 0.5 + 0.3) is 0.3 = d0 from the first point,
        // nearer than the others, so knownness = 1/(1+1) = 0.5.
        kn.knownness_candidates(1, 1, &[0.1, 0.2], &[0.8], &mut far);
        assert!((far[0] - 0.5).abs() < 1e-6, "{}", far[0]);
    }

    /// Drives a fresh choice for `calls` calls; call `i` sees `points(i)` covering
    /// points (the scan allowed when `scan`) and its pick takes `secs(i, pick, choice)`
    /// seconds per query (`choice` before the call is recorded). Returns the picks.
    fn drive(
        calls: usize,
        scan: bool,
        points: impl Fn(usize) -> usize,
        secs: impl Fn(usize, Search, &SearchChoice) -> f64,
    ) -> Vec<(usize, Search)> {
        let mut c = SearchChoice::default();
        (0..calls)
            .map(|i| {
                let p = points(i);
                let m = c.pick(p, scan);
                let t = secs(i, m, &c);
                c.record(m, t, p);
                (p, m)
            })
            .collect()
    }

    /// How many of `picks[range]` were `m`.
    fn count(picks: &[(usize, Search)], range: std::ops::Range<usize>, m: Search) -> usize {
        picks[range].iter().filter(|(_, x)| *x == m).count()
    }

    #[test]
    fn search_choice_predicts_the_scan_and_never_runs_a_slow_one_again() {
        // The scan is timed once (call 2); at 1000 points it costs 1e-9 s per query
        // and point, 1e-6 s per query: ten times the faster tree search.
        let times = |_: usize, m: Search, _: &SearchChoice| match m {
            Search::OneByOne => 2e-7,
            Search::PerState => 1e-7,
            Search::Scan => 1e-6,
        };
        let picks = drive(1000, true, |_| 1000, times);
        assert_eq!(picks[2].1, Search::Scan);
        assert_eq!(count(&picks, 0..1000, Search::Scan), 1, "{picks:?}");
        // The slower tree search is re-tried every RETRY calls, no more.
        let retries = (1000 / SearchChoice::RETRY) as usize;
        assert!(count(&picks, 0..1000, Search::OneByOne) <= retries + 2);
        // Without permission (an explicit `kd-tree` index) the scan never runs.
        let picks = drive(100, false, |_| 10, times);
        assert_eq!(count(&picks, 0..100, Search::Scan), 0);
    }

    #[test]
    fn search_choice_scans_tiny_sets_and_leaves_the_scan_when_the_set_grows() {
        // The scan costs 1e-9 s per query and point; the trees 1e-7 s per query. Up to
        // 100 points the scan is faster, beyond that a tree; from 200 points on the scan
        // is predicted to cost more than twice a tree search.
        let points = |i: usize| 10 + i / 4; // 10 to 509 points
        let by_size = drive(2000, true, points, |i, m, _| match m {
            Search::OneByOne => 1.5e-7,
            Search::PerState => 1e-7,
            Search::Scan => 1e-9 * points(i) as f64,
        });
        let share = |lo: usize, hi: usize| {
            let v: Vec<_> = by_size
                .iter()
                .filter(|(p, _)| (lo..hi).contains(p))
                .collect();
            v.iter().filter(|(_, m)| *m == Search::Scan).count() as f64 / v.len() as f64
        };
        assert!(
            share(20, 80) > 0.9,
            "scan share on tiny sets {}",
            share(20, 80)
        );
        // Up to twice the tree's time it is re-timed once every RETRY calls, beyond that
        // only once every RESCAN calls (up to 8 times the tree's time).
        let near = share(110, 200);
        assert!(
            near > 0.0 && near <= 2.0 / SearchChoice::RETRY as f64,
            "{near}"
        );
        let far = by_size
            .iter()
            .filter(|(p, m)| *p >= 200 && *m == Search::Scan)
            .count();
        assert!(far <= 2, "{far} scans on larger sets");
    }

    #[test]
    fn search_choice_corrects_an_inflated_first_scan_timing() {
        // The scan really costs 1e-9 s per query and point (1e-6 at 1000 points), the
        // trees 3e-6, but the first scan was timed 10 times too slow (a preemption):
        // predicted 3.3 times the trees, beyond the every-RETRY re-timing. The rare
        // re-timing must find the scan and keep it.
        let picks = drive(
            3000,
            true,
            |_| 1000,
            |_, m, c| match m {
                Search::Scan if c.scan_unit.is_none() => 1e-5,
                Search::Scan => 1e-6,
                _ => 3e-6,
            },
        );
        let rescan = SearchChoice::RESCAN as usize;
        let scans = count(&picks, rescan + 10..3000, Search::Scan);
        assert!(
            scans as f64 > 0.9 * (3000 - rescan - 10) as f64,
            "{scans} of {}",
            3000 - rescan - 10
        );
        // Before the re-timing, the scan ran once (its first timing).
        assert_eq!(count(&picks, 0..rescan, Search::Scan), 1);
    }

    #[test]
    fn search_choice_leaves_the_scan_when_a_tree_becomes_faster() {
        // The scan costs 1e-6 s per query throughout; the trees 2e-6 for the first 500
        // calls, then 1e-7. While the scan leads, the trees are re-timed in turn, every
        // RETRY calls; their smoothed times fall below the scan's after four re-timings
        // (2e-6 -> 1.43e-6 -> 1.03e-6 -> 0.75e-6), so by call 800 a tree leads.
        let picks = drive(
            1000,
            true,
            |_| 1000,
            |i, m, _| match m {
                Search::Scan => 1e-6,
                _ if i < 500 => 2e-6,
                _ => 1e-7,
            },
        );
        let scans = |r| count(&picks, r, Search::Scan);
        assert!(scans(100..500) > 350, "{}", scans(100..500));
        assert!(scans(800..1000) <= 1, "{}", scans(800..1000));
    }

    #[test]
    fn every_search_of_an_update_gives_the_same_knownness() {
        // Calls 0, 1 and 2 search one by one, per state and by the scan (SearchChoice);
        // later calls whichever was faster: every call gives the same bits.
        let (o, a, k, n) = (3, 2, 7, 40);
        let mut kn = Knownness::new(&cfg(0.3, 0.0), o, a).unwrap();
        let mut r = doie_base::rng::stream(4, "search-choice");
        let s: Vec<f32> = (0..3000 * o).map(|_| r.gen_range(-1.0f32..1.0)).collect();
        let act: Vec<f32> = (0..3000 * a).map(|_| r.gen_range(-1.0f32..1.0)).collect();
        kn.observe(&s, &act);
        let states: Vec<f32> = (0..n * o).map(|_| r.gen_range(-1.2f32..1.2)).collect();
        let acts: Vec<f32> = (0..n * k * a).map(|_| r.gen_range(-1.0f32..1.0)).collect();
        let mut first = vec![0f32; n * k];
        kn.knownness_candidates(n, k, &states, &acts, &mut first);
        for call in 1..70 {
            let mut out = vec![0f32; n * k];
            kn.knownness_candidates(n, k, &states, &acts, &mut out);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&first), "call {call}");
        }
        assert!(first.iter().any(|&x| x > 0.0 && x < 1.0));
    }

    #[test]
    fn min_points_gives_zero_knownness_until_enough_points() {
        let c = DoieConfig {
            min_points: 10,
            ..cfg(1.0, 0.0)
        };
        let mut kn = Knownness::new(&c, 1, 1).unwrap();
        kn.observe(&[0.0; 9], &[0.0; 9]);
        let mut out = [1.0f32];
        kn.knownness_candidates(1, 1, &[0.0], &[0.0], &mut out);
        assert_eq!(out[0], 0.0);
        kn.observe(&[0.0], &[0.0]);
        kn.knownness_candidates(1, 1, &[0.0], &[0.0], &mut out);
        assert_eq!(out[0], 1.0);
    }

    #[test]
    fn with_epsilon_the_warm_up_counts_covering_points() {
        // epsilon 0.5: 20 points at 0 and 0.1 are covered by one point; 10 points 1 apart
        // make 10 covering points, so the warm-up ends at the 10th of those, not at the
        // 10th point observed.
        let c = DoieConfig {
            min_points: 10,
            ..cfg(1.0, 0.5)
        };
        let mut kn = Knownness::new(&c, 1, 1).unwrap();
        kn.observe(&[0.0; 20], &[0.1; 20]);
        assert_eq!((kn.cover().observed(), kn.cover().len()), (20, 1));
        assert!(kn.warming_up());
        let xs: Vec<f32> = (1..=8).map(|i| i as f32).collect();
        kn.observe(&xs, &[0.0; 8]);
        assert_eq!(kn.cover().len(), 9);
        assert!(kn.warming_up());
        let mut out = [1.0f32];
        kn.knownness_candidates(1, 1, &[0.0], &[0.1], &mut out);
        assert_eq!(out[0], 0.0);
        kn.observe(&[9.0], &[0.0]);
        assert!(!kn.warming_up());
        kn.knownness_candidates(1, 1, &[0.0], &[0.1], &mut out);
        assert_eq!(out[0], 1.0);
        // With epsilon 0 every observed point counts, duplicates too.
        let mut exact = Knownness::new(
            &DoieConfig {
                min_points: 10,
                ..cfg(1.0, 0.0)
            },
            1,
            1,
        )
        .unwrap();
        exact.observe(&[0.0; 10], &[0.0; 10]);
        assert_eq!(exact.cover().len(), 1);
        assert!(!exact.warming_up());
    }

    #[test]
    fn candidates_match_concatenated_points() {
        let mut r = doie_base::rng::stream(9, "cands");
        let c = DoieConfig {
            alpha: 2.0,
            bound_scale: vec![0.55, 7.14],
            ..cfg(0.25, 0.05)
        };
        let mut kn = Knownness::new(&c, 2, 1).unwrap();
        let s: Vec<f32> = (0..200).map(|_| r.gen_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..100).map(|_| r.gen_range(-1.0..1.0)).collect();
        kn.observe(&s, &a);
        let (n, k) = (7, 5);
        let qs: Vec<f32> = (0..n * 2).map(|_| r.gen_range(-1.0..1.0)).collect();
        let qa: Vec<f32> = (0..n * k).map(|_| r.gen_range(-1.0..1.0)).collect();
        let mut out = vec![0.0; n * k];
        kn.knownness_candidates(n, k, &qs, &qa, &mut out);
        let mut pts = Vec::new();
        for i in 0..n {
            for j in 0..k {
                pts.extend_from_slice(&qs[i * 2..i * 2 + 2]);
                pts.push(qa[i * k + j]);
            }
        }
        let mut out2 = vec![0.0; n * k];
        kn.knownness_points(&pts, &mut out2);
        assert_eq!(out, out2);
    }

    #[test]
    fn validation_names_the_field() {
        let ok = DoieConfig::default();
        assert!(ok.validate(2, 1).is_ok());
        let cases: Vec<(DoieConfig, &str)> = vec![
            (
                DoieConfig {
                    d0: 0.0,
                    ..ok.clone()
                },
                "d0",
            ),
            (
                DoieConfig {
                    d0: f64::NAN,
                    ..ok.clone()
                },
                "d0",
            ),
            (
                DoieConfig {
                    epsilon: -0.1,
                    ..ok.clone()
                },
                "epsilon",
            ),
            // Beyond f32's range (they are used in f32).
            (
                DoieConfig {
                    epsilon: 1e39,
                    ..ok.clone()
                },
                "epsilon",
            ),
            (
                DoieConfig {
                    d0: 1e39,
                    ..ok.clone()
                },
                "d0",
            ),
            (
                DoieConfig {
                    alpha: 0.0,
                    ..ok.clone()
                },
                "alpha",
            ),
            (
                DoieConfig {
                    delta: 0.0,
                    ..ok.clone()
                },
                "delta",
            ),
            (
                DoieConfig {
                    bound_scale: vec![1.0],
                    ..ok.clone()
                },
                "bound_scale",
            ),
            (
                DoieConfig {
                    bound_scale: vec![1.0, -1.0],
                    ..ok.clone()
                },
                "bound_scale",
            ),
            (
                DoieConfig {
                    action_bound_scale: Some(vec![]),
                    ..ok.clone()
                },
                "action_bound_scale",
            ),
        ];
        for (c, field) in cases {
            let e = c.validate(2, 1).unwrap_err();
            assert_eq!(e.field, field);
            assert!(e.to_string().contains(field));
        }
    }
}
