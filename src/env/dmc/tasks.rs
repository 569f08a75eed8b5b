//! The four suite tasks (pendulum swingup, acrobot swingup_sparse, ball_in_cup catch,
//! hopper stand) and the generic [`Env`] that drives any of them.
//!
//! Each task follows dm_control 1.0.50's Python source: the same initial-state
//! distribution (drawn from our own seeded generator, not NumPy's), the same observation
//! entries in the same order, and the same reward. Reset is dm_control's: `mj_resetData`,
//! `mj_forward` with actuation disabled, the task's initialisation, `mj_forward` with
//! actuation disabled again.

use std::f64::consts::PI;
use std::path::Path;

use mujoco_rs::prelude::{MjtJoint, MjtObjBase};
use rand::Rng as _;

use super::physics::{Data, Physics};
use super::rewards;
use crate::env::{Env, EnvError, EnvSpec, StepResult};
use crate::rng::{stream, Rng};

/// What a task adds to the physics: initial state, observation, reward.
pub(crate) trait Task: Send + Sized + 'static {
    /// Command-line name.
    const NAME: &'static str;
    /// Model file name under `suite/`.
    const XML: &'static str;
    /// dm_control's control timestep (`None`: one physics step per control step).
    const CONTROL_TIMESTEP: Option<f64>;
    /// Observation dimension.
    const OBS_DIM: usize;
    /// Looks up the ids and sizes the task needs.
    fn bind(physics: &Physics) -> Result<Self, EnvError>;
    /// dm_control's `initialize_episode` (after `mj_resetData` and a forward pass).
    fn initialize(&self, physics: &mut Physics, rng: &mut Rng);
    /// The flat observation, in dm_control's order.
    fn observe(&self, data: &Data, out: &mut Vec<f64>);
    /// The reward of the current state (and control).
    fn reward(&self, data: &Data) -> f64;
}

/// Entries of a row-major 3x3 rotation matrix (`xmat`): the z-axis of the body frame
/// expressed in world coordinates is the third column (xz, yz, zz).
const XZ: usize = 2;
const ZZ: usize = 8;

/// Pendulum swingup: hinge angle U(-pi, pi); observation `xmat[pole]` zz, xz, hinge
/// velocity; reward 1 when the pole is within 8 degrees of upright (`zz >= cos 8deg`).
pub(crate) struct Pendulum {
    pole: usize,
    hinge_qpos: usize,
    hinge_dof: usize,
}

impl Task for Pendulum {
    const NAME: &'static str = "pendulum";
    const XML: &'static str = "pendulum.xml";
    const CONTROL_TIMESTEP: Option<f64> = None;
    const OBS_DIM: usize = 3;
    fn bind(p: &Physics) -> Result<Self, EnvError> {
        let hinge = p.id(MjtObjBase::mjOBJ_JOINT, "hinge")?;
        Ok(Pendulum {
            pole: p.id(MjtObjBase::mjOBJ_BODY, "pole")?,
            hinge_qpos: p.model().jnt_qposadr()[hinge] as usize,
            hinge_dof: p.model().jnt_dofadr()[hinge] as usize,
        })
    }
    fn initialize(&self, p: &mut Physics, rng: &mut Rng) {
        p.data.qpos_mut()[self.hinge_qpos] = rng.gen_range(-PI..PI);
    }
    fn observe(&self, d: &Data, out: &mut Vec<f64>) {
        let m = d.xmat()[self.pole];
        out.extend_from_slice(&[m[ZZ], m[XZ], d.qvel()[self.hinge_dof]]);
    }
    fn reward(&self, d: &Data) -> f64 {
        let cos_bound = 8.0f64.to_radians().cos();
        rewards::indicator(d.xmat()[self.pole][ZZ], cos_bound, 1.0)
    }
}

/// Acrobot swingup_sparse: shoulder and elbow U(-pi, pi); observation xz of upper and
/// lower arm, zz of upper and lower arm, qvel; reward 1 when the tip is within the target
/// site's radius (0.2) of the target.
pub(crate) struct Acrobot {
    upper: usize,
    lower: usize,
    target: usize,
    tip: usize,
    radius: f64,
    shoulder_qpos: usize,
    elbow_qpos: usize,
}

impl Acrobot {
    /// Distance from the tip site to the target site.
    pub(crate) fn to_target(&self, d: &Data) -> f64 {
        let s = d.site_xpos();
        let (t, p) = (s[self.target], s[self.tip]);
        ((t[0] - p[0]).powi(2) + (t[1] - p[1]).powi(2) + (t[2] - p[2]).powi(2)).sqrt()
    }
}

