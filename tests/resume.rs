//! Interrupted runs continue exactly: a run stopped at any point (a crash after a row
//! was written, SIGKILL, SIGTERM) and resumed from its checkpoint ends with the files an
//! uninterrupted run writes: the same `metrics.csv` (timing columns aside) and
//! byte-identical `visited.csv`, `checkpoint.bin` and explorer files. Checkpoints that
//! are corrupted, truncated, of other settings or of a finished run are refused with a
//! message naming the problem. A finished or interrupted run extended to more episodes
//! ends as a run started with that many.

use std::path::{Path, PathBuf};

use doie::experiment::{extend_run, resume_run, train_run, SettingsRequest};
use doie::prelude::*;

/// Tiny settings of a run: 7 episodes, a checkpoint every 2.
fn settings(task: &str, method: &str, agent: Option<&str>, extra: &[&str]) -> Settings {
    let mut overrides: Vec<String> = [
        "run.episodes=7",
        "run.checkpoint_every=2",
        "run.updates_per_episode=6",
        "run.eval_episodes=1",
        "agent.hidden=16",
        "replay.batch_size=16",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .collect();
    if task == "mountaincar" || task == "pendulum" {
        overrides.push("env.max_episode_steps=30".into());
    }
    SettingsRequest {
        task: Some(task.into()),
        method: Some(method.into()),
        agent: agent.map(String::from),
        overrides,
        ..SettingsRequest::default()
    }
    .resolve()
    .unwrap()
}

/// An observer that fails at one episode, after the run folder took its row: a crash
/// between the row and that episode's checkpoint.
struct CrashAt(usize);

impl Sink for CrashAt {
    fn episode(&mut self, row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        if row.episode == self.0 {
            return Err(std::io::Error::other("simulated crash"));
        }
        Ok(())
    }
}

/// `metrics.csv` without its timing columns (they end in `[s]`).
fn untimed_metrics(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let keep: Vec<usize> = (0..rows[0].len())
        .filter(|&i| !rows[0][i].ends_with("[s]"))
        .collect();
    rows.iter()
        .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
        .collect()
}

/// Fails unless `files` hold the same bytes in folders `a` and `b`.
fn assert_same_bytes(a: &Path, b: &Path, files: &[&str], what: &str) {
    for f in files {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{what}: {f} differs");
    }
}

/// Fails unless two finished run folders hold the same files with the same contents
/// (metrics timing aside; the summary holds wall times).
fn assert_same_run(a: &Path, b: &Path, what: &str) {
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b), "{what}: the folders hold other files");
    assert!(b.join("summary.json").is_file(), "{what}: not finished");
    assert_eq!(
        untimed_metrics(a),
        untimed_metrics(b),
        "{what}: metrics.csv"
    );
    assert_eq!(untimed_metrics(a).len(), 8, "{what}: header and 7 rows");
    let names = names(a);
    let files: Vec<&str> = names
        .iter()
        .map(String::as_str)
        .filter(|f| *f != "metrics.csv" && *f != "summary.json")
        .collect();
    assert_same_bytes(a, b, &files, what);
}

