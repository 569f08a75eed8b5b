//! Neighbour lists: the exact nearest covering point of a query that moves little
//! between calls, from a handful of rows instead of a search.
//!
//! An update's next states come back every few hundred updates, and by then the target
//! network's centroid actions have barely moved: a state's winning candidate has moved
//! by a small fraction of its nearest distance `r`, and a ball of radius `1.2 r` around
//! it holds a few covering points (measured on Hopper: `docs/speed-history.md`,
//! "Neighbour lists"). So a state keeps a [`NearList`]: a query `q0`, its nearest
//! distance `r0`, and every row within a radius `R > r0` of it. A row outside the list
//! is farther than `R` from `q0`, so farther than `R - delta` from a later query `q` at
//! distance `delta` of `q0`. So when the nearest of the list's rows and of the rows
//! added since (scanned) is at most `R - delta` from `q`, it is the exact nearest: the
//! same bits as a search (the same sums), from a few distances. That always holds
//! when `r0 + 2 delta <= R` (the list's nearest row is then at most `r0 + delta` away),
//! and often farther out. (In molecular dynamics this is a Verlet list.) A rescaling of
//! the covering set ([`CoveringSet::rebuilds`]) moves every row, but keeps them in
//! order, so a list carries over with its radius shrunk by the smallest ratio of new to
//! old factor (`CoveringSet::carry_from`); adaptive factors only shrink, and late in
//! a run by little and far less often than a state comes back (counted on Hopper:
//! `docs/speed-history.md`, "Why 299,224 points miss, and four mends").
//!
//! A state keeps two lists ([`StateLists`]), each for one of its candidates: mostly
//! the one that won its last call and the one that won before (a list is built only
//! for a last winner, or with none recorded, at the first exact search). Four habits
//! keep them useful for long ([`crate::best_candidate`] uses them):
//! - a list is kept for the candidate that won its state's last call
//!   ([`StateLists::winner`]): at a later visit the same candidate mostly wins again
//!   (`docs/speed-history.md`, "Lists that last");
//! - the list of the winner before is kept too: a visit whose winner changed often goes
//!   back to that one (`docs/speed-history.md`, "Two lists per state");
//! - a ball denser than [`LIST_ROWS`] rows keeps its nearest ones with a smaller
//!   radius instead of being refused;
//! - it takes in the rows added since (`NearList::absorb`), restated first in the
//!   current scaling after a rescaling, so it neither scans them at every lookup nor
//!   expires after `MAX_NEW_ROWS` of them.

use super::cover::CoveringSet;
use super::index::NearestIndex;
use super::tree::MAX_DIM;

/// Most rows a list holds (a denser ball keeps its nearest, with a smaller radius).
pub const LIST_ROWS: usize = 32;

/// A list's radius over the nearest distance found when it is built: it serves queries
/// within `(MARGIN - 1) / 2` of that distance from the built one (10%).
pub(crate) const MARGIN: f32 = 1.2;

/// The smallest dimension where DOIE keeps lists by default. Below it an exact search
/// costs about as little as a lookup with its upkeep; in 19-D (Hopper) lists pay
/// (measured on every task: `docs/speed-history.md`, "Neighbour lists").
pub const MIN_DIM: usize = 12;

/// Most rows added since a list was built or last took them in
/// ([`NearList::absorb`]) that a lookup scans or a list takes in (more: rebuild it).
/// At the paper's Hopper settings that is several episodes' new rows, while a state
/// comes back within an episode or two, so a list that takes them in at each visit
/// meets the limit only when its state goes unsampled for long
/// (`docs/speed-history.md`, "Lists that last"); the scan is vectorised over the rows.
pub(crate) const MAX_NEW_ROWS: usize = 4096;

/// Relative slack on every distance of the validity test: a summed `f32` squared
/// distance in up to 32 dimensions is within `2e-6` of the exact one.
const REL: f64 = 4e-5;

/// Relative rounding of a scaled coordinate and of a computed distance, with room
/// (`2^-24` and about `1.5e-6`, see [`NearList::frame`]).
const ETA: f64 = 1e-6;

/// Absolute slack on distances (squares below `f32`'s normal range are inexact).
const ABS: f64 = 1e-18;

const NO_GENERATION: u64 = u64::MAX;

/// No candidate: [`StateLists::winner`]'s "none known", and the owner of a slot that
/// holds no list.
const NO_CANDIDATE: u8 = u8::MAX;

/// [`StateLists`]' slot of the more recently useful list.
const RECENT: usize = 0;

/// [`StateLists`]' slot of the less recently useful list.
const OLDER: usize = 1;

/// The rows near one built query; see the module's documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearList {
    /// The covering set's [`CoveringSet::rebuilds`] when built ([`NO_GENERATION`]:
    /// no list).
    generation: u64,
    /// The covering set's [`CoveringSet::epoch`] when built.
    epoch: u64,
    /// The set's length when built or when it last took in the rows added since
    /// ([`NearList::absorb`]); later rows are scanned.
    rows_then: u32,
    /// Rows in `rows`; 0 with a generation: a build refused, or a list left unable
    /// to serve its own query ([`NearList::refused`]).
    len: u32,
    /// The built query's nearest distance (computed, not squared).
    near: f32,
    /// Every row of the time whose computed squared distance to `q0` is at most the
    /// square of this (the `f32` product) is in `rows`.
    radius: f32,
    q0: [f32; MAX_DIM],
    rows: [u32; LIST_ROWS],
}

impl Default for NearList {
    fn default() -> Self {
        NearList {
            generation: NO_GENERATION,
            epoch: 0,
            rows_then: 0,
            len: 0,
            near: 0.0,
            radius: 0.0,
            q0: [0.0; MAX_DIM],
            rows: [0; LIST_ROWS],
        }
    }
}

impl NearList {
    /// Whether it holds a list.
    pub fn is_some(&self) -> bool {
        self.generation != NO_GENERATION && self.len > 0
    }

    /// Whether a build for this state was refused lately, its ball holding more than
    /// `8 * LIST_ROWS` rows (or too many at about its nearest distance for a
    /// useful radius), or a list it held was left so: over this `cover`'s current
    /// rows, with at most `MAX_NEW_ROWS` added since. Dense places stay dense, so a
    /// new build there would most likely be refused too, each refusal costing about
    /// what a build does (`docs/speed-history.md`, "Why 299,224 points miss, and four
    /// mends"). Retried once as many rows were added as a list would scan, or after a
    /// rescaling.
    pub fn refused(&self, cover: &CoveringSet) -> bool {
        let n = cover.index().len();
        let then = self.rows_then as usize;
        self.generation != NO_GENERATION
            && self.generation == cover.rebuilds()
            && self.epoch == cover.epoch()
            && self.len == 0
            && then <= n
            && n - then <= MAX_NEW_ROWS
    }

