//! Unit tests of the RBFDQN agent: targets, loss and gradients against an f64
//! reference of the whole update (with every explorer hook), acting and greedy values
//! against brute force, determinism, Polyak averaging of both targets, learning a
//! constant reward, checkpoints and configuration validation; DOIE wired in (targets
//! far from and at observed state-actions, the candidates each phase sees, clipped
//! acting with ties) and each learning rate's first RMSprop step on its own network.

use super::*;
use crate::explore::none::NoExplorer;
use crate::nn::gradcheck::{assert_close, numeric_grad};
use crate::nn::reference::RefMlp;
use crate::nn::Activation;
use rand::Rng as _;

fn tiny(seed: u64) -> RbfdqnConfig {
    RbfdqnConfig {
        obs_dim: 2,
        act_dim: 2,
        action_bound: vec![1.0, 2.0],
        hidden: 6,
        value_layers: 2,
        centroids: 3,
        temperature: 1.3,
        lr_value: 1e-3,
        lr_location: 1e-4,
        dropout: 0.4,
        tau: 0.1,
        gamma: 0.9,
        reward_clip: 1.0,
        batch_size: 5,
        seed,
    }
}

fn random_batch(seed: u64, n: usize, s: usize, d: usize) -> Batch {
    let mut rng = crate::rng::stream(seed, "batch");
    let mut b = Batch::new(n, s, d);
    for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *x = rng.gen_range(-1.0..1.0);
    }
    for x in &mut b.actions {
        *x = rng.gen_range(-1.0..1.0);
    }
    for (j, r) in b.rewards.iter_mut().enumerate() {
        *r = rng.gen_range(-2.0..2.0);
        b.terminals[j] = if j.is_multiple_of(3) { 1.0 } else { 0.0 };
    }
    b
}

use crate::nn::rbf::reference::q_ref as softmax_q;

struct Nets<'a> {
    cfg: &'a RbfdqnConfig,
    vp: Vec<f64>,
    lp: Vec<f64>,
}

impl Nets<'_> {
    fn sizes(&self) -> (Vec<usize>, Vec<usize>) {
        let c = self.cfg;
        let mut v = vec![c.obs_dim];
        v.extend(std::iter::repeat_n(c.hidden, c.value_layers));
        v.push(c.centroids);
        (v, vec![c.obs_dim, c.hidden, c.centroids * c.act_dim])
    }
    /// (centroids n*k*d, values n*k)
    fn heads(&self, x: &[f64], n: usize, mask: Option<&[f32]>) -> (Vec<f64>, Vec<f64>) {
        let (vs, ls) = self.sizes();
        let value = RefMlp {
            sizes: &vs,
            hidden: Activation::Relu,
            output: Activation::Identity,
        };
        let loc = RefMlp {
            sizes: &ls,
            hidden: Activation::Relu,
            output: Activation::Tanh,
        };
        let v = value.forward(&self.vp, x, n, None);
        let mut c = loc.forward(&self.lp, x, n, mask);
        let d = self.cfg.act_dim;
        for (i, ci) in c.iter_mut().enumerate() {
            *ci *= f64::from(self.cfg.action_bound[i % d]);
        }
        (c, v)
    }
    /// Q at every centroid, n*k.
    fn centroid_q(&self, x: &[f64], n: usize, bias: f64) -> Vec<f64> {
        let (k, d) = (self.cfg.centroids, self.cfg.act_dim);
        let beta = f64::from(self.cfg.temperature);
        let (c, v) = self.heads(x, n, None);
        let mut q = vec![0.0; n * k];
        for j in 0..n {
            let cj = &c[j * k * d..(j + 1) * k * d];
            for i in 0..k {
                q[j * k + i] = softmax_q(
                    0.0, // the plain norm at the centroids
                    beta,
                    cj,
                    &v[j * k..(j + 1) * k],
                    bias,
                    &cj[i * d..(i + 1) * d],
                    k,
                    d,
                );
            }
        }
        q
    }
    fn loss(&self, b: &Batch, y: &[f64], bias: f64, mask: &[f32]) -> f64 {
        let (n, k, d) = (b.size, self.cfg.centroids, self.cfg.act_dim);
        let beta = f64::from(self.cfg.temperature);
        let x = f64s(&b.states);
        let (c, v) = self.heads(&x, n, Some(mask));
        let a = f64s(&b.actions);
        (0..n)
            .map(|j| {
                let q = softmax_q(
                    1e-5, // the smoothed norm of the training loss
                    beta,
                    &c[j * k * d..(j + 1) * k * d],
                    &v[j * k..(j + 1) * k],
                    bias,
                    &a[j * d..(j + 1) * d],
                    k,
                    d,
                );
                (q - y[j]).powi(2)
            })
            .sum::<f64>()
            / n as f64
    }
}

fn f64s(x: &[f32]) -> Vec<f64> {
    x.iter().map(|&v| f64::from(v)).collect()
}

