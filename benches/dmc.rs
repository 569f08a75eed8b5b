//! Benchmarks: the MuJoCo suite tasks (feature `mujoco`).
//!
//! 1. Control steps per second through our `Env` (observation and reward every step,
//!    uniform random actions), next to dm_control's `env.step` measured in the same run
//!    by `tests/dmc_reference.py bench` in `.venv` (skipped with a message if absent).
//!    Also zero-control stepping, and dm_control's bare `physics.step()`.
//! 2. No-op settling statistics over many seeded resets: re-resets per task, and how
//!    often the first settling try ends (or passes through) a rewarding state; for
//!    ball_in_cup also the same rate under dm_control's own resets.
//!
//! Run: `cargo bench --features mujoco --bench dmc`.

mod support;

use std::hint::black_box;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use doie::env::{dmc, Env};
use doie::rng::stream;
use rand::Rng as _;
use support::{human, machine_line, report, time};

const TASKS: [(&str, &str, &str); 4] = [
    ("pendulum", "pendulum", "swingup"),
    ("acrobot", "acrobot", "swingup_sparse"),
    ("ball_in_cup", "ball_in_cup", "catch"),
    ("hopper", "hopper", "stand"),
];

const BLOCK: usize = 1000;

fn random_actions(env: &dyn Env, n: usize) -> Vec<Vec<f64>> {
    let s = env.spec();
    let mut rng = stream(1, "bench-actions");
    (0..n)
        .map(|_| {
            (0..s.act_dim)
                .map(|i| rng.gen_range(s.action_low[i]..s.action_high[i]))
                .collect()
        })
        .collect()
}

/// dm_control's timings per task (seconds per env.step, per physics.step, sub-steps).
fn python_timings() -> Option<Vec<(f64, f64, u64)>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        println!(
            "dm_control timings skipped: {} missing (run scripts/setup-mujoco)",
            python.display()
        );
        return None;
    }
    let jobs: Vec<_> = TASKS
        .iter()
        .map(|(_, d, t)| serde_json::json!({"domain": d, "task": t, "steps": BLOCK, "repeats": 10}))
        .collect();
    let out = Command::new(python)
        .arg(root.join("tests/dmc_reference.py"))
        .arg("bench")
        .arg(serde_json::Value::Array(jobs).to_string())
        .env("MUJOCO_GL", "disable")
        .output()
        .ok()?;
    if !out.status.success() {
        println!(
            "dm_control timings failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    Some(
        v.as_array()?
            .iter()
            .map(|r| {
                (
                    r["env_step_median_s"].as_f64().unwrap_or(f64::NAN),
                    r["physics_step_median_s"].as_f64().unwrap_or(f64::NAN),
                    r["n_sub_steps"].as_u64().unwrap_or(1),
                )
            })
            .collect(),
    )
}

fn speeds() {
    println!("\n== control steps per second (one thread) ==");
    let mut ours = Vec::new();
    for (name, _, _) in TASKS {
        let mut env = dmc::task(name).expect("task loads (run scripts/setup-mujoco)");
        env.reset(Some(0));
        let actions = random_actions(env.as_ref(), BLOCK);
        let t = time(2, 15, || {
            for a in &actions {
                black_box(env.step(a));
            }
        });
        report(
            &format!("dmc/{name}/env.step x{BLOCK} (random actions)"),
            &t,
        );
        let zero = vec![0.0; env.spec().act_dim];
        env.reset(Some(0));
        let tz = time(2, 15, || {
            for _ in 0..BLOCK {
                black_box(env.step(&zero));
            }
        });
        report(&format!("dmc/{name}/env.step x{BLOCK} (zero control)"), &tz);
        ours.push((BLOCK as f64 / t.median, BLOCK as f64 / tz.median));
    }
    let py = python_timings();
    println!(
        "\n{:<12} {:>14} {:>14} {:>16} {:>10} {:>22}",
        "task", "ours random/s", "ours zero/s", "dm_control env/s", "ratio", "dm_control physics/s"
    );
    for (i, (name, _, _)) in TASKS.iter().enumerate() {
        let (r, z) = ours[i];
        match &py {
            Some(p) => {
                let (env_s, phys_s, nsub) = p[i];
                println!(
                    "{name:<12} {:>14.0} {:>14.0} {:>16.0} {:>9.1}x {:>13.0} ({nsub} per ctrl step)",
                    r,
                    z,
                    1.0 / env_s,
                    r * env_s,
                    1.0 / phys_s
                );
            }
            None => println!("{name:<12} {r:>14.0} {z:>14.0}"),
        }
    }
}

