//! Summaries over seeds, from run folders read by [`crate::runs`]: runs grouped by
//! (task, method) ([`group`]), per-episode mean and standard deviation of a metrics
//! column ([`curve`]), the per-group table that `doie report` prints ([`summarise`],
//! [`markdown_table`]) and a column sampled every K episodes ([`column_table`]).
//! Standard deviations are population ones (divided by n), over the seeds that have a
//! value.

pub mod claims;

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::runs::{RunData, RunDirError};

/// The text of `doie report` for the runs under `root`: the table, and `column`
/// every `every` episodes when asked for; and the folders skipped because they could
/// not be read.
pub fn report_text(
    root: &std::path::Path,
    column: Option<&str>,
    every: usize,
) -> Result<(String, Vec<RunDirError>), ReportError> {
    let loaded = crate::runs::load_nonempty(root)?;
    // Nested reproductions (figure 5's radii, scaled budgets) get tables of their own:
    // their runs share task and method with the root's but not the budget.
    let mut parts: BTreeMap<Option<String>, Vec<RunData>> = BTreeMap::new();
    for r in loaded.runs {
        parts
            .entry(nested_folder(root, &r.path))
            .or_default()
            .push(r);
    }
    let mut out = String::new();
    for (folder, runs) in &parts {
        if let Some(f) = folder {
            let _ = write!(out, "{}`{f}`:\n\n", if out.is_empty() { "" } else { "\n" });
        }
        out.push_str(&markdown_table(&summarise(runs)));
        if let Some(col) = column {
            let anywhere = parts.values().flatten().any(|r| r.has_column(col));
            if runs.iter().any(|r| r.has_column(col)) || !anywhere {
                out.push_str(&column_table(runs, col, every)?);
            }
        }
    }
    Ok((out, loaded.skipped))
}

/// The nested reproduction a run under `root` belongs to: the folder above its
/// `task/method/seed<N>` when that lies under a `fig5/`, `scale-*/` or `variant-*/`
/// folder of `root` ([`crate::runs::own_runs`]); None for the root's own runs.
pub fn nested_folder(root: &std::path::Path, run: &std::path::Path) -> Option<String> {
    let rel = run.strip_prefix(root).ok()?;
    let above = rel.parent()?.parent()?.parent()?;
    let nested = above
        .components()
        .any(|c| crate::runs::is_nested(&c.as_os_str().to_string_lossy()));
    nested.then(|| above.display().to_string())
}

/// Errors of the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The run folders could not be read.
    #[error(transparent)]
    Runs(#[from] RunDirError),
    /// No run has the column asked for.
    #[error(transparent)]
    Column(#[from] NoSuchColumn),
}

/// Runs grouped by (task, method), each group in seed order.
pub fn group(runs: &[RunData]) -> BTreeMap<(String, String), Vec<&RunData>> {
    let mut g: BTreeMap<(String, String), Vec<&RunData>> = BTreeMap::new();
    for r in runs {
        g.entry((r.task.clone(), r.method.clone()))
            .or_default()
            .push(r);
    }
    g
}

/// Mean and population standard deviation of some numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (divided by n).
    pub sd: f64,
    /// How many numbers.
    pub n: usize,
}

/// Mean and standard deviation of `xs` (None when empty).
pub fn mean_sd(xs: &[f64]) -> Option<MeanSd> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
    Some(MeanSd {
        mean,
        sd: var.sqrt(),
        n,
    })
}

impl std::fmt::Display for MeanSd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.n == 1 {
            write!(f, "{:.3}", self.mean)
        } else {
            write!(f, "{:.3} ± {:.3}", self.mean, self.sd)
        }
    }
}

fn show(m: Option<MeanSd>) -> String {
    m.map(|m| m.to_string()).unwrap_or_else(|| "-".into())
}

