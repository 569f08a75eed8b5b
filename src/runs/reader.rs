//! Reading run folders back typed: [`load_runs`] finds every run under a root and
//! [`load_run`] reads one: its task, method and seed (from `config.toml`), its spec,
//! its metrics rows and, when it finished, its summary.

use std::path::{Path, PathBuf};

use super::layout::VISITED_FILE;
use super::layout::{io_err, RunDirError, CONFIG_FILE, METRICS_FILE, SPEC_FILE, SUMMARY_FILE};
use crate::csv::{self, NumberTable, ReadOptions};
use crate::env::EnvSpec;
use crate::metrics::row::{header as metrics_header, FIXED_COLUMNS, TIME_COLUMNS};
use crate::metrics::{MetricsRow, Summary};

/// One run folder's data.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The folder.
    pub path: PathBuf,
    /// Task name.
    pub task: String,
    /// Method label: the method, prefixed by the base agent unless it is RBFDQN
    /// (`td3-doie`).
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// The task's spec (None for folders written before `spec.json` existed).
    pub spec: Option<EnvSpec>,
    /// The explorer's metrics columns (between the fixed and the timing ones).
    pub explorer_columns: Vec<String>,
    /// The metrics rows, in episode order.
    pub rows: Vec<MetricsRow>,
    /// The summary, when the run finished.
    pub summary: Option<Summary>,
}

impl RunData {
    /// The full metrics header.
    pub fn header(&self) -> Vec<String> {
        metrics_header(&self.explorer_columns)
    }

    /// Whether the metrics have column `name` (with or without its unit).
    pub fn has_column(&self, name: &str) -> bool {
        self.header()
            .iter()
            .any(|h| crate::metrics::row::names_column(h, name))
    }

    /// The values of column `name` per episode (NaN for empty cells), or None when
    /// there is no such column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        if !self.has_column(name) {
            return None;
        }
        Some(
            self.rows
                .iter()
                .map(|r| r.value(&self.explorer_columns, name).unwrap_or(f64::NAN))
                .collect(),
        )
    }

    /// `visited.csv`: one row per visited state, `episode, step, obs_0, ..`.
    pub fn visited(&self) -> Result<NumberTable<f64>, RunDirError> {
        let p = self.path.join(VISITED_FILE);
        let opts = ReadOptions {
            require_rows: false,
            what: "episode,step, then the state",
            ..ReadOptions::default()
        };
        let text = std::fs::read_to_string(&p).map_err(io_err(&p))?;
        csv::parse(csv::complete_lines(&text), &p, &opts).map_err(|e| RunDirError::Format {
            path: p.display().to_string(),
            reason: e.to_string(),
        })
    }
}

/// Every run folder under a root that could be read, and the ones that could not.
#[derive(Debug)]
pub struct Loaded {
    /// The runs, sorted by task, method, seed.
    pub runs: Vec<RunData>,
    /// Folders skipped, each with the reason (naming the file), and the rows left out
    /// of the runs read ([`RunDirError::Dropped`]: a last line cut by a kill, a
    /// second path to one folder).
    pub skipped: Vec<RunDirError>,
}

/// The runs of `runs` that belong to `root` itself, not to a reproduction nested in it:
/// none under a `fig5/`, `scale-*/` or `variant-*/` folder of `root` (`doie reproduce`
/// keeps figure 5's radii and scaled budgets there; `variant-<name>/` holds runs with
/// settings apart from the presets', e.g. a scaling the paper and release disagree on).
pub fn own_runs(root: &Path, runs: Vec<RunData>) -> Vec<RunData> {
    runs.into_iter()
        .filter(|r| {
            let rel = r.path.strip_prefix(root).unwrap_or(&r.path);
            !rel.components().any(|c| {
                let c = c.as_os_str().to_string_lossy();
                is_nested(&c)
            })
        })
        .collect()
}

/// Whether a folder name marks a nested reproduction (see [`own_runs`]).
pub fn is_nested(name: &str) -> bool {
    name == "fig5" || name.starts_with("scale-") || name.starts_with("variant-")
}

/// Finds every run folder (one holding `metrics.csv` and `config.toml`) under `root`,
/// skipping folders set aside by `--force` (`*.replaced-*`) and hidden ones; sorted
/// by task, method, seed. Any folder that cannot be read is an error.
pub fn load_runs(root: &Path) -> Result<Vec<RunData>, RunDirError> {
    let loaded = load_all(root)?;
    let unread = loaded
        .skipped
        .into_iter()
        .find(|e| !matches!(e, RunDirError::Dropped { .. }));
    match unread {
        Some(e) => Err(e),
        None => Ok(loaded.runs),
    }
}

/// [`load_runs`], skipping (and listing) the folders that cannot be read; an error only
/// when the root itself cannot be read.
pub fn load_all(root: &Path) -> Result<Loaded, RunDirError> {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    // Each folder once, however many paths (symlinks, `..`) lead to it.
    let mut seen: std::collections::HashMap<PathBuf, PathBuf> = Default::default();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let real = std::fs::canonicalize(&dir).map_err(io_err(&dir))?;
        if let Some(first) = seen.get(&real) {
            skipped.push(RunDirError::Dropped {
                path: dir.display().to_string(),
                what: format!(
                    "the same folder as {} (another path to it, e.g. a symlink); read once",
                    first.display()
                ),
            });
            continue;
        }
        seen.insert(real, dir.clone());
        let rd = std::fs::read_dir(&dir).map_err(io_err(&dir))?;
        let mut entries: Vec<_> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        entries.sort();
        if dir.join(METRICS_FILE).is_file() && dir.join(CONFIG_FILE).is_file() {
            match load_run(&dir) {
                Ok(r) => {
                    if let Some(note) = cut_last_line(&dir) {
                        skipped.push(note);
                    }
                    out.push(r)
                }
                Err(e) => skipped.push(e),
            }
            continue;
        }
        // Popped last first: pushed in reverse, so folders are read in name order
        // (the first path to a folder is the one kept).
        for p in entries.into_iter().rev() {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            // Folders set aside by `--force` and hidden ones (a copy being written).
            if p.is_dir() && !name.contains(".replaced-") && !name.starts_with('.') {
                stack.push(p);
            }
        }
    }
    out.sort_by(|a, b| (&a.task, &a.method, a.seed).cmp(&(&b.task, &b.method, b.seed)));
    Ok(Loaded { runs: out, skipped })
}

