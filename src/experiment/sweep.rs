//! Sweeps: many (task, method, seed) runs, either as parallel local processes (each run
//! single-threaded, so `jobs` runs use `jobs` cores) or as a Slurm job array script.
//!
//! A sweep is a list of runs ([`plan`]); each becomes a `doie train` command line
//! ([`train_args`]); [`run_local`] runs them as child processes with at most `jobs` at
//! a time, and [`slurm_script`] writes them as an array job.
//!
//! Running a sweep again continues it: finished runs are skipped, interrupted ones
//! resume from their checkpoint (`train --resume`), and one that stopped before its
//! first checkpoint starts again (its folder kept aside); a sweep refuses to start
//! while another process writes one of its runs (see [`crate::runs::RunLock`]), and
//! runs named twice run once. On SIGINT, SIGTERM or SIGHUP the sweep starts no new
//! run, passes the signal on to the running ones (each writes a checkpoint and stops)
//! and waits for them; killed outright, its runs get SIGTERM (Linux).

use std::path::Path;
use std::process::{Command, Stdio};

/// One planned run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
}

/// A seed list that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeedsError {
    /// A part that is no seed or range.
    #[error("seed list '{list}': '{part}' is not a seed or a range a-b (e.g. 0-4,7)")]
    BadPart {
        /// The whole list.
        list: String,
        /// The part.
        part: String,
    },
    /// No seed at all.
    #[error("seed list '{0}' is empty")]
    Empty(String),
}

/// Parses a seed list: `3`, `0-4` (inclusive), or comma-separated mixes `0-2,7`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, SeedsError> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || SeedsError::BadPart {
            list: s.into(),
            part: part.into(),
        };
        if let Some((a, b)) = part.split_once('-') {
            let a: u64 = a.trim().parse().map_err(|_| bad())?;
            let b: u64 = b.trim().parse().map_err(|_| bad())?;
            if b < a || b - a > 100_000 {
                return Err(bad());
            }
            out.extend(a..=b);
        } else {
            out.push(part.parse().map_err(|_| bad())?);
        }
    }
    if out.is_empty() {
        return Err(SeedsError::Empty(s.into()));
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Plans the runs of every (task, method, seed) combination, in that order.
pub fn plan(tasks: &[String], methods: &[String], seeds: &[u64]) -> Vec<PlannedRun> {
    let mut runs = Vec::new();
    for t in tasks {
        for m in methods {
            for &s in seeds {
                runs.push(PlannedRun {
                    task: t.clone(),
                    method: m.clone(),
                    seed: s,
                });
            }
        }
    }
    runs
}

/// A whole sweep as asked for.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    /// Tasks.
    pub tasks: Vec<String>,
    /// Methods.
    pub methods: Vec<String>,
    /// Seed list (see [`parse_seeds`]).
    pub seeds: String,
    /// Runs at once.
    pub jobs: usize,
    /// Base agent of every run (None: RBFDQN).
    pub agent: Option<String>,
    /// Output root of every run.
    pub out: std::path::PathBuf,
    /// Training episodes of every run (None: the presets').
    pub episodes: Option<i64>,
    /// Preset profile.
    pub profile: super::presets::Profile,
    /// Overrides of every run.
    pub overrides: Vec<String>,
    /// Write a Slurm array script here instead of running.
    pub slurm: Option<std::path::PathBuf>,
    /// Slurm time limit per run.
    pub slurm_time: String,
    /// Slurm memory per run.
    pub slurm_mem: String,
}

