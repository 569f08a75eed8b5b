//! Report and figures as library code, on small run folders written by hand: the
//! report's numbers against values worked out by hand, and every figure parsed as XML
//! with its plotted data checked against the metrics it was drawn from.

use std::path::{Path, PathBuf};

use doie::env::point_maze::PointMaze;
use doie::env::{Env, EnvSpec};
use doie::metrics::row::header;
use doie::metrics::summary::RunFacts;
use doie::metrics::Summary;
use doie::plot::{draw_all, PlotOptions};
use doie::report::{column_table, curve, markdown_table, summarise};
use doie::runs::{load_run, load_runs};

/// One episode's values: (eval_return, eval_success, coverage).
type Ep = (f64, f64, usize);

fn row_text(episode: usize, e: &Ep) -> String {
    // episode, env_steps, train_return, train_success, eval_return, eval_success,
    // exploration, coverage, mean_q, loss, one explorer column, four timings.
    format!(
        "{episode},{},0,0,{},{},{episode},{},,,{},0.5,0.25,0,0.125",
        50 * episode,
        e.0,
        e.1,
        e.2,
        episode * 3
    )
}

fn spec(task: &str) -> EnvSpec {
    let mut s = PointMaze::new().spec().clone();
    if task != "pointmaze" {
        s.name = task.into();
        s.goal_directed = false;
        s.floor_plan = None;
    }
    s
}

/// Writes a run folder by hand; a summary (from its own rows) when `wall` is given.
fn write_run(
    root: &Path,
    task: &str,
    method: &str,
    seed: u64,
    eps: &[Ep],
    wall: Option<f64>,
) -> PathBuf {
    let dir = root.join(task).join(method).join(format!("seed{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        format!("[run]\ntask = \"{task}\"\nmethod = \"{method}\"\nseed = {seed}\n"),
    )
    .unwrap();
    std::fs::write(
        dir.join("spec.json"),
        serde_json::to_string(&spec(task)).unwrap(),
    )
    .unwrap();
    let mut text = header(&["cover[points]".to_string()]).join(",") + "\n";
    for (i, e) in eps.iter().enumerate() {
        text += &(row_text(i + 1, e) + "\n");
    }
    std::fs::write(dir.join("metrics.csv"), text).unwrap();
    let v = "episode,step,obs_0,obs_1\n1,0,0,0\n1,1,4.5,2\n2,0,9.5,9.5\n1001,0,1,1\n";
    std::fs::write(dir.join("visited.csv"), v).unwrap();
    if let Some(wall) = wall {
        let rows = load_run(&dir).unwrap().rows;
        let facts = RunFacts {
            task: task.into(),
            method: method.into(),
            seed,
            coverage_cells: Some(1600),
            wall_seconds: wall,
            updates: 0,
            explorer: vec![],
            diverged_at: None,
            provenance: None,
        };
        let s = serde_json::to_string(&Summary::from_rows(facts, &rows)).unwrap();
        std::fs::write(dir.join("summary.json"), s).unwrap();
    }
    dir
}

/// Two DOIE seeds over 10 episodes, one plain seed, one unfinished plain seed, and a
/// pendulum run (no goal, no floor plan).
fn fixture(root: &Path) {
    // doie seed 0: returns 0 (episodes 1-5) then 1, success from episode 6,
    // coverage 10 per episode.
    let a: Vec<Ep> = (1..=10)
        .map(|e| {
            let ok = e >= 6;
            (f64::from(u8::from(ok)), f64::from(u8::from(ok)), 10 * e)
        })
        .collect();
    // doie seed 1: return e / 10 except 0.5 at the end, never a success, coverage 5 e.
    let b: Vec<Ep> = (1..=10)
        .map(|e| (if e == 10 { 0.5 } else { e as f64 / 10.0 }, 0.0, 5 * e))
        .collect();
    write_run(root, "pointmaze", "doie", 0, &a, Some(2.0));
    write_run(root, "pointmaze", "doie", 1, &b, Some(4.0));
    // rbfdqn seed 0: 20 episodes, return 2 throughout, success at episode 3 only.
    let c: Vec<Ep> = (1..=20)
        .map(|e| (2.0, if e == 3 { 0.2 } else { 0.0 }, 1))
        .collect();
    write_run(root, "pointmaze", "rbfdqn", 0, &c, Some(1.0));
    // rbfdqn seed 1 stopped after 4 episodes (no summary).
    write_run(root, "pointmaze", "rbfdqn", 1, &c[..4], None);
    write_run(root, "pendulum", "doie", 0, &b, Some(3.0));
}

