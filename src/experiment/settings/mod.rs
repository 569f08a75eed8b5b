//! One typed settings model. Every key is declared once, in [`sections`], with its
//! type, default, allowed range and description; files, `--set` overrides, presets,
//! the factories and `doie presets` all use those declarations by name.
//!
//! A run's settings go through two types, in the spirit of linfa's checked
//! hyperparameters:
//!
//! - [`UncheckedSettings`]: public section structs, filled from the defaults, the task
//!   and method presets, a config file ([`UncheckedSettings::apply_table`]) and
//!   `key=value` overrides ([`UncheckedSettings::apply_override`]), in that order;
//! - [`Settings`]: obtained only from [`UncheckedSettings::check`], which checks every
//!   key's range and the rules between keys. Its sections are read-only.
//!
//! Keys that moved to another section are still accepted in files and overrides, with
//! a note saying the new name ([`RENAMED`]).

pub mod error;
pub mod schema;
pub mod sections;

pub use error::ConfigError;

use toml::{Table, Value};

use crate::env::{Task, TaskOptions};
use schema::{edit_distance, show, KeySpec};
pub use sections::{
    AgentKind, AgentSettings, DoieSettings, EnvSettings, ExploreKind, ExploreSettings, Method,
    MpeSettings, NoiseKind, NoiseSettings, OmegaSettings, OnDivergence, OpiqSettings,
    PredictorSettings, ReplaySettings, RewardShapingSettings, RndSettings, RunSettings,
};

/// Keys that moved, `(old, new)`: accepted under the old name with a note.
pub const RENAMED: &[(&str, &str)] = &[
    ("agent.batch_size", "replay.batch_size"),
    ("agent.buffer_size", "replay.buffer_size"),
    ("agent.policy", "noise.kind"),
    ("agent.epsilon_decay", "noise.epsilon_decay"),
    ("agent.gaussian_std", "noise.gaussian_std"),
    ("agent.gaussian_clip", "noise.gaussian_clip"),
    // Each method's keys moved from the flat `[explore]` into a section of its own.
    ("explore.d0", "explore.doie.d0"),
    ("explore.epsilon", "explore.doie.epsilon"),
    ("explore.kernel", "explore.doie.kernel"),
    ("explore.clip_targets", "explore.doie.clip_targets"),
    (
        "explore.state_only_knownness",
        "explore.doie.state_only_knownness",
    ),
    ("explore.shaping_alpha", "explore.reward_shaping.alpha"),
    (
        "explore.shaping_potential",
        "explore.reward_shaping.potential",
    ),
    ("explore.rnd_scaling", "explore.rnd.scaling"),
    ("explore.mpe_scaling", "explore.mpe.scaling"),
    ("explore.mpe_normalize", "explore.mpe.normalize"),
    ("explore.bonus_hidden", "explore.predictor.hidden"),
    ("explore.bonus_lr", "explore.predictor.lr"),
    ("explore.count_cell", "explore.opiq.cell"),
    ("explore.count_beta", "explore.opiq.beta"),
    ("explore.count_c", "explore.opiq.c"),
    ("explore.count_exponent", "explore.opiq.exponent"),
    (
        "explore.count_bonus_in_bootstrap",
        "explore.opiq.bonus_in_bootstrap",
    ),
];

/// A key under its current name: the new name of a [`RENAMED`] key, else itself.
pub fn current_name(key: &str) -> &str {
    RENAMED
        .iter()
        .find(|(old, _)| *old == key)
        .map_or(key, |(_, new)| new)
}

/// The most base steps (`env.max_episode_steps` times `env.frame_skip`) an episode may
/// take.
pub const MAX_BASE_STEPS: usize = 1_000_000;

/// The section names, in file order (a method's section, `explore.doie`, is a table
/// inside `[explore]` in files).
pub const SECTIONS: &[&str] = &[
    RunSettings::SECTION,
    EnvSettings::SECTION,
    AgentSettings::SECTION,
    ReplaySettings::SECTION,
    NoiseSettings::SECTION,
    ExploreSettings::SECTION,
    DoieSettings::SECTION,
    RewardShapingSettings::SECTION,
    RndSettings::SECTION,
    MpeSettings::SECTION,
    PredictorSettings::SECTION,
    OpiqSettings::SECTION,
    OmegaSettings::SECTION,
];

/// Every declared key, section by section.
pub fn keys() -> impl Iterator<Item = &'static KeySpec> {
    [
        RunSettings::KEYS,
        EnvSettings::KEYS,
        AgentSettings::KEYS,
        ReplaySettings::KEYS,
        NoiseSettings::KEYS,
        ExploreSettings::KEYS,
        DoieSettings::KEYS,
        RewardShapingSettings::KEYS,
        RndSettings::KEYS,
        MpeSettings::KEYS,
        PredictorSettings::KEYS,
        OpiqSettings::KEYS,
        OmegaSettings::KEYS,
    ]
    .into_iter()
    .flatten()
}

/// A key split into its section and its name within it (`explore.doie.d0`:
/// `explore.doie` and `d0`).
pub fn split_key(key: &str) -> Option<(&str, &str)> {
    key.rsplit_once('.')
}

/// A key's declaration.
pub fn spec_of(key: &str) -> Option<&'static KeySpec> {
    keys().find(|k| k.key == key)
}

