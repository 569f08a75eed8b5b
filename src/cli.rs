//! The `doie` command line: every subcommand's flags (clap), parsed by `main.rs`.

use clap::{Parser, Subcommand};
use doie::experiment::presets::Profile;
use doie::explore::knownness::Kernel;
use std::path::PathBuf;

/// Deep Optimistic Initialization for Exploration (DOIE) in sparse-reward control.
#[derive(Parser)]
#[command(name = "doie", version, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Train one (task, method, seed) run into a run folder.
    Train(TrainArgs),
    /// List tasks, methods and every setting with its preset values.
    Presets {
        /// Show the resolved settings of one task (and method).
        #[arg(long)]
        task: Option<String>,
        /// Method for --task.
        #[arg(long, default_value = "doie", requires = "task")]
        method: String,
        /// Numbers from the paper's tables (paper), the authors' release files (release), or for MEGA and OMEGA mrl's protoge_config (mrl).
        #[arg(long, default_value = "paper")]
        profile: Profile,
        /// Base agent for --task (rbfdqn or td3).
        #[arg(long, requires = "task")]
        agent: Option<String>,
    },
    /// Step a task with actions from a CSV file; prints the trajectory as CSV.
    Rollout(RolloutArgs),
    /// Many runs: every (task, method, seed), in parallel locally or as a Slurm array.
    Sweep(SweepArgs),
    /// A figure of the paper (fig2 to fig8) or the runs behind its claims: plan, cost, sweep, figure, table.
    Reproduce(ReproduceArgs),
    /// Summarise run folders: per (task, method) over seeds.
    Report(ReportArgs),
    /// Knownness of query points against a covering set (built from points, or a DOIE run's).
    Knownness(KnownnessArgs),
    /// Draw figures (SVG, and PNG with the `png` feature) from run folders: curves, visitation and knownness maps, or one of the paper's.
    Plot(PlotArgs),
    /// Value maps of a run with a 2-D state from its checkpoint: max Q and max Q+ on a grid, greedy actions as arrows (CSV and SVG).
    Values(ValuesArgs),
    /// The evidence kept in the repository: copy finished runs into `results/`, render its page.
    #[command(subcommand)]
    Results(ResultsCommand),
}

#[derive(clap::Args)]
pub(crate) struct ValuesArgs {
    /// The run folder (with a checkpoint).
    pub(crate) run: PathBuf,
    /// Folder for the files (created).
    #[arg(long, default_value = "figures")]
    pub(crate) out: PathBuf,
    /// Cells per side of the grid.
    #[arg(long, default_value_t = 40)]
    pub(crate) cells: usize,
    /// An arrow every this many cells.
    #[arg(long, default_value_t = 4)]
    pub(crate) arrows_every: usize,
}

#[derive(clap::Subcommand)]
pub(crate) enum ResultsCommand {
    /// Copy the light files of finished runs (config, spec, metrics, summary, every k-th visited state) into the results folder, where `doie reproduce` would put them.
    Add(ResultsAddArgs),
    /// Write the results page (kept runs, the paper's budgets, the report and claims tables) from the results folder.
    Page(ResultsPageArgs),
}

#[derive(clap::Args)]
pub(crate) struct ResultsAddArgs {
    /// Finished run folders, each laid out as ROOT/TASK/METHOD/seedN (figure 5's ROOT/fig5/eps-E/... too).
    #[arg(required = true)]
    pub(crate) runs: Vec<PathBuf>,
    /// The results folder.
    #[arg(long, default_value = doie::results::DEFAULT_ROOT)]
    pub(crate) to: PathBuf,
    /// Keep about this many visited states per run (every k-th).
    #[arg(long, default_value_t = doie::results::DEFAULT_VISITED_ROWS)]
    pub(crate) visited_rows: usize,
    /// The commit that made the runs, for runs that do not record their own.
    #[arg(long)]
    pub(crate) commit: Option<String>,
    /// The machine that made the runs (e.g. "AMD EPYC, 2 cores"), for runs that do not record their own.
    #[arg(long)]
    pub(crate) machine: Option<String>,
    /// Replace a kept run whose files differ.
    #[arg(long)]
    pub(crate) replace: bool,
}

