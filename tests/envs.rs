//! Tests of the PointMaze and MountainCar tasks against independent references: the ASCII
//! map, hand-worked collisions, a sampled-path legality check, and Gym's MountainCar
//! equations written out here.

use doie::env::mountain_car::MountainCar;
use doie::env::point_maze::{
    MazeMap, PointMaze, EXTENT_HIGH, EXTENT_LOW, MAX_ACTION, MAX_PUSHBACK, OPENINGS, SIZE,
};
use doie::env::{make_env, Env, EnvError, TaskOptions};
use rand::{Rng, SeedableRng};
use std::collections::{HashSet, VecDeque};

const ASCII: &str = "\
+---+---+---+---+---+---+---+---+---+---+
|   |                           |       |
+   +---+   +---+---+---+---+---+   +   +
|       |   |       |       |       |   |
+---+   +   +   +---+   +---+   +---+---+
|   |       |       |       |   |       |
+   +---+   +   +---+---+   +   +   +---+
|       |   |   |   |   |   |       |   |
+---+   +   +   +   +   +   +   +---+   +
|   |       |       |       |       |   |
+   +   +---+   +---+---+   +   +---+   +
|                       |   |           |
+---+   +---+---+---+   +   +   +---+   +
|   |   |   |   |   |   |       |   |   |
+   +   +   +   +   +---+   +---+   +---+
|           |   |       |               |
+   +   +---+   +   +---+---+   +---+---+
|   |   |               |       |       |
+   +---+   +   +---+   +   +---+   +   +
|           |       |               |   |
+---+---+---+---+---+---+---+---+---+---+";

/// Openings read from the ASCII map: (x, y) -> east open, north open.
fn ascii_openings() -> HashSet<((usize, usize), (usize, usize))> {
    let lines: Vec<&[u8]> = ASCII.lines().map(|l| l.as_bytes()).collect();
    assert_eq!(lines.len(), 21);
    let mut set = HashSet::new();
    for y in 0..SIZE {
        let row = lines[2 * (9 - y) + 1];
        let below = lines[2 * (9 - y) + 2];
        for x in 0..SIZE {
            if x + 1 < SIZE && row[4 * (x + 1)] == b' ' {
                set.insert(((x, y), (x + 1, y)));
            }
            if y > 0 && below[4 * x + 2] == b' ' {
                set.insert(((x, y - 1), (x, y)));
            }
        }
    }
    set
}

#[test]
fn opening_list_matches_the_ascii_map() {
    let ascii = ascii_openings();
    let listed: HashSet<_> = OPENINGS.iter().copied().collect();
    assert_eq!(listed.len(), 99, "no duplicates in the list");
    assert_eq!(ascii, listed);
    let m = MazeMap::square_large();
    for x in 0..SIZE {
        for y in 0..SIZE {
            if x + 1 < SIZE {
                let o = ascii.contains(&((x, y), (x + 1, y)));
                assert_eq!(m.is_open((x, y), (x + 1, y)), o);
                assert_eq!(m.is_open((x + 1, y), (x, y)), o, "symmetric");
            }
            if y + 1 < SIZE {
                let o = ascii.contains(&((x, y), (x, y + 1)));
                assert_eq!(m.is_open((x, y), (x, y + 1)), o);
            }
        }
    }
    assert!(!m.is_open((0, 0), (1, 1)), "diagonals are never open");
    assert!(!m.is_open((0, 0), (0, 0)));
    assert!(!m.is_open((9, 9), (10, 9)), "outside the maze");
}

#[test]
fn maze_is_perfect() {
    let m = MazeMap::square_large();
    let mut seen = vec![vec![false; SIZE]; SIZE];
    let mut q = VecDeque::from([(0usize, 0usize)]);
    seen[0][0] = true;
    let mut reached = 1;
    while let Some((x, y)) = q.pop_front() {
        let nbrs = [
            (x.wrapping_sub(1), y),
            (x + 1, y),
            (x, y.wrapping_sub(1)),
            (x, y + 1),
        ];
        for n in nbrs {
            if n.0 < SIZE && n.1 < SIZE && m.is_open((x, y), n) && !seen[n.0][n.1] {
                seen[n.0][n.1] = true;
                reached += 1;
                q.push_back(n);
            }
        }
    }
    assert_eq!(reached, 100, "connected");
    // Connected with exactly n - 1 edges: a tree, so no cycles.
    assert_eq!(OPENINGS.len(), 99);
    for &(a, b) in OPENINGS.iter() {
        let d = a.0.abs_diff(b.0) + a.1.abs_diff(b.1);
        assert_eq!(d, 1, "{a:?}-{b:?} are neighbours");
    }
}

