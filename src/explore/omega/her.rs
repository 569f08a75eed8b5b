//! The goal-conditioned replay of OMEGA's agent with hindsight relabelling (`mrl`'s
//! `OnlineHERBuffer` with `her = 'rfaab_r_f_a_a_b'`): whole trajectories, each
//! transition with its achieved goal (at the next state), behavioural goal (the one
//! pursued) and desired goal (the task's); a sampled transition is paired with a goal
//! drawn from one of five sources in fixed shares:
//!
//! | source | goal |
//! |---|---|
//! | real | the transition's own behavioural goal |
//! | future | an achieved goal later in the same trajectory (`t + round(u * steps left)`) |
//! | desired ("actual" in `mrl`) | the desired goal of a random transition |
//! | achieved | the achieved goal of a random transition |
//! | behavioural | the behavioural goal of a random transition |
//!
//! Rewards are recomputed for the goal ([`GoalView::reward`]) and a reached goal is
//! terminal (`first_visit_succ`). Before `future_warm_up` transitions, every goal is a
//! future one (`mrl`'s `future_warm_up`).

use rand::Rng as _;

use crate::env::goal::GoalView;
use crate::persist::{Decoder, Encoder};
use crate::replay::{Batch, NO_SLOT};
use crate::rng::Rng;

/// The relabelling shares (any non-negative weights; normalised when drawing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shares {
    /// The transition's own behavioural goal.
    pub real: f64,
    /// A later achieved goal of the same trajectory.
    pub future: f64,
    /// A random transition's desired goal.
    pub desired: f64,
    /// A random transition's achieved goal.
    pub achieved: f64,
    /// A random transition's behavioural goal.
    pub behavioural: f64,
}

impl Shares {
    /// `mrl`'s `rfaab_1_4_3_1_1` (real 1, future 4, "actual" = desired 3, achieved 1,
    /// behavioural 1), `protoge_config`'s.
    pub const MRL: Shares = Shares {
        real: 1.0,
        future: 4.0,
        desired: 3.0,
        achieved: 1.0,
        behavioural: 1.0,
    };

    fn weights(&self) -> [f64; 5] {
        [
            self.real,
            self.future,
            self.desired,
            self.achieved,
            self.behavioural,
        ]
    }
}

/// Where a sampled goal came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// [`Shares::real`].
    Real,
    /// [`Shares::future`].
    Future,
    /// [`Shares::desired`].
    Desired,
    /// [`Shares::achieved`].
    Achieved,
    /// [`Shares::behavioural`].
    Behavioural,
}

const SOURCES: [Source; 5] = [
    Source::Real,
    Source::Future,
    Source::Desired,
    Source::Achieved,
    Source::Behavioural,
];

/// Trajectories with their goals, a ring of `capacity` transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalReplay {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    goal_dim: usize,
    len: usize,
    next: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    next_states: Vec<f32>,
    achieved: Vec<f32>,
    behavioural: Vec<f32>,
    desired: Vec<f32>,
    /// Steps left in the transition's trajectory after it.
    left: Vec<u32>,
}

/// One trajectory to add: per step the state, action, next state and the goals.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// `T * obs_dim` states.
    pub states: Vec<f32>,
    /// `T * act_dim` actions.
    pub actions: Vec<f32>,
    /// `T * obs_dim` next states.
    pub next_states: Vec<f32>,
    /// `T * goal_dim` behavioural goals (the goal pursued at each step).
    pub behavioural: Vec<f32>,
    /// `T * goal_dim` desired goals.
    pub desired: Vec<f32>,
}

impl Trajectory {
    /// Empties it for the next episode.
    pub fn clear(&mut self) {
        self.states.clear();
        self.actions.clear();
        self.next_states.clear();
        self.behavioural.clear();
        self.desired.clear();
    }
}

