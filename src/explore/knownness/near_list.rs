//! Neighbour lists: the exact nearest covering point of a query that moves little
//! between calls, from a handful of rows instead of a search.
//!
//! An update's next states come back every few hundred updates, and by then the target
//! network's centroid actions have barely moved: on Hopper's episode-116 checkpoint
//! (100,755 points, 19-D), 250 updates move the winning candidate of a state by a
//! median 1.6% of its nearest distance `r` (95% of them by less than 5.5%), and a
//! ball of radius `1.2 r` around it holds a median 7 covering points (at most 30).
//! So a state keeps a [`NearList`]: a query `q0`, its nearest distance `r0`, and every
//! row within a radius `R > r0` of it. A row outside the list is farther than `R` from
//! `q0`, so farther than `R - delta` from a later query `q` at distance `delta` of
//! `q0`. So when the nearest of the list's rows and of the rows added since (scanned)
//! is at most `R - delta` from `q`, it is the exact nearest: the same bits as a search
//! (the same sums), from about ten distances. That always holds when `r0 + 2 delta <=
//! R` (the list's nearest row is then at most `r0 + delta` away), and often farther
//! out. (In molecular dynamics this is a Verlet list.) A rescaling of the covering
//! set ([`CoveringSet::rebuilds`]) moves every row, but keeps them in order, so a
//! list carries over with its radius shrunk by the smallest ratio of new to old
//! factor ([`CoveringSet::carry_from`]); adaptive factors only shrink, and late in a
//! run by little. (On Hopper a state coordinate's range widened in 11 of episodes 280
//! to 360 of a paper-length run, while a state comes back every 1.4 episodes.)

use super::tree::MAX_DIM;
use super::{CoveringSet, NearestIndex};

/// Most rows a list holds (a larger ball keeps no list).
pub const LIST_ROWS: usize = 32;

/// A list's radius over the nearest distance found when it is built: it serves queries
/// within `(MARGIN - 1) / 2` of that distance from the built one (10%).
pub const MARGIN: f32 = 1.2;

/// The smallest dimension where DOIE keeps lists by default. Below it an exact search
/// costs about as little as a lookup with its upkeep: in `benches/knownness_real.rs`
/// (the hinted call 250 updates on, with lists over without) PointMaze (4-D) 1.02,
/// MountainCar (3-D) 1.06, Acrobot (7-D) 1.15, Ball in cup (10-D, where no list was
/// kept) 1.03, and Hopper (19-D) 0.54.
pub const MIN_DIM: usize = 12;

/// Most rows added since a list was built that a lookup scans (more: rebuild it). At
/// the paper's Hopper settings about 870 rows join the set per episode, and a state
/// comes back every 250 to 660 updates (a quarter to two thirds of an episode), so a
/// list scans at most a few episodes' rows; the scan is vectorised over the rows
/// (not measured on its own).
pub const MAX_NEW_ROWS: usize = 4096;

/// Relative slack on every distance of the validity test: a summed `f32` squared
/// distance in up to 32 dimensions is within `2e-6` of the exact one.
const REL: f64 = 4e-5;

/// Relative rounding of a scaled coordinate and of a computed distance, with room
/// (`2^-24` and about `1.5e-6`, see [`NearList::frame`]).
const ETA: f64 = 1e-6;

/// Absolute slack on distances (squares below `f32`'s normal range are inexact).
const ABS: f64 = 1e-18;

const NO_GENERATION: u64 = u64::MAX;

/// The rows near one built query; see the module's documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearList {
    /// The covering set's [`CoveringSet::rebuilds`] when built ([`NO_GENERATION`]:
    /// no list).
    generation: u64,
    /// The covering set's [`CoveringSet::epoch`] when built.
    epoch: u64,
    /// The set's length when built; later rows are scanned.
    rows_then: u32,
    /// Rows in `rows`; 0 with a generation: a build refused for too many rows
    /// ([`NearList::refused`]).
    len: u32,
    /// The built query's nearest distance (computed, not squared).
    near: f32,
    /// Every row of the time whose computed squared distance to `q0` is at most the
    /// square of this is in `rows`.
    radius: f32,
    q0: [f32; MAX_DIM],
    rows: [u32; LIST_ROWS],
}

