//! Files of the knownness module: a reader for point files, saving and loading a
//! covering set, and the library side of the `doie knownness` inspection command.
//!
//! # Point files
//!
//! One point per row, numbers separated by commas, an optional header row (a first row
//! whose fields are not all numbers), blank lines ignored. Errors name the row (1-based,
//! as in an editor), the column and the bad value, or the inconsistent column count.
//!
//! # Saved covering set (a run folder)
//!
//! - `covering_set.csv`: header `s0,..,s{n-1},a0,..,a{m-1}`, then one unscaled covering
//!   point per row in insertion order (values written with Rust's shortest round-trip
//!   formatting, so they read back bit for bit);
//! - `knownness.json`: [`SavedKnownness`]: format version, dimensions, kernel, `d0`,
//!   `epsilon`, `min_points`, points observed, and the [`Scaling`] (mode, base factors,
//!   `delta`, observed ranges, current factors `A`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::cover::CoveringSet;
use super::index::IndexKind;
use super::kernel::Kernel;
use super::scaling::Scaling;
use super::Knownness;

/// Name of the covering-point file in a run folder.
pub const COVER_FILE: &str = "covering_set.csv";
/// Name of the settings file in a run folder.
pub const META_FILE: &str = "knownness.json";
/// Version written to [`SavedKnownness::format_version`].
pub const FORMAT_VERSION: u32 = 1;

/// Errors of the knownness files and the inspection command.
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
    /// The warm-up threshold (see [`super::Knownness::warming_up`]).
    pub min_points: u64,
    /// Points observed when saved.
    pub observed: u64,
    /// Covering points in `covering_set.csv`.
    pub covering_points: usize,
    /// The scaling (factors `A` included).
    pub scaling: Scaling,
}