fn hint_for(key: &str) -> String {
    if let Some((_, new)) = RENAMED.iter().find(|(old, _)| *old == key) {
        return format!(" (it is now '{new}')");
    }
    // A bare name that exists in exactly one section.
    let bare: Vec<&str> = keys()
        .filter(|k| split_key(k.key).map(|p| p.1) == Some(key))
        .map(|k| k.key)
        .collect();
    if bare.len() == 1 {
        return format!(" (did you mean '{}'?)", bare[0]);
    }
    // The nearest key, or the nearest old name's new key.
    let best = keys()
        .map(|k| (edit_distance(k.key, key), k.key))
        .chain(
            RENAMED
                .iter()
                .map(|(old, new)| (edit_distance(old, key), *new)),
        )
        .min_by_key(|(d, _)| *d);
    match best {
        Some((d, k)) if d <= 3 => format!(" (did you mean '{k}'?)"),
        _ => String::new(),
    }
}

fn unknown(key: &str) -> ConfigError {
    // The key's section if it is one, else its first part (`explore.x.y`: `[explore]`).
    let section = match split_key(key) {
        Some((s, _)) if SECTIONS.contains(&s) => s,
        _ => key.split('.').next().unwrap_or(""),
    };
    let in_section: Vec<&str> = keys()
        .filter(|s| split_key(s.key).map(|p| p.0) == Some(section))
        .map(|s| s.key)
        .collect();
    ConfigError::UnknownKey {
        key: key.into(),
        hint: hint_for(key),
        allowed: if in_section.is_empty() {
            let s: Vec<String> = SECTIONS.iter().map(|s| format!("[{s}]")).collect();
            format!("sections {}", s.join(", "))
        } else {
            in_section.join(", ")
        },
    }
}

/// Settings being assembled: any value of the right type, not yet checked as a whole.
/// Turn them into [`Settings`] with [`UncheckedSettings::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct UncheckedSettings {
    /// `[run]`.
    pub run: RunSettings,
    /// `[env]`.
    pub env: EnvSettings,
    /// `[agent]`.
    pub agent: AgentSettings,
    /// `[replay]`.
    pub replay: ReplaySettings,
    /// `[noise]`.
    pub noise: NoiseSettings,
    /// `[explore]`.
    pub explore: ExploreSettings,
    /// `[explore.doie]`.
    pub doie: DoieSettings,
    /// `[explore.reward_shaping]`.
    pub reward_shaping: RewardShapingSettings,
    /// `[explore.rnd]`.
    pub rnd: RndSettings,
    /// `[explore.mpe]`.
    pub mpe: MpeSettings,
    /// `[explore.predictor]`.
    pub predictor: PredictorSettings,
    /// `[explore.opiq]`.
    pub opiq: OpiqSettings,
    /// `[omega]`.
    pub omega: OmegaSettings,
    notes: Vec<String>,
}

impl UncheckedSettings {
    /// The declared defaults for a task and method (no presets applied; see
    /// [`crate::experiment::presets::resolve`] for those).
    pub fn defaults(task: Task, method: Method) -> Self {
        let mut s = UncheckedSettings {
            run: RunSettings::default(),
            env: EnvSettings::default(),
            agent: AgentSettings::default(),
            replay: ReplaySettings::default(),
            noise: NoiseSettings::default(),
            explore: ExploreSettings::default(),
            doie: DoieSettings::default(),
            reward_shaping: RewardShapingSettings::default(),
            rnd: RndSettings::default(),
            mpe: MpeSettings::default(),
            predictor: PredictorSettings::default(),
            opiq: OpiqSettings::default(),
            omega: OmegaSettings::default(),
            notes: Vec::new(),
        };
        s.run.task = task;
        s.run.method = method;
        s
    }

    /// Sets one key (`section.name`) from a TOML value, checking its type and range.
    /// An old key name ([`RENAMED`]) sets the new key and leaves a note.
    pub fn set(&mut self, key: &str, v: &Value) -> Result<(), ConfigError> {
        let key = match RENAMED.iter().find(|(old, _)| *old == key) {
            Some((old, new)) => {
                let note = format!("setting '{old}' is now '{new}'; please use the new name");
                if !self.notes.contains(&note) {
                    self.notes.push(note);
                }
                *new
            }
            None => key,
        };
        let Some((section, name)) = split_key(key) else {
            return Err(unknown(key));
        };
        let found = match section {
            RunSettings::SECTION => self.run.set(name, v)?,
            EnvSettings::SECTION => self.env.set(name, v)?,
            AgentSettings::SECTION => self.agent.set(name, v)?,
            ReplaySettings::SECTION => self.replay.set(name, v)?,
            NoiseSettings::SECTION => self.noise.set(name, v)?,
            ExploreSettings::SECTION => self.explore.set(name, v)?,
            DoieSettings::SECTION => self.doie.set(name, v)?,
            RewardShapingSettings::SECTION => self.reward_shaping.set(name, v)?,
            RndSettings::SECTION => self.rnd.set(name, v)?,
            MpeSettings::SECTION => self.mpe.set(name, v)?,
            PredictorSettings::SECTION => self.predictor.set(name, v)?,
            OpiqSettings::SECTION => self.opiq.set(name, v)?,
            OmegaSettings::SECTION => self.omega.set(name, v)?,
            _ => false,
        };
        if found {
            Ok(())
        } else {
            Err(unknown(key))
        }
    }

    /// A key's current value.
    pub fn get(&self, key: &str) -> Option<Value> {
        let (section, name) = split_key(key)?;
        match section {
            RunSettings::SECTION => self.run.get(name),
            EnvSettings::SECTION => self.env.get(name),
            AgentSettings::SECTION => self.agent.get(name),
            ReplaySettings::SECTION => self.replay.get(name),
            NoiseSettings::SECTION => self.noise.get(name),
            ExploreSettings::SECTION => self.explore.get(name),
            DoieSettings::SECTION => self.doie.get(name),
            RewardShapingSettings::SECTION => self.reward_shaping.get(name),
            RndSettings::SECTION => self.rnd.get(name),
            MpeSettings::SECTION => self.mpe.get(name),
            PredictorSettings::SECTION => self.predictor.get(name),
            OpiqSettings::SECTION => self.opiq.get(name),
            OmegaSettings::SECTION => self.omega.get(name),
            _ => None,
        }
    }

