//! Checkpoints of a run and resuming from one: [`Trainer::checkpoint`] gathers every
//! part's state into a [`Checkpoint`], [`Trainer::resume`] builds a trainer and
//! restores one into it.
//!
//! Sections of `checkpoint.bin` (framed by [`crate::runs::checkpoint`]):
//!
//! | section | contents |
//! |---|---|
//! | `loop` | episodes done, environment steps, updates, the divergence mark, the policy-noise and replay-sampling streams, the unused reset seeds, the exploration cover and the coverage grid |
//! | `agent` | the agent's own checkpoint ([`Agent::save`]: networks, targets, optimiser state, its random stream) |
//! | `eval-agent` | the evaluation agent's, with `run.evaluation_agent` |
//! | `explorer` | [`Explorer::save_state`]: models, statistics, covering sets, counts |
//! | `replay` | the replay buffer and its write position |
//! | `env`, `eval-env` | [`Env::save_state`]: the environments' random streams |
//! | `goal` | MEGA and OMEGA: the goal choice's state (cutoff, alpha, history), the relabelling replay and its streams |
//!
//! The rows written so far stay in `metrics.csv` and `visited.csv` (synced before the
//! checkpoint); the checkpoint counts them by its episode number, and a resumed run
//! reads the rows back and cuts what was added after it. No timing is saved, so the
//! same run writes the same checkpoint however it was interrupted.
//!
//! [`Agent::save`]: crate::agent::Agent::save
//! [`Explorer::save_state`]: crate::explore::Explorer::save_state
//! [`Env::save_state`]: crate::env::Env::save_state

use std::io;

use crate::experiment::settings::Settings;
use crate::experiment::train::{TrainError, Trainer};
use crate::metrics::MetricsRow;
use crate::persist::{invalid, Decoder, Encoder};
use crate::runs::Checkpoint;

fn section<F: FnOnce(&mut Encoder)>(f: F) -> Vec<u8> {
    let mut e = Encoder::new();
    f(&mut e);
    e.into_bytes()
}

impl Trainer {
    /// The whole state of the run after its last finished episode.
    pub fn checkpoint(&self) -> Checkpoint {
        let d = &self.done;
        let settings = crate::experiment::settings::identity_toml(&self.settings);
        let mut c = Checkpoint::new(d.episode as u64, settings);
        c.add(
            "loop",
            section(|e| {
                e.usize(d.episode);
                e.usize(d.env_steps);
                e.usize(d.updates);
                e.opt_u64(d.diverged_at.map(|x| x as u64));
                e.rng(&self.policy_rng);
                e.rng(&self.replay_rng);
                e.opt_u64(self.env_seed);
                e.opt_u64(self.eval_seed);
                d.cover.save_state(e);
                e.bool(d.grid.is_some());
                if let Some(g) = &d.grid {
                    g.save_state(e);
                }
            }),
        );
        let mut agent = Vec::new();
        self.agent
            .save(&mut agent)
            .expect("writing to memory does not fail");
        c.add("agent", agent);
        if let Some(e) = &self.eval_agent {
            let mut bytes = Vec::new();
            e.save(&mut bytes).expect("writing to memory does not fail");
            c.add("eval-agent", bytes);
        }
        c.add("explorer", section(|e| self.explorer.save_state(e)));
        c.add("replay", section(|e| self.replay.save_state(e)));
        c.add("env", section(|e| self.env.save_state(e)));
        c.add("eval-env", section(|e| self.eval_env.save_state(e)));
        if let Some(g) = &self.goal {
            c.add("goal", section(|e| g.save_state(e)));
        }
        c
    }

