//! The evidence folder: `doie results add` keeps a finished run's light files where
//! `doie reproduce` would put them, `report` reads them as it reads the run, and the
//! committed `docs/results.md` is what `doie report` prints for the committed
//! `results/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn doie_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_doie"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run doie")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "doie failed: {}", text(&o.stderr));
    text(&o.stdout)
}

/// A finished 3-episode PointMaze DOIE run on tiny networks, under `root`.
fn tiny_run(root: &Path, seed: &str) -> PathBuf {
    let out = root.to_str().unwrap();
    ok(&doie_in(
        root.parent().unwrap(),
        &[
            "train",
            "--task",
            "pointmaze",
            "--method",
            "doie",
            "--seed",
            seed,
            "--episodes",
            "3",
            "--out",
            out,
            "--quiet",
            "--set",
            "agent.hidden=16",
            "--set",
            "replay.batch_size=8",
            "--set",
            "run.updates_per_episode=2",
            "--set",
            "run.eval_episodes=1",
        ],
    ));
    root.join("pointmaze/doie").join(format!("seed{seed}"))
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn add_keeps_the_light_files_and_every_kth_visited_state() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tiny_run(&tmp.path().join("runs"), "0");
    let results = tmp.path().join("results");
    let to = results.to_str().unwrap();
    let out = ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            run.to_str().unwrap(),
            "--to",
            to,
            "--visited-rows",
            "40",
        ],
    ));
    let kept = results.join("pointmaze/doie/seed0");
    assert!(out.contains("added"), "{out}");
    let mut names: Vec<String> = std::fs::read_dir(&kept)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "config.toml",
            "metrics.csv",
            "origin.json",
            "spec.json",
            "summary.json",
            "visited.csv"
        ]
    );
    for f in ["config.toml", "metrics.csv", "spec.json", "summary.json"] {
        assert_eq!(read(&kept.join(f)), read(&run.join(f)), "{f}");
    }
    // 3 episodes of 51 states (the start and 50 steps): 153 rows, every
    // ceil(153 / 40) = 4th kept, the first included.
    let full: Vec<String> = read(&run.join("visited.csv"))
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(full.len(), 154);
    let expect: Vec<&String> = std::iter::once(&full[0])
        .chain(full[1..].iter().step_by(4))
        .collect();
    let thin: Vec<String> = read(&kept.join("visited.csv"))
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(thin.iter().collect::<Vec<_>>(), expect);
    // The origin names the run's own commit and machine.
    let origin: serde_json::Value = serde_json::from_str(&read(&kept.join("origin.json"))).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&read(&run.join("summary.json"))).unwrap();
    assert_eq!(origin["commit"], summary["provenance"]["commit"]);
    assert_eq!(origin["machine"], summary["provenance"]["machine"]);
    assert_eq!(origin["recorded_by"], "run");
    assert_eq!(
        (
            origin["visited_every"].as_u64(),
            origin["visited_rows"].as_u64()
        ),
        (Some(4), Some(153))
    );
    // `report` reads the kept run as it reads the run itself.
    let report = |root: &Path| {
        ok(&doie_in(
            tmp.path(),
            &["report", "--runs", root.to_str().unwrap()],
        ))
    };
    assert_eq!(report(&results), report(&tmp.path().join("runs")));
    // A copy an interrupted add left half-written (a hidden folder) is not read.
    let left = results.join("pointmaze/doie/.seed0.adding-1");
    std::fs::create_dir(&left).unwrap();
    for f in ["config.toml", "metrics.csv", "summary.json"] {
        std::fs::copy(kept.join(f), left.join(f)).unwrap();
    }
    assert_eq!(report(&results), report(&tmp.path().join("runs")));
    std::fs::remove_dir_all(&left).unwrap();

    // Adding it again changes nothing; other files are refused unless --replace.
    let again = ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            run.to_str().unwrap(),
            "--to",
            to,
            "--visited-rows",
            "40",
        ],
    ));
    assert!(again.contains("already kept"), "{again}");
    let o = doie_in(
        tmp.path(),
        &["results", "add", run.to_str().unwrap(), "--to", to],
    );
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--replace"), "{}", text(&o.stderr));
    assert_eq!(read(&kept.join("visited.csv")), thin.join("\n") + "\n");
    let o = ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            run.to_str().unwrap(),
            "--to",
            to,
            "--replace",
        ],
    ));
    assert!(o.contains("replaced"), "{o}");
    assert_eq!(
        read(&kept.join("visited.csv")),
        read(&run.join("visited.csv"))
    );
}

