//! A static k-d tree over rows of column-major points that splits each node on its
//! *widest* dimension at the median (a "sliding-midpoint-free" classic k-d tree), with
//! leaves of at most [`LEAF`] points stored contiguously, row-major.
//!
//! Why our own: kiddo's trees split dimensions cyclically, which wastes half the
//! splits on strongly anisotropic data such as PointMaze's state-actions (actions scaled
//! by `alpha = 0.01`, so two of four coordinates are nearly constant): a query there
//! cost 3 to 4 times as much as on isotropic data. Splitting on the widest dimension
//! adapts to any scaling. The dimension is a run-time value, so one implementation
//! serves every task.
//!
//! Distances are summed over dimensions in order, without fused multiply-add, exactly
//! like the brute-force scan, so the tree returns the same `f32` distances as the scan.

/// Maximum points per leaf.
pub const LEAF: usize = 16;

/// Largest dimension a tree is built for (the index scans above it).
pub const MAX_DIM: usize = 32;

/// Most queries one group search serves.
pub const MAX_GROUP: usize = 64;

/// Relative margin of the cell bound: a summed `f32` distance in up to 32 dimensions is
/// within `32 * 2^-24 ~ 2e-6` of the exact one, so a point is skipped only when its
/// exact distance, hence its computed one, cannot beat the best.
const BOUND_MARGIN: f64 = 1e-5;

/// Absolute slack of the cell bound: squares of differences below `f32`'s normal range
/// lose their relative accuracy (they round to subnormals or zero); 32 such terms stay
/// below this.
const BOUND_SLACK: f64 = 32.0 * f32::MIN_POSITIVE as f64;

const NO_DIM: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    /// Split dimension, or [`NO_DIM`] for a leaf.
    dim: u32,
    /// Split value: points of the left child are `<=`, of the right child `>=`.
    split: f32,
    /// Left child (inner node) or first stored point (leaf).
    a: u32,
    /// Right child (inner node) or one past the last stored point (leaf).
    b: u32,
}

/// An immutable k-d tree over a contiguous range of rows.
#[derive(Debug, Clone)]
pub struct WideTree {
    dim: usize,
    /// Points in leaf order, row-major.
    pts: Vec<f32>,
    /// Row (relative to the range's start) of each stored point.
    ids: Vec<u32>,
    nodes: Vec<Node>,
}