    /// Builds the trainer of `settings` and restores `checkpoint` into it, with `rows`
    /// the run's metrics rows up to the checkpoint (read back from `metrics.csv`).
    /// `what` names the checkpoint in errors. The settings must be the ones the
    /// checkpoint was written with.
    pub fn resume(
        settings: Settings,
        checkpoint: &Checkpoint,
        rows: Vec<MetricsRow>,
        what: &str,
    ) -> Result<Trainer, TrainError> {
        let bad = |reason: String| TrainError::Resume {
            path: what.to_string(),
            reason,
        };
        let toml = settings.to_toml();
        if !crate::experiment::settings::same_run(&checkpoint.settings, &toml) {
            // Only the episode count apart: an extension stopped while it was setting up.
            let hint = if crate::experiment::settings::same_run_but_episodes(
                &checkpoint.settings,
                &toml,
            ) {
                // The larger count: an extension never shortens a run, so a smaller
                // one would be refused when followed.
                let ck = crate::experiment::settings::run_episodes(&checkpoint.settings);
                let n = ck.unwrap_or(0).max(settings.run().episodes);
                let dir = std::path::Path::new(what)
                    .parent()
                    .map_or_else(|| ".".into(), |d| d.display().to_string());
                format!(
                    "; only run.episodes differs (an extension stopped early): continue with `doie train --resume {dir} --episodes {n}`"
                )
            } else {
                String::new()
            };
            return Err(bad(format!(
                "it was written for other settings than config.toml ({}){hint}",
                first_difference(&checkpoint.settings, &toml)
            )));
        }
        // A checkpoint of the last episode (the run stopped before its summary) is
        // resumed too: nothing is left to train, the explorer files and the summary
        // are written.
        let episode = checkpoint.episode as usize;
        if episode > settings.run().episodes {
            return Err(bad(format!(
                "it was taken after episode {episode}, beyond the run's {} episodes",
                settings.run().episodes
            )));
        }
        let wanted: Vec<usize> = (1..=episode).collect();
        let got: Vec<usize> = rows.iter().map(|r| r.episode).collect();
        if got != wanted {
            return Err(bad(format!(
                "metrics.csv holds episodes {} while the checkpoint counts {episode}",
                describe(&got)
            )));
        }
        let mut t = Trainer::new(settings)?;
        t.restore(checkpoint).map_err(|e| {
            bad(format!(
                "{e} (a checkpoint of another doie version or other settings)"
            ))
        })?;
        t.done.earlier_seconds = rows
            .iter()
            .map(|r| r.time_interaction + r.time_updates + r.time_eval)
            .sum();
        t.done.rows = rows;
        Ok(t)
    }

    fn restore(&mut self, c: &Checkpoint) -> io::Result<()> {
        let get = |name: &str| c.section(name).map_err(|e| invalid(e.to_string()));
        let mut d = Decoder::new(get("loop")?, "the loop section");
        let done = &mut self.done;
        done.episode = d.usize()?;
        if done.episode as u64 != c.episode {
            return Err(invalid(
                "the loop section disagrees with the header's episode",
            ));
        }
        done.env_steps = d.usize()?;
        done.updates = d.usize()?;
        done.diverged_at = d.opt_u64()?.map(|x| x as usize);
        self.policy_rng = d.rng()?;
        self.replay_rng = d.rng()?;
        self.env_seed = d.opt_u64()?;
        self.eval_seed = d.opt_u64()?;
        done.cover.load_state(&mut d)?;
        let has_grid = d.bool()?;
        match (&mut done.grid, has_grid) {
            (Some(g), true) => g.load_state(&mut d)?,
            (None, false) => {}
            _ => {
                return Err(invalid(
                    "the loop section's coverage grid does not fit the task",
                ))
            }
        }
        d.finish()?;

        self.agent.load(&mut get("agent")?)?;
        if let Some(e) = self.eval_agent.as_mut() {
            e.load(&mut get("eval-agent")?)?;
        }
        let mut d = Decoder::new(get("explorer")?, "the explorer section");
        self.explorer.load_state(&mut d)?;
        d.finish()?;
        let mut d = Decoder::new(get("replay")?, "the replay section");
        self.replay.load_state(&mut d)?;
        d.finish()?;
        let mut d = Decoder::new(get("env")?, "the env section");
        self.env.load_state(&mut d)?;
        d.finish()?;
        let mut d = Decoder::new(get("eval-env")?, "the eval-env section");
        self.eval_env.load_state(&mut d)?;
        d.finish()?;
        if let Some(g) = self.goal.as_mut() {
            let mut d = Decoder::new(get("goal")?, "the goal section");
            g.load_state(&mut d)?;
            d.finish()?;
        }
        Ok(())
    }
}

/// The first line where two texts differ, for an error message.
fn first_difference(a: &str, b: &str) -> String {
    let (mut la, mut lb) = (a.lines(), b.lines());
    let mut n = 1;
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => n += 1,
            (None, None) => return "they differ in line endings".into(),
            (x, y) => {
                return format!(
                    "line {n}: the checkpoint has `{}`, config.toml `{}`",
                    x.unwrap_or("(end)"),
                    y.unwrap_or("(end)")
                )
            }
        }
    }
}

/// `1..=k` as "1 to k", anything else listed briefly.
fn describe(eps: &[usize]) -> String {
    match (eps.first(), eps.last()) {
        (None, _) => "none".into(),
        (Some(a), Some(b)) if eps.len() == b - a + 1 => format!("{a} to {b}"),
        _ => format!("{} rows, not 1 to {}", eps.len(), eps.len()),
    }
}
