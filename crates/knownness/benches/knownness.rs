//! Benchmarks of the knownness hot path: one update's batch of 7,680 nearest-distance
//! queries (256 next states x 30 centroid actions) against covering sets of 1k to 1M
//! points in 4-D (Pendulum's state-action) and 19-D (Hopper's), k-d tree vs scan; plus
//! the full `Knownness::knownness_candidates` call and index build times.
//!
//! Data: covering points and queries uniform in the unit cube (independent streams).
//! Uniform data is the worst case for a k-d tree in high dimensions; real state-action
//! sets lie near low-dimensional manifolds. Slow cases are capped: the time of a batch
//! is first estimated from 256 queries (times 30); a configuration estimated above
//! `CAP_SECS` per batch is reported with that estimate and not run in full.
//!
//! Run: `cargo bench -p doie-knownness --bench knownness` (single thread; `-- quick` for 1k and 10k only;
//! `-- crossover` for tree vs scan at 5 to 12 dimensions).

// The workspace's timing harness, shared with the application's benches.
#[path = "../../../benches/support/mod.rs"]
mod support;

use doie_knownness::{DoieConfig, IndexKind, Knownness, NearestIndex};
use rand::Rng;
use std::time::Instant;
use support::{human, machine_line, report, time};

const QUERIES: usize = 256 * 30;
const CAP_SECS: f64 = 3.0;

fn uniform(n: usize, dim: usize, stream: &str) -> Vec<f32> {
    let mut r = doie_base::rng::stream(1, stream);
    (0..n * dim).map(|_| r.gen::<f32>()).collect()
}

fn build(points: &[f32], dim: usize, kind: IndexKind) -> NearestIndex {
    let mut idx = NearestIndex::new(dim, kind);
    for p in points.chunks_exact(dim) {
        idx.insert(p);
    }
    idx.compact();
    idx
}

fn bench_batch(name: &str, idx: &NearestIndex, queries: &[f32]) {
    // Estimate from the first 256 queries; skip the full batch if it would exceed the cap.
    let dim = idx.dim();
    let mut out = vec![0.0f32; QUERIES];
    let t0 = Instant::now();
    idx.nearest_sq_batch(&queries[..256 * dim], &mut out[..256]);
    let est = t0.elapsed().as_secs_f64() * (QUERIES / 256) as f64;
    if est > CAP_SECS {
        println!(
            "{name:<60} estimate {:>10}  (from 256 queries x 30; over the {CAP_SECS} s cap, \
             not run in full)",
            human(est)
        );
        return;
    }
    let samples = ((4.0 / est.max(1e-6)) as usize).clamp(3, 30);
    let t = time(1, samples, || {
        idx.nearest_sq_batch(queries, &mut out);
        std::hint::black_box(&out);
    });
    report(name, &t);
}

fn main() {
    println!("{}", machine_line());
    println!(
        "data: covering points and queries uniform in [0,1)^dim; {QUERIES} queries per batch \
         (256 states x 30 actions); times are per batch"
    );
    if std::env::args().any(|a| a == "crossover") {
        // Where the scan overtakes the tree on uniform data (sets AUTO_TREE_MAX_DIM).
        for dim in [5usize, 6, 7, 8, 10, 12] {
            for n in [10_000usize, 100_000] {
                let pts = uniform(n, dim, "bench-points");
                let qs = uniform(QUERIES, dim, "bench-queries");
                let tree = build(&pts, dim, IndexKind::KdTree);
                bench_batch(&format!("kd-tree     {dim:>2}-D n={n:>9}"), &tree, &qs);
                let scan = build(&pts, dim, IndexKind::BruteForce);
                bench_batch(&format!("brute force {dim:>2}-D n={n:>9}"), &scan, &qs);
            }
        }
        return;
    }
    let quick = std::env::args().any(|a| a == "quick");
    let sizes: &[usize] = if quick {
        &[1_000, 10_000]
    } else {
        &[1_000, 10_000, 100_000, 1_000_000]
    };
    for dim in [4usize, 19] {
        for &n in sizes {
            let pts = uniform(n, dim, "bench-points");
            let qs = uniform(QUERIES, dim, "bench-queries");
            let t0 = Instant::now();
            let tree = build(&pts, dim, IndexKind::KdTree);
            let build_s = t0.elapsed().as_secs_f64();
            println!(
                "build kd-tree {dim}-D n={n}: {} (insert one by one + compact)",
                human(build_s)
            );
            bench_batch(&format!("kd-tree     {dim:>2}-D n={n:>9}"), &tree, &qs);
            drop(tree);
            let scan = build(&pts, dim, IndexKind::BruteForce);
            bench_batch(&format!("brute force {dim:>2}-D n={n:>9}"), &scan, &qs);
        }
    }

    // The full optimistic-values knownness path, default `auto` backend (which picks
    // among the tree searches and the scan by timing): 100k points in 4-D (3 state + 1
    // action dims, Pendulum-like), and 10k in 19-D (15 + 4, Hopper's), where uniform
    // points defeat the one-by-one tree search (slower than the scan) but not the
    // per-state one.
    for (o, a, n, warm, samples) in [
        (3usize, 1usize, 100_000usize, 2, 20),
        (15, 4, 10_000, 5, 10),
    ] {
        let cfg = DoieConfig {
            d0: 2.0,
            epsilon: 0.0,
            ..DoieConfig::default()
        };
        let mut kn = Knownness::new(&cfg, o, a).expect("valid config");
        let pts = uniform(n, o + a, "bench-points");
        let (s, ac): (Vec<f32>, Vec<f32>) = {
            let mut s = Vec::with_capacity(n * o);
            let mut ac = Vec::with_capacity(n * a);
            for p in pts.chunks_exact(o + a) {
                s.extend_from_slice(&p[..o]);
                ac.extend_from_slice(&p[o..]);
            }
            (s, ac)
        };
        let t0 = Instant::now();
        kn.observe(&s, &ac);
        let dim = o + a;
        println!(
            "covering set from {n} points in one episode (epsilon 0, {dim}-D): {} -> {} points",
            human(t0.elapsed().as_secs_f64()),
            kn.cover().len()
        );
        let states = uniform(256, o, "bench-states");
        let actions = uniform(256 * 30, a, "bench-actions");
        let mut out = vec![0.0f32; 256 * 30];
        // Past the choice's first three calls (each search timed once).
        for _ in 0..3 {
            kn.knownness_candidates(256, 30, &states, &actions, &mut out);
        }
        let t = time(warm, samples, || {
            kn.knownness_candidates(256, 30, &states, &actions, &mut out);
            std::hint::black_box(&out);
        });
        report(
            &format!("knownness_candidates 256x30, {dim}-D, n={n} (auto)"),
            &t,
        );
    }
}
