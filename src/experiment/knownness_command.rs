//! `doie knownness`: the knownness of query points against a covering set built from a
//! point file (in file order, fixed scaling) or against the one a DOIE run saved (its
//! scaling, kernel and `d0`), as CSV `query,distance,knownness`; with the memory checks
//! of what it reads and builds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::explore::doie::files::{load, read_points, KnownnessIoError, PointFile};
use crate::explore::knownness::CoveringSet;
use crate::explore::knownness::Scaling;
use crate::explore::knownness::{IndexKind, Kernel, Knownness};
use crate::runs::{COVER_FILE, META_FILE};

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
    let mut kn = load(&dir.join(COVER_FILE), &dir.join(META_FILE), IndexKind::Auto)?;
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
    use crate::explore::doie::files::parse_points;

    fn p(s: &str) -> Result<PointFile, KnownnessIoError> {
        parse_points(s, Path::new("x.csv"))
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
}
