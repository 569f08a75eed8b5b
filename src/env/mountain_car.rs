//! MountainCar (continuous). TODO(env helper).

use super::{Env, EnvError, EnvSpec, StepResult};

/// The MountainCar task.
pub struct MountainCar {
    spec: EnvSpec,
}

impl MountainCar {
    /// A new task.
    pub fn new() -> Self {
        todo!()
    }
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for MountainCar {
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
