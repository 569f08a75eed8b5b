//! One agent update per exploration method, against the plain update, on PointMaze's
//! shapes (state 2, action 2, batch 256, H 512; RBFDQN with 30 centroids) after 10,000
//! observed state-actions (200 episodes of 50 steps, uniform over the maze's box), and
//! TD3's update with and without DOIE. Single-threaded. `cargo bench --bench methods`.

mod support;

use doie::agent::rbfdqn::{Rbfdqn, RbfdqnConfig};
use doie::agent::td3::{Td3, Td3Config};
use doie::agent::Agent;
use doie::experiment::build::build_explorer;
use doie::experiment::presets::Profile;
use doie::experiment::settings_for;
use doie::explore::Explorer;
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

/// The method's explorer from the PointMaze presets, after 200 episodes.
fn explorer(method: &str) -> Box<dyn Explorer> {
    let s = settings_for("pointmaze", method, Profile::Paper, None, &[]).expect("preset");
    let spec = doie::env::make_env("pointmaze", &s.task_options())
        .expect("pointmaze")
        .spec()
        .clone();
    let mut x = build_explorer(&s, &spec).expect("explorer");
    let mut rng = doie::rng::stream(2, "bench-points");
    for _ in 0..200 {
        let mut ep = Episode::new(2, 2);
        for _ in 0..50 {
            let st = [rng.gen_range(-0.5..9.5f32), rng.gen_range(-0.5..9.5f32)];
            let a = [rng.gen_range(-0.95..0.95f32), rng.gen_range(-0.95..0.95f32)];
            ep.push(&st, &a, 0.0, &st, false);
        }
        x.observe_episode(&ep);
    }
    x
}

fn main() {
    println!("{}", machine_line());
    let b = maze_batch();
    let cfg = RbfdqnConfig::release(2, 2, vec![0.95, 0.95], 7);
    let mut plain = None;
    for method in ["rbfdqn", "opt-bias", "doie", "rnd", "mpe", "opiq"] {
        let mut x = explorer(method);
        let mut agent = Rbfdqn::new(cfg.clone());
        let t = time(5, 40, || {
            agent.update(&b, x.as_mut());
        });
        let base = *plain.get_or_insert(t.median);
        report(&format!("RBFDQN update, {method}"), &t);
        println!("{:<60} ratio to plain {:.3}", "", t.median / base);
    }
    let tcfg = Td3Config::release(2, 2, vec![0.95, 0.95], 7);
    let mut td3_plain = None;
    for method in ["rbfdqn", "doie", "rnd"] {
        let mut x = explorer(method);
        let mut agent = Td3::try_new(tcfg.clone()).expect("valid");
        let t = time(5, 40, || {
            agent.update(&b, x.as_mut());
        });
        let base = *td3_plain.get_or_insert(t.median);
        report(&format!("TD3 update, {method}"), &t);
        println!("{:<60} ratio to plain TD3 {:.3}", "", t.median / base);
    }
}
