//! The command-line tool end to end on tiny budgets: training into a run folder,
//! refusing to overwrite, determinism, error messages, presets and rollout.

use std::path::Path;
use std::process::{Command, Output};

fn doie(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_doie"))
        .args(args)
        .output()
        .expect("run doie")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Tiny-budget settings: small networks, few updates.
const TINY: &[&str] = &[
    "--set",
    "agent.hidden=16",
    "--set",
    "replay.batch_size=8",
    "--set",
    "run.updates_per_episode=3",
    "--set",
    "run.eval_episodes=2",
    "--quiet",
];

fn train(
    out: &Path,
    task: &str,
    method: &str,
    seed: &str,
    episodes: &str,
    extra: &[&str],
) -> Output {
    let out = out.to_str().unwrap();
    let mut a = vec![
        "train",
        "--task",
        task,
        "--method",
        method,
        "--seed",
        seed,
        "--episodes",
        episodes,
        "--out",
        out,
    ];
    a.extend_from_slice(TINY);
    a.extend_from_slice(extra);
    doie(&a)
}

/// metrics.csv without its timing columns (those whose header ends in `[s]`).
fn metrics_without_timing(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].ends_with("[s]"))
        .collect();
    std::iter::once(header.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        .chain(lines.map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| c[i].to_string()).collect()
        }))
        .collect()
}

#[test]
fn train_writes_a_complete_run_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let o = train(tmp.path(), "pointmaze", "rbfdqn", "3", "4", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = tmp.path().join("pointmaze/e-greedy/seed3");
    assert_eq!(stdout(&o).trim(), dir.display().to_string());
    for f in [
        "config.toml",
        "metrics.csv",
        "visited.csv",
        "summary.json",
        "checkpoint.bin",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let m = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = m.lines().collect();
    assert_eq!(lines.len(), 5, "header + 4 episodes:\n{m}");
    assert!(lines[0].starts_with("episode[#],env_steps[steps]"));
    let cols = lines[0].split(',').count();
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), cols, "ragged row {l}");
    }
    // 50-step episodes unless the goal is reached (impossible in 4 episodes from (0,0)).
    let steps: Vec<usize> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps, vec![50, 100, 150, 200]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["episodes"], 4);
    assert_eq!(summary["env_steps"], 200);
    assert!(summary["final_coverage"].as_u64().unwrap() >= 1);
    // visited.csv: header + (50 + 1) states per episode.
    let v = std::fs::read_to_string(dir.join("visited.csv")).unwrap();
    assert_eq!(v.lines().next().unwrap(), "episode,step,obs_0,obs_1");
    assert_eq!(v.lines().count(), 1 + 4 * 51);
    // The resolved config re-runs.
    let cfg = dir.join("config.toml");
    let o2 = doie(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        tmp.path().join("again").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o2.status.success(), "{}", stderr(&o2));
    assert_eq!(
        metrics_without_timing(&dir),
        metrics_without_timing(&tmp.path().join("again/pointmaze/e-greedy/seed3"))
    );
    // A flag that contradicts the config file is an error, not a silent mix.
    let o3 = doie(&[
        "train",
        "--task",
        "mountaincar",
        "--config",
        cfg.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        !o3.status.success() && stderr(&o3).contains("disagrees"),
        "{}",
        stderr(&o3)
    );
}

#[test]
fn existing_runs_are_never_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(train(tmp.path(), "mountaincar", "random", "0", "2", &[])
        .status
        .success());
    let dir = tmp.path().join("mountaincar/random/seed0");
    let before = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let o = train(tmp.path(), "mountaincar", "random", "0", "2", &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("already exists") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("metrics.csv")).unwrap(),
        before
    );
    // --force keeps the old folder aside.
    let o = train(tmp.path(), "mountaincar", "random", "0", "2", &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let aside: Vec<_> = std::fs::read_dir(dir.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("seed0.replaced-")
        })
        .collect();
    assert_eq!(aside.len(), 1);
    assert_eq!(
        std::fs::read_to_string(aside[0].path().join("metrics.csv")).unwrap(),
        before
    );
}

