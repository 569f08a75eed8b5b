//! The figures of a set of run folders. Task facts (whether a task has a goal, its
//! floor plan and coverage grid) come from each run's saved spec, never from the task's
//! name.
//!
//! - `<task>_<column>.svg`: mean over seeds with a band of one standard deviation (or
//!   every seed's curve behind the mean, [`PlotOptions::seeds`]), per method, for the
//!   evaluation return, the evaluation success rate (tasks with a goal), the coverage
//!   (tasks on a plane) and the exploration amount;
//! - `<task>_eval_success_cumulative.svg` ([`PlotOptions::cumulative`], tasks with a
//!   goal): the cumulative success, the evaluation success rates summed over episodes;
//! - `<task>_<method>_seed<s>_visitation.svg`: the training states of the first
//!   [`VISITATION_EPISODES`] episodes coloured by episode (paper figure 4), first seed of
//!   each method, tasks on a plane;
//! - `<task>_<method>_seed<s>_knownness.svg`: the knownness of `(x, y, action 0)` over
//!   the floor at the end of a DOIE run (from its saved covering set).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::svg::{Heatmap, LineChart, Scatter, SeedCurve, Segment, Series};
use crate::env::{make_env, EnvSpec, FloorPlan, TaskOptions};
use crate::explore::doie::files as kio;
use crate::explore::knownness::IndexKind;
use crate::report::{cumulative_curve, curve, group, running_sum, smooth};
use crate::runs::RunData;

/// Episodes shown in a visitation map (paper figure 4: the first 1000).
pub const VISITATION_EPISODES: f64 = 1000.0;
/// Cells per side of a knownness map.
pub const KNOWNNESS_MAP_CELLS: usize = 80;

/// Errors drawing figures.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The run folders could not be read.
    #[error(transparent)]
    Runs(#[from] crate::runs::RunDirError),
    /// A smoothing window of 0 episodes.
    #[error(
        "the smoothing window (--smooth) is 0 episodes; it must be at least 1 (1: no smoothing)"
    )]
    Smooth,
    /// A file could not be written or read.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// How to draw.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// Folder for the SVG files (created).
    pub out: PathBuf,
    /// Moving-average window over episodes for return and success curves (1: none).
    pub smooth: usize,
    /// Draw every seed's curve, thin, behind its method's mean (instead of the band).
    pub seeds: bool,
    /// Also draw the cumulative success of tasks with a goal
    /// (`<task>_eval_success_cumulative.svg`, see [`cumulative_chart`]).
    pub cumulative: bool,
}

impl PlotOptions {
    /// Figures into `out`, return and success curves smoothed over `smooth` episodes,
    /// the mean over seeds with a band, no cumulative success.
    pub fn new(out: PathBuf, smooth: usize) -> Self {
        PlotOptions {
            out,
            smooth,
            seeds: false,
            cumulative: false,
        }
    }

    /// The options' style of curves.
    pub fn style(&self) -> CurveStyle {
        CurveStyle {
            smooth: self.smooth,
            seeds: self.seeds,
        }
    }
}

/// How the curves of a chart are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CurveStyle {
    /// Trailing-mean window over episodes for return and success curves (1: none; counts
    /// and cumulative curves are never smoothed).
    pub smooth: usize,
    /// Every seed's curve, thin in its method's colour, behind the mean (and no band).
    pub seeds: bool,
}

impl CurveStyle {
    /// Mean and band, smoothed over `smooth` episodes.
    pub fn smoothed(smooth: usize) -> Self {
        CurveStyle {
            smooth,
            seeds: false,
        }
    }

    /// An error unless the window is at least one episode.
    pub fn check(&self) -> Result<(), PlotError> {
        if self.smooth == 0 {
            return Err(PlotError::Smooth);
        }
        Ok(())
    }
}

/// The spec of a run: saved in its folder, or (older folders) the task's own when it
/// can be built here.
pub fn spec_of(run: &RunData) -> Option<EnvSpec> {
    run.spec.clone().or_else(|| {
        let opts = TaskOptions {
            max_episode_steps: 1,
            frame_skip: 1,
            settle_steps: 0,
        };
        make_env(&run.task, &opts).ok().map(|e| e.spec().clone())
    })
}

/// A floor plan's walls as segments.
pub fn walls(plan: &FloorPlan) -> Vec<Segment> {
    plan.walls
        .iter()
        .map(|w| ((w[0], w[1]), (w[2], w[3])))
        .collect()
}

fn extent(plan: &FloorPlan) -> (f64, f64, f64, f64) {
    let [x0, x1, y0, y1] = plan.extent;
    (x0, x1, y0, y1)
}

/// Writes a figure's SVG and, in builds with the `png` feature, its PNG next to it.
pub fn write(path: PathBuf, svg: String, written: &mut Vec<PathBuf>) -> Result<(), PlotError> {
    std::fs::write(&path, &svg).map_err(|e| file_err(&path, e))?;
    if super::raster::ENABLED {
        let png = path.with_extension("png");
        super::raster::write_png(&svg, &png).map_err(|e| file_err(&png, e))?;
        written.push(png);
    }
    written.push(path);
    Ok(())
}