#[test]
fn walls_are_exactly_the_closed_edges() {
    let m = MazeMap::square_large();
    let walls = m.walls();
    // 2 * 10 * 11 unit edges in total, 99 of them open.
    assert_eq!(walls.len(), 2 * SIZE * (SIZE + 1) - 99);
    for w in &walls {
        let len = (w.a[0] - w.b[0]).abs() + (w.a[1] - w.b[1]).abs();
        assert_eq!(len, 1.0);
        // The two cells the edge separates must not be connected.
        let (mx, my) = ((w.a[0] + w.b[0]) / 2.0, (w.a[1] + w.b[1]) / 2.0);
        let (c1, c2) = if w.a[0] == w.b[0] {
            ((mx - 0.5, my), (mx + 0.5, my))
        } else {
            ((mx, my - 0.5), (mx, my + 0.5))
        };
        let cell = |p: (f64, f64)| {
            if p.0 < 0.0 || p.1 < 0.0 || p.0 > 9.0 || p.1 > 9.0 {
                None
            } else {
                Some((p.0.round() as usize, p.1.round() as usize))
            }
        };
        if let (Some(a), Some(b)) = (cell(c1), cell(c2)) {
            assert!(!m.is_open(a, b), "wall {w:?} over an opening");
        }
    }
    let env = PointMaze::new();
    assert_eq!(env.walls(), walls);
    assert_eq!(PointMaze::extent(), ([-0.5, -0.5], [9.5, 9.5]));
}

fn maze_at(x: f64, y: f64) -> PointMaze {
    let mut e = PointMaze::new();
    e.reset(Some(3));
    e.set_state(&[x, y]).unwrap();
    e
}

fn within_pushback(v: f64, wall: f64) -> bool {
    let d = (v - wall).abs();
    d > 0.0 && d < MAX_PUSHBACK
}

#[test]
fn straight_move_into_a_wall_stops_within_the_push_back() {
    for seed in 0..50 {
        // Left border from the centre of (0, 0).
        let mut e = maze_at(0.0, 0.0);
        e.reset(Some(seed));
        e.set_state(&[0.0, 0.0]).unwrap();
        let o = e.step(&[-0.95, 0.0]).obs;
        assert!(within_pushback(o[0], -0.5), "{o:?}");
        assert_eq!(o[1], 0.0);
        // Interior wall between (0, 1) and (1, 1) at x = 0.5.
        e.set_state(&[0.0, 1.0]).unwrap();
        let o = e.step(&[0.9, 0.0]).obs;
        assert!(within_pushback(o[0], 0.5) && o[0] < 0.5, "{o:?}");
        assert_eq!(o[1], 1.0);
        // Interior wall between (1, 0) and (1, 1) at y = 0.5, approached from above.
        e.set_state(&[1.0, 1.0]).unwrap();
        let o = e.step(&[0.0, -0.9]).obs;
        assert!(within_pushback(o[1], 0.5) && o[1] > 0.5, "{o:?}");
        assert_eq!(o[0], 1.0);
    }
}

#[test]
fn actions_are_clipped() {
    let mut e = maze_at(0.0, 0.0);
    // (0,0) -> (0,1) open: moving up by 5 is a move by 0.95.
    let o = e.step(&[0.0, 5.0]).obs;
    assert_eq!(o, vec![0.0, 0.95]);
    let o = e.step(&[f64::NAN, -0.5]).obs;
    assert_eq!(o[0], 0.0);
    assert!((o[1] - 0.45).abs() < 1e-12);
}

#[test]
fn sliding_keeps_the_parallel_component() {
    // From (0,0) towards the left border: contact at t = 0.5/0.95, then slide up.
    let mut e = maze_at(0.0, 0.0);
    let o = e.step(&[-0.95, 0.3]).obs;
    assert!(within_pushback(o[0], -0.5), "{o:?}");
    assert!((o[1] - 0.3).abs() < 1e-12, "{o:?}");
    // Along the wall x = 0.5 (right of (0,1)): slide down into (0,0) through the opening.
    let mut e = maze_at(0.3, 1.2);
    let o = e.step(&[0.6, -0.9]).obs;
    // Contact at t = 1/3 (y = 0.9), then the remaining y motion -0.6 continues: y = 0.3.
    assert!(within_pushback(o[0], 0.5) && o[0] < 0.5, "{o:?}");
    assert!((o[1] - 0.3).abs() < 1e-12, "{o:?}");
}

