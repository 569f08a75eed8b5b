//! The paper's figures 2 to 8 from the runs `doie reproduce` made (see
//! `crate::experiment::reproduce`): mean over seeds with a band of one standard
//! deviation, the seed count in each legend entry, method colours the same in every
//! figure ([`super::svg::method_colour`]), returns and success rates smoothed by a
//! trailing mean of [`SMOOTH`] episodes by default (the paper does not state its
//! smoothing), counts unsmoothed. A scaled reproduction's caption goes into every
//! title. [`FigureOptions`] change the smoothing, draw every seed's curve, or the
//! cumulative success in figures 3 and 7.

use std::path::{Path, PathBuf};

use super::figures::{cumulative_chart, task_chart, visitation_map, write, CurveStyle, PlotError};
use super::svg::{grid, LineChart, Series};
use crate::report::claims::{fig5_runs, radius_points, RadiusPoint};
use crate::runs::RunData;

/// A figure of the paper, or the runs its claims rest on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// PointMaze: fraction of the maze explored, every method.
    F2,
    /// PointMaze: success rate, every method.
    F3,
    /// PointMaze: state visitation of three methods over the first 1000 episodes.
    F4,
    /// PointMaze: exploration at episode 500 against the knownness speed-up, per filter
    /// radius epsilon.
    F5,
    /// DeepMind Control Suite: return on four tasks, every method.
    F6,
    /// MountainCar: value shaping, anti-shaping, uniform optimism, reward shaping.
    F7,
    /// Hopper with TD3 as the base agent, every method.
    F8,
    /// The runs behind the claims table (figures 2, 5, 6 and 7).
    Claims,
}

crate::choices!(Figure, "figure", {
    F2 = "fig2", F3 = "fig3", F4 = "fig4", F5 = "fig5", F6 = "fig6", F7 = "fig7",
    F8 = "fig8", Claims = "claims",
} aliases { F2 = "2", F3 = "3", F4 = "4", F5 = "5", F6 = "6", F7 = "7", F8 = "8" });

/// Trailing-mean window of return and success curves, by default.
pub const SMOOTH: usize = 10;
/// The axis label of success rates.
const SUCCESS: &str = "evaluation success rate";
/// The axis label of cumulative success.
const CUMULATIVE: &str = "cumulative success (success rates summed)";
/// Figure 4's methods, the paper's: OPIQ, OMEGA and DOIE.
pub const FIG4_METHODS: &[&str] = &["opiq", "omega", "doie"];
pub use crate::report::claims::FIG5_EPISODE;

/// How to draw a paper figure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FigureOptions {
    /// A second title line (e.g. a scaled reproduction's budget).
    pub caption: Option<String>,
    /// The curves' smoothing and whether every seed's curve is drawn.
    pub style: CurveStyle,
    /// Figures 3 and 7: the cumulative success instead of the success rate.
    pub cumulative: bool,
}

impl Default for FigureOptions {
    /// No caption, smoothed over [`SMOOTH`] episodes, mean and band, success rates.
    fn default() -> Self {
        FigureOptions {
            caption: None,
            style: CurveStyle::smoothed(SMOOTH),
            cumulative: false,
        }
    }
}

fn titled(mut c: LineChart, title: &str, caption: Option<&str>) -> LineChart {
    c.title = match caption {
        Some(cap) => format!("{title}\n{cap}"),
        None => title.to_string(),
    };
    c
}

fn only(runs: &[RunData], keep: impl Fn(&RunData) -> bool) -> Vec<RunData> {
    runs.iter().filter(|r| keep(r)).cloned().collect()
}

fn title_of(name: &str, caption: Option<&str>) -> String {
    match caption {
        Some(c) => format!("{name}\n{c}"),
        None => name.to_string(),
    }
}

