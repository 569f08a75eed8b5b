//! PointMaze ("square_large" of Trott et al. 2019): a point moved by 2-D displacements
//! through a 10 x 10 perfect maze, from cell (0, 0) to the goal (9, 9).
//!
//! Geometry: cell `(i, j)` is the square `[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]`; walls
//! are zero-width unit segments on cell edges that carry no opening (see [`OPENINGS`],
//! the authoritative list of the 99 openings) plus the border of the extent
//! `[-0.5, 9.5]^2`. The goal is reached when the point ends a step within
//! [`GOAL_RADIUS`] of [`GOAL`] (reward 1, `terminated`, `success`); otherwise the reward is
//! 0. The task never truncates: the time limit (50 steps in the paper) is the
//! [`TimeLimit`](super::wrappers::TimeLimit) wrapper's job.
//!
//! # Motion model and the judgement calls it makes
//!
//! An action is clipped to `[-0.95, 0.95]` per component (a non-finite component counts as
//! 0 for NaN and as the bound for infinities). The point moves along the straight line;
//! the segment is walked cell by cell (a grid traversal), checking the edge crossed at
//! every cell boundary, so a move longer than one cell passes every opening on its way and
//! is stopped by the first wall. On reaching a wall the point stops on it, is pushed back
//! perpendicular to it, into the cell it came from, by a uniform random amount in
//! `[0, 0.01)` drawn from the environment's generator, and the rest of the motion continues
//! with only the component parallel to the wall. At most [`MAX_SLIDES`] wall contacts
//! continue the motion; at a further contact the point stops on the wall without a
//! push-back and the rest is dropped (the release's fourth contact). With axis-aligned walls a move touches at most two walls in practice.
//!
//! Decisions where the description is silent:
//! - Walls are closed segments: reaching a wall exactly at the end of the motion is a
//!   contact (stop, push back); so is a path that meets the wall's line within the wall.
//! - A path through a grid vertex exactly (both coordinates cross cell boundaries at the
//!   same parameter) passes into the diagonal cell when at least one of the two routes
//!   around the vertex (through either side cell) is open: touching the tip of a wall is
//!   not a contact. Otherwise: if both edges of the current cell at that vertex are walls,
//!   or both edges of the diagonal cell are, it is a corner: the point stops at the vertex,
//!   pushed back along both axes, and the motion ends; if only the wall perpendicular to
//!   x (or to y) blocks, it is a contact with that wall and the point slides along it.
//!   Paths that pass a vertex only within rounding are handled as two separate
//!   crossings, which is equally consistent.
//! - Floating-point robustness: the cell the point is in is tracked explicitly while it
//!   moves and changes only through an opening; every computed position is clamped into
//!   the tracked cell, and after each step the point lies strictly inside its cell (a
//!   push-back that rounds to zero, or a move that ends exactly on a cell boundary, is
//!   moved one ulp into the cell). Hence the point never ends a step on a wall nor
//!   outside the maze, and never crosses a wall; a debug assertion checks it.
//! - A state set by [`Env::set_state`] may lie on a wall line; its first move leaves it
//!   towards the side the action points to (along each axis; for a zero component the
//!   cell below/left of the line), which crosses no wall.
//! - The start is the release's rejection sampler: a point uniform on the start cell,
//!   kept when a probe move of [`START_MARGIN`] towards its nearest corner (along each
//!   axis, the sign of its offset from the centre) touches no wall. In cell (0, 0), whose
//!   east and north sides are open, that is uniform on `[-0.45, 0.5]^2` minus the
//!   top-right corner `(0.45, 0.5]^2` (there the probe crosses into cell (1, 1), walled off
//!   from both neighbours).
//! - The goal test uses the position at the end of the step only (not the path).

use super::{check_state, Env, EnvError, EnvSpec, FloorPlan, StepResult};
use crate::rng::Rng;