/// Writes `covering_set.csv` and `knownness.json` into `dir` (created if missing).
pub fn save(kn: &Knownness, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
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
    std::fs::write(dir.join(COVER_FILE), s)?;
    let meta = SavedKnownness {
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
    let json = serde_json::to_string_pretty(&meta).map_err(std::io::Error::other)?;
    std::fs::write(dir.join(META_FILE), json)
}

/// Loads what [`save`] wrote from a run folder.
pub fn load(dir: &Path, kind: IndexKind) -> Result<Knownness, KnownnessIoError> {
    let mpath = dir.join(META_FILE);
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
    let cpath = dir.join(COVER_FILE);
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

/// Settings of the inspection command `doie knownness`.
#[derive(Debug, Clone, PartialEq)]
pub struct InspectOptions {
    /// Lengthscale `d0` (> 0).
    pub d0: f64,
    /// Covering radius (>= 0).
    pub epsilon: f64,
    /// Fixed per-dimension factors (None: 1 for every dimension).
    pub scale: Option<Vec<f64>>,
    /// Kernel.
    pub kernel: Kernel,
    /// Backend.
    pub index: IndexKind,
}

/// Where the covering set of an inspection comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum InspectSource {
    /// A DOIE run folder's saved covering set, scaling, kernel and `d0`.
    Run(PathBuf),
    /// A covering set built from a point file, in file order.
    Points(PathBuf, InspectOptions),
}

impl InspectSource {
    /// The source the command-line flags name: a run folder, or points with `d0`
    /// and `epsilon` (and optionally `scale` and the kernel, polynomial by default).
    pub fn from_flags(
        run: Option<PathBuf>,
        points: Option<PathBuf>,
        d0: Option<f64>,
        epsilon: Option<f64>,
        scale: Option<Vec<f64>>,
        kernel: Option<Kernel>,
    ) -> Result<Self, KnownnessIoError> {
        match (run, points, d0, epsilon) {
            (Some(run), None, None, None) if scale.is_none() && kernel.is_none() => {
                Ok(InspectSource::Run(run))
            }
            (Some(_), ..) => Err(KnownnessIoError::Invalid(
                "--points, --d0, --epsilon, --scale and --kernel cannot be combined with --run: the run's saved settings apply".into(),
            )),
            (None, Some(p), Some(d0), Some(e)) => {
                Ok(Self::points(p, d0, e, scale, kernel.unwrap_or_default()))
            }
            _ => Err(KnownnessIoError::Invalid(
                "give --run DIR, or --points FILE with --d0 and --epsilon".into(),
            )),
        }
    }

    /// A covering set built from a point file with these settings (automatic index).
    pub fn points(
        path: PathBuf,
        d0: f64,
        epsilon: f64,
        scale: Option<Vec<f64>>,
        kernel: Kernel,
    ) -> Self {
        let index = IndexKind::Auto;
        InspectSource::Points(
            path,
            InspectOptions {
                d0,
                epsilon,
                scale,
                kernel,
                index,
            },
        )
    }
}

/// The inspection command: the knownness of every query as CSV text,
/// `query,distance,knownness`.
pub fn inspect_to_csv(source: &InspectSource, queries: &Path) -> Result<String, KnownnessIoError> {
    let points = match source {
        InspectSource::Run(dir) => dir.join(COVER_FILE),
        InspectSource::Points(p, _) => p.clone(),
    };
    fits_in_memory(&[&points, queries])?;
    let queries = read_points(queries)?;
    let results = match source {
        InspectSource::Run(dir) => inspect_run(dir, &queries)?,
        InspectSource::Points(path, opts) => {
            let points = read_points(path)?;
            index_fits(&points, path)?;
            inspect(&points, &queries, opts)?
        }
    };
    let mut out = String::from("query,distance,knownness\n");
    for (i, r) in results.iter().enumerate() {
        let _ = writeln!(out, "{i},{},{}", r.distance, r.knownness);
    }
    Ok(out)
}

/// Refuses what would take more memory than this process may (see
/// [`crate::memory::limit`]): `need` bytes for `what`.
fn fits(need: f64, what: String) -> Result<(), KnownnessIoError> {
    match crate::memory::limit() {
        Some(limit) if need > limit.bytes => {
            use crate::memory::show;
            Err(KnownnessIoError::Invalid(format!(
                "{what} needs about {}, more than the {} of {}: give fewer points (e.g. every k-th row)",
                show(need),
                show(limit.bytes),
                limit.what
            )))
        }
        _ => Ok(()),
    }
}

/// Refuses files whose reading would not fit, before any is read: the text, and at
/// most one f32 per two bytes of it ("0,").
fn fits_in_memory(files: &[&Path]) -> Result<(), KnownnessIoError> {
    const PER_BYTE: f64 = 1.0 + 2.0;
    for p in files {
        let bytes = std::fs::metadata(p).map_or(0.0, |m| m.len() as f64);
        fits(
            bytes * PER_BYTE,
            format!("reading {} ({})", p.display(), crate::memory::show(bytes)),
        )?;
    }
    Ok(())
}

/// Refuses a covering set over `points` whose index would not fit (what is read is
/// already counted in the limit, which leaves out what the process maps).
fn index_fits(points: &PointFile, path: &Path) -> Result<(), KnownnessIoError> {
    // The set's points, the index's copies and sketches of them and the buffers that
    // grow while it is built (ten f32 per coordinate at the peak), with per-point
    // bookkeeping.
    let need = points.rows() as f64 * (points.cols as f64 * 4.0 * 10.0 + 16.0);
    fits(
        need,
        format!(
            "the index over the {} points of {}",
            points.rows(),
            path.display()
        ),
    )
}

/// One query's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueryResult {
    /// Approximate distance `max(d_nearest - epsilon, 0)` (scaled).
    pub distance: f32,
    /// Knownness `beta(distance)`.
    pub knownness: f32,
}

