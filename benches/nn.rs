//! Benchmarks: nn. TODO.
fn main() {}
