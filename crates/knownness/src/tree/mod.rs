//! A static k-d tree over rows of column-major points that splits each node on its
//! *widest* dimension within a leaf of the median (so that every leaf is full but the
//! last), with leaves of one or more blocks of [`LEAF`] points (by the dimension, see
//! `leaf_cap`), each block stored dimension-major so its distances are one vector
//! operation per coordinate (AVX-512: the 16 points of a block in one register; AVX2
//! or plain code elsewhere, with the same bits).
//!
//! Why our own: kiddo's trees split dimensions cyclically, which wastes half the
//! splits on strongly anisotropic data such as PointMaze's state-actions (actions scaled
//! by `alpha = 0.01`, so two of four coordinates are nearly constant), where its
//! queries cost several times their isotropic price (`docs/speed-history.md`). Splitting
//! on the widest dimension
//! adapts to any scaling. The dimension is a run-time value, so one implementation
//! serves every task.
//!
//! Distances are summed over dimensions in order, without fused multiply-add, exactly
//! like the brute-force scan, so the tree returns the same `f32` distances as the scan.
//! From [`SKETCH_MIN_DIM`] dimensions and [`SKETCH_MIN_POINTS`] points a tree keeps a
//! [`Sketch`] of its blocks (when its points lie near a subspace, see [`Sketch::new`]),
//! checked before a block's points are read: it skips only blocks none of whose points
//! can beat the best (or lie within a range search's radius), so the answers are the
//! same.

use super::sketch::{Probe, Sketch, SKETCH_MIN_DIM, SKETCH_MIN_POINTS};
use doie_base::simd::{self, Level};

/// The width of a leaf's block: a leaf's points are stored in blocks of this many.
pub use super::block::LEAF;

/// Up to this dimension a leaf is one block; above it, [`WIDE_LEAF_BLOCKS`] (see
/// `leaf_cap`).
const ONE_BLOCK_MAX_DIM: usize = 8;

/// Blocks of a leaf above [`ONE_BLOCK_MAX_DIM`] dimensions.
const WIDE_LEAF_BLOCKS: usize = 16;

/// Most points of a leaf in `dim` dimensions, a whole number of blocks: one block up to
/// [`ONE_BLOCK_MAX_DIM`], sixteen (256 points) above. In 19-D the cell bounds prune
/// little at the scale of a few blocks, so fewer, larger leaves save nodes and bound
/// checks for few more scans. On Hopper's state-actions each doubling up to sixteen
/// blocks helped and 32 did not; in 4-D two blocks were no better than one (measured:
/// `docs/speed-history.md`, "Full leaves").
fn leaf_cap(dim: usize) -> usize {
    if dim <= ONE_BLOCK_MAX_DIM {
        LEAF
    } else {
        WIDE_LEAF_BLOCKS * LEAF
    }
}

/// Largest dimension a tree is built for (the index scans above it).
pub const MAX_DIM: usize = 32;

/// Up to this dimension a leaf's kernel is inlined into the search (plain code, which
/// the compiler vectorises with the baseline instructions): few leaves are visited per
/// query there, and the call into a wider-instruction kernel cost more than it saved
/// (measured on PointMaze and Pendulum: `docs/speed-history.md`, "What the index
/// does").
const INLINE_MAX_DIM: usize = 8;

// The inlined leaf loops have no sketch check.
const _: () = assert!(
    SKETCH_MIN_DIM > INLINE_MAX_DIM,
    "sketched trees use the wide kernels"
);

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

/// Whether a cell with lower bound `lb` (squared, exact up to `f64` rounding) may hold
/// a point whose computed distance is below `best`: the bound shrunk by the margin
/// and the slack, compared strictly.
#[inline]
fn may_beat(lb: f64, best: f32) -> bool {
    lb * (1.0 - BOUND_MARGIN) - BOUND_SLACK < f64::from(best)
}

#[derive(Debug, Clone, Copy)]
struct Node {
    /// Split dimension, or [`NO_DIM`] for a leaf.
    dim: u32,
    /// Split value: points of the left child are `<=`, of the right child `>=`.
    split: f32,
    /// Left child (inner node) or first block (leaf).
    a: u32,
    /// Right child (inner node) or number of points (leaf).
    b: u32,
}

impl Node {
    /// A leaf's blocks.
    #[inline(always)]
    fn blocks(self) -> std::ops::Range<usize> {
        self.a as usize..self.a as usize + (self.b as usize).div_ceil(LEAF)
    }

    /// For an inner node and a query's coordinate `qd` along its split: the near child,
    /// the far child, and the distance from `qd` to the split (the far cell's offset).
    #[inline(always)]
    fn sides(self, qd: f32) -> (u32, u32, f32) {
        if qd < self.split {
            (self.a, self.b, self.split - qd)
        } else {
            (self.b, self.a, qd - self.split)
        }
    }
}

/// The far cell's bound from its parent's `rd` (Arya and Mount): the offset along the
/// split grows from `old` to `gap`. Squares of `f32` values are exact in `f64`, and the
/// bound only grows down a path, so each rounding is relative to the result: the error
/// stays below `1e-14` of it, far inside the margin of `may_beat`.
#[inline(always)]
fn far_bound(rd: f64, old: f32, gap: f32) -> f64 {
    rd - f64::from(old) * f64::from(old) + f64::from(gap) * f64::from(gap)
}

