//! The loop's own progress between episodes (`LoopState`). What a checkpoint holds,
//! and how a trainer is rebuilt from one, is in [`crate::experiment::resume`].

use crate::env::EnvSpec;
use crate::experiment::settings::Settings;
use crate::metrics::{CoverageGrid, MetricsRow, StateCover};

/// The loop's own progress, carried across episodes.
#[derive(Debug)]
pub(crate) struct LoopState {
    /// Training episodes finished.
    pub(crate) episode: usize,
    pub(crate) env_steps: usize,
    pub(crate) updates: usize,
    pub(crate) diverged_at: Option<usize>,
    /// The epsilon-cover of visited states (the exploration amount).
    pub(crate) cover: StateCover,
    /// Tasks on a plane: visited cells.
    pub(crate) grid: Option<CoverageGrid>,
    /// Every finished episode's row (for the summary).
    pub(crate) rows: Vec<MetricsRow>,
    /// Seconds the run spent before it was last resumed (its rows' times).
    pub(crate) earlier_seconds: f64,
}

impl LoopState {
    pub(crate) fn new(settings: &Settings, spec: &EnvSpec) -> Self {
        let radius = settings.run().exploration_radius;
        LoopState {
            episode: 0,
            env_steps: 0,
            updates: 0,
            diverged_at: None,
            cover: StateCover::new(settings.bound_scale().to_vec(), radius),
            grid: spec.floor_plan.as_ref().map(CoverageGrid::for_floor),
            rows: Vec::new(),
            earlier_seconds: 0.0,
        }
    }
}