/// The `doie train` arguments of a fresh run of the sweep.
pub fn train_args(a: &SweepRequest, r: &PlannedRun) -> Vec<String> {
    let mut pairs = vec![("--task", r.task.clone()), ("--method", r.method.clone())];
    pairs.extend([
        ("--seed", r.seed.to_string()),
        ("--profile", a.profile.to_string()),
    ]);
    pairs.push(("--out", a.out.display().to_string()));
    pairs.extend(a.agent.iter().map(|x| ("--agent", x.clone())));
    pairs.extend(a.episodes.iter().map(|e| ("--episodes", e.to_string())));
    // Runs side by side share the cores: one thread each, unless set.
    let overrides = if a.jobs > 1 {
        one_thread_each(&a.overrides)
    } else {
        a.overrides.clone()
    };
    pairs.extend(overrides.into_iter().map(|s| ("--set", s)));
    let flags = pairs.into_iter().flat_map(|(f, x)| [f.to_string(), x]);
    ["train", "--quiet"]
        .map(String::from)
        .into_iter()
        .chain(flags)
        .collect()
}

/// `overrides` plus `run.threads=1`, unless they set `run.threads` themselves.
fn one_thread_each(overrides: &[String]) -> Vec<String> {
    let mut o = overrides.to_vec();
    if !o.iter().any(|x| x.trim_start().starts_with("run.threads")) {
        o.push("run.threads=1".into());
    }
    o
}

/// The `doie train` arguments that continue the interrupted run in `dir`.
pub fn resume_args(dir: &Path) -> Vec<String> {
    vec![
        "train".into(),
        "--quiet".into(),
        "--resume".into(),
        dir.display().to_string(),
    ]
}

/// Errors of a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A bad seed list, an existing Slurm script, a run's settings.
    #[error("{0}")]
    Invalid(String),
    /// Writing the script failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Runs of the sweep are being written by live processes.
    #[error("{count} runs of this sweep are being written by other processes ({list}); a sweep writes each run once: wait for them to end (the runs of a sweep that was killed stop at the end of their episode) and run the sweep again")]
    Busy {
        /// How many.
        count: usize,
        /// Each folder with its writer.
        list: String,
    },
    /// A signal stopped the sweep.
    #[error("{} stopped the sweep: {stopped} runs wrote a checkpoint and stopped, {not_started} did not start; run the same command again to continue", super::interrupt::name(*signal))]
    Interrupted {
        /// The signal.
        signal: i32,
        /// Runs that were running.
        stopped: usize,
        /// Runs that were waiting.
        not_started: usize,
    },
    /// Some runs failed.
    #[error("{failed} of {total} runs failed")]
    Failed {
        /// Failed runs.
        failed: usize,
        /// All runs.
        total: usize,
    },
}

/// A run's `config.toml` text and folder label.
type RunConfig = (String, String);

/// The runs of a sweep, their settings, and notes about runs named twice.
type ResolvedRuns = (Vec<PlannedRun>, Vec<RunConfig>, Vec<String>);

/// Every run of the sweep with its settings (`config.toml` text and folder label),
/// checked before anything starts, each run folder once: methods that name the same
/// runs (`doie,doie`, or a method and its alias) are merged, with a note each.
fn resolve_runs(req: &SweepRequest) -> Result<ResolvedRuns, SweepError> {
    let seeds = parse_seeds(&req.seeds).map_err(|e| SweepError::Invalid(e.to_string()))?;
    let runs = plan(&req.tasks, &req.methods, &seeds);
    let mut configs: Vec<RunConfig> = Vec::with_capacity(runs.len());
    let mut kept: Vec<PlannedRun> = Vec::with_capacity(runs.len());
    let mut notes: Vec<String> = Vec::new();
    for r in runs {
        let s = super::SettingsRequest {
            task: Some(r.task.clone()),
            method: Some(r.method.clone()),
            agent: req.agent.clone(),
            profile: req.profile,
            config: None,
            seed: Some(i64::try_from(r.seed).map_err(|_| {
                SweepError::Invalid(format!(
                    "seed {} is beyond the largest seed, {}",
                    r.seed,
                    i64::MAX
                ))
            })?),
            episodes: req.episodes,
            overrides: req.overrides.clone(),
        }
        .resolve()
        .map_err(|e| SweepError::Invalid(format!("{} / {}: {e}", r.task, r.method)))?;
        let label = s.label();
        let twin = kept
            .iter()
            .zip(&configs)
            .find(|(k, (_, l))| k.task == r.task && k.seed == r.seed && *l == label);
        if let Some((first, _)) = twin {
            let note = format!(
                "--method {} and {} name the same runs of {} (folder {}/{label}); each runs once",
                first.method, r.method, r.task, r.task
            );
            if !notes.contains(&note) {
                notes.push(note);
            }
            continue;
        }
        configs.push((s.to_toml(), label));
        kept.push(r);
    }
    Ok((kept, configs, notes))
}

