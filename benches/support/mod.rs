//! A small timing harness for the `benches/` programs (`cargo bench`): runs a closure
//! repeatedly and reports the median, so benchmarks need no heavy framework. Each
//! bench includes it as a module and uses a part of it.

#![allow(dead_code)]

use std::time::Instant;

/// Timing summary of one benchmark, in seconds per call.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Median seconds per call.
    pub median: f64,
    /// Fastest call.
    pub min: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Number of timed calls.
    pub samples: usize,
}

/// Calls `f` `warmup` times untimed, then `samples` times timed; returns the summary.
pub fn time<F: FnMut()>(warmup: usize, samples: usize, mut f: F) -> Timing {
    for _ in 0..warmup {
        f();
    }
    let t: Vec<f64> = (0..samples.max(1)).map(|_| seconds(&mut f)).collect();
    summarize(t)
}

/// Seconds one call of `f` takes.
fn seconds<F: FnMut() + ?Sized>(f: &mut F) -> f64 {
    let s = Instant::now();
    f();
    s.elapsed().as_secs_f64()
}

/// The summary of per-call times (at least one).
pub fn summarize(mut t: Vec<f64>) -> Timing {
    assert!(!t.is_empty(), "no samples");
    t.sort_by(|a, b| a.total_cmp(b));
    Timing {
        median: t[t.len() / 2],
        min: t[0],
        p90: t[(t.len() * 9 / 10).min(t.len() - 1)],
        samples: t.len(),
    }
}

/// Two calls timed in alternating blocks (see [`paired`]).
#[derive(Debug, Clone, Copy)]
pub struct Paired {
    /// The first call's times (every timed call).
    pub a: Timing,
    /// The second call's times.
    pub b: Timing,
    /// The median over rounds of `b / a`: the median of the second call's block in a
    /// round over the first's.
    pub ratio: f64,
    /// The lower and upper quartiles of those ratios.
    pub quartiles: (f64, f64),
    /// How many rounds (ratios).
    pub ratios: usize,
}

/// Times `a` and `b` in alternating blocks: each of `rounds` rounds runs one untimed
/// call and then `block` timed calls of each (`a`'s block first in even rounds, `b`'s
/// in odd ones). Summarises every timed call of each and, within each round, the ratio
/// of the two blocks' medians (a median, so one call slowed by the host does not move
/// its round). On a host whose speed drifts (other tenants, clock
/// changes), both blocks of a round run in the same conditions, so the median of the
/// rounds' ratios is steadier than the ratio of two medians taken minutes apart. The
/// untimed call lets each block start from its own steady state (its caches, and for a
/// thread-count comparison a worker that has been woken).
pub fn paired<FA: FnMut(), FB: FnMut()>(
    rounds: usize,
    block: usize,
    mut a: FA,
    mut b: FB,
) -> Paired {
    let (rounds, block) = (rounds.max(1), block.max(1));
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    let (mut sa, mut sb) = (Vec::with_capacity(rounds), Vec::with_capacity(rounds));
    let run = |f: &mut dyn FnMut(), times: &mut Vec<f64>, medians: &mut Vec<f64>| {
        f();
        let mut t: Vec<f64> = (0..block).map(|_| seconds(f)).collect();
        times.extend_from_slice(&t);
        t.sort_by(|x, y| x.total_cmp(y));
        medians.push(t[block / 2]);
    };
    for r in 0..rounds {
        if r % 2 == 0 {
            run(&mut a, &mut ta, &mut sa);
            run(&mut b, &mut tb, &mut sb);
        } else {
            run(&mut b, &mut tb, &mut sb);
            run(&mut a, &mut ta, &mut sa);
        }
    }
    let (ratio, quartiles) = ratio_summary(&sa, &sb);
    Paired {
        a: summarize(ta),
        b: summarize(tb),
        ratio,
        quartiles,
        ratios: rounds,
    }
}

/// The median and the lower and upper quartiles of `b[i] / a[i]` (same lengths, at
/// least one; order statistics at `n / 2`, `n / 4` and `3n / 4`, as [`summarize`]).
pub fn ratio_summary(a: &[f64], b: &[f64]) -> (f64, (f64, f64)) {
    assert_eq!(a.len(), b.len(), "one ratio per round");
    assert!(!a.is_empty(), "no rounds");
    let mut r: Vec<f64> = a.iter().zip(b).map(|(x, y)| y / x).collect();
    r.sort_by(|x, y| x.total_cmp(y));
    let n = r.len();
    (r[n / 2], (r[n / 4], r[(3 * n / 4).min(n - 1)]))
}

/// Prints [`Paired`]'s two lines (`name_a`, `name_b`) and the ratio's line.
pub fn report_paired(name_a: &str, name_b: &str, p: &Paired) {
    report(name_a, &p.a);
    report(name_b, &p.b);
    println!(
        "{:<60} second / first, median over {} rounds of alternating blocks: {:.3} (quartiles {:.3} to {:.3}; ratio of the medians {:.3})",
        "",
        p.ratios,
        p.ratio,
        p.quartiles.0,
        p.quartiles.1,
        p.b.median / p.a.median
    );
}

/// Prints one line `name  median  (min, p90, n)` with a human unit.
pub fn report(name: &str, t: &Timing) {
    println!(
        "{name:<60} median {:>12}  min {:>12}  p90 {:>12}  n={}",
        human(t.median),
        human(t.min),
        human(t.p90),
        t.samples
    );
}

/// Formats seconds with a unit (ns, us, ms, s).
pub fn human(s: f64) -> String {
    if s < 1e-6 {
        format!("{:.1} ns", s * 1e9)
    } else if s < 1e-3 {
        format!("{:.2} us", s * 1e6)
    } else if s < 1.0 {
        format!("{:.3} ms", s * 1e3)
    } else {
        format!("{s:.3} s")
    }
}

/// One line naming the machine: CPU model, logical cores, and AVX-512 availability.
pub fn machine_line() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    #[cfg(target_arch = "x86_64")]
    let avx512 = std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    let avx512 = false;
    format!("machine: {cpu}, {cores} logical cores, avx512f={avx512}, benchmarks single-threaded")
}
