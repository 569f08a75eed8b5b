//! Benchmarks of the neural-network core: one full RBFDQN update (target pass,
//! online forward, backward, RMSprop, Polyak) at batch 256 and H 512, and the
//! latency of one greedy action, single-threaded. Run with `cargo bench --bench nn`;
//! `NN_BENCH_DETAIL=1` adds the single products and optimiser passes an update is made
//! of, `NN_BENCH_UPDATES_ONLY=1` skips the action latencies, `NN_BENCH_PROFILE_SECS=T`
//! only runs updates for T seconds per shape (for a profiler).
//!
//! Besides wall-clock medians (`bench_util`), on-CPU medians (thread CPU time) are
//! printed: they are less disturbed by other processes sharing the cores.

mod support;

use doie::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use doie::agent::Agent;
use doie::explore::none::NoExplorer;
use doie::explore::Phase;
use doie::replay::Batch;
use rand::Rng as _;
use support::{machine_line, paired, report, time};

/// Nanoseconds this thread has run on a CPU (`/proc/thread-self/schedstat`, updated at
/// scheduler ticks, so time groups of calls lasting tens of milliseconds), if
/// readable: a timing robust to other processes sharing the cores.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Median and minimum on-CPU seconds per call of `f`, over `samples` timed groups of
/// `group` calls.
fn cpu_median<F: FnMut()>(samples: usize, group: usize, mut f: F) -> Option<(f64, f64)> {
    cpu_ns()?;
    let mut t = Vec::with_capacity(samples);
    for _ in 0..samples {
        let a = cpu_ns()?;
        for _ in 0..group {
            f();
        }
        t.push((cpu_ns()? - a) as f64 * 1e-9 / group as f64);
    }
    t.sort_by(f64::total_cmp);
    Some((t[t.len() / 2], t[0]))
}

fn print_cpu(name: &str, t: Option<(f64, f64)>) {
    if let Some((med, min)) = t {
        println!(
            "{name:<60} on-CPU median {:>10}  min {:>10}",
            support::human(med),
            support::human(min)
        );
    }
}

fn batch(n: usize, s: usize, a: usize) -> Batch {
    let mut rng = doie::rng::stream(1, "bench-batch");
    let mut b = Batch::new(n, s, a);
    for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *x = rng.gen_range(-1.0..1.0);
    }
    for x in &mut b.actions {
        *x = rng.gen_range(-1.0..1.0);
    }
    for (j, r) in b.rewards.iter_mut().enumerate() {
        *r = rng.gen_range(-1.0..1.0);
        b.terminals[j] = if j.is_multiple_of(10) { 1.0 } else { 0.0 };
    }
    b
}

/// Timings of the single matrix products one update is made of (`NN_BENCH_DETAIL=1`).
fn detail() {
    use doie::nn::matmul::{matmul, Op};
    let (n, h) = (256usize, 512usize);
    let x = vec![0.5f32; n * h];
    let w = vec![0.25f32; h * h];
    let mut c = vec![0.0f32; h * h];
    for (name, m, nn, k, oa, ob) in [
        ("forward  x W      (256x512x512)", n, h, h, Op::N, Op::N),
        ("grad W   x^T dy   (512x512x256)", h, h, n, Op::T, Op::N),
        ("grad x   dy W^T   (256x512x512)", n, h, h, Op::N, Op::T),
        ("forward  x W      (256x30x512)", n, 30, h, Op::N, Op::N),
        ("grad W   x^T dy   (512x30x256)", h, 30, n, Op::T, Op::N),
        ("grad x   dy W^T   (256x512x30)", n, h, 30, Op::N, Op::T),
        ("forward  x W      (256x512x2)", n, h, 2, Op::N, Op::N),
        ("grad W   x^T dy   (2x512x256)", 2, h, n, Op::T, Op::N),
    ] {
        // Groups of ~4 GFLOP (tens of ms) so the tick-granular CPU clock resolves them.
        let group = (2e9 / (m * nn * k) as f64).clamp(30.0, 20_000.0) as usize;
        if let Some((med, min)) = cpu_median(15, group, || {
            matmul(m, nn, k, &mut c, false, &x, oa, &w, ob);
        }) {
            let gflops = 2.0 * (m * nn * k) as f64 / min / 1e9;
            println!(
                "gemm {name:<40} on-CPU median {:>10}  min {:>10}  ({gflops:.0} GFLOP/s at min)",
                support::human(med),
                support::human(min)
            );
        }
    }
    let np = 800_000;
    let mut p = vec![0.1f32; np];
    let g = vec![0.01f32; np];
    let mut opt = doie::nn::RmsProp::new(np, 1e-4);
    print_cpu(
        "rmsprop step, 800k parameters",
        cpu_median(20, 50, || opt.step(&mut p, &g)),
    );
    print_cpu(
        "polyak, 800k parameters",
        cpu_median(20, 50, || doie::nn::polyak(&mut p, &g, 0.005)),
    );
}