/// One array task of a Slurm script: its run folder and the `doie` arguments of a
/// fresh run, both under `$OUT` (the script's output root).
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmTask {
    /// The run folder, `$OUT/...`.
    pub dir: String,
    /// `train ...` arguments of a fresh run.
    pub args: Vec<String>,
}

/// The array tasks of a sweep: its runs with their output under `$OUT` (plus `sub`,
/// a folder under it).
pub fn slurm_tasks(req: &SweepRequest) -> Result<Vec<SlurmTask>, SweepError> {
    slurm_tasks_under(req, "")
}

/// [`slurm_tasks`] with the runs in folder `sub` of `$OUT`.
pub fn slurm_tasks_under(req: &SweepRequest, sub: &str) -> Result<Vec<SlurmTask>, SweepError> {
    let (runs, configs, _) = resolve_runs(req)?;
    let out = if sub.is_empty() {
        "$OUT".to_string()
    } else {
        format!("$OUT/{sub}")
    };
    let mut r2 = req.clone();
    r2.out = out.clone().into();
    // Array tasks run one per CPU.
    r2.overrides = one_thread_each(&r2.overrides);
    r2.jobs = 1;
    Ok(runs
        .iter()
        .zip(&configs)
        .map(|(r, (_, label))| SlurmTask {
            dir: format!("{out}/{}/{label}/seed{}", r.task, r.seed),
            args: train_args(&r2, r),
        })
        .collect())
}

/// Slurm's default `MaxArraySize` (1001): array indices run from 0 to 1000.
pub const SLURM_MAX_ARRAY: usize = 1001;

/// Checks the limits and writes the Slurm script of `tasks` to `path` (never over an
/// existing file).
pub fn write_slurm(
    path: &Path,
    tasks: &[SlurmTask],
    time: &str,
    mem: &str,
    default_out: &Path,
    log: &mut dyn std::io::Write,
) -> Result<(), SweepError> {
    check_slurm_time(time).map_err(|e| SweepError::Invalid(e.to_string()))?;
    check_slurm_mem(mem).map_err(|e| SweepError::Invalid(e.to_string()))?;
    let p = path.display();
    if path.exists() {
        return Err(SweepError::Invalid(format!(
            "{p} exists; not overwriting it"
        )));
    }
    let script = slurm_script(tasks, time, mem, default_out);
    std::fs::write(path, script).map_err(|source| SweepError::Io {
        path: p.to_string(),
        source,
    })?;
    let _ = writeln!(
        log,
        "doie: wrote {p} ({} array tasks); submit with: sbatch {p} (DOIE=<doie binary> and OUT=<output root> in the environment choose them; defaults: doie on PATH, {})",
        tasks.len(),
        default_out.display()
    );
    if tasks.len() > SLURM_MAX_ARRAY {
        let _ = writeln!(
            log,
            "doie: warning: {} array tasks is more than Slurm's default MaxArraySize allows (array indices 0 to {}), so the script's array covers tasks 0 to {}; submit it in parts, each from a DOIE_FIRST task: {}",
            tasks.len(),
            SLURM_MAX_ARRAY - 1,
            SLURM_MAX_ARRAY - 1,
            slurm_parts(tasks.len(), &p.to_string())
        );
    }
    Ok(())
}

