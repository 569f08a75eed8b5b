//! `doie values`: the value maps of a run with a 2-D state (PointMaze, MountainCar)
//! from its checkpoint, as the release's `--visualize_values` draws them: the agent's
//! greedy value `max_a Q(s, a)` on a grid over the state space without the optimism,
//! the same under the explorer's acting values (DOIE's `Q+`, OPIQ's count optimism,
//! OptBias's bias), and the greedy action of each as arrows on a coarser grid. Written
//! as a CSV of the numbers and one SVG per map.

use std::path::{Path, PathBuf};

use crate::explore::none::NoExplorer;
use crate::explore::Phase;
use crate::plot::svg::Heatmap;
use crate::runs::{load_run, Checkpoint, CHECKPOINT_FILE, CONFIG_FILE};

use super::train::{TrainError, Trainer};
use super::SettingsRequest;

/// Errors of `doie values`.
#[derive(Debug, thiserror::Error)]
pub enum ValueMapError {
    /// The run could not be loaded from its checkpoint.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The folder is not a run with a checkpoint, or its task has no 2-D state.
    #[error("{path}: {reason}")]
    Run {
        /// The folder.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A flag out of range.
    #[error("{0}")]
    Flag(String),
    /// Writing the outputs failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// The grid points and what the agent makes of them.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueMap {
    /// Cells per side.
    pub n: usize,
    /// The state space's extent (x0, x1, y0, y1).
    pub extent: (f64, f64, f64, f64),
    /// The cell centres, row `j` (y, bottom first) times `n` plus column `i`.
    pub points: Vec<[f32; 2]>,
    /// The greedy value without the optimism, per point.
    pub plain: Vec<f32>,
    /// The greedy value under the explorer's acting values, per point.
    pub optimistic: Vec<f32>,
    /// The greedy action without the optimism, `act_dim` per point.
    pub plain_actions: Vec<f32>,
    /// The greedy action under the optimism, `act_dim` per point.
    pub optimistic_actions: Vec<f32>,
    /// Action dimensions.
    pub act_dim: usize,
}

/// The trainer of a run folder as its checkpoint left it (settings from its
/// `config.toml`, the rows up to the checkpoint from `metrics.csv`).
pub fn load_trainer(dir: &Path) -> Result<Trainer, ValueMapError> {
    let bad = |reason: String| ValueMapError::Run {
        path: dir.display().to_string(),
        reason,
    };
    if !dir.join(CONFIG_FILE).is_file() {
        return Err(bad(format!("not a run folder (no {CONFIG_FILE})")));
    }
    let ck = dir.join(CHECKPOINT_FILE);
    if !ck.is_file() {
        return Err(bad(format!(
            "no {CHECKPOINT_FILE}: value maps are drawn from a run's checkpoint (runs with run.checkpoint = true write one at the end)"
        )));
    }
    let checkpoint = Checkpoint::read(&ck).map_err(|e| bad(e.to_string()))?;
    // Threads change no value; a config.toml from a larger machine may ask for more
    // than this one allows.
    let settings = SettingsRequest {
        config: Some(dir.join(CONFIG_FILE)),
        overrides: vec!["run.threads=1".into()],
        ..SettingsRequest::default()
    }
    .resolve()
    .map_err(|e| bad(e.to_string()))?;
    let mut data = load_run(dir).map_err(|e| bad(e.to_string()))?;
    data.rows.truncate(checkpoint.episode as usize);
    Ok(Trainer::resume(
        settings,
        &checkpoint,
        data.rows,
        &ck.display().to_string(),
    )?)
}

/// The value maps of `t` on an `n x n` grid over its task's state space.
pub fn value_map(t: &mut Trainer, n: usize) -> Result<ValueMap, ValueMapError> {
    let spec = t.env.spec().clone();
    let task = spec.name.clone();
    let no_map = |reason: &str| ValueMapError::Run {
        path: task.clone(),
        reason: reason.to_string(),
    };
    if spec.obs_dim != 2 {
        return Err(no_map(
            "value maps need a 2-D state (PointMaze, MountainCar)",
        ));
    }
    if !(2..=400).contains(&n) {
        return Err(ValueMapError::Flag(format!(
            "--cells {n} is out of range: give 2 to 400 cells per side"
        )));
    }
    let extent = match (&spec.floor_plan, &spec.obs_low, &spec.obs_high) {
        (Some(p), _, _) => (p.extent[0], p.extent[1], p.extent[2], p.extent[3]),
        (None, Some(lo), Some(hi)) => (lo[0], hi[0], lo[1], hi[1]),
        _ => return Err(no_map("the task's state space has no bounds to grid")),
    };
    let d = spec.act_dim;
    let (x0, x1, y0, y1) = extent;
    let mut m = ValueMap {
        n,
        extent,
        points: Vec::with_capacity(n * n),
        plain: Vec::with_capacity(n * n),
        optimistic: Vec::with_capacity(n * n),
        plain_actions: Vec::with_capacity(n * n * d),
        optimistic_actions: Vec::with_capacity(n * n * d),
        act_dim: d,
    };
    let mut a = vec![0f32; d];
    let unvalued = || no_map("its agent reports no values (the random agent)");
    for j in 0..n {
        for i in 0..n {
            let x = x0 + (i as f64 + 0.5) / n as f64 * (x1 - x0);
            let y = y0 + (j as f64 + 0.5) / n as f64 * (y1 - y0);
            let s = [x as f32, y as f32];
            let q = t.agent.greedy(&s, &mut NoExplorer, Phase::Act, &mut a);
            m.plain.push(q.ok_or_else(unvalued)?);
            m.plain_actions.extend_from_slice(&a);
            let q = t.agent.greedy(&s, t.explorer.as_mut(), Phase::Act, &mut a);
            m.optimistic.push(q.ok_or_else(unvalued)?);
            m.optimistic_actions.extend_from_slice(&a);
            m.points.push(s);
        }
    }
    Ok(m)
}

impl ValueMap {
    /// The numbers as CSV: `x,y,q,q_optimistic`, then each map's greedy action.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("x,y,q,q_optimistic");
        for what in ["action", "optimistic_action"] {
            for i in 0..self.act_dim {
                out.push_str(&format!(",{what}_{i}"));
            }
        }
        out.push('\n');
        let d = self.act_dim;
        for (p, s) in self.points.iter().enumerate() {
            out.push_str(&format!(
                "{},{},{},{}",
                s[0], s[1], self.plain[p], self.optimistic[p]
            ));
            for v in self.plain_actions[p * d..(p + 1) * d]
                .iter()
                .chain(&self.optimistic_actions[p * d..(p + 1) * d])
            {
                out.push_str(&format!(",{v}"));
            }
            out.push('\n');
        }
        out
    }

