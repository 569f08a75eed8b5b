//! Benchmarks: environment steps per second for PointMaze and MountainCar.
//!
//! Each sample times a batch of steps with pre-drawn uniform random actions (resetting
//! when an episode ends, as a training loop would); the median time per step is reported
//! along with the implied steps per second.

mod support;

use doie::env::mountain_car::MountainCar;
use doie::env::point_maze::PointMaze;
use doie::env::Env;
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use support::{machine_line, report, time, Timing};

const BATCH: usize = 10_000;

fn bench_env<E: Env>(name: &str, env: &mut E, seed: u64) {
    let spec = env.spec().clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let actions: Vec<Vec<f64>> = (0..BATCH)
        .map(|_| {
            (0..spec.act_dim)
                .map(|k| rng.gen_range(spec.action_low[k]..=spec.action_high[k]))
                .collect()
        })
        .collect();
    env.reset(Some(seed));
    let mut steps_in_episode = 0;
    let t = time(3, 31, || {
        for a in &actions {
            let r = env.step(black_box(a));
            steps_in_episode += 1;
            if r.terminated || steps_in_episode >= spec.max_episode_steps {
                env.reset(None);
                steps_in_episode = 0;
            }
            black_box(&r.obs);
        }
    });
    let per_step = Timing {
        median: t.median / BATCH as f64,
        min: t.min / BATCH as f64,
        p90: t.p90 / BATCH as f64,
        samples: t.samples,
    };
    report(&format!("{name}: one step (batch of {BATCH})"), &per_step);
    println!(
        "{name}: {:.2} M steps/s (median)",
        1.0 / per_step.median / 1e6
    );
}

fn main() {
    println!("{}", machine_line());
    bench_env("pointmaze", &mut PointMaze::new(), 1);
    bench_env("mountaincar", &mut MountainCar::new(), 2);
}
