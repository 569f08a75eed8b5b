//! `doie reproduce <figure>`: the paper's figures 2 to 8 (and the runs its claims rest
//! on) as sweeps with the paper's tasks, methods, seeds and budgets, their cost before
//! they start, and their figures and tables after.
//!
//! A figure is a [`Plan`] of [`Group`]s, each one sweep ([`super::sweep`]) into a
//! folder under the output root: the runs figures share (figures 2, 3 and 4 draw the
//! same PointMaze runs) land in the same folders and run once; finished runs are
//! skipped and interrupted ones resume, so a reproduction continues where it stopped.
//! `scale` shrinks episodes and seeds for a quick look; scaled runs go to their own
//! folder (`scale-<s>`), and every figure drawn from them says so in its title.

use std::path::{Path, PathBuf};

use super::presets::Profile;
use super::settings::Settings;
use super::SettingsRequest;

pub use crate::plot::paper::Figure;

/// The paper's comparison set on the control suite (and, with OMEGA, on PointMaze:
/// [`POINTMAZE_METHODS`]).
pub const ALL_METHODS: &[&str] = &[
    "doie", "e-greedy", "random", "opt-bias", "rnd", "mpe", "opiq",
];
/// The paper's comparison set on PointMaze (figures 2 to 4): [`ALL_METHODS`] and OMEGA,
/// which is goal-conditioned and runs on PointMaze only.
pub const POINTMAZE_METHODS: &[&str] = &[
    "doie", "e-greedy", "random", "opt-bias", "rnd", "mpe", "opiq", "omega",
];
/// Figure 5's filter radii (PointMaze's preset is 0.001).
pub const FIG5_EPSILONS: &[f64] = &[0.0, 0.001, 0.003, 0.01, 0.03, 0.1];
/// The control suite tasks of figure 6.
pub const DMC_TASKS: &[&str] = &["pendulum", "acrobot", "ball_in_cup", "hopper"];

/// One sweep of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Tasks.
    pub tasks: Vec<String>,
    /// Methods.
    pub methods: Vec<String>,
    /// Base agent (None: RBFDQN).
    pub agent: Option<String>,
    /// Seeds `0..seeds`.
    pub seeds: u64,
    /// Training episodes of each run.
    pub episodes: usize,
    /// Settings of every run of the group.
    pub overrides: Vec<String>,
    /// Folder under the plan's root.
    pub subdir: String,
}

/// The runs of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The figure.
    pub figure: Figure,
    /// The scale (1: the paper's budgets).
    pub scale: f64,
    /// The sweeps.
    pub groups: Vec<Group>,
}

/// What keeps a figure's plan from being made or measured.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// `--scale` out of (0, 1].
    #[error("--scale {0} is out of range: give a number in (0, 1] (1 = the paper's budgets)")]
    Scale(f64),
    /// `--scale` names a folder longer than a file name can be.
    #[error("--scale {scale:e} names the folder {start}… ({len} characters), longer than a file name can be ({MAX_NAME}): give a scale with fewer digits, e.g. 0.001")]
    ScaleName {
        /// The scale.
        scale: f64,
        /// The folder name's start.
        start: String,
        /// Its length.
        len: usize,
    },
    /// A run's settings do not resolve.
    #[error("{task} / {method}: {source}")]
    Settings {
        /// The task.
        task: String,
        /// The method.
        method: String,
        /// Why.
        source: Box<super::ConfigError>,
    },
    /// A run's parts could not be built to measure it.
    #[error(transparent)]
    Build(#[from] super::build::BuildError),
}

fn strings(xs: &[&str]) -> Vec<String> {
    xs.iter().map(|s| s.to_string()).collect()
}

/// The longest file name most file systems hold (bytes).
const MAX_NAME: usize = 255;

/// The folder of a scaled plan's runs.
fn scale_folder(scale: f64) -> String {
    format!("scale-{scale}")
}

/// `n * scale` rounded, at least `min`.
fn scaled(n: usize, scale: f64, min: usize) -> usize {
    ((n as f64 * scale).round() as usize)
        .max(min)
        .min(n.max(min))
}

