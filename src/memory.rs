//! How much memory this process may take: the tightest of the machine's memory, the
//! process's own limits (`RLIMIT_AS`, set by `ulimit -v`, and `RLIMIT_DATA`, less what
//! the process maps already) and its cgroup's (`memory.max` in cgroup v2,
//! `memory.limit_in_bytes` in v1, as Slurm's `--mem` and containers set). Used to
//! refuse sizes that cannot fit before anything is allocated.

/// A memory limit in bytes and what sets it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Bytes the process may still take.
    pub bytes: f64,
    /// What sets it, for messages ("this machine's memory", ...).
    pub what: &'static str,
}

/// Bytes a number of `kib` kibibytes makes.
const KIB: f64 = 1024.0;

/// A `Name:   N kB` field of a `/proc` status-like text, in bytes.
fn kib_field(text: &str, name: &str) -> Option<f64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: f64 = line[name.len()..].split_whitespace().next()?.parse().ok()?;
    Some(kib * KIB)
}

/// A cgroup limit file: a byte count, or None for "max" or an unlimited value.
fn cgroup_bytes(path: &str) -> Option<f64> {
    let text = std::fs::read_to_string(path).ok()?;
    let n: u64 = text.trim().parse().ok()?;
    // cgroup v1 writes "unlimited" as a huge page-aligned count.
    (n < 1 << 60).then_some(n as f64)
}

/// The cgroup limits of this process, v2 and v1, at its own cgroup and every parent.
fn cgroup_limit() -> Option<f64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let mut best: Option<f64> = None;
    for line in own.lines() {
        let mut parts = line.splitn(3, ':');
        let (id, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let (root, file) = if id == "0" && controllers.is_empty() {
            ("/sys/fs/cgroup", "memory.max")
        } else if controllers.split(',').any(|c| c == "memory") {
            ("/sys/fs/cgroup/memory", "memory.limit_in_bytes")
        } else {
            continue;
        };
        let mut dir = std::path::PathBuf::from(path.trim_start_matches('/'));
        loop {
            let p = std::path::Path::new(root).join(&dir).join(file);
            if let Some(b) = cgroup_bytes(&p.to_string_lossy()) {
                best = Some(best.map_or(b, |x: f64| x.min(b)));
            }
            if !dir.pop() {
                break;
            }
        }
    }
    best
}

/// The soft address-space and data limits in bytes, None where unlimited (Linux).
#[cfg(target_os = "linux")]
fn rlimits() -> (Option<f64>, Option<f64>) {
    let soft = |r: &libc::rlimit, ok: bool| {
        (ok && r.rlim_cur != libc::RLIM_INFINITY).then_some(r.rlim_cur as f64)
    };
    let mut space = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    let mut data = space;
    // SAFETY: getrlimit(2) writes one rlimit struct we own.
    let ok_space = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut space) } == 0;
    // SAFETY: as above.
    let ok_data = unsafe { libc::getrlimit(libc::RLIMIT_DATA, &mut data) } == 0;
    (soft(&space, ok_space), soft(&data, ok_data))
}

/// The tightest memory limit of this process, or None when none is known (off Linux).
pub fn limit() -> Option<Limit> {
    let mut best: Option<Limit> = None;
    let mut consider = |bytes: Option<f64>, what: &'static str| {
        if let Some(b) = bytes {
            if best.is_none_or(|l| b < l.bytes) {
                best = Some(Limit {
                    bytes: b.max(0.0),
                    what,
                });
            }
        }
    };
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    consider(kib_field(&meminfo, "MemTotal:"), "this machine's memory");
    #[cfg(target_os = "linux")]
    {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let mapped = kib_field(&status, "VmSize:").unwrap_or(0.0);
        let data = kib_field(&status, "VmData:").unwrap_or(0.0);
        let (space, data_limit) = rlimits();
        consider(
            space.map(|l| l - mapped),
            "the process's address-space limit (ulimit -v) less what it maps",
        );
        consider(
            data_limit.map(|l| l - data),
            "the process's data limit (ulimit -d) less what it uses",
        );
        consider(cgroup_limit(), "its cgroup's memory limit");
    }
    best
}

/// GiB of `bytes`, for messages.
pub fn gib(bytes: f64) -> f64 {
    bytes / 1073741824.0
}

/// `bytes` for a message: in MiB below a GiB, else in GiB.
pub fn show(bytes: f64) -> String {
    if bytes < 1073741824.0 {
        format!("{:.0} MiB", bytes / 1048576.0)
    } else {
        format!("{:.1} GiB", gib(bytes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_is_positive_and_fields_parse() {
        assert_eq!(
            kib_field("MemTotal:  2048 kB\n", "MemTotal:"),
            Some(2048.0 * KIB)
        );
        assert_eq!(kib_field("Other: 1 kB\n", "MemTotal:"), None);
        #[cfg(target_os = "linux")]
        assert!(limit().is_some_and(|l| l.bytes > 0.0));
    }
}