impl Task for Acrobot {
    const NAME: &'static str = "acrobot";
    const XML: &'static str = "acrobot.xml";
    const CONTROL_TIMESTEP: Option<f64> = None;
    const OBS_DIM: usize = 6;
    fn bind(p: &Physics) -> Result<Self, EnvError> {
        let target = p.id(MjtObjBase::mjOBJ_SITE, "target")?;
        Ok(Acrobot {
            upper: p.id(MjtObjBase::mjOBJ_BODY, "upper_arm")?,
            lower: p.id(MjtObjBase::mjOBJ_BODY, "lower_arm")?,
            target,
            tip: p.id(MjtObjBase::mjOBJ_SITE, "tip")?,
            radius: p.model().site_size()[target][0],
            shoulder_qpos: p.qpos_adr("shoulder")?,
            elbow_qpos: p.qpos_adr("elbow")?,
        })
    }
    fn initialize(&self, p: &mut Physics, rng: &mut Rng) {
        // NumPy's uniform(-pi, pi, 2): shoulder first, then elbow.
        let shoulder = rng.gen_range(-PI..PI);
        let elbow = rng.gen_range(-PI..PI);
        let q = p.data.qpos_mut();
        q[self.shoulder_qpos] = shoulder;
        q[self.elbow_qpos] = elbow;
    }
    fn observe(&self, d: &Data, out: &mut Vec<f64>) {
        let x = d.xmat();
        let (u, l) = (x[self.upper], x[self.lower]);
        out.extend_from_slice(&[u[XZ], l[XZ], u[ZZ], l[ZZ]]);
        out.extend_from_slice(d.qvel());
    }
    fn reward(&self, d: &Data) -> f64 {
        rewards::indicator(self.to_target(d), 0.0, self.radius)
    }
}

/// Ball-in-cup catch: ball x U(-0.2, 0.2), ball z U(0.2, 0.5), redrawn until a forward
/// pass finds no contact; observation qpos, qvel; reward 1 when the ball is inside the
/// target box on both x and z (by more than its radius).
pub(crate) struct BallInCup {
    ball_x_qpos: usize,
    ball_z_qpos: usize,
    target: usize,
    ball_body: usize,
    /// Target half-sizes on x and z minus the ball radius.
    inner: [f64; 2],
}

impl Task for BallInCup {
    const NAME: &'static str = "ball_in_cup";
    const XML: &'static str = "ball_in_cup.xml";
    const CONTROL_TIMESTEP: Option<f64> = Some(0.02);
    const OBS_DIM: usize = 8;
    fn bind(p: &Physics) -> Result<Self, EnvError> {
        let target = p.id(MjtObjBase::mjOBJ_SITE, "target")?;
        let ball_geom = p.id(MjtObjBase::mjOBJ_GEOM, "ball")?;
        let size = p.model().site_size()[target];
        let ball = p.model().geom_size()[ball_geom][0];
        Ok(BallInCup {
            ball_x_qpos: p.qpos_adr("ball_x")?,
            ball_z_qpos: p.qpos_adr("ball_z")?,
            target,
            ball_body: p.id(MjtObjBase::mjOBJ_BODY, "ball")?,
            inner: [size[0] - ball, size[2] - ball],
        })
    }
    fn initialize(&self, p: &mut Physics, rng: &mut Rng) {
        loop {
            let x = rng.gen_range(-0.2..0.2);
            let z = rng.gen_range(0.2..0.5);
            let q = p.data.qpos_mut();
            q[self.ball_x_qpos] = x;
            q[self.ball_z_qpos] = z;
            p.forward_without_actuation();
            if p.data.ffi().ncon == 0 {
                break;
            }
        }
    }
    fn observe(&self, d: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(d.qpos());
        out.extend_from_slice(d.qvel());
    }
    fn reward(&self, d: &Data) -> f64 {
        let t = d.site_xpos()[self.target];
        let b = d.xpos()[self.ball_body];
        let inside = (t[0] - b[0]).abs() < self.inner[0] && (t[2] - b[2]).abs() < self.inner[1];
        if inside {
            1.0
        } else {
            0.0
        }
    }
}

/// A joint to randomise at reset (dm_control's `randomize_limited_and_rotational_joints`).
struct RandomJoint {
    qpos: usize,
    low: f64,
    high: f64,
}

