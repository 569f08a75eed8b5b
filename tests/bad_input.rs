//! Bad input as a careless user gives it: every case is a command line, and the error
//! must end the command cleanly (exit code 2, no panic) with a message naming what is
//! wrong. One line per case; the next bad input is one line to add.

use std::process::Command;

/// (arguments, a piece of the message that names the problem). `{dir}` is a fresh
/// temporary folder; `{bad}` a file of non-numbers there, `{empty}` an empty file,
/// `{toml}` a config file with an unknown key, `{pts}` two good points, `{huge}` a
/// point beyond f32's range.
const CASES: &[(&str, &str)] = &[
    (
        "train --task nowhere --method doie",
        "\"nowhere\" is invalid: expected one of pointmaze",
    ),
    ("train --task pointmaze --method magic", "magic"),
    (
        "train --task pointmaze --method omega --set omega.relabel_real=0 --set omega.relabel_future=0 --set omega.relabel_desired=0 --set omega.relabel_achieved=0 --set omega.relabel_behavioural=0",
        "at least one share must be above 0",
    ),
    ("train --task pointmaze", "--method is required"),
    ("train --method doie", "--task is required"),
    (
        "train --task pointmaze --method doie --episodes 0",
        "run.episodes",
    ),
    (
        "train --task pointmaze --method doie --episodes -1",
        "'run.episodes' = -1 is invalid",
    ),
    (
        "train --task pointmaze --method doie --seed -3",
        "'run.seed' = -3 is invalid",
    ),
    (
        "sweep --task pointmaze --method doie --episodes -1",
        "'run.episodes' = -1 is invalid",
    ),
    (
        "train --task pointmaze --method doie --set explore.doie.d0=0",
        "explore.doie.d0",
    ),
    (
        "train --task pointmaze --method doie --set explore.doie.d0=nan",
        "explore.doie.d0",
    ),
    (
        "train --task pointmaze --method doie --set explore.doie.epsilon=-1",
        "[0, 3.4e38]",
    ),
    (
        "train --task pointmaze --method doie --set explore.doie.kernel=gauss",
        "polynomial",
    ),
    (
        "train --task pointmaze --method doie --set noise.kind=loud",
        "e_greedy, gaussian, greedy",
    ),
    (
        "train --task pointmaze --method doie --set agent.centroids=2.5",
        "integer",
    ),
    (
        "train --task pointmaze --method doie --set agent.tau=1.5",
        "[0, 1]",
    ),
    (
        "train --task pointmaze --method doie --set run.save_visited=yes",
        "true or false",
    ),
    (
        "train --task pointmaze --method doie --set explore.bound_scale=[1,2,3]",
        "state then",
    ),
    (
        "train --task pointmaze --method doie --set explore.bound_scale=1,2",
        "e.g. [0.1",
    ),
    (
        "train --task pointmaze --method doie --set explore.d00=1",
        "did you mean 'explore.doie.d0'",
    ),
    (
        "train --task pointmaze --method doie --set d0=1",
        "did you mean 'explore.doie.d0'",
    ),
    (
        "train --task pointmaze --method doie --set bogus.key=1",
        "[explore]",
    ),
    (
        "train --task pointmaze --method doie --set explore.doie.d0",
        "key=value",
    ),
    (
        "train --task pointmaze --method doie --set run.task=mountaincar",
        "--task",
    ),
    (
        "train --task pointmaze --method doie --set run.method=opt-bias",
        "--method",
    ),
    (
        "train --task pointmaze --method doie-shaped",
        "method 'doie-shaped'",
    ),
    (
        "train --task pointmaze --method reward-shaping",
        "method 'reward-shaping'",
    ),
    (
        "train --task pointmaze --method random --agent td3",
        "method 'random'",
    ),
    (
        "train --task pointmaze --method doie --agent sac",
        "rbfdqn, td3",
    ),
    (
        "train --task pointmaze --method doie --set replay.buffer_size=10",
        "never update",
    ),
    (
        "train --task pointmaze --method doie --set agent.hidden=100000",
        "agent.hidden",
    ),
    (
        "train --task pointmaze --method doie --set replay.buffer_size=1000000000000",
        "replay.buffer_size",
    ),
    (
        "train --task pointmaze --method doie --set env.settle_steps=5",
        "MuJoCo tasks only",
    ),
    (
        "train --task pointmaze --method doie --config {dir}/missing.toml",
        "missing.toml",
    ),
    (
        "train --task pointmaze --method doie --config {toml}",
        "explore.d00",
    ),
    (
        "train --task pointmaze --method doie --profile preprint",
        "paper, release",
    ),
    (
        "sweep --task pointmaze --method doie --seeds 3-1",
        "seed list",
    ),
    ("sweep --task pointmaze --method doie --jobs 0", "--jobs"),
    (
        "sweep --task pointmaze --method doie,magic --out {dir}",
        "magic",
    ),
    (
        "sweep --task pointmaze --method doie --slurm {dir}/s.sh --slurm-time 6h",
        "--slurm-time '6h'",
    ),
    (
        "sweep --task pointmaze --method doie --slurm {dir}/s.sh --slurm-mem 4GB",
        "--slurm-mem '4GB'",
    ),
    ("report --runs {dir}", "no run folders"),
    ("report --runs {dir} --every 0", "--every"),
    ("plot --runs {dir}/nothing", "nothing"),
    ("rollout --task pointmaze --actions {bad}", "not a number"),
    ("rollout --task pointmaze --actions {empty}", "no data rows"),
    (
        "rollout --task pointmaze --actions {bad} --set agent.hidden=3",
        "env.* settings only",
    ),
    (
        "knownness --points {bad} --queries {bad} --d0 1 --epsilon 0",
        "not a number",
    ),
    (
        "knownness --run {dir} --queries {bad} --kernel step",
        "cannot be combined with --run",
    ),
    (
        "knownness --points {empty} --queries {empty} --d0 -1 --epsilon 0",
        "no data rows",
    ),
    ("presets --method doie-shaped", "--task"),
    ("train --resume {dir}", "not a run folder (no config.toml)"),
    (
        "reproduce fig9 --plan-only",
        "unknown figure 'fig9'; allowed: fig2",
    ),
    (
        "reproduce fig2 --scale 0 --plan-only",
        "--scale 0 is out of range",
    ),
    ("reproduce fig2 --scale 1.5 --plan-only", "(0, 1]"),
    (
        "plot --runs {dir} --figure claims --out {dir}/f",
        "the claims table",
    ),
    ("plot --runs {dir} --caption x", "--figure"),
    (
        "plot --runs {dir} --smooth 0",
        "smoothing window (--smooth) is 0 episodes; it must be at least 1 (1: no smoothing)",
    ),
    (
        "plot --runs {dir} --figure fig3 --smooth 0 --out {dir}/f",
        "smoothing window (--smooth) is 0 episodes",
    ),
    (
        "train --resume {dir} --task pointmaze",
        "cannot be used with",
    ),
    (
        "train --resume {dir} --set run.seed=1",
        "cannot be used with",
    ),
    (
        "train --task pointmaze --method doie --set run.checkpoint_every=-2",
        "'run.checkpoint_every' = -2 is invalid",
    ),
    // Integers that drive time or threads have upper bounds. Each case adds a setting
    // refused by a later rule, so a version without the bound fails fast instead of
    // starting a run that does not end.
    (
        "train --task pointmaze --method doie --set env.max_episode_steps=1000000000000 --set replay.buffer_size=10",
        "'env.max_episode_steps' = 1000000000000 is invalid: expected an integer in [1, 1000000]",
    ),
    (
        "train --task pointmaze --method doie --set env.frame_skip=100000 --set replay.buffer_size=10",
        "'env.frame_skip' = 100000 is invalid: expected an integer in [1, 1000]",
    ),
    (
        "train --task pointmaze --method doie --set env.frame_skip=1000 --set env.max_episode_steps=10000 --set env.settle_steps=5",
        "more than 1000000: lower one of them",
    ),
    (
        "train --task pointmaze --method doie --set run.threads=100000 --set replay.buffer_size=10",
        "'run.threads' = 100000 is invalid: expected an integer in [0, 1024]",
    ),
    (
        "train --task pointmaze --method doie --set run.threads=1000 --set env.settle_steps=5",
        "at most 4 times this machine's",
    ),
    // Floating settings are checked in f32, the type they are used in (again with a
    // later rule's refusal, so an old version fails fast).
    (
        "train --task pointmaze --method doie --set explore.doie.d0=1e-50 --set env.settle_steps=5",
        "'explore.doie.d0' = 1e-50 is invalid: expected a number in (0, 3.4e38], and 0 or at least 1.2e-38 in magnitude: it is used as a 32-bit float",
    ),
    (
        "train --task pointmaze --method doie --set explore.q_max=1e300 --set env.settle_steps=5",
        "'explore.q_max' = 1e300 is invalid: expected a number in [-3.4e38, 3.4e38]",
    ),
    (
        "train --task pointmaze --method doie --set explore.q_max=-inf",
        "'explore.q_max' = -inf is invalid: expected a number in [-3.4e38, 3.4e38]",
    ),
    (
        "train --task pointmaze --method doie --set explore.alpha=1e300 --set env.settle_steps=5",
        "'explore.alpha' = 1e300 is invalid: expected a number in (0, 3.4e38]",
    ),
    (
        "train --task pointmaze --method opiq --set explore.opiq.cell=1e-45 --set env.settle_steps=5",
        "32-bit float",
    ),
    (
        "train --task pointmaze --method doie --set explore.bound_scale=1e-40 --set env.settle_steps=5",
        "each in [1.2e-38, 3.4e38]",
    ),
    (
        "knownness --points {pts} --queries {pts} --d0 1e-50 --epsilon 0",
        "--d0 = 1e-50 must be a number in [1.2e-38, 3.4e38]",
    ),
    (
        "knownness --points {pts} --queries {pts} --d0 1 --epsilon 1e-45",
        "--epsilon = 1e-45 must be 0 or a number in [1.2e-38, 3.4e38]",
    ),
    (
        "knownness --points {pts} --queries {pts} --d0 1 --epsilon 0 --scale 1e30,1",
        "distances in 32-bit floats would overflow",
    ),
    (
        "knownness --points {pts} --queries {huge} --d0 1 --epsilon 0",
        "1e39 is not finite in the 32-bit floats it is read into",
    ),
];