/// Exercises every hook with known effects.
#[derive(Default)]
struct HookExplorer {
    trained: usize,
    boot_calls: usize,
}

impl Explorer for HookExplorer {
    fn name(&self) -> &str {
        "hooks"
    }
    fn value_bias(&self) -> f32 {
        0.5
    }
    fn shape_rewards(&mut self, _b: &Batch, r: &mut [f32]) {
        for x in r {
            *x += 0.1;
        }
    }
    fn bootstrap_bonus(&mut self, _b: &Batch, bonus: &mut [f32]) -> bool {
        for (j, x) in bonus.iter_mut().enumerate() {
            *x = 0.2 * j as f32;
        }
        true
    }
    fn is_optimistic(&self, p: Phase) -> bool {
        p == Phase::Bootstrap
    }
    fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        assert_eq!(p, Phase::Bootstrap);
        assert_eq!(q.len(), c.n * c.k);
        assert_eq!(c.actions.len(), c.n * c.k * c.act_dim);
        self.boot_calls += 1;
        // Optimism that depends on the candidate action (first coordinate).
        for (i, x) in q.iter_mut().enumerate() {
            *x += c.actions[i * c.act_dim];
        }
    }
    fn train(&mut self, _b: &Batch) {
        self.trained += 1;
    }
}

#[test]
fn targets_and_loss_gradient_match_f64_reference() {
    let mut cfg = tiny(11);
    cfg.tau = 0.0;
    let mut agent = Rbfdqn::new(cfg.clone());
    // Make the target nets differ from the online ones.
    let mut rng = crate::rng::stream(5, "perturb");
    for x in agent
        .target
        .value
        .iter_mut()
        .chain(agent.target.loc.iter_mut())
    {
        *x += rng.gen_range(-0.05..0.05);
    }
    // The online parameters the update differentiates at (its step moves them).
    let online = agent.online.clone();
    let batch = random_batch(1, 5, 2, 2);
    let mut ex = HookExplorer::default();
    let stats = agent.update(&batch, &mut ex);
    assert!(agent.online != online);
    assert_eq!((ex.trained, ex.boot_calls), (1, 1));
    // Reference targets.
    let tnets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.target.value),
        lp: f64s(&agent.target.loc),
    };
    let qn = tnets.centroid_q(&f64s(&batch.next_states), 5, 0.5);
    let (k, d) = (cfg.centroids, cfg.act_dim);
    let (tc, _) = tnets.heads(&f64s(&batch.next_states), 5, None);
    let mut y = vec![0.0; 5];
    for j in 0..5 {
        let m = (0..k)
            .map(|i| qn[j * k + i] + tc[(j * k + i) * d])
            .fold(f64::MIN, f64::max);
        let r = f64::from(batch.rewards[j]).clamp(-1.0, 1.0) + 0.1;
        y[j] = r + 0.9 * (1.0 - f64::from(batch.terminals[j])) * (m + 0.2 * j as f64);
        assert!(
            (f64::from(agent.twork.y[j]) - y[j]).abs() < 1e-5,
            "target {j}"
        );
    }
    // Loss and gradients w.r.t. both networks at the online parameters before the step.
    let mask = agent.work.loc.mask(0)[..5 * cfg.hidden].to_vec();
    assert!(mask.contains(&0.0));
    let nets = Nets {
        cfg: &cfg,
        vp: f64s(&online.value),
        lp: f64s(&online.loc),
    };
    let l = nets.loss(&batch, &y, 0.5, &mask);
    assert!(
        (stats.loss - l).abs() < 1e-5 * l.max(1.0),
        "{} vs {l}",
        stats.loss
    );
    let gv = numeric_grad(&nets.vp, 1e-6, |p| {
        Nets {
            cfg: &cfg,
            vp: p.to_vec(),
            lp: nets.lp.clone(),
        }
        .loss(&batch, &y, 0.5, &mask)
    });
    assert_close(&agent.grad.value, &gv, 1e-3, 1e-6).unwrap();
    let gl = numeric_grad(&nets.lp, 1e-6, |p| {
        Nets {
            cfg: &cfg,
            vp: nets.vp.clone(),
            lp: p.to_vec(),
        }
        .loss(&batch, &y, 0.5, &mask)
    });
    assert_close(&agent.grad.loc, &gl, 1e-3, 1e-6).unwrap();
    assert!(agent.grad.loc.iter().any(|&g| g != 0.0));
}