/// An immutable k-d tree over a contiguous range of rows.
#[derive(Debug, Clone)]
pub struct WideTree {
    dim: usize,
    /// Number of points (read by the tests' brute-force checks).
    #[cfg_attr(not(test), allow(dead_code))]
    len: usize,
    /// Blocks of `LEAF * dim` values, each leaf's blocks in a row, in leaf order:
    /// coordinate `d` of a block's slot `l` at `d * LEAF + l`. Unused slots (the last
    /// block's of the last leaf only) hold `+inf`, which no distance comparison ever
    /// picks.
    pts: Vec<f32>,
    /// Row (relative to the range's start) of each slot; `u32::MAX` for unused ones.
    ids: Vec<u32>,
    nodes: Vec<Node>,
    /// The points' principal coordinates on an integer grid, from [`SKETCH_MIN_DIM`]
    /// dimensions and [`SKETCH_MIN_POINTS`] points: a cheap lower bound that lets a
    /// one-query search or a range search skip a block without reading its points
    /// (`None` below, and where [`Sketch::new`] gives none).
    sketch: Option<Sketch>,
    /// The vector instructions of the leaf kernels above [`INLINE_MAX_DIM`]
    /// dimensions (the widest the CPU has; every level gives the same bits).
    simd: Level,
}

impl WideTree {
    /// Builds the tree over rows `start..end` of `cols` (`cols[d][i]` = coordinate `d` of
    /// row `i`). All coordinates must be finite.
    pub fn build(cols: &[Vec<f32>], start: usize, end: usize) -> WideTree {
        let dim = cols.len();
        assert!(dim <= MAX_DIM, "a tree holds at most {MAX_DIM} dimensions");
        let n = end.saturating_sub(start);
        // The points row-major, permuted in place as the nodes split them, so each
        // node works on contiguous rows.
        let mut rows = vec![0f32; n * dim];
        for (d, c) in cols.iter().enumerate() {
            for (i, &v) in c[start..end].iter().enumerate() {
                rows[i * dim + d] = v;
            }
        }
        let mut order: Vec<u32> = (0..n as u32).collect();
        let cap = leaf_cap(dim);
        // A tree of `l` leaves has `2 l - 1` nodes.
        let mut nodes = Vec::with_capacity(2 * n.div_ceil(cap) + 1);
        let mut blocks = 0usize;
        if n > 0 {
            let mut scratch = Scratch {
                rows: vec![0f32; n * dim],
                ids: vec![0u32; n],
                keys: Vec::with_capacity(n),
            };
            build_node(
                dim,
                cap,
                &mut rows,
                &mut order,
                &mut scratch,
                &mut blocks,
                &mut nodes,
            );
        }
        let mut pts = vec![f32::INFINITY; blocks * LEAF * dim];
        let mut ids = vec![u32::MAX; blocks * LEAF];
        // Leaves come in the rows' final order (depth first, left before right): the
        // points of leaf `j` follow those of leaf `j - 1`.
        let mut pos = 0usize;
        for nd in nodes.iter().filter(|nd| nd.dim == NO_DIM) {
            let (blk, count) = (nd.a as usize, nd.b as usize);
            for i in 0..count {
                let (b, l) = (blk + i / LEAF, i % LEAF);
                ids[b * LEAF + l] = order[pos + i];
                for d in 0..dim {
                    pts[b * LEAF * dim + d * LEAF + l] = rows[(pos + i) * dim + d];
                }
            }
            pos += count;
        }
        let sketch = if dim >= SKETCH_MIN_DIM && n >= SKETCH_MIN_POINTS {
            Sketch::new(dim, &pts, &ids)
        } else {
            None
        };
        WideTree {
            dim,
            len: n,
            pts,
            ids,
            nodes,
            sketch,
            simd: Level::detect(),
        }
    }

