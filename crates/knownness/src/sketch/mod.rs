//! A tree's points projected on their leading principal axes, as small integers: a
//! lower bound on every distance of a leaf block that reads a third of its bytes.
//!
//! In 19 dimensions (Hopper's state-actions), a search from a hint scans many leaf
//! blocks whose points cannot beat the hint, and once the set no longer fits the cache
//! it is bound by memory. The first third of a block's coordinates, summed, lets many
//! of those blocks through to the rest; [`SKETCH_DIM`] principal coordinates, from 24
//! bytes a point instead of 76, let far fewer through on that data (measured:
//! `docs/speed-history.md`, "Principal-coordinate sketches").
//!
//! Each coordinate is stored as a 13-bit integer on one grid for all axes (its
//! spacing is the sketch's `step`), so a block's sums are exact integers, two
//! coordinates per multiply-add instruction (`vpmaddwd`). The first version stored
//! half-precision floats, whose block check was bound by the conversions and the adds,
//! not by memory, and stopping it after its first few coordinates did not help
//! (measured: `docs/speed-history.md`, "The sketch on an integer grid").
//!
//! The bound is exact: a block is skipped only when no point of it can have a computed
//! distance (the scan's `f32` sum) below the best, whatever the rounding of the
//! projection, the points' and the query's grid values and the threshold's own
//! arithmetic. Each of those errors is bounded (the points' by measuring them at the
//! build), and [`Sketch::threshold`] widens the test by all of them. So searches
//! return the same rows and bits with and without a sketch; only their speed changes.

use super::block::LEAF;

/// Principal coordinates kept per point (even: they are summed in pairs).
pub const SKETCH_DIM: usize = 12;

/// Coordinate pairs per point.
const PAIRS: usize = SKETCH_DIM / 2;

/// Grid values per block.
const BLOCK: usize = SKETCH_DIM * LEAF;

/// A block's grid values (see [`Sketch`]'s `vals`).
type Block = [i16; BLOCK];

/// Where coordinate `i` of slot `l` lies in a block's values: pair by pair, each slot's
/// pair in one 32-bit lane.
#[inline(always)]
const fn within_block(i: usize, l: usize) -> usize {
    ((i / 2) * LEAF + l) * 2 + i % 2
}

/// Trees of at least this many dimensions get a sketch (below, the first coordinates
/// of a block already bound it well at a few bytes more).
pub const SKETCH_MIN_DIM: usize = 16;

/// Trees of fewer points get no sketch: their searches reach few blocks, and the
/// query's projection (once per tree) and the axes' estimate cost more than the sketch
/// saves on a forest of small trees (measured: `docs/speed-history.md`,
/// "Principal-coordinate sketches", its "Not on every tree").
pub const SKETCH_MIN_POINTS: usize = 4096;

/// Least share of the sample's variance the axes must hold for a sketch. Without a
/// low-dimensional structure (uniform data) the bound skips little and costs a pass;
/// Hopper's state-actions clear it easily (the shares: `docs/speed-history.md`,
/// "Principal-coordinate sketches").
pub const SKETCH_MIN_SHARE: f64 = 0.9;

/// At most this many points estimate the principal axes (spread over the tree): any
/// orthonormal axes give a true bound, so a sample serves as well as every point.
const SAMPLE: usize = 4096;

/// Largest magnitude of a grid value. Differences then stay within `i16`, and a sum
/// of [`SKETCH_DIM`] squared differences within `i32`: `12 * 8190^2 < 2^31`.
pub const CODE_MAX: i32 = 4095;

/// The grid spans this many times the sample's largest projection (points beyond
/// it make the build measure the whole set's range and code again).
const SPAN: f64 = 1.25;

/// A threshold no sum reaches: nothing is skipped.
pub const NEVER: i32 = i32::MAX;

// Pairs; differences within `i16`; sums below `NEVER`.
const _: () = assert!(
    SKETCH_DIM.is_multiple_of(2)
        && 2 * CODE_MAX <= i16::MAX as i32
        && SKETCH_DIM as i64 * (2 * CODE_MAX as i64).pow(2) < NEVER as i64
);

/// Relative slack of the bound, far above `(1 + 2^-24)^34 - 1`: the rounding of a
/// computed distance's `d + 2` operations (`d <= 32`).
const MARGIN: f64 = 1e-5;

/// Absolute slack for squares below `f32`'s normal range (32 terms).
const SLACK: f64 = 32.0 * f32::MIN_POSITIVE as f64;

