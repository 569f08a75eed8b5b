//! One update on 1 and 2 threads (`run.threads`): RBFDQN at PointMaze's shapes (state
//! 2, action 2, 30 centroids) and at Hopper's (state 15, action 4, 20 centroids),
//! batch 256, 3 x 512 value network, no exploration method; and TD3 at PointMaze's.
//! The results are bit-identical across thread counts (tested in the training loop);
//! this measures the time, alternating blocks of updates at the two thread counts so a
//! drifting host slows both alike (the ratio is the median of the rounds' ratios).
//! `cargo bench --bench threads` on an otherwise idle machine.

mod support;

use doie::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use doie::agent::td3::{Td3, Td3Config};
use doie::agent::Agent;
use doie::explore::none::NoExplorer;
use doie::nn::parallel::set_threads;
use doie::replay::Batch;
use rand::Rng as _;
use support::{machine_line, paired, report_paired};

fn batch(obs: usize, act: usize) -> Batch {
    let mut rng = doie::rng::stream(1, "bench-threads");
    let mut b = Batch::new(256, obs, act);
    for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *x = rng.gen_range(-1.0..1.0);
    }
    for x in &mut b.actions {
        *x = rng.gen_range(-0.95..0.95);
    }
    b
}

/// Times updates of one fresh agent from `make` on 1 and on 2 threads in alternating
/// blocks of 5 (the results do not depend on the count, and one agent keeps the caches
/// alike for both), and prints both and the ratio. Blocks, not single updates: on a
/// virtual machine a worker left idle for one update's time can take most of the next
/// update to start again (measured: after 15 ms idle, a two-thread PointMaze update
/// took as long as one thread's; back to back, 8.5 ms against 15.5).
fn one_vs_two(name: &str, b: &Batch, make: impl Fn() -> Box<dyn Agent>) {
    set_threads(2); // sizes the pool; each call below sets its own count
    let agent = std::cell::RefCell::new(make());
    // From a worker of the pool, as training runs its updates (`on_pool`), or from
    // outside it.
    let update = |threads: usize, pooled: bool| {
        set_threads(threads);
        let mut a = agent.borrow_mut();
        let a: &mut dyn Agent = &mut **a;
        if pooled {
            doie::nn::parallel::on_pool(|| a.update(b, &mut NoExplorer));
        } else {
            a.update(b, &mut NoExplorer);
        }
    };
    let p = paired(12, 5, || update(1, true), || update(2, true));
    report_paired(
        &format!("{name}, 1 thread"),
        &format!("{name}, 2 threads"),
        &p,
    );
    let p = paired(12, 5, || update(2, false), || update(2, true));
    set_threads(1);
    report_paired(
        &format!("{name}, 2 threads called from outside the pool"),
        &format!("{name}, 2 threads from a worker (on_pool)"),
        &p,
    );
}

fn main() {
    println!("{}", machine_line());
    for (name, obs, act, centroids) in [("pointmaze", 2, 2, 30), ("hopper", 15, 4, 20)] {
        let mut cfg = RbfdqnConfig::release(obs, act, vec![0.95; act], 7);
        cfg.centroids = centroids;
        one_vs_two(
            &format!("RBFDQN update, {name} shapes"),
            &batch(obs, act),
            || Box::new(Rbfdqn::new(cfg.clone())),
        );
    }
    let tcfg = Td3Config::release(2, 2, vec![0.95, 0.95], 7);
    one_vs_two("TD3 update, pointmaze shapes", &batch(2, 2), || {
        Box::new(Td3::try_new(tcfg.clone()).expect("valid"))
    });
}