/// The `sbatch` commands that submit `n` array tasks in parts of [`SLURM_MAX_ARRAY`]
/// (the script runs task `DOIE_FIRST + SLURM_ARRAY_TASK_ID`), the middle ones elided.
fn slurm_parts(n: usize, script: &str) -> String {
    let parts: Vec<String> = (0..n.div_ceil(SLURM_MAX_ARRAY))
        .map(|i| {
            let first = i * SLURM_MAX_ARRAY;
            let len = (n - first).min(SLURM_MAX_ARRAY);
            let array = if len < SLURM_MAX_ARRAY {
                format!("--array=0-{} ", len - 1)
            } else {
                String::new()
            };
            if first == 0 {
                format!("sbatch {array}{script}")
            } else {
                format!("DOIE_FIRST={first} sbatch {array}{script}")
            }
        })
        .collect();
    if parts.len() <= 4 {
        parts.join("; ")
    } else {
        format!(
            "{}; {}; ...; {}",
            parts[0],
            parts[1],
            parts[parts.len() - 1]
        )
    }
}

/// Runs a sweep (or writes its Slurm script): checks every (task, method)'s settings
/// first, then runs `exe args(run)` for each run, logging to `log`.
pub fn execute(
    req: &SweepRequest,
    exe: &Path,
    log: &mut dyn std::io::Write,
) -> Result<(), SweepError> {
    if let Some(path) = &req.slurm {
        let tasks = slurm_tasks(req)?;
        for note in resolve_runs(req)?.2 {
            let _ = writeln!(log, "doie: note: {note}");
        }
        return write_slurm(path, &tasks, &req.slurm_time, &req.slurm_mem, &req.out, log);
    }
    let args = |r: &PlannedRun| train_args(req, r);
    let (runs, configs, notes) = resolve_runs(req)?;
    for note in notes {
        let _ = writeln!(log, "doie: note: {note}");
    }
    let planned = runs.len();
    // A run folder another process writes (a run of this sweep started earlier, still
    // going): the sweep would write it a second time, so it refuses to start.
    let mut busy = Vec::new();
    for (r, (_, label)) in runs.iter().zip(&configs) {
        let dir = crate::runs::run_path(&req.out, &r.task, label, r.seed);
        match crate::runs::RunLock::holder(&dir) {
            Ok(Some(holder)) => busy.push(format!("{} by {holder}", dir.display())),
            Ok(None) => {}
            Err(e) => return Err(SweepError::Invalid(e.to_string())),
        }
    }
    if !busy.is_empty() {
        return Err(SweepError::Busy {
            count: busy.len(),
            list: busy.join("; "),
        });
    }
    // A run whose folder exists continues when it ran these settings: skipped when it
    // finished, resumed from its checkpoint, or started again (folder kept aside) when
    // it has none. One that ran other settings is an error (it would be reported as
    // this sweep's).
    let mut keep = Vec::with_capacity(runs.len());
    let (mut resumed, mut restarted) = (0, 0);
    for (r, (cfg, label)) in runs.into_iter().zip(&configs) {
        let dir = crate::runs::run_path(&req.out, &r.task, label, r.seed);
        if !dir.exists() {
            let a = args(&r);
            keep.push((r, a));
            continue;
        }
        let finished = crate::runs::is_finished(&dir);
        let old = std::fs::read_to_string(dir.join(crate::runs::CONFIG_FILE)).unwrap_or_default();
        if !super::settings::same_run(&old, cfg) {
            return Err(SweepError::Invalid(format!(
                "{} {} with other settings than this sweep's (its config.toml differs); choose another --out",
                dir.display(),
                if finished { "finished" } else { "ran" }
            )));
        }
        if finished {
            continue;
        }
        if dir.join(crate::runs::CHECKPOINT_FILE).is_file() {
            resumed += 1;
            keep.push((r, resume_args(&dir)));
        } else {
            restarted += 1;
            let mut a = args(&r);
            a.push("--force".into());
            keep.push((r, a));
        }
    }
    let runs = keep;
    let skipped = planned - runs.len();
    if skipped + resumed + restarted > 0 {
        let _ = writeln!(
            log,
            "doie: in {}: {skipped} of {planned} runs finished (skipped), {resumed} resume from their checkpoint, {restarted} stopped before their first checkpoint and start again (old folders kept as *.replaced-*)",
            req.out.display()
        );
    }
    let _ = writeln!(
        log,
        "doie: {} runs, {} at a time, into {}",
        runs.len(),
        req.jobs,
        req.out.display()
    );
    let outcomes = run_local(exe, &runs, req.jobs, |o, i, n| {
        let status = if o.ok { "ok" } else { "FAILED" };
        let r = &o.run;
        let _ = writeln!(
            log,
            "[{i}/{n}] {} / {} / seed {}: {status} {}",
            r.task, r.method, r.seed, o.message
        );
    });
    // Interrupted: unless every run had finished anyway.
    let not_started = runs.len() - outcomes.len();
    let stopped = outcomes
        .iter()
        .filter(|o| !o.ok && o.message.contains("stopped the run"))
        .count();
    if let (Some(signal), true) = (super::interrupt::requested(), stopped + not_started > 0) {
        return Err(SweepError::Interrupted {
            signal,
            stopped,
            not_started,
        });
    }
    let failed = outcomes.iter().filter(|o| !o.ok).count();
    if failed > 0 {
        return Err(SweepError::Failed {
            failed,
            total: outcomes.len(),
        });
    }
    Ok(())
}