#[test]
fn act_and_greedy_values_pick_the_brute_force_best_centroid() {
    let cfg = tiny(3);
    let mut agent = Rbfdqn::new(cfg.clone());
    let nets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.online.value),
        lp: f64s(&agent.online.loc),
    };
    let mut rng = crate::rng::stream(8, "states");
    let n = 12; // more than the batch size: greedy_values chunks
    let states: Vec<f32> = (0..n * 2).map(|_| rng.gen_range(-2.0..2.0)).collect();
    let q = nets.centroid_q(&f64s(&states), n, 0.0);
    let (c, _) = nets.heads(&f64s(&states), n, None);
    let (k, d) = (cfg.centroids, cfg.act_dim);
    let mut gv = vec![0.0f32; n];
    agent.greedy_values(&states, n, &mut gv);
    for j in 0..n {
        let (mut bi, mut bv) = (0, f64::MIN);
        for i in 0..k {
            if q[j * k + i] > bv {
                (bi, bv) = (i, q[j * k + i]);
            }
        }
        let mut a = [0.0f32; 2];
        agent.act(
            &states[j * 2..j * 2 + 2],
            &mut NoExplorer,
            Phase::Evaluate,
            &mut a,
        );
        for t in 0..d {
            assert!((f64::from(a[t]) - c[(j * k + bi) * d + t]).abs() < 1e-5);
            assert!(a[t].abs() <= cfg.action_bound[t]);
        }
        assert!((f64::from(gv[j]) - bv).abs() < 1e-5);
    }
}

/// Forces a chosen centroid in the act phase.
struct PickLast;
impl Explorer for PickLast {
    fn name(&self) -> &str {
        "pick-last"
    }
    fn is_optimistic(&self, p: Phase) -> bool {
        p == Phase::Act
    }
    fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        assert_eq!((p, c.n, c.states.len()), (Phase::Act, 1, 2));
        for (i, x) in q.iter_mut().enumerate() {
            *x = if i + 1 == c.k { 1.0 } else { 0.0 };
        }
    }
}

#[test]
fn act_uses_optimistic_values() {
    let cfg = tiny(4);
    let mut agent = Rbfdqn::new(cfg.clone());
    let nets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.online.value),
        lp: f64s(&agent.online.loc),
    };
    let s = [0.3f32, -0.7];
    let (c, _) = nets.heads(&f64s(&s), 1, None);
    let mut a = [0.0f32; 2];
    agent.act(&s, &mut PickLast, Phase::Act, &mut a);
    let last = cfg.centroids - 1;
    for t in 0..2 {
        assert!((f64::from(a[t]) - c[last * 2 + t]).abs() < 1e-5);
    }
}

#[test]
fn same_seed_gives_bit_identical_parameters() {
    let run = |seed: u64| {
        let mut a = Rbfdqn::new(tiny(seed));
        for i in 0..4 {
            a.update(&random_batch(i, 5, 2, 2), &mut NoExplorer);
        }
        (
            a.online.value.clone(),
            a.online.loc.clone(),
            a.target.value.clone(),
            a.target.loc.clone(),
        )
    };
    let (x, y) = (run(7), run(7));
    assert!(x == y);
    let z = run(8);
    assert!(x.0 != z.0);
}

#[test]
fn polyak_targets_track_online_parameters() {
    let mut a = Rbfdqn::new(tiny(2));
    assert_eq!(a.target.value, a.online.value);
    let before_t = a.target.value.clone();
    a.update(&random_batch(3, 5, 2, 2), &mut NoExplorer);
    for ((t, p), b) in a.target.value.iter().zip(&a.online.value).zip(&before_t) {
        let want = 0.1 * p + 0.9 * b;
        assert!((t - want).abs() < 1e-6);
    }
}

#[test]
fn learns_a_constant_terminal_reward() {
    let mut cfg = tiny(5);
    cfg.hidden = 32;
    cfg.batch_size = 32;
    cfg.lr_value = 1e-3;
    let mut a = Rbfdqn::new(cfg);
    let mut b = random_batch(9, 32, 2, 2);
    b.rewards.fill(0.7);
    b.terminals.fill(1.0);
    let first = a.update(&b, &mut NoExplorer);
    let mut last = first;
    for _ in 0..400 {
        last = a.update(&b, &mut NoExplorer);
    }
    assert!(first.loss > 0.01, "initial loss {}", first.loss);
    assert!(last.loss < 1e-3, "final loss {}", last.loss);
    assert!((last.mean_q - 0.7).abs() < 0.03, "mean Q {}", last.mean_q);
}

#[test]
fn save_load_round_trip_continues_identically() {
    let mut a = Rbfdqn::new(tiny(6));
    let b = random_batch(2, 5, 2, 2);
    a.update(&b, &mut NoExplorer);
    a.update(&b, &mut NoExplorer);
    let mut buf = Vec::new();
    a.save(&mut buf).unwrap();
    let mut c = Rbfdqn::new(tiny(99));
    c.load(&mut buf.as_slice()).unwrap();
    assert_eq!(c.updates(), 2);
    for _ in 0..2 {
        let sa = a.update(&b, &mut NoExplorer);
        let sc = c.update(&b, &mut NoExplorer);
        assert_eq!(sa, sc);
    }
    assert!(a.online.value == c.online.value && a.online.loc == c.online.loc);
    assert!(a.target.value == c.target.value && a.target.loc == c.target.loc);
    assert!(a.value_opt == c.value_opt && a.loc_opt == c.loc_opt);
}

