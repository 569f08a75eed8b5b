//! Metrics of exploration and learning: the coverage grid of a task on a plane (paper
//! figure 2), the exploration amount (size of an epsilon-cover of visited states), the
//! per-episode metrics row with its CSV header ([`row`]), the end-of-run summary
//! ([`summary`]), the [`Sink`] the training loop reports both to, and a sink of
//! TensorBoard event files ([`tensorboard`]).

pub mod row;
pub mod summary;
pub mod tensorboard;

pub use row::MetricsRow;
pub use summary::Summary;

use crate::env::FloorPlan;
use crate::explore::knownness::{CoveringSet, IndexKind, Scaling};
use crate::persist::{Decoder, Encoder};
use crate::replay::Episode;

/// What the training loop reports to after each episode (the run folder, a progress
/// bar, TensorBoard).
pub trait Sink {
    /// Called once before the first episode with the metrics header.
    fn start(&mut self, _header: &[String]) -> std::io::Result<()> {
        Ok(())
    }
    /// Called after each episode with its row and the training episode's transitions.
    fn episode(&mut self, row: &MetricsRow, transitions: &Episode) -> std::io::Result<()>;
}

/// A sink that keeps nothing.
pub struct NullSink;

impl Sink for NullSink {
    fn episode(&mut self, _row: &MetricsRow, _t: &Episode) -> std::io::Result<()> {
        Ok(())
    }
}

/// Fans a row out to several sinks.
pub struct Tee<'a>(pub Vec<&'a mut dyn Sink>);

impl Sink for Tee<'_> {
    fn start(&mut self, header: &[String]) -> std::io::Result<()> {
        for s in &mut self.0 {
            s.start(header)?;
        }
        Ok(())
    }
    fn episode(&mut self, row: &MetricsRow, t: &Episode) -> std::io::Result<()> {
        for s in &mut self.0 {
            s.episode(row, t)?;
        }
        Ok(())
    }
}

/// Visited cells of a regular grid over a 2-D box (PointMaze: 40 x 40 over the maze).
#[derive(Debug, Clone)]
pub struct CoverageGrid {
    lo: [f64; 2],
    hi: [f64; 2],
    n: usize,
    visited: Vec<bool>,
    count: usize,
}

impl CoverageGrid {
    /// An `n x n` grid over `[lo, hi]`.
    pub fn new(lo: [f64; 2], hi: [f64; 2], n: usize) -> Self {
        assert!(n > 0 && hi[0] > lo[0] && hi[1] > lo[1]);
        CoverageGrid {
            lo,
            hi,
            n,
            visited: vec![false; n * n],
            count: 0,
        }
    }

    /// The grid of a floor plan: `grid_side` cells per side over its extent (PointMaze:
    /// the paper's 40 x 40 over `[-0.5, 9.5]^2`).
    pub fn for_floor(plan: &FloorPlan) -> Self {
        let [x0, x1, y0, y1] = plan.extent;
        CoverageGrid::new([x0, y0], [x1, y1], plan.grid_side)
    }

    /// Index of the cell holding `(x, y)` (points on the upper boundary belong to the
    /// last cell; points outside are clamped).
    pub fn cell(&self, x: f64, y: f64) -> (usize, usize) {
        let f = |v: f64, lo: f64, hi: f64| {
            let u = ((v - lo) / (hi - lo) * self.n as f64).floor();
            (u.max(0.0) as usize).min(self.n - 1)
        };
        (f(x, self.lo[0], self.hi[0]), f(y, self.lo[1], self.hi[1]))
    }

    /// Marks the cell of `(x, y)` visited.
    pub fn visit(&mut self, x: f64, y: f64) {
        let (i, j) = self.cell(x, y);
        let k = j * self.n + i;
        if !self.visited[k] {
            self.visited[k] = true;
            self.count += 1;
        }
    }

    /// Number of visited cells.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Total number of cells.
    pub fn total(&self) -> usize {
        self.n * self.n
    }

    /// Writes the visited cells for a checkpoint.
    pub fn save_state(&self, out: &mut Encoder) {
        out.usize(self.n);
        let bits: Vec<u8> = self.visited.iter().map(|&v| u8::from(v)).collect();
        out.bytes(&bits);
    }

    /// Restores what [`CoverageGrid::save_state`] wrote into a grid of the same side.
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        inp.expect_usize("the coverage grid's side", self.n)?;
        let bits = inp.bytes()?;
        if bits.len() != self.visited.len() || bits.iter().any(|&b| b > 1) {
            return Err(crate::persist::invalid(
                "the coverage grid's cells are malformed",
            ));
        }
        self.visited = bits.iter().map(|&b| b == 1).collect();
        self.count = self.visited.iter().filter(|&&v| v).count();
        Ok(())
    }
}

/// An epsilon-cover of visited states in a scaled state space (`x -> scale * x`):
/// a state joins the cover when it is farther than `radius` from every member (the
/// covering set of Algorithm 1, on states only). Its size measures how much of the
/// state space has been explored.
#[derive(Debug)]
pub struct StateCover {
    radius: f64,
    set: CoveringSet,
}

impl StateCover {
    /// A cover with per-dimension `scale` and `radius`.
    pub fn new(scale: Vec<f64>, radius: f64) -> Self {
        StateCover {
            radius,
            set: CoveringSet::new(radius as f32, Scaling::fixed(scale), IndexKind::Auto),
        }
    }

    /// Offers (unscaled) states, row-major, in order.
    pub fn offer(&mut self, states: &[f32]) {
        self.set.add_episode(states);
    }

    /// Number of cover points.
    pub fn len(&self) -> usize {
        self.set.len()
    }

    /// True before any state was offered.
    pub fn is_empty(&self) -> bool {
        self.set.is_empty()
    }

    /// The radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Writes the cover for a checkpoint.
    pub fn save_state(&self, out: &mut Encoder) {
        self.set.save_state(out);
    }

    /// Restores what [`StateCover::save_state`] wrote.
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        self.set.load_state(inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Env as _;

    #[test]
    fn grid_counts_distinct_cells() {
        let plan = crate::env::point_maze::PointMaze::new()
            .spec()
            .floor_plan
            .clone()
            .unwrap();
        let mut g = CoverageGrid::for_floor(&plan);
        assert_eq!(g.total(), 1600);
        // Cell width is 0.25.
        g.visit(-0.5, -0.5);
        g.visit(-0.26, -0.26);
        assert_eq!(g.count(), 1);
        g.visit(-0.24, -0.5);
        assert_eq!(g.count(), 2);
        g.visit(9.5, 9.5); // upper boundary: last cell
        assert_eq!(g.cell(9.5, 9.5), (39, 39));
        assert_eq!(g.count(), 3);
        assert_eq!(g.cell(4.49, 0.0), (19, 2));
    }

    #[test]
    fn cover_counts_points_farther_than_radius() {
        let mut c = StateCover::new(vec![1.0, 10.0], 0.5);
        c.offer(&[0.0, 0.0, 0.4, 0.0]); // the second is within 0.5
        assert_eq!(c.len(), 1);
        c.offer(&[0.0, 0.06]); // scaled y = 0.6 > 0.5
        assert_eq!(c.len(), 2);
        c.offer(&[0.0, 0.05]); // scaled distance exactly 0.5: not farther, not added
        assert_eq!(c.len(), 2);
    }
}