/// A Slurm flag that Slurm would refuse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SlurmFlagError {
    /// `--slurm-time` is not a time limit.
    #[error("--slurm-time '{0}' is not a Slurm time limit (e.g. 90, 06:00:00, 1-12:00:00)")]
    Time(String),
    /// `--slurm-mem` is not a memory size.
    #[error(
        "--slurm-mem '{0}' is not a Slurm memory size (a whole number with K, M, G or T, e.g. 4G)"
    )]
    Mem(String),
}

/// Checks a Slurm `--time` value: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M` or `D-H:M:S`.
pub fn check_slurm_time(t: &str) -> Result<(), SlurmFlagError> {
    let bad = || SlurmFlagError::Time(t.to_string());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let num = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    if days.is_some_and(|d| !num(d)) {
        return Err(bad());
    }
    let parts: Vec<&str> = rest.split(':').collect();
    if parts.len() > 3 || !parts.iter().all(|p| num(p)) {
        return Err(bad());
    }
    Ok(())
}

/// Checks a Slurm `--mem` value: a whole number with an optional unit K, M, G or T.
pub fn check_slurm_mem(m: &str) -> Result<(), SlurmFlagError> {
    let digits = m.trim_end_matches(['K', 'M', 'G', 'T']);
    let unit_len = m.len() - digits.len();
    if digits.is_empty() || unit_len > 1 || !digits.chars().all(|c| c.is_ascii_digit()) {
        return Err(SlurmFlagError::Mem(m.to_string()));
    }
    Ok(())
}

/// Outcome of one local run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run.
    pub run: PlannedRun,
    /// Whether it exited successfully.
    pub ok: bool,
    /// Whether it started.
    pub started: bool,
    /// Its stderr's last line (the error, when it failed).
    pub message: String,
}

