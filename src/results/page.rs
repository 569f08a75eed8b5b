//! `docs/results.md`, rendered from the runs under a results root: which runs are kept
//! (with their commit and machine), how far each figure's plan is done, and the text
//! `doie report` prints for the root (the table with PointMaze's coverage every 200
//! episodes, and the claims table), verbatim, so a test can hold the page to it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::{origin, ResultsError};
use crate::choice::Choice as _;
use crate::experiment::reproduce::{Figure, Plan};
use crate::report::{claims::claims_text, report_text};
use crate::runs::load_nonempty;

/// The coverage column and its spacing in the page's report.
pub const COVERAGE_EVERY: usize = 200;

/// The figures whose plans the page counts.
const FIGURES: &[Figure] = &[Figure::F2, Figure::F5, Figure::F6, Figure::F7, Figure::F8];

/// The page for the runs under `root`, which is named `shown` in its commands.
pub fn page(root: &Path, shown: &str) -> Result<String, ResultsError> {
    let loaded = load_nonempty(root)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Results\n\n\
         The evidence runs kept under `{shown}/`: the light files of each run folder (config, \
         spec, metrics, summary, every k-th visited state) and an `origin.json` with the \
         commit and the machine that made it. `doie results add RUN_DIR...` copies finished \
         runs in; `doie results page` writes this page from them, and `tests/results.rs` \
         checks that its tables are what `doie report` prints for `{shown}/`. Do not edit \
         by hand.\n"
    );

    // The kept runs, by folder.
    out.push_str(
        "## Runs kept\n\n| folder | seeds | episodes | commit | machine |\n|---|---|---|---|---|\n",
    );
    let mut folders: BTreeMap<String, Vec<&crate::runs::RunData>> = BTreeMap::new();
    for r in &loaded.runs {
        let rel = r.path.strip_prefix(root).unwrap_or(&r.path);
        let folder = rel.parent().unwrap_or(rel).display().to_string();
        folders.entry(folder).or_default().push(r);
    }
    for (folder, runs) in &folders {
        let seeds: Vec<String> = runs.iter().map(|r| r.seed.to_string()).collect();
        let episodes = runs.iter().map(|r| r.rows.len()).min().unwrap_or(0);
        let mut commits: Vec<String> = Vec::new();
        let mut machines: Vec<String> = Vec::new();
        for r in runs {
            let (c, m) =
                origin(&r.path).map_or(("-".into(), "-".into()), |o| (o.commit, o.machine));
            if !commits.contains(&c) {
                commits.push(c);
            }
            if !machines.contains(&m) {
                machines.push(m);
            }
        }
        let _ = writeln!(
            out,
            "| `{folder}` | {} | {episodes} | {} | {} |",
            seeds.join(" "),
            commits.join(", "),
            machines.join("; ")
        );
    }

    // Each figure's plan at the paper's budgets: runs kept and runs still to make.
    out.push_str(
        "\n## The paper's budgets\n\nRuns of `doie reproduce <figure>` at scale 1 that are kept \
         with at least the plan's episodes (`doie reproduce <figure> --plan-only --out \
         results` prices the rest):\n\n| figure | runs planned | kept | still planned |\n|---|---|---|---|\n",
    );
    for &f in FIGURES {
        let plan = Plan::new(f, 1.0).expect("scale 1 is valid");
        let (total, kept) = plan.kept(root);
        let _ = writeln!(
            out,
            "| {} | {total} | {kept} | {} |",
            f.name(),
            total - kept
        );
    }

    let (table, _) = report_text(root, Some("coverage"), COVERAGE_EVERY)?;
    let _ = write!(
        out,
        "\n## Per task and method\n\n`doie report --runs {shown} --column coverage --every {COVERAGE_EVERY}`:\n\n{table}"
    );
    let (claims, _) = claims_text(root)?;
    let _ = write!(
        out,
        "\n## The paper's claims\n\n`doie report --runs {shown} --claims`:\n\n{claims}"
    );
    Ok(out)
}

/// Writes the page for `root` to `path`, or with `check` only compares (an error when
/// the file differs).
pub fn write_page(
    root: &Path,
    shown: &str,
    path: &Path,
    check: bool,
) -> Result<bool, ResultsError> {
    let text = page(root, shown)?;
    let old = std::fs::read_to_string(path).ok();
    if old.as_deref() == Some(text.as_str()) {
        return Ok(false);
    }
    if check {
        return Err(ResultsError::Stale(path.display().to_string()));
    }
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(super::io(d))?;
    }
    std::fs::write(path, text).map_err(super::io(path))?;
    Ok(true)
}
