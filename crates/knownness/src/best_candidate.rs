//! The best candidate of each state under a value that is monotone in the candidate's
//! nearest covering distance, found without the exact distance of every candidate
//! ([`best_candidates_by`], for any [`DistanceValues`]); and DOIE's optimistic blend,
//! the value it is used for ([`blend`], [`best_candidates`]).
//!
//! `Q+ = k Q' + (1 - k) Q_max(s)` (paper eq. 2), `Q' = min(Q, Q_max(s))` when targets
//! are clipped, computed as `Q_max + k (Q' - Q_max)` ([`blend`]). The TD target (eq. 3)
//! needs only the largest `Q+` among each next state's candidates, and `Q+` of a
//! candidate is a monotone function of its nearest covering distance. So the search:
//! - bounds each candidate's value from a cheap upper bound on its distance: the
//!   distance to its hint (the row found for the same state and candidate in an
//!   earlier call, see [`crate::hints::HintCache`]), else one descent of
//!   each tree;
//! - takes the candidates in the order of their values at distance 0 (`Q'`), skipping
//!   those whose bound is below the best so far, and valuing those whose value does
//!   not depend on the distance (`Q' = Q_max`) without a search;
//! - stops a search as soon as it finds a point near enough to prove that its
//!   candidate loses (or within epsilon, where the value is exact), and otherwise
//!   finishes it exactly;
//! - answers a candidate's search from its own neighbour list instead when the list
//!   serves its query (the exact nearest, see [`StateLists`]); a state keeps lists for
//!   two candidates, and builds one at most per call: for the candidate that won its
//!   last call, at that candidate's search from its hint, when its list does not
//!   serve it (with no winner recorded: at the first exact search, when no list
//!   serves its candidate).
//!
//! The answers are those of computing every candidate's value from its exact nearest
//! distance and taking [`doie_base::argmax`] of each row, bit for bit: each winner's
//! value is computed by the same formula from its exact nearest distance, and a
//! candidate is dropped only when its value cannot reach the winner's (the formula is
//! monotone in the distance up to [`DistanceValues::slack`]).

use crate::cover::CoveringSet;
use crate::index::NearestIndex;
use crate::kernel::Kernel;
use crate::near_list::StateLists;
use crate::tree::MAX_GROUP;

/// The blend of one candidate, `k Q' + (1 - k) q_max` with `Q' = min(q, q_max)` if
/// clip, computed as `q_max + k (Q' - q_max)`. In `f32` this form is exactly monotone
/// in `k` (one rounded product with a fixed factor, one rounded sum), it equals
/// `q_max` whenever `Q' = q_max` or `k = 0`, and with the clip it never exceeds
/// `q_max`; the form `k Q' + (1 - k) q_max` (the release's) rounds three times and
/// can land an ulp above `q_max`. The price: at `k = 1` it gives `Q'` only up to a
/// rounding at the scale of `|Q' - q_max|` (the release's form gives `Q'` exactly).
#[inline]
pub fn blend(q: f32, k: f32, q_max: f32, clip: bool) -> f32 {
    q_max + k * (clipped(q, q_max, clip) - q_max)
}

/// `Q'`: `q`, clipped at `q_max` when `clip`.
#[inline]
fn clipped(q: f32, q_max: f32, clip: bool) -> f32 {
    if clip {
        q.min(q_max)
    } else {
        q
    }
}

/// Most candidates per state [`best_candidates`] serves, the size of its stack
/// buffers (the tree's group size; more candidates: compute every value).
pub const MAX_CANDIDATES: usize = MAX_GROUP;

/// The knownness and blend settings of a call.
#[derive(Debug, Clone, Copy)]
pub struct Blend {
    /// The knownness kernel.
    pub kernel: Kernel,
    /// Its lengthscale.
    pub d0: f32,
    /// Whether `Q` is clipped at `Q_max(s)` first.
    pub clip: bool,
}

/// The values of one state's candidates as functions of their squared nearest
/// covering distances (scaled units), each monotone in the distance (either way) up to
/// [`DistanceValues::slack`]: what [`best_candidates_by`] maximises.
pub trait DistanceValues {
    /// The value of candidate `j` at squared nearest distance `d2`: the formula of the
    /// full computation, whose largest value (the first among ties) is the answer.
    fn at(&self, j: usize, d2: f32) -> f32;

    /// At least how far rounding can move candidate `j`'s value away from a monotone
    /// function of the distance (0 for a formula of correctly rounded operations).
    fn slack(&self, _j: usize) -> f32 {
        0.0
    }

    /// Whether candidate `j`'s value is the same at every distance (it is then valued
    /// without a search).
    fn constant(&self, _j: usize) -> bool {
        false
    }

    /// A squared distance nearer than which candidate `j`'s value is below `best`, if
    /// one is known: a heuristic that lets a search stop early (every use checks it
    /// with [`DistanceValues::at`]); `None` stops none.
    fn radius_sq(&self, _j: usize, _best: f32) -> Option<f32> {
        None
    }

    /// Whether every input of the values is finite; if not, every candidate is
    /// searched exactly (NaN values never win, as in `argmax`).
    fn finite(&self) -> bool {
        true
    }
}

/// An upper bound on candidate `j`'s value when its squared nearest distance is at
/// most `d2`, given its value `at0` at distance 0 (the value is monotone in the
/// distance, so the larger of its values at 0 and `d2`, plus the slack).
#[inline]
fn upper<V: DistanceValues>(v: &V, j: usize, at0: f32, d2: f32) -> f32 {
    at0.max(v.at(j, d2)) + v.slack(j)
}

/// DOIE's blend of one state's candidates: [`blend`] of each `Q` with the knownness
/// of its distance.
struct Values<'a> {
    q: &'a [f32],
    q_max: f32,
    cover: &'a CoveringSet,
    b: Blend,
}

impl Values<'_> {
    /// `Q'` of candidate `j`.
    #[inline]
    fn clipped(&self, j: usize) -> f32 {
        clipped(self.q[j], self.q_max, self.b.clip)
    }
}

