//! Sweeps: many (task, method, seed) runs, either as parallel local processes (each run
//! single-threaded, so `jobs` runs use `jobs` cores) or as a Slurm job array script.
//!
//! A sweep is a list of `doie train` command lines ([`plan`]); [`run_local`] runs them
//! with at most `jobs` at a time, and [`slurm_script`] writes them as an array job.

use std::path::Path;
use std::process::{Command, Stdio};

/// One planned run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Arguments after `doie` (starting with `train`).
    pub args: Vec<String>,
}

/// Parses a seed list: `3`, `0-4` (inclusive), or comma-separated mixes `0-2,7`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("seed list '{s}': '{part}' is not a seed or a range a-b (e.g. 0-4,7)");
        if let Some((a, b)) = part.split_once('-') {
            let a: u64 = a.trim().parse().map_err(|_| bad())?;
            let b: u64 = b.trim().parse().map_err(|_| bad())?;
            if b < a || b - a > 100_000 {
                return Err(bad());
            }
            out.extend(a..=b);
        } else {
            out.push(part.parse().map_err(|_| bad())?);
        }
    }
    if out.is_empty() {
        return Err(format!("seed list '{s}' is empty"));
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Plans the runs of every (task, method, seed) combination; `extra` is appended to
/// every command line (e.g. `--set`, `--episodes`, `--profile`).
pub fn plan(
    tasks: &[String],
    methods: &[String],
    seeds: &[u64],
    out: &Path,
    extra: &[String],
) -> Vec<PlannedRun> {
    let mut runs = Vec::new();
    for t in tasks {
        for m in methods {
            for &s in seeds {
                let mut args: Vec<String> = [
                    "train",
                    "--task",
                    t,
                    "--method",
                    m,
                    "--seed",
                    &s.to_string(),
                    "--out",
                ]
                .iter()
                .map(|x| x.to_string())
                .collect();
                args.push(out.display().to_string());
                args.push("--quiet".into());
                args.extend(extra.iter().cloned());
                runs.push(PlannedRun {
                    task: t.clone(),
                    method: m.clone(),
                    seed: s,
                    args,
                });
            }
        }
    }
    runs
}

/// Outcome of one local run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run.
    pub run: PlannedRun,
    /// Whether it exited successfully.
    pub ok: bool,
    /// Its stderr's last line (the error, when it failed).
    pub message: String,
}

/// Runs the planned runs as child processes of `exe`, at most `jobs` at a time;
/// `on_done` is called as each finishes.
pub fn run_local(
    exe: &Path,
    runs: &[PlannedRun],
    jobs: usize,
    mut on_done: impl FnMut(&RunOutcome, usize, usize),
) -> Vec<RunOutcome> {
    let jobs = jobs.max(1);
    let mut pending = runs.iter().cloned();
    let mut active: Vec<(PlannedRun, std::process::Child)> = Vec::new();
    let mut done = Vec::new();
    loop {
        while active.len() < jobs {
            let Some(r) = pending.next() else { break };
            match Command::new(exe)
                .args(&r.args)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
            {
                Ok(c) => active.push((r, c)),
                Err(e) => {
                    let o = RunOutcome {
                        run: r,
                        ok: false,
                        message: format!("could not start: {e}"),
                    };
                    on_done(&o, done.len() + 1, runs.len());
                    done.push(o);
                }
            }
        }
        if active.is_empty() {
            break;
        }
        let mut i = 0;
        let mut progressed = false;
        while i < active.len() {
            if let Ok(Some(_)) = active[i].1.try_wait() {
                let (r, c) = active.swap_remove(i);
                let out = c.wait_with_output();
                let (ok, message) = match out {
                    Ok(o) => {
                        let err = String::from_utf8_lossy(&o.stderr);
                        let last = err
                            .lines()
                            .rev()
                            .find(|l| !l.trim().is_empty())
                            .unwrap_or("");
                        (o.status.success(), last.to_string())
                    }
                    Err(e) => (false, e.to_string()),
                };
                let o = RunOutcome {
                    run: r,
                    ok,
                    message,
                };
                on_done(&o, done.len() + 1, runs.len());
                done.push(o);
                progressed = true;
            } else {
                i += 1;
            }
        }
        if !progressed {
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    }
    done
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// A Slurm job-array script running each planned run as one array task (1 CPU each).
pub fn slurm_script(exe: &Path, runs: &[PlannedRun], time: &str, mem: &str) -> String {
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str("# Written by `doie sweep --slurm`: one array task per (task, method, seed).\n");
    s.push_str(&format!(
        "#SBATCH --array=0-{}\n",
        runs.len().saturating_sub(1)
    ));
    s.push_str("#SBATCH --cpus-per-task=1\n");
    s.push_str(&format!("#SBATCH --time={time}\n#SBATCH --mem={mem}\n"));
    s.push_str(
        "#SBATCH --output=slurm-%A_%a.out\n\nset -euo pipefail\ncase \"$SLURM_ARRAY_TASK_ID\" in\n",
    );
    for (i, r) in runs.iter().enumerate() {
        let cmd: Vec<String> = std::iter::once(exe.display().to_string())
            .chain(r.args.iter().cloned())
            .map(|a| shell_quote(&a))
            .collect();
        s.push_str(&format!("  {i}) exec {} ;;\n", cmd.join(" ")));
    }
    s.push_str("  *) echo \"no run for array index $SLURM_ARRAY_TASK_ID\" >&2; exit 1 ;;\nesac\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_parse_and_reject_nonsense() {
        assert_eq!(parse_seeds("0-3").unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_seeds("5,1-2,5").unwrap(), vec![1, 2, 5]);
        assert!(parse_seeds("3-1").is_err());
        assert!(parse_seeds("a").unwrap_err().contains("'a'"));
        assert!(parse_seeds("").is_err());
    }

    #[test]
    fn plan_covers_every_combination_and_slurm_indexes_them() {
        let runs = plan(
            &["pointmaze".into()],
            &["doie".into(), "rbfdqn".into()],
            &[0, 1, 2],
            Path::new("out dir"),
            &["--set".into(), "explore.d0=0.3".into()],
        );
        assert_eq!(runs.len(), 6);
        assert_eq!(runs[4].method, "rbfdqn");
        assert_eq!(runs[4].seed, 1);
        assert!(runs[4]
            .args
            .ends_with(&["--set".into(), "explore.d0=0.3".into()]));
        let s = slurm_script(Path::new("/bin/doie"), &runs, "04:00:00", "4G");
        assert!(s.contains("#SBATCH --array=0-5"));
        assert!(s.contains(
            "  5) exec /bin/doie train --task pointmaze --method rbfdqn --seed 2 --out 'out dir'"
        ));
    }
}
