//! Writing a run folder as the run goes: [`RunDir`] creates it (never over an existing
//! one, and only under the folder's [`RunLock`], which it keeps), takes each episode's
//! row and visited states as a [`Sink`], and writes the checkpoint, and the summary
//! last.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::checkpoint::{write_atomic, Checkpoint};
use super::layout::{io_err, is_finished, RunDirError, CHECKPOINT_FILE, CONFIG_FILE};
use super::layout::{METRICS_FILE, SPEC_FILE, SUMMARY_FILE, VISITED_FILE};
use super::lock::RunLock;
use crate::env::EnvSpec;
use crate::metrics::{MetricsRow, Sink, Summary};
use crate::replay::Episode;

/// An open run folder that writes metrics and visited states as episodes finish.
pub struct RunDir {
    path: PathBuf,
    metrics: BufWriter<File>,
    visited: Option<BufWriter<File>>,
    /// Held as long as the folder is open for writing.
    _lock: RunLock,
}

impl RunDir {
    /// Creates the folder (refusing an existing one unless `force`, which renames it
    /// aside) and writes `config.toml` and `spec.json`; `lock` is the folder's lock
    /// (taken first, so a live writer is never moved aside or written over).
    pub fn create(
        lock: RunLock,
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
            _lock: lock,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reopens the folder of an interrupted run to continue after `episodes` episodes:
    /// `metrics.csv` keeps its header and first `episodes` rows and `visited.csv` the
    /// states of those episodes (what a kill after the checkpoint added is cut, so
    /// the files end as an uninterrupted run's would); both then take new rows. `lock`
    /// is the folder's lock, taken before anything was read to continue.
    pub fn reopen(
        lock: RunLock,
        path: &Path,
        episodes: usize,
        save_visited: bool,
    ) -> Result<RunDir, RunDirError> {
        // Both files are checked before either is cut: a refused resume changes nothing.
        let m = path.join(METRICS_FILE);
        let keep_m = kept_prefix(&m, |i, _| i <= episodes, episodes + 1)?;
        let v = path.join(VISITED_FILE);
        let keep_v = if save_visited {
            Some(visited_prefix(&v, episodes)?)
        } else {
            None
        };
        let metrics = BufWriter::new(truncate_for_append(&m, keep_m)?);
        let visited = match keep_v {
            Some(keep) => Some(BufWriter::new(truncate_for_append(&v, keep)?)),
            None => None,
        };
        Ok(RunDir {
            path: path.to_path_buf(),
            metrics,
            visited,
            _lock: lock,
        })
    }

    /// Syncs `metrics.csv` and `visited.csv` to disk (before a checkpoint that counts
    /// their rows is written).
    pub fn sync(&mut self) -> Result<(), RunDirError> {
        self.metrics.flush().map_err(io_err(&self.path))?;
        self.metrics
            .get_ref()
            .sync_data()
            .map_err(io_err(&self.path))?;
        if let Some(v) = &mut self.visited {
            v.flush().map_err(io_err(&self.path))?;
            v.get_ref().sync_data().map_err(io_err(&self.path))?;
        }
        Ok(())
    }

    /// Writes `checkpoint.bin` atomically, after syncing the rows it counts.
    pub fn write_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), RunDirError> {
        self.sync()?;
        checkpoint.write(&self.path.join(CHECKPOINT_FILE))
    }

    /// Writes `summary.json` (marking the run finished) after flushing everything.
    pub fn finish(&mut self, summary: &Summary) -> Result<(), RunDirError> {
        self.metrics.flush().map_err(io_err(&self.path))?;
        if let Some(v) = &mut self.visited {
            v.flush().map_err(io_err(&self.path))?;
        }
        self.sync()?;
        // Written to a temporary file and renamed: a summary is whole or absent.
        let text = serde_json::to_string_pretty(summary).expect("a summary serialises");
        write_atomic(&self.path.join(SUMMARY_FILE), (text + "\n").as_bytes())
    }
}

