//! Experiments: presets and validated configuration ([`presets`], [`config`]), the
//! factories that turn settings into pieces ([`build`]), the training loop
//! ([`train`]) and the run folder ([`run_dir`]).

pub mod build;
pub mod config;
pub mod presets;
pub mod report;
pub mod run_dir;
pub mod sweep;
pub mod train;

pub use config::{ConfigError, Settings};
pub use train::{MetricsRow, Summary, Trainer};

use std::path::Path;

use presets::Profile;

/// Builds checked settings for a task and method: presets, then an optional config
/// file, then `key=value` overrides, then validation.
pub fn settings_for(
    task: &str,
    method: &str,
    profile: Profile,
    file: Option<&Path>,
    overrides: &[String],
) -> Result<Settings, ConfigError> {
    let mut table = presets::resolve(task, method, profile)?;
    if let Some(f) = file {
        let t = config::read_file(f)?;
        config::check_table(&t)?;
        config::merge(&mut table, &t)?;
    }
    for o in overrides {
        let (k, v) = config::parse_override(o)?;
        let mut one = toml::Table::new();
        config::set_key(&mut one, &k, v)?;
        config::check_table(&one)?;
        config::merge(&mut table, &one)?;
    }
    Settings::from_table(table)
}
