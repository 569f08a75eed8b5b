//! Configuration: raw settings (a TOML table built from presets, a config file and
//! `--set key=value` overrides) become checked [`Settings`] in one validation step
//! ([`Settings::from_table`]), in the spirit of linfa's checked hyperparameters.
//!
//! Every setting is declared once in [`SCHEMA`] with its type, allowed range and a
//! one-line description; that list drives validation, the error messages and
//! `doie presets`. Keys are `section.name`, sections being `run`, `env`, `agent` and
//! `explore`.

use std::fmt;

use toml::{Table, Value};

/// What kind of value a setting takes, with its allowed range.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// A real number in `[min, max]` (or `(min, max]` when `min_open`).
    Float {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Whether `min` itself is excluded.
        min_open: bool,
    },
    /// An integer in `[min, max]`.
    Int {
        /// Lower bound.
        min: i64,
        /// Upper bound.
        max: i64,
    },
    /// `true` or `false`.
    Bool,
    /// One of a fixed list of strings.
    Choice(&'static [&'static str]),
    /// A positive real number or a list of them (one per state dimension).
    FloatOrList,
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Kind::Float { min, max, min_open } => {
                let lo = if min_open { "(" } else { "[" };
                write!(f, "a number in {lo}{}, {}]", fmt_num(min), fmt_num(max))
            }
            Kind::Int { min, max } => {
                if max == i64::MAX {
                    write!(f, "an integer >= {min}")
                } else {
                    write!(f, "an integer in [{min}, {max}]")
                }
            }
            Kind::Bool => write!(f, "true or false"),
            Kind::Choice(c) => write!(f, "one of {}", c.join(", ")),
            Kind::FloatOrList => write!(f, "a positive number or a list of positive numbers"),
        }
    }
}

fn fmt_num(x: f64) -> String {
    if x == f64::INFINITY {
        "inf".into()
    } else if x == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{x}")
    }
}

/// One declared setting.
#[derive(Debug, Clone, Copy)]
pub struct KeySpec {
    /// Full key, `section.name`.
    pub key: &'static str,
    /// Type and range.
    pub kind: Kind,
    /// What it does.
    pub doc: &'static str,
}

const fn float(min: f64, max: f64) -> Kind {
    Kind::Float {
        min,
        max,
        min_open: false,
    }
}
const fn pos() -> Kind {
    Kind::Float {
        min: 0.0,
        max: f64::INFINITY,
        min_open: true,
    }
}
const fn nonneg() -> Kind {
    float(0.0, f64::INFINITY)
}
const fn int(min: i64) -> Kind {
    Kind::Int { min, max: i64::MAX }
}

/// Task names accepted by `run.task`.
pub const TASK_CHOICES: &[&str] = crate::env::TASKS;
/// Agent kinds.
pub const AGENT_KINDS: &[&str] = &["rbfdqn", "random"];
/// Explorer kinds.
pub const EXPLORE_KINDS: &[&str] = &["none", "doie", "opt_bias", "reward_shaping"];
/// Exploration policies of the training episodes.
pub const POLICIES: &[&str] = &["e_greedy", "gaussian", "greedy"];
/// Knownness kernels.
pub const KERNELS: &[&str] = &[
    "polynomial",
    "exponential",
    "normal",
    "inverse-square",
    "inverse",
    "step",
    "step-release",
];
/// `Q_max` shapes.
pub const Q_MAX_SHAPES: &[&str] = &["constant", "shaped", "shaped-strict", "antishaped"];
/// Knownness scaling modes.
pub const SCALINGS: &[&str] = &["fixed", "adaptive"];
/// Reward-shaping potentials.
pub const POTENTIALS: &[&str] = &["progress", "paper"];

