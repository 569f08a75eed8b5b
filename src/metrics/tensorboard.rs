//! Live curves for TensorBoard (`run.tensorboard`): a [`Sink`] that writes one scalar
//! per metrics column and episode into a TensorBoard event file, without a TensorFlow
//! or protobuf dependency.
//!
//! The file is `tensorboard/events.out.tfevents.<unix time>.<hostname>` in the run
//! folder: TFRecord framing (length as u64 little-endian, masked CRC32C of the length,
//! the data, masked CRC32C of the data), each record a protobuf `Event` (field 1
//! `wall_time` double, 2 `step` int64, 3 `file_version` string in the first record,
//! 5 `summary`) whose `Summary` holds one `Value` (1 `tag` string, 2 `simple_value`
//! float) per column. The tag is the column's name without its unit (`eval_return`),
//! the step the episode; empty cells are left out. Each start (a resumed run's too)
//! opens a new file; TensorBoard reads every file of the folder as one run.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{MetricsRow, Sink};
use crate::replay::Episode;

/// The folder of a run's event files.
pub const TENSORBOARD_DIR: &str = "tensorboard";

/// The `file_version` of the first record.
const FILE_VERSION: &str = "brain.Event:2";

/// The CRC32C (Castagnoli) table, reflected polynomial 0x82F63B78.
const CRC_TABLE: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0x82F6_3B78
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC32C of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    !data.iter().fold(!0u32, |c, &b| {
        CRC_TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8)
    })
}

/// The masked CRC32C TFRecord stores (so that CRCs of data holding CRCs stay strong).
pub fn masked_crc32c(data: &[u8]) -> u32 {
    let c = crc32c(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One TFRecord: length, masked CRC of the length, the data, masked CRC of the data.
pub fn tfrecord(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field (wire type 2).
fn bytes_field(out: &mut Vec<u8>, field: u64, data: &[u8]) {
    varint(out, field << 3 | 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// An `Event` with `wall_time`, `step` and either `file_version` or a `Summary` of
/// `(tag, simple_value)` pairs.
pub fn event(
    wall_time: f64,
    step: i64,
    file_version: Option<&str>,
    scalars: &[(&str, f32)],
) -> Vec<u8> {
    let mut e = Vec::new();
    varint(&mut e, 1 << 3 | 1);
    e.extend_from_slice(&wall_time.to_le_bytes());
    varint(&mut e, 2 << 3);
    // int64 as a varint: negative numbers in two's complement, ten bytes.
    varint(&mut e, step as u64);
    if let Some(v) = file_version {
        bytes_field(&mut e, 3, v.as_bytes());
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, x) in scalars {
            let mut value = Vec::new();
            bytes_field(&mut value, 1, tag.as_bytes());
            varint(&mut value, 2 << 3 | 5);
            value.extend_from_slice(&x.to_le_bytes());
            bytes_field(&mut summary, 1, &value);
        }
        bytes_field(&mut e, 5, &summary);
    }
    e
}

/// A metrics column's TensorBoard tag: its name without the unit in brackets.
pub fn tag_of(column: &str) -> &str {
    column.split_once('[').map_or(column, |(name, _)| name)
}

fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// This machine's name for event file names (letters, digits, `-`, `_` and `.` kept).
fn hostname() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_default();
    let name: String = name
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        .collect();
    if name.is_empty() {
        "localhost".into()
    } else {
        name
    }
}

/// The TensorBoard sink of a run: an event file, written and flushed episode by
/// episode.
pub struct TensorBoard {
    path: PathBuf,
    file: BufWriter<File>,
    tags: Vec<String>,
}

impl TensorBoard {
    /// A new event file in `run_dir/tensorboard/` (created) for rows with the metrics
    /// `header`; its first record is the file version. A name already taken (two
    /// starts in one second) gets a counter.
    pub fn create(run_dir: &Path, header: &[String]) -> io::Result<TensorBoard> {
        let dir = run_dir.join(TENSORBOARD_DIR);
        std::fs::create_dir_all(&dir)?;
        let base = format!("events.out.tfevents.{}.{}", now() as u64, hostname());
        let mut k = 0;
        let (path, file) = loop {
            let name = if k == 0 {
                base.clone()
            } else {
                format!("{base}.{k}")
            };
            let path = dir.join(name);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(f) => break (path, f),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => k += 1,
                Err(e) => return Err(e),
            }
        };
        let mut tb = TensorBoard {
            path,
            file: BufWriter::new(file),
            tags: Vec::new(),
        };
        tb.set_header(header);
        tb.file
            .write_all(&tfrecord(&event(now(), 0, Some(FILE_VERSION), &[])))?;
        tb.file.flush()?;
        Ok(tb)
    }

    /// The event file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn set_header(&mut self, header: &[String]) {
        self.tags = header.iter().map(|h| tag_of(h).to_string()).collect();
    }
}

impl Sink for TensorBoard {
    fn start(&mut self, header: &[String]) -> io::Result<()> {
        self.set_header(header);
        Ok(())
    }

    fn episode(&mut self, row: &MetricsRow, _t: &Episode) -> io::Result<()> {
        // The cells as metrics.csv has them, so both hold the same numbers.
        let cells = row.cells();
        let scalars: Vec<(&str, f32)> = self
            .tags
            .iter()
            .zip(&cells)
            .filter_map(|(tag, c)| Some((tag.as_str(), c.parse::<f64>().ok()? as f32)))
            .filter(|(_, x)| !x.is_nan())
            .collect();
        let step = i64::try_from(row.episode).unwrap_or(i64::MAX);
        self.file
            .write_all(&tfrecord(&event(now(), step, None, &scalars)))?;
        self.file.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_has_its_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
        // The mask of the empty string's CRC is the mask's constant.
        assert_eq!(masked_crc32c(b""), 0xa282_ead8);
    }

    #[test]
    fn an_event_is_encoded_field_by_field() {
        let e = event(1.5, 300, None, &[("a", 2.0)]);
        let mut want = vec![0x09];
        want.extend_from_slice(&1.5f64.to_le_bytes());
        // step 300 = 0b10_0101100: varint ac 02.
        want.extend_from_slice(&[0x10, 0xac, 0x02]);
        // summary (field 5) holding one value (field 1): tag "a", simple_value 2.0.
        want.extend_from_slice(&[0x2a, 10, 0x0a, 8, 0x0a, 1, b'a', 0x15]);
        want.extend_from_slice(&2.0f32.to_le_bytes());
        assert_eq!(e, want);
        let v = event(0.0, 0, Some("x"), &[]);
        assert_eq!(&v[9..], &[0x10, 0, 0x1a, 1, b'x']);
        let r = tfrecord(b"abc");
        assert_eq!(&r[..8], &3u64.to_le_bytes());
        assert_eq!(&r[12..15], b"abc");
        assert_eq!(r[15..], masked_crc32c(b"abc").to_le_bytes());
        assert_eq!(tag_of("eval_return[reward]"), "eval_return");
        assert_eq!(tag_of("plain"), "plain");
    }
}
