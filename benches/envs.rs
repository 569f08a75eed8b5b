//! Benchmarks: envs. TODO.
fn main() {}
