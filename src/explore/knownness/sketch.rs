//! A tree's points projected on their leading principal axes, in half precision: a
//! lower bound on every distance of a leaf block that reads a third of its bytes.
//!
//! In 19 dimensions at 314,675 points (Hopper's state-actions), a search from a hint
//! scans hundreds of leaf blocks whose points cannot beat the hint, and it is bound by
//! memory: a block took 1.6 to 2.1 times as long as at 93,580 points (the set no
//! longer fits the cache). The first third of a block's coordinates, summed, let
//! half the blocks through to the rest; [`SKETCH_DIM`] principal coordinates let about
//! one in fifty through on that data, from 24 bytes a point instead of 76.
//!
//! The bound is exact: a block is skipped only when no point of it can have a computed
//! distance (the scan's `f32` sum) below the best, whatever the rounding of the
//! projection, its half-precision storage, the query's projection and the bound's own
//! sum. Each of those errors is bounded (the storage's by measuring it at the build),
//! and [`Sketch::threshold`] widens the test by all of them. So searches return the
//! same rows and bits with and without a sketch; only their speed changes.

use super::block::LEAF;

/// Principal coordinates kept per point.
pub const SKETCH_DIM: usize = 12;

/// Trees of at least this many dimensions get a sketch (below, the first coordinates
/// of a block already bound it well at a few bytes more).
pub const SKETCH_MIN_DIM: usize = 16;

/// Trees of fewer points get no sketch: their searches reach few blocks, and the
/// query's projection (once per tree) and the axes' estimate cost more than the sketch
/// saves (`benches/knownness.rs`, uniform 19-D, 1,000 points in several trees: 22.8
/// against 14.1 ms with a sketch on every tree).
pub const SKETCH_MIN_POINTS: usize = 4096;

/// Least share of the sample's variance the axes must hold for a sketch. Without a
/// low-dimensional structure the bound skips little and costs a pass (uniform 19-D
/// data: 12 of 19 axes hold about 63%); on Hopper's state-actions they hold 97%.
pub const SKETCH_MIN_SHARE: f64 = 0.9;

/// At most this many points estimate the principal axes (spread over the tree): any
/// orthonormal axes give a true bound, so a sample serves as well as every point.
const SAMPLE: usize = 4096;

/// Relative slack of the bound, far above `(1 + 2^-24)^34 - 1`: the rounding of a
/// computed distance's `d + 2` operations (`d <= 32`) and of the sketch's sum.
const MARGIN: f64 = 1e-5;

/// Absolute slack for squares below `f32`'s normal range (32 terms).
const SLACK: f64 = 32.0 * f32::MIN_POSITIVE as f64;

/// A point's principal coordinates in half precision, [`SKETCH_DIM`] per point, by
/// blocks of [`LEAF`] points laid out as the tree's blocks.
#[derive(Debug, Clone)]
pub struct Sketch {
    dim: usize,
    /// The sample's mean (`dim`).
    mean: Vec<f64>,
    /// [`SKETCH_DIM`] orthonormal axes, row-major (`SKETCH_DIM * dim`).
    axes: Vec<f64>,
    /// An upper bound on the axes' operator norm (1 up to rounding).
    norm: f64,
    /// Per principal coordinate, the largest difference between a stored value and the
    /// exact projection, measured at the build (with the `f64` projection's error).
    err: [f64; SKETCH_DIM],
    /// Half-precision values: block `b`'s coordinate `i` of slot `l` at
    /// `(b * SKETCH_DIM + i) * LEAF + l`; unused slots hold `+inf`.
    vals: Vec<u16>,
    /// Whether the CPU converts half precision in vector registers (F16C and AVX2).
    fast: bool,
}

/// A query's principal coordinates and the bound's threshold for the current best.
#[derive(Debug, Clone)]
pub struct Probe {
    proj: [f32; SKETCH_DIM],
    /// The norm of the largest error of the stored and query coordinates' difference.
    err: f64,
    /// The best the threshold was computed for, and the threshold.
    at: f32,
    thr: f32,
}

