//! Knownness over an epsilon-covering set. TODO(knownness helper).
