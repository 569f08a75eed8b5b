//! The errors of settings: unknown keys, wrong types, values out of range, bad files.
//! Each message names the key, the value and what is allowed.

/// Errors of configuration: unknown keys, wrong types, values out of range, bad files.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A key that is not declared.
    #[error("unknown setting '{key}'{hint}; settings are: {allowed}")]
    UnknownKey {
        /// The key.
        key: String,
        /// ", did you mean ...?" or empty.
        hint: String,
        /// All keys of the section (or all sections).
        allowed: String,
    },
    /// A value of the wrong type or out of range.
    #[error("setting '{key}' = {value} is invalid: expected {expected}")]
    BadValue {
        /// The key.
        key: String,
        /// The value as written.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// Settings that are individually valid but not together.
    #[error("{0}")]
    Inconsistent(String),
    /// A `--set` argument that is not `key=value`.
    #[error("--set '{0}' is not of the form key=value (e.g. --set explore.doie.d0=0.3)")]
    BadOverride(String),
    /// A config file that cannot be read or parsed.
    #[error("config file {path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
}
