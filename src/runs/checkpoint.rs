//! `checkpoint.bin`: the whole state of a run between two episodes, as named sections
//! of bytes (the loop, the agent, the explorer, the replay buffer, the environments),
//! framed in one versioned, checksummed file written atomically.
//!
//! Layout (little-endian): the magic bytes `DOIERUN1`, the format version (`u32`), the
//! episodes done (`u64`), the run's `config.toml` text (length-prefixed), the section
//! count (`u32`), each section's name and bytes (length-prefixed), then the CRC-32 of
//! everything before it (`u32`). What is inside a section is its part's business; this
//! module only frames and guards the bytes.
//!
//! A checkpoint holds no timing, so two runs of the same settings write the same bytes,
//! however often they were interrupted.

use std::fs::{self, File};
use std::io::Write;
use std::path::Path;

use super::layout::{io_err, RunDirError};
use crate::persist::{crc32, Decoder, Encoder};

/// Magic bytes of a run checkpoint.
pub const MAGIC: &[u8; 8] = b"DOIERUN1";
/// This version of the format.
pub const VERSION: u32 = 1;

/// A run's state, as sections of bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Training episodes finished when it was taken.
    pub episode: u64,
    /// The run's `config.toml`, to refuse resuming under other settings.
    pub settings: String,
    sections: Vec<(String, Vec<u8>)>,
}

/// What is wrong with a checkpoint's bytes (each message completes "cannot resume from
/// FILE: ...").
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CheckpointError {
    /// An agent-only file of an older doie.
    #[error("it holds only an agent's parameters (written by an older doie, which checkpointed the agent alone); it cannot be resumed")]
    AgentOnly,
    /// Not a doie checkpoint at all.
    #[error("it is not a doie checkpoint (bad magic bytes)")]
    NotACheckpoint,
    /// Shorter than its header.
    #[error("it is truncated")]
    Truncated,
    /// Another format version.
    #[error("it has format version {0}; this doie reads version {VERSION} (resume it with the doie that wrote it)")]
    Version(u32),
    /// The checksum does not match.
    #[error("it is truncated or corrupted (its checksum does not match)")]
    Checksum,
    /// The framing inside does not parse.
    #[error("{0}")]
    Malformed(String),
    /// A section the reader needs is missing.
    #[error("it has no '{0}' section")]
    NoSection(String),
}

impl Checkpoint {
    /// An empty checkpoint after `episode` episodes of a run with `settings`.
    pub fn new(episode: u64, settings: String) -> Self {
        Checkpoint {
            episode,
            settings,
            sections: Vec::new(),
        }
    }

    /// Adds a section.
    pub fn add(&mut self, name: &str, bytes: Vec<u8>) {
        self.sections.push((name.to_string(), bytes));
    }

    /// The names and sizes of the sections, in order.
    pub fn sections(&self) -> impl Iterator<Item = (&str, usize)> {
        self.sections.iter().map(|(n, b)| (n.as_str(), b.len()))
    }

