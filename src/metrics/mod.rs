//! Metrics. TODO.
