//! The RBF head of RBFDQN: `Q(s, a) = sum_i w_i v_i(s)` with
//! `w = softmax_i(-beta * ||a - c_i(s)||)`. As in the release, the training forward at
//! the batch's actions ([`forward`]) smooths the norm as
//! `sqrt(sum of squares + NORM_SMOOTHING)` (its gradient stays finite at a centroid),
//! while `Q` at the centroids for acting and for the TD target ([`centroid_values`]) uses
//! the plain Euclidean norm (`torch.cdist` in the release).
//!
//! Layouts, for `n` states, `k` centroids and action dimension `d`: centroids are
//! `n * k * d` (centroid `i` of state `j` at row `j * k + i`), values `n * k`, actions
//! `n * d`.

use super::simd;

/// Added under the square root of every distance.
pub const NORM_SMOOTHING: f32 = 1e-5;

/// Shape of one RBF head evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfShape {
    /// Number of states.
    pub n: usize,
    /// Centroids per state.
    pub k: usize,
    /// Action dimension.
    pub d: usize,
    /// Temperature beta.
    pub beta: f32,
}

#[inline]
fn smoothed_dist(a: &[f32], c: &[f32]) -> f32 {
    let mut s = NORM_SMOOTHING;
    for (x, y) in a.iter().zip(c) {
        let e = x - y;
        s += e * e;
    }
    s.sqrt()
}

/// Softmax of `-beta * dist` in place (stable: shifted by the smallest distance).
#[inline]
fn softmax_neg(beta: f32, dist: &[f32], w: &mut [f32]) {
    let dmin = dist.iter().copied().fold(f32::INFINITY, f32::min);
    let mut z = 0.0f32;
    for (wi, &di) in w.iter_mut().zip(dist) {
        let e = simd::exp(-beta * (di - dmin));
        *wi = e;
        z += e;
    }
    let inv = 1.0 / z;
    for wi in w.iter_mut() {
        *wi *= inv;
    }
}

/// Training forward at the given actions: writes distances and weights (`n * k`
/// each, kept for [`backward`]) and `q[j] = sum_i w_ji (v_ji + bias)`.
#[allow(clippy::too_many_arguments)]
pub fn forward(
    sh: RbfShape,
    centroids: &[f32],
    values: &[f32],
    bias: f32,
    actions: &[f32],
    dist: &mut [f32],
    weights: &mut [f32],
    q: &mut [f32],
) {
    let RbfShape { n, k, d, beta } = sh;
    for j in 0..n {
        let a = &actions[j * d..(j + 1) * d];
        let dj = &mut dist[j * k..(j + 1) * k];
        for (i, di) in dj.iter_mut().enumerate() {
            let c = &centroids[(j * k + i) * d..(j * k + i + 1) * d];
            *di = smoothed_dist(a, c);
        }
        let wj = &mut weights[j * k..(j + 1) * k];
        softmax_neg(beta, dj, wj);
        let vj = &values[j * k..(j + 1) * k];
        q[j] = wj.iter().zip(vj).map(|(w, v)| w * (v + bias)).sum();
    }
}

/// Backward of [`forward`] given `dq = dL/dq` (`n`): writes `dL/dcentroids`
/// (`n * k * d`) and `dL/dvalues` (`n * k`).
#[allow(clippy::too_many_arguments)]
pub fn backward(
    sh: RbfShape,
    centroids: &[f32],
    values: &[f32],
    bias: f32,
    actions: &[f32],
    dist: &[f32],
    weights: &[f32],
    q: &[f32],
    dq: &[f32],
    d_centroids: &mut [f32],
    d_values: &mut [f32],
) {
    let RbfShape { n, k, d, beta } = sh;
    for j in 0..n {
        let a = &actions[j * d..(j + 1) * d];
        let g = dq[j];
        for i in 0..k {
            let r = j * k + i;
            let w = weights[r];
            d_values[r] = g * w;
            // dq/dz_i = w_i (v_i + bias - q), z_i = -beta * dist_i,
            // d dist_i / d c_i = (c_i - a) / dist_i.
            let dz = g * w * (values[r] + bias - q[j]);
            let coef = -beta * dz / dist[r];
            let c = &centroids[r * d..(r + 1) * d];
            let dc = &mut d_centroids[r * d..(r + 1) * d];
            for ((o, &cc), &aa) in dc.iter_mut().zip(c).zip(a) {
                *o = coef * (cc - aa);
            }
        }
    }
}