    /// The exact nearest row of `q` (its squared distance as
    /// `NearestIndex::dist_sq` computes it, and the first such row), when the list
    /// proves it: built over this `cover`'s current rows, few enough rows added since,
    /// and the nearest of its rows and of those added since within its radius less the
    /// distance from `q` to the built query. `None` otherwise. Answers whenever
    /// [`NearList::serves`] says so, and often beyond.
    pub fn lookup(&self, cover: &CoveringSet, q: &[f32]) -> Option<(f32, usize)> {
        let (delta, radius, _) = self.frame(cover, q)?;
        let reach = radius * (1.0 - REL) - ABS - delta * (1.0 + REL);
        if reach <= 0.0 {
            return None;
        }
        let idx = cover.index();
        let then = self.rows_then as usize;
        let mut best = idx.nearest_in_rows(q, then, idx.len());
        for &r in &self.rows[..self.len as usize] {
            let d2 = idx.dist_sq(q, r as usize);
            if d2 < best.0 || (d2 == best.0 && (r as usize) < best.1) {
                best = (d2, r as usize);
            }
        }
        // Every other row of the list's time is farther than `reach` (by the margins,
        // in computed distances too), hence than the best.
        let b = f64::from(best.0).sqrt() * (1.0 + REL) + ABS;
        (b <= reach).then_some(best)
    }

    /// For a list over this `cover`'s rows with few enough added since: the distance
    /// from `q` to the built query, a radius beyond which every row of the list's
    /// time not in it lies from that query, and a bound on the distance from it to its
    /// nearest row of the list, all in the current scaling (`None` otherwise).
    ///
    /// Under the list's own scaling those are its radius `R` and nearest distance. A rescaling since (the
    /// covering set keeps the rows, in order, and the factors of its last
    /// generations) multiplies coordinate `i` of every row by `c_i`, the new factor
    /// over the old, up to the rounding of the scaled `f32` coordinates (relative
    /// `eta` below `2^-23`). With `q0' = c q0` (in `f64`), a row `P` outside the list
    /// then has `|P' - q0'| >= (c_min - eta c_max) |P - q0| - eta c_max |q0|`, so the
    /// radius becomes `(c_min - eta c_max) R - eta c_max |q0|` (adaptive factors only
    /// shrink: `c_i <= 1`, and late in a run barely); the nearest row, `r0` from
    /// `q0`, is at most `c_max (1 + eta) r0 + eta c_max (|q0| + r0)` from `q0'`.
    fn frame(&self, cover: &CoveringSet, q: &[f32]) -> Option<(f64, f64, f64)> {
        let idx = cover.index();
        let then = self.rows_then as usize;
        if self.generation == NO_GENERATION
            || self.len == 0
            || self.epoch != cover.epoch()
            || q.len() != idx.dim()
            || then > idx.len()
            || idx.len() - then > MAX_NEW_ROWS
        {
            return None;
        }
        if self.generation == cover.rebuilds() {
            let delta = q
                .iter()
                .zip(&self.q0)
                .map(|(&a, &b)| {
                    let t = f64::from(a) - f64::from(b);
                    t * t
                })
                .sum::<f64>()
                .sqrt();
            return Some((delta, f64::from(self.radius), f64::from(self.near)));
        }
        let c = cover.carry_from(self.generation)?;
        let (mut delta2, mut norm2) = (0f64, 0f64);
        for ((&x, &x0), &ratio) in q.iter().zip(&self.q0).zip(&c.ratio) {
            let t = f64::from(x) - f64::from(x0) * ratio;
            delta2 += t * t;
            norm2 += f64::from(x0) * f64::from(x0);
        }
        // The true distance to an outside row exceeds the radius less the rounding
        // of its computed square (the range search's test) and of the square root.
        let radius = f64::from(self.radius) * (1.0 - 4.0 * ETA);
        let (norm, near) = (norm2.sqrt(), f64::from(self.near));
        let r = (c.min - ETA * c.max) * radius - ETA * c.max * norm;
        let near = c.max * (1.0 + ETA) * near + ETA * c.max * (norm + near);
        (r > 0.0).then_some((delta2.sqrt(), r, near))
    }

    /// Whether [`NearList::lookup`] answers `q` for certain, without computing a
    /// distance to a row: `q` within `(R - r0) / 2` of the built query (in the
    /// current scaling; see `frame`, a private method, for the carry-over).
    pub fn serves(&self, cover: &CoveringSet, q: &[f32]) -> bool {
        let Some((delta, radius, near)) = self.frame(cover, q) else {
            return false;
        };
        // Twice the margin: the list's nearest row, at most `r0 + delta` from `q` in
        // exact distances, is within the lookup's test in computed ones.
        let need = (near + 2.0 * delta) * (1.0 + 2.0 * REL) + ABS;
        need <= radius * (1.0 - REL) - ABS
    }

    /// Builds the list of `q` from `upper`, a squared distance at least its nearest one
    /// (a hint's): every row within `MARGIN` times its square root. Returns the exact
    /// nearest row as [`NearList::lookup`] would. A ball of more than [`LIST_ROWS`]
    /// rows keeps its nearest ones, with the radius shrunk to just below the first
    /// row left out. `None` (and no list) when the ball holds more than `8 *
    /// LIST_ROWS` rows or too many tied near its nearest distance (remembered:
    /// [`NearList::refused`]), or no row (`upper` far below the nearest distance; one
    /// a little below it still gives a correct list). `buf` is scratch space.
    pub fn build(
        &mut self,
        cover: &CoveringSet,
        q: &[f32],
        upper: f32,
        buf: &mut Vec<(f32, u32)>,
    ) -> Option<(f32, usize)> {
        self.generation = NO_GENERATION;
        let idx: &NearestIndex = cover.index();
        let d = idx.dim();
        let radius = upper.sqrt() * MARGIN;
        let r2 = radius * radius;
        if q.len() != d || d > MAX_DIM || !r2.is_finite() || idx.len() > u32::MAX as usize {
            return None;
        }
        buf.clear();
        if !idx.within(q, r2, SEARCH_ROWS, buf) {
            self.refuse(cover);
            return None;
        }
        let mut best = (f32::INFINITY, usize::MAX);
        for &(d2, r) in buf.iter() {
            if d2 < best.0 || (d2 == best.0 && (r as usize) < best.1) {
                best = (d2, r as usize);
            }
        }
        if best.1 == usize::MAX {
            return None;
        }
        // A dense ball keeps its nearest rows, with a smaller radius.
        let radius = keep_nearest(buf, r2);
        let near = best.0.sqrt();
        if !useful(radius, near) {
            self.refuse(cover);
            return None;
        }
        for (slot, &(_, r)) in self.rows.iter_mut().zip(buf.iter()) {
            *slot = r;
        }
        self.len = buf.len() as u32;
        self.rows_then = idx.len() as u32;
        self.near = near;
        self.radius = radius;
        self.q0[..d].copy_from_slice(q);
        self.epoch = cover.epoch();
        self.generation = cover.rebuilds();
        Some(best)
    }

