//! A small timing harness for the `benches/` programs (`cargo bench`): runs a closure
//! repeatedly and reports the median, so benchmarks need no heavy framework.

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
    let samples = samples.max(1);
    let mut t = Vec::with_capacity(samples);
    for _ in 0..samples {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(|a, b| a.total_cmp(b));
    Timing {
        median: t[t.len() / 2],
        min: t[0],
        p90: t[(t.len() * 9 / 10).min(t.len() - 1)],
        samples,
    }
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
