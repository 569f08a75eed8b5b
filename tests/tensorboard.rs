//! TensorBoard's own reader reads back every scalar a run wrote with
//! `run.tensorboard = true`: every metrics column (tag = its name without the unit), at
//! every episode (step), with the value of its `metrics.csv` cell as a 32-bit float;
//! empty cells have no scalar. A run extended with `train --resume` adds a second event
//! file and the folder reads back as one run of every episode. Turning the setting on
//! changes nothing else in the run folder.
//!
//! The reader is `tensorboard` from PyPI in the repository's `.venv` (`scripts/setup-mujoco`
//! installs it), or in the Python named by `DOIE_PYTHON`. Without it the test says so and
//! passes, unless `DOIE_REQUIRE_TENSORBOARD=1` (as in CI), which makes it fail.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Reads every event file of a folder with TensorBoard's EventAccumulator and prints
/// `{tag: [[step, value], ...]}` as JSON, and the number of event files.
const READER: &str = r#"
import glob, json, os, sys
from tensorboard.backend.event_processing import event_accumulator as ea
folder = sys.argv[1]
acc = ea.EventAccumulator(folder, size_guidance={ea.SCALARS: 0})
acc.Reload()
out = {t: [[e.step, e.value] for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}
files = len(glob.glob(os.path.join(folder, "events.out.tfevents.*")))
print(json.dumps({"files": files, "scalars": out}))
"#;

/// The Python to read with: `DOIE_PYTHON`, else the repository's `.venv`.
fn python() -> PathBuf {
    match std::env::var_os("DOIE_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"),
    }
}

