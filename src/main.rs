//! The `doie` command-line tool: a thin layer that parses arguments, calls the
//! library and prints. Logs go to stderr, data to files (or stdout for `rollout`).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use doie::env::{check_action, make_env, Env as _, TaskOptions};
use doie::experiment::config::{self, SCHEMA};
use doie::experiment::presets::{self, Profile, METHODS, METHOD_DOCS};
use doie::experiment::run_dir::{run_path, RunDir};
use doie::experiment::train::{MetricsRow, Sink, Tee};
use doie::experiment::{settings_for, Trainer};
use doie::replay::Episode;

/// Deep Optimistic Initialization for Exploration (DOIE) in sparse-reward continuous
/// control.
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
        /// Method for --task (default doie).
        #[arg(long, default_value = "doie")]
        method: String,
        /// Numbers from the paper's tables or the authors' release files.
        #[arg(long, default_value = "paper")]
        profile: Profile,
    },
    /// Step a task with actions from a CSV file and print the trajectory as CSV.
    Rollout(RolloutArgs),
    /// Many runs: every (task, method, seed), in parallel locally or as a Slurm array.
    Sweep(SweepArgs),
    /// Summarise run folders: per (task, method) over seeds.
    Report(ReportArgs),
    /// Knownness of query points against a covering set built from points (or saved
    /// by a DOIE run): prints `query,distance,knownness` as CSV.
    Knownness(KnownnessArgs),
    /// Draw figures (SVG) from run folders: learning, success, coverage and
    /// exploration curves with a band over seeds, PointMaze visitation maps.
    Plot(PlotArgs),
}

