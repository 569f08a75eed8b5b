//! Unit tests of the RBFDQN agent: targets, loss and gradients against an f64
//! reference of the whole update (with every explorer hook), acting and greedy values
//! against brute force, determinism, Polyak averaging, learning a constant reward,
//! checkpoints and configuration validation.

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
            (f64::from(agent.work.y[j]) - y[j]).abs() < 1e-5,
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
