//! Optimisers with PyTorch's semantics ([`RmsProp`], [`Adam`]) and Polyak averaging.

use rayon::prelude::*;

use super::parallel::chunk_len;

/// `x`, or 0 when `x` is subnormal. The optimisers store their running averages
/// through it. An average that decays geometrically (a parameter whose gradient stays
/// 0, such as a dead unit's) would otherwise sink into the subnormal range and stay
/// there, and every operation on a subnormal costs the CPU a microcode assist. That made
/// a trained RBFDQN agent's update markedly slower than a fresh one's (measured:
/// `docs/speed-history.md`, "A trained agent's update").
///
/// Each step still uses the unflushed value, so the step that flushes is the formula's.
/// A later step can differ only as follows:
/// - RMSprop: the two histories differ only while `b g^2 < 2^-102`, so `sqrt(v) <=
///   2^-51`, at most half an ulp of `eps` when `eps >= 2^-26`. With the default `eps =
///   1e-8` (just below that) a difference survives only an exact rounding tie at `v =
///   2^-102`, and it then moves only parameters below about 1e-9 in magnitude.
/// - Adam's first moment: a difference reaches a later step as at most `(lr / (1 -
///   b1^t)) * 1.1e-38 / eps` (5.6e-33 at `lr = 1e-3`), which moves only parameters
///   below about 1e-25 in magnitude.
#[inline(always)]
fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}

/// RMSprop as `torch.optim.RMSprop` with `momentum = 0`, `centered = False`,
/// `weight_decay = 0`: `v = alpha v + (1 - alpha) g^2`,
/// `p -= lr * g / (sqrt(v) + eps)`, with `v` starting at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct RmsProp {
    /// Learning rate.
    pub lr: f32,
    /// Smoothing constant (0.99).
    pub alpha: f32,
    /// Term added to the denominator outside the square root (1e-8).
    pub eps: f32,
    /// Running average of squared gradients.
    pub square_avg: Vec<f32>,
}

impl RmsProp {
    /// PyTorch's defaults (`alpha = 0.99`, `eps = 1e-8`) for `n` parameters.
    pub fn new(n: usize, lr: f32) -> Self {
        RmsProp {
            lr,
            alpha: 0.99,
            eps: 1e-8,
            square_avg: vec![0.0; n],
        }
    }

    /// One step on `params` with gradient `grads`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.square_avg.len());
        assert_eq!(grads.len(), self.square_avg.len());
        let (a, b, lr, eps) = (self.alpha, 1.0 - self.alpha, self.lr, self.eps);
        let kernel = |params: &mut [f32], grads: &[f32], sq: &mut [f32]| {
            super::simd::vectorized(
                #[inline(always)]
                || {
                    for ((p, &g), v) in params.iter_mut().zip(grads).zip(sq.iter_mut()) {
                        let nv = a * *v + b * g * g;
                        *v = flush(nv);
                        *p -= lr * g / (nv.sqrt() + eps);
                    }
                },
            )
        };
        let c = chunk_len(params.len());
        if c >= params.len() {
            kernel(params, grads, &mut self.square_avg);
        } else {
            params
                .par_chunks_mut(c)
                .zip(grads.par_chunks(c))
                .zip(self.square_avg.par_chunks_mut(c))
                .for_each(|((p, g), v)| kernel(p, g, v));
        }
    }
}