    /// Applies every key of a TOML table (`[section] name = value`).
    pub fn apply_table(&mut self, table: &Table) -> Result<(), ConfigError> {
        for (key, v) in flatten(table)? {
            self.set(&key, &v)?;
        }
        Ok(())
    }

    /// Applies one `key=value` override (the value read as TOML, else as a string).
    pub fn apply_override(&mut self, text: &str) -> Result<(), ConfigError> {
        let (k, v) = parse_override(text)?;
        self.set(&k, &v)
    }

    /// Notes collected while applying settings (old key names).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Every key with its value, as a TOML table (what `config.toml` holds): a method's
    /// section is a table inside `[explore]`.
    pub fn to_table(&self) -> Table {
        let mut t = Table::new();
        for k in keys() {
            if let Some(v) = self.get(k.key) {
                insert_nested(&mut t, k.key, v);
            }
        }
        t
    }

    /// The one validation step: every key's range, then the rules between keys.
    pub fn check(self) -> Result<Settings, ConfigError> {
        for k in keys() {
            let v = self.get(k.key).expect("every declared key has a value");
            k.check(&v)?;
        }
        let task = self.run.task;
        let (obs_dim, act_dim) = (task.obs_dim(), task.act_dim());
        let mut s = self;
        let scale = &s.explore.bound_scale;
        let factors = match scale.resolve(obs_dim + act_dim) {
            Some(f) => f,
            // A list over the state only (files of older versions): the action
            // dimensions take 1, as they did then.
            None => match scale.resolve(obs_dim) {
                Some(mut f) => {
                    let note = format!(
                        "explore.bound_scale lists the {obs_dim} state dimensions only; the {act_dim} action dimensions take 1 (list state then action dimensions to set them)"
                    );
                    s.notes.push(note);
                    f.extend(std::iter::repeat_n(1.0, act_dim));
                    f
                }
                None => {
                    return Err(ConfigError::BadValue {
                        key: "explore.bound_scale".into(),
                        value: show(&schema::Setting::to_value(scale)),
                        expected: format!(
                            "one number, or a list of {} numbers: task '{task}' has {obs_dim} state then {act_dim} action dimensions (a list of the {obs_dim} state ones leaves the actions at 1)",
                            obs_dim + act_dim
                        ),
                    })
                }
            },
        };
        let bound_scale = factors[..obs_dim].to_vec();
        let action_bound_scale = factors[obs_dim..].to_vec();
        let (e, a) = (&s.explore, &s.agent);
        use crate::explore::q_max::QMaxKind;
        let method = s.run.method;
        if matches!(
            method,
            Method::DoieShaped | Method::DoieAntishaped | Method::RewardShaping
        ) && task != Task::MountainCar
        {
            return Err(ConfigError::Inconsistent(format!(
                "method '{method}' is defined for task 'mountaincar' only (task is '{task}'): it shapes with MountainCar's goal position"
            )));
        }
        if s.replay.batch_size > s.replay.buffer_size {
            return Err(ConfigError::Inconsistent(format!(
                "replay.batch_size = {} is larger than replay.buffer_size = {}: the agent would never update",
                s.replay.batch_size, s.replay.buffer_size
            )));
        }
        // An episode's base steps bound its time, and how late a signal is heeded.
        let base_steps = s.env.max_episode_steps.saturating_mul(s.env.frame_skip);
        if base_steps > MAX_BASE_STEPS {
            return Err(ConfigError::Inconsistent(format!(
                "env.max_episode_steps = {} times env.frame_skip = {} is {base_steps} base steps per episode, more than {MAX_BASE_STEPS}: lower one of them",
                s.env.max_episode_steps, s.env.frame_skip
            )));
        }
        let cores = crate::nn::parallel::available_cores();
        if s.run.threads > 4 * cores {
            return Err(ConfigError::BadValue {
                key: "run.threads".into(),
                value: s.run.threads.to_string(),
                expected: format!(
                    "an integer in [0, {}], at most 4 times this machine's {cores} cores (0: every core; results are the same at any count, so a config.toml from a larger machine can take 0)",
                    4 * cores
                ),
            });
        }
        if let Some(msg) = memory_check(&s, obs_dim, act_dim) {
            return Err(ConfigError::Inconsistent(msg));
        }
        if e.q_max_shape != QMaxKind::Constant && task != Task::MountainCar {
            return Err(ConfigError::Inconsistent(format!(
                "explore.q_max_shape = \"{}\" is defined for task 'mountaincar' only (task is '{task}'); use \"constant\"",
                crate::choice::Choice::name(e.q_max_shape)
            )));
        }
        if e.kind == ExploreKind::RewardShaping && task != Task::MountainCar {
            return Err(ConfigError::Inconsistent(format!(
                "explore.kind = \"reward_shaping\" has a potential for task 'mountaincar' only (task is '{task}')"
            )));
        }
        if method == Method::Random && a.kind != AgentKind::Random {
            return Err(ConfigError::Inconsistent(format!(
                "method 'random' acts at random without a base agent; agent.kind = \"{}\" does not apply to it",
                crate::choice::Choice::name(a.kind)
            )));
        }
        if a.kind == AgentKind::Random && e.kind != ExploreKind::None {
            return Err(ConfigError::Inconsistent(format!(
                "agent.kind = \"random\" does not learn, so explore.kind must be \"none\" (got \"{}\")",
                crate::choice::Choice::name(e.kind)
            )));
        }
        if s.run.checkpoint_every > 0 && !s.run.checkpoint {
            // No checkpoints at all: the periodic ones go too.
            s.notes.push(format!(
                "run.checkpoint = false writes no checkpoint at all: run.checkpoint_every = {} is ignored, and the run cannot be resumed",
                s.run.checkpoint_every
            ));
            s.run.checkpoint_every = 0;
        }
        if s.doie.state_only_knownness && e.kind != ExploreKind::Doie {
            return Err(ConfigError::Inconsistent(format!(
                "explore.doie.state_only_knownness applies to DOIE's knownness only (explore.kind is \"{}\")",
                crate::choice::Choice::name(e.kind)
            )));
        }
        if s.run.evaluation_agent && a.kind == AgentKind::Random {
            return Err(ConfigError::Inconsistent(
                "run.evaluation_agent trains a second agent from the replay buffer; agent.kind = \"random\" has none to train".into(),
            ));
        }
        let goal_kind = matches!(e.kind, ExploreKind::Mega | ExploreKind::Omega);
        if goal_kind != (a.kind == AgentKind::Ddpg) {
            return Err(ConfigError::Inconsistent(format!(
                "explore.kind = \"{}\" with agent.kind = \"{}\": MEGA and OMEGA (explore.kind \"mega\", \"omega\") run on the goal-conditioned agent \"ddpg\" and it on them only",
                crate::choice::Choice::name(e.kind),
                crate::choice::Choice::name(a.kind)
            )));
        }
        let o = &s.omega;
        let shares = [
            o.relabel_real,
            o.relabel_future,
            o.relabel_desired,
            o.relabel_achieved,
            o.relabel_behavioural,
        ];
        if goal_kind && shares.iter().sum::<f64>() <= 0.0 {
            return Err(ConfigError::Inconsistent(
                "omega.relabel_real, _future, _desired, _achieved and _behavioural are all 0: at least one share must be above 0 (mrl's: 1, 4, 3, 1, 1)".into(),
            ));
        }
        if goal_kind && crate::env::goal::GoalView::of(task).is_none() {
            return Err(ConfigError::Inconsistent(format!(
                "explore.kind = \"{}\" needs a task with a goal position (pointmaze); task is '{task}'",
                crate::choice::Choice::name(e.kind)
            )));
        }
        if goal_kind && (s.run.reward_free || s.run.evaluation_agent) {
            return Err(ConfigError::Inconsistent(
                "run.reward_free and run.evaluation_agent do not apply to MEGA and OMEGA (their agent learns from relabelled goals)".into(),
            ));
        }
        if s.env.settle_steps > 0 && !task.is_mujoco() {
            return Err(ConfigError::Inconsistent(format!(
                "env.settle_steps applies to MuJoCo tasks only; task '{task}' needs 0"
            )));
        }
        Ok(Settings {
            s,
            bound_scale,
            action_bound_scale,
        })
    }
}

