//! Experiments: the typed settings model ([`settings`]) and the presets that fill it
//! ([`presets`]), the factories that turn settings into pieces ([`build`]), the
//! training loop ([`train`]), a whole run into its folder ([`train_run`]), the
//! progress bar ([`progress`]), stepping a task by hand ([`rollout`]) and sweeps over
//! seeds ([`sweep`]).

pub mod build;
pub mod interrupt;
pub mod knownness_command;
pub mod listing;
pub mod presets;
pub mod progress;
pub mod reproduce;
pub mod resume;
pub mod rollout;
pub mod settings;
pub mod sweep;
pub mod train;
pub mod value_map;

pub use settings::{ConfigError, Method, Settings, UncheckedSettings};
pub use train::{TrainError, Trainer};

use std::path::{Path, PathBuf};

use crate::choice::Choice;
use crate::env::Task;
use crate::metrics::{Sink, Summary};
use crate::runs::{run_path, RunDir};
use presets::Profile;

/// Where a run's settings come from: task and method (from flags, else from the
/// config file), the preset profile, an optional config file and `key=value`
/// overrides, applied in that order over the presets.
#[derive(Debug, Clone, Default)]
pub struct SettingsRequest {
    /// Task name (None: the config file's `run.task`).
    pub task: Option<String>,
    /// Method name (None: the config file's `run.method`).
    pub method: Option<String>,
    /// Base agent (`agent.kind`; None: the method's, RBFDQN for every learning one).
    pub agent: Option<String>,
    /// Paper or release numbers.
    pub profile: Profile,
    /// A TOML config file applied over the presets.
    pub config: Option<PathBuf>,
    /// `run.seed`, applied after the file.
    pub seed: Option<i64>,
    /// `run.episodes`, applied after the file.
    pub episodes: Option<i64>,
    /// `key=value` overrides, applied last.
    pub overrides: Vec<String>,
}

fn parse_name<C: Choice>(name: &str, key: &str) -> Result<C, ConfigError> {
    C::parse_choice(name).map_err(|e| ConfigError::BadValue {
        key: key.into(),
        value: format!("\"{name}\""),
        expected: format!("one of {}", e.allowed),
    })
}

impl SettingsRequest {
    /// Resolves and checks the settings. A task or method given both as a flag and in
    /// the config file (or in an override) must agree.
    pub fn resolve(&self) -> Result<Settings, ConfigError> {
        let table = match &self.config {
            Some(p) => Some(settings::read_file(p)?),
            None => None,
        };
        let from_file = |key: &str| {
            table
                .as_ref()
                .and_then(|t| settings::table_str(t, key).map(String::from))
        };
        let file_name = || {
            self.config
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        };
        // A name given both as a flag and in the file must name the same choice
        // (an alias agrees with its canonical name).
        fn same<C: Choice>(a: &str, b: &str) -> bool {
            a == b || matches!((C::from_name(a), C::from_name(b)), (Some(x), Some(y)) if x == y)
        }
        type Same = fn(&str, &str) -> bool;
        let pick = |flag: &str, key: &str, given: &Option<String>, all: Vec<&str>, eq: Same| match (
            given,
            from_file(key),
        ) {
            (Some(g), Some(f)) if !eq(g, &f) => Err(ConfigError::Inconsistent(format!(
                "{flag} {g} disagrees with {key} = \"{f}\" in {}; give one or the other",
                file_name()
            ))),
            (Some(g), _) => Ok(g.clone()),
            (None, Some(f)) => Ok(f),
            (None, None) => Err(ConfigError::Inconsistent(format!(
                "{flag} is required (or a --config file with {key}); {}s: {}",
                &flag[2..],
                all.join(", ")
            ))),
        };
        let tasks = crate::choice::canonical_names::<Task>();
        let task = pick("--task", "run.task", &self.task, tasks, same::<Task>)?;
        let methods = crate::choice::canonical_names::<Method>();
        let method = pick(
            "--method",
            "run.method",
            &self.method,
            methods,
            same::<Method>,
        )?;
        let task: Task = parse_name(&task, "run.task")?;
        let method: Method = parse_name(&method, "run.method")?;
        let mut s = presets::resolve(task, method, self.profile);
        if let Some(agent) = &self.agent {
            let kind: settings::AgentKind = parse_name(agent, "agent.kind")?;
            presets::agent_preset(&mut s, kind, self.profile);
        }
        if let Some(t) = &table {
            s.apply_table(t).map_err(|e| match e {
                ConfigError::File { .. } => e,
                other => ConfigError::File {
                    path: file_name(),
                    reason: other.to_string(),
                },
            })?;
        }
        // Through the declarations, so the flags' values are checked as `--set` ones.
        // As integers, so a negative flag gets the setting's range error.
        if let Some(seed) = self.seed {
            s.set("run.seed", &toml::Value::Integer(seed))?;
        }
        if let Some(e) = self.episodes {
            s.set("run.episodes", &toml::Value::Integer(e))?;
        }
        for o in &self.overrides {
            s.apply_override(o)?;
        }
        if s.run.task != task || s.run.method != method {
            return Err(ConfigError::Inconsistent(format!(
                "the settings change the run's task or method ({} / {} -> {} / {}); choose them with --task and --method",
                task, method, s.run.task, s.run.method
            )));
        }
        s.check()
    }
}