/// Number of cells per side.
pub const SIZE: usize = 10;
/// Lower bound of the maze's extent on both axes.
pub const EXTENT_LOW: f64 = -0.5;
/// Upper bound of the maze's extent on both axes.
pub const EXTENT_HIGH: f64 = 9.5;
/// Cells per side of the paper's coverage grid over the maze (figure 2: 40 x 40).
pub const COVERAGE_CELLS: usize = 40;
/// The goal point.
pub const GOAL: [f64; 2] = [9.0, 9.0];
/// Success when the Euclidean distance to [`GOAL`] is at most this.
pub const GOAL_RADIUS: f64 = 0.15;
/// Bound of each action component.
pub const MAX_ACTION: f64 = 0.95;
/// The start is at least this far from the walls of cell (0, 0).
pub const START_MARGIN: f64 = 0.05;
/// Push-back after a wall contact is uniform in `[0, MAX_PUSHBACK)`.
pub const MAX_PUSHBACK: f64 = 0.01;
/// Wall contacts after which the motion may still continue along the wall.
pub const MAX_SLIDES: usize = 3;
/// Default episode limit (the paper's).
pub const DEFAULT_MAX_STEPS: usize = 50;

/// A cell `(x, y)`: column `x` (0 = left), row `y` (0 = bottom).
pub type Cell = (usize, usize);

/// The 99 openings between neighbouring cells (the release's maze map, `rbfdqn/tasks/sibrivmaze/mazes.py`).
pub const OPENINGS: [(Cell, Cell); 99] = [
    ((0, 0), (0, 1)),
    ((0, 0), (1, 0)),
    ((0, 1), (0, 2)),
    ((0, 2), (0, 3)),
    ((0, 2), (1, 2)),
    ((0, 4), (0, 5)),
    ((0, 4), (1, 4)),
    ((0, 6), (0, 7)),
    ((0, 6), (1, 6)),
    ((0, 8), (0, 9)),
    ((0, 8), (1, 8)),
    ((1, 0), (2, 0)),
    ((1, 1), (1, 2)),
    ((1, 2), (1, 3)),
    ((1, 2), (2, 2)),
    ((1, 3), (1, 4)),
    ((1, 4), (1, 5)),
    ((1, 4), (2, 4)),
    ((1, 5), (1, 6)),
    ((1, 5), (2, 5)),
    ((1, 7), (1, 8)),
    ((1, 7), (2, 7)),
    ((1, 9), (2, 9)),
    ((2, 0), (2, 1)),
    ((2, 1), (3, 1)),
    ((2, 2), (2, 3)),
    ((2, 4), (3, 4)),
    ((2, 5), (2, 6)),
    ((2, 6), (2, 7)),
    ((2, 7), (2, 8)),
    ((2, 8), (2, 9)),
    ((2, 9), (3, 9)),
    ((3, 0), (3, 1)),
    ((3, 0), (4, 0)),
    ((3, 1), (3, 2)),
    ((3, 1), (4, 1)),
    ((3, 2), (3, 3)),
    ((3, 4), (3, 5)),
    ((3, 4), (4, 4)),
    ((3, 5), (3, 6)),
    ((3, 5), (4, 5)),
    ((3, 6), (3, 7)),
    ((3, 7), (3, 8)),
    ((3, 7), (4, 7)),
    ((3, 8), (4, 8)),
    ((3, 9), (4, 9)),
    ((4, 1), (4, 2)),
    ((4, 1), (5, 1)),
    ((4, 2), (4, 3)),
    ((4, 2), (5, 2)),
    ((4, 4), (5, 4)),
    ((4, 5), (4, 6)),
    ((4, 9), (5, 9)),
    ((5, 0), (5, 1)),
    ((5, 0), (6, 0)),
    ((5, 3), (5, 4)),
    ((5, 5), (5, 6)),
    ((5, 5), (6, 5)),
    ((5, 7), (5, 8)),
    ((5, 7), (6, 7)),
    ((5, 8), (6, 8)),
    ((5, 9), (6, 9)),
    ((6, 0), (6, 1)),
    ((6, 0), (7, 0)),
    ((6, 1), (7, 1)),
    ((6, 2), (6, 3)),
    ((6, 2), (7, 2)),
    ((6, 3), (6, 4)),
    ((6, 3), (7, 3)),
    ((6, 4), (6, 5)),
    ((6, 5), (6, 6)),
    ((6, 6), (6, 7)),
    ((6, 9), (7, 9)),
    ((7, 0), (8, 0)),
    ((7, 1), (7, 2)),
    ((7, 2), (8, 2)),
    ((7, 3), (7, 4)),
    ((7, 4), (7, 5)),
    ((7, 4), (8, 4)),
    ((7, 5), (7, 6)),
    ((7, 5), (8, 5)),
    ((7, 6), (7, 7)),
    ((7, 6), (8, 6)),
    ((7, 7), (7, 8)),
    ((7, 8), (8, 8)),
    ((8, 0), (8, 1)),
    ((8, 1), (9, 1)),
    ((8, 2), (8, 3)),
    ((8, 2), (9, 2)),
    ((8, 4), (9, 4)),
    ((8, 6), (8, 7)),
    ((8, 7), (9, 7)),
    ((8, 8), (8, 9)),
    ((8, 9), (9, 9)),
    ((9, 0), (9, 1)),
    ((9, 3), (9, 4)),
    ((9, 4), (9, 5)),
    ((9, 5), (9, 6)),
    ((9, 8), (9, 9)),
];