#[test]
fn corners_stop_both_components() {
    for seed in 0..20 {
        // Exactly into the bottom-left corner of (0, 0).
        let mut e = maze_at(0.0, 0.0);
        e.reset(Some(seed));
        e.set_state(&[0.0, 0.0]).unwrap();
        let o = e.step(&[-0.95, -0.95]).obs;
        assert!(
            within_pushback(o[0], -0.5) && within_pushback(o[1], -0.5),
            "{o:?}"
        );
        // Near the corner: left wall first (y = -0.4 there), then the slide reaches the floor.
        e.set_state(&[0.0, 0.1]).unwrap();
        let o = e.step(&[-0.95, -0.95]).obs;
        assert!(
            within_pushback(o[0], -0.5) && within_pushback(o[1], -0.5),
            "{o:?}"
        );
        // Through the vertex (0.5, 0.5) exactly: (1,1) is closed towards (0,1) and (1,0), so
        // the corner of the diagonal cell stops the point in (0,0).
        e.set_state(&[0.3, 0.3]).unwrap();
        let o = e.step(&[0.4, 0.4]).obs;
        assert!(within_pushback(o[0], 0.5) && o[0] < 0.5, "{o:?}");
        assert!(within_pushback(o[1], 0.5) && o[1] < 0.5, "{o:?}");
    }
}

#[test]
fn wall_ends_and_vertices_let_open_routes_pass() {
    // Beside the lower end of the wall x = 0.5 (y in [0.5, 1.5]): the opening below passes.
    let mut e = maze_at(0.2, 0.3);
    let o = e.step(&[0.6, 0.0]).obs;
    assert!((o[0] - 0.8).abs() < 1e-12 && o[1] == 0.3, "{o:?}");
    // Just above the end: blocked.
    e.set_state(&[0.2, 0.6]).unwrap();
    let o = e.step(&[0.6, 0.0]).obs;
    assert!(within_pushback(o[0], 0.5), "{o:?}");
    // Exactly through the vertex (1.5, 0.5): (1,0)->(2,0)->(2,1) is open even though the
    // walls around (1,1) meet at that vertex: the point passes.
    e.set_state(&[1.3, 0.3]).unwrap();
    let o = e.step(&[0.4, 0.4]).obs;
    assert!(
        (o[0] - 1.7).abs() < 1e-12 && (o[1] - 0.7).abs() < 1e-12,
        "{o:?}"
    );
    // Exactly through (1.5, 7.5) from (1,8) towards (2,7): the edge (1,8)|(2,8) is a wall
    // but the route (1,8) -> (1,7) -> (2,7) is open: the point passes.
    e.set_state(&[1.375, 7.75]).unwrap();
    let o = e.step(&[0.375, -0.75]).obs;
    assert_eq!(o, vec![1.75, 7.0]);
}

#[test]
fn long_moves_pass_openings_and_stop_at_the_next_wall() {
    // (1,0) -> (2,0) -> (2,1): crosses x = 1.5 then y = 0.5, both open.
    let mut e = maze_at(1.2, 0.1);
    let o = e.step(&[0.9, 0.9]).obs;
    assert!(
        (o[0] - 2.1).abs() < 1e-12 && (o[1] - 1.0).abs() < 1e-12,
        "{o:?}"
    );
    // Through the opening x = 1.5, then the floor stops y and x slides on: x = 2.3.
    e.set_state(&[1.4, 0.0]).unwrap();
    let o = e.step(&[0.9, -0.6]).obs;
    assert!((o[0] - 2.3).abs() < 1e-12, "{o:?}");
    assert!(within_pushback(o[1], -0.5), "{o:?}");
    // Up through (0,0) -> (0,1) at t = 1/3, then the wall x = 0.5 of (0,1) stops x at
    // t = 1/2 (the edge x = 0.5 of (0,0) below is open); y slides on to 0.9.
    e.set_state(&[0.2, 0.3]).unwrap();
    let o = e.step(&[0.6, 0.6]).obs;
    assert!(within_pushback(o[0], 0.5) && o[0] < 0.5, "{o:?}");
    assert!((o[1] - 0.9).abs() < 1e-12, "{o:?}");
}