impl DistanceValues for Values<'_> {
    /// The approximate distance, the kernel, the blend.
    #[inline]
    fn at(&self, j: usize, d2: f32) -> f32 {
        let k = self
            .b
            .kernel
            .eval(self.cover.approx_distance(d2), self.b.d0);
        blend(self.q[j], k, self.q_max, self.b.clip)
    }

    /// The approximate distance, the blend and the kernels built of
    /// basic operations (rounded correctly, hence monotone) are exactly monotone: no
    /// slack. The two kernels of `exp` are monotone only up to `exp`'s rounding (a few
    /// units in the last place of `k <= 1`, times `|Q' - q_max| <= |Q| + |q_max|`):
    /// a slack about 40 times that.
    #[inline]
    fn slack(&self, j: usize) -> f32 {
        match self.b.kernel {
            Kernel::Exponential | Kernel::Normal => {
                1e-5 * (self.q[j].abs() + self.q_max.abs()) + f32::MIN_POSITIVE
            }
            _ => 0.0,
        }
    }

    /// `Q' = q_max`: the value is `q_max` exactly, at any distance.
    #[inline]
    fn constant(&self, j: usize) -> bool {
        self.clipped(j) == self.q_max
    }

    /// `None` when the value does not grow with the distance (`Q' > Q_max` unclipped,
    /// or the kernel grows with the distance) or no radius exists.
    fn radius_sq(&self, j: usize, best: f32) -> Option<f32> {
        let (qm, q) = (f64::from(self.q_max), f64::from(self.clipped(j)));
        if qm <= q {
            return None;
        }
        // Q+ = qm - k (qm - q) < best  <=>  k > (qm - best) / (qm - q).
        let level = (qm - f64::from(best - self.slack(j))) / (qm - q);
        let d = self.b.kernel.distance_at(level, f64::from(self.b.d0))?;
        let r = d + f64::from(self.cover.epsilon());
        Some((r * r * (1.0 - 1e-4)) as f32)
    }

    #[inline]
    fn finite(&self) -> bool {
        self.q_max.is_finite() && self.q.iter().all(|x| x.is_finite())
    }
}

/// The first of the largest values of a row (`(0, -inf)` when none is above `-inf`),
/// as [`doie_base::argmax`] picks it, from candidates that were computed.
#[inline]
fn better(v: f32, j: usize, best: (usize, f32)) -> bool {
    v > best.1 || (v == best.1 && j < best.0)
}

/// One call's candidates and their values for [`best_candidates`].
#[derive(Debug, Clone, Copy)]
pub struct CandidateValues<'a> {
    /// `n * k * dim` scaled candidates (see [`best_candidates`]).
    pub scaled: &'a [f32],
    /// Candidates per state.
    pub k: usize,
    /// `n * k` Q-values.
    pub q: &'a [f32],
    /// `n` values of `Q_max(s)`.
    pub q_max: &'a [f32],
}

/// For each of `n = best.len()` states: the first candidate with the largest blended
/// value and that value, exactly as `rbf::argmax` over the row of blended values gives
/// them (`(0, -inf)` when no value is above `-inf`).
///
/// In `c`, `scaled` holds the states' `k` candidates, scaled, concatenated (`n * k * dim`, as
/// [`crate::Knownness::scaled_candidates`] gives them), `q` their Q-values
/// (`n * k`), `q_max` each state's `Q_max(s)`. The index of `cover` should use trees
/// (otherwise every candidate is searched exactly). `k <=` [`MAX_CANDIDATES`]. Runs
/// on the run's threads for large batches, with the same answers.
///
/// `hints` (`n * k`) name for each candidate a covering row to start its search from
/// ([`NO_ROW`], or any row not in the set: none), such as the row found for the same
/// state and candidate in an earlier call ([`crate::hints::HintCache`]). Any
/// hint gives the same
/// answers; a near one saves the search most of its work. On return each holds a row
/// near its candidate: the nearest where the search was exact, else the nearest
/// found.
///
/// `lists` holds each state's neighbour lists ([`StateLists`], kept from an earlier
/// call; empty ones where none), or is empty (no lists). A search whose query its
/// candidate's list serves takes the exact nearest from the list (where an early stop
/// would have done). Each state records the candidate that won its call
/// (`StateLists::winner`); when that candidate's list does not serve it at the next
/// call, its search from a hint (exact, or one that may stop early) builds the list
/// anew, in place of its old one or of the less recently useful of the two (with no
/// winner recorded: the first exact search, when no list serves its candidate),
/// unless a build was refused there lately (`StateLists::refused`). Any lists give
/// the same answers.
pub fn best_candidates(
    cover: &CoveringSet,
    b: Blend,
    c: &CandidateValues<'_>,
    hints: &mut [u32],
    lists: &mut [StateLists],
    best: &mut [(usize, f32)],
) {
    let CandidateValues {
        scaled,
        k,
        q,
        q_max,
    } = *c;
    let n = best.len();
    assert_eq!(q.len(), n * k, "Q-values");
    assert_eq!(q_max.len(), n, "Q_max values");
    let values = |s: usize| Values {
        q: &q[s * k..(s + 1) * k],
        q_max: q_max[s],
        cover,
        b,
    };
    best_candidates_by(cover, scaled, k, values, hints, lists, best);
}