#[test]
fn report_numbers_match_hand_worked_values() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let runs = load_runs(tmp.path()).unwrap();
    assert_eq!(runs.len(), 5);
    let g = summarise(&runs);
    let doie = g
        .iter()
        .find(|g| g.task == "pointmaze" && g.method == "doie")
        .unwrap();
    assert_eq!((doie.seeds, doie.unfinished, doie.episodes), (2, 0, 10));
    assert_eq!(doie.solved, 1);
    assert_eq!(doie.first_success, vec![Some(6), None]);
    // Last 10% of 10 evaluated episodes is the last one: 1 and 0.5.
    let r = doie.last10pct_return.unwrap();
    assert_eq!((r.mean, r.sd, r.n), (0.75, 0.25, 2));
    let c = doie.final_coverage.unwrap();
    assert_eq!((c.mean, c.sd), (75.0, 25.0));
    let w = doie.wall_seconds.unwrap();
    assert_eq!((w.mean, w.sd), (3.0, 1.0));
    let plain = g
        .iter()
        .find(|g| g.task == "pointmaze" && g.method == "rbfdqn")
        .unwrap();
    assert_eq!((plain.seeds, plain.unfinished, plain.episodes), (2, 1, 4));
    assert_eq!(plain.solved, 1);
    assert_eq!(plain.first_success, vec![Some(3), None]);
    // 20 episodes: the last 2 returns, both 2.
    assert_eq!(plain.last10pct_return.unwrap().mean, 2.0);
    let table = markdown_table(&g);
    assert!(
        table.contains(
            "| pointmaze | doie | 2 | 10 | 1/2 | 6 - | - - | 75.000 ± 25.000 | 0.750 ± 0.250 | 3.000 ± 1.000 |"
        ),
        "{table}"
    );
    assert!(
        table.contains("| pointmaze | rbfdqn | 2 (1 unfinished) | 4 | 1/2 | 3 - | - - |"),
        "{table}"
    );
    // Curves: episode 1 of doie is (0 + 0.1) / 2 with sd 0.05; episode 10 (1 + 0.5) / 2.
    let pm: Vec<_> = runs
        .iter()
        .filter(|r| r.task == "pointmaze" && r.method == "doie")
        .collect();
    let cv = curve(&pm, "eval_return");
    assert_eq!(cv.len(), 10);
    assert!((cv[0].mean - 0.05).abs() < 1e-12 && (cv[0].sd - 0.05).abs() < 1e-12);
    assert_eq!((cv[9].mean, cv[9].sd, cv[9].n), (0.75, 0.25, 2));
    // The explorer column is reachable by name, with and without its unit.
    assert_eq!(curve(&pm, "cover")[1].mean, 6.0);
    assert_eq!(curve(&pm, "cover[points]")[1].mean, 6.0);
    let t = column_table(&runs, "eval_return", 5).unwrap();
    assert!(
        t.contains("- pointmaze / doie: 5: 0.250±0.250 (n=2), 10: 0.750±0.250 (n=2)"),
        "{t}"
    );
    let e = column_table(&runs, "nonsense", 5).unwrap_err().to_string();
    assert!(
        e.contains("nonsense") && e.contains("eval_return[reward]"),
        "{e}"
    );
}