/// Trains `s` uninterrupted into `root/a`, and into `root/b` with crashes after rows 3
/// (checkpoint of episode 2 on disk) and 5 (checkpoint of 4), resuming after each;
/// returns both folders.
fn interrupted_and_not(s: &Settings, root: &Path) -> (PathBuf, PathBuf) {
    let (a, _) = train_run(s.clone(), &root.join("a"), false, &mut NullSink).unwrap();
    let err = train_run(s.clone(), &root.join("b"), false, &mut CrashAt(3)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    let b = a.to_str().unwrap().replacen("/a/", "/b/", 1);
    let b = PathBuf::from(b);
    let err = resume_run(&b, &mut CrashAt(5)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    resume_run(&b, &mut NullSink).unwrap();
    (a, b)
}

#[test]
fn every_agent_and_method_resumes_to_the_uninterrupted_run() {
    let root = tempfile::tempdir().unwrap();
    let mut cases: Vec<(&str, &str, Option<&str>, Vec<&str>)> = Vec::new();
    for agent in [None, Some("td3")] {
        for m in ["e-greedy", "doie", "opt-bias", "rnd", "mpe", "opiq"] {
            cases.push(("pointmaze", m, agent, vec![]));
        }
    }
    for m in ["doie-shaped", "doie-antishaped", "reward-shaping"] {
        cases.push(("mountaincar", m, None, vec![]));
    }
    // Adaptive scaling and epsilon = 0 for DOIE and OPIQ, Gaussian noise, and random
    // actions (checkpoints on).
    let adaptive = vec!["explore.scaling=adaptive", "explore.doie.epsilon=0"];
    cases.push(("pointmaze", "doie", None, adaptive.clone()));
    cases.push(("pointmaze", "opiq", None, adaptive));
    cases.push(("pointmaze", "doie", None, vec!["noise.kind=gaussian"]));
    cases.push((
        "pointmaze",
        "random",
        None,
        vec!["run.checkpoint=true", "run.checkpoint_every=2"],
    ));
    // The research modes: reward-free with the evaluation agent, state-only knownness.
    let modes = vec!["run.reward_free=true", "run.evaluation_agent=true"];
    cases.push(("pointmaze", "doie", None, modes.clone()));
    cases.push(("pointmaze", "rnd", Some("td3"), modes));
    cases.push((
        "pointmaze",
        "doie",
        None,
        vec!["explore.doie.state_only_knownness=true"],
    ));
    #[cfg(feature = "mujoco")]
    cases.push(("pendulum", "doie", None, vec!["env.settle_steps=0"]));
    for (i, (task, method, agent, extra)) in cases.iter().enumerate() {
        let s = settings(task, method, *agent, extra);
        let what = format!("{task} / {method} / {agent:?} / {extra:?}");
        let (a, b) = interrupted_and_not(&s, &root.path().join(i.to_string()));
        assert_same_run(&a, &b, &what);
    }
}

/// MEGA and OMEGA: the goal choice, its cutoff and alpha, the relabelling replay and
/// DDPG's normaliser carry over (updates from the first episode, relabelling past its
/// future-only warm-up, and the mrl profile's updates per step).
#[test]
fn omega_and_mega_resume_to_the_uninterrupted_run() {
    let root = tempfile::tempdir().unwrap();
    let small = [
        "omega.warm_up=0",
        "omega.initial_random=60",
        "omega.future_warm_up=120",
        "omega.kde_samples=200",
        "omega.alpha_samples=50",
        "omega.candidates=10",
    ];
    let cases: [(&str, Vec<&str>); 3] = [
        ("omega", small.to_vec()),
        ("mega", small.to_vec()),
        (
            "omega",
            [&small[..], &["omega.updates_per_step=true"]].concat(),
        ),
    ];
    for (i, (method, extra)) in cases.iter().enumerate() {
        let s = settings("pointmaze", method, None, extra);
        let what = format!("pointmaze / {method} / {extra:?}");
        let (a, b) = interrupted_and_not(&s, &root.path().join(i.to_string()));
        assert_same_run(&a, &b, &what);
        let m = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
        assert!(m.lines().next().unwrap().contains("omega_alpha"), "{what}");
    }
}

#[test]
fn bad_checkpoints_and_finished_runs_are_refused_by_name() {
    let root = tempfile::tempdir().unwrap();
    let s = settings("pointmaze", "doie", None, &[]);
    let err = train_run(s.clone(), root.path(), false, &mut CrashAt(3)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"));
    let dir = root.path().join("pointmaze/doie/seed0");
    let ck = dir.join("checkpoint.bin");
    let good = std::fs::read(&ck).unwrap();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let refuse = |want: &str| {
        let e = resume_run(&dir, &mut NullSink).unwrap_err().to_string();
        assert!(e.contains(want), "wanted '{want}' in: {e}");
    };

    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 1;
    std::fs::write(&ck, &flipped).unwrap();
    refuse("checksum");
    std::fs::write(&ck, &good[..good.len() - 100]).unwrap();
    refuse("truncated or corrupted");
    let mut other_version = good.clone();
    other_version[8] = 9;
    std::fs::write(&ck, &other_version).unwrap();
    refuse("format version 9");
    std::fs::write(&ck, &good).unwrap();

    std::fs::write(
        dir.join("config.toml"),
        config.replace("d0 = 0.1", "d0 = 0.2"),
    )
    .unwrap();
    refuse("other settings than config.toml (line");
    std::fs::write(dir.join("config.toml"), &config).unwrap();

    // metrics.csv cut below the checkpoint's episode.
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let two_lines: String = metrics.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("metrics.csv"), two_lines).unwrap();
    refuse("the checkpoint counts 2");
    std::fs::write(dir.join("metrics.csv"), &metrics).unwrap();

    std::fs::remove_file(&ck).unwrap();
    refuse("no checkpoint.bin yet");
    // A folder where the checkpoint belongs is named as such, not as a missing file.
    std::fs::create_dir(&ck).unwrap();
    refuse("its checkpoint.bin is not a file");
    std::fs::remove_dir(&ck).unwrap();
    std::fs::write(&ck, &good).unwrap();

    resume_run(&dir, &mut NullSink).unwrap();
    refuse("the run finished");
    // Stopped between its last checkpoint and its summary: resuming writes the summary.
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    resume_run(&dir, &mut NullSink).unwrap();
    let again = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    // Everything but the timings: seconds, steps per second, explorer stats in [s].
    let untimed = |t: &str| {
        let mut v: serde_json::Value = serde_json::from_str(t).unwrap();
        let o = v.as_object_mut().unwrap();
        o.retain(|k, _| !k.ends_with("seconds") && !k.ends_with("per_second"));
        if let Some(x) = o.get_mut("explorer").and_then(|x| x.as_array_mut()) {
            x.retain(|e| !e[0].as_str().unwrap_or("").ends_with("[s]"));
        }
        v
    };
    assert_eq!(untimed(&summary), untimed(&again));
    assert!(untimed(&summary)["explorer"].as_array().unwrap().len() >= 3);
}

#[cfg(unix)]
mod signals {
    use super::*;
    use std::process::{Child, Command, Stdio};
    use std::time::{Duration, Instant};

    /// The budget of every run of these tests: 14 episodes, a checkpoint every 3.
    const BUDGET: &[&str] = &[
        "--episodes",
        "14",
        "--set",
        "run.checkpoint_every=3",
        "--set",
        "run.updates_per_episode=60",
        "--set",
        "agent.hidden=48",
    ];

    /// `train` of a PointMaze DOIE run with [`BUDGET`], then `extra`.
    fn train_args(extra: &[&str]) -> Vec<String> {
        [
            "train",
            "--task",
            "pointmaze",
            "--method",
            "doie",
            "--quiet",
        ]
        .iter()
        .chain(BUDGET)
        .chain(extra)
        .map(|s| s.to_string())
        .collect()
    }

    fn doie<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_doie"));
        c.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
        c
    }

    fn rows(dir: &Path) -> usize {
        std::fs::read_to_string(dir.join("metrics.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    }

    /// Waits until the run in `dir` has written `n` rows (or the child ended).
    fn wait_rows(child: &mut Child, dir: &Path, n: usize) {
        let t = Instant::now();
        while rows(dir) < n && child.try_wait().unwrap().is_none() {
            assert!(t.elapsed() < Duration::from_secs(300), "the run stalled");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn signal(child: &Child, sig: i32) {
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
    }

    #[test]
    fn sigkill_at_several_points_then_resume_gives_the_uninterrupted_files() {
        let root = tempfile::tempdir().unwrap();
        let out = |x: &str| root.path().join(x).to_str().unwrap().to_string();
        let (a, b) = (out("a"), out("b"));
        assert!(doie(&train_args(&["--out", &a]))
            .status()
            .unwrap()
            .success());
        let dir = root.path().join("b/pointmaze/doie/seed0");
        let d = dir.to_str().unwrap();
        let resume = || doie(&["train", "--quiet", "--resume", d]).spawn().unwrap();
        let mut child = doie(&train_args(&["--out", &b])).spawn().unwrap();
        // Killed after row 2, before the first checkpoint (episode 3): nothing to resume,
        // so it starts again.
        wait_rows(&mut child, &dir, 2);
        signal(&child, libc::SIGKILL);
        child.wait().unwrap();
        child = if dir.join("checkpoint.bin").exists() {
            resume()
        } else {
            let e = doie(&["train", "--resume", d]).output().unwrap();
            let msg = String::from_utf8_lossy(&e.stderr);
            assert!(msg.contains("no checkpoint.bin yet"), "{msg}");
            doie(&train_args(&["--out", &b, "--force"]))
                .spawn()
                .unwrap()
        };
        // Killed after rows 5 (checkpoint of 3 on disk, rows 4 and 5 cut on resume), 7
        // and 10, resumed each time.
        let mut running = Some(child);
        let mut landed = 0;
        for n in [5, 7, 10] {
            let mut c = running.take().unwrap();
            wait_rows(&mut c, &dir, n);
            signal(&c, libc::SIGKILL);
            c.wait().unwrap();
            if dir.join("summary.json").exists() {
                break;
            }
            landed += 1;
            running = Some(resume());
        }
        // The kills must have hit running runs, or the test shows nothing.
        assert!(landed >= 2, "only {landed} kills hit an unfinished run");
        if let Some(c) = running {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        assert_eq!(untimed_metrics(&dir).len(), 15);
        assert_same_run_14(&root.path().join("a/pointmaze/doie/seed0"), &dir);
    }

    fn assert_same_run_14(a: &Path, b: &Path) {
        assert_eq!(untimed_metrics(a), untimed_metrics(b), "metrics.csv");
        let files = [
            "visited.csv",
            "checkpoint.bin",
            "covering_set.csv",
            "knownness.json",
        ];
        super::assert_same_bytes(a, b, &files, "after the signals");
    }

    #[test]
    fn sigterm_checkpoints_at_the_episode_end_says_how_to_resume_and_exits_143() {
        let root = tempfile::tempdir().unwrap();
        let a = root.path().join("a").to_str().unwrap().to_string();
        let b = root.path().join("b").to_str().unwrap().to_string();
        assert!(doie(&train_args(&["--out", &a]))
            .status()
            .unwrap()
            .success());
        let dir = root.path().join("b/pointmaze/doie/seed0");
        let mut child = doie(&train_args(&["--out", &b])).spawn().unwrap();
        wait_rows(&mut child, &dir, 4);
        signal(&child, libc::SIGTERM);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(143), "{err}");
        assert!(
            err.contains("SIGTERM stopped the run after episode")
                && err.contains(&format!("doie train --resume {}", dir.display())),
            "{err}"
        );
        // The checkpoint is of the last row written: files in step.
        let ck = doie::runs::Checkpoint::read(&dir.join("checkpoint.bin")).unwrap();
        assert_eq!(ck.episode as usize, rows(&dir));
        assert!(!dir.join("summary.json").exists());
        let o = doie(&["train", "--quiet", "--resume", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_same_run_14(&root.path().join("a/pointmaze/doie/seed0"), &dir);
    }

    /// `sweep` of PointMaze DOIE seeds 0 and 1 with [`BUDGET`], then `extra`.
    fn sweep_args(extra: &[&str]) -> Vec<String> {
        [
            "sweep",
            "--task",
            "pointmaze",
            "--method",
            "doie",
            "--seeds",
            "0-1",
        ]
        .iter()
        .chain(BUDGET)
        .chain(extra)
        .map(|s| s.to_string())
        .collect()
    }

    #[test]
    fn an_interrupted_sweep_passes_the_signal_on_and_continues_when_run_again() {
        let root = tempfile::tempdir().unwrap();
        let out = |x: &str| root.path().join(x).to_str().unwrap().to_string();
        let (a, b) = (out("a"), out("b"));
        let o = doie(&sweep_args(&["--out", &a, "--jobs", "2"]))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // One run at a time: seed 0 runs, seed 1 waits when the signal comes.
        let mut sweep = doie(&sweep_args(&["--out", &b, "--jobs", "1"]))
            .spawn()
            .unwrap();
        let seed0 = root.path().join("b/pointmaze/doie/seed0");
        wait_rows(&mut sweep, &seed0, 4);
        signal(&sweep, libc::SIGTERM);
        let o = sweep.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(143), "{err}");
        assert!(
            err.contains(
                "SIGTERM stopped the sweep: 1 runs wrote a checkpoint and stopped, 1 did not start"
            ),
            "{err}"
        );
        assert!(seed0.join("checkpoint.bin").is_file() && !seed0.join("summary.json").exists());
        assert!(!root.path().join("b/pointmaze/doie/seed1").exists());
        let o = doie(&sweep_args(&["--out", &b, "--jobs", "2"]))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("1 resume from their checkpoint"), "{err}");
        for seed in ["seed0", "seed1"] {
            let x = root.path().join("a/pointmaze/doie").join(seed);
            let y = root.path().join("b/pointmaze/doie").join(seed);
            assert_same_run_14(&x, &y);
        }
        // Run again: everything finished, nothing runs.
        let o = doie(&sweep_args(&["--out", &b])).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success() && err.contains("2 of 2 runs finished (skipped)"),
            "{err}"
        );
    }

    /// The pids of live processes whose command line mentions `fragment`.
    fn processes_mentioning(fragment: &str) -> Vec<u32> {
        let mut out = Vec::new();
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            if String::from_utf8_lossy(&cmd).contains(fragment) {
                out.push(pid);
            }
        }
        out
    }

    #[test]
    fn a_second_writer_of_a_live_run_is_refused_and_the_run_ends_whole() {
        let root = tempfile::tempdir().unwrap();
        let out = |x: &str| root.path().join(x).to_str().unwrap().to_string();
        let (a, b) = (out("a"), out("b"));
        assert!(doie(&train_args(&["--out", &a]))
            .status()
            .unwrap()
            .success());
        let dir = root.path().join("b/pointmaze/doie/seed0");
        let d = dir.to_str().unwrap();
        let mut child = doie(&train_args(&["--out", &b])).spawn().unwrap();
        // Past its first checkpoint (episode 3), then held still while the others try.
        wait_rows(&mut child, &dir, 4);
        signal(&child, libc::SIGSTOP);
        let holder = format!("is being written by process {}", child.id());
        let refused = |args: &[String], what: &str| {
            let o = doie(args).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{what}: {err}");
            assert!(err.contains(&holder), "{what}: {err}");
        };
        let strings = |x: &[&str]| x.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        refused(&strings(&["train", "--quiet", "--resume", d]), "--resume");
        refused(
            &strings(&["train", "--resume", d, "--episodes", "20"]),
            "extend",
        );
        refused(&train_args(&["--out", &b, "--force"]), "--force");
        refused(&train_args(&["--out", &b]), "the same train");
        // A sweep that would resume it refuses to start.
        let mut sweep = sweep_args(&["--out", &b]);
        sweep[6] = "0".into();
        let o = doie(&sweep).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(2) && err.contains("being written by other processes"),
            "{err}"
        );
        let parent = root.path().join("b/pointmaze/doie");
        let names: Vec<String> = std::fs::read_dir(&parent)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.'))
            .collect();
        assert_eq!(names, vec!["seed0".to_string()], "nothing set aside");
        signal(&child, libc::SIGCONT);
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(untimed_metrics(&dir).len(), 15, "header and 14 rows");
        assert_same_run_14(&root.path().join("a/pointmaze/doie/seed0"), &dir);
        // The writer is gone: its lock went with it.
        let o = doie(&["train", "--resume", d]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("the run finished"), "{err}");
    }

    #[test]
    fn sighup_is_handled_as_sigterm() {
        let root = tempfile::tempdir().unwrap();
        let b = root.path().join("b").to_str().unwrap().to_string();
        let dir = root.path().join("b/pointmaze/doie/seed0");
        let mut child = doie(&train_args(&["--out", &b])).spawn().unwrap();
        wait_rows(&mut child, &dir, 4);
        signal(&child, libc::SIGHUP);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(129), "{err}");
        assert!(
            err.contains("SIGHUP stopped the run after episode"),
            "{err}"
        );
        let ck = doie::runs::Checkpoint::read(&dir.join("checkpoint.bin")).unwrap();
        assert_eq!(ck.episode as usize, rows(&dir));
    }

    #[test]
    fn the_runs_of_a_sweep_killed_with_sigkill_stop_and_the_sweep_continues_when_run_again() {
        let root = tempfile::tempdir().unwrap();
        let out = |x: &str| root.path().join(x).to_str().unwrap().to_string();
        let (a, b) = (out("a"), out("b"));
        let o = doie(&sweep_args(&["--out", &a, "--jobs", "2"]))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut sweep = doie(&sweep_args(&["--out", &b, "--jobs", "1"]))
            .spawn()
            .unwrap();
        let seed0 = root.path().join("b/pointmaze/doie/seed0");
        wait_rows(&mut sweep, &seed0, 4);
        signal(&sweep, libc::SIGKILL);
        sweep.wait().unwrap();
        // Its run must not go on unseen: it stops (with a checkpoint) by itself.
        let t = Instant::now();
        while !processes_mentioning(&b).is_empty() {
            assert!(t.elapsed() < Duration::from_secs(300), "the run went on");
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            !seed0.join("summary.json").exists(),
            "the run went on after its sweep died"
        );
        assert!(seed0.join("checkpoint.bin").is_file());
        let o = doie(&sweep_args(&["--out", &b, "--jobs", "2"]))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("1 resume from their checkpoint"), "{err}");
        for seed in ["seed0", "seed1"] {
            let x = root.path().join("a/pointmaze/doie").join(seed);
            let y = root.path().join("b/pointmaze/doie").join(seed);
            assert_same_run_14(&x, &y);
        }
    }
}

#[test]
fn a_run_extended_to_more_episodes_equals_the_longer_run() {
    let root = tempfile::tempdir().unwrap();
    let seven = settings("pointmaze", "doie", None, &[]);
    let ten = settings("pointmaze", "doie", None, &["run.episodes=10"]);
    let (long, _) = train_run(ten, &root.path().join("long"), false, &mut NullSink).unwrap();
    let same_files = |dir: &Path, what: &str| {
        assert_eq!(untimed_metrics(dir).len(), 11, "{what}: header and 10 rows");
        assert_eq!(
            untimed_metrics(dir),
            untimed_metrics(&long),
            "{what}: metrics.csv"
        );
        let files = [
            "config.toml",
            "checkpoint.bin",
            "visited.csv",
            "covering_set.csv",
            "knownness.json",
        ];
        assert_same_bytes(dir, &long, &files, what);
    };
    // A finished 7-episode run, extended to 10.
    let (dir, _) = train_run(
        seven.clone(),
        &root.path().join("ext"),
        false,
        &mut NullSink,
    )
    .unwrap();
    let old_config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let old_summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    for n in [0, 7] {
        let e = extend_run(&dir, n, &mut NullSink).unwrap_err().to_string();
        assert!(
            e.contains("7 episodes done; --episodes must be more"),
            "{e}"
        );
    }
    let e = resume_run(&dir, &mut NullSink).unwrap_err().to_string();
    assert!(e.contains("give --episodes N to extend it"), "{e}");
    extend_run(&dir, 10, &mut NullSink).unwrap();
    // The old config and summary kept beside the new ones.
    assert_eq!(
        std::fs::read_to_string(dir.join("config.episodes-7.toml")).unwrap(),
        old_config
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("summary.episodes-7.json")).unwrap(),
        old_summary
    );
    same_files(&dir, "finished, then extended");

    // An interrupted run (crash after row 5, checkpoint of 4 on disk): extending may
    // not shorten it, and to 10 it ends as the longer run.
    let err = train_run(
        seven.clone(),
        &root.path().join("cut"),
        false,
        &mut CrashAt(5),
    )
    .unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    let cut = PathBuf::from(dir.to_str().unwrap().replacen("/ext/", "/cut/", 1));
    let e = extend_run(&cut, 5, &mut NullSink).unwrap_err().to_string();
    assert!(e.contains("below the run's own 7 episodes"), "{e}");
    extend_run(&cut, 10, &mut NullSink).unwrap();
    assert!(
        !cut.join("summary.episodes-4.json").exists(),
        "no summary to keep"
    );
    assert_eq!(
        std::fs::read_to_string(cut.join("config.episodes-7.toml")).unwrap(),
        old_config
    );
    same_files(&cut, "interrupted, then extended");

    // An extension stopped while setting up, after the new config and before the
    // checkpoint: a plain resume names the way on, and it ends as the longer run.
    let (half, _) = train_run(seven, &root.path().join("half"), false, &mut NullSink).unwrap();
    std::fs::rename(
        half.join("summary.json"),
        half.join("summary.episodes-7.json"),
    )
    .unwrap();
    std::fs::write(
        half.join("config.toml"),
        std::fs::read_to_string(long.join("config.toml")).unwrap(),
    )
    .unwrap();
    let e = resume_run(&half, &mut NullSink).unwrap_err().to_string();
    let command = format!("doie train --resume {} --episodes 10", half.display());
    assert!(e.contains(&command), "{e}");
    extend_run(&half, 10, &mut NullSink).unwrap();
    assert!(
        !half.join("config.episodes-10.toml").exists(),
        "the new config copied aside"
    );
    same_files(&half, "stopped extension, then extended");
}

