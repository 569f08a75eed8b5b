//! The epsilon-covering set of observed state-actions (paper Algorithm 1) and the
//! approximate nearest distance over it (eq. 9).
//!
//! Each episode's points are filtered in order: a point joins the set when its scaled
//! distance to the nearest covering point (including points added earlier in the same
//! episode) is strictly greater than `epsilon`. With `epsilon = 0` every distinct point
//! is kept and the distance is exact. The approximate distance of a query is
//! `max(d_nearest - epsilon, 0)`, which never exceeds the distance to the nearest
//! *observed* point (appendix 1), so approximate knownness is never below exact
//! knownness (eq. 11).
//!
//! Covering points are stored unscaled; the index holds them scaled by the current
//! factors `A`. With adaptive scaling `A` only shrinks, so the set stays a covering set
//! of the whole history when `A` changes: the points are kept, the index is rebuilt
//! under the new `A`, and the next episode is filtered under it (as the release does).
//! Points with a non-finite coordinate are counted as skipped and otherwise ignored.

use super::index::{IndexKind, NearestIndex};
use super::scaling::Scaling;
use doie_base::persist::{invalid, Decoder, Encoder};

/// Earlier generations of factors a covering set keeps ([`CoveringSet::carry_from`]).
pub(crate) const FACTOR_HISTORY: usize = 32;

/// How an earlier generation's rows map to the current ones: coordinate `i` of every
/// row was multiplied by `ratio[i]` (new factor over old, up to the rounding of the
/// scaled `f32` coordinates); `min` and `max` are the smallest and largest ratio.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Carry {
    /// Per coordinate, the current factor over the generation's.
    pub ratio: Vec<f64>,
    /// The smallest ratio.
    pub min: f64,
    /// The largest ratio.
    pub max: f64,
}

/// An earlier generation: its number, its factors and their [`Carry`] to the current.
#[derive(Debug, Clone)]
struct Generation {
    number: u64,
    factors: Vec<f64>,
    /// `None` when some ratio is not a positive finite number.
    carry: Option<Carry>,
}

