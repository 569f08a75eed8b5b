//! The benches' timing harness (`benches/support`): its order statistics and its
//! paired rounds.

#[path = "../benches/support/mod.rs"]
mod support;

use support::{paired, ratio_summary, summarize};

#[test]
fn summaries_are_order_statistics() {
    // Ten samples, shuffled: median is the 6th smallest (index 5), p90 the 10th.
    let t = vec![7.0, 1.0, 9.0, 3.0, 10.0, 2.0, 8.0, 4.0, 6.0, 5.0];
    let s = summarize(t);
    assert_eq!((s.median, s.min, s.p90, s.samples), (6.0, 1.0, 10.0, 10));
    let one = summarize(vec![2.5]);
    assert_eq!((one.median, one.min, one.p90), (2.5, 2.5, 2.5));
}

#[test]
fn ratios_pair_rounds_not_medians() {
    // A host that slows down for the second half: each round's b is twice its a,
    // while the two medians come from different halves.
    let a = [1.0, 1.0, 1.0, 3.0, 3.0];
    let b = [2.0, 2.0, 2.0, 6.0, 6.0];
    let (med, (lo, hi)) = ratio_summary(&a, &b);
    assert_eq!((med, lo, hi), (2.0, 2.0, 2.0));
    // Ratios 0.5, 1, 2, 4 sorted: median index 2, quartiles at 1 and 3.
    let (med, (lo, hi)) = ratio_summary(&[4.0, 1.0, 2.0, 1.0], &[2.0, 1.0, 4.0, 4.0]);
    assert_eq!((med, lo, hi), (2.0, 1.0, 4.0));
    // Where they differ: rounds' ratios 3, 1, 1 (median 1), medians 2 and 3 (1.5).
    let (a, b) = ([1.0, 2.0, 10.0], [3.0, 2.0, 10.0]);
    assert_eq!(ratio_summary(&a, &b).0, 1.0);
    assert_eq!(
        summarize(b.to_vec()).median / summarize(a.to_vec()).median,
        1.5
    );
}

#[test]
fn paired_alternates_blocks_and_counts_every_call() {
    let log = std::cell::RefCell::new(String::new());
    let p = paired(
        3,
        2,
        || log.borrow_mut().push('a'),
        || log.borrow_mut().push('b'),
    );
    // Each block: one untimed call, then two timed; a's block first in even rounds.
    assert_eq!(*log.borrow(), "aaabbbbbbaaaaaabbb");
    assert_eq!((p.a.samples, p.b.samples, p.ratios), (6, 6, 3));
}