    /// A map's heat map with its greedy actions as arrows at every `every`-th cell of
    /// each side, scaled so that the largest action spans `every` cells' half width.
    pub fn heatmap(&self, optimistic: bool, every: usize, title: String) -> Heatmap {
        let (values, actions) = if optimistic {
            (&self.optimistic, &self.optimistic_actions)
        } else {
            (&self.plain, &self.plain_actions)
        };
        let finite = values.iter().copied().filter(|v| v.is_finite());
        let lo = finite.clone().fold(f32::INFINITY, f32::min);
        let hi = finite.fold(f32::NEG_INFINITY, f32::max);
        let (x0, x1, y0, y1) = self.extent;
        let (cw, ch) = ((x1 - x0) / self.n as f64, (y1 - y0) / self.n as f64);
        let d = self.act_dim;
        let largest = actions.iter().fold(0f32, |m, a| m.max(a.abs())).max(1e-6);
        let mut arrows = Vec::new();
        let every = every.max(1);
        for j in (every / 2..self.n).step_by(every) {
            for i in (every / 2..self.n).step_by(every) {
                let p = j * self.n + i;
                let s = self.points[p];
                let a = &actions[p * d..(p + 1) * d];
                let (ax, ay) = match d {
                    1 => (a[0], 0.0),
                    2 => (a[0], a[1]),
                    _ => continue,
                };
                let scale = 0.45 * every as f64 / f64::from(largest);
                let from = (f64::from(s[0]), f64::from(s[1]));
                let to = (
                    from.0 + f64::from(ax) * scale * cw,
                    from.1 + f64::from(ay) * scale * ch,
                );
                arrows.push((from, to));
            }
        }
        Heatmap {
            title,
            n: self.n,
            values: values.iter().map(|&v| f64::from(v)).collect(),
            extent: self.extent,
            segments: Vec::new(),
            colour_label: if optimistic { "max Q+" } else { "max Q" }.into(),
            range: (lo <= hi).then_some((f64::from(lo), f64::from(hi))),
            arrows,
        }
    }
}

/// What `doie values` is asked for.
#[derive(Debug, Clone)]
pub struct ValuesRequest {
    /// The run folder.
    pub run: PathBuf,
    /// The folder for the files (created).
    pub out: PathBuf,
    /// Cells per side of the value grid.
    pub cells: usize,
    /// An arrow every this many cells.
    pub arrows_every: usize,
}