    /// The bytes of section `name`.
    pub fn section(&self, name: &str) -> Result<&[u8], CheckpointError> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| CheckpointError::NoSection(name.to_string()))
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut e = Encoder::new();
        e.raw(MAGIC);
        e.u32(VERSION);
        e.u64(self.episode);
        e.str(&self.settings);
        e.u32(self.sections.len() as u32);
        for (name, bytes) in &self.sections {
            e.str(name);
            e.bytes(bytes);
        }
        let mut b = e.into_bytes();
        let crc = crc32(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    /// Parses a file's bytes: checks the magic, the version and the checksum first.
    pub fn from_bytes(b: &[u8]) -> Result<Checkpoint, CheckpointError> {
        if b.len() < 8 || &b[..8] != MAGIC {
            let agent_only = b.len() >= 8 && (&b[..8] == b"DOIERBFQ" || &b[..8] == b"DOIETD3_");
            return Err(if agent_only {
                CheckpointError::AgentOnly
            } else {
                CheckpointError::NotACheckpoint
            });
        }
        if b.len() < 16 {
            return Err(CheckpointError::Truncated);
        }
        let version = u32::from_le_bytes(b[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(CheckpointError::Version(version));
        }
        let (body, tail) = b.split_at(b.len() - 4);
        let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
        if crc32(body) != stored {
            return Err(CheckpointError::Checksum);
        }
        let parse = || -> std::io::Result<Checkpoint> {
            let mut d = Decoder::new(&body[12..], "the checkpoint");
            let episode = d.u64()?;
            let settings = d.str()?;
            let n = d.u32()?;
            let mut sections = Vec::new();
            for _ in 0..n {
                let name = d.str()?;
                sections.push((name, d.bytes()?.to_vec()));
            }
            d.finish()?;
            Ok(Checkpoint {
                episode,
                settings,
                sections,
            })
        };
        parse().map_err(|e| CheckpointError::Malformed(e.to_string()))
    }

    /// Reads and checks `path`.
    pub fn read(path: &Path) -> Result<Checkpoint, RunDirError> {
        let b = fs::read(path).map_err(io_err(path))?;
        Checkpoint::from_bytes(&b).map_err(|e| RunDirError::Format {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    }

    /// Writes `path` atomically (see [`write_atomic`]).
    pub fn write(&self, path: &Path) -> Result<(), RunDirError> {
        write_atomic(path, &self.to_bytes())
    }
}

/// Writes `bytes` to `path` so that the file is either the old one or the whole new
/// one, whatever happens: a temporary file next to it, synced to disk, renamed over it,
/// then the folder synced. On failure (a full disk) the temporary file is removed and
/// the old file is untouched; the error names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!("{name}.tmp"));
    let write = || -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    if let Err(e) = write() {
        let _ = fs::remove_file(&tmp);
        return Err(io_err(&tmp)(e));
    }
    fs::rename(&tmp, path).map_err(io_err(path))?;
    if let Some(dir) = path.parent() {
        // The rename is durable once the folder is synced (not possible everywhere).
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut c = Checkpoint::new(7, "[run]\nseed = 3\n".into());
        c.add("loop", vec![1, 2, 3]);
        c.add("agent", (0..=255).collect());
        c
    }

    #[test]
    fn round_trips() {
        let c = sample();
        let back = Checkpoint::from_bytes(&c.to_bytes()).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.section("loop").unwrap(), &[1, 2, 3]);
        assert_eq!(
            back.section("replay").unwrap_err(),
            CheckpointError::NoSection("replay".into())
        );
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_refused() {
        let b = sample().to_bytes();
        for cut in 0..b.len() {
            assert!(Checkpoint::from_bytes(&b[..cut]).is_err(), "cut at {cut}");
        }
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x10;
            let e = Checkpoint::from_bytes(&c).unwrap_err().to_string();
            let why = if i < 8 {
                "magic"
            } else if i < 12 {
                "version"
            } else {
                "checksum"
            };
            assert!(e.contains(why), "byte {i}: {e}");
        }
    }

    #[test]
    fn older_and_foreign_files_are_named() {
        let mut b = sample().to_bytes();
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        let e = Checkpoint::from_bytes(&b).unwrap_err().to_string();
        assert!(e.contains("version 2") && e.contains("version 1"), "{e}");
        let e = Checkpoint::from_bytes(b"DOIERBFQ\x01\0\0\0rest")
            .unwrap_err()
            .to_string();
        assert!(e.contains("only an agent"), "{e}");
        let e = Checkpoint::from_bytes(b"{\"json\": true}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a doie checkpoint"), "{e}");
    }

    #[test]
    fn atomic_write_replaces_whole_files_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("doie-ckpt-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("checkpoint.bin");
        sample().write(&p).unwrap();
        let mut c = sample();
        c.episode = 8;
        c.write(&p).unwrap();
        assert_eq!(Checkpoint::read(&p).unwrap().episode, 8);
        assert!(!dir.join("checkpoint.bin.tmp").exists());
        // A folder that cannot be written: the error names the temporary file.
        let e = write_atomic(&dir.join("missing").join("x.bin"), b"x").unwrap_err();
        assert!(e.to_string().contains("x.bin.tmp"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