/// The byte length of the first lines of `path` that `keep(index, line)` accepts (index
/// 0 is the header), stopping at the first refused or incomplete line; fails when fewer
/// than `at_least` lines are kept.
fn kept_prefix(
    path: &Path,
    keep: impl Fn(usize, &str) -> bool,
    at_least: usize,
) -> Result<u64, RunDirError> {
    let text = fs::read(path).map_err(io_err(path))?;
    let (mut end, mut lines) = (0usize, 0usize);
    for (i, line) in text.split_inclusive(|&b| b == b'\n').enumerate() {
        let Some(body) = line.strip_suffix(b"\n") else {
            break;
        };
        if !keep(i, &String::from_utf8_lossy(body)) {
            break;
        }
        end += line.len();
        lines += 1;
    }
    if lines < at_least {
        return Err(RunDirError::Format {
            path: path.display().to_string(),
            reason: format!(
                "holds {} complete lines, the checkpoint counts {at_least} (header included): the file was changed after the checkpoint",
                lines
            ),
        });
    }
    Ok(end as u64)
}

/// The byte length of `visited.csv`'s header and the states of episodes 1 to
/// `episodes` (what a checkpoint after episode `episodes` counts). Every complete
/// line up to there must be a row of the header's numbers, episode by episode, and
/// reach episode `episodes`: a damaged or short file is refused, naming the line,
/// never cut there. What follows (later episodes, a last line cut by a kill) is cut.
fn visited_prefix(path: &Path, episodes: usize) -> Result<u64, RunDirError> {
    let text = fs::read(path).map_err(io_err(path))?;
    let refuse = |reason: String| {
        RunDirError::Format {
        path: path.display().to_string(),
        reason: format!("{reason}; restore the file, or start the run again with --force (the old folder is kept aside)"),
    }
    };
    let mut lines = text.split_inclusive(|&b| b == b'\n');
    let header = match lines.next() {
        Some(h) if h.ends_with(b"\n") && h.starts_with(b"episode,step,") => h,
        _ => {
            return Err(refuse(
                "its first line is not the header `episode,step,obs_0,..`".into(),
            ))
        }
    };
    let columns = header.split(|&b| b == b',').count();
    let (mut end, mut last) = (header.len(), 0usize);
    for (i, line) in lines.enumerate() {
        let Some(body) = line.strip_suffix(b"\n") else {
            break; // a last line cut by a kill: after the checkpoint's rows
        };
        let number = i + 2;
        let row = std::str::from_utf8(body).ok().and_then(|t| {
            let cells: Vec<&str> = t.split(',').collect();
            let ok = cells.len() == columns
                && cells[1].parse::<usize>().is_ok()
                && cells[2..].iter().all(|c| c.parse::<f64>().is_ok());
            cells[0].parse::<usize>().ok().filter(|_| ok)
        });
        let Some(episode) = row else {
            let shown: String = String::from_utf8_lossy(body)
                .chars()
                .take(60)
                .map(|c| if c.is_control() { '?' } else { c })
                .collect();
            return Err(refuse(format!(
                "line {number} is not a row of {columns} numbers (episode,step, then the state): `{shown}`; the file was damaged (e.g. written by two processes)"
            )));
        };
        if episode > episodes {
            break;
        }
        if episode < last || episode > last + 1 {
            return Err(refuse(format!(
                "line {number} holds episode {episode} after episode {last}: the file's rows are out of order"
            )));
        }
        last = episode;
        end += line.len();
    }
    if last < episodes {
        return Err(refuse(format!(
            "it holds the states of episodes 1 to {last} (none when 0), the checkpoint counts {episodes}: the file lost rows after the checkpoint was written"
        )));
    }
    Ok(end as u64)
}

/// Cuts `path` to `len` bytes and opens it to append.
fn truncate_for_append(path: &Path, len: u64) -> Result<File, RunDirError> {
    let f = fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io_err(path))?;
    f.set_len(len).map_err(io_err(path))?;
    Ok(f)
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