/// Scratch length [`centroid_values`] needs for `k` centroids of dimension `d`.
pub fn centroid_scratch_len(k: usize, d: usize) -> usize {
    k * k + k * k.saturating_sub(1) / 2 + 2 * k + d * k
}

/// `Q(s_j, c_ji)` for every state and centroid: the RBF interpolation over all `k`
/// centroids evaluated at each centroid; writes `q` (`n * k`). `scratch` needs
/// [`centroid_scratch_len`] values.
///
/// The norm is the plain Euclidean one. The kernel matrix `exp(-beta * ||c_i - c_l||)`
/// is symmetric and every row's smallest distance is the self-distance 0, so only the
/// upper triangle is computed and no softmax shift is needed.
///
/// Laid out for vectors: per state the centroids are copied dimension-major, the
/// triangle's distances are summed one coordinate at a time across a row, the kernel
/// runs over the whole triangle at once, and the weighted sums of all `k` centroids
/// advance together (lane `i` adds the terms `l = 0, 1, ..` in the order a row-by-row
/// sum would), so every value has the bits of the plain row-by-row computation.
pub fn centroid_values(
    sh: RbfShape,
    centroids: &[f32],
    values: &[f32],
    bias: f32,
    q: &mut [f32],
    scratch: &mut [f32],
) {
    let RbfShape { n, k, d, beta } = sh;
    if k == 0 {
        return;
    }
    if d == 0 {
        // Every centroid is the same point: equal weights.
        for j in 0..n {
            let vj = &values[j * k..(j + 1) * k];
            let (mut z, mut s) = (0.0f32, 0.0f32);
            for &v in vj {
                z += 1.0;
                s += v + bias;
            }
            q[j * k..(j + 1) * k].fill(s / z);
        }
        return;
    }
    let (e, rest) = scratch.split_at_mut(k * k);
    let (tri, rest) = rest.split_at_mut(k * (k - 1) / 2);
    let (z, rest) = rest.split_at_mut(k);
    let (sums, rest) = rest.split_at_mut(k);
    let cols = &mut rest[..d * k];
    simd::vectorized(
        #[inline(always)]
        || {
            for j in 0..n {
                let cs = &centroids[j * k * d..(j + 1) * k * d];
                for (i, c) in cs.chunks_exact(d).enumerate() {
                    for (t, &x) in c.iter().enumerate() {
                        cols[t * k + i] = x;
                    }
                }
                // Squared distances of the pairs i < l, row i at `off`.
                tri.fill(0.0);
                let mut off = 0;
                for i in 0..k - 1 {
                    let row = &mut tri[off..off + k - 1 - i];
                    for col in cols.chunks_exact(k) {
                        let a = col[i];
                        for (x, &b) in row.iter_mut().zip(&col[i + 1..]) {
                            let u = a - b;
                            *x += u * u;
                        }
                    }
                    off += k - 1 - i;
                }
                for x in tri.iter_mut() {
                    *x = simd::exp(-beta * x.sqrt());
                }
                let mut off = 0;
                for i in 0..k {
                    e[i * k + i] = 1.0;
                    for l in i + 1..k {
                        let w = tri[off + l - i - 1];
                        e[i * k + l] = w;
                        e[l * k + i] = w;
                    }
                    off += k - 1 - i;
                }
                // Row l of the symmetric matrix holds term l of every centroid's sums.
                z.fill(0.0);
                sums.fill(0.0);
                let vj = &values[j * k..(j + 1) * k];
                for (row, &v) in e.chunks_exact(k).zip(vj) {
                    let vb = v + bias;
                    for ((zz, ss), &w) in z.iter_mut().zip(sums.iter_mut()).zip(row) {
                        *zz += w;
                        *ss += w * vb;
                    }
                }
                for ((o, &ss), &zz) in q[j * k..(j + 1) * k].iter_mut().zip(&*sums).zip(&*z) {
                    *o = ss / zz;
                }
            }
        },
    );
}

/// Index and value of the largest entry of `row` (first one on ties).
pub use doie_base::argmax;

