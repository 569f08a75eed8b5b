//! `results/`: the evidence kept in the repository. [`add`] copies the light files of a
//! finished run folder (its config, spec, metrics and summary, and every k-th visited
//! state) to the place `doie reproduce` would give it under a results root, with an
//! `origin.json` naming the commit and the machine that made it; [`page::page`] renders the
//! tables that `docs/results.md` shows from those runs (the same text `doie report`
//! prints for the root). Checkpoints and covering sets stay out: the folder is read by
//! `report`, `report --claims` and `plot` like any run root, never resumed.

pub mod page;

use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::runs::layout::{CONFIG_FILE, METRICS_FILE, SPEC_FILE, SUMMARY_FILE, VISITED_FILE};
use crate::runs::{load_run, RunDirError};

/// The file beside the light files that says where a run came from.
pub const ORIGIN_FILE: &str = "origin.json";
/// The default results root.
pub const DEFAULT_ROOT: &str = "results";
/// The visited states kept per run by default: enough for a visitation map.
pub const DEFAULT_VISITED_ROWS: usize = 4000;

/// Where a kept run came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Origin {
    /// The commit of the binary that made the run.
    pub commit: String,
    /// The machine it ran on ("unknown" when the run did not record it and none was
    /// given).
    pub machine: String,
    /// Whether the run recorded its commit and machine itself ("run") or they were
    /// given when it was added ("add").
    pub recorded_by: String,
    /// The folder it was copied from, as given.
    pub source: String,
    /// The day it was added (UTC, YYYY-MM-DD).
    pub added: String,
    /// Every `visited_every`-th row of `visited.csv` is kept (the first included).
    pub visited_every: usize,
    /// Rows of the run's own `visited.csv`.
    pub visited_rows: usize,
}

/// How [`add`] copies a run.
#[derive(Debug, Clone)]
pub struct AddOptions {
    /// The results root.
    pub root: PathBuf,
    /// At most about this many visited states are kept.
    pub visited_rows: usize,
    /// The commit, for runs that do not record their own.
    pub commit: Option<String>,
    /// The machine, for runs that do not record their own.
    pub machine: Option<String>,
    /// Replace a kept run whose files differ (else refused).
    pub replace: bool,
}

impl Default for AddOptions {
    fn default() -> Self {
        AddOptions {
            root: PathBuf::from(DEFAULT_ROOT),
            visited_rows: DEFAULT_VISITED_ROWS,
            commit: None,
            machine: None,
            replace: false,
        }
    }
}

/// What [`add`] did with a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Added {
    /// Copied to this folder.
    New(PathBuf),
    /// Copied over a differing earlier copy (`--replace`).
    Replaced(PathBuf),
    /// The same files are already there.
    Same(PathBuf),
}

impl Added {
    /// What `doie results add` prints for it.
    pub fn line(&self) -> String {
        match self {
            Added::New(p) => format!("added {}", p.display()),
            Added::Replaced(p) => format!("replaced {}", p.display()),
            Added::Same(p) => format!("already kept: {}", p.display()),
        }
    }
}