/// A wall: the closed segment from `a` to `b` (axis-aligned, unit length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end `(x, y)`.
    pub a: [f64; 2],
    /// The other end `(x, y)`.
    pub b: [f64; 2],
}

/// The maze layout: which neighbouring cells are connected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MazeMap {
    /// `east[x][y]`: opening between `(x, y)` and `(x + 1, y)`.
    east: [[bool; SIZE]; SIZE],
    /// `north[x][y]`: opening between `(x, y)` and `(x, y + 1)`.
    north: [[bool; SIZE]; SIZE],
}

impl Default for MazeMap {
    fn default() -> Self {
        Self::square_large()
    }
}

impl MazeMap {
    /// The "square_large" layout built from [`OPENINGS`].
    pub fn square_large() -> Self {
        let mut m = MazeMap {
            east: [[false; SIZE]; SIZE],
            north: [[false; SIZE]; SIZE],
        };
        for &(a, b) in OPENINGS.iter() {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            if lo.1 == hi.1 && lo.0 + 1 == hi.0 {
                m.east[lo.0][lo.1] = true;
            } else if lo.0 == hi.0 && lo.1 + 1 == hi.1 {
                m.north[lo.0][lo.1] = true;
            } else {
                unreachable!("OPENINGS holds only neighbouring cells");
            }
        }
        m
    }

    /// Whether `a` and `b` are neighbouring cells of the maze with an opening between them
    /// (false for non-neighbours and cells outside the maze).
    pub fn is_open(&self, a: Cell, b: Cell) -> bool {
        if a.0 >= SIZE || a.1 >= SIZE || b.0 >= SIZE || b.1 >= SIZE {
            return false;
        }
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        if lo.1 == hi.1 && lo.0 + 1 == hi.0 {
            self.east[lo.0][lo.1]
        } else if lo.0 == hi.0 && lo.1 + 1 == hi.1 {
            self.north[lo.0][lo.1]
        } else {
            false
        }
    }

    /// Whether a step from cell `(i, j)` by `(di, dj)` (one of them ±1, the other 0)
    /// passes through an opening; false when either cell is outside the maze.
    fn open_step(&self, i: i32, j: i32, di: i32, dj: i32) -> bool {
        let (ni, nj) = (i + di, j + dj);
        let inside = |v: i32| (0..SIZE as i32).contains(&v);
        if !(inside(i) && inside(j) && inside(ni) && inside(nj)) {
            return false;
        }
        self.is_open((i as usize, j as usize), (ni as usize, nj as usize))
    }

    /// All walls as unit segments: interior edges without an opening and the border.
    pub fn walls(&self) -> Vec<Segment> {
        let mut w = Vec::new();
        for i in 0..=SIZE {
            for j in 0..SIZE {
                // Vertical edge at x = i - 0.5 between y = j - 0.5 and j + 0.5.
                let wall = i == 0 || i == SIZE || !self.east[i - 1][j];
                if wall {
                    let x = i as f64 - 0.5;
                    w.push(Segment {
                        a: [x, j as f64 - 0.5],
                        b: [x, j as f64 + 0.5],
                    });
                }
            }
        }
        for j in 0..=SIZE {
            for i in 0..SIZE {
                let wall = j == 0 || j == SIZE || !self.north[i][j - 1];
                if wall {
                    let y = j as f64 - 0.5;
                    w.push(Segment {
                        a: [i as f64 - 0.5, y],
                        b: [i as f64 + 0.5, y],
                    });
                }
            }
        }
        w
    }

