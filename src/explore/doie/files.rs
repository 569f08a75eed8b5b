//! The DOIE explorer's files: a reader for point files, and saving and loading a
//! covering set (a run folder names the two files: [`crate::runs::COVER_FILE`] and
//! [`crate::runs::META_FILE`]; the `doie knownness` command is
//! `experiment::knownness_command`).
//!
//! # Point files
//!
//! One point per row, numbers separated by commas, an optional header row (a first row
//! whose fields are not all numbers), blank lines ignored. Errors name the row (1-based,
//! as in an editor), the column and the bad value, or the inconsistent column count.
//!
//! # Saved covering set
//!
//! - the points (a run's `covering_set.csv`): header `s0,..,s{n-1},a0,..,a{m-1}`, then one unscaled covering
//!   point per row in insertion order (values written with Rust's shortest round-trip
//!   formatting, so they read back bit for bit);
//! - the settings (a run's `knownness.json`): [`SavedKnownness`]: format version, dimensions, kernel, `d0`,
//!   `epsilon`, `min_points`, points observed, and the [`Scaling`] (mode, base factors,
//!   `delta`, observed ranges, current factors `A`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::explore::knownness::CoveringSet;
use crate::explore::knownness::IndexKind;
use crate::explore::knownness::Kernel;
use crate::explore::knownness::Knownness;
use crate::explore::knownness::Scaling;

/// Version written to [`SavedKnownness::format_version`].
pub const FORMAT_VERSION: u32 = 1;

/// Errors of the knownness files (and of the inspection command built on them).
#[derive(Debug, thiserror::Error)]
pub enum KnownnessIoError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A point file is malformed (a bad number, a wrong column count, no rows).
    #[error(transparent)]
    Csv(#[from] crate::csv::CsvError),
    /// A saved covering set holds a non-finite value.
    #[error("{path}: row {row}, column {col}: {value} is not finite")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based row (line) number.
        row: usize,
        /// 1-based column.
        col: usize,
        /// The value found.
        value: f32,
    },
    /// Points and queries (or saved set and queries) disagree in dimension, or a flag
    /// has the wrong length.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A setting is invalid.
    #[error("{0}")]
    Invalid(String),
    /// `knownness.json` is malformed.
    #[error("{path}: {message}")]
    Meta {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Points read from a file: `rows * cols` values row-major, and the header if any.
pub type PointFile = crate::csv::NumberTable<f32>;

/// Parses point-file text (see the module docs); `path` is only used in messages.
pub fn parse_points(text: &str, path: &Path) -> Result<PointFile, KnownnessIoError> {
    Ok(crate::csv::parse(text, path, &POINTS)?)
}

/// Reads a point file (see the module docs).
pub fn read_points(path: &Path) -> Result<PointFile, KnownnessIoError> {
    Ok(crate::csv::read(path, &POINTS)?)
}

const POINTS: crate::csv::ReadOptions<f32> = crate::csv::ReadOptions {
    empty: None,
    width: None,
    require_rows: true,
    finite: true,
    what: "one point per row, numbers separated by commas",
};

/// The contents of `knownness.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedKnownness {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Kernel name.
    pub kernel: Kernel,
    /// Lengthscale.
    pub d0: f32,
    /// Covering radius.
    pub epsilon: f32,
    /// The warm-up threshold (see [`Knownness::warming_up`]).
    pub min_points: u64,
    /// Points observed when saved.
    pub observed: u64,
    /// Covering points in `covering_set.csv`.
    pub covering_points: usize,
    /// The scaling (factors `A` included).
    pub scaling: Scaling,
}