    /// Takes in the rows added to `cover` since the list was built or last took them
    /// in (those within its radius of the built query join it; a full list keeps its
    /// nearest and shrinks its radius), so that its lookups scan none, and it outlives
    /// [`MAX_NEW_ROWS`] added rows. A list carried over rescalings is first restated
    /// in the current scaling (its radius a little smaller). A list whose nearest
    /// rows are too many and too close to its nearest distance to leave a radius
    /// that proves its own query keeps no rows, as after a refused build
    /// ([`NearList::refused`]); it serves nothing. `buf` is scratch space. Its
    /// lookups stay the exact nearest: the list holds every row within its radius.
    pub(crate) fn absorb(&mut self, cover: &CoveringSet, buf: &mut Vec<(f32, u32)>) {
        if self.is_some() && self.generation != cover.rebuilds() {
            self.reframe(cover);
        }
        let idx = cover.index();
        let (then, n) = (self.rows_then as usize, idx.len());
        if !self.is_some()
            || self.generation != cover.rebuilds()
            || self.epoch != cover.epoch()
            || then >= n
            || n - then > MAX_NEW_ROWS
            || n > u32::MAX as usize
            || idx.dim() > MAX_DIM
        {
            return;
        }
        let d = idx.dim();
        let q0 = self.q0;
        let q0 = &q0[..d];
        let t2 = self.radius * self.radius;
        buf.clear();
        idx.rows_within(q0, then, n, t2, buf);
        self.rows_then = n as u32;
        if buf.is_empty() {
            return;
        }
        for &(d2, _) in buf.iter() {
            self.near = self.near.min(d2.sqrt());
        }
        // (Rows of a restated list may lie beyond its shrunk radius: not needed.)
        for &r in &self.rows[..self.len as usize] {
            let d2 = idx.dist_sq(q0, r as usize);
            if d2 <= t2 {
                buf.push((d2, r));
            }
        }
        let radius = keep_nearest(buf, t2);
        if !useful(radius, self.near) {
            self.refuse(cover);
            return;
        }
        for (slot, &(_, r)) in self.rows.iter_mut().zip(buf.iter()) {
            *slot = r;
        }
        self.len = buf.len() as u32;
        self.radius = radius;
    }

    /// No list, remembered as refused over `cover`'s current rows.
    fn refuse(&mut self, cover: &CoveringSet) {
        *self = NearList {
            generation: cover.rebuilds(),
            epoch: cover.epoch(),
            rows_then: cover.index().len() as u32,
            ..NearList::default()
        };
    }

    /// Restates a list carried over rescalings in the current scaling (see `frame`):
    /// its query becomes `q0' = c q0` rounded to `f32` (off by at most `eta |q0'|`),
    /// its radius the carried one less that offset and the computed sums' rounding,
    /// and its nearest distance a bound grown by the same. Left as it is when too old
    /// or too small to serve its own query.
    fn reframe(&mut self, cover: &CoveringSet) {
        let d = cover.dim();
        if d > MAX_DIM || self.epoch != cover.epoch() {
            return;
        }
        let q0 = self.q0;
        let (Some((_, radius, near)), Some(c)) = (
            self.frame(cover, &q0[..d]),
            cover.carry_from(self.generation),
        ) else {
            return;
        };
        let mut moved = [0f32; MAX_DIM];
        let mut norm2 = 0f64;
        for ((m, &x), &ratio) in moved.iter_mut().zip(&q0[..d]).zip(&c.ratio) {
            *m = (f64::from(x) * ratio) as f32;
            norm2 += f64::from(*m) * f64::from(*m);
        }
        let off = ETA * norm2.sqrt();
        let radius = ((radius - off) * (1.0 - REL) - ABS) as f32;
        let near = ((near + off) * (1.0 + REL) + ABS) as f32;
        if !useful(radius, near) {
            return;
        }
        self.q0 = moved;
        self.radius = radius;
        self.near = near;
        self.generation = cover.rebuilds();
    }
}

/// What one state of the TD target keeps between calls: two neighbour lists, each for
/// one of its candidates (its owner, by index among the state's candidates), the
/// more recently useful first (the one that served a lookup or was built last), and
/// the candidate that won its last call.
///
/// A candidate's search looks only in its own list. A build for a candidate replaces
/// its own list, else fills an empty slot, else replaces the less recently useful
/// list. So a state whose winner goes back and forth between two candidates keeps a
/// list for each (how often winners do: `docs/speed-history.md`, "Two lists per
/// state").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateLists {
    lists: [NearList; 2],
    /// Each list's candidate ([`NO_CANDIDATE`]: none).
    owners: [u8; 2],
    /// The candidate that won the state's last call ([`NO_CANDIDATE`]: none known).
    winner: u8,
}

impl Default for StateLists {
    fn default() -> Self {
        StateLists {
            lists: [NearList::default(); 2],
            owners: [NO_CANDIDATE; 2],
            winner: NO_CANDIDATE,
        }
    }
}

/// A candidate index as a byte (`None` past 254, which no list or winner records).
fn candidate_byte(j: usize) -> Option<u8> {
    u8::try_from(j).ok().filter(|&w| w != NO_CANDIDATE)
}

impl StateLists {
    /// The candidate that won the last call on this state, if one was recorded
    /// (`StateLists::set_winner`), with or without a list. The next call's winner is
    /// mostly the same one (`docs/speed-history.md`, "Lists that last").
    pub(crate) fn winner(&self) -> Option<usize> {
        (self.winner != NO_CANDIDATE).then_some(self.winner as usize)
    }

    /// Records the candidate that won this call (ignored beyond 254).
    pub(crate) fn set_winner(&mut self, j: usize) {
        self.winner = candidate_byte(j).unwrap_or(NO_CANDIDATE);
    }

    /// Candidate `j`'s list, if it has one (built, refused, or left unable to serve).
    pub(crate) fn of(&self, j: usize) -> Option<&NearList> {
        self.slot(j).map(|i| &self.lists[i])
    }

    /// Whether some list is held.
    pub fn is_some(&self) -> bool {
        self.lists.iter().any(NearList::is_some)
    }

    /// Whether candidate `j`'s list gives the exact nearest row of its query `q`
    /// (what a search would take from it; for statistics).
    pub fn answers(&self, cover: &CoveringSet, j: usize, q: &[f32]) -> bool {
        self.of(j).is_some_and(|l| l.lookup(cover, q).is_some())
    }

