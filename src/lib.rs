//! # doie
//!
//! Deep Optimistic Initialization for Exploration (DOIE, Lobel et al., AAAI 2022) in Rust:
//! an agent's Q-function is kept optimistic where the agent has not been, measured by
//! nearest-neighbour *knownness* over an epsilon-covering set of the state-actions it has
//! seen, and blended with an optimistic envelope `Q_max`.
//!
//! Data flows one way:
//! config ([`experiment`]) -> (env ([`mod@env`]), agent ([`agent`]), explorer ([`explore`]))
//! -> episode -> replay ([`replay`]) and explorer -> updates -> evaluation -> metrics
//! ([`metrics`]) -> run folder.
#![warn(missing_docs)]

pub mod agent;
pub mod bench_util;
pub mod env;
pub mod experiment;
pub mod explore;
pub mod metrics;
pub mod nn;
pub mod plot;
pub mod replay;
pub mod rng;
