//! How long a checkpoint takes and how big it is, at the sizes of full paper runs:
//!
//! - PointMaze, DOIE with RBFDQN (paper settings), after 2000 episodes: the replay
//!   buffer full (100,000 transitions) and a covering set of 100,000 state-actions
//!   (every observed one; the paper's epsilon of 0.001 keeps nearly all).
//! - Hopper, DOIE with RBFDQN (paper settings), after 300 episodes: 300,000
//!   transitions in the replay buffer and a covering set of 300,000 19-D state-actions
//!   (about 1,000 per episode at epsilon 0.25).
//!
//! The data are uniform random (sizes are what matter); Hopper's environment is a
//! stand-in with its dimensions (its section, a random stream, is 56 bytes), so the
//! bench runs without MuJoCo. Times: building the sections (`checkpoint`), framing and
//! checksumming them (`to_bytes`), and the atomic write with fsync (`write`), on
//! whatever disk the temporary folder is. `cargo bench --bench checkpoint`.

mod support;

use doie::env::{Env, EnvError, EnvSpec, StepResult};
use doie::experiment::build::{build_agent, build_explorer};
use doie::experiment::presets::Profile;
use doie::experiment::{settings_for, Trainer};
use doie::explore::doie::DoieExplorer;
use doie::explore::knownness::{CoveringSet, IndexKind, Knownness, Scaling};
use doie::explore::q_max::ConstantQMax;
use doie::replay::Episode;
use rand::Rng as _;
use support::{human, machine_line, report, time};

/// A task with given dimensions that does nothing (the checkpoint only asks its state).
struct Shape(EnvSpec);

impl Shape {
    fn new(obs_dim: usize, act_dim: usize) -> Self {
        Shape(EnvSpec {
            name: "shape".into(),
            obs_dim,
            act_dim,
            action_low: vec![-1.0; act_dim],
            action_high: vec![1.0; act_dim],
            obs_low: None,
            obs_high: None,
            max_episode_steps: 1000,
            goal_directed: false,
            state_names: (0..obs_dim).map(|i| format!("x{i}")).collect(),
            floor_plan: None,
        })
    }
}

impl Env for Shape {
    fn spec(&self) -> &EnvSpec {
        &self.0
    }
    fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
        vec![0.0; self.0.obs_dim]
    }
    fn step(&mut self, _a: &[f64]) -> StepResult {
        unreachable!("the bench does not step")
    }
    fn set_state(&mut self, _s: &[f64]) -> Result<Vec<f64>, EnvError> {
        unreachable!("the bench does not set states")
    }
}

fn fill_replay(t: &mut Trainer, n: usize, obs: usize, act: usize) {
    let mut rng = doie::rng::stream(1, "bench-replay");
    let mut s = vec![0f32; obs];
    let mut a = vec![0f32; act];
    let mut s2 = vec![0f32; obs];
    for _ in 0..n {
        s.iter_mut()
            .chain(s2.iter_mut())
            .for_each(|x| *x = rng.gen_range(-1.0..1.0));
        a.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        t.replay_mut().push(&s, &a, rng.gen(), &s2, false);
    }
}

fn measure(name: &str, t: &Trainer) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("checkpoint.bin");
    let ck = t.checkpoint();
    let bytes = ck.to_bytes();
    println!(
        "{name}: {} bytes ({:.1} MB); sections: {}",
        bytes.len(),
        bytes.len() as f64 / 1e6,
        ck.sections()
            .map(|(n, b)| format!("{n} {:.1} MB", b as f64 / 1e6))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let build = time(1, 5, || drop(std::hint::black_box(t.checkpoint())));
    report(&format!("{name}: checkpoint (sections)"), &build);
    let frame = time(1, 5, || drop(std::hint::black_box(ck.to_bytes())));
    report(&format!("{name}: to_bytes (frame + CRC-32)"), &frame);
    let write = time(1, 5, || ck.write(&path).expect("write"));
    report(&format!("{name}: atomic write with fsync"), &write);
    println!(
        "{name}: whole checkpoint {} (median sum)\n",
        human(build.median + frame.median + write.median)
    );
}

fn main() {
    println!("{}; one thread\n", machine_line());

    // PointMaze: real settings, agent and DOIE explorer; 2000 episodes of 50 points.
    let s = settings_for("pointmaze", "doie", Profile::Paper, None, &[]).expect("preset");
    let spec = Shape::new(2, 2).0;
    let mut x = build_explorer(&s, &spec).expect("explorer");
    let mut rng = doie::rng::stream(2, "bench-points");
    for _ in 0..2000 {
        let mut ep = Episode::new(2, 2);
        for _ in 0..50 {
            let st = [rng.gen_range(-0.5..9.5), rng.gen_range(-0.5..9.5)];
            let a = [rng.gen_range(-0.95..0.95), rng.gen_range(-0.95..0.95)];
            ep.push(&st, &a, 0.0, &st, false);
        }
        x.observe_episode(&ep);
    }
    let agent = build_agent(&s, &spec).expect("agent");
    let mut t = Trainer::with_parts(
        s,
        Box::new(Shape::new(2, 2)),
        Box::new(Shape::new(2, 2)),
        agent,
        x,
    )
    .expect("trainer");
    fill_replay(&mut t, 100_000, 2, 2);
    assert_eq!(t.replay().len(), 100_000);
    measure("pointmaze doie, episode 2000", &t);

    // Hopper: 300,000 covering points restored directly (filtering them one by one in
    // 19 dimensions is the knownness cost issue 10 is about, not the checkpoint's).
    let s = settings_for("hopper", "doie", Profile::Paper, None, &[]).expect("preset");
    let (obs, act) = (15, 4);
    let spec = Shape::new(obs, act).0;
    let mut points = vec![0f32; 300_000 * (obs + act)];
    points
        .iter_mut()
        .for_each(|p| *p = rng.gen_range(-1.0..1.0));
    let cover = CoveringSet::restore(
        0.25,
        Scaling::fixed(vec![1.0; obs + act]),
        IndexKind::BruteForce,
        points,
        300_000,
    );
    let k = Knownness::from_parts(obs, act, Default::default(), 1.0, 10, cover);
    let x = DoieExplorer::from_knownness(k, Box::new(ConstantQMax(100.0)), true);
    let agent = build_agent(&s, &spec).expect("agent");
    let mut t = Trainer::with_parts(
        s,
        Box::new(Shape::new(obs, act)),
        Box::new(Shape::new(obs, act)),
        agent,
        Box::new(x),
    )
    .expect("trainer");
    fill_replay(&mut t, 300_000, obs, act);
    measure("hopper doie, episode 300", &t);
}