    /// The cell containing `(x, y)` (a point on a cell boundary belongs to the cell above
    /// / right of it, except on the top / right border); `None` outside the extent or NaN.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<Cell> {
        let inside = |v: f64| (EXTENT_LOW..=EXTENT_HIGH).contains(&v);
        if !(inside(x) && inside(y)) {
            return None;
        }
        Some((
            axis_cell(x, 0.0).clamp(0, SIZE as i32 - 1) as usize,
            axis_cell(y, 0.0).clamp(0, SIZE as i32 - 1) as usize,
        ))
    }

    /// A start position: uniform on cell (0, 0), kept when a probe move of
    /// [`START_MARGIN`] per axis towards the sign of its offset reaches its end without a
    /// wall contact (the release's `sample_start`). Probes draw no random numbers.
    pub fn sample_start<R: rand::Rng>(&self, rng: &mut R) -> [f64; 2] {
        // Probes that touch a wall are rejected whatever their push-back, so they use a
        // fixed stream of their own.
        let mut probe_rng = crate::rng::stream(0, "pointmaze-start-probe");
        loop {
            let p = [rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5)];
            let d = [START_MARGIN * sign(p[0]), START_MARGIN * sign(p[1])];
            let q = self.move_point(p, d, &mut probe_rng);
            let target = [p[0] + d[0], p[1] + d[1]];
            if (q[0] - target[0]).abs() + (q[1] - target[1]).abs() == 0.0 {
                return p;
            }
        }
    }

    /// Moves the point `p` by the displacement `d` (already clipped) with the wall
    /// contacts described in the module docs; push-backs are drawn from `rng`. `p` must lie
    /// in the extent. Returns the new position, strictly inside a cell.
    pub fn move_point<R: rand::Rng>(&self, p: [f64; 2], d: [f64; 2], rng: &mut R) -> [f64; 2] {
        let n = SIZE as i32;
        let mut ci = axis_cell(p[0], d[0]).clamp(0, n - 1);
        let mut cj = axis_cell(p[1], d[1]).clamp(0, n - 1);
        let mut base = [
            p[0].clamp(ci as f64 - 0.5, ci as f64 + 0.5),
            p[1].clamp(cj as f64 - 0.5, cj as f64 + 0.5),
        ];
        let mut d = d;
        let mut contacts = 0usize;
        let push = |rng: &mut R| rng.gen_range(0.0..MAX_PUSHBACK);
        'segments: loop {
            if d[0] == 0.0 && d[1] == 0.0 {
                break;
            }
            let sx: i32 = if d[0] > 0.0 {
                1
            } else if d[0] < 0.0 {
                -1
            } else {
                0
            };
            let sy: i32 = if d[1] > 0.0 {
                1
            } else if d[1] < 0.0 {
                -1
            } else {
                0
            };
            loop {
                // Parameters of the next boundary crossings along x and y.
                let tx = if sx == 0 {
                    f64::INFINITY
                } else {
                    let line = ci as f64 + 0.5 * sx as f64;
                    ((line - base[0]) / d[0]).max(0.0)
                };
                let ty = if sy == 0 {
                    f64::INFINITY
                } else {
                    let line = cj as f64 + 0.5 * sy as f64;
                    ((line - base[1]) / d[1]).max(0.0)
                };
                let t = tx.min(ty);
                if t > 1.0 {
                    // No more boundaries: the segment ends inside the current cell.
                    base = [base[0] + d[0], base[1] + d[1]];
                    break 'segments;
                }
                let line_x = ci as f64 + 0.5 * sx as f64;
                let line_y = cj as f64 + 0.5 * sy as f64;
                let (hit_x, hit_y);
                if tx == ty {
                    // Exactly through a grid vertex.
                    let ex = self.open_step(ci, cj, sx, 0);
                    let ey = self.open_step(ci, cj, 0, sy);
                    let via_b = ex && self.open_step(ci + sx, cj, 0, sy);
                    let via_c = ey && self.open_step(ci, cj + sy, sx, 0);
                    if via_b || via_c {
                        ci += sx;
                        cj += sy;
                        continue;
                    }
                    if ex != ey {
                        // One straight wall through the vertex blocks.
                        hit_x = !ex;
                        hit_y = !ey;
                    } else {
                        // A corner (of this cell or of the diagonal one).
                        hit_x = true;
                        hit_y = true;
                    }
                } else if tx < ty {
                    if self.open_step(ci, cj, sx, 0) {
                        ci += sx;
                        continue;
                    }
                    hit_x = true;
                    hit_y = false;
                } else {
                    if self.open_step(ci, cj, 0, sy) {
                        cj += sy;
                        continue;
                    }
                    hit_x = false;
                    hit_y = true;
                }
                // Contact at parameter t: stop on the wall, push back into the cell.
                let (lo_x, hi_x) = (ci as f64 - 0.5, ci as f64 + 0.5);
                let (lo_y, hi_y) = (cj as f64 - 0.5, cj as f64 + 0.5);
                let mut q = [
                    (base[0] + t * d[0]).clamp(lo_x, hi_x),
                    (base[1] + t * d[1]).clamp(lo_y, hi_y),
                ];
                let rest = 1.0 - t;
                let mut nd = [rest * d[0], rest * d[1]];
                contacts += 1;
                if contacts > MAX_SLIDES {
                    // The release's last contact: stop on the wall, no push-back (the
                    // final clamp keeps the point inside its cell).
                    base = q;
                    break 'segments;
                }
                if hit_x {
                    q[0] = pushed_back(line_x, sx, push(rng));
                    nd[0] = 0.0;
                }
                if hit_y {
                    q[1] = pushed_back(line_y, sy, push(rng));
                    nd[1] = 0.0;
                }
                base = q;
                d = nd;
                continue 'segments;
            }
        }
        // Clamp into the tracked cell and off its boundary.
        let out = [strictly_inside(base[0], ci), strictly_inside(base[1], cj)];
        debug_assert!(
            self.cell_of(out[0], out[1]) == Some((ci as usize, cj as usize))
                && out[0] > ci as f64 - 0.5
                && out[0] < ci as f64 + 0.5
                && out[1] > cj as f64 - 0.5
                && out[1] < cj as f64 + 0.5,
            "PointMaze invariant broken: {out:?} not strictly inside cell ({ci}, {cj})"
        );
        out
    }
}