#[derive(clap::Args)]
pub(crate) struct ResultsPageArgs {
    /// The results folder.
    #[arg(long, default_value = doie::results::DEFAULT_ROOT)]
    pub(crate) results: PathBuf,
    /// The page to write.
    #[arg(long, default_value = "docs/results.md")]
    pub(crate) out: PathBuf,
    /// Only check that the page is up to date (exit 2 if not).
    #[arg(long)]
    pub(crate) check: bool,
}

#[derive(clap::Args)]
pub(crate) struct TrainArgs {
    /// Task (pointmaze, mountaincar, pendulum, acrobot, ball_in_cup, hopper).
    #[arg(long)]
    pub(crate) task: Option<String>,
    /// Method preset (see `doie presets`).
    #[arg(long)]
    pub(crate) method: Option<String>,
    /// Seed.
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) seed: Option<i64>,
    /// TOML config file applied over the presets (e.g. a run's config.toml).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) c: Common,
    /// Start again if the run folder exists (the old one is renamed aside, not deleted).
    #[arg(long)]
    pub(crate) force: bool,
    /// No progress bar.
    #[arg(long)]
    pub(crate) quiet: bool,
    /// Continue the interrupted run in this folder from its checkpoint (its own settings);
    /// with --episodes N, extend it, finished or not, to N episodes.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["task", "method", "seed", "config", "force", "set", "profile", "agent", "out"])]
    pub(crate) resume: Option<PathBuf>,
}

/// Flags of `train` and `sweep`.
#[derive(clap::Args)]
pub(crate) struct Common {
    /// Output root; a run goes to OUT/TASK/METHOD/seedN.
    #[arg(long, default_value = "runs")]
    pub(crate) out: PathBuf,
    /// Training episodes (overrides the preset's run.episodes; with `train --resume`, the
    /// count to extend the run to).
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) episodes: Option<i64>,
    /// Override a setting: --set section.key=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) set: Vec<String>,
    /// Presets from the paper's tables (default), the authors' release files (release), or for MEGA and OMEGA mrl's protoge_config (mrl: batch 2000, one update per step).
    #[arg(long, default_value = "paper")]
    pub(crate) profile: Profile,
    /// Base agent: rbfdqn (default) or td3 (sets agent.kind and its presets).
    #[arg(long)]
    pub(crate) agent: Option<String>,
}

#[derive(clap::Args)]
pub(crate) struct RolloutArgs {
    /// Task.
    #[arg(long)]
    pub(crate) task: String,
    /// CSV of actions: one row per step, one column per action dimension, header optional.
    #[arg(long)]
    pub(crate) actions: PathBuf,
    /// Start state (PointMaze: x,y; MountainCar: position,speed; MuJoCo: qpos then qvel).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) start: Option<String>,
    /// Seed of the reset (when no --start is given).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Task settings, e.g. --set env.max_episode_steps=100.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) set: Vec<String>,
}

#[derive(clap::Args)]
pub(crate) struct SweepArgs {
    /// Tasks, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) task: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) method: Vec<String>,
    /// Seeds: `0-4`, `3`, `0-2,7`.
    #[arg(long, default_value = "0-4")]
    pub(crate) seeds: String,
    /// Runs at once (each run uses one core).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) jobs: u64,
    #[command(flatten)]
    pub(crate) c: Common,
    #[command(flatten)]
    pub(crate) s: SlurmArgs,
}

/// Flags of `sweep` and `reproduce` for Slurm.
#[derive(clap::Args)]
pub(crate) struct SlurmArgs {
    /// Write a Slurm array script to this file instead of running.
    #[arg(long)]
    pub(crate) slurm: Option<PathBuf>,
    /// Slurm time limit per run.
    #[arg(long, default_value = "06:00:00")]
    pub(crate) slurm_time: String,
    /// Slurm memory per run.
    #[arg(long, default_value = "4G")]
    pub(crate) slurm_mem: String,
}