/// Runs each `(run, arguments)` as a child process `exe arguments`, at most `jobs` at
/// a time; `on_done` is called as each finishes. Each child runs in its own process
/// group, so a terminal's Ctrl-C reaches the sweep only: once
/// [`super::interrupt::requested`] is set, no new run starts and the signal is passed
/// on once to each running one.
pub fn run_local(
    exe: &Path,
    runs: &[(PlannedRun, Vec<String>)],
    jobs: usize,
    mut on_done: impl FnMut(&RunOutcome, usize, usize),
) -> Vec<RunOutcome> {
    use super::interrupt;
    // Signals are passed on to the runs, each as it comes: the first makes each run
    // checkpoint and stop, a second makes them quit at once.
    interrupt::defer_exit();
    let jobs = jobs.max(1);
    let mut pending = runs.iter().cloned();
    let mut active: Vec<(PlannedRun, std::process::Child)> = Vec::new();
    let mut done = Vec::new();
    let mut forwarded = 0;
    loop {
        if let (Some(sig), n) = (interrupt::requested(), interrupt::count()) {
            if n > forwarded {
                for (_, c) in &active {
                    interrupt::forward(c.id(), sig);
                }
                forwarded = n;
            }
        }
        while active.len() < jobs && interrupt::requested().is_none() {
            let Some((r, args)) = pending.next() else {
                break;
            };
            let mut cmd = Command::new(exe);
            cmd.args(&args).stdout(Stdio::null()).stderr(Stdio::piped());
            #[cfg(unix)]
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            #[cfg(target_os = "linux")]
            die_with_parent(&mut cmd);
            match cmd.spawn() {
                Ok(c) => active.push((r, c)),
                Err(e) => {
                    let o = RunOutcome {
                        run: r,
                        ok: false,
                        started: false,
                        message: format!("could not start: {e}"),
                    };
                    on_done(&o, done.len() + 1, runs.len());
                    done.push(o);
                }
            }
        }
        if active.is_empty() {
            break;
        }
        let mut i = 0;
        let mut progressed = false;
        while i < active.len() {
            if let Ok(Some(_)) = active[i].1.try_wait() {
                let (r, c) = active.swap_remove(i);
                let out = c.wait_with_output();
                let (ok, message) = match out {
                    Ok(o) => {
                        let err = String::from_utf8_lossy(&o.stderr);
                        let last = err
                            .lines()
                            .rev()
                            .find(|l| !l.trim().is_empty())
                            .unwrap_or("");
                        (o.status.success(), last.to_string())
                    }
                    Err(e) => (false, e.to_string()),
                };
                let o = RunOutcome {
                    run: r,
                    ok,
                    started: true,
                    message,
                };
                on_done(&o, done.len() + 1, runs.len());
                done.push(o);
                progressed = true;
            } else {
                i += 1;
            }
        }
        if !progressed {
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    }
    done
}

/// Makes the child get SIGTERM when this process dies (it checkpoints and stops at the
/// end of its episode), so the runs of a killed sweep do not go on unseen and meet a
/// re-run of the sweep.
#[cfg(target_os = "linux")]
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid(2) has no preconditions.
    let parent = unsafe { libc::getpid() };
    // SAFETY: the closure runs in the forked child before exec and calls only
    // async-signal-safe functions (prctl, getppid, kill, getpid).
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the prctl: the signal would never come.
            if libc::getppid() != parent {
                libc::kill(libc::getpid(), libc::SIGTERM);
            }
            Ok(())
        });
    }
}

