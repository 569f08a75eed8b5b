//! # doie
//!
//! Deep Optimistic Initialization for Exploration (DOIE, Lobel et al., AAAI 2022) in Rust:
//! an agent's Q-function is kept optimistic where the agent has not been, measured by
//! nearest-neighbour *knownness* over an epsilon-covering set of the state-actions it has
//! seen, and blended with an optimistic envelope `Q_max`.
//!
//! Data flows one way: settings ([`experiment::settings`]) -> parts (env
//! ([`mod@env`]), agent ([`agent`]), explorer ([`explore`])) -> episode -> replay
//! ([`replay`]) and explorer -> updates -> evaluation -> metrics ([`metrics`]) -> run
//! folder ([`runs`]) -> report ([`report`]) and figures ([`plot`]). The training loop
//! that drives it is [`experiment::train`].
//!
//! The names a library user needs are in the [`prelude`]. Train a short DOIE run on
//! PointMaze in memory and look at its summary:
//!
//! ```
//! use doie::prelude::*;
//!
//! let settings = settings_for("pointmaze", "doie", Profile::Paper, None, &[
//!     "run.episodes=3".into(),
//!     "run.updates_per_episode=2".into(),
//!     "agent.hidden=16".into(),
//!     "replay.batch_size=32".into(),
//! ])?;
//! let mut trainer = Trainer::new(settings)?;
//! let summary = trainer.run(&mut NullSink)?;
//! assert_eq!(summary.episodes, 3);
//! assert_eq!(summary.env_steps, 150); // 50 steps per PointMaze episode
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod agent;
// Timing helpers for `benches/` (which can only reach public items); not part of the
// library's API.
#[doc(hidden)]
pub use doie_base::choice;
pub use doie_base::choices;
pub mod console;
pub mod csv;
pub mod env;
pub mod experiment;
pub mod explore;
pub mod memory;
pub mod metrics;
pub use doie_base::persist;
pub use doie_nn as nn;
pub mod plot;
pub mod provenance;
pub mod replay;
pub mod report;
pub mod results;
pub use doie_base::rng;
pub mod runs;

/// The README's examples, compiled and run as doc tests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

/// The names most uses need: settings, the trainer, the parts' traits, the run folder.
pub mod prelude {
    pub use crate::agent::Agent;
    pub use crate::env::{make_env, Env, EnvSpec, Task};
    pub use crate::experiment::presets::Profile;
    pub use crate::experiment::{
        settings_for, train_run, Method, Settings, SettingsRequest, Trainer, UncheckedSettings,
    };
    pub use crate::explore::{Candidates, Explorer, Phase};
    pub use crate::metrics::{MetricsRow, NullSink, Sink, Summary};
    pub use crate::replay::{Batch, Episode};
    pub use crate::runs::{load_runs, RunData};
}