#[test]
fn goal_test_at_the_radius() {
    // The float nearest below 9 - 0.15 whose distance to the goal is at most 0.15.
    let mut x: f64 = 9.0 - 0.15;
    while 9.0 - x > 0.15 {
        x = f64::from_bits(x.to_bits() + 1);
    }
    let mut e = maze_at(x, 9.0);
    let r = e.step(&[0.0, 0.0]);
    assert!(
        r.success && r.terminated && !r.truncated && r.reward == 1.0,
        "{r:?}"
    );
    let mut e = maze_at(9.0, 9.0 - 0.151);
    let r = e.step(&[0.0, 0.0]);
    assert!(
        !r.success && !r.terminated && !r.truncated && r.reward == 0.0,
        "{r:?}"
    );
    // Reaching it by a move.
    let mut e = maze_at(9.0, 8.5);
    let r = e.step(&[0.0, 0.4]);
    assert!(r.success && r.reward == 1.0);
}

#[test]
fn start_distribution_and_seeding() {
    // The release's sampler: uniform on the start cell's area at least 0.05 from its
    // walls along the probe, i.e. [-0.45, 0.5]^2 minus the top-right corner
    // (0.45, 0.5]^2: area 0.95^2 - 0.05^2 = 0.9.
    let mut e = PointMaze::new();
    let mut starts = Vec::new();
    for seed in 0..20000 {
        let o = e.reset(Some(seed));
        assert!(
            o[0] >= -0.45 && o[0] <= 0.5 && o[1] >= -0.45 && o[1] <= 0.5,
            "{o:?}"
        );
        assert!(!(o[0] > 0.45 && o[1] > 0.45), "{o:?} in the corner");
        starts.push(o);
    }
    // Uniform: the strip x in (0.45, 0.5], y <= 0.45 holds 0.05 * 0.9 / 0.9 = 5%, the
    // quarter x < 0 and y < 0 holds 0.45^2 / 0.9 = 22.5%; within 5 standard errors.
    let n = starts.len() as f64;
    let share = |f: &dyn Fn(&Vec<f64>) -> bool| starts.iter().filter(|o| f(o)).count() as f64 / n;
    for (got, p) in [
        (share(&|o| o[0] > 0.45), 0.05),
        (share(&|o| o[1] > 0.45), 0.05),
        (share(&|o| o[0] < 0.0 && o[1] < 0.0), 0.225),
    ] {
        let se = (p * (1.0 - p) / n).sqrt();
        assert!((got - p).abs() < 5.0 * se, "share {got} vs {p}");
    }
    let max_x = starts.iter().map(|o| o[0]).fold(f64::MIN, f64::max);
    let min_y = starts.iter().map(|o| o[1]).fold(f64::MAX, f64::min);
    assert!(max_x > 0.49 && min_y < -0.44);
    let a = e.reset(Some(17));
    let b = e.reset(None);
    let c = e.reset(Some(17));
    assert_eq!(a, c);
    assert_ne!(a, b, "None continues the stream");
    // Same seed and actions: same trajectory (push-backs included).
    let run = |e: &mut PointMaze| {
        e.reset(Some(5));
        (0..30)
            .map(|_| e.step(&[-0.9, -0.7]).obs)
            .collect::<Vec<_>>()
    };
    let mut f = PointMaze::new();
    assert_eq!(run(&mut e), run(&mut f));
}