#[test]
fn add_refuses_unfinished_runs_foreign_layouts_and_unknown_commits() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tiny_run(&tmp.path().join("runs"), "1");
    let to = tmp.path().join("results");
    let to = to.to_str().unwrap();
    let fails = |dir: &Path, extra: &[&str], says: &str| {
        let mut a = vec!["results", "add", dir.to_str().unwrap(), "--to", to];
        a.extend_from_slice(extra);
        let o = doie_in(tmp.path(), &a);
        assert!(!o.status.success(), "accepted {}", dir.display());
        assert!(text(&o.stderr).contains(says), "{}", text(&o.stderr));
    };
    // A folder whose path does not say its task, method and seed.
    let odd = tmp.path().join("odd/place");
    std::fs::create_dir_all(&odd).unwrap();
    for f in ["config.toml", "metrics.csv", "spec.json", "summary.json"] {
        std::fs::copy(run.join(f), odd.join(f)).unwrap();
    }
    fails(&odd, &[], "not laid out as <root>/<task>/<method>/seed<N>");
    // A summary without provenance (an older run) needs --commit; with it, it is kept.
    let s = read(&run.join("summary.json"));
    let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
    v.as_object_mut().unwrap().remove("provenance");
    std::fs::write(run.join("summary.json"), v.to_string()).unwrap();
    fails(&run, &[], "give --commit HASH");
    ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            run.to_str().unwrap(),
            "--to",
            to,
            "--commit",
            "abc123",
        ],
    ));
    let origin = read(&tmp.path().join("results/pointmaze/doie/seed1/origin.json"));
    assert!(
        origin.contains("\"commit\": \"abc123\"")
            && origin.contains("\"recorded_by\": \"add\"")
            && origin.contains("\"machine\": \"unknown\""),
        "{origin}"
    );
    // A binary built outside git records "unknown": as good as no record; an empty
    // --commit is none either.
    v["provenance"] = serde_json::json!({"version": "0.1.0", "commit": "unknown", "machine": "m"});
    std::fs::write(run.join("summary.json"), v.to_string()).unwrap();
    let to2 = tmp.path().join("results2");
    let to2 = to2.to_str().unwrap();
    for extra in [&[][..], &["--commit", ""][..]] {
        let mut a = vec!["results", "add", run.to_str().unwrap(), "--to", to2];
        a.extend_from_slice(extra);
        let o = doie_in(tmp.path(), &a);
        assert!(
            !o.status.success() && text(&o.stderr).contains("give --commit HASH"),
            "{}",
            text(&o.stderr)
        );
    }
    ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            run.to_str().unwrap(),
            "--to",
            to2,
            "--commit",
            "def456",
            "--machine",
            "Box, 8 cores",
        ],
    ));
    let origin = read(&tmp.path().join("results2/pointmaze/doie/seed1/origin.json"));
    assert!(
        origin.contains("\"machine\": \"Box, 8 cores\"") && origin.contains("def456"),
        "{origin}"
    );
    v.as_object_mut().unwrap().remove("provenance");
    // A run still going (no summary) is refused, and nothing is written for it.
    let fig5 = tmp.path().join("rep/fig5/eps-0.01/pointmaze/doie/seed1");
    std::fs::create_dir_all(&fig5).unwrap();
    for f in ["config.toml", "metrics.csv", "spec.json"] {
        std::fs::copy(run.join(f), fig5.join(f)).unwrap();
    }
    fails(&fig5, &[], "has not finished");
    assert!(!tmp.path().join("results/fig5").exists());
    // Figure 5's radii keep their folder.
    std::fs::write(fig5.join("summary.json"), v.to_string()).unwrap();
    ok(&doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            fig5.to_str().unwrap(),
            "--to",
            to,
            "--commit",
            "abc123",
        ],
    ));
    assert!(tmp
        .path()
        .join("results/fig5/eps-0.01/pointmaze/doie/seed1/metrics.csv")
        .is_file());
    // Every run given is tried: one refused does not stop the others, and is named.
    let to3 = tmp.path().join("results3");
    let o = doie_in(
        tmp.path(),
        &[
            "results",
            "add",
            odd.to_str().unwrap(),
            fig5.to_str().unwrap(),
            "--to",
            to3.to_str().unwrap(),
            "--commit",
            "abc123",
        ],
    );
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("1 of 2 runs were not added"),
        "{}",
        text(&o.stderr)
    );
    assert!(to3
        .join("fig5/eps-0.01/pointmaze/doie/seed1/metrics.csv")
        .is_file());
}

/// The committed page holds exactly what `doie report` prints for the committed
/// `results/` (so the README's numbers are the runs'), and `results page --check`
/// agrees.
#[test]
fn the_committed_results_page_is_what_report_prints() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = read(&repo.join("docs/results.md"));
    let table = ok(&doie_in(
        repo,
        &[
            "report", "--runs", "results", "--column", "coverage", "--every", "200",
        ],
    ));
    let claims = ok(&doie_in(repo, &["report", "--runs", "results", "--claims"]));
    assert!(
        page.contains(&table),
        "docs/results.md lacks the report's table:\n{table}"
    );
    assert!(
        page.contains(&claims),
        "docs/results.md lacks the claims table:\n{claims}"
    );
    ok(&doie_in(repo, &["results", "page", "--check"]));
    // Every kept run says where it came from.
    let mut stack = vec![repo.join("results")];
    let mut runs = 0;
    while let Some(d) = stack.pop() {
        if d.join("metrics.csv").is_file() {
            runs += 1;
            let o: serde_json::Value = serde_json::from_str(&read(&d.join("origin.json"))).unwrap();
            assert!(
                o["commit"].as_str().is_some_and(|c| !c.is_empty()),
                "{}",
                d.display()
            );
            assert!(!d.join("checkpoint.bin").exists(), "{}", d.display());
            continue;
        }
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    assert!(runs > 0, "no runs under results/");
}
