//! One writer per run folder: [`RunLock`] is an exclusive OS file lock (`flock`) on
//! `.<name>.lock` beside the run folder `<name>`, taken before anything of the run is
//! written and held for the writer's life. The OS drops it when the process ends, so a
//! killed writer leaves no stale lock; a second writer is refused, naming the process
//! that holds it (its pid and command line are written in the lock file).
//!
//! The lock file lives beside the folder, not in it, so `--force` (which renames the
//! folder aside) and a fresh run (whose folder does not exist yet) lock the same file.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use super::layout::{io_err, RunDirError};

/// An exclusive lock on a run folder, released when dropped or when the process ends.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    path: PathBuf,
}

/// The lock file of run folder `dir` (symlinks and `..` resolved, so every spelling
/// of one folder names one lock), creating `dir`'s parent folders when `create`.
/// None when `create` is false and the parent does not exist.
fn lock_path(dir: &Path, create: bool) -> Result<Option<PathBuf>, RunDirError> {
    let resolved = match fs::canonicalize(dir) {
        Ok(p) => p,
        Err(_) => {
            let name = dir.file_name().ok_or_else(|| RunDirError::Format {
                path: dir.display().to_string(),
                reason: "a run folder needs a name (not `/`, `.` or `..`)".into(),
            })?;
            let parent = match dir.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if create {
                fs::create_dir_all(&parent).map_err(io_err(&parent))?;
            } else if !parent.is_dir() {
                return Ok(None);
            }
            fs::canonicalize(&parent)
                .map_err(io_err(&parent))?
                .join(name)
        }
    };
    let (Some(parent), Some(name)) = (resolved.parent(), resolved.file_name()) else {
        return Err(RunDirError::Format {
            path: dir.display().to_string(),
            reason: "a run folder cannot be the root folder".into(),
        });
    };
    Ok(Some(
        parent.join(format!(".{}.lock", name.to_string_lossy())),
    ))
}

/// Tries to take the lock of `file` without waiting, exclusive or shared (a probe's:
/// it conflicts with a writer's, and needs only read access where `flock` is emulated
/// with `fcntl`, as on NFS): Ok(true) taken, Ok(false) held by another process.
#[cfg(unix)]
fn try_flock(file: &File, exclusive: bool) -> std::io::Result<bool> {
    use std::os::unix::io::AsRawFd;
    let kind = if exclusive {
        libc::LOCK_EX
    } else {
        libc::LOCK_SH
    };
    loop {
        // SAFETY: flock(2) on a file descriptor this `File` owns.
        if unsafe { libc::flock(file.as_raw_fd(), kind | libc::LOCK_NB) } == 0 {
            return Ok(true);
        }
        let e = std::io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EWOULDBLOCK) => return Ok(false),
            Some(libc::EINTR) => continue,
            _ => return Err(e),
        }
    }
}

/// Off Unix there is no lock: every writer takes it.
#[cfg(not(unix))]
fn try_flock(_file: &File, _exclusive: bool) -> std::io::Result<bool> {
    Ok(true)
}

/// Who holds a lock, from the lock file's text.
fn describe_holder(text: &str) -> String {
    let text = text.trim();
    if text.is_empty() {
        "another process (it has not written its pid yet)".into()
    } else {
        let mut lines = text.lines();
        let pid = lines.next().unwrap_or("").trim();
        match lines.next() {
            Some(cmd) => format!("process {pid} ({})", cmd.trim()),
            None => format!("process {pid}"),
        }
    }
}

/// Tries, 10 ms apart, before a writer is refused (rides out a probe's instant).
const PROBE_WAITS: usize = 20;

impl RunLock {
    /// Takes the lock of run folder `dir` (which need not exist yet; its parent
    /// folders are created), or fails with [`RunDirError::Busy`] naming the process
    /// that holds it.
    pub fn acquire(dir: &Path) -> Result<RunLock, RunDirError> {
        let path = lock_path(dir, true)?.expect("created");
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err(&path))?;
        // A moment's wait: a probe (`holder`) holds the lock shared for an instant.
        let mut taken = false;
        for _ in 0..PROBE_WAITS {
            taken = try_flock(&file, true).map_err(io_err(&path))?;
            if taken {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        if !taken {
            let mut text = String::new();
            let _ = file.read_to_string(&mut text);
            return Err(RunDirError::Busy {
                path: dir.display().to_string(),
                holder: describe_holder(&text),
            });
        }
        // The holder's pid and command line, for the message a second writer gets.
        let args: Vec<String> = std::env::args().collect();
        let record = format!("{}\n{}\n", std::process::id(), args.join(" "));
        let write = |f: &mut File| -> std::io::Result<()> {
            f.set_len(0)?;
            f.rewind()?;
            f.write_all(record.as_bytes())?;
            f.flush()
        };
        write(&mut file).map_err(io_err(&path))?;
        Ok(RunLock { _file: file, path })
    }

    /// Who holds the lock of run folder `dir` now (None when nobody does); creates
    /// nothing. A lock that is free is not kept.
    pub fn holder(dir: &Path) -> Result<Option<String>, RunDirError> {
        let Some(path) = lock_path(dir, false)? else {
            return Ok(None);
        };
        let mut file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io_err(&path)(e)),
        };
        if try_flock(&file, false).map_err(io_err(&path))? {
            return Ok(None);
        }
        let mut text = String::new();
        let _ = file.read_to_string(&mut text);
        Ok(Some(describe_holder(&text)))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn a_second_lock_of_one_folder_is_refused_until_the_first_is_dropped() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("t/m/seed0");
        assert!(RunLock::holder(&dir).unwrap().is_none());
        let a = RunLock::acquire(&dir).unwrap();
        assert!(!dir.exists(), "the lock creates no run folder");
        assert_eq!(
            a.path(),
            tmp.path().canonicalize().unwrap().join("t/m/.seed0.lock")
        );
        // Another spelling of the same folder meets the same lock.
        let other = tmp.path().join("t/m/../m/seed0");
        let e = RunLock::acquire(&other).unwrap_err().to_string();
        let pid = std::process::id().to_string();
        assert!(e.contains(&format!("process {pid}")), "{e}");
        let h = RunLock::holder(&dir).unwrap().unwrap();
        assert!(h.contains(&pid), "{h}");
        drop(a);
        assert!(RunLock::holder(&dir).unwrap().is_none());
        let _b = RunLock::acquire(&dir).unwrap();
    }
}