/// An independent f64 reference of the RBF head: the oracle of the tests of this
/// module and of the agent.
pub mod reference {
    /// `Q(s, a)` for one state: centroids `c` (`k * d`), values `v` (`k`), the value
    /// bias, the norm `sqrt(sum sq + smoothing)` (training: 1e-5; at the centroids: 0)
    /// and temperature `beta`.
    #[allow(clippy::too_many_arguments)]
    pub fn q_ref(
        smoothing: f64,
        beta: f64,
        c: &[f64],
        v: &[f64],
        bias: f64,
        a: &[f64],
        k: usize,
        d: usize,
    ) -> f64 {
        let z: Vec<f64> = (0..k)
            .map(|i| {
                let s: f64 = (0..d).map(|t| (a[t] - c[i * d + t]).powi(2)).sum();
                -beta * (s + smoothing).sqrt()
            })
            .collect();
        let m = z.iter().cloned().fold(f64::MIN, f64::max);
        let e: Vec<f64> = z.iter().map(|x| (x - m).exp()).collect();
        let tot: f64 = e.iter().sum();
        (0..k).map(|i| e[i] / tot * (v[i] + bias)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_close, numeric_grad};
    use rand::Rng as _;

    use super::reference::q_ref;

    fn random(rng: &mut doie_base::rng::Rng, n: usize, s: f32) -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-s..s)).collect()
    }

    #[test]
    fn forward_and_backward_match_f64_reference() {
        let mut rng = doie_base::rng::stream(2, "rbf-test");
        let sh = RbfShape {
            n: 3,
            k: 4,
            d: 2,
            beta: 1.7,
        };
        let (n, k, d) = (sh.n, sh.k, sh.d);
        let c = random(&mut rng, n * k * d, 1.0);
        let v = random(&mut rng, n * k, 2.0);
        let a = random(&mut rng, n * d, 1.0);
        let u = random(&mut rng, n, 1.0); // L = sum_j u_j q_j
        let bias = 0.3;
        let (mut dist, mut w, mut q) = (vec![0.0; n * k], vec![0.0; n * k], vec![0.0; n]);
        forward(sh, &c, &v, bias, &a, &mut dist, &mut w, &mut q);
        let f64v = |x: &[f32]| x.iter().map(|&y| f64::from(y)).collect::<Vec<f64>>();
        let (c64, v64, a64) = (f64v(&c), f64v(&v), f64v(&a));
        let loss = |c: &[f64], v: &[f64]| -> f64 {
            (0..n)
                .map(|j| {
                    f64::from(u[j])
                        * q_ref(
                            1e-5,
                            f64::from(sh.beta),
                            &c[j * k * d..(j + 1) * k * d],
                            &v[j * k..(j + 1) * k],
                            f64::from(bias),
                            &a64[j * d..(j + 1) * d],
                            k,
                            d,
                        )
                })
                .sum()
        };
        for j in 0..n {
            let want = q_ref(
                1e-5,
                f64::from(sh.beta),
                &c64[j * k * d..(j + 1) * k * d],
                &v64[j * k..(j + 1) * k],
                f64::from(bias),
                &a64[j * d..(j + 1) * d],
                k,
                d,
            );
            assert!((f64::from(q[j]) - want).abs() < 1e-5);
        }
        let (mut dc, mut dv) = (vec![0.0; n * k * d], vec![0.0; n * k]);
        backward(sh, &c, &v, bias, &a, &dist, &w, &q, &u, &mut dc, &mut dv);
        let nc = numeric_grad(&c64, 1e-6, |cc| loss(cc, &v64));
        assert_close(&dc, &nc, 1e-4, 1e-6).unwrap();
        let nv = numeric_grad(&v64, 1e-6, |vv| loss(&c64, vv));
        assert_close(&dv, &nv, 1e-4, 1e-6).unwrap();
    }

    /// The plain row-by-row computation [`centroid_values`] must reproduce bit for bit.
    fn centroid_values_rowwise(
        sh: RbfShape,
        centroids: &[f32],
        values: &[f32],
        bias: f32,
        q: &mut [f32],
        scratch: &mut [f32],
    ) {
        let RbfShape { n, k, d, beta } = sh;
        let e = &mut scratch[..k * k];
        simd::vectorized(
            #[inline(always)]
            || {
                for j in 0..n {
                    let cs = &centroids[j * k * d..(j + 1) * k * d];
                    let vj = &values[j * k..(j + 1) * k];
                    for i in 0..k {
                        let ci = &cs[i * d..(i + 1) * d];
                        let row = &mut e[i * k..(i + 1) * k];
                        row[i] = 1.0;
                        for (l, x) in row.iter_mut().enumerate().skip(i + 1) {
                            let cl = &cs[l * d..(l + 1) * d];
                            let mut s = 0.0f32;
                            for (a, b) in ci.iter().zip(cl) {
                                let t = a - b;
                                s += t * t;
                            }
                            *x = s;
                        }
                        for x in row[i + 1..].iter_mut() {
                            *x = simd::exp(-beta * x.sqrt());
                        }
                    }
                    for i in 0..k {
                        for l in 0..i {
                            e[i * k + l] = e[l * k + i];
                        }
                    }
                    for i in 0..k {
                        let row = &e[i * k..(i + 1) * k];
                        let (mut z, mut s) = (0.0f32, 0.0f32);
                        for (&w, &v) in row.iter().zip(vj) {
                            z += w;
                            s += w * (v + bias);
                        }
                        q[j * k + i] = s / z;
                    }
                }
            },
        );
    }

    #[test]
    fn centroid_values_have_the_bits_of_the_row_by_row_sums() {
        let mut rng = doie_base::rng::stream(4, "rbf-bits");
        for (k, d) in [
            (1, 1),
            (2, 1),
            (7, 3),
            (20, 4),
            (30, 2),
            (33, 6),
            (17, 1),
            (3, 0),
            (1, 0),
        ] {
            let sh = RbfShape {
                n: 9,
                k,
                d,
                beta: 0.5 + k as f32 * 0.1,
            };
            let c = random(&mut rng, sh.n * k * d, 1.5);
            let v = random(&mut rng, sh.n * k, 4.0);
            let (mut q, mut want) = (vec![0.0; sh.n * k], vec![1.0; sh.n * k]);
            let mut scratch = vec![f32::NAN; centroid_scratch_len(k, d)];
            centroid_values(sh, &c, &v, 0.25, &mut q, &mut scratch);
            let mut s2 = vec![0.0; k * k];
            centroid_values_rowwise(sh, &c, &v, 0.25, &mut want, &mut s2);
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&q), bits(&want), "k {k}, d {d}");
        }
    }

    #[test]
    fn centroid_values_and_argmax_match_brute_force() {
        let mut rng = doie_base::rng::stream(3, "rbf-test");
        let sh = RbfShape {
            n: 5,
            k: 7,
            d: 3,
            beta: 2.5,
        };
        let (n, k, d) = (sh.n, sh.k, sh.d);
        let c = random(&mut rng, n * k * d, 1.0);
        let v = random(&mut rng, n * k, 3.0);
        let mut q = vec![0.0; n * k];
        let mut scratch = vec![0.0; centroid_scratch_len(k, d)];
        centroid_values(sh, &c, &v, -0.5, &mut q, &mut scratch);
        for j in 0..n {
            let cj: Vec<f64> = c[j * k * d..(j + 1) * k * d]
                .iter()
                .map(|&x| f64::from(x))
                .collect();
            let vj: Vec<f64> = v[j * k..(j + 1) * k]
                .iter()
                .map(|&x| f64::from(x))
                .collect();
            // Brute force: evaluate the reference Q at each centroid, pick the best.
            let mut best = (usize::MAX, f64::MIN);
            for i in 0..k {
                let qi = q_ref(0.0, 2.5, &cj, &vj, -0.5, &cj[i * d..(i + 1) * d], k, d);
                assert!((f64::from(q[j * k + i]) - qi).abs() < 1e-5);
                if qi > best.1 {
                    best = (i, qi);
                }
            }
            let (bi, bv) = argmax(&q[j * k..(j + 1) * k]);
            assert_eq!(bi, best.0);
            assert!((f64::from(bv) - best.1).abs() < 1e-5);
        }
        assert_eq!(argmax(&[1.0, 3.0, 3.0, -1.0]), (1, 3.0));
    }

    #[test]
    fn centroid_values_use_the_plain_norm() {
        // Two centroids 0.001 apart, values 0 and 1, beta 10. Plain norm at centroid 0:
        // weights 1 and e^-0.01, so Q = e^-0.01 / (1 + e^-0.01) = 0.497500; the smoothed
        // norm would give distances 0.0031623 and 0.0033166, Q = 0.499614.
        let sh = RbfShape {
            n: 1,
            k: 2,
            d: 1,
            beta: 10.0,
        };
        let mut q = [0.0f32; 2];
        let mut scratch = vec![0.0; centroid_scratch_len(2, 1)];
        centroid_values(sh, &[0.0, 0.001], &[0.0, 1.0], 0.0, &mut q, &mut scratch);
        let e = (-0.01f64).exp();
        assert!((f64::from(q[0]) - e / (1.0 + e)).abs() < 2e-6, "{q:?}");
        assert!((f64::from(q[1]) - 1.0 / (1.0 + e)).abs() < 2e-6, "{q:?}");
    }
}
