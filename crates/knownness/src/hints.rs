//! What DOIE's bounded search remembers about each state of the TD target between
//! calls, under the state's key (its replay slot): the rows it found near each
//! candidate (hints, where the next search starts) and neighbour lists for two of its
//! candidates ([`StateLists`]: the exact nearest of queries near the one a list was
//! built for). After
//! a few hundred updates the target network's centroids have barely moved, so the
//! nearest row is mostly the same and the winner's query is mostly within its list's
//! reach. Neither changes an answer; both save searches.

use crate::best_candidate::NO_ROW;
use crate::near_list::StateLists;

/// A key that names no state (the application's `replay::NO_SLOT` is this value).
pub const NO_KEY: u32 = u32::MAX;

/// The hints and neighbour lists of states, by key. Direct-mapped: a key's entry
/// lives in slot `key mod size` with the key as its tag, so a key that lost its slot
/// to another simply has nothing kept. At most [`HintCache::MAX_SLOTS`] entries of
/// `k + 1` words and one state's lists; the table grows with the largest key seen.
#[derive(Debug, Clone)]
pub struct HintCache {
    /// Most slots (a power of two).
    max_slots: usize,
    k: usize,
    /// Per slot, the key it holds (`NO_KEY`: empty); as many as the table has slots.
    tags: Vec<u32>,
    /// Per slot, `k` rows.
    rows: Vec<u32>,
    /// Per slot, one state's neighbour lists; empty until lists are stored.
    lists: Vec<StateLists>,
}

impl Default for HintCache {
    fn default() -> Self {
        Self::with_max_slots(Self::MAX_SLOTS)
    }
}

impl HintCache {
    /// Most entries (states) kept by default: 2^19, more than the paper's largest
    /// replay buffer (500,000 transitions), so no two of its states share a slot. At
    /// that size, with 20 candidates: 44 MB of hints and, where lists are kept, 306 MB
    /// of lists (two per state). (At 2^17, a Hopper run's knownness per update rose
    /// several-fold once its replay buffer outgrew the table and states began to take
    /// each other's slots; the timing points there, not a test of it:
    /// `docs/speed-history.md`, "The hint cache was too small".)
    pub const MAX_SLOTS: usize = 1 << 19;

    /// An empty cache of at most `max_slots` entries (rounded up to a power of two).
    pub fn with_max_slots(max_slots: usize) -> Self {
        HintCache {
            max_slots: max_slots.max(1).next_power_of_two(),
            k: 0,
            tags: Vec::new(),
            rows: Vec::new(),
            lists: Vec::new(),
        }
    }

    /// Writes the kept hints of the states `keys` (`k` each, [`NO_ROW`] where none)
    /// to `out` (`keys.len() * k`), and their lists to `lists` (empty where none)
    /// unless `lists` is empty.
    pub fn gather(&mut self, keys: &[u32], k: usize, out: &mut [u32], lists: &mut [StateLists]) {
        assert_eq!(out.len(), keys.len() * k, "k hints per key");
        assert!(
            lists.is_empty() || lists.len() == keys.len(),
            "one list per key, or none"
        );
        self.fit(keys, k);
        for (i, (&key, o)) in keys.iter().zip(out.chunks_exact_mut(k.max(1))).enumerate() {
            let kept = self.slot(key).filter(|&s| self.tags[s] == key);
            match kept {
                Some(s) => o.copy_from_slice(&self.rows[s * k..(s + 1) * k]),
                None => o.fill(NO_ROW),
            }
            if let Some(l) = lists.get_mut(i) {
                *l = kept
                    .and_then(|s| self.lists.get(s).copied())
                    .unwrap_or_default();
            }
        }
    }

    /// Keeps `rows` (`keys.len() * k`) and `lists` (one per key, or none: the slots
    /// then keep no list) under `keys`, replacing what their slots held.
    pub fn store(&mut self, keys: &[u32], k: usize, rows: &[u32], lists: &[StateLists]) {
        assert_eq!(rows.len(), keys.len() * k, "k rows per key");
        assert!(
            lists.is_empty() || lists.len() == keys.len(),
            "one list per key, or none"
        );
        self.fit(keys, k);
        if !lists.is_empty() && self.lists.len() != self.tags.len() {
            // The lists' table exists only once lists are kept.
            self.lists.resize(self.tags.len(), StateLists::default());
        }
        for (i, (&key, r)) in keys.iter().zip(rows.chunks_exact(k.max(1))).enumerate() {
            if let Some(s) = self.slot(key) {
                self.tags[s] = key;
                self.rows[s * k..(s + 1) * k].copy_from_slice(r);
                if let Some(l) = self.lists.get_mut(s) {
                    *l = lists.get(i).copied().unwrap_or_default();
                }
            }
        }
    }

