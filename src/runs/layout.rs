//! The run folder's layout: file names, the folder of a run, whether it finished, and
//! the errors of reading and writing it.

use std::path::{Path, PathBuf};

/// The resolved settings.
pub const CONFIG_FILE: &str = "config.toml";
/// The task's spec.
pub const SPEC_FILE: &str = "spec.json";
/// Per-episode metrics.
pub const METRICS_FILE: &str = "metrics.csv";
/// Visited training states.
pub const VISITED_FILE: &str = "visited.csv";
/// The agent's parameters.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
/// An extension's episode count, recorded while it sets the folder up.
pub const EXTENSION_FILE: &str = "extension.toml";
/// The summary, written last.
pub const SUMMARY_FILE: &str = "summary.json";
/// A DOIE run's covering set: one unscaled point per row.
pub const COVER_FILE: &str = "covering_set.csv";
/// A DOIE run's knownness settings and scaling (with [`COVER_FILE`]).
pub const META_FILE: &str = "knownness.json";

/// The conventional folder of a run: `<out>/<task>/<method>/seed<seed>`.
pub fn run_path(out: &Path, task: &str, method: &str, seed: u64) -> PathBuf {
    out.join(task).join(method).join(format!("seed{seed}"))
}

/// The name runs of `agent` and `method` are filed and reported under: the method,
/// prefixed by the agent when it is neither RBFDQN nor random (`td3-doie`).
pub fn label(agent: &str, method: &str) -> String {
    // DDPG is MEGA's and OMEGA's own agent (the only one they run on).
    if agent == "rbfdqn" || agent == "random" || agent == "ddpg" {
        method.to_string()
    } else {
        format!("{agent}-{method}")
    }
}

/// Whether the run in `dir` finished (its summary exists).
pub fn is_finished(dir: &Path) -> bool {
    dir.join(SUMMARY_FILE).is_file()
}

/// Errors of the run folder.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The folder exists and `force` was not given.
    #[error("run folder {path} already exists ({state}); pass --force to start again (the old folder is kept as {path}.replaced-<time>), or choose another --out")]
    Exists {
        /// The folder.
        path: String,
        /// "finished" or "unfinished".
        state: String,
    },
    /// Another live process writes the folder (it holds the folder's lock).
    #[error("run folder {path} is being written by {holder}; one process writes a run folder at a time: wait for it to end, or stop it (SIGTERM checkpoints it) and resume")]
    Busy {
        /// The folder.
        path: String,
        /// The process that holds the lock.
        holder: String,
    },
    /// Filesystem error.
    #[error("run folder {path}: {source}")]
    Io {
        /// Path involved.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// No run folder under a root.
    #[error("no run folders (with metrics.csv and config.toml) under {0}")]
    NoRuns(String),
    /// Rows left out of a run that was read (report and plot say which, and why).
    #[error("{path}: {what}")]
    Dropped {
        /// The file.
        path: String,
        /// Which rows, and why.
        what: String,
    },
    /// A file of the folder is malformed.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

impl RunDirError {
    /// The log line of a folder a reader left out or of rows it dropped.
    pub fn log_line(&self) -> String {
        match self {
            RunDirError::Dropped { .. } => format!("doie: note: {self}"),
            _ => format!("doie: warning: skipped {self}"),
        }
    }
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.display().to_string(),
        source,
    }
}
