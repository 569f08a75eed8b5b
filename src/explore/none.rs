//! No directed exploration: plain RBFDQN (its e-greedy or Gaussian policy noise is the
//! training loop's business, not an explorer's).

use super::Explorer;

/// The neutral explorer: every hook keeps its default.
#[derive(Debug, Clone, Default)]
pub struct NoExplorer;

impl Explorer for NoExplorer {
    fn name(&self) -> &str {
        "none"
    }
}