fn shell_quote(s: &str) -> String {
    if s.is_empty() {
        return "''".into();
    }
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Quotes `arg` for the shell; a leading `$OUT` stays a (double-quoted) variable.
fn quote_arg(arg: &str) -> String {
    match arg.strip_prefix("$OUT") {
        Some("") => "\"$OUT\"".into(),
        Some(rest) => format!("\"$OUT\"{}", shell_quote(rest)),
        None => shell_quote(arg),
    }
}

/// A Slurm job-array script, one array task (one CPU) per run. It holds no path of
/// the machine that wrote it: the environment's `DOIE` (default: `doie` on PATH) and
/// `OUT` (default: `default_out`, relative to the submission folder if relative) choose
/// the binary and the output root. Each task skips a finished run, resumes one that
/// has a checkpoint (a requeued or resubmitted task continues) and starts the rest
/// (`--force` keeps a folder without a checkpoint aside); Slurm sends SIGTERM two
/// minutes before the time limit, so the run checkpoints and a resubmission continues.
pub fn slurm_script(tasks: &[SlurmTask], time: &str, mem: &str, default_out: &Path) -> String {
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str("# Written by `doie sweep --slurm`: one array task per (task, method, seed).\n");
    s.push_str("# Environment: DOIE = the doie binary (default: doie on PATH),\n");
    s.push_str("#              OUT = the output root (default below).\n");
    s.push_str(
        "# DOIE_FIRST = the first task of this submission (default 0): a sweep of more than\n",
    );
    s.push_str(&format!(
        "#         {SLURM_MAX_ARRAY} tasks is submitted in parts (see what `doie` printed).\n"
    ));
    s.push_str(&format!(
        "#SBATCH --array=0-{}\n",
        tasks.len().clamp(1, SLURM_MAX_ARRAY) - 1
    ));
    s.push_str("#SBATCH --cpus-per-task=1\n");
    s.push_str(&format!("#SBATCH --time={time}\n#SBATCH --mem={mem}\n"));
    s.push_str(
        "#SBATCH --output=slurm-%A_%a.out\n#SBATCH --requeue\n#SBATCH --signal=B:TERM@120\n\n",
    );
    s.push_str("set -euo pipefail\n");
    s.push_str("DOIE=\"${DOIE:-doie}\"\n");
    s.push_str(&format!(
        "if [ -z \"${{OUT:-}}\" ]; then OUT={}; fi\n",
        shell_quote(&default_out.display().to_string())
    ));
    s.push_str(concat!(
        "# run DIR ARGS...: skip a finished run, resume one with a checkpoint, else start it.\n",
        "run() {\n",
        "  local dir=\"$1\"; shift\n",
        "  if [ -f \"$dir/summary.json\" ]; then echo \"doie: $dir finished\"; exit 0; fi\n",
        "  if [ -f \"$dir/checkpoint.bin\" ]; then exec \"$DOIE\" train --quiet --resume \"$dir\"; fi\n",
        "  exec \"$DOIE\" \"$@\" --force\n",
        "}\n",
        "case \"$(( SLURM_ARRAY_TASK_ID + ${DOIE_FIRST:-0} ))\" in\n",
    ));
    for (i, t) in tasks.iter().enumerate() {
        let args: Vec<String> = t.args.iter().map(|a| quote_arg(a)).collect();
        s.push_str(&format!(
            "  {i}) run {} {} ;;\n",
            quote_arg(&t.dir),
            args.join(" ")
        ));
    }
    s.push_str("  *) echo \"no run for array index $SLURM_ARRAY_TASK_ID (DOIE_FIRST=${DOIE_FIRST:-0})\" >&2; exit 1 ;;\nesac\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_parse_and_reject_nonsense() {
        assert_eq!(parse_seeds("0-3").unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_seeds("5,1-2,5").unwrap(), vec![1, 2, 5]);
        assert!(parse_seeds("3-1").is_err());
        assert!(parse_seeds("a").unwrap_err().to_string().contains("'a'"));
        assert!(parse_seeds("").is_err());
    }

    #[test]
    fn slurm_limits_are_checked() {
        for ok in ["90", "30:00", "06:00:00", "1-12", "2-00:30", "1-12:00:00"] {
            assert!(check_slurm_time(ok).is_ok(), "{ok}");
        }
        for bad in ["", "6h", "1:2:3:4", "a-1", "-5", "06::00"] {
            assert!(check_slurm_time(bad).is_err(), "{bad}");
        }
        for ok in ["4G", "4096", "512M"] {
            assert!(check_slurm_mem(ok).is_ok(), "{ok}");
        }
        for bad in ["", "G", "4GB", "1.5G", "-4G"] {
            assert!(check_slurm_mem(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn plan_covers_every_combination_and_slurm_indexes_them() {
        let runs = plan(
            &["pointmaze".into()],
            &["doie".into(), "rbfdqn".into()],
            &[0, 1, 2],
        );
        assert_eq!(runs.len(), 6);
        assert_eq!(runs[4].method, "rbfdqn");
        assert_eq!(runs[4].seed, 1);
        let tasks: Vec<SlurmTask> = runs
            .iter()
            .map(|r| SlurmTask {
                dir: format!("$OUT/{}/{}/seed{}", r.task, r.method, r.seed),
                args: vec![
                    "train".to_string(),
                    r.task.clone(),
                    format!("seed {}", r.seed),
                    "it's".into(),
                    "--out".into(),
                    "$OUT".into(),
                ],
            })
            .collect();
        let s = slurm_script(&tasks, "04:00:00", "4G", Path::new("my runs"));
        assert!(s.contains("#SBATCH --array=0-5"));
        assert!(
            s.contains("  5) run \"$OUT\"/rbfdqn/seed2 train pointmaze 'seed 2' 'it'\\''s' --out \"$OUT\" ;;")
                || s.contains("  5) run \"$OUT\"/pointmaze/rbfdqn/seed2 train pointmaze 'seed 2' 'it'\\''s' --out \"$OUT\" ;;"),
            "{s}"
        );
        assert!(s.contains("then OUT='my runs'; fi"), "{s}");
        assert!(!s.contains("/bin/doie"));
        // More tasks than Slurm's default array size: the array is capped, and the
        // parts are named.
        assert!(
            slurm_script(&vec![tasks[0].clone(); 2500], "1", "1G", Path::new("o"))
                .contains("#SBATCH --array=0-1000\n")
        );
        assert_eq!(
            slurm_parts(2500, "f.sh"),
            "sbatch f.sh; DOIE_FIRST=1001 sbatch f.sh; DOIE_FIRST=2002 sbatch --array=0-497 f.sh"
        );
        assert_eq!(slurm_parts(1001, "f.sh"), "sbatch f.sh");
    }

    #[cfg(unix)]
    #[test]
    fn a_part_of_a_large_array_runs_the_tasks_from_its_first() {
        let tmp = tempfile::tempdir().unwrap();
        let tasks: Vec<SlurmTask> = (0..1500)
            .map(|i| SlurmTask {
                dir: format!("$OUT/run{i}"),
                args: vec!["train".into(), format!("task{i}")],
            })
            .collect();
        let path = tmp.path().join("s.sh");
        std::fs::write(&path, slurm_script(&tasks, "1", "1G", tmp.path())).unwrap();
        let run = |first: &str| {
            let o = Command::new("bash")
                .arg(&path)
                .env("SLURM_ARRAY_TASK_ID", "3")
                .env("DOIE_FIRST", first)
                .env("DOIE", "echo")
                .output()
                .unwrap();
            String::from_utf8_lossy(&o.stdout).into_owned()
        };
        assert_eq!(run("0"), "train task3 --force\n");
        assert_eq!(run("1001"), "train task1004 --force\n");
    }
    #[cfg(unix)]
    #[test]
    fn the_local_runner_caps_its_jobs_and_reports_a_failing_run_while_the_others_finish() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().display().to_string();
        // Each run marks itself running, records how many are, and unmarks itself.
        let job = |i: usize, code: i32| {
            let script = format!(
                "touch {d}/run{i}; ls {d} | grep -c '^run' >> {d}/counts; sleep 0.3; rm {d}/run{i}; echo 'run {i} says bye' >&2; exit {code}"
            );
            (
                PlannedRun {
                    task: format!("t{i}"),
                    method: "m".into(),
                    seed: i as u64,
                },
                vec!["-c".to_string(), script],
            )
        };
        let runs: Vec<_> = (0..6).map(|i| job(i, if i == 2 { 3 } else { 0 })).collect();
        let mut seen = Vec::new();
        let out = run_local(Path::new("/bin/sh"), &runs, 2, |o, i, n| {
            seen.push((o.run.seed, o.ok, i, n));
        });
        assert_eq!(out.len(), 6);
        let failed: Vec<_> = out.iter().filter(|o| !o.ok).collect();
        assert_eq!(failed.len(), 1);
        assert_eq!(failed[0].run.seed, 2);
        assert_eq!(failed[0].message, "run 2 says bye");
        assert!(out.iter().all(|o| o.started));
        assert_eq!(
            seen.iter().map(|s| s.2).collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5, 6]
        );
        let counts = std::fs::read_to_string(tmp.path().join("counts")).unwrap();
        let max = counts
            .lines()
            .map(|l| l.trim().parse::<usize>().unwrap())
            .max()
            .unwrap();
        assert!(max <= 2, "at most 2 at a time, saw {max}");
        assert_eq!(max, 2, "two ran side by side");
    }
}