/// A point's principal coordinates on a grid, [`SKETCH_DIM`] per point, by blocks of
/// [`LEAF`] points laid out as the tree's blocks.
#[derive(Debug, Clone)]
pub struct Sketch {
    dim: usize,
    /// The sample's mean (`dim`).
    mean: Vec<f64>,
    /// [`SKETCH_DIM`] orthonormal axes, row-major (`SKETCH_DIM * dim`).
    axes: Vec<f64>,
    /// An upper bound on the axes' operator norm (1 up to rounding).
    norm: f64,
    /// The grid's spacing: a value `c` stands for `c * step`.
    step: f64,
    /// Per principal coordinate, a bound on the largest difference between a stored
    /// value (times `step`) and the exact projection, measured at the build (with the
    /// `f64` projection's and the product's rounding).
    err: [f64; SKETCH_DIM],
    /// Grid values: block `b`'s coordinate `i` of slot `l` at `b * BLOCK +
    /// within_block(i, l)`; an unused slot repeats the block's first used slot.
    vals: Vec<i16>,
    /// Whether the CPU has AVX2.
    fast: bool,
}

/// A query's grid values and the bound's threshold for the current best.
#[derive(Debug, Clone)]
pub struct Probe {
    /// The query's grid values, pair `p` as the 32-bit lane a slot's pair is.
    pairs: [i32; PAIRS],
    /// The norm of the largest error of the stored and query coordinates' difference.
    err: f64,
    /// At most the sum of the squares of the query's distances beyond the grid's edge
    /// (0 inside it).
    beyond: f64,
    /// The best the threshold was computed for, and the threshold.
    at: f32,
    thr: i32,
}

impl Sketch {
    /// The sketch of a tree's blocks (`pts`, `LEAF * dim` values per block, coordinate
    /// `d` of slot `l` at `d * LEAF + l`; `ids`, `u32::MAX` for unused slots), or `None`
    /// below [`SKETCH_DIM`] dimensions, without points, when the axes hold less than
    /// [`SKETCH_MIN_SHARE`] of the sample's variance, or when the projections are not
    /// finite.
    pub fn new(dim: usize, pts: &[f32], ids: &[u32]) -> Option<Sketch> {
        let blocks = ids.len() / LEAF;
        debug_assert_eq!(pts.len(), blocks * LEAF * dim);
        let used = ids.iter().filter(|&&i| i != u32::MAX).count();
        if dim < SKETCH_DIM || used == 0 {
            return None;
        }
        // Slot `s` (block `s / LEAF`, lane `s % LEAF`), coordinate `d`.
        let at = |s: usize, d: usize| f64::from(pts[((s / LEAF) * dim + d) * LEAF + s % LEAF]);
        // Mean and covariance of a sample spread over the points.
        let sample: Vec<usize> = (0..ids.len())
            .filter(|&s| ids[s] != u32::MAX)
            .step_by(used.div_ceil(SAMPLE))
            .collect();
        let ns = sample.len() as f64;
        let mut mean = vec![0f64; dim];
        for &s in &sample {
            for (d, m) in mean.iter_mut().enumerate() {
                *m += at(s, d);
            }
        }
        mean.iter_mut().for_each(|m| *m /= ns);
        let mut cov = vec![0f64; dim * dim];
        let mut x = vec![0f64; dim];
        for &s in &sample {
            for (d, v) in x.iter_mut().enumerate() {
                *v = at(s, d) - mean[d];
            }
            for i in 0..dim {
                for j in 0..=i {
                    cov[i * dim + j] += x[i] * x[j];
                }
            }
        }
        for i in 0..dim {
            for j in 0..i {
                cov[j * dim + i] = cov[i * dim + j];
            }
        }
        let (variances, vecs) = symmetric_eigen(&cov, dim);
        let total: f64 = variances.iter().map(|v| v.max(0.0)).sum();
        let held: f64 = variances[..SKETCH_DIM].iter().map(|v| v.max(0.0)).sum();
        if !(held >= SKETCH_MIN_SHARE * total && total > 0.0) {
            // Little structure to bound with (or identical points).
            return None;
        }
        let mut axes = vec![0f64; SKETCH_DIM * dim];
        for i in 0..SKETCH_DIM {
            for d in 0..dim {
                axes[i * dim + d] = vecs[d * dim + i];
            }
        }
        let norm = operator_norm_bound(&axes, dim);
        // The grid from the sample's largest projection, with room.
        let mut largest = 0f64;
        for &s in &sample {
            for i in 0..SKETCH_DIM {
                let (p, _) = project_one(&axes[i * dim..(i + 1) * dim], &mean, |d| at(s, d));
                largest = largest.max(p.abs());
            }
        }
        let mut step = largest * SPAN / f64::from(CODE_MAX);
        let (vals, err) = loop {
            if !(step.is_finite() && step > 0.0) {
                return None;
            }
            match code(dim, pts, ids, &axes, &mean, step) {
                Coded::Done(vals, err) => break (vals, err),
                // A point beyond the grid: the whole set's largest projection.
                Coded::Beyond(l) if l * SPAN / f64::from(CODE_MAX) > step => {
                    step = l * SPAN / f64::from(CODE_MAX);
                }
                // (Unreachable for a finite `l`: `l > CODE_MAX * step` there.)
                Coded::Beyond(_) => return None,
            }
        };
        Some(Sketch {
            dim,
            mean,
            axes,
            norm,
            step,
            err,
            vals,
            fast: fast_available(),
        })
    }