    /// Entries kept now.
    pub fn len(&self) -> usize {
        self.tags.iter().filter(|&&t| t != NO_KEY).count()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Entries that hold a neighbour list.
    pub fn lists(&self) -> usize {
        // (`zip` stops at the shorter: no lists' table, no lists.)
        self.tags
            .iter()
            .zip(&self.lists)
            .filter(|(&t, l)| t != NO_KEY && l.is_some())
            .count()
    }

    fn slot(&self, key: u32) -> Option<usize> {
        let slots = self.tags.len();
        (key != NO_KEY && slots > 0).then(|| key as usize % slots)
    }

    /// Sizes the table for `k` candidates and keys up to the largest of `keys` (a power
    /// of two, at most `max_slots`). Growing keeps the entries: below `max_slots` every
    /// kept key is smaller than the old size, so its slot (the key itself) stays. A new
    /// `k` starts empty.
    fn fit(&mut self, keys: &[u32], k: usize) {
        let top = keys
            .iter()
            .filter(|&&x| x != NO_KEY)
            .max()
            .map_or(0, |&x| x as usize + 1);
        let want = top
            .next_power_of_two()
            .min(self.max_slots)
            .max(self.tags.len());
        if k != self.k {
            self.k = k;
            self.tags = vec![NO_KEY; want];
            self.rows = vec![NO_ROW; want * k];
            self.lists = Vec::new();
        } else if want != self.tags.len() {
            self.tags.resize(want, NO_KEY);
            self.rows.resize(want * k, NO_ROW);
            if !self.lists.is_empty() {
                self.lists.resize(want, StateLists::default());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hint_cache_returns_what_was_stored_under_each_key_and_nothing_else() {
        let mut c = HintCache::default();
        let mut out = vec![0u32; 3 * 2];
        c.gather(&[0, 5, NO_KEY], 2, &mut out, &mut []);
        assert_eq!(out, [NO_ROW; 6], "empty at first");
        c.store(&[0, 5, NO_KEY], 2, &[10, 11, 50, 51, 90, 91], &[]);
        assert_eq!(c.len(), 2, "the keyless state is not kept");
        let mut out = vec![0u32; 8];
        c.gather(&[5, 0, 7, NO_KEY], 2, &mut out, &mut []);
        assert_eq!(out, [50, 51, 10, 11, NO_ROW, NO_ROW, NO_ROW, NO_ROW]);
        // A larger key grows the table, which keeps its entries; another k empties it.
        c.store(&[1000, 3], 2, &[1, 2, 3, 4], &[]);
        assert_eq!(c.tags.len(), 1024);
        let mut out = vec![0u32; 6];
        c.gather(&[0, 5, 1000], 2, &mut out, &mut []);
        assert_eq!(out, [10, 11, 50, 51, 1, 2]);
        let mut out = vec![0u32; 3];
        c.gather(&[1000], 3, &mut out, &mut []);
        assert_eq!(out, [NO_ROW; 3]);
        assert!(c.is_empty());
        // At the largest table, keys wrap around it: a key sharing a slot with another
        // takes it over, and the other then has no hints.
        let mut c = HintCache::with_max_slots(4096);
        let big = 4096u32;
        c.store(&[4, 2 * big - 1], 3, &[4, 5, 6, 0, 0, 0], &[]);
        c.store(&[big + 4], 3, &[7, 8, 9], &[]);
        let mut out = vec![0u32; 6];
        c.gather(&[big + 4, 4], 3, &mut out, &mut []);
        assert_eq!(out, [7, 8, 9, NO_ROW, NO_ROW, NO_ROW]);
        assert_eq!(c.tags.len(), 4096);
        assert!(c.lists.is_empty(), "no lists' table without lists");
        assert_eq!(HintCache::default().max_slots, HintCache::MAX_SLOTS);
        const {
            assert!(
                HintCache::MAX_SLOTS >= 500_000,
                "the paper's largest replay buffer"
            )
        };
    }

    #[test]
    fn lists_are_kept_with_their_keys_and_dropped_with_them() {
        use crate::{CoveringSet, IndexKind, Scaling};
        let mut cover = CoveringSet::new(0.0, Scaling::fixed(vec![1.0; 2]), IndexKind::KdTree);
        cover.add_episode(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
        let mut built = StateLists::default();
        let mut buf = Vec::new();
        assert!(built
            .build(&cover, 0, &[0.1, 0.0], 0.01, &mut buf)
            .is_some());
        let mut c = HintCache::default();
        c.store(&[3, 8], 1, &[0, 1], &[built, StateLists::default()]);
        assert_eq!((c.len(), c.lists()), (2, 1));
        let mut lists = vec![StateLists::default(); 3];
        let mut out = vec![0u32; 3];
        c.gather(&[8, 3, 9], 1, &mut out, &mut lists);
        assert_eq!(out, [1, 0, NO_ROW]);
        assert!(!lists[0].is_some() && lists[1].is_some() && !lists[2].is_some());
        let want = cover.index().dist_sq(&[0.1, 0.0], 0);
        assert_eq!(
            lists[1].lookup(&cover, 0, &[0.1, 0.0], &mut buf),
            Some((want, 0))
        );
        assert_eq!(
            lists[1].lookup(&cover, 1, &[0.1, 0.0], &mut buf),
            None,
            "not its list"
        );
        // Hints stored without lists drop the slot's list.
        c.store(&[3], 1, &[2], &[]);
        assert_eq!(c.lists(), 0);
    }
}