/// Draws every figure of the runs under `root` into `opts.out`; returns the files
/// written and the folders skipped because they could not be read.
pub fn draw_folder(
    root: &Path,
    opts: &PlotOptions,
) -> Result<(Vec<PathBuf>, Vec<crate::runs::RunDirError>), PlotError> {
    opts.style().check()?;
    let loaded = crate::runs::load_nonempty(root)?;
    Ok((draw_all(&loaded.runs, opts)?, loaded.skipped))
}

/// Draws every figure of `runs` into `opts.out`; returns the files written.
pub fn draw_all(runs: &[RunData], opts: &PlotOptions) -> Result<Vec<PathBuf>, PlotError> {
    opts.style().check()?;
    std::fs::create_dir_all(&opts.out).map_err(|e| file_err(&opts.out, e))?;
    let mut written = Vec::new();
    curves(runs, opts, &mut written)?;
    visitation_maps(runs, &opts.out, &mut written)?;
    knownness_maps(runs, &opts.out, &mut written)?;
    Ok(written)
}

/// The line chart of one task's column, one series per method: the mean over seeds
/// with a band of one standard deviation, or every seed's curve behind the mean
/// (`style.seeds`).
pub fn task_chart(
    runs: &[RunData],
    task: &str,
    column: &str,
    label: &str,
    style: &CurveStyle,
) -> LineChart {
    chart(runs, task, column, label, style, false)
}

/// The cumulative chart of one task's column, as [`task_chart`] of each run's running
/// sum (see [`crate::report::cumulative_curve`]), unsmoothed: of `eval_success`, the
/// cumulative success.
pub fn cumulative_chart(
    runs: &[RunData],
    task: &str,
    column: &str,
    label: &str,
    style: &CurveStyle,
) -> LineChart {
    chart(runs, task, column, label, style, true)
}

fn chart(
    runs: &[RunData],
    task: &str,
    column: &str,
    label: &str,
    style: &CurveStyle,
    cumulative: bool,
) -> LineChart {
    let mut chart = LineChart {
        title: format!("{task}: {label}"),
        x_label: "episode".into(),
        y_label: label.into(),
        series: Vec::new(),
    };
    for ((t, method), rs) in group(runs) {
        if t != task {
            continue;
        }
        let c = if cumulative {
            cumulative_curve(&rs, column)
        } else {
            curve(&rs, column)
        };
        if c.is_empty() {
            continue;
        }
        // Counts and running sums are not smoothed (a trailing mean would lag).
        let w = if cumulative || matches!(column, "coverage" | "exploration") {
            1
        } else {
            style.smooth
        };
        let m = smooth(&c.iter().map(|p| p.mean).collect::<Vec<_>>(), w);
        let sd = smooth(&c.iter().map(|p| p.sd).collect::<Vec<_>>(), w);
        let seeds = if style.seeds {
            rs.iter()
                .filter_map(|r| seed_curve(r, column, cumulative, w))
                .collect()
        } else {
            Vec::new()
        };
        chart.series.push(Series {
            label: format!("{method} (n={})", rs.len()),
            points: c
                .iter()
                .zip(&m)
                .map(|(p, m)| (p.episode as f64, *m))
                .collect(),
            band: if style.seeds {
                Vec::new()
            } else {
                m.iter().zip(&sd).map(|(m, s)| (m - s, m + s)).collect()
            },
            colour: super::svg::method_colour(&method),
            seeds,
        });
    }
    chart
}

/// One run's curve of a column: its values (or their running sum) at the episodes that
/// have one, smoothed over `window` of those; None without any.
fn seed_curve(run: &RunData, column: &str, cumulative: bool, window: usize) -> Option<SeedCurve> {
    let mut values = run.column(column)?;
    if cumulative {
        values = running_sum(&values)?;
    }
    let (episodes, ys): (Vec<f64>, Vec<f64>) = values
        .iter()
        .enumerate()
        .filter(|(_, y)| !y.is_nan())
        .map(|(i, y)| ((i + 1) as f64, *y))
        .unzip();
    if ys.is_empty() {
        return None;
    }
    Some(SeedCurve {
        seed: run.seed,
        points: episodes.into_iter().zip(smooth(&ys, window)).collect(),
    })
}