impl GoalReplay {
    /// An empty buffer.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, goal_dim: usize) -> Self {
        assert!(capacity > 0, "capacity must be positive");
        let z = |w: usize| vec![0.0; capacity * w];
        GoalReplay {
            capacity,
            obs_dim,
            act_dim,
            goal_dim,
            len: 0,
            next: 0,
            states: z(obs_dim),
            actions: z(act_dim),
            next_states: z(obs_dim),
            achieved: z(goal_dim),
            behavioural: z(goal_dim),
            desired: z(goal_dim),
            left: vec![0; capacity],
        }
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds a trajectory; the achieved goals are its next states' (`view`).
    pub fn push(&mut self, t: &Trajectory, view: &GoalView) {
        let (o, a, g) = (self.obs_dim, self.act_dim, self.goal_dim);
        let steps = t.actions.len() / a;
        for k in 0..steps {
            let i = self.next;
            self.states[i * o..(i + 1) * o].copy_from_slice(&t.states[k * o..(k + 1) * o]);
            self.actions[i * a..(i + 1) * a].copy_from_slice(&t.actions[k * a..(k + 1) * a]);
            let ns = &t.next_states[k * o..(k + 1) * o];
            self.next_states[i * o..(i + 1) * o].copy_from_slice(ns);
            self.achieved[i * g..(i + 1) * g].copy_from_slice(view.achieved(ns));
            self.behavioural[i * g..(i + 1) * g]
                .copy_from_slice(&t.behavioural[k * g..(k + 1) * g]);
            self.desired[i * g..(i + 1) * g].copy_from_slice(&t.desired[k * g..(k + 1) * g]);
            self.left[i] = (steps - 1 - k) as u32;
            self.next = (i + 1) % self.capacity;
            self.len = (self.len + 1).min(self.capacity);
        }
    }

    /// The achieved goal of stored transition `i`.
    pub fn achieved(&self, i: usize) -> &[f32] {
        &self.achieved[i * self.goal_dim..(i + 1) * self.goal_dim]
    }

    /// The desired goal of stored transition `i`.
    pub fn desired(&self, i: usize) -> &[f32] {
        &self.desired[i * self.goal_dim..(i + 1) * self.goal_dim]
    }

    /// `n` achieved goals of uniformly drawn transitions (with replacement) into `out`.
    pub fn sample_achieved(&self, rng: &mut Rng, n: usize, out: &mut Vec<f32>) {
        out.clear();
        for _ in 0..n {
            let i = rng.gen_range(0..self.len);
            out.extend_from_slice(self.achieved(i));
        }
    }

    /// `n` desired goals of uniformly drawn transitions into `out`.
    pub fn sample_desired(&self, rng: &mut Rng, n: usize, out: &mut Vec<f32>) {
        out.clear();
        for _ in 0..n {
            let i = rng.gen_range(0..self.len);
            out.extend_from_slice(self.desired(i));
        }
    }

    /// Draws a source by the shares (`future_only`: always [`Source::Future`]).
    pub fn draw_source(rng: &mut Rng, shares: &Shares, future_only: bool) -> Source {
        if future_only {
            return Source::Future;
        }
        let w = shares.weights();
        let total: f64 = w.iter().sum();
        let mut u = rng.gen::<f64>() * total;
        for (s, &x) in SOURCES.iter().zip(&w) {
            if u < x {
                return *s;
            }
            u -= x;
        }
        // Rounding at the top end: the last source of non-zero weight.
        SOURCES[w.iter().rposition(|&x| x > 0.0).unwrap_or(1)]
    }

    /// The goal of `source` for transition `i` (its slot, for future goals), and the
    /// slot it came from.
    pub fn goal_of(&self, rng: &mut Rng, source: Source, i: usize) -> (usize, &[f32]) {
        let g = self.goal_dim;
        let (v, j) = match source {
            Source::Real => (&self.behavioural, i),
            Source::Future => {
                let k = (rng.gen::<f64>() * f64::from(self.left[i])).round() as usize;
                (&self.achieved, (i + k) % self.capacity)
            }
            Source::Desired => (&self.desired, rng.gen_range(0..self.len)),
            Source::Achieved => (&self.achieved, rng.gen_range(0..self.len)),
            Source::Behavioural => (&self.behavioural, rng.gen_range(0..self.len)),
        };
        (j, &v[j * g..(j + 1) * g])
    }

