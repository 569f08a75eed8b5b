//! The end-of-run summary (`summary.json`): what a finished run reports, computed from
//! its metrics rows by [`Summary::from_rows`] and read back typed by the run-folder
//! module.

use serde::{Deserialize, Deserializer, Serialize};

use super::row::MetricsRow;
use crate::provenance::Provenance;

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Episodes run.
    pub episodes: usize,
    /// Environment steps.
    pub env_steps: usize,
    /// First training episode that reached the goal.
    pub first_train_success: Option<usize>,
    /// First episode whose evaluation reached the goal.
    pub first_eval_success: Option<usize>,
    /// Mean evaluation return of the last episode.
    pub final_eval_return: Option<f64>,
    /// Mean evaluation return over the last 10% of the evaluated episodes (at least
    /// one).
    pub last10pct_eval_return: Option<f64>,
    /// Evaluation success rate of the last episode.
    pub final_eval_success: Option<f64>,
    /// Exploration amount at the end.
    pub final_exploration: usize,
    /// Coverage at the end (tasks on a plane), in cells of `coverage_cells`.
    pub final_coverage: Option<usize>,
    /// Cells of the coverage grid in all (PointMaze: 40 x 40 = 1600).
    #[serde(default)]
    pub coverage_cells: Option<usize>,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Training environment steps per wall-clock second (whole run).
    pub steps_per_second: f64,
    /// Seconds in updates.
    pub update_seconds: f64,
    /// Number of updates.
    pub updates: usize,
    /// First episode whose loss or mean Q was not finite (with `run.on_divergence =
    /// "warn"`; a stopped run has no summary).
    #[serde(default)]
    pub diverged_at: Option<usize>,
    /// Explorer statistics at the end (NaN written as null).
    #[serde(deserialize_with = "stats_with_nulls")]
    pub explorer: Vec<(String, f64)>,
    /// The commit and the machine that made the run (None in older folders).
    #[serde(default)]
    pub provenance: Option<Provenance>,
}

fn stats_with_nulls<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(String, f64)>, D::Error> {
    let v: Vec<(String, Option<f64>)> = Vec::deserialize(d)?;
    Ok(v.into_iter()
        .map(|(k, x)| (k, x.unwrap_or(f64::NAN)))
        .collect())
}

/// The parts of a summary that the rows do not hold.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFacts {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Cells of the coverage grid, if the task has one.
    pub coverage_cells: Option<usize>,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Number of updates.
    pub updates: usize,
    /// Explorer statistics at the end.
    pub explorer: Vec<(String, f64)>,
    /// First episode whose loss or mean Q was not finite.
    pub diverged_at: Option<usize>,
    /// The commit and the machine that made the run.
    pub provenance: Option<Provenance>,
}

impl Summary {
    /// The summary of a run's rows (in episode order; none is an empty summary).
    pub fn from_rows(facts: RunFacts, rows: &[MetricsRow]) -> Summary {
        let last = rows.last();
        let first = |f: &dyn Fn(&MetricsRow) -> bool| rows.iter().find(|r| f(r)).map(|r| r.episode);
        let evals: Vec<f64> = rows
            .iter()
            .map(|r| r.eval_return)
            .filter(|x| !x.is_nan())
            .collect();
        let tail = (evals.len() / 10).max(1).min(evals.len());
        let env_steps = last.map_or(0, |r| r.env_steps);
        let finite = |x: f64| (!x.is_nan()).then_some(x);
        Summary {
            task: facts.task,
            method: facts.method,
            seed: facts.seed,
            episodes: rows.len(),
            env_steps,
            first_train_success: first(&|r| r.train_success),
            first_eval_success: first(&|r| r.eval_success > 0.0),
            final_eval_return: last.and_then(|r| finite(r.eval_return)),
            last10pct_eval_return: (!evals.is_empty())
                .then(|| evals[evals.len() - tail..].iter().sum::<f64>() / tail as f64),
            final_eval_success: last.and_then(|r| finite(r.eval_success)),
            final_exploration: last.map_or(0, |r| r.exploration),
            final_coverage: last.and_then(|r| r.coverage),
            coverage_cells: facts.coverage_cells,
            wall_seconds: facts.wall_seconds,
            steps_per_second: env_steps as f64 / facts.wall_seconds.max(1e-9),
            update_seconds: rows.iter().map(|r| r.time_updates).sum(),
            updates: facts.updates,
            diverged_at: facts.diverged_at,
            explorer: facts.explorer,
            provenance: facts.provenance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(episode: usize, eval_return: f64, eval_success: f64, train_success: bool) -> MetricsRow {
        MetricsRow {
            episode,
            env_steps: 10 * episode,
            train_return: 0.0,
            train_success,
            eval_return,
            eval_success,
            exploration: episode,
            coverage: Some(2 * episode),
            mean_q: f64::NAN,
            loss: f64::NAN,
            explorer: vec![],
            time_interaction: 0.0,
            time_updates: 0.5,
            time_optimism: 0.0,
            time_eval: 0.0,
        }
    }

    fn facts() -> RunFacts {
        RunFacts {
            task: "t".into(),
            method: "m".into(),
            seed: 3,
            coverage_cells: Some(1600),
            wall_seconds: 4.0,
            updates: 9,
            explorer: vec![("x".into(), f64::NAN)],
            diverged_at: None,
            provenance: None,
        }
    }

    #[test]
    fn summary_of_hand_worked_rows() {
        // 20 episodes; evaluation returns 1..=20 except episode 20 unevaluated; the
        // last 10% of the 19 evaluated ones is max(19 / 10, 1) = 1 value: 19.
        let mut rows: Vec<MetricsRow> = (1..=20)
            .map(|e| row(e, e as f64, if e >= 7 { 1.0 } else { 0.0 }, e == 5))
            .collect();
        rows[19].eval_return = f64::NAN;
        rows[19].eval_success = f64::NAN;
        let s = Summary::from_rows(facts(), &rows);
        assert_eq!(s.episodes, 20);
        assert_eq!(s.env_steps, 200);
        assert_eq!(s.first_train_success, Some(5));
        assert_eq!(s.first_eval_success, Some(7));
        assert_eq!(s.final_eval_return, None);
        assert_eq!(s.last10pct_eval_return, Some(19.0));
        assert_eq!(s.final_coverage, Some(40));
        assert_eq!(s.update_seconds, 10.0);
        assert_eq!(s.steps_per_second, 50.0);
        // 30 evaluated episodes: the last 3 (28, 29, 30) average to 29.
        let rows: Vec<MetricsRow> = (1..=30).map(|e| row(e, e as f64, 0.0, false)).collect();
        let s = Summary::from_rows(facts(), &rows);
        assert_eq!(s.last10pct_eval_return, Some(29.0));
        assert_eq!(s.first_eval_success, None);
        // NaN explorer stats survive the JSON round trip (as null).
        let text = serde_json::to_string(&s).unwrap();
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert!(back.explorer[0].1.is_nan());
        assert_eq!(back.last10pct_eval_return, s.last10pct_eval_return);
    }
}