/// Index of the cell along one axis containing `v`, for a motion of sign `dir`: on a
/// boundary the cell the motion goes into (for `dir == 0`, the upper one). Robust to the
/// rounding of `v + 0.5`.
fn axis_cell(v: f64, dir: f64) -> i32 {
    let mut c = (v + 0.5).floor() as i32;
    if dir < 0.0 {
        // Cell (c - 0.5, c + 0.5].
        while v <= c as f64 - 0.5 {
            c -= 1;
        }
        while v > c as f64 + 0.5 {
            c += 1;
        }
    } else {
        // Cell [c - 0.5, c + 0.5).
        while v < c as f64 - 0.5 {
            c -= 1;
        }
        while v >= c as f64 + 0.5 {
            c += 1;
        }
    }
    c
}

/// The coordinate `eps` back from the wall line `line` reached moving in direction `s`,
/// strictly on the near side of it.
fn pushed_back(line: f64, s: i32, eps: f64) -> f64 {
    if s > 0 {
        let v = line - eps;
        if v < line {
            v
        } else {
            next_down(line)
        }
    } else {
        let v = line + eps;
        if v > line {
            v
        } else {
            next_up(line)
        }
    }
}

/// `v` clamped strictly inside cell `c`'s interval `(c - 0.5, c + 0.5)`.
fn strictly_inside(v: f64, c: i32) -> f64 {
    let (lo, hi) = (c as f64 - 0.5, c as f64 + 0.5);
    if v <= lo {
        next_up(lo)
    } else if v >= hi {
        next_down(hi)
    } else {
        v
    }
}

/// numpy's `sign`: -1, 0 or 1.
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The next float above a finite `v`.
fn next_up(v: f64) -> f64 {
    if v == 0.0 {
        return f64::from_bits(1);
    }
    let b = v.to_bits();
    f64::from_bits(if v > 0.0 { b + 1 } else { b - 1 })
}

/// The next float below a finite `v`.
fn next_down(v: f64) -> f64 {
    -next_up(-v)
}

/// The PointMaze task.
pub struct PointMaze {
    spec: EnvSpec,
    map: MazeMap,
    rng: Rng,
    pos: [f64; 2],
}