/// Writes the covering points to `cover` and the settings to `meta` (their folders
/// created if missing).
pub fn save(kn: &Knownness, cover: &Path, meta: &Path) -> std::io::Result<()> {
    for p in [cover, meta] {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d)?;
        }
    }
    let c = kn.cover();
    let (o, a) = (kn.obs_dim(), kn.act_dim());
    let mut s = String::new();
    let names: Vec<String> = (0..o)
        .map(|i| format!("s{i}"))
        .chain((0..a).map(|i| format!("a{i}")))
        .collect();
    s.push_str(&names.join(","));
    s.push('\n');
    if c.dim() > 0 {
        for p in c.points().chunks_exact(c.dim()) {
            for (i, v) in p.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                let _ = write!(s, "{v}");
            }
            s.push('\n');
        }
    }
    std::fs::write(cover, s)?;
    let saved = SavedKnownness {
        format_version: FORMAT_VERSION,
        obs_dim: o,
        act_dim: a,
        kernel: kn.kernel(),
        d0: kn.d0(),
        epsilon: c.epsilon(),
        min_points: kn.min_points(),
        observed: c.observed(),
        covering_points: c.len(),
        scaling: c.scaling().clone(),
    };
    let json = serde_json::to_string_pretty(&saved).map_err(std::io::Error::other)?;
    std::fs::write(meta, json)
}