#[test]
fn load_rejects_mismatched_or_broken_files() {
    let a = Rbfdqn::new(tiny(6));
    let mut buf = Vec::new();
    a.save(&mut buf).unwrap();
    let mut other = tiny(6);
    other.centroids = 4;
    let mut c = Rbfdqn::new(other);
    let e = c.load(&mut buf.as_slice()).unwrap_err();
    assert_eq!(e.kind(), io::ErrorKind::InvalidData);
    assert!(e.to_string().contains("centroids"), "{e}");
    let mut d = Rbfdqn::new(tiny(6));
    let e = d.load(&mut &buf[..buf.len() - 3]).unwrap_err();
    assert_eq!(e.kind(), io::ErrorKind::InvalidData);
    assert!(e.to_string().contains("truncated"), "{e}");
    let mut bad = buf.clone();
    bad[0] = b'X';
    let e = d.load(&mut bad.as_slice()).unwrap_err();
    assert_eq!(e.kind(), io::ErrorKind::InvalidData);
    // A failed load leaves the agent untouched.
    assert_eq!(d.online.value, Rbfdqn::new(tiny(6)).online.value);
}

#[test]
fn invalid_config_is_rejected_with_the_field_name() {
    let mut c = tiny(1);
    c.action_bound = vec![1.0];
    let e = Rbfdqn::try_new(c).unwrap_err();
    assert_eq!(e.field, "action_bound");
    let mut c = tiny(1);
    c.dropout = 1.0;
    assert_eq!(Rbfdqn::try_new(c).unwrap_err().field, "dropout");
    // Temperature and learning rates: finite and > 0, as the settings schema.
    for (field, value) in [
        ("temperature", 0.0),
        ("temperature", f32::INFINITY),
        ("temperature", f32::NAN),
        ("lr_value", 0.0),
        ("lr_value", f32::INFINITY),
        ("lr_location", 0.0),
        ("lr_location", -1e-4),
    ] {
        let mut c = tiny(1);
        match field {
            "temperature" => c.temperature = value,
            "lr_value" => c.lr_value = value,
            _ => c.lr_location = value,
        }
        let e = Rbfdqn::try_new(c).unwrap_err();
        assert_eq!(e.field, field, "{value}");
        assert!(e.to_string().contains("finite and > 0"), "{e}");
    }
    // Reward clip: > 0, and may be infinite (no clipping).
    let mut c = tiny(1);
    c.reward_clip = 0.0;
    assert_eq!(Rbfdqn::try_new(c).unwrap_err().field, "reward_clip");
    let mut c = tiny(1);
    c.reward_clip = f32::INFINITY;
    assert!(c.validate().is_ok());
}

// ---------------------------------------------------------------------------------
// DOIE wired into RBFDQN, the per-group learning rates, Polyak averaging of both
// targets.

use crate::explore::doie::DoieExplorer;
use crate::explore::knownness::DoieConfig;
use crate::explore::q_max::ConstantQMax;
use crate::replay::Episode;

/// Moves every target parameter by up to 0.05 so target and online networks differ
/// (a test that confuses them then fails).
fn perturb_target(agent: &mut Rbfdqn, seed: u64) {
    let mut rng = crate::rng::stream(seed, "perturb");
    for x in agent
        .target
        .value
        .iter_mut()
        .chain(agent.target.loc.iter_mut())
    {
        *x += rng.gen_range(-0.05..0.05);
    }
}

/// The real DOIE explorer for the 2-D tiny task with exact knownness (epsilon 0, no
/// warm-up) and a tiny lengthscale: a candidate equal (to f32 rounding) to an observed
/// state-action has knownness 1, one farther than ~1 has knownness below 1e-4.
fn exact_doie(q_max: f32, clip: bool) -> DoieExplorer {
    let cfg = DoieConfig {
        d0: 1e-2,
        epsilon: 0.0,
        min_points: 0,
        clip_targets: clip,
        ..DoieConfig::default()
    };
    DoieExplorer::new(&cfg, 2, 2, Box::new(ConstantQMax(q_max))).unwrap()
}

/// An episode holding `(s_j, c_ji)` for every state `s_j` of `states` and each of its
/// centroids `c_ji` (`centroids`: `n * k * d`, f64 from the reference).
fn centroid_episode(states: &[f32], centroids: &[f64], k: usize) -> Episode {
    let mut ep = Episode::new(2, 2);
    for (j, s) in states.chunks_exact(2).enumerate() {
        for i in 0..k {
            let row = (j * k + i) * 2;
            let a = [centroids[row] as f32, centroids[row + 1] as f32];
            ep.push(s, &a, 0.0, s, false);
        }
    }
    ep
}

