//! One RBFDQN update ([`Rbfdqn::update_step`], behind [`Agent::update`]): reward
//! clipping and shaping, the bootstrap bonus, the target pass with the target networks
//! (and the explorer's optimistic values), the online forward with dropout, the MSE
//! loss and its backward, RMSprop per parameter group, Polyak averaging, and the
//! explorer's training, in the release's order.
//!
//! [`Agent::update`]: crate::agent::Agent::update

use std::time::Instant;

use super::Rbfdqn;
use crate::agent::UpdateStats;
use crate::explore::{Candidates, Explorer, Phase};
use crate::nn::rbf;
use crate::replay::Batch;

impl Rbfdqn {
    /// Grows the batch workspace to at least `n` states.
    fn ensure_capacity(&mut self, n: usize) {
        if n > self.work.cap {
            self.work = self.nets.work(n);
        }
    }

    /// One gradient update on `batch` with the explorer's hooks.
    pub(super) fn update_step(
        &mut self,
        batch: &Batch,
        explorer: &mut dyn Explorer,
    ) -> UpdateStats {
        let n = batch.size;
        if n == 0 {
            return UpdateStats::default();
        }
        self.ensure_capacity(n);
        let cfg = &self.cfg;
        let (s, k, d) = (cfg.obs_dim, cfg.centroids, cfg.act_dim);
        assert_eq!(batch.obs_dim, s, "batch state dimension");
        assert_eq!(batch.act_dim, d, "batch action dimension");
        let w = &mut self.work;
        // 1. Rewards: clip, then shape.
        let clip = cfg.reward_clip;
        for (r, &b) in w.rewards[..n].iter_mut().zip(&batch.rewards[..n]) {
            *r = b.clamp(-clip, clip);
        }
        explorer.shape_rewards(batch, &mut w.rewards[..n]);
        // 2. Bootstrap bonus.
        w.bonus[..n].fill(0.0);
        let has_bonus = explorer.bootstrap_bonus(batch, &mut w.bonus[..n]);
        // 3. Target pass.
        let bias = explorer.value_bias();
        self.nets
            .centroid_q(&self.target, &batch.next_states[..n * s], n, bias, w);
        let mut explore_seconds = 0.0;
        if explorer.is_optimistic(Phase::Bootstrap) {
            let t0 = Instant::now();
            let cands = Candidates {
                n,
                k,
                obs_dim: s,
                act_dim: d,
                states: &batch.next_states[..n * s],
                actions: &w.centroids[..n * k * d],
            };
            explorer.optimistic_values(Phase::Bootstrap, &cands, &mut w.q[..n * k]);
            explore_seconds = t0.elapsed().as_secs_f64();
        }
        for j in 0..n {
            let mut m = rbf::argmax(&w.q[j * k..(j + 1) * k]).1;
            if has_bonus {
                m += w.bonus[j];
            }
            w.y[j] = w.rewards[j] + cfg.gamma * (1.0 - batch.terminals[j]) * m;
        }
        // 4. Online forward (dropout in the location net), loss, backward.
        let states = &batch.states[..n * s];
        let actions = &batch.actions[..n * d];
        self.nets
            .centroids_into(&self.online, states, n, w, Some(&mut self.dropout_rng));
        self.nets.values_into(&self.online, states, n, w);
        let sh = self.nets.shape(n);
        rbf::forward(
            sh,
            &w.centroids,
            &w.values,
            bias,
            actions,
            &mut w.dist,
            &mut w.weights,
            &mut w.qsa,
        );
        let loss = crate::nn::mse(&w.qsa[..n], &w.y[..n], &mut w.dq[..n]);
        let mean_q = w.qsa[..n].iter().map(|&q| f64::from(q)).sum::<f64>() / n as f64;
        rbf::backward(
            sh,
            &w.centroids,
            &w.values,
            bias,
            actions,
            &w.dist,
            &w.weights,
            &w.qsa,
            &w.dq,
            &mut w.d_centroids,
            &mut w.d_values,
        );
        self.nets
            .backward(&self.online, states, n, w, &mut self.grad);
        // RMSprop per parameter group, then Polyak averaging of the targets (fused).
        self.value_opt.step_and_polyak(
            &mut self.online.value,
            &self.grad.value,
            &mut self.target.value,
            cfg.tau,
        );
        self.loc_opt.step_and_polyak(
            &mut self.online.loc,
            &self.grad.loc,
            &mut self.target.loc,
            cfg.tau,
        );
        self.updates += 1;
        // 5. Explorer training.
        explorer.train(batch);
        UpdateStats {
            loss,
            mean_q,
            explore_seconds,
        }
    }
}