/// The matrix products one RBFDQN update makes (`m, n, k, op(A), op(B)`, how many
/// times): per layer of both networks a forward for the target pass and one for the
/// online pass, the weight gradient, and the input gradient of every layer but the
/// first (batch 256, H 512, three hidden value layers).
fn update_products(s: usize, a: usize, k: usize) -> Vec<(usize, usize, usize, bool, bool, usize)> {
    let (n, h) = (256usize, 512usize);
    let value = [(s, h), (h, h), (h, h), (h, k)];
    let loc = [(s, h), (h, k * a)];
    let mut out = Vec::new();
    for layers in [&value[..], &loc[..]] {
        for (i, &(inp, o)) in layers.iter().enumerate() {
            out.push((n, o, inp, false, false, 2));
            out.push((inp, o, n, true, false, 1));
            if i > 0 {
                out.push((n, inp, o, false, true, 1));
            }
        }
    }
    out
}

/// Median wall time of all of an update's products, each timed on its own.
fn products_time(s: usize, a: usize, k: usize) -> f64 {
    use doie::nn::matmul::{matmul, Op};
    let op = |t: bool| if t { Op::T } else { Op::N };
    update_products(s, a, k)
        .into_iter()
        .map(|(m, n, kk, ta, tb, times)| {
            let x = vec![0.5f32; m * kk];
            let w = vec![0.25f32; kk * n];
            let mut c = vec![0.0f32; m * n];
            let t = time(3, 30, || {
                matmul(m, n, kk, &mut c, false, &x, op(ta), &w, op(tb));
                std::hint::black_box(&c);
            });
            t.median * times as f64
        })
        .sum()
}

/// All of an update's products called one after another, each call on buffers of its
/// own, so operands come from wherever the previous calls left the caches rather than
/// staying hot as in [`products_time`]. Colder than the update itself, whose backward
/// re-reads the forward's activations and weights: an upper bound on the products'
/// time inside the update, as `products_time` is a lower one.
fn products_sequence(s: usize, a: usize, k: usize) -> impl FnMut() {
    use doie::nn::matmul::{matmul, Op};
    let op = |t: bool| if t { Op::T } else { Op::N };
    let mut calls = Vec::new();
    for (m, n, kk, ta, tb, times) in update_products(s, a, k) {
        for _ in 0..times {
            calls.push((
                m,
                n,
                kk,
                op(ta),
                op(tb),
                vec![0.5f32; m * kk],
                vec![0.25f32; kk * n],
                vec![0.0f32; m * n],
            ));
        }
    }
    move || {
        for (m, n, kk, ta, tb, x, w, c) in calls.iter_mut() {
            matmul(*m, *n, *kk, c, false, x, *ta, w, *tb);
        }
        std::hint::black_box(&calls);
    }
}

/// The parts of one update outside its matrix products, each timed alone on the
/// update's shapes: the fused RMSprop + Polyak pass
/// over both networks' parameters, and next to it a pass with the same memory traffic
/// and no square root or division (its floor); the target pass's Q at every centroid; the RBF head's
/// training forward and backward; the dropout mask. Wall-clock medians of 100 calls
/// each (the on-CPU clock is too coarse for them). Returns their sum.
fn overhead_parts(s: usize, a: usize, k: usize) -> f64 {
    use doie::nn::rbf::{self, RbfShape};
    use doie::nn::{mlp::Dropout, Activation, Mlp};
    let (n, h) = (256usize, 512usize);
    let value = Mlp::new(&[s, h, h, h, k], Activation::Relu, Activation::Identity);
    let loc = Mlp::new(&[s, h, k * a], Activation::Relu, Activation::Tanh);
    let np = value.n_params() + loc.n_params();
    let mut rng = doie::rng::stream(2, "bench-overhead");
    let mut uniform =
        |len: usize| -> Vec<f32> { (0..len).map(|_| rng.gen_range(-1.0f32..1.0)).collect() };
    let (mut p, g, mut t) = (uniform(np), uniform(np), uniform(np));
    let mut opt = doie::nn::RmsProp::new(np, 1e-4);
    let mut sq = vec![0.0f32; np];
    let mut parts = Vec::new();
    let mut part = |name: &str, f: &mut dyn FnMut()| {
        parts.push((name.to_string(), time(5, 100, f).median));
    };
    part("RMSprop + Polyak (fused)", &mut || {
        opt.step_and_polyak(&mut p, &g, &mut t, 0.005);
    });
    let floor = time(5, 100, || {
        // Same traffic as the fused pass (read p, g, v, t; write p, v, t), same
        // instruction set, three additions instead of its square root and division.
        doie::nn::simd::vectorized(
            #[inline(always)]
            || {
                for (((pp, &gg), vv), tt) in
                    p.iter_mut().zip(&g).zip(sq.iter_mut()).zip(t.iter_mut())
                {
                    let (x, y, z) = (*pp + gg, *vv + gg, *tt + gg);
                    *pp = x;
                    *vv = y;
                    *tt = z;
                }
            },
        );
        std::hint::black_box((&p, &sq, &t));
    })
    .median;
    let sh = RbfShape {
        n,
        k,
        d: a,
        beta: 0.5,
    };
    let centroids = uniform(n * k * a);
    let values = uniform(n * k);
    let actions = uniform(n * a);
    let mut q = vec![0.0f32; n * k];
    let mut scratch = vec![0.0f32; rbf::centroid_scratch_len(k, a)];
    part("Q at every centroid (target pass)", &mut || {
        rbf::centroid_values(sh, &centroids, &values, 0.0, &mut q, &mut scratch);
    });
    let (mut dist, mut w, mut qsa) = (vec![0.0f32; n * k], vec![0.0f32; n * k], vec![0.0f32; n]);
    let dq = vec![0.01f32; n];
    let (mut dc, mut dv) = (vec![0.0f32; n * k * a], vec![0.0f32; n * k]);
    part("RBF head forward + backward", &mut || {
        rbf::forward(
            sh, &centroids, &values, 0.0, &actions, &mut dist, &mut w, &mut qsa,
        );
        rbf::backward(
            sh, &centroids, &values, 0.0, &actions, &dist, &w, &qsa, &dq, &mut dc, &mut dv,
        );
    });
    let mut mask = vec![0.0f32; n * h];
    let mut drng = doie::rng::stream(3, "bench-dropout");
    part("dropout mask (256 x 512)", &mut || {
        Dropout { p: 0.4 }.sample_mask(&mut drng, &mut mask);
    });
    let mut sum = 0.0;
    for (name, med) in &parts {
        sum += med;
        println!("{:<60} {name:<36} {:>10}", "", support::human(*med));
    }
    println!(
        "{:<60} {:<36} {:>10}  ({np} parameters; the fused pass's memory floor)",
        "",
        "same traffic, no square root or division",
        support::human(floor)
    );
    sum
}