/// Figure 5: exploration at episode 500 against the knownness speed-up over the
/// smallest radius, one point per radius.
pub fn radius_chart(points: &[RadiusPoint], caption: Option<&str>) -> LineChart {
    let base = points
        .iter()
        .map(|p| p.knownness_seconds.mean)
        .fold(0.0, f64::max);
    // (speed-up, coverage mean, coverage sd, epsilon), left to right.
    let mut pts: Vec<(f64, f64, f64, f64)> = points
        .iter()
        .map(|p| {
            (
                base / p.knownness_seconds.mean,
                p.coverage.mean,
                p.coverage.sd,
                p.epsilon,
            )
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = points.iter().map(|p| p.coverage.n).min().unwrap_or(0);
    let eps: Vec<String> = pts.iter().map(|p| p.3.to_string()).collect();
    let episode = points
        .iter()
        .map(|p| p.episode)
        .min()
        .unwrap_or(FIG5_EPISODE);
    LineChart {
        title: title_of(
            &format!("Figure 5: PointMaze exploration at episode {episode} vs knownness speed-up"),
            Some(&match caption {
                Some(c) => format!("epsilon left to right: {}; {c}", eps.join(", ")),
                None => format!("epsilon left to right: {}", eps.join(", ")),
            }),
        ),
        x_label: "knownness speed-up over the slowest radius (x)".into(),
        y_label: format!("visited cells at episode {episode}"),
        series: vec![Series {
            label: format!("doie (n={n})"),
            points: pts.iter().map(|p| (p.0, p.1)).collect(),
            band: pts.iter().map(|p| (p.1 - p.2, p.1 + p.2)).collect(),
            colour: super::svg::method_colour("doie"),
            seeds: Vec::new(),
        }],
    }
}

/// Draws `figure` from the runs under `root` into `out` as [`draw_with`] does, with
/// `caption` and the default [`FigureOptions`].
pub fn draw(
    figure: Figure,
    root: &Path,
    caption: Option<&str>,
    out: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let opts = FigureOptions {
        caption: caption.map(String::from),
        ..FigureOptions::default()
    };
    draw_with(figure, root, &opts, out)
}

/// Draws `figure` from the runs under `root` into `out`
/// (`<figure>.svg`, and `.png` with the `png` feature); returns the files written.
/// Figure 5 reads `root/fig5/eps-<e>/` for each radius.
pub fn draw_with(
    figure: Figure,
    root: &Path,
    opts: &FigureOptions,
    out: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    opts.style.check()?;
    let (caption, style) = (opts.caption.as_deref(), &opts.style);
    std::fs::create_dir_all(out).map_err(|e| PlotError::File {
        path: out.display().to_string(),
        reason: e.to_string(),
    })?;
    let load = |dir: &Path| -> Result<Vec<RunData>, PlotError> {
        Ok(crate::runs::own_runs(
            dir,
            crate::runs::load_nonempty(dir)?.runs,
        ))
    };
    let mut written = Vec::new();
    let name = crate::choice::Choice::name(figure);
    let file = out.join(format!("{name}.svg"));
    let svg = match name {
        "fig2" | "fig3" => {
            let runs = only(&load(root)?, |r| {
                r.task == "pointmaze" && !r.method.starts_with("td3-")
            });
            let chart = if figure == Figure::F2 {
                titled(
                    task_chart(
                        &runs,
                        "pointmaze",
                        "coverage",
                        "visited cells of 40x40",
                        style,
                    ),
                    "Figure 2: PointMaze, state space explored",
                    caption,
                )
            } else if opts.cumulative {
                titled(
                    cumulative_chart(&runs, "pointmaze", "eval_success", CUMULATIVE, style),
                    "Figure 3: PointMaze, cumulative success",
                    caption,
                )
            } else {
                titled(
                    task_chart(&runs, "pointmaze", "eval_success", SUCCESS, style),
                    "Figure 3: PointMaze, success",
                    caption,
                )
            };
            chart.to_svg()
        }
        "fig4" => {
            let runs = load(root)?;
            let mut maps = Vec::new();
            for m in FIG4_METHODS {
                let first = runs
                    .iter()
                    .filter(|r| r.task == "pointmaze" && r.method == *m)
                    .min_by_key(|r| r.seed);
                let Some(r) = first else { continue };
                let Some(plan) = super::figures::spec_of(r).and_then(|s| s.floor_plan) else {
                    continue;
                };
                maps.push(visitation_map(r, &plan)?.to_svg());
            }
            grid(
                &maps,
                3,
                &title_of(
                    "Figure 4: PointMaze state visitation, first 1000 episodes (OPIQ, OMEGA, DOIE)",
                    caption,
                ),
            )
        }
        "fig5" => {
            let (by_eps, _) = fig5_runs(root)?;
            radius_chart(&radius_points(&by_eps), caption).to_svg()
        }
        "fig6" => {
            let runs = only(&load(root)?, |r| !r.method.starts_with("td3-"));
            let mut tasks: Vec<&str> = runs
                .iter()
                .filter(|r| {
                    <crate::env::Task as crate::choice::Choice>::from_name(&r.task)
                        .is_some_and(|t| t.is_mujoco())
                })
                .map(|r| r.task.as_str())
                .collect();
            tasks.sort_unstable();
            tasks.dedup();
            let charts: Vec<String> = tasks
                .iter()
                .map(|t| task_chart(&runs, t, "eval_return", "mean evaluation return", style))
                .filter(|c| !c.series.is_empty())
                .map(|c| c.to_svg())
                .collect();
            grid(
                &charts,
                2,
                &title_of("Figure 6: DeepMind Control Suite", caption),
            )
        }
        "fig7" => {
            let runs = load(root)?;
            let ret = task_chart(
                &runs,
                "mountaincar",
                "eval_return",
                "mean evaluation return",
                style,
            );
            let succ = if opts.cumulative {
                cumulative_chart(&runs, "mountaincar", "eval_success", CUMULATIVE, style)
            } else {
                task_chart(&runs, "mountaincar", "eval_success", SUCCESS, style)
            };
            grid(
                &[ret.to_svg(), succ.to_svg()],
                2,
                &title_of("Figure 7: MountainCar, value shaping", caption),
            )
        }
        "fig8" => {
            let runs = only(&load(root)?, |r| r.method.starts_with("td3-"));
            titled(
                task_chart(
                    &runs,
                    "hopper",
                    "eval_return",
                    "mean evaluation return",
                    style,
                ),
                "Figure 8: Hopper with TD3",
                caption,
            )
            .to_svg()
        }
        _ => {
            return Err(PlotError::File {
                path: name.to_string(),
                reason: "is the claims table, not a figure: use `doie report --claims`".into(),
            })
        }
    };
    write(file, svg, &mut written)?;
    Ok(written)
}
