//! Agreement of doie's MuJoCo tasks with dm_control 1.0.50 itself.
//!
//! For every task, `tests/dmc_reference.py` (run in the `.venv` that
//! `scripts/setup-mujoco` creates) resets dm_control's task with a seed, prints the
//! initial qpos and qvel, plays a fixed random action sequence and prints every
//! observation and reward. The Rust task starts from the same physics state
//! (`set_state`), plays the same actions and must reproduce every observation and
//! reward within 1e-6. Four sequences per task: actions inside the bounds (300 steps),
//! actions up to 1.5 times the bounds (100 steps, exercising clipping), actions repeated
//! twice through `make_env`'s frame skip (100 agent steps), and 200 steps from a state
//! in the rewarding region (so that non-zero rewards are compared too).
//!
//! Without `.venv` the test is reported as ignored (the build script sets the
//! `doie_dm_control` cfg only when `.venv` exists); with `DOIE_REQUIRE_DM_CONTROL=1` (as
//! in CI) it always runs, and a missing `.venv` fails it.
#![cfg(feature = "mujoco")]

use std::path::PathBuf;
use std::process::Command;

use doie::env::{dmc, make_env, Env, TaskOptions};
use serde_json::{json, Value};

const TOL: f64 = 1e-6;

/// (our name, dm_control domain, dm_control task)
const TASKS: [(&str, &str, &str); 4] = [
    ("pendulum", "pendulum", "swingup"),
    ("acrobot", "acrobot", "swingup_sparse"),
    ("ball_in_cup", "ball_in_cup", "catch"),
    ("hopper", "hopper", "stand"),
];

/// Starting states inside the rewarding region, per task (qpos, qvel): pendulum near
/// upright, acrobot near upright, the ball inside the cup, the hopper standing (knee at
/// its 5 degree limit).
const REWARDING_STARTS: [(&[f64], &[f64]); 4] = [
    (&[0.05], &[0.0]),
    (&[0.02, -0.03], &[0.0, 0.0]),
    (&[0.0, 0.0, 0.0, 0.35], &[0.0, 0.0, 0.0, 0.0]),
    (&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0873, 0.0], &[0.0; 7]),
];

/// The `.venv` Python; a missing one fails the test (it runs only when `.venv` existed
/// at build time, or when CI requires it).
fn venv_python() -> PathBuf {
    let py = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(
        py.exists(),
        "dmc_agreement: {} not found. Run `scripts/setup-mujoco` to create it (dm-control==1.0.50, mujoco==3.17.0).",
        py.display()
    );
    py
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn from_bits(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| f64::from_bits(x.as_u64().expect("u64 bit pattern")))
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths differ: {a:?} vs {b:?}");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Replays one dm_control rollout; returns the largest observation and reward errors,
/// dm_control's return and how many observation entries were not bit-for-bit equal.
fn replay(name: &str, run: &Value) -> (f64, f64, f64, usize) {
    let job = &run["job"];
    let repeat = job["repeat"].as_u64().unwrap_or(1) as usize;
    let mut env: Box<dyn Env> = if repeat == 1 {
        dmc::task(name).unwrap()
    } else {
        let opts = TaskOptions {
            max_episode_steps: 1000,
            frame_skip: repeat,
            settle_steps: 0,
        };
        make_env(name, &opts).unwrap()
    };
    let mut state = from_bits(&run["qpos_bits"]);
    state.extend(from_bits(&run["qvel_bits"]));
    let obs0 = env.set_state(&state).unwrap();
    let err0 = max_abs_diff(&obs0, &floats(&run["obs0"]));
    assert!(
        err0 <= TOL,
        "{name} {job}: initial observation off by {err0}"
    );
    let (mut obs_err, mut rew_err) = (0.0f64, 0.0f64);
    let actions = run["actions_bits"].as_array().unwrap();
    let (obs, rewards) = (run["obs"].as_array().unwrap(), floats(&run["rewards"]));
    let obs_bits = run["obs_bits"].as_array().unwrap();
    let mut inexact = 0;
    for (t, a) in actions.iter().enumerate() {
        let r = env.step(&from_bits(a));
        inexact += r
            .obs
            .iter()
            .zip(from_bits(&obs_bits[t]))
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count();
        let e = max_abs_diff(&r.obs, &floats(&obs[t]));
        let er = (r.reward - rewards[t]).abs();
        assert!(
            e <= TOL && er <= TOL,
            "{name} {job}: step {t}: observation off by {e}, reward {} vs dm_control {}",
            r.reward,
            rewards[t]
        );
        obs_err = obs_err.max(e);
        rew_err = rew_err.max(er);
    }
    let reward_sum: f64 = rewards.iter().sum();
    if run["job"].get("qpos").is_some() {
        assert!(
            reward_sum > 0.0,
            "{name}: the rewarding start earned nothing"
        );
    }
    (obs_err, rew_err, reward_sum, inexact)
}

#[test]
#[cfg_attr(
    not(doie_dm_control),
    ignore = "needs .venv with dm_control: run scripts/setup-mujoco"
)]
fn tasks_agree_with_dm_control() {
    let python = venv_python();
    let mut jobs = Vec::new();
    for (i, (_, domain, task)) in TASKS.iter().enumerate() {
        let i = i as u64;
        for (seed, steps, scale, repeat) in [(1, 300, 1.0, 1), (2, 100, 1.5, 1), (3, 100, 1.0, 2)] {
            jobs.push(json!({
                "domain": domain, "task": task, "seed": 10 * i + seed, "steps": steps,
                "action_seed": 100 + 10 * i + seed, "scale": scale, "repeat": repeat,
            }));
        }
        // From random initial states the sparse rewards are almost always 0, so also start
        // in (or at the edge of) the rewarding region: rewards switch between 1 and 0.
        let (qpos, qvel) = REWARDING_STARTS[i as usize];
        jobs.push(json!({
            "domain": domain, "task": task, "seed": 10 * i + 4, "steps": 200,
            "action_seed": 100 + 10 * i + 4, "scale": 1.0, "repeat": 1,
            "qpos": qpos, "qvel": qvel,
        }));
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/dmc_reference.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg("rollout")
        .arg(Value::Array(jobs).to_string())
        .env("MUJOCO_GL", "disable")
        .output()
        .expect("could not run the .venv Python");
    assert!(
        out.status.success(),
        "dmc_reference.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let runs: Vec<Value> = serde_json::from_slice(&out.stdout).expect("JSON from dmc_reference.py");
    assert_eq!(runs.len(), 4 * TASKS.len());
    for run in &runs {
        let domain = run["job"]["domain"].as_str().unwrap();
        let (name, _, _) = TASKS.iter().find(|t| t.1 == domain).unwrap();
        let (obs_err, rew_err, reward_sum, inexact) = replay(name, run);
        let j = &run["job"];
        eprintln!(
            "agreement {name:<12} seed {:>2} steps {} scale {} repeat {} {}: max |obs diff| \
             {obs_err:.1e} ({inexact} entries not bit-identical), max |reward diff| \
             {rew_err:.1e}, return {reward_sum:.4}",
            j["seed"],
            j["steps"],
            j["scale"],
            j["repeat"],
            if j.get("qpos").is_some() {
                "rewarding start"
            } else {
                "random start"
            },
        );
    }
}