#[test]
fn every_bad_input_gets_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bad.csv"), "0.1,abc\n").unwrap();
    std::fs::write(d.join("empty.csv"), "").unwrap();
    std::fs::write(d.join("c.toml"), "[explore]\nd00 = 1\n").unwrap();
    std::fs::write(d.join("pts.csv"), "1,2\n3,4\n").unwrap();
    std::fs::write(d.join("huge.csv"), "1e39,2\n").unwrap();
    let mut failures = Vec::new();
    for (args, want) in CASES {
        let line = args
            .replace("{dir}", d.to_str().unwrap())
            .replace("{bad}", d.join("bad.csv").to_str().unwrap())
            .replace("{empty}", d.join("empty.csv").to_str().unwrap())
            .replace("{toml}", d.join("c.toml").to_str().unwrap())
            .replace("{pts}", d.join("pts.csv").to_str().unwrap())
            .replace("{huge}", d.join("huge.csv").to_str().unwrap());
        let o = Command::new(env!("CARGO_BIN_EXE_doie"))
            .args(line.split_whitespace())
            .arg("--quiet")
            .output()
            .unwrap();
        // `--quiet` exists on train only; elsewhere clap names it, which must not be
        // the error checked: retry without it.
        let o = if String::from_utf8_lossy(&o.stderr).contains("unexpected argument '--quiet'") {
            Command::new(env!("CARGO_BIN_EXE_doie"))
                .args(line.split_whitespace())
                .output()
                .unwrap()
        } else {
            o
        };
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(2) || !err.contains(want) || err.contains("panicked") {
            failures.push(format!(
                "{line}\n  exit {:?}, wanted '{want}' in: {err}",
                o.status.code()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
    assert!(
        !d.join("pointmaze").exists(),
        "no bad input left a run folder"
    );
}

/// A write end whose reader is gone (`doie ... 2>&1 | head` after head quit).
#[cfg(unix)]
fn broken_pipe() -> std::fs::File {
    use std::os::unix::io::FromRawFd;
    let mut fds = [0; 2];
    // SAFETY: pipe(2) fills two descriptors; the read end is closed at once and the
    // write end is owned by the returned File.
    unsafe {
        assert_eq!(libc::pipe(fds.as_mut_ptr()), 0);
        libc::close(fds[0]);
        std::fs::File::from_raw_fd(fds[1])
    }
}

#[cfg(unix)]
#[test]
fn a_closed_or_full_stderr_or_stdout_is_no_panic() {
    use std::process::Stdio;
    let full = || {
        Stdio::from(
            std::fs::File::options()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        )
    };
    let doie = |args: &[&str], out: Stdio, err: Stdio| {
        Command::new(env!("CARGO_BIN_EXE_doie"))
            .args(args)
            .stdout(out)
            .stderr(err)
            .status()
            .unwrap()
            .code()
    };
    let bad = ["train", "--task", "nowhere", "--method", "doie"];
    assert_eq!(doie(&bad, Stdio::null(), full()), Some(2), "full stderr");
    assert_eq!(
        doie(&bad, Stdio::null(), Stdio::from(broken_pipe())),
        Some(2),
        "closed stderr"
    );
    // Output to a reader that left is no failure.
    assert_eq!(
        doie(&["presets"], Stdio::from(broken_pipe()), Stdio::piped()),
        Some(0),
        "closed stdout"
    );
    // A run with nowhere to log still runs, and finishes.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let run = [
        "train",
        "--task",
        "pointmaze",
        "--method",
        "doie",
        "--episodes",
        "2",
        "--set",
        "run.updates_per_episode=2",
        "--out",
        out,
    ];
    for (i, err) in [full(), Stdio::from(broken_pipe())].into_iter().enumerate() {
        let _ = std::fs::remove_dir_all(dir.path().join("pointmaze"));
        assert_eq!(
            doie(&run, Stdio::from(broken_pipe()), err),
            Some(0),
            "run {i}"
        );
        let seed0 = dir.path().join("pointmaze/doie/seed0");
        assert!(seed0.join("summary.json").is_file(), "run {i} finished");
    }
}

#[test]
fn a_sweep_that_names_a_run_twice_runs_it_once_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("s.sh");
    let o = Command::new(env!("CARGO_BIN_EXE_doie"))
        .args([
            "sweep",
            "--task",
            "pointmaze",
            "--method",
            "doie,doie,e-greedy,rbfdqn",
        ])
        .args(["--seeds", "0-1", "--slurm"])
        .arg(&script)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("--method doie and doie name the same runs")
            && err.contains("--method e-greedy and rbfdqn name the same runs")
            && err.contains("(4 array tasks)"),
        "{err}"
    );
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-3"), "{text}");
}