#[test]
fn doie_targets_are_q_max_far_from_data_and_the_clipped_network_value_where_known() {
    let cfg = tiny(21);
    let (k, gamma) = (cfg.centroids, f64::from(cfg.gamma));
    let mut agent = Rbfdqn::new(cfg.clone());
    perturb_target(&mut agent, 6);
    // The target networks (the TD target uses them, not the online ones), in f64.
    let tnets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.target.value),
        lp: f64s(&agent.target.loc),
    };
    // Two next states that DOIE has observed at each of their target centroids.
    let known = [0.2f32, -0.4, -0.6, 0.5];
    let (kc, _) = tnets.heads(&f64s(&known), 2, None);
    let kq = tnets.centroid_q(&f64s(&known), 2, 0.0);
    let max_q: Vec<f64> = (0..2)
        .map(|j| {
            kq[j * k..(j + 1) * k]
                .iter()
                .copied()
                .fold(f64::MIN, f64::max)
        })
        .collect();
    assert!(
        (max_q[0] - max_q[1]).abs() > 0.02,
        "setup: the two known states need distinct max Q, got {max_q:?}"
    );
    // Q_max between the two maxima: at the lower state every Q is below Q_max (the
    // target is the network's own max Q), at the higher one the best Q is clipped to
    // Q_max (without the clip the target would be that larger Q).
    let q_max = ((max_q[0] + max_q[1]) / 2.0) as f32;
    let q_max64 = f64::from(q_max);
    let mut ex = exact_doie(q_max, true);
    ex.observe_episode(&centroid_episode(&known, &kc, k));
    assert_eq!(ex.knownness().cover().len(), 2 * k);

    // Transitions 0 and 1 lead far from every observed state-action (1 is terminal),
    // 2 and 3 to the known states (3's reward 2 is clipped to 1).
    let mut b = random_batch(17, 4, 2, 2);
    b.next_states = vec![
        40.0, -40.0, -35.0, 45.0, known[0], known[1], known[2], known[3],
    ];
    b.rewards = vec![0.3, -0.5, 0.1, 2.0];
    b.terminals = vec![0.0, 1.0, 0.0, 0.0];
    agent.update(&b, &mut ex);

    // Hand-worked targets: r + gamma (1 - t) max_i Q+(s', c_i), with Q+ = Q_max where
    // knownness is 0 and Q+ = min(Q, Q_max) where it is 1.
    let known_value = |j: usize| max_q[j].min(q_max64);
    let want = [
        0.3 + gamma * q_max64,
        -0.5,
        0.1 + gamma * known_value(0),
        1.0 + gamma * known_value(1),
    ];
    for (j, &w) in want.iter().enumerate() {
        let y = f64::from(agent.twork.y[j]);
        assert!((y - w).abs() < 1e-4, "target {j}: {y} vs {w}");
    }
    // The knownness behind them (every candidate's, which the update itself need not
    // compute): ~0 at the far next states, 1 at the observed ones.
    let cands = Candidates {
        n: 4,
        k,
        obs_dim: 2,
        act_dim: 2,
        states: &b.next_states,
        actions: &agent.twork.centroids[..4 * k * 2],
        keys: None,
    };
    let mut q = vec![0.0; 4 * k];
    ex.optimistic_values(Phase::Bootstrap, &cands, &mut q);
    let kn = ex.last_knownness();
    assert_eq!(kn.len(), 4 * k);
    assert!(kn[..2 * k].iter().all(|&v| v < 1e-6), "{kn:?}");
    assert!(kn[2 * k..].iter().all(|&v| v > 1.0 - 1e-6), "{kn:?}");
}

/// Records the candidates of every optimistic-value call, by phase; changes nothing.
#[derive(Default)]
struct CandidateRecorder {
    bootstrap: Vec<(usize, usize, Vec<f32>, Vec<f32>)>,
    act: Vec<(usize, usize, Vec<f32>, Vec<f32>)>,
}

impl Explorer for CandidateRecorder {
    fn name(&self) -> &str {
        "candidate-recorder"
    }
    fn is_optimistic(&self, _p: Phase) -> bool {
        true
    }
    fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        assert_eq!((c.obs_dim, c.act_dim, q.len()), (2, 2, c.n * c.k));
        let rec = (c.n, c.k, c.states.to_vec(), c.actions.to_vec());
        match p {
            Phase::Bootstrap => self.bootstrap.push(rec),
            Phase::Act => self.act.push(rec),
            Phase::Evaluate => panic!("no evaluation in this test"),
        }
    }
}

fn assert_all_close(got: &[f32], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        assert!((f64::from(g) - w).abs() < tol, "{what}[{i}]: {g} vs {w}");
    }
}

