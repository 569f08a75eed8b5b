//! A Gaussian kernel density estimate over standardised points, as `mrl`'s
//! `RawKernelDensity` fits scikit-learn's `KernelDensity(kernel='gaussian')`: the
//! samples are standardised by their mean and standard deviation (plus 1e-4), and
//! `log p(x) = logsumexp_i(-|x - x_i|^2 / 2h^2) - log N - (d/2) log(2 pi h^2)` at the
//! standardised query (the density of the standardised space, as `mrl` scores it).
//! The tests hold it to numbers scikit-learn computed (`tests/fixtures/kde/`).

/// A fitted Gaussian KDE.
#[derive(Debug, Clone, PartialEq)]
pub struct Kde {
    dim: usize,
    bandwidth: f64,
    mean: Vec<f64>,
    std: Vec<f64>,
    /// The standardised samples, row after row.
    points: Vec<f64>,
}

impl Kde {
    /// Fits the KDE to `samples` (rows of `dim`), standardising them when `standardise`
    /// (mean and population standard deviation plus 1e-4, as `mrl`). `None` without
    /// samples.
    pub fn fit(samples: &[f32], dim: usize, bandwidth: f64, standardise: bool) -> Option<Kde> {
        let n = samples.len() / dim.max(1);
        if n == 0 || dim == 0 {
            return None;
        }
        let (mut mean, mut std) = (vec![0.0; dim], vec![1.0; dim]);
        if standardise {
            for r in samples.chunks_exact(dim) {
                for (m, &x) in mean.iter_mut().zip(r) {
                    *m += f64::from(x);
                }
            }
            mean.iter_mut().for_each(|m| *m /= n as f64);
            let mut var = vec![0.0; dim];
            for r in samples.chunks_exact(dim) {
                for i in 0..dim {
                    var[i] += (f64::from(r[i]) - mean[i]).powi(2);
                }
            }
            for i in 0..dim {
                std[i] = (var[i] / n as f64).sqrt() + 1e-4;
            }
        }
        let mut points = Vec::with_capacity(n * dim);
        for r in samples.chunks_exact(dim) {
            for i in 0..dim {
                points.push((f64::from(r[i]) - mean[i]) / std[i]);
            }
        }
        Some(Kde {
            dim,
            bandwidth,
            mean,
            std,
            points,
        })
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.points.len() / self.dim
    }

    /// Always false: a fitted KDE has samples.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// `x` standardised by the fitted mean and standard deviation.
    pub fn standardise(&self, x: &[f32]) -> Vec<f64> {
        x.iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&v, (m, s))| (f64::from(v) - m) / s)
            .collect()
    }

    /// The log density at a point already standardised (scikit-learn's `score_samples`
    /// of one row).
    pub fn log_density_standardised(&self, z: &[f64]) -> f64 {
        let h2 = self.bandwidth * self.bandwidth;
        let inv = -0.5 / h2;
        // logsumexp over the samples: the largest exponent first.
        let mut e: Vec<f64> = Vec::with_capacity(self.len());
        let mut best = f64::NEG_INFINITY;
        for p in self.points.chunks_exact(self.dim) {
            let d2: f64 = p.iter().zip(z).map(|(a, b)| (a - b) * (a - b)).sum();
            let v = d2 * inv;
            best = best.max(v);
            e.push(v);
        }
        let sum: f64 = e.iter().map(|v| (v - best).exp()).sum();
        let norm = (self.len() as f64).ln()
            + 0.5 * self.dim as f64 * (2.0 * std::f64::consts::PI * h2).ln();
        best + sum.ln() - norm
    }

    /// The log density of raw points (rows of `dim`), standardised first.
    pub fn log_density(&self, x: &[f32], out: &mut [f64]) {
        for (o, r) in out.iter_mut().zip(x.chunks_exact(self.dim)) {
            *o = self.log_density_standardised(&self.standardise(r));
        }
    }

    /// The log density at points standardised with `other`'s mean and deviation
    /// (OMEGA scores the desired goals in the achieved goals' standardisation).
    pub fn log_density_in(&self, other: &Kde, x: &[f32], out: &mut [f64]) {
        for (o, r) in out.iter_mut().zip(x.chunks_exact(self.dim)) {
            *o = self.log_density_standardised(&other.standardise(r));
        }
    }

    /// Writes the fit.
    pub fn save_state(&self, e: &mut crate::persist::Encoder) {
        e.usize(self.dim);
        e.f64(self.bandwidth);
        e.f64s(&self.mean);
        e.f64s(&self.std);
        e.f64s(&self.points);
    }

    /// Reads a fit written by [`Kde::save_state`].
    pub fn load_state(d: &mut crate::persist::Decoder<'_>) -> std::io::Result<Kde> {
        let dim = d.usize()?;
        let bandwidth = d.f64()?;
        let mean = d.f64s_of("the KDE's means", dim)?;
        let std = d.f64s_of("the KDE's deviations", dim)?;
        let points = d.f64s()?;
        if dim == 0 || points.len() % dim != 0 {
            return Err(crate::persist::invalid(
                "the KDE's points do not fit its dimension",
            ));
        }
        Ok(Kde {
            dim,
            bandwidth,
            mean,
            std,
            points,
        })
    }
}

/// Fits raw (already standardised or not) points as scikit-learn would without
/// standardisation, for points given in another KDE's standardised space.
pub fn fit_standardised(points: Vec<f64>, dim: usize, bandwidth: f64) -> Option<Kde> {
    if dim == 0 || points.is_empty() {
        return None;
    }
    Some(Kde {
        dim,
        bandwidth,
        mean: vec![0.0; dim],
        std: vec![1.0; dim],
        points,
    })
}