impl PointMaze {
    /// A new maze (generator seeded with 0 until the first seeded reset), placed at the
    /// centre of the start cell.
    pub fn new() -> Self {
        let map = MazeMap::square_large();
        let floor_plan = FloorPlan {
            extent: [EXTENT_LOW, EXTENT_HIGH, EXTENT_LOW, EXTENT_HIGH],
            walls: map
                .walls()
                .iter()
                .map(|w| [w.a[0], w.a[1], w.b[0], w.b[1]])
                .collect(),
            grid_side: COVERAGE_CELLS,
        };
        PointMaze {
            spec: EnvSpec {
                name: "pointmaze".into(),
                obs_dim: 2,
                act_dim: 2,
                action_low: vec![-MAX_ACTION; 2],
                action_high: vec![MAX_ACTION; 2],
                obs_low: Some(vec![EXTENT_LOW; 2]),
                obs_high: Some(vec![EXTENT_HIGH; 2]),
                max_episode_steps: DEFAULT_MAX_STEPS,
                goal_directed: true,
                state_names: vec!["x".into(), "y".into()],
                floor_plan: Some(floor_plan),
            },
            map,
            rng: seeded(0),
            pos: [0.0, 0.0],
        }
    }

    /// The layout (openings, walls, cell lookup).
    pub fn map(&self) -> &MazeMap {
        &self.map
    }

    /// Whether neighbouring cells `a` and `b` are connected by an opening.
    pub fn is_open(&self, a: Cell, b: Cell) -> bool {
        self.map.is_open(a, b)
    }

    /// All wall segments (unit length, border included), for plots.
    pub fn walls(&self) -> Vec<Segment> {
        self.map.walls()
    }

    /// The maze's extent `([x_low, y_low], [x_high, y_high])`.
    pub fn extent() -> ([f64; 2], [f64; 2]) {
        ([EXTENT_LOW; 2], [EXTENT_HIGH; 2])
    }

    /// The current position `(x, y)`.
    pub fn position(&self) -> [f64; 2] {
        self.pos
    }

    /// Whether `p` is within [`GOAL_RADIUS`] of [`GOAL`].
    pub fn at_goal(p: [f64; 2]) -> bool {
        let (dx, dy) = (p[0] - GOAL[0], p[1] - GOAL[1]);
        (dx * dx + dy * dy).sqrt() <= GOAL_RADIUS
    }
}

fn seeded(seed: u64) -> Rng {
    crate::rng::stream(seed, "pointmaze")
}

impl Default for PointMaze {
    fn default() -> Self {
        Self::new()
    }
}

/// Clips one action component; NaN counts as 0.
fn clip(a: f64, bound: f64) -> f64 {
    if a.is_nan() {
        0.0
    } else {
        a.clamp(-bound, bound)
    }
}

impl Env for PointMaze {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn save_state(&self, out: &mut crate::persist::Encoder) {
        out.rng(&self.rng);
    }
    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        self.rng = inp.rng()?;
        Ok(())
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(s) = seed {
            self.rng = seeded(s);
        }
        self.pos = self.map.sample_start(&mut self.rng);
        self.pos.to_vec()
    }

    fn step(&mut self, action: &[f64]) -> StepResult {
        assert_eq!(action.len(), 2, "PointMaze takes 2-D actions");
        let d = [clip(action[0], MAX_ACTION), clip(action[1], MAX_ACTION)];
        self.pos = self.map.move_point(self.pos, d, &mut self.rng);
        let success = Self::at_goal(self.pos);
        StepResult {
            obs: self.pos.to_vec(),
            reward: if success { 1.0 } else { 0.0 },
            terminated: success,
            truncated: false,
            success,
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        // Any point of the maze's extent is allowed, including points on wall lines.
        let inside = (EXTENT_LOW, EXTENT_HIGH);
        check_state(&self.spec, state, &[inside, inside])?;
        self.pos = [state[0], state[1]];
        Ok(self.pos.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_cell_handles_boundaries() {
        assert_eq!(axis_cell(0.5, 1.0), 1);
        assert_eq!(axis_cell(0.5, -1.0), 0);
        assert_eq!(axis_cell(0.5, 0.0), 1);
        assert_eq!(axis_cell(next_down(0.5), 1.0), 0);
        assert_eq!(axis_cell(next_up(-0.5), -1.0), 0);
        assert_eq!(axis_cell(-0.5, -1.0), -1);
        assert_eq!(axis_cell(9.5, 1.0), 10);
    }

    #[test]
    fn next_float_helpers() {
        assert!(next_up(0.5) > 0.5 && next_down(0.5) < 0.5);
        assert_eq!(next_down(next_up(9.5)), 9.5);
        assert!(next_up(-0.5) > -0.5);
    }
}