/// Checked settings of a run: every key in range and consistent with the others.
/// Only [`UncheckedSettings::check`] makes one; the sections are read-only (change a
/// copy with [`Settings::to_unchecked`] and check it again).
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    s: UncheckedSettings,
    bound_scale: Vec<f64>,
    action_bound_scale: Vec<f64>,
}

/// Policy noise of training episodes, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Policy {
    /// Uniform random action with probability `episode^(-1/decay)`.
    EGreedy {
        /// The decay exponent's denominator (2.75).
        decay: f64,
    },
    /// Greedy plus N(0, std^2) per dimension.
    Gaussian {
        /// Standard deviation.
        std: f64,
        /// Clip to the bounds afterwards.
        clip: bool,
    },
    /// Greedy (optimistic where the explorer is).
    Greedy,
}

impl Settings {
    /// `[run]`.
    pub fn run(&self) -> &RunSettings {
        &self.s.run
    }
    /// `[env]`.
    pub fn env(&self) -> &EnvSettings {
        &self.s.env
    }
    /// `[agent]`.
    pub fn agent(&self) -> &AgentSettings {
        &self.s.agent
    }
    /// `[replay]`.
    pub fn replay(&self) -> &ReplaySettings {
        &self.s.replay
    }
    /// `[noise]`.
    pub fn noise(&self) -> &NoiseSettings {
        &self.s.noise
    }
    /// `[explore]`.
    pub fn explore(&self) -> &ExploreSettings {
        &self.s.explore
    }
    /// `[explore.doie]`.
    pub fn doie(&self) -> &DoieSettings {
        &self.s.doie
    }
    /// `[explore.reward_shaping]`.
    pub fn reward_shaping(&self) -> &RewardShapingSettings {
        &self.s.reward_shaping
    }
    /// `[explore.rnd]`.
    pub fn rnd(&self) -> &RndSettings {
        &self.s.rnd
    }
    /// `[explore.mpe]`.
    pub fn mpe(&self) -> &MpeSettings {
        &self.s.mpe
    }
    /// `[explore.predictor]`.
    pub fn predictor(&self) -> &PredictorSettings {
        &self.s.predictor
    }
    /// `[explore.opiq]`.
    pub fn opiq(&self) -> &OpiqSettings {
        &self.s.opiq
    }
    /// `[omega]`.
    pub fn omega(&self) -> &OmegaSettings {
        &self.s.omega
    }
    /// The task.
    pub fn task(&self) -> Task {
        self.s.run.task
    }
    /// The method preset.
    pub fn method(&self) -> Method {
        self.s.run.method
    }
    /// The name a run is filed and reported under: the method, prefixed by the base
    /// agent when it is not RBFDQN (`td3-doie`).
    pub fn label(&self) -> String {
        use crate::choice::Choice;
        crate::runs::label(self.s.agent.kind.name(), self.s.run.method.name())
    }
    /// The state part of `explore.bound_scale`, one factor per state dimension.
    pub fn bound_scale(&self) -> &[f64] {
        &self.bound_scale
    }
    /// The action part of `explore.bound_scale`, one factor per action dimension.
    pub fn action_bound_scale(&self) -> &[f64] {
        &self.action_bound_scale
    }
    /// Notes from assembling the settings (old key names).
    pub fn notes(&self) -> &[String] {
        &self.s.notes
    }

