//! One RBFDQN update ([`Rbfdqn::update_step`], behind [`Agent::update`]): reward
//! clipping and shaping, the bootstrap bonus, the target pass with the target networks
//! (and the explorer's optimistic values), the online forward with dropout, the MSE
//! loss and its backward, RMSprop per parameter group, Polyak averaging, and the
//! explorer's training, in the release's order of data. With more than one thread
//! ([`crate::nn::parallel`]) the independent passes run side by side: the target pass
//! and the online forward (and within each, the two networks), then each network's
//! backward with its optimiser step.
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
        if n > self.twork.cap {
            self.twork = self.nets.work(n);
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
        // 1. Rewards: clip, then shape (into the target pass's workspace).
        let tw = &mut self.twork;
        let clip = cfg.reward_clip;
        for (r, &b) in tw.rewards[..n].iter_mut().zip(&batch.rewards[..n]) {
            *r = b.clamp(-clip, clip);
        }
        explorer.shape_rewards(batch, &mut tw.rewards[..n]);
        // 2. Bootstrap bonus.
        tw.bonus[..n].fill(0.0);
        let has_bonus = explorer.bootstrap_bonus(batch, &mut tw.bonus[..n]);
        let bias = explorer.value_bias();
        let (nets, gamma) = (&self.nets, cfg.gamma);
        // 3. Target pass (with the explorer's optimistic values) and the targets `y`,
        // and 4. the online forward (dropout in the location net): independent, so on
        // two threads side by side. Each touches only its own workspace and random
        // stream, so the bits do not depend on that.
        let (target, online) = (&self.target, &self.online);
        let target_pass = |tw: &mut super::Work, explorer: &mut dyn Explorer| -> f64 {
            nets.centroid_q(target, &batch.next_states[..n * s], n, bias, tw);
            let mut explore_seconds = 0.0;
            if explorer.is_optimistic(Phase::Bootstrap) {
                let t0 = Instant::now();
                let cands = Candidates {
                    n,
                    k,
                    obs_dim: s,
                    act_dim: d,
                    states: &batch.next_states[..n * s],
                    actions: &tw.centroids[..n * k * d],
                    keys: batch.slots.get(..n),
                };
                explorer.optimistic_argmax(
                    Phase::Bootstrap,
                    &cands,
                    &mut tw.q[..n * k],
                    &mut tw.best[..n],
                );
                explore_seconds = t0.elapsed().as_secs_f64();
            } else {
                crate::explore::argmax_rows(&tw.q[..n * k], k, &mut tw.best[..n]);
            }
            for j in 0..n {
                let mut m = tw.best[j].1;
                if has_bonus {
                    m += tw.bonus[j];
                }
                tw.y[j] = tw.rewards[j] + gamma * (1.0 - batch.terminals[j]) * m;
            }
            explore_seconds
        };
        let states = &batch.states[..n * s];
        let actions = &batch.actions[..n * d];
        let online_forward = |w: &mut super::Work, rng: &mut crate::rng::Rng| {
            nets.forward_into(online, states, n, w, Some(rng));
            rbf::forward(
                nets.shape(n),
                &w.centroids,
                &w.values,
                bias,
                actions,
                &mut w.dist,
                &mut w.weights,
                &mut w.qsa,
            );
        };
        let (w, rng) = (&mut self.work, &mut self.dropout_rng);
        let (explore_seconds, ()) =
            crate::nn::parallel::both(|| target_pass(tw, explorer), || online_forward(w, rng));
        let tw = &self.twork;
        let sh = self.nets.shape(n);
        let loss = crate::nn::mse(&w.qsa[..n], &tw.y[..n], &mut w.dq[..n]);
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
        // Backward and RMSprop with Polyak averaging (fused), per network: the two
        // networks share nothing here, so on two threads they run side by side (at any
        // batch size: the optimiser steps cover every parameter whatever the batch).
        let nets = &self.nets;
        let tau = cfg.tau;
        let (value_opt, loc_opt) = (&mut self.value_opt, &mut self.loc_opt);
        let (online, target, grad) = (&mut self.online, &mut self.target, &mut self.grad);
        let (wv, wl, dv, dc) = (&mut w.value, &mut w.loc, &w.d_values, &mut w.d_centroids);
        let (gv, gl) = (&mut grad.value, &mut grad.loc);
        let (pv, pl) = (&mut online.value, &mut online.loc);
        let (tv, tl) = (&mut target.value, &mut target.loc);
        crate::nn::parallel::both(
            || {
                nets.backward_value(pv, states, n, wv, dv, gv);
                value_opt.step_and_polyak(pv, gv, tv, tau);
            },
            || {
                nets.backward_loc(pl, states, n, wl, dc, gl);
                loc_opt.step_and_polyak(pl, gl, tl, tau);
            },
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