/// For each of `n = best.len()` states: the first candidate with the largest value
/// under `values(state)` and that value, exactly as computing every candidate's value
/// from its exact nearest distance and taking [`doie_base::argmax`] of each row gives
/// them (`(0, -inf)` when no value is above `-inf`). `scaled`, `k`, `hints` and `lists`
/// are as for [`best_candidates`], which is this search for DOIE's blend.
pub fn best_candidates_by<F, V>(
    cover: &CoveringSet,
    scaled: &[f32],
    k: usize,
    values: F,
    hints: &mut [u32],
    lists: &mut [StateLists],
    best: &mut [(usize, f32)],
) where
    F: Fn(usize) -> V + Sync,
    V: DistanceValues,
{
    let n = best.len();
    let d = cover.dim();
    assert!(k <= MAX_CANDIDATES, "at most {MAX_CANDIDATES} candidates");
    assert_eq!(scaled.len(), n * k * d, "scaled candidates");
    assert_eq!(hints.len(), n * k, "one hint per candidate");
    assert!(
        lists.is_empty() || lists.len() == n,
        "one neighbour list per state, or none"
    );
    if k == 0 {
        // No candidate: no value is above -inf.
        best.fill((0, f32::NEG_INFINITY));
        return;
    }
    let zero = cover.zero_sq();
    let part =
        |from: usize, out: &mut [(usize, f32)], hints: &mut [u32], lists: &mut [StateLists]| {
            let mut buf = Vec::new();
            for (i, (o, h)) in out.iter_mut().zip(hints.chunks_exact_mut(k)).enumerate() {
                let s = from + i;
                let v = values(s);
                let near = Near {
                    lists: lists.get_mut(i),
                    buf: &mut buf,
                    keep: false,
                };
                let qs = &scaled[s * k * d..(s + 1) * k * d];
                *o = best_of_state(cover, &v, qs, k, zero, h, near);
            }
        };
    let threads = doie_base::parallel::threads();
    let work = (n * k).saturating_mul(cover.len().max(1));
    if threads <= 1 || n < 2 || work < (1 << 20) {
        return part(0, best, hints, lists);
    }
    use rayon::prelude::*;
    let per = n.div_ceil(threads);
    if lists.is_empty() {
        best.par_chunks_mut(per)
            .zip(hints.par_chunks_mut(per * k))
            .enumerate()
            .for_each(|(c, (out, h))| part(c * per, out, h, &mut []));
    } else {
        best.par_chunks_mut(per)
            .zip(hints.par_chunks_mut(per * k))
            .zip(lists.par_chunks_mut(per))
            .enumerate()
            .for_each(|(c, ((out, h), l))| part(c * per, out, h, l));
    }
}

/// A state's neighbour lists (if lists are kept) in one call, with scratch space for
/// building them.
struct Near<'a> {
    lists: Option<&'a mut StateLists>,
    buf: &'a mut Vec<(f32, u32)>,
    /// Whether this call builds no list: it built (or tried to build) one already, or
    /// the last winner's list serves it (with no winner recorded: a list serves its
    /// candidate).
    keep: bool,
}

impl Near<'_> {
    /// A row near candidate `j`'s query `q` and whether it came from a list: the exact
    /// nearest from `j`'s list when it serves `q` (or from a list just built for it);
    /// else what `nearest_until(q, start, stop)` gives. Builds `j`'s list first when
    /// `build` (a search from a hint's distance) unless this call builds none.
    fn search(
        &mut self,
        cover: &CoveringSet,
        j: usize,
        q: &[f32],
        start: (f32, usize),
        stop: f32,
        build: bool,
    ) -> ((f32, usize), bool) {
        if start.0 <= stop {
            return (start, false);
        }
        if let Some(l) = self.lists.as_deref_mut() {
            if let Some(e) = l.lookup(cover, j, q, self.buf) {
                return (e, true);
            }
            // (Not where a build was refused lately: the ball held too many rows.)
            if build && !self.keep && !l.refused(cover, j) {
                self.keep = true;
                if let Some(e) = l.build(cover, j, q, start.0, self.buf) {
                    return (e, true);
                }
            }
        }
        (cover.index().nearest_until(q, start, stop), false)
    }
}

/// [`best_candidates`]'s "no hint" (and a row nothing was found for).
pub const NO_ROW: u32 = u32::MAX;

/// A row as a hint (`NO_ROW` for none or one beyond `u32`).
#[inline]
fn hint_of(row: usize) -> u32 {
    u32::try_from(row).unwrap_or(NO_ROW)
}

