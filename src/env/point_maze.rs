//! PointMaze ("square_large" of Trott et al. 2019). TODO(env helper).

use super::{Env, EnvError, EnvSpec, StepResult};

/// The PointMaze task.
pub struct PointMaze {
    spec: EnvSpec,
}

impl PointMaze {
    /// A new maze.
    pub fn new() -> Self {
        todo!()
    }
}

impl Default for PointMaze {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for PointMaze {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
        todo!()
    }
    fn step(&mut self, _action: &[f64]) -> StepResult {
        todo!()
    }
    fn set_state(&mut self, _state: &[f64]) -> Result<Vec<f64>, EnvError> {
        todo!()
    }
}