    /// Number of points.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the tree holds no point.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Squared distance and row (relative to the range's start) of the nearest point;
    /// `(+inf, usize::MAX)` when empty. `q` has the tree's dimension.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn nearest(&self, q: &[f32]) -> (f32, usize) {
        self.nearest_within(q, (f32::INFINITY, usize::MAX))
    }

    /// [`WideTree::nearest`] starting from a known candidate `start` (its squared
    /// distance, computed like the tree's, and its row): only strictly closer points
    /// replace it, and subtrees that cannot hold one are skipped. A good start (the
    /// previous query's nearest point, for queries that share their state) prunes from
    /// the first node on.
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn nearest_within(&self, q: &[f32], start: (f32, usize)) -> (f32, usize) {
        self.nearest_until(q, start, -1.0)
    }

    /// [`WideTree::nearest_within`] that may stop as soon as its best is at most
    /// `stop`: the answer is the exact nearest when that is above `stop`, and otherwise
    /// some point at most `stop` away (a negative `stop` never stops early).
    pub fn nearest_until(&self, q: &[f32], start: (f32, usize), stop: f32) -> (f32, usize) {
        let mut best = start;
        if self.nodes.is_empty() || best.0 <= stop {
            return best;
        }
        let mut off = [0f32; MAX_DIM];
        let mut probe = self.sketch.as_ref().map(|s| s.probe(q));
        self.visit_box(0, q, &mut off, 0.0, &mut best, stop, &mut probe);
        best
    }

    /// Improves `best` with the points of the leaf whose cell holds `q` (one descent,
    /// no backtracking): an upper bound on the nearest distance, at the cost of one leaf
    /// (up to sixteen blocks, 256 points, above 8 dimensions).
    pub fn descend(&self, q: &[f32], best: &mut (f32, usize)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut nd = self.nodes[0];
        while nd.dim != NO_DIM {
            let next = if q[nd.dim as usize] < nd.split {
                nd.a
            } else {
                nd.b
            };
            nd = self.nodes[next as usize];
        }
        let mut probe = self.sketch.as_ref().map(|s| s.probe(q));
        self.scan_leaf(nd, q, best, &mut probe);
    }

    /// Every point whose squared distance to `q`, computed as every search computes it,
    /// is at most `r2` (finite), appended to `out` as (its distance, its row relative to
    /// the range's start), in no particular order. Gives up (false, `out` partial) once
    /// more than `cap` points were found.
    pub fn within(&self, q: &[f32], r2: f32, cap: usize, out: &mut Vec<(f32, u32)>) -> bool {
        if self.nodes.is_empty() {
            return true;
        }
        let mut off = [0f32; MAX_DIM];
        let probe = self.sketch.as_ref().map(|s| {
            let p = s.probe(q);
            let thr = s.range_threshold(&p, r2);
            (p, thr)
        });
        let r = RangeQuery {
            q,
            r2,
            cap,
            probe: probe.as_ref(),
        };
        self.visit_range(0, &r, &mut off, 0.0, out)
    }

    /// [`WideTree::within`]'s traversal: [`WideTree::visit_box`]'s cell bounds against
    /// the fixed radius (a cell is skipped only when no point in it can have a computed
    /// distance at most `r2`).
    fn visit_range(
        &self,
        node: usize,
        r: &RangeQuery<'_>,
        off: &mut [f32; MAX_DIM],
        rd: f64,
        out: &mut Vec<(f32, u32)>,
    ) -> bool {
        let nd = self.nodes[node];
        if nd.dim == NO_DIM {
            self.range_leaf(nd, r, out);
            return out.len() <= r.cap;
        }
        let k = nd.dim as usize;
        let qd = r.q[k];
        let (near, far, gap) = nd.sides(qd);
        if !self.visit_range(near as usize, r, off, rd, out) {
            return false;
        }
        let old = off[k];
        let far_rd = far_bound(rd, old, gap);
        // `may_beat` is strict: a point at exactly `r2` is below the next float up.
        if may_beat(far_rd, r.r2.next_up()) {
            off[k] = gap;
            let ok = self.visit_range(far as usize, r, off, far_rd, out);
            off[k] = old;
            return ok;
        }
        true
    }

    /// The search with Arya and Mount's incremental distance: `off[d]` is the distance
    /// along `d` from `q` to the current node's cell (0 inside it), and `rd` the sum of
    /// their squares (in `f64`, kept up to date as one offset at a time grows), a lower
    /// bound on the squared distance to any point below. A subtree is skipped only
    /// when that bound, shrunk by a margin far above the rounding of `f32` distances
    /// and of `rd`, still reaches the best distance: no point whose computed distance
    /// is smaller is ever skipped, so the result is the scan's.
    ///
    /// (Measured and dropped on Hopper's 19-D state-actions: bounding boxes of every
    /// node, or balls around their means, give tighter bounds but cost a
    /// full-dimensional distance per node; they, and a sweep over every leaf block
    /// without bounds, were slower than this search: `docs/speed-history.md`, "Why
    /// 19-D stays expensive".)
    #[allow(clippy::too_many_arguments)]
    fn visit_box(
        &self,
        node: usize,
        q: &[f32],
        off: &mut [f32; MAX_DIM],
        rd: f64,
        best: &mut (f32, usize),
        stop: f32,
        probe: &mut Option<Probe>,
    ) {
        if best.0 <= stop {
            return;
        }
        let nd = self.nodes[node];
        if nd.dim == NO_DIM {
            self.scan_leaf(nd, q, best, probe);
            return;
        }
        let k = nd.dim as usize;
        let qd = q[k];
        let (near, far, gap) = nd.sides(qd);
        self.visit_box(near as usize, q, off, rd, best, stop, probe);
        let old = off[k];
        // A split is a coordinate of one of the node's points, so it lies within the
        // cell along `k`, and the far side is no nearer than the cell: `old <= gap`.
        debug_assert!(old <= gap, "offset {old} beyond the split's gap {gap}");
        // The far cell's bound, updated (see `far_bound`).
        let far_rd = far_bound(rd, old, gap);
        if may_beat(far_rd, best.0) {
            off[k] = gap;
            self.visit_box(far as usize, q, off, far_rd, best, stop, probe);
            off[k] = old;
        }
    }

    /// The nearest point of each of `k` queries that share their first `o` coordinates
    /// (an update's candidate actions at one state), `qs` = `k` rows of the tree's
    /// dimension; `best[j]` starts as a known candidate for query `j` (or `+inf`) and
    /// ends as its nearest. One traversal serves the group: a cell is entered for the
    /// queries that may find a closer point in it (the shared coordinates' offsets plus
    /// each query's own, as in [`WideTree::nearest_within`]), only those are scanned
    /// in its leaves, and a stored point's shared part is summed once. The
    /// sums are the scan's, term by term in dimension order (the shared coordinates
    /// come first), so every distance is bit-identical to the scan's. `k <=
    /// MAX_GROUP`, dimension `<= MAX_DIM`.
    pub fn nearest_group(&self, o: usize, qs: &[f32], best: &mut [(f32, usize)]) {
        let (d, k) = (self.dim, best.len());
        assert!(d <= MAX_DIM && k <= MAX_GROUP && o <= d && qs.len() == k * d);
        if self.nodes.is_empty() || k == 0 {
            return;
        }
        let all = if k == 64 { u64::MAX } else { (1u64 << k) - 1 };
        let mut off = [0f32; MAX_DIM];
        let mut own = [[0f32; MAX_DIM]; MAX_GROUP];
        self.visit_group(0, o, qs, &mut off, &mut own[..k], best, all);
    }

    /// The queries of `active` (a bit per query) for which the cell with shared
    /// offsets `off[..o]` and per-query offsets `own[j][o..]` may hold a strictly
    /// closer point.
    fn may_improve(
        &self,
        o: usize,
        off: &[f32; MAX_DIM],
        own: &[[f32; MAX_DIM]],
        best: &[(f32, usize)],
        active: u64,
    ) -> u64 {
        let shared: f64 = off[..o].iter().map(|&x| f64::from(x) * f64::from(x)).sum();
        let mut out = 0u64;
        let mut m = active;
        while m != 0 {
            let c = m.trailing_zeros() as usize;
            m &= m - 1;
            let lb: f64 = shared
                + own[c][o..self.dim]
                    .iter()
                    .map(|&x| f64::from(x) * f64::from(x))
                    .sum::<f64>();
            if may_beat(lb, best[c].0) {
                out |= 1 << c;
            }
        }
        out
    }

    /// Visits `node` for the queries of `active` (a bit per query): only they can
    /// improve inside it, so only they are scanned in its leaves.
    #[allow(clippy::too_many_arguments)]
    fn visit_group(
        &self,
        node: usize,
        o: usize,
        qs: &[f32],
        off: &mut [f32; MAX_DIM],
        own: &mut [[f32; MAX_DIM]],
        best: &mut [(f32, usize)],
        active: u64,
    ) {
        let nd = self.nodes[node];
        let d = self.dim;
        if nd.dim == NO_DIM {
            // The kernel is chosen once per leaf, then runs over its blocks.
            if d <= INLINE_MAX_DIM {
                for b in nd.blocks() {
                    let (blk, ids) = self.block(b);
                    leaf_group(blk, ids, d, o, qs, best, active);
                }
            } else if self.simd == Level::Avx2 && avx2::available() {
                for b in nd.blocks() {
                    let (blk, ids) = self.block(b);
                    // SAFETY: the CPU supports AVX2 (checked); `block` gives whole blocks.
                    unsafe { avx2::leaf_group(blk, ids, d, o, qs, best, active) }
                }
            } else {
                simd::at(
                    self.simd,
                    #[inline(always)]
                    || {
                        for b in nd.blocks() {
                            let (blk, ids) = self.block(b);
                            leaf_group(blk, ids, d, o, qs, best, active);
                        }
                    },
                );
            }
            return;
        }
        let kd = nd.dim as usize;
        if kd < o {
            // A shared coordinate: the same near and far child for every query.
            let qd = qs[kd];
            let (near, far, gap) = nd.sides(qd);
            self.visit_group(near as usize, o, qs, off, own, best, active);
            let old = off[kd];
            off[kd] = gap;
            let still = self.may_improve(o, off, own, best, active);
            if still != 0 {
                self.visit_group(far as usize, o, qs, off, own, best, still);
            }
            off[kd] = old;
            return;
        }
        // A query's own coordinate: each query has its own near side. Visit first the
        // child most active queries are on.
        let mut left = 0u32;
        let mut m = active;
        while m != 0 {
            let c = m.trailing_zeros() as usize;
            m &= m - 1;
            left += u32::from(qs[c * d + kd] < nd.split);
        }
        let order = if 2 * left >= active.count_ones() {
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
            let still = self.may_improve(o, off, own, best, active);
            if still != 0 {
                self.visit_group(child as usize, o, qs, off, own, best, still);
            }
        }
        for (c, w) in own.iter_mut().enumerate() {
            w[kd] = old[c];
        }
    }

    /// Block `b`'s points and the rows of its slots.
    #[inline]
    fn block(&self, b: usize) -> (&[f32], &[u32]) {
        let w = LEAF * self.dim;
        (
            &self.pts[b * w..(b + 1) * w],
            &self.ids[b * LEAF..(b + 1) * LEAF],
        )
    }

    /// [`leaf_range`] with the kernel [`WideTree::scan_leaf`] would use.
    #[inline]
    fn range_leaf(&self, nd: Node, r: &RangeQuery<'_>, out: &mut Vec<(f32, u32)>) {
        let (q, r2) = (r.q, r.r2);
        // Whether the sketch shows that no point of block `b` is within `r2`.
        let beyond = |b: usize| match (&self.sketch, r.probe) {
            (Some(s), Some((p, thr))) => s.skips_beyond(b, p, *thr),
            _ => false,
        };
        // The kernel is chosen once per leaf, then runs over its blocks.
        if self.dim <= INLINE_MAX_DIM {
            for b in nd.blocks() {
                let (blk, ids) = self.block(b);
                leaf_range(blk, ids, q, r2, out);
            }
        } else if self.simd == Level::Avx2 && avx2::available() {
            for b in nd.blocks().filter(|&b| !beyond(b)) {
                let (blk, ids) = self.block(b);
                // SAFETY: the CPU supports AVX2 (checked); `block` gives whole blocks.
                unsafe { avx2::leaf_range(blk, ids, q, r2, out) }
            }
        } else {
            simd::at(
                self.simd,
                #[inline(always)]
                || {
                    for b in nd.blocks().filter(|&b| !beyond(b)) {
                        let (blk, ids) = self.block(b);
                        leaf_range(blk, ids, q, r2, out);
                    }
                },
            );
        }
    }

    #[inline]
    fn scan_leaf(&self, nd: Node, q: &[f32], best: &mut (f32, usize), probe: &mut Option<Probe>) {
        // Whether the sketch shows that no point of block `b` beats `best`.
        let mut skips = |b: usize, now: f32| match (&self.sketch, probe.as_mut()) {
            (Some(s), Some(p)) => s.skips(b, p, now),
            _ => false,
        };
        // The kernel is chosen once per leaf, then runs over its blocks.
        if self.dim <= INLINE_MAX_DIM {
            for b in nd.blocks() {
                let (blk, ids) = self.block(b);
                leaf_one(blk, ids, q, best);
            }
        } else if self.simd == Level::Avx2 && avx2::available() {
            for b in nd.blocks() {
                if skips(b, best.0) {
                    continue;
                }
                let (blk, ids) = self.block(b);
                // SAFETY: the CPU supports AVX2 (checked); `block` gives whole blocks.
                unsafe { avx2::leaf_one(blk, ids, q, best) }
            }
        } else {
            simd::at(
                self.simd,
                #[inline(always)]
                || {
                    for b in nd.blocks() {
                        if skips(b, best.0) {
                            continue;
                        }
                        let (blk, ids) = self.block(b);
                        leaf_one(blk, ids, q, best);
                    }
                },
            );
        }
    }
}