    /// The training episodes' policy noise with its parameters.
    pub fn policy(&self) -> Policy {
        let n = &self.s.noise;
        match n.kind {
            NoiseKind::EGreedy => Policy::EGreedy {
                decay: n.epsilon_decay,
            },
            NoiseKind::Gaussian => Policy::Gaussian {
                std: n.gaussian_std,
                clip: n.gaussian_clip,
            },
            NoiseKind::Greedy => Policy::Greedy,
        }
    }

    /// The environment options of these settings.
    pub fn task_options(&self) -> TaskOptions {
        TaskOptions {
            max_episode_steps: self.s.env.max_episode_steps,
            frame_skip: self.s.env.frame_skip,
            settle_steps: self.s.env.settle_steps,
        }
    }

    /// A copy to change and check again.
    pub fn to_unchecked(&self) -> UncheckedSettings {
        self.s.clone()
    }

    /// A key's value.
    pub fn get(&self, key: &str) -> Option<Value> {
        self.s.get(key)
    }

    /// The resolved settings as a TOML table.
    pub fn to_table(&self) -> Table {
        self.s.to_table()
    }

    /// The resolved settings as TOML text (`config.toml`, re-runnable with `--config`).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_table()).expect("settings serialise as TOML")
    }
}

/// Bytes a run's largest allocations take, by the setting that sizes them (a rough
/// estimate, to refuse sizes that cannot fit before anything is allocated): the replay
/// buffer (`replay.buffer_size` transitions of `2 S + A + 2` floats), the networks'
/// hidden layers (parameters, targets, gradients and optimiser state: four copies), the
/// centroid heads and the `N x N` kernel scratch (`agent.centroids`), one batch's
/// activations (`replay.batch_size`), RND's and MPE's networks (`explore.predictor.hidden`:
/// RND's frozen target and its predictor with gradients and Adam's moments, MPE's
/// model likewise, and a batch of their activations), and DOIE's index at
/// `explore.doie.epsilon = 0`, which keeps every visited state-action (`run.episodes` times
/// the episode's steps); the networks twice with `run.evaluation_agent`.
pub fn memory_estimate(
    s: &UncheckedSettings,
    obs_dim: usize,
    act_dim: usize,
) -> Vec<(&'static str, f64)> {
    let f = 4.0; // bytes per f32
    let (o, a) = (obs_dim as f64, act_dim as f64);
    let (h, l, k) = (
        s.agent.hidden as f64,
        s.agent.value_layers as f64,
        s.agent.centroids as f64,
    );
    let batch = s.replay.batch_size as f64;
    let copies = 4.0 * f;
    let bonus = {
        let b = s.predictor.hidden as f64;
        // Two hidden layers of width b between the input and the output.
        let params =
            |input: f64, output: f64| (input + 1.0) * b + (b + 1.0) * b + (b + 1.0) * output;
        let acts = batch * b * 6.0 * f;
        match s.explore.kind {
            ExploreKind::Rnd => 5.0 * f * params(o, 2.0) + acts,
            ExploreKind::Mpe => 4.0 * f * params(o + a, o) + acts,
            _ => 0.0,
        }
    };
    let index = if s.explore.kind == ExploreKind::Doie && s.doie.epsilon == 0.0 {
        let points = s.run.episodes as f64 * (s.env.max_episode_steps as f64 + 1.0);
        // State-only knownness keeps the states alone.
        let dim = if s.doie.state_only_knownness {
            o
        } else {
            o + a
        };
        points * (dim * f * 6.0 + 16.0)
    } else {
        0.0
    };
    // `run.evaluation_agent` holds a second set of the agent's networks.
    let agents = if s.run.evaluation_agent { 2.0 } else { 1.0 };
    vec![
        (
            "replay.buffer_size",
            s.replay.buffer_size as f64 * (2.0 * o + a + 2.0) * f,
        ),
        (
            "agent.hidden",
            agents * copies * (2.0 * (o + a + 1.0) * h + l * (h * h + h)),
        ),
        (
            "agent.centroids",
            agents * (copies * h * k * (1.0 + a) + k * k * f + batch * k * (4.0 * a + 8.0) * f),
        ),
        (
            "replay.batch_size",
            agents * batch * (3.0 * l * h + 3.0 * h) * f,
        ),
        ("explore.predictor.hidden", bonus),
        ("run.episodes", index),
    ]
}