#[test]
fn set_state_validates() {
    let mut e = PointMaze::new();
    for bad in [
        vec![0.0],
        vec![0.0, 0.0, 0.0],
        vec![f64::NAN, 0.0],
        vec![0.0, -0.6],
        vec![9.6, 0.0],
        vec![f64::INFINITY, 1.0],
    ] {
        match e.set_state(&bad) {
            Err(EnvError::InvalidState { task, reason }) => {
                assert_eq!(task, "pointmaze");
                assert!(reason.contains("[-0.5, 9.5]") || reason.contains("2 values"));
            }
            other => panic!("{bad:?} accepted: {other:?}"),
        }
    }
    // On a wall line (x = 0.5 between (0,1) and (1,1)) and on the border: accepted.
    assert_eq!(e.set_state(&[0.5, 1.0]).unwrap(), vec![0.5, 1.0]);
    let o = e.step(&[0.3, 0.0]).obs;
    assert!((o[0] - 0.8).abs() < 1e-12, "leaves to the right: {o:?}");
    e.set_state(&[0.5, 1.0]).unwrap();
    let o = e.step(&[-0.3, 0.0]).obs;
    assert!((o[0] - 0.2).abs() < 1e-12, "leaves to the left: {o:?}");
    e.set_state(&[9.5, 9.5]).unwrap();
    let o = e.step(&[0.5, 0.5]).obs;
    assert!(
        within_pushback(o[0], 9.5) && within_pushback(o[1], 9.5),
        "{o:?}"
    );
}

// ---- An independent legality check of the motion ----------------------------------

fn cell_at(m: &MazeMap, p: [f64; 2]) -> (usize, usize) {
    let _ = m;
    // Cell [c - 0.5, c + 0.5) containing v (checked exactly: v + 0.5 may round up).
    let c = |v: f64| {
        let mut c = (v + 0.5).floor() as i64;
        if v < c as f64 - 0.5 {
            c -= 1;
        }
        if v >= c as f64 + 0.5 {
            c += 1;
        }
        c.clamp(0, 9) as usize
    };
    (c(p[0]), c(p[1]))
}

/// Whether the straight path from `a` (at parameter `ta`) to `b` (at `tb`) along
/// `p + t d` moves between cells only through openings (bisecting diagonal jumps).
fn legal(m: &MazeMap, p: [f64; 2], d: [f64; 2], ta: f64, tb: f64, depth: u32) -> bool {
    let at = |t: f64| [p[0] + t * d[0], p[1] + t * d[1]];
    let (ca, cb) = (cell_at(m, at(ta)), cell_at(m, at(tb)));
    let dist = ca.0.abs_diff(cb.0) + ca.1.abs_diff(cb.1);
    if dist == 0 {
        return true;
    }
    // Through a vertex: one route around it must be open.
    let diagonal_ok = |ca: (usize, usize), cb: (usize, usize)| {
        let b = (cb.0, ca.1);
        let c = (ca.0, cb.1);
        (m.is_open(ca, b) && m.is_open(b, cb)) || (m.is_open(ca, c) && m.is_open(c, cb))
    };
    let near_vertex = |q: [f64; 2]| {
        q.iter()
            .all(|v| ((v + 0.5) - (v + 0.5).round()).abs() < 1e-9)
    };
    if dist == 1 {
        if m.is_open(ca, cb) {
            return true;
        }
        // A straight path between neighbours crosses their common edge, unless it passes
        // exactly through a vertex, where rounding may put a sample on either side: judge
        // such a passage by the cells just before and after the vertex.
        if tb - ta < 1e-6 && (near_vertex(at(ta)) || near_vertex(at(tb))) {
            let (c0, c1) = (cell_at(m, at(ta - 1e-6)), cell_at(m, at(tb + 1e-6)));
            let d01 = c0.0.abs_diff(c1.0) + c0.1.abs_diff(c1.1);
            return match d01 {
                0 => true,
                1 => m.is_open(c0, c1),
                2 if c0.0 != c1.0 => diagonal_ok(c0, c1),
                _ => false,
            };
        }
        if tb - ta < 1e-6 {
            return false;
        }
    }
    if depth > 60 || tb - ta < 1e-15 {
        return dist == 2 && ca.0 != cb.0 && ca.1 != cb.1 && diagonal_ok(ca, cb);
    }
    let tm = 0.5 * (ta + tb);
    legal(m, p, d, ta, tm, depth + 1) && legal(m, p, d, tm, tb, depth + 1)
}

/// Whether the closed segment p-q touches the closed axis-aligned wall segment.
fn touches(p: [f64; 2], q: [f64; 2], w: &doie::env::point_maze::Segment) -> bool {
    let (ax, ay) = if w.a[0] == w.b[0] { (0, 1) } else { (1, 0) };
    let line = w.a[ax];
    let (lo, hi) = (w.a[ay].min(w.b[ay]), w.a[ay].max(w.b[ay]));
    let (u0, u1) = (p[ax] - line, q[ax] - line);
    if u0 == 0.0 && u1 == 0.0 {
        let (s0, s1) = (p[ay].min(q[ay]), p[ay].max(q[ay]));
        return s1 >= lo && s0 <= hi;
    }
    if (u0 > 0.0 && u1 > 0.0) || (u0 < 0.0 && u1 < 0.0) {
        return false;
    }
    let t = u0 / (u0 - u1);
    let s = p[ay] + t * (q[ay] - p[ay]);
    s >= lo - 1e-12 && s <= hi + 1e-12
}

