//! OptBias baseline (Machado, Srinivasan and Bowling 2015): optimism through the value
//! network's bias, i.e. `Q_max` added to every value-network output. Nothing else
//! changes, so generalisation learns the optimism away quickly (the paper's point).

use super::Explorer;

/// Adds a constant `Q_max` to every value output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptBias {
    /// The bias (`Q_max` of the task).
    pub q_max: f32,
}

impl OptBias {
    /// OptBias with the task's `Q_max`.
    pub fn new(q_max: f32) -> Self {
        OptBias { q_max }
    }
}

impl Explorer for OptBias {
    fn name(&self) -> &str {
        "opt_bias"
    }

    fn value_bias(&self) -> f32 {
        self.q_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::Phase;

    #[test]
    fn only_the_bias_changes() {
        let e = OptBias::new(100.0);
        assert_eq!(e.value_bias(), 100.0);
        assert!(!e.is_optimistic(Phase::Act) && !e.is_optimistic(Phase::Bootstrap));
        assert_eq!(e.name(), "opt_bias");
    }
}