/// An error when the run's estimated memory exceeds what this process may take (the
/// tightest of the machine's memory and the process's and its cgroup's limits),
/// naming the setting that needs the most.
fn memory_check(s: &UncheckedSettings, obs_dim: usize, act_dim: usize) -> Option<String> {
    let parts = memory_estimate(s, obs_dim, act_dim);
    let total: f64 = parts.iter().map(|p| p.1).sum();
    let limit = crate::memory::limit()?;
    if total <= limit.bytes {
        return None;
    }
    let (key, bytes) = parts
        .iter()
        .copied()
        .fold(("", 0.0), |b, p| if p.1 > b.1 { p } else { b });
    let value = s.get(key).map(|v| v.to_string()).unwrap_or_default();
    let why = if key == "run.episodes" {
        " (explore.doie.epsilon = 0 keeps every visited state-action in DOIE's index; a covering radius above 0 keeps far fewer)"
    } else {
        ""
    };
    use crate::memory::gib;
    Some(format!(
        "the run needs about {:.1} GiB, more than the {:.1} GiB of {}; most of it for {key} = {value} ({:.1} GiB){why}: lower it",
        gib(total),
        gib(limit.bytes),
        limit.what,
        gib(bytes)
    ))
}

/// The `(section.name, value)` pairs of a settings table: `[section] name = value`,
/// with a method's section a table inside its parent (`[explore.doie]`). A table that
/// is no declared section is refused.
pub fn flatten(table: &Table) -> Result<Vec<(String, Value)>, ConfigError> {
    let mut out = Vec::new();
    for (section, v) in table {
        match v {
            Value::Table(t) => flatten_section(section, t, &mut out)?,
            _ => return Err(unknown(section)),
        }
    }
    Ok(out)
}

fn flatten_section(
    section: &str,
    t: &Table,
    out: &mut Vec<(String, Value)>,
) -> Result<(), ConfigError> {
    for (k, v) in t {
        let key = format!("{section}.{k}");
        match v {
            Value::Table(inner) if SECTIONS.contains(&key.as_str()) => {
                flatten_section(&key, inner, out)?
            }
            Value::Table(_) => {
                return Err(ConfigError::UnknownKey {
                    key,
                    hint: " (a table that is no section is not a setting)".into(),
                    allowed: format!("sections {}", section_list()),
                })
            }
            _ => out.push((key, v.clone())),
        }
    }
    Ok(())
}

fn section_list() -> String {
    let s: Vec<String> = SECTIONS.iter().map(|s| format!("[{s}]")).collect();
    s.join(", ")
}

/// Puts `value` at the dotted `key` of `t` (`explore.doie.d0`: `t.explore.doie.d0`).
fn insert_nested(t: &mut Table, key: &str, value: Value) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().expect("split yields a part");
    let mut cur = t;
    for p in parts {
        let next = cur
            .entry(p.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        if !next.is_table() {
            *next = Value::Table(Table::new());
        }
        cur = next.as_table_mut().expect("made a table above");
    }
    cur.insert(last.to_string(), value);
}

/// Parses `key=value` (`--set`). The value is read as TOML (numbers, booleans,
/// strings, lists); anything that does not parse is taken as a string, so
/// `--set explore.kernel=normal` works without quotes.
pub fn parse_override(s: &str) -> Result<(String, Value), ConfigError> {
    let Some((k, v)) = s.split_once('=') else {
        return Err(ConfigError::BadOverride(s.into()));
    };
    let k = k.trim();
    let v = v.trim();
    if k.is_empty() || v.is_empty() {
        return Err(ConfigError::BadOverride(s.into()));
    }
    let value = match format!("x = {v}").parse::<Table>() {
        Ok(mut t) => t.remove("x").unwrap_or_else(|| Value::String(v.into())),
        Err(_) => Value::String(v.into()),
    };
    Ok((k.to_string(), value))
}

/// Reads a TOML config file into a table.
pub fn read_file(path: &std::path::Path) -> Result<Table, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    text.parse::<Table>().map_err(|e| ConfigError::File {
        path: path.display().to_string(),
        reason: format!("not valid TOML: {e}"),
    })
}

/// The `run` keys that never change a run's results: `threads` (speed) and
/// `tensorboard` (an extra output).
pub const NOT_RESULTS: &[&str] = &["threads", "tensorboard"];

/// The settings as TOML without the [`NOT_RESULTS`] keys: what a checkpoint records,
/// so a run's checkpoints are the same bytes at any thread count, with or without
/// TensorBoard output.
pub fn identity_toml(s: &Settings) -> String {
    let mut t = s.to_table();
    if let Some(run) = t.get_mut("run").and_then(|r| r.as_table_mut()) {
        for k in NOT_RESULTS {
            run.remove(*k);
        }
    }
    toml::to_string(&t).expect("settings serialise as TOML")
}

/// Whether two `config.toml` texts describe the same run: equal settings under their
/// current names ([`RENAMED`]) apart from the [`NOT_RESULTS`] keys. Unparsable text
/// is never the same run.
pub fn same_run(a: &str, b: &str) -> bool {
    same_apart_from(a, b, &[])
}

/// [`same_run`] apart from `run.episodes` too: the same run, possibly extended
/// (the schedules depend on the episode index, not on the total).
pub fn same_run_but_episodes(a: &str, b: &str) -> bool {
    same_apart_from(a, b, &["episodes"])
}

/// Keys added after runs (and their checkpoints) existed, whose declared default does
/// what the runs did without them: a config or checkpoint that lacks one is the same
/// run as one that holds it at its default.
const LATER_KEYS: &[&str] = &[
    "run.reward_free",
    "run.evaluation_agent",
    "explore.doie.state_only_knownness",
];

/// Sections added after runs existed, whose defaults change nothing of the runs of
/// other methods: a config that lacks one is the same run as one that holds it at its
/// defaults.
const LATER_SECTIONS: &[&str] = &[OmegaSettings::SECTION];