fn connected_in_box(m: &MazeMap, a: (usize, usize), b: (usize, usize)) -> bool {
    let (x0, x1) = (a.0.min(b.0), a.0.max(b.0));
    let (y0, y1) = (a.1.min(b.1), a.1.max(b.1));
    let mut seen = HashSet::from([a]);
    let mut q = VecDeque::from([a]);
    while let Some(c) = q.pop_front() {
        if c == b {
            return true;
        }
        for n in [
            (c.0.wrapping_sub(1), c.1),
            (c.0 + 1, c.1),
            (c.0, c.1.wrapping_sub(1)),
            (c.0, c.1 + 1),
        ] {
            if n.0 >= x0 && n.0 <= x1 && n.1 >= y0 && n.1 <= y1 && m.is_open(c, n) && seen.insert(n)
            {
                q.push_back(n);
            }
        }
    }
    false
}

#[test]
fn random_moves_never_cross_walls_or_leave_the_maze() {
    let m = MazeMap::square_large();
    let walls = m.walls();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let mut e = PointMaze::new();
    e.reset(Some(1));
    // Binary-exact grid values (multiples of 1/8) make exact vertex passages frequent.
    let grid = |rng: &mut rand_chacha::ChaCha8Rng| (rng.gen_range(-4i32..=76) as f64) * 0.125;
    let mut contacts = 0;
    for it in 0..30_000u32 {
        // Random state; sometimes on grid lines / simple values to hit degenerate cases.
        let mut p = [
            rng.gen_range(EXTENT_LOW..=EXTENT_HIGH),
            rng.gen_range(EXTENT_LOW..=EXTENT_HIGH),
        ];
        if it % 4 == 2 {
            p = [
                grid(&mut rng).clamp(-0.5, 9.5),
                grid(&mut rng).clamp(-0.5, 9.5),
            ];
        }
        if it.is_multiple_of(2) {
            e.set_state(&p).unwrap();
        } else {
            p = e.position(); // continue from where the last step ended
        }
        let mut a = [rng.gen_range(-1.2..1.2), rng.gen_range(-1.2..1.2)];
        if it.is_multiple_of(3) {
            a = [
                (rng.gen_range(-8i32..=8) as f64) * 0.125,
                (rng.gen_range(-8i32..=8) as f64) * 0.125,
            ];
        }
        let d = [
            a[0].clamp(-MAX_ACTION, MAX_ACTION),
            a[1].clamp(-MAX_ACTION, MAX_ACTION),
        ];
        let q = e.step(&a).obs;
        let q = [q[0], q[1]];
        // Inside the maze, strictly off every wall.
        assert!(
            q.iter().all(|v| *v > EXTENT_LOW && *v < EXTENT_HIGH),
            "{p:?} {a:?} -> {q:?}"
        );
        for w in &walls {
            assert!(!touches(q, q, w), "{p:?} {a:?} -> {q:?} lies on wall {w:?}");
        }
        // Motion stays in the box spanned by the move (plus push-back), per axis.
        for k in 0..2 {
            let (lo, hi) = (p[k].min(p[k] + d[k]), p[k].max(p[k] + d[k]));
            assert!(
                q[k] >= lo - MAX_PUSHBACK && q[k] <= hi + MAX_PUSHBACK,
                "{p:?} {a:?} -> {q:?}"
            );
        }
        let free = (q[0] - (p[0] + d[0])).abs() < 1e-9 && (q[1] - (p[1] + d[1])).abs() < 1e-9;
        // A start on a grid line leaves towards the side the motion points to.
        let off = |v: f64, dv: f64| {
            let on_line = (v + 0.5).round() - 0.5 == v;
            let s = if dv > 0.0 {
                1.0
            } else if dv < 0.0 {
                -1.0
            } else {
                0.0
            };
            if on_line {
                v + 1e-9 * s
            } else {
                v
            }
        };
        let p1 = [off(p[0], d[0]), off(p[1], d[1])];
        let start = cell_at(&m, p1);
        if free {
            // Unobstructed: the straight path must be legal.
            assert!(
                legal(&m, p1, [q[0] - p1[0], q[1] - p1[1]], 0.0, 1.0, 0),
                "{p:?} {a:?} -> {q:?}"
            );
        } else {
            contacts += 1;
            // Obstructed: the straight move must meet a wall, or pass a vertex whose
            // routes are closed; and the end cell is reachable inside the box of cells.
            let end = [p[0] + d[0], p[1] + d[1]];
            let meets = walls.iter().any(|w| touches(p, end, w));
            assert!(meets, "{p:?} {a:?} -> {q:?} stopped without a wall");
            assert!(
                connected_in_box(&m, start, cell_at(&m, q)),
                "{p:?} {a:?} -> {q:?}"
            );
        }
    }
    assert!(contacts > 1000, "the test exercised contacts: {contacts}");
}