    /// The probe of query `q` (the tree's dimension), for [`Sketch::skips`].
    pub fn probe(&self, q: &[f32]) -> Probe {
        debug_assert_eq!(q.len(), self.dim);
        let mut c = [0i32; SKETCH_DIM];
        let (mut e2, mut beyond) = (0f64, 0f64);
        let edge = f64::from(CODE_MAX) * self.step;
        for (i, o) in c.iter_mut().enumerate() {
            let axis = &self.axes[i * self.dim..(i + 1) * self.dim];
            let (p, a) = project_one(axis, &self.mean, |d| f64::from(q[d]));
            let g = (p / self.step).round();
            // A query beyond the grid takes its edge. Every stored value lies on the
            // edge's side, so where the exact projection lies beyond the edge by `x`,
            // a point's difference along the axis is at least the grid values'
            // difference times `step` (no error term: the query's value only moved
            // toward the points) plus `x`; and as `(u + x)^2 >= u^2 + x^2`, the
            // squares of those distances add to the grid distance's bound. `x` is a
            // lower bound; where it is negative (the projection's error exceeds half
            // a step, which takes a query about 1e13 times the grid's extent away)
            // the exact projection may lie inside, within `-x` of the edge: an error
            // term.
            let eq = if g.abs() > f64::from(CODE_MAX) {
                *o = CODE_MAX * if g > 0.0 { 1 } else { -1 };
                let x = (p.abs() - DOT_ERROR * a) * (1.0 - 1e-15) - edge * (1.0 + 1e-15);
                beyond += x.max(0.0).powi(2);
                (-x).max(0.0) * (1.0 + 1e-15)
            } else {
                *o = g as i32;
                grid_error(g, self.step, p, a)
            };
            let e = self.err[i] + eq;
            e2 += e * e;
        }
        Probe {
            pairs: std::array::from_fn(|p| pair(c[2 * p], c[2 * p + 1])),
            err: e2.sqrt() * (1.0 + 1e-12),
            beyond: beyond * (1.0 - 1e-12),
            at: f32::NAN,
            thr: NEVER,
        }
    }

    /// A value `T` such that a point whose grid distance (as `block_min_plain` sums
    /// it) is at least `T` has a computed distance (the scan's) of at least `b`;
    /// [`NEVER`] where no grid distance proves it (`b` NaN, `+inf` or too large).
    pub fn threshold(&self, p: &Probe, b: f32) -> i32 {
        if b.is_nan() || b == f32::INFINITY {
            return NEVER;
        }
        if b <= 0.0 {
            return 0;
        }
        // The exact distance must reach `rb` for the computed one to reach `b`; the
        // projection's exact distance then reaches `norm * rb`, and the stored and
        // query values differ from the exact ones by at most `p.err` (as a vector);
        // a query beyond the grid is `p.beyond` farther in squares (see `probe`).
        let rb = ((f64::from(b) + SLACK) * (1.0 + MARGIN)).sqrt();
        let need = (self.norm * rb + p.err).powi(2) * (1.0 + 2e-12) - p.beyond;
        if need <= 0.0 {
            // Every point is farther.
            return 0;
        }
        let t = need / self.step.powi(2) * (1.0 + 1e-12);
        if t.is_finite() && t < f64::from(NEVER) {
            t.ceil() as i32
        } else {
            NEVER
        }
    }

