//! One update on 1 and 2 threads (`run.threads`): RBFDQN at PointMaze's shapes (state
//! 2, action 2, 30 centroids) and at Hopper's (state 15, action 4, 20 centroids),
//! batch 256, 3 x 512 value network, no exploration method; and TD3 at PointMaze's.
//! The results are bit-identical across thread counts (tested in the training loop);
//! this measures the time. `cargo bench --bench threads` on an otherwise idle machine.

use doie::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use doie::agent::td3::{Td3, Td3Config};
use doie::agent::Agent;
use doie::bench_util::{machine_line, report, time};
use doie::explore::none::NoExplorer;
use doie::nn::parallel::set_threads;
use doie::replay::Batch;
use rand::Rng as _;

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

/// Times updates of a fresh agent from `make` on 1 and 2 threads and prints the ratio.
fn one_vs_two(name: &str, b: &Batch, make: impl Fn() -> Box<dyn Agent>) {
    let mut one = 0.0;
    for threads in [1, 2] {
        set_threads(threads);
        let mut agent = make();
        let t = time(5, 40, || {
            agent.update(b, &mut NoExplorer);
        });
        report(&format!("{name}, {threads} thread(s)"), &t);
        if threads == 1 {
            one = t.median;
        } else {
            println!("{:<60} 2 threads / 1 thread: {:.3}", "", t.median / one);
        }
    }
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