#[test]
fn bootstrap_candidates_are_the_next_states_and_act_candidates_the_observation() {
    let cfg = tiny(12);
    let mut agent = Rbfdqn::new(cfg.clone());
    perturb_target(&mut agent, 3);
    let batch = random_batch(4, 5, 2, 2);
    assert!(batch.states != batch.next_states);
    let tnets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.target.value),
        lp: f64s(&agent.target.loc),
    };
    let mut rec = CandidateRecorder::default();
    agent.update(&batch, &mut rec);
    assert_eq!((rec.bootstrap.len(), rec.act.len()), (1, 0));
    let (n, k, states, actions) = &rec.bootstrap[0];
    assert_eq!((*n, *k), (5, cfg.centroids));
    // The next states, not the current ones ...
    assert_eq!(states, &batch.next_states);
    // ... with the target network's centroids there (no dropout).
    let (want, _) = tnets.heads(&f64s(&batch.next_states), 5, None);
    assert_all_close(actions, &want, 1e-5, "bootstrap candidates");
    let (at_states, _) = tnets.heads(&f64s(&batch.states), 5, None);
    assert!(actions
        .iter()
        .zip(&at_states)
        .any(|(&a, &w)| (f64::from(a) - w).abs() > 1e-3));

    // Acting: the observation itself with the online network's centroids (after the
    // update's step).
    let onets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.online.value),
        lp: f64s(&agent.online.loc),
    };
    let obs = [0.3f32, -0.8];
    let mut a = [0.0f32; 2];
    agent.act(&obs, &mut rec, Phase::Act, &mut a);
    assert_eq!((rec.bootstrap.len(), rec.act.len()), (1, 1));
    let (n, k, states, actions) = &rec.act[0];
    assert_eq!((*n, *k), (1, cfg.centroids));
    assert_eq!(states.as_slice(), &obs);
    let (want, _) = onets.heads(&f64s(&obs), 1, None);
    assert_all_close(actions, &want, 1e-5, "act candidates");
}

#[test]
fn doie_act_clips_q_to_q_max_and_breaks_ties_to_the_first_centroid() {
    let mut cfg = tiny(31);
    cfg.centroids = 6;
    let (k, d) = (cfg.centroids, cfg.act_dim);
    let mut agent = Rbfdqn::new(cfg.clone());
    let nets = Nets {
        cfg: &cfg,
        vp: f64s(&agent.online.value),
        lp: f64s(&agent.online.loc),
    };
    // A state whose best centroid comes after its second best (so "ties to the first
    // centroid" and "argmax of the unclipped Q" pick different centroids), with clear
    // gaps between the three best values and distinct centroids.
    let mut rng = crate::rng::stream(2, "states");
    let (obs, q, c, i1, i2, i3) = (0..500)
        .find_map(|_| {
            let s = [rng.gen_range(-2.0f32..2.0), rng.gen_range(-2.0f32..2.0)];
            let q = nets.centroid_q(&f64s(&s), 1, 0.0);
            let (c, _) = nets.heads(&f64s(&s), 1, None);
            let mut order: Vec<usize> = (0..k).collect();
            order.sort_by(|&a, &b| q[b].total_cmp(&q[a]));
            let (i1, i2, i3) = (order[0], order[1], order[2]);
            let apart = (0..d).any(|t| (c[i1 * d + t] - c[i2 * d + t]).abs() > 1e-2);
            (i1 > i2 && q[i1] - q[i2] > 1e-3 && q[i2] - q[i3] > 1e-2 && apart)
                .then_some((s, q, c, i1, i2, i3))
        })
        .expect("setup: no suitable state found");
    // Q_max between the second and third best: the two best clip to Q_max and tie.
    let q_max = ((q[i2] + q[i3]) / 2.0) as f32;
    let ep = centroid_episode(&obs, &c, k);
    let mut a = [0.0f32; 2];

    let mut ex = exact_doie(q_max, true);
    ex.observe_episode(&ep);
    agent.act(&obs, &mut ex, Phase::Act, &mut a);
    // The values acted on are min(Q, Q_max) at every centroid (the hook leaves the
    // agent's `q` unspecified, so they are asked for on the same candidates) ...
    let cands = Candidates {
        n: 1,
        k,
        obs_dim: 2,
        act_dim: d,
        states: &obs,
        actions: &agent.one.centroids[..k * d],
        keys: None,
    };
    let mut values: Vec<f32> = q.iter().map(|&v| v as f32).collect();
    ex.optimistic_values(Phase::Act, &cands, &mut values);
    assert!(
        ex.last_knownness().iter().all(|&v| v == 1.0),
        "setup: knownness 1"
    );
    let clipped: Vec<f64> = q.iter().map(|&v| v.min(f64::from(q_max))).collect();
    assert_all_close(&values, &clipped, 1e-5, "optimistic values");
    // ... and the action is the first of the tied best: i2 < i1.
    assert_all_close(&a, &c[i2 * d..(i2 + 1) * d], 1e-5, "clipped action");

    // Contrast: without the clip the blend is Q itself (knownness 1) and i1 wins, as it
    // does without any explorer.
    let mut ex = exact_doie(q_max, false);
    ex.observe_episode(&ep);
    agent.act(&obs, &mut ex, Phase::Act, &mut a);
    assert_all_close(&a, &c[i1 * d..(i1 + 1) * d], 1e-5, "unclipped action");
    agent.act(&obs, &mut NoExplorer, Phase::Evaluate, &mut a);
    assert_all_close(&a, &c[i1 * d..(i1 + 1) * d], 1e-5, "plain action");
}