/// Every setting, its type, range and meaning.
pub const SCHEMA: &[KeySpec] = &[
    KeySpec { key: "run.task", kind: Kind::Choice(TASK_CHOICES), doc: "task to train on" },
    KeySpec { key: "run.method", kind: Kind::Choice(super::presets::METHODS), doc: "method preset the run was built from (informational once resolved)" },
    KeySpec { key: "run.seed", kind: Kind::Int { min: 0, max: i64::MAX }, doc: "seed of every random stream of the run" },
    KeySpec { key: "run.episodes", kind: int(1), doc: "training episodes" },
    KeySpec { key: "run.updates_per_episode", kind: int(0), doc: "gradient updates after each training episode" },
    KeySpec { key: "run.eval_episodes", kind: int(0), doc: "greedy evaluation episodes (no optimism) after each training episode" },
    KeySpec { key: "run.exploration_radius", kind: pos(), doc: "radius of the epsilon-cover of visited (scaled) states that measures exploration amount" },
    KeySpec { key: "run.save_visited", kind: Kind::Bool, doc: "write every visited training state to visited.csv" },
    KeySpec { key: "run.checkpoint", kind: Kind::Bool, doc: "write the agent's parameters to checkpoint.bin at the end" },
    KeySpec { key: "env.max_episode_steps", kind: int(1), doc: "episode limit in agent steps (after frame skip)" },
    KeySpec { key: "env.frame_skip", kind: int(1), doc: "repeat each action this many times, rewards summed" },
    KeySpec { key: "env.settle_steps", kind: int(0), doc: "no-op settling steps at reset (MuJoCo tasks; 0 disables)" },
    KeySpec { key: "agent.kind", kind: Kind::Choice(AGENT_KINDS), doc: "base agent" },
    KeySpec { key: "agent.hidden", kind: int(1), doc: "hidden width H of the networks" },
    KeySpec { key: "agent.value_layers", kind: int(1), doc: "hidden layers of the value network" },
    KeySpec { key: "agent.centroids", kind: int(1), doc: "RBF centroids N" },
    KeySpec { key: "agent.temperature", kind: pos(), doc: "RBF temperature beta" },
    KeySpec { key: "agent.lr_value", kind: pos(), doc: "value-side learning rate (RMSprop)" },
    KeySpec { key: "agent.lr_location", kind: pos(), doc: "location-side learning rate (RMSprop)" },
    KeySpec { key: "agent.dropout", kind: Kind::Float { min: 0.0, max: 0.99, min_open: false }, doc: "dropout probability in the location network" },
    KeySpec { key: "agent.tau", kind: float(0.0, 1.0), doc: "Polyak rate of the target network" },
    KeySpec { key: "agent.gamma", kind: float(0.0, 1.0), doc: "discount factor" },
    KeySpec { key: "agent.reward_clip", kind: pos(), doc: "rewards clipped to +-reward_clip in updates" },
    KeySpec { key: "agent.batch_size", kind: int(1), doc: "minibatch size" },
    KeySpec { key: "agent.buffer_size", kind: int(1), doc: "replay capacity (transitions)" },
    KeySpec { key: "agent.policy", kind: Kind::Choice(POLICIES), doc: "training-episode policy noise: e_greedy (uniform action with prob episode^(-1/epsilon_decay)), gaussian, or greedy" },
    KeySpec { key: "agent.epsilon_decay", kind: pos(), doc: "e-greedy: random-action probability is episode^(-1/epsilon_decay) (release: 2.75)" },
    KeySpec { key: "agent.gaussian_std", kind: nonneg(), doc: "gaussian policy: noise standard deviation per action dimension" },
    KeySpec { key: "agent.gaussian_clip", kind: Kind::Bool, doc: "gaussian policy: clip noisy actions to the bounds (the release does not)" },
    KeySpec { key: "explore.kind", kind: Kind::Choice(EXPLORE_KINDS), doc: "exploration method" },
    KeySpec { key: "explore.q_max", kind: Kind::Float { min: f64::NEG_INFINITY, max: f64::INFINITY, min_open: false }, doc: "optimistic envelope Q_max (goal reward, or r_max / (1 - gamma))" },
    KeySpec { key: "explore.q_max_shape", kind: Kind::Choice(Q_MAX_SHAPES), doc: "constant Q_max, or MountainCar value shaping 100 gamma^m (shaped: the paper's m; shaped-strict: max(0, m-1), a sound bound) / anti-shaping 100 gamma^-m" },
    KeySpec { key: "explore.d0", kind: pos(), doc: "knownness lengthscale d0" },
    KeySpec { key: "explore.epsilon", kind: nonneg(), doc: "covering radius epsilon (0 keeps every distinct point: exact knownness)" },
    KeySpec { key: "explore.alpha", kind: pos(), doc: "action scaling alpha of the knownness metric" },
    KeySpec { key: "explore.kernel", kind: Kind::Choice(KERNELS), doc: "knownness kernel of the distance" },
    KeySpec { key: "explore.scaling", kind: Kind::Choice(SCALINGS), doc: "knownness scaling: fixed (bound_scale, alpha) or adaptive (appendix 2)" },
    KeySpec { key: "explore.bound_scale", kind: Kind::FloatOrList, doc: "per-state-dimension scale factors of the knownness metric (one number applies to all)" },
    KeySpec { key: "explore.clip_targets", kind: Kind::Bool, doc: "clip Q to Q_max before the optimistic blend (the release always does)" },
    KeySpec { key: "explore.min_points", kind: int(0), doc: "knownness is 0 everywhere until this many points were observed (release: 10)" },
    KeySpec { key: "explore.shaping_alpha", kind: nonneg(), doc: "reward shaping: weight of the potential-based term" },
    KeySpec { key: "explore.shaping_potential", kind: Kind::Choice(POTENTIALS), doc: "reward shaping potential: progress V=-|x-x_g| (rewards progress) or paper V=|x-x_g| (as printed)" },
];