impl WideTree {
    /// Builds the tree over rows `start..end` of `cols` (`cols[d][i]` = coordinate `d` of
    /// row `i`). All coordinates must be finite.
    pub fn build(cols: &[Vec<f32>], start: usize, end: usize) -> WideTree {
        let dim = cols.len();
        assert!(dim <= MAX_DIM, "a tree holds at most {MAX_DIM} dimensions");
        let n = end.saturating_sub(start);
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut nodes = Vec::with_capacity(2 * n / LEAF + 1);
        if n > 0 {
            build_node(cols, start, &mut order, 0, &mut nodes);
        }
        let mut pts = Vec::with_capacity(n * dim);
        for &i in &order {
            for c in cols {
                pts.push(c[start + i as usize]);
            }
        }
        WideTree {
            dim,
            pts,
            ids: order,
            nodes,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// True when the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Squared distance and row (relative to the range's start) of the nearest point;
    /// `(+inf, usize::MAX)` when empty. `q` has the tree's dimension.
    pub fn nearest(&self, q: &[f32]) -> (f32, usize) {
        self.nearest_within(q, (f32::INFINITY, usize::MAX))
    }

    /// [`WideTree::nearest`] starting from a known candidate `start` (its squared
    /// distance, computed like the tree's, and its row): only strictly closer points
    /// replace it, and subtrees that cannot hold one are skipped. A good start (the
    /// previous query's nearest point, for queries that share their state) prunes from
    /// the first node on.
    pub fn nearest_within(&self, q: &[f32], start: (f32, usize)) -> (f32, usize) {
        let mut best = start;
        if self.nodes.is_empty() {
            return best;
        }
        let mut off = [0f32; MAX_DIM];
        self.visit_box(0, q, &mut off, &mut best);
        best
    }

    /// The search with Arya and Mount's incremental distance: `off[d]` is the distance
    /// along `d` from `q` to the current node's cell (0 inside it); the sum of their
    /// squares (in `f64`) is a lower bound on the squared distance to any point below. A subtree is skipped only when that bound, shrunk by a margin far above
    /// `f32` rounding, still reaches the best distance: no point whose computed
    /// distance is smaller is ever skipped, so the result is the scan's.
    fn visit_box(&self, node: usize, q: &[f32], off: &mut [f32; MAX_DIM], best: &mut (f32, usize)) {
        let nd = self.nodes[node];
        if nd.dim == NO_DIM {
            self.scan_leaf(nd, q, best);
            return;
        }
        let k = nd.dim as usize;
        let qd = q[k];
        let (near, far, gap) = if qd < nd.split {
            (nd.a, nd.b, nd.split - qd)
        } else {
            (nd.b, nd.a, qd - nd.split)
        };
        self.visit_box(near as usize, q, off, best);
        let old = off[k];
        off[k] = gap;
        // Summed afresh (no subtraction, so no cancellation): a sum of squares of the
        // offsets, each rounded once.
        let far_rd: f64 = off[..self.dim]
            .iter()
            .map(|&o| f64::from(o) * f64::from(o))
            .sum();
        if far_rd * (1.0 - BOUND_MARGIN) - BOUND_SLACK < f64::from(best.0) {
            self.visit_box(far as usize, q, off, best);
        }
        off[k] = old;
    }

    /// The nearest point of each of `k` queries that share their first `o` coordinates
    /// (an update's candidate actions at one state), `qs` = `k` rows of the tree's
    /// dimension; `best[j]` starts as a known candidate for query `j` (or `+inf`) and
    /// ends as its nearest. One traversal serves the group: a cell is entered while it
    /// may hold a closer point for any of them (the shared coordinates' offsets plus
    /// each query's own, as in [`WideTree::nearest_within`]), and a stored point's
    /// shared part is summed once. The sums are the scan's, term by term in dimension
    /// order (the shared coordinates come first), so every distance is bit-identical
    /// to the scan's. `k <= MAX_GROUP`, dimension `<= MAX_DIM`.
    pub fn nearest_group(&self, o: usize, qs: &[f32], best: &mut [(f32, usize)]) {
        let (d, k) = (self.dim, best.len());
        assert!(d <= MAX_DIM && k <= MAX_GROUP && o <= d && qs.len() == k * d);
        if self.nodes.is_empty() || k == 0 {
            return;
        }
        let mut off = [[0f32; MAX_DIM]; 1];
        let mut own = [[0f32; MAX_DIM]; MAX_GROUP];
        self.visit_group(0, o, qs, &mut off[0], &mut own[..k], best);
    }

    /// Lower bounds `lb[j]` (squared, `f64`) of the cell with shared offsets `off[..o]`
    /// and per-query offsets `own[j][o..]`; true when one may beat its best.
    fn may_improve(
        &self,
        o: usize,
        off: &[f32; MAX_DIM],
        own: &[[f32; MAX_DIM]],
        best: &[(f32, usize)],
    ) -> bool {
        let shared: f64 = off[..o].iter().map(|&x| f64::from(x) * f64::from(x)).sum();
        own.iter().zip(best).any(|(w, b)| {
            let lb: f64 = shared
                + w[o..self.dim]
                    .iter()
                    .map(|&x| f64::from(x) * f64::from(x))
                    .sum::<f64>();
            lb * (1.0 - BOUND_MARGIN) - BOUND_SLACK < f64::from(b.0)
        })
    }

    fn visit_group(
        &self,
        node: usize,
        o: usize,
        qs: &[f32],
        off: &mut [f32; MAX_DIM],
        own: &mut [[f32; MAX_DIM]],
        best: &mut [(f32, usize)],
    ) {
        let nd = self.nodes[node];
        let d = self.dim;
        if nd.dim == NO_DIM {
            for j in nd.a as usize..nd.b as usize {
                let p = &self.pts[j * d..(j + 1) * d];
                let mut shared = 0.0f32;
                for (x, y) in p[..o].iter().zip(&qs[..o]) {
                    let t = x - y;
                    shared += t * t;
                }
                for (c, b) in best.iter_mut().enumerate() {
                    let q = &qs[c * d..(c + 1) * d];
                    let mut acc = shared;
                    for (x, y) in p[o..].iter().zip(&q[o..]) {
                        let t = x - y;
                        acc += t * t;
                    }
                    if acc < b.0 {
                        *b = (acc, self.ids[j] as usize);
                    }
                }
            }
            return;
        }
        let kd = nd.dim as usize;
        if kd < o {
            // A shared coordinate: the same near and far child for every query.
            let qd = qs[kd];
            let (near, far, gap) = if qd < nd.split {
                (nd.a, nd.b, nd.split - qd)
            } else {
                (nd.b, nd.a, qd - nd.split)
            };
            self.visit_group(near as usize, o, qs, off, own, best);
            let old = off[kd];
            off[kd] = gap;
            if self.may_improve(o, off, own, best) {
                self.visit_group(far as usize, o, qs, off, own, best);
            }
            off[kd] = old;
            return;
        }
        // A query's own coordinate: each query has its own near side. Visit first the
        // child most queries are on.
        let left = (0..best.len())
            .filter(|&c| qs[c * d + kd] < nd.split)
            .count();
        let order = if 2 * left >= best.len() {
            [(nd.a, true), (nd.b, false)]
        } else {
            [(nd.b, false), (nd.a, true)]
        };
        let mut old = [0f32; MAX_GROUP];
        for (c, w) in own.iter().enumerate() {
            old[c] = w[kd];
        }
        for (child, is_left) in order {
            for (c, w) in own.iter_mut().enumerate() {
                let qd = qs[c * d + kd];
                let beyond = if is_left {
                    qd - nd.split
                } else {
                    nd.split - qd
                };
                // On the child's side: the parent's offset; across the split: the gap.
                w[kd] = if beyond > 0.0 { beyond } else { old[c] };
            }
            if self.may_improve(o, off, own, best) {
                self.visit_group(child as usize, o, qs, off, own, best);
            }
        }
        for (c, w) in own.iter_mut().enumerate() {
            w[kd] = old[c];
        }
    }

    #[inline]
    fn scan_leaf(&self, nd: Node, q: &[f32], best: &mut (f32, usize)) {
        let d = self.dim;
        for j in nd.a as usize..nd.b as usize {
            let p = &self.pts[j * d..(j + 1) * d];
            let mut acc = 0.0f32;
            for (x, y) in p.iter().zip(q) {
                let t = x - y;
                acc += t * t;
            }
            if acc < best.0 {
                *best = (acc, self.ids[j] as usize);
            }
        }
    }
}

/// Builds the subtree over `order` (rows relative to `start`), whose points will be
/// stored from position `offset`; returns its node index.
fn build_node(
    cols: &[Vec<f32>],
    start: usize,
    order: &mut [u32],
    offset: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let id = nodes.len();
    let leaf = Node {
        dim: NO_DIM,
        split: 0.0,
        a: offset as u32,
        b: (offset + order.len()) as u32,
    };
    nodes.push(leaf);
    if order.len() <= LEAF {
        return id as u32;
    }
    // The widest dimension of this node's points.
    let mut best_dim = 0;
    let mut best_spread = -1.0f32;
    for (d, c) in cols.iter().enumerate() {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &i in order.iter() {
            let v = c[start + i as usize];
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if hi - lo > best_spread {
            best_spread = hi - lo;
            best_dim = d;
        }
    }
    if best_spread <= 0.0 {
        // All points identical: one (large) leaf.
        return id as u32;
    }
    let c = &cols[best_dim];
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&x, &y| {
        c[start + x as usize].total_cmp(&c[start + y as usize])
    });
    let split = c[start + order[mid] as usize];
    let (left, right) = order.split_at_mut(mid);
    let a = build_node(cols, start, left, offset, nodes);
    let b = build_node(cols, start, right, offset + mid, nodes);
    nodes[id] = Node {
        dim: best_dim as u32,
        split,
        a,
        b,
    };
    id as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn brute(cols: &[Vec<f32>], q: &[f32]) -> f32 {
        let n = cols[0].len();
        (0..n)
            .map(|i| {
                let mut acc = 0.0f32;
                for (c, y) in cols.iter().zip(q) {
                    let t = c[i] - y;
                    acc += t * t;
                }
                acc
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn equals_the_scan_bit_for_bit_on_anisotropic_and_duplicate_data() {
        let mut r = crate::rng::stream(9, "wide-tree");
        for (dim, n) in [(1, 50), (2, 1000), (4, 5000), (7, 3000), (19, 2000)] {
            let mut cols = vec![Vec::new(); dim];
            for i in 0..n {
                for (d, c) in cols.iter_mut().enumerate() {
                    let v = match d % 4 {
                        0 => r.gen::<f32>(),
                        1 => r.gen::<f32>() * 0.01, // nearly constant
                        2 => f32::from(r.gen_range(0u8..3)), // few values
                        _ => {
                            if i % 2 == 0 {
                                0.25 // duplicates
                            } else {
                                r.gen::<f32>() * 5.0
                            }
                        }
                    };
                    c.push(v);
                }
            }
            // A range that does not start at row 0.
            let start = n / 10;
            let sub: Vec<Vec<f32>> = cols.iter().map(|c| c[start..].to_vec()).collect();
            let t = WideTree::build(&cols, start, n);
            assert_eq!(t.len(), n - start);
            for k in 0..300 {
                let q: Vec<f32> = if k % 3 == 0 {
                    let j = r.gen_range(start..n);
                    cols.iter().map(|c| c[j]).collect()
                } else {
                    (0..dim).map(|_| r.gen_range(-0.5f32..1.5)).collect()
                };
                let (d2, row) = t.nearest(&q);
                assert_eq!(d2, brute(&sub, &q), "dim {dim} query {k}");
                let at: Vec<f32> = sub.iter().map(|c| c[row]).collect();
                assert_eq!(
                    brute(&at.iter().map(|&x| vec![x]).collect::<Vec<_>>(), &q),
                    d2
                );
            }
        }
    }

    #[test]
    fn identical_points_and_empty_trees() {
        let cols = vec![vec![1.0f32; 500], vec![2.0f32; 500]];
        let t = WideTree::build(&cols, 0, 500);
        assert_eq!(t.nearest(&[1.0, 3.0]).0, 1.0);
        let e = WideTree::build(&cols, 5, 5);
        assert!(e.is_empty());
        assert_eq!(e.nearest(&[0.0, 0.0]), (f32::INFINITY, usize::MAX));
    }
}
