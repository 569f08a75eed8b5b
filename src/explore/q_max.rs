//! `Q_max` providers. TODO(knownness helper).