#[derive(clap::Args)]
pub(crate) struct ReproduceArgs {
    /// fig2 ... fig8, or claims (the runs behind `report --claims`).
    pub(crate) figure: String,
    /// Shrink episodes and seeds by this factor in (0, 1] for a quick look (said on every figure).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub(crate) scale: f64,
    /// Runs at once (each run uses one core).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) jobs: u64,
    /// Output root (scaled runs go to OUT/scale-<s>).
    #[arg(long, default_value = "reproduce")]
    pub(crate) out: PathBuf,
    /// Presets from the paper's tables (default), the authors' release files (release), or for MEGA and OMEGA mrl's protoge_config (mrl: batch 2000, one update per step).
    #[arg(long, default_value = "paper")]
    pub(crate) profile: Profile,
    /// Print the runs and the estimated cost, then stop.
    #[arg(long)]
    pub(crate) plan_only: bool,
    #[command(flatten)]
    pub(crate) s: SlurmArgs,
}

#[derive(clap::Args)]
pub(crate) struct ReportArgs {
    /// Root folder holding run folders (searched recursively).
    #[arg(long, default_value = "runs")]
    pub(crate) runs: PathBuf,
    /// Also tabulate this metrics column (e.g. coverage, eval_success) ...
    #[arg(long)]
    pub(crate) column: Option<String>,
    /// The paper's claims next to our numbers over seeds (REFERENCE section 6), instead of the table.
    #[arg(long, conflicts_with = "column")]
    pub(crate) claims: bool,
    /// ... at every K-th episode.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) every: u64,
}

#[derive(clap::Args)]
pub(crate) struct KnownnessArgs {
    /// CSV of observed points, one per row (header optional), covered in file order.
    #[arg(long, conflicts_with = "run", required_unless_present = "run")]
    pub(crate) points: Option<PathBuf>,
    /// A DOIE run folder: use the covering set, scaling, kernel and d0 it saved.
    #[arg(long)]
    pub(crate) run: Option<PathBuf>,
    /// CSV of query points (same columns).
    #[arg(long)]
    pub(crate) queries: PathBuf,
    /// Kernel lengthscale d0 (with --points).
    #[arg(long, required_unless_present = "run", allow_negative_numbers = true)]
    pub(crate) d0: Option<f64>,
    /// Covering radius epsilon (with --points; 0 = exact knownness).
    #[arg(long, required_unless_present = "run", allow_negative_numbers = true)]
    pub(crate) epsilon: Option<f64>,
    /// Per-dimension factors A_i (distances are measured between A x), comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) scale: Option<Vec<f64>>,
    /// Kernel (with --points; default polynomial): polynomial, exponential, normal,
    /// inverse-square, inverse, step, step-release.
    #[arg(long)]
    pub(crate) kernel: Option<Kernel>,
}

#[derive(clap::Args)]
pub(crate) struct PlotArgs {
    /// Root folder holding run folders.
    #[arg(long, default_value = "runs")]
    pub(crate) runs: PathBuf,
    /// Folder for the figure files (created).
    #[arg(long, default_value = "figures")]
    pub(crate) out: PathBuf,
    /// Trailing-mean window over episodes for return and success curves (1: no smoothing).
    #[arg(long, default_value_t = doie::plot::paper::SMOOTH)]
    pub(crate) smooth: usize,
    /// Draw every seed's curve, thin in its method's colour, behind the mean (instead of the ±1 sd band).
    #[arg(long)]
    pub(crate) seeds: bool,
    /// Cumulative success (evaluation success rates summed over episodes): an extra figure per task with a goal; with --figure, figures 3 and 7 show it instead of the success rate.
    #[arg(long)]
    pub(crate) cumulative: bool,
    /// Draw one of the paper's figures (fig2 ... fig8) from the runs, instead of every figure.
    #[arg(long)]
    pub(crate) figure: Option<String>,
    /// A second title line for --figure (e.g. the runs' budget).
    #[arg(long, requires = "figure")]
    pub(crate) caption: Option<String>,
}