/// Adds the squared differences in coordinates `from..to` between `q` and a block's
/// slots to `acc`, coordinate by coordinate: each slot sums its terms in dimension
/// order without fused multiply-add, as the scan does, so the bits are the scan's.
#[inline(always)]
fn add_terms(blk: &[f32], q: &[f32], from: usize, to: usize, acc: &mut [f32; LEAF]) {
    let (blk, q) = (&blk[..to * LEAF], &q[..to]);
    for d in from..to {
        let qd = q[d];
        let col: &[f32; LEAF] = blk[d * LEAF..(d + 1) * LEAF]
            .try_into()
            .expect("a block column");
        for l in 0..LEAF {
            let t = col[l] - qd;
            acc[l] += t * t;
        }
    }
}

/// The smallest of a block's 16 values, by halving (vector minima); `+inf` and
/// finite values only (NaN never arises from finite points and queries).
#[inline(always)]
fn block_min(a: &[f32; LEAF]) -> f32 {
    let mut h = [0f32; LEAF / 2];
    for i in 0..LEAF / 2 {
        h[i] = a[i].min(a[i + LEAF / 2]);
    }
    let mut q = [0f32; LEAF / 4];
    for i in 0..LEAF / 4 {
        q[i] = h[i].min(h[i + LEAF / 4]);
    }
    q[0].min(q[1]).min(q[2].min(q[3]))
}

