use rand::Rng as _;

use super::*;
use crate::explore::none::NoExplorer;
use crate::nn::gradcheck::{assert_close, numeric_grad};

fn tiny(seed: u64) -> Td3Config {
    Td3Config {
        hidden: 8,
        critic_layers: 2,
        batch_size: 6,
        ..Td3Config::release(3, 2, vec![1.0, 0.5], seed)
    }
}

fn batch(seed: u64, n: usize, terminal: bool) -> Batch {
    let mut rng = crate::rng::stream(seed, "td3-batch");
    let mut b = Batch::new(n, 3, 2);
    for v in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *v = rng.gen_range(-1.0..1.0);
    }
    for (i, v) in b.actions.iter_mut().enumerate() {
        *v = rng.gen_range(-1.0..1.0) * if i % 2 == 0 { 1.0 } else { 0.5 };
    }
    for r in b.rewards.iter_mut() {
        *r = rng.gen_range(-1.0..1.0);
    }
    b.terminals.fill(if terminal { 1.0 } else { 0.0 });
    b
}

#[test]
fn the_actor_gradient_flows_through_the_critic_and_matches_finite_differences() {
    // Loss -mean_j Q1(s_j, bound * tanh(actor(s_j))): its gradient with respect to the
    // actor's parameters goes through the critic's gradient with respect to its action
    // input, so this checks both.
    let mut agent = Td3::try_new(tiny(3)).unwrap();
    let b = batch(1, 6, false);
    let states = b.states.clone();
    let mut w = agent.work.take().unwrap();
    agent.actor_gradient(&states, 6, &mut w);
    let analytic = agent.pi.g.clone();
    let p0: Vec<f64> = agent.pi.p.iter().map(|&v| f64::from(v)).collect();
    // A small step keeps the ReLUs of the critic on one side of their kinks.
    let numeric = numeric_grad(&p0, 2e-4, |p| {
        agent.pi.p = p.iter().map(|&v| v as f32).collect();
        agent.actor_gradient(&states, 6, &mut w)
    });
    assert_close(&analytic, &numeric, 2e-2, 1e-3).unwrap();
    // The critic's own gradient with respect to the action, against differences.
    let (s, a) = (3, 2);
    let x: Vec<f32> = states.clone();
    let acts: Vec<f32> = b.actions.clone();
    let q_of = |agent: &Td3, w: &mut Work, acts: &[f32]| -> f64 {
        let mut sa = vec![0.0; 6 * (s + a)];
        agent.concat(&x, acts, 6, &mut sa);
        let q = agent.critic.forward(&agent.c1.p, &sa, 6, &mut w.c1, None);
        q.iter().map(|&v| f64::from(v)).sum()
    };
    let mut sa = vec![0.0; 6 * (s + a)];
    agent.concat(&x, &acts, 6, &mut sa);
    agent.critic.forward(&agent.c1.p, &sa, 6, &mut w.c1, None);
    let mut d_in = vec![0.0; 6 * (s + a)];
    let mut g = vec![0.0; agent.c1.p.len()];
    agent.critic.backward(
        &agent.c1.p,
        &sa,
        6,
        &mut w.c1,
        &[1.0; 6],
        &mut g,
        Some(&mut d_in),
    );
    let a0: Vec<f64> = acts.iter().map(|&v| f64::from(v)).collect();
    let num_a = numeric_grad(&a0, 2e-4, |aa| {
        let aa: Vec<f32> = aa.iter().map(|&v| v as f32).collect();
        q_of(&agent, &mut w, &aa)
    });
    let ana_a: Vec<f32> = (0..6)
        .flat_map(|j| d_in[j * (s + a) + s..(j + 1) * (s + a)].to_vec())
        .collect();
    assert_close(&ana_a, &num_a, 2e-2, 1e-3).unwrap();
}

/// Records the bootstrap candidates and turns every value into a constant.
struct Fixed {
    value: f32,
    states: Vec<f32>,
    actions: Vec<f32>,
    k: usize,
}

impl Explorer for Fixed {
    fn name(&self) -> &str {
        "fixed"
    }
    fn is_optimistic(&self, p: Phase) -> bool {
        p == Phase::Bootstrap
    }
    fn optimistic_values(&mut self, _p: Phase, c: &Candidates<'_>, q: &mut [f32]) {
        self.states = c.states.to_vec();
        self.actions = c.actions.to_vec();
        self.k = c.k;
        q.fill(self.value);
    }
}