/// Hopper stand: limited joints uniform in their ranges, the unlimited root hinge
/// U(-pi, pi), root slides unchanged; observation qpos without rootx, qvel, `log1p` of
/// the toe and heel touch sensors; reward `standing * (small_control + 4) / 5`.
pub(crate) struct Hopper {
    torso: usize,
    foot: usize,
    toe: usize,
    heel: usize,
    random_joints: Vec<RandomJoint>,
}

impl Hopper {
    /// Height of the torso's centre of mass above the foot's (`xipos` z difference).
    pub(crate) fn height(&self, d: &Data) -> f64 {
        let x = d.xipos();
        x[self.torso][2] - x[self.foot][2]
    }
}

impl Task for Hopper {
    const NAME: &'static str = "hopper";
    const XML: &'static str = "hopper.xml";
    const CONTROL_TIMESTEP: Option<f64> = Some(0.02);
    const OBS_DIM: usize = 15;
    fn bind(p: &Physics) -> Result<Self, EnvError> {
        let m = p.model();
        let sensor = |name: &str| -> Result<usize, EnvError> {
            let s = p.id(MjtObjBase::mjOBJ_SENSOR, name)?;
            Ok(m.sensor_adr()[s] as usize)
        };
        // Joints in model order, as dm_control iterates them (the draws' order matters
        // only for reproducing a stream, not for the distribution).
        let mut random_joints = Vec::new();
        for j in 0..m.ffi().njnt as usize {
            let qpos = m.jnt_qposadr()[j] as usize;
            let [lo, hi] = m.jnt_range()[j];
            let ty = m.jnt_type()[j];
            let is_1d = ty == MjtJoint::mjJNT_HINGE || ty == MjtJoint::mjJNT_SLIDE;
            if m.jnt_limited()[j] && is_1d {
                random_joints.push(RandomJoint {
                    qpos,
                    low: lo,
                    high: hi,
                });
            } else if ty == MjtJoint::mjJNT_HINGE {
                random_joints.push(RandomJoint {
                    qpos,
                    low: -PI,
                    high: PI,
                });
            } else if !is_1d {
                return Err(EnvError::Other(format!(
                    "hopper model has a {ty:?} joint; only hinges and slides are supported"
                )));
            }
        }
        Ok(Hopper {
            torso: p.id(MjtObjBase::mjOBJ_BODY, "torso")?,
            foot: p.id(MjtObjBase::mjOBJ_BODY, "foot")?,
            toe: sensor("touch_toe")?,
            heel: sensor("touch_heel")?,
            random_joints,
        })
    }
    fn initialize(&self, p: &mut Physics, rng: &mut Rng) {
        for j in &self.random_joints {
            p.data.qpos_mut()[j.qpos] = rng.gen_range(j.low..j.high);
        }
    }
    fn observe(&self, d: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(&d.qpos()[1..]);
        out.extend_from_slice(d.qvel());
        let s = d.sensordata();
        out.extend_from_slice(&[s[self.toe].ln_1p(), s[self.heel].ln_1p()]);
    }
    fn reward(&self, d: &Data) -> f64 {
        let standing = rewards::indicator(self.height(d), 0.6, 2.0);
        let ctrl = d.ctrl();
        let small = ctrl
            .iter()
            .map(|&c| rewards::quadratic_around_zero(c, 1.0))
            .sum::<f64>()
            / ctrl.len() as f64;
        standing * (small + 4.0) / 5.0
    }
}

/// A suite task as an [`Env`]: physics, task and generator.
pub(crate) struct DmcEnv<T: Task> {
    physics: Physics,
    task: T,
    spec: EnvSpec,
    rng: Rng,
    low: Vec<f64>,
    high: Vec<f64>,
}