/// One point of a curve over seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Episode (from 1).
    pub episode: usize,
    /// Mean over the seeds with a value.
    pub mean: f64,
    /// Standard deviation over them.
    pub sd: f64,
    /// How many seeds had a value.
    pub n: usize,
}

/// Mean and standard deviation per episode of a column over runs, ignoring empty
/// cells; runs of different lengths contribute where they have rows. Episodes where
/// no run has a value are left out.
pub fn curve(runs: &[&RunData], column: &str) -> Vec<CurvePoint> {
    let cols: Vec<Vec<f64>> = runs.iter().filter_map(|r| r.column(column)).collect();
    curve_of(&cols)
}

/// The running sum of `values` over episodes, empty (NaN) cells adding nothing; None
/// when no cell has a value (e.g. a run without evaluation).
pub fn running_sum(values: &[f64]) -> Option<Vec<f64>> {
    if values.iter().all(|x| x.is_nan()) {
        return None;
    }
    let mut total = 0.0;
    Some(
        values
            .iter()
            .map(|x| {
                if !x.is_nan() {
                    total += x;
                }
                total
            })
            .collect(),
    )
}

/// As [`curve`], of each run's [`running_sum`] of the column: e.g. of
/// `eval_success`, the cumulative success (the evaluation success rates summed over
/// episodes: the successful evaluation episodes so far over the evaluation episodes
/// per training episode).
pub fn cumulative_curve(runs: &[&RunData], column: &str) -> Vec<CurvePoint> {
    let cols: Vec<Vec<f64>> = runs
        .iter()
        .filter_map(|r| running_sum(&r.column(column)?))
        .collect();
    curve_of(&cols)
}

/// Mean and standard deviation per index over columns of values (see [`curve`]).
fn curve_of(cols: &[Vec<f64>]) -> Vec<CurvePoint> {
    let n = cols.iter().map(Vec::len).max().unwrap_or(0);
    (0..n)
        .filter_map(|i| {
            let xs: Vec<f64> = cols
                .iter()
                .filter_map(|c| c.get(i).copied())
                .filter(|x| !x.is_nan())
                .collect();
            mean_sd(&xs).map(|m| CurvePoint {
                episode: i + 1,
                mean: m.mean,
                sd: m.sd,
                n: m.n,
            })
        })
        .collect()
}

/// Trailing moving average over `window` points (1 or 0: unchanged).
pub fn smooth(ys: &[f64], window: usize) -> Vec<f64> {
    if window <= 1 {
        return ys.to_vec();
    }
    (0..ys.len())
        .map(|i| {
            let lo = i.saturating_sub(window - 1);
            let s = &ys[lo..=i];
            s.iter().sum::<f64>() / s.len() as f64
        })
        .collect()
}

/// One (task, method) line of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSummary {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Runs (seeds).
    pub seeds: usize,
    /// Runs without a summary (still running, or interrupted).
    pub unfinished: usize,
    /// Episodes of the shortest run.
    pub episodes: usize,
    /// Finished runs whose evaluation reached the goal at least once.
    pub solved: usize,
    /// First successful evaluation episode, per seed.
    pub first_success: Vec<Option<usize>>,
    /// First training episode that reached the goal, per seed.
    pub first_train_success: Vec<Option<usize>>,
    /// Coverage at the end, over finished runs.
    pub final_coverage: Option<MeanSd>,
    /// Mean evaluation return of the last 10% of episodes, over finished runs.
    pub last10pct_return: Option<MeanSd>,
    /// Wall seconds, over finished runs.
    pub wall_seconds: Option<MeanSd>,
}

