//! The full DOIE update against the plain RBFDQN update, on PointMaze's shapes (state 2,
//! action 2, 30 centroids, batch 256, H 512): the DOIE update scores the 256 x 30
//! target centroid actions' knownness against a covering set of 1k, 10k and 100k
//! points (uniform over the maze's state-action box, fixed scaling as in the PointMaze
//! preset), and blends. Also the optimistic greedy action. Single-threaded.
//! Run with `cargo bench --bench doie`.

mod support;

use doie::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use doie::agent::Agent;
use doie::explore::doie::DoieExplorer;
use doie::explore::knownness::DoieConfig;
use doie::explore::none::NoExplorer;
use doie::explore::q_max::ConstantQMax;
use doie::explore::{Candidates, Explorer, Phase};
use doie::replay::{Batch, Episode};
use rand::Rng as _;
use support::{machine_line, report, time};

fn maze_batch() -> Batch {
    let mut rng = doie::rng::stream(1, "bench-batch");
    let mut b = Batch::new(256, 2, 2);
    for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *x = rng.gen_range(-0.5..9.5);
    }
    for x in &mut b.actions {
        *x = rng.gen_range(-0.95..0.95);
    }
    b
}

fn explorer(points: usize) -> DoieExplorer {
    let cfg = DoieConfig {
        d0: 0.1,
        epsilon: 0.001,
        alpha: 0.01,
        bound_scale: vec![0.1, 0.1],
        ..DoieConfig::default()
    };
    let mut x = DoieExplorer::new(&cfg, 2, 2, Box::new(ConstantQMax(1.0))).expect("valid");
    let mut rng = doie::rng::stream(2, "bench-points");
    // Feed in 50-step episodes like training does.
    let mut left = points;
    while left > 0 {
        let n = left.min(50);
        let mut ep = Episode::new(2, 2);
        for _ in 0..n {
            let s = [rng.gen_range(-0.5..9.5f32), rng.gen_range(-0.5..9.5f32)];
            let a = [rng.gen_range(-0.95..0.95f32), rng.gen_range(-0.95..0.95f32)];
            ep.push(&s, &a, 0.0, &s, false);
        }
        x.observe_episode(&ep);
        left -= n;
    }
    x
}

fn main() {
    println!("{}", machine_line());
    let cfg = RbfdqnConfig::release(2, 2, vec![0.95, 0.95], 7);
    let b = maze_batch();
    let mut agent = Rbfdqn::new(cfg.clone());
    let plain = time(5, 40, || {
        agent.update(&b, &mut NoExplorer);
    });
    report("plain RBFDQN update (S 2, A 2, N 30)", &plain);
    for n in [1_000usize, 10_000, 100_000] {
        let mut x = explorer(n);
        let stats = x.episode_stats();
        let mut agent = Rbfdqn::new(cfg.clone());
        let t = time(5, 40, || {
            agent.update(&b, &mut x);
        });
        report(
            &format!(
                "DOIE update, {} covering points",
                stats.first().map(|s| s.1).unwrap_or(0.0)
            ),
            &t,
        );
        println!("{:<60} ratio to plain {:.3}", "", t.median / plain.median);
        // The optimistic-values call of one update alone: 256 next states x 30 actions.
        let mut rng = doie::rng::stream(3, "bench-cands");
        let acts: Vec<f32> = (0..256 * 30 * 2)
            .map(|_| rng.gen_range(-0.95..0.95))
            .collect();
        let mut q = vec![0.5f32; 256 * 30];
        let t = time(5, 40, || {
            let c = Candidates {
                n: 256,
                k: 30,
                obs_dim: 2,
                act_dim: 2,
                states: &b.next_states,
                actions: &acts,
                keys: None,
            };
            x.optimistic_values(Phase::Bootstrap, &c, &mut q);
        });
        report(
            &format!("optimistic values of 7680 candidates, {n} points"),
            &t,
        );
        let mut a = [0f32; 2];
        let obs = [0.3f32, 0.2];
        let t = time(50, 2000, || {
            agent.act(&obs, &mut x, Phase::Act, &mut a);
        });
        report(&format!("optimistic act, {n} points"), &t);
    }
}