#[derive(clap::Args)]
struct KnownnessArgs {
    /// CSV of observed points, one per row (header optional); the covering set is
    /// built from them in file order.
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
    /// Kernel: polynomial, exponential, normal, inverse-square, inverse, step, step-release.
    #[arg(long, default_value = "polynomial")]
    kernel: String,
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
    #[arg(long, default_value_t = 100)]
    every: usize,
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
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Output root.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Training episodes for every run.
    #[arg(long)]
    episodes: Option<u64>,
    /// Settings for every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Preset profile.
    #[arg(long, default_value = "paper")]
    profile: Profile,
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
struct TrainArgs {
    /// Task (pointmaze, mountaincar, pendulum, acrobot, ball_in_cup, hopper).
    #[arg(long)]
    task: Option<String>,
    /// Method preset (see `doie presets`).
    #[arg(long)]
    method: Option<String>,
    /// Seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Training episodes (overrides the preset's run.episodes).
    #[arg(long)]
    episodes: Option<u64>,
    /// Output root; the run goes to OUT/TASK/METHOD/seedN.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// TOML config file applied over the presets (e.g. a run's config.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override a setting: --set section.key=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Presets from the paper's tables (default) or the authors' release files.
    #[arg(long, default_value = "paper")]
    profile: Profile,
    /// Start again if the run folder exists (the old one is renamed aside, not deleted).
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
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

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Train(a) => train(a),
        Command::Presets {
            task,
            method,
            profile,
        } => show_presets(task.as_deref(), &method, profile),
        Command::Rollout(a) => rollout(a),
        Command::Sweep(a) => sweep(a),
        Command::Report(a) => report(a),
        Command::Knownness(a) => knownness(a),
        Command::Plot(a) => plot(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn train(a: TrainArgs) -> Result<()> {
    // Task and method come from the flags, else from the config file.
    let file_table = match &a.config {
        Some(p) => Some(config::read_file(p)?),
        None => None,
    };
    let from_file = |key: &str| {
        file_table
            .as_ref()
            .and_then(|t| config::get_key(t, key))
            .and_then(|v| v.as_str().map(str::to_string))
    };
    let task = match a.task.clone().or_else(|| from_file("run.task")) {
        Some(t) => t,
        None => bail!(
            "--task is required (or a --config file with run.task); tasks: {}",
            doie::env::TASKS.join(", ")
        ),
    };
    let method = match a.method.clone().or_else(|| from_file("run.method")) {
        Some(m) => m,
        None => bail!(
            "--method is required (or a --config file with run.method); methods: {}",
            METHODS.join(", ")
        ),
    };
    for (flag, key, given) in [
        ("--task", "run.task", &a.task),
        ("--method", "run.method", &a.method),
    ] {
        if let (Some(g), Some(f)) = (given, from_file(key)) {
            if *g != f {
                bail!(
                    "{flag} {g} disagrees with {key} = \"{f}\" in {}; give one or the other",
                    a.config
                        .as_ref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default()
                );
            }
        }
    }
    let mut overrides = Vec::new();
    if let Some(s) = a.seed {
        overrides.push(format!("run.seed={s}"));
    }
    if let Some(e) = a.episodes {
        overrides.push(format!("run.episodes={e}"));
    }
    overrides.extend(a.set.iter().cloned());
    let settings = settings_for(&task, &method, a.profile, a.config.as_deref(), &overrides)?;
    let path = run_path(&a.out, &task, &method, settings.run.seed);
    // Build everything before touching the disk, so bad settings leave no folder.
    let mut trainer = Trainer::new(settings.clone())?;
    let mut dir = RunDir::create(
        &path,
        &settings.to_toml(),
        a.force,
        settings.run.save_visited,
    )?;
    let mut bar = Progress::new(settings.run.episodes as u64, a.quiet);
    eprintln!(
        "doie: training {task} / {method} / seed {} for {} episodes -> {}",
        settings.run.seed,
        settings.run.episodes,
        path.display()
    );
    let summary = {
        let mut tee = Tee(vec![&mut dir, &mut bar]);
        trainer.run(&mut tee)?
    };
    bar.done();
    if settings.run.checkpoint {
        let p = path.join("checkpoint.bin");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?,
        );
        trainer.agent.save(&mut f)?;
        f.flush()?;
    }
    trainer
        .explorer
        .save(&path)
        .with_context(|| format!("saving explorer state into {}", path.display()))?;
    dir.finish(&summary)?;
    eprintln!(
        "doie: done in {:.1} s ({:.0} steps/s); final eval return {}, coverage {}, first success {}",
        summary.wall_seconds,
        summary.steps_per_second,
        summary
            .final_eval_return
            .map(|x| format!("{x:.3}"))
            .unwrap_or_else(|| "-".into()),
        summary
            .final_coverage
            .map(|c| format!("{c}/1600"))
            .unwrap_or_else(|| "-".into()),
        summary
            .first_eval_success
            .map(|e| format!("episode {e}"))
            .unwrap_or_else(|| "none".into()),
    );
    println!("{}", path.display());
    Ok(())
}

/// Progress bar sink: episode, evaluation score, coverage, steps per second, ETA.
struct Progress {
    bar: Option<ProgressBar>,
    start: std::time::Instant,
}

impl Progress {
    fn new(total: u64, quiet: bool) -> Self {
        let bar = (!quiet).then(|| {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{bar:30} ep {pos}/{len} {msg} eta {eta}")
                    .expect("valid template"),
            );
            b
        });
        Progress {
            bar,
            start: std::time::Instant::now(),
        }
    }
    fn done(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

impl Sink for Progress {
    fn episode(&mut self, row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        if let Some(b) = &self.bar {
            let sps = row.env_steps as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            let cov = row
                .coverage
                .map(|c| format!(" cov {c}"))
                .unwrap_or_default();
            b.set_message(format!(
                "eval {:.3} succ {:.2} expl {}{cov} {:.0} steps/s",
                row.eval_return, row.eval_success, row.exploration, sps
            ));
            b.set_position(row.episode as u64);
        }
        Ok(())
    }
}

fn show_presets(task: Option<&str>, method: &str, profile: Profile) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if let Some(task) = task {
        let s = settings_for(task, method, profile, None, &[])?;
        writeln!(out, "# {task} / {method} ({profile:?} profile)")?;
        write!(out, "{}", s.to_toml())?;
        return Ok(());
    }
    writeln!(out, "Tasks:")?;
    for t in doie::env::TASKS {
        let avail = if matches!(*t, "pointmaze" | "mountaincar") || cfg!(feature = "mujoco") {
            ""
        } else {
            "  (needs the mujoco feature)"
        };
        writeln!(out, "  {t}{avail}")?;
    }
    writeln!(out, "\nMethods:")?;
    for (m, d) in METHODS.iter().zip(METHOD_DOCS) {
        writeln!(out, "  {m:<16} {d}")?;
    }
    writeln!(
        out,
        "\nSettings (--set key=value; defaults before task presets):"
    )?;
    let defaults = presets::defaults();
    for k in SCHEMA {
        let d = config::get_key(&defaults, k.key)
            .map(|v| v.to_string())
            .unwrap_or_else(|| "(from task)".into());
        writeln!(out, "  {:<28} {:<14} {} [{}]", k.key, d, k.doc, k.kind)?;
    }
    writeln!(out, "\nPer-task presets (paper profile):")?;
    let show = [
        "run.episodes",
        "run.updates_per_episode",
        "env.max_episode_steps",
        "env.frame_skip",
        "agent.centroids",
        "agent.temperature",
        "agent.lr_value",
        "agent.lr_location",
        "agent.reward_clip",
        "agent.policy",
        "explore.q_max",
        "explore.d0",
        "explore.epsilon",
        "explore.alpha",
        "explore.scaling",
        "explore.bound_scale",
    ];
    write!(out, "  {:<26}", "")?;
    for t in doie::env::TASKS {
        write!(out, "{t:>13}")?;
    }
    writeln!(out)?;
    let tables: Vec<_> = doie::env::TASKS
        .iter()
        .map(|t| presets::resolve(t, "doie", Profile::Paper))
        .collect::<Result<_, _>>()?;
    for k in show {
        write!(out, "  {k:<26}")?;
        for t in &tables {
            let v = config::get_key(t, k)
                .map(|v| v.to_string())
                .unwrap_or_default();
            write!(out, "{v:>13}")?;
        }
        writeln!(out)?;
    }
    writeln!(out, "\n`doie presets --task T --method M [--profile release]` prints a run's resolved settings.")?;
    Ok(())
}

/// Parses a CSV of numbers: one row per line, comma-separated, optional header row.
fn read_number_rows(path: &Path, width: usize, what: &str) -> Result<Vec<Vec<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
        match parsed {
            Ok(v) => {
                if v.len() != width {
                    bail!(
                        "{}: line {} has {} values, expected {width} ({what})",
                        path.display(),
                        i + 1,
                        v.len()
                    );
                }
                if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                    bail!(
                        "{}: line {} has a non-finite value {x}",
                        path.display(),
                        i + 1
                    );
                }
                rows.push(v);
            }
            Err(_) if i == 0 && rows.is_empty() => {} // header row
            Err(_) => {
                let bad = cells
                    .iter()
                    .find(|c| c.parse::<f64>().is_err())
                    .unwrap_or(&"");
                bail!(
                    "{}: line {}: '{bad}' is not a number (one row per step, {width} comma-separated numbers; only the first line may be a header)",
                    path.display(),
                    i + 1
                );
            }
        }
    }
    Ok(rows)
}