impl<T: Task> DmcEnv<T> {
    /// Loads the task's model from `suite_dir`.
    pub(crate) fn load(suite_dir: &Path) -> Result<Self, EnvError> {
        let physics = Physics::load(T::NAME, &suite_dir.join(T::XML), T::CONTROL_TIMESTEP)?;
        let task = T::bind(&physics)?;
        let m = physics.model();
        let (mut low, mut high) = (Vec::new(), Vec::new());
        for (u, r) in m.actuator_ctrlrange().iter().enumerate() {
            if !m.actuator_ctrllimited()[u] {
                return Err(EnvError::Other(format!(
                    "task '{}': actuator {u} is not ctrl-limited; action bounds unknown",
                    T::NAME
                )));
            }
            low.push(r[0]);
            high.push(r[1]);
        }
        let joints = physics.joint_names();
        let state_names = joints
            .iter()
            .map(|j| format!("qpos.{j}"))
            .chain(joints.iter().map(|j| format!("qvel.{j}")))
            .collect::<Vec<_>>();
        let (nq, nv) = (m.ffi().nq as usize, m.ffi().nv as usize);
        if state_names.len() != nq + nv {
            return Err(EnvError::Other(format!(
                "task '{}': joints with more than one coordinate are not supported",
                T::NAME
            )));
        }
        let spec = EnvSpec {
            name: T::NAME.to_string(),
            obs_dim: T::OBS_DIM,
            act_dim: low.len(),
            action_low: low.clone(),
            action_high: high.clone(),
            obs_low: None,
            obs_high: None,
            max_episode_steps: 1000,
            goal_directed: false,
            state_names,
            floor_plan: None,
        };
        let mut env = DmcEnv {
            physics,
            task,
            spec,
            rng: stream(0, "env"),
            low,
            high,
        };
        env.reset(None);
        Ok(env)
    }

    fn observation(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(T::OBS_DIM);
        self.task.observe(&self.physics.data, &mut out);
        debug_assert_eq!(out.len(), T::OBS_DIM);
        out
    }

    /// The task (for tests that inspect task-specific quantities).
    #[cfg(test)]
    pub(crate) fn parts(&self) -> (&T, &Data) {
        (&self.task, &self.physics.data)
    }

    /// Physics steps per control step.
    #[cfg(test)]
    pub(crate) fn n_sub_steps(&self) -> usize {
        self.physics.n_sub_steps()
    }
}

impl<T: Task> Env for DmcEnv<T> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn save_state(&self, out: &mut crate::persist::Encoder) {
        out.rng(&self.rng);
    }
    fn load_state(&mut self, inp: &mut crate::persist::Decoder<'_>) -> std::io::Result<()> {
        self.rng = inp.rng()?;
        Ok(())
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(s) = seed {
            self.rng = stream(s, "env");
        }
        self.physics.reset();
        self.task.initialize(&mut self.physics, &mut self.rng);
        self.physics.forward_without_actuation();
        self.observation()
    }

    fn step(&mut self, action: &[f64]) -> StepResult {
        assert_eq!(
            action.len(),
            self.spec.act_dim,
            "task '{}' takes {} action components",
            T::NAME,
            self.spec.act_dim
        );
        // MuJoCo clamps ctrl-limited controls itself; clipping here as well keeps
        // `data.ctrl` (read by hopper's control cost) inside the bounds. The cost is 0 at
        // and beyond the bounds, so the reward is the same as dm_control's either way.
        // A NaN component becomes 0 (MuJoCo would zero all controls with a warning).
        let ctrl = self.physics.data.ctrl_mut();
        for (i, &a) in action.iter().enumerate() {
            ctrl[i] = if a.is_nan() {
                0.0
            } else {
                a.clamp(self.low[i], self.high[i])
            };
        }
        self.physics.step();
        StepResult {
            obs: self.observation(),
            reward: self.task.reward(&self.physics.data),
            terminated: false,
            truncated: false,
            success: false,
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f64>, EnvError> {
        let (nq, nv) = {
            let m = self.physics.model().ffi();
            (m.nq as usize, m.nv as usize)
        };
        if state.len() != nq + nv {
            return Err(EnvError::InvalidState {
                task: T::NAME.to_string(),
                reason: format!(
                    "expected {} numbers (qpos then qvel: {}), got {}",
                    nq + nv,
                    self.spec.state_names.join(", "),
                    state.len()
                ),
            });
        }
        if let Some(i) = state.iter().position(|x| !x.is_finite()) {
            return Err(EnvError::InvalidState {
                task: T::NAME.to_string(),
                reason: format!(
                    "{} = {} is not finite; all coordinates must be finite numbers",
                    self.spec.state_names[i], state[i]
                ),
            });
        }
        // A fresh episode: default data (time 0, zero controls and warm start), then the
        // given coordinates and dm_control's post-reset forward pass.
        self.physics.data.reset();
        self.physics.data.qpos_mut().copy_from_slice(&state[..nq]);
        self.physics.data.qvel_mut().copy_from_slice(&state[nq..]);
        self.physics.forward_without_actuation();
        Ok(self.observation())
    }
}