    /// The candidates that have a list (built, refused, or left unable to serve), the
    /// more recently useful first.
    pub(crate) fn owners(&self) -> impl Iterator<Item = usize> + '_ {
        [RECENT, OLDER]
            .into_iter()
            .filter(|&i| self.holds(i))
            .map(|i| usize::from(self.owners[i]))
    }

    /// The exact nearest row of candidate `j`'s query `q` from its own list, which
    /// first takes in the rows added since (`NearList::absorb`); a list that answers
    /// becomes the more recently useful. `None` when `j` has no list or it does not
    /// prove the nearest ([`NearList::lookup`]).
    pub(crate) fn lookup(
        &mut self,
        cover: &CoveringSet,
        j: usize,
        q: &[f32],
        buf: &mut Vec<(f32, u32)>,
    ) -> Option<(f32, usize)> {
        let i = self.slot(j)?;
        self.lists[i].absorb(cover, buf);
        let e = self.lists[i].lookup(cover, q)?;
        self.touch(i);
        Some(e)
    }

    /// Whether candidate `j`'s list answers its query `q` for certain
    /// ([`NearList::serves`]).
    pub(crate) fn serves(&self, cover: &CoveringSet, j: usize, q: &[f32]) -> bool {
        self.of(j).is_some_and(|l| l.serves(cover, q))
    }

    /// Whether a build of candidate `j`'s list was refused lately
    /// ([`NearList::refused`]).
    pub(crate) fn refused(&self, cover: &CoveringSet, j: usize) -> bool {
        self.of(j).is_some_and(|l| l.refused(cover))
    }

    /// Builds candidate `j`'s list for its query `q` ([`NearList::build`]) in place of
    /// its old one, else of a slot that holds none, else of the less recently useful
    /// list, and makes it the more recently useful one (also when the build is
    /// refused: remembered). `None` for a `j` past 254 (no list) and as
    /// [`NearList::build`] gives it; a build that leaves no list (not even a refusal)
    /// frees its slot.
    pub(crate) fn build(
        &mut self,
        cover: &CoveringSet,
        j: usize,
        q: &[f32],
        upper: f32,
        buf: &mut Vec<(f32, u32)>,
    ) -> Option<(f32, usize)> {
        let owner = candidate_byte(j)?;
        let i = self
            .slot(j)
            .or_else(|| [RECENT, OLDER].into_iter().find(|&i| !self.holds(i)))
            .unwrap_or(OLDER);
        self.owners[i] = owner;
        let e = self.lists[i].build(cover, q, upper, buf);
        if self.holds(i) {
            self.touch(i);
        } else {
            self.owners[i] = NO_CANDIDATE;
        }
        e
    }

    /// Whether slot `i` holds a list (built, refused, or left unable to serve) of a
    /// candidate.
    fn holds(&self, i: usize) -> bool {
        self.owners[i] != NO_CANDIDATE && self.lists[i].generation != NO_GENERATION
    }

    /// The slot of candidate `j`'s list.
    fn slot(&self, j: usize) -> Option<usize> {
        let j = candidate_byte(j)?;
        [RECENT, OLDER]
            .into_iter()
            .find(|&i| self.owners[i] == j && self.holds(i))
    }

    /// Makes slot `i` the more recently useful one.
    fn touch(&mut self, i: usize) {
        if i == OLDER {
            self.lists.swap(RECENT, OLDER);
            self.owners.swap(RECENT, OLDER);
        }
    }
}

/// Most rows a build's range search looks for (a ball with more keeps no list): a
/// denser ball keeps its [`LIST_ROWS`] nearest with a smaller radius: refusing every
/// ball of more than [`LIST_ROWS`] rows left many of Hopper's winners without a list
/// (`docs/speed-history.md`, "Lists that last").
const SEARCH_ROWS: usize = 8 * LIST_ROWS;

/// Keeps in `buf` (rows with their computed squared distances to a query: every row
/// whose distance is at most `t2`) at most [`LIST_ROWS`] of the nearest, and returns
/// a radius `r` with `r * r` at most a threshold every other row lies beyond: `t2`
/// when all fit, else just below the first dropped row's distance (rows tied with it
/// go too), and never above `t2` (rows of `buf` beyond it say nothing of the rows
/// not in it).
fn keep_nearest(buf: &mut Vec<(f32, u32)>, t2: f32) -> f32 {
    let t2 = if buf.len() > LIST_ROWS {
        buf.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let cut = buf[LIST_ROWS].0;
        buf.truncate(buf.partition_point(|e| e.0 < cut));
        cut.next_down().min(t2)
    } else {
        t2
    };
    let mut r = t2.max(0.0).sqrt();
    while r * r > t2 && r > 0.0 {
        r = r.next_down();
    }
    r
}