impl RmsProp {
    /// [`RmsProp::step`] followed by [`polyak`]`(target, params, tau)`, fused in one
    /// pass over memory (same results as the two calls).
    pub fn step_and_polyak(
        &mut self,
        params: &mut [f32],
        grads: &[f32],
        target: &mut [f32],
        tau: f32,
    ) {
        assert_eq!(params.len(), self.square_avg.len());
        assert_eq!(grads.len(), self.square_avg.len());
        assert_eq!(target.len(), self.square_avg.len());
        let (a, b, lr, eps) = (self.alpha, 1.0 - self.alpha, self.lr, self.eps);
        let keep = 1.0 - tau;
        let kernel = |params: &mut [f32], grads: &[f32], sq: &mut [f32], target: &mut [f32]| {
            super::simd::vectorized(
                #[inline(always)]
                || {
                    for (((p, &g), v), t) in params
                        .iter_mut()
                        .zip(grads)
                        .zip(sq.iter_mut())
                        .zip(target.iter_mut())
                    {
                        let nv = a * *v + b * g * g;
                        *v = flush(nv);
                        let np = *p - lr * g / (nv.sqrt() + eps);
                        *p = np;
                        *t = tau * np + keep * *t;
                    }
                },
            )
        };
        let c = chunk_len(params.len());
        if c >= params.len() {
            kernel(params, grads, &mut self.square_avg, target);
        } else {
            params
                .par_chunks_mut(c)
                .zip(grads.par_chunks(c))
                .zip(self.square_avg.par_chunks_mut(c))
                .zip(target.par_chunks_mut(c))
                .for_each(|(((p, g), v), t)| kernel(p, g, v, t));
        }
    }
}

/// Adam as `torch.optim.Adam` (no weight decay, no amsgrad):
/// `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`,
/// `p -= (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay (0.9).
    pub beta1: f32,
    /// Second-moment decay (0.999).
    pub beta2: f32,
    /// Denominator term (1e-8).
    pub eps: f32,
    /// Steps taken so far.
    pub t: u64,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
}

impl Adam {
    /// Writes the step count and both moments for a checkpoint.
    pub fn save_state(&self, out: &mut doie_base::persist::Encoder) {
        out.u64(self.t);
        out.f32s(&self.m);
        out.f32s(&self.v);
    }

    /// Restores what [`Adam::save_state`] wrote, for the same parameter count.
    pub fn load_state(&mut self, inp: &mut doie_base::persist::Decoder<'_>) -> std::io::Result<()> {
        let t = inp.u64()?;
        let m = inp.f32s_of("Adam's first moments", self.m.len())?;
        let v = inp.f32s_of("Adam's second moments", self.v.len())?;
        (self.t, self.m, self.v) = (t, m, v);
        Ok(())
    }

    /// PyTorch's defaults (`betas = (0.9, 0.999)`, `eps = 1e-8`) for `n` parameters.
    pub fn new(n: usize, lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// One step on `params` with gradient `grads`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        self.t += 1;
        let t = self.t as i32;
        let bc1 = 1.0 - f64::from(self.beta1).powi(t);
        let bc2 = 1.0 - f64::from(self.beta2).powi(t);
        let step = (f64::from(self.lr) / bc1) as f32;
        let inv_sqrt_bc2 = (1.0 / bc2.sqrt()) as f32;
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        let kernel = |params: &mut [f32], grads: &[f32], ms: &mut [f32], vs: &mut [f32]| {
            super::simd::vectorized(
                #[inline(always)]
                || {
                    for (((p, &g), m), v) in params
                        .iter_mut()
                        .zip(grads)
                        .zip(ms.iter_mut())
                        .zip(vs.iter_mut())
                    {
                        let nm = b1 * *m + (1.0 - b1) * g;
                        let nv = b2 * *v + (1.0 - b2) * g * g;
                        *p -= step * nm / (nv.sqrt() * inv_sqrt_bc2 + eps);
                        (*m, *v) = (flush(nm), flush(nv));
                    }
                },
            )
        };
        let c = chunk_len(params.len());
        if c >= params.len() {
            kernel(params, grads, &mut self.m, &mut self.v);
        } else {
            params
                .par_chunks_mut(c)
                .zip(grads.par_chunks(c))
                .zip(self.m.par_chunks_mut(c))
                .zip(self.v.par_chunks_mut(c))
                .for_each(|(((p, g), m), v)| kernel(p, g, m, v));
        }
    }
}

