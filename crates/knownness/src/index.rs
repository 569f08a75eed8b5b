//! Nearest-neighbour index over (already scaled) points: exact nearest squared
//! Euclidean distance, by k-d tree (`super::tree::WideTree`) or brute-force scan.
//!
//! # Layout and why
//!
//! Points are stored once, dimension-major (one column per coordinate), which makes the
//! brute-force scan vectorise across points. Over them sits a small *forest* of
//! immutable k-d trees, each covering a contiguous range of rows, plus a *tail* of the
//! newest rows that no tree covers yet, which is scanned. Inserting appends to the tail;
//! when the tail reaches `TAIL_ROWS` it becomes a tree, and trees of similar size are
//! merged (the logarithmic method), so inserting `n` points costs `O(n log^2 n)` in total
//! and a query looks at `O(log n)` trees. [`NearestIndex::compact`] (called by the
//! covering set after each episode) merges everything into one tree, so the queries of
//! the training updates hit a single tree.
//!
//! The trees split each node on its widest dimension (see `super::tree`); an earlier
//! version used kiddo's trees, whose cyclic splits made queries on PointMaze's
//! anisotropic state-actions (actions scaled by 0.01) several times slower, and whose
//! mutable variant rejects buckets of points sharing a coordinate
//! (`UnsplittableBucket`). Immutable static trees accept any multiset of finite
//! points, exact duplicates included.
//!
//! # Which backend
//!
//! k-d tree leaves are one or more 16-point blocks stored dimension-major, so a
//! block's distances are one vector operation per coordinate (AVX-512 or AVX2 when the
//! CPU has them; the same bits either way). With cell bounds (Arya and Mount's
//! incremental distance) and each search started from the previous answer, the tree
//! answers an update's batch far faster than the scan on the low-dimensional tasks, and
//! one search per state for all its candidates ([`NearestIndex::nearest_sq_groups`]:
//! the state part of each distance summed once, only the candidates that may still
//! improve scanned) helps in 19-D (`benches/knownness_real.rs`). A tree of 16 or more
//! dimensions and 4,096 or more points whose points lie near a subspace also keeps a
//! sketch of their principal coordinates on an integer grid (`super::sketch`): an exact
//! lower bound that lets a one-query search or a range search skip a block without
//! reading its points. [`IndexKind::Auto`] uses the tree up to
//! [`AUTO_TREE_MAX_DIM`] dimensions (all the tree supports) and the scan above; the
//! knownness module times the tree searches against the scan
//! (`NearestIndex::nearest_sq_batch_scan`) and takes the one it measures or predicts
//! faster. With
//! more than one thread ([`doie_base::parallel`]) a batch is cut into one part per
//! thread.
//!
//! All coordinates must be finite (the covering set filters non-finite points out
//! before they reach the index); a query with a non-finite coordinate gets `+inf`.

use super::tree::WideTree;

/// Rows of the tail that are scanned before they are turned into a tree.
pub(crate) const TAIL_ROWS: usize = 256;

/// Largest dimension for which [`IndexKind::Auto`] picks the k-d tree (measured on the
/// tasks' state-actions up to Hopper's 19: `docs/speed-history.md`, "The index alone,
/// on every candidate (Intel Xeon)").
pub const AUTO_TREE_MAX_DIM: usize = 32;

/// Largest dimension the k-d tree backend supports (larger ones scan).
pub(crate) const MAX_TREE_DIM: usize = super::tree::MAX_DIM;

/// Points per block of the brute-force scan.
const BLOCK: usize = 256;

/// Which nearest-neighbour backend to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IndexKind {
    /// k-d tree up to [`AUTO_TREE_MAX_DIM`] dimensions, scan above. Through the
    /// knownness module, candidates (an update's, or one state's when acting) may still
    /// be scanned when timing says the scan is faster (tiny sets, data a tree cannot
    /// split; see `SearchChoice` in [`super`]).
    #[default]
    Auto,
    /// k-d tree (falls back to the scan above `MAX_TREE_DIM` dimensions).
    KdTree,
    /// Brute-force scan of every point.
    BruteForce,
}

impl IndexKind {
    /// Whether this kind uses trees at dimension `dim`.
    pub fn uses_tree(self, dim: usize) -> bool {
        match self {
            IndexKind::Auto => (1..=AUTO_TREE_MAX_DIM).contains(&dim),
            IndexKind::KdTree => (1..=MAX_TREE_DIM).contains(&dim),
            IndexKind::BruteForce => false,
        }
    }
}

/// One immutable tree over rows `start..start + len`.
struct Segment {
    start: usize,
    len: usize,
    tree: WideTree,
}

/// The trees covering rows `0..covered()` in order (the logarithmic method).
struct Forest {
    segs: Vec<Segment>,
}

impl Forest {
    fn new() -> Self {
        Forest { segs: Vec::new() }
    }

    fn covered(&self) -> usize {
        self.segs.last().map_or(0, |s| s.start + s.len)
    }

    fn segments(&self) -> usize {
        self.segs.len()
    }

    fn build(cols: &[Vec<f32>], start: usize, end: usize) -> Segment {
        Segment {
            start,
            len: end - start,
            tree: WideTree::build(cols, start, end),
        }
    }