/// Looks up a key's declaration.
pub fn spec_of(key: &str) -> Option<&'static KeySpec> {
    SCHEMA.iter().find(|k| k.key == key)
}

/// Errors of configuration: unknown keys, wrong types, values out of range, bad files.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A key that is not declared.
    #[error("unknown setting '{key}'{hint}; settings are: {allowed}")]
    UnknownKey {
        /// The key.
        key: String,
        /// ", did you mean ...?" or empty.
        hint: String,
        /// All keys of the section (or all sections).
        allowed: String,
    },
    /// A value of the wrong type or out of range.
    #[error("setting '{key}' = {value} is invalid: expected {expected}")]
    BadValue {
        /// The key.
        key: String,
        /// The value as written.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// Settings that are individually valid but not together.
    #[error("{0}")]
    Inconsistent(String),
    /// A `--set` argument that is not `key=value`.
    #[error("--set '{0}' is not of the form key=value (e.g. --set explore.d0=0.3)")]
    BadOverride(String),
    /// A config file that cannot be read or parsed.
    #[error("config file {path}: {reason}")]
    File {
        /// The path.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

/// Flattens a nested table into `section.key -> value` pairs (only one level of
/// sections is allowed).
pub fn flatten(table: &Table) -> Result<Vec<(String, Value)>, ConfigError> {
    let mut out = Vec::new();
    for (section, v) in table {
        match v {
            Value::Table(t) => {
                for (k, v) in t {
                    if let Value::Table(_) = v {
                        return Err(ConfigError::UnknownKey {
                            key: format!("{section}.{k}"),
                            hint: " (nested tables are not settings)".into(),
                            allowed: all_keys(),
                        });
                    }
                    out.push((format!("{section}.{k}"), v.clone()));
                }
            }
            _ => {
                return Err(ConfigError::UnknownKey {
                    key: section.clone(),
                    hint: hint_for(section),
                    allowed: "sections [run], [env], [agent], [explore]".into(),
                })
            }
        }
    }
    Ok(out)
}

fn all_keys() -> String {
    SCHEMA.iter().map(|k| k.key).collect::<Vec<_>>().join(", ")
}

fn hint_for(key: &str) -> String {
    // A bare name that exists in exactly one section.
    let bare: Vec<&str> = SCHEMA
        .iter()
        .filter(|k| k.key.split('.').nth(1) == Some(key))
        .map(|k| k.key)
        .collect();
    if bare.len() == 1 {
        return format!(" (did you mean '{}'?)", bare[0]);
    }
    // Smallest edit distance among declared keys.
    let best = SCHEMA
        .iter()
        .map(|k| (edit_distance(k.key, key), k.key))
        .min_by_key(|(d, _)| *d);
    match best {
        Some((d, k)) if d <= 3 => format!(" (did you mean '{k}'?)"),
        _ => String::new(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Sets `key` (`section.name`) in a nested table, creating the section.
pub fn set_key(table: &mut Table, key: &str, value: Value) -> Result<(), ConfigError> {
    let Some((section, name)) = key.split_once('.') else {
        return Err(ConfigError::UnknownKey {
            key: key.into(),
            hint: hint_for(key),
            allowed: all_keys(),
        });
    };
    let sec = table
        .entry(section.to_string())
        .or_insert_with(|| Value::Table(Table::new()));
    match sec {
        Value::Table(t) => {
            t.insert(name.to_string(), value);
            Ok(())
        }
        _ => Err(ConfigError::UnknownKey {
            key: key.into(),
            hint: String::new(),
            allowed: all_keys(),
        }),
    }
}

/// Reads a key from a nested table.
pub fn get_key<'a>(table: &'a Table, key: &str) -> Option<&'a Value> {
    let (section, name) = key.split_once('.')?;
    table.get(section)?.as_table()?.get(name)
}

/// Merges `over` into `base` key by key (both nested one level).
pub fn merge(base: &mut Table, over: &Table) -> Result<(), ConfigError> {
    for (k, v) in flatten(over)? {
        set_key(base, &k, v)?;
    }
    Ok(())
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

fn show(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

fn bad(key: &str, v: &Value, kind: &Kind) -> ConfigError {
    ConfigError::BadValue {
        key: key.into(),
        value: show(v),
        expected: kind.to_string(),
    }
}

/// Checks one value against its declaration.
pub fn check_value(spec: &KeySpec, v: &Value) -> Result<(), ConfigError> {
    let key = spec.key;
    match spec.kind {
        Kind::Float { min, max, min_open } => {
            let x = match v {
                Value::Float(x) => *x,
                Value::Integer(i) => *i as f64,
                _ => return Err(bad(key, v, &spec.kind)),
            };
            let lo_ok = if min_open { x > min } else { x >= min };
            if !x.is_finite() || !lo_ok || x > max {
                return Err(bad(key, v, &spec.kind));
            }
        }
        Kind::Int { min, max } => match v {
            Value::Integer(i) if *i >= min && *i <= max => {}
            _ => return Err(bad(key, v, &spec.kind)),
        },
        Kind::Bool => {
            if !matches!(v, Value::Boolean(_)) {
                return Err(bad(key, v, &spec.kind));
            }
        }
        Kind::Choice(c) => match v {
            Value::String(s) if c.contains(&s.as_str()) => {}
            _ => return Err(bad(key, v, &spec.kind)),
        },
        Kind::FloatOrList => {
            let ok = |x: &Value| match x {
                Value::Float(f) => f.is_finite() && *f > 0.0,
                Value::Integer(i) => *i > 0,
                _ => false,
            };
            let fine = match v {
                Value::Array(a) => !a.is_empty() && a.iter().all(ok),
                x => ok(x),
            };
            if !fine {
                return Err(bad(key, v, &spec.kind));
            }
        }
    }
    Ok(())
}

/// Checks every key of a table: declared, right type, in range.
pub fn check_table(table: &Table) -> Result<(), ConfigError> {
    for (k, v) in flatten(table)? {
        let Some(spec) = spec_of(&k) else {
            let section = k.split('.').next().unwrap_or("");
            let in_section: Vec<&str> = SCHEMA
                .iter()
                .filter(|s| s.key.starts_with(&format!("{section}.")))
                .map(|s| s.key)
                .collect();
            return Err(ConfigError::UnknownKey {
                hint: hint_for(&k),
                allowed: if in_section.is_empty() {
                    "sections [run], [env], [agent], [explore]".into()
                } else {
                    in_section.join(", ")
                },
                key: k,
            });
        };
        check_value(spec, &v)?;
    }
    Ok(())
}

/// Run-level settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Task name.
    pub task: String,
    /// Method preset name.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: usize,
    /// Updates after each episode.
    pub updates_per_episode: usize,
    /// Evaluation episodes after each training episode.
    pub eval_episodes: usize,
    /// Radius of the exploration-amount cover.
    pub exploration_radius: f64,
    /// Write visited.csv.
    pub save_visited: bool,
    /// Write checkpoint.bin.
    pub checkpoint: bool,
}

/// Environment settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSettings {
    /// Episode limit.
    pub max_episode_steps: usize,
    /// Frame skip.
    pub frame_skip: usize,
    /// No-op settling steps.
    pub settle_steps: usize,
}

/// Policy noise of training episodes.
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

/// Agent settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSettings {
    /// Agent kind (`rbfdqn`, `random`).
    pub kind: String,
    /// Hidden width.
    pub hidden: usize,
    /// Value-network hidden layers.
    pub value_layers: usize,
    /// Centroids N.
    pub centroids: usize,
    /// Temperature beta.
    pub temperature: f64,
    /// Value-side learning rate.
    pub lr_value: f64,
    /// Location-side learning rate.
    pub lr_location: f64,
    /// Dropout.
    pub dropout: f64,
    /// Polyak tau.
    pub tau: f64,
    /// Discount.
    pub gamma: f64,
    /// Reward clip.
    pub reward_clip: f64,
    /// Batch size.
    pub batch_size: usize,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Training policy.
    pub policy: Policy,
}

/// Explorer settings (not every kind uses every field).
#[derive(Debug, Clone, PartialEq)]
pub struct ExploreSettings {
    /// Explorer kind.
    pub kind: String,
    /// Q_max.
    pub q_max: f64,
    /// Q_max shape.
    pub q_max_shape: String,
    /// Lengthscale d0.
    pub d0: f64,
    /// Covering radius.
    pub epsilon: f64,
    /// Action scaling alpha.
    pub alpha: f64,
    /// Kernel name.
    pub kernel: String,
    /// `fixed` or `adaptive`.
    pub scaling: String,
    /// Per-state-dimension scale (already broadcast to the state dimension).
    pub bound_scale: Vec<f64>,
    /// Clip Q to Q_max before blending.
    pub clip_targets: bool,
    /// Points before knownness becomes non-zero.
    pub min_points: usize,
    /// Reward-shaping weight.
    pub shaping_alpha: f64,
    /// Reward-shaping potential.
    pub shaping_potential: String,
}

/// Checked settings of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// `[run]`.
    pub run: RunSettings,
    /// `[env]`.
    pub env: EnvSettings,
    /// `[agent]`.
    pub agent: AgentSettings,
    /// `[explore]`.
    pub explore: ExploreSettings,
    /// The full resolved table (written to the run folder as config.toml).
    pub table: Table,
}

/// Observation dimension of each task (for settings that depend on it).
pub fn task_obs_dim(task: &str) -> Option<usize> {
    Some(match task {
        "pointmaze" | "mountaincar" => 2,
        "pendulum" => 3,
        "acrobot" => 6,
        "ball_in_cup" => 8,
        "hopper" => 15,
        _ => return None,
    })
}

struct Reader<'a>(&'a Table);

