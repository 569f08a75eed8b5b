//! The goal-conditioned view of a task (Gym's `GoalEnv`: an achieved goal read from
//! the observation, the task's desired goal, and a reward computed from the two), for
//! goal-conditioned agents with hindsight relabelling (OMEGA, [`crate::explore::omega`]).
//!
//! The view does not change the task: the environment still gives its own reward and
//! success; the view says which part of an observation is the achieved goal and how a
//! transition towards any goal is rewarded, `-1` until within `threshold` of it and `0`
//! there (`mrl`'s convention, `first_visit_succ`: reaching a goal ends its bootstrap).

use super::Task;

/// A task's goals: the achieved goal is the observation's first `dim` coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalView {
    /// Goal dimension.
    pub dim: usize,
    /// The task's desired goal.
    pub desired: Vec<f32>,
    /// A goal is reached within this Euclidean distance.
    pub threshold: f32,
}

impl GoalView {
    /// The view of a task, for tasks with a goal position (PointMaze: the point's
    /// position, goal (9, 9), reached within 0.15); `None` for the others.
    pub fn of(task: Task) -> Option<GoalView> {
        match task {
            Task::PointMaze => Some(GoalView {
                dim: 2,
                desired: super::point_maze::GOAL.iter().map(|&g| g as f32).collect(),
                threshold: super::point_maze::GOAL_RADIUS as f32,
            }),
            _ => None,
        }
    }

    /// The achieved goal of an observation.
    pub fn achieved<'a>(&self, obs: &'a [f32]) -> &'a [f32] {
        &obs[..self.dim]
    }

    /// Whether `achieved` is within the threshold of `goal`.
    pub fn reached(&self, achieved: &[f32], goal: &[f32]) -> bool {
        let d2: f32 = achieved
            .iter()
            .zip(goal)
            .map(|(a, g)| (a - g) * (a - g))
            .sum();
        d2.sqrt() <= self.threshold
    }

    /// The reward of reaching `achieved` when pursuing `goal`: 0 when reached, else -1.
    pub fn reward(&self, achieved: &[f32], goal: &[f32]) -> f32 {
        if self.reached(achieved, goal) {
            0.0
        } else {
            -1.0
        }
    }

    /// [`GoalView::reward`] of rows of achieved goals and goals into `out`.
    pub fn rewards(&self, achieved: &[f32], goals: &[f32], out: &mut [f32]) {
        let d = self.dim;
        for ((o, a), g) in out
            .iter_mut()
            .zip(achieved.chunks_exact(d))
            .zip(goals.chunks_exact(d))
        {
            *o = self.reward(a, g);
        }
    }

    /// `concat(obs, goal)` into `out`, the observation a goal-conditioned agent sees.
    pub fn join(&self, obs: &[f32], goal: &[f32], out: &mut [f32]) {
        out[..obs.len()].copy_from_slice(obs);
        out[obs.len()..obs.len() + self.dim].copy_from_slice(goal);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Env as _;

    #[test]
    fn pointmaze_view_agrees_with_the_tasks_success() {
        let v = GoalView::of(Task::PointMaze).unwrap();
        let mut env = crate::env::point_maze::PointMaze::new();
        // Just inside and just outside the radius, as the task judges them.
        for (p, inside) in [([8.9f64, 9.0], true), ([8.84, 9.0], false)] {
            let obs = env.set_state(&p).unwrap();
            let o: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
            assert_eq!(v.reached(v.achieved(&o), &v.desired), inside, "{p:?}");
            assert_eq!(
                crate::env::point_maze::PointMaze::at_goal(p),
                inside,
                "the task agrees at {p:?}"
            );
        }
        let mut r = [9.0f32; 2];
        v.rewards(&[0.0, 0.0, 1.0, 1.0], &[0.0, 0.1, 5.0, 5.0], &mut r);
        assert_eq!(r, [0.0, -1.0]);
        assert!(GoalView::of(Task::MountainCar).is_none());
    }
}
