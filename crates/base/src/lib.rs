//! The small pieces that the application `doie` and its knownness engine
//! (`doie-knownness`) share: named choices of settings ([`choice`], the [`choices!`]
//! macro), the binary state of checkpoints ([`persist`]), seeded random streams
//! ([`rng`]), runtime selection of vector instructions ([`simd`]), the thread count of
//! one run ([`parallel`]) and the tie rule of an argmax ([`argmax`]).
#![warn(missing_docs)]

pub mod choice;
pub mod parallel;
pub mod persist;
pub mod rng;
pub mod simd;

/// The index and value of the first largest value of `row` (ties go to the first,
/// NaN never wins; `(0, -inf)` for an empty or all-NaN row): the rule RBFDQN's greedy
/// action and DOIE's bounded best-candidate search share.
pub fn argmax(row: &[f32]) -> (usize, f32) {
    let mut best = (0, f32::NEG_INFINITY);
    for (i, &v) in row.iter().enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best
}