    /// Whether no point of block `b` can have a computed distance to `p`'s query below
    /// `best` (the threshold is recomputed when `best` changed since the last call).
    #[inline]
    pub fn skips(&self, b: usize, p: &mut Probe, best: f32) -> bool {
        if p.at.to_bits() != best.to_bits() {
            p.thr = self.threshold(p, best);
            p.at = best;
        }
        self.block_reaches(b, &p.pairs, p.thr)
    }

    /// The threshold of a range search of squared radius `r2`: a block whose grid
    /// distance reaches it has no point at most `r2` away (computed), for
    /// [`Sketch::skips_beyond`].
    pub fn range_threshold(&self, p: &Probe, r2: f32) -> i32 {
        self.threshold(p, r2.next_up())
    }

    /// Whether no point of block `b` can have a computed distance to `p`'s query at most
    /// the radius `thr` is the [`Sketch::range_threshold`] of.
    #[inline]
    pub fn skips_beyond(&self, b: usize, p: &Probe, thr: i32) -> bool {
        self.block_reaches(b, &p.pairs, thr)
    }

    /// Whether every slot of block `b` has a grid distance to `pairs` of at least `thr`.
    #[inline]
    fn block_reaches(&self, b: usize, pairs: &[i32; PAIRS], thr: i32) -> bool {
        if thr == NEVER {
            return false;
        }
        let v = self.block_vals(b);
        if self.fast {
            // SAFETY: the CPU has AVX2 (checked at the build); `v` is a whole block.
            return unsafe { fast::block_reaches(v, pairs, thr) };
        }
        block_min_plain(v, pairs) >= thr
    }

    /// Block `b`'s grid values.
    fn block_vals(&self, b: usize) -> &Block {
        self.vals[b * BLOCK..(b + 1) * BLOCK]
            .try_into()
            .expect("a whole block")
    }
}

/// [`code`]'s result: the grid values and their measured errors, or the largest
/// projection when one lies beyond the grid.
enum Coded {
    Done(Vec<i16>, [f64; SKETCH_DIM]),
    Beyond(f64),
}

/// Every point's grid values at spacing `step`, block by block, each axis over the
/// block's lanes (`f64`, lane-parallel), with the largest error per axis.
fn code(dim: usize, pts: &[f32], ids: &[u32], axes: &[f64], mean: &[f64], step: f64) -> Coded {
    let blocks = ids.len() / LEAF;
    let mut vals = vec![0i16; blocks * BLOCK];
    let mut err = [0f64; SKETCH_DIM];
    let mut beyond = 0f64;
    let mut proj = [[0f64; LEAF]; SKETCH_DIM];
    let mut mag = [[0f64; LEAF]; SKETCH_DIM];
    for (b, blk) in pts.chunks_exact(dim * LEAF).enumerate() {
        // (Unused lanes hold `+inf` points: their projections are never read.)
        for (i, (p, a)) in proj.iter_mut().zip(mag.iter_mut()).enumerate() {
            *p = [0f64; LEAF];
            *a = [0f64; LEAF];
            let axis = &axes[i * dim..(i + 1) * dim];
            for (d, col) in blk.chunks_exact(LEAF).enumerate() {
                let (w, m) = (axis[d], mean[d]);
                for l in 0..LEAF {
                    let t = w * (f64::from(col[l]) - m);
                    p[l] += t;
                    a[l] += t.abs();
                }
            }
        }
        let used = |l: usize| ids[b * LEAF + l] != u32::MAX;
        let Some(first) = (0..LEAF).find(|&l| used(l)) else {
            continue;
        };
        for l in 0..LEAF {
            let src = if used(l) { l } else { first };
            for (i, e) in err.iter_mut().enumerate() {
                let p = proj[i][src];
                let g = (p / step).round();
                if g.is_nan() || g.abs() > f64::from(CODE_MAX) {
                    if !p.is_finite() {
                        return Coded::Beyond(f64::INFINITY);
                    }
                    beyond = beyond.max(p.abs());
                    continue;
                }
                vals[b * BLOCK + within_block(i, l)] = g as i16;
                *e = e.max(grid_error(g, step, p, mag[i][src]));
            }
        }
    }
    if beyond > 0.0 {
        return Coded::Beyond(beyond);
    }
    Coded::Done(vals, err)
}

/// A bound on `|g * step - x|` where `x` is the exact projection that the `f64`
/// projection `p` (terms of magnitudes summing to `a`) approximates.
fn grid_error(g: f64, step: f64, p: f64, a: f64) -> f64 {
    let v = g * step;
    // `v` and the difference are rounded once each (relative `2^-53`).
    ((v - p).abs() + DOT_ERROR * a) * (1.0 + 1e-15) + 1e-15 * v.abs()
}