#[test]
fn targets_bootstrap_the_explorers_value_at_the_next_state_and_target_action() {
    let cfg = Td3Config {
        policy_noise: 0.0,
        ..tiny(5)
    };
    let mut agent = Td3::try_new(cfg).unwrap();
    let mut b = batch(2, 6, false);
    b.terminals[1] = 1.0;
    b.rewards[2] = 50.0; // clipped to 20
    let mut ex = Fixed {
        value: 7.0,
        states: vec![],
        actions: vec![],
        k: 0,
    };
    // The target actor's actions at the next states, before the update.
    let mut w = Work::new(&agent.critic, &agent.actor, 6, 3, 2);
    agent.actions(Which::Target, &b.next_states, 6, &mut w);
    let target_actions = w.act.clone();
    agent.update(&b, &mut ex);
    assert_eq!(
        ex.k, 1,
        "one candidate per state: the target actor's action"
    );
    assert_eq!(
        ex.states, b.next_states,
        "candidates are at the next states"
    );
    assert_eq!(
        ex.actions, target_actions,
        "no noise: exactly the target actor's action"
    );
    for (j, &y) in agent.work.as_ref().unwrap().y[..6].iter().enumerate() {
        let r = b.rewards[j].clamp(-20.0, 20.0);
        let want = if j == 1 { r } else { r + 0.99 * 7.0 };
        assert!((y - want).abs() < 1e-5, "target {j}: {y} vs {want}");
    }
    // With noise, the target actions stay within the bounds and move by at most the
    // noise clip.
    let cfg = Td3Config {
        policy_noise: 5.0,
        noise_clip: 0.3,
        ..tiny(5)
    };
    let mut agent = Td3::try_new(cfg).unwrap();
    agent.update(&b, &mut ex);
    for (i, (&got, &mu)) in ex.actions.iter().zip(&target_actions).enumerate() {
        let bound = [1.0, 0.5][i % 2];
        assert!(
            got.abs() <= bound && (got - mu).abs() <= 0.3 + 1e-6,
            "{got} vs {mu}"
        );
    }
    assert!(ex
        .actions
        .iter()
        .zip(&target_actions)
        .any(|(g, m)| (g - m).abs() > 0.29));
}

#[test]
fn learns_a_constant_terminal_reward_and_the_actor_stays_in_bounds() {
    let cfg = Td3Config {
        lr_critic: 1e-3,
        ..tiny(7)
    };
    let mut agent = Td3::try_new(cfg).unwrap();
    let mut b = batch(3, 6, true);
    b.rewards.fill(1.0);
    for _ in 0..400 {
        agent.update(&b, &mut NoExplorer);
    }
    let st = agent.update(&b, &mut NoExplorer);
    assert!((st.mean_q - 1.0).abs() < 0.05, "Q -> 1: {}", st.mean_q);
    let mut a = [0.0f32; 2];
    for j in 0..6 {
        agent.act(
            &b.states[j * 3..(j + 1) * 3],
            &mut NoExplorer,
            Phase::Act,
            &mut a,
        );
        assert!(a[0].abs() <= 1.0 && a[1].abs() <= 0.5, "{a:?}");
    }
}

#[test]
fn same_seed_same_updates_and_save_load_continues_identically() {
    let b = batch(4, 6, false);
    let run = |agent: &mut Td3, k: usize| {
        for _ in 0..k {
            agent.update(&b, &mut NoExplorer);
        }
    };
    let (mut x, mut y) = (
        Td3::try_new(tiny(9)).unwrap(),
        Td3::try_new(tiny(9)).unwrap(),
    );
    run(&mut x, 3);
    run(&mut y, 3);
    assert_eq!(x.pi.p, y.pi.p);
    let mut bytes = Vec::new();
    x.save(&mut bytes).unwrap();
    run(&mut x, 2);
    let mut z = Td3::try_new(tiny(1)).unwrap();
    z.load(&mut bytes.as_slice()).unwrap();
    run(&mut z, 2);
    assert_eq!(
        (x.c1.p.clone(), x.pi.t.clone()),
        (z.c1.p.clone(), z.pi.t.clone())
    );
    assert_ne!(
        Td3::try_new(tiny(10)).unwrap().pi.p,
        Td3::try_new(tiny(9)).unwrap().pi.p
    );
    // Broken checkpoints are refused with a reason, the agent untouched.
    let before = z.pi.p.clone();
    let e = z
        .load(&mut &bytes[..bytes.len() / 2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    assert_eq!(z.pi.p, before);
    let mut other = Td3::try_new(Td3Config {
        hidden: 9,
        ..tiny(1)
    })
    .unwrap();
    assert!(other
        .load(&mut bytes.as_slice())
        .unwrap_err()
        .to_string()
        .contains("hidden"));
}