/// The first RMSprop step from a zero square average, in f64:
/// `-lr g / (sqrt((1 - alpha) g^2) + eps)` with alpha 0.99, eps 1e-8.
fn first_rmsprop_step(lr: f32, g: f32) -> f64 {
    let (lr, g) = (f64::from(lr), f64::from(g));
    -lr * g / ((0.01 * g * g).sqrt() + 1e-8)
}

/// Checks one group's first step against [`first_rmsprop_step`] and, where the gradient
/// dwarfs eps, against its closed form `-10 lr sign(g)`. Returns the steps.
fn check_first_step(before: &[f32], after: &[f32], grad: &[f32], lr: f32, what: &str) -> Vec<f64> {
    let mut steps = Vec::with_capacity(before.len());
    let mut sized = 0;
    for (i, ((&p0, &p1), &g)) in before.iter().zip(after).zip(grad).enumerate() {
        let step = f64::from(p1) - f64::from(p0);
        let want = first_rmsprop_step(lr, g);
        assert!(
            (step - want).abs() <= 2e-7 + 1e-4 * want.abs(),
            "{what}[{i}]: step {step} vs {want} (g {g})"
        );
        if g.abs() > 1e-3 {
            let ten_lr = 10.0 * f64::from(lr);
            assert!(
                (step.abs() / ten_lr - 1.0).abs() < 1e-3 && step.signum() == -f64::from(g).signum(),
                "{what}[{i}]: step {step}, expected -10 lr sign(g) = {}",
                -ten_lr * f64::from(g).signum()
            );
            sized += 1;
        }
        steps.push(step);
    }
    assert!(
        sized >= 5,
        "{what}: only {sized} parameters with |g| > 1e-3"
    );
    steps
}

#[test]
fn each_learning_rate_reaches_its_own_network() {
    let (a, b) = (2e-3f32, 3e-4f32);
    let batch = random_batch(5, 5, 2, 2);
    let run = |lr_value: f32, lr_location: f32| {
        let mut cfg = tiny(13);
        cfg.lr_value = lr_value;
        cfg.lr_location = lr_location;
        let mut agent = Rbfdqn::new(cfg);
        let before = agent.online.clone();
        agent.update(&batch, &mut NoExplorer);
        (before, agent)
    };
    let (before1, ag1) = run(a, b);
    let (before2, ag2) = run(b, a);
    // Same initialisation, dropout and batch: the same gradient, only the rates differ.
    assert_eq!(before1, before2);
    assert_eq!(ag1.grad, ag2.grad);
    let v1 = check_first_step(
        &before1.value,
        &ag1.online.value,
        &ag1.grad.value,
        a,
        "value",
    );
    let l1 = check_first_step(&before1.loc, &ag1.online.loc, &ag1.grad.loc, b, "location");
    let v2 = check_first_step(
        &before2.value,
        &ag2.online.value,
        &ag2.grad.value,
        b,
        "value",
    );
    let l2 = check_first_step(&before2.loc, &ag2.online.loc, &ag2.grad.loc, a, "location");
    // Swapping the rates swaps the step sizes: ratio a/b in the value group, b/a in the
    // location group, wherever the gradient dwarfs eps.
    let ratio = f64::from(a) / f64::from(b);
    for (s1, s2, g, want, what) in [
        (&v1, &v2, &ag1.grad.value, ratio, "value"),
        (&l1, &l2, &ag1.grad.loc, 1.0 / ratio, "location"),
    ] {
        for i in (0..g.len()).filter(|&i| g[i].abs() > 1e-3) {
            let r = s1[i] / s2[i];
            assert!(
                (r / want - 1.0).abs() < 2e-3,
                "{what}[{i}]: ratio {r} vs {want}"
            );
        }
    }
}

#[test]
fn polyak_averages_both_target_networks() {
    let mut cfg = tiny(14);
    cfg.tau = 0.25;
    let mut agent = Rbfdqn::new(cfg);
    // Old targets differ from the old online parameters, so blending the wrong pair fails.
    perturb_target(&mut agent, 9);
    let (old_v, old_l) = {
        let (v, l) = agent.target_params();
        (v.to_vec(), l.to_vec())
    };
    let (pre_v, pre_l) = {
        let (v, l) = agent.params();
        (v.to_vec(), l.to_vec())
    };
    agent.update(&random_batch(6, 5, 2, 2), &mut NoExplorer);
    let (on_v, on_l) = agent.params();
    let (tg_v, tg_l) = agent.target_params();
    for (old, pre, online, target, what) in [
        (&old_v, &pre_v, on_v, tg_v, "value"),
        (&old_l, &pre_l, on_l, tg_l, "location"),
    ] {
        assert!(online != pre.as_slice(), "{what}: the update moved nothing");
        for (i, ((&t, &o), &t0)) in target.iter().zip(online).zip(old).enumerate() {
            let want = 0.75 * f64::from(t0) + 0.25 * f64::from(o);
            assert!(
                (f64::from(t) - want).abs() < 1e-6,
                "{what}[{i}]: {t} vs {want}"
            );
        }
    }
}