    /// Covers rows `covered()..end` with a new tree, then merges the last two trees
    /// while the older is at most twice the newer.
    fn extend(&mut self, cols: &[Vec<f32>], end: usize) {
        let start = self.covered();
        if end <= start {
            return;
        }
        self.segs.push(Self::build(cols, start, end));
        while self.segs.len() >= 2 {
            let n = self.segs.len();
            if self.segs[n - 2].len > 2 * self.segs[n - 1].len {
                break;
            }
            let from = self.segs[n - 2].start;
            self.segs.truncate(n - 2);
            self.segs.push(Self::build(cols, from, end));
        }
    }

    /// One tree over rows `0..end`.
    fn compact(&mut self, cols: &[Vec<f32>], end: usize) {
        if self.segs.len() == 1 && self.covered() == end {
            return;
        }
        self.segs.clear();
        if end > 0 {
            self.segs.push(Self::build(cols, 0, end));
        }
    }

    /// The nearest point over every tree, starting from the candidate `best` (a row
    /// and its squared distance; each tree only looks for strictly closer points),
    /// that may stop once its best is at most `stop` ([`WideTree::nearest_until`]).
    #[inline]
    fn nearest_until(&self, q: &[f32], mut best: (f32, usize), stop: f32) -> (f32, usize) {
        for s in &self.segs {
            if best.0 <= stop {
                break;
            }
            let (d2, i) = s.tree.nearest_until(q, (best.0, usize::MAX), stop);
            if i != usize::MAX && d2 < best.0 {
                best = (d2, s.start + i);
            }
        }
        best
    }
}

/// Exact nearest-neighbour index over a growing set of finite points.
pub struct NearestIndex {
    dim: usize,
    kind: IndexKind,
    /// `cols[d][i]` = coordinate `d` of row `i`.
    cols: Vec<Vec<f32>>,
    /// The same points row-major, `rows[i * dim + d]`, for [`NearestIndex::dist_sq`]
    /// (one or two cache lines per row where the columns take one per coordinate).
    rows: Vec<f32>,
    len: usize,
    /// `None`: scan only.
    forest: Option<Forest>,
}

impl std::fmt::Debug for NearestIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NearestIndex")
            .field("dim", &self.dim)
            .field("kind", &self.kind)
            .field("len", &self.len)
            .field("trees", &self.layout().0)
            .field("tail", &self.layout().1)
            .finish()
    }
}

impl NearestIndex {
    /// An empty index for points of dimension `dim`.
    pub fn new(dim: usize, kind: IndexKind) -> Self {
        let forest = kind.uses_tree(dim).then(Forest::new);
        NearestIndex {
            dim,
            kind,
            cols: vec![Vec::new(); dim],
            rows: Vec::new(),
            len: 0,
            forest,
        }
    }

    /// Point dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The backend asked for.
    pub fn kind(&self) -> IndexKind {
        self.kind
    }

