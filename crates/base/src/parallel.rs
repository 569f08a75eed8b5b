//! Threads for one run's updates: [`set_threads`] picks how many; the large matrix
//! products (the application's `nn::matmul`) run their two halves side by side, the elementwise
//! passes (optimisers, Polyak averaging) split their parameters, and [`both`] runs two
//! independent passes side by side (RBFDQN's target pass and online forward, its two
//! networks; TD3's twin critics).
//!
//! Results are bit-identical for every thread count: no sum changes its order. A
//! product is cut into halves by its shape alone, whatever the thread count, so the
//! same gemm calls run either way; an elementwise pass computes each element by itself;
//! the two halves of [`both`] write disjoint buffers. `tests` in the training loop
//! compare whole runs at 1 and 2 threads.

use std::cell::Cell;

thread_local! {
    /// Per calling thread, so runs (and tests) side by side in one process keep their own.
    static THREADS: Cell<usize> = const { Cell::new(1) };
}

/// Elementwise passes shorter than this stay on one thread (spawning costs more).
pub const MIN_PARALLEL_LEN: usize = 1 << 15;

/// Uses `n >= 1` threads from now on for the work started from this thread. The first
/// call with `n > 1` in the process sizes the worker pool; later calls can use fewer
/// threads, not more than that.
pub fn set_threads(n: usize) {
    let n = n.max(1);
    if n > 1 {
        // Fails when the pool exists already: then it keeps its size.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    let cap = if n > 1 {
        rayon::current_num_threads()
    } else {
        1
    };
    THREADS.with(|t| t.set(n.min(cap).max(1)));
}

/// The thread count in use.
pub fn threads() -> usize {
    THREADS.with(Cell::get)
}

/// The machine's logical cores.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `a` and `b`, side by side when more than one thread is in use, else one
/// after the other; returns both results. Callers give each its own buffers, so the
/// bits do not depend on which. Both run with the caller's thread count (rayon runs
/// them on its workers, whose own count would otherwise be 1), so the products and
/// knownness batches inside them still split, the idle worker taking the second half.
pub fn both<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    let n = threads();
    if n > 1 {
        rayon::join(|| with_threads(n, a), || with_threads(n, b))
    } else {
        let ra = a();
        (ra, b())
    }
}

/// Runs `f` on one of the pool's workers when more than one thread is in use (else
/// here), with this thread's count, and waits for it. A whole update run this way
/// makes its side-by-side passes from a worker: the other worker, spinning between
/// passes, takes the second half, and the caller sleeps once per update instead of
/// once per pass (a caller outside the pool blocks on every `join` it makes).
pub fn on_pool<R, F>(f: F) -> R
where
    F: FnOnce() -> R + Send,
    R: Send,
{
    let n = threads();
    if n > 1 && rayon::current_thread_index().is_none() {
        rayon::scope(|_| with_threads(n, f))
    } else {
        f()
    }
}

/// Runs `f` with this thread's count set to `n`, then puts the old count back.
fn with_threads<R>(n: usize, f: impl FnOnce() -> R) -> R {
    let old = THREADS.with(|t| t.replace(n));
    let r = f();
    THREADS.with(|t| t.set(old));
    r
}

/// Chunk length for an elementwise pass over `len` values: the whole slice on one
/// thread, else about one chunk per thread (a multiple of 64 values).
pub fn chunk_len(len: usize) -> usize {
    let t = threads();
    if t == 1 || len < MIN_PARALLEL_LEN {
        len.max(1)
    } else {
        len.div_ceil(t).next_multiple_of(64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_runs_its_halves_with_the_callers_thread_count() {
        set_threads(2);
        assert_eq!(both(threads, threads), (2, 2));
        // Nested: a half's own halves see it too.
        assert_eq!(both(|| both(threads, threads), threads), ((2, 2), 2));
        set_threads(1);
        assert_eq!(both(threads, threads), (1, 1));
    }

    #[test]
    fn on_pool_runs_on_a_worker_with_the_callers_thread_count() {
        let here = || (rayon::current_thread_index().is_some(), threads());
        set_threads(2);
        assert_eq!(on_pool(here), (true, 2), "on a worker, two threads");
        // From a worker it runs in place; its halves still split.
        assert_eq!(on_pool(|| on_pool(here)), (true, 2));
        assert_eq!(on_pool(|| both(threads, threads)), (2, 2));
        set_threads(1);
        assert_eq!(on_pool(here), (false, 1), "one thread: right here");
    }
}