/// Checked settings for a task and method: presets, then an optional config file,
/// then `key=value` overrides, then validation.
pub fn settings_for(
    task: &str,
    method: &str,
    profile: Profile,
    file: Option<&Path>,
    overrides: &[String],
) -> Result<Settings, ConfigError> {
    SettingsRequest {
        task: Some(task.to_string()),
        method: Some(method.to_string()),
        profile,
        config: file.map(Path::to_path_buf),
        overrides: overrides.to_vec(),
        ..SettingsRequest::default()
    }
    .resolve()
}

/// Trains one run into `<out>/<task>/<method>/seed<seed>`: builds every piece first
/// (so bad settings leave no folder), creates the folder (refusing an existing one
/// unless `force`, which keeps the old one aside), and runs the schedule with
/// `observer` seeing every episode. Returns the folder and the summary.
pub fn train_run(
    settings: Settings,
    out: &Path,
    force: bool,
    observer: &mut dyn Sink,
) -> Result<(PathBuf, Summary), TrainError> {
    let run = settings.run();
    let path = run_path(out, run.task.name(), &settings.label(), run.seed);
    let mut trainer = Trainer::new(settings.clone())?;
    // Before anything is written: a live writer of the folder refuses this one.
    let lock = crate::runs::RunLock::acquire(&path)?;
    let mut dir = RunDir::create(
        lock,
        &path,
        &settings.to_toml(),
        trainer.env().spec(),
        force,
        settings.run().save_visited,
    )?;
    let summary = trainer.run_into(&mut dir, observer)?;
    Ok((path, summary))
}

/// Continues the interrupted run in `dir` from its `checkpoint.bin`, under the
/// settings of its `config.toml`, to the end of its schedule; the folder ends as an
/// uninterrupted run's would. Fails, saying why, when the run finished, has no
/// checkpoint yet, or its files disagree with the checkpoint.
pub fn resume_run(dir: &Path, observer: &mut dyn Sink) -> Result<Summary, TrainError> {
    let mut r = reopen(dir, None)?;
    r.trainer.run_into(&mut r.run_dir, observer)
}

/// Continues the run in `dir`, finished or interrupted, from its `checkpoint.bin` to
/// `episodes` episodes in all (more than it has done), under its other settings. The
/// result equals a run started with that many episodes: the schedules depend on the
/// episode index, not on the total. The old `config.toml` and `summary.json` are kept
/// beside the new ones (`config.episodes-N.toml`, `summary.episodes-N.json`).
pub fn extend_run(
    dir: &Path,
    episodes: usize,
    observer: &mut dyn Sink,
) -> Result<Summary, TrainError> {
    let mut r = reopen(dir, Some(episodes))?;
    r.trainer.run_into(&mut r.run_dir, observer)
}