/// Errors of the results folder.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// The run folder could not be read.
    #[error(transparent)]
    Run(#[from] RunDirError),
    /// The run has not finished.
    #[error("{0} has not finished (no summary.json): finish it with `doie train --resume {0}`, then add it")]
    Unfinished(String),
    /// The folder's place does not say its task, method and seed.
    #[error("{path} is not laid out as <root>/<task>/<method>/seed<N> for its config ({task}/{method}/seed{seed}); results keep `doie reproduce`'s layout")]
    Layout {
        /// The folder.
        path: String,
        /// Its task.
        task: String,
        /// Its method label.
        method: String,
        /// Its seed.
        seed: u64,
    },
    /// No commit for a run that does not record its own.
    #[error("{0} does not record the commit that made it (runs before doie recorded it, or a binary built outside git): give --commit HASH (and --machine)")]
    NoCommit(String),
    /// The given commit contradicts the run's own.
    #[error("{path} records commit {recorded}, but --commit {given} was given")]
    CommitMismatch {
        /// The folder.
        path: String,
        /// The run's commit.
        recorded: String,
        /// The flag's.
        given: String,
    },
    /// A kept run with other files is already there.
    #[error("{0} already holds this run with other files: pass --replace to put the new one in its place (the old stays in git's history)")]
    Differs(String),
    /// `--visited-rows 0`.
    #[error("--visited-rows must be at least 1 (the visited states kept per run)")]
    NoVisitedRows,
    /// Filesystem error.
    #[error("{path}: {source}")]
    Io {
        /// The path involved.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The rendered page is not the committed one.
    #[error("{0} is not what `doie results page` renders from the results: run `doie results page` and commit it")]
    Stale(String),
    /// The page's report failed.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ResultsError + '_ {
    move |source| ResultsError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The folder under a results root for a run in `dir` of (task, method, seed): the
/// last three components must be `task/method/seed<N>`, and the nested reproduction
/// folders above them (`fig5/eps-<e>`, `scale-<s>`, `variant-<name>`) are kept.
pub fn place(dir: &Path, task: &str, method: &str, seed: u64) -> Option<PathBuf> {
    let names: Vec<String> = dir
        .components()
        .filter_map(|c| match c {
            Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
            _ => None,
        })
        .collect();
    let n = names.len();
    if n < 3
        || names[n - 3] != task
        || names[n - 2] != method
        || names[n - 1] != format!("seed{seed}")
    {
        return None;
    }
    let mut prefix: Vec<&str> = Vec::new();
    let mut i = n - 3;
    while i > 0 {
        let c = names[i - 1].as_str();
        if c.starts_with("eps-") && i >= 2 && names[i - 2] == "fig5" {
            prefix.splice(0..0, ["fig5", c]);
            i -= 2;
        } else if c.starts_with("scale-") || c.starts_with("variant-") {
            prefix.insert(0, c);
            i -= 1;
        } else {
            break;
        }
    }
    let mut out: PathBuf = prefix.iter().collect();
    out.push(task);
    out.push(method);
    out.push(format!("seed{seed}"));
    Some(out)
}

/// Every `every`-th data row of a CSV text (the first included) under its header, and
/// the number of data rows it had. A last line without its newline (a run cut while
/// writing) is not a row.
pub fn thin_csv(text: &str, every: usize) -> (String, usize) {
    let mut lines = text.split_inclusive('\n').filter(|l| l.ends_with('\n'));
    let mut out = String::new();
    if let Some(h) = lines.next() {
        out.push_str(h);
    }
    let mut rows = 0;
    for (i, l) in lines.enumerate() {
        if i % every.max(1) == 0 {
            out.push_str(l);
        }
        rows += 1;
    }
    (out, rows)
}

/// The day of a unix time, UTC, as YYYY-MM-DD (the civil calendar from day counts).
pub fn date(unix_seconds: u64) -> String {
    let z = (unix_seconds / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn today() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    date(now)
}

/// The files of a kept run, by name, as they would be written.
fn light_files(
    dir: &Path,
    data: &crate::runs::RunData,
    opts: &AddOptions,
) -> Result<(Vec<(String, String)>, Origin), ResultsError> {
    let shown = dir.display().to_string();
    let summary = data
        .summary
        .as_ref()
        .ok_or_else(|| ResultsError::Unfinished(shown.clone()))?;
    // A binary built outside git records "unknown": as good as no record.
    let recorded = summary.provenance.clone().filter(|p| p.commit != "unknown");
    if opts.commit.as_deref().is_some_and(|c| c.trim().is_empty()) {
        return Err(ResultsError::NoCommit(shown));
    }
    let (commit, machine, recorded_by) = match (&recorded, &opts.commit) {
        (Some(p), Some(c)) if !p.commit.starts_with(c.as_str()) && !c.starts_with(&p.commit) => {
            return Err(ResultsError::CommitMismatch {
                path: shown,
                recorded: p.commit.clone(),
                given: c.clone(),
            })
        }
        (Some(p), _) => (p.commit.clone(), p.machine.clone(), "run"),
        (None, Some(c)) => (
            c.clone(),
            opts.machine.clone().unwrap_or_else(|| "unknown".into()),
            "add",
        ),
        (None, None) => return Err(ResultsError::NoCommit(shown)),
    };
    let read = |name: &str| -> Result<Option<String>, ResultsError> {
        let p = dir.join(name);
        match std::fs::read_to_string(&p) {
            Ok(t) => Ok(Some(t)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io(&p)(e)),
        }
    };
    let mut files = Vec::new();
    for name in [CONFIG_FILE, SPEC_FILE, METRICS_FILE, SUMMARY_FILE] {
        if let Some(t) = read(name)? {
            files.push((name.to_string(), t));
        }
    }
    let (mut every, mut rows) = (1, 0);
    if let Some(t) = read(VISITED_FILE)? {
        let total = t.lines().count().saturating_sub(1);
        every = total.div_ceil(opts.visited_rows).max(1);
        let (thin, n) = thin_csv(&t, every);
        rows = n;
        files.push((VISITED_FILE.to_string(), thin));
    }
    let origin = Origin {
        commit,
        machine,
        recorded_by: recorded_by.to_string(),
        source: shown,
        added: today(),
        visited_every: every,
        visited_rows: rows,
    };
    Ok((files, origin))
}

/// Copies the finished run in `dir` under `opts.root` (see the module's doc). The same
/// files already there are left as they are; other files are refused unless
/// `opts.replace`. Written to a temporary folder and renamed, so a kept run is whole.
pub fn add(dir: &Path, opts: &AddOptions) -> Result<Added, ResultsError> {
    if opts.visited_rows == 0 {
        return Err(ResultsError::NoVisitedRows);
    }
    let data = load_run(dir)?;
    let (task, method, seed) = (data.task.clone(), data.method.clone(), data.seed);
    let canonical = dir.canonicalize().map_err(io(dir))?;
    let rel = place(&canonical, &task, &method, seed).ok_or_else(|| ResultsError::Layout {
        path: dir.display().to_string(),
        task: task.clone(),
        method: method.clone(),
        seed,
    })?;
    let dest = opts.root.join(&rel);
    let (files, origin) = light_files(dir, &data, opts)?;
    let existed = dest.exists();
    if existed {
        let same = files
            .iter()
            .all(|(name, text)| std::fs::read_to_string(dest.join(name)).is_ok_and(|t| &t == text));
        let count = std::fs::read_dir(&dest).map_or(0, |rd| rd.count());
        if same && count == files.len() + 1 {
            return Ok(Added::Same(dest));
        }
        if !opts.replace {
            return Err(ResultsError::Differs(dest.display().to_string()));
        }
    }
    let parent = dest.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let tmp = parent.join(format!(".seed{seed}.adding-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir(&tmp).map_err(io(&tmp))?;
    for (name, text) in &files {
        let p = tmp.join(name);
        std::fs::write(&p, text).map_err(io(&p))?;
    }
    let o = tmp.join(ORIGIN_FILE);
    let json = serde_json::to_string_pretty(&origin).expect("an origin serialises") + "\n";
    std::fs::write(&o, json).map_err(io(&o))?;
    // The old copy aside, the new one in, then the old one gone: a failure at any
    // step leaves a whole copy in place or beside it (hidden folders are not read).
    let old = parent.join(format!(".seed{seed}.replaced-{}", std::process::id()));
    if existed {
        std::fs::rename(&dest, &old).map_err(io(&dest))?;
    }
    std::fs::rename(&tmp, &dest).map_err(io(&dest))?;
    if existed {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    Ok(if existed {
        Added::Replaced(dest)
    } else {
        Added::New(dest)
    })
}

/// A kept run's origin, if it has one.
pub fn origin(dir: &Path) -> Option<Origin> {
    let text = std::fs::read_to_string(dir.join(ORIGIN_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_place_keeps_the_nested_reproduction_folders() {
        let p = |s: &str| place(Path::new(s), "pointmaze", "doie", 3);
        assert_eq!(
            p("/a/runs/pointmaze/doie/seed3"),
            Some("pointmaze/doie/seed3".into())
        );
        assert_eq!(
            p("/a/rep/fig5/eps-0.01/pointmaze/doie/seed3"),
            Some("fig5/eps-0.01/pointmaze/doie/seed3".into())
        );
        assert_eq!(
            p("rep/scale-0.1/fig5/eps-0/pointmaze/doie/seed3"),
            Some("scale-0.1/fig5/eps-0/pointmaze/doie/seed3".into())
        );
        assert_eq!(
            p("/e/ev/variant-adaptive/pointmaze/doie/seed3"),
            Some("variant-adaptive/pointmaze/doie/seed3".into())
        );
        // An `eps-` folder outside `fig5` is not a reproduction's.
        assert_eq!(
            p("x/eps-0.1/pointmaze/doie/seed3"),
            Some("pointmaze/doie/seed3".into())
        );
        assert_eq!(p("/a/pointmaze/doie/seed4"), None);
        assert_eq!(p("/a/pointmaze/rnd/seed3"), None);
        assert_eq!(p("doie/seed3"), None);
    }

    #[test]
    fn thinning_keeps_every_kth_row_under_the_header() {
        let text = "h\n0\n1\n2\n3\n4\n5\n6\ncut";
        assert_eq!(thin_csv(text, 3), ("h\n0\n3\n6\n".to_string(), 7));
        assert_eq!(thin_csv(text, 1).1, 7);
        assert_eq!(thin_csv("h\n", 5), ("h\n".to_string(), 0));
    }

    #[test]
    fn dates_match_known_days() {
        assert_eq!(date(0), "1970-01-01");
        assert_eq!(date(951_782_400), "2000-02-29");
        assert_eq!(date(1_798_070_400), "2026-12-24");
        assert_eq!(date(4_107_542_399), "2100-02-28");
    }
}