impl Sketch {
    /// The sketch of a tree's blocks (`pts`, `LEAF * dim` values per block, coordinate
    /// `d` of slot `l` at `d * LEAF + l`; `ids`, `u32::MAX` for unused slots), or `None`
    /// below [`SKETCH_DIM`] dimensions, without points, when the axes hold less than
    /// [`SKETCH_MIN_SHARE`] of the sample's variance, or when a projection does not fit
    /// half precision's range.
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
        let mut vals = vec![F16_INFINITY; blocks * SKETCH_DIM * LEAF];
        let mut err = [0f64; SKETCH_DIM];
        // Block by block, each axis over the block's lanes (`f64`, lane-parallel).
        let mut proj = [[0f64; LEAF]; SKETCH_DIM];
        let mut mag = [[0f64; LEAF]; SKETCH_DIM];
        for (b, blk) in pts.chunks_exact(dim * LEAF).enumerate() {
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
            for l in (0..LEAF).filter(|&l| ids[b * LEAF + l] != u32::MAX) {
                for (i, e) in err.iter_mut().enumerate() {
                    let p = proj[i][l];
                    let h = f32_to_f16(p as f32);
                    if h & 0x7fff >= F16_INFINITY {
                        return None;
                    }
                    vals[(b * SKETCH_DIM + i) * LEAF + l] = h;
                    *e = e.max((f64::from(f16_to_f32(h)) - p).abs() + DOT_ERROR * mag[i][l]);
                }
            }
        }
        Some(Sketch {
            dim,
            mean,
            axes,
            norm,
            err,
            vals,
            fast: fast_available(),
        })
    }

    /// The probe of query `q` (the tree's dimension), for [`Sketch::skips`].
    pub fn probe(&self, q: &[f32]) -> Probe {
        debug_assert_eq!(q.len(), self.dim);
        let mut proj = [0f32; SKETCH_DIM];
        let mut e2 = 0f64;
        for (i, o) in proj.iter_mut().enumerate() {
            let axis = &self.axes[i * self.dim..(i + 1) * self.dim];
            let (p, a) = project_one(axis, &self.mean, |d| f64::from(q[d]));
            *o = p as f32;
            // The rounding to `f32`, measured, and the `f64` projection's error.
            let eq = (f64::from(*o) - p).abs() + DOT_ERROR * a;
            let e = self.err[i] + eq;
            e2 += e * e;
        }
        Probe {
            proj,
            err: e2.sqrt() * (1.0 + 1e-12),
            at: f32::NAN,
            thr: f32::NAN,
        }
    }

    /// A value `T` such that a point whose sketch distance (as [`Sketch::block_min`]
    /// computes it) is at least `T` has a computed distance (the scan's) of at least
    /// `b`; NaN (which no distance reaches) where no finite `T` exists: for `b` NaN,
    /// `+inf` or near `f32::MAX` a sketch sum that overflowed to `+inf` proves nothing.
    pub fn threshold(&self, p: &Probe, b: f32) -> f32 {
        if b.is_nan() || b == f32::INFINITY {
            return f32::NAN;
        }
        if b <= 0.0 {
            return 0.0;
        }
        // The exact distance must reach `rb` for the computed one to reach `b`; the
        // projection's exact distance then reaches `norm * rb`, and the stored and
        // query values differ from the exact ones by at most `p.err` (as a vector).
        let rb = ((f64::from(b) + SLACK) * (1.0 + MARGIN)).sqrt();
        let t = (1.0 + MARGIN) * (self.norm * rb + p.err).powi(2) + SLACK;
        match round_up(t) {
            t if t.is_finite() => t,
            _ => f32::NAN,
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
        self.block_min(b, &p.proj) >= p.thr
    }

    /// The threshold of a range search of squared radius `r2`: a block whose sketch
    /// distance reaches it has no point at most `r2` away (computed), for
    /// [`Sketch::skips_beyond`].
    pub fn range_threshold(&self, p: &Probe, r2: f32) -> f32 {
        self.threshold(p, r2.next_up())
    }

    /// Whether no point of block `b` can have a computed distance to `p`'s query at most
    /// the radius `thr` is the [`Sketch::range_threshold`] of.
    #[inline]
    pub fn skips_beyond(&self, b: usize, p: &Probe, thr: f32) -> bool {
        self.block_min(b, &p.proj) >= thr
    }

    /// The smallest sketch distance of block `b`'s slots to `proj`: per slot, the
    /// squared differences summed in `f32` (each difference, square and sum rounded).
    #[inline]
    pub fn block_min(&self, b: usize, proj: &[f32; SKETCH_DIM]) -> f32 {
        let v = &self.vals[b * SKETCH_DIM * LEAF..(b + 1) * SKETCH_DIM * LEAF];
        if self.fast {
            // SAFETY: the CPU has AVX2 and F16C (checked at the build); `v` is a whole
            // block.
            return unsafe { fast::block_min(v, proj) };
        }
        block_min_plain(v, proj)
    }
}

