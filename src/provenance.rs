//! Where a run was made: the commit of the binary (from the build script) and the
//! machine, recorded in each run's summary and in the evidence kept under `results/`.

use serde::{Deserialize, Serialize};

/// The code and the machine behind a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// The package version.
    pub version: String,
    /// The git commit the binary was built from ("-dirty" with uncommitted changes,
    /// "unknown" when built outside a git checkout).
    pub commit: String,
    /// The CPU model and the number of logical cores.
    pub machine: String,
}

impl Provenance {
    /// This binary on this machine.
    pub fn current() -> Provenance {
        Provenance {
            version: env!("CARGO_PKG_VERSION").to_string(),
            commit: env!("DOIE_COMMIT").to_string(),
            machine: machine(),
        }
    }
}

/// "CPU model, N cores" from `/proc/cpuinfo` (the architecture elsewhere).
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .filter(|m| !m.is_empty())
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    format!("{model}, {cores} cores")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_provenance_names_a_commit_and_a_machine() {
        let p = Provenance::current();
        // The commit is git's HEAD where the sources are a checkout, else "unknown".
        let head = std::process::Command::new("git")
            .args(["rev-parse", "--short=12", "HEAD"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
        match head {
            Some(h) => assert!(p.commit.starts_with(&h), "{} against HEAD {h}", p.commit),
            None => assert_eq!(p.commit, "unknown"),
        }
        assert!(p.machine.ends_with(" cores"), "{}", p.machine);
        let back: Provenance = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }
}
