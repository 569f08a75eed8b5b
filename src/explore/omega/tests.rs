//! MEGA's and OMEGA's pieces on their own: the KDE against scikit-learn, the goal
//! choice on hand cases, the cutoff, alpha on synthetic densities, relabelling shares
//! and future goals.

use super::her::{GoalReplay, Shares, Source, Trajectory};
use super::kde::Kde;
use super::*;
use crate::env::goal::GoalView;

#[derive(serde::Deserialize)]
struct Case {
    name: String,
    dim: usize,
    bandwidth: f64,
    standardise: bool,
    samples: Vec<f64>,
    queries: Vec<f64>,
    log_density: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct Fixtures {
    cases: Vec<Case>,
}

#[test]
fn kde_log_densities_match_scikit_learn() {
    let text = include_str!("../../../tests/fixtures/kde/cases.json");
    let f: Fixtures = serde_json::from_str(text).unwrap();
    assert_eq!(f.cases.len(), 3);
    for c in &f.cases {
        let s: Vec<f32> = c.samples.iter().map(|&x| x as f32).collect();
        let q: Vec<f32> = c.queries.iter().map(|&x| x as f32).collect();
        let kde = Kde::fit(&s, c.dim, c.bandwidth, c.standardise).unwrap();
        let mut got = vec![0.0; c.log_density.len()];
        kde.log_density(&q, &mut got);
        for (i, (g, w)) in got.iter().zip(&c.log_density).enumerate() {
            assert!(
                (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                "{}: query {i}: {g} vs scikit-learn {w}",
                c.name
            );
        }
    }
}

#[test]
fn kde_of_one_point_is_the_gaussian() {
    let kde = super::kde::fit_standardised(vec![0.0, 0.0], 2, 0.1).unwrap();
    // log N(0; 0, 0.01 I) in 2-D = -log(2 pi 0.01).
    let want = -(2.0 * std::f64::consts::PI * 0.01).ln();
    assert!((kde.log_density_standardised(&[0.0, 0.0]) - want).abs() < 1e-12);
    assert!(Kde::fit(&[], 2, 0.1, true).is_none());
}

#[test]
fn choice_takes_the_least_dense_goal_above_the_cutoff() {
    let q = [-1.0f32, -5.0, -2.0, -0.5];
    let logp = [0.0, -9.0, -3.0, -1.0];
    // Index 1 is the rarest but below the cutoff -3: index 2 is chosen.
    assert_eq!(choose(&q, &logp, -3.0), Some(2));
    // A cutoff low enough qualifies it.
    assert_eq!(choose(&q, &logp, -6.0), Some(1));
}

#[test]
fn choice_when_every_goal_is_below_the_cutoff_takes_the_largest_value() {
    let q = [-10.0f32, -4.0, -7.0, -4.0];
    let logp = [-9.0, 0.0, -1.0, -2.0];
    // All below -3: the largest Q (-4), the first of the tie (index 1).
    assert_eq!(choose(&q, &logp, -3.0), Some(1));
    assert_eq!(choose(&[], &[], -3.0), None);
}

#[test]
fn choice_ties_in_density_go_to_the_first() {
    let q = [-1.0f32, -1.0, -1.0];
    let logp = [-2.0, -5.0, -5.0];
    assert_eq!(choose(&q, &logp, -3.0), Some(1));
    // A goal exactly at the cutoff qualifies (mrl disqualifies only q < cutoff).
    assert_eq!(choose(&[-3.0f32, -2.0], &[-9.0, 0.0], -3.0), Some(0));
}

#[test]
fn alpha_on_synthetic_densities() {
    // Desired goals as likely under p_ag as under p_dg: alpha = 1 / max(b, 1) = 1.
    assert_eq!(alpha(-3.0, -1.0, -1.0), 1.0);
    // Desired goals 10 nats rarer among achieved goals: 1 / (10 - 3) = 1/7.
    assert!((alpha(-3.0, 2.0, -8.0) - 1.0 / 7.0).abs() < 1e-15);
    // The KL-like gap below 1 - b keeps alpha at 1.
    assert_eq!(alpha(-3.0, 0.0, -3.5), 1.0);
    // With actual KDEs: achieved goals around the origin, the desired goal far away.
    let ag: Vec<f32> = (0..200)
        .flat_map(|i| [(i % 20) as f32 * 0.01, (i / 20) as f32 * 0.01])
        .collect();
    let ag_kde = Kde::fit(&ag, 2, 0.1, true).unwrap();
    let dg = [0.5f32, 0.5];
    let z = ag_kde.standardise(&dg);
    let dg_kde = super::kde::fit_standardised(z.clone(), 2, 0.1).unwrap();
    let a = alpha(
        -3.0,
        dg_kde.log_density_standardised(&z),
        ag_kde.log_density_standardised(&z),
    );
    assert!(
        a < 0.01,
        "a desired goal never reached is almost never kept: {a}"
    );
    let near = ag_kde.standardise(&[0.1, 0.05]);
    let dg_near = super::kde::fit_standardised(near.clone(), 2, 0.1).unwrap();
    let b = alpha(
        -3.0,
        dg_near.log_density_standardised(&near),
        ag_kde.log_density_standardised(&near),
    );
    assert!(b > a, "{b} > {a}");
}

fn cfg() -> OmegaConfig {
    OmegaConfig::mrl(true, 0.98, 50)
}

#[test]
fn cutoff_bounds_and_adaptation() {
    let c = cfg();
    // -(1 - 0.98^40) / 0.02
    let low = -(1.0 - 0.98f64.powf(40.0)) / 0.02;
    assert!((c.lowest_cutoff() - low).abs() < 1e-12);
    let mut k = Cutoff::new(&c);
    assert_eq!(k.value, -3.0);
    // Nine successes are not yet ten episodes.
    for _ in 0..9 {
        k.record(true);
    }
    k.adapt(-20.0);
    assert_eq!(k.value, -3.0);
    k.record(true);
    // Ten successes: the floor falls to the least value seen, the cutoff by one.
    k.adapt(-20.0);
    assert_eq!((k.value, k.min), (-4.0, -20.0));
    // The history was forgotten: no move until ten more.
    k.adapt(-20.0);
    assert_eq!(k.value, -4.0);
    for _ in 0..10 {
        k.record(false);
    }
    k.adapt(-20.0);
    assert_eq!(
        k.value, -3.0,
        "failures raise it, at most to the initial -3"
    );
    for _ in 0..10 {
        k.record(false);
    }
    k.adapt(-20.0);
    assert_eq!(k.value, -3.0);
    // A mixed history (0.5) leaves it.
    for i in 0..10 {
        k.record(i % 2 == 0);
    }
    k.adapt(-20.0);
    assert_eq!(k.value, -3.0);
    // The floor never goes below the lowest cutoff.
    k.adapt(-1e9);
    assert!(k.min >= low);
}

fn view() -> GoalView {
    GoalView::of(crate::env::Task::PointMaze).unwrap()
}

/// A replay of `episodes` trajectories of `steps` steps, goal and state coordinates
/// encoding (episode, step) so that each goal names where it came from.
fn replay(episodes: usize, steps: usize) -> GoalReplay {
    let v = view();
    let mut r = GoalReplay::new(10_000, 2, 2, 2);
    for e in 0..episodes {
        let mut t = Trajectory::default();
        for k in 0..steps {
            t.states.extend([e as f32, k as f32]);
            t.actions.extend([0.0, 0.0]);
            t.next_states.extend([e as f32, k as f32 + 0.5]);
            t.behavioural.extend([100.0 + e as f32, 0.0]);
            t.desired.extend([9.0, 9.0]);
        }
        r.push(&t, &v);
    }
    r
}

#[test]
fn relabelling_shares_hold_within_three_standard_errors() {
    let mut rng = crate::rng::stream(5, "shares");
    let n = 100_000;
    let mut counts = [0usize; 5];
    for _ in 0..n {
        let s = GoalReplay::draw_source(&mut rng, &Shares::MRL, false);
        let i = [
            Source::Real,
            Source::Future,
            Source::Desired,
            Source::Achieved,
            Source::Behavioural,
        ]
        .iter()
        .position(|&x| x == s)
        .unwrap();
        counts[i] += 1;
    }
    for (c, p) in counts.iter().zip([0.1, 0.4, 0.3, 0.1, 0.1]) {
        let se = (p * (1.0 - p) / n as f64).sqrt();
        let got = *c as f64 / n as f64;
        assert!((got - p).abs() <= 3.0 * se, "share {got} vs {p} (se {se})");
    }
    assert_eq!(
        GoalReplay::draw_source(&mut rng, &Shares::MRL, true),
        Source::Future
    );
}

#[test]
fn future_goals_come_from_later_in_the_same_trajectory() {
    let r = replay(30, 7);
    let mut rng = crate::rng::stream(6, "future");
    for _ in 0..5_000 {
        let i = rand::Rng::gen_range(&mut rng, 0..r.len());
        let (e, k) = (i / 7, i % 7);
        let (_, g) = r.goal_of(&mut rng, Source::Future, i);
        // Achieved goal of (episode, step) is (episode, step + 0.5).
        assert_eq!(g[0], e as f32, "same trajectory");
        assert!(
            g[1] >= k as f32 + 0.5 && g[1] <= 6.5,
            "later in it: {g:?} at step {k}"
        );
        let (_, real) = r.goal_of(&mut rng, Source::Real, i);
        assert_eq!(real, [100.0 + e as f32, 0.0]);
    }
}

#[test]
fn relabelled_batches_reward_reached_goals_and_end_there() {
    let r = replay(5, 4);
    let mut rng = crate::rng::stream(7, "batch");
    let mut b = crate::replay::Batch::new(500, 4, 2);
    r.sample_into(&mut rng, &Shares::MRL, true, &view(), &mut b);
    let mut reached = 0;
    for j in 0..500 {
        let (ns, g) = (
            &b.next_states[j * 4..j * 4 + 2],
            &b.states[j * 4 + 2..j * 4 + 4],
        );
        assert_eq!(
            &b.next_states[j * 4 + 2..j * 4 + 4],
            g,
            "the same goal in s and s'"
        );
        let hit = ns == g;
        assert_eq!(b.rewards[j], if hit { 0.0 } else { -1.0 });
        assert_eq!(b.terminals[j], if hit { 1.0 } else { 0.0 });
        reached += usize::from(hit);
    }
    // The future goal is the transition's own achieved goal in about 1/4 to 1/2 of
    // the draws (rounding favours the ends).
    assert!(reached > 50 && reached < 350, "{reached}");
}

#[test]
fn goal_choice_and_go_explore_through_an_episode() {
    let r = replay(20, 5);
    let mut o = Omega::new(OmegaConfig::mrl(false, 0.98, 50), view(), 1);
    // Values from a critic that likes goals near x = 3: MEGA takes the rarest above
    // the cutoff, never the desired goal (MEGA replaces it).
    let mut q = |rows: &[f32], n: usize, out: &mut [f32]| {
        for j in 0..n {
            out[j] = -(rows[j * 4 + 2] - 3.0).abs();
        }
        true
    };
    let g = o.begin_episode(&[0.0, 0.0], &r, &mut q).to_vec();
    assert!((g[0] - 3.0).abs() <= 3.0, "{g:?} passes the cutoff -3");
    assert_ne!(g, vec![9.0, 9.0]);
    assert_eq!(o.random_action_probability(), 0.1);
    o.observe_step(&g, false, false);
    o.observe_step(&g, false, false);
    o.observe_step(&[50.0, 50.0], false, false);
    assert!((o.random_action_probability() - 0.3).abs() < 1e-12);
    // The last step is not counted (mrl's `not over`).
    o.observe_step(&g, true, false);
    assert!((o.random_action_probability() - 0.3).abs() < 1e-12);
    o.end_episode();
    assert_eq!(o.stats()[2], 1.0);
    // Saved and restored, the next choice is the same.
    let mut e = crate::persist::Encoder::new();
    o.save_state(&mut e);
    let bytes = e.into_bytes();
    let mut p = Omega::new(OmegaConfig::mrl(false, 0.98, 50), view(), 99);
    p.load_state(&mut crate::persist::Decoder::new(&bytes, "test"))
        .unwrap();
    let a = o.begin_episode(&[0.0, 0.0], &r, &mut q).to_vec();
    let b = p.begin_episode(&[0.0, 0.0], &r, &mut q).to_vec();
    assert_eq!(a, b);
    assert_eq!(o.random_action_probability(), 0.1, "go-explore resets");
    // Reached only at the time limit: no success (as mrl); reached where the task
    // ends the episode (its goal): a success, without go-explore noise.
    let g = o.begin_episode(&[0.0, 0.0], &r, &mut q).to_vec();
    o.observe_step(&[50.0, 50.0], false, false);
    o.observe_step(&g, true, false);
    o.end_episode();
    assert_eq!(o.stats()[2], 0.0, "reached at the time limit");
    let g = o.begin_episode(&[0.0, 0.0], &r, &mut q).to_vec();
    o.observe_step(&g, true, true);
    assert_eq!(o.random_action_probability(), 0.1);
    o.end_episode();
    assert_eq!(o.stats()[2], 1.0, "reached at the task's end");
    // An empty replay keeps the desired goal.
    let mut fresh = Omega::new(cfg(), view(), 2);
    let empty = GoalReplay::new(10, 2, 2, 2);
    assert_eq!(
        fresh.begin_episode(&[0.0, 0.0], &empty, &mut q),
        &[9.0, 9.0]
    );
}