/// Settings whose memory fits the machine but not a 2 GB address-space limit (`ulimit
/// -v`, as a cluster's memory limit) are refused by name before anything is
/// allocated or written, not aborted on.
#[cfg(target_os = "linux")]
#[test]
fn sizes_beyond_the_processs_memory_limit_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let cases = [
        (
            "rnd",
            "explore.predictor.hidden=20000",
            "explore.predictor.hidden",
        ),
        (
            "mpe",
            "explore.predictor.hidden=20000",
            "explore.predictor.hidden",
        ),
        ("doie", "replay.buffer_size=100000000", "replay.buffer_size"),
    ];
    for (method, set, want) in cases {
        let line = format!(
            "ulimit -v 2000000; exec {} train --task pointmaze --method {method} --set {set} --out {out} --quiet",
            env!("CARGO_BIN_EXE_doie")
        );
        let o = Command::new("sh").args(["-c", &line]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(2) && err.contains(want) && err.contains("ulimit -v"),
            "{method} {set}: exit {:?}: {err}",
            o.status.code()
        );
    }
    assert!(!dir.path().join("pointmaze").exists(), "no folder left");
}

#[test]
fn a_run_that_diverges_under_on_divergence_warn_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_doie"))
        .args([
            "train",
            "--task",
            "pointmaze",
            "--method",
            "doie",
            "--quiet",
        ])
        .args(["--episodes", "4", "--out"])
        .arg(dir.path())
        .args([
            "--set",
            "run.updates_per_episode=5",
            "--set",
            "replay.batch_size=16",
        ])
        .args(["--set", "agent.hidden=16", "--set", "agent.lr_value=1e30"])
        .args(["--set", "run.on_divergence=warn"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: training diverged at episode") && err.contains("went on"),
        "{err}"
    );
}