fn settling() {
    const RESETS: u64 = 500;
    const STEPS: usize = 1000;
    println!("\n== no-op settling: {RESETS} seeded resets per task, {STEPS} zero-action steps ==");
    println!(
        "{:<12} {:>9} {:>10} {:>12} {:>10} {:>10} | {:>14} {:>14} {:>12}",
        "task",
        "re-resets",
        "episodes",
        "max/episode",
        "unsettled",
        "per reset",
        "1st try: last",
        "any step",
        "first hit at"
    );
    for (name, _, _) in TASKS {
        let mut env = dmc::make_settled(name, STEPS).expect("task loads");
        let start = Instant::now();
        for s in 0..RESETS {
            env.reset(Some(s));
        }
        let per_reset = start.elapsed().as_secs_f64() / RESETS as f64;
        let st = env.stats();
        // The first try alone, stepped by hand: how often the last settling step rewards
        // (what triggers a re-reset) versus any settling step rewarding.
        let mut raw = dmc::task(name).expect("task loads");
        let zero = vec![0.0; raw.spec().act_dim];
        let (mut last_hits, mut any_hits, mut first_hit) = (0, 0, Vec::new());
        for s in 0..RESETS {
            raw.reset(Some(s));
            let mut first = None;
            let mut last = 0.0;
            for t in 0..STEPS {
                last = raw.step(&zero).reward;
                if last != 0.0 && first.is_none() {
                    first = Some(t);
                }
            }
            last_hits += u64::from(last != 0.0);
            if let Some(t) = first {
                any_hits += 1;
                first_hit.push(t);
            }
        }
        first_hit.sort_unstable();
        let median_hit = first_hit
            .get(first_hit.len() / 2)
            .map(|t| format!("median {t}"))
            .unwrap_or_else(|| "-".into());
        println!(
            "{name:<12} {:>9} {:>10} {:>12} {:>10} {:>10} | {:>14} {:>14} {:>12}",
            st.re_resets,
            st.episodes_with_re_reset,
            st.max_re_resets,
            st.unsettled,
            human(per_reset),
            format!("{last_hits}/{RESETS}"),
            format!("{any_hits}/{RESETS}"),
            median_hit
        );
    }
}

/// dm_control's own reset distribution: how often ball_in_cup still rewards after
/// settling (first try), to compare with ours (the initial states are drawn from
/// different generators, so only the rates can agree).
fn python_settling() {
    const RESETS: u64 = 200;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        println!("dm_control settling skipped: {} missing", python.display());
        return;
    }
    let jobs = serde_json::json!([
        {"domain": "ball_in_cup", "task": "catch", "resets": RESETS, "steps": 1000}
    ]);
    let out = Command::new(python)
        .arg(root.join("tests/dmc_reference.py"))
        .arg("settle")
        .arg(jobs.to_string())
        .env("MUJOCO_GL", "disable")
        .output();
    let parsed = out
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| serde_json::from_slice::<serde_json::Value>(&o.stdout).ok());
    match parsed {
        Some(v) => {
            let n = v[0]["rewarding_after_settle"].as_u64().unwrap_or(0);
            println!(
                "dm_control ball_in_cup: {n}/{RESETS} seeded resets ({:.1}%) still reward after \
                 1000 zero actions (first try)",
                100.0 * n as f64 / RESETS as f64
            );
        }
        None => println!("dm_control settling failed"),
    }
}

fn main() {
    println!("{}", machine_line());
    speeds();
    settling();
    python_settling();
}