    /// Fills `batch` (observations `concat(state, goal)`) with relabelled transitions:
    /// rewards from `view`, terminal where the goal is reached.
    pub fn sample_into(
        &self,
        rng: &mut Rng,
        shares: &Shares,
        future_only: bool,
        view: &GoalView,
        batch: &mut Batch,
    ) {
        assert!(self.len > 0, "sampling an empty buffer");
        let (o, a, g) = (self.obs_dim, self.act_dim, self.goal_dim);
        let w = o + g;
        assert_eq!((batch.obs_dim, batch.act_dim), (w, a), "batch shape");
        let mut goal = vec![0.0f32; g];
        for j in 0..batch.size {
            let i = rng.gen_range(0..self.len);
            let source = Self::draw_source(rng, shares, future_only);
            goal.copy_from_slice(self.goal_of(rng, source, i).1);
            let s = &self.states[i * o..(i + 1) * o];
            let ns = &self.next_states[i * o..(i + 1) * o];
            batch.states[j * w..j * w + o].copy_from_slice(s);
            batch.states[j * w + o..(j + 1) * w].copy_from_slice(&goal);
            batch.next_states[j * w..j * w + o].copy_from_slice(ns);
            batch.next_states[j * w + o..(j + 1) * w].copy_from_slice(&goal);
            batch.actions[j * a..(j + 1) * a].copy_from_slice(&self.actions[i * a..(i + 1) * a]);
            let r = view.reward(self.achieved(i), &goal);
            batch.rewards[j] = r;
            batch.terminals[j] = if r == 0.0 { 1.0 } else { 0.0 };
            batch.slots[j] = NO_SLOT;
        }
    }

    /// Writes the stored transitions.
    pub fn save_state(&self, e: &mut Encoder) {
        e.usize(self.len);
        e.usize(self.next);
        let n = self.len;
        let (o, a, g) = (self.obs_dim, self.act_dim, self.goal_dim);
        e.f32s(&self.states[..n * o]);
        e.f32s(&self.actions[..n * a]);
        e.f32s(&self.next_states[..n * o]);
        e.f32s(&self.achieved[..n * g]);
        e.f32s(&self.behavioural[..n * g]);
        e.f32s(&self.desired[..n * g]);
        let left: Vec<f32> = self.left[..n].iter().map(|&x| x as f32).collect();
        e.f32s(&left);
    }

    /// Restores what [`GoalReplay::save_state`] wrote, into a buffer of the same shape.
    pub fn load_state(&mut self, d: &mut Decoder<'_>) -> std::io::Result<()> {
        let (len, next) = (d.usize()?, d.usize()?);
        if len > self.capacity || next >= self.capacity.max(1) {
            return Err(crate::persist::invalid(
                "the goal replay does not fit its capacity",
            ));
        }
        let (o, a, g) = (self.obs_dim, self.act_dim, self.goal_dim);
        let mut put = |v: &mut Vec<f32>, w: usize, what: &str| -> std::io::Result<()> {
            let x = d.f32s_of(what, len * w)?;
            v[..len * w].copy_from_slice(&x);
            Ok(())
        };
        put(&mut self.states, o, "states")?;
        put(&mut self.actions, a, "actions")?;
        put(&mut self.next_states, o, "next states")?;
        put(&mut self.achieved, g, "achieved goals")?;
        put(&mut self.behavioural, g, "behavioural goals")?;
        put(&mut self.desired, g, "desired goals")?;
        let left = d.f32s_of("steps left", len)?;
        for (l, x) in self.left.iter_mut().zip(left) {
            *l = x as u32;
        }
        (self.len, self.next) = (len, next);
        Ok(())
    }
}
