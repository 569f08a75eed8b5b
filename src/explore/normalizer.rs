//! Running mean and variance per column, merged batch by batch (Chan et al.'s parallel
//! update, as the release's `RunningMeanStd`): the normaliser of RND's and MPE's
//! prediction errors.

/// Running per-column mean and variance. Starts at mean 0, variance 1 and a count of
/// `1e-4`, as the release does; a batch's variance is the unbiased one (as
/// `torch.var`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunningMeanStd {
    /// Means per column.
    pub mean: Vec<f64>,
    /// Variances per column.
    pub var: Vec<f64>,
    /// Weight of the statistics so far.
    pub count: f64,
}

impl RunningMeanStd {
    /// Writes the statistics for a checkpoint.
    pub fn save_state(&self, out: &mut crate::persist::Encoder) {
        out.f64s(&self.mean);
        out.f64s(&self.var);
        out.f64(self.count);
    }

    /// Restores what [`RunningMeanStd::save_state`] wrote, for the same column count.
    pub fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        let mean = inp.f64s_of("the running means", self.mean.len())?;
        let var = inp.f64s_of("the running variances", self.var.len())?;
        let count = inp.f64()?;
        (self.mean, self.var, self.count) = (mean, var, count);
        Ok(())
    }

    /// Statistics over `cols` columns.
    pub fn new(cols: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; cols],
            var: vec![1.0; cols],
            count: 1e-4,
        }
    }

    /// Merges a batch of `x.len() / cols` rows.
    pub fn update(&mut self, x: &[f32]) {
        let cols = self.mean.len();
        let n = x.len() / cols;
        if n == 0 {
            return;
        }
        for c in 0..cols {
            let col = || x.iter().skip(c).step_by(cols).map(|&v| f64::from(v));
            let bm = col().sum::<f64>() / n as f64;
            let bv = if n > 1 {
                col().map(|v| (v - bm) * (v - bm)).sum::<f64>() / (n - 1) as f64
            } else {
                f64::NAN
            };
            let delta = bm - self.mean[c];
            let tot = self.count + n as f64;
            let m2 = self.var[c] * self.count
                + bv * n as f64
                + delta * delta * self.count * n as f64 / tot;
            self.mean[c] += delta * n as f64 / tot;
            self.var[c] = m2 / tot;
        }
        self.count += n as f64;
    }

    /// `(x - mean) / sqrt(var + 1e-16)` of column `c`.
    pub fn normalize(&self, c: usize, x: f32) -> f32 {
        ((f64::from(x) - self.mean[c]) / (self.var[c] + 1e-16).sqrt()) as f32
    }

    /// `1 / sqrt(var + 1e-16)` of column `c` (the normalisation's slope).
    pub fn inv_std(&self, c: usize) -> f32 {
        (1.0 / (self.var[c] + 1e-16).sqrt()) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_statistics_equal_the_pooled_ones() {
        // Two batches of one column: 1, 2, 3 and 10, 20 (the prior count 1e-4 at mean 0,
        // variance 1 moves the numbers by O(1e-4)). Mean of all five: 7.2.
        let mut r = RunningMeanStd::new(1);
        r.update(&[1.0, 2.0, 3.0]);
        r.update(&[10.0, 20.0]);
        assert!((r.mean[0] - 7.2).abs() < 1e-3, "{:?}", r.mean);
        // Batch variances are unbiased: 1 for the first batch, 50 for the second. After
        // the first merge, mean 2, variance 1, count 3; the second merge has
        // M2 = 1 * 3 + 50 * 2 + (15 - 2)^2 * 3 * 2 / 5 = 3 + 100 + 202.8, over 5.
        let want = (3.0 + 100.0 + 202.8) / 5.0;
        assert!((r.var[0] - want).abs() < 1e-2, "{} vs {want}", r.var[0]);
        assert!((r.normalize(0, 7.2) - 0.0).abs() < 1e-3);
        assert!((f64::from(r.inv_std(0)) - 1.0 / want.sqrt()).abs() < 1e-4);
    }
}