fn query_all(kn: &mut Knownness, queries: &PointFile) -> Vec<QueryResult> {
    let mut dist = vec![0.0f32; queries.rows()];
    kn.approx_distances(&queries.values, &mut dist);
    let (k, d0) = (kn.kernel(), kn.d0());
    dist.into_iter()
        .map(|d| QueryResult {
            distance: d,
            knownness: k.eval(d, d0),
        })
        .collect()
}

/// `doie knownness --points P --queries Q`: builds the covering set from the points in
/// file order under fixed scaling (`opts.scale`, default 1 per dimension) and returns
/// per query the approximate distance and the knownness. `min_points` does not apply
/// here (the tool reports the kernel of the distance even for tiny point sets).
pub fn inspect(
    points: &PointFile,
    queries: &PointFile,
    opts: &InspectOptions,
) -> Result<Vec<QueryResult>, KnownnessIoError> {
    let dim = points.cols;
    if queries.cols != dim {
        return Err(KnownnessIoError::Dimension(format!(
            "the points have {dim} columns but the queries have {}",
            queries.cols
        )));
    }
    // Used as 32-bit floats: a value they make 0, infinite or subnormal is refused.
    let usable = |x: f64| (x as f32).is_normal();
    let num = |x: f64| {
        if x != 0.0 && (x.abs() >= 1e15 || x.abs() < 1e-4) {
            format!("{x:e}")
        } else {
            format!("{x}")
        }
    };
    const RANGE: &str = "in [1.2e-38, 3.4e38] (it is used as a 32-bit float)";
    if !(opts.d0 > 0.0 && usable(opts.d0)) {
        return Err(KnownnessIoError::Invalid(format!(
            "--d0 = {} must be a number {RANGE}",
            num(opts.d0)
        )));
    }
    if !(opts.epsilon == 0.0 || (opts.epsilon > 0.0 && usable(opts.epsilon))) {
        return Err(KnownnessIoError::Invalid(format!(
            "--epsilon = {} must be 0 or a number {RANGE}",
            num(opts.epsilon)
        )));
    }
    let scale = match &opts.scale {
        None => vec![1.0; dim],
        Some(s) if s.len() != dim => {
            return Err(KnownnessIoError::Dimension(format!(
                "--scale has {} factors, the points have {dim} columns",
                s.len()
            )))
        }
        Some(s) => {
            if let Some(x) = s.iter().find(|x| !(**x > 0.0 && usable(**x))) {
                return Err(KnownnessIoError::Invalid(format!(
                    "--scale factor {} must be a number {RANGE}",
                    num(*x)
                )));
            }
            s.clone()
        }
    };
    // Distances are summed squares in f32: scaled coordinates beyond this would make
    // them infinite (and the knownness NaN).
    const MAX_SCALED: f64 = 1e18;
    for (c, &a) in scale.iter().enumerate() {
        let largest = [points, queries]
            .iter()
            .flat_map(|t| t.values.iter().skip(c).step_by(dim))
            .fold(0.0f64, |m, &x| m.max(f64::from(x).abs()));
        if largest * a > MAX_SCALED {
            return Err(KnownnessIoError::Invalid(format!(
                "--scale factor {} of column {} times its largest value, {}, is beyond {MAX_SCALED:e}: distances in 32-bit floats would overflow; give a smaller factor",
                num(a),
                c + 1,
                num(largest)
            )));
        }
    }
    let mut cover = CoveringSet::new(opts.epsilon as f32, Scaling::fixed(scale), opts.index);
    cover.add_episode(&points.values);
    let mut kn = Knownness::from_parts(dim, 0, opts.kernel, opts.d0 as f32, 0, cover);
    Ok(query_all(&mut kn, queries))
}