/// [`Sketch::block_min`] without vector instructions.
fn block_min_plain(v: &[u16], proj: &[f32; SKETCH_DIM]) -> f32 {
    let mut acc = [0f32; LEAF];
    for (i, &qi) in proj.iter().enumerate() {
        for (a, &h) in acc.iter_mut().zip(&v[i * LEAF..(i + 1) * LEAF]) {
            let t = f16_to_f32(h) - qi;
            *a += t * t;
        }
    }
    acc.iter().copied().fold(f32::INFINITY, f32::min)
}

/// Whether [`fast::block_min`] can run.
fn fast_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("f16c")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod fast {
    use super::{LEAF, SKETCH_DIM};
    use std::arch::x86_64::*;

    /// [`super::block_min_plain`] in AVX2 and F16C (the same operations; the bound
    /// holds for any rounding of them, fused or not).
    ///
    /// # Safety
    /// AVX2 and F16C; `v` holds `SKETCH_DIM * LEAF` values.
    #[target_feature(enable = "avx2,f16c")]
    pub unsafe fn block_min(v: &[u16], proj: &[f32; SKETCH_DIM]) -> f32 {
        assert!(v.len() >= SKETCH_DIM * LEAF);
        let p = v.as_ptr();
        let mut a0 = _mm256_setzero_ps();
        let mut a1 = _mm256_setzero_ps();
        let mut i = 0;
        while i < SKETCH_DIM {
            let q = _mm256_set1_ps(*proj.get_unchecked(i));
            let h0 = _mm_loadu_si128(p.add(i * LEAF) as *const __m128i);
            let h1 = _mm_loadu_si128(p.add(i * LEAF + 8) as *const __m128i);
            let t0 = _mm256_sub_ps(_mm256_cvtph_ps(h0), q);
            let t1 = _mm256_sub_ps(_mm256_cvtph_ps(h1), q);
            a0 = _mm256_add_ps(a0, _mm256_mul_ps(t0, t0));
            a1 = _mm256_add_ps(a1, _mm256_mul_ps(t1, t1));
            i += 1;
        }
        let m = _mm256_min_ps(a0, a1);
        let m4 = _mm_min_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps::<1>(m));
        let m2 = _mm_min_ps(m4, _mm_movehl_ps(m4, m4));
        let m1 = _mm_min_ss(m2, _mm_shuffle_ps::<1>(m2, m2));
        _mm_cvtss_f32(m1)
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod fast {
    use super::SKETCH_DIM;
    pub unsafe fn block_min(v: &[u16], proj: &[f32; SKETCH_DIM]) -> f32 {
        super::block_min_plain(v, proj)
    }
}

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

/// Half precision's `+inf`.
const F16_INFINITY: u16 = 0x7c00;

/// The `f32` value of half-precision bits `h` (exact: every half value is an `f32`).
pub(crate) fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h & 0x8000) << 16;
    let exp = u32::from((h >> 10) & 0x1f);
    let frac = u32::from(h & 0x3ff);
    let mag = match exp {
        // Zero and subnormals: frac * 2^-24, exact in `f32`.
        0 => (frac as f32 * 2f32.powi(-24)).to_bits(),
        31 => 0x7f80_0000 | (frac << 13),
        _ => ((exp + 112) << 23) | (frac << 13),
    };
    f32::from_bits(sign | mag)
}

