//! The run folder: one per (task, method, seed), holding
//!
//! | file | what |
//! |---|---|
//! | `config.toml` | the resolved settings (re-runnable with `--config`) |
//! | `metrics.csv` | one row per episode, header with units, flushed every episode |
//! | `visited.csv` | every visited training state: `episode,step,obs_0..` |
//! | `summary.json` | written last: its presence marks a finished run |
//! | `checkpoint.bin` | the agent's parameters at the end |
//! | explorer files | e.g. DOIE's covering set and scaling |
//!
//! A folder that exists is never overwritten: without `--force` the run is refused
//! (finished or not); with `--force` the old folder is kept, renamed to
//! `<name>.replaced-<unix seconds>`, so no data is lost.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::replay::Episode;

use super::train::{MetricsRow, Sink, Summary};

/// Errors of the run folder.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The folder exists and `--force` was not given.
    #[error("run folder {path} already exists ({state}); pass --force to start again (the old folder is kept as {path}.replaced-<time>), or choose another --out")]
    Exists {
        /// The folder.
        path: String,
        /// "finished" or "unfinished".
        state: String,
    },
    /// Filesystem error.
    #[error("run folder {path}: {source}")]
    Io {
        /// Path involved.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The conventional folder of a run: `<out>/<task>/<method>/seed<seed>`.
pub fn run_path(out: &Path, task: &str, method: &str, seed: u64) -> PathBuf {
    out.join(task).join(method).join(format!("seed{seed}"))
}

/// An open run folder that writes metrics and visited states as episodes finish.
pub struct RunDir {
    path: PathBuf,
    metrics: BufWriter<File>,
    visited: Option<BufWriter<File>>,
}

impl RunDir {
    /// Creates the folder (refusing an existing one unless `force`, which renames it
    /// aside) and writes `config.toml`.
    pub fn create(
        path: &Path,
        config_toml: &str,
        force: bool,
        save_visited: bool,
    ) -> Result<RunDir, RunDirError> {
        if path.exists() {
            let state = if path.join("summary.json").exists() {
                "finished"
            } else {
                "unfinished"
            };
            if !force {
                return Err(RunDirError::Exists {
                    path: path.display().to_string(),
                    state: state.into(),
                });
            }
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            let mut aside = PathBuf::from(format!("{}.replaced-{secs}", path.display()));
            let mut k = 1;
            while aside.exists() {
                aside = PathBuf::from(format!("{}.replaced-{secs}-{k}", path.display()));
                k += 1;
            }
            fs::rename(path, &aside).map_err(io_err(path))?;
        }
        fs::create_dir_all(path).map_err(io_err(path))?;
        fs::write(path.join("config.toml"), config_toml).map_err(io_err(path))?;
        let m = path.join("metrics.csv");
        let metrics = BufWriter::new(File::create(&m).map_err(io_err(&m))?);
        let visited = if save_visited {
            let v = path.join("visited.csv");
            Some(BufWriter::new(File::create(&v).map_err(io_err(&v))?))
        } else {
            None
        };
        Ok(RunDir {
            path: path.to_path_buf(),
            metrics,
            visited,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `summary.json` (marking the run finished) and flushes everything.
    pub fn finish(&mut self, summary: &Summary) -> Result<(), RunDirError> {
        self.metrics.flush().map_err(io_err(&self.path))?;
        if let Some(v) = &mut self.visited {
            v.flush().map_err(io_err(&self.path))?;
        }
        let p = self.path.join("summary.json");
        let text = serde_json::to_string_pretty(summary).expect("summary serialises");
        fs::write(&p, text + "\n").map_err(io_err(&p))
    }
}

impl Sink for RunDir {
    fn start(&mut self, header: &[String]) -> std::io::Result<()> {
        writeln!(self.metrics, "{}", header.join(","))?;
        self.metrics.flush()?;
        if let Some(v) = &mut self.visited {
            write!(v, "episode,step")?;
            // The dimension is known at the first episode; write it then.
        }
        Ok(())
    }

    fn episode(&mut self, row: &MetricsRow, t: &Episode) -> std::io::Result<()> {
        writeln!(self.metrics, "{}", row.cells().join(","))?;
        self.metrics.flush()?;
        if let Some(v) = &mut self.visited {
            if row.episode == 1 {
                for i in 0..t.obs_dim {
                    write!(v, ",obs_{i}")?;
                }
                writeln!(v)?;
            }
            // Step 0 is the start state, then each next state.
            let n = t.len();
            for step in 0..=n {
                let s = if step == 0 {
                    if n == 0 {
                        continue;
                    }
                    t.state(0)
                } else {
                    t.next_state(step - 1)
                };
                write!(v, "{},{step}", row.episode)?;
                for x in s {
                    write!(v, ",{x}")?;
                }
                writeln!(v)?;
            }
        }
        Ok(())
    }
}