/// The report's line for each (task, method).
pub fn summarise(runs: &[RunData]) -> Vec<GroupSummary> {
    group(runs)
        .into_iter()
        .map(|((task, method), rs)| {
            let sums: Vec<_> = rs.iter().filter_map(|r| r.summary.as_ref()).collect();
            let over = |f: &dyn Fn(&crate::metrics::Summary) -> Option<f64>| {
                mean_sd(&sums.iter().filter_map(|s| f(s)).collect::<Vec<_>>())
            };
            GroupSummary {
                seeds: rs.len(),
                unfinished: rs.len() - sums.len(),
                episodes: rs.iter().map(|r| r.rows.len()).min().unwrap_or(0),
                solved: sums
                    .iter()
                    .filter(|s| s.first_eval_success.is_some())
                    .count(),
                first_success: rs
                    .iter()
                    .map(|r| r.summary.as_ref().and_then(|s| s.first_eval_success))
                    .collect(),
                first_train_success: rs
                    .iter()
                    .map(|r| r.summary.as_ref().and_then(|s| s.first_train_success))
                    .collect(),
                final_coverage: over(&|s| s.final_coverage.map(|c| c as f64)),
                last10pct_return: over(&|s| s.last10pct_eval_return),
                wall_seconds: over(&|s| Some(s.wall_seconds)),
                task,
                method,
            }
        })
        .collect()
}

/// The report as a Markdown table.
pub fn markdown_table(groups: &[GroupSummary]) -> String {
    let mut out = String::new();
    out.push_str("| task | method | seeds | episodes | solved | first eval success (per seed) | first train success (per seed) | final coverage | last-10% eval return | wall s |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for g in groups {
        let note = if g.unfinished > 0 {
            format!(" ({} unfinished)", g.unfinished)
        } else {
            String::new()
        };
        let per_seed = |v: &[Option<usize>]| {
            v.iter()
                .map(|f| f.map(|e| e.to_string()).unwrap_or_else(|| "-".into()))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            out,
            "| {} | {} | {}{note} | {} | {}/{} | {} | {} | {} | {} | {} |",
            g.task,
            g.method,
            g.seeds,
            g.episodes,
            g.solved,
            g.seeds,
            per_seed(&g.first_success),
            per_seed(&g.first_train_success),
            show(g.final_coverage),
            show(g.last10pct_return),
            show(g.wall_seconds)
        );
    }
    out
}

/// A column that no run of a group has.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no column '{column}' in any run (e.g. {task}/{method}); columns: {columns}")]
pub struct NoSuchColumn {
    /// The column asked for.
    pub column: String,
    /// Task of the group.
    pub task: String,
    /// Method of the group.
    pub method: String,
    /// The columns there are.
    pub columns: String,
}

/// `column` (mean ± sd over seeds, and how many seeds) at every `every`-th episode,
/// one line per group; "-" for a group without the column (an error only when no run
/// has it).
pub fn column_table(runs: &[RunData], column: &str, every: usize) -> Result<String, NoSuchColumn> {
    if let Some(r) = runs
        .first()
        .filter(|_| runs.iter().all(|r| !r.has_column(column)))
    {
        return Err(NoSuchColumn {
            column: column.into(),
            columns: r.header().join(", "),
            task: r.task.clone(),
            method: r.method.clone(),
        });
    }
    let mut out = format!("\n{column} (mean ± sd over seeds) every {every} episodes:\n\n");
    for ((task, method), rs) in group(runs) {
        if rs.iter().all(|r| !r.has_column(column)) {
            let _ = writeln!(out, "- {task} / {method}: -");
            continue;
        }
        let cells: Vec<String> = curve(&rs, column)
            .iter()
            .filter(|p| p.episode.is_multiple_of(every.max(1)))
            .map(|p| format!("{}: {:.3}±{:.3} (n={})", p.episode, p.mean, p.sd, p.n))
            .collect();
        let _ = writeln!(out, "- {task} / {method}: {}", cells.join(", "));
    }
    Ok(out)
}