/// `x` rounded to the nearest half-precision value (ties to even), `+-inf` beyond
/// half precision's range (and for NaN, which no tree holds).
pub(crate) fn f32_to_f16(x: f32) -> u16 {
    let sign = ((x.to_bits() >> 16) & 0x8000) as u16;
    let a = x.abs();
    if a.is_nan() || a >= 65520.0 {
        return sign | F16_INFINITY;
    }
    if a < 2f32.powi(-14) {
        // Subnormal: a multiple of 2^-24 (the product is exact; `round_ties_even`
        // rounds it; 1024 is the smallest normal's bits).
        return sign | (a * 2f32.powi(24)).round_ties_even() as u16;
    }
    let b = a.to_bits();
    let exp = (b >> 23) - 112;
    let mant = b & 0x7f_ffff;
    let mut h = (exp << 10) | (mant >> 13);
    let rest = mant & 0x1fff;
    if rest > 0x1000 || (rest == 0x1000 && h & 1 == 1) {
        // A carry out of the fraction steps the exponent, as it should.
        h += 1;
    }
    sign | h as u16
}

/// The smallest `f32` at least `t` (`+inf` beyond `f32`).
fn round_up(t: f64) -> f32 {
    let r = t as f32;
    if f64::from(r) < t {
        r.next_up()
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn half_precision_decodes_by_its_definition_and_encodes_to_the_nearest() {
        for h in 0..=u16::MAX {
            let (e, f) = (i32::from((h >> 10) & 0x1f), f64::from(h & 0x3ff));
            let want = match e {
                0 => f * 2f64.powi(-24),
                31 if f == 0.0 => f64::INFINITY,
                31 => f64::NAN,
                _ => (1.0 + f / 1024.0) * 2f64.powi(e - 15),
            };
            let want = if h & 0x8000 != 0 { -want } else { want };
            let got = f64::from(f16_to_f32(h));
            if want.is_nan() {
                assert!(got.is_nan(), "{h:#x}");
                continue;
            }
            assert_eq!(got, want, "{h:#x}");
            assert_eq!(f32_to_f16(got as f32), h, "{h:#x} round trip");
        }
        // Random values: no finite half value is strictly nearer, ties go to even.
        let mut r = crate::rng::stream(1, "f16");
        for _ in 0..200_000 {
            let x: f32 = r.gen_range(-70000.0f32..70000.0) * 10f32.powi(-r.gen_range(0..12));
            let h = f32_to_f16(x);
            let v = f64::from(f16_to_f32(h));
            if x.abs() >= 65520.0 {
                assert!(v.is_infinite() && v.signum() == f64::from(x).signum());
                continue;
            }
            let dist = (v - f64::from(x)).abs();
            for n in [h.wrapping_sub(1), h.wrapping_add(1), h ^ 0x8000] {
                let w = f64::from(f16_to_f32(n));
                if w.is_finite() {
                    let dn = (w - f64::from(x)).abs();
                    assert!(
                        dn > dist || (dn == dist && h & 1 == 0),
                        "{x}: {h:#x} vs {n:#x}"
                    );
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_cpus_half_precision_matches_ours() {
        if !fast_available() {
            return;
        }
        use std::arch::x86_64::*;
        let mut r = crate::rng::stream(2, "f16c");
        for base in (0..=u16::MAX as u32).step_by(8) {
            let h: [u16; 8] = std::array::from_fn(|i| (base + i as u32) as u16);
            let mut out = [0f32; 8];
            let x: [f32; 8] = std::array::from_fn(|_| {
                r.gen_range(-70000.0f32..70000.0) * 2f32.powi(-r.gen_range(0..30))
            });
            let mut back = [0u16; 8];
            // SAFETY: F16C and AVX2 are available (checked above).
            unsafe {
                let v = _mm256_cvtph_ps(_mm_loadu_si128(h.as_ptr() as *const __m128i));
                _mm256_storeu_ps(out.as_mut_ptr(), v);
                let e = _mm256_cvtps_ph::<_MM_FROUND_TO_NEAREST_INT>(_mm256_loadu_ps(x.as_ptr()));
                _mm_storeu_si128(back.as_mut_ptr() as *mut __m128i, e);
            }
            for i in 0..8 {
                let ours = f16_to_f32(h[i]);
                assert!(ours.to_bits() == out[i].to_bits() || (ours.is_nan() && out[i].is_nan()));
                // The CPU saturates to the largest finite value only with another
                // rounding mode; to nearest it gives infinity as we do.
                assert_eq!(f32_to_f16(x[i]), back[i], "{}", x[i]);
            }
        }
    }

    #[test]
    fn a_sketch_sum_that_overflows_proves_nothing() {
        // Without a finite threshold (a best of +inf, or near f32::MAX) nothing is
        // skipped, even where the sketch's sums overflow to +inf.
        let dim = 19;
        let points: Vec<Vec<f32>> = (0..40)
            .map(|i| (0..dim).map(|d| ((i * 7 + d) % 11) as f32).collect())
            .collect();
        let (pts, ids) = blocks(&points, dim);
        let sk = Sketch::new(dim, &pts, &ids).expect("a sketch");
        let far = vec![1e30f32; dim];
        let mut p = sk.probe(&far);
        assert_eq!(sk.block_min(0, &p.proj), f32::INFINITY, "the sums overflow");
        for best in [f32::INFINITY, f32::MAX] {
            assert!(sk.threshold(&p, best).is_nan(), "{best}");
            assert!(!sk.skips(0, &mut p, best), "{best}");
        }
        assert!(!sk.skips_beyond(0, &p, sk.range_threshold(&p, f32::MAX)));
        // A finite one still skips what it proves.
        let near = vec![0f32; dim];
        let mut p = sk.probe(&near);
        assert!(
            sk.skips(0, &mut p, 1e-3),
            "no point within 1e-3 of the origin"
        );
    }

    #[test]
    fn the_vector_kernel_gives_the_plain_kernels_bits() {
        if !fast_available() {
            return;
        }
        let mut r = crate::rng::stream(5, "sketch-kernels");
        for t in 0..20_000 {
            // Random half values (finite, subnormals included), unused slots `+inf`.
            let v: Vec<u16> = (0..SKETCH_DIM * LEAF)
                .map(|i| match (t + i) % 7 {
                    0 if i % LEAF == LEAF - 1 => F16_INFINITY,
                    1 => r.gen_range(0..0x400u16) | (r.gen::<u16>() & 0x8000),
                    _ => r.gen_range(0..0x7c00u16) | (r.gen::<u16>() & 0x8000),
                })
                .collect();
            let q: [f32; SKETCH_DIM] = std::array::from_fn(|_| {
                f16_to_f32(r.gen_range(0..0x7c00u16)) * if r.gen() { 1.0 } else { -1.0 }
            });
            // SAFETY: AVX2 and F16C are available (checked above).
            let fast = unsafe { fast::block_min(&v, &q) };
            assert_eq!(
                fast.to_bits(),
                block_min_plain(&v, &q).to_bits(),
                "case {t}"
            );
        }
    }

    #[test]
    fn jacobi_gives_orthonormal_eigenvectors_with_descending_eigenvalues() {
        let mut r = crate::rng::stream(3, "eigen");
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
        let mut r = crate::rng::stream(4, "sketch-bound");
        let mut skipped = 0usize;
        let mut checked = 0usize;
        for scale in [1e-3f32, 1.0, 37.0, 3000.0] {
            let basis: Vec<Vec<f32>> = (0..8)
                .map(|_| (0..dim).map(|_| r.gen_range(-1.0f32..1.0)).collect())
                .collect();
            let offset: Vec<f32> = (0..dim)
                .map(|_| r.gen_range(-2.0f32..2.0) * scale)
                .collect();
            let on_subspace = |r: &mut crate::rng::Rng| -> Vec<f32> {
                let c: Vec<f32> = (0..8).map(|_| r.gen_range(-1.0f32..1.0) * scale).collect();
                (0..dim)
                    .map(|d| offset[d] + (0..8).map(|k| c[k] * basis[k][d]).sum::<f32>())
                    .collect()
            };
            let points: Vec<Vec<f32>> = (0..300).map(|_| on_subspace(&mut r)).collect();
            let (pts, ids) = blocks(&points, dim);
            let Some(sk) = Sketch::new(dim, &pts, &ids) else {
                assert!(scale > 1000.0, "a sketch at scale {scale}");
                continue;
            };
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
                    // Well below the block's least, the bound skips it.
                    checked += 1;
                    skipped += usize::from(sk.skips(b, &mut probe, least * 0.8));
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