/// Whether `py` can import tensorboard; when it cannot, fails under
/// `DOIE_REQUIRE_TENSORBOARD=1` and otherwise says why the test is skipped.
fn reader_available(py: &Path) -> bool {
    let ok = Command::new(py)
        .args([
            "-c",
            "import tensorboard.backend.event_processing.event_accumulator",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let why = format!(
            "{} cannot import tensorboard: run scripts/setup-mujoco (it installs tensorboard into .venv) or point DOIE_PYTHON at a Python with `pip install tensorboard`",
            py.display()
        );
        assert!(
            std::env::var("DOIE_REQUIRE_TENSORBOARD").as_deref() != Ok("1"),
            "DOIE_REQUIRE_TENSORBOARD=1: {why}"
        );
        eprintln!("tensorboard test skipped: {why}");
    }
    ok
}

fn doie(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_doie"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "doie {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A tiny PointMaze DOIE run of `episodes` into `out`, with `extra` settings.
fn train(out: &Path, episodes: usize, extra: &[&str]) -> PathBuf {
    let episodes = episodes.to_string();
    let mut args = vec![
        "train",
        "--task",
        "pointmaze",
        "--method",
        "doie",
        "--quiet",
        "--episodes",
        &episodes,
        "--out",
        out.to_str().unwrap(),
    ];
    for s in [
        "env.max_episode_steps=40",
        "run.updates_per_episode=4",
        "run.eval_episodes=1",
        "run.checkpoint_every=2",
        "agent.hidden=16",
        "replay.batch_size=64",
    ]
    .iter()
    .chain(extra)
    {
        args.extend(["--set", s]);
    }
    doie(&args);
    out.join("pointmaze/doie/seed0")
}

/// The scalars TensorBoard reads from `folder`, and its number of event files.
fn read_back(py: &Path, folder: &Path) -> (usize, BTreeMap<String, Vec<(i64, f32)>>) {
    let out = Command::new(py)
        .args(["-c", READER, folder.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the reader failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scalars = v["scalars"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(tag, pts)| {
            let pts = pts
                .as_array()
                .unwrap()
                .iter()
                .map(|p| (p[0].as_i64().unwrap(), p[1].as_f64().unwrap() as f32))
                .collect();
            (tag.clone(), pts)
        })
        .collect();
    (v["files"].as_u64().unwrap() as usize, scalars)
}

/// What `metrics.csv` says TensorBoard must hold: per tag (the column without its
/// unit), (episode, cell as f32) for every non-empty cell.
fn expected(run: &Path) -> BTreeMap<String, Vec<(i64, f32)>> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut want: BTreeMap<String, Vec<(i64, f32)>> = BTreeMap::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let episode: i64 = cells[0].parse().unwrap();
        for (h, c) in header.iter().zip(&cells) {
            if c.is_empty() {
                continue;
            }
            let tag = h.split('[').next().unwrap().to_string();
            want.entry(tag)
                .or_default()
                .push((episode, c.parse::<f64>().unwrap() as f32));
        }
    }
    want
}

#[test]
fn tensorboard_reads_back_every_scalar_of_every_column() {
    let py = python();
    if !reader_available(&py) {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    // With the evaluation agent, whose columns follow the explorer's, also after a resume.
    let run = train(
        &tmp.path().join("on"),
        4,
        &["run.tensorboard=true", "run.evaluation_agent=true"],
    );
    let tb = run.join("tensorboard");
    let (files, got) = read_back(&py, &tb);
    assert_eq!(files, 1);
    let want = expected(&run);
    // Every column has a tag, every tag is a column, and each holds every episode's value.
    assert!(
        want.len() >= 15 && want.contains_key("eval_return"),
        "{want:?}"
    );
    assert!(want.contains_key("covering_points"), "an explorer column");
    assert!(
        want.contains_key("eval_agent_q"),
        "the evaluation agent's column"
    );
    assert_eq!(got, want);
    // Episode 1 had no updates (40 steps, batches of 64): loss has no scalar there.
    let loss = &got["loss"];
    assert_eq!(loss.iter().map(|p| p.0).collect::<Vec<_>>(), [2, 3, 4]);

    // Extended to 6 episodes: a second file, and the folder reads as episodes 1 to 6.
    doie(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--episodes",
        "6",
        "--quiet",
    ]);
    let (files, got) = read_back(&py, &tb);
    assert_eq!(files, 2);
    let want = expected(&run);
    assert_eq!(want["episode"].len(), 6);
    assert_eq!(got, want);
}

#[test]
fn tensorboard_output_changes_nothing_else_in_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let off = train(&tmp.path().join("off"), 3, &[]);
    let on = train(&tmp.path().join("on"), 3, &["run.tensorboard=true"]);
    assert!(!off.join("tensorboard").exists(), "off by default");
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let mut on_names = names(&on);
    on_names.retain(|n| n != "tensorboard");
    assert_eq!(names(&off), on_names);
    for f in &on_names {
        let (a, b) = (
            std::fs::read(off.join(f)).unwrap(),
            std::fs::read(on.join(f)).unwrap(),
        );
        match f.as_str() {
            // Timings (the columns in seconds) differ between any two runs.
            "metrics.csv" => {
                let untimed = |t: &[u8]| -> Vec<Vec<String>> {
                    let text = String::from_utf8_lossy(t);
                    let rows: Vec<Vec<&str>> =
                        text.lines().map(|l| l.split(',').collect()).collect();
                    let keep: Vec<bool> = rows[0].iter().map(|h| !h.ends_with("[s]")).collect();
                    rows.iter()
                        .map(|r| {
                            r.iter()
                                .zip(&keep)
                                .filter(|(_, k)| **k)
                                .map(|(c, _)| c.to_string())
                                .collect()
                        })
                        .collect()
                };
                assert_eq!(untimed(&a), untimed(&b), "{f}");
            }
            "summary.json" => {}
            // The setting itself, and nothing else.
            "config.toml" => {
                let (a, b) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
                let diff: Vec<(&str, &str)> =
                    a.lines().zip(b.lines()).filter(|(x, y)| x != y).collect();
                assert_eq!(diff, [("tensorboard = false", "tensorboard = true")]);
            }
            _ => assert!(a == b, "{f} differs"),
        }
    }
}