impl Reader<'_> {
    fn get(&self, key: &str) -> Result<&Value, ConfigError> {
        get_key(self.0, key).ok_or_else(|| {
            ConfigError::Inconsistent(format!(
                "setting '{key}' is missing ({})",
                spec_of(key).map(|s| s.doc).unwrap_or("undeclared")
            ))
        })
    }
    fn f(&self, key: &str) -> Result<f64, ConfigError> {
        let v = self.get(key)?;
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .ok_or_else(|| bad(key, v, &spec_of(key).expect("declared").kind))
    }
    fn u(&self, key: &str) -> Result<usize, ConfigError> {
        let v = self.get(key)?;
        v.as_integer()
            .and_then(|i| usize::try_from(i).ok())
            .ok_or_else(|| bad(key, v, &spec_of(key).expect("declared").kind))
    }
    fn b(&self, key: &str) -> Result<bool, ConfigError> {
        let v = self.get(key)?;
        v.as_bool()
            .ok_or_else(|| bad(key, v, &spec_of(key).expect("declared").kind))
    }
    fn s(&self, key: &str) -> Result<String, ConfigError> {
        let v = self.get(key)?;
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| bad(key, v, &spec_of(key).expect("declared").kind))
    }
}

impl Settings {
    /// The one validation step: checks every key of `table` against [`SCHEMA`], then
    /// the cross-setting rules, and builds typed settings.
    pub fn from_table(table: Table) -> Result<Settings, ConfigError> {
        check_table(&table)?;
        let r = Reader(&table);
        let task = r.s("run.task")?;
        let run = RunSettings {
            method: r.s("run.method")?,
            seed: r.u("run.seed")? as u64,
            episodes: r.u("run.episodes")?,
            updates_per_episode: r.u("run.updates_per_episode")?,
            eval_episodes: r.u("run.eval_episodes")?,
            exploration_radius: r.f("run.exploration_radius")?,
            save_visited: r.b("run.save_visited")?,
            checkpoint: r.b("run.checkpoint")?,
            task: task.clone(),
        };
        let env = EnvSettings {
            max_episode_steps: r.u("env.max_episode_steps")?,
            frame_skip: r.u("env.frame_skip")?,
            settle_steps: r.u("env.settle_steps")?,
        };
        let policy = match r.s("agent.policy")?.as_str() {
            "e_greedy" => Policy::EGreedy {
                decay: r.f("agent.epsilon_decay")?,
            },
            "gaussian" => Policy::Gaussian {
                std: r.f("agent.gaussian_std")?,
                clip: r.b("agent.gaussian_clip")?,
            },
            _ => Policy::Greedy,
        };
        let agent = AgentSettings {
            kind: r.s("agent.kind")?,
            hidden: r.u("agent.hidden")?,
            value_layers: r.u("agent.value_layers")?,
            centroids: r.u("agent.centroids")?,
            temperature: r.f("agent.temperature")?,
            lr_value: r.f("agent.lr_value")?,
            lr_location: r.f("agent.lr_location")?,
            dropout: r.f("agent.dropout")?,
            tau: r.f("agent.tau")?,
            gamma: r.f("agent.gamma")?,
            reward_clip: r.f("agent.reward_clip")?,
            batch_size: r.u("agent.batch_size")?,
            buffer_size: r.u("agent.buffer_size")?,
            policy,
        };
        let obs_dim = task_obs_dim(&task).unwrap_or(0);
        let bs_val = r.get("explore.bound_scale")?;
        let to_f = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let bound_scale: Vec<f64> = match bs_val {
            Value::Array(a) => a.iter().filter_map(to_f).collect(),
            v => vec![to_f(v).unwrap_or(1.0); obs_dim],
        };
        if bound_scale.len() != obs_dim {
            return Err(ConfigError::BadValue {
                key: "explore.bound_scale".into(),
                value: show(bs_val),
                expected: format!(
                    "one number, or a list of {obs_dim} numbers (task '{task}' has {obs_dim} state dimensions)"
                ),
            });
        }
        let explore = ExploreSettings {
            kind: r.s("explore.kind")?,
            q_max: r.f("explore.q_max")?,
            q_max_shape: r.s("explore.q_max_shape")?,
            d0: r.f("explore.d0")?,
            epsilon: r.f("explore.epsilon")?,
            alpha: r.f("explore.alpha")?,
            kernel: r.s("explore.kernel")?,
            scaling: r.s("explore.scaling")?,
            bound_scale,
            clip_targets: r.b("explore.clip_targets")?,
            min_points: r.u("explore.min_points")?,
            shaping_alpha: r.f("explore.shaping_alpha")?,
            shaping_potential: r.s("explore.shaping_potential")?,
        };
        // Cross-setting rules.
        if explore.q_max_shape != "constant" && task != "mountaincar" {
            return Err(ConfigError::Inconsistent(format!(
                "explore.q_max_shape = \"{}\" is defined for task 'mountaincar' only (task is '{task}'); use \"constant\"",
                explore.q_max_shape
            )));
        }
        if explore.kind == "reward_shaping" && task != "mountaincar" {
            return Err(ConfigError::Inconsistent(format!(
                "explore.kind = \"reward_shaping\" has a potential for task 'mountaincar' only (task is '{task}')"
            )));
        }
        if agent.kind == "random" && explore.kind != "none" {
            return Err(ConfigError::Inconsistent(format!(
                "agent.kind = \"random\" does not learn, so explore.kind must be \"none\" (got \"{}\")",
                explore.kind
            )));
        }
        if env.settle_steps > 0 && matches!(task.as_str(), "pointmaze" | "mountaincar") {
            return Err(ConfigError::Inconsistent(format!(
                "env.settle_steps applies to MuJoCo tasks only; task '{task}' needs 0"
            )));
        }
        Ok(Settings {
            run,
            env,
            agent,
            explore,
            table,
        })
    }

    /// The environment options of these settings.
    pub fn task_options(&self) -> crate::env::TaskOptions {
        crate::env::TaskOptions {
            max_episode_steps: self.env.max_episode_steps,
            frame_skip: self.env.frame_skip,
            settle_steps: self.env.settle_steps,
        }
    }

    /// The resolved settings as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).unwrap_or_default()
    }
}
