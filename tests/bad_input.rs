//! Bad input as a careless user gives it: every case is a command line, and the error
//! must end the command cleanly (exit code 2, no panic) with a message naming what is
//! wrong. One line per case; the next bad input is one line to add.

use std::process::Command;

/// (arguments, a piece of the message that names the problem). `{dir}` is a fresh
/// temporary folder; `{bad}` a file of non-numbers there, `{empty}` an empty file,
/// `{toml}` a config file with an unknown key.
const CASES: &[(&str, &str)] = &[
    (
        "train --task nowhere --method doie",
        "\"nowhere\" is invalid: expected one of pointmaze",
    ),
    ("train --task pointmaze --method magic", "magic"),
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
        "train --task pointmaze --method doie --set explore.d0=0",
        "explore.d0",
    ),
    (
        "train --task pointmaze --method doie --set explore.d0=nan",
        "explore.d0",
    ),
    (
        "train --task pointmaze --method doie --set explore.epsilon=-1",
        "[0, 3.4e38]",
    ),
    (
        "train --task pointmaze --method doie --set explore.kernel=gauss",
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
        "did you mean 'explore.d0'",
    ),
    (
        "train --task pointmaze --method doie --set d0=1",
        "did you mean 'explore.d0'",
    ),
    (
        "train --task pointmaze --method doie --set bogus.key=1",
        "[explore]",
    ),
    (
        "train --task pointmaze --method doie --set explore.d0",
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
];

#[test]
fn every_bad_input_gets_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bad.csv"), "0.1,abc\n").unwrap();
    std::fs::write(d.join("empty.csv"), "").unwrap();
    std::fs::write(d.join("c.toml"), "[explore]\nd00 = 1\n").unwrap();
    let mut failures = Vec::new();
    for (args, want) in CASES {
        let line = args
            .replace("{dir}", d.to_str().unwrap())
            .replace("{bad}", d.join("bad.csv").to_str().unwrap())
            .replace("{empty}", d.join("empty.csv").to_str().unwrap())
            .replace("{toml}", d.join("c.toml").to_str().unwrap());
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