/// Polyak averaging `target = tau * online + (1 - tau) * target`.
pub fn polyak(target: &mut [f32], online: &[f32], tau: f32) {
    assert_eq!(target.len(), online.len());
    let keep = 1.0 - tau;
    let kernel = |target: &mut [f32], online: &[f32]| {
        for (t, &o) in target.iter_mut().zip(online) {
            *t = tau * o + keep * *t;
        }
    };
    let c = chunk_len(target.len());
    if c >= target.len() {
        kernel(target, online);
    } else {
        target
            .par_chunks_mut(c)
            .zip(online.par_chunks(c))
            .for_each(|(t, o)| kernel(t, o));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gradients of three parameters at step `t`: a burst then zeros (a dead unit),
    /// rare tiny ones, and steady small ones.
    fn dying_grads(t: usize) -> [f32; 3] {
        [
            if t < 5 { 0.3 } else { 0.0 },
            if t.is_multiple_of(7) { 1e-21 } else { 0.0 },
            1e-3,
        ]
    }

    #[test]
    fn rmsprop_averages_never_stay_subnormal_and_the_steps_are_unchanged() {
        let mut opt = RmsProp::new(3, 1e-3);
        let mut p = vec![0.5f32, -0.25, 1.0];
        // The same steps without the flush.
        let (mut rp, mut rv) = (p.clone(), vec![0f32; 3]);
        let (a, b) = (0.99f32, 1.0 - 0.99f32);
        let mut saw_subnormal = false;
        for t in 0..20_000 {
            let g = dying_grads(t);
            opt.step(&mut p, &g);
            for i in 0..3 {
                let nv = a * rv[i] + b * g[i] * g[i];
                rv[i] = nv;
                rp[i] -= 1e-3 * g[i] / (nv.sqrt() + 1e-8);
            }
            saw_subnormal |= rv.iter().any(|v| v.is_subnormal());
            assert_eq!(bits(&p), bits(&rp), "step {t}");
            assert!(opt.square_avg.iter().all(|v| !v.is_subnormal()), "step {t}");
        }
        assert!(saw_subnormal, "the unflushed average went subnormal");
    }

    #[test]
    fn adam_moments_never_stay_subnormal_and_the_steps_are_unchanged() {
        let mut opt = Adam::new(3, 1e-3);
        let mut p = vec![0.5f32, -0.25, 1.0];
        let (mut rp, mut rm, mut rv) = (p.clone(), vec![0f32; 3], vec![0f32; 3]);
        let mut saw_subnormal = false;
        for t in 0..20_000 {
            let g = dying_grads(t);
            opt.step(&mut p, &g);
            let n = (t + 1) as i32;
            let bc1 = 1.0 - f64::from(0.9f32).powi(n);
            let bc2 = 1.0 - f64::from(0.999f32).powi(n);
            let step = (1e-3f64 / bc1) as f32;
            let inv = (1.0 / bc2.sqrt()) as f32;
            for i in 0..3 {
                rm[i] = 0.9 * rm[i] + (1.0 - 0.9) * g[i];
                rv[i] = 0.999 * rv[i] + (1.0 - 0.999) * g[i] * g[i];
                rp[i] -= step * rm[i] / (rv[i].sqrt() * inv + 1e-8);
            }
            saw_subnormal |= rm.iter().chain(&rv).any(|v| v.is_subnormal());
            assert_eq!(bits(&p), bits(&rp), "step {t}");
            assert!(
                opt.m.iter().chain(&opt.v).all(|v| !v.is_subnormal()),
                "step {t}"
            );
        }
        assert!(saw_subnormal, "the unflushed moments went subnormal");
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn rmsprop_matches_hand_computed_steps() {
        // Two scalars, gradients given per step; computed in f64 from the formulas.
        let grads = [[0.5f64, -2.0], [0.1, 1.0], [-0.3, 0.0]];
        let lr = 0.01f64;
        let mut p = [1.0f64, -0.5];
        let mut v = [0.0f64; 2];
        let mut opt = RmsProp::new(2, lr as f32);
        let mut pf = [1.0f32, -0.5];
        for g in grads {
            for i in 0..2 {
                v[i] = 0.99 * v[i] + 0.01 * g[i] * g[i];
                p[i] -= lr * g[i] / (v[i].sqrt() + 1e-8);
            }
            opt.step(&mut pf, &[g[0] as f32, g[1] as f32]);
        }
        // First step of RMSprop moves by lr / sqrt(0.01) = 10 lr regardless of |g|.
        assert!((1.0 - 0.1 - p[0]).abs() < 0.2);
        for i in 0..2 {
            assert!((f64::from(pf[i]) - p[i]).abs() < 1e-6, "{pf:?} vs {p:?}");
        }
        // Step 1 by hand for parameter 0: v = 0.01 * 0.25, p = 1 - 0.01 * 0.5 / 0.05.
        let mut q = [1.0f32];
        let mut o = RmsProp::new(1, 0.01);
        o.step(&mut q, &[0.5]);
        assert!((q[0] - 0.9).abs() < 1e-6);
    }

    #[test]
    fn adam_matches_hand_computed_steps() {
        let grads = [[0.5f64, -2.0], [0.1, 1.0], [-0.3, 0.0]];
        let lr = 0.001f64;
        let mut p = [1.0f64, -0.5];
        let (mut m, mut v) = ([0.0f64; 2], [0.0f64; 2]);
        let mut opt = Adam::new(2, lr as f32);
        let mut pf = [1.0f32, -0.5];
        for (t, g) in grads.iter().enumerate() {
            let t = (t + 1) as i32;
            for i in 0..2 {
                m[i] = 0.9 * m[i] + 0.1 * g[i];
                v[i] = 0.999 * v[i] + 0.001 * g[i] * g[i];
                let mh = m[i] / (1.0 - 0.9f64.powi(t));
                let vh = v[i] / (1.0 - 0.999f64.powi(t));
                p[i] -= lr * mh / (vh.sqrt() + 1e-8);
            }
            opt.step(&mut pf, &[g[0] as f32, g[1] as f32]);
        }
        for i in 0..2 {
            assert!((f64::from(pf[i]) - p[i]).abs() < 1e-6, "{pf:?} vs {p:?}");
        }
        // First Adam step moves each parameter by lr * sign(g).
        let mut q = [0.0f32, 0.0];
        let mut o = Adam::new(2, 0.001);
        o.step(&mut q, &[3.0, -0.2]);
        assert!((q[0] + 0.001).abs() < 1e-7 && (q[1] - 0.001).abs() < 1e-7);
    }

    #[test]
    fn fused_step_equals_separate_calls() {
        let p0: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin()).collect();
        let g: Vec<f32> = (0..37).map(|i| (i as f32 * 0.91).cos()).collect();
        let t0: Vec<f32> = (0..37).map(|i| i as f32 * 0.01).collect();
        let (mut p1, mut t1, mut o1) = (p0.clone(), t0.clone(), RmsProp::new(37, 0.01));
        let (mut p2, mut t2, mut o2) = (p0.clone(), t0.clone(), RmsProp::new(37, 0.01));
        for _ in 0..3 {
            o1.step(&mut p1, &g);
            polyak(&mut t1, &p1, 0.05);
            o2.step_and_polyak(&mut p2, &g, &mut t2, 0.05);
        }
        assert_eq!((p1, t1, o1), (p2, t2, o2));
    }

    #[test]
    fn polyak_blends() {
        let mut t = [0.0f32, 10.0];
        polyak(&mut t, &[1.0, 0.0], 0.25);
        assert_eq!(t, [0.25, 7.5]);
        polyak(&mut t, &[1.0, 0.0], 1.0);
        assert_eq!(t, [1.0, 0.0]);
    }
}
