//! The run folder: one per (task, method, seed), its layout, writing it as a run goes
//! ([`RunDir`]) and reading it back typed ([`RunData`], [`load_runs`]) for report,
//! plot and sweep.
//!
//! | file | what |
//! |---|---|
//! | `config.toml` | the resolved settings (re-runnable with `--config`) |
//! | `spec.json` | the task's [`EnvSpec`](crate::env::EnvSpec): dimensions, bounds, floor plan |
//! | `metrics.csv` | one row per episode, header with units, flushed every episode |
//! | `visited.csv` | every visited training state: `episode,step,obs_0..` |
//! | `checkpoint.bin` | the whole run's state after the last checkpointed episode ([`checkpoint`]) |
//! | explorer files | e.g. DOIE's `covering_set.csv` and `knownness.json` |
//! | `summary.json` | written last: its presence marks a finished run |
//! | `extension.toml` | only while `--resume --episodes N` sets the folder up: N |
//! | `../.seed<N>.lock` | beside the folder: the writer's lock ([`RunLock`]) |
//!
//! One process writes a folder at a time: every writer (a new run, `--resume`,
//! `--force`) first takes the folder's [`RunLock`] (`.<name>.lock` beside it).
//!
//! A folder that exists is never overwritten: without `force` the run is refused
//! (finished or not); with `force` the old folder is kept, renamed to
//! `<name>.replaced-<unix seconds>`, so no data is lost.

pub mod checkpoint;
pub(crate) mod layout;
mod lock;
mod reader;
mod writer;

pub use checkpoint::{Checkpoint, CheckpointError};
pub use layout::{
    is_finished, label, run_path, RunDirError, CHECKPOINT_FILE, CONFIG_FILE, COVER_FILE,
    EXTENSION_FILE, META_FILE, METRICS_FILE, SPEC_FILE, SUMMARY_FILE, VISITED_FILE,
};
pub use lock::RunLock;
pub use reader::{
    is_nested, load_all, load_nonempty, load_run, load_runs, own_runs, Loaded, RunData,
};
pub use writer::RunDir;