impl Default for NearList {
    fn default() -> Self {
        NearList {
            generation: NO_GENERATION,
            epoch: 0,
            rows_then: 0,
            len: 0,
            near: 0.0,
            radius: 0.0,
            q0: [0.0; MAX_DIM],
            rows: [0; LIST_ROWS],
        }
    }
}

impl NearList {
    /// Whether it holds a list.
    pub fn is_some(&self) -> bool {
        self.generation != NO_GENERATION && self.len > 0
    }

    /// Whether a build for this state was refused lately, its ball holding more than
    /// [`LIST_ROWS`] rows: over this `cover`'s current rows, with at most
    /// [`MAX_NEW_ROWS`] added since. Dense places stay dense, so a new build there
    /// would most likely be refused too (on Hopper's 299,224-point checkpoint, 15 of
    /// an update's 256 states were refused, each for about what the build of a list
    /// costs). Retried once as many rows were added as a list would scan, or after
    /// a rescaling.
    pub fn refused(&self, cover: &CoveringSet) -> bool {
        let n = cover.index().len();
        let then = self.rows_then as usize;
        self.generation != NO_GENERATION
            && self.generation == cover.rebuilds()
            && self.epoch == cover.epoch()
            && self.len == 0
            && then <= n
            && n - then <= MAX_NEW_ROWS
    }

    /// The exact nearest row of `q` (its squared distance as
    /// [`NearestIndex::dist_sq`] computes it, and the first such row), when the list
    /// proves it: built over this `cover`'s current rows, few enough rows added since,
    /// and the nearest of its rows and of those added since within its radius less the
    /// distance from `q` to the built query. `None` otherwise. Answers whenever
    /// [`NearList::serves`] says so, and often beyond.
    pub fn lookup(&self, cover: &CoveringSet, q: &[f32]) -> Option<(f32, usize)> {
        let (delta, radius, _) = self.frame(cover, q)?;
        let reach = radius * (1.0 - REL) - ABS - delta * (1.0 + REL);
        if reach <= 0.0 {
            return None;
        }
        let idx = cover.index();
        let then = self.rows_then as usize;
        let mut best = idx.nearest_in_rows(q, then, idx.len());
        for &r in &self.rows[..self.len as usize] {
            let d2 = idx.dist_sq(q, r as usize);
            if d2 < best.0 || (d2 == best.0 && (r as usize) < best.1) {
                best = (d2, r as usize);
            }
        }
        // Every other row of the list's time is farther than `reach` (by the margins,
        // in computed distances too), hence than the best.
        let b = f64::from(best.0).sqrt() * (1.0 + REL) + ABS;
        (b <= reach).then_some(best)
    }

    /// For a list over this `cover`'s rows with few enough added since: the distance
    /// from `q` to the built query, a radius beyond which every row of the list's
    /// time not in it lies from that query, and a bound on the distance from it to its
    /// nearest row of the list, all in the current scaling (`None` otherwise).
    ///
    /// Under the list's own scaling those are its radius `R` and nearest distance. A rescaling since (the
    /// covering set keeps the rows, in order, and the factors of its last
    /// generations) multiplies coordinate `i` of every row by `c_i`, the new factor
    /// over the old, up to the rounding of the scaled `f32` coordinates (relative
    /// `eta` below `2^-23`). With `q0' = c q0` (in `f64`), a row `P` outside the list
    /// then has `|P' - q0'| >= (c_min - eta c_max) |P - q0| - eta c_max |q0|`, so the
    /// radius becomes `(c_min - eta c_max) R - eta c_max |q0|` (adaptive factors only
    /// shrink: `c_i <= 1`, and late in a run barely); the nearest row, `r0` from
    /// `q0`, is at most `c_max (1 + eta) r0 + eta c_max (|q0| + r0)` from `q0'`.
    fn frame(&self, cover: &CoveringSet, q: &[f32]) -> Option<(f64, f64, f64)> {
        let idx = cover.index();
        let then = self.rows_then as usize;
        if self.generation == NO_GENERATION
            || self.epoch != cover.epoch()
            || q.len() != idx.dim()
            || then > idx.len()
            || idx.len() - then > MAX_NEW_ROWS
        {
            return None;
        }
        if self.generation == cover.rebuilds() {
            let delta = q
                .iter()
                .zip(&self.q0)
                .map(|(&a, &b)| {
                    let t = f64::from(a) - f64::from(b);
                    t * t
                })
                .sum::<f64>()
                .sqrt();
            return Some((delta, f64::from(self.radius), f64::from(self.near)));
        }
        let c = cover.carry_from(self.generation)?;
        let (mut delta2, mut norm2) = (0f64, 0f64);
        for ((&x, &x0), &ratio) in q.iter().zip(&self.q0).zip(&c.ratio) {
            let t = f64::from(x) - f64::from(x0) * ratio;
            delta2 += t * t;
            norm2 += f64::from(x0) * f64::from(x0);
        }
        // The true distance to an outside row exceeds the radius less the rounding
        // of its computed square (the range search's test) and of the square root.
        let radius = f64::from(self.radius) * (1.0 - 4.0 * ETA);
        let (norm, near) = (norm2.sqrt(), f64::from(self.near));
        let r = (c.min - ETA * c.max) * radius - ETA * c.max * norm;
        let near = c.max * (1.0 + ETA) * near + ETA * c.max * (norm + near);
        (r > 0.0).then_some((delta2.sqrt(), r, near))
    }