fn rollout(a: RolloutArgs) -> Result<()> {
    // Task options from the task preset and --set (env.* keys only).
    let mut table = presets::resolve(&a.task, "rbfdqn", Profile::Paper)?;
    for o in &a.set {
        let (k, v) = config::parse_override(o)?;
        if !k.starts_with("env.") {
            bail!("rollout takes env.* settings only (got '{k}'); e.g. --set env.max_episode_steps=100");
        }
        let mut one = toml::Table::new();
        config::set_key(&mut one, &k, v)?;
        config::check_table(&one)?;
        config::merge(&mut table, &one)?;
    }
    let s = doie::experiment::Settings::from_table(table)?;
    let opts: TaskOptions = s.task_options();
    let mut env = make_env(&a.task, &opts)?;
    let spec = env.spec().clone();
    let actions = read_number_rows(&a.actions, spec.act_dim, "one column per action dimension")?;
    let mut obs = match &a.start {
        Some(text) => {
            let v: Result<Vec<f64>, _> = text.split(',').map(|x| x.trim().parse::<f64>()).collect();
            let v = v.map_err(|_| {
                anyhow::anyhow!(
                    "--start '{text}' is not a comma-separated list of numbers ({})",
                    spec.state_names.join(",")
                )
            })?;
            env.reset(Some(a.seed));
            env.set_state(&v)?
        }
        None => env.reset(Some(a.seed)),
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    write!(out, "step")?;
    for i in 0..spec.obs_dim {
        write!(out, ",obs_{i}")?;
    }
    writeln!(out, ",reward,terminated,truncated")?;
    eprintln!(
        "doie: start state observation: {}",
        obs.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    for (t, act) in actions.iter().enumerate() {
        check_action(&spec, act)?;
        let r = env.step(act);
        obs = r.obs;
        write!(out, "{}", t + 1)?;
        for x in &obs {
            write!(out, ",{x}")?;
        }
        writeln!(out, ",{},{},{}", r.reward, r.terminated, r.truncated)?;
        if r.terminated || r.truncated {
            break;
        }
    }
    out.flush()?;
    Ok(())
}

fn sweep(a: SweepArgs) -> Result<()> {
    use doie::experiment::sweep;
    let seeds = sweep::parse_seeds(&a.seeds).map_err(anyhow::Error::msg)?;
    // Validate every combination before starting anything.
    for t in &a.task {
        for m in &a.method {
            settings_for(t, m, a.profile, None, &a.set).with_context(|| format!("{t} / {m}"))?;
        }
    }
    let mut extra = vec![
        "--profile".to_string(),
        format!("{:?}", a.profile).to_lowercase(),
    ];
    if let Some(e) = a.episodes {
        extra.push("--episodes".into());
        extra.push(e.to_string());
    }
    for s in &a.set {
        extra.push("--set".into());
        extra.push(s.clone());
    }
    let runs = sweep::plan(&a.task, &a.method, &seeds, &a.out, &extra);
    let exe = std::env::current_exe().context("locating the doie binary")?;
    if let Some(path) = a.slurm {
        if path.exists() {
            bail!("{} exists; not overwriting it", path.display());
        }
        std::fs::write(
            &path,
            sweep::slurm_script(&exe, &runs, &a.slurm_time, &a.slurm_mem),
        )
        .with_context(|| format!("writing {}", path.display()))?;
        eprintln!(
            "doie: wrote {} ({} array tasks); submit with: sbatch {}",
            path.display(),
            runs.len(),
            path.display()
        );
        return Ok(());
    }
    eprintln!(
        "doie: {} runs, {} at a time, into {}",
        runs.len(),
        a.jobs,
        a.out.display()
    );
    let outcomes = sweep::run_local(&exe, &runs, a.jobs, |o, i, n| {
        let status = if o.ok { "ok" } else { "FAILED" };
        eprintln!(
            "[{i}/{n}] {} / {} / seed {}: {status} {}",
            o.run.task, o.run.method, o.run.seed, o.message
        );
    });
    let failed = outcomes.iter().filter(|o| !o.ok).count();
    if failed > 0 {
        bail!("{failed} of {} runs failed", outcomes.len());
    }
    Ok(())
}

fn mean_sd(xs: &[f64]) -> String {
    if xs.is_empty() {
        return "-".into();
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len() as f64;
    if xs.len() == 1 {
        format!("{m:.3}")
    } else {
        format!("{m:.3} ± {:.3}", v.sqrt())
    }
}

fn report(a: ReportArgs) -> Result<()> {
    use doie::experiment::report::{curve, group, load_runs};
    let runs = load_runs(&a.runs)?;
    if runs.is_empty() {
        bail!(
            "no run folders (with metrics.csv and config.toml) under {}",
            a.runs.display()
        );
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "| task | method | seeds | episodes | solved | first eval success (per seed) | final coverage | last-10% eval return | wall s |")?;
    writeln!(out, "|---|---|---|---|---|---|---|---|---|")?;
    for ((task, method), rs) in group(&runs) {
        let eps = rs.iter().map(|r| r.rows.len()).min().unwrap_or(0);
        let sv = |r: &doie::experiment::report::RunData, k: &str| {
            r.summary.as_ref().and_then(|s| s[k].as_f64())
        };
        let firsts: Vec<String> = rs
            .iter()
            .map(|r| {
                sv(r, "first_eval_success")
                    .map(|x| format!("{x}"))
                    .unwrap_or_else(|| "-".into())
            })
            .collect();
        let solved = rs
            .iter()
            .filter(|r| sv(r, "first_eval_success").is_some())
            .count();
        let cov: Vec<f64> = rs.iter().filter_map(|r| sv(r, "final_coverage")).collect();
        let ret: Vec<f64> = rs
            .iter()
            .filter_map(|r| sv(r, "last10pct_eval_return"))
            .collect();
        let wall: Vec<f64> = rs.iter().filter_map(|r| sv(r, "wall_seconds")).collect();
        let unfinished = rs.iter().filter(|r| r.summary.is_none()).count();
        let note = if unfinished > 0 {
            format!(" ({unfinished} unfinished)")
        } else {
            String::new()
        };
        writeln!(
            out,
            "| {task} | {method} | {}{note} | {eps} | {solved}/{} | {} | {} | {} | {} |",
            rs.len(),
            rs.len(),
            firsts.join(" "),
            mean_sd(&cov),
            mean_sd(&ret),
            mean_sd(&wall)
        )?;
    }
    if let Some(col) = &a.column {
        writeln!(
            out,
            "\n{col} (mean ± sd over seeds) every {} episodes:\n",
            a.every
        )?;
        for ((task, method), rs) in group(&runs) {
            if rs.iter().all(|r| r.column(col).is_none()) {
                bail!(
                    "no column '{col}' in the runs of {task}/{method}; columns: {}",
                    rs[0].header.join(", ")
                );
            }
            let c = curve(&rs, col);
            let cells: Vec<String> = c
                .iter()
                .filter(|p| (p.0 as usize).is_multiple_of(a.every.max(1)))
                .map(|p| format!("{}: {:.3}±{:.3}", p.0, p.1, p.2))
                .collect();
            writeln!(out, "- {task} / {method}: {}", cells.join(", "))?;
        }
    }
    Ok(())
}

fn plot(a: PlotArgs) -> Result<()> {
    use doie::experiment::report::{curve, group, load_runs, smooth};
    use doie::plot::{LineChart, Series};
    let runs = load_runs(&a.runs)?;
    if runs.is_empty() {
        bail!("no run folders under {}", a.runs.display());
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let groups = group(&runs);
    let mut tasks: Vec<String> = groups.keys().map(|k| k.0.clone()).collect();
    tasks.dedup();
    let mut written = Vec::new();
    for task in &tasks {
        for (col, label) in [
            ("eval_return", "mean evaluation return"),
            ("eval_success", "evaluation success rate"),
            ("coverage", "visited cells of 40x40"),
            ("exploration", "exploration (cover points)"),
        ] {
            let goal_task = matches!(task.as_str(), "pointmaze" | "mountaincar");
            if col == "eval_success" && !goal_task {
                continue;
            }
            let mut chart = LineChart {
                title: format!("{task}: {label}"),
                x_label: "episode".into(),
                y_label: label.into(),
                series: Vec::new(),
            };
            for ((t, method), rs) in &groups {
                if t != task {
                    continue;
                }
                let c = curve(rs, col);
                if c.is_empty() {
                    continue;
                }
                // Cumulative counts are not smoothed (a trailing mean would lag).
                let w = if matches!(col, "coverage" | "exploration") {
                    1
                } else {
                    a.smooth
                };
                let m = smooth(&c.iter().map(|p| p.1).collect::<Vec<_>>(), w);
                let sd = smooth(&c.iter().map(|p| p.2).collect::<Vec<_>>(), w);
                chart.series.push(Series {
                    label: format!("{method} (n={})", rs.len()),
                    points: c.iter().zip(&m).map(|(p, m)| (p.0, *m)).collect(),
                    band: m.iter().zip(&sd).map(|(m, s)| (m - s, m + s)).collect(),
                });
            }
            if chart.series.is_empty() {
                continue;
            }
            let p = a.out.join(format!("{task}_{col}.svg"));
            std::fs::write(&p, chart.to_svg())
                .with_context(|| format!("writing {}", p.display()))?;
            written.push(p);
        }
    }
    written.extend(visitation_maps(&runs, &a.out)?);
    written.extend(knownness_maps(&runs, &a.out)?);
    for p in &written {
        println!("{}", p.display());
    }
    Ok(())
}

/// PointMaze state-visitation maps (paper figure 4) for the first seed of each method.
fn visitation_maps(runs: &[doie::experiment::report::RunData], out: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for r in runs.iter().filter(|r| r.task == "pointmaze") {
        if !seen.insert(r.method.clone()) {
            continue;
        }
        let v = r.path.join("visited.csv");
        let Ok(text) = std::fs::read_to_string(&v) else {
            continue;
        };
        let max_episodes = 1000.0;
        let points: Vec<(f64, f64, f64)> = text
            .lines()
            .skip(1)
            .filter_map(|l| {
                let c: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
                (c.len() >= 4 && c[0] <= max_episodes).then(|| (c[2], c[3], c[0]))
            })
            .collect();
        let last = points.iter().map(|p| p.2).fold(0.0, f64::max);
        let map = doie::plot::Scatter {
            title: format!(
                "PointMaze visitation, {} seed {} (episodes 1-{last})",
                r.method, r.seed
            ),
            points,
            segments: doie::env::point_maze::MazeMap::square_large()
                .walls()
                .iter()
                .map(|w| ((w.a[0], w.a[1]), (w.b[0], w.b[1])))
                .collect(),
            extent: (-0.5, 9.5, -0.5, 9.5),
            colour_label: "episode".into(),
        };
        let p = out.join(format!(
            "pointmaze_{}_seed{}_visitation.svg",
            r.method, r.seed
        ));
        std::fs::write(&p, map.to_svg()).with_context(|| format!("writing {}", p.display()))?;
        written.push(p);
    }
    Ok(written)
}

fn knownness(a: KnownnessArgs) -> Result<()> {
    use doie::explore::knownness::{io, IndexKind, Kernel};
    let queries = io::read_points(&a.queries)?;
    let results = if let Some(run) = &a.run {
        for (flag, given) in [
            ("--d0", a.d0.is_some()),
            ("--epsilon", a.epsilon.is_some()),
            ("--scale", a.scale.is_some()),
        ] {
            if given {
                bail!("{flag} cannot be combined with --run: the run's saved settings apply");
            }
        }
        io::inspect_run(run, &queries)?
    } else {
        let points_path = a
            .points
            .as_ref()
            .expect("clap requires --points without --run");
        let points = io::read_points(points_path)?;
        let kernel: Kernel = a
            .kernel
            .parse()
            .map_err(|e| anyhow::anyhow!("--kernel: {e}"))?;
        let opts = io::InspectOptions {
            d0: a.d0.expect("clap requires --d0"),
            epsilon: a.epsilon.expect("clap requires --epsilon"),
            scale: a.scale.clone(),
            kernel,
            index: IndexKind::Auto,
        };
        io::inspect(&points, &queries, &opts)?
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    writeln!(out, "query,distance,knownness")?;
    for (i, r) in results.iter().enumerate() {
        writeln!(out, "{i},{},{}", r.distance, r.knownness)?;
    }
    out.flush()?;
    Ok(())
}

/// PointMaze knownness maps: the knownness of (x, y, action 0) over the maze, from the
/// covering set each DOIE run saved at its end (first seed of each method).
fn knownness_maps(runs: &[doie::experiment::report::RunData], out: &Path) -> Result<Vec<PathBuf>> {
    use doie::explore::knownness::{io, IndexKind};
    let mut written = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for r in runs.iter().filter(|r| r.task == "pointmaze") {
        if !r.path.join("knownness.json").exists() || !seen.insert(r.method.clone()) {
            continue;
        }
        let mut kn = io::load(&r.path, IndexKind::Auto)
            .with_context(|| format!("loading the covering set of {}", r.path.display()))?;
        if kn.obs_dim() != 2 {
            continue;
        }
        let n = 80;
        let act = kn.act_dim();
        let mut pts = Vec::with_capacity(n * n * (2 + act));
        for j in 0..n {
            for i in 0..n {
                pts.push(-0.5 + (i as f32 + 0.5) * 10.0 / n as f32);
                pts.push(-0.5 + (j as f32 + 0.5) * 10.0 / n as f32);
                pts.extend(std::iter::repeat_n(0.0f32, act));
            }
        }
        let mut k = vec![0f32; n * n];
        kn.knownness_points(&pts, &mut k);
        let map = doie::plot::Heatmap {
            title: format!(
                "PointMaze knownness of (s, a = 0) at the end, {} seed {}",
                r.method, r.seed
            ),
            n,
            values: k.iter().map(|&v| f64::from(v)).collect(),
            extent: (-0.5, 9.5, -0.5, 9.5),
            segments: doie::env::point_maze::MazeMap::square_large()
                .walls()
                .iter()
                .map(|w| ((w.a[0], w.a[1]), (w.b[0], w.b[1])))
                .collect(),
            colour_label: "knownness".into(),
        };
        let p = out.join(format!(
            "pointmaze_{}_seed{}_knownness.svg",
            r.method, r.seed
        ));
        std::fs::write(&p, map.to_svg()).with_context(|| format!("writing {}", p.display()))?;
        written.push(p);
    }
    Ok(written)
}