/// Two grid values as the 32-bit lane `vpmaddwd` multiplies pairwise (the first in the
/// low half).
fn pair(a: i32, b: i32) -> i32 {
    (i32::from(b as i16) << 16) | i32::from(a as i16 as u16)
}

/// The smallest grid distance of a block's slots to a query's grid values `pairs`:
/// per slot, the sum of the squared differences of its grid values (exact).
fn block_min_plain(v: &Block, pairs: &[i32; PAIRS]) -> i32 {
    let mut least = i32::MAX;
    for l in 0..LEAF {
        let mut s = 0i32;
        for (p, &qp) in pairs.iter().enumerate() {
            let (q0, q1) = (i32::from(qp as i16), qp >> 16);
            let (a, b) = (v[within_block(2 * p, l)], v[within_block(2 * p + 1, l)]);
            let (d0, d1) = (i32::from(a) - q0, i32::from(b) - q1);
            s += d0 * d0 + d1 * d1;
        }
        least = least.min(s);
    }
    least
}

/// Whether [`fast::block_reaches`] can run.
fn fast_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod fast;

#[cfg(not(target_arch = "x86_64"))]
#[path = "no_fast.rs"]
mod fast;

/// A bound on the error of an `f64` projection `sum_d w_d (x_d - m_d)` of at most 32
/// terms, relative to the sum of the terms' magnitudes: each term's subtraction and
/// product and the sum's roundings make at most 34 of `2^-53` each (`3.8e-15`); this
/// is about three times that.
const DOT_ERROR: f64 = 1e-14;

/// `axis . (x - mean)` in `f64`, and the sum of its terms' magnitudes (for its error).
#[inline]
fn project_one(axis: &[f64], mean: &[f64], x: impl Fn(usize) -> f64) -> (f64, f64) {
    let (mut p, mut a) = (0f64, 0f64);
    for (d, (&w, &m)) in axis.iter().zip(mean).enumerate() {
        let t = w * (x(d) - m);
        p += t;
        a += t.abs();
    }
    (p, a)
}

/// An upper bound on the largest singular value of the `SKETCH_DIM x dim` matrix `w`
/// (row-major): Gershgorin's bound on `w w^T`'s largest eigenvalue, widened for the
/// rounding of its sums.
fn operator_norm_bound(w: &[f64], dim: usize) -> f64 {
    let rows = w.len() / dim;
    let mut worst = 0f64;
    for i in 0..rows {
        let mut s = 0f64;
        for j in 0..rows {
            let dot: f64 = (0..dim).map(|d| w[i * dim + d] * w[j * dim + d]).sum();
            s += dot.abs();
        }
        worst = worst.max(s);
    }
    let norm = (worst * (1.0 + 1e-12)).sqrt() * (1.0 + 1e-12);
    // (NaN axes come only from non-finite points, whose projections then fail the
    // range check of `Sketch::new`.)
    debug_assert!(norm.is_finite() || worst.is_nan());
    norm
}