/// Whether a list of this radius proves its own query's nearest row (`near` away):
/// the least a list must do to serve anything (never for a radius of 0 or NaN).
fn useful(radius: f32, near: f32) -> bool {
    f64::from(near) * (1.0 + REL) + ABS <= f64::from(radius) * (1.0 - REL) - ABS
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cover::FACTOR_HISTORY;
    use crate::index::IndexKind;
    use crate::scaling::{Scaling, ScalingMode};
    use rand::Rng;

    /// The exact nearest squared distance by brute force over the set's scaled rows
    /// (distances summed as every search sums them).
    fn brute(cover: &CoveringSet, q: &[f32]) -> f32 {
        let idx = cover.index();
        (0..idx.len())
            .map(|i| idx.dist_sq(q, i))
            .fold(f32::INFINITY, f32::min)
    }

    /// Five cluster centres in `[-2, 2]^dim`.
    fn five_centres(r: &mut impl Rng, dim: usize) -> Vec<Vec<f32>> {
        (0..5)
            .map(|_| (0..dim).map(|_| r.gen_range(-2.0..2.0)).collect())
            .collect()
    }

    fn clustered(r: &mut impl Rng, dim: usize, n: usize, centres: &[Vec<f32>]) -> Vec<f32> {
        let mut p = Vec::with_capacity(n * dim);
        for _ in 0..n {
            let c = &centres[r.gen_range(0..centres.len())];
            p.extend(c.iter().map(|&x| x + r.gen_range(-0.4f32..0.4)));
        }
        p
    }

    #[test]
    fn lookups_are_the_exact_nearest_as_queries_drift_and_the_set_grows() {
        let mut r = doie_base::rng::stream(21, "near-list-test");
        let dim = 8;
        let centres = five_centres(&mut r, dim);
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        cover.add_episode(&clustered(&mut r, dim, 3000, &centres));
        let (mut served, mut refused, mut grown, mut beyond, mut toward) = (0, 0, 0, 0, 0);
        let mut buf = Vec::new();
        for t in 0..300 {
            let q0: Vec<f32> = clustered(&mut r, dim, 1, &centres)
                .iter()
                .map(|&x| x + r.gen_range(-0.3f32..0.3))
                .collect();
            let exact = brute(&cover, &q0);
            // From the exact distance or a looser bound.
            let upper = if t % 2 == 0 { exact } else { exact * 1.1 };
            let mut l = NearList::default();
            let Some(e) = l.build(&cover, &q0, upper, &mut buf) else {
                assert!(!l.is_some(), "a refused build keeps no list");
                continue;
            };
            assert_eq!(e.0.to_bits(), exact.to_bits(), "the build's nearest");
            assert_eq!(cover.index().dist_sq(&q0, e.1).to_bits(), exact.to_bits());
            let r0 = exact.sqrt();
            for f in [0.0f32, 0.01, 0.04, 0.08, 0.12, 0.3] {
                let dir: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.0f32..1.0)).collect();
                let norm = dir.iter().map(|x| x * x).sum::<f32>().sqrt();
                let q: Vec<f32> = q0
                    .iter()
                    .zip(&dir)
                    .map(|(&a, &b)| a + b / norm * f * r0)
                    .collect();
                match l.lookup(&cover, &q) {
                    Some(got) => {
                        served += 1;
                        assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "f {f}");
                        assert_eq!(cover.index().dist_sq(&q, got.1).to_bits(), got.0.to_bits());
                        // The sure reach: (1.2 sqrt(upper / exact) - 1) / 2 of r.
                        let reach = if t % 2 == 0 { 0.1 } else { 0.14 };
                        if f > reach {
                            beyond += 1;
                        }
                    }
                    None => {
                        refused += 1;
                        // Within its reach (a tenth of r from the exact bound).
                        assert!(!(t % 2 == 0 && f < 0.09), "refused a query {f} of r away");
                    }
                }
            }
            // Straight towards its nearest row, by 0.3 of `r`: three times the sure
            // reach, and yet the list proves the nearest (every other row is farther
            // than `1.2 r - 0.3 r` from the new query, the nearest is `0.7 r` away).
            let p: Vec<f32> = (0..dim).map(|d| cover.index().coord(e.1, d)).collect();
            let q: Vec<f32> = q0
                .iter()
                .zip(&p)
                .map(|(&a, &b)| a + 0.3 * (b - a))
                .collect();
            let got = l
                .lookup(&cover, &q)
                .expect("served towards the nearest row");
            assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "towards");
            toward += 1;
            if t % 50 == 49 {
                // New rows, one of them next to the last list's query: scanned.
                let mut ep = clustered(&mut r, dim, 200, &centres);
                ep.extend(q0.iter().map(|&x| x + 1e-3));
                cover.add_episode(&ep);
                let got = l
                    .lookup(&cover, &q0)
                    .expect("the list still serves its query");
                assert_eq!(got.0.to_bits(), brute(&cover, &q0).to_bits());
                assert_eq!(got.1, cover.len() - 1, "the new row is the nearest");
                grown += 1;
            }
        }
        assert!(
            served > 500 && refused > 200 && grown == 6 && beyond > 20 && toward > 100,
            "{served} {refused} {grown} {beyond} {toward}"
        );
    }

    /// Every row whose computed squared distance to the list's query is at most the
    /// square of its radius is in the list (brute force over the rows of its time).
    fn holds_its_ball(cover: &CoveringSet, l: &NearList) {
        let idx = cover.index();
        let q0 = &l.q0[..idx.dim()];
        let t2 = l.radius * l.radius;
        let rows = &l.rows[..l.len as usize];
        assert!(rows.len() <= LIST_ROWS);
        for i in 0..l.rows_then as usize {
            if idx.dist_sq(q0, i) <= t2 {
                assert!(
                    rows.contains(&(i as u32)),
                    "row {i}, within the radius, is missing"
                );
            }
        }
    }

    /// `q` moved by `f` times `scale` in a random direction.
    fn moved(r: &mut impl Rng, q: &[f32], f: f32, scale: f32) -> Vec<f32> {
        let dir: Vec<f32> = q.iter().map(|_| r.gen_range(-1.0f32..1.0)).collect();
        let norm = dir.iter().map(|x| x * x).sum::<f32>().sqrt();
        q.iter()
            .zip(&dir)
            .map(|(&a, &b)| a + b / norm * f * scale)
            .collect()
    }

    #[test]
    fn a_state_keeps_lists_for_two_candidates_and_replaces_the_less_recently_useful() {
        let mut r = doie_base::rng::stream(23, "state-lists");
        let dim = 3;
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        let pts: Vec<f32> = (0..600 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        cover.add_episode(&pts);
        // Four candidates' queries, each near a different covering row.
        let qs: Vec<Vec<f32>> = (0..4)
            .map(|c| {
                let p = &cover.points()[c * 100 * dim..(c * 100 + 1) * dim];
                p.iter().map(|&x| x + r.gen_range(-0.02..0.02)).collect()
            })
            .collect();
        let mut buf = Vec::new();
        let mut s = StateLists::default();
        let build = |s: &mut StateLists, j: usize, buf: &mut Vec<(f32, u32)>| {
            let upper = cover.index().nearest(&qs[j]).0 * 1.01;
            let e = s.build(&cover, j, &qs[j], upper, buf);
            assert_eq!(
                e,
                Some(cover.index().nearest(&qs[j])),
                "candidate {j}'s build"
            );
        };
        let owners = |s: &StateLists| s.owners().collect::<Vec<usize>>();
        assert!(!s.is_some() && s.winner().is_none() && owners(&s).is_empty());
        build(&mut s, 0, &mut buf);
        build(&mut s, 1, &mut buf);
        assert_eq!(owners(&s), [1, 0], "both kept, the newer first");
        // A candidate's lookup uses its own list only, and makes it the more recent.
        let want = cover.index().nearest(&qs[0]);
        assert_eq!(s.lookup(&cover, 0, &qs[0], &mut buf), Some(want));
        assert_eq!(owners(&s), [0, 1]);
        // Candidate 2 has no list: candidate 0's does not answer for it, even at 0's
        // own query.
        assert_eq!(s.lookup(&cover, 2, &qs[0], &mut buf), None, "not its list");
        assert!(!s.serves(&cover, 2, &qs[0]) && s.serves(&cover, 0, &qs[0]));
        assert!(s.serves(&cover, 1, &qs[1]));
        assert_eq!(
            owners(&s),
            [0, 1],
            "a lookup that answers nothing moves no list"
        );
        // A third candidate's list takes the place of the less recently useful one.
        build(&mut s, 2, &mut buf);
        assert_eq!(owners(&s), [2, 0]);
        assert!(s.of(1).is_none());
        // Rebuilding a candidate's list replaces its own.
        let before = *s.of(2).unwrap();
        build(&mut s, 0, &mut buf);
        assert_eq!(owners(&s), [0, 2]);
        assert_eq!(*s.of(2).unwrap(), before, "the other list is untouched");
        // Also when it is the more recent one.
        build(&mut s, 0, &mut buf);
        assert_eq!(owners(&s), [0, 2]);
        assert_eq!(*s.of(2).unwrap(), before, "the older list is untouched");
        // Lookups agree with brute force for queries near each owner's.
        for j in [0, 2] {
            let got = s.lookup(&cover, j, &qs[j], &mut buf).map(|e| e.0);
            assert_eq!(
                got,
                Some(brute(&cover, &qs[j])),
                "candidate {j}'s own query"
            );
            let q: Vec<f32> = qs[j]
                .iter()
                .map(|&x| x + r.gen_range(-1e-3..1e-3))
                .collect();
            if let Some((d2, _)) = s.lookup(&cover, j, &q, &mut buf) {
                assert_eq!(d2, brute(&cover, &q), "candidate {j}");
            }
        }
        // Candidates past 254 have neither lists nor a recorded winner.
        assert_eq!(s.build(&cover, 300, &qs[3], 1.0, &mut buf), None);
        assert_eq!(owners(&s), [2, 0], "the last lookup's list first");
        s.set_winner(3);
        assert_eq!(s.winner(), Some(3));
        s.set_winner(300);
        assert_eq!(s.winner(), None);
        // A build that finds no row (from a bound far below the nearest distance)
        // leaves its slot free; the next build takes that slot, not the other list's.
        assert_eq!(s.build(&cover, 3, &qs[3], 1e-12, &mut buf), None);
        assert_eq!(owners(&s), [2], "the failed build's slot is free");
        build(&mut s, 1, &mut buf);
        assert_eq!(owners(&s), [1, 2]);
    }

    #[test]
    fn dense_balls_keep_their_nearest_rows() {
        let mut r = doie_base::rng::stream(29, "near-list-dense");
        let dim = 12;
        // A flat grid of rows in a sparse background; queries 0.06 off the grid have
        // about 50 rows within 1.2 times their nearest distance.
        let (centre, pts) = grid_in_background(&mut r, dim, 10);
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        cover.add_episode(&pts);
        let (mut dense, mut refused, mut served, mut buf) = (0, 0, 0, Vec::new());
        for _ in 0..100 {
            let q0 = above_grid(&mut r, &centre, 0.03, 0.03..0.09);
            let exact = brute(&cover, &q0);
            let t2 = (exact.sqrt() * MARGIN).powi(2);
            let ball = (0..cover.len())
                .filter(|&i| cover.index().dist_sq(&q0, i) <= t2)
                .count();
            let mut l = NearList::default();
            let Some(e) = l.build(&cover, &q0, exact, &mut buf) else {
                assert!(!l.is_some() && l.refused(&cover), "a refusal is remembered");
                assert!(ball > LIST_ROWS, "a ball of {ball} rows refused");
                refused += 1;
                continue;
            };
            assert_eq!(e.0.to_bits(), exact.to_bits(), "the build's nearest");
            holds_its_ball(&cover, &l);
            let is_dense = ball > LIST_ROWS;
            if is_dense {
                dense += 1;
                assert!(
                    l.radius < exact.sqrt() * MARGIN,
                    "a dense ball's radius shrinks"
                );
            }
            let r0 = exact.sqrt();
            for f in [0.0f32, 0.01, 0.03, 0.1] {
                let q = moved(&mut r, &q0, f, r0);
                if let Some(got) = l.lookup(&cover, &q) {
                    served += usize::from(is_dense);
                    assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "f {f}");
                }
            }
        }
        assert!(
            dense > 20 && served > 2 * dense,
            "{dense} dense, {served} served by them, {refused} refused"
        );
    }

    #[test]
    fn lists_take_in_new_rows_and_outlive_the_scan_limit() {
        let mut r = doie_base::rng::stream(31, "near-list-absorb");
        let dim = 12;
        let centres = five_centres(&mut r, dim);
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
        cover.add_episode(&clustered(&mut r, dim, 3000, &centres));
        let mut buf = Vec::new();
        let mut lists = Vec::new();
        for _ in 0..100 {
            let q0 = clustered(&mut r, dim, 1, &centres);
            let mut l = NearList::default();
            if l.build(&cover, &q0, brute(&cover, &q0), &mut buf).is_some() {
                let radius = l.radius;
                lists.push((q0, l, radius));
            }
        }
        assert!(lists.len() > 80, "{} lists", lists.len());
        let (mut shrunk, mut nearer, mut emptied, mut added) = (0, 0, 0, 0);
        for round in 0..6 {
            // 1000 new rows; next to the queries of every seventh list, one row nearer
            // than its nearest; for every 20th, 40 of them between 0.3 and 1.1 times
            // its nearest distance away (it fills, and shrinks); for every 50th, 40 at
            // 0.3 times (too close together to leave a useful radius).
            let mut ep = clustered(&mut r, dim, 1000, &centres);
            for (t, (q0, l, _)) in lists.iter().enumerate() {
                if (t + round) % 7 == 0 && l.is_some() {
                    let many = if t % 20 == round || t % 50 == round {
                        40
                    } else {
                        1
                    };
                    for _ in 0..many {
                        let f = if t % 50 == round {
                            0.3
                        } else {
                            r.gen_range(0.3..1.1)
                        };
                        ep.extend(moved(&mut r, q0, f, l.near));
                    }
                }
            }
            added += ep.len() / dim;
            cover.add_episode(&ep);
            for (q0, l, radius) in lists.iter_mut() {
                let (before, had) = (l.near, l.is_some());
                l.absorb(&cover, &mut buf);
                let q = moved(&mut r, q0, 0.05, before);
                if !l.is_some() {
                    emptied += usize::from(had);
                    // Remembered as refused, and serves nothing, whatever joined since.
                    assert!(!had || l.refused(&cover), "an emptied list is a refusal");
                    assert!(l.lookup(&cover, q0).is_none() && !l.serves(&cover, &q));
                    continue;
                }
                assert_eq!(l.rows_then as usize, cover.len(), "took in every new row");
                holds_its_ball(&cover, l);
                nearer += usize::from(l.near < before);
                shrunk += usize::from(l.radius < *radius);
                let got = l.lookup(&cover, q0).expect("a list serves its own query");
                assert_eq!(
                    got.0.to_bits(),
                    brute(&cover, q0).to_bits(),
                    "round {round}"
                );
                if let Some(got) = l.lookup(&cover, &q) {
                    assert_eq!(
                        got.0.to_bits(),
                        brute(&cover, &q).to_bits(),
                        "round {round}"
                    );
                }
            }
        }
        // More rows joined than a list scans, yet the lists still serve.
        assert!(added > MAX_NEW_ROWS, "{added} rows");
        let alive = lists.iter().filter(|(_, l, _)| l.is_some()).count();
        assert!(
            alive > 60 && nearer > 20 && shrunk > 2 && emptied > 0,
            "{alive} alive, {nearer} nearer, {shrunk} shrunk, {emptied} emptied"
        );
    }

    #[test]
    fn restated_full_lists_take_in_rows_without_growing() {
        let mut r = doie_base::rng::stream(37, "near-list-restate");
        let dim = 12;
        let (mut restated, mut served) = (0, 0);
        // Coordinate 0's range widens by `frac` (its factor shrinks, the others stay),
        // so a full list's rows come closer by up to that much, rows that were just
        // outside it too, and some of those now lie nearer than some of its rows.
        for frac in [0.05f64, 0.1, 0.15, 0.2] {
            let mut cover = adaptive_cover(dim);
            // A flat grid of rows in a sparse background whose spread sets the factors.
            let (centre, pts) = grid_in_background(&mut r, dim, 12);
            cover.add_episode(&pts);
            let mut buf = Vec::new();
            let mut lists = Vec::new();
            for _ in 0..150 {
                let x = above_grid(&mut r, &centre, 0.05, 0.02..0.06);
                let q = scaled(&cover, &x);
                let mut l = NearList::default();
                if l.build(&cover, &q, brute(&cover, &q), &mut buf).is_some()
                    && l.len as usize == LIST_ROWS
                {
                    lists.push((x, l));
                }
            }
            assert!(lists.len() > 15, "{} full lists", lists.len());
            widen(&mut cover, 0, frac);
            // Then one row next to every list's query joins.
            let mut ep = Vec::new();
            for (x, _) in &lists {
                ep.extend(x.iter().map(|&v| v + 1e-4));
            }
            cover.add_episode(&ep);
            for (x, l) in lists.iter_mut() {
                l.reframe(&cover);
                let restated_radius = l.radius;
                l.absorb(&cover, &mut buf);
                let q = scaled(&cover, x);
                if l.is_some() && l.generation == cover.rebuilds() {
                    restated += 1;
                    holds_its_ball(&cover, l);
                    assert!(
                        l.radius <= restated_radius,
                        "the radius grew on taking in rows"
                    );
                }
                if let Some(got) = l.lookup(&cover, &q) {
                    served += 1;
                    assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "frac {frac}");
                }
            }
        }
        assert!(
            restated > 30 && served > 30,
            "{restated} restated, {served} served"
        );
    }

    /// An empty covering set at epsilon 0 under adaptive scaling (base factors 1).
    fn adaptive_cover(dim: usize) -> CoveringSet {
        let scaling = Scaling::new(ScalingMode::Adaptive, vec![1.0; dim], 1e-6);
        CoveringSet::new(0.0, scaling, IndexKind::KdTree)
    }

    /// A raw point scaled as `cover` scales its rows.
    fn scaled(cover: &CoveringSet, x: &[f32]) -> Vec<f32> {
        let mut out = vec![0f32; x.len()];
        cover.scaling().apply(x, &mut out);
        out
    }

    /// Widens coordinate `d`'s range by `f` of it (one raw row at the others'
    /// minimum), which rescales the set.
    fn widen(cover: &mut CoveringSet, d: usize, f: f64) {
        let s = cover.scaling();
        let mut p: Vec<f32> = s.min.iter().map(|&m| m as f32).collect();
        p[d] = (s.min[d] + (s.max[d] - s.min[d]) * (1.0 + f)) as f32;
        let before = cover.rebuilds();
        cover.add_episode(&p);
        assert_eq!(cover.rebuilds(), before + 1, "a rescaling");
    }

    /// A centre and rows: 2000 uniform in a wide background, then a flat grid around
    /// the centre, spacing 0.01 in coordinates 0 and 1, `half` steps each way.
    fn grid_in_background(r: &mut impl Rng, dim: usize, half: i32) -> (Vec<f32>, Vec<f32>) {
        let centre: Vec<f32> = (0..dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        let mut pts = Vec::new();
        for _ in 0..2000 {
            pts.extend((0..dim).map(|_| r.gen_range(-3.0f32..3.0)));
        }
        for a in -half..=half {
            for b in -half..=half {
                let mut p = centre.clone();
                p[0] += a as f32 * 0.01;
                p[1] += b as f32 * 0.01;
                pts.extend(p);
            }
        }
        (centre, pts)
    }

    /// A point above the grid of [`grid_in_background`]: within `spread` of the centre
    /// in the grid's coordinates, `height` off it in coordinate 2.
    fn above_grid(
        r: &mut impl Rng,
        centre: &[f32],
        spread: f32,
        height: std::ops::Range<f32>,
    ) -> Vec<f32> {
        let mut x = centre.to_vec();
        x[0] += r.gen_range(-spread..spread);
        x[1] += r.gen_range(-spread..spread);
        x[2] += r.gen_range(height);
        x
    }

    #[test]
    fn lists_carry_over_rescalings_exactly() {
        let mut r = doie_base::rng::stream(23, "near-list-carry");
        let dim = 6;
        let mut cover = adaptive_cover(dim);
        let centres: Vec<Vec<f32>> = (0..4)
            .map(|_| (0..dim).map(|_| r.gen_range(-1.0..1.0)).collect())
            .collect();
        let raw = clustered(&mut r, dim, 4000, &centres);
        cover.add_episode(&raw);
        // Lists of raw queries near the data, under the first scaling.
        let mut buf = Vec::new();
        let mut lists = Vec::new();
        for _ in 0..200 {
            let x: Vec<f32> = clustered(&mut r, dim, 1, &centres);
            let q = scaled(&cover, &x);
            let mut l = NearList::default();
            if l.build(&cover, &q, brute(&cover, &q), &mut buf).is_some() {
                lists.push((x, l));
            }
        }
        assert!(lists.len() > 150, "{} lists", lists.len());
        // Rescalings: a range widened by 1% in one coordinate, then by 5% in two, then
        // one doubled; the queries drift a little (raw units) meanwhile.
        let (mut served, mut sures, mut reframed) = (Vec::new(), 0, [0usize; 4]);
        for (step, (d, f)) in [(0, 0.01), (3, 0.05), (4, 0.05), (1, 1.0)]
            .into_iter()
            .enumerate()
        {
            widen(&mut cover, d, f);
            let mut n = 0;
            for (x, l) in &lists {
                let moved: Vec<f32> = x.iter().map(|&v| v + r.gen_range(-0.003..0.003)).collect();
                let q = scaled(&cover, &moved);
                // Restated in the current scaling, a list still holds its ball and
                // answers exactly.
                let mut m = *l;
                m.absorb(&cover, &mut buf);
                if m.is_some() && m.generation == cover.rebuilds() {
                    reframed[step] += 1;
                    holds_its_ball(&cover, &m);
                    if let Some(got) = m.lookup(&cover, &q) {
                        assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "restated");
                    }
                }
                let sure = l.serves(&cover, &q);
                assert!(
                    !sure || l.lookup(&cover, &q).is_some(),
                    "serves, yet no lookup"
                );
                sures += usize::from(sure);
                if let Some(got) = l.lookup(&cover, &q) {
                    n += 1;
                    assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits(), "step {step}");
                    assert_eq!(cover.index().dist_sq(&q, got.1).to_bits(), got.0.to_bits());
                }
            }
            served.push(n);
        }
        // The small rescalings keep most lists serving; halving a coordinate's factor
        // shrinks the lists' radii, so fewer serve (here none).
        assert!(
            served[0] > lists.len() / 2 && served[2] > lists.len() / 3,
            "{served:?}"
        );
        assert!(served[3] < served[2], "{served:?}");
        assert!(sures > lists.len() / 2, "serves is sure of {sures}");
        assert!(reframed[0] > lists.len() / 2, "restated {reframed:?}");
        // A list of the scaling `FACTOR_HISTORY` rescalings ago still serves (tiny
        // ones, no drift); one more rescaling and it is too old to.
        let x = clustered(&mut r, dim, 1, &centres);
        let mut l = NearList::default();
        let q = scaled(&cover, &x);
        l.build(&cover, &q, brute(&cover, &q), &mut buf)
            .expect("a list");
        for _ in 0..FACTOR_HISTORY {
            widen(&mut cover, r.gen_range(0..dim), 1e-4);
        }
        let q = scaled(&cover, &x);
        let got = l.lookup(&cover, &q).expect("the oldest kept factors");
        assert_eq!(got.0.to_bits(), brute(&cover, &q).to_bits());
        widen(&mut cover, 0, 1e-4);
        assert_eq!(l.lookup(&cover, &scaled(&cover, &x)), None, "too old");
    }

    #[test]
    fn lists_of_other_rows_serve_nothing() {
        // The same points in a new set, and the set reloaded from its own state: the
        // same generation and row count, but a new epoch.
        let mut r = doie_base::rng::stream(24, "near-list-epoch");
        let dim = 4;
        let pts: Vec<f32> = (0..300 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        let make = || {
            let mut c = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; dim]), IndexKind::KdTree);
            c.add_episode(&pts);
            c
        };
        let (mut a, b) = (make(), make());
        let q = vec![0.05f32; dim];
        let (mut l, mut refused) = (NearList::default(), NearList::default());
        let mut buf = Vec::new();
        l.build(&a, &q, brute(&a, &q), &mut buf).expect("a list");
        assert!(refused.build(&a, &q, 100.0, &mut buf).is_none() && refused.refused(&a));
        assert!(l.lookup(&a, &q).is_some() && l.serves(&a, &q));
        assert_eq!((a.rebuilds(), a.len()), (b.rebuilds(), b.len()));
        assert!(l.lookup(&b, &q).is_none() && !l.serves(&b, &q) && !refused.refused(&b));
        let mut out = doie_base::persist::Encoder::new();
        a.save_state(&mut out);
        let bytes = out.into_bytes();
        a.load_state(&mut doie_base::persist::Decoder::new(&bytes, "test"))
            .expect("reload");
        assert!(
            l.lookup(&a, &q).is_none() && !refused.refused(&a),
            "reloaded"
        );
    }

    #[test]
    fn lookups_stay_exact_after_a_rescaling_and_too_many_new_rows_serve_none() {
        let mut r = doie_base::rng::stream(22, "near-list-rescale");
        let dim = 3;
        let mut cover = adaptive_cover(dim);
        let pts: Vec<f32> = (0..500 * dim).map(|_| r.gen_range(-1.0..1.0)).collect();
        cover.add_episode(&pts);
        let q0 = vec![0.1f32; dim];
        let mut l = NearList::default();
        let mut buf = Vec::new();
        assert!(l.build(&cover, &q0, brute(&cover, &q0), &mut buf).is_some());
        assert!(l.lookup(&cover, &q0).is_some());
        // A wider range changes the factors: every row moves (by a third), and what
        // a lookup answers is still exact.
        cover.add_episode(&[5.0, 5.0, 5.0]);
        assert!(cover.rebuilds() > 0);
        let third: Vec<f32> = q0.iter().map(|&x| x / 3.0).collect();
        // (Every factor is a third of the old one: the built query, mapped, is served.)
        let got = l.lookup(&cover, &third).expect("the mapped query");
        assert_eq!(got.0.to_bits(), brute(&cover, &third).to_bits());
        if let Some(got) = l.lookup(&cover, &q0) {
            assert_eq!(got.0.to_bits(), brute(&cover, &q0).to_bits());
        }
        // Too many rows added since the build: rebuild rather than scan them.
        assert!(l.build(&cover, &q0, brute(&cover, &q0), &mut buf).is_some());
        let far: Vec<f32> = (0..(MAX_NEW_ROWS + 1) * dim)
            .map(|_| r.gen_range(-0.9..0.9))
            .collect();
        cover.add_episode(&far);
        assert_eq!(cover.rebuilds(), 1, "no rescaling meanwhile");
        assert_eq!(l.lookup(&cover, &q0), None);
        // A bound below the nearest distance, or a ball past the cap: no list. The
        // second refusal is remembered until a rescaling or enough new rows.
        assert!(l.build(&cover, &q0, 0.0, &mut buf).is_none() && !l.is_some());
        assert!(!l.refused(&cover), "no row is not too many rows");
        assert!(l.build(&cover, &q0, 4.0, &mut buf).is_none() && !l.is_some());
        assert!(l.refused(&cover) && l.lookup(&cover, &q0).is_none());
        assert!(!l.serves(&cover, &q0));
        let more: Vec<f32> = (0..(MAX_NEW_ROWS + 1) * dim)
            .map(|_| r.gen_range(-0.9..0.9))
            .collect();
        let before = cover.len();
        cover.add_episode(&more[..MAX_NEW_ROWS * dim]);
        assert_eq!(cover.len() - before, MAX_NEW_ROWS, "distinct new rows");
        assert_eq!(cover.rebuilds(), 1, "no rescaling meanwhile");
        assert!(l.refused(&cover), "{MAX_NEW_ROWS} new rows: still refused");
        cover.add_episode(&more[MAX_NEW_ROWS * dim..]);
        assert!(!l.refused(&cover), "one row more: retry");
        assert!(l.build(&cover, &q0, 4.0, &mut buf).is_none() && l.refused(&cover));
        cover.add_episode(&[-9.0, -9.0, -9.0]);
        assert!(
            cover.rebuilds() > 1 && !l.refused(&cover),
            "a rescaling: retry"
        );
        assert!(!NearList::default().refused(&cover));
    }
}
