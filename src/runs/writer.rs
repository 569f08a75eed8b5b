//! Writing a run folder as the run goes: [`RunDir`] creates it (never over an existing
//! one), takes each episode's row and visited states as a [`Sink`], and writes the
//! checkpoint, and the summary last.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::layout::{io_err, is_finished, RunDirError, CHECKPOINT_FILE, CONFIG_FILE};
use super::layout::{METRICS_FILE, SPEC_FILE, SUMMARY_FILE, VISITED_FILE};
use crate::env::EnvSpec;
use crate::metrics::{MetricsRow, Sink, Summary};
use crate::replay::Episode;

/// An open run folder that writes metrics and visited states as episodes finish.
pub struct RunDir {
    path: PathBuf,
    metrics: BufWriter<File>,
    visited: Option<BufWriter<File>>,
}

impl RunDir {
    /// Creates the folder (refusing an existing one unless `force`, which renames it
    /// aside) and writes `config.toml` and `spec.json`.
    pub fn create(
        path: &Path,
        config_toml: &str,
        spec: &EnvSpec,
        force: bool,
        save_visited: bool,
    ) -> Result<RunDir, RunDirError> {
        if path.exists() {
            let state = if is_finished(path) {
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
        fs::write(path.join(CONFIG_FILE), config_toml).map_err(io_err(path))?;
        let spec_text = serde_json::to_string_pretty(spec).expect("a spec serialises");
        fs::write(path.join(SPEC_FILE), spec_text + "\n").map_err(io_err(path))?;
        let m = path.join(METRICS_FILE);
        let metrics = BufWriter::new(File::create(&m).map_err(io_err(&m))?);
        let visited = if save_visited {
            let v = path.join(VISITED_FILE);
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

    /// Writes `checkpoint.bin` with `write`.
    pub fn write_checkpoint(
        &self,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), RunDirError> {
        let p = self.path.join(CHECKPOINT_FILE);
        let mut f = BufWriter::new(File::create(&p).map_err(io_err(&p))?);
        write(&mut f).map_err(io_err(&p))?;
        f.flush().map_err(io_err(&p))
    }

    /// Writes `summary.json` (marking the run finished) after flushing everything.
    pub fn finish(&mut self, summary: &Summary) -> Result<(), RunDirError> {
        self.metrics.flush().map_err(io_err(&self.path))?;
        if let Some(v) = &mut self.visited {
            v.flush().map_err(io_err(&self.path))?;
        }
        // Written to a temporary file and renamed: a summary is whole or absent.
        let p = self.path.join(SUMMARY_FILE);
        let tmp = self.path.join(format!("{SUMMARY_FILE}.tmp"));
        let text = serde_json::to_string_pretty(summary).expect("a summary serialises");
        fs::write(&tmp, text + "\n").map_err(io_err(&tmp))?;
        fs::rename(&tmp, &p).map_err(io_err(&p))
    }
}

impl Sink for RunDir {
    fn start(&mut self, header: &[String]) -> std::io::Result<()> {
        writeln!(self.metrics, "{}", header.join(","))?;
        self.metrics.flush()?;
        if let Some(v) = &mut self.visited {
            write!(v, "episode,step")?;
            // The dimension is known at the first episode; written then.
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
            // In step with metrics.csv after every episode.
            v.flush()?;
        }
        Ok(())
    }
}
