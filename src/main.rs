//! The `doie` command-line tool: argument definitions and dispatch to the library.
//! Logs go to stderr, data to files (or stdout for `rollout`, `knownness`, `report`).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use doie::experiment::presets::Profile;
use doie::experiment::rollout::{rollout, RolloutRequest};
use doie::experiment::sweep::{self, SweepRequest};
use doie::experiment::{interrupt, listing, train_command, SettingsRequest, TrainRequest};
use doie::explore::knownness::io::{inspect_to_csv, InspectSource};
use doie::explore::knownness::Kernel;
use doie::plot::{draw_folder, PlotOptions};
use doie::report::report_text;
use std::io::Write;
use std::path::PathBuf;

/// Deep Optimistic Initialization for Exploration (DOIE) in sparse-reward control.
#[derive(Parser)]
#[command(name = "doie", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
        /// Numbers from the paper's tables or the authors' release files.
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
    /// Summarise run folders: per (task, method) over seeds.
    Report(ReportArgs),
    /// Knownness of query points against a covering set (built from points, or a DOIE run's).
    Knownness(KnownnessArgs),
    /// Draw figures (SVG) from run folders: curves over seeds, visitation and knownness maps.
    Plot(PlotArgs),
}

#[derive(clap::Args)]
struct TrainArgs {
    /// Task (pointmaze, mountaincar, pendulum, acrobot, ball_in_cup, hopper).
    #[arg(long)]
    task: Option<String>,
    /// Method preset (see `doie presets`).
    #[arg(long)]
    method: Option<String>,
    /// Seed.
    #[arg(long, allow_negative_numbers = true)]
    seed: Option<i64>,
    /// TOML config file applied over the presets (e.g. a run's config.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    c: Common,
    /// Start again if the run folder exists (the old one is renamed aside, not deleted).
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Continue the interrupted run in this folder from its checkpoint (its own settings).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["task", "method", "seed", "config", "force", "episodes", "set", "profile", "agent", "out"])]
    resume: Option<PathBuf>,
}

/// Flags of `train` and `sweep`.
#[derive(clap::Args)]
struct Common {
    /// Output root; a run goes to OUT/TASK/METHOD/seedN.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Training episodes (overrides the preset's run.episodes).
    #[arg(long, allow_negative_numbers = true)]
    episodes: Option<i64>,
    /// Override a setting: --set section.key=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Presets from the paper's tables (default) or the authors' release files.
    #[arg(long, default_value = "paper")]
    profile: Profile,
    /// Base agent: rbfdqn (default) or td3 (sets agent.kind and its presets).
    #[arg(long)]
    agent: Option<String>,
}

#[derive(clap::Args)]
struct RolloutArgs {
    /// Task.
    #[arg(long)]
    task: String,
    /// CSV of actions: one row per step, one column per action dimension, header optional.
    #[arg(long)]
    actions: PathBuf,
    /// Start state (PointMaze: x,y; MountainCar: position,speed; MuJoCo: qpos then qvel).
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Seed of the reset (when no --start is given).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Task settings, e.g. --set env.max_episode_steps=100.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Tasks, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    task: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    method: Vec<String>,
    /// Seeds: `0-4`, `3`, `0-2,7`.
    #[arg(long, default_value = "0-4")]
    seeds: String,
    /// Runs at once (each run uses one core).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    jobs: u64,
    #[command(flatten)]
    c: Common,
    /// Write a Slurm array script to this file instead of running.
    #[arg(long)]
    slurm: Option<PathBuf>,
    /// Slurm time limit per run.
    #[arg(long, default_value = "06:00:00")]
    slurm_time: String,
    /// Slurm memory per run.
    #[arg(long, default_value = "4G")]
    slurm_mem: String,
}

#[derive(clap::Args)]
struct ReportArgs {
    /// Root folder holding run folders (searched recursively).
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Also tabulate this metrics column (e.g. coverage, eval_success) ...
    #[arg(long)]
    column: Option<String>,
    /// ... at every K-th episode.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
}

