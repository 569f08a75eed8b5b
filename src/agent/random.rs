//! The random agent: uniform actions within the bounds, no learning (the paper's
//! "random" baseline).

use rand::Rng as _;

use super::{Agent, UpdateStats};
use crate::explore::{Explorer, Phase};
use crate::replay::Batch;
use crate::rng::Rng;

/// Acts uniformly at random within the action bounds.
#[derive(Debug, Clone)]
pub struct RandomAgent {
    low: Vec<f32>,
    high: Vec<f32>,
    rng: Rng,
}

impl RandomAgent {
    /// A random agent for the given bounds, drawing from `rng`.
    pub fn new(low: &[f64], high: &[f64], rng: Rng) -> Self {
        RandomAgent {
            low: low.iter().map(|&x| x as f32).collect(),
            high: high.iter().map(|&x| x as f32).collect(),
            rng,
        }
    }
}

impl Agent for RandomAgent {
    fn name(&self) -> &str {
        "random"
    }

    fn act(&mut self, _obs: &[f32], _e: &mut dyn Explorer, _p: Phase, action: &mut [f32]) {
        for (i, a) in action.iter_mut().enumerate() {
            *a = self.rng.gen_range(self.low[i]..=self.high[i]);
        }
    }

    fn update(&mut self, _batch: &Batch, _explorer: &mut dyn Explorer) -> UpdateStats {
        UpdateStats::default()
    }

    fn learns(&self) -> bool {
        false
    }

    /// The random stream's position (all a random agent has).
    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let mut e = crate::persist::Encoder::new();
        e.rng(&self.rng);
        w.write_all(&e.into_bytes())
    }

    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()> {
        let mut b = Vec::new();
        r.read_to_end(&mut b)?;
        let mut d = crate::persist::Decoder::new(&b, "the random agent's checkpoint");
        let rng = d.rng()?;
        d.finish()?;
        self.rng = rng;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::none::NoExplorer;

    #[test]
    fn actions_stay_in_bounds_and_vary() {
        let mut a = RandomAgent::new(&[-1.0, 0.0], &[1.0, 0.5], crate::rng::stream(0, "a"));
        let mut out = [0.0f32; 2];
        let mut first = Vec::new();
        for i in 0..1000 {
            a.act(&[0.0], &mut NoExplorer, Phase::Act, &mut out);
            assert!((-1.0..=1.0).contains(&out[0]) && (0.0..=0.5).contains(&out[1]));
            if i < 2 {
                first.push(out);
            }
        }
        assert_ne!(first[0], first[1]);
        let s = a.update(&Batch::new(1, 1, 2), &mut NoExplorer);
        assert_eq!(s, UpdateStats::default());
    }
}