#[test]
fn make_env_builds_pointmaze_with_the_time_limit() {
    let opts = TaskOptions {
        max_episode_steps: 7,
        frame_skip: 1,
        settle_steps: 0,
    };
    let mut e = make_env("pointmaze", &opts).unwrap();
    assert_eq!(e.spec().max_episode_steps, 7);
    assert_eq!(PointMaze::new().spec().max_episode_steps, 50);
    let s = e.spec().clone();
    assert_eq!((s.obs_dim, s.act_dim), (2, 2));
    assert_eq!(s.action_low, vec![-0.95, -0.95]);
    assert_eq!(s.obs_high, Some(vec![9.5, 9.5]));
    assert!(s.goal_directed);
    e.reset(Some(0));
    for t in 1..=7 {
        let r = e.step(&[0.1, 0.1]);
        assert!(!r.terminated);
        assert_eq!(r.truncated, t == 7);
    }
}

// ---- MountainCar --------------------------------------------------------------------

/// Gym's MountainCarContinuous-v0 step, written out from its equations (in Gym's form).
#[allow(clippy::manual_clamp)]
fn gym_step(pos: f64, vel: f64, a: f64) -> (f64, f64, f64, bool) {
    let force = a.clamp(-1.0, 1.0);
    let mut v = vel + force * 0.0015 - 0.0025 * (3.0 * pos).cos();
    if v > 0.07 {
        v = 0.07;
    }
    if v < -0.07 {
        v = -0.07;
    }
    let mut x = pos + v;
    if x > 0.6 {
        x = 0.6;
    }
    if x < -1.2 {
        x = -1.2;
    }
    if x == -1.2 && v < 0.0 {
        v = 0.0;
    }
    let done = x >= 0.45 && v >= 0.0;
    let r = if done { 100.0 } else { 0.0 } - 0.1 * force * force;
    (x, v, r, done)
}

#[test]
fn mountain_car_matches_gym_equations() {
    let mut e = MountainCar::new();
    // Several episodes with a fixed action sequence that includes out-of-range actions.
    for start in [-0.5, -0.58, -0.41, -1.2, 0.3] {
        e.set_state(&[start, 0.0]).unwrap();
        let (mut x, mut v) = (start, 0.0);
        for t in 0..300 {
            let a = 1.4 * (0.07 * t as f64).sin() + 0.3 * (0.9 * t as f64).cos();
            let r = e.step(&[a]);
            let (nx, nv, nr, done) = gym_step(x, v, a);
            assert!((r.obs[0] - nx).abs() < 1e-12, "t={t} {:?} vs {nx}", r.obs);
            assert!((r.obs[1] - nv).abs() < 1e-12);
            assert!((r.reward - nr).abs() < 1e-12);
            assert_eq!(r.terminated, done);
            assert_eq!(r.success, done);
            assert!(!r.truncated);
            x = nx;
            v = nv;
            if done {
                break;
            }
        }
    }
}