#[derive(clap::Args)]
struct KnownnessArgs {
    /// CSV of observed points, one per row (header optional), covered in file order.
    #[arg(long, conflicts_with = "run", required_unless_present = "run")]
    points: Option<PathBuf>,
    /// A DOIE run folder: use the covering set, scaling, kernel and d0 it saved.
    #[arg(long)]
    run: Option<PathBuf>,
    /// CSV of query points (same columns).
    #[arg(long)]
    queries: PathBuf,
    /// Kernel lengthscale d0 (with --points).
    #[arg(long, required_unless_present = "run", allow_negative_numbers = true)]
    d0: Option<f64>,
    /// Covering radius epsilon (with --points; 0 = exact knownness).
    #[arg(long, required_unless_present = "run", allow_negative_numbers = true)]
    epsilon: Option<f64>,
    /// Per-dimension factors A_i (distances are measured between A x), comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    scale: Option<Vec<f64>>,
    /// Kernel (with --points; default polynomial): polynomial, exponential, normal,
    /// inverse-square, inverse, step, step-release.
    #[arg(long)]
    kernel: Option<Kernel>,
}

#[derive(clap::Args)]
struct PlotArgs {
    /// Root folder holding run folders.
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Folder for the SVG files (created).
    #[arg(long, default_value = "figures")]
    out: PathBuf,
    /// Moving-average window over episodes for return and success curves.
    #[arg(long, default_value_t = 10)]
    smooth: usize,
}

fn main() {
    let command = Cli::parse().command;
    if matches!(command, Command::Train(_) | Command::Sweep(_)) {
        interrupt::install();
    }
    if let Err(e) = dispatch(command) {
        eprintln!("error: {e:#}");
        // Stopped by a signal: the shell's convention, 128 + the signal.
        std::process::exit(interrupt::requested().map_or(2, |s| 128 + s));
    }
}

fn dispatch(command: Command) -> Result<()> {
    let mut log = std::io::stderr();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    match command {
        Command::Train(a) => {
            let req = TrainRequest {
                settings: SettingsRequest {
                    task: a.task,
                    method: a.method,
                    agent: a.c.agent,
                    profile: a.c.profile,
                    config: a.config,
                    seed: a.seed,
                    episodes: a.c.episodes,
                    overrides: a.c.set,
                },
                out: a.c.out,
                force: a.force,
                quiet: a.quiet,
                resume: a.resume,
            };
            let path = train_command(&req, &mut log).map_err(|e| anyhow::anyhow!(e))?;
            writeln!(out, "{}", path.display())?;
        }
        Command::Presets {
            task,
            method,
            profile,
            agent,
        } => write!(out, "{}", listing::presets(task, method, agent, profile)?)?,
        Command::Rollout(a) => {
            let req = RolloutRequest::new(a.task, a.actions, a.start, a.seed, a.set);
            rollout(&req, &mut out, &mut log)?;
        }
        Command::Sweep(a) => {
            let exe = std::env::current_exe().context("locating the doie binary")?;
            let req = SweepRequest {
                tasks: a.task,
                methods: a.method,
                seeds: a.seeds,
                jobs: a.jobs as usize,
                agent: a.c.agent,
                out: a.c.out,
                episodes: a.c.episodes,
                profile: a.c.profile,
                overrides: a.c.set,
                slurm: a.slurm,
                slurm_time: a.slurm_time,
                slurm_mem: a.slurm_mem,
            };
            sweep::execute(&req, &exe, &mut log)?;
        }
        Command::Report(a) => {
            let (text, skipped) = report_text(&a.runs, a.column.as_deref(), a.every as usize)?;
            skipped
                .iter()
                .for_each(|e| eprintln!("doie: warning: skipped {e}"));
            write!(out, "{text}")?;
        }
        Command::Knownness(a) => {
            let (p, e) = (a.points, a.epsilon);
            let source = InspectSource::from_flags(a.run, p, a.d0, e, a.scale, a.kernel)?;
            write!(out, "{}", inspect_to_csv(&source, &a.queries)?)?;
        }
        Command::Plot(a) => {
            let (written, skipped) = draw_folder(&a.runs, &PlotOptions::new(a.out, a.smooth))?;
            skipped
                .iter()
                .for_each(|e| eprintln!("doie: warning: skipped {e}"));
            for p in written {
                writeln!(out, "{}", p.display())?;
            }
        }
    }
    out.flush()?;
    Ok(())
}
