//! Reading run folders back: [`load_runs`] finds every run under a root, and
//! [`group`] / [`curve`] turn their metrics into per-(task, method) statistics over
//! seeds (mean and standard deviation per episode), which `doie report` prints and
//! `doie plot` draws.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One run folder's data.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The folder.
    pub path: PathBuf,
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// metrics.csv header.
    pub header: Vec<String>,
    /// metrics.csv rows (empty cells are NaN).
    pub rows: Vec<Vec<f64>>,
    /// summary.json, when the run finished.
    pub summary: Option<serde_json::Value>,
}

impl RunData {
    /// Index of the column whose name starts with `name` followed by `[` (or equals it).
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header
            .iter()
            .position(|h| h == name || (h.starts_with(name) && h[name.len()..].starts_with('[')))
    }

    /// The values of a column.
    pub fn values(&self, col: usize) -> Vec<f64> {
        self.rows
            .iter()
            .map(|r| r.get(col).copied().unwrap_or(f64::NAN))
            .collect()
    }
}

/// Errors reading runs.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Filesystem error.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A malformed file.
    #[error("{path}: {reason}")]
    Format {
        /// Path.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// Finds every run folder (one holding `metrics.csv` and `config.toml`) under `root`,
/// skipping folders set aside by `--force` (`*.replaced-*`).
pub fn load_runs(root: &Path) -> Result<Vec<RunData>, ReportError> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let rd = std::fs::read_dir(&dir).map_err(|source| ReportError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let mut entries: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        entries.sort();
        if dir.join("metrics.csv").is_file() && dir.join("config.toml").is_file() {
            out.push(load_run(&dir)?);
            continue;
        }
        for p in entries {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if p.is_dir() && !name.contains(".replaced-") {
                stack.push(p);
            }
        }
    }
    out.sort_by(|a, b| (&a.task, &a.method, a.seed).cmp(&(&b.task, &b.method, b.seed)));
    Ok(out)
}

/// Reads one run folder.
pub fn load_run(dir: &Path) -> Result<RunData, ReportError> {
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read_to_string(&p).map_err(|source| ReportError::Io {
            path: p.display().to_string(),
            source,
        })
    };
    let cfg: toml::Table = read("config.toml")?
        .parse()
        .map_err(|e| ReportError::Format {
            path: dir.join("config.toml").display().to_string(),
            reason: format!("not valid TOML: {e}"),
        })?;
    let get = |k: &str| super::config::get_key(&cfg, k).cloned();
    let task = get("run.task")
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default();
    let method = get("run.method")
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default();
    let seed = get("run.seed").and_then(|v| v.as_integer()).unwrap_or(0) as u64;
    let text = read("metrics.csv")?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| ReportError::Format {
            path: dir.join("metrics.csv").display().to_string(),
            reason: "empty file".into(),
        })?
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok());
    Ok(RunData {
        path: dir.to_path_buf(),
        task,
        method,
        seed,
        header,
        rows,
        summary,
    })
}

/// Runs grouped by (task, method).
pub fn group(runs: &[RunData]) -> BTreeMap<(String, String), Vec<&RunData>> {
    let mut g: BTreeMap<(String, String), Vec<&RunData>> = BTreeMap::new();
    for r in runs {
        g.entry((r.task.clone(), r.method.clone()))
            .or_default()
            .push(r);
    }
    g
}

/// Mean and (population) standard deviation per episode of a column over runs,
/// ignoring NaN cells; runs of different lengths contribute where they have rows.
/// Returns (episode, mean, std, count) per episode.
pub fn curve(runs: &[&RunData], column: &str) -> Vec<(f64, f64, f64, usize)> {
    let n = runs.iter().map(|r| r.rows.len()).max().unwrap_or(0);
    let cols: Vec<Option<usize>> = runs.iter().map(|r| r.column(column)).collect();
    (0..n)
        .filter_map(|i| {
            let xs: Vec<f64> = runs
                .iter()
                .zip(&cols)
                .filter_map(|(r, c)| {
                    r.rows
                        .get(i)
                        .and_then(|row| c.and_then(|c| row.get(c).copied()))
                })
                .filter(|x| !x.is_nan())
                .collect();
            if xs.is_empty() {
                return None;
            }
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len() as f64;
            Some(((i + 1) as f64, m, v.sqrt(), xs.len()))
        })
        .collect()
}

/// Moving average over a window (for noisy learning curves).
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

#[cfg(test)]
mod tests {
    use super::*;

    fn run(rows: Vec<Vec<f64>>) -> RunData {
        RunData {
            path: PathBuf::new(),
            task: "t".into(),
            method: "m".into(),
            seed: 0,
            header: vec!["episode[#]".into(), "eval_return[reward]".into()],
            rows,
            summary: None,
        }
    }

    #[test]
    fn curve_is_mean_and_std_over_runs() {
        let a = run(vec![vec![1.0, 1.0], vec![2.0, 3.0]]);
        let b = run(vec![vec![1.0, 3.0], vec![2.0, f64::NAN], vec![3.0, 5.0]]);
        let c = curve(&[&a, &b], "eval_return");
        assert_eq!(c.len(), 3);
        assert_eq!(c[0], (1.0, 2.0, 1.0, 2));
        assert_eq!(c[1], (2.0, 3.0, 0.0, 1));
        assert_eq!(c[2], (3.0, 5.0, 0.0, 1));
        assert!(
            a.column("eval").is_none(),
            "prefix must be followed by a unit"
        );
    }

    #[test]
    fn smoothing_averages_a_trailing_window() {
        assert_eq!(smooth(&[1.0, 2.0, 3.0, 4.0], 2), vec![1.0, 1.5, 2.5, 3.5]);
    }
}
