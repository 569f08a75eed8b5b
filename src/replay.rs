//! Experience storage: the [`Episode`] record handed to explorers after each episode,
//! the uniform [`ReplayBuffer`], and the preallocated [`Batch`] it samples into.
//!
//! Everything the learner sees is `f32`, row-major: a batch of `n` states of dimension
//! `s` is one slice of `n * s` values.

use crate::persist::{invalid, Decoder, Encoder};

/// The transitions of one finished episode, row-major `f32`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Episode {
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// States `s_t`, `len() * obs_dim` values.
    pub states: Vec<f32>,
    /// Actions `a_t`, `len() * act_dim` values.
    pub actions: Vec<f32>,
    /// Rewards `r_t` as returned by the environment (unclipped, unshaped).
    pub rewards: Vec<f32>,
    /// Next states `s_{t+1}`.
    pub next_states: Vec<f32>,
    /// `terminated` flags (not time-limit truncation).
    pub terminals: Vec<bool>,
}

impl Episode {
    /// An empty episode for the given dimensions.
    pub fn new(obs_dim: usize, act_dim: usize) -> Self {
        Episode {
            obs_dim,
            act_dim,
            ..Default::default()
        }
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// True when the episode holds no transition.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Appends one transition.
    pub fn push(&mut self, s: &[f32], a: &[f32], r: f32, s2: &[f32], terminal: bool) {
        debug_assert_eq!(s.len(), self.obs_dim);
        debug_assert_eq!(a.len(), self.act_dim);
        debug_assert_eq!(s2.len(), self.obs_dim);
        self.states.extend_from_slice(s);
        self.actions.extend_from_slice(a);
        self.rewards.push(r);
        self.next_states.extend_from_slice(s2);
        self.terminals.push(terminal);
    }

    /// State `t`.
    pub fn state(&self, t: usize) -> &[f32] {
        &self.states[t * self.obs_dim..(t + 1) * self.obs_dim]
    }

    /// Action `t`.
    pub fn action(&self, t: usize) -> &[f32] {
        &self.actions[t * self.act_dim..(t + 1) * self.act_dim]
    }

    /// Next state `t`.
    pub fn next_state(&self, t: usize) -> &[f32] {
        &self.next_states[t * self.obs_dim..(t + 1) * self.obs_dim]
    }
}

/// A minibatch, preallocated once and refilled by [`ReplayBuffer::sample_into`].
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Number of transitions.
    pub size: usize,
    /// State dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// `size * obs_dim` states.
    pub states: Vec<f32>,
    /// `size * act_dim` actions.
    pub actions: Vec<f32>,
    /// `size` rewards (raw; the agent clips, explorers may shape).
    pub rewards: Vec<f32>,
    /// `size * obs_dim` next states.
    pub next_states: Vec<f32>,
    /// `size` terminal flags as 0.0 / 1.0.
    pub terminals: Vec<f32>,
    /// `size` replay slots the transitions were sampled from ([`NO_SLOT`] when a
    /// transition does not come from a replay buffer): a key under which an explorer
    /// may keep work on a transition's next state for the next time it is sampled.
    pub slots: Vec<u32>,
}

/// [`Batch::slots`] of a transition that does not come from a replay buffer.
pub const NO_SLOT: u32 = u32::MAX;

impl Batch {
    /// A zeroed batch of the given shape.
    pub fn new(size: usize, obs_dim: usize, act_dim: usize) -> Self {
        Batch {
            size,
            obs_dim,
            act_dim,
            states: vec![0.0; size * obs_dim],
            actions: vec![0.0; size * act_dim],
            rewards: vec![0.0; size],
            next_states: vec![0.0; size * obs_dim],
            terminals: vec![0.0; size],
            slots: vec![NO_SLOT; size],
        }
    }