/// Loads what [`save`] wrote from a run folder.
pub fn load(cover: &Path, meta: &Path, kind: IndexKind) -> Result<Knownness, KnownnessIoError> {
    let mpath = meta.to_path_buf();
    let text = std::fs::read_to_string(&mpath).map_err(|source| KnownnessIoError::Io {
        path: mpath.clone(),
        source,
    })?;
    let meta_err = |message: String| KnownnessIoError::Meta {
        path: mpath.clone(),
        message,
    };
    let meta: SavedKnownness = serde_json::from_str(&text).map_err(|e| meta_err(e.to_string()))?;
    if meta.format_version != FORMAT_VERSION {
        return Err(meta_err(format!(
            "format_version {} is not supported (expected {FORMAT_VERSION})",
            meta.format_version
        )));
    }
    let kernel = meta.kernel;
    let dim = meta.obs_dim + meta.act_dim;
    let s = &meta.scaling;
    if s.base.len() != dim || s.factors.len() != dim || s.min.len() != dim || s.max.len() != dim {
        return Err(meta_err(format!(
            "scaling has {} factors, expected obs_dim + act_dim = {dim}",
            s.factors.len()
        )));
    }
    if !(meta.d0.is_finite() && meta.d0 > 0.0 && meta.epsilon.is_finite() && meta.epsilon >= 0.0) {
        return Err(meta_err(format!(
            "d0 = {} must be > 0 and epsilon = {} >= 0",
            meta.d0, meta.epsilon
        )));
    }
    if let Some(f) = s
        .factors
        .iter()
        .chain(&s.base)
        .find(|f| !(f.is_finite() && **f > 0.0))
    {
        return Err(meta_err(format!(
            "scaling factor {f} is not a finite number > 0 (factors {:?})",
            s.factors
        )));
    }
    let cpath = cover.to_path_buf();
    let mut points = crate::csv::read(
        &cpath,
        &crate::csv::ReadOptions {
            require_rows: false,
            ..POINTS
        },
    )?;
    if points.values.is_empty() {
        points.cols = dim;
    }
    if points.cols != dim {
        return Err(KnownnessIoError::Dimension(format!(
            "{} has {} columns, {} says obs_dim + act_dim = {dim}",
            cpath.display(),
            points.cols,
            mpath.display()
        )));
    }
    if let Some(i) = points.values.iter().position(|v| !v.is_finite()) {
        return Err(KnownnessIoError::NonFinite {
            path: cpath,
            row: i / dim + 2,
            col: i % dim + 1,
            value: points.values[i],
        });
    }
    if points.rows() != meta.covering_points {
        return Err(meta_err(format!(
            "covering_points = {} but {} holds {} points",
            meta.covering_points,
            cpath.display(),
            points.rows()
        )));
    }
    let cover = CoveringSet::restore(
        meta.epsilon,
        meta.scaling.clone(),
        kind,
        points.values,
        meta.observed,
    );
    Ok(Knownness::from_parts(
        meta.obs_dim,
        meta.act_dim,
        kernel,
        meta.d0,
        meta.min_points,
        cover,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::knownness::DoieConfig;

    fn p(s: &str) -> Result<PointFile, KnownnessIoError> {
        parse_points(s, Path::new("x.csv"))
    }

    #[test]
    fn reads_points_with_and_without_header() {
        let a = p("x,y\n1,2\n\n3.5, -4e-1\n").unwrap();
        assert_eq!(a.cols, 2);
        assert_eq!(a.values, vec![1.0, 2.0, 3.5, -0.4]);
        assert_eq!(a.header, Some(vec!["x".into(), "y".into()]));
        let b = p("1,2,3\n4,5,6").unwrap();
        assert_eq!((b.rows(), b.header), (2, None));
    }

    #[test]
    fn errors_name_row_column_and_value() {
        let e = p("x,y\n1,2\n3,abc\n").unwrap_err().to_string();
        assert!(
            e.contains("row 3") && e.contains("column 2") && e.contains("abc"),
            "{e}"
        );
        let e = p("1,2\n3\n").unwrap_err().to_string();
        assert!(e.contains("row 2 has 1 columns, expected 2"), "{e}");
        let e = p("1,zz\n").unwrap_err().to_string();
        assert!(e.contains("row 1") && e.contains("zz"), "{e}");
        assert!(matches!(
            p("a,b\n").unwrap_err(),
            KnownnessIoError::Csv(crate::csv::CsvError::Empty { .. })
        ));
    }

    #[test]
    fn save_load_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = DoieConfig {
            d0: 0.3,
            epsilon: 0.05,
            alpha: 2.0,
            scaling: crate::explore::knownness::ScalingMode::Adaptive,
            ..DoieConfig::default()
        };
        let mut kn = Knownness::new(&cfg, 2, 1).unwrap();
        let mut r = crate::rng::stream(1, "save");
        use rand::Rng;
        let s: Vec<f32> = (0..400).map(|_| r.gen_range(-3.0..3.0)).collect();
        let a: Vec<f32> = (0..200).map(|_| r.gen_range(-1.0..1.0)).collect();
        kn.observe(&s, &a);
        let (cover, meta) = (dir.path().join("points.csv"), dir.path().join("meta.json"));
        save(&kn, &cover, &meta).unwrap();
        let mut back = load(&cover, &meta, IndexKind::Auto).unwrap();
        assert_eq!(back.cover().points(), kn.cover().points());
        assert_eq!(back.cover().scaling(), kn.cover().scaling());
        assert_eq!(back.cover().observed(), kn.cover().observed());
        let q: Vec<f32> = (0..300).map(|_| r.gen_range(-3.0..3.0)).collect();
        let (mut o1, mut o2) = (vec![0.0; 100], vec![0.0; 100]);
        kn.knownness_points(&q, &mut o1);
        back.knownness_points(&q, &mut o2);
        assert_eq!(o1, o2);
        // A corrupted saved state is refused, naming what is wrong.
        let good = std::fs::read_to_string(&meta).unwrap();
        let mut bad: serde_json::Value = serde_json::from_str(&good).unwrap();
        bad["scaling"]["factors"][0] = serde_json::json!("-1");
        std::fs::write(&meta, bad.to_string()).unwrap();
        let e = load(&cover, &meta, IndexKind::Auto)
            .unwrap_err()
            .to_string();
        assert!(e.contains("scaling factor -1"), "{e}");
        let mut bad: serde_json::Value = serde_json::from_str(&good).unwrap();
        bad["covering_points"] = serde_json::json!(3);
        std::fs::write(&meta, bad.to_string()).unwrap();
        let e = load(&cover, &meta, IndexKind::Auto)
            .unwrap_err()
            .to_string();
        assert!(e.contains("covering_points = 3"), "{e}");
        // Non-finite points or queries are an error, not knownness 0.
        let e = parse_points("1,2\nnan,3\n", Path::new("q.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 2, column 1: nan is not finite"), "{e}");
    }
}
