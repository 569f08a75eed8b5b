//! The progress bar of a run: a [`Sink`] that shows the episode, the evaluation score
//! and success, the exploration amount, the coverage, steps per second and the ETA on
//! stderr (nothing when quiet).

use indicatif::{ProgressBar, ProgressStyle};

use crate::metrics::{MetricsRow, Sink};
use crate::replay::Episode;

/// Progress bar sink.
pub struct Progress {
    bar: Option<ProgressBar>,
    start: std::time::Instant,
    /// Steps taken before this session (a resumed run's), left out of steps/s.
    steps_before: usize,
}

impl Progress {
    /// A bar over `total` episodes (none when `quiet`).
    pub fn new(total: u64, quiet: bool) -> Self {
        let bar = (!quiet).then(|| {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{bar:30} ep {pos}/{len} {msg} eta {eta}")
                    .expect("valid template"),
            );
            b
        });
        Progress {
            bar,
            start: std::time::Instant::now(),
            steps_before: 0,
        }
    }

    /// A resumed run: `episodes` and `steps` were done in earlier sessions.
    pub fn resuming(mut self, episodes: usize, steps: usize) -> Self {
        self.steps_before = steps;
        if let Some(b) = &self.bar {
            b.set_position(episodes as u64);
            b.reset_eta();
        }
        self
    }

    /// Ends the bar.
    pub fn done(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

impl Sink for Progress {
    fn episode(&mut self, row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        if let Some(b) = &self.bar {
            let steps = row.env_steps.saturating_sub(self.steps_before);
            let sps = steps as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            let cov = row
                .coverage
                .map(|c| format!(" cov {c}"))
                .unwrap_or_default();
            b.set_message(format!(
                "eval {:.3} succ {:.2} expl {}{cov} {:.0} steps/s",
                row.eval_return, row.eval_success, row.exploration, sps
            ));
            b.set_position(row.episode as u64);
        }
        Ok(())
    }
}