/// `doie knownness --run DIR --queries Q`: loads the covering set a run saved and
/// returns per query the approximate distance and knownness under the saved kernel,
/// `d0` and scaling (`min_points` ignored, as in [`inspect`]).
pub fn inspect_run(dir: &Path, queries: &PointFile) -> Result<Vec<QueryResult>, KnownnessIoError> {
    let mut kn = load(dir, IndexKind::Auto)?;
    let dim = kn.obs_dim() + kn.act_dim();
    if queries.cols != dim {
        return Err(KnownnessIoError::Dimension(format!(
            "the saved covering set has {dim} columns but the queries have {}",
            queries.cols
        )));
    }
    Ok(query_all(&mut kn, queries))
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
    fn inspect_hand_worked() {
        // Points 0 and 1 on a line, eps 0.5: covering set {0} (1 is 1 > 0.5 away, so it
        // joins too: {0, 1}). Query 3 -> nearest 1, d = 2 - 0.5 = 1.5; kernel with
        // d0 = 1.5 -> 0.5. Query 0.25 -> d = max(0.25 - 0.5, 0) = 0 -> 1.
        let pts = p("0\n1\n0.2\n").unwrap();
        let qs = p("3\n0.25\n").unwrap();
        let opts = InspectOptions {
            d0: 1.5,
            epsilon: 0.5,
            scale: Some(vec![1.0]),
            kernel: Kernel::Polynomial,
            index: IndexKind::Auto,
        };
        let r = inspect(&pts, &qs, &opts).unwrap();
        assert!((r[0].distance - 1.5).abs() < 1e-6 && (r[0].knownness - 0.5).abs() < 1e-6);
        assert_eq!((r[1].distance, r[1].knownness), (0.0, 1.0));
        // Scale 2 doubles distances: query 3 -> 2*2 - 0.5 = 3.5.
        let r = inspect(
            &pts,
            &qs,
            &InspectOptions {
                scale: Some(vec![2.0]),
                ..opts.clone()
            },
        )
        .unwrap();
        assert!((r[0].distance - 3.5).abs() < 1e-6);
        let bad = inspect(&pts, &p("1,2\n").unwrap(), &opts).unwrap_err();
        assert!(matches!(bad, KnownnessIoError::Dimension(_)));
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
        save(&kn, dir.path()).unwrap();
        let mut back = load(dir.path(), IndexKind::Auto).unwrap();
        assert_eq!(back.cover().points(), kn.cover().points());
        assert_eq!(back.cover().scaling(), kn.cover().scaling());
        assert_eq!(back.cover().observed(), kn.cover().observed());
        let q: Vec<f32> = (0..300).map(|_| r.gen_range(-3.0..3.0)).collect();
        let (mut o1, mut o2) = (vec![0.0; 100], vec![0.0; 100]);
        kn.knownness_points(&q, &mut o1);
        back.knownness_points(&q, &mut o2);
        assert_eq!(o1, o2);
        let qf = PointFile {
            cols: 3,
            values: q,
            header: None,
        };
        assert_eq!(inspect_run(dir.path(), &qf).unwrap().len(), 100);
        // A corrupted saved state is refused, naming what is wrong.
        let meta = dir.path().join(META_FILE);
        let good = std::fs::read_to_string(&meta).unwrap();
        let mut bad: serde_json::Value = serde_json::from_str(&good).unwrap();
        bad["scaling"]["factors"][0] = serde_json::json!("-1");
        std::fs::write(&meta, bad.to_string()).unwrap();
        let e = load(dir.path(), IndexKind::Auto).unwrap_err().to_string();
        assert!(e.contains("scaling factor -1"), "{e}");
        let mut bad: serde_json::Value = serde_json::from_str(&good).unwrap();
        bad["covering_points"] = serde_json::json!(3);
        std::fs::write(&meta, bad.to_string()).unwrap();
        let e = load(dir.path(), IndexKind::Auto).unwrap_err().to_string();
        assert!(e.contains("covering_points = 3"), "{e}");
        // Non-finite points or queries are an error, not knownness 0.
        let e = parse_points("1,2\nnan,3\n", Path::new("q.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 2, column 1: nan is not finite"), "{e}");
    }
}
