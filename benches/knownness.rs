//! Benchmarks: knownness. TODO.
fn main() {}
