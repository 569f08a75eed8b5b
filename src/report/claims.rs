//! `doie report --claims`: each claim of the paper's results next to our number over
//! seeds, from whatever runs exist under a root (figure 5's radii under
//! `root/fig5/eps-<e>/`), with the budget they ran (episodes, seeds). A claim without
//! runs says which runs it needs (`doie reproduce claims` makes them).
//!
//! "Solved" is a run whose greedy evaluation reached the goal at least once; "early"
//! learning on the control suite is the mean evaluation return over the first third of
//! the episodes.

use std::fmt::Write as _;
use std::path::Path;

use super::{curve, group, mean_sd, summarise, GroupSummary, MeanSd};
use crate::runs::RunData;

/// Figure 5's episode of exploration.
pub const FIG5_EPISODE: usize = 500;

/// Figure 5's numbers for one filter radius: exploration (visited cells) at
/// [`FIG5_EPISODE`] (or the last episode of shorter runs) and the knownness seconds per
/// update, over seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct RadiusPoint {
    /// The filter radius.
    pub epsilon: f64,
    /// Visited cells at the episode, over seeds.
    pub coverage: MeanSd,
    /// Mean knownness seconds per update, over seeds.
    pub knownness_seconds: MeanSd,
    /// The episode the coverage is read at.
    pub episode: usize,
}

/// Figure 5's points from `(epsilon, runs)` pairs, in the order given.
pub fn radius_points(by_eps: &[(f64, Vec<RunData>)]) -> Vec<RadiusPoint> {
    by_eps
        .iter()
        .filter_map(|(eps, runs)| {
            let at = |r: &RunData| {
                let c = r.column("coverage")?;
                let i = c.len().min(FIG5_EPISODE).checked_sub(1)?;
                Some((c[i], i + 1))
            };
            let cov: Vec<(f64, usize)> = runs.iter().filter_map(at).collect();
            let secs: Vec<f64> = runs
                .iter()
                .filter_map(|r| {
                    let k = r.column("knownness_per_update")?;
                    let v: Vec<f64> = k
                        .into_iter()
                        .filter(|x| x.is_finite() && *x > 0.0)
                        .collect();
                    mean_sd(&v).map(|m| m.mean)
                })
                .collect();
            Some(RadiusPoint {
                epsilon: *eps,
                coverage: mean_sd(&cov.iter().map(|c| c.0).collect::<Vec<_>>())?,
                knownness_seconds: mean_sd(&secs)?,
                episode: cov.iter().map(|c| c.1).min()?,
            })
        })
        .collect()
}

/// One line of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// What the paper says.
    pub paper: String,
    /// Our number (or what is missing).
    pub ours: String,
    /// The runs it rests on: episodes and seeds.
    pub budget: String,
}

fn find<'a>(gs: &'a [GroupSummary], task: &str, method: &str) -> Option<&'a GroupSummary> {
    gs.iter().find(|g| g.task == task && g.method == method)
}

fn solved(g: &GroupSummary) -> String {
    format!("{}/{}", g.solved, g.seeds - g.unfinished)
}

fn first(g: &GroupSummary) -> Option<MeanSd> {
    mean_sd(
        &g.first_success
            .iter()
            .flatten()
            .map(|&e| e as f64)
            .collect::<Vec<_>>(),
    )
}

fn budget(gs: &[&GroupSummary]) -> String {
    let eps = gs.iter().map(|g| g.episodes).min().unwrap_or(0);
    let seeds = gs.iter().map(|g| g.seeds).min().unwrap_or(0);
    format!("{eps} episodes, {seeds} seeds")
}

fn missing(what: &str) -> Claim {
    Claim {
        paper: what.into(),
        ours: "no runs: `doie reproduce claims` makes them".into(),
        budget: "-".into(),
    }
}

/// The mean curve of `column` for (task, method), if there are runs.
fn mean_curve(runs: &[RunData], task: &str, method: &str, column: &str) -> Option<Vec<f64>> {
    let g = group(runs);
    let rs = g.get(&(task.to_string(), method.to_string()))?;
    let c = curve(rs, column);
    (!c.is_empty()).then(|| c.iter().map(|p| p.mean).collect())
}