/// The note of a `metrics.csv` whose last line lacks its newline (a run being
/// written, or killed mid-row), which is left out.
fn cut_last_line(dir: &Path) -> Option<RunDirError> {
    let p = dir.join(METRICS_FILE);
    let text = std::fs::read(&p).ok()?;
    if text.is_empty() || text.ends_with(b"\n") {
        return None;
    }
    let line = text.iter().filter(|&&b| b == b'\n').count() + 1;
    Some(RunDirError::Dropped {
        path: p.display().to_string(),
        what: format!(
            "line {line} is left out: it is incomplete (the run is being written, or was stopped mid-row)"
        ),
    })
}

/// Refuses a value a figure would draw (returns, success, exploration, coverage) that
/// is written but not a finite number (`inf`, `NaN`): an empty cell is no value, and
/// is not drawn.
fn check_drawn(text: &str, path: &Path) -> Result<(), RunDirError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let drawn: Vec<usize> = (2..8.min(header.len())).collect();
    for (i, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        for &c in &drawn {
            let cell = cells.get(c).map_or("", |x| x.trim());
            if !cell.is_empty() && !cell.parse::<f64>().is_ok_and(f64::is_finite) {
                return Err(format_err(
                    path,
                    format!(
                        "row {}, column {}: {cell} is not a finite number, and figures and the report would draw or average it; fix or remove the row",
                        i + 2,
                        header[c]
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// [`load_all`], with an error when no run could be read.
pub fn load_nonempty(root: &Path) -> Result<Loaded, RunDirError> {
    let loaded = load_all(root)?;
    if loaded.runs.is_empty() {
        return Err(match loaded.skipped.into_iter().next() {
            Some(e) => e,
            None => RunDirError::NoRuns(root.display().to_string()),
        });
    }
    Ok(loaded)
}

fn format_err(path: &Path, reason: impl std::fmt::Display) -> RunDirError {
    RunDirError::Format {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

/// Reads one run folder.
pub fn load_run(dir: &Path) -> Result<RunData, RunDirError> {
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read_to_string(&p).map_err(io_err(&p))
    };
    let cfg_path = dir.join(CONFIG_FILE);
    let cfg: toml::Table = read(CONFIG_FILE)?
        .parse()
        .map_err(|e| format_err(&cfg_path, format!("not valid TOML: {e}")))?;
    let run = cfg.get("run").and_then(|r| r.as_table());
    let text_key = |k: &str| {
        run.and_then(|r| r.get(k))
            .and_then(|v| v.as_str())
            .map(String::from)
            .ok_or_else(|| format_err(&cfg_path, format!("run.{k} is missing")))
    };
    let task = text_key("task")?;
    // Runs of other base agents are told apart by their label (`td3-doie`).
    let agent = cfg
        .get("agent")
        .and_then(|a| a.get("kind"))
        .and_then(|k| k.as_str())
        .unwrap_or("rbfdqn");
    let method = crate::runs::layout::label(agent, &text_key("method")?);
    let seed = match run.and_then(|r| r.get("seed")) {
        None => return Err(format_err(&cfg_path, "run.seed is missing")),
        Some(v) => v
            .as_integer()
            .and_then(|s| u64::try_from(s).ok())
            .ok_or_else(|| format_err(&cfg_path, format!("run.seed = {v} is not a seed")))?,
    };
    let spec = match read(SPEC_FILE) {
        Ok(t) => Some(serde_json::from_str(&t).map_err(|e| format_err(&dir.join(SPEC_FILE), e))?),
        Err(_) => None,
    };
    let mpath = dir.join(METRICS_FILE);
    let full = read(METRICS_FILE)?;
    let text = csv::complete_lines(&full);
    check_drawn(text, &mpath)?;
    let opts = ReadOptions {
        empty: Some(f64::NAN),
        require_rows: false,
        what: "the metrics columns",
        ..ReadOptions::default()
    };
    let table = csv::parse::<f64>(text, &mpath, &opts).map_err(|e| format_err(&mpath, e))?;
    let header = table
        .header
        .clone()
        .ok_or_else(|| format_err(&mpath, "no header row"))?;
    let rows = table
        .iter_rows()
        .filter(|_| table.rows() > 0)
        .map(|cells| MetricsRow::from_cells(&header, cells))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format_err(&mpath, e))?;
    let explorer_columns = if header.len() >= FIXED_COLUMNS.len() + TIME_COLUMNS.len() {
        header[FIXED_COLUMNS.len()..header.len() - TIME_COLUMNS.len()].to_vec()
    } else {
        return Err(format_err(
            &mpath,
            "header does not have the metrics layout",
        ));
    };
    let summary = match read(SUMMARY_FILE) {
        Ok(t) => {
            Some(serde_json::from_str(&t).map_err(|e| format_err(&dir.join(SUMMARY_FILE), e))?)
        }
        Err(_) => None,
    };
    Ok(RunData {
        path: dir.to_path_buf(),
        task,
        method,
        seed,
        spec,
        explorer_columns,
        rows,
        summary,
    })
}