    /// Whether trees are in use (false: every query scans).
    pub fn uses_tree(&self) -> bool {
        self.forest.is_some()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the index holds no point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of trees (0 for the scan) and rows in the scanned tail.
    pub fn layout(&self) -> (usize, usize) {
        match &self.forest {
            Some(f) => (f.segments(), self.len - f.covered()),
            None => (0, self.len),
        }
    }

    /// Removes every point (keeps the backend).
    pub fn clear(&mut self) {
        *self = NearestIndex::new(self.dim, self.kind);
    }

    /// Coordinate `d` of row `i`.
    pub(crate) fn coord(&self, i: usize, d: usize) -> f32 {
        self.cols[d][i]
    }

    /// Appends a finite point of length `dim` (the caller checks both).
    pub fn insert(&mut self, p: &[f32]) {
        debug_assert_eq!(p.len(), self.dim);
        for (c, &v) in self.cols.iter_mut().zip(p) {
            c.push(v);
        }
        self.rows.extend_from_slice(p);
        self.len += 1;
        if let Some(f) = &mut self.forest {
            if self.len - f.covered() >= TAIL_ROWS {
                f.extend(&self.cols, self.len);
            }
        }
    }

    /// Appends a finite point like [`NearestIndex::insert`] without building trees as
    /// the tail grows: for bulk loads followed by [`NearestIndex::compact`] (which then
    /// builds one tree instead of the logarithmic method's merges). Queries in between
    /// stay exact; they scan the tail.
    pub fn insert_deferred(&mut self, p: &[f32]) {
        debug_assert_eq!(p.len(), self.dim);
        for (c, &v) in self.cols.iter_mut().zip(p) {
            c.push(v);
        }
        self.rows.extend_from_slice(p);
        self.len += 1;
    }

    /// Merges everything into one tree (no-op for the scan). Queries after this touch a
    /// single tree.
    pub fn compact(&mut self) {
        if let Some(f) = &mut self.forest {
            f.compact(&self.cols, self.len);
        }
    }

    /// Squared distance to the nearest point and its row (`(+inf, usize::MAX)` when the
    /// index is empty or the query is not finite). `q` has length `dim`.
    pub fn nearest(&self, q: &[f32]) -> (f32, usize) {
        assert_eq!(q.len(), self.dim, "query dimension");
        if !q.iter().all(|v| v.is_finite()) {
            return (f32::INFINITY, usize::MAX);
        }
        self.nearest_from(q, (f32::INFINITY, usize::MAX))
    }

    /// An upper bound on the squared nearest distance of `q` and the row attaining it:
    /// one descent per tree (see `WideTree::descend`) and the scan of the rows not yet
    /// in a tree; the exact nearest without trees. The distance is computed like every
    /// search's, so it is the exact squared distance to the returned row.
    pub(crate) fn upper_sq(&self, q: &[f32]) -> (f32, usize) {
        let Some(f) = &self.forest else {
            return self.nearest(q);
        };
        let mut best = (f32::INFINITY, usize::MAX);
        for s in &f.segs {
            let mut b = (best.0, usize::MAX);
            s.tree.descend(q, &mut b);
            if b.1 != usize::MAX && b.0 < best.0 {
                best = (b.0, s.start + b.1);
            }
        }
        let from = f.covered();
        if from < self.len {
            let (d2, i) = scan_one(&self.cols, from, self.len, q);
            if d2 < best.0 {
                best = (d2, i);
            }
        }
        best
    }

    /// Squared distance from `q` to row `i`, summed like every search (dimension 0
    /// first, no fused multiply-add).
    pub(crate) fn dist_sq(&self, q: &[f32], i: usize) -> f32 {
        let mut acc = 0.0f32;
        for (&c, &y) in self.rows[i * self.dim..(i + 1) * self.dim].iter().zip(q) {
            let t = c - y;
            acc += t * t;
        }
        acc
    }

    /// Every row whose squared distance to `q` (as `NearestIndex::dist_sq` computes
    /// it) is at most `r2`, appended to `out` with its distance, in no particular
    /// order: a range search of every tree and a scan of the rest. Gives up (false,
    /// `out` partial) once more than `cap` rows were found. `q` finite, of length
    /// `dim`; `r2` finite.
    pub fn within(&self, q: &[f32], r2: f32, cap: usize, out: &mut Vec<(f32, u32)>) -> bool {
        debug_assert_eq!(q.len(), self.dim);
        assert!(
            self.len <= u32::MAX as usize,
            "rows are u32 in a range search"
        );
        let from = match &self.forest {
            Some(f) => {
                for s in &f.segs {
                    let at = out.len();
                    if !s.tree.within(q, r2, cap, out) {
                        return false;
                    }
                    for e in &mut out[at..] {
                        e.1 += s.start as u32;
                    }
                }
                f.covered()
            }
            None => 0,
        };
        for i in from..self.len {
            let d2 = self.dist_sq(q, i);
            if d2 <= r2 {
                out.push((d2, i as u32));
                if out.len() > cap {
                    return false;
                }
            }
        }
        true
    }

    /// Rows `from..to` whose squared distance to `q` (as [`NearestIndex::dist_sq`]
    /// computes it) is at most `r2`, appended to `out` with it, in row order: a
    /// vectorised scan of 16 rows at a time, and distances only where a block's
    /// nearest is within `r2`.
    pub(crate) fn rows_within(
        &self,
        q: &[f32],
        from: usize,
        to: usize,
        r2: f32,
        out: &mut Vec<(f32, u32)>,
    ) {
        debug_assert_eq!(q.len(), self.dim);
        let to = to.min(self.len);
        let mut s = from;
        while s < to {
            let e = (s + LANES).min(to);
            if range_min(&self.cols, s, e, q) <= r2 {
                for i in s..e {
                    let d2 = self.dist_sq(q, i);
                    if d2 <= r2 {
                        out.push((d2, i as u32));
                    }
                }
            }
            s = e;
        }
    }

    /// The nearest of rows `from..to` (exact, by scanning; `(+inf, usize::MAX)` when
    /// the range is empty), its distance computed as [`NearestIndex::dist_sq`] does.
    pub(crate) fn nearest_in_rows(&self, q: &[f32], from: usize, to: usize) -> (f32, usize) {
        let to = to.min(self.len);
        if from >= to {
            return (f32::INFINITY, usize::MAX);
        }
        scan_one(&self.cols, from, to, q)
    }

    /// [`NearestIndex::nearest`] starting from a known candidate (its squared distance
    /// as [`NearestIndex::dist_sq`] gives it, and its row): the same answer, found with
    /// less search when the candidate is close.
    pub(crate) fn nearest_from(&self, q: &[f32], start: (f32, usize)) -> (f32, usize) {
        self.nearest_until(q, start, -1.0)
    }

    /// [`NearestIndex::nearest_from`] that may stop as soon as its best is at most
    /// `stop`: the exact nearest when that is above `stop`, otherwise some point at
    /// most `stop` away, or `start` itself when it already is (a negative `stop`
    /// never stops early). Points are looked for only strictly closer than `start`.
    pub(crate) fn nearest_until(&self, q: &[f32], start: (f32, usize), stop: f32) -> (f32, usize) {
        let (mut best, from) = match &self.forest {
            Some(f) => (f.nearest_until(q, start, stop), f.covered()),
            None => (start, 0),
        };
        if from < self.len && best.0 > stop {
            let (d2, i) = scan_one(&self.cols, from, self.len, q);
            if d2 < best.0 {
                best = (d2, i);
            }
        }
        best
    }

    /// Squared nearest distances of many queries (`queries.len() = n * dim`, `out.len()
    /// = n`). Allocates nothing. With the scan backend, point blocks are reused across
    /// queries for cache locality.
    pub fn nearest_sq_batch(&self, queries: &[f32], out: &mut [f32]) {
        assert_eq!(queries.len(), out.len() * self.dim, "batch shape");
        let d = self.dim.max(1);
        self.split_over_threads(queries, out, 1, d, |q, o| self.nearest_sq_batch_on(q, o));
    }

    /// [`NearestIndex::nearest_sq_batch`] by the brute-force scan even when trees are
    /// in use (the same bits: every answer is the exact nearest distance, and ties in
    /// distance do not change it).
    pub(crate) fn nearest_sq_batch_scan(&self, queries: &[f32], out: &mut [f32]) {
        assert_eq!(queries.len(), out.len() * self.dim, "batch shape");
        let d = self.dim.max(1);
        self.split_over_threads(queries, out, 1, d, |q, o| self.scan_on(q, o));
    }

    /// Runs `f` on `out.len() / unit` units of work (groups of `unit` answers, each
    /// `unit * d` query values) on the run's threads ([`doie_base::parallel`]), in as
    /// many contiguous parts as threads; on one thread, or for small batches, in one
    /// call. Every answer is an exact nearest distance, found whatever a search starts
    /// from, so the parts give the bits of one call.
    fn split_over_threads<F>(&self, queries: &[f32], out: &mut [f32], unit: usize, d: usize, f: F)
    where
        F: Fn(&[f32], &mut [f32]) + Sync,
    {
        let threads = doie_base::parallel::threads();
        let units = out.len() / unit.max(1);
        // Below this much work (queries times points) a second thread costs more than it saves.
        let work = out.len().saturating_mul(self.len.max(1));
        if threads <= 1 || units < 2 || work < (1 << 20) || queries.len() != out.len() * d {
            return f(queries, out);
        }
        use rayon::prelude::*;
        let per = units.div_ceil(threads) * unit;
        queries
            .par_chunks(per * d)
            .zip(out.par_chunks_mut(per))
            .for_each(|(q, o)| f(q, o));
    }

    fn nearest_sq_batch_on(&self, queries: &[f32], out: &mut [f32]) {
        let d = self.dim;
        assert_eq!(queries.len(), out.len() * d, "batch shape");
        if d == 0 {
            out.fill(if self.len > 0 { 0.0 } else { f32::INFINITY });
            return;
        }
        if self.uses_tree() {
            // Consecutive queries are often close (an update's candidates share their
            // state): the previous answer starts each search.
            let mut prev = usize::MAX;
            for (q, o) in queries.chunks_exact(d).zip(out.iter_mut()) {
                if !q.iter().all(|v| v.is_finite()) {
                    *o = f32::INFINITY;
                    continue;
                }
                let start = if prev < self.len {
                    (self.dist_sq(q, prev), prev)
                } else {
                    (f32::INFINITY, usize::MAX)
                };
                let (d2, i) = self.nearest_from(q, start);
                *o = d2;
                prev = i;
            }
            return;
        }
        self.scan_on(queries, out);
    }

    fn scan_on(&self, queries: &[f32], out: &mut [f32]) {
        let d = self.dim;
        if d == 0 {
            out.fill(if self.len > 0 { 0.0 } else { f32::INFINITY });
            return;
        }
        out.fill(f32::INFINITY);
        scan_batch(&self.cols, self.len, d, queries, out);
        for (q, o) in queries.chunks_exact(d).zip(out.iter_mut()) {
            if !q.iter().all(|v| v.is_finite()) {
                *o = f32::INFINITY;
            }
        }
    }

    /// Squared nearest distances of `n` groups of `k` queries, the `k` queries of a
    /// group sharing their first `shared` coordinates (an update's candidate actions
    /// at one state; `queries.len() = n * k * dim`, `out.len() = n * k`). The same
    /// answers as [`NearestIndex::nearest_sq_batch`], bit for bit; with trees, each
    /// group is one traversal (`WideTree::nearest_group`).
    pub fn nearest_sq_groups(&self, queries: &[f32], k: usize, shared: usize, out: &mut [f32]) {
        assert_eq!(queries.len(), out.len() * self.dim, "batch shape");
        if k == 0 || !out.len().is_multiple_of(k) {
            return self.nearest_sq_groups_on(queries, k, shared, out);
        }
        let d = self.dim.max(1);
        self.split_over_threads(queries, out, k, d, |q, o| {
            self.nearest_sq_groups_on(q, k, shared, o)
        });
    }

    fn nearest_sq_groups_on(&self, queries: &[f32], k: usize, shared: usize, out: &mut [f32]) {
        let d = self.dim;
        assert_eq!(queries.len(), out.len() * d, "batch shape");
        let Some(forest) = &self.forest else {
            return self.nearest_sq_batch_on(queries, out);
        };
        if k <= 1 || d == 0 || d > super::tree::MAX_DIM || shared > d {
            return self.nearest_sq_batch_on(queries, out);
        }
        assert_eq!(out.len() % k, 0, "whole groups");
        let mut best = [(f32::INFINITY, usize::MAX); super::tree::MAX_GROUP];
        let mut local = [(f32::INFINITY, usize::MAX); super::tree::MAX_GROUP];
        let groups = queries.len() / (k * d);
        for g in 0..groups {
            let gq = &queries[g * k * d..(g + 1) * k * d];
            let go = &mut out[g * k..(g + 1) * k];
            // Sub-groups of at most MAX_GROUP queries.
            for (sq, so) in gq
                .chunks(super::tree::MAX_GROUP * d)
                .zip(go.chunks_mut(super::tree::MAX_GROUP))
            {
                let m = so.len();
                let finite = sq.iter().all(|v| v.is_finite());
                if !finite {
                    for (q, o) in sq.chunks_exact(d).zip(so.iter_mut()) {
                        *o = self.nearest(q).0;
                    }
                    continue;
                }
                best[..m].fill((f32::INFINITY, usize::MAX));
                for seg in &forest.segs {
                    for (l, b) in local[..m].iter_mut().zip(&best[..m]) {
                        *l = (b.0, usize::MAX);
                    }
                    seg.tree.nearest_group(shared, sq, &mut local[..m]);
                    for (b, l) in best[..m].iter_mut().zip(&local[..m]) {
                        if l.1 != usize::MAX && l.0 < b.0 {
                            *b = (l.0, seg.start + l.1);
                        }
                    }
                }
                let from = forest.covered();
                for ((q, o), b) in sq.chunks_exact(d).zip(so.iter_mut()).zip(&best[..m]) {
                    let mut v = b.0;
                    if from < self.len {
                        let (d2, _) = scan_one(&self.cols, from, self.len, q);
                        if d2 < v {
                            v = d2;
                        }
                    }
                    *o = v;
                }
            }
        }
    }
}

/// Lanes of the register-accumulated scan (one AVX-512 vector of `f32`).
const LANES: usize = 16;

/// Minimum squared distance from `q` to rows `start..end`. Accumulates 16 points at a
/// time in registers over all dimensions (one load per coordinate), in the same
/// summation order as a plain per-point loop (dimension 0 first; no fused
/// multiply-add, so every code path gives bit-identical sums). NaN coordinates would
/// lose every comparison; the index holds none.
#[inline(always)]
fn range_min_impl(cols: &[Vec<f32>], start: usize, end: usize, q: &[f32]) -> f32 {
    let mut lane_best = [f32::INFINITY; LANES];
    let mut i = start;
    while i + LANES <= end {
        let mut acc = [0.0f32; LANES];
        for (c, &qd) in cols.iter().zip(q) {
            let x: &[f32; LANES] = c[i..i + LANES].try_into().expect("lane slice");
            for l in 0..LANES {
                let t = x[l] - qd;
                acc[l] += t * t;
            }
        }
        for l in 0..LANES {
            lane_best[l] = if acc[l] < lane_best[l] {
                acc[l]
            } else {
                lane_best[l]
            };
        }
        i += LANES;
    }
    let mut best = lane_best.iter().copied().fold(f32::INFINITY, f32::min);
    while i < end {
        let mut a = 0.0f32;
        for (c, &qd) in cols.iter().zip(q) {
            let t = c[i] - qd;
            a += t * t;
        }
        best = best.min(a);
        i += 1;
    }
    best
}

/// The scan of a whole batch: point blocks of [`BLOCK`] rows stay in cache while every
/// query visits them. `out` must start at `+inf`.
#[inline(always)]
fn batch_impl(cols: &[Vec<f32>], len: usize, dim: usize, queries: &[f32], out: &mut [f32]) {
    let mut start = 0;
    while start < len {
        let end = (start + BLOCK).min(len);
        for (q, o) in queries.chunks_exact(dim).zip(out.iter_mut()) {
            let m = range_min_impl(cols, start, end, q);
            if m < *o {
                *o = m;
            }
        }
        start = end;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn batch_avx512(cols: &[Vec<f32>], len: usize, dim: usize, queries: &[f32], out: &mut [f32]) {
    batch_impl(cols, len, dim, queries, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn batch_avx2(cols: &[Vec<f32>], len: usize, dim: usize, queries: &[f32], out: &mut [f32]) {
    batch_impl(cols, len, dim, queries, out)
}

/// Scans rows `0..len` for every query, with the widest vector unit the CPU has
/// (checked at run time; the results are the same on every path).
fn scan_batch(cols: &[Vec<f32>], len: usize, dim: usize, queries: &[f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { batch_avx512(cols, len, dim, queries, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { batch_avx2(cols, len, dim, queries, out) };
        }
    }
    batch_impl(cols, len, dim, queries, out)
}

/// Exact nearest (squared distance, row) among rows `start..end` by scanning.
fn scan_one(cols: &[Vec<f32>], start: usize, end: usize, q: &[f32]) -> (f32, usize) {
    let mut best = f32::INFINITY;
    let mut s = start;
    let mut best_block = start;
    while s < end {
        let e = (s + BLOCK).min(end);
        let m = range_min(cols, s, e, q);
        if m < best {
            best = m;
            best_block = s;
        }
        s = e;
    }
    if best == f32::INFINITY {
        return (best, usize::MAX);
    }
    // Find the row inside the best block (same summation order, so an exact match).
    let e = (best_block + BLOCK).min(end);
    for i in best_block..e {
        let mut a = 0.0f32;
        for (c, &qd) in cols.iter().zip(q) {
            let t = c[i] - qd;
            a += t * t;
        }
        if a == best {
            return (best, i);
        }
    }
    (best, best_block)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn range_min_avx512(cols: &[Vec<f32>], start: usize, end: usize, q: &[f32]) -> f32 {
    range_min_impl(cols, start, end, q)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn range_min_avx2(cols: &[Vec<f32>], start: usize, end: usize, q: &[f32]) -> f32 {
    range_min_impl(cols, start, end, q)
}

/// [`range_min_impl`] dispatched like [`scan_batch`].
fn range_min(cols: &[Vec<f32>], start: usize, end: usize, q: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { range_min_avx512(cols, start, end, q) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { range_min_avx2(cols, start, end, q) };
        }
    }
    range_min_impl(cols, start, end, q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// Independent reference: f64 scan over row-major points.
    fn reference(points: &[f32], dim: usize, q: &[f32]) -> f64 {
        points
            .chunks_exact(dim)
            .map(|p| {
                p.iter()
                    .zip(q)
                    .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn check(dim: usize, kind: IndexKind, duplicates: bool, seed: u64) {
        let mut r = doie_base::rng::stream(seed, "index-test");
        let mut idx = NearestIndex::new(dim, kind);
        assert_eq!(idx.uses_tree(), kind.uses_tree(dim), "backend at dim {dim}");
        let mut points: Vec<f32> = Vec::new();
        let mut queries = Vec::new();
        // Several "episodes" of insertions of varying size, with checks in between,
        // so that queries see forests of several trees plus a tail.
        for ep in 0..8 {
            let n = [5, 300, 1, 700, 257, 2000, 40, 900][ep];
            for _ in 0..n {
                let p: Vec<f32> = if duplicates && !points.is_empty() && r.gen_bool(0.4) {
                    let j = r.gen_range(0..points.len() / dim);
                    points[j * dim..(j + 1) * dim].to_vec()
                } else {
                    (0..dim)
                        .map(|d| {
                            // A constant column and a low-cardinality one stress the tree's
                            // splitting when duplicates are on.
                            if duplicates && d == 0 {
                                0.5
                            } else if duplicates && d == 1 {
                                f32::from(r.gen_range(0u8..3))
                            } else {
                                r.gen::<f32>()
                            }
                        })
                        .collect()
                };
                idx.insert(&p);
                points.extend_from_slice(&p);
            }
            if ep % 3 == 2 {
                idx.compact();
            }
            queries.clear();
            for i in 0..200 {
                if i % 4 == 0 {
                    // exactly at a stored point
                    let j = r.gen_range(0..points.len() / dim);
                    queries.extend_from_slice(&points[j * dim..(j + 1) * dim]);
                } else {
                    queries.extend((0..dim).map(|_| r.gen_range(-0.2f32..1.2)));
                }
            }
            let mut out = vec![0.0f32; 200];
            idx.nearest_sq_batch(&queries, &mut out);
            for (i, q) in queries.chunks_exact(dim).enumerate() {
                let want = reference(&points, dim, q);
                let (got, row) = idx.nearest(q);
                let tol = 1e-5 * want.max(1e-3);
                assert!(
                    (f64::from(got) - want).abs() <= tol,
                    "dim {dim} {kind:?} ep {ep} q {i}: got {got} want {want}"
                );
                assert!((f64::from(out[i]) - want).abs() <= tol, "batch differs");
                let at = reference(&points[row * dim..(row + 1) * dim], dim, q);
                assert!(
                    (at - want).abs() <= tol,
                    "returned row is not a nearest one"
                );
                if i % 4 == 0 {
                    assert_eq!(got, 0.0);
                }
            }
        }
        assert_eq!(idx.len(), points.len() / dim);
    }

    #[test]
    fn tree_batches_of_candidates_sharing_a_state_equal_the_scan_bit_for_bit() {
        // Points near a 3-D curve in `dim` dimensions (like a task's state-actions),
        // queries as an update makes them: 64 states times 20 actions, the state part
        // shared by consecutive queries; some queries exactly at stored points, one not
        // finite.
        for (dim, act) in [(4, 2), (7, 1), (10, 4), (19, 4)] {
            let mut r = doie_base::rng::stream(dim as u64, "shared-state");
            let mut scan = NearestIndex::new(dim, IndexKind::BruteForce);
            let mut tree = NearestIndex::new(dim, IndexKind::KdTree);
            assert!(tree.uses_tree() && !scan.uses_tree());
            let mut stored = Vec::new();
            for ep in 0..6 {
                for _ in 0..900 {
                    let t: [f32; 3] = [r.gen(), r.gen(), r.gen()];
                    let p: Vec<f32> = (0..dim)
                        .map(|d| (t[d % 3] * (d + 1) as f32).sin() * 2.0 + 0.01 * r.gen::<f32>())
                        .collect();
                    scan.insert(&p);
                    tree.insert(&p);
                    stored.extend_from_slice(&p);
                }
                if ep % 2 == 1 {
                    tree.compact();
                }
            }
            // Then 700 more without compacting: the queries see several trees and a
            // scanned tail, so the best distance must carry from one to the next.
            for _ in 0..700 {
                let p: Vec<f32> = (0..dim).map(|_| r.gen_range(-2.0f32..2.0)).collect();
                scan.insert(&p);
                tree.insert(&p);
                stored.extend_from_slice(&p);
            }
            let (trees, tail) = tree.layout();
            assert!(
                trees >= 2 && tail > 0,
                "dim {dim}: {trees} trees, tail {tail}"
            );
            let mut q = Vec::new();
            for s in 0..64 {
                // Every fifth state is a stored point's, and one of its candidates that
                // point's action: an exact hit.
                let hit = (s % 5 == 0).then(|| r.gen_range(0..stored.len() / dim));
                let state: Vec<f32> = match hit {
                    Some(j) => stored[j * dim..j * dim + dim - act].to_vec(),
                    None => (0..dim - act).map(|_| r.gen_range(-2.2f32..2.2)).collect(),
                };
                for a in 0..20 {
                    q.extend_from_slice(&state);
                    match hit {
                        Some(j) if a == 3 => {
                            q.extend_from_slice(&stored[j * dim + dim - act..(j + 1) * dim])
                        }
                        _ => q.extend((0..act).map(|_| r.gen_range(-2.0f32..2.0))),
                    }
                }
            }
            q[5 * dim] = f32::NAN;
            let n = q.len() / dim;
            let (mut a, mut b) = (vec![0f32; n], vec![0f32; n]);
            scan.nearest_sq_batch(&q, &mut a);
            tree.nearest_sq_batch(&q, &mut b);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "dim {dim}");
            // One traversal per state for its 20 candidates; and groups of 80 (more
            // than a traversal serves at once) and of 1.
            let mut c = vec![0f32; n];
            tree.nearest_sq_groups(&q, 20, dim - act, &mut c);
            assert_eq!(bits(&a), bits(&c), "dim {dim}: groups of 20");
            tree.nearest_sq_groups(&q, 80, 0, &mut c);
            assert_eq!(
                bits(&a),
                bits(&c),
                "dim {dim}: groups of 80, nothing shared"
            );
            tree.nearest_sq_groups(&q, 1, dim - act, &mut c);
            assert_eq!(bits(&a), bits(&c), "dim {dim}: groups of 1");
            scan.nearest_sq_groups(&q, 20, dim - act, &mut c);
            assert_eq!(bits(&a), bits(&c), "dim {dim}: the scan's groups");
            // The forced scan of a tree index (the knownness module's third search).
            c.fill(-1.0);
            tree.nearest_sq_batch_scan(&q, &mut c);
            assert_eq!(bits(&a), bits(&c), "dim {dim}: the tree index scanned");
            // On two threads (the batch is cut in two parts): the same bits.
            doie_base::parallel::set_threads(2);
            for (name, idx, k) in [
                ("tree", &tree, 1),
                ("tree", &tree, 20),
                ("scan", &scan, 1),
                ("tree scanned", &tree, 0),
            ] {
                c.fill(-1.0);
                if k == 0 {
                    idx.nearest_sq_batch_scan(&q, &mut c);
                } else if k == 1 {
                    idx.nearest_sq_batch(&q, &mut c);
                } else {
                    idx.nearest_sq_groups(&q, k, dim - act, &mut c);
                }
                assert_eq!(
                    bits(&a),
                    bits(&c),
                    "dim {dim}: {name}, groups of {k}, two threads"
                );
            }
            doie_base::parallel::set_threads(1);
            assert!(a[5].is_infinite());
            assert!(a.iter().filter(|&&x| x == 0.0).count() >= 13);
        }
    }

    #[test]
    fn within_finds_exactly_the_rows_in_the_ball_and_gives_up_past_its_cap() {
        let mut r = doie_base::rng::stream(31, "index-within");
        for (dim, kind) in [
            (7, IndexKind::KdTree),
            (19, IndexKind::KdTree),
            (5, IndexKind::BruteForce),
        ] {
            let mut idx = NearestIndex::new(dim, kind);
            // Inserted one by one: several trees and a scanned tail; duplicates too.
            for i in 0..3000 {
                let p: Vec<f32> = if i % 10 == 9 {
                    (0..dim).map(|d| idx.coord(i - 1, d)).collect()
                } else {
                    (0..dim).map(|_| r.gen_range(-1.0..1.0)).collect()
                };
                idx.insert(&p);
            }
            assert!(kind == IndexKind::BruteForce || idx.layout().0 > 1 && idx.layout().1 > 0);
            let mut out = Vec::new();
            for t in 0..60 {
                let q: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.2..1.2)).collect();
                let mut d2: Vec<(f32, u32)> = (0..idx.len())
                    .map(|i| (idx.dist_sq(&q, i), i as u32))
                    .collect();
                d2.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                // A radius at a point's exact distance (that point is in), or between.
                let m = [0, 3, 40, 200][t % 4];
                let r2 = if t % 3 == 0 {
                    d2[m].0
                } else {
                    (d2[m].0 + d2[m + 1].0) / 2.0
                };
                let want: Vec<(f32, u32)> = d2.iter().copied().filter(|e| e.0 <= r2).collect();
                out.clear();
                assert!(idx.within(&q, r2, 3000, &mut out));
                out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                assert_eq!(out, want, "dim {dim} {kind:?} ball of {} rows", want.len());
                out.clear();
                if want.len() > 1 {
                    assert!(
                        !idx.within(&q, r2, want.len() - 1, &mut out),
                        "past the cap"
                    );
                }
                out.clear();
                assert!(idx.within(&q, r2, want.len(), &mut out));
            }
        }
    }

    #[test]
    fn tree_matches_brute_force_4d_and_19d() {
        // 13, 19 and 32 use zero-padded trees of width 16, 24 and 32.
        for (dim, seed) in [(4, 1), (19, 2), (3, 3), (32, 4), (1, 5), (13, 6), (12, 7)] {
            check(dim, IndexKind::KdTree, false, seed);
            check(dim, IndexKind::KdTree, true, seed + 100);
        }
    }

    #[test]
    fn scan_and_auto_match_brute_force() {
        for (dim, seed) in [(4, 7), (19, 8), (40, 9)] {
            check(dim, IndexKind::BruteForce, true, seed);
            check(dim, IndexKind::Auto, true, seed + 1);
        }
    }

    #[test]
    fn deferred_inserts_give_the_same_answers_before_and_after_compaction() {
        let mut r = doie_base::rng::stream(11, "deferred");
        let dim = 5;
        let pts: Vec<f32> = (0..3000 * dim).map(|_| r.gen_range(-1.0f32..1.0)).collect();
        let mut eager = NearestIndex::new(dim, IndexKind::KdTree);
        let mut bulk = NearestIndex::new(dim, IndexKind::KdTree);
        for p in pts.chunks_exact(dim) {
            eager.insert(p);
            bulk.insert_deferred(p);
        }
        assert_eq!(bulk.layout(), (0, 3000), "no tree before the compaction");
        let q: Vec<f32> = (0..200 * dim).map(|_| r.gen_range(-1.2f32..1.2)).collect();
        let (mut a, mut b) = (vec![0f32; 200], vec![0f32; 200]);
        eager.nearest_sq_batch(&q, &mut a);
        bulk.nearest_sq_batch(&q, &mut b);
        assert_eq!(a, b, "the tail scan answers like the trees");
        bulk.compact();
        assert_eq!(bulk.layout(), (1, 0));
        bulk.nearest_sq_batch(&q, &mut b);
        assert_eq!(a, b);
        for (qq, &d2) in q.chunks_exact(dim).zip(&a) {
            let want = reference(&pts, dim, qq);
            assert!(
                (f64::from(d2) - want).abs() <= 1e-5 * want + 1e-12,
                "{d2} vs {want}"
            );
        }
    }

    #[test]
    fn upper_bounds_and_early_stops_keep_their_promises() {
        let mut r = doie_base::rng::stream(12, "upper-stop");
        for (dim, kind) in [
            (3, IndexKind::KdTree),
            (19, IndexKind::KdTree),
            (4, IndexKind::BruteForce),
        ] {
            let mut idx = NearestIndex::new(dim, kind);
            let mut pts = Vec::new();
            // Trees of several sizes and a tail not yet in a tree.
            for n in [700, 300, 90] {
                for _ in 0..n {
                    let p: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.0f32..1.0)).collect();
                    idx.insert(&p);
                    pts.extend(p);
                }
            }
            for _ in 0..200 {
                let q: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.3f32..1.3)).collect();
                let exact = idx.nearest(&q);
                let want = reference(&pts, dim, &q);
                assert!((f64::from(exact.0) - want).abs() <= 1e-5 * want + 1e-12);
                // An upper bound, attained by the row it names.
                let u = idx.upper_sq(&q);
                assert!(u.0 >= exact.0, "{} below the nearest {}", u.0, exact.0);
                assert_eq!(u.0.to_bits(), idx.dist_sq(&q, u.1).to_bits());
                for stop in [-1.0, 0.5 * exact.0, exact.0, 1.5 * exact.0, u.0, 2.0 * u.0] {
                    let e = idx.nearest_until(&q, u, stop);
                    if exact.0 > stop {
                        assert_eq!(e.0.to_bits(), exact.0.to_bits(), "stop {stop}: exact");
                    } else {
                        assert!(e.0 <= stop, "stop {stop}: {} is farther", e.0);
                        assert_eq!(e.0.to_bits(), idx.dist_sq(&q, e.1).to_bits());
                    }
                }
            }
        }
    }

    #[test]
    fn many_identical_points_do_not_break_the_tree() {
        let mut idx = NearestIndex::new(4, IndexKind::KdTree);
        for _ in 0..5000 {
            idx.insert(&[1.0, 2.0, 3.0, 4.0]);
        }
        idx.compact();
        assert_eq!(idx.layout(), (1, 0));
        assert_eq!(idx.nearest(&[1.0, 2.0, 3.0, 5.0]).0, 1.0);
    }

    #[test]
    fn empty_and_non_finite_queries() {
        let mut idx = NearestIndex::new(3, IndexKind::KdTree);
        assert_eq!(idx.nearest(&[0.0; 3]).0, f32::INFINITY);
        idx.insert(&[0.0; 3]);
        assert_eq!(idx.nearest(&[f32::NAN, 0.0, 0.0]).0, f32::INFINITY);
        let mut out = [0.0f32; 2];
        idx.nearest_sq_batch(&[3.0, 4.0, 0.0, f32::INFINITY, 0.0, 0.0], &mut out);
        assert_eq!(out, [25.0, f32::INFINITY]);
    }
}
