//! The per-dimension scaling `x -> A x` of the knownness metric (paper eq. 8).
//!
//! Fixed scaling (domain knowledge): `A_i = bound_scale_i * alpha_i`, with `alpha_i = 1`
//! for state dimensions and `alpha` for action dimensions. Adaptive scaling (paper
//! appendix 2): `A_i = bound_scale_i * alpha_i / (max_i - min_i + delta)`, the range
//! taken over every point observed so far (the whole history, not only the covering
//! set) and recomputed after each episode. Ranges only widen, so adaptive factors only
//! shrink, and a covering set under the old `A` still covers under the new one.

use serde::{Deserialize, Serialize};

/// How the scaling factors are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ScalingMode {
    /// `A_i = base_i` (base = bound scale times alpha).
    #[default]
    Fixed,
    /// `A_i = base_i / (max_i - min_i + delta)` over the observed history.
    Adaptive,
}

doie_base::choices!(ScalingMode, "scaling", { Fixed = "fixed", Adaptive = "adaptive" });

/// The scaling state: mode, base factors, observed ranges and the current factors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Fixed or adaptive.
    pub mode: ScalingMode,
    /// `bound_scale_i * alpha_i` per dimension.
    #[serde(with = "exact_vec")]
    pub base: Vec<f64>,
    /// `delta` of the adaptive denominator.
    pub delta: f64,
    /// Smallest value seen per dimension (`+inf` before any point).
    #[serde(with = "exact_vec")]
    pub min: Vec<f64>,
    /// Largest value seen per dimension (`-inf` before any point).
    #[serde(with = "exact_vec")]
    pub max: Vec<f64>,
    /// The current factors `A_i`.
    #[serde(with = "exact_vec")]
    pub factors: Vec<f64>,
}

impl Scaling {
    /// Fixed scaling with the given factors.
    pub fn fixed(factors: Vec<f64>) -> Self {
        Self::new(ScalingMode::Fixed, factors, 1e-6)
    }

    /// A scaling of the given mode with base factors `bound_scale_i * alpha_i` and the
    /// adaptive `delta`. Before any point is observed the adaptive factors are
    /// `base_i / delta`: irrelevant in practice, since they are recomputed before the
    /// first point is filtered.
    pub fn new(mode: ScalingMode, base: Vec<f64>, delta: f64) -> Self {
        let n = base.len();
        let mut s = Scaling {
            mode,
            factors: base.clone(),
            base,
            delta,
            min: vec![f64::INFINITY; n],
            max: vec![f64::NEG_INFINITY; n],
        };
        s.recompute();
        s
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.base.len()
    }

    /// Widens the observed ranges with `points` (row-major, `dim` columns; rows with a
    /// non-finite value are skipped) and recomputes the factors. Returns true when a
    /// factor changed.
    pub fn observe(&mut self, points: &[f32]) -> bool {
        let d = self.dim();
        if d == 0 {
            return false;
        }
        for row in points.chunks_exact(d) {
            if !row.iter().all(|v| v.is_finite()) {
                continue;
            }
            for (i, &v) in row.iter().enumerate() {
                let v = f64::from(v);
                if v < self.min[i] {
                    self.min[i] = v;
                }
                if v > self.max[i] {
                    self.max[i] = v;
                }
            }
        }
        self.recompute()
    }

    /// Recomputes the factors from the ranges; true when one changed.
    fn recompute(&mut self) -> bool {
        let old = std::mem::take(&mut self.factors);
        self.factors = match self.mode {
            ScalingMode::Fixed => self.base.clone(),
            ScalingMode::Adaptive => (0..self.dim())
                .map(|i| {
                    let range = if self.max[i] >= self.min[i] {
                        self.max[i] - self.min[i]
                    } else {
                        0.0
                    };
                    self.base[i] / (range + self.delta)
                })
                .collect(),
        };
        old != self.factors
    }

    /// Writes `A x` for one point into `out` (same length).
    #[inline]
    pub fn apply(&self, x: &[f32], out: &mut [f32]) {
        for ((o, &v), &a) in out.iter_mut().zip(x).zip(&self.factors) {
            *o = (f64::from(v) * a) as f32;
        }
    }
}