impl Plan {
    /// The plan of `figure` at `scale` in (0, 1] (1: the paper's episodes and seeds;
    /// smaller: `episodes * scale` and `seeds * scale`, at least 2 seeds).
    pub fn new(figure: Figure, scale: f64) -> Result<Plan, ReproduceError> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(ReproduceError::Scale(scale));
        }
        // The runs go to `scale-<s>/`: the name must be one a file system can hold.
        let name = scale_folder(scale);
        if name.len() > MAX_NAME {
            return Err(ReproduceError::ScaleName {
                scale,
                start: name[..24].to_string(),
                len: name.len(),
            });
        }
        let g = |tasks: &[&str],
                 methods: &[&str],
                 agent: Option<&str>,
                 seeds: usize,
                 episodes: usize| Group {
            tasks: strings(tasks),
            methods: strings(methods),
            agent: agent.map(String::from),
            seeds: scaled(seeds, scale, 2) as u64,
            episodes: scaled(episodes, scale, 1),
            overrides: Vec::new(),
            subdir: String::new(),
        };
        let maze = || g(&["pointmaze"], POINTMAZE_METHODS, None, 5, 2000);
        let fig5 = || {
            FIG5_EPSILONS
                .iter()
                .map(|e| Group {
                    overrides: vec![format!("explore.doie.epsilon={e}")],
                    subdir: format!("fig5/eps-{e}"),
                    ..g(&["pointmaze"], &["doie"], None, 3, 500)
                })
                .collect::<Vec<_>>()
        };
        let dmc = || g(DMC_TASKS, ALL_METHODS, None, 8, 300);
        let car = || {
            g(
                &["mountaincar"],
                &[
                    "doie",
                    "doie-shaped",
                    "doie-antishaped",
                    "reward-shaping",
                    "opt-bias",
                    "e-greedy",
                ],
                None,
                10,
                200,
            )
        };
        let td3 = || {
            let methods: Vec<&str> = ALL_METHODS
                .iter()
                .copied()
                .filter(|m| *m != "random")
                .collect();
            g(&["hopper"], &methods, Some("td3"), 5, 300)
        };
        let groups = match figure {
            Figure::F2 | Figure::F3 | Figure::F4 => vec![maze()],
            Figure::F5 => fig5(),
            Figure::F6 => vec![dmc()],
            Figure::F7 => vec![car()],
            Figure::F8 => vec![td3()],
            Figure::Claims => {
                let mut v = vec![maze()];
                v.extend(fig5());
                v.push(dmc());
                v.push(car());
                v
            }
        };
        Ok(Plan {
            figure,
            scale,
            groups,
        })
    }

    /// Where the plan's runs go under `out` (scaled plans apart from full ones).
    pub fn root(&self, out: &Path) -> PathBuf {
        if self.scale == 1.0 {
            out.to_path_buf()
        } else {
            out.join(scale_folder(self.scale))
        }
    }

    /// A group's episodes for (task, method) under `profile`: the group's, stretched by
    /// the profile's run length over the paper's where the presets differ (the
    /// release's OPIQ runs 600 episodes on Pendulum, the paper 300).
    fn episodes_under(
        &self,
        g: &Group,
        task: &str,
        method: &str,
        profile: Profile,
    ) -> Result<usize, ReproduceError> {
        if profile == Profile::Paper {
            return Ok(g.episodes);
        }
        let preset = |profile| {
            SettingsRequest {
                task: Some(task.to_string()),
                method: Some(method.to_string()),
                agent: g.agent.clone(),
                profile,
                ..SettingsRequest::default()
            }
            .resolve()
            .map(|s| s.run().episodes)
            .map_err(|e| ReproduceError::Settings {
                task: task.to_string(),
                method: method.to_string(),
                source: Box::new(e),
            })
        };
        let (paper, this) = (preset(Profile::Paper)?, preset(profile)?);
        Ok(if paper == this || paper == 0 {
            g.episodes
        } else {
            ((g.episodes * this) as f64 / paper as f64).round().max(1.0) as usize
        })
    }

    /// The sweeps of group `g`: one, or under a profile whose presets lengthen some
    /// runs (the release's OPIQ), one per (task, method) with its own episodes.
    fn sweeps(
        &self,
        g: &Group,
        req: &ReproduceRequest,
        root: &Path,
    ) -> Result<Vec<super::sweep::SweepRequest>, ReproduceError> {
        let mut pairs = Vec::new();
        for t in &g.tasks {
            for m in &g.methods {
                pairs.push((
                    t.clone(),
                    m.clone(),
                    self.episodes_under(g, t, m, req.profile)?,
                ));
            }
        }
        let whole = g.sweep(req, root);
        if pairs.iter().all(|p| p.2 == g.episodes) {
            return Ok(vec![whole]);
        }
        Ok(pairs
            .into_iter()
            .map(|(t, m, e)| super::sweep::SweepRequest {
                tasks: vec![t],
                methods: vec![m],
                episodes: Some(e as i64),
                ..whole.clone()
            })
            .collect())
    }

    /// The folder of every run of the plan under `root` (the plan's root) with its
    /// group's episodes.
    pub fn run_dirs(&self, root: &Path) -> Vec<(PathBuf, usize)> {
        let mut out = Vec::new();
        for g in &self.groups {
            let agent = g.agent.as_deref().unwrap_or("rbfdqn");
            for t in &g.tasks {
                for m in &g.methods {
                    let label = crate::runs::layout::label(agent, m);
                    for seed in 0..g.seeds {
                        let dir =
                            crate::runs::layout::run_path(&root.join(&g.subdir), t, &label, seed);
                        out.push((dir, g.episodes));
                    }
                }
            }
        }
        out
    }

    /// (runs planned, runs finished under `root` with at least their group's episodes).
    pub fn kept(&self, root: &Path) -> (usize, usize) {
        let dirs = self.run_dirs(root);
        let kept = dirs.iter().filter(|(d, e)| finished_with(d, *e)).count();
        (dirs.len(), kept)
    }

    /// What a scaled figure says in its title (None at scale 1).
    pub fn caption(&self) -> Option<String> {
        (self.scale != 1.0).then(|| {
            let g = &self.groups[0];
            format!(
                "quick look at scale {}: {} episodes, {} seeds per method (the paper's budgets scaled)",
                self.scale, g.episodes, g.seeds
            )
        })
    }

    /// Every run's settings: (group index, task, method, seed) and its settings.
    pub fn settings(&self, profile: Profile) -> Result<Vec<(usize, Settings)>, ReproduceError> {
        let mut out = Vec::new();
        for (i, g) in self.groups.iter().enumerate() {
            for t in &g.tasks {
                for m in &g.methods {
                    let episodes = self.episodes_under(g, t, m, profile)?;
                    for seed in 0..g.seeds {
                        let s = SettingsRequest {
                            task: Some(t.clone()),
                            method: Some(m.clone()),
                            agent: g.agent.clone(),
                            profile,
                            seed: Some(seed as i64),
                            episodes: Some(episodes as i64),
                            overrides: g.overrides.clone(),
                            ..SettingsRequest::default()
                        }
                        .resolve()
                        .map_err(|e| ReproduceError::Settings {
                            task: t.clone(),
                            method: m.clone(),
                            source: Box::new(e),
                        })?;
                        out.push((i, s));
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Whether the run in `dir` finished with at least `episodes` episodes.
pub fn finished_with(dir: &Path, episodes: usize) -> bool {
    std::fs::read_to_string(dir.join(crate::runs::layout::SUMMARY_FILE))
        .ok()
        .and_then(|t| serde_json::from_str::<crate::metrics::Summary>(&t).ok())
        .is_some_and(|s| s.episodes >= episodes)
}

/// The measured cost of one kind of run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Seconds per agent update (explorer hooks included), at the start of a run.
    pub update: f64,
    /// Seconds per environment step, acting included.
    pub step: f64,
}

impl Cost {
    /// Seconds of one run of `s` at this cost: its updates, and its training and
    /// evaluation steps (every episode taken at the limit, an upper bound).
    pub fn run_seconds(&self, s: &Settings) -> f64 {
        let run = s.run();
        let episodes = run.episodes as f64;
        let updates = if s.agent().kind == super::settings::AgentKind::Random {
            0.0
        } else if s.omega().updates_per_step && s.agent().kind == super::settings::AgentKind::Ddpg {
            s.env().max_episode_steps as f64
        } else {
            run.updates_per_episode as f64
        };
        let steps = s.env().max_episode_steps as f64 * (1 + run.eval_episodes) as f64;
        episodes * (updates * self.update + steps * self.step)
    }
}

/// Measures the cost of runs of `s` on this machine, on one thread: a few updates on
/// a batch of random transitions after an episode's worth of random state-actions
/// observed, and a few hundred acting-and-stepping steps. The knownness of a real run
/// grows with its covering set, so this is the cost at the start of a run.
pub fn measure(s: &Settings) -> Result<Cost, ReproduceError> {
    use crate::explore::Phase;
    use crate::replay::{Batch, Episode};
    use rand::Rng as _;
    crate::nn::parallel::set_threads(1);
    let env = super::build::build_env(s)?;
    let spec = env.spec().clone();
    let mut agent = super::build::build_agent(s, &spec)?;
    let mut explorer = super::build::build_explorer(s, &spec)?;
    let (o, a) = (spec.obs_dim, spec.act_dim);
    // A goal-conditioned agent (MEGA, OMEGA) sees the state and a goal.
    let g = match s.agent().kind {
        super::settings::AgentKind::Ddpg => {
            crate::env::goal::GoalView::of(s.task()).map_or(0, |v| v.dim)
        }
        _ => 0,
    };
    let mut rng = crate::rng::stream(0, "reproduce-cost");
    let mut ep = Episode::new(o, a);
    for _ in 0..spec.max_episode_steps.min(1000) {
        let st: Vec<f32> = (0..o).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let ac: Vec<f32> = (0..a).map(|_| rng.gen_range(-1.0..1.0)).collect();
        ep.push(&st, &ac, 0.0, &st, false);
    }
    explorer.observe_episode(&ep);
    let mut batch = Batch::new(s.replay().batch_size, o + g, a);
    for x in batch.states.iter_mut().chain(batch.next_states.iter_mut()) {
        *x = rng.gen_range(-1.0..1.0);
    }
    for x in &mut batch.actions {
        *x = rng.gen_range(-1.0..1.0);
    }
    let mut update = 0.0;
    if agent.learns() {
        agent.update(&batch, explorer.as_mut());
        // At least 3 updates and a quarter of a second.
        let t = std::time::Instant::now();
        let mut n = 0;
        while n < 3 || (t.elapsed().as_secs_f64() < 0.25 && n < 200) {
            agent.update(&batch, explorer.as_mut());
            n += 1;
        }
        update = t.elapsed().as_secs_f64() / n as f64;
    }
    let mut env = env;
    let widen = |x: Vec<f64>| -> Vec<f32> {
        let mut v: Vec<f32> = x.iter().map(|&x| x as f32).collect();
        v.resize(o + g, 0.0);
        v
    };
    let mut obs: Vec<f32> = widen(env.reset(Some(0)));
    let mut act = vec![0f32; a];
    let n = 200;
    let t = std::time::Instant::now();
    for _ in 0..n {
        agent.act(&obs, explorer.as_mut(), Phase::Act, &mut act);
        let act64: Vec<f64> = act.iter().map(|&x| f64::from(x)).collect();
        let r = env.step(&act64);
        obs = widen(if r.terminated || r.truncated {
            env.reset(None)
        } else {
            r.obs
        });
    }
    Ok(Cost {
        update,
        step: t.elapsed().as_secs_f64() / n as f64,
    })
}

/// Wall time of `runs` (seconds each) on `jobs` cores: longest first, each to the
/// first free core.
pub fn wall_seconds(runs: &[f64], jobs: usize) -> f64 {
    let mut sorted = runs.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let mut cores = vec![0.0f64; jobs.max(1)];
    for r in sorted {
        let i = (0..cores.len())
            .min_by(|&a, &b| cores[a].total_cmp(&cores[b]))
            .expect("at least one core");
        cores[i] += r;
    }
    cores.into_iter().fold(0.0, f64::max)
}

/// What `doie reproduce` is asked for.
#[derive(Debug, Clone)]
pub struct ReproduceRequest {
    /// The figure.
    pub figure: Figure,
    /// Budget scale in (0, 1].
    pub scale: f64,
    /// Runs at once.
    pub jobs: usize,
    /// Output root.
    pub out: PathBuf,
    /// Preset profile.
    pub profile: Profile,
    /// Write a Slurm array script here instead of running.
    pub slurm: Option<PathBuf>,
    /// Slurm time limit per run.
    pub slurm_time: String,
    /// Slurm memory per run.
    pub slurm_mem: String,
    /// Print the plan and its cost only.
    pub plan_only: bool,
}

fn hours(s: f64) -> String {
    if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else if s < 60.0 {
        format!("{s:.0} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

impl Group {
    fn sweep(&self, req: &ReproduceRequest, root: &Path) -> super::sweep::SweepRequest {
        super::sweep::SweepRequest {
            tasks: self.tasks.clone(),
            methods: self.methods.clone(),
            seeds: format!("0-{}", self.seeds.saturating_sub(1)),
            jobs: req.jobs,
            agent: self.agent.clone(),
            out: root.join(&self.subdir),
            episodes: Some(self.episodes as i64),
            profile: req.profile,
            overrides: self.overrides.clone(),
            slurm: None,
            slurm_time: req.slurm_time.clone(),
            slurm_mem: req.slurm_mem.clone(),
        }
    }
}

/// `doie reproduce`: prints the plan with its measured cost, then runs it (or writes
/// its Slurm script), draws the figure into `<root>/figures/` and prints its table
/// (for `claims`, the claims table) to `out`.
pub fn execute(
    req: &ReproduceRequest,
    exe: &Path,
    log: &mut dyn std::io::Write,
    out: &mut dyn std::io::Write,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    use crate::choice::Choice as _;
    let plan = Plan::new(req.figure, req.scale)?;
    let root = plan.root(&req.out);
    let all = plan.settings(req.profile)?;
    let name = req.figure.name();
    let budgets = match plan.caption() {
        Some(c) => c,
        None => "the paper's budgets".into(),
    };
    writeln!(
        log,
        "doie: {name} ({budgets}): {} runs into {}",
        all.len(),
        root.display()
    )?;
    // One measurement per kind of run.
    let mut costs: std::collections::BTreeMap<(String, String), Cost> = Default::default();
    let mut per_run = Vec::with_capacity(all.len());
    for (_, s) in &all {
        let key = (s.task().to_string(), s.label());
        let c = match costs.get(&key) {
            Some(c) => *c,
            None => {
                let c = measure(s)?;
                costs.insert(key, c);
                c
            }
        };
        per_run.push(c.run_seconds(s));
    }
    for (i, g) in plan.groups.iter().enumerate() {
        let secs: f64 = all
            .iter()
            .zip(&per_run)
            .filter(|((gi, _), _)| *gi == i)
            .map(|(_, t)| t)
            .sum();
        writeln!(
            log,
            "  {} x {} x {} seeds x {} episodes{}{} -> {}: {:.1} core-hours",
            g.tasks.join(","),
            g.methods.join(","),
            g.seeds,
            g.episodes,
            g.agent
                .as_ref()
                .map(|a| format!(", agent {a}"))
                .unwrap_or_default(),
            if g.overrides.is_empty() {
                String::new()
            } else {
                format!(", {}", g.overrides.join(" "))
            },
            root.join(&g.subdir).display(),
            secs / 3600.0
        )?;
    }
    for ((task, label), c) in &costs {
        let one = all
            .iter()
            .zip(&per_run)
            .find(|((_, s), _)| s.task().to_string() == *task && s.label() == *label)
            .map(|(_, t)| *t)
            .unwrap_or(0.0);
        writeln!(
            log,
            "    {task} / {label}: {} per update, {} per step: {} per run",
            hours(c.update),
            hours(c.step),
            hours(one)
        )?;
    }
    let total: f64 = per_run.iter().sum();
    writeln!(
        log,
        "  estimate: {:.1} core-hours, about {} on {} jobs (measured per update at the start of a run on one thread; DOIE's knownness grows with its covering set, so long DOIE runs take longer)",
        total / 3600.0,
        hours(wall_seconds(&per_run, req.jobs)),
        req.jobs
    )?;
    // Runs already finished under the root (a results folder, or an earlier
    // reproduction), each with its own episodes (the profile's).
    let done: Vec<bool> = all
        .iter()
        .map(|(gi, s)| {
            let sub = root.join(&plan.groups[*gi].subdir);
            let dir =
                crate::runs::layout::run_path(&sub, s.task().name(), &s.label(), s.run().seed);
            finished_with(&dir, s.run().episodes)
        })
        .collect();
    let kept = done.iter().filter(|d| **d).count();
    if kept > 0 {
        let rest: Vec<f64> = per_run
            .iter()
            .zip(&done)
            .filter(|(_, d)| !**d)
            .map(|(t, _)| *t)
            .collect();
        writeln!(
            log,
            "  already finished under {}: {kept} of {} runs; the rest: {:.1} core-hours, about {} on {} jobs",
            root.display(),
            done.len(),
            rest.iter().sum::<f64>() / 3600.0,
            hours(wall_seconds(&rest, req.jobs)),
            req.jobs
        )?;
    }
    if req.plan_only {
        return Ok(());
    }
    if let Some(path) = &req.slurm {
        let mut tasks = Vec::new();
        for g in &plan.groups {
            let sub = g.subdir.clone();
            for sw in plan.sweeps(g, req, Path::new(""))? {
                tasks.extend(super::sweep::slurm_tasks_under(&sw, &sub)?);
            }
        }
        super::sweep::write_slurm(path, &tasks, &req.slurm_time, &req.slurm_mem, &root, log)?;
        return Ok(());
    }
    let mut failed = None;
    for g in &plan.groups {
        for sw in plan.sweeps(g, req, &root)? {
            match super::sweep::execute(&sw, exe, log) {
                Ok(()) => {}
                Err(e @ super::sweep::SweepError::Failed { .. }) => failed = Some(e),
                Err(e) => return Err(e.into()),
            }
        }
    }
    if req.figure == Figure::Claims {
        let (text, skipped) = crate::report::claims::claims_text(&root)?;
        for e in skipped {
            writeln!(log, "{}", e.log_line())?;
        }
        write!(out, "{text}")?;
    } else {
        let figures = root.join("figures");
        for f in crate::plot::paper::draw(req.figure, &root, plan.caption().as_deref(), &figures)? {
            writeln!(out, "{}", f.display())?;
        }
        for g in &plan.groups {
            let dir = root.join(&g.subdir);
            let own = crate::runs::own_runs(&dir, crate::runs::load_nonempty(&dir)?.runs);
            let label = |m: &String| crate::runs::label(g.agent.as_deref().unwrap_or("rbfdqn"), m);
            let runs: Vec<_> = own
                .into_iter()
                .filter(|r| {
                    g.tasks.contains(&r.task) && g.methods.iter().any(|m| label(m) == r.method)
                })
                .collect();
            if plan.groups.len() > 1 {
                let what = if g.overrides.is_empty() {
                    g.subdir.clone()
                } else {
                    g.overrides.join(" ")
                };
                writeln!(out, "\n{what}:")?;
            }
            write!(
                out,
                "{}",
                crate::report::markdown_table(&crate::report::summarise(&runs))
            )?;
        }
    }
    match failed {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_have_the_papers_budgets_and_scale_down() {
        let p = Plan::new(Figure::F2, 1.0).unwrap();
        assert_eq!(p.groups.len(), 1);
        let g = &p.groups[0];
        assert_eq!((g.seeds, g.episodes, g.methods.len()), (5, 2000, 8));
        assert!(g.methods.iter().any(|m| m == "omega"), "figure 2 has OMEGA");
        let f6 = Plan::new(Figure::F6, 1.0).unwrap();
        assert!(
            !f6.groups[0].methods.iter().any(|m| m == "omega"),
            "PointMaze only"
        );
        assert_eq!(p.caption(), None);
        let q = Plan::new(Figure::F2, 0.1).unwrap();
        assert_eq!((q.groups[0].seeds, q.groups[0].episodes), (2, 200));
        assert!(q.caption().unwrap().contains("200 episodes, 2 seeds"));
        assert_ne!(q.root(Path::new("r")), p.root(Path::new("r")));
        let f5 = Plan::new(Figure::F5, 1.0).unwrap();
        assert_eq!(f5.groups.len(), FIG5_EPSILONS.len());
        assert_eq!(f5.groups[1].overrides, vec!["explore.doie.epsilon=0.001"]);
        let f8 = Plan::new(Figure::F8, 1.0).unwrap();
        assert!(f8.groups[0].agent.as_deref() == Some("td3"));
        assert!(!f8.groups[0].methods.contains(&"random".to_string()));
        for bad in [0.0, -1.0, 1.5, f64::NAN] {
            assert!(Plan::new(Figure::F2, bad)
                .unwrap_err()
                .to_string()
                .contains("(0, 1]"));
        }
    }

    #[test]
    fn the_release_profile_stretches_the_runs_its_commands_lengthen() {
        let at = |scale: f64, profile| {
            let p = Plan::new(Figure::F6, scale).unwrap();
            let s = p.settings(profile).unwrap();
            let eps = |task: &str, label: &str| {
                s.iter()
                    .find(|(_, s)| s.task().to_string() == task && s.label() == label)
                    .map(|(_, s)| s.run().episodes)
                    .unwrap()
            };
            (
                eps("pendulum", "opiq"),
                eps("ball_in_cup", "opiq"),
                eps("pendulum", "doie"),
            )
        };
        assert_eq!(at(1.0, Profile::Paper), (300, 300, 300));
        assert_eq!(at(1.0, Profile::Release), (600, 350, 300));
        // A quick look keeps the ratio: 30 episodes at scale 0.1, OPIQ's 60 and 35.
        assert_eq!(at(0.1, Profile::Release), (60, 35, 30));
        // The sweeps run what the plan prices: one per (task, method) under the
        // release, OPIQ's with its longer runs; one for the whole group under the paper.
        let plan = Plan::new(Figure::F6, 1.0).unwrap();
        let req = |profile| ReproduceRequest {
            figure: Figure::F6,
            scale: 1.0,
            jobs: 2,
            out: PathBuf::from("r"),
            profile,
            slurm: None,
            slurm_time: "1:00:00".into(),
            slurm_mem: "4G".into(),
            plan_only: true,
        };
        let paper = plan
            .sweeps(&plan.groups[0], &req(Profile::Paper), Path::new("r"))
            .unwrap();
        assert_eq!(paper.len(), 1);
        assert_eq!(paper[0].episodes, Some(300));
        let release = plan
            .sweeps(&plan.groups[0], &req(Profile::Release), Path::new("r"))
            .unwrap();
        assert_eq!(release.len(), DMC_TASKS.len() * ALL_METHODS.len());
        let eps = |task: &str, m: &str| {
            release
                .iter()
                .find(|s| s.tasks == [task] && s.methods == [m])
                .and_then(|s| s.episodes)
        };
        assert_eq!(
            (
                eps("pendulum", "opiq"),
                eps("ball_in_cup", "opiq"),
                eps("hopper", "opiq"),
                eps("pendulum", "doie")
            ),
            (Some(600), Some(350), Some(300), Some(300))
        );
    }

    #[test]
    fn a_plan_counts_the_runs_finished_under_its_root() {
        let tmp = tempfile::tempdir().unwrap();
        let p = Plan::new(Figure::F7, 1.0).unwrap();
        let dirs = p.run_dirs(tmp.path());
        assert_eq!(dirs.len(), 60);
        assert_eq!(p.kept(tmp.path()), (60, 0));
        let (first, episodes) = &dirs[0];
        assert!(
            first.ends_with("mountaincar/doie/seed0"),
            "{}",
            first.display()
        );
        std::fs::create_dir_all(first).unwrap();
        let summary = |n: usize| {
            format!(
                r#"{{"task":"mountaincar","method":"doie","seed":0,"episodes":{n},"env_steps":0,"first_train_success":null,"first_eval_success":null,"final_eval_return":null,"last10pct_eval_return":null,"final_eval_success":null,"final_exploration":0,"final_coverage":null,"wall_seconds":1.0,"steps_per_second":0.0,"update_seconds":0.0,"updates":0,"explorer":[]}}"#
            )
        };
        // A shorter run is not the plan's.
        std::fs::write(first.join("summary.json"), summary(episodes - 1)).unwrap();
        assert_eq!(p.kept(tmp.path()), (60, 0));
        std::fs::write(first.join("summary.json"), summary(*episodes)).unwrap();
        assert_eq!(p.kept(tmp.path()), (60, 1));
    }

    #[test]
    fn every_plan_resolves_to_valid_settings() {
        for f in [
            Figure::F2,
            Figure::F5,
            Figure::F7,
            Figure::Claims,
            Figure::F8,
        ] {
            let p = Plan::new(f, 0.01).unwrap();
            let s = p.settings(Profile::Paper).unwrap();
            let want: usize = p
                .groups
                .iter()
                .map(|g| g.tasks.len() * g.methods.len() * g.seeds as usize)
                .sum();
            assert_eq!(s.len(), want);
        }
    }

    #[test]
    fn wall_time_packs_longest_first() {
        // 4 runs of 3, 3, 2, 2 on two cores: 5 each (3+2), not 6.
        assert_eq!(wall_seconds(&[3.0, 2.0, 3.0, 2.0], 2), 5.0);
        assert_eq!(wall_seconds(&[3.0, 2.0, 3.0, 2.0], 1), 10.0);
        assert_eq!(wall_seconds(&[7.0, 1.0], 4), 7.0);
    }

    #[test]
    fn a_measured_cost_is_positive_and_scales_with_the_budget() {
        let p = Plan::new(Figure::F7, 0.05).unwrap();
        let s = &p.settings(Profile::Paper).unwrap()[0].1;
        let c = measure(s).unwrap();
        assert!(c.update > 0.0 && c.step > 0.0, "{c:?}");
        let one = c.run_seconds(s);
        let run = s.run();
        let steps = s.env().max_episode_steps as f64 * (1 + run.eval_episodes) as f64;
        let want =
            run.episodes as f64 * (run.updates_per_episode as f64 * c.update + steps * c.step);
        assert!((one - want).abs() <= 1e-9 * want, "{one} vs {want}");
    }

    #[test]
    fn omegas_cost_is_measured_on_its_wider_input_and_counts_its_updates() {
        let small = [
            "agent.hidden=16".to_string(),
            "replay.batch_size=8".to_string(),
        ];
        for (profile, per_episode) in [(Profile::Paper, 50.0), (Profile::Mrl, 50.0)] {
            let s = crate::experiment::settings_for("pointmaze", "omega", profile, None, &small)
                .unwrap();
            let c = measure(&s).unwrap();
            assert!(c.update > 0.0 && c.step > 0.0, "{c:?}");
            // 50 updates per episode either way: ours' updates_per_episode, mrl's one
            // per step of a 50-step episode.
            let steps = 50.0 * (1 + s.run().eval_episodes) as f64;
            let want = s.run().episodes as f64 * (per_episode * c.update + steps * c.step);
            assert!((c.run_seconds(&s) - want).abs() <= 1e-9 * want);
        }
    }
}