/// The line `doie train` prints when a run ends: time, speed, final evaluation
/// return, coverage and first success.
pub fn finished_line(s: &crate::metrics::Summary) -> String {
    let ret = s
        .final_eval_return
        .map(|x| format!("{x:.3}"))
        .unwrap_or_else(|| "-".into());
    let cov = match (s.final_coverage, s.coverage_cells) {
        (Some(c), Some(n)) => format!("{c}/{n}"),
        _ => "-".into(),
    };
    let first = s
        .first_eval_success
        .map(|e| format!("episode {e}"))
        .unwrap_or_else(|| "none".into());
    format!(
        "done in {:.1} s ({:.0} steps/s); final eval return {ret}, coverage {cov}, first success {first}",
        s.wall_seconds, s.steps_per_second
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::MetricsRow;

    fn row(episode: usize, eval_return: f64) -> MetricsRow {
        MetricsRow {
            episode,
            env_steps: 0,
            train_return: 0.0,
            train_success: false,
            eval_return,
            eval_success: f64::NAN,
            exploration: 0,
            coverage: None,
            mean_q: f64::NAN,
            loss: f64::NAN,
            explorer: vec![],
            time_interaction: 0.0,
            time_updates: 0.0,
            time_optimism: 0.0,
            time_eval: 0.0,
        }
    }

    fn run(returns: &[f64]) -> RunData {
        RunData {
            path: std::path::PathBuf::new(),
            task: "t".into(),
            method: "m".into(),
            seed: 0,
            spec: None,
            explorer_columns: vec![],
            rows: returns
                .iter()
                .enumerate()
                .map(|(i, &r)| row(i + 1, r))
                .collect(),
            summary: None,
        }
    }

    #[test]
    fn curve_is_mean_and_std_over_runs() {
        let a = run(&[1.0, 3.0]);
        let b = run(&[3.0, f64::NAN, 5.0]);
        let c = curve(&[&a, &b], "eval_return");
        let p = |c: &CurvePoint| (c.episode, c.mean, c.sd, c.n);
        assert_eq!(c.len(), 3);
        assert_eq!(p(&c[0]), (1, 2.0, 1.0, 2));
        assert_eq!(p(&c[1]), (2, 3.0, 0.0, 1));
        assert_eq!(p(&c[2]), (3, 5.0, 0.0, 1));
        assert!(
            a.column("eval").is_none(),
            "prefix must be followed by a unit"
        );
        assert!(curve(&[&a], "nonsense").is_empty());
    }

    #[test]
    fn running_sums_skip_empty_cells() {
        let nan = f64::NAN;
        assert_eq!(
            running_sum(&[nan, 1.0, nan, 0.5]),
            Some(vec![0.0, 1.0, 1.0, 1.5])
        );
        assert_eq!(running_sum(&[nan, nan]), None);
        let a = run(&[1.0, 0.5]);
        let b = run(&[0.0, 1.0, 1.0]);
        let c = cumulative_curve(&[&a, &b], "eval_return");
        let p = |c: &CurvePoint| (c.episode, c.mean, c.sd, c.n);
        assert_eq!(
            c.iter().map(p).collect::<Vec<_>>(),
            [(1, 0.5, 0.5, 2), (2, 1.25, 0.25, 2), (3, 2.0, 0.0, 1)]
        );
    }

    #[test]
    fn smoothing_averages_a_trailing_window() {
        assert_eq!(smooth(&[1.0, 2.0, 3.0, 4.0], 2), vec![1.0, 1.5, 2.5, 3.5]);
        assert_eq!(smooth(&[1.0, 2.0], 0), vec![1.0, 2.0]);
    }

    #[test]
    fn mean_sd_is_the_population_one() {
        let m = mean_sd(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((m.mean, m.n), (2.5, 4));
        assert!((m.sd - 1.25f64.sqrt()).abs() < 1e-15);
        assert_eq!(m.to_string(), "2.500 ± 1.118");
        assert_eq!(mean_sd(&[2.0]).unwrap().to_string(), "2.000");
        assert!(mean_sd(&[]).is_none());
    }
}