/// Serde helper: `f64` vectors written exactly. Each value is written as a string in
/// Rust's shortest round-trip form (`"0.1"`, `"inf"`, `"-inf"`, `"NaN"`), because JSON
/// has no infinities and JSON number parsing is not guaranteed to round-trip every
/// `f64`. Plain JSON numbers are accepted on reading too.
mod exact_vec {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Num {
        F(f64),
        S(String),
    }

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|x| format!("{x:?}")))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let nums = Vec::<Num>::deserialize(d)?;
        nums.into_iter()
            .map(|n| match n {
                Num::F(x) => Ok(x),
                Num::S(s) => s.trim().parse::<f64>().map_err(|_| {
                    serde::de::Error::custom(format!(
                        "expected a number (or \"inf\", \"-inf\", \"NaN\"), got \"{s}\""
                    ))
                }),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn dist(a: &[f32], b: &[f32], s: &Scaling) -> f64 {
        a.iter()
            .zip(b)
            .zip(&s.factors)
            .map(|((&x, &y), &f)| {
                let d = (f64::from(x) - f64::from(y)) * f;
                d * d
            })
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn fixed_factors_are_the_base() {
        let mut s = Scaling::fixed(vec![0.55, 7.14, 2.0]);
        assert!(!s.observe(&[1.0, 2.0, 3.0, -4.0, 5.0, 6.0]));
        assert_eq!(s.factors, vec![0.55, 7.14, 2.0]);
        let mut out = [0.0f32; 3];
        s.apply(&[1.0, 1.0, -1.0], &mut out);
        assert_eq!(out, [0.55, 7.14, -2.0]);
    }

    #[test]
    fn adaptive_factors_match_the_formula() {
        let mut s = Scaling::new(ScalingMode::Adaptive, vec![1.0, 2.0], 1e-6);
        s.observe(&[0.0, 5.0, 2.0, 5.0, 1.0, 5.0]);
        // dim 0: range 2 -> 1/(2+1e-6); dim 1: constant -> 2/1e-6.
        assert!((s.factors[0] - 1.0 / (2.0 + 1e-6)).abs() < 1e-12);
        assert!((s.factors[1] - 2.0 / 1e-6).abs() < 1e-3);
    }

    #[test]
    fn adaptive_scaling_never_increases_a_distance() {
        let mut r = doie_base::rng::stream(11, "scaling-test");
        let dim = 5;
        let mut s = Scaling::new(ScalingMode::Adaptive, vec![1.0, 0.5, 2.0, 1.0, 3.0], 1e-6);
        let mut history: Vec<f32> = Vec::new();
        let mut prev: Option<Scaling> = None;
        for ep in 0..30 {
            // Episodes drift and widen so that ranges keep changing.
            let spread = 1.0 + ep as f32 * 0.3;
            let pts: Vec<f32> = (0..20 * dim)
                .map(|_| r.gen_range(-spread..spread) + ep as f32 * 0.1)
                .collect();
            history.extend_from_slice(&pts);
            s.observe(&pts);
            if let Some(p) = &prev {
                for f in 0..dim {
                    assert!(s.factors[f] <= p.factors[f], "factor {f} grew");
                }
                for _ in 0..200 {
                    let n = history.len() / dim;
                    let (i, j) = (r.gen_range(0..n), r.gen_range(0..n));
                    let a = &history[i * dim..(i + 1) * dim];
                    let b = &history[j * dim..(j + 1) * dim];
                    assert!(dist(a, b, &s) <= dist(a, b, p) * (1.0 + 1e-12));
                }
            }
            prev = Some(s.clone());
        }
    }

    #[test]
    fn serde_round_trip_with_infinities() {
        let s = Scaling::new(ScalingMode::Adaptive, vec![1.0, 2.0], 1e-6);
        let j = serde_json::to_string(&s).unwrap();
        let back: Scaling = serde_json::from_str(&j).unwrap();
        assert_eq!(back, s);
    }
}