/// Replaces `best` by the block's closest slot when strictly closer (the first such
/// slot on ties); unused slots (`+inf`) never are.
#[inline(always)]
fn improve(acc: &[f32; LEAF], ids: &[u32], best: &mut (f32, usize)) {
    if block_min(acc) < best.0 {
        for (&a, &id) in acc.iter().zip(ids) {
            if a < best.0 {
                *best = (a, id as usize);
            }
        }
    }
}

/// After how many of `d` coordinates a one-query leaf scan checks whether any slot
/// can still improve (`d` above [`INLINE_MAX_DIM`]): a third, which on Hopper's 19-D
/// data did at least as well as a quarter or a half (measured: `docs/speed-history.md`,
/// "What the index does" and "Full leaves").
#[inline(always)]
fn partial_dims(d: usize) -> usize {
    d / 3
}

/// A range search's query, radius, cap on the points found, and sketch probe with its
/// threshold for the radius.
struct RangeQuery<'a> {
    q: &'a [f32],
    r2: f32,
    cap: usize,
    probe: Option<&'a (Probe, i32)>,
}

/// One query against one leaf block.
#[inline(always)]
fn leaf_one(blk: &[f32], ids: &[u32], q: &[f32], best: &mut (f32, usize)) {
    let mut acc = [0f32; LEAF];
    let d = q.len();
    if d > INLINE_MAX_DIM {
        // Adding non-negative terms never lowers an `f32` sum: when every slot's
        // partial sum already reaches the best, none can improve.
        let h = partial_dims(d);
        add_terms(blk, q, 0, h, &mut acc);
        if block_min(&acc) >= best.0 {
            return;
        }
        add_terms(blk, q, h, d, &mut acc);
    } else {
        add_terms(blk, q, 0, d, &mut acc);
    }
    improve(&acc, ids, best);
}

/// Appends the slots of a leaf block whose computed squared distance to `q` is at
/// most `r2` (finite) to `out`, in slot order (unused slots, `+inf`, never are).
#[inline(always)]
fn leaf_range(blk: &[f32], ids: &[u32], q: &[f32], r2: f32, out: &mut Vec<(f32, u32)>) {
    let mut acc = [0f32; LEAF];
    let d = q.len();
    // Adding non-negative terms never lowers an `f32` sum.
    let h = partial_dims(d);
    add_terms(blk, q, 0, h, &mut acc);
    if block_min(&acc) > r2 {
        return;
    }
    add_terms(blk, q, h, d, &mut acc);
    for (&a, &id) in acc.iter().zip(ids) {
        if a <= r2 {
            out.push((a, id));
        }
    }
}

