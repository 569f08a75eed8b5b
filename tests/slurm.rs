//! Slurm for real: the script `doie sweep --slurm` writes, checked by bash and run
//! with a fake binary (its quoting of odd paths), then submitted to a one-node Slurm
//! cluster on localhost (`scripts/slurm-local`: Debian's slurm-wlm and munge) as a
//! two-task array: both runs finish; resubmitted, a finished run is skipped and one
//! whose summary is gone resumes from its checkpoint. Where Slurm cannot be installed
//! the cluster test says so and passes, unless `DOIE_REQUIRE_SLURM` is set (CI).
#![cfg(unix)]

use std::path::Path;
use std::process::Command;

fn doie() -> Command {
    Command::new(env!("CARGO_BIN_EXE_doie"))
}

const TINY: &[&str] = &[
    "--episodes",
    "2",
    "--set",
    "run.updates_per_episode=2",
    "--set",
    "agent.hidden=16",
    "--set",
    "replay.batch_size=16",
];

fn write_script(dir: &Path, out: &str, methods: &str) -> std::path::PathBuf {
    let script = dir.join("job.sbatch");
    let o = doie()
        .args([
            "sweep",
            "--task",
            "pointmaze",
            "--method",
            methods,
            "--seeds",
            "0",
        ])
        .args(TINY)
        .args(["--out", out, "--slurm"])
        .arg(&script)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let check = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "bash -n: {}",
        String::from_utf8_lossy(&check.stderr)
    );
    script
}

#[test]
fn the_script_has_no_machine_paths_and_quotes_odd_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let odd = "runs of \"mine\" $HOME `x` it's\\";
    let script = write_script(tmp.path(), odd, "doie");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(
        !text.contains(env!("CARGO_BIN_EXE_doie")),
        "the binary's path is in the script"
    );
    assert!(
        !text.contains(tmp.path().to_str().unwrap()),
        "a path of this machine is in it"
    );
    // A fake binary records its arguments; the array task runs it.
    let fake = tmp.path().join("fake-doie");
    std::fs::write(&fake, "#!/bin/sh\nprintf '%s\\n' \"$@\" > \"$ARGS_FILE\"\n").unwrap();
    Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
    let args_file = tmp.path().join("args.txt");
    let run = Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("DOIE", &fake)
        .env("ARGS_FILE", &args_file)
        .env_remove("OUT")
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let args: Vec<String> = std::fs::read_to_string(&args_file)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let out_at = args.iter().position(|a| a == "--out").unwrap();
    assert_eq!(
        args[out_at + 1],
        odd,
        "the output root reaches the run unchanged"
    );
    assert_eq!(args.last().unwrap(), "--force");
    // OUT in the environment chooses another root.
    let run = Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("DOIE", &fake)
        .env("ARGS_FILE", &args_file)
        .env("OUT", "/elsewhere")
        .output()
        .unwrap();
    assert!(run.status.success());
    let args = std::fs::read_to_string(&args_file).unwrap();
    assert!(args.contains("\n--out\n/elsewhere\n"), "{args}");
    // An index beyond the array fails.
    let run = Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "7")
        .output()
        .unwrap();
    assert!(!run.status.success());
}

/// Stops the local cluster when dropped.
struct Cluster<'a>(&'a Path);

impl Drop for Cluster<'_> {
    fn drop(&mut self) {
        let _ = Command::new(script_path()).arg("stop").arg(self.0).status();
    }
}

fn script_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-local")
}

fn sbatch(dir: &Path, script: &Path) -> String {
    let o = Command::new("timeout")
        .args(["300", "sbatch", "--wait"])
        .arg(script)
        .env("SLURM_CONF", dir.join("cluster/slurm.conf"))
        .env("DOIE", env!("CARGO_BIN_EXE_doie"))
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sbatch --wait: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn a_two_task_array_runs_on_a_local_slurm_cluster_and_resumes_when_resubmitted() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cluster = dir.join("cluster");
    let start = Command::new(script_path())
        .arg("start")
        .arg(&cluster)
        .output()
        .unwrap();
    if start.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&start.stderr);
        assert!(
            std::env::var_os("DOIE_REQUIRE_SLURM").is_none(),
            "Slurm is required (DOIE_REQUIRE_SLURM) but cannot be had: {why}"
        );
        eprintln!("slurm test SKIPPED: {why}");
        return;
    }
    let _stop = Cluster(&cluster);
    assert!(
        start.status.success(),
        "scripts/slurm-local start: {}",
        String::from_utf8_lossy(&start.stderr)
    );
    let script = write_script(dir, "out", "doie,e-greedy");
    let first = sbatch(dir, &script);
    assert!(first.contains("Submitted batch job"), "{first}");
    let run = |m: &str| dir.join("out/pointmaze").join(m).join("seed0");
    for m in ["doie", "e-greedy"] {
        assert!(run(m).join("summary.json").is_file(), "{m} did not finish");
    }
    // Resubmitted: doie is skipped; e-greedy, its summary removed, resumes from its
    // last checkpoint and writes the summary again.
    std::fs::remove_file(run("e-greedy").join("summary.json")).unwrap();
    sbatch(dir, &script);
    assert!(run("e-greedy").join("summary.json").is_file());
    let logs: String = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect();
    assert!(logs.contains("/pointmaze/doie/seed0 finished"), "{logs}");
    assert!(
        logs.contains("resuming pointmaze / e-greedy / seed 0"),
        "{logs}"
    );
    eprintln!("slurm logs:\n{logs}");
}