/// The claims about PointMaze, figure 5, the control suite and MountainCar.
pub fn claims(runs: &[RunData], fig5: &[(f64, Vec<RunData>)]) -> Vec<Claim> {
    let gs = summarise(runs);
    let mut out = Vec::new();
    let maze: Vec<&GroupSummary> = gs
        .iter()
        .filter(|g| g.task == "pointmaze" && !g.method.starts_with("td3-"))
        .collect();

    // PointMaze: who solves it, and how soon.
    let paper = "PointMaze: only DOIE and OMEGA reach the goal within 2000 episodes";
    if maze.is_empty() {
        out.push(missing(paper));
    } else {
        let omega = find(&gs, "pointmaze", "omega");
        let solvers: Vec<&str> = maze
            .iter()
            .filter(|g| g.solved > 0)
            .map(|g| g.method.as_str())
            .collect();
        let verdict = match omega {
            None => NEEDS_OMEGA.to_string(),
            Some(_) => {
                let others: Vec<&str> = solvers
                    .iter()
                    .copied()
                    .filter(|m| *m != "doie" && *m != "omega")
                    .collect();
                let both = solvers.contains(&"doie") && solvers.contains(&"omega");
                format!(
                    "; {}",
                    match (both, others.is_empty()) {
                        (true, true) => "as the paper: DOIE and OMEGA only".to_string(),
                        (_, false) => format!("other methods solve it too: {}", others.join(", ")),
                        (false, true) => format!(
                            "not both: {}",
                            if solvers.is_empty() {
                                "none solves it".to_string()
                            } else {
                                solvers.join(", ")
                            }
                        ),
                    }
                )
            }
        };
        out.push(Claim {
            paper: paper.into(),
            ours: format!(
                "solved: {}{verdict}",
                maze.iter()
                    .map(|g| format!("{} {}", g.method, solved(g)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            budget: budget(&maze),
        });
        let doie_runs = find(&gs, "pointmaze", "doie");
        let doie = doie_runs.and_then(first);
        let others = maze
            .iter()
            .filter(|g| g.method != "doie")
            .filter_map(|g| first(g).map(|f| (g.method.clone(), f)))
            .min_by(|a, b| a.1.mean.total_cmp(&b.1.mean));
        // With OMEGA's runs, the paper's comparison: DOIE against OMEGA.
        let note = if omega.is_some() { "" } else { NEEDS_OMEGA };
        let omega_first = omega.and_then(first);
        out.push(Claim {
            paper: "PointMaze: DOIE first reaches the goal about 300 episodes before the next method (OMEGA)".into(),
            ours: match (doie_runs, doie, others) {
                (None, _, _) => "no DOIE runs".into(),
                (_, Some(d), Some((m, o))) => {
                    let vs_omega = match (omega, omega_first) {
                        (Some(_), Some(w)) if m != "omega" => format!("; OMEGA's at {w}, {:.0} episodes after DOIE's", w.mean - d.mean),
                        (Some(g), None) => format!("; OMEGA does not reach the goal ({} seeds)", g.seeds - g.unfinished),
                        _ => String::new(),
                    };
                    format!(
                        "DOIE's first success at episode {d}, {m}'s at {o}: {:.0} episodes earlier{vs_omega}{note}",
                        o.mean - d.mean
                    )
                }
                (_, Some(d), None) => format!(
                    "DOIE's first success at episode {d}; no other method reaches the goal{}{note}",
                    omega.map_or(String::new(), |g| format!(" (OMEGA in none of {} seeds)", g.seeds - g.unfinished))
                ),
                (_, None, _) => "DOIE does not reach the goal in these runs".into(),
            },
            budget: budget(&maze),
        });
        let cov = |m: &str| mean_curve(runs, "pointmaze", m, "coverage");
        let paper = "PointMaze: by episode 1000 DOIE has visited most of the maze; the best baseline needs about 2000 episodes for similar coverage";
        match cov("doie") {
            Some(d) if !d.is_empty() => {
                let at = d.len().min(1000);
                let target = d[at - 1];
                let best = maze
                    .iter()
                    .filter(|g| g.method != "doie")
                    .filter_map(|g| cov(&g.method).map(|c| (g.method.clone(), c)))
                    .max_by(|a, b| {
                        let end = |c: &Vec<f64>| c[c.len().min(at) - 1];
                        end(&a.1).total_cmp(&end(&b.1))
                    });
                let ours = match best {
                    Some((m, c)) => {
                        let reach = c.iter().position(|&v| v >= target).map(|i| i + 1);
                        format!(
                            "DOIE {:.0} cells ({:.0}% of 1600) at episode {at}; {m} {:.0} then, reaching DOIE's {:.0} {}",
                            target,
                            target / 16.0,
                            c[c.len().min(at) - 1],
                            target,
                            reach.map_or(format!("not within {} episodes", c.len()), |e| format!("at episode {e}"))
                        )
                    }
                    None => format!("DOIE {target:.0} cells at episode {at}; no baseline runs"),
                };
                out.push(Claim {
                    paper: paper.into(),
                    ours,
                    budget: budget(&maze),
                });
            }
            _ => out.push(missing(paper)),
        }
        out.push(near_goal(runs, &maze));
        let plain: Vec<&GroupSummary> = maze
            .iter()
            .copied()
            // `rbfdqn` is e-greedy's old name (folders of earlier versions).
            .filter(|g| matches!(g.method.as_str(), "random" | "e-greedy" | "rbfdqn"))
            .collect();
        let paper =
            "PointMaze: random and e-greedy exploration do not solve it within 5000 episodes";
        out.push(if plain.is_empty() {
            missing(paper)
        } else {
            Claim {
                paper: paper.into(),
                ours: plain
                    .iter()
                    .map(|g| format!("{} solved {}", g.method, solved(g)))
                    .collect::<Vec<_>>()
                    .join(", "),
                budget: budget(&plain),
            }
        });
    }

    // Figure 5: the filter radius trades speed for exploration.
    let paper = "Filter radius (figure 5): a larger epsilon makes knownness faster and exploration less thorough";
    let pts = radius_points(fig5);
    if pts.len() < 2 {
        out.push(missing(paper));
    } else {
        let slow = pts
            .iter()
            .map(|p| p.knownness_seconds.mean)
            .fold(0.0, f64::max);
        let ours = pts
            .iter()
            .map(|p| {
                format!(
                    "eps {}: {:.0} cells, {:.1}x",
                    p.epsilon,
                    p.coverage.mean,
                    slow / p.knownness_seconds.mean
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        let n = pts.iter().map(|p| p.coverage.n).min().unwrap_or(0);
        let ep = pts.iter().map(|p| p.episode).min().unwrap_or(0);
        out.push(Claim {
            paper: paper.into(),
            ours: format!("exploration at episode {ep} and knownness speed-up: {ours}"),
            budget: format!("{ep} episodes, {n} seeds"),
        });
    }

    // The control suite: early learning.
    let expected = [
        ("acrobot", "DOIE learns best early"),
        ("ball_in_cup", "DOIE learns best early"),
        ("hopper", "DOIE learns best early"),
        ("pendulum", "DOIE learns faster than all but RND"),
    ];
    for (task, says) in expected {
        let paper = format!("{task}: {says}");
        let ts: Vec<&GroupSummary> = gs
            .iter()
            .filter(|g| g.task == task && !g.method.starts_with("td3-"))
            .collect();
        let mut early: Vec<(String, f64)> = ts
            .iter()
            .filter_map(|g| {
                let c = mean_curve(runs, task, &g.method, "eval_return")?;
                let k = (c.len() / 3).max(1);
                let v: Vec<f64> = c[..k].iter().copied().filter(|x| x.is_finite()).collect();
                mean_sd(&v).map(|m| (g.method.clone(), m.mean))
            })
            .collect();
        if early.is_empty() {
            out.push(missing(&paper));
            continue;
        }
        early.sort_by(|a, b| b.1.total_cmp(&a.1));
        let rank = early.iter().position(|(m, _)| m == "doie");
        out.push(Claim {
            paper,
            ours: format!(
                "early mean return: {}{}",
                early
                    .iter()
                    .map(|(m, v)| format!("{m} {v:.1}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                rank.map_or(" (no DOIE runs)".to_string(), |r| format!(
                    "; DOIE ranks {} of {}",
                    r + 1,
                    early.len()
                ))
            ),
            budget: budget(&ts),
        });
    }

    out.push(competitive(&gs));
    out.push(td3_similar(runs, &gs));

    // MountainCar.
    let car: Vec<&GroupSummary> = gs.iter().filter(|g| g.task == "mountaincar").collect();
    let paper = "MountainCar (80 steps): value shaping learns faster than uniform optimism; anti-shaping slower but solves every run; reward shaping solves 3 of 10; OptBias and RBFDQN do not solve it";
    if car.is_empty() {
        out.push(missing(paper));
    } else {
        out.push(Claim {
            paper: paper.into(),
            ours: car
                .iter()
                .map(|g| {
                    let f = first(g).map_or("-".into(), |f| f.to_string());
                    format!("{} solved {}, first success {f}", g.method, solved(g))
                })
                .collect::<Vec<_>>()
                .join("; "),
            budget: budget(&car),
        });
    }
    out
}

/// What a claim that names OMEGA says without OMEGA's runs.
pub const NEEDS_OMEGA: &str =
    " (no OMEGA runs: compared without it; `doie reproduce fig2` makes them)";

/// Figure 4's episode: by then the paper's baselines have not explored near the goal.
pub const NEAR_GOAL_EPISODE: usize = 1000;
/// "Near the goal": within this distance of PointMaze's goal point (the goal's cell is
/// 1 x 1 around it).
pub const NEAR_GOAL: f64 = 1.0;

/// The closest a PointMaze run's visited states (those kept) came to the goal by
/// [`NEAR_GOAL_EPISODE`], or None without visited states.
pub fn closest_to_goal(run: &RunData) -> Option<f64> {
    let v = run.visited().ok()?;
    let g = crate::env::point_maze::GOAL;
    v.iter_rows()
        .filter(|r| r.len() >= 4 && r[0] <= NEAR_GOAL_EPISODE as f64)
        .map(|r| (r[2] - g[0]).hypot(r[3] - g[1]))
        .min_by(f64::total_cmp)
}

/// Figure 4's text: by episode 1000 DOIE has explored near the goal and no baseline has.
fn near_goal(runs: &[RunData], maze: &[&GroupSummary]) -> Claim {
    let paper = format!(
        "PointMaze: by episode {NEAR_GOAL_EPISODE} DOIE has explored the region of the goal and no baseline has (figure 4's text)"
    );
    let g = group(runs);
    let mut parts = Vec::new();
    let mut near_baselines = Vec::new();
    for m in maze {
        let Some(rs) = g.get(&(m.task.clone(), m.method.clone())) else {
            continue;
        };
        let d: Vec<f64> = rs.iter().filter_map(|r| closest_to_goal(r)).collect();
        if d.is_empty() {
            continue;
        }
        let near = d.iter().filter(|&&x| x <= NEAR_GOAL).count();
        let best = d.iter().copied().fold(f64::INFINITY, f64::min);
        parts.push(format!(
            "{} {best:.2} ({near}/{} seeds within {NEAR_GOAL})",
            m.method,
            d.len()
        ));
        if m.method != "doie" && near > 0 {
            near_baselines.push(m.method.clone());
        }
    }
    if parts.is_empty() {
        return missing(&paper);
    }
    let verdict = if near_baselines.is_empty() {
        "no baseline within".to_string()
    } else {
        format!("baselines within: {}", near_baselines.join(", "))
    };
    Claim {
        paper,
        ours: format!(
            "closest approach to the goal by episode {NEAR_GOAL_EPISODE} (visited states kept): {}; {verdict} {NEAR_GOAL}{}",
            parts.join(", "),
            if maze.iter().any(|m| m.method == "omega") { "" } else { NEEDS_OMEGA }
        ),
        budget: budget(maze),
    }
}

/// The control-suite tasks of figure 6.
const DMC: &[&str] = &["acrobot", "ball_in_cup", "hopper", "pendulum"];

/// "Competitive" on a task: DOIE's last-10% evaluation return, one standard deviation
/// up, reaches the best method's one standard deviation down.
fn competitive(gs: &[GroupSummary]) -> Claim {
    let paper = "Control suite: DOIE performs competitively on every domain";
    let mut parts = Vec::new();
    let (mut with_runs, mut ok_tasks) = (0, 0);
    for &task in DMC {
        let ts: Vec<&GroupSummary> = gs
            .iter()
            .filter(|g| g.task == task && !g.method.starts_with("td3-"))
            .collect();
        let best = ts
            .iter()
            .filter_map(|g| g.last10pct_return.map(|r| (g.method.as_str(), r)))
            .max_by(|a, b| a.1.mean.total_cmp(&b.1.mean));
        let doie = find(gs, task, "doie").and_then(|g| g.last10pct_return);
        match (doie, best) {
            (Some(d), Some((m, b))) => {
                let ok = d.mean + d.sd >= b.mean - b.sd;
                with_runs += 1;
                ok_tasks += usize::from(ok);
                parts.push(format!(
                    "{task}: doie {:.1} ± {:.1}, best {m} {:.1} ± {:.1}{}",
                    d.mean,
                    d.sd,
                    b.mean,
                    b.sd,
                    if ok { "" } else { " (not within)" }
                ));
            }
            _ => parts.push(format!("{task}: no DOIE runs")),
        }
    }
    if with_runs == 0 {
        return missing(paper);
    }
    let verdict = if ok_tasks == DMC.len() {
        "competitive on every domain".to_string()
    } else {
        format!(
            "competitive on {ok_tasks} of the {with_runs} domains with runs ({} without)",
            DMC.len() - with_runs
        )
    };
    let ts: Vec<&GroupSummary> = gs
        .iter()
        .filter(|g| DMC.contains(&g.task.as_str()) && !g.method.starts_with("td3-"))
        .collect();
    Claim {
        paper: paper.into(),
        ours: format!(
            "last-10% eval return (mean ± sd over seeds; competitive: DOIE + sd reaches best - sd): {}; {verdict}",
            parts.join("; "),
        ),
        budget: budget(&ts),
    }
}

/// The appendix's TD3 claim: the methods on TD3 Hopper rank as on RBFDQN Hopper, by
/// the early mean return (the first third of the episodes).
fn td3_similar(runs: &[RunData], gs: &[GroupSummary]) -> Claim {
    let paper = "Hopper with TD3 (figure 8): qualitatively similar results to RBFDQN";
    let early = |prefix: bool| -> Vec<(String, f64)> {
        let mut v: Vec<(String, f64)> = gs
            .iter()
            .filter(|g| g.task == "hopper" && g.method.starts_with("td3-") == prefix)
            .filter_map(|g| {
                let c = mean_curve(runs, "hopper", &g.method, "eval_return")?;
                let k = (c.len() / 3).max(1);
                let x: Vec<f64> = c[..k].iter().copied().filter(|x| x.is_finite()).collect();
                let name = g
                    .method
                    .strip_prefix("td3-")
                    .unwrap_or(&g.method)
                    .to_string();
                mean_sd(&x).map(|m| (name, m.mean))
            })
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    };
    let (td3, rbf) = (early(true), early(false));
    if td3.is_empty() {
        return Claim {
            ours: "no runs: `doie reproduce fig8` makes them".into(),
            ..missing(paper)
        };
    }
    let show = |v: &[(String, f64)]| {
        v.iter()
            .map(|(m, x)| format!("{m} {x:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rank = |v: &[(String, f64)]| v.iter().position(|(m, _)| m == "doie").map(|r| r + 1);
    let ours = format!(
        "early mean return, TD3: {}{}; RBFDQN: {}{}",
        show(&td3),
        rank(&td3).map_or(String::new(), |r| format!(" (DOIE {r} of {})", td3.len())),
        if rbf.is_empty() {
            "no runs".into()
        } else {
            show(&rbf)
        },
        rank(&rbf).map_or(String::new(), |r| format!(" (DOIE {r} of {})", rbf.len()))
    );
    let ts: Vec<&GroupSummary> = gs.iter().filter(|g| g.task == "hopper").collect();
    Claim {
        paper: paper.into(),
        ours,
        budget: budget(&ts),
    }
}

/// Figure 5's runs under `root/fig5/eps-<e>/`, by radius in increasing order, and the
/// folders skipped.
#[allow(clippy::type_complexity)]
pub fn fig5_runs(
    root: &Path,
) -> Result<(Vec<(f64, Vec<RunData>)>, Vec<crate::runs::RunDirError>), crate::runs::RunDirError> {
    let (mut fig5, mut skipped) = (Vec::new(), Vec::new());
    if let Ok(rd) = std::fs::read_dir(root.join("fig5")) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(eps) = name
                .strip_prefix("eps-")
                .and_then(|x| x.parse::<f64>().ok())
            {
                let l = crate::runs::load_all(&e.path())?;
                skipped.extend(l.skipped);
                fig5.push((eps, crate::runs::own_runs(&e.path(), l.runs)));
            }
        }
    }
    fig5.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok((fig5, skipped))
}

/// The claims table of the runs under `root` (and `root/fig5/eps-<e>/`), in Markdown.
pub fn claims_text(
    root: &Path,
) -> Result<(String, Vec<crate::runs::RunDirError>), super::ReportError> {
    let loaded = crate::runs::load_all(root)?;
    let mut skipped = loaded.skipped;
    // Figure 5's runs live in their own folders; the top level reads everything, so
    // leave them out of the other claims.
    let runs = crate::runs::own_runs(root, loaded.runs);
    let (fig5, more) = fig5_runs(root)?;
    skipped.extend(more);
    let mut out = String::from("| the paper | ours | runs |\n|---|---|---|\n");
    for c in claims(&runs, &fig5) {
        let _ = writeln!(out, "| {} | {} | {} |", c.paper, c.ours, c.budget);
    }
    Ok((out, skipped))
}