/// A settings text as `key -> value` under the keys' current names, without the given
/// `run` keys, the [`NOT_RESULTS`] ones, and the [`LATER_KEYS`] and keys of the
/// [`LATER_SECTIONS`] at their defaults.
fn comparable(text: &str, run_keys: &[&str]) -> Option<std::collections::BTreeMap<String, Value>> {
    let table = text.parse::<Table>().ok()?;
    let defaults = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
    let mut map = std::collections::BTreeMap::new();
    for (k, v) in flatten(&table).ok()? {
        map.insert(current_name(&k).to_string(), v);
    }
    for k in run_keys.iter().chain(NOT_RESULTS) {
        map.remove(&format!("run.{k}"));
    }
    let later = |k: &str| {
        LATER_KEYS.contains(&k) || split_key(k).is_some_and(|(s, _)| LATER_SECTIONS.contains(&s))
    };
    map.retain(|k, v| !(later(k) && defaults.get(k).as_ref() == Some(v)));
    Some(map)
}

fn same_apart_from(a: &str, b: &str, run_keys: &[&str]) -> bool {
    match (comparable(a, run_keys), comparable(b, run_keys)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// `run.episodes` of a settings TOML text, if it has one.
pub fn run_episodes(text: &str) -> Option<usize> {
    let t = text.parse::<Table>().ok()?;
    let n = t.get("run")?.as_table()?.get("episodes")?.as_integer()?;
    usize::try_from(n).ok()
}

/// Reads a string key (e.g. `run.task`) of a config table, if present.
pub fn table_str<'a>(table: &'a Table, key: &str) -> Option<&'a str> {
    let mut cur = table;
    let mut parts = key.split('.').peekable();
    while let Some(p) = parts.next() {
        if parts.peek().is_none() {
            return cur.get(p)?.as_str();
        }
        cur = cur.get(p)?.as_table()?;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section_mut<'a>(t: &'a mut Table, section: &str) -> &'a mut Table {
        section.split('.').fold(t, |t, p| {
            t.get_mut(p).and_then(|x| x.as_table_mut()).unwrap()
        })
    }

    #[test]
    fn a_config_with_the_old_flat_names_is_the_same_run_and_loads_with_notes() {
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Opiq);
        s.doie.d0 = 0.125;
        s.opiq.c = 0.5;
        s.predictor.hidden = 64;
        let now = s.to_table();
        // The same settings as a file of the flat `[explore]` wrote them.
        let mut old = now.clone();
        let mut flat = Table::new();
        for (k, v) in flatten(&now).unwrap() {
            let (section, name) = split_key(&k).unwrap();
            if section.starts_with("explore") {
                let old_name = RENAMED
                    .iter()
                    .find(|(_, new)| *new == k)
                    .map_or(name, |(o, _)| o.strip_prefix("explore.").unwrap());
                flat.insert(old_name.to_string(), v);
            }
        }
        old.insert("explore".into(), Value::Table(flat));
        let (old, now) = (
            toml::to_string(&old).unwrap(),
            toml::to_string(&now).unwrap(),
        );
        assert!(old.contains("count_c = 0.5") && !old.contains("[explore.opiq]"));
        assert!(now.contains("[explore.opiq]") && now.contains("[explore.doie]"));
        assert!(same_run(&old, &now) && same_run(&now, &old));
        let mut other = s.clone();
        other.opiq.c = 0.25;
        assert!(!same_run(
            &old,
            &toml::to_string(&other.to_table()).unwrap()
        ));
        // Loaded, it gives the same settings, with a note naming each new key.
        let mut back = UncheckedSettings::defaults(Task::PointMaze, Method::Opiq);
        back.apply_table(&old.parse::<Table>().unwrap()).unwrap();
        assert_eq!(back.to_table(), s.to_table());
        let renamed_explore = RENAMED
            .iter()
            .filter(|(o, _)| o.starts_with("explore."))
            .count();
        assert_eq!(back.notes().len(), renamed_explore, "{:?}", back.notes());
        assert!(back.notes().iter().any(|n| n.contains("'explore.opiq.c'")));
    }

    #[test]
    fn unknown_keys_and_tables_in_method_sections_are_refused_by_name() {
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let e = s
            .apply_override("explore.doie.radius=1")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("explore.doie.radius") && e.contains("explore.doie.d0"),
            "{e}"
        );
        assert!(
            !e.contains("explore.opiq.c"),
            "lists its own section only: {e}"
        );
        let t: Table = "[explore.nope]\nx = 1\n".parse().unwrap();
        let e = s.apply_table(&t).unwrap_err().to_string();
        assert!(
            e.contains("explore.nope") && e.contains("[explore.doie]"),
            "{e}"
        );
        // A bare name of one section is hinted.
        let e = s.apply_override("cell=0.1").unwrap_err().to_string();
        assert!(e.contains("explore.opiq.cell"), "{e}");
    }

    #[test]
    fn the_thread_count_does_not_make_another_run() {
        let s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let mut t = s.clone();
        t.run.threads = 2;
        let mut u = s.clone();
        u.run.seed = 1;
        let text = |x: &UncheckedSettings| toml::to_string(&x.to_table()).unwrap();
        let (a, b, c) = (text(&s), text(&t), text(&u));
        assert_ne!(a, b);
        assert!(same_run(&a, &b));
        assert!(!same_run(&a, &c));
        assert!(!same_run(&a, "not [toml"));
    }

    #[test]
    fn a_config_from_before_a_later_key_is_the_same_run_at_its_neutral_value() {
        let s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let now = toml::to_string(&s.to_table()).unwrap();
        // A file written before the research modes existed lacks their keys.
        let mut old = s.to_table();
        for full in LATER_KEYS {
            let (section, key) = split_key(full).unwrap();
            assert!(
                section_mut(&mut old, section).remove(key).is_some(),
                "{full}"
            );
        }
        let old = toml::to_string(&old).unwrap();
        assert_ne!(old, now);
        assert!(same_run(&old, &now) && same_run(&now, &old));
        // Turned on, each is another run.
        for full in LATER_KEYS {
            let (section, key) = split_key(full).unwrap();
            let mut on = s.to_table();
            let sec = section_mut(&mut on, section);
            sec.insert(key.to_string(), toml::Value::Boolean(true));
            assert!(!same_run(&old, &toml::to_string(&on).unwrap()), "{key}");
        }
    }

    #[test]
    fn a_config_from_before_the_omega_section_is_the_same_run() {
        let s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let now = toml::to_string(&s.to_table()).unwrap();
        let mut old = s.to_table();
        assert!(old.remove(OmegaSettings::SECTION).is_some());
        let old = toml::to_string(&old).unwrap();
        assert!(now.contains("[omega]") && !old.contains("[omega]"));
        assert!(same_run(&old, &now) && same_run(&now, &old));
        // An omega key away from its default is another run.
        let mut t = s.clone();
        t.omega.candidates += 1;
        assert!(!same_run(&old, &toml::to_string(&t.to_table()).unwrap()));
    }

    #[test]
    fn tensorboard_output_does_not_make_another_run() {
        let s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let mut t = s.clone();
        t.run.tensorboard = true;
        let text = |x: &UncheckedSettings| toml::to_string(&x.to_table()).unwrap();
        let (a, b) = (text(&s), text(&t));
        assert_ne!(a, b);
        assert!(same_run(&a, &b));
        // A config.toml written before the key existed is the same run.
        let mut old = s.to_table();
        let run = old.get_mut("run").unwrap().as_table_mut().unwrap();
        assert!(run.remove("tensorboard").is_some());
        assert!(same_run(&toml::to_string(&old).unwrap(), &b));
    }

    #[test]
    fn an_extension_is_the_same_run_apart_from_its_episode_count() {
        let s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        let mut longer = s.clone();
        longer.run.episodes = s.run.episodes + 10;
        longer.run.threads = 2;
        let mut other = longer.clone();
        other.run.seed = 1;
        let text = |x: &UncheckedSettings| toml::to_string(&x.to_table()).unwrap();
        let (a, b, c) = (text(&s), text(&longer), text(&other));
        assert!(!same_run(&a, &b));
        assert!(same_run_but_episodes(&a, &b));
        assert!(!same_run_but_episodes(&a, &c));
        assert_eq!(run_episodes(&b), Some(s.run.episodes + 10));
        assert_eq!(run_episodes("[run]\nseed = 1\n"), None);
        assert_eq!(run_episodes("[run]\nepisodes = -3\n"), None);
    }

    #[test]
    fn every_key_round_trips_through_toml() {
        let s = UncheckedSettings::defaults(Task::MountainCar, Method::DoieShaped);
        let mut back = UncheckedSettings::defaults(Task::PointMaze, Method::Random);
        back.apply_table(&s.to_table()).unwrap();
        assert_eq!(back, s);
        // Every key is reachable by name, and names are unique.
        let mut names: Vec<&str> = keys().map(|k| k.key).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate key");
        for k in keys() {
            assert!(s.get(k.key).is_some(), "{} unreachable", k.key);
            assert!(!k.doc().is_empty(), "{} undocumented", k.key);
        }
    }

    #[test]
    fn old_names_set_the_new_key_with_a_note() {
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        s.apply_override("agent.batch_size=7").unwrap();
        assert_eq!(s.replay.batch_size, 7);
        assert_eq!(s.notes().len(), 1);
        assert!(s.notes()[0].contains("replay.batch_size"));
        s.apply_override("agent.policy=greedy").unwrap();
        assert_eq!(s.noise.kind, NoiseKind::Greedy);
    }

    #[test]
    fn the_memory_estimate_counts_the_explorers_networks_and_the_exact_index() {
        let part = |s: &UncheckedSettings, key: &str| {
            memory_estimate(s, 2, 2)
                .into_iter()
                .find(|p| p.0 == key)
                .unwrap()
                .1
        };
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Rnd);
        s.explore.kind = ExploreKind::Rnd;
        s.predictor.hidden = 200_000;
        // Two 200,000-wide layers: 4e10 weights per copy, six copies of 4 bytes.
        assert!(part(&s, "explore.predictor.hidden") > 5.0 * 4.0 * 4e10);
        s.explore.kind = ExploreKind::None;
        assert_eq!(part(&s, "explore.predictor.hidden"), 0.0);
        let mut d = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        d.explore.kind = ExploreKind::Doie;
        d.doie.epsilon = 0.0;
        let exact = part(&d, "run.episodes");
        d.run.episodes *= 10;
        assert!(exact > 0.0 && part(&d, "run.episodes") > 9.0 * exact);
        d.doie.epsilon = 0.1;
        assert_eq!(part(&d, "run.episodes"), 0.0);
    }

    #[test]
    fn code_built_settings_are_checked_too() {
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        s.run.episodes = 0;
        let e = s.check().unwrap_err().to_string();
        assert!(e.contains("run.episodes") && e.contains(">= 1"), "{e}");
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        s.agent.temperature = 0.0;
        assert!(s.check().is_err());
        let mut s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        s.agent.reward_clip = f64::INFINITY;
        assert!(s.check().is_ok(), "no clipping is allowed");
        s = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
        s.agent.lr_value = f64::NAN;
        assert!(s.check().is_err());
    }
}