fn main() {
    println!("{}", machine_line());
    if std::env::var_os("NN_BENCH_DETAIL").is_some() {
        detail();
    }
    for (s, a, k) in [(2usize, 2usize, 30usize), (15, 4, 20)] {
        let mut cfg = RbfdqnConfig::release(s, a, vec![1.0; a], 0);
        cfg.centroids = k;
        let mut agent = Rbfdqn::new(cfg);
        let b = batch(256, s, a);
        let mut ex = NoExplorer;
        if let Some(secs) = std::env::var("NN_BENCH_PROFILE_SECS")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
        {
            // Updates only, for a profiler to attribute the update's own time.
            let t0 = std::time::Instant::now();
            while t0.elapsed().as_secs_f64() < secs {
                std::hint::black_box(agent.update(&b, &mut ex));
            }
            continue;
        }
        let t = time(5, 60, || {
            std::hint::black_box(agent.update(&b, &mut ex));
        });
        let name = format!("rbfdqn update (S {s}, A {a}, N {k}, batch 256, H 512)");
        report(&name, &t);
        let p = products_time(s, a, k);
        println!(
            "{:<60} its {} matrix products alone: {}; update / products: {:.3}",
            "",
            update_products(s, a, k).iter().map(|x| x.5).sum::<usize>(),
            support::human(p),
            t.median / p
        );
        // The update and its products in a row, in alternating blocks: the update's
        // overhead on this host whatever its speed does meanwhile.
        let mut seq = products_sequence(s, a, k);
        let pr = paired(8, 5, &mut seq, || {
            std::hint::black_box(agent.update(&b, &mut ex));
        });
        println!(
            "{:<60} the same products in a row on their own buffers: {}; update / those: {:.3} (median over {} rounds of alternating blocks; quartiles {:.3} to {:.3})",
            "",
            support::human(pr.a.median),
            pr.ratio,
            pr.ratios,
            pr.quartiles.0,
            pr.quartiles.1
        );
        let o = overhead_parts(s, a, k);
        println!(
            "{:<60} {:<36} {:>10}  (update - products - parts: {:.3} ms)",
            "",
            "parts above, summed",
            support::human(o),
            (t.median - p - o) * 1e3
        );
        print_cpu(
            &name,
            cpu_median(20, 5, || {
                std::hint::black_box(agent.update(&b, &mut ex));
            }),
        );
        if std::env::var_os("NN_BENCH_UPDATES_ONLY").is_some() {
            continue;
        }
        let obs = &b.states[..s];
        let mut act = vec![0.0f32; a];
        let t = time(50, 2000, || {
            agent.act(
                std::hint::black_box(obs),
                &mut NoExplorer,
                Phase::Evaluate,
                &mut act,
            );
        });
        let name = format!("rbfdqn act (S {s}, A {a}, N {k}, H 512)");
        report(&name, &t);
        print_cpu(
            &name,
            cpu_median(10, 1000, || {
                agent.act(
                    std::hint::black_box(obs),
                    &mut NoExplorer,
                    Phase::Evaluate,
                    &mut act,
                );
            }),
        );
    }
}