/// The queries of `active` (a bit per query) of a group sharing their first `o`
/// coordinates against one leaf block: the shared part once, then each query's own
/// coordinates.
#[inline(always)]
fn leaf_group(
    blk: &[f32],
    ids: &[u32],
    d: usize,
    o: usize,
    qs: &[f32],
    best: &mut [(f32, usize)],
    active: u64,
) {
    let mut shared = [0f32; LEAF];
    add_terms(blk, &qs[..d], 0, o, &mut shared);
    // Adding non-negative terms never lowers an f32 sum, so a query whose best is at
    // most every slot's shared part cannot improve here.
    let smin = block_min(&shared);
    let mut m = active;
    while m != 0 {
        let c = m.trailing_zeros() as usize;
        m &= m - 1;
        if smin >= best[c].0 {
            continue;
        }
        let mut acc = shared;
        add_terms(blk, &qs[c * d..(c + 1) * d], o, d, &mut acc);
        improve(&acc, ids, &mut best[c]);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(not(target_arch = "x86_64"))]
#[path = "no_avx2.rs"]
mod avx2;

/// Buffers of a build, as long as all its points.
struct Scratch {
    rows: Vec<f32>,
    ids: Vec<u32>,
    keys: Vec<(f32, u32)>,
}

/// How many of a node's `m > cap` points go to its left child (`cap` points per leaf):
/// the first half of the leaves the node needs (`ceil(m / cap)`), each full. So every
/// leaf of a tree is full but its last, and a split stays within `cap` points of the
/// median. (At the median, `m / 2`, leaves held between half and all of `cap` by the
/// tree's size, while a block's kernel computes all its slots: `docs/speed-history.md`,
/// "Full leaves".)
#[inline]
fn left_size(m: usize, cap: usize) -> usize {
    debug_assert!(m > cap);
    m.div_ceil(cap).div_ceil(2) * cap
}

/// Builds the subtree over `rows` (row-major, `dim` wide) and their ids, reordering
/// both so the left child's points come first; a leaf of at most `cap` points takes
/// the next blocks it fills (`blocks` counts them). Returns the subtree's node
/// index.
fn build_node(
    dim: usize,
    cap: usize,
    rows: &mut [f32],
    ids: &mut [u32],
    scratch: &mut Scratch,
    blocks: &mut usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let id = nodes.len();
    let m = ids.len();
    if m <= cap {
        nodes.push(Node {
            dim: NO_DIM,
            split: 0.0,
            a: *blocks as u32,
            b: m as u32,
        });
        *blocks += m.div_ceil(LEAF);
        return id as u32;
    }
    nodes.push(Node {
        dim: NO_DIM,
        split: 0.0,
        a: 0,
        b: 0,
    });
    // The widest dimension of this node's points (the first when all are identical:
    // the halves then share the split value, which keeps every cell bound true).
    let mut lo = [f32::INFINITY; MAX_DIM];
    let mut hi = [f32::NEG_INFINITY; MAX_DIM];
    for r in rows.chunks_exact(dim) {
        for ((l, h), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(r) {
            *l = l.min(v);
            *h = h.max(v);
        }
    }
    let mut best_dim = 0;
    let mut best_spread = -1.0f32;
    for d in 0..dim {
        if hi[d] - lo[d] > best_spread {
            best_spread = hi[d] - lo[d];
            best_dim = d;
        }
    }
    // The split along it: left points `<=` the split, right points `>=`.
    let keys = &mut scratch.keys;
    keys.clear();
    keys.extend((0..m).map(|i| (rows[i * dim + best_dim], i as u32)));
    let mid = left_size(m, cap);
    keys.select_nth_unstable_by(mid, |x, y| x.0.total_cmp(&y.0));
    let split = keys[mid].0;
    let (sr, si) = (&mut scratch.rows[..m * dim], &mut scratch.ids[..m]);
    for (j, &(_, i)) in keys.iter().enumerate() {
        let i = i as usize;
        sr[j * dim..(j + 1) * dim].copy_from_slice(&rows[i * dim..(i + 1) * dim]);
        si[j] = ids[i];
    }
    rows.copy_from_slice(sr);
    ids.copy_from_slice(si);
    let (lr, rr) = rows.split_at_mut(mid * dim);
    let (li, ri) = ids.split_at_mut(mid);
    let a = build_node(dim, cap, lr, li, scratch, blocks, nodes);
    let b = build_node(dim, cap, rr, ri, scratch, blocks, nodes);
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
        let mut r = doie_base::rng::stream(9, "wide-tree");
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
    fn every_leaf_is_full_but_the_last_and_splits_stay_near_the_median() {
        let mut r = doie_base::rng::stream(5, "wide-tree-leaves");
        for dim in [3, 19] {
            let cap = leaf_cap(dim);
            assert!(cap.is_multiple_of(LEAF) && cap >= LEAF);
            for n in [16, 17, 33, 100, 256, 1000, 4097, 9131] {
                let cols: Vec<Vec<f32>> = (0..dim)
                    .map(|_| (0..n).map(|_| r.gen::<f32>()).collect())
                    .collect();
                let t = WideTree::build(&cols, 0, n);
                let leaves: Vec<Node> = t
                    .nodes
                    .iter()
                    .copied()
                    .filter(|nd| nd.dim == NO_DIM)
                    .collect();
                assert_eq!(leaves.len(), n.div_ceil(cap), "{n} points in {dim}-D");
                assert_eq!(t.pts.len(), n.div_ceil(LEAF) * LEAF * dim);
                // Leaves come in block order; all but the last hold `cap` points, and
                // each uses only the blocks its points fill.
                let mut block = 0;
                for (j, nd) in leaves.iter().enumerate() {
                    assert_eq!(nd.a as usize, block);
                    let want = if j + 1 < leaves.len() {
                        cap
                    } else {
                        n - j * cap
                    };
                    assert_eq!(nd.b as usize, want, "{n} points in {dim}-D, leaf {j}");
                    block += want.div_ceil(LEAF);
                }
                // Every row in one slot.
                let mut seen: Vec<u32> = t.ids.iter().copied().filter(|&i| i != u32::MAX).collect();
                seen.sort_unstable();
                assert_eq!(seen, (0..n as u32).collect::<Vec<_>>());
                // And found again: each row is its own nearest, at distance 0.
                for i in 0..n {
                    let q: Vec<f32> = cols.iter().map(|c| c[i]).collect();
                    assert_eq!(t.nearest(&q).0, 0.0);
                }
                // Each inner node's split separates its subtrees along its dimension.
                check_split(&t, 0, &cols);
            }
        }
        // An inner node's left child holds at most `cap` points more than the median's.
        for cap in [LEAF, WIDE_LEAF_BLOCKS * LEAF] {
            for m in cap + 1..3000 {
                let l = left_size(m, cap);
                assert!(
                    l.is_multiple_of(cap) && l < m && l >= m / 2 && l - m / 2 <= cap,
                    "{m}: {l}"
                );
            }
        }
    }

    /// The rows under `node`, checking that each inner node's left rows are at most
    /// its split and its right rows at least, along its dimension.
    fn check_split(t: &WideTree, node: usize, cols: &[Vec<f32>]) -> Vec<usize> {
        let nd = t.nodes[node];
        if nd.dim == NO_DIM {
            return nd
                .blocks()
                .flat_map(|b| t.ids[b * LEAF..(b + 1) * LEAF].to_vec())
                .filter(|&i| i != u32::MAX)
                .map(|i| i as usize)
                .collect();
        }
        let (l, r) = (
            check_split(t, nd.a as usize, cols),
            check_split(t, nd.b as usize, cols),
        );
        let c = &cols[nd.dim as usize];
        assert!(l.iter().all(|&i| c[i] <= nd.split) && r.iter().all(|&i| c[i] >= nd.split));
        [l, r].concat()
    }

    #[test]
    fn every_search_equals_brute_force_at_leaf_boundaries() {
        // Sizes around one and two wide leaves (256 points in 19-D), and one point.
        let mut r = doie_base::rng::stream(6, "wide-tree-boundaries");
        let (dim, k, o) = (19, 20, 15);
        for n in [1, 255, 256, 257, 271, 513] {
            let cols: Vec<Vec<f32>> = (0..dim)
                .map(|_| (0..n).map(|_| r.gen::<f32>()).collect())
                .collect();
            let t = WideTree::build(&cols, 0, n);
            for _ in 0..10 {
                let qs: Vec<f32> = (0..k * dim)
                    .map(|i| {
                        if i % dim < o {
                            (i % dim) as f32 * 0.05
                        } else {
                            r.gen()
                        }
                    })
                    .collect();
                let mut g = vec![(f32::INFINITY, usize::MAX); k];
                t.nearest_group(o, &qs, &mut g);
                for (j, q) in qs.chunks_exact(dim).enumerate() {
                    let want = brute(&cols, q);
                    assert_eq!(t.nearest(q).0, want, "{n} points, query {j}");
                    assert_eq!(g[j].0, want, "{n} points, group query {j}");
                    let mut up = (f32::INFINITY, usize::MAX);
                    t.descend(q, &mut up);
                    assert!(up.0 >= want && up.1 < n);
                    // Every row within a radius just past the nearest: brute force.
                    let r2 = want * 1.5;
                    let mut out = Vec::new();
                    assert!(t.within(q, r2, n, &mut out));
                    let mut got: Vec<u32> = out.iter().map(|x| x.1).collect();
                    got.sort_unstable();
                    let brute_rows: Vec<u32> = (0..n as u32)
                        .filter(|&i| {
                            let one: Vec<Vec<f32>> =
                                cols.iter().map(|c| vec![c[i as usize]]).collect();
                            brute(&one, q) <= r2
                        })
                        .collect();
                    assert_eq!(got, brute_rows, "{n} points, range of query {j}");
                }
            }
        }
    }

    #[test]
    fn the_sketch_skips_blocks_and_changes_no_answer() {
        // Clustered 19-D points near an 8-dimensional subspace (as state-actions lie),
        // queries on and near them: every search with the sketch gives the distance
        // and row of the same tree without it, and the sketch skips blocks.
        let mut r = doie_base::rng::stream(8, "wide-tree-sketch");
        let (dim, n) = (19, 5000);
        let basis: Vec<Vec<f32>> = (0..8)
            .map(|_| (0..dim).map(|_| r.gen::<f32>() - 0.5).collect())
            .collect();
        let centres: Vec<Vec<f32>> = (0..12)
            .map(|_| (0..8).map(|_| r.gen::<f32>() * 4.0).collect())
            .collect();
        let point = |r: &mut doie_base::rng::Rng| -> Vec<f32> {
            let c = &centres[r.gen_range(0..centres.len())];
            (0..dim)
                .map(|d| {
                    let on: f32 = (0..8)
                        .map(|k| (c[k] + r.gen::<f32>() - 0.5) * basis[k][d])
                        .sum();
                    on + 0.01 * (r.gen::<f32>() - 0.5)
                })
                .collect()
        };
        let rows: Vec<Vec<f32>> = (0..n).map(|_| point(&mut r)).collect();
        let cols: Vec<Vec<f32>> = (0..dim)
            .map(|d| rows.iter().map(|p| p[d]).collect())
            .collect();
        let with = WideTree::build(&cols, 0, n);
        assert!(
            with.sketch.is_some(),
            "a 19-D tree of {n} points has a sketch"
        );
        // None for fewer points, or for points without a low-dimensional structure.
        assert!(WideTree::build(&cols, 0, SKETCH_MIN_POINTS - 1)
            .sketch
            .is_none());
        let uniform: Vec<Vec<f32>> = (0..dim)
            .map(|_| (0..n).map(|_| r.gen()).collect())
            .collect();
        assert!(WideTree::build(&uniform, 0, n).sketch.is_none());
        let mut without = with.clone();
        without.sketch = None;
        // How many of the tree's blocks the sketch skips for query `q` at best `b`.
        let sk = with.sketch.as_ref().expect("sketch");
        let blocks = with.ids.len() / LEAF;
        let skipped_at = |q: &[f32], b: f32| {
            let mut p = sk.probe(q);
            (0..blocks).filter(|&i| sk.skips(i, &mut p, b)).count()
        };
        let (mut skipped, mut reached) = (0, 0);
        for t in 0..200 {
            let mut q = if t % 2 == 0 {
                rows[r.gen_range(0..n)].clone()
            } else {
                point(&mut r)
            };
            if t % 4 == 1 {
                q.iter_mut()
                    .for_each(|x| *x += 0.05 * (r.gen::<f32>() - 0.5));
            }
            let want = without.nearest(&q);
            assert_eq!(with.nearest(&q), want, "query {t}");
            assert_eq!(want.0, brute(&cols, &q), "query {t}");
            let start = (want.0 * 1.3 + 1e-3, 0);
            assert_eq!(
                with.nearest_within(&q, start),
                without.nearest_within(&q, start)
            );
            let stop = want.0 * 1.1;
            assert_eq!(
                with.nearest_until(&q, start, stop),
                without.nearest_until(&q, start, stop)
            );
            let (mut a, mut b) = (start, start);
            with.descend(&q, &mut a);
            without.descend(&q, &mut b);
            assert_eq!(a, b, "descent of query {t}");
            let (mut ra, mut rb) = (Vec::new(), Vec::new());
            let r2 = want.0 * 1.44;
            assert_eq!(
                with.within(&q, r2, n, &mut ra),
                without.within(&q, r2, n, &mut rb)
            );
            assert_eq!(ra, rb, "range of query {t}");
            // A radius at exactly a point's computed distance keeps that point.
            let row_t: Vec<Vec<f32>> = cols.iter().map(|c| vec![c[t]]).collect();
            let r2 = brute(&row_t, &q);
            let (mut ra, mut rb) = (Vec::new(), Vec::new());
            assert_eq!(
                with.within(&q, r2, n, &mut ra),
                without.within(&q, r2, n, &mut rb)
            );
            assert_eq!(ra, rb, "tight range of query {t}");
            assert!(
                ra.iter().any(|x| x.1 as usize == t),
                "query {t} keeps row {t}"
            );
            if want.0 > 0.0 {
                skipped += skipped_at(&q, want.0);
                reached += blocks;
            }
        }
        // Most blocks hold no point as near as the nearest.
        assert!(
            reached > 0 && skipped > reached / 2,
            "skipped {skipped} of {reached} blocks"
        );
        // Queries beyond the sketch's grid, 3 and 100 times the data's extent out
        // along the first axis of its subspace and across it: the same answers, and
        // blocks still skipped (with the distance beyond the grid's edge; far out,
        // many blocks lie at about the nearest distance: 492 of 1,252 here).
        let (mut far_skipped, mut far_reached) = (0, 0);
        for (t, out) in [3.0f32, 100.0, -3.0, -100.0].into_iter().enumerate() {
            let q: Vec<f32> = (0..dim)
                .map(|d| {
                    let along = out * 4.0 * basis[0][d];
                    let across = if t % 2 == 0 { 0.0 } else { out * 0.3 };
                    along + across
                })
                .collect();
            let want = without.nearest(&q);
            assert_eq!(with.nearest(&q), want, "far query {t}");
            let start = (want.0 * 1.3, 0);
            assert_eq!(
                with.nearest_within(&q, start),
                without.nearest_within(&q, start)
            );
            let (mut ra, mut rb) = (Vec::new(), Vec::new());
            with.within(&q, want.0 * 1.44, n, &mut ra);
            without.within(&q, want.0 * 1.44, n, &mut rb);
            assert_eq!(ra, rb, "range of far query {t}");
            far_skipped += skipped_at(&q, want.0);
            far_reached += blocks;
        }
        assert!(
            far_skipped > far_reached / 4,
            "far queries skipped {far_skipped} of {far_reached} blocks"
        );
        // A query far beyond the data (distances near the top of `f32`'s range): the
        // same answers.
        let far: Vec<f32> = (0..dim).map(|d| 1.3e19 * basis[0][d]).collect();
        assert_eq!(with.nearest(&far), without.nearest(&far));
        let (mut ra, mut rb) = (Vec::new(), Vec::new());
        with.within(&far, f32::MAX, n, &mut ra);
        without.within(&far, f32::MAX, n, &mut rb);
        assert_eq!(ra, rb, "range of the far query");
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

    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let mut r = doie_base::rng::stream(4, "wide-tree-simd");
        let (dim, n, k, o) = (19, 3000, 20, 15);
        let cols: Vec<Vec<f32>> = (0..dim)
            .map(|_| (0..n).map(|_| r.gen::<f32>() * 2.0 - 0.5).collect())
            .collect();
        let mut t = WideTree::build(&cols, 0, n);
        let mut qs = Vec::new();
        for j in 0..k {
            for (d, c) in cols.iter().enumerate() {
                qs.push(if d < o {
                    c[7]
                } else {
                    (j as f32 * 0.37 + d as f32).sin()
                });
            }
        }
        let mut results = Vec::new();
        // Levels the CPU lacks run as plain code (`simd::at`), so every one is valid.
        for simd in [Level::Avx512, Level::Avx2, Level::Plain] {
            t.simd = simd;
            let mut g = vec![(f32::INFINITY, usize::MAX); k];
            t.nearest_group(o, &qs, &mut g);
            let one: Vec<(f32, usize)> = qs.chunks_exact(dim).map(|q| t.nearest(q)).collect();
            for (j, q) in qs.chunks_exact(dim).enumerate() {
                assert_eq!(g[j].0, brute(&cols, q), "{simd:?} group query {j}");
                assert_eq!(one[j].0, g[j].0, "{simd:?} query {j}");
            }
            results.push(g.iter().map(|x| x.0.to_bits()).collect::<Vec<_>>());
        }
        assert!(results.windows(2).all(|w| w[0] == w[1]));
    }
}