#[test]
fn a_damaged_or_short_visited_csv_is_refused_by_name_and_left_as_it_is() {
    let root = tempfile::tempdir().unwrap();
    let s = settings("pointmaze", "doie", None, &[]);
    let (whole, _) = train_run(s.clone(), &root.path().join("a"), false, &mut NullSink).unwrap();
    // Crash after row 5: the checkpoint counts 4 episodes.
    let err = train_run(s, &root.path().join("b"), false, &mut CrashAt(5)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    let dir = root.path().join("b/pointmaze/doie/seed0");
    let visited = dir.join("visited.csv");
    let good = std::fs::read_to_string(&visited).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    // metrics.csv holds the crashed episode 5's row beyond the checkpoint.
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 1 + 5);
    // A line of episode 2, well before the checkpoint's last row.
    let at = lines.iter().position(|l| l.starts_with("2,")).unwrap() + 3;
    let refuse = |text: &str, want: &[&str]| {
        std::fs::write(&visited, text).unwrap();
        let e = resume_run(&dir, &mut NullSink).unwrap_err().to_string();
        for w in want {
            assert!(e.contains(w), "wanted '{w}' in: {e}");
        }
        assert_eq!(
            std::fs::read_to_string(&visited).unwrap(),
            text,
            "a refused visited.csv is not cut"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("metrics.csv")).unwrap(),
            metrics,
            "a refused resume cuts no file"
        );
    };
    let with_line = |line: &str| {
        let mut v = lines.clone();
        v[at] = line;
        v.iter().map(|l| format!("{l}\n")).collect::<String>()
    };
    let number = format!("line {}", at + 1);
    refuse(
        &with_line("2,3,abc,0.5"),
        &["visited.csv", &number, "not a row"],
    );
    refuse(
        &with_line("2,3,0.1\0\0\0\0,0.5"),
        &["visited.csv", &number, "damaged"],
    );
    refuse(&with_line("2,3,0.1"), &["visited.csv", &number]);
    // Short: only episodes 1 and 2 of the checkpoint's 4.
    let short: String = lines
        .iter()
        .take_while(|l| !l.starts_with("3,"))
        .map(|l| format!("{l}\n"))
        .collect();
    refuse(
        &short,
        &["visited.csv", "episodes 1 to 2", "the checkpoint counts 4"],
    );
    // Whole again: it resumes to the uninterrupted run.
    std::fs::write(&visited, &good).unwrap();
    resume_run(&dir, &mut NullSink).unwrap();
    assert_same_run(&whole, &dir, "resumed after the refusals");
}