#[test]
fn a_reproduction_scale_whose_folder_name_cannot_exist_is_refused() {
    let o = Command::new(env!("CARGO_BIN_EXE_doie"))
        .args(["reproduce", "fig2", "--scale", "1e-300", "--plan-only"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("longer than a file name can be (255)"),
        "{err}"
    );
}

/// `doie knownness` over a million points under a 120 MB address-space limit: refused
/// by name before it runs out (the old code aborted allocating).
#[cfg(target_os = "linux")]
#[test]
fn knownness_beyond_the_processs_memory_limit_is_refused() {
    use std::fmt::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::with_capacity(28_000_000);
    for i in 0..1_000_000u64 {
        let x = |k: u64| ((i * 2654435761 + k * 40503) % 1_000_000) as f64 / 1e6;
        let _ = writeln!(text, "{:.6},{:.6},{:.6}", x(1), x(2), x(3));
    }
    let points = dir.path().join("p.csv");
    std::fs::write(&points, text).unwrap();
    let queries = dir.path().join("q.csv");
    std::fs::write(&queries, "0.5,0.5,0.5\n").unwrap();
    let line = format!(
        "ulimit -v 120000; exec {} knownness --points {} --queries {} --d0 1 --epsilon 0",
        env!("CARGO_BIN_EXE_doie"),
        points.display(),
        queries.display()
    );
    let o = Command::new("sh").args(["-c", &line]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("needs about") && err.contains("ulimit -v"),
        "exit {:?}: {err}",
        o.status.code()
    );
}