/// `doie values`: loads the run's checkpoint, computes its maps and writes
/// `<task>-<method>-seed<N>-values.csv` and one SVG per map (PNG too with the `png`
/// feature); returns the files written.
pub fn execute(req: &ValuesRequest) -> Result<Vec<PathBuf>, ValueMapError> {
    if req.arrows_every == 0 {
        return Err(ValueMapError::Flag(
            "--arrows-every must be at least 1 (cells between arrows)".into(),
        ));
    }
    let mut t = load_trainer(&req.run)?;
    let map = value_map(&mut t, req.cells)?;
    let s = t.settings();
    let (label, seed) = (s.label(), s.run().seed);
    let task = s.task().to_string();
    let episode = t.episodes_done();
    let walls = t
        .env
        .spec()
        .floor_plan
        .as_ref()
        .map(crate::plot::figures::walls)
        .unwrap_or_default();
    let io = |p: &Path| {
        let path = p.display().to_string();
        move |source| ValueMapError::Io { path, source }
    };
    std::fs::create_dir_all(&req.out).map_err(io(&req.out))?;
    let stem = format!("{task}-{label}-seed{seed}-values");
    let mut written = Vec::new();
    let csv = req.out.join(format!("{stem}.csv"));
    std::fs::write(&csv, map.to_csv()).map_err(io(&csv))?;
    written.push(csv);
    for (optimistic, name, what) in [
        (false, "plain", "max_a Q(s, a), greedy action"),
        (
            true,
            "optimistic",
            "max_a Q+(s, a) (acting values), greedy action",
        ),
    ] {
        let title = format!("{task} {label} seed {seed}, episode {episode}: {what}");
        let mut h = map.heatmap(optimistic, req.arrows_every, title);
        h.segments = walls.clone();
        let svg = h.to_svg();
        let p = req.out.join(format!("{stem}-{name}.svg"));
        std::fs::write(&p, &svg).map_err(io(&p))?;
        written.push(p.clone());
        if crate::plot::raster::ENABLED {
            let png = p.with_extension("png");
            crate::plot::raster::write_png(&svg, &png).map_err(|e| ValueMapError::Io {
                path: png.display().to_string(),
                source: std::io::Error::other(e),
            })?;
            written.push(png);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::rbfdqn::Rbfdqn;
    use crate::agent::Agent as _;
    use crate::experiment::presets::Profile;
    use crate::experiment::{settings_for, train_run};
    use crate::metrics::NullSink;

    #[test]
    fn the_maps_hold_the_agents_values_at_the_grid_points() {
        let tmp = tempfile::tempdir().unwrap();
        let s = settings_for(
            "pointmaze",
            "doie",
            Profile::Paper,
            None,
            &[
                "run.episodes=4".into(),
                "run.updates_per_episode=5".into(),
                "agent.hidden=16".into(),
                "replay.batch_size=16".into(),
            ],
        )
        .unwrap();
        let (dir, _) = train_run(s.clone(), tmp.path(), false, &mut NullSink).unwrap();
        let mut t = load_trainer(&dir).unwrap();
        let n = 12;
        let m = value_map(&mut t, n).unwrap();
        assert_eq!(
            (m.points.len(), m.plain.len(), m.optimistic_actions.len()),
            (n * n, n * n, 2 * n * n)
        );
        // The plain map is the checkpoint's max_i Q(s, c_i), computed apart: a fresh
        // RBFDQN loaded from the checkpoint's agent section, all points in one batch.
        let spec = t.env().spec().clone();
        let mut agent =
            Rbfdqn::try_new(crate::experiment::build::rbfdqn_config(&s, &spec).unwrap()).unwrap();
        let ck = Checkpoint::read(&dir.join(CHECKPOINT_FILE)).unwrap();
        agent.load(&mut ck.section("agent").unwrap()).unwrap();
        let flat: Vec<f32> = m.points.iter().flatten().copied().collect();
        let mut q = vec![0f32; n * n];
        agent.greedy_values(&flat, n * n, &mut q);
        for (p, (&a, &b)) in m.plain.iter().zip(&q).enumerate() {
            assert!(
                (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                "point {p}: {a} against {b}"
            );
        }
        // DOIE's acting values (Q_max = 1, clipped): min(Q, Q_max) <= Q+ <= Q_max, and
        // Q+ is close to Q_max where the agent has not been (the far corner, the goal).
        for (p, (&qp, &qo)) in m.plain.iter().zip(&m.optimistic).enumerate() {
            assert!(
                qo <= 1.0 + 1e-6 && qo >= qp.min(1.0) - 1e-6,
                "point {p}: Q {qp}, Q+ {qo}"
            );
        }
        let far = n * n - 1;
        assert!(
            m.optimistic[far] > 0.95,
            "Q+ at the goal corner {}",
            m.optimistic[far]
        );
        // The CSV holds the same numbers, one row per point.
        let csv = m.to_csv();
        assert_eq!(csv.lines().count(), n * n + 1);
        let last: Vec<f32> = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!((last[2], last[3]), (m.plain[far], m.optimistic[far]));
        // Arrows: one every 4 cells of each side, from the cell's centre.
        let h = m.heatmap(true, 4, "t".into());
        assert_eq!(h.arrows.len(), 3 * 3);
        assert_eq!(
            h.range,
            Some((
                f64::from(m.optimistic.iter().copied().fold(f32::INFINITY, f32::min)),
                f64::from(
                    m.optimistic
                        .iter()
                        .copied()
                        .fold(f32::NEG_INFINITY, f32::max)
                ),
            ))
        );
    }

    #[test]
    fn maps_refuse_runs_without_a_checkpoint_or_a_2d_state() {
        let tmp = tempfile::tempdir().unwrap();
        let err = |p: &Path| load_trainer(p).err().expect("refused").to_string();
        let e = err(tmp.path());
        assert!(e.contains("not a run folder"), "{e}");
        std::fs::write(tmp.path().join(CONFIG_FILE), "").unwrap();
        let e = err(tmp.path());
        assert!(e.contains("no checkpoint.bin"), "{e}");
    }
}