fn svg(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

fn points(attr: &str) -> Vec<(f64, f64)> {
    attr.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

#[test]
fn figures_plot_the_runs_data() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let runs = load_runs(tmp.path()).unwrap();
    let out = tmp.path().join("figs");
    let opts = PlotOptions::new(out.clone(), 1);
    let written = draw_all(&runs, &opts).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for n in [
        "pointmaze_eval_return.svg",
        "pointmaze_eval_success.svg",
        "pointmaze_coverage.svg",
        "pointmaze_exploration.svg",
        "pendulum_eval_return.svg",
        "pointmaze_doie_seed0_visitation.svg",
        "pointmaze_rbfdqn_seed0_visitation.svg",
    ] {
        assert!(names.iter().any(|x| x == n), "{n} missing from {names:?}");
    }
    // The task without a goal or a floor plan gets neither success nor coverage curves.
    assert!(!names.iter().any(|x| x.starts_with("pendulum_eval_success")));
    assert!(!names.iter().any(|x| x.starts_with("pendulum_coverage")));
    assert!(!names
        .iter()
        .any(|x| x.starts_with("pendulum_doie_seed0_visitation")));

    // The return chart: one polyline per method, one vertex per episode, the vertices an
    // affine image of the mean over seeds, the band the image of mean +- sd.
    let text = svg(&out.join("pointmaze_eval_return.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let lines: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .collect();
    assert_eq!(lines.len(), 2);
    let labels: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .collect();
    assert!(
        labels.contains(&"doie (n=2)") && labels.contains(&"rbfdqn (n=2)"),
        "{labels:?}"
    );
    let doie_pts = points(lines[0].attribute("points").unwrap());
    assert_eq!(doie_pts.len(), 10);
    let means: Vec<f64> = (1..=10)
        .map(|e| {
            let a = if e >= 6 { 1.0 } else { 0.0 };
            let b = if e == 10 { 0.5 } else { e as f64 / 10.0 };
            (a + b) / 2.0
        })
        .collect();
    // Fit value -> pixel from episodes 1 and 6 and check every other vertex.
    let (m0, m1, y0, y1) = (means[0], means[5], doie_pts[0].1, doie_pts[5].1);
    let to_px = |v: f64| y0 + (v - m0) * (y1 - y0) / (m1 - m0);
    assert!(y1 < y0, "larger values are drawn higher");
    for (p, m) in doie_pts.iter().zip(&means) {
        assert!((p.1 - to_px(*m)).abs() < 0.2, "vertex {p:?} for mean {m}");
    }
    let dx = doie_pts[1].0 - doie_pts[0].0;
    for w in doie_pts.windows(2) {
        assert!(
            (w[1].0 - w[0].0 - dx).abs() < 0.15,
            "episodes evenly spaced"
        );
    }
    let band = doc
        .descendants()
        .find(|n| n.has_tag_name("polygon"))
        .unwrap();
    let bp = points(band.attribute("points").unwrap());
    assert_eq!(bp.len(), 20);
    // Episode 10: mean 0.75, sd 0.25 (upper edge first, lower edge reversed).
    assert!((bp[9].1 - to_px(1.0)).abs() < 0.2 && (bp[10].1 - to_px(0.5)).abs() < 0.2);

    // The success chart: rbfdqn's curve runs over the longest seed's 20 episodes.
    let text = svg(&out.join("pointmaze_eval_success.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let lines: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .collect();
    assert_eq!(points(lines[1].attribute("points").unwrap()).len(), 20);

    // The visitation map: the rows of the first 1000 episodes as circles at the maze's
    // scale (x, y in [-0.5, 9.5] onto 480 px from (40, 40)), and the maze's walls.
    let text = svg(&out.join("pointmaze_doie_seed0_visitation.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let circles: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .map(|n| {
            let f = |a| n.attribute(a).unwrap().parse::<f64>().unwrap();
            (f("cx"), f("cy"))
        })
        .collect();
    assert_eq!(circles, vec![(64.0, 496.0), (280.0, 400.0), (520.0, 40.0)]);
    let walls = doc.descendants().filter(|n| n.has_tag_name("line")).count();
    assert_eq!(walls, spec("pointmaze").floor_plan.unwrap().walls.len());
}

#[test]
fn a_broken_run_folder_is_skipped_with_its_reason_and_partial_lines_are_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    // A corrupt summary, and a run killed mid-line in both of its files.
    let bad = tmp.path().join("pointmaze/doie/seed1/summary.json");
    std::fs::write(&bad, "{ not json").unwrap();
    let cut = tmp.path().join("pointmaze/rbfdqn/seed1");
    let mut m = std::fs::read_to_string(cut.join("metrics.csv")).unwrap();
    m.push_str("5,250,0,0,2");
    std::fs::write(cut.join("metrics.csv"), m).unwrap();
    std::fs::write(
        cut.join("visited.csv"),
        "episode,step,obs_0,obs_1\n1,0,0,0\n1,1,0.",
    )
    .unwrap();
    let (text, skipped) = doie::report::report_text(tmp.path(), None, 5).unwrap();
    // The unreadable folder, and the row left out of the other, each said.
    let said: Vec<String> = skipped.iter().map(|e| e.to_string()).collect();
    assert_eq!(said.len(), 2, "{said:?}");
    assert!(
        said.iter().any(|e| e.contains("seed1/summary.json")),
        "{said:?}"
    );
    assert!(
        said.iter()
            .any(|e| e.contains("rbfdqn/seed1/metrics.csv: line 6 is left out")),
        "{said:?}"
    );
    assert!(text.contains("| pointmaze | doie | 1 | 10 |"), "{text}");
    let runs = doie::runs::load_all(tmp.path()).unwrap().runs;
    let r = runs
        .iter()
        .find(|r| r.method == "rbfdqn" && r.seed == 1)
        .unwrap();
    assert_eq!(r.rows.len(), 4, "the cut row is not a row");
    assert_eq!(r.visited().unwrap().rows(), 1);
    // Strict loading names the bad file too.
    let e = load_runs(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("summary.json"), "{e}");
}

// -----------------------------------------------------------------------------
// The paper's figures and the claims table.

use doie::choice::Choice as _;
use doie::metrics::MetricsRow;
use doie::plot::paper::{self, Figure};
use doie::report::claims::{claims, radius_points};
use doie::runs::RunData;

#[test]
fn claims_match_hand_worked_numbers() {
    let dir = tempfile::tempdir().unwrap();
    fixture(dir.path());
    let runs = load_runs(dir.path()).unwrap();
    let c = claims(&runs, &[]);
    let line = |start: &str| {
        c.iter()
            .find(|c| c.paper.starts_with(start))
            .unwrap_or_else(|| panic!("no claim starting {start}"))
            .clone()
    };
    // doie: seed 0 succeeds from episode 6, seed 1 never; rbfdqn: its finished seed at 3.
    let solved = line("PointMaze: only DOIE");
    assert_eq!(
        solved.ours,
        "solved: doie 1/2, rbfdqn 1/1 (no OMEGA runs: compared without it; `doie reproduce fig2` makes them)"
    );
    assert_eq!(solved.budget, "4 episodes, 2 seeds");
    let first = line("PointMaze: DOIE first reaches");
    assert!(
        first.ours.contains("episode 6")
            && first.ours.contains("rbfdqn's at 3")
            && first.ours.contains("-3 episodes earlier"),
        "{}",
        first.ours
    );
    // Coverage: doie's mean is 7.5 per episode, 75 at episode 10; rbfdqn stays at 1.
    let cov = line("PointMaze: by episode 1000");
    assert!(
        cov.ours
            .starts_with("DOIE 75 cells (5% of 1600) at episode 10; rbfdqn 1 then")
            && cov.ours.ends_with("not within 20 episodes"),
        "{}",
        cov.ours
    );
    // Pendulum: the first third (3 episodes) of returns 0.1, 0.2, 0.3.
    let pend = line("pendulum:");
    assert_eq!(pend.ours, "early mean return: doie 0.2; DOIE ranks 1 of 1");
    // No runs: said so.
    assert!(line("MountainCar").ours.contains("doie reproduce claims"));
    assert!(line("acrobot").ours.starts_with("no runs"));
    assert!(line("Filter radius").ours.starts_with("no runs"));
}

#[test]
fn claims_that_name_omega_compare_with_its_runs() {
    let dir = tempfile::tempdir().unwrap();
    fixture(dir.path());
    // The fixture's rbfdqn runs as OMEGA's (the finished seed succeeds at episode 3).
    let c: Vec<Ep> = (1..=20)
        .map(|e| (2.0, if e == 3 { 0.2 } else { 0.0 }, 1))
        .collect();
    write_run(dir.path(), "pointmaze", "omega", 0, &c, Some(1.0));
    std::fs::remove_dir_all(dir.path().join("pointmaze/rbfdqn")).unwrap();
    let runs = load_runs(dir.path()).unwrap();
    let c = claims(&runs, &[]);
    let line = |start: &str| {
        c.iter()
            .find(|c| c.paper.starts_with(start))
            .unwrap_or_else(|| panic!("no claim starting {start}"))
            .clone()
    };
    assert_eq!(
        line("PointMaze: only DOIE").ours,
        "solved: doie 1/2, omega 1/1; as the paper: DOIE and OMEGA only"
    );
    let first = line("PointMaze: DOIE first reaches").ours;
    assert!(
        first.contains("omega's at 3") && !first.contains("no OMEGA runs"),
        "{first}"
    );
    let near = line("PointMaze: by episode 1000 DOIE has explored").ours;
    assert!(
        near.contains("baselines within: omega") && !near.contains("no OMEGA runs"),
        "{near}"
    );
}

/// A run of `n` episodes with coverage `cov(e)` and knownness seconds `k` per update.
fn radius_run(seed: u64, n: usize, cov: impl Fn(usize) -> usize, k: f64) -> RunData {
    RunData {
        path: format!("/x/seed{seed}").into(),
        task: "pointmaze".into(),
        method: "doie".into(),
        seed,
        spec: None,
        explorer_columns: vec!["knownness_per_update[s]".into()],
        rows: (1..=n)
            .map(|e| MetricsRow {
                episode: e,
                env_steps: 50 * e,
                train_return: 0.0,
                train_success: false,
                eval_return: 0.0,
                eval_success: 0.0,
                exploration: e,
                coverage: Some(cov(e)),
                mean_q: 0.0,
                loss: 0.0,
                explorer: vec![k],
                time_interaction: 0.0,
                time_updates: 0.0,
                time_optimism: 0.0,
                time_eval: 0.0,
            })
            .collect(),
        summary: None,
    }
}

#[test]
fn figure_5_points_and_the_radius_claim_match_hand_worked_numbers() {
    // epsilon 0: coverage e (500 at episode 500) and 700 for seed 1, 4 ms per update;
    // epsilon 0.1: coverage 300 and 100 at episode 500, 1 ms per update (4x faster).
    let eps0 = vec![
        radius_run(0, 600, |e| e, 0.004),
        radius_run(1, 600, |e| e + 200, 0.004),
    ];
    let eps1 = vec![
        radius_run(0, 600, |e| e.min(300), 0.001),
        radius_run(1, 600, |e| e.min(100), 0.001),
    ];
    let by = vec![(0.0, eps0), (0.1, eps1)];
    let pts = radius_points(&by);
    assert_eq!(pts.len(), 2);
    assert_eq!(pts[0].episode, 500);
    assert_eq!((pts[0].coverage.mean, pts[0].coverage.sd), (600.0, 100.0));
    assert_eq!((pts[1].coverage.mean, pts[1].coverage.sd), (200.0, 100.0));
    assert!((pts[1].knownness_seconds.mean - 0.001).abs() < 1e-12);
    let c = claims(&[], &by);
    let r = c
        .iter()
        .find(|c| c.paper.starts_with("Filter radius"))
        .unwrap();
    assert_eq!(
        r.ours,
        "exploration at episode 500 and knownness speed-up: eps 0: 600 cells, 1.0x; eps 0.1: 200 cells, 4.0x"
    );
    assert_eq!(r.budget, "500 episodes, 2 seeds");
    // The chart: x = speed-up, y = coverage, band = one sd.
    let chart = paper::radius_chart(&pts, Some("scaled"));
    assert_eq!(chart.series[0].points, vec![(1.0, 600.0), (4.0, 200.0)]);
    assert_eq!(chart.series[0].band, vec![(500.0, 700.0), (100.0, 300.0)]);
    assert!(
        chart
            .title
            .ends_with("\nepsilon left to right: 0, 0.1; scaled"),
        "{}",
        chart.title
    );
    assert!(chart.series[0].label.contains("n=2"));
}

#[test]
fn paper_figures_draw_the_runs_with_stable_colours_and_the_caption() {
    let dir = tempfile::tempdir().unwrap();
    fixture(dir.path());
    let out = dir.path().join("figures");
    let files = paper::draw(Figure::F2, dir.path(), Some("quick look"), &out).unwrap();
    let svg_file = files
        .iter()
        .find(|f| f.extension().unwrap() == "svg")
        .unwrap();
    let text = std::fs::read_to_string(svg_file).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let lines: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .collect();
    assert_eq!(
        lines.len(),
        2,
        "doie and rbfdqn on PointMaze; pendulum left out"
    );
    let colours: Vec<&str> = lines
        .iter()
        .map(|n| n.attribute("stroke").unwrap())
        .collect();
    assert_eq!(colours, ["#0072B2", "#000000"]);
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(String::from))
        .collect();
    assert!(texts.iter().any(|t| t == "quick look"), "{texts:?}");
    assert!(texts.iter().any(|t| t == "doie (n=2)") && texts.iter().any(|t| t == "rbfdqn (n=2)"));
    // Figure 4: of opiq, rnd and doie only doie ran; one map in the grid.
    let files = paper::draw(Figure::F4, dir.path(), None, &out).unwrap();
    let f4 = files
        .iter()
        .find(|f| f.extension().unwrap() == "svg")
        .unwrap();
    let text = std::fs::read_to_string(f4).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let nested = doc.descendants().filter(|n| n.has_tag_name("svg")).count();
    assert_eq!(nested, 2, "the grid and one map");
    let e = Figure::parse_choice("fig9").unwrap_err().to_string();
    assert!(e.contains("fig2") && e.contains("fig8"), "{e}");
    assert!(Figure::parse_choice("5").is_ok());
    assert!(paper::draw(Figure::Claims, dir.path(), None, &out).is_err());
}

#[cfg(feature = "png")]
#[test]
fn png_copies_are_rendered_at_twice_the_size_with_their_text() {
    use doie::plot::raster;
    let dir = tempfile::tempdir().unwrap();
    fixture(dir.path());
    let out = dir.path().join("figures");
    let files = paper::draw(Figure::F2, dir.path(), None, &out).unwrap();
    let png = files
        .iter()
        .find(|f| f.extension().unwrap() == "png")
        .unwrap();
    let img = resvg::tiny_skia::Pixmap::load_png(png).unwrap();
    assert_eq!((img.width(), img.height()), (1500, 880));
    // Plotted pixels: the doie curve's blue appears somewhere.
    let px = img.pixels();
    let blue = px
        .iter()
        .any(|p| (p.red(), p.green(), p.blue()) == (0x00, 0x72, 0xB2));
    assert!(blue, "no pixel of doie's colour");
    if raster::has_fonts() {
        // The title row (above the plot frame, y < 2 * 40) holds dark text pixels.
        let dark = (0..80u32)
            .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| px[(y * img.width() + x) as usize].red() < 100)
            .count();
        assert!(
            dark > 100,
            "the title was not rendered ({dark} dark pixels)"
        );
    }
}

#[test]
fn the_near_goal_competitive_and_td3_claims_match_hand_worked_numbers() {
    let dir = tempfile::tempdir().unwrap();
    fixture(dir.path());
    // rbfdqn's runs come near the goal (9, 9) only at episode 1001: by episode 1000
    // its closest state is (6, 9), 3 away; the fixture's DOIE runs visit (9.5, 9.5) at
    // episode 2, 0.71 away.
    for seed in 0..2 {
        let v = "episode,step,obs_0,obs_1\n1,0,0,0\n1000,3,6,9\n1001,0,9,9\n";
        std::fs::write(
            dir.path()
                .join(format!("pointmaze/rbfdqn/seed{seed}/visited.csv")),
            v,
        )
        .unwrap();
    }
    // Pendulum: rnd's return 2 throughout beats doie's last 0.5 by more than their sds.
    let flat: Vec<Ep> = (1..=10).map(|_| (2.0, 0.0, 1)).collect();
    write_run(dir.path(), "pendulum", "rnd", 0, &flat, Some(1.0));
    // Hopper: TD3's doie learns early (1 in the first third), its rnd does not (0).
    let early: Vec<Ep> = (1..=9)
        .map(|e| (if e <= 3 { 1.0 } else { 0.0 }, 0.0, 1))
        .collect();
    let late: Vec<Ep> = (1..=9)
        .map(|e| (if e <= 3 { 0.0 } else { 1.0 }, 0.0, 1))
        .collect();
    write_run(dir.path(), "hopper", "td3-doie", 0, &early, Some(1.0));
    write_run(dir.path(), "hopper", "td3-rnd", 0, &late, Some(1.0));
    write_run(dir.path(), "hopper", "doie", 0, &late, Some(1.0));
    let runs = load_runs(dir.path()).unwrap();
    let c = claims(&runs, &[]);
    let line = |start: &str| {
        c.iter()
            .find(|c| c.paper.starts_with(start))
            .unwrap_or_else(|| panic!("no claim starting {start}"))
            .clone()
    };
    assert_eq!(
        line("PointMaze: by episode 1000 DOIE has explored").ours,
        "closest approach to the goal by episode 1000 (visited states kept): doie 0.71 (2/2 seeds within 1), rbfdqn 3.00 (0/2 seeds within 1); no baseline within 1 (no OMEGA runs: compared without it; `doie reproduce fig2` makes them)"
    );
    assert_eq!(
        line("Control suite").ours,
        "last-10% eval return (mean ± sd over seeds; competitive: DOIE + sd reaches best - sd): acrobot: no DOIE runs; ball_in_cup: no DOIE runs; hopper: doie 1.0 ± 0.0, best doie 1.0 ± 0.0; pendulum: doie 0.5 ± 0.0, best rnd 2.0 ± 0.0 (not within); competitive on 1 of the 2 domains with runs (2 without)"
    );
    assert_eq!(
        line("Hopper with TD3").ours,
        "early mean return, TD3: doie 1.0, rnd 0.0 (DOIE 1 of 2); RBFDQN: doie 0.0 (DOIE 1 of 1)"
    );
    // Claims that name OMEGA say it is missing.
    assert!(line("PointMaze: only DOIE and OMEGA")
        .ours
        .ends_with("(no OMEGA runs: compared without it; `doie reproduce fig2` makes them)"));
}

#[cfg(unix)]
#[test]
fn a_folder_reached_twice_is_read_once_and_non_finite_values_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let (alone, skipped) = doie::report::report_text(tmp.path(), None, 5).unwrap();
    assert!(skipped.is_empty(), "{skipped:?}");
    // A symlink to the task's folder, and one to a run folder: each run counted once.
    std::os::unix::fs::symlink(
        tmp.path().join("pointmaze"),
        tmp.path().join("also-pointmaze"),
    )
    .unwrap();
    std::fs::create_dir(tmp.path().join("z")).unwrap();
    std::os::unix::fs::symlink(
        tmp.path().join("pointmaze/doie/seed0"),
        tmp.path().join("z/seed0"),
    )
    .unwrap();
    let (text, skipped) = doie::report::report_text(tmp.path(), None, 5).unwrap();
    assert_eq!(text, alone, "the same table");
    let said: Vec<String> = skipped.iter().map(|e| e.to_string()).collect();
    assert_eq!(said.len(), 2, "{said:?}");
    assert!(said.iter().all(|e| e.contains("read once")), "{said:?}");
    assert_eq!(load_runs(tmp.path()).unwrap().len(), 5);
    // An infinite return would be drawn and averaged: the run is refused, by row.
    let m = tmp.path().join("pointmaze/doie/seed1/metrics.csv");
    let text = std::fs::read_to_string(&m).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[3].split(',').map(String::from).collect();
    cells[4] = "inf".into();
    lines[3] = cells.join(",");
    std::fs::write(&m, lines.join("\n") + "\n").unwrap();
    let e = load_runs(tmp.path()).unwrap_err().to_string();
    assert!(
        e.contains("row 4, column eval_return[reward]: inf is not a finite number"),
        "{e}"
    );
    let (_, skipped) = doie::plot::draw_folder(
        tmp.path(),
        &doie::plot::PlotOptions::new(tmp.path().join("f"), 1),
    )
    .unwrap();
    assert!(
        skipped
            .iter()
            .any(|e| e.to_string().contains("inf is not a finite number")),
        "{skipped:?}"
    );
}

// -----------------------------------------------------------------------------
// Every seed's curve, cumulative success, the smoothing window, titles that fit.

use doie::plot::figures::{cumulative_chart, task_chart};
use doie::plot::paper::FigureOptions;
use doie::plot::{text_width, CurveStyle, LineChart, Scatter};

/// A polyline of a chart: its data-seed, stroke and points.
type Line = (Option<u64>, String, Vec<(f64, f64)>);

/// Polylines of a chart's SVG with a class.
fn polylines(doc: &roxmltree::Document, class: &str) -> Vec<Line> {
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline") && n.attribute("class") == Some(class))
        .map(|n| {
            (
                n.attribute("data-seed").map(|s| s.parse().unwrap()),
                n.attribute("stroke").unwrap().to_string(),
                points(n.attribute("points").unwrap()),
            )
        })
        .collect()
}

#[test]
fn every_seeds_curve_is_drawn_with_its_values_in_its_methods_colour() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let runs = load_runs(tmp.path()).unwrap();
    let out = tmp.path().join("figs");
    let mut opts = PlotOptions::new(out.clone(), 1);
    opts.seeds = true;
    draw_all(&runs, &opts).unwrap();
    let text = svg(&out.join("pointmaze_eval_return.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let seeds = polylines(&doc, "seed");
    let means = polylines(&doc, "mean");
    // doie's two seeds, rbfdqn's two (one stopped after 4 episodes); a mean each; no band.
    assert_eq!(seeds.len(), 4);
    assert_eq!(means.len(), 2);
    assert!(doc.descendants().all(|n| !n.has_tag_name("polygon")));
    let lens: Vec<(Option<u64>, usize)> = seeds.iter().map(|s| (s.0, s.2.len())).collect();
    assert_eq!(
        lens,
        [(Some(0), 10), (Some(1), 10), (Some(0), 20), (Some(1), 4)]
    );
    assert!(seeds[..2].iter().all(|s| s.1 == means[0].1));
    assert!(seeds[2..].iter().all(|s| s.1 == means[1].1));
    // Pixel from value, fitted on doie seed 0's returns 0 (episode 1) and 1 (episode 6).
    let s0 = &seeds[0].2;
    let (p0, p1) = (s0[0].1, s0[5].1);
    let to_px = |v: f64| p0 + v * (p1 - p0);
    let want0 = |e: usize| if e >= 6 { 1.0 } else { 0.0 };
    let want1 = |e: usize| if e == 10 { 0.5 } else { e as f64 / 10.0 };
    for e in 1..=10 {
        assert!(
            (s0[e - 1].1 - to_px(want0(e))).abs() < 0.2,
            "seed 0 episode {e}"
        );
        let s1 = &seeds[1].2;
        assert!(
            (s1[e - 1].1 - to_px(want1(e))).abs() < 0.2,
            "seed 1 episode {e}"
        );
        assert!(
            (s1[e - 1].0 - s0[e - 1].0).abs() < 0.01,
            "same episode, same x"
        );
    }
    for (_, _, pts) in &seeds[2..] {
        assert!(
            pts.iter().all(|p| (p.1 - to_px(2.0)).abs() < 0.2),
            "rbfdqn returns 2"
        );
    }
    // The library's data: seed curves smoothed as the mean is.
    let c = task_chart(
        &runs,
        "pointmaze",
        "eval_return",
        "r",
        &CurveStyle {
            smooth: 2,
            seeds: true,
        },
    );
    let s1 = &c.series[0].seeds[1];
    assert_eq!(s1.seed, 1);
    assert_eq!(s1.points[..2], [(1.0, 0.1), (2.0, 0.15000000000000002)]);
    assert_eq!(s1.points[9], (10.0, 0.7));
}

#[test]
fn cumulative_success_is_the_running_sum_of_success_rates() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let runs = load_runs(tmp.path()).unwrap();
    let style = CurveStyle {
        smooth: 10,
        seeds: true,
    };
    let c = cumulative_chart(&runs, "pointmaze", "eval_success", "cumulative", &style);
    // doie: seed 0 succeeds from episode 6 (sums 1 .. 5 at 6 .. 10), seed 1 never; never
    // smoothed whatever the window.
    let doie = &c.series[0];
    let mean: Vec<f64> = doie.points.iter().map(|p| p.1).collect();
    assert_eq!(mean, [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
    let s0: Vec<f64> = doie.seeds[0].points.iter().map(|p| p.1).collect();
    assert_eq!(s0, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    // rbfdqn: 0.2 at episode 3 in both seeds (one of 20 episodes, one of 4).
    let rb = &c.series[1];
    assert_eq!(rb.points.len(), 20);
    assert!(rb.points[2..].iter().all(|p| (p.1 - 0.2).abs() < 1e-12));
    assert_eq!(rb.points[1].1, 0.0);
    // Without seeds: mean +- sd, sd 2.5 at episode 10.
    let c = cumulative_chart(
        &runs,
        "pointmaze",
        "eval_success",
        "cumulative",
        &CurveStyle::smoothed(10),
    );
    assert_eq!(c.series[0].band[9], (0.0, 5.0));
    // Drawn by `plot --cumulative`, for tasks with a goal only.
    let out = tmp.path().join("figs");
    let mut opts = PlotOptions::new(out.clone(), 10);
    opts.cumulative = true;
    let names: Vec<String> = draw_all(&runs, &opts)
        .unwrap()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert!(names
        .iter()
        .any(|n| n == "pointmaze_eval_success_cumulative.svg"));
    assert!(!names.iter().any(|n| n.starts_with("pendulum_eval_success")));
    // Figure 3 cumulative.
    let f = FigureOptions {
        cumulative: true,
        ..FigureOptions::default()
    };
    let files = paper::draw_with(Figure::F3, tmp.path(), &f, &out).unwrap();
    let text = svg(files
        .iter()
        .find(|f| f.extension().unwrap() == "svg")
        .unwrap());
    assert!(text.contains("Figure 3: PointMaze, cumulative success"));
}

#[test]
fn paper_figures_take_the_smoothing_window_and_refuse_zero() {
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let out = tmp.path().join("figs");
    let doie_ys = |smooth: usize| -> Vec<f64> {
        let f = FigureOptions {
            style: CurveStyle::smoothed(smooth),
            ..FigureOptions::default()
        };
        let files = paper::draw_with(Figure::F3, tmp.path(), &f, &out).unwrap();
        let text = svg(files
            .iter()
            .find(|f| f.extension().unwrap() == "svg")
            .unwrap());
        let doc = roxmltree::Document::parse(&text).unwrap();
        polylines(&doc, "mean")[0].2.iter().map(|p| p.1).collect()
    };
    // doie's mean success is 0 for 5 episodes, then 0.5: unsmoothed, two heights only.
    let raw = doie_ys(1);
    let mut distinct = raw.clone();
    distinct.dedup();
    assert_eq!(distinct.len(), 2, "{raw:?}");
    let smoothed = doie_ys(3);
    assert!(
        smoothed[5] > raw[5] && smoothed[5] < raw[4],
        "a trailing mean climbs"
    );
    let e = paper::draw_with(
        Figure::F3,
        tmp.path(),
        &FigureOptions {
            style: CurveStyle::smoothed(0),
            ..FigureOptions::default()
        },
        &out,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--smooth") && e.contains("at least 1"), "{e}");
    let runs = load_runs(tmp.path()).unwrap();
    assert!(draw_all(&runs, &PlotOptions::new(out, 0)).is_err());
}

/// Every centred text of `svg` (titles, axis labels; rotated ones aside) lies within
/// the width of the document it is in, by the text-width estimate.
fn assert_texts_fit(svg: &str) -> usize {
    let doc = roxmltree::Document::parse(svg).unwrap();
    let mut n = 0;
    for t in doc.descendants().filter(|n| n.has_tag_name("text")) {
        if t.attribute("text-anchor") != Some("middle") || t.attribute("transform").is_some() {
            continue;
        }
        let width: f64 = t
            .parent()
            .unwrap()
            .attribute("width")
            .unwrap()
            .parse()
            .unwrap();
        let x: f64 = t.attribute("x").unwrap().parse().unwrap();
        let size: f64 = t.attribute("font-size").unwrap().parse().unwrap();
        let w = text_width(t.text().unwrap_or(""), size);
        assert!(
            x - w / 2.0 >= 0.0 && x + w / 2.0 <= width,
            "{:?} at x {x}, {w:.1} wide, size {size}, on a canvas {width} wide",
            t.text()
        );
        n += 1;
    }
    n
}

#[test]
fn titles_fit_their_canvas() {
    let long = "Figure 9: a title far longer than any canvas it could be drawn on, with words and WIDE CAPITALS, and more words";
    let chart = LineChart {
        title: format!(
            "{long}\nand a caption line that is long as well, as scaled reproductions have"
        ),
        x_label: "episode".into(),
        y_label: "return".into(),
        series: vec![],
    };
    let s = chart.to_svg();
    assert!(assert_texts_fit(&s) >= 3);
    // Shrunk, not cut: the title is all there, in smaller type than the default 16.
    let doc = roxmltree::Document::parse(&s).unwrap();
    let title = doc.descendants().find(|n| n.text() == Some(long)).unwrap();
    let size: f64 = title.attribute("font-size").unwrap().parse().unwrap();
    assert!(size < 16.0 && size > 5.0, "{size}");
    // A y label longer than the plot's height (440 less margins of 40 and 55) is set
    // smaller to fit along it.
    let tall = LineChart {
        y_label: long.into(),
        ..chart.clone()
    };
    let s = tall.to_svg();
    let doc = roxmltree::Document::parse(&s).unwrap();
    let y = doc
        .descendants()
        .find(|n| n.text() == Some(long) && n.attribute("transform").is_some())
        .unwrap();
    let size: f64 = y.attribute("font-size").unwrap().parse().unwrap();
    assert!(text_width(long, size) <= 345.0 && size > 4.0, "{size}");
    // A title that fits keeps its size and its place over the plot.
    let short = LineChart {
        title: "short".into(),
        ..chart.clone()
    };
    assert!(short
        .to_svg()
        .contains(r#"<text x="310" y="24" font-size="16""#));
    let map = Scatter {
        title: long.into(),
        extent: (0.0, 1.0, 0.0, 1.0),
        ..Scatter::default()
    };
    assert_texts_fit(&map.to_svg());
    // Figure 4 from one DOIE run: the canvas widens to its title, the map centred.
    let tmp = tempfile::tempdir().unwrap();
    fixture(tmp.path());
    let out = tmp.path().join("figs");
    let files = paper::draw(Figure::F4, tmp.path(), Some(long), &out).unwrap();
    let text = svg(files
        .iter()
        .find(|f| f.extension().unwrap() == "svg")
        .unwrap());
    assert_texts_fit(&text);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    let width: f64 = root.attribute("width").unwrap().parse().unwrap();
    let main = "Figure 4: PointMaze state visitation, first 1000 episodes (OPIQ, OMEGA, DOIE)";
    assert!(width >= text_width(main, 18.0) && width > 640.0, "{width}");
    let cell = root.children().find(|n| n.has_tag_name("svg")).unwrap();
    let x: f64 = cell.attribute("x").unwrap().parse().unwrap();
    assert!((x - (width - 640.0) / 2.0).abs() < 0.1, "{x}");
}