fn curves(
    runs: &[RunData],
    opts: &PlotOptions,
    written: &mut Vec<PathBuf>,
) -> Result<(), PlotError> {
    let tasks: BTreeSet<&str> = runs.iter().map(|r| r.task.as_str()).collect();
    let style = opts.style();
    for task in tasks {
        let spec = runs.iter().find(|r| r.task == task).and_then(spec_of);
        let goal = spec.as_ref().is_some_and(|s| s.goal_directed);
        let cells = spec
            .as_ref()
            .and_then(|s| s.floor_plan.as_ref())
            .map(|p| p.grid_side);
        let mut columns = vec![("eval_return", "mean evaluation return".to_string())];
        if goal {
            columns.push(("eval_success", "evaluation success rate".into()));
        }
        if let Some(n) = cells {
            columns.push(("coverage", format!("visited cells of {n}x{n}")));
        }
        columns.push(("exploration", "exploration (cover points)".into()));
        let mut charts: Vec<(String, LineChart)> = columns
            .into_iter()
            .map(|(col, label)| (col.to_string(), task_chart(runs, task, col, &label, &style)))
            .collect();
        if goal && opts.cumulative {
            let label = "cumulative success (success rates summed)";
            let c = cumulative_chart(runs, task, "eval_success", label, &style);
            charts.push(("eval_success_cumulative".into(), c));
        }
        for (name, chart) in charts {
            if chart.series.is_empty() {
                continue;
            }
            write(
                opts.out.join(format!("{task}_{name}.svg")),
                chart.to_svg(),
                written,
            )?;
        }
    }
    Ok(())
}

/// The first run of each (task, method) whose task has a floor plan.
fn first_seed_on_a_floor(runs: &[RunData]) -> Vec<(&RunData, FloorPlan)> {
    let mut seen = BTreeSet::new();
    runs.iter()
        .filter_map(|r| spec_of(r)?.floor_plan.map(|p| (r, p)))
        .filter(|(r, _)| seen.insert((r.task.clone(), r.method.clone())))
        .collect()
}

/// The visitation map of one run: its training states of the first
/// [`VISITATION_EPISODES`] episodes coloured by episode.
pub fn visitation_map(run: &RunData, plan: &FloorPlan) -> Result<Scatter, PlotError> {
    let v = run.visited().map_err(|e| file_err(&run.path, e))?;
    let points: Vec<(f64, f64, f64)> = v
        .iter_rows()
        .filter(|c| c.len() >= 4 && c[0] <= VISITATION_EPISODES)
        .map(|c| (c[2], c[3], c[0]))
        .collect();
    let last = points.iter().map(|p| p.2).fold(0.0, f64::max);
    Ok(Scatter {
        title: format!(
            "{} visitation, {} seed {} (episodes 1-{last})",
            run.task, run.method, run.seed
        ),
        points,
        segments: walls(plan),
        extent: extent(plan),
        colour_label: "episode".into(),
    })
}

fn visitation_maps(
    runs: &[RunData],
    out: &Path,
    written: &mut Vec<PathBuf>,
) -> Result<(), PlotError> {
    for (r, plan) in first_seed_on_a_floor(runs) {
        if !r.path.join(crate::runs::VISITED_FILE).is_file() {
            continue;
        }
        let map = visitation_map(r, &plan)?;
        let name = format!("{}_{}_seed{}_visitation.svg", r.task, r.method, r.seed);
        write(out.join(name), map.to_svg(), written)?;
    }
    Ok(())
}

/// The knownness map of a run that saved its covering set: knownness of
/// `(x, y, action 0)` on a [`KNOWNNESS_MAP_CELLS`]-square grid over the floor. None when
/// the saved set is not over a 2-D state.
pub fn knownness_map(run: &RunData, plan: &FloorPlan) -> Result<Option<Heatmap>, PlotError> {
    let mut kn = kio::load(
        &run.path.join(crate::runs::COVER_FILE),
        &run.path.join(crate::runs::META_FILE),
        IndexKind::Auto,
    )
    .map_err(|e| file_err(&run.path, e))?;
    if kn.obs_dim() != 2 {
        return Ok(None);
    }
    let n = KNOWNNESS_MAP_CELLS;
    let (x0, x1, y0, y1) = extent(plan);
    let act = kn.act_dim();
    let mut pts = Vec::with_capacity(n * n * (2 + act));
    for j in 0..n {
        for i in 0..n {
            pts.push((x0 + (i as f64 + 0.5) * (x1 - x0) / n as f64) as f32);
            pts.push((y0 + (j as f64 + 0.5) * (y1 - y0) / n as f64) as f32);
            pts.extend(std::iter::repeat_n(0.0f32, act));
        }
    }
    let mut k = vec![0f32; n * n];
    kn.knownness_points(&pts, &mut k);
    Ok(Some(Heatmap {
        title: format!(
            "{} knownness of (s, a = 0) at the end, {} seed {}",
            run.task, run.method, run.seed
        ),
        n,
        values: k.iter().map(|&v| f64::from(v)).collect(),
        extent: extent(plan),
        segments: walls(plan),
        colour_label: "knownness".into(),
        ..Heatmap::default()
    }))
}

fn knownness_maps(
    runs: &[RunData],
    out: &Path,
    written: &mut Vec<PathBuf>,
) -> Result<(), PlotError> {
    let mut seen = BTreeSet::new();
    for r in runs {
        if !r.path.join(crate::runs::META_FILE).exists() || !seen.insert((&r.task, &r.method)) {
            continue;
        }
        let Some(plan) = spec_of(r).and_then(|s| s.floor_plan) else {
            continue;
        };
        if let Some(map) = knownness_map(r, &plan)? {
            let name = format!("{}_{}_seed{}_knownness.svg", r.task, r.method, r.seed);
            write(out.join(name), map.to_svg(), written)?;
        }
    }
    Ok(())
}