#[test]
fn mountain_car_first_steps_by_hand() {
    let mut e = MountainCar::new();
    e.set_state(&[-0.5, 0.0]).unwrap();
    // cos(-1.5) = 0.0707372016677029; v = 0.0015 - 0.0025 * that.
    let r = e.step(&[1.0]);
    let v1 = 0.0015 - 0.0025 * 0.0707372016677029;
    assert!((r.obs[1] - v1).abs() < 1e-15 && (r.obs[1] - 0.0013231569958307).abs() < 1e-15);
    assert!((r.obs[0] - (-0.5 + v1)).abs() < 1e-15);
    assert!((r.reward + 0.1).abs() < 1e-15);
    // Second step: cos(3 * -0.4986768430) ~= 0.0746961612 (by hand, angle-sum expansion).
    let r = e.step(&[1.0]);
    assert!((r.obs[1] - 0.0026364166).abs() < 1e-9, "{:?}", r.obs);
    assert!((r.obs[0] - -0.4960404264).abs() < 1e-9, "{:?}", r.obs);
    let r = e.step(&[-0.5]);
    assert!((r.obs[1] - 0.0016799644).abs() < 1e-9, "{:?}", r.obs);
    assert!((r.reward + 0.025).abs() < 1e-15);
    // Out-of-range actions cost as the clipped action.
    let r = e.step(&[3.0]);
    assert!((r.reward + 0.1).abs() < 1e-15);
}

#[test]
fn mountain_car_bounds_and_goal() {
    let mut e = MountainCar::new();
    // Left bound with negative speed: position clipped and speed reset to 0.
    e.set_state(&[-1.19, -0.05]).unwrap();
    let r = e.step(&[-1.0]);
    assert_eq!(r.obs, vec![-1.2, 0.0]);
    // Speed clipped at 0.07 and position at 0.6.
    e.set_state(&[0.59, 0.07]).unwrap();
    let r = e.step(&[1.0]);
    assert_eq!(r.obs, vec![0.6, 0.07]);
    assert!(r.terminated && r.success && (r.reward - 99.9).abs() < 1e-12);
    // Goal with positive speed; position 0.44 + (0.02 - 0.0025 cos 1.32) ~= 0.4594.
    e.set_state(&[0.44, 0.02]).unwrap();
    let r = e.step(&[0.0]);
    assert!(
        r.obs[0] > 0.45 && r.terminated && r.success && r.reward == 100.0,
        "{r:?}"
    );
    // Past the flag but moving left: no success.
    e.set_state(&[0.5, -0.01]).unwrap();
    let r = e.step(&[0.0]);
    assert!(r.obs[0] >= 0.45 && r.obs[1] < 0.0);
    assert!(!r.terminated && !r.success && r.reward == 0.0);
}

#[test]
fn mountain_car_reset_and_set_state() {
    let mut e = MountainCar::new();
    for seed in 0..500 {
        let o = e.reset(Some(seed));
        assert!(o[0] >= -0.6 && o[0] < -0.4 && o[1] == 0.0);
    }
    let a = e.reset(Some(4));
    assert_eq!(a, e.reset(Some(4)));
    assert_ne!(a, e.reset(None));
    for bad in [
        vec![0.0],
        vec![-1.3, 0.0],
        vec![0.61, 0.0],
        vec![0.0, 0.08],
        vec![f64::NAN, 0.0],
        vec![0.0, f64::NAN],
    ] {
        match e.set_state(&bad) {
            Err(EnvError::InvalidState { task, reason }) => {
                assert_eq!(task, "mountaincar");
                assert!(
                    reason.contains("allowed") || reason.contains("2 values"),
                    "{reason}"
                );
            }
            other => panic!("{bad:?} accepted: {other:?}"),
        }
    }
    let s = e.spec();
    assert_eq!((s.obs_dim, s.act_dim, s.max_episode_steps), (2, 1, 80));
    assert_eq!(s.obs_low, Some(vec![-1.2, -0.07]));
    assert!(s.goal_directed);
}

#[test]
fn task_facts_match_the_built_environments() {
    use doie::choice::Choice;
    use doie::env::{make_task, Task};
    let opts = TaskOptions {
        max_episode_steps: 10,
        frame_skip: 1,
        settle_steps: 0,
    };
    let mut built = 0;
    for (name, t) in Task::all() {
        if !t.is_available() {
            assert!(make_task(*t, &opts).is_err());
            continue;
        }
        let env = make_task(*t, &opts).unwrap();
        let s = env.spec();
        assert_eq!(s.name, *name);
        assert_eq!((s.obs_dim, s.act_dim), (t.obs_dim(), t.act_dim()), "{name}");
        assert_eq!(s.floor_plan.is_some(), *t == Task::PointMaze, "{name}");
        built += 1;
    }
    assert!(built >= 2);
}
