//! Experiments. TODO.