    /// Whether [`NearList::lookup`] answers `q` for certain, without computing a
    /// distance to a row: `q` within `(R - r0) / 2` of the built query (in the
    /// current scaling; see `frame`, a private method, for the carry-over).
    pub fn serves(&self, cover: &CoveringSet, q: &[f32]) -> bool {
        let Some((delta, radius, near)) = self.frame(cover, q) else {
            return false;
        };
        // Twice the margin: the list's nearest row, at most `r0 + delta` from `q` in
        // exact distances, is within the lookup's test in computed ones.
        let need = (near + 2.0 * delta) * (1.0 + 2.0 * REL) + ABS;
        need <= radius * (1.0 - REL) - ABS
    }

    /// Builds the list of `q` from `upper`, a squared distance at least its nearest one
    /// (a hint's): every row within `MARGIN` times its square root. Returns the exact
    /// nearest row as [`NearList::lookup`] would; `None` (and no list) when the ball
    /// holds more than [`LIST_ROWS`] rows (remembered: [`NearList::refused`]) or no row
    /// (`upper` far below the nearest distance; one a little below it still gives a
    /// correct list). `buf` is scratch space.
    pub fn build(
        &mut self,
        cover: &CoveringSet,
        q: &[f32],
        upper: f32,
        buf: &mut Vec<(f32, u32)>,
    ) -> Option<(f32, usize)> {
        self.generation = NO_GENERATION;
        let idx: &NearestIndex = cover.index();
        let d = idx.dim();
        let radius = upper.sqrt() * MARGIN;
        let r2 = radius * radius;
        if q.len() != d || d > MAX_DIM || !r2.is_finite() || idx.len() > u32::MAX as usize {
            return None;
        }
        buf.clear();
        if !idx.within(q, r2, LIST_ROWS, buf) {
            *self = NearList {
                generation: cover.rebuilds(),
                epoch: cover.epoch(),
                rows_then: idx.len() as u32,
                ..NearList::default()
            };
            return None;
        }
        let mut best = (f32::INFINITY, usize::MAX);
        for (i, &(d2, r)) in buf.iter().enumerate() {
            self.rows[i] = r;
            if d2 < best.0 || (d2 == best.0 && (r as usize) < best.1) {
                best = (d2, r as usize);
            }
        }
        if best.1 == usize::MAX {
            return None;
        }
        self.len = buf.len() as u32;
        self.rows_then = idx.len() as u32;
        self.near = best.0.sqrt();
        // The claim holds for every row whose computed squared distance is at most
        // `r2`, so for the radius `sqrt(r2)` (rounded down by the validity test).
        self.radius = r2.sqrt();
        self.q0[..d].copy_from_slice(q);
        self.epoch = cover.epoch();
        self.generation = cover.rebuilds();
        Some(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::knownness::cover::FACTOR_HISTORY;
    use crate::explore::knownness::{IndexKind, Scaling, ScalingMode};
    use rand::Rng;

    /// The exact nearest squared distance by brute force over the set's scaled rows
    /// (distances summed as every search sums them).
    fn brute(cover: &CoveringSet, q: &[f32]) -> f32 {
        let idx = cover.index();
        (0..idx.len())
            .map(|i| idx.dist_sq(q, i))
            .fold(f32::INFINITY, f32::min)
    }

    fn clustered(r: &mut impl Rng, dim: usize, n: usize, centres: &[Vec<f32>]) -> Vec<f32> {
        let mut p = Vec::with_capacity(n * dim);
        for _ in 0..n {
            let c = &centres[r.gen_range(0..centres.len())];
            p.extend(c.iter().map(|&x| x + r.gen_range(-0.4f32..0.4)));
        }
        p
    }

    #[test]
    fn lookups_are_the_exact_nearest_as_queries_drift_and_the_set_grows() {
        let mut r = crate::rng::stream(21, "near-list-test");
        let dim = 8;
        let centres: Vec<Vec<f32>> = (0..5)
            .map(|_| (0..dim).map(|_| r.gen_range(-2.0..2.0)).collect())
            .collect();
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        cover.add_episode(&clustered(&mut r, dim, 3000, &centres));
        let (mut served, mut refused, mut grown, mut beyond, mut toward) = (0, 0, 0, 0, 0);
        let mut buf = Vec::new();
        for t in 0..300 {
            let q0: Vec<f32> = clustered(&mut r, dim, 1, &centres)
                .iter()
                .map(|&x| x + r.gen_range(-0.3f32..0.3))
                .collect();
            let exact = brute(&cover, &q0);
            // From the exact distance or a looser bound.
            let upper = if t % 2 == 0 { exact } else { exact * 1.1 };
            let mut l = NearList::default();
            let Some(e) = l.build(&cover, &q0, upper, &mut buf) else {
                assert!(!l.is_some(), "a refused build keeps no list");
                continue;
            };
            assert_eq!(e.0.to_bits(), exact.to_bits(), "the build's nearest");
            assert_eq!(cover.index().dist_sq(&q0, e.1).to_bits(), exact.to_bits());
            let r0 = exact.sqrt();
            for f in [0.0f32, 0.01, 0.04, 0.08, 0.12, 0.3] {
                let dir: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.0f32..1.0)).collect();
                let norm = dir.iter().map(|x| x * x).sum::<f32>().sqrt();
                let q: Vec<f32> = q0
                    .iter()
                    .zip(&dir)
                    .map(|(&a, &b)| a + b / norm * f * r0)
                    .collect();
                match l.lookup(&cover, &q) {
                    Some(got) => {
                        served += 1;
                        assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "f {f}");
                        assert_eq!(cover.index().dist_sq(&q, got.1).to_bits(), got.0.to_bits());
                        // The sure reach: (1.2 sqrt(upper / exact) - 1) / 2 of r.
                        let reach = if t % 2 == 0 { 0.1 } else { 0.14 };
                        if f > reach {
                            beyond += 1;
                        }
                    }
                    None => {
                        refused += 1;
                        // Within its reach (a tenth of r from the exact bound).
                        assert!(!(t % 2 == 0 && f < 0.09), "refused a query {f} of r away");
                    }
                }
            }
            // Straight towards its nearest row, by 0.3 of `r`: three times the sure
            // reach, and yet the list proves the nearest (every other row is farther
            // than `1.2 r - 0.3 r` from the new query, the nearest is `0.7 r` away).
            let p: Vec<f32> = (0..dim).map(|d| cover.index().coord(e.1, d)).collect();
            let q: Vec<f32> = q0
                .iter()
                .zip(&p)
                .map(|(&a, &b)| a + 0.3 * (b - a))
                .collect();
            let got = l
                .lookup(&cover, &q)
                .expect("served towards the nearest row");
            assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "towards");
            toward += 1;
            if t % 50 == 49 {
                // New rows, one of them next to the last list's query: scanned.
                let mut ep = clustered(&mut r, dim, 200, &centres);
                ep.extend(q0.iter().map(|&x| x + 1e-3));
                cover.add_episode(&ep);
                let got = l
                    .lookup(&cover, &q0)
                    .expect("the list still serves its query");
                assert_eq!(got.0.to_bits(), brute(&cover, &q0).to_bits());
                assert_eq!(got.1, cover.len() - 1, "the new row is the nearest");
                grown += 1;
            }
        }
        assert!(
            served > 500 && refused > 200 && grown == 6 && beyond > 20 && toward > 100,
            "{served} {refused} {grown} {beyond} {toward}"
        );
    }

    /// An empty covering set at epsilon 0 under adaptive scaling (base factors 1).
    fn adaptive_cover(dim: usize) -> CoveringSet {
        let scaling = Scaling::new(ScalingMode::Adaptive, vec![1.0; dim], 1e-6);
        CoveringSet::new(0.0, scaling, IndexKind::KdTree)
    }

    #[test]
    fn lists_carry_over_rescalings_exactly() {
        let mut r = crate::rng::stream(23, "near-list-carry");
        let dim = 6;
        let mut cover = adaptive_cover(dim);
        let centres: Vec<Vec<f32>> = (0..4)
            .map(|_| (0..dim).map(|_| r.gen_range(-1.0..1.0)).collect())
            .collect();
        let raw = clustered(&mut r, dim, 4000, &centres);
        cover.add_episode(&raw);
        let scale = |cover: &CoveringSet, x: &[f32]| -> Vec<f32> {
            let mut out = vec![0f32; dim];
            cover.scaling().apply(x, &mut out);
            out
        };
        // Lists of raw queries near the data, under the first scaling.
        let mut buf = Vec::new();
        let mut lists = Vec::new();
        for _ in 0..200 {
            let x: Vec<f32> = clustered(&mut r, dim, 1, &centres);
            let q = scale(&cover, &x);
            let mut l = NearList::default();
            if l.build(&cover, &q, brute(&cover, &q), &mut buf).is_some() {
                lists.push((x, l));
            }
        }
        assert!(lists.len() > 150, "{} lists", lists.len());
        // Rescalings: a range widened by 1% in one coordinate, then by 5% in two, then
        // one doubled; the queries drift a little (raw units) meanwhile.
        let widen = |cover: &mut CoveringSet, d: usize, f: f64| {
            let s = cover.scaling();
            let mut p: Vec<f32> = (0..dim).map(|i| s.min[i] as f32).collect();
            p[d] = (s.min[d] + (s.max[d] - s.min[d]) * (1.0 + f)) as f32;
            let before = cover.rebuilds();
            cover.add_episode(&p);
            assert_eq!(cover.rebuilds(), before + 1, "a rescaling");
        };
        let (mut served, mut sures) = (Vec::new(), 0);
        for (step, (d, f)) in [(0, 0.01), (3, 0.05), (4, 0.05), (1, 1.0)]
            .into_iter()
            .enumerate()
        {
            widen(&mut cover, d, f);
            let mut n = 0;
            for (x, l) in &lists {
                let moved: Vec<f32> = x.iter().map(|&v| v + r.gen_range(-0.003..0.003)).collect();
                let q = scale(&cover, &moved);
                let sure = l.serves(&cover, &q);
                assert!(
                    !sure || l.lookup(&cover, &q).is_some(),
                    "serves, yet no lookup"
                );
                sures += usize::from(sure);
                if let Some(got) = l.lookup(&cover, &q) {
                    n += 1;
                    assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "step {step}");
                    assert_eq!(cover.index().dist_sq(&q, got.1).to_bits(), got.0.to_bits());
                }
            }
            served.push(n);
        }
        // The small rescalings keep most lists serving; halving a coordinate's factor
        // shrinks the lists' radii, so fewer serve (here none).
        assert!(
            served[0] > lists.len() / 2 && served[2] > lists.len() / 3,
            "{served:?}"
        );
        assert!(served[3] < served[2], "{served:?}");
        assert!(sures > lists.len() / 2, "serves is sure of {sures}");
        // A list of the scaling `FACTOR_HISTORY` rescalings ago still serves (tiny
        // ones, no drift); one more rescaling and it is too old to.
        let x = clustered(&mut r, dim, 1, &centres);
        let mut l = NearList::default();
        let q = scale(&cover, &x);
        l.build(&cover, &q, brute(&cover, &q), &mut buf)
            .expect("a list");
        for _ in 0..FACTOR_HISTORY {
            widen(&mut cover, r.gen_range(0..dim), 1e-4);
        }
        let q = scale(&cover, &x);
        let got = l.lookup(&cover, &q).expect("the oldest kept factors");
        assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits());
        widen(&mut cover, 0, 1e-4);
        assert_eq!(l.lookup(&cover, &scale(&cover, &x)), None, "too old");
    }

    #[test]
    fn lists_of_other_rows_serve_nothing() {
        // The same points in a new set, and the set reloaded from its own state: the
        // same generation and row count, but a new epoch.
        let mut r = crate::rng::stream(24, "near-list-epoch");
        let dim = 4;
        let pts: Vec<f32> = (0..300 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        let make = || {
            let mut c = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
            c.add_episode(&pts);
            c
        };
        let (mut a, b) = (make(), make());
        let q = vec![0.05f32; dim];
        let (mut l, mut refused) = (NearList::default(), NearList::default());
        let mut buf = Vec::new();
        l.build(&a, &q, brute(&a, &q), &mut buf).expect("a list");
        assert!(refused.build(&a, &q, 100.0, &mut buf).is_none() && refused.refused(&a));
        assert!(l.lookup(&a, &q).is_some() && l.serves(&a, &q));
        assert_eq!((a.rebuilds(), a.len()), (b.rebuilds(), b.len()));
        assert!(l.lookup(&b, &q).is_none() && !l.serves(&b, &q) && !refused.refused(&b));
        let mut out = crate::persist::Encoder::new();
        a.save_state(&mut out);
        let bytes = out.into_bytes();
        a.load_state(&mut crate::persist::Decoder::new(&bytes, "test"))
            .expect("reload");
        assert!(
            l.lookup(&a, &q).is_none() && !refused.refused(&a),
            "reloaded"
        );
    }

    #[test]
    fn lookups_stay_exact_after_a_rescaling_and_too_many_new_rows_serve_none() {
        let mut r = crate::rng::stream(22, "near-list-rescale");
        let dim = 3;
        let mut cover = adaptive_cover(dim);
        let pts: Vec<f32> = (0..500 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        cover.add_episode(&pts);
        let q0 = vec![0.1f32; dim];
        let mut l = NearList::default();
        let mut buf = Vec::new();
        assert!(l.build(&cover, &q0, brute(&cover, &q0), &mut buf).is_some());
        assert!(l.lookup(&cover, &q0).is_some());
        // A wider range changes the factors: every row moves (by a third), and what
        // a lookup answers is still exact.
        cover.add_episode(&[5.0, 5.0, 5.0]);
        assert!(cover.rebuilds() > 0);
        let third: Vec<f32> = q0.iter().map(|&x| x / 3.0).collect();
        // (Every factor is a third of the old one: the built query, mapped, is served.)
        let got = l.lookup(&cover, &third).expect("the mapped query");
        assert_eq!(got.0.to_bits(), brute(&cover, &third).to_bits());
        if let Some(got) = l.lookup(&cover, &q0) {
            assert_eq!(got.0.to_bits(), brute(&cover, &q0).to_bits());
        }
        // Too many rows added since the build: rebuild rather than scan them.
        assert!(l.build(&cover, &q0, brute(&cover, &q0), &mut buf).is_some());
        let far: Vec<f32> = (0..(MAX_NEW_ROWS + 1) * dim)
            .map(|_| r.gen_range(-0.9..0.9))
            .collect();
        cover.add_episode(&far);
        assert_eq!(cover.rebuilds(), 1, "no rescaling meanwhile");
        assert_eq!(l.lookup(&cover, &q0), None);
        // A bound below the nearest distance, or a ball past the cap: no list. The
        // second refusal is remembered until a rescaling or enough new rows.
        assert!(l.build(&cover, &q0, 0.0, &mut buf).is_none() && !l.is_some());
        assert!(!l.refused(&cover), "no row is not too many rows");
        assert!(l.build(&cover, &q0, 4.0, &mut buf).is_none() && !l.is_some());
        assert!(l.refused(&cover) && l.lookup(&cover, &q0).is_none());
        assert!(!l.serves(&cover, &q0));
        let more: Vec<f32> = (0..(MAX_NEW_ROWS + 1) * dim)
            .map(|_| r.gen_range(-0.9..0.9))
            .collect();
        let before = cover.len();
        cover.add_episode(&more[..MAX_NEW_ROWS * dim]);
        assert_eq!(cover.len() - before, MAX_NEW_ROWS, "distinct new rows");
        assert_eq!(cover.rebuilds(), 1, "no rescaling meanwhile");
        assert!(l.refused(&cover), "{MAX_NEW_ROWS} new rows: still refused");
        cover.add_episode(&more[MAX_NEW_ROWS * dim..]);
        assert!(!l.refused(&cover), "one row more: retry");
        assert!(l.build(&cover, &q0, 4.0, &mut buf).is_none() && l.refused(&cover));
        cover.add_episode(&[-9.0, -9.0, -9.0]);
        assert!(
            cover.rebuilds() > 1 && !l.refused(&cover),
            "a rescaling: retry"
        );
        assert!(!NearList::default().refused(&cover));
    }
}