#[test]
fn an_extension_stopped_while_setting_up_is_finished_or_names_its_command() {
    let root = tempfile::tempdir().unwrap();
    let seven = settings("pointmaze", "doie", None, &[]);
    let ten = settings("pointmaze", "doie", None, &["run.episodes=10"]);
    let (long, _) = train_run(ten, &root.path().join("long"), false, &mut NullSink).unwrap();
    let files = [
        "config.toml",
        "checkpoint.bin",
        "visited.csv",
        "covering_set.csv",
        "knownness.json",
    ];
    // Stopped after the summary was set aside, before anything recorded the new
    // count (as a version without extension.toml leaves it), with a temporary file
    // of an atomic write: a plain resume must not finish the 7-episode run.
    let (dir, _) = train_run(
        seven.clone(),
        &root.path().join("old"),
        false,
        &mut NullSink,
    )
    .unwrap();
    std::fs::rename(
        dir.join("summary.json"),
        dir.join("summary.episodes-7.json"),
    )
    .unwrap();
    std::fs::write(dir.join("config.toml.tmp"), "half a config").unwrap();
    let e = resume_run(&dir, &mut NullSink).unwrap_err().to_string();
    assert!(
        e.contains(&format!(
            "doie train --resume {} --episodes N",
            dir.display()
        )) && e.contains("summary.episodes-7.json"),
        "{e}"
    );
    assert!(
        !dir.join("summary.json").exists(),
        "the short run not finished"
    );
    assert!(
        !dir.join("config.toml.tmp").exists(),
        "stale temporaries removed"
    );
    extend_run(&dir, 10, &mut NullSink).unwrap();
    assert_eq!(untimed_metrics(&dir), untimed_metrics(&long));
    assert_same_bytes(&dir, &long, &files, "named, then extended");

    // Stopped at the same step by this version, which records the count first: a
    // plain resume finishes the extension.
    let (dir, _) = train_run(seven, &root.path().join("new"), false, &mut NullSink).unwrap();
    std::fs::write(
        dir.join(doie::runs::EXTENSION_FILE),
        "[run]\nepisodes = 10\n",
    )
    .unwrap();
    std::fs::rename(
        dir.join("summary.json"),
        dir.join("summary.episodes-7.json"),
    )
    .unwrap();
    std::fs::write(dir.join("checkpoint.bin.tmp"), "half a checkpoint").unwrap();
    resume_run(&dir, &mut NullSink).unwrap();
    assert_eq!(untimed_metrics(&dir), untimed_metrics(&long));
    assert_same_bytes(&dir, &long, &files, "finished by a plain resume");
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") || n == doie::runs::EXTENSION_FILE)
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");

    // An extension under way (checkpoint under 10 episodes) whose config.toml was put
    // back to the 7-episode one: the command named must work when followed.
    let seven = settings("pointmaze", "doie", None, &[]);
    let err = train_run(seven, &root.path().join("back"), false, &mut CrashAt(5)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    let dir = root.path().join("back/pointmaze/doie/seed0");
    let err = extend_run(&dir, 10, &mut CrashAt(6)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    std::fs::copy(dir.join("config.episodes-7.toml"), dir.join("config.toml")).unwrap();
    let e = resume_run(&dir, &mut NullSink).unwrap_err().to_string();
    let command = format!("doie train --resume {} --episodes 10", dir.display());
    assert!(e.contains(&command), "{e}");
    extend_run(&dir, 10, &mut NullSink).unwrap();
    assert_eq!(untimed_metrics(&dir), untimed_metrics(&long));
    assert_same_bytes(&dir, &long, &files, "the named command followed");
}

/// A guard of the bound on `run.threads` (not a case of the old code): a config.toml
/// from a machine with more cores still resumes here, on every core, to the same run.
#[test]
fn a_run_from_a_machine_with_more_cores_resumes_on_this_ones() {
    let root = tempfile::tempdir().unwrap();
    let s = settings("pointmaze", "doie", None, &[]);
    let (whole, _) = train_run(s.clone(), &root.path().join("a"), false, &mut NullSink).unwrap();
    let err = train_run(s, &root.path().join("b"), false, &mut CrashAt(3)).unwrap_err();
    assert!(err.to_string().contains("simulated crash"), "{err}");
    let dir = root.path().join("b/pointmaze/doie/seed0");
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let many = 4 * std::thread::available_parallelism().map_or(1, |n| n.get()) + 1;
    let edited = config.replace("threads = 0", &format!("threads = {many}"));
    assert_ne!(edited, config);
    std::fs::write(dir.join("config.toml"), &edited).unwrap();
    resume_run(&dir, &mut NullSink).unwrap();
    std::fs::write(dir.join("config.toml"), &config).unwrap();
    assert_same_run(&whole, &dir, "resumed with more threads than allowed here");
}