/// The next [`CoveringSet::epoch`], unique in the process.
static NEXT_EPOCH: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn new_epoch() -> u64 {
    NEXT_EPOCH.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// An epsilon-covering set with its scaling and nearest-neighbour index.
#[derive(Debug)]
pub struct CoveringSet {
    dim: usize,
    epsilon: f32,
    scaling: Scaling,
    /// Unscaled covering points, row-major.
    raw: Vec<f32>,
    index: NearestIndex,
    observed: u64,
    skipped: u64,
    rebuilds: u64,
    /// Names these rows in this process: a new set, and a loaded one, get a new epoch
    /// (rows then change other than by appending).
    epoch: u64,
    /// The factors the index's rows were scaled with (generation `rebuilds`).
    indexed: Vec<f64>,
    /// Earlier generations, oldest first, at most [`FACTOR_HISTORY`], with their
    /// carry to the current factors: what a neighbour list built under an earlier
    /// scaling needs ([`CoveringSet::carry_from`]).
    history: Vec<Generation>,
    scaled: Vec<f32>,
    /// With `epsilon = 0`: the rows by a hash of their scaled coordinates, so a new
    /// point is checked against its exact duplicates only (no nearest-neighbour search;
    /// a hash shared by different points falls back to the search).
    exact: Option<std::collections::HashMap<u64, u32>>,
}

/// A hash of scaled coordinates (`-0` as `0`, so equal values hash equally).
fn key(p: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &v in p {
        let bits = if v == 0.0 { 0 } else { v.to_bits() };
        h = (h ^ u64::from(bits)).wrapping_mul(0x0000_0100_0000_01b3);
        h ^= h >> 29;
    }
    h
}

impl CoveringSet {
    /// An empty covering set of radius `epsilon >= 0` for points of the scaling's
    /// dimension.
    pub fn new(epsilon: f32, scaling: Scaling, kind: IndexKind) -> Self {
        let dim = scaling.dim();
        let indexed = scaling.factors.clone();
        CoveringSet {
            dim,
            epsilon,
            scaling,
            raw: Vec::new(),
            index: NearestIndex::new(dim, kind),
            observed: 0,
            skipped: 0,
            rebuilds: 0,
            epoch: new_epoch(),
            indexed,
            history: Vec::new(),
            scaled: vec![0.0; dim],
            exact: (epsilon == 0.0).then(Default::default),
        }
    }

    /// Whether the scaled point `p` joins the set: farther than `epsilon` from every
    /// member (with `epsilon = 0`: not equal to one).
    fn joins(&self, p: &[f32]) -> bool {
        if self.index.is_empty() {
            return true;
        }
        if let Some(map) = &self.exact {
            match map.get(&key(p)) {
                None => return true,
                Some(&row) => {
                    let same = (0..self.dim).all(|d| self.index.coord(row as usize, d) == p[d]);
                    if same {
                        return false;
                    }
                    // Another point with the same hash: decide by the search.
                }
            }
        }
        let (d2, _) = self.index.nearest(p);
        d2.sqrt() > self.epsilon
    }

    /// Adds the scaled point `p` to the index (and the duplicate map).
    /// Adds a scaled point to the index (and the duplicate map). With `bulk` (every
    /// point of a reindex, or of an episode at epsilon 0, where searches before the
    /// episode's compaction are rare: only hash collisions, which scan the deferred
    /// tail exactly) the index builds its tree once, at the compaction.
    fn push_scaled(&mut self, p: &[f32], bulk: bool) {
        if let Some(map) = &mut self.exact {
            map.entry(key(p)).or_insert(self.index.len() as u32);
        }
        if bulk {
            self.index.insert_deferred(p);
        } else {
            self.index.insert(p);
        }
    }

    /// Point dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The covering radius.
    pub fn epsilon(&self) -> f32 {
        self.epsilon
    }

    /// The current scaling.
    pub fn scaling(&self) -> &Scaling {
        &self.scaling
    }

    /// Number of covering points.
    pub fn len(&self) -> usize {
        self.raw.len() / self.dim.max(1)
    }

    /// True when the set holds no point.
    pub fn is_empty(&self) -> bool {
        self.raw.is_empty()
    }

    /// Finite points observed so far (all of them, kept or not).
    pub fn observed(&self) -> u64 {
        self.observed
    }

    /// Points ignored because a coordinate was not finite.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// A number unique in the process to these rows, as they stand but for appended
    /// rows and rescalings: a new set, and each [`CoveringSet::load_state`], get a new
    /// one. What refers to rows (neighbour lists) checks it.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// How many times the index was rebuilt because the scaling changed.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// The unscaled covering points, row-major.
    pub fn points(&self) -> &[f32] {
        &self.raw
    }

    /// The index over the scaled covering points.
    pub fn index(&self) -> &NearestIndex {
        &self.index
    }

    /// Adds one episode's points (row-major, `dim` columns): updates the scaling with
    /// them first (adaptive mode; the index is rebuilt if a factor changed), then
    /// filters them in order. Returns how many joined the set.
    pub fn add_episode(&mut self, points: &[f32]) -> usize {
        let d = self.dim;
        if d == 0 {
            return 0;
        }
        if self.scaling.observe(points) {
            self.rebuild_index();
        }
        let before = self.len();
        for p in points.chunks_exact(d) {
            if !p.iter().all(|v| v.is_finite()) {
                self.skipped += 1;
                continue;
            }
            self.scaling.apply(p, &mut self.scaled);
            if !self.scaled.iter().all(|v| v.is_finite()) {
                self.skipped += 1;
                continue;
            }
            self.observed += 1;
            if self.joins(&self.scaled) {
                self.raw.extend_from_slice(p);
                let s = std::mem::take(&mut self.scaled);
                // At epsilon 0 `joins` asks the duplicate map (the index only on a hash
                // collision, exact on the deferred tail too).
                let bulk = self.exact.is_some();
                self.push_scaled(&s, bulk);
                self.scaled = s;
            }
        }
        self.index.compact();
        self.len() - before
    }

    /// Re-inserts every covering point under the current factors, in the same row
    /// order (neighbour lists keep their rows across a rescaling), as a new generation.
    fn rebuild_index(&mut self) {
        if self.raw.is_empty() {
            // No row to move (and none a list could name).
            self.indexed = self.scaling.factors.clone();
            return;
        }
        let factors = std::mem::take(&mut self.indexed);
        self.history.push(Generation {
            number: self.rebuilds,
            factors,
            carry: None,
        });
        if self.history.len() > FACTOR_HISTORY {
            self.history.remove(0);
        }
        self.rebuilds += 1;
        self.reindex();
        // Once per rescaling, not per lookup: every kept generation's ratios to the
        // new factors.
        let now = &self.indexed;
        for g in &mut self.history {
            let ratio: Vec<f64> = now.iter().zip(&g.factors).map(|(b, a)| b / a).collect();
            let ok = ratio.iter().all(|c| c.is_finite() && *c > 0.0);
            g.carry = ok.then(|| Carry {
                min: ratio.iter().copied().fold(f64::INFINITY, f64::min),
                max: ratio.iter().copied().fold(0.0, f64::max),
                ratio,
            });
        }
    }

    /// How the rows of an earlier generation `generation` (a past value of
    /// [`CoveringSet::rebuilds`], one of the last [`FACTOR_HISTORY`]) map to the
    /// current ones; `None` for another generation, or ratios that are not positive
    /// finite numbers.
    pub(crate) fn carry_from(&self, generation: u64) -> Option<&Carry> {
        self.history
            .iter()
            .find(|g| g.number == generation)
            .and_then(|g| g.carry.as_ref())
    }

    /// The index (and duplicate map) of every covering point under the current factors.
    fn reindex(&mut self) {
        self.index.clear();
        if let Some(map) = &mut self.exact {
            map.clear();
        }
        let mut s = vec![0.0f32; self.dim];
        let raw = std::mem::take(&mut self.raw);
        for p in raw.chunks_exact(self.dim.max(1)) {
            self.scaling.apply(p, &mut s);
            self.push_scaled(&s, true);
        }
        self.raw = raw;
        self.indexed = self.scaling.factors.clone();
        self.index.compact();
    }

    /// Restores a saved set: covering points (unscaled, row-major), the scaling and the
    /// observed count. The points are inserted without filtering.
    pub fn restore(
        epsilon: f32,
        scaling: Scaling,
        kind: IndexKind,
        points: Vec<f32>,
        observed: u64,
    ) -> Self {
        let mut c = CoveringSet::new(epsilon, scaling, kind);
        c.raw = points;
        c.observed = observed;
        if c.dim > 0 {
            c.reindex();
        }
        c
    }

    /// Writes the set for a checkpoint: the covering points, the counters and the
    /// scaling's observed ranges and factors.
    pub fn save_state(&self, out: &mut Encoder) {
        out.usize(self.dim);
        out.f32s(&self.raw);
        for v in [self.observed, self.skipped, self.rebuilds] {
            out.u64(v);
        }
        out.f64s(&self.scaling.min);
        out.f64s(&self.scaling.max);
        out.f64s(&self.scaling.factors);
    }

    /// Restores what [`CoveringSet::save_state`] wrote into a set of the same
    /// dimension, radius and scaling mode, and rebuilds the index (the nearest
    /// distances are exact, so they do not depend on how the index was grown).
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        let d = self.dim;
        inp.expect_usize("the covering-set dimension", d)?;
        let raw = inp.f32s()?;
        if d > 0 && raw.len() % d != 0 {
            return Err(invalid(format!(
                "the covering set holds {} values, not a multiple of its dimension {d}",
                raw.len()
            )));
        }
        let (observed, skipped, rebuilds) = (inp.u64()?, inp.u64()?, inp.u64()?);
        let min = inp.f64s_of("the scaling minima", d)?;
        let max = inp.f64s_of("the scaling maxima", d)?;
        let factors = inp.f64s_of("the scaling factors", d)?;
        (self.scaling.min, self.scaling.max, self.scaling.factors) = (min, max, factors);
        self.raw = raw;
        (self.observed, self.skipped) = (observed, skipped);
        self.reindex();
        self.rebuilds = rebuilds;
        // New rows: nothing kept for the old ones applies (lists check the epoch).
        self.history.clear();
        self.epoch = new_epoch();
        Ok(())
    }

    /// The approximate distance `max(sqrt(d2) - epsilon, 0)` of a squared nearest
    /// distance `d2`, as every search of this set computes it.
    #[inline]
    pub fn approx_distance(&self, d2: f32) -> f32 {
        (d2.sqrt() - self.epsilon).max(0.0)
    }

    /// The largest squared distance whose approximate distance is 0 (`sqrt(x) <=
    /// epsilon` in `f32`): a query with any covering point at most this far has
    /// approximate distance 0, whichever point is the nearest.
    pub(crate) fn zero_sq(&self) -> f32 {
        let eps = self.epsilon;
        let mut x = eps * eps;
        if x == f32::INFINITY {
            // Every finite distance is within epsilon (epsilon above 1.8e19).
            return x;
        }
        while x > 0.0 && x.sqrt() > eps {
            x = x.next_down();
        }
        while x.next_up().sqrt() <= eps {
            x = x.next_up();
        }
        x
    }

    /// Approximate distances `max(d_nearest - epsilon, 0)` of already *scaled* queries
    /// (`n * dim` values, `out.len() = n`). `+inf` when the set is empty. Allocates
    /// nothing.
    pub(crate) fn approx_distances_scaled(&self, scaled_queries: &[f32], out: &mut [f32]) {
        self.index.nearest_sq_batch(scaled_queries, out);
        for o in out.iter_mut() {
            *o = self.approx_distance(*o);
        }
    }

    /// [`CoveringSet::approx_distances_scaled`] by the brute-force scan (the same
    /// results; faster than a tree for tiny sets or data a tree cannot split).
    pub(crate) fn approx_distances_scaled_scan(&self, scaled_queries: &[f32], out: &mut [f32]) {
        self.index.nearest_sq_batch_scan(scaled_queries, out);
        for o in out.iter_mut() {
            *o = self.approx_distance(*o);
        }
    }

    /// [`CoveringSet::approx_distances_scaled`] for groups of `k` consecutive queries
    /// that share their first `shared` coordinates (the same results, found with one
    /// search per group; see [`NearestIndex::nearest_sq_groups`]).
    pub(crate) fn approx_distances_scaled_groups(
        &self,
        scaled_queries: &[f32],
        k: usize,
        shared: usize,
        out: &mut [f32],
    ) {
        self.index.nearest_sq_groups(scaled_queries, k, shared, out);
        for o in out.iter_mut() {
            *o = self.approx_distance(*o);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::scaling::ScalingMode;
    use super::*;
    use rand::Rng;

    fn scaled_dist(a: &[f32], b: &[f32], f: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(f)
            .map(|((&x, &y), &s)| ((f64::from(x) - f64::from(y)) * s).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn every_observed_point_is_within_epsilon_of_the_set() {
        let mut r = doie_base::rng::stream(21, "cover-test");
        for mode in [ScalingMode::Fixed, ScalingMode::Adaptive] {
            for (dim, eps) in [(3usize, 0.1f32), (6, 0.3), (19, 0.75)] {
                let base: Vec<f64> = (0..dim).map(|i| 0.5 + i as f64 * 0.1).collect();
                let mut c = CoveringSet::new(eps, Scaling::new(mode, base, 1e-6), IndexKind::Auto);
                let mut all: Vec<f32> = Vec::new();
                for ep in 0..12 {
                    let w = 1.0 + ep as f32 * 0.2;
                    let pts: Vec<f32> = (0..150 * dim).map(|_| r.gen_range(-w..w)).collect();
                    c.add_episode(&pts);
                    all.extend_from_slice(&pts);
                    let f = &c.scaling().factors;
                    for p in all.chunks_exact(dim) {
                        let best = c
                            .points()
                            .chunks_exact(dim)
                            .map(|q| scaled_dist(p, q, f))
                            .fold(f64::INFINITY, f64::min);
                        assert!(
                            best <= f64::from(eps) * (1.0 + 1e-5) + 1e-6,
                            "{mode:?} dim {dim}: observed point {best} from the set"
                        );
                    }
                }
                // Covering points are pairwise farther than eps under the A at which
                // they were added; A only shrinks, so check only the fixed mode.
                if mode == ScalingMode::Fixed {
                    let f = &c.scaling().factors;
                    let pts: Vec<&[f32]> = c.points().chunks_exact(dim).collect();
                    for i in 0..pts.len().min(200) {
                        for j in 0..i {
                            assert!(scaled_dist(pts[i], pts[j], f) > f64::from(eps) * 0.99999);
                        }
                    }
                }
                assert_eq!(c.observed(), 12 * 150);
            }
        }
    }

    #[test]
    fn epsilon_zero_keeps_every_distinct_point_in_order() {
        let pts = [0.0f32, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5, 0.5];
        let mut c = CoveringSet::new(0.0, Scaling::fixed(vec![1.0, 1.0]), IndexKind::KdTree);
        assert_eq!(c.add_episode(&pts), 3);
        assert_eq!(c.points(), &[0.0, 0.0, 1.0, 0.0, 0.5, 0.5]);
        assert_eq!(c.observed(), 5);
    }

    #[test]
    fn within_episode_points_filter_later_ones() {
        // 0.0, 0.15, 0.3 on a line with eps 0.2: 0.15 is covered by 0.0 (added in the
        // same episode); 0.3 is 0.3 > 0.2 from 0.0 and joins. 0.2 exactly is not > 0.2.
        let mut c = CoveringSet::new(0.2, Scaling::fixed(vec![1.0]), IndexKind::BruteForce);
        assert_eq!(c.add_episode(&[0.0, 0.15, 0.3, 0.5]), 2);
        assert_eq!(c.points(), &[0.0, 0.3]);
        // Scaling by 2 gives 0, 0.3, 0.6: each is 0.3 > 0.2 from the previous, all join.
        let mut c = CoveringSet::new(0.2, Scaling::fixed(vec![2.0]), IndexKind::BruteForce);
        assert_eq!(c.add_episode(&[0.0, 0.15, 0.3]), 3);
        let mut c = CoveringSet::new(0.25, Scaling::fixed(vec![1.0]), IndexKind::BruteForce);
        assert_eq!(
            c.add_episode(&[0.0, 0.25]),
            1,
            "distance equal to eps is covered"
        );
    }

    #[test]
    fn non_finite_points_are_skipped() {
        let mut c = CoveringSet::new(0.0, Scaling::fixed(vec![1.0, 1.0]), IndexKind::Auto);
        c.add_episode(&[0.0, f32::NAN, 1.0, 1.0, f32::INFINITY, 0.0]);
        assert_eq!((c.len(), c.observed(), c.skipped()), (1, 1, 2));
    }

    #[test]
    fn zero_sq_is_the_edge_of_distance_zero() {
        for eps in [0.0f32, 1e-3, 0.1, 0.25, 0.3, 1.0, 7.77, 1e3, 1e18] {
            let c = CoveringSet::new(eps, Scaling::fixed(vec![1.0]), IndexKind::BruteForce);
            let z = c.zero_sq();
            assert_eq!(c.approx_distance(z), 0.0, "eps {eps}");
            assert!(c.approx_distance(z.next_up()) > 0.0, "eps {eps}");
            // Brute force over the neighbouring floats.
            let mut x = (eps * eps).next_down().next_down().next_down().max(0.0);
            for _ in 0..8 {
                assert_eq!(c.approx_distance(x) == 0.0, x <= z, "eps {eps}, x {x}");
                x = x.next_up();
            }
        }
        // Beyond f32's range for the square: everything finite is at distance 0.
        for eps in [1e20f32, f32::MAX] {
            let c = CoveringSet::new(eps, Scaling::fixed(vec![1.0]), IndexKind::BruteForce);
            assert_eq!(c.zero_sq(), f32::INFINITY);
            assert_eq!(c.approx_distance(f32::MAX), 0.0);
        }
    }

    #[test]
    fn approx_distance_is_shifted_by_epsilon() {
        let mut c = CoveringSet::new(0.5, Scaling::fixed(vec![1.0, 1.0]), IndexKind::Auto);
        c.add_episode(&[0.0, 0.0]);
        let mut out = [0.0f32; 3];
        c.approx_distances_scaled(&[3.0, 4.0, 0.3, 0.0, 0.0, 0.5], &mut out);
        assert_eq!(out, [4.5, 0.0, 0.0]);
    }
}