/// `path` with `.episodes-N` before its extension, or with a counter after it when
/// that name is taken.
fn aside_name(path: &Path, episodes: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut k = 0;
    loop {
        let suffix = if k == 0 {
            String::new()
        } else {
            format!("-{k}")
        };
        let name = format!("{stem}.episodes-{episodes}{suffix}.{ext}");
        let candidate = path.with_file_name(name);
        if !candidate.exists() {
            return candidate;
        }
        k += 1;
    }
}

/// The output root of run folder `dir` (`<root>/<task>/<method>/seed<N>`).
fn run_root(dir: &Path) -> PathBuf {
    dir.ancestors()
        .nth(3)
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

/// Removes the `*.tmp` files of atomic writes (of `.toml`, `.json` and `.bin` files) a
/// stopped writer left in `dir` (the caller holds the folder's lock, so no live
/// writer owns them).
fn remove_stale_temporaries(dir: &Path) -> Result<(), TrainError> {
    let io = |e: std::io::Error| {
        TrainError::from(crate::runs::RunDirError::Io {
            path: dir.display().to_string(),
            source: e,
        })
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let p = entry.map_err(io)?.path();
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
        let ours = name.is_some_and(|n| {
            [".toml.tmp", ".json.tmp", ".bin.tmp"]
                .iter()
                .any(|x| n.ends_with(x))
        });
        if ours && p.is_file() {
            std::fs::remove_file(&p).map_err(io)?;
        }
    }
    Ok(())
}

/// A run folder opened to continue: its trainer and folder, the count of a stopped
/// extension it finishes, and notes for the log.
struct Reopened {
    trainer: Trainer,
    run_dir: RunDir,
    finishing: Option<usize>,
    notes: Vec<String>,
}

/// The trainer and folder of an interrupted run, ready to continue; with `extend`,
/// of a finished or interrupted one, set to run to that many episodes. An extension
/// that was stopped while setting up (its `extension.toml` left) is finished without
/// `extend`; returns the episode count it finishes, if any.
fn reopen(dir: &Path, extend: Option<usize>) -> Result<Reopened, TrainError> {
    use crate::runs::{is_finished, load_run, Checkpoint, CHECKPOINT_FILE, CONFIG_FILE};
    use crate::runs::{EXTENSION_FILE, SUMMARY_FILE};
    let bad = |reason: String| TrainError::Resume {
        path: dir.display().to_string(),
        reason,
    };
    if !dir.join(CONFIG_FILE).is_file() {
        return Err(bad(format!("it is not a run folder (no {CONFIG_FILE})")));
    }
    // Before anything is read to continue: a live writer of the folder refuses this one.
    let lock = crate::runs::RunLock::acquire(dir)?;
    remove_stale_temporaries(dir)?;
    // An extension stopped while it was setting up recorded its episode count first.
    let marker = dir.join(EXTENSION_FILE);
    let pending = match std::fs::read_to_string(&marker) {
        Ok(t) => Some(settings::run_episodes(&t).ok_or_else(|| {
            bad(format!(
                "{EXTENSION_FILE} (an extension's episode count) does not hold `[run] episodes = N`; give --episodes N to finish the extension"
            ))
        })?),
        Err(_) => None,
    };
    let finishing = extend.is_none().then_some(pending).flatten();
    let extend = extend.or(pending);
    let finished = is_finished(dir);
    if finished && extend.is_none() {
        return Err(bad(
            "the run finished (summary.json exists); give --episodes N to extend it to N episodes, or start a new one with another --out or --seed"
                .into(),
        ));
    }
    let ck_path = dir.join(CHECKPOINT_FILE);
    if ck_path.exists() && !ck_path.is_file() {
        return Err(bad(format!(
            "its {CHECKPOINT_FILE} is not a file (a folder or another kind of entry): move it away; the run's checkpoint was never written there"
        )));
    }
    if !ck_path.is_file() {
        return Err(bad(format!(
            "it has no {CHECKPOINT_FILE} yet (the run stopped before its first checkpoint, run.checkpoint_every episodes in, or ran with run.checkpoint = false); start it again (the old folder kept aside) with `doie train --config {} --out {} --force`",
            dir.join(CONFIG_FILE).display(),
            run_root(dir).display()
        )));
    }
    let checkpoint = Checkpoint::read(&ck_path)?;
    let done = checkpoint.episode as usize;
    // A config.toml from a machine with more cores may ask for more threads than this
    // one allows; the count changes no result, so this resume uses every core.
    let mut notes = Vec::new();
    let mut overrides = Vec::new();
    let threads = settings::read_file(&dir.join(CONFIG_FILE))
        .ok()
        .and_then(|t| t.get("run")?.get("threads")?.as_integer());
    let cores = crate::nn::parallel::available_cores();
    if let Some(t) = threads.filter(|&t| usize::try_from(t).is_ok_and(|t| t > 4 * cores)) {
        notes.push(format!(
            "run.threads = {t} in config.toml is more than 4 times this machine's {cores} cores; this resume uses every core (the count changes no result)"
        ));
        overrides.push("run.threads=0".to_string());
    }
    let request = |episodes: Option<usize>| SettingsRequest {
        config: Some(dir.join(CONFIG_FILE)),
        episodes: episodes.map(|n| i64::try_from(n).unwrap_or(i64::MAX)),
        overrides: overrides.clone(),
        ..SettingsRequest::default()
    };
    // Extending, the checkpoint is checked against config.toml with the checkpoint's
    // own episode count (an extension interrupted before its first checkpoint leaves
    // the two apart).
    let check_episodes = extend.and_then(|_| settings::run_episodes(&checkpoint.settings));
    let settings = request(check_episodes)
        .resolve()
        .map_err(|e| bad(e.to_string()))?;
    // An extension of a finished run stopped after setting its summary aside, before
    // anything recorded the new count (a version without extension.toml): resuming
    // would finish the shorter run, so the command that extends it is named.
    let aside_summary = dir.join(format!("summary.episodes-{done}.json"));
    if extend.is_none() && settings.run().episodes == done && aside_summary.is_file() {
        return Err(bad(format!(
            "an extension of this finished {done}-episode run was stopped before it recorded its new count (summary.json is set aside as {}); finish it with `doie train --resume {} --episodes N` (N the count it was extended to), or keep the {done} episodes by renaming that file back to {SUMMARY_FILE}",
            aside_summary.display(),
            dir.display()
        )));
    }
    if let Some(n) = extend {
        if n <= done {
            return Err(bad(format!(
                "it has {done} episodes done; --episodes must be more than that to extend it"
            )));
        }
        let own = settings.run().episodes;
        if n < own {
            return Err(bad(format!(
                "--episodes {n} is below the run's own {own} episodes: extending does not shorten a run"
            )));
        }
    }
    let mut data = load_run(dir)?;
    data.rows.truncate(done);
    let what = ck_path.display().to_string();
    let mut trainer = Trainer::resume(settings.clone(), &checkpoint, data.rows, &what)?;
    let save_visited = settings.run().save_visited;
    // Every file the run continues is checked (and cut to the checkpoint) before the
    // extension writes anything.
    let run_dir = RunDir::reopen(lock, dir, done, save_visited)?;
    if let Some(n) = extend {
        let longer = request(Some(n)).resolve().map_err(|e| bad(e.to_string()))?;
        let config = dir.join(CONFIG_FILE);
        let old_text = std::fs::read(&config).map_err(|e| {
            TrainError::from(crate::runs::RunDirError::Io {
                path: config.display().to_string(),
                source: e,
            })
        })?;
        let old = settings::run_episodes(&String::from_utf8_lossy(&old_text));
        use crate::runs::checkpoint::write_atomic;
        // In an order that leaves the folder resumable after a stop at any step: the
        // new count recorded first (a plain resume then finishes the extension); the
        // old summary aside (a finished run's `done` is its episode count), so no
        // stale summary marks the folder finished; a copy of the old config aside
        // (unless a stopped extension already replaced it), the new config in its
        // place atomically; the checkpoint under the new count; the record last.
        write_atomic(&marker, format!("[run]\nepisodes = {n}\n").as_bytes())?;
        if finished {
            let summary = dir.join(SUMMARY_FILE);
            std::fs::rename(&summary, aside_name(&summary, done)).map_err(|e| {
                TrainError::from(crate::runs::RunDirError::Io {
                    path: summary.display().to_string(),
                    source: e,
                })
            })?;
        }
        if let Some(old) = old.filter(|&o| o != n) {
            write_atomic(&aside_name(&config, old), &old_text)?;
        }
        write_atomic(&config, longer.to_toml().as_bytes())?;
        trainer.settings = longer;
        trainer.checkpoint().write(&ck_path)?;
        std::fs::remove_file(&marker).map_err(|e| {
            TrainError::from(crate::runs::RunDirError::Io {
                path: marker.display().to_string(),
                source: e,
            })
        })?;
    }
    if let Some(n) = finishing {
        notes.push(format!(
            "finishing the extension to {n} episodes that was stopped while it set up"
        ));
    }
    Ok(Reopened {
        trainer,
        run_dir,
        finishing,
        notes,
    })
}

/// What `doie train` is asked for.
#[derive(Debug, Clone, Default)]
pub struct TrainRequest {
    /// Where the settings come from.
    pub settings: SettingsRequest,
    /// Output root; the run goes to `out/<task>/<method>/seed<seed>`.
    pub out: PathBuf,
    /// Start again over an existing folder (kept aside, not deleted).
    pub force: bool,
    /// No progress bar.
    pub quiet: bool,
    /// Continue this interrupted run folder instead (the other fields are unused, but
    /// `settings.episodes`, which extends the run, finished or not, to that many).
    pub resume: Option<PathBuf>,
}

/// `doie train`: resolves the settings, trains with a progress bar and logs to
/// `log` (notes, the start and the end); returns the run folder.
pub fn train_command(
    req: &TrainRequest,
    log: &mut dyn std::io::Write,
) -> Result<PathBuf, Box<dyn std::error::Error + Send + Sync>> {
    if let Some(dir) = &req.resume {
        // A count below 1 is refused by the check against the episodes done.
        let extend = req
            .settings
            .episodes
            .map(|n| usize::try_from(n).unwrap_or(0));
        let Reopened {
            mut trainer,
            mut run_dir,
            finishing,
            notes,
        } = reopen(dir, extend)?;
        let run = trainer.settings().run().clone();
        for note in notes {
            writeln!(log, "doie: note: {note}")?;
        }
        writeln!(
            log,
            "doie: {} {} / {} / seed {} in {} after episode {} of {}",
            if extend.is_some() || finishing.is_some() {
                "extending"
            } else {
                "resuming"
            },
            run.task,
            run.method,
            run.seed,
            dir.display(),
            trainer.episodes_done(),
            run.episodes
        )?;
        let mut bar = progress::Progress::new(run.episodes as u64, req.quiet)
            .resuming(trainer.episodes_done(), trainer.steps_done());
        let summary = trainer.run_into(&mut run_dir, &mut bar)?;
        bar.done();
        warn_divergence(&summary, log)?;
        writeln!(log, "doie: {}", crate::report::finished_line(&summary))?;
        return Ok(dir.clone());
    }
    let settings = req.settings.resolve()?;
    for note in settings.notes() {
        writeln!(log, "doie: note: {note}")?;
    }
    let run = settings.run().clone();
    writeln!(
        log,
        "doie: training {} / {} / seed {} for {} episodes into {}",
        run.task,
        run.method,
        run.seed,
        run.episodes,
        req.out.display()
    )?;
    let mut bar = progress::Progress::new(run.episodes as u64, req.quiet);
    let (path, summary) = train_run(settings, &req.out, req.force, &mut bar)?;
    bar.done();
    warn_divergence(&summary, log)?;
    writeln!(log, "doie: {}", crate::report::finished_line(&summary))?;
    Ok(path)
}

/// The warning of a run that diverged and went on (`run.on_divergence = "warn"`).
fn warn_divergence(summary: &Summary, log: &mut dyn std::io::Write) -> std::io::Result<()> {
    match summary.diverged_at {
        Some(e) => writeln!(
            log,
            "doie: warning: training diverged at episode {e} (a non-finite loss or Q) and went on (run.on_divergence = \"warn\"); the numbers after it are not to be trusted: lower agent.lr_value or agent.lr_location, or clip rewards harder (agent.reward_clip)"
        ),
        None => Ok(()),
    }
}