/// [`best_candidates_by`] for one state's `k` candidates `qs` (`k * dim`) valued by
/// `v`, their `hints` (`k`, updated) and its lists; `zero` is the covering set's
/// [`CoveringSet::zero_sq`].
fn best_of_state<V: DistanceValues>(
    cover: &CoveringSet,
    v: &V,
    qs: &[f32],
    k: usize,
    zero: f32,
    hints: &mut [u32],
    mut near: Near<'_>,
) -> (usize, f32) {
    let idx: &NearestIndex = cover.index();
    let d = cover.dim();
    let row = |j: usize| &qs[j * d..(j + 1) * d];
    let mut best = (0usize, f32::NEG_INFINITY);
    let finite = v.finite() && qs.iter().all(|x| x.is_finite());
    if !finite || d == 0 || !idx.uses_tree() {
        // Every candidate exactly (NaN values never win, as in `argmax`); without
        // trees a bound would cost a full scan.
        for (j, h) in hints.iter_mut().enumerate().take(k) {
            let (d2, r) = idx.nearest(row(j));
            *h = hint_of(r);
            let val = v.at(j, d2);
            if val > best.1 {
                best = (j, val);
            }
        }
        return best;
    }
    // Upper bounds on every candidate's distance: the distance to its hint, else one
    // descent per tree. (A hint is mostly still its candidate's nearest row at the
    // state's next visit, and a descent on top of it cost more than it saved even with
    // 16-point leaves: `docs/speed-history.md`, "Hints". Leaves above 8 dimensions are
    // now up to 256 points, which makes a descent dearer still; the call without hints
    // still got faster with them.)
    let mut hi = [(0f32, 0usize); MAX_CANDIDATES];
    let mut order = [(0f32, 0usize); MAX_CANDIDATES];
    let mut known = [0f32; MAX_CANDIDATES];
    // Each candidate's value bound at its first distance bound (the skip test's, and
    // the order's when every candidate has a hint).
    let mut ub = [0f32; MAX_CANDIDATES];
    let mut from_hint = [false; MAX_CANDIDATES];
    let mut hinted = 0;
    for j in 0..k {
        let h = hints[j] as usize;
        hi[j] = if hints[j] != NO_ROW && h < idx.len() {
            hinted += 1;
            from_hint[j] = true;
            (idx.dist_sq(row(j), h), h)
        } else {
            idx.upper_sq(row(j))
        };
        hints[j] = hint_of(hi[j].1);
        known[j] = v.at(j, 0.0);
        ub[j] = upper(v, j, known[j], hi[j].0);
        order[j] = (known[j], j);
    }
    // Candidates in the order of their values at distance 0 (DOIE: `Q'`) when some have no
    // hint: an update's next states are visited ones, where knownness is high and `Q'`
    // decides; on Hopper this order needed fewer exact searches than the order of the
    // descents' bounds. When every candidate has a hint, its bound is mostly its exact
    // value, so the order of the bounds puts the winner first and the others are
    // skipped on their bounds: one exact search per state (measured:
    // `docs/speed-history.md`, "Hints").
    if hinted == k {
        for (o, &u) in order.iter_mut().zip(&ub[..k]) {
            o.0 = u;
        }
    }
    let order = &mut order[..k];
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let loses = |bound: f32, j: usize, best: (usize, f32)| {
        bound < best.1 || (bound == best.1 && j > best.0)
    };
    // A call builds at most one list: for the candidate that won the state's last call
    // (mostly the next call's winner too: `docs/speed-history.md`, "Lists that last"),
    // at its search, when its own list does not serve it. Without a recorded winner,
    // none while a list serves its candidate (not built for another: rebuilding the one
    // list for the first candidate searched threw away lists that would have served the
    // winner, "Neighbour lists" there), else at the first exact search.
    let last = near
        .lists
        .as_deref()
        .and_then(StateLists::winner)
        .filter(|&w| w < k);
    if let Some(l) = near.lists.as_deref() {
        near.keep = match last {
            Some(w) => l.serves(cover, w, row(w)),
            None => l.owners().any(|j| j < k && l.serves(cover, j, row(j))),
        };
    }
    let mut searched = false;
    for &(_, j) in order.iter() {
        let at0 = known[j];
        if searched && loses(ub[j], j, best) {
            // Below the best, or tied with an earlier candidate at the best.
            continue;
        }
        if v.constant(j) {
            // Exact without a search.
            searched = true;
            let val = v.at(j, hi[j].0);
            if better(val, j, best) {
                best = (j, val);
            }
            continue;
        }
        // Any point within `zero` gives the exact value (distance 0); any point within
        // `stop` may prove the candidate loses.
        let mut stop = zero;
        if searched {
            if let Some(r) = v.radius_sq(j, best.1) {
                stop = stop.max(r);
            }
        }
        // A list serves the state's searches exactly (its value then decides). It is
        // built (from a hint's distance) at the last winner's search, whether exact or
        // one that may stop early; with no winner recorded, at the first exact search.
        let build = from_hint[j]
            && match last {
                Some(w) => w == j,
                None => stop == zero,
            };
        let (mut e, from_list) = near.search(cover, j, row(j), hi[j], stop, build);
        hints[j] = hint_of(e.1);
        if !from_list && e.0 > zero && e.0 <= stop {
            if loses(upper(v, j, at0, e.0), j, best) {
                continue;
            }
            // Not proven: finish the exact search.
            (e, _) = near.search(cover, j, row(j), e, zero, false);
            hints[j] = hint_of(e.1);
        }
        searched = true;
        let val = v.at(j, e.0);
        if better(val, j, best) {
            best = (j, val);
        }
    }
    if let Some(l) = near.lists {
        l.set_winner(best.0);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::IndexKind;
    use crate::kernel::KERNELS;
    use crate::near_list::NearList;
    use crate::scaling::Scaling;
    use rand::Rng;

    /// Every candidate's exact value, then `argmax` of each row: the definition.
    fn full(
        cover: &CoveringSet,
        b: Blend,
        scaled: &[f32],
        k: usize,
        q: &[f32],
        q_max: &[f32],
    ) -> Vec<(usize, f32)> {
        let d = cover.dim();
        // The covering points (scaling factors 1: stored as given), scanned.
        let mut brute = NearestIndex::new(d, IndexKind::BruteForce);
        for p in cover.points().chunks_exact(d) {
            brute.insert(p);
        }
        let mut d2 = vec![0f32; q.len()];
        brute.nearest_sq_batch(scaled, &mut d2);
        (0..q_max.len())
            .map(|i| {
                let vals: Vec<f32> = (0..k)
                    .map(|j| {
                        let kn = b.kernel.eval(cover.approx_distance(d2[i * k + j]), b.d0);
                        blend(q[i * k + j], kn, q_max[i], b.clip)
                    })
                    .collect();
                doie_base::argmax(&vals)
            })
            .collect()
    }

    /// A value of another shape: `w_j * (d2 + 1)^p`, growing (`w_j > 0`) or falling
    /// (`w_j < 0`) with the distance, with ties (equal weights).
    struct Scaled<'a> {
        w: &'a [f32],
        p: f32,
    }

    impl DistanceValues for Scaled<'_> {
        fn at(&self, j: usize, d2: f32) -> f32 {
            self.w[j] * (d2 + 1.0).powf(self.p)
        }
        // powf is monotone up to a few ulps; the values here stay below 1000 |w|.
        fn slack(&self, j: usize) -> f32 {
            1e-2 * self.w[j].abs() + f32::MIN_POSITIVE
        }
        fn constant(&self, j: usize) -> bool {
            self.w[j] == 0.0
        }
    }

    #[test]
    fn any_monotone_value_gets_the_argmax_of_its_exact_values() {
        let mut r = doie_base::rng::stream(5, "monotone-value-test");
        let dim = 4;
        let mut cover = CoveringSet::new(0.05, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        for _ in 0..3 {
            let ep: Vec<f32> = (0..400 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
            cover.add_episode(&ep);
        }
        let mut brute = NearestIndex::new(dim, IndexKind::BruteForce);
        for p in cover.points().chunks_exact(dim) {
            brute.insert(p);
        }
        let (n, k) = (40, 9);
        let scaled: Vec<f32> = (0..n * k * dim).map(|_| r.gen_range(-1.6..1.6)).collect();
        // Rows of values that grow with the distance, and rows of values that fall
        // (the winner then near the set), some with a constant candidate.
        let w: Vec<f32> = (0..n * k)
            .map(|i| {
                // Near weights, so the distances decide; ties from equal weights.
                let w = [1.0, 1.0, 1.05, 1.1][r.gen_range(0..4)];
                match (i / k) % 3 {
                    0 => w,
                    1 => -w,
                    _ if i % k == 0 => 0.0,
                    _ => w,
                }
            })
            .collect();
        let mut d2 = vec![0f32; n * k];
        brute.nearest_sq_batch(&scaled, &mut d2);
        for p in [0.5f32, 1.0, 2.0] {
            let values = |s: usize| Scaled {
                w: &w[s * k..(s + 1) * k],
                p,
            };
            let want: Vec<(usize, f32)> = (0..n)
                .map(|s| {
                    let v = values(s);
                    let row: Vec<f32> = (0..k).map(|j| v.at(j, d2[s * k + j])).collect();
                    doie_base::argmax(&row)
                })
                .collect();
            let mut hints = vec![NO_ROW; n * k];
            for _ in 0..2 {
                // A second call starts from the first call's hints.
                let mut got = vec![(0, 0.0); n];
                best_candidates_by(&cover, &scaled, k, values, &mut hints, &mut [], &mut got);
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!((g.0, g.1.to_bits()), (w.0, w.1.to_bits()), "p {p}");
                }
            }
        }
    }

    #[test]
    fn the_best_candidates_equal_every_candidates_argmax_bit_for_bit() {
        let mut r = doie_base::rng::stream(11, "optimistic-test");
        let mut cases = 0;
        let mut built = 0;
        for dim in [2usize, 5, 9] {
            for eps in [0.0f32, 0.05, 0.3] {
                let mut cover =
                    CoveringSet::new(eps, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
                // Clustered points, so candidates are near some and far from others.
                let centres: Vec<Vec<f32>> = (0..6)
                    .map(|_| (0..dim).map(|_| r.gen_range(-2.0..2.0)).collect())
                    .collect();
                for _ in 0..4 {
                    let mut ep = Vec::new();
                    for _ in 0..300 {
                        let c = &centres[r.gen_range(0..centres.len())];
                        ep.extend(c.iter().map(|&x| x + r.gen_range(-0.3f32..0.3)));
                    }
                    cover.add_episode(&ep);
                }
                for &(name, kernel) in KERNELS {
                    for clip in [true, false] {
                        let k = [1, 2, 64, 1 + r.gen_range(0..24)][cases % 4];
                        let n = 13;
                        let b = Blend {
                            kernel,
                            d0: r.gen_range(0.1..2.0),
                            clip,
                        };
                        let mut scaled = Vec::new();
                        for _ in 0..n {
                            let c = &centres[r.gen_range(0..centres.len())];
                            let s: Vec<f32> =
                                (0..dim).map(|i| c[i] + r.gen_range(-0.6f32..0.6)).collect();
                            for j in 0..k {
                                scaled.extend_from_slice(&s[..dim / 2]);
                                if j > 0 && r.gen_bool(0.2) {
                                    // A repeated candidate: exact ties.
                                    let prev = scaled.len() - dim - dim / 2;
                                    let a: Vec<f32> = scaled[prev + dim / 2..prev + dim].to_vec();
                                    scaled.extend(a);
                                } else {
                                    scaled.extend(
                                        s[dim / 2..].iter().map(|&x| x + r.gen_range(-1.0..1.0)),
                                    );
                                }
                            }
                        }
                        // Q_max of either sign; Q below and above it.
                        let mut q_max: Vec<f32> =
                            (0..n).map(|_| r.gen_range(-60.0..100.0)).collect();
                        let mut q: Vec<f32> = (0..n * k)
                            .map(|i| {
                                let m = q_max[i / k];
                                m + (m.abs() + 1.0) * r.gen_range(-0.5f32..0.2)
                            })
                            .collect();
                        // A state with equal Q everywhere, one with a NaN, one at
                        // Q_max = -0 with Q of +0 and -0.
                        for j in 0..k {
                            q[k + j] = q[k];
                            q[3 * k + j] = if j % 2 == 0 { 0.0 } else { -0.0 };
                        }
                        q[2 * k] = f32::NAN;
                        q_max[3] = -0.0;
                        let want = full(&cover, b, &scaled, k, &q, &q_max);
                        // No hints; then the rows the first call returns; random rows,
                        // some beyond the set; the exact nearest rows.
                        let len = cover.len();
                        let nearest: Vec<u32> = scaled
                            .chunks_exact(dim)
                            .map(|x| cover.index().nearest(x).1 as u32)
                            .collect();
                        let random: Vec<u32> =
                            (0..n * k).map(|_| r.gen_range(0..len as u32 + 3)).collect();
                        let mut hints = vec![NO_ROW; n * k];
                        // Neighbour lists kept across the calls below (built from
                        // the hints of each, served to the next).
                        let mut lists = vec![StateLists::default(); n];
                        for (h, from) in
                            [(0, None), (1, None), (2, Some(random)), (3, Some(nearest))]
                        {
                            if let Some(from) = from {
                                hints = from;
                            }
                            for with_lists in [false, true] {
                                let mut got = vec![(0usize, 0f32); n];
                                let c = CandidateValues {
                                    scaled: &scaled,
                                    k,
                                    q: &q,
                                    q_max: &q_max,
                                };
                                let mut hs = hints.clone();
                                let l: &mut [StateLists] =
                                    if with_lists { &mut lists } else { &mut [] };
                                best_candidates(&cover, b, &c, &mut hs, l, &mut got);
                                for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                                    assert!(
                                        g.0 == w.0 && g.1.to_bits() == w.1.to_bits(),
                                        "dim {dim} eps {eps} {name} clip {clip} hints {h} lists {with_lists} state {i}: {g:?} vs {w:?}"
                                    );
                                }
                                // Every candidate comes back with a row of the set (the
                                // NaN state's too: its candidates are searched exactly).
                                assert!(
                                    hs.iter().all(|&x| (x as usize) < len),
                                    "hints {h}: a row outside the set"
                                );
                                if with_lists {
                                    hints = hs;
                                }
                            }
                        }
                        built += lists.iter().filter(|l| l.is_some()).count();
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 3 * 3 * KERNELS.len() * 2);
        assert!(built > 100, "only {built} neighbour lists were built");
    }

    /// Four cluster centres in `[-2, 2)^dim`.
    fn centres(r: &mut impl Rng, dim: usize) -> Vec<Vec<f32>> {
        (0..4)
            .map(|_| (0..dim).map(|_| r.gen_range(-2.0..2.0)).collect())
            .collect()
    }

    /// `m` rows, each within 0.2 per coordinate of a random one of `centres`.
    fn around(r: &mut impl Rng, centres: &[Vec<f32>], m: usize) -> Vec<f32> {
        let mut ep = Vec::new();
        for _ in 0..m {
            let c = &centres[r.gen_range(0..centres.len())];
            ep.extend(c.iter().map(|&x| x + r.gen_range(-0.2f32..0.2)));
        }
        ep
    }

    /// `n` states of `k` candidates: each state's all within `spread` per coordinate
    /// of one random covering row.
    fn candidates_near_rows(
        r: &mut impl Rng,
        cover: &CoveringSet,
        n: usize,
        k: usize,
        spread: f32,
    ) -> Vec<f32> {
        let (dim, pts) = (cover.dim(), cover.points());
        let mut scaled = Vec::new();
        for _ in 0..n {
            let p = r.gen_range(0..cover.len());
            for _ in 0..k {
                scaled.extend(
                    pts[p * dim..(p + 1) * dim]
                        .iter()
                        .map(|&x| x + r.gen_range(-spread..spread)),
                );
            }
        }
        scaled
    }

    #[test]
    fn kept_lists_give_the_same_answers_as_queries_drift_and_the_set_grows() {
        let mut r = doie_base::rng::stream(13, "optimistic-lists");
        let dim = 19;
        let mut cover = CoveringSet::new(0.05, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        // Dense clusters, so a query that moves far has other nearest rows.
        let centres = centres(&mut r, dim);
        for _ in 0..3 {
            let ep = around(&mut r, &centres, 1000);
            cover.add_episode(&ep);
        }
        let (n, k) = (40, 8);
        // Candidates next to covering points, Q-values that make the knownness decide.
        let mut scaled = candidates_near_rows(&mut r, &cover, n, k, 0.1);
        let q: Vec<f32> = (0..n * k).map(|_| r.gen_range(8.0..10.0)).collect();
        let q_max = vec![10.0; n];
        let b = Blend {
            kernel: Kernel::Polynomial,
            d0: 0.5,
            clip: true,
        };
        let (mut hints, mut lists) = (vec![NO_ROW; n * k], vec![StateLists::default(); n]);
        let mut served = 0;
        for call in 0..12 {
            // The queries drift a little each call, and now and then some states' far
            // (past their lists' reach, where other rows are the nearest).
            for x in scaled.iter_mut() {
                *x += r.gen_range(-0.003f32..0.003);
            }
            if call % 3 == 2 {
                for i in (call..n).step_by(5) {
                    let shift: Vec<f32> = (0..dim).map(|_| r.gen_range(-0.05f32..0.05)).collect();
                    for row in scaled[i * k * dim..(i + 1) * k * dim].chunks_exact_mut(dim) {
                        row.iter_mut().zip(&shift).for_each(|(x, s)| *x += s);
                    }
                }
            }
            // The set grows twice, with a point on every candidate of some states:
            // their new nearest rows are the rows added since their lists' builds.
            if call == 4 || call == 8 {
                let mut ep = around(&mut r, &centres, 300);
                for i in (call % 4..n).step_by(4) {
                    ep.extend_from_slice(&scaled[i * k * dim..(i + 1) * k * dim]);
                }
                cover.add_episode(&ep);
            }
            served += (0..n)
                .filter(|&i| {
                    (0..k).any(|j| {
                        let at = (i * k + j) * dim;
                        lists[i].serves(&cover, j, &scaled[at..at + dim])
                    })
                })
                .count();
            let want = full(&cover, b, &scaled, k, &q, &q_max);
            let mut got = vec![(0usize, 0f32); n];
            let c = CandidateValues {
                scaled: &scaled,
                k,
                q: &q,
                q_max: &q_max,
            };
            best_candidates(&cover, b, &c, &mut hints, &mut lists, &mut got);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    g.0 == w.0 && g.1.to_bits() == w.1.to_bits(),
                    "call {call} state {i}: {g:?} vs {w:?}"
                );
            }
        }
        assert!(served > 3 * n, "lists served only {served} state-calls");
    }

    /// The two winner tests' case: 60 states of 8 candidates near rows of a clustered
    /// 19-D set, Q-values from 5 to 9 under `Q_max = 10`, where the knownness decides.
    struct WinnerCase {
        cover: CoveringSet,
        scaled: Vec<f32>,
        q: Vec<f32>,
        q_max: Vec<f32>,
        b: Blend,
        n: usize,
        k: usize,
    }

    impl WinnerCase {
        fn new(r: &mut impl Rng) -> Self {
            let dim = 19;
            let mut cover =
                CoveringSet::new(0.05, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
            let centres = centres(r, dim);
            cover.add_episode(&around(r, &centres, 3000));
            let (n, k) = (60, 8);
            let scaled = candidates_near_rows(r, &cover, n, k, 0.15);
            let q: Vec<f32> = (0..n * k).map(|_| r.gen_range(5.0..9.0)).collect();
            let b = Blend {
                kernel: Kernel::Polynomial,
                d0: 0.2,
                clip: true,
            };
            WinnerCase {
                cover,
                scaled,
                q,
                q_max: vec![10.0; n],
                b,
                n,
                k,
            }
        }

        /// [`best_candidates`] on candidates `scaled` with Q-values `q`, checked
        /// against every candidate's exact value.
        fn call(
            &self,
            scaled: &[f32],
            q: &[f32],
            hints: &mut [u32],
            lists: &mut [StateLists],
        ) -> Vec<(usize, f32)> {
            let mut got = vec![(0usize, 0f32); self.n];
            let c = CandidateValues {
                scaled,
                k: self.k,
                q,
                q_max: &self.q_max,
            };
            best_candidates(&self.cover, self.b, &c, hints, lists, &mut got);
            assert_eq!(
                got,
                full(&self.cover, self.b, scaled, self.k, q, &self.q_max)
            );
            got
        }
    }

    #[test]
    fn lists_are_kept_for_the_last_winner() {
        let mut r = doie_base::rng::stream(17, "optimistic-winner-lists");
        let case = WinnerCase::new(&mut r);
        let (cover, scaled, mut q, n, k) =
            (&case.cover, &case.scaled, case.q.clone(), case.n, case.k);
        let dim = cover.dim();
        let query = |i: usize, j: usize| &scaled[(i * k + j) * dim..(i * k + j + 1) * dim];
        let (mut hints, mut lists) = (vec![NO_ROW; n * k], vec![StateLists::default(); n]);
        let call = |q: &[f32], hints: &mut [u32], lists: &mut [StateLists]| {
            case.call(scaled, q, hints, lists)
        };
        // Twice on the same candidates (the first call, without hints, records the
        // winners), then other candidates become the winners of some states, twice.
        call(&q, &mut hints, &mut lists);
        let first = call(&q, &mut hints, &mut lists);
        for i in (0..n).step_by(2) {
            let j = (first[i].0 + 1) % k;
            q[i * k + j] = 9.9;
        }
        call(&q, &mut hints, &mut lists);
        let last = call(&q, &mut hints, &mut lists);
        let flipped = (0..n).filter(|&i| last[i].0 != first[i].0).count();
        assert!(flipped > 10, "only {flipped} winners changed");
        // Every state's (new) winner has a list that serves it, or its build was
        // refused.
        let mut serving = 0;
        for (i, l) in lists.iter().enumerate() {
            let w = last[i].0;
            assert_eq!(l.winner(), Some(w), "state {i}: the winner recorded");
            let serves = l
                .of(w)
                .is_some_and(|l| l.lookup(cover, query(i, w)).is_some());
            assert!(
                serves || l.refused(cover, w),
                "state {i}: no list for the winner"
            );
            serving += usize::from(serves);
        }
        assert!(serving > n / 2, "only {serving} lists serve");
    }

    #[test]
    fn a_winner_that_goes_back_and_forth_keeps_a_list_for_each() {
        let mut r = doie_base::rng::stream(19, "optimistic-two-lists");
        let case = WinnerCase::new(&mut r);
        let (cover, qa, n, k) = (&case.cover, &case.q, case.n, case.k);
        let dim = cover.dim();
        let mut scaled = case.scaled.clone();
        let (mut hints, mut lists) = (vec![NO_ROW; n * k], vec![StateLists::default(); n]);
        let call = |scaled: &[f32], q: &[f32], hints: &mut [u32], lists: &mut [StateLists]| {
            let got = case.call(scaled, q, hints, lists);
            got.iter().map(|g| g.0).collect::<Vec<usize>>()
        };
        // Winners A (the first calls, which build their lists), then in every state
        // another candidate B lifted to near Q_max wins, twice (the second call builds
        // B's lists), then the winners go back and forth.
        call(&scaled, qa, &mut hints, &mut lists);
        let a = call(&scaled, qa, &mut hints, &mut lists);
        let mut qb: Vec<f32> = qa.clone();
        for i in 0..n {
            qb[i * k + (a[i] + 1) % k] = 9.9;
        }
        call(&scaled, &qb, &mut hints, &mut lists);
        let bw = call(&scaled, &qb, &mut hints, &mut lists);
        // The states whose winners alternate as meant, with a list for each.
        let both: Vec<usize> = (0..n)
            .filter(|&i| bw[i] == (a[i] + 1) % k)
            .filter(|&i| {
                [a[i], bw[i]]
                    .iter()
                    .all(|&j| lists[i].of(j).is_some_and(NearList::is_some))
            })
            .collect();
        assert!(
            both.len() > n / 2,
            "only {} states hold both lists",
            both.len()
        );
        // Back and forth: each winner is served by its own list (which then comes
        // first), and neither list is rebuilt.
        let kept = lists.clone();
        for (q, winners) in [(qa, &a), (&qb, &bw), (qa, &a), (&qb, &bw)] {
            let got = call(&scaled, q, &mut hints, &mut lists);
            for &i in &both {
                let w = winners[i];
                assert_eq!(got[i], w, "state {i}: the winner");
                assert_eq!(lists[i].owners().next(), Some(w), "state {i}: served");
                for j in [a[i], bw[i]] {
                    assert_eq!(
                        lists[i].of(j),
                        kept[i].of(j),
                        "state {i}: candidate {j}'s list was rebuilt"
                    );
                }
            }
        }
        // A's queries move out of their lists' reach: A still wins (from an exact
        // search), and the call after rebuilds A's list in its own place, not B's.
        for &i in &both {
            let at = (i * k + a[i]) * dim;
            for x in &mut scaled[at..at + dim] {
                *x += 0.08;
            }
        }
        let kept = lists.clone();
        for _ in 0..2 {
            let got = call(&scaled, qa, &mut hints, &mut lists);
            let won = both.iter().filter(|&&i| got[i] == a[i]).count();
            assert!(won > both.len() / 2, "A won only {won} states");
        }
        let mut rebuilt = 0;
        for &i in &both {
            let (ai, bi) = (a[i], bw[i]);
            assert_eq!(lists[i].of(bi), kept[i].of(bi), "state {i}: B's list");
            if lists[i].winner() == Some(ai) && lists[i].of(ai) != kept[i].of(ai) {
                rebuilt += 1;
            }
        }
        assert!(
            rebuilt > both.len() / 2,
            "only {rebuilt} of A's lists rebuilt"
        );
    }

    #[test]
    fn an_empty_covering_set_gives_every_candidate_q_max() {
        let cover = CoveringSet::new(0.1, Scaling::fixed(vec![1.0; 3]), IndexKind::KdTree);
        let b = Blend {
            kernel: Kernel::Polynomial,
            d0: 1.0,
            clip: true,
        };
        let scaled = [0.5f32; 2 * 4 * 3];
        let q = [1.0f32, 3.0, -2.0, 7.0, 0.0, 0.5, 9.0, 1.0];
        let q_max = [5.0f32, 0.25];
        let mut got = [(9usize, 0f32); 2];
        let mut hints = [3u32; 8];
        let c = CandidateValues {
            scaled: &scaled,
            k: 4,
            q: &q,
            q_max: &q_max,
        };
        best_candidates(&cover, b, &c, &mut hints, &mut [], &mut got);
        assert_eq!(hints, [NO_ROW; 8], "no row to hint at");
        assert_eq!(got.to_vec(), full(&cover, b, &scaled, 4, &q, &q_max));
        assert_eq!(
            got,
            [(0, 5.0), (0, 0.25)],
            "nothing known: Q_max, first candidate"
        );
        // No candidates at all: the first, at -inf, for every state.
        let none = CandidateValues {
            scaled: &[],
            k: 0,
            q: &[],
            q_max: &q_max,
        };
        best_candidates(&cover, b, &none, &mut [], &mut [], &mut got);
        assert_eq!(got, [(0, f32::NEG_INFINITY); 2]);
    }

    /// The claim behind the zero slack: for the kernels of basic operations, a
    /// candidate's value is exactly monotone in its squared distance, walked over
    /// consecutive `f32` values.
    #[test]
    fn values_are_exactly_monotone_in_the_distance_for_the_kernels_without_exp() {
        let mut r = doie_base::rng::stream(14, "monotone");
        for &(name, kernel) in KERNELS {
            if matches!(kernel, Kernel::Exponential | Kernel::Normal) {
                continue;
            }
            for _ in 0..40 {
                let eps = [0.0f32, 0.05, 0.25][r.gen_range(0..3)];
                let cover = CoveringSet::new(eps, Scaling::fixed(vec![1.0]), IndexKind::KdTree);
                let qm = r.gen_range(-50.0f32..100.0);
                let q = [qm + r.gen_range(-40.0f32..10.0)];
                let clip = r.gen_bool(0.5);
                let d0 = r.gen_range(0.05f32..3.0);
                let v = Values {
                    q: &q,
                    q_max: qm,
                    cover: &cover,
                    b: Blend { kernel, d0, clip },
                };
                // Walks of consecutive floats around random distances, and the edge of
                // epsilon, and a coarse sweep over many scales.
                let mut starts: Vec<f32> = (0..6).map(|_| r.gen_range(0.0f32..9.0)).collect();
                starts.push(cover.zero_sq());
                starts.push((d0 + eps) * (d0 + eps));
                let mut dir = 0i8;
                let mut check = |a: f32, b: f32| {
                    let (va, vb) = (v.at(0, a), v.at(0, b));
                    let s = if vb > va {
                        1
                    } else if vb < va {
                        -1
                    } else {
                        0
                    };
                    assert!(s == 0 || dir == 0 || s == dir, "{name}: turns at d2 = {b}");
                    if s != 0 {
                        dir = s;
                    }
                };
                let mut sweep: Vec<f32> = (0..400).map(|i| 1e-6 * 1.07f32.powi(i)).collect();
                sweep.insert(0, 0.0);
                for w in sweep.windows(2) {
                    check(w[0], w[1]);
                }
                for x0 in starts {
                    let mut x = x0.max(0.0);
                    for _ in 0..3000 {
                        let y = x.next_up();
                        check(x, y);
                        x = y;
                    }
                }
            }
        }
    }

    #[test]
    fn the_blend_is_the_papers_formula_monotone_in_knownness_and_capped() {
        let mut r = doie_base::rng::stream(13, "blend");
        for _ in 0..2000 {
            let qm = r.gen_range(-50.0f32..150.0);
            let q = qm + r.gen_range(-80.0f32..40.0);
            for clip in [true, false] {
                let mut ks: Vec<f32> = (0..64).map(|_| r.gen_range(0.0f32..1.0)).collect();
                ks.extend([0.0, 1.0]);
                ks.sort_by(f32::total_cmp);
                let vals: Vec<f32> = ks.iter().map(|&k| blend(q, k, qm, clip)).collect();
                let qc = if clip { q.min(qm) } else { q };
                for (&k, &v) in ks.iter().zip(&vals) {
                    // The paper's k Q' + (1 - k) Q_max, in f64.
                    let want = f64::from(k) * f64::from(qc) + (1.0 - f64::from(k)) * f64::from(qm);
                    assert!((f64::from(v) - want).abs() <= 1e-5 * (want.abs() + 1.0));
                    if clip {
                        assert!(v <= qm, "{v} above Q_max {qm}");
                    }
                }
                // Exactly monotone in k: towards Q' as k grows.
                let steps = vals.windows(2);
                if qc <= qm {
                    assert!(steps.clone().all(|w| w[1] <= w[0]), "q {q} qm {qm}");
                } else {
                    assert!(steps.clone().all(|w| w[1] >= w[0]), "q {q} qm {qm}");
                }
                assert_eq!(vals[0], qm, "k = 0 gives Q_max exactly");
                assert_eq!(blend(qm, 0.37, qm, clip), qm, "Q' = Q_max gives Q_max");
            }
        }
    }

    #[test]
    fn two_threads_give_the_answers_of_one() {
        let mut r = doie_base::rng::stream(12, "optimistic-threads");
        let dim = 6;
        let mut cover = CoveringSet::new(0.1, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        let pts: Vec<f32> = (0..3000 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        cover.add_episode(&pts);
        let (n, k) = (300, 20);
        let scaled: Vec<f32> = (0..n * k * dim).map(|_| r.gen_range(-1.2..1.2)).collect();
        let q: Vec<f32> = (0..n * k).map(|_| r.gen_range(0.0..10.0)).collect();
        let q_max = vec![10.0; n];
        let b = Blend {
            kernel: Kernel::Polynomial,
            d0: 0.5,
            clip: true,
        };
        let want = full(&cover, b, &scaled, k, &q, &q_max);
        // Hints of every kind, the same for both thread counts.
        let start: Vec<u32> = (0..n * k)
            .map(|i| match i % 3 {
                0 => NO_ROW,
                1 => r.gen_range(0..3000),
                _ => i as u32,
            })
            .collect();
        let c = CandidateValues {
            scaled: &scaled,
            k,
            q: &q,
            q_max: &q_max,
        };
        // Lists built by an earlier call on these states (from the near hints of the
        // call before), for half of them.
        let mut kept = vec![StateLists::default(); n];
        let mut got = vec![(0usize, 0f32); n];
        let mut near = start.clone();
        best_candidates(&cover, b, &c, &mut near, &mut [], &mut got);
        best_candidates(&cover, b, &c, &mut near, &mut kept, &mut got);
        for l in kept.iter_mut().step_by(2) {
            *l = StateLists::default();
        }
        let mut rows = Vec::new();
        for threads in [1, 2] {
            doie_base::parallel::set_threads(threads);
            let mut got = vec![(0usize, 0f32); n];
            let mut hints = start.clone();
            let mut lists = kept.clone();
            best_candidates(&cover, b, &c, &mut hints, &mut lists, &mut got);
            doie_base::parallel::set_threads(1);
            let same = got
                .iter()
                .zip(&want)
                .all(|(g, w)| g.0 == w.0 && g.1.to_bits() == w.1.to_bits());
            assert!(same, "{threads} threads");
            rows.push((hints, lists));
        }
        assert!(
            rows[0] == rows[1],
            "the returned hints and lists do not depend on the threads"
        );
        assert!(rows[0].1.iter().any(|l| l.is_some()), "no list was kept");
    }
}