    /// Builds a batch holding all transitions of an episode (tests, small tools).
    pub fn from_episode(ep: &Episode) -> Self {
        Batch {
            size: ep.len(),
            obs_dim: ep.obs_dim,
            act_dim: ep.act_dim,
            states: ep.states.clone(),
            actions: ep.actions.clone(),
            rewards: ep.rewards.clone(),
            next_states: ep.next_states.clone(),
            terminals: ep
                .terminals
                .iter()
                .map(|&t| f32::from(u8::from(t)))
                .collect(),
            slots: vec![NO_SLOT; ep.len()],
        }
    }
}

/// Uniform replay buffer with a fixed capacity (oldest transitions are overwritten).
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    next: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_states: Vec<f32>,
    terminals: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer. Storage grows on demand up to `capacity` transitions.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            len: 0,
            next: 0,
            states: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_states: Vec::new(),
            terminals: Vec::new(),
        }
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum number of transitions kept.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds one transition, overwriting the oldest when full.
    pub fn push(&mut self, s: &[f32], a: &[f32], r: f32, s2: &[f32], terminal: bool) {
        let (o, d) = (self.obs_dim, self.act_dim);
        let t = if terminal { 1.0 } else { 0.0 };
        if self.len < self.capacity && self.next == self.len {
            self.states.extend_from_slice(s);
            self.actions.extend_from_slice(a);
            self.rewards.push(r);
            self.next_states.extend_from_slice(s2);
            self.terminals.push(t);
        } else {
            let i = self.next;
            self.states[i * o..(i + 1) * o].copy_from_slice(s);
            self.actions[i * d..(i + 1) * d].copy_from_slice(a);
            self.rewards[i] = r;
            self.next_states[i * o..(i + 1) * o].copy_from_slice(s2);
            self.terminals[i] = t;
        }
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Writes the buffer (its contents and the position of the next write) for a
    /// checkpoint.
    pub fn save_state(&self, out: &mut Encoder) {
        for v in [
            self.capacity,
            self.obs_dim,
            self.act_dim,
            self.len,
            self.next,
        ] {
            out.usize(v);
        }
        for x in [
            &self.states,
            &self.actions,
            &self.rewards,
            &self.next_states,
            &self.terminals,
        ] {
            out.f32s(x);
        }
    }

    /// Restores what [`ReplayBuffer::save_state`] wrote into a buffer of the same
    /// capacity and dimensions; changes nothing on error.
    pub fn load_state(&mut self, inp: &mut Decoder<'_>) -> std::io::Result<()> {
        inp.expect_usize("the replay capacity", self.capacity)?;
        inp.expect_usize("the state dimension", self.obs_dim)?;
        inp.expect_usize("the action dimension", self.act_dim)?;
        let (len, next) = (inp.usize()?, inp.usize()?);
        if len > self.capacity || next >= self.capacity || (len < self.capacity && next != len) {
            return Err(invalid(format!(
                "the replay section holds {len} transitions with the next write at {next}, for a capacity of {}",
                self.capacity
            )));
        }
        let (o, d) = (self.obs_dim, self.act_dim);
        let states = inp.f32s_of("the replay states", len * o)?;
        let actions = inp.f32s_of("the replay actions", len * d)?;
        let rewards = inp.f32s_of("the replay rewards", len)?;
        let next_states = inp.f32s_of("the replay next states", len * o)?;
        let terminals = inp.f32s_of("the replay terminal flags", len)?;
        (self.len, self.next) = (len, next);
        (self.states, self.actions, self.rewards) = (states, actions, rewards);
        (self.next_states, self.terminals) = (next_states, terminals);
        Ok(())
    }

    /// Adds every transition of an episode.
    pub fn push_episode(&mut self, ep: &Episode) {
        for t in 0..ep.len() {
            self.push(
                ep.state(t),
                ep.action(t),
                ep.rewards[t],
                ep.next_state(t),
                ep.terminals[t],
            );
        }
    }

    /// Fills `batch` with `batch.size` transitions drawn uniformly with replacement.
    /// Allocates nothing. Panics if the buffer is empty.
    pub fn sample_into<R: rand::Rng>(&self, rng: &mut R, batch: &mut Batch) {
        assert!(self.len > 0, "cannot sample from an empty replay buffer");
        let (o, d) = (self.obs_dim, self.act_dim);
        debug_assert_eq!(batch.obs_dim, o);
        debug_assert_eq!(batch.act_dim, d);
        for j in 0..batch.size {
            let i = rng.gen_range(0..self.len);
            batch.states[j * o..(j + 1) * o].copy_from_slice(&self.states[i * o..(i + 1) * o]);
            batch.actions[j * d..(j + 1) * d].copy_from_slice(&self.actions[i * d..(i + 1) * d]);
            batch.rewards[j] = self.rewards[i];
            batch.next_states[j * o..(j + 1) * o]
                .copy_from_slice(&self.next_states[i * o..(i + 1) * o]);
            batch.terminals[j] = self.terminals[i];
            batch.slots[j] = u32::try_from(i).unwrap_or(NO_SLOT);
        }
    }

    /// Transition `i` in storage order (oldest-first is not guaranteed once wrapped):
    /// `(state, action, reward, next_state, terminal)`.
    pub fn get(&self, i: usize) -> (&[f32], &[f32], f32, &[f32], bool) {
        let (o, d) = (self.obs_dim, self.act_dim);
        (
            &self.states[i * o..(i + 1) * o],
            &self.actions[i * d..(i + 1) * d],
            self.rewards[i],
            &self.next_states[i * o..(i + 1) * o],
            self.terminals[i] > 0.5,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng;

    fn filled(cap: usize, n: usize) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(cap, 2, 1);
        for i in 0..n {
            let f = i as f32;
            b.push(
                &[f, -f],
                &[f * 0.5],
                f,
                &[f + 1.0, -f - 1.0],
                i.is_multiple_of(3),
            );
        }
        b
    }

    #[test]
    fn wraps_and_keeps_the_newest() {
        let b = filled(5, 12);
        assert_eq!(b.len(), 5);
        let mut rewards: Vec<f32> = (0..5).map(|i| b.get(i).2).collect();
        rewards.sort_by(f32::total_cmp);
        assert_eq!(rewards, vec![7.0, 8.0, 9.0, 10.0, 11.0]);
    }

    #[test]
    fn samples_are_consistent_transitions() {
        let b = filled(100, 40);
        let mut batch = Batch::new(256, 2, 1);
        let mut r = rng::stream(3, "replay");
        b.sample_into(&mut r, &mut batch);
        let mut seen = std::collections::HashSet::new();
        for j in 0..batch.size {
            let f = batch.rewards[j];
            assert_eq!(batch.states[2 * j], f);
            assert_eq!(batch.states[2 * j + 1], -f);
            assert_eq!(batch.actions[j], f * 0.5);
            assert_eq!(batch.next_states[2 * j], f + 1.0);
            let i = f as usize;
            assert_eq!(
                batch.terminals[j],
                if i.is_multiple_of(3) { 1.0 } else { 0.0 }
            );
            assert!(i < 40);
            seen.insert(i);
        }
        // 256 uniform draws from 40 items miss any given item with prob (39/40)^256 ~ 2e-3;
        // requiring at least 35 distinct is a loose but failing-capable check.
        assert!(seen.len() >= 35, "only {} distinct", seen.len());
    }

    #[test]
    fn sampling_is_roughly_uniform() {
        let b = filled(10, 10);
        let mut batch = Batch::new(1000, 2, 1);
        let mut r = rng::stream(5, "replay");
        let mut counts = [0usize; 10];
        for _ in 0..20 {
            b.sample_into(&mut r, &mut batch);
            for &x in &batch.rewards {
                counts[x as usize] += 1;
            }
        }
        // 20000 draws, expected 2000 each, sd ~ 42: 6 sd band.
        for c in counts {
            assert!((1750..2250).contains(&c), "counts {counts:?}");
        }
    }
}