/// The eigenvalues (descending) and eigenvectors (column `i` of the row-major `n x n`
/// result belongs to eigenvalue `i`) of the symmetric `n x n` matrix `a`, by cyclic
/// Jacobi rotations.
pub(crate) fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(a.len(), n * n, "a square matrix");
    let mut m = a.to_vec();
    let mut v = vec![0f64; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let scale: f64 = m.iter().map(|x| x * x).sum::<f64>().sqrt();
    for _sweep in 0..64 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * n + j] * m[i * n + j])
            .sum::<f64>()
            .sqrt();
        if off <= 1e-15 * scale || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let (app, aqq) = (m[p * n + p], m[q * n + q]);
                // The rotation that zeroes `m[p][q]` (the smaller angle).
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k * n + p], m[k * n + q]);
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p * n + k], m[q * n + k]);
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| m[j * n + j].total_cmp(&m[i * n + i]));
    let vals = order.iter().map(|&i| m[i * n + i]).collect();
    let mut vecs = vec![0f64; n * n];
    for (c, &i) in order.iter().enumerate() {
        for k in 0..n {
            vecs[k * n + c] = v[k * n + i];
        }
    }
    (vals, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn an_unbounded_best_proves_nothing_and_a_far_query_takes_the_grids_edge() {
        let dim = 19;
        let points: Vec<Vec<f32>> = (0..40)
            .map(|i| (0..dim).map(|d| ((i * 7 + d) % 11) as f32).collect())
            .collect();
        let (pts, ids) = blocks(&points, dim);
        let sk = Sketch::new(dim, &pts, &ids).expect("a sketch");
        // Without a finite best nothing is skipped.
        let mut p = sk.probe(&points[3]);
        for best in [f32::INFINITY, f32::MAX, f32::NAN] {
            assert_eq!(sk.threshold(&p, best), NEVER, "{best}");
            assert!(!sk.skips(0, &mut p, best), "{best}");
        }
        assert!(!sk.skips_beyond(0, &p, sk.range_threshold(&p, f32::MAX)));
        // A best of 0 or less: no distance is below it.
        assert!(sk.skips(1, &mut p, 0.0));
        // Queries far beyond the grid take its edge: what they skip holds no point
        // below the best, and (with their distance beyond the edge) the queries
        // along the first axis skip every block at half its least distance.
        let (mut along_skipped, mut along_blocks) = (0, 0);
        let edge = f64::from(CODE_MAX) * sk.step;
        for far in [1e15f64, -1e6, 3.0 * edge, -2.0 * edge] {
            // Along the first axis, and along every coordinate (nearly orthogonal to
            // the axes here: the sketch proves little for those).
            let along: Vec<f32> = (0..dim)
                .map(|d| (sk.mean[d] + far * sk.axes[d]) as f32)
                .collect();
            for (k, q) in [along, vec![far as f32; dim]].into_iter().enumerate() {
                let mut p = sk.probe(&q);
                let beyond = (0..SKETCH_DIM).any(|i| {
                    let axis = &sk.axes[i * dim..(i + 1) * dim];
                    let (g, _) = project_one(axis, &sk.mean, |d| f64::from(q[d]));
                    (g / sk.step).abs() > f64::from(CODE_MAX)
                });
                assert!(beyond, "{far} is beyond the grid");
                for b in 0..ids.len() / LEAF {
                    let least = (0..LEAF)
                        .filter(|&l| ids[b * LEAF + l] != u32::MAX)
                        .map(|l| computed(&points[ids[b * LEAF + l] as usize], &q))
                        .fold(f32::INFINITY, f32::min);
                    for best in [least.next_up(), least * 1.001] {
                        if best.is_finite() && sk.skips(b, &mut p, best) {
                            assert!(least >= best, "{far}: skipped {least} < {best}");
                        }
                    }
                    let skips = usize::from(sk.skips(b, &mut p, least * 0.5));
                    if k == 0 && least.is_finite() {
                        along_skipped += skips;
                        along_blocks += 1;
                    }
                }
            }
        }
        assert_eq!(along_skipped, along_blocks, "along the first axis");
    }

    #[test]
    fn a_point_beyond_the_samples_range_widens_the_grid() {
        // 10,000 points near a plane of 19-D; the sample takes every third, and
        // row 1, far out, is not in it: the grid must still hold it.
        let dim = 19;
        let mut r = doie_base::rng::stream(6, "sketch-grid");
        let mut points: Vec<Vec<f32>> = (0..10_000)
            .map(|_| {
                let (a, b) = (r.gen_range(-1.0f32..1.0), r.gen_range(-1.0f32..1.0));
                (0..dim)
                    .map(|d| a * (d as f32 / 19.0) + b * (1.0 - d as f32 / 19.0))
                    .collect()
            })
            .collect();
        points[1] = vec![40.0; dim];
        let (pts, ids) = blocks(&points, dim);
        let sk = Sketch::new(dim, &pts, &ids).expect("a sketch");
        let top = points
            .iter()
            .map(|p| {
                project_one(&sk.axes[..dim], &sk.mean, |d| f64::from(p[d]))
                    .0
                    .abs()
            })
            .fold(0f64, f64::max);
        assert!(top > 100.0 && sk.step * f64::from(CODE_MAX) >= top, "{top}");
        // Near row 1, its block is skipped only for a best at most its distance.
        let q: Vec<f32> = points[1].iter().map(|x| x + 0.01).collect();
        let mut p = sk.probe(&q);
        let least = (0..LEAF)
            .map(|l| computed(&points[l], &q))
            .fold(f32::INFINITY, f32::min);
        assert!(!sk.skips(0, &mut p, least.next_up()));
        // The other blocks' points lie near the origin, about 174 away (a squared
        // distance of about 30,000).
        for b in 1..ids.len() / LEAF {
            assert!(sk.skips(b, &mut p, 100.0), "block {b}");
        }
    }

    #[test]
    fn the_vector_kernel_gives_the_exact_sums() {
        let mut r = doie_base::rng::stream(5, "sketch-kernels");
        for t in 0..20_001 {
            // Random grid values, the grid's edges often (the largest sums); last,
            // every slot at one edge and the query at the other (the largest sum).
            let code = |r: &mut doie_base::rng::Rng| match r.gen_range(0..6) {
                0 => CODE_MAX,
                1 => -CODE_MAX,
                _ => r.gen_range(-CODE_MAX..=CODE_MAX),
            };
            let worst = t == 20_000;
            let v: Block = std::array::from_fn(|_| {
                if worst {
                    CODE_MAX as i16
                } else {
                    code(&mut r) as i16
                }
            });
            let c: [i32; SKETCH_DIM] =
                std::array::from_fn(|_| if worst { -CODE_MAX } else { code(&mut r) });
            let pairs: [i32; PAIRS] = std::array::from_fn(|p| pair(c[2 * p], c[2 * p + 1]));
            // The definition, in `i64`: the layout written out (`Sketch`'s `vals`).
            let want = (0..LEAF)
                .map(|l| {
                    (0..SKETCH_DIM)
                        .map(|i| {
                            let x = i64::from(v[((i / 2) * LEAF + l) * 2 + i % 2]);
                            (x - i64::from(c[i])).pow(2)
                        })
                        .sum::<i64>()
                })
                .min()
                .expect("slots");
            if worst {
                assert_eq!(want, SKETCH_DIM as i64 * i64::from(2 * CODE_MAX).pow(2));
            }
            assert_eq!(i64::from(block_min_plain(&v, &pairs)), want, "case {t}");
            if !fast_available() {
                continue;
            }
            // SAFETY: AVX2 is available (checked above).
            assert_eq!(
                i64::from(unsafe { fast::block_min(&v, &pairs) }),
                want,
                "case {t}"
            );
            let w = want as i32;
            for thr in [w - 1, w, w + 1, 0, NEVER - 1] {
                // SAFETY: as above.
                let fast = unsafe { fast::block_reaches(&v, &pairs, thr) };
                assert_eq!(fast, w >= thr, "case {t}, threshold {thr}");
            }
        }
    }

    #[test]
    fn jacobi_gives_orthonormal_eigenvectors_with_descending_eigenvalues() {
        let mut r = doie_base::rng::stream(3, "eigen");
        // Special matrices: zero, the identity, diagonal, rank one.
        for (n, a) in [
            (3, vec![0.0; 9]),
            (3, vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
            (3, vec![2.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, -1.0]),
            (3, vec![1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 3.0, 6.0, 9.0]),
        ] {
            let (vals, vecs) = symmetric_eigen(&a, n);
            let mut want: Vec<f64> = match a[0] {
                0.0 => vec![0.0; 3],
                1.0 if a[1] == 0.0 => vec![1.0; 3],
                2.0 => vec![5.0, 2.0, -1.0],
                _ => vec![14.0, 0.0, 0.0],
            };
            want.sort_by(|x, y| y.total_cmp(x));
            for (g, w) in vals.iter().zip(&want) {
                assert!((g - w).abs() < 1e-12, "{vals:?} against {want:?}");
            }
            for c in 0..n {
                let norm: f64 = (0..n).map(|k| vecs[k * n + c] * vecs[k * n + c]).sum();
                assert!((norm - 1.0).abs() < 1e-12);
            }
        }
        for n in [1usize, 2, 5, 19, 32] {
            let b: Vec<f64> = (0..n * n).map(|_| r.gen_range(-1.0..1.0)).collect();
            // A symmetric matrix with a spread of eigenvalues: b^T diag b.
            let mut a = vec![0f64; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n)
                        .map(|k| b[k * n + i] * b[k * n + j] * (k as f64 + 0.5))
                        .sum();
                }
            }
            let (vals, vecs) = symmetric_eigen(&a, n);
            let scale: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            for c in 0..n {
                if c > 0 {
                    assert!(vals[c] <= vals[c - 1]);
                }
                for k in 0..n {
                    // A v = lambda v.
                    let av: f64 = (0..n).map(|j| a[k * n + j] * vecs[j * n + c]).sum();
                    assert!(
                        (av - vals[c] * vecs[k * n + c]).abs() <= 1e-10 * scale,
                        "n {n}"
                    );
                }
                for c2 in 0..n {
                    let dot: f64 = (0..n).map(|k| vecs[k * n + c] * vecs[k * n + c2]).sum();
                    let want = if c == c2 { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-12, "n {n}: columns {c}, {c2}");
                }
            }
            let trace: f64 = (0..n).map(|i| a[i * n + i]).sum();
            assert!((vals.iter().sum::<f64>() - trace).abs() <= 1e-10 * scale.max(1.0));
        }
    }

    /// Blocks of `dim`-D points laid out as a tree's (`n` points, the last block's
    /// unused slots `+inf`).
    fn blocks(points: &[Vec<f32>], dim: usize) -> (Vec<f32>, Vec<u32>) {
        let nb = points.len().div_ceil(LEAF);
        let mut pts = vec![f32::INFINITY; nb * LEAF * dim];
        let mut ids = vec![u32::MAX; nb * LEAF];
        for (i, p) in points.iter().enumerate() {
            let (b, l) = (i / LEAF, i % LEAF);
            ids[b * LEAF + l] = i as u32;
            for d in 0..dim {
                pts[(b * dim + d) * LEAF + l] = p[d];
            }
        }
        (pts, ids)
    }

    /// The scan's computed squared distance (in dimension order, no fused operations).
    fn computed(p: &[f32], q: &[f32]) -> f32 {
        let mut s = 0f32;
        for (&a, &b) in p.iter().zip(q) {
            let t = a - b;
            s += t * t;
        }
        s
    }

    #[test]
    fn a_skipped_block_has_no_point_below_the_best() {
        // Points in an 8-dimensional subspace of 19-D (so the sketch's distance is
        // nearly the whole distance: a bound without its error terms fails here),
        // at several scales, queries near and on them. For each query and block, the
        // best is set to each point's own computed distance and just above it: a
        // block is skipped only when every point's computed distance reaches it.
        let dim = 19;
        let mut r = doie_base::rng::stream(4, "sketch-bound");
        let mut skipped = 0usize;
        let mut checked = 0usize;
        for scale in [1e-3f32, 1.0, 37.0, 3000.0] {
            let basis: Vec<Vec<f32>> = (0..8)
                .map(|_| (0..dim).map(|_| r.gen_range(-1.0f32..1.0)).collect())
                .collect();
            let offset: Vec<f32> = (0..dim)
                .map(|_| r.gen_range(-2.0f32..2.0) * scale)
                .collect();
            let on_subspace = |r: &mut doie_base::rng::Rng| -> Vec<f32> {
                let c: Vec<f32> = (0..8).map(|_| r.gen_range(-1.0f32..1.0) * scale).collect();
                (0..dim)
                    .map(|d| offset[d] + (0..8).map(|k| c[k] * basis[k][d]).sum::<f32>())
                    .collect()
            };
            let points: Vec<Vec<f32>> = (0..300).map(|_| on_subspace(&mut r)).collect();
            let (pts, ids) = blocks(&points, dim);
            let sk = Sketch::new(dim, &pts, &ids).expect("a sketch");
            for t in 0..60 {
                let q: Vec<f32> = match t % 3 {
                    0 => points[r.gen_range(0..points.len())].clone(),
                    1 => on_subspace(&mut r),
                    _ => {
                        let mut q = on_subspace(&mut r);
                        q.iter_mut()
                            .for_each(|x| *x += r.gen_range(-0.01f32..0.01) * scale);
                        q
                    }
                };
                let mut probe = sk.probe(&q);
                for b in 0..ids.len() / LEAF {
                    let ds: Vec<f32> = (0..LEAF)
                        .filter(|&l| ids[b * LEAF + l] != u32::MAX)
                        .map(|l| computed(&points[ids[b * LEAF + l] as usize], &q))
                        .collect();
                    let least = ds.iter().copied().fold(f32::INFINITY, f32::min);
                    // (A skip at `best <= least` is allowed: only these can fail.)
                    for best in [least.next_up(), least * 1.001] {
                        if sk.skips(b, &mut probe, best) {
                            assert!(
                                least >= best,
                                "scale {scale}: skipped a point at {least} < {best}"
                            );
                        }
                    }
                    // Well below the block's least, the bound skips it (a query on
                    // one of its points proves nothing).
                    if least > 0.0 {
                        checked += 1;
                        skipped += usize::from(sk.skips(b, &mut probe, least * 0.8));
                    }
                }
            }
        }
        // The bound is not vacuous: data in the subspace it keeps lose little to it.
        assert!(
            skipped * 10 >= checked * 9,
            "skipped {skipped} of {checked}"
        );
    }
}