#[test]
fn same_seed_same_metrics_other_seed_other_metrics() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    for (out, seed) in [(&a, "5"), (&b, "5"), (&tmp.path().join("c"), "6")] {
        let o = train(out, "pointmaze", "rbfdqn", seed, "3", &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let ma = metrics_without_timing(&a.join("pointmaze/e-greedy/seed5"));
    let mb = metrics_without_timing(&b.join("pointmaze/e-greedy/seed5"));
    let mc = metrics_without_timing(&tmp.path().join("c/pointmaze/e-greedy/seed6"));
    assert_eq!(ma, mb);
    assert_ne!(ma, mc);
    let va = std::fs::read_to_string(a.join("pointmaze/e-greedy/seed5/visited.csv")).unwrap();
    let vb = std::fs::read_to_string(b.join("pointmaze/e-greedy/seed5/visited.csv")).unwrap();
    assert_eq!(va, vb);
}

#[test]
fn bad_settings_fail_cleanly_before_creating_a_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let o = train(
        tmp.path(),
        "pointmaze",
        "rbfdqn",
        "0",
        "2",
        &["--set", "explore.doie.epsilon=-1"],
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("explore.doie.epsilon") && e.contains("-1") && e.contains("[0, 3.4e38]"),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    assert!(!tmp.path().join("pointmaze").exists());
    let o = train(tmp.path(), "pointmaze", "nonsense", "0", "2", &[]);
    assert!(
        stderr(&o).contains("nonsense") && stderr(&o).contains("doie-shaped"),
        "{}",
        stderr(&o)
    );
    let o = doie(&["train", "--method", "doie"]);
    assert!(stderr(&o).contains("--task is required"), "{}", stderr(&o));
    let o = doie(&[
        "train",
        "--task",
        "pointmaze",
        "--method",
        "rbfdqn",
        "--config",
        "/nonexistent.toml",
    ]);
    assert!(stderr(&o).contains("/nonexistent.toml"), "{}", stderr(&o));
}

#[test]
fn presets_lists_tasks_methods_and_settings() {
    let o = doie(&["presets"]);
    assert!(o.status.success());
    let s = stdout(&o);
    for w in [
        "pointmaze",
        "mountaincar",
        "hopper",
        "doie-antishaped",
        "explore.doie.d0",
        "agent.temperature",
    ] {
        assert!(s.contains(w), "missing {w}");
    }
    let o = doie(&[
        "presets",
        "--task",
        "mountaincar",
        "--method",
        "doie",
        "--profile",
        "release",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("d0 = 0.25"), "{}", stdout(&o));
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn rollout_steps_mountaincar_like_gym() {
    let tmp = tempfile::tempdir().unwrap();
    let acts = write(tmp.path(), "a.csv", "force\n1.0\n-0.5\n2.0\n");
    let o = doie(&[
        "rollout",
        "--task",
        "mountaincar",
        "--actions",
        &acts,
        "--start",
        "-0.5,0.0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "step,obs_0,obs_1,reward,terminated,truncated");
    assert_eq!(lines.len(), 4);
    // Gym's MountainCarContinuous equations, written out here.
    let (mut p, mut v) = (-0.5f64, 0.0f64);
    for (i, a) in [1.0f64, -0.5, 2.0].iter().enumerate() {
        let f = a.clamp(-1.0, 1.0);
        v = (v + f * 0.0015 - 0.0025 * (3.0 * p).cos()).clamp(-0.07, 0.07);
        p = (p + v).clamp(-1.2, 0.6);
        let c: Vec<&str> = lines[i + 1].split(',').collect();
        assert_eq!(c[0], (i + 1).to_string());
        let (gp, gv, r): (f64, f64, f64) = (
            c[1].parse().unwrap(),
            c[2].parse().unwrap(),
            c[3].parse().unwrap(),
        );
        assert!(
            (gp - p).abs() < 1e-12 && (gv - v).abs() < 1e-12,
            "step {i}: {gp},{gv} vs {p},{v}"
        );
        assert!((r + 0.1 * f * f).abs() < 1e-12);
        assert_eq!(c[4], "false");
    }
}

#[test]
fn rollout_stops_at_the_end_of_the_episode_and_checks_its_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    // 60 steps of actions but PointMaze episodes last 50.
    let acts = write(tmp.path(), "a.csv", &"0.1,0.0\n".repeat(60));
    let o = doie(&[
        "rollout",
        "--task",
        "pointmaze",
        "--actions",
        &acts,
        "--seed",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let last = s.lines().last().unwrap();
    assert_eq!(s.lines().count(), 51);
    assert!(
        last.starts_with("50,") && last.ends_with(",false,true"),
        "{last}"
    );
    assert!(
        stderr(&o).contains("time limit at step 50; the 10 action rows after it were not used"),
        "{}",
        stderr(&o)
    );
    // Wrong width, bad numbers, bad starts.
    let bad = write(tmp.path(), "b.csv", "0.1\n");
    let o = doie(&["rollout", "--task", "pointmaze", "--actions", &bad]);
    assert!(
        !o.status.success() && stderr(&o).contains("expected 2"),
        "{}",
        stderr(&o)
    );
    let bad = write(tmp.path(), "c.csv", "0.1,0.2\n0.1,abc\n");
    let o = doie(&["rollout", "--task", "pointmaze", "--actions", &bad]);
    assert!(
        stderr(&o).contains("row 2") && stderr(&o).contains("abc"),
        "{}",
        stderr(&o)
    );
    let o = doie(&[
        "rollout",
        "--task",
        "pointmaze",
        "--actions",
        &acts,
        "--start",
        "20,1",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("invalid state"),
        "{}",
        stderr(&o)
    );
    let o = doie(&[
        "rollout",
        "--task",
        "pointmaze",
        "--actions",
        &acts,
        "--start",
        "1,x",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--start"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"));
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn mujoco_tasks_explain_how_to_enable_them() {
    let tmp = tempfile::tempdir().unwrap();
    let o = train(tmp.path(), "hopper", "rbfdqn", "0", "1", &[]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("setup-mujoco") && e.contains("--features mujoco"),
        "{e}"
    );
}

#[test]
fn knownness_command_on_hand_worked_points() {
    let tmp = tempfile::tempdir().unwrap();
    // Points in file order with epsilon 0.1: (0,0) joins, (1,0) joins, (1.05,0) is
    // within 0.1 of (1,0) and is filtered out.
    let pts = write(tmp.path(), "p.csv", "x,y\n0,0\n1,0\n1.05,0\n");
    let q = write(tmp.path(), "q.csv", "0,0\n1.5,0\n0,3\n1.12,0\n");
    let o = doie(&[
        "knownness",
        "--points",
        &pts,
        "--queries",
        &q,
        "--d0",
        "1",
        "--epsilon",
        "0.1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let rows: Vec<Vec<f64>> = s
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(s.lines().next().unwrap(), "query,distance,knownness");
    // d_hat = max(d - eps, 0); k = 1 / (1 + d_hat^2).
    // (1.12, 0): nearest covering point (1, 0) at 0.12 -> 0.02 (the filtered (1.05, 0)
    // would have given 0; the covering set does not hold it).
    let expect = [
        (0.0, 1.0),
        (0.4, 1.0 / 1.16),
        (2.9, 1.0 / (1.0 + 2.9 * 2.9)),
        (0.02, 1.0 / 1.0004),
    ];
    for (r, (d, k)) in rows.iter().zip(expect) {
        assert!(
            (r[1] - d).abs() < 1e-5 && (r[2] - k).abs() < 1e-5,
            "{r:?} vs {d} {k}"
        );
    }
    // Scaling: A = (2, 1) doubles x distances; the normal kernel exp(-(d/d0)^2).
    let o = doie(&[
        "knownness",
        "--points",
        &pts,
        "--queries",
        &q,
        "--d0",
        "1",
        "--epsilon",
        "0",
        "--scale",
        "2,1",
        "--kernel",
        "normal",
    ]);
    let s = stdout(&o);
    let r: Vec<f64> = s
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // (1.5, 0) vs nearest (1.05, 0): scaled distance 0.9.
    assert!(
        (r[1] - 0.9).abs() < 1e-5 && (r[2] - (-0.81f64).exp()).abs() < 1e-5,
        "{r:?}"
    );
    // Errors: dimension mismatch, bad kernel, bad epsilon, missing file.
    let q3 = write(tmp.path(), "q3.csv", "1,2,3\n");
    let o = doie(&[
        "knownness",
        "--points",
        &pts,
        "--queries",
        &q3,
        "--d0",
        "1",
        "--epsilon",
        "0",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("3"),
        "{}",
        stderr(&o)
    );
    let o = doie(&[
        "knownness",
        "--points",
        &pts,
        "--queries",
        &q,
        "--d0",
        "1",
        "--epsilon",
        "0",
        "--kernel",
        "box",
    ]);
    assert!(
        stderr(&o).contains("box") && stderr(&o).contains("polynomial"),
        "{}",
        stderr(&o)
    );
    let o = doie(&[
        "knownness",
        "--points",
        &pts,
        "--queries",
        &q,
        "--d0",
        "1",
        "--epsilon",
        "-1",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("epsilon"),
        "{}",
        stderr(&o)
    );
    let o = doie(&[
        "knownness",
        "--points",
        "/nope.csv",
        "--queries",
        &q,
        "--d0",
        "1",
        "--epsilon",
        "0",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("/nope.csv"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"));
}

#[test]
fn a_doie_run_saves_its_covering_set_for_inspection() {
    let tmp = tempfile::tempdir().unwrap();
    let o = train(tmp.path(), "pointmaze", "doie", "1", "3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = tmp.path().join("pointmaze/doie/seed1");
    let m = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(m
        .lines()
        .next()
        .unwrap()
        .contains("covering_points[points]"));
    // Query the first visited state-action of the run: it is known (epsilon 0.001).
    let cover = std::fs::read_to_string(dir.join("covering_set.csv")).unwrap();
    let first = cover.lines().nth(1).unwrap().to_string();
    let q = write(tmp.path(), "q.csv", &format!("{first}\n100,100,0,0\n"));
    let o = doie(&["knownness", "--run", dir.to_str().unwrap(), "--queries", &q]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Vec<f64>> = stdout(&o)
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows[0][1], 0.0);
    assert_eq!(rows[0][2], 1.0);
    assert!(rows[1][2] < 1e-3, "far away is unknown: {:?}", rows[1]);
    let o = doie(&[
        "knownness",
        "--run",
        dir.to_str().unwrap(),
        "--queries",
        &q,
        "--d0",
        "2",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--d0"),
        "{}",
        stderr(&o)
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn mujoco_rollout_starts_from_a_full_physics_state() {
    let tmp = tempfile::tempdir().unwrap();
    let acts = write(tmp.path(), "a.csv", "0\n0\n0\n");
    // Pendulum upright at rest: qpos = 0 (hinge), qvel = 0 -> reward 1, and it stays
    // near upright for a few steps.
    let o = doie(&[
        "rollout",
        "--task",
        "pendulum",
        "--actions",
        &acts,
        "--start",
        "0,0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert_eq!(s.lines().count(), 4);
    for l in s.lines().skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        assert_eq!(c[4], "1", "upright pendulum earns reward 1: {l}");
    }
    let o = doie(&[
        "rollout",
        "--task",
        "pendulum",
        "--actions",
        &acts,
        "--start",
        "0,0,0",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("invalid state"),
        "{}",
        stderr(&o)
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn every_mujoco_task_trains_for_an_episode() {
    for task in ["pendulum", "acrobot", "ball_in_cup", "hopper"] {
        let tmp = tempfile::tempdir().unwrap();
        let o = train(
            tmp.path(),
            task,
            "doie",
            "0",
            "1",
            &[
                "--set",
                "env.max_episode_steps=30",
                "--set",
                "env.settle_steps=50",
            ],
        );
        assert!(o.status.success(), "{task}: {}", stderr(&o));
        let m =
            std::fs::read_to_string(tmp.path().join(task).join("doie/seed0/metrics.csv")).unwrap();
        assert_eq!(m.lines().count(), 2, "{task}");
    }
}

#[test]
fn report_and_plot_read_run_folders() {
    let tmp = tempfile::tempdir().unwrap();
    for seed in ["0", "1"] {
        let o = train(tmp.path(), "pointmaze", "doie", seed, "3", &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let runs = tmp.path().to_str().unwrap();
    let o = doie(&[
        "report", "--runs", runs, "--column", "coverage", "--every", "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("| pointmaze | doie | 2 | 3 |"), "{s}");
    assert!(s.contains("pointmaze / doie: 1: "), "{s}");
    let o = doie(&["report", "--runs", runs, "--column", "nonsense"]);
    assert!(
        !o.status.success() && stderr(&o).contains("nonsense"),
        "{}",
        stderr(&o)
    );
    let figs = tmp.path().join("figs");
    let o = doie(&["plot", "--runs", runs, "--out", figs.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "pointmaze_eval_return.svg",
        "pointmaze_coverage.svg",
        "pointmaze_doie_seed0_visitation.svg",
        "pointmaze_doie_seed0_knownness.svg",
    ] {
        let svg = std::fs::read_to_string(figs.join(f)).unwrap_or_else(|_| panic!("missing {f}"));
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{f}"
        );
    }
    let empty = tempfile::tempdir().unwrap();
    let o = doie(&["plot", "--runs", empty.path().to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("no run folders"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn sweep_runs_every_seed_then_skips_finished_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let args = [
        "sweep",
        "--task",
        "mountaincar",
        "--method",
        "rbfdqn,random",
        "--seeds",
        "0-1",
        "--jobs",
        "2",
        "--episodes",
        "2",
        "--out",
        out,
        "--set",
        "agent.hidden=16",
        "--set",
        "replay.batch_size=8",
        "--set",
        "run.updates_per_episode=2",
    ];
    let o = doie(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for m in ["e-greedy", "random"] {
        for s in 0..2 {
            let d = tmp.path().join(format!("mountaincar/{m}/seed{s}"));
            assert!(d.join("summary.json").is_file(), "{}", d.display());
        }
    }
    assert!(stderr(&o).contains("[4/4]"), "{}", stderr(&o));
    // Again: everything is finished, nothing runs, nothing is overwritten.
    let before = std::fs::read(tmp.path().join("mountaincar/e-greedy/seed0/metrics.csv")).unwrap();
    let o = doie(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("4 of 4 runs finished (skipped)"),
        "{}",
        stderr(&o)
    );
    let after = std::fs::read(tmp.path().join("mountaincar/e-greedy/seed0/metrics.csv")).unwrap();
    assert_eq!(before, after);
    // The same runs with other settings are not "finished": the sweep refuses.
    let mut other: Vec<&str> = args.to_vec();
    other.extend(["--set", "agent.gamma=0.9"]);
    let o = doie(&other);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("finished with other settings"),
        "{}",
        stderr(&o)
    );
    // --episodes is checked up front too.
    let mut zero: Vec<&str> = args.to_vec();
    zero[10] = "0";
    assert_eq!(zero[9], "--episodes");
    let o = doie(&zero);
    assert!(stderr(&o).contains("run.episodes"), "{}", stderr(&o));
    let o = doie(&[
        "sweep",
        "--task",
        "mountaincar",
        "--method",
        "rbfdqn",
        "--jobs",
        "0",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--jobs"),
        "{}",
        stderr(&o)
    );
    // A bad combination fails before anything runs.
    let o = doie(&[
        "sweep",
        "--task",
        "pointmaze",
        "--method",
        "doie-shaped",
        "--out",
        out,
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("for task 'mountaincar' only"),
        "{}",
        stderr(&o)
    );
    assert!(!tmp.path().join("pointmaze").exists());
}

#[cfg(feature = "mujoco")]
#[test]
fn an_acrobot_episode_is_500_agent_steps() {
    // 1000 physics steps at frame skip 2, as in the release.
    let tmp = tempfile::tempdir().unwrap();
    let o = train(
        tmp.path(),
        "acrobot",
        "rbfdqn",
        "0",
        "1",
        &[
            "--set",
            "run.updates_per_episode=0",
            "--set",
            "run.eval_episodes=0",
            "--set",
            "env.settle_steps=10",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m = std::fs::read_to_string(tmp.path().join("acrobot/e-greedy/seed0/metrics.csv")).unwrap();
    let row: Vec<&str> = m.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[1], "500", "env_steps counts agent steps");
}

#[test]
fn every_baseline_trains_on_pointmaze_deterministically() {
    for (method, column) in [
        ("rnd", "rnd_bonus[normalised error]"),
        ("mpe", "mpe_bonus[error]"),
        ("opiq", "count_cells[cells]"),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let mut runs = Vec::new();
        for out in ["a", "b"] {
            let root = tmp.path().join(out);
            let o = train(&root, "pointmaze", method, "3", "3", &[]);
            assert!(o.status.success(), "{method}: {}", stderr(&o));
            let dir = root.join("pointmaze").join(method).join("seed3");
            assert!(dir.join("summary.json").is_file(), "{method}");
            let m = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
            assert!(m.lines().next().unwrap().contains(column), "{method}: {m}");
            runs.push(metrics_without_timing(&dir));
        }
        assert_eq!(runs[0], runs[1], "{method}: same seed, same metrics");
        // The bonus columns hold numbers once updates ran.
        let last = runs[0].last().unwrap().join(",");
        assert!(!last.contains(",,,"), "{method}: {last}");
    }
}

#[cfg(feature = "mujoco")]
#[test]
fn every_baseline_trains_on_a_mujoco_task() {
    for method in ["rnd", "mpe", "opiq"] {
        let tmp = tempfile::tempdir().unwrap();
        let o = train(
            tmp.path(),
            "pendulum",
            method,
            "0",
            "2",
            &[
                "--set",
                "env.max_episode_steps=30",
                "--set",
                "env.settle_steps=20",
            ],
        );
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        assert!(tmp
            .path()
            .join(format!("pendulum/{method}/seed0/summary.json"))
            .is_file());
    }
}

#[test]
fn td3_runs_every_method_that_applies_and_is_filed_apart() {
    let tmp = tempfile::tempdir().unwrap();
    // The plain method is e-greedy (rbfdqn, its old name, is still accepted).
    for method in ["e-greedy", "doie", "rnd", "mpe", "opiq", "opt-bias"] {
        let o = train(
            tmp.path(),
            "pointmaze",
            method,
            "0",
            "3",
            &["--agent", "td3"],
        );
        assert!(o.status.success(), "td3 {method}: {}", stderr(&o));
        let dir = tmp.path().join(format!("pointmaze/td3-{method}/seed0"));
        assert!(dir.join("summary.json").is_file(), "{}", dir.display());
        let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(cfg.contains("kind = \"td3\""), "{cfg}");
    }
    // The RBFDQN run of the same method has its own folder, and report tells them apart.
    let o = train(tmp.path(), "pointmaze", "doie", "0", "3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = doie(&["report", "--runs", tmp.path().to_str().unwrap()]);
    let text = stdout(&r);
    assert!(
        text.contains("| pointmaze | doie |") && text.contains("| pointmaze | td3-doie |"),
        "{text}"
    );
    // A method without a base agent says so.
    let o = train(
        tmp.path(),
        "pointmaze",
        "random",
        "0",
        "1",
        &["--agent", "td3"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("method 'random'"), "{}", stderr(&o));
    let o = train(
        tmp.path(),
        "pointmaze",
        "doie",
        "0",
        "1",
        &["--agent", "sac"],
    );
    assert!(stderr(&o).contains("rbfdqn, td3"), "{}", stderr(&o));
}

#[cfg(feature = "mujoco")]
#[test]
fn td3_trains_on_hopper() {
    let tmp = tempfile::tempdir().unwrap();
    let o = train(
        tmp.path(),
        "hopper",
        "doie",
        "0",
        "2",
        &[
            "--agent",
            "td3",
            "--set",
            "env.max_episode_steps=30",
            "--set",
            "env.settle_steps=20",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg =
        std::fs::read_to_string(tmp.path().join("hopper/td3-doie/seed0/config.toml")).unwrap();
    assert!(
        cfg.contains("epsilon = 0.5"),
        "the TD3 Hopper preset: {cfg}"
    );
}