/// DOIE with the trait's default `optimistic_argmax` (every candidate's value, then the
/// argmax), to compare with DOIE's own bounded search.
struct EveryValue(DoieExplorer);

impl Explorer for EveryValue {
    fn name(&self) -> &str {
        "doie-every-value"
    }
    fn is_optimistic(&self, p: Phase) -> bool {
        self.0.is_optimistic(p)
    }
    fn optimistic_values(&mut self, p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        self.0.optimistic_values(p, c, q)
    }
}

#[test]
fn doie_updates_with_the_bounded_best_equal_those_with_every_value() {
    let mut cfg = tiny(31);
    cfg.centroids = 12;
    let doie = |clip: bool| {
        let c = DoieConfig {
            d0: 0.3,
            epsilon: 0.05,
            min_points: 0,
            clip_targets: clip,
            ..DoieConfig::default()
        };
        DoieExplorer::new(&c, 2, 2, Box::new(ConstantQMax(0.4))).unwrap()
    };
    let mut rng = crate::rng::stream(32, "observed");
    let mut ep = Episode::new(2, 2);
    for _ in 0..600 {
        let s = [rng.gen_range(-1.0f32..1.0), rng.gen_range(-1.0f32..1.0)];
        let a = [rng.gen_range(-1.0f32..1.0), rng.gen_range(-2.0f32..2.0)];
        ep.push(&s, &a, 0.0, &s, false);
    }
    let mut picked = std::collections::BTreeSet::new();
    let (mut hinted, mut listed) = (0, 0);
    for clip in [true, false] {
        let (mut a, mut b) = (Rbfdqn::new(cfg.clone()), Rbfdqn::new(cfg.clone()));
        let (mut ea, mut eb) = (doie(clip), EveryValue(doie(clip)));
        // Neighbour lists too (by default only from 12 dimensions on).
        ea.set_lists(true);
        ea.observe_episode(&ep);
        eb.0.observe_episode(&ep);
        let index = ea.knownness().cover().index();
        assert!(
            index.uses_tree() && index.layout().0 >= 1,
            "the bounded path: trees"
        );
        for step in 0..25 {
            // Five batches in turn, so next states come again; their replay slots name
            // them on even steps and mislabel them on odd ones (hints of other states).
            let mut batch = random_batch(100 + step % 5, 64, 2, 2);
            for (j, slot) in batch.slots.iter_mut().enumerate() {
                let j = j as u64 + 64 * (step % 5);
                *slot = (if step % 2 == 0 {
                    j
                } else {
                    (j * 7 + step) % 320
                }) as u32;
            }
            a.update(&batch, &mut ea);
            b.update(&batch, &mut eb);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&a.twork.y[..64]),
                bits(&b.twork.y[..64]),
                "targets, step {step}"
            );
            assert_eq!(bits(&a.online.value), bits(&b.online.value), "step {step}");
            assert_eq!(bits(&a.online.loc), bits(&b.online.loc), "step {step}");
            // Acting (the bounded search too) picks the same actions.
            for i in 0..16 {
                let s = &batch.next_states[i * 2..(i + 1) * 2];
                let (mut xa, mut xb) = ([0f32; 2], [0f32; 2]);
                a.act(s, &mut ea, Phase::Act, &mut xa);
                b.act(s, &mut eb, Phase::Act, &mut xb);
                assert_eq!(bits(&xa), bits(&xb), "action {i}, step {step}");
                picked.insert(a.one.best[0].0);
            }
        }
        hinted += ea.hints_mut().len();
        listed += ea.hints_mut().lists();
        // The knownness of the last batch's candidates is neither all 0 nor all 1.
        let batch = random_batch(124, 64, 2, 2);
        let cands = Candidates {
            n: 64,
            k: 12,
            obs_dim: 2,
            act_dim: 2,
            states: &batch.next_states,
            actions: &a.twork.centroids[..64 * 12 * 2],
            keys: None,
        };
        let mut q = vec![0.0; 64 * 12];
        ea.optimistic_values(Phase::Bootstrap, &cands, &mut q);
        let kn = ea.last_knownness();
        let high = kn.iter().filter(|&&v| v > 0.5).count();
        assert!(
            high > 50 && high < 64 * 12 - 50,
            "{high} of {} above 0.5",
            kn.len()
        );
    }
    // The actions compared come from many of the 12 candidates.
    assert!(picked.len() >= 6, "candidates picked: {picked:?}");
    // The bounded targets ran with hints kept under the slots.
    assert!(hinted > 0, "no hints were kept");
    assert!(listed > 0, "no neighbour lists were kept");
}
